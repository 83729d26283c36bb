"""Tests of the parameter-drift example (spec sections 3.4 and 17) and its leakage cure."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from raclab.benchmarks import drift as dr
from raclab.errors import InvalidTypeError, InvalidValueError

THETA_STAR = 2.0

# RK4's global error is O(dt^4) (local O(dt^5)); at dt = 1e-3 with derivatives of order 1
# that is ~1e-12. Rounding adds at most ~ulp(8) = 1.8e-15 per step, 1.8e-9 in the worst case
# of 1e6 steps all rounding the same way, i.e. 2.4e-10 relative to theta_hat >= 3; 1e-9
# relative covers both with room.
RK4_RTOL = 1e-9

# epsilon = (theta_star - theta_hat) u + d, so its error is the theta_hat error times
# u <= 1: at most RK4_RTOL * max|theta_hat| (< 8) = 8e-9.
RK4_EPS_ATOL = 1e-8


@pytest.fixture(scope="module")
def drift():
    """The default run: gamma = 1, sigma = 0, theta0 = theta_star + 1, RK4, dt = 1e-3."""
    return dr.run(theta_star=THETA_STAR, record_every=100)


@pytest.fixture(scope="module")
def leakage():
    """The same example with sigma = 0.01 and 0.1 in one batch."""
    return dr.run(theta_star=THETA_STAR, sigma=[0.01, 0.1])


# -- closed form -------------------------------------------------------------------------
def test_default_closed_form_is_quarter_power():
    """With the defaults the exact solution is theta_star + (1+t)^(1/4), eps = (1/4)(1+t)^(-1/4)."""
    t = np.array([0.0, 1.0, 15.0, 80.0, 1000.0])
    # Same formula evaluated two ways: only rounding separates them.
    np.testing.assert_allclose(dr.closed_form(t, theta_star=THETA_STAR),
                               THETA_STAR + (1.0 + t) ** 0.25, rtol=1e-14)
    np.testing.assert_allclose(dr.closed_form_epsilon(t, theta_star=THETA_STAR),
                               0.25 * (1.0 + t) ** -0.25, rtol=1e-13)


@pytest.mark.parametrize("gamma", [0.5, 1.0, 3.0])
def test_closed_form_solves_the_error_equation(gamma):
    """The closed form satisfies theta~' = -gamma u^2 theta~ + gamma u d and eps = -theta~ u + d."""
    t = np.linspace(0.0, 50.0, 501)
    theta0 = -1.0
    step = 1e-5
    theta = dr.closed_form(t, theta_star=THETA_STAR, gamma=gamma, theta0=theta0)
    rate = (dr.closed_form(t + step, theta_star=THETA_STAR, gamma=gamma, theta0=theta0)
            - dr.closed_form(t - step, theta_star=THETA_STAR, gamma=gamma, theta0=theta0)
            ) / (2 * step)
    u, d = (1.0 + t) ** -0.5, 1.25 * (1.0 + t) ** -0.25
    # Central difference: truncation ~ step^2 |theta'''| ~ 1e-10, rounding ~ 1e-16/step = 1e-11.
    np.testing.assert_allclose(rate, gamma * u * ((THETA_STAR - theta) * u + d), atol=1e-8)
    # Algebraic identity, rounding only.
    np.testing.assert_allclose(
        dr.closed_form_epsilon(t, theta_star=THETA_STAR, gamma=gamma, theta0=theta0),
        (THETA_STAR - theta) * u + d, atol=1e-14)
    assert theta[0] == pytest.approx(theta0, abs=1e-15)  # the initial condition, exactly


def test_rk4_matches_closed_form(drift):
    """RK4 at dt = 1e-3 matches theta_star + (1+t)^(1/4) to 1e-9 relative over [0, 1000]."""
    assert drift.t[0] == 0.0 and drift.t[-1] == 1000.0
    np.testing.assert_allclose(drift.theta_hat[0], THETA_STAR + (1.0 + drift.t) ** 0.25,
                               rtol=RK4_RTOL)
    np.testing.assert_allclose(drift.theta_hat, drift.closed_form(), rtol=RK4_RTOL)


