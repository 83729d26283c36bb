"""Reading TOML files: one reader for scenario and sweep files, one shape for its errors.

Every failure is an :class:`~raclab.errors.InvalidValueError` whose message starts with the
file's name: ``file: no such scenario file``, ``file: cannot read the sweep file (reason)``,
``file: invalid TOML at line L, column C: reason``. The CLI prints it as one line, so a
malformed file reads the same whichever command met it.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from .errors import InvalidValueError, invalid_type

__all__ = ["read_toml", "parse_toml"]

# tomllib ends its messages with the place: "reason (at line L, column C)" or, for a
# construct left open, "reason (at end of document)".
_AT_LINE = re.compile(r"^(.*) \(at line (\d+), column (\d+)\)$", re.S)
_AT_END = re.compile(r"^(.*) \(at end of document\)$", re.S)
#: The longest file read (a character device or a runaway generator would never end).
MAX_BYTES = 256 * 2 ** 20


def read_toml(path, what: str, max_bytes: int = MAX_BYTES) -> dict:
    """Read and parse the TOML file at ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        The file; its name, as given, starts every error message.
    what : str
        The kind of file, for the messages: ``"scenario"``, ``"sweep"``.
    max_bytes : int
        The longest file accepted; a longer one is refused without reading it further.

    Returns
    -------
    dict
        The file's top-level table.

    Raises
    ------
    InvalidTypeError
        ``path`` is not a path.
    InvalidValueError
        The file is missing, a directory or unreadable, longer than ``max_bytes``, is not
        UTF-8 text (the message gives the line), or is not valid TOML (see
        :func:`parse_toml`).
    """
    try:
        file = Path(path)
    except TypeError:
        raise invalid_type("path", f"a path to a .toml {what} file", path) from None
    label = str(path)
    try:
        with open(file, "rb") as handle:
            raw = handle.read(max_bytes + 1)
    except FileNotFoundError:
        raise InvalidValueError(f"{label}: no such {what} file") from None
    except IsADirectoryError:
        raise InvalidValueError(f"{label}: expected a {what} file (.toml), received a "
                                "directory") from None
    except OSError as error:
        raise InvalidValueError(f"{label}: cannot read the {what} file "
                                f"({error.strerror or error})") from None
    if len(raw) > max_bytes:
        raise InvalidValueError(f"{label}: expected a {what} file of at most {max_bytes:,} "
                                "bytes, received a longer one")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        line = raw[:error.start].count(b"\n") + 1
        raise InvalidValueError(f"{label}: invalid TOML at line {line}: the file is not "
                                "UTF-8 text") from None
    mapping = parse_toml(text, label)
    kind = file_kind(mapping)
    if kind is not None and kind != what:
        raise InvalidValueError(f"{label}: expected a {what} file, received a {kind} file "
                                f"(its command: {FILE_COMMANDS[kind]} {label})")
    return mapping


#: The command that reads each kind of file.
FILE_COMMANDS = {"scenario": "raclab simulate (or check)", "sweep": "raclab sweep",
                 "MIMO loop": "raclab mimo"}


def file_kind(mapping: dict) -> str | None:
    """The kind of raclab file a parsed TOML table is, by the sections only that kind has
    (None when none of them is there: the reader then names what is missing)."""
    keys = set(mapping)
    if keys & {"axes", "base", "sampling"}:
        return "sweep"
    controller = mapping.get("controller")
    if "analysis" in keys or (isinstance(controller, dict) and "K" in controller):
        return "MIMO loop"
    if keys & {"law", "reference_model", "simulation"}:
        return "scenario"
    return None


def parse_toml(text: str, label: str) -> dict:
    """Parse TOML text; ``label`` (the file name) starts every error message.

    Raises
    ------
    InvalidValueError
        ``label: invalid TOML at line L, column C: reason``; ``at line L (the end of the
        file)`` for a table or array left open; tables nested too deeply for tomllib are
        refused in one line too, rather than as a RecursionError.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise _located(label, str(error), text) from None
    except RecursionError:
        raise InvalidValueError(f"{label}: invalid TOML: tables or arrays nested too deeply "
                                "to read") from None


def _located(label: str, message: str, text: str) -> InvalidValueError:
    """tomllib's 'reason (at line L, column C)' as 'file: invalid TOML at line L, column C: reason'."""
    match = _AT_LINE.match(message)
    if match:
        reason, line, column = match.groups()
        return InvalidValueError(f"{label}: invalid TOML at line {line}, column {column}: {reason}")
    match = _AT_END.match(message)
    if match:
        line = max(len(text.splitlines()), 1)
        return InvalidValueError(f"{label}: invalid TOML at line {line} (the end of the file): "
                                 f"{match.group(1)}")
    return InvalidValueError(f"{label}: invalid TOML: {message}")
