"""Ctrl-C on the command line: one line on stderr and exit status 130, at any moment.

Python turns SIGINT into a ``KeyboardInterrupt`` raised at whatever bytecode the main
thread is running. Inside numba's dispatcher (its cache unpickler, a parallel launch) that
leaves numba's state broken: a ``SystemError`` traceback, or a segmentation fault at exit.
So the command line does not unwind: its handler prints the line and ends the process with
``os._exit``. Nothing is lost by that, by design of what raclab writes: every file (a sweep
chunk, the ledger line, a report) is written to a temporary name and renamed, or appended
as one whole line that a reader checks, so a file is either whole or ignored. The handler
removes the temporary file being written; those of a writer killed otherwise (``kill -9``)
are removed by the next writer of a sweep store. Dask worker processes started by the
command watch their parent and exit with it.

The handler runs in the main thread between bytecodes: inside one compiled kernel call it
waits for the call to return (a block of simulation steps, a chunk of a sweep).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys

_notes: list = []  # callables that say what was kept, innermost last
_deferring = 0  # depth of the blocks an interruption waits for
_pending = False  # an interruption came inside one
_temporaries: set = set()  # files being written, removed by an interruption


def install() -> None:
    """Make SIGINT end the process with one line and status 130 (the command line only)."""
    signal.signal(signal.SIGINT, _exit)


@contextlib.contextmanager
def note(say):
    """While inside, an interruption also prints ``say()`` (e.g. how much a sweep stored)."""
    _notes.append(say)
    try:
        yield
    finally:
        _notes.remove(say)


@contextlib.contextmanager
def deferred():
    """While inside, an interruption waits for the block to end, then exits: for steps that
    go together (a chunk renamed into place and its ledger line), so that an interrupted
    store reads clean, not only repairably."""
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        if not _deferring and _pending:
            _exit(signal.SIGINT, None)


@contextlib.contextmanager
def removed_if_interrupted(path):
    """While inside, an interruption removes the file ``path`` (a temporary file being
    written) before the process ends."""
    _temporaries.add(os.fspath(path))
    try:
        yield
    finally:
        _temporaries.discard(os.fspath(path))


def finish(status: int) -> None:
    """End the process with ``status`` now, output flushed: Python's own shutdown (numba's
    and llvmlite's teardown) runs with SIGINT back at its default, where a Ctrl-C would end
    the process without a word; nothing raclab writes needs it."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(status)


def _exit(signum, frame) -> None:
    global _pending
    if _deferring:
        _pending = True
        return
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C while the line is written
    text = "raclab: interrupted"
    if _notes:
        try:
            text += f": {_notes[-1]()}"
        except Exception:  # the note is a courtesy; the exit must happen
            pass
    for path in list(_temporaries):
        with contextlib.suppress(OSError):
            os.unlink(path)
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    prefix = "\n" if sys.stderr is not None and sys.stderr.isatty() else ""
    with contextlib.suppress(OSError):
        os.write(2, f"{prefix}{text}\n".encode())
    os._exit(130)
