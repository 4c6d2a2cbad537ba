"""Solve PICOS conic problems with the Clarabel interior-point solver.

PICOS 2.6 ships no Clarabel interface, so this module translates a
:class:`picos.Problem` into Clarabel's standard form

.. math::

    \\min_x \\tfrac12 x^\\top P x + q^\\top x
    \\quad\\text{s.t.}\\quad A x + s = b,\\; s \\in \\mathcal{K},

solves it and writes the primal solution back into the PICOS variables.  The
module knows nothing about control; it only understands PICOS expressions.

Supported problems have a linear (affine) objective -- minimise, maximise or
find -- real continuous variables (plain, symmetric, skew-symmetric, triangular,
optionally with PICOS bounds) and constraints of these kinds:

============================  ==========================================
PICOS constraint              Clarabel cone
============================  ==========================================
``AffineConstraint`` (``==``)  ``ZeroConeT``
``AffineConstraint`` (<=, >=)  ``NonnegativeConeT`` (elementwise)
``AbsoluteValueConstraint``    ``NonnegativeConeT`` (two rows)
``LMIConstraint`` (>>, <<)     ``PSDTriangleConeT``
``SOCConstraint``              ``SecondOrderConeT``
``RSOCConstraint``             ``SecondOrderConeT`` (rotated to standard)
``SquaredNormConstraint``      ``SecondOrderConeT`` (as a rotated cone)
``DummyConstraint``            none (only declares a variable)
============================  ==========================================

Anything else is refused with a :class:`TypeError`.

The data are assembled without PICOS expression algebra: every expression is
mapped once to a sparse matrix over its own variables
(:meth:`~picos.expressions.AffineExpression.sparse_matrix_form`), converted to
NumPy through the CVXOPT buffers, shifted to global columns and collected as
COO triplets; a single COO-to-CSC conversion at the end builds ``A``.  LMIs are
vectorised by index arithmetic on those triplets (no ``svec`` expression and no
dense intermediate).  A symmetric variable's columns are its entries ``X[i, j]``,
``i <= j``, not PICOS's internal ``svec`` (see :attr:`ClarabelData.column_scale`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import clarabel
import numpy as np
import picos
import scipy.sparse as sp
from picos import constraints as pcons
from picos.expressions import AffineExpression

from .clarabel_data import (
    _PSD,
    ClarabelData,
    ClarabelResult,
    ConstraintRows,
    _svec_layout,
)

__all__ = [
    "SUPPORTED_CONSTRAINTS",
    "ClarabelData",
    "ClarabelResult",
    "problem_to_clarabel",
    "solve_with_clarabel",
]

#: Constraint classes the bridge translates.  Dispatch is on the exact class so
#: that subclasses with other semantics (e.g. ``ComplexLMIConstraint``) are refused.
SUPPORTED_CONSTRAINTS: tuple[type, ...] = (
    pcons.AffineConstraint,
    pcons.AbsoluteValueConstraint,
    pcons.LMIConstraint,
    pcons.SOCConstraint,
    pcons.RSOCConstraint,
    pcons.SquaredNormConstraint,
    pcons.DummyConstraint,
)

#: Variable classes whose internal vector is real and continuous.
_REAL_VARIABLE_TYPES: tuple[type, ...] = (
    picos.RealVariable,
    picos.SymmetricVariable,
    picos.SkewSymmetricVariable,
    picos.LowerTriangularVariable,
    picos.UpperTriangularVariable,
)

# Cone groups in the order their rows appear in ``A``; equalities first because
# that is the layout Clarabel's presolve and the KKT ordering expect most often.
_ZERO, _NONNEG, _SOC = "zero", "nonneg", "soc"
_GROUP_ORDER = (_ZERO, _NONNEG, _SOC, _PSD)

_SQRT2 = math.sqrt(2.0)


# ----------------------------------------------------------------------------
# Expression -> sparse triplets
# ----------------------------------------------------------------------------


def _np(cvx: Any, dtype: type) -> np.ndarray:
    """Copy a CVXOPT dense matrix into a flat NumPy array via its buffer."""
    return np.array(cvx, dtype=dtype, copy=True).ravel(order="F")


def _linear_map(
    expr: AffineExpression, var_offsets: Mapping[Any, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Triplets of ``vec(expr) = M x + c`` over the global column layout.

    Only the expression's own variables are passed to PICOS so the cost scales
    with the expression, not with the problem; PICOS's SciPy conversion goes
    through Python tuples, so the CVXOPT buffers are read directly instead.

    Returns
    -------
    rows, cols, vals : numpy.ndarray
        COO triplets of ``M`` (rows index ``vec(expr)`` column-major).
    const : numpy.ndarray
        Dense constant ``c`` of length ``len(expr)``.
    """
    if not isinstance(expr, AffineExpression):
        raise TypeError(
            f"Expression {expr.string!r} of type {type(expr).__name__} is not a real "
            "affine expression."
        )
    try:
        variables = sorted(expr.variables, key=var_offsets.__getitem__)
    except KeyError as error:
        raise ValueError(
            f"Expression {expr.string!r} uses variable {error.args[0]} that is not "
            "registered with the problem."
        ) from None
    local: dict[Any, int] = {}
    offset = 0
    for var in variables:
        local[var] = offset
        offset += var.dim
    mat, cst = expr.sparse_matrix_form(local, dense_b=True)
    colptr, rowind, values = mat.CCS
    colptr = _np(colptr, np.int64)
    rows = _np(rowind, np.int64)
    vals = _np(values, np.float64)
    if variables:
        col_map = np.concatenate(
            [np.arange(var_offsets[v], var_offsets[v] + v.dim, dtype=np.int64) for v in variables]
        )
        cols = np.repeat(col_map, colptr[1:] - colptr[:-1])
    else:
        cols = np.empty(0, dtype=np.int64)
    return rows, cols, vals, _np(cst, np.float64)


