"""Running sweeps: the numbers, identical results whatever the chunking, resume, the store."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas
import pytest

from raclab.benchmarks import actuator_poles
from raclab.cli import main
from raclab.errors import InvalidValueError, RaclabError
from raclab.sweep import (ResultStore, StoreWarning, evaluate, parse_sweep, read_results,
                          run_sweep, summarize)

EXAMPLES = Path(__file__).parents[1] / "examples"

# 2 s horizons keep these runs short; the figures still come from the full kernels
SMALL = {"benchmark": "actuator-poles", "base": {"t_final": 2.0},
         "axes": {"tau1": {"values": [0.02, 0.1]},
                  "gamma": {"range": [1.0, 60.0], "samples": 40}},
         "sampling": {"seed": 5}}


def test_benchmark_rows_are_the_benchmark_run(tmp_path):
    """Each row equals raclab.benchmarks.actuator_poles.run for its parameters, bit for bit."""
    spec = parse_sweep(SMALL)
    run_sweep(spec, tmp_path / "out", chunk_size=30)
    frame = pandas.read_parquet(tmp_path / "out").sort_values("scenario_id")
    table = actuator_poles.run(tau1=frame["tau1"].to_numpy(), gamma=frame["gamma"].to_numpy(),
                               t_final=2.0)
    for name in actuator_poles.SIMULATION_COLUMNS + ("phase_margin_deg_at_max_k",
                                                     "gain_margin_db_at_max_k",
                                                     "small_gain_index_at_max_k"):
        assert np.array_equal(frame[name].to_numpy(), getattr(table, name)), name
    assert (frame["status"] == table.status).all()
    # the extra frozen figures at k = max_k by their definition: adding the delay margin
    # makes the frozen loop k e^{-s DM}/((s+a)(1+tau1 s)(1+tau2 s)) touch -1 at its crossover
    row = frame.iloc[int(np.argmin(frame["delay_margin_s_at_max_k"]))]
    loop = actuator_poles.frozen_loop(row["max_k"], 1.0, row["tau1"], 0.02)[0]
    from raclab.margins import loop_margins

    margins = loop_margins(loop)
    w = margins.delay_margin_frequency_rad_s
    value = loop(1j * w) * np.exp(-1j * w * row["delay_margin_s_at_max_k"])
    assert abs(value + 1.0) < 1e-9  # a definition, to rounding
    assert row["peak_sensitivity_at_max_k"] == margins.peak_sensitivity
    assert frame["frozen_stable_at_max_k"].dtype == bool


def test_store_is_a_parquet_dataset_with_every_column(tmp_path):
    """pandas.read_parquet(DIR) reads one row per scenario: id, parameters, status, metrics."""
    spec = parse_sweep(SMALL)
    run_sweep(spec, tmp_path / "out", chunk_size=25)
    frame = pandas.read_parquet(tmp_path / "out")
    assert len(frame) == 80 and sorted(frame["scenario_id"]) == list(range(80))
    expected = ["scenario_id", "tau1", "gamma", "status", "diverged_at_s", "rms_error",
                "max_error", "rms_control", "max_k", "max_kr", "final_k", "final_kr",
                "phase_margin_deg_at_max_k", "phase_reserve_deg_at_max_k", "gain_margin_db_at_max_k",
                "gain_reserve_db_at_max_k", "delay_margin_s_at_max_k", "peak_sensitivity_at_max_k",
                "small_gain_index_at_max_k", "disk_margin_at_max_k", "frozen_stable_at_max_k"]
    assert list(frame.columns) == expected
    manifest = json.loads((tmp_path / "out" / "_manifest.json").read_text())
    assert manifest["spec_digest"] == spec.digest and manifest["scenario_count"] == 80
    assert len(list((tmp_path / "out").glob("chunk-*.parquet"))) == 4


def test_results_identical_whatever_the_chunking_and_threads(tmp_path):
    """Chunk size and thread count change nothing, bit for bit (frozen metrics included)."""
    spec = parse_sweep(SMALL)
    run_sweep(spec, tmp_path / "a", chunk_size=7, workers=1)
    run_sweep(spec, tmp_path / "b", chunk_size=80, workers=2)
    a, _ = read_results(tmp_path / "a")
    b, _ = read_results(tmp_path / "b")
    pandas.testing.assert_frame_equal(a, b, check_exact=True)


def test_scenario_sweep_identical_whatever_the_chunking(tmp_path):
    """A scenario sweep with frozen analysis along the run: chunks of 1 or 6, same bits."""
    spec = parse_sweep({"scenario": str(EXAMPLES / "rohrs_sinusoid.toml"),
                        "base": {"simulation": {"t_final": 1.0}},
                        "axes": {"law": {"gamma": {"range": [0.5, 3.0], "samples": 6}}},
                        "frozen": {"points": 10}})
    run_sweep(spec, tmp_path / "a", chunk_size=1)
    run_sweep(spec, tmp_path / "b", chunk_size=6)
    a, _ = read_results(tmp_path / "a")
    b, _ = read_results(tmp_path / "b")
    assert "worst_phase_reserve_deg" in a.columns
    pandas.testing.assert_frame_equal(a, b, check_exact=True)


def test_resume_computes_only_the_missing_rows(tmp_path):
    """Chunks deleted (as if never written) are recomputed; nothing is duplicated or changed."""
    spec = parse_sweep(SMALL)
    out = tmp_path / "out"
    run_sweep(spec, out, chunk_size=10)
    complete, _ = read_results(out)
    chunks = sorted(out.glob("chunk-*.parquet"))
    for path in chunks[2:5]:
        path.unlink()
    (out / ".tmp-0123.parquet").write_bytes(b"half a file")  # killed while writing
    with pytest.warns(StoreWarning, match="3 chunk.*missing"):
        again = run_sweep(spec, out, chunk_size=13)
    assert (again.already_done, again.computed) == (50, 30) and again.complete
    assert not list(out.glob(".tmp-*"))
    resumed, _ = read_results(out)
    pandas.testing.assert_frame_equal(complete, resumed, check_exact=True)
    assert run_sweep(spec, out).computed == 0  # a finished sweep has nothing left to do


def test_another_spec_into_the_same_directory_is_refused(tmp_path):
    """The manifest ties DIR to the spec's digest; a different spec is refused clearly."""
    run_sweep(parse_sweep(SMALL), tmp_path / "out")
    other = parse_sweep({**SMALL, "base": {"t_final": 3.0}})
    with pytest.raises(RaclabError, match="holds the results of a different sweep spec"):
        run_sweep(other, tmp_path / "out")
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "x.parquet").write_bytes(b"")
    with pytest.raises(RaclabError, match="no _manifest.json"):
        run_sweep(parse_sweep(SMALL), tmp_path / "plain")


