"""Design by Theorem 1: solve LMI (14), check it, and return the controller-observer pair.

The entry point :func:`dobc_design` is shaped like :func:`control.lqr`: it takes the two models
(or their raw matrices) and returns the gains' systems. Data flows one way: models -> LMI (14)
-> solver -> independent certificate check -> gains K = Y X^-1, L = P2^-1 H -> ControllerObserver.

Sign convention: this package, like the paper, writes the state feedback as u = +K x (11).
python-control's :func:`control.lqr` and :func:`control.place` return K for u = -K x, so
``control.feedback(plant, -design.K)`` (negative feedback of -K) is the loop u = K x, and
``control.feedback(plant, design.K)`` is a different, generally unstable, loop.
"""

from __future__ import annotations

import functools
import html
import math
import numbers
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Executor
from dataclasses import dataclass, field, replace
from typing import Any

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_matrix, checked_flag, finite_number, positive_number, require_model
from .exceptions import InfeasibleLMIError, ModelTypeError, SlowObserverWarning, warn_user
from .lmi.certificate import CertificateReport, check_certificate
from .lmi.data import Theorem1Data, check_alpha
from .lmi.delay_dependent_dobc import build_delay_dependent_problem, delay_dependent_size
from .lmi.delay_dependent_dobc_check import (
    DelayDependentReport,
    check_delay_dependent_certificate,
)
from .lmi.hinf import solve_hinf
from .lmi.hinf_check import HinfReport
from .lmi.size import DEFAULT_MEMORY_LIMIT
from .lmi.solve import SolvedLMI, solve_lmi
from .lmi.theorem1 import build_theorem1_problem, theorem1_size
from .parallel import check_executor, compass_search
from .performance import HinfPerformance
from .systems import ExosystemDisturbance, PicklableStateSpace, UncertainDelaySystem

__all__ = ["ControllerObserver", "dobc_design", "verify_certificate"]

Alpha = tuple[float, float, float, float]

#: The synthesis conditions :func:`dobc_design` knows: Theorem 1's LMI (14), and the
#: delay-dependent LMI (S11) of the theory page.
METHODS = ("theorem1", "delay-dependent")

#: ``observer_decay="auto"``: the largest decay found feasible is multiplied by this back-off...
AUTO_DECAY_BACKOFF = 0.5
#: ...and capped at this multiple of the nominal loop's decay rate.
AUTO_DECAY_CAP = 1.0
#: A returned observer slower than the nominal loop by more than this factor is warned about.
SLOW_OBSERVER_RATIO = 10.0

_SIGN_CONVENTION = (
    "u = +K x (as in the paper); python-control's lqr/place return K for u = -K x, so the loop "
    "u = K x is ct.feedback(plant, -K)"
)


