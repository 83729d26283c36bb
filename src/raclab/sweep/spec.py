"""The sweep specification: a base loop, overrides of it, and the axes to sweep.

A sweep starts from the spec's actuator-poles benchmark or from a TOML scenario file
(:mod:`raclab.config`), changes some of its parameters for every run (``[base]``) and
sweeps others along axes. An axis is a grid (explicit ``values``; ``range`` with ``points``,
linear or ``log``; ``range`` with ``corners = true``) or sampled: every axis given
``samples`` is sampled jointly by one Latin hypercube (``[sampling] seed``). Grid axes
combine as a Cartesian product with the joint sample, so a sweep has
prod(grid sizes) × samples scenarios, numbered ``scenario_id`` = 0, 1, ... in a fixed order
(the first grid axis slowest, the sample index fastest).

For the benchmark, parameters are the keyword arguments of
:func:`raclab.benchmarks.actuator_poles.run` (``k_bounds`` split into ``k_lower`` and
``k_upper``) plus ``delay_s`` and ``sample_period_s``; for a scenario, a parameter is the dotted path of a key of
its TOML file, list entries by index: ``law.gamma``, ``actuator.dynamics.0.wn``,
``law.modifications.1.sigma``, ``simulation.dt``.

This module only describes and expands a sweep; :mod:`raclab.sweep.targets` runs it.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._toml import read_toml
from .._validate import integer
from .._values import ValueEquality, by_value
from ..errors import InvalidValueError, RaclabError, invalid_type, invalid_value
from ..requirements import checked as checked_requirements
from ..simulate import MAX_STEP_SCENARIOS

__all__ = ["Axis", "SweepSpec", "load_sweep", "parse_sweep", "BENCHMARK_PARAMETERS",
           "FROZEN_DEFAULTS"]

BENCHMARKS = ("actuator-poles",)

#: Benchmark parameters: name -> (default, test, what a valid value is).
BENCHMARK_PARAMETERS = {
    "a": (1.0, lambda v: True, "a real number"),
    "am": (2.0, lambda v: v > 0, "a stable reference model pole a_m > 0"),
    "bm": (2.0, lambda v: True, "a real number"),
    "tau1": (0.05, lambda v: v > 0, "a time constant > 0 s"),
    "tau2": (0.02, lambda v: v > 0, "a time constant > 0 s"),
    "dt": (5.0e-4, lambda v: v > 0, "a step > 0 s"),
    "t_final": (20.0, lambda v: v > 0, "a horizon > 0 s"),
    "gamma": (8.0, lambda v: v >= 0, "a gain >= 0"),
    "sigma": (0.15, lambda v: v >= 0, "a rate >= 0"),
    "k_lower": (0.0, lambda v: True, "a real number"),
    "k_upper": (10.0, lambda v: True, "a real number"),
    "u_max": (30.0, lambda v: v > 0, "a limit > 0"),
    "disturbance_amplitude": (0.05, lambda v: True, "a real number"),
    "disturbance_frequency_rad_s": (8.0, lambda v: v >= 0, "a frequency >= 0 rad/s"),
    "delay_s": (0.0, lambda v: v >= 0, "a delay >= 0 s"),
    "sample_period_s": (0.0, lambda v: v >= 0, "a sampling period >= 0 s (0: continuous)"),
}

#: Frozen analysis along each run: off by default for the benchmark (whose frozen loop
#: at the largest gain is always computed), on for a scenario; ``points`` instants per run.
#: ``refine``: recorded local worsts per figure located at the simulation's step (0: none).
FROZEN_DEFAULTS = {"points": 100, "refine": 1}
#: The most scenarios one sweep holds (its parameter table and digest are built at start).
MAX_SCENARIOS = 10 ** 7

_AXIS_KEYS = ("values", "range", "points", "samples", "corners", "log")
_TOP_KEYS = ("benchmark", "scenario", "name", "base", "axes", "sampling", "frozen",
             "requirements")
@dataclass(frozen=True, eq=False)
class Axis(ValueEquality):
    """One swept parameter: fixed ``values`` (a grid axis) or a sampled range.

    A sampled axis has ``values == ()`` and draws ``samples`` points from ``[low, high]``
    (uniform in log10 when ``log``).

    Parameters
    ----------
    name : str
        The parameter: a benchmark option, or a scenario key's dotted path.
    values : tuple, optional
        The grid values of a grid axis.
    low, high : float, optional
        The range of a sampled axis.
    samples : int, optional
        How many points a sampled axis draws (0: a grid axis).
    log : bool, optional
        Sample uniformly in log10.
    """

    name: str
    values: tuple = ()
    low: float = math.nan
    high: float = math.nan
    samples: int = 0
    log: bool = False

    @property
    def sampled(self) -> bool:
        return self.samples > 0

    def to_dict(self) -> dict:
        if self.sampled:
            return {"range": [self.low, self.high], "samples": self.samples, "log": self.log}
        return {"values": list(self.values)}


@dataclass(frozen=True, eq=False)
class SweepSpec(ValueEquality):
    """A validated sweep: what to run, never how (see :func:`raclab.sweep.run_sweep`).

    Attributes
    ----------
    benchmark : str or None
        ``"actuator-poles"``, or None for a scenario sweep.
    scenario : dict or None
        The base scenario's TOML mapping (read when the spec was loaded, so that workers on
        other machines need no file).
    base : dict
        Parameter path -> value set in every scenario.
    axes : tuple of Axis
    seed : int
        Seed of the Latin hypercube of the sampled axes.
    frozen_along_run : bool
        Also freeze the loop along every run and keep the worst frozen figures.
    frozen_points : int
        About how many instants of each run are recorded and frozen (its end and its
        largest parameter excursion always are).
    frozen_refine : int
        How many recorded local worsts of each figure are located at the simulation's step
        (:func:`raclab.frozen.frozen_trajectories`); 0: the recorded instants only.
    requirements : dict
        Certificate requirements for the summary (:mod:`raclab.requirements`, as in the
        ``[requirements]`` of a scenario).
    name : str
    """

    benchmark: str | None
    scenario: dict | None
    base: dict
    axes: tuple
    seed: int = 0
    frozen_along_run: bool = False
    frozen_points: int = FROZEN_DEFAULTS["points"]
    frozen_refine: int = FROZEN_DEFAULTS["refine"]
    requirements: dict = field(default_factory=dict)
    name: str = "sweep"

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(axis.name for axis in self.axes)

    @property
    def size(self) -> int:
        """Number of scenarios."""
        grid = math.prod(len(axis.values) for axis in self.axes if not axis.sampled)
        return grid * self._sample_count()

    def _sample_count(self) -> int:
        counts = {axis.samples for axis in self.axes if axis.sampled}
        return counts.pop() if counts else 1

    def scenarios(self):
        """Every scenario's swept parameters: a DataFrame with ``scenario_id`` first."""
        import pandas

        grid_axes = [axis for axis in self.axes if not axis.sampled]
        sampled_axes = [axis for axis in self.axes if axis.sampled]
        samples = self._sample_count()
        columns = {}
        if sampled_axes:
            from scipy.stats import qmc

            unit = qmc.LatinHypercube(d=len(sampled_axes), rng=self.seed).random(samples)
            for j, axis in enumerate(sampled_axes):
                if axis.log:
                    lo, hi = math.log10(axis.low), math.log10(axis.high)
                    columns[axis.name] = 10.0 ** (lo + (hi - lo) * unit[:, j])
                else:
                    columns[axis.name] = axis.low + (axis.high - axis.low) * unit[:, j]
        points = list(itertools.product(*(axis.values for axis in grid_axes))) or [()]
        table = {"scenario_id": np.arange(len(points) * samples, dtype=np.int64)}
        for axis in self.axes:
            if axis.sampled:
                table[axis.name] = np.tile(columns[axis.name], len(points))
            else:
                g = grid_axes.index(axis)
                table[axis.name] = np.repeat(np.array([p[g] for p in points]), samples)
        return pandas.DataFrame(table)

    def to_dict(self) -> dict:
        """The spec as plain data (what the result store's manifest keeps)."""
        return {"name": self.name, "benchmark": self.benchmark, "scenario": self.scenario,
                "base": dict(self.base), "axes": {a.name: a.to_dict() for a in self.axes},
                "seed": self.seed,
                "frozen": {"along_run": self.frozen_along_run, "points": self.frozen_points,
                           "refine": self.frozen_refine},
                "requirements": dict(self.requirements)}

    @property
    def digest(self) -> str:
        """SHA-256 of everything that determines the rows (not the name or requirements)."""
        data = self.to_dict()
        del data["name"], data["requirements"]
        text = json.dumps(data, sort_keys=True, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()

    # -- the scenarios as loops -------------------------------------------------------------
    def benchmark_parameters(self, row: Mapping) -> dict:
        """The benchmark's full parameter set for one row of :meth:`scenarios`."""
        values = {name: default for name, (default, _, _) in BENCHMARK_PARAMETERS.items()}
        values.update(self.base)
        values.update({name: float(row[name]) for name in self.parameter_names})
        return values

    @functools.cached_property
    def _base_mapping(self) -> dict:
        """The base scenario's TOML mapping with the overrides applied (never modified)."""
        mapping = copy.deepcopy(self.scenario)
        for path, value in self.base.items():
            _set_path(mapping, path, value, f"base.{path}")
        return mapping

    def scenario_mapping(self, row: Mapping) -> dict:
        """The base scenario's TOML mapping with the overrides and ``row`` applied: the tables
        along each swept path are copies, the rest is shared with the base (read only)."""
        return self.scenario_mappings([row])[0]

    def scenario_mappings(self, rows) -> list[dict]:
        """:meth:`scenario_mapping` of each row, the rows sharing one top-level table where
        the values swept in it are equal (a grid repeats them): ``parse_scenario`` then
        recognises it by identity and builds its part once."""
        tops: dict = {}  # top-level key -> the swept paths under it
        for name in self.parameter_names:
            tops.setdefault(name.split(".")[0], []).append(name)
        built: dict = {}
        mappings = []
        for row in rows:
            mapping = dict(self._base_mapping)
            for top, names in tops.items():
                values = tuple(_scalar(row[name]) for name in names)
                key = (top, *map(by_value, values))
                if key not in built:
                    for name, value in zip(names, values):
                        _set_path(mapping, name, value, f"axes.{name}")
                    built[key] = mapping[top]
                mapping[top] = built[key]
            mappings.append(mapping)
        return mappings


# -- entry points ------------------------------------------------------------------------------
def load_sweep(path) -> SweepSpec:
    """Read and validate a sweep specification file (TOML); errors name the key."""
    mapping = read_toml(path, "sweep")
    return parse_sweep(mapping, source=str(path), directory=Path(path).parent)


def parse_sweep(mapping, source: str = "<dict>", directory=".") -> SweepSpec:
    """Validate a sweep given as a mapping; a relative ``scenario`` path is read from
    ``directory``.

    Parameters
    ----------
    mapping : Mapping
        The sweep's tables (``docs/sweep.md``).
    source : str, optional
        The file read, named in messages; its stem is the default ``name``.
    directory : str or path-like, optional
        The directory a relative ``scenario`` path is read from.

    Returns
    -------
    SweepSpec

    Raises
    ------
    InvalidValueError
        An unknown or missing key, an unusable value, or more than ``MAX_SCENARIOS``
        scenarios; the message names the key.
    InvalidTypeError
        A value of the wrong type, likewise.
    """
    if not isinstance(mapping, Mapping):
        raise invalid_type(source, "a table of sweep keys", mapping)
    _known("", mapping, _TOP_KEYS, "a sweep")
    name = mapping.get("name", Path(source).stem if source != "<dict>" else "sweep")
    if not isinstance(name, str) or not name.strip():
        raise invalid_value("name", "a non-empty string", name)

    if ("benchmark" in mapping) == ("scenario" in mapping):
        raise InvalidValueError(f"{source}: expected exactly one of 'benchmark' or 'scenario', "
                                f"received {'both' if 'benchmark' in mapping else 'neither'}")
    benchmark, scenario = None, None
    if "benchmark" in mapping:
        benchmark = mapping["benchmark"]
        if benchmark not in BENCHMARKS:
            raise invalid_value("benchmark", " or ".join(repr(b) for b in BENCHMARKS), benchmark)
    else:
        scenario = _read_scenario(mapping["scenario"], Path(directory))

    base_table = _table("base", mapping.get("base", {}))
    base = _unique("base", _leaves("base", base_table)) if scenario is not None \
        else dict(base_table)
    axes_table = _table("axes", mapping.get("axes", {}))
    axes = tuple(_unique("axes", ((name, _axis(f"axes.{name}", name, table))
                                  for name, table in _axis_tables(axes_table))).values())
    if not axes:
        raise invalid_value("axes", "at least one axis ([axes.NAME] with values or a range)",
                            "none")
    counts = {axis.samples for axis in axes if axis.sampled}
    if len(counts) > 1:
        first = next(a for a in axes if a.sampled)
        other = next(a for a in axes if a.sampled and a.samples != first.samples)
        raise invalid_value(f"axes.{other.name}.samples", f"{first.samples} like axes."
                            f"{first.name} (sampled axes are sampled jointly)", other.samples)
    size = math.prod(len(axis.values) for axis in axes if not axis.sampled) * max(counts or {1})
    if size > MAX_SCENARIOS:
        raise invalid_value("axes", f"at most {MAX_SCENARIOS:,} scenarios in one sweep (split it "
                            "into several, e.g. by [sampling] seed or by a range of an axis)",
                            f"{size:,} scenarios")
    overlap = set(base) & {axis.name for axis in axes}
    if overlap:
        raise invalid_value(f"base.{sorted(overlap)[0]}", "a parameter that is not also an axis",
                            "a parameter swept in [axes]")

    sampling = _table("sampling", mapping.get("sampling", {}))
    _known("sampling", sampling, ("seed",), "[sampling]")
    seed = sampling.get("seed", 0)
    seed = integer("sampling.seed", seed, 0, "an integer >= 0")

    frozen = _table("frozen", mapping.get("frozen", {}))
    _known("frozen", frozen, ("along_run", "points", "refine"), "[frozen]")
    along_run = frozen.get("along_run", scenario is not None)
    if not isinstance(along_run, bool):
        raise invalid_type("frozen.along_run", "true or false", along_run)
    points = frozen.get("points", FROZEN_DEFAULTS["points"])
    points = integer("frozen.points", points, 2, "an integer >= 2")
    refine = frozen.get("refine", FROZEN_DEFAULTS["refine"])
    refine = integer("frozen.refine", refine, 0, "an integer >= 0 (recorded worsts per figure "
                     "located at the simulation's step)")

    requirements = checked_requirements(_table("requirements", mapping.get("requirements", {})))
    if scenario is not None and not requirements:  # the scenario's own (checked as it was read)
        requirements = checked_requirements(scenario.get("requirements", {}))

    spec = SweepSpec(benchmark=benchmark, scenario=scenario, base=base, axes=axes, seed=seed,
                     frozen_along_run=along_run, frozen_points=points, frozen_refine=refine,
                     requirements={k: float(v) for k, v in requirements.items()}, name=name)
    if benchmark is not None:
        _check_benchmark(spec)
    else:
        _check_scenario(spec)
    return spec


# -- checks --------------------------------------------------------------------------------
def _check_benchmark(spec: SweepSpec) -> None:
    known = ", ".join(BENCHMARK_PARAMETERS)
    for where, names in (("base", spec.base), ("axes", spec.parameter_names)):
        for name in names:
            if name == "noise" or name.startswith("noise"):
                raise invalid_value(f"{where}.{name}", "a parameter of the actuator-poles "
                                    "benchmark (its state feedback reads x directly, so it has "
                                    "no measurement noise; sweep a scenario with output "
                                    f"feedback for noise): {known}", name)
            if name not in BENCHMARK_PARAMETERS:
                raise invalid_value(f"{where}.{name}", f"a parameter of the actuator-poles "
                                    f"benchmark: {known}", name)
    for name, value in spec.base.items():
        _check_benchmark_value(f"base.{name}", name, value)
    for axis in spec.axes:
        for value in _checked_values(axis):
            _check_benchmark_value(f"axes.{axis.name}", axis.name, value)
    _check_benchmark_pairs(spec)


def _check_benchmark_pairs(spec: SweepSpec) -> None:
    """What involves two parameters (dt against t_final, the modes, T_s), scenario by
    scenario, so that no scenario fails at run time after the store is made."""
    table = spec.scenarios()

    def column(name):
        if name in table:
            return table[name].to_numpy(dtype=float)
        return np.full(len(table), float(spec.base.get(name, BENCHMARK_PARAMETERS[name][0])))

    c = {name: column(name) for name in BENCHMARK_PARAMETERS}
    fastest = np.max(np.abs(np.column_stack([c["a"], c["am"], 1 / c["tau1"], 1 / c["tau2"]])), axis=1)
    ratio = c["sample_period_s"] / c["dt"]
    sampled = c["sample_period_s"] > 0
    multiple = ~sampled | ((np.round(ratio) >= 1)
                           & (np.abs(c["sample_period_s"] - np.round(ratio) * c["dt"])
                              <= 1e-9 * c["sample_period_s"]))
    for ok, name, expected in (
            (c["dt"] <= c["t_final"], "dt", "a step no longer than t_final"),
            (c["dt"] * MAX_STEP_SCENARIOS >= c["t_final"], "dt",  # t_final/dt may overflow
             f"at most {MAX_STEP_SCENARIOS:.0e} steps over t_final"),
            (c["dt"] * fastest <= 1.0, "dt", "a forward Euler step of at most 1/|fastest mode| "
             "(the plant, reference model and actuator poles)"),
            (c["k_lower"] < c["k_upper"], "k_lower", "k_lower < k_upper"),
            (c["delay_s"] <= c["t_final"], "delay_s", "a delay no longer than t_final"),
            (c["sample_period_s"] <= c["t_final"], "sample_period_s",
             "a sampling period no longer than t_final"),
            (multiple, "sample_period_s", "an integer multiple of dt")):
        if not ok.all():
            i = int(np.argmin(ok))
            where = "axes" if name in spec.parameter_names else "base"
            values = ", ".join(f"{k}={float(table[k].iloc[i]):g}" for k in spec.parameter_names)
            raise InvalidValueError(f"{where}.{name}: expected {expected}, received {c[name][i]:g} "
                                    f"in scenario {int(table['scenario_id'].iloc[i])} ({values})")


def _check_benchmark_value(where: str, name: str, value) -> None:
    _, test, expected = BENCHMARK_PARAMETERS[name]
    if not _is_number(value) or not math.isfinite(value) or not test(value):
        raise invalid_value(where, f"{expected} (finite)", value)


def _check_scenario(spec: SweepSpec) -> None:
    """Build the scenario at every axis's two ends (the other axes at their first value), so
    that a bad key or value is known, and blamed on its axis, before anything runs."""
    from ..config import parse_scenario

    def error_of(mapping):
        try:
            parse_scenario(mapping, source="scenario")
        except RaclabError as error:
            return error
        return None

    first = {axis.name: (axis.values[0] if not axis.sampled else axis.low) for axis in spec.axes}
    base_only = copy.deepcopy(spec.scenario)
    for path, value in spec.base.items():
        _set_path(base_only, path, value, f"base.{path}")
    # the base alone may be incomplete until the axes fill it in (a noise table whose std
    # is swept): it is to blame only when the axes do not repair it
    error = error_of(base_only)
    if error is not None and error_of(spec.scenario_mapping(first)) is not None:
        raise type(error)(f"base: invalid scenario: {error}") from None
    for axis in spec.axes:
        for value in _checked_values(axis):
            error = error_of(spec.scenario_mapping({**first, axis.name: value}))
            if error is not None:
                raise type(error)(f"axes.{axis.name} = {value!r}: invalid scenario: "
                                  f"{error}") from None


def _checked_values(axis: Axis) -> tuple:
    """Every value of a grid axis; the two ends of a sampled one (its draws lie between)."""
    return (axis.low, axis.high) if axis.sampled else axis.values


# -- parsing helpers -------------------------------------------------------------------------
def _read_scenario(value, directory: Path) -> dict:
    if not isinstance(value, str) or not value:
        raise invalid_type("scenario", "a path to a scenario .toml file", value)
    path = Path(value) if Path(value).is_absolute() else directory / value
    from ..config import parse_scenario

    mapping = read_toml(path, "scenario")
    parse_scenario(mapping, source=str(path))  # the base as it is, with the file's own messages
    return mapping


def _axis_tables(table: Mapping, prefix: str = ""):
    """(name, table) of every axis; nested tables spell dotted names ([axes.law.gamma])."""
    for key, value in table.items():
        name = f"{prefix}{key}"
        if not isinstance(value, Mapping):
            raise invalid_type(f"axes.{name}", "a table with 'values' or 'range'", value)
        if any(k in value for k in _AXIS_KEYS):
            yield name, value
        elif value:
            yield from _axis_tables(value, f"{name}.")
        else:
            raise invalid_value(f"axes.{name}", "a table with 'values' or 'range'", "an empty table")


def _axis(path: str, name: str, table: Mapping) -> Axis:
    _known(path, table, _AXIS_KEYS, "an axis")
    log = table.get("log", False)
    if not isinstance(log, bool):
        raise invalid_type(f"{path}.log", "true or false", log)
    if "values" in table:
        extra = [k for k in ("range", "points", "samples", "corners") if k in table]
        if extra:
            raise invalid_value(path, "either 'values' or 'range', not both",
                                f"values with {extra[0]}")
        values = table["values"]
        if not isinstance(values, list) or not values:
            raise invalid_value(f"{path}.values", "a non-empty array of numbers", values)
        for v in values:
            if not _is_number(v) or not math.isfinite(v):
                raise invalid_value(f"{path}.values", "finite numbers", v)
        if len(set(values)) != len(values):
            raise invalid_value(f"{path}.values", "distinct values", values)
        integers = all(isinstance(v, int) for v in values)
        return Axis(name, tuple(values if integers else [float(v) for v in values]))
    if "range" not in table:
        raise invalid_value(path, "'values' or 'range'", "neither")
    bounds = table["range"]
    if (not isinstance(bounds, list) or len(bounds) != 2
            or not all(_is_number(v) and math.isfinite(v) for v in bounds)
            or not bounds[0] < bounds[1]):
        raise invalid_value(f"{path}.range", "[low, high] with finite low < high", bounds)
    low, high = float(bounds[0]), float(bounds[1])
    if log and low <= 0:
        raise invalid_value(f"{path}.range", "low > 0 for a log axis", bounds)
    forms = [k for k in ("points", "samples", "corners") if k in table]
    if len(forms) != 1:
        raise invalid_value(path, "exactly one of 'points', 'samples' or 'corners' with "
                            "'range'", ", ".join(forms) or "none")
    form = forms[0]
    if form == "corners":
        if table["corners"] is not True:
            raise invalid_value(f"{path}.corners", "true", table["corners"])
        return Axis(name, (low, high))
    count = table[form]
    least = 2 if form == "points" else 1
    expected = f"an integer from {least} to {MAX_SCENARIOS:,} (the most scenarios of one sweep)"
    if integer(f"{path}.{form}", count, least, expected) > MAX_SCENARIOS:
        raise invalid_value(f"{path}.{form}", expected, count)
    if form == "samples":
        return Axis(name, low=low, high=high, samples=count, log=log)
    grid = np.geomspace(low, high, count) if log else np.linspace(low, high, count)
    return Axis(name, tuple(float(v) for v in grid))


def _unique(path: str, items) -> dict:
    """name -> value, refusing a name given twice (TOML allows ``"law.gamma"`` beside
    ``law.gamma``, which would otherwise silently drop one)."""
    out = {}
    for name, value in items:
        if name in out:
            raise InvalidValueError(f"{path}.{name}: expected each parameter once, received it "
                                    "twice (a quoted dotted key and a nested table both name it)")
        out[name] = value
    return out


def _leaves(path: str, table: Mapping, prefix: str = ""):
    for key, value in table.items():
        if isinstance(value, Mapping):
            yield from _leaves(path, value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def _scalar(value):
    """A swept value as TOML gives it: an int or a float."""
    return int(value) if isinstance(value, (int, np.integer)) else float(value)


def _set_path(mapping: dict, path: str, value, label: str) -> None:
    """Set the dotted ``path`` in a scenario mapping; list entries are selected by index."""
    keys = path.split(".")
    node = mapping
    for depth, key in enumerate(keys[:-1]):
        where = ".".join(keys[:depth]) or "the scenario's top level"
        if isinstance(node, list):
            if not key.isdigit() or int(key) >= len(node):
                raise invalid_value(label, f"an index below {len(node)} into '{where}'", key)
            key = int(key)
        elif not isinstance(node, dict):
            raise invalid_value(label, f"a key path of the scenario ('{where}' is not a table)",
                                path)
        child = node[key] if isinstance(node, list) else node.get(key)
        # a copy of each table on the path (the mapping shares the rest with its base); a
        # table the file leaves out or writes as a number (noise = 0.0) becomes a table,
        # which parse_scenario then checks like any other
        node[key] = child = (dict(child) if isinstance(child, dict) else list(child)
                             if isinstance(child, list) else {})
        node = child
    last = keys[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise invalid_value(label, f"an index below {len(node)}", last)
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise invalid_value(label, "a key path of the scenario", path)


def _table(path: str, value) -> Mapping:
    if not isinstance(value, Mapping):
        raise invalid_type(path, f"a [{path}] table", value)
    return value


def _known(path: str, table: Mapping, keys, what: str) -> None:
    for key in table:
        if key not in keys:
            raise invalid_value(f"{path}.{key}" if path else key,
                                f"a key of {what} (one of: {', '.join(keys)})", "an unknown key")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
