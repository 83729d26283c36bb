"""Frozen 2×2 loops per second: raclab.mimo's whole analysis against python-control.

The loops are the spinning satellite of MATLAB's diskmargin example, P(s; a) =
ss([[0, a], [-a, 0]], I, [[1, a], [-a, 1]], 0) with K = [[1, -2], [0, 1]], over 1,000 spin
rates a in [5, 15]. raclab computes per loop: closed-loop stability, the loop-at-a-time
margins at the input and output, the four σ_max peaks and the multiloop input disk margin.
python-control's MIMO ``disk_margins`` (μ by SLICOT, on a 500-point grid) is timed in the
same run where slycot is installed; without it, its SISO ``disk_margins`` on the two
loop-at-a-time loops of each frozen loop stands in. Then a batch of 10,000 satellites (spin
rates in [5, 15]): the whole analysis in one ``mimo_margins_of`` call and the multiloop
disk margins alone in one ``multiloop_disk_margins`` call, each beside the same analysis one
loop at a time and python-control's MIMO ``disk_margins`` rate of the first part, with the
largest difference between the batch's α and the one by one α (0: each loop's figures are
its own). Last, the first part's loops with input delays of 10 and 20 ms through
``delayed_mimo_margins_of`` (stability, peaks, disk margin and channels at the input),
beside the rational input analysis of the same loops without delay.
Run: python benchmarks/mimo_margins.py [number of loops]
"""

from __future__ import annotations

import importlib.util
import sys
import time

import control
import numpy as np

from raclab import mimo

N_LOOPS = 1_000
BATCH = 10_000
GRID = np.logspace(-2, 3, 500)
GAIN = np.array([[1.0, -2.0], [0.0, 1.0]])
DELAYS = (0.01, 0.02)


def satellite(rate: float) -> mimo.StateSpace:
    return mimo.StateSpace([[0.0, rate], [-rate, 0.0]], np.eye(2),
                           [[1.0, rate], [-rate, 1.0]], np.zeros((2, 2)))


def has_mimo_disk_margins() -> bool:
    """python-control's MIMO disk_margins needs slycot."""
    return importlib.util.find_spec("slycot") is not None


def main() -> None:
    size = int(sys.argv[1]) if len(sys.argv) > 1 else N_LOOPS
    plants = [satellite(rate) for rate in np.linspace(5.0, 15.0, size)]
    mimo.mimo_margins(plants[0], GAIN)  # compile (or load numba's cache) outside the timing
    start = time.perf_counter()
    ours = [mimo.mimo_margins(plant, GAIN) for plant in plants]
    ours_rate = size / (time.perf_counter() - start)

    gain = control.ss([], [], [], GAIN)
    if has_mimo_disk_margins():
        what = "MIMO disk_margins (mu, 500 frequencies)"
        start = time.perf_counter()
        reference = [control.disk_margins(gain * control.ss(p.a, p.b, p.c, p.d), GRID)[0]
                     for p in plants]
        difference = max(abs(r - o.disk.alpha) for r, o in zip(reference, ours))
    else:
        what = "SISO disk_margins on the 2 loop-at-a-time loops (500 frequencies; no slycot)"
        channels = [[loop.to_control() for loop in result.input_loops.loops] for result in ours]
        start = time.perf_counter()
        reference = [[control.disk_margins(loop, GRID)[0] for loop in pair] for pair in channels]
        difference = max(abs(r - m.disk_margin) for pair, result in zip(reference, ours)
                         for r, m in zip(pair, result.input_loops.channels))
    control_rate = size / (time.perf_counter() - start)

    alphas = np.array([result.disk.alpha for result in ours])
    gaps = np.array([result.disk.relative_gap for result in ours])
    print(f"loops: {size} spinning satellites, spin rate in [5, 15], K = [[1, -2], [0, 1]]")
    print(f"raclab.mimo.mimo_margins: {ours_rate:,.0f} loops/s (multiloop disk margin "
          f"{alphas.min():.4f}..{alphas.max():.4f}, largest relative gap of its bounds "
          f"{gaps.max():.1e})")
    print(f"python-control {what}: {control_rate:,.0f} loops/s")
    print(f"ratio: {ours_rate / control_rate:.2f}x; largest disk-margin difference "
          f"{difference:.1e} (python-control reads a grid)")

    batch = [(satellite(rate), GAIN) for rate in np.linspace(5.0, 15.0, BATCH)]
    for name, analysis, single in (
            ("mimo_margins_of (the whole analysis)", mimo.mimo_margins_of,
             lambda plant, gain: mimo.mimo_margins(plant, gain)),
            ("multiloop_disk_margins", mimo.multiloop_disk_margins,
             lambda plant, gain: mimo.multiloop_disk_margin(plant, gain))):
        start = time.perf_counter()
        results = analysis(batch)
        batch_rate = BATCH / (time.perf_counter() - start)
        start = time.perf_counter()
        singles = [single(plant, gain) for plant, gain in batch[:size]]
        single_rate = size / (time.perf_counter() - start)
        alpha = [getattr(r, "disk", r).alpha for r in results[:size]]
        same = max(abs(a - getattr(b, "disk", b).alpha) for a, b in zip(alpha, singles))
        print(f"raclab.mimo.{name}, a batch of {BATCH:,}: {batch_rate:,.0f} loops/s "
              f"({batch_rate / single_rate:.1f}x one loop at a time, {single_rate:,.0f} loops/s;"
              f" largest difference of α {same:.1e}); {batch_rate / control_rate:.0f}x "
              f"python-control's {'MIMO disk_margins' if has_mimo_disk_margins() else 'stand-in'}")

    # the same loops with a transport delay on each input: not rational, so the delayed
    # analysis (argument-principle stability, the frequency response on a grid resolving
    # the delays) against the rational one of the loops without them, at the plant input
    delayed = [(plant, GAIN) for plant in plants]
    start = time.perf_counter()
    found = mimo.delayed_mimo_margins_of(delayed, [DELAYS] * size)
    delayed_rate = size / (time.perf_counter() - start)
    start = time.perf_counter()
    pairs = [(plant, GAIN) for plant in plants]
    mimo.loops_at_a_time(pairs), mimo.multiloop_disk_margins(pairs), mimo.peaks_at(pairs, "input")
    rational_rate = size / (time.perf_counter() - start)
    alphas = np.array([result.disk_margin.alpha for result in found])
    print(f"raclab.mimo.delayed_mimo_margins_of, the {size:,} satellites with input delays "
          f"{list(DELAYS)} s: {delayed_rate:,.0f} loops/s, {delayed_rate / rational_rate:.2f}x "
          f"the rational input analysis of the loops without delay ({rational_rate:,.0f} "
          f"loops/s); disk margin {alphas.min():.4f}..{alphas.max():.4f}, "
          f"{sum(r.closed_loop_stable for r in found)} of {size} stable")


if __name__ == "__main__":
    main()
