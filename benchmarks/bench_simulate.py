"""Benchmark: simulate() on the paper's closed loop against solve_ivp on the delay-free loop.

The paper's loop (9 states, 20 s, tau(t) = 0.5 + 0.5 sin t, F(t) as printed, the printed gains,
output on 2001 points). Measured side by side in one run, medians of several:

* ``simulate`` at rtol 1e-6 (atol 1e-9), the library's defaults;
* ``scipy.integrate.solve_ivp`` (RK45) on the same loop with x(t - tau) replaced by x(t), at the
  same tolerances, given the very right-hand side simulate uses (solver against solver), and
  given the loop written equation by equation (``tests/reference_dde.py``, as a user would);
* accuracy: ``simulate`` at rtol 1e-6 and 1e-8 against a reference, the fixed-step RK4 method of
  steps of ``tests/reference_dde.py`` (h = 2.5e-4, breakpoints on the grid), itself checked
  against ``simulate`` at rtol 1e-12;
* the stepper's linear fast path (``LinearRHS``, which ``simulate`` uses) against its general
  path (the same right-hand side as a plain function);
* the stepper's pairs on simulate's own call (its ``LinearRHS``, same tolerances): Dormand-Prince
  5(4) (simulate's) against Tsitouras 5(4), time, evaluations and error against the reference;
* Monte Carlo (issue 13, item 2): ``monte_carlo`` of 16, 64 and 256 traces (one batch each,
  every trace with its own step sizes) against single ``simulate`` runs of the campaign's own
  traces, as "B traces cost k single simulations" and the per-trace cost, with the shared-step
  batch it replaced (``solve_dde(batch=64)``) alongside.

Run:  python benchmarks/bench_simulate.py [--repeats 7] [--monte-carlo]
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
from dobc_control.dde import solve_dde
from dobc_control.examples import fighter
from dobc_control.simulate import closed_loop

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference_dde import paper_closed_loop, paper_reference

T = 20.0
T_EVAL = np.linspace(0.0, T, 2001)
INITIAL = {"x0": fighter.X0, "xi0": fighter.XI0, "xi_hat0": fighter.XI_HAT0}


def pairs_of_methods(rhs, z0, plant, z_rk4, repeats):
    """simulate's solve_dde call with Dormand-Prince 5(4) against Tsitouras 5(4), interleaved."""
    methods = ("RK45", "TSIT5")
    for rtol, atol in ((1e-6, 1e-9), (1e-8, 1e-11)):

        def run(method, rtol=rtol, atol=atol):
            return solve_dde(rhs, (0.0, T), z0, plant.tau, method=method, rtol=rtol, atol=atol,
                             t_eval=T_EVAL, tau_max=plant.tau_max)  # fmt: skip

        sols = {m: run(m) for m in methods}
        times = {m: [] for m in methods}
        for _ in range(repeats):
            for m in methods:
                start = time.perf_counter()
                run(m)
                times[m].append(time.perf_counter() - start)
        ratio = statistics.median(
            [a / b for a, b in zip(times["TSIT5"], times["RK45"], strict=True)]
        )
        print(f"Pairs on simulate's call at rtol {rtol:.0e} (medians of {repeats}, interleaved):")
        for m in methods:
            sol = sols[m]
            print(
                f"  {m:6s} {1e3 * statistics.median(times[m]):7.1f} ms  nfev {sol.nfev:5d}  steps "
                f"{sol.naccept} + {sol.nreject} rejected  max |z - z_ref| "
                f"{np.abs(sol.y - z_rk4).max():.2e}"
            )
        print(f"  ratio TSIT5 / RK45 (median of pairs) {ratio:.2f}")


