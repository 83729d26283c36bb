"""Exact frozen-loop margins: closed forms, definitions, python-control, delays, batches."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import raclab
from raclab import TransferFunction, loop_margins
from raclab.margins import disk_gain_interval, disk_phase_margin_deg, peak_gain

# Relative accuracy the issue asks of rational loops against closed forms and definitions.
EXACT = 1e-9
DENSE = np.logspace(-4, 5, 400_001)


def phase_deg(loop: TransferFunction, omega: float) -> float:
    return math.degrees(np.angle(loop.frequency_response(omega)))


def on_negative_axis(value: complex) -> float:
    """Angle between L(jω) and the negative real axis, in degrees."""
    return abs(math.degrees(np.angle(-value)))


# -- closed forms ---------------------------------------------------------------------------
def test_triple_pole_closed_form():
    """k/(s+1)^3: ω_pc = √3, GM = 8/k, ω_gc = sqrt(k^(2/3) − 1), PM = 180° − 3·atan(ω_gc)."""
    k = 4.0
    m = loop_margins(TransferFunction([k], [1, 3, 3, 1]))
    w_gc = math.sqrt(k ** (2 / 3) - 1)
    assert m.phase_crossovers_rad_s == pytest.approx([math.sqrt(3)], rel=EXACT)
    assert m.gain_margin == pytest.approx(8 / k, rel=EXACT)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(8 / k), rel=EXACT)
    assert m.gain_crossovers_rad_s == pytest.approx([w_gc], rel=EXACT)
    assert m.phase_margin_deg == pytest.approx(180 - 3 * math.degrees(math.atan(w_gc)), rel=EXACT)
    assert m.delay_margin_s == pytest.approx(math.radians(m.phase_margin_deg) / w_gc, rel=EXACT)
    assert m.closed_loop_stable and m.closed_loop_unstable_poles == 0
    assert m.gain_margin_lower == 0.0


def test_integrator_loop_closed_form():
    """k/(s(s+1)): no phase crossover (GM = inf), PM = 180° − 90° − atan(ω_gc)."""
    k = 3.0
    m = loop_margins(TransferFunction([k], [1, 1, 0]))
    w_gc = math.sqrt((-1 + math.sqrt(1 + 4 * k * k)) / 2)  # ω⁴ + ω² = k²
    assert m.gain_crossovers_rad_s == pytest.approx([w_gc], rel=EXACT)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(math.atan(w_gc)), rel=EXACT)
    assert m.gain_margin == math.inf and m.phase_crossovers_rad_s.size == 0
    assert m.closed_loop_stable


def test_first_order_sensitivity_peaks():
    """k/(s+1): |S|² = (1+ω²)/((1+k)²+ω²) rises to 1 at ω → ∞; Mt = |T(0)| = k/(1+k)."""
    m = loop_margins(TransferFunction([2.0], [1, 1]))
    assert m.peak_sensitivity == pytest.approx(1.0, rel=EXACT)
    assert m.peak_sensitivity_frequency_rad_s == math.inf
    assert m.peak_complementary_sensitivity == pytest.approx(2 / 3, rel=EXACT)
    assert m.peak_complementary_sensitivity_frequency_rad_s == 0.0


def test_second_order_sensitivity_peak_closed_form():
    """ω_n²/(s(s+2ζω_n)) closes to a standard second-order T: Mt = 1/(2ζ√(1−ζ²))."""
    zeta, wn = 0.2, 3.0
    m = loop_margins(TransferFunction([wn * wn], [1, 2 * zeta * wn, 0]))
    assert m.peak_complementary_sensitivity == pytest.approx(
        1 / (2 * zeta * math.sqrt(1 - zeta * zeta)), rel=EXACT)
    assert m.peak_complementary_sensitivity_frequency_rad_s == pytest.approx(
        wn * math.sqrt(1 - 2 * zeta * zeta), rel=EXACT)


def test_conditionally_stable_loop_has_upper_and_lower_gain_margins():
    """A loop stable only for a band of gains reports the factor up and the factor down,
    and the closed loop changes stability exactly there."""
    # L = 10(s+1)²/(s³(0.1s+1)²): unstable at small gain and at large gain
    loop = TransferFunction([10.0, 20.0, 10.0], [1, 0, 0, 0]) * TransferFunction(
        [1], np.polymul([0.1, 1], [0.1, 1]))
    m = loop_margins(loop)
    assert m.closed_loop_stable
    assert 0.0 < m.gain_margin_lower < 1.0 < m.gain_margin
    for factor in (m.gain_margin_lower, m.gain_margin):
        below = loop_margins(loop * (factor * (1 - 1e-6))).closed_loop_stable
        above = loop_margins(loop * (factor * (1 + 1e-6))).closed_loop_stable
        assert below != above


# -- definitions, on many loops ----------------------------------------------------------------
DEFINITION_LOOPS = [
    TransferFunction([25.0], [1, 10, 10, 10]),
    TransferFunction([10.0], np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1])),
    TransferFunction([8.75 * 4, 8.75 * 0.4, 8.75],
                     np.polymul(np.polymul([100, 1], [1, 0.22, 1]), [0.01, 0.008, 1])),
    TransferFunction([1.0, 2.0], [1, 0.5, 4, 0.1]),
    TransferFunction([3.0, 1.0], [1, 2, 0, 0]),
]


@pytest.mark.parametrize("loop", DEFINITION_LOOPS)
def test_crossover_definitions(loop):
    """At each reported gain crossover |L| = 1; at each phase crossover ∠L = −180°."""
    m = loop_margins(loop)
    for w in m.gain_crossovers_rad_s:
        assert abs(loop.frequency_response(w)) == pytest.approx(1.0, rel=EXACT)
    for w in m.phase_crossovers_rad_s:
        assert on_negative_axis(complex(loop.frequency_response(w))) < 1e-7
    for w, g in zip(m.phase_crossovers_rad_s, m.gain_margins):
        assert g == pytest.approx(1 / abs(loop.frequency_response(w)), rel=EXACT)


@pytest.mark.parametrize("loop", DEFINITION_LOOPS)
def test_no_crossover_is_missed(loop):
    """A dense grid finds no sign change of |L| − 1 or Im L that the exact list lacks."""
    m = loop_margins(loop)
    response = loop.frequency_response(DENSE)
    gain_changes = np.flatnonzero(np.diff(np.sign(np.abs(response) - 1.0)))
    assert len(gain_changes) == len(m.gain_crossovers_rad_s)
    imag_changes = np.flatnonzero(np.diff(np.sign(response.imag)) != 0)
    negative = [i for i in imag_changes if response.real[i] < 0]
    assert len(negative) == len([w for w in m.phase_crossovers_rad_s if w > 0])


@pytest.mark.parametrize("loop", DEFINITION_LOOPS)
def test_delay_margin_definition(loop):
    """Adding the delay margin makes the loop pass through −1 at the reported frequency."""
    m = loop_margins(loop)
    if not m.closed_loop_stable or math.isinf(m.delay_margin_s):
        pytest.skip("no delay margin for this loop")
    delayed = TransferFunction(loop.num, loop.den, m.delay_margin_s)
    value = complex(delayed.frequency_response(m.delay_margin_frequency_rad_s))
    assert abs(value + 1.0) < 1e-9
    # and it is the smallest such delay: half a percent less keeps the loop stable
    assert loop_margins(TransferFunction(loop.num, loop.den, 0.995 * m.delay_margin_s)).closed_loop_stable
    assert not loop_margins(TransferFunction(loop.num, loop.den, 1.005 * m.delay_margin_s)).closed_loop_stable


@pytest.mark.parametrize("loop", DEFINITION_LOOPS)
def test_peaks_are_suprema(loop):
    """Ms, Mt and 1/disk margin equal |·| at their frequency and bound a dense grid."""
    m = loop_margins(loop)
    response = loop.frequency_response(DENSE)
    checks = [(1 / (1 + response), m.peak_sensitivity, m.peak_sensitivity_frequency_rad_s,
               lambda v: 1 / (1 + v)),
              (response / (1 + response), m.peak_complementary_sensitivity,
               m.peak_complementary_sensitivity_frequency_rad_s, lambda v: v / (1 + v))]
    if m.closed_loop_stable:
        checks.append((1 / (1 + response) - 0.5, 1 / m.disk_margin, m.disk_margin_frequency_rad_s,
                       lambda v: 1 / (1 + v) - 0.5))
    for sampled, peak, w, fn in checks:
        assert np.max(np.abs(sampled)) <= peak * (1 + EXACT)
        if math.isfinite(w):
            assert abs(fn(complex(loop.frequency_response(w)))) == pytest.approx(peak, rel=EXACT)


@pytest.mark.parametrize("loop", DEFINITION_LOOPS)
def test_closed_loop_stability_matches_characteristic_roots(loop):
    """closed_loop_stable agrees with the roots of D + N."""
    m = loop_margins(loop)
    num, den = loop.stacked()
    roots = np.roots(den[0] + num[0])
    assert m.closed_loop_stable == bool(np.all(roots.real < 0))
    assert m.closed_loop_unstable_poles == int(np.sum(roots.real >= 0))


# -- python-control ---------------------------------------------------------------------------
s = control.TransferFunction.s
# The continuous-time systems of python-control's own margin tests (control/tests/margin_test.py)
CONTROL_SYSTEMS = [
    control.tf([1, 2], [1, 2, 3]),
    control.tf([1], [1, 2, 3, 4]),
    control.tf(control.ss([[1., 4.], [3., 2.]], [[1.], [-4.]], [[1., 0.]], [[0.]])),
    (8.75 * (4 * s**2 + 0.4 * s + 1)) / ((100 * s + 1) * (s**2 + 0.22 * s + 1))
    / (s**2 / 10.**2 + 2 * 0.04 * s / 10. + 1),
    1 / (1 + s),
    3 * (10 + s) / (2 + s),
    0.01 * (10 - s) / (2 + s) / (1 + s),
]


def assert_like_control(system, ours):
    gm, pm, sm, wpc, wgc, wms = (np.asarray(v, dtype=float) for v in
                                 control.stability_margins(system, returnall=True))
    order = np.argsort(wgc)
    assert ours.gain_crossovers_rad_s == pytest.approx(wgc[order], rel=1e-9)
    assert ours.phase_margins_deg == pytest.approx(pm[order], abs=1e-9)
    keep = np.isfinite(gm)  # python-control lists L(jω) = 0 points (gain margin inf) too
    order = np.argsort(wpc[keep])
    assert ours.phase_crossovers_rad_s == pytest.approx(wpc[keep][order], rel=1e-9, abs=1e-12)
    assert ours.gain_margins == pytest.approx(gm[keep][order], rel=1e-9)
    if len(sm):
        # python-control keeps interior minima of |1 + L| only; ours includes ω = 0 and ∞
        assert 1 / ours.peak_sensitivity <= np.min(sm) * (1 + 1e-12)


@pytest.mark.parametrize("system", CONTROL_SYSTEMS)
def test_python_control_test_systems(system):
    """On python-control's own test systems we list the same crossovers and margins."""
    assert_like_control(system, loop_margins(TransferFunction.from_control(system)))


