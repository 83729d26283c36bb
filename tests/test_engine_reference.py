"""The simulation engine against references that share no code with it: the loop equations
stepped in plain numpy (tests/reference_stepper.py) on structures covering every size and
feature, the shipped benchmarks among them; LSODA on the loops of 3 to 5 states; closed forms
of the law at t = 0; and the generated source itself, parsed for locals with two meanings."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_lyapunov

from generated_code import reassigned_locals
from raclab import _engine
from raclab.benchmarks import actuator_poles, ghv_lateral, rohrs
from raclab.config import load_scenario
from raclab.laws import (BoxProjection, DeadZone, EModification, GradientLaw, NormBallProjection,
                         Normalization, RateLimit, SigmaModification, SwitchingSigma)
from raclab.loops import (Actuator, AdaptiveLoop, FirstOrderLag, MultiInputLoop, MultiInputPlant,
                          MultiInputReferenceModel, OutputFeedback, OutputObserver, Plant,
                          ReferenceModel, Regressor, SecondOrderMode, Sensor, StateFeedback,
                          StateSpaceDynamics, TransportDelay)
from raclab.signals import BandLimitedNoise, Sinusoids, SquareWave, Step
from raclab.simulate import METRICS, simulate
from reference_stepper import reference_run

# the covering structures use every regressor term, the linear ones beside K̂x among them
pytestmark = pytest.mark.filterwarnings("ignore::raclab.errors.RedundantParametersWarning")
DRAWS = settings(max_examples=3, deadline=None)
FEATURE_DRAWS = settings(max_examples=5, deadline=None)
#: which of the run-time features a drawn loop uses (its kernel, run with a companion that
#: uses all of them, has every one behind a branch on its parameters)
FEATURES = st.fixed_dictionaries({
    "modifications": st.sets(st.integers(0, 7)), "delay": st.booleans(),
    "limits": st.booleans(), "sampled": st.booleans()})
ALL_FEATURES = {"modifications": set(range(8)), "delay": True, "limits": True, "sampled": True}
TRACES = (("x", "x"), ("x_m", "x_m"), ("theta_hat", "theta"), ("error_norm", "error_norm"))


def assert_engine_is_reference(loop, t_final, dt, method="euler", bound=1e6, rtol=1e-12,
                               companion=None):
    """The engine's every step (x, x_m, θ̂, u, ‖e‖), end, extremes, metrics and status equal
    the reference's to ``rtol`` of each signal's scale. With a ``companion`` of the same
    structure the loop runs first in a batch with it: in the kernel of every feature the
    companion uses, whichever of them the loop itself uses."""
    steps = round(t_final / dt)
    batch = loop if companion is None else [loop, companion]
    result = simulate(batch, t_final=t_final, dt=dt, method=method, record_points=steps,
                      divergence_bound=bound)
    ref = reference_run(loop, t_final=t_final, dt=dt, method=method, bound=bound)
    assert result.status[0] == ref.status
    rows = len(ref.u)
    u = result.control[0].reshape(len(result.t), -1)
    for name, ours, theirs in [(a, getattr(result, a)[0], getattr(ref, b)) for a, b in TRACES] + [
            ("u", u, ref.u)]:
        scale = max(float(np.abs(theirs).max()), 1e-300)
        np.testing.assert_allclose(ours[:rows], theirs, rtol=0, atol=rtol * scale, err_msg=name)
    if ref.status == "diverged":
        assert result.diverged_at_s[0] == pytest.approx(ref.diverged_at_s, rel=1e-12)
        return ref
    scale = max(float(np.abs(ref.theta).max()), 1e-300)
    for name in ("theta_final", "theta_max", "theta_min"):
        np.testing.assert_allclose(getattr(result, name)[0], getattr(ref, name), rtol=0,
                                   atol=rtol * scale, err_msg=name)
    for name in METRICS:
        assert result.metrics[name][0] == pytest.approx(ref.metrics[name], rel=1e-10, abs=1e-300), name
    return ref


# -- chains of integrators: the generated names of n >= 3 states ---------------------------
def integrator_chain(n, x0, gamma=2.0):
    """x^(n) = u with the reference model of poles −1..−n in companion form."""
    A = np.diag(np.ones(n - 1), 1)
    B = np.eye(n)[:, -1]
    coefficients = np.poly(-np.arange(1.0, n + 1))
    Am = A.copy()
    Am[-1] = -coefficients[1:][::-1]
    return AdaptiveLoop(Plant(A, B), ReferenceModel(Am, B * coefficients[-1]), StateFeedback(),
                        GradientLaw(gamma, "lyapunov"), x0=tuple(x0))


@pytest.mark.xdist_group("engine_reference_single")  # kernels shared with the LSODA checks
@pytest.mark.parametrize("n", [3, 4, 5, 6])
@DRAWS
@given(x0=st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_chains_of_integrators_follow_the_law(n, x0):
    loop = integrator_chain(n, x0[:n])
    assert_engine_is_reference(loop, 2.0, 1e-3, "rk4")


@pytest.mark.xdist_group("engine_reference_single")
def test_the_first_step_takes_the_law_of_the_docs():
    """θ̂(dt) = −dt·Γ·ω(0)·ε(0), ε = eᵀPB: by hand from the Lyapunov equation."""
    n, dt = 4, 1e-3
    x0 = np.array([0.3, -0.2, 0.5, 0.1])
    loop = integrator_chain(n, x0)
    result = simulate(loop, t_final=2 * dt, dt=dt, record_points=2)
    P = solve_continuous_lyapunov(loop.reference_model.A.T, -np.eye(n))
    eps = x0 @ P @ loop.plant.B.ravel()  # e(0) = x0: x_m(0) = 0
    omega = np.concatenate([-x0, [1.0]])
    np.testing.assert_allclose(result.theta_hat[0, 1], -dt * 2.0 * omega * eps, rtol=1e-14)


def test_a_negative_effectiveness_enters_the_law_by_its_sign():
    """Λ = −1: ε = eᵀPB·sgn(Λ) adapts the right way (with eᵀPB alone the loop diverged
    at 1.8 s); a single-input loop is its one-input multi-input twin, to the bit."""
    A, B = np.array([[0.0, 1.0], [-1.0, 0.5]]), np.array([0.0, 1.0])
    Am, Bm = np.array([[0.0, 1.0], [-4.0, -2.8]]), np.array([0.0, 4.0])
    single = AdaptiveLoop(Plant(A, B, input_effectiveness=-1.0), ReferenceModel(Am, Bm),
                          StateFeedback(), GradientLaw(5.0, "lyapunov"), x0=(0.2, 0.0))
    ref = assert_engine_is_reference(single, 30.0, 1e-3)
    assert ref.status == "ok" and ref.error_norm[-1] < 1e-5
    twin = MultiInputLoop(MultiInputPlant(A, B.reshape(2, 1), [-1.0]),
                          MultiInputReferenceModel(Am, Bm.reshape(2, 1)), GradientLaw(5.0, "lyapunov"),
                          x0=(0.2, 0.0))
    runs = [simulate(loop, t_final=30.0, dt=1e-3) for loop in (single, twin)]
    np.testing.assert_array_equal(runs[0].theta_hat, runs[1].theta_hat)


# -- several inputs ------------------------------------------------------------------------
def non_square():
    """3 states, 2 inputs: ε = (P B sgn Λ)ᵀe with A_mᵀP + PA_m = −I."""
    B = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    return MultiInputLoop(MultiInputPlant(-np.eye(3), B),
                          MultiInputReferenceModel(-2 * np.eye(3), np.eye(3)[:, :2]),
                          GradientLaw(1.0, "lyapunov"), x0=(0.1, 0.0, -0.3))


@pytest.mark.xdist_group("engine_reference_multi")
def test_a_non_square_input_matrix_takes_its_own_error():
    """The case a generated-name collision got wrong: θ̂'(0) = −Γ ω ε with ε = [−0.05, −0.075]
    (P = I/4), and a bounded run (LSODA's stays below 1.8)."""
    loop = non_square()
    result = simulate(loop, t_final=2e-3, dt=1e-3, record_points=2)
    x0 = np.array([0.1, 0.0, -0.3])
    eps = np.array([-0.05, -0.075])
    omega = np.concatenate([-x0, [1.0, 1.0]])
    np.testing.assert_allclose(result.theta_hat[0, 1], -1e-3 * np.outer(eps, omega).ravel(),
                               rtol=1e-14)
    ref = assert_engine_is_reference(loop, 10.0, 1e-3, "rk4")
    assert ref.status == "ok" and np.abs(ref.x).max() < 1.8


REGRESSOR = Regressor(("bias", "abs_state_times_state", "cube", "linear"),
                      linear_map=np.array([[0.5, -1.0, 0.2], [0.0, 0.3, 1.0]]))
EVERY_MODIFICATION = (SigmaModification(0.05, "gamma_scaled"), SwitchingSigma(0.2, 1.5),
                      EModification(0.05), DeadZone(0.01), Normalization(0.3),
                      NormBallProjection(4.0, 0.2), RateLimit(20.0), BoxProjection(-3.0, 3.0))


def modifications(features, every=EVERY_MODIFICATION):
    return tuple(every[i] for i in sorted(features["modifications"]))


def limited(features, value):
    return value if features["limits"] else math.inf


def delayed(features, seconds):
    return TransportDelay(seconds if features["delay"] else 0.0)


def multi_input_everything(seed, features=ALL_FEATURES):
    """3 states, 3 inputs, the law modifications, a lag + delay, a mode and a state-space
    block on the channels, saturation and rate limits, sensor lags and modes, B_c, every
    library regressor term, disturbances."""
    rng = np.random.default_rng(seed)
    n, m = 3, 3
    p = REGRESSOR.size(n)
    plant = MultiInputPlant(rng.normal(size=(n, n)) * 0.5 - np.eye(n), rng.normal(size=(n, m)),
                            (0.8, -1.2, 1.5), REGRESSOR, rng.normal(size=(p, m)) * 0.3,
                            command_input=0.1 * rng.normal(size=(n, m)))
    block = StateSpaceDynamics(np.array([[-30.0, 5.0], [-5.0, -30.0]]), np.array([30.0, 0.0]),
                               np.array([[1.0, 0.2]]), 0.1)
    actuators = (Actuator((FirstOrderLag(0.02), delayed(features, 0.01)), u_max=limited(features, 1.2)),
                 Actuator(SecondOrderMode(40.0, 0.6), rate_limit=limited(features, 5.0)),
                 Actuator(block, u_max=limited(features, 2.0), rate_limit=limited(features, 30.0)))
    sensors = (Sensor(FirstOrderLag(0.01)), Sensor(), Sensor(SecondOrderMode(80.0, 0.7)))
    w = n + m + p
    return MultiInputLoop(
        plant, MultiInputReferenceModel(-np.diag([1.0, 2.0, 3.0]), rng.normal(size=(n, m))),
        GradientLaw(np.diag(rng.uniform(0.5, 3.0, w)), "lyapunov", modifications=modifications(features)),
        regressor=REGRESSOR, actuators=actuators, sensors=sensors,
        references=(Sinusoids((1.0,), (0.7,), offset=0.5), Step(1.0, -1.0), SquareWave(0.5, 2.0)),
        input_disturbances=(0.0, 0.2, Sinusoids((0.1,), (3.0,))),
        x0=tuple(rng.uniform(-0.5, 0.5, n)), theta0=rng.uniform(-0.5, 0.5, (w, m)))


@pytest.mark.xdist_group("engine_reference_everything")
@FEATURE_DRAWS
@given(seed=st.integers(0, 2 ** 32 - 1), features=FEATURES)
def test_every_multi_input_feature_steps_as_the_equations_rk4(seed, features):
    assert_engine_is_reference(multi_input_everything(seed, features), 0.5, 1e-3, "rk4",
                               companion=multi_input_everything(0))


def observed_three_outputs(seed):
    """4 states, 2 inputs, 3 measured outputs through sensor lags, on an observer; a dead
    zone, the e-modification and the norm ball; a delay and a rate limit."""
    rng = np.random.default_rng(seed)
    n, m, p = 4, 2, 3
    A = rng.normal(size=(n, n)) * 0.3 - 1.5 * np.eye(n)
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(p, n))
    plant = MultiInputPlant(A, B, (0.9, 1.1), Regressor(("state",)), 0.2 * rng.normal(size=(n, m)), C=C)
    Am = -np.diag([1.0, 1.5, 2.0, 2.5])
    observer = OutputObserver(0.5 * rng.normal(size=(n, p)), rng.normal(size=(m, p)))
    return MultiInputLoop(
        plant, MultiInputReferenceModel(Am, rng.normal(size=(n, m))),
        GradientLaw(1.5, "lyapunov", modifications=(DeadZone(0.02), EModification(0.1),
                                                    NormBallProjection(3.0, 0.1))),
        regressor=Regressor(("state",)),
        actuators=(Actuator((TransportDelay(0.005), FirstOrderLag(0.03)), u_max=2.0),
                   Actuator(rate_limit=4.0)),
        sensors=(Sensor(FirstOrderLag(0.01)), Sensor(), Sensor(FirstOrderLag(0.02))),
        observer=observer, references=(Step(0.5, 1.0), Sinusoids((0.5,), (1.3,))),
        input_disturbances=(0.05, 0.0), x0=tuple(rng.uniform(-0.3, 0.3, n)))


