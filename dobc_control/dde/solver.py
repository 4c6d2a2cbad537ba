"""Explicit Runge-Kutta integration of delay differential equations: :func:`solve_dde`.

One stepping loop serves every pair in :mod:`dobc_control.dde.tableau`.  The delayed state is
read from the stepper's own continuous extensions (:class:`~dobc_control.dde.history.
DenseHistory`).  When a delay is shorter than the step, the delayed argument falls inside the
step being taken: the step is then iterated on its own continuous extension until it stops
changing (the "overlapping" case of RADAR5 and dde23), starting from the previous piece
continued past its end.

Derivative jumps of the solution (at ``t0``, where history and solution meet, and at the
user's ``discontinuities``) propagate along ``alpha(t) = t - tau(t)``; because the delays
depend on time only, the propagated breakpoints are found before stepping (exactly for
constant delays, by sampling and :func:`scipy.optimize.brentq` otherwise) and the steps land
on them up to the order of the method.
"""

from __future__ import annotations

import bisect
import math
import numbers
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .history import DenseHistory
from .linear import LinearRHS, delayed_term
from .tableau import RungeKuttaPair, get_method

__all__ = ["DDEResult", "solve_dde"]

_EPS = float(np.finfo(float).eps)
# step size controller (the constants of scipy.integrate.RK45)
_SAFETY = 0.9
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0
# fixed-point iteration of overlapping steps: converged once the estimated distance to the
# fixed point, rho / (1 - rho) times the last change, is below this fraction of the local
# tolerance
_FP_TOL = 0.1
_FP_MAX = 12
# round-off allowance for a delay function that should be >= 0 (t - tau is clamped to t)
_NEG_TAU = 64 * _EPS
_MAX_BREAKPOINTS = 100_000

DelaySpec = float | Callable[[float], float] | Sequence[float | Callable[[float], float]]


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


# --------------------------------------------------------------------------- validation
def _real_scalar(x: object) -> bool:
    return (isinstance(x, numbers.Real) and not isinstance(x, bool)) or (
        isinstance(x, np.ndarray) and x.ndim == 0 and np.issubdtype(x.dtype, np.number)
    )


def _positive(name: str, value: object) -> float:
    if not _real_scalar(value) or not (float(value) > 0.0):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def _check_tau_value(v: np.ndarray | float, t: float, where: str) -> None:
    vmin = np.min(v)
    if not (vmin >= -_NEG_TAU * max(1.0, abs(t))) or not np.all(np.isfinite(v)):
        raise ValueError(f"tau must be finite and >= 0, but {where} returned {vmin!r} at t = {t!r}")


def _scalar_tau(fn: Callable, t: float, where: str) -> float:
    v = np.asarray(fn(t), dtype=float)
    if v.ndim != 0:
        raise ValueError(f"{where} must return a scalar delay, got shape {v.shape} at t = {t}")
    _check_tau_value(v, t, where)
    return float(v)


def _vectorizes(fn: Callable, t0: float, tf: float, batch: int | None = None) -> bool:
    """Whether ``fn`` accepts an array of times and agrees with its scalar calls.

    A single delay is tried on a vector of times (shape (3,) back); in batch mode on a
    column of times (shape (3, B) back, a row per time).
    """
    ts = np.array([t0, t0 + 0.377 * (tf - t0), tf])
    shape = (3,) if batch is None else (3, batch)
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            v = np.asarray(fn(ts if batch is None else ts[:, None]), dtype=float)
    except Exception:
        return False
    if v.shape != shape:
        return False
    s = np.array([np.asarray(fn(float(t)), dtype=float) for t in ts]).reshape(shape)
    return bool(np.allclose(v, s, rtol=1e-13, atol=1e-15))