class _Assembler:
    """Collects the rows of ``A x + s = b`` grouped by cone."""

    def __init__(self, var_offsets: Mapping[Any, int], n: int) -> None:
        self.var_offsets = var_offsets
        self.n = n
        self.blocks: dict[str, list] = {g: [] for g in _GROUP_ORDER}

    def term(self, expr: AffineExpression) -> tuple[np.ndarray, ...]:
        return _linear_map(expr, self.var_offsets)

    def add(
        self,
        group: str,
        parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
        const: np.ndarray,
        constraint: Any,
        shape: tuple[int, int],
        cone_dim: int = 0,
        triangle: bool = False,
    ) -> None:
        """Add a block whose cone member is ``sum(parts) x + const``.

        ``parts`` are COO triplets in block-local rows; Clarabel's ``A`` is the
        negated map and ``b`` the constant because ``s = b - A x``.
        """
        self.blocks[group].append((parts, const, constraint, shape, cone_dim, triangle))

    def build(self, n: int) -> tuple[sp.csc_matrix, np.ndarray, list, dict]:
        rows_all, cols_all, vals_all, b_all, cones = [], [], [], [], []
        constraint_rows: dict[Any, ConstraintRows] = {}
        offset = 0
        for group in _GROUP_ORDER:
            group_start = offset
            for parts, const, constraint, shape, cone_dim, triangle in self.blocks[group]:
                size = len(const)
                for rows, cols, vals in parts:
                    rows_all.append(rows + offset)
                    cols_all.append(cols)
                    vals_all.append(-vals)
                b_all.append(const)
                if constraint is not None:
                    constraint_rows[constraint] = ConstraintRows(
                        offset, offset + size, group, type(constraint).__name__, shape, triangle
                    )
                if group == _SOC:
                    cones.append(clarabel.SecondOrderConeT(size))
                elif group == _PSD:
                    cones.append(clarabel.PSDTriangleConeT(cone_dim))
                offset += size
            if offset > group_start and group == _ZERO:
                cones.append(clarabel.ZeroConeT(offset - group_start))
            elif offset > group_start and group == _NONNEG:
                cones.append(clarabel.NonnegativeConeT(offset - group_start))
        m = offset
        if rows_all:
            rows = np.concatenate(rows_all)
            cols = np.concatenate(cols_all)
            vals = np.concatenate(vals_all)
        else:
            rows = cols = np.empty(0, dtype=np.int64)
            vals = np.empty(0)
        # One COO->CSC conversion sums the duplicate entries (two triangles of an
        # LMI, both sides of an affine constraint) in compiled code.
        A = sp.csc_matrix((vals, (rows, cols)), shape=(m, n))
        A.sum_duplicates()
        A.eliminate_zeros()
        b = np.concatenate(b_all) if b_all else np.empty(0)
        return A, b, cones, constraint_rows


