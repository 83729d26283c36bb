"""The multiloop (simultaneous) disk margin of a MIMO loop (Seiler, Packard & Gahinet,
"An introduction to disk margins", IEEE Control Systems Magazine 40(5), 2020).

Every channel i at the break point gets its own factor f_i = (1 + (1−σ)/2·δ_i)/
(1 − (1+σ)/2·δ_i), |δ_i| < α, all at once. det(I + L·F) = det(I + L)·det(I − M Δ) with
M = S + (σ−1)/2·I and Δ = diag(δ_i), so the largest α that keeps the loop stable is
α_max = 1/sup_ω μ_Δ(M(jω)), Δ diagonal complex.

μ is bounded above by the D-scaling and below by a destabilising diagonal Q
(``raclab.mimo._mu``). The peak over frequency is searched on a grid (ω = 0 and ∞, 240
log-spaced points two decades beyond the closed-loop poles, each pole's |λ| and |Im λ|, and
the frequency of sup σ_max(M)), then refined by a golden-section search on the upper
bound between the best point's neighbours; the lower bound is taken there. Many loops
(:func:`multiloop_disk_margins`) are searched together, in stacked arrays. α from the
upper bound is guaranteed at every frequency searched; α from the lower bound is attained
by ``worst_delta``. For one channel μ = |M| and both equal the SISO disk margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import real_number
from .._format import PlainFields
from .._values import ValueEquality
from ..margins import disk_gain_interval, disk_gain_margin_db, disk_phase_margin_deg
from ._interconnect import (checked_pair, checked_side, loop_transfer, plant_and_controller,
                            sensitivity)
from ._mu import frequency_maximum, mu_lower_bounds, mu_upper_bounds
from .hinf import singular_value_peaks
from .stability import stability_of
from .statespace import StateSpace, StateSpaceStack, run_maxima

__all__ = ["MultiloopDiskMargin", "multiloop_disk_margin", "multiloop_disk_margins"]

_GRID_POINTS = 240
_DECADES_BEYOND_POLES = 2.0
_ROUNDING = 4.0 * np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class MultiloopDiskMargin(PlainFields, ValueEquality):
    """The simultaneous disk margin at one break point for one skew, with both μ bounds.

    Attributes
    ----------
    at : str
        "input" or "output": where the loop is broken.
    skew : float
        σ in [−1, 1].
    alpha_lower_bound : float
        1/(upper bound of sup μ): the disk margin guaranteed (0 when the closed loop is
        unstable, inf when M vanishes).
    alpha_upper_bound : float
        1/(lower bound of μ at ``frequency_rad_s``): a perturbation of this size
        destabilises the loop (``worst_delta``).
    relative_gap : float
        (alpha_upper_bound − alpha_lower_bound)/alpha_upper_bound: how far the bounds may
        be from the true margin (0 when they meet).
    frequency_rad_s : float
        Where μ peaks (inf for the limit as ω → ∞; NaN for an unstable loop).
    worst_delta : numpy.ndarray
        δ_i of the destabilising perturbation at ``frequency_rad_s`` (complex, |δ_i| =
        ``alpha_upper_bound``): det(I − M(jω)·diag(δ)) = 0.
    worst_factors : numpy.ndarray
        The same perturbation as the complex factors f_i on the channels at that
        frequency: det(I + L(jω)·diag(f)) = 0.
    gain_interval : (float, float)
        Simultaneous gain factors [γ_min, γ_max] that ``alpha_lower_bound`` guarantees.
    gain_margin_db : float
        min(1/γ_min, γ_max) in dB.
    phase_margin_deg : float
        Simultaneous phase variation guaranteed.
    closed_loop_stable : bool
        The nominal loop's stability (margins are 0 without it).
    """

    at: str
    skew: float
    alpha_lower_bound: float
    alpha_upper_bound: float
    relative_gap: float
    frequency_rad_s: float
    worst_delta: np.ndarray
    worst_factors: np.ndarray
    gain_interval: tuple[float, float]
    gain_margin_db: float
    phase_margin_deg: float
    closed_loop_stable: bool

    @property
    def alpha(self) -> float:
        """The guaranteed disk margin, ``alpha_lower_bound``."""
        return self.alpha_lower_bound


def multiloop_disk_margin(P, K, skew: float = 0.0, *, at: str = "input"
                          ) -> MultiloopDiskMargin:
    """The multiloop disk margin α_max = 1/sup_ω μ_Δ(S + (σ−1)/2·I), Δ diagonal complex.

    The method (module docstring): μ bounded above by D-scaling and below by a
    destabilising diagonal perturbation, over a frequency grid refined around its worst
    point by golden-section search. :func:`multiloop_disk_margins` gives the same for
    many loops at once.

    Parameters
    ----------
    P : StateSpace or anything :func:`as_state_space` accepts
        The plant, p × m.
    K : StateSpace or anything :func:`as_state_space` accepts
        The controller, m × p; negative feedback u = −K y.
    skew : float, optional
        σ in [−1, 1] (0: balanced).
    at : {"input", "output"}, optional
        Break the loop at the plant input (S = (I + KP)⁻¹) or output (S = (I + PK)⁻¹).

    Returns
    -------
    MultiloopDiskMargin

    Raises
    ------
    InvalidValueError
        A skew outside [−1, 1], an unknown ``at``, sizes that do not close a loop or an
        ill-posed loop.
    """
    return multiloop_disk_margins([(P, K)], skew, at=at)[0]


def multiloop_disk_margins(loops, skew: float = 0.0, *, at: str = "input"
                           ) -> list[MultiloopDiskMargin]:
    """:func:`multiloop_disk_margin` of every (P, K) pair of ``loops``, searched together:
    the μ bounds over all their grids in one batch (per size of loop), the refinements
    and the lower bounds run on every loop in step. Each loop's figures are its own: the
    same whatever the batch.

    Parameters
    ----------
    loops : iterable of pairs
        One (plant, controller) pair per loop, each as :func:`multiloop_disk_margin`
        takes them.
    skew : float, optional
        σ in [−1, 1] (0: balanced).
    at : {"input", "output"}, optional
        Where the loops are broken.

    Returns
    -------
    list of MultiloopDiskMargin
        One per pair, in order.

    Raises
    ------
    InvalidValueError
        What :func:`multiloop_disk_margin` refuses (the message names the pair), or an
        entry that is not a (P, K) pair.
    """
    skew = real_number("skew", skew, lambda v: -1.0 <= v <= 1.0, "a number in [-1, 1]")
    side = checked_side(at)
    sensitivities = []
    for i, pair in enumerate(loops):
        plant, controller = plant_and_controller(*checked_pair(pair, f"loops[{i}]"))
        sensitivities.append(sensitivity(loop_transfer(plant, controller, side)))
    results: list = [None] * len(sensitivities)
    groups: dict = {}  # the stable loops by (states, channels): one stack each
    for i, s in enumerate(sensitivities):
        if stability_of(s.a).stable:
            groups.setdefault((s.states, s.inputs), []).append(i)
        else:
            results[i] = _result(at, skew, 0.0, 0.0, math.nan, np.zeros(s.inputs, dtype=complex),
                                 False)
    for (_, size), members in groups.items():
        found = _searched([sensitivities[i] for i in members], 0.5 * (skew - 1.0) * np.eye(size))
        for i, (alpha_low, alpha_high, frequency, delta) in zip(members, found):
            results[i] = _result(at, skew, alpha_low, alpha_high, frequency, delta, True)
    return results


def _searched(systems, shift) -> list[tuple]:
    """(α from the upper bound, α from the lower bound, ω, worst δ) of stable sensitivities
    of one size: the grid, its refinement and the lower bound at the worst frequency."""
    m_systems = _Stack(systems, shift)
    peaks = singular_value_peaks([StateSpace.derived(s.a, s.b, s.c, s.d + shift) for s in systems])
    grids = [_frequency_grid(s, peak.frequency_rad_s) for s, peak in zip(systems, peaks)]
    sizes = [grid.size for grid in grids]
    values = mu_upper_bounds(m_systems.response(np.repeat(np.arange(len(systems)), sizes),
                                                np.concatenate(grids)))
    bests, mu_upper = run_maxima(values, sizes)
    frequency = np.array([grid[best] for grid, best in zip(grids, bests)])
    low, high = np.zeros(len(systems)), np.zeros(len(systems))
    for g, (grid, best) in enumerate(zip(grids, bests)):
        if np.isfinite(frequency[g]):  # between the neighbours (ω = 0 and ∞ are grid points)
            low[g] = grid[best - 1] if best else 0.0
            high[g] = grid[best + 1] if np.isfinite(grid[best + 1]) else 10.0 * frequency[g]
    inner = np.flatnonzero(np.isfinite(frequency))
    if inner.size:
        candidate, value = _refined(m_systems, inner, low[inner], high[inner])
        better = value > mu_upper[inner] * (1.0 + _ROUNDING)  # a grid point (ω = 0) wins ties
        frequency[inner[better]], mu_upper[inner[better]] = candidate[better], value[better]
    mu_lower, delta = mu_lower_bounds(m_systems.response(np.arange(len(systems)), frequency))
    mu_upper = np.maximum(mu_upper, mu_lower)  # both exact for one channel: keep them ordered
    with np.errstate(divide="ignore"):
        alpha_low = np.where(mu_upper == 0.0, math.inf, 1.0 / mu_upper)
        alpha_high = np.where(mu_lower == 0.0, math.inf, 1.0 / mu_lower)
    return [(float(alpha_low[g]), float(alpha_high[g]), float(frequency[g]), delta[g])
            for g in range(len(systems))]


class _Stack(StateSpaceStack):
    """M = S + shift of loops of one size, stacked (see StateSpaceStack)."""

    def __init__(self, systems, shift):
        super().__init__(systems)
        self.shift = shift

    def response(self, owner: np.ndarray, omega: np.ndarray) -> np.ndarray:
        return super().response(owner, omega) + self.shift


def _frequency_grid(s, peak: float) -> np.ndarray:
    """0, log-spaced points around the closed-loop poles, the poles' own frequencies, the
    frequency ``peak`` of sup σ_max(M), and ∞ last; sorted."""
    poles = s.poles()
    magnitudes = np.abs(poles[np.abs(poles) > 0.0])
    points = [[0.0], np.abs(poles.imag), np.abs(poles)]
    if magnitudes.size:
        low = np.log10(magnitudes.min()) - _DECADES_BEYOND_POLES
        high = np.log10(magnitudes.max()) + _DECADES_BEYOND_POLES
        points.append(np.logspace(low, high, _GRID_POINTS))
    points.append([peak, math.inf])
    return np.unique(np.concatenate(points))


def _refined(m_systems, members, low, high):
    """The maximum of the upper bound of each member between its grid neighbours, all in
    step (:func:`~raclab.mimo._mu.frequency_maximum`)."""
    return frequency_maximum(lambda w: mu_upper_bounds(m_systems.response(members, w)),
                             low, high)


def _result(at, skew, alpha_low, alpha_high, frequency, delta, stable) -> MultiloopDiskMargin:
    """The result, with the gain and phase figures of the guaranteed α and the factors
    f_i of the worst perturbation."""
    a, b = 0.5 * (1.0 - skew), 0.5 * (1.0 + skew)
    with np.errstate(all="ignore"):
        factors = (1.0 + a * delta) / (1.0 - b * delta)
        gap = 0.0 if alpha_high == alpha_low else (alpha_high - alpha_low) / alpha_high
    low, high = disk_gain_interval(alpha_low, skew)
    return MultiloopDiskMargin(
        at=at, skew=skew, alpha_lower_bound=alpha_low, alpha_upper_bound=alpha_high,
        relative_gap=float(gap), frequency_rad_s=frequency, worst_delta=delta,
        worst_factors=factors, gain_interval=(float(low), float(high)),
        gain_margin_db=float(disk_gain_margin_db(alpha_low, skew)),
        phase_margin_deg=float(disk_phase_margin_deg(alpha_low, skew)),
        closed_loop_stable=stable)
