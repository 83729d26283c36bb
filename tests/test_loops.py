"""Tests of raclab.loops: plant, unmodeled dynamics, reference model, loop, frozen loops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from raclab.errors import InvalidTypeError, InvalidValueError
from raclab.laws import GradientLaw
from raclab.loops import (
    Actuator,
    AdaptiveLoop,
    FirstOrderLag,
    OutputFeedback,
    Plant,
    ReferenceModel,
    Regressor,
    SecondOrderMode,
    Sensor,
    StateFeedback,
    StateSpaceDynamics,
    TransportDelay,
)
from raclab.signals import Constant, Sinusoids
from support import assert_names

# Points of the closed right half-plane and the imaginary axis, away from every pole below
# (the only right-half-plane poles used are 0 and 0.5; s = 0 is excluded where it is a pole).
S_POINTS = np.array([0.0, 0.4, 1j, 3j, 0.3 + 0.7j, 2.0 - 5.0j, 17j, 40j, 300j, 1e3j])

# Polynomial evaluation of degree <= 5 at |s| <= 1e3 with coefficients up to ~1e3: the relative
# rounding is a few 1e-16 per operation; 1e-12 leaves a wide margin and still catches any error
# in a coefficient.
TF_RTOL = 1e-12


def benchmark_loop(**overrides) -> AdaptiveLoop:
    """The spec section 9 loop: 1/(s+1) plant, two actuator poles, model 2/(s+2)."""
    settings = dict(
        plant=Plant([[-1.0]], [1.0]), reference_model=ReferenceModel([[-2.0]], [2.0]),
        controller=StateFeedback(),
        law=GradientLaw(8.0, "output"),
        actuator=Actuator((FirstOrderLag(0.05), FirstOrderLag(0.02)), u_max=30.0),
        reference=Sinusoids((0.30, 0.15), (0.5, 1.7), offset=1.0),
    )
    settings.update(overrides)
    return AdaptiveLoop(**settings)


def rohrs_loop(**overrides) -> AdaptiveLoop:
    """Rohrs et al. (1985): 2/(s+1) with the unmodeled mode 229/(s²+30s+229), model 3/(s+3)."""
    settings = dict(
        plant=Plant([[-1.0]], [2.0]), reference_model=ReferenceModel([[-3.0]], [3.0]),
        controller=OutputFeedback(), law=GradientLaw(1.0, "output"),
        actuator=Actuator((SecondOrderMode(math.sqrt(229.0), 15.0 / math.sqrt(229.0)),)),
    )
    settings.update(overrides)
    return AdaptiveLoop(**settings)


# -- plant ------------------------------------------------------------------------------------
def test_plant_defaults_measure_the_first_state():
    """C defaults to [1, 0, ..., 0]; order is the size of A."""
    plant = Plant([[0.0, 1.0], [-2.0, -3.0]], [0.0, 1.0])
    np.testing.assert_array_equal(plant.C, [[1.0, 0.0]])
    assert plant.order == 2
    assert plant.theta_star == ()


@pytest.mark.parametrize("make, name", [
    (lambda: Plant([[1.0, 2.0]], [1.0]), "A"),                           # not square
    (lambda: Plant([[1.0, 2.0], [3.0, 4.0]], [1.0]), "B"),               # B of the wrong size
    (lambda: Plant([[-1.0, 0.0], [0.0, -2.0]], [1.0, 0.0], C=[1.0, 0.0, 0.0]), "C"),
    (lambda: Plant([[math.nan]], [1.0]), "A"),
    (lambda: Plant([[-1.0]], [math.inf]), "B"),
    (lambda: Plant([[-1.0]], [1.0], C=[math.nan]), "C"),
    (lambda: Plant([[-1.0]], [1.0], input_effectiveness=0.0), "input_effectiveness"),
    (lambda: Plant([[-1.0]], [1.0], input_effectiveness=math.inf), "input_effectiveness"),
    (lambda: Plant([[-1.0]], [1.0], theta_star=(1.0,)), "theta_star"),
    (lambda: Plant([[-1.0]], [1.0], regressor=Regressor(("state", "bias")), theta_star=(1.0,)),
     "theta_star"),
])
def test_plant_bad_values_name_the_field(make, name):
    """Wrong shapes, non-finite entries, zero effectiveness or θ* of the wrong size are refused."""
    with pytest.raises(InvalidValueError) as excinfo:
        make()
    assert_names(excinfo, name)


def test_plant_bad_types_name_the_field():
    """A string matrix or a non-Regressor regressor is a type error naming the field."""
    with pytest.raises(InvalidTypeError) as excinfo:
        Plant("abc", [1.0])
    assert_names(excinfo, "A")
    with pytest.raises(InvalidTypeError) as excinfo:
        Plant([[-1.0]], [1.0], regressor=("state",))
    assert_names(excinfo, "regressor")


def test_plant_matrices_are_read_only():
    """A validated plant cannot be mutated through its arrays."""
    plant = Plant([[-1.0]], [1.0])
    with pytest.raises(ValueError):
        plant.A[0, 0] = 5.0


def test_plant_transfer_function_closed_form():
    """P(s) = Λ C(sI − A)⁻¹B: [[0,1],[−2,−3]], B = e2, Λ = 2 gives 2/(s² + 3s + 2)."""
    plant = Plant([[0.0, 1.0], [-2.0, -3.0]], [0.0, 1.0], input_effectiveness=2.0)
    tf = plant.transfer_function()
    expected = 2.0 / (S_POINTS ** 2 + 3.0 * S_POINTS + 2.0)
    np.testing.assert_allclose(tf(S_POINTS), expected, rtol=TF_RTOL)
    assert not tf.has_delay


def test_plant_transfer_function_includes_the_matched_linear_term():
    """With φ(x) = x and θ*, P(s) = Λ/(s − a − Λθ*): the matched term shifts the pole."""
    plant = Plant([[-1.0]], [1.0], input_effectiveness=2.0, regressor=Regressor(("state",)),
                  theta_star=(0.75,))
    expected = 2.0 / (S_POINTS + 1.0 - 2.0 * 0.75)
    np.testing.assert_allclose(plant.transfer_function()(S_POINTS), expected, rtol=TF_RTOL)


def test_regressor_terms_and_jacobian():
    """φ(x) concatenates its terms in order; dφ/dx(0) keeps only the linear parts."""
    reg = Regressor(("bias", "state", "abs_state_times_state", "cube", "linear"),
                    linear_map=[[1.0, -2.0]])
    x = np.array([-2.0, 3.0])
    np.testing.assert_array_equal(reg(x), [1.0, -2.0, 3.0, -4.0, 9.0, -8.0, 27.0, -8.0])
    assert reg.size(2) == 8
    J = reg.jacobian_at_zero(2)
    expected = np.vstack([np.zeros((1, 2)), np.eye(2), np.zeros((4, 2)), [[1.0, -2.0]]])
    np.testing.assert_array_equal(J, expected)


def test_regressor_validation():
    """Unknown terms, and a linear_map without the 'linear' term (or vice versa), are refused."""
    with pytest.raises(InvalidValueError) as excinfo:
        Regressor(("square",))
    assert_names(excinfo, "terms")
    with pytest.raises(InvalidValueError) as excinfo:
        Regressor(("state",), linear_map=[[1.0]])
    assert_names(excinfo, "linear_map")
    with pytest.raises(InvalidValueError) as excinfo:
        Regressor(("linear",))
    assert_names(excinfo, "linear_map")


# -- matching condition ------------------------------------------------------------------------
A0 = [[0.0, 1.0], [-1.0, -1.0]]
B2 = [0.0, 1.0]


def test_from_parametric_matched_term_builds_a_linear_regressor():
    """A matched A_i = B k_iᵀ gives φ(x) = [k_iᵀx] with the given θ*, carrying Σθ*_i A_i x."""
    A1 = [[0.0, 0.0], [2.0, 3.0]]   # = B·[2, 3]
    A2 = [[0.0, 0.0], [-1.0, 0.5]]  # = B·[−1, 0.5]
    plant = Plant.from_parametric(A0, [A1, A2], [0.5, -2.0], B2)
    assert plant.regressor.terms == ("linear",)
    # k_i from a least-squares fit of an exact decomposition: exact up to rounding of 1e-15
    np.testing.assert_allclose(plant.regressor.linear_map, [[2.0, 3.0], [-1.0, 0.5]], atol=1e-14)
    assert plant.theta_star == (0.5, -2.0)
    np.testing.assert_array_equal(plant.A, A0)
    # the matched term B θ*ᵀ φ(x) equals Σ θ*_i A_i x for any x
    x = np.array([0.3, -1.7])
    matched = np.asarray(B2) * (np.asarray(plant.theta_star) @ plant.regressor(x))
    np.testing.assert_allclose(matched, (0.5 * np.asarray(A1) - 2.0 * np.asarray(A2)) @ x,
                               atol=1e-14)


@pytest.mark.parametrize("terms, linear_map, redundant", [
    (("state",), None, "'state' term is"), (("linear",), [[2.0, 3.0]], "'linear' term is"),
    (("bias", "state", "cube", "linear"), [[1.0, 0.0]], "'state' and 'linear' terms are"),
    (("bias", "abs_state_times_state", "cube"), None, None)])
def test_a_regressor_term_linear_in_x_next_to_state_feedback_is_one_warning(
        terms, linear_map, redundant, recwarn):
    """u = −K̂x − Θ̂ᵀφ(x) with a term of φ linear in x ('state', 'linear': a parametric plant's
    A_i) gives K̂ and Θ̂ the same signal: one RedundantParametersWarning naming the field and
    the terms, single- and multi-input; nonlinear terms and output feedback say nothing."""
    from raclab.errors import RedundantParametersWarning
    from raclab.loops import MultiInputLoop, MultiInputPlant, MultiInputReferenceModel

    regressor = Regressor(terms, linear_map)
    plant = Plant(A0, B2)
    reference = ReferenceModel([[0.0, 1.0], [-4.0, -4.0]], [0.0, 4.0])
    law = GradientLaw(1.0, "lyapunov")
    AdaptiveLoop(plant, reference, StateFeedback(regressor), law)
    MultiInputLoop(MultiInputPlant(A0, [[0.0], [1.0]]), MultiInputReferenceModel(
        reference.A, [[0.0], [4.0]]), law, regressor=regressor)
    AdaptiveLoop(plant, ReferenceModel([[-1.0]], [1.0]), OutputFeedback(), GradientLaw(1.0))
    warned = [w for w in recwarn if issubclass(w.category, RedundantParametersWarning)]
    if redundant is None:
        assert not warned
        return
    assert len(warned) == 2 and all(w.filename == __file__ for w in warned)  # the caller's line
    text = str(warned[0].message)
    assert text.startswith(f"controller.regressor: the {redundant} linear in x")
    assert "\n" not in text and "regressor = []" in text


def test_a_parametric_plant_warns_once_through_the_cli(tmp_path, capsys):
    """`raclab check` of a parametric plant under state feedback prints the warning as one
    line before its own output (here: the one-line error of a bad requirement, exit 2)."""
    from raclab.cli import main

    path = tmp_path / "parametric.toml"
    path.write_text(PARAMETRIC_SCENARIO + "[requirements]\npm_min_deg = 450\n")
    assert main(["check", str(path)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and lines[0].startswith("raclab: warning: controller.regressor: ")
    assert lines[1].startswith("raclab: error: requirements.pm_min_deg: ")


PARAMETRIC_SCENARIO = """
theta0 = [0.0, 0.0, 0.0, 0.0, 0.0]   # [K (2), k_r, Theta (2)]
[simulation]
t_final = 1.0
dt = 1e-3
[plant]
A0 = [[0.0, 1.0], [0.0, 0.0]]
A_terms = [[[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]]]
theta_star = [-1.0, -0.5]
B = [0.0, 1.0]
[reference_model]
A = [[0.0, 1.0], [-4.0, -4.0]]
B = [0.0, 4.0]
[controller]
type = "state"
[law]
gamma = 1.0
error = "lyapunov"
[reference]
type = "step"
time = 0.0
after = 1.0
"""


def test_from_parametric_transfer_function_is_that_of_the_full_matrix():
    """P(s) of the parametric plant is C(sI − A0 − Σθ*_i A_i)⁻¹B in closed form.

    A0 + 0.5·A1 = [[0, 1], [0, 0.5]] so P(s) = 1/(s² − 0.5 s).
    """
    plant = Plant.from_parametric(A0, [[[0.0, 0.0], [2.0, 3.0]]], [0.5], B2)
    s = S_POINTS[S_POINTS != 0.0]  # s = 0 is a pole
    # ss2tf leaves a ~1e-16 numerator coefficient; absolute 1e-12 relative to |P| is ample
    np.testing.assert_allclose(plant.transfer_function()(s), 1.0 / (s * s - 0.5 * s),
                               rtol=TF_RTOL, atol=1e-15)


@pytest.mark.parametrize("index", [0, 1])
def test_from_parametric_unmatched_term_is_refused(index):
    """An A_i with a column off the range of B raises naming A_terms[i] and 'range of B'."""
    matched = [[0.0, 0.0], [2.0, 3.0]]
    unmatched = [[1.0, 0.0], [0.0, 0.0]]  # acts on the first state row, which B does not reach
    terms = [unmatched, matched] if index == 0 else [matched, unmatched]
    with pytest.raises(InvalidValueError) as excinfo:
        Plant.from_parametric(A0, terms, [1.0, 1.0], B2)
    assert_names(excinfo, f"A_terms[{index}]")
    assert "range of B" in str(excinfo.value)


def test_from_parametric_checks_theta_star_and_shapes():
    """θ* needs one value per A_i; each A_i must be n×n (named by its index)."""
    with pytest.raises(InvalidValueError) as excinfo:
        Plant.from_parametric(A0, [[[0.0, 0.0], [2.0, 3.0]]], [1.0, 2.0], B2)
    assert_names(excinfo, "theta_star")
    with pytest.raises(InvalidValueError) as excinfo:
        Plant.from_parametric(A0, [[[0.0, 0.0, 0.0], [2.0, 3.0, 1.0]]], [1.0], B2)
    assert_names(excinfo, "A_terms[0]")


# -- unmodeled dynamics --------------------------------------------------------------------------
def test_first_order_lag_transfer_function():
    """FirstOrderLag(τ) is 1/(1 + τs)."""
    tf = FirstOrderLag(0.05).transfer_function()
    np.testing.assert_allclose(tf(S_POINTS), 1.0 / (1.0 + 0.05 * S_POINTS), rtol=TF_RTOL)


def test_second_order_mode_transfer_function():
    """SecondOrderMode(ω_n, ζ) is ω_n²/(s² + 2ζω_n s + ω_n²): Rohrs's 229/(s² + 30s + 229)."""
    tf = SecondOrderMode(math.sqrt(229.0), 15.0 / math.sqrt(229.0)).transfer_function()
    np.testing.assert_allclose(tf(S_POINTS), 229.0 / (S_POINTS ** 2 + 30.0 * S_POINTS + 229.0),
                               rtol=TF_RTOL)


