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

Small dense eigenvalue problems are dominated by thread start-up in a multithreaded BLAS
on a loaded machine; run with ``OPENBLAS_NUM_THREADS=1`` (or ``OMP_NUM_THREADS=1``) for
representative numbers.

Run with ``python benchmarks/bench_roots.py [--n N] [--repeats R] [--seed S]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from dobc_control.analysis import delay_margin, rightmost_roots, stable_delay_intervals
from dobc_control.analysis import roots as _roots


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _last_resolution(A: np.ndarray, Ad: np.ndarray, tau: float) -> int:
    used: list[int] = []
    original = _roots._roots_at_resolution

    def spy(A, Ad, tau, N, m):
        used.append(N)
        return original(A, Ad, tau, N, m)

    _roots._roots_at_resolution = spy
    try:
        rightmost_roots(A, Ad, tau)
    finally:
        _roots._roots_at_resolution = original
    return used[-1] if used else 0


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
        N = _last_resolution(A, Ad, tau)
        print(f"{tau:6.2f} {N:5d} {1e3 * t_roots:11.2f} {1e3 * t_int:15.2f} {res:13.2e}")


if __name__ == "__main__":
    main()
