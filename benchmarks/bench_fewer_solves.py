"""Benchmark: LMI solves of the searches, before and after issue 23's "fewer LMI solves".

Three waits, each run in one process with the old strategy and the new, side by side:

* ``max_delay`` on Fridman's classic plant (``examples.bounded_delay``, tau_cap 10, tol 0.01):
  before, the bisection with the two-scalar search at every point and no observer decay (the
  main branch's default); after, the warm search and the automatic observer decay;
* the delay-dependent design (scalar search and automatic observer decay) of an n-state chain
  x_i' = -2.5 x_i + x_(i-1) + x_(i+1) + 0.1 x_i(t - tau) driven at one end (``--chain``);
* the delay-dependent H-infinity design of a 6-state chain with w entering at the far end and
  z = x_1 (``--hinf``).

"Before" restores the search over both scalars of (S11) (``active_point`` of the family returns
both, as before the change), and ``strategy="bisection"`` with ``observer_decay=0`` for
``max_delay``. Printed: the certified number, the LMI solves and the median wall time of each,
and the ratios after / before.

Run:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_fewer_solves.py [--repeats 1] [--chain 12]
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time
import warnings

import numpy as np

import dobc_control as dc
from dobc_control.examples import bounded_delay
from dobc_control.lmi.delay_dependent import DelayDependent


@contextlib.contextmanager
def before():
    """The search of both scalars of (S11), as before the change."""
    saved = DelayDependent.active_point
    DelayDependent.active_point = lambda self: (0, 1)
    try:
        yield
    finally:
        DelayDependent.active_point = saved


def chain(n: int, tau_max: float = 1.0):
    A = np.diag(-2.5 * np.ones(n)) + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1)
    B = np.zeros((n, 1))
    B[0] = 1.0
    plant = dc.UncertainDelaySystem(A, B, Ad=0.1 * np.eye(n), tau_max=tau_max, tau_rate=0.5)
    return plant, dc.ExosystemDisturbance.harmonics([2.0], constant=True)


def run_max_delay(old: bool):
    plant, exo = bounded_delay.plant(), bounded_delay.exosystem()
    kw = {"strategy": "bisection", "observer_decay": 0.0} if old else {}
    result = dc.max_delay(plant, exo, progress=False, **kw)
    return result.value, result.lmi_solves + result.observer_solves


def _solves(design) -> int:
    info = design.solver
    hinf = info.get("solves")
    count = info.get("search", {}).get("solves", 0) + info.get("auto_decay", {}).get("solves", 0)
    return count + (len(hinf) if isinstance(hinf, list) else 0)


def run_chain(n: int):
    plant, exo = chain(n)
    design = dc.dobc_design(plant, exo, method="delay-dependent")
    return design.solver["t"], _solves(design)


def run_hinf(n: int):
    plant, exo = chain(n)
    Bw = np.zeros((n, 1))
    Bw[-1] = 1.0
    perf = dc.HinfPerformance(Bw=Bw, Cz=np.eye(1, n))
    design = dc.dobc_design(plant, exo, method="delay-dependent", performance=perf)
    return design.gamma, _solves(design)


def compare(name: str, run, repeats: int) -> None:
    rows = {}
    for label in ("before", "after"):
        times, values, solves = [], [], []
        for _ in range(repeats):
            with before() if label == "before" else contextlib.nullcontext():
                start = time.perf_counter()
                value, count = run(label == "before")
                times.append(time.perf_counter() - start)
            values.append(value)
            solves.append(count)
        rows[label] = (
            statistics.median(values),
            statistics.median(solves),
            statistics.median(times),
        )
        value, count, seconds = rows[label]
        print(f"{name:34s} {label:6s} value {value:10.5g}  solves {count:5.0f}  {seconds:8.2f} s")
    (v0, s0, t0), (v1, s1, t1) = rows["before"], rows["after"]
    print(f"{name:34s} ratio  value {v1 / v0:10.4f}  solves {s1 / s0:5.2f}  {t1 / t0:8.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--chain", type=int, default=12, help="states of the design's chain")
    parser.add_argument("--hinf", type=int, default=6, help="states of the H-infinity chain")
    parser.add_argument("--only", choices=["max_delay", "chain", "hinf"], nargs="+")
    args = parser.parse_args()
    only = set(args.only or ["max_delay", "chain", "hinf"])
    warnings.simplefilter("ignore", dc.SlowObserverWarning)
    if "max_delay" in only:
        compare("max_delay, Fridman's plant", run_max_delay, args.repeats)
    if "chain" in only:
        compare(
            f"delay-dependent design, chain n={args.chain}",
            lambda _: run_chain(args.chain),
            args.repeats,
        )
    if "hinf" in only:
        compare(
            f"delay-dependent H-inf, chain n={args.hinf}",
            lambda _: run_hinf(args.hinf),
            args.repeats,
        )


if __name__ == "__main__":
    main()
