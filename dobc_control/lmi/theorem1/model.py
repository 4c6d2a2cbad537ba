"""LMI (14) of Theorem 1 as a PICOS problem, written block by block as the paper prints it.

The problem is posed for a robust verdict, as MATLAB's ``feasp`` does: minimise t subject to

    M(X, P1_bar, P2, H, Y, Q1_bar..Q4_bar) <= t I,   X, P1_bar, P2 >= -t I,
    ||Z||_F <= bound for every unknown Z,

so that t < 0 is a strictly feasible point of (14) with X, P1_bar, P2 > 0, and an infeasible
(14) shows as an optimum t >= 0 instead of a solver failure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import picos

from ..core.blocks import observer_block
from ..core.data import Theorem1Data
from ..core.posing import pose_level
from ..core.size import SDPSize, sdp_size
from ..core.solve import read_values
from .blocks import lmi14_blocks, lmi14_layout

__all__ = ["UNKNOWNS", "Theorem1Problem", "build_theorem1_problem", "theorem1_size"]

#: The unknowns of Theorem 1, in the paper's order; also the keys of a certificate.
UNKNOWNS = ("X", "P1_bar", "P2", "H", "Y", "Q1_bar", "Q2_bar", "Q3_bar", "Q4_bar")


@dataclass
class Theorem1Problem:
    """A PICOS model of (14) with handles on its unknowns and on the level t."""

    problem: picos.Problem
    unknowns: dict[str, picos.expressions.AffineExpression]
    level: picos.RealVariable
    lmi: picos.expressions.AffineExpression

    def certificate(self) -> dict[str, np.ndarray]:
        """The unknowns' values after a solve, as numpy arrays keyed as :data:`UNKNOWNS`."""
        return read_values(self.unknowns)

    def complete(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """`values` as the certificate (every unknown of (14) is in the model)."""
        return values


def theorem1_size(data: Theorem1Data, *, observer_decay: float = 0.0) -> SDPSize:
    """The size of the problem :func:`build_theorem1_problem` would build, without building it.

    The matrix of (14) has order 3n + q (+ 2r + p with the uncertainty blocks 5-7); X, P1_bar
    and P2 are three more PSD constraints, and the observer's decay one of order q.
    """
    n, m, q, p, r = data.sizes
    order = 3 * n + q + (2 * r + p if data.has_uncertainty else 0)
    psd = [order, n, n, q] + ([q] if observer_decay > 0 else [])
    shapes = [(n, n, True), (n, n, True), (q, q, True), (q, n, False), (m, n, False)]
    shapes += [(n, n, False)] * 3 + [(n, q, False)]
    return sdp_size(psd, shapes, other_rows=3)


def build_theorem1_problem(
    data: Theorem1Data,
    alpha: tuple[float, float, float, float],
    *,
    bound: float = 1e4,
    observer_decay: float = 0.0,
    normalised: bool = False,
    decay_rate: float = 0.0,
    gain_bound: float | None = None,
) -> Theorem1Problem:
    """Build LMI (14) of Theorem 1 for given alpha_1..alpha_4 (Remark 2: fixed, so it is an LMI).

    Parameters
    ----------
    data : Theorem1Data
        Plant, delay-rate bound and exosystem.
    alpha : tuple of 4 floats
        The positive constants of Lemma 1 as used in (22)-(25).
    bound : float
        Bound on the Frobenius norm of every unknown, which keeps the problem bounded (posed
        through one scalar norm variable per unknown, ``||Z||_F <= r_Z <= bound``).
    observer_decay : float
        beta >= 0. When positive, also require Lambda22 + 2 beta P2 <= t I, i.e.
        P2 (W + L B V) + (W + L B V)' P2 < -2 beta P2: every eigenvalue of W + L B V then has real
        part below -beta. This is not part of (14); it shapes the observer's speed, which (14)
        leaves free.
    normalised : bool
        Scale the last three block rows and columns of (14) by sqrt(1/a1 + 1/a3),
        sqrt(a3 + a4) and sqrt(1/a2 + 1/a4), a congruence that turns their constant diagonal
        blocks into -I. The set of feasible unknowns is the same, but the level t becomes
        comparable across alphas (in the plain form the constant blocks alone bound t from
        below by a value that depends on alpha), which is what the alpha search compares.

    Returns
    -------
    Theorem1Problem
    """
    n, m, q, _, _ = data.sizes
    X = picos.SymmetricVariable("X", n)
    P1 = picos.SymmetricVariable("P1_bar", n)
    P2 = picos.SymmetricVariable("P2", q)
    H = picos.RealVariable("H", (q, n))
    Y = picos.RealVariable("Y", (m, n))
    Q1 = picos.RealVariable("Q1_bar", (n, n))
    Q2 = picos.RealVariable("Q2_bar", (n, n))
    Q3 = picos.RealVariable("Q3_bar", (n, n))
    Q4 = picos.RealVariable("Q4_bar", (n, q))

    unknowns = {
        "X": X,
        "P1_bar": P1,
        "P2": P2,
        "H": H,
        "Y": Y,
        "Q1_bar": Q1,
        "Q2_bar": Q2,
        "Q3_bar": Q3,
        "Q4_bar": Q4,
    }
    upper = lmi14_blocks(data, alpha, unknowns, decay_rate=decay_rate, normalised=normalised)
    M = lmi14_layout(data).picos(upper)
    L22 = observer_block(data.W, data.B, data.V, P2, H)

    positives = [X, P1, P2]
    if gain_bound is not None:
        # (S13): X >= I and ||Y|| <= kappa, so ||K|| = ||Y X^-1|| <= kappa.
        positives[0] = X - picos.I(n)
        positives.append(picos.block([[gain_bound**2 * np.eye(m), Y], [Y.T, np.eye(n)]]))
    # ||Z||_F <= r_Z <= bound rather than ||Z||_F <= bound: the same set, posed as CVXPY
    # poses it; with the bridge's columns for symmetric unknowns Clarabel then receives
    # CVXPY's problem up to column order and round-off (24 iterations instead of 27 on a
    # feasible 14-state plant, CVXPY 24).
    problem, t = pose_level(
        M,
        positives=positives,
        unknowns=unknowns,
        bound=bound,
        levelled=[L22 + 2 * observer_decay * P2] if observer_decay > 0 else [],
        norm_variables=True,
    )
    return Theorem1Problem(problem=problem, unknowns=unknowns, level=t, lmi=M)
