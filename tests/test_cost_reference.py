"""The guaranteed-cost LMIs of the theory page ("Guaranteed cost"), on their reference model.

Each bound is compared with numbers that it does not compute: lqr's Riccati solution (the
anchor at zero delay), the cost integrated along simulated trajectories (method of steps with
SciPy), and the exact optimum of the same bound for the same gains (the analysis LMI).
"""

from __future__ import annotations

import warnings

import control as ct
import cost_reference as ref
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dobc_control.examples import fighter

QC3, RC2 = np.eye(3), np.eye(2)


def delay_free(plant_kwargs: dict):
    """The fighter with Ad = 0 and no uncertainty: the plant of anchor 1."""
    none = dict(Ad=np.zeros((3, 3)), Dunc=np.zeros((3, 0)), E1=np.zeros((0, 3)))
    plant = fighter.plant(**none, E2=np.zeros((0, 3)), F=None, **plant_kwargs)
    return ref.LoopData.from_models(plant, fighter.exosystem())


def random_plant(seed: int) -> ref.LoopData:
    """A random 2-state, 1-input plant with Ad = 0 and a constant-load exosystem."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(2, 2))
    B = rng.normal(size=(2, 1))
    return ref.LoopData(
        A=A,
        Ad=np.zeros((2, 2)),
        B=B,
        Dunc=np.zeros((2, 0)),
        E1=np.zeros((0, 2)),
        E2=np.zeros((0, 2)),
        W=np.zeros((1, 1)),
        V=np.ones((1, 1)),
        tau_rate=0.3,
        tau_max=0.5,
    )


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # CVXPY's "solution may be inaccurate"
        yield


def assert_lqr_anchor(data, cert, Qc, Rc, tau0):
    """Anchor 1: x0'S x0 <= bound <= 1.02 x0'S x0 for each unit x0, K within 5% of -K_lqr."""
    K_lqr, S, _ = ct.lqr(data.A, data.B, Qc, Rc)
    for x0 in np.eye(data.A.shape[0]):
        bound = ref.cost_bound(cert, x0, tau0=tau0)
        assert x0 @ S @ x0 * (1 - 1e-6) <= bound <= 1.02 * (x0 @ S @ x0)
    assert np.linalg.norm(cert["K"] + K_lqr) <= 0.05 * np.linalg.norm(K_lqr)


@pytest.mark.parametrize("data", [delay_free({}), random_plant(1), random_plant(2)])
def test_theorem1_cost_is_lqr_at_zero_delay_term(data):
    Qc, Rc = np.eye(data.A.shape[0]), np.eye(data.B.shape[1])
    cert = ref.solve_theorem1_cost_exact(data, (1, 1, 1, 1), Qc, Rc, tau0=1.0)
    assert_lqr_anchor(data, cert, Qc, Rc, 1.0)


def test_sigma_form_of_theorem1_is_lqr_at_zero_delay_term():
    data = delay_free({})
    cert = ref.solve_theorem1_cost(data, (1, 1, 1, 1), QC3, RC2, tau0=1.0, iterations=1)
    assert_lqr_anchor(data, cert, QC3, RC2, 1.0)


def test_s11_cost_is_lqr_at_zero_delay_term():
    # (S10)'s bound is tight only as rho grows: at rho = 1000 the bound is within 0.5%
    data = delay_free({})
    cert = ref.solve_s11_cost(data, (1.0, 1000.0), QC3, RC2, h=1.0, mu=0.5, iterations=1)
    assert_lqr_anchor(data, cert, QC3, RC2, 1.0)


@pytest.fixture(scope="module")
def fighter_design():
    data = ref.LoopData.from_models(fighter.plant(), fighter.exosystem())
    cert = ref.solve_theorem1_cost_exact(
        data, (1,) * 4, QC3, RC2, tau0=1.0, scale=5e-3, observer_decay=0.5
    )
    return data, cert


def test_exact_form_is_the_optimum_for_its_gains(fighter_design):
    """(G13) is an exact change of variables: at its gains, the analysis LMI in the
    functional's own variables cannot certify less, and the sigma form (G6) not less either."""
    data, cert = fighter_design
    analysis = ref.theorem1_cost_of_gains(
        data, (1,) * 4, cert["K"], cert["L"], QC3, RC2, tau0=1.0, scale=5e-3
    )
    assert analysis["objective"] == pytest.approx(cert["objective"], rel=2e-3)
    sigma = ref.solve_theorem1_cost(
        data, (1,) * 4, QC3, RC2, tau0=1.0, scale=5e-3, observer_decay=0.5, iterations=1
    )
    assert sigma["objective"] >= cert["objective"] * (1 - 1e-4)
    exact = (np.trace(cert["P"]) + np.trace(cert["P1"])) / cert["scale"]
    assert cert["objective"] == pytest.approx(exact, rel=1e-4)


