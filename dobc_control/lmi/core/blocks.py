"""Blocks written once for both transcriptions of an LMI: PICOS expressions and numpy arrays.

A block such as the observer block Lambda22 of (14) is the same formula in the PICOS model
(for the solver) and in the numpy check (for the verdict). Written once here, each family's
model and check evaluate it on their own unknowns: PICOS variables or numpy arrays. The one
trap is the product: numpy's ``@`` is the matrix product, PICOS's is the Kronecker product
(its matrix product is ``*``), so a shared formula multiplies with :func:`matmul`. The numpy
path never imports PICOS.

The independence of a certificate's check then comes from elsewhere: the solver's answer is
re-evaluated in numpy (the solver is not trusted), and the tests rebuild each condition in a
second form that shares no block list (original coordinates, exact roots at the certified
limit, published numbers).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["is_picos", "matmul", "observer_block"]


def is_picos(value: Any) -> bool:
    """True for a PICOS expression (without importing PICOS)."""
    return type(value).__module__.startswith("picos")


def matmul(*factors: Any) -> Any:
    """The matrix product of numpy arrays and PICOS expressions, left to right."""
    result = factors[0]
    for factor in factors[1:]:
        if is_picos(result) or is_picos(factor):
            import picos

            left = result if is_picos(result) else picos.Constant(np.asarray(result))
            result = left * factor
        else:
            result = result @ factor
    return result


def observer_block(W: Any, B: Any, V: Any, P2: Any, H: Any) -> Any:
    """Lambda22 of (14): P2 W + W' P2 + H B V + V' B' H', the observer error's block (10).

    The same block is the (1, 1) block of (S11) and the left side of the observer's decay
    LMI ``Lambda22 + 2 beta P2 < 0``; `P2`, `H` are PICOS variables or numpy arrays.
    """
    HBV = matmul(H, B, V)
    P2W = matmul(P2, W)
    return P2W + P2W.T + HBV + HBV.T
