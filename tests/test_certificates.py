"""Tests of raclab.certificates: CQLF, slow variation, bandwidth separation (spec 5, 8, Problem 2).

Kinds of check:

* **definitions**: a returned P satisfies its LMIs in floating point; the bandwidth is where
  |T| = |T(0)|/√2; ∂P/∂θ agrees with finite differences of P; the companion and state
  realizations are related by one fixed similarity;
* **closed forms**: A(θ) = −θ (P = 1/(2θ), allowed rate 2a²), diagonal families, the
  actuator-poles benchmark's characteristic polynomial s³ + 71s² + 1070s + 1000(1 + k), its unmodeled poles
  at 20 and 50 rad/s, the Rohrs mode at √229 rad/s;
* **independent arguments** for CQLF outcomes: a necessary condition (A1·A2 with a negative
  real eigenvalue makes a convex combination of A1 and A2⁻¹ singular, and a CQLF of A2 is one
  of A2⁻¹), the 2×2 and rank-one-difference theorems of Shorten and co-workers, and a
  simulated switching signal that diverges;
* **simulations**: the spec's parameter-rate bound must hold along actual runs.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy import linalg, optimize

from raclab.benchmarks.actuator_poles import adaptive_loop
from raclab.benchmarks.rohrs import rohrs_loop
from raclab.certificates import (AffineFamily, bandwidth_separation, closed_loop_bandwidth,
                                 closed_loop_matrices, common_lyapunov, frozen_lyapunov,
                                 parameter_rate_bound, slow_variation_bound)
from raclab.errors import InvalidTypeError, InvalidValueError
from raclab.laws import GradientLaw
from raclab.loops import (Actuator, AdaptiveLoop, FirstOrderLag, Plant, ReferenceModel,
                          Regressor, StateFeedback, TransportDelay)
from raclab.signals import SquareWave
from raclab.simulate import simulate

# Upper-triangular pair: simultaneously triangular Hurwitz matrices always share a CQLF.
TRIANGULAR = (np.array([[-1.0, 0.0], [0.0, -2.0]]), np.array([[-2.0, 1.0], [0.0, -1.0]]))
# The classic pair of stable foci whose switching is unstable (checked below by simulation).
LIBERZON = (np.array([[-0.1, 1.0], [-10.0, -0.1]]), np.array([[-0.1, 10.0], [-1.0, -0.1]]))

# Eigenvalues of A_iᵀP + PA_i + Q are sums of products of O(‖A‖‖P‖) terms: rounding level
# relative to that scale.
LMI_RTOL = 1e-9


@pytest.fixture(scope="module")
def actuator_loop():
    return adaptive_loop()


@pytest.fixture(scope="module")
def actuator_run(actuator_loop):
    # 40000 Euler steps recorded at every step, so that bounds at recorded instants see every step
    return simulate(actuator_loop, t_final=20.0, dt=5e-4, record_points=40000)


def negative_real_eigenvalue(A1, A2):
    """−μ < 0 among the eigenvalues of A1·A2, or None."""
    ev = np.linalg.eigvals(A1 @ A2)
    real = ev[(np.abs(ev.imag) <= 1e-9 * np.abs(ev)) & (ev.real < 0)]
    return None if real.size == 0 else float(real.real[0])


def assert_certificate(result, matrices, Q):
    P = result.P
    scale = max(np.linalg.norm(A, 2) for A in matrices) * np.linalg.norm(P, 2)
    assert np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P)[0] >= 1.0 - LMI_RTOL
    worst = max(np.linalg.eigvalsh(A.T @ P + P @ A + Q)[-1] for A in matrices)
    assert worst <= LMI_RTOL * scale
    assert result.worst_eigenvalue == pytest.approx(worst, abs=LMI_RTOL * scale)


# -- common quadratic Lyapunov function ------------------------------------------------------
def test_triangular_pair_has_a_common_p_that_satisfies_both_lmis():
    """Two upper-triangular Hurwitz matrices get a verified common P >= I."""
    result = common_lyapunov(TRIANGULAR)
    assert result.feasible and result.status == "optimal" and result.solver == "CLARABEL"
    assert_certificate(result, TRIANGULAR, 1e-6 * np.eye(2))
    assert "certifies exponential stability" in result.statement
    assert result.decay_rate > 0


def test_a_given_q_is_met_exactly_after_rescaling():
    """With Q given, P >= I and A_iᵀP + PA_i <= −Q hold and one constraint is nearly active."""
    Q = np.array([[2.0, 0.5], [0.5, 1.0]])
    result = common_lyapunov(TRIANGULAR, Q=Q)
    assert_certificate(result, TRIANGULAR, Q)
    # P is the smallest multiple of the solver's P meeting both: something binds to ~1e-9
    binding = min(np.linalg.eigvalsh(result.P)[0] - 1.0, -result.worst_eigenvalue)
    assert binding <= 1e-6 * np.linalg.norm(result.P, 2)


def test_scs_solver_gives_the_same_outcome():
    """SCS (first-order, looser tolerance) also finds a P that verifies."""
    result = common_lyapunov(TRIANGULAR, solver="scs")
    assert result.feasible and result.solver == "SCS"
    assert_certificate(result, TRIANGULAR, 1e-6 * np.eye(2))


def test_liberzon_pair_has_no_common_quadratic_lyapunov_function():
    """The LMI is infeasible, as the necessary condition and the 2×2 theorem say."""
    result = common_lyapunov(LIBERZON)
    assert not result.feasible and result.status == "infeasible" and result.P is None
    assert math.isnan(result.worst_eigenvalue) and math.isnan(result.decay_rate)
    assert "frozen stability alone is not a proof" in result.statement
    A1, A2 = LIBERZON
    assert all(np.max(np.linalg.eigvals(A).real) < 0 for A in LIBERZON)
    # A1A2 v = −μ v makes (A1 + μA2⁻¹)A2 v = 0: a singular convex combination of A1 and A2⁻¹,
    # impossible if a CQLF existed (it would serve A2⁻¹ and every convex combination too).
    mu = -negative_real_eigenvalue(A1, A2)
    combination = (A1 + mu * np.linalg.inv(A2)) / (1.0 + mu)
    # det of a 2×2 with entries of order 10: exact zero up to rounding of ~10 products
    assert abs(np.linalg.det(combination)) <= 1e-12 * np.linalg.norm(combination) ** 2


def test_liberzon_switching_signal_diverges():
    """Switching A1 in quadrants 2 and 4, A2 in 1 and 3, grows ‖x‖ by orders of magnitude."""
    dt = 1e-3
    steps = [linalg.expm(A * dt) for A in LIBERZON]   # exact flow of each mode over a step
    x = np.array([1.0, 0.0])
    for _ in range(10000):
        x = steps[0 if x[0] * x[1] < 0 else 1] @ x
    assert np.linalg.norm(x) > 1e6   # ~4e9 after 10 s, while each mode alone decays as e^{−0.1t}


def test_non_hurwitz_vertex_or_mean_refutes_without_a_solve():
    """A non-Hurwitz vertex, or a non-Hurwitz mean of Hurwitz vertices, needs no solver."""
    vertex = common_lyapunov([TRIANGULAR[0], np.array([[0.5, 0.0], [0.0, -1.0]])])
    assert not vertex.feasible and vertex.status == "vertex_not_hurwitz" and vertex.solver is None
    # mean [[-1, 2], [2, -1]] has the eigenvalue +1
    mean = common_lyapunov([np.array([[-1.0, 4.0], [0.0, -1.0]]), np.array([[-1.0, 0.0], [4.0, -1.0]])])
    assert not mean.feasible and mean.status == "mean_not_hurwitz"


def test_common_lyapunov_refuses_bad_input():
    """Non-square or non-finite matrices, a non-SPD Q, a bad margin or solver name the argument."""
    with pytest.raises(InvalidValueError, match="matrices"):
        common_lyapunov(np.zeros((2, 2, 3)))
    with pytest.raises(InvalidValueError, match="matrices"):
        common_lyapunov([[[-1.0, math.nan], [0.0, -1.0]]])
    with pytest.raises(InvalidValueError, match="Q"):
        common_lyapunov(TRIANGULAR, Q=np.diag([1.0, -1.0]))
    with pytest.raises(InvalidValueError, match="margin"):
        common_lyapunov(TRIANGULAR, margin=0.0)
    with pytest.raises(InvalidValueError, match="solver"):
        common_lyapunov(TRIANGULAR, solver="OSQP")   # a QP solver cannot take the SDP


def test_result_serializes_to_json():
    """CQLFResult.to_dict() is plain data."""
    data = json.loads(json.dumps(common_lyapunov(TRIANGULAR).to_dict()))
    assert data["feasible"] is True and len(data["P"]) == 2


# -- closed-loop matrices ---------------------------------------------------------------------
def test_benchmark_companion_matrices_have_the_closed_form_characteristic_polynomial(actuator_loop):
    """A(k) is the companion matrix of s³ + 71s² + 1070s + 1000(1 + k)."""
    A = closed_loop_matrices(actuator_loop, [[0.5, 0.0], [10.0, 0.0]])
    for Ak, k in zip(A, (0.5, 10.0)):
        expected = np.array([[-71.0, -1070.0, -1000.0 * (1 + k)], [1, 0, 0], [0, 1, 0]])
        # (s + 1)(0.001s² + 0.07s + 1) + k divided by 0.001: a few roundings of ~1e4 numbers
        assert Ak == pytest.approx(expected, rel=1e-12, abs=1e-10)


def test_companion_and_state_realizations_are_one_fixed_similarity_apart(actuator_loop):
    """T⁻¹ A_states(k) T = A_companion(k) with the same T for every k."""
    states = closed_loop_matrices(actuator_loop, [[0.0, 0.0], [0.5, 0.0], [10.0, 0.0]], realization="states")
    companion = closed_loop_matrices(actuator_loop, [[0.0, 0.0], [0.5, 0.0], [10.0, 0.0]])
    b = np.array([[0.0], [1.0 / 0.05], [0.0]])        # u enters the first actuator lag
    e1 = np.eye(3)[:, :1]

    def ctrb(A, v):
        return np.hstack([v, A @ v, A @ A @ v])

    T = ctrb(states[0], b) @ np.linalg.inv(ctrb(companion[0], e1))
    for As, Ac in zip(states[1:], companion[1:]):
        # entries up to 1e4 through a 3×3 solve: rounding level
        assert np.linalg.solve(T, As @ T) == pytest.approx(Ac, rel=1e-9, abs=1e-9 * np.abs(Ac).max())
    # physical coordinates [x, z1, z2]: x' = −x + z2, z1' = (−z1 − kx)/τ1, z2' = (z1 − z2)/τ2
    assert states[2] == pytest.approx(np.array([[-1.0, 0.0, 1.0], [-200.0, -20.0, 0.0],
                                                [0.0, 50.0, -50.0]]), rel=1e-14)


def test_benchmark_vertices_k_half_and_ten_share_a_cqlf(actuator_loop):
    """The frozen loops at k = 0.5 and 10 have a CQLF, in both realizations."""
    theta = [[0.5, 0.0], [10.0, 0.0]]
    for realization in ("companion", "states"):
        A = closed_loop_matrices(actuator_loop, theta, realization=realization)
        result = common_lyapunov(A)
        assert result.feasible, realization
        assert_certificate(result, A, 1e-6 * np.eye(3))
        # Rank-one difference (Shorten, Mason, O'Cairbre & Curran, IJC 77(1), 2004): a CQLF
        # exists iff A1·A2 has no negative real eigenvalue — consistent.
        assert negative_real_eigenvalue(*A) is None


def test_benchmark_box_corners_certify_the_projection_box(actuator_loop):
    """Over the projection box k ∈ [0, 10] the two corner matrices share a CQLF."""
    family = AffineFamily.from_loop(actuator_loop)
    assert family.active == (0,)   # k_r does not enter the closed-loop matrix
    corners = family.corners(0.0, 10.0)
    assert corners.shape == (2, 3, 3)
    assert common_lyapunov(corners).feasible


def test_benchmark_wider_gain_range_has_no_cqlf_although_every_frozen_loop_is_stable(actuator_loop):
    """k ∈ [0.5, 40]: every frozen loop is stable (Routh: k < 74.97) but no CQLF exists."""
    A = closed_loop_matrices(actuator_loop, [[0.5, 0.0], [40.0, 0.0]])
    assert 71.0 * 1070.0 / 1000.0 - 1.0 > 40.0     # Routh bound of s³ + 71s² + 1070s + 1000(1+k)
    for realization in ("companion", "states"):
        result = common_lyapunov(closed_loop_matrices(actuator_loop, [[0.5, 0.0], [40.0, 0.0]],
                                                      realization=realization))
        assert not result.feasible and result.status == "infeasible", realization
    # the necessary condition refutes it independently of the solver
    mu = -negative_real_eigenvalue(*A)
    combination = A[0] + mu * np.linalg.inv(A[1])
    assert abs(np.linalg.det(combination)) <= 1e-9 * np.linalg.norm(combination, 2) ** 3


@pytest.mark.filterwarnings("ignore::raclab.errors.RedundantParametersWarning")  # on purpose
def test_nominal_state_feedback_matrix_matches_the_closed_form():
    """true=False: A + BΛ(θ*ᵀJ_φ − K̄ − Θ̄ᵀJ_φc) for a two-state plant with a matched term."""
    plant = Plant([[0.0, 1.0], [-1.0, -1.0]], [0.0, 1.0], input_effectiveness=2.0,
                  regressor=Regressor(("state",)), theta_star=(0.5, -0.3))
    loop = AdaptiveLoop(plant, ReferenceModel([[0.0, 1.0], [-4.0, -4.0]], [0.0, 4.0]),
                        StateFeedback(Regressor(("state",))), GradientLaw(1.0, "lyapunov"))
    theta = np.array([1.5, 0.7, 9.0, 0.2, -0.4])      # K = [1.5, 0.7], k_r = 9, Θ = [0.2, −0.4]
    K_eff = theta[:2] + theta[3:]
    expected = plant.A + 2.0 * plant.B @ (np.array([0.5, -0.3]) - K_eff).reshape(1, -1)
    got = closed_loop_matrices(loop, theta, true=False, realization="states")
    assert got == pytest.approx(expected, rel=1e-14, abs=1e-14)   # a few roundings of O(1) terms
    # the companion form has the same characteristic polynomial
    companion = closed_loop_matrices(loop, theta, true=False)
    assert np.sort_complex(np.linalg.eigvals(companion)) == pytest.approx(
        np.sort_complex(np.linalg.eigvals(expected)), rel=1e-12)


def test_rohrs_output_feedback_matrices_match_its_characteristic_polynomial():
    """Rohrs: the closed loop has the poles of (s+1)(s² + 30s + 229) − 458·k_y in both forms."""
    loop = rohrs_loop()
    expected = np.sort_complex(np.roots(np.polyadd(np.polymul([1, 1], [1, 30, 229]), [458 * 0.65])))
    for realization in ("companion", "states"):
        A = closed_loop_matrices(loop, [1.14, -0.65], realization=realization)
        assert np.sort_complex(np.linalg.eigvals(A)) == pytest.approx(expected, rel=1e-12)


def test_delay_and_uncontrollable_companion_are_refused(actuator_loop):
    """A delay has no finite state; a companion form of an uncontrollable loop is not similar."""
    delayed = dataclasses.replace(actuator_loop, actuator=Actuator((FirstOrderLag(0.05), TransportDelay(0.01))))
    with pytest.raises(InvalidValueError, match="delay"):
        closed_loop_matrices(delayed, [1.0, 0.0])
    assert closed_loop_matrices(delayed, [1.0, 0.0], true=False) == pytest.approx(np.array([[-2.0]]))
    # x2 is not reachable from u: diag(−1, −2) with B = [1, 0]
    loop = AdaptiveLoop(Plant(np.diag([-1.0, -2.0]), [1.0, 0.0]),
                        ReferenceModel(np.diag([-3.0, -4.0]), [1.0, 0.0]), StateFeedback(),
                        GradientLaw(1.0, "lyapunov"))
    with pytest.raises(InvalidValueError, match="controllable"):
        closed_loop_matrices(loop, [1.0, 0.0, 1.0], true=False)
    states = closed_loop_matrices(loop, [1.0, 0.0, 1.0], true=False, realization="states")
    assert states == pytest.approx(np.diag([-2.0, -2.0]))
    with pytest.raises(InvalidValueError, match="vertices"):
        closed_loop_matrices(actuator_loop, [1.0, 0.0, 0.0])
    with pytest.raises(InvalidValueError, match="realization"):
        closed_loop_matrices(actuator_loop, [1.0, 0.0], realization="modal")
    with pytest.raises(InvalidTypeError, match="loop"):
        closed_loop_matrices("loop", [1.0, 0.0])


# -- frozen Lyapunov function and slow variation ------------------------------------------------
def test_scalar_family_allowed_rate_is_two_a_squared():
    """A(θ) = −θ on [a, b]: P = 1/(2θ), sup|∂P/∂θ| = 1/(2a²), allowed rate 2a²."""
    a, b = 0.5, 3.0
    check = slow_variation_bound(AffineFamily([[0.0]], [[[-1.0]]]), a, b)
    # closed forms evaluated at grid points that include the corners: rounding only
    assert check.allowed_rate == pytest.approx(2 * a * a, rel=1e-12)
    assert check.derivative_norm_sup[0] == pytest.approx(1 / (2 * a * a), rel=1e-12)
    assert check.lambda_min_P == pytest.approx(1 / (2 * b), rel=1e-12)
    assert check.lambda_max_P == pytest.approx(1 / (2 * a), rel=1e-12)
    assert check.worst_theta == pytest.approx((a,))
    assert check.satisfied is None and check.hurwitz
    assert math.isnan(check.simulated_max_rate) and math.isnan(check.decay_rate)  # no run
    # the scalar spellings of the same family
    same = slow_variation_bound(AffineFamily(0.0, [-1.0]), a, b)
    assert same.allowed_rate == check.allowed_rate


def test_diagonal_two_parameter_family_in_both_norms():
    """A = diag(−θ1, −θ2): g₂ = (1/(4a1⁴) + 1/(4a2⁴))^½ and g∞ = 1/(2a1²) + 1/(2a2²) at (a1, a2)."""
    family = AffineFamily(np.zeros((2, 2)), [np.diag([-1.0, 0.0]), np.diag([0.0, -1.0])])
    lower, upper = (0.5, 2.0), (1.0, 4.0)
    two = slow_variation_bound(family, lower, upper, points_per_axis=5)
    inf = slow_variation_bound(family, lower, upper, norm="inf", points_per_axis=5)
    g2 = math.sqrt(1 / (4 * 0.5 ** 4) + 1 / (4 * 2.0 ** 4))
    ginf = 1 / (2 * 0.5 ** 2) + 1 / (2 * 2.0 ** 2)
    assert two.allowed_rate == pytest.approx(1 / g2, rel=1e-12)      # closed form at a corner
    assert inf.allowed_rate == pytest.approx(1 / ginf, rel=1e-12)
    assert two.worst_theta == pytest.approx((0.5, 2.0))
    assert two.grid_points == 25


def test_lyapunov_derivative_matches_finite_differences():
    """∂P/∂θ from the differentiated Lyapunov equation equals central differences of P."""
    family = AffineFamily([[-2.0, 1.0], [0.0, -3.0]],
                          [[[0.0, 0.0], [1.0, -1.0]], [[-0.5, 2.0], [0.0, 0.0]]])
    theta = np.array([0.4, 0.3])
    Q = np.array([[1.0, 0.2], [0.2, 2.0]])
    frozen = frozen_lyapunov(family, theta, Q=Q)
    A = family(theta)
    assert A.T @ frozen.P + frozen.P @ A == pytest.approx(-Q, abs=1e-13)
    h = 1e-5
    for i in range(2):
        step = h * np.eye(2)[i]
        plus = frozen_lyapunov(family, theta + step, Q=Q).P
        minus = frozen_lyapunov(family, theta - step, Q=Q).P
        # central differences: truncation O(h²·P''') ~ 1e-10, rounding O(eps·P/h) ~ 1e-11
        assert frozen.derivatives[i] == pytest.approx((plus - minus) / (2 * h), abs=1e-8)
    with pytest.raises(InvalidValueError, match="Hurwitz"):
        frozen_lyapunov(family, [0.0, -10.0])   # A = [[3, −19], [0, −3]]


def test_non_hurwitz_member_allows_no_rate():
    """If some A(θ) in Ω is not Hurwitz, the allowed rate is 0."""
    check = slow_variation_bound(AffineFamily([[0.0]], [[[-1.0]]]), -1.0, 2.0)
    assert check.allowed_rate == 0.0 and not check.hurwitz
    assert "not Hurwitz" in check.statement


def test_benchmark_nominal_loop_in_closed_form(actuator_loop, actuator_run):
    """true=False: A(k) = −(1 + k) on [0, 10], allowed rate 2, compared with the run."""
    check = slow_variation_bound(actuator_loop, result=actuator_run, true=False)
    assert check.lower == (0.0, 0.0) and check.upper == (10.0, 10.0)   # the law's box
    assert check.allowed_rate == pytest.approx(2.0, rel=1e-12)          # 2a², a = 1 + 0
    simulated = float(actuator_run.metrics["parameter_rate_max"][0])
    assert check.simulated_max_rate == simulated
    assert check.trajectory_in_box
    assert check.satisfied is (simulated < 2.0)
    assert check.satisfied is False    # γ = 8 drives ‖θ̂'‖ to about 6.4


def test_slow_adaptation_satisfies_the_nominal_bound_with_the_closed_form_decay():
    """γ = 1: ‖θ̂'‖ ~ 1.01 < 2 and the decay (1 − ρ/2)/(2c2), c2 = 1/2, is reported."""
    loop = adaptive_loop(gamma=1.0)
    run = simulate(loop, t_final=20.0, dt=5e-4, record_points=200)
    check = slow_variation_bound(loop, result=run, true=False)
    rho = check.simulated_max_rate
    assert check.satisfied and rho < 2.0
    assert check.decay_rate == pytest.approx((1.0 - 0.5 * rho) / (2 * 0.5), rel=1e-12)


