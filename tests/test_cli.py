"""The `raclab` command: outputs, formats, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from raclab.cli import main

HEADER = ("case,rms_error,max_error,rms_control,max_k,max_kr,final_k,final_kr,"
          "phase_margin_deg_at_max_k,gain_margin_db_at_max_k,small_gain_index_at_max_k")
# The spec's section-11 listing prints these simulation columns (6 decimals).
LISTING_ROWS = {
    "robustified": "0.136917,0.509529,1.256337,1.616176,2.671817,0.040138,0.905483",
    "aggressive_plain": "0.269464,1.146336,3.935804,10.000000,10.000000,7.873088,9.657874",
}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_benchmark_csv_matches_the_listing(capsys):
    """`benchmark actuator-poles --format csv` prints the listing's header and rows."""
    code, out, err = run(capsys, "benchmark", "actuator-poles", "--format", "csv")
    lines = out.strip().splitlines()
    assert code == 0 and err == ""
    assert lines[0] == HEADER + ",status"
    for line in lines[1:]:
        name, *values, status = line.split(",")
        assert ",".join(values[:7]) == LISTING_ROWS[name] and status == "ok"
        assert all(len(v.split(".")[1]) == 6 for v in values)
    assert [line.split(",")[0] for line in lines[1:]] == ["robustified", "aggressive_plain"]


def test_benchmark_table_has_interpretation(capsys):
    """The default table names both cases and says frozen margins are diagnostics."""
    code, out, _ = run(capsys, "benchmark")
    assert code == 0
    assert "robustified" in out and "aggressive_plain" in out
    assert "diagnostics, not a proof" in out
    assert "projection limit" in out


def test_benchmark_json_and_overrides(capsys):
    """--format json gives every column; --gamma lists become one row each."""
    code, out, _ = run(capsys, "benchmark", "--format", "json", "--gamma", "8,60",
                       "--sigma", "0.15", "--t-final", "5")
    data = json.loads(out)
    assert code == 0
    assert data["gamma"] == [8.0, 60.0] and data["t_final"] == [5.0, 5.0]
    assert len(data["rms_error"]) == 2


def test_margins_prints_every_field(capsys):
    """`margins` prints every LoopMargins field, in the table and in JSON."""
    from raclab import TransferFunction, loop_margins

    fields = loop_margins(TransferFunction([25], [1, 10, 10, 10])).to_dict()
    code, out, _ = run(capsys, "margins", "--num", "25", "--den", "1 10 10 10")
    assert code == 0
    for name in fields:
        assert name in out
    code, out, _ = run(capsys, "margins", "--num", "25", "--den", "1,10,10,10", "--delay", "0.1",
                       "--format", "json")
    data = json.loads(out)
    assert set(fields) <= set(data)
    assert data["delay_s"] == 0.1 and data["closed_loop_stable"] is True


def test_margins_flags_unstable_loop(capsys):
    """An unstable closed loop is announced before the figures."""
    code, out, _ = run(capsys, "margins", "--num", "100", "--den", "1 3 3 1")
    assert code == 0 and "CLOSED LOOP UNSTABLE" in out


