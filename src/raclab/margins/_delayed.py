"""Delayed loops N/D·e^{-sτ}: phase crossovers, Nyquist stability and peaks over the axis.

The loops arrive balanced (``_poly.balance``: s = 2^e·ŝ, so the delay is 2^e·τ) and their
gain crossovers found (margins.py; a delay leaves |L| unchanged).

* Phase. θ(ω) = ∠N − ∠D − ωτ is evaluated as the principal angle of N(jω)·conj D(jω),
  exact to rounding, put on the continuous branch given by the sum of the roots' angles
  (the roots are only accurate to their conditioning, far better than the half turn the
  branch needs). Poles and zeros on the axis are those that ``_poly.half_plane_counts``
  counts there, and the contour passes them on the right.
* Phase crossovers. The stationary points of θ are the roots of a polynomial in x = ω², so
  between them (and the axis roots) θ is monotone and each level −180° − k·360° it passes
  is crossed exactly once: bracketed, then refined by Brent's method. They are listed
  while |L| >= a floor (a delay makes them endless).
* Stability. Nyquist: the net encirclements of −1 are counted from θ on the arcs where
  |L| > 1, against the open-loop right-half-plane poles (counted exactly).
* Peaks of |S|, |T| and |S + c|. Where |L| is small or large all three are bounded by |L|
  alone (|S| <= 1/(1 − |L|), ...). So only the band lo <= |L| <= hi can hold a value above
  the best found, and the band is widened (by factors of 8) until it holds every value
  the rest of the axis could exceed the best with, or |L| reaches 1e-12 or 1e12. The band's
  intervals are exact (roots of |N|² − ℓ²|D|²) and sampled with steps of at most 2° of
  turn of every factor of L (a step is at most 2°·(distance to every root) and 2°/τ), so
  that L runs on an almost straight segment and |F| has at most one interior maximum per
  step; each one, found by the sign of the analytic slope of |F|², is refined by Brent's
  method to machine precision.

Everything per loop runs in one compiled, parallel kernel over the batch (``analyse``);
each member's figures depend on its own (trimmed) coefficients only, so a member of a batch
gets the same bits as the loop analysed alone.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _poly
from .._threads import run_in_parts

_EPS = 2.220446049250313e-16
_STEP = math.radians(2.0)       # largest turn of a factor of L between two peak samples
_MAX_SAMPLES = 2_000_000        # per loop: beyond it the delay is too long for its dynamics
_LEVEL_LIMIT = 1e12             # the band of |L| never goes beyond [1e-12, 1e12]
_BAND_START = 2.0               # the first band is [1/2, 2]; each widening multiplies by 8
_BAND_GROWTH = 8.0
# a loop that stays above |L| = 1 as ω → ∞ (impossible when strictly proper)
_IMPROPER = -(1 << 40)
# analyse's status codes
TOO_MANY_SAMPLES = 1
TOO_MANY_CROSSINGS = 2
LISTED_CROSSINGS = 10_000       # phase crossovers listed (the lowest) when there are more
MAX_CROSSINGS = 1_000_000       # located when the cut list cannot prove the gain margins

# Below this many delayed loops a batch runs on the calling thread: handing parts to other
# threads costs more than the loops when the cores are busy (see _threads.run_in_parts).
PARALLEL_MIN_LOOPS = 128

# objective kinds of _brent
_PHASE = 0
_SLOPE = 1


# ---------------------------------------------------------------------------------------
# roots and the continuous phase
# ---------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _roots(descending):
    """(re, im, count at the origin, count in the right half-plane) of a polynomial's roots,
    those nearest the axis put on it as many as ``_poly.half_plane_counts`` counts there, so
    that the contour's detours agree with the exact open-loop count."""
    degree = descending.shape[0] - 1
    at_origin = 0
    while at_origin < degree and descending[degree - at_origin] == 0.0:
        at_origin += 1
    core = descending[:degree + 1 - at_origin]
    if core.shape[0] <= 1:
        return np.empty(0), np.empty(0), at_origin, 0
    # complex input: numba's roots of a real vector refuses complex roots
    roots = np.roots(core.astype(np.complex128))
    rhp, axis, _ = _poly.half_plane_counts(core)
    re = roots.real.copy()
    im = roots.imag.copy()
    closeness = np.abs(re) / np.abs(roots)
    order = np.argsort(closeness)
    for j in order[:axis]:
        re[j] = 0.0
    return re, im, at_origin, rhp


@njit(cache=True, error_model="numpy")
def _angle_sum(omega, re, im):
    """Σ ∠(jω − r), each factor on a branch continuous in ω.

    A left-half-plane root turns (jω − r) through the right half-plane, where atan2 is
    continuous; a right-half-plane root turns it through the left half-plane, so its
    branch is π − atan2(ω − Im r, Re r). A root on the axis is passed on its right (the
    Nyquist detour): its angle jumps by +π at ω = Im r.
    """
    total = 0.0
    for i in range(re.shape[0]):
        y = omega - im[i]
        if re[i] > 0.0:
            total += math.pi - math.atan2(y, re[i])
        else:
            total += math.atan2(y, -re[i] if re[i] < 0.0 else 0.0)
    return total


