"""Figures of a closed-loop response: the paper's Figs. 1-3 and a with/without-compensation view.

Each function takes :class:`control.TimeResponseData` from :func:`~dobc_control.simulate` and
returns a pyplot Figure (so notebooks show it and ``plt.close`` frees it); nothing is saved here.
"""

from __future__ import annotations

from collections.abc import Sequence

import control as ct
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_compensation", "plot_disturbance_estimate", "plot_states"]

_SIZE = (7.0, 4.5)


def _series(resp: ct.TimeResponseData, label: str) -> np.ndarray:
    return np.asarray(resp.outputs)[resp.output_labels.index(label)]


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
    fig = plt.figure(figsize=_SIZE, layout="constrained")
    ax = fig.add_subplot()
    for label, unit in zip(labels, units, strict=True):
        ax.plot(resp.time, _series(resp, label), label=f"{label} [{unit}]" if unit else label)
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
    return [s for s in resp.output_labels if not s.startswith(("d[", "d_hat[", "u["))]
