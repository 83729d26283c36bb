"""The margin engine against the arbitrary-precision reference (tests/mp_reference.py).

The reference shares no code or algorithm with raclab (exact rational algebra, Sturm
counts, 60-digit roots, rigorous grid bounds and the argument principle for delays). Each
regression case below is a loop an independent verifier found wrong (issue 10), with the
values the issue quotes; the random classes are the ones the failures came from.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mp_reference as R
from raclab import TransferFunction, loop_margins
from raclab.margins import disk_phase_margin_deg, peak_gain

# Relative agreement with the reference the issue asks for
REL = 1e-9


def lag(tau: float, order: int) -> np.ndarray:
    """(τs + 1)^order as numpy expands it (the coefficients the verifier used)."""
    return (np.poly1d([tau, 1.0]) ** order).coeffs


def mismatches(got, ref) -> list[str]:
    """Every field where ``loop_margins`` differs from the reference: lists as sets
    (same length, elementwise), values to REL, counts exactly; a peak's frequency only
    where the reference finds it well defined (a flat peak has no sharp frequency)."""
    out = []

    def close(a, b, scale=0.0):
        a, b = float(a), float(b)
        if a == b or (math.isnan(a) and math.isnan(b)):
            return True
        return math.isfinite(a) and math.isfinite(b) and \
            abs(a - b) <= REL * max(abs(a), abs(b), scale)

    def compare_list(name, a, b, scale=0.0):
        a, b = np.atleast_1d(a), list(b)
        if len(a) != len(b):
            out.append(f"{name}: {len(a)} values, the reference {len(b)}")
        elif not all(close(x, y, scale) for x, y in zip(a, b)):
            out.append(f"{name}: {a.tolist()} against {b}")

    def compare(name, a, b):
        if not close(a, b):
            out.append(f"{name}: {a!r} against {b!r}")

    compare_list("gain crossovers", got.gain_crossovers_rad_s, ref.gain_crossovers)
    if len(got.gain_crossovers_rad_s) == len(ref.gain_crossovers):
        # phase margins in degrees: relative to 1° for margins near 0
        compare_list("phase margins", got.phase_margins_deg, ref.phase_margins_deg, scale=1.0)
    compare_list("phase crossovers", got.phase_crossovers_rad_s, ref.phase_crossovers)
    if len(got.phase_crossovers_rad_s) == len(ref.phase_crossovers):
        compare_list("gain margins", got.gain_margins, ref.gain_margins)
    compare("delay margin", got.delay_margin_s, ref.delay_margin_s)
    compare("disk margin", got.disk_margin, ref.disk_margin)
    for name, ours, ours_at, theirs, theirs_at, defined in (
            ("Ms", got.peak_sensitivity, got.peak_sensitivity_frequency_rad_s,
             ref.peak_sensitivity, ref.peak_sensitivity_frequency,
             ref.peak_sensitivity_well_defined),
            ("Mt", got.peak_complementary_sensitivity,
             got.peak_complementary_sensitivity_frequency_rad_s,
             ref.peak_complementary_sensitivity, ref.peak_complementary_sensitivity_frequency,
             ref.peak_complementary_sensitivity_well_defined),
            ("disk peak", 1.0 / got.disk_margin if got.disk_margin else math.inf,
             got.disk_margin_frequency_rad_s, 1.0 / ref.disk_margin if ref.disk_margin
             else math.inf, ref.disk_margin_frequency, ref.disk_margin_well_defined)):
        if not ref.closed_loop_stable and ref.well_posed and not ref.axis_poles:
            # the reference's peak is sup over the axis (finite: no pole there); a loop
            # that is not stable has no reserve, so raclab reports it infinite, at no frequency
            theirs, theirs_at, defined = math.inf, math.nan, True
        if name != "disk peak":
            compare(name, ours, theirs)
        if defined:
            compare(f"{name} frequency", ours_at, theirs_at)
    for name, ours, theirs in (
            ("stable", bool(got.closed_loop_stable), ref.closed_loop_stable),
            ("right-half-plane poles", int(got.closed_loop_unstable_poles), ref.rhp_poles),
            ("axis poles", int(got.closed_loop_axis_poles), ref.axis_poles),
            ("well posed", bool(got.well_posed), ref.well_posed)):
        if ours != theirs:
            out.append(f"{name}: {ours} against {theirs}")
    compare("|L(∞)|", got.high_frequency_gain, ref.high_frequency_gain)
    return out


# -- the issue's reproducers ------------------------------------------------------------------
# (loop, the values the issue quotes): each is checked against the reference to REL and
# against the quoted digits, to half a unit of the last one quoted
REPRODUCERS = {
    "2/(1e-3 s + 1)^6": (
        ([2.0], [1e-18, 6e-15, 1.5e-11, 2e-8, 1.5e-5, 6e-3, 1.0], 0.0),
        {"gain_crossovers_rad_s": (509.82452853, 5e-9), "phase_margin_deg": (17.918, 5e-4),
         "delay_margin_s": (6.134e-4, 5e-8), "peak_sensitivity": (7.22402, 5e-6),
         "peak_sensitivity_frequency_rad_s": (562.36, 5e-3), "disk_margin": (0.14751, 5e-6)}),
    "2/(1e-5 s + 1)^4": (
        ([2.0], lag(1e-5, 4), 0.0),
        {"peak_sensitivity": (2.40031, 5e-6), "disk_margin": (0.50773, 5e-6)}),
    "1e12/(s + 100)^7": (
        ([1e12], (np.poly1d([1.0, 100.0]) ** 7).coeffs, 0.0),
        {"peak_sensitivity": (1.0053338, 5e-8)}),
    "1/(1e-7 s + 1)^3": (
        ([1.0], lag(1e-7, 3), 0.0),
        {"disk_margin": (1.23433, 5e-6), "closed_loop_stable": (True, 0)}),
    "0.5/(1e-4 s + 1)^5": (([0.5], lag(1e-4, 5), 0.0), {"closed_loop_stable": (True, 0)}),
    "1e-14/(s² + s)": (([1e-14], [1.0, 1.0, 0.0], 0.0), {"closed_loop_stable": (True, 0)}),
    "1e-4·e^(−s)/(s + 1)": (
        ([1e-4], [1.0, 1.0], 1.0),
        {"peak_sensitivity": (1.0000467781, 5e-11),
         "peak_sensitivity_frequency_rad_s": (1.75591, 5e-6), "disk_margin": (1.9998129, 5e-8)}),
    "0.04·s·e^(−0.04 s)/((s² + 16)(s + 1))": (
        ([0.04, 0.0], np.polymul([1.0, 0.0, 16.0], [1.0, 1.0]), 0.04),
        {"peak_sensitivity": (11.8487, 5e-5), "peak_sensitivity_frequency_rad_s": (4.00487, 5e-6),
         "disk_margin": (0.084550, 5e-7), "closed_loop_stable": (True, 0)}),
    "2·e^(−0.001 s)/(1e-3 s + 1)^6": (
        ([2.0], lag(1e-3, 6), 1e-3),
        {"closed_loop_unstable_poles": (2, 0), "closed_loop_stable": (False, 0)}),
    "2·e^(−s)/(s + 1)^6": (
        ([2.0], lag(1.0, 6), 1.0),
        {"closed_loop_unstable_poles": (2, 0), "closed_loop_stable": (False, 0)}),
    "25·e^(−0.1 s)/(s³ + 10s² + 10s + 10)": (
        ([25.0], [1.0, 10.0, 10.0, 10.0], 0.1),
        {"phase_crossovers_rad_s": ([2.336, 49.1, 110.9, 173.4, 236.0], 0.05)}),
}


@pytest.mark.parametrize("name", REPRODUCERS)
def test_reproducer_agrees_with_the_reference_and_the_issue(name):
    """Each loop the verifier found wrong: every field equals the 60-digit reference to
    1e-9, and the values the issue quotes to their last digit."""
    (num, den, delay), quoted = REPRODUCERS[name]
    got = loop_margins(TransferFunction(num, den, delay))
    assert mismatches(got, R.reference(num, den, delay)) == []
    for field, (value, tolerance) in quoted.items():
        assert np.asarray(getattr(got, field)) == pytest.approx(value, abs=tolerance), field


def test_peak_gain_of_a_resonant_cube():
    """sup|1/(1e-8 s² + 2e-5 s + 1)^3| = 126.899 at 9899.49 rad/s (the small-gain index uses
    it); the reference's digits to 1e-9."""
    den = (np.poly1d([1e-8, 2e-5, 1.0]) ** 3).coeffs
    value, omega = peak_gain(TransferFunction([1.0], den))
    ref_value, ref_omega = R.peak_gain([1.0], den)
    assert value == pytest.approx(ref_value, rel=REL) and omega == pytest.approx(ref_omega, rel=REL)
    assert (value, omega) == pytest.approx((126.899, 9899.49), abs=5e-3)


