"""Sampled-data controllers with a zero-order hold: AdaptiveLoop.sample_period_s.

The controller samples at t_k = k·T_s, forms u_k and one Euler step of its law, and holds
both; the plant goes on at dt. Checked here: T_s = dt is the continuous Euler run bit for
bit, u and θ̂ are piecewise constant, the discrete law is θ̂_{k+1} = θ̂_k + T_s·θ̂'(t_k), the
exact ZOH recursion of a first-order plant, divergence of a loop whose discrete pole leaves
the unit circle, argument and TOML checking, and the half-sample delay of the frozen loop.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from raclab import loop_margins
from raclab.config import parse_scenario
from raclab.errors import InvalidTypeError, InvalidValueError
from raclab.frozen import small_gain_indices
from raclab.laws import (BoxProjection, EModification, GradientLaw, NormBallProjection,
                         Normalization, RateLimit, SigmaModification)
from raclab.loops import (Actuator, AdaptiveLoop, FirstOrderLag, OutputFeedback, Plant,
                          ReferenceModel, Sensor, StateFeedback, TransportDelay)
from raclab.signals import BandLimitedNoise, Sinusoids, SquareWave
from raclab.simulate import METRICS, simulate
from support import BENCH_ACTUATOR, BENCH_DISTURBANCE, BENCH_REFERENCE, assert_names


def benchmark_loop(**changes) -> AdaptiveLoop:
    """The spec section 9 benchmark (σ = 0.15, projection onto [0, 10], saturation 30)."""
    loop = AdaptiveLoop(
        plant=Plant([[-1.0]], [1.0]), reference_model=ReferenceModel([[-2.0]], [2.0]),
        controller=StateFeedback(),
        law=GradientLaw(8.0, "output",
                        modifications=(SigmaModification(0.15), BoxProjection(0.0, 10.0))),
        actuator=Actuator(BENCH_ACTUATOR, u_max=30.0),
        reference=BENCH_REFERENCE, input_disturbance=BENCH_DISTURBANCE)
    return dataclasses.replace(loop, **changes)


def output_loop(**changes) -> AdaptiveLoop:
    """Output feedback through every other path of the engine: sensor lag, actuator delay,
    saturation and rate limit, noise, output disturbance, e-modification, normalization,
    norm-ball projection and a parameter rate limit."""
    loop = AdaptiveLoop(
        plant=Plant([[-1.0]], [2.0]), reference_model=ReferenceModel([[-3.0]], [3.0]),
        controller=OutputFeedback(),
        law=GradientLaw(4.0, modifications=(EModification(0.1), Normalization(1.0),
                                            NormBallProjection(5.0), RateLimit(20.0))),
        actuator=Actuator((FirstOrderLag(0.02), TransportDelay(0.005)), u_max=3.0,
                          rate_limit=40.0),
        sensor=Sensor((FirstOrderLag(0.01),)),
        reference=SquareWave(1.0, 2.0, offset=0.5), noise=BandLimitedNoise(0.01, 100.0, seed=3),
        output_disturbance=Sinusoids((0.05,), (7.0,)), theta0=(1.0, -0.5))
    return dataclasses.replace(loop, **changes)


def first_order(a, b, k, kr, *, reference=1.0, x0=0.0, **changes) -> AdaptiveLoop:
    """x' = −a x + b u with the fixed gains u = −k x + k_r r (Γ = 0)."""
    return AdaptiveLoop(Plant([[-a]], [b]), ReferenceModel([[-2.0]], [2.0]), StateFeedback(),
                        GradientLaw(0.0), reference=reference, theta0=(k, kr), x0=(x0,),
                        **changes)


def every_step(loop, t_final, dt, method="euler", **kwargs):
    """A run that records every step."""
    return simulate(loop, t_final=t_final, dt=dt, method=method,
                    record_points=int(round(t_final / dt)), **kwargs)


def assert_same_run(a, b, i=0, j=0):
    """Two runs identical to the bit: traces, metrics, final and largest θ̂, status."""
    for name in ("error_norm", "control", "theta_hat", "x", "x_m", "theta_final",
                 "theta_max_abs", "diverged_at_s"):
        np.testing.assert_array_equal(getattr(a, name)[i], getattr(b, name)[j], name)
    for metric in METRICS:
        assert a.metrics[metric][i] == b.metrics[metric][j], metric
    assert a.status[i] == b.status[j]


# -- T_s = dt is the continuous controller ---------------------------------------------------
@pytest.mark.parametrize("make", [benchmark_loop, output_loop], ids=["state", "output"])
def test_sample_period_of_one_step_is_the_continuous_euler_run(make):
    """T_s = dt with Euler reproduces the continuous run bit for bit (traces and metrics).

    The continuous Euler step already forms u and θ̂' from the states at its start and moves
    θ̂ by dt·θ̂' at its end: the discrete law over one step, in the same IEEE operations.
    """
    dt = 5e-4
    continuous = every_step(make(), 3.0, dt)
    sampled = every_step(make(sample_period_s=dt), 3.0, dt)
    assert_same_run(continuous, sampled)
    assert continuous.status[0] == "ok" and np.ptp(continuous.theta_hat[0, :, 0]) > 0.1