def test_python_control_published_reference_values():
    """The stored values of python-control's margin test (tolerance 1.5e-2 there) hold."""
    system = CONTROL_SYSTEMS[3]
    m = loop_margins(TransferFunction.from_control(system))
    # python-control checks these stored values at 1.5e-2; they are rounded, and one
    # (134.7359) sits 3.3e-3 from what python-control itself now computes (134.7326)
    tol = 5e-3
    assert m.gain_margin == pytest.approx(2.2716, abs=tol)
    assert m.phase_margin_deg == pytest.approx(97.5941, abs=tol)
    assert m.phase_margins_deg == pytest.approx([97.5941, -157.7844, 134.7359], abs=tol)
    assert m.gain_crossovers_rad_s == pytest.approx([0.0850, 0.9373, 1.0919], abs=tol)
    assert 1 / m.peak_sensitivity == pytest.approx(0.5591, abs=tol)


@st.composite
def random_loops(draw):
    """Random proper loops with real and complex poles and zeros and a random gain."""
    n_poles = draw(st.integers(1, 6))
    n_zeros = draw(st.integers(0, n_poles))
    magnitude = st.floats(0.05, 20.0)

    def roots(count):
        out = []
        while len(out) < count:
            if count - len(out) >= 2 and draw(st.booleans()):
                re, im = -draw(magnitude) * draw(st.sampled_from([1, 1, 1, -1])), draw(magnitude)
                out += [complex(re, im), complex(re, -im)]
            else:
                out.append(-draw(magnitude) * draw(st.sampled_from([1, 1, 1, -1])))
        return out

    gain = draw(st.floats(0.05, 200.0)) * draw(st.sampled_from([1, -1]))
    return (gain * np.real(np.poly(roots(n_zeros))), np.real(np.poly(roots(n_poles))))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_loops())