def test_ill_posed_loop_is_flagged_and_never_stable():
    """L = −(s + 2)/(s + 1) has 1 + L(∞) = 0: well_posed False, not stable, infinite peaks."""
    got = loop_margins(TransferFunction([-1.0, -2.0], [1.0, 1.0]))
    assert not got.well_posed and not got.closed_loop_stable
    assert got.peak_sensitivity == math.inf and got.disk_margin == 0.0
    assert got.delay_margin_s == 0.0 and "ill-posed" in got.closed_loop_description


@pytest.mark.parametrize("num, gain", [([3.0, 0.5], 3.0), ([2.0, 4.0], 2.0), ([1.0, 2.0], 1.0)])
def test_biproper_loops_beyond_unit_high_frequency_gain_tolerate_no_delay(num, gain):
    """|L(∞)| >= 1: any delay makes the loop of neutral type, so the delay margin is 0
    (the issue's (3s + 0.5)/(s + 1) and (2s + 4)/(s + 1)); at |L(∞)| = 1 the text says so."""
    got = loop_margins(TransferFunction(num, [1.0, 1.0]))
    assert got.high_frequency_gain == gain and got.delay_margin_s == 0.0
    assert got.closed_loop_stable
    assert ("= 1" if gain == 1.0 else "> 1") in got.closed_loop_description