# ----------------------------------------------------------------------------
# Constraint translators
# ----------------------------------------------------------------------------


def _shift(part: tuple[np.ndarray, ...], row_shift: int = 0, scale: float = 1.0) -> tuple:
    rows, cols, vals = part[:3]
    return rows + row_shift, cols, vals * scale


def _add_affine(asm: _Assembler, con: Any) -> None:
    # greater - smaller >= 0 (or == 0); both sides mapped separately so that no
    # PICOS subtraction is needed.
    g, sm = asm.term(con.greater), asm.term(con.smaller)
    rows = np.concatenate([g[0], sm[0]])
    cols = np.concatenate([g[1], sm[1]])
    vals = np.concatenate([g[2], -sm[2]])
    const = g[3] - sm[3]
    group = _ZERO if con.is_equality() else _NONNEG
    shape = con.lhs.shape
    triangle = False
    if shape[0] == shape[1] > 1 and _is_symmetric_map(rows, cols, vals, const, shape[0], asm.n):
        # A symmetric matrix (in)equality states every off-diagonal condition
        # twice; the duplicate rows make the equality block rank deficient and
        # double the inequality work, so only the upper triangle is kept.
        rows, cols, vals, const = _upper_triangle_rows(rows, cols, vals, const, shape[0])
        triangle = True
    asm.add(group, [(rows, cols, vals)], const, con, shape, triangle=triangle)


def _is_symmetric_map(
    rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, const: np.ndarray, n: int, ncols: int
) -> bool:
    """Whether ``vec(E) = M x + c`` satisfies ``E = E'`` identically in ``x``."""
    k = np.arange(n * n)
    transpose = (k % n) * n + k // n
    # Constant as an extra column so one comparison covers the whole map.
    r = np.concatenate([rows, k])
    c = np.concatenate([cols, np.full(n * n, ncols)])
    v = np.concatenate([vals, const])
    M = sp.csr_matrix((v, (r, c)), shape=(n * n, ncols + 1))
    diff = M - M[transpose]
    if diff.nnz == 0:
        return True
    scale = max(1.0, float(np.abs(M.data).max(initial=0.0)))
    return float(np.abs(diff.data).max()) <= 1e-12 * scale


