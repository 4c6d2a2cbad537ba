"""Monte Carlo campaigns: the closed loop across the uncertainty set (4) and the delay bounds (2).

Each trace draws an uncertainty realisation F(t) with ||F(t)|| <= 1 and a delay profile tau(t)
in [0, tau_max] with rate at most tau_rate, from its own seed, so a trace is the same whichever
batch or machine computes it. Traces are stepped together in vectorised batches (one
:func:`~dobc_control.dde.solve_dde_traces` call per batch: each trace with its own delay, step
sizes, error control and breakpoints, as in a single run), and batches can be spread over any
:class:`concurrent.futures.Executor`: a process pool, or a Dask cluster through
``dask.distributed.Client.get_executor()``.

Campaigns larger than memory: ``keep="summaries"`` returns only the per-trace summaries (each
batch's are computed where it runs, so the client never holds a trace), and ``store=PATH``
streams every batch's traces and summaries to a Parquet store as it completes
(:mod:`~dobc_control.analysis.campaign_store`), which :func:`~dobc_control.open_campaign`
reopens lazily and a later call with the same arguments resumes. At most two batches per worker
are in flight, so the client holds a bounded number of results whatever the campaign's size.

Two kinds of realisation, alternating by trace index:

* ``"smooth"``: :class:`~dobc_control.profiles.SmoothRandomUncertainty` (a sum of random matrix
  sinusoids scaled onto the unit ball) with a :class:`~dobc_control.profiles.SmoothRandomDelay`;
* ``"extreme"``: :class:`~dobc_control.profiles.PiecewiseConstantUncertainty` (matrices with all
  singular values 1, switched at random times) with a delay that sweeps [0, tau_max] at the
  largest rate tau_rate allows.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, wait
from dataclasses import dataclass, fields, replace
from typing import Any, Literal

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_vector, positive_int, require_model
from ..dde import kernel
from ..design import ControllerObserver
from ..profiles import (
    PiecewiseConstantUncertainty,
    SinusoidalDelay,
    SmoothRandomDelay,
    SmoothRandomUncertainty,
)
from ..simulate import ClosedLoop, closed_loop, initial_estimate
from ..systems import ExosystemDisturbance, UncertainDelaySystem
from . import campaign_store
from .montecarlo_batch import (  # noqa: F401  (also read from here)
    _BatchJob,
    _BatchLoopRHS,
    _BatchResult,
    _LoopOperators,
    _MapEach,
    _mapped_uncertainty,
    _outputs,
    _run_batch,
    _summarise,
)

__all__ = ["MonteCarloResponse", "TraceSample", "monte_carlo", "sample_traces"]

KINDS = ("smooth", "extreme")
KEEP = ("traces", "summaries")


@dataclass(frozen=True)
class TraceSample:
    """One trace's draw: its kind, seed, uncertainty realisation and delay profile.

    See Also
    --------
    sample_traces : draws them.
    monte_carlo : runs them.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> dc.sample_traces(fighter.plant(), 2)[1].kind
    'extreme'
    """

    index: int
    kind: str
    seed: int
    F: Any
    tau: Any


def sample_traces(
    plant: UncertainDelaySystem,
    n: int,
    seed: int = 0,
    *,
    T: float = 20.0,
    kinds: Sequence[str] = KINDS,
) -> list[TraceSample]:
    """Draw `n` traces' (F(t), tau(t)) within (2) and (4), reproducibly from `seed`.

    Trace i gets the kind ``kinds[i % len(kinds)]`` and the seed
    ``s_i = numpy.random.SeedSequence(seed).generate_state(n)[i]``; its F(t) is drawn from the
    seed ``SeedSequence(s_i).generate_state(2)[0]`` and its tau(t) from ``[1]``, two independent
    streams. Nothing depends on how traces are later batched.

    See Also
    --------
    TraceSample : one draw.
    monte_carlo : simulates the draws.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> [s.kind for s in dc.sample_traces(fighter.plant(), 3, seed=7)]
    ['smooth', 'extreme', 'smooth']
    """
    require_model(plant, UncertainDelaySystem, "plant")
    n = positive_int(n, "n")
    kinds = tuple(kinds)
    if not kinds or any(k not in KINDS for k in kinds):
        raise ValueError(f"kinds must be a non-empty subset of {KINDS}; got {kinds!r}")
    p, r = plant.Dunc.shape[1], plant.E1.shape[0]
    seeds = np.random.SeedSequence(seed).generate_state(n, dtype=np.uint32)
    samples = []
    for i, trace_seed in enumerate(int(s) for s in seeds):
        kind = kinds[i % len(kinds)]
        # Two streams: drawing F and tau from one seed would tie tau's draws to F's.
        F_seed, tau_seed = (int(s) for s in np.random.SeedSequence(trace_seed).generate_state(2))
        F = None
        if p and r:
            F = (
                SmoothRandomUncertainty((p, r), F_seed)
                if kind == "smooth"
                else PiecewiseConstantUncertainty((p, r), F_seed, horizon=T)
            )
        samples.append(TraceSample(i, kind, trace_seed, F, _delay(plant, kind, tau_seed)))
    return samples


def _delay(plant: UncertainDelaySystem, kind: str, seed: int) -> SinusoidalDelay:
    tau_max, tau_rate = plant.tau_max, plant.tau_rate
    if tau_max == 0:
        return SinusoidalDelay(0.0)
    if kind == "smooth":
        return SmoothRandomDelay(tau_max, tau_rate, seed).profile
    half = tau_max / 2
    phase = float(np.random.default_rng(seed).uniform(0, 2 * np.pi))
    omega = tau_rate / half if tau_rate > 0 else 0.0
    return SinusoidalDelay(half, half if omega > 0 else 0.0, omega, phase)


class MonteCarloResponse(ct.TimeResponseData):
    r"""A multi-trace :class:`control.TimeResponseData` with per-trace summaries.

    ``outputs`` has shape (signals, traces, time) with the signals of
    :func:`~dobc_control.simulate`; ``states`` (closed-loop states, traces, time).

    See Also
    --------
    monte_carlo : returns it.
    ClosedLoopResponse : one trace.

    Attributes
    ----------
    samples : list of TraceSample
        Each trace's kind, seed, F(t) and tau(t).
    summary : dict of ndarray
        Per trace, over the plant's states x_i: ``peak`` (:math:`\max_i \max_t |x_i(t)|`,
        :func:`~dobc_control.peak`), ``settling_time`` (the latest of the states' settling
        times into 2% of their own peaks, :func:`~dobc_control.settling_time`; ``inf`` if one
        has not settled by the end), ``steady_state_error`` (:math:`\max_i |x_i|` over the last
        5 s, :func:`~dobc_control.steady_state_error`), ``success`` (the stepper's verdict for
        the trace's batch). A trace that blew up has nan figures.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter as f
    >>> plant, exo = f.plant(), f.exosystem()
    >>> design = dc.ControllerObserver.from_gains(plant, exo, f.K_PRINTED, f.L_PRINTED)
    >>> runs = dc.monte_carlo(plant, exo, design, 2, T=2.0, progress=False, x0=f.X0, xi0=f.XI0)
    >>> runs.outputs.shape[:2], sorted(runs.summary)
    ((9, 2), ['peak', 'settling_time', 'steady_state_error', 'success'])
    """

    samples: list[TraceSample]
    summary: dict[str, NDArray]

    def summary_frame(self):
        """The per-trace summary as a pandas DataFrame indexed by trace (needs pandas).

        Its columns are ``kind``, ``seed``, then those of :attr:`summary`: the table that
        ``monte_carlo(..., keep="summaries")`` returns.
        """
        import pandas as pd

        return pd.DataFrame(_summary_columns(self.samples, self.summary)).set_index("trace")


def monte_carlo(
    plant: UncertainDelaySystem,
    exo: ExosystemDisturbance,
    design: ControllerObserver,
    n: int = 200,
    seed: int = 0,
    executor: Executor | None = None,
    progress: bool = True,
    *,
    T: float = 20.0,
    x0: ArrayLike,
    xi0: ArrayLike,
    dhat0: ArrayLike | None = None,
    xi_hat0: ArrayLike | None = None,
    t_eval: ArrayLike | None = None,
    batch_size: int = 64,
    kinds: Sequence[str] = KINDS,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    keep: Literal["traces", "summaries"] = "traces",
    store: str | os.PathLike | None = None,
    resume: bool = True,
    engine: str = "auto",
):
    """Simulate `n` traces of the closed loop across the uncertainty set and delay bounds.

    Parameters
    ----------
    plant, exo, design
        As for :func:`~dobc_control.simulate`; ``plant.tau`` and ``plant.F`` are replaced by
        each trace's draw (see :func:`sample_traces`).
    n : int
        Number of traces.
    seed : int
        Seed of the draws; the same seed gives the same traces and summaries on every executor.
    executor : concurrent.futures.Executor, optional
        Where batches run (default: here, one after another). A
        :class:`~concurrent.futures.ProcessPoolExecutor`, or
        ``dask.distributed.Client(...).get_executor()``. Two batches per worker are in flight
        at a time.
    progress : bool
        Show a tqdm bar over traces (when tqdm is installed).
    T, x0, xi0, dhat0, xi_hat0, t_eval, rtol, atol
        As for :func:`~dobc_control.simulate` (all traces start from the same initial values).
    batch_size : int
        Traces stepped together by one vectorised run.
    kinds : sequence of {"smooth", "extreme"}
        The kinds of realisation, alternating by trace index.
    keep : {"traces", "summaries"}
        What to return: every trace (a :class:`MonteCarloResponse`), or only the per-trace
        summaries, so that no trace reaches the caller's process (campaigns beyond memory).
    store : str or path-like, optional
        A directory to stream each batch's traces and summaries to as it completes, in
        Parquet (:func:`~dobc_control.open_campaign` reopens it lazily; needs pyarrow, the
        ``campaigns`` extra).
    resume : bool
        If `store` already holds this campaign (the same parameters and seed in its manifest),
        compute only the batches it lacks; False refuses an existing store.
    engine : {"auto", "numpy", "numba"}
        The stepper's engine (:mod:`dobc_control.dde.kernel`): ``"numba"`` runs every trace
        through the compiled kernel (the same method as the numpy engine's traces; ``pip
        install "dobc-control[fast]"``). ``"auto"`` (default) takes the kernel when numba is
        installed and either it is already compiled (in this process or on disk, e.g. after
        ``dobc-control warmup``) or the campaign has at least
        :data:`~dobc_control.dde.kernel.AUTO_COLD_TRACES` (2000) traces, which pay for a cold
        compile; otherwise the numpy engine.

    Returns
    -------
    MonteCarloResponse or pandas.DataFrame or dict of ndarray
        With ``keep="traces"``, a multi-trace ``control.TimeResponseData`` with ``summary`` and
        ``samples``. With ``keep="summaries"``, the table of
        :meth:`MonteCarloResponse.summary_frame` (indexed by trace: ``kind``, ``seed``,
        ``peak``, ``settling_time``, ``steady_state_error``, ``success``) as a pandas DataFrame,
        or, without pandas, a dict of those columns (and ``trace``) as numpy arrays.

    Raises
    ------
    ValueError
        For bad arguments, or a `store` that holds a different campaign (the message names the
        parameters that differ).
    ImportError
        If `store` is given and pyarrow is not installed, or under ``engine="numba"``
        without numba (naming the extra to install).

    See Also
    --------
    sample_traces : the draws of F(t) and tau(t).
    simulate : one trace.
    open_campaign : a campaign streamed to a store with ``store=``.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter as f
    >>> plant, exo = f.plant(), f.exosystem()
    >>> design = dc.ControllerObserver.from_gains(plant, exo, f.K_PRINTED, f.L_PRINTED)
    >>> runs = dc.monte_carlo(plant, exo, design, 4, T=2.0, progress=False, x0=f.X0, xi0=f.XI0)
    >>> len(runs.samples), bool(runs.summary["success"].all())
    (4, True)
    """
    n = positive_int(n, "n")
    batch_size = positive_int(batch_size, "batch_size")
    if executor is not None and not isinstance(executor, Executor):
        raise ValueError(
            "executor must be a concurrent.futures.Executor (e.g. a ProcessPoolExecutor, or "
            f"dask.distributed.Client.get_executor()); got {type(executor).__name__}"
        )
    if keep not in KEEP:
        raise ValueError(f"keep must be one of {KEEP}; got {keep!r}")
    if not isinstance(resume, bool):
        raise ValueError(f"resume must be True or False; got {resume!r}")
    T = float(T)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"T must be a positive horizon in seconds; got {T!r}")
    engine = _resolved_engine(engine, n)
    loop = closed_loop(plant, exo, design)
    loop = _without_callables(loop)
    z0 = _initial_state(loop, exo, design, x0, xi0, dhat0, xi_hat0)
    times = (
        np.linspace(0.0, T, round(100 * T) + 1)
        if t_eval is None
        else np.asarray(t_eval, dtype=float)
    )
    samples = sample_traces(plant, n, seed, T=T, kinds=kinds)
    settings = (z0, T, times, plant.tau_max, rtol, atol, engine)
    jobs = _batch_jobs(loop, samples, settings, batch_size, keep == "traces" or store is not None)
    done: set[int] = set()
    if store is not None:
        parameters = dict(n=n, seed=seed, T=T, batch_size=batch_size, kinds=list(kinds))
        parameters.update(rtol=rtol, atol=atol, tau_max=plant.tau_max, tau_rate=plant.tau_rate)
        # The user's initial values, not the observer's state sigma0 = xi_hat0 + L x0: with
        # another design a refusal would list a difference in it that nobody gave.
        start = np.concatenate([z0[: loop.n + loop.q], initial_estimate(exo, dhat0, xi_hat0)])
        manifest = _manifest(loop, jobs, times, start, parameters)
        done = campaign_store.prepare_store(store, manifest, resume)
    collected = _Collected(loop, samples, times, keep == "traces", store)
    if done:
        collected.add_stored(campaign_store.open_campaign(store))
    todo = [job for job in jobs if job.batch not in done]
    for result in _completed(todo, executor, progress, n):
        collected.add(result)
    if keep == "summaries":
        return _summary_table(samples, collected.summary)
    return _response(loop, plant, samples, times, collected.z, collected.summary, design)


def _resolved_engine(engine: str, n: int) -> str:
    """The engine every batch uses: "auto" decided once here (the rule of `monte_carlo`)."""
    engine = kernel.check_engine(engine)
    large = n >= kernel.AUTO_COLD_TRACES
    return "numba" if kernel.use_kernel(engine, None, large) else "numpy"


def _batch_jobs(loop, samples, settings, batch_size, return_traces) -> list[_BatchJob]:
    # The traces of one kind, then the next, cut into batches: a batch of traces that each
    # take their own steps costs as many passes as its dearest trace needs, so traces of like
    # cost (a kind) share batches; only the batch where the kinds meet holds both.
    ordered = [s for kind in KINDS for s in samples if s.kind == kind]
    return [
        _BatchJob(k, return_traces, loop, ordered[start : start + batch_size], *settings)
        for k, start in enumerate(range(0, len(ordered), batch_size))
    ]


def _without_callables(loop: ClosedLoop) -> ClosedLoop:
    return replace(loop, F=None)


def _initial_state(loop, exo, design, x0, xi0, dhat0, xi_hat0) -> NDArray:
    x0 = as_vector(x0, "x0", loop.n)
    xi0 = as_vector(xi0, "xi0", loop.q)
    return np.concatenate([x0, xi0, initial_estimate(exo, dhat0, xi_hat0) + design.L @ x0])


def _loop_digest(loop: ClosedLoop) -> str:
    """A digest of every number and label of the loop (what plant, exo and design fix)."""
    digest = hashlib.sha256()
    for item in fields(loop):
        value = getattr(loop, item.name)
        if item.name == "F":
            continue
        if isinstance(value, np.ndarray):
            array = np.ascontiguousarray(value, dtype=float)
            digest.update(f"{item.name}{array.shape}".encode())
            digest.update(array.tobytes())
        else:
            digest.update(f"{item.name}={value!r}".encode())
    return digest.hexdigest()


def _manifest(loop: ClosedLoop, jobs, times, start, parameters: dict) -> dict:
    """What identifies the campaign in its store (the parameters compared on resuming)."""
    parameters = dict(parameters)
    seed = parameters["seed"]
    if isinstance(seed, np.integer):
        parameters["seed"] = int(seed)
    try:
        json.dumps(parameters["seed"])
    except TypeError:
        parameters["seed"] = repr(seed)
    parameters["t_eval"] = campaign_store.time_grid(times)
    parameters["initial state (x0, xi0, xi_hat0)"] = start.tolist()
    parameters["closed loop (plant, exo, design)"] = _loop_digest(loop)
    signals = loop.output_labels + [s for s in loop.state_labels if s not in loop.output_labels]
    return {
        "format": campaign_store.FORMAT,
        "parameters": parameters,
        "batches": [[s.index for s in job.samples] for job in jobs],
        "time": campaign_store.time_grid(times),
        "signals": signals,
        "state_labels": list(loop.state_labels),
    }


class _Collected:
    """The client's side of a campaign: summaries by trace, and the traces if they are kept."""

    def __init__(self, loop, samples, times, keep_traces: bool, store) -> None:
        n = len(samples)
        self.loop, self.times, self.store = loop, times, store
        self.summary = {key: np.full(n, np.nan) for key in campaign_store.SUMMARY_FIELDS}
        self.summary["success"] = np.zeros(n, dtype=bool)
        self.samples = samples
        self.z = np.empty((n, loop.size, times.size)) if keep_traces else None

    def add(self, result: _BatchResult) -> None:
        rows = result.indices
        for key, values in result.summary.items():
            self.summary[key][rows] = values
        if self.store is not None:
            columns = dict(zip(self.loop.output_labels, _outputs(self.loop, result.z), strict=True))
            for i, label in enumerate(self.loop.state_labels):
                columns.setdefault(label, result.z[:, i])
            table = _summary_columns([self.samples[i] for i in rows], result.summary)
            del table["trace"]
            campaign_store.write_batch(self.store, result.batch, rows, self.times, columns, table)
        if self.z is not None:
            self.z[rows] = result.z

    def add_stored(self, campaign: campaign_store.Campaign) -> None:
        stored = campaign.summary_arrays()
        rows = stored["trace"]
        for key in campaign_store.SUMMARY_FIELDS:
            self.summary[key][rows] = stored[key]
        if self.z is not None:
            states = campaign.read_traces(rows, signals=self.loop.state_labels)
            self.z[rows] = np.transpose(states, (1, 0, 2))


def _in_flight(executor: Executor) -> int:
    # Two batches per worker keep every worker busy while bounding the results held here.
    workers = getattr(executor, "_max_workers", None) or os.cpu_count() or 1
    return 2 * workers


def _completed(
    jobs: list[_BatchJob], executor: Executor | None, progress: bool, total: int
) -> Iterator[_BatchResult]:
    """The batches' results as they complete, with a bounded number in flight."""
    bar = None
    if progress:
        try:
            from tqdm.auto import tqdm

            remaining = sum(len(j.samples) for j in jobs)
            bar = tqdm(total=total, initial=total - remaining, unit="trace", leave=False)
        except ImportError:
            bar = None
    pending: set = set()
    try:
        if executor is None:
            for job in jobs:
                result = _run_batch(job)
                yield result
                if bar is not None:
                    bar.update(len(result.indices))
            return
        queue = iter(jobs)
        while True:
            for job in queue:
                pending.add(executor.submit(_run_batch, job))
                if len(pending) >= _in_flight(executor):
                    break
            if not pending:
                return
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                result = future.result()
                yield result
                if bar is not None:
                    bar.update(len(result.indices))
    finally:
        # An interrupted campaign leaves the batches written; the rest are not started.
        for future in pending:
            future.cancel()
        if bar is not None:
            bar.close()


def _summary_columns(samples: Sequence[TraceSample], summary: dict[str, NDArray]) -> dict:
    columns: dict[str, Any] = {
        "trace": np.array([s.index for s in samples], dtype=np.int64),
        "kind": np.array([s.kind for s in samples]),
        "seed": np.array([s.seed for s in samples], dtype=np.int64),
    }
    columns.update(summary)
    return columns


def _summary_table(samples: Sequence[TraceSample], summary: dict[str, NDArray]):
    """The summaries as a pandas DataFrame indexed by trace, or a dict of arrays without pandas."""
    columns = _summary_columns(samples, summary)
    try:
        import pandas as pd
    except ImportError:
        return columns
    return pd.DataFrame(columns).set_index("trace")


def _response(loop, plant, samples, times, z, summary, design) -> MonteCarloResponse:
    n_traces = z.shape[0]
    success = summary["success"]
    # The outputs (signals, traces, time) are built inside the call, so that only the
    # response's own copy outlives it (a large campaign holds several arrays of this size).
    resp = MonteCarloResponse(
        times,
        _outputs(loop, z),
        np.transpose(z, (1, 0, 2)),
        inputs=None,
        issiso=False,
        output_labels=loop.output_labels,
        state_labels=list(loop.state_labels),
        multi_trace=True,
        trace_labels=[f"{s.kind}[{s.index}]" for s in samples],
        title="Monte Carlo: DOBC closed loop"
        + ("" if design.compensate else " without compensation"),
        sysname=plant.name,
        success=bool(success.all()),
        message=f"{int(success.sum())} of {n_traces} traces reached the end",
    )
    resp.samples = samples
    resp.summary = summary
    return resp
