"""The checks of a plant's realised state delay tau(t) and uncertainty F(t) against (2), (4).

Moved out of :mod:`dobc_control.systems` unchanged; the constructor of
:class:`~dobc_control.UncertainDelaySystem` calls them once.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import finite_number
from .exceptions import RealisationWarning, warn_user

# Number of points, and the horizon, on which a callable tau(t) or F(t) is checked against (2), (4).
_CHECK_POINTS = 2001
_CHECK_HORIZON = 20.0
_TOL = 1e-9


def _sample_times(horizon: float = _CHECK_HORIZON) -> NDArray:
    return np.linspace(0.0, horizon, _CHECK_POINTS)


def _checked_delay(
    tau: float | Callable[[float], float] | None, tau_max: float, tau_rate: float
) -> float | Callable[[float], float]:
    """Validate the true delay against (2) (on a sample of [0, 20] for a callable)."""
    if tau is None:
        return tau_max
    if not callable(tau):
        value = finite_number(tau, "tau")
        if value < 0:
            raise ValueError(f"tau must be >= 0 (a delay; 2); got {value:g}")
        if value > tau_max + _TOL:
            _realisation_warning(f"tau = {value:g} lies outside [0, tau_max] = [0, {tau_max:g}]")
        return value
    times = _sample_times()
    try:
        values = np.array([float(tau(t)) for t in times])
    except Exception as exc:  # a user's function: report what failed, not where
        raise ValueError(
            f"tau(t) must return a number for every t >= 0; it raised {exc!r}"
        ) from exc
    if not np.all(np.isfinite(values)):
        raise ValueError("tau(t) must be finite on [0, 20]")
    if values.min() < -_TOL:
        raise ValueError(
            f"tau(t) must be >= 0 (a delay; 2); on [0, 20] it reaches {values.min():.6g}"
        )
    if values.max() > tau_max + _TOL:
        _realisation_warning(
            f"tau(t) leaves [0, tau_max] = [0, {tau_max:g}] (2): on [0, 20] it ranges over "
            f"[{values.min():.6g}, {values.max():.6g}]"
        )
    rate = np.diff(values) / np.diff(times)
    if rate.max() > tau_rate + 1e-3 * max(1.0, tau_rate):
        _realisation_warning(
            f"the rate of tau(t) exceeds tau_rate = {tau_rate:g} (2): on [0, 20] it reaches "
            f"{rate.max():.6g}"
        )
    return tau


def _realisation_warning(message: str) -> None:
    """A tau or F outside (2), (4): warned of here (no `strict`), as simulate does by default."""
    note = "a design for these bounds is not certified for this realisation"
    warn_user(f"{message}; {note} (simulate(..., strict=True) refuses it)", RealisationWarning)


def _checked_uncertainty(
    F: Callable[[float], ArrayLike] | None, p: int, r: int
) -> Callable[[float], ArrayLike] | None:
    """Validate the realisation F(t) against (4): shape (p, r), spectral norm <= 1."""
    if F is None:
        return None
    if not callable(F):
        raise ValueError(f"F must be a callable F(t) returning a ({p}, {r}) matrix; got {F!r}")
    if p == 0:
        raise ValueError("F needs the uncertainty structure Dunc, E1, E2 of (3)")
    times = _sample_times()
    try:
        values = np.array([np.asarray(F(t), dtype=float) for t in times])
    except Exception as exc:
        raise ValueError(
            f"F(t) must return a ({p}, {r}) matrix for every t; it raised {exc!r}"
        ) from exc
    if values.shape[1:] != (p, r):
        raise ValueError(f"F(t) must return a ({p}, {r}) matrix; got shape {values.shape[1:]}")
    if not np.all(np.isfinite(values)):
        raise ValueError("F(t) must be finite")
    norms = np.linalg.norm(values, ord=2, axis=(1, 2))
    if norms.max() > 1 + 1e-9:
        worst = times[np.argmax(norms)]
        _realisation_warning(
            f"F(t) leaves F(t)' F(t) <= I (4), i.e. spectral norm <= 1: at t = {worst:g} its "
            f"norm is {norms.max():.6g}"
        )
    return F
