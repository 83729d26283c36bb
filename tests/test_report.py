"""HTML reports: complete, self-contained, the same command output with or without them, and
rendered by a real browser where one is installed."""

from __future__ import annotations

import contextlib
import io
import json
import re
import shutil
import subprocess
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from raclab.benchmarks import actuator_poles  # noqa: E402
from raclab.cli import main  # noqa: E402
from raclab.errors import InvalidTypeError, InvalidValueError  # noqa: E402
from raclab.frozen import FrozenSummary  # noqa: E402
from raclab.report import Report, verdict_html  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# anything that would make a report reach outside its file, or need a script
EXTERNAL = re.compile(r"https?:|src=\"//|href=\"//|@import|<script|<link|<iframe|url\((?!#)",
                      re.IGNORECASE)
BENCH_CASE = "gamma-8-sigma-0-15"  # the figure-id form of the case name "gamma=8;sigma=0.15"
PER_CASE = ("time-response", "parameters", "frozen-margins", "residual-set", "peak-bode",
            "peak-nyquist", "peak-small-gain")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def figure_ids(html: str) -> list[str]:
    return re.findall(r'<figure id="([^"]+)"', html)


def short_scenario(tmp_path: Path, example: str, t_final: float) -> Path:
    """The example scenario with a shorter horizon (the tests keep to a few seconds)."""
    text = (EXAMPLES / example).read_text().replace("t_final = 20.0", f"t_final = {t_final}")
    path = tmp_path / example
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """`raclab benchmark --t-final 2 --gamma 8 --sigma 0.15 --format csv --report ...
    --save-figures ...` (one case: the figures are what takes time): its exit status, what
    it printed, the report and the figures."""
    where = tmp_path_factory.mktemp("bench")
    report, figures = where / "bench.html", where / "figures"
    args = ("benchmark", "actuator-poles", "--t-final", "2", "--gamma", "8", "--sigma", "0.15",
            "--format", "csv")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args) + ["--report", str(report), "--save-figures", str(figures)])
    return {"code": code, "out": out.getvalue(), "err": err.getvalue(), "path": report,
            "html": report.read_text(encoding="utf-8"), "figures": figures, "args": args}


# -- the benchmark report through the CLI ------------------------------------------------------
def test_benchmark_report_leaves_output_and_exit_status_unchanged(bench, capsys):
    """The CSV and the exit status are the same with and without --report/--save-figures."""
    code_plain, plain, _ = run(capsys, *bench["args"])
    assert bench["code"] == code_plain == 0 and bench["err"] == ""
    assert bench["out"] == plain and plain.startswith("case,rms_error")


def test_benchmark_report_has_every_figure_and_table(bench):
    """Summary, the case's figures (the residual set: σ > 0), the family over Ω, one inline
    <svg> and one caption per figure, and every metric and input name in the tables."""
    html = bench["html"]
    expected = {"fig-summary", "fig-omega-1-small-gain-family", "fig-omega-1-family-margins"}
    expected |= {f"fig-{BENCH_CASE}-{what}" for what in PER_CASE}
    ids = figure_ids(html)
    assert set(ids) == expected and len(ids) == len(expected)
    assert html.count("<svg") == len(expected)
    assert html.count("<figcaption>") == len(expected)
    for name in actuator_poles.CSV_COLUMNS[1:] + ("status", "diverged_at_s", "gamma", "sigma",
                                                  "tau1", "tau2", "u_max", "k_upper"):
        assert f">{name}<" in html, name
    for name in FrozenSummary.__dataclass_fields__:  # the frozen summary of the run
        assert f">{name}<" in html, name
    # the margin written on the Bode plot is the table's exact frozen column at the peak gain
    table = actuator_poles.run(t_final=2.0, gamma=8.0, sigma=0.15)
    assert f"PM = {table.phase_margin_deg_at_max_k[0]:.6g}°" in html


def test_benchmark_report_is_self_contained(bench):
    """No web address, protocol-relative source, @import, script, link or external url()."""
    html = bench["html"]
    assert EXTERNAL.search(html) is None, EXTERNAL.search(html)
    assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>")
    # ids are unique in the document although matplotlib repeats its own between figures
    ids = re.findall(r'\bid="([^"]+)"', html)
    assert len(ids) == len(set(ids))
    references = set(re.findall(r'href="#([^"]+)"', html))
    references |= set(re.findall(r"url\(#([^)]+)\)", html))
    assert references and references <= set(ids), references - set(ids)


