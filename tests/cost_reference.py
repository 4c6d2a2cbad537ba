r"""An independent reference for the guaranteed-cost LMIs (G5) and (G11) of the theory page.

Written from the derivation (section "Guaranteed cost" of ``docs/theory.rst``), in CVXPY and
solved by Clarabel, without the package's LMI builders or checks:

* :func:`theorem1_cost_matrix` borders the matrix of (14), taken from the proof-based model
  :func:`lmi14_reference.lmi14_by_terms`, with the stage-cost rows (G5);
* :func:`s11_cost_matrix` writes (S11) term by term from (S6)-(S10) in the congruent coordinates,
  with the selectors of each block of the extended state, and borders it the same way (G11);
* :func:`solve_theorem1_cost` and :func:`solve_s11_cost` minimise the expected bound (G7), (G12)
  with the linear upper bound (G6) of the history term, whose scalar sigma is improved by the
  descent step (G8);
* :func:`theorem1_cost_of_gains` is the analysis form for given gains K, L, posed in the
  functional's own variables P, P1, P2 (where the bound is linear and needs no sigma): the
  certified cost of any design of Theorem 1, such as the package's feasibility design;
* :func:`cost_bound` is V(0) of (G3), (G10) for one initial state, with numpy.

The weights of J are ``Qc`` and ``Rc`` here (``Q`` and ``R`` of ``control.lqr``), to keep them
apart from the matrices Q, R of the functional (S3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from lmi14_reference import he, lmi14_by_terms, selectors
from scipy.optimize import minimize_scalar


@dataclass(frozen=True)
class LoopData:
    """The matrices of the closed loop (1), (6), (10), with the attributes
    :mod:`lmi14_reference` reads (``sizes``, ``has_uncertainty``, ``tau_rate``)."""

    A: np.ndarray
    Ad: np.ndarray
    B: np.ndarray
    Dunc: np.ndarray
    E1: np.ndarray
    E2: np.ndarray
    W: np.ndarray
    V: np.ndarray
    tau_rate: float
    tau_max: float

    @classmethod
    def from_models(cls, plant, exo) -> LoopData:
        """Read the matrices off an UncertainDelaySystem and an ExosystemDisturbance."""
        keys = ("A", "Ad", "B", "Dunc", "E1", "E2")
        arrays = {k: np.asarray(getattr(plant, k), dtype=float) for k in keys}
        return cls(
            **arrays,
            W=np.asarray(exo.W, dtype=float),
            V=np.asarray(exo.V, dtype=float),
            tau_rate=float(plant.tau_rate),
            tau_max=float(plant.tau_max),
        )

    @property
    def sizes(self) -> tuple[int, int, int, int, int]:
        return (
            self.A.shape[0],
            self.B.shape[1],
            self.W.shape[0],
            self.Dunc.shape[1],
            self.E1.shape[0],
        )

    @property
    def has_uncertainty(self) -> bool:
        return self.Dunc.shape[1] > 0 and self.E1.shape[0] > 0


def psd_factor(weight: np.ndarray, name: str) -> np.ndarray:
    """C with C'C = weight (rows only for the nonzero eigenvalues); weight must be PSD."""
    weight = np.atleast_2d(np.asarray(weight, dtype=float))
    w, U = np.linalg.eigh(0.5 * (weight + weight.T))
    if w[0] < -1e-12 * max(1.0, abs(w[-1])):
        raise ValueError(f"{name} must be positive semidefinite; smallest eigenvalue {w[0]:g}")
    keep = w > 1e-14 * max(1.0, w[-1])
    return (U[:, keep] * np.sqrt(w[keep])).T


def cost_columns(rows: np.ndarray, X, Y, Qc, Rc):
    r"""The columns :math:`S_x^T[XC_q^T,\ Y^TC_r^T]` of (G5), whose Gram matrix is
    :math:`S_x^T(XQ_cX + Y^TR_cY)S_x`; `rows` is the selector of x in the bordered matrix."""
    Cq, Cr = psd_factor(Qc, "Qc"), psd_factor(Rc, "Rc")
    return (
        rows.T @ cp.hstack([X @ Cq.T, Y.T @ Cr.T])
        if _is_cvx(X)
        else rows.T @ np.hstack([X @ Cq.T, Y.T @ Cr.T])
    )


