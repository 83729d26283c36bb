"""Closed-loop stability of the MIMO loop u = −K y, y = P u from the eigenvalues of its
A matrix."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._format import PlainFields
from .._values import ValueEquality
from ._interconnect import loop_transfer, plant_and_controller, sensitivity

__all__ = ["ClosedLoopStability", "closed_loop_stable"]

# Eigenvalues carry a rounding of about eps·‖A‖ times their condition number (more for a
# repeated one): a real part within this fraction of ‖A‖ is taken as on the axis.
AXIS_TOLERANCE = 1e-10


@dataclass(frozen=True, eq=False)
class ClosedLoopStability(PlainFields, ValueEquality):
    """The poles of the closed loop and how many are unstable.

    Attributes
    ----------
    poles : numpy.ndarray
        The eigenvalues of the closed-loop A matrix (state (x_P, x_K)), complex.
    unstable_poles : int
        Poles in the open right half-plane.
    axis_poles : int
        Poles on the imaginary axis: real part within ``AXIS_TOLERANCE``·‖A‖ of 0.
    stable : bool
        Every pole in the open left half-plane.
    """

    poles: np.ndarray
    unstable_poles: int
    axis_poles: int
    stable: bool


def closed_loop_stable(P, K) -> ClosedLoopStability:
    """Stability of the loop u = −K y around y = P u.

    With E = (I + D_K·D_P)^{-1}, the closed-loop A matrix is that of the sensitivity
    (I + K·P)^{-1}: A_L − B_L E C_L for the realization (A_L, B_L, C_L, D_L) of K·P.

    Parameters
    ----------
    P : StateSpace or anything :func:`as_state_space` accepts
        The plant, p outputs × m inputs.
    K : StateSpace or anything :func:`as_state_space` accepts
        The controller, m × p (a matrix for a static gain).

    Returns
    -------
    ClosedLoopStability

    Raises
    ------
    InvalidValueError
        Sizes that do not close a loop, or an ill-posed loop (I + D_K·D_P singular).
    """
    plant, controller = plant_and_controller(P, K)
    return stability_of(sensitivity(loop_transfer(plant, controller, "input")).a)


def stability_of(a: np.ndarray) -> ClosedLoopStability:
    """The pole counts of a closed-loop A matrix."""
    poles = np.linalg.eigvals(a).astype(complex)
    scale = np.linalg.norm(a, 1) if a.size else 0.0
    on_axis = np.abs(poles.real) <= AXIS_TOLERANCE * scale
    unstable = int(np.sum((poles.real > 0.0) & ~on_axis))
    axis = int(np.sum(on_axis))
    return ClosedLoopStability(poles, unstable, axis, unstable == 0 and axis == 0)
