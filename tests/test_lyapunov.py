"""Tests of raclab.lyapunov: the spec's section 7 constants and Problem 3's envelope.

Three kinds of check:

* **closed forms** for one state (A_m = −a_m, B = b, Q = q give P = q/(2a_m)), every
  constant recomputed by hand from the spec's formulas;
* **definitions**: P solves the Lyapunov equation, the default ε_d minimises the error
  radius on a fine grid, the envelope solves W' = −αW + β, the residual set lies inside
  the level set V <= β/α;
* **a simulated loop** meeting the assumptions (matched disturbance |d| <= d_max, the
  Γ-scaled σ law), whose V(t) must stay under the envelope and whose error must end inside
  the asymptotic bounds.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import integrate, linalg

from raclab.errors import InvalidTypeError, InvalidValueError
from raclab.lyapunov import UltimateBound, ultimate_bound

# The scalar closed-form case: a_m = 2.5, b = 1.5, q = 3 → P = q/(2a_m) = 0.6, PB = 0.9.
A_M, B_IN, Q_IN = 2.5, 1.5, 3.0
SCALAR = dict(sigma=0.4, d_max=0.5, theta_star_norm=1.2)

# Arithmetic on exactly representable inputs: only rounding of a few operations differs.
CLOSED_FORM_RTOL = 1e-13


def scalar_bound(**changes) -> UltimateBound:
    kwargs = dict(SCALAR, **changes)
    return ultimate_bound(-A_M, B_IN, Q_IN, **kwargs)


# -- closed forms -------------------------------------------------------------------------------
def test_scalar_constants_match_the_hand_formulas():
    """With ε_d = 1, ε_θ = 0.5, Γ = 3 every constant equals its hand-computed value."""
    bound = scalar_bound(eps_d=1.0, eps_theta=0.5, Gamma=3.0)
    P = 3.0 / (2 * 2.5)                       # q/(2a_m) = 0.6
    PB = P * 1.5                              # 0.9
    c_e = 3.0 - 1.0                           # λmin(Q) − ε_d = 2
    c_theta = 0.4 * (2 - 0.5)                 # σ(2 − ε_θ) = 0.6
    c_0 = PB ** 2 * 0.5 ** 2 / 1.0 + 0.4 / 0.5 * 1.2 ** 2   # 0.2025 + 1.152 = 1.3545
    alpha = min(c_e / P, c_theta * 3.0)       # min(3.33, 1.8) = 1.8
    expected = {
        "PB_norm": PB, "lambda_min_Q": 3.0, "lambda_min_P": P, "lambda_max_P": P,
        "eps_d": 1.0, "eps_theta": 0.5, "c_e": c_e, "c_theta": c_theta, "c_0": c_0,
        "error_radius": math.sqrt(c_0 / c_e), "parameter_error_radius": math.sqrt(c_0 / c_theta),
        "alpha": alpha, "beta": c_0,
    }
    for name, value in expected.items():
        assert getattr(bound, name) == pytest.approx(value, rel=CLOSED_FORM_RTOL), name
    assert c_0 == pytest.approx(1.3545, rel=CLOSED_FORM_RTOL)
    assert alpha == pytest.approx(1.8, rel=CLOSED_FORM_RTOL)
    assert bound.P == pytest.approx(np.array([[P]]), rel=CLOSED_FORM_RTOL)
    assert bound.asymptotic_V == pytest.approx(1.3545 / 1.8, rel=CLOSED_FORM_RTOL)
    assert bound.asymptotic_error_bound == pytest.approx(math.sqrt(1.3545 / 1.8 / 0.6),
                                                         rel=CLOSED_FORM_RTOL)
    assert bound.asymptotic_parameter_error_bound == pytest.approx(
        math.sqrt(1.3545 / 1.8 * 3.0), rel=CLOSED_FORM_RTOL)


def test_scalar_alpha_takes_the_state_branch_when_gamma_is_large():
    """With Γ = 100 the minimum in α is c_e/λmax(P) = 2/0.6, not c_θλmin(Γ) = 60."""
    bound = scalar_bound(eps_d=1.0, eps_theta=0.5, Gamma=100.0)
    # 2/0.6 computed two ways differs only by rounding
    assert bound.alpha == pytest.approx(2.0 / 0.6, rel=CLOSED_FORM_RTOL)


def test_scalar_default_eps_is_the_quadratic_root():
    """Omitted ε's give ε_θ = 1 and ε_d = (−a + sqrt(a² + abλ))/b, a root of bε² + 2aε − aλ."""
    bound = scalar_bound()
    a = (0.6 * 1.5) ** 2 * 0.5 ** 2           # ‖PB‖²d_max² = 0.2025
    b = 0.4 / 1.0 * 1.2 ** 2                  # (σ/ε_θ)‖θ*‖² = 0.576
    lam = 3.0
    eps = (-a + math.sqrt(a * a + a * b * lam)) / b
    assert bound.eps_theta == 1.0
    # the spec-form root and the cancellation-free form agree to rounding (a, b ~ 1)
    assert bound.eps_d == pytest.approx(eps, rel=1e-12)
    assert b * bound.eps_d ** 2 + 2 * a * bound.eps_d - a * lam == pytest.approx(0.0, abs=1e-14)
    assert bound.c_0 == pytest.approx(a / eps + b, rel=1e-12)


