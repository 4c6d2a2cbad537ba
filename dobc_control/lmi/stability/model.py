"""The delay-dependent stability conditions (A1)-(A13) as PICOS problems.

A :class:`~.delay_dependent_check.DelayCondition` lists each matrix inequality as terms
``left' U right`` with constant ``left``, ``right``; this module turns the same terms into
PICOS expressions. The problem is posed for a robust verdict, as LMI (14) is in
:mod:`.theorem1`: minimise a level t subject to

    every negative-definite inequality  M <= t I,
    every positive-definite inequality  M >= -t I,
    trace(P) + trace(S) + trace(R) (+ trace(Q)) = 1,          (A14)

so that t < 0 is a strictly feasible point and an infeasible condition shows as an optimum
t >= 0 rather than a solver failure. The conditions are homogeneous in their unknowns, so the
trace normalisation (A14) loses nothing, and unlike a bound on every unknown's norm it does
not cut off the badly scaled certificates that exist near the largest delay.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import picos

from ..stability.check import DelayCondition, MatrixInequality

__all__ = ["DelayProblem", "build_delay_problem"]


@dataclass
class DelayProblem:
    """A PICOS model of a delay-dependent condition with handles on its unknowns and level t."""

    problem: picos.Problem
    unknowns: dict[str, picos.expressions.AffineExpression]
    level: picos.RealVariable

    def certificate(self) -> dict[str, np.ndarray]:
        """The unknowns' values after a solve, as numpy arrays."""
        return {
            key: np.array(var.value, dtype=float).reshape(var.shape)
            for key, var in self.unknowns.items()
        }


def _expression(inequality: MatrixInequality, unknowns: dict) -> picos.expressions.Expression:
    """sum of coef * left' U right (+ transpose): the PICOS twin of ``inequality_matrix``."""
    total = 0
    for term in inequality.terms:
        left = picos.Constant(term.coef * term.left.T)
        product = left * unknowns[term.unknown] * picos.Constant(term.right)
        total = total + (product + product.T if term.he else product)
    return total


def build_delay_problem(condition: DelayCondition) -> DelayProblem:
    """Build the PICOS problem "minimise t" of `condition` with the normalisation (A14).

    Parameters
    ----------
    condition : DelayCondition
        The constant data of the condition, from
        :func:`~dobc_control.lmi.delay_dependent_check.delay_condition`.

    Returns
    -------
    DelayProblem
    """
    unknowns: dict[str, picos.expressions.AffineExpression] = {}
    for name, (rows, cols, symmetric) in condition.unknowns.items():
        if symmetric:
            unknowns[name] = picos.SymmetricVariable(name, rows)
        else:
            unknowns[name] = picos.RealVariable(name, (rows, cols))
    t = picos.RealVariable("t")
    problem = picos.Problem()
    problem.set_objective("min", t)
    for inequality in condition.inequalities:
        M = _expression(inequality, unknowns)
        eye = picos.I(inequality.size)
        if inequality.sense < 0:
            problem.add_constraint(M << t * eye)
        else:
            problem.add_constraint(M >> -t * eye)
    problem.add_constraint(sum(picos.trace(unknowns[k]) for k in condition.normalised) == 1)
    return DelayProblem(problem=problem, unknowns=unknowns, level=t)