def _is_cvx(value) -> bool:
    return isinstance(value, cp.Expression)


def _border(M, G):
    """[[M, G], [G', -I]]: the Schur complement of -I is M + G G'."""
    k = G.shape[1]
    if _is_cvx(M) or _is_cvx(G):
        return cp.bmat([[M, G], [G.T, -np.eye(k)]])
    return np.block([[M, G], [G.T, -np.eye(k)]])


def theorem1_cost_matrix(data, alpha, u, Qc, Rc, *, free_weights: bool = True, scale=1.0):
    r"""(G5): the matrix of (14) (:func:`lmi14_by_terms`) bordered by the stage cost.

    With ``free_weights=False`` the form (G4) of the page: the free weights of (17) set to zero
    and the rows of :math:`\int\dot x` removed, which by Finsler's lemma has the same feasible
    (X, Y, P1_bar, P2, H) and is the form Clarabel solves reliably.
    """
    n, _, q, _, _ = data.sizes
    if not free_weights:
        zero = {f"Q{i}_bar": np.zeros((n, n)) for i in (1, 2, 3)}
        u = {**u, **zero, "Q4_bar": np.zeros((n, q))}
    M = lmi14_by_terms(data, alpha, u)
    S = selectors(data, schur=True)
    if not free_weights:
        keep = np.vstack([S[k] for k in S if k != "w"])
        M = keep @ M @ keep.T
        S = {k: v @ keep.T for k, v in S.items()}
    return _border(M, math.sqrt(scale) * cost_columns(S["x"], u["X"], u["Y"], Qc, Rc))


def s11_cost_matrix(data, scalars, u, Qc, Rc, *, h: float, mu: float | None, beta: float = 0.0):
    r"""(G11): (S11) written from (S6)-(S10) term by term, bordered by the stage cost.

    Every term is a quadratic form in :math:`(x, e, x_\tau, x_h, \hat\pi, \dot x, E)`, in the
    coordinates of the congruence (S10): the extended state of (S8), then the Schur rows of
    :math:`\dot x` (S9)-(S10) and of :math:`\sqrt\varepsilon(E_1x + E_2x_\tau)` (S8).
    """
    eps, rho = scalars
    n, _, q, p, r = data.sizes
    unc = data.has_uncertainty
    sizes = {"x": n, "e": q, "xt": n, "xh": n, "pi": p * unc, "xd": n, "E": r * unc}
    total = sum(sizes.values())
    S, start = {}, 0
    for key, size in sizes.items():
        S[key] = np.eye(total)[start : start + size]
        start += size
    Sx, Se, St, Sh, Sp, Sd, SE = (S[k] for k in sizes)
    A, Ad, B, W, V = data.A, data.Ad, data.B, data.W, data.V
    X, P2, H, Y = u["X"], u["P2"], u["H"], u["Y"]
    Qb, Rb, Zb, Sb = u["Q_bar"], u["R_bar"], u["Z_bar"], u["S_bar"]
    g = math.exp(-2 * beta * h)
    se = math.sqrt(eps)
    # xdot = Gamma zeta in the congruent coordinates (pi = pi_hat / sqrt(eps)), (S1)
    Gam = (A @ X + B @ Y) @ Sx + (B @ V) @ Se + (Ad @ X) @ St
    # 2 x'P xdot + 2 beta x'Px and 2 e'P2 edot + 2 beta e'P2 e, edot = (W + LBV) e + LD pi
    M = 2 * beta * (Sx.T @ X @ Sx) + he(Se.T @ (P2 @ W + H @ B @ V) @ Se)
    M = M + 2 * beta * (Se.T @ P2 @ Se)
    if unc:
        Gam = Gam + (data.Dunc / se) @ Sp
        # S-procedure (S8): eps ||E1 x + E2 x_tau||^2 as a Schur row, - eps pi'pi = - pi_hat'pi_hat
        M = M + he(Se.T @ (H @ data.Dunc / se) @ Sp) - Sp.T @ Sp
        M = M + he(SE.T @ (se * (data.E1 @ X @ Sx + data.E2 @ X @ St))) - SE.T @ SE
    M = M + he(Sx.T @ Gam)
    # the two integral terms of (S3) under (S2)
    M = M + Sx.T @ Rb @ Sx - g * (Sh.T @ Rb @ Sh)
    if mu is not None:
        M = M + Sx.T @ Qb @ Sx - (1 - mu) * g * (St.T @ Qb @ St)
    # Jensen + reciprocally convex (S7), v1 = x - x_tau, v2 = x_tau - x_h
    V1, V2 = Sx - St, St - Sh
    M = M - g * (V1.T @ Zb @ V1 + V2.T @ Zb @ V2 + he(V1.T @ Sb @ V2))
    # h^2 xdot' Z xdot as a Schur row, with the bound (S10) on -(h^2 Z)^-1
    M = M + he(Sd.T @ Gam) + Sd.T @ (rho**2 * h**2 * Zb - 2 * rho * X) @ Sd
    return _border(M, cost_columns(Sx, X, Y, Qc, Rc))


