"""Characteristic roots and delay margins, checked against independent references.

References used here and not computed by the code under test:

* Lambert W roots of scalar equations, ``s = a + W_m(b tau e^{-a tau}) / tau``.
* The closed-form delay margin of the scalar equation, ``arccos(-a/b) / sqrt(b^2 - a^2)``.
* Crossing frequencies and directions of ``s^2 + c s + w0^2 + k e^{-s tau}`` from the
  quadratic ``F(y) = (w0^2 - y)^2 + c^2 y - k^2`` in ``y = omega^2`` (Cooke and van den
  Driessche): a crossing at a simple root ``y`` moves right when ``F'(y) > 0``.
* The argument principle: the number of zeros of ``det(s I - A - Ad e^{-s tau})`` in the
  right half-plane from the winding number along a box that contains them all.
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.special import lambertw

from dobc_control.analysis import (
    delay_margin,
    rightmost_roots,
    spectral_abscissa,
    stable_delay_intervals,
)

# The classic benchmark x' = A x + Ad x(t - tau) of the delay-system literature.
A_BENCH = np.array([[-2.0, 0.0], [0.0, -0.9]])
AD_BENCH = np.array([[-1.0, 0.0], [-1.0, -1.0]])


# ----------------------------------------------------------------------------------------
# Independent references
# ----------------------------------------------------------------------------------------


def sort_roots(r: np.ndarray) -> np.ndarray:
    """The documented order: real part descending, then imaginary part descending."""
    r = np.asarray(r, dtype=complex)
    return r[np.lexsort((-r.imag, -r.real))]


def lambert_roots(a: float, b: float, tau: float, branches: int = 40) -> np.ndarray:
    """Roots of s - a - b e^{-s tau} = 0 from the branches of the Lambert W function.

    s = a + W_m(x) / tau with x = b tau e^{-a tau}.  When x would overflow (a fast mode,
    a tau << 0) the branches are computed from log x instead: W_m(x) solves
    w + log w = log x + 2 pi j m, by Newton's method from the asymptotic series.
    """
    if -a * tau < 300.0:
        x = b * tau * math.exp(-a * tau)
        w = np.array([lambertw(x, m) for m in range(-branches, branches)])
    else:
        log_x = complex(np.log(complex(b * tau))) - a * tau
        w = []
        for m in range(-branches, branches):
            L = log_x + 2j * math.pi * m
            wm = L - np.log(L)
            for _ in range(50):
                step = (wm + np.log(wm) - L) / (1.0 + 1.0 / wm)
                wm -= step
                if abs(step) < 1e-15 * abs(wm):
                    break
            w.append(wm)
        w = np.array(w)
    r = a + w / tau
    # Exact conjugate symmetry, so that ties in the real part are broken as documented.
    r = np.where(np.abs(r.imag) <= 1e-13 * (1.0 + np.abs(r)), r.real + 0j, r)
    upper = r[r.imag >= 0.0]
    return sort_roots(np.concatenate([upper, np.conj(upper[upper.imag > 0.0])]))


def char_det(A: np.ndarray, Ad: np.ndarray, tau: float, s: np.ndarray) -> np.ndarray:
    n = A.shape[0]
    s = np.asarray(s, dtype=complex)
    M = s[:, None, None] * np.eye(n) - A - np.exp(-s * tau)[:, None, None] * Ad
    return np.linalg.det(M)


def rhp_zero_count(A: np.ndarray, Ad: np.ndarray, tau: float) -> int:
    """Zeros of det Delta in Re s > 0 by the argument principle.

    Every such zero satisfies |s| <= ||A|| + ||Ad||, so a box slightly larger contains
    them all; the winding number of det Delta along its boundary counts them.
    """
    A, Ad = np.atleast_2d(A).astype(float), np.atleast_2d(Ad).astype(float)
    R = np.linalg.norm(A, 2) + np.linalg.norm(Ad, 2) + 1.0
    m = 5000
    while True:
        t = np.linspace(0.0, 1.0, m, endpoint=False)
        # Up the imaginary axis, right along the top, down, and back left: clockwise
        # around the box, so the winding number counts the zeros negatively.
        path = np.concatenate(
            [1j * R * (2 * t - 1), R * t + 1j * R, R + 1j * R * (1 - 2 * t), R * (1 - t) - 1j * R]
        )
        f = char_det(A, Ad, tau, np.append(path, path[0]))
        dphase = np.diff(np.unwrap(np.angle(f)))
        if np.max(np.abs(dphase)) < 0.5:
            return round(-dphase.sum() / (2 * math.pi))
        # A zero close to the contour: sample more finely.
        m *= 4
        assert m <= 400000, "a zero lies on the contour"


def oscillator(c: float, w0: float, k: float) -> tuple[np.ndarray, np.ndarray]:
    """State-space form of x'' + c x' + w0^2 x + k x(t - tau) = 0."""
    return np.array([[0.0, 1.0], [-(w0**2), -c]]), np.array([[0.0, 0.0], [-k, 0.0]])


