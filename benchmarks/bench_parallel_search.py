"""Benchmark: the alpha search of Remark 2, serial against a process pool, on a 10-state plant.

``dobc_design(plant, exo, alpha="search", observer_decay=0.0)`` (the search alone: the automatic
observer decay's few solves stay serial) without an executor and with a ProcessPoolExecutor of
`--workers` workers, on bench_design's random plant of `--n` states. The two calls alternate
(serial, parallel, serial, ...) so that drift in the machine's load falls on both alike; the
pool is started and warmed (each worker solves (14) once) before the clock starts, as a session
that reuses its pool would. Prints each pair, the medians, the median of the per-pair ratios
parallel / serial, the solves and rounds of each search, the load average before and after, and
checks that both return the same alpha and level. ``--margins`` adds uncertainty_margin the
same way.

Run:  python benchmarks/bench_parallel_search.py [--n 10] [--repeats 3] [--workers 2] [--margins]
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one solve a core: BLAS threads would only contend

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

from bench_design import random_case  # noqa: E402

import dobc_control as dc  # noqa: E402
from dobc_control.analysis.robustness import uncertainty_margin  # noqa: E402
from dobc_control.parallel import process_pool  # noqa: E402


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} on {os.cpu_count()} cores"


def _warm(plant, exo) -> float:
    """One solve of (14) in a worker: imports and first-call costs paid before timing."""
    return dc.dobc_design(plant, exo, observer_decay=0.0).solver["time"]


def _compare(label, serial, parallel, summary, repeats) -> None:
    times = {"serial": [], "parallel": []}
    ratios = []
    results = {}
    for pair in range(repeats):
        for name, call in (("serial", serial), ("parallel", parallel)):
            start = time.perf_counter()
            results[name] = call()
            times[name].append(time.perf_counter() - start)
        ratios.append(times["parallel"][-1] / times["serial"][-1])
        same = summary(results["serial"], add_counts=False) == summary(
            results["parallel"], add_counts=False
        )
        print(
            f"  pair {pair + 1}: serial {times['serial'][-1]:7.2f} s, parallel "
            f"{times['parallel'][-1]:7.2f} s, ratio {ratios[-1]:.3f}, same result: {same} "
            f"({_load()})"
        )
    serial_median, parallel_median = (statistics.median(times[k]) for k in times)
    print(
        f"{label}: median serial {serial_median:.2f} s, median parallel {parallel_median:.2f} s, "
        f"median ratio {statistics.median(ratios):.3f}"
    )
    print(f"  serial:   {summary(results['serial'])}")
    print(f"  parallel: {summary(results['parallel'])}")


def _search_summary(design, add_counts=True):
    log = design.solver["search"]
    counts = (
        f", {log['solves']} solves in {log['rounds']} rounds, {log['solve_seconds']:.1f} s of "
        f"solves summed over the workers ({log['solve_seconds'] / log['solves']:.2f} s a solve)"
        if add_counts
        else ""
    )
    return f"alpha {design.alpha}, level t {design.solver['t']!r}{counts}"


def _margin_summary(result, add_counts=True):
    counts = f", {result.solves} solves in {result.rounds} rounds" if add_counts else ""
    return f"bracket {result.bracket}{counts}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10)
    parser.add_argument("--seed", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--margins", action="store_true")
    args = parser.parse_args()
    warnings.simplefilter("ignore", dc.SlowObserverWarning)
    plant, exo = random_case(args.n, seed=args.seed)
    print(f"random plant n={args.n} (seed {args.seed}), {args.workers} workers; {_load()}")
    # Not a forked pool: the serial runs start Clarabel's threads here, which a fork would inherit.
    with process_pool(args.workers) as pool:
        warm = [pool.submit(_warm, plant, exo) for _ in range(args.workers)]
        print(f"one solve of (14) in each worker: {[f'{f.result():.2f} s' for f in warm]}")

        def search(executor=None):
            return dc.dobc_design(plant, exo, alpha="search", observer_decay=0.0, executor=executor)

        _compare("alpha search", search, lambda: search(pool), _search_summary, args.repeats)
        if args.margins:

            def margin(executor=None):
                return uncertainty_margin(plant, exo, s_max=10.0, tol=1e-2, executor=executor)

            _compare(
                "uncertainty margin", margin, lambda: margin(pool), _margin_summary, args.repeats
            )
    print(f"done; {_load()}")


if __name__ == "__main__":
    main()
