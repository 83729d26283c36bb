"""Delayed loops N/D·e^{-sτ}: phase crossovers, Nyquist stability and refined peaks.

A delay leaves |L| and so the gain crossovers unchanged (margins.py finds them). The phase
θ(ω) = ∠N − ∠D − ωτ is followed continuously from the roots of N and D; its stationary
points are the roots of a polynomial in x = ω², so between them θ is monotone and each level
−180° − k·360° it passes is crossed exactly once: bracketed, then refined by Brent's method.
Crossings are searched up to the frequency beyond which |L| stays below a floor.

The peaks of |S|, |T| and |S + c| are bracketed on a sample that turns the loop by at most
2° between points — a bound on the phase's total variation, Σ|Δ∠(jω − r)| + τΔω, computed
exactly per root, so it holds for any damping — and each interval where the slope of the
squared magnitude changes from + to − is refined to machine precision by Brent's method on
that slope (analytic, from N, N', D, D').

Everything per loop runs in one compiled, parallel kernel over the batch (``analyse``);
each member's figures depend on its own (trimmed) coefficients only, so a member of a batch
gets the same bits as the loop analysed alone.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import _poly

_EPS = 2.220446049250313e-16
_STEP_RAD = math.radians(2.0)  # largest turn of the loop between two peak samples
_MAX_SAMPLES = 1e6             # the sample step is never finer than band / 1e6
# a loop that stays above |L| = 1 as ω → ∞ (impossible when strictly proper)
_IMPROPER = -(1 << 40)

# Below this many delayed loops a batch runs on one thread: starting the parallel region
# costs more than the loops when the cores are busy (milliseconds on a shared machine).
PARALLEL_MIN_LOOPS = 128

# objective kinds of _brent
_PHASE = 0
_SLOPE = 1


# ---------------------------------------------------------------------------------------
# per-loop pieces (compiled)
# ---------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _trimmed(descending):
    """Drop leading zero coefficients (keeps one entry)."""
    first = 0
    while first < descending.shape[0] - 1 and descending[first] == 0.0:
        first += 1
    return descending[first:]


@njit(cache=True, error_model="numpy")
def _split_roots(roots, tiny):
    """Roots off the origin (within ``tiny`` of the axis snapped onto it) and how many
    lie at the origin."""
    re = np.empty(roots.shape[0])
    im = np.empty(roots.shape[0])
    n = 0
    at_origin = 0
    for r in roots:
        if abs(r) <= tiny:
            at_origin += 1
            continue
        re[n] = 0.0 if abs(r.real) <= tiny else r.real
        im[n] = r.imag
        n += 1
    return re[:n], im[:n], at_origin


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
def _phase(omega, zr, zi, pr, pi_, gain_angle, origin_order, delay):
    """θ(ω) = ∠N(jω) − ∠D(jω) − ωτ, continuous in ω (a pole on the imaginary axis makes
    it jump by −180° there: the Nyquist contour's detour around it; roots at the origin
    contribute a constant ±90° for ω > 0)."""
    return (gain_angle + _angle_sum(omega, zr, zi) - _angle_sum(omega, pr, pi_)
            - origin_order * math.pi / 2 - omega * delay)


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
        return _phase(omega, zr, zi, pr, pi_, gain_angle, origin_order, delay) - level
    value, d_omega = _response(num, den, delay, omega)
    return _closed_loop_slope(value, d_omega, alpha, beta)


@njit(cache=True, error_model="numpy")
def _brent(kind, xa, xb, level, alpha, beta, num, den, delay, zr, zi, pr, pi_, gain_angle,
           origin_order):
    """Brent's root of the objective in [xa, xb] (opposite signs or a zero at an end),
    as scipy's brentq with xtol = 1e-300, rtol = 4ε."""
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
    return xcur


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
def _append(buffer, count, value):
    """buffer[count] = value, doubling the buffer when full; returns the buffer."""
    if count == buffer.shape[0]:
        grown = np.empty(2 * buffer.shape[0])
        grown[:count] = buffer
        buffer = grown
    buffer[count] = value
    return buffer


