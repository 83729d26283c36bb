"""Euler steps per second of raclab's actuator-poles benchmark, against the spec's C++ listing.

Measures, with the frozen-loop metrics included (``run()`` always computes them):

1. one scenario, ``raclab.benchmarks.actuator_poles.run(gamma=8.0, sigma=0.15)``:
   40,000 Euler steps (dt = 5e-4 s, t_final = 20 s); warmed up once, best of several;
2. a batch of 2,000 scenarios, ``run(gamma=np.linspace(1, 60, 2000), sigma=0.15)``; best of 3;
   then the same benchmark as 2,000 ``AdaptiveLoop`` objects through ``raclab.simulate``,
   Euler and RK4 (``run`` builds them and calls it: the path every user loop takes), and
   through the benchmark's former dedicated kernel (``_dedicated_kernel.py``, the baseline
   issue 13 measures the general engine against), checking both give the same figures;
3. the general engine with φ = (x, |x|x) as the library's terms, and as a user function
   returning an array or a tuple (the time ratio to the library terms);
4. if g++ and the spec are available: the spec's C++ listing (section 12), read from the spec
   file at run time (``../shared/spec/robust-adaptive-lesson.txt`` from the repository root,
   or ``$RACLAB_SPEC``), compiled in a temporary directory with ``g++ -std=c++17 -O2`` and
   timed, both as whole processes (each runs the listing's two cases) and in-process (a temp
   copy whose main loops ``runCase``), giving the time 2,000 sequential C++ runs would take
   and the speed-up of the raclab batch over it.

Run: python benchmarks/simulation_throughput.py
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import _dedicated_kernel
import _spec_cpp
from raclab.benchmarks import actuator_poles
from raclab.laws import GradientLaw
from raclab.loops import AdaptiveLoop, Plant, ReferenceModel, Regressor, StateFeedback
from raclab.signals import Sinusoids
from raclab.simulate import simulate

STEPS_PER_CASE = 40_000  # int(t_final / dt) = int(20 / 5e-4)
BATCH = 2_000
SINGLE_REPEATS = 7
BATCH_REPEATS = 3
PROCESS_RUNS = 50  # sequential executions of the listing's binary
LISTING_CASES = 2  # the listing's main runs "robustified" and "aggressive_plain"
IN_PROCESS_CASES = 1_000  # runCase calls in the patched copy's timed loop
GOAL = 3.0  # speed-up the issue asks for
ENGINE_BATCH = 2_000  # scenarios for the general engine's figure (issue 13: a batch of 2,000)


def best_time(function, repeats: int) -> float:
    """Shortest wall time, in seconds, of ``repeats`` calls of ``function``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def time_single() -> float:
    """Best time of one robustified scenario, after a warm-up call."""
    actuator_poles.run(gamma=8.0, sigma=0.15)  # numba compile or cache load
    return best_time(lambda: actuator_poles.run(gamma=8.0, sigma=0.15), SINGLE_REPEATS)


def time_batch() -> float:
    """Best time of the 2,000-scenario gamma sweep (one batched call)."""
    gamma = np.linspace(1.0, 60.0, BATCH)
    actuator_poles.run(gamma=gamma[:2], sigma=0.15)  # the batch signature, compiled or loaded
    return best_time(lambda: actuator_poles.run(gamma=gamma, sigma=0.15), BATCH_REPEATS)


def time_dedicated() -> float:
    """Best time of the 2,000-scenario gamma sweep through the former dedicated kernel (the
    simulation alone), after checking its figures equal ``run``'s bit for bit."""
    gamma = np.linspace(1.0, 60.0, BATCH)
    columns = {name: np.full(BATCH, value) for name, value in (
        ("a", 1.0), ("am", 2.0), ("bm", 2.0), ("tau1", 0.05), ("tau2", 0.02), ("sigma", 0.15),
        ("k_lower", 0.0), ("k_upper", 10.0), ("u_max", 30.0), ("dt", 5e-4), ("t_final", 20.0))}
    columns["gamma"] = gamma

    def dedicated():
        return _dedicated_kernel.simulate_batch(*(columns[name] for name in (
            "a", "am", "bm", "tau1", "tau2", "gamma", "sigma", "k_lower", "k_upper", "u_max",
            "dt", "t_final")))

    metrics, _ = dedicated()  # compile or load the cache
    table = actuator_poles.run(gamma=gamma, sigma=0.15)
    same = all(np.array_equal(metrics[:, i], getattr(table, name))
               for i, name in enumerate(actuator_poles.SIMULATION_COLUMNS))
    print(f"former dedicated kernel and raclab.benchmarks.actuator_poles.run, {BATCH:,} "
          f"scenarios: {'the same figures, bit for bit' if same else 'DIFFERENT figures'}")
    return best_time(dedicated, BATCH_REPEATS)