def test_default_eps_d_is_half_lambda_without_parameter_term():
    """With θ* = 0 the quadratic degenerates to 2aε = aλ: ε_d = λmin(Q)/2."""
    bound = scalar_bound(theta_star_norm=0.0)
    assert bound.eps_d == pytest.approx(1.5, rel=CLOSED_FORM_RTOL)


def test_default_eps_d_is_zero_without_disturbance():
    """With d_max = 0 there is no disturbance term to split, so ε_d = 0 and c_e = λmin(Q)."""
    bound = scalar_bound(d_max=0.0)
    assert bound.eps_d == 0.0
    assert bound.c_e == 3.0
    assert bound.c_0 == pytest.approx(0.4 * 1.2 ** 2, rel=CLOSED_FORM_RTOL)
    # and a user may say so explicitly
    assert scalar_bound(d_max=0.0, eps_d=0.0).c_0 == bound.c_0


def test_scalar_lyapunov_function_by_hand():
    """V = Pe² + θ̃ᵀθ̃/γ for one state and a scalar Γ = γ; a (T, 1) error gives T values."""
    bound = scalar_bound(Gamma=3.0)
    assert bound.lyapunov_function(0.5, [1.0, -2.0]) == pytest.approx(
        0.6 * 0.25 + 5.0 / 3.0, rel=CLOSED_FORM_RTOL)
    values = bound.lyapunov_function(np.array([[0.5], [1.0]]), np.array([[1.0, -2.0], [0.0, 0.0]]))
    assert values == pytest.approx([0.6 * 0.25 + 5.0 / 3.0, 0.6], rel=CLOSED_FORM_RTOL)


# -- definitions --------------------------------------------------------------------------------
A_M2 = np.array([[0.0, 1.0], [-4.0, -2.0]])
B_2 = np.array([0.0, 1.0])
Q_2 = np.array([[2.0, 0.5], [0.5, 1.0]])


def test_P_solves_the_lyapunov_equation():
    """A_mᵀP + PA_m = −Q to rounding, and P is symmetric positive definite."""
    bound = ultimate_bound(A_M2, B_2, Q_2, sigma=0.3, d_max=0.2, theta_star_norm=1.0)
    P = bound.P
    # a 2x2 solve with entries ~1: residual at a few ulps of ‖Q‖
    assert np.max(np.abs(A_M2.T @ P + P @ A_M2 + Q_2)) < 1e-13
    assert np.array_equal(P, P.T)
    assert bound.lambda_min_P == pytest.approx(np.linalg.eigvalsh(P)[0], rel=1e-14)
    assert bound.PB_norm == pytest.approx(np.linalg.norm(P @ B_2), rel=1e-14)
    assert not P.flags.writeable


@pytest.mark.parametrize("case", [
    dict(sigma=0.3, d_max=0.2, theta_star_norm=1.0),
    dict(sigma=2.0, d_max=1.5, theta_star_norm=0.1),
    dict(sigma=0.01, d_max=0.05, theta_star_norm=5.0, eps_theta=1.7),
    dict(sigma=1.0, d_max=3.0, theta_star_norm=0.0),
])
def test_default_eps_d_minimises_the_error_radius_on_a_grid(case):
    """No ε_d on a 200 001-point grid of (0, λmin(Q)) gives a smaller sqrt(c_0/c_e)."""
    bound = ultimate_bound(A_M2, B_2, Q_2, **case)
    lam = bound.lambda_min_Q
    grid = np.linspace(0.0, lam, 200_003)[1:-1]
    spacing = grid[1] - grid[0]
    a = bound.PB_norm ** 2 * bound.d_max ** 2
    b = bound.sigma / bound.eps_theta * bound.theta_star_norm ** 2
    radius = np.sqrt((a / grid + b) / (lam - grid))    # the spec's c_0/c_e at each ε_d
    # the grid minimum is >= the true minimum; allow only rounding of the radius (~1e-15)
    assert bound.error_radius <= radius.min() * (1 + 1e-12)
    # f is flat at its minimum, so rounding cannot move the grid argmin by a whole spacing
    assert abs(grid[np.argmin(radius)] - bound.eps_d) <= spacing
    # and through the public function: nudging ε_d either way increases the radius
    for factor in (0.9, 0.99, 1.01, 1.1):
        nudged = ultimate_bound(A_M2, B_2, Q_2, **dict(case, eps_d=bound.eps_d * factor))
        assert nudged.error_radius > bound.error_radius


