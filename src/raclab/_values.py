"""A hashable image of a value by its content: what memos over equal but distinct objects
(the loops of a sweep, the tables of its scenarios) key on."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def by_value(value):
    """Nested mappings, sequences, dataclasses and arrays by content, exact to the bit:
    scalars by type and repr (True is not 1, -0.0 is not 0.0), arrays by their bytes,
    anything else (a function) by identity."""
    if isinstance(value, np.ndarray):
        return "array", value.shape, value.dtype.str, value.tobytes()
    if isinstance(value, Mapping):
        return ("table",) + tuple((k, by_value(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return (type(value).__name__,) + tuple(by_value(v) for v in value)
    if hasattr(value, "__dataclass_fields__"):
        return (type(value),) + tuple(by_value(getattr(value, f))
                                      for f in value.__dataclass_fields__)
    if isinstance(value, (bool, int, float, complex, str, type(None), np.generic)):
        return type(value).__name__, repr(value)
    return "object", id(value)
