r"""The delay-independent bounded-real LMI of a robust H-infinity state feedback, in PICOS.

This is the baseline of Theorem 1 without disturbance observer: d is treated as an unknown L2
signal, not modelled. Its numpy check is :mod:`.brl_check`; the design that solves it is
:func:`~dobc_control.robust_state_feedback`.

The bounded-real LMI
====================

Plant (1)-(4) with u = K x, d an L2 disturbance and the performance output

.. math:: z = C_z x, \qquad C_z = \begin{bmatrix} I_n \\ \rho K \end{bmatrix}

(:math:`\rho` = ``control_weight``; z = x when :math:`\rho = 0`). With
:math:`\bar A = A + BK` the closed loop is

.. math:: \dot x = (\bar A + \Delta A) x + (A_d + \Delta A_d) x_\tau + B d,
          \qquad x_\tau = x(t - \tau(t)).

**Functional.** The paper's (15) without the observer part,
:math:`V = x^T P x + \int_{t-\tau(t)}^{t} x^T(s) P_1 x(s)\,ds` with :math:`P, P_1 > 0`. Along the
trajectories, since :math:`\dot\tau \le \tau_D` (2) and :math:`P_1 > 0`,

.. math:: \dot V \le 2 x^T P [(\bar A + \Delta A) x + (A_d + \Delta A_d) x_\tau + B d]
          + x^T P_1 x - (1 - \tau_D) x_\tau^T P_1 x_\tau .

**Performance.** If :math:`\dot V + z^T z - \gamma^2 d^T d < 0` for every non-zero
:math:`\eta = (x, x_\tau, d)`, integrating from a zero initial function (V(0) = 0,
V(infinity) >= 0) gives :math:`\|z\|_{L_2} < \gamma \|d\|_{L_2}`, and with d = 0 it gives
:math:`\dot V < 0`: asymptotic stability for every delay with (2), of any size (delay-independent),
and for every admissible F(t). In :math:`\eta` coordinates
:math:`\dot V + z^T z - \gamma^2 d^T d \le \eta^T (\Omega_0 + \Psi F \bar E + \bar E^T F^T \Psi^T)
\eta` with

.. math::

    \Omega_0 = \begin{bmatrix}
        P\bar A + \bar A^T P + P_1 + C_z^T C_z & P A_d & P B \\
        A_d^T P & -(1 - \tau_D) P_1 & 0 \\
        B^T P & 0 & -\gamma^2 I_m
    \end{bmatrix}, \quad
    \Psi = \begin{bmatrix} P D \\ 0 \\ 0 \end{bmatrix}, \quad
    \bar E = \begin{bmatrix} E_1 & E_2 & 0 \end{bmatrix},

because :math:`2x^T P \Delta A x + 2 x^T P \Delta A_d x_\tau = 2 x^T P D F (E_1 x + E_2 x_\tau)`
by (3).

**Uncertainty.** Lemma 1 (5) with :math:`X \to \Psi^T`, :math:`Y \to F \bar E` and a scalar
:math:`\varepsilon > 0`, then :math:`F^T F \le I` (4):
:math:`\Psi F \bar E + \bar E^T F^T \Psi^T \le \varepsilon \Psi\Psi^T
+ \varepsilon^{-1} \bar E^T \bar E`. The paper bounds the E1 and E2 terms separately with
alpha_1, alpha_2 (22)-(23); one epsilon for the stacked :math:`\bar E` is enough because the same
F multiplies both, and by Petersen's lemma it loses nothing: the inequality holds for every
:math:`\|F\| \le 1` exactly when some :math:`\varepsilon > 0` gives
:math:`\Omega_0 + \varepsilon \Psi\Psi^T + \varepsilon^{-1} \bar E^T \bar E < 0`.

**Congruence.** As in the paper, multiply by :math:`T = \mathrm{diag}(X, X, I_m)` on both sides
with :math:`X = P^{-1}`, :math:`Y = K X`, :math:`\bar P_1 = X P_1 X`. Block by block:

* (1,1): :math:`X(P\bar A + \bar A^T P)X = AX + BY + XA^T + Y^TB^T`;
  :math:`X P_1 X = \bar P_1`; :math:`X C_z^T C_z X = X X + \rho^2 Y^T Y`;
  :math:`\varepsilon X P D D^T P X = \varepsilon D D^T`;
* (1,2): :math:`X P A_d X = A_d X`; (1,3): :math:`X P B = B`;
* (2,2): :math:`-(1 - \tau_D)\bar P_1`; (3,3): :math:`-\gamma^2 I_m`;
* :math:`T \bar E^T \bar E T = G G^T` with :math:`G = [X E_1^T; X E_2^T; 0]`.

**Schur complement** of the three quadratic terms :math:`\varepsilon^{-1} G G^T`, :math:`X X` and
:math:`\rho^2 Y^T Y` gives the LMI in :math:`(X, Y, \bar P_1, \varepsilon, \gamma^2)`

.. math::

    \mathcal M = \begin{bmatrix}
        \Pi_{11} & A_d X & B & X E_1^T & X & \rho Y^T \\
        X A_d^T & (\tau_D - 1)\bar P_1 & 0 & X E_2^T & 0 & 0 \\
        B^T & 0 & -\gamma^2 I_m & 0 & 0 & 0 \\
        E_1 X & E_2 X & 0 & -\varepsilon I_r & 0 & 0 \\
        X & 0 & 0 & 0 & -I_n & 0 \\
        \rho Y & 0 & 0 & 0 & 0 & -I_m
    \end{bmatrix} < 0, \qquad X > 0,\; \bar P_1 > 0,\; \varepsilon > 0,

    \Pi_{11} = AX + BY + XA^T + Y^TB^T + \bar P_1 + \varepsilon D D^T,

with K = Y X^-1. Compared with (14): :math:`\Pi_{11}` is :math:`\Lambda_{11}` without the
Leibniz-Newton weights :math:`\bar Q_1` (the baseline's functional has no such terms) and with
one epsilon for alpha_1 + alpha_2; the (2,2) block is :math:`\Lambda_{33}` without
:math:`\bar Q_2`; the B column takes the place of BV (d enters directly instead of through the
observer error V e); the last two columns are the performance output. The last row and column are
dropped when :math:`\rho = 0`, the epsilon row and column when the plant has no uncertainty.
tau_max does not enter: the bound holds for every delay size.

**A caveat on the optimum.** d enters through B, the control's own channel (matched disturbance).
For the delay-free nominal loop the infimum of gamma over K is then 0 when z = x (a high gain
rejects d: almost disturbance decoupling) and equals :math:`\rho` when z = (x, rho u) and
:math:`A` is unstable (u tends to -d, so z tends to -rho d); only for a stable A is it below
:math:`\rho`, namely :math:`\gamma_*^2 = \rho^2 g_0^2 / (\rho^2 + g_0^2)` with
:math:`g_0 = \|(sI - A)^{-1} B\|_\infty` (the DGKF Riccati test, see the tests). Wherever the
infimum is approached by an unbounded gain, the minimum found is set by ``bound``, the norm bound
on the unknowns; :attr:`~dobc_control.RobustFeedback.bound_active` says so. Passing a target
``gamma`` instead gives a well-posed design with moderate gains.

"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import picos

from ...systems import UncertainDelaySystem
from ..brl.check import check_weight
from ..core.size import SDPSize, sdp_size
from ..core.solve import read_values

__all__ = ["BRLProblem", "brl_size", "build_brl_problem"]


@dataclass
class BRLProblem:
    """A PICOS model of the bounded-real LMI with handles on its unknowns and levels.

    ``level`` is the t of ``M <= t I`` (None when gamma^2 is minimised); ``gamma2`` is the
    variable gamma^2 (or the fixed number).
    """

    problem: picos.Problem
    unknowns: dict[str, Any]
    level: Any
    gamma2: Any

    def certificate(self, gamma: float) -> dict[str, Any]:
        """The unknowns' values after a solve, with epsilon as a float and the given gamma."""
        return certificate_at(read_values(self.unknowns), gamma)