@DRAWS
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_an_observer_of_three_outputs_steps_as_the_equations(seed):
    assert_engine_is_reference(observed_three_outputs(seed), 2.0, 1e-3)


# -- one input: output feedback, sampling, noise; six states with every modification -------
def output_feedback(seed, features=ALL_FEATURES):
    """The Rohrs structure on a 3rd-order plant: y through a mode and a delay, noise and an
    output disturbance, a sampled controller, a lag + delay actuator with saturation and a
    rate limit, σ, switching σ, normalization, a dead zone and a box."""
    rng = np.random.default_rng(seed)
    k, a, wn = rng.uniform(1.5, 2.5), rng.uniform(0.5, 1.5), rng.uniform(10.0, 20.0)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-a * wn * wn, -(wn * wn + 2 * a * 0.5 * wn),
                                                          -(2 * 0.5 * wn + a)]])
    plant = Plant(A, [0.0, 0.0, 1.0], [[k * wn * wn, 0.0, 0.0]])
    return AdaptiveLoop(
        plant, ReferenceModel([[-3.0]], [3.0], [[1.0]]), OutputFeedback(),
        GradientLaw(1.0, "output", modifications=modifications(features, (
            SigmaModification(0.1), SwitchingSigma(0.5, 2.0), Normalization(0.5), DeadZone(0.005),
            EModification(0.1), NormBallProjection(3.0, 0.1), RateLimit(10.0),
            BoxProjection(-5.0, 5.0)))),
        actuator=Actuator((FirstOrderLag(0.01), delayed(features, 0.004)),
                          u_max=limited(features, 3.0), rate_limit=limited(features, 50.0)),
        sensor=Sensor((SecondOrderMode(60.0, 0.5), delayed(features, 0.003))),
        reference=Sinusoids((0.3, 1.0), (2.0, 8.0), offset=1.0),
        output_disturbance=Step(0.05, 0.7), noise=BandLimitedNoise(0.01, 200.0, seed % 1000),
        theta0=(0.5, -0.2), sample_period_s=4e-3 if features["sampled"] else None)


