"""The generated simulation kernel (raclab._engine): one per loop structure, the same
numbers whatever else the batch holds, compiled once per machine."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numba
import numpy as np
import pytest

from raclab import _engine
from raclab.laws import (DeadZone, EModification, GradientLaw, NormBallProjection,
                         Normalization, RateLimit, SigmaModification, SwitchingSigma)
from raclab.loops import (Actuator, AdaptiveLoop, FirstOrderLag, Plant, ReferenceModel,
                          StateFeedback, TransportDelay)
from raclab.signals import Sinusoids
import raclab.simulate as simulate_module
from raclab.simulate import METRICS, simulate


def loop(modifications=(), delay=0.0, rate_limit=np.inf, sample_period_s=None, gamma=5.0):
    dynamics = (FirstOrderLag(0.05),) + ((TransportDelay(delay),) if delay else ())
    return AdaptiveLoop(
        plant=Plant([[0.5]], [1.0]), reference_model=ReferenceModel([[-2.0]], [2.0]),
        controller=StateFeedback(), law=GradientLaw(gamma, "output", modifications=modifications),
        actuator=Actuator(dynamics, u_max=3.0, rate_limit=rate_limit),
        reference=Sinusoids((1.0, 0.5), (1.0, 3.0), offset=0.5), sample_period_s=sample_period_s)


EVERYTHING = loop((SigmaModification(0.1), SwitchingSigma(0.2, 0.5), EModification(0.1),
                   DeadZone(0.02), Normalization(0.5), NormBallProjection(2.0, 0.2),
                   RateLimit(20.0)), delay=0.004, rate_limit=40.0, sample_period_s=0.007)


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_a_member_gives_its_own_numbers_whatever_the_batch_holds(method):
    """A plain loop batched with one that uses every modification, a delay, a rate limit
    and sampling runs in a kernel that has all of them; alone, in one that has none. The
    numbers are the same to the bit (a term no member uses is left out exactly)."""
    plain = loop()
    both = simulate([plain, EVERYTHING], t_final=2.0, dt=1e-3, method=method)
    for i, member in enumerate((plain, EVERYTHING)):
        alone = simulate(member, t_final=2.0, dt=1e-3, method=method)
        for name in ("error_norm", "control", "theta_hat", "x", "theta_final", "excursion_theta"):
            np.testing.assert_array_equal(getattr(both, name)[i], getattr(alone, name)[0], name)
        for metric in METRICS:
            assert both.metrics[metric][i] == alone.metrics[metric][0], metric
    assert both.status.tolist() == ["ok", "ok"]


def _structure(batch, monkeypatch):
    """The Structure simulate generates the batch's kernel for."""
    seen = []
    monkeypatch.setattr(simulate_module, "kernel_for",
                        lambda structure: seen.append(structure) or _engine.kernel_for(structure))
    simulate(batch, t_final=0.01, dt=1e-3)
    monkeypatch.undo()
    return seen[0]


def test_what_no_member_uses_is_not_in_the_kernel(monkeypatch):
    """Delay buffers, the rate limit's window, the sampling logic and the law modifications
    beyond σ-leakage appear in the generated source only when a member uses them; a
    diagonal Γ has no off-diagonal products."""
    plain = _engine.source_for(_structure([loop((SigmaModification(0.1),))], monkeypatch))
    full = _engine.source_for(_structure([loop(), EVERYTHING], monkeypatch))
    for fragment in ("u_buffers[b, 0, step % ud]", "rl * period", "is_sampled", "th_norm_c0",
                     "adapting_c0 = abs("):
        assert fragment not in plain and fragment in full, fragment
    assert "gamma_0_1" not in plain and "gamma_0_0" in plain


