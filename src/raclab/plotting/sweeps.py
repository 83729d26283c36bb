"""Figures of a sweep's result table: a metric against a swept parameter, its worst value
over a parameter plane, where runs diverge, and the Pareto front (``SweepSummary.plot()``)."""

from __future__ import annotations

import numpy as np

from ..errors import invalid_value
from ..status import RunStatus
from ..sweep import SweepSummary, read_results
from ._common import _UNSTABLE_COLOR, _axes
from ._dispatch import plot

# Beyond this many points a scatter is drawn as an image inside the SVG: a 10,000-point
# vector scatter is megabytes of markup and slow to open.
_VECTOR_POINTS = 1500


def _sweep_columns(frame, *names) -> None:
    for name in names:
        if name not in frame.columns:
            raise invalid_value(name, f"a column of the sweep table ({', '.join(frame.columns)})",
                                name)


def _cells(values, bins: int):
    """Cell edges of one axis: one cell per value for a grid axis, else ``bins`` equal bins."""
    distinct = np.unique(values)
    if distinct.size <= bins:
        if distinct.size == 1:
            return np.array([distinct[0] - 0.5, distinct[0] + 0.5]), distinct
        middles = 0.5 * (distinct[1:] + distinct[:-1])
        edges = np.concatenate([[2 * distinct[0] - middles[0]], middles,
                                [2 * distinct[-1] - middles[-1]]])
        return edges, distinct
    edges = np.linspace(distinct[0], distinct[-1], bins + 1)
    return edges, 0.5 * (edges[1:] + edges[:-1])


def sweep_cells(frame, x: str, y: str, metric: str, *, worst: str = "max", bins: int = 20):
    """(x edges, y edges, cell values): the worst ``metric`` of the scenarios in each cell.

    A grid axis gets one cell per value, a sampled one ``bins`` equal bins; an empty cell is
    NaN. Only scenarios that ran to the end count (``status == "ok"``).

    Parameters
    ----------
    frame : pandas.DataFrame
        A sweep's results (:func:`raclab.sweep.read_results`).
    x, y : str
        The two swept parameters (columns).
    metric : str
        The column whose worst value fills a cell.
    worst : {"max", "min"}, optional
        Whether the worst value is the largest or the smallest.
    bins : int, optional
        Bins of a sampled axis (an axis with more distinct values than this).

    Returns
    -------
    (x_edges, y_edges, cells) : (numpy.ndarray, numpy.ndarray, numpy.ndarray)
        Cell edges and values, ``cells`` of shape (len(y_edges) − 1, len(x_edges) − 1).

    Raises
    ------
    InvalidValueError
        A column the frame lacks, or ``worst`` not "max" or "min".
    """
    _sweep_columns(frame, x, y, metric)
    if worst not in ("max", "min"):
        raise invalid_value("worst", "'max' or 'min'", worst)
    ok = frame[frame["status"] == RunStatus.OK]
    xs, ys = ok[x].to_numpy(dtype=float), ok[y].to_numpy(dtype=float)
    x_edges, _ = _cells(frame[x].to_numpy(dtype=float), bins)
    y_edges, _ = _cells(frame[y].to_numpy(dtype=float), bins)
    i = np.clip(np.searchsorted(x_edges, xs, side="right") - 1, 0, x_edges.size - 2)
    j = np.clip(np.searchsorted(y_edges, ys, side="right") - 1, 0, y_edges.size - 2)
    cells = np.full((y_edges.size - 1, x_edges.size - 1), np.nan)
    values = ok[metric].to_numpy(dtype=float)
    pick = np.fmax if worst == "max" else np.fmin
    for a, b, v in zip(j, i, values):
        cells[a, b] = v if np.isnan(cells[a, b]) else pick(cells[a, b], v)
    return x_edges, y_edges, cells


