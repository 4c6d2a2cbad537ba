"""The data a PICOS problem becomes for Clarabel, and what a Clarabel solve returns.

The containers of the bridge (:mod:`.clarabel`): where each PICOS constraint lives among
Clarabel's rows (:class:`ConstraintRows`), the standard-form data (:class:`ClarabelData`) and
the outcome of a solve with its duals (:class:`ClarabelResult`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

__all__ = ["ClarabelData", "ClarabelResult", "ConstraintRows"]

_SQRT2 = math.sqrt(2.0)
#: The cone group of PSD constraints (see :mod:`.clarabel`).
_PSD = "psd"


# ----------------------------------------------------------------------------
# Data containers
# ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ConstraintRows:
    """Where a PICOS constraint lives in the Clarabel data.

    Attributes
    ----------
    start, stop : int
        Row range ``A[start:stop]`` of the constraint.
    cone : str
        One of ``"zero"``, ``"nonneg"``, ``"soc"`` or ``"psd"``.
    kind : str
        Name of the PICOS constraint class.
    shape : tuple of int
        Shape of the constrained PICOS expression (for reshaping duals).
    triangle : bool
        Whether only the upper triangle (by columns) of a symmetric matrix
        (in)equality was passed, its duplicate lower rows being dropped.
    """

    start: int
    stop: int
    cone: str
    kind: str
    shape: tuple[int, int]
    triangle: bool = False


@dataclass(frozen=True, eq=False)
class ClarabelData:
    """Clarabel problem data built from a PICOS problem.

    Iterating yields ``(P, q, A, b, cones, var_offsets)`` so the object can be
    unpacked like a tuple.

    Attributes
    ----------
    P : scipy.sparse.csc_matrix
        Quadratic cost (always the ``n x n`` zero matrix: objectives are linear).
    q : numpy.ndarray
        Linear cost, already negated for maximisation problems.
    A : scipy.sparse.csc_matrix
        Constraint matrix of shape ``(m, n)``.
    b : numpy.ndarray
        Constraint right-hand side of length ``m``.
    cones : list
        Clarabel cone objects whose dimensions add up to ``m``.
    var_offsets : dict
        Maps every PICOS variable to the first column of its internal
        (vectorised) representation in ``x``; it occupies ``variable.dim``
        columns.
    column_scale : numpy.ndarray
        The variable's internal value is ``column_scale * x`` column by column:
        a symmetric variable's columns are its entries ``X[i, j]``, ``i <= j``
        (upper triangle by columns), where PICOS's internal ``svec`` holds
        ``sqrt(2) X[i, j]`` off the diagonal; every other column has scale 1.
    objective_offset : float
        Constant term of the objective, in the problem's own sense.
    objective_sign : float
        ``+1.0`` for minimisation and feasibility, ``-1.0`` for maximisation:
        the problem's objective equals ``objective_sign * q @ x + objective_offset``.
    constraint_rows : dict
        Maps every translated PICOS constraint to its :class:`ConstraintRows`.
    """

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    cones: list
    var_offsets: dict
    objective_offset: float = 0.0
    objective_sign: float = 1.0
    constraint_rows: dict = field(default_factory=dict)
    column_scale: np.ndarray | None = None

    def __iter__(self) -> Iterator[Any]:
        return iter((self.P, self.q, self.A, self.b, self.cones, self.var_offsets))

    @property
    def n(self) -> int:
        """Number of scalar (internal) variables."""
        return self.A.shape[1]

    @property
    def m(self) -> int:
        """Number of constraint rows."""
        return self.A.shape[0]


@dataclass(eq=False)
class ClarabelResult:
    """Outcome of :func:`solve_with_clarabel`.

    Attributes
    ----------
    status : str
        Clarabel's status name, e.g. ``"Solved"``, ``"AlmostSolved"``,
        ``"PrimalInfeasible"``, ``"DualInfeasible"``, ``"MaxIterations"``.
    solved : bool
        ``status == "Solved"``.
    almost_solved : bool
        ``status == "AlmostSolved"`` (reduced-accuracy solution).
    objective : float or None
        Primal objective in the problem's own sense (maximisation is not
        negated), or ``None`` when there is no (almost) solved point.
    dual_objective : float or None
        Clarabel's dual objective converted to the problem's own sense.
    iterations : int
        Interior-point iterations.
    solve_time : float
        Clarabel's own solve time in seconds.
    setup_time : float
        Seconds spent building the Clarabel data from PICOS.
    solver_setup_time : float
        Seconds spent in Clarabel's constructor (equilibration, KKT analysis).
    x, s, z : numpy.ndarray
        Raw primal, slack and dual vectors as returned by Clarabel (``x`` in
        the columns of :attr:`ClarabelData.column_scale`).  For
        infeasible or unbounded problems they are Clarabel's certificates, not
        a solution.
    data : ClarabelData
        The data passed to Clarabel.
    """

    status: str
    solved: bool
    almost_solved: bool
    objective: float | None
    dual_objective: float | None
    iterations: int
    solve_time: float
    setup_time: float
    solver_setup_time: float
    x: np.ndarray
    s: np.ndarray
    z: np.ndarray
    data: ClarabelData = field(repr=False)

    @property
    def has_solution(self) -> bool:
        """Whether the variables were assigned (``Solved`` or ``AlmostSolved``)."""
        return self.solved or self.almost_solved

    def dual(self, constraint: Any) -> np.ndarray:
        """Clarabel's dual variable for one PICOS constraint.

        Parameters
        ----------
        constraint : picos.constraints.Constraint
            A constraint of the solved problem.

        Returns
        -------
        numpy.ndarray
            For affine constraints the multipliers in the constraint's shape
            (for a symmetric matrix constraint, passed as one triangle, the
            multiplier of each off-diagonal pair is split evenly between
            ``(i, j)`` and ``(j, i)``); for LMIs the symmetric dual matrix
            (``svec`` scaling undone); for second-order cones the cone vector.
            Rotated and squared-norm cones are returned in the standard-cone
            coordinates used for Clarabel.
            The sign convention is Clarabel's: the dual lies in the dual cone of
            the constraint (nonnegative for inequalities, PSD for LMIs).

        Raises
        ------
        KeyError
            If the constraint is not part of the solved problem.
        """
        rows = self.data.constraint_rows[constraint]
        block = np.array(self.z[rows.start : rows.stop])
        if rows.cone == _PSD:
            return _svec_to_matrix(block, rows.shape[0])
        if rows.triangle:
            # One multiplier stood for the pair (i, j), (j, i); split it evenly.
            n = rows.shape[0]
            mat = _svec_to_matrix(block, n) / _SQRT2
            mat[np.diag_indices(n)] *= _SQRT2
            return mat
        if rows.kind == "AffineConstraint":
            return block.reshape(rows.shape, order="F")
        return block


@functools.lru_cache(maxsize=64)
def _svec_layout(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Map ``vec`` (column-major) indices of an ``n x n`` matrix to ``svec`` rows.

    ``svec`` is Clarabel's ``PSDTriangleConeT`` layout: the upper triangle read
    by columns, off-diagonal entries times ``sqrt(2)``.  Each off-diagonal entry
    of the (symmetric) matrix is reached twice, once from each triangle, so its
    weight is ``sqrt(2) / 2`` per copy; summing the copies also symmetrises any
    round-off asymmetry PICOS tolerated.

    Returns
    -------
    index : numpy.ndarray
        ``svec`` row of every ``vec`` index (length ``n * n``).
    weight : numpy.ndarray
        Scale factor of every ``vec`` index.
    """
    k = np.arange(n * n, dtype=np.int64)
    i, j = k % n, k // n
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    index = hi * (hi + 1) // 2 + lo
    weight = np.where(i == j, 1.0, 1.0 / _SQRT2)
    index.setflags(write=False)
    weight.setflags(write=False)
    return index, weight


def _svec_to_matrix(v: np.ndarray, n: int) -> np.ndarray:
    """Invert the ``svec`` layout of :func:`_svec_layout` for a numeric vector."""
    iu, ju = np.triu_indices(n)
    order = np.lexsort((iu, ju))  # columns first, then rows: upper triangle by columns
    iu, ju = iu[order], ju[order]
    out = np.zeros((n, n))
    scale = np.where(iu == ju, 1.0, 1.0 / _SQRT2)
    out[iu, ju] = v * scale
    out[ju, iu] = v * scale
    return out