def test_rk4_epsilon_matches_closed_form(drift):
    """The recorded output error matches (1/4)(1+t)^(-1/4)."""
    np.testing.assert_allclose(drift.epsilon[0], 0.25 * (1.0 + drift.t) ** -0.25,
                               rtol=0, atol=RK4_EPS_ATOL)
    np.testing.assert_allclose(drift.epsilon, drift.closed_form_epsilon(), rtol=0,
                               atol=RK4_EPS_ATOL)


def test_rk4_converges_at_fourth_order():
    """Halving the RK4 step divides the closed-form error by 2^4 = 16."""
    errors = [np.abs(run.theta_hat - run.closed_form()).max()
              for run in (dr.run(dt=0.1, t_final=100.0), dr.run(dt=0.05, t_final=100.0))]
    # The asymptotic ratio is 16; at these steps the O(dt^5) remainder shifts it by < 3 %.
    assert errors[0] / errors[1] == pytest.approx(16.0, rel=0.03)


def test_euler_matches_closed_form_to_first_order():
    """Forward Euler stays within dt/8 of the closed form, and its error halves with dt."""
    errors = []
    for dt in (1e-3, 5e-4):
        run = dr.run(dt=dt, method="euler")
        error = np.abs(run.theta_hat - run.closed_form()).max()
        # The error equation is contractive (-u^2 e), so |e| <= (dt/2) int_0^inf |theta''| dt
        # = (dt/2)(3/16)(4/3) = dt/8 to first order in dt.
        assert error < dt / 8
        errors.append(error)
    # First order: ratio 2 up to the O(dt^2) remainder, < 1 % at these steps.
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.01)


@pytest.mark.parametrize("gamma", [0.5, 2.0, 10.0])
def test_rk4_matches_general_gain_closed_form(gamma):
    """For any gamma and theta0 the run matches c(1+t)^(1/4) + (theta~0 - c)(1+t)^(-gamma)."""
    run = dr.run(gamma=gamma, theta0=0.0, t_final=200.0)
    # RK4 as above; gamma = 10 makes the early transient 10x stiffer, still gamma*dt = 0.01.
    np.testing.assert_allclose(run.theta_hat, run.closed_form(), rtol=RK4_RTOL, atol=1e-12)
    assert run.status[0] == "ok" and run.drifting[0]


# -- drift and leakage ---------------------------------------------------------------------
def test_plain_law_drifts_while_error_vanishes(drift):
    """With sigma = 0 theta_hat keeps growing (to theta_star + 1001^(1/4)) while |eps| -> 0."""
    theta, eps = drift.theta_hat[0], drift.epsilon[0]
    # Closed-form value at t = 1000, at the RK4 tolerance.
    assert drift.final_theta_hat[0] - THETA_STAR == pytest.approx(1001 ** 0.25, rel=RK4_RTOL)
    assert drift.final_theta_hat[0] - THETA_STAR == pytest.approx(5.6248, abs=1e-4)  # 4 digits
    assert np.all(np.diff(theta) > 0)  # increasing at every recorded sample
    assert np.all(np.diff(np.abs(eps)) < 0)  # the error shrinks monotonically
    assert drift.final_abs_epsilon[0] == pytest.approx(0.25 * 1001 ** -0.25, abs=RK4_EPS_ATOL)
    assert eps[0] == pytest.approx(0.25, abs=RK4_EPS_ATOL)  # eps(1000) is 5.6x smaller
    assert drift.max_abs_theta_hat[0] == drift.final_theta_hat[0]
    assert drift.status[0] == "ok" and drift.drifting[0]
    assert drift.leakage_bound[0] == np.inf