class _Delays:
    """All delays of a problem, evaluated together at a vector of times.

    ``taus(times)`` returns shape ``(m,)`` for one delay, ``(m, k)`` for ``k`` delays and
    ``(m, B)`` in batch mode.  ``const`` holds the values when every delay is constant.
    """

    def __init__(self, tau: object, t0: float, tf: float, batch: int | None) -> None:
        self.batch = batch
        self.const: np.ndarray | None = None
        self.funcs: list[Callable | None] = []
        self.constvals: list[float] = []
        self.vectorized: list[bool] = []
        if batch:
            self._init_batch(tau, t0, tf, batch)
        else:
            self._init_single(tau, t0, tf)

    def _init_single(self, tau: object, t0: float, tf: float) -> None:
        if callable(tau) or _real_scalar(tau):
            items, self.multi = [tau], False
        elif isinstance(tau, (Sequence, np.ndarray)) and not isinstance(tau, str):
            items, self.multi = list(tau), True
            if not items:
                raise ValueError("tau must not be an empty sequence")
        else:
            raise TypeError(
                "tau must be a number >= 0, a callable tau(t) >= 0, or a sequence of these; "
                f"got {type(tau).__name__}"
            )
        for j, d in enumerate(items):
            where = "tau" if not self.multi else f"tau[{j}]"
            if callable(d):
                _scalar_tau(d, t0, where)
                self.funcs.append(d)
                self.constvals.append(math.nan)
                self.vectorized.append(_vectorizes(d, t0, tf))
            elif _real_scalar(d):
                v = float(d)
                if not (math.isfinite(v) and v >= 0.0):
                    raise ValueError(f"{where} must be finite and >= 0, got {d!r}")
                self.funcs.append(None)
                self.constvals.append(v)
                self.vectorized.append(True)
            else:
                raise TypeError(f"{where} must be a number or a callable, got {type(d).__name__}")
        self.k = len(items)
        if all(f is None for f in self.funcs):
            self.const = np.array(self.constvals)

    def _init_batch(self, tau: object, t0: float, tf: float, batch: int) -> None:
        self.multi = False
        self.k = batch
        if callable(tau):
            v = np.asarray(tau(t0), dtype=float)
            if v.shape not in ((), (batch,)):
                raise ValueError(
                    f"in batch mode tau(t) must return shape ({batch},) (one delay per "
                    f"trace), got {v.shape}"
                )
            _check_tau_value(v, t0, "tau")
            if v.shape == ():
                self.funcs = [lambda t, _f=tau: np.full(batch, float(np.asarray(_f(t))))]
                self.vectorized = [False]
            else:
                self.funcs = [tau]
                self.vectorized = [_vectorizes(tau, t0, tf, batch)]
            return
        v = np.asarray(tau, dtype=float) if not isinstance(tau, str) else None
        if v is None or v.shape not in ((), (batch,)):
            raise ValueError(
                f"in batch mode tau must be a number, an array of shape ({batch},) or a "
                f"callable returning shape ({batch},); got {tau!r}"
            )
        if not (np.all(np.isfinite(v)) and np.all(v >= 0)):
            raise ValueError(f"tau must be finite and >= 0, got {tau!r}")
        self.const = np.broadcast_to(v, (batch,)).astype(float)
        self.constvals = list(self.const)

    # the maximum constant delay (None if any delay is a callable)
    @property
    def const_max(self) -> float | None:
        return None if self.const is None else float(self.const.max())

    def taus(self, times: np.ndarray) -> np.ndarray:
        """Delays at ``times`` (not used on the all-constant path)."""
        if self.batch:
            fn = self.funcs[0]
            if self.vectorized[0]:
                return np.asarray(fn(times[:, None]), dtype=float)
            return np.array([fn(t) for t in times.tolist()], dtype=float)
        if self.k == 1:
            fn = self.funcs[0]
            if self.vectorized[0]:
                return np.asarray(fn(times), dtype=float)
            return np.array([fn(t) for t in times.tolist()], dtype=float)
        out = np.empty((times.size, self.k))
        for j, fn in enumerate(self.funcs):
            if fn is None:
                out[:, j] = self.constvals[j]
            elif self.vectorized[j]:
                out[:, j] = fn(times)
            else:
                out[:, j] = [fn(t) for t in times.tolist()]
        return out

    def alpha_fns(self) -> list[Callable[[float], float]]:
        """Scalar ``alpha_j(t) = t - tau_j(t)`` of each non-constant delay (or trace)."""
        if self.const is not None:
            return []
        if self.batch:
            fn = self.funcs[0]
            return [
                (lambda t, _b=b: t - float(np.asarray(fn(t), dtype=float)[_b]))
                for b in range(self.batch)
            ]
        return [(lambda t, _f=f: t - float(_f(t))) for f in self.funcs if f is not None]

    def alpha_grid(self, grid: np.ndarray) -> np.ndarray:
        """``alpha`` of each non-constant delay (or trace) on ``grid``, shape ``(r, G)``."""
        if self.batch:
            return grid[None, :] - self.taus(grid).T
        rows = []
        for f, vec in zip(self.funcs, self.vectorized, strict=True):
            if f is None:
                continue
            if vec:
                v = np.asarray(f(grid), dtype=float)
            else:
                v = np.array([f(t) for t in grid.tolist()], dtype=float)
            rows.append(v)
        taus = np.array(rows).reshape(len(rows), grid.size)
        for j in range(taus.shape[0]):
            bad = ~(taus[j] >= -_NEG_TAU * np.maximum(1.0, np.abs(grid)))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(
                    f"tau must be finite and >= 0, but a delay function returned "
                    f"{taus[j, i]!r} at t = {grid[i]!r}"
                )
        return grid[None, :] - taus


