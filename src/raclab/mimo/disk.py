"""The multiloop (simultaneous) disk margin of a MIMO loop (Seiler, Packard & Gahinet,
"An introduction to disk margins", IEEE Control Systems Magazine 40(5), 2020).

Every channel i at the break point gets its own factor f_i = (1 + (1−σ)/2·δ_i)/
(1 − (1+σ)/2·δ_i), |δ_i| < α, all at once. det(I + L·F) = det(I + L)·det(I − M Δ) with
M = S + (σ−1)/2·I and Δ = diag(δ_i), so the largest α that keeps the loop stable is
α_max = 1/sup_ω μ_Δ(M(jω)), Δ diagonal complex.

μ is bounded above by the D-scaling and below by a destabilising diagonal Q
(``raclab.mimo._mu``). The peak over frequency is searched on a grid (ω = 0 and ∞, 240
log-spaced points two decades beyond the closed-loop poles, each pole's |λ| and |Im λ|, and
the frequency of sup σ_max(M)), then refined by a bounded Brent search on the upper
bound between the best point's neighbours; the lower bound is taken there. α from the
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
from ._interconnect import checked_side, loop_transfer, plant_and_controller, sensitivity
from ._mu import mu_lower_bound, mu_upper_bounds
from .hinf import singular_value_peak
from .stability import stability_of
from .statespace import StateSpace

__all__ = ["MultiloopDiskMargin", "multiloop_disk_margin"]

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
    point by Brent's method.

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
    skew = real_number("skew", skew, lambda v: -1.0 <= v <= 1.0, "a number in [-1, 1]")
    plant, controller = plant_and_controller(P, K)
    loop = loop_transfer(plant, controller, checked_side(at))
    s = sensitivity(loop)
    size = loop.inputs
    if not stability_of(s.a).stable:
        return _result(at, skew, 0.0, 0.0, math.nan, np.zeros(size, dtype=complex), False)
    shift = 0.5 * (skew - 1.0) * np.eye(size)

    def bound(omega):
        return mu_upper_bounds(s.frequency_response(omega) + shift)

    grid = _frequency_grid(s, shift)
    values = bound(grid)
    best = int(np.argmax(values))
    frequency, mu_upper = float(grid[best]), float(values[best])
    if np.isfinite(frequency):  # between the neighbours (ω = 0 and ∞ are grid points)
        low = grid[best - 1] if best else 0.0
        high = grid[best + 1] if np.isfinite(grid[best + 1]) else 10.0 * frequency
        frequency, mu_upper = _refined(bound, low, high, frequency, mu_upper)
    mu_lower, delta = mu_lower_bound(s.frequency_response(frequency) + shift)
    mu_upper = max(mu_upper, mu_lower)  # both are exact for one channel: keep them ordered
    alpha_low = math.inf if mu_upper == 0.0 else 1.0 / mu_upper
    alpha_high = math.inf if mu_lower == 0.0 else 1.0 / mu_lower
    return _result(at, skew, alpha_low, alpha_high, frequency, delta, True)


def _frequency_grid(s, shift) -> np.ndarray:
    """0, log-spaced points around the closed-loop poles, the poles' own frequencies, the
    peak of σ_max(M), and ∞ last; sorted."""
    poles = s.poles()
    magnitudes = np.abs(poles[np.abs(poles) > 0.0])
    points = [[0.0], np.abs(poles.imag), np.abs(poles)]
    if magnitudes.size:
        low = np.log10(magnitudes.min()) - _DECADES_BEYOND_POLES
        high = np.log10(magnitudes.max()) + _DECADES_BEYOND_POLES
        points.append(np.logspace(low, high, _GRID_POINTS))
    shifted = StateSpace(s.a, s.b, s.c, s.d + shift)
    peak = singular_value_peak(shifted).frequency_rad_s
    points.append([peak, math.inf])
    return np.unique(np.concatenate(points))


def _refined(bound, low, high, frequency, value):
    """The maximum of the bound between the grid neighbours (Brent, on log ω when the
    interval is away from 0)."""
    from scipy.optimize import minimize_scalar

    if low > 0.0:
        found = minimize_scalar(lambda x: -float(bound(math.exp(x))), method="bounded",
                                bounds=(math.log(low), math.log(high)),
                                options={"xatol": 1e-12})
        candidate = math.exp(found.x)
    else:
        found = minimize_scalar(lambda w: -float(bound(w)), method="bounded", bounds=(low, high),
                                options={"xatol": 1e-12 * high})
        candidate = float(found.x)
    if -found.fun > value * (1.0 + _ROUNDING):  # a grid point (ω = 0) wins ties
        return candidate, float(-found.fun)
    return frequency, value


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
