"""Explicit Runge-Kutta integration of delay differential equations: :func:`solve_dde`.

The shape is that of :func:`scipy.integrate.solve_ivp`: the arguments are checked once into a
frozen :class:`~dobc_control.dde.setup.DDESetup`, the breakpoints are located before stepping
(:mod:`dobc_control.dde.breakpoints`), and a short loop drives the stepper
(:class:`~dobc_control.dde.stepper.RungeKuttaDDE`) one accepted step at a time, collecting the
output.  One stepper serves every pair in :mod:`dobc_control.dde.tableau`; the delayed state
is read from its own continuous extensions (:class:`~dobc_control.dde.history.DenseHistory`).
"""

from __future__ import annotations

import bisect
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from . import kernel
from .breakpoints import locate_breakpoints
from .delays import DelaySpec
from .history import DenseHistory
from .implicit import RadauLinearDDE
from .setup import DDESetup, check_arguments
from .stepper import RungeKuttaDDE
from .tableau import RungeKuttaPair

__all__ = ["DDEResult", "solve_dde"]


@dataclass(repr=False)
class DDEResult:
    """Result of :func:`solve_dde`, laid out like :func:`scipy.integrate.solve_ivp`'s.

    Attributes
    ----------
    t : ndarray, shape (m,)
        ``t_eval`` (the points reached) if given, otherwise the step points.
    y : ndarray, shape (n, m)
        Solution at ``t``.
    sol : DenseHistory or None
        Continuous solution over ``t_span`` (and the history before it) if
        ``dense_output=True``, otherwise ``None``.
    nfev : int
        Number of right-hand side evaluations.
    naccept, nreject : int
        Accepted and rejected steps.
    nfixed_point : int
        Extra passes spent iterating overlapping steps.
    breakpoints : ndarray
        Tracked discontinuity times in ``(t0, tf)`` that the steps landed on.
    breakpoint_orders : ndarray of int
        Lowest derivative of the solution that may jump at each breakpoint.
    stored_pieces : int
        Number of steps' continuous extensions held at the end (bounded by the largest
        delay unless ``dense_output=True``).
    status : int
        ``0`` if the end of ``t_span`` was reached, ``-1`` if the run failed.
    message : str
        Reason for termination.
    success : bool
        ``status == 0``.

    See Also
    --------
    solve_dde : returns it.

    Examples
    --------
    >>> import numpy as np
    >>> import dobc_control as dc
    >>> sol = dc.solve_dde(lambda t, y, yd: -yd, (0.0, 2.0), np.array([1.0]), 1.0)
    >>> bool(sol.success), sol.y.shape[0]
    (True, 1)
    """

    t: np.ndarray
    y: np.ndarray
    sol: DenseHistory | None
    nfev: int
    naccept: int
    nreject: int
    nfixed_point: int
    breakpoints: np.ndarray
    breakpoint_orders: np.ndarray
    stored_pieces: int
    status: int
    message: str
    success: bool

    def __repr__(self) -> str:
        return (
            f"DDEResult(success={self.success}, status={self.status}, "
            f"message={self.message!r}, t: {self.t.shape}, y: {self.y.shape}, "
            f"nfev={self.nfev}, naccept={self.naccept}, nreject={self.nreject})"
        )


class _Output:
    """The points a run returns: ``t_eval`` filled from the stored pieces, or the step points.

    ``t_eval`` is filled lazily in vectorised chunks, just before old pieces are dropped
    (:meth:`flush` is the history's ``on_drop``) and at the end of the run.
    """

    def __init__(self, setup: DDESetup) -> None:
        self.t_eval = setup.t_eval
        self.history: DenseHistory | None = None
        self._te_list = [] if self.t_eval is None else self.t_eval.tolist()
        self._y_eval = np.empty((setup.n, len(self._te_list)))
        self._filled = 0
        self.ts: list[float] = [setup.t0]
        self.ys: list[np.ndarray] = [setup.y0.copy()]

    def flush(self, t_upto: float) -> None:
        """Fill the ``t_eval`` points up to ``t_upto`` from the history."""
        j_end = bisect.bisect_right(self._te_list, t_upto)
        if j_end > self._filled:
            self._y_eval[:, self._filled : j_end] = self.history(self.t_eval[self._filled : j_end])
            self._filled = j_end

    def arrays(self, t_reached: float) -> tuple[np.ndarray, np.ndarray]:
        """``t`` and ``y`` of the result, for a run that reached ``t_reached``."""
        if self.t_eval is not None:
            self.flush(t_reached)
            return self.t_eval[: self._filled], self._y_eval[:, : self._filled]
        return np.array(self.ts), np.array(self.ys).T.reshape(self._y_eval.shape[0], -1)