@njit(cache=True, error_model="numpy")
def _horner(descending, s):
    """P(s) and P'(s) for highest-first real coefficients at complex s."""
    value = 0j
    slope = 0j
    for c in descending:
        slope = slope * s + value
        value = value * s + c
    return value, slope


@njit(cache=True, error_model="numpy")
def _phase(omega, num, den, zr, zi, pr, pi_, gain_angle, origin_order, delay):
    """θ(ω) = ∠N(jω) − ∠D(jω) − ωτ, continuous in ω (a pole on the imaginary axis makes
    it jump by −180° there: the Nyquist contour's detour around it; roots at the origin
    contribute a constant ±90° for ω > 0). The value is the exact principal angle on the
    branch the roots' angles give."""
    branch = (gain_angle + _angle_sum(omega, zr, zi) - _angle_sum(omega, pr, pi_)
              - origin_order * math.pi / 2)
    s = complex(0.0, omega)
    n, _ = _horner(num, s)
    d, _ = _horner(den, s)
    v = n * d.conjugate()
    if v.real != 0.0 or v.imag != 0.0:
        principal = math.atan2(v.imag, v.real)
        turns = round((branch - principal) / (2.0 * math.pi))
        # within rounding of an axis root the two can sit on either side of its jump (a
        # half turn apart): the roots' branch is the continuous one there
        if abs(branch - principal - 2.0 * math.pi * turns) < 0.5 * math.pi:
            branch = principal + 2.0 * math.pi * turns
    return branch - omega * delay


@njit(cache=True, error_model="numpy")
def _div(a, b):
    """a / b for complex numbers, inf (nan for 0/0) where b = 0 as numpy gives, instead of
    numba's ZeroDivisionError."""
    if b.real == 0.0 and b.imag == 0.0:
        if a.real == 0.0 and a.imag == 0.0:
            return complex(math.nan, math.nan)
        return complex(math.inf, 0.0)
    return a / b


@njit(cache=True, error_model="numpy")
def _magnitude(num, den, omega):
    """|L(jω)| (the delay does not change it)."""
    s = complex(0.0, omega)
    n, _ = _horner(num, s)
    d, _ = _horner(den, s)
    return abs(_div(n, d))


@njit(cache=True, error_model="numpy")
def _response(num, den, delay, omega):
    """L(jω) and dL/dω."""
    s = complex(0.0, omega)
    n, dn = _horner(num, s)
    d, dd = _horner(den, s)
    rotation = complex(math.cos(omega * delay), -math.sin(omega * delay))
    ratio = _div(n, d)
    value = ratio * rotation
    d_ds = (_div(dn * d - n * dd, d * d) - delay * ratio) * rotation
    return value, 1j * d_ds


@njit(cache=True, error_model="numpy")
def _closed_loop_value(value, alpha, beta):
    """|(α + βL)/(1 + L)|: |S| for (1, 0), |T| for (0, 1), |S + c| for (1 + c, c)."""
    return abs(_div(alpha + beta * value, 1.0 + value))


@njit(cache=True, error_model="numpy")
def _closed_loop_slope(value, d_omega, alpha, beta):
    """½ d/dω |F|² for F = (α + βL)/(1 + L): Re(conj F · (β − α) L'/(1 + L)²)."""
    one = 1.0 + value
    f = _div(alpha + beta * value, one)
    df = _div((beta - alpha) * d_omega, one * one)
    return (f.conjugate() * df).real


@njit(cache=True, error_model="numpy")
def _objective(kind, omega, level, alpha, beta, num, den, delay, zr, zi, pr, pi_,
               gain_angle, origin_order):
    if kind == _PHASE:
        return _phase(omega, num, den, zr, zi, pr, pi_, gain_angle, origin_order, delay) - level
    value, d_omega = _response(num, den, delay, omega)
    return _closed_loop_slope(value, d_omega, alpha, beta)


