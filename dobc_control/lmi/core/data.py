"""The numbers Theorem 1 needs, gathered from the two models and checked once.

Both the PICOS model of LMI (14) (:mod:`.theorem1`) and its numpy check (:mod:`.certificate`)
read this one record, so that neither depends on the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..._validation import require_model
from ...systems import ExosystemDisturbance, UncertainDelaySystem

__all__ = ["Theorem1Data", "check_alpha"]


@dataclass(frozen=True)
class Theorem1Data:
    """Data of LMI (14): plant (1)-(3), delay-rate bound (2) and exosystem (6).

    Shapes: A, Ad (n, n); B (n, m); Dunc (n, p); E1, E2 (r, n); W (q, q); V (m, q).
    """

    A: NDArray
    Ad: NDArray
    B: NDArray
    Dunc: NDArray
    E1: NDArray
    E2: NDArray
    W: NDArray
    V: NDArray
    tau_rate: float
    #: The delay bound tau_M of (2): not in (14), only in its decay-rate form (S12).
    tau_max: float = 0.0
    #: The input delay's bound h_M and rate bound mu_u (I1), and the prediction horizon h0 of
    #: the compensation (I3) by default: the realised constant delay, else h_M / 2.
    input_delay_max: float = 0.0
    input_delay_rate: float = 0.0
    prediction_horizon: float = 0.0

    @classmethod
    def from_models(cls, plant: UncertainDelaySystem, exo: ExosystemDisturbance) -> Theorem1Data:
        """Gather the data, checking that the exosystem drives the plant's inputs."""
        require_model(plant, UncertainDelaySystem, "plant")
        require_model(exo, ExosystemDisturbance, "exo")
        if exo.noutputs != plant.ninputs:
            raise ValueError(
                f"exo must have as many outputs as the plant has inputs (d enters as B(u + d), "
                f"eq. 1); got {exo.noutputs} outputs for {plant.ninputs} inputs"
            )
        return cls(
            A=plant.A,
            Ad=plant.Ad,
            B=plant.B,
            Dunc=plant.Dunc,
            E1=plant.E1,
            E2=plant.E2,
            W=exo.W,
            V=exo.V,
            tau_rate=plant.tau_rate,
            tau_max=plant.tau_max,
            **_input_delay(plant),
        )

    @property
    def sizes(self) -> tuple[int, int, int, int, int]:
        """(n, m, q, p, r): states, inputs, exosystem states, columns of Dunc, rows of E1, E2."""
        return (
            self.A.shape[0],
            self.B.shape[1],
            self.W.shape[0],
            self.Dunc.shape[1],
            self.E1.shape[0],
        )

    @property
    def has_uncertainty(self) -> bool:
        """True when the blocks 5-7 of (14) are present (p > 0 and r > 0)."""
        _, _, _, p, r = self.sizes
        return p > 0 and r > 0

    def undetectable_modes(self) -> NDArray:
        r"""Eigenvalues of W with :math:`\mathrm{Re} \ge 0` that B V cannot see (PBH test).

        The observer error obeys :math:`\dot e = (W + L B V) e + \dots` (10); a mode of W that is
        unobservable through :math:`B V` is not moved by any L, so (14) cannot hold.
        """
        q = self.W.shape[0]
        output = self.B @ self.V
        scale = max(1.0, np.linalg.norm(self.W), np.linalg.norm(output))
        bad = []
        for lam in np.linalg.eigvals(self.W):
            if lam.real < -1e-9:
                continue
            pencil = np.vstack([lam * np.eye(q) - self.W, output])
            if np.linalg.matrix_rank(pencil, tol=1e-9 * scale) < q:
                bad.append(lam)
        return np.array(bad)


def _input_delay(plant: UncertainDelaySystem) -> dict[str, float]:
    """The input delay's fields of the data: h_M, mu_u and the default horizon h0."""
    bound = float(getattr(plant, "input_delay_max", 0.0))
    h = getattr(plant, "input_delay", 0.0)
    horizon = 0.5 * bound if callable(h) else float(h)
    rate = float(getattr(plant, "input_delay_rate", 0.0))
    return {"input_delay_max": bound, "input_delay_rate": rate, "prediction_horizon": horizon}


def check_alpha(alpha: object) -> tuple[float, float, float, float]:
    """Validate the four positive constants alpha_1..alpha_4 of Theorem 1."""
    try:
        values = tuple(float(a) for a in alpha)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"alpha must be four positive numbers; got {alpha!r}") from exc
    if len(values) != 4 or not all(np.isfinite(v) and v > 0 for v in values):
        raise ValueError(f"alpha must be four positive finite numbers; got {alpha!r}")
    return values  # type: ignore[return-value]
