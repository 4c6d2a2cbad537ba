"""Benchmark: dobc_design (PICOS -> Clarabel bridge) against the same LMI (14) in CVXPY + Clarabel.

Both solve the same problem (minimise t s.t. M <= t I, X, P1_bar, P2 >= -t I, ||Z||_F <= 1e4 for
every unknown) with Clarabel and the same settings, on the paper's fighter example and on random
systems of the given sizes, each feasible (E1 = E2 = 0.1 I) and infeasible (E1 = E2 = I), side by
side in one run: the calls alternate, so drift in the machine's load falls on both alike. Prints
medians of the wall and CPU seconds of several runs, the medians of the per-pair ratios, and the
level t and iteration count each reached (the levels must agree; dobc_design's count is shown
when it certifies, ``--profile`` shows both counts for every case).

``--profile`` instead splits one solve of each case into its phases: for dobc_design the PICOS
model, the bridge's assembly, Clarabel's setup (equilibration, chordal decomposition, KKT
analysis) and its iterations; for CVXPY its compilation and Clarabel's setup and iterations.

Run:  python benchmarks/bench_design.py [--repeats 5] [--sizes 10 14 20] [--profile]
"""

from __future__ import annotations

import argparse
import statistics
import time
from unittest import mock

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp

import dobc_control as dc
from dobc_control.examples import fighter
from dobc_control.lmi import solve as lmi_solve
from dobc_control.lmi.core.clarabel import problem_to_clarabel, solve_with_clarabel
from dobc_control.lmi.core.data import Theorem1Data
from dobc_control.lmi.theorem1.check import check_certificate
from dobc_control.lmi.theorem1.model import build_theorem1_problem


def cvxpy_theorem1(plant, exo, alpha=(1, 1, 1, 1), bound=1e4) -> cp.Problem:
    """LMI (14) written in CVXPY (its level t is the objective)."""
    A, Ad, B, D, E1, E2 = plant.A, plant.Ad, plant.B, plant.Dunc, plant.E1, plant.E2
    W, V = exo.W, exo.V
    n, m, q, p, r = A.shape[0], B.shape[1], W.shape[0], D.shape[1], E1.shape[0]
    a1, a2, a3, a4 = alpha
    X = cp.Variable((n, n), symmetric=True)
    P1 = cp.Variable((n, n), symmetric=True)
    P2 = cp.Variable((q, q), symmetric=True)
    H = cp.Variable((q, n))
    Y = cp.Variable((m, n))
    Q1, Q2, Q3 = (cp.Variable((n, n)) for _ in range(3))
    Q4 = cp.Variable((n, q))
    t = cp.Variable()
    L11 = A @ X + B @ Y + X @ A.T + Y.T @ B.T + P1 - Q1 - Q1.T + (a1 + a2) * D @ D.T
    L12 = B @ V - Q4
    L13 = Ad @ X - Q2 + Q1.T
    L14 = -Q3 + Q1.T
    L22 = P2 @ W + W.T @ P2 + H @ B @ V + V.T @ B.T @ H.T
    L33 = (plant.tau_rate - 1) * P1 + Q2 + Q2.T
    L34 = Q3 + Q2.T
    L44 = Q3 + Q3.T
    Z = np.zeros
    M = cp.bmat(
        [
            [L11, L12, L13, L14, X @ E1.T, Z((n, p)), Z((n, r))],
            [L12.T, L22, Q4.T, Q4.T, Z((q, r)), H @ D, Z((q, r))],
            [L13.T, Q4, L33, L34, Z((n, r)), Z((n, p)), X @ E2.T],
            [L14.T, Q4, L34.T, L44, Z((n, r)), Z((n, p)), Z((n, r))],
            [
                E1 @ X,
                Z((r, q)),
                Z((r, n)),
                Z((r, n)),
                -np.eye(r) / (1 / a1 + 1 / a3),
                Z((r, p)),
                Z((r, r)),
            ],
            [
                Z((p, n)),
                D.T @ H.T,
                Z((p, n)),
                Z((p, n)),
                Z((p, r)),
                -np.eye(p) / (a3 + a4),
                Z((p, r)),
            ],
            [
                Z((r, n)),
                Z((r, q)),
                E2 @ X,
                Z((r, n)),
                Z((r, r)),
                Z((r, p)),
                -np.eye(r) / (1 / a2 + 1 / a4),
            ],
        ]
    )
    size = M.shape[0]
    constraints = [(M + M.T) / 2 << t * np.eye(size)]
    constraints += [S >> -t * np.eye(S.shape[0]) for S in (X, P1, P2)]
    constraints += [cp.norm(v, "fro") <= bound for v in (X, P1, P2, H, Y, Q1, Q2, Q3, Q4)]
    return cp.Problem(cp.Minimize(t), constraints)


