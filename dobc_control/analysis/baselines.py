r"""The baseline without disturbance observer: a robust H-infinity state feedback u = K x.

:func:`robust_state_feedback` treats d as an unknown L2 signal (no disturbance model) and solves
the delay-independent bounded-real LMI of :mod:`dobc_control.lmi.brl.model` (the counterpart of (14)
without the observer), its answer checked with numpy (:mod:`dobc_control.lmi.brl.check`) before
it is believed, as the design of Theorem 1 is. The harmonic steady state that compares it with
the DOBC is in :mod:`dobc_control.analysis.harmonic`.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validation import positive_number, require_model
from ..design import ControllerObserver
from ..exceptions import InfeasibleLMIError
from ..lmi.brl.check import (
    RobustFeedbackReport,
    check_weight,
    robust_feedback_lmi_matrix,
    verify_robust_feedback,
)
from ..lmi.brl.model import brl_size, build_brl_problem, certificate_at
from ..lmi.core.size import DEFAULT_MEMORY_LIMIT
from ..lmi.core.solve import read_values, solve_lmi, solve_problem
from ..systems import ExosystemDisturbance, PicklableStateSpace, UncertainDelaySystem

__all__ = [
    "RobustFeedback",
    "RobustFeedbackReport",
    "robust_feedback_lmi_matrix",
    "robust_state_feedback",
    "verify_robust_feedback",
]

# Relative slack on gamma above the solver's infimum at which a strict certificate is sought,
# multiplied by 10 on each retry: the infimum itself is only a non-strict point.
_SLACK_RETRIES = 4


@dataclass(eq=False)
class RobustFeedback:
    """A robust H-infinity state feedback u = K x, certified by the bounded-real LMI.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        The gain, K = Y X^-1.
    gamma : float
        The certified bound: ||z||_L2 < gamma ||d||_L2 for every delay with (2) and every
        admissible F(t), z = x (or (x, rho u) with a control weight).
    controller : control.StateSpace
        The static gain u = K x, inputs the plant's state labels, outputs its input labels.
    certificate : dict
        ``X, Y, P1_bar, epsilon, gamma`` (epsilon is None without uncertainty).
    report : RobustFeedbackReport
        The independent numpy check of the LMI at the certificate.
    control_weight : float
        rho of the performance output.
    gamma_min : float or None
        The solver's (non-strict) infimum of gamma, when gamma was minimised.
    bound_active : bool
        Whether an unknown reached the norm bound at the infimum: then gamma_min (and K) are
        set by ``bound`` rather than by the plant. False does not mean a moderate gain: the
        infimum can also be approached with X tending to singular (z = (x, rho u) with an
        unstable plant), which gives a large K = Y X^-1 within the bound.
    solver : dict
        Solver name, statuses, levels, times.

    See Also
    --------
    robust_state_feedback : computes it.
    verify_robust_feedback : checks a certificate with numpy.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> baseline = dc.robust_state_feedback(fighter.plant(), gamma=1.0)
    >>> baseline.K.shape, bool(baseline.report.feasible)
    ((2, 3), True)
    """

    K: NDArray
    gamma: float
    controller: PicklableStateSpace
    certificate: dict[str, Any]
    report: RobustFeedbackReport = field(repr=False)
    control_weight: float = 0.0
    gamma_min: float | None = None
    bound_active: bool = False
    solver: dict[str, Any] = field(default_factory=dict)

    def as_design(
        self, plant: UncertainDelaySystem, exo: ExosystemDisturbance
    ) -> ControllerObserver:
        """This gain as a :class:`ControllerObserver` (L = 0, no compensation) for simulation.

        The observer is kept only so that the composite loop has the usual shape: with L = 0 and
        ``compensate=False`` it does not act on the plant.
        """
        q = exo.nstates
        n = plant.nstates
        return ControllerObserver.from_gains(
            plant,
            exo,
            self.K,
            np.zeros((q, n)),
            compensate=False,
            # No max_eig: that attribute belongs to (14), which this gain was not built on.
            solver=dict(self.solver, baseline="robust_state_feedback", gamma=self.gamma),
        )

    def __str__(self) -> str:
        lines = [
            "RobustFeedback (delay-independent bounded-real LMI, no observer)",
            f"gamma = {self.gamma:.6g} (control weight rho = {self.control_weight:g})",
        ]
        if self.gamma_min is not None:
            lines.append(
                f"solver's infimum gamma_min = {self.gamma_min:.6g}"
                + ("  [set by the norm bound on the unknowns]" if self.bound_active else "")
            )
        lines.append(f"max_eig (largest eigenvalue of the LMI, numpy) = {self.report.max_eig:+.6g}")
        lines += ["K ="] + ["    " + s for s in np.array2string(self.K, precision=6).splitlines()]
        return "\n".join(lines)


def robust_state_feedback(
    plant: UncertainDelaySystem,
    *,
    gamma: float | None = None,
    control_weight: float = 0.0,
    solver: str = "clarabel",
    bound: float = 1e4,
    gamma_slack: float = 1e-4,
    solver_options: Mapping[str, Any] | None = None,
    memory_limit: float = DEFAULT_MEMORY_LIMIT,
) -> RobustFeedback:
    r"""Robust H-infinity state feedback u = K x without observer (the baseline of Theorem 1).

    Solves the delay-independent bounded-real LMI of :mod:`dobc_control.lmi.brl.model`: for every
    delay with (2) and every admissible F(t) of (3)-(4), the loop is asymptotically stable and
    :math:`\|z\|_{L_2} < \gamma \|d\|_{L_2}`, z = x (or (x, rho u)).

    With ``gamma=None`` two solves: the infimum of gamma^2 over the non-strict LMI, then a strict
    certificate at gamma = (1 + gamma_slack) times the infimum (the slack grows tenfold on each
    of up to three retries). With a given ``gamma``, one solve for a strict certificate at it.
    Either way the certificate is checked with numpy (:func:`verify_robust_feedback`).

    Parameters
    ----------
    plant : UncertainDelaySystem
        The plant (1)-(4); d enters as B (u + d).
    gamma : float, optional
        A target bound instead of the minimum; well posed with moderate gains where the minimum
        is not (see the caveat in :mod:`dobc_control.lmi.brl.model`).
    control_weight : float
        rho >= 0: the performance output is z = (x, rho u). Default 0, z = x, the state alone.
    solver : str
        ``"clarabel"`` (through the PICOS bridge) or an SDP solver PICOS knows.
    bound : float
        Bound on the Frobenius norm of every unknown (X, Y, P1_bar, epsilon); it keeps the
        problem bounded and, where the infimum needs an unbounded gain, sets the minimum found.
    gamma_slack : float
        Relative slack above the infimum at which the strict certificate is sought.
    solver_options : mapping, optional
        Passed to the solver.
    memory_limit : float
        Refuse, before building it, an LMI whose estimated solver memory exceeds this many
        bytes (:mod:`dobc_control.lmi.core.size`). Default 4 GiB.

    Returns
    -------
    RobustFeedback

    Raises
    ------
    ValueError
        Bad input.
    DesignError
        The LMI is too large for `memory_limit`.
    InfeasibleLMIError
        No strict certificate: the plant cannot be robustly stabilised by this LMI (or not at the
        given gamma).

    See Also
    --------
    verify_robust_feedback : the numpy check of its certificate.
    dobc_design : the DOBC it is the baseline of.
    harmonic_steady_state : the oscillation it leaves under a harmonic d.

    Examples
    --------
    >>> from dobc_control.examples import fighter
    >>> from dobc_control.analysis.baselines import robust_state_feedback
    >>> baseline = robust_state_feedback(fighter.plant(), gamma=1.0)
    >>> bool(baseline.report.feasible)
    True
    """
    require_model(plant, UncertainDelaySystem, "plant")
    rho = check_weight(control_weight)
    bound = positive_number(bound, "bound")
    slack = positive_number(gamma_slack, "gamma_slack")
    brl_size(plant, control_weight=rho).check(
        positive_number(memory_limit, "memory_limit"), "the bounded-real LMI"
    )
    options = dict(solver_options or {})
    info: dict[str, Any] = {"name": solver}
    start = time.perf_counter()
    gamma_min = None
    bound_active = False
    if gamma is None:
        gamma_min, bound_active, info["phase1"] = _infimum(plant, rho, bound, solver, options)
        # A zero infimum (perfect rejection is only approached) still needs a positive target.
        base = max(gamma_min, 1e-6)
        targets = [base * (1 + slack * 10**k) for k in range(_SLACK_RETRIES)]
    else:
        targets = [positive_number(gamma, "gamma")]
    certificate, report, attempts = _phase2(plant, rho, bound, targets, solver, options)
    info["phase2"] = attempts
    info["time"] = time.perf_counter() - start
    if certificate is None or report is None:
        last = attempts[-1]
        raise InfeasibleLMIError(
            "no strictly feasible point of the bounded-real LMI passed the numpy check at gamma = "
            + ", ".join(f"{a['gamma']:.6g}" for a in attempts),
            status=last.get("status", ""),
            t=last.get("t"),
        )
    K = report.K
    n, m = plant.B.shape
    controller = PicklableStateSpace(
        np.zeros((0, 0)),
        np.zeros((0, n)),
        np.zeros((m, 0)),
        K,
        inputs=list(plant.state_labels),
        outputs=list(plant.input_labels),
        name="robust_state_feedback",
    )
    return RobustFeedback(
        K=K,
        gamma=certificate["gamma"],
        controller=controller,
        certificate=certificate,
        report=report,
        control_weight=rho,
        gamma_min=gamma_min,
        bound_active=bound_active,
        solver=info,
    )


def _phase2(
    plant: Any,
    rho: float,
    bound: float,
    targets: list[float],
    solver: str,
    options: dict[str, Any],
) -> tuple[dict[str, Any] | None, Any, list[dict[str, Any]]]:
    """The bounded-real LMI at each target gamma in turn, until one passes the numpy check:
    (certificate, report, the attempts' records); (None, None, ...) when none does."""
    attempts = []
    for target in targets:
        model = build_brl_problem(plant, control_weight=rho, bound=bound, gamma=target)
        solved = solve_lmi(
            model.problem,
            model.unknowns,
            model.level,
            functools.partial(_check_at, plant, rho, target),
            solver=solver,
            options=options,
            lmi="the bounded-real LMI",
        )
        solved.info["gamma"] = target
        attempts.append(solved.info)
        try:
            report = solved.verified()
        except InfeasibleLMIError:
            continue
        solved.info["numpy_max_eig"] = report.max_eig
        return certificate_at(solved.certificate, target), report, attempts
    return None, None, attempts


def _infimum(
    plant: UncertainDelaySystem, rho: float, bound: float, solver: str, options: dict[str, Any]
) -> tuple[float, bool, dict[str, Any]]:
    """Phase 1: the infimum of gamma over the non-strict LMI, and whether the bound is active."""
    model = build_brl_problem(plant, control_weight=rho, bound=bound, gamma=None)
    phase1 = solve_problem(model.problem, solver, options)
    g_value = float(model.gamma2.np) if phase1["ok"] and model.gamma2.value is not None else None
    if g_value is None or not math.isfinite(g_value):
        raise InfeasibleLMIError(
            "the bounded-real LMI has no solution: no gain K robustly stabilises the plant "
            "with this functional",
            status=phase1.get("status", ""),
        )
    values = read_values(model.unknowns)
    bound_active = any(float(np.linalg.norm(v)) >= 0.99 * bound for v in values.values())
    return math.sqrt(max(g_value, 0.0)), bound_active, phase1


def _check_at(
    plant: UncertainDelaySystem, rho: float, gamma: float, values: Mapping[str, Any]
) -> RobustFeedbackReport:
    """The numpy check of the bounded-real LMI at read-back values and the target gamma."""
    return verify_robust_feedback(plant, certificate_at(dict(values), gamma), rho)