def test_state_space_dynamics_transfer_function():
    """C(sI − A)⁻¹B + D: diag(−1, −2), B = C = [1, 1], D = 0.5 is 1/(s+1) + 1/(s+2) + 0.5."""
    block = StateSpaceDynamics([[-1.0, 0.0], [0.0, -2.0]], [1.0, 1.0], [1.0, 1.0], D=0.5)
    expected = 1.0 / (S_POINTS + 1.0) + 1.0 / (S_POINTS + 2.0) + 0.5
    np.testing.assert_allclose(block.transfer_function()(S_POINTS), expected, rtol=TF_RTOL)


@pytest.mark.parametrize("A", [[[1.0]], [[0.0]], [[0.0, 1.0], [-1.0, 0.0]], [[-1.0, 5.0], [0.0, 0.2]]])
def test_unstable_or_marginal_state_space_dynamics_refused(A):
    """A StateSpaceDynamics whose A is not Hurwitz (including marginal) raises naming A."""
    k = len(A)
    with pytest.raises(InvalidValueError) as excinfo:
        StateSpaceDynamics(A, [1.0] * k, [1.0] * k)
    assert_names(excinfo, "A")
    assert "Hurwitz" in str(excinfo.value)


@pytest.mark.parametrize("make, name", [
    (lambda: FirstOrderLag(0.0), "tau"),
    (lambda: FirstOrderLag(-1.0), "tau"),
    (lambda: SecondOrderMode(0.0, 0.5), "wn"),
    (lambda: SecondOrderMode(10.0, 0.0), "zeta"),
    (lambda: TransportDelay(-0.1), "seconds"),
    (lambda: TransportDelay(math.nan), "seconds"),
    (lambda: StateSpaceDynamics([[-1.0]], [1.0, 2.0], [1.0]), "B"),
    (lambda: StateSpaceDynamics([[-1.0]], [1.0], [1.0], D=math.inf), "D"),
    (lambda: Actuator(u_max=0.0), "u_max"),
    (lambda: Actuator(rate_limit=-1.0), "rate_limit"),
])
def test_dynamics_bad_values_name_the_field(make, name):
    """Non-positive time constants, frequencies, damping, delay or limits name the field."""
    with pytest.raises(InvalidValueError) as excinfo:
        make()
    assert_names(excinfo, name)


