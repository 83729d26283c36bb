"""Figures draw the numbers they claim: margins, circles, shading and lines checked on the data."""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display in tests; the module itself never needs one

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from raclab import TransferFunction, loop_margins  # noqa: E402
from raclab import plotting  # noqa: E402
from raclab.benchmarks import actuator_poles  # noqa: E402
from raclab.errors import InvalidTypeError, InvalidValueError  # noqa: E402
from raclab.frozen import FrozenTrajectory, small_gain_indices  # noqa: E402
from raclab.lyapunov import ultimate_bound  # noqa: E402
from raclab.margins import disk_gain_interval  # noqa: E402
from raclab.simulate import METRICS, SimResult, simulate  # noqa: E402
from raclab.workflow import Criterion, Verdict  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# L(s; k) of the spec's benchmark at the aggressive case's peak gain k = 10
PEAK_LOOP = actuator_poles.frozen_loop(10.0, 1.0, 0.05, 0.02)[0]


def by_gid(artists, gid):
    return [a for a in artists if a.get_gid() == gid]


def x_extent(patch):
    """The data-x range of an axvspan patch (its vertices in data x, axes y)."""
    vertices = patch.get_path().transformed(patch.get_patch_transform()).vertices
    return float(vertices[:, 0].min()), float(vertices[:, 0].max())


def number_after(label: str, text: str) -> float:
    """The number printed after ``label`` (six significant digits by plotting._fmt)."""
    match = re.search(re.escape(label) + r"\s*([-+0-9.e]+)", text)
    assert match, (label, text)
    return float(match.group(1))


def synthetic_result(control, *, u_max_like=None, q=2) -> SimResult:
    """A one-scenario SimResult with the given control trace (other signals simple)."""
    control = np.asarray(control, dtype=float)
    T = control.size
    t = np.arange(T) * 0.1
    x = np.sin(t)[None, :, None]
    x_m = np.cos(t)[None, :, None]
    theta = np.stack([np.linspace(0, 1, T), np.linspace(2, 1, T)], axis=1)[None][:, :, :q]
    return SimResult(
        t=t, error_norm=np.abs(x - x_m)[:, :, 0], control=control[None, :], theta_hat=theta,
        x=x, x_m=x_m, metrics={name: np.zeros(1) for name in METRICS},
        theta_max_abs=np.ones((1, q)), theta_final=np.ones((1, q)), status=np.array(["ok"]),
        diverged_at_s=np.array([np.nan]), parameter_names=["k", "k_r"][:q], dt=0.1)


# -- time response ----------------------------------------------------------------------------
def test_saturation_shading_covers_exactly_the_saturated_samples():
    """Each sample lies in a shaded span exactly when |u| is at the limit (sample and hold)."""
    u = [0.0, 5.0, 5.0, 1.0, -5.0, 0.0, 5.0, 5.0, 5.0, 2.0, -4.999]
    result = synthetic_result(u)
    np.testing.assert_allclose(plotting.saturation_intervals(result.t, u, 5.0),
                               [(0.1, 0.3), (0.4, 0.5), (0.6, 0.9)], rtol=1e-12)
    figure = plotting.time_response(result, u_max=5.0)
    ax_u = figure.axes[2]
    spans = [x_extent(p) for p in by_gid(ax_u.patches, "saturation")]
    assert len(spans) == 3
    for t, value in zip(result.t, u):
        shaded = any(lo - 1e-12 <= t < hi - 1e-12 for lo, hi in spans)
        assert shaded == (abs(value) >= 5.0), (t, value)
    # the same spans on every panel, and the limits drawn at ±u_max
    assert all(len(by_gid(ax.patches, "saturation")) == 3 for ax in figure.axes)
    assert sorted(line.get_ydata()[0] for line in by_gid(ax_u.lines, "u_limit")) == [-5.0, 5.0]