def test_default_eps_theta_minimises_the_parameter_radius_without_disturbance():
    """With d_max = 0, ε_θ = 1 gives the smallest sqrt(c_0/c_θ) over a grid of (0, 2)."""
    case = dict(sigma=0.7, d_max=0.0, theta_star_norm=2.0)
    best = ultimate_bound(A_M2, B_2, Q_2, **case).parameter_error_radius
    grid = np.linspace(0.0, 2.0, 2001)[1:-1]
    radii = [ultimate_bound(A_M2, B_2, Q_2, eps_theta=float(x), **case).parameter_error_radius
             for x in grid]
    # ε_θ = 1 is on the grid, so the minimum is attained there up to rounding
    assert best <= min(radii) * (1 + 1e-12)
    assert best == pytest.approx(2.0, rel=1e-14)     # ‖θ*‖/sqrt(ε_θ(2 − ε_θ)) at ε_θ = 1


def test_envelope_starts_at_V0_and_tends_to_beta_over_alpha():
    """envelope(0) = V0, envelope(∞) = β/α, and V0 = β/α is an equilibrium."""
    bound = scalar_bound(Gamma=3.0)
    assert bound.envelope(0.0, 7.0) == 7.0
    # e^{−α·200} underflows next to β/α
    assert bound.envelope(200.0, 7.0) == pytest.approx(bound.asymptotic_V, rel=1e-14)
    t = np.linspace(0.0, 10.0, 101)
    level = bound.envelope(t, bound.asymptotic_V)
    assert level == pytest.approx(np.full_like(t, bound.asymptotic_V), rel=1e-14)
    above, below = bound.envelope(t, 7.0), bound.envelope(t, 0.0)
    assert np.all(np.diff(above) < 0) and np.all(np.diff(below) > 0)


def test_envelope_solves_the_comparison_ode():
    """Central differences of the envelope equal −αW + β (W' = −αV + β holds exactly)."""
    bound = ultimate_bound(A_M2, B_2, Q_2, sigma=0.3, d_max=0.2, theta_star_norm=1.0,
                           Gamma=np.diag([2.0, 5.0]))
    t = np.linspace(0.01, 20.0, 400)
    h = 1e-4
    V0 = 12.0
    derivative = (bound.envelope(t + h, V0) - bound.envelope(t - h, V0)) / (2 * h)
    W = bound.envelope(t, V0)
    # truncation h²/6·α³|V0 − β/α| ≈ 1e-9 plus rounding 1e-16·W/h ≈ 1e-11
    np.testing.assert_allclose(derivative, -bound.alpha * W + bound.beta, rtol=0, atol=1e-8)


def test_residual_set_lies_inside_the_level_set_beta_over_alpha():
    """Every (e, θ̃) of the residual set has V <= β/α, so its level set bounds trajectories."""
    Gamma = np.array([[3.0, 1.0], [1.0, 2.0]])
    bound = ultimate_bound(A_M2, B_2, Q_2, sigma=0.3, d_max=0.2, theta_star_norm=1.0,
                           Gamma=Gamma)
    rng = np.random.default_rng(7)
    e = rng.normal(size=(5000, 2))
    theta = rng.normal(size=(5000, 2))
    # scale each pair onto the residual set's boundary c_e‖e‖² + c_θ‖θ̃‖² = c_0
    scale = np.sqrt(bound.c_0 / (bound.c_e * np.sum(e ** 2, axis=1)
                                 + bound.c_theta * np.sum(theta ** 2, axis=1)))
    e, theta = e * scale[:, None], theta * scale[:, None]
    inside = bound.residual_set(np.linalg.norm(e, axis=1) * (1 - 1e-12),
                                np.linalg.norm(theta, axis=1) * (1 - 1e-12))
    assert inside.dtype == bool and inside.all()
    # boundary points: V <= β/α up to rounding of the scaling
    assert np.max(bound.lyapunov_function(e, theta)) <= bound.asymptotic_V * (1 + 1e-12)


