"""Output feedback for several inputs: a MultiInputLoop on an OutputObserver (Lavretsky &
Wise 2013, ch. 14). The engine against the matrix equations stepped by hand and against
the observer's closed-form error decay; the Lavretsky-Wise design against python-control's
Riccati solution and the design's asymptotic property; the frozen loop (a dynamic
controller K(s)) against the separation principle, python-control's interconnection,
the static form K̄ on the plant-and-observer, and the SISO engine channel by channel;
scenario files and the workflow."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import control
import numpy as np
import pytest
from scipy.linalg import expm, sqrtm

from raclab.errors import InvalidValueError
from raclab.laws import BoxProjection, GradientLaw, SigmaModification
from raclab.loops import (Actuator, FirstOrderLag, MultiInputLoop, MultiInputPlant,
                          MultiInputReferenceModel, OutputObserver, Regressor, Sensor,
                          TransportDelay, lavretsky_wise_observer)
from raclab.mimo import loop_at_a_time, multiloop_disk_margin, sensitivity_peaks
from raclab.signals import Sinusoids, Step
from raclab.simulate import simulate

pytestmark = pytest.mark.xdist_group("multi_input_observer")  # one worker: its kernels compiled once

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "two_output_observer.toml"
A = np.array([[0.5, 1.0, 0.0], [0.0, -2.0, 1.0], [0.5, 0.0, -3.0]])
B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
KX = np.array([[1.6722, 0.5382, 0.1451], [0.1451, 0.0985, 0.19]])  # m×n, u = −KX x̂
AM = A - B @ KX
BM = B.copy()
LAM = np.array([0.7, 1.3])
PHI = Regressor(("abs_state_times_state",))
THETA_STAR = np.array([[0.2, 0.0], [0.0, -0.1], [0.1, 0.3]])  # p×m, p = 3 terms
U_MAX = 0.8


def plant(lam=LAM, theta_star=THETA_STAR, regressor=PHI):
    return MultiInputPlant(A, B, lam, regressor, theta_star, C=C)


def theta0():
    return np.vstack([KX.T, np.eye(2), np.zeros((3, 2))])


def observed(nu=0.2, tau=0.02, sensor_tau=0.01, gamma=2.0, sigma=0.05, actuators=None,
             **changes):
    loop = MultiInputLoop(
        plant(), MultiInputReferenceModel(AM, BM),
        GradientLaw(gamma, "lyapunov", modifications=(SigmaModification(sigma),
                                                      BoxProjection(-6.0, 6.0))),
        regressor=PHI,
        actuators=actuators or (Actuator(FirstOrderLag(tau), u_max=U_MAX), Actuator()),
        sensors=(Sensor(), Sensor(FirstOrderLag(sensor_tau))),
        observer=lavretsky_wise_observer(plant(), nu=nu),
        references=(Sinusoids((1.0,), (0.7,), offset=0.3), Step(1.0, -0.5)),
        input_disturbances=(0.0, 0.1), theta0=theta0(), x0=(0.2, -0.1, 0.1))
    return dataclasses.replace(loop, **changes) if changes else loop


def hand_stepped(loop, t_final, dt, tau, sensor_tau):
    """The loop's equations in matrix form, forward Euler in the engine's order: the
    oracle. Output 2 is measured through z' = (y_2 − z)/τ_s; the observer, the controller
    and the law see ỹ = (y_1, z) and x̂, the plant's φ the true x."""
    m = 2
    gain, error_gain = loop.observer.gain, loop.observer.error_gain
    sigma = loop.law.modification(SigmaModification).sigma
    box = loop.law.modification(BoxProjection)
    gammas = loop.law.column_gammas(loop.regressor_size, m)
    x, xh, a, z = np.array(loop.x0), np.zeros(3), 0.0, 0.0
    theta = np.array(loop.theta0).reshape(m, -1).T
    xs, xhs, thetas, us = [], [], [], []
    for k in range(round(t_final / dt)):
        t = np.array([k * dt])
        r = np.array([s.sample(t)[0] for s in loop.references])
        d = np.array([s.sample(t)[0] for s in loop.input_disturbances])
        y = C @ x
        measured = np.array([y[0], z])
        e_y = measured - C @ xh
        eps = error_gain @ e_y
        omega = np.concatenate([-xh, r, -np.abs(xh) * xh])
        u = np.clip(theta.T @ omega, -np.array([U_MAX, np.inf]), np.array([U_MAX, np.inf]))
        xs.append(x.copy()), xhs.append(xh.copy()), thetas.append(theta.T.ravel().copy())
        us.append(u.copy())
        x_rate = A @ x + (B * LAM) @ (np.array([a, u[1]]) + THETA_STAR.T @ (np.abs(x) * x)) \
            + B @ d
        xh_rate = AM @ xh + BM @ r + gain @ e_y
        theta_rate = np.column_stack([-(gammas[j] @ omega) * eps[j] - sigma * theta[:, j]
                                      for j in range(m)])
        a_rate, z_rate = (u[0] - a) / tau, (y[1] - z) / sensor_tau
        x, xh, a, z = x + dt * x_rate, xh + dt * xh_rate, a + dt * a_rate, z + dt * z_rate
        theta = np.clip(theta + dt * theta_rate, box.lower, box.upper)
    return np.array(xs), np.array(xhs), np.array(thetas), np.array(us)


