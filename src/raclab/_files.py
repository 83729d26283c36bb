"""Writing a file whole or not at all: a temporary file beside it, renamed over it.

Every file raclab writes (a report, a figure, a sweep's manifest) goes through
:func:`replaced`, so a write that fails half way (a full disk, a file size limit, an error
of the writer, Ctrl-C) leaves the previous file as it was and no temporary file behind.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from pathlib import Path

from . import _interrupt

__all__ = ["replaced", "TEMPORARY_PREFIX"]

#: The name of every temporary file raclab writes starts with this (hidden, and what a
#: sweep store removes when a killed writer left one).
TEMPORARY_PREFIX = ".tmp-"


@contextlib.contextmanager
def replaced(path):
    """A binary file to write ``path``'s new content to; it replaces ``path`` when the block
    ends without an error (flushed to disk first), and is removed otherwise.

    The temporary file is created beside ``path`` (same directory, so the rename is atomic)
    without following a link; an interruption of the command line removes it too
    (:func:`raclab._interrupt.removed_if_interrupted`).
    """
    path = Path(path)
    temporary = path.parent / f"{TEMPORARY_PREFIX}{uuid.uuid4().hex}"
    with _interrupt.removed_if_interrupted(temporary):
        try:
            with open(temporary, "xb") as file:
                yield file
                file.flush()
                os.fsync(file.fileno())
            os.replace(temporary, path)
        except BaseException:
            temporary.unlink(missing_ok=True)
            raise
