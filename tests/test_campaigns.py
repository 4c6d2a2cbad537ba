"""Campaigns beyond memory: keep="summaries", the Parquet store, resuming, executors agree."""

import importlib
import sys
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest
from test_montecarlo import KW, printed_gains_models

import dobc_control as dc
from dobc_control.analysis import campaign_store, montecarlo
from dobc_control.examples import fighter

pytest.importorskip("pyarrow")

# 8 traces in 4 batches of 2 (the smooth traces first, then the extreme ones)
CAMPAIGN = dict(n=8, seed=3, progress=False, T=6.0, batch_size=2, **KW)
FIGURES = ("peak", "settling_time", "steady_state_error", "success")


@pytest.fixture(scope="module")
def models():
    return printed_gains_models()


@pytest.fixture(scope="module")
def in_memory(models):
    return dc.monte_carlo(*models, **CAMPAIGN)


@pytest.fixture(scope="module")
def stored(models, tmp_path_factory):
    path = tmp_path_factory.mktemp("campaign") / "store"
    resp = dc.monte_carlo(*models, store=path, **CAMPAIGN)
    return path, resp


def assert_same_summaries(table, summary):
    for key in FIGURES:
        np.testing.assert_array_equal(np.asarray(table[key]), summary[key], err_msg=key)


def test_keep_summaries_equals_the_summaries_of_keep_traces(models, in_memory):
    table = dc.monte_carlo(*models, keep="summaries", **CAMPAIGN)
    assert list(table.index) == list(range(8)) and table.index.name == "trace"
    assert list(table["kind"]) == [s.kind for s in in_memory.samples]
    assert list(table["seed"]) == [s.seed for s in in_memory.samples]
    assert_same_summaries(table, in_memory.summary)
    # the figures read from the kept traces directly (the worst plant state of each trace)
    x = np.abs(in_memory.outputs[:3])
    np.testing.assert_array_equal(table["peak"], x.max(axis=(0, 2)))
    late = in_memory.time >= in_memory.time[-1] - 5.0
    np.testing.assert_array_equal(table["steady_state_error"], x[:, :, late].max(axis=(0, 2)))
    assert table.equals(in_memory.summary_frame())


def test_keep_summaries_without_pandas_is_a_dict_of_arrays(models, in_memory, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    table = dc.monte_carlo(*models, keep="summaries", **CAMPAIGN)
    assert isinstance(table, dict)
    np.testing.assert_array_equal(table["trace"], np.arange(8))
    assert_same_summaries(table, in_memory.summary)


def test_summaries_identical_on_a_process_pool_and_on_dask(models, in_memory):
    with ProcessPoolExecutor(max_workers=2) as pool:
        on_pool = dc.monte_carlo(*models, executor=pool, keep="summaries", **CAMPAIGN)
    assert_same_summaries(on_pool, in_memory.summary)
    distributed = pytest.importorskip("distributed")
    with distributed.Client(
        processes=False, n_workers=1, threads_per_worker=2, dashboard_address=":0"
    ) as client:
        on_dask = dc.monte_carlo(
            *models, executor=client.get_executor(), keep="summaries", **CAMPAIGN
        )
    assert_same_summaries(on_dask, in_memory.summary)


def test_the_store_reopened_lazily_equals_the_campaign_in_memory(stored, in_memory):
    path, resp = stored
    np.testing.assert_array_equal(resp.states, in_memory.states)
    campaign = dc.open_campaign(path)
    assert campaign.complete
    assert campaign.traces.count_rows() == 8 * in_memory.time.size  # nothing read but metadata
    np.testing.assert_array_equal(campaign.time, in_memory.time)
    outputs = campaign.read_traces(range(8), signals=in_memory.output_labels)
    np.testing.assert_array_equal(outputs, in_memory.outputs)
    states = campaign.read_traces([7, 2, 5], signals=in_memory.state_labels)
    np.testing.assert_array_equal(states, in_memory.states[:, [7, 2, 5]])
    assert campaign.summary_frame().equals(in_memory.summary_frame())
    # an independent reader of the same files: pandas, one row per (trace, time)
    pd = pytest.importorskip("pandas")
    frame = pd.read_parquet(path / "traces").sort_values(["trace", "time"])
    theta = frame["theta"].to_numpy().reshape(8, -1)
    np.testing.assert_array_equal(theta, in_memory.outputs[0])


def test_stored_traces_equal_their_own_single_simulations(models, stored):
    path, _ = stored
    _plant, exo, design = models
    campaign = dc.open_campaign(path)
    samples = montecarlo.sample_traces(fighter.plant(), 8, seed=3, T=6.0)
    for index in (0, 1):  # one smooth trace, one extreme
        sample = samples[index]
        own = fighter.plant(tau=sample.tau, F=sample.F)
        single = dc.simulate(own, exo, design, 6.0, rtol=1e-9, atol=1e-12, **KW)
        traces = campaign.read_traces([index], signals=single.state_labels)[:, 0]
        np.testing.assert_allclose(traces, single.states, atol=2e-6)


def run_until_interrupted(monkeypatch, after: int):
    """Let `after` batches complete, then interrupt the campaign as Ctrl-C would."""
    real, calls = montecarlo._run_batch, []

    def interrupted(job):
        if len(calls) == after:
            raise KeyboardInterrupt
        calls.append(job.batch)
        return real(job)

    monkeypatch.setattr(montecarlo, "_run_batch", interrupted)
    return real


def test_an_interrupted_campaign_resumes_to_the_uninterrupted_one(
    models, in_memory, tmp_path, monkeypatch
):
    path = tmp_path / "store"
    real = run_until_interrupted(monkeypatch, after=2)
    with pytest.raises(KeyboardInterrupt):
        dc.monte_carlo(*models, store=path, **CAMPAIGN)
    assert dc.open_campaign(path).completed_batches == {0, 1}
    ran = []
    monkeypatch.setattr(montecarlo, "_run_batch", lambda job: ran.append(job.batch) or real(job))
    resumed = dc.monte_carlo(*models, store=path, **{**CAMPAIGN, "progress": True})
    assert ran == [2, 3]  # only the batches the store lacked
    np.testing.assert_array_equal(resumed.states, in_memory.states)
    assert resumed.summary_frame().equals(in_memory.summary_frame())
    assert dc.open_campaign(path).summary_frame().equals(in_memory.summary_frame())


def test_a_store_missing_its_last_batch_resumes_with_keep_summaries(models, in_memory, tmp_path):
    path = tmp_path / "store"
    dc.monte_carlo(*models, store=path, keep="summaries", **CAMPAIGN)
    for folder in ("traces", "summaries"):
        (path / folder / "batch-00003.parquet").unlink()
    (path / "traces" / "batch-00002.parquet").unlink()  # a batch whose summary file remains
    assert dc.open_campaign(path).completed_batches == {0, 1}
    with pytest.warns(dc.CampaignStoreWarning, match="batch 2's summary file .* no traces"):
        table = dc.monte_carlo(*models, store=path, keep="summaries", **CAMPAIGN)
    assert table.equals(in_memory.summary_frame())
    outputs = dc.open_campaign(path).read_traces(range(8), signals=in_memory.output_labels)
    np.testing.assert_array_equal(outputs, in_memory.outputs)


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"seed": 4}, "seed: 3 in the store, 4 here"),
        ({"rtol": 1e-7}, "rtol: 1e-06 in the store, 1e-07 here"),
        ({"batch_size": 3}, "batch_size"),
        ({"x0": [0.0, 0.0, 0.1]}, "initial state"),
        ({"T": 5.0}, "T: 6.0 in the store, 5.0 here"),
    ],
)
def test_a_different_campaign_is_refused_naming_the_mismatch(models, stored, change, named):
    path, _ = stored
    with pytest.raises(ValueError, match="holds a different campaign") as error:
        dc.monte_carlo(*models, store=path, **{**CAMPAIGN, **change})
    assert named in str(error.value)