def test_benchmark_true_loop_bound_depends_on_the_realization(actuator_loop, actuator_run):
    """Both realizations give a positive bound below the simulated rate; they differ widely."""
    companion = slow_variation_bound(actuator_loop, result=actuator_run)
    states = slow_variation_bound(actuator_loop, result=actuator_run, realization="states")
    for check in (companion, states):
        assert check.hurwitz and 0 < check.allowed_rate < check.simulated_max_rate
        assert check.satisfied is False and "no proof of instability" in check.statement
        assert check.derivative_norm_sup[1] == 0.0    # k_r does not move A
    assert states.allowed_rate > 50 * companion.allowed_rate   # ~0.77 vs ~0.0054 per second


def test_slow_variation_refuses_bad_input(actuator_loop):
    """Missing box, bad norm, options meant for loops, or a mismatched run are refused."""
    family = AffineFamily([[0.0]], [[[-1.0]]])
    with pytest.raises(InvalidValueError, match="lower/upper"):
        slow_variation_bound(family)
    with pytest.raises(InvalidValueError, match="norm"):
        slow_variation_bound(family, 1.0, 2.0, norm="1")
    with pytest.raises(InvalidValueError, match="realization"):
        slow_variation_bound(family, 1.0, 2.0, realization="states")
    with pytest.raises(InvalidTypeError, match="system"):
        slow_variation_bound(np.eye(2), 1.0, 2.0)
    with pytest.raises(InvalidValueError, match="lower/upper"):
        slow_variation_bound(family, 2.0, 1.0)


