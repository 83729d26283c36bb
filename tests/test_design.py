"""Frozen families over a parameter set and projection-bound design (spec section 8, Problem 5)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from raclab import TransferFunction, loop_margins
from raclab.benchmarks import actuator_poles, rohrs
from raclab.design import (FIGURES, REQUIREMENTS, Requirements, design_projection,
                           design_projection_box, frozen_family)
from raclab.errors import InvalidTypeError, InvalidValueError
from raclab.cli import main
from raclab.frozen import small_gain_indices

# The benchmark's frozen loop L(s; k) = k / ((s+1)(1+0.05s)(1+0.02s)).
PLANT_DEN = np.polymul(np.polymul([1.0, 1.0], [0.05, 1.0]), [0.02, 1.0])
# Routh on the frozen Rohrs loop: unstable for −k_y > 7800/458 (see tests/test_frozen.py).
ROHRS_CRITICAL_KY = -7800.0 / 458.0
K_R = 2.0  # k_r does not enter the frozen loop; any value


def ultimate_gain() -> float:
    """k_u from the phase crossover: Im D(jω) = 0 at ω > 0, then k_u = −Re D(jω)."""
    # D(jω) = Σ d_i (jω)^{n-i}: collect the imaginary part as a polynomial in ω
    n = PLANT_DEN.size - 1
    imag = np.zeros(n + 1)
    for i, d in enumerate(PLANT_DEN):
        power = n - i
        if power % 2 == 1:
            imag[i] = d * (1.0 if power % 4 == 1 else -1.0)
    roots = np.roots(imag)
    omega = float(max(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0))
    return float(-np.polyval(PLANT_DEN, 1j * omega).real)


def margins_at(k: float):
    return loop_margins(TransferFunction([k], PLANT_DEN))


@pytest.fixture(scope="module")
def loop():
    return actuator_poles.adaptive_loop()


@pytest.fixture(scope="module")
def designs(loop):
    """The spec-style requirements one at a time and together (searched on [0, 100])."""
    fixed = {"k_r": K_R}
    return {
        "gain_margin": design_projection(loop, parameter="k", gm_min_db=12.0, other_parameters=fixed),
        "phase_margin": design_projection(loop, parameter="k", pm_min_deg=60.0, other_parameters=fixed),
        "small_gain_index": design_projection(loop, parameter="k", rho_max=0.4, other_parameters=fixed),
        "all": design_projection(loop, parameter="k", pm_min_deg=60.0, gm_min_db=12.0,
                                 rho_max=0.4, other_parameters=fixed, ideal=1.0),
    }


# -- closed forms and definitions ------------------------------------------------------------
def test_ultimate_gain_is_74_97():
    """Phase crossover at ω² = 1.07/0.001 = 1070, where −Re D = 0.071·1070 − 1 = 74.97."""
    # exact up to the rounding of np.roots on a cubic: 1e-12 relative
    assert ultimate_gain() == pytest.approx(74.97, rel=1e-12)


def test_gain_margin_is_ultimate_gain_over_k():
    """GM(k) = k_u/k for the static-gain family (the definition behind the closed form)."""
    for k in (0.5, 3.0, 18.0, 60.0):
        # loop_margins finds the crossover as a polynomial root: 1e-12 relative
        assert margins_at(k).gain_margin == pytest.approx(ultimate_gain() / k, rel=1e-12)


def test_gain_margin_requirement_gives_closed_form_k_max(designs):
    """gm_min_db = 12 alone: k_max = k_u/10^(12/20), the gain margin binds."""
    design = designs["gain_margin"]
    # brentq with xtol 1e-12 on a k of about 19: well inside 1e-9 relative
    assert design.k_max == pytest.approx(ultimate_gain() / 10 ** (12 / 20), rel=1e-9)
    assert design.binding == "gain_margin"
    assert design.requirements["gain_margin"].value == pytest.approx(12.0, rel=1e-9)


def test_phase_margin_requirement_is_met_with_equality_at_k_max(designs):
    """PM(k_max) = 60° to 1e-9, and a loop 1e-6 beyond k_max violates it."""
    design = designs["phase_margin"]
    assert design.binding == "phase_margin"
    # the root is located to 1e-12 in k; PM has slope of order 1 deg per unit k
    assert margins_at(design.k_max).phase_margin_deg == pytest.approx(60.0, rel=1e-9)
    assert margins_at(design.k_max).phase_margin_deg >= 60.0 - 1e-9
    assert margins_at(design.k_max * (1 + 1e-6)).phase_margin_deg < 60.0


def test_small_gain_requirement_is_met_with_equality_at_k_max(loop, designs):
    """ρ(k_max) = 0.4 to 1e-9, and ρ exceeds it 1e-6 beyond k_max."""
    design = designs["small_gain_index"]
    assert design.binding == "small_gain_index"
    rho = small_gain_indices(loop, [[design.k_max, K_R], [design.k_max * (1 + 1e-6), K_R]])
    # same tolerance argument as for the phase margin
    assert rho[0] == pytest.approx(0.4, rel=1e-9)
    assert rho[1] > 0.4


def test_small_gain_index_closed_form(designs):
    """ρ(k) = sup|k/(s+1+k)·(G−1)| with G the two lags: recomputed on a dense grid at k_max."""
    k = designs["small_gain_index"].k_max
    omega = np.logspace(-2, 4, 200_001)
    s = 1j * omega
    g = 1.0 / ((1 + 0.05 * s) * (1 + 0.02 * s))
    rho = np.max(np.abs(k / (s + 1 + k) * (g - 1)))
    # a 200,001-point log grid misses the exact peak by far less than 1e-6 relative
    assert rho == pytest.approx(0.4, rel=1e-6)


def test_binding_requirement_is_the_smallest_first_failure(designs):
    """Together, k_max is the minimum of the single-requirement bounds and binding its argmin."""
    single = {name: designs[name].k_max for name in ("gain_margin", "phase_margin", "small_gain_index")}
    combined = designs["all"]
    assert combined.binding == min(single, key=single.get) == "small_gain_index"
    assert combined.k_max == pytest.approx(min(single.values()), rel=1e-12)
    for name, k in single.items():
        # the per-requirement first failures are the single designs' bounds
        assert combined.requirements[name].first_failure == pytest.approx(k, rel=1e-12)
    assert combined.requirements["small_gain_index"].slack == pytest.approx(0.0, abs=1e-9)
    assert all(check.slack > 0 for name, check in combined.requirements.items()
               if name not in ("small_gain_index", "stability"))


def test_stability_first_fails_at_the_ultimate_gain(designs):
    """The stability requirement's first failure is k_u (Routh boundary)."""
    first = designs["all"].requirements["stability"].first_failure
    # loop_margins' Routh test treats pivots below 1e-13 of the row scale as zero, which
    # moves the numerical boundary by ~1e-9 relative
    assert first == pytest.approx(ultimate_gain(), rel=1e-8)


