"""Hypothesis runs the same examples every time (a suite that passes on one run passes on
the next); HYPOTHESIS_PROFILE=explore draws new ones, to hunt for failures."""

import os

import pytest
from hypothesis import settings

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
