"""Figures of a closed-loop response: an overview, the paper's Figs. 1-3 and a with/without view.

Each function takes the response of :func:`~dobc_control.simulate` (a
:class:`control.TimeResponseData`) and returns a pyplot Figure (so notebooks show it and
``plt.close`` frees it); nothing is saved here. :func:`plot_response` (also ``resp.plot()``) is
the overview: one panel for the states, one per channel for d with its estimate, one for the
control, and one each for the performance output z and the input w when the run has them.
Given python-control's keywords (``plot_inputs``, ``plot_outputs``, ``overlay_signals``, ...),
``resp.plot`` draws python-control's :func:`control.time_response_plot` instead, of the view
:func:`time_response_view` (the control u, and w, as inputs; the rest as outputs).
"""

from __future__ import annotations

from collections.abc import Sequence

import control as ct
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

__all__ = [
    "plot_compensation",
    "plot_disturbance_estimate",
    "plot_response",
    "plot_states",
    "time_response_view",
]

_SIZE = (7.0, 4.5)
_GROUPS = ("x", "d", "u", "z", "w")
_YLABELS = {"u": "control", "z": "performance z", "w": "input w"}


def _series(resp: ct.TimeResponseData, label: str) -> np.ndarray:
    labels = list(resp.output_labels)
    if label not in labels:
        raise ValueError(
            f"the response has no signal {label!r}; its signals are {', '.join(labels)}"
        )
    return np.asarray(resp.outputs)[labels.index(label)]


def plot_response(
    resp: ct.TimeResponseData,
    *,
    groups: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    title: str | None = None,
) -> Figure:
    """The response at a glance: the states in one panel, each d[j] with d_hat[j], the control.

    Parameters
    ----------
    resp : control.TimeResponseData
        From :func:`~dobc_control.simulate`.
    groups : sequence of {"x", "d", "u", "z", "w"}, optional
        The panels to draw, in order (default x, d, u, and z and w when the response has them,
        a run with an input w; "d" gives one panel per channel).
    units : sequence of str, optional
        Units of the states, for their legend.
    title : str, optional
        The figure's title (default the response's).

    Returns
    -------
    matplotlib.figure.Figure

    See Also
    --------
    ClosedLoopResponse.plot : the same, as a method of the response.
    dobc_control.plotting.plot_states : the paper's Fig. 1 (the module has Figs. 2-3 too).

    Examples
    --------
    >>> import matplotlib.pyplot as plt
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter as f
    >>> plant, exo = f.plant(), f.exosystem()
    >>> design = dc.ControllerObserver.from_gains(plant, exo, f.K_PRINTED, f.L_PRINTED)
    >>> resp = dc.simulate(plant, exo, design, 2.0, x0=f.X0, xi0=f.XI0)
    >>> fig = dc.plot_response(resp, units=f.STATE_UNITS)
    >>> len(fig.axes)
    4
    >>> plt.close(fig)
    """
    signals = _signal_groups(resp)
    present = [g for g in _GROUPS if g in ("x", "d", "u") or signals.get(g)]
    groups = list(present if groups is None else groups)
    unknown = [g for g in groups if g not in present]
    if unknown or not groups:
        raise ValueError(
            f"groups must be some of {', '.join(map(repr, present))} (the response's); got "
            f"{groups!r}"
        )
    if units is not None and len(units) != len(signals["x"]):
        raise ValueError(
            f"units must give one unit per state ({len(signals['x'])}); got {len(units)}"
        )
    panels: list[list[tuple[str, str, str]]] = []  # per panel: (signal, line style, legend)
    ylabels: list[str] = []
    for group in groups:
        if group == "x":
            units_x = list(units) if units is not None else [""] * len(signals["x"])
            named = zip(signals["x"], units_x, strict=True)
            panels.append([(s, "-", f"{s} [{u}]" if u else s) for s, u in named])
            ylabels.append("state")
        elif group == "d":
            for d, d_hat in zip(signals["d"], signals["d_hat"], strict=True):
                panels.append([(d, "-", d), (d_hat, "--", d_hat)])
                ylabels.append("disturbance")
        else:
            panels.append([(s, "-", s) for s in signals[group]])
            ylabels.append(_YLABELS[group])
    fig = plt.figure(figsize=(7.0, 1.2 + 1.9 * len(panels)), layout="constrained")
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, lines, ylabel in zip(axes, panels, ylabels, strict=True):
        for signal, style, legend in lines:
            ax.plot(resp.time, _series(resp, signal), style, label=legend)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(title or getattr(resp, "title", None) or "Closed-loop response")
    return fig


