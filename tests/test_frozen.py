"""Frozen analysis along a run: definitions, the small-gain index, summaries."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from raclab import TransferFunction, loop_margins
from raclab.benchmarks import actuator_poles, rohrs
from raclab.frozen import frozen_trajectory, small_gain_indices
from raclab.loops import Actuator, FirstOrderLag, TransportDelay
from raclab.simulate import simulate

# Routh on (s+1)(s²+30s+229) − 458·k_y = s³ + 31s² + 259s + 229 − 458·k_y:
# stable iff 31·259 > 229 − 458·k_y, i.e. −k_y < 7800/458.
ROHRS_CRITICAL_KY = -7800.0 / 458.0


@pytest.fixture(scope="module")
def benchmark_runs():
    loops = [actuator_poles.adaptive_loop(gamma=8.0, sigma=0.15),
             actuator_poles.adaptive_loop(gamma=60.0, sigma=0.0)]
    return loops, simulate(loops, t_final=20.0, dt=5e-4, record_points=500)


def test_trajectory_equals_margins_of_each_frozen_loop(benchmark_runs):
    """At every sampled instant PM and GM are those of k̂(t)/((s+1)(1+0.05s)(1+0.02s))."""
    loops, result = benchmark_runs
    trajectory = frozen_trajectory(loops[1], result, index=1, every=25)
    plant_den = np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1])
    for t, theta, pm, gm in zip(trajectory.t, trajectory.theta_hat, trajectory.phase_margin_deg,
                                trajectory.gain_margin_db):
        if theta[0] <= 0:
            continue
        m = loop_margins(TransferFunction([theta[0]], plant_den))
        assert pm == pytest.approx(m.phase_margin_deg, rel=1e-12)
        assert gm == pytest.approx(m.gain_margin_db, rel=1e-12)


def test_small_gain_index_matches_the_benchmark_definition(benchmark_runs):
    """ρ(θ̄) equals sup|T0·Δm| with T0 = k/(s+1+k) and Δm of the two neglected poles."""
    loops, _ = benchmark_runs
    rho = small_gain_indices(loops[0], [[10.0, 1.0]])[0]
    # the spec listing reads 0.4429014566649106 off its grid at k = 10
    assert rho == pytest.approx(0.4429014566649106, rel=1e-6)
    w = np.logspace(-3, 4, 200_001)
    t0 = 10.0 / (1j * w + 11.0)
    dm = 1.0 / ((1 + 0.05j * w) * (1 + 0.02j * w)) - 1.0
    assert np.max(np.abs(t0 * dm)) <= rho * (1 + 1e-12)


def test_delay_bound_covers_the_true_index():
    """With a delay, ρ is the sum of two exact peaks and bounds sup|T0·(G e^{-sτ} − 1)|."""
    loop = actuator_poles.adaptive_loop()
    delayed = dataclasses.replace(loop, actuator=Actuator(
        (FirstOrderLag(0.05), FirstOrderLag(0.02), TransportDelay(0.01)), u_max=30.0))
    theta = [[5.0, 1.0]]
    rho = small_gain_indices(delayed, theta)[0]
    w = np.logspace(-3, 4, 200_001)
    s = 1j * w
    t0 = 5.0 / (s + 6.0)
    g = 1.0 / ((1 + 0.05 * s) * (1 + 0.02 * s))
    true = np.max(np.abs(t0 * (g * np.exp(-0.01 * s) - 1.0)))
    assert true <= rho
    assert rho > small_gain_indices(loop, theta)[0]


def test_summary_reports_worst_values_and_times(benchmark_runs):
    """The summary's worst values are the extremes of the trajectory, at their times."""
    loops, result = benchmark_runs
    trajectory = frozen_trajectory(loops[1], result, index=1)
    summary = trajectory.summary()
    stable = trajectory.closed_loop_stable
    assert summary.worst_phase_reserve_deg == pytest.approx(np.min(trajectory.phase_reserve_deg[stable]))
    i = int(np.argmax(trajectory.small_gain_index))
    assert summary.worst_small_gain_index_at_s == trajectory.t[i]
    assert math.isnan(summary.first_frozen_unstable_at_s)
    # the aggressive law reaches k = 10: the worst frozen PM is python-control's 62.1916 deg there
    assert summary.worst_phase_reserve_deg == pytest.approx(62.191586129280495, rel=1e-9)


