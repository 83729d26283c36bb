"""Exact frozen-loop analysis: crossovers, margins, peaks, disk margin, stability.

Every number is a root or a peak, never read off a frequency grid. Each loop is first
balanced exactly (``_poly.balance``: s = 2^e·ŝ, N and D over 2^g, powers of two so nothing
is lost), so that time constants of 1e-7 s sit beside 1 s in double range; frequencies are
mapped back at the end. With L = N/D and x = ω², write N(jω) = N_r(x) + jω·N_i(x) (same
for D). Then

* gain crossovers:   |N|² − |D|² = 0                        (a polynomial in x)
* phase crossovers:  Im(N·conj D) = ω·(N_i D_r − N_r D_i) = 0 with Re(N·conj D) < 0
* peaks of |S|, |T| and |S + (σ−1)/2|: each is |A|²/|B|² with A, B polynomials, and its
  stationary points are the roots of (|A|²)'|B|² − |A|²(|B|²)' in x, plus x = 0 and ∞
* closed-loop stability: the roots of D + N in the right half-plane and on the axis,
  counted from the quadrants (D + N)(jω) passes through (``_poly.half_plane_counts``).

All real roots are found by ``_poly.real_roots`` (no root is missed nor returned
unconverged; see there), then polished on the parts N_r, N_i, D_r, D_i, in one compiled
call for a whole batch of loops.

A delay e^{-sτ} leaves |L| and so the gain crossovers unchanged; its phase crossovers,
Nyquist stability and peaks are ``_delayed.py``'s.

python-control's ``stability_margins`` gives the same phase margins for rational loops
but has no delay, no closed-loop stability and no disk margin by roots, and it takes its
crossovers from ``np.roots`` of the unscaled polynomials; hence this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
from numba import njit

from . import _delayed, _poly
from ._plottable import Plottable
from ._threads import run_in_parts
from ._validate import real_number
from ._values import ValueEquality
from .errors import invalid_value
from .lti import TransferFunction, as_transfer_function

__all__ = ["LoopMargins", "LoopMarginsBatch", "DiskMargin", "loop_margins", "disk_margin",
           "sensitivity_margins", "describe_closed_loop",
           "disk_gain_interval", "disk_gain_margin_db", "disk_phase_margin_deg", "peak_gain",
           "is_hurwitz"]

# |L| below which delayed-loop phase crossovers are not listed: a crossing there would
# give a gain margin above 120 dB, and a delay makes such crossings endless.
CROSSOVER_FLOOR = 1e-6


# ---------------------------------------------------------------------------------------
# compiled kernel for rational loops (on balanced polynomials, see _poly.balance)
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _peak(ar, ai, a_sq, br, bi, b_sq):
    """sup over x >= 0 of |A|²/|B|² (A = ar + jω·ai with |A|² = a_sq, B likewise) and the x
    where it occurs (inf for x → ∞). The candidates are the roots of the derivative's
    numerator; each is polished and valued from the parts, which keeps its digits where
    |B| is small against its terms.

    B must have no root on the axis (the caller checks: closed-loop poles there).
    """
    da = _poly.trimmed_degree(a_sq)
    db = _poly.trimmed_degree(b_sq)
    if da > db:
        return math.inf, math.inf
    at_zero = (ar[0] / br[0]) ** 2
    at_infinity = a_sq[db] / b_sq[db] if da == db else 0.0
    best, best_x = (at_infinity, math.inf) if at_infinity > at_zero else (at_zero, 0.0)
    stationary = _poly.poly_combine(
        _poly.poly_mul(_poly.poly_derivative(a_sq, da), b_sq[:db + 1]), 1.0,
        _poly.poly_mul(a_sq[:da + 1], _poly.poly_derivative(b_sq, db)), -1.0)
    for root in _poly.positive_roots(stationary):
        x = _polish_peak(ar, ai, br, bi, stationary, root)
        value = _poly.parts_squared(ar, ai, x) / _poly.parts_squared(br, bi, x)
        if value > best:
            best, best_x = value, x
    return _poly.prefer_end_points(best, best_x, at_zero, at_infinity)


@njit(cache=True)
def _squared_and_slope(real, imag, x):
    """|P|² = R² + x·I² and its x-derivative from the parts."""
    r, dr = _poly.value_and_slope(real, real.shape[0] - 1, x)
    i, di = _poly.value_and_slope(imag, imag.shape[0] - 1, x)
    return r * r + x * i * i, 2.0 * r * dr + i * i + 2.0 * x * i * di


@njit(cache=True)
def _stationarity(ar, ai, br, bi, x):
    """(|A|²)'|B|² − |A|²(|B|²)' from the parts (the expanded form loses digits to
    cancellation between its large coefficients)."""
    a, da = _squared_and_slope(ar, ai, x)
    b, db = _squared_and_slope(br, bi, x)
    return da * b - a * db


@njit(cache=True)
def _polish_peak(ar, ai, br, bi, stationary, x):
    """Newton on the stationarity condition evaluated from the parts, with the slope of the
    expanded polynomial (only small corrections that reduce the residual are taken)."""
    degree = _poly.trimmed_degree(stationary)
    h = _stationarity(ar, ai, br, bi, x)
    for _ in range(3):
        _, slope = _poly.value_and_slope(stationary, degree, x)
        if h == 0.0 or slope == 0.0:
            return x
        trial = x - h / slope
        if not (trial > 0.0) or abs(trial - x) > 1e-6 * x:
            return x
        h_trial = _stationarity(ar, ai, br, bi, trial)
        if abs(h_trial) >= abs(h):
            return x
        x, h = trial, h_trial
    return x


@njit(cache=True)
def _phase_deg(nr, ni, dr, di, x, omega, delay):
    """∠L(jω) in degrees (principal value, delay included)."""
    re = _poly.poly_eval(nr, nr.shape[0] - 1, x) * _poly.poly_eval(dr, dr.shape[0] - 1, x) \
        + x * _poly.poly_eval(ni, ni.shape[0] - 1, x) * _poly.poly_eval(di, di.shape[0] - 1, x)
    im = omega * (_poly.poly_eval(ni, ni.shape[0] - 1, x) * _poly.poly_eval(dr, dr.shape[0] - 1, x)
                  - _poly.poly_eval(nr, nr.shape[0] - 1, x) * _poly.poly_eval(di, di.shape[0] - 1, x))
    return math.degrees(math.atan2(im, re) - omega * delay)


# Below this many loops a batch runs on the calling thread: handing parts to other threads
# costs more than the loops when the cores are busy (see _threads.run_in_parts).
PARALLEL_MIN_LOOPS = 1024


@njit(cache=True)
def _polish(nr, ni, dr, di, x, gain):
    """Newton on the crossover condition evaluated from the parts R, I of N and D.

    The expanded polynomials (|N|² − |D|², or I_N R_D − R_N I_D) lose digits to cancellation
    when N ≈ D: their roots then meet |L| = 1 only to about 1e-7 (found by the random test
    against python-control). From the parts the condition is exact to rounding. Only small
    corrections that reduce the residual are taken, so a root never jumps to another one.
    """
    for _ in range(3):
        a, da = _poly.value_and_slope(nr, nr.shape[0] - 1, x)
        b, db = _poly.value_and_slope(ni, ni.shape[0] - 1, x)
        c, dc = _poly.value_and_slope(dr, dr.shape[0] - 1, x)
        d, dd = _poly.value_and_slope(di, di.shape[0] - 1, x)
        if gain:  # R_N² + x I_N² − R_D² − x I_D²
            h = a * a + x * b * b - c * c - x * d * d
            dh = 2.0 * a * da + b * b + 2.0 * x * b * db - 2.0 * c * dc - d * d - 2.0 * x * d * dd
        else:  # I_N R_D − R_N I_D
            h = b * c - a * d
            dh = db * c + b * dc - da * d - a * dd
        if h == 0.0 or dh == 0.0:
            return x
        trial = x - h / dh
        if not (trial > 0.0) or abs(trial - x) > 1e-6 * x:
            return x
        a = _poly.poly_eval(nr, nr.shape[0] - 1, trial)
        b = _poly.poly_eval(ni, ni.shape[0] - 1, trial)
        c = _poly.poly_eval(dr, dr.shape[0] - 1, trial)
        d = _poly.poly_eval(di, di.shape[0] - 1, trial)
        h_trial = (a * a + trial * b * b - c * c - trial * d * d) if gain else (b * c - a * d)
        if abs(h_trial) >= abs(h):
            return x
        x = trial
    return x


@njit(cache=True)
def _rational_member(b, num, den, delay, c, gc, pm, n_gc, pc, gm, n_pc, peaks, counts,
                     all_peaks):
    """Fill row ``b`` of the per-loop arrays (num padded to den's width).

    ``counts[b]`` gets (open right-half-plane, imaginary-axis closed-loop poles, well posed).
    Without ``all_peaks`` the peaks of T and of the disk's S + c are left NaN.
    """
    nr, ni = _poly.split_on_imaginary_axis(num[b])
    dr, di = _poly.split_on_imaginary_axis(den[b])
    n_sq = _poly.squared_magnitude(nr, ni)
    d_sq = _poly.squared_magnitude(dr, di)
    # gain crossovers and the phase margin at each
    roots = _poly.positive_roots(_poly.poly_combine(n_sq, 1.0, d_sq, -1.0))
    n_gc[b] = roots.shape[0]
    for i in range(roots.shape[0]):
        x = _polish(nr, ni, dr, di, roots[i], True)
        omega = math.sqrt(x)
        gc[b, i] = omega
        pm[b, i] = (_phase_deg(nr, ni, dr, di, x, omega, delay[b]) % 360.0) - 180.0
    # phase crossovers (negative real axis), ω = 0 included when L(0) < 0
    count = 0
    if dr[0] != 0.0 and nr[0] / dr[0] < 0.0:
        pc[b, 0] = 0.0
        gm[b, 0] = abs(dr[0] / nr[0])
        count = 1
    crossing = _poly.poly_combine(_poly.poly_mul(ni, dr), 1.0, _poly.poly_mul(nr, di), -1.0)
    for root in _poly.positive_roots(crossing):
        x = _polish(nr, ni, dr, di, root, False)
        re = _poly.poly_eval(nr, nr.shape[0] - 1, x) * _poly.poly_eval(dr, dr.shape[0] - 1, x) \
            + x * _poly.poly_eval(ni, ni.shape[0] - 1, x) * _poly.poly_eval(di, di.shape[0] - 1, x)
        if re < 0.0:
            pc[b, count] = math.sqrt(x)
            gm[b, count] = math.sqrt(_poly.parts_squared(dr, di, x) / _poly.parts_squared(nr, ni, x))
            count += 1
    n_pc[b] = count
    # 1 + L(∞) = 0 (the coefficients of s^deg D cancel in D + N): the loop is ill-posed
    lead = _poly.leading_index(den[b])
    top = den[b, lead] + num[b, lead]
    posed = abs(top) > 64.0 * _poly._EPS * (abs(den[b, lead]) + abs(num[b, lead]))
    counts[b, 2] = 1 if posed else 0
    if delay[b] > 0.0:
        return  # peaks and stability of a delayed loop are _delayed.analyse's
    char = den[b] + num[b]
    if not posed:
        char[lead] = 0.0
    rhp, axis, axis_omega = _poly.half_plane_counts(char)
    counts[b, 0] = rhp
    counts[b, 1] = axis
    if not posed or axis > 0:
        # ill-posed (|S(∞)| = ∞), or closed-loop poles on the axis: the peaks are unbounded
        for j in range(3):
            peaks[b, 2 * j] = math.inf
            peaks[b, 2 * j + 1] = axis_omega if posed else math.inf
        return
    cr, ci = _poly.split_on_imaginary_axis(char)
    c_sq = _poly.squared_magnitude(cr, ci)
    value, x = _peak(dr, di, d_sq, cr, ci, c_sq)
    peaks[b, 0] = math.sqrt(value)
    peaks[b, 1] = math.sqrt(x)
    if not all_peaks:
        for j in range(2, 6):
            peaks[b, j] = math.nan
        return
    value, x = _peak(nr, ni, n_sq, cr, ci, c_sq)
    peaks[b, 2] = math.sqrt(value)
    peaks[b, 3] = math.sqrt(x)
    sr, si = _poly.split_on_imaginary_axis((1.0 + c) * den[b] + c * num[b])
    value, x = _peak(sr, si, _poly.squared_magnitude(sr, si), cr, ci, c_sq)
    peaks[b, 4] = math.sqrt(value)
    peaks[b, 5] = math.sqrt(x)


@njit(cache=True, nogil=True)
def _rational_kernel(first, last, num, den, delay, skew, gc, pm, n_gc, pc, gm, n_pc, peaks,
                     counts, all_peaks):
    """Fill the per-loop arrays of loops ``first`` to ``last`` (a part of the stack: see
    _threads.run_in_parts)."""
    c = 0.5 * (skew - 1.0)
    for b in range(first, last):
        _rational_member(b, num, den, delay, c, gc, pm, n_gc, pc, gm, n_pc, peaks, counts,
                         all_peaks)


@njit(cache=True, nogil=True)
def _peak_gain_kernel(first, last, num, den, out):
    """sup_ω |N(jω)/D(jω)| and its frequency for rows ``first`` to ``last`` (balanced)."""
    for b in range(first, last):
        nr, ni = _poly.split_on_imaginary_axis(num[b])
        dr, di = _poly.split_on_imaginary_axis(den[b])
        _, axis, axis_omega = _poly.half_plane_counts(den[b])
        if axis > 0:
            out[b, 0] = math.inf
            out[b, 1] = axis_omega
            continue
        value, x = _peak(nr, ni, _poly.squared_magnitude(nr, ni), dr, di,
                         _poly.squared_magnitude(dr, di))
        out[b, 0] = math.sqrt(value)
        out[b, 1] = math.sqrt(x)


def peak_gain(system: TransferFunction) -> tuple[np.ndarray | float, np.ndarray | float]:
    """sup_ω |G(jω)| and the frequency where it occurs, as exact peaks.

    A delay does not change |G(jω)|, so it is ignored. Poles on the imaginary axis give
    an infinite peak at their frequency. Arrays for a batch.
    """
    system = as_transfer_function(system, "system")
    num, den, exponent = _poly.balance(*system.stacked(), name="system")
    out = np.zeros((num.shape[0], 2))
    run_in_parts(_peak_gain_kernel, num.shape[0], num, den, out)
    frequency = np.ldexp(out[:, 1], exponent)
    if system.is_batched:
        return out[:, 0], frequency
    return float(out[0, 0]), float(frequency[0])


@njit(cache=True, nogil=True)
def _hurwitz_kernel(first, last, den, out):
    for b in range(first, last):
        rhp, axis, _ = _poly.half_plane_counts(den[b])
        out[b] = rhp == 0 and axis == 0


def is_hurwitz(system: TransferFunction):
    """True where every pole of ``system`` lies in the open left half-plane (exact root
    counts on the frequency-balanced denominator, see ``_poly.half_plane_counts``)."""
    system = as_transfer_function(system, "system")
    den = system.stacked()[1]
    _, den, _ = _poly.balance(np.zeros_like(den), den, name="system")
    out = np.zeros(den.shape[0], dtype=np.bool_)
    run_in_parts(_hurwitz_kernel, den.shape[0], den, out)
    return out if system.is_batched else bool(out[0])


# ---------------------------------------------------------------------------------------
# result types
# ---------------------------------------------------------------------------------------
def _finite_alpha(alpha) -> np.ndarray:
    """α with inf (S + c ≡ 0, as for L ≡ 1) as the largest double, where the formulas below
    take their limits."""
    return np.minimum(np.asarray(alpha, dtype=float), np.finfo(float).max)


def _disk_intercepts(alpha, skew: float):
    """Real-axis intercepts of the disk D(α, σ): γ_min and γ_max (negative past α(1+σ) = 2)."""
    alpha = _finite_alpha(alpha)
    with np.errstate(all="ignore"):
        low = (2.0 - alpha * (1.0 - skew)) / (2.0 + alpha * (1.0 + skew))
        high = (2.0 + alpha * (1.0 - skew)) / (2.0 - alpha * (1.0 + skew))
    return low, high


def disk_gain_interval(alpha, skew: float = 0.0):
    """Gain factors [γ_min, γ_max] the disk D(α, σ) allows (Seiler, Packard & Gahinet 2020).

    γ_min = (2 − α(1−σ))/(2 + α(1+σ)), γ_max = (2 + α(1−σ))/(2 − α(1+σ)), inf once
    α(1+σ) >= 2. Works elementwise on arrays of α.

    Parameters
    ----------
    alpha : float or numpy.ndarray
        Disk margin α >= 0 (inf allowed).
    skew : float, optional
        Skew σ in [−1, 1] of the disk (0: balanced).

    Returns
    -------
    (low, high) : pair of float or of numpy.ndarray
        γ_min (clipped at 0) and γ_max, as scalars for a scalar α.
    """
    low, high = _disk_intercepts(alpha, skew)
    high = np.where(2.0 - np.asarray(alpha) * (1.0 + skew) > 0.0, high, np.inf)
    return _maybe_scalar(np.maximum(low, 0.0)), _maybe_scalar(high)


def disk_gain_margin_db(alpha, skew: float = 0.0):
    """The gain variation guaranteed both ways: min(1/γ_min, γ_max) in dB.

    The convention of python-control's ``disk_margins``; equal to 20·log10 γ_max when
    balanced.

    Parameters
    ----------
    alpha : float or numpy.ndarray
        Disk margin α >= 0.
    skew : float, optional
        Skew σ in [−1, 1] of the disk.

    Returns
    -------
    float or numpy.ndarray
        The gain margin in dB (inf once α(1+σ) >= 2), elementwise.
    """
    low, high = (np.asarray(v) for v in disk_gain_interval(alpha, skew))
    with np.errstate(divide="ignore"):
        return _maybe_scalar(20.0 * np.log10(np.minimum(1.0 / low, high)))


def disk_phase_margin_deg(alpha, skew: float = 0.0):
    """Phase variation the disk allows: where its boundary meets the unit circle.

    With the intercepts γ_min, γ_max of the boundary circle, cos φ = (1 + γ_min·γ_max)/
    (γ_min + γ_max) (γ_min for the half-plane α(1+σ) = 2; past it the disk is the outside
    of a circle and the same formula holds with γ_max < 0); 2·atan(α/2) when balanced.
    Written as 1 − cos φ = (1 − γ_min)(γ_max − 1)/(γ_min + γ_max), whose factors are
    2α/(2 + α(1+σ)) and 2α/(2 − α(1+σ)), and φ = 2·asin(√((1 − cos φ)/2)): no digits are
    lost for small α (arccos of a cosine near 1 keeps only half of them).
    Clipped to [0°, 180°]. Works elementwise on arrays of α.

    Parameters
    ----------
    alpha : float or numpy.ndarray
        Disk margin α >= 0 (inf allowed).
    skew : float, optional
        Skew σ in [−1, 1] of the disk.

    Returns
    -------
    float or numpy.ndarray
        The phase margin φ in degrees, 0 where α = 0.
    """
    alpha = _finite_alpha(alpha)
    low, high = _disk_intercepts(alpha, skew)
    with np.errstate(all="ignore"):
        below = 2.0 * alpha / (2.0 + alpha * (1.0 + skew))      # 1 − γ_min
        above = 2.0 * alpha / (2.0 - alpha * (1.0 + skew))      # γ_max − 1
        versine = np.where(np.isinf(high), below, below * above / (low + high))
    phase = np.degrees(2.0 * np.arcsin(np.sqrt(np.clip(0.5 * versine, 0.0, 1.0))))
    return _maybe_scalar(np.where(alpha > 0.0, phase, 0.0))


def describe_closed_loop(stable: bool, unstable_poles: int, axis_poles: int, well_posed: bool,
                         high_frequency_gain: float = 0.0) -> str:
    """The closed-loop state in words, with the pole counts that make it so.

    Parameters
    ----------
    stable : bool
        ``LoopMargins.closed_loop_stable``.
    unstable_poles : int
        Closed-loop poles in the open right half-plane.
    axis_poles : int
        Closed-loop poles on the imaginary axis.
    well_posed : bool
        1 + L(∞) != 0.
    high_frequency_gain : float, optional
        |L(∞)|; at 1 or above the text adds that any delay leaves no delay margin.

    Returns
    -------
    str
        E.g. ``"unstable: 2 poles in the right half-plane"``.
    """
    if not well_posed:
        return "ill-posed: 1 + L(∞) = 0, the closed loop is not proper"
    parts = []
    for count, where in ((unstable_poles, "in the right half-plane"),
                         (axis_poles, "on the imaginary axis")):
        if count:
            noun = "" if parts else (" poles" if count != 1 else " pole")
            parts.append(f"{count}{noun} {where}")
    if stable:
        text = "stable"
    else:
        text = ("unstable: " if unstable_poles else "marginally stable: ") + " and ".join(parts)
    if high_frequency_gain == 1.0:
        text += "; |L(∞)| = 1: any delay leaves it at best marginally stable (delay margin 0)"
    elif high_frequency_gain > 1.0:
        text += "; |L(∞)| > 1: any delay destabilizes it (delay margin 0)"
    return text


def _maybe_scalar(array: np.ndarray):
    return float(array) if array.ndim == 0 else array


@dataclass(frozen=True, eq=False)
class DiskMargin(ValueEquality):
    """Disk margin α of a loop for one skew σ, with the gain and phase variation it allows.

    Attributes
    ----------
    alpha : float
        α_max = 1/sup_ω |S(jω) + (σ−1)/2| (0 when the closed loop is unstable).
    skew : float
        σ in [−1, 1]: −1 tests gain decrease (T-based), 0 is balanced, 1 gain increase.
    frequency_rad_s : float
        Where the peak occurs (inf when it is approached as ω → ∞).
    gain_interval : (float, float)
        Simultaneous-free gain factors [γ_min, γ_max] covered by the disk.
    phase_margin_deg : float
        Phase variation covered by the disk.
    """

    alpha: float
    skew: float
    frequency_rad_s: float
    gain_interval: tuple[float, float]
    phase_margin_deg: float

    @property
    def gain_margin_db(self) -> float:
        """min(1/γ_min, γ_max) in dB: the gain variation guaranteed in both directions."""
        return disk_gain_margin_db(self.alpha, self.skew)

    def to_dict(self) -> dict:
        return {"alpha": self.alpha, "skew": self.skew, "frequency_rad_s": self.frequency_rad_s,
                "gain_interval": list(self.gain_interval), "gain_margin_db": self.gain_margin_db,
                "phase_margin_deg": self.phase_margin_deg}


@dataclass(frozen=True, eq=False)
class LoopMargins(Plottable, ValueEquality):
    """Exact frozen-loop analysis of one loop L(s) (see the module docstring).

    Margins of an unstable closed loop are not a reserve: ``closed_loop_stable`` is then
    False, ``delay_margin_s`` and ``disk_margin`` are 0, and the gain and phase figures
    only describe where the Nyquist curve crosses the unit circle and the real axis.

    Attributes
    ----------
    gain_crossovers_rad_s : ndarray
        Every ω > 0 with |L(jω)| = 1, sorted.
    phase_margins_deg : ndarray
        180° + ∠L at each gain crossover, wrapped to [−180°, 180°).
    phase_crossovers_rad_s : ndarray
        Every ω >= 0 where L(jω) lies on the negative real axis, sorted. With a delay they
        are endless: those where |L| >= ``crossover_floor``, and of those the lowest 10,000
        when there are more and the rest provably cannot change the gain margins (their
        |L| is bounded by its exact supremum beyond the last one listed).
    gain_margins : ndarray
        1/|L| at each phase crossover.
    phase_crossover_count : int
        How many phase crossovers there are (above the floor with a delay); more than
        listed when the list was cut.
    phase_reserve_deg : float
        The phase reserve: the smallest phase change, lag or lead, that brings some gain
        crossover to −1, i.e. min_i |PM_i| in [0°, 180°] (inf without a crossover, 0 when
        the closed loop is not stable). Requirements on the phase margin are held to this.
    gain_reserve_up_db, gain_reserve_down_db, gain_reserve_db : float
        The gain reserves in dB, each >= 0: how much the loop gain may grow
        (20·log10 ``gain_margin``) and shrink (−20·log10 ``gain_margin_lower``) before the
        closed loop loses stability, and the smaller of the two; inf where no crossing
        limits it, 0 when the closed loop is not stable. Requirements on the gain margin
        are held to ``gain_reserve_db``.
    gain_margin, gain_margin_db, gain_margin_frequency_rad_s
        Smallest factor > 1 by which the gain may grow (inf if none), in dB, and where.
    gain_margin_lower, gain_margin_lower_frequency_rad_s
        Largest factor < 1 to which the gain may shrink (0 if none), and where.
    phase_margin_deg, phase_margin_frequency_rad_s
        The phase margin of smallest magnitude, signed and wrapped to [−180°, 180°), as
        python-control and MATLAB report it: a convention, not a reserve (a stable loop can
        have −163°; see ``phase_reserve_deg``).
    delay_margin_s, delay_margin_frequency_rad_s
        Smallest extra delay that destabilizes: min_i (PM_i mod 360°)/ω_i over all gain
        crossovers (inf without one); 0 when the closed loop is not stable or
        |L(∞)| >= 1 (see ``high_frequency_gain``).
    peak_sensitivity, peak_sensitivity_frequency_rad_s
        Ms = sup|S(jω)|, S = 1/(1+L).
    peak_complementary_sensitivity, peak_complementary_sensitivity_frequency_rad_s
        Mt = sup|T(jω)|, T = L/(1+L).
    disk_margin, disk_margin_skew, disk_margin_frequency_rad_s, disk_gain_margin_db,
    disk_gain_interval, disk_phase_margin_deg
        The disk margin α for skew σ and the gain and phase variations it guarantees:
        the interval [γ_min, γ_max], min(1/γ_min, γ_max) in dB, and the phase.
    closed_loop_stable : bool
        The loop is well posed and all closed-loop poles lie in the open left half-plane.
    closed_loop_unstable_poles : int
        How many closed-loop poles lie in the open right half-plane.
    closed_loop_axis_poles : int
        How many lie on the imaginary axis (a marginal loop; for a rational loop they are
        the roots of 1 + L whose real part vanishes within rounding).
    well_posed : bool
        1 + L(∞) != 0. An ill-posed loop (a biproper L with L(∞) = −1) has no proper
        closed loop: it is never stable, its peaks are infinite and its margins 0.
    high_frequency_gain : float
        |L(∞)|: 0 for a strictly proper loop. At 1 or above any added delay makes the loop
        of neutral type with roots on or across the axis, so ``delay_margin_s`` is 0.
    delay_s : float
        The loop's own delay.
    """

    gain_crossovers_rad_s: np.ndarray
    phase_margins_deg: np.ndarray
    phase_crossovers_rad_s: np.ndarray
    gain_margins: np.ndarray
    phase_reserve_deg: float
    gain_reserve_db: float
    gain_reserve_up_db: float
    gain_reserve_down_db: float
    gain_margin: float
    gain_margin_db: float
    gain_margin_frequency_rad_s: float
    gain_margin_lower: float
    gain_margin_lower_frequency_rad_s: float
    phase_margin_deg: float
    phase_margin_frequency_rad_s: float
    delay_margin_s: float
    delay_margin_frequency_rad_s: float
    peak_sensitivity: float
    peak_sensitivity_frequency_rad_s: float
    peak_complementary_sensitivity: float
    peak_complementary_sensitivity_frequency_rad_s: float
    disk_margin: float
    disk_margin_skew: float
    disk_margin_frequency_rad_s: float
    disk_gain_margin_db: float
    disk_gain_interval: tuple[float, float]
    disk_phase_margin_deg: float
    closed_loop_stable: bool
    closed_loop_unstable_poles: int
    closed_loop_axis_poles: int
    well_posed: bool
    high_frequency_gain: float
    phase_crossover_count: int
    delay_s: float = 0.0

    @property
    def gain_margin_lower_db(self) -> float:
        return -math.inf if self.gain_margin_lower == 0.0 else 20.0 * math.log10(self.gain_margin_lower)

    @property
    def closed_loop_description(self) -> str:
        """One line on the closed loop: stable, unstable, marginal or ill-posed."""
        return describe_closed_loop(self.closed_loop_stable, self.closed_loop_unstable_poles,
                                    self.closed_loop_axis_poles, self.well_posed,
                                    self.high_frequency_gain)

    @property
    def disk(self) -> DiskMargin:
        return DiskMargin(self.disk_margin, self.disk_margin_skew, self.disk_margin_frequency_rad_s,
                          self.disk_gain_interval, self.disk_phase_margin_deg)

    def to_dict(self) -> dict:
        """Plain Python values (lists for arrays) for JSON and tables."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value = value.tolist()
            elif isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, (np.floating, np.integer, np.bool_)):
                value = value.item()
            out[f.name] = value
        out["gain_margin_lower_db"] = self.gain_margin_lower_db
        return out

    def _repr_html_(self) -> str:
        """Notebook display: every field (``to_dict``) as an HTML table."""
        from ._html import table

        state = self.closed_loop_description
        if not self.closed_loop_stable:
            state += " (figures are crossings, not a reserve)"
        return table(self.to_dict(), caption=f"LoopMargins: closed loop {state}")