def test_a_batch_mixes_sampling_periods_and_equals_its_singles():
    """One batch holds continuous and sampled members; each equals its own run (Euler, RK4)."""
    loops = [benchmark_loop(), benchmark_loop(sample_period_s=0.01),
             benchmark_loop(sample_period_s=0.02, law=GradientLaw(20.0))]
    for method in ("euler", "rk4"):
        batch = every_step(loops, 2.0, 1e-3, method)
        for i, loop in enumerate(loops):
            assert_same_run(batch, every_step(loop, 2.0, 1e-3, method), i, 0)
    assert batch.metrics["rms_error"][0] != batch.metrics["rms_error"][1]


# -- the zero-order hold ------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_control_and_estimates_are_held_over_each_sample_interval(method):
    """u and θ̂ are constant on every [t_k, t_{k+1}) (N = 20 steps) and change between them;
    the plant state and the tracking error move at every step."""
    dt, N = 5e-4, 20
    result = every_step(benchmark_loop(sample_period_s=N * dt), 4.0, dt, method)
    u = result.control[0].reshape(-1, N)
    theta = result.theta_hat[0].reshape(-1, N, 2)
    np.testing.assert_array_equal(u, u[:, :1] * np.ones((1, N)))
    np.testing.assert_array_equal(theta, theta[:, :1] * np.ones((1, N, 1)))
    assert np.count_nonzero(np.diff(u[:, 0])) > 0.9 * u.shape[0]
    assert np.count_nonzero(np.diff(theta[:, 0, 1])) > 0.9 * u.shape[0]  # k_r (k starts at 0)
    x = result.x[0, :, 0].reshape(-1, N)
    assert np.all(np.ptp(x[1:], axis=1) > 0)
    assert np.all(np.ptp(result.error_norm[0].reshape(-1, N)[1:], axis=1) > 0)


def test_discrete_law_is_one_euler_step_over_the_sample_period():
    """θ̂_{k+1} = θ̂_k + T_s·(−γ ω_k e_k) with ω_k = [−x_k, r(t_k)], e_k = x_k − x_m(t_k).

    The plain gradient law (no modification) read off the trace at the sample instants; the
    kernel forms the same products (plus additions of exact zeros from Γ = γI), so 1e-13
    relative only admits the order of two roundings.
    """
    dt, N, gamma = 1e-3, 50, 5.0
    loop = benchmark_loop(law=GradientLaw(gamma), sample_period_s=N * dt)
    result = every_step(loop, 3.0, dt)
    rows = np.arange(0, result.t.size, N)
    x, xm, theta = result.x[0, rows, 0], result.x_m[0, rows, 0], result.theta_hat[0, rows]
    r = BENCH_REFERENCE.sample(rows * dt)
    e = x - xm
    omega = np.column_stack([-x, r])
    expected = theta[:-1] + N * dt * (-(gamma * omega[:-1]) * e[:-1, None])
    np.testing.assert_allclose(theta[1:], expected, rtol=1e-13, atol=1e-15)


def test_rate_limit_acts_per_sample():
    """With ZOH the rate limit ρ allows a jump of ρ·T_s per sample: u_k = min((k+1)ρT_s, 2).

    The sums of ρT_s round at most 20·ulp(2) apart from the products: 1e-13 absolute.
    """
    dt, N, rho = 1e-3, 100, 1.0
    loop = first_order(1.0, 1.0, 0.0, 2.0, actuator=Actuator(rate_limit=rho),
                       sample_period_s=N * dt)
    result = every_step(loop, 3.0, dt)
    k = np.arange(result.t.size) // N
    np.testing.assert_allclose(result.control[0], np.minimum((k + 1) * rho * N * dt, 2.0),
                               atol=1e-13, rtol=0)


