"""robust_state_feedback and the harmonic steady state against independent references."""

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

import dobc_control as dc
from dobc_control.analysis.baselines import (
    robust_feedback_lmi_matrix,
    robust_state_feedback,
    verify_robust_feedback,
)
from dobc_control.analysis.harmonic import (
    delay_frequency_response,
    harmonic_steady_state,
    steady_state_amplitude,
)
from dobc_control.examples import fighter

# -- independent references ---------------------------------------------------------------------


def dgkf_feasible(A, B, gamma, rho):
    """DGKF state-feedback test: A'P + PA + P B B' (1/gamma^2 - 1/rho^2) P + I = 0 has a
    stabilising solution P >= 0 (z = [x; rho u], w and u both through B)."""
    n = A.shape[0]
    R = B @ B.T * (1 / gamma**2 - 1 / rho**2)
    H = np.block([[A, R], [-np.eye(n), -A.T]])
    if np.min(np.abs(np.linalg.eigvals(H).real)) < 1e-9:
        return False  # eigenvalues on the imaginary axis: no stabilising solution
    _, Z, sdim = sla.schur(H, output="real", sort="lhp")
    if sdim != n:
        return False
    U1, U2 = Z[:n, :n], Z[n:, :n]
    if np.linalg.cond(U1) > 1e12:
        return False
    P = U2 @ np.linalg.inv(U1)
    P = 0.5 * (P + P.T)
    return bool(np.linalg.eigvalsh(P)[0] >= -1e-9)


def dgkf_gamma(A, B, rho, lo=1e-6, hi=1e3, rtol=1e-7):
    """Optimal state-feedback H-infinity level by bisection on the Riccati test."""
    assert dgkf_feasible(A, B, hi, rho)
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if dgkf_feasible(A, B, mid, rho) else (mid, hi)
    return hi


def hinf_sweep(A0, Bw, Cz, A1=None, tau=0.0, wmax=1e8):
    """sup over omega of the largest singular value of Cz (j w I - A0 - A1 e^{-j w tau})^-1 Bw,
    on a dense logarithmic grid refined around its best point."""
    n = A0.shape[0]
    A1 = np.zeros((n, n)) if A1 is None else A1

    def sigma(w):
        G = np.linalg.solve(1j * w * np.eye(n) - A0 - A1 * np.exp(-1j * w * tau), Bw)
        return np.linalg.svd(Cz @ G, compute_uv=False)[0]

    grid = np.concatenate([[0.0], np.logspace(-4, np.log10(wmax), 4000)])
    chars = 1j * grid[:, None, None] * np.eye(n) - A0 - A1 * np.exp(-1j * grid * tau)[:, None, None]
    G = np.linalg.solve(chars, np.broadcast_to(Bw.astype(complex), (grid.size, *Bw.shape)))
    values = np.linalg.svd(Cz @ G, compute_uv=False)[:, 0]
    k = int(np.argmax(values))
    best = values[k]
    if 0 < k < grid.size - 1:
        res = minimize_scalar(
            lambda w: -sigma(w),
            bounds=(grid[k - 1], grid[k + 1]),
            method="bounded",
            options={"xatol": 1e-10 * grid[k + 1]},
        )
        best = max(best, -res.fun)
    return best


def unit_norm_F(rng, p, r):
    F = rng.standard_normal((p, r))
    return F / np.linalg.norm(F, 2)


@pytest.fixture(scope="module")
def plant():
    return fighter.plant()


@pytest.fixture(scope="module")
def exo():
    return fighter.exosystem()


@pytest.fixture(scope="module")
def baseline(plant):
    # A target gamma: well posed, moderate gains (the minimum is set by the norm bound).
    return robust_state_feedback(plant, gamma=1.0)


@pytest.fixture(scope="module")
def design(plant, exo):
    return dc.dobc_design(plant, exo, observer_decay=0.5)


# -- 1. the bounded-real LMI ----------------------------------------------------------------------