@dataclass(eq=False)
class ControllerObserver:
    r"""The composite controller (11)-(13) and the disturbance observer (8), as a pair.

    Unpacks as ``controller, observer = pair``; both are :class:`control.StateSpace` systems:

    * ``controller``: static, inputs ``[x, d_hat]``, output ``u = K x - d_hat`` (11)-(13)
      (``u = K x`` when ``compensate`` is False);
    * ``observer``: state :math:`\varsigma`, inputs ``[x, x(t - tau), u]``, output
      :math:`\hat d = V(\varsigma - L x)`, with
      :math:`\dot\varsigma = (W + LBV)(\varsigma - Lx) + L(Ax + A_d x(t-\tau) + Bu)` (8).

    Sign convention: **u = +K x**, as in the paper. python-control's :func:`control.lqr` and
    :func:`control.place` return K for u = -K x; the loop u = K x of this K is
    ``control.feedback(plant, -K)``, whose poles are those of A + B K.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        State-feedback gain for u = +K x, K = Y X^-1.
    L : ndarray, shape (q, n)
        Observer gain, L = P2^-1 H.
    alpha : tuple of 4 floats or None
        The alpha_1..alpha_4 of the LMI solved (None for gains given by hand).
    max_eig : float or None
        Largest eigenvalue of the matrix of (14) at the certificate, recomputed with numpy;
        negative when certified. Its size depends on alpha's scaling of blocks 5-7.
    normalised_max_eig : float or None
        The same after the congruence that makes the constant blocks 5-7 equal to -I: same
        sign, and comparable across alphas (what ``alpha="search"`` minimises).
    observer_decay : float or None
        The decay beta imposed on the observer, W + L B V with real parts below -beta (chosen
        by ``observer_decay="auto"`` or given).
    certificate : dict or None
        The unknowns of Theorem 1: ``X, P1_bar, P2, H, Y, Q1_bar, Q2_bar, Q3_bar, Q4_bar``.
    report : CertificateReport or None
        The independent check of (14) at the certificate.
    solver : dict
        Solver name, status, level t, times and iteration count (and the logs of the alpha
        search and of the automatic observer decay).
    compensate : bool
        Whether the controller subtracts the disturbance estimate.
    W, V : ndarray
        The exosystem (6) the observer was built on; a simulation must use the same.
    method : str or None
        ``"theorem1"`` (LMI (14)) or ``"delay-dependent"`` (LMI (S11)); None for gains given by
        hand.
    tau_max : float or None
        The delay bound the certificate covers: ``inf`` for Theorem 1 (delay-independent), h of
        (S2) for the delay-dependent method.
    tau_rate : float or None
        The rate bound covered (None: any rate, the delay-dependent method with
        ``unknown_rate=True``).
    scalars : (float, float) or None
        The (epsilon, rho) of (S8), (S10) for the delay-dependent method.
    decay_rate : float
        The guaranteed decay rate beta of the functional, V' + 2 beta V <= 0 ((S4), (S12)).
    gain_bound : float or None
        The bound kappa on ||K||_2 imposed by (S13) (and checked on K with numpy).
    gamma : float or None
        For a composite DOBC + H-infinity design (``performance=``): the certified bound
        ||z||_2 <= gamma ||w||_2 from zero initial conditions, recomputed with numpy from the
        certificate ((H8) on the theory page); None for the plain design.
    performance : HinfPerformance or None
        The channel w -> z the design bounds (checked against the models).
    hinf_report : HinfReport or None
        The numpy check of LMI (H7) (or (H9)) at the certificate.
    """

    controller: PicklableStateSpace
    observer: PicklableStateSpace
    K: NDArray
    L: NDArray
    alpha: Alpha | None = None
    max_eig: float | None = None
    normalised_max_eig: float | None = None
    observer_decay: float | None = None
    certificate: dict[str, NDArray] | None = None
    report: CertificateReport | DelayDependentReport | None = field(default=None, repr=False)
    solver: dict[str, Any] = field(default_factory=dict)
    compensate: bool = True
    W: NDArray | None = field(default=None, repr=False)
    V: NDArray | None = field(default=None, repr=False)
    method: str | None = None
    tau_max: float | None = None
    tau_rate: float | None = None
    scalars: tuple[float, float] | None = None
    decay_rate: float = 0.0
    gain_bound: float | None = None
    gamma: float | None = None
    performance: HinfPerformance | None = field(default=None, repr=False)
    hinf_report: HinfReport | None = field(default=None, repr=False)

    def __iter__(self) -> Iterator[PicklableStateSpace]:
        return iter((self.controller, self.observer))

    def __len__(self) -> int:
        return 2

    def __getitem__(self, index: int) -> PicklableStateSpace:
        return (self.controller, self.observer)[index]

    @property
    def margin(self) -> float | None:
        """Deprecated alias of :attr:`max_eig` (a largest eigenvalue, not a margin)."""
        warnings.warn(
            "ControllerObserver.margin is deprecated: it is the largest eigenvalue of (14); "
            "use max_eig (or normalised_max_eig to compare alphas)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.max_eig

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
        """Build the pair from given gains (u = +K x), such as the paper's printed K and L.

        Parameters
        ----------
        plant : UncertainDelaySystem
        exo : ExosystemDisturbance
        K : array_like, shape (m, n)
            The gain of u = +K x (python-control's lqr gives K for u = -K x: pass its -K).
        L : array_like, shape (q, n)
        compensate : bool
            False gives u = K x, with the observer still running (for comparisons).
        **metadata
            ``alpha``, ``max_eig``, ``normalised_max_eig``, ``observer_decay``,
            ``certificate``, ``report``, ``solver``, as for a design.
        """
        data = Theorem1Data.from_models(plant, exo)
        n, m, q, _, _ = data.sizes
        K = as_matrix(K, "K", (m, n))
        L = as_matrix(L, "L", (q, n))
        if "margin" in metadata:
            warnings.warn(
                "from_gains(margin=...) is deprecated; use max_eig=",
                DeprecationWarning,
                stacklevel=2,
            )
            metadata["max_eig"] = metadata.pop("margin")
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
            controller=controller,
            observer=observer,
            K=K,
            L=L,
            compensate=compensate,
            W=W.copy(),
            V=V.copy(),
            **metadata,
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

    def _summary(self) -> list[tuple[str, str]]:
        """The key numbers as (name, value) rows, shared by the text and HTML displays."""
        rows = [("sign convention", _SIGN_CONVENTION), *self._guarantees()]
        if self.alpha is not None:
            searched = "search" in self.solver
            rows.append(
                (
                    "alpha",
                    "("
                    + ", ".join(f"{a:.4g}" for a in self.alpha)
                    + ")"
                    + (" (searched: smallest normalised level)" if searched else ""),
                )
            )
        if self.max_eig is not None:
            lmi = "(S11)" if self.method == "delay-dependent" else "(14)"
            rows.append((f"max_eig (largest eigenvalue of {lmi}, numpy)", f"{self.max_eig:+.6g}"))
        if self.normalised_max_eig is not None and self.method != "delay-dependent":
            rows.append(
                ("normalised_max_eig (comparable across alphas)", f"{self.normalised_max_eig:+.6g}")
            )
        if self.observer_decay is not None:
            how = " (auto)" if "auto_decay" in self.solver else ""
            rows.append(("observer_decay", f"{self.observer_decay:.6g}{how}"))
        if self.solver:
            keys = ("name", "status", "t", "time")
            rows.append(
                (
                    "solver",
                    ", ".join(f"{k}={_fmt(self.solver[k])}" for k in keys if k in self.solver),
                )
            )
        if self.gamma is not None:
            rows.append(("gamma (certified ||z||_2 / ||w||_2 bound, numpy)", f"{self.gamma:.6g}"))
        rows.append(("||K||_2", f"{np.linalg.norm(self.K, 2):.6g}"))
        rows.append(("eig(W + L B V)", _fmt(np.linalg.eigvals(self.observer.A))))
        if "loop_abscissa" in self.solver:
            rows.append(("max Re eig(A + Ad + B K)", f"{self.solver['loop_abscissa']:.6g}"))
        return rows

    def _guarantees(self) -> list[tuple[str, str]]:
        """What the certificate covers, and which options held (each recomputed with numpy)."""
        if self.method is None:
            return []
        if self.method == "theorem1":
            rows = [("method", "Theorem 1, LMI (14): delay-independent, tau_max = inf")]
        else:
            rate = "any rate" if self.tau_rate is None else f"tau' <= {self.tau_rate:g}"
            rows = [("method", f"delay-dependent, LMI (S11): 0 <= tau <= {self.tau_max:g}, {rate}")]
            if self.scalars is not None:
                searched = " (searched)" if "search" in self.solver else ""
                eps, rho = self.scalars
                rows.append(("scalars (epsilon, rho)", f"({eps:.4g}, {rho:.4g}){searched}"))
        if self.decay_rate > 0:
            rows.append(("decay_rate (held: V' + 2 beta V <= 0)", f"{self.decay_rate:g}"))
        if self.gain_bound is not None:
            norm = np.linalg.norm(self.K, 2)
            rows.append(("gain_bound (held)", f"||K||_2 = {norm:.6g} <= {self.gain_bound:g}"))
        return rows

    @property
    def _title(self) -> str:
        how = "delay-dependent (S11)" if self.method == "delay-dependent" else "Theorem 1"
        if self.gamma is not None:
            return f"ControllerObserver (composite DOBC + H-infinity, {how})"
        return f"ControllerObserver (DOBC, {how})"

    def __str__(self) -> str:
        lines = [self._title + ("" if self.compensate else ", without compensation u_c")]
        lines += [f"{name}: {value}" for name, value in self._summary()]
        lines += ["K =", _indent(self.K), "L =", _indent(self.L)]
        return "\n".join(lines)

    def __repr__(self) -> str:
        max_eig = "None" if self.max_eig is None else f"{self.max_eig:.4g}"
        return (
            f"<ControllerObserver n={self.K.shape[1]} m={self.K.shape[0]} "
            f"q={self.L.shape[0]} max_eig={max_eig} compensate={self.compensate}>"
        )

    def _repr_html_(self) -> str:
        title = self._title + ("" if self.compensate else ", without compensation")
        rows = [*self._summary(), ("K", _fmt(self.K)), ("L", _fmt(self.L))]
        body = "".join(
            f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
            f"<td style='text-align:left'><pre>{html.escape(v)}</pre></td></tr>"
            for k, v in rows
        )
        return f"<div><b>{html.escape(title)}</b><table>{body}</table></div>"


def dobc_design(
    plant: UncertainDelaySystem | ArrayLike,
    exo: ExosystemDisturbance | ArrayLike,
    *args: ArrayLike,
    alpha: ArrayLike | str = (1.0, 1.0, 1.0, 1.0),
    solver: str = "clarabel",
    bound: float = 1e4,
    observer_decay: float | str = "auto",
    compensate: bool = True,
    solver_options: Mapping[str, Any] | None = None,
    search_box: tuple[float, float] = (1e-3, 1e3),
    memory_limit: float = DEFAULT_MEMORY_LIMIT,
    method: str = "theorem1",
    scalars: ArrayLike | str = "search",
    decay_rate: float = 0.0,
    gain_bound: float | None = None,
    unknown_rate: bool = False,
    performance: HinfPerformance | None = None,
    gamma: float | None = None,
    executor: Executor | None = None,
    **kwargs: Any,
) -> ControllerObserver:
    """Design the DOBC: solve LMI (14) of Theorem 1 (or the delay-dependent (S11)), return the pair.

    Call it like :func:`control.lqr`, with the two models::

        design = dobc_design(plant, exo, alpha=(1, 1, 1, 1))

    or with raw matrices ``dobc_design(A, B, Ad, W, V, tau_rate=..., Dunc=..., E1=..., E2=...)``.

    (14) is posed as ``minimise t subject to M <= t I, X, P1_bar, P2 >= -t I`` with every unknown
    bounded in Frobenius norm by `bound`, so that an infeasible LMI shows as t >= 0. The returned
    certificate is then checked with numpy (:func:`verify_certificate`), independently of the
    solver: only a certificate that passes gives gains.

    Parameters
    ----------
    plant : UncertainDelaySystem or array_like
        The plant (1)-(4), or its A matrix (then `exo` is B and `args` are Ad, W, V). A
        :class:`control.StateSpace` or :class:`control.TransferFunction` ``sys`` is not taken
        as it stands (it has no Ad, no delay bounds): make the plant with
        ``UncertainDelaySystem.from_system(sys, Ad=..., tau_max=..., tau_rate=...)``.
    exo : ExosystemDisturbance or array_like
        The exosystem (6), or B in the raw-matrix form.
    *args : array_like
        Ad, W, V in the raw-matrix form.
    alpha : tuple of 4 positive floats, or "search"
        alpha_1..alpha_4 of Theorem 1. ``"search"`` runs the search of Remark 2: a compass
        search in log10(alpha) over `search_box` for the smallest normalised level t of (14)
        (the level in the congruent form whose constant blocks are -I, which is comparable
        across alphas; the plain largest eigenvalue is not). The design returned has the
        smallest :attr:`ControllerObserver.normalised_max_eig` the search found.
    solver : str
        ``"clarabel"`` (default, through a bridge from PICOS) or any SDP solver PICOS knows
        (e.g. ``"cvxopt"``, ``"mosek"``).
    bound : float
        Norm bound on the unknowns (as MATLAB's ``feasp`` feasibility radius).
    observer_decay : float or "auto"
        beta >= 0: also require every eigenvalue of W + L B V to have real part below -beta
        (the LMI P2 (W + LBV) + (W + LBV)' P2 < -2 beta P2, beside (14)). Theorem 1 alone
        leaves the observer's speed free, and its feasibility optimum can be an observer far
        slower than the loop. ``"auto"`` (default) first solves (14) alone, takes the nominal
        loop's decay rate ``-max Re eig(A + Ad + B K)`` (the delay-free loop, the delay system
        at tau = 0), then finds by a few solves (log-scale bisection) the largest beta up to
        twice that rate that keeps the LMIs feasible, and designs at half of it (so at most
        the loop's own rate). ``0`` gives (14) alone.
    compensate : bool
        False gives u = K x with the observer still running (a baseline).
    solver_options : mapping, optional
        Passed to the solver only: Clarabel settings (attributes of
        ``clarabel.DefaultSettings``; an unknown name is a ValueError), or PICOS options.
    search_box : (float, float)
        The box of each alpha_i for ``alpha="search"``.
    memory_limit : float
        Refuse, before building it, an LMI whose estimated solver memory
        (:func:`~dobc_control.lmi.theorem1.theorem1_size`) exceeds this many bytes. Default
        4 GiB.
    method : {"theorem1", "delay-dependent"}
        ``"theorem1"``: LMI (14), delay-independent (``design.tau_max`` is inf).
        ``"delay-dependent"``: LMI (S11) of the theory page, which certifies the loop for every
        delay with 0 <= tau(t) <= ``plant.tau_max`` and tau'(t) <= ``plant.tau_rate``; for
        plants whose stability depends on the delay's size, where (14) is infeasible.
    scalars : (float, float) or "search"
        The delay-dependent method's fixed scalars (epsilon, rho) of (S8), (S10), or
        ``"search"`` (default): the compass search of ``alpha="search"`` in log10 over
        `search_box`. Ignored by Theorem 1 (which has `alpha`).
    decay_rate : float
        beta >= 0: a guaranteed exponential decay of the Lyapunov-Krasovskii functional,
        V' + 2 beta V <= 0, so x and the observer error decay like exp(-beta t): (S12) for
        Theorem 1 (for delays up to ``plant.tau_max``), the weights of (S3) for (S11).
    gain_bound : float, optional
        kappa > 0: require ||K||_2 <= kappa by the LMI (S13) (X >= I, ||Y|| <= kappa); the
        returned K's norm is recomputed with numpy. Conservative: the smallest feasible kappa
        of (S13) is above the smallest gain norm of all certifiable designs.
    unknown_rate : bool
        Delay-dependent method only: certify every delay in [0, tau_max] whatever its rate
        (the Q term of (S3) is dropped), ignoring ``plant.tau_rate``.
    performance : HinfPerformance, optional
        The composite DOBC + H-infinity design (theory page, "Composite DOBC + H-infinity"):
        an unmodelled L2 input w enters as ``Bw w`` (and ``Bxi w`` in the exosystem), and the
        design also bounds ``||z||_2 <= gamma ||w||_2`` with ``z = Cz x + Dz (u + d)``, by LMI
        (H7) in place of (14), or (H9) in place of (S11) with ``method="delay-dependent"``. The
        certified gamma, recomputed with numpy, is ``design.gamma``. With ``"search"`` for
        `alpha` (`scalars`), the plain search picks them first; the scale of (H5) is searched.
    gamma : float, optional
        With `performance`: the gamma to certify (an InfeasibleLMIError names it, and the
        smallest certified gamma, when it cannot be). Default None: minimise gamma.
    executor : concurrent.futures.Executor, optional
        For ``alpha="search"`` (``scalars="search"``): where the search's solves run, a round
        at a time (a :class:`~concurrent.futures.ProcessPoolExecutor`, a thread pool, Dask's
        ``client.get_executor()``). Each worker receives the LMI's data and builds its own
        problem. The result is the serial search's: the same alpha and level. The automatic
        observer decay's few solves stay serial. Ignored without a search.
    **kwargs
        In the raw-matrix form: ``tau_rate`` (required), ``Dunc``, ``E1``, ``E2`` (and any
        keyword of :class:`UncertainDelaySystem`).

    Returns
    -------
    ControllerObserver
        ``controller, observer`` with K (for u = +K x: python-control's lqr/place convention
        is u = -K x), L, alpha, max_eig, normalised_max_eig, observer_decay, certificate and
        solver information.

    Warns
    -----
    SlowObserverWarning
        When the returned observer's slowest mode (max Re eig(W + L B V)) is more than ten times
        slower than the nominal loop's (max Re eig(A + Ad + B K)).

    Raises
    ------
    ValueError
        Bad input, or a plant whose B V cannot see an exosystem mode (no L can stabilise (10)).
    DesignError
        The LMI is too large for `memory_limit`.
    InfeasibleLMIError
        (14) (or (S11)) could not be certified feasible at `alpha` (`scalars`), or anywhere the
        search looked.

    Examples
    --------
    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> design = dc.dobc_design(fighter.plant(), fighter.exosystem())
    >>> controller, observer = design
    >>> bool(design.max_eig < 0)
    True
    """
    executor = check_executor(executor)
    plant, exo = _models(plant, exo, args, kwargs)
    data = Theorem1Data.from_models(plant, exo)
    _check_detectable(data)
    performance, gamma = _performance_arguments(plant, exo, performance, gamma)
    bound = float(bound)
    if not (np.isfinite(bound) and bound > 0):
        raise ValueError(f"bound must be a positive number; got {bound!r}")
    auto = isinstance(observer_decay, str)
    decay = _decay_argument(observer_decay)
    synthesis = _Synthesis.from_arguments(
        method, plant, decay_rate=decay_rate, gain_bound=gain_bound, unknown_rate=unknown_rate
    )
    border = 0 if performance is None else performance.nw + performance.nz
    synthesis.size(data, observer_decay=auto or decay > 0, border=border).check(
        _memory_limit(memory_limit)
    )
    solve = synthesis.solver(data, solver=solver, bound=bound, options=dict(solver_options or {}))
    point = alpha if synthesis.method == "theorem1" else scalars
    if isinstance(point, str) and point != "search":
        raise ValueError(
            f"{synthesis.point_name} must be {synthesis.point_help} or 'search'; got {point!r}"
        )
    if performance is not None:
        composite = _Composite(plant, exo, data, synthesis, solve, performance, gamma)
        return composite.design(
            point,
            auto=auto,
            decay=decay,
            search_box=search_box,
            compensate=compensate,
            solve_kw={"solver": solver, "bound": bound, "options": dict(solver_options or {})},
            executor=executor,
        )
    if isinstance(point, str):
        solved, log = _search_scalars(solve, search_box, decay, synthesis, executor)
        solved.info["search"] = log
        normalised = True
    else:
        solved = solve(synthesis.check_point(point), observer_decay=decay)
        normalised = False
    report = solved.verified()
    if auto:
        solved, report, decay = _auto_observer_decay(solve, data, solved, report, normalised)
    solved.info["loop_abscissa"] = _loop_abscissa(data, report.K)
    design = ControllerObserver.from_gains(
        plant,
        exo,
        report.K,
        report.L,
        compensate=compensate,
        alpha=solved.alpha if synthesis.method == "theorem1" else None,
        scalars=solved.alpha if synthesis.method == "delay-dependent" else None,
        method=synthesis.method,
        tau_max=synthesis.tau_max,
        tau_rate=synthesis.tau_rate,
        decay_rate=synthesis.decay_rate,
        gain_bound=synthesis.gain_bound,
        max_eig=report.max_eig,
        normalised_max_eig=report.normalised_max_eig,
        observer_decay=decay,
        certificate=solved.certificate,
        report=report,
        solver=solved.info,
    )
    _warn_if_slow_observer(design)
    return design


@dataclass(frozen=True)
class _Composite:
    """The composite DOBC + H-infinity design: LMI (H7) or (H9), checked with numpy."""

    plant: UncertainDelaySystem
    exo: ExosystemDisturbance
    data: Theorem1Data
    synthesis: _Synthesis
    solve: Solve
    performance: HinfPerformance
    gamma: float | None

    def design(
        self,
        point: Any,
        *,
        auto: bool,
        decay: float,
        search_box: tuple[float, float],
        compensate: bool,
        solve_kw: dict[str, Any],
        executor: Executor | None = None,
    ) -> ControllerObserver:
        """Pick alpha (or the scalars) and the observer decay on the plain LMI as
        :func:`dobc_design` does (the decay LMI is the same beside (14) and beside (H7)), then
        solve the bordered LMI there."""
        start = time.perf_counter()
        synthesis, data = self.synthesis, self.data
        info: dict[str, Any] = {}
        if isinstance(point, str):
            searched, info["search"] = _search_scalars(
                self.solve, search_box, decay, synthesis, executor
            )
            point = searched.alpha
        else:
            point = synthesis.check_point(point)
        if auto:
            plain = self.solve(point, observer_decay=0.0)
            _, _, decay = _auto_observer_decay(self.solve, data, plain, plain.verified(), False)
        inner = {"decay_rate": synthesis.decay_rate, "gain_bound": synthesis.gain_bound}
        if synthesis.method == "delay-dependent":
            inner.update(tau_max=synthesis.tau_max, tau_rate=synthesis.tau_rate)
        solution = solve_hinf(
            data,
            point,
            self.performance,
            gamma=self.gamma,
            method=synthesis.method,
            observer_decay=decay,
            **solve_kw,
            **inner,
        )
        report = _check_observer_decay(lambda _: solution.report, data, decay, {})
        if not report.feasible:
            raise InfeasibleLMIError(
                "the composite certificate fails the independent check of the observer's decay "
                f"({', '.join(report.violated_blocks)})",
                alpha=point,
                point_name=synthesis.point_name,
            )
        info.update(solution.info, time=time.perf_counter() - start)
        info["loop_abscissa"] = _loop_abscissa(data, report.K)
        theorem1 = synthesis.method == "theorem1"
        design = ControllerObserver.from_gains(
            self.plant,
            self.exo,
            report.K,
            report.L,
            compensate=compensate,
            alpha=point if theorem1 else None,
            scalars=None if theorem1 else point,
            method=synthesis.method,
            tau_max=synthesis.tau_max,
            tau_rate=synthesis.tau_rate,
            decay_rate=synthesis.decay_rate,
            gain_bound=synthesis.gain_bound,
            max_eig=report.base.max_eig,
            normalised_max_eig=getattr(report.base, "normalised_max_eig", None),
            observer_decay=decay,
            certificate=solution.certificate,
            report=report.base,
            solver=info,
            gamma=report.certified_gamma,
            performance=self.performance,
            hinf_report=report,
        )
        _warn_if_slow_observer(design)
        return design


def _performance_arguments(
    plant: UncertainDelaySystem, exo: ExosystemDisturbance, performance: Any, gamma: Any
) -> tuple[HinfPerformance | None, float | None]:
    """Check ``performance`` against the models and ``gamma`` (> 0, or None to minimise)."""
    if performance is None:
        if gamma is not None:
            raise ValueError(
                "gamma needs performance=HinfPerformance(...): the channel w -> z it bounds"
            )
        return None, None
    if not isinstance(performance, HinfPerformance):
        raise ValueError(
            f"performance must be an HinfPerformance; got {type(performance).__name__}"
        )
    if gamma is not None:
        gamma = positive_number(gamma, "gamma")
    return performance.for_models(plant, exo), gamma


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

Report = CertificateReport | DelayDependentReport
Solve = Callable[..., SolvedLMI[Report]]


@dataclass(frozen=True)
class _Synthesis:
    """Which LMI a design solves, and the options every synthesis takes, checked once."""

    method: str
    tau_max: float
    tau_rate: float | None
    decay_rate: float
    gain_bound: float | None

    @classmethod
    def from_arguments(
        cls,
        method: Any,
        plant: UncertainDelaySystem,
        *,
        decay_rate: Any,
        gain_bound: Any,
        unknown_rate: bool,
    ) -> _Synthesis:
        unknown_rate = checked_flag(unknown_rate, "unknown_rate")
        if method not in METHODS:
            raise ValueError(
                f"method must be one of {', '.join(map(repr, METHODS))}; got {method!r}"
            )
        beta = _number(decay_rate, "decay_rate", "a number >= 0", lambda v: v >= 0)
        kappa = None
        if gain_bound is not None:
            kappa = _number(gain_bound, "gain_bound", "a number > 0 (or None)", lambda v: v > 0)
        if method == "theorem1":
            if unknown_rate:
                raise ValueError(
                    "unknown_rate=True needs method='delay-dependent': Theorem 1's (14) uses the "
                    "rate bound plant.tau_rate < 1"
                )
            return cls(method, math.inf, plant.tau_rate, beta, kappa)
        if not (math.isfinite(plant.tau_max) and plant.tau_max > 0):
            raise ValueError(
                "plant.tau_max must be a positive, finite delay bound for method='delay-dependent' "
                f"(the bound h of (S2) the certificate covers); got {plant.tau_max!r}"
            )
        return cls(method, plant.tau_max, None if unknown_rate else plant.tau_rate, beta, kappa)

    @property
    def point_name(self) -> str:
        return "alpha" if self.method == "theorem1" else "scalars"

    @property
    def point_help(self) -> str:
        return "four positive numbers" if self.method == "theorem1" else "(epsilon, rho) > 0"

    def check_point(self, point: Any) -> tuple[float, ...]:
        if self.method == "theorem1":
            return check_alpha(point)
        try:
            values = tuple(float(v) for v in point)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"scalars must be (epsilon, rho) > 0 or 'search'; got {point!r}"
            ) from exc
        if len(values) != 2 or not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"scalars must be (epsilon, rho) > 0 or 'search'; got {point!r}")
        return values

    def size(self, data: Theorem1Data, *, observer_decay: bool, border: int = 0):
        """The LMI's size before it is built (for the memory guard).

        `border` is the number of w and z channels of an H-infinity performance: (H7) adds
        the main LMI bordered by them as one more PSD constraint, and gamma.
        """
        if self.method == "theorem1":
            size = theorem1_size(data, observer_decay=float(observer_decay))
        else:
            size = delay_dependent_size(
                data,
                known_rate=self.tau_rate is not None,
                gain_bound=self.gain_bound is not None,
                observer_decay=observer_decay,
            )
        if not border:
            return size
        return replace(
            size,
            psd_orders=(*size.psd_orders, size.psd_orders[0] + border),
            unknowns=size.unknowns + 1,
            other_rows=size.other_rows + 2,
        )

    def solver(self, data: Theorem1Data, **solve_kw: Any) -> Solve:
        """``solve(point, observer_decay=, normalised=)``: one solve at alpha or (epsilon, rho)."""
        solve = _solve_theorem1 if self.method == "theorem1" else _solve_delay_dependent
        return functools.partial(solve, data, self, **solve_kw)


