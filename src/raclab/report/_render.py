"""Figures rendered for a report: standalone SVG text (reproducible ids, no metadata),
inline ``<svg>`` elements with ids unique in the page, and PNG bytes."""

from __future__ import annotations

import io
import re


def save_metadata(fmt: str) -> dict:
    # no creator line or date: the file names no web address and is reproducible
    if fmt == "svg":
        return {"Creator": None, "Date": None, "Format": None, "Type": None}
    return {"Software": None}


def freeze_layout(figure) -> None:
    """Keep the axes where the layout engine put them at the first rendering.

    Constrained layout is recomputed at every draw and was most of a report's rendering
    time; the figure size does not change between the HTML and the saved files, so one
    layout serves them all.
    """
    if figure.get_layout_engine() is not None:
        figure.set_layout_engine("none")


def png_bytes(figure, dpi: int) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, metadata=save_metadata("png"))
    return buffer.getvalue()


_ID = re.compile(r'\bid="([^"]+)"')
_HREF = re.compile(r'((?:xlink:)?href)="#([^"]+)"')
_URL = re.compile(r"url\(#([^)]+)\)")


def svg_text(figure, salt: str) -> str:
    """The figure as a standalone SVG file's text (ids seeded by ``salt``: reproducible)."""
    import matplotlib

    buffer = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": salt}):
        figure.savefig(buffer, format="svg", metadata=save_metadata("svg"))
    return buffer.getvalue()


def inline_svg(text: str, prefix: str) -> str:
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
