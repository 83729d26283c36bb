"""Running a sweep into its result store: locally on every core, or on a Dask cluster.

The missing scenarios are cut into chunks of ``chunk_size`` rows. Locally two chunks are
in flight at a time (one's Python work overlaps the other's compiled kernels), each as
batched numba calls over ``workers`` threads, and they are stored in order. On Dask,
each chunk is a task (retried on another worker when its worker dies); the client writes
every finished chunk to the store as it arrives, so the cluster's workers need no access
to the output directory. Either way an interrupted sweep keeps every chunk written.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validate import integer
from .._values import ValueEquality
from ..errors import InvalidValueError, invalid_type, invalid_value
from ..status import RunStatus
from .spec import SweepSpec
from .store import ResultStore
from .targets import evaluate

__all__ = ["SweepRun", "run_sweep", "DEFAULT_CHUNK_SIZE"]

DEFAULT_CHUNK_SIZE = 1000
_DASK_RETRIES = 3


@dataclass(frozen=True, eq=False)
class SweepRun(ValueEquality):
    """What one call of :func:`run_sweep` did.

    Attributes
    ----------
    directory : pathlib.Path
        The result directory.
    scenario_count : int
        Scenarios in the sweep.
    already_done : int
        Scenarios found stored when the call began (a resumed run).
    computed : int
        Scenarios this call computed and stored.
    chunks_written : int
        Chunks this call wrote.
    wall_time_s : float
        The call's wall-clock time in seconds.
    backend : str
        Where it ran: ``"local"``, ``"dask <scheduler address>"`` or
        ``"dask LocalCluster(<workers>)"``.
    """

    directory: Path
    scenario_count: int
    already_done: int
    computed: int
    chunks_written: int
    wall_time_s: float
    backend: str

    @property
    def complete(self) -> bool:
        return self.already_done + self.computed == self.scenario_count

    def to_dict(self) -> dict:
        out = dict(self.__dict__)
        out["directory"] = str(self.directory)
        out["complete"] = self.complete
        return out


def run_sweep(spec: SweepSpec, out, *, workers: int | None = None,
              chunk_size: int = DEFAULT_CHUNK_SIZE, scheduler: str | None = None,
              dask_local: int | None = None, security=None,
              progress: bool | None = None) -> SweepRun:
    """Run every scenario of ``spec`` not yet in the store ``out``; resume where it stopped.

    Parameters
    ----------
    spec : SweepSpec
    out : path
        The result directory (created; refused if it holds another spec's results or
        another process is writing it).
    workers : int, optional
        Local threads of the compiled kernels (all cores by default). With ``dask_local``
        the number of numba threads of each Dask worker.
    chunk_size : int
        Scenarios per chunk: the unit of work, of progress and of what an interruption
        can lose.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port`` or ``tls://host:port``).
        Everyone who can reach it can run code in this process: see the trust model in
        docs/sweep.md.
    dask_local : int, optional
        Start an embedded Dask ``LocalCluster`` with this many worker processes, on
        127.0.0.1 only, without a dashboard, and with TLS on throw-away certificates so
        that no other process on the machine can join it.
    security : distributed.Security, optional
        TLS settings for ``scheduler`` (by default Dask's configuration, which a
        ``tls://`` address needs).
    progress : bool, optional
        Show a progress bar on stderr; by default only when stderr is a terminal.

    Returns
    -------
    SweepRun

    Raises
    ------
    InvalidValueError
        For bad arguments, a store that belongs to another sweep or is being written, a
        cluster that cannot be reached or loses every worker, or a result that is not the
        chunk it was asked for.
    """
    if not isinstance(spec, SweepSpec):
        raise invalid_type("spec", "a SweepSpec (raclab.sweep.load_sweep)", spec)
    for name, value in (("chunk_size", chunk_size), ("workers", workers),
                        ("dask_local", dask_local)):
        if value is not None:
            integer(name, value, 1, "an integer >= 1")
    if scheduler is not None and dask_local is not None:
        raise invalid_value("scheduler", "either a scheduler address or dask_local, not both",
                            scheduler)
    if scheduler is not None and (not isinstance(scheduler, str)
                                  or not scheduler.startswith(("tcp://", "tls://"))):
        raise invalid_value("scheduler", "an address tcp://HOST:PORT or tls://HOST:PORT",
                            scheduler)
    if security is not None and scheduler is None:
        raise invalid_value("security", "TLS settings only with a scheduler address", security)
    if dask_local is not None:
        _check_local_cluster(dask_local, workers)
    start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        # the cluster is reached before the store is made: one that cannot be leaves nothing
        dask = (None if scheduler is None and dask_local is None else
                stack.enter_context(_dask_client(scheduler, dask_local, workers, security)))
        store = stack.enter_context(ResultStore(out, spec))
        missing = store.missing()
        already = len(store.parameters) - len(missing)
        chunks = [missing.iloc[i:i + chunk_size] for i in range(0, len(missing), chunk_size)]
        bar = _Progress(len(missing), sys.stderr.isatty() if progress is None else progress)
        if dask is None:
            backend = "local"
            written = _run_local(spec, store, chunks, workers, bar)
        else:
            backend = f"dask {scheduler}" if scheduler else f"dask LocalCluster({dask_local})"
            written = _run_dask(spec, store, chunks, *dask, bar)
        bar.close()
    computed = sum(written)
    return SweepRun(directory=store.directory, scenario_count=len(store.parameters),
                    already_done=already, computed=computed, chunks_written=len(written),
                    wall_time_s=time.perf_counter() - start, backend=backend)


def _run_local(spec, store, chunks, workers, bar) -> list[int]:
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    import numba

    threads = numba.get_num_threads() if workers is None else min(
        workers, numba.config.NUMBA_NUM_THREADS)
    # Two chunks in flight (one on a single thread), the threads shared between them: one's
    # Python work (which holds the GIL) runs while the other's compiled kernels (which
    # release it) keep the cores busy, and no more kernel threads run than there are
    # cores. Each chunk's rows are its own, and they are stored in order, from this thread.
    in_flight = 1 if threads == 1 else 2
    per_chunk = max(1, threads // in_flight)
    written, pending = [], deque()
    # The objects alive now (modules, compiled kernels, the spec) stay out of the cyclic
    # collector's scans while the chunks run: its full passes over them cost 4% of a
    # scenario-file sweep. They return to it at the end.
    gc.freeze()

    def store_oldest():
        chunk, future = pending.popleft()
        store.write(future.result())
        written.append(len(chunk))
        bar.advance(len(chunk))

    with ThreadPoolExecutor(max_workers=in_flight, thread_name_prefix="raclab-chunk") as pool:
        try:
            for chunk in chunks:
                pending.append((chunk, pool.submit(_evaluate_task, spec, chunk, per_chunk)))
                if len(pending) == in_flight:
                    store_oldest()
            while pending:
                store_oldest()
        finally:
            for _, future in pending:  # an error or an interruption: start nothing more
                future.cancel()
            gc.unfreeze()
    return written


def _evaluate_task(spec, chunk, threads):
    """One chunk on ``threads`` numba threads (a Dask task: the worker's share of its
    machine's cores; numba's thread count is per calling thread)."""
    import numba

    if threads is not None:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    return evaluate(spec, chunk)


def _check_local_cluster(dask_local: int, workers: int | None) -> None:
    """An embedded cluster's processes × threads may not exceed the machine's cores: more
    only share them (each process costs its start-up and memory)."""
    cores = os.cpu_count() or 1
    threads = workers or 1
    if dask_local * threads > cores:
        raise invalid_value("dask_local", f"at most {cores} worker process(es) × threads "
                            f"(--workers) on the {cores} core(s) of this machine",
                            f"{dask_local} × {threads}")


@contextlib.contextmanager
def _dask_client(scheduler, dask_local, workers, security):
    """A connected client, and the numba threads of each task; the cluster an embedded
    one, started here and closed on leaving."""
    try:
        from distributed import Client, LocalCluster, Security
    except ImportError:
        raise invalid_value("dask", "dask.distributed installed (pip install 'raclab[dask]')",
                            "not installed") from None
    if scheduler is not None and scheduler.startswith("tls://"):
        _check_tls(scheduler, security or Security())
    with contextlib.ExitStack() as stack:
        try:
            if dask_local is not None:
                # one numba thread per worker unless told otherwise: the processes share
                # the cores
                threads = workers or 1
                _quiet_resource_tracker()
                import dask

                # Dask's HTTP servers (health, metrics) serve nothing, on a free loopback port
                with dask.config.set({"distributed.scheduler.http.routes": [],
                                      "distributed.worker.http.routes": []}):
                    cluster = stack.enter_context(LocalCluster(
                        n_workers=dask_local, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=None, security=Security.temporary(),
                        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                        env={"NUMBA_NUM_THREADS": str(threads)},
                        # the workers share our stderr: after a Ctrl-C (this process ends at
                        # once) they would log their lost connection there; their failures
                        # reach us as task errors (KilledWorker), not as log lines
                        silence_logs=logging.CRITICAL))
                address, security = cluster, cluster.security
            else:
                threads, address = workers, scheduler
            client = Client(address, security=security)
        except Exception as error:
            # nothing listening, refused, TLS refused, a cluster that did not start
            if not isinstance(error, (OSError, TimeoutError)) and \
                    type(error).__module__.split(".")[0] != "distributed":
                raise
            raise invalid_value("scheduler", "a Dask scheduler this process can reach",
                                f"{scheduler or 'the local cluster'}: {_first_line(error)}"
                                ) from None
        with client:
            yield client, threads


def _check_tls(scheduler: str, security) -> None:
    """A tls:// address needs a client certificate and a CA (given, or in Dask's
    configuration): without them Dask fails deep inside with a TypeError."""
    try:
        context = security.get_connection_args("client")["ssl_context"]
    except OSError as error:  # a configured file that is missing or unreadable
        raise invalid_value("scheduler", "readable TLS files for a tls:// address (Dask's "
                            "distributed.comm.tls configuration)",
                            f"{scheduler}: {error.strerror or _first_line(error)}") from None
    if context is None:
        raise invalid_value("scheduler", "TLS files for a tls:// address: --tls-ca-file and "
                            "--tls-cert (or Dask's distributed.comm.tls configuration)",
                            scheduler)


def _run_dask(spec, store, chunks, client, threads, bar) -> list[int]:
    from distributed import as_completed

    written = []
    try:
        spec_future = client.scatter(spec, broadcast=True)
        futures = {client.submit(_evaluate_task, spec_future, chunk, threads,
                                 retries=_DASK_RETRIES, pure=False): chunk
                   for chunk in chunks}
        for future in as_completed(futures):
            chunk = futures[future]
            store.write(_checked_result(future.result(), chunk))
            written.append(len(chunk))
            bar.advance(len(chunk))
    except Exception as error:
        if type(error).__module__.split(".")[0] != "distributed":
            raise
        # KilledWorker (every retry's worker died), a lost scheduler, a cancelled task
        raise InvalidValueError(
            f"scheduler: expected a Dask cluster that runs the sweep's tasks, received "
            f"{type(error).__name__}: {_first_line(error)}; the chunks finished so far are "
            "stored, rerun to resume") from None
    return written


def _quiet_resource_tracker() -> None:
    """After a Ctrl-C (the process ends at once, see raclab._interrupt) multiprocessing's
    resource tracker removes the cluster's semaphores and warns about each on our stderr;
    the cleanup is the point, the warning is noise. The tracker takes this environment."""
    quiet = "ignore::UserWarning:multiprocessing.resource_tracker"
    current = os.environ.get("PYTHONWARNINGS", "")
    if quiet not in current:
        os.environ["PYTHONWARNINGS"] = f"{current},{quiet}" if current else quiet


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def _checked_result(result, chunk):
    """The result of a Dask task, if it is the chunk that was asked for.

    A worker is another process, maybe another machine: before its rows are stored, they
    must be a DataFrame with one row per scenario of the chunk, the chunk's ids and
    parameter values exactly, a known status and numeric figures."""
    import pandas

    def refuse(why):
        raise invalid_value("scheduler", "workers that return the chunks they are sent",
                            f"a result for scenarios {int(chunk['scenario_id'].iloc[0])}.."
                            f"{int(chunk['scenario_id'].iloc[-1])} that {why}")

    if not isinstance(result, pandas.DataFrame):
        refuse(f"is a {type(result).__name__}, not a DataFrame")
    if len(result) != len(chunk) or list(result.columns[:chunk.shape[1]]) != list(chunk.columns):
        refuse(f"has {len(result)} rows and columns {list(result.columns[:chunk.shape[1]])}")
    for name in chunk.columns:
        if not np.array_equal(result[name].to_numpy(), chunk[name].to_numpy(), equal_nan=True):
            refuse(f"changed the column {name!r}")
    if "status" not in result.columns or not result["status"].isin(tuple(RunStatus)).all():
        refuse("has a status other than 'ok' or 'diverged'")
    for name in result.columns[chunk.shape[1]:]:
        if name != "status" and result[name].dtype.kind not in "fiub":
            refuse(f"has a non-numeric column {name!r}")
    return result


class _Progress:
    """A one-line progress bar with rate and ETA on stderr, or nothing."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.done = total, enabled and total > 0, 0
        self.start = time.perf_counter()
        self._draw()

    def advance(self, count: int) -> None:
        self.done += count
        self._draw()

    def _draw(self) -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        rate = self.done / elapsed if elapsed > 0 and self.done else 0.0
        eta = (self.total - self.done) / rate if rate else math.inf
        width = 30
        filled = int(width * self.done / self.total)
        eta_text = f"{eta:5.0f} s" if math.isfinite(eta) else "    ? s"
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total}"
                         f" scenarios  {rate:8.0f}/s  ETA {eta_text}")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()
