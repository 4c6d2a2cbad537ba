"""Delay differential equation stepper (knows nothing about control).

:func:`solve_dde` integrates ``y'(t) = f(t, y(t), y(t - tau(t)))`` with an embedded explicit
Runge-Kutta pair (or, for stiff linear equations, Radau IIA) whose continuous extension
serves as the history and the dense output;
delays may be constant, time-varying, vanishing, several, or one per trace in batch mode.
"""

from .history import DenseHistory
from .linear import LinearRHS
from .solver import DDEResult, solve_dde
from .tableau import (
    METHODS,
    BogackiShampine32,
    DormandPrince54,
    RadauIIA5,
    RungeKuttaPair,
    Tsitouras54,
)
from .traces import solve_dde_traces

__all__ = [
    "METHODS",
    "BogackiShampine32",
    "DDEResult",
    "DenseHistory",
    "DormandPrince54",
    "LinearRHS",
    "RadauIIA5",
    "RungeKuttaPair",
    "Tsitouras54",
    "solve_dde",
    "solve_dde_traces",
]