@pytest.mark.parametrize("argv, word", [
    (["margins", "--num", "2 x", "--den", "1 1"], "--num"),
    (["margins", "--num", "1", "--den", "1 1", "--delay", "-0.1"], "--delay"),
    (["margins", "--num", "1 2 3", "--den", "1 1"], "num"),
    (["margins", "--num", "1", "--den", "0"], "den"),
    (["margins", "--num", "1", "--den", "1 1", "--format", "xml"], "--format"),
    (["benchmark", "nonexistent"], "benchmark"),
    (["benchmark", "--format", "yaml"], "--format"),
    (["benchmark", "--dt", "-1e-3"], "dt"),
    (["benchmark", "--dt", "abc"], "--dt"),
    (["benchmark", "--gamma", "1,2", "--sigma", "1,2,3"], "--gamma"),
    (["frobnicate"], "frobnicate"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, word):
    """Bad input: exit status 2, one line on stderr naming the problem, nothing on stdout."""
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and word in err


def test_installed_command_has_no_traceback():
    """The real process exits 2 without a traceback on bad input."""
    done = subprocess.run([sys.executable, "-m", "raclab", "margins", "--num", "1", "--den", "1 1",
                           "--delay", "-1"], capture_output=True, text=True)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1


EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples"


def test_simulate_example_reproduces_the_benchmark(capsys):
    """`simulate` on the robustified example prints the listing's RMS error."""
    code, out, _ = run(capsys, "simulate", str(EXAMPLES / "actuator_poles_robustified.toml"),
                       "--format", "json", "--trajectory")
    data = json.loads(out)
    assert code == 0
    assert data["summary"]["rms_error"] == pytest.approx(0.13691672155607462, rel=1e-12)
    assert data["frozen_trajectory"]["first_frozen_unstable_at_s"] is None  # NaN: JSON null


def test_simulate_table_and_csv(capsys):
    """The table and CSV formats carry the same metrics."""
    path = str(EXAMPLES / "actuator_poles_aggressive.toml")
    code, out, _ = run(capsys, "simulate", path, "--format", "csv")
    header, row = out.strip().splitlines()[:2]
    values = dict(zip(header.split(","), row.split(",")))
    assert code == 0 and values["rms_error"] == "0.269464"
    code, out, _ = run(capsys, "simulate", path)
    assert code == 0 and "rms_error" in out and "0.269464" in out


def test_simulate_bad_key_is_one_line(capsys, tmp_path):
    """A misspelt key in a scenario: one line naming the key, exit 2."""
    text = (EXAMPLES / "actuator_poles_robustified.toml").read_text().replace("tau = 0.05", "tua = 0.05")
    path = tmp_path / "typo.toml"
    path.write_text(text)
    code, out, err = run(capsys, "simulate", str(path))
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "tua" in err and "actuator.dynamics[0]" in err


def test_simulate_missing_file(capsys, tmp_path):
    """A missing scenario file: one line, exit 2."""
    code, _, err = run(capsys, "simulate", str(tmp_path / "nothing.toml"))
    assert code == 2 and "nothing.toml" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("text, place", [
    ('name = "x"\n[simulation]\nt_final = \n', "at line 3, column 11: Invalid value"),
    ('name = "x"\ntheta0 = [1.0,\n2.0', "at line 3 (the end of the file): "),
])
def test_malformed_toml_reads_the_same_in_check_and_sweep(capsys, tmp_path, text, place):
    """One TOML reader: `check`, `simulate` and `sweep` give one line of the same shape."""
    path = tmp_path / "bad.toml"
    path.write_text(text)
    errors = []
    for argv in (["check", str(path)], ["simulate", str(path)],
                 ["sweep", str(path), "--out", str(tmp_path / "out")]):
        code, out, err = run(capsys, *argv)
        assert code == 2 and out == "", argv
        errors.append(err)
    assert errors[0].startswith(f"raclab: error: {path}: invalid TOML {place}"), errors[0]
    assert errors[0].count("\n") == 1 and errors.count(errors[0]) == 3, errors
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("line, message", [
    ("pm_min = 45.0", "requirements.pm_min: unknown requirement: expected one of pm_min_deg, "),
    ("pm_min_deg = 450", "requirements.pm_min_deg: expected a phase margin in (0, 180) "
                         "degrees, received 450"),
    ("rho_max = 1.5", "requirements.rho_max: expected a small-gain bound in (0, 1]"),
])
def test_every_command_that_reads_requirements_checks_them(capsys, tmp_path, line, message):
    """An unknown requirement or a bound out of range in a scenario's [requirements] is one
    line naming the field, what was expected and what came, exit 2, in `simulate`, `check`
    and `sweep` (a sweep of the scenario) alike, before any run."""
    text = (EXAMPLES / "rohrs_sinusoid.toml").read_text().replace("pm_min_deg = 45.0", line)
    path = tmp_path / "scenario.toml"
    path.write_text(text.replace("rho_max = 1.0\n", "") if "rho_max" in line else text)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenario = "{path}"\n[axes.law.gamma]\nvalues = [1.0, 2.0]\n')
    for argv in (["simulate", path], ["check", path], ["sweep", sweep, "--out", tmp_path / "out"]):
        code, out, err = run(capsys, *map(str, argv))
        assert code == 2 and out == "", argv
        assert err.count("\n") == 1 and message in err, (argv, err)
    assert not (tmp_path / "out").exists()


def test_benchmark_trajectory_json(capsys):
    """--trajectory adds the frozen summaries: the aggressive case's worst PM is at k = 10."""
    code, out, _ = run(capsys, "benchmark", "--trajectory", "--format", "json")
    data = json.loads(out)
    assert code == 0
    aggressive = data["frozen_trajectory"]["aggressive_plain"]
    assert aggressive["worst_phase_reserve_deg"] == pytest.approx(62.191586129280495, rel=1e-9)
    assert aggressive["first_frozen_unstable_at_s"] is None


# -- smaller truths (issue 11) -----------------------------------------------------------------
@pytest.mark.parametrize("argv, word", [
    (["benchmark", "--dt", "0.5"], "dt: expected a step of at most 0.02 s"),
    (["benchmark", "--am", "-2"], "am: expected a stable reference model"),
    (["benchmark", "rohrs", "--tau1", "0.1"], "--tau1: expected an option of the rohrs"),
    (["benchmark", "rohrs", "--trajectory"], "--trajectory: expected an option of the rohrs"),
])
def test_benchmark_refuses_what_it_cannot_run_or_does_not_take(capsys, argv, word):
    """A step Euler cannot follow, an unstable reference model and an option the chosen
    benchmark does not take are one line and exit 2, not a run or a silent default."""
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.startswith(f"raclab: error: {word}")
    assert len(err.strip().splitlines()) == 1


def test_benchmark_says_nothing_conclusive_of_a_diverged_run(capsys):
    """Rows that diverge are named and left out of the narrative (no certificate claimed)."""
    code, out, _ = run(capsys, "benchmark", "--a", "-3", "--k-max", "1")
    narrative = out.split("What the numbers show:")[1]
    assert code == 0 and "Diverged: robustified, aggressive_plain" in narrative
    assert "certificate" not in narrative and "pushes the frozen crossover" not in narrative
    code, out, _ = run(capsys, "benchmark", "--a", "-3", "--k-max", "1", "--format", "csv")
    assert [line.split(",")[-1] for line in out.strip().splitlines()[1:]] == ["diverged"] * 2


def test_poles_on_the_axis_are_not_said_to_be_in_the_right_half_plane(capsys):
    """1/s² closes to ±j: marginally stable, 2 poles on the imaginary axis."""
    code, out, _ = run(capsys, "margins", "--num", "1", "--den", "1 0 0")
    assert code == 0 and "MARGINALLY STABLE (2 poles on the imaginary axis)" in out
    assert "right half-plane" not in out


def test_no_numpy_warning_reaches_the_user():
    """L ≡ 1 (|L| = 1 at every frequency, disk margin inf) prints its figures and nothing on
    stderr, even with warnings turned into errors."""
    done = subprocess.run([sys.executable, "-W", "error", "-m", "raclab", "margins", "--num", "1",
                           "--den", "1"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == ""
    assert "disk_margin                                      infinity" in done.stdout


def test_one_csv_table_with_the_trajectory(capsys):
    """--format csv --trajectory is one table: the run's columns, then frozen_* ones; a value
    that never came is N/A (the convention of every CSV)."""
    code, out, _ = run(capsys, "simulate", "examples/actuator_poles_robustified.toml",
                       "--trajectory", "--format", "csv")
    header, row = out.strip().splitlines()
    assert code == 0 and len(header.split(",")) == len(row.split(","))
    cells = dict(zip(header.split(","), row.split(",")))
    assert cells["frozen_worst_phase_reserve_deg"] == "123.261229"
    assert cells["diverged_at_s"] == cells["frozen_first_frozen_unstable_at_s"] == "N/A"
    code, out, _ = run(capsys, "benchmark", "rohrs", "--format", "csv")
    rows = [line.split(",") for line in out.strip().splitlines()]
    at = rows[0].index("diverged_at_s")
    assert "" not in {r[at] for r in rows[1:]} and "N/A" in {r[at] for r in rows[1:]}


@pytest.mark.parametrize("command, example, kind", [
    ("simulate", "sweep_rohrs.toml", "sweep"), ("check", "spinning_satellite.toml", "MIMO loop"),
    ("mimo", "two_input_coupled.toml", "scenario"), ("mimo", "sweep_actuator_poles.toml", "sweep"),
    ("sweep", "actuator_poles_robustified.toml", "scenario")])
def test_a_file_given_to_the_wrong_command_says_what_it_is(command, example, kind, tmp_path, capsys):
    """One line naming the kind of file and the command that reads it; nothing written."""
    path = EXAMPLES / example
    extra = ["--out", str(tmp_path / "store")] if command == "sweep" else []
    assert main([command, str(path), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"received a {kind} file (its command: raclab" in err, err
    assert not (tmp_path / "store").exists()


@pytest.mark.parametrize("argv, suggestion", [
    (["simulat", "x.toml"], "(did you mean 'simulate'?)"),
    (["sweep", "sumary", "out"], "(did you mean 'summary'?)"),
    (["benchmark", "rohrz"], "(did you mean 'rohrs'?)")])
def test_a_mistyped_name_gets_the_closest_one_suggested(argv, suggestion, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.rstrip().endswith(suggestion), err
