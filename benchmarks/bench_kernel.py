"""Benchmark: the compiled engine (numba) against the numpy engine of the same commit.

Side by side in one run, interleaved, medians:

* ``simulate`` on the paper's loop (printed gains, 20 s, 2001 output points, the defaults),
  the whole call (realisation check, breakpoints, stepping, response);
* ``monte_carlo`` of N traces (default 1000) with the printed gains and with the README's
  default design (``dobc_design(plant, exo, alpha=(1, 1, 1, 1), observer_decay=0.5)``);
  the summaries' largest difference between the engines is printed too;
* the cold compile: ``dobc-control warmup`` in a fresh process with an empty
  ``NUMBA_CACHE_DIR`` (``--cold``), and the warm load (import of numba and the cache);
* ``python -X importtime -c "import dobc_control"``: whether numba is imported.

Run:  python benchmarks/bench_kernel.py [--repeats 5] [--traces 1000] [--cold]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import dobc_control as dc
from dobc_control.dde import kernel
from dobc_control.examples import fighter

INITIAL = {"x0": fighter.X0, "xi0": fighter.XI0, "xi_hat0": fighter.XI_HAT0}


def timed(fn, repeats):
    """Median seconds of `fn` over `repeats` calls (after one untimed call) and its result."""
    out = fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def side_by_side(name, run, repeats):
    """Both engines, interleaved; print the medians and the ratio."""
    result, times = {}, {"numpy": [], "numba": []}
    for engine in times:
        result[engine] = run(engine)
    for _ in range(repeats):
        for engine in times:
            start = time.perf_counter()
            run(engine)
            times[engine].append(time.perf_counter() - start)
    med = {e: statistics.median(t) for e, t in times.items()}
    print(
        f"{name:<42} numpy {med['numpy'] * 1e3:9.1f} ms   numba {med['numba'] * 1e3:9.1f} ms"
        f"   ratio {med['numba'] / med['numpy']:.3f}"
    )
    return result


def bench_simulate(plant, exo, design, repeats):
    te = np.linspace(0.0, 20.0, 2001)
    out = side_by_side(
        "simulate, paper's loop (20 s)",
        lambda e: dc.simulate(plant, exo, design, 20.0, t_eval=te, engine=e, **INITIAL),
        repeats,
    )
    diff = np.abs(out["numba"].states - out["numpy"].states).max()
    print(f"{'':<42} largest state difference {diff:.2e}")


def bench_monte_carlo(plant, exo, designs, traces, repeats):
    for label, design in designs.items():
        out = side_by_side(
            f"monte_carlo, {traces} traces, {label}",
            lambda e, d=design: dc.monte_carlo(
                plant, exo, d, traces, progress=False, x0=fighter.X0, xi0=fighter.XI0, engine=e
            ),
            repeats,
        )
        worst = max(
            float(np.nanmax(np.abs(out["numba"].summary[k] - out["numpy"].summary[k])))
            for k in ("peak", "settling_time", "steady_state_error")
        )
        print(f"{'':<42} largest summary difference {worst:.2e}")


def bench_compile():
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        code = "from dobc_control.dde import kernel; print(kernel.warmup())"
        for label in ("cold compile", "warm load"):
            start = time.perf_counter()
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True)  # fmt: skip
            total = time.perf_counter() - start
            print(f"{label:<42} {float(out.stdout):6.1f} s in warmup ({total:.1f} s with import)")


def bench_import():
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", "import dobc_control"],
                         capture_output=True, text=True, check=True)  # fmt: skip
    lines = out.stderr.splitlines()
    total = next(line for line in reversed(lines) if line.rstrip().endswith("dobc_control"))
    numba = any(line.rstrip().endswith("| numba") for line in lines)
    print(f"import dobc_control: {int(total.split('|')[1])} us cumulative; numba imported: {numba}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--traces", type=int, default=1000)
    parser.add_argument("--cold", action="store_true", help="measure the cold compile")
    parser.add_argument("--skip-default-design", action="store_true")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    bench_import()
    if args.cold:
        bench_compile()
    print(f"warmup in this process: {kernel.warmup():.2f} s")
    plant, exo = fighter.plant(), fighter.exosystem()
    printed = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)
    bench_simulate(plant, exo, printed, args.repeats)
    designs = {"printed gains": printed}
    if not args.skip_default_design:
        designs["default design"] = dc.dobc_design(plant, exo, alpha=(1, 1, 1, 1),
                                                   observer_decay=0.5)  # fmt: skip
    bench_monte_carlo(plant, exo, designs, args.traces, max(1, args.repeats // 5))


if __name__ == "__main__":
    main()
