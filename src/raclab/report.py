"""Self-contained HTML reports: a small builder, and the reports of the benchmark, a
simulation and a workflow check.

This module owns the report format. A report is one HTML file that needs nothing else: the
figures are inline SVG (or base64 PNG), the style sheet is inline, there is no script and
no network resource, so it opens offline, in any browser, with JavaScript off, and can be
mailed as it is.

The builder
-----------
::

    from raclab.report import Report

    report = Report("Sweep over γ", subtitle="actuator-poles benchmark")
    report.section("Parameters").table({"gamma": 8.0, "sigma": 0.15})
    report.section("Results", "One row per scenario.").table(rows_or_dataframe, "metrics")
    report.section("Margins").figure(fig, "Look for the phase margin falling below 45°.")
    report.write("report.html")            # the HTML file
    report.save_figures("figures/")        # every figure as PNG and SVG

* :meth:`Report.section` adds a section (heading, optional paragraph) and returns it;
  a :class:`Section`'s :meth:`~Section.text`, :meth:`~Section.table`,
  :meth:`~Section.figure` and :meth:`~Section.raw_html` each add one item and return the
  section, so calls chain.
* A table is a list of dicts (one per row; columns in order of first appearance), a
  mapping (a two-column ``name | value`` table) or a pandas DataFrame.
* A figure is a matplotlib Figure with a caption saying what to look for; it is rendered
  when the report is (:meth:`Report.to_html`, :meth:`Report.write`).

The reports
-----------
:func:`benchmark_report`, :func:`simulation_report`, :func:`check_report` and
:func:`sweep_report` return a
:class:`Report` (``to_html()`` gives the HTML string, ``write(path)`` the file,
``save_figures(directory)`` the figures; in a notebook the report displays itself).
:func:`write_report` writes a Report or an HTML string to a file.

Imports point down: this module uses the analysis modules and :mod:`raclab.plotting`;
none of them imports it (matplotlib is imported when a figure is drawn or rendered).
"""

from __future__ import annotations

import base64
import html
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._version import __version__
from ._html import format_value, table as html_table
from ._validate import integer
from .errors import invalid_type, invalid_value
from .requirements import REGISTRY

__all__ = ["Report", "Section", "benchmark_report", "simulation_report", "check_report",
           "sweep_report", "write_report", "verdict_html", "FIGURE_FORMATS"]

#: How figures are embedded: inline SVG (vector, the default) or base64 PNG.
FIGURE_FORMATS = ("svg", "png")

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, Helvetica, Arial, sans-serif;
       margin: 0 auto; max-width: 1100px; padding: 1.5em 2em 3em; color: #1d1d1f;
       line-height: 1.45; background: #ffffff; }
