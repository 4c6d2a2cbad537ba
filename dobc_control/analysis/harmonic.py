r"""The harmonic steady state of a loop driven by a harmonic d, from the delay system's frequency
response.

:func:`harmonic_steady_state` gives the persistent error of the nominal loop (F = 0, constant
delay) under :math:`d = \mathrm{Re}(\hat d e^{j\omega t})`, for u = K x or for the DOBC loop of a
design; :func:`steady_state_amplitude` and :func:`delay_frequency_response` are its two steps.
The DOBC loop's matrices are those :func:`~dobc_control.simulate.loop_matrices` builds for the
simulation, so that both read one construction of the loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_matrix, finite_number, require_model
from ..design import ControllerObserver
from ..simulate import loop_matrices
from ..systems import ExosystemDisturbance, UncertainDelaySystem
from .roots import spectral_abscissa

__all__ = [
    "HarmonicSteadyState",
    "delay_frequency_response",
    "harmonic_steady_state",
    "steady_state_amplitude",
]


def delay_frequency_response(
    A_cl: ArrayLike,
    B_d: ArrayLike,
    omega: float,
    *,
    Ad: ArrayLike | None = None,
    tau: float = 0.0,
) -> NDArray:
    r"""Frequency response of a delay system, :math:`G(j\omega)`.

    :math:`G(j\omega) = (j\omega I - A_{cl} - A_d e^{-j\omega\tau})^{-1} B_d`.

    The steady-state response of the stable delay system
    :math:`\dot x = A_{cl} x + A_d x(t - \tau) + B_d d` to :math:`d = \mathrm{Re}(\hat d
    e^{j\omega t})` is :math:`x = \mathrm{Re}(G(j\omega)\hat d e^{j\omega t})`: substitute the
    ansatz, the delay becomes the factor :math:`e^{-j\omega\tau}`.

    Parameters
    ----------
    A_cl : array_like, shape (N, N)
        Undelayed closed-loop matrix (for u = K x: A + B K).
    B_d : array_like, shape (N, m)
        Disturbance input matrix.
    omega : float
        Frequency in rad/s.
    Ad : array_like, shape (N, N), optional
        Delayed-state matrix (default zero).
    tau : float
        Constant delay >= 0.

    Returns
    -------
    ndarray, complex, shape (N, m)

    See Also
    --------
    steady_state_amplitude : the amplitudes of :math:`G(j\omega)\hat d`.
    harmonic_steady_state : the same for a design's loop.

    Examples
    --------
    x' = -x + d at 1 rad/s: :math:`G(j) = 1/(j + 1) = (1 - j)/2`.

    >>> import dobc_control as dc
    >>> complex(dc.delay_frequency_response([[-1.0]], [[1.0]], 1.0)[0, 0])
    (0.5-0.5j)
    """
    A_cl = as_matrix(A_cl, "A_cl", (None, None))
    N = A_cl.shape[0]
    if A_cl.shape != (N, N):
        raise ValueError(f"A_cl must be square; got shape {A_cl.shape}")
    B_d = as_matrix(B_d, "B_d", (N, None))
    Ad = np.zeros((N, N)) if Ad is None else as_matrix(Ad, "Ad", (N, N))
    omega = finite_number(omega, "omega")
    tau = finite_number(tau, "tau")
    if tau < 0:
        raise ValueError(f"tau must be >= 0; got {tau:g}")
    char = 1j * omega * np.eye(N) - A_cl - Ad * np.exp(-1j * omega * tau)
    return np.linalg.solve(char, B_d.astype(complex))


def steady_state_amplitude(
    A_cl: ArrayLike,
    B_d: ArrayLike,
    omega: float,
    d_hat: ArrayLike | None = None,
    *,
    Ad: ArrayLike | None = None,
    tau: float = 0.0,
) -> NDArray:
    r"""Per-component steady-state amplitude :math:`|G(j\omega)\hat d|` under a harmonic d.

    For the stable loop :math:`\dot x = A_{cl} x + A_d x(t-\tau) + B_d d`,
    :math:`d = \mathrm{Re}(\hat d e^{j\omega t})`, every solution tends to
    :math:`\mathrm{Re}(G(j\omega)\hat d e^{j\omega t})` (:func:`delay_frequency_response`), whose
    components oscillate with amplitudes :math:`|(G(j\omega)\hat d)_i|`. The stability of the loop
    is not checked here (see :func:`harmonic_steady_state`).

    Parameters
    ----------
    A_cl, B_d, omega, Ad, tau
        As for :func:`delay_frequency_response`.
    d_hat : array_like, complex, shape (m,), optional
        Phasor of the disturbance; needed unless m = 1 (then 1, a unit cosine).

    Returns
    -------
    ndarray, shape (N,)

    See Also
    --------
    delay_frequency_response : the response :math:`G(j\omega)` itself.

    Examples
    --------
    x' = -x + d with d = cos t: the amplitude is :math:`|1/(j + 1)| = 1/\sqrt 2`.

    >>> import dobc_control as dc
    >>> dc.steady_state_amplitude([[-1.0]], [[1.0]], 1.0).round(6)
    array([0.707107])
    """
    G = delay_frequency_response(A_cl, B_d, omega, Ad=Ad, tau=tau)
    return np.abs(G @ _phasor(d_hat, G.shape[1]))


@dataclass(frozen=True)
class HarmonicSteadyState:
    r"""The periodic steady state :math:`x(t) = \mathrm{Re}(\hat x e^{j\omega t})` of a loop.

    Attributes
    ----------
    omega, tau : float
        Frequency and constant delay.
    d_hat : ndarray, complex, shape (m,)
        Disturbance phasor, :math:`d = \mathrm{Re}(\hat d e^{j\omega t})`.
    x_hat : ndarray, complex, shape (n,)
        State phasor.
    response : ndarray, complex, shape (n, m)
        :math:`G(j\omega)` from d to x.
    compensated : bool
        Whether the loop is the DOBC composite loop (11)-(13) with the observer (8).

    See Also
    --------
    harmonic_steady_state : computes it.

    Examples
    --------
    x' = -x + d with d = cos t settles to :math:`\cos(t - \pi/4)/\sqrt 2`:

    >>> import dobc_control as dc
    >>> plant = dc.UncertainDelaySystem([[-1.0]], [[1.0]])
    >>> ss = dc.harmonic_steady_state(plant, [[0.0]], 1.0)
    >>> ss.amplitude.round(6), ss.phase.round(6), round(ss.period, 6)
    (array([0.707107]), array([-0.785398]), 6.283185)
    """

    omega: float
    tau: float
    d_hat: NDArray
    x_hat: NDArray
    response: NDArray
    compensated: bool

    @property
    def amplitude(self) -> NDArray:
        """Amplitude of each state's oscillation, :math:`|\\hat x_i|`."""
        return np.abs(self.x_hat)

    @property
    def phase(self) -> NDArray:
        """Phase of each state's oscillation (rad), relative to :math:`e^{j\\omega t}`."""
        return np.angle(self.x_hat)

    @property
    def period(self) -> float:
        """2 pi / omega."""
        return 2 * math.pi / self.omega

    def evaluate(self, t: ArrayLike) -> NDArray:
        """The steady state x(t) at times `t`, shape (n, len(t))."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        return np.real(self.x_hat[:, None] * np.exp(1j * self.omega * times)[None, :])


def harmonic_steady_state(
    plant: UncertainDelaySystem,
    K: ArrayLike,
    omega: float,
    d_hat: ArrayLike | None = None,
    *,
    tau: float = 0.0,
    exo: ExosystemDisturbance | None = None,
    L: ArrayLike | None = None,
    check_stability: bool = True,
) -> HarmonicSteadyState:
    r"""Steady state of the nominal loop (F = 0, constant delay tau) under a harmonic d.

    Without `L`, the loop u = K x:
    :math:`\dot x = (A + BK) x + A_d x(t-\tau) + B d`, so
    :math:`\hat x = (j\omega I - A - BK - A_d e^{-j\omega\tau})^{-1} B \hat d`.

    With `L` (and `exo`), the DOBC loop (8), (11)-(13), on the state :math:`(x, \varsigma)` with
    :math:`u = (K + VL)x - V\varsigma`:

    .. math::

        \dot x &= (A + BK + BVL) x - BV\varsigma + A_d x_\tau + B d, \\
        \dot\varsigma &= (LA + LBK - WL) x + W\varsigma + L A_d x_\tau,

    (the L B V L terms of (8) cancel). This loop contains the exosystem's dynamics W (the
    observer's internal model): for an eigenvector :math:`Wv = j\omega v`, the pair
    :math:`x \equiv 0,\ \varsigma = v e^{j\omega t}` solves it with :math:`d = Vv e^{j\omega t}`,
    because then :math:`d - \hat d = V(v - \varsigma) e^{\cdot} = 0` and
    :math:`\dot\varsigma = W\varsigma`. So :math:`G(j\omega) V v = 0`: under the exosystem's own
    harmonic the steady-state error is zero, for every delay tau that keeps the loop stable, as
    the paper claims (section 6). A d_hat outside :math:`V\ker(W - j\omega I)` (a harmonic the
    exosystem cannot produce) is not rejected.

    Parameters
    ----------
    plant : UncertainDelaySystem
    K : array_like, shape (m, n)
        State-feedback gain (``design.K`` or ``baseline.K``).
    omega : float
        Frequency, rad/s.
    d_hat : array_like, complex, shape (m,), optional
        Disturbance phasor. Default: with `exo`, the exosystem's own harmonic at omega,
        :math:`V v` for the eigenvector :math:`Wv = j\omega v` scaled to a largest entry 1
        (omega must then be a simple eigenvalue frequency of W); otherwise 1 for m = 1.
    tau : float
        Constant delay >= 0.
    exo : ExosystemDisturbance, optional
        Needed with `L`; also gives the default d_hat.
    L : array_like, shape (q, n), optional
        Observer gain: the DOBC loop with compensation u = K x - d_hat.
    check_stability : bool
        Check that the loop is exponentially stable at tau (no steady state otherwise), using
        :func:`~dobc_control.analysis.roots.spectral_abscissa` for tau > 0.

    Returns
    -------
    HarmonicSteadyState

    Raises
    ------
    ValueError
        Bad input, or (`check_stability`) an unstable loop.

    See Also
    --------
    steady_state_amplitude, delay_frequency_response : the same for any delay system.
    simulate : the transient as well, with the true delay and uncertainty.

    Examples
    --------
    Under the exosystem's own harmonic the DOBC loop has no steady-state error, and the same K
    without the observer keeps an oscillation:

    >>> import dobc_control as dc
    >>> from dobc_control.examples import fighter
    >>> plant, exo = fighter.plant(), fighter.exosystem()
    >>> K, L = fighter.K_PRINTED, fighter.L_PRINTED
    >>> dobc = dc.harmonic_steady_state(plant, K, 1.5, exo=exo, L=L)
    >>> plain = dc.harmonic_steady_state(plant, K, 1.5, exo=exo)
    >>> bool(dobc.amplitude.max() < 1e-9 < plain.amplitude.max())
    True
    """
    require_model(plant, UncertainDelaySystem, "plant")
    n, m = plant.B.shape
    K = as_matrix(K, "K", (m, n))
    omega = finite_number(omega, "omega")
    tau = finite_number(tau, "tau")
    if tau < 0:
        raise ValueError(f"tau must be >= 0; got {tau:g}")
    if exo is not None:
        require_model(exo, ExosystemDisturbance, "exo")
        if exo.noutputs != m:
            raise ValueError(f"exo must have {m} outputs (the plant's inputs); got {exo.noutputs}")
    A, Ad, B = plant.A, plant.Ad, plant.B
    if L is None:
        A0, A1, Bd = A + B @ K, Ad, B
    else:
        if exo is None:
            raise ValueError("L needs exo: the observer (8) runs on the exosystem's W and V")
        q = exo.nstates
        pair = ControllerObserver.from_gains(plant, exo, K, as_matrix(L, "L", (q, n)))
        loop = loop_matrices(plant, pair, exo_in_state=False)
        A0, Bd = loop.M0, loop.Bd
        A1 = np.hstack([loop.M1, np.zeros((n + q, q))])
    if check_stability:
        _check_loop_stable(A0, A1, tau, "K" if L is None else "K, L")
    if d_hat is None and exo is not None:
        d_hat = _exosystem_phasor(exo, omega)
    d_hat = _phasor(d_hat, m)
    G = delay_frequency_response(A0, Bd, omega, Ad=A1, tau=tau)[:n]
    return HarmonicSteadyState(
        omega=omega, tau=tau, d_hat=d_hat, x_hat=G @ d_hat, response=G, compensated=L is not None
    )


# -- helpers ------------------------------------------------------------------------------------


def _check_loop_stable(A0: NDArray, A1: NDArray, tau: float, name: str) -> None:
    if tau == 0:
        abscissa = float(np.max(np.linalg.eigvals(A0 + A1).real))
    else:
        abscissa = spectral_abscissa(A0, A1, tau)
    if not abscissa < 0:
        raise ValueError(
            f"{name}: the closed loop is not exponentially stable at tau = {tau:g} (spectral "
            f"abscissa {abscissa:+.6g}), so it has no harmonic steady state"
        )


def _exosystem_phasor(exo: ExosystemDisturbance, omega: float) -> NDArray:
    """V v for the eigenvector W v = j omega v, scaled to a largest entry 1 (real where it is)."""
    W, V = exo.W, exo.V
    q = W.shape[0]
    _, sv, vh = np.linalg.svd(W - 1j * omega * np.eye(q))
    tol = 1e-9 * max(1.0, float(np.abs(W).max(initial=0.0)), abs(omega))
    null = vh[sv <= tol].conj().T if sv.size else np.zeros((q, 0))
    if null.shape[1] == 0:
        raise ValueError(
            f"omega = {omega:g} is not a frequency of the exosystem (j omega is not an eigenvalue "
            "of W); give d_hat"
        )
    if null.shape[1] > 1:
        raise ValueError(
            f"omega = {omega:g} is a multiple eigenvalue frequency of W ({null.shape[1]} "
            "independent harmonics), so the exosystem's harmonic is not unique; give d_hat"
        )
    d = V @ null[:, 0]
    if not np.any(np.abs(d) > tol):
        raise ValueError(f"omega = {omega:g}: V does not see the exosystem's mode; give d_hat")
    # The first of the largest entries becomes 1, so that ties (equal amplitudes on several
    # channels, as in the paper's example) give a reproducible phase reference.
    size = np.abs(d)
    return d / d[int(np.flatnonzero(size >= (1 - 1e-9) * size.max())[0])]


def _phasor(d_hat: ArrayLike | None, m: int) -> NDArray:
    if d_hat is None:
        if m != 1:
            raise ValueError(f"d_hat must be given for a disturbance with {m} channels")
        return np.ones(1, dtype=complex)
    try:
        value = np.array(d_hat, dtype=complex).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"d_hat must be a complex vector; got {d_hat!r}") from exc
    if value.size != m or not np.all(np.isfinite(value)):
        raise ValueError(f"d_hat must be a finite vector of length {m}; got {d_hat!r}")
    return value
