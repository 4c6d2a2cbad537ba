r"""An independent reference for LMI (14), written from the proof of Theorem 1, not its block list.

The package writes (14) twice as a list of blocks (the PICOS model and the numpy check), so an
error shared by both transcriptions would pass every test that compares them. This module
rebuilds everything from the proof (15)-(33) instead, term by term:

* the functional (15), :math:`V = x^T P x + \int_{t-\tau(t)}^t x^T P_1 x\,ds + e^T P_2 e`, in the
  variables (29) (:func:`proof_variables`);
* its exact derivative along the loop (16), (10), (21), as a quadratic form in
  :math:`\zeta = (x, e, x(t-\tau), \int_{t-\tau}^t \dot x)` (:func:`derivative_matrix`);
* the bound (26)-(28) after Lemma 1 and the zero term (17)-(18), :math:`\bar\Omega_0`
  (:func:`omega_bar0`);
* the matrix of (14) in the unknowns of Theorem 1 (:func:`lmi14_by_terms`), as the same sum of
  terms in the coordinates X = P^-1 with the Schur columns of (31), written for numpy arrays
  and CVXPY expressions alike, so that :func:`solve_level` is an independent CVXPY + Clarabel
  model of the design's optimisation.

Every quadratic form is assembled from selection matrices (``S["x"]`` picks x out of
:math:`\zeta`), :math:`\mathrm{He}(Z) = Z + Z^T`, and the Newton-Leibniz row
:math:`N\zeta = \int \dot x - x + x(t-\tau)` of (17), never from a table of blocks.
"""

from __future__ import annotations

from collections.abc import Mapping

import cvxpy as cp
import numpy as np
from scipy.optimize import brentq

# The order of the variables of (27) and of the Schur columns of (14).
BLOCKS = ("x", "e", "x_tau", "w", "E1", "D", "E2")


def he(Z):
    """Z + Z^T, for numpy arrays and CVXPY expressions."""
    return Z + Z.T


def selectors(data, *, schur: bool) -> dict[str, np.ndarray]:
    """0/1 matrices picking each block of zeta (and, with `schur`, of the Schur rows of (14))."""
    n, _, q, p, r = data.sizes
    sizes = {"x": n, "e": q, "x_tau": n, "w": n}
    if schur and data.has_uncertainty:
        sizes.update({"E1": r, "D": p, "E2": r})
    total = sum(sizes.values())
    start, out = 0, {}
    for name in BLOCKS:
        if name in sizes:
            out[name] = np.eye(total)[start : start + sizes[name]]
            start += sizes[name]
    return out


def newton_leibniz(S, unknowns_q) -> object:
    r"""The zero term of (17)-(18), :math:`\mathrm{He}(N^T G)` with :math:`N\zeta = w - x + x_\tau`
    and :math:`G\zeta = Q_1 x + Q_2 x_\tau + Q_3 w + Q_4 e`."""
    Q1, Q2, Q3, Q4 = unknowns_q
    N = S["w"] - S["x"] + S["x_tau"]
    G = Q1 @ S["x"] + Q2 @ S["x_tau"] + Q3 @ S["w"] + Q4 @ S["e"]
    return he(N.T @ G)


