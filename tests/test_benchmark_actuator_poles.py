"""Tests of the actuator-poles benchmark (spec sections 9, 11 and 16)."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from raclab.benchmarks import actuator_poles as ap
from raclab.errors import InvalidTypeError, InvalidValueError
from raclab.simulate import simulate

# Output of the spec's section-11 Python listing (Chapter22_Lesson3.py), printed with repr.
LISTING = {
    "robustified": {
        "rms_error": 0.13691672155607462,
        "max_error": 0.5095292780925408,
        "rms_control": 1.2563373172459054,
        "max_k": 1.6161759838816165,
        "max_kr": 2.6718172102255844,
        "final_k": 0.04013784312695811,
        "final_kr": 0.9054830534801375,
        "phase_margin_deg_at_max_k": 123.26122966185035,
        "gain_margin_db_at_max_k": 33.32797761827889,
        "small_gain_index_at_max_k": 0.09955341711678686,
    },
    "aggressive_plain": {
        "rms_error": 0.26946419387506054,
        "max_error": 1.1463355713995254,
        "rms_control": 3.9358040585610587,
        "max_k": 10.0,
        "max_kr": 10.0,
        "final_k": 7.8730879212205505,
        "final_kr": 9.657874191576846,
        "phase_margin_deg_at_max_k": 62.19158582417371,
        "gain_margin_db_at_max_k": 17.497750596894385,
        "small_gain_index_at_max_k": 0.4429014566649106,
    },
}

# python-control 0.10.2, stability_margins(k/((s+1)(0.05s+1)(0.02s+1))) at the listing's max_k:
# (phase margin in deg, 20*log10 of the gain-margin ratio).
PYTHON_CONTROL = {
    "robustified": (123.26122880138695, 33.327977238306744),
    "aggressive_plain": (62.191586129280495, 17.49775021692225),
}

# The engine repeats the listing's float operations in its order, so agreement is bitwise
# in practice; 1e-9 only leaves room for a libm whose sin differs in the last ulp.
SIMULATION_TOL = 1e-9

# The listing reads margins off a 24000-point log grid over 1e-3..1e4 rad/s with linear
# interpolation (log-step 6.7e-4), and takes the small-gain sup over the grid points; that
# costs up to ~1e-6 relative, so the exact values are held to the listing at 1e-5.
GRID_RTOL = 1e-5


@pytest.fixture(scope="module")
def cases():
    return ap.run_cases()


# -- simulation --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["robustified", "aggressive_plain"])
def test_spec_case_reproduces_listing(cases, name):
    """Every simulation column of a spec case matches the listing's output to 1e-9."""
    row = cases.row(list(cases.case).index(name))
    for column in ap.SIMULATION_COLUMNS:
        assert row[column] == pytest.approx(LISTING[name][column], abs=SIMULATION_TOL), column
    assert row["status"] == "ok"
    assert math.isnan(row["diverged_at_s"])


def euler_by_hand(a, am, bm, tau1, tau2, gamma, sigma, lower, upper, u_max, dt, t_final,
                  amplitude=0.05, frequency=8.0):
    """The benchmark's equations (spec section 9) stepped by forward Euler in plain Python,
    one scalar at a time, in the listing's order: the reference the engine must equal."""
    x = z1 = z2 = xm = k = kr = 0.0
    energy = control = largest_error = max_k = max_kr = 0.0
    steps = int(t_final / dt)
    for step in range(steps):
        t = step * dt
        r = 1.0 + 0.30 * math.sin(0.50 * t) + 0.15 * math.sin(1.70 * t)
        d = amplitude * math.sin(frequency * t)
        e = x - xm
        u = max(-u_max, min(u_max, -k * x + kr * r))
        rates = (-a * x + z2 + d, (-z1 + u) / tau1, (-z2 + z1) / tau2, -am * xm + bm * r,
                 gamma * x * e - sigma * k, -gamma * r * e - sigma * kr)
        x, z1, z2, xm = (value + dt * rate for value, rate in zip((x, z1, z2, xm), rates))
        k = max(lower, min(upper, k + dt * rates[4]))
        kr = max(lower, min(upper, kr + dt * rates[5]))
        energy += e * e * dt
        control += u * u * dt
        largest_error = max(largest_error, abs(e))
        max_k, max_kr = max(max_k, k), max(max_kr, kr)
    return {"rms_error": math.sqrt(energy / (steps * dt)), "max_error": largest_error,
            "rms_control": math.sqrt(control / (steps * dt)), "max_k": max_k, "max_kr": max_kr,
            "final_k": k, "final_kr": kr}


