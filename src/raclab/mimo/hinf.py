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
polished by a golden-section search on σ_max, which only raises the attained value. Many
systems (:func:`singular_value_peaks`) iterate together, in stacked arrays.

H(γ) inverts R and S, singular at γ = σ_max(D): just above it the imaginary eigenvalues
are lost to rounding (a closed loop whose peak at 6.8 rad/s is 0.2 % above σ_max(D) was
reported at σ_max(D), the start from ω = ∞, test_mimo_joint.py). So a start within 1 %
of σ_max(D) also reads a log grid across the poles (what makes γ_lb exceed σ_max(D)
wherever the peak does by more than the grid misses), and no level tested is below
σ_max(D)·(1 + 1e-6): where the iteration stops at that floor, the peak's stated
``relative_tolerance`` is widened to cover it (at most 5e-7 relative above the value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import real_number
from .._format import PlainFields
from .._values import ValueEquality
from .stability import AXIS_TOLERANCE
from ._mu import golden_maximum
from .statespace import StateSpaceStack, as_state_space, run_maxima

__all__ = ["SingularValuePeak", "singular_value_peak", "singular_value_peaks",
           "RELATIVE_TOLERANCE"]

RELATIVE_TOLERANCE = 1e-10
# An eigenvalue of H counts as imaginary when its real part is below this fraction of its
# modulus (plus as much of ‖H‖): a false one only costs an iteration that finds no larger
# value, which ends the search.
_IMAGINARY = 1e-7
# the iteration converges quadratically: a dozen steps are many; this cap ends a cycle
# of rounding that keeps finding larger values by a few ulps
_MAX_ITERATIONS = 60
# no level tested below σ_max(D)·(1 + this), where H(γ) is too ill-conditioned to trust
_D_GAP = 1e-6
_START_GRID = 32  # log-spaced start points across the poles' frequencies, read by the
_NEAR_D = 1e-2    # systems whose other starts are within this of σ_max(D)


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
    return singular_value_peaks([system], relative_tolerance)[0]


def singular_value_peaks(systems, relative_tolerance: float = RELATIVE_TOLERANCE, *,
                         polish: bool = True) -> list[SingularValuePeak]:
    """:func:`singular_value_peak` of each system, the iterations of systems of one size
    run together in stacked arrays. Each system's peak is its own, whatever the batch.

    Parameters
    ----------
    systems : iterable
        Each a StateSpace or anything :func:`as_state_space` accepts.
    relative_tolerance : float, optional
        The certified relative distance to each true peak, in (0, 1e-3].
    polish : bool, optional
        Polish each frequency by golden-section search (the value can only rise; the
        tolerance holds either way). A search that only compares peaks skips it.

    Returns
    -------
    list of SingularValuePeak
        In order.

    Raises
    ------
    InvalidValueError
        A tolerance outside (0, 1e-3].
    """
    tol = checked_tolerance(relative_tolerance)
    systems = [as_state_space(system, f"systems[{i}]") for i, system in enumerate(systems)]
    found: list = [None] * len(systems)
    groups: dict = {}
    for i, system in enumerate(systems):
        if system.states == 0:
            found[i] = SingularValuePeak(_sigma_max(system.d), 0.0, tol)
        else:
            groups.setdefault((system.states, system.outputs, system.inputs), []).append(i)
    for members in groups.values():
        for i, (value, where, certified) in zip(members, _peaks(StateSpaceStack(
                [systems[i] for i in members]), tol, polish)):
            found[i] = SingularValuePeak(value, where, certified)
    return found


def _peaks(stack: StateSpaceStack, tol: float, polish: bool = True
           ) -> list[tuple[float, float, float]]:
    """(peak, frequency, relative tolerance) of each system of a stack: the start from
    ω = 0, ∞, the poles' frequencies (Bruinsma & Steinbuch's) and a log grid across them,
    the Hamiltonian iteration on every system in step, then the polish of the last
    interval above the level."""
    size = len(stack)
    d_gain = _sigma_max(stack.d)
    poles = np.linalg.eigvals(stack.a)
    scale = np.abs(stack.a).sum(axis=1).max(axis=1)  # ‖A‖₁
    on_axis = np.abs(poles.real) <= AXIS_TOLERANCE * scale[:, None]
    pole_on_axis = on_axis.any(axis=1)  # an infinite peak, at the pole
    off = np.flatnonzero(~pole_on_axis)
    peak, where = np.zeros(size), np.zeros(size)
    if off.size:
        starts = [np.unique(np.concatenate([[0.0], np.abs(poles[g]), np.abs(poles[g].imag)]))
                  for g in off]
        sizes = [start.size for start in starts]
        gains = _sigma_max(stack.response(np.repeat(off, sizes), np.concatenate(starts)))
        best, peak[off] = run_maxima(gains, sizes)
        where[off] = [start[i] for start, i in zip(starts, best)]
        # a start near σ_max(D) leaves H(γ) ill-conditioned: those read the grid as well
        near = np.array([g for g in off[peak[off] < (1.0 + _NEAR_D) * d_gain[off]]
                         if np.any(np.abs(poles[g]) > 0.0)], dtype=np.int64)
        if near.size:
            grids = [_log_grid(np.abs(poles[g])) for g in near]
            sizes = [grid.size for grid in grids]
            gains = _sigma_max(stack.response(np.repeat(near, sizes), np.concatenate(grids)))
            best, value = run_maxima(gains, sizes)
            better = value > peak[near]
            peak[near[better]] = value[better]
            where[near[better]] = [grids[k][best[k]] for k in np.flatnonzero(better)]
    at_infinity = d_gain >= peak
    peak, where = np.where(at_infinity, d_gain, peak), np.where(at_infinity, math.inf, where)
    low, high = np.full(size, math.nan), np.full(size, math.nan)  # the last bracket
    floor = d_gain * (1.0 + _D_GAP)
    level = np.full(size, math.nan)  # the last level tested: no frequency exceeds it
    active = ~pole_on_axis & (peak > 0.0)
    for _ in range(_MAX_ITERATIONS):
        members = np.flatnonzero(active)
        if not members.size:
            break
        level[members] = np.maximum((1.0 + 2.0 * tol) * peak[members], floor[members])
        crossings = _imaginary_eigenvalues(stack, members, level[members])
        count = np.sum(np.isfinite(crossings), axis=1)
        middles = 0.5 * (crossings[:, :-1] + crossings[:, 1:])  # NaN past each row's last
        usable = np.isfinite(middles)
        rows, columns = np.nonzero(usable)
        values = np.full(middles.shape, -math.inf)
        if rows.size:
            values[rows, columns] = _sigma_max(stack.response(members[rows],
                                                              middles[rows, columns]))
        best = np.argmax(values, axis=1)
        best_value = values[np.arange(members.size), best]
        grows = (count >= 2) & (best_value > peak[members])
        chosen = members[grows]
        peak[chosen], where[chosen] = best_value[grows], middles[grows, best[grows]]
        low[chosen] = crossings[grows, best[grows]]
        high[chosen] = crossings[grows, best[grows] + 1]
        active[members[~grows]] = False
    bracketed = np.flatnonzero(np.isfinite(low))
    if bracketed.size and polish:
        width = np.maximum(high[bracketed], 1e-300)
        x = golden_maximum(lambda w: _sigma_max(stack.response(bracketed, w)), low[bracketed],
                           high[bracketed], 1e-12 * width)
        value = _sigma_max(stack.response(bracketed, x))
        better = value > peak[bracketed]
        peak[bracketed[better]], where[bracketed[better]] = value[better], x[better]
    axis = np.flatnonzero(pole_on_axis)
    peak[axis] = math.inf
    where[axis] = [np.min(np.abs(poles[g][on_axis[g]].imag)) for g in axis]
    where[~pole_on_axis & (peak == 0.0)] = 0.0
    # the guarantee: no frequency exceeds the last level tested (widened where the floor set it)
    with np.errstate(divide="ignore", invalid="ignore"):
        certified = np.where(np.isfinite(level) & (peak > 0.0), np.maximum(
            tol, 0.5 * (level / peak - 1.0)), tol)
    return [(float(peak[g]), float(where[g]), float(certified[g])) for g in range(size)]


def _log_grid(magnitudes: np.ndarray) -> np.ndarray:
    """Log-spaced points from a decade below the slowest nonzero pole to a decade above
    the fastest (none without one)."""
    nonzero = magnitudes[magnitudes > 0.0]
    if not nonzero.size:
        return np.zeros(0)
    return np.geomspace(0.1 * nonzero.min(), 10.0 * nonzero.max(), _START_GRID)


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


def _imaginary_eigenvalues(stack: StateSpaceStack, members: np.ndarray,
                           gamma: np.ndarray) -> np.ndarray:
    """Per member (a row), the frequencies ω >= 0 where some singular value of G(jω)
    equals its γ: sorted, NaN after the last."""
    a, b, c, d = stack.a[members], stack.b[members], stack.c[members], stack.d[members]
    gamma2 = (gamma ** 2)[:, None, None]
    d_t = np.swapaxes(d, 1, 2)
    r = d_t @ d - gamma2 * np.eye(d.shape[2])
    s = d @ d_t - gamma2 * np.eye(d.shape[1])
    r_inv_bt = np.linalg.solve(r, np.swapaxes(b, 1, 2))
    top_left = a - (b @ np.linalg.solve(r, d_t)) @ c
    g = gamma[:, None, None]
    hamiltonian = np.concatenate([
        np.concatenate([top_left, -g * b @ r_inv_bt], axis=2),
        np.concatenate([g * np.swapaxes(c, 1, 2) @ np.linalg.solve(s, c),
                        -np.swapaxes(top_left, 1, 2)], axis=2)], axis=1)
    eigenvalues = np.linalg.eigvals(hamiltonian)
    size = np.max(np.abs(eigenvalues), axis=1, keepdims=True)
    imaginary = (np.abs(eigenvalues.real) <= _IMAGINARY * (np.abs(eigenvalues) + size)) & (
        eigenvalues.imag >= 0.0)
    return np.sort(np.where(imaginary, eigenvalues.imag, math.nan), axis=1)