@pytest.mark.xdist_group("engine_reference_everything")
@FEATURE_DRAWS
@given(seed=st.integers(0, 2 ** 32 - 1), features=FEATURES)
def test_output_feedback_with_sampling_noise_and_delays_steps_as_the_equations_rk4(seed, features):
    assert_engine_is_reference(output_feedback(seed, features), 2.0, 1e-3, "rk4",
                               companion=output_feedback(0))


@numba.njit
def _saturating(x):
    return np.array([math.tanh(x[0]), x[1] * x[2]])


def six_states(seed, features=ALL_FEATURES):
    """6 states with a state-space actuator block, a delay, a rate limit and saturation,
    every modification (leakage −σθ̂), a user regressor function and a sampled controller."""
    rng = np.random.default_rng(seed)
    n = 6
    A = np.diag(np.ones(n - 1), 1)
    A[-1] = rng.uniform(-2.0, 0.5, n)
    coefficients = np.poly(-np.linspace(1.0, 3.0, n))
    Am = np.diag(np.ones(n - 1), 1)
    Am[-1] = -coefficients[1:][::-1]
    phi = Regressor(("state", "function"), function=_saturating, function_size=2)
    plant = Plant(A, np.eye(n)[-1], input_effectiveness=rng.uniform(0.5, 2.0), regressor=phi,
                  theta_star=tuple(rng.normal(size=n + 2) * 0.2))
    block = StateSpaceDynamics(np.array([[-40.0, 10.0], [-10.0, -40.0]]), np.array([40.0, 0.0]),
                               np.array([[1.0, 0.0]]))
    law = modifications(features, (SigmaModification(0.02),) + EVERY_MODIFICATION[1:])
    return AdaptiveLoop(
        plant, ReferenceModel(Am, np.eye(n)[-1] * coefficients[-1]), StateFeedback(phi),
        GradientLaw(np.linspace(0.5, 2.0, 2 * n + 3), "lyapunov", modifications=law),
        actuator=Actuator((block, delayed(features, 0.002)), u_max=limited(features, 5.0),
                          rate_limit=limited(features, 100.0)),
        reference=SquareWave(0.5, 1.0), input_disturbance=Sinusoids((0.05,), (5.0,)),
        x0=tuple(rng.uniform(-0.2, 0.2, n)),
        sample_period_s=3e-3 if features["sampled"] else None)


