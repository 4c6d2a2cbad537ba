"""simulate: the paper's loop against an independent reference, and its python-control face."""

import control as ct
import numpy as np
import pytest
from reference_dde import paper_reference

import dobc_control as dc
from dobc_control.examples import fighter


@pytest.fixture(scope="module")
def models():
    return fighter.plant(), fighter.exosystem()


@pytest.fixture(scope="module")
def printed(models):
    return dc.ControllerObserver.from_gains(*models, fighter.K_PRINTED, fighter.L_PRINTED)


@pytest.fixture(scope="module")
def reference():
    """The paper's loop, written equation by equation in tests/reference_dde.py, by fixed-step
    RK4 with Hermite history and the delay's breakpoints on the grid (h = 1e-3)."""
    t_eval = np.linspace(0.0, 10.0, 501)
    return t_eval, paper_reference(t_eval, 1e-3)


@pytest.mark.parametrize(
    ("rtol", "atol", "error"),
    [(1e-6, 1e-9, 1e-5), (1e-9, 1e-12, 1e-7)],
    ids=["defaults", "tight"],
)
def test_paper_loop_matches_the_reference(models, printed, reference, rtol, atol, error):
    """The defaults must give the paper's loop to about 1e-5 or better."""
    t_eval, z_ref = reference
    resp = dc.simulate(
        *models,
        printed,
        10.0,
        x0=fighter.X0,
        xi0=fighter.XI0,
        xi_hat0=fighter.XI_HAT0,
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
    )
    assert resp.success
    assert np.abs(resp.states - z_ref).max() < error


def test_response_is_python_control_data(models, printed):
    resp = dc.simulate(*models, printed, 2.0, x0=fighter.X0, xi0=fighter.XI0, dhat0=fighter.D_HAT0)
    assert isinstance(resp, ct.TimeResponseData)
    assert resp.output_labels == [
        *fighter.STATE_NAMES,
        "d[0]",
        "d[1]",
        "d_hat[0]",
        "d_hat[1]",
        "u[0]",
        "u[1]",
    ]
    assert resp.states.shape == (9, 201) and resp.time[-1] == 2.0
    t, y = resp
    assert y.shape == (9, 201)
    frame = resp.to_pandas()
    assert {"time", "theta", "d_hat[1]"} <= set(frame.columns)
    # The initial estimate is dhat0 lifted by least norm: d_hat(0) = dhat0 exactly.
    np.testing.assert_allclose(y[5:7, 0], fighter.D_HAT0, atol=1e-14)
    # d follows the exosystem exactly: d = V exp(W t) xi0.
    np.testing.assert_allclose(y[3:5], fighter.exosystem().disturbance(t, fighter.XI0), atol=1e-7)
    # u = K x - d_hat, recomputed from the outputs.
    np.testing.assert_allclose(y[7:9], fighter.K_PRINTED @ y[:3] - y[5:7], atol=1e-12)
    import matplotlib

    matplotlib.use("Agg")
    assert resp.plot() is not None


def test_matched_signal_equals_the_exosystem_path(models, printed):
    plant, exo = models
    kw = dict(
        x0=fighter.X0, dhat0=fighter.D_HAT0, t_eval=np.linspace(0, 5, 51), rtol=1e-9, atol=1e-12
    )
    by_exo = dc.simulate(plant, exo, printed, 5.0, xi0=fighter.XI0, **kw)
    by_signal = dc.simulate(
        plant, exo, printed, 5.0, disturbance=lambda t: exo.disturbance(t, fighter.XI0)[:, 0], **kw
    )
    np.testing.assert_allclose(by_signal.outputs, by_exo.outputs, atol=1e-8)


def test_mismatched_disturbance_leaves_an_error(models, printed):
    """A 0.5 rad/s harmonic that the 1.5 rad/s exosystem cannot produce is not rejected."""
    plant, exo = models
    resp = dc.simulate(
        plant,
        exo,
        printed,
        30.0,
        x0=np.zeros(3),
        disturbance=lambda t: 0.1 * np.array([np.sin(0.5 * t), 0.0]),
    )
    x_late = resp.outputs[:3, resp.time > 20]
    assert np.abs(x_late).max() > 1e-4


