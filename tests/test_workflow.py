"""The analysis workflow (spec section 10): verdicts on the spec's benchmark scenarios."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from raclab import loop_margins
from raclab.cli import main
from raclab.config import load_scenario, parse_scenario
from raclab.design import frozen_family
from raclab.errors import InvalidTypeError, InvalidValueError
from raclab.lyapunov import ultimate_bound
from raclab.workflow import DEFAULT_REQUIREMENTS, Criterion, Verdict, check

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
ROBUSTIFIED = EXAMPLES / "actuator_poles_robustified.toml"
AGGRESSIVE = EXAMPLES / "actuator_poles_aggressive.toml"
ROHRS = EXAMPLES / "rohrs_sinusoid.toml"


def mapping(path: Path) -> dict:
    return tomllib.loads(path.read_text())


@pytest.fixture(scope="module")
def robustified() -> Verdict:
    return check(load_scenario(ROBUSTIFIED))


@pytest.fixture(scope="module")
def aggressive() -> Verdict:
    return check(load_scenario(AGGRESSIVE))


@pytest.fixture(scope="module")
def rohrs() -> Verdict:
    return check(load_scenario(ROHRS))


@pytest.fixture(scope="module")
def tight_rho() -> Verdict:
    # the robustified loop, box [0, 10], held to rho <= 0.4 instead of rho < 1
    data = mapping(ROBUSTIFIED)
    data["requirements"]["rho_max"] = 0.4
    assert data["law"]["modifications"][1] == {"type": "box_projection", "lower": 0.0,
                                               "upper": 10.0}
    return check(parse_scenario(data))


# -- the benchmark verdicts -------------------------------------------------------------------
def test_robustified_passes_every_criterion(robustified):
    """The spec's robustified case meets PM >= 45, GM >= 6 dB, rho < 1 and every other row."""
    assert robustified.passed, robustified.to_text()
    assert robustified.requirements == {"pm_min_deg": 45.0, "gm_min_db": 6.0, "rho_max": 1.0,
                                        "saturation_max": 0.05}
    names = robustified.names()
    for name in ("uncertainty listed", "boundedness", "projected set",
                 "family: worst phase reserve (deg)", "family: worst gain reserve (dB)",
                 "family: worst small-gain index rho", "simulation: status",
                 "simulation: time saturated (fraction)", "run: first frozen-unstable time (s)",
                 "run: worst frozen phase reserve (deg)", "run: V(t) / Lyapunov envelope (max)"):
        assert name in names
    assert all(c.hint is None for c in robustified.criteria)


def test_sampled_controller_is_listed_as_unmodeled_dynamics():
    """A sampled controller shows in the uncertainty row (T_s and its ZOH as the delay T_s/2)
    and its ZOH corner 2/T_s counts among the unmodeled dynamics."""
    from raclab.workflow._boundedness import slowest_unmodeled_rad_s, uncertainty_row
    from raclab.workflow._context import Context

    data = mapping(ROBUSTIFIED)
    data["controller"]["sample_period_s"] = 0.005
    loop = parse_scenario(data).loop
    assert slowest_unmodeled_rad_s(loop) == pytest.approx(20.0, rel=1e-15)  # 1/0.05 s
    data["actuator"]["dynamics"] = []
    loop = parse_scenario(data).loop
    assert slowest_unmodeled_rad_s(loop) == pytest.approx(400.0, rel=1e-15)  # 2/T_s
    row = uncertainty_row(Context(loop, dict(DEFAULT_REQUIREMENTS)))
    assert "sampled controller T_s = 5 ms, ZOH ≈ delay T_s/2 = 0.0025 s" in row.value
    assert "no unmodeled dynamics" not in row.detail


def test_robustified_family_figures_are_the_frozen_family_over_the_box(robustified):
    """The family rows are frozen_family over Ω = [0, 10] for k (k_r does not enter L)."""
    loop = load_scenario(ROBUSTIFIED).loop
    family = frozen_family(loop, [0.0, 0.0], [10.0, 0.0])
    # same call, same numbers: exact equality
    assert robustified["family: worst phase reserve (deg)"].value == \
        family.worst["phase_reserve_deg"].value
    assert robustified["family: worst small-gain index rho"].value == \
        family.worst["small_gain_index"].value
    # the spec's section-16 figures at the projection limit k = 10 (aggressive column)
    assert robustified["family: worst phase reserve (deg)"].value == pytest.approx(62.19, abs=0.01)
    assert robustified["family: worst gain reserve (dB)"].value == pytest.approx(17.50, abs=0.01)
    assert robustified["family: worst small-gain index rho"].value == pytest.approx(0.443, abs=1e-3)


