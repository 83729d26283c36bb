"""raclab — robust adaptive control: MRAC loops joined to exact frozen-loop margins.

The public API, by layer:

* transfer functions — ``TransferFunction``, ``sensitivity``, ``complementary_sensitivity``
* exact frozen-loop analysis — ``loop_margins`` → ``LoopMargins`` / ``LoopMarginsBatch``,
  ``disk_margin`` → ``DiskMargin``, ``peak_gain``, ``is_hurwitz``
* MIMO frozen analysis — ``mimo_margins`` → ``MimoMargins`` (``raclab.mimo``: loop-at-a-time
  and multiloop disk margins, σ_max peaks, closed-loop stability)
* uncertainty — ``neglected_poles``, ``neglected_delay``, ``multiplicative_error``,
  ``additive_error``, ``first_order_weight``, ``small_gain_index`` → ``SmallGainIndex``
* adaptive loops — ``raclab.loops``, ``raclab.laws``, ``raclab.signals``,
  ``raclab.simulate.simulate`` → ``SimResult``, ``frozen_trajectory`` → ``FrozenTrajectory``, ``raclab.config`` (TOML)
* multi-input loops — ``raclab.loops.MultiInputLoop`` (MRAC with m inputs, on the state or
  on an observer of p outputs, simulated by the same engine), ``frozen_mimo_trajectory`` →
  ``MimoFrozenTrajectory``
* certificates and design — ``ultimate_bound`` → ``UltimateBound`` (spec section 7),
  ``raclab.design`` (frozen families, projection bounds), ``raclab.certificates`` (common
  Lyapunov function, slow variation, bandwidth separation), ``raclab.workflow.check`` (the
  spec's section-10 workflow as one verdict)
* benchmarks — ``raclab.benchmarks.actuator_poles``, ``.rohrs``, ``.drift``
"""

from ._version import __version__

# Names are imported on first use (PEP 562), so that `import raclab` and the `raclab`
# command load numpy, scipy and numba only when something needs them.
_LAZY = {
    "RaclabError": "errors", "InvalidValueError": "errors", "InvalidTypeError": "errors",
    "TransferFunction": "lti", "FeedbackTransfer": "lti", "sensitivity": "lti",
    "complementary_sensitivity": "lti",
    "LoopMargins": "margins", "LoopMarginsBatch": "margins", "DiskMargin": "margins",
    "loop_margins": "margins", "disk_margin": "margins", "peak_gain": "margins",
    "is_hurwitz": "margins",
    "MimoMargins": "mimo", "mimo_margins": "mimo",
    "NeglectedDynamics": "uncertainty", "SmallGainIndex": "uncertainty",
    "neglected_poles": "uncertainty", "neglected_delay": "uncertainty",
    "multiplicative_error": "uncertainty", "additive_error": "uncertainty",
    "first_order_weight": "uncertainty", "small_gain_index": "uncertainty",
    "frozen_trajectory": "frozen", "FrozenTrajectory": "frozen",
    "frozen_mimo_trajectory": "frozen_mimo", "MimoFrozenTrajectory": "frozen_mimo",
    "ultimate_bound": "lyapunov", "UltimateBound": "lyapunov",
}


def __getattr__(name):
    import importlib

    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    try:  # a submodule: raclab.simulate, raclab.sweep, ...
        return importlib.import_module(f".{name}", __name__)
    except ModuleNotFoundError as error:
        if error.name != f"{__name__}.{name}":
            raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "__version__",
    "RaclabError", "InvalidValueError", "InvalidTypeError",
    "TransferFunction", "FeedbackTransfer", "sensitivity", "complementary_sensitivity",
    "LoopMargins", "LoopMarginsBatch", "DiskMargin", "loop_margins", "disk_margin",
    "peak_gain", "is_hurwitz",
    "mimo", "MimoMargins", "mimo_margins",
    "uncertainty", "NeglectedDynamics", "SmallGainIndex", "neglected_poles", "neglected_delay",
    "multiplicative_error", "additive_error", "first_order_weight", "small_gain_index",
    "frozen_trajectory", "FrozenTrajectory",
    "frozen_mimo_trajectory", "MimoFrozenTrajectory",
    "ultimate_bound", "UltimateBound",
]
