r"""Characteristic roots of x' = A0 x + A1 x(t - tau), written here independently of the package.

The rightmost roots of :math:`\det(sI - A_0 - A_1e^{-s\tau}) = 0` come from a Chebyshev
collocation of the solution operator's generator on :math:`[-\tau, 0]` (Breda, Maset and
Vermiglio, SIAM J. Sci. Comput. 27(2), 2005), each refined by Newton's method on the determinant
itself, :math:`s \leftarrow s - 1/\mathrm{tr}(M(s)^{-1}M'(s))`, so the returned roots are exact to
rounding, not to the discretisation. Used by the tests at the LMIs' limits as the truth a
certificate's decay rate and uncertainty scale are checked against.
"""

from __future__ import annotations

import numpy as np


def chebyshev_differentiation(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Trefethen's Chebyshev differentiation matrix on the N + 1 points cos(j pi / N)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    dx = x[:, None] - x[None, :]
    D = np.outer(c, 1 / c) / (dx + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return D, x


def _newton(A0, A1, tau, s, iterations=30):
    n = A0.shape[0]
    for _ in range(iterations):
        e = np.exp(-s * tau)
        M = s * np.eye(n) - A0 - A1 * e
        try:
            step = 1.0 / np.trace(np.linalg.solve(M, np.eye(n) + tau * A1 * e))
        except np.linalg.LinAlgError:
            return s
        s = s - step
        if abs(step) <= 1e-14 * max(1.0, abs(s)):
            break
    return s


def rightmost_root_real_part(A0, A1, tau: float, N: int = 20, keep: int = 6) -> float:
    """The largest real part of a characteristic root of x' = A0 x + A1 x(t - tau)."""
    A0, A1 = np.asarray(A0, dtype=float), np.asarray(A1, dtype=float)
    n = A0.shape[0]
    if tau == 0:
        return float(np.max(np.linalg.eigvals(A0 + A1).real))
    D, _ = chebyshev_differentiation(N)
    # Nodes theta_j = tau (x_j - 1) / 2: theta_0 = 0 (x_0 = 1), theta_N = -tau.
    G = np.kron(D * (2.0 / tau), np.eye(n))
    G[:n] = 0.0
    G[:n, :n] = A0
    G[:n, -n:] = A1
    candidates = np.linalg.eigvals(G)
    candidates = candidates[np.argsort(-candidates.real)][:keep]
    refined = [_newton(A0, A1, tau, complex(s)) for s in candidates]
    # Keep only true roots (the determinant's relative residual small).
    good = []
    for s in refined:
        M = s * np.eye(n) - A0 - A1 * np.exp(-s * tau)
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-8 * max(1.0, sv[0]):
            good.append(s.real)
    return float(max(good))


def sup_abscissa(A0, A1, tau_max: float, points: int = 21, **kw) -> float:
    """The largest rightmost real part over constant delays on a uniform grid of [0, tau_max]."""
    return max(rightmost_root_real_part(A0, A1, t, **kw) for t in np.linspace(0, tau_max, points))
