"""The argument checks of the loop parts: matrices of the right shape, positive numbers, Hurwitz."""

from __future__ import annotations

import warnings

import numpy as np

from .._validate import real_number
from ..errors import RedundantParametersWarning, invalid_type, invalid_value

# the regressor terms linear in x: their Θ̂ entries multiply what the state feedback's K̂ does
_LINEAR_TERMS = ("state", "linear")


def matrix(name: str, value, shape: tuple[int | None, int | None]) -> np.ndarray:
    if isinstance(value, str):
        raise invalid_type(name, "a numeric matrix", value)
    try:
        array = np.atleast_2d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise invalid_type(name, "a numeric matrix", value) from None
    rows, cols = shape
    if array.ndim != 2 or (rows is not None and array.shape[0] != rows) or (
            cols is not None and array.shape[1] != cols):
        want = f"{rows if rows is not None else 'n'}x{cols if cols is not None else 'n'}"
        raise invalid_value(name, f"a {want} matrix", f"shape {array.shape}")
    if not np.isfinite(array).all():
        raise invalid_value(name, "finite entries", value)
    array.setflags(write=False)
    return array


def square(name: str, value) -> np.ndarray:
    array = matrix(name, value, (None, None))
    if array.shape[0] != array.shape[1]:
        raise invalid_value(name, "a square matrix", f"shape {array.shape}")
    return array


def column(name: str, value, rows: int) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1, 1) if not isinstance(value, str) else value
    return matrix(name, array, (rows, 1))


def positive(name: str, value) -> float:
    return real_number(name, value, lambda v: v > 0, "a finite number > 0")


def lyapunov_p(A_m: np.ndarray, Q) -> np.ndarray:
    """P with A_mᵀP + PA_m = −Q (the identity when Q is None): the P of ε = eᵀPB."""
    from scipy.linalg import solve_continuous_lyapunov  # here: scipy.linalg loads late

    Q = np.eye(A_m.shape[0]) if Q is None else np.asarray(Q)
    return solve_continuous_lyapunov(A_m.T, -Q)


def hurwitz(name: str, A: np.ndarray) -> None:
    worst = float(np.max(np.linalg.eigvals(A).real)) if A.size else -1.0
    if worst >= 0:
        raise invalid_value(name, "a Hurwitz matrix (every eigenvalue with negative real part)",
                            f"an eigenvalue with real part {worst:g}")


def warn_redundant(regressor) -> None:
    """One line when the state-feedback controller's regressor has a term linear in x: its
    Θ̂ entries and K̂ then multiply the same signal, adapt together and act only through
    their sum K̂ + Θ̂ᵀ∂φ/∂x (a parametric plant's A_i become such a 'linear' term)."""
    linear = [term for term in regressor.terms if term in _LINEAR_TERMS]
    if linear:
        warnings.warn(RedundantParametersWarning(
            f"controller.regressor: the {' and '.join(repr(t) for t in linear)} "
            f"{'term is' if len(linear) == 1 else 'terms are'} linear in x, as the state "
            "feedback K̂x is: their Θ̂ entries and K̂ multiply the same signal, "
            "adapt together and act only through their sum (set regressor = [] under "
            "[controller] for K̂ alone)"), stacklevel=4)
