"""Delay profiles tau(t) and uncertainty realisations F(t) as small picklable objects.

A closed set of forms with parameters, shared by the spec files of the command line (which must
never evaluate text as code), the paper's example and the Monte Carlo sampler. Being classes
rather than lambdas, they pickle, so plants that carry them can be sent to process pools.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ConstantUncertainty",
    "DiagonalSinusoidUncertainty",
    "PiecewiseConstantUncertainty",
    "SinusoidalDelay",
    "SmoothRandomDelay",
    "SmoothRandomUncertainty",
]


@dataclass(frozen=True)
class SinusoidalDelay:
    r"""tau(t) = mean + amplitude sin(omega t + phase).

    It meets (2) with :math:`\tau_M \ge \mathrm{mean} + |\mathrm{amplitude}|` and
    :math:`\tau_D \ge |\mathrm{amplitude}|\,\omega`. The paper's example uses
    mean = amplitude = 0.5, omega = 1.
    """

    mean: float
    amplitude: float = 0.0
    omega: float = 1.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mean", "amplitude", "omega", "phase"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"delay {name} must be finite; got {getattr(self, name)!r}")
        if self.mean - abs(self.amplitude) < 0:
            raise ValueError(
                f"delay mean - |amplitude| must be >= 0 so that tau(t) >= 0; got mean "
                f"{self.mean:g}, amplitude {self.amplitude:g}"
            )

    @property
    def max_rate(self) -> float:
        """The largest rate, ``abs(amplitude) * omega``."""
        return abs(self.amplitude * self.omega)

    def __call__(self, t: float) -> float:
        return self.mean + self.amplitude * np.sin(self.omega * t + self.phase)

    def __repr__(self) -> str:
        if self.amplitude == 0:
            return f"{self.mean:g}"
        phase = f" + {self.phase:g}" if self.phase else ""
        return f"{self.mean:g} + {self.amplitude:g} sin({self.omega:g} t{phase})"


@dataclass(frozen=True)
class ConstantUncertainty:
    """F(t) = F, a constant matrix with spectral norm at most 1."""

    F: NDArray

    def __post_init__(self) -> None:
        F = np.array(self.F, dtype=float, ndmin=2)
        if F.ndim != 2 or not np.all(np.isfinite(F)):
            raise ValueError("F must be a finite matrix")
        if np.linalg.norm(F, 2) > 1 + 1e-12:
            raise ValueError(f"F must have spectral norm <= 1 (4); got {np.linalg.norm(F, 2):.6g}")
        object.__setattr__(self, "F", F)

    def __call__(self, t: float) -> NDArray:
        return self.F

    def at_times(self, times: ArrayLike) -> NDArray:
        """F at each of `times`, shape (m, p, r)."""
        return np.broadcast_to(self.F, (np.size(times), *self.F.shape))

    def __repr__(self) -> str:
        return "constant " + np.array2string(self.F, precision=3, separator=", ")


@dataclass(frozen=True)
class DiagonalSinusoidUncertainty:
    r"""F(t) with diagonal entries amplitude_i sin(omega_i t + phase_i), of shape (p, r).

    The paper's F(t) = diag(sin t / 2, cos t / 2, sin t / 2) is amplitudes 0.5, omegas 1 and
    phases (0, pi/2, 0). Its spectral norm is :math:`\max_i |a_i|`, so (4) needs that to be <= 1.
    """

    amplitudes: tuple[float, ...]
    omegas: tuple[float, ...] = ()
    phases: tuple[float, ...] = ()
    shape: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        amplitudes = tuple(float(a) for a in np.atleast_1d(self.amplitudes))
        k = len(amplitudes)
        omegas = (
            tuple(float(w) for w in np.atleast_1d(self.omegas))
            if len(self.omegas)
            else ((1.0,) * k)
        )
        phases = (
            tuple(float(p) for p in np.atleast_1d(self.phases))
            if len(self.phases)
            else ((0.0,) * k)
        )
        if len(omegas) != k or len(phases) != k:
            raise ValueError(
                f"amplitudes, omegas and phases must have the same length; got {k}, "
                f"{len(omegas)}, {len(phases)}"
            )
        if not all(np.isfinite(v) for v in amplitudes + omegas + phases):
            raise ValueError("amplitudes, omegas and phases must be finite")
        if max((abs(a) for a in amplitudes), default=0.0) > 1:
            raise ValueError("amplitudes must be at most 1 in magnitude, since ||F(t)|| <= 1 (4)")
        shape = (k, k) if self.shape is None else tuple(int(s) for s in self.shape)
        if len(shape) != 2 or min(shape) != k:
            raise ValueError(f"shape must be (p, r) with min(p, r) = {k}; got {self.shape!r}")
        object.__setattr__(self, "amplitudes", amplitudes)
        object.__setattr__(self, "omegas", omegas)
        object.__setattr__(self, "phases", phases)
        object.__setattr__(self, "shape", shape)
        # Arrays kept beside the tuples: F(t) is called at every stage of the stepper.
        object.__setattr__(
            self,
            "_arrays",
            (np.array(amplitudes), np.array(omegas), np.array(phases), np.arange(k)),
        )
        object.__setattr__(self, "_flat_diagonal", np.arange(k) * (shape[1] + 1))

    def __call__(self, t: float) -> NDArray:
        amplitudes, omegas, phases, diagonal = self._arrays
        F = np.zeros(self.shape)
        F[diagonal, diagonal] = amplitudes * np.sin(omegas * t + phases)
        return F

    def at_times(self, times: ArrayLike) -> NDArray:
        """F at each of `times`, shape (m, p, r), in one vectorised evaluation."""
        amplitudes, omegas, phases, _ = self._arrays
        times = np.asarray(times, dtype=float).reshape(-1, 1)
        F = np.zeros((times.shape[0], self.shape[0] * self.shape[1]))
        F[:, self._flat_diagonal] = amplitudes * np.sin(omegas * times + phases)
        return F.reshape(-1, *self.shape)

    def __repr__(self) -> str:
        terms = [
            f"{a:g} sin({w:g} t + {p:.3g})"
            for a, w, p in zip(self.amplitudes, self.omegas, self.phases, strict=True)
        ]
        return "diag(" + ", ".join(terms) + ")"


def _unit_spectral(matrix: NDArray) -> NDArray:
    norm = np.linalg.norm(matrix, 2)
    return matrix / norm if norm > 0 else matrix


@dataclass(frozen=True)
class SmoothRandomUncertainty:
    """A smooth random F(t): a sum of random matrix sinusoids, scaled so that ||F(t)|| <= 1.

    F(t) = sum_k (C_k cos(w_k t) + S_k sin(w_k t)) / bound, where bound = sum_k
    (||C_k|| + ||S_k||) >= max_t ||sum ...||, so (4) holds for every t by the triangle
    inequality. Drawn from `seed`, so it is the same on every machine.
    """

    shape: tuple[int, int]
    seed: int
    n_terms: int = 3
    max_omega: float = 2.0
    coefficients: NDArray = field(init=False, repr=False, compare=False)
    omegas: NDArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        p, r = self.shape
        C = rng.normal(size=(self.n_terms, 2, p, r))
        bound = sum(np.linalg.norm(C[k, j], 2) for k in range(self.n_terms) for j in range(2))
        object.__setattr__(self, "coefficients", C / bound if bound > 0 else C)
        object.__setattr__(self, "omegas", rng.uniform(0.1, self.max_omega, size=self.n_terms))

    def __call__(self, t: float) -> NDArray:
        c, s = np.cos(self.omegas * t), np.sin(self.omegas * t)
        return np.tensordot(c, self.coefficients[:, 0], 1) + np.tensordot(
            s, self.coefficients[:, 1], 1
        )

    def at_times(self, times: ArrayLike) -> NDArray:
        """F at each of `times`, shape (m, p, r), in one vectorised evaluation."""
        phase = np.outer(np.asarray(times, dtype=float).ravel(), self.omegas)
        return np.tensordot(np.cos(phase), self.coefficients[:, 0], 1) + np.tensordot(
            np.sin(phase), self.coefficients[:, 1], 1
        )


@dataclass(frozen=True)
class PiecewiseConstantUncertainty:
    """An extreme F(t): matrices with all singular values 1, switched every `dwell` seconds.

    The values are random U V' (from the SVD of a Gaussian matrix drawn from `seed`), held on
    [k dwell, (k + 1) dwell); they sit on the boundary of (4). The switching grid is the same for
    every seed, so that traces stepped together share their few jump times.
    """

    shape: tuple[int, int]
    seed: int
    horizon: float = 20.0
    dwell: float = 2.0
    switches: NDArray = field(init=False, repr=False, compare=False)
    values: NDArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dwell) and self.dwell > 0):
            raise ValueError(f"dwell must be a positive time; got {self.dwell!r}")
        rng = np.random.default_rng(self.seed)
        switches = self.dwell * np.arange(1, max(1, int(np.ceil(self.horizon / self.dwell))))
        p, r = self.shape
        values = []
        for _ in range(switches.size + 1):
            u, _, vt = np.linalg.svd(rng.normal(size=(p, r)), full_matrices=False)
            values.append(u @ vt)
        object.__setattr__(self, "switches", switches)
        object.__setattr__(self, "values", np.array(values))

    def __call__(self, t: float) -> NDArray:
        return self.values[np.searchsorted(self.switches, t, side="right")]

    def at_times(self, times: ArrayLike) -> NDArray:
        """F at each of `times`, shape (m, p, r)."""
        times = np.asarray(times, dtype=float).ravel()
        return self.values[np.searchsorted(self.switches, times, side="right")]


@dataclass(frozen=True)
class SmoothRandomDelay:
    """A smooth random delay in [0, tau_max] with rate at most tau_rate (2).

    tau(t) = c + a sin(w t + phase), with the centre, amplitude and frequency drawn from `seed`
    inside the bounds: c - a >= 0, c + a <= tau_max and a w <= tau_rate.
    """

    tau_max: float
    tau_rate: float
    seed: int
    profile: SinusoidalDelay = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        amplitude = rng.uniform(0.0, 0.5) * self.tau_max
        centre = rng.uniform(amplitude, self.tau_max - amplitude)
        omega = self.tau_rate / amplitude * rng.uniform(0.2, 1.0) if amplitude > 0 else 0.0
        object.__setattr__(
            self, "profile", SinusoidalDelay(centre, amplitude, omega, rng.uniform(0, 2 * np.pi))
        )

    def __call__(self, t: float) -> float:
        return self.profile(t)

    def __repr__(self) -> str:
        return repr(self.profile)


def diagonal_from_sequences(
    amplitudes: Sequence[float],
    omegas: Sequence[float] | None = None,
    phases: Sequence[float] | None = None,
    shape: ArrayLike | None = None,
) -> DiagonalSinusoidUncertainty:
    """Build a :class:`DiagonalSinusoidUncertainty` from lists (as read from a spec file)."""
    return DiagonalSinusoidUncertainty(
        tuple(amplitudes),
        tuple(omegas or ()),
        tuple(phases or ()),
        None if shape is None else tuple(np.asarray(shape, dtype=int)),
    )