# ----------------------------------------------------------------------- breakpoints
def _roots(alpha_row: np.ndarray, grid: np.ndarray, fn: Callable, b: float) -> list[float]:
    """Times ``t > b`` on the grid span where ``alpha(t) = b`` (sign changes, then brentq)."""
    g = alpha_row - b
    sg = np.sign(g)
    out = [float(grid[i]) for i in np.flatnonzero(sg == 0)]
    for i in np.flatnonzero(sg[:-1] * sg[1:] < 0):
        a, c = float(grid[i]), float(grid[i + 1])
        out.append(brentq(lambda t: fn(t) - b, a, c, xtol=4 * _EPS * max(1.0, abs(c))))
    return out


def _propagate(
    t0: float,
    tf: float,
    seeds: list[tuple[float, int]],
    consts: list[float],
    pairs: list[tuple[np.ndarray, Callable]],
    grid: np.ndarray | None,
    max_order: int,
    tol: float,
) -> dict[float, int]:
    """Breakpoints (time -> lowest order) reached from ``seeds`` through the given delays."""
    found: dict[float, int] = {}
    frontier = [(t, o) for t, o in seeds if t < tf - tol]
    for t, o in frontier:
        if t > t0 + tol:
            found[t] = min(o, found.get(t, o))
    for _ in range(max_order):
        new: list[tuple[float, int]] = []
        for b, o in frontier:
            if o + 1 > max_order:
                continue
            for c in consts:
                new.append((b + c, o + 1))
            for row, fn in pairs:
                new.extend((r, o + 1) for r in _roots(row, grid, fn, b) if r > b + tol)
        new = [(t, o) for t, o in new if t0 + tol < t < tf - tol]
        if not new:
            break
        new.sort()
        merged: list[tuple[float, int]] = []
        for t, o in new:
            if merged and t - merged[-1][0] <= tol:
                merged[-1] = (merged[-1][0], min(merged[-1][1], o))
            else:
                merged.append((t, o))
        frontier = []
        for t, o in merged:
            if t not in found or found[t] > o:
                frontier.append((t, o))
            found[t] = min(o, found.get(t, o))
        if len(found) > _MAX_BREAKPOINTS:
            warnings.warn(
                f"more than {_MAX_BREAKPOINTS} breakpoints; propagation stopped",
                RuntimeWarning,
                stacklevel=4,
            )
            break
    return found


