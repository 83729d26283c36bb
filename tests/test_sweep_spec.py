"""Sweep specifications: axes, their expansion into scenarios, and errors that name the key."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from raclab.cli import main
from raclab.errors import InvalidValueError, RaclabError
from raclab.sweep import load_sweep, parse_sweep

from support import assert_names

ISSUE_SPEC = """
benchmark = "actuator-poles"
[base]
sigma = 0.15
[axes.tau1]
values = [0.02, 0.05, 0.1]
[axes.gamma]
range = [1.0, 60.0]
samples = 2000
[sampling]
seed = 7
"""


def _spec(text: str, tmp_path, name="spec.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return load_sweep(path)


def test_issue_example_expands_to_grid_times_joint_sample(tmp_path):
    """3 grid values x 2000 samples: 6000 scenarios, grid slowest, the sample repeated."""
    spec = _spec(ISSUE_SPEC, tmp_path)
    table = spec.scenarios()
    assert spec.size == len(table) == 6000
    assert table["scenario_id"].tolist() == list(range(6000))
    assert table["tau1"].tolist() == [0.02] * 2000 + [0.05] * 2000 + [0.1] * 2000
    gamma = table["gamma"].to_numpy()
    assert np.array_equal(gamma[:2000], gamma[2000:4000])
    assert spec.base == {"sigma": 0.15} and spec.seed == 7


def test_latin_hypercube_has_one_sample_per_stratum(tmp_path):
    """Jointly sampled axes: each of the N equal strata of every axis holds exactly one point."""
    spec = parse_sweep({"benchmark": "actuator-poles", "axes": {
        "gamma": {"range": [1.0, 60.0], "samples": 50},
        "tau2": {"range": [0.001, 0.1], "samples": 50, "log": True}}, "sampling": {"seed": 3}})
    table = spec.scenarios()
    gamma = (table["gamma"] - 1.0) / 59.0
    tau2 = (np.log10(table["tau2"]) + 3.0) / 2.0
    for unit in (gamma, tau2):
        assert sorted(np.floor(unit * 50).astype(int)) == list(range(50))
    assert table["tau2"].between(0.001, 0.1).all()


def test_seed_makes_the_sample_reproducible_and_different():
    """The same seed gives the same points; another seed other points."""
    def gammas(seed):
        return parse_sweep({"benchmark": "actuator-poles", "axes": {"gamma": {
            "range": [1.0, 2.0], "samples": 5}}, "sampling": {"seed": seed}}
        ).scenarios()["gamma"].to_numpy()
    assert np.array_equal(gammas(1), gammas(1))
    assert not np.array_equal(gammas(1), gammas(2))


def test_points_log_and_corners_grids():
    """`points` is a linspace (geomspace with log), `corners` the two ends."""
    spec = parse_sweep({"benchmark": "actuator-poles", "axes": {
        "tau1": {"range": [0.01, 0.1], "points": 3},
        "gamma": {"range": [1.0, 100.0], "points": 3, "log": True},
        "sigma": {"range": [0.0, 0.3], "corners": True}}})
    axes = {axis.name: axis.values for axis in spec.axes}
    assert axes["tau1"] == pytest.approx((0.01, 0.055, 0.1), rel=1e-15)
    assert axes["gamma"] == pytest.approx((1.0, 10.0, 100.0), rel=1e-14)
    assert axes["sigma"] == (0.0, 0.3)
    table = spec.scenarios()
    assert len(table) == 18
    # the first axis varies slowest
    assert table["tau1"].iloc[:6].nunique() == 1 and table["sigma"].iloc[:2].tolist() == [0.0, 0.3]


def test_digest_ignores_name_and_requirements_but_not_axes():
    """The store's key changes with what determines rows, not with the summary's settings."""
    base = {"benchmark": "actuator-poles", "axes": {"gamma": {"values": [1.0, 2.0]}}}
    digest = parse_sweep(base).digest
    assert parse_sweep({**base, "name": "x", "requirements": {"pm_min_deg": 30.0}}).digest == digest
    assert parse_sweep({**base, "axes": {"gamma": {"values": [1.0, 3.0]}}}).digest != digest
    assert parse_sweep({**base, "base": {"sigma": 0.0}}).digest != digest


@pytest.mark.parametrize("mapping, key", [
    ({"benchmark": "actuator-poles", "axes": {"gamm": {"values": [1.0]}}}, "axes.gamm"),
    ({"benchmark": "actuator-poles", "base": {"sgma": 0.1}, "axes": {"gamma": {"values": [1.0]}}},
     "base.sgma"),
    ({"benchmark": "actuator-poles", "axes": {"noise_std": {"values": [0.1]}}}, "axes.noise_std"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"range": [5.0, 1.0], "points": 3}}},
     "axes.gamma.range"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"range": [1.0, 5.0]}}}, "axes.gamma"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"values": [1.0], "range": [1.0, 2.0]}}},
     "axes.gamma"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"values": []}}}, "axes.gamma.values"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"values": [1.0, 1.0]}}}, "axes.gamma.values"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"range": [1.0, 2.0], "samples": 0}}},
     "axes.gamma.samples"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"range": [1.0, 2.0], "sample": 3}}},
     "axes.gamma.sample"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"range": [-1.0, 2.0], "points": 2,
                                                         "log": True}}}, "axes.gamma.range"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"range": [1.0, 2.0], "samples": 3},
                                              "tau1": {"range": [0.01, 0.1], "samples": 4}}},
     "axes.tau1.samples"),
    ({"benchmark": "actuator-poles", "axes": {"tau1": {"values": [0.05, -0.1]}}}, "axes.tau1"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": 3.0}}, "axes.gamma"),
    ({"benchmark": "actuator-poles", "axes": {}}, "axes"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"values": [1.0]}}, "sampling": {"seed": -1}},
     "sampling.seed"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"values": [1.0]}}, "frozen": {"points": 1}},
     "frozen.points"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"values": [1.0]}},
      "requirements": {"pm_min": 45.0}}, "requirements.pm_min"),
    ({"benchmark": "actuator-poles", "base": {"gamma": 2.0}, "axes": {"gamma": {"values": [1.0]}}},
     "base.gamma"),
    ({"benchmark": "rohrs", "axes": {"gamma": {"values": [1.0]}}}, "benchmark"),
    ({"benchmark": "actuator-poles", "axes": {"gamma": {"values": [1.0]}}, "axis": {}}, "axis"),
])
def test_bad_specs_name_the_key(mapping, key):
    """Unknown parameters and malformed axes are refused with the dotted key first."""
    with pytest.raises(RaclabError) as excinfo:
        parse_sweep(mapping)
    assert_names(excinfo, key)


def test_benchmark_or_scenario_exactly_one():
    """A sweep has one base: the benchmark or a scenario file."""
    with pytest.raises(RaclabError, match="exactly one of 'benchmark' or 'scenario'"):
        parse_sweep({"axes": {"gamma": {"values": [1.0]}}})


ROHRS = """
scenario = "{scenario}"
[base]
simulation.t_final = 2.0
[axes.actuator.dynamics.0.wn]
values = [10.0, 20.0]
[axes.law.gamma]
range = [0.5, 2.0]
samples = 3
"""


def test_scenario_axes_are_dotted_key_paths(tmp_path):
    """Nested [axes.a.b.0.c] tables name key paths; the scenario is read when the spec is."""
    from pathlib import Path

    example = Path(__file__).parents[1] / "examples" / "rohrs_sinusoid.toml"
    spec = _spec(ROHRS.format(scenario=example), tmp_path)
    assert spec.parameter_names == ("actuator.dynamics.0.wn", "law.gamma")
    assert spec.base == {"simulation.t_final": 2.0}
    assert spec.frozen_along_run  # on by default for a scenario
    assert spec.requirements == {"pm_min_deg": 45.0, "gm_min_db": 6.0, "rho_max": 1.0}
    mapping = spec.scenario_mapping(spec.scenarios().iloc[4])
    assert mapping["actuator"]["dynamics"][0]["wn"] == 20.0
    assert mapping["simulation"]["t_final"] == 2.0
    assert spec.scenario["simulation"]["t_final"] == 40.0  # the base itself is untouched


@pytest.mark.parametrize("axis, key", [
    ("law.gamm", "axes.law.gamm = 1.0: invalid scenario: law: unknown key"),
    ("lw.gamma", "axes.lw.gamma = 1.0: invalid scenario: scenario: unknown top-level key 'lw'"),
    ("actuator.dynamics.3.wn", "axes.actuator.dynamics.3.wn"),  # no such element
])
def test_bad_scenario_paths_are_refused_before_running(tmp_path, axis, key):
    """A path the scenario does not have fails when the spec loads, naming the axis."""
    from pathlib import Path

    example = Path(__file__).parents[1] / "examples" / "rohrs_sinusoid.toml"
    text = f'scenario = "{example}"\n[axes."{axis}"]\nvalues = [1.0, 2.0]\n'
    with pytest.raises(RaclabError) as excinfo:
        _spec(text, tmp_path)
    assert key in str(excinfo.value)


def test_scenario_value_out_of_range_names_axis_and_key(tmp_path):
    """A range whose end makes the scenario invalid names the axis, the value and the key."""
    from pathlib import Path

    example = Path(__file__).parents[1] / "examples" / "rohrs_sinusoid.toml"
    text = f'scenario = "{example}"\n[axes.actuator.dynamics.0.zeta]\nrange = [-0.5, 1.0]\npoints = 3\n'
    with pytest.raises(RaclabError) as excinfo:
        _spec(text, tmp_path)
    message = str(excinfo.value)
    assert message.startswith("axes.actuator.dynamics.0.zeta = -0.5: invalid scenario: ")
    assert "actuator.dynamics[0].zeta" in message


def test_cli_bad_spec_one_line_exit_2(tmp_path, capsys):
    """`raclab sweep` with a malformed axis prints one line naming the key and exits 2."""
    path = tmp_path / "bad.toml"
    path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nrange = [1.0]\npoints = 3\n')
    code = main(["sweep", str(path), "--out", str(tmp_path / "out")])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("raclab: error: axes.gamma.range: expected")
    assert not (tmp_path / "out").exists()


def test_file_errors_name_the_file_like_a_scenario(tmp_path):
    """A sweep file that is missing, a directory, not UTF-8 or not TOML: the scenario's messages."""
    with pytest.raises(InvalidValueError, match=r"nothing\.toml: no such sweep file$"):
        load_sweep(tmp_path / "nothing.toml")
    with pytest.raises(InvalidValueError, match=r": expected a sweep file \(\.toml\), received a "
                       "directory$"):
        load_sweep(tmp_path)
    path = tmp_path / "spec.toml"
    path.write_bytes(b'benchmark = "actuator-poles"\n# \xff\n')
    with pytest.raises(InvalidValueError) as caught:
        load_sweep(path)
    assert str(caught.value) == f"{path}: invalid TOML at line 2: the file is not UTF-8 text"
    path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = \n')
    with pytest.raises(InvalidValueError) as caught:
        load_sweep(path)
    assert str(caught.value) == f"{path}: invalid TOML at line 3, column 10: Invalid value"