def stable_plant():
    # Well damped with a small open-loop gain g0 = 0.57, so that the optimum is clearly below rho.
    A = np.array([[-3.0, 2.0, 0.0], [0.0, -2.5, 1.0], [0.3, 0.0, -4.0]])
    B = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, -1.0]])
    return dc.UncertainDelaySystem(A, B)


@pytest.mark.parametrize("rho", [0.5, 2.0])
def test_delay_free_optimum_matches_the_dgkf_riccati_level(rho):
    plant = stable_plant()
    result = robust_state_feedback(plant, control_weight=rho)
    reference = dgkf_gamma(plant.A, plant.B, rho)
    # The Riccati test reduces, for a stable A, to the closed form rho g0 / sqrt(rho^2 + g0^2).
    g0 = hinf_sweep(plant.A, plant.B, np.eye(3))
    assert reference == pytest.approx(rho * g0 / np.hypot(rho, g0), rel=1e-6)
    assert reference < 0.95 * rho
    assert result.gamma_min == pytest.approx(reference, rel=1e-3)
    assert result.gamma >= reference * (1 - 1e-6)
    assert result.gamma == pytest.approx(reference, rel=2e-3)
    assert not result.bound_active
    # The closed loop attains (nearly) the bound: the LMI is not conservative without delay.
    Cz = np.vstack([np.eye(3), rho * result.K])
    achieved = hinf_sweep(plant.A + plant.B @ result.K, plant.B, Cz)
    assert achieved <= result.gamma
    assert achieved == pytest.approx(reference, rel=5e-3)


def test_unstable_plant_optimum_is_the_control_weight():
    """Matched d and an unstable A: the DGKF level is rho (u tends to -d), approached by LMI."""
    plant = dc.UncertainDelaySystem([[1.0, 1.0], [0.0, -1.0]], [[0.0], [1.0]])
    rho = 0.7
    assert dgkf_gamma(plant.A, plant.B, rho) == pytest.approx(rho, rel=1e-6)
    result = robust_state_feedback(plant, control_weight=rho)
    assert result.gamma == pytest.approx(rho, rel=2e-3)


def test_fighter_bound_is_an_upper_bound_on_the_closed_loop_norm(plant, baseline):
    K = baseline.K
    assert baseline.gamma == 1.0 and baseline.report.feasible
    A, Ad, B = plant.A, plant.Ad, plant.B
    # tau = 0: x' = (A + Ad + B K) x + B d.
    norm0 = hinf_sweep(A + Ad + B @ K, B, np.eye(3))
    assert norm0 <= baseline.gamma
    # Constant delays meet (2) with tau' = 0; the bound is delay-independent.
    for tau in (0.3, 1.0, 5.0):
        assert hinf_sweep(A + B @ K, B, np.eye(3), A1=Ad, tau=tau) <= baseline.gamma
    # Constant F with ||F|| = 1 at tau = 0 (the loop must be stable for the norm to mean L2 gain).
    rng = np.random.default_rng(1)
    for _ in range(5):
        F = unit_norm_F(rng, 3, 3)
        A_cl = A + plant.Dunc @ F @ plant.E1 + B @ K + Ad + plant.Dunc @ F @ plant.E2
        assert np.max(np.linalg.eigvals(A_cl).real) < 0
        assert hinf_sweep(A_cl, B, np.eye(3)) <= baseline.gamma


def test_fighter_minimum_is_set_by_the_bound(plant):
    small = robust_state_feedback(plant, bound=100.0)
    large = robust_state_feedback(plant)
    assert small.bound_active and large.bound_active
    assert large.gamma < small.gamma  # a larger bound allows a larger gain, a smaller gamma
    A_cl = plant.A + plant.Ad + plant.B @ large.K
    assert hinf_sweep(A_cl, plant.B, np.eye(3), wmax=1e9) <= large.gamma


