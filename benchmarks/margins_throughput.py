"""Frozen loops per second: raclab's batched loop_margins against python-control.

The loop is the spec's L(s; k) = k/((s+1)(1+0.05s)(1+0.02s)) over 10,000 values of k.
Prints both rates, the rate on the same loops with a 2.5 ms delay, the speed-up and the largest phase-margin difference (degrees), and
the wall time of `raclab benchmark`. Run: python benchmarks/margins_throughput.py
"""

from __future__ import annotations

import subprocess
import sys
import time

import control
import numpy as np

import raclab

N_LOOPS = 10_000
N_CONTROL = 1_000  # python-control is timed on a subset; its rate is per loop
DELAY_S = 0.0025  # the delayed variant of the same loops: L(s; k)·e^{-sτ}


def main() -> None:
    plant = raclab.TransferFunction([1.0], np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1]))
    gains = np.linspace(0.1, 60.0, N_LOOPS)
    loops = gains * plant
    raclab.loop_margins(loops[:10])  # compile (or load the numba cache) outside the timing
    runs = []
    for _ in range(5):
        start = time.perf_counter()
        ours = raclab.loop_margins(loops)
        runs.append(time.perf_counter() - start)
    ours_rate = N_LOOPS / min(runs)

    delayed = raclab.TransferFunction(loops.num, loops.den, np.full(N_LOOPS, DELAY_S))
    raclab.loop_margins(delayed[:10])
    delayed_runs = []
    for _ in range(3):
        start = time.perf_counter()
        raclab.loop_margins(delayed)
        delayed_runs.append(time.perf_counter() - start)
    delayed_rate = N_LOOPS / min(delayed_runs)

    subset = np.linspace(0, N_LOOPS - 1, N_CONTROL).astype(int)
    base = plant.to_control()
    control_runs = []
    for _ in range(3):  # best of three, as for raclab: the machine's noise hits both alike
        start = time.perf_counter()
        reference = [control.stability_margins(gains[i] * base)[1] for i in subset]
        control_runs.append(time.perf_counter() - start)
    control_rate = N_CONTROL / min(control_runs)
    reference = np.asarray(reference, dtype=float)
    mine = ours.phase_margin_deg[subset]
    finite = np.isfinite(reference)
    # below k = 1 neither finds a gain crossover: both report an infinite phase margin
    assert np.array_equal(finite, np.isfinite(mine)), "the loops with a crossover differ"
    difference = np.max(np.abs(reference[finite] - mine[finite]))

    print(f"loops: {N_LOOPS} values of k on k/((s+1)(1+0.05s)(1+0.02s)), k in [0.1, 60]")
    print(f"raclab.loop_margins (batched, all fields): {ours_rate:12,.0f} loops/s "
          f"({min(runs) * 1e3:.1f} ms for {N_LOOPS})")
    print(f"raclab.loop_margins, delay {DELAY_S:g} s:     {delayed_rate:12,.0f} delayed loops/s "
          f"({min(delayed_runs) * 1e3:.1f} ms for {N_LOOPS})")
    print(f"control.stability_margins (one by one):    {control_rate:12,.0f} loops/s")
    print(f"speed-up: {ours_rate / control_rate:.0f}x")
    print(f"largest phase-margin difference: {difference:.3e} deg "
          f"({finite.sum()} loops with a gain crossover)")

    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "raclab", "benchmark"], check=True,
                   stdout=subprocess.DEVNULL)
    print(f"`raclab benchmark` wall time: {time.perf_counter() - start:.2f} s")


if __name__ == "__main__":
    main()
