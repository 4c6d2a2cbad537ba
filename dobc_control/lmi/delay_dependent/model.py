r"""The delay-dependent DOBC synthesis LMI (S11) as a PICOS problem, block by block.

The theory page's section "Delay-dependent DOBC synthesis" derives it: the closed loop of the
paper (plant (1) with uncertainty (3)-(4), observer (8), control (11)-(13)), a Lyapunov-Krasovskii
functional with delay-dependent terms (S3), the Jensen bound with the reciprocally convex
combination (S6)-(S7) for :math:`0 \le \tau(t) \le h`, :math:`\dot\tau \le \mu`, the S-procedure
for the norm-bounded uncertainty (S8) and the congruence with :math:`X = P^{-1}` plus the bound
(S10) with a fixed scalar rho. For fixed scalars (epsilon, rho) it is an LMI in all unknowns.

As :mod:`.theorem1`, it is posed for a robust verdict: minimise t subject to ``M <= t I`` and
every positivity ``>= -t I`` (with ``X - I`` under a gain bound), so that an infeasible LMI shows
as an optimum t >= 0 instead of a solver failure. The numpy check is
:mod:`.delay_dependent_dobc_check`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import picos

from ..core.blocks import observer_block
from ..core.data import Theorem1Data
from ..core.posing import pose_level
from ..core.size import SDPSize, sdp_size
from ..core.solve import read_values
from .blocks import s11_blocks, s11_layout

__all__ = [
    "DD_UNKNOWNS",
    "DelayDependentProblem",
    "build_delay_dependent_problem",
    "delay_dependent_size",
]

#: The unknowns of (S11), also the keys of its certificate.
DD_UNKNOWNS = ("X", "P2", "H", "Y", "Q_bar", "R_bar", "Z_bar", "S_bar")


@dataclass
class DelayDependentProblem:
    """A PICOS model of (S11) with handles on its unknowns and on the level t."""

    problem: picos.Problem
    unknowns: dict[str, picos.expressions.AffineExpression]
    level: picos.RealVariable
    lmi: picos.expressions.AffineExpression
    n: int

    def certificate(self) -> dict[str, np.ndarray]:
        """The unknowns' values after a solve, keyed as :data:`DD_UNKNOWNS`."""
        return self.complete(read_values(self.unknowns))

    def complete(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """`values` keyed as :data:`DD_UNKNOWNS`, with ``Q_bar = 0`` when the rate is unknown
        (the Q term of (S3) is dropped, so the model has no such unknown)."""
        values = {"Q_bar": np.zeros((self.n, self.n)), **values}
        return {key: values[key] for key in DD_UNKNOWNS}


def delay_dependent_size(
    data: Theorem1Data,
    *,
    known_rate: bool = True,
    gain_bound: bool = False,
    observer_decay: bool = False,
) -> SDPSize:
    """The size of the problem :func:`build_delay_dependent_problem` would build, unbuilt.

    The matrix of (S11) has order 4n + q (rows x, e, x(t - tau), x(t - h), xdot), + p + r with
    the uncertainty rows pi_hat and E; (S5) adds the
    PSD constraints of P2, R_bar, Z_bar, the 2n matrix (S7), X (and Q_bar), (S13) one of order
    m + n, the observer's decay one of order q.
    """
    n, m, q, p, r = data.sizes
    order = 4 * n + q + (p + r if data.has_uncertainty else 0)
    psd = [order, q, n, n, 2 * n, n] + [n] * known_rate + [m + n] * gain_bound
    psd += [q] * observer_decay
    shapes = [(n, n, True), (q, q, True), (q, n, False), (m, n, False)]
    shapes += [(n, n, True)] * (2 + known_rate) + [(n, n, False)]
    return sdp_size(psd, shapes, other_rows=1)


def build_delay_dependent_problem(
    data: Theorem1Data,
    scalars: tuple[float, float],
    *,
    tau_max: float,
    tau_rate: float | None,
    decay_rate: float = 0.0,
    gain_bound: float | None = None,
    observer_decay: float = 0.0,
    bound: float = 1e4,
) -> DelayDependentProblem:
    """Build LMI (S11) for fixed scalars (epsilon, rho).

    Parameters
    ----------
    data : Theorem1Data
        Plant, exosystem and uncertainty structure (its own tau fields are not read).
    scalars : (float, float)
        epsilon > 0 of the S-procedure (S8) and rho > 0 of the bound (S10).
    tau_max : float
        h, the bound 0 <= tau(t) <= h the certificate covers.
    tau_rate : float or None
        mu < 1 with tau'(t) <= mu; None for an unknown rate (the Q term of (S3) is dropped).
    decay_rate : float
        beta >= 0 of V' + 2 beta V <= 0 (S4).
    gain_bound : float or None
        kappa: adds (S13), ||Y|| <= kappa with X >= I, so ||K||_2 <= kappa.
    observer_decay : float
        gamma >= 0: adds Lambda22 + 2 gamma P2 <= t I, as :mod:`.theorem1` does.
    bound : float
        Frobenius-norm bound on every unknown, which keeps the problem bounded.
    """
    n, m, q, _, _ = data.sizes
    h, beta = float(tau_max), float(decay_rate)
    W, B, V = (picos.Constant(k, getattr(data, k)) for k in ("W", "B", "V"))

    X = picos.SymmetricVariable("X", n)
    P2 = picos.SymmetricVariable("P2", q)
    H = picos.RealVariable("H", (q, n))
    Y = picos.RealVariable("Y", (m, n))
    R = picos.SymmetricVariable("R_bar", n)
    Z = picos.SymmetricVariable("Z_bar", n)
    S = picos.RealVariable("S_bar", (n, n))
    unknowns = {"X": X, "P2": P2, "H": H, "Y": Y, "R_bar": R, "Z_bar": Z, "S_bar": S}
    known_rate = tau_rate is not None
    if known_rate:
        Q = picos.SymmetricVariable("Q_bar", n)
        unknowns["Q_bar"] = Q

    upper = s11_blocks(data, scalars, unknowns, h=h, beta=beta, tau_rate=tau_rate)
    lmi = s11_layout(data).picos(upper)

    # (S5): positivity of the functional and the reciprocally convex matrix (S7).
    positives = [P2, R, Z, picos.block([[Z, S], [S.T, Z]])]
    if known_rate:
        positives.append(Q)
    if gain_bound is None:
        positives.append(X)
    else:
        # (S13): X >= I and [[kappa^2 I, Y], [Y', I]] >= 0 give ||K|| <= ||Y|| ||X^-1|| <= kappa.
        positives.append(X - picos.I(n))
        positives.append(picos.block([[gain_bound**2 * np.eye(m), Y], [Y.T, np.eye(n)]]))
    decay = [observer_block(W, B, V, P2, H) + 2 * observer_decay * P2] if observer_decay > 0 else []
    problem, t = pose_level(
        lmi, positives=positives, unknowns=unknowns, bound=bound, levelled=decay
    )
    return DelayDependentProblem(problem=problem, unknowns=unknowns, level=t, lmi=lmi, n=n)