def test_certificate_in_the_original_coordinates(plant, baseline):
    """Undo the congruence and the Schur complements: Omega0 + eps Psi Psi' + E'E / eps < 0."""
    c = baseline.certificate
    P = np.linalg.inv(c["X"])
    P1 = P @ c["P1_bar"] @ P
    K, eps, gamma = baseline.K, c["epsilon"], c["gamma"]
    A, Ad, B, D = plant.A, plant.Ad, plant.B, plant.Dunc
    Abar = A + B @ K
    Omega0 = np.block(
        [
            [P @ Abar + Abar.T @ P + P1 + np.eye(3), P @ Ad, P @ B],
            [Ad.T @ P, -(1 - plant.tau_rate) * P1, np.zeros((3, 2))],
            [B.T @ P, np.zeros((2, 3)), -(gamma**2) * np.eye(2)],
        ]
    )
    Psi = np.vstack([P @ D, np.zeros((5, 3))])
    Ebar = np.hstack([plant.E1, plant.E2, np.zeros((3, 2))])
    Omega = Omega0 + eps * Psi @ Psi.T + Ebar.T @ Ebar / eps
    assert np.linalg.eigvalsh(0.5 * (Omega + Omega.T))[-1] < 0
    # And for sampled admissible F directly (no Lemma 1): Omega0 + sym(Psi F Ebar) < 0.
    rng = np.random.default_rng(2)
    for _ in range(20):
        F = unit_norm_F(rng, 3, 3)
        S = Psi @ F @ Ebar
        assert np.linalg.eigvalsh(Omega0 + S + S.T)[-1] < 0


def test_numpy_check_and_picos_model_agree(plant, baseline):
    M = robust_feedback_lmi_matrix(plant, baseline.certificate)
    assert np.linalg.eigvalsh(M)[-1] == pytest.approx(baseline.report.max_eig)
    bad = dict(baseline.certificate, gamma=0.01)
    assert not verify_robust_feedback(plant, bad).feasible


def test_control_weight_adds_the_gain_column(plant):
    result = robust_state_feedback(plant, gamma=2.0, control_weight=0.5)
    M = robust_feedback_lmi_matrix(plant, result.certificate, control_weight=0.5)
    assert M.shape == (3 + 3 + 2 + 3 + 3 + 2,) * 2
    assert verify_robust_feedback(plant, result.certificate, 0.5).feasible


def test_infeasible_cases_raise():
    # An unstable mode the input cannot reach: no K stabilises it.
    plant = dc.UncertainDelaySystem([[1.0, 0.0], [0.0, -1.0]], [[0.0], [1.0]])
    with pytest.raises(dc.InfeasibleLMIError):
        robust_state_feedback(plant)
    # Below the DGKF level no K exists either.
    stable = stable_plant()
    with pytest.raises(dc.InfeasibleLMIError) as info:
        robust_state_feedback(
            stable, gamma=0.5 * dgkf_gamma(stable.A, stable.B, 1.0), control_weight=1.0
        )
    assert info.value.t is not None and info.value.t >= 0


def test_controller_and_design_view(plant, exo, baseline):
    ctrl = baseline.controller
    assert isinstance(ctrl, ct.StateSpace) and ctrl.nstates == 0
    assert list(ctrl.input_labels) == list(plant.state_labels)
    assert list(ctrl.output_labels) == list(plant.input_labels)
    np.testing.assert_allclose(ctrl.D, baseline.K)
    view = baseline.as_design(plant, exo)
    assert isinstance(view, dc.ControllerObserver) and not view.compensate
    np.testing.assert_allclose(view.K, baseline.K)
    np.testing.assert_array_equal(view.L, np.zeros((3, 3)))
    assert "gamma = 1" in str(baseline)


def test_bad_arguments_name_themselves(plant):
    with pytest.raises(ValueError, match="control_weight"):
        robust_state_feedback(plant, control_weight=-1)
    with pytest.raises(ValueError, match="gamma"):
        robust_state_feedback(plant, gamma=0)
    with pytest.raises(ValueError, match="bound"):
        robust_state_feedback(plant, bound=-1)
    with pytest.raises(ValueError, match="plant"):
        robust_state_feedback(np.eye(2))


# -- 2. harmonic steady state ---------------------------------------------------------------------


def last_period_amplitude(sol, omega, n_periods=1):
    T = 2 * np.pi / omega
    t = np.linspace(sol.t[-1] - n_periods * T, sol.t[-1], 2001)
    x = sol.sol(t)
    return 0.5 * (x.max(axis=1) - x.min(axis=1)), t, x


