"""Wall time of a 10,000-scenario sweep of the actuator-poles benchmark, locally and on Dask.

The sweep: tau1 on a grid of 5 values times 2,000 Latin-hypercube samples of gamma in
[1, 60] (sigma = 0.15), 40,000 Euler steps each (dt = 5e-4 s, t_final = 20 s), the exact
frozen loop at the largest gain of every run included, written as Parquet chunks of 1,000
scenarios. Measured:

1. ``raclab.sweep.run_sweep`` locally on all cores, into a fresh directory (after one small
   warm-up sweep so that numba's cached kernels are loaded), and again as the end-to-end
   command ``raclab sweep SPEC --out DIR`` (process start-up and imports included);
2. the same sweep on an embedded Dask LocalCluster with one worker process per core (one
   numba thread each), cluster start-up included and excluded;
3. that both stores hold the same rows, bit for bit;
4. a 10,000-scenario sweep of a scenario file (``examples/rohrs_sinusoid.toml`` over the
   unmodeled mode's frequency and damping and the adaptation gain, Latin hypercube, 15 s
   Euler runs at dt = 1e-3 as the file says), as the ``raclab sweep`` command, and its time
   as a ratio of the benchmark sweep's command above (issue 13 asks at most 3x): first with
   frozen margins at 100 instants along every run (``[frozen] points = 100, refine = 0``,
   the issue's workload), then with the sweep's default ``refine = 1`` (each figure's worst
   recorded instant then located at the simulation's step: a second simulation and about
   90 more frozen loops per run).

Run: python benchmarks/sweep_throughput.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas

from raclab.sweep import parse_sweep, read_results, run_sweep

SPEC = {"benchmark": "actuator-poles", "base": {"sigma": 0.15},
        "axes": {"tau1": {"values": [0.02, 0.035, 0.05, 0.075, 0.1]},
                 "gamma": {"range": [1.0, 60.0], "samples": 2000}},
        "sampling": {"seed": 7}}
STEPS = 40_000
GOAL_S = 10.0

TOML = """benchmark = "actuator-poles"
[base]
sigma = 0.15
[axes.tau1]
values = [0.02, 0.035, 0.05, 0.075, 0.1]
[axes.gamma]
range = [1.0, 60.0]
samples = 2000
[sampling]
seed = 7
"""

SCENARIO_TOML = """scenario = "{scenario}"
[base]
simulation.t_final = 15.0
[axes.actuator.dynamics.0.wn]
range = [8.0, 40.0]
samples = 10000
[axes.actuator.dynamics.0.zeta]
range = [0.3, 1.0]
samples = 10000
[axes.law.gamma]
range = [0.5, 2.0]
samples = 10000
[frozen]
points = 100
refine = {refine}
"""


def timed_command(spec_path: Path, out: Path) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "raclab", "sweep", str(spec_path), "--out", str(out)],
                   check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    spec = parse_sweep(SPEC)
    cores = os.cpu_count()
    print(f"sweep: {spec.size} scenarios x {STEPS} Euler steps, frozen loop at max k, "
          f"{cores} cores")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        warm = parse_sweep({**SPEC, "axes": {"gamma": {"values": [8.0, 60.0]}}})
        run_sweep(warm, tmp / "warm")

        local = run_sweep(spec, tmp / "local")
        rate = spec.size * STEPS / local.wall_time_s
        verdict = "meets" if local.wall_time_s < GOAL_S else "misses"
        print(f"local run_sweep: {local.wall_time_s:.2f} s, {rate / 1e6:.0f}M Euler steps/s, "
              f"{spec.size / local.wall_time_s:.0f} scenarios/s ({verdict} the {GOAL_S:g} s goal)")

        (tmp / "spec.toml").write_text(TOML)
        command = timed_command(tmp / "spec.toml", tmp / "cli")
        print(f"raclab sweep (whole command, start-up and imports included): {command:.2f} s")

        start = time.perf_counter()
        dask = run_sweep(spec, tmp / "dask", dask_local=cores)
        total = time.perf_counter() - start
        print(f"Dask LocalCluster({cores} workers x 1 thread): {total:.2f} s including cluster "
              f"start-up and shut-down; overhead over the local run {total - local.wall_time_s:+.2f} s")

        a, _ = read_results(tmp / "local")
        b, _ = read_results(tmp / "dask")
        c, _ = read_results(tmp / "cli")
        same = a.equals(b) and a.equals(c)
        pandas.testing.assert_frame_equal(a, b, check_exact=True)
        print(f"identical rows local / CLI / Dask: {'yes' if same else 'NO'}")
        print(f"diverged: {(a['status'] != 'ok').sum()}; dask backend: {dask.backend}")

        scenario = Path(__file__).resolve().parents[1] / "examples" / "rohrs_sinusoid.toml"
        for refine, label in ((0, "frozen margins at 100 instants each"),
                              (1, "the same, each figure's worst refined at the step")):
            path = tmp / f"scenario_sweep_{refine}.toml"
            path.write_text(SCENARIO_TOML.format(scenario=scenario, refine=refine))
            seconds = timed_command(path, tmp / f"scenario_{refine}")
            print(f"raclab sweep of a scenario file (the Rohrs loop, 10,000 scenarios, 15 s, "
                  f"{label}): {seconds:.2f} s, {10_000 / seconds:.0f} scenarios/s; "
                  f"{seconds / command:.1f}x the benchmark sweep's command"
                  + (" (issue 13 asks at most 3x)" if refine == 0 else ""))

if __name__ == "__main__":
    main()
