"""Argument checks shared by raclab's entry points (messages name the argument).

Scalars: :func:`real_number` and :func:`integer` take any real or integral number (Python's,
numpy's scalars) and refuse a bool; a wrong type raises InvalidTypeError, a wrong value
InvalidValueError, each naming the field, what was expected and what was received.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import invalid_type, invalid_value


def real_number(name: str, value, condition=None, expected: str = "a finite number", *,
                finite: bool = True) -> float:
    """``value`` as a float: a real number (not a bool), finite unless ``finite`` is False,
    for which ``condition`` (a predicate on the float, if given) holds."""
    kind = type(value)
    if kind is not float and kind is not int and (  # the common cases skip the ABC check
            isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real)):
        raise invalid_type(name, expected, value)
    number = float(value)
    if math.isnan(number) or (finite and math.isinf(number)) or (
            condition is not None and not condition(number)):
        raise invalid_value(name, expected, value)
    return number


def integer(name: str, value, minimum: int | None = None, expected: str = "an integer") -> int:
    """``value`` as an int: an integral number (not a bool), at least ``minimum`` if given."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise invalid_type(name, expected, value)
    if minimum is not None and value < minimum:
        raise invalid_value(name, expected, value)
    return int(value)


def numeric_array(name: str, value) -> np.ndarray:
    """``value`` as a float array, refusing non-numbers and non-finite entries."""
    if isinstance(value, (str, bytes)):
        raise invalid_type(name, "a real number or an array of them", value)
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        raise invalid_type(name, "a real number or an array of them", value) from None
    if array.dtype.kind not in "iuf":
        raise invalid_type(name, "a real number or an array of them", value)
    array = array.astype(float)
    require(name, np.isfinite(array), "finite values", array)
    return array


def broadcast_columns(given: dict, names) -> tuple[dict, tuple]:
    """Broadcast the arrays of ``given`` together; the ``names`` as flat float64 columns.

    The columns are fresh writable copies: a read-only view would make numba compile
    another signature.
    """
    try:
        shape = np.broadcast_shapes(*(value.shape for value in given.values()))
    except ValueError:
        shapes = {name: value.shape for name, value in given.items() if value.ndim}
        raise invalid_value("shapes", "arguments whose array shapes broadcast together",
                            shapes) from None
    columns = {name: np.array(np.broadcast_to(given[name], shape).ravel(), dtype=np.float64)
               for name in names}
    if next(iter(columns.values())).size == 0:
        raise invalid_value("shapes", "at least one scenario", f"broadcast shape {shape}")
    return columns, shape


def require(name: str, condition, expected: str, values) -> None:
    """Raise for ``name``, showing the entry of ``values`` where ``condition`` first fails."""
    condition = np.asarray(condition)
    if condition.all():
        return
    first = np.unravel_index(np.argmin(condition), condition.shape) if condition.ndim else ()
    raise invalid_value(name, expected, np.asarray(values)[first].tolist())
