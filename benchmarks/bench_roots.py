"""Benchmark the characteristic-root and delay-margin tools on closed-loop-sized systems.

For random ``n``-state systems ``x' = A x + Ad x(t - tau)`` (default ``n = 9``, the size
of a plant with its disturbance observer) and a few delays, the median wall time over the
repeats of

* ``rightmost_roots(A, Ad, tau)`` (six rightmost roots, adaptive resolution),
* ``delay_margin(A, Ad)`` (Kronecker-sum crossings, independent of tau),
* ``stable_delay_intervals(A, Ad, 10 tau)`` (crossings plus mid-point root checks)

is printed together with the Chebyshev resolution ``N`` that ``rightmost_roots`` ended
with and the largest relative residual ``sigma_min / sigma_max`` of the characteristic
matrix at the returned roots.

A second table puts the collocation-degree rules side by side, in the same run: the earlier
norm bound ``||Ad|| e^{-c tau}`` on the roots right of the k-th one (``NormRegion``) against
the resolvent bound now in use (``ResolventRegion``), on the random system and on a
high-gain 4-state loop (four lags in series with a delayed recycle, ``||K|| ~ 1400``) at
``tau = 2, 3, 4``: median times, their ratio, the final ``N`` of each, whether the old rule
warned that roots may be missing, and the largest difference between the two root sets.

Small dense eigenvalue problems are dominated by thread start-up in a multithreaded BLAS
on a loaded machine; run with ``OPENBLAS_NUM_THREADS=1`` (or ``OMP_NUM_THREADS=1``) for
representative numbers.

Run with ``python benchmarks/bench_roots.py [--n N] [--repeats R] [--seed S]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from collections.abc import Callable

import numpy as np

from dobc_control.analysis import delay_margin, rightmost_roots, stable_delay_intervals
from dobc_control.analysis import roots as _roots
from dobc_control.analysis._root_bounds import NormRegion, ResolventRegion

# The high-gain loop of tests/test_roots.py: four lags, a delayed recycle, ||K|| ~ 1400.
A_LAGS = np.array(
    [[-0.5, 0.0, 0.0, 0.0], [0.4, -0.3, 0.0, 0.0], [0.0, 0.3, -0.25, 0.0], [0.0, 0.0, 0.2, -0.2]]
)
B_LAGS = np.array([[0.5], [0.0], [0.0], [0.0]])
K_LAGS = np.array([[-62.747, -814.452, -958.740, -700.754]])
AD_LAGS = np.zeros((4, 4))
AD_LAGS[0, 3], AD_LAGS[1, 1] = -0.1, -0.05


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _with_rule(A: np.ndarray, Ad: np.ndarray, tau: float, rule: type) -> np.ndarray:
    """rightmost_roots(A, Ad, tau) with the disc radius of `rule` choosing the degree."""
    return _roots._rightmost(A, Ad, tau, 6, None, rule.of(A, Ad, tau))


def _last_resolution(fn: Callable[[], object]) -> int:
    used: list[int] = []
    original = _roots._roots_at_resolution

    def spy(A, Ad, tau, N, m):
        used.append(N)
        return original(A, Ad, tau, N, m)

    _roots._roots_at_resolution = spy
    try:
        fn()
    finally:
        _roots._roots_at_resolution = original
    return used[-1] if used else 0


def _compare_rules(name: str, A: np.ndarray, Ad: np.ndarray, repeats: int) -> None:
    for tau in (2.0, 3.0, 4.0):
        runs = {}
        for rule in (NormRegion, ResolventRegion):

            def call(rule=rule, tau=tau):
                return _with_rule(A, Ad, tau, rule)

            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                roots = call()
            t = _median_time(call, repeats)
            runs[rule] = (t, _last_resolution(call), bool(caught), roots)
        (t_old, n_old, warned, r_old), (t_new, n_new, _, r_new) = runs.values()
        diff = np.max(np.abs(r_old - r_new)) if r_old.shape == r_new.shape else float("nan")
        print(
            f"{name:>10} {tau:5.1f} {1e3 * t_old:10.1f} {1e3 * t_new:10.1f} "
            f"{t_old / t_new:7.1f} {n_old:6d} {n_new:6d} {'yes' if warned else 'no':>7} "
            f"{diff:10.1e}"
        )


def _residual(A: np.ndarray, Ad: np.ndarray, tau: float, s: complex) -> float:
    D = s * np.eye(A.shape[0]) - A - np.exp(-s * tau) * Ad
    sv = np.linalg.svd(D, compute_uv=False)
    return float(sv[-1] / sv[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=9, help="number of states")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    n = args.n
    A = rng.standard_normal((n, n)) - 3.0 * np.eye(n)
    Ad = 0.8 * rng.standard_normal((n, n))
    stable0 = np.max(np.linalg.eigvals(A + Ad).real) < 0

    rightmost_roots(A, Ad, 0.5)  # warm-up
    t_margin = _median_time(lambda: delay_margin(A, Ad), args.repeats) if stable0 else float("nan")
    margin = delay_margin(A, Ad) if stable0 else float("nan")
    print(f"n = {n}, delay margin = {margin:.6g}, delay_margin: {1e3 * t_margin:8.2f} ms")
    print(f"{'tau':>6} {'N':>5} {'roots [ms]':>11} {'intervals [ms]':>15} {'max residual':>13}")
    for tau in (0.1, 0.5, 1.0, 3.0):
        t_roots = _median_time(lambda tau=tau: rightmost_roots(A, Ad, tau), args.repeats)
        t_int = _median_time(
            lambda tau=tau: stable_delay_intervals(A, Ad, 10.0 * tau), max(1, args.repeats // 2)
        )
        res = max(_residual(A, Ad, tau, s) for s in rightmost_roots(A, Ad, tau))
        N = _last_resolution(lambda tau=tau: rightmost_roots(A, Ad, tau))
        print(f"{tau:6.2f} {N:5d} {1e3 * t_roots:11.2f} {1e3 * t_int:15.2f} {res:13.2e}")

    print("\nthe degree rule, before (norm bound) and after (resolvent bound), same run:")
    print(
        f"{'system':>10} {'tau':>5} {'old [ms]':>10} {'new [ms]':>10} {'ratio':>7} "
        f"{'N old':>6} {'N new':>6} {'warned':>7} {'max |diff|':>10}"
    )
    _compare_rules(f"random-{n}", A, Ad, args.repeats)
    _compare_rules("lags-4", A_LAGS + B_LAGS @ K_LAGS, AD_LAGS, args.repeats)


if __name__ == "__main__":
    main()