def test_chain_refuses_non_elements():
    """Actuator and Sensor dynamics accept only the four element kinds."""
    for kind in (Actuator, Sensor):
        with pytest.raises(InvalidTypeError) as excinfo:
            kind((FirstOrderLag(0.1), 0.5))
        assert_names(excinfo, "dynamics")


def test_chain_rational_part_and_total_delay():
    """A chain's rational part is the product of its elements; the delays add up."""
    act = Actuator((FirstOrderLag(0.1), TransportDelay(0.01), SecondOrderMode(20.0, 0.5),
                    TransportDelay(0.02)))
    assert act.delay_s == pytest.approx(0.03, abs=1e-17)
    expected = 400.0 / ((1.0 + 0.1 * S_POINTS) * (S_POINTS ** 2 + 20.0 * S_POINTS + 400.0))
    np.testing.assert_allclose(act.rational()(S_POINTS), expected, rtol=TF_RTOL)
    assert not act.rational().has_delay
    np.testing.assert_array_equal(Actuator().rational()(S_POINTS), 1.0)


# -- reference model ----------------------------------------------------------------------------
@pytest.mark.parametrize("A", [[[2.0]], [[0.0]], [[0.0, 1.0], [-4.0, 0.0]]])
def test_reference_model_must_be_hurwitz(A):
    """A reference model with an eigenvalue in Re s >= 0 is refused, naming A_m."""
    k = len(A)
    with pytest.raises(InvalidValueError) as excinfo:
        ReferenceModel(A, [1.0] * k)
    assert_names(excinfo, "A_m")
    assert "Hurwitz" in str(excinfo.value)


