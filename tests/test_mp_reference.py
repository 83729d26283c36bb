"""The arbitrary-precision reference (mp_reference.py) checked on its own, before it judges
the engine: known truths from an independent verifier, closed forms, and agreement between
its two independent halves (exact polynomial algebra vs. grid bounds and the argument
principle). No raclab code is used here."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

import mp_reference as R

REL = 1e-9


def lag(tau, m):
    """Coefficients of (τs + 1)^m as numpy expands them (the loops the verifier used)."""
    return [float(c) for c in (np.poly1d([tau, 1.0]) ** m).coeffs]


# -- known truths ------------------------------------------------------------------------
def test_sixth_order_fast_lag():
    """2/(1e-3 s + 1)^6: ω_gc = 1000·√(2^(1/3) − 1), PM 17.918°, DM 6.134e-4 s, Ms 7.22402
    at 562.36 rad/s, disk margin 0.14751; the same for the literal coefficient list."""
    for den in (lag(1e-3, 6), [1e-18, 6e-15, 1.5e-11, 2e-8, 1.5e-5, 6e-3, 1.0]):
        r = R.reference([2.0], den)
        assert r.gain_crossovers == pytest.approx([1000 * math.sqrt(2 ** (1 / 3) - 1)], rel=1e-12)
        assert r.phase_margins_deg == pytest.approx([17.918], abs=5e-4)
        assert r.delay_margin_s == pytest.approx(6.134e-4, rel=1e-4)
        assert r.peak_sensitivity == pytest.approx(7.22402, rel=1e-6)
        assert r.peak_sensitivity_frequency == pytest.approx(562.36, rel=1e-5)
        assert r.disk_margin == pytest.approx(0.14751, rel=1e-4)
        assert r.closed_loop_stable and r.rhp_poles == 0 and r.well_posed


def test_other_wide_scale_truths():
    r = R.reference([2.0], lag(1e-5, 4))
    assert r.peak_sensitivity == pytest.approx(2.40031, rel=1e-5)
    assert r.disk_margin == pytest.approx(0.50773, rel=1e-5)
    r = R.reference([1e12], [float(c) for c in (np.poly1d([1.0, 100.0]) ** 7).coeffs])
    assert r.peak_sensitivity == pytest.approx(1.0053338, rel=1e-7)


def test_peak_gain_of_a_resonant_cube():
    value, where = R.peak_gain([1.0], [float(c) for c in (np.poly1d([1e-8, 2e-5, 1.0]) ** 3).coeffs])
    assert value == pytest.approx(126.899, rel=1e-5)
    assert where == pytest.approx(9899.49, rel=1e-6)


def test_fast_closed_loops_are_stable():
    r = R.reference([1.0], lag(1e-7, 3))
    assert r.closed_loop_stable and r.disk_margin == pytest.approx(1.23433, rel=1e-5)
    poles = sorted(R.closed_loop_poles([1.0], lag(1e-7, 3)), key=lambda t: t[0].imag)
    assert [z for z, _ in poles] == pytest.approx(
        [-5e6 - 8.660254e6j, -2e7, -5e6 + 8.660254e6j], rel=1e-7)
    assert R.reference([0.5], lag(1e-4, 5)).closed_loop_stable
    r = R.reference([1e-14], [1.0, 1.0, 0.0])
    assert r.closed_loop_stable
    roots = [z for z, _ in R.closed_loop_poles([1e-14], [1.0, 1.0, 0.0])]
    assert min(roots, key=abs) == pytest.approx(-1e-14, rel=1e-12)


def test_delayed_small_gain():
    r = R.reference([1e-4], [1.0, 1.0], 1.0)
    assert r.peak_sensitivity == pytest.approx(1.0000467781, rel=1e-10)
    assert r.peak_sensitivity_frequency == pytest.approx(1.75591, rel=1e-5)
    assert r.disk_margin == pytest.approx(1.9998129, rel=1e-7)
    assert r.closed_loop_stable and r.gain_crossovers == []


def test_delayed_undamped_pole_pair():
    """0.04·s·e^{-0.04 s}/((s² + 16)(s + 1)): stable, Ms 11.8487 at 4.00487, disk 0.084550."""
    r = R.reference([0.04, 0.0], [1.0, 1.0, 16.0, 16.0], 0.04)
    assert r.closed_loop_stable and r.rhp_poles == 0 and r.axis_poles == 0
    assert r.peak_sensitivity == pytest.approx(11.8487, rel=1e-5)
    assert r.peak_sensitivity_frequency == pytest.approx(4.00487, abs=5e-6)
    assert r.disk_margin == pytest.approx(0.084550, rel=1e-5)


@pytest.mark.parametrize("den, delay", [(lag(1e-3, 6), 1e-3), (lag(1.0, 6), 1.0)])
def test_delayed_unstable_lags(den, delay):
    r = R.reference([2.0], den, delay)
    assert r.rhp_poles == 2 and not r.closed_loop_stable
    assert r.delay_margin_s == 0.0 and r.disk_margin == 0.0


def test_ill_posed_loop():
    r = R.reference([-1.0, -2.0], [1.0, 1.0])
    assert not r.well_posed and not r.closed_loop_stable
    assert r.high_frequency_gain == 1.0
    assert r.peak_sensitivity == math.inf


def test_delayed_phase_crossings_down_to_the_floor():
    """25·e^{-0.1 s}/(s³ + 10s² + 10s + 10): −180° − k·360° at 2.336, 49.1, 110.9, 173.4,
    236.0 rad/s with |L| from 2.1e-4 down to 1.9e-6."""
    r = R.reference([25.0], [1.0, 10.0, 10.0, 10.0], 0.1)
    assert r.phase_crossovers == pytest.approx([2.336, 49.1, 110.9, 173.4, 236.0], rel=2e-3)
    assert 1 / r.gain_margins[1] == pytest.approx(2.1e-4, rel=0.05)
    assert 1 / r.gain_margins[-1] == pytest.approx(1.9e-6, rel=0.05)
    coarse = R.reference([25.0], [1.0, 10.0, 10.0, 10.0], 0.1, floor=1e-3)
    assert coarse.phase_crossovers == pytest.approx(r.phase_crossovers[:1], rel=1e-14)


# -- closed forms ------------------------------------------------------------------------
@pytest.mark.parametrize("k", [2.0, 4.0, 7.5])
def test_triple_pole_closed_form(k):
    r = R.reference([k], [1.0, 3.0, 3.0, 1.0])
    w_gc = math.sqrt(k ** (2 / 3) - 1)
    assert r.phase_crossovers == pytest.approx([math.sqrt(3)], rel=1e-15)
    assert r.gain_margins == pytest.approx([8 / k], rel=1e-15)
    assert r.gain_crossovers == pytest.approx([w_gc], rel=1e-15)
    assert r.phase_margins_deg == pytest.approx([180 - 3 * math.degrees(math.atan(w_gc))], rel=1e-13)
    assert r.closed_loop_stable == (k < 8)


@pytest.mark.parametrize("k, tau", [(2.0, 0.3), (0.5, 1.0), (10.0, 0.05)])
def test_delayed_integrator_closed_form(k, tau):
    """k·e^{-sτ}/s: ω_gc = k, PM = 90° − kτ·180/π, crossings (π/2 + 2πn)/τ with GM = ω/k."""
    r = R.reference([k], [1.0, 0.0], tau, floor=1e-2)
    assert r.gain_crossovers == pytest.approx([k], rel=1e-15)
    assert r.phase_margins_deg == pytest.approx([90 - math.degrees(k * tau)], rel=1e-13)
    expected = [(math.pi / 2 + 2 * math.pi * n) / tau for n in range(len(r.phase_crossovers))]
    assert len(expected) == math.floor((100 * k * tau - math.pi / 2) / (2 * math.pi)) + 1
    assert r.phase_crossovers == pytest.approx(expected, rel=1e-14)
    assert r.gain_margins == pytest.approx([w / k for w in expected], rel=1e-14)
    assert r.closed_loop_stable == (k * tau < math.pi / 2)


def test_neutral_loop_has_no_delay_margin():
    """|L(∞)| >= 1: any delay destabilizes, whatever the crossover formula says."""
    r = R.reference([3.0, 0.5], [1.0, 1.0])
    assert r.closed_loop_stable and r.delay_margin_s == 0.0 and r.notes
    assert R.reference([0.5, 3.0], [1.0, 1.0]).delay_margin_s > 0


# -- the two halves of the reference agree -------------------------------------------------
@pytest.mark.parametrize("num, den", [
    ([2.0], lag(1e-3, 6)),
    ([4.0], [1.0, 3.0, 3.0, 1.0]),
    ([1.0, 0.3], [1.0, 0.2, 25.0, 0.0]),
    ([30.0, -7.0], [1.0, 0.5, 4.0, 1.0]),   # a right-half-plane zero
    ([5.0], [1.0, -1.0, 2.0]),              # open-loop unstable
    ([10.0], [1.0, 0.0, 4.0, 0.0]),         # open-loop axis poles at 0 and ±2j
])
def test_sampling_half_agrees_with_the_algebra(num, den):
    """Branch-and-bound peaks and the argument principle, run on a rational loop, against
    stationary points and the roots of D + N."""
    exact = R.reference(num, den)
    sampled, rhp, axis = R.sampled_figures(num, den, kinds=("S", "T"))
    assert (rhp, axis) == (exact.rhp_poles, exact.axis_poles)
    for kind, value, where, defined in (
            ("S", exact.peak_sensitivity, exact.peak_sensitivity_frequency,
             exact.peak_sensitivity_well_defined),
            ("T", exact.peak_complementary_sensitivity,
             exact.peak_complementary_sensitivity_frequency,
             exact.peak_complementary_sensitivity_well_defined)):
        v, w = sampled[kind]
        if math.isnan(v):
            continue  # the sup is the ω → ∞ limit, which sampling cannot certify
        assert v == pytest.approx(value, rel=1e-11)
        if defined:
            assert w == pytest.approx(where, rel=REL)


def test_semicircle_contributes_degree_times_pi():
    num, den = [2.0, 1.0], [1.0, 3.0, 4.0, 2.0, 0.5]
    for radius in (1e3, 1e5):
        turn = R.semicircle_winding(num, den, 0.2, radius)
        assert turn == pytest.approx(4 * math.pi, abs=1e-2)


def _pade_rhp(num, den, tau, order):
    """Right-half-plane roots of D·P(sτ) + N·P(−sτ), P the (order, order) Padé polynomial."""
    mp = mpmath.mp.clone()
    mp.dps = 30
    c = [mp.factorial(2 * order - k) * mp.factorial(order)
         / (mp.factorial(2 * order) * mp.factorial(k) * mp.factorial(order - k)) * mp.mpf(tau) ** k
         for k in range(order + 1)]
    pos, neg = c[::-1], [ck * (-1) ** k for k, ck in enumerate(c)][::-1]
    a = np.convolve([mp.mpf(x) for x in den], pos)
    b = np.convolve([mp.mpf(x) for x in num], neg)
    poly = list(a[:len(a) - len(b)]) + [x + y for x, y in zip(a[len(a) - len(b):], b)]
    start = [mp.mpc(complex(z)) for z in np.roots([float(x) for x in poly])]
    roots = mp.polyroots(poly, maxsteps=400, extraprec=100, roots_init=start)
    return sum(1 for z in roots if mp.re(z) > 1e-15 * (1 + abs(z)))


@pytest.mark.parametrize("num, den, tau", [
    ([2.0], lag(1.0, 6), 1.0),
    ([0.04, 0.0], [1.0, 1.0, 16.0, 16.0], 0.04),
    ([3.0], [1.0, -0.5], 0.2),
    ([1.5, 0.4], [1.0, 0.3, 2.0, 0.1], 0.8),
])
def test_argument_principle_against_pade(num, den, tau):
    r = R.reference(num, den, tau, floor=1e-3)
    assert _pade_rhp(num, den, tau, 10) == r.rhp_poles == _pade_rhp(num, den, tau, 14)


def test_near_tangent_pairs_are_resolved():
    """max|L| = 1 + δ, δ >= 1e-6: two gain crossovers ~√δ apart, each with |L| = 1."""
    loops = R.near_tangent_loops(np.random.default_rng(7), 12)
    for num, den, _ in loops:
        r = R.reference(num, den)
        peak, _ = R.peak_gain(num, den)
        assert len(r.gain_crossovers) == (2 if peak > 1 else 0)
        loop = R._Loop(num, den, 0.0)
        for w in r.gain_crossovers:
            assert abs(loop.L(R.MP.mpf(w))) == pytest.approx(1, rel=1e-14)


# -- pieces ------------------------------------------------------------------------------
def test_exact_real_root_count_and_multiplicities():
    # (x − 1)²(x − 2)(x² + 1)(x + 3): distinct positive roots 1 and 2
    p = R._mul(R._mul(R._mul([-1, 1], [-1, 1]), [-2, 1]), R._mul([1, 0, 1], [3, 1]))
    assert [float(x) for x in R._positive_real_roots(p)] == [1.0, 2.0]
    roots = R._roots_with_multiplicity([1, 6, 15, 20, 15, 6, 1])  # (s + 1)^6
    assert [(complex(z), m) for z, m in roots] == [(-1 + 0j, 6)]


def test_generators():
    rng = np.random.default_rng(0)
    for name, make in R.LOOP_CLASSES.items():
        loops = make(rng, 6)
        assert len(loops) == 6
        for num, den, tau in loops:
            assert all(math.isfinite(c) for c in list(num) + list(den))
            assert (tau > 0) == name.startswith("delayed")
            if tau > 0:
                assert len(R._strip_leading([float(c) for c in num])) < len(den)
    for num, den, tau in R.delayed_undamped_loops(np.random.default_rng(1), 6):
        fac = R._Factored(R._Loop(num, den, tau))
        assert sum(m for a, _, m in fac.poles if a == 0.0) == 2  # s² + w² kept exact


def test_closed_loop_poles_next_to_the_axis():
    """k·e^{-0.5 s}/s has a closed-loop pair on the axis at kτ = π/2: 1e-9 either side
    decides stability, and float π (just below π) is stable with an enormous Ms."""
    below = R.reference([math.pi * (1 - 1e-9)], [1.0, 0.0], 0.5, floor=1e-2)
    above = R.reference([math.pi * (1 + 1e-9)], [1.0, 0.0], 0.5, floor=1e-2)
    assert below.closed_loop_stable and below.rhp_poles == 0
    assert above.rhp_poles == 2 and above.axis_poles == 0
    at = R.reference([math.pi], [1.0, 0.0], 0.5, floor=1e-2)
    assert at.closed_loop_stable and at.peak_sensitivity > 1e15
    assert at.phase_crossovers[:2] == pytest.approx([math.pi, 5 * math.pi], rel=1e-15)