@njit(cache=True, error_model="numpy")
def _phase_crossings(num, den, delay, zr, zi, pr, pi_, gain_angle, origin_order, axis,
                     omega_max):
    """Every ω in (0, omega_max] with θ(ω) = −180° − k·360°, sorted."""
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
    breaks = np.empty(stationary.shape[0] + axis.shape[0] + 2)
    n_breaks = 0
    breaks[n_breaks] = 0.0
    n_breaks += 1
    for x in stationary:
        w = math.sqrt(x)
        if w < omega_max:
            breaks[n_breaks] = w
            n_breaks += 1
    for w in axis:
        if w < omega_max:
            breaks[n_breaks] = w
            n_breaks += 1
    breaks[n_breaks] = omega_max
    n_breaks += 1
    breaks = np.unique(breaks[:n_breaks])
    crossings = np.empty(8)
    count = 0
    for p in range(breaks.shape[0] - 1):
        a, b = breaks[p], breaks[p + 1]
        nudge = 1e-12 * max(b, 1.0)
        lo = a + nudge if a == 0.0 or _contains(axis, a) else a
        hi = b - nudge if _contains(axis, b) else b
        if hi <= lo:
            continue
        theta_lo = _phase(lo, zr, zi, pr, pi_, gain_angle, origin_order, delay)
        theta_hi = _phase(hi, zr, zi, pr, pi_, gain_angle, origin_order, delay)
        k_first = math.ceil((min(theta_lo, theta_hi) + math.pi) / (2 * math.pi))
        k_last = math.floor((max(theta_lo, theta_hi) + math.pi) / (2 * math.pi))
        for k in range(k_first, k_last + 1):
            level = -math.pi + 2 * math.pi * k
            if a == 0.0 and abs(level - theta_lo) < 1e-9:
                continue  # L(0) < 0: the ω = 0 crossing, kept from the rational analysis
            w = _brent(_PHASE, lo, hi, level, 0.0, 0.0, num, den, delay, zr, zi, pr, pi_,
                       gain_angle, origin_order)
            crossings = _append(crossings, count, w)
            count += 1
    return np.sort(crossings[:count])


@njit(cache=True, error_model="numpy")
def _nyquist_unstable_count(num, den, pr, pi_, base, origin_order, gain_angle, zr, zi,
                            delay, gain_crossovers):
    """Closed-loop RHP poles Z = P − (counter-clockwise encirclements of −1).

    The curve meets the ray (−∞, −1) only where |L| > 1. On an arc of the contour where
    |L| > 1 throughout, its net counter-clockwise crossings of the ray equal the change
    of ⌊(θ − π)/2π⌋ between the arc's ends, whatever θ does in between. Negative
    frequencies mirror positive ones (θ(−ω) = 2c − θ(ω)), so an arc off the origin counts
    twice and the arc through ω = 0 (with its detour around origin poles) once, from
    2c − θ(ω₁) to θ(ω₁).
    """
    open_loop_rhp = 0
    for i in range(pr.shape[0]):
        if pr[i] > 1e-12 * (1.0 + math.hypot(pr[i], pi_[i])):
            open_loop_rhp += 1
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
        theta_b = _phase(gain_crossovers[i], zr, zi, pr, pi_, gain_angle, origin_order, delay)
        if i == 0:
            encircle += (math.floor((theta_b - math.pi) / two_pi)
                         - math.floor((2 * base - theta_b - math.pi) / two_pi))
        else:
            theta_a = _phase(a, zr, zi, pr, pi_, gain_angle, origin_order, delay)
            encircle += 2 * (math.floor((theta_b - math.pi) / two_pi)
                             - math.floor((theta_a - math.pi) / two_pi))
    return open_loop_rhp - encircle