def certificate_at(values: dict[str, Any], gamma: float) -> dict[str, Any]:
    """A certificate from read-back values: epsilon as a float (None without it), and gamma."""
    certificate = dict(values)
    eps = certificate.get("epsilon")
    certificate["epsilon"] = None if eps is None else float(np.asarray(eps).item())
    certificate["gamma"] = float(gamma)
    return certificate


def brl_size(plant: UncertainDelaySystem, *, control_weight: float = 0.0) -> SDPSize:
    """The size of the problem :func:`build_brl_problem` builds, from block sizes alone."""
    n, m = plant.B.shape
    r = plant.E1.shape[0] if plant.has_uncertainty else 0
    order = 2 * n + m + r + n + (m if control_weight > 0 else 0)
    shapes = [(n, n, True), (m, n, False), (n, n, True)] + ([(1, 1, False)] * bool(r))
    return sdp_size([order, n, n], shapes, other_rows=3)


def build_brl_problem(
    plant: UncertainDelaySystem,
    *,
    control_weight: float = 0.0,
    bound: float = 1e4,
    gamma: float | None = None,
) -> BRLProblem:
    """The bounded-real LMI of the module docstring as a PICOS problem.

    ``gamma=None``: minimise gamma^2 subject to the non-strict LMI (phase 1, the infimum).
    ``gamma`` given: minimise t subject to M <= t I, X, P1_bar >= -t I, epsilon >= -t at that
    gamma, so that t < 0 is a strictly feasible point (phase 2, the certificate).
    """
    rho = check_weight(control_weight)
    n, m = plant.B.shape
    C = picos.Constant
    A, Ad, B = C("A", plant.A), C("Ad", plant.Ad), C("B", plant.B)
    X = picos.SymmetricVariable("X", n)
    Y = picos.RealVariable("Y", (m, n))
    P1 = picos.SymmetricVariable("P1_bar", n)
    unknowns: dict[str, Any] = {"X": X, "Y": Y, "P1_bar": P1}
    g = picos.RealVariable("gamma2") if gamma is None else gamma**2
    t = None if gamma is None else picos.RealVariable("t")
    uncertain = plant.has_uncertainty

    pi11 = A * X + B * Y + X * A.T + Y.T * B.T + P1
    rows = [
        [pi11, Ad * X, B],
        [X * Ad.T, (plant.tau_rate - 1) * P1, 0],
        [B.T, 0, -g * np.eye(m)],
    ]
    if uncertain:
        eps = picos.RealVariable("epsilon")
        unknowns["epsilon"] = eps
        Dunc, E1, E2 = C("D", plant.Dunc), C("E1", plant.E1), C("E2", plant.E2)
        r = plant.E1.shape[0]
        rows[0][0] = pi11 + eps * (Dunc * Dunc.T)
        rows[0].append(X * E1.T)
        rows[1].append(X * E2.T)
        rows[2].append(0)
        rows.append([E1 * X, E2 * X, 0, -eps * np.eye(r)])
    for k, row in enumerate(rows):
        row.append(X if k == 0 else 0)
    rows.append([X] + [0] * (len(rows[0]) - 2) + [-np.eye(n)])
    if rho > 0:
        for k, row in enumerate(rows):
            row.append(rho * Y.T if k == 0 else 0)
        rows.append([rho * Y] + [0] * (len(rows[0]) - 2) + [-np.eye(m)])
    M = picos.block(rows)

    problem = picos.Problem()
    if gamma is None:
        problem.set_objective("min", g)
        problem.add_constraint(M << 0)
        problem.add_constraint(X >> 0)
        problem.add_constraint(P1 >> 0)
        if uncertain:
            problem.add_constraint(unknowns["epsilon"] >= 0)
        problem.add_constraint(g <= bound)
    else:
        problem.set_objective("min", t)
        problem.add_constraint(M << t * picos.I(M.shape[0]))
        problem.add_constraint(X >> -t * picos.I(n))
        problem.add_constraint(P1 >> -t * picos.I(n))
        if uncertain:
            problem.add_constraint(unknowns["epsilon"] >= -t)
    for var in unknowns.values():
        problem.add_constraint(abs(var) <= bound)
    return BRLProblem(problem=problem, unknowns=unknowns, level=t, gamma2=g)
