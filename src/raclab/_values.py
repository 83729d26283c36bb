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


_SCALARS = {bool: "bool", int: "int", float: "float", complex: "complex", str: "str",
            type(None): "NoneType"}


def by_value(value):
    """Nested mappings, sequences, dataclasses and arrays by content, exact to the bit:
    scalars by type and repr (True is not 1, -0.0 is not 0.0), arrays by their bytes,
    anything else (a function) by identity."""
    kind = type(value)
    if kind is float and value == value and value != 0.0:
        return "float", value  # == on a nonzero, non-NaN float is equality of its bits
    name = _SCALARS.get(kind)  # the common cases first, by exact type: memos run per loop
    if name is not None:
        return name, repr(value)
    if kind is tuple or kind is list:
        return (kind.__name__,) + tuple(map(by_value, value))
    if kind is dict:  # a TOML table
        return ("table",) + tuple((k, by_value(v)) for k, v in value.items())
    if kind is np.ndarray:
        return "array", value.shape, value.dtype.str, value.tobytes()
    fields = getattr(kind, "__dataclass_fields__", None)
    if fields is not None:
        return (kind,) + tuple(by_value(getattr(value, f)) for f in fields)
    if isinstance(value, np.ndarray):
        return "array", value.shape, value.dtype.str, value.tobytes()
    if isinstance(value, Mapping):
        return ("table",) + tuple((k, by_value(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return (kind.__name__,) + tuple(map(by_value, value))
    if isinstance(value, (bool, int, float, complex, str, np.generic)):
        return kind.__name__, repr(value)
    return "object", id(value)


class ValueEquality:
    """Mixin of raclab's dataclasses (declared ``eq=False``): ``==`` and ``hash`` by
    :func:`by_value` of their fields.

    A class whose fields can never change (numbers, strings, tuples of them: a signal)
    sets ``_constant_image = True`` and computes its image once; a result's arrays stay
    writable, so by default the image is taken at each comparison.
    """

    __slots__ = ()
    _constant_image = False

    def _image(self):
        if not self._constant_image:
            return by_value(self)
        image = self.__dict__.get("_value_image")
        if image is None:
            image = self.__dict__["_value_image"] = by_value(self)
        return image

    def __eq__(self, other):
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self is other or self._image() == other._image()

    def __hash__(self):
        if not self._constant_image:
            return hash(by_value(self))
        cached = self.__dict__.get("_value_hash")
        if cached is None:
            cached = self.__dict__["_value_hash"] = hash(self._image())
        return cached
