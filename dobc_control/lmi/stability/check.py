"""Delay-dependent stability conditions as numpy data, and their check with numpy only.

The conditions of the theory page's section "Delay-dependent stability analysis", (A1)-(A14),
are written here once, in the compact form in which Seuret and Gouaisbaut print them: every
matrix inequality is a sum of terms ``left' U right`` (or ``He(left' U right)``) in which ``U``
is an unknown (P, S, R, Q, X) and ``left``, ``right`` are constant matrices built from the
system and the block selectors ``e_i`` of the extended state ``xi``. A :class:`DelayCondition`
holds these constant matrices; :mod:`.delay_dependent` turns the same terms into PICOS
expressions for the solver, and :func:`check_delay_certificate` evaluates them with numpy
arithmetic at a certificate. The verdict is the eigenvalues computed here, never the solver's
status. This module never imports PICOS.

References
----------
- P. Park, J. W. Ko and C. Jeong, "Reciprocally convex approach to stability of systems with
  time-varying delays", Automatica 47(1):235-238, 2011.
- A. Seuret and F. Gouaisbaut, "Wirtinger-based integral inequality: application to time-delay
  systems", Automatica 49(9):2860-2866, 2013.
- A. Seuret and F. Gouaisbaut, "Hierarchy of LMI conditions for the stability analysis of
  time-delay systems", Systems & Control Letters 81:1-7, 2015.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import legendre
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "METHODS",
    "DelayCertificateReport",
    "DelayCondition",
    "MatrixInequality",
    "Term",
    "check_delay_certificate",
    "delay_condition",
    "functional_value",
    "inequality_matrix",
]

#: The conditions implemented, by the name ``delay_dependent_stability`` takes.
METHODS = ("jensen", "wirtinger", "bessel-legendre")

# A matrix counts as definite only with this margin relative to its norm, so that round-off
# in the eigenvalue routine can never turn a boundary point into a certificate.
_DEFINITE_RTOL = 1e-10


@dataclass(frozen=True)
class Term:
    """One term of a matrix inequality: ``coef * left' U right``, plus its transpose if `he`.

    With ``he=False`` the unknown is symmetric and ``left`` equals ``right`` (a quadratic term
    such as ``e1' S e1``); with ``he=True`` the term is ``He(left' U right)``.
    """

    unknown: str
    left: NDArray = field(repr=False)
    right: NDArray = field(repr=False)
    he: bool = False
    coef: float = 1.0


@dataclass(frozen=True)
class MatrixInequality:
    """``sum(terms) < 0`` (``sense=-1``) or ``sum(terms) > 0`` (``sense=+1``), tagged (A..)."""

    label: str
    tag: str
    sense: int
    terms: tuple[Term, ...]
    size: int
    blocks: tuple[str, ...] = ()


@dataclass(frozen=True)
class DelayCondition:
    """A delay-dependent stability condition at one delay bound, as constant numpy data.

    Attributes
    ----------
    method, order : str, int or None
        The condition (:data:`METHODS`) and, for the Bessel-Legendre hierarchy, its order N.
    tau_max : float
        The delay bound h the condition is posed at.
    tau_rate : float or None
        The rate bound mu of a time-varying delay; 0 for a constant delay, None for an unknown
        rate.
    A, Ad : ndarray
    unknowns : dict
        name -> (rows, cols, symmetric).
    inequalities : tuple of MatrixInequality
        The negative-definite conditions (one per vertex of the delay and rate box) and the
        positive-definite ones (P, S, R, Q and the reciprocally convex matrix).
    normalised : tuple of str
        The symmetric unknowns whose traces sum to one in the solver's model (A14).
    """

    method: str
    order: int | None
    tau_max: float
    tau_rate: float | None
    A: NDArray = field(repr=False)
    Ad: NDArray = field(repr=False)
    unknowns: dict[str, tuple[int, int, bool]] = field(repr=False)
    inequalities: tuple[MatrixInequality, ...] = field(repr=False)
    normalised: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]


# ----------------------------------------------------------------------------------------
# Building blocks shared by the conditions
# ----------------------------------------------------------------------------------------


def _selectors(n: int, count: int) -> list[NDArray]:
    """e_1..e_count: the n x (count n) matrices that pick the blocks of xi (xi_i = e_i xi)."""
    eye = np.eye(count * n)
    return [eye[k * n : (k + 1) * n] for k in range(count)]


def _quad(unknown: str, M: NDArray, coef: float = 1.0) -> Term:
    return Term(unknown, M, M, he=False, coef=coef)


def _he(unknown: str, left: NDArray, right: NDArray, coef: float = 1.0) -> Term:
    return Term(unknown, left, right, he=True, coef=coef)


def _positive(name: str, size: int, tag: str) -> MatrixInequality:
    eye = np.eye(size)
    return MatrixInequality(f"{name} > 0", tag, +1, (_quad(name, eye),), size)


def _reciprocal_matrix(R_name: str, R_weights: list[float], n: int) -> MatrixInequality:
    """[[R~, X], [X', R~]] > 0 of the reciprocally convex combination (A9),
    with R~ = diag(w_1 R, ..., w_m R)."""
    m = len(R_weights)
    f = _selectors(n, 2 * m)
    terms = [_quad(R_name, f[k], w) for k, w in enumerate(R_weights)]
    terms += [_quad(R_name, f[m + k], w) for k, w in enumerate(R_weights)]
    upper = np.vstack(f[:m])
    lower = np.vstack(f[m:])
    terms.append(_he("X", upper, lower))
    return MatrixInequality("[[R~, X], [X', R~]] > 0", "(A9)", +1, tuple(terms), 2 * m * n)


def _reciprocal_bound(R_name: str, R_weights: list[float], Pi: NDArray) -> list[Term]:
    """-Pi' [[R~, X], [X', R~]] Pi: the reciprocally convex bound (A9) of the integral terms."""
    n = Pi.shape[0] // (2 * len(R_weights))
    rows = [Pi[k * n : (k + 1) * n] for k in range(Pi.shape[0] // n)]
    m = len(R_weights)
    terms = [_quad(R_name, rows[k], -w) for k, w in enumerate(R_weights)]
    terms += [_quad(R_name, rows[m + k], -w) for k, w in enumerate(R_weights)]
    terms.append(_he("X", np.vstack(rows[:m]), np.vstack(rows[m:]), -1.0))
    return terms


def _legendre_rows(e: list[NDArray], N: int) -> list[NDArray]:
    """E_0..E_N of (A5): E_k xi = x(t) - (-1)^k x(t-h) - sum_i (2i+1)(1-(-1)^(k+i)) Omega_i."""
    rows = []
    for k in range(N + 1):
        E = e[0] - (-1) ** k * e[1]
        for i in range(k):
            E = E - (2 * i + 1) * (1 - (-1) ** (k + i)) * e[2 + i]
        rows.append(E)
    return rows


# ----------------------------------------------------------------------------------------
# The conditions
# ----------------------------------------------------------------------------------------


def _constant_delay_condition(
    A: NDArray, Ad: NDArray, h: float, N: int, method: str, order: int | None
) -> DelayCondition:
    """Constant delay h: the Bessel-Legendre condition of order N, (A5)-(A7).

    xi = [x(t); x(t-h); Omega_0; ...; Omega_{N-1}] with Omega_k the k-th Legendre moment (A4);
    the functional (A3) has the augmented state z = G0 xi = [x; h Omega_0; ...; h Omega_{N-1}]
    and z' = G1 xi. N = 0 is Jensen's condition (A1)-(A2), N = 1 Wirtinger's.
    """
    n = A.shape[0]
    e = _selectors(n, N + 2)
    Gamma = A @ e[0] + Ad @ e[1]  # x'(t) = Gamma xi
    E = _legendre_rows(e, N)
    G0 = np.vstack([e[0]] + [h * e[2 + k] for k in range(N)])
    G1 = np.vstack([Gamma, *E[:N]])
    terms = [
        _he("P", G0, G1),
        _quad("S", e[0]),
        _quad("S", e[1], -1.0),
        _quad("R", Gamma, h**2),
    ]
    terms += [_quad("R", E[k], -(2 * k + 1)) for k in range(N + 1)]  # (A6), Bessel-Legendre
    blocks = ("x(t)", "x(t-h)", *(f"Omega_{k}" for k in range(N)))
    phi = MatrixInequality("Phi_N(h) < 0", "(A7)", -1, tuple(terms), (N + 2) * n, blocks)
    size_P = (N + 1) * n
    return DelayCondition(
        method=method,
        order=order,
        tau_max=h,
        tau_rate=0.0,
        A=A,
        Ad=Ad,
        unknowns={"P": (size_P, size_P, True), "S": (n, n, True), "R": (n, n, True)},
        inequalities=(
            phi,
            _positive("P", size_P, "(A7)"),
            _positive("S", n, "(A7)"),
            _positive("R", n, "(A7)"),
        ),
        normalised=("P", "S", "R"),
    )


def _time_varying_condition(
    method: str,
    A: NDArray,
    Ad: NDArray,
    h: float,
    mu: float | None,
    phis: list[MatrixInequality],
    size_P: int,
    weights: list[float],
) -> DelayCondition:
    """Complete (A10) or (A13): the positivity of P, S, R (and Q for a known rate) and (A9)."""
    n = A.shape[0]
    tag = phis[0].tag
    positives = [_positive(name, size, tag) for name, size in (("P", size_P), ("S", n), ("R", n))]
    positives.append(_reciprocal_matrix("R", weights, n))
    unknowns = {"P": (size_P, size_P, True), "S": (n, n, True), "R": (n, n, True)}
    if mu is not None:
        positives.append(_positive("Q", n, tag))
        unknowns["Q"] = (n, n, True)
    unknowns["X"] = (len(weights) * n, len(weights) * n, False)
    return DelayCondition(
        method=method,
        order=None,
        tau_max=h,
        tau_rate=mu,
        A=A,
        Ad=Ad,
        unknowns=unknowns,
        inequalities=(*phis, *positives),
        normalised=("P", "S", "R") + (("Q",) if mu is not None else ()),
    )


def _jensen_rcc_condition(A: NDArray, Ad: NDArray, h: float, mu: float | None) -> DelayCondition:
    """Time-varying delay, Jensen and the reciprocally convex combination, (A8)-(A10).

    xi = [x(t); x(t-tau); x(t-h)]. The only rate-dependent term, -(1 - tau') e2' Q e2, is
    largest at tau' = mu, so one vertex suffices; with an unknown rate Q is dropped.
    """
    n = A.shape[0]
    e = _selectors(n, 3)
    Gamma = A @ e[0] + Ad @ e[1]
    Pi = np.vstack([e[0] - e[1], e[1] - e[2]])
    terms = [
        _he("P", e[0], Gamma),
        _quad("S", e[0]),
        _quad("S", e[2], -1.0),
        _quad("R", Gamma, h**2),
    ]
    terms += _reciprocal_bound("R", [1.0], Pi)
    if mu is not None:
        terms += [_quad("Q", e[0]), _quad("Q", e[1], -(1.0 - mu))]
    blocks = ("x(t)", "x(t-tau)", "x(t-h)")
    rate = "unknown" if mu is None else f"{mu:g}"
    phi = MatrixInequality(f"Phi(tau', {rate}) < 0", "(A10)", -1, tuple(terms), 3 * n, blocks)
    return _time_varying_condition("jensen", A, Ad, h, mu, [phi], n, [1.0])


def _wirtinger_rcc_condition(A: NDArray, Ad: NDArray, h: float, mu: float | None) -> DelayCondition:
    """Time-varying delay, Wirtinger and the reciprocally convex combination, (A11)-(A13).

    xi = [x(t); x(t-tau); x(t-h); nu_1; nu_2], nu_1 and nu_2 the means of x over
    [t - tau, t] and [t - h, t - tau]. With a known rate the functional's state is
    z = [x; tau nu_1; (h - tau) nu_2] and the condition is posed at the four vertices of
    (tau, tau') in [0, h] x [-mu, mu] (it is affine in each); with an unknown rate z is
    [x; tau nu_1 + (h - tau) nu_2] (the integral over [t - h, t], whose derivative does not
    involve tau') and Q is dropped.
    """
    n = A.shape[0]
    e = _selectors(n, 5)
    Gamma = A @ e[0] + Ad @ e[1]
    Pi = np.vstack([e[0] - e[1], e[0] + e[1] - 2 * e[3], e[1] - e[2], e[1] + e[2] - 2 * e[4]])
    common = [_quad("S", e[0]), _quad("S", e[2], -1.0), _quad("R", Gamma, h**2)]
    common += _reciprocal_bound("R", [1.0, 3.0], Pi)
    blocks = ("x(t)", "x(t-tau)", "x(t-h)", "nu_1", "nu_2")
    phis = []
    rates = (None,) if mu is None else (-mu, mu)
    vertices = [(tau, rate) for tau in (0.0, h) for rate in rates]
    for tau, rate in vertices:
        if rate is None:
            G0 = np.vstack([e[0], tau * e[3] + (h - tau) * e[4]])
            G1 = np.vstack([Gamma, e[0] - e[2]])
            extra = []
        else:
            G0 = np.vstack([e[0], tau * e[3], (h - tau) * e[4]])
            G1 = np.vstack([Gamma, e[0] - (1 - rate) * e[1], (1 - rate) * e[1] - e[2]])
            extra = [_quad("Q", e[0]), _quad("Q", e[1], -(1.0 - rate))]
        terms = (_he("P", G0, G1), *common, *extra)
        label = f"Phi(tau={tau:g}, tau'={'any' if rate is None else f'{rate:+g}'}) < 0"
        phis.append(MatrixInequality(label, "(A13)", -1, terms, 5 * n, blocks))
    return _time_varying_condition(
        "wirtinger", A, Ad, h, mu, phis, (2 if mu is None else 3) * n, [1.0, 3.0]
    )


def delay_condition(
    A: NDArray,
    Ad: NDArray,
    tau_max: float,
    tau_rate: float | None,
    method: str,
    order: int | None = None,
) -> DelayCondition:
    """The condition of `method` for x' = A x + Ad x(t - tau(t)) at the bound `tau_max`.

    Inputs are taken as already validated (``delay_dependent_stability`` does that).

    Parameters
    ----------
    A, Ad : ndarray, shape (n, n)
    tau_max : float
        h > 0.
    tau_rate : float or None
        0 for a constant delay (A1)-(A7), mu > 0 for ``|tau'| <= mu``, None for an unknown rate
        (A8)-(A13).
    method : {"jensen", "wirtinger", "bessel-legendre"}
    order : int, optional
        N >= 0 of the Bessel-Legendre hierarchy (constant delays only).
    """
    A = np.asarray(A, dtype=float)
    Ad = np.asarray(Ad, dtype=float)
    if tau_rate == 0.0:
        N = {"jensen": 0, "wirtinger": 1}.get(method, order)
        return _constant_delay_condition(A, Ad, tau_max, N, method, order)
    if method == "jensen":
        return _jensen_rcc_condition(A, Ad, tau_max, tau_rate)
    if method == "wirtinger":
        return _wirtinger_rcc_condition(A, Ad, tau_max, tau_rate)
    raise ValueError(f"method {method!r} has no time-varying condition (tau_rate={tau_rate})")


# ----------------------------------------------------------------------------------------
# The check
# ----------------------------------------------------------------------------------------


def _certificate_matrices(
    condition: DelayCondition, certificate: Mapping[str, ArrayLike]
) -> dict[str, NDArray]:
    if not isinstance(certificate, Mapping):
        raise ValueError(
            f"certificate must be a mapping with keys {', '.join(condition.unknowns)}; "
            f"got {type(certificate).__name__}"
        )
    values = {}
    for name, (rows, cols, symmetric) in condition.unknowns.items():
        if name not in certificate:
            raise ValueError(f"certificate is missing {name!r}")
        try:
            value = np.array(certificate[name], dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"certificate[{name!r}] must be a numeric matrix") from exc
        if value.shape != (rows, cols):
            raise ValueError(
                f"certificate[{name!r}] must have shape {(rows, cols)}; got {value.shape}"
            )
        if not np.all(np.isfinite(value)):
            raise ValueError(f"certificate[{name!r}] must be finite")
        values[name] = 0.5 * (value + value.T) if symmetric else value
    return values


def inequality_matrix(inequality: MatrixInequality, certificate: Mapping[str, NDArray]) -> NDArray:
    """The symmetric matrix of one inequality at the certificate's matrices (numpy only)."""
    M = np.zeros((inequality.size, inequality.size))
    for term in inequality.terms:
        product = term.coef * (term.left.T @ certificate[term.unknown] @ term.right)
        M += product + product.T if term.he else product
    return 0.5 * (M + M.T)


@dataclass(frozen=True)
class DelayCertificateReport:
    """Verdict on a certificate of a delay-dependent condition, recomputed with numpy.

    Attributes
    ----------
    feasible : bool
        Every negative-definite inequality has a negative largest eigenvalue and every
        positive-definite one a positive smallest eigenvalue (each with a margin of 1e-10
        relative to the matrix's norm).
    max_eig : float
        The largest eigenvalue over the negative-definite inequalities (one per vertex).
    min_positive : float
        The smallest eigenvalue over the positive-definite ones.
    eigenvalues : dict
        label -> largest eigenvalue (negative-definite) or smallest (positive-definite).
    block_max_eig : dict
        label -> {block of xi: largest eigenvalue of that diagonal block}; a non-negative one
        is a violation that no coupling can repair.
    violated : list of str
        Labels of the inequalities that fail.
    """

    feasible: bool
    max_eig: float
    min_positive: float
    eigenvalues: dict[str, float]
    block_max_eig: dict[str, dict[str, float]]
    violated: list[str]

    def __str__(self) -> str:
        verdict = "satisfies" if self.feasible else "violates"
        lines = [
            f"Certificate {verdict} the condition: largest eigenvalue {self.max_eig:+.6g}, "
            f"smallest positive-side eigenvalue {self.min_positive:+.6g}"
        ]
        lines += [f"  {label}: {value:+.6g}" for label, value in self.eigenvalues.items()]
        if self.violated:
            lines.append("  violated: " + ", ".join(self.violated))
        return "\n".join(lines)


def check_delay_certificate(
    condition: DelayCondition, certificate: Mapping[str, ArrayLike]
) -> DelayCertificateReport:
    """Check every inequality of `condition` at `certificate`, with numpy eigenvalues."""
    values = _certificate_matrices(condition, certificate)
    eigenvalues, blocks, violated = {}, {}, []
    worst_negative, worst_positive = -np.inf, np.inf
    n = condition.n
    for inequality in condition.inequalities:
        M = inequality_matrix(inequality, values)
        spectrum = np.linalg.eigvalsh(M)
        margin = _DEFINITE_RTOL * max(1.0, np.linalg.norm(M, 2))
        if inequality.sense < 0:
            value = float(spectrum[-1])
            worst_negative = max(worst_negative, value)
            ok = value < -margin
            blocks[inequality.label] = {
                name: float(np.linalg.eigvalsh(M[k * n : (k + 1) * n, k * n : (k + 1) * n])[-1])
                for k, name in enumerate(inequality.blocks)
            }
        else:
            value = float(spectrum[0])
            worst_positive = min(worst_positive, value)
            ok = value > margin
        eigenvalues[inequality.label] = value
        if not ok:
            violated.append(inequality.label)
    return DelayCertificateReport(
        feasible=not violated,
        max_eig=worst_negative,
        min_positive=worst_positive,
        eigenvalues=eigenvalues,
        block_max_eig=blocks,
        violated=violated,
    )


# ----------------------------------------------------------------------------------------
# The Lyapunov-Krasovskii functional along a trajectory
# ----------------------------------------------------------------------------------------


def _gauss(a: float, b: float, pieces: int, nodes: int = 8) -> tuple[NDArray, NDArray]:
    """Composite Gauss-Legendre nodes and weights on [a, b]."""
    x, w = legendre.leggauss(nodes)
    edges = np.linspace(a, b, pieces + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    s = (mid[:, None] + half[:, None] * x[None, :]).ravel()
    weights = (half[:, None] * w[None, :]).ravel()
    return s, weights


def _integral(f_values: NDArray, weights: NDArray) -> NDArray:
    return np.tensordot(weights, f_values, axes=(0, 0))


def functional_value(
    condition: DelayCondition,
    certificate: Mapping[str, ArrayLike],
    x: Callable[[NDArray], NDArray],
    xdot: Callable[[NDArray], NDArray],
    t: float,
    tau: float,
    pieces: int = 64,
) -> float:
    """The Lyapunov-Krasovskii functional (A3), (A8) or (A8) with (A12) of `condition` at `t`.

    Parameters
    ----------
    condition : DelayCondition
    certificate : mapping
        The unknowns (P, S, R and, for time-varying delays, Q).
    x, xdot : callable
        ``x(s)`` and ``x'(s)`` for an array of times s in [t - h, t], returning shape
        ``(len(s), n)``.
    t : float
        The time; the functional reads the trajectory on [t - h, t].
    tau : float
        The delay tau(t) (only read by the time-varying functionals).
    pieces : int
        Subintervals of the composite Gauss-Legendre rule.
    """
    values = _certificate_matrices(condition, certificate)
    h = condition.tau_max
    s, w = _gauss(t - h, t, pieces)
    xs, dxs = x(s), xdot(s)
    x_now = x(np.array([t]))[0]
    S, R = values["S"], values["R"]
    V = float(_integral(np.einsum("ki,ij,kj->k", xs, S, xs), w))
    V += h * float(_integral((s - t + h) * np.einsum("ki,ij,kj->k", dxs, R, dxs), w))
    if condition.tau_rate == 0.0:
        N = (condition.unknowns["P"][0] // condition.n) - 1
        # hOmega_k = int_{t-h}^t L_k(s - t) x(s) ds, L_k(u) = P_k(2u/h + 1), as in (A4).
        u = 2 * (s - t) / h + 1
        moments = [
            _integral(legendre.legval(u, np.eye(k + 1)[k])[:, None] * xs, w) for k in range(N)
        ]
        z = np.concatenate([x_now, *moments])
    else:
        s1, w1 = _gauss(t - tau, t, pieces)
        s2, w2 = _gauss(t - h, t - tau, pieces)
        first, second = _integral(x(s1), w1), _integral(x(s2), w2)
        if condition.method == "jensen":
            z = x_now
        elif condition.tau_rate is None:
            z = np.concatenate([x_now, first + second])
        else:
            z = np.concatenate([x_now, first, second])
        if "Q" in values:
            x1 = x(s1)
            V += float(_integral(np.einsum("ki,ij,kj->k", x1, values["Q"], x1), w1))
    return float(z @ values["P"] @ z) + V