def history_bound(M1, X, T, sigma: float):
    r"""(G6): :math:`[[M_1, \sigma I], [\sigma I, 2\sigma X - T]] \succeq 0` implies
    :math:`M_1 \succeq X^{-1}TX^{-1}`, with equality at :math:`T = \sigma X`."""
    n = X.shape[0]
    return cp.bmat([[M1, sigma * np.eye(n)], [sigma * np.eye(n), 2 * sigma * X - T]])


def best_sigma(X: np.ndarray, T: np.ndarray) -> float:
    r"""(G8): the sigma minimising :math:`\mathrm{tr}\,\sigma^2(2\sigma X - T)^{-1}` at fixed X, T.

    The previous point stays feasible with this sigma, so re-solving cannot raise the bound.
    """
    Xi = np.linalg.inv(np.linalg.cholesky(X))
    low = max(np.linalg.eigvalsh(Xi @ T @ Xi.T)[-1] / 2, 1e-12)

    def value(log_s: float) -> float:
        s = math.exp(log_s)
        return float(np.trace(s**2 * np.linalg.inv(2 * s * X - T)))

    res = minimize_scalar(
        value, bounds=(math.log(low) + 1e-9, math.log(low) + 30), method="bounded"
    )
    return math.exp(res.x)


def _solve(problem: cp.Problem, what: str, solver: str = "CLARABEL") -> None:
    try:
        problem.solve(solver=solver)
    except cp.SolverError as err:
        raise RuntimeError(f"{what}: the solver failed ({err})") from err
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        raise RuntimeError(f"{what}: the reference model did not solve ({problem.status})")


def _gain_bound(X, Y, kappa: float) -> list:
    r"""(G9): :math:`X \succeq cI`, :math:`\|Y\| \le \kappa c` with a free c > 0, so
    :math:`\|K\|_2 \le \|Y\|\,\|X^{-1}\| \le \kappa`. (S13) is c = 1, which forces
    :math:`P \preceq I`, against :math:`P \succeq S` of lqr when S has an eigenvalue > 1."""
    n, m = X.shape[0], Y.shape[0]
    c = cp.Variable(nonneg=True)
    block = cp.bmat([[kappa * c * np.eye(m), Y], [Y.T, kappa * c * np.eye(n)]])
    return [X - c * np.eye(n) >> 0, block >> 0]


def _theorem1_unknowns(data, free_weights: bool) -> dict:
    n, m, q, _, _ = data.sizes
    u = {
        "X": cp.Variable((n, n), symmetric=True),
        "P1_bar": cp.Variable((n, n), symmetric=True),
        "P2": cp.Variable((q, q), symmetric=True),
        "H": cp.Variable((q, n)),
        "Y": cp.Variable((m, n)),
    }
    if free_weights:
        u.update({f"Q{i}_bar": cp.Variable((n, n)) for i in (1, 2, 3)})
        u["Q4_bar"] = cp.Variable((n, q))
    return u


def _psd(Mexpr, margin: float) -> list:
    Mexpr = 0.5 * (Mexpr + Mexpr.T)
    return [Mexpr - margin * np.eye(Mexpr.shape[0]) >> 0]


def _nsd(Mexpr, margin: float) -> list:
    Mexpr = 0.5 * (Mexpr + Mexpr.T)
    return [-Mexpr - margin * np.eye(Mexpr.shape[0]) >> 0]


def _common(data, u, *, observer_decay, gain_bound, bound, margin) -> list:
    cons = [cp.norm(z, "fro") <= bound for z in u.values()]
    if observer_decay > 0:
        L22 = u["P2"] @ data.W + u["H"] @ data.B @ data.V
        cons += _nsd(L22 + L22.T + 2 * observer_decay * u["P2"], margin)
    if gain_bound is not None:
        cons += _gain_bound(u["X"], u["Y"], gain_bound)
    return cons