_SCALARS = [f.name for f in fields(LoopMargins)
            if f.name not in ("gain_crossovers_rad_s", "phase_margins_deg",
                              "phase_crossovers_rad_s", "gain_margins", "disk_gain_interval")]


@dataclass(frozen=True, eq=False)
class LoopMarginsBatch(Plottable, ValueEquality):
    """``loop_margins`` of a batch: every scalar field of LoopMargins as an array.

    The per-crossover fields are ragged; they are held padded (with a count per loop)
    and handed out per loop by ``batch[i]`` or as lists by the properties below.

    Attributes
    ----------
    phase_reserve_deg, gain_reserve_db, gain_reserve_up_db, gain_reserve_down_db : numpy.ndarray
        Shape (batch,), as in :class:`LoopMargins`; so are all the scalar fields below.
    gain_margin, gain_margin_db, gain_margin_frequency_rad_s : numpy.ndarray
        Upper gain margin (factor, dB) and its frequency in rad/s.
    gain_margin_lower, gain_margin_lower_frequency_rad_s : numpy.ndarray
        Lower gain margin (factor) and its frequency in rad/s.
    phase_margin_deg, phase_margin_frequency_rad_s : numpy.ndarray
        Signed phase margin in degrees and its frequency in rad/s.
    delay_margin_s, delay_margin_frequency_rad_s : numpy.ndarray
        Delay margin in seconds and its frequency in rad/s.
    peak_sensitivity, peak_sensitivity_frequency_rad_s : numpy.ndarray
        Ms and its frequency in rad/s.
    peak_complementary_sensitivity, peak_complementary_sensitivity_frequency_rad_s : numpy.ndarray
        Mt and where (NaN from :func:`sensitivity_margins`).
    disk_margin, disk_margin_skew, disk_margin_frequency_rad_s, disk_gain_margin_db : numpy.ndarray
        Disk margin α, its skew σ, its frequency and its gain margin in dB (NaN from
        :func:`sensitivity_margins`).
    disk_gain_interval_low, disk_gain_interval_high, disk_phase_margin_deg : numpy.ndarray
        The gain interval [γ_min, γ_max] and the phase margin the disk allows.
    closed_loop_stable, well_posed : numpy.ndarray of bool
        As in :class:`LoopMargins`.
    closed_loop_unstable_poles, closed_loop_axis_poles, phase_crossover_count : numpy.ndarray of int
        Pole counts and phase-crossover counts per loop.
    high_frequency_gain, delay_s : numpy.ndarray
        |L(∞)| and each loop's own delay in seconds.
    gain_crossovers_padded, phase_margins_padded : numpy.ndarray
        Shape (batch, width): gain crossovers in rad/s and the phase margin at each,
        NaN-padded; ``gain_crossovers_stored`` counts the valid entries per row.
    phase_crossovers_padded, gain_margins_padded : numpy.ndarray
        Phase crossovers in rad/s and 1/|L| at each, NaN-padded; counted by
        ``phase_crossovers_stored``.
    gain_crossovers_stored, phase_crossovers_stored : numpy.ndarray of int
        Valid entries per row of the padded arrays.
    """

    phase_reserve_deg: np.ndarray
    gain_reserve_db: np.ndarray
    gain_reserve_up_db: np.ndarray
    gain_reserve_down_db: np.ndarray
    gain_margin: np.ndarray
    gain_margin_db: np.ndarray
    gain_margin_frequency_rad_s: np.ndarray
    gain_margin_lower: np.ndarray
    gain_margin_lower_frequency_rad_s: np.ndarray
    phase_margin_deg: np.ndarray
    phase_margin_frequency_rad_s: np.ndarray
    delay_margin_s: np.ndarray
    delay_margin_frequency_rad_s: np.ndarray
    peak_sensitivity: np.ndarray
    peak_sensitivity_frequency_rad_s: np.ndarray
    peak_complementary_sensitivity: np.ndarray
    peak_complementary_sensitivity_frequency_rad_s: np.ndarray
    disk_margin: np.ndarray
    disk_margin_skew: np.ndarray
    disk_margin_frequency_rad_s: np.ndarray
    disk_gain_margin_db: np.ndarray
    disk_gain_interval_low: np.ndarray
    disk_gain_interval_high: np.ndarray
    disk_phase_margin_deg: np.ndarray
    closed_loop_stable: np.ndarray
    closed_loop_unstable_poles: np.ndarray
    closed_loop_axis_poles: np.ndarray
    well_posed: np.ndarray
    high_frequency_gain: np.ndarray
    phase_crossover_count: np.ndarray
    delay_s: np.ndarray
    gain_crossovers_padded: np.ndarray = field(repr=False)
    phase_margins_padded: np.ndarray = field(repr=False)
    gain_crossovers_stored: np.ndarray = field(repr=False)
    phase_crossovers_padded: np.ndarray = field(repr=False)
    gain_margins_padded: np.ndarray = field(repr=False)
    phase_crossovers_stored: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return self.gain_margin.shape[0]

    def __getitem__(self, index: int) -> LoopMargins:
        n_gc = int(self.gain_crossovers_stored[index])
        n_pc = int(self.phase_crossovers_stored[index])
        values = {name: _python_scalar(getattr(self, name)[index]) for name in _SCALARS}
        return LoopMargins(
            gain_crossovers_rad_s=self.gain_crossovers_padded[index, :n_gc].copy(),
            phase_margins_deg=self.phase_margins_padded[index, :n_gc].copy(),
            phase_crossovers_rad_s=self.phase_crossovers_padded[index, :n_pc].copy(),
            gain_margins=self.gain_margins_padded[index, :n_pc].copy(),
            disk_gain_interval=(float(self.disk_gain_interval_low[index]),
                                float(self.disk_gain_interval_high[index])),
            **values)

    @property
    def gain_crossovers_rad_s(self) -> list[np.ndarray]:
        return _ragged(self.gain_crossovers_padded, self.gain_crossovers_stored)

    @property
    def phase_margins_deg(self) -> list[np.ndarray]:
        return _ragged(self.phase_margins_padded, self.gain_crossovers_stored)

    @property
    def phase_crossovers_rad_s(self) -> list[np.ndarray]:
        return _ragged(self.phase_crossovers_padded, self.phase_crossovers_stored)

    @property
    def gain_margins(self) -> list[np.ndarray]:
        return _ragged(self.gain_margins_padded, self.phase_crossovers_stored)

    def to_dict(self) -> dict:
        """Lists per field, one entry per loop."""
        out = {name: getattr(self, name).tolist() for name in _SCALARS}
        for name in ("gain_crossovers_rad_s", "phase_margins_deg", "phase_crossovers_rad_s",
                     "gain_margins"):
            out[name] = [row.tolist() for row in getattr(self, name)]
        out["disk_gain_interval"] = [[lo, hi] for lo, hi in zip(
            self.disk_gain_interval_low.tolist(), self.disk_gain_interval_high.tolist())]
        return out

    def _repr_html_(self) -> str:
        """Notebook display: the scalar fields, one row per loop (the first rows of a large
        batch)."""
        from ._html import MAX_ROWS, table

        rows = [{"loop": i, **{name: getattr(self, name)[i] for name in _SCALARS}}
                for i in range(min(len(self), MAX_ROWS))]
        return table(rows, caption=f"LoopMarginsBatch: {len(self)} frozen loops, "
                     f"{int(np.sum(~self.closed_loop_stable))} unstable", max_rows=MAX_ROWS,
                     total_rows=len(self))