def _upper_triangle_rows(
    rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, const: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Keep the rows ``(i, j)``, ``i <= j``, renumbered upper triangle by columns."""
    index, _ = _svec_layout(n)
    k = np.arange(n * n)
    upper = (k % n) <= (k // n)
    keep = upper[rows]
    new_const = np.empty(n * (n + 1) // 2)
    new_const[index[upper]] = const[upper]
    return index[rows[keep]], cols[keep], vals[keep], new_const


def _add_absolute(asm: _Assembler, con: Any) -> None:
    # |x| <= t  <=>  t - x >= 0 and t + x >= 0; linear rows are cheaper than a
    # 2-dimensional second-order cone.
    x, t = asm.term(con.signedScalar), asm.term(con.upperBound)
    parts = [t[:3], _shift(x, 0, -1.0), _shift(t, 1), _shift(x, 1)]
    asm.add(_NONNEG, parts, np.array([t[3][0] - x[3][0], t[3][0] + x[3][0]]), con, (2, 1))


def _add_lmi(asm: _Assembler, con: Any) -> None:
    psd = con.psd  # cached by PICOS when the constraint was created
    n = psd.shape[0]
    rows, cols, vals, const = asm.term(psd)
    index, weight = _svec_layout(n)
    dim = n * (n + 1) // 2
    svec_const = np.bincount(index, weights=const * weight, minlength=dim)
    asm.add(_PSD, [(index[rows], cols, vals * weight[rows])], svec_const, con, (n, n), n)


def _add_soc(asm: _Assembler, con: Any) -> None:
    # Cone member (t, vec(x)) with ||x|| <= t.
    t, x = asm.term(con.ub), asm.term(con.ne)
    asm.add(_SOC, [t[:3], _shift(x, 1)], np.concatenate([t[3], x[3]]), con, con.ne.shape)


def _add_rotated(asm: _Assembler, con: Any, x_expr: Any, u1: tuple, u2: tuple) -> None:
    # ||x||^2 <= u1 u2, u1, u2 >= 0  <=>  (u1 + u2, 2 x, u1 - u2) in the standard
    # second-order cone, since (u1 + u2)^2 - (u1 - u2)^2 = 4 u1 u2.
    x = asm.term(x_expr)
    k = len(x[3])
    parts = [u1[:3], u2[:3], _shift(x, 1, 2.0), _shift(u1, k + 1), _shift(u2, k + 1, -1.0)]
    const = np.concatenate([u1[3] + u2[3], 2.0 * x[3], u1[3] - u2[3]])
    asm.add(_SOC, parts, const, con, (k + 2, 1))


def _add_rsoc(asm: _Assembler, con: Any) -> None:
    _add_rotated(asm, con, con.ne, asm.term(con.ub1), asm.term(con.ub2))


def _add_squared_norm(asm: _Assembler, con: Any) -> None:
    one = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.ones(1))
    _add_rotated(asm, con, con.squaredNorm.fullroot, asm.term(con.upperBound), one)


def _add_dummy(asm: _Assembler, con: Any) -> None:
    # Only declares its variables, which are already columns of A.
    return None


_TRANSLATORS = {
    pcons.AffineConstraint: _add_affine,
    pcons.AbsoluteValueConstraint: _add_absolute,
    pcons.LMIConstraint: _add_lmi,
    pcons.SOCConstraint: _add_soc,
    pcons.RSOCConstraint: _add_rsoc,
    pcons.SquaredNormConstraint: _add_squared_norm,
    pcons.DummyConstraint: _add_dummy,
}


def _add_bounds(asm: _Assembler, var: Any, offset: int) -> None:
    # PICOS's own ``bound_constraint`` mis-sizes its matrix when only some
    # entries are bounded, so the rows are written directly from ``bound_dicts``
    # (indices refer to the internal vector, i.e. the Clarabel columns).
    lower, upper = var.bound_dicts
    if not lower and not upper:
        return
    up_idx = np.fromiter(upper.keys(), dtype=np.int64, count=len(upper))
    lo_idx = np.fromiter(lower.keys(), dtype=np.int64, count=len(lower))
    up_val = np.fromiter(upper.values(), dtype=np.float64, count=len(upper))
    lo_val = np.fromiter(lower.values(), dtype=np.float64, count=len(lower))
    k = len(up_idx) + len(lo_idx)
    rows = np.arange(k, dtype=np.int64)
    cols = np.concatenate([up_idx, lo_idx]) + offset
    # Members u - x >= 0 and x - l >= 0.
    vals = np.concatenate([-np.ones(len(up_idx)), np.ones(len(lo_idx))])
    const = np.concatenate([up_val, -lo_val])
    asm.add(_NONNEG, [(rows, cols, vals)], const, None, (k, 1))


# ----------------------------------------------------------------------------
# Public functions
# ----------------------------------------------------------------------------


def problem_to_clarabel(problem: picos.Problem) -> ClarabelData:
    """Translate a PICOS problem into Clarabel data.

    Parameters
    ----------
    problem : picos.Problem
        Problem with a linear objective, real continuous variables and
        constraints among :data:`SUPPORTED_CONSTRAINTS`.  It is not modified.

    Returns
    -------
    ClarabelData
        ``P, q, A, b, cones, var_offsets`` (unpackable) plus the objective
        offset and sign and the row range of every constraint.

    Raises
    ------
    TypeError
        For a non-affine objective, a variable that is not real and continuous,
        a problem with parameters, or an unsupported constraint kind.
    """
    if problem.parameters:
        names = ", ".join(problem.parameters)
        raise TypeError(f"Problems with parameters are not supported (found {names}).")

    var_offsets: dict[Any, int] = {}
    n = 0
    for var in problem.variables.values():
        if type(var) not in _REAL_VARIABLE_TYPES:
            raise TypeError(
                f"Variable {var.name!r} of kind {type(var).__name__} is not supported; "
                "only real continuous variables can be passed to Clarabel."
            )
        var_offsets[var] = n
        n += var.dim

    direction, function = problem.no.direction, problem.no.function
    if not isinstance(function, AffineExpression):
        raise TypeError(
            f"Objective {function.string!r} of type {type(function).__name__} is not "
            "affine; only linear objectives are supported."
        )
    sign = -1.0 if direction == picos.Objective.MAX else 1.0
    _, cols, vals, const = _linear_map(function, var_offsets)
    q = np.zeros(n)
    np.add.at(q, cols, vals)
    q *= sign

    asm = _Assembler(var_offsets, n)
    for con in problem.constraints.values():
        translator = _TRANSLATORS.get(type(con))
        if translator is None:
            supported = ", ".join(c.__name__ for c in SUPPORTED_CONSTRAINTS)
            raise TypeError(
                f"Constraint {con} of kind {type(con).__name__} is not supported by "
                f"the Clarabel bridge (supported kinds: {supported})."
            )
        translator(asm, con)
    for var, offset in var_offsets.items():
        _add_bounds(asm, var, offset)

    A, b, cones, constraint_rows = asm.build(n)
    scale = _column_scale(var_offsets, n)
    A.data *= np.repeat(scale, np.diff(A.indptr))
    return ClarabelData(
        P=sp.csc_matrix((n, n)),
        q=q * scale,
        A=A,
        b=b,
        cones=cones,
        var_offsets=var_offsets,
        objective_offset=float(const[0]) if len(const) else 0.0,
        objective_sign=sign,
        constraint_rows=constraint_rows,
        column_scale=scale,
    )


def _column_scale(var_offsets: Mapping[Any, int], n: int) -> np.ndarray:
    """The scale from Clarabel's columns to PICOS's internal vectors (see :class:`ClarabelData`).

    Passing a symmetric variable's entries rather than its ``svec`` is how CVXPY poses such
    problems, and Clarabel's path depends on it: on the package's largest LMI, with norm bounds
    posed as CVXPY poses them too, Clarabel then receives CVXPY's problem up to the order of the
    columns and round-off (the tests compare the two on (14)), and takes CVXPY's iterations
    give or take one either way, as CVXPY's own problem does when only its columns are
    reordered (24 instead of 27 at 14 states, where either change alone gave 27 or 28).
    """
    scale = np.ones(n)
    for var, offset in var_offsets.items():
        if isinstance(var, picos.SymmetricVariable):
            columns = np.arange(var.shape[0])
            block = np.full(var.dim, _SQRT2)
            block[columns * (columns + 3) // 2] = 1.0  # the diagonal, upper triangle by columns
            scale[offset : offset + var.dim] = block
    return scale


def _make_settings(
    tol_gap_abs: float,
    tol_gap_rel: float,
    tol_feas: float,
    max_iter: int,
    time_limit: float | None,
    verbose: bool,
    extra: Mapping[str, Any],
) -> clarabel.DefaultSettings:
    settings = clarabel.DefaultSettings()
    settings.tol_gap_abs = float(tol_gap_abs)
    settings.tol_gap_rel = float(tol_gap_rel)
    settings.tol_feas = float(tol_feas)
    settings.max_iter = int(max_iter)
    settings.time_limit = math.inf if time_limit is None else float(time_limit)
    settings.verbose = bool(verbose)
    for name, value in extra.items():
        try:
            setattr(settings, name, value)
        except AttributeError:
            raise TypeError(f"Unknown Clarabel setting {name!r}.") from None
    return settings


def solve_with_clarabel(
    problem: picos.Problem,
    *,
    tol_gap_abs: float = 1e-8,
    tol_gap_rel: float = 1e-8,
    tol_feas: float = 1e-8,
    max_iter: int = 200,
    time_limit: float | None = None,
    verbose: bool = False,
    **settings: Any,
) -> ClarabelResult:
    """Solve a PICOS conic problem with Clarabel and write back the solution.

    Parameters
    ----------
    problem : picos.Problem
        See :func:`problem_to_clarabel` for what is supported.
    tol_gap_abs, tol_gap_rel, tol_feas : float
        Clarabel's absolute/relative duality-gap and feasibility tolerances.
    max_iter : int
        Iteration limit.
    time_limit : float or None
        Wall-clock limit in seconds (``None``: unlimited).
    verbose : bool
        Let Clarabel print its progress.
    **settings
        Any further attribute of :class:`clarabel.DefaultSettings`, e.g.
        ``chordal_decomposition_enable=False``.

    Returns
    -------
    ClarabelResult
        Status, objective, timings and raw vectors.  When the status is
        ``Solved`` or ``AlmostSolved`` every problem variable's ``value`` is set
        to the solution; otherwise variables are left unchanged.  Infeasible or
        unbounded problems do not raise.

    Raises
    ------
    TypeError
        For unsupported problem content or an unknown Clarabel setting.
    """
    clarabel_settings = _make_settings(
        tol_gap_abs, tol_gap_rel, tol_feas, max_iter, time_limit, verbose, settings
    )

    start = time.perf_counter()
    data = problem_to_clarabel(problem)
    setup_time = time.perf_counter() - start

    start = time.perf_counter()
    solver = clarabel.DefaultSolver(data.P, data.q, data.A, data.b, data.cones, clarabel_settings)
    solver_setup_time = time.perf_counter() - start
    solution = solver.solve()

    status = str(solution.status)
    solved = status == "Solved"
    almost = status == "AlmostSolved"
    x = np.asarray(solution.x, dtype=float)
    objective = dual_objective = None
    if solved or almost:
        objective = float(data.objective_sign * (data.q @ x) + data.objective_offset)
        dual_objective = float(data.objective_sign * solution.obj_val_dual + data.objective_offset)
        internal = x if data.column_scale is None else x * data.column_scale
        for var, offset in data.var_offsets.items():
            var.internal_value = internal[offset : offset + var.dim]

    return ClarabelResult(
        status=status,
        solved=solved,
        almost_solved=almost,
        objective=objective,
        dual_objective=dual_objective,
        iterations=int(solution.iterations),
        solve_time=float(solution.solve_time),
        setup_time=setup_time,
        solver_setup_time=solver_setup_time,
        x=x,
        s=np.asarray(solution.s, dtype=float),
        z=np.asarray(solution.z, dtype=float),
        data=data,
    )
