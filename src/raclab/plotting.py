"""matplotlib figures of raclab's results: what the numbers look like, never new numbers.

This module owns the drawing. Every function takes result objects (and, where a figure
needs it, the loop or transfer function they came from), an optional ``ax`` — one Axes, or
a sequence of Axes for a figure of several panels — and returns the matplotlib Figure.
Without ``ax`` a new :class:`matplotlib.figure.Figure` is made directly (no pyplot, no
window, no global state), so the functions work under any backend, Agg included.

The figures and what each is for:

=============================  ===============================================================
:func:`time_response`          x, x_m, e and u against t, saturated intervals shaded
:func:`parameter_trajectories` θ̂(t) with the projection bounds and the ideal values
:func:`frozen_margins`         PM, GM, delay margin, Ms and ρ of the frozen loop along a run
:func:`margin_family`          the same figures over a batch of frozen loops (any parameter)
:func:`bode`                   |L| and ∠L at one θ̄, crossovers and margins annotated
:func:`nyquist`                L(jω) with −1, the disk-margin disk and the Ms circle
:func:`small_gain`             |T0·Wm| against ω with the line 1 (spec section 6), one θ̄ or a
                               family over Ω
:func:`residual_set`           the section-7 residual set against the run's (‖e‖, ‖θ̃‖)
:func:`benchmark_summary`      the actuator-poles table, case by case
:func:`verdict_overview`       each numeric criterion of a verdict relative to its bound
:func:`sweep_scatter`          a sweep's metric against a swept parameter, diverged marked
:func:`sweep_heatmap`          the worst metric over each cell of two swept parameters
:func:`diverged_region`        where in two swept parameters runs diverge or freeze unstable
:func:`sweep_pareto`           RMS control against RMS error, worst frozen PM, Pareto front
=============================  ===============================================================

Frequency grids here are for drawing only: the numbers written on the figures (margins,
crossovers, Ms, α, ρ) are the exact ones of :func:`raclab.margins.loop_margins` and
:func:`raclab.frozen.small_gain_indices`, and the grids include the exact crossover and
peak frequencies so that the curves pass through the annotated points.

The analysis modules never import this one; matplotlib is imported inside the functions.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Mapping

import numpy as np

from ._validate import integer, real_number
from .errors import invalid_type, invalid_value
from .requirements import FROZEN as FROZEN_REQUIREMENTS

__all__ = [
    "time_response", "parameter_trajectories", "frozen_margins", "margin_family", "bode",
    "nyquist", "small_gain", "residual_set", "benchmark_summary", "verdict_overview",
    "saturation_intervals", "disk_exclusion_circle", "REQUIREMENT_PANELS",
    "sweep_scatter", "sweep_heatmap", "sweep_cells", "diverged_region", "sweep_pareto",
]

#: Requirement names (:mod:`raclab.requirements`, as in the scenario's ``[requirements]``)
#: drawn on the margin panels: name -> (the reserve figure of its panel, "min" or "max").
REQUIREMENT_PANELS = {key: (r.figure, r.sense) for key, r in FROZEN_REQUIREMENTS.items()}

# the panels show reserves, the figures requirements are held to
_MARGIN_PANELS = (
    ("phase_reserve_deg", "phase reserve (deg)"),
    ("gain_reserve_db", "gain reserve (dB)"),
    ("delay_margin_s", "delay margin (s)"),
    ("peak_sensitivity", "Ms"),
    ("small_gain_index", "ρ = sup|T0·Wm|"),
)
_UNSTABLE_COLOR = "tab:red"
_REQUIREMENT_COLOR = "0.35"


# -- shared helpers ---------------------------------------------------------------------------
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


def _fmt(value) -> str:
    """Six significant digits; infinity and N/A spelt out (as the tables print them)."""
    value = float(value)
    if math.isnan(value):
        return "N/A"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    return f"{value:.6g}"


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


def _unstable_intervals(t, stable) -> list[tuple[float, float]]:
    """Sample-and-hold intervals of the instants whose frozen loop is unstable."""
    unstable = ~np.asarray(stable, dtype=bool)
    return saturation_intervals(t, unstable.astype(float), 1.0)


# -- time response ----------------------------------------------------------------------------
def time_response(result, index: int = 0, *, loop=None, u_max: float | None = None, ax=None):
    """x and x_m, the tracking error e and the control u of one simulated scenario.

    Parameters
    ----------
    result : SimResult
    index : int
        Which scenario of the batch.
    loop : AdaptiveLoop, optional
        The loop simulated; its actuator limit ``u_max`` is used when ``u_max`` is not given,
        and with output feedback the recorded |y − y_m| is drawn as the error (without a
        loop, e = x − x_m is drawn when x and x_m have the same size).
    u_max : float, optional
        The control limit: the intervals where |u| sits at it are shaded on every panel
        (see :func:`saturation_intervals`). No shading when neither is given.
    ax : sequence of 3 Axes, optional
        Panels for (x and x_m, e, u).

    Returns
    -------
    matplotlib.figure.Figure
        Lines carry gids ``x[i]``, ``x_m[i]``, ``e[i]`` (or ``e_norm``) and ``u``; the shaded
        spans ``saturation``.
    """
    from .simulate import SimResult

    _require("result", result, SimResult, "a SimResult from raclab.simulate")
    i = _index("index", index, len(result))
    if u_max is None and loop is not None:
        u_max = float(loop.actuator.u_max)
    figure, (ax_x, ax_e, ax_u) = _axes(ax, 3, (8.0, 7.0))
    t = result.t
    x, x_m = result.x[i], result.x_m[i]
    for j in range(x.shape[1]):
        suffix = f"[{j + 1}]" if x.shape[1] > 1 else ""
        ax_x.plot(t, x[:, j], lw=1.4, label=f"x{suffix}", gid=f"x[{j}]")
    for j in range(x_m.shape[1]):
        suffix = f"[{j + 1}]" if x_m.shape[1] > 1 else ""
        ax_x.plot(t, x_m[:, j], lw=1.2, ls="--", label=f"x_m{suffix}", gid=f"x_m[{j}]")
    output_feedback = loop is not None and loop.controller.kind != "state"
    if x.shape[1] == x_m.shape[1] and not output_feedback:  # state feedback: e = x − x_m
        e = x - x_m
        for j in range(e.shape[1]):
            suffix = f"[{j + 1}]" if e.shape[1] > 1 else ""
            ax_e.plot(t, e[:, j], lw=1.2, label=f"e{suffix} = x − x_m", gid=f"e[{j}]")
    else:  # output feedback: the recorded |e| = |y − y_m| (y as measured)
        ax_e.plot(t, result.error_norm[i], lw=1.2, label="|e| = |y − y_m|", gid="e_norm")
    ax_e.axhline(0.0, color="0.6", lw=0.6)
    ax_u.plot(t, result.control[i], lw=1.0, color="tab:purple", label="u", gid="u")
    if u_max is not None and math.isfinite(u_max):
        for level in (u_max, -u_max):
            ax_u.axhline(level, color=_REQUIREMENT_COLOR, ls=":", lw=1.0, gid="u_limit")
        intervals = saturation_intervals(t, result.control[i], u_max)
        for k, panel in enumerate((ax_x, ax_e, ax_u)):
            _shade(panel, intervals, "tab:orange", "saturation",
                   f"|u| = {_fmt(u_max)} (saturated)" if k == 2 else None)
    status = str(result.status[i])
    if status != "ok":
        at = float(result.diverged_at_s[i])
        for panel in (ax_x, ax_e, ax_u):
            panel.axvline(at, color=_UNSTABLE_COLOR, lw=1.2, gid="diverged")
    ax_x.set_ylabel("state")
    ax_e.set_ylabel("tracking error")
    ax_u.set_ylabel("control u")
    ax_u.set_xlabel("t (s)")
    title = f"time response ({status}"
    title += f", diverged at {_fmt(result.diverged_at_s[i])} s)" if status != "ok" else ")"
    ax_x.set_title(title)
    for panel in (ax_x, ax_e, ax_u):
        panel.legend(loc="best", fontsize="small")
        panel.grid(True, alpha=0.3)
    return figure


# -- parameters -------------------------------------------------------------------------------
def _projection_bounds(loop, q: int):
    from .laws import BoxProjection

    box = loop.law.modification(BoxProjection)
    if box is None:
        return None
    return box.bounds(q)


def _vector(name: str, value, q: int) -> np.ndarray:
    try:
        entries = np.ravel(np.asarray(value, dtype=object))
        array = np.array([np.nan if v is None else v for v in entries], dtype=float)
    except (TypeError, ValueError):
        raise invalid_type(name, f"{q} numbers (None or NaN where unknown)", value) from None
    if array.shape != (q,):
        raise invalid_value(name, f"{q} numbers (one per parameter)", value)
    return array


def parameter_trajectories(result, index: int = 0, *, loop=None, bounds=None, ideal=None,
                           ax=None):
    """θ̂(t) of one scenario, with projection bounds and ideal values as reference lines.

    Parameters
    ----------
    result : SimResult
    index : int
    loop : AdaptiveLoop, optional
        Its box projection gives the bounds when ``bounds`` is not given.
    bounds : (array_like, array_like), optional
        (lower, upper), one entry per parameter; infinite entries are not drawn.
    ideal : array_like, optional
        The ideal values θ* (e.g. the benchmark's k* = a_m − a, k_r* = b_m), one per
        parameter, None or NaN where unknown; drawn dashed in the parameter's colour.
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Lines carry gids ``theta[name]``, ``ideal[name]``, ``lower[name]`` and ``upper[name]``.
    """
    from .simulate import SimResult

    _require("result", result, SimResult, "a SimResult from raclab.simulate")
    i = _index("index", index, len(result))
    q = result.theta_hat.shape[2]
    names = list(result.parameter_names) or [f"θ{j + 1}" for j in range(q)]
    if bounds is None and loop is not None:
        bounds = _projection_bounds(loop, q)
    if bounds is not None:
        if not (isinstance(bounds, (tuple, list)) and len(bounds) == 2):
            raise invalid_value("bounds", "a (lower, upper) pair", bounds)
        lower, upper = _vector("bounds[0]", bounds[0], q), _vector("bounds[1]", bounds[1], q)
    ideal = None if ideal is None else _vector("ideal", ideal, q)
    figure, (panel,) = _axes(ax, 1, (8.0, 4.0))
    for j, name in enumerate(names):
        line, = panel.plot(result.t, result.theta_hat[i, :, j], lw=1.5, label=f"{name}(t)",
                           gid=f"theta[{name}]")
        color = line.get_color()
        if ideal is not None and np.isfinite(ideal[j]):
            panel.axhline(ideal[j], color=color, ls="--", lw=1.1, gid=f"ideal[{name}]",
                          label=f"{name}* = {_fmt(ideal[j])}")
        if bounds is not None:
            for which, value in (("lower", lower[j]), ("upper", upper[j])):
                if np.isfinite(value):
                    panel.axhline(value, color=color, ls=":", lw=1.0, alpha=0.8,
                                  gid=f"{which}[{name}]")
    if bounds is not None:
        text = ", ".join(f"{n} ∈ [{_fmt(lo)}, {_fmt(hi)}]"
                         for n, lo, hi in zip(names, lower, upper))
        panel.set_title(f"parameter estimates; projection (dotted): {text}", fontsize="medium")
    else:
        panel.set_title("parameter estimates", fontsize="medium")
    panel.set_xlabel("t (s)")
    panel.set_ylabel("θ̂")
    panel.grid(True, alpha=0.3)
    panel.legend(loc="best", fontsize="small", ncol=2)
    return figure


# -- margins along a run or over a family -----------------------------------------------------
def _requirements(value) -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise invalid_type("requirements", "a mapping such as {'pm_min_deg': 45.0}", value)
    out = {}
    for key, bound in value.items():
        if key in REQUIREMENT_PANELS:
            out[key] = real_number(f"requirements.{key}", bound)
    return out


def _margin_panels(axes, x, values: dict, stable, reqs: dict, *, markers: bool) -> None:
    """Draw the five figures against x on ``axes``, with requirement lines and instability."""
    style = dict(marker="o", ms=3, lw=1.0) if markers else dict(lw=1.3)
    for panel, (name, label) in zip(axes, _MARGIN_PANELS):
        y = np.asarray(values[name], dtype=float)
        panel.plot(x, y, gid=name, **style)
        if np.any(np.isinf(y)):
            panel.text(0.01, 0.95, "∞ where not drawn", transform=panel.transAxes, va="top",
                       fontsize="small", color="0.4",
                       bbox=dict(boxstyle="round", fc="white", ec="none", alpha=0.8))
        for key, (figure_name, sense) in REQUIREMENT_PANELS.items():
            if figure_name == name and key in reqs:
                word = "≥" if sense == "min" else "≤"
                panel.axhline(reqs[key], color=_REQUIREMENT_COLOR, ls="--", lw=1.0,
                              gid=f"requirement[{key}]", label=f"required {word} {_fmt(reqs[key])}")
                panel.legend(loc="best", fontsize="small")
        panel.set_ylabel(label)
        panel.grid(True, alpha=0.3)
    stable = np.asarray(stable, dtype=bool)
    if not np.all(stable):
        first = x[int(np.argmax(~stable))]
        for k, panel in enumerate(axes):
            panel.axvline(first, color=_UNSTABLE_COLOR, lw=1.4, gid="first_unstable",
                          label=f"frozen loop unstable from {_fmt(first)}" if k == 0 else None)
        axes[0].legend(loc="best", fontsize="small")


def frozen_margins(trajectory, *, requirements=None, ax=None):
    """The frozen figures of a run against time: phase and gain reserves (min_i |PM_i| and
    the two-sided gain reserve, :mod:`raclab.requirements`), delay margin, Ms and ρ.

    Parameters
    ----------
    trajectory : FrozenTrajectory
    requirements : mapping, optional
        Requirement lines, by the names of the scenario's ``[requirements]``
        (:data:`REQUIREMENT_PANELS`: ``pm_min_deg``, ``gm_min_db``, ``delay_margin_min_s``,
        ``ms_max``, ``rho_max``); other keys are ignored.
    ax : sequence of 5 Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        The instants whose frozen loop is unstable are shaded (gid ``frozen_unstable``) and
        the first of them marked on every panel (gid ``first_unstable``). Margins of an
        unstable frozen loop are crossings, not a reserve.
    """
    from .frozen import FrozenTrajectory

    _require("trajectory", trajectory, FrozenTrajectory, "a FrozenTrajectory (frozen_trajectory)")
    reqs = _requirements(requirements)
    figure, axes = _axes(ax, 5, (8.0, 10.0))
    values = {name: getattr(trajectory, name) for name, _ in _MARGIN_PANELS}
    _margin_panels(axes, trajectory.t, values, trajectory.closed_loop_stable, reqs, markers=False)
    intervals = _unstable_intervals(trajectory.t, trajectory.closed_loop_stable)
    for panel in axes:
        _shade(panel, intervals, _UNSTABLE_COLOR, "frozen_unstable", None)
    summary = trajectory.summary()
    first = summary.first_frozen_unstable_at_s
    axes[0].set_title("frozen loop along the run: "
                      + ("stable at every instant" if math.isnan(first)
                         else f"first unstable at t = {_fmt(first)} s"), fontsize="medium")
    axes[-1].set_xlabel("t (s)")
    return figure


def margin_family(batch, x=None, *, xlabel: str = "loop", small_gain_index=None,
                  requirements=None, ax=None):
    """Phase and gain reserves, delay margin and Ms of a batch of frozen loops against a
    parameter.

    Parameters
    ----------
    batch : LoopMarginsBatch
    x : array_like, optional
        One abscissa per loop (e.g. the frozen gain k); the loop index by default.
    xlabel : str
    small_gain_index : array_like, optional
        ρ per loop (e.g. :func:`raclab.frozen.small_gain_indices`): adds a fifth panel.
    requirements : mapping, optional
        As in :func:`frozen_margins`.
    ax : sequence of 4 (5 with ρ) Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .margins import LoopMarginsBatch

    _require("batch", batch, LoopMarginsBatch, "a LoopMarginsBatch (loop_margins of a batch)")
    size = len(batch)
    x = np.arange(size, dtype=float) if x is None else np.asarray(x, dtype=float)
    if x.shape != (size,):
        raise invalid_value("x", f"one value per loop ({size})", f"shape {x.shape}")
    values = {name: getattr(batch, name) for name, _ in _MARGIN_PANELS[:4]}
    count = 4
    if small_gain_index is not None:
        rho = np.asarray(small_gain_index, dtype=float)
        if rho.shape != (size,):
            raise invalid_value("small_gain_index", f"one value per loop ({size})",
                                f"shape {rho.shape}")
        values["small_gain_index"] = rho
        count = 5
    figure, axes = _axes(ax, count, (8.0, 2.0 * count))
    order = np.argsort(x, kind="stable")
    _margin_panels(axes, x[order], {k: np.asarray(v)[order] for k, v in values.items()},
                   np.asarray(batch.closed_loop_stable)[order], _requirements(requirements),
                   markers=size <= 60)
    axes[0].set_title(f"frozen loops of a family ({size})", fontsize="medium")
    axes[-1].set_xlabel(xlabel)
    return figure


# -- one frozen loop: Bode and Nyquist --------------------------------------------------------
def _single_loop(loop):
    from .lti import TransferFunction

    _require("loop", loop, TransferFunction, "a raclab.TransferFunction (one frozen loop L)")
    if loop.is_batched:
        if loop.batch_size != 1:
            raise invalid_value("loop", "a single transfer function",
                                f"a batch of {loop.batch_size}")
        loop = loop[0]
    return loop


def _margins_of(loop, margins):
    from .margins import LoopMargins, loop_margins

    if margins is None:
        return loop_margins(loop)
    return _require("margins", margins, LoopMargins, "a LoopMargins of this loop")


def _frequency_grid(loop, margins, omega, points: int = 1200) -> np.ndarray:
    """A log grid over the loop's corners and crossovers, with the exact frequencies added."""
    special = [margins.phase_margin_frequency_rad_s, margins.gain_margin_frequency_rad_s,
               margins.gain_margin_lower_frequency_rad_s, margins.delay_margin_frequency_rad_s,
               margins.peak_sensitivity_frequency_rad_s, margins.disk_margin_frequency_rad_s,
               margins.peak_complementary_sensitivity_frequency_rad_s]
    special += list(margins.gain_crossovers_rad_s) + list(margins.phase_crossovers_rad_s)
    special = np.array([w for w in special if np.isfinite(w) and w > 0], dtype=float)
    if omega is not None:
        grid = np.asarray(omega, dtype=float)
        if grid.ndim != 1 or grid.size < 2 or np.any(grid <= 0) or not np.all(np.isfinite(grid)):
            raise invalid_value("omega", "at least two finite frequencies > 0 rad/s", omega)
    else:
        corners = np.abs(np.concatenate([np.roots(loop.num) if loop.num.size > 1 else [],
                                         np.roots(loop.den) if loop.den.size > 1 else []]))
        scales = np.concatenate([corners[corners > 0], special])
        if scales.size == 0:
            scales = np.array([1.0])
        low = math.floor(math.log10(scales.min())) - 1
        high = math.ceil(math.log10(scales.max())) + 1
        if loop.has_delay:  # past the last crossover a delay only winds the phase
            last = special.max() if special.size else 10.0 ** high
            high = min(high, math.ceil(math.log10(last)) + 1)
        grid = np.logspace(low, high, points)
        special = special[(special >= grid[0]) & (special <= grid[-1])]
    return np.unique(np.concatenate([grid, special]))


def _continuous_phase_deg(loop, omega) -> np.ndarray:
    """∠L(jω) continuous along the grid: the rational part unwrapped, minus ωτ."""
    from .lti import TransferFunction

    rational = TransferFunction(loop.num, loop.den)(1j * omega)
    phase = np.unwrap(np.angle(rational)) - omega * loop.delay
    return np.degrees(phase)


def bode(loop, *, margins=None, omega=None, title: str | None = None, ax=None):
    """Magnitude and phase of one frozen loop L(jω), crossovers and margins annotated.

    Parameters
    ----------
    loop : TransferFunction
        The frozen loop L(s; θ̄) (e.g. ``AdaptiveLoop.frozen_loop(theta)``).
    margins : LoopMargins, optional
        ``loop_margins(loop)`` when not given; its exact figures are written on the plot.
    omega : array_like, optional
        Drawing grid (rad/s); a grid over the loop's corners and crossovers by default. The
        exact crossover and margin frequencies are always added to it.
    title : str, optional
    ax : sequence of 2 Axes, optional
        (magnitude, phase).

    Returns
    -------
    matplotlib.figure.Figure
        Curves carry gids ``magnitude_db`` and ``phase_deg``; vertical lines
        ``gain_crossover`` and ``phase_crossover``; the annotations ``phase_margin`` and
        ``gain_margin``, whose texts read ``PM = <value>°`` and ``GM = <value> dB``.
    """
    loop = _single_loop(loop)
    m = _margins_of(loop, margins)
    w = _frequency_grid(loop, m, omega)
    figure, (ax_mag, ax_phase) = _axes(ax, 2, (8.0, 6.5))
    response = loop(1j * w)
    with np.errstate(divide="ignore"):
        magnitude_db = 20.0 * np.log10(np.abs(response))
    phase = _continuous_phase_deg(loop, w)
    ax_mag.semilogx(w, magnitude_db, lw=1.5, gid="magnitude_db", label="|L(jω)|")
    ax_phase.semilogx(w, phase, lw=1.5, gid="phase_deg", label="∠L(jω)")
    ax_mag.axhline(0.0, color="0.5", lw=0.8)
    # the levels −180° − k·360° the phase reaches (−180° always shown)
    k_low = math.ceil((-180.0 - phase.max()) / 360.0)
    k_high = math.floor((-180.0 - phase.min()) / 360.0)
    for k in range(min(k_low, 0), max(k_high, 0) + 1):
        ax_phase.axhline(-180.0 - 360.0 * k, color="0.5", lw=0.8, gid="phase_level")
    for k, wc in enumerate(m.gain_crossovers_rad_s):
        for panel in (ax_mag, ax_phase):
            panel.axvline(wc, color="tab:green", ls=":", lw=1.0, gid="gain_crossover",
                          label="gain crossover |L| = 1" if k == 0 and panel is ax_mag else None)
    for k, wp in enumerate(w_ for w_ in m.phase_crossovers_rad_s if w_ > 0):
        for panel in (ax_mag, ax_phase):
            label = "phase crossover ∠L = −180°" if k == 0 and panel is ax_mag else None
            panel.axvline(wp, color="tab:orange", ls=":", lw=1.0, gid="phase_crossover",
                          label=label)
    if np.isfinite(m.phase_margin_frequency_rad_s):
        wc = m.phase_margin_frequency_rad_s
        at = float(np.interp(math.log(wc), np.log(w), phase))
        reference = at - m.phase_margin_deg  # the −180° − k·360° level the margin is read from
        ax_phase.plot([wc, wc], [reference, at], color="tab:green", lw=2.0, gid="phase_margin_bar")
        ax_phase.annotate(f"PM = {_fmt(m.phase_margin_deg)}° at {_fmt(wc)} rad/s",
                          xy=(wc, at), xytext=(8, 8), textcoords="offset points",
                          fontsize="small", color="tab:green", gid="phase_margin")
    if np.isfinite(m.gain_margin_frequency_rad_s):
        wp = m.gain_margin_frequency_rad_s
        at = float(np.interp(math.log(wp), np.log(w), magnitude_db))
        ax_mag.plot([wp, wp], [at, 0.0], color="tab:orange", lw=2.0, gid="gain_margin_bar")
        ax_mag.annotate(f"GM = {_fmt(m.gain_margin_db)} dB at {_fmt(wp)} rad/s",
                        xy=(wp, at), xytext=(8, 4), textcoords="offset points",
                        fontsize="small", color="tab:orange", gid="gain_margin")
    ax_mag.text(0.01, 0.03, _margins_text(m), transform=ax_mag.transAxes, fontsize="small",
                va="bottom", family="monospace", gid="margins_summary",
                bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9))
    ax_mag.set_ylabel("|L| (dB)")
    ax_phase.set_ylabel("∠L (deg)")
    ax_phase.set_xlabel("ω (rad/s)")
    ax_mag.set_title(title or "frozen loop L(jω)", fontsize="medium")
    ax_mag.legend(loc="upper right", fontsize="small")
    for panel in (ax_mag, ax_phase):
        _plain_log_axis(panel.xaxis)
        panel.grid(True, alpha=0.3)
    return figure


