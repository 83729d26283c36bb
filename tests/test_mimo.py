"""raclab.mimo: frozen analysis of MIMO loops, against published values, the SISO engine,
dense grids and python-control."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import raclab
from raclab import mimo
from raclab.errors import InvalidValueError
from raclab.margins import LoopMargins

# The spinning satellite of MATLAB's diskmargin and python-control's disk_margins examples
SATELLITE = mimo.StateSpace([[0.0, 10.0], [-10.0, 0.0]], np.eye(2),
                            [[1.0, 10.0], [-10.0, 1.0]], np.zeros((2, 2)))
SATELLITE_GAIN = np.array([[1.0, -2.0], [0.0, 1.0]])

# Two decoupled channels: a second-order lag with a lead controller, a lightly damped
# type-1 plant with a proportional one
PLANTS = (raclab.TransferFunction([2.0], [1.0, 3.0, 2.0]),
          raclab.TransferFunction([5.0, 1.0], [1.0, 0.4, 4.0, 0.0]))
CONTROLLERS = (raclab.TransferFunction([3.0, 1.5], [0.1, 1.0]),
               raclab.TransferFunction([0.8], [1.0]))


def assert_same_margins(got: LoopMargins, expected: LoopMargins, rtol: float) -> None:
    """Every field of two LoopMargins: counts and flags equal, numbers to ``rtol`` (the
    frequencies of the peaks to 1e3·rtol: a maximum is flat, its place less sharp than
    its value)."""
    for name, value in expected.to_dict().items():
        other = got.to_dict()[name]
        if isinstance(value, (bool, int)) and not isinstance(value, float):
            assert other == value, name
        else:
            peak_place = name.startswith(("peak_", "disk_")) and name.endswith("frequency_rad_s")
            np.testing.assert_allclose(other, value, rtol=1e3 * rtol if peak_place else rtol,
                                       atol=0.0, err_msg=name)


def random_stable_loop(rng, states=3, outputs=2, inputs=2, scale=0.5):
    """A random plant with a static controller (entries of standard deviation ``scale``)
    whose closed loop is stable (a few draws)."""
    while True:
        a = rng.normal(size=(states, states))
        a -= (np.max(np.linalg.eigvals(a).real) + rng.uniform(0.1, 2.0)) * np.eye(states)
        plant = mimo.StateSpace(a, rng.normal(size=(states, inputs)),
                                rng.normal(size=(outputs, states)), np.zeros((outputs, inputs)))
        gain = scale * rng.normal(size=(inputs, outputs))
        if mimo.closed_loop_stable(plant, gain).stable:
            return plant, gain


def test_spinning_satellite_multiloop_disk_margin_is_matlabs():
    """The satellite's multiloop input disk margin is MATLAB's 0.3754 (3.3 dB, 21.26°)."""
    result = mimo.multiloop_disk_margin(SATELLITE, SATELLITE_GAIN)
    # MATLAB's DiskMargin is its guaranteed (lower) bound 0.3754; μ of two complex scalars
    # equals its D-scaled bound, so both bounds here meet at the exact 0.37615 (ω = 0)
    assert abs(result.alpha_lower_bound - 0.3754) < 1e-3
    assert abs(result.alpha_upper_bound - 0.3754) < 1e-3
    assert result.relative_gap < 1e-12
    assert abs(result.gain_margin_db - 3.3) < 0.01  # MATLAB rounds to 3.3 dB
    assert abs(result.phase_margin_deg - 21.26) < 0.05  # 0.0008 in α moves φ by 0.04°
    assert result.frequency_rad_s == 0.0


def test_worst_perturbation_destabilises_at_its_frequency():
    """The worst factors make I + L(jω)·F singular, at |δ_i| = the upper bound of α."""
    result = mimo.multiloop_disk_margin(SATELLITE, SATELLITE_GAIN, skew=0.3)
    loop = mimo.StateSpace(SATELLITE.a, SATELLITE.b, SATELLITE_GAIN @ SATELLITE.c,
                           np.zeros((2, 2)))
    response = loop.frequency_response(result.frequency_rad_s)
    # det of a matrix of entries near 10: rounding of 1e-14
    assert abs(np.linalg.det(np.eye(2) + response @ np.diag(result.worst_factors))) < 1e-12
    np.testing.assert_allclose(np.abs(result.worst_delta), result.alpha_upper_bound, rtol=1e-12)


def test_spinning_satellite_loop_at_a_time_margins_look_safe():
    """One loop at a time the satellite shows no gain limit and 90° of phase (MATLAB's
    loopmargin, python-control's stability_margins on each broken loop)."""
    result = mimo.loop_at_a_time(SATELLITE, SATELLITE_GAIN)
    assert len(result) == 2
    assert np.all(np.isinf(result.figure("gain_margin")))
    assert result[0].phase_margin_deg == pytest.approx(90.0, abs=1e-9)
    np.testing.assert_allclose(result.figure("disk_margin"), 2.0, rtol=1e-12)
    assert all(channel.closed_loop_stable for channel in result)


def test_python_control_state_space_gives_the_same_figures():
    """A python-control StateSpace plant and controller are read as the matrices."""
    control = pytest.importorskip("control")
    plant = control.ss(SATELLITE.a, SATELLITE.b, SATELLITE.c, SATELLITE.d)
    gain = control.ss([], [], [], SATELLITE_GAIN)
    # the same numbers (as text: NaN equals NaN; a zero may differ in the sign of its
    # imaginary part, which the exact == of results sees)
    assert (json.dumps(mimo.mimo_margins(plant, gain).to_dict())
            == json.dumps(mimo.mimo_margins(SATELLITE, SATELLITE_GAIN).to_dict()))


def test_decoupled_loops_have_the_siso_margins_of_each_channel():
    """A diagonal plant and controller: each channel's margins are its SISO loop's."""
    plant, controller = mimo.block_diagonal(PLANTS), mimo.block_diagonal(CONTROLLERS)
    for at in ("input", "output"):
        result = mimo.loop_at_a_time(plant, controller, at=at, skew=0.2)
        for channel, (g, k) in enumerate(zip(PLANTS, CONTROLLERS)):
            # the other channel's closed-loop poles are common factors of N and D: the
            # roots move by rounding only
            assert_same_margins(result[channel], raclab.loop_margins(k * g, skew=0.2), 1e-12)


def test_decoupled_multiloop_disk_margin_is_the_smallest_siso_one():
    """Decoupled channels: the simultaneous disk margin is the worst channel's."""
    plant, controller = mimo.block_diagonal(PLANTS), mimo.block_diagonal(CONTROLLERS)
    for skew in (-0.5, 0.0, 1.0):
        siso = min(raclab.disk_margin(k * g, skew).alpha for g, k in zip(PLANTS, CONTROLLERS))
        result = mimo.multiloop_disk_margin(plant, controller, skew)
        # μ of a diagonal M is max|M_ii|: both bounds are exact; the peak search is
        # refined by Brent's method to about 1e-12 in ω, flat at the maximum
        assert result.alpha_lower_bound == pytest.approx(siso, rel=1e-9)
        assert result.alpha_upper_bound == pytest.approx(siso, rel=1e-9)


SISO_LOOPS = (  # (plant, controller): a lag, a resonance with a dynamic controller, unstable
    (raclab.TransferFunction([1.0], np.polymul(np.polymul([1, 1], [0.05, 1]), [0.02, 1])),
     raclab.TransferFunction([10.0], [1.0])),
    (raclab.TransferFunction([4.0, 1.0], [1.0, 0.2, 9.0, 0.5]),
     raclab.TransferFunction([2.0, 1.0], [0.05, 1.0])),
    (raclab.TransferFunction([1.0], [1.0, -1.0]), raclab.TransferFunction([0.5], [1.0])),
)


@pytest.mark.parametrize("plant, controller", SISO_LOOPS)
def test_a_siso_loop_as_1x1_has_every_siso_figure(plant, controller):
    """A 1×1 loop: margins at the input and output, peaks, disk margin and stability are
    the SISO engine's."""
    siso = raclab.loop_margins(controller * plant, skew=0.4)
    result = mimo.mimo_margins(plant, controller, skew=0.4)
    # the state-space round trip (tf2ss, then Cramer's rule) moves coefficients by rounding
    for loops in (result.input_loops, result.output_loops):
        assert_same_margins(loops[0], siso, 1e-9)
    assert result.stability.stable == siso.closed_loop_stable
    assert result.stability.unstable_poles == siso.closed_loop_unstable_poles
    # the peaks to 1e-9, inf for the unstable loop (no reserve) on both sides
    peaks = result.peaks
    for peak in (peaks.input_sensitivity, peaks.output_sensitivity):
        assert peak.value == pytest.approx(siso.peak_sensitivity, rel=1e-9)
    for peak in (peaks.input_complementary_sensitivity, peaks.output_complementary_sensitivity):
        assert peak.value == pytest.approx(siso.peak_complementary_sensitivity, rel=1e-9)
    if not siso.closed_loop_stable:
        assert peaks.input_sensitivity.value == math.inf
        assert math.isnan(peaks.output_complementary_sensitivity.frequency_rad_s)
    # the SISO disk margin to 1e-9 (0 for the unstable loop, as the SISO engine's)
    assert result.disk.alpha_lower_bound == pytest.approx(siso.disk_margin, rel=1e-9)
    if siso.closed_loop_stable:
        assert result.disk.alpha_upper_bound == pytest.approx(siso.disk_margin, rel=1e-9)
        assert result.disk.phase_margin_deg == pytest.approx(siso.disk_phase_margin_deg,
                                                             rel=1e-9)


def test_singular_value_peaks_bound_a_dense_grid_and_are_attained():
    """On random stable loops no grid frequency beats a peak beyond its tolerance, and
    the value is σ_max at the reported frequency."""
    rng = np.random.default_rng(20)
    grid = np.concatenate([[0.0], np.logspace(-3, 3, 20_001)])
    for _ in range(12):
        plant, gain = random_stable_loop(rng, states=int(rng.integers(1, 5)))
        peaks = mimo.sensitivity_peaks(plant, gain)
        for side, kind in (("input", "sensitivity"), ("output", "complementary_sensitivity")):
            peak = getattr(peaks, f"{side}_{kind}")
            system = _feedback_system(plant, gain, side, kind)
            sigma = np.linalg.svd(system.frequency_response(grid), compute_uv=False)[:, 0]
            assert sigma.max() <= peak.value * (1.0 + 2.0 * peak.relative_tolerance)
            at_peak = np.linalg.svd(system.frequency_response(peak.frequency_rad_s),
                                    compute_uv=False)[0]
            assert at_peak == pytest.approx(peak.value, rel=1e-14)


def _feedback_system(plant, gain, side, kind):
    """S or T at one side of a static-gain loop, from the closed form."""
    if side == "input":  # L = K·P: the plant's state, output through K
        loop = mimo.StateSpace(plant.a, plant.b, gain @ plant.c, np.zeros((gain.shape[0],) * 2))
    else:  # L = P·K: input through K
        loop = mimo.StateSpace(plant.a, plant.b @ gain, plant.c, np.zeros((plant.outputs,) * 2))
    size = loop.outputs
    a = loop.a - loop.b @ loop.c
    if kind == "sensitivity":
        return mimo.StateSpace(a, loop.b, -loop.c, np.eye(size))
    return mimo.StateSpace(a, loop.b, loop.c, np.zeros((size, size)))


def test_singular_value_peaks_match_python_control_hinfnorm():
    """Against python-control's linfnorm (SLICOT ab13dd), where slycot is installed."""
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    rng = np.random.default_rng(5)
    for _ in range(10):
        plant, gain = random_stable_loop(rng)
        system = _feedback_system(plant, gain, "input", "sensitivity")
        expected, _ = control.linfnorm(control.ss(system.a, system.b, system.c, system.d))
        peak = mimo.singular_value_peak(system)
        assert peak.value == pytest.approx(expected, rel=1e-8)  # ab13dd's tolerance


def test_closed_loop_poles_match_python_control_feedback():
    """The closed-loop poles are those of python-control's feedback(P, K), stable or not."""
    control = pytest.importorskip("control")
    rng = np.random.default_rng(11)
    for _ in range(10):
        plant = mimo.StateSpace(rng.normal(size=(3, 3)), rng.normal(size=(3, 2)),
                                rng.normal(size=(2, 3)), 0.3 * rng.normal(size=(2, 2)))
        controller = mimo.StateSpace(-np.eye(2) * rng.uniform(1, 3), rng.normal(size=(2, 2)),
                                     rng.normal(size=(2, 2)), 0.3 * rng.normal(size=(2, 2)))
        result = mimo.closed_loop_stable(plant, controller)
        closed = control.feedback(control.ss(*plant.to_dict().values()),
                                  control.ss(*controller.to_dict().values()))
        expected = np.sort_complex(closed.poles())
        # eigenvalues of two realizations of the same loop: rounding of 1e-12 on this scale
        np.testing.assert_allclose(np.sort_complex(result.poles), expected, atol=1e-9)
        assert result.stable == bool(np.all(expected.real < 0.0))
        assert result.unstable_poles == int(np.sum(expected.real > 0.0))


def test_small_gain_index_of_a_siso_loop_is_the_siso_index():
    """A 1×1 loop with a first-order weight gives raclab.small_gain_index's ρ."""
    plant, controller = SISO_LOOPS[0]
    weight = raclab.first_order_weight(0.1, 2.0, 20.0)
    siso = raclab.small_gain_index(raclab.complementary_sensitivity(controller * plant), weight)
    result = mimo.small_gain_index(plant, controller, weight)
    assert result.value == pytest.approx(siso.value, rel=1e-9)
    assert result.certified == siso.certified


def test_small_gain_index_with_a_full_weight_bounds_a_dense_grid():
    """sup σ_max(T0·W) for a full 2×2 weight: no grid value beats it, and it is attained."""
    weight = mimo.StateSpace(-np.diag([5.0, 20.0]), [[1.0, 0.5], [0.0, 1.0]],
                             [[2.0, 0.0], [1.0, 4.0]], 0.1 * np.eye(2))
    result = mimo.small_gain_index(SATELLITE, SATELLITE_GAIN, weight, at="output")
    grid = np.concatenate([[0.0], np.logspace(-3, 3, 20_001)])
    closed = SATELLITE.a - SATELLITE.b @ SATELLITE_GAIN @ SATELLITE.c
    t0 = mimo.StateSpace(closed, SATELLITE.b @ SATELLITE_GAIN, SATELLITE.c, np.zeros((2, 2)))
    product = t0.frequency_response(grid) @ weight.frequency_response(grid)
    sigma = np.linalg.svd(product, compute_uv=False)[:, 0]
    assert sigma.max() <= result.value * (1.0 + 2.0 * result.relative_tolerance)
    assert sigma.max() == pytest.approx(result.value, rel=1e-6)  # the grid's resolution


def test_ill_posed_and_mismatched_loops_are_refused():
    """I + D_K·D_P singular, sizes that do not close a loop and an unstable weight raise
    InvalidValueError naming what was expected."""
    with pytest.raises(InvalidValueError, match="well-posed"):
        mimo.closed_loop_stable(mimo.StateSpace(np.zeros((0, 0)), np.zeros((0, 1)),
                                                np.zeros((1, 0)), [[1.0]]), [[-1.0]])
    with pytest.raises(InvalidValueError, match="K: expected 2×2"):
        mimo.loop_at_a_time(SATELLITE, np.ones((1, 2)))
    with pytest.raises(InvalidValueError, match="stable weight"):
        mimo.small_gain_index(SATELLITE, SATELLITE_GAIN,
                              (np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))))
    with pytest.raises(InvalidValueError, match="skew"):
        mimo.multiloop_disk_margin(SATELLITE, SATELLITE_GAIN, skew=2.0)


