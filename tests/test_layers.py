"""Imports point one way: every module of raclab imports from its own layer or below only.

The layers are issue 14's order, bottom first (DESIGN.md, "Data flow"). Every import
statement counts, at module level or inside a function, relative or absolute: a lazy import
is still a dependency, it is only paid later. Modules are read with ``ast``, not imported.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "raclab"

LAYERS = (
    "shared helpers",
    "lti",
    "margins",
    "uncertainty",
    "loops/laws/signals",
    "simulate",
    "frozen",
    "design/lyapunov/certificates",
    "workflow",
    "sweep",
    "plotting/report",
    "cli",
    "package root",
)

# Where each module or package directly under raclab/ sits, and why. A package (sweep/,
# benchmarks/, ...) is placed by its name: its modules share its layer.
PLACES = {
    "errors": ("shared helpers", "the exceptions every layer raises; imports nothing"),
    "_version": ("shared helpers", "the version string, so that nothing imports the package root"),
    "_validate": ("shared helpers", "the scalar and array checks of every constructor; needs errors"),
    "_values": ("shared helpers", "the by-value key of the memos of simulate and config"),
    "_threads": ("shared helpers", "runs a batched kernel on the cores (margins, simulate)"),
    "_interrupt": ("shared helpers", "the command line's Ctrl-C handling, used by the sweep store"),
    "_files": ("shared helpers", "writing a file whole or not at all, for every file raclab "
                                 "writes; needs _interrupt"),
    "_format": ("shared helpers", "number formatting of text, CSV and JSON tables"),
    "_html": ("shared helpers", "HTML tables of plain values, for the results' _repr_html_"),
    "_plottable": ("shared helpers", "the results' .plot(): it reaches plotting at call time "
                                     "(the one display link, see the display test)"),
    "_box_search": ("shared helpers", "the worst point over a box (a grid, then a local search) "
                                      "of design and certificates; needs numpy and scipy only"),
    "status": ("shared helpers", "RunStatus, the one vocabulary of every result's status"),
    "_toml": ("shared helpers", "the TOML reader of scenario and sweep files; needs errors"),
    "requirements": ("shared helpers", "the registry of requirements design, workflow, sweep, "
                                       "plots and reports all read; needs only _validate"),
    "lti": ("lti", "transfer functions, the base of the frequency-domain analysis"),
    "_poly": ("lti", "polynomial roots and scaling beneath margins and certificates"),
    "margins": ("margins", "exact frozen-loop margins of an LTI loop"),
    "mimo": ("margins", "MIMO frozen analysis: loop-at-a-time margins through margins, "
                        "σ_max peaks, μ-based multiloop disk margins"),
    "uncertainty": ("uncertainty", "neglected dynamics and the small-gain index, over margins"),
    "loops": ("loops/laws/signals", "plant, actuator, sensor, reference model, controller"),
    "laws": ("loops/laws/signals", "adaptive laws and their robust modifications"),
    "signals": ("loops/laws/signals", "references, disturbances and noise"),
    "simulate": ("simulate", "time stepping of an adaptive loop"),
    "_engine": ("simulate", "the generated simulation kernel that simulate calls"),
    "config": ("simulate", "TOML scenarios: builds the loop and its simulation settings and runs "
                           "simulate; workflow and sweep read scenarios through it"),
    "frozen": ("frozen", "frozen analysis along a simulated trajectory and over a parameter set"),
    "frozen_mimo": ("frozen", "the MIMO frozen figures along a multi-input run, through mimo"),
    "benchmarks": ("frozen", "the spec's scenarios, run through simulate and the frozen analysis "
                             "(rohrs needs frozen); sweeps, plots, reports and the CLI run them"),
    "design": ("design/lyapunov/certificates", "projection design over frozen families"),
    "lyapunov": ("design/lyapunov/certificates", "Lyapunov ultimate bounds (spec section 7)"),
    "certificates": ("design/lyapunov/certificates", "CQLF, slow variation, bandwidth separation"),
    "workflow": ("workflow", "the spec's section-10 workflow as one verdict"),
    "sweep": ("sweep", "sweeps over scenarios, their execution and result store"),
    "plotting": ("plotting/report", "matplotlib figures of every result"),
    "report": ("plotting/report", "the HTML report, drawn with plotting"),
    "cli": ("cli", "the `raclab` command over the library"),
    "_main": ("cli", "the console script: installs the Ctrl-C handler, then runs cli"),
    "__main__": ("cli", "`python -m raclab`, the console script"),
    "": ("package root", "re-exports the public API lazily; nothing in the package imports it"),
}

# The methods that show a result: they belong with their result class, but what they call
# (plotting, the report's HTML) is the top of the package.
DISPLAY_METHODS = ("plot", "_repr_html_")


@dataclass(frozen=True)
class Import:
    """One import statement's target inside raclab, and where the statement is."""

    importer: str      # dotted module name, e.g. "raclab.sweep.spec"
    target: str        # the module or package imported from, e.g. "raclab.config"
    names: tuple       # the names taken from it (empty for `import raclab.x`)
    where: str         # "src/raclab/sweep/spec.py:376"
    function: str      # the innermost enclosing function, "" at module level

    def __str__(self):
        return f"{self.where} -> {self.target}"


