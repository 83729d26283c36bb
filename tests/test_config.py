"""TOML scenarios: the examples reproduce the spec, every element parses, bad input is named."""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from raclab.config import (DYNAMICS_TYPES, MODIFICATION_TYPES, SIGNAL_TYPES, Scenario,
                           SimulationSettings, load_scenario, parse_scenario)
from raclab.errors import InvalidTypeError, InvalidValueError, RedundantParametersWarning
from raclab.laws import (BoxProjection, DeadZone, EModification, GradientLaw, NormBallProjection,
                         Normalization, RateLimit, SigmaModification, SwitchingSigma)
from raclab.loops import (Actuator, AdaptiveLoop, FirstOrderLag, OutputFeedback, Plant,
                          ReferenceModel, SecondOrderMode, StateFeedback, StateSpaceDynamics,
                          TransportDelay)
from raclab.signals import (BandLimitedNoise, Constant, Sampled, Sinusoids, SquareWave, Step,
                            Sum)
from raclab.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
ROBUSTIFIED = EXAMPLES / "actuator_poles_robustified.toml"
AGGRESSIVE = EXAMPLES / "actuator_poles_aggressive.toml"
ROHRS = EXAMPLES / "rohrs_sinusoid.toml"


@pytest.fixture
def base() -> dict:
    """The robustified benchmark as a mapping, to be edited by each test."""
    with ROBUSTIFIED.open("rb") as file:
        return tomllib.load(file)


def output_loop(**changes) -> dict:
    """A small output-feedback scenario (sensor dynamics allowed), as a mapping."""
    mapping = {
        "simulation": {"t_final": 1.0, "dt": 1e-3},
        "plant": {"A": [[-1.0]], "B": [2.0]},
        "reference_model": {"A": [[-3.0]], "B": [3.0]},
        "controller": {"type": "output"},
        "law": {"gamma": 1.0},
        "reference": 1.0,
    }
    mapping.update(changes)
    return mapping


# -- the example files -----------------------------------------------------------------------
# The spec listing's figures; the engine reproduces them to the last bit, 1e-9 leaves room
# only for a different but equivalent evaluation order.
@pytest.mark.parametrize("path, rms_error, max_k", [
    (ROBUSTIFIED, 0.13691672155607462, 1.6161759838816165),
    (AGGRESSIVE, 0.26946419387506054, 10.0),
])
def test_benchmark_examples_reproduce_the_spec(path, rms_error, max_k):
    """Simulating the two benchmark files gives the spec's rms error and largest k."""
    scenario = load_scenario(path)
    result = scenario.simulate()
    assert result.status[0] == "ok"
    assert result.metrics["rms_error"][0] == pytest.approx(rms_error, abs=1e-9)
    assert result.theta_max_abs[0, 0] == pytest.approx(max_k, abs=1e-9)
    assert scenario.requirements == {"pm_min_deg": 45.0, "gm_min_db": 6.0, "rho_max": 1.0}
    assert scenario.name == path.stem and scenario.source == str(path)


def test_robustified_example_is_the_python_loop():
    """The robustified file builds the brief's Python loop: identical simulation output."""
    loop = AdaptiveLoop(
        plant=Plant([[-1.0]], [1.0]), reference_model=ReferenceModel([[-2.0]], [2.0]),
        controller=StateFeedback(),
        law=GradientLaw(8.0, "output", modifications=(SigmaModification(0.15),
                                                      BoxProjection(0.0, 10.0))),
        actuator=Actuator((FirstOrderLag(0.05), FirstOrderLag(0.02)), u_max=30.0),
        reference=Sinusoids((0.30, 0.15), (0.5, 1.7), offset=1.0),
        input_disturbance=Sinusoids((0.05,), (8.0,)))
    scenario = load_scenario(ROBUSTIFIED)
    assert scenario.simulation == SimulationSettings(t_final=20.0, dt=5e-4, method="euler")
    ours = scenario.simulate()
    theirs = simulate(loop, t_final=20.0, dt=5e-4)
    np.testing.assert_array_equal(ours.error_norm, theirs.error_norm)  # same arithmetic: exact
    np.testing.assert_array_equal(ours.theta_hat, theirs.theta_hat)