def test_time_response_draws_the_simulated_signals():
    """x, x_m, e = x − x_m and u are the SimResult's arrays; u_max comes from the loop."""
    loop = actuator_poles.adaptive_loop(gamma=60.0, sigma=0.0, u_max=2.0)
    result = simulate(loop, t_final=2.0, dt=5e-4, record_points=200)
    figure = plotting.time_response(result, loop=loop)
    ax_x, ax_e, ax_u = figure.axes
    np.testing.assert_array_equal(by_gid(ax_x.lines, "x[0]")[0].get_ydata(), result.x[0, :, 0])
    np.testing.assert_array_equal(by_gid(ax_x.lines, "x_m[0]")[0].get_ydata(), result.x_m[0, :, 0])
    np.testing.assert_array_equal(by_gid(ax_e.lines, "e[0]")[0].get_ydata(),
                                  result.x[0, :, 0] - result.x_m[0, :, 0])
    np.testing.assert_array_equal(by_gid(ax_u.lines, "u")[0].get_ydata(), result.control[0])
    saturated = np.abs(result.control[0]) >= 2.0
    assert saturated.any()  # the limit of 2 is reached in this run
    spans = [x_extent(p) for p in by_gid(ax_u.patches, "saturation")]
    inside = np.array([any(lo <= t < hi for lo, hi in spans) for t in result.t])
    np.testing.assert_array_equal(inside, saturated)


# -- parameters -------------------------------------------------------------------------------
def test_parameter_lines_show_projection_bounds_and_ideal_values():
    """θ̂(t) lines, the loop's box [0, 10] dotted, and the given θ* = (1, 2) dashed."""
    loop = actuator_poles.adaptive_loop()
    result = synthetic_result(np.zeros(11))
    figure = plotting.parameter_trajectories(result, loop=loop, ideal=[1.0, 2.0])
    ax = figure.axes[0]
    for j, (name, ideal) in enumerate((("k", 1.0), ("k_r", 2.0))):
        np.testing.assert_array_equal(by_gid(ax.lines, f"theta[{name}]")[0].get_ydata(),
                                      result.theta_hat[0, :, j])
        assert set(by_gid(ax.lines, f"ideal[{name}]")[0].get_ydata()) == {ideal}
        assert set(by_gid(ax.lines, f"lower[{name}]")[0].get_ydata()) == {0.0}
        assert set(by_gid(ax.lines, f"upper[{name}]")[0].get_ydata()) == {10.0}
    # unknown ideal entries (None) are not drawn
    figure = plotting.parameter_trajectories(result, ideal=[None, 2.0])
    lines = figure.axes[0].lines
    assert not by_gid(lines, "ideal[k]") and by_gid(lines, "ideal[k_r]")


# -- frozen margins ---------------------------------------------------------------------------
def synthetic_trajectory(stable) -> FrozenTrajectory:
    n = len(stable)
    t = np.linspace(0.0, 4.0, n)
    ramp = np.linspace(1.0, 2.0, n)
    return FrozenTrajectory(
        t=t, theta_hat=np.column_stack([ramp, ramp]), phase_margin_deg=-60.0 / ramp,
        phase_reserve_deg=60.0 / ramp, gain_margin_db=20.0 / ramp, gain_reserve_db=18.0 / ramp,
        delay_margin_s=0.5 / ramp, peak_sensitivity=ramp, small_gain_index=0.4 * ramp,
        phase_margin_frequency_rad_s=ramp, closed_loop_stable=np.array(stable, dtype=bool),
        disk_margin=0.8 / ramp)


