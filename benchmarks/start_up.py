"""Start-up and compile figures of raclab, each beside a baseline measured in the same run.

1. ``import raclab`` and ``raclab --help`` against ``import numpy, numba`` (fresh processes,
   best of 7; issue 13 asks at most 1.3x);
2. a fresh install's first commands, with an empty numba cache (``NUMBA_CACHE_DIR`` set to a
   new directory, which also holds raclab's generated kernels): CPU time of the whole process,
   compiles included, of ``raclab check examples/actuator_poles_robustified.toml`` (asks under
   20 s) and ``raclab simulate examples/rohrs_sinusoid.toml`` (under 8 s), then the same
   commands again with the cache they filled (the baseline: what is left once compiled);
3. ``frozen_trajectory`` of 2,000 instants of the benchmark loop after a warm-up (asks under
   30 ms), without and with the refinement at the simulation's step.

Run: python benchmarks/start_up.py
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = (("check", "examples/actuator_poles_robustified.toml", 20.0),
            ("simulate", "examples/rohrs_sinusoid.toml", 8.0))


def best_start(code: str, repeats: int = 7) -> float:
    """Shortest wall time of a fresh ``python -c code``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return min(times)


def command_cpu(arguments, env) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one ``raclab`` command run to its end."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "raclab", *arguments], cwd=ROOT, env=env, check=False,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), wall


def frozen_figures() -> tuple[float, float]:
    """Best time of frozen_trajectory over 2,000 instants, without and with refinement."""
    from raclab.benchmarks.actuator_poles import adaptive_loop
    from raclab.frozen import frozen_trajectory
    from raclab.simulate import simulate

    loop = adaptive_loop()
    result = simulate(loop, t_final=20.0, dt=5e-4, record_points=2000)
    out = []
    for refine in (False, True):
        frozen_trajectory(loop, result, refine=refine)  # warm-up: compile or load
        times = []
        for _ in range(5):
            start = time.perf_counter()
            frozen_trajectory(loop, result, refine=refine)
            times.append(time.perf_counter() - start)
        out.append(min(times))
    return out[0], out[1]


def main() -> None:
    base = best_start("import numpy, numba")
    package = best_start("import raclab")
    usage = best_start("import sys; sys.argv = ['raclab', '--help']\n"
                       "from raclab._main import main\ntry:\n    main()\nexcept SystemExit:\n    pass")
    print(f"import numpy, numba: {base:.3f} s; import raclab: {package:.3f} s "
          f"({package / base:.2f}x); raclab --help: {usage:.3f} s ({usage / base:.2f}x; "
          f"issue 13 asks <= 1.3x)")

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for command, path, goal in COMMANDS:
            cold, cold_wall = command_cpu([command, path], env)
            warm, warm_wall = command_cpu([command, path], env)
            print(f"raclab {command} {path}: empty cache {cold:.1f} s CPU ({cold_wall:.1f} s wall; "
                  f"asks < {goal:g} s), cached {warm:.1f} s CPU ({warm_wall:.1f} s wall): "
                  f"{cold / warm:.1f}x the cached run")

    plain, refined = frozen_figures()
    print(f"frozen_trajectory, 2,000 instants: {plain * 1e3:.1f} ms, with refinement "
          f"{refined * 1e3:.1f} ms (asks < 30 ms)")


if __name__ == "__main__":
    main()