# -- the engine ---------------------------------------------------------------------------
def test_the_engine_steps_the_observer_equations():
    """An unstable 3-state plant measured by 2 outputs (one through a lag), a lag and a
    saturation on input 1, Λ and a matched φ(x), leakage and a box: the engine's run
    (x, the observer's x̂ as x_m, θ̂, u) is the matrix equations stepped by hand."""
    loop = observed()
    result = simulate(loop, t_final=3.0, dt=1e-3, record_points=3000)
    xs, xhs, thetas, us = hand_stepped(loop, 3.0, 1e-3, 0.02, 0.01)
    assert result.status[0] == "ok"
    for got, want in ((result.x[0], xs), (result.x_m[0], xhs), (result.theta_hat[0], thetas),
                      (result.control[0], us)):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    assert np.abs(us[:, 0]).max() == pytest.approx(U_MAX)  # the saturation binds
    # ‖e‖ is the output error the law sees, ‖ỹ − C x̂‖ (the lagged ỹ_2 starts at 0)
    assert result.error_norm[0, 0] == pytest.approx(np.hypot(xs[0, 0] - xhs[0, 0], -xhs[0, 2]))


def test_the_observer_error_decays_as_its_closed_form():
    """The ideal loop (Λ = I, no φ, gains frozen at the design): x − x̂ obeys
    e' = (A − LC)e exactly (separation), so e(t) = exp((A − LC)t)·e(0)."""
    exact = MultiInputPlant(A, B, C=C)
    observer = lavretsky_wise_observer(exact, nu=0.5)
    loop = MultiInputLoop(exact, MultiInputReferenceModel(AM, BM), GradientLaw(0.0, "lyapunov"),
                          observer=observer, references=(Step(0.5, 1.0), 0.3),
                          theta0=np.vstack([KX.T, np.eye(2)]), x0=(0.4, -0.3, 0.2))
    result = simulate(loop, t_final=2.0, dt=1e-4, method="rk4", record_points=21)
    e0 = np.array(loop.x0)
    for t, x, xh in zip(result.t, result.x[0], result.x_m[0]):
        np.testing.assert_allclose(x - xh, expm((A - observer.gain @ C) * t) @ e0, atol=1e-10)


# -- the Lavretsky-Wise design ----------------------------------------------------------------
@pytest.mark.parametrize("nu, eta", [(1.0, 0.0), (0.05, 0.0), (0.1, 0.5)])
def test_the_design_is_the_riccati_observer_of_the_paper(nu, eta):
    """L = P_v Cᵀ R_v⁻¹ with P_v python-control's (lqe) solution of the same Riccati
    equation (Q_v = Q_0 + (1 + 1/ν)BBᵀ, R_v = ν/(1 + ν)R_0, A + ηI); E = sgn(Λ)Wᵀ R_0^{-1/2}
    with Bᵀ Cᵀ R_0^{-1/2} W symmetric positive definite and W orthogonal."""
    q0, r0 = np.diag([1.0, 2.0, 0.5]), np.array([[2.0, 0.3], [0.3, 1.0]])
    lam = np.array([0.7, -1.3])
    signed = MultiInputPlant(A, B, lam, C=C)
    observer = lavretsky_wise_observer(signed, nu=nu, q0=q0, r0=r0, eta=eta)
    q_v, r_v = q0 + (1.0 + 1.0 / nu) * B @ B.T, nu / (1.0 + nu) * r0
    gain, p_v, _ = control.lqe(A + eta * np.eye(3), np.eye(3), C, q_v, r_v)
    np.testing.assert_allclose(observer.gain, gain, rtol=1e-8)
    assert np.max(np.linalg.eigvals(A - observer.gain @ C).real) < -eta
    half = np.real(np.linalg.inv(sqrtm(r0)))
    w = (np.sign(lam)[:, None] * observer.error_gain @ np.linalg.inv(half)).T
    np.testing.assert_allclose(w.T @ w, np.eye(2), atol=1e-12)
    product = B.T @ C.T @ half @ w
    np.testing.assert_allclose(product, product.T, atol=1e-12)
    assert np.min(np.linalg.eigvalsh(product)) > 0


