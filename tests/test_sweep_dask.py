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
from types import SimpleNamespace

import pandas
import pytest

distributed = pytest.importorskip("distributed")
import dask  # noqa: E402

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


def test_a_tls_scheduler_with_client_certificates(tmp_path, capsys):
    """`--scheduler tls://...` with `--tls-*` files reaches a TLS-only cluster and gives the
    local rows; the same cluster refuses a client without certificates in one line."""
    security = distributed.Security.temporary()  # PEM text, written out as a user's files
    files = {}
    for option, text in (("--tls-ca-file", security.tls_ca_file),
                         ("--tls-cert", security.tls_client_cert),
                         ("--tls-key", security.tls_client_key)):
        path = tmp_path / f"{option.strip('-')}.pem"
        path.write_text(text)
        files[option] = str(path)
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[base]\nt_final = 1.0\n'
                         '[axes.gamma]\nvalues = [2.0, 8.0, 30.0]\n')
    with distributed.LocalCluster(n_workers=1, processes=False, host="127.0.0.1",
                                  dashboard_address=None, security=security,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}
                                  ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        options = [item for pair in files.items() for item in pair]
        assert main(["sweep", str(spec_path), "--out", str(tmp_path / "tls"), "--scheduler",
                     address, "--chunk-size", "1", *options]) == 0
        with dask.config.set({"distributed.comm.timeouts.connect": "3s"}):
            plain = address.replace("tls://", "tcp://")
            assert main(["sweep", str(spec_path), "--out", str(tmp_path / "plain"),
                         "--scheduler", plain]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scheduler: expected a Dask scheduler this process can " \
        "reach" in err
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "local")]) == 0
    pandas.testing.assert_frame_equal(read_results(tmp_path / "tls")[0],
                                      read_results(tmp_path / "local")[0], check_exact=True)


def test_tls_options_without_a_tls_scheduler_are_refused(tmp_path, capsys):
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = [2.0]\n')
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "x"), "--tls-cert",
                 "c.pem"]) == 2
    assert "need a --scheduler tls://" in capsys.readouterr().err


def test_nothing_listening_is_one_line(tmp_path, capsys):
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = [2.0]\n')
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        assert main(["sweep", str(spec_path), "--out", str(tmp_path / "x"), "--scheduler",
                     f"tcp://127.0.0.1:{_free_port()}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "can reach" in err
    assert not (tmp_path / "x").exists()  # the cluster is reached before the store is made


def test_a_tls_scheduler_without_tls_files_is_one_line_and_makes_no_store(tmp_path, capsys):
    """Without --tls-* files nor Dask's TLS configuration, Dask raised a TypeError deep inside
    after the store was made; now one line naming the missing files, and no directory."""
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = [2.0]\n')
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "x"), "--scheduler",
                 f"tls://127.0.0.1:{_free_port()}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scheduler: expected TLS files for a tls:// address: " \
        "--tls-ca-file and --tls-cert" in err, err
    with dask.config.set({"distributed.comm.tls.ca-file": str(tmp_path / "missing.pem"),
                          "distributed.comm.tls.client.cert": str(tmp_path / "missing.pem")}):
        assert main(["sweep", str(spec_path), "--out", str(tmp_path / "x"), "--scheduler",
                     f"tls://127.0.0.1:{_free_port()}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "readable TLS files" in err and "No such file" in err, err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv", [["--dask-local", "10000"],
                                  ["--dask-local", "1", "--workers", "10000"]])
def test_a_local_cluster_beyond_the_cores_is_refused_before_it_starts(tmp_path, capsys, argv):
    """10,000 worker processes on a machine's few cores were accepted (and started)."""
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = [2.0]\n')
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "x"), *argv]) == 2
    err = capsys.readouterr().err
    cores = os.cpu_count()
    assert err.count("\n") == 1 and f"dask_local: expected at most {cores} worker process(es) " \
        f"× threads (--workers) on the {cores} core(s) of this machine, received " in err, err
    assert not (tmp_path / "x").exists()


def test_a_result_that_is_not_its_chunk_is_never_stored():
    """What a worker returns is checked against the chunk it was sent, before storing."""
    from raclab.errors import RaclabError
    from raclab.sweep import evaluate
    from raclab.sweep.execute import _checked_result

    spec = parse_sweep(SPEC)
    chunk = spec.scenarios().iloc[4:8]
    good = evaluate(spec, chunk)
    assert _checked_result(good, chunk) is good
    shifted = good.copy()
    shifted["scenario_id"] += 1
    bad_status = good.copy()
    bad_status.loc[0, "status"] = "fine"
    text = good.copy()
    text["rms_error"] = "x"
    for wrong, why in ((b"bytes", "not a DataFrame"), (good.iloc[:3], "rows"),
                       (shifted, "changed the column 'scenario_id'"),
                       (good.assign(gamma=good["gamma"] * 2), "changed the column 'gamma'"),
                       (bad_status, "status"), (text, "non-numeric column 'rms_error'")):
        with pytest.raises(RaclabError, match=why):
            _checked_result(wrong, chunk)


def test_a_cluster_that_loses_every_worker_is_one_line(tmp_path, capsys, monkeypatch):
    """When a task's every retry loses its worker Dask raises KilledWorker: one line, exit 2,
    and what was stored stays."""
    from raclab.sweep import execute

    def lost(spec, chunk, threads):
        raise distributed.KilledWorker("evaluate", SimpleNamespace(address="tcp://127.0.0.1:1"), 3)

    monkeypatch.setattr(execute, "_evaluate_task", lost)
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('benchmark = "actuator-poles"\n[axes.gamma]\nvalues = [2.0, 3.0]\n')
    with distributed.LocalCluster(n_workers=1, processes=False, host="127.0.0.1",
                                  protocol="tcp", dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster:
        code = main(["sweep", str(spec_path), "--out", str(tmp_path / "out"), "--scheduler",
                     cluster.scheduler_address])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "KilledWorker" in err and "rerun" in err