def test_property_agrees_with_python_control(loop):
    """On random loops the crossovers and margins equal python-control's."""
    num, den = loop
    system = control.tf(num, den)
    ours = loop_margins(TransferFunction(num, den))
    gm, pm, _, wpc, wgc, _ = (np.asarray(v, dtype=float) for v in
                              control.stability_margins(system, returnall=True))
    # np.roots may drop a nearly double real root as complex: compare where both see it
    if len(wgc) == len(ours.gain_crossovers_rad_s):
        order = np.argsort(wgc)
        assert ours.gain_crossovers_rad_s == pytest.approx(wgc[order], rel=1e-7)
        assert ours.phase_margins_deg == pytest.approx(pm[order], abs=1e-6)
    for w in ours.gain_crossovers_rad_s:
        assert abs(system(1j * w)) == pytest.approx(1.0, rel=1e-7)
    keep = np.isfinite(gm) & (wpc > 0)
    if keep.sum() == np.sum(ours.phase_crossovers_rad_s > 0):
        assert np.sort(wpc[keep]) == pytest.approx(
            ours.phase_crossovers_rad_s[ours.phase_crossovers_rad_s > 0], rel=1e-7)
    characteristic = np.polyadd(den, num)
    if np.trim_zeros(characteristic, "f").size < np.trim_zeros(np.asarray(den, float), "f").size:
        # 1 + L(∞) = 0 (L ≡ −1, for one): ill-posed, never stable
        assert not ours.well_posed and not ours.closed_loop_stable
        return
    roots = np.roots(characteristic)
    assert ours.closed_loop_stable == bool(np.all(roots.real < 0))


# -- delays ----------------------------------------------------------------------------------
def test_delayed_integrator_closed_form():
    """k·e^{-sτ}/s: ω_gc = k, PM = 90° − kτ, DM = π/(2k) − τ, ω_pc,m = (π/2 + 2πm)/τ."""
    k, tau = 2.0, 0.3
    m = loop_margins(TransferFunction([k], [1, 0], tau))
    assert m.gain_crossovers_rad_s == pytest.approx([k], rel=EXACT)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(k * tau), rel=EXACT)
    assert m.delay_margin_s == pytest.approx(math.pi / (2 * k) - tau, rel=EXACT)
    expected = (math.pi / 2 + 2 * math.pi * np.arange(m.phase_crossovers_rad_s.size)) / tau
    assert m.phase_crossovers_rad_s == pytest.approx(expected, rel=1e-12)
    assert m.gain_margins == pytest.approx(expected / k, rel=1e-12)
    assert m.gain_margin == pytest.approx(math.pi / (2 * tau * k), rel=1e-12)
    assert m.closed_loop_stable
    # every crossing with |L| = k/ω above the floor is counted, the lowest 10,000 listed
    floor = raclab.margins.CROSSOVER_FLOOR
    assert m.phase_crossover_count == math.floor((k * tau / floor - math.pi / 2) / (2 * math.pi)) + 1
    assert m.phase_crossovers_rad_s.size == raclab.margins._delayed.LISTED_CROSSINGS
    coarse = loop_margins(TransferFunction([k], [1, 0], tau), crossover_floor=1e-3)
    last = coarse.phase_crossovers_rad_s[-1]
    assert coarse.phase_crossover_count == coarse.phase_crossovers_rad_s.size
    assert k / last >= 1e-3 > k / (last + 2 * math.pi / tau)


