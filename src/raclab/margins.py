"""Exact frozen-loop analysis: crossovers, margins, peaks, disk margin, stability.

Every number is a root or a peak, never read off a frequency grid. With L = N/D and
x = ω², write N(jω) = N_r(x) + jω·N_i(x) (same for D). Then

* gain crossovers:   |N|² − |D|² = 0                        (a polynomial in x)
* phase crossovers:  Im(N·conj D) = ω·(N_i D_r − N_r D_i) = 0 with Re(N·conj D) < 0
* peaks of |S|, |T| and |S + (σ−1)/2|: each is |A|²/|B|² with A, B polynomials, and its
  stationary points are the roots of (|A|²)'|B|² − |A|²(|B|²)' in x, plus x = 0 and ∞
* closed-loop stability: the Routh array of D + N.

All real roots are found by ``_poly.real_roots`` (no root is missed; see there), in one
compiled call for a whole batch of loops.

A delay e^{-sτ} leaves |L| and so the gain crossovers unchanged. Its phase crossovers are
found on the pieces between the stationary points of the continuous phase
θ(ω) = ∠N − ∠D − ωτ, which are again polynomial roots: θ is monotone on each piece, so
each level −180° − k·360° it passes is crossed exactly once there, bracketed and refined
by Brent's method. Crossovers are searched up to the frequency beyond which |L| stays
below ``crossover_floor`` (the gain margin of any later one exceeds 1/floor).
Closed-loop stability of a delayed loop comes from the Nyquist criterion: the net
encirclements of −1 are counted from the continuous phase on the arcs where |L| > 1,
and compared with the open-loop right-half-plane poles. Peaks of |S|, |T| and the disk
margin of a delayed loop are not polynomial; they are bracketed on a frequency sample
fine enough to turn the loop by at most 2° between points, and each local peak is then
refined to machine precision.

The delayed-loop parts live in ``_delayed.py``.

python-control's ``stability_margins`` gives the same phase margins for rational loops
but has no delay, no closed-loop stability and no disk margin by roots; hence this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
from numba import njit, prange

from . import _delayed, _poly
from .errors import invalid_type, invalid_value
from .lti import TransferFunction

__all__ = ["LoopMargins", "LoopMarginsBatch", "DiskMargin", "loop_margins", "disk_margin",
           "disk_gain_interval", "disk_gain_margin_db", "disk_phase_margin_deg", "peak_gain",
           "is_hurwitz"]

# |L| below which delayed-loop phase crossovers are not searched: a crossing there would
# give a gain margin above 60 dB, and a delay makes such crossings endless.
CROSSOVER_FLOOR = 1e-3


# ---------------------------------------------------------------------------------------
# compiled kernel for rational loops
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _peak(numerator_sq, denominator_sq):
    """sup over x >= 0 of A(x)/B(x) and the x where it occurs (inf for x → ∞).

    B must have no root on x > 0 (the caller checks: closed-loop poles on the axis).
    """
    da = _poly.trimmed_degree(numerator_sq)
    db = _poly.trimmed_degree(denominator_sq)
    best_x = 0.0
    b0 = denominator_sq[0]
    best = math.inf if b0 == 0.0 else numerator_sq[0] / b0
    if da > db:
        return math.inf, math.inf
    at_infinity = numerator_sq[db] / denominator_sq[db] if da == db else 0.0
    if at_infinity > best:
        best, best_x = at_infinity, math.inf
    stationary = _poly.poly_combine(
        _poly.poly_mul(_poly.poly_derivative(numerator_sq, da), denominator_sq[:db + 1]), 1.0,
        _poly.poly_mul(numerator_sq[:da + 1], _poly.poly_derivative(denominator_sq, db)), -1.0)
    for x in _poly.positive_roots(stationary):
        bx = _poly.poly_eval(denominator_sq, db, x)
        value = math.inf if bx == 0.0 else _poly.poly_eval(numerator_sq, da, x) / bx
        if value > best:
            best, best_x = value, x
    return best, best_x


@njit(cache=True)
def _routh_unstable_count(descending):
    """Right-half-plane roots of a polynomial by the Routh array; −1 if a pivot vanishes.

    A vanishing pivot means roots on or symmetric about the imaginary axis: the
    polynomial is then not Hurwitz, and the count is left to the caller.
    """
    first = 0
    while first < descending.shape[0] - 1 and descending[first] == 0.0:
        first += 1
    c = descending[first:]
    n = c.shape[0]
    if n == 1:
        return 0
    width = (n + 1) // 2
    upper = np.zeros(width + 1)
    lower = np.zeros(width + 1)
    for i in range(width):
        upper[i] = c[2 * i]
        if 2 * i + 1 < n:
            lower[i] = c[2 * i + 1]
    changes = 0
    previous = upper[0]
    for _ in range(n - 1):
        scale = 0.0
        for i in range(width):
            scale = max(scale, abs(lower[i]))
        pivot = lower[0]
        if scale == 0.0 or abs(pivot) <= 1e-13 * max(scale, abs(previous)):
            return -1
        if (pivot < 0.0) != (previous < 0.0):
            changes += 1
        nxt = np.zeros(width + 1)
        for i in range(width):
            nxt[i] = (pivot * upper[i + 1] - previous * lower[i + 1]) / pivot
        upper, lower = lower, nxt
        previous = pivot
    return changes


@njit(cache=True)
def _phase_deg(nr, ni, dr, di, x, omega, delay):
    """∠L(jω) in degrees (principal value, delay included)."""
    re = _poly.poly_eval(nr, nr.shape[0] - 1, x) * _poly.poly_eval(dr, dr.shape[0] - 1, x) \
        + x * _poly.poly_eval(ni, ni.shape[0] - 1, x) * _poly.poly_eval(di, di.shape[0] - 1, x)
    im = omega * (_poly.poly_eval(ni, ni.shape[0] - 1, x) * _poly.poly_eval(dr, dr.shape[0] - 1, x)
                  - _poly.poly_eval(nr, nr.shape[0] - 1, x) * _poly.poly_eval(di, di.shape[0] - 1, x))
    return math.degrees(math.atan2(im, re) - omega * delay)


# Below this many loops a batch runs on one thread: starting the parallel region costs far
# more than the loops when the cores are busy (milliseconds measured on a shared machine).
PARALLEL_MIN_LOOPS = 1024


@njit(cache=True)
def _value_and_slope(p, x):
    """p(x) and p'(x) for ascending coefficients p (Horner)."""
    value = 0.0
    slope = 0.0
    for i in range(p.shape[0] - 1, -1, -1):
        slope = slope * x + value
        value = value * x + p[i]
    return value, slope