# -- bandwidth separation and the parameter-rate bound -------------------------------------------
def test_benchmark_bandwidths_at_k_ten(actuator_loop):
    """k = 10: ω_cmd = 1.7, ω_unmodeled = 1/0.05 = 20 rad/s, ω_cl where |T| = |T(0)|/√2."""
    sep = bandwidth_separation(actuator_loop, [10.0, 0.0])
    assert sep.command_bandwidth_rad_s == 1.7
    assert sep.unmodeled_bandwidth_rad_s == pytest.approx(20.0, rel=1e-12)   # roots of a quadratic
    assert sep.unmodeled_source == "pole"
    assert sep.dc_gain == pytest.approx(10.0 / 11.0, rel=1e-14)
    w_cl = sep.closed_loop_bandwidth_rad_s
    D_cl = np.polyadd(np.polymul([1.0, 1.0], [0.001, 0.07, 1.0]), [10.0])

    def magnitude(w):
        return np.abs(10.0 / np.polyval(D_cl, 1j * np.asarray(w)))

    level = (10.0 / 11.0) / math.sqrt(2.0)
    # definition: the crossing is exact to rounding
    assert magnitude(w_cl) == pytest.approx(level, rel=1e-12)
    # independent dense grid (step 5e-5 rad/s) + Brent on numpy's polynomial evaluation
    grid = np.linspace(1e-3, 100.0, 2_000_001)
    first = int(np.argmax(magnitude(grid) < level))
    reference = optimize.brentq(lambda w: magnitude(w) - level, grid[first - 1], grid[first], xtol=1e-14)
    assert w_cl == pytest.approx(reference, rel=1e-6)
    assert np.all(magnitude(grid[:first]) >= level)     # no earlier crossing
    assert sep.command_ratio == pytest.approx(w_cl / 1.7, rel=1e-15)
    assert sep.unmodeled_ratio == pytest.approx(20.0 / w_cl, rel=1e-12)
    assert sep.closed_loop_stable and sep.separated is None
    # at the projection limit the loop is barely below the actuator pole: no factor-of-5 separation
    assert bandwidth_separation(actuator_loop, [10.0, 0.0], required_ratio=5.0).separated is False