def test_residual_set_is_vectorised_and_exact_on_its_boundary():
    """residual_set broadcasts, returns bool for scalars, and includes its boundary."""
    bound = scalar_bound(eps_d=1.0, eps_theta=0.5)
    assert bound.residual_set(0.0, 0.0) is True
    assert bound.residual_set(bound.error_radius * 1.001, 0.0) is False
    inside = bound.residual_set(np.array([0.0, 0.5, 2.0])[:, None], np.array([0.0, 1.0]))
    assert inside.shape == (3, 2)
    expected = 2.0 * np.array([0.0, 0.5, 2.0])[:, None] ** 2 + 0.6 * np.array([0.0, 1.0]) ** 2 \
        <= 1.3545
    assert np.array_equal(inside, expected)


def test_scalar_and_matrix_gamma_agree():
    """Γ = γ and Γ = γI give the same α and the same V."""
    scalar = ultimate_bound(A_M2, B_2, Q_2, sigma=0.3, d_max=0.2, theta_star_norm=1.0, Gamma=4.0)
    matrix = ultimate_bound(A_M2, B_2, Q_2, sigma=0.3, d_max=0.2, theta_star_norm=1.0,
                            Gamma=4.0 * np.eye(3))
    assert scalar.alpha == pytest.approx(matrix.alpha, rel=1e-14)
    e, theta = np.array([0.3, -0.1]), np.array([1.0, 2.0, -0.5])
    assert scalar.lyapunov_function(e, theta) == pytest.approx(
        matrix.lyapunov_function(e, theta), rel=1e-14)


def test_to_dict_is_json_ready():
    """to_dict holds plain values, with the asymptotic bounds when Γ was given."""
    out = scalar_bound(Gamma=np.eye(2)).to_dict()
    assert json.loads(json.dumps(out)) == out
    assert out["P"] == [[0.6]] and out["Gamma"] == [[1.0, 0.0], [0.0, 1.0]]
    assert "asymptotic_error_bound" in out
    assert "alpha" in scalar_bound().to_dict() and scalar_bound().to_dict()["alpha"] is None


# -- several inputs -------------------------------------------------------------------------------
def test_two_input_constants_match_the_hand_formulas():
    """A_m = diag(−1, −2), B = I, Q = 2I: P = diag(1, 1/2), ‖PB‖ = 1; per-column σ_j, ‖θ*_j‖
    and Γ_j enter c_θ, c_0 and α as the module docstring derives them."""
    bound = ultimate_bound(np.diag([-1.0, -2.0]), np.eye(2), 2.0 * np.eye(2), sigma=[0.5, 0.25],
                           d_max=0.2, theta_star_norm=[2.0, 1.0], eps_d=1.0, eps_theta=0.5,
                           Gamma=np.array([[[2.0]], [[8.0]]]))
    c_e = 2.0 - 1.0
    c_theta = (2 - 0.5) * 0.25                                 # (2 − ε_θ)·min σ_j
    c_0 = 1.0 * 0.2 ** 2 / 1.0 + (0.5 * 2.0 ** 2 + 0.25 * 1.0 ** 2) / 0.5   # 0.04 + 4.5
    alpha = min(c_e / 1.0, (2 - 0.5) * min(0.5 * 2.0, 0.25 * 8.0))        # min(1, 1.5)
    assert bound.inputs == 2 and bound.PB_norm == pytest.approx(1.0, rel=CLOSED_FORM_RTOL)
    for name, value in dict(c_e=c_e, c_theta=c_theta, c_0=c_0, alpha=alpha,
                            parameter_error_radius=math.sqrt(c_0 / c_theta)).items():
        assert getattr(bound, name) == pytest.approx(value, rel=CLOSED_FORM_RTOL), name
    assert c_0 == pytest.approx(4.54, rel=CLOSED_FORM_RTOL)
    assert bound.asymptotic_parameter_error_bound == pytest.approx(
        math.sqrt(c_0 / alpha * 8.0), rel=CLOSED_FORM_RTOL)     # λmax over the Γ_j
    # V = eᵀPe + Σ θ̃_j²/γ_j
    assert bound.lyapunov_function([1.0, 2.0], [3.0, 4.0]) == pytest.approx(
        1.0 + 0.5 * 4.0 + 9.0 / 2.0 + 16.0 / 8.0, rel=CLOSED_FORM_RTOL)
    # one bound on ‖Θ*‖ instead of the column norms: max σ_j·‖Θ*‖², never tighter
    loose = ultimate_bound(np.diag([-1.0, -2.0]), np.eye(2), 2.0 * np.eye(2), sigma=[0.5, 0.25],
                           d_max=0.2, theta_star_norm=math.sqrt(5.0), eps_d=1.0, eps_theta=0.5)
    assert loose.c_0 == pytest.approx(0.04 + 0.5 * 5.0 / 0.5, rel=CLOSED_FORM_RTOL)
    assert loose.c_0 > bound.c_0
    assert json.loads(json.dumps(bound.to_dict()))["sigma"] == [0.5, 0.25]


