"""Figures of frozen loops against time or a parameter: the phase and gain reserves, the delay
margin, Ms and ρ of a run's frozen loops (``FrozenTrajectory.plot()``) or of a batch of them
(``LoopMarginsBatch.plot()``), with the requirement lines."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .._validate import real_number
from .._format import format_value
from ..errors import invalid_type, invalid_value
from ..frozen import FrozenTrajectory
from ..frozen_mimo import MimoFrozenTrajectory
from ..margins import LoopMarginsBatch
from ..requirements import FROZEN as FROZEN_REQUIREMENTS
from ._common import (_REQUIREMENT_COLOR, _UNSTABLE_COLOR, _axes, _require, _shade,
                      saturation_intervals)
from ._dispatch import plot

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


def _unstable_intervals(t, stable) -> list[tuple[float, float]]:
    """Sample-and-hold intervals of the instants whose frozen loop is unstable."""
    unstable = ~np.asarray(stable, dtype=bool)
    return saturation_intervals(t, unstable.astype(float), 1.0)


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
                              gid=f"requirement[{key}]", label=f"required {word} {format_value(reqs[key])}")
                panel.legend(loc="best", fontsize="small")
        panel.set_ylabel(label)
        panel.grid(True, alpha=0.3)
    stable = np.asarray(stable, dtype=bool)
    if not np.all(stable):
        first = x[int(np.argmax(~stable))]
        for k, panel in enumerate(axes):
            panel.axvline(first, color=_UNSTABLE_COLOR, lw=1.4, gid="first_unstable",
                          label=f"frozen loop unstable from {format_value(first)}" if k == 0 else None)
        axes[0].legend(loc="best", fontsize="small")


@plot.register(FrozenTrajectory)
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
                         else f"first unstable at t = {format_value(first)} s"), fontsize="medium")
    axes[-1].set_xlabel("t (s)")
    return figure


@plot.register(MimoFrozenTrajectory)
def mimo_frozen_margins(trajectory, *, ax=None):
    """The MIMO frozen figures of a multi-input run against time, where the trajectory broke
    the loop (``trajectory.at``: the plant input or its output; ρ at the input): the
    multiloop disk margin α (guaranteed, with the size of the destabilising perturbation
    found), the simultaneous phase margins (disk and singular-value), each channel's
    loop-at-a-time phase reserve and delay margin, sup σ_max(S) and the small-gain index ρ.

    Parameters
    ----------
    trajectory : MimoFrozenTrajectory
        From :func:`raclab.frozen_mimo_trajectory`.
    ax : sequence of 6 Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Lines carry gids ``disk_margin``, ``disk_margin_upper_bound``,
        ``disk_phase_margin_deg``, ``singular_value_phase_margin_deg``,
        ``phase_reserve_deg[j]``, ``delay_margin_s[j]``, ``peak_sensitivity`` and
        ``small_gain_index`` (with the line ρ = 1, gid ``rho_one``); the
        instants whose frozen loop is unstable are shaded (``frozen_unstable``), where every
        reserve is 0.
    """
    _require("trajectory", trajectory, MimoFrozenTrajectory,
             "a MimoFrozenTrajectory (frozen_mimo_trajectory)")
    figure, axes = _axes(ax, 6, (8.0, 11.5))
    t = trajectory.t
    side = trajectory.at  # the channels: inputs, or the measured states at the output
    panels = (
        ("disk margin α", (("disk_margin", "α (guaranteed: μ upper bound)", "-"),
                                     ("disk_margin_upper_bound", "destabilising size found", ":"))),
        ("simultaneous PM (deg)", (("disk_phase_margin_deg", "disk (diagonal)", "-"),
                                   ("singular_value_phase_margin_deg", "singular value (full)", "--"))),
        ("phase reserve (deg)", (("phase_reserve_deg", f"{side} (loop at a time)", "-"),)),
        ("delay margin (s)", (("delay_margin_s", f"{side} (loop at a time)", "-"),)),
        ("sup σ_max(S)", (("peak_sensitivity", "", "-"),)),
        ("ρ = sup σ_max(T0·W)", (("small_gain_index", "", "-"),)),
    )
    for panel, (label, lines) in zip(axes, panels):
        for name, text, style in lines:
            values = trajectory.reserve(name) if name in ("disk_margin", "phase_reserve_deg",
                                                         "delay_margin_s") else getattr(trajectory, name)
            values = np.asarray(values, dtype=float).reshape(t.size, -1)
            for j in range(values.shape[1]):
                several = values.shape[1] > 1
                panel.plot(t, values[:, j], ls=style, lw=1.3, gid=f"{name}[{j}]" if several else name,
                           label=f"{text} {j + 1}".strip() if several else (text or None))
        panel.set_ylabel(label)
        panel.grid(True, alpha=0.3)
        if any(text for _, text, _ in lines):
            panel.legend(loc="best", fontsize="small")
    axes[5].axhline(1.0, color=_REQUIREMENT_COLOR, ls="--", lw=1.0, gid="rho_one")
    intervals = _unstable_intervals(t, trajectory.closed_loop_stable)
    for panel in axes:
        _shade(panel, intervals, _UNSTABLE_COLOR, "frozen_unstable", None)
    first = trajectory.summary().first_frozen_unstable_at_s
    axes[0].set_title(f"frozen MIMO loop along the run, at the plant {side}: " + (
        "stable at every instant" if math.isnan(first)
        else f"first unstable at t = {format_value(first)} s"), fontsize="medium")
    axes[-1].set_xlabel("t (s)")
    return figure


@plot.register(LoopMarginsBatch)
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

    Raises
    ------
    InvalidValueError
        ``x`` or ``small_gain_index`` without one value per loop.
    """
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