def _interruptible_sweep(tmp_path, chunks: int, **popen):
    """`raclab sweep` in a subprocess, returned once ``chunks`` chunk files exist; the general
    engine (a delay axis) makes each chunk take long enough to be caught half way."""
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 5.0\n'
                         '[axes.delay_s]\nvalues = [0.0, 0.002]\n'
                         '[axes.gamma]\nrange = [1.0, 30.0]\nsamples = 60\n')
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "raclab", "sweep", str(spec_path), "--out",
                                str(out), "--chunk-size", "4"], **popen)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(out.glob("chunk-*.parquet"))) < chunks:
        time.sleep(0.02)
    return process, spec_path, out


def test_kill_9_loses_at_most_the_chunk_in_flight(tmp_path):
    """A sweep killed with SIGKILL keeps its finished chunks; rerunning completes it exactly."""
    from raclab.sweep import load_sweep

    process, spec_path, out = _interruptible_sweep(tmp_path, 2, stdout=subprocess.DEVNULL,
                                                   stderr=subprocess.DEVNULL)
    process.send_signal(signal.SIGKILL)
    process.wait()
    kept, _ = read_results(out)
    assert 0 < len(kept) < 120, "the sweep should have been caught half way"
    spec = load_sweep(spec_path)
    again = run_sweep(spec, out, chunk_size=50)
    assert again.already_done == len(kept) and again.complete
    resumed, _ = read_results(out)
    assert resumed["scenario_id"].tolist() == list(range(120))
    run_sweep(spec, tmp_path / "reference", chunk_size=120)
    reference, _ = read_results(tmp_path / "reference")
    pandas.testing.assert_frame_equal(resumed, reference, check_exact=True)