def test_family_over_designed_set_meets_every_requirement(loop, designs):
    """Monotone figures: the frozen family over [0, k_max] meets all, its worst at k_max."""
    design = designs["all"]
    family = frozen_family(loop, [0.0, K_R], [design.k_max, K_R])
    requirements = Requirements(pm_min_deg=60.0, gm_min_db=12.0, rho_max=0.4)
    assert all(family.meets(requirements).values())
    assert not family.any_unstable
    for figure in ("phase_reserve_deg", "gain_reserve_db", "small_gain_index"):
        # every figure worsens with k, so its worst is the corner k = k_max
        assert family[figure].theta[0] == pytest.approx(design.k_max, rel=1e-12)
    assert family["small_gain_index"].value == pytest.approx(0.4, rel=1e-9)
    assert design.family.meets(requirements) == family.meets(requirements)


def test_contains_ideal_gain(loop, designs):
    """k* = a_m − a = 1 lies in [0, k_max] when k_max > 1; an ideal beyond k_max does not."""
    design = designs["all"]
    assert design.k_max > 1.0 and design.contains_ideal is True
    assert design.ideal == (1.0,)
    outside = design_projection(loop, rho_max=0.4, ideal=[1.0, 20.0])
    assert outside.contains_ideal is False
    assert designs["gain_margin"].contains_ideal is None  # no ideal given


def test_no_failure_in_search_range_returns_search_max(loop):
    """PM >= 10° holds up to 50: the bound is the search limit, and binding says so."""
    design = design_projection(loop, pm_min_deg=10.0, search_max=50.0)
    assert design.k_max == 50.0 and design.binding == "search_max"
    assert math.isnan(design.requirements["phase_margin"].first_failure)  # none in the search


