"""Monte Carlo campaigns: draws within the bounds, batches equal single runs, executors agree."""

from concurrent.futures import ProcessPoolExecutor

import control as ct
import numpy as np
import pytest

import dobc_control as dc
from dobc_control.analysis.montecarlo import monte_carlo, sample_traces
from dobc_control.examples import fighter

KW = dict(x0=fighter.X0, xi0=fighter.XI0, dhat0=fighter.D_HAT0)


@pytest.fixture(scope="module")
def models():
    plant, exo = fighter.plant(), fighter.exosystem()
    return (
        plant,
        exo,
        dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED),
    )


@pytest.fixture(scope="module")
def campaign(models):
    return monte_carlo(*models, n=8, seed=3, progress=False, T=6.0, batch_size=3, **KW)


def test_draws_meet_the_bounds_2_and_4(models):
    plant = models[0]
    for sample in sample_traces(plant, 12, seed=1):
        # The plant's own validation checks (2) and (4) on a sample of [0, 20].
        plant.replace(tau=sample.tau, F=sample.F)
        norms = [np.linalg.norm(sample.F(t), 2) for t in np.linspace(0, 20, 401)]
        if sample.kind == "extreme":
            np.testing.assert_allclose(norms, 1.0, atol=1e-12)  # on the boundary of (4)
    kinds = [s.kind for s in sample_traces(plant, 4, seed=1)]
    assert kinds == ["smooth", "extreme", "smooth", "extreme"]


def test_campaign_is_multi_trace_time_response_data(campaign):
    assert isinstance(campaign, ct.TimeResponseData)
    assert campaign.outputs.shape == (9, 8, 601)
    assert campaign.states.shape == (9, 8, 601)
    assert campaign.ntraces == 8 and campaign.success
    x = campaign.outputs[:3]
    np.testing.assert_allclose(campaign.summary["peak"], np.abs(x).max(axis=(0, 2)))
    late = campaign.time >= 1.0
    np.testing.assert_allclose(
        campaign.summary["steady_state_error"], np.abs(x[:, :, late]).max(axis=(0, 2))
    )
    assert np.all(campaign.summary["settling_time"] <= campaign.time[-1])
    frame = campaign.summary_frame()
    assert list(frame["kind"][:2]) == ["smooth", "extreme"] and len(frame) == 8


def test_each_batched_trace_equals_its_own_single_simulation(models, campaign):
    _plant, exo, design = models
    for sample in campaign.samples[:4]:
        own = fighter.plant(tau=sample.tau, F=sample.F)
        single = dc.simulate(own, exo, design, 6.0, rtol=1e-9, atol=1e-12, **KW)
        np.testing.assert_allclose(campaign.states[:, sample.index], single.states, atol=2e-6)


def test_same_seed_same_traces_on_a_process_pool(models, campaign):
    with ProcessPoolExecutor(max_workers=2) as pool:
        remote = monte_carlo(
            *models, n=8, seed=3, executor=pool, progress=False, T=6.0, batch_size=3, **KW
        )
    np.testing.assert_array_equal(remote.states, campaign.states)
    other = monte_carlo(*models, n=8, seed=4, progress=False, T=6.0, batch_size=3, **KW)
    assert np.abs(other.states - campaign.states).max() > 1e-6


def test_same_seed_same_traces_on_dask(models, campaign):
    distributed = pytest.importorskip("distributed")
    with distributed.Client(
        processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None
    ) as client:
        remote = monte_carlo(
            *models,
            n=8,
            seed=3,
            executor=client.get_executor(),
            progress=False,
            T=6.0,
            batch_size=3,
            **KW,
        )
    np.testing.assert_array_equal(remote.states, campaign.states)


def test_batch_size_does_not_change_the_traces(models, campaign):
    again = monte_carlo(*models, n=8, seed=3, progress=False, T=6.0, batch_size=8, **KW)
    np.testing.assert_allclose(again.states, campaign.states, atol=2e-6)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"n": 0}, "n must be a positive number of traces"),
        ({"batch_size": 0}, "batch_size must be a positive integer"),
        ({"executor": "pool"}, "executor must be a concurrent.futures.Executor"),
        ({"kinds": ("wild",)}, "kinds must be a non-empty subset"),
        ({"T": 0.0}, "T must be a positive horizon"),
    ],
)
def test_monte_carlo_validation(models, kwargs, pattern):
    options = dict(n=2, progress=False, T=1.0, **KW)
    options.update(kwargs)
    with pytest.raises(ValueError, match=pattern):
        monte_carlo(*models, **options)