def _ragged(padded: np.ndarray, counts: np.ndarray) -> list[np.ndarray]:
    return [padded[i, :counts[i]].copy() for i in range(padded.shape[0])]


def _python_scalar(value):
    return value.item() if isinstance(value, np.generic) else value


# ---------------------------------------------------------------------------------------
# entry points
# ---------------------------------------------------------------------------------------
def loop_margins(loop: TransferFunction, *, skew: float = 0.0,
                 crossover_floor: float = CROSSOVER_FLOOR) -> LoopMargins | LoopMarginsBatch:
    """Exact frozen-loop analysis of L(s) (a single loop or a batch).

    Parameters
    ----------
    loop : TransferFunction
        The open loop L = P·C, negative feedback assumed. A batch gives a
        ``LoopMarginsBatch`` computed in one compiled call. A SISO python-control or
        continuous ``scipy.signal`` LTI system is converted.
    skew : float, optional
        Skew σ in [−1, 1] of the disk margin (0: balanced).
    crossover_floor : float, optional
        Delayed loops only: phase crossovers are searched where |L| >= this floor.

    Returns
    -------
    LoopMargins or LoopMarginsBatch

    Raises
    ------
    InvalidValueError
        A skew outside [−1, 1], a crossover floor outside (0, 1), or a delayed loop that is
        not strictly proper.
    InvalidTypeError
        A loop that is not a transfer function (nor convertible to one).
    """
    loop = as_transfer_function(loop)
    skew = _checked_skew(skew)
    if not (isinstance(crossover_floor, (int, float)) and 0.0 < crossover_floor < 1.0):
        raise invalid_value("crossover_floor", "a number in (0, 1)", crossover_floor)
    return _margins(loop, skew, crossover_floor, True)


