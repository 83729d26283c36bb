"""``to_dict()`` of the MIMO results: every field as plain Python values for JSON and tables
(arrays as lists, a complex number as its [real, imaginary] pair, a transfer function as its
coefficients, nested results as their own ``to_dict()``)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from ..lti import TransferFunction


def plain(value):
    """``value`` with arrays, numpy scalars, complex numbers, transfer functions and
    results made plain."""
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, TransferFunction):
        return {"num": value.num.tolist(), "den": value.den.tolist()}
    if isinstance(value, np.ndarray):
        return [plain(item) for item in value] if value.ndim else plain(value.item())
    if isinstance(value, (list, tuple)):
        return [plain(item) for item in value]
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, complex):
        return [value.real, value.imag]
    return value


class PlainFields:
    """Mixin of a result dataclass: ``to_dict()`` over its fields."""

    __slots__ = ()

    def to_dict(self) -> dict:
        """Every field as plain values (lists for arrays, [re, im] for complex numbers)."""
        return {f.name: plain(getattr(self, f.name)) for f in fields(self)}