@njit(cache=True)
def _polish(nr, ni, dr, di, x, gain):
    """Newton on the crossover condition evaluated from the parts R, I of N and D.

    The expanded polynomials (|N|² − |D|², or I_N R_D − R_N I_D) lose digits to cancellation
    when N ≈ D: their roots then meet |L| = 1 only to about 1e-7 (found by the random test
    against python-control). From the parts the condition is exact to rounding. Only small
    corrections that reduce the residual are taken, so a root never jumps to another one.
    """
    for _ in range(3):
        a, da = _value_and_slope(nr, x)
        b, db = _value_and_slope(ni, x)
        c, dc = _value_and_slope(dr, x)
        d, dd = _value_and_slope(di, x)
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
        a, _ = _value_and_slope(nr, trial)
        b, _ = _value_and_slope(ni, trial)
        c, _ = _value_and_slope(dr, trial)
        d, _ = _value_and_slope(di, trial)
        h_trial = (a * a + trial * b * b - c * c - trial * d * d) if gain else (b * c - a * d)
        if abs(h_trial) >= abs(h):
            return x
        x = trial
    return x


@njit(cache=True)
def _rational_member(b, num, den, delay, c, gc, pm, n_gc, pc, gm, n_pc, peaks, routh):
    """Fill row ``b`` of the per-loop arrays (num padded to den's width)."""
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
            gm[b, count] = math.sqrt(_poly.poly_eval(d_sq, d_sq.shape[0] - 1, x)
                                     / _poly.poly_eval(n_sq, n_sq.shape[0] - 1, x))
            count += 1
    n_pc[b] = count
    if delay[b] > 0.0:
        return  # peaks and stability of a delayed loop are _delayed.analyse's
    # peaks of |S|, |T| and |S + c|
    char = den[b] + num[b]
    cr, ci = _poly.split_on_imaginary_axis(char)
    c_sq = _poly.squared_magnitude(cr, ci)
    routh[b] = _routh_unstable_count(char)
    axis = _poly.positive_roots(c_sq) if routh[b] < 0 else np.empty(0)
    if axis.shape[0] > 0 or c_sq[0] == 0.0:
        # closed-loop poles on the imaginary axis: |S| and |T| are unbounded there
        x = axis[0] if axis.shape[0] > 0 else 0.0
        for j in range(3):
            peaks[b, 2 * j] = math.inf
            peaks[b, 2 * j + 1] = math.sqrt(x)
        return
    value, x = _peak(d_sq, c_sq)
    peaks[b, 0] = math.sqrt(value)
    peaks[b, 1] = math.sqrt(x)
    value, x = _peak(n_sq, c_sq)
    peaks[b, 2] = math.sqrt(value)
    peaks[b, 3] = math.sqrt(x)
    shifted = (1.0 + c) * den[b] + c * num[b]
    sr, si = _poly.split_on_imaginary_axis(shifted)
    value, x = _peak(_poly.squared_magnitude(sr, si), c_sq)
    peaks[b, 4] = math.sqrt(value)
    peaks[b, 5] = math.sqrt(x)


