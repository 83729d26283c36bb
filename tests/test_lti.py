"""Tests of raclab.lti: transfer functions, batches, products, S/T and python-control interop."""

from __future__ import annotations

import cmath

import control
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from raclab.errors import InvalidTypeError, InvalidValueError, RaclabError
from raclab.lti import (
    FeedbackTransfer,
    TransferFunction,
    complementary_sensitivity,
    sensitivity,
)

EPS = np.finfo(float).eps

# A handful of points in the closed right half-plane and on the imaginary axis, away from
# every pole used below (all poles are in Re s < 0).
S_POINTS = np.array([0.0, 1.0, 1j, 2j, 0.3 + 0.7j, 5.0 - 2.0j, 40j, 1e3j, 2.5 + 9.0j])


def _rhp_grid(shape, seed=0):
    """Random complex points with Re s >= 0 (no pole of the test functions there)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 5.0, shape) + 1j * rng.uniform(-20.0, 20.0, shape)


def _assert_error_names(excinfo, name: str) -> None:
    """raclab's message convention: the argument name, then 'expected ...', 'received ...'."""
    message = str(excinfo.value)
    assert isinstance(excinfo.value, RaclabError)
    assert name in message
    assert "expected" in message and "received" in message


# ---------------------------------------------------------------------------------------
# evaluation
# ---------------------------------------------------------------------------------------
def test_evaluation_matches_hand_computed_values():
    """G = (s+2)/(s²+2s+2) at s = 0, 1, j, 2j equals 1, 3/5, 0.8−0.6j, 0.2−0.6j."""
    G = TransferFunction([1.0, 2.0], [1.0, 2.0, 2.0])
    s = np.array([[0.0, 1.0], [1j, 2j]])
    expected = np.array([[1.0, 0.6], [0.8 - 0.6j, 0.2 - 0.6j]])
    value = G(s)
    assert value.shape == s.shape
    # Horner on small integers: only the final division rounds.
    np.testing.assert_allclose(value, expected, rtol=4 * EPS, atol=0)


def test_evaluation_with_delay_multiplies_by_exponential():
    """A delay τ multiplies the rational value by e^{-sτ}: at s = j, (0.8−0.6j)·e^{-0.5j}."""
    G = TransferFunction([1.0, 2.0], [1.0, 2.0, 2.0], delay=0.5)
    # One extra complex multiply and exp: a few ulps.
    np.testing.assert_allclose(G(1j), (0.8 - 0.6j) * cmath.exp(-0.5j), rtol=8 * EPS)
    assert G.has_delay and G.delay == 0.5


def test_evaluation_is_vectorized_and_keeps_shape():
    """Evaluation over an array of s has that array's shape and matches the closed form."""
    G = TransferFunction([1.0, 2.0], [1.0, 2.0, 2.0], delay=0.1)
    s = _rhp_grid((3, 4, 5))
    value = G(s)
    assert value.shape == (3, 4, 5)
    expected = (s + 2) / (s**2 + 2 * s + 2) * np.exp(-0.1 * s)
    # Poles at −1 ± j are at distance >= 1 from Re s >= 0: well conditioned, a few ulps.
    np.testing.assert_allclose(value, expected, rtol=1e-14)
    assert np.ndim(G(1j)) == 0  # a scalar s gives a scalar


def test_frequency_response_is_evaluation_on_the_imaginary_axis():
    """frequency_response(ω) is G(jω)."""
    G = TransferFunction([3.0], [1.0, 1.0])
    omega = np.logspace(-2, 3, 50)
    np.testing.assert_array_equal(G.frequency_response(omega), G(1j * omega))


