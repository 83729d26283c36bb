"""Sweeps on a real Dask cluster: a scheduler and worker processes on loopback.

The cluster is started the way a user starts one (``dask scheduler`` and ``dask worker``
as separate processes); results must equal the local run bit for bit, also when a worker
dies in the middle of the sweep.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pandas
import pytest

distributed = pytest.importorskip("distributed")

from raclab.cli import main  # noqa: E402
from raclab.sweep import parse_sweep, read_results, run_sweep  # noqa: E402

SPEC = {"benchmark": "actuator-poles", "base": {"t_final": 2.0},
        "axes": {"tau1": {"values": [0.02, 0.1]}, "gamma": {"range": [1.0, 60.0], "samples": 30}},
        "sampling": {"seed": 9}}


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    """A scheduler and two single-threaded workers (each under its nanny) on 127.0.0.1."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    scheduler = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard"], env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nworkers", "2",
                                "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for process in (workers, scheduler):
            process.terminate()
        for process in (workers, scheduler):
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()


def test_dask_cluster_gives_the_local_results_bit_for_bit(cluster, tmp_path):
    """Chunks as tasks on a real scheduler and workers: the same rows as the local run."""
    spec = parse_sweep(SPEC)
    run_sweep(spec, tmp_path / "local", chunk_size=60)
    remote = run_sweep(spec, tmp_path / "dask", chunk_size=7, scheduler=cluster)
    assert remote.complete and remote.backend == f"dask {cluster}"
    local, _ = read_results(tmp_path / "local")
    on_dask, _ = read_results(tmp_path / "dask")
    pandas.testing.assert_frame_equal(local, on_dask, check_exact=True)


def test_a_worker_killed_mid_sweep_loses_nothing(cluster, tmp_path):
    """SIGKILL of a worker process: its chunk is retried elsewhere and the rows are complete."""
    # the general engine (delay axis) makes the chunks slow enough to kill a worker in one
    spec = parse_sweep({"benchmark": "actuator-poles", "base": {"t_final": 4.0},
                        "axes": {"delay_s": {"values": [0.0, 0.002]},
                                 "gamma": {"range": [1.0, 30.0], "samples": 24}}})
    out = tmp_path / "dask"
    outcome = {}
    thread = threading.Thread(target=lambda: outcome.setdefault(
        "run", run_sweep(spec, out, chunk_size=3, scheduler=cluster)))
    thread.start()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(out.glob("chunk-*.parquet")):
        time.sleep(0.02)
    with distributed.Client(cluster) as client:
        pids = client.run(os.getpid)  # worker address -> process id
    os.kill(next(iter(pids.values())), signal.SIGKILL)
    thread.join(timeout=300)
    assert outcome["run"].complete
    run_sweep(spec, tmp_path / "local", chunk_size=48)
    local, _ = read_results(tmp_path / "local")
    on_dask, _ = read_results(out)
    pandas.testing.assert_frame_equal(local, on_dask, check_exact=True)


def test_cli_dask_local_cluster(tmp_path, capsys):
    """`raclab sweep --dask-local 2` starts an embedded LocalCluster with the same results."""
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 2.0\n'
                         '[axes.gamma]\nvalues = [2.0, 8.0, 30.0, 60.0]\n')
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "d"), "--dask-local", "2",
                 "--chunk-size", "1"]) == 0
    assert "dask LocalCluster(2)" in capsys.readouterr()[0]
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "l")]) == 0
    a, _ = read_results(tmp_path / "d")
    b, _ = read_results(tmp_path / "l")
    pandas.testing.assert_frame_equal(a, b, check_exact=True)


def test_scheduler_and_dask_local_together_is_refused(capsys, tmp_path):
    """--scheduler and --dask-local exclude each other: one line, exit 2."""
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = [2.0]\n')
    code = main(["sweep", str(spec_path), "--out", str(tmp_path / "x"), "--dask-local", "1",
                 "--scheduler", "tcp://127.0.0.1:1"])
    assert code == 2 and "scheduler: expected either" in capsys.readouterr()[1]
