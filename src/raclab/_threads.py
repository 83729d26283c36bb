"""Batched compiled kernels on every core, without numba's parallel lowering.

A kernel is a serial compiled loop over a range of batch members that releases the GIL
(``nogil=True``); :func:`run_in_parts` runs it over the batch in parts on a pool of threads,
as many as numba is set to use (``numba.set_num_threads``, ``--workers``). A
``parallel=True`` kernel would cost its parfor lowering at compile time (10-15 s cold for
the simulation's, as much again for the margins'), and its serial twin for small batches
a second compile; this does the same work on the same cores with one compile. Each
member's numbers are its own, so they do not depend on the parts (bit for bit).
"""

from __future__ import annotations

import threading

import numba

_POOL = None
_POOL_LOCK = threading.Lock()


def run_in_parts(kernel, size: int, *args, serial_below: int = 0) -> None:
    """``kernel(first, last, *args)`` over ``range(size)``, in parts on several threads
    (on the calling thread alone below ``serial_below`` members, where starting threads
    costs more than the work: milliseconds when the cores are busy). A few parts per thread
    keep the threads busy when some members end early (a divergence)."""
    global _POOL
    threads = 1 if size < serial_below else min(numba.get_num_threads(), size)
    if threads <= 1:
        kernel(0, size, *args)
        return
    with _POOL_LOCK:  # callers may be threads themselves (a sweep's chunks in flight)
        if _POOL is None:
            from concurrent.futures import ThreadPoolExecutor

            _POOL = ThreadPoolExecutor(max_workers=numba.config.NUMBA_NUM_THREADS,
                                       thread_name_prefix="raclab-kernel")
    parts = min(size, 4 * threads)
    bounds = [size * i // parts for i in range(parts + 1)]
    pending = iter(zip(bounds[:-1], bounds[1:]))  # shared: each thread takes the next part

    def worker():
        for first, last in pending:
            kernel(first, last, *args)

    for future in [_POOL.submit(worker) for _ in range(threads)]:
        future.result()