@njit(cache=True, error_model="numpy")
def _brent(kind, xa, xb, level, alpha, beta, num, den, delay, zr, zi, pr, pi_, gain_angle,
           origin_order):
    """Brent's root of the objective in [xa, xb] (0 <= xa < xb, opposite signs or a zero at
    an end), as scipy's brentq with xtol = 1e-300, rtol = 4ε. Should it not have converged
    after 100 iterations, bisection on the bit patterns (``_poly``'s ordinal midpoint)
    finishes the bracket to adjacent doubles: the result is never unconverged."""
    xtol = 1e-300
    rtol = 4.0 * _EPS
    xpre, xcur = xa, xb
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    fpre = _objective(kind, xpre, level, alpha, beta, num, den, delay, zr, zi, pr, pi_,
                      gain_angle, origin_order)
    fcur = _objective(kind, xcur, level, alpha, beta, num, den, delay, zr, zi, pr, pi_,
                      gain_angle, origin_order)
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    for _ in range(100):
        if fpre != 0.0 and fcur != 0.0 and (fpre < 0.0) != (fcur < 0.0):
            xblk = xpre
            fblk = fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = 0.5 * (xtol + rtol * abs(xcur))
        sbis = 0.5 * (xblk - xcur)
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)  # secant
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0.0 else -delta
        fcur = _objective(kind, xcur, level, alpha, beta, num, den, delay, zr, zi, pr, pi_,
                          gain_angle, origin_order)
    if fcur == 0.0:
        return xcur
    if (fpre < 0.0) != (fcur < 0.0):
        xblk, fblk = xpre, fpre
    lo, hi, f_lo = (xcur, xblk, fcur) if xcur < xblk else (xblk, xcur, fblk)
    scratch = np.empty(2)
    while _poly.ulps_between(lo, hi, scratch) > 1:
        mid = _poly.ordinal_midpoint(lo, hi, scratch)
        f_mid = _objective(kind, mid, level, alpha, beta, num, den, delay, zr, zi, pr, pi_,
                           gain_angle, origin_order)
        if f_mid == 0.0:
            return mid
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return lo


# ---------------------------------------------------------------------------------------
# phase crossovers and the Nyquist count
# ---------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _phase_rate_numerator(real, imag):
    """R·d(ωI)/dω − ωI·dR/dω as a polynomial in x (with d/dω = 2ω d/dx)."""
    d_real = _poly.poly_derivative(real, real.shape[0] - 1)
    d_imag = _poly.poly_derivative(imag, imag.shape[0] - 1)
    first = _poly.poly_mul(real, imag)
    cross = _poly.poly_combine(_poly.poly_mul(real, d_imag), 1.0, _poly.poly_mul(imag, d_real), -1.0)
    out = np.zeros(max(first.shape[0], cross.shape[0] + 1))
    out[:first.shape[0]] += first
    out[1:cross.shape[0] + 1] += 2.0 * cross
    return out


@njit(cache=True, error_model="numpy")
def _contains(values, x):
    for v in values:
        if v == x:
            return True
    return False


@njit(cache=True, error_model="numpy")
def _phase_crossings(num, den, delay, zr, zi, pr, pi_, gain_angle, origin_order, axis,
                     floor_edges, floor, limit):
    """The lowest ``limit`` frequencies ω > 0 where θ(ω) = −180° − k·360° and |L| >= floor,
    sorted, and how many such crossings there are in all.

    ``floor_edges`` are the ω where |L| = floor, sorted: the pieces between them, the
    stationary points of θ and the axis roots are monotone in θ and each above or below
    the floor throughout, so the crossings of a piece are counted from its ends' phases
    before any is located.
    """
    nr, ni = _poly.split_on_imaginary_axis(num)
    dr, di = _poly.split_on_imaginary_axis(den)
    n_sq = _poly.squared_magnitude(nr, ni)
    d_sq = _poly.squared_magnitude(dr, di)
    # stationary points of θ: g_N|D|² − g_D|N|² − τ|N|²|D|² = 0, g = R·d(ωI)/dω − ωI·dR/dω
    g_n = _phase_rate_numerator(nr, ni)
    g_d = _phase_rate_numerator(dr, di)
    rate = _poly.poly_combine(_poly.poly_combine(_poly.poly_mul(g_n, d_sq), 1.0,
                                                 _poly.poly_mul(g_d, n_sq), -1.0), 1.0,
                              _poly.poly_mul(n_sq, d_sq), -delay)
    nonzero = False
    for c in rate:
        if c != 0.0:
            nonzero = True
    stationary = _poly.positive_roots(rate) if nonzero else np.empty(0)
    omega_max = floor_edges[floor_edges.shape[0] - 1] if floor_edges.shape[0] > 0 else 0.0
    breaks = np.empty(stationary.shape[0] + axis.shape[0] + floor_edges.shape[0] + 1)
    n_breaks = 0
    breaks[n_breaks] = 0.0
    n_breaks += 1
    for x in stationary:
        w = math.sqrt(x)
        # |D|² has a double root at an axis pole, so θ is stationary there too: that break
        # is the axis root's (which the pieces keep clear of)
        near_axis = False
        for pole in axis:
            near_axis = near_axis or abs(w - pole) <= 1e-9 * pole
        if w < omega_max and not near_axis:
            breaks[n_breaks] = w
            n_breaks += 1
    for w in axis:
        if w < omega_max:
            breaks[n_breaks] = w
            n_breaks += 1
    for w in floor_edges:
        breaks[n_breaks] = w
        n_breaks += 1
    breaks = np.unique(breaks[:n_breaks])
    # each monotone piece above the floor: its ends and the levels −π + 2πk it passes
    pieces = breaks.shape[0] - 1
    ends = np.zeros((pieces, 2))
    levels = np.zeros((pieces, 2), dtype=np.int64)
    rising = np.zeros(pieces, dtype=np.bool_)
    total = 0
    for p in range(pieces):
        a, b = breaks[p], breaks[p + 1]
        levels[p, 0], levels[p, 1] = 1, 0  # none, unless found below
        middle = 0.5 * b if a == 0.0 else math.sqrt(a) * math.sqrt(b)
        if _magnitude(num, den, middle) < floor:
            continue
        nudge = 1e-12 * b
        lo = a + nudge if a == 0.0 or _contains(axis, a) else a
        hi = b - nudge if _contains(axis, b) else b
        if hi <= lo:
            continue
        ends[p, 0], ends[p, 1] = lo, hi
        theta_lo = _phase(lo, num, den, zr, zi, pr, pi_, gain_angle, origin_order, delay)
        theta_hi = _phase(hi, num, den, zr, zi, pr, pi_, gain_angle, origin_order, delay)
        rising[p] = theta_hi > theta_lo
        first = math.ceil((min(theta_lo, theta_hi) + math.pi) / (2 * math.pi))
        last = math.floor((max(theta_lo, theta_hi) + math.pi) / (2 * math.pi))
        if a == 0.0 and first <= last:
            # L(0) < 0: the ω = 0 crossing, kept from the rational analysis
            edge = first if rising[p] else last
            if abs(-math.pi + 2 * math.pi * edge - theta_lo) < 1e-9:
                if rising[p]:
                    first += 1
                else:
                    last -= 1
        levels[p, 0], levels[p, 1] = first, last
        total += max(last - first + 1, 0)
    crossings = np.empty(min(total, limit))
    count = 0
    for p in range(pieces):
        n_levels = levels[p, 1] - levels[p, 0] + 1
        for i in range(n_levels):
            if count == crossings.shape[0]:
                break
            # in the order of increasing ω along the piece
            k = levels[p, 0] + i if rising[p] else levels[p, 1] - i
            crossings[count] = _brent(_PHASE, ends[p, 0], ends[p, 1], -math.pi + 2 * math.pi * k,
                                      0.0, 0.0, num, den, delay, zr, zi, pr, pi_, gain_angle,
                                      origin_order)
            count += 1
    return np.sort(crossings[:count]), total


