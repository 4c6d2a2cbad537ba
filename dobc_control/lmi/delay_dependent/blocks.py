r"""The blocks of the delay-dependent LMI (S11), written once for the model and the check.

The theory page derives (S11) ("Delay-dependent DOBC synthesis"). :func:`s11_blocks` writes its
upper blocks, keyed by the named rows of :func:`s11_layout`, on unknowns that are PICOS
variables (:mod:`.model`, for the solver) or numpy arrays (:mod:`.check`, for the verdict);
products go through :func:`~dobc_control.lmi.core.blocks.matmul`, so this module never imports
PICOS. The second form of (S11) that shares none of this block list is the original-coordinates
rebuild of the tests (``tests/test_original_coordinates.py``), with the exact roots at its
certified limits (``tests/test_lmi_limits.py``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..core.blocks import BlockLayout, matmul, observer_block
from ..core.data import Theorem1Data

__all__ = ["S11_ROWS", "s11_blocks", "s11_layout"]

#: The block rows of (S11): x, e, x(t - tau), x(t - h), pi_hat (S8), the Schur rows of xdot
#: (S10) and of eps^(1/2) E (S8).
S11_ROWS = ("x", "e", "x(t-tau)", "x(t-h)", "pi", "xdot", "E")


def s11_layout(data: Theorem1Data) -> BlockLayout:
    """The rows of (S11) for `data` (pi and E are absent without uncertainty)."""
    n, _, q, p, r = data.sizes
    p, r = (p, r) if data.has_uncertainty else (0, 0)
    return BlockLayout(S11_ROWS, (n, q, n, n, p, n, r))


def s11_blocks(
    data: Theorem1Data,
    scalars: tuple[float, float],
    unknowns: Mapping[str, Any],
    *,
    h: float,
    beta: float,
    tau_rate: float | None,
) -> dict[tuple[int, int], Any]:
    """The upper blocks of (S11), keyed (row, column) in the order of :data:`S11_ROWS`.

    `unknowns` holds X, P2, H, Y, R_bar, Z_bar, S_bar and, for a known rate bound `tau_rate`,
    Q_bar (the Q term of (S3) is dropped for an unknown rate, None).
    """
    _, _, _, p, r = data.sizes
    eps, rho = scalars
    g = math.exp(-2 * beta * h)
    A, Ad, B, W, V = data.A, data.Ad, data.B, data.W, data.V
    X, P2, H, Y = (unknowns[k] for k in ("X", "P2", "H", "Y"))
    R, Z, S = (unknowns[k] for k in ("R_bar", "Z_bar", "S_bar"))
    AXBY = matmul(A, X) + matmul(B, Y)  # (A + B K) X
    M11 = AXBY + AXBY.T + 2 * beta * X + R - g * Z
    M33 = -g * (2 * Z - S - S.T)
    if tau_rate is not None:
        Q = unknowns["Q_bar"]
        M11 = M11 + Q
        M33 = M33 - (1 - tau_rate) * g * Q
    upper = {
        (0, 0): M11,
        (0, 1): B @ V,
        (0, 2): matmul(Ad, X) + g * (Z - S),
        (0, 3): g * S,
        (0, 5): AXBY.T,
        (1, 1): observer_block(W, B, V, P2, H) + 2 * beta * P2,
        (1, 5): (B @ V).T,
        (2, 2): M33,
        (2, 3): g * (Z - S),
        (2, 5): matmul(X, Ad.T),
        (3, 3): -g * (R + Z),
        # (S10): -X (h^2 Z_bar)^-1 X <= rho^2 h^2 Z_bar - 2 rho X.
        (5, 5): rho**2 * h**2 * Z - 2 * rho * X,
    }
    if data.has_uncertainty:
        # (S8) with pi = pi_hat / sqrt(eps): both new diagonal blocks are -I.
        D, E1, E2 = data.Dunc, data.E1, data.E2
        se = math.sqrt(eps)
        upper.update(
            {
                (0, 4): D / se,
                (1, 4): matmul(H, D) / se,
                (4, 4): -np.eye(p),
                (4, 5): D.T / se,
                (0, 6): se * matmul(X, E1.T),
                (2, 6): se * matmul(X, E2.T),
                (6, 6): -np.eye(r),
            }
        )
    return upper