def test_results_are_plain_values_for_json():
    """mimo_margins(...).to_dict() is plain Python that json can write."""
    text = json.dumps(mimo.mimo_margins(SATELLITE, SATELLITE_GAIN).to_dict(),
                      default=lambda value: None if value is None else str(value))
    assert "alpha_lower_bound" in text
    assert not math.isnan(json.loads(text)["disk"]["alpha_lower_bound"])


def test_three_channel_bounds_meet_and_the_worst_perturbation_destabilises():
    """A coupled 3×3 loop: μ of three complex scalars is its D-scaled bound (Doyle 1982),
    so the bounds meet, and the worst factors make I + L(jω)·F singular."""
    rng = np.random.default_rng(7)
    plant, gain = random_stable_loop(rng, states=4, outputs=3, inputs=3)
    result = mimo.multiloop_disk_margin(plant, gain, skew=0.2)
    assert result.relative_gap < 1e-9  # Nelder–Mead in log D stops at 1e-10 in x
    loop = mimo.StateSpace(plant.a, plant.b, gain @ plant.c, np.zeros((3, 3)))
    response = loop.frequency_response(result.frequency_rad_s)
    assert abs(np.linalg.det(np.eye(3) + response @ np.diag(result.worst_factors))) < 1e-12


@pytest.mark.parametrize("at", ["input", "output"])
def test_sensitivity_response_is_the_inverse_of_i_plus_the_loop(at):
    """sensitivity_response gives (I + K P)⁻¹ at the input, (I + P K)⁻¹ at the output, from
    P(jω) and K(jω) to rounding; SensitivityPeaks.at gives that side's S and T peaks."""
    omega = np.array([0.0, 0.3, 3.0, 21.0, 400.0])  # not 10 rad/s: P has poles at ±10j
    plant = SATELLITE.frequency_response(omega)
    gain = np.broadcast_to(SATELLITE_GAIN, plant.shape)
    loop = gain @ plant if at == "input" else plant @ gain
    expected = np.linalg.inv(np.eye(2) + loop)
    np.testing.assert_allclose(mimo.sensitivity_response(SATELLITE, SATELLITE_GAIN, omega, at=at),
                               expected, rtol=1e-12, atol=1e-12)
    peaks = mimo.sensitivity_peaks(SATELLITE, SATELLITE_GAIN)
    assert peaks.at(at) == (getattr(peaks, f"{at}_sensitivity"),
                            getattr(peaks, f"{at}_complementary_sensitivity"))
    with pytest.raises(InvalidValueError, match="at"):
        peaks.at("middle")