def time_response_view(resp: ct.TimeResponseData) -> ct.TimeResponseData:
    """The response as python-control's plots read a plant's: the control u (and w, in a run
    with an input w) as its inputs, every other row (x, d, d_hat, z) as its outputs."""
    groups = _signal_groups(resp)
    labels = list(resp.output_labels)
    inputs = [*groups["u"], *groups.get("w", [])]
    outputs = [s for s in labels if s not in inputs]
    rows = np.asarray(resp.outputs)
    return ct.TimeResponseData(
        resp.time,
        rows[[labels.index(s) for s in outputs]],
        resp.states,
        rows[[labels.index(s) for s in inputs]],
        output_labels=outputs,
        input_labels=inputs,
        state_labels=list(resp.state_labels),
        title=getattr(resp, "title", None),
        sysname=getattr(resp, "sysname", None),
        issiso=False,
    )


def plot_states(
    resp: ct.TimeResponseData,
    *,
    states: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    title: str = "Closed-loop state response (Fig. 1)",
) -> Figure:
    """The plant's states against time, one line each, as in the paper's Fig. 1."""
    labels = list(states) if states is not None else _state_labels(resp)
    units = list(units) if units is not None else [""] * len(labels)
    series = [_series(resp, label) for label in labels]  # bad names fail before a figure exists
    fig = plt.figure(figsize=_SIZE, layout="constrained")
    ax = fig.add_subplot()
    for label, unit, values in zip(labels, units, series, strict=True):
        ax.plot(resp.time, values, label=f"{label} [{unit}]" if unit else label)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("state")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def plot_disturbance_estimate(
    resp: ct.TimeResponseData, channel: int = 0, *, unit: str = "", title: str | None = None
) -> Figure:
    """The disturbance d_j and its estimate d_hat_j, as in the paper's Figs. 2 and 3."""
    channels = len(_signal_groups(resp)["d"])
    if isinstance(channel, bool) or not isinstance(channel, int | np.integer):
        raise ValueError(f"channel must be an integer in 0..{channels - 1}; got {channel!r}")
    if not 0 <= channel < channels:
        raise ValueError(
            f"channel must be in 0..{channels - 1} (the response has {channels} disturbance "
            f"channel(s), d[0]..d[{channels - 1}]); got {channel}"
        )
    fig = plt.figure(figsize=_SIZE, layout="constrained")
    ax = fig.add_subplot()
    ax.plot(resp.time, _series(resp, f"d[{channel}]"), label=f"d{channel + 1}")
    ax.plot(resp.time, _series(resp, f"d_hat[{channel}]"), "--", label=f"d_hat{channel + 1}")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(f"disturbance d{channel + 1}" + (f" [{unit}]" if unit else ""))
    ax.set_title(title or f"Disturbance d{channel + 1} and its estimate (Fig. {channel + 2})")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def plot_compensation(
    with_compensation: ct.TimeResponseData,
    without_compensation: ct.TimeResponseData,
    *,
    units: Sequence[str] | None = None,
) -> Figure:
    """Each state with u = K x - d_hat (DOBC) and with u = K x (no compensation), stacked."""
    labels = _state_labels(with_compensation)
    units = list(units) if units is not None else [""] * len(labels)
    fig = plt.figure(figsize=(7.0, 2.2 * len(labels)), layout="constrained")
    axes = fig.subplots(len(labels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, label, unit in zip(axes, labels, units, strict=True):
        ax.plot(
            with_compensation.time, _series(with_compensation, label), label="DOBC u = Kx - d_hat"
        )
        ax.plot(
            without_compensation.time,
            _series(without_compensation, label),
            "--",
            label="u = Kx only",
        )
        ax.set_ylabel(f"{label} [{unit}]" if unit else label)
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    axes[0].set_title("With and without the compensation u_c = -d_hat")
    axes[-1].set_xlabel("time t [s]")
    return fig


def _state_labels(resp: ct.TimeResponseData) -> list[str]:
    return _signal_groups(resp)["x"]


def _signal_groups(resp: ct.TimeResponseData) -> dict[str, list[str]]:
    """The response's rows by signal: its ``signal_groups`` where it has them, else by name."""
    groups = getattr(resp, "signal_groups", None)
    if groups is not None:
        return groups
    labels = list(resp.output_labels)
    by_prefix = {
        key: [s for s in labels if s.startswith(prefix)]
        for key, prefix in (("d", "d["), ("d_hat", "d_hat["), ("u", "u["))
    }
    taken = {s for names in by_prefix.values() for s in names}
    return {"x": [s for s in labels if s not in taken], **by_prefix}