def test_first_order_plant_follows_the_exact_zoh_recursion():
    """x' = −a x + b u under ZOH: x(t_k + τ) = e^{−aτ}x_k + (1 − e^{−aτ})(b/a)u_k exactly,
    with u_k = −k x_k + k_r r(t_k), at every step of the interval.

    RK4 at dt = 1e-3 on a mode of 2 rad/s (u held, so the stages integrate an LTI system
    with a constant input): global error ~(a·dt)⁴ ≈ 1e-11; tolerance 1e-9.
    """
    a, b, k, kr, dt, N = 2.0, 3.0, 1.5, 2.0, 1e-3, 100
    T = N * dt
    reference = Sinusoids((1.0,), (1.3,), offset=0.5)
    result = every_step(first_order(a, b, k, kr, reference=reference, x0=0.7,
                                    sample_period_s=T), 4.0, dt, "rk4")
    x = result.x[0, :, 0]
    tau = np.arange(N + 1) * dt
    x_k = 0.7
    predicted = []
    for j in range(0, x.size, N):
        u_k = -k * x_k + kr * reference.sample(np.array([j * dt]))[0]
        path = np.exp(-a * tau) * x_k + (1.0 - np.exp(-a * tau)) * (b / a) * u_k
        predicted.append(path[:-1])
        x_k = path[-1]
    np.testing.assert_allclose(x, np.concatenate(predicted)[:x.size], atol=1e-9, rtol=0)
    # the recursion itself: x_{k+1} = e^{−aT}x_k + (1 − e^{−aT})(b/a)u_k
    xs = x[::N]
    us = result.control[0, ::N]
    np.testing.assert_allclose(xs[1:], np.exp(-a * T) * xs[:-1]
                               + (1.0 - np.exp(-a * T)) * (b / a) * us[:-1], atol=1e-9, rtol=0)


def test_a_long_sample_period_destabilizes_a_stable_loop():
    """x' = −x + u, u = −5x: the continuous pole −6 is stable; under ZOH the discrete pole is
    p(T) = 6e^{−T} − 5, |p| < 1 only for T < ln 1.5 = 0.405 s. T = 0.3 s (p = −0.555)
    stays ok; T = 0.5 s (p = −1.361) diverges — a status and a time, not an exception.

    Between samples x(t_k + τ) = (6e^{−τ} − 5)x_k, so with x_k = p^k the state first passes
    the bound 1e6 at t* = kT + ln(6/(5 − 1e6/|p|^k)) in the first interval k with
    |p|^{k+1} > 1e6. The run stops at the end of the step that crosses: within one dt.
    """
    dt, bound = 1e-3, 1e6
    loops = [first_order(1.0, 1.0, 5.0, 0.0, reference=0.0, x0=1.0, sample_period_s=T)
             for T in (None, 0.3, 0.5)]
    result = simulate(loops, t_final=30.0, dt=dt, method="rk4", divergence_bound=bound)
    assert result.status.tolist() == ["ok", "ok", "diverged"]
    assert np.all(np.abs(result.x[:2, -1, 0]) < 1e-12)
    p = 6.0 * math.exp(-0.5) - 5.0
    k = math.floor(math.log(bound) / math.log(abs(p)))  # |p|^k <= bound < |p|^{k+1}
    t_star = k * 0.5 + math.log(6.0 / (5.0 - bound / abs(p) ** k))
    assert t_star - 1e-9 <= result.diverged_at_s[2] <= t_star + dt * (1.0 + 1e-9)
    assert all(np.isfinite(result.metrics[m][2]) for m in METRICS)


# -- argument checking -----------------------------------------------------------------------------
@pytest.mark.parametrize("value, error", [
    (0.0, InvalidValueError), (-0.01, InvalidValueError), (math.nan, InvalidValueError),
    (math.inf, InvalidValueError), ("0.01", InvalidTypeError), (True, InvalidTypeError),
])
def test_bad_sample_periods_name_the_field(value, error):
    """sample_period_s must be None or a finite number > 0; the error names the field."""
    with pytest.raises(error) as excinfo:
        benchmark_loop(sample_period_s=value)
    assert_names(excinfo, "sample_period_s")


def test_sample_period_must_be_a_whole_number_of_steps():
    """T_s not a multiple of dt raises naming sample_period_s and the nearest valid periods;
    a multiple up to rounding (0.1 = 100.00000000000001 steps of 1e-3) is accepted."""
    with pytest.raises(InvalidValueError) as excinfo:
        simulate(benchmark_loop(sample_period_s=0.0105), t_final=1.0, dt=1e-3)
    assert_names(excinfo, "sample_period_s")
    assert "integer multiple of dt = 0.001 s (nearest: 0.01 s or 0.011 s)" in str(excinfo.value)
    with pytest.raises(InvalidValueError) as excinfo:
        simulate(benchmark_loop(sample_period_s=4e-4), t_final=1.0, dt=1e-3)
    assert "(nearest: 0.001 s)" in str(excinfo.value)
    with pytest.raises(InvalidValueError) as excinfo:
        simulate([benchmark_loop(), benchmark_loop(sample_period_s=0.0015)], t_final=1.0, dt=1e-3)
    assert_names(excinfo, "loops[1].sample_period_s")
    assert simulate(benchmark_loop(sample_period_s=0.1), t_final=1.0, dt=1e-3).status[0] == "ok"