def test_reference_model_shapes():
    """B_m and C_m are checked against the order of A_m."""
    with pytest.raises(InvalidValueError) as excinfo:
        ReferenceModel([[-1.0, 0.0], [0.0, -2.0]], [1.0])
    assert_names(excinfo, "B_m")
    with pytest.raises(InvalidValueError) as excinfo:
        ReferenceModel([[-1.0]], [1.0], C=[1.0, 2.0])
    assert_names(excinfo, "C_m")
    assert ReferenceModel([[0.0, 1.0], [-4.0, -4.0]], [0.0, 4.0]).order == 2


# -- the loop -----------------------------------------------------------------------------------
P2 = Plant([[0.0, 1.0], [-2.0, -3.0]], [0.0, 1.0])
M2 = ReferenceModel([[0.0, 1.0], [-4.0, -4.0]], [0.0, 4.0])


def test_loop_defaults():
    """θ̂(0) and x(0) default to zeros; numbers become Constant signals."""
    loop = benchmark_loop(input_disturbance=0.5)
    assert loop.theta0 == (0.0, 0.0)
    assert loop.x0 == (0.0,)
    assert loop.input_disturbance == Constant(0.5)
    assert loop.parameter_names == ["K[0]", "k_r"]
    assert rohrs_loop().parameter_names == ["k_r", "k_y"]