@njit(cache=True, error_model="numpy")
def _sup_beyond(num, den, axis, omega):
    """sup of |L(jω')| over ω' >= ω (exact: the largest of its value at ω and at the
    stationary points of |N|²/|D|² beyond; inf with an axis pole beyond)."""
    for pole in axis:
        if pole >= omega:
            return math.inf
    nr, ni = _poly.split_on_imaginary_axis(num)
    dr, di = _poly.split_on_imaginary_axis(den)
    n_sq = _poly.squared_magnitude(nr, ni)
    d_sq = _poly.squared_magnitude(dr, di)
    dn = _poly.trimmed_degree(n_sq)
    dd = _poly.trimmed_degree(d_sq)
    stationary = _poly.poly_combine(
        _poly.poly_mul(_poly.poly_derivative(n_sq, dn), d_sq[:dd + 1]), 1.0,
        _poly.poly_mul(n_sq[:dn + 1], _poly.poly_derivative(d_sq, dd)), -1.0)
    best = _magnitude(num, den, omega)
    for x in _poly.positive_roots(stationary):
        if x > omega * omega:
            best = max(best, _magnitude(num, den, math.sqrt(x)))
    return best


@njit(cache=True, error_model="numpy")
def _nyquist_unstable_count(num, den, open_loop_rhp, base, origin_order, gain_angle, zr, zi,
                            pr, pi_, delay, gain_crossovers):
    """Closed-loop RHP poles Z = P − (counter-clockwise encirclements of −1).

    The curve meets the ray (−∞, −1) only where |L| > 1. On an arc of the contour where
    |L| > 1 throughout, its net counter-clockwise crossings of the ray equal the change
    of ⌊(θ − π)/2π⌋ between the arc's ends, whatever θ does in between. Negative
    frequencies mirror positive ones (θ(−ω) = 2c − θ(ω)), so an arc off the origin counts
    twice and the arc through ω = 0 (with its detour around origin poles) once, from
    2c − θ(ω₁) to θ(ω₁).
    """
    two_pi = 2 * math.pi
    n = gain_crossovers.shape[0]
    encircle = 0
    for i in range(n + 1):
        a = 0.0 if i == 0 else gain_crossovers[i - 1]
        if i == 0 and origin_order > 0:
            outside = True
        else:
            probe = 0.5 * (a + gain_crossovers[i]) if i < n else 2.0 * a + 1.0
            outside = _magnitude(num, den, probe) > 1.0
        if not outside:
            continue
        if i == n:
            return _IMPROPER
        theta_b = _phase(gain_crossovers[i], num, den, zr, zi, pr, pi_, gain_angle,
                         origin_order, delay)
        if i == 0:
            encircle += (math.floor((theta_b - math.pi) / two_pi)
                         - math.floor((2 * base - theta_b - math.pi) / two_pi))
        else:
            theta_a = _phase(a, num, den, zr, zi, pr, pi_, gain_angle, origin_order, delay)
            encircle += 2 * (math.floor((theta_b - math.pi) / two_pi)
                             - math.floor((theta_a - math.pi) / two_pi))
    return open_loop_rhp - encircle