def sensitivity_margins(loop: TransferFunction) -> LoopMarginsBatch:
    """:func:`loop_margins` of a batch without the peaks of T and the disk margins (NaN in
    the result): the figures a frozen trajectory keeps, a third faster for rational loops
    (frozen analysis, :mod:`raclab.frozen`, asks this for every instant)."""
    return _margins(as_transfer_function(loop), 0.0, CROSSOVER_FLOOR, False)


def _margins(loop, skew, crossover_floor, all_peaks):
    if loop.has_delay and not loop.is_strictly_proper:
        raise invalid_value("loop", "a strictly proper loop when it has a delay (a delayed "
                            "biproper loop is of neutral type, outside this analysis)", loop)
    num, den, exponent = _poly.balance(*loop.stacked())
    delay = np.array(loop._delay)
    delay_hat = np.ldexp(delay, exponent)  # L̂(ŝ) = L(2^e ŝ): its delay is 2^e τ
    size, width = den.shape
    gc = np.full((size, max(width - 1, 1)), np.nan)
    pm = np.full_like(gc, np.nan)
    n_gc = np.zeros(size, dtype=np.int64)
    pc = np.full((size, width + 1), np.nan)
    gm = np.full_like(pc, np.nan)
    n_pc = np.zeros(size, dtype=np.int64)
    peaks = np.zeros((size, 6))
    counts = np.zeros((size, 3), dtype=np.int64)
    run_in_parts(_rational_kernel, size, num, den, delay_hat, skew, gc, pm, n_gc, pc, gm, n_pc,
                 peaks, counts, all_peaks, serial_below=PARALLEL_MIN_LOOPS)
    pc_total = n_pc.copy()
    delayed = np.flatnonzero(delay > 0.0)
    if delayed.size:
        d_pc, d_gm, d_count, d_total, d_peaks, d_counts, d_status = _delayed.analyse(
            num, den, delay_hat, delayed, gc, n_gc, pc, gm, n_pc, skew, crossover_floor)
        if np.any(d_status):
            first = int(np.flatnonzero(d_status)[0])
            member = int(delayed[first])
            where = f"delay {delay[member]:g} s" + (f" on member {member}" if loop.is_batched else "")
            if d_status[first] == _delayed.TOO_MANY_CROSSINGS:
                raise invalid_value(
                    "loop", f"at most {_delayed.MAX_CROSSINGS:,} phase crossovers above "
                    f"crossover_floor = {crossover_floor:g} (raise the floor to list fewer)",
                    f"{int(d_count[first]):,} of them with {where}")
            raise invalid_value(
                "loop", "a delay the peak search can resolve: the sensitivity peaks of this "
                f"delayed loop need more than {_delayed._MAX_SAMPLES:,} frequency samples", where)
        if d_pc.shape[1] > pc.shape[1]:
            pad = d_pc.shape[1] - pc.shape[1]
            pc = np.pad(pc, ((0, 0), (0, pad)), constant_values=np.nan)
            gm = np.pad(gm, ((0, 0), (0, pad)), constant_values=np.nan)
        pc[delayed, :d_pc.shape[1]] = d_pc
        gm[delayed, :d_gm.shape[1]] = d_gm
        n_pc[delayed] = d_count
        pc_total[delayed] = d_total
        peaks[delayed] = d_peaks
        counts[delayed, :2] = d_counts
    # back from ŝ to s: frequencies times 2^e (exact)
    scale = exponent[:, None]
    gc = np.ldexp(gc, scale)
    pc = np.ldexp(pc, scale)
    peaks[:, 1::2] = np.ldexp(peaks[:, 1::2], scale)
    lead = np.argmax(den != 0.0, axis=1)
    rows = np.arange(size)
    high_frequency_gain = np.abs(num[rows, lead] / den[rows, lead])
    return _assemble(loop, skew, delay, gc, pm, n_gc, pc, gm, n_pc, pc_total, peaks, counts,
                     high_frequency_gain)