def test_frozen_margins_draw_values_requirements_and_first_instability():
    """Five panels of the trajectory's reserves (never the signed PM), requirement lines at
    their values, and the first frozen-unstable instant marked on every panel."""
    trajectory = synthetic_trajectory([True, True, False, False, True])
    reqs = {"pm_min_deg": 45.0, "gm_min_db": 6.0, "delay_margin_min_s": 0.1, "ms_max": 1.8,
            "rho_max": 1.0, "saturation_max": 0.05}  # the last has no panel: ignored
    figure = plotting.frozen_margins(trajectory, requirements=reqs)
    assert len(figure.axes) == 5
    for ax, (name, key) in zip(figure.axes, (
            ("phase_reserve_deg", "pm_min_deg"), ("gain_reserve_db", "gm_min_db"),
            ("delay_margin_s", "delay_margin_min_s"), ("peak_sensitivity", "ms_max"),
            ("small_gain_index", "rho_max"))):
        np.testing.assert_array_equal(by_gid(ax.lines, name)[0].get_ydata(),
                                      getattr(trajectory, name))
        assert set(by_gid(ax.lines, f"requirement[{key}]")[0].get_ydata()) == {reqs[key]}
        first = by_gid(ax.lines, "first_unstable")
        assert len(first) == 1 and set(first[0].get_xdata()) == {trajectory.t[2]}
        # the unstable instants t[2], t[3] held until t[4]
        spans = [x_extent(p) for p in by_gid(ax.patches, "frozen_unstable")]
        np.testing.assert_allclose(spans, [(trajectory.t[2], trajectory.t[4])], rtol=1e-12)
    stable = plotting.frozen_margins(synthetic_trajectory([True] * 4))
    assert not by_gid(stable.axes[0].lines, "first_unstable")


def test_margin_family_of_a_batch():
    """A LoopMarginsBatch over k: the drawn phase reserve is the batch's, sorted by k."""
    ks = np.array([8.0, 2.0, 5.0])
    batch = loop_margins(actuator_poles.frozen_loop(ks, 1.0, 0.05, 0.02))
    figure = batch.plot(ks, xlabel="k")
    pm = by_gid(figure.axes[0].lines, "phase_reserve_deg")[0]
    order = np.argsort(ks)
    np.testing.assert_array_equal(pm.get_xdata(), ks[order])
    np.testing.assert_array_equal(pm.get_ydata(), batch.phase_reserve_deg[order])


# -- Bode and Nyquist -------------------------------------------------------------------------
@pytest.mark.parametrize("loop", [PEAK_LOOP, TransferFunction([25.0], [1, 10, 10, 10], delay=0.1)],
                         ids=["benchmark-k10", "delayed"])
def test_bode_annotates_the_exact_margins(loop):
    """The PM and GM written on the plot are loop_margins' (6 significant digits), and the
    drawn curves pass |L| = 1 at every gain crossover and ∠L = −180° at the phase crossover."""
    m = loop_margins(loop)
    figure = plotting.bode(loop)
    ax_mag, ax_phase = figure.axes
    pm_text = by_gid(ax_phase.texts, "phase_margin")[0].get_text()
    gm_text = by_gid(ax_mag.texts, "gain_margin")[0].get_text()
    # six significant digits: the relative rounding error is below 5e-6
    assert number_after("PM =", pm_text) == pytest.approx(m.phase_margin_deg, rel=5e-6)
    assert number_after("GM =", gm_text) == pytest.approx(m.gain_margin_db, rel=5e-6)
    magnitude = by_gid(ax_mag.lines, "magnitude_db")[0]
    w, mag_db = magnitude.get_xdata(), magnitude.get_ydata()
    phase = by_gid(ax_phase.lines, "phase_deg")[0].get_ydata()
    for wc in m.gain_crossovers_rad_s:
        # the grid holds the exact crossover frequency: |L| = 1 there to rounding
        assert abs(mag_db[np.flatnonzero(w == wc)[0]]) < 1e-9
    crossing = phase[np.flatnonzero(w == m.gain_margin_frequency_rad_s)[0]]
    assert (crossing + 180.0) % 360.0 == pytest.approx(0.0, abs=1e-7)
    marked = sorted(line.get_xdata()[0] for line in by_gid(ax_mag.lines, "gain_crossover"))
    np.testing.assert_array_equal(marked, m.gain_crossovers_rad_s)
    # the margin bar spans the phase margin from its −180° level
    bar = by_gid(ax_phase.lines, "phase_margin_bar")[0].get_ydata()
    assert bar[1] - bar[0] == pytest.approx(m.phase_margin_deg, rel=1e-12)