def _margins_text(m) -> str:
    lines = [f"PM  {_fmt(m.phase_margin_deg)} deg (reserve {_fmt(m.phase_reserve_deg)})",
             f"GM  {_fmt(m.gain_margin_db)} dB (two-sided reserve {_fmt(m.gain_reserve_db)})",
             f"DM  {_fmt(m.delay_margin_s)} s", f"Ms  {_fmt(m.peak_sensitivity)}",
             f"disk margin α  {_fmt(m.disk_margin)}"]
    if not m.closed_loop_stable:
        lines.append(m.closed_loop_description)
    return "\n".join(lines)


def disk_exclusion_circle(alpha: float, skew: float = 0.0):
    """Centre and radius of the region L(jω) must avoid for the disk margin α (skew σ).

    The loop tolerates every gain f of the disk D(α, σ) (Seiler, Packard & Gahinet 2020)
    when 1 + L·f ≠ 0, i.e. when L avoids {−1/f : f ∈ D}: a disk on the real axis through
    −1/γ_min and −1/γ_max, with γ_min = (2 − α(1−σ))/(2 + α(1+σ)) and
    γ_max = (2 + α(1−σ))/(2 − α(1+σ)) (−1/γ_max = 0 when γ_max is infinite). For σ = 0 this
    is the Apollonius circle |L − 1|/|L + 1| = 2/α, which the Nyquist curve touches at
    the disk-margin frequency.

    Returns
    -------
    (complex, float) or None
        None when α = 0 or when the region is a half-plane (α(1−σ) >= 2).
    """
    alpha, skew = float(alpha), float(skew)
    if not alpha > 0 or alpha * (1.0 - skew) >= 2.0:
        return None
    first = -(2.0 + alpha * (1.0 + skew)) / (2.0 - alpha * (1.0 - skew))  # −1/γ_min
    second = -(2.0 - alpha * (1.0 + skew)) / (2.0 + alpha * (1.0 - skew))  # −1/γ_max
    return complex(0.5 * (first + second), 0.0), 0.5 * abs(first - second)


