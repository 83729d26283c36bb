"""The workflow's result: one :class:`Criterion` per checked figure, gathered in a
:class:`Verdict` that reads as a text table, JSON-ready values or HTML.

The rows are made by the flowchart's steps (:mod:`raclab.workflow.flowchart`); this module
only holds and shows them.
"""

from __future__ import annotations

import html
import textwrap
from dataclasses import dataclass, field

import numpy as np

from .._format import jsonable
from .._format import format_value
from .._plottable import Plottable
from .._values import ValueEquality
from ..lyapunov import UltimateBound

__all__ = ["Criterion", "Verdict"]


@dataclass(frozen=True, eq=False)
class Criterion(ValueEquality):
    """One row of the verdict.

    Attributes
    ----------
    name : str
        What is checked; units in the name where the value has one.
    value : float, int, str or None
        The figure found (a text for informational rows; None when it was not evaluated).
    requirement : str
        What the value is held to ("informational" when nothing).
    passed : bool
        The row does not fail (a requirement met, or an informational row).
    hint : str or None
        For a failing row, the redesign the spec's flowchart prescribes, with numbers.
    detail : str
        Where or when the value occurs, or how it was obtained.
    step : str
        The flowchart step (spec section 10) the row belongs to.
    warning : bool
        An informational row whose own condition does not hold (a rate above the
        slow-variation bound, no common Lyapunov function, bands too close): not a failure,
        as nothing was required, but not a pass either (status ``"warn"``).
    """

    name: str
    value: float | int | str | None
    requirement: str
    passed: bool
    hint: str | None = None
    detail: str = ""
    step: str = ""
    warning: bool = False

    @property
    def status(self) -> str:
        """``"pass"``, ``"warn"`` or ``"fail"``."""
        return "fail" if not self.passed else ("warn" if self.warning else "pass")

    def to_dict(self) -> dict:
        value = self.value
        if isinstance(value, (np.floating, np.integer)):
            value = value.item()
        return {"name": self.name, "value": value, "requirement": self.requirement,
                "passed": bool(self.passed), "status": self.status, "hint": self.hint,
                "detail": self.detail, "step": self.step}