def oscillator_intervals(c: float, w0: float, k: float, tau_max: float) -> list[tuple]:
    """Stability intervals of x'' + c x' + w0^2 x + k x(t - tau) = 0 by hand analysis.

    At s = j omega: cos(omega tau) = (omega^2 - w0^2) / k and sin(omega tau) = c omega / k,
    so y = omega^2 solves F(y) = y^2 + (c^2 - 2 w0^2) y + w0^4 - k^2 = 0, and the pair of
    roots moves into the right half-plane when F'(y) > 0.
    """
    p, q = c * c - 2 * w0**2, w0**4 - k * k
    disc = p * p - 4 * q
    ys = [] if disc < 0 else [(-p + sg * math.sqrt(disc)) / 2 for sg in (1, -1)]
    events = []
    for y in ys:
        if y <= 0:
            continue
        w = math.sqrt(y)
        theta = math.atan2(c * w / k, (y - w0**2) / k) % (2 * math.pi)
        direction = 2 if 2 * y + p > 0 else -2
        m = 0
        while (theta + 2 * math.pi * m) / w <= tau_max:
            events.append(((theta + 2 * math.pi * m) / w, direction))
            m += 1
    events.sort()
    # Roots of s^2 + c s + w0^2 + k in the right half-plane at tau = 0.
    unstable = int(np.sum(np.roots([1.0, c, w0**2 + k]).real > 0))
    bounds, counts = [0.0], []
    for tau_c, d in events:
        counts.append(unstable)
        bounds.append(tau_c)
        unstable += d
    counts.append(unstable)
    bounds.append(tau_max)
    return [(lo, hi) for lo, hi, u in zip(bounds[:-1], bounds[1:], counts, strict=False) if u == 0]


def relative_residual(A, Ad, tau, s) -> float:
    """sigma_min(Delta(s)) / ||Delta(s)||_2."""
    A, Ad = np.atleast_2d(A).astype(float), np.atleast_2d(Ad).astype(float)
    D = s * np.eye(A.shape[0]) - A - np.exp(-s * tau) * Ad
    sv = np.linalg.svd(D, compute_uv=False)
    return sv[-1] / sv[0]


def assert_intervals_close(got, expected, atol=1e-9):
    assert len(got) == len(expected), (got, expected)
    for (lo, hi), (elo, ehi) in zip(got, expected, strict=False):
        assert lo == pytest.approx(elo, abs=atol) and hi == pytest.approx(ehi, abs=atol)


# ----------------------------------------------------------------------------------------
# The 2-state benchmark
# ----------------------------------------------------------------------------------------


def test_benchmark_delay_margin():
    tau_star = delay_margin(A_BENCH, AD_BENCH)
    assert tau_star == pytest.approx(6.172581, abs=5e-7)
    # det Delta factors into s + 2 + e^{-s tau} and s + 0.9 + e^{-s tau}; only the second
    # can cross, at omega = sqrt(1 - 0.81), with the closed-form delay below.
    assert tau_star == pytest.approx(math.acos(-0.9) / math.sqrt(0.19), rel=1e-12)


def test_benchmark_crossing_frequency():
    tau_star = delay_margin(A_BENCH, AD_BENCH)
    roots = rightmost_roots(A_BENCH, AD_BENCH, tau_star, k=2)
    np.testing.assert_allclose(roots, [1j * math.sqrt(0.19), -1j * math.sqrt(0.19)], atol=1e-9)


