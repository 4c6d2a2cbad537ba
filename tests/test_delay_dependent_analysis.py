"""Delay-dependent stability conditions, checked against references they do not compute.

References used here:

* The exact delay margin of the benchmark (6.17258), computed by ``delay_margin`` from the
  imaginary-axis crossings (Chen, Gu and Nett 1995), a method that shares nothing with the LMIs.
* The closed-form stability limit of x' = a x + ad x(t - h): h* = arccos(-a/ad)/sqrt(ad^2 - a^2).
* Published bounds for the benchmark: Jensen 4.472 and Wirtinger 6.059 for a constant delay
  (Seuret and Gouaisbaut 2013, Table 1); Wirtinger with the reciprocally convex combination
  4.703, 2.420, 2.137 for |tau'| <= 0.1, 0.5, 0.8 (Seuret and Gouaisbaut 2013, Table 2).
* The Lyapunov-Krasovskii functional built from a certificate, evaluated on a simulated
  trajectory (``solve_dde``): it must decrease.
* The Bessel-Legendre inequality itself, by quadrature on explicit functions (equality for
  polynomials of degree <= N, the case of Bessel's inequality with a complete projection).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.polynomial import legendre

import dobc_control as dc
from dobc_control.lmi.core.solve import solve_problem
from dobc_control.lmi.stability.check import (
    _legendre_rows,
    _selectors,
    check_delay_certificate,
    delay_condition,
    functional_value,
    inequality_matrix,
)
from dobc_control.lmi.stability.model import build_delay_problem

A_BENCH = np.array([[-2.0, 0.0], [0.0, -0.9]])
AD_BENCH = np.array([[-1.0, 0.0], [-1.0, -1.0]])
EXACT_MARGIN = 6.17258


def _certified(h, tau_rate=0.0, method="wirtinger", order=None, A=A_BENCH, Ad=AD_BENCH):
    return dc.delay_dependent_stability(
        A, Ad, tau_max=h, tau_rate=tau_rate, method=method, order=order
    ).feasible


# ----------------------------------------------------------------------------------------
# Constant delay: published numbers, the exact margin, the hierarchy
# ----------------------------------------------------------------------------------------


def test_exact_margin_reference():
    assert dc.delay_margin(A_BENCH, AD_BENCH) == pytest.approx(EXACT_MARGIN, abs=1e-5)


@pytest.mark.parametrize(("method", "published"), [("jensen", 4.472), ("wirtinger", 6.059)])
def test_constant_delay_bounds_match_the_literature(method, published):
    res = dc.delay_dependent_stability(A_BENCH, AD_BENCH, method=method)
    assert res.feasible and not res.cap_reached
    assert res.tau_max == pytest.approx(published, rel=2e-4)
    assert res.tau_max < dc.delay_margin(A_BENCH, AD_BENCH)
    # The reported bound is certified by the numpy check, at that bound.
    condition = delay_condition(A_BENCH, AD_BENCH, res.tau_max, 0.0, method)
    assert check_delay_certificate(condition, res.certificate).feasible
    assert res.max_eig < 0
    # The bisection's log brackets the bound to 1e-4: a failure just above it.
    above = [h for h, ok, _ in res.log if not ok and h > res.tau_max]
    assert min(above) <= res.tau_max * (1 + 1e-4)


def test_bessel_legendre_hierarchy_approaches_the_exact_margin_from_below():
    margin = dc.delay_margin(A_BENCH, AD_BENCH)

    def holds(h, N):
        return _certified(h, method="bessel-legendre", order=N)

    # N = 0 and 1 are Jensen's 4.472 and Wirtinger's 6.059 (Seuret and Gouaisbaut 2015, Table 1).
    assert holds(4.471, 0) and not holds(4.474, 0)
    assert holds(6.058, 1) and not holds(6.061, 1)
    # Each order certifies where the one below fails, and the hierarchy closes on the margin.
    assert holds(6.061, 2) and holds(6.164, 2)
    assert holds(margin - 1e-3, 4)
    assert not any(holds(margin * (1 + 1e-4), N) for N in range(5))


def test_scalar_closed_form_limit():
    a, ad = -1.0, -2.0
    exact = math.acos(-a / ad) / math.sqrt(ad**2 - a**2)
    assert dc.delay_margin([[a]], [[ad]]) == pytest.approx(exact, rel=1e-9)
    jensen = dc.delay_dependent_stability([[a]], [[ad]], method="jensen").tau_max
    order3 = dc.delay_dependent_stability([[a]], [[ad]], method="bessel-legendre", order=3)
    assert 0 < jensen < order3.tau_max < exact
    assert order3.tau_max == pytest.approx(exact, rel=1e-3)
    # Just above the exact limit no condition may hold.
    assert not _certified(exact * 1.001, method="bessel-legendre", order=3, A=[[a]], Ad=[[ad]])


# ----------------------------------------------------------------------------------------
# Time-varying delays
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(("rate", "published"), [(0.1, 4.703), (0.5, 2.420), (0.8, 2.137)])
def test_wirtinger_rcc_matches_the_published_table(rate, published):
    assert _certified(published * 0.999, tau_rate=rate)
    assert not _certified(published * 1.002, tau_rate=rate)


def test_time_varying_bounds_fall_with_the_rate_and_wirtinger_beats_jensen():
    constant = dc.delay_dependent_stability(A_BENCH, AD_BENCH, method="jensen").tau_max
    rates = [0.1, 0.5, 0.8, None]
    jensen = [
        dc.delay_dependent_stability(A_BENCH, AD_BENCH, tau_rate=r, method="jensen").tau_max
        for r in rates
    ]
    assert all(b < constant for b in jensen)
    assert all(b2 < b1 for b1, b2 in itertools.pairwise(jensen))
    for rate, bound in zip(rates, jensen, strict=True):
        assert _certified(bound * 1.01, tau_rate=rate)
        assert not _certified(bound * 1.01, tau_rate=rate, method="jensen")
    # Unknown rate: below the mu = 0.8 bound, above Jensen's.
    assert not _certified(2.137 * 1.002, tau_rate=None)
    # A rate above 1 cannot beat the unknown rate for Jensen (its Q term is useless there).
    assert not _certified(jensen[-1] * 1.001, tau_rate=1.5, method="jensen")


def test_a_second_solver_gives_the_same_verdicts():
    # CVXOPT (a Schur-complement interior-point method) instead of Clarabel.
    for h, expected in [(4.46, True), (4.48, False)]:
        res = dc.delay_dependent_stability(
            A_BENCH, AD_BENCH, tau_max=h, method="jensen", solver="cvxopt"
        )
        assert res.feasible is expected
    res = dc.delay_dependent_stability(
        A_BENCH, AD_BENCH, tau_max=2.0, tau_rate=0.5, solver="cvxopt"
    )
    assert res.feasible and res.report.feasible


def test_time_varying_bound_stays_below_the_exact_margin():
    res = dc.delay_dependent_stability(A_BENCH, AD_BENCH, tau_rate=0.1, method="jensen")
    assert res.tau_max < dc.delay_margin(A_BENCH, AD_BENCH)
    assert "|tau'| <= 0.1" in str(res)


# ----------------------------------------------------------------------------------------
# The certificate: two transcriptions, the functional along trajectories
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("rate", "method", "order"),
    [(0.0, "bessel-legendre", 2), (0.3, "wirtinger", None), (None, "jensen", None)],
)
def test_picos_model_and_numpy_check_agree(rate, method, order):
    condition = delay_condition(A_BENCH, AD_BENCH, 1.5, rate, method, order)
    model = build_delay_problem(condition)
    assert solve_problem(model.problem)["ok"]
    certificate = model.certificate()
    report = check_delay_certificate(condition, certificate)
    # The solver's level t is max(largest eigenvalue of the negatives, -smallest of the
    # positives), recomputed here from the numpy matrices.
    level = max(report.max_eig, -report.min_positive)
    assert float(model.level.value) == pytest.approx(level, abs=1e-6)
    assert report.feasible and "satisfies" in str(report)
    # A certificate with R negated must fail, and the check must say where.
    broken = dict(certificate, R=-certificate["R"])
    bad = check_delay_certificate(condition, broken)
    assert not bad.feasible and "R > 0" in bad.violated


def _trajectory_functional(A, Ad, h, rate, method, order, tau, t_end=30.0):
    res = dc.delay_dependent_stability(A, Ad, tau_max=h, tau_rate=rate, method=method, order=order)
    assert res.feasible
    condition = delay_condition(np.asarray(A, float), np.asarray(Ad, float), h, rate, method, order)
    sol = dc.solve_dde(
        lambda t, x, xd: A @ x + Ad @ xd,
        (0.0, t_end),
        np.array([1.0, -0.5]),
        tau,
        dense_output=True,
        tau_max=h,
        rtol=1e-9,
        atol=1e-12,
    )
    tau_of = np.vectorize(tau) if callable(tau) else (lambda s: np.full_like(s, tau))

    def x(s):
        return sol.sol(np.asarray(s, float)).T

    def xdot(s):
        s = np.asarray(s, float)
        return x(s) @ A.T + x(s - tau_of(s)) @ Ad.T

    times = np.linspace(h, t_end, 60)
    return np.array(
        [
            functional_value(condition, res.certificate, x, xdot, t, tau_of(np.array([t]))[0])
            for t in times
        ]
    )


@pytest.mark.parametrize(
    ("h", "rate", "method", "order", "tau"),
    [
        (6.1, 0.0, "bessel-legendre", 2, 6.1),
        (2.3, 0.5, "wirtinger", None, lambda t: 1.15 * (1 + math.sin(0.4 * t))),
        (1.8, None, "jensen", None, lambda t: 0.9 * (1 + math.sin(5 * t))),
        (3.6, 0.1, "jensen", None, lambda t: 1.8 * (1 + math.sin(t / 18))),
        (2.1, None, "wirtinger", None, lambda t: 1.05 * (1 + math.sin(4 * t))),
    ],
)
def test_functional_decreases_along_a_simulated_trajectory(h, rate, method, order, tau):
    V = _trajectory_functional(A_BENCH, AD_BENCH, h, rate, method, order, tau)
    assert V[0] > 0
    assert np.all(np.diff(V) < 1e-9 * V[0])
    assert V[-1] < 0.5 * V[0]


def test_bessel_legendre_inequality_by_quadrature():
    """(A6): h int xdot' R xdot >= sum_k (2k+1) (E_k xi)' R (E_k xi), equality for degree <= N."""
    h, N = 1.7, 3
    R = np.array([[2.0, 0.3], [0.3, 1.0]])
    nodes, weights = legendre.leggauss(40)
    s = -h / 2 + h / 2 * nodes  # s - t on [-h, 0]
    w = h / 2 * weights
    rows = _legendre_rows(_selectors(2, N + 2), N)
    for degree, equality in [(N + 1, True), (N + 3, False)]:
        coef = np.random.default_rng(degree).normal(size=(degree + 1, 2))
        xs = np.polynomial.polynomial.polyval(s, coef).T  # x(t + s), polynomial of `degree`
        dx = np.polynomial.polynomial.polyval(s, np.polynomial.polynomial.polyder(coef)).T
        moments = [
            w @ (legendre.legval(2 * s / h + 1, np.eye(k + 1)[k])[:, None] * xs) / h
            for k in range(N)
        ]
        ends = np.polynomial.polynomial.polyval(np.array([0.0, -h]), coef).T
        xi = np.concatenate([ends[0], ends[1], *moments])  # [x(t); x(t-h); Omega_0..N-1]
        lhs = h * w @ np.einsum("ki,ij,kj->k", dx, R, dx)
        rhs = sum((2 * k + 1) * (rows[k] @ xi) @ R @ (rows[k] @ xi) for k in range(N + 1))
        if equality:
            assert lhs == pytest.approx(rhs, rel=1e-10)
        else:
            assert lhs > rhs * (1 + 1e-6)


# ----------------------------------------------------------------------------------------
# Special systems, bad input, the result
# ----------------------------------------------------------------------------------------


def test_stable_for_every_delay_reaches_the_cap():
    res = dc.delay_dependent_stability(
        -2 * np.eye(2), 0.5 * np.eye(2), method="jensen", tau_cap=10.0
    )
    assert math.isinf(dc.delay_margin(-2 * np.eye(2), 0.5 * np.eye(2)))
    assert res.cap_reached and res.feasible and res.tau_max == 10.0
    assert "cap" in str(res)


def test_not_stable_without_delay_certifies_nothing():
    A, Ad = np.array([[0.5, 0.0], [0.0, -1.0]]), -0.2 * np.eye(2)
    res = dc.delay_dependent_stability(A, Ad)
    assert not res.feasible and res.tau_max == 0.0 and res.solves == 0
    assert "not Hurwitz" in str(res)
    verdict = dc.delay_dependent_stability(A, Ad, tau_max=0.1)
    assert not verdict.feasible and verdict.certificate is None


def test_result_is_frozen_and_readable():
    res = dc.delay_dependent_stability(A_BENCH, AD_BENCH, tau_max=4.0, method="jensen")
    assert res.feasible and res.solves >= 1 and "certified" in str(res)
    assert "DelayStabilityResult(method='jensen'" in repr(res)
    with pytest.raises(AttributeError):
        res.tau_max = 1.0  # type: ignore[misc]
    assert set(res.certificate) == {"P", "S", "R"}


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"A": [[1, 2, 3]]}, "A"),
        ({"A": [[np.nan, 0], [0, 1]]}, "A"),
        ({"Ad": np.eye(3)}, "Ad"),
        ({"Ad": "x"}, "Ad"),
        ({"tau_max": -1.0}, "tau_max"),
        ({"tau_max": math.inf}, "tau_max"),
        ({"tau_max": "one"}, "tau_max"),
        ({"tau_rate": -0.1}, "tau_rate"),
        ({"tau_rate": math.nan}, "tau_rate"),
        ({"method": "free-weighting"}, "method"),
        ({"method": "jensen", "order": 2}, "order"),
        ({"method": "bessel-legendre"}, "order"),
        ({"method": "bessel-legendre", "order": -1}, "order"),
        ({"method": "bessel-legendre", "order": 2, "tau_rate": 0.2}, "tau_rate"),
        ({"tau_cap": 0.0}, "tau_cap"),
        ({"solver": "no-such-solver"}, "solver"),
    ],
)
def test_bad_input_names_the_argument(kwargs, name):
    args = {"A": A_BENCH, "Ad": AD_BENCH, **kwargs}
    with pytest.raises(ValueError, match=name):
        dc.delay_dependent_stability(args.pop("A"), args.pop("Ad"), **args)


def test_inequality_matrix_is_symmetric_for_unsymmetric_slack():
    condition = delay_condition(A_BENCH, AD_BENCH, 1.0, 0.5, "wirtinger")
    rng = np.random.default_rng(1)
    certificate = {k: rng.normal(size=(r, c)) for k, (r, c, _) in condition.unknowns.items()}
    for inequality in condition.inequalities:
        M = inequality_matrix(inequality, certificate)
        assert np.allclose(M, M.T)
    with pytest.raises(ValueError, match="missing 'X'"):
        check_delay_certificate(condition, {k: v for k, v in certificate.items() if k != "X"})
    with pytest.raises(ValueError, match="shape"):
        check_delay_certificate(condition, dict(certificate, R=np.eye(3)))


# ----------------------------------------------------------------------------------------
# Random systems
# ----------------------------------------------------------------------------------------


@settings(
    max_examples=8, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    n=st.integers(2, 3),
    seed=st.integers(0, 2**31 - 1),
    rate=st.sampled_from([0.0, 0.4, None]),
)
def test_random_systems_never_pass_the_exact_margin(n, seed, rate):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) - 2.0 * np.eye(n)
    Ad = rng.normal(scale=0.8, size=(n, n))
    res = dc.delay_dependent_stability(A, Ad, tau_rate=rate, method="jensen", tau_cap=10.0)
    if np.linalg.eigvals(A + Ad).real.max() >= 0:
        assert not res.feasible and res.tau_max == 0.0
        return
    if res.feasible:
        condition = delay_condition(A, Ad, res.tau_max, rate, "jensen")
        assert check_delay_certificate(condition, res.certificate).feasible
        assert res.tau_max < dc.delay_margin(A, Ad)
    # A verdict at a given bound agrees with its own numpy check.
    verdict = dc.delay_dependent_stability(A, Ad, tau_max=0.5, tau_rate=rate, method="jensen")
    assert verdict.feasible == (verdict.report is not None and verdict.report.feasible)