def _breakpoints(
    t0: float,
    tf: float,
    seeds: list[tuple[float, int]],
    delays: _Delays,
    max_order: int,
    tau_max: float | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Breakpoints of order ``<= max_order`` in ``(t0, tf)`` propagated from ``seeds``.

    In a single run a breakpoint propagates through every delay; in batch mode each trace's
    breakpoints propagate through its own delay only, and the traces' sets are merged.
    """
    tol = 1e3 * _EPS * max(1.0, abs(t0), abs(tf))
    fns = delays.alpha_fns()
    grid = ag = None
    if fns:
        grid = np.linspace(t0, tf, 257)
        ag = delays.alpha_grid(grid)
        worst = float(np.max(grid[None, :] - ag))
        if tau_max is not None and worst > tau_max * (1 + 1e-12) + _NEG_TAU:
            raise ValueError(f"tau exceeds tau_max = {tau_max}: a delay reaches {worst!r}")
        scale = tau_max if tau_max else worst
        if scale > 0:
            g = int(min(4097, max(257, 32 * (tf - t0) / scale + 1)))
            if g > 257:
                grid = np.linspace(t0, tf, g)
                ag = delays.alpha_grid(grid)
    if delays.batch:
        groups = []
        for b in range(delays.batch):
            if fns:
                groups.append(([], [(ag[b], fns[b])]))
            else:
                c = delays.constvals[b]
                groups.append(([c] if c > 0 else [], []))
    else:
        consts = sorted({v for v in delays.constvals if v > 0 and math.isfinite(v)})
        groups = [(consts, list(zip(ag, fns, strict=True)) if fns else [])]
    found: dict[float, int] = {}
    for consts, pairs in groups:
        for t, o in _propagate(t0, tf, seeds, consts, pairs, grid, max_order, tol).items():
            found[t] = min(o, found.get(t, o))
    if not found:
        return np.empty(0), np.empty(0, dtype=int)
    items = sorted(found.items())
    times, orders = [items[0][0]], [items[0][1]]
    for t, o in items[1:]:
        if t - times[-1] <= tol:
            orders[-1] = min(orders[-1], o)
        else:
            times.append(t)
            orders.append(o)
    return np.array(times), np.array(orders, dtype=int)


# ------------------------------------------------------------------------- the solver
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
    method : {"RK45", "RK23"} or RungeKuttaPair subclass, optional
        Dormand-Prince 5(4) with its quartic continuous extension (default), or
        Bogacki-Shampine 3(2) with cubic Hermite interpolation.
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

    Returns
    -------
    DDEResult
        With ``t``, ``y`` (shape ``(n, len(t))``), ``sol``, ``nfev``, ``success``,
        ``status`` and ``message`` as in :func:`scipy.integrate.solve_ivp`.

    Raises
    ------
    TypeError, ValueError
        For malformed input, naming the offending argument.

    Notes
    -----
    *Breakpoints.*  The jump of ``y'`` at ``t0`` (and at each ``discontinuities`` entry)
    propagates to the times where ``t - tau_j(t)`` equals it, raising the order of the jump
    by one each time; breakpoints of order up to the method's order (5 for RK45, 3 for RK23)
    are stepped onto.  Constant delays give ``t0 + k tau``; delay functions are sampled on
    up to 4097 points and each sign change is refined by ``brentq``, so a crossing hidden
    between two samples (a delay oscillating faster than the grid) can be missed, which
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

    Examples
    --------
    >>> import numpy as np
    >>> sol = solve_dde(lambda t, y, yd: -yd, (0.0, 2.0), np.array([1.0]), 1.0)
    >>> bool(abs(sol.y[0, -1] - (1 - 2 + 0.5)) < 1e-6)
    True
    """
    # ------------------------------------------------------------------ arguments
    if not callable(fun):
        raise TypeError(f"fun must be callable as fun(t, y, y_delayed), got {type(fun).__name__}")
    try:
        ts = np.asarray(t_span, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"t_span must be two finite numbers (t0, tf), got {t_span!r}") from None
    if ts.shape != (2,) or not np.all(np.isfinite(ts)):
        raise ValueError(f"t_span must be two finite numbers (t0, tf), got {t_span!r}")
    t0, tf = float(ts[0]), float(ts[1])
    if not t0 < tf:
        raise ValueError(f"t_span must satisfy t0 < tf (forward integration), got {t_span!r}")
    rk = get_method(method)
    rtol = _positive("rtol", rtol)
    if rtol < 100 * _EPS:
        warnings.warn(f"rtol={rtol} is too small; using {100 * _EPS}", stacklevel=2)
        rtol = 100 * _EPS
    if batch is not None:
        if not isinstance(batch, numbers.Integral) or isinstance(batch, bool) or batch < 1:
            raise ValueError(f"batch must be a positive integer, got {batch!r}")
        batch = int(batch)
    max_step = _positive("max_step", max_step) if max_step != np.inf else np.inf
    if first_step is not None:
        first_step = _positive("first_step", first_step)
    if fixed_step is not None:
        fixed_step = _positive("fixed_step", fixed_step)
    if not isinstance(max_steps, numbers.Integral) or max_steps < 1:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")

    # history and initial state
    if callable(history):
        y0 = np.asarray(history(t0), dtype=float)
        hist_src: Callable | np.ndarray = history
    else:
        try:
            y0 = np.array(history, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(
                f"history must be a callable history(t) or an array, got {type(history)}"
            ) from None
        hist_src = y0
    if batch and y0.ndim == 2 and y0.shape[0] == batch:
        y0 = y0.reshape(-1)
        if not callable(history):
            hist_src = y0
    if y0.ndim != 1 or y0.size == 0:
        raise ValueError(f"history must give a non-empty state of shape (n,), got shape {y0.shape}")
    if not np.all(np.isfinite(y0)):
        raise ValueError("history must be finite; history(t0) has non-finite entries")
    n = y0.size
    if batch and n % batch:
        raise ValueError(f"with batch={batch} the state size {n} must be a multiple of {batch}")
    nb = n // batch if batch else n
    if callable(history):
        # history values are looked up per block or assigned as rows of shape (n,)
        hist_fn = history

        def hist_src(t: float, _h: Callable = hist_fn) -> np.ndarray:
            return np.asarray(_h(t), dtype=float).reshape(n)

    atol_arr = np.asarray(atol, dtype=float)
    if atol_arr.shape not in ((), (n,)) or not np.all(atol_arr > 0):
        raise ValueError(f"atol must be a positive number or an array of shape ({n},) > 0")
    atol_v: float | np.ndarray = float(atol_arr) if atol_arr.ndim == 0 else atol_arr

    delays = _Delays(tau, t0, tf, batch)
    if tau_max is not None:
        tau_max = _positive("tau_max", tau_max) if tau_max != 0 else 0.0
        cm = delays.const_max
        if cm is not None and cm > tau_max:
            raise ValueError(f"tau_max={tau_max} is smaller than the constant delay {cm}")
    window = delays.const_max if tau_max is None else tau_max
    if dense_output:
        window = None

    te: np.ndarray | None = None
    if t_eval is not None:
        te = np.asarray(t_eval, dtype=float)
        if te.ndim != 1 or not np.all(np.isfinite(te)):
            raise ValueError("t_eval must be a 1-D array of finite times")
        if te.size and (te[0] < t0 or te[-1] > tf):
            raise ValueError(f"t_eval must lie within t_span [{t0}, {tf}]")
        if np.any(np.diff(te) < 0):
            raise ValueError("t_eval must be sorted in increasing order")

    disc = [] if discontinuities is None else list(np.asarray(discontinuities, float).ravel())
    if not all(math.isfinite(d) for d in disc):
        raise ValueError("discontinuities must be finite times")
    if track_discontinuities is None:
        track_discontinuities = 2 if batch else True
    if isinstance(track_discontinuities, bool) or track_discontinuities is None:
        max_bp_order = rk.order if track_discontinuities else 0
    elif isinstance(track_discontinuities, numbers.Integral) and track_discontinuities >= 0:
        max_bp_order = min(int(track_discontinuities), rk.order)
    else:
        raise ValueError(
            "track_discontinuities must be a bool or a non-negative integer (the highest "
            f"breakpoint order to track), got {track_discontinuities!r}"
        )
    if blowup is None:
        blowup = 1e12 * max(1.0, float(np.max(np.abs(y0))))
    else:
        blowup = _positive("blowup", blowup)

    # ------------------------------------------------------------------ method data
    s = rk.n_stages
    deg = rk.degree()
    d1 = deg + 1
    # With Z = [y; K_0; ...; K_s], every linear combination a step needs is a row of
    # W = [1, h * coefficients]:  rows 1..s-1 the stage states, row s the new state, row
    # s + 1 the error estimate and the last d + 1 rows the continuous extension.  One
    # multiplication by h per step refreshes all of them.
    base = np.zeros((s + 2 + d1, s + 2))
    for i in range(1, s):
        base[i, 0] = 1.0
        base[i, 1 : 1 + i] = rk.A[i, :i]
    base[s, 0] = 1.0
    base[s, 1 : 1 + s] = rk.B
    base[s + 1, 1:] = rk.E
    base[s + 2, 0] = 1.0
    base[s + 3 :, 1:] = rk.P.T
    q1 = rk.error_estimator_order + 1
    # PI step size control (Hairer's DOPRI5 choice beta = 0.04 for q = 4)
    beta = 0.2 / q1
    expo1 = 1.0 / q1 - 0.75 * beta
    expo = -1.0 / q1
    nodes, sidx = rk.stage_nodes()
    sidx = [int(i) for i in sidx]
    stage_c = [float(c) for c in rk.C]
    m_nodes = nodes.size

    # ------------------------------------------------------------------ breakpoints
    seeds = [(t0, 1)]
    for d in disc:
        if d <= t0:
            seeds.append((d, 0))
        elif d < tf:
            seeds.append((d, 1))
    if max_bp_order > 0:
        bps, bp_orders = _breakpoints(t0, tf, seeds, delays, max_bp_order, tau_max)
    else:
        keep = sorted({d for d in disc if t0 < d < tf})
        bps, bp_orders = np.array(keep, dtype=float), np.ones(len(keep), dtype=int)
    bp_list = bps.tolist()
    n_bp = len(bp_list)

    # ------------------------------------------------------------------ delay lookups
    const = delays.const
    zero_ode = not batch and not delays.multi and const is not None and const[0] == 0.0
    const_min = float(const.min()) if const is not None else 0.0
    taus_fn = delays.taus
    multi = delays.multi
    k_del = delays.k
    blk = np.tile(np.arange(batch), m_nodes) if batch else None
    wide = bool(multi or batch)

    # t_eval is filled lazily from the stored pieces, in vectorised chunks: just before
    # old pieces are dropped and at the end of the run
    te_list: list[float] = [] if te is None else te.tolist()
    yout = np.empty((n, len(te_list)))
    j_out = 0

    def flush_teval(t_upto: float) -> None:
        nonlocal j_out
        j_end = bisect.bisect_right(te_list, t_upto)
        if j_end > j_out:
            yout[:, j_out:j_end] = hist(te[j_out:j_end])
            j_out = j_end

    hist = DenseHistory(
        t0,
        y0,
        hist_src,
        deg,
        window=window,
        batch=batch,
        on_drop=flush_teval if te is not None else None,
    )
    lookup = hist.lookup
    lookup_blocks = hist.lookup_blocks

    def delayed_args(times: np.ndarray) -> np.ndarray:
        """``alpha`` at the stage times: ``(m,)``, or ``(m, k)`` / ``(m, B)`` flattened."""
        if const is not None:
            if wide:
                return (times[:, None] - const[None, :]).ravel()
            return times - const[0]
        if wide:
            return (times[:, None] - taus_fn(times)).ravel()
        return times - taus_fn(times)

    def check_args(alpha: np.ndarray, times: np.ndarray) -> np.ndarray:
        """Reject negative or non-finite delays; clamp round-off so that alpha <= t."""
        tt = np.repeat(times, alpha.size // times.size)
        tol = _NEG_TAU * np.maximum(1.0, np.abs(tt))
        bad = ~(alpha - tt <= tol)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"tau must be finite and >= 0, but the delay is {tt[i] - alpha[i]!r} "
                f"at t = {tt[i]!r}"
            )
        return np.minimum(alpha, tt)

    def delayed_values(alpha: np.ndarray, overlap: bool) -> np.ndarray:
        if batch:
            return lookup_blocks(alpha, blk[: alpha.size], overlap).reshape(-1, batch, nb)
        v = lookup(alpha, overlap)
        return v.reshape(-1, k_del, n) if multi else v

    # ------------------------------------------------------------------ linear fast path
    # f = A(t) y + A_d(t) y_d + c(t) (LinearRHS): the coefficients at every node of a step in
    # one call, then a product per stage; an iterated step only recomputes A_d y_d + c.  In
    # batch mode the matrices are one per trace, (m, B, nb, nb).
    linear = isinstance(fun, LinearRHS) and not zero_ode
    span_guess = 1e-3 * (tf - t0)
    stage_matrices = fun.stage_matrices if linear else None
    per_node = (m_nodes, batch, nb, nb) if batch else (m_nodes, n, n)
    shapes_A = ((nb, nb), per_node)
    shapes_Ad = ((k_del, n, n), (m_nodes, k_del, n, n)) if multi else shapes_A

    def check_stage_matrices(A_st: np.ndarray, Ad_st: np.ndarray, c_st) -> None:
        if (
            A_st.shape not in shapes_A
            or Ad_st.shape not in shapes_Ad
            or (c_st is not None and c_st.size != m_nodes * n)
        ):
            raise ValueError(
                f"fun.stage_matrices must return A of shape {shapes_A[0]} or {shapes_A[1]}, "
                f"A_d of shape {shapes_Ad[0]} or {shapes_Ad[1]} and c with {m_nodes} rows of "
                f"{n} (or None) for {m_nodes} stage times; got {A_st.shape}, {Ad_st.shape} "
                f"and {None if c_st is None else c_st.shape}"
            )

    def linear_product(A: np.ndarray, ys: np.ndarray, out: np.ndarray) -> None:
        """out = A y for one stage: a matrix, or one per trace in batch mode."""
        if not batch:
            np.dot(A, ys, out=out)
        elif A.ndim == 2:
            np.dot(ys.reshape(batch, nb), A.T, out=out.reshape(batch, nb))
        else:
            np.matmul(A, ys.reshape(batch, nb, 1), out=out.reshape(batch, nb, 1))

    if linear:  # shapes checked once, on the nodes of a first step
        check_stage_matrices(*stage_matrices(t0 + nodes * min(span_guess, max_step)))

    # ------------------------------------------------------------------ initial stage
    nfev = 0
    if zero_ode:
        yd0 = y0
    else:
        yd0 = delayed_values(check_args(delayed_args(np.array([t0])), np.array([t0])), False)[0]
    f0 = np.asarray(fun(t0, y0, yd0), dtype=float)
    nfev += 1
    if f0.shape != (n,):
        raise ValueError(
            f"fun must return an array of shape ({n},) (the state shape), got {f0.shape}"
        )

    naccept = nreject = nfp = 0
    ts_out: list[float] = [t0]
    ys_out: list[np.ndarray] = [y0.copy()]

    def result(status: int, message: str, t_reached: float) -> DDEResult:
        if te is not None:
            flush_teval(t_reached)
            t_out, y_out = te[:j_out], yout[:, :j_out]
        else:
            t_out, y_out = np.array(ts_out), np.array(ys_out).T.reshape(n, -1)
        return DDEResult(
            t=t_out,
            y=y_out,
            sol=hist if dense_output else None,
            nfev=nfev,
            naccept=naccept,
            nreject=nreject,
            nfixed_point=nfp,
            breakpoints=bps,
            breakpoint_orders=bp_orders,
            stored_pieces=hist.n_pieces,
            status=status,
            message=message,
            success=status == 0,
        )

    if not np.all(np.isfinite(f0)):
        return result(-1, f"fun returned non-finite values at t = {t0!r}", t0)

    # ------------------------------------------------------------------ first step
    ay = np.abs(y0)
    atol_scalar = isinstance(atol_v, float)

    def rms(v: np.ndarray) -> float:
        if batch:
            return math.sqrt(float((v * v).reshape(batch, nb).sum(axis=1).max()) / nb)
        return math.sqrt(float(np.dot(v, v)) / n)

    span = tf - t0
    if fixed_step is not None:
        h = min(fixed_step, span)
    elif first_step is not None:
        h = min(first_step, span, max_step)
    else:
        # scipy.integrate._ivp.common.select_initial_step, with the delayed term of the
        # trial evaluation taken from the history or the tangent line
        sc0 = atol_v + ay * rtol
        d0, d1_ = rms(y0 / sc0), rms(f0 / sc0)
        h0 = 1e-6 if d0 < 1e-5 or d1_ < 1e-5 else 0.01 * d0 / d1_
        h0 = min(h0, span)
        y1 = y0 + h0 * f0
        if zero_ode:
            yd1 = y1
        else:
            tt1 = np.array([t0 + h0])
            a1 = check_args(delayed_args(tt1), tt1)
            ov = bool(a1.max() > t0)
            if ov:
                hist.open_step(t0 + h0)
                hist.guess_step(y0, f0)
            yd1 = delayed_values(a1, ov)[0]
        f1 = np.asarray(fun(t0 + h0, y1, yd1), dtype=float)
        nfev += 1
        d2 = rms((f1 - f0) / sc0) / h0
        if not math.isfinite(d2):
            h1 = h0
        elif d1_ <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1_, d2)) ** (1 / q1)
        h = min(100 * h0, h1, span, max_step)

    # ------------------------------------------------------------------ stepping loop
    t = t0
    y = y0
    sc = ay * rtol + atol_v
    Z = np.empty((s + 2, n))
    Z[0] = y0
    K = Z[1:]
    K[0] = f0
    W = base.copy()
    W1, base1 = W[:, 1:], base[:, 1:]
    w_st = [W[i, : i + 1] for i in range(s + 1)]
    z_st = [Z[: i + 1] for i in range(s + 1)]
    w_new, z_new = w_st[s], z_st[s]
    w_err = W[s + 1]
    w_dense = W[s + 2 :]
    times = np.empty(m_nodes)
    ip = 0
    while ip < n_bp and bp_list[ip] <= t0:
        ip += 1
    nonfinite_at = None
    err_old = 1e-4
    while True:
        t_stop = bp_list[ip] if ip < n_bp else tf
        h_natural = h
        rejected = False
        while True:  # attempts of one step
            min_step = 10.0 * (math.nextafter(t, math.inf) - t)
            if h < min_step:
                if nonfinite_at is not None:
                    msg = f"fun returned non-finite values near t = {nonfinite_at!r}"
                else:
                    msg = f"step size fell below the minimum {min_step:.3g} at t = {t!r}"
                return result(-1, msg, t)
            if t + h >= t_stop:
                h = t_stop - t
                t_new = t_stop
            else:
                t_new = t + h
            np.multiply(base1, h, out=W1)
            if zero_ode:
                overlap = False
            else:
                np.multiply(nodes, h, out=times)
                times += t
                alpha = delayed_args(times)
                if const is not None:
                    # h > tau alone can be round-off on a step that lands on t + tau
                    overlap = const_min < h and bool(alpha.max() > t)
                else:
                    amax = alpha.max()
                    if amax != amax:
                        check_args(alpha, times)
                    overlap = amax > t
                    if overlap:
                        alpha = check_args(alpha, times)
            if overlap:
                hist.open_step(t_new)
                hist.guess_step(y, K[0])
                # the predicted end state, against which the first pass is compared
                y_prev = hist.slot().sum(axis=0)
                node_over = (alpha.reshape(m_nodes, -1) > t).any(axis=1)
                i_over = next(i for i in range(1, s + 1) if node_over[sidx[i - 1]])
                passes = _FP_MAX
            else:
                passes = 1
            i_start = 1
            converged = not overlap
            slot = None
            d_old = math.inf
            for it in range(passes):
                if zero_ode:
                    for i in range(1, s):
                        ys = np.dot(w_st[i], z_st[i])
                        K[i] = fun(t + stage_c[i] * h, ys, ys)
                    y_new = np.dot(w_new, z_new)
                    K[s] = fun(t_new, y_new, y_new)
                elif linear:
                    if it == 0:
                        A_st, Ad_st, c_st = stage_matrices(times)
                        const_A = A_st.ndim == 2
                    g_st = delayed_term(Ad_st, delayed_values(alpha, overlap), multi)
                    g_st = g_st.reshape(m_nodes, n)
                    if c_st is not None:
                        g_st += c_st.reshape(m_nodes, n)
                    for i in range(i_start, s + 1):
                        j = sidx[i - 1]
                        ys = np.dot(w_st[i], z_st[i])
                        linear_product(A_st if const_A else A_st[j], ys, K[i])
                        K[i] += g_st[j]
                    y_new = ys
                else:
                    yd = delayed_values(alpha, overlap)
                    for i in range(i_start, s):
                        ys = np.dot(w_st[i], z_st[i])
                        K[i] = fun(t + stage_c[i] * h, ys, yd[sidx[i - 1]])
                    y_new = np.dot(w_new, z_new)
                    K[s] = fun(t_new, y_new, yd[sidx[s - 1]])
                nfev += s + 1 - i_start
                if not overlap:
                    break
                if it:
                    nfp += 1
                slot = np.dot(w_dense, Z, out=hist.slot())
                dnorm = rms((y_new - y_prev) / (atol_v + rtol * np.abs(y_new)))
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
            # error scale atol + rtol * max(|y|, |y_new|), as in scipy
            sc_new = np.abs(y_new)
            sc_new *= rtol
            sc_new += atol_v
            if fixed_step is not None:
                err = 0.0 if math.isfinite(float(sc_new.max())) else math.nan
            else:
                ev = np.dot(w_err, Z)
                ev /= np.maximum(sc, sc_new)
                err = rms(ev)
            if not math.isfinite(err):
                # a trial step that overflowed or hit a point where fun is undefined: shrink
                # it; if fun stays non-finite the minimum step ends the run with a message
                nonfinite_at = t_new
                if fixed_step is not None:
                    return result(-1, f"fun returned non-finite values near t = {t_new!r}", t)
                h *= 0.25
                rejected = True
                nreject += 1
                continue
            nonfinite_at = None
            if overlap and not converged:
                h *= 0.5
                rejected = True
                nreject += 1
                continue
            if err <= 1.0 or fixed_step is not None:
                break
            h *= max(_MIN_FACTOR, _SAFETY * err**expo)
            rejected = True
            nreject += 1

        # ---- accept the step
        if slot is None:
            hist.open_step(t_new)
            np.dot(w_dense, Z, out=hist.slot())
        hist.commit()
        if te is None:
            ts_out.append(t_new)
            ys_out.append(y_new)
        naccept += 1
        K[0] = K[s]
        Z[0] = y_new
        t = t_new
        y = y_new
        sc = sc_new
        if atol_scalar:
            ymax = (float(sc_new.max()) - atol_v) / rtol
        else:
            ymax = float(np.abs(y_new).max())
        if ymax > blowup:
            return result(-1, f"blow-up: max|y| = {ymax:.3g} exceeded {blowup:.3g} at t = {t!r}", t)
        if t >= tf:
            return result(
                0, "The solver successfully reached the end of the integration interval.", t
            )
        if naccept >= max_steps:
            return result(-1, f"maximum number of steps ({max_steps}) reached at t = {t!r}", t)
        if fixed_step is not None:
            h = fixed_step
        else:
            if err == 0.0:
                factor = _MAX_FACTOR
            else:
                factor = min(_MAX_FACTOR, _SAFETY * err_old**beta / err**expo1)
            if rejected:
                factor = min(1.0, factor)
            err_old = max(err, 1e-4)
            h_next = h * factor
            if t_new == t_stop and h_next < h_natural:
                # a step shortened to land on a breakpoint says little about the next one
                h_next = min(h_natural, max(h_next, 0.2 * h_natural))
            h = min(h_next, max_step)
        while ip < n_bp and bp_list[ip] <= t:
            ip += 1