@njit(cache=True, error_model="numpy")
def _turn(w, span, delay, step_re, step_im, n_roots):
    """An upper bound on the total variation of the phase over [w, w + span].

    Each factor's angle atan((ω − b)/a) (a = |Re r| > 0, b = Im r) is monotone, and
    atan u − atan v = atan((u − v)/(1 + uv)) <= (u − v)/(1 + uv) while 1 + uv > 0, so it
    turns by at most span·a/(a² + y₀y₁), y = ω − b at the two ends (inf when a² + y₀y₁ <= 0:
    the step then passes the root by a lot); the delay turns by τ·span.
    """
    turn = delay * span
    for i in range(n_roots):
        y0 = w - step_im[i]
        denominator = step_re[i] * step_re[i] + y0 * (y0 + span)
        if denominator <= 0.0:
            return math.inf
        turn += span * step_re[i] / denominator
    return turn


@njit(cache=True, error_model="numpy")
def _sampled_peaks(num, den, delay, zr, zi, pr, pi_, origin_order, omega_max, skew, out):
    """Peaks (|S|, ω, |T|, ω, |S + c|, ω) of a delayed loop into ``out``.

    The sample runs from ω = 0 (from 1e-4 of the smallest root or 1/τ when L has poles at
    the origin; L(0) is then taken as its limit) to the band edge where |L| stays below
    the crossover floor for good. Each step turns the loop by at most 2° (``_turn`` bounds
    the total variation of the phase, whatever the damping of the roots). Wherever the slope of |F|² goes from + to − between two
    samples the local peak is refined by Brent's method on the slope. Beyond the band
    |S| <= 1/(1 − floor); the limit ω → ∞ is a candidate too.
    """
    c = 0.5 * (skew - 1.0)
    alphas = (1.0, 0.0, 1.0 + c)
    betas = (0.0, 1.0, c)
    limits = (1.0, 0.0, abs(1.0 + c))
    # the roots that turn: off the axis (an axis root only jumps, at one frequency)
    n_roots = 0
    smallest = 1.0 / delay
    step_re = np.empty(zr.shape[0] + pr.shape[0])
    step_im = np.empty(zr.shape[0] + pr.shape[0])
    for i in range(zr.shape[0] + pr.shape[0]):
        re = zr[i] if i < zr.shape[0] else pr[i - zr.shape[0]]
        im = zi[i] if i < zr.shape[0] else pi_[i - zr.shape[0]]
        smallest = min(smallest, math.hypot(re, im))
        if re != 0.0:
            step_re[n_roots] = abs(re)
            step_im[n_roots] = im
            n_roots += 1
    low = 1e-4 * smallest
    high = max(omega_max, 10.0 * low)
    min_step = high / _MAX_SAMPLES

    best = np.empty(3)
    best_w = np.empty(3)
    slope = np.empty(3)
    if origin_order > 0:
        # L(0) = ∞: F(0) = β as a limit; the sample starts just above 0
        for j in range(3):
            best[j] = betas[j] * betas[j]
            best_w[j] = 0.0
        w = low
    else:
        for j in range(3):
            best[j] = -1.0
            best_w[j] = 0.0
        w = 0.0
    value, d_omega = _response(num, den, delay, w)
    for j in range(3):
        v = _closed_loop_value(value, alphas[j], betas[j]) ** 2
        if v > best[j]:
            best[j], best_w[j] = v, w
        slope[j] = _closed_loop_slope(value, d_omega, alphas[j], betas[j])
    while w < high:
        # a step of at most 2° (see _turn): from the local rate, shortened until the bound
        # passes, then lengthened once when the bound left much of the budget unused
        rate = delay
        for i in range(n_roots):
            y = w - step_im[i]
            rate += step_re[i] / (step_re[i] * step_re[i] + y * y)
        h = max(_STEP_RAD / rate, min_step)
        turn = _turn(w, min(w + h, high) - w, delay, step_re, step_im, n_roots)
        tries = 0
        while turn > _STEP_RAD and h > min_step:
            shorter = h * 0.9 * _STEP_RAD / turn if tries < 3 and math.isfinite(turn) else 0.5 * h
            h = max(shorter, min_step)
            turn = _turn(w, min(w + h, high) - w, delay, step_re, step_im, n_roots)
            tries += 1
        if turn < 0.9 * _STEP_RAD and w + h < high:
            longer = h * 0.95 * _STEP_RAD / turn
            if _turn(w, min(w + longer, high) - w, delay, step_re, step_im, n_roots) <= _STEP_RAD:
                h = longer
        w_next = min(w + h, high)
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
            if slope[j] > 0.0 and s_next < 0.0:
                peak_w = _brent(_SLOPE, w, w_next, 0.0, alphas[j], betas[j], num, den, delay,
                                zr, zi, pr, pi_, 0.0, 0)
                peak_value, _ = _response(num, den, delay, peak_w)
                v = _closed_loop_value(peak_value, alphas[j], betas[j]) ** 2
                if v > best[j]:
                    best[j], best_w[j] = v, peak_w
            slope[j] = s_next
        w = w_next
    for j in range(3):
        best[j] = math.sqrt(max(best[j], 0.0))
    for j in range(3):
        # the limit ω → ∞ (|L| → 0): |S| → 1, |T| → 0, |S + c| → |1 + c|
        if limits[j] > best[j]:
            best[j], best_w[j] = limits[j], math.inf
        out[2 * j] = best[j]
        out[2 * j + 1] = best_w[j]


