"""Characteristic roots and delay margins of linear systems with one constant delay.

The system is the linear retarded delay-differential equation

.. math::

    \\dot x(t) = A x(t) + A_d x(t - \\tau), \\qquad \\tau \\ge 0,

whose characteristic roots are the zeros of :math:`\\det \\Delta(s)` with the
characteristic matrix :math:`\\Delta(s) = sI - A - A_d e^{-s\\tau}`.  The system is
exponentially stable exactly when every root has a negative real part.

Two complementary tools are implemented:

* :func:`rightmost_roots` and :func:`spectral_abscissa` discretise the infinitesimal
  generator of the solution semigroup by Chebyshev collocation (Breda, Maset and
  Vermiglio 2005) and polish the rightmost eigenvalues of the discretisation by a Newton
  iteration on the nonlinear eigenvalue problem :math:`\\Delta(s) v = 0`.
* :func:`delay_margin` and :func:`stable_delay_intervals` locate, for all delays at
  once, the imaginary-axis roots :math:`s = j\\omega` through the Kronecker-sum
  eigenvalue method (Chen, Gu and Nett 1995), give each crossing its direction by
  implicit differentiation and count the unstable roots as the delay grows.

References
----------
- D. Breda, S. Maset and R. Vermiglio, "Pseudospectral differencing methods
  for characteristic roots of delay differential equations", SIAM J. Sci. Comput.
  27(2):482-495, 2005.
- D. Breda, S. Maset and R. Vermiglio, *Stability of Linear Delay Differential
  Equations: A Numerical Approach with MATLAB*, Springer, 2015.
- J. Chen, G. Gu and C. N. Nett, "A new method for computing delay margins for
  stability of linear delay systems", Systems & Control Letters 26(2):107-117, 1995.
- A. Ruhe, "Algorithms for the nonlinear eigenvalue problem", SIAM J. Numer.
  Anal. 10(4):674-689, 1973.
- K. L. Cooke and P. van den Driessche, "On zeroes of some transcendental
  equations", Funkcialaj Ekvacioj 29:77-90, 1986.
- F. Tisseur, "Backward error and condition of polynomial eigenvalue
  problems", Linear Algebra Appl. 309:339-361, 2000.
"""

from __future__ import annotations

import cmath
import math
import warnings

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from .._validation import as_square_matrix, integer_at_least, nonnegative_number
from ._root_bounds import NormRegion, ResolventRegion

__all__ = ["rightmost_roots", "spectral_abscissa"]

# A polished root is accepted when its normwise backward error [Tis00] is below this.
_BACKWARD_TOL = 1e-10
# Chebyshev intervals added to the resolution estimate of _n_cheb_needed.
_CHEB_PAD = 10
# Size limits of the discretisation: beyond them the dense eigenvalue problem is slow.
_MAX_CHEB = 400
_MAX_DISCRETE_SIZE = 2500


# ----------------------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------------------


def _system_matrices(A: ArrayLike, Ad: ArrayLike) -> tuple[NDArray, NDArray]:
    A = as_square_matrix(A, "A")
    Ad = as_square_matrix(Ad, "Ad")
    if A.shape != Ad.shape:
        raise ValueError(f"A and Ad must have the same shape; got {A.shape} and {Ad.shape}")
    return A, Ad


# ----------------------------------------------------------------------------------------
# Characteristic matrix and Newton polishing
# ----------------------------------------------------------------------------------------


def _char_matrix(A: NDArray, Ad: NDArray, tau: float, s: complex) -> NDArray[np.complex128]:
    """Delta(s) = s I - A - Ad exp(-s tau)."""
    n = A.shape[0]
    return s * np.eye(n) - A - cmath.exp(-s * tau) * Ad


def _backward_error(A: NDArray, Ad: NDArray, tau: float, s: complex) -> float:
    """Normwise backward error of s as a root [Tis00].

    sigma_min(Delta(s)) / (|s| + ||A|| + |e^{-s tau}| ||Ad||): the smallest relative
    perturbation of the coefficients (I, A, Ad) that makes s an exact root.
    """
    e = abs(cmath.exp(-s * tau))
    scale = abs(s) + np.linalg.norm(A, 2) + e * np.linalg.norm(Ad, 2)
    smin = np.linalg.svd(_char_matrix(A, Ad, tau, s), compute_uv=False)[-1]
    return float(smin / scale) if scale > 0 else float(smin)