def test_other_requirements_bind_where_their_figure_reaches_its_bound(loop):
    """Ms and delay-margin requirements: the figure at k_max equals the bound (1e-9)."""
    ms = design_projection(loop, ms_max=1.3)
    dm = design_projection(loop, delay_margin_min_s=0.2)
    assert ms.binding == "peak_sensitivity" and dm.binding == "delay_margin"
    # root located to 1e-12 in k; both figures have slopes of order 1 per unit k
    assert margins_at(ms.k_max).peak_sensitivity == pytest.approx(1.3, rel=1e-9)
    assert margins_at(dm.k_max).delay_margin_s == pytest.approx(0.2, rel=1e-9)


def test_to_dict_is_json_ready(designs):
    """to_dict gives plain values with every requirement, and JSON dumps it."""
    data = designs["all"].to_dict()
    assert {"k_max", "binding", "requirements", "contains_ideal", "family"} <= set(data)
    assert set(data["requirements"]) == {"phase_margin", "gain_margin", "small_gain_index",
                                         "stability"}
    assert set(data["requirements"]["phase_margin"]) >= {"value", "requirement", "slack"}
    json.dumps(data, allow_nan=True)
    assert set(REQUIREMENTS) >= set(data["requirements"])


# -- frozen family ------------------------------------------------------------------------------
def test_rohrs_family_reports_instability():
    """Rohrs loop over k_y in [−20, 0]: some frozen loop is unstable, at k_y < −7800/458."""
    loop = rohrs.rohrs_loop()
    family = frozen_family(loop, [1.14, -20.0], [1.14, 0.0])
    assert family.any_unstable and family.unstable_count > 0
    assert family.unstable_example[1] < ROHRS_CRITICAL_KY
    assert "not reserves" in family.note
    # unstable members are zero reserve, and an infinite peak
    assert family["phase_reserve_deg"].value == 0.0 and family["disk_margin"].value == 0.0
    assert family["peak_sensitivity"].value == np.inf
    assert family["peak_sensitivity"].theta[1] < ROHRS_CRITICAL_KY


def test_rohrs_family_inside_routh_bound_is_stable():
    """Over k_y in [−15, 0] every frozen Rohrs loop is stable and ρ stays below 1."""
    family = frozen_family(rohrs.rohrs_loop(), [1.14, -15.0], [1.14, 0.0])
    assert not family.any_unstable and family.unstable_example is None
    assert family["small_gain_index"].value < 1.0


def test_family_worst_values_are_exact_figures(loop):
    """Each reported worst value is the exact figure of the frozen loop at its θ̄."""
    family = frozen_family(loop, [0.0, 0.0], [10.0, 5.0], grid=9)
    assert set(family.worst) == set(FIGURES)
    for figure in ("phase_reserve_deg", "gain_reserve_db", "delay_margin_s", "peak_sensitivity",
                   "disk_margin"):
        case = family[figure]
        # the same exact computation on the same loop: rounding only
        assert getattr(margins_at(case.theta[0]), figure) == pytest.approx(case.value, rel=1e-9)
    # a free axis the loop ignores (k_r) changes nothing: worst PM is that of k = 10
    assert family["phase_reserve_deg"].value == pytest.approx(margins_at(10.0).phase_reserve_deg,
                                                              rel=1e-12)


def test_refinement_never_reports_a_better_value_than_the_grid(loop):
    """The refined worst is at least as bad as the grid's, within the box."""
    coarse = frozen_family(loop, [0.5, 0.0], [9.5, 1.0], grid=4, refine=False)
    refined = frozen_family(loop, [0.5, 0.0], [9.5, 1.0], grid=4, refine=True)
    for figure, sense in FIGURES.items():
        a, b = coarse[figure].value, refined[figure].value
        assert (b <= a) if sense == "min" else (b >= a)
        assert 0.5 <= refined[figure].theta[0] <= 9.5


def test_family_over_points_and_skipped_rows(loop):
    """points= evaluates the given rows (non-finite rows skipped), e.g. a trajectory."""
    rows = np.array([[1.0, 2.0], [4.0, 2.0], [np.nan, np.nan], [2.0, 2.0]])
    family = frozen_family(loop, points=rows)
    assert family.kind == "points" and family.evaluated == 3 and family.skipped == 1
    assert family["phase_reserve_deg"].theta == (4.0, 2.0)
    assert family["phase_reserve_deg"].value == pytest.approx(margins_at(4.0).phase_reserve_deg,
                                                              rel=1e-12)


