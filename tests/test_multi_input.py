"""Multi-input adaptive loops (raclab.loops.MultiInputLoop): simulated by the one generated
engine, checked against the matrix equations stepped by hand and against the single-input
engine (a 1-input loop); their frozen MIMO loops, scenario files, sweeps, families and
workflow."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import minimize_scalar

from raclab.errors import InvalidTypeError, InvalidValueError
from raclab.laws import (BoxProjection, DeadZone, EModification, GradientLaw, NormBallProjection,
                         Normalization, SigmaModification)
from raclab.loops import (Actuator, AdaptiveLoop, FirstOrderLag, MultiInputLoop, MultiInputPlant,
                          MultiInputReferenceModel, Plant, ReferenceModel, Regressor,
                          SecondOrderMode, Sensor, StateFeedback, TransportDelay)
from raclab.signals import Sinusoids, Step
from raclab.simulate import METRICS, simulate

pytestmark = pytest.mark.xdist_group("multi_input")  # one worker: kernels compiled once

A = np.array([[0.2, 1.0], [-0.5, -0.3]])
B = np.array([[1.0, 0.2], [0.4, 1.0]])
AM = np.array([[-2.0, 0.5], [0.0, -3.0]])
BM = np.array([[2.0, 0.0], [0.0, 3.0]])
LAM = np.array([0.7, 1.3])
PHI = Regressor(("abs_state_times_state",))
THETA_STAR = np.array([[0.3, -0.2], [0.1, 0.4]])  # p×m


GAMMA = [4.0, 3.0, 2.0, 2.0, 1.0, 1.5]


def coupled(sigma=0.05, box=(-8.0, 8.0), u_max=(1.5, np.inf), tau=0.02, d_in=(0.0, 0.2),
            modifications=(), delay=0.0, rate_limit=np.inf, gamma=GAMMA, sensors=None):
    return MultiInputLoop(
        MultiInputPlant(A, B, LAM, PHI, THETA_STAR), MultiInputReferenceModel(AM, BM),
        GradientLaw(gamma, "lyapunov", modifications=(
            SigmaModification(sigma), BoxProjection(*box)) + tuple(modifications)),
        regressor=PHI,
        actuators=(Actuator((FirstOrderLag(tau),) + ((TransportDelay(delay),) if delay else ()),
                            u_max=u_max[0]), Actuator(u_max=u_max[1], rate_limit=rate_limit)),
        references=(Sinusoids((1.0,), (0.7,), offset=0.5), Step(1.0, -1.0)),
        input_disturbances=d_in, x0=(0.1, -0.2),
        sensors=Sensor() if sensors is None else tuple(Sensor(FirstOrderLag(t)) if t else Sensor()
                                                       for t in sensors))


def hand_stepped(loop, t_final, dt, tau, sensor_taus=(0.0, 0.0)):
    """The loop's equations in matrix form, forward Euler in the engine's order (every rate
    from the step's start, then the update, then the box): the oracle. A state with a
    sensor lag τ_s is measured as z' = (x − z)/τ_s, z(0) = 0; the controller and the law
    see z, the plant's φ the true x."""
    n, m = 2, 2
    law = loop.law
    gammas = law.column_gammas(loop.regressor_size, m)  # Γ_j of each column
    sigma = law.modification(SigmaModification).sigma
    box = law.modification(BoxProjection)
    dead_zone = law.modification(DeadZone)
    e_mod = law.modification(EModification)
    normalization = law.modification(Normalization)
    ball = law.modification(NormBallProjection)
    P = solve_continuous_lyapunov(AM.T, -np.eye(n))
    PB = P @ B * np.sign(LAM)
    x, xm, a = np.array(loop.x0), np.zeros(n), 0.0
    z, lagged = np.zeros(n), np.array(sensor_taus) > 0
    theta = np.zeros((loop.regressor_size, m))
    u_max = np.array([a.u_max for a in loop.actuators])
    slew = np.array([a.rate_limit for a in loop.actuators])
    delay = round(loop.actuators[0].delay_s / dt)  # steps, channel 0
    sent, u_prev = [], np.zeros(m)
    steps = round(t_final / dt)
    xs, thetas, us = [], [], []
    for k in range(steps):
        t = np.array([k * dt])
        r = np.array([s.sample(t)[0] for s in loop.references])
        d = np.array([s.sample(t)[0] for s in loop.input_disturbances])
        measured = np.where(lagged, z, x)
        e = measured - xm
        eps = PB.T @ e
        phi, phi_measured = np.abs(x) * x, np.abs(measured) * measured
        omega = np.concatenate([-measured, r, -phi_measured])
        u = np.clip(theta.T @ omega, np.maximum(-u_max, u_prev - slew * dt),
                    np.minimum(u_max, u_prev + slew * dt))
        u_prev = u
        xs.append(x.copy()), thetas.append(theta.T.ravel().copy()), us.append(u.copy())
        sent.append(u[0])
        u_act = np.array([a, u[1]])
        u_lag_in = (sent[k - delay] if k >= delay else 0.0) if delay else u[0]
        x_rate = A @ x + (B * LAM) @ (u_act + THETA_STAR.T @ phi) + B @ d
        xm_rate = AM @ xm + BM @ r
        theta_rate = np.empty_like(theta)
        for j in range(m):  # each column: the single-input law with ε_j
            column = theta[:, j]
            active = dead_zone is None or abs(eps[j]) > dead_zone.width
            scale = 1.0 / (1.0 + normalization.kappa * omega @ omega) if normalization else 1.0
            rate = -(gammas[j] @ omega) * eps[j] * scale * active - sigma * column
            if e_mod is not None:
                rate = rate - e_mod.nu * abs(eps[j]) * (gammas[j] @ column)
            if ball is not None:
                top2, tol = ball.theta_max ** 2, ball.tolerance
                f = ((1 + tol) * column @ column - top2) / (tol * top2)
                g = 2 * (1 + tol) * column / (tol * top2)
                if f > 0 and g @ rate > 0:
                    rate = rate - f * g * (g @ rate) / (g @ g)
            theta_rate[:, j] = rate
        a_rate = (u_lag_in - a) / tau
        z_rate = np.where(lagged, (x - z) / np.where(lagged, sensor_taus, 1.0), 0.0)
        x, xm, a, z = x + dt * x_rate, xm + dt * xm_rate, a + dt * a_rate, z + dt * z_rate
        theta = np.clip(theta + dt * theta_rate, box.lower, box.upper)
    return np.array(xs), np.array(thetas), np.array(us)


@pytest.mark.parametrize("delay, rate_limit", [(0.0, np.inf), (0.05, 2.0)])
def test_the_engine_steps_the_matrix_equations(delay, rate_limit):
    """A coupled 2-input plant with Λ, a matched φ(x), a lag and saturation on one channel
    (and a transport delay), a rate limit on the other, an input disturbance, leakage and a
    box: the engine's run is the matrix equations stepped by hand (to rounding: the sums
    are taken in another order)."""
    loop = coupled(delay=delay, rate_limit=rate_limit)
    result = simulate(loop, t_final=3.0, dt=1e-3, record_points=3000)
    xs, thetas, us = hand_stepped(loop, 3.0, 1e-3, 0.02)
    assert result.status[0] == "ok"
    np.testing.assert_allclose(result.x[0], xs, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(result.theta_hat[0], thetas, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(result.control[0], us, rtol=1e-9, atol=1e-12)
    assert result.control.shape == (1, 3000, 2)
    assert np.abs(us[:, 0]).max() == pytest.approx(1.5)  # the saturation binds
    # the metrics are of the vector signals: ‖u‖ and the largest |u_j|
    assert result.metrics["max_abs_control"][0] == pytest.approx(np.abs(us).max(), rel=1e-12)
    assert result.metrics["rms_control"][0] == pytest.approx(
        np.sqrt(np.mean(np.sum(us ** 2, axis=1))), rel=1e-9)
    assert result.metrics["saturated_fraction"][0] > 0
    if rate_limit < np.inf:  # the rate limit binds
        assert np.abs(np.diff(us[:, 1])).max() == pytest.approx(rate_limit * 1e-3, rel=1e-9)


def test_the_controller_and_the_law_see_the_measured_states():
    """A sensor lag on one state, none on the other: the controller's −K̂_xᵀx̃ and φ(x̃)
    and the law's e = x̃ − x_m are of the measured state, the plant's φ(x) of the true one,
    in the engine as in the matrix oracle."""
    sensor_taus = (0.03, 0.0)
    loop = coupled(sensors=sensor_taus)
    result = simulate(loop, t_final=3.0, dt=1e-3, record_points=3000)
    xs, thetas, us = hand_stepped(loop, 3.0, 1e-3, 0.02, sensor_taus)
    assert result.status[0] == "ok"
    np.testing.assert_allclose(result.x[0], xs, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(result.theta_hat[0], thetas, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(result.control[0], us, rtol=1e-9, atol=1e-12)
    # the lag matters: without it the run is another one
    plain = simulate(coupled(), t_final=3.0, dt=1e-3, record_points=3000)
    assert np.abs(plain.control[0] - result.control[0]).max() > 1e-3


def single_input_pair(modifications=(), u_max=2.0):
    """The same single-input loop as an AdaptiveLoop and as a 1-input MultiInputLoop."""
    A1, B1 = np.array([[0.0, 1.0], [1.5, -0.4]]), np.array([[0.0], [1.0]])
    Am, Bm = np.array([[0.0, 1.0], [-4.0, -2.8]]), np.array([[0.0], [4.0]])
    law = GradientLaw(3.0, "lyapunov", modifications=(SigmaModification(0.02),) + modifications)
    actuator = Actuator((FirstOrderLag(0.03), SecondOrderMode(60.0, 0.5)), u_max=u_max)
    reference = Sinusoids((1.0, 0.6), (0.3, 2.0))
    siso = AdaptiveLoop(Plant(A1, B1, input_effectiveness=0.8, regressor=PHI, theta_star=(0.5, -0.3)),
                        ReferenceModel(Am, Bm), StateFeedback(PHI), law, actuator=actuator,
                        reference=reference, input_disturbance=0.1, x0=(0.2, 0.0))
    mimo = MultiInputLoop(MultiInputPlant(A1, B1, [0.8], PHI, [[0.5], [-0.3]]),
                          MultiInputReferenceModel(Am, Bm), law, regressor=PHI,
                          actuators=actuator, references=reference, input_disturbances=0.1,
                          x0=(0.2, 0.0))
    return siso, mimo


@pytest.mark.parametrize("method, modifications", [
    # the lean kernel (leakage and the box alone) and the full law; RK4 takes the same
    # generated path for one input whichever loop type packs it
    ("euler", ()),
    ("euler", (DeadZone(0.01), EModification(0.05), Normalization(0.3), NormBallProjection(3.0)))])
def test_a_single_input_loop_is_the_single_input_engine_to_the_bit(method, modifications):
    siso, mimo = single_input_pair(modifications)
    assert mimo.parameter_count == siso.parameter_count == 5
    one, other = (simulate(loop, t_final=4.0, dt=1e-3, method=method) for loop in (siso, mimo))
    for name in ("error_norm", "control", "theta_hat", "x", "x_m", "theta_final", "theta_max",
                 "theta_min", "excursion_theta", "excursion_at_s"):
        np.testing.assert_array_equal(getattr(one, name), getattr(other, name), name)
    for metric in METRICS:
        assert one.metrics[metric][0] == other.metrics[metric][0], metric


@pytest.mark.parametrize("modifications", [
    (DeadZone(0.05), EModification(0.2), Normalization(0.5), NormBallProjection(0.2, 0.2))])
def test_each_column_follows_the_single_input_law_with_its_own_error(modifications):
    """The dead zone and the e-modification act on |ε_j|, the norm ball on ‖θ̂_j‖ of each
    column, the normalization on ω: the full-law kernel against the matrix oracle, with
    a ball small enough to bind (and a dead zone to switch)."""
    loop = coupled(modifications=modifications)
    result = simulate(loop, t_final=3.0, dt=1e-3, record_points=3000)
    xs, thetas, us = hand_stepped(loop, 3.0, 1e-3, 0.02)
    np.testing.assert_allclose(result.x[0], xs, rtol=1e-8, atol=1e-11)
    np.testing.assert_allclose(result.theta_hat[0], thetas, rtol=1e-8, atol=1e-11)
    norms = np.linalg.norm(thetas.reshape(len(thetas), 2, -1), axis=2)
    assert 0.2 / np.sqrt(1.2) < norms.max() <= 0.2  # inside the ball's boundary layer: it binds


def test_each_column_adapts_with_its_own_gain():
    """Γ as a stack of Γ_j, one per column (a block-diagonal Γ): the engine's run is the
    matrix oracle with each column's Γ_j, and a stack of equal Γ_j is the shared Γ to the
    bit."""
    other = [1.0, 0.5, 2.0, 2.0, 3.0, 0.7]
    loop = coupled(gamma=np.array([np.diag(GAMMA), np.diag(other)]))
    result = simulate(loop, t_final=3.0, dt=1e-3, record_points=3000)
    xs, thetas, _ = hand_stepped(loop, 3.0, 1e-3, 0.02)
    np.testing.assert_allclose(result.x[0], xs, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(result.theta_hat[0], thetas, rtol=1e-9, atol=1e-12)
    shared, stacked = (simulate(coupled(gamma=g), t_final=1.0, dt=1e-3)
                       for g in (GAMMA, np.array([np.diag(GAMMA)] * 2)))
    np.testing.assert_array_equal(shared.theta_hat, stacked.theta_hat)
    assert loop.law.gamma_matrix(12)[6:, 6:].diagonal().tolist() == other
    with pytest.raises(InvalidValueError, match=r"^gamma: expected one 6x6 Γ_j per column"):
        coupled(gamma=np.array([np.diag(GAMMA)] * 3))


def test_a_batch_of_multi_input_loops_gives_each_its_own_numbers():
    loops = [coupled(), coupled(sigma=0.0, box=(-1.0, 1.0)), coupled(u_max=(0.5, 0.8), tau=0.05)]
    batch = simulate(loops[::-1], t_final=1.0, dt=1e-3)
    for i, loop in enumerate(loops[::-1]):
        alone = simulate(loop, t_final=1.0, dt=1e-3)
        for name in ("control", "theta_hat", "x", "theta_final"):
            np.testing.assert_array_equal(getattr(batch, name)[i], getattr(alone, name)[0])


def test_a_diverging_multi_input_loop_is_a_status():
    loop = coupled(sigma=0.0, box=(-np.inf, np.inf), tau=0.2)  # the coupled loop's kernel
    loop = dataclasses.replace(loop, law=GradientLaw(np.full(6, 1e4), "lyapunov", modifications=(
        SigmaModification(0.0), BoxProjection(-np.inf, np.inf))), references=(Step(0.0, 5.0), 3.0))
    result = simulate(loop, t_final=20.0, dt=1e-3)
    assert result.status[0] == "diverged" and np.isfinite(result.diverged_at_s[0])


@pytest.mark.parametrize("change, field", [
    (dict(law=GradientLaw(1.0, "output")), "law.error"),
    (dict(actuators=(Actuator(),)), "actuators"),
    (dict(references=(1.0, "up")), "references[1]"),
    (dict(theta0=np.zeros(5)), "theta0"),
    (dict(reference_model=MultiInputReferenceModel(-np.eye(3), np.ones((3, 2)))), "reference_model"),
    (dict(plant=MultiInputPlant(A, B, LAM, command_input=np.ones((2, 1)))), "plant.command_input"),
])
def test_bad_parts_name_the_field(change, field):
    parts = dict(plant=MultiInputPlant(A, B, LAM), reference_model=MultiInputReferenceModel(AM, BM),
                 law=GradientLaw(1.0, "lyapunov"))
    with pytest.raises((InvalidValueError, InvalidTypeError), match=field.replace("[", r"\[")):
        MultiInputLoop(**{**parts, **change})


@pytest.mark.parametrize("kwargs, field", [
    (dict(B=np.array([[1.0, 2.0], [2.0, 4.0]])), "B"),
    (dict(input_effectiveness=[1.0, 0.0]), "input_effectiveness"),
    (dict(regressor=PHI, theta_star=np.zeros((2, 3))), "theta_star"),
])
def test_bad_plants_name_the_field(kwargs, field):
    with pytest.raises(InvalidValueError, match=field):
        MultiInputPlant(**{"A": A, "B": B, **kwargs})


# -- the frozen MIMO loop -------------------------------------------------------------------
def ideal_theta(loop):
    """θ̂ of the matching conditions A − BΛK̄ = A_m, BΛK_r = B_m (B square: exact)."""
    BL = loop.plant.B * loop.plant.input_effectiveness
    K = np.linalg.solve(BL, loop.plant.A - loop.reference_model.A)  # m×n, u = −K x
    Kr = np.linalg.solve(BL, loop.reference_model.B)
    return np.vstack([K.T, Kr.T])  # w×m: K_x = Kᵀ, K_r = Krᵀ


def test_the_frozen_loop_at_the_matching_gains_has_the_reference_model_poles():
    from raclab.mimo import closed_loop_stable

    loop = MultiInputLoop(MultiInputPlant(A, B, LAM), MultiInputReferenceModel(AM, BM),
                          GradientLaw(1.0, "lyapunov"))
    theta = ideal_theta(loop).T.ravel()
    np.testing.assert_allclose(loop.frozen_gain(theta), np.linalg.solve(B * LAM, A - AM), rtol=1e-14)
    poles = closed_loop_stable(*loop.frozen_pair(theta)).poles
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(np.linalg.eigvals(AM)),
                               atol=1e-12)


@pytest.mark.filterwarnings("ignore::raclab.errors.RedundantParametersWarning")  # on purpose
def test_the_frozen_gain_carries_the_linear_part_of_the_regressor():
    """u = −K̂_xᵀx − Θ̂ᵀφ(x) with φ = Mx: the frozen gain is K̂_xᵀ + Θ̂ᵀM."""
    M = np.array([[1.0, 2.0], [0.0, -1.0], [3.0, 0.5]])
    phi = Regressor(("linear",), M)
    loop = MultiInputLoop(MultiInputPlant(A, B, LAM, phi, np.zeros((3, 2))),
                          MultiInputReferenceModel(AM, BM), GradientLaw(1.0, "lyapunov"), regressor=phi)
    columns = np.random.default_rng(3).normal(size=(loop.regressor_size, 2))  # w×m
    theta = columns.T.ravel()
    np.testing.assert_allclose(loop.frozen_gain(theta), columns[:2].T + columns[4:].T @ M, rtol=1e-14)
    assert loop.frozen_parameters == tuple(j * 7 + i for j in range(2) for i in (0, 1, 4, 5, 6))


def test_a_single_input_frozen_loop_has_the_single_input_margins():
    """The 1-input loop's frozen MIMO loop (actuator lag and mode in series) broken at the
    input is the SISO frozen loop: the same exact margins."""
    from raclab.margins import loop_margins
    from raclab.mimo import loop_at_a_time

    siso, mimo = single_input_pair()
    for theta in (np.array([2.0, 1.5, 4.0, 0.3, -0.2]), np.array([5.0, 3.0, 4.0, 0.0, 0.0])):
        single = loop_margins(siso.frozen_loop(theta))
        channel = loop_at_a_time(*mimo.frozen_pair(theta))[0]
        for name in ("phase_margin_deg", "gain_margin_db", "delay_margin_s", "peak_sensitivity",
                     "phase_reserve_deg", "gain_reserve_db"):
            assert getattr(channel, name) == pytest.approx(getattr(single, name), rel=1e-9), name
        assert channel.closed_loop_stable == single.closed_loop_stable


def test_the_frozen_trajectory_is_the_mimo_analysis_of_each_instant():
    from raclab import frozen_mimo_trajectory
    from raclab.mimo import mimo_margins

    from raclab.config import load_scenario

    # the example's loop (an unstable plant) from θ̂(0) = 0
    loop = dataclasses.replace(load_scenario(EXAMPLE).loop, theta0=None)
    result = simulate(loop, t_final=10.0, dt=1e-3, record_points=40)
    trajectory = frozen_mimo_trajectory(loop, result)
    assert trajectory.t[-1] == pytest.approx(10.0) and trajectory.phase_reserve_deg.shape == (trajectory.t.size, 2)
    assert not trajectory.closed_loop_stable[0]  # θ̂(0) = 0 on an unstable plant
    assert trajectory.closed_loop_stable[-1]
    for i in (0, 7, trajectory.t.size - 1):
        alone = mimo_margins(*loop.frozen_pair(trajectory.theta_hat[i]))
        assert trajectory.disk_margin[i] == alone.disk.alpha_lower_bound
        assert trajectory.closed_loop_stable[i] == alone.stability.stable
        np.testing.assert_array_equal(trajectory.phase_reserve_deg[i],
                                      alone.input_loops.figure("phase_reserve_deg"))
        assert trajectory.peak_sensitivity[i] == alone.peaks.input_sensitivity.value
    summary = trajectory.summary()
    assert summary.first_frozen_unstable_at_s == 0.0
    assert summary.worst_disk_margin == 0.0  # an unstable frozen loop has no reserve
    assert summary.worst_peak_sensitivity == np.inf and summary.worst_peak_sensitivity_at_s == 0.0
    stable = trajectory.closed_loop_stable
    late = trajectory.reserve("phase_reserve_deg")[stable]
    assert late.min() >= 0 and np.all(trajectory.reserve("disk_margin")[~stable] == 0)
    assert np.all(trajectory.peak_sensitivity[~stable] == np.inf)
    assert np.all(np.isfinite(trajectory.peak_complementary_sensitivity[stable]))


def test_the_refinement_locates_the_worst_mimo_instants_at_the_step():
    """refine: the run simulated again keeps θ̂ at every step around the worst recorded
    samples; each added instant is a step of the run with that step's θ̂ (bit for bit), its
    figures are that frozen loop's, and no worst is better than the recorded one."""
    from raclab import frozen_mimo_trajectory
    from raclab.config import load_scenario
    from raclab.frozen_mimo import mimo_figures

    loop = load_scenario(EXAMPLE).loop
    coarse = simulate(loop, t_final=4.0, dt=1e-3, record_points=20)
    every_step = simulate(loop, t_final=4.0, dt=1e-3, record_points=4001)
    plain = frozen_mimo_trajectory(loop, coarse, refine=False)
    refined = frozen_mimo_trajectory(loop, coarse, refine=1)
    assert refined.refined and refined.summary().refined and not plain.refined
    assert refined.t.size > plain.t.size and np.all(np.diff(refined.t) > 0)
    steps = np.rint(refined.t / 1e-3).astype(int)
    recorded = steps < every_step.t.size  # the last instant is the end of the run
    assert np.all(np.abs(every_step.t[steps[recorded]] - refined.t[recorded]) < 1e-12)
    np.testing.assert_array_equal(refined.theta_hat[recorded],
                                  every_step.theta_hat[0][steps[recorded]])
    np.testing.assert_array_equal(refined.theta_hat[~recorded], every_step.theta_final)
    added = ~np.isin(refined.t, plain.t)
    again = mimo_figures(loop, refined.t[added], refined.theta_hat[added])
    np.testing.assert_array_equal(again.disk_margin, refined.disk_margin[added])
    np.testing.assert_array_equal(again.phase_reserve_deg, refined.phase_reserve_deg[added])
    one, other = plain.summary(), refined.summary()
    assert other.worst_disk_margin <= one.worst_disk_margin
    assert other.worst_phase_reserve_deg <= one.worst_phase_reserve_deg
    assert other.worst_peak_sensitivity >= one.worst_peak_sensitivity
    assert other.worst_disk_margin < one.worst_disk_margin or \
        other.worst_phase_reserve_deg < one.worst_phase_reserve_deg  # it found something


def test_the_frozen_figures_at_the_output_are_those_of_the_measured_states():
    """at="output": each instant's figures are raclab.mimo's at the plant output (a channel
    per measured state, n = 3 > m = 2: L_o = P K̄ has rank 2), ρ stays at the input; and a
    decoupled loop (B = I, A and K̄ diagonal: L_o = L_i) has the input's figures there."""
    from raclab.frozen_mimo import mimo_figures
    from raclab.mimo import mimo_margins, multiloop_disk_margin

    A3 = np.array([[0.0, 1.0, 0.0], [0.5, -1.0, 0.3], [0.0, 0.2, -2.0]])
    B3 = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    loop = MultiInputLoop(
        MultiInputPlant(A3, B3, [0.8, 1.2]), MultiInputReferenceModel(
            np.array([[0.0, 1.0, 0.0], [-4.0, -2.8, 0.0], [0.0, 0.0, -3.0]]), B3),
        GradientLaw(1.0, "lyapunov"), actuators=(Actuator((FirstOrderLag(0.02),)), Actuator()))
    theta = np.array([[5.0, 2.0, 0.3, 1.0, 0.0, 0.1, 0.2, 2.0, 0.0, 1.0]]) + np.outer(
        np.linspace(0.0, 1.0, 4), np.r_[1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    t = np.arange(4.0)
    output = mimo_figures(loop, t, theta, 3.0, at="output")
    inside = mimo_figures(loop, t, theta, 3.0)
    assert output.at == "output" and output.summary().at == "output"
    assert output.phase_reserve_deg.shape == (4, 3) and inside.phase_reserve_deg.shape == (4, 2)
    np.testing.assert_array_equal(output.small_gain_index, inside.small_gain_index)
    np.testing.assert_array_equal(output.closed_loop_stable, inside.closed_loop_stable)
    for i in range(4):
        pair = loop.frozen_pair(theta[i])
        alone = mimo_margins(*pair)
        np.testing.assert_array_equal(output.phase_reserve_deg[i],
                                      alone.output_loops.figure("phase_reserve_deg"))
        assert output.peak_sensitivity[i] == alone.peaks.output_sensitivity.value
        assert output.disk_margin[i] == multiloop_disk_margin(*pair, at="output").alpha_lower_bound
    decoupled = MultiInputLoop(
        MultiInputPlant(np.diag([0.5, -1.0]), np.eye(2)), MultiInputReferenceModel(
            np.diag([-2.0, -3.0]), np.eye(2)), GradientLaw(1.0, "lyapunov"),
        actuators=(Actuator((FirstOrderLag(0.05),)), Actuator((SecondOrderMode(20.0, 0.3),))))
    theta = np.array([[2.5, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 1.0], [4.0, 0.0, 1.0, 0.0, 0.0, 6.0, 0.0, 1.0]])
    one, other = (mimo_figures(decoupled, [0.0, 1.0], theta, at=at) for at in ("input", "output"))
    for name in ("disk_margin", "phase_reserve_deg", "gain_reserve_db", "delay_margin_s",
                 "peak_sensitivity", "singular_value_phase_margin_deg"):
        np.testing.assert_allclose(getattr(other, name), getattr(one, name), rtol=1e-9,
                                   err_msg=name)
    with pytest.raises(InvalidValueError, match="^at: "):
        mimo_figures(decoupled, [0.0], theta[:1], at="sensor")


def test_the_frozen_loop_carries_the_sensors_of_the_measured_states():
    """Sensor dynamics per state enter the frozen plant after the plant (u to x̃). Decoupled
    (A, Λ and K̄ diagonal, B = I): each channel, at the input and at the output, has the exact
    SISO margins of k_j λ_j/(s − a_j)·G_a,j·G_s,j. Coupled: the closed-loop poles and the
    input sensitivity are python-control's of the same interconnection (its own
    realization of each element); ρ_i is the actuators' alone, ρ_o the sensors' (W_o =
    diag(G_s − 1)), ρ above both."""
    import control

    from raclab.frozen_mimo import mimo_figures
    from raclab.lti import TransferFunction
    from raclab.margins import loop_margins
    from raclab.mimo import closed_loop_stable, sensitivity_response

    lag, mode, sensor_lag = FirstOrderLag(0.05), SecondOrderMode(20.0, 0.3), FirstOrderLag(0.01)
    sensor_mode = SecondOrderMode(60.0, 0.5)
    decoupled = MultiInputLoop(
        MultiInputPlant(np.diag([0.5, -1.0]), np.eye(2), [0.8, 1.5]), MultiInputReferenceModel(
            np.diag([-2.0, -3.0]), np.eye(2)), GradientLaw(1.0, "lyapunov"),
        actuators=(Actuator(lag), Actuator(mode)), sensors=(Sensor(sensor_lag), Sensor(sensor_mode)))
    theta = np.array([[2.5, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 1.0], [4.0, 0.0, 1.0, 0.0, 0.0, 6.0, 0.0, 1.0]])
    figures = {at: mimo_figures(decoupled, [0.0, 1.0], theta, at=at) for at in ("input", "output")}
    for i, row in enumerate(theta):
        for j, (a, lam, k, actuator, sensor) in enumerate(zip(
                (0.5, -1.0), (0.8, 1.5), (row[0], row[5]), (lag, mode), (sensor_lag, sensor_mode))):
            single = loop_margins(TransferFunction([k * lam], [1.0, -a])
                                  * actuator.transfer_function() * sensor.transfer_function())
            for trajectory in figures.values():
                for name in ("phase_reserve_deg", "gain_reserve_db", "delay_margin_s"):
                    assert getattr(trajectory, name)[i, j] == pytest.approx(
                        getattr(single, name), rel=1e-9), name
                assert trajectory.closed_loop_stable[i] == single.closed_loop_stable
        # ρ_o: the largest channel's sup |T0_j·(G_s,j − 1)|, T0_j = kλ/(s − a + kλ)
        peaks = []
        for a, lam, k, sensor in zip((0.5, -1.0), (0.8, 1.5), (row[0], row[5]),
                                     (sensor_lag, sensor_mode)):
            def weighted(w, a=a, lam=lam, k=k, sensor=sensor):
                s = 1j * w
                G = sensor.transfer_function()
                return abs(k * lam / (s - a + k * lam) * (np.polyval(G.num, s) / np.polyval(G.den, s) - 1))
            grid = np.logspace(-2, 4, 4001)
            best = grid[np.argmax([weighted(w) for w in grid])]
            found = minimize_scalar(lambda v: -weighted(np.exp(v)), bracket=(
                np.log(best) - 0.01, np.log(best), np.log(best) + 0.01), tol=1e-12)
            peaks.append(-found.fun)
        for trajectory in figures.values():
            assert trajectory.sensor_small_gain_index[i] == pytest.approx(max(peaks), rel=1e-7)
    assert figures["input"].summary().worst_sensor_small_gain_index == pytest.approx(
        figures["input"].sensor_small_gain_index.max(), rel=0)
    # coupled, against python-control's interconnection
    loop = coupled(sensors=(0.02, 0.05))
    theta = loop.theta0 + np.r_[3.0, 0.5, 1.0, 0.0, 0.1, 0.0, 0.2, 2.5, 1.0, 0.0, 0.0, 0.2]
    P, K = loop.frozen_pair(theta)
    gain = loop.frozen_gain(theta)

    def static(d):
        return control.ss(np.zeros((0, 0)), np.zeros((0, d.shape[1])), np.zeros((d.shape[0], 0)), d)

    plant = control.ss(loop.plant.effective_A, loop.plant.B * LAM, np.eye(2), np.zeros((2, 2)))
    actuators = control.append(control.ss(control.tf([1.0], [0.02, 1.0])), static(np.ones((1, 1))))
    sensors = control.append(control.ss(control.tf([1.0], [0.02, 1.0])),
                             control.ss(control.tf([1.0], [0.05, 1.0])))
    closed = control.feedback(sensors * plant * actuators, static(gain))
    np.testing.assert_allclose(np.sort_complex(closed_loop_stable(P, K).poles),
                               np.sort_complex(control.poles(closed)), rtol=1e-9, atol=1e-9)
    omega = np.logspace(-1, 3, 60)
    loop_input = static(gain) * sensors * plant * actuators
    for w, response in zip(omega, sensitivity_response(P, K, omega)):
        np.testing.assert_allclose(response, np.linalg.inv(np.eye(2) + loop_input(1j * w)),
                                   rtol=1e-9, atol=1e-12)
    # ρ_i is the actuators' alone (the loop's ρ without sensors); ρ, the certificate of
    # both, is the joint index, above each side's
    without = coupled()
    both = mimo_figures(loop, [0.0], theta)
    np.testing.assert_array_equal(both.actuator_small_gain_index,
                                  mimo_figures(without, [0.0], theta).small_gain_index)
    assert both.small_gain_index[0] > max(both.actuator_small_gain_index[0],
                                          both.sensor_small_gain_index[0])
    # no sensor dynamics: ρ_o is 0 (inf where the nominal loop is not stable, as ρ)
    unstable = np.zeros_like(theta)
    unstable[[0, 7]] = -5.0  # K̄ = −5 I: u = +5x
    plain = mimo_figures(without, [0.0, 1.0, 2.0], np.array([theta, unstable, 0.0 * theta]))
    np.testing.assert_array_equal(plain.sensor_small_gain_index, [0.0, np.inf, 0.0])
    assert plain.small_gain_index[1] == np.inf and plain.closed_loop_stable[2]  # K̄ = 0
    assert plain.singular_value_gain_reserve_db[2] == np.inf
    weight = loop.output_multiplicative_weight
    for w, response in zip((0.3, 30.0), weight.frequency_response([0.3, 30.0])):
        s = 1j * w
        np.testing.assert_allclose(response, np.diag([1 / (0.02 * s + 1) - 1, 1 / (0.05 * s + 1) - 1]),
                                   rtol=1e-12, atol=1e-15)


def test_the_workflow_lists_the_sensors_with_the_uncertainty():
    from raclab.workflow._multi_input import _uncertainty_row

    row = _uncertainty_row(coupled(sensors=(0.0, 0.01)))
    assert "sensor of x[1]: FirstOrderLag(tau=0.01)" in row.value and "x[0]" not in row.value
    assert "ρ is then the joint index of both sides" in row.detail
    assert "sensor" not in _uncertainty_row(coupled()).value


def test_a_multi_input_sensor_is_one_per_state_without_delay():
    with pytest.raises(InvalidValueError, match="^sensors: .*one entry per measured state"):
        dataclasses.replace(coupled(), sensors=(Sensor(),) * 3)
    with pytest.raises(InvalidTypeError, match=r"^sensors\[1\]"):
        dataclasses.replace(coupled(), sensors=(Sensor(), Actuator()))
    with pytest.raises(InvalidValueError, match=r"^sensors\[0\]: expected no transport delay"):
        dataclasses.replace(coupled(), sensors=Sensor(TransportDelay(0.01)))
    assert not coupled().has_sensor_dynamics and coupled(sensors=(0.0, 0.1)).has_sensor_dynamics


def test_the_frozen_trajectory_refuses_a_single_input_loop():
    from raclab import frozen_mimo_trajectory

    siso, _ = single_input_pair()
    result = simulate(siso, t_final=0.1, dt=1e-3)
    with pytest.raises(InvalidTypeError, match="loop"):
        frozen_mimo_trajectory(siso, result)


def test_the_rational_frozen_pair_refuses_a_transport_delay():
    """(The frozen figures take delays through raclab.mimo.delayed, test_mimo_delayed.py.)"""
    loop = coupled(delay=0.01)
    with pytest.raises(InvalidValueError, match=r"actuators\[0\]"):
        loop.frozen_pair(loop.theta0)
    with pytest.raises(InvalidValueError, match=r"actuators\[0\]"):  # and ρ's weight
        loop.multiplicative_weight


# -- scenario files ---------------------------------------------------------------------------
EXAMPLE = "examples/two_input_coupled.toml"


def test_a_scenario_file_with_a_several_column_b_is_a_multi_input_loop():
    from raclab.config import load_scenario
    from raclab.signals import Step as StepSignal

    scenario = load_scenario(EXAMPLE)
    loop = scenario.loop
    assert isinstance(loop, MultiInputLoop) and loop.inputs == 2 and loop.commands == 2
    assert loop.actuators[0].u_max == 4.0 and loop.actuators[1].rate_limit == 20.0
    assert isinstance(loop.references[1], StepSignal)
    np.testing.assert_array_equal(loop.plant.input_effectiveness, [0.7, 1.3])
    assert loop.theta0[:4] == (1.9565, 0.1087, 2.1739, -0.6522)  # column 0 of the w×m matrix
    result = scenario.simulate()
    same = simulate(loop, t_final=20.0, dt=1e-3, record_points=400)
    np.testing.assert_array_equal(result.theta_hat, same.theta_hat)
    assert result.status[0] == "ok"


def _mapping(**changes):
    from raclab._toml import read_toml

    mapping = read_toml(EXAMPLE, "scenario")
    for key, value in changes.items():
        section, _, field = key.partition("__")
        if field:
            mapping[section] = {**mapping[section], field: value}
        elif value is None:
            mapping.pop(section)
        else:
            mapping[section] = value
    return mapping


@pytest.mark.parametrize("changes, message", [
    (dict(noise=0.1), "noise: expected none in a multi-input scenario"),
    (dict(sensor=[{}, {}, {}]), "sensor: expected one entry per measured state (2)"),
    (dict(sensor=[{}, {"dynamics": [{"type": "delay", "seconds": 0.01}]}]),
     r"sensor\[1\]: expected no transport delay"),
    (dict(actuator=[{}, {}, {}]), "actuator: expected one entry per input (2)"),
    (dict(reference=[1.0]), "reference: expected one entry per command (2)"),
    (dict(theta0=[1.0, 2.0]), "theta0: expected a 4×2 matrix"),
    (dict(controller={"type": "output"}), "controller.type: expected one of 'state'"),
    (dict(law__error="output"), "law.error: expected 'lyapunov'"),
    (dict(plant__input_effectiveness=[1.0, 0.0]), "plant.input_effectiveness: expected 2 finite nonzero"),
    (dict(plant__command_input=[1.0, 0.0, 0.0]), "plant.command_input: expected a 2xn matrix"),
    (dict(actuator=[{"u_max": -1.0}, {}]), r"actuator\[0\].u_max: expected a number > 0"),
    (dict(law__gamma=[np.eye(4).tolist()] * 3), "law.gamma: expected one 4x4 Γ_j per column"),
    (dict(law__gamma=[np.eye(4).tolist(), np.eye(3).tolist()]),
     "law.gamma: expected matrices of one common shape"),
])
def test_a_bad_multi_input_scenario_names_the_key(changes, message):
    from raclab.config import parse_scenario

    with pytest.raises((InvalidValueError, InvalidTypeError), match=message.replace("(", r"\(").replace(")", r"\)")
                       if "\\" not in message else message):
        parse_scenario(_mapping(**changes), "two_input_coupled.toml")


def test_a_scenario_gives_each_measured_state_its_sensor():
    """[[sensor]] is one table per measured state, [sensor] one for them all."""
    from raclab.config import parse_scenario

    lag = {"dynamics": [{"type": "lag", "tau": 0.01}]}
    each = parse_scenario(_mapping(sensor=[lag, {}]), "two_input_coupled.toml").loop
    assert each.sensors == (Sensor(FirstOrderLag(0.01)), Sensor())
    every = parse_scenario(_mapping(sensor=lag), "two_input_coupled.toml").loop
    assert every.sensors == (Sensor(FirstOrderLag(0.01)),) * 2 and every.has_sensor_dynamics


def test_raclab_simulate_runs_a_multi_input_scenario(capsys):
    import json

    from raclab.cli import main

    assert main(["simulate", EXAMPLE, "--trajectory", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["summary"]["status"] == "ok"
    frozen = data["frozen_trajectory"]
    assert frozen["first_frozen_unstable_at_s"] is None and frozen["worst_disk_margin"] > 0.5
    assert main(["simulate", EXAMPLE, "--trajectory"]) == 0
    assert "worst_phase_reserve_channel" in capsys.readouterr().out
    assert main(["simulate", EXAMPLE, "--trajectory", "--at", "output", "--format", "json"]) == 0
    output = json.loads(capsys.readouterr().out)["frozen_trajectory"]
    assert output["at"] == "output" and output["worst_small_gain_index"] == frozen["worst_small_gain_index"]
    for bad, expected in ((["--at", "sensor", "--trajectory"], "'input' or 'output', received"),
                          (["--at", "output"], "'output' only with --trajectory")):
        assert main(["simulate", EXAMPLE, *bad]) == 2
        assert capsys.readouterr().err.startswith(f"raclab: error: --at: expected {expected}")


# -- figures, report, and what is single-input only ---------------------------------------------
def test_the_figures_of_a_multi_input_run():
    from raclab import frozen_mimo_trajectory, plotting
    from raclab.config import load_scenario

    scenario = load_scenario(EXAMPLE)
    result = scenario.simulate()
    figure = plotting.time_response(result, loop=scenario.loop)
    gids = {line.get_gid() for ax in figure.axes for line in ax.get_lines()}
    assert {"u[0]", "u[1]", "x[0]", "x_m[1]", "e[1]"} <= gids
    trajectory = frozen_mimo_trajectory(scenario.loop, result, every=10)
    figure = trajectory.plot()
    lines = {line.get_gid(): line for ax in figure.axes for line in ax.get_lines()}
    assert {"disk_margin", "singular_value_phase_margin_deg", "phase_reserve_deg[1]",
            "delay_margin_s[0]", "peak_sensitivity"} <= set(lines)
    np.testing.assert_array_equal(lines["disk_margin"].get_ydata(), trajectory.disk_margin)


def test_raclab_check_runs_the_workflow_on_a_multi_input_scenario(tmp_path, capsys):
    """The flowchart with the frozen MIMO figures: the family over Ω (the example's box,
    from design_projection_box) and the run meet the requirements; the section-7 bound and
    the certificates beyond frozen analysis are warnings (not computed), never passes; and
    --report writes the verdict with the multi-input sections."""
    import json

    from raclab.cli import main
    from raclab.config import load_scenario
    from raclab.workflow import check

    path = tmp_path / "check.html"
    assert main(["check", EXAMPLE, "--format", "json", "--report", str(path)]) == 0
    data = json.loads(capsys.readouterr().out)
    rows = {row["name"]: row for row in data["criteria"]}
    assert data["passed"] is True
    # the box design_projection_box found excludes K*_x[0,0] = 2.795: no section-7 constants
    assert "θ* lies outside the projection box" in rows["boundedness"]["detail"]
    assert rows["run: first frozen-unstable time (s)"]["passed"]
    assert rows["family: worst phase reserve (deg)"]["value"] >= 45.0
    assert rows["CQLF over the corners of Ω"]["value"] == "found"
    assert rows["slow variation: allowed rate"]["status"] == "warn"  # θ̂ moves faster
    assert "ω_cl/ω_cmd" in rows["bandwidth separation (largest gains)"]["value"]
    html = path.read_text()
    assert "Verdict" in html and "Residual set: not drawn" in html
    for fragment in ("fig-run-mimo-frozen", "fig-worst-singular-values", "fig-worst-loop-at-a-time",
                     "fig-worst-disk-margin", "actuator 2", "worst_disk_margin"):
        assert fragment in html, fragment  # the multi-input report's sections
    assert data["family"]["evaluated"] == 1296  # a grid of 6 on each of K_x's 4 entries
    # without a box there is no family to check, and the verdict says what to add
    scenario = load_scenario(EXAMPLE)
    loop = dataclasses.replace(scenario.loop, law=GradientLaw(5.0, "lyapunov"))
    verdict = check(dataclasses.replace(scenario, loop=loop))
    assert not verdict.passed
    assert not verdict["projected set Ω"].passed and "box projection" in verdict["projected set Ω"].hint
    assert not verdict["boundedness"].passed and verdict.ultimate_bound is None
    assert verdict.family is None
    # leakage alone: the section-7 constants, column by column, and V(t) against them
    loop = dataclasses.replace(scenario.loop, law=GradientLaw(5.0, "lyapunov", modifications=(
        SigmaModification(0.02),)))
    verdict = check(dataclasses.replace(scenario, loop=loop))
    bound = verdict.ultimate_bound
    assert bound.inputs == 2 and verdict["boundedness"].value == bound.error_radius
    assert "per input column" in verdict["boundedness"].detail
    envelope = verdict["run: V(t) / Lyapunov envelope (max)"]
    assert envelope.passed and envelope.value <= 1.0 + 1e-6


def test_the_small_gain_index_of_a_single_input_loop_is_the_single_input_one():
    """ρ = sup σ_max(T0·W) with W = G_a − 1 at the input: for one input, the SISO index
    sup |T0·Δm| of raclab.frozen (an independent route: transfer functions, not state
    space)."""
    from raclab.frozen import small_gain_indices
    from raclab.frozen_mimo import mimo_figures

    siso, mimo = single_input_pair()
    thetas = np.array([[2.0, 1.5, 4.0, 0.3, -0.2], [5.0, 3.0, 4.0, 0.0, 0.0]])
    figures = mimo_figures(mimo, [0.0, 1.0], thetas)
    np.testing.assert_allclose(figures.small_gain_index, small_gain_indices(siso, thetas), rtol=1e-8)


def test_the_small_gain_index_bounds_the_weighted_complementary_sensitivity():
    from raclab.frozen_mimo import mimo_figures
    from raclab.mimo import series
    from raclab.mimo._interconnect import complementary_sensitivity, loop_transfer

    loop = coupled(u_max=(np.inf, np.inf))
    theta = np.vstack([ideal_theta(loop), np.zeros((2, 2))]).T.ravel()  # Θ̂ = 0: ∂φ/∂x(0) = 0
    rho = mimo_figures(loop, [0.0], theta[None, :]).small_gain_index[0]
    t0 = complementary_sensitivity(loop_transfer(*loop.frozen_pair(theta, true=False), "input"))
    response = series(loop.multiplicative_weight, t0).frequency_response(np.logspace(-2, 4, 4000))
    grid = np.linalg.svd(response, compute_uv=False)[:, 0].max()
    assert grid <= rho * (1 + 1e-9) and grid >= rho * (1 - 1e-3)


def test_a_multi_input_sweep_has_the_mimo_columns_whatever_the_chunking(tmp_path):
    """A sweep of the multi-input example over Γ and a channel's lag: the frozen MIMO
    figures along each run under the shared names (the worst channel's reserves, Ms, ρ)
    and the simultaneous ones beside them; chunks of 1 or 4 give the same bits, and a row
    is the scenario run alone."""
    import pandas

    from raclab import frozen_mimo_trajectory
    from raclab.config import parse_scenario
    from raclab.sweep import parse_sweep, read_results, run_sweep, summarize
    from raclab._toml import read_toml

    spec = parse_sweep({"scenario": str(Path(EXAMPLE).resolve()),
                        "base": {"simulation": {"t_final": 2.0}},
                        "axes": {"law": {"gamma": {"values": [1.0, 20.0]}},
                                 "actuator.0.dynamics.0.tau": {"values": [0.02, 0.1]}},
                        "frozen": {"points": 20}})
    run_sweep(spec, tmp_path / "a", chunk_size=1)
    run_sweep(spec, tmp_path / "b", chunk_size=4)
    a, _ = read_results(tmp_path / "a")
    b, _ = read_results(tmp_path / "b")
    pandas.testing.assert_frame_equal(a, b, check_exact=True)
    for column in ("worst_disk_margin", "worst_phase_reserve_channel", "worst_small_gain_index",
                   "disk_margin_final", "peak_sensitivity_final", "frozen_stable_final"):
        assert column in a.columns, column
    row = a[(a["law.gamma"] == 20.0) & (a["actuator.0.dynamics.0.tau"] == 0.1)].iloc[0]
    mapping = read_toml(EXAMPLE, "scenario")
    mapping["simulation"] = {**mapping["simulation"], "t_final": 2.0}
    mapping["law"] = {**mapping["law"], "gamma": 20.0}
    mapping["actuator"] = [{**mapping["actuator"][0], "dynamics": [{"type": "lag", "tau": 0.1}]},
                           mapping["actuator"][1]]
    scenario = parse_scenario(mapping, "alone")
    result = simulate(scenario.loop, t_final=2.0, dt=1e-3, record_points=20)
    alone = frozen_mimo_trajectory(scenario.loop, result, refine=1).summary()  # the sweep's
    assert row["worst_disk_margin"] == alone.worst_disk_margin
    assert row["worst_phase_reserve_deg"] == alone.worst_phase_reserve_deg
    assert row["rms_error"] == result.metrics["rms_error"][0]
    worst = {case.metric for case in summarize(tmp_path / "a").worst}
    assert {"worst_disk_margin", "worst_singular_value_phase_margin_deg"} <= worst


def test_a_negative_effectiveness_of_known_sign_is_adapted_to():
    """Λ = diag(−0.8, 1.3): ε = (P B sgn Λ)ᵀe makes V = eᵀPe + Σ|λ_j|θ̃_jᵀΓ⁻¹θ̃_j decrease, so
    the tracking error falls; and the same physical loop spelt with B's first column
    flipped and Λ > 0 (B·Λ and P·B·sgn Λ unchanged) is the same run."""
    def loop(lam, sign):
        plant = MultiInputPlant(A, B * np.array([sign, 1.0]), lam, PHI, THETA_STAR)
        return dataclasses.replace(coupled(u_max=(np.inf, np.inf), d_in=(0.0, 0.0)), plant=plant,
                                   references=(Sinusoids((1.0,), (0.5,)), 1.0))  # its kernel
    negative = simulate(loop([-0.7, 1.3], 1.0), t_final=30.0, dt=1e-3)
    flipped = simulate(loop([0.7, 1.3], -1.0), t_final=30.0, dt=1e-3)
    error = negative.error_norm[0]
    quarter = error.size // 4
    assert negative.status[0] == "ok"
    assert np.sqrt(np.mean(error[-quarter:] ** 2)) < 0.6 * np.sqrt(np.mean(error[:quarter] ** 2))
    np.testing.assert_allclose(negative.x, flipped.x, rtol=1e-9, atol=1e-12)


def test_a_multi_input_family_and_box_design():
    """frozen_family of a multi-input loop: every grid point's figures are its frozen MIMO
    loop's (the worst channel's reserves, Ms, the multiloop disk margin, ρ), one figure at
    a time (the refinement's path) as in the whole set; design_projection_box finds a box
    whose family meets a disk-margin requirement, and a larger one fails it."""
    from raclab.config import load_scenario
    from raclab.design import design_projection_box, frozen_family
    from raclab.design.family import MimoFigureEvaluator
    from raclab.frozen_mimo import mimo_figures

    loop = load_scenario(EXAMPLE).loop
    theta = np.array(loop.theta0) + np.random.default_rng(0).normal(size=(12, 8)) * 0.8
    evaluator = MimoFigureEvaluator(loop)
    whole = evaluator.figures(theta)
    assert not whole["closed_loop_stable"].all()  # some members unstable: no reserve there
    for name in ("phase_reserve_deg", "gain_reserve_db", "delay_margin_s", "peak_sensitivity",
                 "disk_margin", "small_gain_index"):
        np.testing.assert_array_equal(evaluator.figures(theta, {name})[name], whole[name])
    figures = mimo_figures(loop, np.zeros(12), theta)
    np.testing.assert_array_equal(whole["disk_margin"], figures.reserve("disk_margin"))
    nominal, scales = np.array(loop.theta0), np.zeros(8)
    scales[[0, 5]] = 1.0  # K_x[0,0] and K_x[1,1]
    design = design_projection_box(loop, nominal, scales, disk_margin_min=0.9, grid=3,
                                   search_max=2.0, rtol=1e-2, refine=False)
    assert design.binding == "disk_margin" and 0 < design.scale < 2.0
    inside = frozen_family(loop, nominal - design.scale * scales, nominal + design.scale * scales,
                           grid=3, refine=False)
    outside = frozen_family(loop, nominal - 1.1 * design.scale * scales,
                            nominal + 1.1 * design.scale * scales, grid=3, refine=False)
    assert inside.worst["disk_margin"].value >= 0.9 > outside.worst["disk_margin"].value


# -- the section-7 ultimate bound, column by column --------------------------------------------
@pytest.mark.parametrize("convention, gamma", [
    ("gamma_scaled", GAMMA), ("leakage", 2.5),
    ("gamma_scaled", [np.diag(GAMMA), np.diag([1.0, 0.5, 2.0, 2.0, 3.0, 0.7])]),  # Γ_j per column
    ("leakage", [2.5 * np.eye(6), 0.8 * np.eye(6)])])
def test_the_error_model_of_a_multi_input_loop_is_its_law_column_by_column(convention, gamma):
    """The mapping onto the section-7 model is an identity of the law: for any e, ω, θ̂ the
    loop's rate −Γωε_j − (leakage) with ε = (P B sgnΛ)ᵀe equals the model's
    −Γ_s,jω(eᵀPB_s)_j − σ_s,jΓ_s,jθ̂_j (P from the model's Q), and Bd = B_s d_s with
    ‖d_s‖ <= d_max. Λ has a negative entry: the law's sign makes it the model's too."""
    from raclab.workflow import error_model, ideal_parameters

    lam = np.array([-0.7, 1.3])
    loop = dataclasses.replace(
        coupled(), plant=MultiInputPlant(A, B, lam, PHI, THETA_STAR),
        law=GradientLaw(gamma, "lyapunov", modifications=(
            SigmaModification(0.05, convention=convention), BoxProjection(-8.0, 8.0))),
        input_disturbances=(Sinusoids((0.3,), (2.0,)), 0.2))
    model = error_model(loop).model
    assert model is not None and model.inputs == 2
    np.testing.assert_array_equal(model.theta_star, ideal_parameters(loop).theta)
    w = loop.regressor_size
    gammas = loop.law.column_gammas(w, 2)
    sigma = loop.law.modification(SigmaModification).sigma
    P = solve_continuous_lyapunov(AM.T, -model.Q)
    np.testing.assert_allclose(P @ model.B_s, loop.lyapunov_pb() * np.abs(lam), rtol=1e-12)
    rng = np.random.default_rng(7)
    for _ in range(5):
        e, omega, theta = rng.normal(size=2), rng.normal(size=w), rng.normal(size=(2, w))
        eps = loop.lyapunov_pb().T @ e
        leak = gammas if convention == "gamma_scaled" else np.array([np.eye(w)] * 2)
        law_rate = [-gammas[j] @ omega * eps[j] - sigma * leak[j] @ theta[j] for j in range(2)]
        model_eps = e @ P @ model.B_s
        model_rate = [-model.gamma_s[j] @ omega * model_eps[j]
                      - model.sigma_s[j] * model.gamma_s[j] @ theta[j] for j in range(2)]
        np.testing.assert_allclose(model_rate, law_rate, rtol=1e-12, atol=1e-14)
        d = rng.uniform(-1.0, 1.0, size=2) * [0.3, 0.2]   # |d_j| within each signal's bound
        d_s = np.linalg.solve(np.diag(lam), d)
        np.testing.assert_allclose(model.B_s @ d_s, B @ d, rtol=1e-12)
        assert np.linalg.norm(d_s) <= model.d_max
    assert model.d_max == pytest.approx(np.hypot(0.3 / 0.7, 0.2 / 1.3), rel=1e-14)
    bound = model.ultimate_bound()
    assert bound.inputs == 2 and bound.c_theta == pytest.approx(
        min(model.sigma_s), rel=1e-14)                      # ε_θ = 1: c_θ = min σ_s,j
    # outside the model: another modification, θ* outside the box, a non-diagonal Γ's box
    for law, why in ((dataclasses.replace(loop.law, modifications=loop.law.modifications
                                          + (DeadZone(0.01),)), "DeadZone"),
                     (dataclasses.replace(loop.law, modifications=(
                         SigmaModification(0.05, convention=convention),
                         BoxProjection(-1.0, 1.0))), "outside the projection box")):
        fit = error_model(dataclasses.replace(loop, law=law))
        assert fit.model is None and why in fit.reason


def test_a_single_input_loop_has_the_single_input_ultimate_bound():
    """One input: the multi-input mapping gives the single-input error model's bound."""
    from raclab.workflow import error_model

    siso, mimo = single_input_pair()
    one, other = error_model(siso).model, error_model(mimo).model
    assert other.inputs == 1
    a, b = one.ultimate_bound(), other.ultimate_bound()
    for name in ("c_e", "c_theta", "c_0", "alpha", "error_radius", "parameter_error_radius",
                 "asymptotic_error_bound", "asymptotic_parameter_error_bound"):
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-12), name
    np.testing.assert_allclose(b.P, a.P, rtol=1e-12)


# -- the certificates beyond frozen analysis -------------------------------------------------
def test_the_closed_loop_matrices_of_a_multi_input_loop():
    """A(θ̄) = a − bK̄(θ̄)c of the frozen plant: at the matching gains of the nominal loop its
    eigenvalues are eig(A_m); with the actuators, the MIMO closed loop's poles; affine in θ̄;
    the companion form (one characteristic polynomial) is refused by name."""
    from raclab.certificates import AffineFamily, closed_loop_matrices
    from raclab.mimo import closed_loop_stable
    from raclab.workflow import ideal_parameters

    loop = coupled(box=(-8.0, 8.0))
    star = ideal_parameters(loop).theta  # K* and Θ* (φ's Jacobian at 0 is zero here)
    nominal = closed_loop_matrices(loop, star, true=False)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(nominal)),
                               np.sort_complex(np.linalg.eigvals(AM)), rtol=1e-10)
    theta = np.array(loop.theta0) + 0.3
    true = closed_loop_matrices(loop, theta)
    poles = closed_loop_stable(*loop.frozen_pair(theta)).poles
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(true)), np.sort_complex(poles),
                               rtol=1e-9)
    family = AffineFamily.from_loop(loop)
    np.testing.assert_allclose(family(theta), true, rtol=1e-12, atol=1e-12)
    assert set(family.active) == set(loop.frozen_parameters)
    with pytest.raises(InvalidValueError, match="^realization: expected 'states' for a multi-input"):
        closed_loop_matrices(loop, theta, realization="companion")
    # four moving gains: the default grid is family-sized (6⁴), not 41⁴
    from raclab.certificates import slow_variation_bound

    check = slow_variation_bound(loop, [1.0, -0.3, -8, -8, -8, -8, -0.2, 1.0, -8, -8, -8, -8],
                                 [2.0, 0.3, 8, 8, 8, 8, 0.3, 2.0, 8, 8, 8, 8])
    assert check.grid_points == 6 ** 4 and check.hurwitz and check.allowed_rate > 0


def test_a_single_input_loop_has_the_single_input_certificates():
    """One input: the multi-input closed-loop matrices have the single-input loop's
    eigenvalues at every corner, and the bandwidth separation's ω_cl — found on σ_max(T)
    by a grid and Brent's method — is the single-input one found from polynomial roots."""
    from raclab.certificates import bandwidth_separation, closed_loop_matrices

    siso, mimo = single_input_pair()
    rng = np.random.default_rng(5)
    thetas = np.array(siso.theta0) + rng.normal(scale=0.5, size=(6, siso.parameter_count))
    thetas[:, :2] += [6.0, 3.0]  # stabilising feedback gains
    for one, other in zip(closed_loop_matrices(siso, thetas, realization="states"),
                          closed_loop_matrices(mimo, thetas)):
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(other)),
                                   np.sort_complex(np.linalg.eigvals(one)), rtol=1e-9)
    a, b = (bandwidth_separation(loop, thetas[0], required_ratio=3.0) for loop in (siso, mimo))
    assert b.closed_loop_bandwidth_rad_s == pytest.approx(a.closed_loop_bandwidth_rad_s, rel=1e-9)
    assert b.dc_gain == pytest.approx(a.dc_gain, rel=1e-12)
    for name in ("command_bandwidth_rad_s", "unmodeled_bandwidth_rad_s", "closed_loop_stable",
                 "separated"):
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-12), name
    # with a delay on the actuator: T of the delayed loop (raclab.mimo.delayed) against the
    # single-input delayed loop's bandwidth, and the delay among the unmodeled dynamics
    delayed = Actuator(siso.actuator.dynamics + (TransportDelay(0.04),), u_max=siso.actuator.u_max)
    a, b = (bandwidth_separation(loop, thetas[0], required_ratio=3.0) for loop in (
        dataclasses.replace(siso, actuator=delayed), dataclasses.replace(mimo, actuators=delayed)))
    assert b.closed_loop_bandwidth_rad_s == pytest.approx(a.closed_loop_bandwidth_rad_s, rel=1e-9)
    assert b.unmodeled_bandwidth_rad_s == a.unmodeled_bandwidth_rad_s == pytest.approx(25.0)
    assert b.closed_loop_stable == a.closed_loop_stable


def test_the_certificate_of_delayed_actuators_with_sensors_is_their_joint_index():
    """ρ of a loop with an actuator delay and sensor dynamics is the delayed joint index of
    its nominal pair with W_i = G_a·e^{-sτ} − 1 and W_o, above each side's index; without
    the sensors it is the actuators' delayed index."""
    from raclab.frozen_mimo import mimo_figures
    from raclab.mimo import delayed_joint_small_gain_indices

    loop = coupled(delay=0.02, sensors=(0.01, 0.0))
    theta = np.array([loop.theta0 + np.r_[3.0, 0.5, 1.0, 0.0, 0.1, 0.0, 0.2, 2.5, 1.0, 0.0, 0.0, 0.2]])
    figures = mimo_figures(loop, [0.0], theta)
    want = delayed_joint_small_gain_indices(
        [loop.frozen_pair(theta[0], true=False)],
        [(loop.actuator_chains, loop.input_delays_s, loop.output_multiplicative_weight)])[0]
    assert figures.small_gain_index[0] == want
    assert want > max(figures.actuator_small_gain_index[0], figures.sensor_small_gain_index[0]) > 0
    plain = mimo_figures(coupled(delay=0.02), [0.0], theta)
    assert plain.small_gain_index[0] == plain.actuator_small_gain_index[0] > 0