def test_benchmark_roots_at_unit_delay():
    roots = rightmost_roots(A_BENCH, AD_BENCH, 1.0, k=6)
    np.testing.assert_allclose(roots[:2], [-0.577745 + 1.752634j, -0.577745 - 1.752634j], atol=1e-6)
    ref = sort_roots(
        np.concatenate([lambert_roots(-2.0, -1.0, 1.0), lambert_roots(-0.9, -1.0, 1.0)])
    )
    np.testing.assert_allclose(roots, ref[:6], rtol=1e-12, atol=1e-12)


def test_benchmark_intervals():
    got = stable_delay_intervals(A_BENCH, AD_BENCH, 20.0)
    assert_intervals_close(got, [(0.0, math.acos(-0.9) / math.sqrt(0.19))])


# ----------------------------------------------------------------------------------------
# Scalar equations: Lambert W and the closed-form margin
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("a", "b", "tau"),
    [
        (0.0, -1.0, 1.0),
        (0.0, -2.0, 0.5),
        (0.0, 1.0, 1.0),
        (0.0, -0.2, 7.0),
        (0.0, -1.0, 20.0),
        (-1.0, -3.0, 2.0),
        (0.5, -2.0, 1.0),
        (-1.0, 0.5, 3.0),
        (-5.0, 1.0, 0.01),
        (-3.0, 2.5, 10.0),
    ],
)
def test_scalar_roots_match_lambert_w(a, b, tau):
    roots = rightmost_roots(a, b, tau, k=10)
    ref = lambert_roots(a, b, tau)[:10]
    np.testing.assert_allclose(roots, ref, rtol=1e-11, atol=1e-12)
    assert spectral_abscissa(a, b, tau) == pytest.approx(ref[0].real, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize(("a", "b"), [(-0.9, -1.0), (0.0, -1.0), (0.5, -2.0), (-1.0, -5.0)])
def test_scalar_delay_margin_closed_form(a, b):
    tau_star = math.acos(-a / b) / math.sqrt(b * b - a * a)
    assert delay_margin(a, b) == pytest.approx(tau_star, rel=1e-12)
    # A scalar equation that loses stability never regains it.
    assert_intervals_close(stable_delay_intervals(a, b, 5 * tau_star), [(0.0, tau_star)])


@pytest.mark.parametrize(("a", "b"), [(-2.0, -1.0), (-2.0, 1.5), (-1.0, 0.0)])
def test_scalar_delay_independent_stability(a, b):
    assert delay_margin(a, b) == math.inf
    assert stable_delay_intervals(a, b, 50.0) == [(0.0, 50.0)]


# Two decoupled scalar equations x_i' = a_i x_i + b_i x_i(t - tau), both able to cross:
# the block-diagonal system's first crossing is the smaller closed-form margin.
TWO_FREQUENCIES = [(-1.0, -2.0), (-0.5, -4.0)]


def scalar_margin(a: float, b: float) -> tuple[float, float]:
    """Closed-form margin arccos(-a/b) / sqrt(b^2 - a^2) and frequency sqrt(b^2 - a^2)."""
    omega = math.sqrt(b * b - a * a)
    return math.acos(-a / b) / omega, omega


@pytest.mark.parametrize("order", [(0, 1), (1, 0)], ids=["slow-first", "fast-first"])
def test_two_frequency_delay_margin_is_the_smaller_closed_form(order):
    (a1, b1), (a2, b2) = (TWO_FREQUENCIES[i] for i in order)
    A, Ad = np.diag([a1, a2]), np.diag([b1, b2])
    (h1, w1), (h2, w2) = scalar_margin(a1, b1), scalar_margin(a2, b2)
    assert abs(h1 - h2) > 0.1 and abs(w1 - w2) > 1.0  # two distinct crossings
    first, w_first = min((h1, w1), (h2, w2))
    later, w_later = max((h1, w1), (h2, w2))
    assert delay_margin(A, Ad) == pytest.approx(first, rel=1e-12)
    assert delay_margin(A, Ad, tau_max=0.9 * first) == math.inf
    # Each subsystem stays unstable once it has crossed, so stability is lost for good.
    assert_intervals_close(stable_delay_intervals(A, Ad, 5.0 * later), [(0.0, first)])
    # The crossing frequencies: j w on the axis at each subsystem's own margin.
    at_first = rightmost_roots(A, Ad, first, k=2)
    np.testing.assert_allclose(at_first, [1j * w_first, -1j * w_first], atol=1e-9)
    at_later = rightmost_roots(A, Ad, later, k=6)
    assert np.min(np.abs(at_later - 1j * w_later)) < 1e-9
    assert at_later[0].real > 0  # the first subsystem is unstable by then


def test_two_frequency_margin_survives_a_coupling_change_of_basis():
    """T^-1 diag(..) T couples the states but keeps the characteristic roots and margins."""
    (a1, b1), (a2, b2) = TWO_FREQUENCIES
    T = np.array([[1.0, 0.7], [-0.4, 1.3]])
    Ti = np.linalg.inv(T)
    A, Ad = Ti @ np.diag([a1, a2]) @ T, Ti @ np.diag([b1, b2]) @ T
    first = min(scalar_margin(a1, b1)[0], scalar_margin(a2, b2)[0])
    assert delay_margin(A, Ad) == pytest.approx(first, rel=1e-10)
    assert_intervals_close(stable_delay_intervals(A, Ad, 3.0), [(0.0, first)])


def test_delay_margin_tau_max_truncates():
    assert delay_margin(A_BENCH, AD_BENCH, tau_max=5.0) == math.inf
    assert delay_margin(A_BENCH, AD_BENCH, tau_max=7.0) == pytest.approx(6.172581, abs=5e-7)


# ----------------------------------------------------------------------------------------
# Stability switches and delay-induced stability
# ----------------------------------------------------------------------------------------

OSCILLATORS = [
    # stable, unstable, stable, unstable (two switches back to stability)
    (0.05, 1.0, 0.3, 15.0),
    (0.1, 1.0, 0.5, 15.0),
    # unstable at tau = 0 (negative damping), stabilised by the delay
    (-0.1, 1.0, 0.5, 10.0),
    (-0.1, 1.0, -0.5, 10.0),
    # delay-independent stability (|k| < F-root free)
    (1.0, 1.0, 0.2, 20.0),
]


@pytest.mark.parametrize(("c", "w0", "k", "tau_max"), OSCILLATORS)
def test_oscillator_intervals_match_hand_analysis(c, w0, k, tau_max):
    A, Ad = oscillator(c, w0, k)
    got = stable_delay_intervals(A, Ad, tau_max)
    assert_intervals_close(got, oscillator_intervals(c, w0, k, tau_max))


def test_stability_switches_present():
    A, Ad = oscillator(0.05, 1.0, 0.3)
    got = stable_delay_intervals(A, Ad, 15.0)
    assert len(got) == 3 and got[0][0] == 0.0


@pytest.mark.parametrize(("c", "w0", "k", "tau_max"), OSCILLATORS[:4])
def test_oscillator_intervals_argument_principle(c, w0, k, tau_max):
    """Mid-points and quarter-points of every piece, counted by the argument principle."""
    A, Ad = oscillator(c, w0, k)
    got = stable_delay_intervals(A, Ad, tau_max)
    edges = sorted({0.0, tau_max, *(e for iv in got for e in iv)})
    for lo, hi in itertools.pairwise(edges):
        for frac in (0.25, 0.5, 0.75):
            tau = lo + frac * (hi - lo)
            inside = any(a < tau < b for a, b in got)
            assert (rhp_zero_count(A, Ad, tau) == 0) == inside, tau
            assert (spectral_abscissa(A, Ad, tau) < 0) == inside, tau


def test_unstable_at_zero_raises_with_pointer():
    A, Ad = oscillator(-0.1, 1.0, 0.5)
    with pytest.raises(ValueError, match="stable_delay_intervals"):
        delay_margin(A, Ad)
    got = stable_delay_intervals(A, Ad, 10.0)
    assert len(got) == 1 and got[0][0] > 0.0


def test_similarity_transform_and_identical_subsystems():
    """General (non-companion) matrices and a double crossing of two equal subsystems."""
    A1, Ad1 = oscillator(0.05, 1.0, 0.3)
    rng = np.random.default_rng(3)
    T = rng.standard_normal((4, 4)) + 3 * np.eye(4)
    A = T @ np.kron(np.eye(2), A1) @ np.linalg.inv(T)
    Ad = T @ np.kron(np.eye(2), Ad1) @ np.linalg.inv(T)
    got = stable_delay_intervals(A, Ad, 15.0)
    assert_intervals_close(got, oscillator_intervals(0.05, 1.0, 0.3, 15.0), atol=1e-8)
    r = rightmost_roots(A, Ad, 2.0, k=4)
    r1 = rightmost_roots(A1, Ad1, 2.0, k=2)
    np.testing.assert_allclose(r, np.repeat(r1, 2), atol=1e-10)


# ----------------------------------------------------------------------------------------
# Roots: residuals, tau = 0, multiplicities, delay-free systems
# ----------------------------------------------------------------------------------------


def random_system(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, n)) - 2 * np.eye(n), 0.7 * rng.standard_normal((n, n))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("tau", [0.05, 0.7, 3.0])
def test_roots_have_tiny_residual(seed, tau):
    A, Ad = random_system(seed, 2 + seed)
    roots = rightmost_roots(A, Ad, tau, k=8)
    assert roots.shape == (8,)
    for s in roots:
        assert relative_residual(A, Ad, tau, s) < 1e-8
    # Sorted, and conjugate-symmetric as the roots of a real system must be.
    np.testing.assert_array_equal(roots, sort_roots(roots))
    assert np.all(np.diff(roots.real) <= 0)