def test_sampled_loop_refusal_names_the_zoh(actuator_loop):
    """A sampled controller is refused with true=True, and the message says that its delay
    is the ZOH's T_s/2, not a transport delay of the actuator."""
    sampled = dataclasses.replace(actuator_loop, sample_period_s=0.005)
    with pytest.raises(InvalidValueError) as caught:
        closed_loop_matrices(sampled, [1.0, 0.0])
    message = str(caught.value)
    assert "delay from the zero-order hold of the sampled controller (T_s = 0.005 s, " \
        "ZOH ≈ delay T_s/2 = 0.0025 s)" in message
    assert "transport delay" not in message  # the actuator has none
    assert "received 'a delay of 0.0025 s'" in message
    both = dataclasses.replace(sampled, actuator=Actuator((FirstOrderLag(0.05), TransportDelay(0.01))))
    with pytest.raises(InvalidValueError, match=r"no transport delay \(0\.01 s\) and no delay "
                       r"from the zero-order hold"):
        closed_loop_matrices(both, [1.0, 0.0])
    # without the unmodeled dynamics there is no delay and no refusal
    assert closed_loop_matrices(sampled, [1.0, 0.0], true=False) == pytest.approx(np.array([[-2.0]]))


def test_delay_limited_unmodeled_bandwidth_and_bracketed_crossing(actuator_loop):
    """With a 0.1 s delay ω_unmodeled = 1/0.1 = 10 rad/s and ω_cl agrees with a dense grid."""
    delayed = dataclasses.replace(actuator_loop, actuator=Actuator((FirstOrderLag(0.05), TransportDelay(0.1))))
    sep = bandwidth_separation(delayed, [2.0, 0.0])
    assert sep.unmodeled_bandwidth_rad_s == pytest.approx(10.0, rel=1e-15)
    assert sep.unmodeled_source == "delay"
    L = delayed.frozen_loop([2.0, 0.0])

    def magnitude(w):
        value = L.frequency_response(np.atleast_1d(w))
        return np.abs(value / (1.0 + value))

    level = (2.0 / 3.0) / math.sqrt(2.0)
    grid = np.linspace(1e-3, 100.0, 2_000_001)
    first = int(np.argmax(magnitude(grid) < level))
    reference = optimize.brentq(lambda w: magnitude(w)[0] - level, grid[first - 1], grid[first], xtol=1e-14)
    # both are Brent refinements of the same crossing
    assert sep.closed_loop_bandwidth_rad_s == pytest.approx(reference, rel=1e-9)


