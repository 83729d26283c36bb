"""The compiled analysis of rational loops, on balanced polynomials (``_poly.balance``):
crossovers, phase at each, peaks of |S|, |T| and the disk's |S + c|, stability; and the
peak gain and Hurwitz test other layers use (see the package docstring for the method)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _poly
from .._threads import run_in_parts
from ..lti import TransferFunction, as_transfer_function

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
    Without ``all_peaks`` the peak of T is left NaN.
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
    sr, si = _poly.split_on_imaginary_axis((1.0 + c) * den[b] + c * num[b])
    value, x = _peak(sr, si, _poly.squared_magnitude(sr, si), cr, ci, c_sq)
    peaks[b, 4] = math.sqrt(value)
    peaks[b, 5] = math.sqrt(x)
    if not all_peaks:
        peaks[b, 2] = math.nan
        peaks[b, 3] = math.nan
        return
    value, x = _peak(nr, ni, n_sq, cr, ci, c_sq)
    peaks[b, 2] = math.sqrt(value)
    peaks[b, 3] = math.sqrt(x)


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

