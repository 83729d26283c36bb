"""Number formatting shared by tables, CSV and JSON: one convention per format.

========  ==================  ===========================  ==========================
format    a number            missing (NaN, or None)       ±inf
========  ==================  ===========================  ==========================
text      six decimals        ``N/A``                      ``infinity``/``-infinity``
CSV       six decimals        ``N/A``                      ``infinity``/``-infinity``
JSON      the number          ``null``                     ``"infinity"``/``"-infinity"``
prose     six significant     ``N/A`` (None: a word given) ``infinity``/``-infinity``
========  ==================  ===========================  ==========================

Text and CSV follow the spec listing (its ``format_number``); strict JSON has no number for
infinity, so it is the same word as a string. Prose is everything read rather than parsed:
HTML cells, figure labels and annotations, the verdict's and the designs' sentences
(:func:`format_value`). A time that never came (a run that never
diverged, a frozen loop never unstable) is missing.
"""

from __future__ import annotations

import math
import numbers

import numpy as np


def fixed6(value: float) -> str:
    """Six decimals; NaN as ``N/A`` and ±inf as ``infinity``/``-infinity`` (the spec listing)."""
    if math.isnan(value):
        return "N/A"
    if math.isinf(value):
        return "infinity" if value > 0 else "-infinity"
    return f"{value:.6f}"


def cell(value) -> str:
    """A text or CSV cell: numbers as :func:`fixed6`, None as ``N/A``, booleans as
    ``true``/``false``, anything else as its text."""
    if value is None:
        return "N/A"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)) or hasattr(value, "__float__"):
        try:
            return fixed6(float(value))
        except (TypeError, ValueError):
            pass
    return str(value)


def jsonable(value):
    """Strict-JSON form of nested dicts/lists: NaN → null, ±inf → "infinity"/"-infinity"."""
    if isinstance(value, dict):
        return {key: jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else fixed6(value)
    return value


def format_value(value, *, digits: int = 6, missing: str = "—") -> str:
    """A cell's text: numbers to ``digits`` significant digits, lists joined, None as
    ``missing``."""
    if value is None:
        return missing
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        value = float(value)
        if math.isnan(value):
            return "N/A"
        if math.isinf(value):
            return "infinity" if value > 0 else "-infinity"
        return f"{value:.{digits}g}"
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v, digits=digits, missing=missing)
                               for v in value) + "]"
    return str(value)


def plain(value):
    """``value`` as plain Python values for JSON and tables: arrays and sequences as lists,
    numpy scalars as Python numbers, a complex number as its [real, imaginary] pair, and
    anything with a ``to_dict()`` (a result, a transfer function) by it."""
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "biuf":
            return value.tolist()  # real arrays at once: the same as item by item
        return [plain(item) for item in value] if value.ndim else plain(value.item())
    if isinstance(value, (list, tuple)):
        return [plain(item) for item in value]
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, complex):
        return [value.real, value.imag]
    return value


def plain_fields(result) -> dict:
    """A dataclass result's fields as :func:`plain` values."""
    return {name: plain(getattr(result, name)) for name in result.__dataclass_fields__}


class PlainFields:
    """Mixin of a result dataclass: ``to_dict()`` is :func:`plain_fields` of it."""

    __slots__ = ()

    def to_dict(self) -> dict:
        """Every field as plain values (lists for arrays, [re, im] for complex numbers)."""
        return plain_fields(self)
