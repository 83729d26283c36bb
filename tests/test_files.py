"""Every file raclab writes is whole or untouched: a write that fails half way (a file size
limit, a full disk, an error of the writer, Ctrl-C) leaves the previous file as it was and
no temporary file beside it."""

from __future__ import annotations

import errno
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from raclab._files import replaced  # noqa: E402
from raclab.cli import main  # noqa: E402
from raclab.report import Report, write_report  # noqa: E402

PREVIOUS = b"the previous file, whole\n"
SATELLITE = Path(__file__).resolve().parents[1] / "examples" / "spinning_satellite.toml"


def _previous(path: Path) -> Path:
    path.write_bytes(PREVIOUS)
    return path


def _untouched(path: Path) -> bool:
    """The previous content, and nothing else in its directory."""
    return path.read_bytes() == PREVIOUS and sorted(path.parent.iterdir()) == [path]


@pytest.mark.parametrize("failure", [OSError(errno.ENOSPC, "No space left on device"),
                                     KeyboardInterrupt()], ids=["disk full", "Ctrl-C"])
def test_a_write_that_fails_half_way_keeps_the_previous_file(tmp_path, failure):
    target = _previous(tmp_path / "report.html")
    with pytest.raises(type(failure)):
        with replaced(target) as file:
            file.write(b"half of the new")
            raise failure
    assert _untouched(target)
    with replaced(target) as file:
        file.write(b"new")
    assert target.read_bytes() == b"new" and sorted(tmp_path.iterdir()) == [target]


def test_a_report_beyond_the_file_size_limit_keeps_the_previous_one(tmp_path):
    """`ulimit -f` (RLIMIT_FSIZE) cuts the write with EFBIG: a real failure, not a mock."""
    target = _previous(tmp_path / "run.html")
    script = ("import resource, sys\n"
              "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
              "from raclab.report import write_report\n"
              "try:\n"
              f"    write_report('<p>' + 'x' * 100000, {str(target)!r})\n"
              "except OSError as error:\n"
              "    sys.exit(f'refused: {error.strerror}')\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert done.stderr.strip() == "refused: File too large", done.stderr
    assert _untouched(target)


_INTERRUPTED = """
import os, signal, sys
from raclab import _interrupt
from raclab._files import replaced
_interrupt.install()
with replaced(sys.argv[1]) as file:
    file.write(b"half of the new")
    file.flush()
    os.kill(os.getpid(), signal.SIGINT)
    for _ in range(10 ** 8):  # the handler runs between bytecodes: it ends the process here
        pass
print("not interrupted")
"""


def test_ctrl_c_on_the_command_line_removes_the_temporary_file(tmp_path):
    """The command line's handler ends the process at once (it does not unwind): it removes
    the temporary file itself."""
    target = _previous(tmp_path / "run.html")
    done = subprocess.run([sys.executable, "-c", _INTERRUPTED, str(target)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 130 and done.stderr == "raclab: interrupted\n"
    assert _untouched(target)


def _failing_savefig(self, target, **kwargs):
    file = open(target, "wb") if isinstance(target, (str, Path)) else target
    file.write(b"\x89PNG half a figure")
    file.flush()
    raise OSError(errno.EFBIG, "File too large")


def _full_disk(descriptor):
    raise OSError(errno.ENOSPC, "No space left on device")


def _report() -> Report:
    figure = Figure()
    figure.add_subplot().plot([0, 1], [1, 0])
    report = Report("r", figure_format="png")
    report.section("s").figure(figure, "a caption", id="one")
    return report


@pytest.mark.parametrize("what", ["report", "png", "svg"])
def test_a_report_or_figure_that_cannot_be_flushed_keeps_the_previous_file(
        tmp_path, monkeypatch, what):
    """ENOSPC when the new content is flushed to disk: the rename never happens."""
    target = _previous(tmp_path / {"report": "run.html", "png": "one.png", "svg": "one.svg"}[what])
    report = _report()
    monkeypatch.setattr("raclab._files.os.fsync", _full_disk)
    with pytest.raises(OSError, match="No space left"):
        if what == "report":
            write_report(report, target)
        else:
            report.save_figures(tmp_path, formats=(what,))
    assert _untouched(target)


def test_a_figure_whose_writer_fails_half_way_keeps_the_previous_file(tmp_path, monkeypatch):
    target = _previous(tmp_path / "one.png")
    report = _report()
    monkeypatch.setattr(Figure, "savefig", _failing_savefig)
    with pytest.raises(OSError, match="File too large"):
        report.save_figures(tmp_path, formats=("png",))
    assert _untouched(target)


def test_mimo_plot_that_fails_half_way_is_one_line_and_keeps_the_previous_png(
        tmp_path, monkeypatch, capsys):
    target = _previous(tmp_path / "sv.png")
    monkeypatch.setattr(Figure, "savefig", _failing_savefig)
    assert main(["mimo", str(SATELLITE), "--plot", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--plot" in err and "File too large" in err
    assert _untouched(target)