def test_overflowing_loop_is_refused_with_a_clear_error():
    """1e200/(s + 1): |L(0)|² is beyond double range whatever the scaling: one clear error."""
    from raclab.errors import InvalidValueError

    with pytest.raises(InvalidValueError, match="^loop: expected coefficients"):
        loop_margins(TransferFunction([1e200], [1.0, 1.0]))


@pytest.mark.parametrize("alpha", [8.435e-7, 1e-3, 0.3, 1.9])
def test_disk_phase_margin_keeps_its_digits(alpha):
    """The balanced disk phase margin is 2·atan(α/2) to rounding, small α included (the
    issue's 8.435e-7 gave 4.83269e-5° for 4.83290e-5°)."""
    assert disk_phase_margin_deg(alpha, 0.0) == pytest.approx(
        math.degrees(2 * math.atan(alpha / 2)), rel=1e-13)


@pytest.mark.parametrize("skew", [-1.0, -0.4, 0.5, 1.0])
def test_skewed_disk_phase_margin_matches_its_circle(skew):
    """For any skew the phase margin is where the disk's boundary circle meets |f| = 1,
    computed in 60 digits from the intercepts γ_min, γ_max."""
    import mpmath

    mpmath.mp.dps = 40
    for alpha in (1e-7, 0.05, 0.7):
        a, s = mpmath.mpf(alpha), mpmath.mpf(skew)
        low = (2 - a * (1 - s)) / (2 + a * (1 + s))
        high = (2 + a * (1 - s)) / (2 - a * (1 + s))
        exact = mpmath.degrees(mpmath.acos((1 + low * high) / (low + high)))
        assert disk_phase_margin_deg(alpha, skew) == pytest.approx(float(exact), rel=1e-12)


def test_delayed_crossovers_listed_to_the_documented_floor():
    """The floor is a parameter (default 1e-6): every phase crossing with |L| above it is
    listed, and none below it."""
    loop = TransferFunction([25.0], [1.0, 10.0, 10.0, 10.0], 0.1)
    default = loop_margins(loop)
    coarse = loop_margins(loop, crossover_floor=1e-3)
    assert default.phase_crossovers_rad_s.size == 5 and coarse.phase_crossovers_rad_s.size == 1
    assert np.all(1.0 / default.gain_margins >= 1e-6)
    assert default.phase_crossovers_rad_s == pytest.approx(
        R.reference([25.0], [1.0, 10.0, 10.0, 10.0], 0.1).phase_crossovers, rel=REL)


# -- random loops of the failing classes ----------------------------------------------------
# (class, loops): enough to meet every kind of failure the verifier reported in CI time
CLASSES = [("wide_scale", 16), ("fast_lag", 12), ("near_tangent", 12),
           ("delayed_small_gain", 6), ("delayed_undamped", 6), ("delayed", 6)]


@pytest.mark.parametrize("name, count", CLASSES)
def test_random_loops_agree_with_the_reference(name, count):
    """Random loops of each class (poles over 1e-4 … 1e4, time constants to 1e-7, near-
    tangent |L|, delayed loops with small gain or undamped modes): crossovers as sets,
    margins, peaks and stability equal the reference's."""
    loops = R.LOOP_CLASSES[name](np.random.default_rng([2026, len(name)]), count)
    for num, den, delay in loops:
        got = loop_margins(TransferFunction(num, den, delay))
        assert mismatches(got, R.reference(num, den, delay)) == [], (num, den, delay)


# -- consistency and definitions ---------------------------------------------------------------
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(R.LOOP_CLASSES)), st.integers(0, 2 ** 32 - 1))
def test_peaks_are_consistent_and_attained(name, seed):
    """S + T = 1 forbids |Ms − Mt| > 1, and each finite peak is the value of its function at
    the frequency reported for it."""
    (num, den, delay), = R.LOOP_CLASSES[name](np.random.default_rng(seed), 1)
    loop = TransferFunction(num, den, delay)
    m = loop_margins(loop)
    if not (math.isfinite(m.peak_sensitivity) and math.isfinite(m.peak_complementary_sensitivity)):
        return
    assert abs(m.peak_sensitivity - m.peak_complementary_sensitivity) <= 1.0 + 1e-12
    for value, omega, f in (
            (m.peak_sensitivity, m.peak_sensitivity_frequency_rad_s, lambda v: 1 / (1 + v)),
            (m.peak_complementary_sensitivity, m.peak_complementary_sensitivity_frequency_rad_s,
             lambda v: v / (1 + v))):
        if 0.0 < omega < math.inf:
            assert abs(f(complex(loop.frequency_response(omega)))) == pytest.approx(value, rel=1e-12)