def test_history_function_and_compensation_switch(models, printed):
    plant, exo = models
    kw = dict(x0=fighter.X0, xi0=fighter.XI0, t_eval=np.linspace(0, 3, 31))
    constant = dc.simulate(plant, exo, printed, 3.0, **kw)
    explicit = dc.simulate(plant, exo, printed, 3.0, history=lambda t: fighter.X0, **kw)
    np.testing.assert_allclose(explicit.states, constant.states, atol=1e-9)
    plain = dc.simulate(plant, exo, printed.without_compensation(), 3.0, **kw)
    assert plain.title.endswith("without compensation")
    np.testing.assert_allclose(
        plain.outputs[7:9], fighter.K_PRINTED @ plain.outputs[:3], atol=1e-12
    )


def test_baseline_persistent_error_matches_the_frequency_response(models):
    """u = K x under the exosystem's harmonic: the late amplitude is |G(j omega) d_hat|."""
    exo = models[1]
    plant = fighter.plant(tau=0.6, F=None)
    design = dc.ControllerObserver.from_gains(
        plant, exo, fighter.K_PRINTED, fighter.L_PRINTED, compensate=False
    )
    xi0 = np.array([0.1, 0.0, 0.0])  # d = 0.1 (cos 1.5 t, -sin 1.5 t)
    T = 40.0
    resp = dc.simulate(
        plant,
        exo,
        design,
        T,
        x0=np.zeros(3),
        xi0=xi0,
        t_eval=np.linspace(0, T, 8001),
        rtol=1e-9,
        atol=1e-12,
    )
    steady = dc.harmonic_steady_state(
        plant, fighter.K_PRINTED, 1.5, 0.1 * np.array([1, 1j]), tau=0.6
    )
    late = resp.time > T - 2 * np.pi / 1.5
    np.testing.assert_allclose(
        np.abs(resp.outputs[:3, late]).max(axis=1), steady.amplitude, rtol=2e-3
    )
    assert steady.amplitude.max() > 1e-3


def test_unstable_loop_reports_failure_with_time(models):
    plant, exo = models
    bad = dc.ControllerObserver.from_gains(plant, exo, np.zeros((2, 3)), np.zeros((3, 3)))
    resp = dc.simulate(plant, exo, bad, 200.0, x0=fighter.X0, xi0=fighter.XI0)
    assert resp.success is False
    assert "t =" in resp.message or "at t" in resp.message


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        (
            {"x0": np.zeros(2), "xi0": fighter.XI0},
            r"x0 must be a vector of 3 numbers; got shape \(2,\)",
        ),
        ({"x0": fighter.X0}, "xi0 is required"),
        ({"x0": fighter.X0, "xi0": fighter.XI0, "disturbance": lambda t: np.zeros(2)}, "not both"),
        (
            {"x0": fighter.X0, "xi0": fighter.XI0, "dhat0": [0, 0], "xi_hat0": [0, 0, 0]},
            "either dhat0 or xi_hat0",
        ),
        (
            {"x0": fighter.X0, "disturbance": lambda t: np.zeros(3)},
            r"disturbance\(t\) must return 2 finite numbers",
        ),
        (
            {"x0": fighter.X0, "xi0": fighter.XI0, "history": lambda t: np.zeros(2)},
            r"history\(t\) must return shape \(3,\)",
        ),
    ],
)
def test_simulate_validation_messages(models, printed, kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        dc.simulate(*models, printed, 1.0, **kwargs)


def test_simulate_refuses_a_bad_horizon_and_foreign_design(models, printed):
    with pytest.raises(ValueError, match="T must be a positive horizon"):
        dc.simulate(*models, printed, -1.0, x0=fighter.X0, xi0=fighter.XI0)
    other = dc.UncertainDelaySystem(-np.eye(2), np.eye(2), tau_max=1.0)
    with pytest.raises(ValueError, match="design does not fit the models"):
        dc.simulate(other, models[1], printed, 1.0, x0=np.zeros(2), xi0=fighter.XI0)