def test_the_kernel_follows_the_code_of_a_user_function(monkeypatch):
    """The kernel's file is named by a hash that changes with the user function's code (so
    a cached kernel never runs an old version of it) and not with its values elsewhere."""
    @numba.njit
    def first(x):
        return np.array([x[0] * x[0]])

    @numba.njit
    def second(x):
        return np.array([x[0] * x[0] * x[0]])

    base = _structure([loop()], monkeypatch)

    def key(function):
        return _engine.Structure(**{**base.__dict__, "functions": (function, None)}).key()

    assert key(first) != key(second) and key(first) == key(first) != base.key()
    # a module constant and a helper the function calls are part of its code
    global SCALE, helper
    SCALE = 2.0

    @numba.njit
    def helper(v):
        return v * SCALE

    @numba.njit
    def scaled(x):
        return np.array([helper(x[0])])

    before = key(scaled)
    SCALE = 3.0
    assert key(scaled) != before


_CHILD = textwrap.dedent("""
    import json, sys
    import numba, numpy as np
    sys.path.insert(0, sys.argv[1])
    from user_terms import sine_and_square
    from raclab import _engine
    from raclab.laws import GradientLaw
    from raclab.loops import AdaptiveLoop, Plant, ReferenceModel, Regressor, StateFeedback
    from raclab.benchmarks.actuator_poles import adaptive_loop
    from raclab.simulate import simulate
    regressor = Regressor(("function",), function=sine_and_square, function_size=2)
    user = AdaptiveLoop(plant=Plant([[-1.0]], [1.0], regressor=regressor, theta_star=(2.0, -0.5)),
                        reference_model=ReferenceModel([[-2.0]], [2.0]),
                        controller=StateFeedback(regressor), law=GradientLaw(5.0, "output"))
    simulate(adaptive_loop(), t_final=0.1, dt=5e-4)
    simulate(user, t_final=0.1, dt=1e-3)
    stats = [kernel.stats for kernel in _engine._LOADED.values()]
    print(json.dumps({"hits": sum(sum(s.cache_hits.values()) for s in stats),
                      "misses": sum(sum(s.cache_misses.values()) for s in stats)}))
""")


def test_a_second_process_loads_its_kernels_without_compiling(tmp_path):
    """The library-term and the user-function kernels are compiled by the first process and
    loaded from numba's cache by the next one (its generated files unchanged)."""
    (tmp_path / "user_terms.py").write_text(textwrap.dedent("""
        import numba, numpy as np

        @numba.njit
        def sine_and_square(x):
            return np.array([np.sin(x[0]), x[0] * x[0]])
    """))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    runs = [json.loads(subprocess.run([sys.executable, "-c", _CHILD, str(tmp_path)], env=env,
                                      capture_output=True, text=True, check=True).stdout)
            for _ in range(2)]
    assert runs[0]["misses"] == 2 and runs[0]["hits"] == 0
    assert runs[1] == {"hits": 2, "misses": 0}
    assert len(list((tmp_path / "cache" / "raclab-kernels").glob("k_*.py"))) == 2


def test_a_user_function_returning_a_literal_array_is_inlined_as_a_tuple():
    """``return np.array([a, b])`` becomes ``return (a, b)`` in the kernel's copy (no
    allocation per step, the same values); a function that also returns an array some other
    way is compiled as written."""
    @numba.njit
    def literal(x):
        if x[0] > 1.0:
            return np.array([x[0], 1.0])
        return np.array([x[0], 2.0 * x[0]])

    @numba.njit
    def mixed(x):
        if x[0] > 1.0:
            return np.array([x[0], 1.0])
        return np.zeros(2)

    x = np.array([0.5])
    for function, as_tuple in ((literal, True), (mixed, False)):
        copy = _engine._inlined(function)
        assert isinstance(copy(x), tuple) == as_tuple
        np.testing.assert_array_equal(np.asarray(copy(x)), function(x))


# -- the kernel key: everything a user function reads ---------------------------------------
def _user_loop(function):
    from raclab.loops import Regressor
    regressor = Regressor(("function",), function=function, function_size=1)
    return AdaptiveLoop(Plant([[0.0]], [1.0], regressor=regressor, theta_star=(1.0,)),
                        ReferenceModel([[-2.0]], [2.0]), StateFeedback(),
                        GradientLaw(0.0, "output"), x0=(1.0,))


def _run_final_state(function):
    """x at the last step's start, t = 4 − dt."""
    return simulate(_user_loop(function), t_final=4.0, dt=1e-3, record_points=4000).x[0, -1, 0]


def _make_scaled(k):
    @numba.njit
    def scaled(x):
        return (k * x[0],)
    return scaled


