"""The linear fast path of solve_dde (LinearRHS) and the closed loop's use of it.

The references are independent of the fast path: exact (manufactured and closed-form)
solutions, the same equations given to the stepper as a plain function (the general path,
which must take the very same steps), and the closed loop written term by term.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import dobc_control as dc
from dobc_control.dde import LinearRHS, solve_dde
from dobc_control.examples import fighter
from dobc_control.profiles import (
    ConstantUncertainty,
    DiagonalSinusoidUncertainty,
    PiecewiseConstantUncertainty,
    SmoothRandomUncertainty,
    profile_at,
)
from dobc_control.simulate import closed_loop


class Manufactured(LinearRHS):
    r"""x' = A(t) x + sum_j A_dj(t) x(t - tau_j(t)) + c(t) with the exact solution xs(t).

    A(t) = A0 + sin(t) A1 and A_dj(t) = cos(t + j) Ad_j; c(t) is chosen so that xs solves it.
    """

    def __init__(self, seed: int, n: int, taus):
        rng = np.random.default_rng(seed)
        self.A0 = rng.normal(size=(n, n)) - 2 * np.eye(n)
        self.A1 = 0.5 * rng.normal(size=(n, n))
        self.Ad = [0.8 * rng.normal(size=(n, n)) for _ in taus]
        self.freq = rng.uniform(0.5, 2.0, size=n)
        self.phase = rng.uniform(0, 2 * np.pi, size=n)
        self.taus = taus
        self.calls = 0

    def xs(self, t):
        return np.sin(self.freq * t + self.phase)

    def dxs(self, t):
        return self.freq * np.cos(self.freq * t + self.phase)

    def A(self, t):
        return self.A0 + math.sin(t) * self.A1

    def Ad_j(self, j, t):
        return math.cos(t + j) * self.Ad[j]

    def c(self, t):
        out = self.dxs(t) - self.A(t) @ self.xs(t)
        for j, tau in enumerate(self.taus):
            out -= self.Ad_j(j, t) @ self.xs(t - tau(t))
        return out

    def stage_matrices(self, times):
        self.calls += 1
        A = np.array([self.A(t) for t in times])
        Ad = np.array([[self.Ad_j(j, t) for j in range(len(self.taus))] for t in times])
        if len(self.taus) == 1:
            Ad = Ad[:, 0]
        return A, Ad, np.array([self.c(t) for t in times])

    def plain(self, t, x, xd):
        """The same right-hand side written out, for the general path."""
        xd = xd if len(self.taus) > 1 else xd[None]
        out = self.A(t) @ x + self.c(t)
        for j, row in enumerate(xd):
            out = out + self.Ad_j(j, t) @ row
        return out


def vanishing(t):
    return 0.5 + 0.5 * np.sin(t)  # zero at 3 pi / 2: steps longer than the delay there


@pytest.mark.parametrize("taus", [[vanishing], [lambda t: 0.4 + 0.0 * t, vanishing]])
def test_linear_path_meets_the_exact_solution(taus):
    rhs = Manufactured(1, 3, taus)
    te = np.linspace(0.0, 10.0, 101)
    tau = taus[0] if len(taus) == 1 else taus
    sol = solve_dde(rhs, (0.0, 10.0), rhs.xs, tau, rtol=1e-9, atol=1e-12, t_eval=te, tau_max=1.0)
    assert sol.success and rhs.calls > 0
    assert sol.nfixed_point > 0  # the vanishing delay made some steps iterate
    exact = np.array([rhs.xs(t) for t in te]).T
    assert np.max(np.abs(sol.y - exact)) < 1e-7


def test_linear_path_takes_the_same_steps_as_the_plain_call():
    rhs = Manufactured(4, 4, [vanishing])
    kw = dict(rtol=1e-6, atol=1e-9, t_eval=np.linspace(0.0, 8.0, 81), tau_max=1.0)
    fast = solve_dde(rhs, (0.0, 8.0), rhs.xs, vanishing, **kw)
    plain = solve_dde(rhs.plain, (0.0, 8.0), rhs.xs, vanishing, **kw)
    assert (fast.naccept, fast.nreject, fast.nfev) == (plain.naccept, plain.nreject, plain.nfev)
    np.testing.assert_allclose(fast.y, plain.y, rtol=0, atol=1e-12)


def test_prefetched_steps_are_the_plain_steps_in_pairs(loop):
    """The paper's loop by the joint path (the second step of a pair reuses coefficients,
    delayed times and delayed values evaluated by the first) against the same loop as a plain
    function, step by step: the same steps and values (to round-off); and the steps do come in
    pairs of equal length."""
    plant, exo, design = loop
    rhs = closed_loop(plant, exo, design).rhs()
    z0 = np.concatenate([fighter.X0, fighter.XI0, fighter.XI_HAT0 + fighter.L_PRINTED @ fighter.X0])
    steps = {"fast": [], "plain": []}
    runs = {}
    for key, fun in (("fast", rhs), ("plain", lambda t, z, zd: rhs(t, z, zd))):
        runs[key] = solve_dde(
            fun, (0.0, 20.0), z0, plant.tau, method="TSIT5", rtol=1e-6, atol=1e-9,
            tau_max=plant.tau_max, t_eval=np.linspace(0.0, 20.0, 201),
            on_step=lambda t_old, t_new, _k=key: steps[_k].append((t_old, t_new)),
        )  # fmt: skip
    # the two evaluate f in different orders: their round-off, fed back through the step size
    # controller, moves the later step times by parts in 1e9
    assert len(steps["fast"]) == len(steps["plain"])
    assert runs["fast"].nfev == runs["plain"].nfev
    np.testing.assert_allclose(steps["fast"], steps["plain"], rtol=1e-7, atol=0)
    assert runs["fast"].nfixed_point > 0  # the delay vanishes: some steps overlap it
    np.testing.assert_allclose(runs["fast"].y, runs["plain"].y, rtol=0, atol=1e-9)
    assert np.abs(runs["fast"].y).max() > 0.1  # the tolerance is small against the signals
    lengths = np.diff(np.array(steps["fast"]), axis=1)[:, 0]
    repeated = np.mean(lengths[1:] == lengths[:-1])
    assert 0.3 < repeated <= 0.5 + 1e-9  # about every other step repeats the one before


class Paul(LinearRHS):
    """x' = -x(t - 1) with constant coefficients: A and A_d as single matrices, no forcing."""

    def stage_matrices(self, times):
        return np.zeros((1, 1)), -np.ones((1, 1)), None