def solve_dde(
    fun: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    t_span: tuple[float, float],
    history: Callable[[float], np.ndarray] | np.ndarray,
    tau: DelaySpec | np.ndarray,
    *,
    method: str | type[RungeKuttaPair] = "RK45",
    rtol: float = 1e-6,
    atol: float | np.ndarray = 1e-9,
    t_eval: np.ndarray | None = None,
    max_step: float = np.inf,
    first_step: float | None = None,
    fixed_step: float | None = None,
    dense_output: bool = False,
    tau_max: float | None = None,
    discontinuities: Sequence[float] | None = None,
    track_discontinuities: bool | None = None,
    batch: int | None = None,
    blowup: float | None = None,
    max_steps: int = 500_000,
    on_step: Callable[[float, float], object] | None = None,
    engine: str = "auto",
) -> DDEResult:
    """Integrate ``y'(t) = fun(t, y(t), y(t - tau(t)))`` with an embedded Runge-Kutta pair.

    Parameters
    ----------
    fun : callable
        ``fun(t, y, y_delayed) -> dy/dt`` of shape ``(n,)``.  ``y_delayed`` has shape
        ``(n,)`` for one delay, ``(k, n)`` for a sequence of ``k`` delays (row ``j`` at
        ``t - tau_j(t)``) and ``(B, n // B)`` in batch mode (row ``b`` is block ``b`` of the
        state at its own ``t - tau_b(t)``).  A :class:`~dobc_control.dde.LinearRHS`
        (``f = A(t) y + A_d(t) y_d + c(t)``) is stepped through its coefficients instead: one
        call per step for all the stage times, then one product per stage.
    t_span : (float, float)
        Interval ``(t0, tf)`` with ``t0 < tf``.
    history : callable or array_like
        ``history(t)`` for ``t <= t0`` returning shape ``(n,)``, or a constant past of shape
        ``(n,)`` (in batch mode also ``(B, n // B)``).  ``y(t0) = history(t0)``.
    tau : float, callable, or sequence of these
        Delay(s): a constant ``>= 0`` or a function ``tau(t) >= 0`` of time (it may vanish;
        ``t - tau(t)`` is clamped to at most ``t``).  In batch mode one delay per trace: a
        number, an array of shape ``(B,)`` or a callable returning shape ``(B,)``.
    method : {"RK45", "TSIT5", "RK23", "RADAU", "auto"} or RungeKuttaPair subclass, optional
        Dormand-Prince 5(4) with its quartic continuous extension (default), Tsitouras 5(4)
        with its own (the same cost per step, and on smooth problems fewer steps and a
        smaller error at the same tolerance), Bogacki-Shampine 3(2) with cubic Hermite
        interpolation, or the implicit Radau IIA of order 5 with its cubic collocation
        polynomial, for stiff problems (:mod:`dobc_control.dde.implicit`; ``fun`` must be a
        :class:`~dobc_control.dde.LinearRHS`, with a single delay and no batch).  ``"auto"``
        takes Radau IIA for such a ``fun`` when the spectral radius ``rho`` of ``A(t0)``
        would hold an explicit pair to more than 1000 steps by stability alone
        (``(tf - t0) rho / 3.5 > 1000``), and Tsitouras 5(4) otherwise.
    rtol, atol : float, optional
        Relative and absolute tolerances of the local error (``atol`` may be an array of
        shape ``(n,)``).
    t_eval : array_like, optional
        Sorted times in ``t_span`` at which to store the solution, evaluated as steps
        complete.
    max_step : float, optional
        Largest step.
    first_step : float, optional
        Initial step; chosen automatically by default.
    fixed_step : float, optional
        Take steps of this size without error control (steps still land on breakpoints).
        Meant for convergence studies.
    dense_output : bool, optional
        Keep the whole solution and return it as ``sol.sol``.  Otherwise history older than
        the largest delay is dropped and memory stays bounded.
    tau_max : float, optional
        Upper bound of the delay functions; needed to drop old history when a delay is a
        callable (without it everything is kept).  Exceeding it raises ``ValueError``.
    discontinuities : sequence of float, optional
        Times in ``(t0, tf)`` where ``fun`` itself is not smooth; the steps land on them and
        on their propagations.  Times ``<= t0`` are taken as jumps of the history.
    track_discontinuities : bool or int, optional
        Propagate breakpoints through the delays and step onto them: ``True`` up to the
        method's order, an integer ``k`` up to order ``k`` (``1``: only ``t0`` and
        ``discontinuities``), ``False`` not at all (the ``discontinuities`` are still stepped
        onto).  Default ``True``, and ``2`` in batch mode (see Notes).
    batch : int, optional
        Number ``B`` of independent traces stepped together; the state is ``B`` equal
        blocks.  The error norm is the largest per-trace RMS norm.
    blowup : float, optional
        The run fails when ``max|y|`` exceeds this; default ``1e12 * max(1, max|y0|)``.
    max_steps : int, optional
        Maximum number of accepted steps.
    on_step : callable, optional
        ``on_step(t_old, t_new)``, called after every accepted step (in batch mode once per
        step of the whole batch), in order: the intervals ``[t_old, t_new]`` tile the part of
        ``t_span`` reached, and there are ``naccept`` calls.  Its return value is ignored; an
        exception it raises ends the run and propagates.  With ``None`` (the default) the
        stepping loop is unchanged.
    engine : {"auto", "numpy", "numba"}, optional
        ``"numpy"``: this module's stepper.  ``"numba"``: the compiled kernel of
        :mod:`dobc_control.dde.kernel` (the same method; needs ``pip install
        "dobc-control[fast]"``), for a linear ``fun`` with a ``kernel_form()`` (the package's
        closed loops, :class:`~dobc_control.dde.kernel.LinearForm`), a constant or sinusoidal
        delay, a constant history and ``t_eval``; anything else is an error saying why.
        ``"auto"`` (default): the kernel when numba is installed, the problem is one it runs
        and it is already compiled (in this process or its on-disk cache, e.g. after
        ``dobc-control warmup``), else the numpy stepper.

    Returns
    -------
    DDEResult
        With ``t``, ``y`` (shape ``(n, len(t))``), ``sol``, ``nfev``, ``success``,
        ``status`` and ``message`` as in :func:`scipy.integrate.solve_ivp`.

    Raises
    ------
    TypeError, ValueError
        For malformed input, naming the offending argument; a ValueError listing the engines
        for an unknown `engine`, and under ``engine="numba"`` for a problem the kernel cannot
        run (saying why).
    ImportError
        ``engine="numba"`` without numba installed (naming the extra to install).

    Notes
    -----
    *Breakpoints.*  The jump of ``y'`` at ``t0`` (and at each ``discontinuities`` entry)
    propagates to the times where the delayed time ``t - tau_j(t)`` equals it, raising the order
    of the jump by one each time; breakpoints of order up to the method's order (5 for RK45, 3
    for RK23) are stepped onto.  Constant delays give ``t0 + k tau``; delay functions are
    sampled on up to 4097 points and each sign change is refined by ``brentq``, so a crossing
    hidden between two samples (a delay oscillating faster than the grid) can be missed, which
    costs accuracy only through the error control's step rejections.

    *Batch mode.*  Every trace's delayed block is looked up at its own argument in one
    vectorised gather, and each trace's breakpoints propagate through its own delay only.
    Every tracked breakpoint of every trace is a step of the whole batch, so by default only
    the first generation (order 2: where ``t - tau_b(t)`` meets ``t0`` or a
    ``discontinuities`` entry, about ``B`` extra steps) is tracked; the higher orders are
    left to the error control, which handles them at little cost (``track_discontinuities``
    overrides this).  Leaving out the order-2 ones too costs accuracy: the error estimate
    misjudges steps across a jump of ``y''``.  The error norm is the largest per-trace norm,
    so each trace meets the tolerance.  A blow-up or non-finite value in any trace ends the
    whole batch, and a single trace with a delay shorter than the step makes the whole
    batch iterate that step.

    *Overlapping.*  A step longer than a delay is computed from a prediction of its own
    interpolant (the previous piece continued), then recomputed, from the first stage whose
    delayed argument lies in the step, on the continuous extension of the last pass.  With
    ``d`` the scaled change of the end state between passes and ``rho`` the observed
    contraction, the iteration stops once ``rho d / (1 - rho) <= 0.1`` (the remaining
    fixed-point error is a tenth of the local tolerance); at least one such re-evaluation is
    always made, and steps that diverge or do not converge in 12 passes are halved.  A
    constant zero delay is the ordinary differential equation ``y' = fun(t, y, y)`` and is
    integrated as such.

    *Paired steps.*  Away from breakpoints and rejections, a step the controller would keep
    or lengthen is followed by one of the same length (the next is then chosen as usual), in
    every mode but batch mode and Radau IIA.  For a :class:`~dobc_control.dde.LinearRHS`
    of one trace and one delay, the coefficients and delayed times of both steps of a pair
    are evaluated in one call (and their delayed values in one lookup when they lie in the
    stored solution), which saved an eighth of the run on the paper's loop; holding the step
    costs a few per cent more steps.  A plain right-hand side takes the very same steps.

    See Also
    --------
    DDEResult : what it returns.
    LinearRHS : a right-hand side given by its coefficients.
    simulate : the closed loop of a design, stepped by this solver.

    Examples
    --------
    >>> import numpy as np
    >>> sol = solve_dde(lambda t, y, yd: -yd, (0.0, 2.0), np.array([1.0]), 1.0)
    >>> bool(abs(sol.y[0, -1] - (1 - 2 + 0.5)) < 1e-6)
    True
    """
    engine = kernel.check_engine(engine)
    setup = check_arguments(
        fun, t_span, history, tau, method=method, rtol=rtol, atol=atol, t_eval=t_eval,
        max_step=max_step, first_step=first_step, fixed_step=fixed_step,
        dense_output=dense_output, tau_max=tau_max, discontinuities=discontinuities,
        track_discontinuities=track_discontinuities, batch=batch, blowup=blowup,
        max_steps=max_steps, on_step=on_step,
    )  # fmt: skip
    bps, bp_orders = locate_breakpoints(
        setup.t0, setup.tf, setup.discontinuities, setup.delays, setup.max_breakpoint_order,
        setup.tau_max,
    )  # fmt: skip
    if engine != "numpy" and kernel.use_kernel(engine, kernel.problem_reason(setup)):
        return kernel.solve(setup, bps, bp_orders)
    output = _Output(setup)
    stepper_class = RadauLinearDDE if setup.method.implicit else RungeKuttaDDE
    stepper = stepper_class(setup, bps, on_drop=output.flush if setup.t_eval is not None else None)
    output.history = stepper.history

    result = functools.partial(_result, setup, stepper, output, bps, bp_orders)

    if stepper.start_failure is not None:
        return result(-1, stepper.start_failure)
    step = stepper.step
    record = (output.ts.append, output.ys.append) if setup.t_eval is None else None
    tf, max_steps, on_step = setup.tf, setup.max_steps, setup.on_step
    while True:
        t_old = stepper.t
        message = step()
        t = stepper.t
        if t != t_old:  # a step was accepted (also the one that ends in a blow-up)
            if record is not None:
                record[0](t)
                record[1](stepper.y)
            if on_step is not None:
                on_step(t_old, t)
        if message is not None:
            return result(-1, message)
        if t >= tf:
            return result(0, "The solver successfully reached the end of the integration interval.")
        if stepper.naccept >= max_steps:
            return result(-1, f"maximum number of steps ({max_steps}) reached at t = {t!r}")


def _result(setup, stepper, output, bps, bp_orders, status: int, message: str) -> DDEResult:
    """The DDEResult of a run that ended with `status` (0: reached tf) and `message`."""
    t_out, y_out = output.arrays(stepper.t)
    return DDEResult(
        t=t_out,
        y=y_out,
        sol=stepper.history if setup.dense_output else None,
        nfev=stepper.nfev,
        naccept=stepper.naccept,
        nreject=stepper.nreject,
        nfixed_point=stepper.nfixed_point,
        breakpoints=bps,
        breakpoint_orders=bp_orders,
        stored_pieces=stepper.history.n_pieces,
        status=status,
        message=message,
        success=status == 0,
    )
