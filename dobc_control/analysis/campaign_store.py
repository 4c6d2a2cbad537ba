"""Campaign stores: a Monte Carlo campaign's traces and summaries on disk, batch by batch.

A store is a directory of Apache Parquet files, written as :func:`~dobc_control.monte_carlo`'s
batches complete::

    PATH/manifest.json
        the campaign's parameters and seed, and its batches
    PATH/traces/batch-00012.parquet
        one row per (trace, time): columns trace, time, signals
    PATH/summaries/batch-00012.parquet
        one row per trace: kind, seed, peak, settling time, ...

Parquet, not Zarr: a batch holds traces of one kind (every other index), so in an N-D array
chunked along traces it would scatter into chunks that other batches also write, and a chunk
store has no per-batch completion mark. One Parquet file per batch is written whole (to a
hidden name, then renamed), so a file that exists is complete, and the files a crash leaves are
a record of the batches done. The long ("tidy") table is what ``pandas.read_parquet``,
``dask.dataframe.read_parquet``, Polars or DuckDB read as they stand, and
``xarray.Dataset.from_dataframe(frame.set_index(["trace", "time"]))`` turns a selection into an
array. Readers skip the hidden partial files (names starting with ".").

On resuming, each batch file's Parquet footer is checked (its row count against the manifest):
a batch with a file that is empty or unreadable (a disk filled up, a copy cut short), or with a
summary but no traces, has its files moved aside under hidden names ending ``.broken``, named in
a :class:`CampaignStoreWarning`, and is run again. The manifest records the output times by
their grid (start, stop, count) when they are uniform, not time by time.

The trace files hold the union of the response's outputs and closed-loop states (the plant's
states once), in float64, so that the traces read back equal the ones computed.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Campaign", "CampaignStoreWarning", "open_campaign"]

FORMAT = "dobc-campaign/1"
MANIFEST = "manifest.json"
SUMMARY_FIELDS = ("peak", "settling_time", "steady_state_error", "success")


class CampaignStoreWarning(UserWarning):
    """A batch file of a campaign store is broken; its batch is run again on resuming.

    See Also
    --------
    monte_carlo : ``store=`` writes a campaign, and resumes it.
    open_campaign : reads one back.

    Examples
    --------
    >>> import dobc_control as dc
    >>> issubclass(dc.CampaignStoreWarning, UserWarning)
    True
    """


def time_grid(times: NDArray) -> dict[str, float | int] | list[float]:
    """The output times as the manifest records them: ``{start, stop, count}`` for a uniform
    grid (``numpy.linspace`` gives the same times back, bit for bit), else the list."""
    if times.size >= 2:
        grid = np.linspace(times[0], times[-1], times.size)
        if np.array_equal(grid, times):
            return {"start": float(times[0]), "stop": float(times[-1]), "count": int(times.size)}
    return times.tolist()


def _grid_times(recorded: Any) -> NDArray:
    if isinstance(recorded, dict):
        return np.linspace(recorded["start"], recorded["stop"], recorded["count"])
    return np.asarray(recorded, dtype=float)


def _pyarrow():
    """The pyarrow modules a store needs, or an ImportError that names the extra."""
    try:
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.dataset as ds
        import pyarrow.parquet as pq
    except ImportError as err:
        raise ImportError(
            "campaign stores (store=, open_campaign) need pyarrow: "
            "pip install 'dobc-control[campaigns]'"
        ) from err
    return pa, pc, ds, pq


def _batch_name(batch: int) -> str:
    return f"batch-{batch:05d}.parquet"


def _write_atomically(table, target: Path) -> None:
    _, _, _, pq = _pyarrow()
    # A hidden name while writing: readers skip it, and a crash leaves no half file under the
    # name that marks the batch as done.
    partial = target.with_name("." + target.name + ".partial")
    pq.write_table(table, partial)
    os.replace(partial, target)


def _describe(value: Any) -> str:
    if isinstance(value, list) and len(value) > 6:
        return f"{len(value)} values from {value[0]!r} to {value[-1]!r}"
    return repr(value)


def prepare_store(path: str | os.PathLike, manifest: dict, resume: bool) -> set[int]:
    """Create the store at `path`, or reopen it to resume; the batches already written.

    Raises
    ------
    ValueError
        If `path` holds another campaign (the message names each parameter that differs), if it
        holds this one and `resume` is False, or if it is a non-empty directory that is not a
        store.
    """
    _pyarrow()
    root = Path(path)
    manifest_file = root / MANIFEST
    if manifest_file.exists():
        campaign = Campaign(root)  # refuses another format
        stored = campaign.manifest
        differences = [
            f"{key}: {_describe(stored['parameters'].get(key))} in the store, "
            f"{_describe(value)} here"
            for key, value in manifest["parameters"].items()
            if stored["parameters"].get(key) != value
        ]
        if differences:
            raise ValueError(
                f"store={str(root)!r} holds a different campaign; it cannot be resumed with "
                "these arguments (" + "; ".join(differences) + ")"
            )
        if not resume:
            raise ValueError(
                f"store={str(root)!r} already holds this campaign; pass resume=True to "
                "continue it, or choose another path"
            )
        campaign.set_aside_broken()
        return set(campaign.completed_batches)
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise ValueError(
            f"store must be a new or empty directory, or a campaign store to resume; "
            f"{str(root)!r} is neither"
        )
    for folder in ("traces", "summaries"):
        (root / folder).mkdir(parents=True, exist_ok=True)
    partial = root / ("." + MANIFEST + ".partial")
    partial.write_text(json.dumps(manifest, indent=1))
    os.replace(partial, manifest_file)
    return set()


def write_batch(
    path: str | os.PathLike,
    batch: int,
    indices: Sequence[int],
    times: NDArray,
    signals: dict[str, NDArray],
    summary: dict[str, Any],
) -> None:
    """Write one batch: its traces (each signal of shape (B, time)), then its summary rows.

    The summary file is written last: its presence marks the batch as done.
    """
    pa, _, _, _ = _pyarrow()
    root = Path(path)
    indices = np.asarray(indices, dtype=np.int64)
    columns = {
        "trace": pa.array(np.repeat(indices, times.size)),
        "time": pa.array(np.tile(times, indices.size)),
    }
    for name, values in signals.items():
        columns[name] = pa.array(np.ascontiguousarray(values, dtype=float).ravel())
    _write_atomically(pa.table(columns), root / "traces" / _batch_name(batch))
    rows = {"trace": pa.array(indices)}
    rows.update({key: pa.array(np.asarray(value)) for key, value in summary.items()})
    _write_atomically(pa.table(rows), root / "summaries" / _batch_name(batch))


class Campaign:
    """A lazy view of a campaign store (see the module's notes): nothing is read until asked.

    Attributes
    ----------
    path : pathlib.Path
        The store's directory.
    manifest : dict
        The campaign's parameters (``parameters``: seed, n, T, batch size, tolerances, initial
        state, a digest of the loop), its ``batches`` (trace indices per batch), ``time`` and
        ``signals``.
    traces : pyarrow.dataset.Dataset
        The traces, one row per (trace, time), read lazily (filter and project before
        ``to_table()``; ``dask.dataframe.read_parquet(path / "traces")`` is its Dask view).
    summaries : pyarrow.dataset.Dataset
        The per-trace summaries of the batches written.

    See Also
    --------
    open_campaign : opens one.
    monte_carlo : writes one with ``store=``.

    Examples
    --------
    >>> import tempfile
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter as f
    >>> plant, exo = f.plant(), f.exosystem()
    >>> design = dc.ControllerObserver.from_gains(plant, exo, f.K_PRINTED, f.L_PRINTED)
    >>> initial = {"x0": f.X0, "xi0": f.XI0, "T": 1.0, "progress": False}
    >>> with tempfile.TemporaryDirectory() as store:
    ...     _ = dc.monte_carlo(plant, exo, design, 2, store=store, **initial)
    ...     campaign = dc.open_campaign(store)
    ...     print(campaign.complete, len(campaign.summary_frame()))
    True 2
    """

    def __init__(self, path: str | os.PathLike) -> None:
        _pyarrow()
        self.path = Path(path)
        manifest_file = self.path / MANIFEST
        if not manifest_file.exists():
            raise ValueError(f"path must be a campaign store; {str(self.path)!r} has no {MANIFEST}")
        self.manifest = _read_manifest(manifest_file)
        if self.manifest.get("format") != FORMAT:
            raise ValueError(
                f"path must be a store of format {FORMAT!r}; {str(self.path)!r} is "
                f"{self.manifest.get('format')!r}"
            )
        keys = ("parameters", "batches", "time", "signals")
        missing = [key for key in keys if key not in self.manifest]
        if missing:
            raise ValueError(f"{manifest_file} is not a complete manifest: it lacks {missing}")

    @property
    def traces(self):
        """The traces as a pyarrow dataset (opened when asked: see the class's notes)."""
        _, _, ds, _ = _pyarrow()
        return ds.dataset(self.path / "traces", format="parquet")

    @property
    def summaries(self):
        """The summaries as a pyarrow dataset (opened when asked)."""
        _, _, ds, _ = _pyarrow()
        return ds.dataset(self.path / "summaries", format="parquet")

    @property
    def time(self) -> NDArray:
        """The output times shared by every trace."""
        return _grid_times(self.manifest["time"])

    @property
    def signals(self) -> list[str]:
        """The stored signals: the outputs, then the closed-loop states that are not outputs."""
        return list(self.manifest["signals"])

    @property
    def completed_batches(self) -> _BatchSet:
        """The batches whose traces and summaries are both written and readable: their
        Parquet footers give the row counts the manifest implies (a 0-byte or cut file does
        not count). A property; calling it, ``completed_batches()``, still works (deprecated).
        """
        return _BatchSet(
            b for b, (present, broken) in self._batch_files() if not broken and len(present) == 2
        )

    def _batch_files(self) -> list[tuple[int, tuple[list[Path], list[Path]]]]:
        """Each batch's files present, and the broken ones among them."""
        steps = self.time.size
        found = []
        for batch, indices in enumerate(self.manifest["batches"]):
            name = _batch_name(batch)
            rows = {"traces": len(indices) * steps, "summaries": len(indices)}
            present = [self.path / f / name for f in rows if (self.path / f / name).exists()]
            broken = [p for p in present if not _readable(p, rows[p.parent.name])]
            found.append((batch, (present, broken)))
        return found

    def set_aside_broken(self) -> list[Path]:
        """Move the files of each batch with a broken file (or a summary without its traces)
        to hidden ``.broken`` names (readers skip them) and warn, naming them: the batch
        counts as not done, to be run again. Returns the files moved."""
        moved = []
        for batch, (present, broken) in self._batch_files():
            orphan = len(present) == 1 and present[0].parent.name == "summaries"
            if not broken and not orphan:
                continue
            for file in present:
                aside = file.with_name("." + file.name + ".broken")
                os.replace(file, aside)
                moved.append(aside)
            what = (
                f"file {', '.join(map(str, broken))} is empty or not the Parquet file its "
                "manifest implies"
                if broken
                else f"summary file {present[0]} has no traces file"
            )
            warnings.warn(
                f"campaign store {str(self.path)!r}: batch {batch}'s {what}; its files are moved "
                "to hidden names ending .broken, and the batch is run again",
                CampaignStoreWarning,
                stacklevel=4,
            )
        return moved

    @property
    def complete(self) -> bool:
        """Whether every batch of the campaign is written."""
        return len(self.completed_batches) == len(self.manifest["batches"])

    def summary_arrays(self) -> dict[str, NDArray]:
        """The summaries written so far, sorted by trace: a dict of arrays (no pandas needed)."""
        table = self.summaries.to_table()
        order = np.argsort(table.column("trace").to_numpy())
        return {name: table.column(name).to_numpy()[order] for name in table.column_names}

    def read_summaries(self):
        """The summaries written so far, as ``monte_carlo(..., keep="summaries")`` returns
        them: a pandas DataFrame indexed by trace, or without pandas a dict of arrays sorted by
        trace (:meth:`summary_arrays`)."""
        try:
            import pandas as pd
        except ImportError:
            return self.summary_arrays()
        return pd.DataFrame(self.summary_arrays()).set_index("trace")

    def summary_frame(self):
        """The summaries written so far as a pandas DataFrame indexed by trace (needs pandas)."""
        import pandas as pd

        return pd.DataFrame(self.summary_arrays()).set_index("trace")

    def read_traces(self, indices: Sequence[int], signals: Sequence[str] | None = None) -> NDArray:
        """The traces `indices` as an array (signals, traces, time), the response's layout.

        Parameters
        ----------
        indices : sequence of int
            Trace indices, in the order wanted; each must have been written.
        signals : sequence of str, optional
            Stored signal names (default all, in the order of :attr:`signals`).

        Raises
        ------
        ValueError
            If a signal is not stored, or a trace is not (yet) in the store.
        """
        _, pc, _, _ = _pyarrow()
        names = self.signals if signals is None else list(signals)
        unknown = [s for s in names if s not in self.signals]
        if unknown:
            raise ValueError(f"signals must be stored signals, {self.signals}; got {unknown}")
        indices = np.asarray(indices, dtype=np.int64)
        table = self.traces.to_table(
            columns=["trace", "time", *names], filter=pc.field("trace").isin(indices)
        )
        found = table.column("trace").to_numpy()
        order = np.lexsort((table.column("time").to_numpy(), found))
        present = np.unique(found)
        missing = sorted(set(indices.tolist()) - set(present.tolist()))
        if missing:
            raise ValueError(f"indices must be traces in the store; not written: {missing[:10]}")
        steps = self.time.size
        # rows sorted by (trace, time): trace k's block is at its rank among the present ones
        rank = np.searchsorted(present, indices)
        values = np.stack([table.column(s).to_numpy()[order].reshape(-1, steps) for s in names])
        return values[:, rank]


class _BatchSet(frozenset):
    """A set of batch indices that can still be called, as the method it replaces was."""

    def __call__(self) -> set[int]:
        warnings.warn(
            "Campaign.completed_batches is a property: write campaign.completed_batches, "
            "without the call",
            DeprecationWarning,
            stacklevel=2,
        )
        return set(self)


def _read_manifest(manifest_file: Path) -> dict:
    """The manifest's JSON, or a ValueError naming the file (a corrupt or truncated store)."""
    try:
        manifest = json.loads(manifest_file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(
            f"{manifest_file} is not valid JSON ({err}): the campaign store's manifest is "
            "corrupt; restore it, or start the campaign in a new directory"
        ) from err
    if not isinstance(manifest, dict):
        raise ValueError(f"{manifest_file} must hold a JSON object; got {type(manifest).__name__}")
    return manifest


def _readable(file: Path, rows: int) -> bool:
    """Whether `file` is a Parquet file of `rows` rows (its footer only is read)."""
    _, _, _, pq = _pyarrow()
    try:
        return pq.read_metadata(file).num_rows == rows
    except Exception:  # pyarrow's ArrowInvalid, OSError: any unreadable file is broken
        return False


def open_campaign(path: str | os.PathLike) -> Campaign:
    """Open a campaign store written by ``monte_carlo(..., store=path)``, lazily.

    Parameters
    ----------
    path : str or path-like
        The store's directory.

    Returns
    -------
    Campaign
        A lazy view: ``traces`` and ``summaries`` are pyarrow datasets, read on demand;
        :meth:`Campaign.read_traces` and :meth:`Campaign.summary_frame` read a selection.

    Raises
    ------
    ImportError
        If pyarrow is not installed (``pip install 'dobc-control[campaigns]'``).
    ValueError
        If `path` is not a campaign store.

    See Also
    --------
    monte_carlo : writes the store (``store=path``) and resumes an interrupted one.

    Examples
    --------
    >>> import tempfile
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter as f
    >>> plant, exo = f.plant(), f.exosystem()
    >>> design = dc.ControllerObserver.from_gains(plant, exo, f.K_PRINTED, f.L_PRINTED)
    >>> initial = {"x0": f.X0, "xi0": f.XI0, "T": 1.0, "progress": False}
    >>> with tempfile.TemporaryDirectory() as store:
    ...     _ = dc.monte_carlo(plant, exo, design, 2, store=store, **initial)
    ...     campaign = dc.open_campaign(store)
    ...     frame = campaign.summary_frame()
    >>> list(frame.index), bool(frame["success"].all())
    ([0, 1], True)
    """
    return Campaign(path)