def test_rohrs_example_builds_the_rohrs_loop_and_diverges():
    """The Rohrs file is 2/(s+1), 229/(s²+30s+229), 3/(s+3), θ̂(0) = (1.14, −0.65); it diverges."""
    scenario = load_scenario(ROHRS)
    loop = scenario.loop
    assert isinstance(loop.controller, OutputFeedback)
    (mode,) = loop.actuator.dynamics
    assert isinstance(mode, SecondOrderMode)
    # the decimal literals of sqrt(229) and 15/sqrt(229) give the polynomial to rounding
    assert mode.wn ** 2 == pytest.approx(229.0, rel=1e-14)
    assert 2 * mode.zeta * mode.wn == pytest.approx(30.0, rel=1e-14)
    assert loop.theta0 == (1.14, -0.65)
    assert loop.reference == Sinusoids((1.85,), (16.1,), offset=0.3)
    assert scenario.simulation.t_final == 40.0 and scenario.simulation.dt == 1e-3
    result = scenario.simulate()
    assert result.status[0] == "diverged"
    python_loop = AdaptiveLoop(
        plant=Plant([[-1.0]], [2.0]), reference_model=ReferenceModel([[-3.0]], [3.0]),
        controller=OutputFeedback(), law=GradientLaw(1.0, "output"),
        actuator=Actuator((SecondOrderMode(math.sqrt(229), 15 / math.sqrt(229)),)),
        reference=Sinusoids((1.85,), (16.1,), offset=0.3), theta0=(1.14, -0.65))
    assert simulate(python_loop, t_final=40.0, dt=1e-3).diverged_at_s[0] == \
        result.diverged_at_s[0]


def test_docs_embed_the_examples_and_their_toml_parses():
    """docs/scenario.md carries two example files verbatim, and each of its TOML blocks parses."""
    doc = (ROOT / "docs" / "scenario.md").read_text()
    for path in (ROBUSTIFIED, ROHRS):
        assert path.read_text() in doc
    blocks = re.findall(r"```toml\n(.*?)```", doc, flags=re.S)
    assert len(blocks) >= 5
    for block in blocks:
        tomllib.loads(block)


# -- every element kind parses into the right object ----------------------------------------
@pytest.mark.parametrize("table, expected", [
    (0.25, Constant(0.25)),
    ({"type": "constant", "value": -1}, Constant(-1.0)),
    ({"type": "step", "time": 2.0, "after": 1.5}, Step(2.0, 1.5, 0.0)),
    ({"type": "step", "time": 1, "after": 0, "before": 3}, Step(1.0, 0.0, 3.0)),
    ({"type": "sinusoids", "amplitudes": [1.0, 0.5], "frequencies_rad_s": [2.0, 3.0],
      "offset": 0.1, "phases_rad": [0.0, 1.0]}, Sinusoids((1.0, 0.5), (2.0, 3.0), 0.1, (0.0, 1.0))),
    ({"type": "square", "amplitude": 2.0, "period_s": 4.0, "offset": 1.0}, SquareWave(2.0, 4.0, 1.0)),
    ({"type": "noise", "std": 0.1, "bandwidth_rad_s": 50.0, "seed": 3}, BandLimitedNoise(0.1, 50.0, 3)),
    ({"type": "sampled", "times_s": [0, 1, 2], "values": [0.0, 1.0, 0.5]},
     Sampled((0.0, 1.0, 2.0), (0.0, 1.0, 0.5))),
    ({"type": "sum", "terms": [1.0, {"type": "step", "time": 1.0, "after": 2.0}]},
     Sum((Constant(1.0), Step(1.0, 2.0)))),
])
def test_signals_parse(base, table, expected):
    """Each signal type (and a bare number) becomes its engine object, in every signal slot."""
    for key in ("reference", "input_disturbance"):
        mapping = copy.deepcopy(base)
        mapping[key] = table
        assert getattr(parse_scenario(mapping).loop, key) == expected
    # measurement noise and output disturbances belong to output feedback
    for key in ("noise", "output_disturbance"):
        mapping = output_loop()
        mapping[key] = table
        assert getattr(parse_scenario(mapping).loop, key) == expected
    assert len(SIGNAL_TYPES) == 7