@pytest.mark.parametrize("tau", [0.01, 0.3, 0.7, 0.78, 0.8, 2.0, 4.0])
def test_delayed_integrator_stability(tau):
    """k·e^{-sτ}/s is stable exactly while kτ < π/2 (the Nyquist count says so)."""
    k = 2.0
    m = loop_margins(TransferFunction([k], [1, 0], tau))
    assert m.closed_loop_stable == (k * tau < math.pi / 2)


@pytest.mark.parametrize("loop", [
    TransferFunction([25.0], [1, 10, 10, 10], 0.1),
    TransferFunction([10.0], np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1]), 0.05),
    TransferFunction([2.0], [1, 1], 2.0),
    TransferFunction([1.0, 2.0], [1, -0.5, 4, 0.1], 0.05),   # open-loop unstable
    TransferFunction([4.0], [1, -1], 0.1),                   # stabilized unstable pole
    TransferFunction([4.0], [1, -1], 0.3),
    TransferFunction([3.0, 1.0], [1, 2, 0, 0], 0.2),         # double integrator
    TransferFunction([1.0], [1, 0.0, 4.0, 0.0], 0.1),        # poles on the axis at ±2j
])
def test_delayed_stability_matches_pade(loop):
    """Nyquist stability of a delayed loop equals that of a high-order Padé model."""
    m = loop_margins(loop)
    rational = loop.to_control(pade_order=12)
    poles = control.poles(control.feedback(rational, 1))
    assert m.closed_loop_stable == bool(np.all(poles.real < 0))
    if m.closed_loop_stable:
        assert m.closed_loop_unstable_poles == 0
    else:
        assert m.closed_loop_unstable_poles == int(np.sum(poles.real >= 0))


@pytest.mark.parametrize("loop", [
    TransferFunction([25.0], [1, 10, 10, 10], 0.1),
    TransferFunction([10.0], np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1]), 0.05),
    TransferFunction([3.0, 1.0], [1, 2, 0, 0], 0.05),
])
def test_delayed_definitions(loop):
    """Delayed loops: |L| = 1 at gain crossovers, ∠L = −180° at every phase crossover, and
    no phase crossover above the floor is missed on a dense grid."""
    m = loop_margins(loop)
    for w in m.gain_crossovers_rad_s:
        assert abs(loop.frequency_response(w)) == pytest.approx(1.0, rel=EXACT)
    for w in m.phase_crossovers_rad_s:
        assert on_negative_axis(complex(loop.frequency_response(w))) < 1e-7
    grid = np.linspace(1e-3, m.phase_crossovers_rad_s[-1] * 1.0001, 2_000_001)
    response = loop.frequency_response(grid)
    changes = np.flatnonzero(np.diff(np.sign(response.imag)) != 0)
    assert len([i for i in changes if response.real[i] < 0]) == len(m.phase_crossovers_rad_s)
    sampled = np.abs(1 / (1 + response))
    assert np.max(sampled) <= m.peak_sensitivity * (1 + 1e-9)
    assert abs(1 / (1 + loop.frequency_response(m.peak_sensitivity_frequency_rad_s))) == \
        pytest.approx(m.peak_sensitivity, rel=1e-9)


def test_delay_shifts_phase_margins_only():
    """A delay τ lowers each phase margin by ωτ and the delay margin by τ."""
    rational = TransferFunction([10.0], np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1]))
    tau = 0.03
    a, b = loop_margins(rational), loop_margins(TransferFunction(rational.num, rational.den, tau))
    assert b.gain_crossovers_rad_s == pytest.approx(a.gain_crossovers_rad_s, rel=EXACT)
    assert b.phase_margin_deg == pytest.approx(
        a.phase_margin_deg - math.degrees(a.gain_crossovers_rad_s[0] * tau), rel=EXACT)
    assert b.delay_margin_s == pytest.approx(a.delay_margin_s - tau, rel=1e-9)


# -- disk margins --------------------------------------------------------------------------
def test_disk_margin_balanced_formulas():
    """Balanced disk: gain interval [(2−α)/(2+α), (2+α)/(2−α)], phase 2·atan(α/2)."""
    alpha = 0.75
    low, high = disk_gain_interval(alpha, 0.0)
    assert low == pytest.approx((2 - alpha) / (2 + alpha), rel=1e-15)
    assert high == pytest.approx((2 + alpha) / (2 - alpha), rel=1e-15)
    assert disk_phase_margin_deg(alpha, 0.0) == pytest.approx(math.degrees(2 * math.atan(alpha / 2)), rel=1e-12)