def test_constant_coefficients_meet_pauls_solution():
    te = np.linspace(0.0, 6.0, 61)
    sol = solve_dde(Paul(), (0.0, 6.0), np.array([1.0]), 1.0, rtol=1e-9, atol=1e-12, t_eval=te)
    exact = [
        sum((-1) ** k * (t - k + 1) ** k / math.factorial(k) for k in range(math.floor(t) + 2))
        for t in te
    ]
    np.testing.assert_allclose(sol.y[0], exact, atol=1e-8)


class Traces(LinearRHS):
    """B independent linear systems with their own A_b(t), A_d,b and delays (batch mode)."""

    def __init__(self, A, A1, Ad):
        self.A, self.A1, self.Ad = A, A1, Ad

    def stage_matrices(self, times):
        s = np.sin(times)[:, None, None, None]
        A = self.A[None] + s * self.A1[None]
        return A, np.broadcast_to(self.Ad, A.shape), None


def test_batch_linear_path_matches_each_trace_alone():
    B, nb = 4, 2
    rng = np.random.default_rng(7)
    A = rng.normal(size=(B, nb, nb)) - 1.5 * np.eye(nb)
    A1 = 0.3 * rng.normal(size=(B, nb, nb))
    Ad = 0.7 * rng.normal(size=(B, nb, nb))
    ph = rng.uniform(0, 2 * np.pi, size=B)
    y0 = np.tile([1.0, -0.5], B)
    te = np.linspace(0, 6, 61)
    sol = solve_dde(
        Traces(A, A1, Ad), (0, 6), y0, lambda t: 0.5 + 0.45 * np.sin(t + ph), batch=B,
        tau_max=1.0, rtol=1e-8, atol=1e-11, t_eval=te,
    )  # fmt: skip
    assert sol.success
    for b in range(B):
        one = solve_dde(
            lambda t, y, yd, _b=b: (A[_b] + np.sin(t) * A1[_b]) @ y + Ad[_b] @ yd,
            (0, 6), y0[:nb], lambda t, _b=b: 0.5 + 0.45 * np.sin(t + ph[_b]), tau_max=1.0,
            rtol=1e-10, atol=1e-13, t_eval=te,
        )  # fmt: skip
        assert np.max(np.abs(sol.y[b * nb : (b + 1) * nb] - one.y)) < 1e-6