def test_loop_theta0_length_names_the_parameters():
    """θ̂(0) of the wrong length raises naming theta0 and listing the parameter names."""
    with pytest.raises(InvalidValueError) as excinfo:
        AdaptiveLoop(P2, M2, StateFeedback(), GradientLaw(1.0, "lyapunov"), theta0=[1.0, 2.0])
    assert_names(excinfo, "theta0")
    assert "K[0], K[1], k_r" in str(excinfo.value)
    with pytest.raises(InvalidValueError) as excinfo:
        benchmark_loop(theta0=[0.0, math.nan])
    assert_names(excinfo, "theta0")


def test_state_feedback_of_order_two_needs_the_lyapunov_error():
    """State feedback with n > 1 needs ε = eᵀPB (law.error 'lyapunov'); 'output' is refused."""
    with pytest.raises(InvalidValueError) as excinfo:
        AdaptiveLoop(P2, M2, StateFeedback(), GradientLaw(1.0, "output"))
    assert_names(excinfo, "law.error")
    loop = AdaptiveLoop(P2, M2, StateFeedback(), GradientLaw(1.0, "lyapunov"))
    assert loop.parameter_count == 3


def test_sensor_dynamics_with_state_feedback_refused():
    """State feedback measures x directly: sensor dynamics are refused, naming sensor."""
    with pytest.raises(InvalidValueError) as excinfo:
        benchmark_loop(sensor=Sensor((FirstOrderLag(0.01),)))
    assert_names(excinfo, "sensor")
    rohrs_loop(sensor=Sensor((FirstOrderLag(0.01),)))  # fine with output feedback