@njit(cache=True, error_model="numpy")
def _axis_poles(num, den, zr, zi, pr, pi_, gain_angle, origin_order, delay, gain_crossovers):
    """Closed-loop poles on the axis, and the lowest frequency of one (inf if none):
    L(0) = −1, or θ = −180° at a gain crossover (the curve passes through −1), each to
    rounding."""
    count = 0
    where = math.inf
    if origin_order == 0:
        n0, _ = _horner(num, 0j)
        d0, _ = _horner(den, 0j)
        value = (n0 / d0).real
        if abs(1.0 + value) <= 64.0 * _EPS * (1.0 + abs(value)):
            count += 1
            where = 0.0
    for w in gain_crossovers:
        theta = _phase(w, num, den, zr, zi, pr, pi_, gain_angle, origin_order, delay)
        off = (theta + math.pi) % (2.0 * math.pi)
        off = min(off, 2.0 * math.pi - off)
        if off <= 64.0 * _EPS * (1.0 + abs(theta)):
            count += 2
            where = min(where, w)
    return count, where


# ---------------------------------------------------------------------------------------
# peaks of |S|, |T| and |S + c| over the whole axis
# ---------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _step(w, delay, step_re, step_im):
    """A step from ω = w over which no factor of L turns by more than 2°: at most 2°/τ and
    2°·(1 − 2°) times the distance from jw to every root (the distance from jw to a root
    shrinks by at most the step along it)."""
    nearest = math.inf
    for i in range(step_re.shape[0]):
        nearest = min(nearest, math.hypot(step_re[i], w - step_im[i]))
    h = _STEP * (1.0 - _STEP) * nearest
    if delay > 0.0:
        h = min(h, _STEP / delay)
    return h


@njit(cache=True, error_model="numpy")
def _sweep(a, b, num, den, delay, step_re, step_im, alphas, betas, best, best_w):
    """Sample [a, b], keeping the largest |F_j|² (squared values) in ``best``; returns the
    number of samples. A sign change + → − of the slope between two samples is refined by
    Brent's method on the slope."""
    if (b - a) * delay > _STEP * _MAX_SAMPLES:
        # no step exceeds 2°/τ: more samples than allowed, so none is taken (the analysis
        # is refused at once rather than after _MAX_SAMPLES of them)
        return _MAX_SAMPLES + 1
    slopes = np.empty(3)
    value, d_omega = _response(num, den, delay, a)
    for j in range(3):
        v = _closed_loop_value(value, alphas[j], betas[j]) ** 2
        if v > best[j]:
            best[j], best_w[j] = v, a
        slopes[j] = _closed_loop_slope(value, d_omega, alphas[j], betas[j])
    w = a
    left = a
    if a == 0.0:
        # |F|² is even in ω, so its slope at 0 is 0: read the sign just above instead
        left = 1e-9 * min(b, _step(0.0, delay, step_re, step_im))
        value, d_omega = _response(num, den, delay, left)
        for j in range(3):
            slopes[j] = _closed_loop_slope(value, d_omega, alphas[j], betas[j])
    samples = 1
    while w < b:
        w_next = w + max(_step(w, delay, step_re, step_im), 1e-9 * (b - w))
        if not w < w_next < b:
            w_next = b  # the last step, or one below the rounding of w
        value, d_omega = _response(num, den, delay, w_next)
        one = 1.0 + value
        inverse = _div(1.0 + 0j, one)
        d_inverse = d_omega * inverse * inverse
        for j in range(3):
            f = (alphas[j] + betas[j] * value) * inverse
            v = f.real * f.real + f.imag * f.imag
            s_next = (f.conjugate() * ((betas[j] - alphas[j]) * d_inverse)).real
            if v > best[j]:
                best[j], best_w[j] = v, w_next
            if slopes[j] > 0.0 and s_next < 0.0:
                peak_w = _brent(_SLOPE, left, w_next, 0.0, alphas[j], betas[j], num, den,
                                delay, step_re, step_im, step_re, step_im, 0.0, 0)
                peak_value, _ = _response(num, den, delay, peak_w)
                v = _closed_loop_value(peak_value, alphas[j], betas[j]) ** 2
                if v > best[j]:
                    best[j], best_w[j] = v, peak_w
            slopes[j] = s_next
        w = w_next
        left = w
        samples += 1
        if samples > _MAX_SAMPLES:
            break
    return samples