def test_batch_with_shared_constant_matrices():
    class Shared(LinearRHS):
        def stage_matrices(self, times):
            return np.zeros((1, 1)), -np.ones((1, 1)), None

    taus = np.array([0.3, 0.7, 1.0])
    sol = solve_dde(Shared(), (0, 3), np.ones(3), taus, batch=3, rtol=1e-9, atol=1e-12)
    for b, tau in enumerate(taus):
        one = solve_dde(lambda t, y, yd: -yd, (0, 3), [1.0], tau, rtol=1e-11, atol=1e-13)
        assert abs(sol.y[b, -1] - one.y[0, -1]) < 1e-7


def test_wrong_matrix_shapes_are_named():
    class Wrong(LinearRHS):
        def stage_matrices(self, times):
            return np.zeros((times.size, 2, 2)), np.zeros((3, 3)), None

    with pytest.raises(ValueError, match=r"fun.stage_matrices must return A of shape"):
        solve_dde(Wrong(), (0, 1), np.ones(3), 0.5)


def test_base_class_requires_stage_matrices():
    with pytest.raises(NotImplementedError):
        LinearRHS()(0.0, np.ones(1), np.ones(1))


# --------------------------------------------------------------------- the closed loop
@pytest.fixture(scope="module")
def loop():
    plant, exo = fighter.plant(), fighter.exosystem()
    design = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)
    return plant, exo, design


def _term_by_term(plant, exo, design, t, z, zd, d=None):
    """z' of the closed loop written from (1), (3), (6), (8) and (11)-(13), term by term."""
    n, q = plant.nstates, exo.nstates
    x, xd = z[:n], zd[:n]
    sigma = z[-q:]
    xi_hat = sigma - design.L @ x
    d_hat = exo.V @ xi_hat
    u = design.K @ x - d_hat
    if d is None:
        xi = z[n : n + q]
        d = exo.V @ xi
    F = plant.F(t)
    dA, dAd = plant.Dunc @ F @ plant.E1, plant.Dunc @ F @ plant.E2
    dx = (plant.A + dA) @ x + (plant.Ad + dAd) @ xd + plant.B @ (u + d)
    dsigma = (exo.W + design.L @ plant.B @ exo.V) @ xi_hat + design.L @ (
        plant.A @ x + plant.Ad @ xd + plant.B @ u
    )
    parts = [dx] + ([exo.W @ z[n : n + q]] if z.size > n + q else []) + [dsigma]
    return np.concatenate(parts)


def test_closed_loop_coefficients_equal_the_loop_term_by_term(loop):
    plant, exo, design = loop
    rhs = closed_loop(plant, exo, design).rhs()
    rng = np.random.default_rng(0)
    times = np.array([0.3, 1.1, 2.7, 4.0])
    z, zd = rng.normal(size=(4, 9)), rng.normal(size=(4, 9))
    A, Ad, c = rhs.stage_matrices(times)
    assert c is None
    for i, t in enumerate(times):
        expected = _term_by_term(plant, exo, design, t, z[i], zd[i])
        np.testing.assert_allclose(A[i] @ z[i] + Ad[i] @ zd[i], expected, atol=1e-12)
        np.testing.assert_allclose(rhs(t, z[i], zd[i]), expected, atol=1e-12)


