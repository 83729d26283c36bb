"""The joint small-gain index of uncertainty at the plant input and output at once
(raclab.mimo.joint): its interconnection against the closed-form blocks, its value against
a brute-force search over the scaling and a dense frequency grid, its limits (one side's
weight zero: that side's index, exactly), the certificate it gives (random perturbations
inside it never destabilise), and the invariances (frequency scaling, batch order)."""

from __future__ import annotations

import numpy as np
import pytest

from raclab.errors import InvalidValueError
from raclab.mimo import (StateSpace, block_diagonal, joint_small_gain_index,
                         joint_small_gain_indices, small_gain_index)
from raclab.mimo.joint import _weighted_closed_loop

# a coupled, open-loop unstable 2×2 plant with a dynamic controller (a lead per channel)
PLANT = StateSpace([[0.5, 1.0, 0.0], [0.0, -2.0, 1.0], [0.5, 0.0, -3.0]],
                   [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], [[1.0, 0.0, 0.0], [0.2, 0.0, 1.0]],
                   np.zeros((2, 2)))
CONTROLLER = StateSpace([[-10.0, 0.0], [0.0, -8.0]], [[1.0, 0.0], [0.0, 1.0]],
                        [[-20.0, 0.0], [0.0, -15.0]], [[3.0, 0.2], [0.1, 2.5]])


def lag_error(tau):
    """1/(τs + 1) − 1 = −τs/(τs + 1)."""
    return StateSpace([[-1.0 / tau]], [[1.0 / tau]], [[1.0]], [[-1.0]])


def zero(size):
    return StateSpace(np.zeros((0, 0)), np.zeros((0, size)), np.zeros((size, 0)),
                      np.zeros((size, size)))


W_IN = block_diagonal([lag_error(0.05), lag_error(0.02)])
W_OUT = block_diagonal([lag_error(0.01), zero(1)])


def responses(system, omega):
    return system.frequency_response(omega)


def test_the_interconnection_is_the_closed_form_blocks():
    """M = [[−T_i W_i, −S_i K W_o], [P S_i W_i, −T_o W_o]] at every frequency."""
    omega = np.geomspace(1e-2, 1e3, 41)
    P, K = responses(PLANT, omega), responses(CONTROLLER, omega)
    w_in, w_out = responses(W_IN, omega), responses(W_OUT, omega)
    s_i = np.linalg.inv(np.eye(2) + K @ P)
    t_i, t_o = np.eye(2) - s_i, P @ K @ np.linalg.inv(np.eye(2) + P @ K)
    want = np.block([[-t_i @ w_in, -s_i @ K @ w_out], [P @ s_i @ w_in, -t_o @ w_out]])
    got = _weighted_closed_loop(PLANT, CONTROLLER, W_IN, W_OUT).frequency_response(omega)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-13)


def test_the_index_is_the_scaled_norm_minimised_over_the_scaling():
    """Against brute force: on a dense ω grid, σ_max(D M D⁻¹) at the reported d is at most
    the value (the norm is exact), and no d of a fine grid does better than the value (the
    search found the minimum, to 1e-4)."""
    found = joint_small_gain_index(PLANT, CONTROLLER, W_IN, W_OUT)
    assert found.nominal_stable and found.certified
    omega = np.concatenate([np.geomspace(1e-3, 1e5, 2001), [found.frequency_rad_s]])
    m = _weighted_closed_loop(PLANT, CONTROLLER, W_IN, W_OUT).frequency_response(omega)

    def scaled_norm(d):
        scale = np.array([1.0, 1.0, d, d])
        return np.linalg.svd(m * scale[:, None] / scale[None, :], compute_uv=False)[:, 0].max()

    assert scaled_norm(found.scaling) <= found.value * (1 + 1e-9)
    assert scaled_norm(found.scaling) == pytest.approx(found.value, rel=1e-9)
    brute = min(scaled_norm(d) for d in np.geomspace(1e-2, 1e2, 161))  # >= the true minimum
    assert found.value <= brute * (1 + 1e-4)
    # above each side's own index (the diagonal blocks)
    alone = (small_gain_index(PLANT, CONTROLLER, W_IN).value,
             small_gain_index(PLANT, CONTROLLER, W_OUT, at="output").value)
    assert found.value >= max(alone) * (1 - 1e-9)
    assert found.value > 1.01 * max(alone)  # the two sides interact here


def test_a_side_without_weight_gives_the_other_sides_index():
    with_inputs = joint_small_gain_index(PLANT, CONTROLLER, W_IN, zero(2))
    with_outputs = joint_small_gain_index(PLANT, CONTROLLER, zero(2), W_OUT)
    assert with_inputs.value == pytest.approx(small_gain_index(PLANT, CONTROLLER, W_IN).value,
                                              rel=1e-12)
    assert with_outputs.value == pytest.approx(
        small_gain_index(PLANT, CONTROLLER, W_OUT, at="output").value, rel=1e-12)
    assert joint_small_gain_index(PLANT, CONTROLLER, zero(2), zero(2)).value == 0.0


