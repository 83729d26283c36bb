"""The one equality of raclab's settings and results (raclab._values), and the one status
vocabulary (raclab.status)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from raclab import TransferFunction, loop_margins
from raclab.simulate import simulate
from raclab._values import by_value
from raclab.benchmarks import actuator_poles, drift, rohrs
from raclab.frozen import frozen_trajectory
from raclab.loops import Plant
from raclab.signals import Sinusoids, Sum
from raclab.status import RunStatus

BATCH = TransferFunction([[0.0, 2.0], [0.0, 3.0]], [[1.0, 1.0, 1.0], [1.0, 0.2, 1.0]])


def test_equal_results_compare_equal_and_hash_alike():
    """loop_margins(L) == loop_margins(L), where the generated == of a dataclass with NaN
    fields was False, for a single loop and a batch; and their hashes agree."""
    single = TransferFunction([2.0], [1.0, 1.0, 1.0])
    assert math.isnan(loop_margins(single).gain_margin_frequency_rad_s)  # a NaN field
    assert loop_margins(single) == loop_margins(single)
    assert hash(loop_margins(single)) == hash(loop_margins(single))
    assert loop_margins(BATCH) == loop_margins(BATCH)
    assert loop_margins(BATCH[0]) != loop_margins(BATCH[1])


def test_settings_with_matrices_compare_by_value():
    """Two 2x2 plants built alike are equal (the generated == raised on the arrays); one
    entry apart, or -0.0 against 0.0, they are not: equality is exact to the bit."""
    a = Plant([[0.0, 1.0], [-2.0, -3.0]], [0.0, 1.0])
    assert a == Plant([[0.0, 1.0], [-2.0, -3.0]], [0.0, 1.0]) and hash(a) == hash(
        Plant([[0.0, 1.0], [-2.0, -3.0]], [0.0, 1.0]))
    assert a != Plant([[0.0, 1.0], [-2.0, -3.5]], [0.0, 1.0])
    assert Plant([[-1.0, 0.0], [0.0, -1.0]], [0.0, 1.0]) != Plant([[-1.0, -0.0], [0.0, -1.0]],
                                                                  [0.0, 1.0])
    assert a != "a plant" and a.__eq__("a plant") is NotImplemented


def test_simulation_results_compare_by_value():
    """Two runs of the same loop give equal SimResults; a different gain does not."""
    runs = [simulate(actuator_poles.adaptive_loop(gamma=g), t_final=1.0, dt=5e-4)
            for g in (8.0, 8.0, 9.0)]
    assert runs[0] == runs[1] and runs[0] != runs[2]


def test_a_signal_is_imaged_once_and_keys_by_value():
    """Equal signals built apart are one dict key (simulate groups loops by their signals)."""
    def signal():
        return Sum((Sinusoids((1.85,), (16.1,), offset=0.3), Sinusoids((0.05,), (8.0,))))

    a, b = signal(), signal()
    assert {a: 1}[b] == 1 and a == b
    assert a.__dict__["_value_image"] == by_value(b)


def test_by_value_tells_apart_what_equality_must():
    """True is not 1, 1 is not 1.0, -0.0 is not 0.0, a list is not a tuple; NaN is itself."""
    assert len({by_value(v) for v in (True, 1, 1.0, -0.0, 0.0, [1], (1,))}) == 7
    assert by_value(math.nan) == by_value(math.nan)
    assert by_value(np.array([math.nan])) == by_value(np.array([math.nan]))
    assert by_value(np.float64(1.0)) != by_value(1.0)


def test_every_run_status_is_ok_or_diverged():
    """SimResult, the benchmarks' tables and the drift benchmark say "ok" or "diverged" (the
    drift label is its own column), from RunStatus."""
    assert set(RunStatus) == {"ok", "diverged"} and RunStatus.OK == "ok"
    result = simulate(rohrs.rohrs_loop("sinusoid-16.1", "plain"), t_final=25.0, dt=1e-3,
                      divergence_bound=1e3)
    assert list(result.status) == ["diverged"]
    table = actuator_poles.run(gamma=[8.0, 1e6], sigma=0.15, dt=5e-3)
    assert set(table.status) <= set(RunStatus)
    rows = rohrs.run(cases=("sinusoid-16.1",), laws=("plain", "sigma"))
    assert [row.status for row in rows.rows] == ["diverged", "ok"]
    runs = drift.run(gamma=[1.0, 1.0], sigma=[0.0, 0.5], t_final=50.0)
    assert list(runs.status) == ["ok", "ok"] and runs.drifting.dtype == bool


def test_frozen_trajectory_names_its_frequency_after_the_phase_margin():
    """FrozenTrajectory.phase_margin_frequency_rad_s is where each instant's phase margin is."""
    loop = actuator_poles.adaptive_loop()
    result = simulate(loop, t_final=2.0, dt=5e-4, record_points=20)
    trajectory = frozen_trajectory(loop, result, refine=False)
    margins = loop_margins(loop.frozen_loop(trajectory.theta_hat))
    np.testing.assert_array_equal(trajectory.phase_margin_frequency_rad_s,
                                  margins.phase_margin_frequency_rad_s)


@pytest.mark.parametrize("index", [0, 1])
def test_a_batch_member_equals_the_single_loop(index):
    """A batch's member is equal, by value, to the same loop analysed alone."""
    assert loop_margins(BATCH)[index] == loop_margins(BATCH[index])
