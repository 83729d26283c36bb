"""Values by their content: a hashable image of any value (what memos over equal but
distinct objects key on: the loops of a sweep, the tables of its scenarios), and the one
equality of raclab's settings and results.

Every raclab dataclass compares and hashes by value, exact to the bit: arrays by content
(NaN equal to NaN at the same place, -0.0 not equal to 0.0), floats likewise, other fields
as :func:`by_value` says. The ``==`` dataclasses generate instead compares arrays element
by element (an error for more than one element) and finds NaN unequal to itself, so that
``loop_margins(L) == loop_margins(L)`` would be False.
"""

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


class ValueEquality:
    """Mixin of raclab's dataclasses (declared ``eq=False``): ``==`` and ``hash`` by
    :func:`by_value` of their fields (not cached: a result's arrays stay writable)."""

    __slots__ = ()

    def __eq__(self, other):
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self is other or by_value(self) == by_value(other)

    def __hash__(self):
        return hash(by_value(self))