def _result(u, values: dict, trace_bound: float, sigma: float) -> dict:
    cert = {k: np.asarray(v.value, dtype=float) for k, v in u.items()}
    cert.update(values)
    P = np.linalg.inv(cert["X"])
    cert.update(
        P=P,
        K=cert["Y"] @ P,
        L=np.linalg.solve(cert["P2"], cert["H"]),
        objective=trace_bound,
        sigma=sigma,
    )
    return cert


def solve_theorem1_cost(
    data,
    alpha,
    Qc,
    Rc,
    *,
    tau0: float,
    e_weight: float = 0.0,
    observer_decay: float = 0.0,
    gain_bound: float | None = None,
    margin: float = 1e-7,
    bound: float = 1e4,
    iterations: int = 4,
    free_weights: bool = False,
    solver: str = "CLARABEL",
    scale: float = 1.0,
) -> dict:
    """Minimise (G7) subject to (G5), (G6) and positivity, for fixed alphas.

    sigma starts from the solve without the history term and is improved by (G8) for
    `iterations` re-solves. Returns the unknowns, P, P1 = P P1_bar P, K, L, ``objective`` (the
    optimum of (G7), an upper bound on E[J] for x0 ~ N(0, I), e0 ~ N(0, e_weight I)).
    """
    u = _theorem1_unknowns(data, free_weights)
    n = data.sizes[0]
    N, M1 = cp.Variable((n, n), symmetric=True), cp.Variable((n, n), symmetric=True)
    base = theorem1_cost_matrix(data, alpha, u, Qc, Rc, free_weights=free_weights, scale=scale)
    base = _nsd(base, margin)
    base += _psd(u["X"], margin) + _psd(u["P1_bar"], margin) + _psd(u["P2"], margin)
    base += [cp.bmat([[N, np.eye(n)], [np.eye(n), u["X"]]]) >> 0]
    base += _common(
        data, u, observer_decay=observer_decay, gain_bound=gain_bound, bound=bound, margin=margin
    )
    objective = cp.trace(N) + e_weight * cp.trace(u["P2"])
    problem = cp.Problem(cp.Minimize(objective), base)
    _solve(problem, "(G5) without the history term", solver)
    sigma = math.nan
    for _ in range(iterations if tau0 > 0 else 0):
        sigma = best_sigma(u["X"].value, tau0 * u["P1_bar"].value)
        cons = [*base, history_bound(M1, u["X"], tau0 * u["P1_bar"], sigma) >> 0]
        problem = cp.Problem(cp.Minimize(objective + cp.trace(M1)), cons)
        _solve(problem, f"(G5)-(G7) at sigma = {sigma:g}", solver)
    out = _result(u, {"scale": scale}, float(problem.value) / scale, sigma)
    out["P1"] = out["P"] @ out["P1_bar"] @ out["P"]
    return out


def _s11_unknowns(data, known_rate: bool) -> dict:
    n, m, q, _, _ = data.sizes
    u = {
        "X": cp.Variable((n, n), symmetric=True),
        "P2": cp.Variable((q, q), symmetric=True),
        "H": cp.Variable((q, n)),
        "Y": cp.Variable((m, n)),
        "R_bar": cp.Variable((n, n), symmetric=True),
        "Z_bar": cp.Variable((n, n), symmetric=True),
        "S_bar": cp.Variable((n, n)),
    }
    u["Q_bar"] = cp.Variable((n, n), symmetric=True) if known_rate else np.zeros((n, n))
    return u


def history_weights(h: float, beta: float, tau0: float) -> tuple[float, float]:
    r"""(G10): :math:`c_\tau = \int_{-\tau_0}^0 e^{2\beta s}ds`, :math:`c_h` the same over
    [-h, 0] (tau0 and h at beta = 0)."""
    if beta == 0:
        return tau0, h
    return (1 - math.exp(-2 * beta * tau0)) / (2 * beta), (1 - math.exp(-2 * beta * h)) / (2 * beta)