def test_perturbations_inside_the_certificate_never_destabilise():
    """Constant weights w_i·I, w_o·I scaled so the index is 0.98: 300 random complex
    perturbations Δ_i, Δ_o of norm 1 (the plant input and the measurement (I + wΔ)) keep
    every closed loop stable: the certificate, by its definition. Scaled to 1.5 instead,
    some real perturbation of the same kind is found that destabilises (the index is not
    far from what it certifies)."""
    def constant(w):
        return StateSpace(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), w * np.eye(2))

    unit = joint_small_gain_index(PLANT, CONTROLLER, constant(1.0), constant(0.5)).value
    rng = np.random.default_rng(3)

    def closed_loop_poles(w_in, w_out, d_in, d_out):
        """u = −K ỹ, ỹ = (I + w_o Δ_o) y, the plant driven by (I + w_i Δ_i) u (complex)."""
        b, c = PLANT.b @ (np.eye(2) + w_in * d_in), (np.eye(2) + w_out * d_out) @ PLANT.c
        k = CONTROLLER
        a = np.block([[PLANT.a - b @ k.d @ c, -b @ k.c], [k.b @ c, k.a]])
        return np.linalg.eigvals(a)

    def random_unit():
        d = rng.normal(size=(2, 2)) + 1j * rng.normal(size=(2, 2))
        return d / np.linalg.norm(d, 2)

    c = 0.98 / unit
    for _ in range(300):
        poles = closed_loop_poles(c, 0.5 * c, random_unit(), random_unit())
        assert np.max(poles.real) < 0
    c = 1.5 / unit
    worst = max(np.max(closed_loop_poles(c, 0.5 * c, sign * np.eye(2), other * np.eye(2)).real)
                for sign in (-1, 1) for other in (-1, 1))
    assert worst > 0


def test_the_index_is_invariant_to_frequency_scaling_and_batch_order():
    """P(s/c), K(s/c), W(s/c): the same index and scaling, its frequency times c; a batch
    in any order gives each loop its own value."""
    c = 100.0

    def scaled(system):
        return StateSpace(system.a * c, system.b * c, system.c, system.d)

    base = joint_small_gain_index(PLANT, CONTROLLER, W_IN, W_OUT)
    fast = joint_small_gain_index(scaled(PLANT), scaled(CONTROLLER), scaled(W_IN), scaled(W_OUT))
    assert fast.value == pytest.approx(base.value, rel=1e-7)
    assert fast.frequency_rad_s == pytest.approx(c * base.frequency_rad_s, rel=1e-4)
    loops = [(PLANT, CONTROLLER), (PLANT, 0.5 * np.asarray(CONTROLLER.d)), (PLANT, CONTROLLER)]
    weights = [(W_IN, W_OUT), (W_IN, W_OUT), (W_IN, zero(2))]
    forward = joint_small_gain_indices(loops, weights)
    backward = joint_small_gain_indices(loops[::-1], weights[::-1])[::-1]
    assert [f.value for f in forward] == [b.value for b in backward]
    assert forward[0].value == base.value


