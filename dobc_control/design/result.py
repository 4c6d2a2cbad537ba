"""The result of a design: the controller-observer pair (11)-(13), (8), and its display.

Sign convention: this package, like the paper, writes the state feedback as u = +K x (11).
python-control's :func:`control.lqr` and :func:`control.place` return K for u = -K x, so
``control.feedback(plant, -design.K)`` (negative feedback of -K) is the loop u = K x, and
``control.feedback(plant, design.K)`` is a different, generally unstable, loop.
"""

from __future__ import annotations

import html
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from .._validation import as_matrix
from ..lmi.core.data import Theorem1Data
from ..lmi.delay_dependent.check import DelayDependentReport
from ..lmi.hinf.check import HinfReport
from ..lmi.theorem1.check import CertificateReport
from ..performance import HinfPerformance
from ..systems import ExosystemDisturbance, PicklableStateSpace, UncertainDelaySystem

__all__ = ["ControllerObserver"]

Alpha = tuple[float, float, float, float]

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
        The name of the LMI family certified, ``"theorem1"`` (LMI (14)) or
        ``"delay-dependent"`` (LMI (S11)) among the registered ones
        (:data:`dobc_control.lmi.FAMILIES`); None for gains given by hand.
    point : tuple of float or None
        The family's point of the certificate (``alpha`` for Theorem 1, ``scalars`` for
        (S11), ``()`` for a family without one); None for gains given by hand.
    family : LMI family or None
        The family instance that posed and checked the certificate (its class is
        ``type(design.family)``); None for gains given by hand.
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
    prediction_horizon : float or None
        For a plant with input delay (``method="input-delay"``): h0 of the compensation
        u = K x - V e^{W h0} xi_hat (I3), which :func:`~dobc_control.simulate` applies; None
        otherwise (u = K x - d_hat).
    Q, R : ndarray or None
        The weights of the guaranteed cost J (G1) the design bounds (``objective="cost"``);
        None for a design without a cost.
    expected_cost : float or None
        The certified bound on E[J] for x0 ~ N(0, I) and e0 = 0 (G7), recomputed with numpy
        from the certificate; see :meth:`cost_bound` for one initial state.

    See Also
    --------
    dobc_design : returns it, certified.
    simulate : the loop it closes.

    Examples
    --------
    The pair of the paper's printed gains (u = K x - d_hat):

    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> pair = dc.ControllerObserver.from_gains(
    ...     fighter.plant(), fighter.exosystem(), fighter.K_PRINTED, fighter.L_PRINTED)
    >>> controller, observer = pair
    >>> pair.K.shape, controller.ninputs, observer.nstates
    ((2, 3), 5, 3)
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
    family: Any = field(default=None, repr=False)
    point: tuple[float, ...] | None = None
    tau_max: float | None = None
    tau_rate: float | None = None
    scalars: tuple[float, float] | None = None
    decay_rate: float = 0.0
    gain_bound: float | None = None
    gamma: float | None = None
    performance: HinfPerformance | None = field(default=None, repr=False)
    hinf_report: HinfReport | None = field(default=None, repr=False)
    prediction_horizon: float | None = None
    Q: NDArray | None = field(default=None, repr=False)
    R: NDArray | None = field(default=None, repr=False)
    expected_cost: float | None = None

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

    def cost_bound(self, x0: ArrayLike, e0: ArrayLike | None = None) -> float:
        r"""The certified upper bound on J (G1) from x0 (held constant on [-tau0, 0], tau0 the
        plant's tau_max) and the observer error e0 = xi0 - xi_hat0 (default 0).

        J = integral of x'Qx + (Kx)'R(Kx) over [0, inf), for every admissible F(t) and tau(t);
        the bound is V(0) (G2), (G3), recomputed here with numpy from the certificate by the
        family's check (the solver's numbers are not read).

        Raises
        ------
        ValueError
            A design without a cost (``objective="feasibility"``, gains by hand), or x0 / e0
            of the wrong length.
        """
        if self.Q is None or self.family is None or self.certificate is None:
            raise ValueError(
                "cost_bound needs a guaranteed-cost design: dobc_design(..., objective='cost') "
                "or with Q=, R="
            )
        n, q = self.K.shape[1], self.L.shape[0]
        x0 = as_matrix(np.reshape(np.asarray(x0, dtype=float), (-1, 1)), "x0", (n, 1))[:, 0]
        if e0 is not None:
            e0 = as_matrix(np.reshape(np.asarray(e0, dtype=float), (-1, 1)), "e0", (q, 1))[:, 0]
        report = self.family.check(self.point, self.certificate)
        if not report.feasible:
            raise ValueError("the certificate no longer passes its numpy check")
        return report.bound(x0, e0)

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
        # (I3): with an input delay the estimate is read h0 ahead, V e^{W h0} xi_hat.
        horizon = metadata.get("prediction_horizon") or 0.0
        read = V @ expm(W * horizon) if horizon else V
        observer = PicklableStateSpace(
            error,
            np.hstack([L @ A - error @ L, L @ Ad, L @ B]),
            read,
            np.hstack([-read @ L, np.zeros((m, n)), np.zeros((m, m))]),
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
            lmi = getattr(self.family, "cost_lmi", self.family.lmi) if self.family else "(14)"
            rows.append((f"max_eig (largest eigenvalue of {lmi}, numpy)", f"{self.max_eig:+.6g}"))
        if self.normalised_max_eig is not None and self.alpha is not None:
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
        if self.family is None:
            return []
        rows = [("method", self.family.describe())]
        if self.scalars is not None:
            searched = " (searched)" if "search" in self.solver else ""
            label = getattr(self.family, "point_label", "scalars")
            values = ", ".join(f"{v:.4g}" for v in self.scalars)
            rows.append((label, f"({values}){searched}"))
        if self.decay_rate > 0:
            rows.append(("decay_rate (held: V' + 2 beta V <= 0)", f"{self.decay_rate:g}"))
        if self.gain_bound is not None:
            norm = np.linalg.norm(self.K, 2)
            rows.append(("gain_bound (held)", f"||K||_2 = {norm:.6g} <= {self.gain_bound:g}"))
        if self.expected_cost is not None:
            rows.append(("certified E[J], x0 ~ N(0, I) (G7)", f"{self.expected_cost:.6g}"))
        return rows

    @property
    def _title(self) -> str:
        how = self.family.title if self.family is not None else "Theorem 1"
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