def module_name(path: Path, package: Path = PACKAGE) -> str:
    """``.../raclab/sweep/spec.py`` -> ``raclab.sweep.spec``; a package's ``__init__`` is its name."""
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_module(dotted: str, package: Path) -> bool:
    """Whether ``raclab.a.b`` is a module or package of the source tree."""
    base = package.parent.joinpath(*dotted.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def imports_of(source: str, name: str, where: str, *, is_package: bool = False,
               package: Path = PACKAGE) -> list[Import]:
    """Every import of a raclab module in ``source`` (the module ``name``), at any depth."""
    root = package.name
    # the package that relative imports start from: the module's own for an __init__
    anchor = name.split(".") if is_package else name.split(".")[:-1]
    found = []

    def visit(node, function):
        for child in ast.iter_child_nodes(node):
            inner = (child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
                     else function)
            if isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name.split(".")[0] == root:
                        found.append(Import(name, alias.name, (), f"{where}:{child.lineno}",
                                            function))
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = anchor[:len(anchor) - (child.level - 1)]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                if target.split(".")[0] != root:
                    continue
                names = tuple(alias.name for alias in child.names)
                # `from . import plotting` imports the module raclab.plotting
                submodules = [n for n in names if _is_module(f"{target}.{n}", package)]
                for sub in submodules:
                    found.append(Import(name, f"{target}.{sub}", (), f"{where}:{child.lineno}",
                                        function))
                rest = tuple(n for n in names if n not in submodules)
                if rest:
                    found.append(Import(name, target, rest, f"{where}:{child.lineno}", function))
            visit(child, inner)

    visit(ast.parse(source), "")
    return found


def all_imports(package: Path = PACKAGE) -> list[Import]:
    found = []
    for path in sorted(package.rglob("*.py")):
        where = path.relative_to(package.parents[1]).as_posix()
        found += imports_of(path.read_text(encoding="utf-8"), module_name(path, package), where,
                            is_package=path.name == "__init__.py", package=package)
    return found


def place(module: str) -> str:
    """The PLACES key of a dotted module name: the name directly under raclab ('' for raclab)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def layer(module: str) -> int:
    return LAYERS.index(PLACES[place(module)][0])


def upward(imports) -> list[Import]:
    """The imports whose target lies in a higher layer than their importer."""
    return [i for i in imports if place(i.importer) != place(i.target)
            and layer(i.target) > layer(i.importer)]


def is_display(i: Import) -> bool:
    return i.function in DISPLAY_METHODS


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def private_names(imports) -> list[Import]:
    """Imports of the internals of another place: its private names or private submodules.

    Private modules directly under raclab (``_html``, ``_validate`` ...) exist to be shared;
    the private names of a public module, or the private modules of a public package
    (``workflow/_x.py``), are its own, and a module that takes them ties itself to them.
    """
    return [i for i in imports if place(i.importer) != place(i.target)
            and not _private(place(i.target))
            and (any(_private(n) for n in i.names)
                 or any(_private(part) for part in i.target.split(".")[2:]))]


IMPORTS = all_imports()


def test_every_module_has_a_place():
    """Each module and package under raclab/ is in the table, in a layer that exists."""
    modules = {place(module_name(path)) for path in PACKAGE.rglob("*.py")}
    assert sorted(modules - set(PLACES)) == [], "place the new modules in PLACES"
    assert sorted(set(PLACES) - modules) == [], "PLACES names modules that are gone"
    assert all(layer_name in LAYERS for layer_name, _ in PLACES.values())


def test_the_scanner_sees_every_kind_of_import(tmp_path):
    """Relative, absolute, `from . import module` and function-level imports are all found."""
    package = tmp_path / "raclab"
    (package / "sweep").mkdir(parents=True)
    for name in ("__init__", "lti", "plotting", "errors", "sweep/__init__", "sweep/spec"):
        (package / f"{name}.py").write_text("")
    source = ("import raclab.lti\nimport numpy\nfrom .spec import Axis\nfrom ..errors import X\n"
              "def plot():\n    from .. import plotting, __version__\n")
    found = imports_of(source, "raclab.sweep.summary", "summary.py", package=package)
    assert [(i.target, i.names, i.function) for i in found] == [
        ("raclab.lti", (), ""), ("raclab.sweep.spec", ("Axis",), ""),
        ("raclab.errors", ("X",), ""), ("raclab.plotting", (), "plot"),
        ("raclab", ("__version__",), "plot")]
    assert [i.target for i in upward(found)] == ["raclab.plotting", "raclab"]
    found = imports_of("from . import lti\nfrom .sweep import spec\n", "raclab", "__init__.py",
                       is_package=True, package=package)
    assert [i.target for i in found] == ["raclab.lti", "raclab.sweep.spec"]
    found = imports_of("from .workflow._checks import rows\nfrom .workflow import _Context\n"
                       "from ._html import table\n", "raclab.report", "report.py", package=package)
    assert [i.target for i in private_names(found)] == ["raclab.workflow._checks",
                                                       "raclab.workflow"]
    # the scan of the real package finds a known function-level import
    assert any(i.importer == "raclab.sweep.spec" and i.target == "raclab.config" and i.function
               for i in IMPORTS)


def test_imports_point_down_the_layers():
    """No module imports from a higher layer (result display methods aside: next test)."""
    assert [str(i) for i in upward(IMPORTS) if not is_display(i)] == []


def test_result_display_methods_reach_plotting_through_the_mixin_only():
    """A result's .plot() and _repr_html_ import nothing above them: the one display link
    is raclab._plottable, which hands a result to plotting when it is drawn."""
    display = [i for i in upward(IMPORTS) if is_display(i)]
    assert [(i.importer, i.target) for i in display] == [("raclab._plottable", "raclab.plotting")]


def test_no_module_takes_private_names_of_another():
    """Private names of a public module are used by that module (or its package) only: the
    report, for one, reads the workflow through its public API."""
    assert [f"{i} {i.names}" for i in private_names(IMPORTS)] == []