def test_formula_matches_a_long_simulation_without_delay(plant, baseline):
    """tau = 0: the delay is removed and Ad folded into A; solve_ivp for 40 s."""
    omega, d_hat = 1.5, np.array([1.0, 0.5j])
    K = baseline.K
    A_cl = plant.A + plant.Ad + plant.B @ K
    B = plant.B

    def rhs(t, x):
        return A_cl @ x + B @ np.real(d_hat * np.exp(1j * omega * t))

    sol = solve_ivp(
        rhs, (0, 40), fighter.X0, method="LSODA", rtol=1e-10, atol=1e-12, dense_output=True
    )
    amplitude, t, x = last_period_amplitude(sol, omega)
    ss = harmonic_steady_state(plant, K, omega, d_hat)
    assert np.all(ss.amplitude > 1e-4)  # u = K x leaves a persistent error
    np.testing.assert_allclose(amplitude, ss.amplitude, rtol=1e-4)
    np.testing.assert_allclose(x, ss.evaluate(t), atol=1e-7)
    np.testing.assert_allclose(
        steady_state_amplitude(plant.A + plant.B @ K, B, omega, d_hat, Ad=plant.Ad), ss.amplitude
    )


def test_formula_matches_a_delay_simulation():
    """tau = 0.8: Heun's method with the delay on the grid (tau / h integer), from scratch."""
    A = np.array([[-1.0, 1.0], [0.0, -2.0]])
    Ad = np.array([[0.3, 0.0], [0.2, -0.5]])
    B = np.array([[0.0], [1.0]])
    tau, omega, h = 0.8, 1.5, 0.8 / 800
    lag = round(tau / h)
    steps = round(40 / h)
    t = np.arange(steps + 1) * h
    d = np.cos(omega * t)
    x = np.zeros((steps + 1, 2))
    x[0] = [1.0, -1.0]
    for k in range(steps):
        xd0 = x[k - lag] if k >= lag else x[0]  # constant history
        xd1 = x[k + 1 - lag] if k + 1 >= lag else x[0]
        f0 = A @ x[k] + Ad @ xd0 + B[:, 0] * d[k]
        pred = x[k] + h * f0
        f1 = A @ pred + Ad @ xd1 + B[:, 0] * d[k + 1]
        x[k + 1] = x[k] + 0.5 * h * (f0 + f1)
    tail = t > t[-1] - 2 * np.pi / omega
    amplitude = 0.5 * (x[tail].max(axis=0) - x[tail].min(axis=0))
    expected = steady_state_amplitude(A, B, omega, Ad=Ad, tau=tau)
    np.testing.assert_allclose(amplitude, expected, rtol=1e-4)
    # The delay matters: the tau = 0 formula is clearly different.
    assert np.max(np.abs(steady_state_amplitude(A, B, omega, Ad=Ad) - expected)) > 1e-2
    G = delay_frequency_response(A, B, omega, Ad=Ad, tau=tau)
    assert G.shape == (2, 1) and np.iscomplexobj(G)


def test_dobc_loop_has_zero_steady_state_under_the_exosystem_harmonic(plant, exo, design):
    # The certificate of (14) gives stability for every delay with (2), constant ones included,
    # so the (slow) root computation is skipped for tau > 0.
    for tau in (0.0, 0.7):
        ss = harmonic_steady_state(
            plant, design.K, 1.5, exo=exo, L=design.L, tau=tau, check_stability=tau == 0.0
        )
        assert ss.compensated
        np.testing.assert_allclose(ss.d_hat, [1.0, 1j], atol=1e-12)
        assert np.max(ss.amplitude) < 1e-12
        # Without compensation (u = K x) the same harmonic leaves an error.
        plain = harmonic_steady_state(
            plant, design.K, 1.5, exo=exo, tau=tau, check_stability=tau == 0.0
        )
        assert np.max(plain.amplitude) > 1e-3
        # A harmonic the exosystem cannot produce is not rejected: it is the internal model.
        other = harmonic_steady_state(
            plant, design.K, 1.5, [1.0, -1j], exo=exo, L=design.L, tau=tau, check_stability=False
        )
        assert np.max(other.amplitude) > 1e-5


