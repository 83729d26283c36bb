"""The report builder: a :class:`Report` of :class:`Section` items (text, tables, figures,
HTML), assembled into one self-contained HTML page (:meth:`Report.to_html`)."""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path

from .._files import replaced
from .._values import ValueEquality
from .._version import __version__
from .._html import table as html_table
from .._validate import integer
from ..errors import invalid_type, invalid_value
from ._render import freeze_layout, inline_svg, png_bytes, save_metadata, svg_text

__all__ = ["Report", "Section", "write_report", "FIGURE_FORMATS"]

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
def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "item"


def _text(name: str, value) -> str:
    if not isinstance(value, str):
        raise invalid_type(name, "a string", value)
    return value


@dataclass(eq=False)
class _FigureItem(ValueEquality):
    id: str
    figure: object
    caption: str
    rendered: str | None = None
    svg: str | None = None  # the standalone SVG of the first rendering, reused when saved


class Section:
    """One section of a :class:`Report`: a heading and items (text, tables, figures, HTML).

    Made by :meth:`Report.section`; every method adds one item and returns the section.

    Parameters
    ----------
    report : Report
        The report it belongs to (it makes element ids unique).
    heading : str
        The section's heading.
    section_id : str
        Its element id, already unique.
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

        Returns
        -------
        Section
            This section.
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

        Parameters
        ----------
        figure : matplotlib.figure.Figure
            The figure (e.g. from :mod:`raclab.plotting`).
        caption : str
            What to look for in it.
        id : str, optional
            Its element id.

        Returns
        -------
        Section
            This section.

        Raises
        ------
        InvalidTypeError
            A figure that is not a matplotlib Figure, or a caption that is not a string.
        """
        from matplotlib.figure import Figure

        if not isinstance(figure, Figure):
            raise invalid_type("figure", "a matplotlib Figure (e.g. from raclab.plotting)", figure)
        caption = _text("caption", caption)
        figure_id = self._report._unique(slug(id) if id else f"fig-{self.id}")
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

    Raises
    ------
    InvalidTypeError
        A title or subtitle that is not a string.
    InvalidValueError
        An unknown figure format, or a dpi outside [20, 600].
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
        base = slug(wanted)
        candidate, n = base, 2
        while candidate in self._ids:
            candidate, n = f"{base}-{n}", n + 1
        self._ids.add(candidate)
        return candidate

    def section(self, heading: str, text: str = "", *, id: str | None = None) -> Section:
        """Add a section (with an optional first paragraph) and return it.

        Parameters
        ----------
        heading : str
            The section's heading.
        text : str, optional
            Its first paragraph (plain text).
        id : str, optional
            Its element id (default: from the heading; made unique).

        Returns
        -------
        Section

        Raises
        ------
        InvalidTypeError
            A heading or text that is not a string.
        """
        heading = _text("heading", heading)
        # sections are "sec-…" so that they never take an id a figure or table asks for
        section = Section(self, heading, self._unique(id or f"sec-{slug(heading)}"))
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
                    item.svg = svg_text(item.figure, item.id)
                body = inline_svg(item.svg, item.id)
            else:
                data = base64.b64encode(png_bytes(item.figure, self.dpi)).decode("ascii")
                body = (f'<img alt="{html.escape(item.caption, quote=True)}" '
                        f'src="data:image/png;base64,{data}">')
            freeze_layout(item.figure)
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

        Parameters
        ----------
        directory : str or path-like
            Where to write.
        formats : sequence of {"png", "svg"}, optional
            The formats, each figure written once per format.

        Returns
        -------
        list of pathlib.Path

        Raises
        ------
        InvalidValueError
            An unknown or empty list of formats, or a ``directory`` that cannot be one.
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
                if fmt == "svg" and item.svg is None:
                    item.svg = svg_text(item.figure, item.id)
                with replaced(path) as file:
                    if fmt == "svg":
                        file.write(item.svg.encode("utf-8"))
                    else:
                        item.figure.savefig(file, format=fmt, dpi=self.dpi,
                                            metadata=save_metadata(fmt))
                freeze_layout(item.figure)
                written.append(path)
        return written


def write_report(report, path) -> Path:
    """Write a :class:`Report` (or an HTML string) to ``path`` as UTF-8; return the path.

    Parameters
    ----------
    report : Report or str
        The report, or its HTML.
    path : str or path-like
        The file to write (replaced whole if it exists: a write that fails leaves it as
        it was).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InvalidTypeError
        ``report`` is neither a Report nor a string.
    InvalidValueError
        ``path`` is a directory.
    """
    if isinstance(report, Report):
        text = report.to_html()
    elif isinstance(report, str):
        text = report
    else:
        raise invalid_type("report", "a raclab Report or an HTML string", report)
    target = Path(path)
    if target.is_dir():
        raise invalid_value("path", "a file path (not a directory)", str(path))
    with replaced(target) as file:
        file.write(text.encode("utf-8"))
    return target