def _state_of(dense, n: int):
    return lambda s: dense(s)[:n]


def simulate_cost(data, K, L, F, tau: float, x0, Qc, Rc, T: float = 20.0) -> float:
    """J on [0, T] for a constant delay tau and constant F, by the method of steps.

    The loop (S1) in (x, e): xdot = (A + BK + DFE1) x + (Ad + DFE2) x(t - tau) + BV e,
    edot = (W + LBV) e + LDF (E1 x + E2 x(t - tau)), x = x0 on [-tau, 0], e(0) = 0.
    """
    n, q = data.A.shape[0], data.W.shape[0]
    DF = data.Dunc @ F if data.has_uncertainty else np.zeros((n, n))
    E1, E2 = (data.E1, data.E2) if data.has_uncertainty else (np.zeros((n, n)),) * 2
    A0 = np.block(
        [
            [data.A + data.B @ K + DF @ E1, data.B @ data.V],
            [L @ DF @ E1, data.W + L @ data.B @ data.V],
        ]
    )
    A1 = np.vstack([data.Ad + DF @ E2, L @ DF @ E2])
    weight = Qc + K.T @ Rc @ K

    def rhs(t, z, past):
        x_tau = past(t - tau) if t - tau > 0 else x0
        return np.concatenate([A0 @ z[:-1] + A1 @ x_tau, [z[:n] @ weight @ z[:n]]])

    z = np.concatenate([x0, np.zeros(q), [0.0]])
    if tau == 0:
        full = np.block([[A0 + np.hstack([A1, np.zeros((n + q, q))])]])
        sol = solve_ivp(
            lambda t, z: np.concatenate([full @ z[:-1], [z[:n] @ weight @ z[:n]]]),
            (0, T),
            z,
            rtol=1e-8,
            atol=1e-10,
        )
        return float(sol.y[-1, -1])
    past, t0 = None, 0.0
    while t0 < T:
        t1 = min(t0 + tau, T)
        sol = solve_ivp(rhs, (t0, t1), z, args=(past,), dense_output=True, rtol=1e-6, atol=1e-9)
        past = _state_of(sol.sol, n)
        z, t0 = sol.y[:, -1], t1
    return float(z[-1])


def test_order_of_the_numbers_on_the_fighter(fighter_design):
    """Anchor 2: lqr(A + Ad) <= the measured cost at tau = 0, F = 0 <= the bound, and every
    measured cost over random constant F (||F|| <= 1) and constant delays <= its bound."""
    data, cert = fighter_design
    K, L = cert["K"], cert["L"]
    _, S0, _ = ct.lqr(data.A + data.Ad, data.B, QC3, RC2)
    rng = np.random.default_rng(0)
    zero_F = np.zeros((data.Dunc.shape[1], data.E1.shape[0]))
    for x0 in np.eye(3):
        measured = simulate_cost(data, K, L, zero_F, 0.0, x0, QC3, RC2)
        assert x0 @ S0 @ x0 <= measured <= ref.cost_bound(cert, x0, tau0=0.0)
    ratios = []
    for _ in range(4):
        F = rng.normal(size=zero_F.shape)
        F /= np.linalg.norm(F, 2) * rng.uniform(1.0, 1.5)
        tau = rng.uniform(0.3, 1.0)
        x0 = rng.normal(size=3)
        x0 /= np.linalg.norm(x0)
        measured = simulate_cost(data, K, L, F, tau, x0, QC3, RC2)
        ratios.append(measured / ref.cost_bound(cert, x0, tau0=tau))
    assert max(ratios) <= 1.0
