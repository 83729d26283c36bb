"""Scalar arguments (raclab._validate): any real or integral number, numpy's included; a
wrong type is an InvalidTypeError, a wrong value an InvalidValueError, both naming the field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from raclab._validate import integer, real_number
from raclab.benchmarks.actuator_poles import adaptive_loop
from raclab.errors import InvalidTypeError, InvalidValueError
from raclab.laws import NormBallProjection, SigmaModification
from raclab.loops import Actuator, FirstOrderLag, SecondOrderMode, TransportDelay
from raclab.simulate import simulate


@pytest.mark.parametrize("value", [2, 2.0, np.int64(2), np.float32(2.0), np.float64(2.0)])
def test_every_kind_of_real_number_is_taken_as_a_float(value):
    assert real_number("x", value) == 2.0 and type(real_number("x", value)) is float


@pytest.mark.parametrize("value", [True, np.bool_(False), "2", None, 2j, [2.0]])
def test_what_is_not_a_real_number_is_a_type_error_naming_the_field(value):
    with pytest.raises(InvalidTypeError, match="^x: expected a finite number"):
        real_number("x", value)


def test_values_are_checked_after_the_type():
    with pytest.raises(InvalidValueError, match="^x: expected a finite number > 0, received -1"):
        real_number("x", -1, lambda v: v > 0, "a finite number > 0")
    for bad in (math.nan, math.inf):
        with pytest.raises(InvalidValueError, match="^x:"):
            real_number("x", bad)
    assert real_number("x", math.inf, finite=False) == math.inf
    with pytest.raises(InvalidValueError, match="^x:"):
        real_number("x", math.nan, finite=False)  # NaN is never a value


def test_integers():
    assert integer("n", np.int32(3), 1) == 3 and type(integer("n", np.int32(3))) is int
    with pytest.raises(InvalidTypeError, match="^n:"):
        integer("n", 3.0)
    with pytest.raises(InvalidTypeError, match="^n:"):
        integer("n", True)
    with pytest.raises(InvalidValueError, match="^n: expected an integer >= 1, received 0"):
        integer("n", 0, 1, "an integer >= 1")


def test_numpy_scalars_are_accepted_where_python_numbers_are():
    """The cases of issue 14: np.int64 horizons and float32 limits and delays were refused
    by some constructors and taken by others; all are numbers now, with the same results."""
    loop = adaptive_loop()
    plain = simulate(loop, t_final=1, dt=5e-4, record_points=100)
    scalars = simulate(loop, t_final=np.int64(1), dt=np.float64(5e-4), record_points=np.int64(100))
    np.testing.assert_array_equal(plain.error_norm, scalars.error_norm)
    assert Actuator(u_max=np.float32(30)).u_max == 30.0
    assert TransportDelay(np.float32(0.125)).seconds == 0.125
    assert FirstOrderLag(np.float32(0.5)).tau == 0.5
    assert SecondOrderMode(np.int64(10), np.float32(0.5)).wn == 10.0
    assert SigmaModification(np.float32(0.25)).sigma == 0.25
    assert NormBallProjection(np.int64(2)).theta_max == 2.0


@pytest.mark.parametrize("build, field, error", [
    (lambda: Actuator(u_max="30"), "u_max", InvalidTypeError),
    (lambda: Actuator(rate_limit=0.0), "rate_limit", InvalidValueError),
    (lambda: TransportDelay(-0.1), "seconds", InvalidValueError),
    (lambda: FirstOrderLag(True), "tau", InvalidTypeError),
    (lambda: SigmaModification(-1.0), "sigma", InvalidValueError),
    (lambda: simulate(adaptive_loop(), t_final="1", dt=1e-3), "t_final", InvalidTypeError),
    (lambda: simulate(adaptive_loop(), t_final=1.0, dt=0.0), "dt", InvalidValueError),
    (lambda: simulate(adaptive_loop(), t_final=1.0, dt=1e-3, record_points=1.5), "record_points",
     InvalidTypeError),
])
def test_bad_scalars_name_their_field(build, field, error):
    with pytest.raises(error, match=f"^{field}: expected"):
        build()


def test_errors_carry_field_expected_and_received():
    """The parts of the message as attributes, relocated to a file's key by the scenario
    reader, and kept across processes (a Dask worker's error is pickled)."""
    import pickle

    from raclab.config import parse_scenario
    from raclab.errors import InvalidValueError
    from raclab.loops import FirstOrderLag

    with pytest.raises(InvalidValueError) as error:
        FirstOrderLag(-1.0)
    assert (error.value.field, error.value.received) == ("tau", -1.0)
    assert str(error.value) == f"tau: expected {error.value.expected}, received -1.0"
    copy = pickle.loads(pickle.dumps(error.value))
    assert (copy.field, copy.expected, copy.received, str(copy)) == (
        "tau", error.value.expected, -1.0, str(error.value))
    import tomllib
    from pathlib import Path
    example = Path(__file__).resolve().parents[1] / "examples" / "actuator_poles_robustified.toml"
    scenario = tomllib.loads(example.read_text())
    scenario["actuator"]["dynamics"][0]["tau"] = -1.0  # FirstOrderLag's error, about the key
    with pytest.raises(InvalidValueError) as error:
        parse_scenario(scenario)
    assert (error.value.field, error.value.received) == ("actuator.dynamics[0].tau", -1.0)
    assert str(error.value).startswith("actuator.dynamics[0].tau: expected a finite number > 0")