def test_save_figures_writes_png_and_svg_of_every_figure(bench):
    """--save-figures: one PNG and one SVG per figure of the report, named by its id."""
    ids = figure_ids(bench["html"])
    files = sorted(p.name for p in bench["figures"].iterdir())
    assert files == sorted([f"{i}.png" for i in ids] + [f"{i}.svg" for i in ids])
    png = matplotlib.image.imread(bench["figures"] / "fig-summary.png")
    assert png.shape[0] > 100 and png.shape[1] > 100


def _browser():
    for name in ("chromium", "chromium-browser"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def test_report_renders_in_a_headless_browser(simulated, tmp_path):
    """Chromium (headless, JavaScript off) draws the report: a screenshot that is not blank."""
    browser = _browser()
    if browser is None:
        pytest.skip("chromium is not on PATH (.ci/run installs it where apt is available)")
    shot = tmp_path / "shot.png"
    done = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                           "--disable-javascript", f"--screenshot={shot}",
                           "--window-size=1200,3000", simulated["path"].resolve().as_uri()],
                          capture_output=True, text=True, timeout=120)
    assert shot.exists(), done.stderr[-2000:]
    image = matplotlib.image.imread(shot)[:, :, :3]
    assert image.shape[:2] == (3000, 1200)
    rgb = np.round(image.reshape(-1, 3) * 255).astype(np.int64)
    colours = np.unique(rgb @ np.array([65536, 256, 1]))  # one integer per colour: fast
    not_white = np.mean(np.any(image < 0.95, axis=2))
    # text, tables and the first figures: many colours, and a good share of the page inked
    assert colours.size > 50 and not_white > 0.05, (colours.size, not_white)


# -- simulate and check through the CLI -------------------------------------------------------
@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """`raclab simulate SCENARIO --format csv --report ...` on a 2 s robustified run."""
    where = tmp_path_factory.mktemp("simulate")
    scenario = short_scenario(where, "actuator_poles_robustified.toml", 2.0)
    report = where / "sim.html"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["simulate", str(scenario), "--format", "csv", "--report", str(report)])
    return {"code": code, "out": out.getvalue(), "err": err.getvalue(), "path": report,
            "scenario": scenario}


def test_simulate_report(simulated, capsys):
    """`simulate --report`: the same CSV, and a report with the run's figures and metrics."""
    code_plain, plain, _ = run(capsys, "simulate", simulated["scenario"], "--format", "csv")
    assert simulated["code"] == code_plain == 0 and simulated["err"] == ""
    assert simulated["out"] == plain
    html = simulated["path"].read_text(encoding="utf-8")
    assert EXTERNAL.search(html) is None
    ids = set(figure_ids(html))
    assert {"fig-run-time-response", "fig-run-parameters", "fig-run-frozen-margins",
            "fig-run-residual-set", "fig-worst-bode", "fig-worst-nyquist",
            "fig-worst-small-gain", "fig-omega-small-gain-family"} <= ids
    assert html.count("<svg") == len(figure_ids(html))
    header = plain.splitlines()[0].split(",")[1:]
    assert all(f">{name}<" in html for name in header)  # every metric of the run


def test_check_report_keeps_exit_status_and_shows_the_verdict(tmp_path, capsys):
    """`check --report` on the failing aggressive case: exit 1 still, the JSON verdict on
    stdout, and the report carries the verdict with every criterion."""
    scenario = short_scenario(tmp_path, "actuator_poles_aggressive.toml", 2.0)
    report = tmp_path / "check.html"
    code, out, err = run(capsys, "check", scenario, "--format", "json", "--report", report)
    assert code == 1 and err == ""
    verdict = json.loads(out)
    assert verdict["passed"] is False
    html = report.read_text(encoding="utf-8")
    assert EXTERNAL.search(html) is None
    assert 'id="verdict"' in html and "verdict: FAIL" in html
    for criterion in verdict["criteria"]:
        assert criterion["name"] in html
        if criterion["hint"]:
            assert "hint:" in html
    ids = set(figure_ids(html))
    assert {"fig-verdict", "fig-omega-small-gain-family", "fig-omega-worst-bode",
            "fig-omega-worst-nyquist", "fig-run-time-response", "fig-run-frozen-margins"} <= ids
    assert "fig-run-residual-set" not in ids  # σ = 0: no section-7 bound to draw
    assert all(f">{key}<" in html for key in verdict["requirements"])