@pytest.mark.parametrize("skew", [-1.0, -0.5, 0.0, 0.5, 1.0])
def test_disk_margin_matches_python_control(skew):
    """α for any skew equals python-control's grid-based disk_margins to its grid accuracy."""
    loop = TransferFunction([25.0], [1, 10, 10, 10])
    m = loop_margins(loop, skew=skew)
    omega = np.logspace(-2, 2, 20001)
    dm, dgm, dpm = control.disk_margins(loop.to_control(), omega, skew=skew)
    assert m.disk_margin == pytest.approx(float(dm), rel=1e-6)
    assert m.disk_margin <= float(dm) * (1 + 1e-12)  # a grid can only overestimate α
    if math.isfinite(m.disk_gain_margin_db):
        assert m.disk_gain_margin_db == pytest.approx(float(dgm), rel=1e-5)
    if m.disk_margin * (1 + skew) < 2:  # python-control says 90° for the half-plane cases
        assert m.disk_phase_margin_deg == pytest.approx(float(dpm), rel=1e-5)


def test_disk_margin_is_smaller_than_classical_margins():
    """The disk's gain and phase variations never exceed the classical margins."""
    m = loop_margins(TransferFunction([25.0], [1, 10, 10, 10]))
    assert m.disk_gain_interval[1] <= m.gain_margin
    assert m.disk_phase_margin_deg <= m.phase_margin_deg


# -- unstable loops are flagged -----------------------------------------------------------------
def test_unstable_loop_is_flagged_not_a_reserve():
    """An unstable closed loop: stable flag False, delay and disk margins 0, pole count given."""
    m = loop_margins(TransferFunction([100.0], [1, 3, 3, 1]))  # GM = 0.08 < 1
    assert not m.closed_loop_stable
    assert m.closed_loop_unstable_poles == 2
    assert m.delay_margin_s == 0.0 and m.disk_margin == 0.0
    assert m.gain_margin_lower == pytest.approx(0.08, rel=EXACT)


def test_an_unstable_closed_loop_has_no_reserve_in_any_figure():
    """100/((s+1)(1+0.05s)(1+0.02s)) is unstable (k > 74.97): every reserve is 0, Ms and
    Mt count as infinite at no frequency, and the crossings stay for display; a batch
    gives the same, delayed members included."""
    plant = TransferFunction([1.0], np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1]))
    delayed = TransferFunction(plant.num, plant.den, 0.01)
    for loop in (100.0 * plant, 100.0 * delayed):
        m = loop_margins(loop)
        assert not m.closed_loop_stable and m.closed_loop_unstable_poles == 2
        assert m.phase_reserve_deg == m.gain_reserve_db == m.delay_margin_s == 0.0
        assert m.disk_margin == 0.0 and m.disk_gain_interval == (1.0, 1.0)
        assert m.peak_sensitivity == m.peak_complementary_sensitivity == math.inf
        assert math.isnan(m.peak_sensitivity_frequency_rad_s)
        assert math.isnan(m.peak_complementary_sensitivity_frequency_rad_s)
        assert m.phase_margin_deg < 0 and m.gain_margin_lower < 1  # the crossings, signed
    batch = loop_margins(np.array([10.0, 100.0]) * plant)
    assert batch.peak_sensitivity[1] == math.inf and math.isfinite(batch.peak_sensitivity[0])
    assert batch[1] == loop_margins(100.0 * plant)


def test_marginal_closed_loop_is_not_stable():
    """k/(s+1)^3 at k = 8 has closed-loop poles on the axis: not stable, Ms infinite."""
    m = loop_margins(TransferFunction([8.0], [1, 3, 3, 1]))
    assert not m.closed_loop_stable
    assert m.peak_sensitivity == math.inf
    assert m.peak_sensitivity_frequency_rad_s == pytest.approx(math.sqrt(3), rel=1e-9)


# -- batches ---------------------------------------------------------------------------------
def test_batch_equals_single_loops():
    """A batch of k·G gives, member by member, the single-loop results."""
    plant = TransferFunction([1.0], np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1]))
    gains = np.array([0.5, 3.0, 10.0, 74.0, 80.0])
    batch = loop_margins(gains * plant)
    assert isinstance(batch, raclab.LoopMarginsBatch) and len(batch) == gains.size
    for i, k in enumerate(gains):
        single = loop_margins(k * plant)
        member = batch[i]
        for name, value in single.to_dict().items():
            other = member.to_dict()[name]
            assert other == pytest.approx(value, rel=1e-14, nan_ok=True), name
    assert batch.phase_margin_deg.shape == (gains.size,)
    assert [len(row) for row in batch.gain_crossovers_rad_s] == [
        len(loop_margins(k * plant).gain_crossovers_rad_s) for k in gains]


def test_batch_with_delays_per_member():
    """A batch whose members carry different delays is analysed member by member."""
    plant = TransferFunction([10.0], [1, 1])
    delays = np.array([0.0, 0.05, 0.2])
    batch = loop_margins(TransferFunction(np.tile(plant.num, (3, 1)), plant.den, delays))
    for i, tau in enumerate(delays):
        single = loop_margins(TransferFunction(plant.num, plant.den, float(tau)))
        assert batch[i].phase_crossovers_rad_s == pytest.approx(single.phase_crossovers_rad_s)
        assert batch.delay_margin_s[i] == pytest.approx(single.delay_margin_s)


def test_to_dict_is_plain_python():
    """to_dict() holds only JSON-friendly Python values."""
    d = loop_margins(TransferFunction([25.0], [1, 10, 10, 10])).to_dict()
    for value in d.values():
        assert isinstance(value, (float, int, bool, list))