def test_disk_margin_along_a_run_is_the_exact_disk_margin(benchmark_runs):
    """Every instant carries the disk margin of its frozen loop, and the worst is the
    60-digit reference's α = 1/sup|S − 1/2| at k = 10 (0.9682, the family's value)."""
    import mp_reference

    loops, result = benchmark_runs
    trajectory = frozen_trajectory(loops[1], result, index=1)
    assert np.all(trajectory.closed_loop_stable)
    assert np.all(np.isfinite(trajectory.disk_margin)) and np.all(trajectory.disk_margin > 0)
    some = slice(None, None, 97)
    expected = loop_margins(loops[1].frozen_loop(trajectory.theta_hat[some])).disk_margin
    np.testing.assert_array_equal(trajectory.disk_margin[some], expected)
    summary = trajectory.summary()
    plant_den = np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1])
    reference = mp_reference.reference(np.array([10.0]), plant_den).disk_margin
    assert summary.worst_disk_margin == pytest.approx(reference, rel=1e-9)  # both exact
    assert round(summary.worst_disk_margin, 4) == 0.9682
    at = np.flatnonzero(trajectory.t == summary.worst_disk_margin_at_s)[0]
    assert trajectory.theta_hat[at, 0] == 10.0  # on the projection bound


def test_rohrs_frozen_loop_loses_stability_at_the_routh_gain():
    """In the Rohrs sinusoid case the frozen loop turns unstable exactly when k_y < −17.03."""
    loop = rohrs.rohrs_loop("sinusoid-16.1", "plain")
    result = simulate(loop, t_final=30.0, dt=1e-3, record_points=6000, divergence_bound=1e3)
    trajectory = frozen_trajectory(loop, result)
    k_y = trajectory.theta_hat[:, 1]
    assert np.array_equal(trajectory.closed_loop_stable, k_y > ROHRS_CRITICAL_KY)
    first = trajectory.summary().first_frozen_unstable_at_s
    assert first < result.diverged_at_s[0]


def test_bad_arguments():
    """Wrong types and indices are refused naming the argument."""
    loop = actuator_poles.adaptive_loop()
    result = simulate(loop, t_final=0.1, dt=5e-4)
    with pytest.raises(TypeError, match="result"):
        frozen_trajectory(loop, "result")
    with pytest.raises(ValueError, match="every"):
        frozen_trajectory(loop, result, every=0)
    with pytest.raises(ValueError, match="index"):
        frozen_trajectory(loop, result, index=3)


def test_frozen_controller_of_both_structures():
    """C(θ̄) is the state gain K̄ (state feedback) or −k̄_y (output feedback)."""
    bench = actuator_poles.adaptive_loop()
    np.testing.assert_array_equal(bench.frozen_controller([3.0, 1.0]), [3.0])
    np.testing.assert_array_equal(bench.frozen_controller([[3.0, 1.0], [4.0, 2.0]]), [[3.0], [4.0]])
    assert rohrs.rohrs_loop().frozen_controller([1.14, -0.65]).tolist() == [0.65]


def _every_step(loop, result, index=0):
    """The frozen trajectory at every step of the run: the ground truth the refined one is
    held to (θ̂ kept at every step start by a second, identical simulation)."""
    rerun = simulate(loop, t_final=result.t_final, dt=result.dt, method=result.method,
                     record_points=1, divergence_bound=result.divergence_bound,
                     theta_bar=result.theta_bar[index], windows=[[(0, result.steps)]])
    theta = np.vstack([rerun.window_theta[0], result.theta_final[index]])
    t = np.append(rerun.window_steps[0] * result.dt, result.t_final)
    finite = np.all(np.isfinite(theta), axis=1)  # a diverged run stops recording
    t, theta = t[finite], theta[finite]
    return t, loop_margins(loop.frozen_loop(theta)), small_gain_indices(loop, theta)


@pytest.mark.parametrize("law, gamma", [("sigma", 1.0), ("e-mod", 4.0), ("plain", 0.5)])
def test_worst_along_the_run_is_the_worst_of_every_step(law, gamma):
    """Whatever the record grid, the worst phase and gain reserves along a run are those of
    the worst step of the simulation, at that step's time (t = 0, t_final and the largest
    excursion always among the instants): never above the figure at any instant."""
    loop = rohrs.rohrs_loop("sinusoid-16.1", law, gamma=gamma)
    result = simulate(loop, t_final=6.0, dt=1e-3, method="rk4", record_points=40,
                      divergence_bound=1e3)
    trajectory = frozen_trajectory(loop, result)
    summary = trajectory.summary()
    assert trajectory.t[0] == 0.0 and trajectory.t[-1] == result.t_final == summary.t_final
    assert float(result.excursion_at_s[0]) in trajectory.t
    t, margins, _ = _every_step(loop, result)
    for worst, at, exact in ((summary.worst_phase_reserve_deg, summary.worst_phase_reserve_at_s,
                              margins.phase_reserve_deg),
                             (summary.worst_gain_reserve_db, summary.worst_gain_reserve_at_s,
                              margins.gain_reserve_db)):
        assert worst == np.min(exact)
        assert at == t[int(np.argmin(exact))]