def test_a_different_design_is_refused(models, stored):
    path, _ = stored
    plant, exo, _design = models
    other = dc.ControllerObserver.from_gains(plant, exo, 2 * fighter.K_PRINTED, fighter.L_PRINTED)
    with pytest.raises(ValueError, match=r"closed loop \(plant, exo, design\)"):
        dc.monte_carlo(plant, exo, other, store=path, **CAMPAIGN)


def test_store_and_open_campaign_refuse_what_is_not_a_store(models, stored, tmp_path):
    path, _ = stored
    with pytest.raises(ValueError, match="pass resume=True"):
        dc.monte_carlo(*models, store=path, resume=False, **CAMPAIGN)
    (tmp_path / "notes.txt").write_text("not a campaign")
    with pytest.raises(ValueError, match="store must be a new or empty directory"):
        dc.monte_carlo(*models, store=tmp_path, **CAMPAIGN)
    with pytest.raises(ValueError, match="path must be a campaign store"):
        dc.open_campaign(tmp_path)
    (tmp_path / "manifest.json").write_text('{"format": "another/1"}')
    with pytest.raises(ValueError, match="path must be a store of format 'dobc-campaign/1'"):
        dc.monte_carlo(*models, store=tmp_path, **CAMPAIGN)
    campaign = dc.open_campaign(path)
    with pytest.raises(ValueError, match="signals must be stored signals"):
        campaign.read_traces([0], signals=["nope"])
    with pytest.raises(ValueError, match=r"indices must be traces in the store.*\[8\]"):
        campaign.read_traces([0, 8])


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"keep": "outputs"}, "keep must be one of"),
        ({"resume": "yes"}, "resume must be True or False"),
    ],
)
def test_campaign_arguments_are_checked(models, kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        dc.monte_carlo(*models, **{**CAMPAIGN, "n": 2, **kwargs})


def test_without_pyarrow_the_package_imports_and_a_store_names_the_extra(
    models, tmp_path, monkeypatch
):
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    # a fresh import of the whole package with pyarrow absent (the modules are put back after)
    for name in [m for m in sys.modules if m == "dobc_control" or m.startswith("dobc_control.")]:
        monkeypatch.delitem(sys.modules, name)
    fresh = importlib.import_module("dobc_control")
    assert fresh is not dc and callable(fresh.open_campaign)
    with pytest.raises(ImportError, match=r"dobc-control\[campaigns\]"):
        dc.monte_carlo(*models, store=tmp_path / "store", **CAMPAIGN)
    with pytest.raises(ImportError, match=r"dobc-control\[campaigns\]"):
        dc.open_campaign(tmp_path)


class CountingPool(ThreadPoolExecutor):
    """A one-worker pool that records how many of its futures were unfinished at each submit."""

    def __init__(self):
        super().__init__(max_workers=1)
        self.futures, self.outstanding = [], []

    def submit(self, fn, /, *args, **kwargs):
        self.outstanding.append(sum(not f.done() for f in self.futures) + 1)
        future = super().submit(fn, *args, **kwargs)
        self.futures.append(future)
        return future


def test_at_most_two_batches_per_worker_are_in_flight(models, in_memory):
    with CountingPool() as pool:
        table = dc.monte_carlo(*models, executor=pool, keep="summaries", **CAMPAIGN)
    assert len(pool.futures) == 4 and max(pool.outstanding) <= 2
    assert_same_summaries(table, in_memory.summary)


# -- what the trial hit (issue 18, items 5 and 9) --------------------------------------------


def test_a_corrupt_manifest_is_named(models, tmp_path):
    path = tmp_path / "store"
    (path / "traces").mkdir(parents=True)
    (path / "manifest.json").write_text('{"format": "dobc-campaign/1", "batches": [[0, 1')
    with pytest.raises(ValueError, match=r"manifest\.json is not valid JSON .*corrupt"):
        dc.open_campaign(path)
    with pytest.raises(ValueError, match=r"manifest\.json is not valid JSON"):
        dc.monte_carlo(*models, store=path, **CAMPAIGN)
    (path / "manifest.json").write_text('{"format": "dobc-campaign/1"}')
    with pytest.raises(ValueError, match=r"manifest\.json is not a complete manifest"):
        dc.open_campaign(path)


@pytest.mark.parametrize("folder", ["summaries", "traces"])
def test_a_broken_batch_file_is_named_and_run_again(models, in_memory, tmp_path, folder):
    """A 0-byte file counted as done, and pyarrow's ArrowInvalid came on reading; now the
    file is set aside under a hidden name, named in a warning, and its batch re-run."""
    path = tmp_path / "store"
    dc.monte_carlo(*models, store=path, **CAMPAIGN)
    broken = path / folder / "batch-00001.parquet"
    broken.write_bytes(b"")
    assert dc.open_campaign(path).completed_batches == {0, 2, 3}
    ran = []
    real = montecarlo._run_batch
    try:
        montecarlo._run_batch = lambda job: ran.append(job.batch) or real(job)
        with pytest.warns(dc.CampaignStoreWarning, match=r"batch 1's file .*batch-00001"):
            resumed = dc.monte_carlo(*models, store=path, **CAMPAIGN)
    finally:
        montecarlo._run_batch = real
    assert ran == [1]
    np.testing.assert_array_equal(resumed.states, in_memory.states)
    assert (path / folder / ".batch-00001.parquet.broken").exists()
    assert dc.open_campaign(path).complete


def test_read_summaries_is_a_frame_as_monte_carlo_returns(stored, in_memory, monkeypatch):
    path, _ = stored
    campaign = dc.open_campaign(path)
    assert campaign.read_summaries().equals(in_memory.summary_frame())
    monkeypatch.setitem(sys.modules, "pandas", None)
    arrays = campaign.read_summaries()
    np.testing.assert_array_equal(arrays["trace"], np.arange(8))
    assert_same_summaries(arrays, in_memory.summary)


def test_completed_batches_is_a_property_and_the_call_is_deprecated(stored):
    campaign = dc.open_campaign(stored[0])
    assert campaign.completed_batches == {0, 1, 2, 3}
    with pytest.deprecated_call(match="completed_batches is a property"):
        assert campaign.completed_batches() == {0, 1, 2, 3}


def test_the_manifest_records_the_time_grid_not_every_time(stored, in_memory):
    path, _ = stored
    text = (path / "manifest.json").read_text()
    assert len(text) < 2_000  # 601 times written out would take about 4 kB
    campaign = dc.open_campaign(path)
    assert campaign.manifest["time"] == {"start": 0.0, "stop": 6.0, "count": 601}
    np.testing.assert_array_equal(campaign.time, in_memory.time)  # bit for bit
    irregular = np.array([0.0, 0.5, 2.0])
    assert campaign_store.time_grid(irregular) == [0.0, 0.5, 2.0]


def test_a_refused_resume_lists_only_what_the_caller_changed(models, stored):
    """Another L changes the observer's start sigma0 = xi_hat0 + L x0, which nobody gave: the
    refusal names the loop, not an 'initial state'."""
    path, _ = stored
    plant, exo, _design = models
    other = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, 2 * fighter.L_PRINTED)
    with pytest.raises(ValueError, match=r"closed loop \(plant, exo, design\)") as error:
        dc.monte_carlo(plant, exo, other, store=path, **CAMPAIGN)
    assert "initial state" not in str(error.value)