def test_one_column_is_the_single_input_theorem_and_a_shared_gamma_its_stack():
    """B of one column gives the spec's bound; a shared (p, p) Γ equals m copies of it."""
    kwargs = dict(sigma=0.5, d_max=0.3, theta_star_norm=1.5, Gamma=np.diag([5.0, 5.0, 3.0]))
    single = ultimate_bound(A_M2, B_2, Q_2, **kwargs)
    column = ultimate_bound(A_M2, B_2[:, None], Q_2, **kwargs)
    assert single == column and single.inputs == 1 and isinstance(single.sigma, float)
    B = np.array([[1.0, 0.5], [0.0, 1.0]])
    gamma = np.diag([5.0, 5.0, 3.0])
    shared = ultimate_bound(A_M2, B, Q_2, sigma=[0.5, 0.8], d_max=0.3, theta_star_norm=[1.0, 2.0],
                            Gamma=gamma)
    stacked = ultimate_bound(A_M2, B, Q_2, sigma=[0.5, 0.8], d_max=0.3,
                             theta_star_norm=[1.0, 2.0], Gamma=np.array([gamma, gamma]))
    for name in ("c_e", "c_theta", "c_0", "alpha", "asymptotic_V"):
        assert getattr(shared, name) == getattr(stacked, name), name
    rng = np.random.default_rng(3)
    e, theta = rng.normal(size=(5, 2)), rng.normal(size=(5, 6))
    np.testing.assert_allclose(shared.lyapunov_function(e, theta),
                               stacked.lyapunov_function(e, theta), rtol=1e-14)


# -- bad input names the argument ------------------------------------------------------------------
@pytest.mark.parametrize("args, changes, name", [
    ((np.array([[0.0, 1.0], [1.0, -1.0]]), B_2, Q_2), {}, "A_m"),        # a pole at +0.62
    ((0.0, 1.0, 1.0), {}, "A_m"),                                         # marginal
    ((np.ones((2, 3)), B_2, Q_2), {}, "A_m"),
    ((A_M2, np.array([0.0, 1.0, 0.0]), Q_2), {}, "B"),
    ((A_M2, np.ones((3, 2)), Q_2), {}, "B"),
    ((A_M2, np.ones((2, 0)), Q_2), {}, "B"),
    ((A_M2, np.ones((2, 2)), Q_2), dict(sigma=[0.5, 0.5, 0.5]), "sigma"),   # 2 columns
    ((A_M2, np.ones((2, 2)), Q_2), dict(sigma=[0.5, 0.0]), "sigma"),
    ((A_M2, np.ones((2, 2)), Q_2), dict(theta_star_norm=[1.0]), "theta_star_norm"),
    ((A_M2, np.ones((2, 2)), Q_2), dict(Gamma=np.ones((3, 1, 1))), "Gamma"),
    ((A_M2, np.ones((2, 2)), Q_2), dict(Gamma=np.array([[[1.0]], [[-1.0]]])), r"Gamma\[1\]"),
    ((A_M2, B_2, np.eye(3)), {}, "Q"),
    ((A_M2, B_2, np.array([[1.0, 0.5], [0.0, 1.0]])), {}, "Q"),          # not symmetric
    ((A_M2, B_2, np.array([[1.0, 2.0], [2.0, 1.0]])), {}, "Q"),          # indefinite
    ((-1.0, 1.0, 0.0), {}, "Q"),
    ((-1.0, 1.0, 2.0), dict(eps_d=2.0), "eps_d"),                         # = λmin(Q)
    ((-1.0, 1.0, 2.0), dict(eps_d=0.0), "eps_d"),                         # disturbance present
    ((-1.0, 1.0, 2.0), dict(eps_d=-0.1), "eps_d"),
    ((-1.0, 1.0, 2.0), dict(eps_theta=2.0), "eps_theta"),
    ((-1.0, 1.0, 2.0), dict(eps_theta=0.0), "eps_theta"),
    ((-1.0, 1.0, 2.0), dict(sigma=-0.1), "sigma"),
    ((-1.0, 1.0, 2.0), dict(d_max=-0.1), "d_max"),
    ((-1.0, 1.0, 2.0), dict(theta_star_norm=-1.0), "theta_star_norm"),
    ((-1.0, 1.0, 2.0), dict(Gamma=0.0), "Gamma"),
    ((-1.0, 1.0, 2.0), dict(Gamma=np.array([[1.0, 0.0], [0.0, -1.0]])), "Gamma"),
    ((-1.0, 1.0, 2.0), dict(d_max=math.inf), "d_max"),
])
def test_bad_values_name_the_argument(args, changes, name):
    """Each unusable value raises InvalidValueError whose message starts with its name."""
    kwargs = dict(dict(sigma=0.5, d_max=0.2, theta_star_norm=1.0), **changes)
    with pytest.raises(InvalidValueError, match=rf"^{name}: expected"):
        ultimate_bound(*args, **kwargs)


