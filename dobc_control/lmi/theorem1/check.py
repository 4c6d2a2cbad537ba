"""An independent check of LMI (14) at given matrices, with numpy only (never PICOS).

This is the second transcription of (14): :mod:`.theorem1` writes the same blocks as PICOS
expressions for the solver, this module writes them as numpy arithmetic for the check. A design is
trusted only when this check, not the solver's status, says the matrix of (14) is negative
definite and X, P1_bar, P2 are positive definite.
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.certificate import read_certificate
from ..core.data import Theorem1Data
from .blocks import lmi14_blocks, lmi14_layout

__all__ = ["CertificateReport", "check_certificate", "implied_gains", "lmi14_matrix"]

#: Names of the diagonal blocks of (14), in order; the last three exist only with uncertainty.
BLOCK_NAMES = ("Lambda11", "Lambda22", "Lambda33", "Lambda44", "E1 block", "D block", "E2 block")


@dataclass(frozen=True)
class CertificateReport:
    """Verdict on a certificate of Theorem 1, recomputed with numpy.

    Attributes
    ----------
    feasible : bool
        True when the matrix of (14) is negative definite and X, P1_bar, P2 are positive
        definite at the given matrices.
    max_eig : float
        Largest eigenvalue of the matrix of (14) (negative when feasible).
    positive : dict
        Smallest eigenvalue of each of X, P1_bar and P2 (all must be positive).
    block_max_eig : dict
        Largest eigenvalue of each diagonal block of (14); a positive one is a violation that no
        off-diagonal coupling can repair.
    violated_blocks : list of str
        The diagonal blocks with a non-negative largest eigenvalue.
    normalised_max_eig : float
        Largest eigenvalue after the congruence that scales blocks 5-7 so that their constant
        diagonal blocks are -I. Same sign as `max_eig`, but comparable across alphas (in (14)
        itself the constant blocks bound the largest eigenvalue by an alpha-dependent value).
    K, L : ndarray
        The gains the certificate implies, K = Y X^-1 and L = P2^-1 H (Theorem 1), when X and P2
        are invertible.
    gain_norm : float
        ||K||_2 recomputed from K (inf when X is not invertible); under a gain bound (S13) the
        check also requires it to be at most the bound.

    See Also
    --------
    verify_certificate : computes it.

    Examples
    --------
    The paper's printed solution (section 5) violates (14):

    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> report = dc.verify_certificate(fighter.plant(), fighter.exosystem(),
    ...                                fighter.PRINTED_CERTIFICATE, fighter.ALPHA)
    >>> bool(report.feasible), list(report.violated_blocks), round(report.max_eig, 4)
    (False, ['Lambda22'], 4.9476)
    """

    feasible: bool
    max_eig: float
    positive: dict[str, float]
    block_max_eig: dict[str, float]
    violated_blocks: list[str]
    normalised_max_eig: float
    matrix: NDArray = field(repr=False)
    K: NDArray | None = field(default=None, repr=False)
    L: NDArray | None = field(default=None, repr=False)
    gain_norm: float = float("inf")

    def __str__(self) -> str:
        verdict = "satisfies" if self.feasible else "violates"
        lines = [
            f"Certificate {verdict} LMI (14): largest eigenvalue {self.max_eig:+.6g} "
            f"(normalised {self.normalised_max_eig:+.6g})"
        ]
        lines += [f"  min eig {k}: {v:+.6g}" for k, v in self.positive.items()]
        lines += [f"  max eig {k}: {v:+.6g}" for k, v in self.block_max_eig.items()]
        if self.violated_blocks:
            lines.append("  violated diagonal blocks: " + ", ".join(self.violated_blocks))
        return "\n".join(lines)

    def __repr__(self) -> str:
        verdict = "satisfies" if self.feasible else "violates"
        return f"<CertificateReport {verdict} (14) max_eig={self.max_eig:.4g}>"

    def _repr_html_(self) -> str:
        rows = [
            ("verdict", "satisfies (14)" if self.feasible else "violates (14)"),
            ("max_eig", f"{self.max_eig:+.6g}"),
            ("normalised_max_eig", f"{self.normalised_max_eig:+.6g}"),
        ]
        rows += [(f"min eig {k}", f"{v:+.6g}") for k, v in self.positive.items()]
        rows += [(f"max eig {k}", f"{v:+.6g}") for k, v in self.block_max_eig.items()]
        if self.violated_blocks:
            rows.append(("violated", ", ".join(self.violated_blocks)))
        body = "".join(
            f"<tr><th style='text-align:left'>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
            for k, v in rows
        )
        return f"<div><b>CertificateReport (numpy check of (14))</b><table>{body}</table></div>"


def _certificate_matrices(data: Theorem1Data, certificate: Mapping[str, ArrayLike]) -> dict:
    """Read and shape-check the nine matrices of a certificate."""
    n, m, q, _, _ = data.sizes
    expected = {
        "X": (n, n),
        "P1_bar": (n, n),
        "P2": (q, q),
        "H": (q, n),
        "Y": (m, n),
        "Q1_bar": (n, n),
        "Q2_bar": (n, n),
        "Q3_bar": (n, n),
        "Q4_bar": (n, q),
    }
    return read_certificate(certificate, expected, symmetric=("X", "P1_bar", "P2"))


def lmi14_matrix(
    data: Theorem1Data,
    alpha: tuple[float, float, float, float],
    certificate: Mapping[str, ArrayLike],
    *,
    decay_rate: float = 0.0,
) -> tuple[NDArray, list[slice]]:
    """The symmetric matrix of LMI (14) at the given unknowns, and the slices of its blocks.

    Parameters
    ----------
    data : Theorem1Data
    alpha : tuple of 4 floats
    certificate : mapping
        X, P1_bar, P2, H, Y, Q1_bar, Q2_bar, Q3_bar, Q4_bar.
    decay_rate : float
        beta >= 0: the blocks of (S12) (0 gives (14)).

    Returns
    -------
    M : ndarray
        The matrix of (14); (14) holds when it is negative definite.
    slices : list of slice
        Row (and column) ranges of the diagonal blocks, in the order of ``BLOCK_NAMES``.
    """
    c = _certificate_matrices(data, certificate)
    layout = lmi14_layout(data)
    M = layout.numpy(lmi14_blocks(data, alpha, c, decay_rate=decay_rate))
    present = [s for s, size in zip(layout.slices().values(), layout.sizes, strict=True) if size]
    return M, present


def implied_gains(
    certificate: Mapping[str, NDArray], gain_bound: float | None = None
) -> tuple[NDArray | None, NDArray | None, float, str | None]:
    """The gains a certificate implies, K = Y X^-1 and L = P2^-1 H (29), recomputed with numpy.

    Returns K (None unless X > 0), L (None unless P2 > 0), ||K||_2 (inf without K) and, when
    `gain_bound` is given and ||K||_2 exceeds it, the violated condition (S13) in words.
    Shared by the checks of (14) and (S11), whose unknowns X, Y, P2, H mean the same.
    """
    X, Y, P2, H = (certificate[key] for key in ("X", "Y", "P2", "H"))
    K = L = None
    gain_norm = np.inf
    if np.linalg.eigvalsh(X)[0] > 0:
        K = np.linalg.solve(X.T, Y.T).T
        gain_norm = float(np.linalg.norm(K, 2)) if K.size else 0.0
    if P2.size and np.linalg.eigvalsh(P2)[0] > 0:
        L = np.linalg.solve(P2, H)
    violation = None
    if gain_bound is not None and not gain_norm <= gain_bound:
        violation = f"||K||_2 = {gain_norm:.6g} <= gain_bound = {gain_bound:g}"
    return K, L, gain_norm, violation


def check_certificate(
    data: Theorem1Data,
    alpha: tuple[float, float, float, float],
    certificate: Mapping[str, ArrayLike],
    *,
    decay_rate: float = 0.0,
    gain_bound: float | None = None,
) -> CertificateReport:
    """Check (14) at `certificate`: eigenvalues of its matrix, of X, P1_bar, P2, of each block.

    With `decay_rate` the matrix is that of (S12); with `gain_bound` kappa, X - I must be
    positive definite and ||K||_2, recomputed from K = Y X^-1, at most kappa (S13).
    """
    M, slices = lmi14_matrix(data, alpha, certificate, decay_rate=decay_rate)
    c = _certificate_matrices(data, certificate)
    max_eig = float(np.linalg.eigvalsh(M)[-1]) if M.size else -np.inf
    positive = {
        key: float(np.linalg.eigvalsh(c[key])[0]) if c[key].size else np.inf
        for key in ("X", "P1_bar", "P2")
    }
    if gain_bound is not None:
        positive["X - I"] = positive.pop("X") - 1.0
    block_max = {
        name: float(np.linalg.eigvalsh(M[s, s])[-1])
        for name, s in zip(BLOCK_NAMES, slices, strict=False)
        if s.stop > s.start
    }
    violated = [name for name, value in block_max.items() if value >= 0]
    violated += [f"{key} > 0" for key, value in positive.items() if value <= 0]
    feasible = max_eig < 0 and all(value > 0 for value in positive.values())
    scale = np.ones(M.shape[0])
    if data.has_uncertainty:
        a1, a2, a3, a4 = alpha
        for s, factor in zip(slices[4:], (1 / a1 + 1 / a3, a3 + a4, 1 / a2 + 1 / a4), strict=True):
            scale[s] = np.sqrt(factor)
    normalised = (
        float(np.linalg.eigvalsh(scale[:, None] * M * scale[None, :])[-1]) if M.size else -np.inf
    )
    K, L, gain_norm, gain_violation = implied_gains(c, gain_bound)
    if gain_violation:
        violated.append(gain_violation)
        feasible = False
    return CertificateReport(
        feasible=feasible,
        max_eig=max_eig,
        positive=positive,
        block_max_eig=block_max,
        violated_blocks=violated,
        normalised_max_eig=normalised,
        matrix=M,
        K=K,
        L=L,
        gain_norm=gain_norm,
    )