@pytest.mark.parametrize("table, expected", [
    ({"type": "sigma", "sigma": 0.2}, SigmaModification(0.2)),
    ({"type": "sigma", "sigma": 0.2, "convention": "gamma_scaled"},
     SigmaModification(0.2, "gamma_scaled")),
    ({"type": "switching_sigma", "sigma0": 0.5, "M0": 4.0}, SwitchingSigma(0.5, 4.0)),
    ({"type": "e_modification", "nu": 0.3}, EModification(0.3)),
    ({"type": "dead_zone", "width": 0.05}, DeadZone(0.05)),
    ({"type": "normalization"}, Normalization(1.0)),
    ({"type": "normalization", "kappa": 2}, Normalization(2.0)),
    ({"type": "box_projection", "lower": [0.0, -1.0], "upper": 5.0},
     BoxProjection((0.0, -1.0), 5.0)),
    ({"type": "norm_ball_projection", "theta_max": 8.0, "tolerance": 0.2},
     NormBallProjection(8.0, 0.2)),
    ({"type": "rate_limit", "max_rate": 3.0}, RateLimit(3.0)),
])
def test_modifications_parse(base, table, expected):
    """Each [[law.modifications]] type becomes its engine object."""
    base["law"]["modifications"] = [table]
    assert parse_scenario(base).loop.law.modifications == (expected,)
    assert len(MODIFICATION_TYPES) == 8


@pytest.mark.parametrize("table, expected", [
    ({"type": "lag", "tau": 0.1}, FirstOrderLag(0.1)),
    ({"type": "second_order", "wn": 40.0, "zeta": 0.7}, SecondOrderMode(40.0, 0.7)),
    ({"type": "delay", "seconds": 0.01}, TransportDelay(0.01)),
])
def test_dynamics_parse(base, table, expected):
    """Each [[actuator.dynamics]] type becomes its engine element, in order, after the others."""
    base["actuator"]["dynamics"].append(table)
    dynamics = parse_scenario(base).loop.actuator.dynamics
    assert dynamics == (FirstOrderLag(0.05), FirstOrderLag(0.02), expected)
    assert len(DYNAMICS_TYPES) == 4


def test_state_space_element_and_sensor_parse():
    """A state-space element (D defaults to 0) parses in [[sensor.dynamics]] too."""
    element = {"type": "state_space", "A": [[0.0, 1.0], [-100.0, -14.0]], "B": [0.0, 100.0],
               "C": [1.0, 0.0]}
    mapping = output_loop(sensor={"dynamics": [element, {"type": "lag", "tau": 0.01}]},
                          actuator={"dynamics": [dict(element, D=0.5)], "u_max": 5.0,
                                    "rate_limit": math.inf})
    loop = parse_scenario(mapping).loop
    block, lag = loop.sensor.dynamics
    assert isinstance(block, StateSpaceDynamics) and block.D == 0.0 and lag == FirstOrderLag(0.01)
    np.testing.assert_array_equal(block.A, [[0.0, 1.0], [-100.0, -14.0]])
    np.testing.assert_array_equal(block.B, [[0.0], [100.0]])
    assert loop.actuator.dynamics[0].D == 0.5 and loop.actuator.u_max == 5.0
    assert loop.actuator.rate_limit == math.inf


@pytest.mark.filterwarnings("ignore::raclab.errors.RedundantParametersWarning")  # on purpose
def test_direct_plant_with_regressor_and_controller_default():
    """Plant keys reach Plant; a state controller cancels the plant's regressor unless told."""
    mapping = output_loop(
        plant={"A": -1.0, "B": 2.0, "C": [1.0], "input_effectiveness": 0.5,
               "regressor": ["bias", "cube", "linear"], "linear_map": [2.0],
               "theta_star": [0.1, 0.2, 0.3]},
        controller={"type": "state"}, theta0=[1.0, 2.0, 0.0, 0.0, 0.0], x0=0.5)
    scenario = parse_scenario(mapping)
    plant = scenario.loop.plant
    assert plant.input_effectiveness == 0.5 and plant.theta_star == (0.1, 0.2, 0.3)
    assert plant.regressor.terms == ("bias", "cube", "linear")
    np.testing.assert_array_equal(plant.regressor.linear_map, [[2.0]])
    assert scenario.loop.controller.regressor == plant.regressor
    assert scenario.loop.theta0 == (1.0, 2.0, 0.0, 0.0, 0.0) and scenario.loop.x0 == (0.5,)
    mapping["controller"] = {"type": "state", "regressor": []}
    mapping["theta0"] = [1.0, 2.0]
    assert parse_scenario(mapping).loop.controller.regressor.terms == ()


