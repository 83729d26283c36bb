"""The MIMO figures draw the numbers of raclab.mimo: the σ peaks, each channel's loop and its
crossover, and the multiloop disk margin, checked on the drawn data."""

from __future__ import annotations

import cmath
import math

import matplotlib

matplotlib.use("Agg")  # no display in tests; the module itself never needs one

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from raclab import TransferFunction, mimo, plotting  # noqa: E402
from raclab._format import format_value  # noqa: E402
from raclab.errors import InvalidTypeError, InvalidValueError  # noqa: E402

# The spinning satellite (MATLAB's diskmargin example): every peak and the disk margin at ω = 0
SATELLITE = mimo.StateSpace([[0, 10], [-10, 0]], np.eye(2), [[1, 10], [-10, 1]],
                            np.zeros((2, 2)))
SATELLITE_K = np.array([[1.0, -2.0], [0.0, 1.0]])
# Two decoupled lagging loops, whose peaks and disk margin lie at finite ω > 0
DIAGONAL = mimo.block_diagonal([TransferFunction([2.0], [1, 3, 3, 1]),
                                TransferFunction([3.0], [1, 2, 1])])
# the peaks are certified to 2·1e-10 relative (raclab.mimo.hinf); the grid adds rounding
PEAK_TOLERANCE = 1e-9


def by_gid(artists, gid):
    return [a for a in artists if a.get_gid() == gid]


def only(artists, gid):
    found = by_gid(artists, gid)
    assert len(found) == 1, (gid, len(found))
    return found[0]


def marker(panel, gid):
    line = only(panel.lines, gid)
    return float(line.get_xdata()[0]), float(line.get_ydata()[0])


def loop_response(P, K, at, omega):
    """L(jω): K·P at the plant input, P·K at its output, from the two frequency responses."""
    plant = mimo.as_state_space(P).frequency_response(omega)
    controller = mimo.as_state_space(K).frequency_response(omega)
    return controller @ plant if at == "input" else plant @ controller


def channel_loop(loop, channel):
    """L_i of a 2×2 loop with the other channel closed: L_ii − L_ij L_ji / (1 + L_jj)."""
    other = 1 - channel
    return (loop[..., channel, channel] - loop[..., channel, other] * loop[..., other, channel]
            / (1.0 + loop[..., other, other]))


# -- singular values --------------------------------------------------------------------------
@pytest.mark.parametrize("at", ["input", "output"])
def test_singular_value_peaks_are_the_exact_ones_and_bound_the_curves(at):
    """The marked peaks are sensitivity_peaks' values, and no drawn σ_max exceeds them."""
    peaks = mimo.sensitivity_peaks(SATELLITE, SATELLITE_K)
    figure = plotting.singular_values(SATELLITE, SATELLITE_K, at=at)
    (panel,) = figure.axes
    for name, gid in (("S", "sensitivity"), ("T", "complementary_sensitivity")):
        peak = getattr(peaks, f"{at}_{gid}")
        curve = only(panel.lines, f"sigma_max_{name}")
        w, sigma = curve.get_xdata(), curve.get_ydata()
        x, y = marker(panel, f"{gid}_peak")
        assert y == peak.value
        # the satellite's peaks are at ω = 0: drawn at the grid's first frequency
        assert peak.frequency_rad_s == 0.0 and x == w[0]
        assert np.all(sigma <= peak.value * (1.0 + PEAK_TOLERANCE))
        # the grid starts two decades below the slowest closed-loop pole (1 rad/s): σ_max is
        # flat there to about (0.01)² relative
        assert sigma[0] == pytest.approx(peak.value, rel=1e-3)
        assert only(panel.texts, f"{gid}_peak_label").get_text() == (
            f"‖{name}‖∞ = {format_value(peak.value)} at 0 rad/s")
        assert np.all(only(panel.lines, f"sigma_min_{name}").get_ydata() <= sigma)


def test_singular_value_curves_pass_through_a_peak_at_a_finite_frequency():
    """A peak at ω > 0 is on the grid: the σ_max curve passes through the marker."""
    peak = mimo.sensitivity_peaks(DIAGONAL, np.eye(2)).input_sensitivity
    assert 0.0 < peak.frequency_rad_s < math.inf
    (panel,) = plotting.singular_values(DIAGONAL, np.eye(2)).axes
    curve = only(panel.lines, "sigma_max_S")
    x, y = marker(panel, "sensitivity_peak")
    assert (x, y) == (peak.frequency_rad_s, peak.value)
    k = int(np.flatnonzero(curve.get_xdata() == x)[0])
    # the same S(jω) by another evaluation (P and K responses, not S's state space)
    assert curve.get_ydata()[k] == pytest.approx(y, rel=PEAK_TOLERANCE)


