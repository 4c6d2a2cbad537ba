"""Theorem 1 of the paper: the delay-independent LMI (14), as an LMI family.

:mod:`.model` poses (14) in PICOS, :mod:`.check` evaluates it with numpy (never PICOS); the
family class :class:`Theorem1` is what the design pipeline and the registry know.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

from numpy.typing import NDArray

from ..core.data import Theorem1Data, check_alpha
from ..core.size import SDPSize
from ..family import BorderRows, FamilyOptions, refuse_input_delay
from .check import CertificateReport, check_certificate, lmi14_matrix
from .cost_check import CostReport, check_cost_certificate, cost_matrix
from .cost_model import build_cost_problem, cost_size
from .model import Theorem1Problem, build_theorem1_problem, theorem1_size

__all__ = [
    "CertificateReport",
    "CostReport",
    "Theorem1",
    "Theorem1Problem",
    "build_theorem1_problem",
    "check_certificate",
    "lmi14_matrix",
    "theorem1_size",
]


class Theorem1:
    """LMI (14) of Theorem 1 (delay-independent): the point is alpha_1..alpha_4 of (22)-(25).

    With ``decay_rate`` it is (S12) (a decay for delays up to the plant's tau_max), with
    ``gain_bound`` (S13). With a ``cost`` in its options it is the guaranteed-cost LMI (G13)
    of the theory page, minimising the expected bound (G7) (the gain bound then by (G9)).
    """

    name: ClassVar[str] = "theorem1"
    lmi: ClassVar[str] = "(14)"
    title: ClassVar[str] = "Theorem 1"
    point_name: ClassVar[str] = "alpha"
    point_help: ClassVar[str] = "four positive numbers"
    point_size: ClassVar[int] = 4
    default_point: ClassVar[tuple[float, ...]] = (1.0, 1.0, 1.0, 1.0)
    options: ClassVar[frozenset[str]] = frozenset({"decay_rate", "gain_bound"})
    supports_cost: ClassVar[bool] = True

    def __init__(self, data: Theorem1Data, options: FamilyOptions) -> None:
        self.data = data
        self.options = options

    @classmethod
    def covered_delays(cls, plant: Any, unknown_rate: bool) -> tuple[float, float | None]:
        """(inf, plant.tau_rate): (14) holds for every delay of rate at most tau_rate."""
        del unknown_rate  # not an option of (14): refused before this is asked
        refuse_input_delay(plant, cls.name, "(14) has no term for u(t - h)")
        return math.inf, plant.tau_rate

    @staticmethod
    def check_point(point: Any) -> tuple[float, ...]:
        return check_alpha(point)

    @property
    def cost_lmi(self) -> str:
        """How messages name the LMI solved: (G13) with a cost, else (14)."""
        return "(G13)" if self.options.cost is not None else self.lmi

    def describe(self) -> str:
        if self.options.cost is not None:
            return "Theorem 1, guaranteed cost (G13): delay-independent, tau_max = inf"
        return "Theorem 1, LMI (14): delay-independent, tau_max = inf"

    def size(self, *, observer_decay: bool) -> SDPSize:
        if self.options.cost is not None:
            gain = self.options.gain_bound is not None
            return cost_size(
                self.data, self.options.cost, observer_decay=observer_decay, gain_bound=gain
            )
        return theorem1_size(self.data, observer_decay=float(observer_decay))

    def _extra(self) -> dict[str, Any]:
        return {"decay_rate": self.options.decay_rate, "gain_bound": self.options.gain_bound}

    def build(
        self, point: tuple[float, ...], *, bound: float, observer_decay: float, normalised: bool
    ) -> Any:
        if self.options.cost is not None:
            # the level of (G13) is not compared across alphas: no normalised form is needed
            return build_cost_problem(
                self.data,
                point,  # type: ignore[arg-type]
                self.options.cost,
                bound=bound,
                observer_decay=observer_decay,
                **self._extra(),
            )
        return build_theorem1_problem(
            self.data,
            point,  # type: ignore[arg-type]
            bound=bound,
            observer_decay=observer_decay,
            normalised=normalised,
            **self._extra(),
        )

    def check(
        self, point: tuple[float, ...], certificate: Mapping[str, NDArray]
    ) -> CertificateReport | CostReport:
        if self.options.cost is not None:
            return check_cost_certificate(
                self.data,
                point,  # type: ignore[arg-type]
                certificate,
                self.options.cost,
                **self._extra(),
            )
        return check_certificate(self.data, point, certificate, **self._extra())  # type: ignore[arg-type]

    def matrix(self, point: tuple[float, ...], certificate: Mapping[str, NDArray]) -> NDArray:
        decay = self.options.decay_rate
        if self.options.cost is not None:
            return cost_matrix(self.data, point, certificate, self.options.cost, decay_rate=decay)[
                0
            ]  # type: ignore[arg-type]
        return lmi14_matrix(self.data, point, certificate, decay_rate=decay)[0]  # type: ignore[arg-type]

    def border_rows(self) -> BorderRows:
        n, _, q, p, r = self.data.sizes
        size = 3 * n + q + (2 * r + p if self.data.has_uncertainty else 0)
        if self.options.cost is not None:
            # (G13): the row of X P1 X in place of the row of int xdot, and the cost rows
            size += self.options.cost.columns
        return BorderRows(size=size, x=slice(0, n), e=slice(n, n + q))