def _polish_root(
    A: NDArray, Ad: NDArray, tau: float, s0: complex, maxit: int = 40
) -> tuple[complex, bool]:
    """Newton's method for det Delta(s) = 0 by successive linear problems [Ruhe73].

    Each step solves the generalised eigenproblem Delta(s) v = mu Delta'(s) v and moves to
    s - mu for the mu of least modulus.  For n = 1 this is Newton's method on the
    characteristic function; in general it is Newton's method on the eigenvalue of
    Delta(s) closest to zero, hence quadratically convergent for simple and semisimple
    roots, where Newton on det Delta (the trace formula d/ds log det Delta =
    tr(Delta^{-1} Delta')) would slow down to linear convergence for semisimple ones.
    """
    n = A.shape[0]
    eye = np.eye(n)
    s = complex(s0)
    best_s, best_step = s, math.inf
    for _ in range(maxit):
        if -s.real * tau > 700.0:  # exp(-s tau) would overflow
            return s, False
        e = cmath.exp(-s * tau)
        D = s * eye - A - e * Ad
        Dp = eye + (tau * e) * Ad
        with np.errstate(all="ignore"):
            mu = sla.eigvals(D, Dp)
        mu = mu[np.isfinite(mu)]
        if mu.size == 0:
            return s, False
        step = complex(mu[np.argmin(np.abs(mu))])
        if abs(step) < best_step:
            best_s, best_step = s - step, abs(step)
        s = s - step
        if abs(step) <= 4.0 * np.finfo(float).eps * (1.0 + abs(s)):
            break
    s = best_s
    return s, _backward_error(A, Ad, tau, s) < _BACKWARD_TOL


# ----------------------------------------------------------------------------------------
# Pseudospectral discretisation of the infinitesimal generator [BMV05]
# ----------------------------------------------------------------------------------------


