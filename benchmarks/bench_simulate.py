"""Benchmark: simulate() on the paper's closed loop against solve_ivp on the delay-free loop.

The paper's loop (9 states, 20 s, tau(t) = 0.5 + 0.5 sin t, F(t) as printed, the printed gains,
output on 2001 points). Measured side by side in one run, medians of several:

* ``simulate`` at rtol 1e-6 (atol 1e-9), the library's defaults;
* ``scipy.integrate.solve_ivp`` (RK45) on the same loop with x(t - tau) replaced by x(t), at the
  same tolerances: the speed to beat;
* accuracy: ``simulate`` at rtol 1e-6 and 1e-8 against a reference, the fixed-step RK4 method of
  steps of ``tests/reference_dde.py`` (h = 2.5e-4, breakpoints on the grid), itself checked
  against ``simulate`` at rtol 1e-12;
* Monte Carlo: 64 traces in vectorised batches against 16 single simulations.

Run:  python benchmarks/bench_simulate.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import dobc_control as dc
from dobc_control.examples import fighter
from dobc_control.simulate import closed_loop

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference_dde import delay_breakpoints, paper_closed_loop, rk4_method_of_steps

T = 20.0
T_EVAL = np.linspace(0.0, T, 2001)
INITIAL = {"x0": fighter.X0, "xi0": fighter.XI0, "xi_hat0": fighter.XI_HAT0}


def _median(call, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    plant, exo = fighter.plant(), fighter.exosystem()
    design = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)

    def ours(rtol=1e-6, atol=1e-9):
        return dc.simulate(plant, exo, design, T, t_eval=T_EVAL, rtol=rtol, atol=atol, **INITIAL)

    loop = closed_loop(plant, exo, design)
    rhs = loop.rhs()
    z0 = np.concatenate([fighter.X0, fighter.XI0, fighter.XI_HAT0 + fighter.L_PRINTED @ fighter.X0])

    def delay_free(t, z):
        return rhs(t, z, z)

    def scipy_rk45():
        return solve_ivp(delay_free, (0.0, T), z0, method="RK45", t_eval=T_EVAL, rtol=1e-6,
                         atol=1e-9)

    ours()
    scipy_rk45()
    t_ours = _median(ours, args.repeats)
    t_scipy = _median(scipy_rk45, args.repeats)
    print("Paper loop, 9 states, 20 s, 2001 outputs, rtol 1e-6 / atol 1e-9 (medians of "
          f"{args.repeats}):")
    print(f"  simulate (with delay tau(t))          {1e3 * t_ours:8.1f} ms")
    print(f"  solve_ivp RK45 (delay removed)        {1e3 * t_scipy:8.1f} ms")
    print(f"  ratio simulate / solve_ivp            {t_ours / t_scipy:8.2f}")

    reference_loop = paper_closed_loop(tf=T)
    breaks = delay_breakpoints(reference_loop.tau, 0.0, T, order=4)
    start = time.perf_counter()
    _, z_rk4 = rk4_method_of_steps(reference_loop.rhs, reference_loop.t_span, reference_loop.z0,
                                   reference_loop.tau, 2.5e-4, T_EVAL, breaks)
    t_ref = time.perf_counter() - start
    z_tight = ours(1e-12, 1e-15).states
    print(f"Reference RK4 method of steps, h = 2.5e-4: {t_ref:.1f} s; it differs from simulate "
          f"at rtol 1e-12 by {np.abs(z_rk4 - z_tight).max():.2e}")
    for rtol, atol in ((1e-6, 1e-9), (1e-8, 1e-11)):
        err = np.abs(ours(rtol, atol).states - z_rk4).max()
        print(f"  simulate at rtol {rtol:.0e}: max |z - z_ref| = {err:.2e}")

    kw = {"x0": fighter.X0, "xi0": fighter.XI0, "dhat0": fighter.D_HAT0}

    def campaign():
        return dc.monte_carlo(plant, exo, design, 64, seed=0, progress=False, T=T, **kw)

    def sixteen():
        for _ in range(16):
            dc.simulate(plant, exo, design, T, **kw)

    t_mc = _median(campaign, max(1, args.repeats // 3))
    t_16 = _median(sixteen, max(1, args.repeats // 3))
    print(f"Monte Carlo, 64 traces (32 smooth + 32 extreme, batches of 64): {t_mc:.2f} s; "
          f"16 single simulations: {t_16:.2f} s; ratio {t_mc / t_16:.2f} (target <= 1)")


if __name__ == "__main__":
    main()