# ---------------------------------------------------------------------------------------
# batches
# ---------------------------------------------------------------------------------------
def test_two_dimensional_coefficients_form_a_batch():
    """A 2-D num with a shared 1-D den is a batch whose rows are the members."""
    B = TransferFunction([[1.0], [2.0], [3.0]], [1.0, 1.0], delay=[0.0, 0.1, 0.2])
    assert B.is_batched and B.batch_size == 3 and len(B) == 3
    s = _rhp_grid((7,))
    for i in range(3):
        member = TransferFunction([i + 1.0], [1.0, 1.0], delay=0.1 * i)
        np.testing.assert_array_equal(B(s)[i], member(s))


def test_gain_array_times_tf_is_memberwise_batch():
    """np.linspace(..)*G and G*ks are batches of len N whose member i equals k_i*G."""
    G = TransferFunction([1.0, 3.0], [1.0, 4.0, 2.0], delay=0.05)
    ks = np.linspace(0.5, 10.0, 7)
    s = _rhp_grid((2, 3))
    for batch in (ks * G, G * ks):
        assert isinstance(batch, TransferFunction)
        assert batch.is_batched and len(batch) == ks.size
        value = batch(s)
        assert value.shape == (ks.size,) + s.shape
        for i, k in enumerate(ks):
            # k·num then Horner versus Horner then k·: one rounding apart.
            np.testing.assert_allclose(value[i], k * G(s), rtol=1e-14)
            single = (k * G)
            assert not single.is_batched
            np.testing.assert_allclose(batch[i](s), single(s), rtol=1e-14)


def test_batch_indexing_returns_single_members():
    """An integer index gives a single TF equal to the single computation; a slice a batch."""
    ks = np.array([1.0, 2.0, 4.0, 8.0])
    G = TransferFunction([1.0], [1.0, 2.0, 1.0], delay=0.3)
    batch = ks * G
    s = _rhp_grid((5,))
    for i, k in enumerate(ks):
        member = batch[i]
        assert isinstance(member, TransferFunction) and not member.is_batched
        np.testing.assert_array_equal(member.num, k * G.num)
        np.testing.assert_array_equal(member.den, G.den)
        assert member.delay == 0.3
        np.testing.assert_array_equal(member(s), batch(s)[i])
    sub = batch[1:3]
    assert sub.is_batched and len(sub) == 2
    np.testing.assert_array_equal(sub(s), batch(s)[1:3])
    assert batch[-1].num[0] == 8.0


def test_batch_evaluation_shape():
    """A batch of B evaluated at s has shape (B,) + s.shape, also for scalar s."""
    batch = np.arange(1.0, 6.0) * TransferFunction([1.0], [1.0, 1.0])
    assert batch(np.ones((2, 3), dtype=complex)).shape == (5, 2, 3)
    assert batch(1j).shape == (5,)


def test_single_tf_has_no_len_or_index():
    """len() and indexing are refused on a single function (TypeError)."""
    G = TransferFunction([1.0], [1.0, 1.0])
    assert not G.is_batched and G.batch_size == 1
    with pytest.raises(TypeError):
        len(G)
    with pytest.raises(TypeError):
        G[0]


def test_coefficients_are_read_only():
    """num and den are immutable views, so a TF cannot be changed after validation."""
    G = TransferFunction([1.0], [1.0, 1.0])
    with pytest.raises(ValueError):
        G.num[0] = 5.0
    with pytest.raises(ValueError):
        G.den[0] = 5.0


# ---------------------------------------------------------------------------------------
# algebra
# ---------------------------------------------------------------------------------------
def test_product_multiplies_polynomials_and_adds_delays():
    """G*H has num = polymul(numG, numH), den = polymul(denG, denH), delay = τG + τH."""
    G = TransferFunction([1.0, 2.0], [1.0, 3.0, 2.0], delay=0.1)
    H = TransferFunction([4.0], [2.0, 1.0], delay=0.25)
    GH = G * H
    # Products of small integers are exact.
    np.testing.assert_array_equal(GH.num, np.polymul(G.num, H.num))
    np.testing.assert_array_equal(GH.den, np.polymul(G.den, H.den))
    assert GH.delay == 0.1 + 0.25
    s = _rhp_grid((20,))
    # Different rounding order, well-conditioned points: a few ulps.
    np.testing.assert_allclose(GH(s), G(s) * H(s), rtol=1e-13)