def test_leakage_stays_below_its_bound(leakage):
    """With sigma > 0, max |theta_hat| stays below the analytical leakage bound."""
    assert list(leakage.status) == ["ok", "ok"] and not leakage.drifting.any()
    assert np.all(leakage.max_abs_theta_hat <= leakage.leakage_bound)
    # sigma = 0.1: theta_hat falls from theta0 = 3 at once (rate -0.05 at t = 0), so the max
    # is the start; the bound is 2 + (5/16) 3^(3/4) 10^(1/4) = 3.26675.
    assert leakage.max_abs_theta_hat[1] == 3.0
    assert leakage.leakage_bound[1] == pytest.approx(3.26675, abs=1e-5)
    # sigma = 0.01: theta_hat first rises above theta0, so the bound is doing work there.
    assert 3.0 < leakage.max_abs_theta_hat[0] < leakage.leakage_bound[0] < 4.3
    # Without excitation leakage forgets theta_star: theta_hat heads to 0, not to 2.
    assert np.all(np.abs(leakage.final_theta_hat) < [1.0, 0.1])


def test_leakage_bound_peak_is_the_supremum():
    """(5/16) 3^(3/4) (gamma/sigma)^(1/4) is sup_x (5/4) gamma x^3 / (sigma + gamma x^4)."""
    gamma, sigma = 2.0, 0.3
    x = np.linspace(0.0, 3.0, 300_001)
    supremum = np.max(1.25 * gamma * x ** 3 / (sigma + gamma * x ** 4))
    bound = dr.leakage_bound(theta_star=0.0, gamma=gamma, sigma=sigma, theta0=0.0)
    # The peak is smooth, so a grid step of 1e-5 misses it by O(1e-10) relative.
    assert bound == pytest.approx(supremum, rel=1e-9)


def test_batch_of_sigmas_equals_single_runs(leakage):
    """Each row of a batch equals the run of that scenario alone."""
    for i, sigma in enumerate(leakage.sigma):
        single = dr.run(theta_star=THETA_STAR, sigma=float(sigma))
        # Every row performs the same float operations whatever the batch: exact equality.
        np.testing.assert_array_equal(leakage.theta_hat[i], single.theta_hat[0])
        np.testing.assert_array_equal(leakage.epsilon[i], single.epsilon[0])
        assert leakage.max_abs_theta_hat[i] == single.max_abs_theta_hat[0]
        assert leakage.status[i] == single.status[0]


def test_arguments_broadcast_to_flattened_batch():
    """gamma of shape (2, 1) and sigma of shape (3,) give 6 rows in C order."""
    run = dr.run(gamma=[[1.0], [2.0]], sigma=[0.0, 0.1, 0.2], t_final=10.0, dt=1e-2)
    assert len(run) == 6
    assert run.theta_hat.shape == run.epsilon.shape == (6, run.t.size)
    np.testing.assert_array_equal(run.gamma, [1, 1, 1, 2, 2, 2])
    np.testing.assert_array_equal(run.sigma, [0, 0.1, 0.2] * 2)
    np.testing.assert_array_equal(run.theta0, np.full(6, THETA_STAR + 1.0))


def test_divergence_is_a_status_not_an_exception():
    """An unstable Euler step (gamma dt = 100) yields status 'diverged', not NaN figures."""
    run = dr.run(gamma=[1.0, 1e5], method="euler", t_final=10.0)
    assert list(run.status) == ["ok", "diverged"] and list(run.drifting) == [True, False]
    assert np.isnan(run.diverged_at_s[0]) and 0.0 < run.diverged_at_s[1] < 10.0
    assert np.isnan(run.theta_hat[1, -1]) and run.max_abs_theta_hat[1] == np.inf
    data = json.loads(run.to_json())
    assert data["final_theta_hat"][1] is None and data["max_abs_theta_hat"][1] == "infinity"


# -- time grid and recording ---------------------------------------------------------------
def test_default_records_about_a_thousand_intervals():
    """By default about 1000 intervals are recorded, from 0 to t_final inclusive."""
    run = dr.run(t_final=10.0)
    assert run.steps == 10_000 and run.record_every == 10
    np.testing.assert_allclose(run.t, np.linspace(0.0, 10.0, 1001), rtol=0, atol=1e-12)


