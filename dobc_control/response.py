"""The response of :func:`~dobc_control.simulate`: a :class:`control.TimeResponseData` with the
loop's signals grouped, and the output grid it is sampled on.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from typing import Any

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["DEFAULT_MAX_POINTS", "DEFAULT_POINTS_PER_SECOND", "ClosedLoopResponse"]

#: The default output grid: at most this many points per second ...
DEFAULT_POINTS_PER_SECOND = 100
#: ... and at most this many points in all (so a long horizon gets a coarser grid).
DEFAULT_MAX_POINTS = 100_001
#: The largest memory, in bytes, that the stored response of an explicit `t_eval` may take.
MEMORY_BUDGET = 2 * 1024**3
#: The largest spacing of the grid on which the realised tau(t) and F(t) are checked.
REALISATION_SPACING = 0.05


def _checked_horizon(T: Any) -> float:
    """T as a positive finite float; an array (python-control's ``timepts``) points to t_eval."""
    if np.ndim(T) != 0:
        raise ValueError(
            f"T must be the horizon in seconds, a single number; got an array of shape "
            f"{np.shape(T)}. To choose the output times, give T = their last time and t_eval = "
            "the times (python-control's timepts)"
        )
    try:
        horizon = float(T)
    except (TypeError, ValueError):
        raise ValueError(f"T must be a positive horizon in seconds; got {T!r}") from None
    if not (np.isfinite(horizon) and horizon > 0):
        raise ValueError(f"T must be a positive horizon in seconds; got {T!r}")
    return horizon


def _output_grid(T: float, t_eval: ArrayLike | None, rows: int) -> NDArray:
    """The output times: by default uniform, at most ``DEFAULT_POINTS_PER_SECOND`` per
    second and ``DEFAULT_MAX_POINTS`` in all; an explicit grid must fit
    ``MEMORY_BUDGET`` once stored (`rows` numbers per time, states and outputs)."""
    if t_eval is None:
        points = min(round(DEFAULT_POINTS_PER_SECOND * T) + 1, DEFAULT_MAX_POINTS)
        return np.linspace(0.0, T, max(points, 2))
    size = np.size(t_eval)
    if size == 0:
        raise ValueError("t_eval must hold at least one output time in [0, T]; got none")
    needed = 8 * size * (rows + 1)
    if needed > MEMORY_BUDGET:
        raise ValueError(
            f"t_eval has {size:,} times: the response would take {needed / 1024**3:.3g} GiB "
            f"({rows} signals per time), beyond the {MEMORY_BUDGET / 1024**3:g} GiB budget; "
            "give fewer output times"
        )
    try:
        times = np.asarray(t_eval, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"t_eval must be an array of output times; got {t_eval!r}") from None
    if times.ndim != 1 or not np.all(np.isfinite(times)):
        raise ValueError(f"t_eval must be a 1-D array of finite times; got shape {times.shape}")
    if times[0] < 0 or times[-1] > T:
        raise ValueError(
            f"t_eval must lie in [0, T] = [0, {T:g}]; got times from {times[0]:g} to {times[-1]:g}"
        )
    if np.any(np.diff(times) < 0):
        raise ValueError("t_eval must be sorted in increasing order")
    return times


def _realisation_spacing(T: float, t_eval: NDArray) -> float:
    """The spacing of the grid on which tau(t) and F(t) are checked over [0, T] (the output
    times are added to it): no wider than the output grid's mean spacing nor
    ``REALISATION_SPACING``."""
    return min(T / max(t_eval.size - 1, 1), REALISATION_SPACING)


class ClosedLoopResponse(ct.TimeResponseData):
    """The :class:`control.TimeResponseData` of :func:`simulate`, with grouped signals.

    Everything of python-control's class applies (``outputs``, ``to_pandas``, indexing by
    name). In addition :attr:`signal_groups` names the rows by signal, :meth:`plot` draws them
    grouped (states; d with d_hat; control) instead of one panel per row, and the text and
    HTML displays summarise the run (for notebooks).

    See Also
    --------
    simulate : returns it.
    MonteCarloResponse : the same for many traces.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> plant, exo = fighter.plant(), fighter.exosystem()
    >>> design = dc.ControllerObserver.from_gains(
    ...     plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)
    >>> resp = dc.simulate(plant, exo, design, 2.0, x0=fighter.X0, xi0=fighter.XI0)
    >>> resp.signal("u").shape
    (2, 201)
    """

    def __init__(self, *args: Any, signal_groups: dict[str, list[str]], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.signal_groups = {key: list(names) for key, names in signal_groups.items()}
        """Output names by signal: ``x`` (plant states), ``d``, ``d_hat``, ``u`` (control)."""

    def signal(self, name: str | Sequence[str]) -> NDArray:
        """A signal's row by name (``"theta"``, ``"d_hat[0]"``, a state such as ``"sigma[1]"``),
        shape (T,); a group's rows (``"x"``, ``"d"``, ``"d_hat"``, ``"u"``, ``"z"``, ``"w"``)
        or a list of names, shape (k, T)."""
        if not isinstance(name, str):
            return np.stack([self.signal(item) for item in name])
        if name in self.signal_groups:
            return self.signal(self.signal_groups[name])
        for labels, values in (
            (self.output_labels, self.outputs),
            (self.state_labels, self.states),
        ):
            if name in labels:
                return np.asarray(values)[list(labels).index(name)]
        raise ValueError(
            f"name must be a signal ({', '.join(self.output_labels)}), a closed-loop state or "
            f"a group ({', '.join(self.signal_groups)}); got {name!r}"
        )

    def plot(self, *fmt: str, groups: Sequence[str] | None = None, **kwargs: Any):
        """The grouped figure of :func:`~dobc_control.plot_response` (one panel per group,
        z and w included when present; `groups`, ``units``, ``title``). Given python-control's
        arguments (a format, ``plot_inputs``, ``plot_outputs``, ``overlay_signals``, ``ax``,
        ...), :func:`control.time_response_plot` of
        :func:`~dobc_control.plotting.time_response_view` (u and w as inputs) instead."""
        from .plotting import plot_response, time_response_view

        own = {key: kwargs.pop(key) for key in ("units", "title") if key in kwargs}
        if not fmt and not kwargs:
            return plot_response(self, groups=groups, **own)
        if groups is not None or "units" in own:
            raise ValueError(
                "groups and units are the grouped figure's; python-control's "
                f"arguments ({', '.join(kwargs) or 'a format'}) draw its own plot"
            )
        return ct.time_response_plot(time_response_view(self), *fmt, **own, **kwargs)

    def __repr__(self) -> str:
        counts = ", ".join(f"{key}: {len(names)}" for key, names in self.signal_groups.items())
        t = np.asarray(self.time)
        span = f"[{t[0]:g}, {t[-1]:g}] s" if t.size else "no times"
        return (
            f"<ClosedLoopResponse {self.sysname}: {t.size} times on {span}, signals ({counts}), "
            f"success={self.success}: {self.message}>"
        )

    def _repr_html_(self) -> str:
        rows = "".join(
            f"<tr><td>{html.escape(key)}</td><td>{html.escape(', '.join(names))}</td></tr>"
            for key, names in self.signal_groups.items()
        )
        return (
            f"<p><b>{html.escape(str(self.title))}</b> ({html.escape(str(self.sysname))})</p>"
            f"<p>{html.escape(repr(self))}</p><table>{rows}</table>"
        )