def test_a_malformed_base_scenario_names_its_own_file(tmp_path):
    """The scenario a sweep starts from is read by the same reader: its file and line."""
    scenario = tmp_path / "base.toml"
    scenario.write_text('name = "x"\ntheta0 = [1.0,\n2.0')
    with pytest.raises(InvalidValueError) as caught:
        _spec('scenario = "base.toml"\n[axes."law.gamma"]\nvalues = [1.0]\n', tmp_path)
    assert str(caught.value).startswith(f"{scenario}: invalid TOML at line 3 (the end of the file)")


@pytest.mark.parametrize("argv, text", [
    (["sweep", "summary"], "expected a sweep directory"),
    (["sweep", "x.toml"], "expected --out DIR"),
    (["sweep", "x.toml", "--out", "d", "--workers", "0"], "--workers"),
    (["sweep", "missing.toml", "--out", "d"], "missing.toml: no such sweep file"),
])
def test_cli_usage_errors(capsys, argv, text, tmp_path, monkeypatch):
    """Usage mistakes of `raclab sweep` are one line with exit status 2."""
    monkeypatch.chdir(tmp_path)
    code = main(argv)
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and text in err


def test_sampled_values_stay_inside_their_range():
    """Sampled values lie in [low, high] (log axes too), never on a NaN."""
    spec = parse_sweep({"benchmark": "actuator-poles", "axes": {
        "u_max": {"range": [1.0, 1000.0], "samples": 200, "log": True}}, "sampling": {"seed": 11}})
    values = spec.scenarios()["u_max"].to_numpy()
    assert np.all((values >= 1.0) & (values <= 1000.0)) and not np.any(np.isnan(values))
    # log-uniform: about half the points below the geometric middle
    assert abs(np.mean(values < math.sqrt(1000.0)) - 0.5) <= 0.01


def test_a_signal_written_as_a_number_can_become_a_swept_table(tmp_path):
    """[base.noise] turns `noise = 0` (or no noise) into a noise table whose keys are axes."""
    from pathlib import Path

    example = Path(__file__).parents[1] / "examples" / "rohrs_sinusoid.toml"
    spec = _spec(f'scenario = "{example}"\n[base.noise]\ntype = "noise"\nbandwidth_rad_s = 100.0\n'
                 '[axes.noise.std]\nvalues = [0.01, 0.1]\n[axes.noise.seed]\nvalues = [1, 2]\n',
                 tmp_path)
    row = spec.scenarios().to_dict("records")[3]  # as evaluate reads rows
    mapping = spec.scenario_mapping(row)
    assert mapping["noise"] == {"type": "noise", "bandwidth_rad_s": 100.0, "std": 0.1, "seed": 2}
    assert isinstance(mapping["noise"]["seed"], int)  # an integer axis stays integer
