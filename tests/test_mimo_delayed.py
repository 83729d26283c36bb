"""raclab.mimo.delayed: frozen MIMO loops with a transport delay on each input channel,
against the exact delayed SISO engine (one delayed channel, whatever the coupling), a
high-order Padé model of every delay (several), the rational MIMO analysis (no delay), and
the scaling of frequency; and its place in the frozen trajectory of a multi-input loop."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from raclab import mimo
from raclab.errors import InvalidValueError
from raclab.lti import TransferFunction, stack
from raclab.margins import loop_margins
from raclab.mimo.delayed import (delayed_mimo_margins, delayed_mimo_margins_of,
                                 delayed_small_gain_indices)

# a coupled two-input plant with a lag on each input: u (2) -> x (2), 4 states
A = np.array([[0.2, 1.0], [-0.5, -0.3]])
B = np.array([[1.0, 0.2], [0.4, 1.0]])
LAGS = (0.02, 0.05)


def coupled_plant(fast_mode: bool = False) -> mimo.StateSpace:
    lags = mimo.block_diagonal([mimo.StateSpace([[-1 / t]], [[1 / t]], [[1.0]], [[0.0]])
                                for t in LAGS])
    if fast_mode:  # a 10⁴ rad/s mode on input 1, realized with ω_n² = 10⁸ in A
        wn, zeta = 1e4, 0.5
        mode = mimo.StateSpace([[0.0, 1.0], [-wn * wn, -2 * zeta * wn]], [[0.0], [wn * wn]],
                               [[1.0, 0.0]], [[0.0]])
        one = mimo.StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[1.0]])
        lags = mimo.series(mimo.block_diagonal([mode, one]), lags)
    return mimo.series(lags, mimo.StateSpace(A, B, np.eye(2), np.zeros((2, 2))))


def _gains(seed: int, count: int) -> list:
    rng = np.random.default_rng(seed)
    return [np.array([[2.5, 0.4], [0.3, 2.0]]) + rng.normal(scale=0.8, size=(2, 2))
            for _ in range(count)]


@pytest.mark.parametrize("channel, fast_mode", [(0, False), (1, False), (0, True)])
def test_one_delayed_channel_is_the_delayed_siso_loop_of_that_channel(channel, fast_mode):
    """With only channel j delayed, breaking the loop there gives e^{-sτ}·L_j(s), L_j the
    rational loop-at-a-time transfer function (the other channel closed, undelayed): the
    whole loop's stability and channel j's margins are the exact delayed SISO engine's.
    Also with a 10⁴ rad/s mode whose realization puts 10⁸ in A (the root count runs on the
    balanced realization)."""
    plant = coupled_plant(fast_mode)
    gains = _gains(3, 12)
    tau = np.zeros(2)
    tau[channel] = 0.08
    found = delayed_mimo_margins_of([(plant, k) for k in gains], [tau] * len(gains))
    rational = mimo.loops_at_a_time([(plant, k) for k in gains])
    singles = loop_margins(stack([(L.num[None, :], L.den, tau[channel])
                                  for L in (r.loops[channel] for r in rational)]))
    unstable = 0
    for k in range(len(gains)):
        single, delayed = singles[k], found[k]
        assert delayed.closed_loop_stable == single.closed_loop_stable, k
        assert delayed.unstable_roots == single.closed_loop_unstable_poles, k
        unstable += not single.closed_loop_stable
        mine = delayed.loops[channel]
        np.testing.assert_allclose(mine.gain_crossovers_rad_s, single.gain_crossovers_rad_s,
                                   rtol=1e-9)
        np.testing.assert_allclose(mine.phase_margins_deg, single.phase_margins_deg, atol=1e-7)
        # the SISO list from the lowest on: at least those with |L_c| above the band's bound
        listed = single.phase_crossovers_rad_s[:mine.phase_crossovers_rad_s.size]
        np.testing.assert_allclose(mine.phase_crossovers_rad_s, listed, rtol=1e-9)
        assert mine.phase_crossovers_rad_s.size >= np.sum(single.gain_margins < 999.0)
        for name in ("phase_reserve_deg", "delay_margin_s", "gain_reserve_down_db"):
            assert getattr(mine, name) == pytest.approx(getattr(single, name), rel=1e-8,
                                                        abs=1e-9), (k, name)
        if single.gain_margin < 900.0:  # beyond the band the upper margin is only bounded
            assert mine.gain_reserve_up_db == pytest.approx(single.gain_reserve_up_db,
                                                            rel=1e-8, abs=1e-9)
    assert 0 < unstable < len(gains)  # both kinds of loop are in the sample


def test_a_decoupled_loop_has_each_channels_siso_figures():
    """Decoupled (A, B, K diagonal), both channels delayed: each channel is its SISO loop
    k_j b_j/(s − a_j)·G_a,j·e^{-sτ_j}; Ms and the multiloop disk margin are the worst
    channel's; ρ the larger channel's sup |T0_j·(G_a,j e^{-sτ_j} − 1)|."""
    a, b, k, tau = np.array([0.5, -1.0]), np.array([1.0, 2.0]), np.array([3.0, 1.5]), np.array([0.04, 0.1])
    lags = mimo.block_diagonal([mimo.StateSpace([[-1 / t]], [[1 / t]], [[1.0]], [[0.0]])
                                for t in LAGS])
    nominal = mimo.StateSpace(np.diag(a), np.diag(b), np.eye(2), np.zeros((2, 2)))
    plant = mimo.series(lags, nominal)
    found = delayed_mimo_margins(plant, np.diag(k), tau)
    singles = [loop_margins(TransferFunction([k[j] * b[j]], np.polymul([1.0, -a[j]], [LAGS[j], 1.0]),
                                             delay=tau[j])) for j in range(2)]
    assert found.closed_loop_stable and all(s.closed_loop_stable for s in singles)
    for j, single in enumerate(singles):
        for name in ("phase_reserve_deg", "delay_margin_s", "gain_reserve_db"):
            assert getattr(found.loops[j], name) == pytest.approx(getattr(single, name), rel=1e-8)
    assert found.sensitivity.value == pytest.approx(max(s.peak_sensitivity for s in singles), rel=1e-9)
    assert found.complementary_sensitivity.value == pytest.approx(
        max(s.peak_complementary_sensitivity for s in singles), rel=1e-9)
    assert found.disk_margin.alpha == pytest.approx(min(s.disk_margin for s in singles), rel=1e-9)
    assert found.disk_margin.relative_gap == pytest.approx(0.0, abs=1e-9)
    rho = delayed_small_gain_indices([(nominal, np.diag(k))], [(lags, tau)])[0]
    peaks = []
    for j in range(2):
        def weighted(w, j=j):
            s = 1j * w
            t0 = k[j] * b[j] / (s - a[j] + k[j] * b[j])
            return abs(t0 * (np.exp(-s * tau[j]) / (LAGS[j] * s + 1) - 1))
        grid = np.logspace(-2, 4, 20001)
        best = grid[np.argmax([weighted(w) for w in grid])]
        found_peak = minimize_scalar(lambda v: -weighted(np.exp(v)), bracket=(
            np.log(best) - 1e-3, np.log(best), np.log(best) + 1e-3), tol=1e-12)
        peaks.append(-found_peak.fun)
    assert rho == pytest.approx(max(peaks), rel=1e-9)


def _pade_plant(plant: mimo.StateSpace, tau, order: int = 10) -> mimo.StateSpace:
    """The plant with each input delay as its [order/order] Padé approximant in front."""
    parts = []
    for t in tau:
        num, den = control.pade(t, order) if t > 0 else ([1.0], [1.0])
        system = control.ss(control.tf(num, den)) if t > 0 else None
        parts.append(mimo.StateSpace(system.A, system.B, system.C, system.D) if system is not None
                     else mimo.StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)),
                                          np.ones((1, 1))))
    return mimo.series(mimo.block_diagonal(parts), plant)


def test_several_delays_against_a_pade_model_of_every_delay():
    """Both channels delayed (different delays), coupled: the count of unstable roots is
    the [10/10] Padé model's (where its rightmost root is clear of the axis), and the
    peaks, disk margin and channel reserves are its figures (24 states: the rational
    analysis must hold its N/D to the realization, see test_mimo.py)."""
    plant = coupled_plant()
    tau = np.array([0.03, 0.06])
    gains = _gains(11, 10)
    found = delayed_mimo_margins_of([(plant, k) for k in gains], [tau] * len(gains))
    pade = [_pade_plant(plant, tau) for _ in gains]
    compared = 0
    for k, gain in enumerate(gains):
        stability = mimo.closed_loop_stable(pade[k], gain)
        if np.min(np.abs(stability.poles.real)) < 1e-2:
            continue
        compared += 1
        assert found[k].closed_loop_stable == stability.stable
        assert found[k].unstable_roots == stability.unstable_poles
        if not stability.stable:
            continue
        margins = mimo.mimo_margins(pade[k], gain)
        assert found[k].sensitivity.value == pytest.approx(
            margins.peaks.input_sensitivity.value, rel=1e-8)
        assert found[k].complementary_sensitivity.value == pytest.approx(
            margins.peaks.input_complementary_sensitivity.value, rel=1e-8)
        assert found[k].disk_margin.alpha == pytest.approx(
            mimo.multiloop_disk_margin(pade[k], gain).alpha, rel=1e-8)
        for name in ("phase_reserve_deg", "delay_margin_s"):
            np.testing.assert_allclose(found[k].loops.figure(name),
                                       margins.input_loops.figure(name), rtol=1e-8)
    assert compared >= 6


def test_without_delays_it_is_the_rational_analysis():
    plant = coupled_plant()
    gains = _gains(5, 6)
    found = delayed_mimo_margins_of([(plant, k) for k in gains], [np.zeros(2)] * len(gains))
    for k, gain in enumerate(gains):
        margins = mimo.mimo_margins(plant, gain)
        assert found[k].closed_loop_stable == margins.stability.stable
        assert found[k].unstable_roots == margins.stability.unstable_poles
        if not margins.stability.stable:
            continue
        assert found[k].sensitivity.value == pytest.approx(
            margins.peaks.input_sensitivity.value, rel=1e-9)
        assert found[k].disk_margin.alpha == pytest.approx(
            mimo.multiloop_disk_margin(plant, gain).alpha, rel=1e-9)
        for name in ("phase_reserve_deg", "delay_margin_s", "gain_reserve_db"):
            np.testing.assert_allclose(found[k].loops.figure(name),
                                       np.minimum(margins.input_loops.figure(name), 20 * math.log10(999.0))
                                       if name == "gain_reserve_db" else
                                       margins.input_loops.figure(name), rtol=1e-8)


def test_rescaling_frequency_rescales_the_figures():
    """P(s/c) with delays τ/c: the same loop on a time scale c times faster. Every margin
    is unchanged, every frequency times c, the delay margin over c."""
    plant, gain, tau, c = coupled_plant(), _gains(5, 1)[0], np.array([0.05, 0.02]), 8.0
    fast = mimo.StateSpace(c * plant.a, c * plant.b, plant.c, plant.d)
    slow_margins, fast_margins = delayed_mimo_margins_of([(plant, gain), (fast, gain)],
                                                         [tau, tau / c], at="output")
    assert slow_margins.closed_loop_stable and fast_margins.closed_loop_stable
    assert fast_margins.sensitivity.value == pytest.approx(slow_margins.sensitivity.value, rel=1e-9)
    assert fast_margins.disk_margin.alpha == pytest.approx(slow_margins.disk_margin.alpha, rel=1e-9)
    assert fast_margins.disk_margin.frequency_rad_s == pytest.approx(
        c * slow_margins.disk_margin.frequency_rad_s, rel=1e-6)
    np.testing.assert_allclose(fast_margins.loops.figure("phase_reserve_deg"),
                               slow_margins.loops.figure("phase_reserve_deg"), rtol=1e-9)
    np.testing.assert_allclose(fast_margins.loops.figure("delay_margin_s"),
                               slow_margins.loops.figure("delay_margin_s") / c, rtol=1e-9)


def test_a_root_on_the_axis_is_not_stable_and_bad_input_is_named():
    integrator = mimo.StateSpace([[0.0]], [[1.0]], [[1.0]], [[0.0]])
    marginal = delayed_mimo_margins(integrator, [[0.0]], [0.1])  # no feedback: a root at 0
    assert not marginal.closed_loop_stable and marginal.unstable_roots == -1
    assert marginal.disk_margin.alpha == 0.0 and marginal.loops[0].phase_reserve_deg == 0.0
    with pytest.raises(InvalidValueError, match="input delays: expected 1 finite delays"):
        delayed_mimo_margins(integrator, [[1.0]], [0.1, 0.2])
    with pytest.raises(InvalidValueError, match="input delays"):
        delayed_mimo_margins(integrator, [[1.0]], [-0.1])
    with pytest.raises(InvalidValueError, match="K: expected a static gain"):
        delayed_mimo_margins(integrator, integrator, [0.1])
    with pytest.raises(InvalidValueError, match="P: expected a strictly proper plant"):
        delayed_mimo_margins(mimo.StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.5]]), [[1.0]], [0.1])


def test_the_frozen_trajectory_of_a_loop_with_input_delays():
    """A multi-input loop with a delay on an actuator: its frozen figures come from the
    delayed analysis (the delayed channel's reserves are the delayed SISO loop's of that
    channel), a delay of 0 is the rational analysis, and the certificates that need a
    rational loop still refuse it by name."""
    from raclab.config import load_scenario
    from raclab.frozen_mimo import mimo_figures
    from raclab.loops import Actuator, TransportDelay

    loop = load_scenario("examples/two_input_coupled.toml").loop
    first = loop.actuators[0]
    delayed = dataclasses.replace(loop, actuators=(
        Actuator(first.dynamics + (TransportDelay(0.03),), u_max=first.u_max), loop.actuators[1]))
    assert delayed.has_input_delays and delayed.input_delays_s == (0.03, 0.0)
    theta = np.array([loop.theta0, np.asarray(loop.theta0) * 1.2])
    figures = mimo_figures(delayed, [0.0, 1.0], theta)
    plain = mimo_figures(loop, [0.0, 1.0], theta)
    for i, row in enumerate(theta):
        rational = mimo.loop_at_a_time(*loop.frozen_pair(row)).loops[0]
        single = loop_margins(TransferFunction(rational.num, rational.den, delay=0.03))
        assert figures.closed_loop_stable[i] == single.closed_loop_stable
        assert figures.delay_margin_s[i, 0] == pytest.approx(single.delay_margin_s, rel=1e-8)
        assert figures.phase_reserve_deg[i, 0] == pytest.approx(single.phase_reserve_deg, rel=1e-8)
    assert np.all(figures.delay_margin_s[:, 0] < plain.delay_margin_s[:, 0])
    assert np.all(figures.small_gain_index > plain.small_gain_index)  # e^{-sτ} − 1 adds to W
    zero = dataclasses.replace(loop, actuators=(
        Actuator(first.dynamics + (TransportDelay(0.0),), u_max=first.u_max), loop.actuators[1]))
    np.testing.assert_array_equal(mimo_figures(zero, [0.0, 1.0], theta).disk_margin,
                                  plain.disk_margin)
    with pytest.raises(InvalidValueError, match=r"^actuators\[0\]: expected no transport delay"):
        delayed.frozen_pair(theta[0])


def test_raclab_simulate_gives_the_frozen_figures_of_a_delayed_multi_input_scenario(
        tmp_path, capsys):
    """A scenario file with a delay element on an actuator: `raclab simulate --trajectory`
    runs the delayed frozen analysis along the run (no refusal), and its worst delay margin
    is below the run's without the delay."""
    import json
    from pathlib import Path

    from raclab.cli import main

    text = Path("examples/two_input_coupled.toml").read_text()
    text = text.replace("t_final = 20.0", "t_final = 4.0").replace(
        'dynamics = [{ type = "lag", tau = 0.05 }]',
        'dynamics = [{ type = "lag", tau = 0.05 }, { type = "delay", seconds = 0.02 }]')
    path = tmp_path / "delayed.toml"
    path.write_text(text)
    worst = {}
    for name, source in (("delayed", path), ("plain", tmp_path / "plain.toml")):
        if name == "plain":
            source.write_text(text.replace(', { type = "delay", seconds = 0.02 }', ""))
        assert main(["simulate", str(source), "--trajectory", "--format", "json"]) == 0
        worst[name] = json.loads(capsys.readouterr().out)["frozen_trajectory"]
    assert worst["delayed"]["worst_delay_margin_s"] < worst["plain"]["worst_delay_margin_s"]