def cvxpy_solve(plant, exo) -> tuple[float, int]:
    """The level t of (14) and Clarabel's iteration count, through CVXPY."""
    problem = cvxpy_theorem1(plant, exo)
    problem.solve(solver="CLARABEL")
    return float(problem.value), problem.solver_stats.num_iters


def ours_solve(plant, exo) -> tuple[float, int]:
    """The level t of (14) through dobc_design, and Clarabel's iteration count.

    ``observer_decay=0`` asks for (14) alone, the one LMI the CVXPY model poses. An infeasible
    (14) raises, so the count is read from the bridge's result as the solve returns it.
    """
    iterations: list[int] = []

    def recording(problem, **options):
        result = solve_with_clarabel(problem, **options)
        iterations.append(result.iterations)
        return result

    with mock.patch.object(lmi_solve, "solve_with_clarabel", recording):
        try:
            design = dc.dobc_design(plant, exo, observer_decay=0.0)
        except dc.InfeasibleLMIError as err:
            return err.t, iterations[-1]
    return design.solver["t"], design.solver["iterations"]


def random_case(n: int, seed: int, uncertainty: float = 0.1):
    """A random stabilisable n-state plant with uncertainty, and a harmonic exosystem.

    With ``E1 = E2 = 0.1 I`` (the default `uncertainty`) (14) is feasible at alpha = 1 for the
    sizes benchmarked; with ``E1 = E2 = I`` it is infeasible (the level t is +0.63 to +0.77).
    """
    rng = np.random.default_rng(seed)
    m = max(1, n // 3)
    A = rng.normal(size=(n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    plant = dc.UncertainDelaySystem(
        A,
        rng.normal(size=(n, m)),
        Ad=0.2 * rng.normal(size=(n, n)) / np.sqrt(n),
        Dunc=np.eye(n),
        E1=uncertainty * np.eye(n),
        E2=uncertainty * np.eye(n),
        tau_max=1.0,
        tau_rate=0.3,
    )
    return plant, dc.ExosystemDisturbance.harmonic(1.0, outputs=m)


def _interleaved(first, second, repeats: int) -> dict[str, object]:
    """Medians of both calls' wall and CPU seconds and of their per-pair ratios first/second,
    the calls alternating so that drift in the machine's load falls on both alike.

    CPU seconds (``time.process_time``, every thread of the process) count the work done; on
    a loaded machine they vary far less than the wall clock, which also counts the waits.
    """
    wall: dict[int, list[float]] = {0: [], 1: []}
    cpu: dict[int, list[float]] = {0: [], 1: []}
    values: list[object] = [None, None]
    for _ in range(repeats):
        for k, call in enumerate((first, second)):
            start, start_cpu = time.perf_counter(), time.process_time()
            values[k] = call()
            wall[k].append(time.perf_counter() - start)
            cpu[k].append(time.process_time() - start_cpu)

    def ratio(times):
        return statistics.median(a / b for a, b in zip(times[0], times[1], strict=True))

    return {
        "wall": (statistics.median(wall[0]), statistics.median(wall[1])),
        "cpu": (statistics.median(cpu[0]), statistics.median(cpu[1])),
        "wall ratio": ratio(wall),
        "cpu ratio": ratio(cpu),
        "values": values,
    }


def profile(plant, exo) -> dict[str, float]:
    """One solve of (14) by each route, split into phases (seconds) with the iteration counts."""
    out: dict[str, float] = {}
    start = time.perf_counter()
    data = Theorem1Data.from_models(plant, exo)
    model = build_theorem1_problem(data, (1, 1, 1, 1))
    out["ours model"] = time.perf_counter() - start
    result = solve_with_clarabel(model.problem)  # as dobc_design solves it
    out["ours bridge"] = result.setup_time
    out["ours setup"] = result.solver_setup_time
    out["ours iterations"] = result.solve_time
    out["ours #iter"] = result.iterations
    out["ours rows"] = result.data.m
    start = time.perf_counter()
    check_certificate(data, (1, 1, 1, 1), model.certificate())
    out["ours numpy check"] = time.perf_counter() - start

    start = time.perf_counter()
    P, c, A, b, cones = cvxpy_clarabel_data(plant, exo)
    out["cvxpy model+compile"] = time.perf_counter() - start
    start = time.perf_counter()
    solver = clarabel.DefaultSolver(P, c, A, b, cones, _quiet())
    out["cvxpy setup"] = time.perf_counter() - start
    solution = solver.solve()
    out["cvxpy iterations"] = solution.solve_time  # Clarabel's own clock, as for ours
    out["cvxpy #iter"] = solution.iterations
    out["cvxpy rows"] = A.shape[0]
    return out


def _quiet() -> clarabel.DefaultSettings:
    """The settings CVXPY passes: Clarabel's defaults, quiet."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    return settings


def cvxpy_clarabel_data(plant, exo) -> tuple:
    """``P, c, A, b, cones``: the problem CVXPY hands Clarabel for :func:`cvxpy_theorem1`."""
    cvx, _, _ = cvxpy_theorem1(plant, exo).get_problem_data("CLARABEL")
    dims = cvx["dims"]
    cones = [clarabel.ZeroConeT(dims.zero)] if dims.zero else []
    cones += [clarabel.NonnegativeConeT(dims.nonneg)] if dims.nonneg else []
    cones += [clarabel.SecondOrderConeT(k) for k in dims.soc]
    cones += [clarabel.PSDTriangleConeT(k) for k in dims.psd]
    A = sp.csc_matrix(cvx["A"])
    return sp.csc_matrix((A.shape[1],) * 2), cvx["c"], A, cvx["b"], cones


def roundoff_spread(plant, exo, orders: int) -> dict[str, object]:
    """Clarabel's iterations on (14) as the bridge passes it and as CVXPY passes it, each also
    with its columns in `orders` random orders.

    Reordering the columns poses the identical problem; only the round-off of Clarabel's
    factorisations changes (its fill-reducing ordering breaks ties by column). The spread of
    the counts over the orders is what a one-iteration difference between two front ends that
    pose the same problem can come from.
    """
    bridge = problem_to_clarabel(
        build_theorem1_problem(Theorem1Data.from_models(plant, exo), (1, 1, 1, 1)).problem
    )
    out: dict[str, object] = {}
    for name, (P, c, A, b, cones) in (
        ("bridge", (bridge.P, bridge.q, bridge.A, bridge.b, bridge.cones)),
        ("CVXPY", cvxpy_clarabel_data(plant, exo)),
    ):
        counts = []
        for seed in range(-1, orders):
            order = np.arange(A.shape[1])
            if seed >= 0:
                order = np.random.default_rng(seed).permutation(A.shape[1])
            reordered = sp.csc_matrix(A[:, order])
            reordered.sort_indices()
            solver = clarabel.DefaultSolver(P, c[order], reordered, b, cones, _quiet())
            counts.append(solver.solve().iterations)
        out[name], out[f"{name} reordered"] = counts[0], counts[1:]
    return out


def _cases(sizes: list[int], seeds: int) -> list[tuple[str, object, object]]:
    cases = [("fighter (n=3)", fighter.plant(), fighter.exosystem())]
    for n in sizes:
        for seed in range(n, n + seeds):
            tag = f"n={n}" + (f" s{seed}" if seeds > 1 else "")
            cases.append((f"{tag} feasible", *random_case(n, seed=seed)))
            cases.append((f"{tag} infeasible", *random_case(n, seed=seed, uncertainty=1.0)))
    return cases


def _summary(rows: list[tuple[str, float, int, int]]) -> None:
    """Per kind of random case: the median over instances of the per-instance wall ratios and
    the total iterations, so that one instance's extra iteration does not stand for the size."""
    for kind in ("feasible", "infeasible"):
        chosen = [row for row in rows if row[0].endswith(" " + kind)]
        if len(chosen) > 1:
            ratio = statistics.median(row[1] for row in chosen)
            ours, cvx = sum(row[2] for row in chosen), sum(row[3] for row in chosen)
            print(
                f"{kind}: median wall ratio {ratio:.2f} over {len(chosen)} instances; "
                f"iterations {ours} (ours) against {cvx} (CVXPY)"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="*", default=[10, 14, 20])
    parser.add_argument(
        "--seeds", type=int, default=1, help="random instances of each kind per size"
    )
    parser.add_argument("--profile", action="store_true", help="split one solve into phases")
    parser.add_argument(
        "--roundoff",
        type=int,
        metavar="K",
        default=0,
        help="iterations on both problems, also in K random column orders (no timing)",
    )
    args = parser.parse_args()
    cases = _cases(args.sizes, args.seeds)
    if args.profile:
        for label, plant, exo in cases:
            phases = profile(plant, exo)
            print(label, "  ".join(f"{k} {v:.3g}" for k, v in phases.items()), flush=True)
        return
    if args.roundoff:
        for label, plant, exo in cases:
            spread = roundoff_spread(plant, exo, args.roundoff)
            print(
                f"{label:<22} iterations: bridge {spread['bridge']} (reordered "
                f"{spread['bridge reordered']}), CVXPY {spread['CVXPY']} (reordered "
                f"{spread['CVXPY reordered']})",
                flush=True,
            )
        return
    print(
        f"{'case':<22} {'dobc_design':>20} {'CVXPY+Clarabel':>20} {'ours/CVXPY':>14} "
        f"{'t (ours)':>10} {'t (CVXPY)':>10} {'iterations':>11}"
    )
    print(f"{'':<22} {'wall / CPU s':>20} {'wall / CPU s':>20} {'wall / CPU':>14}")
    rows = []
    for label, plant, exo in cases:
        run = _interleaved(
            lambda plant=plant, exo=exo: ours_solve(plant, exo),
            lambda plant=plant, exo=exo: cvxpy_solve(plant, exo),
            args.repeats,
        )
        (level_ours, it_ours), (level_cvx, it_cvx) = run["values"]
        (wall_ours, wall_cvx), (cpu_ours, cpu_cvx) = run["wall"], run["cpu"]
        rows.append((label, run["wall ratio"], it_ours, it_cvx))
        print(
            f"{label:<22} {wall_ours:>10.2f} / {cpu_ours:>7.2f} "
            f"{wall_cvx:>10.2f} / {cpu_cvx:>7.2f} "
            f"{run['wall ratio']:>6.2f} / {run['cpu ratio']:>5.2f} "
            f"{level_ours:>10.5f} {level_cvx:>10.5f} {it_ours:>5}/{it_cvx}",
            flush=True,
        )
    _summary(rows)


if __name__ == "__main__":
    main()