def _solve_theorem1(
    data: Theorem1Data,
    synthesis: _Synthesis,
    alpha: Alpha,
    *,
    solver: str,
    bound: float,
    options: Mapping[str, Any],
    observer_decay: float = 0.0,
    normalised: bool = False,
) -> SolvedLMI[CertificateReport]:
    """One solve of (14) (or (S12), (S13)) at `alpha`, with the observer's decay LMI if asked."""
    start = time.perf_counter()
    extra = {"decay_rate": synthesis.decay_rate, "gain_bound": synthesis.gain_bound}
    model = build_theorem1_problem(
        data, alpha, bound=bound, observer_decay=observer_decay, normalised=normalised, **extra
    )
    check = functools.partial(_check_with_decay, data, alpha, observer_decay, **extra)
    return _timed_solve(model, check, start, solver, options, "LMI (14)", alpha, observer_decay)


def _solve_delay_dependent(
    data: Theorem1Data,
    synthesis: _Synthesis,
    scalars: tuple[float, float],
    *,
    solver: str,
    bound: float,
    options: Mapping[str, Any],
    observer_decay: float = 0.0,
    normalised: bool = False,
) -> SolvedLMI[DelayDependentReport]:
    """One solve of (S11) at (epsilon, rho); it is always in its normalised form."""
    del normalised  # (S11)'s constant blocks are -I already
    start = time.perf_counter()
    delay = {
        "tau_max": synthesis.tau_max,
        "tau_rate": synthesis.tau_rate,
        "decay_rate": synthesis.decay_rate,
        "gain_bound": synthesis.gain_bound,
    }
    model = build_delay_dependent_problem(
        data, scalars, bound=bound, observer_decay=observer_decay, **delay
    )
    lmi_check = functools.partial(check_delay_dependent_certificate, data, scalars, **delay)
    # A partial, not a closure, so that the solve pickles (an executor's worker returns it); it
    # checks the certificate as completed below (Q_bar = 0 when the rate is unknown).
    check = functools.partial(_check_observer_decay, lmi_check, data, observer_decay)
    solved = _timed_solve(
        model, check, start, solver, options, "LMI (S11)", scalars, observer_decay
    )
    if solved.certificate is not None:
        solved.certificate = model.complete(solved.certificate)
    return solved