def test_the_spinning_satellite_with_input_delays():
    """MATLAB's diskmargin example with 10 and 20 ms on its inputs: the others' closed loop
    of a channel has poles on the axis (L_c infinite there: no crossing is made of it), and
    the multiloop disk margin, whose worst frequency is ω = 0 where a delay does nothing,
    stays the undelayed one."""
    plant = mimo.StateSpace([[0.0, 10.0], [-10.0, 0.0]], np.eye(2), [[1.0, 10.0], [-10.0, 1.0]],
                            np.zeros((2, 2)))
    gain = np.array([[1.0, -2.0], [0.0, 1.0]])
    found = delayed_mimo_margins(plant, gain, [0.01, 0.02])
    rational = mimo.mimo_margins(plant, gain)
    assert found.closed_loop_stable
    assert found.disk_margin.alpha == pytest.approx(rational.disk.alpha, rel=1e-9)
    assert found.disk_margin.frequency_rad_s == 0.0
    # with the first channel's delay alone, its loop is e^{-sτ}·L_1: its delay margin is the
    # undelayed one less τ (one gain crossover)
    alone = delayed_mimo_margins(plant, gain, [0.01, 0.0]).loops[0]
    assert rational.input_loops[0].gain_crossovers_rad_s.size == 1
    assert alone.delay_margin_s == pytest.approx(rational.input_loops[0].delay_margin_s - 0.01,
                                                 rel=1e-9)