def test_loop_other_validation():
    """Reference-model order, x0, Γ size and component types are checked and named."""
    with pytest.raises(InvalidValueError) as excinfo:
        AdaptiveLoop(P2, ReferenceModel([[-2.0]], [2.0]), StateFeedback(), GradientLaw(1.0, "lyapunov"))
    assert_names(excinfo, "reference_model")
    with pytest.raises(InvalidValueError) as excinfo:
        benchmark_loop(x0=[1.0, 2.0])
    assert_names(excinfo, "x0")
    with pytest.raises(InvalidValueError) as excinfo:
        benchmark_loop(law=GradientLaw((1.0, 2.0, 3.0)))
    assert_names(excinfo, "gamma")
    with pytest.raises(InvalidTypeError) as excinfo:
        benchmark_loop(plant="plant")
    assert_names(excinfo, "plant")
    with pytest.raises(InvalidTypeError) as excinfo:
        benchmark_loop(reference="sin")
    assert_names(excinfo, "reference")


def test_lyapunov_pb_solves_the_lyapunov_equation():
    """lyapunov_pb is PB with A_mᵀP + PA_m = −Q (Q the law's, identity by default)."""
    Q = np.array([[2.0, 0.3], [0.3, 1.0]])
    for law_Q, Q_used in ((None, np.eye(2)), (Q, Q)):
        loop = AdaptiveLoop(P2, M2, StateFeedback(), GradientLaw(1.0, "lyapunov", Q=law_Q))
        PB = loop.lyapunov_pb()
        # P from PB alone is not recoverable; solve the 2×2 equation by hand via Kronecker form
        A = M2.A
        K = np.kron(np.eye(2), A.T) + np.kron(A.T, np.eye(2))
        P = np.linalg.solve(K, -Q_used.ravel(order="F")).reshape(2, 2, order="F")
        # a 4×4 well-conditioned solve: agreement to 1e-13 relative is rounding only
        np.testing.assert_allclose(PB, (P @ P2.B).ravel(), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(A.T @ P + P @ A, -Q_used, atol=1e-13)


# -- frozen loops -------------------------------------------------------------------------------
OMEGAS = np.array([1e-3, 0.1, 1.0, 2.0, 7.0, 20.0, 50.0, 100.0, 1e3])


def test_frozen_benchmark_loop_is_the_spec_formula():
    """At θ̄ = [k, k_r], L(s) = k/((s+1)(1+0.05s)(1+0.02s)) (spec section 9), with no delay."""
    loop = benchmark_loop()
    for k in (1.6161759838816165, 10.0):
        L = loop.frozen_loop([k, 2.0])
        expected = k / ((S_POINTS + 1.0) * (1.0 + 0.05 * S_POINTS) * (1.0 + 0.02 * S_POINTS))
        np.testing.assert_allclose(L(S_POINTS), expected, rtol=TF_RTOL)
        assert not L.is_batched and not L.has_delay


def test_frozen_benchmark_nominal_loop_is_k_over_s_plus_1():
    """true=False drops the unmodeled poles: L0(s) = k/(s+1)."""
    L0 = benchmark_loop().frozen_loop([3.0, 2.0], true=False)
    np.testing.assert_allclose(L0(S_POINTS), 3.0 / (S_POINTS + 1.0), rtol=TF_RTOL)


def test_frozen_loop_does_not_depend_on_k_r():
    """The reference gain is outside the feedback loop: L is the same for every k_r."""
    loop = benchmark_loop()
    np.testing.assert_array_equal(loop.frozen_loop([2.0, 0.0])(S_POINTS),
                                  loop.frozen_loop([2.0, 9.0])(S_POINTS))


def test_frozen_loop_of_a_batch_of_thetas_is_a_batched_tf():
    """A (B, q) stack of θ̄ gives a batched TF whose member i is the frozen loop at θ̄_i."""
    loop = benchmark_loop()
    thetas = np.array([[0.5, 1.0], [2.0, 0.0], [10.0, 3.0], [0.0, 1.0]])
    L = loop.frozen_loop(thetas)
    assert L.is_batched and L.batch_size == 4
    values = L(S_POINTS)
    assert values.shape == (4, S_POINTS.size)
    shape = 1.0 / ((S_POINTS + 1.0) * (1.0 + 0.05 * S_POINTS) * (1.0 + 0.02 * S_POINTS))
    for i, theta in enumerate(thetas):
        np.testing.assert_allclose(values[i], theta[0] * shape, rtol=TF_RTOL, atol=0.0)
        np.testing.assert_allclose(values[i], loop.frozen_loop(theta)(S_POINTS), rtol=TF_RTOL)


def test_frozen_rohrs_loop_closed_form():
    """Rohrs at θ̄ = [k_r, k_y]: L(s) = −k_y·2·229/((s+1)(s² + 30s + 229)); L0 = −2k_y/(s+1)."""
    loop = rohrs_loop()
    for k_r, k_y in ((0.5, -1.2), (2.0, 3.0)):
        L = loop.frozen_loop([k_r, k_y])
        expected = -k_y * 2.0 * 229.0 / ((S_POINTS + 1.0) * (S_POINTS ** 2 + 30.0 * S_POINTS + 229.0))
        np.testing.assert_allclose(L(S_POINTS), expected, rtol=TF_RTOL)
        L0 = loop.frozen_loop([k_r, k_y], true=False)
        np.testing.assert_allclose(L0(S_POINTS), -2.0 * k_y / (S_POINTS + 1.0), rtol=TF_RTOL)


def test_frozen_rohrs_batch():
    """A batch of Rohrs parameters gives one member per θ̄ with the closed form above."""
    loop = rohrs_loop()
    thetas = np.array([[1.0, -0.5], [0.0, 2.0], [3.0, -4.0]])
    L = loop.frozen_loop(thetas)
    assert L.is_batched and L.batch_size == 3
    base = 2.0 * 229.0 / ((S_POINTS + 1.0) * (S_POINTS ** 2 + 30.0 * S_POINTS + 229.0))
    for i, (_, k_y) in enumerate(thetas):
        np.testing.assert_allclose(L(S_POINTS)[i], -k_y * base, rtol=TF_RTOL)


def test_frozen_loop_carries_the_actuator_and_sensor_delay():
    """With TransportDelay elements the frozen loop is the rational loop times e^{-s·Στ}."""
    loop = rohrs_loop(
        actuator=Actuator((SecondOrderMode(math.sqrt(229.0), 15.0 / math.sqrt(229.0)),
                           TransportDelay(0.01))),
        sensor=Sensor((TransportDelay(0.02), FirstOrderLag(0.005))))
    assert loop.unmodeled_delay_s == pytest.approx(0.03, abs=1e-17)
    L = loop.frozen_loop([1.0, 2.0])
    assert L.delay == pytest.approx(0.03, abs=1e-17)
    s = 1j * OMEGAS
    rational = -2.0 * 2.0 * 229.0 / ((s + 1.0) * (s * s + 30.0 * s + 229.0) * (1.0 + 0.005 * s))
    np.testing.assert_allclose(L(s), rational * np.exp(-0.03 * s), rtol=TF_RTOL)
    # the nominal loop has neither the dynamics nor the delay
    assert not loop.frozen_loop([1.0, 2.0], true=False).has_delay
    batch = loop.frozen_loop([[1.0, 2.0], [1.0, -1.0]])
    np.testing.assert_allclose(batch.delay, [0.03, 0.03], rtol=1e-15)


def test_frozen_state_feedback_of_order_two():
    """n = 2: L(s) = K̄(sI − A)⁻¹B = (k1 + k2 s)/(s² + 3s + 2) for P2 with B = e2."""
    loop = AdaptiveLoop(P2, M2, StateFeedback(), GradientLaw(1.0, "lyapunov"))
    L = loop.frozen_loop([4.0, 0.5, 1.0])
    expected = (4.0 + 0.5 * S_POINTS) / (S_POINTS ** 2 + 3.0 * S_POINTS + 2.0)
    np.testing.assert_allclose(L(S_POINTS), expected, rtol=TF_RTOL)


@pytest.mark.filterwarnings("ignore::raclab.errors.RedundantParametersWarning")  # φ = x on purpose
def test_frozen_state_feedback_adds_the_regressor_linear_part():
    """With φ(x) = x cancelled by Θ̂, the frozen gain is K̄ + Θ̄ and θ* shifts the plant pole."""
    reg = Regressor(("state", "cube"))
    plant = Plant([[-1.0]], [1.0], regressor=reg, theta_star=(0.5, 2.0))
    loop = AdaptiveLoop(plant, ReferenceModel([[-2.0]], [2.0]), StateFeedback(reg), GradientLaw(1.0))
    assert loop.parameter_names == ["K[0]", "k_r", "Theta[0]", "Theta[1]"]
    L = loop.frozen_loop([1.5, 1.0, 0.25, 7.0])  # the cube term has no linear part
    np.testing.assert_allclose(L(S_POINTS), (1.5 + 0.25) / (S_POINTS + 1.0 - 0.5), rtol=TF_RTOL)


def test_state_feedback_frozen_loops_equal_the_definition_for_a_third_order_plant():
    """The batched construction (K times the unit-gain numerators) equals the definition
    L(jω) = K (jωI − A_eff)⁻¹ BΛ, evaluated by a linear solve, for each member."""
    rng = np.random.default_rng(4)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-2.0, -3.0, -1.5]])
    B = np.array([0.0, 0.0, 1.5])
    plant = Plant(A, B, input_effectiveness=0.8)
    loop = AdaptiveLoop(plant, ReferenceModel(np.diag([-2.0, -3.0, -4.0]), B), StateFeedback(),
                        GradientLaw(1.0, "lyapunov"), reference=1.0)
    thetas = rng.normal(size=(50, loop.parameter_count))
    L = loop.frozen_loop(thetas)
    gains = loop.frozen_controller(thetas)
    for w in (0.01, 0.7, 3.0, 40.0):
        resolvent = np.linalg.solve(1j * w * np.eye(3) - A, B * 0.8)
        np.testing.assert_allclose(L(1j * w), gains @ resolvent, rtol=1e-12)
