"""The Runge-Kutta stepper of a DDE: one object, one accepted step per :meth:`~RungeKuttaDDE.step`.

:class:`RungeKuttaDDE` plays the part of :class:`scipy.integrate.OdeSolver` for
:func:`~dobc_control.dde.solve_dde`: built from a checked :class:`~dobc_control.dde.setup.
DDESetup` and the breakpoints, it evaluates the first derivative and chooses the first step;
each :meth:`~RungeKuttaDDE.step` then tries steps until one is accepted (error control,
shrinking after non-finite values, landing on breakpoints), stores its continuous extension
in the :class:`~dobc_control.dde.history.DenseHistory` and chooses the next step size.

The stages of a step are evaluated by one of three small methods, chosen once when the
stepper is built: the ordinary differential equation (a constant zero delay), a
:class:`~dobc_control.dde.linear.LinearRHS` (its coefficients at all stage times in one call,
then a product per stage), or a plain right-hand side.  When a delay is shorter than the
step, the delayed time falls inside the step being taken: the step is then iterated on its
own continuous extension until it stops changing (the "overlapping" case of RADAR5 and
dde23), starting from the previous piece continued past its end.

Steps go in pairs of equal length where the controller does not ask for a shorter one, so that
the linear path of one trace evaluates the time-dependent terms of both steps of a pair at once
(:meth:`RungeKuttaDDE._attempt_joint`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .delays import clamp_delayed_times
from .history import DenseHistory
from .linear import LinearRHS, delayed_term
from .setup import DDESetup

__all__ = ["RungeKuttaDDE"]

# step size controller (the constants of scipy.integrate.RK45)
_SAFETY = 0.9
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0
# fixed-point iteration of overlapping steps: converged once the estimated distance to the
# fixed point, rho / (1 - rho) times the last change, is below this fraction of the local
# tolerance
_FP_TOL = 0.1
_FP_MAX = 12


def _stacked_weights(rk) -> np.ndarray:
    """All the linear combinations one step needs, as rows acting on ``Z = [y; K_0..K_s]``.

    Rows ``1..s-1`` give the stage states, row ``s`` the new state, row ``s + 1`` the error
    estimate and the last ``d + 1`` rows the continuous extension; row ``i`` is
    ``[1, h * coefficients]`` once its coefficient part is multiplied by ``h``, which one
    multiplication per step does for all rows together.
    """
    s, d1 = rk.n_stages, rk.degree() + 1
    base = np.zeros((s + 2 + d1, s + 2))
    for i in range(1, s):
        base[i, 0] = 1.0
        base[i, 1 : 1 + i] = rk.A[i, :i]
    base[s, 0] = 1.0
    base[s, 1 : 1 + s] = rk.B
    base[s + 1, 1:] = rk.E
    base[s + 2, 0] = 1.0
    base[s + 3 :, 1:] = rk.P.T
    return base


def _rms_norm(n: int, batch: int | None) -> Callable[[np.ndarray], float]:
    """The RMS norm, or in batch mode the largest RMS norm of a trace."""
    if batch:
        nb = n // batch

        def rms(v: np.ndarray) -> float:
            return math.sqrt(float((v * v).reshape(batch, nb).sum(axis=1).max()) / nb)
    else:

        def rms(v: np.ndarray) -> float:
            return math.sqrt(float(np.dot(v, v)) / n)

    return rms


def _overlap(t: float, t_delayed: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, bool]:
    """Whether a step from `t` overlaps its delay (a delayed time inside it), with the delayed
    times clamped to at most their stage times when it does (non-finite ones refused)."""
    latest = t_delayed.max()
    if latest != latest:
        clamp_delayed_times(t_delayed, times)
    overlap = bool(latest > t)
    if overlap:
        t_delayed = clamp_delayed_times(t_delayed, times)
    return t_delayed, overlap


class RungeKuttaDDE:
    """Explicit Runge-Kutta stepping of ``y' = f(t, y(t), y(t - tau(t)))``.

    Parameters
    ----------
    setup : DDESetup
        The checked problem.
    breakpoints : ndarray
        Increasing times in ``(t0, tf)`` the steps land on.
    on_drop : callable, optional
        Passed to the :class:`~dobc_control.dde.history.DenseHistory`: called before old
        history is dropped.

    Attributes
    ----------
    t, y : float, ndarray
        Time and state reached by the last accepted step.
    h : float
        Size of the next step to try.
    history : DenseHistory
        The stored solution.
    start_failure : str or None
        Why the run cannot start (``fun`` non-finite at ``t0``), else ``None``.
    nfev, naccept, nreject, nfixed_point : int
        Right-hand side evaluations, accepted and rejected steps, extra passes of
        overlapping steps.
    """

    def __init__(
        self,
        setup: DDESetup,
        breakpoints: np.ndarray,
        on_drop: Callable[[float], None] | None = None,
    ) -> None:
        self._init_method(setup)
        self._init_delays(setup, on_drop)
        self._fun = fun = setup.fun
        self._batch = setup.batch
        self._rtol, self._atol = setup.rtol, setup.atol
        self._atol_scalar = isinstance(setup.atol, float)
        self._fixed_step, self._max_step = setup.fixed_step, setup.max_step
        self._blowup = setup.blowup
        self._rms = _rms_norm(setup.n, setup.batch)
        self._bp_list = breakpoints.tolist()
        self._ip = 0
        self._tf = setup.tf
        self._t_stop = self._bp_list[0] if self._bp_list else setup.tf
        self.nfev = self.naccept = self.nreject = self.nfixed_point = 0
        self._nonfinite_at: float | None = None
        self._err_old = 1e-4
        self._slot_filled = False
        # paired steps (see _next_step_size): for single traces of the explicit pairs
        self._pairs = not (setup.batch or setup.method.implicit)
        self._held = False
        if self._zero_ode:
            self._stages = self._stages_ode
        elif isinstance(fun, LinearRHS):
            joint = not (setup.batch or self._several)
            self._stages = self._stages_linear_joint if joint else self._stages_linear
            self._init_linear(setup)
        else:
            self._stages = self._stages_general
        self.t, self.y = setup.t0, setup.y0
        f0 = self._first_derivative(setup)
        self._K[0] = f0
        self._sc = np.abs(setup.y0) * setup.rtol + setup.atol
        self.start_failure = None
        self.h = math.nan
        if not np.all(np.isfinite(f0)):
            self.start_failure = f"fun returned non-finite values at t = {setup.t0!r}"
        else:
            self.h = self._initial_step(setup, f0)

    # ------------------------------------------------------------------ construction
    def _init_method(self, setup: DDESetup) -> None:
        rk = setup.method
        s = self._s = rk.n_stages
        base = _stacked_weights(rk)
        self._W = W = base.copy()
        self._W1, self._base1 = W[:, 1:], base[:, 1:]
        self._n = setup.n
        self._Z = Z = np.empty((s + 2, setup.n))
        Z[0] = setup.y0
        self._K = Z[1:]
        self._w_st = [W[i, : i + 1] for i in range(s + 1)]
        self._z_st = [Z[: i + 1] for i in range(s + 1)]
        self._w_new, self._z_new = self._w_st[s], self._z_st[s]
        self._w_err = W[s + 1]
        self._w_dense = W[s + 2 :]
        # PI step size control (Hairer's DOPRI5 choice beta = 0.04 for q = 4)
        q1 = self._q1 = rk.error_estimator_order + 1
        self._beta = 0.2 / q1
        self._expo1 = 1.0 / q1 - 0.75 * self._beta
        self._expo = -1.0 / q1
        nodes, sidx = rk.stage_nodes()
        self._nodes = nodes
        self._sidx = [int(i) for i in sidx]
        self._stage_c = [float(c) for c in rk.C]
        self._m_nodes = nodes.size
        self._times = np.empty(nodes.size)
        self._degree = rk.degree()

    def _init_delays(self, setup: DDESetup, on_drop: Callable[[float], None] | None) -> None:
        delays = self._delays = setup.delays
        batch = setup.batch
        self._zero_ode = delays.is_zero
        self._const = delays.const
        self._const_min = float(delays.const.min()) if delays.const is not None else 0.0
        self._several = delays.several
        self.history = hist = DenseHistory(
            setup.t0,
            setup.y0,
            setup.history,
            self._degree,
            window=setup.window,
            batch=batch,
            on_drop=on_drop,
        )
        if batch:
            self._nb = setup.n // batch
            self._blk = np.tile(np.arange(batch), self._m_nodes)
            self._delayed_values = self._values_batch
        elif delays.several:
            self._delayed_values = self._values_several
        else:
            self._delayed_values = hist.lookup

    def _values_several(self, t_delayed: np.ndarray, overlap: bool) -> np.ndarray:
        return self.history.lookup(t_delayed, overlap).reshape(-1, self._delays.k, self._n)

    def _values_batch(self, t_delayed: np.ndarray, overlap: bool) -> np.ndarray:
        v = self.history.lookup_blocks(t_delayed, self._blk[: t_delayed.size], overlap)
        return v.reshape(-1, self._batch, self._nb)

    def _first_derivative(self, setup: DDESetup) -> np.ndarray:
        t0, y0 = setup.t0, setup.y0
        if self._zero_ode:
            yd0 = y0
        else:
            tt = np.array([t0])
            yd0 = self._delayed_values(
                clamp_delayed_times(self._delays.delayed_times(tt), tt), False
            )[0]
        f0 = np.asarray(self._fun(t0, y0, yd0), dtype=float)
        self.nfev += 1
        if f0.shape != (setup.n,):
            raise ValueError(
                f"fun must return an array of shape ({setup.n},) (the state shape), got {f0.shape}"
            )
        return f0

    def _initial_step(self, setup: DDESetup, f0: np.ndarray) -> float:
        """The first step: given, or :func:`scipy.integrate._ivp.common.select_initial_step`.

        The delayed term of the trial evaluation is taken from the history or, when the
        trial step overlaps the delay, from the tangent line.
        """
        span = setup.tf - setup.t0
        if setup.fixed_step is not None:
            return min(setup.fixed_step, span)
        if setup.first_step is not None:
            return min(setup.first_step, span, setup.max_step)
        t0, y0, rms = setup.t0, setup.y0, self._rms
        sc0 = setup.atol + np.abs(y0) * setup.rtol
        d0, d1 = rms(y0 / sc0), rms(f0 / sc0)
        h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
        h0 = min(h0, span)
        y1 = y0 + h0 * f0
        if self._zero_ode:
            yd1 = y1
        else:
            tt1 = np.array([t0 + h0])
            t_delayed = clamp_delayed_times(self._delays.delayed_times(tt1), tt1)
            overlap = bool(t_delayed.max() > t0)
            if overlap:
                self.history.open_step(t0 + h0)
                self.history.guess_step(y0, f0)
            yd1 = self._delayed_values(t_delayed, overlap)[0]
        f1 = np.asarray(self._fun(t0 + h0, y1, yd1), dtype=float)
        self.nfev += 1
        d2 = rms((f1 - f0) / sc0) / h0
        if not math.isfinite(d2):
            h1 = h0
        elif d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1 / self._q1)
        return min(100 * h0, h1, span, setup.max_step)

    def _init_linear(self, setup: DDESetup) -> None:
        """Bind the per-stage product ``A y`` and check ``stage_matrices`` once.

        The shapes are checked on the nodes of a short first step.
        """
        batch, n, m = setup.batch, setup.n, self._m_nodes
        self._stage_matrices = setup.fun.stage_matrices
        if not batch:
            self._product = np.dot
        else:
            self._product = self._product_batch
        nb = n // batch if batch else n
        per_node = (m, batch, nb, nb) if batch else (m, n, n)
        shapes_A = ((nb, nb), per_node)
        shapes_Ad = (
            ((setup.delays.k, n, n), (m, setup.delays.k, n, n)) if self._several else shapes_A
        )
        span_guess = 1e-3 * (setup.tf - setup.t0)
        A, Ad, c = self._stage_matrices(setup.t0 + self._nodes * min(span_guess, setup.max_step))
        if (
            A.shape not in shapes_A
            or Ad.shape not in shapes_Ad
            or (c is not None and c.size != m * n)
        ):
            raise ValueError(
                f"fun.stage_matrices must return A of shape {shapes_A[0]} or {shapes_A[1]}, "
                f"A_d of shape {shapes_Ad[0]} or {shapes_Ad[1]} and c with {m} rows of "
                f"{n} (or None) for {m} stage times; got {A.shape}, {Ad.shape} "
                f"and {None if c is None else c.shape}"
            )

        if not (batch or self._several):
            # the joint coefficients [A | A_d | c] of each node act on [y_stage; y_d; 1]; rows
            # m.. hold the next step's, prefetched (see _attempt_joint)
            self._stage_joint = setup.fun.stage_joint
            self._J2 = np.zeros((2 * m, n, 2 * n + 1))
            J = self._J = self._J2[:m]
            self._J_next = self._J2[m:]
            self._times2 = np.empty(2 * m)
            self._yd_next = np.empty((m, n))
            self._next: tuple[float, float, np.ndarray, bool] | None = None
            if not setup.method.implicit:  # Radau IIA has its own attempt
                self._attempt = self._attempt_joint
            self._X = X = np.zeros((m, 2 * n + 1))
            X[:, 2 * n] = 1.0
            self._J_node = list(J)
            self._X_node = list(X)
            self._X_state = [x[:n] for x in X]
            self._X_delayed = X[:, n : 2 * n]

    def _product_batch(self, A: np.ndarray, ys: np.ndarray, out: np.ndarray) -> None:
        """out = A y for one stage, one matrix per trace (or one shared)."""
        batch, nb = self._batch, self._nb
        if A.ndim == 2:
            np.dot(ys.reshape(batch, nb), A.T, out=out.reshape(batch, nb))
        else:
            np.matmul(A, ys.reshape(batch, nb, 1), out=out.reshape(batch, nb, 1))

    # ------------------------------------------------------------------ stepping
    def step(self) -> str | None:
        """Take one accepted step; return ``None``, or why the run has to stop.

        Steps are retried, shorter, after an error estimate above the tolerance, a
        non-finite value or an overlapping step that did not converge.  A step that ends in
        a blow-up is accepted (and stored) before the blow-up is reported.
        """
        t, h = self.t, self.h
        t_stop = self._t_stop
        fixed_step = self._fixed_step
        h_natural = h
        rejected = False
        while True:
            min_step = 10.0 * (math.nextafter(t, math.inf) - t)
            if h < min_step:
                if self._nonfinite_at is not None:
                    return f"fun returned non-finite values near t = {self._nonfinite_at!r}"
                return f"step size fell below the minimum {min_step:.3g} at t = {t!r}"
            if t + h >= t_stop:
                h = t_stop - t
                t_new = t_stop
            else:
                t_new = t + h
            y_new, sc_new, err, converged = self._attempt(t, h, t_new)
            if not math.isfinite(err):
                # a trial step that overflowed or hit a point where fun is undefined: shrink
                # it; if fun stays non-finite the minimum step ends the run with a message
                self._nonfinite_at = t_new
                if fixed_step is not None:
                    return f"fun returned non-finite values near t = {t_new!r}"
                h *= 0.25
            else:
                self._nonfinite_at = None
                if not converged:
                    h *= 0.5
                elif err <= 1.0 or fixed_step is not None:
                    break
                else:
                    h *= max(_MIN_FACTOR, _SAFETY * err**self._expo)
            rejected = True
            self.nreject += 1
        message = self._accept(t_new, y_new, sc_new)
        self._next_step_size(h, err, rejected, h_natural, t_new == t_stop)
        return message

    def _attempt(
        self, t: float, h: float, t_new: float
    ) -> tuple[np.ndarray, np.ndarray, float, bool]:
        """One try of the step ``t -> t_new``: new state, error scale, error norm, converged."""
        np.multiply(self._base1, h, out=self._W1)
        if self._zero_ode:
            t_delayed = None
            overlap = False
        else:
            times = self._times
            np.multiply(self._nodes, h, out=times)
            times += t
            t_delayed = self._delays.delayed_times(times)
            if self._const is not None:
                # h > tau alone can be round-off on a step that lands on t + tau
                overlap = self._const_min < h and bool(t_delayed.max() > t)
            else:
                t_delayed, overlap = _overlap(t, t_delayed, times)
        y_new, converged = self._pass(t, h, t_new, t_delayed, overlap)
        sc_new, err = self._error(y_new)
        return y_new, sc_new, err, converged

    def _pass(
        self, t: float, h: float, t_new: float, t_delayed: np.ndarray | None, overlap: bool
    ) -> tuple[np.ndarray, bool]:
        """The stages of one try: iterated when the step overlaps its delay; new state and
        whether it converged.  ``t_delayed`` None: the delayed values are in place."""
        if overlap:
            return self._iterate(t, h, t_new, t_delayed)
        y_new = self._stages(t, h, t_new, t_delayed, False, 1, True)
        self.nfev += self._s
        self._slot_filled = False
        return y_new, True

    def _attempt_joint(
        self, t: float, h: float, t_new: float
    ) -> tuple[np.ndarray, np.ndarray, float, bool]:
        """:meth:`_attempt` of a :class:`LinearRHS` of one trace and one delay.

        The coefficients and delayed times are evaluated for this step and, in the same calls,
        for the next one if it is as long (which :meth:`_next_step_size` makes every other
        step); so are the delayed values when the next step's all lie in the stored solution.
        The next step then only copies them: the same numbers as evaluating them at its own
        start, to round-off.
        """
        np.multiply(self._base1, h, out=self._W1)
        times, m = self._times, self._m_nodes
        ahead = self._next
        self._next = None
        hit = ahead is not None and ahead[0] == t and ahead[1] == h
        if hit:
            _, _, t_delayed, ready = ahead
            self._J[...] = self._J_next
            times[...] = self._times2[m:]
        else:
            times2 = self._times2
            np.multiply(self._nodes, h, out=times)
            np.add(times, t_new, out=times2[m:])
            times += t
            times2[:m] = times
            delayed2 = self._delays.delayed_times(times2)
            self._stage_joint(times2, self._J2)
            t_delayed, next_delayed = delayed2[:m], delayed2[m:]
            # ready: the delayed values of both steps lie in the stored solution
            ready = bool(delayed2.max() <= t)
            if ready:
                values = self.history.lookup(delayed2, False)
                self._X_delayed[...] = values[:m]
                self._yd_next[...] = values[m:]
            self._next = (t_new, h, next_delayed, ready)
        if ready:
            overlap = False
            if hit:
                self._X_delayed[...] = self._yd_next
        else:
            t_delayed, overlap = _overlap(t, t_delayed, times)
        y_new, converged = self._pass(t, h, t_new, None if ready else t_delayed, overlap)
        sc_new, err = self._error(y_new)
        return y_new, sc_new, err, converged

    def _error(self, y_new: np.ndarray) -> tuple[np.ndarray, float]:
        """Error scale ``atol + rtol |y_new|`` and the error norm on ``atol + rtol max(|y|,
        |y_new|)``, as in scipy."""
        sc_new = np.abs(y_new)
        sc_new *= self._rtol
        sc_new += self._atol
        if self._fixed_step is not None:
            return sc_new, 0.0 if math.isfinite(float(sc_new.max())) else math.nan
        ev = np.dot(self._w_err, self._Z)
        ev /= np.maximum(self._sc, sc_new)
        return sc_new, self._rms(ev)

    def _iterate(
        self, t: float, h: float, t_new: float, t_delayed: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """An overlapping step, iterated on its own continuous extension: new state, converged.

        The first pass reads the delayed state from the previous piece continued; later
        passes recompute, from the first stage whose delayed time lies in the step, on the
        continuous extension of the pass before.
        """
        hist = self.history
        s, rtol, atol, rms = self._s, self._rtol, self._atol, self._rms
        hist.open_step(t_new)
        hist.guess_step(self.y, self._K[0])
        # the predicted end state, against which the first pass is compared
        y_prev = hist.slot().sum(axis=0)
        node_over = (t_delayed.reshape(self._m_nodes, -1) > t).any(axis=1)
        sidx = self._sidx
        i_over = next(i for i in range(1, s + 1) if node_over[sidx[i - 1]])
        i_start = 1
        d_old = math.inf
        converged = False
        self._slot_filled = True
        for it in range(_FP_MAX):
            y_new = self._stages(t, h, t_new, t_delayed, True, i_start, it == 0)
            self.nfev += s + 1 - i_start
            if it:
                self.nfixed_point += 1
            np.dot(self._w_dense, self._Z, out=hist.slot())
            dnorm = rms((y_new - y_prev) / (atol + rtol * np.abs(y_new)))
            if not math.isfinite(dnorm):
                break
            if it:
                # the fixed point lies within rho / (1 - rho) * dnorm of this pass
                rho = dnorm / d_old if d_old > 0 else 0.0
                if rho >= 1.0:
                    break
                if dnorm * rho <= _FP_TOL * (1.0 - rho):
                    converged = True
                    break
            d_old = dnorm
            y_prev = y_new
            i_start = i_over
        return y_new, converged

    # ------------------------------------------------------------------ stages
    # Each fills K[i_start..s] for the step t -> t_new (weights already scaled by h) and
    # returns the new state; `first` says whether this is the step's first pass.
    def _stages_ode(self, t, h, t_new, t_delayed, overlap, i_start, first) -> np.ndarray:
        """A constant zero delay: ``y' = fun(t, y, y)``."""
        fun, K, w_st, z_st, stage_c, s = (
            self._fun, self._K, self._w_st, self._z_st, self._stage_c, self._s
        )  # fmt: skip
        for i in range(1, s):
            ys = np.dot(w_st[i], z_st[i])
            K[i] = fun(t + stage_c[i] * h, ys, ys)
        y_new = np.dot(self._w_new, self._z_new)
        K[s] = fun(t_new, y_new, y_new)
        return y_new

    def _stages_general(self, t, h, t_new, t_delayed, overlap, i_start, first) -> np.ndarray:
        """A plain right-hand side, called once per stage."""
        fun, K, w_st, z_st, stage_c, s, sidx = (
            self._fun, self._K, self._w_st, self._z_st, self._stage_c, self._s, self._sidx
        )  # fmt: skip
        yd = self._delayed_values(t_delayed, overlap)
        for i in range(i_start, s):
            ys = np.dot(w_st[i], z_st[i])
            K[i] = fun(t + stage_c[i] * h, ys, yd[sidx[i - 1]])
        y_new = np.dot(self._w_new, self._z_new)
        K[s] = fun(t_new, y_new, yd[sidx[s - 1]])
        return y_new

    def _stages_linear(self, t, h, t_new, t_delayed, overlap, i_start, first) -> np.ndarray:
        """A :class:`LinearRHS`: the coefficients at every node in one call on the first pass,
        then ``A y + (A_d y_d + c)`` per stage; later passes recompute only ``A_d y_d + c``.
        """
        if first:
            A_st, Ad_st, c_st = self._coefficients = self._stage_matrices(self._times)
            self._const_A = A_st.ndim == 2
        else:
            A_st, Ad_st, c_st = self._coefficients
        m, n = self._m_nodes, self._n
        if first or not self._batch:
            g_st = delayed_term(Ad_st, self._delayed_values(t_delayed, overlap), self._several)
            g_st = self._g_st = g_st.reshape(m, n)
            if c_st is not None:
                g_st += c_st.reshape(m, n)
        else:
            g_st = self._refresh_inside(t, t_delayed, Ad_st, c_st)
        K, w_st, z_st, sidx, product = self._K, self._w_st, self._z_st, self._sidx, self._product
        const_A = self._const_A
        for i in range(i_start, self._s + 1):
            j = sidx[i - 1]
            ys = np.dot(w_st[i], z_st[i])
            product(A_st if const_A else A_st[j], ys, K[i])
            K[i] += g_st[j]
        return ys

    def _refresh_inside(self, t, t_delayed, Ad_st, c_st) -> np.ndarray:
        """``A_d y_d + c`` of a later pass in batch mode: only the delayed times inside the
        step have new values (the previous pass's continuous extension); the rest are kept."""
        nb = self._nb
        g_rows = self._g_st.reshape(-1, nb)
        rows = np.flatnonzero(t_delayed > t)
        yd = self.history.lookup_blocks(t_delayed[rows], self._blk[rows], True)
        if Ad_st.ndim == 2:
            g = yd @ Ad_st.T
        else:
            g = np.matmul(Ad_st.reshape(-1, nb, nb)[rows], yd[:, :, None])[:, :, 0]
        if c_st is not None:
            g += c_st.reshape(-1, nb)[rows]
        g_rows[rows] = g
        return self._g_st

    def _stages_linear_joint(self, t, h, t_new, t_delayed, overlap, i_start, first) -> np.ndarray:
        """A :class:`LinearRHS` of one trace and one delay: one product per stage.

        The coefficients ``[A | A_d | c]`` of every node, laid side by side by
        :meth:`_attempt_joint`, make a stage the single product with
        ``[y_i; y_d(t_i - tau); 1]``; passes of an overlapping step refresh the delayed values.
        """
        if t_delayed is not None:  # else _attempt_joint has filled them
            self._X_delayed[...] = self._delayed_values(t_delayed, overlap)
        K, w_st, z_st, sidx = self._K, self._w_st, self._z_st, self._sidx
        J_node, X_node, X_state = self._J_node, self._X_node, self._X_state
        s = self._s
        for i in range(i_start, s):
            j = sidx[i - 1]
            np.dot(w_st[i], z_st[i], out=X_state[j])
            np.dot(J_node[j], X_node[j], out=K[i])
        j = sidx[s - 1]
        y_new = np.dot(self._w_new, self._z_new)
        X_state[j][...] = y_new
        np.dot(J_node[j], X_node[j], out=K[s])
        return y_new

    # ------------------------------------------------------------------ acceptance
    def _accept(self, t_new: float, y_new: np.ndarray, sc_new: np.ndarray) -> str | None:
        """Store the step's continuous extension and move on; report a blow-up."""
        hist = self.history
        if not self._slot_filled:
            hist.open_step(t_new)
            np.dot(self._w_dense, self._Z, out=hist.slot())
        hist.commit()
        self.naccept += 1
        self._K[0] = self._K[self._s]
        self._Z[0] = y_new
        self.t = t_new
        self.y = y_new
        self._sc = sc_new
        if self._atol_scalar:
            ymax = (float(sc_new.max()) - self._atol) / self._rtol
        else:
            ymax = float(np.abs(y_new).max())
        if ymax > self._blowup:
            return f"blow-up: max|y| = {ymax:.3g} exceeded {self._blowup:.3g} at t = {t_new!r}"
        return None

    def _next_step_size(
        self, h: float, err: float, rejected: bool, h_natural: float, on_stop: bool
    ) -> None:
        """PI control of the next step size, and the next breakpoint to land on."""
        if self._fixed_step is not None:
            self.h = self._fixed_step
        else:
            if err == 0.0:
                factor = _MAX_FACTOR
            else:
                factor = min(_MAX_FACTOR, _SAFETY * self._err_old**self._beta / err**self._expo1)
            if rejected:
                factor = min(1.0, factor)
            self._err_old = max(err, 1e-4)
            h_next = h * factor
            # steps go in pairs of equal length unless the controller asks for a shorter one,
            # so that one evaluation of the time-dependent terms serves both
            hold = self._pairs and not (self._held or rejected or on_stop) and h_next >= h
            self._held = hold
            if hold:
                h_next = h
            elif on_stop and h_next < h_natural:
                # a step shortened to land on a breakpoint says little about the next one
                h_next = min(h_natural, max(h_next, 0.2 * h_natural))
            self.h = min(h_next, self._max_step)
        bp_list, ip, t = self._bp_list, self._ip, self.t
        if ip < len(bp_list) and bp_list[ip] <= t:
            while ip < len(bp_list) and bp_list[ip] <= t:
                ip += 1
            self._ip = ip
            self._t_stop = bp_list[ip] if ip < len(bp_list) else self._tf