h1 { font-size: 1.7em; margin-bottom: 0.1em; }
h2 { font-size: 1.3em; border-bottom: 2px solid #d8dde6; padding-bottom: 0.2em; margin-top: 2em; }
.subtitle { color: #555; margin-top: 0; }
.generated { color: #777; font-size: 0.85em; }
nav ol { columns: 2; font-size: 0.92em; }
.table-wrap { overflow-x: auto; max-width: 100%; }
table.raclab-table { border-collapse: collapse; margin: 0.8em 0 1.4em; font-size: 0.88em; }
table.raclab-table caption { text-align: left; font-weight: 600; padding-bottom: 0.3em; }
table.raclab-table th, table.raclab-table td { border: 1px solid #d0d5dd; padding: 0.25em 0.6em;
       vertical-align: top; }
table.raclab-table th { background: #f1f4f8; text-align: left; }
table.raclab-table td.num { text-align: right; font-variant-numeric: tabular-nums; }
table.raclab-table tbody tr:nth-child(even) { background: #fafbfc; }
figure { margin: 1em 0 2em; }
figure svg, figure img { max-width: 100%; height: auto; display: block; }
figcaption { font-size: 0.9em; color: #333; margin-top: 0.4em; max-width: 60em; }
.verdict-banner { font-size: 1.2em; font-weight: 700; padding: 0.5em 0.8em; border-radius: 4px;
       display: inline-block; }
.verdict-pass { background: #e3f4e6; color: #1b5e20; border: 1px solid #81c784; }
.verdict-fail { background: #fde7e7; color: #8e1c1c; border: 1px solid #e57373; }
td.pass { color: #1b5e20; font-weight: 700; }
td.fail { color: #b71c1c; font-weight: 700; }
td.warn { color: #b26a00; font-weight: 700; }
tr.step td { background: #eef1f6; font-weight: 600; }
tr.hint td { color: #5a3d00; background: #fff8e6; }
.note { color: #555; font-size: 0.9em; }
"""


# -- the builder ------------------------------------------------------------------------------
def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "item"


def _text(name: str, value) -> str:
    if not isinstance(value, str):
        raise invalid_type(name, "a string", value)
    return value


@dataclass
class _FigureItem:
    id: str
    figure: object
    caption: str
    rendered: str | None = None
    svg: str | None = None  # the standalone SVG of the first rendering, reused when saved


class Section:
    """One section of a :class:`Report`: a heading and items (text, tables, figures, HTML).

    Made by :meth:`Report.section`; every method adds one item and returns the section.
    """

    def __init__(self, report: "Report", heading: str, section_id: str):
        self._report = report
        self.heading = heading
        self.id = section_id
        self.items: list = []

    def text(self, paragraph: str) -> "Section":
        """Add a paragraph of plain text (escaped)."""
        self.items.append(("text", _text("paragraph", paragraph)))
        return self

    def table(self, rows, caption: str = "", *, columns=None, max_rows: int | None = None,
              transpose: bool = False, id: str | None = None) -> "Section":
        """Add a table.

        Parameters
        ----------
        rows : list of dict, mapping or pandas DataFrame
            A list of dicts is one row per dict (columns in order of first appearance); a
            mapping is a ``name | value`` table; a DataFrame keeps its columns.
        caption : str
        columns : sequence of str, optional
            Show only these columns, in this order.
        max_rows : int, optional
            Show at most this many rows (then a line with the count left out).
        transpose : bool
            One row per column, headed by the first column's values (for a few wide rows).
        id : str, optional
            The table's element id (made unique within the report).
        """
        caption = _text("caption", caption)
        table_id = self._report._unique(id or f"table-{self.id}")
        self.items.append(("html", html_table(rows, caption=caption, columns=columns,
                                              max_rows=max_rows, transpose=transpose,
                                              table_id=table_id)))
        return self

    def figure(self, figure, caption: str, *, id: str | None = None) -> "Section":
        """Add a matplotlib Figure with a caption that says what to look for.

        The figure is rendered (SVG or PNG, see :class:`Report`) when the report is; its
        element id is ``id`` (made unique) or derived from the section.
        """
        from matplotlib.figure import Figure

        if not isinstance(figure, Figure):
            raise invalid_type("figure", "a matplotlib Figure (e.g. from raclab.plotting)", figure)
        caption = _text("caption", caption)
        figure_id = self._report._unique(_slug(id) if id else f"fig-{self.id}")
        item = _FigureItem(figure_id, figure, caption)
        self.items.append(("figure", item))
        self._report._figures.append(item)
        return self

    def raw_html(self, fragment: str) -> "Section":
        """Add trusted HTML as it is (it must keep the report self-contained)."""
        self.items.append(("html", _text("fragment", fragment)))
        return self


class Report:
    """A self-contained HTML report built from sections of text, tables and figures.

    Parameters
    ----------
    title : str
    subtitle : str, optional
    figure_format : str
        ``"svg"`` (inline vector graphics, default) or ``"png"`` (base64 images).
    dpi : int
        Resolution of PNG figures (embedded or saved).

    See the module docstring for an example.
    """

    def __init__(self, title: str, *, subtitle: str = "", figure_format: str = "svg",
                 dpi: int = 110):
        self.title = _text("title", title)
        self.subtitle = _text("subtitle", subtitle)
        if figure_format not in FIGURE_FORMATS:
            raise invalid_value("figure_format", " or ".join(repr(f) for f in FIGURE_FORMATS),
                                figure_format)
        if integer("dpi", dpi, 20, "an integer in [20, 600]") > 600:
            raise invalid_value("dpi", "an integer in [20, 600]", dpi)
        self.figure_format = figure_format
        self.dpi = dpi
        self.sections: list[Section] = []
        self._figures: list[_FigureItem] = []
        self._ids: set[str] = set()

    def _unique(self, wanted: str) -> str:
        base = _slug(wanted)
        candidate, n = base, 2
        while candidate in self._ids:
            candidate, n = f"{base}-{n}", n + 1
        self._ids.add(candidate)
        return candidate

    def section(self, heading: str, text: str = "", *, id: str | None = None) -> Section:
        """Add a section (with an optional first paragraph) and return it."""
        heading = _text("heading", heading)
        # sections are "sec-…" so that they never take an id a figure or table asks for
        section = Section(self, heading, self._unique(id or f"sec-{_slug(heading)}"))
        if text:
            section.text(text)
        self.sections.append(section)
        return section

    @property
    def figures(self) -> list[tuple[str, object, str]]:
        """(id, Figure, caption) of every figure, in order."""
        return [(item.id, item.figure, item.caption) for item in self._figures]

    # -- output ---------------------------------------------------------------------------
    def to_html(self) -> str:
        """The whole report as one HTML document (figures rendered once, then reused)."""
        out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
               '<meta name="viewport" content="width=device-width, initial-scale=1">',
               f"<title>{html.escape(self.title)}</title>", f"<style>{_STYLE}</style>",
               "</head>", "<body>", "<header>", f"<h1>{html.escape(self.title)}</h1>"]
        if self.subtitle:
            out.append(f'<p class="subtitle">{html.escape(self.subtitle)}</p>')
        out.append(f'<p class="generated">raclab {html.escape(__version__)}; a self-contained '
                   "report (no script, no external resource).</p>")
        out.append("</header>")
        if len(self.sections) > 1:
            out.append("<nav><ol>" + "".join(
                f'<li><a href="#{s.id}">{html.escape(s.heading)}</a></li>' for s in self.sections)
                + "</ol></nav>")
        for section in self.sections:
            out.append(f'<section id="{section.id}">')
            out.append(f"<h2>{html.escape(section.heading)}</h2>")
            for kind, item in section.items:
                if kind == "text":
                    out.append(f"<p>{html.escape(item)}</p>")
                elif kind == "html":
                    out.append(item)
                else:
                    out.append(self._figure_html(item))
            out.append("</section>")
        out += ["</body>", "</html>", ""]
        return "\n".join(out)

    def _repr_html_(self) -> str:
        return self.to_html()

    def _figure_html(self, item: _FigureItem) -> str:
        if item.rendered is None:
            if self.figure_format == "svg":
                if item.svg is None:
                    item.svg = _svg_text(item.figure, item.id)
                body = _inline_svg(item.svg, item.id)
            else:
                data = base64.b64encode(_png_bytes(item.figure, self.dpi)).decode("ascii")
                body = (f'<img alt="{html.escape(item.caption, quote=True)}" '
                        f'src="data:image/png;base64,{data}">')
            _freeze_layout(item.figure)
            item.rendered = (f'<figure id="{item.id}">\n{body}\n<figcaption>'
                             f"{html.escape(item.caption)}</figcaption>\n</figure>")
        return item.rendered

    def write(self, path) -> Path:
        """Write :meth:`to_html` to ``path`` (UTF-8); return the path."""
        return write_report(self, path)

    def save_figures(self, directory, *, formats=("png", "svg")) -> list[Path]:
        """Save every figure as ``<directory>/<id>.<format>`` (PNG and SVG by default).

        The directory is created when missing. Returns the files written, in order. As
        when the report is rendered, each figure keeps the layout of its first rendering.
        """
        formats = tuple(formats)
        if not formats or any(f not in FIGURE_FORMATS for f in formats):
            raise invalid_value("formats", "'png' and/or 'svg'", formats)
        target = Path(directory)
        try:
            target.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise invalid_value("directory", "a directory (or a path where one can be made)",
                                str(directory)) from None
        written = []
        for item in self._figures:
            for fmt in formats:
                path = target / f"{item.id}.{fmt}"
                if fmt == "svg":
                    if item.svg is None:
                        item.svg = _svg_text(item.figure, item.id)
                    path.write_text(item.svg, encoding="utf-8")
                else:
                    item.figure.savefig(path, format=fmt, dpi=self.dpi, metadata=_metadata(fmt))
                _freeze_layout(item.figure)
                written.append(path)
        return written


def write_report(report, path) -> Path:
    """Write a :class:`Report` (or an HTML string) to ``path`` as UTF-8; return the path."""
    if isinstance(report, Report):
        text = report.to_html()
    elif isinstance(report, str):
        text = report
    else:
        raise invalid_type("report", "a raclab Report or an HTML string", report)
    target = Path(path)
    if target.is_dir():
        raise invalid_value("path", "a file path (not a directory)", str(path))
    target.write_text(text, encoding="utf-8")
    return target


# -- figure rendering -------------------------------------------------------------------------
def _metadata(fmt: str) -> dict:
    # no creator line or date: the file names no web address and is reproducible
    if fmt == "svg":
        return {"Creator": None, "Date": None, "Format": None, "Type": None}
    return {"Software": None}


def _freeze_layout(figure) -> None:
    """Keep the axes where the layout engine put them at the first rendering.

    Constrained layout is recomputed at every draw and was most of a report's rendering
    time; the figure size does not change between the HTML and the saved files, so one
    layout serves them all.
    """
    if figure.get_layout_engine() is not None:
        figure.set_layout_engine("none")


def _png_bytes(figure, dpi: int) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, metadata=_metadata("png"))
    return buffer.getvalue()


_ID = re.compile(r'\bid="([^"]+)"')
_HREF = re.compile(r'((?:xlink:)?href)="#([^"]+)"')
_URL = re.compile(r"url\(#([^)]+)\)")


def _svg_text(figure, salt: str) -> str:
    """The figure as a standalone SVG file's text (ids seeded by ``salt``: reproducible)."""
    import matplotlib

    buffer = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": salt}):
        figure.savefig(buffer, format="svg", metadata=_metadata("svg"))
    return buffer.getvalue()


def _inline_svg(text: str, prefix: str) -> str:
    """A standalone SVG's text as an ``<svg>`` element fit for inlining in HTML.

    The XML prolog, the metadata and the namespace declarations go (the HTML parser puts
    inline ``<svg>`` in the SVG namespace by itself, and the declarations are the only web
    addresses matplotlib writes); every id and reference gets the figure's prefix, because
    several figures share one document and matplotlib's ids repeat between figures.
    """
    text = text[text.index("<svg"):]
    text = re.sub(r"<metadata>.*?</metadata>", "", text, flags=re.S)
    text = re.sub(r'\s+xmlns(?::\w+)?="[^"]*"', "", text)
    seen: dict[str, int] = {}

    def unique(match):
        # gids repeat (one per bar, per crossover line): ids of the document may not; the
        # repeated ones are never referenced, matplotlib's own defs are unique already
        name = match.group(1)
        seen[name] = seen.get(name, 0) + 1
        suffix = "" if seen[name] == 1 else f"-{seen[name]}"
        return f'id="{prefix}-{name}{suffix}"'

    text = _ID.sub(unique, text)
    text = _HREF.sub(lambda m: f'{m.group(1)}="#{prefix}-{m.group(2)}"', text)
    text = _URL.sub(lambda m: f"url(#{prefix}-{m.group(1)})", text)
    return text.strip()


# -- the verdict ------------------------------------------------------------------------------
def verdict_html(verdict) -> str:
    """A verdict as HTML: the PASS/FAIL banner and its criteria by flowchart step, with hints."""
    from .workflow import Verdict

    if not isinstance(verdict, Verdict):
        raise invalid_type("verdict", "a Verdict (raclab.workflow.check)", verdict)
    word = "PASS" if verdict.passed else "FAIL"
    out = [f'<div id="verdict"><p class="verdict-banner verdict-{word.lower()}">verdict: {word} '
           f"({verdict.counts()})</p>",
           '<table class="raclab-table" id="verdict-criteria">',
           "<caption>Criteria of the spec's analysis workflow (section 10), in its order</caption>",
           "<thead><tr><th>result</th><th>criterion</th><th>value</th><th>where / how</th>"
           "<th>requirement</th></tr></thead><tbody>"]
    step = None
    for c in verdict.criteria:
        if c.step != step:
            step = c.step
            out.append(f'<tr class="step"><td colspan="5">{html.escape(step)}</td></tr>')
        result = c.status.upper()
        value = "not evaluated" if c.value is None else format_value(c.value)
        out.append(f'<tr><td class="{result.lower()}">{result}</td><td>{html.escape(c.name)}</td>'
                   f"<td>{html.escape(value)}</td><td>{html.escape(c.detail)}</td>"
                   f"<td>{html.escape(c.requirement)}</td></tr>")
        if c.hint:
            out.append(f'<tr class="hint"><td></td><td colspan="4">hint: {html.escape(c.hint)}'
                       "</td></tr>")
    out.append("</tbody></table>")
    out.append('<p class="note">Frozen figures are diagnostics, not a proof: the boundedness row '
               "carries the time-varying loop (spec sections 5 and 10).</p></div>")
    return "\n".join(out)


# -- what the reports share -------------------------------------------------------------------
def _section7(loop):
    """(UltimateBound, θ*) of the loop's section-7 error model, or (None, None).

    The workflow owns the mapping of a loop onto the spec's error model (scalings of B, Γ
    and σ, which modifications keep the proof); it is reused here rather than restated.
    """
    from .errors import RaclabError
    from .workflow import error_model

    model = error_model(loop).model
    if model is None:
        return None, None
    try:
        return model.ultimate_bound(), np.asarray(model.theta_star, dtype=float)
    except RaclabError:
        return None, None


def _omega_grid(loop, points: int = 25):
    """Rows θ̄ over the projection box Ω on the parameters the frozen loop depends on (the
    others held at θ̂(0), clipped into Ω), at most ``points`` rows; None when Ω is unbounded
    there. Also the indices of those parameters."""
    from .workflow import projected_box

    box = projected_box(loop)
    relevant = list(loop.frozen_parameters)
    if box is None or not relevant:
        return None, relevant
    lower, upper = box.lower, box.upper
    if not all(math.isfinite(lower[j]) and math.isfinite(upper[j]) for j in relevant):
        return None, relevant
    base = np.clip(np.array(loop.theta0, dtype=float), lower, upper)
    per_axis = max(2, int(math.floor(points ** (1.0 / len(relevant)) + 1e-9)))
    axes = [np.linspace(lower[j], upper[j], per_axis) for j in relevant]
    mesh = np.meshgrid(*axes, indexing="ij")
    rows = np.tile(base, (mesh[0].size, 1))
    for j, column in zip(relevant, mesh):
        rows[:, j] = column.ravel()
    return rows, relevant


def _theta_text(names, theta) -> str:
    return ", ".join(f"{n} = {format_value(float(v))}" for n, v in zip(names, theta))


def _loop_rows(loop) -> list[dict]:
    """The loop's parts as (part, description) rows for the parameters table."""
    law = loop.law
    gamma = law.gamma.tolist() if np.ndim(law.gamma) else float(law.gamma)
    rows = [
        ("plant A, B, C", f"{loop.plant.A.tolist()}, {loop.plant.B.ravel().tolist()}, "
                          f"{loop.plant.C.ravel().tolist()}"),
        ("plant Λ, θ*", f"{loop.plant.input_effectiveness:g}, "
                        f"{np.asarray(loop.plant.theta_star).tolist()}"),
        ("reference model A_m, B_m", f"{loop.reference_model.A.tolist()}, "
                                     f"{loop.reference_model.B.ravel().tolist()}"),
        ("controller", f"{loop.controller.kind} feedback, θ = "
                       f"[{', '.join(loop.parameter_names)}], "
                       + ("continuous" if loop.sample_period_s is None else
                          f"sampled every T_s = {format_value(loop.sample_period_s)} s with a "
                          "zero-order hold (frozen as the delay T_s/2)")),
        ("θ̂(0)", format_value(list(loop.theta0))),
        ("adaptive law", f"γ = {format_value(gamma)}, error {law.error}"),
        ("modifications", "; ".join(repr(m) for m in law.modifications) or "none"),
        ("actuator", f"{'; '.join(repr(e) for e in loop.actuator.dynamics) or 'none'}; "
                     f"|u| <= {format_value(loop.actuator.u_max)}, rate limit "
                     f"{format_value(loop.actuator.rate_limit)}"),
        ("sensor", "; ".join(repr(e) for e in loop.sensor.dynamics) or "none"),
        ("reference r(t)", repr(loop.reference)),
        ("input disturbance", repr(loop.input_disturbance)),
        ("output disturbance", repr(loop.output_disturbance)),
        ("measurement noise", repr(loop.noise)),
    ]
    return [{"part": part, "value": value} for part, value in rows]


_CAPTIONS = {
    "time": ("Time response. x follows x_m when the loop tracks; e (x − x_m, or |y − y_m| with "
             "output feedback) shows the transient and the residual error; orange bands are the "
             "intervals where |u| sits at "
             "its limit (saturation breaks the matching argument of the adaptive law, spec section "
             "8). Look for long or recurring bands and for e growing instead of settling."),
    "parameters": ("Parameter estimates. θ̂(t) against the ideal values θ* (dashed) and the "
                   "projection bounds (dotted). Look for drift toward a bound (no leakage), a "
                   "bias away from θ* (leakage), and fast oscillation (a large adaptation gain)."),
    "frozen": ("Frozen margins along the run (spec section 4). At each instant θ̂(t) is frozen "
               "and the LTI loop analysed exactly. Dashed lines are the requirements; a red line "
               "and band mark frozen-unstable instants; infinite values (no crossover) are not "
               "drawn. Look for where PM, GM and the delay margin are smallest and ρ largest — "
               "diagnostics, not a proof (spec section 5)."),
    "bode": ("Bode plot of the frozen loop. Green dotted lines are the gain crossovers "
             "(|L| = 1), orange the phase crossovers (∠L = −180°); the bars and labels are the "
             "exact phase and gain margins of loop_margins. Look for the crossover moving toward "
             "the neglected dynamics, where the phase falls fast."),
    "nyquist": ("Nyquist curve of the frozen loop. The orange circle has radius 1/Ms about "
                "−1 (the curve touches it at the peak of |S|); the red disk is the region the "
                "curve must avoid for the disk margin α (it touches it at the disk-margin "
                "frequency). Look for how close the curve comes to −1."),
    "small_gain_one": ("Small-gain test at one θ̄ (spec section 6). |T0|·|Wm| must stay "
                       "below 1 at every frequency; ρ is its exact peak. Look for where |T0| is "
                       "still large while |Wm| (the unmodeled dynamics) has grown."),
    "small_gain_family": ("Small-gain test over the projected set Ω. One curve per frozen "
                          "θ̄ of a grid over Ω, the worst point thick. Every curve below the "
                          "line 1 is the frozen-set certificate sup ρ < 1 (spec section 8)."),
    "family": ("Frozen margins over Ω. The exact frozen figures of the grid over the "
               "projected set. Look for the corner of Ω where the margins are smallest: the "
               "projection bound that the requirements allow."),
    "residual": ("Residual set (spec section 7). Outside the green set V decreases; dashed "
                 "lines are the ultimate bounds of ‖e‖ and ‖θ̃‖. The run's (‖e(t)‖, ‖θ̂(t) − θ*‖) "
                 "should end inside or near them; the bound is for the reduced model, so the "
                 "unmodeled dynamics may push the real loop beyond it."),
    "summary": ("The benchmark case by case. Tracking error, effort, the peak feedback gain "
                "and the frozen reserve at that gain. Look for the case with the larger gain "
                "losing phase reserve and gaining ρ (spec section 16)."),
    "sweep_pareto": ("Every scenario that ran to the end, RMS control against RMS error, "
                     "coloured by its worst frozen phase reserve; circled: the Pareto front of "
                     "the three. Look for the knee: past it, tracking improves little while "
                     "effort grows and the margin shrinks."),
    "sweep_scatter": ("One point per scenario; red crosses diverged (their metric covers the "
                      "run up to divergence). Look for where the metric turns, and where the "
                      "crosses begin."),
    "sweep_heatmap": ("The worst value over the scenarios in each cell of the two swept "
                      "parameters (one cell per grid value, equal bins for a sampled axis); "
                      "red crosses diverged. Look for the corner where the reserve is least."),
    "sweep_diverged": ("Where the runs diverge (red), where they end but a frozen loop was "
                       "unstable (orange), and where both hold (green). Look for the boundary: "
                       "the uncertainty extreme the design must stay clear of."),
    "verdict": ("Criteria relative to their bounds. value/bound for a lower bound, bound/"
                "value for an upper one: a bar left of 1 (red) fails. Look for the criteria "
                "closest to 1: they bind first when the design changes."),
}


def _caption(key: str, extra: str = "") -> str:
    return f"{_CAPTIONS[key]} {extra}".strip()


def _run_figures(report: Report, heading: str, loop, result, index: int, trajectory, *,
                 requirements: dict, ideal, bound, theta_star, key: str) -> None:
    """The figures of one simulated run: time response, θ̂(t), frozen margins, residual set."""
    from . import plotting

    section = report.section(heading)
    section.figure(plotting.time_response(result, index, loop=loop), _caption("time"),
                   id=f"fig-{key}-time-response")
    section.figure(plotting.parameter_trajectories(result, index, loop=loop, ideal=ideal),
                   _caption("parameters"), id=f"fig-{key}-parameters")
    if trajectory is not None:
        section.table(trajectory.summary().to_dict(), "worst frozen figures along the run "
                      "(value, and the time it occurs)", id=f"table-{key}-frozen-summary")
        section.figure(plotting.frozen_margins(trajectory, requirements=requirements),
                       _caption("frozen"), id=f"fig-{key}-frozen-margins")
    if bound is not None and theta_star is not None:
        section.figure(plotting.residual_set(bound, result, index, theta_star=theta_star),
                       _caption("residual", f"c_e = {format_value(bound.c_e)}, c_θ = "
                                f"{format_value(bound.c_theta)}, c_0 = {format_value(bound.c_0)}."),
                       id=f"fig-{key}-residual-set")
    else:
        section.text("Residual set: not drawn — the section-7 ultimate bound needs σ-modification "
                     "with state feedback and a known θ* (see the boundedness criterion).")


def _frozen_loop_figures(section: Section, loop, theta, what: str, key: str) -> None:
    """Bode, Nyquist and the one-θ̄ small-gain figure of the frozen loop at ``theta``."""
    from . import plotting
    from .margins import loop_margins

    frozen = loop.frozen_loop(np.asarray(theta, dtype=float))
    margins = loop_margins(frozen)
    where = _theta_text(loop.parameter_names, theta)
    section.table({"θ̄": where, **{k: v for k, v in margins.to_dict().items()}},
                  f"exact frozen-loop figures (loop_margins) at {where}",
                  id=f"table-{key}-margins")
    section.figure(plotting.bode(frozen, margins=margins, title=f"frozen loop at {where}"),
                   _caption("bode", what), id=f"fig-{key}-bode")
    section.figure(plotting.nyquist(frozen, margins=margins, title=f"Nyquist at {where}"),
                   _caption("nyquist", what), id=f"fig-{key}-nyquist")
    section.figure(plotting.small_gain(loop, theta, title=f"|T0·Wm| at {where}"),
                   _caption("small_gain_one", what), id=f"fig-{key}-small-gain")


def _family_figures(section: Section, loop, rows, relevant, requirements: dict, key: str, *,
                    highlight=None, note: str = "") -> None:
    """|T0·Wm| over a grid of Ω and the frozen margins of that grid."""
    from . import plotting
    from .frozen import small_gain_indices
    from .margins import loop_margins

    section.figure(plotting.small_gain(loop, rows, highlight=highlight,
                                       title="|T0·Wm| over the projected set Ω"),
                   _caption("small_gain_family", note), id=f"fig-{key}-small-gain-family")
    if len(relevant) == 1:
        j = relevant[0]
        batch = loop_margins(loop.frozen_loop(rows))
        section.figure(plotting.margin_family(batch, rows[:, j], xlabel=loop.parameter_names[j],
                                              small_gain_index=small_gain_indices(loop, rows),
                                              requirements=requirements),
                       _caption("family"), id=f"fig-{key}-family-margins")


def _worst_theta_along(trajectory, loop):
    """(θ̄, where): θ̂ at the first frozen-unstable instant, else at the smallest frozen phase
    reserve; θ̂(0) without a trajectory."""
    if trajectory is None or trajectory.t.size == 0:
        return np.array(loop.theta0, dtype=float), "at θ̂(0) (the run recorded no instant)"
    unstable = np.flatnonzero(~trajectory.closed_loop_stable)
    if unstable.size:
        i = int(unstable[0])
        return trajectory.theta_hat[i], (f"at t = {format_value(float(trajectory.t[i]))} s, the "
                                         "first instant whose frozen loop is unstable")
    pm = np.where(np.isnan(trajectory.phase_reserve_deg), np.inf, trajectory.phase_reserve_deg)
    i = int(np.argmin(pm))
    return trajectory.theta_hat[i], (f"at t = {format_value(float(trajectory.t[i]))} s, the "
                                     "instant of the smallest frozen phase reserve")


def _check_scenario(scenario):
    from .config import Scenario

    if not isinstance(scenario, Scenario):
        raise invalid_type("scenario", "a raclab Scenario (raclab.config.load_scenario)", scenario)
    return scenario


def _check_result(result, loop):
    from .simulate import SimResult

    if not isinstance(result, SimResult):
        raise invalid_type("result", "a SimResult of the scenario (scenario.simulate())", result)
    if result.theta_hat.shape[2] != loop.parameter_count:
        raise invalid_value("result", f"a run of the scenario's loop ({loop.parameter_count} "
                            "parameters)", f"{result.theta_hat.shape[2]} parameters")
    return result


def _trajectory_of(loop, result):
    from .frozen import frozen_trajectory

    if not np.any(np.all(np.isfinite(result.theta_hat[0]), axis=1)):
        return None  # diverged before the first sample: nothing to freeze
    return frozen_trajectory(loop, result)


def _parameters_section(report: Report, scenario, requirements: dict | None) -> None:
    section = report.section("Parameters", "The scenario as it was run: the settings of the "
                             "simulation and every part of the adaptive loop.")
    section.table({"name": scenario.name, "source": scenario.source,
                   "description": " ".join(scenario.description.split()) or "—",
                   **{f"simulation.{k}": v for k, v in scenario.simulation.to_dict().items()}},
                  "scenario and simulation settings", id="table-scenario")
    section.table(_loop_rows(scenario.loop), "the adaptive loop", id="table-loop")
    if requirements:
        section.table(dict(requirements), "requirements applied", id="table-requirements")


# -- the three reports ------------------------------------------------------------------------
def simulation_report(scenario, result=None, *, trajectory=None, title: str | None = None,
                      figure_format: str = "svg") -> Report:
    """The report of one simulated scenario (``raclab simulate SCENARIO --report``).

    Parameters
    ----------
    scenario : Scenario
    result : SimResult, optional
        ``scenario.simulate()``; run here when not given.
    trajectory : FrozenTrajectory, optional
        The frozen analysis along the run; computed here when not given.
    title : str, optional
    figure_format : str
        ``"svg"`` or ``"png"`` (see :class:`Report`).

    Returns
    -------
    Report
        Sections: parameters, metrics, the run (time response, θ̂(t), frozen margins,
        residual set), the frozen loop at the worst instant (Bode, Nyquist, |T0·Wm|), and
        the family over Ω when the projection bounds it.
    """
    from .workflow import DEFAULT_REQUIREMENTS, ideal_parameters

    scenario = _check_scenario(scenario)
    loop = scenario.loop
    result = scenario.simulate() if result is None else _check_result(result, loop)
    if trajectory is None:
        trajectory = _trajectory_of(loop, result)
    requirements = {**DEFAULT_REQUIREMENTS, **scenario.requirements}
    report = Report(title or f"raclab simulation: {scenario.name}",
                    subtitle=" ".join(scenario.description.split()), figure_format=figure_format)
    _parameters_section(report, scenario, requirements)
    report.section("Metrics", "Figures of the nonlinear run (SimResult.summary).").table(
        result.summary(0), "simulation metrics", id="table-metrics")
    ideal = ideal_parameters(loop).theta
    bound, theta_star = _section7(loop)
    _run_figures(report, "The run", loop, result, 0, trajectory, requirements=requirements,
                 ideal=ideal, bound=bound, theta_star=theta_star, key="run")
    theta, where = _worst_theta_along(trajectory, loop)
    section = report.section("Frozen loop at the worst instant",
                             f"The frozen loop {where} of the run.")
    _frozen_loop_figures(section, loop, theta, f"Frozen {where}.", "worst")
    rows, relevant = _omega_grid(loop)
    if rows is not None:
        _family_figures(report.section("Frozen family over Ω", "A grid over the projection box "
                                       "on the parameters the frozen loop depends on."),
                        loop, rows, relevant, requirements, "omega")
    return report


def check_report(scenario, verdict, *, result=None, title: str | None = None,
                 figure_format: str = "svg") -> Report:
    """The report of a workflow check (``raclab check SCENARIO --report``).

    Parameters
    ----------
    scenario : Scenario
        The scenario the verdict was computed for.
    verdict : Verdict
        ``raclab.workflow.check(scenario)``.
    result : SimResult, optional
        The scenario's run (``scenario.simulate()``); run again here when not given (the
        verdict keeps only its summary).
    title : str, optional
    figure_format : str

    Returns
    -------
    Report
        Sections: the verdict (banner, criteria with hints, reserve chart), parameters and
        requirements, the family over Ω (worst figures, |T0·Wm| over Ω, Bode and Nyquist at
        the worst θ̄), the run (metrics, time response, θ̂(t), frozen margins, residual set).
    """
    from . import plotting
    from .workflow import Verdict, ideal_parameters

    scenario = _check_scenario(scenario)
    if not isinstance(verdict, Verdict):
        raise invalid_type("verdict", "a Verdict (raclab.workflow.check)", verdict)
    loop = scenario.loop
    result = scenario.simulate() if result is None else _check_result(result, loop)
    requirements = dict(verdict.requirements)
    report = Report(title or f"raclab check: {verdict.scenario}",
                    subtitle=" ".join(scenario.description.split()), figure_format=figure_format)
    section = report.section("Verdict", "The spec's analysis workflow (section 10) on this "
                             "scenario: every criterion, in the flowchart's order.")
    section.raw_html(verdict_html(verdict))
    section.figure(plotting.verdict_overview(verdict), _caption("verdict"), id="fig-verdict")
    _parameters_section(report, scenario, requirements)

    family = verdict.family
    rows, relevant = _omega_grid(loop)
    names = loop.parameter_names
    if family is not None:
        section = report.section("Frozen family over Ω", family.note)
        section.table([{"figure": name, "worst": case.value,
                        "at θ̄": _theta_text(names, case.theta), "refined": case.refined}
                       for name, case in family.worst.items()],
                      f"worst frozen figures over Ω ({family.evaluated} frozen loops, "
                      f"{family.unstable_count} unstable)", id="table-family")
        if rows is not None:
            _family_figures(section, loop, rows, relevant, requirements, "omega",
                            highlight=family.worst["small_gain_index"].theta,
                            note="The thick curve is the worst θ̄ of the family certificate.")
        worst_pm = np.asarray(family.worst["phase_reserve_deg"].theta, dtype=float)
        _frozen_loop_figures(section, loop, worst_pm, "At the θ̄ of Ω with the smallest phase "
                             "reserve (the family certificate).", "omega-worst")
    report.section("Simulation metrics", "The nonlinear run (SimResult.summary).").table(
        verdict.simulation or result.summary(0), "simulation metrics", id="table-metrics")
    ideal = ideal_parameters(loop).theta
    bound = verdict.ultimate_bound
    theta_star = ideal if bound is not None else None
    trajectory = _trajectory_of(loop, result)
    _run_figures(report, "Along the run", loop, result, 0, trajectory, requirements=requirements,
                 ideal=ideal, bound=bound, theta_star=theta_star, key="run")
    return report


def benchmark_report(table, *, max_cases: int = 4, record_points: int = 1000,
                     title: str | None = None, figure_format: str = "svg") -> Report:
    """The report of the actuator-poles benchmark (``raclab benchmark actuator-poles --report``).

    Each case is run again through the general engine (the same figures: forward Euler in
    the listing's order) for its trace, then frozen along the run.

    Parameters
    ----------
    table : ActuatorPolesTable
        From :func:`raclab.benchmarks.actuator_poles.run` or ``run_cases``.
    max_cases : int
        Cases that get their own figures (the first ones); every case is in the tables and
        the summary figure.
    record_points : int
        Samples of each trace.
    title : str, optional
    figure_format : str

    Returns
    -------
    Report
        Sections: parameters, metrics (with the summary figure), each case (time response,
        θ̂(t) with k* = a_m − a and k_r* = b_m, frozen margins, residual set, and the frozen
        loop at the peak gain: Bode, Nyquist, |T0·Wm|), and the family over Ω = [k_min, k_max].
    """
    from . import plotting
    from .benchmarks import actuator_poles
    from .frozen import frozen_trajectory
    from .simulate import simulate
    from .workflow import DEFAULT_REQUIREMENTS

    if not isinstance(table, actuator_poles.ActuatorPolesTable):
        raise invalid_type("table", "an ActuatorPolesTable (actuator_poles.run)", table)
    for name, value, low in (("max_cases", max_cases, 0), ("record_points", record_points, 2)):
        integer(name, value, low, f"an integer >= {low}")
    requirements = {k: v for k, v in DEFAULT_REQUIREMENTS.items() if REGISTRY[k].frozen}
    report = Report(title or "raclab benchmark: actuator poles (spec section 9)",
                    subtitle="Scalar plant x' = −a x + z2 + d through two actuator poles the "
                    "adaptive law does not model; u = sat(−k x + k_r r).",
                    figure_format=figure_format)
    inputs = [name for name in ("gamma", "sigma", "a", "am", "bm", "tau1", "tau2", "dt",
                                "t_final", "k_lower", "k_upper", "u_max", "disturbance_amplitude",
                                "disturbance_frequency_rad_s") if name in table.columns]
    rows = [{"case": str(table.case[i]), **{k: float(getattr(table, k)[i]) for k in inputs}}
            for i in range(len(table))]
    report.section("Parameters", "The inputs of each case; the reference is r = 1 + 0.30 sin(0.5t) "
                   "+ 0.15 sin(1.7t), the disturbance d = amplitude·sin(frequency·t) (the spec's: "
                   "0.05 sin(8t)).").table(rows, "benchmark inputs", transpose=len(rows) <= 6,
                                           id="table-parameters")
    metrics = [{"case": str(table.case[i]),
                **{k: float(getattr(table, k)[i]) for k in actuator_poles.CSV_COLUMNS[1:]},
                "status": str(table.status[i]), "diverged_at_s": float(table.diverged_at_s[i])}
               for i in range(len(table))]
    metrics_section = section = report.section(
        "Metrics", "The simulation columns come from the compiled benchmark kernel; the frozen "
        "columns are exact (loop_margins, small_gain_index) at the largest feedback gain reached.")
    section.table(metrics, "benchmark metrics", transpose=len(metrics) <= 6, id="table-metrics")
    section.figure(plotting.benchmark_summary(table), _caption("summary"), id="fig-summary")

    shown = min(len(table), max_cases)
    disturbance = [name for name in ("disturbance_amplitude", "disturbance_frequency_rad_s")
                   if name in table.columns]
    loops = [actuator_poles.adaptive_loop(
        gamma=float(table.gamma[i]), sigma=float(table.sigma[i]), a=float(table.a[i]),
        am=float(table.am[i]), bm=float(table.bm[i]), tau1=float(table.tau1[i]),
        tau2=float(table.tau2[i]), k_bounds=(float(table.k_lower[i]), float(table.k_upper[i])),
        u_max=float(table.u_max[i]),
        **{name: float(getattr(table, name)[i]) for name in disturbance}) for i in range(shown)]
    if shown:
        groups = {}
        for i in range(shown):  # one batched run per (dt, t_final)
            groups.setdefault((float(table.dt[i]), float(table.t_final[i])), []).append(i)
        runs = {}
        for (dt, t_final), members in groups.items():
            result = simulate([loops[i] for i in members], t_final=t_final, dt=dt,
                              record_points=record_points)
            for position, i in enumerate(members):
                runs[i] = (result, position)
        summaries = []
        for i in range(shown):
            name = str(table.case[i])
            key = _slug(name)
            result, position = runs[i]
            trajectory = frozen_trajectory(loops[i], result, index=position)
            summaries.append({"case": name, **trajectory.summary().to_dict()})
            ideal = [float(table.am[i] - table.a[i]), float(table.bm[i])]
            bound, theta_star = _section7(loops[i])
            _run_figures(report, f"Case {name}: the run", loops[i], result, position, trajectory,
                         requirements=requirements, ideal=ideal, bound=bound,
                         theta_star=theta_star, key=key)
            k_peak = max(float(table.max_k[i]), 1e-8)  # the table freezes at max(max_k, 1e-8)
            section = report.section(f"Case {name}: frozen loop at the peak gain",
                                     f"L(s; k) = k/((s + a)(1 + τ1 s)(1 + τ2 s)) at k = max k̂ = "
                                     f"{format_value(k_peak)}, the point of the table's frozen "
                                     "columns.")
            _frozen_loop_figures(section, loops[i], [k_peak, float(table.max_kr[i])],
                                 "At the peak feedback gain of the run.", f"{key}-peak")
        metrics_section.table(summaries, "worst frozen figures along each run (general "
                                 "engine, frozen at every recorded instant)",
                                 transpose=len(summaries) <= 6, id="table-frozen-summaries")
        # Ω = [k_min, k_max]: L depends on k only (k_r acts outside the loop); one family per
        # distinct plant and box among the cases shown
        seen = set()
        for i in range(shown):
            plant = (float(table.a[i]), float(table.tau1[i]), float(table.tau2[i]),
                     float(table.k_lower[i]), float(table.k_upper[i]))
            if plant in seen:
                continue
            seen.add(plant)
            ks = np.linspace(plant[3], plant[4], 21)
            grid = np.column_stack([ks, np.full(ks.size, float(table.bm[i]))])
            section = report.section(
                f"Frozen family over Ω = [{format_value(plant[3])}, {format_value(plant[4])}]"
                + ("" if len(seen) == 1 and shown == len(table) else f" (a = {plant[0]:g}, "
                   f"τ1 = {plant[1]:g}, τ2 = {plant[2]:g})"),
                "Every frozen loop the projection admits, k on a grid of 21 points (k_r does not "
                "enter the frozen loop).")
            _family_figures(section, loops[i], grid, [0], requirements, f"omega-{len(seen)}")
    if shown < len(table):
        metrics_section.text(f"Figures are drawn for the first {shown} of {len(table)} cases "
                                "(max_cases); the tables and the summary figure hold every case.")
    return report


def sweep_report(directory, *, title: str | None = None, pareto_rows: int = 30,
                 figure_format: str = "svg") -> Report:
    """The report of a sweep directory (``raclab sweep summary DIR --report``).

    Parameters
    ----------
    directory : path
        A sweep result directory (:func:`raclab.sweep.run_sweep`), complete or not.
    title : str, optional
    pareto_rows : int
        Rows of the Pareto-front table (those of lowest RMS error); the figure shows all.
    figure_format : str

    Returns
    -------
    Report
        Sections: the sweep (spec and counts), worst cases, certificates met, the Pareto
        front, metrics against each swept parameter, heat maps and the diverged region
        over the first two swept parameters.
    """
    from . import plotting
    from .sweep import read_results, summarize
    from .sweep.summary import most_demanding_column

    summary = summarize(directory)
    frame, manifest = read_results(directory)
    spec = manifest["spec"]
    parameters = list(summary.parameters)
    report = Report(title or f"raclab sweep: {summary.name}",
                    subtitle=f"{summary.stored} of {summary.scenario_count} scenarios stored in "
                    f"{directory}", figure_format=figure_format)
    base = spec["benchmark"] and f"benchmark {spec['benchmark']}" or "a scenario file"
    section = report.section("The sweep", f"Base: {base}. One row per scenario in the Parquet "
                             "store; the spec is the manifest's.")
    section.table({"scenarios in the spec": summary.scenario_count, "stored": summary.stored,
                   "diverged": summary.diverged, "diverged fraction": summary.diverged_fraction,
                   "seed": spec["seed"], "frozen along the run": spec["frozen"]["along_run"],
                   **{f"base.{k}": v for k, v in spec["base"].items()}},
                  "counts and settings", id="table-sweep")
    section.table([{"axis": name, **{k: str(v) for k, v in axis.items()}}
                   for name, axis in spec["axes"].items()], "axes", id="table-axes")
    if summary.diverged_ranges:
        section.table([{"parameter": k, "lowest diverged": lo, "highest diverged": hi}
                       for k, (lo, hi) in summary.diverged_ranges.items()],
                      "where the diverged scenarios lie", id="table-diverged")

    report.section("Worst cases", "The worst value of every metric over the scenarios that "
                   "ran to the end, with the scenario and its parameters.").table(
        [{"metric": w.metric, "value": w.value, "scenario_id": w.scenario_id,
          **w.parameters} for w in summary.worst], "worst cases", id="table-worst")
    report.section("Certificates", "The fraction of all stored scenarios meeting each "
                   "requirement (a diverged scenario or an unstable frozen loop meets none)."
                   ).table([{"requirement": k, "bound": v["value"], "column": v["column"],
                             "fraction met": summary.meeting_fraction[k]}
                            for k, v in summary.requirements.items()]
                           + [{"requirement": "all", "fraction met": summary.meeting_fraction["all"]}],
                           "certificate requirements", id="table-certificates")

    section = report.section("Pareto front", "Spec section 17: do not tune the adaptation gain "
                             "from tracking error alone. The front of RMS error, RMS control and "
                             "the worst frozen phase reserve.")
    if "rms_control" in frame.columns and (frame["status"] == "ok").any():
        section.figure(plotting.sweep_pareto(frame, summary),
                       _caption("sweep_pareto"), id="fig-sweep-pareto")
    section.table(summary.pareto.sort_values("rms_error"), f"the front ({len(summary.pareto)} "
                  f"scenarios; lowest RMS error first)", max_rows=pareto_rows, id="table-pareto")

    pm = most_demanding_column(frame, "phase_reserve_deg")
    rho = most_demanding_column(frame, "small_gain_index")
    section = report.section("Metrics against the swept parameters")
    for name in parameters[:4]:
        for metric in [m for m in ("rms_error", pm) if m]:
            other = next((p for p in parameters if p != name), None)
            section.figure(plotting.sweep_scatter(frame, name, metric, color=other),
                           _caption("sweep_scatter", f"{metric} against {name}."),
                           id=f"fig-sweep-{_slug(metric)}-{_slug(name)}")
    if len(parameters) >= 2:
        x, y = parameters[:2]
        section = report.section(f"Over {x} and {y}")
        for metric, worst in ((pm, "min"), (rho, "max"), ("rms_error", "max")):
            if metric:
                section.figure(plotting.sweep_heatmap(frame, x, y, metric, worst=worst),
                               _caption("sweep_heatmap", f"{metric}, the {worst} per cell."),
                               id=f"fig-sweep-heatmap-{_slug(metric)}")
        section.figure(plotting.diverged_region(frame, x, y), _caption("sweep_diverged"),
                       id="fig-sweep-diverged")
    elif parameters:
        section.figure(plotting.diverged_region(frame, parameters[0], "rms_error"),
                       _caption("sweep_diverged"), id="fig-sweep-diverged")
    return report

