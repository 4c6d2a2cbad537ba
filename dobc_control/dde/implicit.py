r"""Radau IIA stepping of a linear delay equation, for stiff loops: :class:`RadauLinearDDE`.

The closed loops of high-gain designs are stiff: an explicit pair's step is bounded by the
stability of its fastest mode, not by accuracy.  For a
:class:`~dobc_control.dde.linear.LinearRHS`, :math:`f = A(t) y + A_d(t) y_d + c(t)`, the
stage equations of the implicit Radau IIA method (:class:`~dobc_control.dde.tableau.
RadauIIA5`) are linear in the stage derivatives :math:`K_i = f(t + c_i h, Y_i, y_d(t_i))`,

.. math::

    K_i - h \sum_j a_{ij} A(t_i) K_j = A(t_i)\, y + A_d(t_i)\, y_d(t_i - \tau(t_i)) + c(t_i),

so a step is one linear solve of size ``3 n``, no Newton iteration.  When a delayed time
falls inside the step (a delay shorter than the step), the delayed value is the step's own
collocation polynomial, :math:`y_d = y + h \sum_j p_j(\theta_i) K_j`, which is linear in the
stages too: its terms join the same solve, so overlapping steps need no fixed-point
iteration.  The history, the breakpoints and the step size control are those of
:class:`~dobc_control.dde.stepper.RungeKuttaDDE`; the continuous extension (the collocation
polynomial, degree 3) is stored as the history.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from .delays import clamp_delayed_times
from .stepper import RungeKuttaDDE

__all__ = ["RadauLinearDDE"]

_getrf, _getrs = lapack.dgetrf, lapack.dgetrs


class RadauLinearDDE(RungeKuttaDDE):
    """Radau IIA steps of ``y' = A(t) y + A_d(t) y(t - tau(t)) + c(t)``, one trace, one delay.

    Built and driven like :class:`~dobc_control.dde.stepper.RungeKuttaDDE` (same
    parameters and attributes); :func:`~dobc_control.dde.setup.check_arguments` lets only a
    :class:`~dobc_control.dde.linear.LinearRHS` without batch and with a single delay reach
    it.  ``nfev`` counts three evaluations per step tried (the stages).
    """

    def _init_method(self, setup) -> None:
        rk = setup.method
        n = self._n = setup.n
        s = self._s = rk.n_stages
        self._Z = Z = np.empty((s + 2, n))
        Z[0] = setup.y0
        self._K = Z[1:]
        # rows acting on Z = [y; K_0..K_3]: the new state, then the collocation polynomial
        # (its coefficient part scaled by h each step)
        base = np.zeros((2 + rk.degree(), s + 2))
        base[0, 0] = 1.0
        base[0, 2:] = rk.B
        base[1, 0] = 1.0
        base[2:, 1:] = rk.P.T
        self._base1 = base[:, 1:]
        self._W = base.copy()
        self._W1 = self._W[:, 1:]
        self._w_new = self._W[0]
        self._w_dense = self._W[1:]
        self._w_err = rk.E  # on K_0..K_3, not scaled by h
        self._gamma = rk.gamma
        self._poly = rk.P[1:]  # collocation polynomial weights of K_1..K_3, powers 1..3
        q1 = self._q1 = rk.error_estimator_order + 1
        self._beta = 0.2 / q1
        self._expo1 = 1.0 / q1 - 0.75 * self._beta
        self._expo = -1.0 / q1
        self._nodes, _ = rk.stage_nodes()
        self._sidx = list(range(s))
        self._stage_c = [float(c) for c in rk.C]
        self._m_nodes = s
        self._times = np.empty(s)
        self._degree = rk.degree()
        self._L = np.empty((s, n, s, n))
        self._L_flat = self._L.reshape(s * n, s * n)
        self._L_rows = self._L.reshape(s, n, s * n)
        self._coupling_blocks = np.einsum("ij,ab->iajb", rk.A, np.eye(n)).reshape(s, n, s * n)
        self._eye = np.eye(n)
        self._powers = np.arange(1, rk.degree() + 1)
        # bound here too: a zero delay (an ODE) skips the explicit stepper's linear set-up;
        # the joint coefficients [A | A_d | c] of the stage times are written in one call
        self._stage_joint = setup.fun.stage_joint
        self._J3 = np.zeros((s, n, 2 * n + 1))

    def _attempt(
        self, t: float, h: float, t_new: float
    ) -> tuple[np.ndarray, np.ndarray, float, bool]:
        """One try of the step ``t -> t_new``: new state, error scale, error norm, ``True``."""
        np.multiply(self._base1, h, out=self._W1)
        n, s = self._n, self._s
        times = self._times
        np.multiply(self._nodes, h, out=times)
        times += t
        times[-1] = t_new
        t_delayed = clamp_delayed_times(self._delays.delayed_times(times), times)
        J3 = self._J3
        self._stage_joint(times, J3)
        A3, Ad3, c_st = J3[:, :, :n], J3[:, :, n : 2 * n], J3[:, :, 2 * n]
        y = self.y
        L = self._L
        # L[i, :, j, :] = delta_ij I - h a_ij A(t_i), row block i being A(t_i) [a_ij I]_j
        np.matmul(A3, self._coupling_blocks, out=self._L_rows)
        self._L_rows *= -h
        self._L_flat.flat[:: s * n + 1] += 1.0
        rhs = np.matmul(A3, y)
        over = t_delayed > t
        n_over = int(np.count_nonzero(over))
        if n_over == s:
            yd = np.broadcast_to(y, (s, n))
        else:
            yd = self._delayed_values(np.where(over, t, t_delayed) if n_over else t_delayed, False)
        rhs += np.matmul(Ad3, yd[:, :, None])[:, :, 0]
        if n_over:
            # y_d(t_i - tau) = y + h sum_j p_j(theta_i) K_j inside the step
            theta = (t_delayed - t) / h
            weights = (theta[:, None] ** self._powers) @ self._poly.T
            weights *= over[:, None] * h
            L -= weights[:, None, :, None] * Ad3[:, :, None, :]
        rhs += c_st
        self.nfev += s
        self._slot_filled = False
        stages = _solve(self._L_flat, rhs.reshape(s * n))
        if stages is None:
            return y, self._sc, math.inf, True
        self._K[1:] = stages.reshape(s, n)
        y_new = np.dot(self._w_new, self._Z)
        sc_new = np.abs(y_new)
        sc_new *= self._rtol
        sc_new += self._atol
        if self._fixed_step is not None:
            return y_new, sc_new, 0.0 if math.isfinite(float(sc_new.max())) else math.nan, True
        err = self._error_norm(A3[-1], h, np.maximum(self._sc, sc_new))
        return y_new, sc_new, err, True

    def _error_norm(self, J: np.ndarray, h: float, scale: np.ndarray) -> float:
        """Hairer and Wanner's estimate, filtered once more when it exceeds the tolerance."""
        M = self._eye * (self._gamma / h)
        M -= J
        numerator = np.dot(self._w_err, self._K)
        lu, piv, info = _getrf(M.T)
        if info != 0:
            return math.inf
        err_vec = _getrs(lu, piv, numerator, trans=1)[0]
        err = self._rms(err_vec / scale)
        if err > 1.0:
            # f(t, y + err) + ZE, as in Hairer and Wanner's first and rejected steps
            err_vec = _getrs(lu, piv, numerator + J @ err_vec, trans=1)[0]
            err = self._rms(err_vec / scale)
        return err


def _solve(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """``matrix^{-1} rhs`` (``None`` if singular) by LAPACK, on the C-ordered ``matrix``.

    The Fortran-ordered view ``matrix.T`` is factored and solved transposed, which spares
    a copy and the per-call checks of :func:`numpy.linalg.solve`.
    """
    lu, piv, info = _getrf(matrix.T)
    if info != 0:
        return None
    x, info = _getrs(lu, piv, rhs, trans=1)
    return x if info == 0 else None