def stiff_design(plant, exo, printed, repeats):
    """The stiff fighter design (observer_decay=0.5) by each method against the printed gains.

    Time of ``simulate``; steps of the same call; accuracy of each run against the same loop
    at rtol 1e-11 (Dormand-Prince 5(4)).
    """
    stiff = dc.dobc_design(plant, exo, observer_decay=0.5)
    kw = {"t_eval": T_EVAL, "rtol": 1e-6, "atol": 1e-9, **INITIAL}
    runs = {
        "printed gains, TSIT5": (printed, "TSIT5"),
        "stiff design, TSIT5": (stiff, "TSIT5"),
        "stiff design, RK45": (stiff, "RK45"),
        "stiff design, RADAU": (stiff, "RADAU"),
        "stiff design, RADAU 3e-6": (stiff, "RADAU"),
    }
    tight_kw = {**kw, "rtol": 1e-11, "atol": 1e-14}
    tight = {id(d): dc.simulate(plant, exo, d, T, method="RK45", **tight_kw).states
             for d in (printed, stiff)}  # fmt: skip
    times = {key: [] for key in runs}
    states = {}
    for _ in range(repeats):  # interleaved
        for key, (design, method) in runs.items():
            start = time.perf_counter()
            run_kw = {**kw, "rtol": 3e-6, "atol": 3e-9} if key.endswith("3e-6") else kw
            states[key] = dc.simulate(plant, exo, design, T, method=method, **run_kw).states
            times[key].append(time.perf_counter() - start)
    base = times["printed gains, TSIT5"]
    print(
        f"Stiff design (observer_decay=0.5, max|K| {np.abs(stiff.K).max():.0f}) against the "
        f"printed gains, simulate at rtol 1e-6 (medians of {repeats}, interleaved; the last row "
        "at rtol 3e-6, where Radau's error is the printed run's):"
    )
    for key, (design, method) in runs.items():
        loop = closed_loop(plant, exo, design)
        z0 = np.concatenate([fighter.X0, fighter.XI0, fighter.XI_HAT0 + design.L @ fighter.X0])
        tol = 3e-6 if key.endswith("3e-6") else 1e-6
        sol = solve_dde(loop.rhs(), (0.0, T), z0, plant.tau, method=method, rtol=tol,
                        atol=tol * 1e-3, t_eval=T_EVAL, tau_max=plant.tau_max)  # fmt: skip
        err = np.abs(states[key] - tight[id(design)]).max()
        ratio = statistics.median([a / b for a, b in zip(times[key], base, strict=True)])
        print(
            f"  {key:26s} {1e3 * statistics.median(times[key]):7.1f} ms  ratio to printed "
            f"{ratio:5.2f}  steps {sol.naccept:5d} + {sol.nreject:3d} rejected  "
            f"max |z - z_tight| {err:.1e}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument(
        "--monte-carlo", action="store_true", help="only the Monte Carlo figures (issue 13, item 2)"
    )
    args = parser.parse_args()
    plant, exo = fighter.plant(), fighter.exosystem()
    design = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)
    if args.monte_carlo:
        monte_carlo_against_singles(plant, exo, design, args.repeats)
        return

    def ours(rtol=1e-6, atol=1e-9):
        return dc.simulate(plant, exo, design, T, t_eval=T_EVAL, rtol=rtol, atol=atol, **INITIAL)

    loop = closed_loop(plant, exo, design)
    rhs = loop.rhs()
    z0 = np.concatenate([fighter.X0, fighter.XI0, fighter.XI_HAT0 + fighter.L_PRINTED @ fighter.X0])

    def delay_free(t, z):
        return rhs(t, z, z)

    def scipy_rk45():
        return solve_ivp(
            delay_free, (0.0, T), z0, method="RK45", t_eval=T_EVAL, rtol=1e-6, atol=1e-9
        )

    reference_loop = paper_closed_loop(tf=T)

    def scipy_by_equations():
        return solve_ivp(
            lambda t, z: reference_loop.rhs(t, z, z),
            (0.0, T),
            z0,
            method="RK45",
            t_eval=T_EVAL,
            rtol=1e-6,
            atol=1e-9,
        )

    def general_path():
        return solve_dde(
            lambda t, z, zd: rhs(t, z, zd), (0.0, T), z0_past, plant.tau, t_eval=T_EVAL,
            rtol=1e-6, atol=1e-9, tau_max=plant.tau_max,
        )  # fmt: skip

    z0_past = z0
    calls = {
        "simulate": ours,
        "same": scipy_rk45,
        "equations": scipy_by_equations,
        "general": general_path,
    }
    times = {key: [] for key in calls}
    for call in calls.values():
        call()
    for _ in range(args.repeats):  # interleaved, so that drift in the load falls on all alike
        for key, call in calls.items():
            start = time.perf_counter()
            call()
            times[key].append(time.perf_counter() - start)
    med = {key: statistics.median(v) for key, v in times.items()}
    ratio = {
        key: statistics.median([a / b for a, b in zip(times["simulate"], times[key], strict=True)])
        for key in ("same", "equations", "general")
    }
    print(
        "Paper loop, 9 states, 20 s, 2001 outputs, rtol 1e-6 / atol 1e-9 (medians of "
        f"{args.repeats}, interleaved):"
    )
    print(f"  simulate (with delay tau(t))                        {1e3 * med['simulate']:8.1f} ms")
    print(
        f"  solve_ivp RK45, delay removed, simulate's own rhs   {1e3 * med['same']:8.1f} ms"
        f"   ratio simulate / it {ratio['same']:.2f}"
    )
    print(
        f"  solve_ivp RK45, delay removed, rhs by equations     {1e3 * med['equations']:8.1f} ms"
        f"   ratio simulate / it {ratio['equations']:.2f}"
    )

    print(
        f"  solve_dde, general path (plain function)            {1e3 * med['general']:8.1f} ms"
        f"   ratio simulate / it {ratio['general']:.2f}"
    )

    start = time.perf_counter()
    z_rk4 = paper_reference(T_EVAL, 2.5e-4)
    t_ref = time.perf_counter() - start
    z_tight = ours(1e-12, 1e-15).states
    print(
        f"Reference RK4 method of steps, h = 2.5e-4: {t_ref:.1f} s; it differs from simulate "
        f"at rtol 1e-12 by {np.abs(z_rk4 - z_tight).max():.2e}"
    )
    for rtol, atol in ((1e-6, 1e-9), (1e-8, 1e-11)):
        err = np.abs(ours(rtol, atol).states - z_rk4).max()
        print(f"  simulate at rtol {rtol:.0e}: max |z - z_ref| = {err:.2e}")

    pairs_of_methods(rhs, z0, plant, z_rk4, args.repeats)
    stiff_design(plant, exo, design, args.repeats)

    monte_carlo_against_singles(plant, exo, design, max(3, args.repeats // 2))


def monte_carlo_against_singles(plant, exo, design, repeats, sizes=(16, 64, 256)):
    """The issue's figure: ``monte_carlo`` of B traces (one batch of B) against single
    ``simulate`` runs of the same traces, measured side by side, interleaved.

    The denominator is the median single-run time of the campaign's own traces (16 of them,
    alternately smooth and extreme) times B: "B traces cost k single simulations".  The
    shared-step batch (``solve_dde(batch=B)`` on the same batched loop, every trace at the
    step size of the worst) is timed alongside at B = 64, as the reference it replaces.
    """
    kw = {"x0": fighter.X0, "xi0": fighter.XI0, "dhat0": fighter.D_HAT0}
    own = dc.sample_traces(plant, max(sizes), seed=0, T=T)

    def singles():
        times = []
        for sample in own[:16]:
            start = time.perf_counter()
            dc.simulate(plant.replace(tau=sample.tau, F=sample.F), exo, design, T, **kw)
            times.append(time.perf_counter() - start)
        return statistics.median(times)

    def campaign(B):
        return dc.monte_carlo(plant, exo, design, B, seed=0, progress=False, T=T,
                              batch_size=B, **kw)  # fmt: skip

    shared = shared_step_batch(plant, exo, design, own[:64], kw)
    single, batch = [], {B: [] for B in sizes}
    shared_times = []
    campaign(16)
    for _ in range(repeats):  # interleaved, so that drift in the load falls on all alike
        single.append(singles())
        for B in sizes:
            start = time.perf_counter()
            campaign(B)
            batch[B].append(time.perf_counter() - start)
        start = time.perf_counter()
        shared()
        shared_times.append(time.perf_counter() - start)
    med = statistics.median(single)
    print(
        f"Monte Carlo against single simulations of the same traces (medians of {repeats}, "
        f"interleaved; a single run of the campaign's own traces: {1e3 * med:.1f} ms):"
    )
    for B in sizes:
        k = statistics.median([b / s for b, s in zip(batch[B], single, strict=True)])
        print(
            f"  {B:3d} traces, one batch: {1e3 * statistics.median(batch[B]):7.1f} ms = "
            f"{k:5.2f} single simulations; per trace {k / B:.3f} of a single run"
        )
    k64 = statistics.median([b / s for b, s in zip(batch[64], single, strict=True)])
    k_shared = statistics.median([b / s for b, s in zip(shared_times, single, strict=True)])
    print(f"  issue 13, item 2: 64 traces cost {k64:.2f} single simulations (target: at most 4)")
    print(
        f"  the shared-step batch (solve_dde batch=64, same loop): {k_shared:.2f} single "
        "simulations"
    )


def shared_step_batch(plant, exo, design, samples, kw):
    """A callable running `samples` as one shared-step batch (``solve_dde(batch=B)``)."""
    from dobc_control.analysis import montecarlo as mc
    from dobc_control.profiles import stack_delays

    loop = mc._without_callables(closed_loop(plant, exo, design))
    z0 = mc._initial_state(loop, exo, design, kw["x0"], fighter.XI0, kw["dhat0"], None)
    rhs = mc._BatchLoopRHS(loop, [s.F for s in samples])
    tau = stack_delays([s.tau for s in samples])
    switches = sorted({float(t) for s in samples if hasattr(s.F, "switches") for t in s.F.switches})

    def run():
        return solve_dde(rhs, (0.0, T), np.tile(z0, len(samples)), tau, batch=len(samples),
                         tau_max=plant.tau_max, t_eval=T_EVAL, discontinuities=switches,
                         track_discontinuities=0)  # fmt: skip

    return run


if __name__ == "__main__":
    main()
