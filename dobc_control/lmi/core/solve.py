"""One entry point to solve a PICOS LMI problem, and the record of a solve checked before it is
believed.

:func:`solve_problem` knows nothing of control. A solver's crash or a non-optimal stop is reported
in the returned status, never raised: whether a solution is believed is decided afterwards, by an
independent numpy check that :class:`SolvedLMI` runs (:meth:`SolvedLMI.verified`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

import clarabel
import numpy as np
import picos
from numpy.typing import NDArray

from ...exceptions import InfeasibleLMIError
from ..core.clarabel import solve_with_clarabel

__all__ = ["CheckReport", "SolvedLMI", "read_values", "solve_lmi", "solve_problem"]


class CheckReport(Protocol):
    """What an independent numpy check of an LMI certificate reports (e.g. CertificateReport)."""

    feasible: bool
    max_eig: float
    violated_blocks: list[str]


Report = TypeVar("Report", bound=CheckReport)


@dataclass
class SolvedLMI(Generic[Report]):
    """One solve of an LMI problem ``minimise t s.t. M <= t I, ...``: the solver's word, to be
    checked before it is believed.

    Attributes
    ----------
    certificate : dict or None
        The unknowns' values as numpy arrays (None when the solver returned no solution).
    info : dict
        The solver's description of the solve (:func:`solve_problem`) and the level ``t``.
    check : callable
        ``check(certificate) -> report``: the numpy check of the LMI at a certificate, independent
        of the solver (for (14), :func:`~dobc_control.lmi.theorem1.check.check_certificate`).
    lmi : str
        How refusals name the LMI, e.g. ``"LMI (14)"``.
    alpha : tuple of float or None
        The point the LMI was posed at (Theorem 1's alpha_1..alpha_4, or the scalars of
        (S11)), for the refusal's record.
    point_name : str
        The point's name in a refusal: ``"alpha"`` or ``"scalars"``.
    """

    certificate: dict[str, NDArray] | None
    info: dict[str, Any]
    check: Callable[[Mapping[str, NDArray]], Report]
    lmi: str = "LMI (14)"
    alpha: tuple[float, ...] | None = None
    point_name: str = "alpha"

    @property
    def level(self) -> float:
        """The solver's level t (``inf`` when it returned none); t < 0 claims a certificate."""
        t = self.info.get("t")
        return math.inf if t is None or not math.isfinite(t) else t

    def refusal(self, reason: str) -> InfeasibleLMIError:
        """The error that reports this solve as no certificate, with its status, t and alpha."""
        return InfeasibleLMIError(
            reason,
            status=self.info.get("status", ""),
            t=self.info.get("t"),
            alpha=self.alpha,
            point_name=self.point_name,
        )

    def verified(self) -> Report:
        """The numpy check of the certificate; raises InfeasibleLMIError unless it certifies."""
        if self.certificate is None:
            raise self.refusal(f"the solver returned no solution of {self.lmi}")
        if not self.level < 0:
            raise self.refusal(
                f"{self.lmi} is infeasible: the best level t of M <= t I is not negative"
            )
        report = self.check(self.certificate)
        if not report.feasible:
            raise self.refusal(
                f"the solver's solution fails the independent check of {self.lmi} (largest "
                f"eigenvalue {report.max_eig:+.3g}; violated: "
                f"{', '.join(report.violated_blocks) or 'none'})"
            )
        return report


def read_values(unknowns: Mapping[str, Any]) -> dict[str, NDArray]:
    """The values of PICOS expressions after a solve, as dense numpy arrays of their shapes.

    PICOS may hold a value as a CVXOPT sparse matrix (for instance for a sparse plant);
    its ``np`` property converts either kind.
    """
    return {
        key: np.array(expr.np, dtype=float).reshape(expr.shape) for key, expr in unknowns.items()
    }