def test_tau_zero_is_eigenvalues_of_sum():
    A, Ad = random_system(7, 4)
    ev = sort_roots(np.linalg.eigvals(A + Ad))
    np.testing.assert_allclose(rightmost_roots(A, Ad, 0.0, k=4), ev, atol=1e-12)
    # tau = 0 has only n roots.
    assert rightmost_roots(A, Ad, 0.0, k=10).size == 4


def test_multiple_roots_are_repeated():
    ref = lambert_roots(-1.0, -0.5, 1.0)
    # Semisimple: three identical decoupled equations.
    np.testing.assert_allclose(
        rightmost_roots(-np.eye(3), -0.5 * np.eye(3), 1.0, k=7), np.repeat(ref, 3)[:7], atol=1e-12
    )
    # Defective: a Jordan coupling, det Delta = (s + 1 + 0.5 e^{-s})^2.
    J = np.array([[-1.0, 1.0], [0.0, -1.0]])
    np.testing.assert_allclose(
        rightmost_roots(J, -0.5 * np.eye(2), 1.0, k=6), np.repeat(ref, 2)[:6], atol=1e-10
    )


@pytest.mark.parametrize("tau", [0.05, 0.5, 2.0])
def test_stiff_decoupled_system_matches_lambert_w(tau):
    """Fast, well-damped modes (as in an observer) next to slow ones, rotated to be full."""
    a = np.array([-1.0, -0.3, -40.0, -300.0, -1000.0])
    b = np.array([-0.5, -0.6, 3.0, 2.0, 5.0])
    Q, _ = np.linalg.qr(np.random.default_rng(2).standard_normal((5, 5)))
    A, Ad = Q @ np.diag(a) @ Q.T, Q @ np.diag(b) @ Q.T
    ref = sort_roots(
        np.concatenate([lambert_roots(ai, bi, tau) for ai, bi in zip(a, b, strict=False)])
    )
    roots = rightmost_roots(A, Ad, tau, k=8)
    np.testing.assert_allclose(roots, ref[:8], rtol=1e-10, atol=1e-10)


