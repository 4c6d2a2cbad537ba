r"""The input delay (dead time) of a plant: its bounds, its realisation, and the dead-time plants.

The plant of :class:`~dobc_control.UncertainDelaySystem` may have, besides its state delay, a
delay on its input,

.. math::

    \dot x = (A + \Delta A) x + (A_d + \Delta A_d) x(t - \tau(t)) + B u(t - h(t)) + B d(t),
    \qquad 0 \le h(t) \le h_M, \quad \dot h(t) \le \mu_u < 1,

(the theory page's (I1)); the disturbance acts at the plant, where it physically enters, so it
is not delayed. This module validates ``input_delay`` (h, a constant or a function of time),
``input_delay_max`` (h_M) and ``input_delay_rate`` (mu_u) once, for the constructor, and builds
the plants a process engineer reaches for: first and second order plus dead time
(:func:`first_order_dead_time`, :func:`second_order_dead_time`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import control as ct
import numpy as np

from ._validation import finite_number, positive_number
from .exceptions import RealisationWarning, warn_user

__all__ = ["checked_input_delay", "first_order_dead_time", "second_order_dead_time"]

Delay = float | Callable[[float], float]

_POINTS = 2001
_HORIZON = 20.0
_SLACK = 1e-9


def checked_input_delay(
    input_delay: Delay | None, input_delay_max: float | None, input_delay_rate: float
) -> tuple[Delay, float, float]:
    """(h, h_M, mu_u) validated: h a constant or callable, h_M >= h, 0 <= mu_u < 1.

    No input delay (both None) is h = h_M = 0. A constant h without h_M gives h_M = h; an h_M
    without h gives the constant h = h_M (as ``tau`` defaults to ``tau_max``). A callable h
    needs h_M and is checked on a sample of [0, 20]: a negative value is a ValueError, one above
    h_M or a rate above mu_u a :class:`~dobc_control.RealisationWarning` (the policy of
    ``tau``).

    Raises
    ------
    ValueError
        A negative, NaN or infinite `input_delay` or `input_delay_max`, a constant
        `input_delay` above `input_delay_max`, an `input_delay_rate` outside [0, 1).
    """
    rate = finite_number(input_delay_rate, "input_delay_rate")
    if not 0 <= rate < 1:
        raise ValueError(
            "input_delay_rate must satisfy 0 <= input_delay_rate < 1 (a delay h(t) with h' >= 1 "
            f"would apply inputs out of order, t - h(t) not increasing); got {rate:g}"
        )
    bound = None
    if input_delay_max is not None:
        bound = finite_number(input_delay_max, "input_delay_max")
        if bound < 0:
            raise ValueError(f"input_delay_max must be >= 0 (a delay bound); got {bound:g}")
    if input_delay is None:
        return (0.0 if bound is None else bound), (0.0 if bound is None else bound), rate
    if callable(input_delay):
        if bound is None:
            raise ValueError(
                "input_delay: a time-varying input delay h(t) needs input_delay_max, the bound "
                "h_M >= h(t) a certificate covers"
            )
        return _checked_profile(input_delay, bound, rate), bound, rate
    value = finite_number(input_delay, "input_delay")
    if value < 0:
        raise ValueError(f"input_delay must be >= 0 (a dead time in seconds); got {value:g}")
    if bound is None:
        bound = value
    if value > bound + _SLACK:
        raise ValueError(
            f"input_delay_max = {bound:g} lies below the realised input_delay = {value:g}: the "
            "bound must cover the delay (give input_delay_max >= input_delay)"
        )
    return value, bound, rate


def _checked_profile(profile: Callable[[float], float], bound: float, rate: float) -> Delay:
    times = np.linspace(0.0, _HORIZON, _POINTS)
    try:
        values = np.array([float(profile(t)) for t in times])
    except Exception as exc:  # a user's function: report what failed
        raise ValueError(
            f"input_delay(t) must return a number for every t >= 0; it raised {exc!r}"
        ) from exc
    if not np.all(np.isfinite(values)) or values.min() < -_SLACK:
        raise ValueError(
            "input_delay(t) must be finite and >= 0 on [0, 20]; it ranges over "
            f"[{np.nanmin(values):.6g}, {np.nanmax(values):.6g}]"
        )
    note = "a design for these bounds is not certified for this realisation"
    if values.max() > bound + _SLACK:
        warn_user(
            f"input_delay(t) leaves [0, input_delay_max] = [0, {bound:g}]: on [0, 20] it "
            f"reaches {values.max():.6g}; {note}",
            RealisationWarning,
        )
    slope = np.diff(values) / np.diff(times)
    if slope.max() > rate + 1e-3 * max(1.0, rate):
        warn_user(
            f"the rate of input_delay(t) exceeds input_delay_rate = {rate:g}: on [0, 20] it "
            f"reaches {slope.max():.6g}; {note}",
            RealisationWarning,
        )
    return profile


def transfer_function_state(sys: ct.TransferFunction) -> ct.StateSpace:
    """A transfer function's realisation by :func:`control.ss`; of order one, with C = 1.

    Refuses, naming `sys`, an improper transfer function (more zeros than poles: no state
    space realisation) and one with finite zeros: its realisation measures a combination of
    states, not the state, and a zero on the imaginary axis, at an exosystem frequency, would
    block the compensation of a disturbance there. A first-order b / (s + a) is scaled so that
    its state is its output (then C = 1, the state measured).
    """
    for k, (row_num, row_den) in enumerate(zip(sys.num, sys.den, strict=True)):
        for j, (num, den) in enumerate(zip(row_num, row_den, strict=True)):
            num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
            den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
            where = f"sys (output {k}, input {j})" if sys.ninputs * sys.noutputs > 1 else "sys"
            if num.size > den.size:
                raise ValueError(
                    f"{where} is improper (numerator of degree {num.size - 1} above the "
                    f"denominator's {den.size - 1}): it has no state-space realisation"
                )
            zeros = np.roots(num) if num.size > 1 else np.array([])
            if zeros.size:
                axis = [z for z in zeros if abs(z.real) <= 1e-9 * max(1.0, abs(z))]
                blocked = (
                    f"; the zeros {_fmt(axis)} lie on the imaginary axis: a disturbance at "
                    "those frequencies (an exosystem mode there) cannot be compensated"
                    if axis
                    else ""
                )
                raise ValueError(
                    f"{where} has zeros at {_fmt(zeros)}{blocked}: a transfer function with "
                    "zeros is not a full-state model; give a StateSpace with every state "
                    "measured (C = I)"
                )
    realised = ct.ss(sys)
    if realised.nstates == 1 and realised.noutputs == 1 and realised.C[0, 0] != 0:
        scale = realised.C[0, 0]
        names = {"inputs": realised.input_labels, "outputs": realised.output_labels}
        realised = ct.ss(
            realised.A, realised.B * scale, [[1.0]], realised.D, name=sys.name, **names
        )
    return realised


def _fmt(values: Any) -> str:
    return "[" + ", ".join(f"{complex(v):.6g}".strip("()") for v in values) + "]"


def first_order_dead_time(gain: float, time_constant: float, dead_time: float, **plant: Any) -> Any:
    r"""The first-order-plus-dead-time plant :math:`G(s) = k e^{-L s} / (T s + 1)`.

    Its state is the output y (measured), :math:`\dot y = (-y + k u(t - L)) / T`.

    Parameters
    ----------
    gain, time_constant, dead_time : float
        k (nonzero), T > 0 and L >= 0, the input delay (``input_delay``).
    **plant
        Any keyword of :class:`~dobc_control.UncertainDelaySystem` (``input_delay_max``,
        ``input_delay_rate``, ``Dunc``, ``E1``, ``name``, ...).

    See Also
    --------
    second_order_dead_time : the second-order plant.
    UncertainDelaySystem.from_system : any transfer function, with a dead time.

    Examples
    --------
    >>> import dobc_control as dc
    >>> plant = dc.first_order_dead_time(2.0, 5.0, 2.0)
    >>> plant.A.item(), plant.B.item(), plant.input_delay, plant.input_delay_max
    (-0.2, 0.4, 2.0, 2.0)
    """
    from .systems import UncertainDelaySystem

    k = finite_number(gain, "gain")
    if k == 0:
        raise ValueError("gain must be nonzero (a zero gain leaves the input no effect)")
    T = positive_number(time_constant, "time_constant")
    plant.setdefault("states", ["y"])
    return UncertainDelaySystem([[-1.0 / T]], [[k / T]], input_delay=dead_time, **plant)


def second_order_dead_time(
    gain: float, time_constants: tuple[float, float], dead_time: float, **plant: Any
) -> Any:
    r"""The second-order-plus-dead-time plant :math:`k e^{-L s} / ((T_1 s + 1)(T_2 s + 1))`.

    Its states are the output and its derivative (both measured), the companion form
    :math:`\ddot y = (-y - (T_1 + T_2) \dot y + k u(t - L)) / (T_1 T_2)`.

    Parameters
    ----------
    gain : float
        k, nonzero.
    time_constants : (float, float)
        T1, T2 > 0.
    dead_time : float
        L >= 0, the input delay.
    **plant
        Any keyword of :class:`~dobc_control.UncertainDelaySystem`.

    See Also
    --------
    first_order_dead_time : the first-order plant.
    UncertainDelaySystem.from_system : any transfer function, with a dead time.

    Examples
    --------
    >>> import dobc_control as dc
    >>> plant = dc.second_order_dead_time(1.0, (2.0, 0.5), 1.5)
    >>> plant.A.tolist(), plant.input_delay
    ([[0.0, 1.0], [-1.0, -2.5]], 1.5)
    """
    from .systems import UncertainDelaySystem

    k = finite_number(gain, "gain")
    if k == 0:
        raise ValueError("gain must be nonzero (a zero gain leaves the input no effect)")
    try:
        T1, T2 = (positive_number(T, "time_constants") for T in time_constants)
    except TypeError as exc:
        raise ValueError(
            f"time_constants must be two positive numbers; got {time_constants!r}"
        ) from exc
    product = T1 * T2
    A = [[0.0, 1.0], [-1.0 / product, -(T1 + T2) / product]]
    plant.setdefault("states", ["y", "dy/dt"])
    return UncertainDelaySystem(A, [[0.0], [k / product]], input_delay=dead_time, **plant)


def describe_input_delay(h: Delay, bound: float, rate: float) -> list[str]:
    """The lines of a display on the input delay's bounds and realisation (none without)."""
    if bound == 0 and not callable(h):
        return []
    shown = getattr(h, "__name__", repr(h)) if callable(h) else f"{h:g}"
    return [
        f"Input delay: 0 <= h(t) <= input_delay_max = {bound:g}, dh/dt <= input_delay_rate = "
        f"{rate:g}; h(t) = {shown}"
    ]


def is_constant(h: Delay) -> bool:
    """True for a constant input delay."""
    return not callable(h) and math.isfinite(h)