def test_zero_sigma_says_the_bound_needs_leakage():
    """σ = 0 is refused with the reason: no leakage, no restoring term for θ̃."""
    with pytest.raises(InvalidValueError, match=r"^sigma: expected sigma > 0: the bound needs "
                                                r"leakage.*received 0\.0$"):
        scalar_bound(sigma=0.0)


def test_bad_types_name_the_argument():
    """A non-number raises InvalidTypeError naming the argument."""
    with pytest.raises(InvalidTypeError, match=r"^sigma: expected a finite number"):
        scalar_bound(sigma="0.5")
    with pytest.raises(InvalidTypeError, match=r"^A_m: "):
        ultimate_bound("A", 1.0, 1.0, **SCALAR)
    with pytest.raises(InvalidTypeError, match=r"^eps_d: "):
        scalar_bound(eps_d=True)


def test_envelope_needs_gamma_and_valid_arguments():
    """Without Γ the envelope names Gamma; negative t or V0 and wrong shapes are refused."""
    with pytest.raises(InvalidValueError, match=r"^Gamma: expected an adaptation gain"):
        scalar_bound().envelope(1.0, 1.0)
    bound = scalar_bound(Gamma=np.eye(2))
    with pytest.raises(InvalidValueError, match=r"^t: expected values >= 0"):
        bound.envelope(-1.0, 1.0)
    with pytest.raises(InvalidValueError, match=r"^V0: "):
        bound.envelope(1.0, -1.0)
    with pytest.raises(InvalidValueError, match=r"^theta_tilde: expected an array of shape"):
        bound.lyapunov_function(0.1, [1.0, 2.0, 3.0])
    with pytest.raises(InvalidValueError, match=r"^e: expected an array of shape"):
        bound.lyapunov_function([0.1, 0.2], [1.0, 2.0])
    with pytest.raises(InvalidValueError, match=r"^e_norm: expected values >= 0"):
        bound.residual_set(-1.0, 0.0)


# -- a simulated loop meeting the assumptions -----------------------------------------------------
# Plant x' = Ax + B(u − Θ*ᵀφ(x) + d(t)), reference model x_m' = A_m x_m + Bk_r r, and
# u = K_x x + k_r r + Θ̂ᵀφ(x) with A + BK_x = A_m. Then e = x − x_m obeys exactly the spec's
# ė = A_m e + B(Θ̃ᵀφ + d), and θ̂_j' = −Γ_jφ(eᵀPB)_j − σ_jΓ_jθ̂_j is the spec's law, column
# by column (one column for the spec's single-input theorem).
LOOPS = {
    "scalar": dict(
        A=np.array([[1.0]]), B=np.array([[2.0]]), A_m=np.array([[-2.0]]), k_r=np.array([1.0]),
        Q=np.array([[2.0]]), theta_star=np.array([[0.8], [-1.5]]),
        Gamma=np.array([np.diag([4.0, 2.0])]), sigma=np.array([0.3]), d_max=0.4,
        phi=lambda x: np.array([x[0], math.sin(x[0])]),
        x0=np.array([2.0]), theta0=np.array([[3.0], [2.0]]), T=40.0),
    "two-state": dict(
        A=np.array([[0.0, 1.0], [1.0, -1.0]]), B=np.array([[0.0], [1.0]]), A_m=A_M2,
        k_r=np.array([4.0]), Q=np.eye(2), theta_star=np.array([[1.0], [-0.5], [0.7]]),
        Gamma=np.array([np.diag([5.0, 5.0, 3.0])]), sigma=np.array([0.5]), d_max=0.3,
        phi=lambda x: np.array([x[0], x[1], math.tanh(x[0])]),
        x0=np.array([1.5, -1.0]), theta0=np.array([[-2.0], [1.0], [2.5]]), T=60.0),
    # two inputs, columns with their own Γ_j and σ_j, and a disturbance with ‖d‖ = d_max
    "two-input": dict(
        A=np.array([[0.0, 1.0], [1.0, -1.0]]), B=np.array([[1.0, 0.5], [0.0, 1.0]]), A_m=A_M2,
        k_r=np.array([4.0, 0.0]), Q=np.diag([1.0, 2.0]),
        theta_star=np.array([[1.0, -0.4], [-0.5, 0.3], [0.7, 1.2]]),
        Gamma=np.array([np.diag([5.0, 5.0, 3.0]), np.diag([2.0, 4.0, 1.0])]),
        sigma=np.array([0.5, 0.8]), d_max=0.3,
        phi=lambda x: np.array([x[0], x[1], math.tanh(x[0])]),
        x0=np.array([1.5, -1.0]), theta0=np.array([[-2.0, 1.0], [1.0, -1.5], [2.5, 0.5]]),
        T=60.0),
}


