"""The closed loop's matrices: x' = A(t) x + A_d(t) x(t - tau) + c(t), written once for the
stepper, the harmonic analysis and the kernel (:func:`loop_matrices`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .design import ControllerObserver
from .response import (  # the output grid's constants and checks, also read from here
    DEFAULT_MAX_POINTS,  # noqa: F401
    DEFAULT_POINTS_PER_SECOND,  # noqa: F401
    MEMORY_BUDGET,  # noqa: F401
    REALISATION_SPACING,  # noqa: F401
)
from .systems import UncertainDelaySystem


def _sinusoid_expansion(F: Any, G: NDArray, N: int) -> tuple[NDArray, NDArray, NDArray] | None:
    r"""Frequencies, phases and joint coefficient matrices of :math:`F(t)` as a sum of sines.

    ``F.sinusoid_terms()`` gives :math:`F(t) = \sum_k \cos(\omega_k t) C_k + \sin(\omega_k
    t) S_k`; with :math:`\cos x = \sin(x + \pi/2)` each nonzero term is one sine. `G` maps the
    flattened F to the flattened :math:`[A \mid A_d]` (shape (p r, 2 N^2)); the result's
    matrices are laid out as :meth:`ClosedLoopRHS.stage_joint`'s rows, (J, N (2N + 1)).
    ``None`` when F is not of that form.
    """
    sinusoid_terms = getattr(F, "sinusoid_terms", None)
    if sinusoid_terms is None:
        return None
    omegas, coefficients = sinusoid_terms()
    K = omegas.size
    flat = np.asarray(coefficients, dtype=float).reshape(2 * K, -1)
    keep = np.flatnonzero(np.any(flat != 0, axis=1))
    omegas2 = np.concatenate([omegas, omegas])[keep].astype(float)
    phases = np.concatenate([np.full(K, np.pi / 2), np.zeros(K)])[keep]
    G_terms = np.zeros((keep.size, N, 2 * N + 1))
    G_terms[:, :, : 2 * N] = (flat[keep] @ G).reshape(keep.size, N, 2 * N)
    return omegas2, phases, G_terms.reshape(keep.size, -1)


@dataclass(frozen=True)
class LoopMatrices:
    r"""The nominal loop's matrices, built once from a design's StateSpace systems.

    With the controller :math:`u = K_x x + K_d \hat d` (``design.controller.D``) and the observer
    :math:`\dot\varsigma = A_o\varsigma + B_x x + B_\tau x(t-\tau) + B_u u`,
    :math:`\hat d = C_o \varsigma + D_x x` (``design.observer``), u is
    :math:`U_x x + U_\varsigma \varsigma` with :math:`U_x = K_x + K_d D_x`,
    :math:`U_\varsigma = K_d C_o`, and on :math:`z = (x, [\xi], \varsigma)`

    .. math::

        \dot x &= (A + B U_x) x + [B V \xi] + B U_\varsigma \varsigma + A_d x(t-\tau) + [B d],\\
        \dot\xi &= W \xi,\\
        \dot\varsigma &= (B_x + B_u U_x) x + (A_o + B_u U_\varsigma)\varsigma + B_\tau x(t-\tau),

    which for the observer (8) and the control (11)-(13) is the loop of the module docstring.

    Attributes
    ----------
    M0 : ndarray, shape (N, N)
        Undelayed part.
    M1 : ndarray, shape (N, n)
        Delayed part, acting on x(t - tau).
    Bd : ndarray, shape (N, m)
        Input of a given disturbance signal d (zero when xi is in z).
    d_hat_map, u_map : ndarray, shape (m, n + q)
        d_hat and u as maps of (x, sigma).
    """

    M0: NDArray
    M1: NDArray
    Bd: NDArray
    d_hat_map: NDArray
    u_map: NDArray


def loop_matrices(
    plant: UncertainDelaySystem, design: ControllerObserver, *, exo_in_state: bool = True
) -> LoopMatrices:
    """The one construction of the loop's matrices, from ``design.controller.D`` and
    ``design.observer``'s A, B, C, D (and the design's exosystem W, V when xi is in z).

    Used by :func:`closed_loop` (and so by :func:`simulate`) and by
    :func:`~dobc_control.harmonic_steady_state`.
    """
    A, Ad, B = plant.A, plant.Ad, plant.B
    n, m = B.shape
    obs = design.observer
    q = obs.nstates
    Kx, Kd = design.controller.D[:, :n], design.controller.D[:, n:]
    Bx, Btau, Bu = obs.B[:, :n], obs.B[:, n : 2 * n], obs.B[:, 2 * n :]
    if np.any(obs.D[:, n:]):
        raise ValueError("design: the observer's output may read x only, not x(t - tau) or u")
    Ux = Kx + Kd @ obs.D[:, :n]
    Us = Kd @ obs.C
    x_row = [A + B @ Ux, B @ Us]
    sigma_row = [Bx + Bu @ Ux, obs.A + Bu @ Us]
    if exo_in_state:
        W, V = design.W, design.V
        M0 = np.block(
            [
                [x_row[0], B @ V, x_row[1]],
                [np.zeros((q, n)), W, np.zeros((q, q))],
                [sigma_row[0], np.zeros((q, q)), sigma_row[1]],
            ]
        )
        M1 = np.vstack([Ad, np.zeros((q, n)), Btau])
        Bd = np.zeros((n + 2 * q, m))
    else:
        M0 = np.block([x_row, sigma_row])
        M1 = np.vstack([Ad, Btau])
        Bd = np.vstack([B, np.zeros((q, m))])
    d_hat_map = np.hstack([obs.D[:, :n], obs.C])
    return LoopMatrices(M0=M0, M1=M1, Bd=Bd, d_hat_map=d_hat_map, u_map=np.hstack([Ux, Us]))
