r"""An independent check of the input-delay DOBC LMI (I9), with numpy only (never PICOS).

The second transcription of (I9) (:mod:`.model` is the first, for the solver): a certificate is
believed only when this module finds the matrix of (I9) negative definite, the functional's
matrices (I5) positive definite and, under a gain bound, ||K||_2 <= kappa recomputed from
K = Y X^-1 itself.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from ..core.blocks import observer_block
from ..core.certificate import read_certificate
from ..core.data import Theorem1Data
from ..delay_dependent.check import DelayDependentReport, verdict

__all__ = [
    "InputDelayReport",
    "check_input_delay_certificate",
    "has_state_delay",
    "input_delay_matrix",
    "input_delay_rows",
    "input_delay_unknowns",
]


def has_state_delay(data: Theorem1Data) -> bool:
    """True when x(t - tau) enters the loop: tau_M > 0 and Ad or E2 nonzero (else A + Ad and
    E1 + E2 act on x(t), and the tau rows of (I9) are dropped)."""
    return data.tau_max > 0 and bool(np.any(data.Ad) or np.any(data.E2))


def input_delay_rows(data: Theorem1Data) -> list[tuple[str, int]]:
    """The block rows of (I9), (name, size), in order: the vector zeta of (I6) and the Schur
    rows (I8)."""
    n, _, q, p, r = data.sizes
    unc = data.has_uncertainty
    rows = [("x", n), ("e", q)]
    if has_state_delay(data):
        rows += [("x(t-tau)", n), ("x(t-tau_M)", n)]
    rows += [("x(t-h)", n), ("x(t-h_M)", n), ("e(t-h)", q)]
    rows += [("pi", p)] * unc + [("xdot", n)] + [("E", r)] * unc
    return rows


def input_delay_unknowns(data: Theorem1Data, known_rate: bool) -> dict[str, tuple[int, int]]:
    """The unknowns of (I9) and their shapes (the certificate's keys)."""
    n, m, q, _, _ = data.sizes
    shapes = {"X": (n, n), "P2": (q, q), "H": (q, n), "Y": (m, n)}
    if has_state_delay(data):
        shapes.update({"R_tau": (n, n), "Z_tau": (n, n), "S_tau": (n, n)})
        if known_rate:
            shapes["Q_tau"] = (n, n)
    shapes.update({"Q_h": (n, n), "R_h": (n, n), "Z_h": (n, n), "S_h": (n, n), "G": (q, q)})
    return shapes


def prediction_matrix(data: Theorem1Data, horizon: float) -> NDArray:
    r"""V e^{W h0}: the exosystem's output predicted h0 ahead, the gain of xi_hat in (I3)."""
    return data.V @ expm(data.W * horizon)


class InputDelayReport(DelayDependentReport):
    """Verdict on a certificate of (I9), recomputed with numpy (fields as for (S11)'s report)."""

    LMI: ClassVar[str] = "(I9)"


def _read(data: Theorem1Data, certificate: Mapping[str, ArrayLike], known_rate: bool) -> dict:
    expected = input_delay_unknowns(data, known_rate)
    return read_certificate(certificate, expected)


def input_delay_matrix(
    data: Theorem1Data,
    scalars: tuple[float, float],
    certificate: Mapping[str, ArrayLike],
    *,
    tau_rate: float | None,
    horizon: float,
    decay_rate: float = 0.0,
) -> tuple[NDArray, dict[str, slice]]:
    """The symmetric matrix of (I9) at the given unknowns, and the slices of its named rows.

    Parameters
    ----------
    data : Theorem1Data
        With the input delay's bound and rate (h_M, mu_u) and the state delay's tau_M.
    scalars : (float, float)
        (epsilon, rho) of (I7), (I8).
    certificate : mapping
        The unknowns of :func:`input_delay_unknowns`.
    tau_rate : float or None
        The state delay's rate bound (None: any rate, no Q_tau).
    horizon : float
        h0 of the prediction (I3).
    decay_rate : float
        beta of V' + 2 beta V <= 0.
    """
    c = _read(data, certificate, tau_rate is not None)
    rows = input_delay_rows(data)
    offsets = np.concatenate([[0], np.cumsum([size for _, size in rows])])
    where = {name: slice(offsets[k], offsets[k + 1]) for k, (name, _) in enumerate(rows)}
    delayed = has_state_delay(data)
    A = data.A if delayed else data.A + data.Ad
    E1 = data.E1 if delayed else data.E1 + data.E2
    B, D = data.B, data.Dunc
    X, Y, P2 = c["X"], c["Y"], c["P2"]
    beta, hm, mu = decay_rate, data.input_delay_max, data.input_delay_rate
    w_h = math.exp(-2 * beta * hm)
    BV0 = B @ prediction_matrix(data, horizon)
    Qh, Rh, Zh, Sh = c["Q_h"], c["R_h"], c["Z_h"], c["S_h"]
    blocks: dict[tuple[str, str], NDArray] = {}

    def put(i: str, j: str, value: NDArray) -> None:
        blocks[i, j] = blocks.get((i, j), 0) + value

    put("x", "x", A @ X + X @ A.T + (2 * beta) * X + Qh + Rh - w_h * Zh)
    put("e", "e", observer_block(data.W, B, data.V, P2, c["H"]) + 2 * beta * P2 + c["G"])
    # (I6): Jensen and the reciprocally convex combination on [t - h_M, t] (input delay).
    put("x", "x(t-h)", B @ Y + w_h * (Zh - Sh))
    put("x", "x(t-h_M)", w_h * Sh)
    put("x(t-h)", "x(t-h)", -(1 - mu) * w_h * Qh - w_h * (2 * Zh - Sh - Sh.T))
    put("x(t-h)", "x(t-h_M)", w_h * (Zh - Sh))
    put("x(t-h_M)", "x(t-h_M)", -w_h * (Rh + Zh))
    put("x", "e(t-h)", BV0)
    put("e(t-h)", "e(t-h)", -(1 - mu) * w_h * c["G"])
    # (I8): the Schur rows of xdot = A x + Ad x(t - tau) + B K x(t - h) + B V0 e(t - h) + D pi.
    weight = hm**2 * Zh
    put("x", "xdot", X @ A.T)
    put("x(t-h)", "xdot", (B @ Y).T)
    put("e(t-h)", "xdot", BV0.T)
    if delayed:
        ht = data.tau_max
        w_t = math.exp(-2 * beta * ht)
        Rt, Zt, St = c["R_tau"], c["Z_tau"], c["S_tau"]
        Qt = c.get("Q_tau", np.zeros_like(X))
        known = 0.0 if tau_rate is None else 1.0
        put("x", "x", known * Qt + Rt - w_t * Zt)
        put("x", "x(t-tau)", data.Ad @ X + w_t * (Zt - St))
        put("x", "x(t-tau_M)", w_t * St)
        rate = 0.0 if tau_rate is None else tau_rate
        put("x(t-tau)", "x(t-tau)", -known * (1 - rate) * w_t * Qt - w_t * (2 * Zt - St - St.T))
        put("x(t-tau)", "x(t-tau_M)", w_t * (Zt - St))
        put("x(t-tau_M)", "x(t-tau_M)", -w_t * (Rt + Zt))
        put("x(t-tau)", "xdot", (data.Ad @ X).T)
        weight = weight + ht**2 * Zt
    eps, rho = scalars
    put("xdot", "xdot", rho**2 * weight - 2 * rho * X)
    if data.has_uncertainty:
        root = math.sqrt(eps)
        _, _, _, p, r = data.sizes
        put("x", "pi", D / root)
        put("e", "pi", c["H"] @ D / root)
        put("pi", "pi", -np.eye(p))
        put("pi", "xdot", D.T / root)
        put("x", "E", root * X @ E1.T)
        if delayed:
            put("x(t-tau)", "E", root * X @ data.E2.T)
        put("E", "E", -np.eye(r))
    M = np.zeros((offsets[-1], offsets[-1]))
    for (i, j), value in blocks.items():
        M[where[i], where[j]] += value
        if i != j:
            M[where[j], where[i]] += np.asarray(value).T
    return 0.5 * (M + M.T), where


def check_input_delay_certificate(
    data: Theorem1Data,
    scalars: tuple[float, float],
    certificate: Mapping[str, ArrayLike],
    *,
    tau_rate: float | None,
    horizon: float,
    decay_rate: float = 0.0,
    gain_bound: float | None = None,
) -> InputDelayReport:
    """Check (I9), (I5) and (S13) at `certificate`, and recompute ||K||_2 from K = Y X^-1."""
    M, _ = input_delay_matrix(
        data, scalars, certificate, tau_rate=tau_rate, horizon=horizon, decay_rate=decay_rate
    )
    c = _read(data, certificate, tau_rate is not None)
    n = c["X"].shape[0]
    to_check = {"P2": c["P2"], "G": c["G"]}
    for tag in ("tau", "h"):
        if f"Z_{tag}" in c:
            Z, S = c[f"Z_{tag}"], c[f"S_{tag}"]
            to_check[f"R_{tag}"] = c[f"R_{tag}"]
            to_check[f"Z_{tag}"] = Z
            to_check[f"[[Z, S], [S', Z]]_{tag} (I5)"] = np.block([[Z, S], [S.T, Z]])
        if f"Q_{tag}" in c:
            to_check[f"Q_{tag}"] = c[f"Q_{tag}"]
    to_check["X" if gain_bound is None else "X - I"] = c["X"] - (gain_bound is not None) * np.eye(n)
    return verdict(InputDelayReport, M, c, to_check, gain_bound)  # type: ignore[return-value]