@FEATURE_DRAWS
@given(seed=st.integers(0, 2 ** 32 - 1), features=FEATURES)
def test_six_states_with_every_modification_step_as_the_equations(seed, features):
    assert_engine_is_reference(six_states(seed, features), 2.0, 1e-3, companion=six_states(0))


def test_a_diverging_run_stops_where_the_equations_cross_the_bound():
    """Rohrs's instability at a high gain: status and time as the reference's."""
    loop = rohrs.rohrs_loop("sinusoid-16.1", "plain", gamma=20.0)
    ref = assert_engine_is_reference(loop, 10.0, 1e-3, bound=50.0)
    assert ref.status == "diverged"


# -- the shipped benchmarks ----------------------------------------------------------------
@pytest.mark.parametrize("loop, t_final, dt", [
    (actuator_poles.adaptive_loop(gamma=8.0, sigma=0.15), 5.0, 5e-4),
    (rohrs.rohrs_loop("sinusoid-16.1", "plain"), 5.0, 1e-3),
    (rohrs.rohrs_loop("sinusoid-16.1", "sigma"), 5.0, 1e-3),
], ids=["actuator_poles", "rohrs_plain", "rohrs_sigma"])
def test_the_single_input_benchmarks_step_as_the_equations(loop, t_final, dt):
    assert_engine_is_reference(loop, t_final, dt)