def test_scalar_gain_scales_numerator_only():
    """3*G and G*3 scale num by 3, keep den and delay."""
    G = TransferFunction([1.0, 2.0], [1.0, 3.0, 2.0], delay=0.2)
    for scaled in (3.0 * G, G * 3.0, 3 * G, np.float64(3.0) * G):
        assert not scaled.is_batched
        np.testing.assert_array_equal(scaled.num, 3.0 * G.num)
        np.testing.assert_array_equal(scaled.den, G.den)
        assert scaled.delay == 0.2


def test_negation():
    """−G has num negated and (−G)(s) = −G(s)."""
    G = TransferFunction([1.0, 2.0], [1.0, 3.0, 2.0], delay=0.2)
    neg = -G
    np.testing.assert_array_equal(neg.num, -G.num)
    np.testing.assert_array_equal(neg.den, G.den)
    s = _rhp_grid((10,))
    np.testing.assert_array_equal(neg(s), -G(s))  # sign flips are exact


def test_product_of_batches_is_memberwise():
    """A batch times a batch of the same length multiplies member by member."""
    G = TransferFunction([1.0], [1.0, 1.0])
    a = np.array([1.0, 2.0, 3.0]) * G
    b = np.array([5.0, 7.0, 11.0]) * TransferFunction([1.0, 1.0], [1.0, 2.0])
    ab = a * b
    s = _rhp_grid((4,))
    for i in range(3):
        np.testing.assert_allclose(ab[i](s), a[i](s) * b[i](s), rtol=1e-14)


def test_product_of_mismatched_batches_raises():
    """Batches of different lengths (3 and 2) cannot be multiplied: a raclab ValueError."""
    G = TransferFunction([1.0], [1.0, 1.0])
    with pytest.raises(InvalidValueError) as excinfo:
        (np.arange(1.0, 4.0) * G) * (np.arange(1.0, 3.0) * G)
    _assert_error_names(excinfo, "num")
    with pytest.raises(InvalidValueError):
        (np.arange(1.0, 4.0) * G) * np.arange(1.0, 3.0)


@pytest.mark.parametrize("gain", ["a", np.nan, np.inf, np.ones((2, 2)), 1j])
def test_bad_gain_raises(gain):
    """A gain that is not a finite real number or 1-D array raises naming 'gain'."""
    G = TransferFunction([1.0], [1.0, 1.0])
    with pytest.raises((InvalidValueError, InvalidTypeError)) as excinfo:
        G * gain
    _assert_error_names(excinfo, "gain")


# ---------------------------------------------------------------------------------------
# sensitivity functions
# ---------------------------------------------------------------------------------------
LOOP = TransferFunction([4.0], np.polymul([1.0, 1.0], [0.1, 1.0]))  # 4/((s+1)(0.1s+1))


def test_sensitivities_sum_to_one():
    """S + T = 1 at many points of the imaginary axis and the right half-plane."""
    S = sensitivity(LOOP)
    T = complementary_sensitivity(LOOP)
    assert isinstance(S, TransferFunction) and isinstance(T, TransferFunction)
    s = np.concatenate([1j * np.logspace(-3, 4, 400), _rhp_grid((400,))])
    # S and T are two rationals with the same den; |S|, |T| <= ~2 here, so the sum is 1 to
    # a few ulps of max(|S|, |T|).
    np.testing.assert_allclose(S(s) + T(s), 1.0, rtol=0, atol=1e-14)


