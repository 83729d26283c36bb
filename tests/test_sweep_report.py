"""Sweep views and the sweep report: what is drawn is the store's rows, the report is whole."""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from raclab import plotting  # noqa: E402
from raclab.cli import main  # noqa: E402
from raclab.errors import RaclabError  # noqa: E402
from raclab.report import sweep_report  # noqa: E402
from raclab.sweep import parse_sweep, read_results, run_sweep, summarize  # noqa: E402

EXTERNAL = re.compile(r"https?:|src=\"//|href=\"//|@import|<script|<link|<iframe|url\((?!#)",
                      re.IGNORECASE)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A 2-D sweep (gamma x tau1 grids, no leakage, wide projection) where some runs diverge."""
    directory = tmp_path_factory.mktemp("sweep") / "out"
    spec = parse_sweep({"benchmark": "actuator-poles",
                        "base": {"t_final": 4.0, "sigma": 0.0, "k_lower": -1000.0,
                                 "k_upper": 1000.0, "u_max": 1e9},
                        "axes": {"gamma": {"values": [2.0, 10.0, 50.0, 200.0]},
                                 "tau1": {"values": [0.02, 0.1]}}})
    run_sweep(spec, directory)
    frame, _ = read_results(directory)
    assert 0 < (frame["status"] == "diverged").sum() < len(frame)
    return directory, frame


def _offsets(figure, gid):
    return [c.get_offsets() for c in figure.axes[0].collections if c.get_gid() == gid]


def test_sweep_cells_are_the_worst_value_per_grid_point(store):
    """On two grid axes every cell is one scenario: its own metric, NaN where it diverged."""
    _, frame = store
    x_edges, y_edges, cells = plotting.sweep_cells(frame, "gamma", "tau1", "rms_error")
    assert cells.shape == (2, 4)
    for _, row in frame.iterrows():
        i = list(np.unique(frame["gamma"])).index(row["gamma"])
        j = list(np.unique(frame["tau1"])).index(row["tau1"])
        assert x_edges[i] < row["gamma"] < x_edges[i + 1]
        expected = row["rms_error"] if row["status"] == "ok" else np.nan
        np.testing.assert_equal(cells[j, i], expected)


def test_sweep_cells_bin_a_sampled_axis_and_keep_the_worst():
    """A sampled axis is binned; a cell holds the max (or min) of its scenarios."""
    import pandas

    frame = pandas.DataFrame({"p": np.linspace(0.0, 1.0, 101), "q": np.zeros(101),
                              "m": np.arange(101.0), "status": ["ok"] * 101})
    _, _, high = plotting.sweep_cells(frame, "p", "q", "m", bins=10)
    _, _, low = plotting.sweep_cells(frame, "p", "q", "m", bins=10, worst="min")
    assert high.shape == (1, 10) and high[0, 0] == 9.0 and high[0, -1] == 100.0
    assert low[0, 0] == 0.0 and low[0, 1] == 10.0
    with pytest.raises(RaclabError, match="worst: expected 'max' or 'min'"):
        plotting.sweep_cells(frame, "p", "q", "m", worst="mean")
    with pytest.raises(RaclabError, match="^r: expected a column"):
        plotting.sweep_cells(frame, "p", "r", "m")


def test_scatter_and_diverged_region_draw_every_scenario_once(store):
    """Points drawn per group equal the rows per status (and frozen stability)."""
    _, frame = store
    ok = frame["status"] == "ok"
    figure = plotting.sweep_scatter(frame, "gamma", "rms_error", color="tau1")
    (ran,), (diverged,) = _offsets(figure, "ran"), _offsets(figure, "diverged")
    assert len(ran) == ok.sum() and len(diverged) == (~ok).sum()
    np.testing.assert_array_equal(np.asarray(ran)[:, 1], frame.loc[ok, "rms_error"])
    region = plotting.diverged_region(frame, "gamma", "tau1")
    counts = {gid: sum(len(o) for o in _offsets(region, gid))
              for gid in ("ran", "frozen_unstable", "diverged")}
    unstable = ~frame["frozen_stable_at_max_k"]
    assert counts == {"ran": (ok & ~unstable).sum(), "frozen_unstable": (ok & unstable).sum(),
                      "diverged": (~ok).sum()}


def test_heatmap_mesh_is_the_cells(store):
    """The drawn mesh holds exactly sweep_cells' values."""
    _, frame = store
    figure = plotting.sweep_heatmap(frame, "gamma", "tau1", "small_gain_index_at_max_k")
    mesh = next(c for c in figure.axes[0].collections if c.get_gid() == "cells")
    _, _, cells = plotting.sweep_cells(frame, "gamma", "tau1", "small_gain_index_at_max_k")
    drawn = np.ma.filled(mesh.get_array().astype(float), np.nan).reshape(cells.shape)
    np.testing.assert_array_equal(drawn, cells)


def test_pareto_view_circles_the_front(store):
    """The circled points are the summary's Pareto front, in (rms_error, rms_control)."""
    directory, frame = store
    summary = summarize(directory)
    figure = plotting.sweep_pareto(frame, summary)
    (front,) = _offsets(figure, "pareto")
    expected = summary.pareto.sort_values("rms_error")[["rms_error", "rms_control"]].to_numpy()
    np.testing.assert_array_equal(np.asarray(front), expected)


def test_summary_plot_and_notebook_table(store):
    """SweepSummary.plot draws each view; _repr_html_ holds the counts and worst cases."""
    directory, _ = store
    summary = summarize(directory)
    for kind in ("pareto", "scatter", "heatmap", "diverged"):
        assert isinstance(summary.plot(kind), Figure)
    with pytest.raises(RaclabError, match="^kind: expected"):
        summary.plot("pie")
    html = summary._repr_html_()
    assert "<table" in html and "diverged fraction" in html and "rms_error" in html


def test_sweep_report_is_whole_and_self_contained(store):
    """Every view is present with a caption; every worst case and requirement is tabled."""
    directory, _ = store
    report = sweep_report(directory)
    html = report.to_html()
    ids = re.findall(r'<figure id="([^"]+)"', html)
    assert {"fig-sweep-pareto", "fig-sweep-diverged", "fig-sweep-heatmap-rms-error",
            "fig-sweep-heatmap-phase-reserve-deg-at-max-k",
            "fig-sweep-heatmap-small-gain-index-at-max-k",
            "fig-sweep-rms-error-gamma", "fig-sweep-rms-error-tau1"} <= set(ids)
    assert html.count("<figcaption") == len(ids) == html.count("<svg")
    summary = summarize(directory)
    for worst in summary.worst:
        assert worst.metric in html
    for name in summary.requirements:
        assert name in html
    assert not EXTERNAL.search(html)


def test_cli_summary_report_keeps_the_output(store, tmp_path, capsys):
    """`raclab sweep summary DIR --report F --save-figures D` prints what it prints without."""
    directory, _ = store
    assert main(["sweep", "summary", str(directory)]) == 0
    plain = capsys.readouterr()[0]
    target = tmp_path / "sweep.html"
    assert main(["sweep", "summary", str(directory), "--report", str(target),
                 "--save-figures", str(tmp_path / "figures")]) == 0
    assert capsys.readouterr()[0] == plain
    assert target.read_text().startswith("<!DOCTYPE html>")
    saved = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert "fig-sweep-pareto.png" in saved and "fig-sweep-pareto.svg" in saved
    assert main(["sweep", "summary", str(directory), "--report", str(tmp_path / "x.txt")]) == 2