def test_dobc_zero_steady_state_in_simulation(plant, exo, design):
    """tau = 0 composite loop (plant, exosystem, observer (8), u = K x - d_hat) by solve_ivp."""
    A, B, W, V = plant.A + plant.Ad, plant.B, exo.W, exo.V
    K, L = design.K, design.L

    def rhs(t, z):
        x, xi, sigma = z[:3], z[3:6], z[6:]
        d_hat = V @ (sigma - L @ x)
        u = K @ x - d_hat
        dx = A @ x + B @ (u + V @ xi)
        dsigma = (W + L @ B @ V) @ (sigma - L @ x) + L @ (A @ x + B @ u)
        return np.concatenate([dx, W @ xi, dsigma])

    z0 = np.concatenate([fighter.X0, fighter.XI0, fighter.XI_HAT0 + L @ fighter.X0])
    sol = solve_ivp(rhs, (0, 30), z0, method="LSODA", rtol=1e-10, atol=1e-13, dense_output=True)
    _, _, x = last_period_amplitude(sol, 1.5)
    assert np.max(np.abs(x[:3])) < 1e-6


def test_exosystem_phasor_needs_a_frequency_of_w(plant, exo, design):
    with pytest.raises(ValueError, match="omega"):
        harmonic_steady_state(plant, design.K, 2.0, exo=exo)
    with pytest.raises(ValueError, match="d_hat"):
        harmonic_steady_state(plant, design.K, 2.0)
    with pytest.raises(ValueError, match="L needs exo"):
        harmonic_steady_state(plant, design.K, 1.5, [1, 0], L=design.L)
    with pytest.raises(ValueError, match="not exponentially stable"):
        harmonic_steady_state(plant, np.zeros((2, 3)), 1.5, [1, 0])


def test_other_picos_solver_certifies_too(plant):
    result = robust_state_feedback(plant, gamma=1.0, solver="cvxopt")
    assert result.report.feasible and result.solver["phase2"][0]["status"] == "optimal"
    with pytest.raises(ValueError, match="solver"):
        robust_state_feedback(plant, gamma=1.0, solver="no-such-solver")


# -- 3. the bounded-real LMI beside (14): size guard and one verify path --------------------------


@pytest.mark.parametrize("rho", [0.0, 0.5])
def test_brl_size_counts_the_model_picos_builds(plant, rho):
    from dobc_control.lmi.brl.model import brl_size, build_brl_problem

    size = brl_size(plant, control_weight=rho)
    model = build_brl_problem(plant, control_weight=rho, gamma=1.0)
    assert size.unknowns == sum(v.dim for v in model.unknowns.values())
    lmis = [c for c in model.problem.constraints.values() if "LMI" in type(c).__name__]
    assert sorted(size.psd_orders) == sorted(c.size[0] for c in lmis)


def test_a_large_plant_is_refused_by_the_brl_size_guard():
    n = 120
    big = dc.UncertainDelaySystem(-np.eye(n), np.ones((n, 1)), tau_max=1.0, tau_rate=0.1)
    with pytest.raises(dc.DesignError, match="the bounded-real LMI is too large to solve here"):
        robust_state_feedback(big)


def test_brl_refusal_goes_through_the_numpy_check(plant, monkeypatch):
    """A solver's claim that the numpy check rejects is refused, as for (14)."""
    import dobc_control.analysis.baselines as baselines

    def reject(plant, rho, gamma, values):
        report = verify_robust_feedback(plant, baselines.certificate_at(dict(values), gamma), rho)
        return type(report)(
            feasible=False,
            max_eig=report.max_eig,
            positive=report.positive,
            matrix=report.matrix,
            violated_blocks=["LMI"],
        )

    monkeypatch.setattr(baselines, "_check_at", reject)
    with pytest.raises(dc.InfeasibleLMIError, match="passed the numpy check at gamma = 1"):
        robust_state_feedback(plant, gamma=1.0)