def test_sensitivity_is_one_over_one_plus_loop():
    """S(s) = 1/(1+L(s)) and T(s) = L(s)/(1+L(s)) pointwise for a rational loop."""
    S = sensitivity(LOOP)
    T = complementary_sensitivity(LOOP)
    s = np.concatenate([1j * np.logspace(-3, 4, 400), _rhp_grid((400,))])
    L = 4.0 / ((s + 1) * (0.1 * s + 1))
    # Closed loop stable with |1+L| >= 0.5 on these points: a few ulps of conditioning.
    np.testing.assert_allclose(S(s), 1.0 / (1.0 + L), rtol=1e-13)
    np.testing.assert_allclose(T(s), L / (1.0 + L), rtol=1e-13)
    # The rational S is D/(D+N): definition check on its coefficients.
    np.testing.assert_array_equal(S.num, LOOP.den)
    np.testing.assert_array_equal(S.den, np.polyadd(LOOP.den, LOOP.num))
    np.testing.assert_array_equal(T.num, LOOP.num)


def test_sensitivities_of_a_batch():
    """For a batch of loops, S and T are batches whose members are S and T of each loop."""
    ks = np.array([0.5, 2.0, 8.0])
    G = TransferFunction([1.0], [1.0, 3.0, 2.0])
    S = sensitivity(ks * G)
    T = complementary_sensitivity(ks * G)
    assert S.is_batched and T.is_batched and len(S) == 3
    s = 1j * np.logspace(-2, 3, 100)
    for i, k in enumerate(ks):
        L = k / (s**2 + 3 * s + 2)
        # Well-damped stable loops: a few ulps.
        np.testing.assert_allclose(S(s)[i], 1 / (1 + L), rtol=1e-13)
        np.testing.assert_allclose(T(s)[i], L / (1 + L), rtol=1e-13)


def test_delayed_loop_gives_feedback_transfer():
    """A delayed loop's S and T are FeedbackTransfer objects evaluating 1/(1+L), L/(1+L)."""
    L = TransferFunction([2.0], [1.0, 1.0], delay=0.3)
    S = sensitivity(L)
    T = complementary_sensitivity(L)
    assert isinstance(S, FeedbackTransfer) and isinstance(T, FeedbackTransfer)
    assert S.loop is L
    omega = np.logspace(-2, 3, 500)
    s = 1j * omega
    closed_form = 2.0 / (s + 1) * np.exp(-0.3 * s)
    # The delay must be in: 2e^{-0.3s}/(s+1) has |1+L| >= ~0.6 on the axis, a few ulps.
    np.testing.assert_allclose(S(s), 1 / (1 + closed_form), rtol=1e-13)
    np.testing.assert_allclose(T(s), closed_form / (1 + closed_form), rtol=1e-13)
    np.testing.assert_allclose(S.frequency_response(omega), S(s), rtol=0)
    np.testing.assert_allclose(S(s) + T(s), 1.0, atol=1e-14)
    rational = 2.0 / (s + 1)
    assert np.max(np.abs(S(s) - 1 / (1 + rational))) > 0.1  # the delay changed S


@pytest.mark.parametrize("function", [sensitivity, complementary_sensitivity])
def test_sensitivity_of_non_tf_raises(function):
    """S and T of something that is not a TransferFunction raise naming 'loop'."""
    with pytest.raises(InvalidTypeError) as excinfo:
        function([1.0, 2.0])
    _assert_error_names(excinfo, "loop")


# ---------------------------------------------------------------------------------------
# leading zeros
# ---------------------------------------------------------------------------------------
def test_leading_zeros_are_stripped():
    """Leading zero coefficients are dropped: [0,0,1,2]/[0,1,3,2] is (s+2)/(s²+3s+2)."""
    G = TransferFunction([0.0, 0.0, 1.0, 2.0], [0.0, 1.0, 3.0, 2.0])
    np.testing.assert_array_equal(G.num, [1.0, 2.0])
    np.testing.assert_array_equal(G.den, [1.0, 3.0, 2.0])
    assert G.is_strictly_proper
    # A numerator padded to look improper is proper once stripped.
    assert TransferFunction([0.0, 0.0, 0.0, 5.0], [1.0, 1.0]).num.tolist() == [5.0]