def test_robustified_run_matches_the_spec_table(robustified):
    """Along the run the worst frozen figures are the spec's robustified column (section 16)."""
    assert robustified["simulation: RMS tracking error"].value == pytest.approx(0.137, abs=1e-3)
    assert robustified["run: worst frozen phase reserve (deg)"].value == pytest.approx(123, abs=0.5)
    assert robustified["run: worst frozen gain reserve (dB)"].value == pytest.approx(33, abs=0.5)
    assert robustified["run: worst frozen small-gain index rho"].value == pytest.approx(0.10, abs=0.005)


def test_robustified_boundedness_is_the_section7_bound(robustified):
    """Leakage −σθ̂ with Γ = 8 is the section-7 law with σ_s = σ/γ; P = 1 makes ε = e, Q = 4."""
    # θ* = (k*, k_r*) = (a_m − a, b_m) = (1, 2); d_max = 0.05 (the 8 rad/s disturbance)
    bound = ultimate_bound([[-2.0]], [1.0], [[4.0]], sigma=0.15 / 8.0, d_max=0.05,
                           theta_star_norm=math.sqrt(5.0), Gamma=8.0)
    row = robustified["boundedness"]
    assert row.passed and row.value == pytest.approx(bound.error_radius, rel=1e-12)
    assert robustified.ultimate_bound.c_0 == pytest.approx(bound.c_0, rel=1e-12)
    # the real run (actuator poles included) stays inside the comparison envelope of Problem 3
    envelope = robustified["run: V(t) / Lyapunov envelope (max)"]
    assert envelope.passed and envelope.value == pytest.approx(1.0, abs=1e-9)  # equality at t = 0


def test_aggressive_fails_boundedness_only(aggressive):
    """Γ = 60 without σ: only the boundedness row fails, and its hint asks for leakage."""
    assert not aggressive.passed
    assert [c.name for c in aggressive.failed] == ["boundedness"]
    hint = aggressive["boundedness"].hint
    assert "add σ-modification" in hint and "spec section 7" in hint
    assert "σ = 0.15" in hint  # a concrete starting value, with the bound it would give
    # the spec's point (section 16): the aggressive case still has positive frozen margins
    assert aggressive["run: worst frozen phase reserve (deg)"].passed


def test_tighter_small_gain_requirement_gives_the_projection_bound(tight_rho):
    """rho <= 0.4 fails over [0, 10] and the hint gives design_projection's k_max = 8.605."""
    assert [c.name for c in tight_rho.failed] == ["family: worst small-gain index rho"]
    row = tight_rho["family: worst small-gain index rho"]
    assert row.value == pytest.approx(0.443, abs=1e-3)
    assert "k_max = 8.6" in row.hint and "binding: small_gain_index" in row.hint
    # definition check: the hinted set meets rho <= 0.4, a slightly larger one does not
    k_max = float(row.hint.split("k_max = ")[1].split()[0])
    loop = load_scenario(ROBUSTIFIED).loop
    def rho_over(k):
        return frozen_family(loop, [0.0, 0.0], [k, 0.0]).worst_value("small_gain_index")

    assert rho_over(k_max) <= 0.4 < rho_over(k_max + 0.01)


def test_rohrs_fails_diverged_and_frozen_unstable(rohrs):
    """The plain Rohrs loop: no modification, no Ω, diverged run, frozen loop unstable first."""
    assert not rohrs.passed
    failed = {c.name for c in rohrs.failed}
    assert {"boundedness", "projected set", "simulation: status",
            "run: first frozen-unstable time (s)"} <= failed
    assert rohrs["boundedness"].hint.startswith("add σ-modification, e-modification or projection")
    assert rohrs["simulation: status"].value == "diverged"
    unstable_at = rohrs["run: first frozen-unstable time (s)"].value
    diverged_at = rohrs.simulation["diverged_at_s"]
    assert 19.0 < unstable_at < diverged_at < 23.0  # the frozen loop goes first (spec section 5)
    assert "k_y = -17" in rohrs["run: first frozen-unstable time (s)"].hint  # past the Routh limit


def test_output_feedback_lower_bound_is_raised_to_the_phase_margin_limit():
    """Rohrs with σ and Ω ∋ k_y = −20: the hint raises k_min to where PM = 45 deg."""
    data = mapping(ROHRS)
    data["law"]["modifications"] = [{"type": "sigma", "sigma": 0.1},
                                    {"type": "box_projection", "lower": [-5.0, -20.0],
                                     "upper": [5.0, 0.0]}]
    scenario = parse_scenario(data)
    verdict = check(scenario)
    row = verdict["family: worst phase reserve (deg)"]
    assert not row.passed and "k_min = " in row.hint
    k_min = float(row.hint.split("k_min = ")[1].split()[0])
    family = frozen_family(scenario.loop, [1.14, k_min], [1.14, 0.0])
    assert not family.any_unstable and family.worst_value("phase_reserve_deg") >= 45.0
    below = frozen_family(scenario.loop, points=[[1.14, k_min - 0.01]])
    assert below.worst_value("phase_reserve_deg") < 45.0