def _random_loops_with_crossovers(count):
    """Random stable 2×2 loops with static gains large enough to cross |L_i| = 1."""
    rng = np.random.default_rng(8)
    return [random_stable_loop(rng, states=int(rng.integers(2, 5)), scale=rng.uniform(1.0, 6.0))
            for _ in range(count)]


def test_loop_at_a_time_matches_python_control_breaking_one_loop():
    """Each channel broken alone, the other closed, as python-control builds it (L = K·P fed
    back through the other channel's unit gain, then that channel's SISO entry), has
    python-control's stability_margins: its phase margin, and its gain margin (the factor
    closest to 1) among ours (every crossing's), on 30 random stable 2×2 loops."""
    control = pytest.importorskip("control")
    compared = {"phase": 0, "gain": 0}
    for plant, gain in _random_loops_with_crossovers(30):
        ours = mimo.loop_at_a_time(plant, gain)
        loop = control.ss(plant.a, plant.b, gain @ plant.c, gain @ plant.d)
        for i, channel in enumerate(ours):
            others = np.eye(2)
            others[i, i] = 0.0
            broken = control.feedback(loop, control.ss([], [], [], others))[i, i]
            gm, pm, *_ = control.stability_margins(broken)
            assert np.isinf(pm) == np.isinf(channel.phase_margin_deg)
            if np.isfinite(pm):
                assert channel.phase_margin_deg == pytest.approx(pm, abs=1e-9)
                compared["phase"] += 1
            assert np.isinf(gm) == (channel.gain_margins.size == 0)
            if np.isfinite(gm):
                closest = channel.gain_margins[np.argmin(np.abs(np.log(channel.gain_margins)))]
                assert closest == pytest.approx(gm, rel=1e-9)
                compared["gain"] += 1
    assert compared["phase"] >= 20 and compared["gain"] >= 20, compared


