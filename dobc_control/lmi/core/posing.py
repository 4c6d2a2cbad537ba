"""The posing every synthesis LMI of the package shares, for a robust verdict.

As MATLAB's ``feasp`` poses a feasibility problem: minimise t subject to

    M <= t I,   N_k <= t I (further LMIs, e.g. the observer's decay),
    P_j >= -t I (the matrices that must be positive definite),
    ||Z||_F <= bound for every unknown Z,

so that t < 0 is a strictly feasible point and an infeasible LMI shows as an optimum t >= 0
instead of a solver failure.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import picos

__all__ = ["pose_level"]


def pose_level(
    lmi: Any,
    *,
    positives: Iterable[Any],
    unknowns: Mapping[str, Any],
    bound: float,
    levelled: Iterable[Any] = (),
    norm_variables: bool = False,
) -> tuple[picos.Problem, picos.RealVariable]:
    """The problem ``minimise t`` of the module's docstring, and its level t.

    Parameters
    ----------
    lmi : PICOS affine expression
        The main LMI's matrix M.
    positives : iterable of PICOS expressions
        The matrices required positive definite (each ``>= -t I``).
    unknowns : mapping of str to PICOS variables
        Each gets the bound ``||Z||_F <= bound``.
    bound : float
    levelled : iterable of PICOS expressions
        Further matrices required negative definite (each ``<= t I``), after M.
    norm_variables : bool
        Pose each norm bound as ``||Z||_F <= r_Z <= bound`` with a scalar r_Z (the form CVXPY
        gives Clarabel for Theorem 1's (14)) instead of ``||Z||_F <= bound``: the same set.
    """
    t = picos.RealVariable("t")
    problem = picos.Problem()
    problem.set_objective("min", t)
    problem.add_constraint(lmi << t * picos.I(lmi.shape[0]))
    for matrix in levelled:
        problem.add_constraint(matrix << t * picos.I(matrix.shape[0]))
    for positive in positives:
        problem.add_constraint(positive >> -t * picos.I(positive.shape[0]))
    for key, var in unknowns.items():
        if norm_variables:
            norm = picos.RealVariable(f"norm_{key}")
            problem.add_constraint(abs(var) <= norm)
            problem.add_constraint(norm <= bound)
        else:
            problem.add_constraint(abs(var) <= bound)
    return problem, t