def test_peak_gain_of_lightly_damped_mode():
    """1/(s² + 2ζs + 1): peak 1/(2ζ√(1−ζ²)) at √(1−2ζ²)."""
    zeta = 0.05
    value, w = peak_gain(TransferFunction([1.0], [1, 2 * zeta, 1]))
    assert value == pytest.approx(1 / (2 * zeta * math.sqrt(1 - zeta * zeta)), rel=1e-12)
    assert w == pytest.approx(math.sqrt(1 - 2 * zeta * zeta), rel=1e-12)


# -- bad input ----------------------------------------------------------------------------------
def test_bad_input():
    """Wrong types and values are refused with messages naming the argument."""
    with pytest.raises(TypeError, match="loop"):
        loop_margins("25/(s+1)")
    with pytest.raises(ValueError, match="skew"):
        loop_margins(TransferFunction([1], [1, 1]), skew=2.0)
    with pytest.raises(ValueError, match="strictly proper"):
        loop_margins(TransferFunction([1, 0], [1, 1], 0.1))
    with pytest.raises(ValueError, match="crossover_floor"):
        loop_margins(TransferFunction([1], [1, 1], 0.1), crossover_floor=0.0)


# -- the compiled delayed path against a slow reference ------------------------------------------
def _reference_branch_angles(omega, roots):
    y = omega[..., None] - roots.imag
    right = roots.real > 0.0
    left_branch = np.arctan2(y, np.where(right, 1.0, np.maximum(-roots.real, 0.0)))
    right_branch = np.pi - np.arctan2(y, np.where(right, roots.real, 1.0))
    return np.sum(np.where(right, right_branch, left_branch), axis=-1)


class _ReferencePhase:
    """The continuous phase of N/D·e^{-sτ} from np.roots (the former pure-Python code)."""

    def __init__(self, num, den, delay):
        num, den = np.trim_zeros(num, "f"), np.trim_zeros(den, "f")
        zeros, poles = np.roots(num), np.roots(den)
        tiny = 1e-10 * (1.0 + np.max(np.abs(np.concatenate((zeros, poles, [0.0])))))
        z_origin, p_origin = np.abs(zeros) <= tiny, np.abs(poles) <= tiny
        self.origin_order = int(p_origin.sum() - z_origin.sum())
        self.zeros = np.where(np.abs(zeros.real) <= tiny, 1j * zeros.imag, zeros)[~z_origin]
        self.poles = np.where(np.abs(poles.real) <= tiny, 1j * poles.imag, poles)[~p_origin]
        self.gain_angle = math.pi if num[0] / den[0] < 0 else 0.0
        self.delay = delay
        self.base = float(self.gain_angle + _reference_branch_angles(np.zeros(1), self.zeros)[0]
                          - _reference_branch_angles(np.zeros(1), self.poles)[0])
        axis = (self.poles.real == 0.0) & (self.poles.imag > 0)
        self.axis = np.unique(self.poles[axis].imag)

    def __call__(self, omega):
        omega = np.asarray(omega, dtype=float)
        return (self.gain_angle + _reference_branch_angles(omega, self.zeros)
                - _reference_branch_angles(omega, self.poles)
                - self.origin_order * math.pi / 2 - omega * self.delay)


def reference_delayed(num, den, delay, gain_crossovers, floor=1e-3):
    """Slow reference: phase crossovers ω > 0, unstable closed-loop poles, and (|S|, |T|,
    |S − 1/2|) peaks in the band |L| >= floor, sampled (log and linear, ≤ 2° of delay per
    step) and refined (none when the band is empty)."""
    from scipy import optimize

    from raclab import _poly

    phase = _ReferencePhase(num, den, delay)
    nr, ni = _poly.split_on_imaginary_axis(num)
    dr, di = _poly.split_on_imaginary_axis(den)
    n_sq, d_sq = _poly.squared_magnitude(nr, ni), _poly.squared_magnitude(dr, di)
    band = _poly.positive_roots(_poly.poly_combine(n_sq, 1.0, d_sq, -floor * floor))
    omega_max = math.sqrt(band[-1]) if band.size else 0.0
    # bracket the monotone pieces of θ on a dense sample instead of by stationary points
    grid = np.unique(np.concatenate((np.geomspace(1e-9, max(omega_max, 1e-6), 20001),
                                     np.linspace(0, omega_max, 20001)[1:], phase.axis)))
    grid = grid[(grid > 0) & (grid <= omega_max)]
    crossings = []
    levels = np.floor((phase(grid) + math.pi) / (2 * math.pi))
    for i in np.flatnonzero(np.diff(levels) != 0):
        lo, hi = grid[i], grid[i + 1]
        if np.any(np.abs(phase.axis - lo) < 1e-9 * hi) or np.any(np.abs(phase.axis - hi) < 1e-9 * hi):
            continue
        level = -math.pi + 2 * math.pi * max(levels[i], levels[i + 1])
        crossing = optimize.brentq(lambda w: float(phase(w)) - level, lo, hi, xtol=1e-300,
                                   rtol=4 * np.finfo(float).eps)
        if abs(complex(TransferFunction(num, den).frequency_response(crossing))) >= floor:
            crossings.append(crossing)  # listed where |L| >= floor, dips included
    tf = TransferFunction(num, den, delay)
    open_loop_rhp = int(np.sum(phase.poles.real > 1e-12 * (1.0 + np.abs(phase.poles))))
    edges = np.concatenate(([0.0], gain_crossovers, [np.inf]))
    encircle = 0
    level = lambda theta: math.floor((theta - math.pi) / (2 * math.pi))  # noqa: E731
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        probe = 0.5 * (a + b) if np.isfinite(b) else 2.0 * a + 1.0
        outside = (i == 0 and phase.origin_order > 0) or abs(complex(tf.frequency_response(probe))) > 1
        if outside and i == 0:
            encircle += level(float(phase(b))) - level(2 * phase.base - float(phase(b)))
        elif outside:
            encircle += 2 * (level(float(phase(b))) - level(float(phase(a))))
    # peaks within the band where |L| >= floor (beyond it they are within floor of their limits)
    high = omega_max
    if high == 0.0:
        return np.array(sorted(crossings)), open_loop_rhp - encircle, []
    sample = np.unique(np.concatenate((np.geomspace(1e-6 * high, high, 5001),
                                       np.arange(1e-6, high, math.radians(2.0) / delay))))
    response = tf.frequency_response(sample)
    peaks = []
    for fn in (lambda v: 1 / (1 + v), lambda v: v / (1 + v), lambda v: 1 / (1 + v) - 0.5):
        values = np.abs(fn(response))
        best = float(np.max(values))
        for i in np.flatnonzero((values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])) + 1:
            found = optimize.minimize_scalar(
                lambda w: -abs(fn(complex(tf.frequency_response(w)))),
                bounds=(sample[i - 1], sample[i + 1]), method="bounded",
                options={"xatol": 1e-14 * sample[i]})
            best = max(best, -found.fun)
        peaks.append(best)
    return np.array(sorted(crossings)), open_loop_rhp - encircle, peaks


