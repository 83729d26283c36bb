"""TOML scenarios: one file describes an adaptive loop, how to simulate it and what to require.

This module owns the scenario schema (its reference is ``docs/scenario.md``), its validation
and its translation into the engine's objects (``AdaptiveLoop`` and its parts). Every error
names the offending key by its dotted path (``law.modifications[1].sigma: expected ...``):
the schema checks keys and types here, the engine's constructors check the values, and
their messages (which name their own field) are re-raised with the path in front.

* :func:`load_scenario` reads a ``.toml`` file; :func:`parse_scenario` takes the mapping.
* :class:`Scenario` holds the loop, the :class:`SimulationSettings`, a name, a description
  and the free ``[requirements]`` table; ``Scenario.simulate()`` runs it.

A plant whose ``B`` has several columns makes a multi-input scenario (a
:class:`~raclab.loops.MultiInputLoop`: state feedback, or with the plant's ``C`` and
``[controller] type = "observer"`` output feedback on an observer; one actuator and one
input disturbance per input, k commands).
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from ._toml import read_toml
from ._validate import integer, real_number
from ._values import ValueEquality
from .errors import InvalidValueError, RaclabError, invalid_type, invalid_value
from .laws import (BoxProjection, DeadZone, EModification, GradientLaw, NormBallProjection,
                   Normalization, RateLimit, SigmaModification, SwitchingSigma)
from .loops import (REGRESSOR_TERMS, Actuator, AdaptiveLoop, FirstOrderLag, MultiInputLoop,
                    MultiInputPlant, MultiInputReferenceModel, OutputFeedback, OutputObserver,
                    Plant, lavretsky_wise_observer,
                    ReferenceModel, Regressor, SecondOrderMode, Sensor, StateFeedback,
                    StateSpaceDynamics, TransportDelay)
from .requirements import checked as checked_requirements
from .signals import (BandLimitedNoise, Constant, Sampled, Signal, Sinusoids, SquareWave, Step,
                      Sum)
from .simulate import (MAX_STEP_SCENARIOS, SimResult, check_fits_run, check_sample_period,
                       check_step, simulate as _simulate, step_count)

__all__ = ["Scenario", "SimulationSettings", "load_scenario", "parse_scenario",
           "SIGNAL_TYPES", "MODIFICATION_TYPES", "DYNAMICS_TYPES", "CONTROLLER_TYPES"]

METHODS = ("euler", "rk4")


# -- the settings and the scenario -----------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SimulationSettings(ValueEquality):
    """How a scenario is simulated: the arguments of :func:`raclab.simulate.simulate`.

    Parameters
    ----------
    t_final, dt : float
        Horizon and fixed step in seconds (t_final/dt steps: :func:`raclab.simulate.step_count`).
    method : str
        ``"euler"`` (the spec's forward Euler) or ``"rk4"``.
    record_points : int
        About how many samples the decimated trace keeps.
    divergence_bound : float
        A state beyond this magnitude marks the run diverged.

    Raises
    ------
    InvalidTypeError
        A setting of the wrong type.
    InvalidValueError
        A value out of range, or dt longer than t_final.
    """

    t_final: float
    dt: float
    method: str = "euler"
    record_points: int = 2000
    divergence_bound: float = 1e6

    def __post_init__(self):
        for name in ("t_final", "dt", "divergence_bound"):
            object.__setattr__(self, name, real_number(name, getattr(self, name), lambda v: v > 0,
                                                       "a finite number > 0"))
        if self.dt > self.t_final:
            raise invalid_value("dt", f"a step no longer than t_final ({self.t_final:g} s)", self.dt)
        if self.t_final / self.dt > MAX_STEP_SCENARIOS:  # inf for dt = 5e-324: refused here
            least = self.t_final / MAX_STEP_SCENARIOS
            raise invalid_value("dt", f"at most {MAX_STEP_SCENARIOS:.0e} steps over t_final = "
                                f"{self.t_final:g} s (dt >= {least:.3g} s, or a shorter "
                                "t_final)", self.dt)
        if not isinstance(self.method, str):
            raise invalid_type("method", "'euler' or 'rk4'", self.method)
        if self.method not in METHODS:
            raise invalid_value("method", "'euler' or 'rk4'", self.method)
        object.__setattr__(self, "record_points",
                           integer("record_points", self.record_points, 1, "an integer >= 1"))

    @property
    def steps(self) -> int:
        """The number of steps a run takes."""
        return step_count(self.t_final, self.dt)

    def simulate(self, loop, *, theta_bar=None) -> SimResult:
        """Run ``loop`` (or a batch of loops) with these settings (see
        :func:`raclab.simulate.simulate`).

        Parameters
        ----------
        loop : AdaptiveLoop or sequence of AdaptiveLoop
            The loop, or loops of one structure.
        theta_bar : array_like, optional
            θ̄ of the controller-variation term δu (θ̂(0) by default).

        Returns
        -------
        SimResult

        Raises
        ------
        InvalidTypeError, InvalidValueError
            As :func:`raclab.simulate.simulate` does.
        """
        return _simulate(loop, t_final=self.t_final, dt=self.dt, method=self.method,
                         record_points=self.record_points,
                         divergence_bound=self.divergence_bound, theta_bar=theta_bar)

    def to_dict(self) -> dict:
        return {"t_final": self.t_final, "dt": self.dt, "method": self.method,
                "record_points": self.record_points, "divergence_bound": self.divergence_bound}


@dataclass(frozen=True, eq=False)
class Scenario(ValueEquality):
    """A loop, how to simulate it, and the requirements the analysis will hold it to.

    Attributes
    ----------
    loop : AdaptiveLoop or MultiInputLoop
    simulation : SimulationSettings
    name, description : str
    requirements : dict of str to float
        The ``[requirements]`` table (e.g. ``pm_min_deg``, ``gm_min_db``, ``rho_max``), kept
        for the analysis workflow; every key must be a requirement of
        :data:`raclab.requirements.REGISTRY` and every bound in its range.
    source : str
        Where the scenario came from: the file path, or ``"<dict>"``.

    Raises
    ------
    InvalidTypeError
        A field of the wrong type (a loop that is not an AdaptiveLoop, ...).
    InvalidValueError
        An unknown requirement or a bound out of its range.
    """

    loop: AdaptiveLoop
    simulation: SimulationSettings
    name: str = "scenario"
    description: str = ""
    requirements: dict = field(default_factory=dict)
    source: str = "<dict>"

    def __post_init__(self):
        if not isinstance(self.loop, (AdaptiveLoop, MultiInputLoop)):
            raise invalid_type("loop", "a raclab AdaptiveLoop or MultiInputLoop", self.loop)
        if not isinstance(self.simulation, SimulationSettings):
            raise invalid_type("simulation", "a raclab SimulationSettings", self.simulation)
        for name in ("name", "description", "source"):
            if not isinstance(getattr(self, name), str):
                raise invalid_type(name, "a string", getattr(self, name))
        object.__setattr__(self, "requirements", checked_requirements(self.requirements))

    def simulate(self, *, theta_bar=None) -> SimResult:
        """Run the loop with the scenario's settings (see :func:`raclab.simulate.simulate`)."""
        return self.simulation.simulate(self.loop, theta_bar=theta_bar)


# -- entry points ----------------------------------------------------------------------------
def load_scenario(path) -> Scenario:
    """Read and validate a TOML scenario file.

    Raises
    ------
    InvalidValueError
        The file is missing or unreadable, is not valid TOML (the message names the file and
        the line), or describes an invalid scenario (the message starts with the dotted key).
    InvalidTypeError
        A key has a value of the wrong type.
    """
    return parse_scenario(read_toml(path, "scenario"), source=str(path))


def parse_scenario(mapping, source: str = "<dict>", *, sections: dict | None = None) -> Scenario:
    """Validate a scenario given as a mapping (the parsed TOML) and build it.

    ``source`` names the origin in messages about the top level, and gives the default
    ``name`` (the file name without its extension) when the scenario has none.
    ``sections``, a dict kept across calls (a sweep's chunk), holds the parts already built:
    a table that is the very object of an earlier call is taken as unchanged, without
    being compared, and its part reused (the sweep shares the tables it does not sweep, and
    one table for equal swept values), so scenarios that differ in a few swept values
    parse the rest once. Do not modify a table in place between calls that share
    ``sections``.

    Parameters
    ----------
    mapping : Mapping
        The scenario's tables (``docs/scenario.md``).
    source : str, optional
        Where it came from (a file name), for messages and the default name.
    sections : dict, optional
        The memo of parts already built, shared by the calls of one sweep chunk.

    Returns
    -------
    Scenario

    Raises
    ------
    InvalidValueError
        An unknown or missing key, or an unusable value; the message starts with the key's
        dotted path.
    InvalidTypeError
        A value of the wrong type, likewise.
    """
    if not isinstance(source, str):
        raise invalid_type("source", "a string", source)
    if not isinstance(mapping, Mapping):
        raise invalid_type(source, "a table (mapping) of scenario keys", mapping)
    _check_keys("", mapping, _TOP_REQUIRED, _TOP_OPTIONAL, "a scenario", source=source)

    name = _string("name", mapping["name"]) if "name" in mapping else _default_name(source)
    if not name.strip():
        raise invalid_value("name", "a non-empty string", name)
    description = _string("description", mapping.get("description", ""))
    def part(parse, key, value, *context):
        """``parse(key, value, *context)``, or the part built from this very table before."""
        if sections is None:
            return parse(key, value, *context)
        index = (key, id(value), tuple(id(c) for c in context))
        same = sections.get(index)
        if same is not None and same[0] is value:  # kept alive with it: its id is not reused
            return same[1]
        sections[index] = (value, parse(key, value, *context))
        return sections[index][1]

    settings = part(_simulation, "simulation", mapping["simulation"])
    plant = part(_plant, "plant", mapping["plant"])
    if isinstance(plant, MultiInputPlant):
        loop = _multi_input_loop(mapping, plant, part)
        return _scenario(loop, settings, name, description, mapping, part, source)
    reference_model = part(_reference_model, "reference_model", mapping["reference_model"])
    controller = part(_controller, "controller", mapping["controller"], plant)
    sampling = _sampling("controller", mapping["controller"])
    law, law_paths = part(_law, "law", mapping["law"])
    actuator = part(_actuator, "actuator", mapping.get("actuator", {}))
    sensor = part(_sensor, "sensor", mapping.get("sensor", {}))
    signals = {key: part(_signal, key, mapping[key]) for key in _SIGNAL_KEYS if key in mapping}
    initial = {key: _vector(key, mapping[key]) for key in ("theta0", "x0") if key in mapping}
    # AdaptiveLoop checks the parts against each other; its field names become key paths
    loop = _build("", AdaptiveLoop, plant=plant, reference_model=reference_model,
                  controller=controller, law=law, actuator=actuator, sensor=sensor,
                  **signals, **initial, **sampling,
                  rename={"gamma": "law.gamma", "sample_period_s": "controller.sample_period_s",
                          **law_paths})
    return _scenario(loop, settings, name, description, mapping, part, source)


def _scenario(loop, settings, name, description, mapping, part, source) -> Scenario:
    # refuse at load time a step the simulator would refuse (too long for the fastest mode)
    check_step(loop, settings.dt, settings.method, "simulation.dt")
    # and a sampling period that is not a whole number of steps
    check_sample_period(loop, settings.dt, "controller.sample_period_s")
    check_fits_run(loop, settings.steps * settings.dt)
    requirements = dict(part(_requirements_table, "requirements", mapping.get("requirements", {})))
    return Scenario(loop=loop, simulation=settings, name=name, description=description,
                    requirements=requirements, source=source)


# keys a multi-input scenario cannot have: its controller is continuous (its sensors are per
# measurement, [[sensor]])
_SINGLE_INPUT_ONLY = ("output_disturbance", "noise")
# the observer of [controller] type = "observer": its gains, or their Lavretsky-Wise design
_OBSERVER_GAINS, _OBSERVER_DESIGN = ("L", "E"), ("nu", "q0", "r0", "eta")


def _multi_input_loop(mapping, plant: MultiInputPlant, part) -> MultiInputLoop:
    """The loop of a multi-input scenario (its plant's B has several columns)."""
    m = plant.inputs
    for key in _SINGLE_INPUT_ONLY:
        if key in mapping:
            raise invalid_value(key, f"none in a multi-input scenario (plant.B has {m} "
                                "columns: its measurements' sensors are [[sensor]] tables)",
                                f"a '{key}' key")
    reference_model = part(_multi_input_reference_model, "reference_model", mapping["reference_model"])
    controller = _table("controller", mapping["controller"], "[controller]")
    _check_keys("controller", controller, ("type",), ("regressor", "linear_map")
                + _OBSERVER_GAINS + _OBSERVER_DESIGN, "the [controller] of a multi-input scenario")
    kind = _choice("controller.type", controller["type"], ("state", "observer"))
    observer = None
    if kind == "observer":
        observer = _observer("controller", controller, plant)
    elif plant.C is not None:
        raise invalid_value("controller.type", f'"observer" (plant.C: the plant measures '
                            f"{plant.outputs} outputs, not its state)", kind)
    else:
        for key in _OBSERVER_GAINS + _OBSERVER_DESIGN:
            if key in controller:
                raise invalid_value(f"controller.{key}", 'none for type = "state" (an '
                                    'observer\'s key: type = "observer")', f"a '{key}' key")
    regressor = _regressor("controller", controller) if (
        "regressor" in controller or "linear_map" in controller) else plant.regressor
    law, law_paths = part(_law, "law", mapping["law"])
    actuators, sensors = (_per_channel_tables(mapping, key, parse, part)
                          for key, parse in (("actuator", _actuator), ("sensor", _sensor)))
    signals = {}
    for key, name in (("reference", "references"), ("input_disturbance", "input_disturbances")):
        if key in mapping:
            value = mapping[key]
            signals[name] = tuple(_signal(f"{key}[{j}]", v) for j, v in enumerate(value)) \
                if isinstance(value, (list, tuple)) else _signal(key, value)
    initial = {}
    if "theta0" in mapping:
        initial["theta0"] = _array("theta0", mapping["theta0"])
    if "x0" in mapping:
        initial["x0"] = _vector("x0", mapping["x0"])
    return _build("", MultiInputLoop, plant=plant, reference_model=reference_model, law=law,
                  regressor=regressor, actuators=actuators, sensors=sensors, observer=observer,
                  **signals, **initial,
                  rename={"gamma": "law.gamma", "references": "reference",
                          "input_disturbances": "input_disturbance", "actuators": "actuator",
                          "sensors": "sensor", "observer.gain": "controller.L",
                          "observer.error_gain": "controller.E", **law_paths})


def _observer(path, table, plant: MultiInputPlant) -> OutputObserver:
    """The observer of ``[controller] type = "observer"``: L and E, or ν (and Q_0, R_0, η)
    of the Lavretsky-Wise design."""
    given = [key for key in _OBSERVER_GAINS if key in table]
    design = [key for key in _OBSERVER_DESIGN if key in table]
    if given and design:
        raise invalid_value(_join(path, design[0]), "none beside L and E (the gains are given, "
                            "or designed from nu)", f"a '{design[0]}' key")
    if given:
        _check_keys(path, {k: table[k] for k in given}, _OBSERVER_GAINS, (),
                    "an observer given by its gains")
        return _build(path, OutputObserver, _matrix(_join(path, "L"), table["L"]),
                      _matrix(_join(path, "E"), table["E"]),
                      rename={"observer.gain": "L", "observer.error_gain": "E"})
    _check_keys(path, {k: table[k] for k in design}, ("nu",), _OBSERVER_DESIGN[1:],
                "an observer designed by lavretsky_wise_observer")
    kwargs = {key: _matrix(_join(path, key), table[key]) for key in ("q0", "r0") if key in table}
    if "eta" in table:
        kwargs["eta"] = _number(_join(path, "eta"), table["eta"])
    # its errors name the plant (top level) or a design key (of the [controller])
    return _build("", lavretsky_wise_observer, plant, nu=_number(_join(path, "nu"), table["nu"]),
                  **kwargs, rename={key: _join(path, key) for key in _OBSERVER_DESIGN})


def _per_channel_tables(mapping, key: str, parse, part):
    """``[key]`` (one table for every channel) or ``[[key]]`` (one per channel)."""
    value = mapping.get(key, {})
    if isinstance(value, Mapping):
        return part(parse, key, value)
    return tuple(parse(f"{key}[{j}]", table) for j, table in enumerate(_list(key, value)))


def _list(path, value) -> list:
    if not isinstance(value, (list, tuple)):
        raise invalid_type(path, "a table, or an array of tables (one per input)", value)
    return list(value)


def _requirements_table(path, value):
    return checked_requirements(_table(path, value, "[requirements]"), path)


# -- the schema ------------------------------------------------------------------------------
_SIGNAL_KEYS = ("reference", "input_disturbance", "output_disturbance", "noise")
_TOP_REQUIRED = ("simulation", "plant", "reference_model", "controller", "law", "reference")
_TOP_OPTIONAL = ("name", "description", "theta0", "x0", "actuator", "sensor",
                 "input_disturbance", "output_disturbance", "noise", "requirements")

CONTROLLER_TYPES = ("state", "output")


def _simulation(path, value) -> SimulationSettings:
    table = _table(path, value, "[simulation]")
    _check_keys(path, table, ("t_final", "dt"), ("method", "record_points", "divergence_bound"),
                "[simulation]")
    kwargs = {"t_final": _number(f"{path}.t_final", table["t_final"]),
              "dt": _number(f"{path}.dt", table["dt"])}
    if "method" in table:
        kwargs["method"] = _choice(f"{path}.method", table["method"], METHODS)
    if "record_points" in table:
        kwargs["record_points"] = _integer(f"{path}.record_points", table["record_points"])
    if "divergence_bound" in table:
        kwargs["divergence_bound"] = _number(f"{path}.divergence_bound", table["divergence_bound"])
    return _build(path, SimulationSettings, **kwargs)


def _plant(path, value) -> Plant:
    table = _table(path, value, "[plant]")
    parametric = "A0" in table or "A_terms" in table
    if parametric and "A" in table:
        raise InvalidValueError(f"{path}: expected either A (the direct form) or A0 with A_terms "
                                "(the parametric form), received both")
    if parametric:
        _check_keys(path, table, ("A0", "A_terms", "theta_star", "B"),
                    ("C", "input_effectiveness"), "a parametric [plant]")
        terms = table["A_terms"]
        if not isinstance(terms, (list, tuple)):
            raise invalid_type(f"{path}.A_terms", "an array of matrices", terms)
        plant = _build(path, Plant.from_parametric,
                       _matrix(f"{path}.A0", table["A0"]),
                       [_matrix(f"{path}.A_terms[{i}]", term) for i, term in enumerate(terms)],
                       _vector(f"{path}.theta_star", table["theta_star"]),
                       _column(f"{path}.B", table["B"]),
                       _matrix(f"{path}.C", table["C"]) if "C" in table else None)
        if "input_effectiveness" in table:
            plant = _build(path, replace, plant, input_effectiveness=_number(
                f"{path}.input_effectiveness", table["input_effectiveness"]))
        return plant
    B = _array(f"{path}.B", table["B"]) if "B" in table else None
    if isinstance(B, list) and B and isinstance(B[0], list) and len(B[0]) > 1:
        return _multi_input_plant(path, table)
    _check_keys(path, table, ("A", "B"),
                ("C", "input_effectiveness", "regressor", "linear_map", "theta_star"), "[plant]")
    regressor = _regressor(path, table)
    return _build(path, Plant, _matrix(f"{path}.A", table["A"]), _column(f"{path}.B", table["B"]),
                  _matrix(f"{path}.C", table["C"]) if "C" in table else None,
                  input_effectiveness=_number(f"{path}.input_effectiveness",
                                              table.get("input_effectiveness", 1.0)),
                  regressor=regressor,
                  theta_star=_vector(f"{path}.theta_star", table.get("theta_star", [])))


def _multi_input_plant(path, table) -> MultiInputPlant:
    """A plant whose B has several columns (one per input)."""
    _check_keys(path, table, ("A", "B"), ("input_effectiveness", "regressor", "linear_map",
                                          "theta_star", "command_input", "C"),
                "a multi-input [plant] (B with several columns)")
    kwargs = {}
    if "input_effectiveness" in table:
        kwargs["input_effectiveness"] = _vector(f"{path}.input_effectiveness",
                                                table["input_effectiveness"])
    if "theta_star" in table:
        kwargs["theta_star"] = _matrix(f"{path}.theta_star", table["theta_star"])
    if "command_input" in table:
        kwargs["command_input"] = _columns(f"{path}.command_input", table["command_input"])
    if "C" in table:
        kwargs["C"] = _matrix(f"{path}.C", table["C"])
    return _build(path, MultiInputPlant, _matrix(f"{path}.A", table["A"]),
                  _matrix(f"{path}.B", table["B"]), regressor=_regressor(path, table), **kwargs)


def _multi_input_reference_model(path, value) -> MultiInputReferenceModel:
    table = _table(path, value, "[reference_model]")
    _check_keys(path, table, ("A", "B"), (), "the [reference_model] of a multi-input scenario")
    return _build(path, MultiInputReferenceModel, _matrix(f"{path}.A", table["A"]),
                  _columns(f"{path}.B", table["B"]), rename={"A_m": "A", "B_m": "B"})


def _columns(path, value):
    """An n×k matrix; a flat array is one column (one number per state)."""
    array = _array(path, value)
    if isinstance(array, float):
        return [[array]]
    return array if array and isinstance(array[0], list) else [[v] for v in array]


def _regressor(path, table) -> Regressor:
    """The ``regressor`` (list of terms) and ``linear_map`` keys of a table."""
    terms = table.get("regressor", [])
    if isinstance(terms, str):
        terms = [terms]
    if not isinstance(terms, (list, tuple)):
        raise invalid_type(f"{path}.regressor", "an array of term names", terms)
    names = tuple(_choice(f"{path}.regressor[{i}]", term, tuple(REGRESSOR_TERMS))
                  for i, term in enumerate(terms))
    linear_map = _matrix(f"{path}.linear_map", table["linear_map"]) if "linear_map" in table else None
    return _build(path, Regressor, names, linear_map, rename={"terms": "regressor"})


def _reference_model(path, value) -> ReferenceModel:
    table = _table(path, value, "[reference_model]")
    _check_keys(path, table, ("A", "B"), ("C",), "[reference_model]")
    return _build(path, ReferenceModel, _matrix(f"{path}.A", table["A"]),
                  _column(f"{path}.B", table["B"]),
                  _matrix(f"{path}.C", table["C"]) if "C" in table else None,
                  rename={"A_m": "A", "B_m": "B", "C_m": "C"})


def _controller(path, value, plant: Plant):
    table = _table(path, value, "[controller]")
    if "type" not in table:
        raise InvalidValueError(f"{path}.type: missing required key (expected one of: "
                                f"{_quoted(CONTROLLER_TYPES)})")
    kind = _choice(f"{path}.type", table["type"], CONTROLLER_TYPES)
    if kind == "output":
        _check_keys(path, table, ("type",), ("sample_period_s",), "an 'output' [controller]")
        return OutputFeedback()
    _check_keys(path, table, ("type",), ("regressor", "linear_map", "sample_period_s"),
                "a 'state' [controller]")
    if "regressor" not in table and "linear_map" not in table:
        return StateFeedback(plant.regressor)  # cancel the plant's matched uncertainty
    return StateFeedback(_regressor(path, table))


def _sampling(path, table) -> dict:
    """``sample_period_s`` of the [controller] table as AdaptiveLoop's keyword (none: continuous)."""
    if "sample_period_s" not in table:
        return {}
    where = f"{path}.sample_period_s"
    period = _number(where, table["sample_period_s"])
    if period <= 0:
        raise invalid_value(where, "a sampling period > 0 s (leave the key out for a continuous "
                            "controller)", period)
    return {"sample_period_s": period}


def _law(path, value) -> tuple[GradientLaw, dict]:
    """The law, and the key path of each modification by class name (for later messages)."""
    table = _table(path, value, "[law]")
    _check_keys(path, table, ("gamma",), ("error", "Q", "modifications"), "[law]")
    mods = table.get("modifications", [])
    if not isinstance(mods, (list, tuple)):
        raise invalid_type(f"{path}.modifications", "an array of tables ([[law.modifications]])",
                           mods)
    built, seen, paths = [], {}, {}
    for i, entry in enumerate(mods):
        where = f"{path}.modifications[{i}]"
        kind, modification = _typed(where, entry, _MODIFICATIONS, "law modification")
        if kind in seen:
            raise invalid_value(f"{where}.type", f"at most one modification of each type "
                                f"('{kind}' is already {seen[kind]})", kind)
        seen[kind] = where
        paths[type(modification).__name__] = where
        built.append(modification)
    kwargs = {"gamma": _array(f"{path}.gamma", table["gamma"]), "modifications": tuple(built)}
    if "error" in table:
        kwargs["error"] = _choice(f"{path}.error", table["error"], ("output", "lyapunov"))
    if "Q" in table:
        kwargs["Q"] = _matrix(f"{path}.Q", table["Q"])
    return _build(path, GradientLaw, **kwargs), paths


def _actuator(path, value) -> Actuator:
    table = _table(path, value, "[actuator]")
    _check_keys(path, table, (), ("u_max", "rate_limit", "dynamics"), "[actuator]")
    kwargs = {key: _number(f"{path}.{key}", table[key], allow_inf=True)
              for key in ("u_max", "rate_limit") if key in table}
    return _build(path, Actuator, _dynamics(path, table), **kwargs)


def _sensor(path, value) -> Sensor:
    table = _table(path, value, "[sensor]")
    _check_keys(path, table, (), ("dynamics",), "[sensor]")
    return _build(path, Sensor, _dynamics(path, table))


def _dynamics(path, table) -> tuple:
    elements = table.get("dynamics", [])
    if not isinstance(elements, (list, tuple)):
        raise invalid_type(f"{path}.dynamics", f"an array of tables ([[{path}.dynamics]])", elements)
    return tuple(_typed(f"{path}.dynamics[{i}]", element, _DYNAMICS, f"{path} element")[1]
                 for i, element in enumerate(elements))


_MAX_SIGNAL_DEPTH = 32  # sums of sums: deeper nesting is a mistake, not a signal


def _signal(path, value) -> Signal:
    """A signal table with a ``type``, or a bare number (a constant)."""
    if path.count(".terms[") > _MAX_SIGNAL_DEPTH:
        raise invalid_value(path.split(".terms[")[0], f"signals nested at most "
                            f"{_MAX_SIGNAL_DEPTH} deep (sums of sums)", "deeper nesting")
    if _is_number(value):
        return Constant(_number(path, value))
    if not isinstance(value, Mapping):
        raise invalid_type(path, "a number or a signal table with a type", value)
    return _typed(path, value, _SIGNALS, "signal")[1]


def _signal_terms(path, value) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise invalid_type(path, "an array of signals", value)
    if not value:
        raise invalid_value(path, "at least one signal", value)
    return tuple(_signal(f"{path}[{i}]", term) for i, term in enumerate(value))


# -- typed tables: {type: (class, required converters, optional converters)} -----------------
def _num(path, value):
    return _number(path, value)


def _num_or_inf(path, value):
    return _number(path, value, allow_inf=True)


def _bounds(path, value):
    """A box bound: one number for every parameter, or one per parameter (±inf allowed)."""
    if isinstance(value, (list, tuple)):
        return tuple(_number(f"{path}[{i}]", v, allow_inf=True) for i, v in enumerate(value))
    return _number(path, value, allow_inf=True)


def _str(path, value):
    return _string(path, value)


_MODIFICATIONS = {
    "sigma": (SigmaModification, {"sigma": _num}, {"convention": _str}),
    "switching_sigma": (SwitchingSigma, {"sigma0": _num, "M0": _num}, {}),
    "e_modification": (EModification, {"nu": _num}, {}),
    "dead_zone": (DeadZone, {"width": _num}, {}),
    "normalization": (Normalization, {}, {"kappa": _num}),
    "box_projection": (BoxProjection, {}, {"lower": _bounds, "upper": _bounds}),
    "norm_ball_projection": (NormBallProjection, {"theta_max": _num}, {"tolerance": _num}),
    "rate_limit": (RateLimit, {"max_rate": _num}, {}),
}
_DYNAMICS = {
    "lag": (FirstOrderLag, {"tau": _num}, {}),
    "second_order": (SecondOrderMode, {"wn": _num, "zeta": _num}, {}),
    "state_space": (StateSpaceDynamics, {"A": lambda p, v: _matrix(p, v),
                                         "B": lambda p, v: _column(p, v),
                                         "C": lambda p, v: _matrix(p, v)}, {"D": _num}),
    "delay": (TransportDelay, {"seconds": _num}, {}),
}
_SIGNALS = {
    "constant": (Constant, {"value": _num}, {}),
    "step": (Step, {"time": _num, "after": _num}, {"before": _num}),
    "sinusoids": (Sinusoids, {"amplitudes": lambda p, v: _vector(p, v),
                              "frequencies_rad_s": lambda p, v: _vector(p, v)},
                  {"offset": _num, "phases_rad": lambda p, v: _vector(p, v)}),
    "square": (SquareWave, {"amplitude": _num, "period_s": _num}, {"offset": _num}),
    "noise": (BandLimitedNoise, {"std": _num, "bandwidth_rad_s": _num},
              {"seed": lambda p, v: _integer(p, v)}),
    "sampled": (Sampled, {"times_s": lambda p, v: _vector(p, v),
                          "values": lambda p, v: _vector(p, v)}, {}),
    "sum": (Sum, {"terms": _signal_terms}, {}),
}

SIGNAL_TYPES = tuple(_SIGNALS)
MODIFICATION_TYPES = tuple(_MODIFICATIONS)
DYNAMICS_TYPES = tuple(_DYNAMICS)


def _typed(path, value, specs, what):
    """(type, object) of a table whose ``type`` key picks its class and its other keys."""
    table = _table(path, value, f"a {what} with a type")
    if "type" not in table:
        raise InvalidValueError(f"{path}.type: missing required key (expected one of: "
                                f"{_quoted(specs)})")
    kind = _choice(f"{path}.type", table["type"], tuple(specs))
    cls, required, optional = specs[kind]
    _check_keys(path, table, ("type", *required), tuple(optional), f"a '{kind}' {what}")
    converters = {**required, **optional}
    kwargs = {key: convert(f"{path}.{key}", table[key])
              for key, convert in converters.items() if key in table}
    return kind, _build(path, cls, **kwargs)


# -- checks of keys and types ----------------------------------------------------------------
def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _quoted(choices) -> str:
    return ", ".join(f"'{c}'" for c in choices)


def _table(path, value, what) -> Mapping:
    if not isinstance(value, Mapping):
        raise invalid_type(path, f"a table ({what})", value)
    return value


def _check_keys(path, table, required, optional, what, *, source=None) -> None:
    """Refuse unknown keys (listing the allowed ones) and missing required keys."""
    allowed = set(required) | set(optional)
    for key in table:
        if key not in allowed:
            listing = ", ".join(sorted(allowed))
            if path:
                raise InvalidValueError(f"{path}: unknown key {str(key)!r} (expected one of: "
                                        f"{listing})")
            raise InvalidValueError(f"{source}: unknown top-level key {str(key)!r} (expected "
                                    f"one of: {listing})")
    for key in required:
        if key not in table:
            raise InvalidValueError(f"{_join(path, key)}: missing required key ({what} needs "
                                    f"{', '.join(required)})")


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _number(path, value, *, allow_inf: bool = False) -> float:
    return real_number(path, value, expected="a number (not nan)" if allow_inf else
                       "a finite number", finite=not allow_inf)


def _integer(path, value) -> int:
    return integer(path, value)


def _string(path, value) -> str:
    if not isinstance(value, str):
        raise invalid_type(path, "a string", value)
    return value


def _choice(path, value, choices) -> str:
    if not isinstance(value, str):
        raise invalid_type(path, f"one of {_quoted(choices)}", value)
    if value not in choices:
        raise invalid_value(path, f"one of {_quoted(choices)}", value)
    return value


def _vector(path, value) -> tuple:
    """A list of finite numbers; a bare number is a list of one."""
    if _is_number(value):
        return (_number(path, value),)
    if not isinstance(value, (list, tuple)):
        raise invalid_type(path, "an array of numbers", value)
    return tuple(_number(f"{path}[{i}]", v) for i, v in enumerate(value))


def _array(path, value):
    """A number, an array of numbers, an array of rows of numbers (a matrix), or an array of
    such matrices of one shape.

    Returned as plain floats and lists, so that engine messages show readable values.
    """
    if _is_number(value):
        return _number(path, value)
    if not isinstance(value, (list, tuple)):
        raise invalid_type(path, "a number, an array of numbers or an array of rows", value)
    if value and all(isinstance(row, (list, tuple)) and row and isinstance(row[0], (list, tuple))
                     for row in value):  # a stack of matrices (Γ_j, one per input)
        stack = [_array(f"{path}[{i}]", block) for i, block in enumerate(value)]
        shapes = sorted({(len(block), len(block[0])) for block in stack})
        if len(shapes) != 1:
            raise invalid_value(path, "matrices of one common shape", f"shapes {shapes}")
        return stack
    if value and all(isinstance(row, (list, tuple)) for row in value):
        rows = [[_number(f"{path}[{i}][{j}]", v) for j, v in enumerate(row)]
                for i, row in enumerate(value)]
        lengths = [len(row) for row in rows]
        if len(set(lengths)) != 1 or lengths[0] == 0:
            raise invalid_value(path, "rows of one common, non-zero length",
                                f"rows of lengths {lengths}")
        return rows
    return [_number(f"{path}[{i}]", v) for i, v in enumerate(value)]


def _matrix(path, value):
    """A matrix: an array of rows; a single row may be written flat, a 1×1 as a number."""
    array = _array(path, value)
    if isinstance(array, float):
        return [[array]]
    if array and not isinstance(array[0], list):
        return [array]
    if not array:
        raise invalid_value(path, "a non-empty matrix", value)
    return array


def _column(path, value):
    """An input vector: one number per state (or a column written as rows of one)."""
    array = _array(path, value)
    if isinstance(array, float):
        return [array]
    if array and isinstance(array[0], list):
        if len(array[0]) != 1:
            raise invalid_value(path, "a column: an array of numbers, one per state",
                                f"a {len(array)}x{len(array[0])} matrix")
        return [row[0] for row in array]
    return array


# -- engine errors with the key path in front -----------------------------------------------
def _build(path, factory, *args, rename=None, **kwargs):
    """Call an engine constructor; its errors (``field: expected ...``) get ``path.`` in front."""
    try:
        return factory(*args, **kwargs)
    except RaclabError as error:
        raise _located(error, path, rename or {}) from None
    except (TypeError, ValueError) as error:  # numpy refusing a shape the schema let through
        raise InvalidValueError(f"{path or 'scenario'}: {error}") from None


def _located(error: RaclabError, path: str, rename: dict) -> RaclabError:
    """The constructor's error about its argument, as an error about the file's key."""
    if error.field is None:
        return error.relocated(path) if path else error
    head, bracket, index = error.field.partition("[")  # sensors[1] -> sensor[1]
    return error.relocated(_join(path, rename.get(error.field, rename.get(head, head) + bracket + index)))


def _default_name(source: str) -> str:
    return "scenario" if source.startswith("<") else Path(source).stem
