r"""The H-infinity performance channel of the composite DOBC: where w enters and what z measures.

The composite design (theory page, "Composite DOBC + H-infinity") adds to plant (1) and
exosystem (6) an unmodelled square-integrable input w and a performance output z:

.. math::

    \dot x = \dots + B(u + d) + B_w w, \qquad \dot\xi = W\xi + B_\xi w,
    \qquad z = C_z x + D_z (u + d).

:class:`HinfPerformance` holds ``Bw, Cz, Dz, Bxi`` and checks them against the plant and the
exosystem (:meth:`HinfPerformance.for_models`). ``Dz`` weighs u + d, the part of the control that
does not cancel the disturbance: it is u itself whenever the exosystem is at rest (Bxi = 0 and
zero initial state), and it stays square-integrable when w excites a neutrally stable exosystem,
whose cancelled part of u never decays (theory page, (H2)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_matrix
from .exceptions import warn_user
from .systems import ExosystemDisturbance, UncertainDelaySystem

__all__ = ["HinfPerformance", "InactiveChannelWarning"]


class InactiveChannelWarning(UserWarning):
    """A performance channel whose w enters nowhere or whose z measures nothing.

    Its gamma would bound nothing: ``Bw = Bxi = 0`` or ``Cz = Dz = 0``.

    See Also
    --------
    HinfPerformance : the channel.

    Examples
    --------
    >>> import warnings
    >>> import numpy as np
    >>> import dobc_control as dc
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     channel = dc.HinfPerformance(Bw=np.zeros((3, 1)), Cz=np.eye(3)[:1])
    >>> [w.category.__name__ for w in caught]
    ['InactiveChannelWarning']
    """


def _two_dimensional(value: ArrayLike, name: str, shape: str, reshape: str) -> NDArray:
    """`value` as a 2-D matrix; a 1-D array is refused (a column or a row? the name says)."""
    if np.ndim(value) == 1:
        raise ValueError(
            f"{name} must be a 2-D matrix of shape {shape}; got a 1-D array of shape "
            f"{np.shape(value)} (write np.reshape({name}, {reshape}) for one {name[-1]})"
        )
    return as_matrix(value, name, (None, None))


@dataclass(frozen=True, init=False)
class HinfPerformance:
    """The channel w -> z of the composite DOBC + H-infinity design.

    Parameters
    ----------
    Bw : array_like, shape (n, nw)
        How w enters the plant's state equation.
    Cz : array_like, shape (nz, n)
        The state's part of the performance output z.
    Dz : array_like, shape (nz, m), optional
        The weight on u + d in z (zero by default).
    Bxi : array_like, shape (q, nw), optional
        How w enters the exosystem (zero by default: w does not excite the modelled part).

    See Also
    --------
    dobc_design : ``performance=`` and ``gamma=`` give the composite design.
    simulate : ``w=`` drives the loop through this channel.

    Examples
    --------
    >>> import numpy as np
    >>> import dobc_control as dc
    >>> perf = dc.HinfPerformance(Bw=np.eye(3)[:, :2], Cz=np.eye(3))
    >>> perf.nw, perf.nz
    (2, 3)
    """

    Bw: NDArray
    Cz: NDArray
    Dz: NDArray | None
    Bxi: NDArray | None

    def __init__(
        self,
        Bw: ArrayLike,
        Cz: ArrayLike,
        Dz: ArrayLike | None = None,
        Bxi: ArrayLike | None = None,
    ) -> None:
        Bw = _two_dimensional(Bw, "Bw", "(n, nw), one column per input w", "(-1, 1)")
        Cz = _two_dimensional(Cz, "Cz", "(nz, n), one row per output z", "(1, -1)")
        if Bw.shape[1] == 0:
            raise ValueError(f"Bw must have at least one column (an input w); got {Bw.shape}")
        if Cz.shape[0] == 0:
            raise ValueError(f"Cz must have at least one row (an output z); got {Cz.shape}")
        if Cz.shape[1] != Bw.shape[0]:
            raise ValueError(
                f"Bw has {Bw.shape[0]} rows and Cz {Cz.shape[1]} columns: both must be the "
                f"plant's number of states (Bw {Bw.shape}, Cz {Cz.shape})"
            )
        if Dz is not None:
            Dz = as_matrix(Dz, "Dz", (Cz.shape[0], None))
        if Bxi is not None:
            Bxi = as_matrix(Bxi, "Bxi", (None, Bw.shape[1]))
        object.__setattr__(self, "Bw", Bw)
        object.__setattr__(self, "Cz", Cz)
        object.__setattr__(self, "Dz", Dz)
        object.__setattr__(self, "Bxi", Bxi)
        self._note_inactive()

    def _note_inactive(self) -> None:
        """Warn when w reaches nothing or z measures nothing: gamma would bound a zero map."""
        silent_z = not np.any(self.Cz) and (self.Dz is None or not np.any(self.Dz))
        if self.is_inactive or silent_z:
            which = (
                "w reaches neither the plant nor the exosystem (Bw = 0 and Bxi = 0)"
                if self.is_inactive
                else "z measures nothing (Cz = 0 and Dz = 0)"
            )
            warn_user(
                f"the performance channel is inactive: {which}, so the map w -> z is zero and a "
                "certified gamma bounds nothing",
                InactiveChannelWarning,
            )

    @property
    def nw(self) -> int:
        """Number of inputs w."""
        return self.Bw.shape[1]

    @property
    def nz(self) -> int:
        """Number of performance outputs z."""
        return self.Cz.shape[0]

    def for_models(self, plant: UncertainDelaySystem, exo: ExosystemDisturbance) -> HinfPerformance:
        """The channel checked against `plant` and `exo`, with Dz and Bxi filled in (zeros).

        Raises
        ------
        ValueError
            If Bw, Cz, Dz or Bxi do not match the plant's n states and m inputs and the
            exosystem's q states; the message names the matrix.
        """
        n, m = plant.B.shape
        q = exo.W.shape[0]
        if self.Bw.shape[0] != n:
            raise ValueError(f"Bw must have {n} rows (the plant's states); got {self.Bw.shape}")
        if self.Cz.shape[1] != n:
            raise ValueError(f"Cz must have {n} columns (the plant's states); got {self.Cz.shape}")
        Dz = np.zeros((self.nz, m)) if self.Dz is None else self.Dz
        if Dz.shape != (self.nz, m):
            raise ValueError(
                f"Dz must have shape ({self.nz}, {m}) (rows of Cz, the plant's inputs); "
                f"got {Dz.shape}"
            )
        Bxi = np.zeros((q, self.nw)) if self.Bxi is None else self.Bxi
        if Bxi.shape != (q, self.nw):
            raise ValueError(
                f"Bxi must have shape ({q}, {self.nw}) (the exosystem's states, columns of Bw); "
                f"got {Bxi.shape}"
            )
        checked = object.__new__(HinfPerformance)  # checked and noted already: no warning twice
        for name, value in (("Bw", self.Bw), ("Cz", self.Cz), ("Dz", Dz), ("Bxi", Bxi)):
            object.__setattr__(checked, name, value)
        return checked

    @property
    def is_inactive(self) -> bool:
        """True when w reaches neither the plant nor the exosystem (Bw = 0 and Bxi = 0)."""
        return not np.any(self.Bw) and (self.Bxi is None or not np.any(self.Bxi))

    def __repr__(self) -> str:
        return f"<HinfPerformance nw={self.nw} nz={self.nz}>"