def test_batch_strips_only_common_leading_zero_columns():
    """In a batch a column is dropped only where it is zero in every member."""
    B = TransferFunction([[0.0, 1.0, 0.0], [0.0, 0.0, 2.0]], [[0.0, 1.0, 1.0], [0.0, 1.0, 2.0]])
    np.testing.assert_array_equal(B.num, [[1.0, 0.0], [0.0, 2.0]])
    np.testing.assert_array_equal(B.den, [[1.0, 1.0], [1.0, 2.0]])
    assert not B.is_strictly_proper  # member 0 is s/(s+1)


def test_zero_numerator_is_allowed():
    """The zero function 0/(s+1) is valid and evaluates to 0 (G*0 as well)."""
    G = TransferFunction([1.0], [1.0, 1.0])
    for zero in (TransferFunction([0.0], [1.0, 1.0]), G * 0.0):
        assert zero(1j) == 0


# ---------------------------------------------------------------------------------------
# python-control interop
# ---------------------------------------------------------------------------------------
def test_control_round_trip():
    """to_control then from_control returns the same num and den."""
    G = TransferFunction([2.0, 1.0], [1.0, 3.0, 2.0])
    sys = G.to_control()
    assert isinstance(sys, control.TransferFunction)
    np.testing.assert_array_equal(np.asarray(sys.num[0][0], dtype=float), G.num)
    np.testing.assert_array_equal(np.asarray(sys.den[0][0], dtype=float), G.den)
    back = TransferFunction.from_control(sys)
    np.testing.assert_array_equal(back.num, G.num)
    np.testing.assert_array_equal(back.den, G.den)


