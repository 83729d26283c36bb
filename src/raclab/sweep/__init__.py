"""Sweeps over uncertainty extremes (spec section 17), at scale and without losing results.

* ``load_sweep`` / ``parse_sweep`` → ``SweepSpec`` — what to sweep (:mod:`.spec`);
* ``evaluate`` — one chunk of scenarios in, result rows out (:mod:`.targets`);
* ``ResultStore``, ``read_results`` — the resumable Parquet directory (:mod:`.store`);
* ``run_sweep`` → ``SweepRun`` — locally or on a Dask cluster (:mod:`.execute`);
* ``summarize`` → ``SweepSummary`` — worst cases, certificates, Pareto front (:mod:`.summary`).
"""

from .execute import DEFAULT_CHUNK_SIZE, SweepRun, run_sweep
from .spec import BENCHMARK_PARAMETERS, Axis, SweepSpec, load_sweep, parse_sweep
from .store import ResultStore, StoreWarning, read_results, stored_count
from .summary import SweepSummary, pareto_front, summarize
from .targets import evaluate

__all__ = ["Axis", "SweepSpec", "load_sweep", "parse_sweep", "BENCHMARK_PARAMETERS",
           "evaluate", "ResultStore", "StoreWarning", "read_results", "stored_count",
           "run_sweep", "SweepRun", "DEFAULT_CHUNK_SIZE", "summarize", "SweepSummary",
           "pareto_front"]