@dataclass(frozen=True, eq=False)
class Verdict(Plottable, ValueEquality):
    """The workflow's verdict on one scenario: its criteria, in the flowchart's order.

    Attributes
    ----------
    scenario : str
        The scenario's name (or the ``name`` given to :func:`~raclab.workflow.check`);
        ``source`` where it came from.
    criteria : tuple of Criterion
    requirements : dict
        The requirements applied (defaults merged with the scenario's and the caller's).
    ultimate_bound : UltimateBound or None
        The section-7 constants, when they could be computed.
    family : FamilyCertificate or None
        The frozen family over Ω, when there is a bounded Ω.
    simulation : dict or None
        ``SimResult.summary()`` of the run.
    trajectory : FrozenSummary or MimoFrozenSummary or None
        The worst frozen figures along the run.
    """

    scenario: str
    source: str
    criteria: tuple
    requirements: dict
    ultimate_bound: UltimateBound | None = field(default=None, repr=False)
    family: object = field(default=None, repr=False)
    simulation: dict | None = field(default=None, repr=False)
    trajectory: object = field(default=None, repr=False)

    @property
    def passed(self) -> bool:
        """Every criterion passes."""
        return all(c.passed for c in self.criteria)

    @property
    def failed(self) -> tuple:
        """The failing criteria."""
        return tuple(c for c in self.criteria if not c.passed)

    @property
    def warnings(self) -> tuple:
        """The informational criteria whose condition does not hold."""
        return tuple(c for c in self.criteria if c.status == "warn")

    def counts(self) -> str:
        """``"17 pass, 2 warn, 1 fail"`` (of the criteria)."""
        statuses = [c.status for c in self.criteria]
        return ", ".join(f"{statuses.count(s)} {s}" for s in ("pass", "warn", "fail"))

    def __getitem__(self, name: str) -> Criterion:
        for criterion in self.criteria:
            if criterion.name == name:
                return criterion
        raise KeyError(name)

    def names(self) -> tuple:
        return tuple(c.name for c in self.criteria)

    def to_dict(self) -> dict:
        """Plain values (strict JSON after ``raclab._format.jsonable``)."""
        return jsonable({
            "scenario": self.scenario, "source": self.source, "passed": self.passed,
            "requirements": dict(self.requirements),
            "criteria": [c.to_dict() for c in self.criteria],
            "ultimate_bound": (None if self.ultimate_bound is None
                               else self.ultimate_bound.to_dict()),
            "family": None if self.family is None else self.family.to_dict(),
            "simulation": self.simulation,
            "trajectory": None if self.trajectory is None else self.trajectory.to_dict(),
        })

    def to_text(self, width: int = 100) -> str:
        """A readable table: result, criterion, value (and where), requirement; hints below."""
        widths = (6, 40, 28, 24)
        lines = [f"Robust-adaptive workflow check (spec section 10): {self.scenario}",
                 _row(("result", "criterion", "value", "requirement"), widths)]
        step = None
        for c in self.criteria:
            if c.step != step:
                step = c.step
                lines.append(f"-- {step}")
            value = _show(c.value) + (f" ({c.detail})" if c.detail else "")
            lines.append(_row((c.status.upper(), c.name, value, c.requirement), widths))
            if c.hint:
                lines.extend(textwrap.wrap(f"hint: {c.hint}", width, initial_indent=" " * 8,
                                           subsequent_indent=" " * 14))
        lines.append(f"verdict: {'PASS' if self.passed else 'FAIL'} ({self.counts()})")
        lines.append("Frozen figures are diagnostics, not a proof: the boundedness row carries the "
                     "time-varying loop (spec sections 5 and 10).")
        return "\n".join(lines)

    def to_html(self) -> str:
        """The PASS/FAIL banner and the criteria by flowchart step, with hints, as HTML (the
        reports' verdict section and the notebook display)."""
        word = "PASS" if self.passed else "FAIL"
        out = [f'<div id="verdict"><p class="verdict-banner verdict-{word.lower()}">'
               f"verdict: {word} ({self.counts()})</p>",
               '<table class="raclab-table" id="verdict-criteria">',
               "<caption>Criteria of the spec's analysis workflow (section 10), in its order"
               "</caption>",
               "<thead><tr><th>result</th><th>criterion</th><th>value</th><th>where / how</th>"
               "<th>requirement</th></tr></thead><tbody>"]
        step = None
        for c in self.criteria:
            if c.step != step:
                step = c.step
                out.append(f'<tr class="step"><td colspan="5">{html.escape(step)}</td></tr>')
            result = c.status.upper()
            value = "not evaluated" if c.value is None else format_value(c.value)
            out.append(f'<tr><td class="{result.lower()}">{result}</td>'
                       f"<td>{html.escape(c.name)}</td>"
                       f"<td>{html.escape(value)}</td><td>{html.escape(c.detail)}</td>"
                       f"<td>{html.escape(c.requirement)}</td></tr>")
            if c.hint:
                out.append(f'<tr class="hint"><td></td><td colspan="4">hint: {html.escape(c.hint)}'
                           "</td></tr>")
        out.append("</tbody></table>")
        out.append('<p class="note">Frozen figures are diagnostics, not a proof: the boundedness '
                   "row carries the time-varying loop (spec sections 5 and 10).</p></div>")
        return "\n".join(out)

    _repr_html_ = to_html


def _row(cells, widths) -> str:
    wrapped = [textwrap.wrap(str(cell), w) or [""] for cell, w in zip(cells, widths)]
    height = max(len(w) for w in wrapped)
    out = []
    for i in range(height):
        parts = [(w[i] if i < len(w) else "").ljust(width) for w, width in zip(wrapped, widths)]
        out.append("  ".join(parts).rstrip())
    return "\n".join(out)


def _show(value) -> str:
    """Four significant digits in the verdict's text; an unevaluated figure says so."""
    return format_value(value, digits=4, missing="not evaluated")