def test_nyquist_ms_circle_and_disk_margin_disk():
    """The Ms circle has centre −1 and radius 1/Ms, and the curve touches it; the disk of the
    disk margin passes through −1/γ_min and −1/γ_max and the curve touches it too."""
    m = loop_margins(PEAK_LOOP)
    figure = m.plot(PEAK_LOOP, kind="nyquist")
    ax = figure.axes[0]
    circle = by_gid(ax.patches, "ms_circle")[0]
    assert circle.center == (-1.0, 0.0)
    assert circle.get_radius() == 1.0 / m.peak_sensitivity
    curve = by_gid(ax.lines, "nyquist")[0]
    z = curve.get_xdata() + 1j * curve.get_ydata()
    # the grid holds the peak frequency of |S|, so the closest point is at 1/Ms to rounding
    assert np.min(np.abs(z + 1.0)) == pytest.approx(1.0 / m.peak_sensitivity, rel=1e-9)
    disk = by_gid(ax.patches, "disk_margin")[0]
    low, high = disk_gain_interval(m.disk_margin)
    cx, cy = disk.center
    assert cy == 0.0
    assert sorted([cx - disk.get_radius(), cx + disk.get_radius()]) == pytest.approx(
        sorted([-1.0 / low, -1.0 / high]), rel=1e-12)
    gap = np.abs(z - cx) - disk.get_radius()
    # outside the disk everywhere (to rounding), touching at the disk-margin frequency
    assert gap.min() == pytest.approx(0.0, abs=1e-9)
    mirror = by_gid(ax.lines, "nyquist_mirror")[0]
    np.testing.assert_array_equal(mirror.get_ydata(), -curve.get_ydata())
    assert by_gid(ax.lines, "critical_point")[0].get_xdata()[0] == -1.0


def test_disk_exclusion_circle_balanced_is_the_apollonius_circle():
    """For σ = 0 the region is |L − 1|/|L + 1| <= 2/α: its boundary points satisfy it."""
    center, radius = plotting.disk_exclusion_circle(0.8)
    boundary = center + radius * np.exp(1j * np.linspace(0, 2 * np.pi, 50))
    np.testing.assert_allclose(np.abs(boundary - 1) / np.abs(boundary + 1), 2 / 0.8, rtol=1e-12)
    assert plotting.disk_exclusion_circle(0.0) is None


# -- small gain -------------------------------------------------------------------------------
def test_small_gain_one_theta_peak_is_the_exact_rho():
    """At θ̄ = (10, 2) the annotated ρ is small_gain_indices' (the spec listing's 0.442901) and
    the drawn |T0·Wm| peaks at it from below."""
    loop = actuator_poles.adaptive_loop()
    rho = float(small_gain_indices(loop, [[10.0, 2.0]])[0])
    figure = plotting.small_gain(loop, [10.0, 2.0])
    ax = figure.axes[0]
    annotated = number_after("ρ =", by_gid(ax.texts, "rho")[0].get_text())
    assert annotated == pytest.approx(rho, rel=5e-6)
    assert rho == pytest.approx(0.4429014566649106, rel=1e-6)
    curve = by_gid(ax.lines, "T0Wm_highlight")[0].get_ydata()
    # a drawing grid of 2000 points: the sampled peak is within 0.1% below the exact one
    assert rho * (1 - 1e-3) <= curve.max() <= rho * (1 + 1e-12)
    assert set(by_gid(ax.lines, "unit_line")[0].get_ydata()) == {1.0}
    t0 = by_gid(ax.lines, "T0")[0].get_ydata()
    wm = by_gid(ax.lines, "Wm")[0].get_ydata()
    np.testing.assert_allclose(t0 * wm, curve, rtol=1e-12)


def test_small_gain_family_draws_every_row_and_highlights_the_given_point():
    """One thin curve per θ̄ of the family; the highlighted θ̄ carries its own exact ρ."""
    loop = actuator_poles.adaptive_loop()
    rows = np.column_stack([np.linspace(0.0, 10.0, 6), np.full(6, 2.0)])
    figure = plotting.small_gain(loop, rows, highlight=[4.0, 2.0])
    ax = figure.axes[0]
    assert len(by_gid(ax.lines, "T0Wm")) == 6
    rho = float(small_gain_indices(loop, [[4.0, 2.0]])[0])
    annotated = number_after("ρ =", by_gid(ax.texts, "rho")[0].get_text())
    assert annotated == pytest.approx(rho, rel=5e-6)


