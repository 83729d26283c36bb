"""Running a sweep into its result store: locally on every core, or on a Dask cluster.

The missing scenarios are cut into chunks of ``chunk_size`` rows. Locally the chunks run
one after the other, each as one batched numba call over ``workers`` threads. On Dask,
each chunk is a task (retried on another worker when its worker dies); the client writes
every finished chunk to the store as it arrives, so the cluster's workers need no access
to the output directory. Either way an interrupted sweep keeps every chunk written.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import invalid_type, invalid_value
from .spec import SweepSpec
from .store import ResultStore
from .targets import evaluate

__all__ = ["SweepRun", "run_sweep", "DEFAULT_CHUNK_SIZE"]

DEFAULT_CHUNK_SIZE = 1000
_DASK_RETRIES = 3


@dataclass(frozen=True)
class SweepRun:
    """What one call of :func:`run_sweep` did."""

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
              dask_local: int | None = None, progress: bool | None = None) -> SweepRun:
    """Run every scenario of ``spec`` not yet in the store ``out``; resume where it stopped.

    Parameters
    ----------
    spec : SweepSpec
    out : path
        The result directory (created; refused if it holds another spec's results).
    workers : int, optional
        Local threads of the compiled kernels (all cores by default). With ``dask_local``
        the number of numba threads of each Dask worker.
    chunk_size : int
        Scenarios per chunk: the unit of work, of progress and of what an interruption
        can lose.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``).
    dask_local : int, optional
        Start an embedded Dask ``LocalCluster`` with this many worker processes.
    progress : bool, optional
        Show a progress bar on stderr; by default only when stderr is a terminal.
    """
    if not isinstance(spec, SweepSpec):
        raise invalid_type("spec", "a SweepSpec (raclab.sweep.load_sweep)", spec)
    for name, value in (("chunk_size", chunk_size), ("workers", workers),
                        ("dask_local", dask_local)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                  or value < 1):
            raise invalid_value(name, "an integer >= 1", value)
    if scheduler is not None and dask_local is not None:
        raise invalid_value("scheduler", "either a scheduler address or dask_local, not both",
                            scheduler)
    if scheduler is not None and (not isinstance(scheduler, str) or "://" not in scheduler):
        raise invalid_value("scheduler", "an address such as tcp://HOST:PORT", scheduler)
    start = time.perf_counter()
    store = ResultStore(out, spec)
    missing = store.missing()
    already = len(store.parameters) - len(missing)
    chunks = [missing.iloc[i:i + chunk_size] for i in range(0, len(missing), chunk_size)]
    bar = _Progress(len(missing), sys.stderr.isatty() if progress is None else progress)
    if scheduler is None and dask_local is None:
        backend = "local"
        written = _run_local(spec, store, chunks, workers, bar)
    else:
        backend = f"dask {scheduler}" if scheduler else f"dask LocalCluster({dask_local})"
        written = _run_dask(spec, store, chunks, scheduler, dask_local, workers, bar)
    bar.close()
    computed = sum(written)
    return SweepRun(directory=store.directory, scenario_count=len(store.parameters),
                    already_done=already, computed=computed, chunks_written=len(written),
                    wall_time_s=time.perf_counter() - start, backend=backend)


def _run_local(spec, store, chunks, workers, bar) -> list[int]:
    import numba

    previous = numba.get_num_threads()
    if workers is not None:
        numba.set_num_threads(min(workers, numba.config.NUMBA_NUM_THREADS))
    written = []
    try:
        for chunk in chunks:
            store.write(evaluate(spec, chunk))
            written.append(len(chunk))
            bar.advance(len(chunk))
    finally:
        numba.set_num_threads(previous)
    return written


def _evaluate_task(spec, chunk, threads):
    """A Dask task: one chunk, on the worker's share of its machine's cores."""
    import numba

    if threads is not None:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    return evaluate(spec, chunk)


def _run_dask(spec, store, chunks, scheduler, dask_local, workers, bar) -> list[int]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ImportError("a Dask sweep needs dask.distributed; install it with "
                          "pip install 'raclab[dask]'") from None
    cluster = None
    if dask_local is not None:
        # one numba thread per worker unless told otherwise: the processes share the cores
        threads = workers or 1
        cluster = LocalCluster(n_workers=dask_local, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=":0",  # any free port
                               env={"NUMBA_NUM_THREADS": str(threads)})
        address = cluster
    else:
        threads = workers
        address = scheduler
    written = []
    try:
        with Client(address) as client:
            spec_future = client.scatter(spec, broadcast=True)
            futures = {client.submit(_evaluate_task, spec_future, chunk, threads,
                                     retries=_DASK_RETRIES, pure=False): len(chunk)
                       for chunk in chunks}
            for future in as_completed(futures):
                store.write(future.result())
                written.append(futures[future])
                bar.advance(futures[future])
    finally:
        if cluster is not None:
            cluster.close()
    return written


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
