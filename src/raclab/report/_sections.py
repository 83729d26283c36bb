"""What the reports' sections share: the verdict as HTML, the parameters section, and the
analysis the sections draw from (the section-7 bound, a grid over Ω, the worst instant of a
run), taken from the public API of the analysis layers."""

from __future__ import annotations

import math

import numpy as np

from .._format import format_value
from ..errors import invalid_type, invalid_value
from .builder import Report

__all__ = ["verdict_html"]


# -- the verdict ------------------------------------------------------------------------------
def verdict_html(verdict) -> str:
    """A verdict as HTML (:meth:`raclab.workflow.Verdict.to_html`), refusing anything else."""
    from ..workflow import Verdict

    if not isinstance(verdict, Verdict):
        raise invalid_type("verdict", "a Verdict (raclab.workflow.check)", verdict)
    return verdict.to_html()


# -- what the reports share -------------------------------------------------------------------
def section7(loop):
    """(UltimateBound, θ*) of the loop's section-7 error model, or (None, None).

    The workflow owns the mapping of a loop onto the spec's error model (scalings of B, Γ
    and σ, which modifications keep the proof); it is reused here rather than restated.
    """
    from ..errors import RaclabError
    from ..workflow import error_model

    model = error_model(loop).model
    if model is None:
        return None, None
    try:
        return model.ultimate_bound(), np.asarray(model.theta_star, dtype=float)
    except RaclabError:
        return None, None


def omega_grid(loop, points: int = 25):
    """Rows θ̄ over the projection box Ω on the parameters the frozen loop depends on (the
    others held at θ̂(0), clipped into Ω), at most ``points`` rows; None when Ω is unbounded
    there. Also the indices of those parameters."""
    from ..workflow import projected_box

    box = projected_box(loop)
    relevant = list(loop.frozen_parameters)
    if box is None or not relevant:
        return None, relevant
    lower, upper = box.lower, box.upper
    if not all(math.isfinite(lower[j]) and math.isfinite(upper[j]) for j in relevant):
        return None, relevant
    base = np.clip(np.array(loop.theta0, dtype=float), lower, upper)
    per_axis = max(2, int(math.floor(points ** (1.0 / len(relevant)) + 1e-9)))
    axes = [np.linspace(lower[j], upper[j], per_axis) for j in relevant]
    mesh = np.meshgrid(*axes, indexing="ij")
    rows = np.tile(base, (mesh[0].size, 1))
    for j, column in zip(relevant, mesh):
        rows[:, j] = column.ravel()
    return rows, relevant


def theta_text(names, theta) -> str:
    return ", ".join(f"{n} = {format_value(float(v))}" for n, v in zip(names, theta))