def sweep_scatter(frame, parameter: str, metric: str, *, color: str | None = None, ax=None):
    """``metric`` against a swept ``parameter``, one point per scenario.

    Scenarios that diverged are red crosses (their metric covers the run up to divergence);
    ``color`` colours the others by a third column (e.g. another swept parameter).

    Parameters
    ----------
    frame : pandas.DataFrame
        A sweep's results.
    parameter : str
        The swept parameter on the x axis.
    metric : str
        The result column on the y axis.
    color : str, optional
        A column colouring the points.
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new Figure).

    Returns
    -------
    matplotlib.figure.Figure
        Point sets with gids ``ran`` and ``diverged``.

    Raises
    ------
    InvalidValueError
        A column the frame lacks, or an ``ax`` that is not one Axes.
    """
    _sweep_columns(frame, parameter, metric, *(() if color is None else (color,)))
    figure, (axis,) = _axes(ax, 1, (6.4, 4.0))
    ok = frame["status"] == RunStatus.OK
    kwargs = {}
    if color is not None:
        kwargs = dict(c=frame.loc[ok, color].to_numpy(dtype=float), cmap="viridis")
    points = axis.scatter(frame.loc[ok, parameter], frame.loc[ok, metric], s=9, gid="ran", rasterized=len(frame) > _VECTOR_POINTS,
                          label="ran to the end", **kwargs)
    if color is not None:
        figure.colorbar(points, ax=axis, label=color)
    if (~ok).any():
        axis.scatter(frame.loc[~ok, parameter], frame.loc[~ok, metric], marker="x", s=18,
                     color=_UNSTABLE_COLOR, gid="diverged", label="diverged",
                     rasterized=len(frame) > _VECTOR_POINTS)
    axis.set_xlabel(parameter)
    axis.set_ylabel(metric)
    axis.grid(True, alpha=0.3)
    axis.legend(loc="best", fontsize="small")
    return figure


def sweep_heatmap(frame, x: str, y: str, metric: str, *, worst: str = "max", bins: int = 20,
                  ax=None):
    """The worst ``metric`` over each cell of the (x, y) parameter plane (see
    :func:`sweep_cells`); cells where a scenario diverged are hatched.

    Parameters
    ----------
    frame, x, y, metric, worst, bins
        As for :func:`sweep_cells`.
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new Figure).

    Returns
    -------
    matplotlib.figure.Figure
        The cells with gid ``cells``, diverged scenarios ``diverged``.

    Raises
    ------
    InvalidValueError
        As :func:`sweep_cells`, or an ``ax`` that is not one Axes.
    """
    x_edges, y_edges, cells = sweep_cells(frame, x, y, metric, worst=worst, bins=bins)
    figure, (axis,) = _axes(ax, 1, (6.4, 4.4))
    mesh = axis.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(cells), cmap="viridis",
                           gid="cells")
    figure.colorbar(mesh, ax=axis, label=f"{metric} ({worst} per cell)")
    diverged = frame[frame["status"] != RunStatus.OK]
    if len(diverged):
        axis.scatter(diverged[x], diverged[y], marker="x", s=18, color=_UNSTABLE_COLOR,
                     gid="diverged", label="diverged")
        axis.legend(loc="best", fontsize="small")
    axis.set_xlabel(x)
    axis.set_ylabel(y)
    return figure


def diverged_region(frame, x: str, y: str, *, ax=None):
    """The (x, y) parameter plane: scenarios that ran to the end, that diverged, and those
    whose frozen loop lost stability (along the run or where it was frozen).

    Parameters
    ----------
    frame : pandas.DataFrame
        A sweep's results.
    x, y : str
        The two swept parameters.
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new Figure).

    Returns
    -------
    matplotlib.figure.Figure
        Point sets with gids ``ran``, ``frozen_unstable`` and ``diverged``.

    Raises
    ------
    InvalidValueError
        A column the frame lacks, or an ``ax`` that is not one Axes.
    """
    _sweep_columns(frame, x, y)
    figure, (axis,) = _axes(ax, 1, (6.4, 4.4))
    ok = (frame["status"] == RunStatus.OK).to_numpy()
    unstable = np.zeros(len(frame), dtype=bool)
    for column in ("frozen_stable_at_max_k", "frozen_stable_final"):
        if column in frame.columns:
            unstable |= ~frame[column].to_numpy(dtype=bool)
    if "first_frozen_unstable_at_s" in frame.columns:
        unstable |= np.isfinite(frame["first_frozen_unstable_at_s"].to_numpy(dtype=float))
    groups = (("stable, ran to the end", ok & ~unstable, "o", "tab:green", "ran"),
              ("frozen loop unstable", ok & unstable, "s", "tab:orange", "frozen_unstable"),
              ("diverged", ~ok, "x", _UNSTABLE_COLOR, "diverged"))
    for label, mask, marker, color, gid in groups:
        if mask.any():
            axis.scatter(frame.loc[mask, x], frame.loc[mask, y], marker=marker, s=14, color=color,
                         label=f"{label} ({int(mask.sum())})", gid=gid,
                         rasterized=int(mask.sum()) > _VECTOR_POINTS)
    axis.set_xlabel(x)
    axis.set_ylabel(y)
    axis.grid(True, alpha=0.3)
    axis.legend(loc="best", fontsize="small")
    return figure