def _timed_solve(
    model: Any,
    check: Callable[[Mapping[str, NDArray]], Report],
    start: float,
    solver: str,
    options: Mapping[str, Any],
    lmi: str,
    point: tuple[float, ...],
    observer_decay: float,
) -> SolvedLMI[Report]:
    """Solve a built model (started at `start`) and record the build and total times."""
    built = time.perf_counter()
    solved = solve_lmi(
        model.problem,
        model.unknowns,
        model.level,
        check,
        solver=solver,
        options=options,
        lmi=lmi,
        alpha=point,
        point_name="alpha" if lmi == "LMI (14)" else "scalars",
    )
    solved.info["build_time"] = built - start
    solved.info["time"] = time.perf_counter() - start
    solved.info["observer_decay"] = observer_decay
    return solved


def _check_with_decay(
    data: Theorem1Data,
    alpha: Alpha,
    decay: float,
    certificate: Mapping[str, NDArray],
    **options: Any,
) -> CertificateReport:
    """The numpy check of (14) (with `options` decay_rate, gain_bound: (S12), (S13)), and of
    the observer's decay recomputed from L = P2^-1 H."""
    check = functools.partial(check_certificate, data, alpha, **options)
    return _check_observer_decay(check, data, decay, certificate)


def _check_observer_decay(
    check: Callable[[Mapping[str, NDArray]], Report],
    data: Theorem1Data,
    decay: float,
    certificate: Mapping[str, NDArray],
) -> Report:
    """The numpy check of an LMI, and of the observer's decay recomputed from L = P2^-1 H."""
    report = check(certificate)
    if decay <= 0 or report.L is None:
        return report
    slowest = float(np.max(np.linalg.eigvals(data.W + report.L @ data.B @ data.V).real))
    if slowest < -decay * (1 - 1e-6):
        return report
    return replace(
        report,
        feasible=False,
        violated_blocks=[
            *report.violated_blocks,
            f"observer decay (W + L B V has a mode at real part {slowest:.6g}, not below "
            f"-observer_decay = {-decay:g})",
        ],
    )


