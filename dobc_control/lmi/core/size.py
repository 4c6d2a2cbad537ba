"""The size of an LMI problem and the memory its solve will ask for, estimated before it is built.

Clarabel solves an SDP by factorising its KKT system, of order N = (number of scalar unknowns) +
(rows of all cones), where a PSD cone of order k takes k (k + 1) / 2 rows (its upper triangle) and
a norm bound ||Z||_F <= b on an unknown of z entries takes z + 1 rows. The KKT factor of an LMI
such as (14) is close to dense, so the memory grows as N^2: a 50-state plant asks for gigabytes
and would abort the process. :func:`sdp_size` gives the estimate from block sizes alone (no PICOS
model is built), so that any LMI of the package (Theorem 1's (14), the bounded-real LMI, later
ones) can refuse a problem too large for the machine with a :class:`~dobc_control.DesignError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ...exceptions import DesignError

__all__ = ["BYTES_PER_KKT_ENTRY", "DEFAULT_MEMORY_LIMIT", "SDPSize", "sdp_size"]

#: The default memory limit of a design's solve, 4 GiB (raise it with ``memory_limit=``).
DEFAULT_MEMORY_LIMIT = 4 * 2**30

#: Bytes of the solver's peak memory per entry of N^2 (N the KKT order), measured.
#:
#: Calibration: the peak resident memory of a process solving (14) with Clarabel 0.11, minus the
#: process's memory before the PICOS model was built (``resource.getrusage``), for random dense
#: plants with one input, a constant disturbance (q = 1) and no uncertainty block: n = 12, 16,
#: 20, 24 states (N = 2252, 3926, 6064, 8666) took 37, 100, 206, 413 MB, i.e. 7.2, 6.5, 5.6,
#: 5.5 bytes per N^2. With blocks 5-7 (Dunc = I, r = p = n) the figure was 2.3-2.5 bytes
#: (Clarabel's chordal decomposition splits the larger LMI), so 6 bytes is close to the measured
#: peak for large plants without uncertainty and an over-estimate (about 2.5x) with it.
BYTES_PER_KKT_ENTRY = 6.0


@dataclass(frozen=True)
class SDPSize:
    """Size of an SDP in the solver's terms, and the memory its factorisation will take.

    Attributes
    ----------
    psd_orders : tuple of int
        Order of each PSD (LMI) constraint; the largest is the LMI's matrix.
    unknowns : int
        Number of scalar unknowns.
    other_rows : int
        Rows of the other cones (norm bounds, linear constraints).
    """

    psd_orders: tuple[int, ...]
    unknowns: int
    other_rows: int = 0

    @property
    def psd_order(self) -> int:
        """The largest PSD order."""
        return max(self.psd_orders, default=0)

    @property
    def kkt_order(self) -> int:
        """N, the order of Clarabel's KKT system."""
        psd_rows = sum(k * (k + 1) // 2 for k in self.psd_orders)
        return self.unknowns + psd_rows + self.other_rows

    @property
    def memory(self) -> float:
        """Estimated peak memory of the solve in bytes, ``BYTES_PER_KKT_ENTRY * N**2``."""
        return BYTES_PER_KKT_ENTRY * float(self.kkt_order) ** 2

    def __str__(self) -> str:
        return (
            f"PSD order {self.psd_order}, {self.unknowns} unknowns, KKT system of order "
            f"{self.kkt_order}, about {_gib(self.memory)} for the solver"
        )

    def check(self, memory_limit: float, what: str = "LMI (14)") -> None:
        """Refuse with a DesignError when the estimate exceeds `memory_limit` (bytes)."""
        if self.memory > memory_limit:
            raise DesignError(
                f"{what} is too large to solve here: {self} (estimate), above the memory limit "
                f"of {_gib(memory_limit)}; pass memory_limit= (bytes) to raise the limit"
            )


def sdp_size(
    psd_orders: Sequence[int], unknown_shapes: Sequence[tuple[int, int, bool]], other_rows: int = 0
) -> SDPSize:
    """The size of an SDP whose unknowns are norm-bounded matrices, from block sizes alone.

    Parameters
    ----------
    psd_orders : sequence of int
        The order of each PSD constraint.
    unknown_shapes : sequence of (rows, columns, symmetric)
        Each matrix unknown; each gets a Frobenius-norm bound (one cone of its entries + 1 rows),
        as the LMIs of this package do. A symmetric one has rows (rows + 1) / 2 unknowns.
    other_rows : int
        Further cone rows (e.g. 1 for each scalar sign constraint).

    Returns
    -------
    SDPSize
    """
    unknowns = 0
    bound_rows = 0
    for rows, columns, symmetric in unknown_shapes:
        unknowns += rows * (rows + 1) // 2 if symmetric else rows * columns
        bound_rows += rows * columns + 1
    return SDPSize(tuple(int(k) for k in psd_orders), unknowns, bound_rows + int(other_rows))


def _gib(value: float) -> str:
    return f"{value / 2**30:.3g} GiB"