def test_delay_axis_runs_the_general_engine_with_the_same_figures(tmp_path):
    """With a delay axis the general engine runs; at zero delay it gives the kernel's figures."""
    spec = parse_sweep({"benchmark": "actuator-poles", "base": {"t_final": 2.0},
                        "axes": {"delay_s": {"values": [0.0, 0.01]},
                                 "gamma": {"values": [8.0, 60.0]}}})
    frame = evaluate(spec, spec.scenarios())
    kernel = actuator_poles.run(gamma=np.array([8.0, 60.0]), t_final=2.0)
    undelayed = frame[frame["delay_s"] == 0.0]
    for name in ("rms_error", "max_error", "rms_control", "max_k", "final_k", "final_kr"):
        assert np.array_equal(undelayed[name].to_numpy(), getattr(kernel, name)), name
    # the frozen loop at max k now includes the delay: less phase margin, same gain crossover
    assert np.allclose(undelayed["phase_margin_deg_at_max_k"], kernel.phase_margin_deg_at_max_k,
                       rtol=1e-9)
    delayed = frame[frame["delay_s"] == 0.01]
    assert (delayed["phase_margin_deg_at_max_k"].to_numpy()
            < undelayed["phase_margin_deg_at_max_k"].to_numpy()).all()


def test_sampling_period_axis_runs_sampled_data_control(tmp_path):
    """A sample_period_s axis: T_s = dt is the continuous run; a longer T_s costs margin."""
    spec = parse_sweep({"benchmark": "actuator-poles", "base": {"t_final": 2.0},
                        "axes": {"sample_period_s": {"values": [5e-4, 0.01, 0.05]}}})
    frame = evaluate(spec, spec.scenarios())
    kernel = actuator_poles.run(t_final=2.0)
    assert frame["rms_error"].iloc[0] == kernel.rms_error[0]
    assert frame["max_k"].iloc[0] == kernel.max_k[0]
    # the frozen loop carries the ZOH as the delay T_s/2: at the run's own max k, the delay
    # margin left is the continuous loop's minus T_s/2 (the same crossover)
    from raclab.margins import loop_margins

    for _, row in frame.iterrows():
        loop = actuator_poles.frozen_loop(row["max_k"], 1.0, 0.05, 0.02)[0]
        continuous = loop_margins(loop).delay_margin_s
        assert row["delay_margin_s_at_max_k"] == pytest.approx(
            continuous - row["sample_period_s"] / 2, rel=1e-9)
    assert frame["phase_margin_deg_at_max_k"].is_monotonic_decreasing


def test_along_run_frozen_columns(tmp_path):
    """[frozen] along_run adds the worst frozen figures over the recorded instants of each run."""
    from raclab.frozen import frozen_trajectory
    from raclab.simulate import simulate

    spec = parse_sweep({"benchmark": "actuator-poles", "base": {"t_final": 2.0},
                        "axes": {"gamma": {"values": [8.0, 60.0]}},
                        "frozen": {"along_run": True, "points": 40}})
    frame = evaluate(spec, spec.scenarios())
    loop = actuator_poles.adaptive_loop(gamma=60.0)
    result = simulate(loop, t_final=2.0, dt=5e-4, record_points=40)
    summary = frozen_trajectory(loop, result).summary()
    row = frame.iloc[1]
    assert row["worst_phase_reserve_deg"] == summary.worst_phase_reserve_deg
    assert row["worst_small_gain_index"] == summary.worst_small_gain_index
    assert row["crossover_max_rad_s"] == summary.crossover_max_rad_s
    assert row["worst_disk_margin"] == summary.worst_disk_margin > 0.0
    assert frame["first_frozen_unstable_at_s"].isna().all()
    # every run's frozen loops are stable: each has an exact disk margin
    assert (frame["worst_disk_margin"] > 0).all() and (frame["disk_margin_at_max_k"] > 0).all()
    # the instant of the largest k is among those along the run, and PM falls with k
    assert (frame["worst_phase_reserve_deg"] == frame["phase_reserve_deg_at_max_k"]).all()