@pytest.mark.parametrize("settings", [
    dict(gamma=8.0, sigma=0.15),
    dict(gamma=60.0, sigma=0.0, k_bounds=(0.0, 2.0), u_max=1.5),  # box and saturation bind
    dict(gamma=30.0, sigma=0.05, k_bounds=(-6.0, 6.0), a=5.0, am=1.0, bm=1.0),  # k̂ < 0
    dict(gamma=30.0, sigma=0.05, k_bounds=(-4.0, 4.0), a=-0.5, am=3.0, bm=1.0),  # a < 0
    dict(gamma=5.0, sigma=0.3, tau1=0.2, tau2=0.01, dt=1e-3, disturbance_amplitude=0.5,
         disturbance_frequency_rad_s=0.0),
])
def test_run_is_the_listing_arithmetic_bit_for_bit(settings):
    """run() through the general engine gives, to the bit, the figures of the benchmark's
    equations stepped by hand: the order of updates, the clamps and the largest k of the
    listing (max_k from 0, signed: a box below 0 lets k̂ go negative)."""
    full = dict(a=1.0, am=2.0, bm=2.0, tau1=0.05, tau2=0.02, k_bounds=(0.0, 10.0), u_max=30.0,
                dt=5e-4, t_final=2.0, disturbance_amplitude=0.05,
                disturbance_frequency_rad_s=8.0) | settings
    table = ap.run(**full)
    lower, upper = full.pop("k_bounds")
    want = euler_by_hand(full["a"], full["am"], full["bm"], full["tau1"], full["tau2"],
                         full["gamma"], full["sigma"], lower, upper, full["u_max"], full["dt"],
                         full["t_final"], full["disturbance_amplitude"],
                         full["disturbance_frequency_rad_s"])
    for column, value in want.items():
        assert getattr(table, column)[0] == value, column
    assert table.status[0] == "ok"


def test_max_k_is_the_largest_k_not_the_largest_magnitude():
    """With k* = a_m − a < 0 the estimate goes negative: max_k is the listing's signed
    largest k (0, where it starts), while the engine's max |k̂| is larger."""
    settings = dict(gamma=30.0, sigma=0.05, k_bounds=(-6.0, 6.0), a=5.0, am=1.0, bm=1.0)
    table = ap.run(**settings, t_final=2.0)
    result = simulate(ap.adaptive_loop(**settings), t_final=2.0, dt=5e-4)
    assert table.max_k[0] == 0.0 == result.theta_max[0, 0]
    assert result.theta_min[0, 0] < -0.5 and result.theta_max_abs[0, 0] == -result.theta_min[0, 0]


def test_run_cases_rows_follow_cases_constant(cases):
    """run_cases gives one row per entry of CASES, in order, with its gamma and sigma."""
    assert list(cases.case) == [name for name, _, _ in ap.CASES]
    assert list(cases.gamma) == [gamma for _, gamma, _ in ap.CASES]
    assert list(cases.sigma) == [sigma for _, _, sigma in ap.CASES]
    assert set(cases.dt) == {5e-4} and set(cases.t_final) == {20.0}


def test_run_defaults_are_the_robustified_case(cases):
    """run() with no arguments reproduces the robustified row bit for bit."""
    single = ap.run()
    for column in ap.SIMULATION_COLUMNS:
        # same scenario through the same kernel: identical floats
        assert getattr(single, column)[0] == getattr(cases, column)[0]


def test_run_cases_overrides_shared_settings():
    """run_cases(dt=..., t_final=...) runs both cases with those settings."""
    table = ap.run_cases(dt=1e-3, t_final=5.0)
    assert len(table) == 2
    assert set(table.dt) == {1e-3} and set(table.t_final) == {5.0}
    assert list(table.status) == ["ok", "ok"]


def test_run_cases_refuses_array_settings():
    """run_cases takes shared scalars only and names the offending argument."""
    with pytest.raises(ValueError, match=r"^dt:"):
        ap.run_cases(dt=[1e-3, 5e-4])
    with pytest.raises(ValueError, match=r"^k_bounds:"):
        ap.run_cases(k_bounds=[[0.0, 10.0], [0.0, 5.0]])