def solve_s11_cost(
    data,
    scalars,
    Qc,
    Rc,
    *,
    h: float,
    mu: float | None,
    beta: float = 0.0,
    e_weight: float = 0.0,
    observer_decay: float = 0.0,
    gain_bound: float | None = None,
    margin: float = 1e-7,
    bound: float = 1e4,
    iterations: int = 4,
) -> dict:
    """Minimise (G12) subject to (G11), (S5), (G6) for fixed (epsilon, rho), with tau0 = h."""
    u = _s11_unknowns(data, mu is not None)
    n = data.sizes[0]
    N, M1 = cp.Variable((n, n), symmetric=True), cp.Variable((n, n), symmetric=True)
    c_tau, c_h = history_weights(h, beta, h)
    T = c_tau * u["Q_bar"] + c_h * u["R_bar"]
    base = _nsd(s11_cost_matrix(data, scalars, u, Qc, Rc, h=h, mu=mu, beta=beta), margin)
    for key in ("X", "P2", "R_bar", "Z_bar") + (("Q_bar",) if mu is not None else ()):
        base += _psd(u[key], margin)
    base += [cp.bmat([[u["Z_bar"], u["S_bar"]], [u["S_bar"].T, u["Z_bar"]]]) >> 0]
    base += [cp.bmat([[N, np.eye(n)], [np.eye(n), u["X"]]]) >> 0]
    variables = {k: v for k, v in u.items() if _is_cvx(v)}
    base += _common(
        data,
        variables,
        observer_decay=observer_decay,
        gain_bound=gain_bound,
        bound=bound,
        margin=margin,
    )
    objective = cp.trace(N) + e_weight * cp.trace(u["P2"])
    problem = cp.Problem(cp.Minimize(objective), base)
    _solve(problem, "(G11) without the history term")
    sigma = math.nan
    for _ in range(iterations):
        Tval = c_tau * _value(u["Q_bar"]) + c_h * u["R_bar"].value
        sigma = best_sigma(u["X"].value, Tval)
        cons = [*base, history_bound(M1, u["X"], T, sigma) >> 0]
        problem = cp.Problem(cp.Minimize(objective + cp.trace(M1)), cons)
        _solve(problem, f"(G11)-(G12) at sigma = {sigma:g}")
    out = _result(variables, {"Q_bar": _value(u["Q_bar"])}, float(problem.value), sigma)
    P = out["P"]
    out.update(Q=P @ out["Q_bar"] @ P, R=P @ out["R_bar"] @ P, h=h, beta=beta)
    return out


def _value(v) -> np.ndarray:
    return np.asarray(v.value if _is_cvx(v) else v, dtype=float)


def cost_bound(cert: dict, x0, e0=None, *, tau0: float) -> float:
    r"""V(0) for x0 held constant on [-tau_max, 0] and observer error e0, with numpy.

    Theorem 1 (G3): :math:`x_0^T(P + \tau_0P_1)x_0 + e_0^TP_2e_0`, tau0 = tau(0).
    (S11) (G10): :math:`x_0^T(P + c_\tau Q + c_hR)x_0 + e_0^TP_2e_0` (the double integral of
    (S3) vanishes: the history is constant). P, P1, Q, R are recomputed from the certificate.
    """
    x0 = np.asarray(x0, dtype=float)
    P = np.linalg.inv(cert["X"])
    if "P1_bar" in cert:
        history = tau0 * (P @ cert["P1_bar"] @ P)
    else:
        c_tau, c_h = history_weights(cert["h"], cert["beta"], tau0)
        history = P @ (c_tau * cert["Q_bar"] + c_h * cert["R_bar"]) @ P
    value = x0 @ (P + history) @ x0
    if e0 is not None:
        e0 = np.asarray(e0, dtype=float)
        value += e0 @ cert["P2"] @ e0
    return float(value) / cert.get("scale", 1.0)