def test_scenario_sweep_over_the_rohrs_mode(tmp_path):
    """A scenario sweep varies TOML keys; rows match simulating the edited scenario directly."""
    from raclab.config import load_scenario

    spec = parse_sweep({"scenario": str(EXAMPLES / "rohrs_sinusoid.toml"),
                        "base": {"simulation": {"t_final": 3.0}},
                        "axes": {"actuator": {"dynamics": {"0": {"wn": {"values": [10.0, 30.0]}}}},
                                 "law": {"gamma": {"values": [0.5, 2.0]}}},
                        "frozen": {"points": 20}})
    frame = evaluate(spec, spec.scenarios())
    assert len(frame) == 4
    scenario = load_scenario(EXAMPLES / "rohrs_sinusoid.toml")
    import dataclasses

    from raclab.loops import Actuator, SecondOrderMode

    loop = dataclasses.replace(
        scenario.loop, actuator=Actuator((SecondOrderMode(30.0, scenario.loop.actuator.dynamics[0].zeta),)),
        law=dataclasses.replace(scenario.loop.law, gamma=2.0))
    from raclab.simulate import simulate

    direct = simulate(loop, t_final=3.0, dt=1e-3)
    row = frame[(frame["actuator.dynamics.0.wn"] == 30.0) & (frame["law.gamma"] == 2.0)].iloc[0]
    assert row["rms_error"] == direct.metrics["rms_error"][0]
    assert row["final_k_y"] == direct.theta_final[0, 1]
    for column in ("worst_phase_reserve_deg", "phase_margin_deg_final", "small_gain_index_final"):
        assert column in frame.columns
    # a stable frozen loop has a disk margin, along the run and at its end; none without
    stable = frame["first_frozen_unstable_at_s"].isna()
    assert stable.any()
    assert (frame.loc[stable, "worst_disk_margin"] > 0).all()
    assert (frame.loc[~stable, "worst_disk_margin"] == 0).all()
    final = frame["frozen_stable_final"].astype(bool)
    assert (frame.loc[final, "disk_margin_final"] > 0).all()


def test_summary_worst_cases_fractions_and_pareto(tmp_path):
    """The summary's figures are the columns' extremes, fractions and non-dominated rows."""
    spec = parse_sweep({"benchmark": "actuator-poles",
                        "base": {"t_final": 5.0, "sigma": 0.0, "k_lower": -1000.0,
                                 "k_upper": 1000.0, "u_max": 1e9, "tau1": 0.1},
                        "axes": {"gamma": {"values": [2.0, 5.0, 10.0, 20.0, 50.0, 200.0, 500.0]}},
                        "requirements": {"pm_min_deg": 45.0, "rho_max": 1.0}})
    run_sweep(spec, tmp_path / "out")
    summary = summarize(tmp_path / "out")
    frame, _ = read_results(tmp_path / "out")
    ok = frame[frame["status"] == "ok"]
    diverged = frame[frame["status"] == "diverged"]
    assert summary.stored == summary.scenario_count == 7
    assert summary.diverged == len(diverged) > 0
    assert summary.diverged_ranges["gamma"] == (diverged["gamma"].min(), diverged["gamma"].max())
    worst = {w.metric: w for w in summary.worst}
    assert worst["rms_error"].value == ok["rms_error"].max()
    assert worst["phase_reserve_deg_at_max_k"].value == ok["phase_reserve_deg_at_max_k"].min()
    meets = ((frame["status"] == "ok") & frame["frozen_stable_at_max_k"]
             & (frame["phase_reserve_deg_at_max_k"] >= 45.0)
             & (frame["small_gain_index_at_max_k"] < 1.0))
    assert summary.meeting_fraction["all"] == meets.mean()
    # the front by brute force: rows no other row dominates
    objectives = ok[["rms_error", "rms_control", "phase_reserve_deg_at_max_k"]].to_numpy()
    costs = objectives * np.array([1.0, 1.0, -1.0])
    front = [i for i in range(len(costs)) if not any(
        np.all(costs[j] <= costs[i]) and np.any(costs[j] < costs[i]) for j in range(len(costs)))]
    assert sorted(summary.pareto["scenario_id"]) == sorted(ok["scenario_id"].iloc[front])
    text = summary.to_text()
    assert "diverged: " in text and "Pareto front" in text and "all of them" in text