def disk_margin(loop: TransferFunction, skew: float = 0.0) -> DiskMargin | list[DiskMargin]:
    """The disk margin of L for skew σ (Seiler, Packard & Gahinet, IEEE CSM 2020).

    α_max = 1/sup_ω|S(jω) + (σ−1)/2| for a stable closed loop, 0 otherwise.

    Parameters
    ----------
    loop : TransferFunction
        The open loop L (single or batch), as for :func:`loop_margins`.
    skew : float, optional
        Skew σ in [−1, 1] (0: balanced, −1 and 1 the gain-decrease and -increase disks).

    Returns
    -------
    DiskMargin or list of DiskMargin
        One per loop of a batch.

    Raises
    ------
    InvalidValueError
        A skew outside [−1, 1], or a loop :func:`loop_margins` refuses.
    """
    result = loop_margins(loop, skew=skew)
    if isinstance(result, LoopMargins):
        return result.disk
    return [result[i].disk for i in range(len(result))]


def _checked_skew(skew) -> float:
    return real_number("skew", skew, lambda v: -1.0 <= v <= 1.0, "a number in [-1, 1]")


def _assemble(loop, skew, delay, gc, pm, n_gc, pc, gm, n_pc, pc_total, peaks, counts,
              high_frequency_gain):
    """Summaries from the per-crossover arrays, vectorized over the batch."""
    size = gc.shape[0]
    unstable, axis, posed = counts[:, 0], counts[:, 1], counts[:, 2].astype(bool)
    stable = (unstable == 0) & (axis == 0) & posed
    with np.errstate(invalid="ignore", divide="ignore"):
        above = np.where(gm > 1.0, gm, np.inf)
        upper_index = np.argmin(above, axis=1)
        gain_margin = above[np.arange(size), upper_index]
        below = np.where(gm < 1.0, gm, -np.inf)
        lower_index = np.argmax(below, axis=1)
        gain_margin_lower = np.maximum(below[np.arange(size), lower_index], 0.0)
        rows = np.arange(size)
        gm_freq = np.where(np.isfinite(gain_margin), pc[rows, upper_index], np.nan)
        gml_freq = np.where(gain_margin_lower > 0.0, pc[rows, lower_index], np.nan)
        abs_pm = np.where(np.isnan(pm), np.inf, np.abs(pm))
        pm_index = np.argmin(abs_pm, axis=1)
        has_gc = n_gc > 0
        phase_margin = np.where(has_gc, pm[rows, pm_index], np.inf)
        pm_freq = np.where(has_gc, gc[rows, pm_index], np.nan)
        delays = np.where(np.isnan(pm), np.inf, np.deg2rad(np.mod(pm, 360.0)) / gc)
        dm_index = np.argmin(delays, axis=1)
        delay_margin = np.where(has_gc, delays[rows, dm_index], np.inf)
        dm_freq = np.where(has_gc, gc[rows, dm_index], np.nan)
        # |L(∞)| >= 1: any delay makes the characteristic equation of neutral type with
        # roots on or to the right of the axis far out (|L(∞) e^{-jωτ}| >= 1 keeps 1 + L
        # from a zero-free neighbourhood of the axis): no delay is tolerated
        neutral = high_frequency_gain >= 1.0
        dm_freq = np.where(neutral, np.inf, dm_freq)
        delay_margin = np.where(stable & ~neutral, delay_margin, 0.0)
        gain_margin_db = 20.0 * np.log10(gain_margin)
        alpha = np.where(stable, 1.0 / peaks[:, 4], 0.0)
        # reserves: how far from instability (0 when the closed loop is not stable)
        phase_reserve = np.where(stable, np.abs(phase_margin), 0.0)
        reserve_up = np.where(stable, gain_margin_db, 0.0)
        reserve_down = np.where(stable, -20.0 * np.log10(gain_margin_lower), 0.0)
    low, high = disk_gain_interval(alpha, skew)
    disk_pm = disk_phase_margin_deg(alpha, skew)
    disk_gm_db = disk_gain_margin_db(alpha, skew)
    batch = LoopMarginsBatch(
        phase_reserve_deg=phase_reserve, gain_reserve_db=np.minimum(reserve_up, reserve_down),
        gain_reserve_up_db=reserve_up, gain_reserve_down_db=reserve_down,
        gain_margin=gain_margin, gain_margin_db=gain_margin_db,
        gain_margin_frequency_rad_s=gm_freq, gain_margin_lower=gain_margin_lower,
        gain_margin_lower_frequency_rad_s=gml_freq, phase_margin_deg=phase_margin,
        phase_margin_frequency_rad_s=pm_freq, delay_margin_s=delay_margin,
        delay_margin_frequency_rad_s=dm_freq, peak_sensitivity=peaks[:, 0],
        peak_sensitivity_frequency_rad_s=peaks[:, 1], peak_complementary_sensitivity=peaks[:, 2],
        peak_complementary_sensitivity_frequency_rad_s=peaks[:, 3], disk_margin=alpha,
        disk_margin_skew=np.full(size, skew), disk_margin_frequency_rad_s=peaks[:, 5],
        disk_gain_margin_db=disk_gm_db, disk_gain_interval_low=low, disk_gain_interval_high=high,
        disk_phase_margin_deg=disk_pm, closed_loop_stable=stable,
        closed_loop_unstable_poles=unstable, closed_loop_axis_poles=axis, well_posed=posed,
        high_frequency_gain=high_frequency_gain, phase_crossover_count=pc_total, delay_s=delay,
        gain_crossovers_padded=gc, phase_margins_padded=pm, gain_crossovers_stored=n_gc,
        phase_crossovers_padded=pc, gain_margins_padded=gm, phase_crossovers_stored=n_pc)
    return batch if loop.is_batched else batch[0]
