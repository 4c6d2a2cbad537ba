r"""An independent check of the composite DOBC + H-infinity LMIs (H7) and (H9), with numpy only
(never PICOS).

The second transcription of (H7) and (H9) (:mod:`.hinf` is the first, for the solver). It builds
the matrix of (14) with :func:`~.certificate.lmi14_matrix` (or of (S11) with
:func:`~.delay_dependent_dobc_check.delay_dependent_matrix`, both numpy-only), borders it with the
columns G = [G_w, G_z] of (H6), and recomputes the certified gamma from the certificate alone:
with the inner matrix M14 < 0, the bordered matrix at the scale s is negative definite exactly
when

.. math:: \gamma > \gamma_\star = \lambda_{\max}\big(G_s^T (-M_{14})^{-1} G_s\big),
          \qquad G_s = [G_w / \sqrt{s},\; \sqrt{s}\, G_z]    \quad (H8)

(the Schur complement of the two gamma blocks), so the certificate proves
``||z||_2 <= gamma_star ||w||_2`` and gamma_star is what a design reports.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..performance import HinfPerformance
from .certificate import check_certificate, lmi14_matrix
from .data import Theorem1Data
from .delay_dependent_dobc_check import (
    check_delay_dependent_certificate,
    delay_dependent_matrix,
)

__all__ = [
    "HinfReport",
    "certified_gamma",
    "check_hinf_certificate",
    "check_hinf_dd_certificate",
    "hinf_columns",
    "hinf_matrix",
]


@dataclass(frozen=True)
class HinfReport:
    """Verdict on a certificate of (H7) or (H9), recomputed with numpy.

    Attributes
    ----------
    feasible : bool
        The bordered matrix is negative definite at `gamma` and the inner LMI's own conditions
        hold (positivity of X, P1_bar, P2, or of the functional (S5); a gain bound).
    gamma : float
        The gamma at which the bordered matrix was evaluated (the solver's, or the user's).
    scale : float
        The scale s of (H5) at which it was evaluated.
    certified_gamma : float
        gamma_star of (H8): the smallest gamma for which the bordered LMI holds at this
        certificate (``inf`` when the inner matrix is not negative definite). The certificate
        proves ``||z||_2 <= certified_gamma * ||w||_2``.
    max_eig : float
        Largest eigenvalue of the bordered matrix at `gamma`.
    violated_blocks : list of str
        What fails.
    base : CertificateReport or DelayDependentReport
        The check of the inner LMI alone, (14) or (S11) (the loop's stability for w = 0).
    K, L : ndarray or None
        K = Y X^-1 and L = P2^-1 H.
    """

    feasible: bool
    gamma: float
    scale: float
    certified_gamma: float
    max_eig: float
    violated_blocks: list[str]
    base: Any = field(repr=False)
    matrix: NDArray = field(repr=False)
    K: NDArray | None = field(default=None, repr=False)
    L: NDArray | None = field(default=None, repr=False)

    @property
    def positive(self) -> dict[str, float]:
        """Smallest eigenvalues of the matrices the inner LMI requires positive definite."""
        return dict(self.base.positive)

    def __str__(self) -> str:
        verdict = "satisfies" if self.feasible else "violates"
        lines = [
            f"Certificate {verdict} the composite LMI at gamma = {self.gamma:.6g}: largest "
            f"eigenvalue {self.max_eig:+.6g}; certified gamma (H8) = {self.certified_gamma:.6g}"
        ]
        lines += [f"  min eig {k}: {v:+.6g}" for k, v in self.positive.items()]
        if self.violated_blocks:
            lines.append("  violated: " + ", ".join(self.violated_blocks))
        return "\n".join(lines)


def hinf_columns(
    data: Theorem1Data,
    performance: HinfPerformance,
    certificate: Mapping[str, ArrayLike],
    rows: int,
    xdot: slice | None = None,
) -> tuple[NDArray, NDArray]:
    """The border columns G_w, G_z of (H6), each with `rows` rows (those of the inner matrix).

    Only the x rows (first n) and the e rows (next q) are non-zero, and for (H9) also the rows
    `xdot` of the Schur complement of xdot in (S11)::

        G_w = [Bw; P2 Bxi + H Bw; 0; (Bw on xdot)],
        G_z = [X Cz' + Y' Dz'; V' Dz'; 0].
    """
    n, _, q, _, _ = data.sizes
    X, Y, P2, H = (np.asarray(certificate[k], dtype=float) for k in ("X", "Y", "P2", "H"))
    Bw, Cz, Dz, Bxi = performance.Bw, performance.Cz, performance.Dz, performance.Bxi
    Gw = np.zeros((rows, performance.nw))
    Gz = np.zeros((rows, performance.nz))
    Gw[:n] = Bw
    Gw[n : n + q] = P2 @ Bxi + H @ Bw
    if xdot is not None:
        Gw[xdot] = Bw
    Gz[:n] = X @ Cz.T + Y.T @ Dz.T
    Gz[n : n + q] = data.V.T @ Dz.T
    return Gw, Gz


def bordered(M: NDArray, Gw: NDArray, Gz: NDArray, gamma: float, scale: float) -> NDArray:
    """The inner matrix M bordered by G_w, G_z against -s gamma I and -(gamma / s) I, (H7)."""
    nw, nz = Gw.shape[1], Gz.shape[1]
    return np.block(
        [
            [M, Gw, Gz],
            [Gw.T, -scale * gamma * np.eye(nw), np.zeros((nw, nz))],
            [Gz.T, np.zeros((nz, nw)), -(gamma / scale) * np.eye(nz)],
        ]
    )


def hinf_matrix(
    data: Theorem1Data,
    alpha: tuple[float, float, float, float],
    performance: HinfPerformance,
    certificate: Mapping[str, ArrayLike],
    gamma: float,
    scale: float = 1.0,
    **lmi14_options: Any,
) -> NDArray:
    """The symmetric matrix of (H7) at the given unknowns, gamma and scale s.

    Parameters
    ----------
    data : Theorem1Data
    alpha : tuple of 4 floats
    performance : HinfPerformance
        Checked against the models (:meth:`HinfPerformance.for_models`).
    certificate : mapping
        The unknowns of Theorem 1 (X, P1_bar, P2, H, Y, Q1_bar..Q4_bar).
    gamma : float
    scale : float
        s > 0 of (H5), the weight of the H-infinity term against the functional.
    **lmi14_options
        Passed to :func:`~.certificate.lmi14_matrix`.
    """
    M14, _ = lmi14_matrix(data, alpha, certificate, **lmi14_options)
    Gw, Gz = hinf_columns(data, performance, certificate, M14.shape[0])
    return bordered(M14, Gw, Gz, gamma, scale)


def certified_gamma(M14: NDArray, G: NDArray) -> float:
    """gamma_star of (H8), lambda_max(G' (-M14)^-1 G); ``inf`` unless M14 < 0."""
    try:
        factor = np.linalg.cholesky(-M14)
    except np.linalg.LinAlgError:
        return math.inf
    scaled = np.linalg.solve(factor, G)
    return float(np.linalg.norm(scaled, 2) ** 2) if scaled.size else 0.0


def check_hinf_certificate(
    data: Theorem1Data,
    alpha: tuple[float, float, float, float],
    performance: HinfPerformance,
    certificate: Mapping[str, ArrayLike],
    gamma: float,
    scale: float = 1.0,
    **lmi14_options: Any,
) -> HinfReport:
    """Check (H7) at `certificate`, `gamma` and `scale`, and recompute the certified gamma (H8).

    Parameters
    ----------
    data, alpha, performance, certificate, gamma, scale, **lmi14_options
        As for :func:`hinf_matrix`; `lmi14_options` also reach
        :func:`~.certificate.check_certificate`.

    Returns
    -------
    HinfReport
    """
    base = check_certificate(data, alpha, certificate, **lmi14_options)
    Gw, Gz = hinf_columns(data, performance, certificate, base.matrix.shape[0])
    return _report(base, base.matrix, Gw, Gz, gamma, scale, base.violated_blocks)


def check_hinf_dd_certificate(
    data: Theorem1Data,
    scalars: tuple[float, float],
    performance: HinfPerformance,
    certificate: Mapping[str, ArrayLike],
    gamma: float,
    scale: float = 1.0,
    *,
    tau_max: float,
    tau_rate: float | None,
    decay_rate: float = 0.0,
    gain_bound: float | None = None,
) -> HinfReport:
    """Check (H9), (S11) bordered as (H7) with G_w also on the xdot rows, and recompute (H8).

    Parameters
    ----------
    data, performance, certificate, gamma, scale
        As for :func:`check_hinf_certificate`; the certificate holds the unknowns of (S11).
    scalars, tau_max, tau_rate, decay_rate, gain_bound
        As for :func:`~.delay_dependent_dobc_check.check_delay_dependent_certificate`.
    """
    options = {"tau_max": tau_max, "tau_rate": tau_rate, "decay_rate": decay_rate}
    base = check_delay_dependent_certificate(
        data, scalars, certificate, gain_bound=gain_bound, **options
    )
    _, slices = delay_dependent_matrix(data, scalars, certificate, **options)
    Gw, Gz = hinf_columns(data, performance, certificate, base.matrix.shape[0], xdot=slices[5])
    return _report(base, base.matrix, Gw, Gz, gamma, scale, base.violated_blocks)


def _report(
    base: Any,
    inner: NDArray,
    Gw: NDArray,
    Gz: NDArray,
    gamma: float,
    scale: float,
    inner_violations: list[str],
) -> HinfReport:
    """The verdict on the bordered matrix; the inner check's own conditions must hold too.

    The bordered matrix negative definite implies the inner one is, so the inner check then
    passes exactly when its other conditions (positivity, a gain bound) hold.
    """
    M = bordered(inner, Gw, Gz, gamma, scale)
    max_eig = float(np.linalg.eigvalsh(M)[-1])
    violated = [] if max_eig < 0 else ["bordered LMI < 0"]
    if not base.feasible:
        violated += [v for v in inner_violations if v not in violated]
    G = np.hstack([Gw / np.sqrt(scale), np.sqrt(scale) * Gz])
    return HinfReport(
        feasible=max_eig < 0 and bool(base.feasible),
        gamma=float(gamma),
        scale=float(scale),
        certified_gamma=certified_gamma(inner, G),
        max_eig=max_eig,
        violated_blocks=violated,
        base=base,
        matrix=M,
        K=base.K,
        L=base.L,
    )