def test_batch_rows_equal_individual_runs():
    """A batch of gammas gives exactly the rows of one run per gamma."""
    gammas = [0.0, 2.0, 8.0, 25.0, 60.0]
    batch = ap.run(gamma=gammas, sigma=0.05, t_final=5.0)
    for i, gamma in enumerate(gammas):
        single = ap.run(gamma=gamma, sigma=0.05, t_final=5.0)
        for column in ap.SIMULATION_COLUMNS + ap.CSV_COLUMNS[-3:]:
            # scenarios are independent in the kernel and the frozen analysis: exact equality
            assert getattr(batch, column)[i] == getattr(single, column)[0], (gamma, column)


def test_arguments_broadcast_to_flattened_batch():
    """Arrays broadcast with numpy rules; the batch is flattened in C order."""
    gamma = np.array([[1.0], [2.0], [3.0]])
    sigma = np.array([0.0, 0.1])
    table = ap.run(gamma=gamma, sigma=sigma, t_final=1.0)
    assert len(table) == 6
    np.testing.assert_array_equal(table.gamma, np.repeat([1.0, 2.0, 3.0], 2))
    np.testing.assert_array_equal(table.sigma, np.tile([0.0, 0.1], 3))
    np.testing.assert_array_equal(table.tau1, np.full(6, 0.05))
    assert list(table.case) == [f"scenario_{i}" for i in range(6)]
    for name in table.columns:
        assert getattr(table, name).shape == (6,)


def test_k_bounds_and_dt_may_vary_per_scenario():
    """k_bounds pairs (last axis 2) and dt broadcast like the other arguments."""
    table = ap.run(gamma=60.0, sigma=0.0, k_bounds=[[0.0, 10.0], [0.0, 2.0]], dt=[5e-4, 1e-3],
                   t_final=5.0)
    np.testing.assert_array_equal(table.k_upper, [10.0, 2.0])
    np.testing.assert_array_equal(table.dt, [5e-4, 1e-3])
    assert table.max_k[1] <= 2.0 and table.max_kr[1] <= 2.0
    assert table.max_k[0] > 2.0


def test_projection_keeps_estimates_in_box():
    """Both estimates stay inside k_bounds, and the aggressive case reaches its upper edge."""
    table = ap.run(gamma=60.0, sigma=0.0, k_bounds=(0.5, 3.0), t_final=10.0)
    assert 0.5 <= table.final_k[0] <= 3.0 and 0.5 <= table.final_kr[0] <= 3.0
    assert table.max_k[0] == 3.0


# -- divergence --------------------------------------------------------------------------
def test_divergence_is_a_status_and_spares_the_batch():
    """A scenario that diverges is 'diverged' with a time; the others are intact."""
    # an unstable plant (a = −3) that the projection (k <= 1) keeps from being stabilized
    table = ap.run(gamma=60.0, sigma=0.0, a=[1.0, -3.0], k_bounds=[(0.0, 10.0), (0.0, 1.0)],
                   names=["fine", "unstable"])
    assert list(table.status) == ["ok", "diverged"]
    assert math.isnan(table.diverged_at_s[0])
    when = table.diverged_at_s[1]
    assert 0.0 < when <= 20.0
    # the run stops at the end of an Euler step; 1e-9 absorbs the rounding of when/dt
    assert abs(when / 5e-4 - round(when / 5e-4)) < 1e-9
    for column in ap.SIMULATION_COLUMNS:
        assert table.row(0)[column] == pytest.approx(LISTING["aggressive_plain"][column],
                                                     abs=SIMULATION_TOL)
    # never a silent NaN: the metrics up to the divergence time are all numbers (the frozen
    # loop at k = 1, L = 1/((s − 3)(...)) with |L| < 1, has no crossover: PM = inf)
    for column in ap.CSV_COLUMNS[1:]:
        assert not math.isnan(table.row(1)[column]), column


def test_diverged_row_survives_serialization():
    """A diverged row keeps its status and time through to_dict and to_json."""
    table = ap.run(a=-3.0, k_bounds=(0.0, 1.0))
    data = json.loads(table.to_json())
    assert data["status"] == ["diverged"]
    assert data["diverged_at_s"][0] == pytest.approx(table.diverged_at_s[0])