def test_the_design_tends_to_the_state_feedback_law():
    """The paper's asymptotic property: P_v⁻¹B → Cᵀ R_0^{-1/2} W as ν → 0, so the output
    error E(ỹ − C x̂) stands in for Bᵀ P_v⁻¹ (x − x̂); the gap shrinks with ν."""
    exact = MultiInputPlant(A, B, C=C)
    gaps = []
    for nu in (1e-1, 1e-2, 1e-3, 1e-4):
        observer = lavretsky_wise_observer(exact, nu=nu)
        _, p_v, _ = control.lqe(A, np.eye(3), C, np.eye(3) + (1 + 1 / nu) * B @ B.T,
                                nu / (1 + nu) * np.eye(2))
        gaps.append(np.linalg.norm(np.linalg.solve(p_v, B) - C.T @ observer.error_gain.T))
    assert all(later < 0.5 * earlier for earlier, later in zip(gaps, gaps[1:]))
    assert gaps[-1] < 0.05


@pytest.mark.parametrize("change, message", [
    (dict(C=None), "plant.C: expected 2 measured outputs"),
    (dict(C=np.eye(3)), "plant.C: expected 2 measured outputs"),
    (dict(C=np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])), "plant: expected C·B nonsingular"),
    # y_2 = x_3 − 3x_2 puts the transmission zero at s = +1 (at −2 − c for y_2 = x_3 + c·x_2)
    (dict(C=np.array([[1.0, 0.0, 0.0], [0.0, -3.0, 1.0]])), "plant: expected no transmission "
     "zero in the closed right half-plane"),
])
def test_the_design_refuses_a_plant_outside_its_conditions(change, message):
    kwargs = dict(C=C) | change
    with pytest.raises(InvalidValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        lavretsky_wise_observer(MultiInputPlant(A, B, **kwargs), nu=0.1)
    with pytest.raises(InvalidValueError, match="nu: expected a finite number > 0"):
        lavretsky_wise_observer(plant(), nu=0.0)


def test_bad_observer_parts_name_the_field():
    with pytest.raises(InvalidValueError, match="observer: expected an OutputObserver"):
        MultiInputLoop(plant(), MultiInputReferenceModel(AM, BM), GradientLaw(1.0, "lyapunov"),
                       regressor=PHI)
    for gain, error_gain, field in ((np.zeros((3, 3)), np.zeros((2, 2)), "observer.gain"),
                                    (np.zeros((3, 2)), np.zeros((3, 2)), "observer.error_gain")):
        with pytest.raises(InvalidValueError, match=f"{field}: expected a"):
            observed(observer=OutputObserver(gain, error_gain))
    with pytest.raises(InvalidValueError, match="sensors: expected one entry per measured "
                       r"output \(2\)"):
        observed(sensors=(Sensor(),) * 3)


# -- the frozen loop ----------------------------------------------------------------------------
def ideal_loop(nu=0.2, actuators=None):
    exact = MultiInputPlant(A, B, C=C)
    return MultiInputLoop(exact, MultiInputReferenceModel(AM, BM), GradientLaw(1.0, "lyapunov"),
                          observer=lavretsky_wise_observer(exact, nu=nu),
                          theta0=np.vstack([KX.T, np.eye(2)]),
                          **({"actuators": actuators} if actuators else {}))


def closed_loop_poles(P, K):
    """The poles of u = −K y, y = P u by python-control's own interconnection."""
    plant = control.ss(P.a, P.b, P.c, P.d)
    controller = control.ss(K.a, K.b, K.c, K.d) if K.states else control.ss([], [], [], K.d)
    return np.sort_complex(control.poles(control.feedback(plant, controller)))


def test_the_frozen_loop_at_the_design_separates():
    """At the design gains with Λ = I the frozen loop's poles are those of A − BK̄ and of
    A − LC (the separation principle), and python-control's interconnection of the same
    (P, K(s)) has them too."""
    loop = ideal_loop()
    P, K = loop.frozen_pair(loop.theta0)
    assert (P.inputs, P.outputs, K.states) == (2, 2, 3)
    want = np.sort_complex(np.concatenate([np.linalg.eigvals(A - B @ KX),
                                           np.linalg.eigvals(A - loop.observer.gain @ C)]))
    np.testing.assert_allclose(closed_loop_poles(P, K), want, rtol=1e-9)
    # the static form K̄ on the plant followed by the observer closes the same loop
    static = loop.frozen_plant
    got = np.sort_complex(np.linalg.eigvals(static.a - static.b @ loop.frozen_gain(loop.theta0)
                                            @ static.c))
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_the_input_figures_of_the_dynamic_and_the_static_forms_agree():
    """Broken at the plant input, K(s)·P(s) = K̄·(observer·P)(s): the loop-at-a-time
    reserves, the multiloop disk margin and the σ peaks of the two forms agree, on the
    true loop (actuators, a sensor lag, Λ, φ) at an estimate off the design."""
    loop = observed()
    theta = np.array(loop.theta0) * 1.3 + 0.05
    dynamic = loop.frozen_pair(theta)
    static = (loop.frozen_plant, loop.frozen_gain(theta))
    first, second = loop_at_a_time(*dynamic), loop_at_a_time(*static)
    for name in ("phase_reserve_deg", "gain_reserve_db", "delay_margin_s"):
        np.testing.assert_allclose(first.figure(name), second.figure(name), rtol=1e-7)
    disk = [multiloop_disk_margin(*pair) for pair in (dynamic, static)]
    assert disk[0].closed_loop_stable and disk[1].closed_loop_stable
    assert disk[0].alpha_lower_bound == pytest.approx(disk[1].alpha_lower_bound, rel=1e-7)
    peaks = [sensitivity_peaks(*pair) for pair in (dynamic, static)]
    for name in ("input_sensitivity", "input_complementary_sensitivity"):
        assert getattr(peaks[0], name).value == pytest.approx(getattr(peaks[1], name).value,
                                                              rel=1e-7)


def siso_margins(transfer):
    from raclab.margins import loop_margins

    return loop_margins(transfer)


def test_a_decoupled_loop_has_the_siso_margins_of_each_channel():
    """Two independent channels (a 2-state plant each, one measured output each): the
    designed observer is block diagonal, and each channel's loop-at-a-time margins, at
    the input and at the output, are the SISO engine's of K_j(s)·P_j(s)."""
    from raclab.lti import TransferFunction

    a = np.zeros((4, 4))
    a[:2, :2], a[2:, 2:] = [[0.0, 1.0], [2.0, -1.0]], [[-1.0, 2.0], [0.0, -3.0]]
    b = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    c = np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.5]])
    kx = np.array([[6.0, 4.0, 0.0, 0.0], [0.0, 0.0, 1.0, 2.0]])
    decoupled = MultiInputPlant(a, b, C=c)
    loop = MultiInputLoop(decoupled, MultiInputReferenceModel(a - b @ kx, b),
                          GradientLaw(1.0, "lyapunov"),
                          actuators=(Actuator(FirstOrderLag(0.05)), Actuator(FirstOrderLag(0.1))),
                          observer=lavretsky_wise_observer(decoupled, nu=0.3),
                          theta0=np.vstack([kx.T, np.eye(2)]))
    gain = loop.observer.gain
    assert np.abs(gain[:2, 1]).max() < 1e-12 and np.abs(gain[2:, 0]).max() < 1e-12
    P, K = loop.frozen_pair(loop.theta0)
    for at in ("input", "output"):
        channels = loop_at_a_time(P, K, at=at)
        for j, rows in enumerate((slice(0, 2), slice(2, 4))):
            lag = (0.05, 0.1)[j]
            plant_j = control.ss(a[rows, rows], b[rows, j:j + 1], c[j:j + 1, rows], 0) \
                * control.tf([1.0], [lag, 1.0])
            ctrl_j = control.ss(a[rows, rows] - b[rows, j:j + 1] @ kx[j:j + 1, rows]
                                - gain[rows, j:j + 1] @ c[j:j + 1, rows], gain[rows, j:j + 1],
                                kx[j:j + 1, rows], 0)
            open_loop = control.ss2tf(ctrl_j * plant_j)
            want = siso_margins(TransferFunction(open_loop.num[0][0], open_loop.den[0][0]))
            got = channels[j]
            assert got.phase_reserve_deg == pytest.approx(want.phase_reserve_deg, abs=1e-7)
            assert got.gain_reserve_db == pytest.approx(want.gain_reserve_db, abs=1e-7)
            assert got.delay_margin_s == pytest.approx(want.delay_margin_s, rel=1e-7)


