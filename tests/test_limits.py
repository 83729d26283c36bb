"""What cannot be done is refused in one line (exit 2), before any work: limits, nonsense
that looks valid, environment failures and bugs. Each case is one a user met as a
traceback, a MemoryError after minutes, or a silent wrong answer."""

from __future__ import annotations

from pathlib import Path

import pytest

from raclab.cli import main

EXAMPLES = Path(__file__).parents[1] / "examples"
ROHRS = (EXAMPLES / "rohrs_sinusoid.toml").read_text()


def _nested_sum(depth: int) -> str:
    text = "0.0"
    for _ in range(depth):
        text = '{type = "sum", terms = [' + text + ", 0.0]}"
    return text


def _scenario(tmp_path, change) -> str:
    path = tmp_path / "scenario.toml"
    path.write_text(change(ROHRS))
    return str(path)


SCENARIOS = {
    "a horizon of 1e12 steps": (
        lambda t: t.replace("t_final = 40.0", "t_final = 1e9"),
        "simulation.dt: expected at most 1e+11 steps over t_final = 1e+09 s (dt >= 0.01 s, or "
        "a shorter t_final), received 0.001"),
    "a step of 1e-12 s": (
        lambda t: t.replace("dt = 1e-3", "dt = 1e-12"),
        "simulation.dt: expected at most 1e+11 steps over t_final = 40 s (dt >= 4e-10 s"),
    "the smallest float as a step (t_final/dt overflows)": (
        lambda t: t.replace("dt = 1e-3", "dt = 5e-324"),
        "simulation.dt: expected at most 1e+11 steps over t_final = 40 s"),
    "a sampling period longer than the run": (
        lambda t: t.replace("t_final = 40.0", "t_final = 2.0").replace(
            'type = "output"             # u = kr r + ky y',
            'type = "output"\nsample_period_s = 100.0'),
        "controller.sample_period_s: expected at most the run's length"),
    "an actuator delay longer than the run": (
        lambda t: t.replace("[[actuator.dynamics]]", '[[actuator.dynamics]]\ntype = "delay"\n'
                            'seconds = 1e9\n\n[[actuator.dynamics]]'),
        "actuator delay (s): expected at most the run's length"),
    "an input matrix B = 0": (
        lambda t: t.replace("B = [2.0]", "B = [0.0]"), "plant.B: expected an input matrix with a "
        "nonzero entry"),
    "sums nested 100 deep": (
        lambda t: t.replace("[simulation]", "reference = " + _nested_sum(100) + "\n\n[simulation]")
        .replace(t[t.index("[reference]"):t.index("[requirements]")], ""),
        "reference: expected signals nested at most 32 deep"),
    "sums nested 3000 deep (beyond TOML's reader)": (
        lambda t: t.replace("[simulation]", "reference = " + _nested_sum(3000) + "\n\n[simulation]"),
        "invalid TOML: tables or arrays nested too deeply"),
}


