"""Multi-input loops through the general engine: simulation and frozen-analysis throughput,
as ratios against the same work on single-input loops measured in the same run.

The loops: a diagonal two-input plant (two first-order channels, x_j' = a_j x_j + b_j λ_j u_j)
with a lag on each input, leakage and a box, over a batch of scenarios with Λ drawn in
[0.5, 1.5]. The baseline is the same channels as two single-input loops each (twice the
scenarios, one input each). A two-input loop adapts the cross gains too (its θ̂ has w·m = 8
entries against 2·2 for the two single-input loops), so the ratio is the cost of the
multi-input loop over its two channels alone, not of the same arithmetic.

Printed, single thread (CPU time), warm kernels (compiled before the timing; the first
run's compile, from an empty cache, is printed separately):

* simulate: scenario-steps per second of the two-input batch, and its time over the
  baseline's (two single-input loops per scenario);
* frozen analysis along the runs: frozen loops per second of ``frozen_mimo_trajectories``
  (refine=0: the whole MIMO analysis at the plant input) and of the single-input
  ``frozen_trajectories`` (refine=0) on the baseline, and their ratio.

Run: python benchmarks/mimo_simulation.py [scenarios]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np

from raclab.frozen_mimo import frozen_mimo_trajectories
from raclab.frozen import frozen_trajectories
from raclab.laws import BoxProjection, GradientLaw, SigmaModification
from raclab.loops import (Actuator, AdaptiveLoop, FirstOrderLag, MultiInputLoop, MultiInputPlant,
                          MultiInputReferenceModel, Plant, ReferenceModel, StateFeedback)
from raclab.signals import Sinusoids
from raclab.simulate import simulate

SCENARIOS = 2_000
T_FINAL, DT, POINTS = 10.0, 1e-3, 50
A, B, AM = np.array([1.0, -0.5]), np.array([1.0, 2.0]), np.array([-2.0, -4.0])
REFERENCES = (Sinusoids((1.0,), (0.8,), offset=0.3), Sinusoids((0.5,), (2.5,), offset=-0.2))


def law() -> GradientLaw:
    return GradientLaw(2.0, "lyapunov", modifications=(SigmaModification(0.05),
                                                       BoxProjection(-20.0, 20.0)))


def two_input(lam) -> MultiInputLoop:
    return MultiInputLoop(MultiInputPlant(np.diag(A), np.diag(B), lam),
                          MultiInputReferenceModel(np.diag(AM), np.diag(-AM)), law(),
                          actuators=Actuator(FirstOrderLag(0.05)), references=REFERENCES)


def single_input(lam: float, j: int) -> AdaptiveLoop:
    return AdaptiveLoop(Plant([[A[j]]], [B[j]], input_effectiveness=lam),
                        ReferenceModel([[AM[j]]], [-AM[j]]), StateFeedback(), law(),
                        actuator=Actuator(FirstOrderLag(0.05)), reference=REFERENCES[j])


def cpu(work) -> tuple[float, object]:
    start = time.thread_time()
    out = work()
    return time.thread_time() - start, out


def cold_compile_s() -> float:
    """The first simulate of a two-input loop in a fresh process with an empty cache."""
    code = ("import time; t = time.perf_counter(); import sys; sys.path.insert(0, 'benchmarks'); "
            "import mimo_simulation as m; from raclab.simulate import simulate; "
            "simulate(m.two_input([1.0, 1.0]), t_final=0.01, dt=1e-3); "
            "print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as cache:
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              env={**os.environ, "NUMBA_CACHE_DIR": cache}, check=True)
    return float(done.stdout.strip())


def main() -> None:
    size = int(sys.argv[1]) if len(sys.argv) > 1 else SCENARIOS
    numba.set_num_threads(1)
    lam = np.random.default_rng(1).uniform(0.5, 1.5, size=(size, 2))
    mimo_loops = [two_input(row) for row in lam]
    siso_loops = [single_input(row[j], j) for row in lam for j in (0, 1)]
    for loops in (mimo_loops[:2], siso_loops[:2]):  # compile outside the timing
        simulate(loops, t_final=0.01, dt=DT)
    steps = round(T_FINAL / DT)
    mimo_s, _ = cpu(lambda: simulate(mimo_loops, t_final=T_FINAL, dt=DT, record_points=POINTS))
    siso_s, _ = cpu(lambda: simulate(siso_loops, t_final=T_FINAL, dt=DT, record_points=POINTS))
    print(f"simulate, {size} two-input scenarios, {steps} Euler steps, one thread:")
    print(f"  two-input loops: {mimo_s:.2f} s CPU, {size * steps / mimo_s:,.0f} scenario-steps/s")
    print(f"  the same channels as {2 * size} single-input loops: {siso_s:.2f} s CPU")
    print(f"  two-input / two single-input: {mimo_s / siso_s:.2f}x")
    count = min(size, 200)
    mimo_part, siso_part = mimo_loops[:count], siso_loops[:2 * count]
    mimo_run = simulate(mimo_part, t_final=T_FINAL, dt=DT, record_points=POINTS)
    siso_run = simulate(siso_part, t_final=T_FINAL, dt=DT, record_points=POINTS)
    frozen_mimo_s, mimo_frozen = cpu(lambda: frozen_mimo_trajectories(mimo_part, mimo_run, refine=0))
    frozen_siso_s, siso_frozen = cpu(lambda: frozen_trajectories(siso_part, siso_run, refine=0))
    mimo_n = sum(t.t.size for t in mimo_frozen)
    siso_n = sum(t.t.size for t in siso_frozen)
    print(f"frozen analysis along {count} runs ({POINTS} recorded instants each), one thread:")
    print(f"  MIMO (stability, loop at a time, disk margin, σ peaks, ρ): {mimo_n / frozen_mimo_s:,.0f} loops/s")
    print(f"  single-input (loop_margins, ρ): {siso_n / frozen_siso_s:,.0f} loops/s")
    print(f"  MIMO loop / single-input loop: {(frozen_mimo_s / mimo_n) / (frozen_siso_s / siso_n):.1f}x the time")
    print(f"first simulate of a two-input loop, empty cache (compile): {cold_compile_s():.1f} s wall")


if __name__ == "__main__":
    main()
