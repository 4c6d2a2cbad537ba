"""Design by Theorem 1: solve LMI (14), check it, and return the controller-observer pair.

The entry point :func:`dobc_design` is shaped like :func:`control.lqr`: it takes the two models
(or their raw matrices) and returns the gains' systems. Data flows one way: models -> LMI (14)
-> solver -> independent certificate check -> gains K = Y X^-1, L = P2^-1 H -> ControllerObserver.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_matrix
from .exceptions import InfeasibleLMIError
from .lmi.certificate import CertificateReport, check_certificate
from .lmi.data import Theorem1Data, check_alpha
from .lmi.solve import solve_problem
from .lmi.theorem1 import build_theorem1_problem
from .systems import ExosystemDisturbance, PicklableStateSpace, UncertainDelaySystem

__all__ = ["ControllerObserver", "dobc_design", "verify_certificate"]

Alpha = tuple[float, float, float, float]


@dataclass(eq=False)
class ControllerObserver:
    r"""The composite controller (11)-(13) and the disturbance observer (8), as a pair.

    Unpacks as ``controller, observer = pair``; both are :class:`control.StateSpace` systems:

    * ``controller``: static, inputs ``[x, d_hat]``, output ``u = K x - d_hat`` (11)-(13)
      (``u = K x`` when ``compensate`` is False);
    * ``observer``: state :math:`\varsigma`, inputs ``[x, x(t - tau), u]``, output
      :math:`\hat d = V(\varsigma - L x)`, with
      :math:`\dot\varsigma = (W + LBV)(\varsigma - Lx) + L(Ax + A_d x(t-\tau) + Bu)` (8).

    Attributes
    ----------
    K : ndarray, shape (m, n)
        State-feedback gain, K = Y X^-1.
    L : ndarray, shape (q, n)
        Observer gain, L = P2^-1 H.
    alpha : tuple of 4 floats or None
        The alpha_1..alpha_4 of the LMI solved (None for gains given by hand).
    margin : float or None
        Largest eigenvalue of the matrix of (14) at the certificate, recomputed with numpy;
        negative for every design returned by :func:`dobc_design`.
    certificate : dict or None
        The unknowns of Theorem 1: ``X, P1_bar, P2, H, Y, Q1_bar, Q2_bar, Q3_bar, Q4_bar``.
    report : CertificateReport or None
        The independent check of (14) at the certificate.
    solver : dict
        Solver name, status, level t, times and iteration count (and the alpha search's log).
    compensate : bool
        Whether the controller subtracts the disturbance estimate.
    """

    controller: PicklableStateSpace
    observer: PicklableStateSpace
    K: NDArray
    L: NDArray
    alpha: Alpha | None = None
    margin: float | None = None
    certificate: dict[str, NDArray] | None = None
    report: CertificateReport | None = field(default=None, repr=False)
    solver: dict[str, Any] = field(default_factory=dict)
    compensate: bool = True

    def __iter__(self) -> Iterator[PicklableStateSpace]:
        return iter((self.controller, self.observer))

    def __len__(self) -> int:
        return 2

    def __getitem__(self, index: int) -> PicklableStateSpace:
        return (self.controller, self.observer)[index]

    @property
    def observer_error_matrix(self) -> NDArray:
        """W + L B V, the nominal observer-error dynamics of (10) (the observer's A matrix)."""
        return self.observer.A

    @classmethod
    def from_gains(
        cls,
        plant: UncertainDelaySystem,
        exo: ExosystemDisturbance,
        K: ArrayLike,
        L: ArrayLike,
        *,
        compensate: bool = True,
        **metadata: Any,
    ) -> ControllerObserver:
        """Build the pair from given gains, such as the paper's printed K and L.

        Parameters
        ----------
        plant : UncertainDelaySystem
        exo : ExosystemDisturbance
        K : array_like, shape (m, n)
        L : array_like, shape (q, n)
        compensate : bool
            False gives u = K x, with the observer still running (for comparisons).
        **metadata
            ``alpha``, ``margin``, ``certificate``, ``report``, ``solver``, as for a design.
        """
        data = Theorem1Data.from_models(plant, exo)
        n, m, q, _, _ = data.sizes
        K = as_matrix(K, "K", (m, n))
        L = as_matrix(L, "L", (q, n))
        x_labels = list(plant.state_labels)
        u_labels = list(plant.input_labels)
        d_hat_labels = [f"d_hat[{j}]" for j in range(m)]
        feedthrough = np.hstack([K, -np.eye(m) if compensate else np.zeros((m, m))])
        controller = PicklableStateSpace(
            np.zeros((0, 0)),
            np.zeros((0, n + m)),
            np.zeros((m, 0)),
            feedthrough,
            inputs=x_labels + d_hat_labels,
            outputs=u_labels,
            name="dobc_controller",
        )
        A, Ad, B, W, V = data.A, data.Ad, data.B, data.W, data.V
        error = W + L @ B @ V
        observer = PicklableStateSpace(
            error,
            np.hstack([L @ A - error @ L, L @ Ad, L @ B]),
            V,
            np.hstack([-V @ L, np.zeros((m, n)), np.zeros((m, m))]),
            inputs=x_labels + [_delayed_label(s) for s in x_labels] + u_labels,
            outputs=d_hat_labels,
            states=[f"sigma[{i}]" for i in range(q)],
            name="disturbance_observer",
        )
        return cls(
            controller=controller, observer=observer, K=K, L=L, compensate=compensate, **metadata
        )

    def without_compensation(self) -> ControllerObserver:
        """The same K and observer with u = K x (the baseline that ignores d_hat)."""
        m = self.K.shape[0]
        controller = PicklableStateSpace(
            self.controller.A,
            self.controller.B,
            self.controller.C,
            np.hstack([self.K, np.zeros((m, m))]),
            inputs=self.controller.input_labels,
            outputs=self.controller.output_labels,
            name="state_feedback",
        )
        return replace(self, controller=controller, compensate=False)

    def __str__(self) -> str:
        lines = [
            "ControllerObserver (DOBC, Theorem 1)"
            + ("" if self.compensate else ", without compensation u_c")
        ]
        if self.alpha is not None:
            lines.append("alpha = (" + ", ".join(f"{a:.4g}" for a in self.alpha) + ")")
        if self.margin is not None:
            lines.append(f"margin (largest eigenvalue of (14), numpy) = {self.margin:+.6g}")
        if self.solver:
            keys = ("name", "status", "t", "time")
            lines.append(
                "solver: "
                + ", ".join(f"{k}={_fmt(self.solver[k])}" for k in keys if k in self.solver)
            )
        lines += [
            "K =",
            _indent(self.K),
            "L =",
            _indent(self.L),
            "eig(W + L B V) = " + _fmt(np.linalg.eigvals(self.observer.A)),
        ]
        return "\n".join(lines)

    def __repr__(self) -> str:
        margin = "None" if self.margin is None else f"{self.margin:.4g}"
        return (
            f"<ControllerObserver n={self.K.shape[1]} m={self.K.shape[0]} "
            f"q={self.L.shape[0]} margin={margin} compensate={self.compensate}>"
        )


def dobc_design(
    plant: UncertainDelaySystem | ArrayLike,
    exo: ExosystemDisturbance | ArrayLike,
    *args: ArrayLike,
    alpha: ArrayLike | str = (1.0, 1.0, 1.0, 1.0),
    solver: str = "clarabel",
    bound: float = 1e4,
    observer_decay: float = 0.0,
    compensate: bool = True,
    solver_options: Mapping[str, Any] | None = None,
    search_box: tuple[float, float] = (1e-3, 1e3),
    **kwargs: Any,
) -> ControllerObserver:
    """Design the DOBC of Theorem 1: solve LMI (14) and return the controller-observer pair.

    Call it like :func:`control.lqr`, with the two models::

        design = dobc_design(plant, exo, alpha=(1, 1, 1, 1))

    or with raw matrices ``dobc_design(A, B, Ad, W, V, Dunc=..., E1=..., E2=..., tau_rate=...)``.

    (14) is posed as ``minimise t subject to M <= t I, X, P1_bar, P2 >= -t I`` with every unknown
    bounded in Frobenius norm by `bound`, so that an infeasible LMI shows as t >= 0. The returned
    certificate is then checked with numpy (:func:`verify_certificate`), independently of the
    solver: only a certificate that passes gives gains.

    Parameters
    ----------
    plant : UncertainDelaySystem or array_like
        The plant (1)-(4), or its A matrix (then `exo` is B and `args` are Ad, W, V).
    exo : ExosystemDisturbance or array_like
        The exosystem (6), or B in the raw-matrix form.
    *args : array_like
        Ad, W, V in the raw-matrix form.
    alpha : tuple of 4 positive floats, or "search"
        alpha_1..alpha_4 of Theorem 1. ``"search"`` runs the search of Remark 2: a compass
        search in log10(alpha) over `search_box` for the smallest level t (the best margin).
    solver : str
        ``"clarabel"`` (default, through a bridge from PICOS) or any SDP solver PICOS knows
        (e.g. ``"cvxopt"``, ``"mosek"``).
    bound : float
        Norm bound on the unknowns (as MATLAB's ``feasp`` feasibility radius).
    observer_decay : float
        beta >= 0. When positive, also require every eigenvalue of W + L B V to have real part
        below -beta (the LMI P2 (W + LBV) + (W + LBV)' P2 < -2 beta P2, beside (14)). Theorem 1
        alone leaves the observer's speed free, and its feasibility optimum can be a slow
        observer; this shapes it without touching (14).
    compensate : bool
        False gives u = K x with the observer still running (a baseline).
    solver_options : mapping, optional
        Passed to the solver (Clarabel settings, or PICOS options).
    search_box : (float, float)
        The box of each alpha_i for ``alpha="search"``.
    **kwargs
        In the raw-matrix form: ``Dunc``, ``E1``, ``E2``, ``tau_rate`` (and any keyword of
        :class:`UncertainDelaySystem`).

    Returns
    -------
    ControllerObserver
        ``controller, observer`` with K, L, alpha, margin, certificate and solver information.

    Raises
    ------
    ValueError
        Bad input, or an exosystem mode that B V cannot see (no L can stabilise (10)).
    InfeasibleLMIError
        (14) could not be certified feasible at `alpha` (or anywhere the search looked).

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> design = dc.dobc_design(fighter.plant(), fighter.exosystem())
    >>> controller, observer = design
    >>> bool(design.margin < 0)
    True
    """
    plant, exo = _models(plant, exo, args, kwargs)
    data = Theorem1Data.from_models(plant, exo)
    hidden = data.undetectable_modes()
    if hidden.size:
        raise ValueError(
            "exo: the exosystem modes " + _fmt(hidden) + " are not observable through B V, so no "
            "observer gain L can make the error dynamics W + L B V of (10) stable"
        )
    bound = float(bound)
    if not (np.isfinite(bound) and bound > 0):
        raise ValueError(f"bound must be a positive number; got {bound!r}")
    decay = float(observer_decay)
    if not (np.isfinite(decay) and decay >= 0):
        raise ValueError(f"observer_decay must be a number >= 0; got {observer_decay!r}")
    options = dict(solver_options or {})
    options["observer_decay"] = decay
    if isinstance(alpha, str):
        if alpha != "search":
            raise ValueError(f"alpha must be four positive numbers or 'search'; got {alpha!r}")
        alpha_value, solved, log = _search_alpha(data, solver, bound, options, search_box)
        solved.info["search"] = log
    else:
        alpha_value = check_alpha(alpha)
        solved = _solve_theorem1(data, alpha_value, solver, bound, options)
    report = solved.verified()
    _check_observer_decay(data, report, decay, solved)
    return ControllerObserver.from_gains(
        plant,
        exo,
        report.K,
        report.L,
        compensate=compensate,
        alpha=alpha_value,
        margin=report.max_eig,
        certificate=solved.certificate,
        report=report,
        solver=solved.info,
    )


def verify_certificate(
    plant: UncertainDelaySystem,
    exo: ExosystemDisturbance,
    certificate: Mapping[str, ArrayLike],
    alpha: ArrayLike = (1.0, 1.0, 1.0, 1.0),
) -> CertificateReport:
    """Check LMI (14) at given matrices with numpy only, trusting no solver.

    Parameters
    ----------
    plant, exo : UncertainDelaySystem, ExosystemDisturbance
    certificate : mapping
        ``X, P1_bar, P2, H, Y, Q1_bar, Q2_bar, Q3_bar, Q4_bar`` (for example ``design.certificate``
        or the paper's printed solution).
    alpha : tuple of 4 positive floats

    Returns
    -------
    CertificateReport
        ``feasible``, ``max_eig``, the smallest eigenvalues of X, P1_bar, P2, the largest of each
        diagonal block of (14), the violated blocks, and the implied K, L.
    """
    return check_certificate(Theorem1Data.from_models(plant, exo), check_alpha(alpha), certificate)


# -- solving ------------------------------------------------------------------------------------


@dataclass
class _Solved:
    """One solve of (14): the solver's word, to be checked before it is believed."""

    data: Theorem1Data
    alpha: Alpha
    certificate: dict[str, NDArray] | None
    info: dict[str, Any]

    @property
    def level(self) -> float:
        t = self.info.get("t")
        return math.inf if t is None or not math.isfinite(t) else t

    def refusal(self, reason: str) -> InfeasibleLMIError:
        """The error that reports this solve as no certificate, with its status, t and alpha."""
        return InfeasibleLMIError(
            reason, status=self.info.get("status", ""), t=self.info.get("t"), alpha=self.alpha
        )

    def verified(self) -> CertificateReport:
        """The numpy check of the certificate; raises unless it certifies (14)."""
        t = self.info.get("t")
        if self.certificate is None:
            raise self.refusal("the solver returned no solution of (14)")
        if not t < 0:
            raise self.refusal(
                "LMI (14) is infeasible: the best level t of M <= t I is not negative"
            )
        report = check_certificate(self.data, self.alpha, self.certificate)
        if not report.feasible:
            raise self.refusal(
                "the solver's solution fails the independent check of (14) (largest eigenvalue "
                f"{report.max_eig:+.3g}; violated: {', '.join(report.violated_blocks) or 'none'})"
            )
        return report


def _check_observer_decay(
    data: Theorem1Data, report: CertificateReport, decay: float, solved: _Solved
) -> None:
    """Recompute the observer's slowest mode from L, independently of the solver."""
    if decay <= 0:
        return
    slowest = float(np.max(np.linalg.eigvals(data.W + report.L @ data.B @ data.V).real))
    if slowest >= -decay * (1 - 1e-6):
        raise solved.refusal(
            f"the solution's observer W + L B V has a mode at real part {slowest:.6g}, not below "
            f"-observer_decay = {-decay:g}"
        )


def _solve_theorem1(
    data: Theorem1Data, alpha: Alpha, solver: str, bound: float, options: dict[str, Any]
) -> _Solved:
    start = time.perf_counter()
    options = dict(options)
    decay = options.pop("observer_decay", 0.0)
    normalised = options.pop("normalised", False)
    model = build_theorem1_problem(
        data, alpha, bound=bound, observer_decay=decay, normalised=normalised
    )
    built = time.perf_counter()
    info = solve_problem(model.problem, solver, options)
    info["build_time"] = built - start
    info["time"] = time.perf_counter() - start
    ok = info.pop("ok")
    certificate = None
    if ok and model.level.value is not None:
        info["t"] = float(model.level.value)
        certificate = model.certificate()
    else:
        info.setdefault("t", None)
    return _Solved(data=data, alpha=alpha, certificate=certificate, info=info)


def _search_alpha(
    data: Theorem1Data,
    solver: str,
    bound: float,
    options: dict[str, Any],
    box: tuple[float, float],
) -> tuple[Alpha, _Solved, dict[str, Any]]:
    """Remark 2's search: a compass search in log10(alpha) for the smallest normalised level t.

    Each alpha is solved in the normalised form of (14) (a congruence with the same feasible set
    whose constant blocks are -I), so that the levels t of different alphas compare. Starts at
    alpha = (1, 1, 1, 1) (clipped to the box), polls the eight moves of +-step along each
    log10(alpha_i), moves to the first that improves (polling its direction first next time),
    and halves the step when none improves, from one decade down to 1/8 of a decade. The level
    t is informative on both sides of feasibility, so the search descends from an infeasible
    start towards feasible alphas.
    """
    lo, hi = (math.log10(float(b)) for b in box)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"search_box must be (low, high) with 0 < low < high; got {box!r}")
    cache: dict[tuple[float, ...], _Solved] = {}

    def solve_at(point: tuple[float, ...]) -> _Solved:
        if point not in cache:
            alpha = tuple(10.0**c for c in point)
            cache[point] = _solve_theorem1(  # type: ignore[arg-type]
                data, alpha, solver, bound, {**options, "normalised": True}
            )
        return cache[point]

    current = tuple(min(max(0.0, lo), hi) for _ in range(4))
    best = solve_at(current)
    directions = [(i, sign) for i in range(4) for sign in (1.0, -1.0)]
    step = 1.0
    while step >= 0.125 - 1e-12:
        improved = False
        for k, (i, sign) in enumerate(directions):
            point = list(current)
            point[i] = min(max(point[i] + sign * step, lo), hi)
            candidate = tuple(round(c, 6) for c in point)
            if candidate == current:
                continue
            trial = solve_at(candidate)
            if trial.level < best.level - 1e-9:
                # Opportunistic polling: take the first improvement, and try its direction first
                # next time (a successful direction tends to stay successful).
                best, current, improved = trial, candidate, True
                directions.insert(0, directions.pop(k))
                break
        if not improved:
            step /= 2
    log = {
        "solves": len(cache),
        "best_t": best.info.get("t"),
        "tried": [(s.alpha, s.info.get("t")) for s in cache.values()],
    }
    if not best.level < 0:
        raise best.refusal(
            f"LMI (14) is infeasible for every alpha the search tried in the box "
            f"[{box[0]:g}, {box[1]:g}]^4 ({len(cache)} solves)"
        )
    return best.alpha, best, log


# -- helpers ------------------------------------------------------------------------------------


def _models(
    plant: Any, exo: Any, args: tuple, kwargs: dict[str, Any]
) -> tuple[UncertainDelaySystem, ExosystemDisturbance]:
    """Accept (plant, exo) or raw matrices (A, B, Ad, W, V), as control.lqr accepts both forms."""
    if isinstance(plant, UncertainDelaySystem):
        if args or kwargs:
            extra = [f"{len(args)} positional"] if args else []
            extra += sorted(kwargs)
            raise ValueError(f"dobc_design(plant, exo, ...) got unexpected arguments: {extra}")
        if not isinstance(exo, ExosystemDisturbance):
            raise ValueError(f"exo must be an ExosystemDisturbance; got {type(exo).__name__}")
        return plant, exo
    if len(args) != 3:
        raise ValueError(
            "dobc_design takes (plant, exo) or raw matrices (A, B, Ad, W, V); got "
            f"{2 + len(args)} positional arguments"
        )
    Ad, W, V = args
    return UncertainDelaySystem(plant, exo, Ad=Ad, **kwargs), ExosystemDisturbance(W, V)


def _delayed_label(label: str) -> str:
    base, bracket, rest = label.partition("[")
    return f"{base}_tau[{rest}" if bracket else f"{label}_tau"


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, np.ndarray):
        return np.array2string(np.round(value, 6), separator=", ")
    return str(value)


def _indent(matrix: NDArray) -> str:
    return "\n".join("    " + line for line in np.array2string(matrix, precision=6).splitlines())
