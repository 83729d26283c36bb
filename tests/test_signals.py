"""Tests of raclab.signals: each signal against its formula, noise statistics, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from raclab.errors import InvalidTypeError, InvalidValueError, RaclabError
from raclab.signals import (
    BandLimitedNoise,
    Constant,
    Sampled,
    Signal,
    Sinusoids,
    SquareWave,
    Step,
    Sum,
    as_signal,
)
from support import assert_names

# The spec benchmark's step grid: t = step·dt, dt = 5e-4, 20 s.
BENCHMARK_T = np.arange(40001) * 5.0e-4


# -- deterministic signals -----------------------------------------------------------------
def test_constant_is_its_value_everywhere_and_keeps_the_shape():
    """Constant(v).sample(t) is v at every time, in the shape of t."""
    t = np.linspace(0.0, 3.0, 12).reshape(3, 4)
    out = Constant(2.5).sample(t)
    assert out.shape == (3, 4)
    assert np.all(out == 2.5)


def test_step_switches_at_its_time_inclusive():
    """Step(time, after, before) is `before` for t < time and `after` from t = time on."""
    step = Step(time=1.0, after=3.0, before=-2.0)
    t = np.array([0.0, 0.999999, 1.0, 1.000001, 5.0])
    np.testing.assert_array_equal(step.sample(t), [-2.0, -2.0, 3.0, 3.0, 3.0])


def test_sinusoids_reproduce_the_spec_reference_bit_for_bit():
    """Sinusoids((0.30, 0.15), (0.5, 1.7), offset=1) is exactly 1 + 0.30 sin 0.5t + 0.15 sin 1.7t.

    The spec listing evaluates the reference with math.sin term by term; equality is exact
    (no tolerance) because the compiled kernel performs the same operations in that order.
    """
    reference = Sinusoids((0.30, 0.15), (0.5, 1.7), offset=1.0)
    expected = np.array([1.0 + 0.30 * math.sin(0.5 * t) + 0.15 * math.sin(1.7 * t)
                         for t in BENCHMARK_T.tolist()])
    np.testing.assert_array_equal(reference.sample(BENCHMARK_T), expected)


def test_sinusoids_with_phases_match_the_formula():
    """offset + Σ a_i sin(ω_i t + φ_i), with phases, on a 2-D time array."""
    sig = Sinusoids((0.5, -2.0, 0.1), (1.0, 3.0, 40.0), offset=-0.25, phases_rad=(0.3, -1.0, 2.0))
    t = np.linspace(0.0, 7.0, 60).reshape(6, 10)
    expected = (-0.25 + 0.5 * np.sin(1.0 * t + 0.3) - 2.0 * np.sin(3.0 * t - 1.0)
                + 0.1 * np.sin(40.0 * t + 2.0))
    out = sig.sample(t)
    assert out.shape == t.shape
    # numpy's vectorised sin and math.sin may differ by an ulp; 1e-14 is a few ulps of |r|<3
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-14)


def test_sinusoids_without_terms_are_the_offset():
    """No amplitudes: the signal is its offset."""
    np.testing.assert_array_equal(Sinusoids(offset=0.7).sample(np.array([0.0, 1.0, 2.0])), 0.7)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(0, 50), st.floats(-3, 3)), min_size=1,
                max_size=4),
       st.floats(-2, 2))
def test_sinusoids_property_equal_to_termwise_math_sin(terms, offset):
    """For any terms, sample(t) equals offset + Σ a sin(ω t + φ) summed in the written order."""
    amplitudes, frequencies, phases = zip(*terms)
    sig = Sinusoids(amplitudes, frequencies, offset=offset, phases_rad=phases)
    t = np.linspace(0.0, 10.0, 17)
    expected = []
    for ti in t.tolist():
        value = offset
        for a, w, p in terms:
            value = value + a * math.sin(w * ti + p)
        expected.append(value)
    np.testing.assert_array_equal(sig.sample(t), expected)  # same operations, same order


def test_square_wave_is_plus_for_the_first_half_period():
    """SquareWave: offset + amplitude on [0, T/2), offset − amplitude on [T/2, T), periodic."""
    wave = SquareWave(amplitude=2.0, period_s=4.0, offset=1.0)
    t = np.array([0.0, 1.0, 1.999, 2.0, 3.5, 4.0, 5.0, 6.5])
    np.testing.assert_array_equal(wave.sample(t), [3.0, 3.0, 3.0, -1.0, -1.0, 3.0, 3.0, -1.0])


def test_sampled_interpolates_linearly_and_holds_outside():
    """Sampled: linear between knots, equal to the values at the knots, held outside."""
    sig = Sampled(times_s=(0.0, 1.0, 3.0), values=(1.0, 3.0, -1.0))
    t = np.array([-5.0, 0.0, 0.25, 1.0, 2.0, 2.5, 3.0, 10.0])
    # the interpolation weights 0.25, 0.5, 0.75 are exact binary fractions: equality is exact
    np.testing.assert_array_equal(sig.sample(t), [1.0, 1.0, 1.5, 3.0, 1.0, 0.0, -1.0, -1.0])


def test_sum_and_plus_add_signals_and_numbers():
    """Sum(terms) and the + operator sample to the sum of their terms; numbers become Constants."""
    a = Sinusoids((1.0,), (2.0,))
    b = Step(time=0.5, after=2.0)
    t = np.linspace(0.0, 1.0, 11)
    expected = a.sample(t) + b.sample(t) + 0.25
    np.testing.assert_array_equal(Sum((a, b, 0.25)).sample(t), expected)
    combined = a + b + 0.25
    assert isinstance(combined, Sum)
    np.testing.assert_array_equal(combined.sample(t), expected)
    assert Sum().sample(t).tolist() == [0.0] * 11


def test_as_signal_keeps_signals_and_wraps_numbers():
    """as_signal: a Signal as is, a number as a Constant of that value."""
    step = Step()
    assert as_signal(step, "x") is step
    assert as_signal(3, "x") == Constant(3.0)
    assert as_signal(np.float64(-1.5), "x") == Constant(-1.5)


# -- band-limited noise ----------------------------------------------------------------------
NOISE_T = np.arange(200_000) * 0.01  # 2000 s at 10 ms


def test_noise_same_seed_same_samples_different_seed_differs():
    """BandLimitedNoise is reproducible from its seed, and another seed gives other samples."""
    t = NOISE_T[:5000]
    first = BandLimitedNoise(0.3, 20.0, seed=7).sample(t)
    np.testing.assert_array_equal(first, BandLimitedNoise(0.3, 20.0, seed=7).sample(t))
    other = BandLimitedNoise(0.3, 20.0, seed=8).sample(t)
    assert not np.allclose(first, other)


def test_noise_stationary_std_is_the_requested_std():
    """The sample standard deviation of a long record is ``std``.

    With an AR(1) correlation ρ = e^{-ωΔt} = e^{-1} and N = 2e5 samples the sample variance
    has relative standard error sqrt(2(1+ρ²)/(N(1−ρ²))) ≈ 3.6e-3, i.e. ≈ 1.8e-3 on the std;
    a 1 % tolerance is more than 5 standard errors.
    """
    samples = BandLimitedNoise(std=0.7, bandwidth_rad_s=100.0, seed=3).sample(NOISE_T)
    assert samples.std() == pytest.approx(0.7, rel=0.01)
    # the mean of a zero-mean AR(1): standard error σ sqrt((1+ρ)/(N(1−ρ))) ≈ 3.3e-3
    assert abs(samples.mean()) < 0.02


@pytest.mark.parametrize("bandwidth", [10.0, 100.0])
def test_noise_lag_one_autocorrelation_is_exp_minus_bandwidth_dt(bandwidth):
    """The lag-1 autocorrelation of the samples is e^{-ω·Δt} (exact first-order filter).

    The estimate's standard error is sqrt((1−ρ²)/N) <= 2.3e-3 for N = 2e5; tolerance 0.01.
    """
    samples = BandLimitedNoise(std=1.0, bandwidth_rad_s=bandwidth, seed=11).sample(NOISE_T)
    rho = np.corrcoef(samples[:-1], samples[1:])[0, 1]
    assert rho == pytest.approx(math.exp(-bandwidth * 0.01), abs=0.01)


def test_noise_lower_bandwidth_is_smoother():
    """Lower bandwidth gives smaller sample-to-sample increments at the same std.

    E[(n_{k+1} − n_k)²] = 2σ²(1 − e^{-ωΔt}): 2(1 − e^{-0.1}) ≈ 0.19 at ω = 10 against
    2(1 − e^{-1}) ≈ 1.26 at ω = 100 (σ = 1); each estimate is within 2 % of its value.
    """
    smooth = BandLimitedNoise(1.0, 10.0, seed=5).sample(NOISE_T)
    rough = BandLimitedNoise(1.0, 100.0, seed=5).sample(NOISE_T)
    ms_smooth = np.mean(np.diff(smooth) ** 2)
    ms_rough = np.mean(np.diff(rough) ** 2)
    assert ms_smooth == pytest.approx(2.0 * (1.0 - math.exp(-0.1)), rel=0.03)
    assert ms_rough == pytest.approx(2.0 * (1.0 - math.exp(-1.0)), rel=0.03)
    assert ms_smooth < 0.2 * ms_rough


def test_noise_std_is_independent_of_the_sample_spacing():
    """The exact discretization keeps the std on a non-uniform grid (large and small steps)."""
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.001, 0.05, 200_000))
    samples = BandLimitedNoise(std=2.0, bandwidth_rad_s=50.0, seed=1).sample(t)
    # the correlation is weaker than on the uniform 10 ms grid above: 1 % is again > 5 errors
    assert samples.std() == pytest.approx(2.0, rel=0.01)


def test_noise_zero_std_and_empty_grid():
    """std = 0 gives zeros; an empty time array gives an empty sample."""
    np.testing.assert_array_equal(BandLimitedNoise(std=0.0).sample(np.linspace(0, 1, 5)), 0.0)
    assert BandLimitedNoise().sample(np.zeros(0)).shape == (0,)


# -- validation ------------------------------------------------------------------------------
@pytest.mark.parametrize("make, name", [
    (lambda: Constant(math.nan), "value"),
    (lambda: Step(time=math.inf), "time"),
    (lambda: Step(after=math.nan), "after"),
    (lambda: Sinusoids((1.0, 2.0), (1.0,)), "frequencies_rad_s"),
    (lambda: Sinusoids((1.0,), (1.0,), phases_rad=(0.0, 1.0)), "phases_rad"),
    (lambda: Sinusoids((math.nan,), (1.0,)), "amplitudes"),
    (lambda: Sinusoids((1.0,), (1.0,), offset=math.inf), "offset"),
    (lambda: SquareWave(period_s=0.0), "period_s"),
    (lambda: SquareWave(amplitude=math.nan), "amplitude"),
    (lambda: BandLimitedNoise(std=-1.0), "std"),
    (lambda: BandLimitedNoise(bandwidth_rad_s=0.0), "bandwidth_rad_s"),
    (lambda: BandLimitedNoise(seed=-1), "seed"),
    (lambda: Sampled((0.0, 1.0), (1.0,)), "values"),
    (lambda: Sampled((0.0, 0.0), (1.0, 2.0)), "times_s"),
    (lambda: Sampled((1.0, 0.0), (1.0, 2.0)), "times_s"),
])
def test_bad_values_name_the_field(make, name):
    """Each bad value raises InvalidValueError whose message starts with the field name."""
    with pytest.raises(InvalidValueError) as excinfo:
        make()
    assert_names(excinfo, name)


@pytest.mark.parametrize("make, name", [
    (lambda: Constant("1"), "value"),
    (lambda: Step(time=True), "time"),
    (lambda: Sum((Step(), "x")), "terms"),
    (lambda: as_signal("x", "reference"), "reference"),
    (lambda: as_signal(None, "noise"), "noise"),
    (lambda: Step() + "x", "other"),
    (lambda: BandLimitedNoise(seed=1.5), "seed"),  # a seed is an integer
])
def test_bad_types_name_the_field(make, name):
    """A non-number or non-signal raises InvalidTypeError naming the field."""
    with pytest.raises(InvalidTypeError) as excinfo:
        make()
    assert_names(excinfo, name)


@pytest.mark.parametrize("make, name", [
    (lambda: Sinusoids((1.0, "x"), (1.0, 2.0)), "amplitudes"),
    (lambda: Sampled((0.0, 1.0), (1.0, "a")), "values"),
])
def test_non_numeric_entries_name_the_field(make, name):
    """A list with a non-numeric entry raises a raclab error naming the field."""
    with pytest.raises(RaclabError) as excinfo:
        make()
    assert_names(excinfo, name)


def test_signals_are_frozen_and_hashable():
    """Signals are immutable values: equal settings compare and hash equal (batch sharing)."""
    a = Sinusoids([0.3, 0.15], [0.5, 1.7], offset=1.0)
    b = Sinusoids((0.30, 0.15), (0.5, 1.7), offset=1.0)
    assert a == b and hash(a) == hash(b)
    assert isinstance(a, Signal)
    with pytest.raises(AttributeError):
        a.offset = 2.0  # type: ignore[misc]