def test_delay_free_systems():
    A = np.array([[-1.0, 1.0], [0.0, -2.0]])
    np.testing.assert_allclose(rightmost_roots(A, np.zeros((2, 2)), 1.0), [-1.0, -2.0])
    # A nilpotent coupling leaves det Delta = det(s I - A).
    np.testing.assert_allclose(rightmost_roots(A, [[0.0, 1.0], [0.0, 0.0]], 1.0), [-1.0, -2.0])
    assert delay_margin(A, np.zeros((2, 2))) == math.inf


def test_fixed_resolution():
    roots = rightmost_roots(0.0, -1.0, 1.0, k=4, n_cheb=30)
    np.testing.assert_allclose(roots, lambert_roots(0.0, -1.0, 1.0)[:4], atol=1e-12)


def test_root_at_zero_for_every_delay():
    # A + Ad singular: s = 0 is a root for every delay, never exponentially stable.
    A = np.array([[-1.0, 0.0], [0.0, -1.0]])
    Ad = np.array([[1.0, 0.0], [0.0, -0.5]])
    assert stable_delay_intervals(A, Ad, 10.0) == []
    with pytest.raises(ValueError, match="not exponentially stable"):
        delay_margin(A, Ad)


def test_constant_unstable_mode_singular_pencil():
    # Modes +1 and -1 untouched by the delay make the Kronecker pencil singular; the
    # fallback sweep must still report that the system is never stable.
    A1, Ad1 = oscillator(0.1, 1.0, 0.5)
    A = np.zeros((4, 4))
    A[:2, :2] = A1
    A[2, 2], A[3, 3] = 1.0, -1.0
    Ad = np.zeros((4, 4))
    Ad[:2, :2] = Ad1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert stable_delay_intervals(A, Ad, 10.0) == []
    assert spectral_abscissa(A, Ad, 2.0) == pytest.approx(1.0, abs=1e-12)