@njit(cache=True, parallel=True)
def _rational_kernel(num, den, delay, skew, gc, pm, n_gc, pc, gm, n_pc, peaks, routh):
    """Fill the per-loop arrays for a stack of loops, in parallel."""
    c = 0.5 * (skew - 1.0)
    for b in prange(num.shape[0]):
        _rational_member(b, num, den, delay, c, gc, pm, n_gc, pc, gm, n_pc, peaks, routh)


@njit(cache=True)
def _rational_kernel_serial(num, den, delay, skew, gc, pm, n_gc, pc, gm, n_pc, peaks, routh):
    """``_rational_kernel`` on one thread (the same per-loop code, so the same bits)."""
    c = 0.5 * (skew - 1.0)
    for b in range(num.shape[0]):
        _rational_member(b, num, den, delay, c, gc, pm, n_gc, pc, gm, n_pc, peaks, routh)


@njit(cache=True, parallel=True)
def _peak_gain_kernel(num, den, out):
    """sup_ω |N(jω)/D(jω)| and its frequency for each row."""
    for b in prange(num.shape[0]):
        nr, ni = _poly.split_on_imaginary_axis(num[b])
        dr, di = _poly.split_on_imaginary_axis(den[b])
        n_sq = _poly.squared_magnitude(nr, ni)
        d_sq = _poly.squared_magnitude(dr, di)
        axis = _poly.positive_roots(d_sq) if _routh_unstable_count(den[b]) < 0 else np.empty(0)
        if axis.shape[0] > 0 or d_sq[0] == 0.0:
            out[b, 0] = math.inf
            out[b, 1] = math.sqrt(axis[0]) if axis.shape[0] > 0 else 0.0
            continue
        value, x = _peak(n_sq, d_sq)
        out[b, 0] = math.sqrt(value)
        out[b, 1] = math.sqrt(x)


def peak_gain(system: TransferFunction) -> tuple[np.ndarray | float, np.ndarray | float]:
    """sup_ω |G(jω)| and the frequency where it occurs, as exact peaks.

    A delay does not change |G(jω)|, so it is ignored. Poles on the imaginary axis give
    an infinite peak at their frequency. Arrays for a batch.
    """
    if not isinstance(system, TransferFunction):
        raise invalid_type("system", "a raclab.TransferFunction", system)
    num, den = system.stacked()
    out = np.zeros((num.shape[0], 2))
    _peak_gain_kernel(num, den, out)
    if system.is_batched:
        return out[:, 0], out[:, 1]
    return float(out[0, 0]), float(out[0, 1])


@njit(cache=True, parallel=True)
def _hurwitz_kernel(den, out):
    for b in prange(den.shape[0]):
        out[b] = _routh_unstable_count(den[b]) == 0


def is_hurwitz(system: TransferFunction):
    """True where every pole of ``system`` lies in the open left half-plane (Routh)."""
    if not isinstance(system, TransferFunction):
        raise invalid_type("system", "a raclab.TransferFunction", system)
    den = np.ascontiguousarray(system.stacked()[1])
    out = np.zeros(den.shape[0], dtype=np.bool_)
    _hurwitz_kernel(den, out)
    return out if system.is_batched else bool(out[0])


