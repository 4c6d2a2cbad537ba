r"""The guaranteed-cost form (G11), (G12) of (S11) as a PICOS problem.

(S11) bordered by the stage cost on the rows of x (G11); the history term of V(0) (G10),
:math:`P(c_\tau\bar Q + c_h\bar R)P`, bounded by (G6) at a fixed sigma (the x(t - tau) and
x(t - h) rows carry Z_bar terms tied to X, so the change of variables of (G13) does not apply);
:math:`[[N, I], [I, X]] \succeq 0`. The objective (G12) is tr N + tr M1, the expected bound
for x0 ~ N(0, I), e0 = 0 (times s). Posed as :mod:`..theorem1.cost_model`: the level t of the
package's posing, at most ``-margin``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import picos

from ..core.blocks import observer_block
from ..core.cost import (
    CostWeights,
    cost_columns,
    gain_bound_blocks,
    history_bound_block,
    history_weights,
)
from ..core.data import Theorem1Data
from ..core.size import SDPSize
from ..theorem1.cost_model import COST_MARGIN
from .blocks import s11_blocks, s11_layout
from .model import DelayDependentProblem, delay_dependent_size

__all__ = ["build_dd_cost_problem", "dd_cost_size"]


def dd_cost_size(
    data: Theorem1Data, weights: CostWeights, *, known_rate: bool, gain_bound: bool,
    observer_decay: bool,
) -> SDPSize:  # fmt: skip
    """The size of :func:`build_dd_cost_problem`: (S11)'s, its order grown by the cost rows,
    with the blocks (G6), [[N, I], [I, X]] and (G9)."""
    base = delay_dependent_size(data, known_rate=known_rate, observer_decay=observer_decay)
    n, m = data.sizes[0], data.sizes[1]
    orders = (base.psd_orders[0] + weights.columns, *base.psd_orders[1:], 2 * n, 2 * n)
    orders += (n, m + n) if gain_bound else ()
    return replace(base, psd_orders=orders)


def build_dd_cost_problem(
    data: Theorem1Data,
    scalars: tuple[float, float],
    weights: CostWeights,
    *,
    tau_max: float,
    tau_rate: float | None,
    decay_rate: float = 0.0,
    gain_bound: float | None = None,
    observer_decay: float = 0.0,
    bound: float = 1e4,
    margin: float = COST_MARGIN,
) -> DelayDependentProblem:
    """Build (G11), (G12) at fixed (epsilon, rho) and the sigma of `weights`."""
    n, m, q, _, _ = data.sizes
    X = picos.SymmetricVariable("X", n)
    P2 = picos.SymmetricVariable("P2", q)
    H = picos.RealVariable("H", (q, n))
    Y = picos.RealVariable("Y", (m, n))
    R = picos.SymmetricVariable("R_bar", n)
    Z = picos.SymmetricVariable("Z_bar", n)
    S = picos.RealVariable("S_bar", (n, n))
    unknowns = {"X": X, "P2": P2, "H": H, "Y": Y, "R_bar": R, "Z_bar": Z, "S_bar": S}
    if tau_rate is not None:
        unknowns["Q_bar"] = picos.SymmetricVariable("Q_bar", n)
    h, beta = float(tau_max), float(decay_rate)
    upper = s11_blocks(data, scalars, unknowns, h=h, beta=beta, tau_rate=tau_rate)
    inner = s11_layout(data).picos(upper)
    k = weights.columns
    Gx = cost_columns(weights, X, Y)
    G = picos.block([[Gx], [np.zeros((inner.shape[0] - n, k))]])
    lmi = picos.block([[inner, G], [G.T, -picos.I(k)]])
    c_tau, c_h = history_weights(h, beta, weights.tau0)
    T = c_h * R + (c_tau * unknowns["Q_bar"] if tau_rate is not None else 0)
    N, M1 = picos.SymmetricVariable("N", n), picos.SymmetricVariable("M1", n)
    t = picos.RealVariable("t")
    problem = picos.Problem()
    problem.set_objective("min", picos.trace(N) + picos.trace(M1))
    problem.add_constraint(lmi << t * picos.I(lmi.shape[0]))
    if observer_decay > 0:
        L22 = observer_block(data.W, data.B, data.V, P2, H)
        problem.add_constraint(L22 + 2 * observer_decay * P2 << t * picos.I(q))
    positives = [X, P2, R, Z, picos.block([[Z, S], [S.T, Z]])]
    positives += [unknowns["Q_bar"]] if tau_rate is not None else []
    for positive in positives:
        problem.add_constraint(positive >> -t * picos.I(positive.shape[0]))
    eye = picos.I(n)
    problem.add_constraint(picos.block([[N, eye], [eye, X]]) >> 0)
    problem.add_constraint(history_bound_block(M1, X, T, weights.sigma) >> 0)
    if gain_bound is not None:
        floor, norm = gain_bound_blocks(X, Y, picos.RealVariable("c"), float(gain_bound))
        problem.add_constraint(floor >> 0)
        problem.add_constraint(norm >> 0)
    problem.add_constraint(t <= -margin)
    for key, var in unknowns.items():
        r = picos.RealVariable(f"norm_{key}")
        problem.add_constraint(abs(var) <= r)
        problem.add_constraint(r <= bound)
    return DelayDependentProblem(problem=problem, unknowns=unknowns, level=t, lmi=lmi, n=n)