def test_an_actuator_delay_is_analysed_at_the_input_and_refused_at_the_output():
    """With a delay on input 1 the frozen trajectory runs (the static form, K̄ on the
    plant and the observer, at the plant input); its delay margin at the design is the
    undelayed one less the delay; at the output the delayed analysis, which takes a
    static gain, is refused by name."""
    from raclab.frozen_mimo import mimo_figures

    delayed = ideal_loop(actuators=(Actuator((FirstOrderLag(0.02), TransportDelay(0.01))),
                                    Actuator(FirstOrderLag(0.02))))
    plain = ideal_loop(actuators=(Actuator(FirstOrderLag(0.02)), Actuator(FirstOrderLag(0.02))))
    theta = np.array([plain.theta0])
    with_delay = mimo_figures(delayed, [0.0], theta)
    without = mimo_figures(plain, [0.0], theta)
    assert with_delay.closed_loop_stable[0]
    assert with_delay.delay_margin_s[0, 0] == pytest.approx(without.delay_margin_s[0, 0] - 0.01,
                                                            rel=1e-6)
    with pytest.raises(InvalidValueError, match='at: expected "input" for a loop with input '
                       "delays and an observer"):
        mimo_figures(delayed, [0.0], theta, at="output")


def test_the_sensor_index_is_at_the_measured_outputs():
    """ρ_o = sup σ_max(T_o0·W_o) with W_o = diag(G_s,k − 1) over the p outputs: for a lag
    on output 2 alone it is sup |G_s − 1|·‖T_o0[:, 1]‖ (T_o0's second column) by a dense
    grid (a lower bound that the refined value meets to 1e-4)."""
    from raclab.frozen_mimo import mimo_figures

    loop = observed(sensor_tau=0.05)
    theta = np.array([loop.theta0])
    found = mimo_figures(loop, [0.0], theta).sensor_small_gain_index[0]
    P0, K = loop.frozen_pair(loop.theta0, true=False)
    omega = np.geomspace(1e-2, 1e4, 20001)
    p_jw, k_jw = P0.frequency_response(omega), K.frequency_response(omega)
    loop_o = p_jw @ k_jw
    t_o = loop_o @ np.linalg.inv(np.eye(2) + loop_o)
    weight = 1.0 / (1j * omega * 0.05 + 1.0) - 1.0
    dense = np.max(np.abs(weight) * np.linalg.norm(t_o[:, :, 1], axis=1))
    assert dense <= found * (1 + 1e-9)
    assert found == pytest.approx(dense, rel=1e-4)


