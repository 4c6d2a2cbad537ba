r"""An independent check of the guaranteed-cost form (G11) of (S11), with numpy only.

The matrix of (S11) (:func:`~.check.delay_dependent_matrix`) bordered by the stage cost on the
rows of x against -I (G11); the functional's conditions (S5) with X > 0 (a gain bound is (G9):
||K||_2 recomputed from K = Y X^-1); and the bound (G10) recomputed from X, Q_bar, R_bar, P2:
:math:`V(0)/s = x_0^T(P + P(c_\tau\bar Q + c_h\bar R)P)x_0 + e_0^TP_2e_0` over s, exact for the
certificate (the sigma of (G6) is only the solver's device).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.cost import CostWeights, cost_columns, history_weights
from ..core.data import Theorem1Data
from ..theorem1.check import implied_gains
from ..theorem1.cost_check import CostReport
from .check import check_delay_dependent_certificate, delay_dependent_matrix

__all__ = ["check_dd_cost_certificate", "dd_cost_bound", "dd_cost_matrix"]


def dd_cost_matrix(
    data: Theorem1Data,
    scalars: tuple[float, float],
    certificate: Mapping[str, ArrayLike],
    weights: CostWeights,
    *,
    tau_max: float,
    tau_rate: float | None,
    decay_rate: float = 0.0,
) -> NDArray:
    """The matrix of (G11): (S11) bordered by :math:`G_x` on the rows of x against -I."""
    M, _ = delay_dependent_matrix(
        data, scalars, certificate, tau_max=tau_max, tau_rate=tau_rate, decay_rate=decay_rate
    )
    n, k = data.sizes[0], weights.columns
    X = np.asarray(certificate["X"], dtype=float)
    Y = np.asarray(certificate["Y"], dtype=float)
    G = np.zeros((M.shape[0], k))
    G[:n] = cost_columns(weights, X, Y)
    return np.block([[M, G], [G.T, -np.eye(k)]])


def dd_cost_bound(
    certificate: Mapping[str, ArrayLike],
    weights: CostWeights,
    *,
    tau_max: float,
    tau_rate: float | None,
    decay_rate: float = 0.0,
) -> tuple[NDArray, NDArray, NDArray]:
    """(P, P T P, P2) over s, T = c_tau Q_bar + c_h R_bar of (G10) (Q_bar = 0 for any rate)."""
    s = weights.scale
    P = np.linalg.inv(np.asarray(certificate["X"], dtype=float))
    c_tau, c_h = history_weights(tau_max, decay_rate, weights.tau0)
    T = c_h * np.asarray(certificate["R_bar"], dtype=float)
    if tau_rate is not None:
        T = T + c_tau * np.asarray(certificate["Q_bar"], dtype=float)
    return P / s, P @ T @ P / s, np.asarray(certificate["P2"], dtype=float) / s


def check_dd_cost_certificate(
    data: Theorem1Data,
    scalars: tuple[float, float],
    certificate: Mapping[str, ArrayLike],
    weights: CostWeights,
    *,
    tau_max: float,
    tau_rate: float | None,
    decay_rate: float = 0.0,
    gain_bound: float | None = None,
) -> CostReport:
    """Check (G11) with (S5) and (G9) at `certificate`, and recompute the bound (G10), (G12)."""
    delays = {"tau_max": tau_max, "tau_rate": tau_rate, "decay_rate": decay_rate}
    base = check_delay_dependent_certificate(data, scalars, certificate, **delays)
    M = dd_cost_matrix(data, scalars, certificate, weights, **delays)
    max_eig = float(np.linalg.eigvalsh(M)[-1])
    violated = [v for v in base.violated_blocks if v != "LMI (S11) < 0"]
    if not max_eig < 0:
        violated.insert(0, "LMI (G11) < 0")
    values = {k: np.asarray(certificate[k], dtype=float) for k in ("X", "Y", "P2", "H")}
    K, L, gain_norm, gain_violation = implied_gains(values, gain_bound)
    if gain_violation:
        violated.append(gain_violation)
    feasible = not violated
    n, q = data.sizes[0], data.sizes[2]
    if feasible:
        P, history, P2 = dd_cost_bound(certificate, weights, **delays)
        expected = float(np.trace(P) + np.trace(history))
    else:
        P = history = np.full((n, n), np.nan)
        P2 = np.full((q, q), np.nan)
        expected = float("inf")
    return CostReport(
        feasible=feasible,
        max_eig=max_eig,
        positive=dict(base.positive),
        violated_blocks=violated,
        expected_cost=expected,
        matrix=M,
        P=P,
        history=history,
        P2=P2,
        K=K,
        L=L,
        gain_norm=gain_norm,
        normalised_max_eig=max_eig,
    )
