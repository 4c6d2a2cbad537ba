"""Checks of user input shared by the modules; each error names the argument and the expectation."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "as_matrix",
    "as_vector",
    "finite_number",
    "nonnegative_number",
    "positive_int",
    "positive_number",
]


def as_matrix(value: ArrayLike, name: str, shape: tuple[int | None, int | None]) -> NDArray:
    """Return `value` as a finite 2-D float array of the expected shape.

    Parameters
    ----------
    value : array_like
        The data. A 1-D array is accepted only where one of the expected dimensions is 1.
    name : str
        The argument's name, used in error messages.
    shape : tuple of (int or None)
        Expected (rows, columns); ``None`` accepts any size.

    Raises
    ------
    ValueError
        If the data is not numeric, not finite, or not of the expected shape.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric matrix; got {value!r}") from exc
    rows, cols = shape
    if array.ndim == 0 and rows in (None, 1) and cols in (None, 1):
        array = array.reshape(1, 1)
    elif array.ndim == 1:
        if cols == 1 and rows in (None, array.size):
            array = array.reshape(-1, 1)
        elif rows in (None, 1) and cols in (None, array.size):
            array = array.reshape(1, -1)
    if array.ndim != 2:
        raise ValueError(f"{name} must be a 2-D matrix; got an array of shape {array.shape}")
    expected = tuple("any" if s is None else s for s in shape)
    if (rows is not None and array.shape[0] != rows) or (
        cols is not None and array.shape[1] != cols
    ):
        raise ValueError(
            f"{name} must have shape ({expected[0]}, {expected[1]}); got {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must have finite entries only")
    return array


def as_vector(value: ArrayLike, name: str, size: int) -> NDArray:
    """Return `value` as a finite 1-D float array of `size` entries (a column or row is accepted).

    Raises
    ------
    ValueError
        If the data is not numeric, not finite, or not of `size` entries.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a vector of {size} numbers; got {value!r}") from exc
    if array.ndim == 2 and 1 in array.shape:
        array = array.ravel()
    if array.ndim == 0 and size == 1:
        array = array.reshape(1)
    if array.shape != (size,):
        raise ValueError(f"{name} must be a vector of {size} numbers; got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must have finite entries only")
    return array


def finite_number(value: Any, name: str) -> float:
    try:
        result = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number; got {value!r}") from exc
    if not np.isfinite(result):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return result


def positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be a positive integer; got {value!r}")
    return int(value)


def positive_number(value: Any, name: str) -> float:
    """`value` as a finite float > 0."""
    number = finite_number(value, name)
    if number <= 0:
        raise ValueError(f"{name} must be positive; got {value!r}")
    return number


def nonnegative_number(value: Any, name: str) -> float:
    """`value` as a finite float >= 0."""
    number = finite_number(value, name)
    if number < 0:
        raise ValueError(f"{name} must be >= 0; got {value!r}")
    return number