def test_from_control_state_space():
    """A StateSpace for 1/(s²+3s+2) converts to that transfer function."""
    sys = control.ss([[0.0, 1.0], [-2.0, -3.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    G = TransferFunction.from_control(sys)
    s = _rhp_grid((50,))
    # ss2tf goes through an eigen/realization computation: ~1e-15 coefficient noise.
    np.testing.assert_allclose(G(s), 1 / (s**2 + 3 * s + 2), rtol=1e-12)
    np.testing.assert_allclose(G.den, [1.0, 3.0, 2.0], rtol=1e-12)


@pytest.mark.parametrize(
    "system, name",
    [
        ("not a system", "system"),
        (control.tf([[[1.0], [1.0]]], [[[1.0, 1.0], [1.0, 2.0]]]), "system"),  # 1x2 MIMO
        (control.tf([1.0], [1.0, -0.5], 0.1), "system"),  # discrete time
    ],
)
def test_from_control_refuses_unusable_systems(system, name):
    """from_control refuses non-systems, MIMO and discrete-time systems, naming 'system'."""
    with pytest.raises((InvalidValueError, InvalidTypeError)) as excinfo:
        TransferFunction.from_control(system)
    _assert_error_names(excinfo, name)


def test_to_control_of_delayed_tf_needs_pade_order():
    """python-control has no pure delay: to_control() of a delayed TF raises on pade_order."""
    G = TransferFunction([1.0], [1.0, 1.0], delay=0.2)
    with pytest.raises(InvalidValueError) as excinfo:
        G.to_control()
    _assert_error_names(excinfo, "pade_order")
    for bad in (0, -1, 1.5, "3"):
        with pytest.raises(InvalidValueError, match="pade_order"):
            G.to_control(pade_order=bad)


@pytest.mark.parametrize("order", [1, 3, 5])
def test_to_control_with_pade_matches_control_pade(order):
    """to_control(pade_order=n) equals rational part times control.pade(τ, n)."""
    G = TransferFunction([2.0, 1.0], [1.0, 3.0, 2.0], delay=0.2)
    pade_num, pade_den = control.pade(0.2, order)
    expected = control.tf([2.0, 1.0], [1.0, 3.0, 2.0]) * control.tf(pade_num, pade_den)
    sys = G.to_control(pade_order=order)
    # Both sides are the same python-control product: coefficients agree exactly.
    np.testing.assert_allclose(sys.num[0][0], expected.num[0][0], rtol=1e-15)
    np.testing.assert_allclose(sys.den[0][0], expected.den[0][0], rtol=1e-15)
    # and the Padé product approximates the delay at low frequency (error ~ (ωτ)^(2n+1)).
    omega = np.array([0.01, 0.1])
    response = sys(1j * omega)
    np.testing.assert_allclose(response, G.frequency_response(omega), rtol=1e-4)


def test_batch_to_control_raises():
    """A batch has no single python-control equivalent: to_control() raises."""
    batch = np.array([1.0, 2.0]) * TransferFunction([1.0], [1.0, 1.0])
    with pytest.raises(InvalidValueError) as excinfo:
        batch.to_control()
    _assert_error_names(excinfo, "batch")


# ---------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "num, den, delay, name",
    [
        ([np.nan], [1.0, 1.0], 0.0, "num"),
        ([1.0, np.inf], [1.0, 1.0], 0.0, "num"),
        ([1.0], [1.0, np.nan], 0.0, "den"),
        ([1.0], [-np.inf, 1.0], 0.0, "den"),
        ("abc", [1.0, 1.0], 0.0, "num"),
        (["a"], [1.0, 1.0], 0.0, "num"),
        ([1.0], "x", 0.0, "den"),
        ([], [1.0, 1.0], 0.0, "num"),
        ([1.0], [], 0.0, "den"),
        ([1.0], [0.0, 0.0], 0.0, "den"),
        ([1.0], [[1.0, 1.0], [0.0, 0.0]], 0.0, "den"),  # one member has a zero den
        ([1.0, 0.0, 0.0], [1.0, 1.0], 0.0, "num"),  # improper
        ([[1.0]], [[[1.0, 1.0]]], 0.0, "den"),  # 3-D
        ([1.0], [1.0, 1.0], -0.1, "delay"),
        ([1.0], [1.0, 1.0], np.inf, "delay"),
        ([1.0], [1.0, 1.0], np.nan, "delay"),
        ([1.0], [1.0, 1.0], "a", "delay"),
        ([1.0], [1.0, 1.0], [[0.1]], "delay"),
        ([[1.0], [2.0]], [[1.0, 1.0], [1.0, 2.0], [1.0, 3.0]], 0.0, "num"),  # lengths 2, 3
        ([[1.0], [2.0]], [[1.0, 1.0], [1.0, 2.0], [1.0, 3.0]], 0.0, "den"),
        ([[1.0], [2.0]], [1.0, 1.0], [0.1, 0.2, 0.3], "delay"),
    ],
)
def test_invalid_arguments_raise_naming_the_argument(num, den, delay, name):
    """Each invalid argument raises a raclab ValueError/TypeError whose message names it."""
    with pytest.raises((InvalidValueError, InvalidTypeError)) as excinfo:
        TransferFunction(num, den, delay)
    assert isinstance(excinfo.value, (ValueError, TypeError))
    _assert_error_names(excinfo, name)


def test_non_numeric_string_is_a_type_error():
    """A string for coefficients is an InvalidTypeError (a TypeError), not a ValueError."""
    with pytest.raises(InvalidTypeError, match="num"):
        TransferFunction("1 2", [1.0, 1.0])


# ---------------------------------------------------------------------------------------
# properties
# ---------------------------------------------------------------------------------------
_coefficient = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False,
                         allow_subnormal=False)
_leading = st.one_of(st.floats(0.1, 10.0), st.floats(-10.0, -0.1))


@st.composite
def proper_tfs(draw):
    """A random proper rational G = N/D of order 1..4 (coefficients highest first)."""
    order = draw(st.integers(1, 4))
    den = [draw(_leading)] + draw(st.lists(_coefficient, min_size=order, max_size=order))
    num_order = draw(st.integers(0, order))
    num = draw(st.lists(_coefficient, min_size=num_order + 1, max_size=num_order + 1))
    # Pad the numerator with leading zeros sometimes, to exercise stripping.
    num = [0.0] * draw(st.integers(0, 2)) + num
    return np.array(num), np.array(den)


_points = st.complex_numbers(max_magnitude=50.0, allow_nan=False, allow_infinity=False,
                             allow_subnormal=False)


def _horner_scale(coefficients, s):
    """Σ|a_i||s|^i: the rounding error of Horner's rule is at most ~2n·eps times this."""
    return np.polyval(np.abs(coefficients), abs(s))


@settings(max_examples=150, deadline=None, database=None)
@given(proper_tfs(), st.lists(_points, min_size=1, max_size=8))
def test_evaluation_equals_polyval_ratio(coefficients, points):
    """For random proper G = N/D, G(s) equals np.polyval(N, s)/np.polyval(D, s)."""
    num, den = coefficients
    s = np.array(points, dtype=complex)
    expected_den = np.polyval(den, s)
    assume(np.all(np.abs(expected_den) > 1e-6 * _horner_scale(den, s) + 1e-300))
    G = TransferFunction(num, den)
    expected = np.polyval(num, s) / expected_den
    # The same Horner recurrence (stripped leading zeros contribute exact zeros): agreement
    # to rounding; 1e-13 relative to |N|/|D| scale leaves room for a different FMA order.
    scale = _horner_scale(num, s) / np.abs(expected_den)
    np.testing.assert_array_less(np.abs(G(s) - expected), 1e-13 * scale + 1e-300)


@settings(max_examples=150, deadline=None, database=None)
@given(proper_tfs(), proper_tfs(), _points)
def test_product_evaluates_to_product_of_values(g_coefficients, h_coefficients, s):
    """(G*H)(s) == G(s)*H(s) for random proper rational G, H."""
    (ng, dg), (nh, dh) = g_coefficients, h_coefficients
    G = TransferFunction(ng, dg)
    H = TransferFunction(nh, dh)
    # Stay away from poles (|D| tiny against its coefficients) and from numerator zeros.
    assume(abs(np.polyval(dg, s)) > 1e-6 * _horner_scale(dg, s))
    assume(abs(np.polyval(dh, s)) > 1e-6 * _horner_scale(dh, s))
    product_den = np.polyval(dg, s) * np.polyval(dh, s)
    product_num = np.polyval(ng, s) * np.polyval(nh, s)
    # no underflow: a subnormal value has lost the precision the bound below assumes
    tiny = np.finfo(float).tiny
    assume(abs(product_num) > tiny and abs(product_den) > tiny)
    # Rounding bound for polynomial products evaluated by Horner: ~(deg)·eps·Σ|c_i||s|^i
    # with |c| <= |a|*|b| coefficientwise, relative to the value; skip ill-conditioned points.
    cond_den = _horner_scale(dg, s) * _horner_scale(dh, s) / abs(product_den)
    cond_num = _horner_scale(ng, s) * _horner_scale(nh, s) / abs(product_num)
    assume(cond_den < 1e6 and cond_num < 1e6)
    expected = G(s) * H(s)
    tolerance = 32 * EPS * (cond_den + cond_num)
    assert abs((G * H)(s) - expected) <= tolerance * abs(expected) + 1e-300


def test_to_dict_gives_the_coefficients_and_a_delay_only_when_there_is_one():
    """TransferFunction.to_dict: num and den as lists, highest power first, and the delay
    when it is not zero (one per member for a batch)."""
    assert TransferFunction([2.0], [1.0, 3.0]).to_dict() == {"num": [2.0], "den": [1.0, 3.0]}
    assert TransferFunction([2.0], [1.0, 3.0], 0.5).to_dict()["delay"] == 0.5
    batch = TransferFunction([[1.0], [2.0]], [1.0, 1.0], [0.0, 0.1])
    assert batch.to_dict() == {"num": [[1.0], [2.0]], "den": [[1.0, 1.0], [1.0, 1.0]],
                               "delay": [0.0, 0.1]}
