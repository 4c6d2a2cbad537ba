"""Benchmark the PICOS-to-Clarabel bridge against CVXPY + Clarabel.

Two Lyapunov-type SDPs are timed, each modelled from scratch in every repeat:

``lyap``
    One ``n x n`` symmetric ``X`` (default ``n = 20``)::

        minimise t  s.t.  A'X + XA << t I,  X >> I,  -c <= X <= c.

``block``
    Ten symmetric ``m x m`` variables in one LMI of size ``5 m`` built with
    ``picos.block`` from a dense 5 x 5 block pattern, plus ``P_i >> I``,
    ``Q_i >> I`` and ``|P_i| <= c``.  It is solved for ``m = 12`` (LMI 60); for
    the design module's largest size (``m = 30``, LMI 150) only the data build is
    timed, because Clarabel's KKT system then carries a dense
    ``11325 x 11325`` block for the PSD cone and one solve takes minutes with
    either front end.

For each solver route the median over the repeats of the modelling time
(building the expressions), the build time (PICOS/CVXPY to Clarabel data), the
Clarabel solve time and the total wall time is printed side by side, together
with the optimal values as a sanity check.

Run with ``python benchmarks/bench_bridge.py [--repeats R] [--n N] [--quick]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import cvxpy as cp
import numpy as np
import picos

from dobc_control.lmi.core.clarabel import solve_with_clarabel

BOUND = 10.0


def _lyap_matrix(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, n)) / np.sqrt(n) - 1.5 * np.eye(n)


def _block_data(m: int, seed: int = 1) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.standard_normal((m, m)) / np.sqrt(m) - 1.5 * np.eye(m) for _ in range(5)]


# ----------------------------------------------------------------------------
# Models
# ----------------------------------------------------------------------------


def picos_lyap(A: np.ndarray) -> picos.Problem:
    n = A.shape[0]
    X = picos.SymmetricVariable("X", (n, n))
    t = picos.RealVariable("t")
    prob = picos.Problem()
    prob.minimize = t
    prob.add_constraint(A.T * X + X * A << t * np.eye(n))
    prob.add_constraint(X >> np.eye(n))
    prob.add_constraint(X <= BOUND)
    prob.add_constraint(X >= -BOUND)
    return prob


def cvxpy_lyap(A: np.ndarray) -> cp.Problem:
    n = A.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    cons = [A.T @ X + X @ A << t * np.eye(n), X >> np.eye(n), cp.abs(X) <= BOUND]
    return cp.Problem(cp.Minimize(t), cons)


def picos_block(Ms: list[np.ndarray]) -> picos.Problem:
    # Diagonal blocks M_i'P_i + P_i M_i + Q_i, off-diagonal blocks coupling the
    # P's; |P_i| <= BOUND keeps the minimum finite.
    m = Ms[0].shape[0]
    Ps = [picos.SymmetricVariable(f"P{i}", (m, m)) for i in range(5)]
    Qs = [picos.SymmetricVariable(f"Q{i}", (m, m)) for i in range(5)]
    t = picos.RealVariable("t")
    eye = np.eye(m)
    rows = []
    for i in range(5):
        row = []
        for j in range(5):
            if i == j:
                row.append(Ms[i].T * Ps[i] + Ps[i] * Ms[i] + Qs[i])
            elif j > i:
                row.append(0.1 * Ms[j] * Ps[i])
            else:
                row.append((0.1 * Ms[i] * Ps[j]).T)
        rows.append(row)
    prob = picos.Problem()
    prob.minimize = t
    prob.add_constraint(picos.block(rows) << t * np.eye(5 * m))
    for P, Q in zip(Ps, Qs, strict=True):
        prob.add_constraint(P >> eye)
        prob.add_constraint(Q >> eye)
        prob.add_constraint(P <= BOUND)
        prob.add_constraint(P >= -BOUND)
    return prob


def cvxpy_block(Ms: list[np.ndarray]) -> cp.Problem:
    m = Ms[0].shape[0]
    Ps = [cp.Variable((m, m), symmetric=True) for _ in range(5)]
    Qs = [cp.Variable((m, m), symmetric=True) for _ in range(5)]
    t = cp.Variable()
    eye = np.eye(m)
    rows = []
    for i in range(5):
        row = []
        for j in range(5):
            if i == j:
                row.append(Ms[i].T @ Ps[i] + Ps[i] @ Ms[i] + Qs[i])
            elif j > i:
                row.append(0.1 * Ms[j] @ Ps[i])
            else:
                row.append((0.1 * Ms[i] @ Ps[j]).T)
        rows.append(row)
    big = cp.bmat(rows)
    # CVXPY wants an explicitly symmetric expression on the PSD side.
    cons = [0.5 * (big + big.T) << t * np.eye(5 * m)]
    for P, Q in zip(Ps, Qs, strict=True):
        cons += [P >> eye, Q >> eye, cp.abs(P) <= BOUND]
    return cp.Problem(cp.Minimize(t), cons)


# ----------------------------------------------------------------------------
# Timing
# ----------------------------------------------------------------------------


def time_picos(make: Callable[[], picos.Problem]) -> dict[str, float]:
    start = time.perf_counter()
    prob = make()
    model = time.perf_counter() - start
    start = time.perf_counter()
    result = solve_with_clarabel(prob)
    total = time.perf_counter() - start
    return {
        "model": model,
        "build": result.setup_time,
        "solve": result.solve_time,
        "total": total,
        "objective": result.objective,
        "status": result.status,
        "rows": result.data.m,
        "cols": result.data.n,
    }


def time_cvxpy(make: Callable[[], cp.Problem]) -> dict[str, float]:
    start = time.perf_counter()
    prob = make()
    model = time.perf_counter() - start
    start = time.perf_counter()
    prob.solve(solver="CLARABEL")
    total = time.perf_counter() - start
    return {
        "model": model,
        "build": prob.compilation_time,
        "solve": prob.solver_stats.solve_time,
        "total": total,
        "objective": prob.value,
        "status": prob.status,
    }


def time_build_only(m: int, repeats: int) -> None:
    """Data build only, for sizes whose Clarabel solve takes minutes."""
    from dobc_control.lmi.core.clarabel import problem_to_clarabel

    Ms = _block_data(m)
    ours, theirs = [], []
    for _ in range(repeats):
        prob = picos_block(Ms)
        start = time.perf_counter()
        data = problem_to_clarabel(prob)
        ours.append(time.perf_counter() - start)
        cvx = cvxpy_block(Ms)
        start = time.perf_counter()
        cvx.get_problem_data(solver="CLARABEL")
        theirs.append(time.perf_counter() - start)
    print(
        f"\n== build only, block 10 x ({m}x{m}) vars, LMI {5 * m}: "
        f"{data.m} rows x {data.n} columns, nnz(A) = {data.A.nnz} =="
    )
    print(f"{'median seconds':<16}{'PICOS bridge':>14}{'CVXPY':>14}")
    print(f"{'build':<16}{statistics.median(ours):>14.4f}{statistics.median(theirs):>14.4f}")


def _median(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def report(name: str, picos_runs: list[dict], cvxpy_runs: list[dict]) -> None:
    first = picos_runs[0]
    print(f"\n== {name}: {first['rows']} rows x {first['cols']} columns in Clarabel ==")
    print(f"{'median seconds':<16}{'PICOS bridge':>14}{'CVXPY':>14}")
    for key in ("model", "build", "solve", "total"):
        print(f"{key:<16}{_median(picos_runs, key):>14.4f}{_median(cvxpy_runs, key):>14.4f}")
    share = _median(picos_runs, "build") / _median(picos_runs, "solve")
    print(f"{'build / solve':<16}{share:>14.3f}")
    print(
        f"objective       {first['objective']:.8g} ({first['status']})  vs  "
        f"{cvxpy_runs[0]['objective']:.8g} ({cvxpy_runs[0]['status']})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--n", type=int, default=20, help="states of the Lyapunov problem")
    parser.add_argument("--m", type=int, default=12, help="size of each block variable (solved)")
    parser.add_argument(
        "--build-m", type=int, default=30, help="size of each block variable (build only)"
    )
    parser.add_argument("--quick", action="store_true", help="skip the large block LMI")
    args = parser.parse_args()

    A = _lyap_matrix(args.n)
    p_runs = [time_picos(lambda: picos_lyap(A)) for _ in range(args.repeats)]
    c_runs = [time_cvxpy(lambda: cvxpy_lyap(A)) for _ in range(args.repeats)]
    report(f"lyap n={args.n}", p_runs, c_runs)

    if not args.quick:
        Ms = _block_data(args.m)
        reps = max(1, min(args.repeats, 3))
        p_runs = [time_picos(lambda: picos_block(Ms)) for _ in range(reps)]
        c_runs = [time_cvxpy(lambda: cvxpy_block(Ms)) for _ in range(reps)]
        report(f"block 10 x ({args.m}x{args.m}) vars, LMI {5 * args.m}", p_runs, c_runs)
        time_build_only(args.build_m, reps)


if __name__ == "__main__":
    main()