def lmi14_by_terms(data, alpha, u: Mapping):
    r"""The matrix of (14), from the derivative of (15) in the coordinates X = P^-1.

    The congruence diag(X, I, X, X) of (29)-(30) takes each term of (26) to a term linear in the
    unknowns; the Lemma 1 terms quadratic in X or H go to the Schur columns of (31). `u` holds
    the unknowns of Theorem 1 (numpy arrays or CVXPY expressions).
    """
    a1, a2, a3, a4 = alpha
    A, Ad, B, W, V = data.A, data.Ad, data.B, data.W, data.V
    X, P1, P2, H, Y = u["X"], u["P1_bar"], u["P2"], u["H"], u["Y"]
    S = selectors(data, schur=True)
    Sx, Se, St = S["x"], S["e"], S["x_tau"]
    # 2 x' P xdot with xdot = (A + BK) x + Ad x_tau + B V e (16), (20)
    M = he(Sx.T @ (A @ X + B @ Y) @ Sx) + he(Sx.T @ (Ad @ X) @ St) + he(Sx.T @ (B @ V) @ Se)
    # d/dt of the integral term, with the rate at its bound tau_D (2)
    M = M + Sx.T @ P1 @ Sx - (1 - data.tau_rate) * (St.T @ P1 @ St)
    # 2 e' P2 edot with edot = (W + L B V) e (10)
    M = M + he(Se.T @ (P2 @ W + H @ B @ V) @ Se)
    M = M + newton_leibniz(S, (u["Q1_bar"], u["Q2_bar"], u["Q3_bar"], u["Q4_bar"]))
    if data.has_uncertainty:
        D, E1, E2 = data.Dunc, data.E1, data.E2
        # Lemma 1, (22)-(25): alpha-weighted P D D' P stays; the rest is a Schur complement
        M = M + (a1 + a2) * (Sx.T @ (D @ D.T) @ Sx)
        S5, S6, S7 = S["E1"], S["D"], S["E2"]
        M = M + he(Sx.T @ (X @ E1.T) @ S5) + he(Se.T @ (H @ D) @ S6) + he(St.T @ (X @ E2.T) @ S7)
        M = M - (S5.T @ S5) / (1 / a1 + 1 / a3) - (S6.T @ S6) / (a3 + a4)
        M = M - (S7.T @ S7) / (1 / a2 + 1 / a4)
    return M


def proof_variables(certificate: Mapping) -> dict[str, np.ndarray]:
    """The matrices of the proof from a certificate, by (29): P = X^-1, K = Y P, L = P2^-1 H,
    P1 = P P1_bar P, Q_i = P Q_i_bar P (i = 1, 2, 3), Q4 = P Q4_bar."""
    c = {k: np.asarray(v, dtype=float) for k, v in certificate.items()}
    P = np.linalg.inv(c["X"])
    return {
        "P": P,
        "K": c["Y"] @ P,
        "L": np.linalg.solve(c["P2"], c["H"]),
        "P1": P @ c["P1_bar"] @ P,
        "P2": c["P2"],
        "Q1": P @ c["Q1_bar"] @ P,
        "Q2": P @ c["Q2_bar"] @ P,
        "Q3": P @ c["Q3_bar"] @ P,
        "Q4": P @ c["Q4_bar"],
    }


def derivative_matrix(data, v: Mapping, F: np.ndarray, tau_dot: float) -> np.ndarray:
    r"""The exact :math:`\dot V = \zeta^T \Omega \zeta` of (15) along the loop, at F(t), tau'(t).

    From (16), (10), (20): :math:`\dot x = (A + BK + DFE_1)x + (A_d + DFE_2)x_\tau + BVe`,
    :math:`\dot e = (W + LBV)e + LDF(E_1 x + E_2 x_\tau)`, and the integral's derivative
    :math:`x^T P_1 x - (1 - \dot\tau) x_\tau^T P_1 x_\tau`. No bound is used; the last block
    (w) has no weight (the zero term of (17) is left out).
    """
    S = selectors(data, schur=False)
    Sx, Se, St = S["x"], S["e"], S["x_tau"]
    P, K, L, P1, P2 = v["P"], v["K"], v["L"], v["P1"], v["P2"]
    A, Ad, B, W, V = data.A, data.Ad, data.B, data.W, data.V
    DF = data.Dunc @ F if data.has_uncertainty else np.zeros_like(A)
    E1, E2 = (data.E1, data.E2) if data.has_uncertainty else (np.zeros_like(A),) * 2
    xdot = (A + B @ K + DF @ E1) @ Sx + (Ad + DF @ E2) @ St + B @ V @ Se
    edot = (W + L @ B @ V) @ Se + L @ DF @ (E1 @ Sx + E2 @ St)
    return (
        he(Sx.T @ P @ xdot)
        + Sx.T @ P1 @ Sx
        - (1 - tau_dot) * (St.T @ P1 @ St)
        + he(Se.T @ P2 @ edot)
    )