def loop_rows(loop) -> list[dict]:
    """The loop's parts as (part, description) rows for the parameters table."""
    law = loop.law
    gamma = law.gamma.tolist() if np.ndim(law.gamma) else float(law.gamma)
    if not hasattr(loop, "controller"):  # a MultiInputLoop
        observer = loop.observer
        rows = [
            ("plant A, B", f"{loop.plant.A.tolist()}, {loop.plant.B.tolist()}"),
            *((("plant C (measured outputs)", f"{loop.plant.C.tolist()}"),)
              if loop.plant.C is not None else ()),
            ("plant Λ, Θ*", f"{loop.plant.input_effectiveness.tolist()}, "
                            f"{loop.plant.theta_star.tolist()}"),
            ("command input B_c", format_value(loop.command_input.tolist())),
            ("reference model A_m, B_m", f"{loop.reference_model.A.tolist()}, "
                                         f"{loop.reference_model.B.tolist()}"),
            ("controller", ("output feedback on an observer" if observer else "state feedback")
                           + f", {loop.inputs} inputs, θ = "
                           f"[{', '.join(loop.parameter_names)}], continuous"),
            *((("observer L, E", f"{observer.gain.tolist()}, {observer.error_gain.tolist()}"),)
              if observer else ()),
            ("θ̂(0)", format_value(list(loop.theta0))),
            ("adaptive law", f"Γ = {format_value(gamma)} ("
                             f"{'one per column' if law.gamma.ndim == 3 else 'shared by the columns'}"
                             f"), error {law.error}"),
            ("modifications", "; ".join(repr(m) for m in law.modifications) or "none"),
            *((f"actuator {j + 1}", f"{'; '.join(repr(e) for e in a.dynamics) or 'none'}; "
                                    f"|u| <= {format_value(a.u_max)}, rate limit "
                                    f"{format_value(a.rate_limit)}")
              for j, a in enumerate(loop.actuators)),
            *((f"sensor of {'y' if observer else 'x'}[{i}]", "; ".join(repr(e) for e in s.dynamics))
              for i, s in enumerate(loop.sensors) if s.dynamics),
            ("references r(t)", "; ".join(repr(r) for r in loop.references)),
            ("input disturbances", "; ".join(repr(d) for d in loop.input_disturbances)),
        ]
        return [{"part": part, "value": value} for part, value in rows]
    rows = [
        ("plant A, B, C", f"{loop.plant.A.tolist()}, {loop.plant.B.ravel().tolist()}, "
                          f"{loop.plant.C.ravel().tolist()}"),
        ("plant Λ, θ*", f"{loop.plant.input_effectiveness:g}, "
                        f"{np.asarray(loop.plant.theta_star).tolist()}"),
        ("reference model A_m, B_m", f"{loop.reference_model.A.tolist()}, "
                                     f"{loop.reference_model.B.ravel().tolist()}"),
        ("controller", f"{loop.controller.kind} feedback, θ = "
                       f"[{', '.join(loop.parameter_names)}], "
                       + ("continuous" if loop.sample_period_s is None else
                          f"sampled every T_s = {format_value(loop.sample_period_s)} s with a "
                          "zero-order hold (frozen as the delay T_s/2)")),
        ("θ̂(0)", format_value(list(loop.theta0))),
        ("adaptive law", f"γ = {format_value(gamma)}, error {law.error}"),
        ("modifications", "; ".join(repr(m) for m in law.modifications) or "none"),
        ("actuator", f"{'; '.join(repr(e) for e in loop.actuator.dynamics) or 'none'}; "
                     f"|u| <= {format_value(loop.actuator.u_max)}, rate limit "
                     f"{format_value(loop.actuator.rate_limit)}"),
        ("sensor", "; ".join(repr(e) for e in loop.sensor.dynamics) or "none"),
        ("reference r(t)", repr(loop.reference)),
        ("input disturbance", repr(loop.input_disturbance)),
        ("output disturbance", repr(loop.output_disturbance)),
        ("measurement noise", repr(loop.noise)),
    ]
    return [{"part": part, "value": value} for part, value in rows]



def worst_theta_along(trajectory, loop):
    """(θ̄, where): θ̂ at the first frozen-unstable instant, else at the smallest frozen phase
    reserve; θ̂(0) without a trajectory."""
    if trajectory is None or trajectory.t.size == 0:
        return np.array(loop.theta0, dtype=float), "at θ̂(0) (the run recorded no instant)"
    unstable = np.flatnonzero(~trajectory.closed_loop_stable)
    if unstable.size:
        i = int(unstable[0])
        return trajectory.theta_hat[i], (f"at t = {format_value(float(trajectory.t[i]))} s, the "
                                         "first instant whose frozen loop is unstable")
    pm = np.where(np.isnan(trajectory.phase_reserve_deg), np.inf, trajectory.phase_reserve_deg)
    i = int(np.argmin(pm))
    return trajectory.theta_hat[i], (f"at t = {format_value(float(trajectory.t[i]))} s, the "
                                     "instant of the smallest frozen phase reserve")


def checked_scenario(scenario):
    from ..config import Scenario

    if not isinstance(scenario, Scenario):
        raise invalid_type("scenario", "a raclab Scenario (raclab.config.load_scenario)", scenario)
    return scenario


def checked_result(result, loop):
    from ..simulate import SimResult

    if not isinstance(result, SimResult):
        raise invalid_type("result", "a SimResult of the scenario (scenario.simulate())", result)
    if result.theta_hat.shape[2] != loop.parameter_count:
        raise invalid_value("result", f"a run of the scenario's loop ({loop.parameter_count} "
                            "parameters)", f"{result.theta_hat.shape[2]} parameters")
    return result


def trajectory_of(loop, result):
    from ..frozen import frozen_trajectory

    if not np.any(np.all(np.isfinite(result.theta_hat[0]), axis=1)):
        return None  # diverged before the first sample: nothing to freeze
    return frozen_trajectory(loop, result)


def parameters_section(report: Report, scenario, requirements: dict | None) -> None:
    section = report.section("Parameters", "The scenario as it was run: the settings of the "
                             "simulation and every part of the adaptive loop.")
    section.table({"name": scenario.name, "source": scenario.source,
                   "description": " ".join(scenario.description.split()) or "—",
                   **{f"simulation.{k}": v for k, v in scenario.simulation.to_dict().items()}},
                  "scenario and simulation settings", id="table-scenario")
    section.table(loop_rows(scenario.loop), "the adaptive loop", id="table-loop")
    if requirements:
        section.table(dict(requirements), "requirements applied", id="table-requirements")