def _auto_observer_decay(
    solve: Solve,
    data: Theorem1Data,
    plain: SolvedLMI[CertificateReport],
    report: CertificateReport,
    normalised: bool,
) -> tuple[SolvedLMI[CertificateReport], CertificateReport, float]:
    """``observer_decay="auto"``: the largest feasible decay up to twice the loop's, halved.

    The reference rate is the decay of the delay-free nominal loop of the (14)-only design,
    ``-max Re eig(A + Ad + B K)``; the feasible decays form an interval [0, beta_max) (a
    feasible beta makes every smaller one feasible, as P2 > 0). If twice the rate is feasible
    the design is solved at the rate (two solves); otherwise four bisection steps in
    log2(beta) over [2 rate / 256, 2 rate] find beta_max to within a factor of 1.41, and the
    design is solved at ``AUTO_DECAY_BACKOFF * beta_max`` (six solves). When even that fails,
    the (14)-only design is returned with decay 0 (and the slow-observer warning decides).
    """
    rate = -_loop_abscissa(data, report.K)
    cap = AUTO_DECAY_CAP * rate
    log: dict[str, Any] = {"loop_rate": rate, "tried": []}

    def attempt(beta: float) -> tuple[SolvedLMI, CertificateReport] | None:
        solved = solve(plain.alpha, observer_decay=beta, normalised=normalised)
        try:
            checked = solved.verified()
        except InfeasibleLMIError:
            log["tried"].append((beta, False))
            return None
        log["tried"].append((beta, True))
        return solved, checked

    best: tuple[SolvedLMI, CertificateReport] | None = None
    chosen = 0.0
    if rate > 0:
        top = 2 * cap
        if attempt(top) is not None:
            chosen = cap
        else:
            # beta = top * 2**e: e = 0 is infeasible; bisect e over [-8, 0] to half a unit.
            lo, hi = -8.0, 0.0
            for _ in range(4):
                mid = 0.5 * (lo + hi)
                if attempt(top * 2.0**mid) is not None:
                    lo = mid
                else:
                    hi = mid
            chosen = AUTO_DECAY_BACKOFF * top * 2.0**lo
        best = attempt(chosen)
    log["solves"] = len(log["tried"])
    if best is None:
        plain.info["auto_decay"] = {**log, "chosen": 0.0}
        return plain, report, 0.0
    solved, checked = best
    solved.info["auto_decay"] = {**log, "chosen": chosen}
    if "search" in plain.info:
        solved.info["search"] = plain.info["search"]
    return solved, checked, chosen