# the mass-spring-damper's K1 turns negative (L(0) < 0 at the worst instant) after 8 s
SHORT_HORIZON = {"mass_spring_damper.toml": 8.0}


def _shortened(tmp_path: Path, example: Path) -> Path:
    """A shipped example with a short horizon, few recorded instants and few samples: its
    report's figures, not its length, are what is tested."""
    text = example.read_text()
    t_final = SHORT_HORIZON.get(example.name, 0.5)
    text = re.sub(r"(?m)^record_points = .*$", "", text)  # the multi-input examples' own
    text = re.sub(r"(?m)^t_final = .*$", f"t_final = {t_final}\nrecord_points = 25", text,
                  count=1)
    text = re.sub(r"(?m)^simulation\.t_final = .*$", "simulation.t_final = 0.5", text)
    text = re.sub(r"(?m)^(samples|points) = \d+", r"\1 = 2", text)
    text = text.replace('scenario = "', f'scenario = "{EXAMPLES}/')
    path = tmp_path / example.name
    path.write_text(text)
    return path


@pytest.fixture
def drawn(monkeypatch):
    """The figures a report writes, each drawn by its figure function but not rendered to SVG
    (rendering is matplotlib's, and test_simulate_report and the check reports do it): the
    figures of every example at a fraction of the time."""
    figures = []

    def svg_text(figure, salt):
        figures.append(figure)
        return f'<svg id="{salt}"></svg>'

    monkeypatch.setattr("raclab.report.builder.svg_text", svg_text)
    return figures


SCENARIO_EXAMPLES = sorted(p.name for p in EXAMPLES.glob("*.toml") if "[simulation]" in p.read_text())
SWEEP_EXAMPLES = sorted(p.name for p in EXAMPLES.glob("sweep_*.toml"))
# the multi-input examples run on the worker of their tests' group: kernels compiled once
_GROUP = {"two_input_coupled.toml": "multi_input", "two_output_observer.toml": "multi_input_observer"}


@pytest.mark.parametrize("example", [
    pytest.param(name, marks=[pytest.mark.xdist_group(_GROUP[name])] if name in _GROUP else [])
    for name in SCENARIO_EXAMPLES + SWEEP_EXAMPLES])
def test_every_shipped_example_writes_its_report(example, tmp_path, capsys, drawn):
    """`simulate --report` of every shipped scenario (the mass-spring-damper's frozen loop
    has L(0) < 0: a phase crossover at ω = 0, formerly a math domain error) and `sweep
    --report` of every shipped sweep write a whole report."""
    path, report = _shortened(tmp_path, EXAMPLES / example), tmp_path / "report.html"
    if example in SWEEP_EXAMPLES:
        argv = ["sweep", path, "--out", tmp_path / "store", "--report", report]
    else:
        argv = ["simulate", path, "--report", report]
    code, _, err = run(capsys, *argv)
    assert code == 0 and err == "", err
    html = report.read_text(encoding="utf-8")
    assert html.rstrip().endswith("</html>") and EXTERNAL.search(html) is None
    assert len(figure_ids(html)) == len(drawn) > 0
    assert all(isinstance(figure, Figure) for figure in drawn)


def test_check_report_of_a_loop_negative_at_zero(tmp_path, capsys, drawn):
    """`check --report` of the mass-spring-damper, whose worst frozen loop over Ω has
    L(0) < 0, draws its Bode and Nyquist figures."""
    path, report = _shortened(tmp_path, EXAMPLES / "mass_spring_damper.toml"), tmp_path / "c.html"
    code, _, err = run(capsys, "check", path, "--report", report)
    assert code in (0, 1) and err == "", err
    ids = set(figure_ids(report.read_text(encoding="utf-8")))
    assert {"fig-omega-worst-bode", "fig-omega-worst-nyquist"} <= ids