def time_engine(method: str, record_points: int = 2000) -> float:
    """Best time of the benchmark through the general engine, ENGINE_BATCH scenarios, with
    the default trace of 2,000 points per run, or ``record_points`` (1: what the dedicated
    kernel kept, as ``run`` and a sweep run it)."""
    loops = [actuator_poles.adaptive_loop(gamma=g, sigma=0.15)
             for g in np.linspace(1.0, 60.0, ENGINE_BATCH)]
    kwargs = dict(t_final=20.0, dt=5e-4, method=method, record_points=record_points)
    simulate(loops[:2], **kwargs)  # compile or load the cache
    return best_time(lambda: simulate(loops, **kwargs), 3)


def time_processes(binary: Path, runs: int) -> list[float]:
    """Wall time of each of ``runs`` sequential executions of ``binary`` (launch included)."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run([str(binary)], check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return times


def time_in_process(binary: Path, cases: int) -> float:
    """Seconds per runCase measured inside the patched binary (no process start-up)."""
    output = subprocess.run([str(binary), str(cases)], check=True, capture_output=True,
                            text=True).stdout
    seconds = float(output.split()[0])
    return seconds / cases


def cpp_figures(batch_seconds: float) -> float | None:
    """Build and time the spec's C++ listing, print the comparison with the raclab batch;
    return its in-process seconds per case (None when it cannot be built)."""
    root = Path(__file__).resolve().parents[1]
    spec = _spec_cpp.spec_path(root)
    compiler = _spec_cpp.find_compiler()
    if not spec.is_file():
        print(f"C++ comparison skipped: spec not found at {spec} (set ${_spec_cpp.SPEC_ENV})")
        return None
    if compiler is None:
        print("C++ comparison skipped: g++ not found on PATH")
        return None

    listing = _spec_cpp.extract_listing(spec.read_text())
    with tempfile.TemporaryDirectory(prefix="raclab-cpp-") as directory:
        directory = Path(directory)
        try:
            plain = _spec_cpp.compile_source(compiler, listing, directory, "listing")
            looped = _spec_cpp.compile_source(
                compiler, _spec_cpp.in_process_variant(listing), directory, "listing_looped")
        except subprocess.CalledProcessError as error:
            print(f"C++ comparison skipped: g++ failed:\n{error.stderr}")
            return None
        time_processes(plain, 1)  # page the binary in
        one_run = time_processes(plain, 1)[0]
        runs = time_processes(plain, PROCESS_RUNS)
        per_case_in_process = min(time_in_process(looped, IN_PROCESS_CASES) for _ in range(3))

    flags = " ".join(_spec_cpp.COMPILE_FLAGS)
    per_case_one = one_run / LISTING_CASES
    per_case_process = statistics.mean(runs) / LISTING_CASES
    sequential_process = per_case_process * BATCH
    sequential_in_process = per_case_in_process * BATCH
    print(f"C++ listing from {spec} ({listing.count(chr(10))} lines), g++ {flags}")
    print(f"  one execution (2 cases x {STEPS_PER_CASE:,} steps + 2 frozen grids of 24,000 "
          f"points): {one_run * 1e3:.2f} ms -> {per_case_one * 1e3:.3f} ms per case")
    print(f"  {PROCESS_RUNS} sequential executions: mean {statistics.mean(runs) * 1e3:.2f} ms, "
          f"min {min(runs) * 1e3:.2f} ms per execution "
          f"-> {per_case_process * 1e3:.3f} ms per case [process-inclusive]")
    print(f"  patched temp copy, runCase looped {IN_PROCESS_CASES:,}x in main (gamma 1..60, "
          f"sigma 0.15): {per_case_in_process * 1e3:.3f} ms per case [in-process]")
    print(f"  2,000 sequential runs of the C++ listing would take "
          f"{sequential_process:.2f} s [process-inclusive: {PROCESS_RUNS}-execution mean / 2 "
          f"x 2,000]")
    print(f"  2,000 sequential runs of the C++ listing would take "
          f"{sequential_in_process:.2f} s [in-process estimate: looped runCase x 2,000]")
    for label, seconds in (("process-inclusive", sequential_process),
                           ("in-process", sequential_in_process)):
        speedup = seconds / batch_seconds
        verdict = "meets" if speedup >= GOAL else "misses"
        print(f"speed-up of the raclab batch ({BATCH:,} scenarios, {batch_seconds:.2f} s) vs "
              f"C++ sequential [{label}]: {speedup:.1f}x ({verdict} the >= {GOAL:.0f}x goal)")
    return per_case_in_process


@numba.njit
def state_and_abs_square(x):
    """The library's ("state", "abs_state_times_state") terms as a user function (an array)."""
    return np.array([x[0], abs(x[0]) * x[0]])


