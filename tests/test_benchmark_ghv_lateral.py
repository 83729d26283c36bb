"""The published multi-input benchmark: the hypersonic vehicle's lateral axis (Wiese,
Annaswamy, Muse, Bolender & Lavretsky, AIAA JGCD 2015), its baseline margins reproduced and
raclab's adaptive augmentation of it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytestmark = pytest.mark.xdist_group("multi_input")  # one worker: kernels compiled once

from raclab.benchmarks import ghv_lateral
from raclab.mimo import closed_loop_stable, singular_value_margins


@pytest.fixture(scope="module")
def table():
    return {row.case: row for row in ghv_lateral.run().rows}


def test_the_published_baseline_margins_are_reproduced(table):
    """GM [−6.5, 161] dB and PM 60° at the plant input, as the paper prints them (to its
    0.1 dB and 1°): its −6.5 dB is the union of the S and T intervals (1 − β), which is no
    guarantee; the guaranteed interval is the S one, [1/(1 + α), ∞) = [−6.02 dB, ∞) with
    α = 1 (LQR). Its upper limit is a finite grid's value of an infinite one."""
    published = table["published"]
    assert published.union_gain_margin_lower_db == pytest.approx(
        ghv_lateral.PUBLISHED["gain_margin_lower_db"], abs=0.05)
    assert published.gain_margin_lower_db == pytest.approx(20 * math.log10(0.5), abs=1e-6)
    assert published.phase_margin_deg == pytest.approx(ghv_lateral.PUBLISHED["phase_margin_deg"], abs=0.5)
    assert published.gain_margin_upper_db == math.inf > ghv_lateral.PUBLISHED["gain_margin_upper_db"]


def test_the_lqr_baseline_meets_the_kalman_inequality():
    """For LQR with R = ρI, σ_min(I + L(jω)) >= 1 at the input at every ω (the return
    difference inequality): α = 1/‖S‖∞ >= 1, so PM >= 60° and no upper gain limit."""
    loop = ghv_lateral.ghv_loop(1.0, gamma=0.0, actuators=False)
    margins = singular_value_margins(*loop.frozen_pair(loop.theta0))
    assert margins.alpha >= 1.0 - 1e-9
    assert margins.phase_margin_deg >= 60.0 - 1e-6
    poles = closed_loop_stable(*loop.frozen_pair(loop.theta0)).poles
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(
        np.linalg.eigvals(loop.reference_model.A)), rtol=1e-10)


def test_at_the_matching_gains_the_plant_is_the_reference_model():
    """Λ = I and θ̂ = the baseline: A − BΛK̄ = A_m and B_c + BΛK̄_r = B_m (K̄_r = 0), so the
    plant follows the model exactly and ε = 0: the published design has no run to make."""
    loop = ghv_lateral.ghv_loop(1.0, gamma=0.0, actuators=False)
    A, B, B_c = ghv_lateral.augmented_plant()
    np.testing.assert_array_equal(A - B @ loop.frozen_gain(loop.theta0), loop.reference_model.A)
    np.testing.assert_array_equal(B_c, loop.reference_model.B)
    assert not np.reshape(loop.theta0, (2, -1))[:, 5].any()  # K_r = 0


def test_the_adaptive_augmentation_recovers_tracking_at_60_percent_effectiveness(table):
    """The run's figures, as the engine computes them (the engine itself equals the loop
    equations stepped independently: tests/test_engine_reference.py)."""
    baseline, adaptive = table["baseline"], table["adaptive"]
    assert baseline.status == adaptive.status == "ok"
    assert baseline.rms_error == pytest.approx(0.00611668223919026, rel=1e-9)
    assert baseline.max_error == pytest.approx(0.007596083736878473, rel=1e-9)
    assert adaptive.rms_error == pytest.approx(0.0006816041537743392, rel=1e-9)
    assert adaptive.max_error == pytest.approx(0.007066442245855994, rel=1e-9)
    assert baseline.rms_error / adaptive.rms_error == pytest.approx(8.974, abs=1e-3)
    # the lost effectiveness and the actuators cost margin; adaptation keeps the frozen loop
    # stable along the run (a positive disk margin throughout)
    assert baseline.phase_margin_deg < table["published"].phase_margin_deg
    assert adaptive.worst_disk_margin > 0.3 and adaptive.worst_phase_margin_deg > 15.0


def test_the_matching_gains_are_the_baseline_over_the_effectiveness():
    loop = ghv_lateral.ghv_loop()
    K = ghv_lateral.baseline_gain()
    ideal = np.vstack([(K / ghv_lateral.EFFECTIVENESS).T, np.zeros((1, 2))]).T.ravel()
    A, B, _ = ghv_lateral.augmented_plant()
    np.testing.assert_allclose(A - (B * loop.plant.input_effectiveness) @ loop.frozen_gain(ideal),
                               loop.reference_model.A, atol=1e-9)


def test_the_table_has_every_format(table):
    result = ghv_lateral.run(t_final=2.0)
    data = json.loads(result.to_json())
    assert [row["case"] for row in data["rows"]] == list(ghv_lateral.CASES)
    assert data["rows"][0]["status"] == "frozen" and data["rows"][0]["rms_error"] is None
    assert result.to_csv().splitlines()[0].startswith("case,gain_margin_lower_db")


def test_the_cli_runs_it(capsys):
    from raclab.cli import main

    assert main(["benchmark", "ghv-lateral", "--dt", "0.002"]) == 0
    out = capsys.readouterr().out
    assert "Wiese" in out and "published" in out and "-6.52" in out and "-6.02" in out
    assert main(["benchmark", "ghv-lateral", "--gamma", "3"]) == 2
