r"""Baselines without disturbance observer, and the harmonic steady state of a loop.

Two tools that put the DOBC of Theorem 1 in context:

* :func:`robust_state_feedback`, the robust H-infinity state feedback u = K x that treats d as an
  unknown L2 signal (no disturbance model), from a delay-independent bounded-real LMI that is the
  counterpart of (14) without the observer;
* :func:`harmonic_steady_state` and :func:`steady_state_amplitude`, the persistent error of a loop
  driven by a harmonic d, from the frequency response of the delay system.

The bounded-real LMI
====================

Plant (1)-(4) with u = K x, d an L2 disturbance and the performance output

.. math:: z = C_z x, \qquad C_z = \begin{bmatrix} I_n \\ \rho K \end{bmatrix}

(:math:`\rho` = ``control_weight``; z = x when :math:`\rho = 0`). With
:math:`\bar A = A + BK` the closed loop is

.. math:: \dot x = (\bar A + \Delta A) x + (A_d + \Delta A_d) x_\tau + B d,
          \qquad x_\tau = x(t - \tau(t)).

**Functional.** The paper's (15) without the observer part,
:math:`V = x^T P x + \int_{t-\tau(t)}^{t} x^T(s) P_1 x(s)\,ds` with :math:`P, P_1 > 0`. Along the
trajectories, since :math:`\dot\tau \le \tau_D` (2) and :math:`P_1 > 0`,

.. math:: \dot V \le 2 x^T P [(\bar A + \Delta A) x + (A_d + \Delta A_d) x_\tau + B d]
          + x^T P_1 x - (1 - \tau_D) x_\tau^T P_1 x_\tau .

**Performance.** If :math:`\dot V + z^T z - \gamma^2 d^T d < 0` for every non-zero
:math:`\eta = (x, x_\tau, d)`, integrating from a zero initial function (V(0) = 0,
V(infinity) >= 0) gives :math:`\|z\|_{L_2} < \gamma \|d\|_{L_2}`, and with d = 0 it gives
:math:`\dot V < 0`: asymptotic stability for every delay with (2), of any size (delay-independent),
and for every admissible F(t). In :math:`\eta` coordinates
:math:`\dot V + z^T z - \gamma^2 d^T d \le \eta^T (\Omega_0 + \Psi F \bar E + \bar E^T F^T \Psi^T)
\eta` with

.. math::

    \Omega_0 = \begin{bmatrix}
        P\bar A + \bar A^T P + P_1 + C_z^T C_z & P A_d & P B \\
        A_d^T P & -(1 - \tau_D) P_1 & 0 \\
        B^T P & 0 & -\gamma^2 I_m
    \end{bmatrix}, \quad
    \Psi = \begin{bmatrix} P D \\ 0 \\ 0 \end{bmatrix}, \quad
    \bar E = \begin{bmatrix} E_1 & E_2 & 0 \end{bmatrix},

because :math:`2x^T P \Delta A x + 2 x^T P \Delta A_d x_\tau = 2 x^T P D F (E_1 x + E_2 x_\tau)`
by (3).

**Uncertainty.** Lemma 1 (5) with :math:`X \to \Psi^T`, :math:`Y \to F \bar E` and a scalar
:math:`\varepsilon > 0`, then :math:`F^T F \le I` (4):
:math:`\Psi F \bar E + \bar E^T F^T \Psi^T \le \varepsilon \Psi\Psi^T
+ \varepsilon^{-1} \bar E^T \bar E`. The paper bounds the E1 and E2 terms separately with
alpha_1, alpha_2 (22)-(23); one epsilon for the stacked :math:`\bar E` is enough because the same
F multiplies both, and by Petersen's lemma it loses nothing: the inequality holds for every
:math:`\|F\| \le 1` exactly when some :math:`\varepsilon > 0` gives
:math:`\Omega_0 + \varepsilon \Psi\Psi^T + \varepsilon^{-1} \bar E^T \bar E < 0`.

**Congruence.** As in the paper, multiply by :math:`T = \mathrm{diag}(X, X, I_m)` on both sides
with :math:`X = P^{-1}`, :math:`Y = K X`, :math:`\bar P_1 = X P_1 X`. Block by block:

* (1,1): :math:`X(P\bar A + \bar A^T P)X = AX + BY + XA^T + Y^TB^T`;
  :math:`X P_1 X = \bar P_1`; :math:`X C_z^T C_z X = X X + \rho^2 Y^T Y`;
  :math:`\varepsilon X P D D^T P X = \varepsilon D D^T`;
* (1,2): :math:`X P A_d X = A_d X`; (1,3): :math:`X P B = B`;
* (2,2): :math:`-(1 - \tau_D)\bar P_1`; (3,3): :math:`-\gamma^2 I_m`;
* :math:`T \bar E^T \bar E T = G G^T` with :math:`G = [X E_1^T; X E_2^T; 0]`.

**Schur complement** of the three quadratic terms :math:`\varepsilon^{-1} G G^T`, :math:`X X` and
:math:`\rho^2 Y^T Y` gives the LMI in :math:`(X, Y, \bar P_1, \varepsilon, \gamma^2)`

.. math::

    \mathcal M = \begin{bmatrix}
        \Pi_{11} & A_d X & B & X E_1^T & X & \rho Y^T \\
        X A_d^T & (\tau_D - 1)\bar P_1 & 0 & X E_2^T & 0 & 0 \\
        B^T & 0 & -\gamma^2 I_m & 0 & 0 & 0 \\
        E_1 X & E_2 X & 0 & -\varepsilon I_r & 0 & 0 \\
        X & 0 & 0 & 0 & -I_n & 0 \\
        \rho Y & 0 & 0 & 0 & 0 & -I_m
    \end{bmatrix} < 0, \qquad X > 0,\; \bar P_1 > 0,\; \varepsilon > 0,

    \Pi_{11} = AX + BY + XA^T + Y^TB^T + \bar P_1 + \varepsilon D D^T,

with K = Y X^-1. Compared with (14): :math:`\Pi_{11}` is :math:`\Lambda_{11}` without the
Leibniz-Newton weights :math:`\bar Q_1` (the baseline's functional has no such terms) and with
one epsilon for alpha_1 + alpha_2; the (2,2) block is :math:`\Lambda_{33}` without
:math:`\bar Q_2`; the B column takes the place of BV (d enters directly instead of through the
observer error V e); the last two columns are the performance output. The last row and column are
dropped when :math:`\rho = 0`, the epsilon row and column when the plant has no uncertainty.
tau_max does not enter: the bound holds for every delay size.

**A caveat on the optimum.** d enters through B, the control's own channel (matched disturbance).
For the delay-free nominal loop the infimum of gamma over K is then 0 when z = x (a high gain
rejects d: almost disturbance decoupling) and equals :math:`\rho` when z = (x, rho u) and
:math:`A` is unstable (u tends to -d, so z tends to -rho d); only for a stable A is it below
:math:`\rho`, namely :math:`\gamma_*^2 = \rho^2 g_0^2 / (\rho^2 + g_0^2)` with
:math:`g_0 = \|(sI - A)^{-1} B\|_\infty` (the DGKF Riccati test, see the tests). Wherever the
infimum is approached by an unbounded gain, the minimum found is set by ``bound``, the norm bound
on the unknowns; :attr:`RobustFeedback.bound_active` says so. Passing a target ``gamma`` instead
gives a well-posed design with moderate gains.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import picos
from numpy.typing import ArrayLike, NDArray

from .._validation import as_matrix, finite_number, positive_number
from ..design import ControllerObserver
from ..exceptions import InfeasibleLMIError
from ..lmi.solve import solve_problem
from ..systems import ExosystemDisturbance, PicklableStateSpace, UncertainDelaySystem

__all__ = [
    "HarmonicSteadyState",
    "RobustFeedback",
    "RobustFeedbackReport",
    "delay_frequency_response",
    "harmonic_steady_state",
    "robust_feedback_lmi_matrix",
    "robust_state_feedback",
    "steady_state_amplitude",
    "verify_robust_feedback",
]

#: Keys of a certificate of the bounded-real LMI.
CERTIFICATE_KEYS = ("X", "Y", "P1_bar", "epsilon", "gamma")

# Relative slack on gamma above the solver's infimum at which a strict certificate is sought,
# multiplied by 10 on each retry: the infimum itself is only a non-strict point.
_SLACK_RETRIES = 4


@dataclass(frozen=True)
class RobustFeedbackReport:
    """Verdict on a certificate of the bounded-real LMI, recomputed with numpy.

    Attributes
    ----------
    feasible : bool
        The LMI matrix is negative definite and X, P1_bar, epsilon are positive.
    max_eig : float
        Largest eigenvalue of the LMI matrix (negative when feasible).
    positive : dict
        Smallest eigenvalue of X and P1_bar, and epsilon (when the plant has uncertainty).
    matrix : ndarray
        The LMI matrix.
    K : ndarray or None
        K = Y X^-1, when X is invertible.
    """

    feasible: bool
    max_eig: float
    positive: dict[str, float]
    matrix: NDArray = field(repr=False)
    K: NDArray | None = field(default=None, repr=False)

    def __str__(self) -> str:
        verdict = "satisfies" if self.feasible else "violates"
        lines = [
            f"Certificate {verdict} the bounded-real LMI: largest eigenvalue {self.max_eig:+.6g}"
        ]
        lines += [f"  min eig {k}: {v:+.6g}" for k, v in self.positive.items()]
        return "\n".join(lines)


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
            # No margin: that attribute is the margin of (14), which this gain was not built on.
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
        lines.append(f"margin (largest eigenvalue of the LMI, numpy) = {self.report.max_eig:+.6g}")
        lines += ["K ="] + ["    " + s for s in np.array2string(self.K, precision=6).splitlines()]
        return "\n".join(lines)


# -- the bounded-real LMI ---------------------------------------------------------------------


def robust_feedback_lmi_matrix(
    plant: UncertainDelaySystem,
    certificate: Mapping[str, Any],
    control_weight: float = 0.0,
) -> NDArray:
    """The matrix of the bounded-real LMI (module docstring) at given unknowns, with numpy only.

    Parameters
    ----------
    plant : UncertainDelaySystem
    certificate : mapping
        ``X, Y, P1_bar, gamma`` and ``epsilon`` (ignored without uncertainty).
    control_weight : float
        rho of the performance output z = (x, rho u).

    Returns
    -------
    ndarray
        The symmetric matrix; the certificate holds when it is negative definite.
    """
    _check_plant(plant)
    rho = _check_weight(control_weight)
    n, m = plant.B.shape
    c = _certificate_values(plant, certificate)
    X, Y, P1, eps, gamma = c["X"], c["Y"], c["P1_bar"], c["epsilon"], c["gamma"]
    A, Ad, B = plant.A, plant.Ad, plant.B
    pi11 = A @ X + B @ Y + X @ A.T + Y.T @ B.T + P1
    uncertain = plant.has_uncertainty
    if uncertain:
        pi11 = pi11 + eps * plant.Dunc @ plant.Dunc.T
    r = plant.E1.shape[0] if uncertain else 0
    sizes = [n, n, m, r, n, m if rho > 0 else 0]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    s = [slice(offsets[k], offsets[k + 1]) for k in range(len(sizes))]
    blocks = {
        (0, 0): pi11,
        (0, 1): Ad @ X,
        (0, 2): B,
        (0, 4): X,
        (1, 1): (plant.tau_rate - 1) * P1,
        (2, 2): -(gamma**2) * np.eye(m),
        (4, 4): -np.eye(n),
    }
    if uncertain:
        blocks.update({(0, 3): X @ plant.E1.T, (1, 3): X @ plant.E2.T, (3, 3): -eps * np.eye(r)})
    if rho > 0:
        blocks.update({(0, 5): rho * Y.T, (5, 5): -np.eye(m)})
    M = np.zeros((offsets[-1], offsets[-1]))
    for (i, j), block in blocks.items():
        M[s[i], s[j]] = block
        if i != j:
            M[s[j], s[i]] = block.T
    return 0.5 * (M + M.T)


def verify_robust_feedback(
    plant: UncertainDelaySystem,
    certificate: Mapping[str, Any],
    control_weight: float = 0.0,
) -> RobustFeedbackReport:
    """Check the bounded-real LMI at given matrices with numpy only, trusting no solver.

    Parameters
    ----------
    plant : UncertainDelaySystem
    certificate : mapping
        ``X, Y, P1_bar, epsilon, gamma`` (for example ``result.certificate``).
    control_weight : float
        rho of the performance output.

    Returns
    -------
    RobustFeedbackReport
    """
    M = robust_feedback_lmi_matrix(plant, certificate, control_weight)
    c = _certificate_values(plant, certificate)
    positive = {key: float(np.linalg.eigvalsh(c[key])[0]) for key in ("X", "P1_bar")}
    if plant.has_uncertainty:
        positive["epsilon"] = float(c["epsilon"])
    max_eig = float(np.linalg.eigvalsh(M)[-1])
    feasible = max_eig < 0 and all(v > 0 for v in positive.values())
    K = np.linalg.solve(c["X"].T, c["Y"].T).T if positive["X"] > 0 else None
    return RobustFeedbackReport(
        feasible=feasible, max_eig=max_eig, positive=positive, matrix=M, K=K
    )


@dataclass
class _BRLModel:
    problem: picos.Problem
    unknowns: dict[str, Any]
    level: Any
    gamma2: Any


def _build_brl(
    plant: UncertainDelaySystem, rho: float, bound: float, gamma: float | None
) -> _BRLModel:
    """The LMI of the module docstring in PICOS.

    ``gamma=None``: minimise gamma^2 subject to the non-strict LMI (phase 1, the infimum).
    ``gamma`` given: minimise t subject to M <= t I, X, P1_bar >= -t I, epsilon >= -t at that
    gamma, so that t < 0 is a strictly feasible point (phase 2, the certificate).
    """
    n, m = plant.B.shape
    C = picos.Constant
    A, Ad, B = C("A", plant.A), C("Ad", plant.Ad), C("B", plant.B)
    X = picos.SymmetricVariable("X", n)
    Y = picos.RealVariable("Y", (m, n))
    P1 = picos.SymmetricVariable("P1_bar", n)
    unknowns: dict[str, Any] = {"X": X, "Y": Y, "P1_bar": P1}
    g = picos.RealVariable("gamma2") if gamma is None else gamma**2
    t = None if gamma is None else picos.RealVariable("t")
    uncertain = plant.has_uncertainty

    pi11 = A * X + B * Y + X * A.T + Y.T * B.T + P1
    rows = [
        [pi11, Ad * X, B],
        [X * Ad.T, (plant.tau_rate - 1) * P1, 0],
        [B.T, 0, -g * np.eye(m)],
    ]
    if uncertain:
        eps = picos.RealVariable("epsilon")
        unknowns["epsilon"] = eps
        Dunc, E1, E2 = C("D", plant.Dunc), C("E1", plant.E1), C("E2", plant.E2)
        r = plant.E1.shape[0]
        rows[0][0] = pi11 + eps * (Dunc * Dunc.T)
        rows[0].append(X * E1.T)
        rows[1].append(X * E2.T)
        rows[2].append(0)
        rows.append([E1 * X, E2 * X, 0, -eps * np.eye(r)])
    for k, row in enumerate(rows):
        row.append(X if k == 0 else 0)
    rows.append([X] + [0] * (len(rows[0]) - 2) + [-np.eye(n)])
    if rho > 0:
        for k, row in enumerate(rows):
            row.append(rho * Y.T if k == 0 else 0)
        rows.append([rho * Y] + [0] * (len(rows[0]) - 2) + [-np.eye(m)])
    M = picos.block(rows)

    problem = picos.Problem()
    if gamma is None:
        problem.set_objective("min", g)
        problem.add_constraint(M << 0)
        problem.add_constraint(X >> 0)
        problem.add_constraint(P1 >> 0)
        if uncertain:
            problem.add_constraint(unknowns["epsilon"] >= 0)
        problem.add_constraint(g <= bound)
    else:
        problem.set_objective("min", t)
        problem.add_constraint(M << t * picos.I(M.shape[0]))
        problem.add_constraint(X >> -t * picos.I(n))
        problem.add_constraint(P1 >> -t * picos.I(n))
        if uncertain:
            problem.add_constraint(unknowns["epsilon"] >= -t)
    for var in unknowns.values():
        problem.add_constraint(abs(var) <= bound)
    return _BRLModel(problem=problem, unknowns=unknowns, level=t, gamma2=g)


def robust_state_feedback(
    plant: UncertainDelaySystem,
    *,
    gamma: float | None = None,
    control_weight: float = 0.0,
    solver: str = "clarabel",
    bound: float = 1e4,
    gamma_slack: float = 1e-4,
    solver_options: Mapping[str, Any] | None = None,
) -> RobustFeedback:
    r"""Robust H-infinity state feedback u = K x without observer (the baseline of Theorem 1).

    Solves the delay-independent bounded-real LMI derived in the module docstring: for every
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
        is not (see the caveat in the module docstring).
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

    Returns
    -------
    RobustFeedback

    Raises
    ------
    ValueError
        Bad input.
    InfeasibleLMIError
        No strict certificate: the plant cannot be robustly stabilised by this LMI (or not at the
        given gamma).

    Examples
    --------
    >>> from dobc_control.examples import fighter
    >>> from dobc_control.analysis.baselines import robust_state_feedback
    >>> baseline = robust_state_feedback(fighter.plant(), gamma=1.0)
    >>> bool(baseline.report.feasible)
    True
    """
    _check_plant(plant)
    rho = _check_weight(control_weight)
    bound = positive_number(bound, "bound")
    slack = positive_number(gamma_slack, "gamma_slack")
    options = dict(solver_options or {})
    info: dict[str, Any] = {"name": solver}
    start = time.perf_counter()
    gamma_min = None
    bound_active = False
    if gamma is None:
        model = _build_brl(plant, rho, bound, None)
        phase1 = solve_problem(model.problem, solver, options)
        info["phase1"] = phase1
        g_value = model.gamma2.value if phase1["ok"] else None
        if g_value is None or not math.isfinite(float(g_value)):
            raise InfeasibleLMIError(
                "the bounded-real LMI has no solution: no gain K robustly stabilises the plant "
                "with this functional",
                status=phase1.get("status", ""),
            )
        gamma_min = math.sqrt(max(float(g_value), 0.0))
        bound_active = any(
            float(np.linalg.norm(np.atleast_1d(np.array(v.value, dtype=float)))) >= 0.99 * bound
            for v in model.unknowns.values()
        )
        # A zero infimum (perfect rejection is only approached) still needs a positive target.
        base = max(gamma_min, 1e-6)
        targets = [base * (1 + slack * 10**k) for k in range(_SLACK_RETRIES)]
    else:
        targets = [positive_number(gamma, "gamma")]
    attempts = []
    certificate = report = None
    for target in targets:
        model = _build_brl(plant, rho, bound, target)
        phase2 = solve_problem(model.problem, solver, options)
        level = model.level.value if phase2["ok"] else None
        phase2.update(gamma=target, t=None if level is None else float(level))
        attempts.append(phase2)
        if level is None or not float(level) < 0:
            continue
        candidate = {
            key: np.array(v.value, dtype=float).reshape(v.shape)
            for key, v in model.unknowns.items()
        }
        candidate["epsilon"] = (
            float(candidate["epsilon"].item()) if "epsilon" in candidate else None
        )
        candidate["gamma"] = float(target)
        checked = verify_robust_feedback(plant, candidate, rho)
        phase2["numpy_max_eig"] = checked.max_eig
        if checked.feasible:
            certificate, report = candidate, checked
            break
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


# -- harmonic steady state ----------------------------------------------------------------------


def delay_frequency_response(
    A_cl: ArrayLike,
    B_d: ArrayLike,
    omega: float,
    *,
    Ad: ArrayLike | None = None,
    tau: float = 0.0,
) -> NDArray:
    r"""Frequency response of a delay system, :math:`G(j\omega)`.

    :math:`G(j\omega) = (j\omega I - A_{cl} - A_d e^{-j\omega\tau})^{-1} B_d`.

    The steady-state response of the stable delay system
    :math:`\dot x = A_{cl} x + A_d x(t - \tau) + B_d d` to :math:`d = \mathrm{Re}(\hat d
    e^{j\omega t})` is :math:`x = \mathrm{Re}(G(j\omega)\hat d e^{j\omega t})`: substitute the
    ansatz, the delay becomes the factor :math:`e^{-j\omega\tau}`.

    Parameters
    ----------
    A_cl : array_like, shape (N, N)
        Undelayed closed-loop matrix (for u = K x: A + B K).
    B_d : array_like, shape (N, m)
        Disturbance input matrix.
    omega : float
        Frequency in rad/s.
    Ad : array_like, shape (N, N), optional
        Delayed-state matrix (default zero).
    tau : float
        Constant delay >= 0.

    Returns
    -------
    ndarray, complex, shape (N, m)
    """
    A_cl = as_matrix(A_cl, "A_cl", (None, None))
    N = A_cl.shape[0]
    if A_cl.shape != (N, N):
        raise ValueError(f"A_cl must be square; got shape {A_cl.shape}")
    B_d = as_matrix(B_d, "B_d", (N, None))
    Ad = np.zeros((N, N)) if Ad is None else as_matrix(Ad, "Ad", (N, N))
    omega = finite_number(omega, "omega")
    tau = finite_number(tau, "tau")
    if tau < 0:
        raise ValueError(f"tau must be >= 0; got {tau:g}")
    char = 1j * omega * np.eye(N) - A_cl - Ad * np.exp(-1j * omega * tau)
    return np.linalg.solve(char, B_d.astype(complex))


def steady_state_amplitude(
    A_cl: ArrayLike,
    B_d: ArrayLike,
    omega: float,
    d_hat: ArrayLike | None = None,
    *,
    Ad: ArrayLike | None = None,
    tau: float = 0.0,
) -> NDArray:
    r"""Per-component steady-state amplitude :math:`|G(j\omega)\hat d|` under a harmonic d.

    For the stable loop :math:`\dot x = A_{cl} x + A_d x(t-\tau) + B_d d`,
    :math:`d = \mathrm{Re}(\hat d e^{j\omega t})`, every solution tends to
    :math:`\mathrm{Re}(G(j\omega)\hat d e^{j\omega t})` (:func:`delay_frequency_response`), whose
    components oscillate with amplitudes :math:`|(G(j\omega)\hat d)_i|`. The stability of the loop
    is not checked here (see :func:`harmonic_steady_state`).

    Parameters
    ----------
    A_cl, B_d, omega, Ad, tau
        As for :func:`delay_frequency_response`.
    d_hat : array_like, complex, shape (m,), optional
        Phasor of the disturbance; needed unless m = 1 (then 1, a unit cosine).

    Returns
    -------
    ndarray, shape (N,)
    """
    G = delay_frequency_response(A_cl, B_d, omega, Ad=Ad, tau=tau)
    return np.abs(G @ _phasor(d_hat, G.shape[1]))


@dataclass(frozen=True)
class HarmonicSteadyState:
    r"""The periodic steady state :math:`x(t) = \mathrm{Re}(\hat x e^{j\omega t})` of a loop.

    Attributes
    ----------
    omega, tau : float
        Frequency and constant delay.
    d_hat : ndarray, complex, shape (m,)
        Disturbance phasor, :math:`d = \mathrm{Re}(\hat d e^{j\omega t})`.
    x_hat : ndarray, complex, shape (n,)
        State phasor.
    response : ndarray, complex, shape (n, m)
        :math:`G(j\omega)` from d to x.
    compensated : bool
        Whether the loop is the DOBC composite loop (11)-(13) with the observer (8).
    """

    omega: float
    tau: float
    d_hat: NDArray
    x_hat: NDArray
    response: NDArray
    compensated: bool

    @property
    def amplitude(self) -> NDArray:
        """Amplitude of each state's oscillation, :math:`|\\hat x_i|`."""
        return np.abs(self.x_hat)

    @property
    def phase(self) -> NDArray:
        """Phase of each state's oscillation (rad), relative to :math:`e^{j\\omega t}`."""
        return np.angle(self.x_hat)

    @property
    def period(self) -> float:
        """2 pi / omega."""
        return 2 * math.pi / self.omega

    def evaluate(self, t: ArrayLike) -> NDArray:
        """The steady state x(t) at times `t`, shape (n, len(t))."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        return np.real(self.x_hat[:, None] * np.exp(1j * self.omega * times)[None, :])


def harmonic_steady_state(
    plant: UncertainDelaySystem,
    K: ArrayLike,
    omega: float,
    d_hat: ArrayLike | None = None,
    *,
    tau: float = 0.0,
    exo: ExosystemDisturbance | None = None,
    L: ArrayLike | None = None,
    check_stability: bool = True,
) -> HarmonicSteadyState:
    r"""Steady state of the nominal loop (F = 0, constant delay tau) under a harmonic d.

    Without `L`, the loop u = K x:
    :math:`\dot x = (A + BK) x + A_d x(t-\tau) + B d`, so
    :math:`\hat x = (j\omega I - A - BK - A_d e^{-j\omega\tau})^{-1} B \hat d`.

    With `L` (and `exo`), the DOBC loop (8), (11)-(13), on the state :math:`(x, \varsigma)` with
    :math:`u = (K + VL)x - V\varsigma`:

    .. math::

        \dot x &= (A + BK + BVL) x - BV\varsigma + A_d x_\tau + B d, \\
        \dot\varsigma &= (LA + LBK - WL) x + W\varsigma + L A_d x_\tau,

    (the L B V L terms of (8) cancel). This loop contains the exosystem's dynamics W (the
    observer's internal model): for an eigenvector :math:`Wv = j\omega v`, the pair
    :math:`x \equiv 0,\ \varsigma = v e^{j\omega t}` solves it with :math:`d = Vv e^{j\omega t}`,
    because then :math:`d - \hat d = V(v - \varsigma) e^{\cdot} = 0` and
    :math:`\dot\varsigma = W\varsigma`. So :math:`G(j\omega) V v = 0`: under the exosystem's own
    harmonic the steady-state error is zero, for every delay tau that keeps the loop stable, as
    the paper claims (section 6). A d_hat outside :math:`V\ker(W - j\omega I)` (a harmonic the
    exosystem cannot produce) is not rejected.

    Parameters
    ----------
    plant : UncertainDelaySystem
    K : array_like, shape (m, n)
        State-feedback gain (``design.K`` or ``baseline.K``).
    omega : float
        Frequency, rad/s.
    d_hat : array_like, complex, shape (m,), optional
        Disturbance phasor. Default: with `exo`, the exosystem's own harmonic at omega,
        :math:`V v` for the eigenvector :math:`Wv = j\omega v` scaled to a largest entry 1
        (omega must then be a simple eigenvalue frequency of W); otherwise 1 for m = 1.
    tau : float
        Constant delay >= 0.
    exo : ExosystemDisturbance, optional
        Needed with `L`; also gives the default d_hat.
    L : array_like, shape (q, n), optional
        Observer gain: the DOBC loop with compensation u = K x - d_hat.
    check_stability : bool
        Check that the loop is exponentially stable at tau (no steady state otherwise), using
        :func:`~dobc_control.analysis.roots.spectral_abscissa` for tau > 0.

    Returns
    -------
    HarmonicSteadyState

    Raises
    ------
    ValueError
        Bad input, or (`check_stability`) an unstable loop.
    """
    _check_plant(plant)
    n, m = plant.B.shape
    K = as_matrix(K, "K", (m, n))
    omega = finite_number(omega, "omega")
    tau = finite_number(tau, "tau")
    if tau < 0:
        raise ValueError(f"tau must be >= 0; got {tau:g}")
    if exo is not None:
        if not isinstance(exo, ExosystemDisturbance):
            raise ValueError(f"exo must be an ExosystemDisturbance; got {type(exo).__name__}")
        if exo.noutputs != m:
            raise ValueError(f"exo must have {m} outputs (the plant's inputs); got {exo.noutputs}")
    A, Ad, B = plant.A, plant.Ad, plant.B
    if L is None:
        A0, A1, Bd = A + B @ K, Ad, B
    else:
        if exo is None:
            raise ValueError("L needs exo: the observer (8) runs on the exosystem's W and V")
        W, V = exo.W, exo.V
        q = W.shape[0]
        L = as_matrix(L, "L", (q, n))
        A0 = np.block([[A + B @ K + B @ V @ L, -B @ V], [L @ A + L @ B @ K - W @ L, W]])
        A1 = np.block([[Ad, np.zeros((n, q))], [L @ Ad, np.zeros((q, q))]])
        Bd = np.vstack([B, np.zeros((q, m))])
    if check_stability:
        _check_loop_stable(A0, A1, tau, "K" if L is None else "K, L")
    if d_hat is None and exo is not None:
        d_hat = _exosystem_phasor(exo, omega)
    d_hat = _phasor(d_hat, m)
    G = delay_frequency_response(A0, Bd, omega, Ad=A1, tau=tau)[:n]
    return HarmonicSteadyState(
        omega=omega, tau=tau, d_hat=d_hat, x_hat=G @ d_hat, response=G, compensated=L is not None
    )


# -- helpers ------------------------------------------------------------------------------------


def _check_loop_stable(A0: NDArray, A1: NDArray, tau: float, name: str) -> None:
    if tau == 0:
        abscissa = float(np.max(np.linalg.eigvals(A0 + A1).real))
    else:
        from .roots import spectral_abscissa

        abscissa = spectral_abscissa(A0, A1, tau)
    if not abscissa < 0:
        raise ValueError(
            f"{name}: the closed loop is not exponentially stable at tau = {tau:g} (spectral "
            f"abscissa {abscissa:+.6g}), so it has no harmonic steady state"
        )


def _exosystem_phasor(exo: ExosystemDisturbance, omega: float) -> NDArray:
    """V v for the eigenvector W v = j omega v, scaled to a largest entry 1 (real where it is)."""
    W, V = exo.W, exo.V
    q = W.shape[0]
    _, sv, vh = np.linalg.svd(W - 1j * omega * np.eye(q))
    tol = 1e-9 * max(1.0, float(np.abs(W).max(initial=0.0)), abs(omega))
    null = vh[sv <= tol].conj().T if sv.size else np.zeros((q, 0))
    if null.shape[1] == 0:
        raise ValueError(
            f"omega = {omega:g} is not a frequency of the exosystem (j omega is not an eigenvalue "
            "of W); give d_hat"
        )
    if null.shape[1] > 1:
        raise ValueError(
            f"omega = {omega:g} is a multiple eigenvalue frequency of W ({null.shape[1]} "
            "independent harmonics), so the exosystem's harmonic is not unique; give d_hat"
        )
    d = V @ null[:, 0]
    if not np.any(np.abs(d) > tol):
        raise ValueError(f"omega = {omega:g}: V does not see the exosystem's mode; give d_hat")
    # The first of the largest entries becomes 1, so that ties (equal amplitudes on several
    # channels, as in the paper's example) give a reproducible phase reference.
    size = np.abs(d)
    return d / d[int(np.flatnonzero(size >= (1 - 1e-9) * size.max())[0])]


def _phasor(d_hat: ArrayLike | None, m: int) -> NDArray:
    if d_hat is None:
        if m != 1:
            raise ValueError(f"d_hat must be given for a disturbance with {m} channels")
        return np.ones(1, dtype=complex)
    try:
        value = np.array(d_hat, dtype=complex).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"d_hat must be a complex vector; got {d_hat!r}") from exc
    if value.size != m or not np.all(np.isfinite(value)):
        raise ValueError(f"d_hat must be a finite vector of length {m}; got {d_hat!r}")
    return value


def _certificate_values(plant: UncertainDelaySystem, certificate: Mapping[str, Any]) -> dict:
    n, m = plant.B.shape
    if not isinstance(certificate, Mapping):
        raise ValueError(
            f"certificate must be a mapping with keys {', '.join(CERTIFICATE_KEYS)}; "
            f"got {type(certificate).__name__}"
        )
    needed = ["X", "Y", "P1_bar", "gamma"] + (["epsilon"] if plant.has_uncertainty else [])
    missing = [key for key in needed if certificate.get(key) is None]
    if missing:
        raise ValueError(f"certificate is missing {', '.join(missing)}")
    values: dict[str, Any] = {
        "X": as_matrix(certificate["X"], "certificate['X']", (n, n)),
        "Y": as_matrix(certificate["Y"], "certificate['Y']", (m, n)),
        "P1_bar": as_matrix(certificate["P1_bar"], "certificate['P1_bar']", (n, n)),
        "gamma": finite_number(certificate["gamma"], "certificate['gamma']"),
        "epsilon": (
            finite_number(certificate["epsilon"], "certificate['epsilon']")
            if plant.has_uncertainty
            else None
        ),
    }
    for key in ("X", "P1_bar"):
        asym = float(np.abs(values[key] - values[key].T).max(initial=0.0))
        if asym > 1e-8 * max(1.0, float(np.abs(values[key]).max(initial=0.0))):
            raise ValueError(f"certificate[{key!r}] must be symmetric (asymmetry {asym:.3g})")
    return values


def _check_plant(plant: Any) -> None:
    if not isinstance(plant, UncertainDelaySystem):
        raise ValueError(f"plant must be an UncertainDelaySystem; got {type(plant).__name__}")


def _check_weight(value: Any) -> float:
    rho = finite_number(value, "control_weight")
    if rho < 0:
        raise ValueError(f"control_weight must be >= 0; got {rho:g}")
    return rho
