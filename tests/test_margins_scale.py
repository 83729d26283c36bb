"""Margins at any scale: L(s) and L(s/R) give the same figures, frequencies times R."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from raclab import TransferFunction, loop_margins
from raclab.errors import InvalidValueError
from raclab.margins import peak_gain

# Relative agreement the issue asks of L(s) against L(s/R) (R from 1e-4 to 1e5)
SCALE = 1e-9


def rescaled(loop: TransferFunction, ratio: float) -> TransferFunction:
    """L(s/R): the coefficient of s^k divided by R^k, the delay divided by R."""
    def substitute(coefficients):
        powers = np.arange(len(coefficients) - 1, -1, -1)
        return np.asarray(coefficients, float) / float(ratio) ** powers
    return TransferFunction(substitute(loop.num), substitute(loop.den), loop.delay / ratio)


@st.composite
def wide_loops(draw, delayed: bool):
    """Loops of order 1 to 12 with poles spread over four decades, real or lightly damped
    pairs, some zeros, a gain that puts |L(0)| between 0.1 and 100 and, when ``delayed``,
    a delay of 0.01 to 3 time constants of the slowest pole (shorter where |L| stays above
    1e-3 far beyond it, so that the crossovers stay few)."""
    order = draw(st.integers(1, 12))
    poles = []
    while len(poles) < order:
        modulus = 10.0 ** draw(st.floats(-2.0, 2.0))
        if order - len(poles) >= 2 and draw(st.booleans()):
            zeta = draw(st.floats(0.05, 0.95))
            pair = modulus * (-zeta + 1j * math.sqrt(1 - zeta * zeta))
            poles += [pair, pair.conjugate()]
        else:
            poles.append(-modulus)
    zeros = [-(10.0 ** draw(st.floats(-2.0, 2.0))) for _ in range(draw(st.integers(0, order - 1)))]
    den = np.real(np.poly(poles))
    num = np.real(np.poly(zeros)) if zeros else np.ones(1)
    gain = 10.0 ** draw(st.floats(-1.0, 2.0)) * abs(den[-1] / num[-1])
    loop = TransferFunction(gain * num, den)
    if not delayed:
        return loop
    # at most about 50 phase crossovers above |L| = 1e-3 (the floor the test lists to)
    omega = np.geomspace(1e-4, 1e16, 2001)
    band = omega[np.abs(loop.frequency_response(omega)) >= 1e-3]
    longest = 300.0 / band[-1] if band.size else math.inf
    delay = min(10.0 ** draw(st.floats(-2.0, math.log10(3.0))) / min(abs(p) for p in poles),
                longest)
    return TransferFunction(gain * num, den, delay)


def _well_conditioned(loop: TransferFunction, m) -> bool:
    """No crossover where |L| or ∠L barely passes its level (a near-tangent crossing moves
    by √ε, not ε, under rounding), and no closed-loop pole near the axis."""
    for omega in m.gain_crossovers_rad_s:
        h = 1e-4 * omega
        slope = np.log(np.abs(loop.frequency_response([omega - h, omega + h])))
        if abs(slope[1] - slope[0]) / 2e-4 < 1e-3:
            return False
    return m.disk_margin > 1e-3 or not m.closed_loop_stable


def assert_same_figures(a, b, ratio: float) -> None:
    """Figures of L(s) (a) and L(s/R) (b): equal, frequencies times R, delays over R."""
    assert a.closed_loop_stable == b.closed_loop_stable
    assert a.closed_loop_unstable_poles == b.closed_loop_unstable_poles
    assert a.closed_loop_axis_poles == b.closed_loop_axis_poles
    assert b.gain_crossovers_rad_s == pytest.approx(a.gain_crossovers_rad_s * ratio, rel=SCALE)
    assert b.phase_margins_deg == pytest.approx(a.phase_margins_deg, rel=SCALE, abs=1e-9)
    assert b.phase_crossovers_rad_s == pytest.approx(a.phase_crossovers_rad_s * ratio, rel=SCALE)
    assert b.gain_margins == pytest.approx(a.gain_margins, rel=SCALE)
    assert b.delay_margin_s == pytest.approx(a.delay_margin_s / ratio, rel=SCALE)
    for name in ("peak_sensitivity", "peak_complementary_sensitivity", "disk_margin"):
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=SCALE), name


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(wide_loops(delayed=False), st.floats(-4.0, 5.0))
def test_rational_margins_are_scale_invariant(loop, log_ratio):
    """Rational loops of order up to 12: every figure of L(s/R) is that of L(s), its
    frequencies times R, for R from 1e-4 to 1e5."""
    ratio = 10.0 ** log_ratio
    a = loop_margins(loop)
    assume(_well_conditioned(loop, a))
    assert_same_figures(a, loop_margins(rescaled(loop, ratio)), ratio)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(wide_loops(delayed=True), st.floats(-4.0, 5.0))
def test_delayed_margins_are_scale_invariant(loop, log_ratio):
    """The same for delayed loops (the delay divided by R), crossovers listed to the same
    floor of |L|."""
    ratio = 10.0 ** log_ratio
    a = loop_margins(loop, crossover_floor=1e-3)
    assume(_well_conditioned(loop, a) and a.phase_crossovers_rad_s.size <= 200)
    assert_same_figures(a, loop_margins(rescaled(loop, ratio), crossover_floor=1e-3), ratio)


def test_fast_lag_equals_its_unit_scale_twin():
    """2/(1e-3 s + 1)^6 is 2/(s + 1)^6 at 1000 times the frequency (the issue's reproducer)."""
    slow = TransferFunction([2.0], np.poly1d([1.0, 1.0]) ** 6)
    a = loop_margins(slow)
    b = loop_margins(rescaled(slow, 1000.0))
    assert_same_figures(a, b, 1000.0)
    assert b.gain_crossovers_rad_s == pytest.approx([1000 * math.sqrt(2 ** (1 / 3) - 1)],
                                                    rel=SCALE)


def test_peak_gain_is_scale_invariant():
    """sup|G| of a resonant triple mode is the same at any frequency scale."""
    g = TransferFunction([1.0], np.poly1d([1.0, 0.2, 1.0]) ** 3)
    value, omega = peak_gain(g)
    for ratio in (1e-4, 3.7, 1e5):
        v, w = peak_gain(rescaled(g, ratio))
        assert v == pytest.approx(value, rel=SCALE) and w == pytest.approx(omega * ratio, rel=SCALE)


def test_unrepresentable_loop_is_refused():
    """1e200/(s+1) cannot be scaled into double range (|L(0)|² overflows): a clear error,
    not a wrong number."""
    with pytest.raises(InvalidValueError, match="loop: expected coefficients"):
        loop_margins(TransferFunction([1e200], [1.0, 1.0]))


def _balance_by_numpy(num, den):
    """The least-squares power-of-two scaling of _poly.balance written with numpy array
    operations (the form the compiled kernel replaced)."""
    width = den.shape[1]
    powers = np.arange(width - 1, -1, -1, dtype=float)
    coefficients = np.concatenate([num, den], axis=1)
    k = np.concatenate([powers, powers])
    nonzero = coefficients != 0.0
    logs = np.zeros_like(coefficients)
    np.log2(np.abs(coefficients), out=logs, where=nonzero)
    count = nonzero.sum(axis=1)
    dk = (k - ((k * nonzero).sum(axis=1) / count)[:, None]) * nonzero
    centred = logs - ((logs * nonzero).sum(axis=1) / count)[:, None]
    variance = (dk * dk).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(variance > 0.0, (dk * centred).sum(axis=1) / variance, 0.0)
    e = np.rint(-slope).astype(np.int64)
    shifted = logs + k * e[:, None]
    g = np.rint(0.5 * (np.where(nonzero, shifted, -np.inf).max(axis=1)
                       + np.where(nonzero, shifted, np.inf).min(axis=1))).astype(np.int64)
    scaled = np.ldexp(coefficients, (k[None, :] * e[:, None]).astype(np.int64) - g[:, None])
    return scaled[:, :width], scaled[:, width:], e


@pytest.mark.parametrize("width", [1, 2, 3, 5, 8, 13])
def test_balance_is_the_numpy_least_squares_scaling_to_the_bit(width):
    """The compiled scaling sums as numpy does, so its exponents are the numpy form's even
    where small-integer coefficients make the fitted slope a tie between two integers."""
    from raclab import _poly

    rng = np.random.default_rng(width)
    rows = 20_000
    den = rng.integers(1, 17, (rows, width)) * 2.0 ** rng.integers(-30, 30, (rows, width))
    num = rng.integers(-8, 9, (rows, width)) * 2.0 ** rng.integers(-30, 30, (rows, width))
    num[np.all(num == 0, axis=1), -1] = 1.0
    for got, want in zip(_poly.balance(num, den), _balance_by_numpy(num, den)):
        np.testing.assert_array_equal(got, want)