def test_summary_ranks_runs_without_a_reserve_worst(tmp_path):
    """A run whose frozen loop loses stability has no reserve (Ms inf, reserves 0) in its
    columns and in the summary's worst cases, which do not drop it."""
    spec = parse_sweep({"scenario": str(EXAMPLES / "rohrs_sinusoid.toml"),
                        "base": {"simulation": {"t_final": 15.0}},
                        "axes": {"actuator": {"dynamics": {"0": {"wn": {"values": [8.0, 40.0]},
                                                                 "zeta": {"values": [0.3]}}}},
                                 "law": {"gamma": {"values": [0.5, 2.0]}}},
                        "frozen": {"points": 60}})
    run_sweep(spec, tmp_path / "out")
    frame, _ = read_results(tmp_path / "out")
    ok = frame[frame["status"] == "ok"]
    unstable = ok[~ok["frozen_stable_final"].astype(bool)]
    assert len(unstable) and ok["frozen_stable_final"].astype(bool).any()
    assert np.all(unstable["peak_sensitivity_final"] == np.inf)
    assert np.all(unstable["worst_peak_sensitivity"] == np.inf)
    assert np.all(unstable[["phase_reserve_deg_final", "disk_margin_final"]] == 0.0)
    worst = {w.metric: w for w in summarize(tmp_path / "out").worst}
    for column in ("peak_sensitivity_final", "worst_peak_sensitivity"):
        assert worst[column].value == np.inf
        assert worst[column].scenario_id in set(unstable["scenario_id"])
    assert worst["worst_disk_margin"].value == 0.0
    # a manifest edited by hand is held to the requirements registry like any table
    manifest = tmp_path / "out" / "_manifest.json"
    data = json.loads(manifest.read_text())
    data["spec"]["requirements"] = {"pm_min": 45.0}
    manifest.write_text(json.dumps(data))
    with pytest.raises(InvalidValueError, match=r"_manifest\.json: spec\.requirements\.pm_min: "
                       "unknown requirement"):
        summarize(tmp_path / "out")


def test_pareto_front_matches_brute_force():
    """pareto_front agrees with the definition on random points, ties and NaN included."""
    from raclab.sweep import pareto_front

    rng = np.random.default_rng(0)
    values = np.round(rng.random((300, 3)), 1)  # many ties
    values[5, 1] = np.nan
    maximize = [False, True, False]
    costs = np.where(maximize, -values, values)
    expected = []
    for i in range(len(costs)):
        if np.isnan(costs[i]).any():
            continue
        others = costs[~np.isnan(costs).any(axis=1)]
        dominated = np.any(np.all(others <= costs[i], axis=1) & np.any(others < costs[i], axis=1))
        duplicate_before = any(np.array_equal(costs[j], costs[i]) for j in range(i)
                               if not np.isnan(costs[j]).any())
        if not dominated and not duplicate_before:
            expected.append(i)
    found = pareto_front(values, maximize)
    # among exact duplicates one representative is kept
    assert len(found) == len(expected)
    assert {tuple(costs[i]) for i in found} == {tuple(costs[i]) for i in expected}


