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

The package: :mod:`~raclab.report.builder` assembles the page (sections, tables, figures,
the style sheet), ``_render`` turns a figure into inline SVG or PNG, ``_sections`` and
``_figures`` hold what the reports share (the verdict as HTML, the parameters tables, the
figure groups and their captions), and :mod:`~raclab.report.reports` builds the four reports.

Imports point down: this package uses the public API of the analysis modules and
:mod:`raclab.plotting`; none of them imports it (matplotlib is imported when a figure is
drawn or rendered).
"""

from .builder import FIGURE_FORMATS, Report, Section, write_report
from ._sections import verdict_html
from .reports import benchmark_report, check_report, simulation_report, sweep_report

__all__ = ["Report", "Section", "benchmark_report", "simulation_report", "check_report",
           "sweep_report", "write_report", "verdict_html", "FIGURE_FORMATS"]