def nyquist(loop, *, margins=None, omega=None, title: str | None = None, ax=None):
    """The Nyquist curve of one frozen loop with −1, the disk-margin disk and the Ms circle.

    The Ms circle is the circle of radius 1/Ms about −1: the curve touches it at the peak
    of |S| (its distance to −1 is 1/|S|). The disk is the region the curve must avoid for
    the disk margin α (:func:`disk_exclusion_circle`); the curve touches it at the
    disk-margin frequency.

    Parameters
    ----------
    loop : TransferFunction
    margins : LoopMargins, optional
    omega : array_like, optional
        Drawing grid (rad/s); the exact peak frequencies are always added.
    title : str, optional
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids: ``nyquist`` (ω > 0), ``nyquist_mirror`` (ω < 0), ``critical_point``,
        ``ms_circle`` and ``disk_margin`` (Circle patches), ``margins_summary``.
    """
    from matplotlib.patches import Circle

    loop = _single_loop(loop)
    m = _margins_of(loop, margins)
    w = _frequency_grid(loop, m, omega, points=4000)
    figure, (panel,) = _axes(ax, 1, (6.5, 6.0))
    response = loop(1j * w)
    panel.plot(response.real, response.imag, lw=1.5, gid="nyquist", label="L(jω), ω > 0")
    panel.plot(response.real, -response.imag, lw=1.0, ls="--", color="0.5", gid="nyquist_mirror",
               label="ω < 0")
    panel.plot([-1.0], [0.0], marker="+", ms=12, mew=2, color=_UNSTABLE_COLOR, ls="none",
               gid="critical_point", label="−1")
    extent = [complex(-1.0, 0.0), 0j]
    stable = bool(m.closed_loop_stable)
    if stable and np.isfinite(m.peak_sensitivity) and m.peak_sensitivity > 0:
        radius = 1.0 / m.peak_sensitivity
        panel.add_patch(Circle((-1.0, 0.0), radius, fill=False, ec="tab:orange", lw=1.3,
                               gid="ms_circle", label=f"radius 1/Ms = {_fmt(radius)}"))
        extent += [complex(-1.0 - radius, -radius), complex(-1.0 + radius, radius)]
    circle = disk_exclusion_circle(m.disk_margin, m.disk_margin_skew) if stable else None
    if circle is not None:
        center, radius = circle
        panel.add_patch(Circle((center.real, center.imag), radius, fc="tab:red", alpha=0.15,
                               ec="tab:red", lw=1.0, gid="disk_margin",
                               label=f"disk margin α = {_fmt(m.disk_margin)}"))
        # not in the view's extent: a large α makes a disk far wider than the region of
        # interest; the point where the curve touches it is on the curve, hence in view
    # the view: −1, the Ms circle and the curve where it matters (|L| up to 3)
    near = response[np.abs(response) <= 3.0]
    points = np.concatenate([np.array(extent), near, near.conj()])
    pad = 0.15 * max(np.ptp(points.real), np.ptp(points.imag), 1.0)
    panel.set_xlim(points.real.min() - pad, points.real.max() + pad)
    panel.set_ylim(points.imag.min() - pad, points.imag.max() + pad)
    panel.set_aspect("equal", adjustable="box")
    panel.axhline(0.0, color="0.7", lw=0.6)
    panel.axvline(0.0, color="0.7", lw=0.6)
    panel.text(0.02, 0.02, _margins_text(m), transform=panel.transAxes, fontsize="small",
               va="bottom", family="monospace", gid="margins_summary",
               bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9))
    panel.set_xlabel("Re L")
    panel.set_ylabel("Im L")
    panel.set_title(title or "Nyquist curve of the frozen loop", fontsize="medium")
    panel.legend(loc="upper right", fontsize="small")
    panel.grid(True, alpha=0.3)
    return figure