# -- residual set -----------------------------------------------------------------------------
def test_residual_set_boundary_and_trajectory():
    """The drawn boundary is c_e e² + c_θ θ̃² = c_0; the trajectory is (‖e‖, ‖θ̂ − θ*‖)."""
    bound = ultimate_bound(-2.0, 1.0, 4.0, sigma=0.15 / 8.0, d_max=0.05,
                           theta_star_norm=math.sqrt(5.0), Gamma=8.0)
    result = synthetic_result(np.zeros(11))
    theta_star = [1.0, 2.0]
    figure = plotting.residual_set(bound, result, theta_star=theta_star)
    ax = figure.axes[0]
    edge = by_gid(ax.lines, "residual_boundary")[0]
    e, th = edge.get_xdata(), edge.get_ydata()
    np.testing.assert_allclose(bound.c_e * e ** 2 + bound.c_theta * th ** 2, bound.c_0, rtol=1e-9)
    assert e.max() == pytest.approx(bound.error_radius, rel=1e-12)
    path = by_gid(ax.lines, "trajectory")[0]
    np.testing.assert_array_equal(path.get_xdata(), result.error_norm[0])
    np.testing.assert_allclose(path.get_ydata(),
                               np.linalg.norm(result.theta_hat[0] - theta_star, axis=1))
    assert by_gid(ax.lines, "ultimate_bound_e")[0].get_xdata()[0] == bound.asymptotic_error_bound


# -- tables and verdicts ----------------------------------------------------------------------
def test_benchmark_summary_bars_are_the_table_columns():
    """Each panel's bars are the table's column, one per case."""
    table = actuator_poles.run_cases(t_final=2.0)
    figure = table.plot()
    for column in ("rms_error", "max_k", "phase_margin_deg_at_max_k", "small_gain_index_at_max_k"):
        bars = [p for ax in figure.axes for p in ax.patches if p.get_gid() == column]
        np.testing.assert_allclose([b.get_height() for b in bars], getattr(table, column))
    shown = table._repr_html_()
    assert all(f">{name}<" in shown for name in actuator_poles.CSV_COLUMNS + ("status",))


def test_verdict_overview_reserves():
    """A '>= b' row has reserve value/b, a '<= b' row b/value; rows without a bound are left out."""
    criteria = (Criterion("pm", 60.0, ">= 45 deg", True), Criterion("rho", 0.5, "< 1", True),
                Criterion("sat", 0.1, "<= 0.05", False), Criterion("status", "ok", "ok", True),
                Criterion("rate", 2.0, "<= 1", True, warning=True))
    verdict = Verdict("demo", "<dict>", criteria, {})
    figure = verdict.plot()
    bars = by_gid(figure.axes[0].patches, "reserve")
    # bars start at 1 and end at the reserve (width = reserve − 1, left to right)
    np.testing.assert_allclose([1.0 + b.get_width() for b in bars],
                               [60 / 45, 1 / 0.5, 0.05 / 0.1, 1 / 2.0])
    colors = [b.get_facecolor()[:3] for b in bars]
    assert colors[2] == pytest.approx(matplotlib.colors.to_rgb("tab:red"))
    assert colors[3] == pytest.approx(matplotlib.colors.to_rgb("tab:orange"))
    shown = verdict._repr_html_()
    assert "verdict: FAIL (3 pass, 1 warn, 1 fail)" in shown and '<td class="warn">WARN' in shown
    assert all(f">{c.name}<" in shown for c in criteria)


# -- the API: ax, errors, methods, lazy import ------------------------------------------------
def test_given_axes_are_used_and_checked():
    """A caller's Axes are drawn on and their figure returned; a wrong count names ``ax``."""
    figure = Figure()
    axes = figure.subplots(2, 1)
    assert plotting.bode(PEAK_LOOP, ax=axes) is figure
    assert by_gid(axes[0].lines, "magnitude_db")
    with pytest.raises(InvalidValueError, match="^ax: expected a sequence of 2 Axes"):
        plotting.bode(PEAK_LOOP, ax=axes[0])
    with pytest.raises(InvalidTypeError, match="^result:"):
        plotting.time_response("not a result")
    with pytest.raises(InvalidValueError, match="^index:"):
        plotting.time_response(synthetic_result(np.zeros(3)), index=1)