def test_family_box_is_capped(loop):
    """A grid larger than max_loops is thinned (corners kept)."""
    family = frozen_family(loop, [0.0, 0.0], [10.0, 5.0], grid=200, max_loops=400, refine=False)
    assert family.evaluated <= 400 and family.grid_per_axis == 20


# -- several parameters ---------------------------------------------------------------------------
def test_box_design_matches_closed_form(loop):
    """Box k in [1 − s, 1 + s]: the lower end reaches GM = 12 dB at k = −10^(−12/20)."""
    box = design_projection_box(loop, [1.0, K_R], [1.0, 0.0], pm_min_deg=60.0,
                                gm_min_db=12.0, rho_max=0.4)
    # for k in (−1, 0) the Nyquist curve crosses −1/|k| at ω = 0: GM = 1/|k|
    expected = 1.0 + 10 ** (-12 / 20)
    assert box.binding == "gain_margin"
    # bisection to 1e-6 relative (documented tolerance of design_projection_box)
    assert box.scale == pytest.approx(expected, rel=2e-6)
    assert box.scale <= expected * (1 + 1e-9)
    assert box.requirements["gain_margin"].met


# -- bad input ------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs", [dict(rho_max=1.5), dict(rho_max=0.0), dict(pm_min_deg=200.0),
                                    dict(gm_min_db=-3.0), dict(ms_max=0.9), dict()])
def test_bad_requirements_raise(loop, kwargs):
    """Out-of-range requirements (or none) raise InvalidValueError naming them."""
    with pytest.raises(InvalidValueError):
        design_projection(loop, **kwargs)


def test_bad_arguments_raise(loop):
    """Unknown parameters, a search range below k_min and an infeasible start raise."""
    with pytest.raises(InvalidValueError, match="parameter"):
        design_projection(loop, parameter="z", pm_min_deg=60.0)
    with pytest.raises(InvalidValueError, match="search_max"):
        design_projection(loop, pm_min_deg=60.0, k_min=5.0, search_max=1.0)
    with pytest.raises(InvalidValueError, match="pm_min_deg"):
        design_projection(loop, pm_min_deg=60.0, k_min=20.0)
    with pytest.raises(InvalidTypeError):
        design_projection("loop", pm_min_deg=60.0)
    with pytest.raises(InvalidValueError, match="upper"):
        frozen_family(loop, [1.0, 0.0], [0.0, 0.0])
    with pytest.raises(InvalidValueError, match="points"):
        frozen_family(loop, points=np.ones((3, 5)))


# -- command line ---------------------------------------------------------------------------------
def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_json(capsys):
    """JSON gives k_max, binding, each requirement's value and slack, and contains_ideal."""
    code, out, err = run(capsys, "design", "projection", "--benchmark", "actuator-poles",
                         "--pm-min-deg", "60", "--gm-min-db", "12", "--rho-max", "0.4",
                         "--format", "json")
    data = json.loads(out)
    assert code == 0 and err == ""
    assert data["binding"] == "small_gain_index"
    assert data["k_max"] == pytest.approx(8.605249, rel=1e-6)
    assert set(data["requirements"]) == {"phase_margin", "gain_margin", "small_gain_index",
                                         "stability"}
    for check in data["requirements"].values():
        assert {"value", "requirement", "slack", "first_failure"} <= set(check)
    assert data["contains_ideal"] is True


def test_cli_table_explains_binding(capsys):
    """The table marks the binding requirement and says why it binds."""
    code, out, _ = run(capsys, "design", "projection", "--gm-min-db", "12")
    assert code == 0
    assert "<- binds" in out and "gain margin" in out
    assert "control-design quantities" in out


@pytest.mark.parametrize("argv", [
    ["--rho-max", "1.5"],
    [],
    ["--benchmark", "nope", "--pm-min-deg", "60"],
    ["--pm-min-deg", "60", "--search-max", "-1"],
    ["--pm-min-deg", "60", "--format", "csv"],
    ["--pm-min-deg", "sixty"],
])
def test_cli_bad_input_is_one_line_exit_2(capsys, argv):
    """Bad input: exit status 2 and one line on stderr."""
    code, out, err = run(capsys, "design", "projection", *argv)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith("raclab: error:")