# -- validation --------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, name", [
    ({"dt": 0.0}, "dt"),
    ({"dt": -1e-3}, "dt"),
    ({"dt": 30.0}, "dt"),
    ({"dt": 0.2}, "dt"),           # forward Euler cannot follow the 20 ms pole
    ({"am": -2.0}, "am"),          # an unstable reference model
    ({"dt": [1e-3, 2.0], "t_final": [5.0, 1.0]}, "dt"),
    ({"t_final": 0.0}, "t_final"),
    ({"t_final": math.inf}, "t_final"),
    ({"tau1": 0.0}, "tau1"),
    ({"tau2": [0.02, -0.02]}, "tau2"),
    ({"gamma": -1.0}, "gamma"),
    ({"sigma": -0.1}, "sigma"),
    ({"u_max": 0.0}, "u_max"),
    ({"a": math.nan}, "a"),
    ({"am": math.inf}, "am"),
    ({"bm": [1.0, math.nan]}, "bm"),
    ({"k_bounds": (5.0, 1.0)}, "k_bounds"),
    ({"k_bounds": (1.0, 2.0, 3.0)}, "k_bounds"),
    ({"k_bounds": 1.0}, "k_bounds"),
    ({"gamma": [1.0, 2.0], "sigma": [0.1, 0.2, 0.3]}, "shapes"),
    ({"gamma": []}, "shapes"),
    ({"gamma": [1.0, 2.0], "names": ["only_one"]}, "names"),
    ({"names": [""]}, "names"),
])
def test_bad_values_raise_naming_the_argument(kwargs, name):
    """An out-of-range or non-finite value raises InvalidValueError naming its argument."""
    with pytest.raises(InvalidValueError, match=rf"^{name}: expected .*, received "):
        ap.run(**kwargs)


@pytest.mark.parametrize("kwargs, name", [
    ({"gamma": "8"}, "gamma"),
    ({"a": 1j}, "a"),
    ({"tau1": [0.05, None]}, "tau1"),
    ({"names": 3}, "names"),
])
def test_bad_types_raise_naming_the_argument(kwargs, name):
    """A non-numeric value raises InvalidTypeError (a TypeError) naming its argument."""
    with pytest.raises(InvalidTypeError, match=rf"^{name}: expected"):
        ap.run(**kwargs)


def test_error_shows_the_offending_entry():
    """The message of an array argument shows the first entry that fails."""
    with pytest.raises(ValueError, match=r"received -0\.5$"):
        ap.run(tau1=[0.05, -0.5, -0.7])


# -- table ---------------------------------------------------------------------------------
def test_csv_header_and_six_decimal_rows(cases):
    """to_csv writes the listing's header and each number with six decimals."""
    lines = cases.to_csv().splitlines()
    assert lines[0] == ("case,rms_error,max_error,rms_control,max_k,max_kr,final_k,final_kr,"
                        "phase_margin_deg_at_max_k,gain_margin_db_at_max_k,"
                        "small_gain_index_at_max_k,status")
    assert ",".join(ap.CSV_COLUMNS) + ",status" == lines[0]
    assert len(lines) == 3
    # the simulation part of the listing's printed rows, digit for digit
    assert lines[1].startswith("robustified,0.136917,0.509529,1.256337,1.616176,2.671817,"
                               "0.040138,0.905483,")
    assert lines[2].startswith("aggressive_plain,0.269464,1.146336,3.935804,10.000000,"
                               "10.000000,7.873088,9.657874,")
    for line in lines[1:]:
        fields = line.split(",")
        assert len(fields) == len(ap.CSV_COLUMNS) + 1 and fields[-1] == "ok"
        assert all(re.fullmatch(r"-?\d+\.\d{6}", value) for value in fields[1:-1]), line


def test_csv_writes_non_finite_like_the_listing(cases):
    """NaN is written N/A and infinity as 'infinity', as the listing prints them."""
    edited = dataclasses.replace(cases, gain_margin_db_at_max_k=np.array([math.inf, 1.0]),
                                 phase_margin_deg_at_max_k=np.array([math.nan, 2.0]))
    first = edited.to_csv().splitlines()[1].split(",")
    assert first[ap.CSV_COLUMNS.index("gain_margin_db_at_max_k")] == "infinity"
    assert first[ap.CSV_COLUMNS.index("phase_margin_deg_at_max_k")] == "N/A"
    data = json.loads(edited.to_json())
    assert data["gain_margin_db_at_max_k"][0] == "infinity"
    assert data["phase_margin_deg_at_max_k"][0] is None


