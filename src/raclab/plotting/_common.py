"""What every figure module of :mod:`raclab.plotting` shares: new or given Axes, argument
checks, the number format of the labels, colours and shaded intervals."""

from __future__ import annotations

import math
import numbers

import numpy as np

from .._validate import integer
from ..errors import invalid_type, invalid_value

_UNSTABLE_COLOR = "tab:red"
_REQUIREMENT_COLOR = "0.35"


def _axes(ax, count: int, figsize, *, sharex: bool = True, rows: int | None = None):
    """(figure, list of ``count`` Axes): new ones on a new Figure, or the caller's, checked."""
    if ax is None:
        from matplotlib.figure import Figure

        figure = Figure(figsize=figsize, layout="constrained")
        rows = count if rows is None else rows
        grid = figure.subplots(rows, math.ceil(count / rows), sharex=sharex, squeeze=False)
        axes = list(grid.ravel())
        for extra in axes[count:]:  # a grid larger than needed: hide the spare cells
            extra.set_visible(False)
        return figure, axes[:count]
    from matplotlib.axes import Axes

    axes = [ax] if isinstance(ax, Axes) else list(np.ravel(np.asarray(ax, dtype=object)))
    expected = "an Axes" if count == 1 else f"a sequence of {count} Axes"
    if len(axes) != count or not all(isinstance(a, Axes) for a in axes):
        raise invalid_value("ax", expected, ax)
    return _root_figure(axes[0]), axes


def _plain_log_axis(axis) -> None:
    """Decades labelled in plain digits (0.01, 1, 100) and no minor grid on a log axis.

    The default labels are mathtext (10^k), whose parsing and the minor grid were most of
    the time a frequency plot took to render.
    """
    from matplotlib.ticker import FuncFormatter, NullFormatter

    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(NullFormatter())


def _root_figure(ax):
    figure = ax.figure
    root = getattr(figure, "figure", None)  # a SubFigure's .figure is the root Figure
    return root if root is not None else figure


def _index(name: str, value, size: int) -> int:
    expected = f"a scenario index in [0, {size})"
    if integer(name, value, 0, expected) >= size:
        raise invalid_value(name, expected, value)
    return int(value)


def _require(name: str, value, kind, expected: str):
    if not isinstance(value, kind):
        raise invalid_type(name, expected, value)
    return value


def _checked_frequencies(omega) -> np.ndarray:
    """A caller's drawing grid: at least two finite frequencies > 0 rad/s."""
    grid = np.asarray(omega, dtype=float)
    if grid.ndim != 1 or grid.size < 2 or np.any(grid <= 0) or not np.isfinite(grid).all():
        raise invalid_value("omega", "at least two finite frequencies > 0 rad/s", omega)
    return grid


def _nyquist_view(panel, points) -> None:
    """An equal-aspect Nyquist view around ``points`` (complex), with the real and
    imaginary axes drawn."""
    pad = 0.15 * max(np.ptp(points.real), np.ptp(points.imag), 1.0)
    panel.set_xlim(points.real.min() - pad, points.real.max() + pad)
    panel.set_ylim(points.imag.min() - pad, points.imag.max() + pad)
    panel.set_aspect("equal", adjustable="box")
    panel.axhline(0.0, color="0.7", lw=0.6)
    panel.axvline(0.0, color="0.7", lw=0.6)


def saturation_intervals(t, u, u_max: float) -> list[tuple[float, float]]:
    """Time intervals during which |u| sits at the limit ``u_max``, one per saturated run.

    Each sample of the decimated trace stands for the time until the next sample (the
    trace is sampled and held), so a run of saturated samples i..j gives [t_i, t_{j+1})
    (the last one ends one sample period after the last sample). A sample is saturated when
    |u| >= u_max (to 1e-12 relative: the simulation clips u to ±u_max exactly).

    Parameters
    ----------
    t, u : array_like (T,)
        Sample times (increasing) and the applied control.
    u_max : float
        The control limit; ``inf`` gives no interval.

    Returns
    -------
    list of (float, float)

    Raises
    ------
    InvalidValueError
        ``u`` without one value per time, or ``u_max`` <= 0.
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if t.ndim != 1 or u.shape != t.shape:
        raise invalid_value("u", f"one value per sample time ({t.shape[0] if t.ndim else 0})",
                            f"shape {u.shape}")
    if not (isinstance(u_max, numbers.Real) and u_max > 0):
        raise invalid_value("u_max", "a control limit > 0", u_max)
    if not math.isfinite(u_max) or t.size == 0:
        return []
    saturated = np.abs(u) >= u_max * (1.0 - 1e-12)  # NaN (after a divergence) is not
    step = float(t[1] - t[0]) if t.size > 1 else 0.0
    ends = np.append(t[1:], t[-1] + step)
    edges = np.diff(np.concatenate([[0], saturated.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[i]), float(ends[j])) for i, j in zip(starts, stops)]


def _shade(ax, intervals, color, gid: str, label: str | None) -> None:
    for k, (start, end) in enumerate(intervals):
        ax.axvspan(start, end, color=color, alpha=0.18, lw=0, gid=gid,
                   label=label if k == 0 else None)