def sweep_pareto(frame, summary, *, ax=None):
    """RMS control against RMS error for every scenario that ran to the end, coloured by the
    worst frozen phase reserve, with the Pareto front of the three (spec section 17).

    Parameters
    ----------
    frame : pandas.DataFrame
        A sweep's results.
    summary : SweepSummary
        Its summary (:func:`raclab.sweep.summarize`), whose ``pareto`` table is drawn.
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new Figure).

    Returns
    -------
    matplotlib.figure.Figure
        Point sets with gids ``scenarios`` and ``pareto``.
    """
    pareto = summary.pareto
    pm = next((c for c in pareto.columns if "phase_reserve" in c), None)
    figure, (axis,) = _axes(ax, 1, (6.4, 4.4))
    ok = frame[frame["status"] == RunStatus.OK]
    kwargs = {}
    if pm is not None:
        shown = np.clip(ok[pm].to_numpy(dtype=float), 0.0, 180.0)  # inf: |L| never reaches 1
        kwargs = dict(c=shown, cmap="viridis")
    points = axis.scatter(ok["rms_error"], ok["rms_control"], s=8, gid="scenarios",
                          rasterized=len(ok) > _VECTOR_POINTS, **kwargs)
    if pm is not None:
        figure.colorbar(points, ax=axis, label=f"{pm} (clipped to 180)")
    front = pareto.sort_values("rms_error")
    axis.scatter(front["rms_error"], front["rms_control"], s=30, facecolors="none",
                 edgecolors="black", gid="pareto", label=f"Pareto front ({len(front)})")
    axis.set_xlabel("rms_error")
    axis.set_ylabel("rms_control")
    axis.grid(True, alpha=0.3)
    axis.legend(loc="best", fontsize="small")
    return figure


@plot.register(SweepSummary)
def _plot_sweep_summary(summary, kind: str = "pareto", *, x: str | None = None,
                        y: str | None = None, metric: str | None = None, ax=None):
    """Draw the sweep (its rows read from its directory) and return the Figure.

    ``kind``: ``"pareto"`` (:func:`sweep_pareto`), ``"scatter"`` (``metric`` against the
    swept ``x``), ``"heatmap"`` (the worst ``metric`` over ``x`` and ``y``) or ``"diverged"``
    (the diverged region over ``x`` and ``y``). ``x`` and ``y`` default to the first two
    swept parameters, ``metric`` to ``rms_error``.
    """
    frame, _ = read_results(summary.directory)
    x = x or summary.parameters[0]
    y = y or (summary.parameters[1] if len(summary.parameters) > 1 else "rms_error")
    metric = metric or "rms_error"
    if kind == "pareto":
        return sweep_pareto(frame, summary, ax=ax)
    if kind == "scatter":
        return sweep_scatter(frame, x, metric, ax=ax)
    if kind == "heatmap":
        return sweep_heatmap(frame, x, y, metric, ax=ax)
    if kind == "diverged":
        return diverged_region(frame, x, y, ax=ax)
    raise invalid_value("kind", "'pareto', 'scatter', 'heatmap' or 'diverged'", kind)