def test_multiloop_disk_margin_matches_python_control_mu():
    """python-control's MIMO disk_margins (μ by SLICOT on a grid of 2,000 frequencies) is
    never below ours (we take the supremum over frequency, it the grid's largest μ), and
    at our worst frequency it gives our α: the same μ bound at the same point."""
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    grid = np.logspace(-3, 3, 1000)
    at_our_frequency = 0
    for plant, gain in _random_loops_with_crossovers(20):
        ours = mimo.multiloop_disk_margin(plant, gain)
        loop = control.ss([], [], [], gain) * control.ss(plant.a, plant.b, plant.c, plant.d)
        assert ours.alpha <= control.disk_margins(loop, grid)[0] * (1.0 + 1e-9)
        if 0.0 < ours.frequency_rad_s < math.inf:
            there = control.disk_margins(loop, np.array([ours.frequency_rad_s]))[0]
            assert there == pytest.approx(ours.alpha, rel=1e-7)
            at_our_frequency += 1
    assert at_our_frequency >= 10


def test_a_batch_of_disk_margins_is_each_loops_own():
    """multiloop_disk_margins gives, to the bit, each loop's multiloop_disk_margin, in
    whatever order the batch comes (loops of 1 to 4 states, an unstable one among them)."""
    rng = np.random.default_rng(1)
    pairs = [random_stable_loop(rng, states=int(rng.integers(1, 5)), scale=rng.uniform(0.5, 5.0))
             for _ in range(12)]
    unstable = mimo.StateSpace([[1.0]], [[1.0, 0.0]], [[1.0], [0.0]], np.zeros((2, 2)))
    pairs += [(SATELLITE, SATELLITE_GAIN), (unstable, np.zeros((2, 2)))]
    batch = mimo.multiloop_disk_margins(pairs, 0.3, at="output")
    assert batch == [mimo.multiloop_disk_margin(p, k, 0.3, at="output") for p, k in pairs]
    assert batch == mimo.multiloop_disk_margins(pairs[::-1], 0.3, at="output")[::-1]
    assert not batch[-1].closed_loop_stable and batch[-1].alpha == 0.0
    with pytest.raises(ValueError, match=r"^loops\[1\]: expected a \(P, K\) pair"):
        mimo.multiloop_disk_margins([(SATELLITE, SATELLITE_GAIN), SATELLITE])