def _cheb(N: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Chebyshev extremal nodes cos(j pi / N) and their differentiation matrix.

    The classical construction of Trefethen, *Spectral Methods in MATLAB* (2000), with the
    diagonal computed by the negative-sum trick for accuracy.
    """
    j = np.arange(N + 1)
    x = np.cos(np.pi * j / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** j
    dx = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dx + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def _generator_matrix(A: NDArray, Ad: NDArray, tau: float, N: int) -> NDArray[np.float64]:
    """Collocation matrix of the infinitesimal generator on [-tau, 0], size n (N + 1).

    A state of the DDE is a function phi on [-tau, 0], represented by its values at the
    nodes theta_j = tau (x_j - 1) / 2 (theta_0 = 0, theta_N = -tau).  The generator acts
    as phi -> phi' with the domain condition phi'(0) = A phi(0) + Ad phi(-tau): the first
    block row enforces that condition, the others differentiate the interpolant.
    """
    n = A.shape[0]
    _, D = _cheb(N)
    M = np.kron(D * (2.0 / tau), np.eye(n))
    M[:n, :] = 0.0
    M[:n, :n] = A
    M[:n, -n:] += Ad
    return M


def _n_cheb_needed(radius: float, tau: float) -> int:
    """Chebyshev intervals that resolve e^{s theta} on [-tau, 0] for all |s| <= radius.

    Polynomial interpolation of e^{z x} on [-1, 1] (here z = s tau / 2) converges once the
    degree exceeds |z| plus an O(|z|^(1/3)) transition; the constants were fitted so that
    the discretisation reproduces the Lambert W roots of x' = b x(t - tau) with
    |s| tau <= radius tau to a relative accuracy of 1e-9 or better, which Newton's method
    then polishes to machine precision.
    """
    x = radius * tau
    return math.ceil(0.6 * x + 2.0 * x ** (1.0 / 3.0)) + _CHEB_PAD


def _sort_roots(roots: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Real part descending, then imaginary part descending (upper root of a pair first)."""
    order = np.lexsort((-roots.imag, -roots.real))
    return roots[order]


def _roots_at_resolution(
    A: NDArray, Ad: NDArray, tau: float, N: int, m: int
) -> tuple[NDArray[np.complex128], NDArray[np.intp], NDArray[np.complex128]]:
    """Polished distinct roots, their multiplicities and the raw spectrum at resolution N.

    The m rightmost eigenvalues of the discretisation (upper half-plane only; the roots of
    a real system come in conjugate pairs) are polished by Newton's method.  Polished roots
    that are not tiny backward-error roots, or that lie beyond what N resolves, are
    dropped.  A multiplicity is the number of discretisation eigenvalues clustering at the
    polished root, which covers both semisimple and defective multiple roots.
    """
    raw = sla.eigvals(_generator_matrix(A, Ad, tau, N), overwrite_a=True, check_finite=False)
    raw = raw[np.isfinite(raw)]
    upper = raw[raw.imag >= 0.0]
    upper = upper[np.argsort(-upper.real, kind="stable")][:m]
    # Far beyond |s| tau = N nothing is resolved: a Newton iterate that ends up there came
    # from a spurious eigenvalue of the discretisation (these have |s| ~ N^2 / tau).
    resolved_radius = 2.0 * N / tau
    found: list[complex] = []
    for lam in upper:
        s, ok = _polish_root(A, Ad, tau, complex(lam))
        if not ok or abs(s) > resolved_radius or s.imag < -1e-8 * (1.0 + abs(s)):
            continue
        if abs(s.imag) <= 1e-9 * (1.0 + abs(s)):
            s = complex(s.real, 0.0)
        if any(abs(s - f) <= 1e-7 * (1.0 + abs(f)) for f in found):
            continue
        found.append(s)
    if not found:
        return np.empty(0, complex), np.empty(0, np.intp), raw
    ups = np.array(found, dtype=complex)
    full = np.concatenate([ups, np.conj(ups[ups.imag > 0.0])])
    # Assign every raw eigenvalue to its nearest polished root if it is close: the cluster
    # of a defective m-fold root has radius ~ eps^(1/m), hence the loose radius.
    dist = np.abs(raw[:, None] - full[None, :])
    nearest = np.argmin(dist, axis=1)
    close = dist[np.arange(raw.size), nearest] <= 1e-4 * (1.0 + np.abs(full[nearest]))
    counts = np.bincount(nearest[close], minlength=full.size)
    mult = np.maximum(counts, 1)
    return full, mult.astype(np.intp), raw


def _expand(roots: NDArray[np.complex128], mult: NDArray[np.intp]) -> NDArray[np.complex128]:
    return _sort_roots(np.repeat(roots, mult))


def rightmost_roots(
    A: ArrayLike,
    Ad: ArrayLike,
    tau: float,
    k: int = 6,
    *,
    n_cheb: int | None = None,
) -> NDArray[np.complex128]:
    """Rightmost characteristic roots of ``x'(t) = A x(t) + Ad x(t - tau)``.

    The roots are the zeros of ``det(s I - A - Ad exp(-s tau))``.  They are computed as
    eigenvalues of a Chebyshev collocation (pseudospectral) discretisation of the
    infinitesimal generator of the DDE on ``[-tau, 0]`` (Breda, Maset and Vermiglio 2005), a
    matrix of size ``n (N + 1)``, and each of the rightmost eigenvalues is then polished by Newton's
    method on the characteristic equation (successive linear problems, Ruhe 1973).  Only
    polished roots with normwise backward error below 1e-10 (Tisseur 2000) are kept.

    Parameters
    ----------
    A, Ad : array_like, shape (n, n)
        Real system matrices of the undelayed and delayed terms.  A scalar is taken as a
        1x1 matrix.
    tau : float
        Constant delay, ``tau >= 0``.  For ``tau = 0`` the roots are the eigenvalues of
        ``A + Ad``.
    k : int, optional
        Number of roots to return (default 6), counted with multiplicity.
    n_cheb : int, optional
        Number ``N`` of Chebyshev intervals on ``[-tau, 0]``.  By default ``N`` is chosen
        adaptively: every root with real part at least that of the k-th returned root lies
        in a disc of computable radius ``R`` (see Notes), and ``N`` is increased until it
        resolves ``exp(s theta)`` on ``[-tau, 0]`` for all ``|s| <= R`` (about
        ``N >= 0.6 R tau + 2 (R tau)^(1/3) + 10``), so that no root right of the k-th
        one can be missed.  Giving ``n_cheb`` fixes ``N``.

    Returns
    -------
    roots : ndarray of complex, shape (k,) or shorter
        The ``k`` rightmost roots, sorted by decreasing real part and, for equal real
        parts, decreasing imaginary part (so ``a + bj`` precedes ``a - bj``).  Multiple
        roots are repeated according to their multiplicity.  The array is shorter than
        ``k`` only when the system has fewer roots (``tau = 0``, or ``det`` of the
        characteristic matrix a polynomial, e.g. ``Ad = 0``).

    Raises
    ------
    ValueError
        If ``A`` or ``Ad`` is not a finite real square matrix, their shapes differ,
        ``tau`` is negative or not finite, or ``k`` or ``n_cheb`` is not a positive
        integer (``n_cheb >= 2``).

    Warns
    -----
    RuntimeWarning
        If the discretisation needed to resolve the roots would exceed the size limit
        (``N`` of 400 or ``n (N + 1)`` of 2500); the returned roots are then genuine roots
        (they pass the backward-error test) but some root further right might be missing.

    See Also
    --------
    spectral_abscissa, stable_delay_intervals

    Notes
    -----
    A root ``s`` that is not an eigenvalue of ``A`` makes ``exp(s tau)`` an eigenvalue of
    ``(sI - A)^-1 Ad``, so ``g(s) = rho((sI - A)^-1 Ad) exp(-tau Re s) >= 1`` there.  ``log g``
    is subharmonic off the eigenvalues of ``A`` and ``g -> 0`` at infinity, so when ``g < 1``
    on the line ``Re s = c`` beyond ``R`` and on the arc ``|s| = R``, ``Re s >= c`` (sampled,
    with a safety factor of 2, and ``rho`` bounded by Gelfand's ``||M^8||^(1/8)``), and no
    eigenvalue of ``A`` lies beyond, no root with ``Re s >= c`` has ``|s| > R`` (maximum
    principle).  Unlike the norm bound ``||Ad|| exp(-c tau)``, this sees the structure of the
    loop: for a high-gain loop whose delayed term reaches its fast modes only through slow
    states, ``R`` is tens rather than thousands.  The cost is a dense eigenvalue problem of
    size ``n (N + 1)``; for a 9-state system with a delay of a few time constants ``N``
    stays below about 50 and the call takes a few tens of milliseconds (single-threaded
    BLAS).

    Examples
    --------
    >>> import numpy as np
    >>> from dobc_control.analysis import rightmost_roots
    >>> A = np.array([[-2.0, 0.0], [0.0, -0.9]])
    >>> Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    >>> np.round(rightmost_roots(A, Ad, 1.0, k=2), 6)
    array([-0.577745+1.752634j, -0.577745-1.752634j])
    """
    A, Ad = _system_matrices(A, Ad)
    tau = nonnegative_number(tau, "tau")
    k = integer_at_least(k, "k", 1)
    if n_cheb is not None:
        n_cheb = integer_at_least(n_cheb, "n_cheb", 2)
    if tau == 0.0:
        return _sort_roots(_conjugate_clean(sla.eigvals(A + Ad)))[:k]
    if _delay_free(A, Ad):
        # det Delta(s) = det(s I - A): the delayed term never matters (e.g. Ad = 0).
        return _sort_roots(_conjugate_clean(sla.eigvals(A)))[:k]
    return _rightmost(A, Ad, tau, k, n_cheb, ResolventRegion.of(A, Ad, tau))


def _rightmost(
    A: NDArray,
    Ad: NDArray,
    tau: float,
    k: int,
    n_cheb: int | None,
    region: ResolventRegion | NormRegion,
) -> NDArray[np.complex128]:
    """The adaptive loop of :func:`rightmost_roots`, for validated input and tau > 0.

    ``region`` gives the radius of the disc holding every root right of a line; the
    benchmark passes :class:`NormRegion` to measure the earlier rule against the current one.
    """
    n = A.shape[0]
    # Start from the resolution that the region of roots with Re s >= 0 needs.
    abscissa0 = float(np.max(sla.eigvals(A + Ad).real))
    N = n_cheb or max(12, _n_cheb_needed(region.radius(0.0, abscissa0), tau))
    n_limit = min(_MAX_CHEB, max(2, _MAX_DISCRETE_SIZE // n - 1))
    m = k + n + 4  # candidates in the closed upper half-plane
    while True:
        N_used = N if n_cheb is not None else min(N, n_limit)
        roots, mult, raw = _roots_at_resolution(A, Ad, tau, N_used, m)
        expanded = _expand(roots, mult)
        if n_cheb is not None:
            return expanded[:k]
        if expanded.size >= k:
            # Every root right of the k-th one lies in a disc that N has to resolve.
            c = float(expanded[k - 1].real)
            abscissa = float(expanded[0].real)
            need = _n_cheb_needed(region.radius(c, abscissa), tau)
        else:
            # Too few roots resolved yet: they are further out than N resolves.
            need = math.ceil(1.5 * N_used)
        upper = raw[raw.imag >= 0.0]
        if expanded.size >= k and m < upper.size:
            # Discretisation eigenvalues right of the k-th root that were not polished mean
            # that the candidate list was too short.
            if np.count_nonzero(upper.real >= c - 1e-8 * (1.0 + abs(c))) > m:
                m = 2 * m
                continue
        if N_used >= need:
            return expanded[:k]
        if N_used >= n_limit:
            warnings.warn(
                f"rightmost_roots: resolving the {k} rightmost roots needs about {need} "
                f"Chebyshev intervals, more than the limit {n_limit}; roots further right "
                "than those returned may be missing",
                RuntimeWarning,
                stacklevel=3,
            )
            return expanded[:k]
        N = max(need, math.ceil(1.5 * N_used))


def _delay_free(A: NDArray, Ad: NDArray) -> bool:
    """Whether det(s I - A - z Ad) does not depend on z, so the roots are those of A.

    Exact for Ad = 0; otherwise tested at a few fixed sample points against the Hadamard
    bound of the determinants (nilpotent couplings such as a delayed term feeding only a
    strictly triangular part have this property).
    """
    if not np.any(Ad):
        return True
    n = A.shape[0]
    scale = 1.0 + np.linalg.norm(A, 2) + np.linalg.norm(Ad, 2)
    eye = np.eye(n)
    for s, z in ((0.37 + 0.91j, 0.6 - 0.8j), (-0.73 + 0.29j, -0.28 + 0.96j), (1.1j, -1.0)):
        M0 = s * scale * eye - A
        Mz = M0 - z * Ad
        bound = np.prod(np.linalg.norm(M0, axis=0) + np.linalg.norm(Ad, axis=0))
        if abs(np.linalg.det(Mz) - np.linalg.det(M0)) > 1e-12 * bound:
            return False
    return True


def _conjugate_clean(ev: NDArray[np.complex128]) -> NDArray[np.complex128]:
    ev = np.asarray(ev, dtype=complex)
    small = np.abs(ev.imag) <= 1e-14 * (1.0 + np.abs(ev))
    ev[small] = ev[small].real
    return ev


def spectral_abscissa(A: ArrayLike, Ad: ArrayLike, tau: float) -> float:
    r"""Spectral abscissa: the largest real part of the characteristic roots.

    The system ``x'(t) = A x(t) + Ad x(t - tau)`` is exponentially stable exactly when the
    spectral abscissa is negative, and then every solution decays like ``exp(a t)`` for
    every ``a`` above it.

    Parameters
    ----------
    A, Ad : array_like, shape (n, n)
        Real system matrices.
    tau : float
        Constant delay, ``tau >= 0``.

    Returns
    -------
    float
        ``max Re s`` over the roots of ``det(s I - A - Ad exp(-s tau)) = 0``, computed by
        :func:`rightmost_roots` with ``k = 1``.

    Raises
    ------
    ValueError
        On invalid inputs, as :func:`rightmost_roots`.

    See Also
    --------
    rightmost_roots : the roots themselves.
    delay_margin : the smallest delay at which the abscissa crosses zero.

    Examples
    --------
    :math:`x'(t) = -x(t - \pi/2)` is marginally stable: its rightmost roots are :math:`\pm j`.

    >>> import numpy as np
    >>> import dobc_control as dc
    >>> abs(round(dc.spectral_abscissa([[0.0]], [[-1.0]], np.pi / 2), 6))
    0.0
    """
    roots = rightmost_roots(A, Ad, tau, k=1)
    if roots.size == 0:
        raise RuntimeError(
            "spectral_abscissa: no characteristic root could be resolved; the system may be "
            "too badly scaled"
        )
    return float(roots[0].real)


# ----------------------------------------------------------------------------------------
# Imaginary-axis crossings for all delays [CGN95]
# ----------------------------------------------------------------------------------------
