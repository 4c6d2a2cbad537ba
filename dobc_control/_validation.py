"""Checks of user input shared by the modules; each error names the argument and the expectation.

Error policy, the same in every module of the package (``dde/`` keeps its own checks, being
independent of control):

* A value of the right kind but wrong (not finite, out of range, of the wrong shape, a matrix that
  cannot be read as real numbers, a string where a number is expected) raises :class:`ValueError`.
* An argument that must be one of the package's models (a plant, an exosystem, a design) and is
  an object of another type raises :class:`~dobc_control.exceptions.ModelTypeError`. It is a
  :class:`TypeError`, and for compatibility with code written against earlier versions (which
  raised ``ValueError`` there) also a :class:`ValueError`.

Every check takes the value first; ``name``, the argument's name used in the message, comes
next (after the expected class in :func:`require_model`), then what is expected.
"""

from __future__ import annotations

import numbers
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .exceptions import ModelTypeError

__all__ = [
    "as_matrix",
    "as_square_matrix",
    "as_vector",
    "finite_number",
    "integer_at_least",
    "nonnegative_number",
    "positive_int",
    "positive_number",
    "require_model",
]

Model = TypeVar("Model")


def require_model(value: Any, cls: type[Model], name: str) -> Model:
    """Return `value` if it is an instance of `cls`, else raise :class:`ModelTypeError`.

    Parameters
    ----------
    value : object
        The argument.
    cls : type
        The expected class (its subclasses are accepted).
    name : str
        The argument's name, used in the message.

    Raises
    ------
    ModelTypeError
        A ``TypeError`` (and ``ValueError``) naming the argument, the expected class and the
        type it got.

    Examples
    --------
    >>> from dobc_control import UncertainDelaySystem
    >>> require_model("fighter", UncertainDelaySystem, "plant")
    Traceback (most recent call last):
    ...
    dobc_control.exceptions.ModelTypeError: plant must be an UncertainDelaySystem; got str
    """
    if not isinstance(value, cls):
        article = "an" if cls.__name__[:1].upper() in "AEIOU" else "a"
        raise ModelTypeError(f"{name} must be {article} {cls.__name__}; got {type(value).__name__}")
    return value


def _real_array(value: ArrayLike, name: str, expected: str) -> NDArray:
    """`value` as a float array; non-numeric, complex and ragged data are refused.

    Refused rather than converted: ``np.array(value, dtype=float)`` would read the strings
    "1" and "2" as numbers and silently drop the imaginary part of a complex array.
    """
    try:
        array = np.asarray(value)
        if array.dtype.kind == "O":
            if any(item is None for item in array.flat):  # astype would make None a nan
                raise TypeError("None is not a number")
            array = array.astype(float)
    except (TypeError, ValueError) as exc:  # ragged nested lists, objects that are no numbers
        raise ValueError(f"{name} must be {expected}; got {value!r}") from exc
    if array.dtype.kind == "c":
        raise ValueError(f"{name} must have real entries; got a complex array")
    if array.dtype.kind not in "biuf":
        raise ValueError(f"{name} must be {expected}; got {value!r}")
    return array.astype(float)


def _finite(array: NDArray, name: str) -> NDArray:
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must have finite entries only (no nan or inf)")
    return array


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
        If the data is not real and numeric, not finite, or not of the expected shape.
    """
    array = _real_array(value, name, "a numeric matrix")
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
    return _finite(array, name)


def as_square_matrix(value: ArrayLike, name: str) -> NDArray:
    """Return `value` as a finite, real, non-empty square float matrix (a scalar is 1 x 1).

    Raises
    ------
    ValueError
        If the data is not real and numeric, not finite, empty or not square.
    """
    array = _real_array(value, name, "a numeric square matrix")
    if array.ndim == 0:
        array = array.reshape(1, 1)
    if array.ndim != 2 or array.shape[0] != array.shape[1] or array.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty square matrix; got shape {array.shape}")
    return _finite(array, name)


def as_vector(value: ArrayLike, name: str, size: int) -> NDArray:
    """Return `value` as a finite 1-D float array of `size` entries (a column or row is accepted).

    Raises
    ------
    ValueError
        If the data is not real and numeric, not finite, or not of `size` entries.
    """
    array = _real_array(value, name, f"a vector of {size} numbers")
    if array.ndim == 2 and 1 in array.shape:
        array = array.ravel()
    if array.ndim == 0 and size == 1:
        array = array.reshape(1)
    if array.shape != (size,):
        raise ValueError(f"{name} must be a vector of {size} numbers; got shape {array.shape}")
    return _finite(array, name)


def checked_flag(value: Any, name: str) -> bool:
    """`value` as a bool: True or False (or numpy's), never a truthy string or number."""
    if not isinstance(value, bool | np.bool_):
        raise TypeError(f"{name} must be True or False; got {value!r}")
    return bool(value)


def finite_number(value: Any, name: str) -> float:
    """`value` as a finite float: a real number or a 0-d real array (no string, no bool)."""
    is_scalar_array = isinstance(value, np.ndarray) and value.ndim == 0
    if isinstance(value, bool | np.bool_) or not (
        isinstance(value, numbers.Real) or (is_scalar_array and value.dtype.kind in "iuf")
    ):
        raise ValueError(f"{name} must be a number; got {value!r}")
    result = float(value)
    if not np.isfinite(result):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return result


def integer_at_least(value: Any, name: str, minimum: int) -> int:
    """`value` as an int >= `minimum` (an integer type: no float, no bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        expected = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise ValueError(f"{name} must be {expected}; got {value!r}")
    return int(value)


def positive_int(value: Any, name: str) -> int:
    """`value` as an int >= 1."""
    return integer_at_least(value, name, 1)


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