#: The compass search's first and last step, in decades of alpha.
SEARCH_FIRST_STEP = 1.0
SEARCH_LAST_STEP = 0.125


def _search_scalars(
    solve: Solve,
    box: tuple[float, float],
    decay: float,
    synthesis: _Synthesis,
    executor: Executor | None = None,
) -> tuple[SolvedLMI[Report], dict[str, Any]]:
    """Remark 2's search: a compass search in log10(alpha) for the smallest normalised level t.

    The same search serves the delay-dependent method's two scalars (epsilon, rho) of (S8),
    (S10), whose LMI (S11) is normalised by construction.

    Each alpha is solved in the normalised form of (14) (a congruence with the same feasible set
    whose constant blocks are -I), so that the levels t of different alphas compare; the plain
    largest eigenvalue of (14) does not (its constant blocks bound it by an alpha-dependent
    value). Starts at alpha = (1, 1, 1, 1) (clipped to the box), polls the eight moves of +-step
    along each log10(alpha_i), moves to the first that improves (polling its direction first
    next time), and halves the step when none improves, from one decade down to 1/8 of a
    decade. The level t is informative on both sides of feasibility, so the search descends
    from an infeasible start towards feasible alphas.

    With an `executor`, each round solves at once as many alphas as the executor has workers:
    the next ones on the serial search's path, guessing the outcomes not yet known
    (:func:`~dobc_control.parallel.compass_search`). The moves are the serial search's own, so
    the alpha and level returned are the same; a wrong guess costs only solves in vain.
    """
    lo, hi = (math.log10(float(b)) for b in box)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"search_box must be (low, high) with 0 < low < high; got {box!r}")
    dims = 4 if synthesis.method == "theorem1" else 2
    lmi = "(14)" if synthesis.method == "theorem1" else "(S11)"
    search = compass_search(
        functools.partial(_solve_at_point, solve, decay),
        _level,
        tuple(min(max(0.0, lo), hi) for _ in range(dims)),
        (lo, hi),
        first_step=SEARCH_FIRST_STEP,
        last_step=SEARCH_LAST_STEP,
        executor=executor,
    )
    best, solves = search.result, list(search.evaluations.values())
    log = {
        "objective": f"normalised level t of {lmi}",
        "solves": len(solves),
        "rounds": search.rounds,
        # Summed over the workers: against the search's wall time, how parallel the rounds ran.
        "solve_seconds": sum(s.info.get("time", 0.0) for s in solves),
        f"start_{synthesis.point_name}": solves[0].alpha,
        "start_t": solves[0].info.get("t"),
        "best_t": best.info.get("t"),
        "tried": [(s.alpha, s.info.get("t")) for s in solves],
    }
    if not best.level < 0:
        refusal = best.refusal(
            f"LMI {lmi} is infeasible for every {synthesis.point_name} the search tried in the "
            f"box [{box[0]:g}, {box[1]:g}]^{dims} ({len(solves)} solves)"
        )
        refusal.solves = len(solves)
        raise refusal
    return best, log