def _reference(t):
    return math.sin(0.5 * t) + 0.5 * math.cos(1.3 * t)


def _disturbance(t, d_max, m):
    """|d| = d_max·|sin 3t| for one input; ‖d‖ = d_max for two."""
    return d_max * (np.array([math.sin(3.0 * t)]) if m == 1
                    else np.array([math.sin(3.0 * t), math.cos(3.0 * t)]))


def simulate_loop(A, B, A_m, k_r, Q, theta_star, Gamma, sigma, d_max, phi, x0, theta0, T):
    """Integrate the loop (DOP853, rtol 1e-10); e, Θ̃ (columns stacked), V̇ and d sampled."""
    n, m = B.shape
    p = theta_star.shape[0]
    K_x = np.linalg.pinv(B) @ (A_m - A)                  # (m, n)
    assert np.allclose(A + B @ K_x, A_m, atol=1e-14), "matching condition"
    P = linalg.solve_continuous_lyapunov(A_m.T, -Q)
    PB = P @ B

    def rhs(t, y):
        x, x_m = y[:n], y[n:2 * n]
        theta_hat = y[2 * n:].reshape(m, p).T            # (p, m), column j = θ̂_j
        features, r, d = phi(x), _reference(t), _disturbance(t, d_max, m)
        u = K_x @ x + k_r * r + theta_hat.T @ features
        eps = (x - x_m) @ PB                             # (eᵀPB)_j
        theta_dot = np.stack([-Gamma[j] @ (features * eps[j] + sigma[j] * theta_hat[:, j])
                              for j in range(m)])
        return np.concatenate([A @ x + B @ (u - theta_star.T @ features + d),
                               A_m @ x_m + B @ k_r * r, theta_dot.ravel()])

    y0 = np.concatenate([x0, np.zeros(n), theta0.T.ravel()])
    t = np.linspace(0.0, T, 8001)
    sol = integrate.solve_ivp(rhs, (0.0, T), y0, method="DOP853", t_eval=t, rtol=1e-10,
                              atol=1e-12)
    assert sol.success
    y = sol.y.T
    e = y[:, :n] - y[:, n:2 * n]
    theta_hat = y[:, 2 * n:]
    rates = np.array([rhs(ti, yi) for ti, yi in zip(t, y)])
    e_dot = rates[:, :n] - rates[:, n:2 * n]
    theta_tilde = theta_hat - theta_star.T.ravel()
    gamma_inv = np.linalg.inv(Gamma)
    V_dot = 2 * np.einsum("ti,ij,tj->t", e, P, e_dot) + 2 * np.einsum(
        "tki,kij,tkj->t", theta_tilde.reshape(-1, m, p), gamma_inv,
        rates[:, 2 * n:].reshape(-1, m, p))
    d = np.array([_disturbance(ti, d_max, m) for ti in t])
    return dict(t=t, e=e, theta_hat=theta_hat, theta_tilde=theta_tilde, V_dot=V_dot, d=d,
                P=P)


