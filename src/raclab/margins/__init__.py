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
Nyquist stability and peaks are ``margins/_delayed.py``'s.

python-control's ``stability_margins`` gives the same phase margins for rational loops
but has no delay, no closed-loop stability and no disk margin by roots, and it takes its
crossovers from ``np.roots`` of the unscaled polynomials; hence this module.

The package: ``_rational`` holds the compiled kernel of rational loops (and ``peak_gain``,
``is_hurwitz``), ``_delayed`` the delayed loops', ``results`` the result types and the disk
formulas; this module the entry points.
"""

from __future__ import annotations

import numpy as np

from .. import _poly
from .._threads import run_in_parts
from .._validate import real_number
from ..errors import invalid_value
from ..lti import TransferFunction, as_transfer_function
from . import _delayed
from ._rational import PARALLEL_MIN_LOOPS, _rational_kernel, is_hurwitz, peak_gain
from .results import (DiskMargin, LoopMargins, LoopMarginsBatch, analysed,
                      describe_closed_loop, disk_gain_interval, disk_gain_margin_db,
                      disk_phase_margin_deg)

__all__ = ["LoopMargins", "LoopMarginsBatch", "DiskMargin", "loop_margins", "disk_margin",
           "sensitivity_margins", "describe_closed_loop",
           "disk_gain_interval", "disk_gain_margin_db", "disk_phase_margin_deg", "peak_gain",
           "is_hurwitz"]

# |L| below which delayed-loop phase crossovers are not listed: a crossing there would
# give a gain margin above 120 dB, and a delay makes such crossings endless.
CROSSOVER_FLOOR = 1e-6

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
    """:func:`loop_margins` of a batch without the peak of T (NaN in the result): the
    figures a frozen trajectory keeps, the disk margin (skew 0) among them, a sixth faster
    for rational loops (frozen analysis, :mod:`raclab.frozen`, asks this for every
    instant)."""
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
    # no reserve where the closed loop is not stable: its peaks of |S|, |T| and |S + c| count
    # as infinite (an H∞ norm of an unstable system), attained at no frequency (an axis
    # pole's, already infinite, keeps the pole's); a peak not computed stays NaN
    raw = peaks[:, 0::2]
    peaks[:, 1::2] = np.where(~stable[:, None] & np.isfinite(raw), np.nan, peaks[:, 1::2])
    peaks[:, 0::2] = np.where(~stable[:, None] & ~np.isnan(raw), np.inf, raw)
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
    analysed(loop, batch)  # what .plot() draws
    return batch if loop.is_batched else batch[0]
