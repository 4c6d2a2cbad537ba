"""Reading a certificate for a numpy check: the unknowns' values, checked before any arithmetic.

Every family's check reads its certificate here, so that a missing key, a wrong shape, a
non-finite entry or an asymmetric matrix is refused with the key named, the same way for
every LMI. Never imports PICOS.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["read_certificate"]


def read_certificate(
    certificate: Mapping[str, ArrayLike],
    expected: Mapping[str, tuple[int, int]],
    *,
    symmetric: Iterable[str] = (),
) -> dict[str, NDArray]:
    """The matrices of `certificate`, as float arrays of the `expected` shapes.

    Parameters
    ----------
    certificate : mapping
        The unknowns' values (extra keys are ignored).
    expected : mapping of str to (rows, columns)
        The keys a family's check reads, with their shapes.
    symmetric : iterable of str
        Keys whose matrices must be symmetric (to round-off).

    Raises
    ------
    ValueError
        Not a mapping, a key missing, a value not a numeric matrix of its shape, a non-finite
        entry, or an asymmetric matrix; the message names the key.
    """
    if not isinstance(certificate, Mapping):
        raise ValueError(
            f"certificate must be a mapping with keys {', '.join(expected)}; "
            f"got {type(certificate).__name__}"
        )
    missing = [key for key in expected if key not in certificate]
    if missing:
        raise ValueError(f"certificate is missing {', '.join(missing)}")
    values = {}
    for key, shape in expected.items():
        try:
            value = np.array(certificate[key], dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"certificate[{key!r}] must be a numeric matrix") from exc
        if value.shape != tuple(shape):
            raise ValueError(f"certificate[{key!r}] must have shape {shape}; got {value.shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"certificate[{key!r}] must be finite")
        values[key] = value
    for key in symmetric:
        asym = np.abs(values[key] - values[key].T).max(initial=0.0)
        if asym > 1e-8 * max(1.0, np.abs(values[key]).max(initial=0.0)):
            raise ValueError(f"certificate[{key!r}] must be symmetric (asymmetry {asym:.3g})")
    return values