@st.composite
def random_delayed_loops(draw):
    """Random strictly proper loops (some with an integrator) and a delay in [1 ms, 0.2 s]."""
    num, den = (np.atleast_1d(v) for v in draw(random_loops()))
    if len(num) >= len(den):
        den = np.polymul(den, [draw(st.floats(0.01, 0.5)), 1.0])
    if draw(st.integers(0, 5)) == 0:
        den = np.polymul(den, [1.0, 0.0])
    return num, den, draw(st.floats(1e-3, 0.2))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_delayed_loops())
def test_property_delayed_path_agrees_with_slow_reference(loop):
    """On random delayed loops the compiled kernel lists the same phase crossovers and
    closed-loop pole count as a slow sampled reference, and peaks at least as high (each
    attained at its reported frequency)."""
    num, den, tau = loop
    tf = TransferFunction(num, den, tau)
    m = loop_margins(tf, crossover_floor=1e-3)  # the reference's band
    # the reference brackets crossings on a fixed sample: keep to loops it can resolve
    assume(m.phase_crossovers_rad_s.size <= 40)
    # a closed-loop pole on the axis (1 + L(jω) = 0) is outside the Nyquist count: not here
    assume(m.closed_loop_axis_poles == 0)
    assume(m.disk_margin > 0 or not m.closed_loop_stable)
    ref_crossings, ref_unstable, ref_peaks = reference_delayed(
        np.asarray(num, float), np.asarray(den, float), tau, m.gain_crossovers_rad_s)
    ours = m.phase_crossovers_rad_s
    # the ω = 0 crossing is listed exactly when L(0) < 0
    assert (ours.size > 0 and ours[0] == 0.0) == bool(
        np.polyval(num, 0.0) / np.polyval(den, 0.0) < 0 if np.polyval(den, 0.0) != 0 else False)
    # a dense sample brackets crossings to ~1e-9 relative; both refine to machine precision
    assert ours[ours > 0] == pytest.approx(ref_crossings, rel=1e-10)
    assert m.closed_loop_unstable_poles == ref_unstable
    peaks = [(m.peak_sensitivity, m.peak_sensitivity_frequency_rad_s, lambda v: 1 / (1 + v))]
    peaks.append((m.peak_complementary_sensitivity, m.peak_complementary_sensitivity_frequency_rad_s,
                  lambda v: v / (1 + v)))
    if m.closed_loop_stable:
        peaks.append((1 / m.disk_margin, m.disk_margin_frequency_rad_s, lambda v: 1 / (1 + v) - 0.5))
    # an unstable closed loop has no reserve: its peaks count as infinite, at no frequency
    assert m.closed_loop_stable or m.peak_sensitivity == m.peak_complementary_sensitivity == math.inf
    for (peak, w, fn), ref in zip(peaks, ref_peaks):
        assert peak >= ref * (1 - 1e-9)  # never lower than the reference's refined sample
        if math.isfinite(w) and w > 0:
            assert abs(fn(complex(tf.frequency_response(w)))) == pytest.approx(peak, rel=1e-12)


def _bitwise_equal(a: dict, b: dict) -> bool:
    for key, value in a.items():
        left, right = np.asarray(value, dtype=float), np.asarray(b[key], dtype=float)
        if left.shape != right.shape or not np.array_equal(left, right, equal_nan=True):
            return False
    return True