# -- the TOML key ----------------------------------------------------------------------------------
def scenario_mapping(**controller) -> dict:
    return {
        "simulation": {"t_final": 2.0, "dt": 1e-3},
        "plant": {"A": [[-1.0]], "B": [2.0]},
        "reference_model": {"A": [[-3.0]], "B": [3.0]},
        "controller": {"type": "output", **controller},
        "law": {"gamma": 1.0},
        "reference": 1.0,
        "theta0": [1.0, -0.5],
    }


def test_toml_key_sets_the_sample_period():
    """[controller] sample_period_s reaches the loop; the run is the Python loop's, exactly."""
    scenario = parse_scenario(scenario_mapping(sample_period_s=0.02))
    assert scenario.loop.sample_period_s == 0.02
    assert parse_scenario(scenario_mapping()).loop.sample_period_s is None
    python_loop = AdaptiveLoop(Plant([[-1.0]], [2.0]), ReferenceModel([[-3.0]], [3.0]),
                               OutputFeedback(), GradientLaw(1.0), reference=1.0,
                               theta0=(1.0, -0.5), sample_period_s=0.02)
    assert_same_run(scenario.simulate(), simulate(python_loop, t_final=2.0, dt=1e-3))
    state = parse_scenario(dict(scenario_mapping(), controller={"type": "state",
                                                                "sample_period_s": 1}))
    assert state.loop.sample_period_s == 1.0


@pytest.mark.parametrize("value, error, fragment", [
    (0.0, InvalidValueError, "expected a sampling period > 0 s"),
    (math.inf, InvalidValueError, "expected a finite number"),
    ("20 ms", InvalidTypeError, "expected a finite number"),
    (0.0025, InvalidValueError, "an integer multiple of dt = 0.001 s (nearest: 0.002 s or 0.003 s)"),
    (5.0, InvalidValueError, "expected at most the run's length (t_final = 2 s)"),
])
def test_bad_toml_sample_period_names_the_key(value, error, fragment):
    """A bad [controller] sample_period_s is refused at load time with its dotted path."""
    with pytest.raises(error) as excinfo:
        parse_scenario(scenario_mapping(sample_period_s=value))
    message = str(excinfo.value)
    assert message.startswith("controller.sample_period_s: "), message
    assert fragment in message, message


# -- the frozen loop -------------------------------------------------------------------------------
def test_frozen_loop_carries_the_half_sample_delay():
    """The true frozen loop of a sampled controller is the continuous one times e^{−sT_s/2}
    (the ZOH's standard approximation), added to the transport delays; L0 has no delay."""
    T = 0.02
    plain = benchmark_loop(actuator=Actuator(BENCH_ACTUATOR + (TransportDelay(0.01),)))
    sampled = dataclasses.replace(plain, sample_period_s=T)
    assert sampled.sampling_delay_s == T / 2 and plain.sampling_delay_s == 0.0
    assert sampled.unmodeled_delay_s == pytest.approx(0.01 + T / 2, rel=1e-15)
    theta = [4.0, 1.0]
    L, L_plain = sampled.frozen_loop(theta), plain.frozen_loop(theta)
    assert L.delay == pytest.approx(0.01 + T / 2, rel=1e-15)
    s = 1j * np.logspace(-1, 3, 50)
    np.testing.assert_allclose(L(s), L_plain(s) * np.exp(-s * T / 2), rtol=1e-12)
    assert not sampled.frozen_loop(theta, true=False).has_delay
    np.testing.assert_allclose(sampled.frozen_loop([theta, theta]).delay, 0.01 + T / 2, rtol=1e-15)


def test_frozen_margins_and_small_gain_index_see_the_hold():
    """Definition checks: the half-sample delay leaves the crossover and |L| alone, so the
    delay margin drops by exactly T_s/2 and the phase margin by ω_c·T_s/2 (in degrees); ρ is
    that of the same loop with a TransportDelay(T_s/2), and larger than without the hold."""
    T, theta = 0.02, [[4.0, 1.0]]
    plain = benchmark_loop()
    sampled = benchmark_loop(sample_period_s=T)
    m_plain = loop_margins(plain.frozen_loop(theta[0]))
    m = loop_margins(sampled.frozen_loop(theta[0]))
    wc = m_plain.phase_margin_frequency_rad_s
    assert m.phase_margin_frequency_rad_s == pytest.approx(wc, rel=1e-9)
    assert m.delay_margin_s == pytest.approx(m_plain.delay_margin_s - T / 2, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(m_plain.phase_margin_deg
                                               - math.degrees(wc * T / 2), rel=1e-9)
    delayed = benchmark_loop(actuator=Actuator(BENCH_ACTUATOR + (TransportDelay(T / 2),),
                                               u_max=30.0))
    rho = small_gain_indices(sampled, theta)[0]
    assert rho == small_gain_indices(delayed, theta)[0]
    assert rho > small_gain_indices(plain, theta)[0]