# -- requirements and input ------------------------------------------------------------------
@pytest.fixture(scope="module")
def overridden():
    """The robustified scenario checked with requirements beyond its own table."""
    return check(load_scenario(ROBUSTIFIED), requirements={
        "pm_min_deg": 70.0, "rms_error_max": 0.1, "disk_margin_min": 0.5})


def test_requirements_argument_overrides_the_scenario(overridden):
    """requirements= wins over [requirements], which wins over the defaults."""
    verdict = overridden
    assert verdict.requirements["pm_min_deg"] == 70.0
    assert verdict.requirements["saturation_max"] == DEFAULT_REQUIREMENTS["saturation_max"]
    pm = verdict["family: worst phase reserve (deg)"]
    assert not pm.passed and "k_max = " in pm.hint and "binding: phase_margin" in pm.hint
    rms = verdict["simulation: RMS tracking error"]
    assert not rms.passed and "σ (now 0.15)" in rms.hint


def test_disk_margin_requirement_reads_the_exact_disk_margins(overridden):
    """disk_margin_min is held to the exact α over Ω (0.9682 at k = 10, the spec's
    aggressive loop) and along the run, where the smaller gains keep more."""
    family = overridden["family: worst disk margin alpha"]
    run = overridden["run: worst frozen disk margin alpha"]
    assert family.passed and run.passed
    assert family.value == pytest.approx(0.9682, abs=5e-5)
    loop = load_scenario(ROBUSTIFIED).loop
    assert family.value == loop_margins(loop.frozen_loop([10.0, 0.0])).disk_margin
    assert family.value < run.value < 2.0


@pytest.mark.parametrize("requirements, message", [
    ({"pm_min": 45.0}, "requirements.pm_min: unknown requirement"),
    ({"rho_max": 1.5}, "requirements.rho_max: expected a small-gain bound in (0, 1]"),
    ({"saturation_max": -0.1}, "requirements.saturation_max: expected a fraction"),
])
def test_bad_requirements_name_the_key(requirements, message):
    """An unknown or out-of-range requirement is refused with its name."""
    with pytest.raises(InvalidValueError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[").replace("]", r"\]")):
        check(load_scenario(ROBUSTIFIED), requirements=requirements)


def test_check_of_a_loop_built_in_python_is_the_verdict_of_its_toml_scenario(robustified):
    """check(loop, settings, requirements) on Python objects gives, figure for figure, the
    verdict of the equivalent TOML scenario (the scenario path is an adapter over it)."""
    from raclab.benchmarks.actuator_poles import adaptive_loop
    from raclab.config import SimulationSettings

    # examples/actuator_poles_robustified.toml, built in Python (test_config checks that the
    # file and this loop simulate alike)
    loop = adaptive_loop(gamma=8.0, sigma=0.15, a=1.0, am=2.0, bm=2.0, tau1=0.05, tau2=0.02,
                         k_bounds=(0.0, 10.0), u_max=30.0, disturbance_amplitude=0.05,
                         disturbance_frequency_rad_s=8.0)
    settings = SimulationSettings(t_final=20.0, dt=5e-4, method="euler")
    verdict = check(loop, settings, {"pm_min_deg": 45.0, "gm_min_db": 6.0, "rho_max": 1.0},
                    name="robustified, in Python")
    assert verdict.scenario == "robustified, in Python" and verdict.source == "<python>"

    def figures(v):
        return {k: value for k, value in v.to_dict().items() if k not in ("scenario", "source")}

    # same loop, same settings, same requirements: exact equality of every figure
    assert figures(verdict) == figures(robustified)
    assert verdict.to_text().splitlines()[1:] == robustified.to_text().splitlines()[1:]


def test_check_takes_settings_with_a_loop_only():
    """A loop needs its SimulationSettings; a scenario brings its own and refuses others."""
    from raclab.config import SimulationSettings
    from raclab.workflow import check_scenario

    scenario = load_scenario(ROBUSTIFIED)
    with pytest.raises(InvalidValueError, match="^settings: expected none with a Scenario"):
        check(scenario, scenario.simulation)
    with pytest.raises(InvalidTypeError, match="^scenario: expected a raclab Scenario"):
        check(scenario.loop)
    with pytest.raises(InvalidTypeError, match="^settings: expected a raclab SimulationSettings"):
        check(scenario.loop, {"t_final": 20.0, "dt": 5e-4})
    with pytest.raises(InvalidTypeError, match="^loop: expected a raclab AdaptiveLoop"):
        check("loop", SimulationSettings(1.0, 0.1))
    with pytest.raises(InvalidTypeError, match="^scenario: expected a raclab Scenario"):
        check_scenario(scenario.loop)


