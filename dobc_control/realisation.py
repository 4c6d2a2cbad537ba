r"""Checks of the realised delay tau(t) and uncertainty F(t) against (2) and (4) along a run.

The plant's constructor checks a callable tau(t) or F(t) on a sample of [0, 20] only; a profile
that leaves the bounds later (F's norm jumping to 50 at t = 120, a delay whose rate reaches 1
there) would go unnoticed and void the certificate of Theorem 1. :class:`RealisationChecker`
checks the realised values between consecutive times of a run:

.. math::

    \|F(t)\|_2 \le 1 \;(4), \qquad 0 \le \tau(t) \le \tau_M, \qquad
    \frac{\tau(t_{k+1}) - \tau(t_k)}{t_{k+1} - t_k} \le \tau_D \;(2),

each within a tolerance. By the mean value theorem the difference quotient never exceeds the
largest rate on the interval, so a profile that meets (2) is never reported. Its
:meth:`~RealisationChecker.on_step` takes consecutive times, one pair (a stepper's hook after
each accepted step) or arrays of pairs (a whole grid at once, vectorised).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import require_model
from .exceptions import warn_user
from .profiles import profile_at
from .systems import UncertainDelaySystem

__all__ = [
    "RealisationChecker",
    "RealisationError",
    "RealisationViolation",
    "RealisationWarning",
    "check_span",
]

# Points per vectorised evaluation of the profiles: bounds memory on long horizons.
_CHUNK = 65_536


class RealisationWarning(UserWarning):
    """The realised tau(t) or F(t) leaves the bounds (2) or (4) that the design assumed.

    See Also
    --------
    RealisationError : the same with ``simulate(..., strict=True)``.
    RealisationChecker : the check.

    Examples
    --------
    >>> import warnings
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter as f
    >>> exo = f.exosystem()
    >>> design = dc.ControllerObserver.from_gains(f.plant(), exo, f.K_PRINTED, f.L_PRINTED)
    >>> plant = f.plant(tau=lambda t: min(1.0, 0.5 + 0.8 * max(0.0, t - 20.0)))  # rate 0.8
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     resp = dc.simulate(plant, exo, design, 21.0, x0=f.X0, xi0=f.XI0)
    >>> any(issubclass(w.category, dc.RealisationWarning) for w in caught)
    True
    """


class RealisationError(ValueError):
    """The realised tau(t) or F(t) leaves the bounds (2) or (4) (``strict=True``).

    See Also
    --------
    RealisationWarning : the same without ``strict=True``.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter as f
    >>> exo = f.exosystem()
    >>> design = dc.ControllerObserver.from_gains(f.plant(), exo, f.K_PRINTED, f.L_PRINTED)
    >>> plant = f.plant(tau=lambda t: min(1.0, 0.5 + 0.8 * max(0.0, t - 20.0)))  # rate 0.8
    >>> try:
    ...     dc.simulate(plant, exo, design, 21.0, x0=f.X0, xi0=f.XI0, strict=True)
    ... except dc.RealisationError as error:
    ...     print(type(error).__name__)
    RealisationError
    """


@dataclass(frozen=True)
class RealisationViolation:
    """The first violation of one bound: which bound, when, and the offending value."""

    bound: str
    """``"F norm"``, ``"tau range"`` or ``"tau rate"``."""
    t: float
    """Time of the violation (the end of the interval, for the rate)."""
    value: float
    """The norm of F, the delay, or the difference quotient of the delay."""
    message: str


class RealisationChecker:
    r"""Check the plant's realised tau(t) and F(t) against (2) and (4) between consecutive times.

    Parameters
    ----------
    plant : UncertainDelaySystem
        Its ``tau`` (constant or callable), ``F`` (callable or None) and bounds ``tau_max``,
        ``tau_rate``.
    strict : bool
        Raise :class:`RealisationError` at the first violation; otherwise issue one
        :class:`RealisationWarning` for the first violation of each bound.
    tol : float
        Slack allowed on each bound, relative to ``max(1, bound)``.
    batch : int
        How many scalar calls of :meth:`on_step` are queued before they are checked together.

    See Also
    --------
    simulate : runs it over the whole horizon.
    RealisationWarning, RealisationError : how a violation is reported.

    Examples
    --------
    >>> import numpy as np
    >>> import dobc_control as dc
    >>> plant = dc.UncertainDelaySystem([[-1.0]], [[1.0]], tau_max=1.0, tau_rate=0.5,
    ...                                 tau=lambda t: 0.2 if t < 50 else 0.9)
    >>> checker = RealisationChecker(plant)
    >>> checker.on_step(10.0, 10.1)
    >>> checker.on_step(10.1, 10.2)
    >>> checker.violations
    {}
    """

    def __init__(
        self,
        plant: UncertainDelaySystem,
        *,
        strict: bool = False,
        tol: float = 1e-6,
        batch: int = 64,
    ) -> None:
        require_model(plant, UncertainDelaySystem, "plant")
        if not (np.isfinite(tol) and tol >= 0):
            raise ValueError(f"tol must be a finite number >= 0; got {tol!r}")
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise ValueError(f"batch must be a positive integer; got {batch!r}")
        self.plant = plant
        self.strict = bool(strict)
        self.tol = float(tol)
        self.batch = batch
        self._violations: dict[str, RealisationViolation] = {}
        self._delay_varies = callable(plant.tau)
        self._started = False
        self._pending: list[tuple[float, float]] = []

    @property
    def violations(self) -> dict[str, RealisationViolation]:
        """The first violation of each bound seen so far (pending steps checked first)."""
        self.flush()
        return self._violations

    def flush(self) -> None:
        """Check the steps that scalar calls of :meth:`on_step` have queued (call it once the
        run is over, so that the last steps are checked)."""
        if self._pending:
            old, new = np.array(self._pending).T
            self._pending.clear()
            self._check(old, new)

    def __repr__(self) -> str:
        found = ", ".join(f"{v.bound} at t = {v.t:.6g}" for v in self.violations.values())
        return (
            f"<RealisationChecker {self.plant.name}: strict={self.strict}, tol={self.tol:g}, "
            f"violations: {found or 'none'}>"
        )

    @property
    def needed(self) -> bool:
        """Whether there is anything to check (a callable delay or an uncertainty)."""
        return self._delay_varies or self.plant.F is not None

    def on_step(self, t_old: ArrayLike, t_new: ArrayLike) -> None:
        """Check the interval(s) [t_old, t_new]: F and tau at t_new, the delay's rate across.

        Equal-length arrays are checked at once. Scalars (a stepper's hook after each accepted
        step) are queued and checked `batch` at a time, vectorised, since one numpy check per
        step would cost more than the step; :meth:`flush` (and reading :attr:`violations`)
        checks the rest. A violation keeps the time of its own interval either way. The values
        at ``t_old`` are taken to have been checked as the previous interval's end, except at
        the first interval, where they are checked too.
        """
        if self.batch > 1 and np.ndim(t_old) == 0 and np.ndim(t_new) == 0:
            self._pending.append((float(t_old), float(t_new)))
            if len(self._pending) >= self.batch:
                self.flush()
            return
        self.flush()
        old = np.atleast_1d(np.asarray(t_old, dtype=float))
        new = np.atleast_1d(np.asarray(t_new, dtype=float))
        if old.shape != new.shape or old.ndim != 1:
            raise ValueError(
                f"t_old and t_new must be two times or two arrays of one length; got shapes "
                f"{old.shape} and {new.shape}"
            )
        self._check(old, new)

    def _check(self, old: NDArray, new: NDArray) -> None:
        if not self.needed or new.size == 0:
            return
        plant = self.plant
        # Values are checked at the interval ends, and at the very first start.
        ends = new if self._started else np.concatenate([old[:1], new])
        first = 0 if self._started else 1
        self._started = True
        if plant.F is not None:
            self._check_norms(ends, profile_at(plant.F, ends))
        if self._delay_varies:
            tau_ends = _delay_at(plant.tau, ends)
            tau_old = _delay_at(plant.tau, old)
            self._check_range(ends, tau_ends)
            self._check_rate(old, new, tau_old, tau_ends[first:])

    def _check_norms(self, times: NDArray, F: NDArray) -> None:
        # The Frobenius norm bounds the spectral norm from above and costs a few flops, so the
        # singular values are computed only where it exceeds the bound.
        norms = np.sqrt(np.einsum("...ij,...ij->...", F, F))
        exact = ~(norms <= 1.0 + self.tol)
        if np.any(exact):
            norms[exact] = np.linalg.norm(F[exact], ord=2, axis=(-2, -1))
        k = _first(~(norms <= 1.0 + self.tol))
        if k is not None:
            self._report(
                "F norm",
                times[k],
                norms[k],
                f"F(t) leaves F(t)' F(t) <= I (4): at t = {times[k]:.6g} its spectral norm is "
                f"{norms[k]:.6g} > 1",
            )

    def _check_range(self, times: NDArray, tau: NDArray) -> None:
        tau_max = self.plant.tau_max
        slack = self.tol * max(1.0, tau_max)
        k = _first(~((tau >= -slack) & (tau <= tau_max + slack)))
        if k is not None:
            self._report(
                "tau range",
                times[k],
                tau[k],
                f"tau(t) leaves [0, tau_max] = [0, {tau_max:g}] (2): at t = {times[k]:.6g} it is "
                f"{tau[k]:.6g}",
            )

    def _check_rate(self, old: NDArray, new: NDArray, tau_old: NDArray, tau_new: NDArray) -> None:
        step = new - old
        tau_rate = self.plant.tau_rate
        # On the difference, not the quotient: over a very short interval the rounding of the
        # two values (a few ulps of tau) would dominate the quotient.
        excess = (tau_new - tau_old) - tau_rate * step
        rounding = 8 * np.finfo(float).eps * np.maximum(1.0, np.abs(tau_new))
        k = _first((step > 0) & (excess > self.tol * max(1.0, tau_rate) * step + rounding))
        if k is not None:
            rate = (tau_new - tau_old) / np.where(step > 0, step, 1.0)
            self._report(
                "tau rate",
                new[k],
                rate[k],
                f"the rate of tau(t) exceeds tau_rate = {tau_rate:g} (2): between t = "
                f"{old[k]:.6g} and t = {new[k]:.6g} it is {rate[k]:.6g}",
            )

    def _report(self, bound: str, t: float, value: float, message: str) -> None:
        if bound in self._violations:
            return
        text = f"{message}; the design's certificate does not cover this run"
        self._violations[bound] = RealisationViolation(bound, float(t), float(value), text)
        if self.strict:
            raise RealisationError(text)
        warn_user(text, RealisationWarning)


def _first(bad: NDArray) -> int | None:
    """The index of the first True of `bad`, or None."""
    return int(np.argmax(bad)) if np.any(bad) else None


def check_span(
    checker: RealisationChecker,
    t_end: float,
    spacing: float,
    extra_times: ArrayLike | None = None,
) -> None:
    """Drive `checker` over [0, t_end] on a uniform grid of at most `spacing`, merged with the
    sorted `extra_times` in it (an output grid), in vectorised chunks of bounded memory."""
    intervals = max(1, int(np.ceil(t_end / spacing)))
    extra = np.empty(0) if extra_times is None else np.asarray(extra_times, dtype=float)
    for start in range(0, intervals, _CHUNK):
        stop = min(start + _CHUNK, intervals)
        piece = t_end * np.arange(start, stop + 1) / intervals
        lo, hi = np.searchsorted(extra, [piece[0], piece[-1]], side="left")
        piece = np.union1d(piece, extra[lo:hi])
        checker.on_step(piece[:-1], piece[1:])


def _delay_at(tau: Callable | float, times: NDArray) -> NDArray:
    """tau(t) at each of `times`: ``at_times`` where offered, else one array call if it agrees
    with scalar calls, else one call per time."""
    if getattr(tau, "at_times", None) is None:
        values = _array_call(tau, times)
        if values is not None:
            return values
    return profile_at(tau, times)


def _array_call(profile: Callable, times: NDArray) -> NDArray | None:
    """``profile(times)`` when it maps arrays elementwise (a numpy expression), else None."""
    if times.size < 2:
        return None
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            values = np.asarray(profile(times), dtype=float)
    except Exception:  # not written for arrays: fall back to scalar calls
        return None
    if values.shape != times.shape:
        return None
    ends = np.array([float(profile(times[0])), float(profile(times[-1]))])
    same = np.allclose(values[[0, -1]], ends, rtol=1e-12, atol=1e-12, equal_nan=True)
    return values if same else None