@pytest.mark.xdist_group("multi_input")  # the benchmark's kernel, compiled once
def test_the_ghv_lateral_benchmark_steps_as_the_equations():
    assert_engine_is_reference(ghv_lateral.ghv_loop(), 3.0, ghv_lateral.DT)


# -- LSODA: 3 to 5 states, RK4 at small steps ----------------------------------------------
def lsoda_mrac(loop, t_final):
    """Plain MRAC (no unmodeled dynamics, no modification) integrated by LSODA: x' = A x +
    BΛ(Θ̂ᵀω), x_m' = A_m x_m + B_m r, Θ̂' = −Γ ω εᵀ, ε = (P B sgn Λ)ᵀ(x − x_m), r = 1."""
    A, Am = loop.plant.A, loop.reference_model.A
    n = A.shape[0]
    B = loop.plant.B.reshape(n, -1)
    m = B.shape[1]
    Bm = loop.reference_model.B.reshape(n, -1)
    lam = np.atleast_1d(loop.plant.input_effectiveness)
    P = solve_continuous_lyapunov(Am.T, -np.eye(n))
    PB = P @ B * np.sign(lam)
    gamma = loop.law.gamma_matrix(n + Bm.shape[1])
    r = np.ones(Bm.shape[1])

    def rates(_, s):
        x, xm, theta = s[:n], s[n:2 * n], s[2 * n:].reshape(m, -1)
        omega = np.concatenate([-x, r])
        eps = PB.T @ (x - xm)
        dtheta = -np.outer(eps, gamma @ omega)
        return np.concatenate([A @ x + B @ (lam * (theta @ omega)), Am @ xm + Bm @ r,
                               dtheta.ravel()])

    s0 = np.concatenate([loop.x0, np.zeros(n), loop.theta0])
    t = np.arange(round(t_final / 1e-3) + 1) * 1e-3
    solution = solve_ivp(rates, (0.0, t_final), s0, method="LSODA", t_eval=t, rtol=1e-12,
                         atol=1e-14)
    return solution.y[:n].T, solution.y[2 * n:].T