def omega_bar0(data, alpha, v: Mapping) -> np.ndarray:
    r""":math:`\bar\Omega_0` of (27)-(28): the derivative's bound after Lemma 1 ((22)-(25), which
    need :math:`\|F\| \le 1`) and :math:`\dot\tau \le \tau_D`, plus the zero term of (17)-(18)."""
    a1, a2, a3, a4 = alpha
    S = selectors(data, schur=False)
    Sx, Se, St = S["x"], S["e"], S["x_tau"]
    P, L, P2 = v["P"], v["L"], v["P2"]
    omega = derivative_matrix(data, v, np.zeros((data.sizes[3], data.sizes[4])), data.tau_rate)
    omega = omega + newton_leibniz(S, (v["Q1"], v["Q2"], v["Q3"], v["Q4"]))
    if data.has_uncertainty:
        D, E1, E2 = data.Dunc, data.E1, data.E2
        omega = omega + (a1 + a2) * (Sx.T @ P @ D @ D.T @ P @ Sx)
        omega = omega + (1 / a1 + 1 / a3) * (Sx.T @ E1.T @ E1 @ Sx)
        omega = omega + (1 / a2 + 1 / a4) * (St.T @ E2.T @ E2 @ St)
        omega = omega + (a3 + a4) * (Se.T @ P2 @ L @ D @ D.T @ L.T @ P2 @ Se)
    return omega


def functional(v: Mapping, x: np.ndarray, e: np.ndarray, integral: np.ndarray) -> np.ndarray:
    """V of (15) at each time: x (n, T), e (q, T) and the integral term (T,)."""
    return (
        np.einsum("it,ij,jt->t", x, v["P"], x) + integral + np.einsum("it,ij,jt->t", e, v["P2"], e)
    )


def level_problem(data, alpha, *, bound: float = 1e4) -> tuple[cp.Problem, cp.Variable]:
    """The design's problem (minimise t: M <= t I, X, P1_bar, P2 >= -t I, ||Z||_F <= bound)
    modelled in CVXPY on :func:`lmi14_by_terms`, and its level t."""
    n, m, q, _, _ = data.sizes
    u = {
        "X": cp.Variable((n, n), symmetric=True),
        "P1_bar": cp.Variable((n, n), symmetric=True),
        "P2": cp.Variable((q, q), symmetric=True),
        "H": cp.Variable((q, n)),
        "Y": cp.Variable((m, n)),
        "Q1_bar": cp.Variable((n, n)),
        "Q2_bar": cp.Variable((n, n)),
        "Q3_bar": cp.Variable((n, n)),
        "Q4_bar": cp.Variable((n, q)),
    }
    t = cp.Variable()
    M = lmi14_by_terms(data, alpha, u)
    M = (M + M.T) / 2
    constraints = [t * np.eye(M.shape[0]) - M >> 0]
    constraints += [u[k] + t * np.eye(u[k].shape[0]) >> 0 for k in ("X", "P1_bar", "P2")]
    constraints += [cp.norm(z, "fro") <= bound for z in u.values()]
    return cp.Problem(cp.Minimize(t), constraints), t


def solve_level(data, alpha, *, bound: float = 1e4) -> float:
    """The optimum t of :func:`level_problem`, solved by Clarabel through CVXPY."""
    problem, t = level_problem(data, alpha, bound=bound)
    problem.solve(solver=cp.CLARABEL)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        raise RuntimeError(f"the reference model did not solve: {problem.status}")
    return float(t.value)


def level_root(family, lo: float, hi: float, *, xtol: float = 1e-3) -> float:
    """The parameter where the optimum level t of :func:`solve_level` crosses 0.

    `family(s)` returns the data and alpha at parameter s; t(s) must change sign on [lo, hi].
    Feasibility of (14) is monotone in the uncertainty scale and the delay rate (see
    :mod:`dobc_control.analysis.robustness`), so the root is the margin.
    """
    return float(brentq(lambda s: solve_level(*family(s)), lo, hi, xtol=xtol))