@njit(cache=True, error_model="numpy")
def _level_roots(n_sq, d_sq, level):
    """The positive ω where |L| = level."""
    x = _poly.positive_roots(_poly.poly_combine(n_sq, 1.0, d_sq, -level * level))
    return np.sqrt(x)


@njit(cache=True, error_model="numpy")
def _needed_band(best, a_c, b_c):
    """The levels of |L| outside which none of |S|, |T|, |S + c| can exceed ``best``
    (squared values): |S| <= 1/|1 − ℓ|, |T| <= ℓ/|1 − ℓ|, |S + c| <= (|1+c| + |c|ℓ)/|1 − ℓ|
    at |L| = ℓ."""
    big_s = math.sqrt(best[0])
    big_t = math.sqrt(best[1])
    big_c = math.sqrt(best[2])
    if not (big_s < math.inf and big_t < math.inf and big_c < math.inf):
        return 1.0, 1.0  # a sample on a closed-loop pole: nothing can exceed it
    low = min(max(0.0, 1.0 - 1.0 / big_s) if big_s > 0.0 else 0.0,
              big_t / (big_t + 1.0),
              max(0.0, (big_c - a_c) / (big_c + b_c)) if big_c + b_c > 0.0 else 0.0)
    high = max(1.0 + 1.0 / big_s if big_s > 0.0 else math.inf,
               big_t / (big_t - 1.0) if big_t > 1.0 else math.inf,
               (a_c + big_c) / (big_c - b_c) if big_c > b_c else math.inf)
    return max(low, 1.0 / _LEVEL_LIMIT), min(high, _LEVEL_LIMIT)


@njit(cache=True, error_model="numpy")
def _sweep_band(low, high, old_low, old_high, edges, num, den, delay, step_re, step_im, alphas,
                betas, best, best_w):
    """Sample every interval of ω where low <= |L| <= high but not old_low < |L| < old_high
    (the band already sampled); ``edges`` are the ω where |L| meets one of those levels.
    Returns the number of samples."""
    edges = np.unique(np.concatenate((np.zeros(1), edges)))
    samples = 0
    # past the last edge |L| falls below every level for good (strictly proper)
    for i in range(edges.shape[0] - 1):
        a, b = edges[i], edges[i + 1]
        middle = 0.5 * b if a == 0.0 else math.sqrt(a) * math.sqrt(b)
        level = _magnitude(num, den, middle)
        if low <= level <= high and not (old_low < level < old_high):
            samples += _sweep(a, b, num, den, delay, step_re, step_im, alphas, betas, best,
                              best_w)
    return samples


@njit(cache=True, error_model="numpy")
def _peaks(num, den, delay, step_re, step_im, origin_order, skew, out):
    """(|S|, ω, |T|, ω, |S + c|, ω) of a delayed loop into ``out``; returns the number of
    samples taken."""
    c = 0.5 * (skew - 1.0)
    alphas = np.array([1.0, 0.0, 1.0 + c])
    betas = np.array([0.0, 1.0, c])
    nr, ni = _poly.split_on_imaginary_axis(num)
    dr, di = _poly.split_on_imaginary_axis(den)
    n_sq = _poly.squared_magnitude(nr, ni)
    d_sq = _poly.squared_magnitude(dr, di)
    # candidates: ω → ∞ (L → 0) and ω = 0 (L(0), or its limit ∞ with poles at the origin)
    at_infinity = np.array([1.0, 0.0, (1.0 + c) ** 2])
    if origin_order > 0:
        at_zero = np.array([0.0, 1.0, c * c])
    else:
        value, _ = _response(num, den, delay, 0.0)
        at_zero = np.array([_closed_loop_value(value, alphas[j], betas[j]) ** 2
                            for j in range(3)])
    best = np.maximum(at_zero, at_infinity)
    best_w = np.where(at_infinity > at_zero, math.inf, 0.0)
    # |L| stays below a level without crossings when it is below it at ω = 0
    bounded = origin_order <= 0
    low, high = 1.0 / _BAND_START, _BAND_START
    at_low = _level_roots(n_sq, d_sq, low)
    at_high = _level_roots(n_sq, d_sq, high)
    samples = _sweep_band(low, high, 1.0, 1.0, np.concatenate((at_low, at_high)), num, den,
                          delay, step_re, step_im, alphas, betas, best, best_w)
    while samples <= _MAX_SAMPLES:
        need_low, need_high = _needed_band(best, abs(1.0 + c), abs(c))
        if need_low >= low and need_high <= high:
            break
        new_low = min(low, max(need_low, low / _BAND_GROWTH))
        new_high = max(high, min(need_high, high * _BAND_GROWTH))
        new_at_low = _level_roots(n_sq, d_sq, new_low) if new_low < low else at_low
        if new_high > high and at_high.shape[0] == 0 and bounded and \
                _magnitude(num, den, 0.0) < high:
            # |L| < high on the whole axis: nothing above it to sample, however wide
            new_high = max(high, need_high)
            new_at_high = at_high
        else:
            new_at_high = _level_roots(n_sq, d_sq, new_high) if new_high > high else at_high
        edges = np.concatenate((new_at_low, new_at_high, at_low, at_high))
        samples += _sweep_band(new_low, new_high, low, high, edges, num, den, delay, step_re,
                               step_im, alphas, betas, best, best_w)
        low, high, at_low, at_high = new_low, new_high, new_at_low, new_at_high
    for j in range(3):
        value, omega = _poly.prefer_end_points(best[j], best_w[j], at_zero[j],
                                               at_infinity[j])
        out[2 * j] = math.sqrt(value)
        out[2 * j + 1] = omega
    return samples