# ----------------------------------------------------------------------------------------
# Random systems against the argument principle
# ----------------------------------------------------------------------------------------


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
@given(
    n=st.integers(2, 4),
    seed=st.integers(0, 2**31 - 1),
    tau=st.floats(0.05, 4.0),
    shift=st.floats(0.0, 2.0),
)
def test_random_abscissa_sign_matches_argument_principle(n, seed, tau, shift):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - shift * np.eye(n)
    Ad = rng.standard_normal((n, n))
    alpha = spectral_abscissa(A, Ad, tau)
    if abs(alpha) < 1e-2:
        return  # too close to the axis for a sampled contour
    roots = rightmost_roots(A, Ad, tau, k=n + 6)
    count = rhp_zero_count(A, Ad, tau)
    assert count == int(np.sum(roots.real > 0))
    assert (alpha < 0) == (count == 0)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(n=st.integers(2, 4), seed=st.integers(0, 2**31 - 1))
def test_random_delay_margin_consistent_with_roots(n, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 2.5 * np.eye(n)
    Ad = 1.5 * rng.standard_normal((n, n))
    if np.max(np.linalg.eigvals(A + Ad).real) > -1e-2:
        with pytest.raises(ValueError):
            delay_margin(A, Ad)
        return
    tau_star = delay_margin(A, Ad)
    if math.isinf(tau_star):
        for tau in (0.5, 3.0, 10.0):
            assert spectral_abscissa(A, Ad, tau) < 0
        return
    assert spectral_abscissa(A, Ad, 0.97 * tau_star) < 0
    assert abs(spectral_abscissa(A, Ad, tau_star)) < 1e-9
    assert spectral_abscissa(A, Ad, 1.03 * tau_star) > 0
    ivs = stable_delay_intervals(A, Ad, 1.5 * tau_star)
    assert ivs[0][0] == 0.0 and ivs[0][1] == pytest.approx(tau_star, rel=1e-12)
    # Unstable from the margin up to the next stable interval, if any.
    hi = ivs[1][0] if len(ivs) > 1 else 1.5 * tau_star
    assert rhp_zero_count(A, Ad, 0.5 * (tau_star + hi)) > 0


# ----------------------------------------------------------------------------------------
# Size and speed
# ----------------------------------------------------------------------------------------


def test_nine_state_system_roots_are_accurate():
    """A 9-state system, the closed-loop size of the paper's example (timing: benchmarks/)."""
    rng = np.random.default_rng(11)
    A = rng.standard_normal((9, 9)) - 3 * np.eye(9)
    Ad = 0.5 * rng.standard_normal((9, 9))
    roots = rightmost_roots(A, Ad, 1.0)
    margin = delay_margin(A, Ad)
    assert roots.size == 6 and all(relative_residual(A, Ad, 1.0, s) < 1e-8 for s in roots)
    assert margin > 0
    if np.isfinite(margin):
        assert spectral_abscissa(A, Ad, 0.99 * margin) < 0 < spectral_abscissa(A, Ad, 1.01 * margin)
    else:
        assert spectral_abscissa(A, Ad, 50.0) < 0


# ----------------------------------------------------------------------------------------
# Invalid inputs
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("A", "Ad", "match"),
    [
        (np.ones((2, 3)), np.ones((2, 3)), "A must be a non-empty square"),
        (np.eye(2), np.eye(3), "same shape"),
        ([1.0, 2.0], [1.0, 2.0], "A must be a non-empty square"),
        (np.eye(2), [[np.nan, 0], [0, 1]], "Ad must have finite"),
        (np.eye(2) * 1j, np.eye(2), "A must have real entries"),
        ("abc", np.eye(2), "A must be a numeric square matrix"),
        (np.zeros((0, 0)), np.zeros((0, 0)), "non-empty"),
    ],
)
def test_bad_matrices(A, Ad, match):
    with pytest.raises(ValueError, match=match):
        rightmost_roots(A, Ad, 1.0)
    with pytest.raises(ValueError, match=match):
        delay_margin(A, Ad)