@pytest.fixture(scope="module", params=sorted(LOOPS))
def simulated(request):
    spec = LOOPS[request.param]
    gamma = spec["Gamma"] if spec["B"].shape[1] > 1 else spec["Gamma"][0]
    sigma = spec["sigma"] if spec["B"].shape[1] > 1 else float(spec["sigma"][0])
    bound = ultimate_bound(spec["A_m"], spec["B"], spec["Q"], sigma=sigma,
                           d_max=spec["d_max"],
                           theta_star_norm=np.linalg.norm(spec["theta_star"], axis=0),
                           Gamma=gamma)
    run = simulate_loop(**spec)
    run["V"] = bound.lyapunov_function(run["e"], run["theta_tilde"])
    return spec, bound, run


def test_simulated_loop_obeys_the_spec_derivative_identity(simulated):
    """Along the loop V̇ = −eᵀQe + 2eᵀPBd − 2Σσ_jθ̃_jᵀθ̂_j: the matched terms cancel."""
    spec, bound, run = simulated
    e, d = run["e"], run["d"]
    m = spec["B"].shape[1]
    leakage = np.einsum("j,tji,tji->t", spec["sigma"], run["theta_tilde"].reshape(len(e), m, -1),
                        run["theta_hat"].reshape(len(e), m, -1))
    identity = (-np.einsum("ti,ij,tj->t", e, spec["Q"], e)
                + 2 * np.einsum("ti,ij,tj->t", e, bound.P @ spec["B"], d) - 2 * leakage)
    assert np.max(np.linalg.norm(run["d"], axis=1)) <= spec["d_max"] * (1 + 1e-15)
    # both sides evaluated from the same states: only rounding (terms ~10 → 1e-12)
    np.testing.assert_allclose(run["V_dot"], identity, rtol=0, atol=1e-10)


def test_simulated_V_dot_obeys_the_young_bound(simulated):
    """V̇ <= −c_e‖e‖² − c_θ‖θ̃‖² + c_0 at every sample, so V̇ < 0 outside the residual set."""
    _, bound, run = simulated
    e_norm = np.linalg.norm(run["e"], axis=1)
    theta_norm = np.linalg.norm(run["theta_tilde"], axis=1)
    bound_rate = -bound.c_e * e_norm ** 2 - bound.c_theta * theta_norm ** 2 + bound.c_0
    # an inequality between exact evaluations: slack only for rounding
    assert np.all(run["V_dot"] <= bound_rate + 1e-10)
    outside = ~bound.residual_set(e_norm, theta_norm)
    assert np.all(run["V_dot"][outside] < 0)


def test_simulated_V_stays_under_the_envelope(simulated):
    """V(t) <= V(0)e^{−αt} + (β/α)(1 − e^{−αt}) for all sampled t (Problem 3)."""
    _, bound, run = simulated
    envelope = bound.envelope(run["t"], run["V"][0])
    # integration error at rtol 1e-10 is far below this relative slack
    assert np.all(run["V"] <= envelope * (1 + 1e-8))
    assert np.max(run["V"] / envelope) <= 1 + 1e-8


def test_simulated_loop_ends_inside_the_asymptotic_bounds(simulated):
    """Once V(0)e^{−αt} is negligible, V <= β/α and ‖e‖ <= sqrt(β/(αλmin(P)))."""
    _, bound, run = simulated
    t, V = run["t"], run["V"]
    transient_gone = V[0] * np.exp(-bound.alpha * t) <= 1e-6 * bound.asymptotic_V
    assert transient_gone[-1] and transient_gone.sum() > 1000    # a long tail is checked
    # the envelope minus β/α is below 1e-6·β/α there
    assert np.all(V[transient_gone] <= bound.asymptotic_V * (1 + 1e-6))
    e_norm = np.linalg.norm(run["e"], axis=1)
    assert np.all(e_norm[transient_gone] <= bound.asymptotic_error_bound * (1 + 1e-6))
    theta_norm = np.linalg.norm(run["theta_tilde"], axis=1)
    assert np.all(theta_norm[transient_gone]
                  <= bound.asymptotic_parameter_error_bound * (1 + 1e-6))


def test_simulated_loop_visits_the_residual_set(simulated):
    """The trajectory starts outside the residual set and enters it.

    Theory only says the trajectory comes arbitrarily close to the residual set (outside it
    V̇ < 0 stays away from 0) and is ultimately confined to the level set V <= β/α around
    it; the residual set is not invariant (the two-state loop leaves it again in about 4 %
    of its last quarter), so only the entry is checked, as a property of these examples.
    """
    _, bound, run = simulated
    inside = bound.residual_set(np.linalg.norm(run["e"], axis=1),
                                np.linalg.norm(run["theta_tilde"], axis=1))
    assert not inside[0] and inside.any()
