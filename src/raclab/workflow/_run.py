"""Steps J–L of the workflow: the nonlinear simulation (status, tracking, effort, saturation,
parameter rate), the monitoring of the frozen loop and of V(t) along the run, and what frozen
margins cannot show (a common Lyapunov function, slow variation, bandwidth separation)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..certificates import (bandwidth_separation, closed_loop_matrices, common_lyapunov,
                            slow_variation_bound)
from ..errors import RaclabError
from ..frozen import frozen_trajectory
from ..laws import SigmaModification
from ..requirements import REGISTRY
from ..status import RunStatus
from ._boundedness import slowest_unmodeled_rad_s
from ._context import ROW_NAMES, Context
from .verdict import Criterion, _show


# -- J. nonlinear simulation -----------------------------------------------------------------
def simulation_rows(ctx: Context, result) -> list:
    step = "J. nonlinear simulation"
    reqs, loop = ctx.reqs, ctx.loop
    m = {name: float(values[0]) for name, values in result.metrics.items()}
    status = str(result.status[0])
    rows = []
    if status == RunStatus.OK:
        rows.append(Criterion("simulation: status", status, "ok (not diverged)", True, None,
                              f"t_final = {result.t_final:g} s", step))
    else:
        at = float(result.diverged_at_s[0])
        rows.append(Criterion(
            "simulation: status", status, "ok (not diverged)", False,
            f"the run diverged at t = {at:.4g} s: {ctx.leakage_text()}, reduce "
            f"{ctx.gamma_text()} and project θ̂ onto a set whose frozen loops keep their margins",
            f"at t = {at:.4g} s", step))
    sigma = loop.law.modification(SigmaModification)
    if "rms_error_max" in reqs:
        ok = REGISTRY["rms_error_max"].met(m["rms_error"], reqs["rms_error_max"])
        if sigma is not None and sigma.sigma > 0:
            fix = (f"leakage biases the estimates: reduce σ (now {sigma.sigma:g}) or use "
                   "e-modification, which fades with the error")
        else:
            fix = (f"raise {ctx.gamma_text()} moderately or speed up the baseline loop, keeping "
                   "the frozen margins")
        rows.append(Criterion("simulation: RMS tracking error", m["rms_error"],
                              f"<= {reqs['rms_error_max']:g}", ok, None if ok else fix,
                              f"max |e| = {m['max_error']:.4g}", step))
    else:
        rows.append(Criterion("simulation: RMS tracking error", m["rms_error"], "informational",
                              True, None, f"max |e| = {m['max_error']:.4g}", step))
    rows.append(Criterion("simulation: RMS control effort", m["rms_control"], "informational",
                          True, None, f"max |u| = {m['max_abs_control']:.4g}", step))
    limit = reqs["saturation_max"]
    saturated = m["saturated_fraction"]
    ok = REGISTRY["saturation_max"].met(saturated, limit)
    # the limit of each input (one for a single-input loop)
    limits = [a.u_max for a in loop.actuators]
    u_max = ", ".join(f"{value:g}" for value in limits)
    rows.append(Criterion(
        "simulation: time saturated (fraction)", saturated, f"<= {limit:g}", ok,
        None if ok else (f"reduce {ctx.gamma_text()} or widen the actuator limits "
                         f"(|u| <= {u_max} now): saturation invalidates the matching argument "
                         "(spec section 8)"),
        "no actuator limit" if not any(map(math.isfinite, limits)) else f"|u| <= {u_max}", step))
    rate = m["parameter_rate_max"]
    detail = f"RMS {m['parameter_rate_rms']:.4g}"
    if "parameter_rate_max" in reqs:
        bound = reqs["parameter_rate_max"]
        ok = REGISTRY["parameter_rate_max"].met(rate, bound)
        gamma = ctx.scalar_gamma()
        scaled = (f" to about γ = {gamma * bound / rate:.3g} (now {gamma:g}; the rate bound "
                  "scales with Γ, spec section 8)") if gamma and rate > 0 else ""
        rows.append(Criterion("simulation: max parameter rate", rate, f"<= {bound:g}", ok,
                              None if ok else f"reduce γ{scaled} or filter the regressor",
                              detail, step))
    else:
        rows.append(Criterion("simulation: max parameter rate", rate, "informational",
                              True, None, detail, step))
    return _failed_if_diverged(rows, result)


def _failed_if_diverged(rows: list, result) -> list:
    """A diverged run proves nothing: every one of its rows fails, its figures said to cover
    the time before the divergence only."""
    if result.status[0] == RunStatus.OK:
        return rows
    at = float(result.diverged_at_s[0])
    note = f"until the divergence at t = {at:.4g} s only"
    return [row if not row.passed else dataclasses.replace(
        row, passed=False, warning=False, requirement=f"{row.requirement}; a run that ran to "
        "its end", detail=f"{row.detail}; {note}" if row.detail else note,
        hint="the run diverged: this figure says nothing about the loop (see 'simulation: "
        "status')") for row in rows]




# -- K. monitoring along the run ------------------------------------------------------------
def worst_along_the_run(s) -> dict:
    """Requirement key → (worst value, its time) of a frozen trajectory's summary (a
    FrozenSummary or a MimoFrozenSummary: the same names)."""
    return {"pm_min_deg": (s.worst_phase_reserve_deg, s.worst_phase_reserve_at_s),
            "gm_min_db": (s.worst_gain_reserve_db, s.worst_gain_reserve_at_s),
            "rho_max": (s.worst_small_gain_index, s.worst_small_gain_index_at_s),
            "ms_max": (s.worst_peak_sensitivity, s.worst_peak_sensitivity_at_s),
            "delay_margin_min_s": (s.worst_delay_margin_s, s.worst_delay_margin_at_s),
            "disk_margin_min": (s.worst_disk_margin, s.worst_disk_margin_at_s)}


def along_the_run_rows(ctx: Context, result, bound, model):
    step = "K. monitoring along the run"
    reqs = ctx.reqs
    finite = np.all(np.isfinite(result.theta_hat[0]), axis=1)
    if not np.any(finite):
        return [Criterion("run: frozen loops along θ̂(t)", None, "a recorded run", False,
                          "the run diverged before its first sample: add leakage and reduce γ",
                          "", step)], None
    trajectory = frozen_trajectory(ctx.loop, result)
    s = trajectory.summary()

    def theta_at(t):
        i = int(np.argmin(np.abs(trajectory.t - t)))
        return ctx.theta_text(trajectory.theta_hat[i])

    def fix(t):
        return (f"reduce {ctx.gamma_text()} or {ctx.leakage_text()} so that θ̂ stays where the "
                f"frozen loop keeps its reserve (worst at t = {t:.4g} s, {theta_at(t)})")

    rows = []
    unstable_at = s.first_frozen_unstable_at_s
    if math.isnan(unstable_at):
        rows.append(Criterion("run: first frozen-unstable time (s)", "never", "never", True, None,
                              f"{trajectory.t.size} instants", step))
    else:
        rows.append(Criterion(
            "run: first frozen-unstable time (s)", unstable_at, "never", False,
            f"the frozen loop is unstable from t = {unstable_at:.4g} s ({theta_at(unstable_at)}): "
            f"reduce {ctx.gamma_text()}, {ctx.leakage_text()} and project θ̂ onto a set whose "
            "frozen loops are stable",
            f"at {theta_at(unstable_at)}", step))
    for key, (value, at) in worst_along_the_run(s).items():
        if key not in reqs:
            continue
        requirement = REGISTRY[key]
        ok = requirement.met(value, reqs[key])
        rows.append(Criterion(f"run: worst frozen {ROW_NAMES[key]}", value,
                              requirement.text(reqs[key]), ok, None if ok else fix(at),
                              f"t = {at:.4g} s", step))
    corner = slowest_unmodeled_rad_s(ctx.loop)
    crossover = (f"{s.crossover_min_rad_s:.4g} .. {s.crossover_max_rad_s:.4g}"
                 if math.isfinite(s.crossover_max_rad_s) else "none")
    rows.append(Criterion("run: gain crossover range (rad/s)", crossover, "informational", True,
                          None, "" if corner is None else
                          f"slowest unmodeled dynamics at {corner:.4g} rad/s", step))
    envelope = envelope_row(ctx, result, bound, model, step)
    if envelope is not None:
        rows.append(envelope)
    return _failed_if_diverged(rows, result), s


def envelope_row(ctx: Context, result, bound, model, step):
    """V(t) of the real run against the section-7 comparison envelope of the reduced model."""
    if bound is None or model is None:
        return None
    finite = np.all(np.isfinite(result.theta_hat[0]), axis=1) & np.all(
        np.isfinite(result.x[0]), axis=1)
    t = result.t[finite]
    e = (result.x[0] - result.x_m[0])[finite]
    theta_tilde = result.theta_hat[0][finite] - model.theta_star
    V = np.atleast_1d(bound.lyapunov_function(e, theta_tilde))
    envelope = np.atleast_1d(bound.envelope(t, V[0]))
    ratio = V / np.maximum(envelope, np.finfo(float).tiny)
    i = int(np.argmax(ratio))
    worst = float(ratio[i])
    ok = worst <= 1.0 + 1e-6
    hint = None if ok else (
        f"the real loop leaves the reduced model's Lyapunov envelope at t = {t[i]:.4g} s: the "
        "unmodeled dynamics or saturation break the matched error model; reduce "
        f"{ctx.gamma_text()} or filter the regressor")
    return Criterion("run: V(t) / Lyapunov envelope (max)", worst, "<= 1 (residual set, spec 7)",
                     ok, hint, f"t = {t[i]:.4g} s; limsup V <= {bound.asymptotic_V:.4g}", step)


# -- L. beyond frozen margins ---------------------------------------------------------------
#: The factor "≪" means in the bandwidth-separation row (a rule of thumb: the spec gives
#: none, "not a universal theorem expressed by one scalar inequality"): below it, WARN.
SEPARATION_RATIO = 5.0

# what a certificate raises when the loop is outside its assumptions (a delay, an unstable
# frozen corner, a diverged run): reported on its row, the verdict goes on
_NUMERICAL = (RaclabError, ValueError, np.linalg.LinAlgError)


def beyond_frozen_rows(ctx: Context, result) -> list:
    """Spec section 5, section 8 and Problem 2: what frozen margins cannot show, reported.

    Informational rows (they strengthen the case when they hold, and say why it is weaker
    when they do not): a common quadratic Lyapunov function over the corners of Ω, the
    slow-variation rate bound against the simulated ‖θ̂'‖, and the bandwidth separation at
    the corner of Ω with the largest gains.
    """
    step = "L. beyond frozen margins"
    if ctx.omega is None:
        return [Criterion("beyond frozen margins", "not evaluated", "informational", True, None,
                          "needs a projected set Ω for its corners", step)]
    rows = []
    lo, hi = ctx.family_box()
    corners = np.array(np.meshgrid(*[[a, b] if a < b else [a] for a, b in zip(lo, hi)],
                                   indexing="ij")).reshape(len(lo), -1).T
    try:
        cqlf = common_lyapunov(closed_loop_matrices(ctx.loop, corners, realization="states"))
        rows.append(Criterion(
            "CQLF over the corners of Ω", "found" if cqlf.feasible else "none",
            "informational (spec Problem 2)", True,
            None, cqlf.statement, step, warning=not cqlf.feasible))
    except _NUMERICAL as error:
        rows.append(Criterion("CQLF over the corners of Ω", "not evaluated", "informational",
                              True, None, str(error), step))
    try:
        slow = slow_variation_bound(ctx.loop, lo, hi, result=result, realization="states")
        rows.append(Criterion(
            "slow variation: allowed rate", _show(slow.allowed_rate),
            "informational (frozen-Lyapunov bound, Desoer 1969)", True, None,
            f"simulated max ‖θ̂'‖ = {_show(slow.simulated_max_rate)}: "
            + ("within the bound" if slow.satisfied else "above it: the frozen stability "
               "of each θ̄ does not carry over by this argument"), step,
            warning=not slow.satisfied))
    except _NUMERICAL as error:
        rows.append(Criterion("slow variation: allowed rate", "not evaluated",
                              "informational", True, None, str(error), step))
    try:
        band = bandwidth_separation(ctx.loop, hi, required_ratio=SEPARATION_RATIO)
        rows.append(Criterion(
            "bandwidth separation (largest gains)",
            f"ω_cl/ω_cmd = {_show(band.command_ratio)}, ω_un/ω_cl = "
            f"{_show(band.unmodeled_ratio)}",
            f"informational (ω_cmd ≪ ω_cl ≪ ω_unmodeled, spec section 8: each ratio >= "
            f"{SEPARATION_RATIO:g})", True, None,
            f"ω_cmd = {_show(band.command_bandwidth_rad_s)}, ω_cl = {_show(band.closed_loop_bandwidth_rad_s)}, "
            f"ω_unmodeled = {_show(band.unmodeled_bandwidth_rad_s)} rad/s", step,
            warning=not band.separated))
    except _NUMERICAL as error:
        rows.append(Criterion("bandwidth separation (largest gains)", "not evaluated",
                              "informational", True, None, str(error), step))
    return rows
