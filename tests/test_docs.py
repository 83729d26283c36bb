"""The API reference: Sphinx builds docs/api from the docstrings with warnings as errors, and
every public function with two or more parameters documents them (numpydoc sections)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import time
from pathlib import Path

import pytest

import raclab

ROOT = Path(__file__).resolve().parents[1]


_SECTION = re.compile(r"^(Parameters|Attributes)\n-{3,}$", re.M)


# Sphinx's own extensions (napoleon, myst-parser) use APIs Sphinx has deprecated: not ours
@pytest.mark.filterwarnings("ignore::DeprecationWarning",
                            "ignore::PendingDeprecationWarning")
def test_api_reference_builds_without_warnings(tmp_path):
    """The Sphinx build of docs/api succeeds with -W and has a page per layer and the key
    entry points."""
    from sphinx.cmd.build import build_main

    warnings = tmp_path / "warnings.txt"
    start = time.perf_counter()
    status = build_main(["-W", "--keep-going", "-q", "-j", "1", "-b", "html",
                         "-w", str(warnings), "-d", str(tmp_path / "doctrees"),
                         str(ROOT / "docs" / "api"), str(tmp_path / "html")])
    seconds = time.perf_counter() - start
    assert status == 0, warnings.read_text()
    html = tmp_path / "html"
    index = (html / "index.html").read_text()
    for page in ("lti", "margins", "uncertainty", "loops", "laws", "signals", "simulate",
                 "frozen", "design", "lyapunov", "certificates", "workflow", "sweep",
                 "benchmarks", "plotting", "report", "config", "requirements", "status", "mimo",
                 "errors", "scenario", "sweep-files"):
        assert f'href="{page}.html"' in index, page
    for page, anchor in (("margins", "raclab.margins.loop_margins"),
                         ("simulate", "raclab.simulate.simulate"),
                         ("frozen", "raclab.frozen.frozen_trajectory"),
                         ("workflow", "raclab.workflow.flowchart.check"),
                         ("sweep", "raclab.sweep.execute.run_sweep")):
        assert f'id="{anchor}"' in (html / f"{page}.html").read_text(), anchor
    print(f"API reference built in {seconds:.1f} s")


def _public_modules() -> list[str]:
    """Every module without an underscore in its path, the shallowest first and the package
    root last: a name's public path is that of the first module that exports it."""
    names = [info.name for info in pkgutil.walk_packages(raclab.__path__, "raclab.")
             if not any(part.startswith("_") for part in info.name.split(".")[1:])]
    return sorted(names, key=lambda name: (name.count("."), name)) + ["raclab"]


def _exported(module) -> list[str]:
    """``__all__``, or else the public names the module defines itself."""
    if hasattr(module, "__all__"):
        return list(module.__all__)
    return [name for name, value in vars(module).items()
            if not name.startswith("_") and getattr(value, "__module__", None) == module.__name__]


def _methods(cls):
    """(name, function) of the public methods of ``cls``, inherited ones included."""
    for name in dir(cls):
        if name.startswith("_"):
            continue
        for owner in cls.__mro__:
            if name in vars(owner):
                value = vars(owner)[name]
                function = value.__func__ if isinstance(value, (staticmethod, classmethod)) else value
                if inspect.isfunction(function):
                    yield name, function
                break


def _parameter_count(obj) -> int:
    try:
        parameters = inspect.signature(obj).parameters
    except (TypeError, ValueError):  # a built-in's constructor (the exceptions)
        return 0
    return len([name for name in parameters if name not in ("self", "cls")])


def _documented(obj) -> bool:
    """A Parameters section (for a class: Parameters or Attributes, on it or its __init__)."""
    docs = [inspect.getdoc(obj) or ""]
    if inspect.isclass(obj):
        if "__init__" in vars(obj):
            docs.append(inspect.getdoc(vars(obj)["__init__"]) or "")
        return any(_SECTION.search(doc) for doc in docs)
    return any(match.group(1) == "Parameters" for match in _SECTION.finditer(docs[0]))


def public_callables() -> dict[str, object]:
    """Public path -> function, method or class, for everything the public API reaches."""
    found, seen = {}, set()

    def add(path, obj):
        if id(obj) not in seen:
            seen.add(id(obj))
            found[path] = obj

    for module_name in _public_modules():
        module = importlib.import_module(module_name)
        for name in _exported(module):
            obj = getattr(module, name)
            if inspect.ismodule(obj) or not callable(obj):
                continue
            path = f"{module_name}.{name}"
            add(path, obj)
            if inspect.isclass(obj):
                for method_name, function in _methods(obj):
                    add(f"{path}.{method_name}", function)
    return found


@pytest.fixture(scope="module")
def undocumented() -> set[str]:
    return {path for path, obj in public_callables().items()
            if _parameter_count(obj) >= 2 and not _documented(obj)}


def test_the_walk_reaches_the_public_api():
    """The walk finds the entry points, methods of public classes and inherited methods."""
    paths = public_callables()
    for path in ("raclab.margins.loop_margins", "raclab.simulate.simulate",
                 "raclab.frozen.frozen_trajectory", "raclab.workflow.check",
                 "raclab.sweep.run_sweep", "raclab.report.Report.section"):
        assert path in paths, path
    # .plot() of the results comes from a private mixin, reached through the public classes
    from raclab._plottable import Plottable

    assert any(obj is Plottable.plot for obj in paths.values())


def test_every_public_function_documents_its_parameters(undocumented):
    """No public function, method or class with two or more parameters lacks a Parameters
    section (classes: Parameters or Attributes)"""
    missing = sorted(undocumented)
    assert not missing, "no numpydoc Parameters section:\n" + "\n".join(missing)
