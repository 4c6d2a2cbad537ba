r"""Discs that contain every characteristic root right of a vertical line.

:func:`~dobc_control.analysis.rightmost_roots` must resolve, with its Chebyshev collocation on
:math:`[-\tau, 0]`, every root :math:`s` of :math:`\det(sI - A - A_d e^{-s\tau}) = 0` with
:math:`\operatorname{Re} s \ge c`; the collocation degree follows from the radius of a disc that
holds them all.  Two bounds are kept here:

* :class:`ResolventRegion`, the one in use: a root with :math:`s \notin \Lambda(A)` makes
  :math:`e^{s\tau}` an eigenvalue of :math:`(sI - A)^{-1} A_d`, so
  :math:`g(s) = \rho((sI - A)^{-1} A_d)\, e^{-\operatorname{Re}(s)\tau} \ge 1` at every root.
  :math:`\log g` is subharmonic where :math:`sI - A` is invertible (the spectral radius of a
  holomorphic matrix function is log-subharmonic, Vesentini 1968, plus a harmonic term), and
  :math:`g \to 0` at infinity in the half-plane.  By the maximum principle, if :math:`g < 1`
  on the boundary of :math:`D = \{\operatorname{Re} s > c, |s| > \Omega\}` (the line
  :math:`\operatorname{Re} s = c` beyond :math:`\Omega` and the arc :math:`|s| = \Omega`) and no
  eigenvalue of :math:`A` lies in :math:`D`, then :math:`D` holds no root.  The bound sees the
  structure of :math:`A_d` and of the resolvent: for a high-gain loop whose delayed term reaches
  the fast modes only through slow states it is smaller than the norm bounds by orders of
  magnitude.
* :class:`NormRegion`, the earlier rule: the numerical range and the Bauer-Fike theorem with
  :math:`|e^{-s\tau}| \le e^{-c\tau}`, i.e. the unstructured bound
  :math:`\|A_d\| e^{-c\tau}`.  It is kept for the benchmark that compares the two.

Both sample the boundary (a line and an arc for the first); the first halves the threshold
(:data:`_SAFETY`) to absorb the sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

# g must stay below 1 / _SAFETY at the sampled boundary points.
_SAFETY = 2.0
# Geometric spacing of the samples on the line Re s = c, and of the candidate arc radii.
_LINE_RATIO = 1.03
_ARC_RATIO = 1.15
_ARC_POINTS = 64
# Squarings in the Gelfand bound ||M^(2^j)||^(2^-j) of the spectral radius.
_SQUARINGS = 3


def _spectral_radii(A: NDArray, Ad: NDArray, s: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Upper bounds of rho((s_i I - A)^{-1} Ad) for every sample s_i; inf where singular.

    Gelfand's ||M^8||_F^(1/8) >= rho(M): three batched squarings instead of an eigenvalue
    problem per sample, and still close to rho when the delayed term reaches the resolvent
    through several states (where ||M|| alone would be far above rho).
    """
    n = A.shape[0]
    M = s[:, None, None] * np.eye(n) - A
    with np.errstate(all="ignore"):
        try:
            R = np.linalg.solve(M, np.broadcast_to(Ad, M.shape))
        except np.linalg.LinAlgError:
            R = np.stack([_solve_or_inf(Mi, Ad) for Mi in M])
        size = np.linalg.norm(R, axis=(1, 2))
        P = R / np.where(size > 0.0, size, 1.0)[:, None, None]
        for _ in range(_SQUARINGS):
            P = P @ P
        rad = size * np.linalg.norm(P, axis=(1, 2)) ** (1.0 / 2**_SQUARINGS)
    return np.where(np.isfinite(rad), rad, math.inf)


def _solve_or_inf(M: NDArray, Ad: NDArray) -> NDArray:
    try:
        return np.linalg.solve(M, Ad)
    except np.linalg.LinAlgError:
        return np.full(Ad.shape, math.inf, dtype=complex)


