"""The Rohrs counterexample: the published behaviour and the robust fixes."""

from __future__ import annotations

import json
import math

import pytest

from raclab.benchmarks import rohrs
from raclab.cli import main


@pytest.fixture(scope="module")
def table():
    return {(row.case, row.law): row for row in rohrs.run().rows}


def test_plain_law_bursts_with_a_sinusoid_at_16_1(table):
    """Rohrs et al. (1985): r = 0.3 + 1.85 sin 16.1t drives k_y negative until the loop bursts."""
    row = table[("sinusoid-16.1", "plain")]
    assert row.status == "diverged" and row.diverged_at_s < 40.0
    assert row.frozen_unstable_at_s <= row.diverged_at_s
    assert row.min_k_y < -17.03  # past the Routh limit of the frozen loop


def test_plain_law_drifts_slowly_with_output_noise(table):
    """r = 2 with 0.5 sin 16.1t on the measurement: a slow drift, then the burst (paper's Fig.)."""
    row = table[("noise-16.1", "plain")]
    assert row.status == "diverged" and 40.0 < row.diverged_at_s < 100.0


def test_plain_law_settles_on_a_constant_reference(table):
    """Without excitation at 16.1 rad/s the plain law stays bounded and k_y stays moderate."""
    row = table[("constant", "plain")]
    assert row.status == "ok" and math.isnan(row.frozen_unstable_at_s)
    assert -2.0 < row.final_k_y < 0.0


@pytest.mark.parametrize("law", ["sigma", "e-mod"])
@pytest.mark.parametrize("case", list(rohrs.CASES))
def test_robust_laws_stay_bounded(table, case, law):
    """σ-modification and e-modification keep every case bounded, the frozen loop stable."""
    row = table[(case, law)]
    assert row.status == "ok" and math.isnan(row.frozen_unstable_at_s)
    assert row.min_k_y > -5.0


def test_cli_json_rows(capsys):
    """`raclab benchmark rohrs --format json` prints rows with the documented keys."""
    assert main(["benchmark", "rohrs", "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 9
    for row in rows:
        assert {"case", "law", "status", "diverged_at_s", "frozen_unstable_at_s", "final_k_r",
                "final_k_y"} <= set(row)
        assert row["status"] in ("ok", "diverged")


def test_cli_table_explains_the_mechanism(capsys):
    """The table format ends with the explanation of the mechanism."""
    assert main(["benchmark", "rohrs"]) == 0
    out = capsys.readouterr().out
    assert "16.1 rad/s" in out and "diagnostics, not a" in out


def test_unknown_case_or_law():
    """Unknown names are refused naming the argument."""
    with pytest.raises(ValueError, match="case"):
        rohrs.rohrs_loop("square")
    with pytest.raises(ValueError, match="law"):
        rohrs.rohrs_loop("constant", "dead-zone")


def test_integration_has_converged():
    """The default integration (RK4, 1 ms) has converged: halving the step moves the burst
    and the first frozen-unstable instant by less than 0.01 s, and the frozen loop loses
    stability at 20.36–20.37 s (RK4 at 1e-3 and 1e-4 agree), located at the step."""
    coarse = rohrs.run(cases=("sinusoid-16.1",), laws=("plain",)).rows[0]
    fine = rohrs.run(cases=("sinusoid-16.1",), laws=("plain",), dt=rohrs.DT / 2).rows[0]
    assert (coarse.method, coarse.dt) == ("rk4", 1e-3)
    assert abs(coarse.frozen_unstable_at_s - fine.frozen_unstable_at_s) < 0.01
    assert abs(coarse.diverged_at_s - fine.diverged_at_s) < 0.01
    assert 20.36 <= coarse.frozen_unstable_at_s <= 20.37
    # at the step: a multiple of dt, not of the recorded grid's spacing (10 steps)
    steps = coarse.frozen_unstable_at_s / coarse.dt
    assert steps == pytest.approx(round(steps), abs=1e-6) and round(steps) % 10 != 0