def test_the_three_commands_agree_and_meet_the_peak_gain():
    """simulate --trajectory, benchmark --trajectory and the benchmark's PM at the largest k
    give the same worst phase figure, at the same instant (the largest excursion)."""
    import json

    from raclab.cli import main

    outputs = []
    for argv in (["simulate", "examples/actuator_poles_robustified.toml", "--trajectory",
                  "--format", "json"], ["benchmark", "--trajectory", "--format", "json"]):
        import contextlib
        import io

        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):
            assert main(argv) == 0
        outputs.append(json.loads(buffer.getvalue()))
    along_simulate = outputs[0]["frozen_trajectory"]
    along_benchmark = outputs[1]["frozen_trajectory"]["robustified"]
    at_max_k = actuator_poles.run(gamma=8.0, sigma=0.15).phase_margin_deg_at_max_k[0]
    assert along_simulate["worst_phase_reserve_deg"] == along_benchmark["worst_phase_reserve_deg"]
    assert along_simulate["worst_phase_reserve_at_s"] == along_benchmark["worst_phase_reserve_at_s"]
    assert along_simulate["worst_phase_reserve_deg"] == pytest.approx(at_max_k, rel=1e-12)
    assert f"{along_simulate['worst_phase_reserve_deg']:.6f}" == "123.261229"


def test_first_frozen_unstable_instant_at_the_step():
    """The first frozen-unstable instant is the first step whose frozen loop is unstable,
    not the record after it."""
    loop = rohrs.rohrs_loop("sinusoid-16.1", "plain")
    result = simulate(loop, t_final=21.0, dt=1e-3, method="rk4", record_points=210,
                      divergence_bound=1e3)
    first = frozen_trajectory(loop, result).summary().first_frozen_unstable_at_s
    t, margins, _ = _every_step(loop, result)
    assert first == t[int(np.argmax(~margins.closed_loop_stable))]
    assert 20.36 <= first <= 20.37


def test_frozen_loops_of_many_loops_are_each_loops_own_bit_for_bit():
    """loops.frozen_loops stacks loops of different unmodeled dynamics and delays; each
    member's coefficients are those of that loop's frozen_loop alone, to the bit."""
    from raclab.loops import frozen_loops

    loops = [actuator_poles.adaptive_loop(tau1=0.05),
             rohrs.rohrs_loop("sinusoid-16.1", "plain"),
             actuator_poles.adaptive_loop(tau1=0.02, delay_s=0.003)]
    thetas = [np.array([[3.0, 1.0], [5.0, 2.0]]), np.array([[1.14, -0.65]]),
              np.array([[2.0, 1.0], [7.0, 1.0], [9.0, 1.5]])]
    for true in (True, False):
        batch = frozen_loops(loops, thetas, true=true)
        row = 0
        for loop, theta in zip(loops, thetas):
            alone = loop.frozen_loop(theta, true=true)
            for i in range(theta.shape[0]):
                num, den = batch[row].num, batch[row].den
                assert np.array_equal(num, alone[i].num) and np.array_equal(den, alone[i].den)
                assert batch[row].delay == alone[i].delay
                row += 1


def test_a_trajectory_keeps_the_sensitivity_margins_of_every_instant():
    """sensitivity_margins, which frozen trajectories use, gives loop_margins' figures
    exactly for what a trajectory keeps, the disk margin among them, and leaves the peak of
    T, which it does not ask, NaN."""
    from raclab.margins import sensitivity_margins

    loop = rohrs.rohrs_loop("sinusoid-16.1", "plain")
    theta = np.column_stack([np.full(50, 1.14), np.linspace(-3.0, 2.0, 50)])
    full, kept = loop_margins(loop.frozen_loop(theta)), sensitivity_margins(loop.frozen_loop(theta))
    for name in ("phase_margin_deg", "phase_reserve_deg", "gain_margin_db", "gain_reserve_db",
                 "delay_margin_s", "peak_sensitivity", "phase_margin_frequency_rad_s",
                 "closed_loop_stable", "disk_margin", "disk_margin_frequency_rad_s"):
        np.testing.assert_array_equal(getattr(kept, name), getattr(full, name), err_msg=name)
    assert not np.all(full.closed_loop_stable) and np.any(full.closed_loop_stable)
    stable = full.closed_loop_stable
    assert np.all(np.isnan(kept.peak_complementary_sensitivity[stable]))
    assert np.all(np.isfinite(full.peak_complementary_sensitivity[stable]))
