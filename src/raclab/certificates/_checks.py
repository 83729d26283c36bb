"""Argument checks of the certificates (messages name the argument)."""

from __future__ import annotations

import numpy as np

from .._validate import integer, numeric_array, real_number
from ..errors import invalid_type, invalid_value
from ..loops import AdaptiveLoop, MultiInputLoop
from ..simulate import SimResult


def matrix_stack(name: str, value) -> np.ndarray:
    """Square matrices of one size as an (m, n, n) array (one n×n matrix: m = 1)."""
    array = numeric_array(name, value)
    if array.ndim == 2:
        array = array[None]
    if array.ndim != 3 or array.shape[0] == 0 or array.shape[1] != array.shape[2] or array.shape[1] == 0:
        raise invalid_value(name, "square matrices of one size: an (m, n, n) array or a list of "
                            "n×n matrices", f"shape {array.shape}")
    return array


def symmetric_positive_definite(name: str, value, n: int) -> np.ndarray:
    """An n×n symmetric positive definite matrix (symmetrized: rounding only is allowed)."""
    matrix = numeric_array(name, value)
    if matrix.ndim == 0 and n == 1:
        matrix = matrix.reshape(1, 1)
    if matrix.shape != (n, n):
        raise invalid_value(name, f"a symmetric positive definite {n}x{n} matrix", f"shape {matrix.shape}")
    if np.max(np.abs(matrix - matrix.T)) > 1e-12 * max(float(np.max(np.abs(matrix))), 1e-300):
        raise invalid_value(name, "a symmetric matrix", matrix.tolist())
    matrix = 0.5 * (matrix + matrix.T)
    smallest = float(np.linalg.eigvalsh(matrix)[0])
    if not smallest > 0:
        raise invalid_value(name, "a positive definite matrix", f"smallest eigenvalue {smallest:.6g}")
    return matrix


def parameter_box(lower, upper, p: int) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of a box of p parameters, each given once or per parameter."""
    try:
        lo = np.array(np.broadcast_to(np.asarray(lower, dtype=float), (p,)))
        hi = np.array(np.broadcast_to(np.asarray(upper, dtype=float), (p,)))
    except (TypeError, ValueError):
        raise invalid_value("lower/upper", f"one bound or {p} bounds each", (lower, upper)) from None
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise invalid_value("lower/upper", "lower <= upper for every parameter", (lower, upper))
    return lo, hi


def positive_number(name: str, value) -> float:
    number = nonnegative_number(name, value)
    if number <= 0:
        raise invalid_value(name, "a finite number > 0", value)
    return number


def nonnegative_number(name: str, value) -> float:
    return real_number(name, value, lambda v: v >= 0, "a finite number >= 0")


def require_result(result, index) -> None:
    """``result`` is a SimResult and ``index`` one of its scenarios."""
    if not isinstance(result, SimResult):
        raise invalid_type("result", "a SimResult from raclab.simulate", result)
    expected = f"a scenario index in [0, {len(result)})"
    if integer("index", index, 0, expected) >= len(result):
        raise invalid_value("index", expected, index)


def require_loop(loop, multi_input: bool = False) -> None:
    """``loop`` is an AdaptiveLoop (or, where ``multi_input``, also a MultiInputLoop)."""
    kinds = (AdaptiveLoop, MultiInputLoop) if multi_input else AdaptiveLoop
    if not isinstance(loop, kinds):
        raise invalid_type("loop", "a raclab AdaptiveLoop" + (" or MultiInputLoop" if multi_input
                                                              else ""), loop)
