"""An independent check of the bounded-real LMI at given matrices, with numpy only (never PICOS).

The LMI and its derivation are in :mod:`.brl`, which writes it as PICOS expressions for the
solver; this module writes the same blocks as numpy arithmetic for the check, as
:mod:`.certificate` does for (14). A robust state feedback is trusted only when this check says
the matrix is negative definite and X, P1_bar, epsilon are positive.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..._validation import as_matrix, finite_number, require_model
from ...systems import UncertainDelaySystem

__all__ = [
    "CERTIFICATE_KEYS",
    "RobustFeedbackReport",
    "robust_feedback_lmi_matrix",
    "verify_robust_feedback",
]

#: Keys of a certificate of the bounded-real LMI.
CERTIFICATE_KEYS = ("X", "Y", "P1_bar", "epsilon", "gamma")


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
    violated_blocks : list of str
        What fails: ``"LMI"`` when the matrix is not negative definite, ``"X > 0"``, ... .
    """

    feasible: bool
    max_eig: float
    positive: dict[str, float]
    matrix: NDArray = field(repr=False)
    K: NDArray | None = field(default=None, repr=False)
    violated_blocks: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        verdict = "satisfies" if self.feasible else "violates"
        lines = [
            f"Certificate {verdict} the bounded-real LMI: largest eigenvalue {self.max_eig:+.6g}"
        ]
        lines += [f"  min eig {k}: {v:+.6g}" for k, v in self.positive.items()]
        return "\n".join(lines)


def robust_feedback_lmi_matrix(
    plant: UncertainDelaySystem,
    certificate: Mapping[str, Any],
    control_weight: float = 0.0,
) -> NDArray:
    """The matrix of the bounded-real LMI (:mod:`.brl`) at given unknowns, with numpy only.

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
    require_model(plant, UncertainDelaySystem, "plant")
    rho = check_weight(control_weight)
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

    See Also
    --------
    robust_state_feedback : solves the LMI checked here.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> baseline = dc.robust_state_feedback(fighter.plant(), gamma=1.0)
    >>> bool(dc.verify_robust_feedback(fighter.plant(), baseline.certificate).feasible)
    True
    """
    M = robust_feedback_lmi_matrix(plant, certificate, control_weight)
    c = _certificate_values(plant, certificate)
    positive = {key: float(np.linalg.eigvalsh(c[key])[0]) for key in ("X", "P1_bar")}
    if plant.has_uncertainty:
        positive["epsilon"] = float(c["epsilon"])
    max_eig = float(np.linalg.eigvalsh(M)[-1])
    feasible = max_eig < 0 and all(v > 0 for v in positive.values())
    K = np.linalg.solve(c["X"].T, c["Y"].T).T if positive["X"] > 0 else None
    violated = (["LMI"] if not max_eig < 0 else []) + [
        f"{key} > 0" for key, value in positive.items() if not value > 0
    ]
    return RobustFeedbackReport(
        feasible=feasible,
        max_eig=max_eig,
        positive=positive,
        matrix=M,
        K=K,
        violated_blocks=violated,
    )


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


def check_weight(value: Any) -> float:
    rho = finite_number(value, "control_weight")
    if rho < 0:
        raise ValueError(f"control_weight must be >= 0; got {rho:g}")
    return rho