def test_final_step_is_always_recorded():
    """When record_every does not divide the steps, t_final is still the last sample."""
    run = dr.run(t_final=1.0, dt=0.1, record_every=4)
    np.testing.assert_allclose(run.t, [0.0, 0.4, 0.8, 1.0], rtol=0, atol=1e-15)
    assert run.theta_hat[0, -1] == run.final_theta_hat[0]


def test_step_is_adjusted_to_end_at_t_final():
    """dt that does not divide t_final is rounded to t_final / round(t_final / dt)."""
    run = dr.run(t_final=1.0, dt=0.3, record_every=1)
    assert run.steps == 3 and run.t[-1] == 1.0


# -- validation and serialization ----------------------------------------------------------
@pytest.mark.parametrize("kwargs, name", [
    ({"dt": 0.0}, "dt"),
    ({"dt": -1e-3}, "dt"),
    ({"dt": 2000.0}, "dt"),
    ({"t_final": 0.0}, "t_final"),
    ({"t_final": -5.0}, "t_final"),
    ({"sigma": -0.1}, "sigma"),
    ({"sigma": [0.1, -0.1]}, "sigma"),
    ({"gamma": 0.0}, "gamma"),
    ({"gamma": -1.0}, "gamma"),
    ({"method": "rk45"}, "method"),
    ({"theta_star": np.nan}, "theta_star"),
    ({"theta0": np.inf}, "theta0"),
    ({"record_every": 0}, "record_every"),
    ({"dt": [1e-3, 1e-2]}, "dt"),
    ({"gamma": [1.0, 2.0], "sigma": [0.0, 0.1, 0.2]}, "shapes"),
])
def test_bad_values_raise_naming_the_argument(kwargs, name):
    """An out-of-range value raises InvalidValueError whose message starts with the name."""
    with pytest.raises(InvalidValueError, match=rf"^{name}: expected "):
        dr.run(**kwargs)


@pytest.mark.parametrize("kwargs, name", [
    ({"method": 4}, "method"),
    ({"gamma": "fast"}, "gamma"),
    ({"record_every": 1.5}, "record_every"),
    ({"record_every": True}, "record_every"),
])
def test_bad_types_raise_naming_the_argument(kwargs, name):
    """A value of the wrong type raises InvalidTypeError whose message starts with the name."""
    with pytest.raises(InvalidTypeError, match=rf"^{name}: expected "):
        dr.run(**kwargs)


def test_closed_form_refuses_leakage_rows(leakage):
    """The closed form belongs to the plain law, so rows with sigma > 0 are refused."""
    with pytest.raises(InvalidValueError, match=r"^sigma: expected 0 in every row"):
        leakage.closed_form()


def test_to_dict_and_json_agree(leakage):
    """to_dict has every field; to_json is strict JSON of the same values, NaN as null."""
    data = leakage.to_dict()
    assert list(data) == [field.name for field in dataclasses.fields(leakage)]
    assert data["method"] == "rk4" and data["status"] == ["ok", "ok"]
    assert np.shape(data["theta_hat"]) == leakage.theta_hat.shape
    parsed = json.loads(leakage.to_json())
    # NaN (no divergence) becomes null; every other value here is finite and survives exactly.
    assert parsed.pop("diverged_at_s") == [None, None]
    data.pop("diverged_at_s")
    assert parsed == data


def test_result_is_immutable(drift):
    """The result's fields cannot be reassigned and its arrays are read-only."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        drift.sigma = np.zeros(1)
    with pytest.raises(ValueError):
        drift.theta_hat[0, 0] = 0.0


def test_result_validates_its_shapes(drift):
    """Building a result with a trajectory of the wrong length names the field."""
    with pytest.raises(InvalidValueError, match=r"^epsilon: expected"):
        dataclasses.replace(drift, epsilon=drift.epsilon[:, :-1])