def test_check_refuses_what_is_not_a_scenario():
    """check() takes a Scenario, not a path."""
    with pytest.raises(InvalidTypeError, match="scenario: expected a raclab Scenario"):
        check(str(ROBUSTIFIED))


# -- the result objects ----------------------------------------------------------------------
def test_verdict_to_dict_is_strict_json(aggressive):
    """to_dict() survives json.dumps(allow_nan=False) and keeps every row."""
    data = json.loads(json.dumps(aggressive.to_dict(), allow_nan=False))
    assert data["passed"] is False
    assert [row["name"] for row in data["criteria"]] == list(aggressive.names())
    assert data["criteria"][1] == aggressive["boundedness"].to_dict()


def test_table_shows_each_row_result_and_hint(tight_rho):
    """table() lists every criterion with PASS/FAIL, its requirement and the hint."""
    text = tight_rho.to_text()
    for criterion in tight_rho.criteria:
        assert criterion.name in text
    assert "FAIL    family: worst small-gain index rho" in text
    assert "hint: tighten projection to k_max = 8.6" in text
    assert text.splitlines()[-2].startswith("verdict: FAIL")


def test_criterion_to_dict_plain_types():
    """numpy scalars become Python numbers."""
    row = Criterion("x", np.float64(1.5), "informational", True)
    assert type(row.to_dict()["value"]) is float


# -- command line ----------------------------------------------------------------------------
def test_cli_exit_status_follows_the_verdict(capsys):
    """`raclab check`: 0 when everything passes, 1 when a criterion fails."""
    assert main(["check", str(ROBUSTIFIED)]) == 0
    out = capsys.readouterr().out
    assert "verdict: PASS" in out
    assert main(["check", str(AGGRESSIVE), "--format", "json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["passed"] is False and data["scenario"] == "actuator_poles_aggressive"


@pytest.mark.parametrize("argv, message", [
    (["check", "no/such/file.toml"], "raclab: error: no/such/file.toml: no such scenario file"),
    (["check", str(ROHRS), "--format", "csv"],
     "raclab: error: --format: expected table or json, received 'csv'"),
])
def test_cli_bad_input_is_one_line_with_status_2(capsys, argv, message):
    """A missing file or an unknown format: one line on stderr, exit status 2."""
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.strip() == message and captured.out == ""


def test_cli_bad_requirement_is_status_2(tmp_path, capsys):
    """A scenario with an unknown requirement key is bad input (2), not a failing verdict."""
    text = ROBUSTIFIED.read_text().replace("rho_max = 1.0", "rho_maximum = 1.0")
    path = tmp_path / "typo.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "requirements.rho_maximum: unknown requirement" in err[0]


def test_beyond_frozen_rows(robustified):
    """The verdict reports a CQLF over Ω's corners, the slow-variation bound and the
    bandwidth separation (spec sections 5 and 8, Problem 2) as informational rows."""
    rows = {c.name: c for c in robustified.criteria}
    assert rows["CQLF over the corners of Ω"].value == "found"
    slow = rows["slow variation: allowed rate"]
    assert slow.passed and "simulated max" in slow.detail
    # at k = 10 the closed-loop bandwidth (16.49 rad/s) nearly reaches the actuator pole (20)
    assert "ω_un/ω_cl = 1.213" in rows["bandwidth separation (largest gains)"].value


def test_informational_rows_whose_condition_fails_warn(robustified):
    """The slow-variation row with the simulated rate above its bound, and the bandwidth
    row with ω_un/ω_cl = 1.2 < 5, say so: WARN, counted apart, and the verdict still passes."""
    assert robustified["slow variation: allowed rate"].status == "warn"
    assert "above it" in robustified["slow variation: allowed rate"].detail
    band = robustified["bandwidth separation (largest gains)"]
    assert band.status == "warn" and "ω_un/ω_cl = 1.213" in band.value
    assert robustified["CQLF over the corners of Ω"].status == "pass"
    assert robustified.passed and {c.name for c in robustified.warnings} == {
        "slow variation: allowed rate", "bandwidth separation (largest gains)"}
    assert robustified.to_text().splitlines()[-2] == \
        f"verdict: PASS ({robustified.counts()})" == "verdict: PASS (19 pass, 2 warn, 0 fail)"
    assert robustified.to_dict()["criteria"][-1]["status"] == "warn"


def test_a_diverged_run_fails_every_simulation_and_run_row():
    """Rohrs' plain law diverges: no row of the run says anything conclusive, so every
    simulation and run row fails (the RMS error over the run so far included)."""
    verdict = check(load_scenario(ROHRS))
    rows = [c for c in verdict.criteria if c.name.startswith(("simulation:", "run:"))]
    assert rows and all(c.status == "fail" for c in rows)
    rms = verdict["simulation: RMS tracking error"]
    assert "until the divergence at t = " in rms.detail and "diverged" in rms.hint