def theorem1_cost_of_gains(
    data,
    alpha,
    K,
    L,
    Qc,
    Rc,
    *,
    tau0: float,
    e_weight: float = 0.0,
    margin: float = 1e-7,
    scale: float = 1.0,
    solver: str = "CLARABEL",
) -> dict:
    r"""The certified cost of given gains under Theorem 1's bounds (26)-(28), at fixed alphas.

    With K, L fixed, :math:`\bar\Omega_0 + S_x^T(Q_c + K^TR_cK)S_x \preceq 0` is linear in the
    functional's P, P1, P2 and the free weights, after a Schur complement of the two Lemma 1
    terms quadratic in P and P2 (:math:`PDD^TP`, :math:`P_2LDD^TL^TP_2`). The bound (G7) is
    then exactly linear: trace(P) + tau0 trace(P1) (+ e_weight trace(P2)). This is the analysis
    counterpart of (G5); any certificate of (G5) with these gains is feasible here.
    """
    a1, a2, a3, a4 = alpha
    n, _, q, _, _ = data.sizes
    S = selectors(data, schur=False)
    # the rows of int xdot and the free weights of (17) are left out: by Finsler's lemma (G4)
    # they change nothing, and the derivative does not involve int xdot
    keep = np.vstack([S["x"], S["e"], S["x_tau"]])
    Sx, Se, St = (S[k] @ keep.T for k in ("x", "e", "x_tau"))
    P = cp.Variable((n, n), symmetric=True)
    P1 = cp.Variable((n, n), symmetric=True)
    P2 = cp.Variable((q, q), symmetric=True)
    A, Ad, B, W, V = data.A, data.Ad, data.B, data.W, data.V
    xdot = (A + B @ K) @ Sx + Ad @ St + B @ V @ Se
    Om = he(Sx.T @ P @ xdot) + Sx.T @ P1 @ Sx - (1 - data.tau_rate) * (St.T @ P1 @ St)
    Om = Om + he(Se.T @ P2 @ (W + L @ B @ V) @ Se)
    Om = Om + scale * (Sx.T @ (Qc + K.T @ Rc @ K) @ Sx)
    cols = []
    if data.has_uncertainty:
        D, E1, E2 = data.Dunc, data.E1, data.E2
        Om = Om + (1 / a1 + 1 / a3) * (Sx.T @ E1.T @ E1 @ Sx)
        Om = Om + (1 / a2 + 1 / a4) * (St.T @ E2.T @ E2 @ St)
        cols = [math.sqrt(a1 + a2) * (Sx.T @ P @ D), math.sqrt(a3 + a4) * (Se.T @ P2 @ L @ D)]
    if cols:
        Gc = cp.hstack(cols)
        Om = cp.bmat([[Om, Gc], [Gc.T, -np.eye(Gc.shape[1])]])
    cons = _nsd(Om, margin) + _psd(P, margin) + _psd(P1, margin) + _psd(P2, margin)
    objective = cp.trace(P) + tau0 * cp.trace(P1) + e_weight * cp.trace(P2)
    problem = cp.Problem(cp.Minimize(objective), cons)
    _solve(problem, "cost of given gains", solver)
    return {
        "P": P.value,
        "P1": P1.value,
        "P2": P2.value,
        "scale": scale,
        "objective": float(problem.value) / scale,
        # in the synthesis' variables, so that cost_bound applies
        "X": np.linalg.inv(P.value),
        "P1_bar": np.linalg.inv(P.value) @ P1.value @ np.linalg.inv(P.value),
    }