@numba.njit
def state_and_abs_square_tuple(x):
    """The same terms returned as a tuple: no array allocated at each step."""
    return x[0], abs(x[0]) * x[0]


def regressor_loop(regressor, gamma: float):
    """x' = x + u + θ*ᵀφ(x) with φ = (x, |x|x), the controller cancelling the same φ."""
    return AdaptiveLoop(
        plant=Plant([[1.0]], [1.0], regressor=regressor, theta_star=(0.5, -0.2)),
        reference_model=ReferenceModel([[-2.0]], [2.0]), controller=StateFeedback(regressor),
        law=GradientLaw(gamma, "output"), reference=Sinusoids((0.5,), (1.0,), offset=1.0))


def time_regressors() -> dict:
    """Best time of each form of φ over ENGINE_BATCH scenarios (40,000 Euler steps each)."""
    forms = {
        "library terms": Regressor(("state", "abs_state_times_state")),
        "user function (array)": Regressor(("function",), function=state_and_abs_square,
                                           function_size=2),
        "user function (tuple)": Regressor(("function",), function=state_and_abs_square_tuple,
                                           function_size=2)}
    seconds = {}
    for name, regressor in forms.items():
        loops = [regressor_loop(regressor, g) for g in np.linspace(1.0, 20.0, ENGINE_BATCH)]
        simulate(loops[:2], t_final=20.0, dt=5e-4)  # compile or load the cache
        seconds[name] = best_time(lambda: simulate(loops, t_final=20.0, dt=5e-4), 3)
        print(f"raclab.simulate, phi = {name}, batch of {ENGINE_BATCH:,}: {seconds[name]:.3f} s")
    return seconds


def main() -> None:
    print(f"cores (os.cpu_count()): {os.cpu_count()}; "
          f"numba threads (numba.get_num_threads()): {numba.get_num_threads()}")
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, numba {numba.__version__}")

    single = time_single()
    print(f"raclab, 1 scenario (gamma 8, sigma 0.15; {STEPS_PER_CASE:,} steps, frozen metrics "
          f"included): {single * 1e3:.2f} ms best of {SINGLE_REPEATS} "
          f"-> {STEPS_PER_CASE / single:,.0f} steps/s")

    batch = time_batch()
    steps = BATCH * STEPS_PER_CASE
    print(f"raclab, batch of {BATCH:,} (gamma linspace(1, 60), sigma 0.15; {steps:,} steps, "
          f"frozen metrics included): {batch:.3f} s best of {BATCH_REPEATS} "
          f"-> {steps / batch:,.0f} steps/s ({batch / BATCH * 1e3:.3f} ms per scenario)")

    dedicated_seconds = time_dedicated()
    print(f"former dedicated kernel (simulation only), batch of {BATCH:,}: "
          f"{dedicated_seconds:.3f} s -> {BATCH * STEPS_PER_CASE / dedicated_seconds:,.0f} steps/s")

    engine = {}
    for method, record_points in (("euler", 2000), ("euler", 1), ("rk4", 2000)):
        seconds = time_engine(method, record_points)
        steps = ENGINE_BATCH * STEPS_PER_CASE
        engine[method, record_points] = steps / seconds
        print(f"raclab.simulate (general engine, the same benchmark as an AdaptiveLoop), "
              f"{method}, batch of {ENGINE_BATCH:,}, {record_points:,}-point trace: "
              f"{seconds:.3f} s -> {steps / seconds:,.0f} steps/s")

    regressors = time_regressors()
    cpp_case = cpp_figures(batch)
    dedicated = BATCH * STEPS_PER_CASE / dedicated_seconds
    print("\nratios, measured in this run (issue 13 asks >= 5x, >= 0.7x and >= 0.25x):")
    if cpp_case is not None:
        cpp_rate = STEPS_PER_CASE / cpp_case
        print(f"  general engine (Euler) / C++ listing single thread: "
              f"{engine['euler', 2000] / cpp_rate:.2f}x")
    print(f"  general engine (Euler) / the former dedicated kernel: "
          f"{engine['euler', 2000] / dedicated:.3f}x with the default trace, "
          f"{engine['euler', 1] / dedicated:.3f}x keeping what the dedicated kernel kept")
    print(f"  general engine RK4 / Euler (steps/s): "
          f"{engine['rk4', 2000] / engine['euler', 2000]:.3f}x")
    for form in ("user function (array)", "user function (tuple)"):
        print(f"  time of a {form} / the same library terms (issue 13 asks <= 1.5x): "
              f"{regressors[form] / regressors['library terms']:.2f}x")


if __name__ == "__main__":
    main()