def test_parametric_plant_with_lyapunov_law_simulates():
    """The A0/A_terms form builds a matched 'linear' regressor; a 2-state Lyapunov loop runs."""
    mapping = {
        "name": "mass_spring",
        "description": "second-order plant with uncertain stiffness and damping",
        "simulation": {"t_final": 2.0, "dt": 1e-3, "method": "rk4", "record_points": 50,
                       "divergence_bound": 1e4},
        "plant": {"A0": [[0.0, 1.0], [0.0, 0.0]],
                  "A_terms": [[[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]]],
                  "theta_star": [-1.0, -0.5], "B": [[0.0], [1.0]], "input_effectiveness": 2.0},
        "reference_model": {"A": [[0.0, 1.0], [-4.0, -4.0]], "B": [0.0, 4.0], "C": [1.0, 0.0]},
        "controller": {"type": "state"},
        "law": {"gamma": [1.0, 1.0, 1.0, 2.0, 2.0], "error": "lyapunov", "Q": [[1, 0], [0, 2]]},
        "reference": {"type": "square", "amplitude": 1.0, "period_s": 1.0},
        "requirements": {"pm_min_deg": 40, "delay_margin_min_s": 0.01},
    }
    # the A_i become a 'linear' term the controller adapts beside K̂: said in one warning
    with pytest.warns(RedundantParametersWarning, match=r"^controller\.regressor: the 'linear' "):
        scenario = parse_scenario(mapping, source="mass_spring.toml")
    plant = scenario.loop.plant
    assert plant.regressor.terms == ("linear",) and plant.input_effectiveness == 2.0
    np.testing.assert_array_equal(plant.regressor.linear_map, [[1.0, 0.0], [0.0, 1.0]])
    assert scenario.loop.parameter_count == 5
    assert scenario.requirements == {"pm_min_deg": 40.0, "delay_margin_min_s": 0.01}
    assert scenario.simulation.method == "rk4" and scenario.simulation.steps == 2000
    result = scenario.simulate()
    assert result.status[0] == "ok" and result.t.size == 50


def test_defaults_name_and_settings(tmp_path):
    """Without name the file stem is used ('scenario' for a mapping); settings have defaults."""
    mapping = output_loop()
    scenario = parse_scenario(mapping)
    assert scenario.name == "scenario" and scenario.description == "" and scenario.requirements == {}
    assert scenario.simulation == SimulationSettings(1.0, 1e-3, "euler", 2000, 1e6)
    assert scenario.loop.input_disturbance == Constant(0.0)
    path = tmp_path / "tiny.toml"
    path.write_text(ROHRS.read_text().replace('name = "rohrs_sinusoid"\n', ""))
    assert load_scenario(path).name == "tiny"


def test_scenario_is_frozen_and_validated():
    """Scenario and SimulationSettings are frozen and check their own fields."""
    scenario = parse_scenario(output_loop())
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.name = "other"
    with pytest.raises(InvalidTypeError, match=r"^requirements\.rho_max: expected a small-gain "):
        Scenario(scenario.loop, scenario.simulation, requirements={"rho_max": "1"})
    with pytest.raises(InvalidValueError, match=r"^requirements\.rho: unknown requirement"):
        Scenario(scenario.loop, scenario.simulation, requirements={"rho": 1.0})
    with pytest.raises(InvalidTypeError, match=r"^requirements: expected a mapping"):
        Scenario(scenario.loop, scenario.simulation, requirements=[("rho_max", 1.0)])
    with pytest.raises(InvalidValueError, match=r"^dt: expected a step no longer than t_final"):
        SimulationSettings(t_final=1.0, dt=2.0)


# -- bad input names its key -----------------------------------------------------------------
def _set(*keys_and_value):
    """A mutation setting base[k1][k2]... = value."""
    *keys, value = keys_and_value

    def mutate(mapping):
        for key in keys[:-1]:
            mapping = mapping[key]
        mapping[keys[-1]] = value
    return mutate


def _delete(*keys):
    def mutate(mapping):
        for key in keys[:-1]:
            mapping = mapping[key]
        del mapping[keys[-1]]
    return mutate


