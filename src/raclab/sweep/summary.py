"""What a sweep found: divergence, worst cases, certificates met, and the Pareto front.

Spec section 17: "Do not tune adaptation gain from tracking error alone". The Pareto front
is therefore taken over three objectives at once — RMS tracking error (lower is better),
RMS control (lower) and the worst frozen phase reserve (higher) — among the scenarios that
ran to the end; a scenario is on the front when no other is at least as good in all three
and better in one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._format import jsonable
from .._plottable import Plottable
from .._values import ValueEquality
from ..requirements import REGISTRY, larger_is_worse
from ..requirements import checked as checked_requirements
from ..status import RunStatus
from .store import MANIFEST, read_results

__all__ = ["SweepSummary", "SweepWorstCase", "summarize", "pareto_front",
           "most_demanding_column", "DEFAULT_REQUIREMENTS"]

#: The frequency-domain requirements of ``raclab check`` (:mod:`raclab.requirements`), used
#: when the sweep names none.
DEFAULT_REQUIREMENTS = {k: r.default for k, r in REGISTRY.items()
                        if r.frozen and r.default is not None}

# metric stem -> whether larger is worse; the stems take the frozen suffixes below
_SIMULATION = {"rms_error": True, "max_error": True, "rms_control": True,
               "max_abs_control": True, "saturated_fraction": True,
               "parameter_rate_rms": True, "parameter_rate_max": True, "max_k": True,
               "max_kr": True}
# the frozen stems (a multi-input sweep's simultaneous reserves among them) -> whether
# larger is worse (raclab.requirements.FIGURE_SENSE)
_FROZEN = {stem: larger_is_worse(stem) for stem in (
    "phase_reserve_deg", "gain_reserve_db", "delay_margin_s", "peak_sensitivity",
    "small_gain_index", "disk_margin", "singular_value_phase_margin_deg",
    "singular_value_gain_reserve_db")}
_SUFFIXES = ("_at_max_k", "_final")


@dataclass(frozen=True, eq=False)
class SweepWorstCase(ValueEquality):
    """The worst value of one result column over the scenarios of a sweep that ran to the
    end, and the scenario where it occurs (an entry of :attr:`SweepSummary.worst`).

    Attributes
    ----------
    metric : str
        The result column.
    value : float
        Its worst value.
    scenario_id : int
        The scenario it came from.
    parameters : dict
        That scenario's swept parameters.
    """

    metric: str
    value: float
    scenario_id: int
    parameters: dict

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class SweepSummary(Plottable, ValueEquality):
    """Summary of a sweep directory (see :func:`summarize`).

    Attributes
    ----------
    name : str
    scenario_count, stored : int
        Scenarios of the spec, and rows in the store (fewer while a sweep is unfinished).
    diverged : int
    diverged_ranges : dict
        Swept parameter -> (min, max) over the diverged scenarios: where divergence lives.
    worst : tuple of SweepWorstCase
    requirements : dict
        The certificate requirements applied, and which column each was read from.
    meeting_fraction : dict
        Requirement -> fraction of stored scenarios meeting it; ``"all"`` for all at once
        (a diverged scenario, or one whose frozen loop is unstable, meets none).
    pareto : pandas.DataFrame
        The Pareto-front rows: ``scenario_id``, the swept parameters and the objectives.
    parameters : tuple of str
    """

    name: str
    scenario_count: int
    stored: int
    diverged: int
    diverged_ranges: dict
    worst: tuple
    requirements: dict
    meeting_fraction: dict
    pareto: object
    parameters: tuple
    directory: str = ""

    @property
    def diverged_fraction(self) -> float:
        return self.diverged / self.stored if self.stored else math.nan

    def to_dict(self) -> dict:
        return {"name": self.name, "scenario_count": self.scenario_count, "stored": self.stored,
                "diverged": self.diverged, "diverged_fraction": self.diverged_fraction,
                "diverged_ranges": {k: list(v) for k, v in self.diverged_ranges.items()},
                "worst": [w.to_dict() for w in self.worst],
                "requirements": self.requirements, "meeting_fraction": self.meeting_fraction,
                "pareto": jsonable(self.pareto.to_dict("records")),
                "parameters": list(self.parameters), "directory": self.directory}

    def to_text(self, pareto_rows: int = 10) -> str:
        """A plain-text report: counts, worst cases, certificates, Pareto front (its first
        ``pareto_rows`` rows by RMS error)."""
        lines = [f"sweep {self.name}: {self.stored} of {self.scenario_count} scenarios stored"
                 + ("" if self.stored == self.scenario_count else " (unfinished: rerun to resume)"),
                 f"diverged: {self.diverged} ({_percent(self.diverged_fraction)})"]
        for name, (low, high) in self.diverged_ranges.items():
            lines.append(f"  diverged for {name} in [{low:.6g}, {high:.6g}]")
        lines.append("")
        lines.append("worst cases (scenarios that ran to the end):")
        width = max((len(w.metric) for w in self.worst), default=6)
        for w in self.worst:
            where = ", ".join(f"{k}={_short(v)}" for k, v in w.parameters.items())
            lines.append(f"  {w.metric:<{width}}  {w.value:>12.6g}  scenario {w.scenario_id}"
                         f" ({where})")
        if not self.worst:
            lines.append("  (none)")
        lines.append("")
        lines.append("certificate requirements met:")
        for key, spec in self.requirements.items():
            lines.append(f"  {key} = {spec['value']:g} ({spec['column']}): "
                         f"{_percent(self.meeting_fraction[key])}")
        lines.append(f"  all of them: {_percent(self.meeting_fraction['all'])}")
        lines.append("")
        shown = self.pareto.sort_values("rms_error").head(pareto_rows)
        lines.append(f"Pareto front of rms_error, rms_control and {self._pm_column()}: "
                     f"{len(self.pareto)} scenarios"
                     + (f", the {len(shown)} of lowest rms_error shown:"
                        if len(shown) < len(self.pareto) else ":"))
        lines.append(shown.to_string(index=False, float_format=lambda v: f"{v:.6g}")
                     if len(shown) else "  (none)")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        """Notebook display: counts, worst cases and certificates as HTML tables."""
        from .._html import table

        counts = {"stored": self.stored, "scenarios": self.scenario_count,
                  "diverged": self.diverged, "diverged fraction": self.diverged_fraction,
                  **{f"met: {k}": v for k, v in self.meeting_fraction.items()}}
        worst = [{"metric": w.metric, "value": w.value, "scenario_id": w.scenario_id,
                  **w.parameters} for w in self.worst]
        return (table(counts, caption=f"sweep {self.name}")
                + table(worst, caption="worst cases (ran to the end)")
                + table(self.pareto.sort_values("rms_error"), caption=f"Pareto front "
                        f"({len(self.pareto)} scenarios)", max_rows=20,
                        total_rows=len(self.pareto)))

    def _pm_column(self) -> str:
        columns = [c for c in self.pareto.columns if "phase_reserve" in c]
        return columns[0] if columns else "phase margin"


def summarize(directory) -> SweepSummary:
    """Summarize a sweep directory, complete or not (see :class:`SweepSummary`)."""
    frame, manifest = read_results(directory)
    spec = manifest["spec"]
    parameters = tuple(spec["axes"])
    stored = len(frame)
    if not stored:  # no chunk yet (a run interrupted before its first): no column either
        frame = frame.reindex(columns=["scenario_id", "status", *parameters, "rms_error",
                                       "rms_control"])
    ok = frame[frame["status"] == RunStatus.OK] if stored else frame
    diverged = frame[frame["status"] != RunStatus.OK] if stored else frame
    ranges = {name: (float(diverged[name].min()), float(diverged[name].max()))
              for name in parameters if len(diverged)}

    candidates = list(_SIMULATION.items()) + [
        (c, True) for c in frame.columns if c.startswith("max_abs_") and c not in _SIMULATION]
    for stem, worse_larger in _FROZEN.items():
        candidates += [(f"{stem}{s}", worse_larger) for s in _SUFFIXES]
        candidates.append((f"worst_{stem}", worse_larger))
    worst = []
    for column, worse_larger in candidates:
        if column not in ok.columns or not len(ok):
            continue
        values = ok[column].to_numpy(dtype=float)
        ranked = np.where(np.isnan(values), -np.inf if worse_larger else np.inf, values)
        i = int(np.argmax(ranked) if worse_larger else np.argmin(ranked))
        if not np.isnan(values[i]):  # inf is a worst case too: a peak without a reserve
            row = ok.iloc[i]
            worst.append(SweepWorstCase(column, float(values[i]), int(row["scenario_id"]),
                                   {name: row[name].item() for name in parameters}))

    # checked again: a manifest is a file, and the requirements one line each like any table's
    requirements = checked_requirements(spec.get("requirements") or DEFAULT_REQUIREMENTS,
                                        f"{Path(directory) / MANIFEST}: spec.requirements")
    applied, meeting = {}, {}
    every = np.array(frame["status"] == RunStatus.OK, dtype=bool) if stored else np.zeros(0, dtype=bool)
    stable = _frozen_stable(frame)
    every &= stable
    for key, value in requirements.items():
        requirement = REGISTRY[key]
        column = most_demanding_column(frame, requirement.figure)
        if column is None:
            continue
        values = frame[column].to_numpy(dtype=float)
        met = np.array([requirement.met(v, value) for v in values], dtype=bool)
        met = met & (frame["status"] == RunStatus.OK).to_numpy() & stable
        applied[key] = {"value": value, "column": column}
        meeting[key] = float(met.mean()) if stored else math.nan
        every &= met
    meeting["all"] = float(every.mean()) if stored else math.nan

    pm = most_demanding_column(frame, "phase_reserve_deg")
    objectives = ["rms_error", "rms_control"] + ([pm] if pm else [])
    front = ok.iloc[pareto_front(ok[objectives].to_numpy(dtype=float),
                                 maximize=[False, False, True][:len(objectives)])]
    front = front[["scenario_id", *parameters, *objectives]].reset_index(drop=True)
    return SweepSummary(name=spec.get("name", "sweep"), scenario_count=manifest["scenario_count"],
                        stored=stored, diverged=len(diverged), diverged_ranges=ranges,
                        worst=tuple(worst), requirements=applied, meeting_fraction=meeting,
                        pareto=front, parameters=parameters, directory=str(directory))


def pareto_front(values, maximize) -> np.ndarray:
    """Indices (ascending) of the non-dominated rows of ``values`` (rows: points).

    ``maximize`` says per column whether larger is better. A row with a NaN objective is
    never on the front. Points are visited in lexicographic order of the minimized
    objectives, so a point can only be dominated by one visited before it, and each is
    compared with the front found so far.

    Parameters
    ----------
    values : array_like
        The objectives, shape (points, objectives).
    maximize : sequence of bool
        Per objective, whether larger is better.

    Returns
    -------
    numpy.ndarray of int
        The front's row indices; of equal points only the first visited.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    costs = np.where(np.asarray(maximize, dtype=bool), -values, values)
    usable = np.flatnonzero(~np.isnan(costs).any(axis=1))
    order = usable[np.lexsort(costs[usable].T[::-1])]
    front: list[int] = []
    for i in order:
        if front:
            members = costs[front]
            dominated = np.all(members <= costs[i], axis=1) & np.any(members < costs[i], axis=1)
            duplicate = np.all(members == costs[i], axis=1)
            if dominated.any() or duplicate.any():
                continue
        front.append(int(i))
    return np.sort(np.array(front, dtype=np.int64))


def most_demanding_column(frame, stem: str):
    """The most demanding column of a figure: along the run, else at one instant (a run's
    metric, such as ``rms_error``, is its own column).

    Parameters
    ----------
    frame : pandas.DataFrame
        A sweep's results.
    stem : str
        The figure, e.g. ``phase_reserve_deg``.

    Returns
    -------
    str or None
        The first of ``worst_<stem>``, ``<stem>``, ``<stem>_at_max_k`` and
        ``<stem>_final`` the frame has; None if none.
    """
    for column in (f"worst_{stem}", stem, f"{stem}_at_max_k", f"{stem}_final"):
        if column in frame.columns:
            return column
    return None


def _frozen_stable(frame) -> np.ndarray:
    stable = np.ones(len(frame), dtype=bool)
    for column in ("frozen_stable_at_max_k", "frozen_stable_final"):
        if column in frame.columns:
            stable &= frame[column].to_numpy(dtype=bool)
    if "first_frozen_unstable_at_s" in frame.columns:
        stable &= np.isnan(frame["first_frozen_unstable_at_s"].to_numpy(dtype=float))
    return stable


def _percent(fraction: float) -> str:
    return "n/a" if math.isnan(fraction) else f"{100.0 * fraction:.2f} %"


def _short(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)
