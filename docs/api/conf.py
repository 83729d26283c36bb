"""Sphinx configuration of raclab's API reference: autodoc reads the docstrings, napoleon
reads their numpydoc sections, myst-parser reads the Markdown guides in ``docs/``.

Build it with ``python3 -m sphinx -W --keep-going docs/api docs/api/_build`` (tests/test_docs.py
builds it the same way on every test run)."""

import re
import sys
from pathlib import Path

# the checkout's package, so that the reference shows these sources, installed or not
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))

from raclab._version import __version__  # noqa: E402

project = "raclab"
release = __version__
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]

autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the Parameters sections give the types, in the spec's words
napoleon_google_docstring = False  # numpydoc only: "Note:" in prose is not a section

html_theme = "alabaster"


# The docstrings write absolute values and norms as |x|, read as plain text by help();
# reStructuredText would take them for substitutions. Escape every bar outside inline
# literals and roles (``a | b``, :math:`|x|`), where it is already literal.
_LITERAL = re.compile(r"(``.*?``|:[a-z:]+:`[^`]*`)")


def _escape_bars(app, what, name, obj, options, lines):
    for i, line in enumerate(lines):
        parts = _LITERAL.split(line)
        parts[::2] = [part.replace("|", r"\|") for part in parts[::2]]
        lines[i] = "".join(parts)


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