def test_a_batch_of_singular_value_peaks_is_each_systems_own():
    """singular_value_peaks gives each system's singular_value_peak to the bit, in any
    order: systems of several sizes, unstable ones, integrators (poles on the axis: an
    infinite peak), a static gain and a zero system among them."""
    rng = np.random.default_rng(4)
    systems = []
    for i in range(15):
        n, p, m = (int(v) for v in rng.integers(1, 4, size=3))
        a = np.zeros((n, n)) if i % 7 == 0 else rng.normal(size=(n, n))
        systems.append(mimo.StateSpace(a, rng.normal(size=(n, m)), rng.normal(size=(p, n)),
                                       rng.normal(size=(p, m)) * (i % 2)))
    systems += [mimo.StateSpace(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.ones((2, 2))),
                mimo.StateSpace([[-1.0]], [[0.0]], [[0.0]], [[0.0]])]
    batch = mimo.singular_value_peaks(systems)
    assert batch == [mimo.singular_value_peak(system) for system in systems]
    assert batch == mimo.singular_value_peaks(systems[::-1])[::-1]
    assert math.isinf(batch[0].value) and batch[-2].value == pytest.approx(2.0)
    assert batch[-1].value == 0.0


def test_a_batch_of_mimo_margins_is_each_loops_own():
    """mimo_margins_of (and loops_at_a_time, sensitivity_peaks_of within it) gives each
    loop's mimo_margins to the bit, in any order."""
    rng = np.random.default_rng(9)
    pairs = [random_stable_loop(rng, states=int(rng.integers(1, 5)), scale=rng.uniform(0.5, 5.0))
             for _ in range(8)] + [(SATELLITE, SATELLITE_GAIN)]
    def text(results):  # TransferFunction compares by identity: its coefficients as text
        return [json.dumps(result.to_dict()) for result in results]

    batch = mimo.mimo_margins_of(pairs, skew=0.2)
    assert text(batch) == text(mimo.mimo_margins(p, k, skew=0.2) for p, k in pairs)
    assert text(batch) == text(mimo.mimo_margins_of(pairs[::-1], skew=0.2)[::-1])
    assert [m.disk for m in batch] == [mimo.multiloop_disk_margin(p, k, 0.2) for p, k in pairs]
    assert mimo.mimo_margins_of([]) == []