# -- small gain (spec section 6) --------------------------------------------------------------
def _weight_magnitude(loop, w) -> np.ndarray:
    """|Wm(jω)| as raclab.frozen.small_gain_indices bounds Δm (see its module docstring)."""
    from .uncertainty import neglected_delay

    g = loop.unmodeled()(1j * w)
    magnitude = np.abs(g - 1.0)
    if loop.unmodeled_delay_s > 0.0:
        cover = neglected_delay(loop.unmodeled_delay_s).weight(1j * w)
        magnitude = magnitude + np.abs(g * cover)
    return magnitude


def small_gain(loop, theta, *, highlight=None, omega=None, title: str | None = None, ax=None):
    """|T0(jω; θ̄)|·|Wm(jω)| against ω with the line 1: the small-gain test of spec section 6.

    Parameters
    ----------
    loop : AdaptiveLoop
        Gives the nominal loop L0(θ̄) (T0 = L0/(1+L0)) and the unmodeled dynamics (Wm).
    theta : array_like
        One θ̄ (q values) — then |T0|, |Wm| and the product are drawn — or a family of rows
        θ̄ (shape (m, q), e.g. a grid over Ω), drawn as one thin curve each.
    highlight : array_like, optional
        A θ̄ drawn thick and annotated (e.g. the worst point of
        :func:`raclab.design.frozen_family`); by default the row of ``theta`` with the
        largest ρ.
    omega : array_like, optional
        Drawing grid (rad/s).
    title : str, optional
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids: ``T0Wm`` (one per row), ``T0Wm_highlight``, ``T0``, ``Wm``, ``unit_line``; the
        annotation ``rho`` reads ``ρ = <value>``, the exact
        :func:`raclab.frozen.small_gain_indices` of the highlighted θ̄.
    """
    from .frozen import small_gain_indices
    from .loops import AdaptiveLoop
    from .lti import complementary_sensitivity

    _require("loop", loop, AdaptiveLoop, "a raclab.loops.AdaptiveLoop")
    q = loop.parameter_count
    try:
        rows = np.asarray(theta, dtype=float)
    except (TypeError, ValueError):
        raise invalid_type("theta", f"{q} numbers or rows of {q}", theta) from None
    single = rows.ndim == 1
    rows = np.atleast_2d(rows)
    if rows.ndim != 2 or rows.shape[1] != q or rows.shape[0] == 0 or not np.all(np.isfinite(rows)):
        raise invalid_value("theta", f"{q} finite numbers or rows of {q} "
                            f"({', '.join(loop.parameter_names)})", f"shape {rows.shape}")
    rho = small_gain_indices(loop, rows)
    if highlight is None:
        best = rows[int(np.argmax(np.where(np.isnan(rho), -np.inf, rho)))]
    else:
        best = np.asarray(highlight, dtype=float).ravel()
        if best.shape != (q,) or not np.all(np.isfinite(best)):
            raise invalid_value("highlight", f"{q} finite numbers", highlight)
    best_rho = float(small_gain_indices(loop, best[None, :])[0])
    t0 = complementary_sensitivity(loop.frozen_loop(np.vstack([rows, best]), true=False))
    if omega is None:
        den = np.atleast_2d(t0.den)
        corners = np.concatenate([np.abs(np.roots(d)) for d in den[:: max(1, len(den) // 8)]]
                                 + [np.abs(loop.unmodeled().poles())])
        corners = corners[(corners > 0) & np.isfinite(corners)]
        if loop.unmodeled_delay_s > 0:
            corners = np.append(corners, 1.0 / loop.unmodeled_delay_s)
        if corners.size == 0:
            corners = np.array([1.0])
        w = np.logspace(math.floor(math.log10(corners.min())) - 2,
                        math.ceil(math.log10(corners.max())) + 2, 2000)
    else:
        w = np.asarray(omega, dtype=float)
        if w.ndim != 1 or w.size < 2 or np.any(w <= 0) or not np.all(np.isfinite(w)):
            raise invalid_value("omega", "at least two finite frequencies > 0 rad/s", omega)
    t0_mag = np.abs(np.atleast_2d(t0(1j * w)))
    weight = _weight_magnitude(loop, w)
    product = t0_mag * weight
    figure, (panel,) = _axes(ax, 1, (8.0, 4.8))
    names = loop.parameter_names
    if single:
        panel.loglog(w, t0_mag[0], lw=1.0, color="tab:blue", alpha=0.7, gid="T0", label="|T0(jω)|")
        panel.loglog(w, weight, lw=1.0, color="tab:gray", ls="--", gid="Wm", label="|Wm(jω)|")
    else:
        for k in range(rows.shape[0]):
            panel.loglog(w, product[k], lw=0.7, color="tab:blue", alpha=0.35, gid="T0Wm",
                         label=f"|T0·Wm|, {rows.shape[0]} θ̄ over Ω" if k == 0 else None)
        panel.loglog(w, weight, lw=1.0, color="tab:gray", ls="--", gid="Wm", label="|Wm(jω)|")
    panel.loglog(w, product[-1], lw=2.0, color="tab:red", gid="T0Wm_highlight",
                 label="|T0·Wm| at " + ", ".join(f"{n} = {_fmt(v)}" for n, v in zip(names, best)))
    panel.axhline(1.0, color="black", lw=1.0, gid="unit_line", label="1 (small-gain limit)")
    peak = int(np.argmax(product[-1]))
    verdict = "< 1: certified" if best_rho < 1.0 else "≥ 1: no certificate"
    panel.annotate(f"ρ = {_fmt(best_rho)} ({verdict})", xy=(w[peak], product[-1, peak]),
                   xytext=(10, 10), textcoords="offset points", fontsize="small",
                   color="tab:red", gid="rho", arrowprops=dict(arrowstyle="->", color="tab:red"))
    panel.set_xlabel("ω (rad/s)")
    panel.set_ylabel("magnitude")
    floor = max(float(np.nanmin(product[:, product.shape[1] // 10:])), 1e-6 * max(best_rho, 1e-12))
    panel.set_ylim(max(floor, 1e-4), max(2.0, 2.0 * float(np.nanmax(product)),
                                         2.0 * float(np.nanmax(t0_mag))))
    panel.set_title(title or "small-gain test |T0(jω)|·|Wm(jω)| < 1 (spec section 6)",
                    fontsize="medium")
    panel.legend(loc="lower left", fontsize="small")
    _plain_log_axis(panel.xaxis)
    _plain_log_axis(panel.yaxis)
    panel.grid(True, alpha=0.3)
    return figure


# -- residual set (spec section 7) -------------------------------------------------------------
def residual_set(bound, result, index: int = 0, *, theta_star, ax=None):
    """The residual set c_e‖e‖² + c_θ‖θ̃‖² <= c_0 against the run's (‖e(t)‖, ‖θ̂(t) − θ*‖).

    Outside the set V decreases (spec section 7). With Γ in the bound, the ultimate bounds
    limsup ‖e‖ and limsup ‖θ̃‖ are drawn as dashed lines.

    Parameters
    ----------
    bound : UltimateBound
        From :func:`raclab.lyapunov.ultimate_bound` (or ``Verdict.ultimate_bound``).
    result : SimResult
    index : int
    theta_star : array_like
        The ideal parameters θ* (θ̃ = θ̂ − θ*).
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids: ``residual_set`` (the filled set; its boundary line ``residual_boundary``),
        ``trajectory``, ``start``, ``end``, ``ultimate_bound_e``, ``ultimate_bound_theta``.
    """
    from .lyapunov import UltimateBound
    from .simulate import SimResult

    _require("bound", bound, UltimateBound, "an UltimateBound (raclab.lyapunov.ultimate_bound)")
    _require("result", result, SimResult, "a SimResult from raclab.simulate")
    i = _index("index", index, len(result))
    q = result.theta_hat.shape[2]
    theta_star = _vector("theta_star", theta_star, q)
    if not np.all(np.isfinite(theta_star)):
        raise invalid_value("theta_star", f"{q} finite numbers", theta_star)
    e = result.error_norm[i]
    theta_error = np.linalg.norm(result.theta_hat[i] - theta_star, axis=1)
    recorded = np.isfinite(e) & np.isfinite(theta_error)
    e, theta_error = e[recorded], theta_error[recorded]
    figure, (panel,) = _axes(ax, 1, (6.5, 5.5))
    e_radius, theta_radius = bound.error_radius, bound.parameter_error_radius
    s = np.linspace(0.0, e_radius, 400)
    boundary = np.sqrt(np.maximum(bound.c_0 - bound.c_e * s ** 2, 0.0) / bound.c_theta)
    panel.fill_between(s, 0.0, boundary, color="tab:green", alpha=0.2, gid="residual_set",
                       label="residual set c_e‖e‖² + c_θ‖θ̃‖² ≤ c_0")
    panel.plot(s, boundary, color="tab:green", lw=1.2, gid="residual_boundary")
    panel.plot(e, theta_error, lw=1.0, color="tab:blue", gid="trajectory",
               label="run (‖e(t)‖, ‖θ̂(t) − θ*‖)")
    if e.size:
        panel.plot(e[:1], theta_error[:1], "o", color="tab:blue", gid="start", label="t = 0")
        panel.plot(e[-1:], theta_error[-1:], "s", color="tab:blue", gid="end",
                   label=f"t = {_fmt(result.t[recorded][-1])} s")
    if bound.Gamma is not None:
        panel.axvline(bound.asymptotic_error_bound, color="0.3", ls="--", lw=1.0,
                      gid="ultimate_bound_e",
                      label=f"limsup ‖e‖ ≤ {_fmt(bound.asymptotic_error_bound)}")
        panel.axhline(bound.asymptotic_parameter_error_bound, color="0.3", ls=":", lw=1.0,
                      gid="ultimate_bound_theta",
                      label=f"limsup ‖θ̃‖ ≤ {_fmt(bound.asymptotic_parameter_error_bound)}")
    panel.set_xlabel("‖e‖")
    panel.set_ylabel("‖θ̃‖ = ‖θ̂ − θ*‖")
    right = [e_radius] + ([float(e.max())] if e.size else [])
    top = [theta_radius] + ([float(theta_error.max())] if e.size else [])
    if bound.Gamma is not None:
        right.append(bound.asymptotic_error_bound)
        top.append(bound.asymptotic_parameter_error_bound)
    panel.set_xlim(0.0, 1.08 * max(right))
    panel.set_ylim(0.0, 1.25 * max(top))  # room for the legend above the set
    panel.set_title(f"residual set (spec section 7): ‖e‖ ≤ {_fmt(e_radius)}, "
                    f"‖θ̃‖ ≤ {_fmt(theta_radius)} in it", fontsize="medium")
    panel.legend(loc="upper right", fontsize="small", ncol=2)
    panel.grid(True, alpha=0.3)
    return figure


# -- tables and verdicts ----------------------------------------------------------------------
_SUMMARY_COLUMNS = (
    ("rms_error", "RMS tracking error"), ("rms_control", "RMS control"),
    ("max_k", "peak feedback gain k"), ("phase_margin_deg_at_max_k", "PM at peak k (deg)"),
    ("gain_margin_db_at_max_k", "GM at peak k (dB)"),
    ("small_gain_index_at_max_k", "ρ at peak k"),
)


def benchmark_summary(table, *, ax=None):
    """The actuator-poles benchmark, case by case: tracking, effort, gain and frozen reserve.

    Parameters
    ----------
    table : ActuatorPolesTable
    ax : sequence of 6 Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        One bar per case in each panel (gid = the column name).
    """
    from .benchmarks.actuator_poles import ActuatorPolesTable

    _require("table", table, ActuatorPolesTable, "an ActuatorPolesTable (actuator_poles.run)")
    figure, axes = _axes(ax, 6, (10.0, 5.5), sharex=False, rows=2)
    names = [str(c) for c in table.case]
    x = np.arange(len(names))
    colors = [f"C{k % 10}" for k in range(len(names))]
    for panel, (column, label) in zip(axes, _SUMMARY_COLUMNS):
        values = np.asarray(getattr(table, column), dtype=float)
        shown = np.where(np.isfinite(values), values, 0.0)
        panel.bar(x, shown, color=colors, gid=column)
        for k, value in enumerate(values):
            panel.text(x[k], shown[k], _fmt(value), ha="center", va="bottom", fontsize="x-small")
        if column == "max_k":
            panel.axhline(float(np.max(table.k_upper)), color=_REQUIREMENT_COLOR, ls=":",
                          gid="k_upper", label="projection limit")
            panel.legend(loc="best", fontsize="x-small")
        if column == "small_gain_index_at_max_k":
            panel.axhline(1.0, color="black", lw=1.0, gid="unit_line")
        panel.set_title(label, fontsize="small")
        panel.set_xticks(x)
        panel.set_xticklabels(names, rotation=20 if len(names) > 2 else 0, fontsize="x-small")
        panel.grid(True, axis="y", alpha=0.3)
    return figure


_BOUND = re.compile(r"^\s*(>=|<=|<)\s*([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)")


def _reserve(criterion):
    """value/bound for a '>= b' row, bound/value for '<= b' or '< b'; None if not numeric."""
    value = criterion.value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    match = _BOUND.match(criterion.requirement or "")
    if match is None:
        return None
    bound, value = float(match.group(2)), float(value)
    if match.group(1) == ">=":
        return value / bound if bound > 0 else None
    if bound <= 0 or not math.isfinite(value):
        return None
    return math.inf if value <= 0 else bound / value


def verdict_overview(verdict, *, ax=None):
    """Each numeric criterion of a verdict as its reserve: how far it is from its bound.

    The reserve is value/bound for a lower bound (``>= b``) and bound/value for an upper one
    (``<= b``, ``< b``): above 1 the criterion is met. Drawn on a log axis clipped to
    [0.1, 10]; green bars pass, red fail. Rows without a numeric bound (informational ones,
    the status, the boundedness) are listed in the title by their count.

    Parameters
    ----------
    verdict : Verdict
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Bars carry gid ``reserve``, in the order of the numeric criteria.
    """
    from .workflow import Verdict

    _require("verdict", verdict, Verdict, "a Verdict (raclab.workflow.check)")
    rows = [(c, _reserve(c)) for c in verdict.criteria]
    numeric = [(c, r) for c, r in rows if r is not None]
    figure, (panel,) = _axes(ax, 1, (8.0, 0.45 * max(len(numeric), 2) + 1.6))
    y = np.arange(len(numeric))[::-1]
    shown = np.clip([r for _, r in numeric], 0.1, 10.0) if numeric else np.zeros(0)
    colors = [{"pass": "tab:green", "warn": "tab:orange", "fail": "tab:red"}[c.status]
              for c, _ in numeric]
    panel.barh(y, shown - 1.0 if numeric else [], left=1.0, color=colors, gid="reserve")
    for yk, (c, r), s in zip(y, numeric, shown):
        panel.text(s, yk, f" {_fmt(r)} ", va="center", ha="left" if s >= 1.0 else "right",
                   fontsize="x-small")
    panel.set_xscale("log")
    panel.set_xlim(0.1, 10.0)
    panel.axvline(1.0, color="black", lw=1.0, gid="unit_line")
    panel.set_yticks(y)
    panel.set_yticklabels([c.name for c, _ in numeric], fontsize="x-small")
    panel.set_xlabel("reserve: value/bound (lower bounds) or bound/value (upper bounds); "
                     "≥ 1 meets it")
    others = len(rows) - len(numeric)
    panel.set_title(f"{verdict.scenario}: {'PASS' if verdict.passed else 'FAIL'} "
                    f"({verdict.counts()}; {others} without a numeric bound not drawn)",
                    fontsize="small")
    _plain_log_axis(panel.xaxis)
    panel.grid(True, axis="x", alpha=0.3)
    return figure


# -- sweeps -----------------------------------------------------------------------------------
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
    """
    _sweep_columns(frame, x, y, metric)
    if worst not in ("max", "min"):
        raise invalid_value("worst", "'max' or 'min'", worst)
    ok = frame[frame["status"] == "ok"]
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
    """
    _sweep_columns(frame, parameter, metric, *(() if color is None else (color,)))
    figure, (axis,) = _axes(ax, 1, (6.4, 4.0))
    ok = frame["status"] == "ok"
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
    :func:`sweep_cells`); cells where a scenario diverged are hatched."""
    x_edges, y_edges, cells = sweep_cells(frame, x, y, metric, worst=worst, bins=bins)
    figure, (axis,) = _axes(ax, 1, (6.4, 4.4))
    mesh = axis.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(cells), cmap="viridis",
                           gid="cells")
    figure.colorbar(mesh, ax=axis, label=f"{metric} ({worst} per cell)")
    diverged = frame[frame["status"] != "ok"]
    if len(diverged):
        axis.scatter(diverged[x], diverged[y], marker="x", s=18, color=_UNSTABLE_COLOR,
                     gid="diverged", label="diverged")
        axis.legend(loc="best", fontsize="small")
    axis.set_xlabel(x)
    axis.set_ylabel(y)
    return figure


def diverged_region(frame, x: str, y: str, *, ax=None):
    """The (x, y) parameter plane: scenarios that ran to the end, that diverged, and those
    whose frozen loop lost stability (along the run or where it was frozen)."""
    _sweep_columns(frame, x, y)
    figure, (axis,) = _axes(ax, 1, (6.4, 4.4))
    ok = (frame["status"] == "ok").to_numpy()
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
    worst frozen phase reserve, with the Pareto front of the three (spec section 17)."""
    pareto = summary.pareto
    pm = next((c for c in pareto.columns if "phase_reserve" in c), None)
    figure, (axis,) = _axes(ax, 1, (6.4, 4.4))
    ok = frame[frame["status"] == "ok"]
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
