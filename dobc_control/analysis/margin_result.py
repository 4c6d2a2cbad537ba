"""The record of a certified margin (:func:`~dobc_control.uncertainty_margin`,
:func:`~dobc_control.delay_rate_margin`, :func:`~dobc_control.max_delay`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..design import ControllerObserver


@dataclass(eq=False)
class MarginResult:
    """The largest parameter value at which (14) was certified, and the bisection's bracket.

    Attributes
    ----------
    parameter : str
        ``"uncertainty scale"``, ``"tau_rate"`` or ``"tau_max"``.
    value : float
        The largest value at which the LMI ((14), or (S11) for ``"tau_max"``) was certified
        (the bracket's low end).
    bracket : tuple of float
        (lo, hi): (14) certified at lo; at hi either shown not certifiable (``hi_infeasible``) or
        the end of the range (s_max feasible gives hi = inf; for tau_rate, hi = 1 is excluded
        by (2)).
    hi_infeasible : bool
        Whether a solve at hi failed to certify (14).
    solves : int
        Number of calls of :func:`dobc_design` (each one LMI solve at a fixed alpha; with
        ``alpha="search"`` each is a search).
    design : ControllerObserver
        The design certified at `value`.
    history : list of (float, bool, float or None)
        Each tried value, whether it was certified, and the solver's level t.
    time : float
        Wall time in seconds.
    lmi_solves : int
        Number of LMI solves in all (each search's solves counted; failed searches included).
    lmi : str
        The LMI whose feasibility was bisected, ``"(14)"`` or ``"(S11)"``.
    rounds : int
        Rounds of designs: equal to `solves` for the serial bisection; with an executor each
        round's designs run at once (:func:`~dobc_control.parallel.k_section`).
    observer_decay : float
        The observer decay beta of `design` (every eigenvalue of W + L B V has real part below
        -beta); for :func:`max_delay` with the automatic decay, the one chosen at `value`.
    observer_solves : int
        LMI solves of the automatic observer decay at `value` (not in `lmi_solves`).
    strategy : str
        How the bound was searched: ``"bisection"`` or ``"warm"`` (:func:`max_delay`).

    See Also
    --------
    uncertainty_margin, delay_rate_margin, max_delay : return it.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> margin = dc.delay_rate_margin(fighter.plant(), fighter.exosystem(), tol=0.05)
    >>> margin.parameter, margin.lmi, margin.bracket[0] == margin.value
    ('tau_rate', '(14)', True)
    """

    parameter: str
    value: float
    bracket: tuple[float, float]
    hi_infeasible: bool
    solves: int
    design: ControllerObserver = field(repr=False)
    history: list[tuple[float, bool, float | None]] = field(default_factory=list, repr=False)
    time: float = 0.0
    lmi_solves: int = 0
    lmi: str = "(14)"
    rounds: int = 0
    observer_decay: float = 0.0
    observer_solves: int = 0
    strategy: str = "bisection"

    @property
    def cap_reached(self) -> bool:
        """True when the upper end of the range was itself certified: the margin is at least
        `value`, and a larger range might certify more."""
        return math.isinf(self.bracket[1])

    def __str__(self) -> str:
        lo, hi = self.bracket
        end = "not certifiable" if self.hi_infeasible else "end of range"
        text = (
            f"{self.parameter} margin of {self.lmi}: {self.value:.6g} (bracket [{lo:.6g}, "
            f"{hi:.6g}], hi {end}; {self.solves} designs, {self.lmi_solves} LMI solves, "
            f"{self.time:.2f} s; observer decay {self.observer_decay:.3g}"
        )
        if self.observer_solves:
            text += f", chosen by {self.observer_solves} more solves"
        text += ")"
        if self.cap_reached:
            text += "; the cap was reached: certified at the cap itself"
        return text
