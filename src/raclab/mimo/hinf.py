"""The peak over frequency of the largest singular value of a state-space system,
sup_ω σ_max(G(jω)) (its H∞ norm when G is stable, its L∞ norm otherwise), by the
level-set iteration on the Hamiltonian matrix.

For γ > σ_max(D), γ is a singular value of G(jω) exactly when jω is an eigenvalue of

    H(γ) = [[A − B R⁻¹ Dᵀ C,      −γ B R⁻¹ Bᵀ         ],
            [γ Cᵀ S⁻¹ C,         −(A − B R⁻¹ Dᵀ C)ᵀ  ]],   R = DᵀD − γ²I, S = DDᵀ − γ²I

(Boyd, Balakrishnan & Kabamba, Math. Control Signals Systems 2, 1989, whose bisection on
γ this is). Bruinsma & Steinbuch (Systems & Control Letters 14, 1990) turn it into a
quadratically convergent iteration: from a lower bound γ_lb attained at a known frequency,
take γ = (1 + 2·tol)·γ_lb; the imaginary eigenvalues of H(γ) bound the intervals where
σ_max > γ, and σ_max at their midpoints is the next, larger γ_lb. When H(γ) has none,
no frequency exceeds γ: the peak lies in [γ_lb, (1 + 2·tol)·γ_lb]. The frequency is then
polished by a bounded Brent search on σ_max, which only raises the attained value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import real_number
from .._format import PlainFields
from .._values import ValueEquality
from .stability import AXIS_TOLERANCE
from .statespace import StateSpace, as_state_space

__all__ = ["SingularValuePeak", "singular_value_peak", "RELATIVE_TOLERANCE"]

RELATIVE_TOLERANCE = 1e-10
# An eigenvalue of H counts as imaginary when its real part is below this fraction of its
# modulus (plus as much of ‖H‖): a false one only costs an iteration that finds no larger
# value, which ends the search.
_IMAGINARY = 1e-7
# the iteration converges quadratically: a dozen steps are many; this cap ends a cycle
# of rounding that keeps finding larger values by a few ulps
_MAX_ITERATIONS = 60


@dataclass(frozen=True, eq=False)
class SingularValuePeak(PlainFields, ValueEquality):
    """sup_ω σ_max(G(jω)) and where it is attained.

    Attributes
    ----------
    value : float
        σ_max(G(jω)) at ``frequency_rad_s``: the peak, attained; inf when G has a pole
        on the imaginary axis.
    frequency_rad_s : float
        Where (inf when the supremum is the limit σ_max(D) as ω → ∞; the axis pole's
        frequency for an infinite value).
    relative_tolerance : float
        No frequency exceeds ``value``·(1 + 2·relative_tolerance) (the Hamiltonian test).
    """

    value: float
    frequency_rad_s: float
    relative_tolerance: float


def singular_value_peak(system, relative_tolerance: float = RELATIVE_TOLERANCE
                        ) -> SingularValuePeak:
    """The peak of σ_max(G(jω)) over ω >= 0 (see the module docstring for the method).

    Parameters
    ----------
    system : StateSpace or anything :func:`as_state_space` accepts
        G; need not be stable (its L∞ norm) nor square.
    relative_tolerance : float, optional
        The certified relative distance to the true peak, in (0, 1e-3].

    Returns
    -------
    SingularValuePeak

    Raises
    ------
    InvalidValueError
        A tolerance outside (0, 1e-3].
    """
    system = as_state_space(system)
    tol = checked_tolerance(relative_tolerance)
    d_gain = _sigma_max(system.d)
    if system.states == 0:
        return SingularValuePeak(d_gain, 0.0, tol)
    poles = system.poles()
    scale = np.linalg.norm(system.a, 1)
    on_axis = np.abs(poles.real) <= AXIS_TOLERANCE * scale
    if on_axis.any():
        return SingularValuePeak(math.inf, float(np.min(np.abs(poles[on_axis].imag))), tol)
    # start from ω = 0, ∞ and the poles' frequencies (Bruinsma & Steinbuch's start)
    starts = np.unique(np.concatenate([[0.0], np.abs(poles), np.abs(poles.imag)]))
    gains = _sigma_max(system.frequency_response(starts))
    best = int(np.argmax(gains))
    peak, where, bracket = float(gains[best]), float(starts[best]), None
    if d_gain >= peak:
        peak, where = d_gain, math.inf
    if peak == 0.0:
        return SingularValuePeak(0.0, 0.0, tol)
    for _ in range(_MAX_ITERATIONS):
        crossings = _imaginary_eigenvalues(system, (1.0 + 2.0 * tol) * peak)
        if crossings.size < 2:
            break
        middles = 0.5 * (crossings[:-1] + crossings[1:])
        gains = _sigma_max(system.frequency_response(middles))
        best = int(np.argmax(gains))
        if gains[best] <= peak:
            break
        peak, where = float(gains[best]), float(middles[best])
        bracket = (float(crossings[best]), float(crossings[best + 1]))
    if bracket is not None:
        peak, where = _polished(system, peak, where, bracket)
    return SingularValuePeak(peak, where, tol)


def checked_tolerance(relative_tolerance) -> float:
    """The relative tolerance as a float in (0, 1e-3]."""
    return real_number("relative_tolerance", relative_tolerance, lambda v: 0.0 < v <= 1e-3,
                       "a number in (0, 1e-3]")


def _sigma_max(matrices: np.ndarray) -> np.ndarray | float:
    """The largest singular value of each matrix (0 for an empty one)."""
    if matrices.shape[-1] == 0 or matrices.shape[-2] == 0:
        return np.zeros(matrices.shape[:-2]) if matrices.ndim > 2 else 0.0
    values = np.linalg.svd(matrices, compute_uv=False)[..., 0]
    return values if matrices.ndim > 2 else float(values)


def _imaginary_eigenvalues(system: StateSpace, gamma: float) -> np.ndarray:
    """The frequencies ω >= 0, sorted, where some singular value of G(jω) equals γ."""
    a, b, c, d = system.a, system.b, system.c, system.d
    r = d.T @ d - gamma ** 2 * np.eye(system.inputs)
    s = d @ d.T - gamma ** 2 * np.eye(system.outputs)
    r_inv_bt = np.linalg.solve(r, b.T)
    top_left = a - (b @ np.linalg.solve(r, d.T)) @ c
    hamiltonian = np.block([[top_left, -gamma * b @ r_inv_bt],
                            [gamma * c.T @ np.linalg.solve(s, c), -top_left.T]])
    eigenvalues = np.linalg.eigvals(hamiltonian)
    size = np.max(np.abs(eigenvalues))
    imaginary = np.abs(eigenvalues.real) <= _IMAGINARY * (np.abs(eigenvalues) + size)
    return np.sort(eigenvalues.imag[imaginary & (eigenvalues.imag >= 0.0)])


def _polished(system, peak, where, bracket):
    """The maximum of σ_max on the last interval above the level, by bounded Brent."""
    from scipy.optimize import minimize_scalar

    low, high = bracket
    found = minimize_scalar(lambda w: -_sigma_max(system.frequency_response(w)),
                            bounds=(low, high), method="bounded",
                            options={"xatol": 1e-12 * max(high, 1e-300)})
    if -found.fun > peak:
        return float(-found.fun), float(found.x)
    return peak, where