def test_row_dict_and_json_agree(cases):
    """row(i), to_dict() and to_json() carry the same values under the same names."""
    data = cases.to_dict()
    assert list(data) == list(cases.columns)
    assert all(len(values) == len(cases) for values in data.values())
    row = cases.row(1)
    assert math.isnan(row.pop("diverged_at_s")) and math.isnan(data["diverged_at_s"][1])
    assert row == {name: values[1] for name, values in data.items() if name != "diverged_at_s"}
    assert cases.row(-1)["case"] == "aggressive_plain"
    decoded = json.loads(cases.to_json())
    assert decoded["case"] == data["case"]
    assert decoded["rms_error"] == data["rms_error"]
    assert decoded["diverged_at_s"] == [None, None]  # NaN (no divergence) is null in JSON
    with pytest.raises(IndexError):
        cases.row(2)


def test_to_dataframe_has_one_row_per_scenario(cases):
    """to_dataframe gives a DataFrame with every column and one row per scenario."""
    pytest.importorskip("pandas")
    frame = cases.to_dataframe()
    assert frame.shape == (2, len(cases.columns))
    assert list(frame.columns) == list(cases.columns)
    assert frame["case"].tolist() == ["robustified", "aggressive_plain"]
    np.testing.assert_array_equal(frame["max_k"].to_numpy(), cases.max_k)


def test_table_is_immutable(cases):
    """Columns are read-only arrays and attributes cannot be rebound."""
    with pytest.raises(ValueError):
        cases.rms_error[0] = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cases.rms_error = np.zeros(2)


def test_table_validates_its_columns(cases):
    """A table with ragged columns or an unknown status is refused, naming the column."""
    with pytest.raises(ValueError, match=r"^max_k:"):
        dataclasses.replace(cases, max_k=np.zeros(3))
    with pytest.raises(ValueError, match=r"^status:"):
        dataclasses.replace(cases, status=np.array(["ok", "exploded"]))
    with pytest.raises(ValueError, match=r"^diverged_at_s:"):
        dataclasses.replace(cases, diverged_at_s=np.array([1.0, math.nan]))


# -- frozen loop -----------------------------------------------------------------------------
def test_frozen_loop_is_the_spec_loop():
    """frozen_loop evaluates to k/((s+a)(1+tau1 s)(1+tau2 s)) member by member."""
    k = np.array([0.5, 3.0, 10.0])
    a = np.array([1.0, -0.5, 2.0])
    tau1 = np.array([0.05, 0.1, 0.01])
    tau2 = np.array([0.02, 0.03, 0.2])
    loop = ap.frozen_loop(k, a, tau1, tau2)
    assert loop.is_batched and loop.num.shape == (3, 1) and loop.den.shape == (3, 4)
    s = np.array([0.3j, 2.0 + 1.0j, 40.0j])
    expected = k[:, None] / ((s + a[:, None]) * (1 + tau1[:, None] * s) * (1 + tau2[:, None] * s))
    # the same rational function in expanded form: rounding only
    np.testing.assert_allclose(loop(s), expected, rtol=1e-12)
    assert ap.frozen_loop(2.0, 1.0, 0.05, 0.02).batch_size == 1


def test_neglected_poles_weight_is_the_relative_error():
    """neglected_actuator_poles evaluates to 1/((1+tau1 s)(1+tau2 s)) - 1."""
    tau1 = np.array([0.05, 0.2])
    tau2 = np.array([0.02, 0.01])
    weight = ap.neglected_actuator_poles(tau1, tau2)
    s = np.array([0.01j, 1.0j, 100.0j, 1e4j])
    expected = 1.0 / ((1 + tau1[:, None] * s) * (1 + tau2[:, None] * s)) - 1.0
    # expanded vs factored form; 1e-12 relative is rounding (|W| >= ~1e-3 on these points)
    np.testing.assert_allclose(weight(s), expected, rtol=1e-12)