@pytest.mark.parametrize("argv, word", [
    (["benchmark", "--report", "{tmp}/missing/report.html"], "--report"),
    (["benchmark", "--report", "{tmp}/report.txt"], "--report"),
    (["benchmark", "--report", "{tmp}"], "--report"),
    (["benchmark", "--save-figures", "{tmp}/a-file/figures"], "--save-figures"),
    (["benchmark", "rohrs", "--report", "{tmp}/r.html"], "--report"),
    (["simulate", str(EXAMPLES / "actuator_poles_robustified.toml"), "--report",
      "{tmp}/missing/r.html"], "--report"),
    (["check", str(EXAMPLES / "actuator_poles_robustified.toml"), "--save-figures",
      "{tmp}/a-file"], "--save-figures"),
])
def test_bad_report_paths_are_one_line_and_exit_2(argv, word, tmp_path, capsys):
    """A path that cannot be written: one line on stderr naming the option, exit 2, and
    nothing done (no output, no simulation)."""
    (tmp_path / "a-file").write_text("")
    code, out, err = run(capsys, *[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and word in err and err.startswith("raclab: error:")


# -- the builder --------------------------------------------------------------------------------
def small_figure(title="f") -> Figure:
    figure = Figure(figsize=(3, 2))
    figure.subplots().plot([0, 1, 2], [1, 0, 1])
    figure.axes[0].set_title(title)
    return figure


def test_builder_sections_tables_and_figures_are_one_liners(tmp_path):
    """A section with a table (list of dicts, mapping or DataFrame) and a figure is one call
    each; ids are unique; the result is one self-contained document."""
    import pandas

    report = Report("Sweep summary", subtitle="γ from 1 to 100")
    report.section("Runs", "One row per run.").table(
        [{"gamma": 1.0, "rms_error": 0.2}, {"gamma": 10.0, "rms_error": 0.1, "status": "ok"}],
        "runs").figure(small_figure(), "Look for the minimum.", id="fig-sweep")
    report.section("Settings").table({"sigma": 0.15, "grid": [1, 2, 3]})
    report.section("Frame").table(pandas.DataFrame({"k": [1, 2], "pm": [60.5, np.inf]}),
                                  "a DataFrame").figure(small_figure(), "Second figure.",
                                                        id="fig-sweep")
    html = report.to_html()
    assert EXTERNAL.search(html) is None
    assert figure_ids(html) == ["fig-sweep", "fig-sweep-2"]
    for text in (">gamma<", ">rms_error<", ">status<", ">sigma<", "[1, 2, 3]", ">pm<",
                 ">infinity<", "Look for the minimum.", "One row per run."):
        assert text in html, text
    assert [item[0] for item in report.figures] == ["fig-sweep", "fig-sweep-2"]
    assert report.write(tmp_path / "r.html").read_text(encoding="utf-8") == html
    assert report._repr_html_() == html


def test_png_reports_and_saved_figures(tmp_path):
    """figure_format='png' embeds base64 images; save_figures writes PNG and SVG."""
    report = Report("PNG report", figure_format="png")
    report.section("One").figure(small_figure(), "A caption.", id="one")
    html = report.to_html()
    assert html.count('src="data:image/png;base64,') == 1 and "<svg" not in html
    files = report.save_figures(tmp_path / "new" / "dir")
    assert [p.name for p in files] == ["one.png", "one.svg"]
    assert all(p.stat().st_size > 0 for p in files)
    svg = (tmp_path / "new" / "dir" / "one.svg").read_text()
    assert "<svg" in svg


def test_builder_rejects_bad_input():
    """Errors name the argument: a non-figure, a bad format, a non-mapping row."""
    report = Report("x")
    section = report.section("s")
    with pytest.raises(InvalidTypeError, match="^figure:"):
        section.figure("not a figure", "caption")
    with pytest.raises(InvalidValueError, match="^figure_format:"):
        Report("x", figure_format="gif")
    with pytest.raises(InvalidTypeError, match="^rows:"):
        section.table([1, 2])
    with pytest.raises(InvalidTypeError, match="^verdict:"):
        verdict_html("FAIL")


def test_loop_table_says_whether_the_controller_is_sampled():
    """The parameters table names a sampled controller's T_s and its frozen ZOH delay."""
    import dataclasses

    from raclab.report._sections import loop_rows as _loop_rows

    loop = actuator_poles.adaptive_loop()
    rows = {row["part"]: row["value"] for row in _loop_rows(loop)}
    assert rows["controller"].endswith("continuous")
    sampled = dataclasses.replace(loop, sample_period_s=0.005)
    rows = {row["part"]: row["value"] for row in _loop_rows(sampled)}
    assert "sampled every T_s = 0.005 s with a zero-order hold" in rows["controller"]
