"""The delay-dependent DOBC LMI (S11) and its numpy check, against independent references.

References: the Lyapunov-Krasovskii functional (S3) rebuilt from a certificate and evaluated on
simulated trajectories (it must decay as (S4) says), a hand-worked scalar case, the exact
constant-delay stability intervals of the nominal loop, and ||K||_2 recomputed from K.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import dobc_control as dc
from dobc_control.examples import bounded_delay, fighter
from dobc_control.lmi.core.data import Theorem1Data
from dobc_control.lmi.core.solve import solve_problem
from dobc_control.lmi.delay_dependent.check import (
    check_delay_dependent_certificate,
    delay_dependent_matrix,
)
from dobc_control.lmi.delay_dependent.model import DD_UNKNOWNS, build_delay_dependent_problem


def classic_models(tau_max=1.0, tau_rate=0.2, tau=None):
    """The classic plant of issue 10 with a harmonic disturbance at 1 rad/s."""
    plant = bounded_delay.plant(tau_max=tau_max, tau_rate=tau_rate, tau=tau)
    return plant, bounded_delay.exosystem()


def solve(plant, exo, scalars, *, tau_max, tau_rate, **options):
    data = Theorem1Data.from_models(plant, exo)
    model = build_delay_dependent_problem(
        data, scalars, tau_max=tau_max, tau_rate=tau_rate, **options
    )
    info = solve_problem(model.problem)
    assert info["ok"], info
    certificate = model.certificate()
    check_keys = {k: v for k, v in options.items() if k in ("decay_rate", "gain_bound")}
    report = check_delay_dependent_certificate(
        data, scalars, certificate, tau_max=tau_max, tau_rate=tau_rate, **check_keys
    )
    return float(model.level.value), certificate, report


def lk_functional(resp, plant, exo, cert, *, tau_max, decay_rate, with_q=True):
    """V(t) of (S3) from a trajectory on a fine uniform grid starting at t = 0.

    The history is the constant x0 on [-h, 0] (so xdot = 0 there); xdot on [0, T] is taken by
    central differences, the integrals by the trapezoidal rule, each with the weight
    exp(2 beta (s - t)) of (S3).
    """
    n, q = plant.nstates, exo.nstates
    t = resp.time
    dt = t[1] - t[0]
    x = resp.states[:n]
    xi = resp.states[n : n + q]
    sigma = resp.states[n + q : n + 2 * q]
    L = np.linalg.solve(cert["P2"], cert["H"])
    e = xi - (sigma - L @ x)  # (10): e = xi - xi_hat, xi_hat = sigma - L x (8)
    P = np.linalg.inv(cert["X"])
    Q, R, Z = (P @ cert[k] @ P for k in ("Q_bar", "R_bar", "Z_bar"))
    h, beta = tau_max, decay_rate
    back = round(h / dt)
    pad = np.repeat(x[:, :1], back, axis=1)
    xs = np.hstack([pad, x])  # x on [-h, T]
    xdot = np.hstack([np.zeros((n, back)), np.gradient(x, dt, axis=1)])
    quad = lambda M, v: np.einsum("it,ij,jt->t", v, M, v)  # noqa: E731
    xQx, xRx, dZd = quad(Q, xs), quad(R, xs), quad(Z, xdot)
    values = []
    for k in range(back, xs.shape[1]):
        s = np.arange(k - back, k + 1)
        w = np.exp(2 * beta * (s - k) * dt)
        tau_k = plant.tau(t[k - back]) if callable(plant.tau) else plant.tau
        near = s >= k - round(tau_k / dt)
        v = quad(P, xs[:, k : k + 1])[0] + quad(cert["P2"], e[:, k - back : k - back + 1])[0]
        if with_q:
            v += np.trapezoid((w * xQx[s])[near], dx=dt)
        v += np.trapezoid(w * xRx[s], dx=dt)
        # h * int_{-h}^0 int_{t+s}^t f = h * int_{t-h}^t (theta - t + h) f(theta) d theta
        v += h * np.trapezoid((s - k + back) * dt * w * dZd[s], dx=dt)
        values.append(v)
    return t, np.array(values)


def fine_simulation(plant, exo, report, **initial):
    """The loop with the certificate's gains on [0, 6] s, tight tolerances, 1 ms output grid."""
    design = dc.ControllerObserver.from_gains(plant, exo, report.K, report.L)
    grid = np.linspace(0, 6, 6001)
    return dc.simulate(plant, exo, design, T=6.0, t_eval=grid, rtol=1e-9, atol=1e-12, **initial)


def random_uncertainty(p, r, seed):
    """A random admissible F(t) (4): U diag(cos(w t + phi)) V' with orthogonal U, V."""
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.standard_normal((p, p)))
    Vt, _ = np.linalg.qr(rng.standard_normal((r, r)))
    k = min(p, r)
    w, phi = rng.uniform(0.5, 3, k), rng.uniform(0, 2 * np.pi, k)
    return lambda t: U[:, :k] @ np.diag(np.cos(w * t + phi)) @ Vt[:, :k].T