def test_a_closure_runs_its_own_cell_values():
    """φ(x) = k·x, k a closure cell: x' = k x, Euler x_i = (1 + k·dt)^i: each k its own
    kernel (k = 1 and k = 0.5 once shared one)."""
    for k in (1.0, 0.5):
        assert _run_final_state(_make_scaled(k)) == pytest.approx((1 + 1e-3 * k) ** 3999, rel=1e-12)
    keys = {_engine._function_fingerprint(_make_scaled(k)) for k in (1.0, 0.5)}
    assert len(keys) == 2


GAINS = (1.0,)
GAIN_LIST = [1.0]


@numba.njit
def _tuple_scaled(x):
    return (GAINS[0] * x[0],)


def test_tuple_list_and_module_attribute_globals_are_in_the_key(monkeypatch):
    """A tuple or list global and a module attribute the function loads, changed: a new
    key, and the run follows the new value."""
    global GAINS
    before = _engine._function_fingerprint(_tuple_scaled)
    GAINS = (0.5,)
    try:
        assert _engine._function_fingerprint(_tuple_scaled) != before
    finally:
        GAINS = (1.0,)
    assert _engine._function_fingerprint(_tuple_scaled) == before

    @numba.njit
    def from_list(x):
        return (GAIN_LIST[0] * x[0],)

    first = _engine._function_fingerprint(from_list)
    GAIN_LIST[0] = 2.0
    try:
        assert _engine._function_fingerprint(from_list) != first
    finally:
        GAIN_LIST[0] = 1.0

    import types
    settings = types.ModuleType("user_settings")
    settings.GAIN = 1.0
    monkeypatch.setitem(globals(), "user_settings", settings)

    @numba.njit
    def from_module(x):
        return (user_settings.GAIN * x[0],)

    first = _engine._function_fingerprint(from_module)
    settings.GAIN = 3.0
    assert _engine._function_fingerprint(from_module) != first


def test_a_value_that_cannot_be_keyed_is_refused_in_one_line():
    from raclab.errors import InvalidTypeError

    table = {"gain": 1.0}

    @numba.njit
    def reads_a_dict(x):
        return (table["gain"] * x[0],)

    with pytest.raises(InvalidTypeError, match=r"reads_a_dict: table") as error:
        _engine._function_fingerprint(reads_a_dict)
    assert "\n" not in str(error.value)


def test_a_function_edited_on_disk_since_import_runs_as_imported(tmp_path, monkeypatch):
    """The kernel compiles the source file's definition only while that file still holds the
    code that runs: after an edit the function in memory is compiled (and keyed) as it is."""
    module_file = tmp_path / "user_phi.py"
    module_file.write_text("import numpy as np\nimport numba\n\n\n@numba.njit\ndef phi(x):\n"
                           "    return np.array([x[0]])\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib
    user_phi = importlib.import_module("user_phi")
    assert _engine._compiled_form(user_phi.phi) is not user_phi.phi.py_func  # the tuple copy
    fresh = _engine._function_fingerprint(user_phi.phi)
    module_file.write_text("import numpy as np\nimport numba\n\n\n@numba.njit\ndef phi(x):\n"
                           "    return np.array([3.0 * x[0]])\n")
    os.utime(module_file, ns=(1, 1))  # a new stamp even within the clock's resolution
    assert _engine._compiled_form(user_phi.phi) is user_phi.phi.py_func
    assert _engine._function_fingerprint(user_phi.phi) != fresh
    assert _run_final_state(user_phi.phi) == pytest.approx(1.001 ** 3999, rel=1e-12)


def test_the_suite_caches_its_kernels_by_a_hash_of_the_sources():
    """After an edit of any source file the suite compiles afresh: numba would load a cached
    kernel whose callee in another file changed."""
    from conftest import _sources_hash
    assert os.path.basename(os.environ["NUMBA_CACHE_DIR"]) == _sources_hash()
    assert numba.config.CACHE_DIR == os.environ["NUMBA_CACHE_DIR"]
    assert str(_engine.kernel_directory()).startswith(os.environ["NUMBA_CACHE_DIR"])