def _solve_at_point(solve: Solve, decay: float, point: tuple[float, ...]) -> SolvedLMI[Report]:
    """The normalised solve at alpha (or (epsilon, rho)) = 10**point (run by a worker with an
    executor)."""
    return solve(tuple(10.0**c for c in point), observer_decay=decay, normalised=True)


def _level(solved: SolvedLMI[Report]) -> float:
    return solved.level


def _loop_abscissa(data: Theorem1Data, K: NDArray) -> float:
    """max Re eig(A + Ad + B K): the delay-free nominal loop (the delay system at tau = 0)."""
    return float(np.max(np.linalg.eigvals(data.A + data.Ad + data.B @ K).real))


def _warn_if_slow_observer(design: ControllerObserver) -> None:
    loop = design.solver["loop_abscissa"]
    observer = float(np.max(np.linalg.eigvals(design.observer.A).real))
    if loop < 0 and observer > loop / SLOW_OBSERVER_RATIO:
        warn_user(
            f"the observer's slowest mode (max Re eig(W + L B V) = {observer:.3g}) is more than "
            f"{SLOW_OBSERVER_RATIO:g} times slower than the nominal loop's (max Re eig(A + Ad + "
            f"B K) = {loop:.3g}): the estimate d_hat converges on a time scale of "
            f"{-1 / observer if observer < 0 else math.inf:.3g} s; pass a larger observer_decay",
            SlowObserverWarning,
        )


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
        return plant, require_model(exo, ExosystemDisturbance, "exo")
    if isinstance(plant, ct.InputOutputSystem) or len(args) != 3:
        raise ModelTypeError(
            f"plant must be an UncertainDelaySystem; got {type(plant).__name__}. Make one from a "
            "StateSpace or TransferFunction sys with dc.UncertainDelaySystem.from_system(sys, "
            "Ad=..., tau_max=..., tau_rate=...), or pass raw matrices (A, B, Ad, W, V) with "
            "tau_rate=... "
            f"(got {2 + len(args)} positional arguments)"
        )
    if "tau_rate" not in kwargs:
        raise ValueError(
            "tau_rate is required with raw matrices dobc_design(A, B, Ad, W, V, tau_rate=...): "
            "the bound on the delay's rate (2), 0 <= tau_rate < 1 (tau_rate=0 certifies constant "
            "delays only)"
        )
    Ad, W, V = args
    return UncertainDelaySystem(plant, exo, Ad=Ad, **kwargs), ExosystemDisturbance(W, V)


