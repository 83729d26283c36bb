"""The sweep store keeps its word: one writer, verified chunks, no row counted twice.

Each test damages a finished store as a crash, a disk or a careless user would and checks
that readers count only what the ledger vouches for, say which chunks they left out, and
that the next run recomputes exactly those scenarios (the result equals an untouched run).
"""

from __future__ import annotations

import errno
import shutil
import subprocess
import sys
import warnings

import pandas
import pytest

from raclab.cli import main
from raclab.errors import RaclabError
from raclab.sweep import (ResultStore, StoreWarning, parse_sweep, read_results, run_sweep,
                          stored_count, summarize)
from raclab.sweep.store import LEDGER

SMALL = {"benchmark": "actuator-poles", "base": {"t_final": 1.0},
         "axes": {"gamma": {"range": [1.0, 60.0], "samples": 60}}, "sampling": {"seed": 3}}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An untouched store of SMALL in 6 chunks of 10, and its rows."""
    out = tmp_path_factory.mktemp("reference") / "out"
    run_sweep(parse_sweep(SMALL), out, chunk_size=10)
    return out, read_results(out)[0]


def _copy(reference, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(reference[0], out)
    return out


def _chunks(out):
    return sorted(out.glob("chunk-*.parquet"))


def _read_warning(out):
    with pytest.warns(StoreWarning) as caught:
        frame, _ = read_results(out)
    return frame, " ".join(str(w.message) for w in caught)


def _resume_equals_reference(out, reference, recomputed):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StoreWarning)
        run = run_sweep(parse_sweep(SMALL), out, chunk_size=7)
    assert run.computed == recomputed and run.complete
    with warnings.catch_warnings():
        warnings.simplefilter("error", StoreWarning)  # nothing left to complain about
        frame, _ = read_results(out)
    pandas.testing.assert_frame_equal(frame, reference[1], check_exact=True)


@pytest.mark.parametrize("damage", ["overwrite", "truncate", "junk", "empty"])
def test_a_damaged_chunk_is_not_counted_and_is_recomputed(reference, tmp_path, damage):
    """A 14-byte overwrite inside a chunk (it may still parse, with other ids), a truncated,
    junk or empty file: the checksum catches the first, the size the ledger records the
    others; summary counts the other 50 rows, and resume computes those 10 scenarios again
    and keeps the damaged file aside."""
    out = _copy(reference, tmp_path)
    victim = _chunks(out)[2]
    data = bytearray(victim.read_bytes())
    if damage == "overwrite":
        data[200:214] = b"\x07" * 14
    victim.write_bytes({"overwrite": bytes(data), "truncate": bytes(data[:len(data) // 2]),
                        "junk": b"not a parquet file", "empty": b""}[damage])
    frame, message = _read_warning(out)
    assert len(frame) == 50 and frame["scenario_id"].is_unique
    assert victim.name in message
    assert ("checksum mismatch" if damage == "overwrite" else "size other than the ledger's") \
        in message
    assert summarize_quietly(out).stored == 50
    _resume_equals_reference(out, reference, 10)
    assert len(list((out / "_rejected").iterdir())) == 1


def summarize_quietly(out):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StoreWarning)
        return summarize(out)


def test_a_copied_or_foreign_chunk_is_never_counted(reference, tmp_path):
    """A chunk copied under another name, or one from another sweep, is not in the ledger:
    "7000 of 6000" cannot happen."""
    out = _copy(reference, tmp_path)
    shutil.copy(_chunks(out)[0], out / "chunk-000000000-000000009-copy.parquet")
    other = tmp_path / "other"
    run_sweep(parse_sweep({**SMALL, "base": {"t_final": 0.5}}), other, chunk_size=60)
    shutil.copy(_chunks(other)[0], out / "chunk-000000100-000000159.parquet")
    frame, message = _read_warning(out)
    assert len(frame) == 60 and frame["scenario_id"].is_unique
    assert message.count("not in the ledger") == 2
    _resume_equals_reference(out, reference, 0)


def test_a_tampered_ledger_cannot_count_a_row_twice(reference, tmp_path):
    """A ledger line naming a second file with the same ids (a copy, its checksum correct):
    the second is refused as ids stored twice."""
    out = _copy(reference, tmp_path)
    first = _chunks(out)[0]
    twin = out / "chunk-000000000-000000009-twin.parquet"
    shutil.copy(first, twin)
    ledger = out / LEDGER
    line = ledger.read_text().splitlines()[0].replace(first.name, twin.name)
    with open(ledger, "a") as file:
        file.write(line + "\n")
    frame, message = _read_warning(out)
    assert len(frame) == 60 and frame["scenario_id"].is_unique
    assert "stored twice" in message
    _resume_equals_reference(out, reference, 0)


def test_a_torn_ledger_line_costs_only_its_chunk(reference, tmp_path):
    """A writer killed inside its ledger append leaves half a line: that chunk is not counted
    (its file is "not in the ledger") and the next append starts on a clean line."""
    out = _copy(reference, tmp_path)
    ledger = out / LEDGER
    data = ledger.read_bytes()
    ledger.write_bytes(data[:-30])
    frame, message = _read_warning(out)
    assert len(frame) == 50 and "not in the ledger" in message
    assert stored_count(out) == 50
    _resume_equals_reference(out, reference, 10)


def test_a_second_writer_is_refused_in_one_line(reference, tmp_path):
    """The store's lock: while one process writes DIR, a second `raclab sweep` into it exits 2
    with one line; the lock goes with its holder."""
    out = _copy(reference, tmp_path)
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 1.0\n'
                         '[axes.gamma]\nrange = [1.0, 60.0]\nsamples = 60\n[sampling]\nseed = 3\n')
    holder = ResultStore(out, parse_sweep(SMALL))
    try:
        second = subprocess.run([sys.executable, "-m", "raclab", "sweep", str(spec_path), "--out",
                                 str(out), "--chunk-size", "5"], capture_output=True, text=True)
        assert second.returncode == 2
        assert second.stderr.count("\n") == 1
        assert "another raclab sweep is writing this directory" in second.stderr
    finally:
        holder.close()
    assert main(["sweep", str(spec_path), "--out", str(out)]) == 0
    assert stored_count(out) == 60


def test_an_old_format_store_is_refused_clearly(reference, tmp_path):
    out = _copy(reference, tmp_path)
    manifest = out / "_manifest.json"
    for old in ("raclab-sweep/1", "raclab-sweep/2"):
        manifest.write_text(manifest.read_text().replace("raclab-sweep/3", old))
        with pytest.raises(RaclabError, match="older raclab"):
            read_results(out)


def test_a_full_disk_is_one_line_and_keeps_the_store(reference, tmp_path, monkeypatch, capsys):
    """ENOSPC while a chunk is written: one line, exit 2, no temporary file left, and the
    store resumes to the reference rows."""
    out = _copy(reference, tmp_path)
    victim = _chunks(out)[-1]
    victim.unlink()
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 1.0\n'
                         '[axes.gamma]\nrange = [1.0, 60.0]\nsamples = 60\n[sampling]\nseed = 3\n')

    def full(self, path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(pandas.DataFrame, "to_parquet", full)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StoreWarning)
        assert main(["sweep", str(spec_path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err
    assert not list(out.glob(".tmp-*"))
    monkeypatch.undo()
    _resume_equals_reference(out, reference, 10)


@pytest.mark.parametrize("where", ["under-a-file", "empty", "proc"])
def test_an_impossible_out_is_one_line(tmp_path, capsys, where):
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = [1.0]\n')
    (tmp_path / "file").write_text("x")
    out = {"under-a-file": str(tmp_path / "file" / "out"), "empty": "",
           "proc": "/proc/raclab-out"}[where]
    assert main(["sweep", str(spec_path), "--out", out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("raclab: error: ")


@pytest.fixture
def small_disk(tmp_path):
    """A 200 KiB tmpfs where the machine lets the tests mount one (root in a container that
    allows it); else the test skips and the simulated ENOSPC above stands in."""
    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mount)],
                          capture_output=True)
    if made.returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    yield mount
    subprocess.run(["umount", str(mount)], capture_output=True)


def test_a_really_full_disk_is_one_line_and_the_store_stays_readable(small_disk, tmp_path):
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 1.0\n'
                         '[axes.gamma]\nrange = [1.0, 60.0]\nsamples = 6000\n')
    out = small_disk / "out"
    full = subprocess.run([sys.executable, "-m", "raclab", "sweep", str(spec_path), "--out",
                           str(out), "--chunk-size", "500"], capture_output=True, text=True)
    assert full.returncode == 2 and full.stderr.count("\n") == 1
    assert "No space left on device" in full.stderr and "rerun to resume" in full.stderr
    assert not list(out.glob(".tmp-*"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", StoreWarning)
        frame, _ = read_results(out)
    assert 0 < len(frame) < 6000 and len(frame) == stored_count(out)


def test_an_unwritable_out_is_one_line(tmp_path, monkeypatch, capsys):
    """Permission denied (tested by refusing mkdir, as root passes every permission check)."""
    from pathlib import Path

    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = [1.0]\n')

    def refused(self, *args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "mkdir", refused)
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "ro" / "out")]) == 2
    err = capsys.readouterr().err
    assert err == f"raclab: error: {tmp_path / 'ro' / 'out'}: Permission denied\n"


def test_dask_options_without_distributed_are_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = [1.0]\n')
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "out"), "--dask-local",
                 "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'raclab[dask]'" in err


# -- links and special files: the store never follows one, nor reads one ---------------------
SPEC_TEXT = ('benchmark = "actuator-poles"\n[base]\nt_final = 1.0\n'
             '[axes.gamma]\nrange = [1.0, 60.0]\nsamples = 60\n[sampling]\nseed = 3\n')


def _sweep_into(out, tmp_path, capsys):
    """`raclab sweep SPEC --out out` in-process: exit status and stderr."""
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC_TEXT)
    code = main(["sweep", str(spec_path), "--out", str(out)])
    return code, capsys.readouterr().err


def _summary_of(out, capsys):
    code = main(["sweep", "summary", str(out)])
    return code, capsys.readouterr().err


def _refused(code, err, path, what, expected="a regular file"):
    assert code == 2 and err.count("\n") == 1, err
    assert f"{path}: expected {expected}, received {what}" in err, err


def test_a_lock_linked_to_a_file_outside_the_store_leaves_that_file_untouched(
        reference, tmp_path, capsys):
    """`ln -s ~/victim.txt DIR/_lock` then `raclab sweep ... --out DIR`: once the victim was
    truncated to the writer's pid (exit 0); now one line, exit 2, the victim as it was."""
    out = _copy(reference, tmp_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (out / "_lock").unlink()
    (out / "_lock").symlink_to(victim)
    code, err = _sweep_into(out, tmp_path, capsys)
    _refused(code, err, out / "_lock", "a symbolic link")
    assert victim.read_text() == "precious\n"


def test_a_ledger_linked_outside_the_store_is_refused_and_its_target_kept(
        reference, tmp_path, capsys):
    """A torn last line in the link's target was cut by the repair; now nothing is written."""
    out = _copy(reference, tmp_path)
    outside = tmp_path / "outside.jsonl"
    outside.write_bytes((out / LEDGER).read_bytes() + b'{"file": "torn')
    before = outside.read_bytes()
    (out / LEDGER).unlink()
    (out / LEDGER).symlink_to(outside)
    code, err = _sweep_into(out, tmp_path, capsys)
    _refused(code, err, out / LEDGER, "a symbolic link")
    assert outside.read_bytes() == before
    _refused(*_summary_of(out, capsys), out / LEDGER, "a symbolic link")


def test_a_rejected_directory_linked_outside_the_store_moves_nothing_out(
        reference, tmp_path, capsys):
    out = _copy(reference, tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "_rejected").symlink_to(elsewhere)
    damaged = _chunks(out)[1]
    damaged.write_bytes(b"junk")
    code, err = _sweep_into(out, tmp_path, capsys)
    _refused(code, err, out / "_rejected", "a symbolic link", "a directory")
    assert list(elsewhere.iterdir()) == [] and damaged.read_bytes() == b"junk"


@pytest.mark.parametrize("kind", ["link to /dev/zero", "link inside the store", "directory"])
def test_a_chunk_that_is_not_a_regular_file_is_refused_unread(reference, tmp_path, capsys, kind):
    """A chunk linked to /dev/zero was read until memory ran out; a link to another chunk of
    the store, or a directory, is refused the same way."""
    out = _copy(reference, tmp_path)
    chunk = _chunks(out)[3]
    chunk.unlink()
    if kind == "directory":
        chunk.mkdir()
    else:
        chunk.symlink_to("/dev/zero" if kind == "link to /dev/zero" else _chunks(out)[0])
    what = "a directory" if kind == "directory" else "a symbolic link"
    _refused(*_summary_of(out, capsys), chunk, what)
    _refused(*_sweep_into(out, tmp_path, capsys), chunk, what)


def test_a_chunk_that_is_a_fifo_is_refused_without_waiting(reference, tmp_path, capsys):
    """A FIFO made `sweep summary` wait forever for a writer; now one line at once."""
    import os
    import threading

    out = _copy(reference, tmp_path)
    chunk = _chunks(out)[0]
    chunk.unlink()
    os.mkfifo(chunk)
    done = {}
    reader = threading.Thread(target=lambda: done.setdefault("code", main(
        ["sweep", "summary", str(out)])), daemon=True)
    reader.start()
    reader.join(timeout=60)
    if reader.is_alive():  # release the blocked reader before failing
        os.close(os.open(chunk, os.O_WRONLY | os.O_NONBLOCK))
        reader.join()
        pytest.fail("sweep summary blocked on a FIFO")
    _refused(done["code"], capsys.readouterr().err, chunk, "a FIFO")


def test_a_chunk_larger_than_its_ledger_line_says_is_not_read(reference, tmp_path):
    """A chunk grown to 1 TB (a sparse file): its size differs from the ledger's, so it is
    left out without a byte read, and recomputed."""
    out = _copy(reference, tmp_path)
    chunk = _chunks(out)[4]
    with open(chunk, "r+b") as file:
        file.truncate(10 ** 12)
    frame, message = _read_warning(out)
    assert len(frame) == 50 and f"{chunk.name} (size" in message
    _resume_equals_reference(out, reference, 10)


def test_the_summary_of_a_store_with_no_chunk_yet_is_a_summary(tmp_path, capsys):
    """A Ctrl-C before the first chunk leaves a manifest and no chunk: `sweep summary` said
    KeyError; it says 0 of N stored, and so does its report."""
    ResultStore(tmp_path / "out", parse_sweep(SMALL)).close()
    report = tmp_path / "summary.html"
    assert main(["sweep", "summary", str(tmp_path / "out"), "--report", str(report)]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "0 of 60 scenarios stored (unfinished" in out
    assert "worst cases (scenarios that ran to the end):\n  (none)" in out
    assert "0 of 60 scenarios stored" in report.read_text()
    assert summarize(tmp_path / "out").stored == 0


def test_a_lock_hard_linked_to_a_file_outside_the_store_leaves_that_file_untouched(
        reference, tmp_path, capsys):
    """A hard link is a regular file: the writer would truncate it to its pid, so a control
    file it writes is refused when another name shares it."""
    import os

    out = _copy(reference, tmp_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (out / "_lock").unlink()
    os.link(victim, out / "_lock")
    code, err = _sweep_into(out, tmp_path, capsys)
    assert code == 2 and err.count("\n") == 1 and "1 other hard link(s)" in err, err
    assert victim.read_text() == "precious\n"


def test_a_forged_ledger_line_with_a_negative_size_does_not_read_the_whole_chunk(
        reference, tmp_path):
    """A read is bounded by the size a ledger line records: a line whose size or row count
    is impossible is no line, and its chunk is not counted."""
    import json

    out = _copy(reference, tmp_path)
    lines = (out / LEDGER).read_text().splitlines()
    item = json.loads(lines[0])
    item["bytes"] = -1
    (out / LEDGER).write_text("\n".join([json.dumps(item), *lines[1:]]) + "\n")
    frame, message = _read_warning(out)
    assert len(frame) == 50 and f"{item['file']} (not in the ledger)" in message


@pytest.mark.parametrize("name", [LEDGER, "_manifest.json"])
def test_a_control_file_grown_beyond_its_role_is_refused_unread(reference, tmp_path, capsys,
                                                                name):
    """A ledger or manifest grown to 1 TB (a sparse file) was read into memory; now one line
    naming the file and the most it may hold."""
    out = _copy(reference, tmp_path)
    with open(out / name, "r+b") as file:
        file.truncate(10 ** 12)
    code, err = _summary_of(out, capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert f"{out / name}: expected at most" in err and "bytes, received more" in err
    code, err = _sweep_into(out, tmp_path, capsys)
    assert code == 2 and f"{out / name}: expected at most" in err
