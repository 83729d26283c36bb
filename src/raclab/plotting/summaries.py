"""Figures of summaries: the actuator-poles benchmark case by case
(``ActuatorPolesTable.plot()``) and each criterion of a verdict against its bound
(``Verdict.plot()``)."""

from __future__ import annotations

import math
import numbers
import re

import numpy as np

from .._format import format_value
from ..benchmarks.actuator_poles import ActuatorPolesTable
from ..workflow import Verdict
from ._common import _REQUIREMENT_COLOR, _axes, _plain_log_axis, _require
from ._dispatch import plot

_SUMMARY_COLUMNS = (
    ("rms_error", "RMS tracking error"), ("rms_control", "RMS control"),
    ("max_k", "peak feedback gain k"), ("phase_margin_deg_at_max_k", "PM at peak k (deg)"),
    ("gain_margin_db_at_max_k", "GM at peak k (dB)"),
    ("small_gain_index_at_max_k", "ρ at peak k"),
)


@plot.register(ActuatorPolesTable)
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
            panel.text(x[k], shown[k], format_value(value), ha="center", va="bottom", fontsize="x-small")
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


@plot.register(Verdict)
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
        panel.text(s, yk, f" {format_value(r)} ", va="center", ha="left" if s >= 1.0 else "right",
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