def test_siso_transfer_functions_match_the_frequency_response_in_any_batch():
    """The Cramer / Faddeev–LeVerrier conversion of SISO realizations of orders 0 to 5
    (poles near 1e-3 and near 1e4 among them) gives N(jω)/D(jω) = C(jωI − A)⁻¹B + D, and a
    batch gives each realization's own coefficients, in any order."""
    from raclab.mimo._interconnect import siso_transfer_function, siso_transfer_functions

    rng = np.random.default_rng(12)
    systems = []
    for n in (0, 1, 2, 3, 4, 5, 3, 2):
        scale = 10.0 ** rng.uniform(-3, 4)
        systems.append(mimo.StateSpace(scale * rng.normal(size=(n, n)), rng.normal(size=(n, 1)),
                                       rng.normal(size=(1, n)), rng.normal(size=(1, 1))))
    batch = siso_transfer_functions(systems)
    for system, tf in zip(systems, batch):
        poles = np.abs(system.poles())
        omega = np.array([0.1, 1.0, 10.0]) * (poles.max() if poles.size else 1.0)
        want = system.frequency_response(omega)[:, 0, 0]
        got = np.polyval(tf.num, 1j * omega) / np.polyval(tf.den, 1j * omega)
        np.testing.assert_allclose(got, want, rtol=1e-9)
        single = siso_transfer_function(system)
        np.testing.assert_array_equal(tf.num, single.num)
        np.testing.assert_array_equal(tf.den, single.den)
    for tf, again in zip(batch, siso_transfer_functions(systems[::-1])[::-1]):
        np.testing.assert_array_equal(tf.num, again.num)
        np.testing.assert_array_equal(tf.den, again.den)


@pytest.mark.parametrize("a, k", [(1.0, 3.0), (0.5, 0.2), (2.0, 40.0)])
def test_singular_value_margins_of_a_first_order_loop_are_its_closed_forms(a, k):
    """L = k/(s + a): ‖S‖∞ = 1 (as ω → ∞), ‖T‖∞ = k/(a + k) (at ω = 0), so α = 1 and
    β = (a + k)/k > α: the gains of the T interval [0, 1 + β] and a phase of
    2·asin(max(α, β)/2)."""
    margins = mimo.singular_value_margins(([[-a]], [[1.0]], [[k]], [[0.0]]), [[1.0]])
    beta = (a + k) / k
    assert margins.alpha == pytest.approx(1.0, rel=1e-6)
    assert margins.beta == pytest.approx(beta, rel=1e-6)
    assert margins.gain_interval_from == "T"
    assert margins.gain_interval[0] == 0.0
    assert margins.gain_interval[1] == pytest.approx(1.0 + beta, rel=1e-6)
    assert margins.gain_reserve_db == pytest.approx(20 * math.log10(1.0 + beta), rel=1e-6)
    assert margins.phase_margin_deg == pytest.approx(
        2.0 * math.degrees(math.asin(min(beta, 2.0) / 2.0)), rel=1e-6)