def test_singular_values_mark_a_peak_at_infinity_at_the_last_frequency_and_take_a_grid():
    """|S| of L = 1/(s+1) peaks as ω → ∞ (drawn at the grid's end); ``omega`` is the grid."""
    plant = TransferFunction([1.0], [1.0, 1.0])
    omega = np.logspace(-1, 2, 7)
    (panel,) = plotting.singular_values(plant, 1.0, omega=omega).axes
    np.testing.assert_array_equal(only(panel.lines, "sigma_max_S").get_xdata(), omega)
    assert marker(panel, "sensitivity_peak") == (omega[-1], 1.0)
    assert only(panel.texts, "sensitivity_peak_label").get_text().endswith("at infinity rad/s")
    assert marker(panel, "complementary_sensitivity_peak") == (omega[0], 0.5)


# -- loop at a time ---------------------------------------------------------------------------
@pytest.mark.parametrize("at", ["input", "output"])
def test_each_channel_curve_is_that_channel_loop_with_the_other_closed(at):
    """Channel i's curve passes through L_i(jω) of the 2×2 loop's response (the other
    channel closed) at the grid's frequencies, and its mirror through the conjugate."""
    result = mimo.loop_at_a_time(SATELLITE, SATELLITE_K, at=at)
    omega = np.array([0.3, 2.0, 7.0, 40.0])
    (panel,) = plotting.loop_at_a_time_nyquist(result, omega=omega).axes
    loop = loop_response(SATELLITE, SATELLITE_K, at, omega)
    for i in range(2):
        curve = only(panel.lines, f"nyquist_channel_{i}")
        drawn = curve.get_xdata() + 1j * curve.get_ydata()
        mirror = only(panel.lines, f"nyquist_mirror_channel_{i}")
        np.testing.assert_array_equal(mirror.get_ydata(), -curve.get_ydata())
        for point in channel_loop(loop, i):
            # two evaluations of one rational function: rounding of a few ulps of |L|
            assert np.min(np.abs(drawn - point)) <= 1e-12 * max(1.0, abs(point)), (i, point)


def test_phase_margin_crossovers_are_on_the_unit_circle_at_the_margin():
    """Each channel with a gain crossover is marked at L_i(jω_c): |L_i| = 1 and
    ∠L_i = −180° + PM; a channel that never crosses has no marker."""
    result = mimo.loop_at_a_time(SATELLITE, SATELLITE_K)
    (panel,) = result.plot().axes
    first, second = result.channels
    x, y = marker(panel, "phase_margin_channel_0")
    point = complex(x, y)
    assert point == complex(result.loops[0](1j * first.phase_margin_frequency_rad_s))
    # the crossover is exact to the engine's root accuracy, far below 1e-9
    assert abs(point) == pytest.approx(1.0, abs=1e-9)
    assert math.degrees(cmath.phase(point)) == pytest.approx(-180.0 + first.phase_margin_deg,
                                                             abs=1e-7)
    assert only(panel.texts, "phase_margin_channel_0_label").get_text() == (
        f"PM = {format_value(first.phase_margin_deg)}° at "
        f"{format_value(first.phase_margin_frequency_rad_s)} rad/s")
    assert math.isnan(second.phase_margin_frequency_rad_s)
    assert by_gid(panel.lines, "phase_margin_channel_1") == []
    assert marker(panel, "critical_point") == (-1.0, 0.0)


# -- multiloop disk margin --------------------------------------------------------------------
def test_disk_margin_minimum_is_the_multiloop_disk_margin_and_bounds_the_curves():
    """The marker is multiloop_disk_margin's α at its frequency (ω = 0 here: the grid's
    first point); the guaranteed α(ω) never falls below it nor above the destabilising one."""
    margin = mimo.multiloop_disk_margin(SATELLITE, SATELLITE_K)
    (panel,) = plotting.multiloop_disk_margin_plot(SATELLITE, SATELLITE_K).axes
    guaranteed = only(panel.lines, "alpha_guaranteed")
    destabilising = only(panel.lines, "alpha_destabilising").get_ydata()
    x, y = marker(panel, "disk_margin_minimum")
    assert margin.frequency_rad_s == 0.0 and x == guaranteed.get_xdata()[0]
    assert y == margin.alpha_lower_bound
    # α is the minimum over ω; the grid's S(jω) is evaluated another way (rounding only)
    assert np.all(guaranteed.get_ydata() >= y * (1.0 - 1e-12))
    assert guaranteed.get_ydata()[0] == pytest.approx(y, rel=1e-3)
    # for two channels both μ bounds meet (README); the lower one is searched on a phase
    # grid and polished, to about 1e-9
    np.testing.assert_allclose(destabilising, guaranteed.get_ydata(), rtol=1e-8)
    assert only(panel.texts, "disk_margin_label").get_text().startswith(
        f"α = {format_value(margin.alpha_lower_bound)} (")