def _check_detectable(data: Theorem1Data) -> None:
    """Refuse, naming B, a plant through which no observer can see an exosystem mode."""
    hidden = data.undetectable_modes()
    if hidden.size:
        zero = " (B is zero)" if not np.any(data.B) else ""
        raise ValueError(
            f"B: the plant's input matrix B{zero} hides the exosystem modes {_fmt(hidden)}: they "
            "are not observable through B V (the disturbance enters as B d, eq. 1), so no "
            "observer gain L can make the error dynamics W + L B V of (10) stable"
        )


def _decay_argument(observer_decay: Any) -> float:
    """0 for "auto" (the first solve is (14) alone), else the checked beta >= 0."""
    if isinstance(observer_decay, str):
        if observer_decay != "auto":
            raise ValueError(
                f"observer_decay must be 'auto' or a number >= 0; got {observer_decay!r}"
            )
        return 0.0
    try:
        decay = float(observer_decay)
    except (TypeError, ValueError):
        decay = math.nan
    if not (np.isfinite(decay) and decay >= 0):
        raise ValueError(f"observer_decay must be 'auto' or a number >= 0; got {observer_decay!r}")
    return decay


def _number(value: Any, name: str, expected: str, ok: Callable[[float], bool]) -> float:
    """`value` as a finite float satisfying `ok`, or a ValueError naming the argument.

    A number, as :func:`~dobc_control._validation.finite_number` takes it: a numeric string
    or a bool is refused like any other non-number."""
    try:
        number = finite_number(value, name)
    except ValueError:
        number = math.nan
    if not (math.isfinite(number) and ok(number)):
        raise ValueError(f"{name} must be {expected}; got {value!r}")
    return number


def _memory_limit(memory_limit: Any) -> float:
    """A positive number of bytes (``math.inf`` switches the size guard off)."""
    is_real = isinstance(memory_limit, numbers.Real) and not isinstance(memory_limit, bool)
    if not (is_real and float(memory_limit) > 0):
        raise ValueError(f"memory_limit must be a positive number of bytes; got {memory_limit!r}")
    return float(memory_limit)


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