BAD = [
    # (mutation, error class, the exact key path, a fragment of the rest)
    (_set("law", "modifications", 0, "sigma", -1.0), InvalidValueError,
     "law.modifications[0].sigma", "expected a finite number >= 0, received -1.0"),
    (_set("actuator", "dynamics", 0, "tua", 0.05), InvalidValueError,
     "actuator.dynamics[0]", "unknown key 'tua' (expected one of: tau, type)"),
    (_delete("actuator", "dynamics", 1, "tau"), InvalidValueError,
     "actuator.dynamics[1].tau", "missing required key"),
    (_set("actuator", "dynamics", 1, "tau", -0.02), InvalidValueError,
     "actuator.dynamics[1].tau", "expected a finite number > 0, received -0.02"),
    (_set("actuator", "dynamics", 0, "type", "lead"), InvalidValueError,
     "actuator.dynamics[0].type", "received 'lead'"),
    (_set("actuator", "u_max", "30"), InvalidTypeError, "actuator.u_max", "received str '30'"),
    (_delete("law", "gamma"), InvalidValueError, "law.gamma", "missing required key"),
    (_set("law", "gamma", [1.0, 2.0, 3.0]), InvalidValueError, "law.gamma", "2 gains"),
    (_set("law", "error", "lyap"), InvalidValueError, "law.error", "received 'lyap'"),
    (_set("law", "modifications", 1, "lower", 20.0), InvalidValueError,
     "law.modifications[1]", "lower < upper"),
    (_set("law", "modifications", 1, {"type": "sigma", "sigma": 0.1}), InvalidValueError,
     "law.modifications[1].type", "at most one modification of each type"),
    (_set("law", "modifications", {"type": "sigma", "sigma": 0.1}), InvalidTypeError,
     "law.modifications", "an array of tables"),
    (_set("plant", "A", [[-1.0, 0.0]]), InvalidValueError, "plant.A", "a square matrix"),
    (_set("plant", "A", [[-1.0], [0.0, 1.0]]), InvalidValueError, "plant.A", "rows of lengths [1, 2]"),
    (_set("plant", "B", [[1.0, "x"]]), InvalidTypeError, "plant.B[0][1]", "expected a finite number"),
    (_set("plant", "A0", [[-1.0]]), InvalidValueError, "plant", "received both"),
    (_set("plant", "regressor", ["bias", "square"]), InvalidValueError,
     "plant.regressor[1]", "received 'square'"),
    (_set("plant", "regressor", ["linear"]), InvalidValueError, "plant.linear_map",
     "exactly when the 'linear' term is used"),
    (_set("reference_model", "A", [[2.0]]), InvalidValueError, "reference_model.A", "Hurwitz"),
    (_set("controller", "type", "pid"), InvalidValueError, "controller.type",
     "one of 'state', 'output'"),
    (_set("controller", "gain", 1.0), InvalidValueError, "controller", "unknown key 'gain'"),
    (_set("controller", "sample_period_s", -0.01), InvalidValueError,
     "controller.sample_period_s", "expected a sampling period > 0 s"),
    (_set("controller", "sample_period_s", 0.0012), InvalidValueError,
     "controller.sample_period_s", "an integer multiple of dt = 0.0005 s (nearest: 0.001 s or 0.0015 s)"),
    (_set("reference", "frequencies_rad_s", [0.5]), InvalidValueError,
     "reference.frequencies_rad_s", "one frequency per amplitude (2)"),
    (_set("reference", "type", "sine"), InvalidValueError, "reference.type", "received 'sine'"),
    (_set("input_disturbance", "amplitudes", [0.05, True]), InvalidTypeError,
     "input_disturbance.amplitudes[1]", "received bool True"),
    (_set("noise", {"type": "sum", "terms": [0.1, {"type": "step", "time": 1.0}]}),
     InvalidValueError, "noise.terms[1].after", "missing required key"),
    (_set("noise", "loud"), InvalidTypeError, "noise", "a number or a signal table"),
    (_set("simulation", "dt", -1e-3), InvalidValueError, "simulation.dt", "a finite number > 0"),
    (_set("simulation", "dt", 0.5), InvalidValueError, "simulation.dt", "a step of at most 0.02 s"),
    (_set("simulation", "method", "rk45"), InvalidValueError, "simulation.method", "'euler', 'rk4'"),
    (_set("simulation", "record_points", 1.5), InvalidTypeError, "simulation.record_points",
     "an integer"),
    (_delete("simulation", "t_final"), InvalidValueError, "simulation.t_final",
     "missing required key"),
    (_set("theta0", [0.0]), InvalidValueError, "theta0", "2 finite values (K[0], k_r)"),
    (_set("x0", [0.0, math.nan]), InvalidValueError, "x0[1]", "a finite number"),
    (_set("sensor", {"dynamics": [{"type": "lag", "tau": 0.01}]}), InvalidValueError,
     "sensor", "no sensor dynamics with state feedback"),
    (_set("requirements", "pm_min_deg", "45"), InvalidTypeError, "requirements.pm_min_deg",
     "received str '45'"),
    (_set("requirements", "pm_min", 45.0), InvalidValueError, "requirements.pm_min",
     "unknown requirement: expected one of pm_min_deg, gm_min_db, "),
    (_set("requirements", "pm_min_deg", 450), InvalidValueError, "requirements.pm_min_deg",
     "expected a phase margin in (0, 180) degrees, received 450"),
    (_set("requirements", "saturation_max", -0.1), InvalidValueError,
     "requirements.saturation_max", "expected a fraction of time in [0, 1], received -0.1"),
    (_delete("plant"), InvalidValueError, "plant", "missing required key"),
    (_set("name", 3), InvalidTypeError, "name", "expected a string"),
]


