"""Tests of the PICOS-to-Clarabel bridge against independent references.

References are closed-form optima (eigenvalues, norms, Lyapunov solutions) and
the same problems solved by PICOS's CVXOPT backend and by CVXPY with Clarabel.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import picos
import pytest
import scipy.linalg as sla
from picos import constraints as pcons

from dobc_control.lmi.core.clarabel import (
    ClarabelData,
    problem_to_clarabel,
    solve_with_clarabel,
)

TIGHT = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9}


def _sym(rng: np.random.Generator, n: int) -> np.ndarray:
    M = rng.standard_normal((n, n))
    return M + M.T


def _svec(M: np.ndarray) -> np.ndarray:
    """Reference svec: upper triangle by columns, off-diagonals times sqrt(2)."""
    n = M.shape[0]
    out = []
    for j in range(n):
        for i in range(j + 1):
            out.append(M[i, j] if i == j else math.sqrt(2.0) * M[i, j])
    return np.array(out)


def _cvxopt_solve(prob: picos.Problem) -> float:
    prob.solve(
        solver="cvxopt",
        abs_ipm_opt_tol=1e-9,
        rel_ipm_opt_tol=1e-9,
        rel_prim_fsb_tol=1e-9,
        rel_dual_fsb_tol=1e-9,
        verbosity=0,
    )
    return float(prob.value)


# ----------------------------------------------------------------------------
# Closed-form SDPs
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_min_trace_over_spectraplex_is_lambda_min(seed: int) -> None:
    rng = np.random.default_rng(seed)
    C = _sym(rng, 6)
    X = picos.SymmetricVariable("X", (6, 6))
    prob = picos.Problem()
    prob.minimize = picos.trace(C * X)
    prob.add_constraint(X >> 0)
    prob.add_constraint(picos.trace(X) == 1)

    res = solve_with_clarabel(prob)

    w, V = np.linalg.eigh(C)
    assert res.solved and res.status == "Solved"
    assert res.objective == pytest.approx(w[0], abs=1e-7)
    # Unique minimiser v v' for the (generically simple) smallest eigenvalue.
    v = V[:, :1]
    np.testing.assert_allclose(X.np, v @ v.T, atol=1e-5)
    # Expressions of the variables evaluate at the solution.
    assert float((picos.trace(C * X)).value) == pytest.approx(w[0], abs=1e-7)


@pytest.mark.parametrize("written", ["rshift", "lshift"])
def test_max_lambda_min_both_lmi_directions(written: str) -> None:
    rng = np.random.default_rng(3)
    C = _sym(rng, 5)
    lam = picos.RealVariable("lam")
    prob = picos.Problem()
    prob.maximize = lam
    if written == "rshift":
        prob.add_constraint(picos.Constant("C", C) >> lam * np.eye(5))
    else:
        prob.add_constraint(lam * np.eye(5) << C)

    res = solve_with_clarabel(prob)

    assert res.solved
    assert res.objective == pytest.approx(np.linalg.eigvalsh(C)[0], abs=1e-7)
    assert float(lam.value) == pytest.approx(res.objective, abs=1e-9)


def test_minimise_largest_eigenvalue_block_lmi() -> None:
    # t I - C >> 0 written blockwise with picos.block, mixing constant and
    # variable blocks.
    rng = np.random.default_rng(4)
    C = _sym(rng, 7)
    t = picos.RealVariable("t")
    C11, C12, C22 = C[:3, :3], C[:3, 3:], C[3:, 3:]
    lmi = picos.block([[t * np.eye(3) - C11, -C12], [-C12.T, t * np.eye(4) - C22]])
    prob = picos.Problem()
    prob.minimize = t
    prob.add_constraint(lmi >> 0)

    res = solve_with_clarabel(prob)

    assert res.solved
    assert res.objective == pytest.approx(np.linalg.eigvalsh(C)[-1], abs=1e-7)


def test_schur_complement_block_gives_spectral_norm_of_nonsquare_variable() -> None:
    # [[t I, Y], [Y', t I]] >> 0 with Y == B (3 x 2) gives t = ||B||_2.
    rng = np.random.default_rng(5)
    B = rng.standard_normal((3, 2))
    Y = picos.RealVariable("Y", (3, 2))
    t = picos.RealVariable("t")
    prob = picos.Problem()
    prob.minimize = t
    prob.add_constraint(Y == B)
    prob.add_constraint(picos.block([[t * np.eye(3), Y], [Y.T, t * np.eye(2)]]) >> 0)

    res = solve_with_clarabel(prob)

    assert res.solved
    assert res.objective == pytest.approx(np.linalg.norm(B, 2), abs=1e-7)
    np.testing.assert_allclose(Y.np, B, atol=1e-8)


def test_lyapunov_equation_with_symmetric_variable() -> None:
    rng = np.random.default_rng(6)
    n = 6
    A = rng.standard_normal((n, n)) / math.sqrt(n) - 1.5 * np.eye(n)
    G = rng.standard_normal((n, n))
    Q = np.eye(n) + 0.1 * G @ G.T / n
    X = picos.SymmetricVariable("X", (n, n))
    prob = picos.Problem()  # feasibility: "find"
    prob.add_constraint(A.T * X + X * A == -Q)
    prob.add_constraint(X >> 0)

    res = solve_with_clarabel(prob)

    X_ref = sla.solve_continuous_lyapunov(A.T, -Q)
    assert res.solved
    assert res.objective == pytest.approx(0.0)
    np.testing.assert_allclose(X.np, X_ref, atol=1e-7)


def test_schur_block_bound_on_lyapunov_decay() -> None:
    # min t s.t. [[A'X + XA, X], [X, -t I]] << 0 with X == Lyapunov solution:
    # by Schur, t = lambda_max(X (-(A'X + XA))^{-1} X) evaluated in NumPy.
    rng = np.random.default_rng(7)
    n = 4
    A = rng.standard_normal((n, n)) / 2 - 2 * np.eye(n)
    X_ref = sla.solve_continuous_lyapunov(A.T, -np.eye(n))
    X = picos.SymmetricVariable("X", (n, n))
    t = picos.RealVariable("t")
    prob = picos.Problem()
    prob.minimize = t
    prob.add_constraint(X == X_ref)
    prob.add_constraint(picos.block([[A.T * X + X * A, X], [X, -t * np.eye(n)]]) << 0)

    res = solve_with_clarabel(prob, **TIGHT)

    # A'X + XA = -I, so t = lambda_max(X X).
    expected = np.linalg.eigvalsh(X_ref @ X_ref)[-1]
    assert res.solved
    assert res.objective == pytest.approx(expected, rel=1e-7)


# ----------------------------------------------------------------------------
# Closed-form LPs and SOCPs
# ----------------------------------------------------------------------------


def test_lp_on_simplex_maximise_and_minimise() -> None:
    c = np.array([0.3, -1.2, 2.5, 0.7])
    x = picos.RealVariable("x", 4)
    prob = picos.Problem()
    prob.add_constraint(picos.sum(x) == 1)
    prob.add_constraint(x >= 0)

    prob.maximize = c.T * x
    res_max = solve_with_clarabel(prob)
    assert res_max.solved
    assert res_max.objective == pytest.approx(c.max(), abs=1e-8)
    np.testing.assert_allclose(np.ravel(x.np), np.eye(4)[2], atol=1e-7)

    prob.minimize = c.T * x + 5.0  # constant offset in the objective
    res_min = solve_with_clarabel(prob)
    assert res_min.objective == pytest.approx(c.min() + 5.0, abs=1e-8)


def test_nonsquare_box_lp_with_constants_on_both_sides() -> None:
    rng = np.random.default_rng(8)
    C = rng.standard_normal((2, 3))
    X = picos.RealVariable("X", (2, 3))
    prob = picos.Problem()
    prob.minimize = picos.sum(C ^ X)
    prob.add_constraint(-1 <= X)  # constant on the left
    prob.add_constraint(X - 2 <= 0)  # constant inside the expression

    res = solve_with_clarabel(prob)

    X_ref = np.where(C > 0, -1.0, 2.0)
    assert res.solved
    assert res.objective == pytest.approx(float(np.sum(C * X_ref)), abs=1e-7)
    np.testing.assert_allclose(X.np, X_ref, atol=1e-6)


def test_variable_bounds_with_gaps() -> None:
    # PICOS bounds on some entries only: lower = [0, -inf, 1], upper = [inf, 4, inf].
    x = picos.RealVariable("x", 3, lower=[0, -np.inf, 1], upper=[np.inf, 4, np.inf])
    prob = picos.Problem()
    prob.minimize = x[0] - x[1] + x[2]

    res = solve_with_clarabel(prob)

    assert res.solved
    assert res.objective == pytest.approx(-3.0, abs=1e-7)
    np.testing.assert_allclose(np.ravel(x.np), [0.0, 4.0, 1.0], atol=1e-7)


def test_soc_frobenius_norm_of_matrix_variable() -> None:
    rng = np.random.default_rng(9)
    B = rng.standard_normal((3, 2))
    X = picos.RealVariable("X", (3, 2))
    prob = picos.Problem()
    prob.minimize = picos.trace(B.T * X)
    prob.add_constraint(abs(X) <= 1)

    res = solve_with_clarabel(prob)

    assert res.solved
    assert res.objective == pytest.approx(-np.linalg.norm(B), abs=1e-7)
    np.testing.assert_allclose(X.np, -B / np.linalg.norm(B), atol=1e-6)


@pytest.mark.parametrize("kind", ["symmetric", "general"])
def test_frobenius_norm_of_square_variable_and_its_dual(kind: str) -> None:
    # min <C, X> s.t. ||X||_F <= 1: for symmetric X the optimum is -||C_s||_F with
    # C_s = (C + C')/2, for a general square X it is -||C||_F; the KKT conditions give the
    # cone's multiplier (||G||_F, vec(G)) with G = C_s or C.
    rng = np.random.default_rng(12)
    n = 4
    C = rng.standard_normal((n, n))
    if kind == "symmetric":
        X = picos.SymmetricVariable("X", n)
        G = (C + C.T) / 2
    else:
        X = picos.RealVariable("X", (n, n))
        G = C
    prob = picos.Problem()
    prob.minimize = (C | X).real
    con = prob.add_constraint(abs(X) <= 1)

    res = solve_with_clarabel(prob, **TIGHT)

    assert res.solved
    assert res.objective == pytest.approx(-np.linalg.norm(G), abs=1e-7)
    np.testing.assert_allclose(X.np, -G / np.linalg.norm(G), atol=1e-6)
    expected_dual = np.concatenate([[np.linalg.norm(G)], G.ravel(order="F")])
    np.testing.assert_allclose(res.dual(con), expected_dual, atol=1e-6)


def test_soc_abs_with_variable_bound() -> None:
    a = np.array([1.0, -2.0, 2.0])
    x = picos.RealVariable("x", 3)
    t = picos.RealVariable("t")
    prob = picos.Problem()
    prob.minimize = t
    prob.add_constraint(abs(x - a) <= t)  # SOCConstraint
    prob.add_constraint(x == 0)
    res = solve_with_clarabel(prob)
    assert isinstance(next(iter(prob.constraints.values())), pcons.SOCConstraint)
    assert res.objective == pytest.approx(3.0, abs=1e-7)


def test_scalar_absolute_value() -> None:
    y = picos.RealVariable("y")
    t = picos.RealVariable("t")
    prob = picos.Problem()
    prob.minimize = t
    con = prob.add_constraint(abs(y - 3) <= t)
    assert isinstance(con, pcons.AbsoluteValueConstraint)
    prob.add_constraint(y >= 5)
    res = solve_with_clarabel(prob)
    assert res.objective == pytest.approx(2.0, abs=1e-7)


def test_rotated_soc_and_squared_norm() -> None:
    # min u + v s.t. ||a||^2 <= u v  gives 2 ||a||.
    a = np.array([3.0, 4.0])
    x = picos.RealVariable("x", 2)
    u, v = picos.RealVariable("u"), picos.RealVariable("v")
    prob = picos.Problem()
    prob.minimize = u + v
    prob.add_constraint(x == a)
    prob.add_constraint(pcons.RSOCConstraint(x, u, v))
    res = solve_with_clarabel(prob)
    assert res.objective == pytest.approx(10.0, abs=1e-6)
    assert float(u.value) == pytest.approx(5.0, abs=1e-4)

    # Same cone through the RotatedSecondOrderCone set.
    prob = picos.Problem()
    prob.minimize = u + v
    prob.add_constraint(x == a)
    prob.add_constraint((u // v // x) << picos.RotatedSecondOrderCone())
    assert solve_with_clarabel(prob).objective == pytest.approx(10.0, abs=1e-6)

    # min ||x||^2 + c'x has optimum -||c||^2 / 4 at x = -c / 2.
    c = np.array([1.0, -2.0, 0.5])
    z, t = picos.RealVariable("z", 3), picos.RealVariable("t")
    prob = picos.Problem()
    prob.minimize = t + c.T * z
    con = prob.add_constraint(abs(z) ** 2 <= t)
    assert isinstance(con, pcons.SquaredNormConstraint)
    res = solve_with_clarabel(prob, **TIGHT)
    assert res.objective == pytest.approx(-c @ c / 4, abs=1e-8)
    # A smooth optimum: the point is only accurate to about sqrt(gap).
    np.testing.assert_allclose(np.ravel(z.np), -c / 2, atol=1e-4)


# ----------------------------------------------------------------------------
# Agreement with CVXOPT (through PICOS) and CVXPY + Clarabel
# ----------------------------------------------------------------------------


def _lyap_models(seed: int, n: int, sense: str = "min"):
    """min tr(W X) s.t. A'X + XA + Q << 0, |X| <= 100, in PICOS and CVXPY.

    The optimum is the Lyapunov solution (every feasible X dominates it), with
    linear growth around it, so solutions can be compared to solver accuracy.
    """
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / math.sqrt(n) - np.eye(n)
    G = rng.standard_normal((n, n))
    W = np.eye(n) + 0.3 * G @ G.T / n
    H = rng.standard_normal((n, n))
    Q = np.eye(n) + 0.2 * H @ H.T / n
    X = picos.SymmetricVariable("X", (n, n))
    prob = picos.Problem()
    if sense == "min":
        prob.minimize = picos.trace(W * X)
    else:
        prob.maximize = -picos.trace(W * X)
    prob.add_constraint(A.T * X + X * A + Q << 0)
    prob.add_constraint(X <= 100)
    prob.add_constraint(-100 <= X)

    Xc = cp.Variable((n, n), symmetric=True)
    obj = cp.trace(W @ Xc)
    cvx = cp.Problem(
        cp.Minimize(obj) if sense == "min" else cp.Maximize(-obj),
        [A.T @ Xc + Xc @ A + Q << 0, cp.abs(Xc) <= 100],
    )
    return prob, X, cvx, Xc, sla.solve_continuous_lyapunov(A.T, -Q)


@pytest.mark.parametrize(("seed", "sense"), [(10, "min"), (11, "max")])
def test_random_lyapunov_lmi_matches_cvxopt_and_cvxpy(seed: int, sense: str) -> None:
    prob, X, cvx, Xc, X_lyap = _lyap_models(seed, 5, sense)

    res = solve_with_clarabel(prob, **TIGHT)
    assert res.solved
    X_ours = X.np
    np.testing.assert_allclose(X_ours, X_lyap, atol=1e-6)

    cvx.solve(solver="CLARABEL", **TIGHT)
    assert res.objective == pytest.approx(cvx.value, abs=1e-6)
    np.testing.assert_allclose(X_ours, Xc.value, atol=1e-6)

    ref = _cvxopt_solve(prob)
    assert res.objective == pytest.approx(ref, abs=1e-6)
    np.testing.assert_allclose(X_ours, X.np, atol=1e-6)


@pytest.mark.parametrize("seed", [20, 21])
def test_random_socp_matches_cvxopt_and_cvxpy(seed: int) -> None:
    # A ball, k - 1 hyperplanes through a point x* of its boundary and an
    # inactive random cone; c is drawn inside the normal cone at x*, so x* is
    # the unique optimum with linear growth (comparable to solver accuracy).
    rng = np.random.default_rng(seed)
    k = 4
    x_star = rng.standard_normal(k)
    x_star /= np.linalg.norm(x_star)
    center = 0.2 * rng.standard_normal(k)
    radius = np.linalg.norm(x_star - center)
    Ah = rng.standard_normal((k - 1, k))
    bh = Ah @ x_star
    lam = rng.uniform(0.5, 1.5, k)
    c = -(lam[0] * (x_star - center) / radius + Ah.T @ lam[1:])
    F, g, h = rng.standard_normal((3, k)), rng.standard_normal(3), rng.standard_normal(k)
    d = np.linalg.norm(F @ x_star + g) - h @ x_star + 2.0

    x = picos.RealVariable("x", k)
    prob = picos.Problem()
    prob.minimize = c.T * x
    prob.add_constraint(abs(x - center) <= radius)
    prob.add_constraint(Ah * x <= bh)
    prob.add_constraint(abs(F * x + g) <= h.T * x + d)

    xc = cp.Variable(k)
    cvx = cp.Problem(
        cp.Minimize(c @ xc),
        [cp.norm(xc - center) <= radius, Ah @ xc <= bh, cp.norm(F @ xc + g) <= h @ xc + d],
    )

    res = solve_with_clarabel(prob, **TIGHT)
    assert res.solved
    x_ours = np.ravel(x.np)
    np.testing.assert_allclose(x_ours, x_star, atol=1e-6)
    cvx.solve(solver="CLARABEL", **TIGHT)
    assert res.objective == pytest.approx(cvx.value, abs=1e-6)
    np.testing.assert_allclose(x_ours, xc.value, atol=1e-6)
    assert res.objective == pytest.approx(_cvxopt_solve(prob), abs=1e-6)
    np.testing.assert_allclose(x_ours, np.ravel(x.np), atol=1e-6)


@pytest.mark.parametrize("seed", [30, 31])
def test_random_lp_maximise_matches_cvxopt_and_cvxpy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m, n = 8, 5
    G = rng.standard_normal((m, n))
    h = G @ rng.standard_normal(n) + rng.uniform(0.5, 1.5, m)
    E = rng.standard_normal((1, n))
    f = E @ rng.standard_normal(n)
    c = rng.standard_normal(n)

    x = picos.RealVariable("x", n, lower=-3 * np.ones(n), upper=3 * np.ones(n))
    prob = picos.Problem()
    prob.maximize = c.T * x
    prob.add_constraint(G * x <= h)
    prob.add_constraint(E * x == f)

    xc = cp.Variable(n)
    cvx = cp.Problem(cp.Maximize(c @ xc), [G @ xc <= h, E @ xc == f, cp.abs(xc) <= 3])

    res = solve_with_clarabel(prob, **TIGHT)
    assert res.solved
    x_ours = np.ravel(x.np)
    cvx.solve(solver="CLARABEL", **TIGHT)
    assert res.objective == pytest.approx(cvx.value, abs=1e-6)
    np.testing.assert_allclose(x_ours, xc.value, atol=1e-6)
    assert res.objective == pytest.approx(_cvxopt_solve(prob), abs=1e-6)


# ----------------------------------------------------------------------------
# Infeasible, unbounded, limits
# ----------------------------------------------------------------------------


def test_primal_infeasible_lp_leaves_variables_unset() -> None:
    x = picos.RealVariable("x", 2)
    prob = picos.Problem()
    prob.minimize = picos.sum(x)
    prob.add_constraint(x >= 1)
    prob.add_constraint(x[0] <= 0)
    res = solve_with_clarabel(prob)
    assert res.status == "PrimalInfeasible"
    assert not res.solved and not res.has_solution
    assert res.objective is None
    assert x.value is None


def test_primal_infeasible_sdp_leaves_previous_value_unchanged() -> None:
    X = picos.SymmetricVariable("X", (3, 3))
    X.value = np.eye(3) * 7.0
    prob = picos.Problem()
    prob.minimize = picos.trace(X)
    prob.add_constraint(X >> np.eye(3))
    prob.add_constraint(picos.trace(X) == 1)
    res = solve_with_clarabel(prob)
    assert res.status == "PrimalInfeasible"
    np.testing.assert_array_equal(X.np, np.eye(3) * 7.0)


def test_unbounded_problems_are_dual_infeasible() -> None:
    x = picos.RealVariable("x")
    prob = picos.Problem()
    prob.minimize = x
    prob.add_constraint(x <= 1)
    res = solve_with_clarabel(prob)
    assert res.status == "DualInfeasible"
    assert x.value is None

    lam = picos.RealVariable("lam")
    prob = picos.Problem()
    prob.maximize = lam
    prob.add_constraint(lam * np.eye(2) >> np.diag([1.0, 2.0]))
    assert solve_with_clarabel(prob).status == "DualInfeasible"


def test_iteration_limit_reports_status_without_values() -> None:
    prob, X, _, _, _ = _lyap_models(12, 5)
    res = solve_with_clarabel(prob, max_iter=2)
    assert res.status == "MaxIterations"
    assert X.value is None


# ----------------------------------------------------------------------------
# Data-level checks
# ----------------------------------------------------------------------------


def test_problem_data_reproduces_constraint_values() -> None:
    # At an arbitrary point, b - A x must equal the cone members evaluated by
    # PICOS (and svec'd by the reference implementation above).
    rng = np.random.default_rng(40)
    n = 4
    A0 = rng.standard_normal((n, n))
    X = picos.SymmetricVariable("X", (n, n))
    Y = picos.RealVariable("Y", (n, 2))
    t = picos.RealVariable("t")
    prob = picos.Problem()
    prob.maximize = picos.trace(X) - 2 * t + 1.5
    lmi = prob.add_constraint(A0.T * X + X * A0 + 3 * np.eye(n) << t * np.eye(n))
    big = prob.add_constraint(picos.block([[X, Y], [Y.T, t * np.eye(2)]]) >> 0)
    aff = prob.add_constraint(Y >= -1)
    eq = prob.add_constraint(picos.trace(X) == 2)
    soc = prob.add_constraint(abs(Y) <= t)

    data = problem_to_clarabel(prob)
    P, q, A, b, cones, offsets = data
    assert isinstance(data, ClarabelData)
    assert A.format == "csc" and P.format == "csc"
    rows_per_cone = [
        c.dim * (c.dim + 1) // 2 if type(c).__name__ == "PSDTriangleConeT" else c.dim for c in cones
    ]
    assert A.shape == (sum(rows_per_cone), X.dim + Y.dim + t.dim)
    assert P.nnz == 0
    assert [type(c).__name__ for c in cones] == [
        "ZeroConeT",
        "NonnegativeConeT",
        "SecondOrderConeT",
        "PSDTriangleConeT",
        "PSDTriangleConeT",
    ]

    Xv, Yv, tv = _sym(rng, n), rng.standard_normal((n, 2)), 0.7
    x = np.zeros(data.n)
    # A symmetric variable's columns are its entries, upper triangle by columns.
    iu, ju = np.triu_indices(n)
    by_columns = np.lexsort((iu, ju))
    x[offsets[X] : offsets[X] + X.dim] = Xv[iu[by_columns], ju[by_columns]]
    x[offsets[Y] : offsets[Y] + Y.dim] = Yv.ravel(order="F")
    x[offsets[t]] = tv
    s = b - A @ x

    def rows(con):
        r = data.constraint_rows[con]
        return s[r.start : r.stop]

    lmi_val = tv * np.eye(n) - (A0.T @ Xv + Xv @ A0 + 3 * np.eye(n))
    np.testing.assert_allclose(rows(lmi), _svec(lmi_val), atol=1e-12)
    big_val = np.block([[Xv, Yv], [Yv.T, tv * np.eye(2)]])
    np.testing.assert_allclose(rows(big), _svec(big_val), atol=1e-12)
    np.testing.assert_allclose(rows(aff), (Yv + 1).ravel(order="F"), atol=1e-12)
    np.testing.assert_allclose(rows(eq), [2 - np.trace(Xv)], atol=1e-12)
    np.testing.assert_allclose(rows(soc), np.r_[tv, Yv.ravel(order="F")], atol=1e-12)

    # Maximisation is negated for Clarabel; the own-sense objective is recovered.
    own = data.objective_sign * (q @ x) + data.objective_offset
    assert own == pytest.approx(np.trace(Xv) - 2 * tv + 1.5)


def test_lmi_dual_is_psd_certificate() -> None:
    # For min <C, X> s.t. X >> 0, tr X = 1, the LMI dual is C - lambda_min I.
    rng = np.random.default_rng(41)
    C = _sym(rng, 4)
    X = picos.SymmetricVariable("X", (4, 4))
    prob = picos.Problem()
    prob.minimize = picos.trace(C * X)
    psd = prob.add_constraint(X >> 0)
    prob.add_constraint(picos.trace(X) == 1)
    res = solve_with_clarabel(prob, **TIGHT)
    lam = np.linalg.eigvalsh(C)[0]
    np.testing.assert_allclose(res.dual(psd), C - lam * np.eye(4), atol=1e-6)


def test_symmetric_matrix_constraints_keep_one_triangle() -> None:
    # X == S and X <= 10 on a symmetric X state each off-diagonal condition
    # twice; a square but non-symmetric equality must keep all its rows.
    rng = np.random.default_rng(42)
    S = _sym(rng, 4)
    M = rng.standard_normal((3, 3))
    X = picos.SymmetricVariable("X", (4, 4))
    Y = picos.RealVariable("Y", (3, 3))
    prob = picos.Problem()
    prob.minimize = picos.trace(X) + picos.sum(Y)
    eq = prob.add_constraint(X == S)
    ineq = prob.add_constraint(X <= 10)
    full = prob.add_constraint(Y == M)

    data = problem_to_clarabel(prob)
    sizes = {c: r.stop - r.start for c, r in data.constraint_rows.items()}
    assert sizes[eq] == sizes[ineq] == 10
    assert sizes[full] == 9
    assert data.constraint_rows[eq].triangle and not data.constraint_rows[full].triangle

    res = solve_with_clarabel(prob)
    assert res.solved
    np.testing.assert_allclose(X.np, S, atol=1e-8)
    np.testing.assert_allclose(Y.np, M, atol=1e-8)
    assert res.dual(ineq).shape == (4, 4)
    np.testing.assert_allclose(res.dual(ineq), 0.0, atol=1e-7)  # inactive

    # min -sum(X) s.t. X <= S: stationarity gives y_ii = 1 and y_ij + y_ji = 2.
    prob = picos.Problem()
    prob.minimize = -picos.sum(X)
    ineq = prob.add_constraint(X <= S)
    res = solve_with_clarabel(prob)
    np.testing.assert_allclose(X.np, S, atol=1e-7)
    np.testing.assert_allclose(res.dual(ineq), np.ones((4, 4)), atol=1e-7)


def test_affine_duals_match_lagrange_multipliers() -> None:
    # min x0 + 2 x1 s.t. x >= [1, 3] (elementwise): multipliers are c itself.
    x = picos.RealVariable("x", 2)
    prob = picos.Problem()
    prob.minimize = x[0] + 2 * x[1]
    con = prob.add_constraint(x >= [1, 3])
    res = solve_with_clarabel(prob)
    assert res.objective == pytest.approx(7.0, abs=1e-8)
    np.testing.assert_allclose(res.dual(con).ravel(), [1.0, 2.0], atol=1e-7)


def test_timings_and_raw_vectors_are_reported() -> None:
    prob, _, _, _, _ = _lyap_models(13, 4)
    res = solve_with_clarabel(prob)
    assert res.iterations > 0
    assert res.solve_time > 0 and res.setup_time > 0
    assert res.x.shape == (res.data.n,)
    assert res.z.shape == res.s.shape == (res.data.m,)


# ----------------------------------------------------------------------------
# Refusals
# ----------------------------------------------------------------------------


def test_unsupported_constraint_kinds_raise_type_error() -> None:
    x = picos.RealVariable("x", 3)
    t = picos.RealVariable("t")
    for con in (picos.Norm(x, 1) <= t, picos.max(x) <= t, abs(x) ** 2 <= t * t):
        prob = picos.Problem()
        prob.minimize = t
        prob.add_constraint(con)
        with pytest.raises(TypeError, match=type(con).__name__):
            solve_with_clarabel(prob)


def test_complex_lmi_and_integer_variables_raise_type_error() -> None:
    H = picos.HermitianVariable("H", (2, 2))
    prob = picos.Problem()
    prob.minimize = picos.trace(H).real
    prob.add_constraint(H >> 0)
    with pytest.raises(TypeError, match=r"HermitianVariable|ComplexLMIConstraint"):
        problem_to_clarabel(prob)

    k = picos.IntegerVariable("k")
    prob = picos.Problem()
    prob.minimize = k
    prob.add_constraint(k >= 0.5)
    with pytest.raises(TypeError, match="IntegerVariable"):
        problem_to_clarabel(prob)


def test_nonlinear_objective_and_unknown_setting_raise_type_error() -> None:
    x = picos.RealVariable("x", 2)
    prob = picos.Problem()
    prob.minimize = abs(x) ** 2
    with pytest.raises(TypeError, match=r"[oO]bjective"):
        problem_to_clarabel(prob)

    prob = picos.Problem()
    prob.minimize = picos.sum(x)
    prob.add_constraint(x >= 0)
    with pytest.raises(TypeError, match="no_such_setting"):
        solve_with_clarabel(prob, no_such_setting=1)