def test_result_methods_plot_and_show_html():
    """SimResult, FrozenTrajectory and LoopMargins draw through raclab.plotting and show every
    metric name in their notebook tables."""
    result = synthetic_result(np.zeros(5))
    assert isinstance(result.plot(), Figure) and isinstance(result.plot(kind="parameters"), Figure)
    assert all(name in result._repr_html_() for name in METRICS)
    trajectory = synthetic_trajectory([True, False])
    assert isinstance(trajectory.plot(), Figure)
    assert all(name in trajectory._repr_html_() for name in trajectory.summary().to_dict())
    m = loop_margins(PEAK_LOOP)
    assert isinstance(m.plot(PEAK_LOOP), Figure)
    assert all(f">{name}<" in m._repr_html_() for name in m.to_dict())
    batch = loop_margins(actuator_poles.frozen_loop(np.linspace(1, 10, 60), 1.0, 0.05, 0.02))
    assert "10 more rows not shown" in batch._repr_html_()
    with pytest.raises(InvalidValueError, match="^kind:"):
        m.plot(PEAK_LOOP, kind="polar")


def _plottable_types():
    """Every result class with a .plot(), in the modules that define them."""
    import raclab.benchmarks.actuator_poles  # noqa: F401
    import raclab.frozen_mimo  # noqa: F401
    import raclab.mimo  # noqa: F401
    import raclab.sweep  # noqa: F401
    import raclab.workflow  # noqa: F401
    from raclab._plottable import Plottable

    found, todo = set(), [Plottable]
    while todo:
        for cls in todo.pop().__subclasses__():
            found.add(cls)
            todo.append(cls)
    return found


def test_every_result_type_draws_itself_without_arguments(tmp_path):
    """.plot() with no argument returns a Figure for every result type there is, frozen
    loops without a reserve (Ms inf) and a loop with L(0) < 0 (a phase crossover at ω = 0)
    among them; a type added without a case here fails."""
    from raclab import mimo
    from raclab.config import load_scenario
    from raclab.frozen_mimo import mimo_figures_of
    from raclab.sweep import parse_sweep, run_sweep, summarize

    two_input = load_scenario(EXAMPLES / "two_input_coupled.toml").loop
    theta0 = np.asarray(two_input.theta0)
    satellite = mimo.StateSpace([[0.0, 10.0], [-10.0, 0.0]], np.eye(2),
                                [[1.0, 10.0], [-10.0, 1.0]], np.zeros((2, 2)))
    unstable = synthetic_trajectory([True, False, True])
    object.__setattr__(unstable, "peak_sensitivity", np.array([1.2, math.inf, 1.4]))
    spec = parse_sweep({"benchmark": "actuator-poles", "base": {"t_final": 0.5},
                        "axes": {"gamma": {"values": [2.0, 5.0]}}})
    run_sweep(spec, tmp_path / "sweep")
    negative = TransferFunction([-0.5], [1.0, 1.0])  # L(0) = −0.5: GM 6.02 dB at ω = 0
    assert loop_margins(negative).gain_margin_frequency_rad_s == 0.0
    cases = {
        SimResult: [synthetic_result(np.zeros(5))],
        FrozenTrajectory: [synthetic_trajectory([True, True]), unstable],
        "MimoFrozenTrajectory": mimo_figures_of([(two_input, [0.0, 1.0],
                                                  [theta0, 0.9 * theta0])]),
        "LoopMargins": [loop_margins(PEAK_LOOP), loop_margins(negative),
                        loop_margins(100.0 * PEAK_LOOP)],
        "LoopMarginsBatch": [loop_margins(actuator_poles.frozen_loop(
            np.array([2.0, 10.0, 200.0]), 1.0, 0.05, 0.02))],
        "Verdict": [Verdict("demo", "<dict>", (Criterion("pm", 60.0, ">= 45 deg", True),), {})],
        "ActuatorPolesTable": [actuator_poles.run_cases(t_final=0.2)],
        "SweepSummary": [summarize(tmp_path / "sweep")],
        "MimoMargins": [mimo.mimo_margins(satellite, np.eye(2)),
                        mimo.mimo_margins(satellite, -np.eye(2))],
        "LoopAtATime": [mimo.mimo_margins(satellite, np.eye(2)).input_loops],
    }
    cases = {cls if isinstance(cls, str) else cls.__name__: results
             for cls, results in cases.items()}
    assert {cls.__name__ for cls in _plottable_types()} == set(cases)
    for name, results in cases.items():
        for result in results:
            assert type(result).__name__ == name
            assert isinstance(result.plot(), Figure), name
    assert isinstance(loop_margins(negative).plot(kind="nyquist"), Figure)
    assert loop_margins(100.0 * PEAK_LOOP).peak_sensitivity == math.inf
    hand_made = dataclasses.replace(loop_margins(PEAK_LOOP))  # a copy knows no loop
    with pytest.raises(InvalidValueError, match="^loop: expected the loop L these margins"):
        hand_made.plot()


