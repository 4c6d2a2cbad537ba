"""Delay-dependent stability of x' = A x + Ad x(t - tau(t)): a verdict, or the largest bound.

:func:`delay_dependent_stability` poses one of the conditions of the theory page's section
"Delay-dependent stability analysis" ((A1)-(A13): Jensen with the reciprocally convex
combination, Wirtinger, the Bessel-Legendre hierarchy), solves it through
:func:`~dobc_control.lmi.core.solve.solve_problem` and believes a solution only when the numpy check
of :mod:`dobc_control.lmi.stability.check` certifies it. Without a bound it bisects for
the largest certified one.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import picos
from numpy.typing import ArrayLike, NDArray

from .._validation import as_matrix, nonnegative_number, positive_number
from ..lmi.core.solve import solve_problem
from ..lmi.stability.check import (
    METHODS,
    DelayCertificateReport,
    check_delay_certificate,
    delay_condition,
)
from ..lmi.stability.model import build_delay_problem

__all__ = ["DelayStabilityResult", "delay_dependent_stability"]

#: Relative width of the final bisection bracket.
BISECTION_RTOL = 1e-4
#: Default cap of the bisection, in units of the system's time scale 1 / (||A|| + ||Ad||).
TAU_CAP_FACTOR = 1e3
# Tight tolerances first: near the largest bound the certificate's margin is of order 1e-9,
# below Clarabel's default accuracy; the defaults are the fallback when the tight solve stalls.
_SOLVER_ATTEMPTS = (
    {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11},
    {},
)


@dataclass(frozen=True)
class DelayStabilityResult:
    """Outcome of :func:`delay_dependent_stability`.

    Attributes
    ----------
    method : str
        ``"jensen"``, ``"wirtinger"`` or ``"bessel-legendre"``.
    order : int or None
        The order N of the Bessel-Legendre hierarchy.
    tau_rate : float or None
        The rate bound the condition covers (0: constant delay; None: unknown rate).
    tau_max : float
        With a requested bound, that bound; otherwise the largest certified one (0.0 if none).
    feasible : bool
        True when the numpy check certifies the condition at `tau_max`.
    max_eig : float
        Largest eigenvalue of the condition's negative-definite matrices at the certificate
        (nan when the solver returned nothing).
    certificate : dict of ndarray or None
        The unknowns at `tau_max` when `feasible`, else None.
    solves : int
        Number of LMI solves.
    cap_reached : bool
        The bisection reached its upper cap `tau_cap` while still certifying: the true bound
        of the condition may be larger (the system may be stable for every delay).
    tau_cap : float or None
        The cap of the bisection (None for a requested bound).
    log : tuple of (float, bool, float)
        (bound tried, certified, largest eigenvalue) for every solve, in order.
    report : DelayCertificateReport or None
        The numpy check at `tau_max` (or at the requested bound), with per-block detail.
    note : str
        Why nothing was certified, when that is known before solving.

    See Also
    --------
    delay_dependent_stability : computes it.

    Examples
    --------
    >>> import dobc_control as dc
    >>> result = dc.delay_dependent_stability([[-2, 0], [0, -0.9]], [[-1, 0], [-1, -1]])
    >>> bool(result.feasible), result.method
    (True, 'wirtinger')
    """

    method: str
    order: int | None
    tau_rate: float | None
    tau_max: float
    feasible: bool
    max_eig: float
    certificate: dict[str, NDArray] | None = field(repr=False)
    solves: int
    cap_reached: bool = False
    tau_cap: float | None = None
    log: tuple[tuple[float, bool, float], ...] = field(default=(), repr=False)
    report: DelayCertificateReport | None = field(default=None, repr=False)
    note: str = ""

    def __str__(self) -> str:
        name = self.method + (f" (order {self.order})" if self.order is not None else "")
        if self.tau_rate == 0.0:
            delay = "constant delay"
        elif self.tau_rate is None:
            delay = "time-varying delay of unknown rate"
        else:
            delay = f"time-varying delay with |tau'| <= {self.tau_rate:g}"
        if self.tau_cap is None:
            verdict = "certified" if self.feasible else "not certified"
            head = (
                f"Delay-dependent stability ({name}, {delay}): tau_max = {self.tau_max:g} {verdict}"
            )
        elif self.feasible:
            head = (
                f"Delay-dependent stability ({name}, {delay}): largest certified "
                f"tau_max = {self.tau_max:.6g}"
            )
        else:
            head = f"Delay-dependent stability ({name}, {delay}): no delay bound certified"
        lines = [head, f"  largest eigenvalue {self.max_eig:+.3g}, {self.solves} LMI solves"]
        if self.cap_reached:
            lines.append(
                f"  the bisection's cap {self.tau_cap:g} was reached: the condition may hold for "
                "larger delays (the system may be stable for every delay)"
            )
        if self.note:
            lines.append(f"  {self.note}")
        return "\n".join(lines)


def _validate(
    A: ArrayLike, Ad: ArrayLike, tau_max, tau_rate, method, order, solver
) -> tuple[NDArray, NDArray, float | None, float | None, str, int | None]:
    A = as_matrix(A, "A", (None, None))
    if A.shape[0] != A.shape[1] or A.size == 0:
        raise ValueError(f"A must be a non-empty square matrix; got shape {A.shape}")
    Ad = as_matrix(Ad, "Ad", A.shape)
    tau_max = None if tau_max is None else positive_number(tau_max, "tau_max")
    tau_rate = None if tau_rate is None else nonnegative_number(tau_rate, "tau_rate")
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(map(repr, METHODS))}; got {method!r}")
    if method == "bessel-legendre":
        if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order < 0:
            raise ValueError(
                f"order must be an integer N >= 0 for method 'bessel-legendre'; got {order!r}"
            )
        order = int(order)
        if tau_rate != 0.0:
            raise ValueError(
                "tau_rate must be 0.0 (a constant delay) for method 'bessel-legendre': the "
                f"hierarchy is implemented for constant delays only; got tau_rate={tau_rate!r}"
            )
    elif order is not None:
        raise ValueError(f"order applies only to method 'bessel-legendre'; got order={order!r}")
    if solver != "clarabel" and solver not in picos.available_solvers():
        raise ValueError(
            f"solver must be 'clarabel' or one of PICOS's installed solvers "
            f"{picos.available_solvers()}; got {solver!r}"
        )
    return A, Ad, tau_max, tau_rate, method, order


class _Certifier:
    """Solve and check the condition at one bound at a time, keeping count and a log."""

    def __init__(self, A, Ad, tau_rate, method, order, solver):
        self.args = (A, Ad, tau_rate, method, order)
        self.solver = solver
        self.attempts = _SOLVER_ATTEMPTS if solver == "clarabel" else ({},)
        self.solves = 0
        self.log: list[tuple[float, bool, float]] = []

    def __call__(self, h: float) -> tuple[bool, float, dict | None, DelayCertificateReport | None]:
        A, Ad, tau_rate, method, order = self.args
        condition = delay_condition(A, Ad, h, tau_rate, method, order)
        best = (False, math.nan, None, None)
        for options in self.attempts:
            model = build_delay_problem(condition)
            self.solves += 1
            if not solve_problem(model.problem, self.solver, options)["ok"]:
                continue
            certificate = model.certificate()
            report = check_delay_certificate(condition, certificate)
            best = (report.feasible, report.max_eig, certificate, report)
            break
        self.log.append((h, best[0], best[1]))
        return best


def _largest_bound(certify: _Certifier, start: float, cap: float) -> tuple:
    """Double from `start` until the condition fails (or `cap`), then bisect to BISECTION_RTOL.

    Assumes, as the literature's tables do, that the certified bounds form an interval.
    """
    lo, hi, found = 0.0, None, None
    h = min(start, cap)
    while True:
        outcome = certify(h)
        if not outcome[0]:
            hi = h
            break
        lo, found = h, outcome
        if h >= cap:
            return lo, found, True
        h = min(2 * h, cap)
    while found is None and hi > start * 2.0**-20:
        h = hi / 2
        outcome = certify(h)
        if outcome[0]:
            lo, found = h, outcome
        else:
            hi = h
    if found is None:
        return 0.0, outcome, False
    while hi - lo > BISECTION_RTOL * lo:
        h = 0.5 * (lo + hi)
        outcome = certify(h)
        if outcome[0]:
            lo, found = h, outcome
        else:
            hi = h
    return lo, found, False


def delay_dependent_stability(
    A: ArrayLike,
    Ad: ArrayLike,
    tau_max: float | None = None,
    tau_rate: float | None = 0.0,
    method: str = "wirtinger",
    order: int | None = None,
    *,
    tau_cap: float | None = None,
    solver: str = "clarabel",
) -> DelayStabilityResult:
    """Stability of x' = A x + Ad x(t - tau(t)) for 0 <= tau <= tau_max, ``|tau'| <= tau_rate``.

    Parameters
    ----------
    A, Ad : array_like, shape (n, n)
    tau_max : float, optional
        The delay bound h > 0 to decide. Default: bisect for the largest bound the condition
        certifies (to a relative width of 1e-4).
    tau_rate : float or None
        0.0 (default): a constant delay, conditions (A1)-(A7); the verdict at h is about the
        constant delay h. A positive mu: a time-varying delay with ``|tau'(t)| <= mu``, (A8)-(A13);
        any mu is accepted (for mu >= 1 the term in Q cannot help, and the solver sets it as
        it needs). None: a time-varying delay of unknown rate (Q dropped).
    method : {"wirtinger", "jensen", "bessel-legendre"}
        "jensen": (A7) with N = 0, and for time-varying delays (A8)-(A10) (Park, Ko and Jeong
        2011).
        "wirtinger": (A7) with N = 1, and (A11)-(A13) (Seuret and Gouaisbaut 2013).
        "bessel-legendre": (A3)-(A7) of order `order` (Seuret and Gouaisbaut 2015), constant
        delays only.
    order : int, optional
        The order N >= 0 of the Bessel-Legendre hierarchy; only with "bessel-legendre".
    tau_cap : float, optional
        Upper cap of the bisection; default 1e3 / (||A||_2 + ||Ad||_2). A condition that still
        holds at the cap is reported with ``cap_reached=True``.
    solver : str
        ``"clarabel"`` (default, through the project's bridge, with tight tolerances first) or
        an SDP solver PICOS has installed, e.g. ``"cvxopt"``, which forms the Schur complement
        and is several times faster on the time-varying Wirtinger condition of 10-state
        systems. Whatever the solver, only the numpy check decides.

    Returns
    -------
    DelayStabilityResult

    Raises
    ------
    ValueError
        For invalid matrices, a non-positive or non-finite `tau_max`, a negative `tau_rate`,
        an unknown `method`, an `order` for a method that takes none (or a missing or negative
        one for "bessel-legendre"), a time-varying delay with "bessel-legendre", or an unknown
        `solver`.

    See Also
    --------
    delay_margin : the exact largest constant delay of the system.
    max_delay : the delay bound of a delay-dependent design.

    Examples
    --------
    >>> import dobc_control as dc
    >>> A, Ad = [[-2, 0], [0, -0.9]], [[-1, 0], [-1, -1]]
    >>> res = dc.delay_dependent_stability(A, Ad, method="jensen")
    >>> round(res.tau_max, 3)
    4.472
    """
    A, Ad, tau_max, tau_rate, method, order = _validate(
        A, Ad, tau_max, tau_rate, method, order, solver
    )
    if tau_cap is not None:
        tau_cap = positive_number(tau_cap, "tau_cap")
    certify = _Certifier(A, Ad, tau_rate, method, order, solver)
    common = {"method": method, "order": order, "tau_rate": tau_rate}
    if tau_max is None and np.linalg.eigvals(A + Ad).real.max() >= 0:
        return DelayStabilityResult(
            **common,
            tau_max=0.0,
            feasible=False,
            max_eig=math.nan,
            certificate=None,
            solves=0,
            tau_cap=tau_cap,
            note="A + Ad is not Hurwitz: the system is not stable even without delay",
        )
    if tau_max is None:
        # A + Ad is Hurwitz, so A and Ad are not both zero.
        scale = 1.0 / (np.linalg.norm(A, 2) + np.linalg.norm(Ad, 2))
        tau_cap = TAU_CAP_FACTOR * scale if tau_cap is None else tau_cap
        bound, outcome, capped = _largest_bound(certify, scale, tau_cap)
    else:
        bound, outcome, capped, tau_cap = tau_max, certify(tau_max), False, None
    feasible, max_eig, certificate, report = outcome
    return DelayStabilityResult(
        **common,
        tau_max=float(bound),
        feasible=feasible,
        max_eig=max_eig,
        certificate=certificate if feasible else None,
        solves=certify.solves,
        cap_reached=capped,
        tau_cap=None if tau_cap is None else float(tau_cap),
        log=tuple(certify.log),
        report=report,
    )
