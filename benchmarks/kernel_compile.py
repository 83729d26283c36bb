"""First-call time of a large loop's kernel, compiles included, against the same kernel with
its stage inlined in the step loop (the engine's choice for small stages) in the same run.

The loop: 3 states, 3 inputs, every law modification, a lag + delay, a mode and a
state-space block on the channels, saturation and rate limits, sensor lags and modes, every
library regressor term (the covering structure of tests/test_engine_reference.py). Each
figure is one fresh process with an empty numba cache: CPU seconds of the whole process for
a 0.5 s Euler run, then the same run again with the cache it filled (what is left once
compiled). RK4 with the stage inlined (four copies) takes minutes: ``--rk4`` adds it.

Run: python benchmarks/kernel_compile.py [--rk4]
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import sys, warnings
sys.path.insert(0, {tests!r})
warnings.simplefilter("ignore")
from raclab import _engine
from raclab.simulate import simulate
from test_engine_reference import multi_input_everything
if {inline}:
    _engine._INLINED_STAGE_LINES = 10 ** 9  # every stage inlined
simulate(multi_input_everything(0), t_final=0.5, dt=1e-3, method={method!r})
"""


def cpu_seconds(inline: bool, method: str, cache: str) -> float:
    """CPU time of a fresh process running the loop once (its children's rusage)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    code = CHILD.format(tests=str(ROOT / "tests"), inline=inline, method=method)
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT,
                   env=dict(os.environ, NUMBA_CACHE_DIR=cache))
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    methods = ["euler"] + (["rk4"] if "--rk4" in sys.argv else [])
    for method in methods:
        figures = {}
        for inline in (True, False):
            with tempfile.TemporaryDirectory() as cache:
                figures[inline] = (cpu_seconds(inline, method, cache),
                                   cpu_seconds(inline, method, cache))
        (cold_in, warm_in), (cold, warm) = figures[True], figures[False]
        print(f"{method}: stage inlined {cold_in:.1f} s cold, {warm_in:.1f} s warm; "
              f"the engine's choice (not inlined) {cold:.1f} s cold, {warm:.1f} s warm")
        print(f"  first call, compiles included: {cold / cold_in:.2f}x the inlined kernel's")


if __name__ == "__main__":
    main()