@pytest.mark.parametrize("mutate, error, path, fragment", BAD,
                         ids=[f"{i}-{case[2]}" for i, case in enumerate(BAD)])
def test_bad_input_names_the_key(base, mutate, error, path, fragment):
    """Each bad value raises the right class; the message starts with its dotted key path."""
    mutate(base)
    with pytest.raises(error) as caught:
        parse_scenario(base)
    message = str(caught.value)
    assert message.startswith(f"{path}: "), message
    assert fragment in message, message


def test_unknown_top_level_key_names_the_file(base, tmp_path):
    """An unknown top-level key is refused, naming the file and listing the allowed keys."""
    path = tmp_path / "scenario.toml"
    path.write_text("plnt = 1\n" + ROBUSTIFIED.read_text())
    with pytest.raises(InvalidValueError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: unknown top-level key 'plnt' (expected one of: ")
    assert "plant" in message and "reference_model" in message
    base["plnt"] = 1
    with pytest.raises(InvalidValueError, match=r"^<dict>: unknown top-level key 'plnt'"):
        parse_scenario(base)


def test_toml_syntax_error_names_file_and_line(tmp_path):
    """Invalid TOML becomes an InvalidValueError naming the file and the line."""
    path = tmp_path / "scenario.toml"
    path.write_text('name = "x"\n[simulation]\nt_final = \n')
    with pytest.raises(InvalidValueError) as caught:
        load_scenario(path)
    assert str(caught.value).startswith(f"{path}: invalid TOML at line 3")
    path.write_text('name = "x"\ntheta0 = [1.0,\n2.0')  # runs off the end
    with pytest.raises(InvalidValueError, match=r"invalid TOML at line 3 \(the end of the file\)"):
        load_scenario(path)


def test_missing_file_and_non_table_input(tmp_path):
    """A missing file, a directory or a non-mapping are clear errors, not tracebacks."""
    with pytest.raises(InvalidValueError, match=r"nothing\.toml: no such scenario file$"):
        load_scenario(tmp_path / "nothing.toml")
    with pytest.raises(InvalidValueError, match="received a directory"):
        load_scenario(tmp_path)
    with pytest.raises(InvalidTypeError, match=r"^<dict>: expected a table"):
        parse_scenario([1, 2])


def test_a_file_that_is_not_utf8_names_its_line(tmp_path):
    """Bytes that are not UTF-8 are refused like a TOML error: the file name and the line."""
    path = tmp_path / "scenario.toml"
    path.write_bytes(b'name = "x"\ndescription = "\xff"\n')
    with pytest.raises(InvalidValueError) as caught:
        load_scenario(path)
    assert str(caught.value) == f"{path}: invalid TOML at line 2: the file is not UTF-8 text"