def test_bode_of_a_loop_negative_at_zero_marks_the_gain_margin_at_the_left_edge():
    """L = −0.5/(s + 1) crosses −180° at ω = 0: its gain margin (6.02 dB) is drawn from the
    curve at the grid's first frequency (a decade below the corner) and labelled at 0 rad/s."""
    loop = TransferFunction([-0.5], [1.0, 1.0])
    m = loop_margins(loop)
    ax_mag, _ = plotting.bode(loop).axes
    curve = by_gid(ax_mag.lines, "magnitude_db")[0]
    w, magnitude_db = curve.get_xdata(), curve.get_ydata()
    bar = by_gid(ax_mag.lines, "gain_margin_bar")[0]
    assert set(bar.get_xdata()) == {w[0]} and w[0] <= 0.1
    assert list(bar.get_ydata()) == [magnitude_db[0], 0.0]
    assert magnitude_db[0] == pytest.approx(-m.gain_margin_db, abs=0.05)  # flat below the corner
    text = by_gid(ax_mag.texts, "gain_margin")[0].get_text()
    assert number_after("GM =", text) == pytest.approx(m.gain_margin_db, rel=5e-6)
    assert text.endswith("at 0 rad/s")


def test_results_draw_through_the_drawer_registered_for_their_type():
    """A result's .plot is the Plottable mixin's, handing it to the one drawer plotting.plot
    registers for its type (whose signature checks the arguments); other objects are refused."""
    from raclab._plottable import Plottable
    from raclab.margins import LoopMargins, LoopMarginsBatch
    from raclab.sweep import SweepSummary

    results = (SimResult, FrozenTrajectory, LoopMargins, LoopMarginsBatch, SweepSummary,
               actuator_poles.ActuatorPolesTable)
    for cls in results:
        assert cls.plot is Plottable.plot, cls
        assert plotting.plot.dispatch(cls) is not plotting.plot.dispatch(object), cls
    assert plotting.plot.dispatch(FrozenTrajectory) is plotting.frozen_margins
    assert plotting.plot.dispatch(Verdict) is plotting.verdict_overview
    trajectory = synthetic_trajectory([True, True])
    assert isinstance(plotting.plot(trajectory), Figure)
    with pytest.raises(TypeError, match="xlabel"):
        trajectory.plot(xlabel="t")
    with pytest.raises(InvalidTypeError, match="^result: expected a raclab result with a figure "
                       r"\(ActuatorPolesTable, FrozenTrajectory, "):
        plotting.plot("not a result")


def test_analysis_modules_do_not_import_matplotlib():
    """Importing raclab, its analysis modules, the CLI and the report module loads no
    matplotlib and no raclab.plotting (they are imported when a figure is drawn)."""
    code = ("import sys, raclab, raclab.workflow, raclab.simulate, raclab.frozen, raclab.design, "
            "raclab.config, raclab.cli, raclab.report, raclab.benchmarks.actuator_poles\n"
            "bad = [m for m in sys.modules if m.split('.')[0] == 'matplotlib' "
            "or m == 'raclab.plotting']\n"
            "assert not bad, bad\n")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
