r"""The blocks of LMI (14) of Theorem 1, written once for the model and the check.

:func:`lmi14_blocks` writes the upper blocks of (14) (of (S12) with a decay rate), named as the
paper prints them, on unknowns that are PICOS variables (:mod:`.model`) or numpy arrays
(:mod:`.check`); products go through :func:`~dobc_control.lmi.core.blocks.matmul`, so this
module never imports PICOS. The forms of (14) that share none of this block list are the
independent CVXPY model of the tests (``tests/lmi14_reference.py``), the functional rebuilt in
the original variables along simulated trajectories and the published numbers of the paper.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..core.blocks import BlockLayout, matmul, observer_block
from ..core.data import Theorem1Data

__all__ = ["LMI14_ROWS", "lmi14_blocks", "lmi14_layout"]

#: The block rows of (14): x, e, x(t - tau), the integral of xdot, and the Schur rows of
#: X E1', H D, X E2' (with uncertainty only).
LMI14_ROWS = ("x", "e", "x(t-tau)", "int xdot", "E1 block", "D block", "E2 block")


def lmi14_layout(data: Theorem1Data) -> BlockLayout:
    """The rows of (14) for `data` (the last three are absent without uncertainty)."""
    n, _, q, p, r = data.sizes
    p, r = (p, r) if data.has_uncertainty else (0, 0)
    return BlockLayout(LMI14_ROWS, (n, q, n, n, r, p, r))


def lmi14_blocks(
    data: Theorem1Data,
    alpha: tuple[float, float, float, float],
    unknowns: Mapping[str, Any],
    *,
    decay_rate: float = 0.0,
    normalised: bool = False,
) -> dict[tuple[int, int], Any]:
    """The upper blocks of (14), keyed (row, column) in the order of :data:`LMI14_ROWS`.

    With `decay_rate` beta they are those of (S12). `normalised` scales the last three block
    rows and columns by sqrt(1/a1 + 1/a3), sqrt(a3 + a4) and sqrt(1/a2 + 1/a4), the congruence
    that makes their constant diagonal blocks -I (the levels then compare across alphas).
    """
    _, _, _, p, r = data.sizes
    a1, a2, a3, a4 = alpha
    beta = float(decay_rate)
    A, Ad, B, W, V = data.A, data.Ad, data.B, data.W, data.V
    X, P1, P2, H, Y = (unknowns[k] for k in ("X", "P1_bar", "P2", "H", "Y"))
    Q1, Q2, Q3, Q4 = (unknowns[k] for k in ("Q1_bar", "Q2_bar", "Q3_bar", "Q4_bar"))
    AX, BY = matmul(A, X), matmul(B, Y)
    L11 = AX + BY + AX.T + BY.T + P1 - Q1 - Q1.T
    if beta > 0:
        L11 = L11 + 2 * beta * X  # (S12)
    if data.has_uncertainty:
        L11 = L11 + (a1 + a2) * (data.Dunc @ data.Dunc.T)
    L22 = observer_block(W, B, V, P2, H)
    # (S12): the decay weight of the P1 integral, at its worst over 0 <= tau <= tau_max.
    weight = np.exp(-2 * beta * data.tau_max) if beta > 0 else 1.0
    upper = {
        (0, 0): L11,
        (0, 1): B @ V - Q4,
        (0, 2): matmul(Ad, X) - Q2 + Q1.T,
        (0, 3): -Q3 + Q1.T,
        (1, 1): L22 + 2 * beta * P2 if beta > 0 else L22,
        (1, 2): Q4.T,
        (1, 3): Q4.T,
        (2, 2): (data.tau_rate - 1) * weight * P1 + Q2 + Q2.T,
        (2, 3): Q3 + Q2.T,
        (3, 3): Q3 + Q3.T,
    }
    if data.has_uncertainty:
        # The Schur-complement columns of (14): X E1', H D, X E2' against the scaled identities.
        c5, c6, c7 = 1 / (1 / a1 + 1 / a3), 1 / (a3 + a4), 1 / (1 / a2 + 1 / a4)
        s5, s6, s7 = (1 / np.sqrt(c) if normalised else 1.0 for c in (c5, c6, c7))
        upper.update(
            {
                (0, 4): s5 * matmul(X, data.E1.T),
                (1, 5): s6 * matmul(H, data.Dunc),
                (2, 6): s7 * matmul(X, data.E2.T),
                (4, 4): -c5 * s5**2 * np.eye(r),
                (5, 5): -c6 * s6**2 * np.eye(p),
                (6, 6): -c7 * s7**2 * np.eye(r),
            }
        )
    return upper