# ---------------------------------------------------------------------------------------
# result types
# ---------------------------------------------------------------------------------------
def _disk_intercepts(alpha, skew: float):
    """Real-axis intercepts of the disk D(α, σ): γ_min and γ_max (negative past α(1+σ) = 2)."""
    alpha = np.asarray(alpha, dtype=float)
    low = (2.0 - alpha * (1.0 - skew)) / (2.0 + alpha * (1.0 + skew))
    with np.errstate(divide="ignore", invalid="ignore"):
        high = (2.0 + alpha * (1.0 - skew)) / (2.0 - alpha * (1.0 + skew))
    return low, high


def disk_gain_interval(alpha, skew: float = 0.0):
    """Gain factors [γ_min, γ_max] the disk D(α, σ) allows (Seiler, Packard & Gahinet 2020).

    γ_min = (2 − α(1−σ))/(2 + α(1+σ)), γ_max = (2 + α(1−σ))/(2 − α(1+σ)), inf once
    α(1+σ) >= 2. Works elementwise on arrays of α.
    """
    low, high = _disk_intercepts(alpha, skew)
    high = np.where(2.0 - np.asarray(alpha) * (1.0 + skew) > 0.0, high, np.inf)
    return _maybe_scalar(np.maximum(low, 0.0)), _maybe_scalar(high)


def disk_gain_margin_db(alpha, skew: float = 0.0):
    """The gain variation guaranteed both ways: min(1/γ_min, γ_max) in dB.

    The convention of python-control's ``disk_margins``; equal to 20·log10 γ_max when
    balanced.
    """
    low, high = (np.asarray(v) for v in disk_gain_interval(alpha, skew))
    with np.errstate(divide="ignore"):
        return _maybe_scalar(20.0 * np.log10(np.minimum(1.0 / low, high)))


def disk_phase_margin_deg(alpha, skew: float = 0.0):
    """Phase variation the disk allows: where its boundary meets the unit circle.

    With the intercepts γ_min, γ_max of the boundary circle, cos φ = (1 + γ_min·γ_max)/
    (γ_min + γ_max) (γ_min for the half-plane α(1+σ) = 2; past it the disk is the outside
    of a circle and the same formula holds with γ_max < 0); 2·atan(α/2) when balanced.
    Clipped to [0°, 180°]. Works elementwise on arrays of α.
    """
    low, high = _disk_intercepts(alpha, skew)
    with np.errstate(divide="ignore", invalid="ignore"):
        cosine = np.where(np.isinf(high), low, (1.0 + low * high) / (low + high))
    phase = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    return _maybe_scalar(np.where(np.asarray(alpha) > 0.0, phase, 0.0))


def _maybe_scalar(array: np.ndarray):
    return float(array) if array.ndim == 0 else array


@dataclass(frozen=True)
class DiskMargin:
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


