"""Benchmark: max_delay (bisection on tau_max of the delay-dependent LMI (S11)).

Two systems: the classic plant of issue 10 (n = 2) with a harmonic disturbance at 1 rad/s, and a
10-state system made of five such plants whose actuated states are coupled weakly through A
(seeded; the unactuated x1 rows are left alone, so that every block keeps a finite certifiable
delay), with m = 5 inputs and a shared harmonic exosystem. Each run reports the certified
bound, the number of LMI solves (the scalar search included) and the wall time; the medians over
the repeats are printed.

Run:  python benchmarks/bench_max_delay.py [--repeats 1] [--cap 10] [--tol 0.05] [--modes fixed]
      [--strategies bisection warm]   (with PYTHONPATH at the checkout to bench it)

Both strategies run with observer_decay=0 (the margin of (S11) alone); the search mode's
"bisection" row still benefits from the rho-only search on these plants without uncertainty
(benchmarks/bench_fewer_solves.py restores the two-scalar search for the "before" figures).

The search mode on the 10-state system takes several minutes a run on a 2-core machine.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.linalg import block_diag

import dobc_control as dc
from dobc_control.examples import bounded_delay

CLASSIC_A, CLASSIC_AD, CLASSIC_B = bounded_delay.A, bounded_delay.AD, bounded_delay.B


def classic():
    return bounded_delay.plant(), bounded_delay.exosystem()


def ten_states(seed: int = 0):
    rng = np.random.default_rng(seed)
    coupling = 0.02 * rng.standard_normal((10, 10))
    coupling[::2] = 0.0  # x1 of each block: -x1(t - tau) - x2(t - tau) only, as in the classic
    A = block_diag(*[CLASSIC_A] * 5) + coupling
    Ad = block_diag(*[CLASSIC_AD] * 5)
    B = block_diag(*[CLASSIC_B] * 5)
    V = rng.standard_normal((5, 2))
    plant = dc.UncertainDelaySystem(A, B, Ad=Ad, tau_max=1.0, tau_rate=0.2)
    return plant, dc.ExosystemDisturbance(bounded_delay.W, V)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--cap", type=float, default=10.0)
    parser.add_argument("--tol", type=float, default=0.05)
    parser.add_argument(
        "--modes",
        nargs="+",
        default=["fixed", "search"],
        choices=["fixed", "search"],
        help="fixed: the scalars of a design at tau_max = 1, one solve a step; search: the "
        "scalar search at every step",
    )
    parser.add_argument(
        "--strategies",
        nargs="+",
        default=["bisection", "warm"],
        choices=["bisection", "warm"],
        help="max_delay's strategy= (bisection: the whole search at every point; warm: the "
        "scalars reused and the bracket from the delay margin), printed side by side",
    )
    args = parser.parse_args()
    for name, (plant, exo) in (("classic (n=2)", classic()), ("coupled (n=10)", ten_states())):
        scalars = dc.dobc_design(plant, exo, method="delay-dependent", observer_decay=0.0).scalars
        for mode in args.modes:
            for strategy in args.strategies:
                extra = {"scalars": scalars} if mode == "fixed" else {}
                times, solves, bounds = [], [], []
                for _ in range(args.repeats):
                    start = time.perf_counter()
                    result = dc.max_delay(
                        plant,
                        exo,
                        tau_cap=args.cap,
                        tol=args.tol,
                        strategy=strategy,
                        observer_decay=0.0,
                        progress=False,
                        **extra,
                    )
                    times.append(time.perf_counter() - start)
                    solves.append(result.lmi_solves)
                    bounds.append(result.value)
                print(
                    f"{name:15s} {mode:6s} {strategy:9s} tau_max certified "
                    f"{statistics.median(bounds):.4g} (cap {args.cap:g}, tol {args.tol:g}); "
                    f"LMI solves {statistics.median(solves):.0f}; "
                    f"median time {statistics.median(times):.2f} s over {args.repeats} runs"
                )


if __name__ == "__main__":
    main()