@dataclass(frozen=True)
class ResolventRegion:
    """Radius of the disc holding every root with ``Re s >= c``, from the resolvent of A."""

    A: NDArray
    Ad: NDArray
    tau: float
    eig_a: NDArray[np.complex128]
    norm_a: float
    norm_ad: float

    @classmethod
    def of(cls, A: NDArray, Ad: NDArray, tau: float) -> ResolventRegion:
        return cls(
            A=A,
            Ad=Ad,
            tau=tau,
            eig_a=sla.eigvals(A),
            norm_a=float(np.linalg.norm(A, 2)),
            norm_ad=float(np.linalg.norm(Ad, 2)),
        )

    def radius(self, c: float, abscissa: float) -> float:
        """Smallest sampled Omega such that no root with Re s >= c has |s| > Omega."""
        tau = self.tau
        if -c * tau > 700.0:
            return math.inf
        # Beyond R_tail, rho <= ||Ad|| / (|s| - ||A||) makes g < 1 / _SAFETY without sampling.
        r_tail = self.norm_a + _SAFETY * self.norm_ad * math.exp(-c * tau) + 1.0
        limit = 1.0 / _SAFETY
        scale = 1.0 + self.norm_a
        # The line Re s = c (upper half: the system is real), geometric in Im s, plus the
        # imaginary parts of A's eigenvalues where the resolvent peaks.
        n_line = math.ceil(math.log(r_tail / (1e-4 * scale)) / math.log(_LINE_RATIO)) + 1
        omega = np.concatenate(
            [[0.0], np.geomspace(1e-4 * scale, r_tail, n_line), np.abs(self.eig_a.imag)]
        )
        omega.sort()
        g_line = _spectral_radii(self.A, self.Ad, c + 1j * omega) * math.exp(-c * tau)
        bad = np.flatnonzero(g_line >= limit)
        omega_min = 0.0
        if bad.size:
            last = bad[-1]
            if last + 1 >= omega.size:
                return r_tail
            omega_min = math.hypot(c, omega[last + 1])
        # No eigenvalue of A may lie in the domain {Re s > c, |s| > Omega}.
        right = self.eig_a[self.eig_a.real >= c]
        if right.size:
            omega_min = max(omega_min, 1.01 * float(np.max(np.abs(right))))
        omega_min = max(omega_min, 1e-3 * scale)
        if omega_min >= r_tail:
            return r_tail
        n_arc = math.ceil(math.log(r_tail / omega_min) / math.log(_ARC_RATIO)) + 1
        radii = np.geomspace(omega_min, r_tail, n_arc)
        for lo in range(0, radii.size, 4):
            chunk = radii[lo : lo + 4]
            # The arc |s| = Omega, Re s >= c, upper half, from the positive real axis on.
            phi_max = np.where(chunk <= -c, math.pi, np.arccos(np.clip(c / chunk, -1.0, 1.0)))
            frac = np.linspace(0.0, 1.0, _ARC_POINTS)
            s = chunk[:, None] * np.exp(1j * phi_max[:, None] * frac[None, :])
            g = _spectral_radii(self.A, self.Ad, s.ravel()) * np.exp(-s.real.ravel() * tau)
            ok = np.all(g.reshape(s.shape) < limit, axis=1)
            if np.any(ok):
                return float(chunk[np.argmax(ok)])
        return r_tail


@dataclass(frozen=True)
class NormRegion:
    """The earlier, unstructured bound: numerical range and Bauer-Fike with ||Ad|| e^{-c tau}."""

    tau: float
    skew: float  # ||(A - A^T) / 2||
    norm_ad: float  # ||Ad||
    eig_a: NDArray[np.complex128]  # eigenvalues of A
    kappa: float  # condition number of the eigenvector matrix of A (inf if defective)

    @classmethod
    def of(cls, A: NDArray, Ad: NDArray, tau: float) -> NormRegion:
        lam, V = sla.eig(A)
        with np.errstate(all="ignore"):
            kappa = float(np.linalg.cond(V)) if np.all(np.isfinite(V)) else math.inf
        if not math.isfinite(kappa) or kappa > 1e12:
            kappa = math.inf
        return cls(
            tau=tau,
            skew=float(np.linalg.norm(0.5 * (A - A.T), 2)),
            norm_ad=float(np.linalg.norm(Ad, 2)),
            eig_a=lam,
            kappa=kappa,
        )

    def radius(self, c: float, abscissa: float) -> float:
        """Radius of a disc around 0 containing every root with c <= Re s <= abscissa.

        Such a root is an eigenvalue of A + z Ad with |z| = |e^{-s tau}| <= e^{-c tau}: by the
        numerical range |Im s| <= ||(A - A^T)/2|| + e^{-c tau} ||Ad||, and by Bauer-Fike s lies
        within rho = kappa(V) e^{-c tau} ||Ad|| of an eigenvalue of A with Re lambda + rho >= c.
        """
        growth = math.exp(min(-c * self.tau, 700.0)) * self.norm_ad
        real_bound = max(abs(c), abs(abscissa))
        bound = math.hypot(real_bound, self.skew + growth)
        if math.isfinite(self.kappa):
            rho = self.kappa * growth
            near = self.eig_a[self.eig_a.real + rho >= c]
            bf = float(np.max(np.abs(near))) + rho if near.size else 0.0
            bound = min(bound, max(bf, real_bound))
        return bound