def test_rohrs_command_sits_above_the_unmodeled_mode():
    """Rohrs: ω_cmd = 16.1 rad/s exceeds ω_unmodeled = √229 ≈ 15.13 rad/s (|pole| = ω_n)."""
    sep = bandwidth_separation(rohrs_loop(), [1.14, -0.65], required_ratio=2.0)
    assert sep.command_bandwidth_rad_s == 16.1
    assert sep.unmodeled_bandwidth_rad_s == pytest.approx(math.sqrt(229.0), rel=1e-12)
    assert sep.command_ratio < 1.0 and sep.separated is False


def test_reference_without_a_known_bandwidth_needs_the_keyword(actuator_loop):
    """A square-wave reference asks for reference_bandwidth_rad_s; the keyword is then used."""
    loop = dataclasses.replace(actuator_loop, reference=SquareWave(1.0, 4.0))
    with pytest.raises(InvalidValueError, match="reference_bandwidth_rad_s"):
        bandwidth_separation(loop, [10.0, 0.0])
    sep = bandwidth_separation(loop, [10.0, 0.0], reference_bandwidth_rad_s=2 * math.pi / 4.0)
    assert sep.command_bandwidth_rad_s == pytest.approx(math.pi / 2)
    constant = dataclasses.replace(actuator_loop, reference=1.0)
    assert bandwidth_separation(constant, [10.0, 0.0]).command_ratio == math.inf