@pytest.mark.parametrize("case", SCENARIOS, ids=list(SCENARIOS))
@pytest.mark.parametrize("command", ["simulate", "check"])
def test_a_scenario_that_cannot_run_is_one_line(tmp_path, capsys, case, command):
    change, fragment = SCENARIOS[case]
    assert main([command, _scenario(tmp_path, change)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and fragment in err, err


SWEEPS = {
    "a billion samples": ('benchmark = "actuator-poles"\n[axes.gamma]\nrange = [1.0, 30.0]\n'
                          "samples = 1000000000\n",
                          "axes.gamma.samples: expected an integer from 1 to 10,000,000"),
    "three 1000-point grids": (
        'benchmark = "actuator-poles"\n' + "".join(
            f"[axes.{name}]\nrange = [0.01, 0.1]\npoints = 1000\n" for name in ("gamma", "tau1", "tau2")),
        "axes: expected at most 10,000,000 scenarios in one sweep"),
    "one parameter spelled twice": (
        f'scenario = "{EXAMPLES / "rohrs_sinusoid.toml"}"\n[axes."law.gamma"]\nvalues = [1.0]\n'
        "[axes.law.gamma]\nvalues = [2.0]\n", "axes.law.gamma: expected each parameter once"),
    "a base key spelled twice": (
        f'scenario = "{EXAMPLES / "rohrs_sinusoid.toml"}"\n[base]\n"simulation.t_final" = 2.0\n'
        "simulation.t_final = 3.0\n[axes.law.gamma]\nvalues = [1.0]\n",
        "base.simulation.t_final: expected each parameter once"),
    "an invalid value in the middle of an axis": (
        f'scenario = "{EXAMPLES / "rohrs_sinusoid.toml"}"\n[axes.law.gamma]\n'
        "values = [1.0, -2.0, 3.0]\n", "axes.law.gamma = -2.0: invalid scenario"),
    "a sampling period that is not a multiple of dt in one scenario": (
        'benchmark = "actuator-poles"\n[base]\ndt = 1e-3\n[axes.sample_period_s]\n'
        "values = [0.001, 0.0025, 0.004]\n",
        "axes.sample_period_s: expected an integer multiple of dt, received 0.0025 in scenario 1"),
    "a delay longer than the run": (
        'benchmark = "actuator-poles"\n[axes.delay_s]\nvalues = [0.0, 30.0]\n',
        "axes.delay_s: expected a delay no longer than t_final"),
    "the smallest float as a step": (
        'benchmark = "actuator-poles"\n[base]\ndt = 5e-324\n[axes.gamma]\nvalues = [1.0]\n',
        "base.dt: expected at most 1e+11 steps over t_final, received 4.94066e-324 in scenario 0"),
    "a step of 1e-12 s on an axis": (
        'benchmark = "actuator-poles"\n[axes.dt]\nvalues = [1e-3, 1e-12]\n',
        "axes.dt: expected at most 1e+11 steps over t_final, received 1e-12 in scenario 1"),
    "the smallest float as a scenario's step": (
        f'scenario = "{EXAMPLES / "rohrs_sinusoid.toml"}"\n[base]\n"simulation.dt" = 5e-324\n'
        "[axes.law.gamma]\nvalues = [1.0]\n",
        "base: invalid scenario: simulation.dt: expected at most 1e+11 steps over t_final"),
    "an unstable reference model": (
        'benchmark = "actuator-poles"\n[axes.am]\nvalues = [1.0, -2.0]\n',
        "axes.am: expected a stable reference model pole a_m > 0"),
}


@pytest.mark.parametrize("case", SWEEPS, ids=list(SWEEPS))
def test_a_sweep_that_cannot_run_is_refused_before_its_store_is_made(tmp_path, capsys, case):
    text, fragment = SWEEPS[case]
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and fragment in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, fragment", [
    (["design"], "design: expected a design command (projection)"),
    (["design", "projection", "--search-max", "1e300", "--pm-min-deg", "45"],
     "--search-max: expected a search range whose frozen loops double precision can analyse"),
    (["benchmark", "--am", "-2"], "am: expected a stable reference model"),
    (["benchmark", "rohrs", "--trajectory"], "--trajectory: expected an option of the rohrs"),
    (["margins", "--num", "1e6", "--den", "1 1", "--delay", "1"],
     "--delay: expected at most 1,000,000 phase crossovers"),
    # |L| < 1 everywhere: no crossover to count, but the peaks of S would need 5e10 samples
    # (refused before the first, once after 2,000,000 of them)
    (["margins", "--num", "1", "--den", "1 1", "--delay", "1e9"],
     "--delay: expected a delay the peak search can resolve: the sensitivity peaks of this "
     "delayed loop need more than 2,000,000 frequency samples, received 'delay 1e+09 s'"),
])
def test_commands_refuse_what_they_cannot_do(capsys, argv, fragment):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and fragment in err, err


def test_negative_numbers_are_values_not_options(capsys):
    """--k-min -1 is the number -1 (argparse reads it as a value: no option looks like one)."""
    code = main(["design", "projection", "--k-min", "-1", "--pm-min-deg", "45"])
    err = capsys.readouterr().err
    assert code == 2 and "--pm-min-deg: expected a bound the frozen loop at K[0] = k_min = -1" in err


def test_a_bug_is_one_line_with_the_traceback_on_request(monkeypatch, capsys):
    import raclab.cli as cli

    def broken(args):
        raise NameError("name 'x' is not defined")

    monkeypatch.setattr(cli, "_run_margins", broken)
    parser = cli._build_parser
    monkeypatch.setattr(cli, "_build_parser", lambda: _with_run(parser(), broken))
    assert main(["margins", "--num", "1", "--den", "1 1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error (a bug in raclab" in err
    assert "NameError: name 'x' is not defined" in err
    monkeypatch.setenv("RACLAB_TRACEBACK", "1")
    with pytest.raises(NameError):
        main(["margins", "--num", "1", "--den", "1 1"])


def _with_run(parser, run):
    for action in parser._subparsers._group_actions:
        action.choices["margins"].set_defaults(run=run)
    return parser


def test_a_lag_of_1e100_seconds_is_the_static_limit():
    """W = 1/(1 + τs) − 1 with τ = 1e100 is −1 at every frequency the loop sees: ρ = |T0(0)|
    (not 0, as an unbalanced evaluation once gave)."""
    from raclab import TransferFunction, complementary_sensitivity, neglected_poles, small_gain_index

    T0 = complementary_sensitivity(TransferFunction([0.5], [1.0, 1.0]))  # 0.5/(s + 1.5)
    assert small_gain_index(T0, neglected_poles([1e100])).value == pytest.approx(1 / 3, rel=1e-12)


def test_check_of_a_run_that_diverges_at_once_is_a_verdict(tmp_path, capsys):
    """x0 = 1e300: `simulate` reports the divergence, and `check` fails its rows (exit 1),
    not an internal message about V0."""
    path = _scenario(tmp_path, lambda t: t.replace("theta0 = [1.14, -0.65]",
                                                   "x0 = [1e300]\ntheta0 = [1.14, -0.65]"))
    assert main(["simulate", path]) == 0
    assert "diverged" in capsys.readouterr().out
    assert main(["check", path]) == 1
    out, err = capsys.readouterr()
    assert err == "" and "diverged" in out and "V0" not in out