def _closed_loop_abscissa(plant, controller, gains) -> float:
    """max Re of the closed-loop poles with u_p = diag(gains)·u at the plant input, u = −K y
    (a strictly proper plant), from the eigenvalues of the interconnection built here."""
    P, K = mimo.as_state_space(plant), mimo.as_state_space(controller)
    assert not np.any(P.d)
    G = np.diag(gains)
    top = np.hstack([P.a - P.b @ G @ K.d @ P.c, -P.b @ G @ K.c])
    bottom = np.hstack([K.b @ P.c, K.a])
    return float(np.max(np.linalg.eigvals(np.vstack([top, bottom])).real))


def _gain_corners(low, high, channels, inside):
    """Every diagonal gain with each entry at an end of [low, high], moved by the factor
    ``inside`` towards the interval's inside (< 1: outside); a large gain for high = inf."""
    import itertools

    high = 1e4 if math.isinf(high) else high
    return list(itertools.product([low / inside, high * inside], repeat=channels))


def _guaranteed_loops():
    """The satellite with K = I, the GHV lateral LQR baseline without and with its scenario's
    uncertainty, and random stable two- and three-input loops."""
    from raclab.benchmarks import ghv_lateral

    loops = [(SATELLITE, np.eye(2))]
    for loop in (ghv_lateral.ghv_loop(1.0, gamma=0.0, actuators=False), ghv_lateral.ghv_loop()):
        loops.append(loop.frozen_pair(loop.theta0))
    rng = np.random.default_rng(11)
    while len(loops) < 9:
        n, m = int(rng.integers(2, 5)), int(rng.integers(2, 4))
        plant = (rng.normal(size=(n, n)), rng.normal(size=(n, m)), rng.normal(size=(m, n)),
                 np.zeros((m, m)))
        gain = rng.normal(size=(m, m))
        if mimo.closed_loop_stable(plant, gain).stable:
            loops.append((plant, gain))
    return loops


@pytest.mark.parametrize("index", range(9))
def test_singular_value_gain_interval_is_a_guarantee(index):
    """Diagonal gains at every corner of the reported interval (1e-6 inside it) keep the
    closed loop stable; it is the S or the T interval, never their union."""
    plant, gain = _guaranteed_loops()[index]
    margins = mimo.singular_value_margins(plant, gain)
    low, high = margins.gain_interval
    a, b = margins.alpha, margins.beta
    s_interval = (1 / (1 + a), 1 / (1 - a) if a < 1 else math.inf)
    assert (low, high) == (s_interval if a >= b else (max(1 - b, 0.0), 1 + b))
    assert margins.gain_reserve_db == pytest.approx(20 * math.log10(1 + max(a, b)), rel=1e-12)
    channels = np.shape(mimo.as_state_space(plant).b)[1]
    for corner in _gain_corners(low, high, channels, 1 - 1e-6):
        assert _closed_loop_abscissa(plant, gain, corner) < 0, corner


def test_singular_value_gain_interval_is_tight_on_the_satellite():
    """The satellite with K = I has α = β = 1/‖S‖∞ = 1/‖T‖∞: just outside the interval's
    corners (1e-3) the tightest one destabilises, and the union's (0.9005, 1.1105), the
    interval formerly reported, has a closed-loop pole at +0.0483."""
    margins = mimo.singular_value_margins(SATELLITE, np.eye(2))
    assert margins.alpha == pytest.approx(margins.beta, rel=1e-12)
    low, high = margins.gain_interval
    outside = [_closed_loop_abscissa(SATELLITE, np.eye(2), c)
               for c in _gain_corners(low, high, 2, 1 + 1e-3)]
    assert max(outside) > 0
    union = margins.union_gain_interval  # kept for published figures, not a guarantee
    assert union == pytest.approx((0.90050, 1.11050), abs=1e-5)
    assert _closed_loop_abscissa(SATELLITE, np.eye(2), union) == pytest.approx(0.0483, abs=1e-4)
    assert not (low <= union[0] and union[1] <= high)