@pytest.mark.parametrize("decay_rate", [0.0, 0.1])
def test_functional_decays_along_fighter_trajectories(decay_rate):
    """exp(2 beta t) V(t) must not increase along trajectories with tau(t) in the bounds (S4)."""
    h, mu = 1.0, 0.5
    plant = fighter.plant().replace(
        tau=lambda t: 0.5 + 0.5 * np.sin(t), F=random_uncertainty(3, 3, seed=1)
    )
    exo = fighter.exosystem()
    level, cert, report = solve(
        plant, exo, (1.0, 10.0), tau_max=h, tau_rate=mu, decay_rate=decay_rate
    )
    assert level < 0 and report.feasible, report
    resp = fine_simulation(
        plant, exo, report, x0=fighter.X0, xi0=fighter.XI0, xi_hat0=fighter.XI0 + 0.01
    )
    t, V = lk_functional(resp, plant, exo, cert, tau_max=h, decay_rate=decay_rate)
    weighted = np.exp(2 * decay_rate * t) * V
    step = 50  # compare over 0.05 s windows, where the decrease dominates the quadrature error
    rises = weighted[step::step] - weighted[:-step:step]
    assert V[0] > 0 and np.all(V > 0)
    assert np.all(rises <= 1e-6 * weighted[0]), rises.max()
    assert weighted[-1] < weighted[0]


def test_functional_decays_on_the_classic_plant():
    plant, exo = classic_models(tau=lambda t: 0.5 + 0.5 * np.sin(0.4 * t))
    _level, cert, report = solve(plant, exo, (1.0, 1.0), tau_max=1.0, tau_rate=0.2)
    assert report.feasible, report
    # e(0) = 0 keeps e = 0 (no uncertainty), so V is the plant's part of (S3) alone
    resp = fine_simulation(plant, exo, report, x0=[1.0, -0.5], xi0=[1.0, 0.0], xi_hat0=[1.0, 0.0])
    _t, V = lk_functional(resp, plant, exo, cert, tau_max=1.0, decay_rate=0.0)
    rises = V[50::50] - V[:-50:50]
    assert np.all(rises <= 1e-6 * V[0]), rises.max()
    # The check can fail: without its double-integral term the same functional rises.
    _, V_without_z = lk_functional(
        resp, plant, exo, dict(cert, Z_bar=0 * cert["Z_bar"]), tau_max=1.0, decay_rate=0.0
    )
    assert np.max(V_without_z[50::50] - V_without_z[:-50:50]) > 1e-4 * V_without_z[0]


def test_certified_design_is_stable_for_every_constant_delay_up_to_tau_max():
    """The nominal loop in (x, e) (16), (10) for constant delays, by its exact crossings."""
    plant, exo = classic_models()
    _, _, report = solve(plant, exo, (1.0, 1.0), tau_max=1.0, tau_rate=0.2)
    K, L = report.K, report.L
    n, q = 2, 2
    A_cl = np.block(
        [[plant.A + plant.B @ K, plant.B @ exo.V], [np.zeros((q, n)), exo.W + L @ plant.B @ exo.V]]
    )
    Ad_cl = np.block([[plant.Ad, np.zeros((n, q))], [np.zeros((q, n + q))]])
    intervals = dc.stable_delay_intervals(A_cl, Ad_cl, 1.0)
    assert intervals[0][0] == 0 and intervals[0][1] == pytest.approx(1.0)
    # Theorem 1 cannot hold here: x1' = -x1(t - tau) - x2(t - tau) is unactuated, so the loop
    # loses stability at some constant delay for every K; it is finite for this design too.
    assert math.isfinite(dc.delay_margin(A_cl, Ad_cl))