@pytest.mark.parametrize("tau", [-1.0, math.inf, math.nan, "1", None, [1.0]])
def test_bad_delay(tau):
    with pytest.raises(ValueError, match="tau"):
        rightmost_roots(A_BENCH, AD_BENCH, tau)
    with pytest.raises(ValueError, match="tau"):
        spectral_abscissa(A_BENCH, AD_BENCH, tau)


@pytest.mark.parametrize("k", [0, -2, 1.5, True, "3"])
def test_bad_k(k):
    with pytest.raises(ValueError, match="k must be"):
        rightmost_roots(A_BENCH, AD_BENCH, 1.0, k=k)


def test_bad_n_cheb_and_tau_max():
    with pytest.raises(ValueError, match="n_cheb"):
        rightmost_roots(A_BENCH, AD_BENCH, 1.0, n_cheb=1)
    with pytest.raises(ValueError, match="tau_max"):
        stable_delay_intervals(A_BENCH, AD_BENCH, 0.0)
    with pytest.raises(ValueError, match="tau_max"):
        stable_delay_intervals(A_BENCH, AD_BENCH, math.inf)
    with pytest.raises(ValueError, match="tau_max"):
        delay_margin(A_BENCH, AD_BENCH, tau_max=-1.0)


# ----------------------------------------------------------------------------------------
# A high-gain loop against a second discretisation written here
# ----------------------------------------------------------------------------------------

# Four lags in series with a delayed recycle, closed by a high-gain state feedback of the
# kind Theorem 1 certifies (||K|| ~ 1400, closed-loop poles at about -25, -6.3, -0.41 +- 0.11j).
# The norm bound ||Ad|| e^{-c tau} on the roots right of the sixth made the collocation hit its
# size limit here (with a "roots may be missing" warning) at tau = 2 to 4.
A_LAGS = np.array(
    [[-0.5, 0.0, 0.0, 0.0], [0.4, -0.3, 0.0, 0.0], [0.0, 0.3, -0.25, 0.0], [0.0, 0.0, 0.2, -0.2]]
)
B_LAGS = np.array([[0.5], [0.0], [0.0], [0.0]])
K_LAGS = np.array([[-62.747, -814.452, -958.740, -700.754]])
AD_LAGS = np.zeros((4, 4))
AD_LAGS[0, 3], AD_LAGS[1, 1] = -0.1, -0.05


def newton_det(A, Ad, tau, s, iters=60) -> complex | None:
    """Newton's method on det Delta(s), with (log det Delta)' = tr(Delta^-1 Delta')."""
    eye = np.eye(A.shape[0])
    for _ in range(iters):
        e = np.exp(-s * tau)
        D = s * eye - A - e * Ad
        try:
            step = 1.0 / np.trace(np.linalg.solve(D, eye + tau * e * Ad))
        except np.linalg.LinAlgError:
            return s
        s -= step
        if abs(step) <= 1e-15 * (1.0 + abs(s)):
            break
    return s if relative_residual(A, Ad, tau, s) < 1e-13 else None


def trapezoidal_roots(A, Ad, tau, h=0.04) -> np.ndarray:
    """Roots from the trapezoidal rule on the grid t_j = j h with tau = m h, then Newton.

    x_{j+1} = x_j + h/2 (A (x_{j+1} + x_j) + Ad (x_{j+1-m} + x_{j-m})) is a linear recursion
    on (x_j, ..., x_{j-m}); an eigenvalue mu of its companion matrix gives s = log(mu) / h,
    exact in e^{-s tau} = mu^{-m} and second-order accurate in s, which Newton then polishes.
    Only |s| h < 0.4 is kept, where the rule resolves e^{s t}.
    """
    n = A.shape[0]
    m = round(tau / h)
    h = tau / m
    eye = np.eye(n)
    left = np.linalg.inv(eye - 0.5 * h * A)
    T = np.zeros((n * (m + 1), n * (m + 1)))
    T[:n, :n] = left @ (eye + 0.5 * h * A)
    T[:n, n * (m - 1) : n * m] += 0.5 * h * left @ Ad
    T[:n, n * m :] += 0.5 * h * left @ Ad
    T[n:, :-n] = np.eye(n * m)
    mu = np.linalg.eigvals(T)
    mu = mu[np.abs(mu) > 1e-300]
    s0 = np.log(mu) / h
    found: list[complex] = []
    for s in s0[np.abs(s0) * h < 0.4]:
        s = newton_det(A, Ad, tau, complex(s))
        if s is not None and not any(abs(s - f) < 1e-8 * (1 + abs(f)) for f in found):
            found.append(s)
    r = np.array(found)
    r = np.where(np.abs(r.imag) < 1e-12 * (1 + np.abs(r)), r.real + 0j, r)
    return sort_roots(r)