def test_singular_value_margins_never_exceed_the_multiloop_disk_margins():
    """Full perturbations include the diagonal ones: the σ-based guarantee (skew +1 is the
    S-based disk, −1 the T-based one) is at most the multiloop disk margin of that skew."""
    rng = np.random.default_rng(5)
    for _ in range(10):
        a = rng.normal(size=(3, 3)) - 2.5 * np.eye(3)
        plant = (a, rng.normal(size=(3, 2)), rng.normal(size=(2, 3)), np.zeros((2, 2)))
        if not mimo.closed_loop_stable(plant, np.eye(2)).stable:
            continue
        margins = mimo.singular_value_margins(plant, np.eye(2))
        assert margins.alpha <= mimo.multiloop_disk_margin(plant, np.eye(2), 1.0).alpha * (1 + 1e-6)
        assert margins.beta <= mimo.multiloop_disk_margin(plant, np.eye(2), -1.0).alpha * (1 + 1e-6)


def test_an_unstable_loop_has_no_singular_value_margin():
    margins = mimo.singular_value_margins(([[1.0]], [[1.0]], [[1.0]], [[0.0]]), [[0.5]])
    assert not margins.closed_loop_stable and margins.phase_margin_deg == 0.0
    assert margins.gain_interval == (1.0, 1.0)


def test_a_loop_without_feedback_tolerates_every_gain_and_phase():
    """K = 0 on a stable plant (θ̂ = 0 of an adaptive loop): T ≡ 0, so β = 1/‖T‖∞ is inf and
    every gain factor in [0, inf) and every phase are guaranteed (not a division by zero)."""
    plant = (np.diag([-1.0, -2.0]), np.eye(2), np.eye(2), np.zeros((2, 2)))
    margins = mimo.singular_value_margins(plant, np.zeros((2, 2)))
    assert margins.closed_loop_stable and margins.alpha == pytest.approx(1.0, rel=1e-9)
    assert margins.beta == math.inf and margins.gain_interval == (0.0, math.inf)
    assert margins.gain_reserve_db == math.inf and margins.phase_margin_deg == 180.0


def test_loop_at_a_time_is_exact_on_a_loop_whose_modes_span_many_decades():
    """A coupled 2×2 loop with actuator and sensor modes from 0.6 to 10⁴ rad/s (15 states):
    its channels' N/D from Markov parameters alone cancel in their low coefficients and put
    the gain crossover where |L| = 1 − 6e-6. Checked against mpmath (50 digits) on the
    realization itself: at every reported gain crossover |L_c| = 1 and 180° + ∠L_c is the
    reported phase margin."""
    import mpmath

    def lag(tau):
        return mimo.StateSpace([[-1.0 / tau]], [[1.0 / tau]], [[1.0]], [[0.0]])

    def mode(wn, zeta):
        return mimo.StateSpace([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]], [[0.0], [wn * wn]],
                               [[1.0, 0.0]], [[0.0]])

    actuators = mimo.block_diagonal([mimo.series(mode(3000.0, 0.3), lag(0.05)),
                                     mimo.series(mode(5000.0, 0.2), mode(30.0, 0.4))])
    sensors = mimo.block_diagonal([mimo.series(lag(1e-4), mode(1e4, 0.5)),
                                   mimo.series(lag(2e-4), mode(5e3, 0.5))])
    plant = mimo.StateSpace([[0.0, 1.0], [1.0, -1.0]], [[0.7, 0.26], [0.28, 1.3]], np.eye(2),
                            np.zeros((2, 2)))
    P = mimo.series(mimo.series(actuators, plant), sensors)
    K = np.array([[1.9565, 0.1087], [0.2174, 1.9565]])
    assert P.states == 15
    result = mimo.loop_at_a_time(P, K)
    mpmath.mp.dps = 50
    a, b, c = (mpmath.matrix(m.tolist()) for m in (P.a, P.b, P.c))
    gain = mpmath.matrix(K.tolist())
    for channel, margins in enumerate(result.channels):
        assert margins.closed_loop_stable and margins.gain_crossovers_rad_s.size
        for w, pm in zip(margins.gain_crossovers_rad_s, margins.phase_margins_deg):
            pencil = mpmath.mpc(0, w) * mpmath.eye(15) - a
            columns = [mpmath.lu_solve(pencil, b.column(j)) for j in range(2)]
            loop = gain * c * mpmath.matrix([[x[i] for x in columns] for i in range(15)])
            other = 1 - channel
            seen = loop[channel, channel] - loop[channel, other] * loop[other, channel] / (
                1 + loop[other, other])
            assert float(abs(seen)) == pytest.approx(1.0, abs=1e-9)
            assert ((float(mpmath.degrees(mpmath.arg(seen))) + 360.0) % 360.0 - 180.0
                    == pytest.approx(pm, abs=1e-7))