def solve_lmi(
    problem: picos.Problem,
    unknowns: Mapping[str, Any],
    level: picos.RealVariable,
    check: Callable[[Mapping[str, NDArray]], Report],
    *,
    solver: str = "clarabel",
    options: Mapping[str, Any] | None = None,
    lmi: str = "LMI (14)",
    alpha: tuple[float, ...] | None = None,
    point_name: str = "alpha",
) -> SolvedLMI[Report]:
    """Solve an LMI problem posed as ``minimise level`` and read its certificate back.

    Parameters
    ----------
    problem : picos.Problem
    unknowns : mapping of str to PICOS variables
        The unknowns whose values make the certificate.
    level : picos.RealVariable
        The objective t.
    check : callable
        The numpy check that :meth:`SolvedLMI.verified` runs on the certificate.
    solver, options
        As for :func:`solve_problem`.
    lmi, alpha, point_name
        As for :class:`SolvedLMI`.

    Returns
    -------
    SolvedLMI
        Not yet believed: call :meth:`SolvedLMI.verified`.
    """
    info = solve_problem(problem, solver, options)
    ok = info.pop("ok")
    certificate = None
    info["t"] = None
    if ok and level.value is not None:
        info["t"] = float(level.np)
        certificate = read_values(unknowns)
    return SolvedLMI(
        certificate=certificate, info=info, check=check, lmi=lmi, alpha=alpha, point_name=point_name
    )


def solve_problem(
    problem: picos.Problem, solver: str = "clarabel", options: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Solve `problem` and describe the outcome; variable values are set when ``ok`` is True.

    Parameters
    ----------
    problem : picos.Problem
    solver : str
        ``"clarabel"`` (through
        :func:`~dobc_control.lmi.core.clarabel.solve_with_clarabel`) or the name
        of an SDP solver that PICOS has installed (e.g. ``"cvxopt"``).
    options : mapping, optional
        Clarabel settings (attributes of :class:`clarabel.DefaultSettings`), or PICOS options.

    Returns
    -------
    dict
        ``name``, ``status`` (the solver's own word), ``ok`` (a solution was returned),
        ``iterations`` and ``solve_time`` where known, and ``time`` (wall clock).

    Raises
    ------
    ValueError
        If `solver` is neither ``"clarabel"`` nor an installed PICOS solver, or an option is not
        a Clarabel setting.
    """
    options = dict(options or {})
    start = time.perf_counter()
    info: dict[str, Any] = {"name": solver}
    if solver == "clarabel":
        _check_clarabel_settings(options)
        result = solve_with_clarabel(problem, **options)
        info.update(
            status=result.status, iterations=result.iterations, solve_time=result.solve_time
        )
        info["ok"] = result.status in ("Solved", "AlmostSolved")
    else:
        available = picos.available_solvers()
        if solver not in available:
            raise ValueError(
                f"solver must be 'clarabel' or one of PICOS's installed solvers {available}; "
                f"got {solver!r}"
            )
        try:
            solution = problem.solve(solver=solver, primals=None, **options)
        except Exception as exc:  # a solver's crash is an answer about the LMI, not a traceback
            info.update(status=f"solver error: {type(exc).__name__}: {exc}", ok=False)
        else:
            optimal = picos.modeling.solution.SS_OPTIMAL
            info["status"] = str(solution.claimedStatus)
            info["solve_time"] = getattr(solution, "searchTime", None)
            info["ok"] = optimal in (solution.primalStatus, solution.claimedStatus)
    info["time"] = time.perf_counter() - start
    return info


def _check_clarabel_settings(options: Mapping[str, Any]) -> None:
    defaults = clarabel.DefaultSettings()
    unknown = sorted(name for name in options if not hasattr(defaults, name))
    if unknown:
        raise ValueError(
            f"solver_options: {', '.join(map(repr, unknown))} is not a Clarabel setting "
            "(see clarabel.DefaultSettings); design switches such as observer_decay are "
            "keywords of dobc_design"
        )