def test_batch_members_equal_single_loops_bit_for_bit():
    """Member i of a batch (mixed orders, delays and zero delays, large enough to run in
    parallel) gives exactly the bits of loop i analysed alone."""
    rng = np.random.default_rng(7)
    size = max(raclab.margins._delayed.PARALLEL_MIN_LOOPS, 16) + 8
    den = np.zeros((size, 5))
    num = np.zeros((size, 5))
    for i in range(size):
        order = 2 + i % 3  # 2, 3 or 4: leading zero columns in the stack for the lower orders
        poles = -rng.uniform(0.2, 30.0, order)
        den[i, 4 - order:] = np.poly(poles)
        num[i, 4 - (i % order):] = rng.uniform(0.5, 40.0) * np.poly(-rng.uniform(0.5, 20.0, i % order))
    delay = np.where(np.arange(size) % 5 == 0, 0.0, rng.uniform(1e-3, 0.05, size))
    batch = loop_margins(TransferFunction(num, den, delay))
    for i in range(size):
        single = loop_margins(TransferFunction(num[i], den[i], float(delay[i])))
        assert _bitwise_equal(single.to_dict(), batch[i].to_dict()), i
    # and a sub-batch (serial path) gives the same bits as the whole (parallel path)
    part = loop_margins(TransferFunction(num[:10], den[:10], delay[:10]))
    for i in range(10):
        assert _bitwise_equal(part[i].to_dict(), batch[i].to_dict()), i


# Loops with N ≈ D (gain 0.99999, six poles and zeros) that hypothesis found: the expanded
# |N|² − |D|² loses digits to cancellation; the polished crossovers meet |L| = 1 to rounding.
NEAR_UNITY_LOOPS = [
    ([9.99990000e-01, 4.89995100e+01, 1.04198958e+03, 1.46478535e+04, 1.51954480e+05,
      8.86315137e+05, 1.61362386e+06],
     [1.000000e+00, 5.400000e+01, 1.065250e+03, 9.320500e+03, 3.511125e+04, 4.625800e+04,
      1.945500e+04]),
    ([9.99990000e-01, 4.79995200e+01, 9.84990150e+02, 1.29998700e+04, 1.27057729e+05,
      7.18784812e+05, 1.29498205e+06],
     [1.0000e+00, 3.8000e+01, 5.5200e+02, 3.9120e+03, 1.4015e+04, 2.3050e+04, 1.2432e+04]),
    ([9.99990000e-01, 5.19994800e+01, 1.07398926e+03, 1.27618724e+04, 1.11413886e+05,
      6.25179748e+05, 1.14229858e+06],
     [1.000000e+00, 5.000000e+01, 9.422500e+02, 8.193000e+03, 3.177425e+04, 4.249450e+04,
      1.802000e+04]),
]


@pytest.mark.parametrize("num, den", NEAR_UNITY_LOOPS)
def test_crossovers_exact_when_numerator_nearly_equals_denominator(num, den):
    """|L(jω_gc)| = 1 to rounding (a definition) and python-control's crossover to 1e-8."""
    ours = loop_margins(TransferFunction(num, den))
    system = control.tf(num, den)
    for w in ours.gain_crossovers_rad_s:
        assert abs(system(1j * w)) == pytest.approx(1.0, abs=1e-13)
    wgc = np.asarray(control.stability_margins(system, returnall=True)[4], dtype=float)
    assert np.sort(ours.gain_crossovers_rad_s) == pytest.approx(np.sort(wgc), rel=1e-8)


def test_cut_crossover_list_is_extended_when_it_cannot_prove_the_gain_margins():
    """2e^{-0.3s}/s has 95,000 crossings above the floor: the lowest 10,000 are listed because
    |L| beyond them is too small to change the gain margins. A lightly damped mode at 5e5 rad/s
    lifts |L| beyond 1 far out, so there every crossing is located and listed."""
    k, tau, wr, zeta = 2.0, 0.3, 5e5, 1e-6
    cut = loop_margins(TransferFunction([k], [1, 0], tau))
    assert cut.phase_crossovers_rad_s.size < cut.phase_crossover_count
    mode = TransferFunction([wr * wr], [1.0, 2 * zeta * wr, wr * wr])
    full = loop_margins(TransferFunction([k], [1, 0], tau) * mode)
    assert full.phase_crossovers_rad_s.size == full.phase_crossover_count > 10_000
    # the gain margin is now set far out, near the mode, not by the first crossing
    assert full.gain_margin < cut.gain_margin == pytest.approx(math.pi / (2 * tau * k))
    assert abs(full.gain_margin_frequency_rad_s - wr) < 0.01 * wr


def test_python_control_and_scipy_systems_are_accepted():
    """loop_margins (and peak_gain, is_hurwitz) take python-control and scipy.signal LTI
    systems as they are; anything else is one line naming the converter."""
    import scipy.signal as signal

    from raclab.errors import InvalidTypeError
    from raclab.margins import is_hurwitz

    ours = loop_margins(TransferFunction([25.0], [1, 10, 10, 10]))
    for system in (control.tf([25.0], [1, 10, 10, 10]), control.ss(control.tf([25.0], [1, 10, 10, 10])),
                   signal.lti([25.0], [1, 10, 10, 10]), signal.ZerosPolesGain([], np.roots([1, 10, 10, 10]), 25.0)):
        assert loop_margins(system).phase_margin_deg == pytest.approx(ours.phase_margin_deg, rel=1e-9)
        assert peak_gain(system)[0] == pytest.approx(peak_gain(TransferFunction([25.0], [1, 10, 10, 10]))[0], rel=1e-9)
        assert is_hurwitz(system)
    with pytest.raises(InvalidTypeError, match="raclab.TransferFunction\\(num, den, delay\\)"):
        loop_margins([1.0, 2.0])
    with pytest.raises(ValueError, match="^loop: expected a continuous-time system"):
        loop_margins(control.tf([1.0], [1.0, 1.0], dt=0.1))