@pytest.mark.parametrize("name", ["robustified", "aggressive_plain"])
def test_frozen_margins_match_python_control(cases, name):
    """PM and GM at max_k agree with python-control's stability_margins on the same loop."""
    control = pytest.importorskip("control")
    i = list(cases.case).index(name)
    loop = ap.frozen_loop(cases.max_k[i], cases.a[i], cases.tau1[i], cases.tau2[i])[0]
    gm, pm, *_ = control.stability_margins(loop.to_control())
    # both solve polynomial equations for the crossovers: agreement to root-finding rounding
    assert cases.phase_margin_deg_at_max_k[i] == pytest.approx(pm, rel=1e-9)
    assert cases.gain_margin_db_at_max_k[i] == pytest.approx(20 * math.log10(gm), rel=1e-9)
    stored_pm, stored_gm_db = PYTHON_CONTROL[name]
    assert cases.phase_margin_deg_at_max_k[i] == pytest.approx(stored_pm, rel=1e-9)
    assert cases.gain_margin_db_at_max_k[i] == pytest.approx(stored_gm_db, rel=1e-9)


def test_gain_margin_closed_form(cases):
    """GM equals the closed form at the phase crossover w^2 = (1 + a(tau1+tau2))/(tau1 tau2)."""
    a, tau1, tau2, k = cases.a, cases.tau1, cases.tau2, cases.max_k
    w2 = (1.0 + a * (tau1 + tau2)) / (tau1 * tau2)
    # there Im D(jw) = 0 and D(jw) = a - (tau1 + tau2 + a tau1 tau2) w^2 < 0
    ratio = ((tau1 + tau2 + a * tau1 * tau2) * w2 - a) / k
    # closed form vs root finding: rounding only
    np.testing.assert_allclose(cases.gain_margin_db_at_max_k, 20 * np.log10(ratio), rtol=1e-12)


@pytest.mark.parametrize("name", ["robustified", "aggressive_plain"])
def test_frozen_metrics_agree_with_listing_grid(cases, name):
    """The exact frozen figures agree with the listing's grid-read ones to 1e-5 relative."""
    row = cases.row(list(cases.case).index(name))
    for column in ap.CSV_COLUMNS[-3:]:
        assert row[column] == pytest.approx(LISTING[name][column], rel=GRID_RTOL), column


def test_small_gain_index_is_the_supremum(cases):
    """The index equals |Delta_m T0| at its frequency and bounds it on a dense grid."""
    from raclab.lti import TransferFunction, complementary_sensitivity
    from raclab.uncertainty import small_gain_index

    k, a = cases.max_k, cases.a
    nominal = complementary_sensitivity(
        TransferFunction(k[:, None], np.column_stack([np.ones(2), a])))
    weight = ap.neglected_actuator_poles(cases.tau1, cases.tau2)
    index = small_gain_index(nominal, weight)
    np.testing.assert_array_equal(index.value, cases.small_gain_index_at_max_k)
    omega = np.asarray(index.frequency_rad_s, dtype=float)
    for i in range(2):
        at_peak = abs(weight[i](1j * omega[i]) * nominal[i](1j * omega[i]))
        # definition check: the reported value is attained at the reported frequency
        assert cases.small_gain_index_at_max_k[i] == pytest.approx(at_peak, rel=1e-9)
    grid = np.logspace(-3, 5, 200_001)
    sampled = np.abs(weight(1j * grid) * nominal(1j * grid)).max(axis=1)
    # a sup is never below a sample of the function; 1e-12 is rounding
    assert np.all(cases.small_gain_index_at_max_k >= sampled * (1 - 1e-12))


def test_robustified_case_keeps_more_reserve(cases):
    """As the spec's section 16 reports: the robustified loop keeps more frozen reserve."""
    robust, aggressive = 0, 1
    assert cases.max_k[aggressive] == 10.0  # the projection limit
    assert cases.phase_margin_deg_at_max_k[robust] > cases.phase_margin_deg_at_max_k[aggressive]
    assert cases.gain_margin_db_at_max_k[robust] > cases.gain_margin_db_at_max_k[aggressive]
    assert (cases.small_gain_index_at_max_k[robust]
            < cases.small_gain_index_at_max_k[aggressive] < 1.0)
    assert cases.rms_error[robust] < cases.rms_error[aggressive]
    assert cases.rms_control[robust] < cases.rms_control[aggressive]