def best_over_scale(solve, lo: float = 1e-5, hi: float = 1e1, *, steps: int = 12) -> dict:
    """The smallest ``objective`` of ``solve(scale)`` over a golden-section search in log10 s.

    s is the scale of the stage cost (G5) against the functional: for fixed alphas it plays the
    part of the H-infinity scale of (H5); infeasible scales count as +inf.
    """
    cache: dict[float, dict] = {}

    def value(log_s: float) -> float:
        try:
            cache[log_s] = solve(10.0**log_s)
            return cache[log_s]["objective"]
        except RuntimeError:
            return math.inf

    a, b = math.log10(lo), math.log10(hi)
    r = (math.sqrt(5) - 1) / 2
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = value(c), value(d)
    for _ in range(steps):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = value(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = value(d)
    best = min(cache, key=lambda k: cache[k]["objective"])
    return cache[best]


def theorem1_cost_matrix_exact(data, alpha, u, Qc, Rc, *, scale: float = 1.0):
    r"""(G13): the reduced (14) in the variables of Yu and Chu, :math:`U = P_1^{-1}` on the row
    of :math:`x(t-\tau)`, bordered by the stage cost.

    The congruence diag(X, I, U) (instead of diag(X, I, X)) of the derivative bound on
    (x, e, x(t - tau)) gives :math:`A_dU`, :math:`-(1-\tau_D)U`, :math:`UE_2^T`, and the term
    :math:`XP_1X = XU^{-1}X` of the x block becomes one Schur row :math:`[X;\ -U]`. It is
    linear in (X, Y, U, P2, H) and, with :math:`[[M_1, I], [I, U]] \succeq 0`, makes the history
    term of (G3) exactly linear.
    """
    a1, a2, a3, a4 = alpha
    n, _m, q, p, r = data.sizes
    unc = data.has_uncertainty
    sizes = {"x": n, "e": q, "xt": n, "E1": r * unc, "D": p * unc, "E2": r * unc, "P1": n}
    total = sum(sizes.values())
    S, start = {}, 0
    for key, size in sizes.items():
        S[key] = np.eye(total)[start : start + size]
        start += size
    Sx, Se, St, S5, S6, S7, S8 = (S[k] for k in sizes)
    A, Ad, B, W, V = data.A, data.Ad, data.B, data.W, data.V
    X, Uv, P2, H, Y = u["X"], u["U"], u["P2"], u["H"], u["Y"]
    M = he(Sx.T @ (A @ X + B @ Y) @ Sx) + he(Sx.T @ (Ad @ Uv) @ St) + he(Sx.T @ (B @ V) @ Se)
    M = M - (1 - data.tau_rate) * (St.T @ Uv @ St) + he(Se.T @ (P2 @ W + H @ B @ V) @ Se)
    M = M + he(Sx.T @ X @ S8) - S8.T @ Uv @ S8
    if unc:
        D, E1, E2 = data.Dunc, data.E1, data.E2
        M = M + (a1 + a2) * (Sx.T @ (D @ D.T) @ Sx)
        M = M + he(Sx.T @ (X @ E1.T) @ S5) + he(Se.T @ (H @ D) @ S6) + he(St.T @ (Uv @ E2.T) @ S7)
        M = M - (S5.T @ S5) / (1 / a1 + 1 / a3) - (S6.T @ S6) / (a3 + a4)
        M = M - (S7.T @ S7) / (1 / a2 + 1 / a4)
    return _border(M, math.sqrt(scale) * cost_columns(Sx, X, Y, Qc, Rc))


def solve_theorem1_cost_exact(
    data,
    alpha,
    Qc,
    Rc,
    *,
    tau0: float,
    scale: float = 1.0,
    e_weight: float = 0.0,
    observer_decay: float = 0.0,
    gain_bound: float | None = None,
    margin: float = 1e-7,
    bound: float = 1e4,
    solver: str = "CLARABEL",
) -> dict:
    """Minimise (G7) exactly, trace(N) + tau0 trace(M1) (+ e_weight trace(P2)), over (G13).

    Returns the unknowns with ``P1_bar = X U^-1 X`` (so that :func:`cost_bound` applies), P,
    P1 = U^-1, K, L and ``objective`` (equal to the exact E[V(0)] up to the solver's accuracy).
    """
    n, m, q, _, _ = data.sizes
    u = {
        "X": cp.Variable((n, n), symmetric=True),
        "U": cp.Variable((n, n), symmetric=True),
        "P2": cp.Variable((q, q), symmetric=True),
        "H": cp.Variable((q, n)),
        "Y": cp.Variable((m, n)),
    }
    N, M1 = cp.Variable((n, n), symmetric=True), cp.Variable((n, n), symmetric=True)
    cons = _nsd(theorem1_cost_matrix_exact(data, alpha, u, Qc, Rc, scale=scale), margin)
    cons += _psd(u["X"], margin) + _psd(u["U"], margin) + _psd(u["P2"], margin)
    eye = np.eye(n)
    cons += [cp.bmat([[N, eye], [eye, u["X"]]]) >> 0, cp.bmat([[M1, eye], [eye, u["U"]]]) >> 0]
    cons += _common(
        data, u, observer_decay=observer_decay, gain_bound=gain_bound, bound=bound, margin=margin
    )
    objective = cp.trace(N) + tau0 * cp.trace(M1) + e_weight * cp.trace(u["P2"])
    problem = cp.Problem(cp.Minimize(objective), cons)
    _solve(problem, "(G13)", solver)
    out = _result(u, {"scale": scale}, float(problem.value) / scale, math.nan)
    out["P1"] = np.linalg.inv(out["U"])
    out["P1_bar"] = out["X"] @ out["P1"] @ out["X"]
    return out