def test_scalar_case_by_hand():
    r"""n = m = q = 1, no uncertainty, h = 1, mu = 0.5, beta = 0, scalars (eps, rho) = (1, 1).

    Plant x' = a x + ad x(t - tau) + b(u + d) with a = 1, ad = -0.5, b = 2; exosystem w = -1,
    v = 1 (a decaying disturbance). Unknowns X = 2, P2 = 3, H = -4, Y = -5, Q = 0.5, R = 0.25,
    Z = 1, S = 0.2, g = 1. The blocks of (S11), worked by hand:

    * (x, x): 2 (a X + b Y) + Q + R - Z = 2 (2 - 10) + 0.5 + 0.25 - 1 = -16.25;
    * (x, e): b v = 2;  (x, x_tau): ad X + Z - S = -1 + 0.8 = -0.2;  (x, x_h): S = 0.2;
    * (x, xdot): a X + b Y = -8;
    * (e, e): 2 P2 w + 2 H b v = -6 - 16 = -22;  (e, xdot): b v = 2;
    * (x_tau, x_tau): -(1 - mu) Q - (2 Z - 2 S) = -0.25 - 1.6 = -1.85;
    * (x_tau, x_h): Z - S = 0.8;  (x_tau, xdot): ad X = -1;
    * (x_h, x_h): -(R + Z) = -1.25;
    * (xdot, xdot): rho^2 h^2 Z - 2 rho X = 1 - 4 = -3.
    """
    plant = dc.UncertainDelaySystem([[1.0]], [[2.0]], Ad=[[-0.5]])
    exo = dc.ExosystemDisturbance([[-1.0]], [[1.0]])
    data = Theorem1Data.from_models(plant, exo)
    cert = {
        "X": [[2.0]],
        "P2": [[3.0]],
        "H": [[-4.0]],
        "Y": [[-5.0]],
        "Q_bar": [[0.5]],
        "R_bar": [[0.25]],
        "Z_bar": [[1.0]],
        "S_bar": [[0.2]],
    }
    M, _slices = delay_dependent_matrix(data, (1.0, 1.0), cert, tau_max=1.0, tau_rate=0.5)
    expected = np.array(
        [
            [-16.25, 2, -0.2, 0.2, -8],
            [2, -22, 0, 0, 2],
            [-0.2, 0, -1.85, 0.8, -1],
            [0.2, 0, 0.8, -1.25, 0],
            [-8, 2, -1, 0, -3],
        ]
    )
    np.testing.assert_allclose(M, expected, atol=1e-12)
    report = check_delay_dependent_certificate(data, (1.0, 1.0), cert, tau_max=1.0, tau_rate=0.5)
    assert report.max_eig == pytest.approx(np.linalg.eigvalsh(expected)[-1])
    assert report.K[0, 0] == pytest.approx(-2.5) and report.L[0, 0] == pytest.approx(-4 / 3)
    # The hand matrix has a positive eigenvalue (the -8 coupling against -3), so it is refused.
    assert report.feasible == (np.linalg.eigvalsh(expected)[-1] < 0)


def test_gain_bound_holds_on_the_returned_gain():
    plant, exo = fighter.plant(), fighter.exosystem()
    level, _, report = solve(plant, exo, (1.0, 10.0), tau_max=1.0, tau_rate=0.5, gain_bound=40.0)
    assert level < 0 and report.feasible
    assert report.gain_norm == pytest.approx(np.linalg.norm(report.K, 2))
    assert report.gain_norm <= 40.0
    assert report.positive["X - I"] > 0


def test_unknown_rate_drops_the_q_term():
    plant, exo = classic_models()
    _, cert, report = solve(plant, exo, (1.0, 1.0), tau_max=0.5, tau_rate=None)
    assert report.feasible and "Q_bar" not in report.positive
    np.testing.assert_array_equal(cert["Q_bar"], 0)
    assert set(cert) == set(DD_UNKNOWNS)


def test_check_refuses_a_perturbed_certificate():
    plant, exo = classic_models()
    _, cert, report = solve(plant, exo, (1.0, 1.0), tau_max=1.0, tau_rate=0.2)
    assert report.feasible
    bad = dict(cert, Z_bar=-cert["Z_bar"])
    refused = check_delay_dependent_certificate(
        Theorem1Data.from_models(plant, exo), (1.0, 1.0), bad, tau_max=1.0, tau_rate=0.2
    )
    assert not refused.feasible and "Z_bar > 0" in refused.violated_blocks
    with pytest.raises(ValueError, match="missing"):
        check_delay_dependent_certificate(
            Theorem1Data.from_models(plant, exo), (1.0, 1.0), {}, tau_max=1.0, tau_rate=0.2
        )


@pytest.mark.parametrize(
    ("uncertain", "known_rate", "gain_bound", "observer_decay"),
    [(True, True, False, False), (False, False, True, True), (True, False, False, True)],
)
def test_size_estimate_counts_the_model_picos_builds(
    uncertain, known_rate, gain_bound, observer_decay
):
    """delay_dependent_size, from block sizes alone, against the PICOS model's own counts."""
    from dobc_control.lmi.delay_dependent.model import delay_dependent_size

    plant, exo = classic_models()
    if uncertain:
        plant = plant.replace(Dunc=np.eye(2), E1=0.1 * np.eye(2), E2=0.1 * np.eye(2))
    data = Theorem1Data.from_models(plant, exo)
    size = delay_dependent_size(
        data, known_rate=known_rate, gain_bound=gain_bound, observer_decay=observer_decay
    )
    model = build_delay_dependent_problem(
        data,
        (1.0, 1.0),
        tau_max=1.0,
        tau_rate=0.2 if known_rate else None,
        gain_bound=50.0 if gain_bound else None,
        observer_decay=0.5 if observer_decay else 0.0,
    )
    assert size.psd_order == model.lmi.shape[0]
    lmis = [c for c in model.problem.constraints.values() if "LMI" in type(c).__name__]
    assert sorted(size.psd_orders) == sorted(c.size[0] for c in lmis)
    assert size.unknowns == sum(v.dim for v in model.unknowns.values())
