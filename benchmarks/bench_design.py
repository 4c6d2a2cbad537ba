"""Benchmark: dobc_design (PICOS -> Clarabel bridge) against the same LMI (14) in CVXPY + Clarabel.

Both solve the same problem (minimise t s.t. M <= t I, X, P1_bar, P2 >= -t I, ||Z||_F <= 1e4 for
every unknown) with Clarabel, on the paper's fighter example and on random 10- and 20-state
systems, side by side in one run. Prints medians of several runs, the ratio, and the level t each
reached (they must agree).

Run:  python benchmarks/bench_design.py [--repeats 5] [--sizes 10 20]
"""

from __future__ import annotations

import argparse
import statistics
import time

import cvxpy as cp
import numpy as np

import dobc_control as dc
from dobc_control.examples import fighter


def cvxpy_theorem1(plant, exo, alpha=(1, 1, 1, 1), bound=1e4) -> float:
    """LMI (14) written in CVXPY, solved by Clarabel; returns the level t."""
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
    problem = cp.Problem(cp.Minimize(t), constraints)
    problem.solve(solver="CLARABEL")
    return float(t.value)


def random_case(n: int, seed: int):
    """A random stabilisable n-state plant with uncertainty, and a harmonic exosystem."""
    rng = np.random.default_rng(seed)
    m = max(1, n // 3)
    A = rng.normal(size=(n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    plant = dc.UncertainDelaySystem(
        A,
        rng.normal(size=(n, m)),
        Ad=0.2 * rng.normal(size=(n, n)) / np.sqrt(n),
        Dunc=np.eye(n),
        E1=0.1 * np.eye(n),
        E2=0.1 * np.eye(n),
        tau_max=1.0,
        tau_rate=0.3,
    )
    return plant, dc.ExosystemDisturbance.harmonic(1.0, outputs=m)


def _interleaved(first, second, repeats: int) -> tuple[float, float, float, object, object]:
    """Medians of both calls and of the per-pair ratio, the calls alternating so that drift in
    the machine's load falls on both alike."""
    times_a, times_b, value_a, value_b = [], [], None, None
    for _ in range(repeats):
        start = time.perf_counter()
        value_a = first()
        times_a.append(time.perf_counter() - start)
        start = time.perf_counter()
        value_b = second()
        times_b.append(time.perf_counter() - start)
    ratios = [b / a for a, b in zip(times_a, times_b, strict=True)]
    return (
        statistics.median(times_a),
        statistics.median(times_b),
        statistics.median(ratios),
        value_a,
        value_b,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="*", default=[10, 20])
    args = parser.parse_args()
    cases = [("fighter (n=3)", fighter.plant(), fighter.exosystem())]
    cases += [(f"random n={n}", *random_case(n, seed=n)) for n in args.sizes]
    print(
        f"{'case':<16} {'dobc_design':>12} {'CVXPY+Clarabel':>15} {'ratio':>7} "
        f"{'t (ours)':>10} {'t (CVXPY)':>10}"
    )
    for label, plant, exo in cases:
        repeats = args.repeats if plant.nstates <= 10 else max(1, args.repeats // 2)

        def ours(plant=plant, exo=exo):
            try:
                return dc.dobc_design(plant, exo).solver["t"]
            except dc.InfeasibleLMIError as err:
                return err.t

        t_ours, t_cvx, ratio, level_ours, level_cvx = _interleaved(
            ours, lambda plant=plant, exo=exo: cvxpy_theorem1(plant, exo), repeats
        )
        print(
            f"{label:<16} {1e3 * t_ours:>10.1f}ms {1e3 * t_cvx:>13.1f}ms "
            f"{ratio:>6.2f}x {level_ours:>10.5f} {level_cvx:>10.5f}"
        )


if __name__ == "__main__":
    main()