def test_rate_bound_holds_along_the_robustified_benchmark(actuator_loop, actuator_run):
    """σ = 0.15: ‖Γ‖‖ω‖|ε| + σ‖θ̂‖ bounds the simulated max ‖θ̂'‖ at every step."""
    sep = bandwidth_separation(actuator_loop, [10.0, 0.0], result=actuator_run)
    bound = sep.rate_bound
    assert bound.every_step and bound.regressor_exact and bound.gamma_norm == 8.0
    assert bound.bound_holds
    assert bound.rate_bound_max >= bound.simulated_max_rate
    json.dumps(sep.to_dict())


def test_rate_bound_is_attained_by_the_plain_gradient_law():
    """σ = 0, Γ = 60: θ̂' = −60ωε exactly, so the bound's max equals the simulated max."""
    loop = adaptive_loop(gamma=60.0, sigma=0.0)
    run = simulate(loop, t_final=20.0, dt=5e-4, record_points=40000)
    bound = parameter_rate_bound(loop, run)
    assert bound.gradient_bound_max == bound.rate_bound_max
    # the same products summed in another order: rounding only
    assert bound.rate_bound_max == pytest.approx(bound.simulated_max_rate, rel=1e-12)


def test_rate_bound_holds_for_rohrs_output_feedback_until_the_burst():
    """Output feedback (|y_meas| <= |y_m| + |ε|): the bound holds along the bursting Rohrs run."""
    loop = rohrs_loop()
    run = simulate(loop, t_final=40.0, dt=1e-3, record_points=40000, divergence_bound=1e3)
    assert run.status[0] == "diverged"
    bound = parameter_rate_bound(loop, run)
    assert not bound.regressor_exact and bound.every_step and bound.bound_holds


def test_closed_loop_bandwidth_refuses_degenerate_loops():
    """T(0) = 0, a closed-loop pole at s = 0 or a batch have no bandwidth."""
    from raclab.lti import TransferFunction

    with pytest.raises(InvalidValueError, match="T\\(0\\)"):
        closed_loop_bandwidth(TransferFunction([1.0, 0.0], [1.0, 1.0, 1.0]))
    with pytest.raises(InvalidValueError, match="s = 0"):
        closed_loop_bandwidth(TransferFunction([-1.0], [1.0, 1.0]))
    with pytest.raises(InvalidValueError, match="single"):
        closed_loop_bandwidth(TransferFunction([[1.0], [2.0]], [1.0, 1.0]))
    # first order: T = k/(s + 1 + k) has bandwidth 1 + k exactly
    assert closed_loop_bandwidth(TransferFunction([3.0], [1.0, 1.0])) == pytest.approx(4.0, rel=1e-14)