@pytest.mark.parametrize(
    "F",
    [
        None,
        ConstantUncertainty(np.diag([0.5, -0.25, 1.0])),
        SmoothRandomUncertainty((3, 3), seed=5),
        PiecewiseConstantUncertainty((3, 3), seed=2, dwell=0.7),
    ],
    ids=["printed", "constant", "smooth", "piecewise"],
)
def test_joint_coefficients_equal_the_loop_term_by_term(loop, F):
    """stage_joint's [A | A_d | c] (one sine product for the sinusoid forms of F, the general
    route for the others) applied to [z; z_d; 1], against the loop written term by term."""
    plant, exo, design = loop
    if F is not None:
        plant = plant.replace(F=F)
    rhs = closed_loop(plant, exo, design).rhs()
    times = np.array([0.0, 0.3, 1.1, 2.7, 4.0, 19.5])
    joint = np.full((times.size, 9, 19), np.nan)
    rhs.stage_joint(times, joint)
    rng = np.random.default_rng(2)
    for i, t in enumerate(times):
        z, zd = rng.normal(size=9), rng.normal(size=9)
        expected = _term_by_term(plant, exo, design, t, z, zd)
        np.testing.assert_allclose(joint[i] @ np.r_[z, zd, 1.0], expected, atol=1e-12)


def test_joint_coefficients_with_a_signal_and_without_uncertainty(loop):
    plant, exo, design = loop
    signal = lambda t: np.array([np.sin(1.5 * t), 0.2])  # noqa: E731
    rhs = closed_loop(plant.replace(F=None), exo, design, exo_in_state=False).rhs(signal)
    times = np.array([0.5, 2.0, 3.5])
    joint = np.full((times.size, 6, 13), np.nan)
    rhs.stage_joint(times, joint)
    rng = np.random.default_rng(3)
    for i, t in enumerate(times):
        z, zd = rng.normal(size=6), rng.normal(size=6)
        np.testing.assert_allclose(joint[i] @ np.r_[z, zd, 1.0], rhs(t, z, zd), atol=1e-12)
        np.testing.assert_allclose(joint[i, :, -1], rhs(t, 0 * z, 0 * zd), atol=1e-12)


def test_closed_loop_with_a_signal_and_without_uncertainty(loop):
    plant, exo, design = loop
    still = plant.replace(F=None)
    signal = lambda t: np.array([np.sin(1.5 * t), 0.2])  # noqa: E731
    rhs = closed_loop(still, exo, design, exo_in_state=False).rhs(signal)
    times = np.array([0.5, 2.0])
    A, Ad, c = rhs.stage_matrices(times)
    assert A.ndim == 2 and Ad.ndim == 2 and c.shape == (2, 6)
    rng = np.random.default_rng(1)
    for t in times:
        z, zd = rng.normal(size=6), rng.normal(size=6)
        got = A @ z + Ad @ zd + c[list(times).index(t)]
        np.testing.assert_allclose(got, rhs(t, z, zd), atol=1e-12)


# ------------------------------------------------------------- vectorised realisations
@pytest.mark.parametrize(
    "F",
    [
        DiagonalSinusoidUncertainty((0.5, 0.5, 0.5), (1.0, 1.0, 1.0), (0.0, np.pi / 2, 0.0)),
        DiagonalSinusoidUncertainty((0.3, 0.9), (1.0, 2.0), (0.1, 0.2), shape=(2, 3)),
        ConstantUncertainty(np.diag([0.5, -0.25])),
        SmoothRandomUncertainty((2, 3), seed=5),
        PiecewiseConstantUncertainty((3, 2), seed=2, dwell=0.7),
    ],
    ids=["paper", "rectangular", "constant", "smooth", "piecewise"],
)
def test_vectorised_realisation_equals_its_calls(F):
    times = np.array([0.0, 0.35, 0.7, 1.3, 2.1, 4.9])
    np.testing.assert_allclose(F.at_times(times), [F(t) for t in times], rtol=0, atol=1e-15)


def test_generic_callable_is_evaluated_call_by_call():
    times = np.array([0.1, 0.2])
    got = profile_at(lambda t: np.array([[np.cos(t)]]), times)
    np.testing.assert_allclose(got[:, 0, 0], np.cos(times))