# ---------------------------------------------------------------------------------------
# one loop, and the batch
# ---------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _member(k, num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor, out_pc, out_gm,
            out_count, out_total, out_peaks, out_counts, out_status):
    """Row k of the outputs: the delayed-loop figures of member rows[k] of the stack. Its
    phase crossovers are merged with the rational ω = 0 crossing; at most out_pc.shape[1]
    are stored, the number listed in out_count (at most LISTED_CROSSINGS, more where the
    cut list cannot prove the gain margins) and how many there are in out_total."""
    capacity = out_pc.shape[1]
    b = rows[k]
    tau = delay[b]
    # without leading zero coefficients (one is kept)
    n_desc = num[b][_poly.leading_index(num[b]):]
    d_desc = den[b][_poly.leading_index(den[b]):]
    zr, zi, z_origin, _ = _roots(n_desc)
    pr, pi_, p_origin, open_loop_rhp = _roots(d_desc)
    origin_order = p_origin - z_origin
    gain_angle = math.pi if n_desc[0] / d_desc[0] < 0 else 0.0
    base = gain_angle + _angle_sum(0.0, zr, zi) - _angle_sum(0.0, pr, pi_)
    # roots on the axis (ω > 0): the phase jumps there
    axis = np.empty(pr.shape[0] + zr.shape[0])
    n_axis = 0
    for i in range(pr.shape[0] + zr.shape[0]):
        re = pr[i] if i < pr.shape[0] else zr[i - pr.shape[0]]
        im = pi_[i] if i < pr.shape[0] else zi[i - pr.shape[0]]
        if re == 0.0 and im > 0.0 and not _contains(axis[:n_axis], im):
            axis[n_axis] = im
            n_axis += 1
    axis = np.sort(axis[:n_axis])
    # the ω where |L| = floor: beyond the last, |L| < floor for good (strictly proper)
    nr, ni = _poly.split_on_imaginary_axis(n_desc)
    dr, di = _poly.split_on_imaginary_axis(d_desc)
    floor_edges = np.sqrt(_poly.positive_roots(_poly.poly_combine(
        _poly.squared_magnitude(nr, ni), 1.0, _poly.squared_magnitude(dr, di), -floor * floor)))
    crossings, total = _phase_crossings(n_desc, d_desc, tau, zr, zi, pr, pi_, gain_angle,
                                        origin_order, axis, floor_edges, floor, LISTED_CROSSINGS)
    at_zero = n_pc[b] > 0 and pc[b, 0] == 0.0  # the rational kernel's ω = 0 crossing
    if total > crossings.shape[0]:
        # the list is cut: the gain margins it gives are exact only if no crossing beyond
        # its last one can give a factor nearer 1 (|L| there is at most its sup beyond)
        lowest_up = gm[b, 0] if at_zero and gm[b, 0] > 1.0 else math.inf
        for w in crossings:
            g = 1.0 / _magnitude(n_desc, d_desc, w)
            if g > 1.0:
                lowest_up = min(lowest_up, g)
        # beyond > 1 could add a factor below 1 nearer 1; 1/beyond < lowest_up one above
        beyond = _sup_beyond(n_desc, d_desc, axis, crossings[crossings.shape[0] - 1])
        if beyond > 1.0 or 1.0 / beyond < lowest_up:
            if total > MAX_CROSSINGS:
                out_status[k] = TOO_MANY_CROSSINGS
                out_count[k] = total
                return
            crossings, total = _phase_crossings(n_desc, d_desc, tau, zr, zi, pr, pi_,
                                                gain_angle, origin_order, axis, floor_edges,
                                                floor, total)
    count = 0
    if at_zero:
        if count < capacity:
            out_pc[k, count] = 0.0
            out_gm[k, count] = gm[b, 0]
        count += 1
    for w in crossings:
        if count < capacity:
            out_pc[k, count] = w
            out_gm[k, count] = 1.0 / _magnitude(n_desc, d_desc, w)
        count += 1
    out_total[k] = total + (1 if at_zero else 0)
    out_count[k] = count
    crossovers = gc[b, :n_gc[b]]
    out_counts[k, 0] = _nyquist_unstable_count(n_desc, d_desc, open_loop_rhp, base,
                                               origin_order, gain_angle, zr, zi, pr, pi_, tau,
                                               crossovers)
    axis_poles, axis_omega = _axis_poles(n_desc, d_desc, zr, zi, pr, pi_, gain_angle,
                                         origin_order, tau, crossovers)
    out_counts[k, 1] = axis_poles
    if axis_poles > 0:
        # 1 + L = 0 on the axis: |S|, |T| and |S + c| are unbounded there
        for j in range(3):
            out_peaks[k, 2 * j] = math.inf
            out_peaks[k, 2 * j + 1] = axis_omega
        return
    # every root steers the peak sample's steps, those at the origin and on the axis too
    step_re = np.concatenate((zr, pr, np.zeros(abs(origin_order))))
    step_im = np.concatenate((zi, pi_, np.zeros(abs(origin_order))))
    samples = _peaks(n_desc, d_desc, tau, step_re, step_im, origin_order, skew, out_peaks[k])
    out_status[k] = TOO_MANY_SAMPLES if samples > _MAX_SAMPLES else 0