def zeros_in_box(A, Ad, tau, re_lo, re_hi, im_hi) -> int:
    """Zeros of det Delta in (re_lo, re_hi) x (-im_hi, im_hi) by the argument principle.

    The phase of det Delta is followed along the boundary, bisecting every step where it
    turns by more than 0.3 rad, so that the winding number is counted without aliasing.
    """
    corners = np.array(
        [re_lo - 1j * im_hi, re_hi - 1j * im_hi, re_hi + 1j * im_hi, re_lo + 1j * im_hi]
    )

    def point(t: np.ndarray) -> np.ndarray:  # t in [0, 4]: the edges in turn, counterclockwise
        i = np.minimum(t.astype(int), 3)
        return corners[i] + (corners[(i + 1) % 4] - corners[i]) * (t - i)

    # Start finer than e^{-s tau} turns (tau rad per unit of Im s), so no turn is aliased.
    per_edge = max(1000, math.ceil(10 * tau * 2 * im_hi), math.ceil(10 * tau * (re_hi - re_lo)))
    t = np.linspace(0.0, 4.0, 4 * per_edge + 1)
    f = char_det(A, Ad, tau, point(t))
    for _ in range(60):
        turn = np.angle(f[1:] / f[:-1])
        wide = np.flatnonzero(np.abs(turn) > 0.3)
        if wide.size == 0:
            return round(turn.sum() / (2 * math.pi))
        mid = 0.5 * (t[wide] + t[wide + 1])
        t = np.insert(t, wide + 1, mid)
        f = np.insert(f, wide + 1, char_det(A, Ad, tau, point(mid)))
    raise AssertionError("a zero lies on the contour")


LOOPS = {
    "lags-high-gain": (A_LAGS + B_LAGS @ K_LAGS, AD_LAGS),
    "benchmark": (A_BENCH, AD_BENCH),
    "random-4": random_system(5, 4),
}


@pytest.mark.parametrize(
    ("loop", "tau"),
    [(loop, tau) for loop in LOOPS for tau in (2.0, 3.0, 4.0)] + [("benchmark", 1.0)],
)
def test_roots_match_trapezoidal_discretisation_and_none_is_missed(loop, tau):
    A, Ad = LOOPS[loop]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "roots may be missing"
        roots = rightmost_roots(A, Ad, tau, k=6)
    ref = trapezoidal_roots(A, Ad, tau)
    assert ref.size > 7
    np.testing.assert_allclose(roots, ref[:6], rtol=1e-12, atol=1e-12)
    if loop == "benchmark" and tau == 1.0:  # the values of NOTES-paper.md
        np.testing.assert_allclose(
            roots[:2], [-0.577745 + 1.752634j, -0.577745 - 1.752634j], atol=1e-6
        )
    # No root right of the sixth is missing, counted in a box that holds every root right of
    # its left edge (|s| <= ||A|| + ||Ad|| e^{-Re s tau} at a root).
    gap = np.flatnonzero(np.diff(ref.real) < -1e-6)
    edge = ref[gap[gap >= 5][0]].real if np.any(gap >= 5) else ref[-1].real
    left = 0.5 * (edge + ref[ref.real < edge - 1e-6][0].real)
    height = np.linalg.norm(A, 2) + np.linalg.norm(Ad, 2) * math.exp(-left * tau) + 1.0
    right = np.max(ref.real) + 1.0 + np.linalg.norm(A, 2) + np.linalg.norm(Ad, 2)
    assert zeros_in_box(A, Ad, tau, left, right, height) == np.count_nonzero(ref.real > left)