def test_an_unstable_nominal_loop_has_no_certificate_and_bad_weights_are_named():
    unstable = joint_small_gain_index(PLANT, -np.asarray(CONTROLLER.d), W_IN, W_OUT)
    assert unstable.value == np.inf and not unstable.certified
    with pytest.raises(InvalidValueError, match="weight: expected a 2×2 weight"):
        joint_small_gain_index(PLANT, CONTROLLER, zero(3), W_OUT)
    growing = StateSpace([[1.0]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(InvalidValueError, match="weight: expected a stable weight"):
        joint_small_gain_index(PLANT, CONTROLLER, W_IN, block_diagonal([growing, zero(1)]))
    with pytest.raises(InvalidValueError, match=r"weights: expected one \(W_i, W_o\) pair per loop"):
        joint_small_gain_indices([(PLANT, CONTROLLER)], [])


def test_a_peak_just_above_the_feedthrough_gain_is_found():
    """The H∞ iteration's regression case (raclab.mimo.hinf): D M D⁻¹ at d = 8.3489 peaks at
    6.79 rad/s, 0.23 % above σ_max(D) and between the poles' frequencies; started at
    σ_max(D) the Hamiltonian lost its imaginary eigenvalues to rounding and reported the
    peak at ω = ∞. The peak matches a dense grid and its stated tolerance holds."""
    from raclab.mimo import singular_value_peak

    m = _weighted_closed_loop(PLANT, CONTROLLER, W_IN, W_OUT)
    scale = np.array([1.0, 1.0, 8.348905755008387, 8.348905755008387])
    system = StateSpace(m.a, m.b / scale[None, :], m.c * scale[:, None],
                        m.d * scale[:, None] / scale[None, :])
    peak = singular_value_peak(system)
    omega = np.geomspace(1.0, 50.0, 20001)
    dense = np.linalg.svd(system.frequency_response(omega), compute_uv=False)[:, 0].max()
    assert np.linalg.svd(system.d, compute_uv=False)[0] < 0.998 * dense
    assert peak.value == pytest.approx(dense, rel=1e-8)
    assert dense <= peak.value * (1 + 2 * peak.relative_tolerance)
    assert peak.frequency_rad_s == pytest.approx(6.79, rel=1e-2)  # a flat peak


def test_an_unpolished_peak_keeps_its_tolerance():
    """singular_value_peaks(polish=False), what the search over d compares: the value is
    at most the polished one and within the stated tolerance of it."""
    from raclab.mimo import singular_value_peaks

    m = _weighted_closed_loop(PLANT, CONTROLLER, W_IN, W_OUT)
    polished, rough = (singular_value_peaks([m], 1e-6, polish=flag)[0] for flag in (True, False))
    assert rough.value <= polished.value <= rough.value * (1 + 2 * rough.relative_tolerance)


# -- delayed actuators -----------------------------------------------------------------------
def lag(tau):
    return StateSpace([[-1.0 / tau]], [[1.0 / tau]], [[1.0]], [[0.0]])


CHAINS = block_diagonal([lag(0.05), lag(0.02)])  # W_IN = CHAINS − I


def delayed_scaled_norm(tau, omega, d):
    """σ_max(D M D⁻¹) on a grid with W_i = G·e^{-jωτ} − I (the definition, dense)."""
    from raclab.mimo.joint import _weighted_closed_loop as closed

    identity = [StateSpace(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.eye(2))] * 2
    n = closed(PLANT, CONTROLLER, *identity).frequency_response(omega)
    w = np.zeros((omega.size, 4, 4), dtype=complex)
    w[:, :2, :2] = CHAINS.frequency_response(omega) * np.exp(
        -1j * omega[:, None] * np.asarray(tau))[:, None, :] - np.eye(2)
    w[:, 2:, 2:] = W_OUT.frequency_response(omega)
    scale = np.array([1.0, 1.0, d, d])
    return np.linalg.svd((n @ w) * scale[:, None] / scale[None, :], compute_uv=False)[:, 0]


def test_the_delayed_index_without_delays_is_the_rational_one():
    """Delays 0: the grid search with its bound beyond the band gives the exact rational
    index to 0.2 %, never below it."""
    from raclab.mimo import delayed_joint_small_gain_indices

    exact = joint_small_gain_index(PLANT, CONTROLLER, W_IN, W_OUT).value
    found = delayed_joint_small_gain_indices([(PLANT, CONTROLLER)], [(CHAINS, [0.0, 0.0], W_OUT)])[0]
    assert exact * (1 - 1e-9) <= found <= exact * 1.002


def test_the_delayed_index_is_the_scaled_norm_with_the_delays(monkeypatch):
    """Delays of 10 and 30 ms: at the d the search stops at, the value is the dense grid's
    sup of σ_max(D M D⁻¹) with the delays in W_i (not below it: never optimistic), and no d
    of a fine grid does better; the delays raise the index; an unstable nominal loop has
    none; a zero W_o gives the actuators' delayed index."""
    import raclab.mimo.joint as joint
    from raclab.mimo import delayed_joint_small_gain_indices, delayed_small_gain_indices

    tau = [0.01, 0.03]
    chosen = {}
    search = joint.golden_maximum

    def spy(*args):
        chosen["log_d"] = search(*args)
        return chosen["log_d"]

    monkeypatch.setattr(joint, "golden_maximum", spy)
    found = delayed_joint_small_gain_indices([(PLANT, CONTROLLER)], [(CHAINS, tau, W_OUT)])[0]
    d = float(np.exp(chosen["log_d"][0]))
    omega = np.geomspace(1e-3, 1e5, 40001)
    dense = delayed_scaled_norm(tau, omega, d).max()
    assert dense <= found * (1 + 1e-9) and found == pytest.approx(dense, rel=1e-6)
    assert found <= min(delayed_scaled_norm(tau, omega, x).max()
                        for x in np.geomspace(d / 2, 2 * d, 9)) * (1 + 1e-9)
    assert found > joint_small_gain_index(PLANT, CONTROLLER, W_IN, W_OUT).value
    assert delayed_joint_small_gain_indices([(PLANT, -np.asarray(CONTROLLER.d))],
                                            [(CHAINS, tau, W_OUT)]) == [np.inf]
    static = np.asarray(CONTROLLER.d)
    assert delayed_joint_small_gain_indices([(PLANT, static)], [(CHAINS, tau, zero(2))]) == \
        delayed_small_gain_indices([(PLANT, static)], [(CHAINS, tau)])
