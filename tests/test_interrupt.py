"""Ctrl-C at any moment: one line on stderr, exit status 130, and a store that stays whole.

Each command runs in a subprocess, as a user runs it, and gets SIGINT at many moments: while
Python imports numpy and numba, while numba loads or compiles kernels, inside a batched
kernel call, while a chunk is written. A command that finished first exits 0.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pandas
import pytest

from raclab.sweep import StoreWarning, evaluate, load_sweep, read_results, stored_count

EXAMPLES = Path(__file__).parents[1] / "examples"
# after the interpreter's own start-up (site import, ~0.1 s), which runs before any raclab
# code and is not raclab's to handle
MOMENTS = (0.2, 0.8, 2.0, 4.5)


def _interrupted(command, delay, until=None):
    """Run ``command`` and send SIGINT after ``delay`` s (or, with ``until``, once it holds:
    polled, so that the moment does not depend on how loaded the machine is)."""
    process = subprocess.Popen([sys.executable, "-m", "raclab", *command],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    deadline = time.monotonic() + 120
    while until is not None and not until() and process.poll() is None:
        assert time.monotonic() < deadline, "the condition to interrupt at never came"
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=300)
    return process.returncode, err


def _assert_one_line_130(code, err, delay):
    lines = err.splitlines()
    if code == 0:  # the command finished before the signal
        assert lines == [], (delay, err)
        return False
    assert code == 130, (delay, code, err)
    assert len(lines) == 1 and lines[0].startswith("raclab: interrupted"), (delay, err)
    return True


@pytest.mark.parametrize("route", ["kernel", "general engine"])
def test_a_sweep_interrupted_again_and_again_keeps_exactly_its_rows(tmp_path, route):
    """The same sweep command, interrupted at each moment and rerun: every interruption is
    one line and 130, the store verifies after each, and the rows it holds are, bit for bit,
    those of an uninterrupted evaluation of the same scenarios. The sweep is far larger than
    the moments can finish (2·10^4 or 4·10^4 scenarios): the test does not rely on a slow
    engine."""
    spec_path = tmp_path / "spec.toml"
    delay_axis = "[axes.delay_s]\nvalues = [0.0, 0.002]\n" if route == "general engine" else ""
    spec_path.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 3.0\n' + delay_axis
                         + '[axes.gamma]\nrange = [1.0, 30.0]\nsamples = 20000\n')
    out = tmp_path / "out"
    command = ["sweep", str(spec_path), "--out", str(out), "--chunk-size", "8"]
    caught = 0
    for i, delay in enumerate(MOMENTS):
        # the last interruption comes once this run has stored a chunk of its own
        before = stored_count(out) if out.exists() and (out / "_manifest.json").exists() else 0
        newer = (lambda: (out / "_manifest.json").exists() and stored_count(out) > before)
        code, err = _interrupted(command, delay, newer if i == len(MOMENTS) - 1 else None)
        caught += _assert_one_line_130(code, err, delay)
        if out.exists() and (out / "_manifest.json").exists():
            with warnings.catch_warnings():
                warnings.simplefilter("error", StoreWarning)
                frame, _ = read_results(out)
            assert frame["scenario_id"].is_unique and len(frame) == stored_count(out)
            if code == 130 and "stored in" in err:
                assert f": {len(frame)} of " in err
    assert caught == len(MOMENTS)
    assert len(frame) > 0, "some chunks should have been stored"
    spec = load_sweep(spec_path)
    scenarios = spec.scenarios()
    reference = evaluate(spec, scenarios[scenarios["scenario_id"].isin(frame["scenario_id"])])
    pandas.testing.assert_frame_equal(frame, reference, check_exact=True)


@pytest.mark.parametrize("command", [
    ["simulate", str(EXAMPLES / "rohrs_sinusoid.toml"), "--trajectory"],
    ["check", str(EXAMPLES / "mass_spring_damper.toml")],
    ["benchmark", "--trajectory"],
], ids=["simulate", "check", "benchmark"])
def test_every_command_exits_130_in_one_line(command):
    caught = 0
    for delay in (0.3, 1.0, 2.0):
        code, err = _interrupted(command, delay)
        caught += _assert_one_line_130(code, err, delay)
    assert caught >= 1


def test_a_dask_local_sweep_interrupted_is_one_line_and_leaves_no_process(tmp_path):
    """Ctrl-C while an embedded LocalCluster runs: one line (multiprocessing's resource
    tracker, which removes the cluster's semaphores, says nothing), and no worker lives on."""
    pytest.importorskip("distributed")
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 3.0\n'
                         "[axes.delay_s]\nvalues = [0.0, 0.002]\n"
                         '[axes.gamma]\nrange = [1.0, 30.0]\nsamples = 400\n')
    process = subprocess.Popen([sys.executable, "-m", "raclab", "sweep", str(spec_path), "--out",
                                str(tmp_path / "out"), "--chunk-size", "8", "--dask-local", "1"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    # the moment: the cluster's processes run and have stored a chunk (polled, not slept:
    # on a loaded machine a fixed wait came before the cluster did)
    deadline, children = time.monotonic() + 240, []
    while process.poll() is None and time.monotonic() < deadline:
        children = subprocess.run(["pgrep", "-P", str(process.pid)], capture_output=True,
                                  text=True).stdout.split()
        if children and list((tmp_path / "out").glob("chunk-*")):
            break
        time.sleep(0.1)
    assert process.poll() is None and children, "the cluster never started working"
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert _assert_one_line_130(process.returncode, err, "with the cluster working")
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(pid) for pid in children):
        time.sleep(0.2)
    assert not [pid for pid in children if _alive(pid)]


def _alive(pid: str) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in status  # a zombie has ended; only its parent's reaping is left


_DEFERRED = """
import os, signal, sys, time
from raclab import _interrupt
_interrupt.install()
with _interrupt.deferred():
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.2)  # the signal has been handled by now: it waits
    print("block finished", flush=True)
print("after the block", flush=True)
"""


def test_an_interruption_inside_a_deferred_block_waits_for_its_end():
    """A Ctrl-C between a chunk's rename and its ledger line waits for the line: the block
    finishes, then the process ends with the one line and 130 (nothing after the block)."""
    done = subprocess.run([sys.executable, "-c", _DEFERRED], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 130
    assert done.stdout.splitlines() == ["block finished"]
    assert done.stderr.splitlines() == ["raclab: interrupted"]