def test_cli_sweep_and_summary(tmp_path, capsys):
    """`raclab sweep` reports what it stored; `raclab sweep summary` prints and exports JSON."""
    spec = tmp_path / "spec.toml"
    spec.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 2.0\n'
                    '[axes.gamma]\nvalues = [8.0, 60.0]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 0
    text, err = capsys.readouterr()
    assert text.startswith("sweep spec: 2 of 2 scenarios stored in ") and err == ""
    assert main(["sweep", str(spec), "--out", str(out)]) == 0
    assert "(0 run now" in capsys.readouterr()[0]
    assert main(["sweep", "summary", str(out)]) == 0
    text = capsys.readouterr()[0]
    assert text.startswith("sweep spec: 2 of 2 scenarios stored") and "worst cases" in text
    assert main(["sweep", "summary", str(out), "--format", "json"]) == 0
    data = json.loads(capsys.readouterr()[0])
    assert data["stored"] == 2 and data["diverged_fraction"] == 0.0
    assert main(["sweep", "summary", str(tmp_path)]) == 2
    assert "not a sweep directory" in capsys.readouterr()[1]


def test_cli_progress_bar_when_asked(tmp_path):
    """--progress draws a bar with the rate and an ETA on stderr; without a terminal, nothing."""
    spec = tmp_path / "spec.toml"
    spec.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 1.0\n'
                    '[axes.gamma]\nvalues = [1.0, 2.0, 3.0]\n')
    env = dict(os.environ)
    shown = subprocess.run([sys.executable, "-m", "raclab", "sweep", str(spec), "--out",
                            str(tmp_path / "a"), "--chunk-size", "1", "--progress"],
                           capture_output=True, text=True, env=env)
    assert shown.returncode == 0
    assert "3/3 scenarios" in shown.stderr and "/s" in shown.stderr and "ETA" in shown.stderr
    quiet = subprocess.run([sys.executable, "-m", "raclab", "sweep", str(spec), "--out",
                            str(tmp_path / "b")], capture_output=True, text=True, env=env)
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_store_refuses_a_file_as_directory(tmp_path):
    """--out pointing at a file is a clear error."""
    path = tmp_path / "file"
    path.write_text("x")
    with pytest.raises(RaclabError, match="expected a directory"):
        ResultStore(path, parse_sweep(SMALL))


def test_a_failing_chunk_stops_the_sweep_with_the_chunks_before_it_stored(tmp_path, monkeypatch):
    """With two chunks in flight, an error in the third chunk propagates, the first two are
    stored (and only they), and a rerun completes the sweep as an uninterrupted one."""
    import raclab.sweep.execute as execute

    spec = parse_sweep(SMALL)
    calls = []
    real = execute.evaluate

    def failing(spec, rows):
        calls.append(int(rows["scenario_id"].iloc[0]))
        if len(calls) == 3:
            raise MemoryError("out of memory in chunk 3")
        return real(spec, rows)

    monkeypatch.setattr(execute, "evaluate", failing)
    with pytest.raises(MemoryError, match="chunk 3"):
        run_sweep(spec, tmp_path / "out", chunk_size=10, workers=2)
    kept, _ = read_results(tmp_path / "out")
    assert kept["scenario_id"].tolist() == list(range(20))
    monkeypatch.setattr(execute, "evaluate", real)
    again = run_sweep(spec, tmp_path / "out", chunk_size=10, workers=2)
    assert again.already_done == 20 and again.complete
    run_sweep(spec, tmp_path / "reference", chunk_size=80, workers=1)
    pandas.testing.assert_frame_equal(read_results(tmp_path / "out")[0],
                                      read_results(tmp_path / "reference")[0], check_exact=True)