def random_multi_input(n, m, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 0.4
    B = rng.normal(size=(n, m))
    Am = -np.diag(np.linspace(1.0, 2.5, n))
    return MultiInputLoop(MultiInputPlant(A, B, rng.uniform(0.5, 1.5, m) * rng.choice([-1, 1], m)),
                          MultiInputReferenceModel(Am, rng.normal(size=(n, m))),
                          GradientLaw(2.0, "lyapunov"), x0=tuple(rng.uniform(-0.5, 0.5, n)))


SINGLE = pytest.mark.xdist_group("engine_reference_single")
MULTI = pytest.mark.xdist_group("engine_reference_multi")


@pytest.mark.parametrize("loop", [
    pytest.param(integrator_chain(3, [0.4, -0.3, 0.2]), marks=SINGLE, id="siso3"),
    pytest.param(integrator_chain(4, [0.4, -0.3, 0.2, 0.1]), marks=SINGLE, id="siso4"),
    pytest.param(integrator_chain(5, [0.4, -0.3, 0.2, 0.1, -0.2]), marks=SINGLE, id="siso5"),
    pytest.param(non_square(), marks=MULTI, id="mimo3x2"),
    pytest.param(random_multi_input(4, 2, 1), marks=MULTI, id="mimo4x2"),
    pytest.param(random_multi_input(5, 3, 2), marks=MULTI, id="mimo5x3")])
def test_rk4_at_small_steps_is_lsoda(loop):
    x, theta = lsoda_mrac(loop, 4.0)
    result = simulate(loop, t_final=4.0, dt=1e-3, method="rk4", record_points=4000)
    assert result.status[0] == "ok"
    np.testing.assert_allclose(result.x[0], x[:-1], rtol=0, atol=1e-8 * np.abs(x).max())
    np.testing.assert_allclose(result.theta_hat[0], theta[:-1], rtol=0,
                               atol=1e-8 * np.abs(theta).max())
    np.testing.assert_allclose(result.theta_final[0], theta[-1], rtol=0,
                               atol=1e-8 * np.abs(theta).max())


# -- the generated source ------------------------------------------------------------------
class _Generated(Exception):
    pass


# the scenario files among the examples (not the sweeps nor the frozen MIMO analysis)
EXAMPLES = [path for path in sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.toml"))
            if "simulation" in tomllib.loads(path.read_text())]


def test_no_generated_local_holds_two_meanings(monkeypatch):
    """Every kernel of the shipped examples and of this module's structures (each
    integrator), parsed: no local assigned twice on one path (the error components and
    their norm once shared a name)."""
    sources = []

    def recording(structure):
        sources.append(_engine.source_for(structure))
        raise _Generated

    monkeypatch.setattr("raclab.simulate.kernel_for", recording)
    loops = [integrator_chain(6, [0.1] * 6), non_square(), multi_input_everything(0),
             observed_three_outputs(0), output_feedback(0), six_states(0),
             *(load_scenario(path).loop for path in EXAMPLES)]
    for loop in loops:
        for method in ("euler", "rk4"):
            with pytest.raises(_Generated):
                simulate(loop, t_final=0.1, dt=1e-3, method=method, record_points=1)
    assert len(sources) == 2 * len(loops) >= 2 * 12
    for source in sources:
        assert reassigned_locals(source) == []


# -- drawn structures ----------------------------------------------------------------------
ELEMENTS = {
    "lag": lambda rng: FirstOrderLag(rng.uniform(0.01, 0.05)),
    "mode": lambda rng: SecondOrderMode(rng.uniform(30.0, 60.0), rng.uniform(0.4, 0.9)),
    "block": lambda rng: StateSpaceDynamics(np.array([[-rng.uniform(20, 40), 5.0], [-5.0, -30.0]]),
                                            np.array([30.0, 0.0]), np.array([[1.0, 0.3]]),
                                            rng.uniform(0.0, 0.2)),
    "delay": lambda rng: TransportDelay(rng.choice([0.0, 0.002, 0.005])),
}
TERMS = ("bias", "state", "abs_state_times_state", "cube", "linear")


@st.composite
def structures(draw):
    """A loop of any kind and size: one or several inputs, state or output feedback or an
    observer, any regressor terms, chains of any elements, any modifications and limits."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    kind = draw(st.sampled_from(["state", "output", "several", "observer"]))
    n = draw(st.integers(2 if kind == "observer" else 1, 6))
    terms = tuple(t for t in TERMS if draw(st.booleans()))
    regressor = Regressor(terms, linear_map=rng.normal(size=(2, n)) if "linear" in terms else None)
    chain = lambda most, delays=True: tuple(ELEMENTS[e](rng) for e in draw(st.lists(  # noqa: E731
        st.sampled_from(sorted(ELEMENTS) if delays else ["block", "lag", "mode"]), max_size=most)))
    features = draw(FEATURES)
    limits = lambda: dict(u_max=limited(features, rng.uniform(1.0, 3.0)),  # noqa: E731
                          rate_limit=limited(features, rng.uniform(5.0, 50.0)))
    law = GradientLaw(rng.uniform(0.5, 3.0), "output" if kind == "output" else "lyapunov",
                      modifications=modifications(features))
    A = rng.normal(size=(n, n)) * 0.5 - np.eye(n)
    x0 = tuple(rng.uniform(-0.5, 0.5, n))
    if kind in ("state", "output"):
        p = regressor.size(n)
        sign = -1.0 if kind == "state" and draw(st.booleans()) else 1.0  # output error: Λ > 0
        plant = Plant(A, rng.normal(size=n), rng.normal(size=(1, n)), sign * rng.uniform(0.5, 2.0),
                      regressor, tuple(rng.normal(size=p) * 0.3))
        model = (ReferenceModel(-np.diag(np.linspace(1.0, 3.0, n)), rng.normal(size=n))
                 if kind == "state" else ReferenceModel([[-2.0]], [2.0]))
        return AdaptiveLoop(
            plant, model, StateFeedback(regressor) if kind == "state" else OutputFeedback(), law,
            actuator=Actuator(chain(2), **limits()),
            sensor=Sensor(chain(2)) if kind == "output" else Sensor(),
            reference=Sinusoids((0.5,), (rng.uniform(0.5, 3.0),), offset=0.5),
            input_disturbance=Step(0.1, 0.1),
            output_disturbance=Step(0.05, 0.2) if kind == "output" else 0.0,
            noise=BandLimitedNoise(0.01, 100.0, 3) if kind == "output" else 0.0,
            x0=x0, sample_period_s=2e-3 if features["sampled"] else None)
    m = draw(st.integers(1, 3))
    outputs = draw(st.integers(1, min(3, n))) if kind == "observer" else 0
    p = regressor.size(n)
    plant = MultiInputPlant(A, rng.normal(size=(n, m)), rng.uniform(0.5, 1.5, m) * rng.choice([-1, 1], m),
                            regressor, rng.normal(size=(p, m)) * 0.3,
                            C=rng.normal(size=(outputs, n)) if outputs else None)
    return MultiInputLoop(
        plant, MultiInputReferenceModel(-np.diag(np.linspace(1.0, 3.0, n)), rng.normal(size=(n, m))),
        law, regressor=regressor,
        actuators=tuple(Actuator(chain(2), **limits()) for _ in range(m)),
        sensors=tuple(Sensor(chain(1, delays=False)) for _ in range(outputs or n)),
        observer=OutputObserver(0.5 * rng.normal(size=(n, outputs)), rng.normal(size=(m, outputs)))
        if outputs else None,
        references=Sinusoids((0.5,), (1.0,), offset=0.3), input_disturbances=0.05, x0=x0)


@pytest.mark.xdist_group("engine_reference_drawn")
@settings(max_examples=4, deadline=None)
@given(loop=structures(), method=st.sampled_from(["euler", "rk4"]))
def test_drawn_structures_step_as_the_equations(loop, method):
    """Each draw its own kernel (HYPOTHESIS_PROFILE=explore draws new ones)."""
    assert_engine_is_reference(loop, 0.3, 1e-3, method)