@njit(cache=True, error_model="numpy")
def _member(k, num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor, out_pc, out_gm,
            out_count, out_peaks, out_unstable):
    """Row k of the outputs: the delayed-loop figures of member rows[k] of the stack. Its
    phase crossovers are merged with the rational ω = 0 crossing; at most out_pc.shape[1]
    are stored, and their full count in out_count."""
    capacity = out_pc.shape[1]
    b = rows[k]
    tau = delay[b]
    n_desc = _trimmed(num[b])
    d_desc = _trimmed(den[b])
    # complex input: numba's roots of a real vector refuses complex roots
    zeros = np.roots(n_desc.astype(np.complex128))
    poles = np.roots(d_desc.astype(np.complex128))
    largest = 0.0
    for r in zeros:
        largest = max(largest, abs(r))
    for r in poles:
        largest = max(largest, abs(r))
    tiny = 1e-10 * (1.0 + largest)
    zr, zi, z_origin = _split_roots(zeros, tiny)
    pr, pi_, p_origin = _split_roots(poles, tiny)
    origin_order = p_origin - z_origin
    gain_angle = math.pi if n_desc[0] / d_desc[0] < 0 else 0.0
    base = gain_angle + _angle_sum(0.0, zr, zi) - _angle_sum(0.0, pr, pi_)
    n_axis = 0
    axis = np.empty(pr.shape[0])
    for i in range(pr.shape[0]):
        if pr[i] == 0.0 and pi_[i] > 0.0 and not _contains(axis[:n_axis], pi_[i]):
            axis[n_axis] = pi_[i]
            n_axis += 1
    axis = np.sort(axis[:n_axis])
    # beyond the last root of |N|² − floor²|D|², |L| < floor for good (strictly proper)
    nr, ni = _poly.split_on_imaginary_axis(n_desc)
    dr, di = _poly.split_on_imaginary_axis(d_desc)
    band = _poly.positive_roots(_poly.poly_combine(
        _poly.squared_magnitude(nr, ni), 1.0, _poly.squared_magnitude(dr, di), -floor * floor))
    omega_max = math.sqrt(band[band.shape[0] - 1]) if band.shape[0] > 0 else 0.0

    crossings = _phase_crossings(n_desc, d_desc, tau, zr, zi, pr, pi_, gain_angle,
                                 origin_order, axis, omega_max)
    count = 0
    # the ω = 0 crossing (if any) is the rational kernel's; the delay does not move it
    if n_pc[b] > 0 and pc[b, 0] == 0.0:
        if count < capacity:
            out_pc[k, count] = 0.0
            out_gm[k, count] = gm[b, 0]
        count += 1
    for w in crossings:
        if count < capacity:
            out_pc[k, count] = w
            out_gm[k, count] = 1.0 / _magnitude(n_desc, d_desc, w)
        count += 1
    out_count[k] = count
    out_unstable[k] = _nyquist_unstable_count(n_desc, d_desc, pr, pi_, base, origin_order,
                                              gain_angle, zr, zi, tau, gc[b, :n_gc[b]])
    _sampled_peaks(n_desc, d_desc, tau, zr, zi, pr, pi_, origin_order, omega_max, skew,
                   out_peaks[k])


