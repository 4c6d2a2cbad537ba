r"""The warm search of :func:`~dobc_control.max_delay`: a bisection that reuses its scalars and
brackets from the exact delay margin of its designs.

The plain bisection (``strategy="bisection"``) runs the whole scalar search of (S11) at every
tried bound h: about 17 solves a point, and a failed point costs the most, since the search
only gives up at its smallest step. Two facts of the theory page's section "Delay-dependent
DOBC synthesis" allow far fewer:

* **Monotone in h, at fixed scalars.** A certificate of (S11) at h and scalars
  :math:`(\varepsilon, \rho)` gives one at every :math:`h' < h` with the *same* scalars ("Monotone
  in h"). So the scalars that certified h are a good start for a larger h: each tried bound is
  solved first at the scalars of the bracket's certified low end (one solve), then at the
  moves of :data:`POLL_STEP` decades along each scalar that enters the LMI (a coarse grid
  around the last certificate, finer than the search's first step), and counted as refused
  when none of them certifies it.
* **Bracketing from the delay margin.** A design certified at h has a nominal loop
  :math:`\dot x = (A + BK)x + A_dx(t - \tau)` that is stable for every constant delay below its
  exact delay margin :math:`m(K) \ge h` (:func:`~dobc_control.analysis.delay_margin`). The
  next bound tried above a certified h is :math:`\min(\text{cap}, \max(m(K), 2h))`: a bound
  the certified gain itself could reach, and at least a doubling, until one is refused; the
  bisection then runs between the last certified and the first refused bound. (:math:`m(K)` is
  an upper bound on what *this* K can be certified for, not on what (S11) certifies with other
  gains: on the classic plant the searched design at h = 0.01 has m = 1.62, and (S11)
  certifies 2.0.)

Every value reported is certified (each design passes its numpy check), so the result is
sound whatever the path; the path only decides how close to the search's bound it gets.
Without uncertainty (S11) has no epsilon (its rows are absent), and only rho is moved.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ..lmi.core.data import Theorem1Data
from ..parallel import Section
from .delay_margins import delay_margin

__all__ = ["POLL_STEP", "active_scalars", "bracket_guess", "poll_points", "warm_section"]

#: The moves tried around the last certified scalars at a new bound, in decades.
POLL_STEP = 0.5


def bracket_guess(design: Any, h: float, cap: float) -> float:
    """The next bound to try above a certified h: min(cap, max(m(K), 2 h)), with m(K) the exact
    delay margin of the design's nominal loop (module docstring)."""
    data = design.family.data
    try:
        margin = delay_margin(data.A + data.B @ design.K, data.Ad, tau_max=cap)
    except ValueError:  # a loop not stable at tau = 0 numerically: no margin to go by
        margin = 0.0
    return min(cap, max(margin, 2.0 * h))


def active_scalars(plant: Any, exo: Any) -> tuple[int, ...]:
    """The scalars of (S11) that enter it: (epsilon, rho), or rho alone without uncertainty
    (the rows of epsilon are absent)."""
    return (0, 1) if Theorem1Data.from_models(plant, exo).has_uncertainty else (1,)


def poll_points(
    start: tuple[float, ...], active: tuple[int, ...], box: tuple[float, float]
) -> list[tuple[float, ...]]:
    """`start`, then its moves of +-POLL_STEP decades along each active scalar (in the box)."""
    points = [tuple(start)]
    lo, hi = (math.log10(b) for b in box)
    for i in active:
        for sign in (1.0, -1.0):
            moved = list(start)
            moved[i] = 10.0 ** min(max(math.log10(start[i]) + sign * POLL_STEP, lo), hi)
            if tuple(moved) not in points:
                points.append(tuple(moved))
    return points


def warm_section(
    probe: Callable[[float, tuple[float, ...] | None], Any],
    lo: float,
    cap: float,
    tol: float,
    guess: Callable[[Any, float], float],
    on_round: Callable[[list[Any]], object] | None = None,
) -> Section[Any]:
    """The serial warm search (module docstring): ``probe(h, start)`` is one tried bound from
    the scalars `start` (None: the first, from the search's own start), returning an attempt
    with ``certified`` and ``design``; `guess` gives the next bound above a certified one.

    Returns the same :class:`~dobc_control.parallel.Section` as the k-section: certified at
    ``lo``, refused at ``hi`` (``hi_failed``) or ended by the cap (``lo == hi == cap``).
    """
    evaluations: list[tuple[float, Any]] = []

    def run(h: float, start: tuple[float, ...] | None) -> Any:
        attempt = probe(h, start)
        evaluations.append((h, attempt))
        section.rounds += 1
        if on_round is not None:
            on_round([attempt])
        return attempt

    section: Section[Any] = Section(lo, cap, None, evaluations=evaluations)
    first = run(lo, None)
    section.lo_result = first
    if not first.certified:
        section.lo_passed, section.hi = False, lo
        return section
    while True:  # bracketing: up from the certified low end until a bound is refused
        h = guess(section.lo_result.design, section.lo)
        attempt = run(h, section.lo_result.design.scalars)
        if not attempt.certified:
            section.hi, section.hi_failed = h, True
            break
        section.lo, section.lo_result = h, attempt
        if h >= cap:
            section.hi = cap
            return section
    while section.hi - section.lo > tol:
        h = 0.5 * (section.lo + section.hi)
        attempt = run(h, section.lo_result.design.scalars)
        if attempt.certified:
            section.lo, section.lo_result = h, attempt
        else:
            section.hi = h
    return section
