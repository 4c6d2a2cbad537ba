"""Benchmark: simulate() against two other Python DDE solvers, ddeint and jitcdde.

The paper's loop (9 states, 20 s, tau(t) = 0.5 + 0.5 sin t, F(t) as printed, the printed gains,
constant past z0, output on 2001 points), solved by

* ``simulate`` at rtol 1e-6 / atol 1e-9, the library's defaults;
* ``ddeint.ddeint`` (PyPI ``ddeint``): scipy's ``ode`` (VODE, Adams, its default rtol 1e-6 /
  atol 1e-12, which ddeint does not let one change) from one output time to the next, the past
  a linear interpolant of the output points only.  Y(t) hands the right-hand side the state
  of the last output point, not the integrator's current one, so the error is set by the
  output spacing, not by the tolerances (first order in it); it is also run once on a ten
  times finer grid, compared on the reference's 2001 points, to show that;
* ``jitcdde`` (PyPI ``jitcdde``, with symengine and a C compiler): the loop written
  symbolically from the matrices of ``closed_loop`` (z' = M0 z + M1 x(t - tau) +
  Dunc F(t) (E1 x + E2 x(t - tau))), compiled to C once (setup time, reported apart),
  integrated at atol 1e-9 / rtol 1e-6.  The constant past is given with ``constant_past`` and
  the jump of the derivative at t = 0 handled with ``adjust_diff`` (``step_on_discontinuities``
  needs constant delays and refuses tau(t)); ``adjust_diff`` ends the past at t = 0, so the
  output times are the same as everyone else's.

Run time is the median of interleaved runs; the ratio is the median over the rounds of the
method's time over ``simulate``'s.  The error is max |z - z_ref| over all nine states and the
2001 output times, with z_ref the fixed-step RK4 method of steps of ``tests/reference_dde.py``
(h = 2.5e-4, breakpoints on the grid), as in ``bench_simulate.py``; its own distance to
``simulate`` at rtol 1e-12 is printed as the floor of the comparison.  ddeint and jitcdde are not
dependencies of the package: a missing one is reported as skipped, a failing one by its message.

Run:  python benchmarks/bench_other_dde.py [--repeats 5]
(needs ``pip install ddeint jitcdde`` for the two other solvers)
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

import dobc_control as dc
from dobc_control.examples import fighter
from dobc_control.profiles import DiagonalSinusoidUncertainty, SinusoidalDelay
from dobc_control.simulate import ClosedLoop, closed_loop

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference_dde import paper_reference

T = 20.0
T_EVAL = np.linspace(0.0, T, 2001)
FINE = 10  # ddeint's finer output grid: FINE times as many intervals
RTOL, ATOL = 1e-6, 1e-9
INITIAL = {"x0": fighter.X0, "xi0": fighter.XI0, "xi_hat0": fighter.XI_HAT0}


def _version(name: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return "?"


def ddeint_solver(
    rhs: Callable, tau: Callable[[float], float], z0: np.ndarray
) -> Callable[[np.ndarray], np.ndarray]:
    """``solve(tt)`` -> z at the times ``tt``, shape (9, len(tt)), by ``ddeint.ddeint``."""
    import ddeint

    def func(Y, t):
        return rhs(t, Y(t), Y(t - tau(t)))

    def history(t):
        return z0

    def solve(tt: np.ndarray) -> np.ndarray:
        return ddeint.ddeint(func, history, tt).T

    return solve


def jitcdde_solver(
    loop: ClosedLoop, tau: SinusoidalDelay, z0: np.ndarray, tau_max: float
) -> Callable[[], np.ndarray]:
    """Build and compile the loop for jitcdde; ``solve()`` -> z at ``T_EVAL``, shape (9, 2001).

    The right-hand side is written with symengine from the loop's matrices; it is checked
    against the stepper's own right-hand side at a random point before compiling.
    """
    import symengine as se
    from jitcdde import jitcdde, t, y

    F = loop.F
    if not (isinstance(F, DiagonalSinusoidUncertainty) and isinstance(tau, SinusoidalDelay)):
        raise TypeError("the symbolic loop is written for sinusoidal tau(t) and diagonal F(t)")
    N, n = loop.size, loop.n
    p, r = F.shape
    tau_sym = tau.mean + tau.amplitude * se.sin(tau.omega * t + tau.phase)
    F_sym = se.zeros(p, r)
    for i, (a, w, ph) in enumerate(zip(F.amplitudes, F.omegas, F.phases, strict=True)):
        F_sym[i, i] = a * se.sin(w * t + ph)
    z = se.Matrix(se.symbols(f"z0:{N}"))
    xd = se.Matrix(se.symbols(f"xd0:{n}"))
    x = se.Matrix(list(z)[:n])
    dz = se.Matrix(loop.M0.tolist()) * z + se.Matrix(loop.M1.tolist()) * xd
    unc = (
        se.Matrix(loop.Dunc.tolist())
        * F_sym
        * (se.Matrix(loop.E1.tolist()) * x + se.Matrix(loop.E2.tolist()) * xd)
    )
    f = [se.expand(dz[i] + (unc[i] if i < n else 0)) for i in range(N)]

    # the expressions against the stepper's right-hand side, at a random point
    rng = np.random.default_rng(1)
    t_c, z_c, zd_c = rng.uniform(0, T), rng.standard_normal(N), rng.standard_normal(N)
    check = se.Lambdify([t, *z, *xd], f)(np.concatenate(([t_c], z_c, zd_c[:n])))
    gap = np.abs(np.asarray(check, dtype=float) - loop.rhs()(t_c, z_c, zd_c)).max()
    if gap > 1e-10:
        raise AssertionError(f"symbolic right-hand side differs from simulate's by {gap:.1e}")

    # current state y(i), the delayed x as helpers (one past lookup each)
    f_y = [e.subs({z[i]: y(i) for i in range(N)}) for e in f]
    helpers = [(xd[i], y(i, t - tau_sym)) for i in range(n)]
    dde = jitcdde(f_y, helpers=helpers, n=N, max_delay=tau_max, verbose=False)
    # setuptools builds the module; run it away from this project's pyproject.toml
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as scratch:
        os.chdir(scratch)
        try:
            dde.compile_C(simplify=False)
        finally:
            os.chdir(cwd)

    def solve() -> np.ndarray:
        dde.purge_past()
        dde.constant_past(z0, time=0.0)
        dde.set_integration_parameters(atol=ATOL, rtol=RTOL)
        # zero-amplitude jump backwards over [-1e-4, 0] (1e-4 times the distance to the
        # anchor at t = -1): the anchor at t = 0 gets the slope f(0, z0, z0), and the
        # integration still starts at t = 0
        dde.adjust_diff()
        out = np.empty((N, T_EVAL.size))
        with warnings.catch_warnings():
            # an output time inside the last accepted step is interpolated in that step
            warnings.filterwarnings("ignore", message="The target time is smaller")
            for k, tk in enumerate(T_EVAL.tolist()):
                out[:, k] = dde.integrate(tk)
        return out

    return solve


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    plant, exo = fighter.plant(), fighter.exosystem()
    design = dc.ControllerObserver.from_gains(plant, exo, fighter.K_PRINTED, fighter.L_PRINTED)
    loop = closed_loop(plant, exo, design)
    rhs = loop.rhs()
    z0 = np.concatenate([fighter.X0, fighter.XI0, fighter.XI_HAT0 + fighter.L_PRINTED @ fighter.X0])

    start = time.perf_counter()
    z_rk4 = paper_reference(T_EVAL, 2.5e-4)
    t_ref = time.perf_counter() - start

    def ours(rtol=RTOL, atol=ATOL):
        resp = dc.simulate(plant, exo, design, T, t_eval=T_EVAL, rtol=rtol, atol=atol, **INITIAL)
        return resp.states

    floor = np.abs(ours(1e-12, 1e-15) - z_rk4).max()
    print(
        f"Reference: RK4 method of steps, h = 2.5e-4, {t_ref:.1f} s; it differs from simulate "
        f"at rtol 1e-12 by {floor:.2e}"
    )

    # simulate also at a looser tolerance whose error is still below jitcdde's at 1e-6: the
    # comparison at equal accuracy rather than equal tolerance
    runs: dict[str, Callable[[], np.ndarray]] = {
        "simulate": ours,
        "simulate-loose": lambda: ours(3e-5, 3e-8),
    }
    setup: dict[str, float] = {}
    notes: dict[str, str] = {}  # failures and skips, by method
    extra: list[str] = []

    try:
        import ddeint  # noqa: F401
    except ImportError:
        notes["ddeint"] = "not installed, skipped"
    else:
        try:
            solve_ddeint = ddeint_solver(rhs, plant.tau, z0)
            runs["ddeint"] = lambda: solve_ddeint(T_EVAL)
        except Exception as exc:
            notes["ddeint"] = f"failed: {type(exc).__name__}: {exc}"

    try:
        import jitcdde  # noqa: F401
        import symengine  # noqa: F401
    except ImportError:
        notes["jitcdde"] = "not installed, skipped"
    else:
        try:
            start = time.perf_counter()
            solve_jitcdde = jitcdde_solver(loop, plant.tau, z0, plant.tau_max)
            setup["jitcdde"] = time.perf_counter() - start
            runs["jitcdde"] = solve_jitcdde
        except Exception as exc:
            notes["jitcdde"] = f"failed: {type(exc).__name__}: {exc}"

    error: dict[str, float] = {}
    for key in list(runs):  # first run: warm-up and the error
        try:
            z = runs[key]()
            error[key] = float(np.abs(z - z_rk4).max())
        except Exception as exc:
            if key == "simulate":
                raise
            notes[key] = f"failed: {type(exc).__name__}: {exc}"
            del runs[key]

    times: dict[str, list[float]] = {key: [] for key in runs}
    for _ in range(args.repeats):  # interleaved, so that drift in the load falls on all alike
        for key, call in list(runs.items()):
            start = time.perf_counter()
            try:
                call()
            except Exception as exc:
                if key == "simulate":
                    raise
                notes[key] = f"failed: {type(exc).__name__}: {exc}"
                del runs[key], times[key]
                continue
            times[key].append(time.perf_counter() - start)
    med = {key: statistics.median(v) for key, v in times.items()}
    ratio = {
        key: statistics.median([a / b for a, b in zip(v, times["simulate"], strict=True)])
        for key, v in times.items()
    }

    if "ddeint" in runs:
        fine = np.linspace(0.0, T, FINE * (T_EVAL.size - 1) + 1)
        start = time.perf_counter()
        try:
            z_fine = solve_ddeint(fine)[:, ::FINE]
        except Exception as exc:
            extra.append(f"ddeint on {fine.size} output points failed: {exc}")
        else:
            t_fine = time.perf_counter() - start
            err_fine = np.abs(z_fine - z_rk4).max()
            extra.append(
                f"ddeint on {fine.size} output points (one run): {t_fine:8.2f} s, "
                f"max |z - z_ref| at the 2001 points {err_fine:.2e}"
            )

    print(
        f"Paper loop, 9 states, 20 s, 2001 outputs, constant past; run time the median of "
        f"{args.repeats} interleaved runs, ratio = its time / simulate's"
    )
    print(f"  {'method':<34} {'setup':>9} {'run':>11} {'ratio':>8} {'max |z - z_ref|':>16}")
    labels = {
        "simulate": "simulate, rtol 1e-6 / atol 1e-9",
        "simulate-loose": "simulate, rtol 3e-5 / atol 3e-8",
        "ddeint": f"ddeint {_version('ddeint')}, VODE default tol.",
        "jitcdde": f"jitcdde {_version('jitcdde')}, rtol 1e-6 / atol 1e-9",
    }
    for key in ("simulate", "simulate-loose", "ddeint", "jitcdde"):
        if key in runs:
            s = f"{setup[key]:7.2f} s" if key in setup else f"{'-':>9}"
            print(
                f"  {labels[key]:<34} {s} {1e3 * med[key]:8.1f} ms {ratio[key]:8.2f} "
                f"{error[key]:16.2e}"
            )
        else:
            print(f"  {key:<34} {notes[key]}")
    for line in extra:
        print(f"  {line}")
    if "jitcdde" in setup:
        print(
            "  jitcdde setup: symbolic right-hand side and C compilation, once; the runs reuse "
            "the compiled module"
        )


if __name__ == "__main__":
    main()
