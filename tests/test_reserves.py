"""Reserves, not conventions: requirements read how far a loop is from instability.

The loop of issue 11 (a mass-spring-damper under state-feedback MRAC with an actuator lag,
examples/mass_spring_damper.toml) has crossovers with signed phase margins of −163.2° and
+164.8° (python-control gives the same) and is very robust: Ms 1.017, disk margin 1.93.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from raclab import TransferFunction, loop_margins
from raclab.config import load_scenario
from raclab.design import frozen_family
from raclab.frozen import frozen_trajectory
from raclab.requirements import REGISTRY, merged
from raclab.sweep import parse_sweep, run_sweep, summarize
from raclab.workflow import check

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
ISSUE_LOOP = TransferFunction([0.5194, -0.01715], [0.02, 1.01, 0.52, 1.0])


def test_signed_phase_margin_kept_and_the_reserve_beside_it():
    """PM stays the signed python-control/MATLAB figure (−163.2°); the phase reserve is the
    smallest phase change that brings a crossover to −1: min |PM_i| = 163.2°."""
    import control

    m = loop_margins(ISSUE_LOOP)
    assert m.phase_margins_deg == pytest.approx([-163.2368316, 164.7746850], abs=1e-6)
    reference = control.stability_margins(ISSUE_LOOP.to_control(), returnall=True)[1]
    assert sorted(reference) == pytest.approx(sorted(m.phase_margins_deg), abs=1e-6)
    assert m.phase_margin_deg == pytest.approx(-163.2368316, abs=1e-6)
    assert m.phase_reserve_deg == pytest.approx(163.2368316, abs=1e-6)
    assert m.closed_loop_stable and m.peak_sensitivity == pytest.approx(1.0174, abs=1e-4)
    # by its definition: rotating the crossover by its margin puts it on −1
    i = int(np.argmin(np.abs(m.phase_margins_deg)))
    at = complex(ISSUE_LOOP.frequency_response(m.gain_crossovers_rad_s[i]))
    rotated = at * np.exp(-1j * math.radians(m.phase_margins_deg[i]))
    assert rotated == pytest.approx(-1.0, abs=1e-9)


def test_gain_reserves_are_the_factors_to_instability():
    """A conditionally stable loop: the upper reserve is 20·log10 GM, the lower −20·log10 of
    the lower GM, both >= 0, the two-sided reserve the smaller; scaling the gain by either
    factor puts the closed loop on the axis."""
    loop = TransferFunction([10.0, 20.0, 10.0], [1, 0, 0, 0]) * TransferFunction(
        [1], np.polymul([0.1, 1], [0.1, 1]))
    m = loop_margins(loop)
    assert m.gain_reserve_up_db == pytest.approx(20 * math.log10(m.gain_margin), rel=1e-12)
    assert m.gain_reserve_down_db == pytest.approx(-20 * math.log10(m.gain_margin_lower), rel=1e-12)
    assert m.gain_reserve_db == min(m.gain_reserve_up_db, m.gain_reserve_down_db) > 0
    for reserve_db, direction in ((m.gain_reserve_up_db, 1.0), (m.gain_reserve_down_db, -1.0)):
        factor = 10 ** (direction * reserve_db / 20)
        assert loop_margins(loop * (factor * (1 - 1e-6 * direction))).closed_loop_stable
        assert not loop_margins(loop * (factor * (1 + 1e-6 * direction))).closed_loop_stable


def test_a_loop_that_is_not_stable_has_no_reserve():
    """Margins of an unstable closed loop are crossings: every reserve is 0."""
    m = loop_margins(TransferFunction([100.0], [1, 3, 3, 1]))
    assert not m.closed_loop_stable and m.phase_margin_deg != 0.0
    assert m.phase_reserve_deg == m.gain_reserve_db == m.gain_reserve_up_db == 0.0
    assert m.gain_reserve_down_db == 0.0 and m.delay_margin_s == 0.0


def test_every_frozen_requirement_bounds_a_reserve():
    """The registry: the phase requirement reads the phase reserve, the gain requirement the
    two-sided gain reserve; none reads a signed convention."""
    assert REGISTRY["pm_min_deg"].figure == "phase_reserve_deg"
    assert REGISTRY["gm_min_db"].figure == "gain_reserve_db"
    assert not any(r.figure in ("phase_margin_deg", "gain_margin_db") for r in REGISTRY.values())
    assert merged(None) == {"pm_min_deg": 45.0, "gm_min_db": 6.0, "rho_max": 1.0,
                            "saturation_max": 0.05}
    assert REGISTRY["rho_max"].met(0.999, 1.0) and not REGISTRY["rho_max"].met(1.0, 1.0)


@pytest.fixture(scope="module")
def mass_spring_damper():
    scenario = load_scenario(EXAMPLES / "mass_spring_damper.toml")
    return scenario, check(scenario)


def test_robust_loop_passes_its_phase_requirement(mass_spring_damper):
    """`raclab check` on the mass-spring-damper: its frozen loops stay stable with Ms near 1
    and it passes the 45° requirement over Ω and along the run, although some of its frozen
    loops read a signed PM below −150°."""
    scenario, verdict = mass_spring_damper
    assert verdict.passed, verdict.to_text()
    for name in ("family: worst phase reserve (deg)", "run: worst frozen phase reserve (deg)"):
        assert verdict[name].passed and verdict[name].value >= 45.0
    trajectory = frozen_trajectory(scenario.loop, scenario.simulate())
    assert trajectory.closed_loop_stable.all() and trajectory.peak_sensitivity.max() < 1.5
    assert np.min(trajectory.phase_margin_deg) < -150.0
    # at the ideal gains the frozen loop is the issue's
    m = loop_margins(scenario.loop.frozen_loop([-0.01715, 0.5194, 1.0]))
    assert m.phase_margin_deg == pytest.approx(loop_margins(ISSUE_LOOP).phase_margin_deg, rel=1e-9)


def test_family_worst_is_a_reserve(mass_spring_damper):
    """Over the projection box the worst phase figure is the smallest phase reserve."""
    scenario, _ = mass_spring_damper
    family = frozen_family(scenario.loop, [-0.3, 0.0, 1.0], [0.5, 1.5, 1.0], grid=9)
    worst = family["phase_reserve_deg"]
    at = loop_margins(scenario.loop.frozen_loop(np.array(worst.theta)))
    assert worst.value == pytest.approx(at.phase_reserve_deg, rel=1e-9) and worst.value > 45.0


def test_sweep_certificate_reads_the_reserve(tmp_path):
    """A sweep of the robust loop: every scenario meets pm_min_deg = 45 (none is frozen
    unstable); the signed convention made it 0 %."""
    spec = parse_sweep({"scenario": str(EXAMPLES / "mass_spring_damper.toml"),
                        "axes": {"law.gamma": {"values": [0.5, 2.0, 4.0]}},
                        "frozen": {"points": 60},
                        "requirements": {"pm_min_deg": 45.0}})
    run_sweep(spec, tmp_path / "out")
    summary = summarize(tmp_path / "out")
    assert summary.requirements["pm_min_deg"]["column"] == "worst_phase_reserve_deg"
    assert summary.meeting_fraction["pm_min_deg"] == 1.0