@njit(cache=True, parallel=True, error_model="numpy")
def _kernel(num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor, out_pc, out_gm,
            out_count, out_peaks, out_unstable):
    """``_member`` for every row, in parallel."""
    for k in prange(rows.shape[0]):
        _member(k, num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor, out_pc, out_gm,
                out_count, out_peaks, out_unstable)


@njit(cache=True, error_model="numpy")
def _kernel_serial(num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor, out_pc, out_gm,
                   out_count, out_peaks, out_unstable):
    """``_member`` for every row on one thread (the same per-loop code, so the same bits)."""
    for k in range(rows.shape[0]):
        _member(k, num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor, out_pc, out_gm,
                out_count, out_peaks, out_unstable)


# ---------------------------------------------------------------------------------------
# entry point
# ---------------------------------------------------------------------------------------
def analyse(num, den, delay, rows, gc, n_gc, pc, gm, n_pc, skew, floor):
    """Phase crossovers (with 1/|L|), peaks (|S|, ω, |T|, ω, |S + c|, ω) and closed-loop
    right-half-plane pole counts of the members ``rows`` of a stack of delayed loops.

    ``gc``/``n_gc`` and ``pc``/``gm``/``n_pc`` are the rational kernel's gain crossovers and
    phase crossovers (its ω = 0 crossing is kept). Returns padded crossover and gain margin
    arrays (one row per member of ``rows``, NaN beyond its count), the counts, the peaks
    and the pole counts.
    """
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    size = rows.shape[0]
    capacity = pc.shape[1]
    out_pc = np.full((size, capacity), np.nan)
    out_gm = np.full((size, capacity), np.nan)
    out_count = np.zeros(size, dtype=np.int64)
    out_peaks = np.zeros((size, 6))
    out_unstable = np.zeros(size, dtype=np.int64)
    args = (num, den, delay)
    tail = (gc, n_gc, pc, gm, n_pc, float(skew), float(floor))
    kernel = _kernel if size >= PARALLEL_MIN_LOOPS else _kernel_serial
    kernel(*args, rows, *tail, out_pc, out_gm, out_count, out_peaks, out_unstable)
    overflow = np.flatnonzero(out_count > capacity)
    if overflow.size:
        # more crossings than the first guess: redo those members with room for all (the
        # same computation, so the same bits)
        wide = int(out_count[overflow].max())
        again_pc = np.full((overflow.size, wide), np.nan)
        again_gm = np.full((overflow.size, wide), np.nan)
        _kernel_serial(*args, rows[overflow], *tail, again_pc, again_gm, np.zeros(overflow.size, np.int64),
                np.zeros((overflow.size, 6)), np.zeros(overflow.size, np.int64))
        out_pc = np.pad(out_pc, ((0, 0), (0, wide - capacity)), constant_values=np.nan)
        out_gm = np.pad(out_gm, ((0, 0), (0, wide - capacity)), constant_values=np.nan)
        out_pc[overflow] = again_pc
        out_gm[overflow] = again_gm
    if np.any(out_unstable == _IMPROPER):
        raise AssertionError("a strictly proper loop cannot stay above |L| = 1 as ω → ∞")
    return out_pc, out_gm, out_count, out_peaks, out_unstable