@njit(cache=True, nogil=True, error_model="numpy")
def _kernel(first, last, num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor, out_pc,
            out_gm, out_count, out_total, out_peaks, out_counts, out_status):
    """``_member`` for rows ``first`` to ``last`` (a part: see _threads.run_in_parts)."""
    for k in range(first, last):
        _member(k, num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor, out_pc, out_gm,
                out_count, out_total, out_peaks, out_counts, out_status)


# ---------------------------------------------------------------------------------------
# entry point
# ---------------------------------------------------------------------------------------
def analyse(num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor):
    """Phase crossovers (with 1/|L|), peaks (|S|, ω, |T|, ω, |S + c|, ω) and closed-loop
    pole counts (right half-plane, imaginary axis) of the members ``rows`` of a stack of
    balanced delayed loops.

    ``gc``/``n_gc`` and ``pc``/``gm``/``n_pc`` are the rational kernel's gain crossovers and
    phase crossovers (its ω = 0 crossing is kept). Returns padded crossover and gain margin
    arrays (one row per member of ``rows``, NaN beyond its count), the counts listed and
    in all, the peaks,
    the pole counts and a status per member (0; TOO_MANY_CROSSINGS when more than
    MAX_CROSSINGS phase crossovers lie above the floor, none analysed further; or
    TOO_MANY_SAMPLES when the peak search gave up).
    """
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    size = rows.shape[0]
    capacity = pc.shape[1]
    out_pc = np.full((size, capacity), np.nan)
    out_gm = np.full((size, capacity), np.nan)
    out_count = np.zeros(size, dtype=np.int64)
    out_total = np.zeros(size, dtype=np.int64)
    out_peaks = np.zeros((size, 6))
    out_counts = np.zeros((size, 2), dtype=np.int64)
    out_status = np.zeros(size, dtype=np.int64)
    args = (num, den, delay)
    tail = (gc, n_gc, pc, gm, n_pc, float(skew), float(floor))
    run_in_parts(_kernel, size, *args, rows, *tail, out_pc, out_gm, out_count, out_total,
                 out_peaks, out_counts, out_status, serial_below=PARALLEL_MIN_LOOPS)
    overflow = np.flatnonzero((out_count > capacity) & (out_status == 0))
    if overflow.size:
        # more crossings than the first guess: redo those members with room for all (the
        # same computation, so the same bits)
        wide = int(out_count[overflow].max())
        again_pc = np.full((overflow.size, wide), np.nan)
        again_gm = np.full((overflow.size, wide), np.nan)
        run_in_parts(_kernel, overflow.size, *args, rows[overflow], *tail, again_pc, again_gm,
                     np.zeros(overflow.size, np.int64), np.zeros(overflow.size, np.int64),
                     np.zeros((overflow.size, 6)), np.zeros((overflow.size, 2), np.int64),
                     np.zeros(overflow.size, np.int64), serial_below=PARALLEL_MIN_LOOPS)
        out_pc = np.pad(out_pc, ((0, 0), (0, wide - capacity)), constant_values=np.nan)
        out_gm = np.pad(out_gm, ((0, 0), (0, wide - capacity)), constant_values=np.nan)
        out_pc[overflow] = again_pc
        out_gm[overflow] = again_gm
    if np.any(out_counts[:, 0] == _IMPROPER):
        raise AssertionError("a strictly proper loop cannot stay above |L| = 1 as ω → ∞")
    return out_pc, out_gm, out_count, out_total, out_peaks, out_counts, out_status