@dataclass(frozen=True)
class LoopMargins:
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
        Every ω >= 0 where L(jω) lies on the negative real axis, sorted.
    gain_margins : ndarray
        1/|L| at each phase crossover.
    gain_margin, gain_margin_db, gain_margin_frequency_rad_s
        Smallest factor > 1 by which the gain may grow (inf if none), in dB, and where.
    gain_margin_lower, gain_margin_lower_frequency_rad_s
        Largest factor < 1 to which the gain may shrink (0 if none), and where.
    phase_margin_deg, phase_margin_frequency_rad_s
        The phase margin of smallest magnitude, as python-control and MATLAB report it.
    delay_margin_s, delay_margin_frequency_rad_s
        Smallest extra delay that destabilizes: min_i (PM_i mod 360°)/ω_i over all gain
        crossovers.
    peak_sensitivity, peak_sensitivity_frequency_rad_s
        Ms = sup|S(jω)|, S = 1/(1+L).
    peak_complementary_sensitivity, peak_complementary_sensitivity_frequency_rad_s
        Mt = sup|T(jω)|, T = L/(1+L).
    disk_margin, disk_margin_skew, disk_margin_frequency_rad_s, disk_gain_margin_db,
    disk_gain_interval, disk_phase_margin_deg
        The disk margin α for skew σ and the gain and phase variations it guarantees:
        the interval [γ_min, γ_max], min(1/γ_min, γ_max) in dB, and the phase.
    closed_loop_stable : bool
        All closed-loop poles in the open left half-plane.
    closed_loop_unstable_poles : int
        How many closed-loop poles lie in the closed right half-plane.
    delay_s : float
        The loop's own delay.
    """

    gain_crossovers_rad_s: np.ndarray
    phase_margins_deg: np.ndarray
    phase_crossovers_rad_s: np.ndarray
    gain_margins: np.ndarray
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
    delay_s: float = 0.0

    @property
    def gain_margin_lower_db(self) -> float:
        return -math.inf if self.gain_margin_lower == 0.0 else 20.0 * math.log10(self.gain_margin_lower)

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

        state = "stable" if self.closed_loop_stable else "UNSTABLE (figures are crossings)"
        return table(self.to_dict(), caption=f"LoopMargins: closed loop {state}")

    def plot(self, loop: TransferFunction, *, kind: str = "bode", ax=None):
        """Draw ``loop`` (the L these margins are of) annotated with them: ``kind="bode"``
        (:func:`raclab.plotting.bode`) or ``"nyquist"`` (:func:`raclab.plotting.nyquist`)."""
        from . import plotting

        if kind == "bode":
            return plotting.bode(loop, margins=self, ax=ax)
        if kind == "nyquist":
            return plotting.nyquist(loop, margins=self, ax=ax)
        raise invalid_value("kind", "'bode' or 'nyquist'", kind)


_SCALARS = [f.name for f in fields(LoopMargins)
            if f.name not in ("gain_crossovers_rad_s", "phase_margins_deg",
                              "phase_crossovers_rad_s", "gain_margins", "disk_gain_interval")]


@dataclass(frozen=True)
class LoopMarginsBatch:
    """``loop_margins`` of a batch: every scalar field of LoopMargins as an array.

    The per-crossover fields are ragged; they are held padded (with a count per loop)
    and handed out per loop by ``batch[i]`` or as lists by the properties below.
    """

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
    delay_s: np.ndarray
    gain_crossovers_padded: np.ndarray = field(repr=False)
    phase_margins_padded: np.ndarray = field(repr=False)
    gain_crossover_count: np.ndarray = field(repr=False)
    phase_crossovers_padded: np.ndarray = field(repr=False)
    gain_margins_padded: np.ndarray = field(repr=False)
    phase_crossover_count: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return self.gain_margin.shape[0]

    def __getitem__(self, index: int) -> LoopMargins:
        n_gc = int(self.gain_crossover_count[index])
        n_pc = int(self.phase_crossover_count[index])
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
        return _ragged(self.gain_crossovers_padded, self.gain_crossover_count)

    @property
    def phase_margins_deg(self) -> list[np.ndarray]:
        return _ragged(self.phase_margins_padded, self.gain_crossover_count)

    @property
    def phase_crossovers_rad_s(self) -> list[np.ndarray]:
        return _ragged(self.phase_crossovers_padded, self.phase_crossover_count)

    @property
    def gain_margins(self) -> list[np.ndarray]:
        return _ragged(self.gain_margins_padded, self.phase_crossover_count)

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

    def plot(self, x=None, *, xlabel: str = "loop", requirements=None, ax=None):
        """PM, GM, delay margin and Ms against ``x`` (one value per loop, e.g. the gain k):
        :func:`raclab.plotting.margin_family`."""
        from . import plotting

        return plotting.margin_family(self, x, xlabel=xlabel, requirements=requirements, ax=ax)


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
        ``LoopMarginsBatch`` computed in one compiled call.
    skew : float, optional
        Skew σ in [−1, 1] of the disk margin (0: balanced).
    crossover_floor : float, optional
        Delayed loops only: phase crossovers are searched where |L| >= this floor.

    Returns
    -------
    LoopMargins or LoopMarginsBatch
    """
    if not isinstance(loop, TransferFunction):
        raise invalid_type("loop", "a raclab.TransferFunction", loop)
    skew = _checked_skew(skew)
    if not (isinstance(crossover_floor, (int, float)) and 0.0 < crossover_floor < 1.0):
        raise invalid_value("crossover_floor", "a number in (0, 1)", crossover_floor)
    if loop.has_delay and not loop.is_strictly_proper:
        raise invalid_value("loop", "a strictly proper loop when it has a delay (a delayed "
                            "biproper loop is of neutral type, outside this analysis)", loop)
    num, den = loop.stacked()
    delay = np.array(loop._delay)
    size, width = den.shape
    gc = np.full((size, max(width - 1, 1)), np.nan)
    pm = np.full_like(gc, np.nan)
    n_gc = np.zeros(size, dtype=np.int64)
    pc = np.full((size, width + 1), np.nan)
    gm = np.full_like(pc, np.nan)
    n_pc = np.zeros(size, dtype=np.int64)
    peaks = np.zeros((size, 6))
    routh = np.zeros(size, dtype=np.int64)
    kernel = _rational_kernel if size >= PARALLEL_MIN_LOOPS else _rational_kernel_serial
    kernel(num, den, delay, skew, gc, pm, n_gc, pc, gm, n_pc, peaks, routh)

    unstable = routh.copy()
    for b in np.flatnonzero(routh < 0):
        # A vanishing Routh pivot: not Hurwitz (roots on, or mirrored about, the axis).
        # Count the closed-right-half-plane roots, axis roots within rounding included.
        roots = np.roots(_poly.trim_leading_zeros(den[b] + num[b]))
        on_or_right = roots.real >= -1e-9 * (1.0 + np.abs(roots))
        unstable[b] = max(1, int(np.sum(on_or_right)))
    delayed = np.flatnonzero(delay > 0.0)
    if delayed.size:
        d_pc, d_gm, d_count, d_peaks, d_unstable = _delayed.analyse(
            num, den, delay, delayed, gc, n_gc, pc, gm, n_pc, skew, crossover_floor)
        if d_pc.shape[1] > pc.shape[1]:
            pad = d_pc.shape[1] - pc.shape[1]
            pc = np.pad(pc, ((0, 0), (0, pad)), constant_values=np.nan)
            gm = np.pad(gm, ((0, 0), (0, pad)), constant_values=np.nan)
        pc[delayed, :d_pc.shape[1]] = d_pc
        gm[delayed, :d_gm.shape[1]] = d_gm
        n_pc[delayed] = d_count
        peaks[delayed] = d_peaks
        unstable[delayed] = d_unstable
    return _assemble(loop, skew, delay, gc, pm, n_gc, pc, gm, n_pc, peaks, unstable)