# -- files and the workflow ---------------------------------------------------------------------
def test_the_example_scenario_runs_on_its_observer():
    from raclab.config import load_scenario

    scenario = load_scenario(EXAMPLE)
    loop = scenario.loop
    assert loop.has_observer and loop.outputs == 2
    want = lavretsky_wise_observer(loop.plant, nu=0.01)
    np.testing.assert_array_equal(loop.observer.gain, want.gain)
    assert loop.sensors[1].dynamics == (FirstOrderLag(0.01),)


def _mapping(**changes):
    import tomllib

    mapping = tomllib.loads(EXAMPLE.read_text())
    for key, value in changes.items():
        table, _, name = key.rpartition(".")
        target = mapping[table] if table else mapping
        if value is None:
            del target[name]
        else:
            target[name] = value
    return mapping


@pytest.mark.parametrize("changes, message", [
    ({"controller.type": "state", "controller.nu": None},
     'controller.type: expected "observer" (plant.C: the plant measures 2 outputs'),
    ({"controller.L": [[1.0, 0.0]] * 3}, "controller.nu: expected none beside L and E"),
    ({"controller.nu": None, "controller.L": [[1.0, 0.0]] * 2, "controller.E": [[1.0, 0.0]] * 2},
     "controller.L: expected a 3×2 matrix"),
    ({"controller.nu": None, "controller.L": [[1.0, 0.0]] * 3},
     "controller.E: missing required key"),
    ({"controller.nu": -1.0}, "controller.nu: expected a finite number > 0"),
    ({"plant.C": [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}, "plant: expected C·B nonsingular"),
    ({"sensor": [{"dynamics": []}] * 3}, r"sensor: expected one entry per measured output \(2\)"),
])
def test_a_bad_observer_scenario_names_the_key(changes, message):
    from raclab.config import parse_scenario

    with pytest.raises(InvalidValueError, match=message.replace("(", r"\(").replace(")", r"\)")
                       if "\\(" not in message else message):
        parse_scenario(_mapping(**changes))


def test_an_observer_key_in_a_state_feedback_scenario_is_refused():
    from raclab.config import parse_scenario

    mapping = _mapping(**{"controller.type": "state"})
    del mapping["plant"]["C"]
    mapping.pop("sensor")
    with pytest.raises(InvalidValueError, match='controller.nu: expected none for type = "state"'):
        parse_scenario(mapping)


def test_raclab_check_runs_on_the_observer_scenario(capsys, tmp_path):
    """The workflow's rows of an observer-based loop (the example, run for 4 s): the
    sensors of the outputs, the section-7 bound declined (its error model is of state
    feedback), the frozen MIMO rows along the run."""
    import json

    from raclab.cli import main

    short = tmp_path / "short.toml"
    short.write_text(EXAMPLE.read_text().replace("t_final = 20.0", "t_final = 4.0")
                     .replace("record_points = 400", "record_points = 80"))
    code = main(["check", "--format", "json", str(short)])
    rows = {row["name"]: row for row in json.loads(capsys.readouterr().out)["criteria"]}
    assert code in (0, 1)
    assert "sensor of y[1]: FirstOrderLag(tau=0.01)" in rows["uncertainty listed"]["value"]
    assert "output feedback is outside the section-7 error model" in str(rows["boundedness"])
    assert rows["run: first frozen-unstable time (s)"]["passed"]
    assert rows["run: worst frozen disk margin alpha"]["value"] > 0


def test_the_observer_recovers_the_state_feedback_margins_as_nu_tends_to_zero():
    """Loop-transfer recovery, the reason for the design: broken at the plant input, the
    observer-based loop's multiloop disk margin and worst phase reserve approach those of
    state feedback with the same gains and actuators as ν → 0 (Lavretsky & Wise 2013,
    sec. 14.4), the gap shrinking at every step."""
    from raclab.frozen_mimo import mimo_figures

    actuators = (Actuator(FirstOrderLag(0.02)), Actuator(FirstOrderLag(0.02)))
    state = MultiInputLoop(MultiInputPlant(A, B), MultiInputReferenceModel(AM, BM),
                           GradientLaw(1.0, "lyapunov"), actuators=actuators,
                           theta0=np.vstack([KX.T, np.eye(2)]))
    theta = np.array([state.theta0])
    target = mimo_figures(state, [0.0], theta)
    gaps = []
    for nu in (1.0, 1e-1, 1e-2, 1e-3):
        figures = mimo_figures(ideal_loop(nu, actuators), [0.0], theta)
        gaps.append((abs(figures.disk_margin[0] - target.disk_margin[0]),
                     abs(np.min(figures.phase_reserve_deg) - np.min(target.phase_reserve_deg))))
    for earlier, later in zip(gaps, gaps[1:]):
        assert later[0] < earlier[0] and later[1] < earlier[1]
    assert gaps[-1][0] < 0.02 * target.disk_margin[0]


def test_a_sweep_over_the_observer_design_is_the_scenarios_run_alone(tmp_path):
    """A sweep of the observer example over ν (its observer's design): chunks of 1 or 2
    give the same bits, and a row is its scenario run alone (the frozen MIMO figures of
    the observer-based loop along the run)."""
    import pandas

    from raclab import frozen_mimo_trajectory
    from raclab._toml import read_toml
    from raclab.config import parse_scenario
    from raclab.sweep import parse_sweep, read_results, run_sweep

    spec = parse_sweep({"scenario": str(EXAMPLE), "base": {"simulation": {"t_final": 2.0},
                                                           "law": {"gamma": 10.0}},
                        "axes": {"controller": {"nu": {"values": [0.01, 0.1, 1.0]}}},
                        "frozen": {"points": 20}})
    run_sweep(spec, tmp_path / "a", chunk_size=1)
    run_sweep(spec, tmp_path / "b", chunk_size=2)
    a, _ = read_results(tmp_path / "a")
    b, _ = read_results(tmp_path / "b")
    pandas.testing.assert_frame_equal(a, b, check_exact=True)
    row = a[a["controller.nu"] == 1.0].iloc[0]
    mapping = read_toml(EXAMPLE, "scenario")
    mapping["simulation"] = {**mapping["simulation"], "t_final": 2.0}
    mapping["controller"] = {**mapping["controller"], "nu": 1.0}
    mapping["law"] = {**mapping["law"], "gamma": 10.0}
    loop = parse_scenario(mapping, "alone").loop
    result = simulate(loop, t_final=2.0, dt=1e-3, record_points=20)
    alone = frozen_mimo_trajectory(loop, result, refine=1).summary()
    assert row["worst_disk_margin"] == alone.worst_disk_margin
    assert row["rms_error"] == result.metrics["rms_error"][0]
    # the slower observer (ν = 1) keeps less reserve than ν = 0.01, as the design says
    fast = a[a["controller.nu"] == 0.01].iloc[0]
    assert fast["worst_disk_margin"] > row["worst_disk_margin"]


def test_the_run_figure_and_the_report_name_the_observer():
    """The time response draws x_m as x̂ and the law's error ‖ỹ − C x̂‖ (the recorded
    error_norm, not x − x̂); the report's parameters table lists C, the observer's L and E
    and the sensors of the outputs."""
    import matplotlib

    matplotlib.use("Agg")
    from raclab import plotting
    from raclab.report._sections import loop_rows

    loop = observed()
    result = simulate(loop, t_final=0.5, dt=1e-3, record_points=50)
    figure = plotting.time_response(result, loop=loop)
    lines = {line.get_gid(): line for ax in figure.axes for line in ax.get_lines()}
    assert lines["x_m[0]"].get_label() == "x̂[1]"
    np.testing.assert_array_equal(lines["e_norm"].get_ydata(), result.error_norm[0])
    assert "e[0]" not in lines
    rows = {row["part"]: row["value"] for row in loop_rows(loop)}
    assert rows["controller"].startswith("output feedback on an observer, 2 inputs")
    assert rows["plant C (measured outputs)"] == str(C.tolist())
    assert rows["observer L, E"].startswith(str(loop.observer.gain.tolist()))
    assert rows["sensor of y[1]"] == "FirstOrderLag(tau=0.01)"


def test_the_certificate_covers_the_actuators_and_the_sensors_at_once():
    """With an actuator lag and a sensor lag, ρ along a frozen trajectory is the joint
    index of the nominal pair (P0 to ỹ, K(s)) with W_i and W_o, above each side's alone."""
    from raclab.frozen_mimo import mimo_figures
    from raclab.mimo import joint_small_gain_index

    loop = observed(sensor_tau=0.05)
    theta = np.array([loop.theta0, np.array(loop.theta0) * 1.2])
    figures = mimo_figures(loop, [0.0, 1.0], theta)
    for i, row in enumerate(theta):
        want = joint_small_gain_index(*loop.frozen_pair(row, true=False), loop.multiplicative_weight,
                                      loop.output_multiplicative_weight)
        assert figures.small_gain_index[i] == want.value
        assert want.value > max(figures.actuator_small_gain_index[i],
                                figures.sensor_small_gain_index[i])
    summary = figures.summary()
    assert summary.worst_small_gain_index == figures.small_gain_index.max()
    assert summary.worst_actuator_small_gain_index == figures.actuator_small_gain_index.max()
