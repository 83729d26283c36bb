"""Hypothesis runs the same examples every time (a suite that passes on one run passes on
the next); HYPOTHESIS_PROFILE=explore draws new ones, to hunt for failures."""

import hashlib
import os
import shutil
import sys
import time
from pathlib import Path


def _sources_hash() -> str:
    """The hash of raclab's sources .ci/run names its cache by (sha256 of the `sha256sum`
    lines of src/**/*.py in byte order)."""
    root = Path(__file__).resolve().parents[1]
    files = sorted(path.relative_to(root).as_posix() for path in (root / "src").rglob("*.py"))
    lines = "".join(f"{hashlib.sha256((root / name).read_bytes()).hexdigest()}  {name}\n"
                    for name in files)
    return hashlib.sha256(lines.encode()).hexdigest()[:16]


def _cache_by_sources() -> None:
    """numba's cache in a directory named by the sources' hash: numba keys a cached kernel
    by its own file only, so after an edit of a callee in another file a warm cache would
    run the old code. Set before numba is imported (it reads the variable then)."""
    sources = _sources_hash()
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given and Path(given).name == sources:  # already keyed (.ci/run)
        return
    base = Path(given) if given else Path.home() / ".cache" / "raclab-tests"
    os.environ["NUMBA_CACHE_DIR"] = str(base / sources)
    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
    if not given:  # our own directory: drop caches of sources unused for a day
        for old in base.glob("*"):
            try:
                if old.name != sources and time.time() - old.stat().st_mtime > 86_400:
                    shutil.rmtree(old, ignore_errors=True)
            except OSError:
                pass


_cache_by_sources()

import pytest  # noqa: E402  (after the cache is set)
from hypothesis import settings  # noqa: E402

settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


def kernel_signatures() -> dict:
    """name -> compiled signatures of every numba kernel of raclab loaded in this process."""
    import sys

    from numba.core.dispatcher import Dispatcher

    found = {}
    for module_name, module in list(sys.modules.items()):
        if module_name.startswith("raclab") and module is not None:
            for name, value in vars(module).items():
                if isinstance(value, Dispatcher) and value.signatures:
                    found[f"{module_name}.{name}"] = list(value.signatures)
    return found


def _arrays(signature) -> tuple:
    """The array arguments of a signature (dtype, dimensions, layout, read-only), and a
    marker for each scalar: numba compiles a callee once per literal constant or integer
    width it is called with from other kernels, which is not what this check is about."""
    from numba.core import types

    return tuple(str(t) if isinstance(t, types.Array) else "scalar" for t in signature)


def _doubled() -> dict:
    """The kernels of this process compiled for more than one set of array arguments."""
    return {name: [str(signature) for signature in s] for name, s in kernel_signatures().items()
            if len({_arrays(signature) for signature in s}) > 1}


def pytest_sessionfinish(session, exitstatus):
    """After the suite: each kernel was compiled for one set of array arguments only. A
    second is a second compile (30-85 s cold) for an array not normalised at the kernel
    boundary (a read-only view, a Fortran-ordered or broadcast array), and fails the run.
    Under pytest-xdist each worker hands its kernels to the controller, which decides."""
    doubled = _doubled()
    if hasattr(session.config, "workeroutput"):  # an xdist worker: report, do not decide
        session.config.workeroutput["doubled_kernels"] = doubled
        return
    doubled.update(getattr(session.config, "_doubled_kernels", {}))
    for name, signatures in sorted(doubled.items()):
        print(f"\nkernel {name} compiled for {len(signatures)} signatures:")
        for signature in signatures:
            print("   ", signature)
    if doubled and session.exitstatus == 0:
        session.exitstatus = 1


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """The xdist controller collects what each worker found (see pytest_sessionfinish)."""
    found = getattr(node.config, "_doubled_kernels", {})
    found.update(getattr(node, "workeroutput", {}).get("doubled_kernels", {}))
    node.config._doubled_kernels = found
