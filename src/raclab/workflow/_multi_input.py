"""The workflow of a multi-input loop: the flowchart's steps with the frozen MIMO figures.

Every step of the single-input flowchart, with the MIMO figures at the plant input
(:mod:`raclab.frozen_mimo`): the uncertainty listed per input channel, the boundedness of
the law (the section-7 ultimate bound, column by column: :mod:`raclab.lyapunov`), a
bounded Ω, the frozen family over Ω (:func:`raclab.design.frozen_family`: the worst
channel's loop-at-a-time reserves, Ms = sup σ_max(S), the multiloop disk margin, ρ), the
nonlinear run, the frozen loops and V(t) along it, and the certificates beyond frozen
analysis (a common Lyapunov function over the corners of Ω, slow variation, bandwidth
separation: :mod:`raclab.certificates`, which take multi-input loops).
"""

from __future__ import annotations

import math

import numpy as np

from ..design import frozen_family
from ..frozen_mimo import frozen_mimo_trajectory
from ..requirements import REGISTRY
from ._boundedness import boundedness_row
from ._context import ROW_NAMES, Context
from ._projection import _family_checks
from ._run import beyond_frozen_rows, envelope_row, simulation_rows, worst_along_the_run
from .verdict import Criterion, Verdict

__all__ = ["multi_input_verdict"]

def multi_input_verdict(loop, settings, reqs: dict, name: str, source: str) -> Verdict:
    """The verdict of a multi-input loop (see the module docstring)."""
    ctx = Context(loop, reqs)
    bound_row, bound, model = boundedness_row(ctx)
    rows = [_uncertainty_row(loop), bound_row]
    family = None
    omega_row = _projected_set_row(ctx)
    rows.append(omega_row)
    if omega_row.passed:
        family_rows, family = _family_rows(ctx)
        rows.extend(family_rows)
    result = settings.simulate(loop)
    rows.extend(simulation_rows(ctx, result))
    run_rows, summary = _along_the_run_rows(ctx, result)
    rows.extend(run_rows)
    envelope = envelope_row(ctx, result, bound, model, "K. monitoring along the run")
    if envelope is not None:
        rows.append(envelope)
    rows.extend(beyond_frozen_rows(ctx, result))
    return Verdict(scenario=name, source=source, criteria=tuple(rows), requirements=dict(reqs),
                   ultimate_bound=bound, family=family, simulation=result.summary(0),
                   trajectory=summary)


def _uncertainty_row(loop) -> Criterion:
    items = []
    for j, actuator in enumerate(loop.actuators):
        parts = [repr(e) for e in actuator.dynamics]
        if math.isfinite(actuator.u_max):
            parts.append(f"|u| <= {actuator.u_max:g}")
        if math.isfinite(actuator.rate_limit):
            parts.append(f"|du/dt| <= {actuator.rate_limit:g}")
        if parts:
            items.append(f"input {j + 1}: " + ", ".join(parts))
    measured = "y" if loop.has_observer else "x"
    items += [f"sensor of {measured}[{i}]: " + ", ".join(repr(e) for e in sensor.dynamics)
              for i, sensor in enumerate(loop.sensors) if sensor.dynamics]
    disturbed = [j + 1 for j, d in enumerate(loop.input_disturbances)
                 if not (getattr(d, "value", None) == 0.0)]
    if disturbed:
        items.append("input disturbance on input " + ", ".join(map(str, disturbed)))
    return Criterion("uncertainty listed", "; ".join(items) or "none", "informational", True,
                     None, f"{loop.inputs} inputs; the actuators enter the frozen loop and ρ as "
                     "multiplicative uncertainty at the plant input" + (
                         "; the sensors enter the frozen loop and ρ at the measurements (ρ is "
                         "then the joint index of both sides, raclab.mimo.joint)"
                         if loop.has_sensor_dynamics else ""),
                     "B. nonparametric uncertainty")


def _projected_set_row(ctx: Context) -> Criterion:
    step = "E. projected set Ω"
    omega = ctx.omega
    unbounded = [ctx.names[j] for j in ctx.relevant if omega is None or not (
        math.isfinite(omega.lower[j]) and math.isfinite(omega.upper[j]))]
    if unbounded:
        return Criterion("projected set Ω", "unbounded on " + ", ".join(unbounded),
                         "bounded on the parameters of the frozen loop", False,
                         "add a box projection (BoxProjection: one bound per parameter, column "
                         "by column) on the feedback gains, so that the frozen family over Ω "
                         "can be checked", "", step)
    return Criterion("projected set Ω", "bounded", "bounded on the parameters of the frozen loop",
                     True, None, omega.note, step)


def _family_rows(ctx: Context):
    step = "F-H. frozen family over Ω"
    lo, hi = ctx.family_box()
    family = frozen_family(ctx.loop, lo, hi)
    rows = []
    for requirement, label, value, theta, text, ok in _family_checks(ctx, family):
        where = f"at {ctx.theta_text(theta)}" if theta is not None else ""
        if requirement == "stability":
            where = f"of {family.evaluated}" + (f"; e.g. {where}" if not ok else "")
        hint = None if ok else ("shrink Ω on the feedback gains (raclab.design."
                                "design_projection_box finds the largest box that meets the "
                                "requirements) or lower Γ")
        rows.append(Criterion(label, value, text, ok, hint, where, step))
    return rows, family


def _along_the_run_rows(ctx: Context, result):
    step = "K. monitoring along the run"
    if not np.any(np.all(np.isfinite(result.theta_hat[0]), axis=1)):
        return [Criterion("run: frozen loops along θ̂(t)", None, "a recorded run", False,
                          "the run diverged before its first sample: add leakage and reduce Γ",
                          "", step)], None
    trajectory = frozen_mimo_trajectory(ctx.loop, result)
    s = trajectory.summary()

    def fix(t):
        return (f"reduce {ctx.gamma_text()} or {ctx.leakage_text()} so that θ̂ stays where the "
                f"frozen MIMO loop keeps its reserve (worst at t = {t:.4g} s)")

    unstable_at = s.first_frozen_unstable_at_s
    rows = [Criterion("run: first frozen-unstable time (s)",
                      "never" if math.isnan(unstable_at) else unstable_at, "never",
                      math.isnan(unstable_at), None if math.isnan(unstable_at) else fix(unstable_at),
                      f"{trajectory.t.size} instants", step)]
    for key, (value, at) in worst_along_the_run(s).items():
        if key not in ctx.reqs:
            continue
        requirement = REGISTRY[key]
        ok = requirement.met(value, ctx.reqs[key])
        rows.append(Criterion(f"run: worst frozen {ROW_NAMES[key]}", value,
                              requirement.text(ctx.reqs[key]), ok, None if ok else fix(at),
                              f"t = {at:.4g} s", step))
    if "disk_margin_min" not in ctx.reqs:  # the simultaneous reserve, always shown
        rows.append(Criterion("run: worst frozen disk margin alpha (all inputs at once)",
                              s.worst_disk_margin, "informational", True, None,
                              f"t = {s.worst_disk_margin_at_s:.4g} s; loop-at-a-time margins can "
                              "look safe where this is small", step))
    return rows, s
