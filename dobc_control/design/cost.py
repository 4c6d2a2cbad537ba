r"""The guaranteed-cost stage of a design, and lqr's loop as the reference of speed.

With ``objective="cost"`` a family's LMI is its guaranteed-cost form ((G13) for Theorem 1, on
the theory page), whose objective is the standard one: the expected bound E[J] <= E[V(0)] for
x0 ~ N(0, I) and e0 = 0 (G7), which at zero delay term and without uncertainty tends to lqr's
optimum trace(S). At fixed alphas the functional's scale against the cost is fixed, so the
scale s of (G5) is searched (:func:`search_scale`); ``alpha="search"`` moves the point to
lower the bound (:func:`search_cost_point`); the automatic observer decay then runs on the cost
LMI, because J does not price the observer gain L.

The cost of a design is a number the numpy check recomputes from the certificate
(:class:`~dobc_control.lmi.theorem1.cost_check.CostReport`); the solver's objective is never
read.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import replace
from typing import Any

import control as ct
import numpy as np
from numpy.typing import NDArray

from ..exceptions import InfeasibleLMIError, SlowLoopWarning, warn_user
from ..lmi.core.data import Theorem1Data
from ..lmi.core.solve import SolvedLMI
from ..parallel import compass_search
from .search import SEARCH_FIRST_STEP, SEARCH_LAST_STEP, search_point

__all__ = [
    "SCALE_DECADES",
    "SLOW_LOOP_RATIO",
    "at_scale",
    "certified_cost",
    "lqr_abscissa",
    "search_cost_point",
    "search_scale",
    "warn_if_slow_loop",
]

#: The scales s of (G5) tried, as powers of ten: from 10**0 down to the first, up to the last.
SCALE_DECADES = (-10, 4)
#: Golden-section steps in log10(s) around the best decade.
SCALE_REFINE_STEPS = 6
#: A certified loop slower than lqr's by more than this factor is warned about.
SLOW_LOOP_RATIO = 10.0

Solve = Callable[..., SolvedLMI[Any]]


def at_scale(family: Any, scale: float) -> Any:
    """The same family with its cost at the scale s (a new instance; families hold numbers)."""
    cost = family.options.cost.at_scale(scale)
    return type(family)(family.data, replace(family.options, cost=cost))


def at_sigma(family: Any, sigma: float) -> Any:
    """The same family with the sigma of (G6) in its cost."""
    cost = family.options.cost.at_sigma(sigma)
    return type(family)(family.data, replace(family.options, cost=cost))


def certified_cost(solved: SolvedLMI[Any]) -> float:
    """The certified E[J] of a solve (recomputed by its numpy check), or inf without one."""
    if solved.certificate is None or not solved.level < 0:
        return math.inf
    report = solved.check(solved.certificate)
    return float(report.expected_cost) if report.feasible else math.inf


def search_scale(
    solve_at: Callable[[float], SolvedLMI[Any]], start: float = 1.0, name: str = "scale s"
) -> tuple[SolvedLMI[Any], float, dict[str, Any]]:
    """The scale s of (G5) with the smallest certified bound: (solved, s, log).

    Decades from `start`: downwards until a scale is certified (a small s always is when the
    feasibility LMI is, the bound then growing like 1/s) and on while the bound falls, or
    upwards while it falls; then a golden-section search in log10(s) over the two decades
    around the best. Uncertified scales count as +inf. The same search serves the sigma of (G6)
    (`name` says which in a refusal). Raises InfeasibleLMIError (the last
    solve's refusal) when no scale is certified.
    """
    cache: dict[float, SolvedLMI[Any]] = {}

    def value(log_s: float) -> float:
        if log_s not in cache:
            cache[log_s] = solve_at(10.0**log_s)
        return certified_cost(cache[log_s])

    low, high = SCALE_DECADES
    k = round(math.log10(start))
    if math.isfinite(value(k)):
        step = 1 if value(k + 1) < value(k) else -1
    else:
        while not math.isfinite(value(k)) and k > low:
            k -= 1
        step = -1
    while low < k + step < high and value(k + step) < value(k):
        k += step
    if not math.isfinite(value(k)):
        raise cache[k].refusal(
            f"{cache[k].lmi} is infeasible at every {name} of the cost tried, 1e{low} to "
            f"1e{round(math.log10(start))} ({len(cache)} solves)"
        )
    a, b = k - 1.0, k + 1.0
    ratio = (math.sqrt(5) - 1) / 2
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    for _ in range(SCALE_REFINE_STEPS):
        if value(c) <= value(d):
            b, d = d, c
            c = b - ratio * (b - a)
        else:
            a, c = c, d
            d = a + ratio * (b - a)
    best = min(cache, key=value)
    log = {"scale": 10.0**best, "solves": len(cache), "tried": sorted(
        (10.0**key, value(key)) for key in cache)}  # fmt: skip
    return cache[best], 10.0**best, log


def search_cost_point(
    family: Any,
    solve_family: Callable[..., SolvedLMI[Any]],
    synthesis: Any,
    decay: float,
    executor: Executor | None,
) -> tuple[Any, SolvedLMI[Any], dict[str, Any]]:
    """The point and scale of smallest certified bound: (family at its scale, solved, log).

    A given point: only the scale is searched. ``"search"``: the scale at the search's start
    (alpha = 1, clipped to the box; when nothing is certified there, the start is the point of
    the feasibility search of Remark 2), then a compass search in log10 of the point for the
    smallest bound at that scale (the moves and steps of Remark 2's search), then the scale
    again at the point found.
    """

    def solve_at(point: tuple[float, ...], scale: float) -> SolvedLMI[Any]:
        return solve_family(at_scale(family, scale), point, observer_decay=decay)

    def scale_then_sigma(point: tuple[float, ...], start: float = 1.0) -> tuple[Any, float]:
        """The scale at `point`, then (for a family whose cost uses (G6)) its sigma."""
        nonlocal family
        solved, scale, log["scale_search"] = search_scale(functools.partial(solve_at, point), start)
        if getattr(family, "cost_sigma", False):
            scaled = at_scale(family, scale)
            solved, sigma, log["sigma_search"] = search_scale(
                lambda sg: solve_family(at_sigma(scaled, sg), point, observer_decay=decay),
                family.options.cost.sigma,
                "sigma of (G6)",
            )
            family = at_sigma(family, sigma)
        return solved, scale

    lo, hi = (math.log10(b) for b in synthesis.search_box)
    point = synthesis.point
    log: dict[str, Any] = {}
    if point == "search":
        point = tuple(10.0 ** min(max(0.0, lo), hi) for _ in range(family.point_size))
    try:
        solved, scale = scale_then_sigma(point)
    except InfeasibleLMIError:
        if synthesis.point != "search":
            raise
        plain = type(family)(family.data, replace(family.options, cost=None))
        found, log["feasibility"] = search_point(
            functools.partial(solve_family, plain), synthesis.search_box, decay, plain, executor
        )
        point = found.alpha
        solved, scale = scale_then_sigma(point)
    if synthesis.point == "search" and family.point_size:
        search = compass_search(
            functools.partial(_solve_log_point, solve_family, at_scale(family, scale), decay),
            certified_cost,
            tuple(math.log10(a) for a in point),
            (lo, hi),
            first_step=SEARCH_FIRST_STEP,
            last_step=SEARCH_LAST_STEP,
            executor=executor,
        )
        log["point"] = {
            "objective": "certified E[J] (G7)",
            "solves": len(search.evaluations),
            "rounds": search.rounds,
        }
        solved, scale = scale_then_sigma(search.result.alpha, start=scale)
    return at_scale(family, scale), solved, log


def _solve_log_point(
    solve_family: Callable[..., SolvedLMI[Any]],
    family: Any,
    decay: float,
    point: tuple[float, ...],
) -> SolvedLMI[Any]:
    """The solve at the point 10**point (picklable parts: an executor's worker runs it)."""
    return solve_family(family, tuple(10.0**c for c in point), observer_decay=decay)


def lqr_abscissa(data: Theorem1Data, Q: NDArray, R: NDArray) -> float | None:
    """max Re eig of lqr's delay-free loop A + Ad - B K_lqr, ``control.lqr(A + Ad, B, Q, R)``
    (None when lqr has no solution, e.g. an undetectable Q)."""
    try:
        K, _, _ = ct.lqr(data.A + data.Ad, data.B, Q, R)
    except Exception:  # lqr's refusals vary (ControlArgument, LinAlgError, ...)
        return None
    return float(np.max(np.linalg.eigvals(data.A + data.Ad - data.B @ K).real))


def warn_if_slow_loop(data: Theorem1Data, K: NDArray, Q: NDArray, R: NDArray) -> None:
    """The SlowLoopWarning: the design's delay-free loop over 10 times slower than lqr's."""
    reference = lqr_abscissa(data, Q, R)
    loop = float(np.max(np.linalg.eigvals(data.A + data.Ad + data.B @ K).real))
    if reference is None or not reference < 0 or loop <= reference / SLOW_LOOP_RATIO:
        return
    warn_user(
        f"the certified loop's slowest mode (max Re eig(A + Ad + B K) = {loop:.3g}) is more "
        f"than {SLOW_LOOP_RATIO:g} times slower than lqr's with the same weights (max Re "
        f"eig(A + Ad - B K_lqr) = {reference:.3g}): the state decays on a time scale of "
        f"{-1 / loop if loop < 0 else math.inf:.3g} s; objective='cost' minimises a bound on "
        "lqr's cost, or give decay_rate",
        SlowLoopWarning,
    )