def disk_margin(loop: TransferFunction, skew: float = 0.0) -> DiskMargin | list[DiskMargin]:
    """The disk margin of L for skew σ (Seiler, Packard & Gahinet, IEEE CSM 2020).

    α_max = 1/sup_ω|S(jω) + (σ−1)/2| for a stable closed loop, 0 otherwise.
    """
    result = loop_margins(loop, skew=skew)
    if isinstance(result, LoopMargins):
        return result.disk
    return [result[i].disk for i in range(len(result))]


def _checked_skew(skew) -> float:
    if isinstance(skew, bool) or not isinstance(skew, (int, float, np.floating)):
        raise invalid_type("skew", "a number in [-1, 1]", skew)
    if not -1.0 <= float(skew) <= 1.0:
        raise invalid_value("skew", "a number in [-1, 1]", skew)
    return float(skew)


def _assemble(loop, skew, delay, gc, pm, n_gc, pc, gm, n_pc, peaks, unstable):
    """Summaries from the per-crossover arrays, vectorized over the batch."""
    size = gc.shape[0]
    stable = unstable == 0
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
        delay_margin = np.where(stable, delay_margin, 0.0)
        gain_margin_db = 20.0 * np.log10(gain_margin)
        alpha = np.where(stable, 1.0 / peaks[:, 4], 0.0)
    low, high = disk_gain_interval(alpha, skew)
    disk_pm = disk_phase_margin_deg(alpha, skew)
    disk_gm_db = disk_gain_margin_db(alpha, skew)
    batch = LoopMarginsBatch(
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
        closed_loop_unstable_poles=unstable, delay_s=delay,
        gain_crossovers_padded=gc, phase_margins_padded=pm, gain_crossover_count=n_gc,
        phase_crossovers_padded=pc, gain_margins_padded=gm, phase_crossover_count=n_pc)
    return batch if loop.is_batched else batch[0]