def test_disk_margin_curve_passes_through_a_minimum_at_a_finite_frequency():
    """With skew and at the output, the minimum at ω > 0 lies on the drawn curve."""
    margin = mimo.multiloop_disk_margin(DIAGONAL, np.eye(2), 0.5, at="output")
    assert 0.0 < margin.frequency_rad_s < math.inf
    (panel,) = plotting.multiloop_disk_margin_plot(DIAGONAL, np.eye(2), skew=0.5,
                                                   at="output").axes
    curve = only(panel.lines, "alpha_guaranteed")
    x, y = marker(panel, "disk_margin_minimum")
    assert (x, y) == (margin.frequency_rad_s, margin.alpha_lower_bound)
    k = int(np.flatnonzero(curve.get_xdata() == x)[0])
    assert curve.get_ydata()[k] == pytest.approx(y, rel=1e-9)
    assert "σ = 0.5" in panel.get_title()


def test_disk_margin_of_an_unstable_loop_is_said_not_marked():
    """An unstable closed loop has no disk margin: no marker, the label says so."""
    (panel,) = plotting.multiloop_disk_margin_plot(SATELLITE, -np.eye(2)).axes
    assert by_gid(panel.lines, "disk_margin_minimum") == []
    assert "unstable" in only(panel.texts, "disk_margin_label").get_text()


# -- results and arguments --------------------------------------------------------------------
def test_loop_at_a_time_results_draw_themselves():
    """LoopAtATime.plot() is the Nyquist figure; MimoMargins.plot() draws the input and
    output channels side by side. The σ and μ figures need P and K: their results do not
    draw themselves."""
    margins = mimo.mimo_margins(SATELLITE, SATELLITE_K)
    assert plotting.plot.dispatch(mimo.LoopAtATime) is plotting.loop_at_a_time_nyquist
    figure = margins.input_loops.plot()
    assert isinstance(figure, Figure) and len(figure.axes) == 1
    figure = margins.plot()
    assert isinstance(figure, Figure) and len(figure.axes) == 2
    assert [ax.get_title().split(" (")[0] for ax in figure.axes] == [
        "loop at a time at the plant input", "loop at a time at the plant output"]
    assert not hasattr(margins.disk, "plot") and not hasattr(margins.peaks, "plot")


def test_mimo_figures_refuse_bad_arguments():
    """An unknown side, an unusable grid and a result of another type are refused."""
    with pytest.raises(InvalidValueError, match="^at:"):
        plotting.singular_values(SATELLITE, SATELLITE_K, at="middle")
    with pytest.raises(InvalidValueError, match="^omega:"):
        plotting.multiloop_disk_margin_plot(SATELLITE, SATELLITE_K, omega=[1.0, -1.0])
    with pytest.raises(InvalidValueError, match="^skew:"):
        plotting.multiloop_disk_margin_plot(SATELLITE, SATELLITE_K, skew=2.0)
    with pytest.raises(InvalidTypeError, match="^result:"):
        plotting.loop_at_a_time_nyquist(mimo.sensitivity_peaks(SATELLITE, SATELLITE_K))


def test_the_figures_of_a_loop_with_input_delays_draw_the_delayed_loop():
    """With input_delays the three figures draw raclab.mimo.delayed's loop: the σ_max(S)
    curve is its exact response, the peaks and the disk margin its figures, and each
    channel's phase-margin marker sits on the unit circle at −180° + PM."""
    delays = (0.05, 0.02)
    found = mimo.delayed_mimo_margins(DIAGONAL, np.eye(2), delays)
    (panel,) = plotting.singular_values(DIAGONAL, np.eye(2), input_delays=delays).axes
    curve = only(panel.lines, "sigma_max_S")
    w, drawn = curve.get_data()
    exact = np.linalg.svd(mimo.delayed_sensitivity_response(DIAGONAL, np.eye(2), delays, w),
                          compute_uv=False)[:, 0]
    np.testing.assert_allclose(drawn, exact, rtol=1e-12)
    assert np.max(np.diff(w)) * max(delays) <= math.radians(2.0) * (1 + 1e-9)
    assert marker(panel, "sensitivity_peak")[1] == found.sensitivity.value
    (panel,) = plotting.delayed_loop_at_a_time_nyquist(DIAGONAL, np.eye(2), delays).axes
    for c, channel in enumerate(found.loops.channels):
        point = complex(*marker(panel, f"phase_margin_channel_{c}"))
        assert abs(point) == pytest.approx(1.0, abs=1e-9)
        assert math.degrees(cmath.phase(point)) == pytest.approx(
            -180.0 + channel.phase_margin_deg, abs=1e-7)
    (panel,) = plotting.multiloop_disk_margin_plot(DIAGONAL, np.eye(2), input_delays=delays).axes
    assert marker(panel, "disk_margin_minimum")[1] == found.disk_margin.alpha
    # no delay at all: the rational figures
    (panel,) = plotting.singular_values(DIAGONAL, np.eye(2), input_delays=(0.0, 0.0)).axes
    assert marker(panel, "sensitivity_peak")[1] == mimo.sensitivity_peaks(
        DIAGONAL, np.eye(2)).input_sensitivity.value
