"""The reports of raclab's results: a simulated scenario, a workflow check, the
actuator-poles benchmark and a sweep directory, each a :class:`~raclab.report.Report`."""

from __future__ import annotations

import numpy as np

from .._format import format_value
from .._validate import integer
from ..errors import invalid_type
from ..requirements import REGISTRY
from ..status import RunStatus
from ._figures import caption, family_figures, frozen_loop_figures, residual_figure, run_figures
from ._sections import (checked_result, checked_scenario, omega_grid, parameters_section,
                        section7, theta_text, trajectory_of, verdict_html, worst_theta_along)
from .builder import Report, slug

__all__ = ["simulation_report", "multi_input_report", "check_report", "benchmark_report",
           "sweep_report"]


def simulation_report(scenario, result=None, *, trajectory=None, title: str | None = None,
                      figure_format: str = "svg") -> Report:
    """The report of one simulated scenario (``raclab simulate SCENARIO --report``).

    Parameters
    ----------
    scenario : Scenario
    result : SimResult, optional
        ``scenario.simulate()``; run here when not given.
    trajectory : FrozenTrajectory, optional
        The frozen analysis along the run; computed here when not given.
    title : str, optional
    figure_format : str
        ``"svg"`` or ``"png"`` (see :class:`Report`).

    Returns
    -------
    Report
        Sections: parameters, metrics, the run (time response, θ̂(t), frozen margins,
        residual set), the frozen loop at the worst instant (Bode, Nyquist, |T0·Wm|), and
        the family over Ω when the projection bounds it.
    """
    from ..loops import MultiInputLoop
    from ..workflow import DEFAULT_REQUIREMENTS, ideal_parameters

    scenario = checked_scenario(scenario)
    if isinstance(scenario.loop, MultiInputLoop):
        return multi_input_report(scenario, result, trajectory=trajectory, title=title,
                                  figure_format=figure_format)
    loop = scenario.loop
    result = scenario.simulate() if result is None else checked_result(result, loop)
    if trajectory is None:
        trajectory = trajectory_of(loop, result)
    requirements = {**DEFAULT_REQUIREMENTS, **scenario.requirements}
    report = Report(title or f"raclab simulation: {scenario.name}",
                    subtitle=" ".join(scenario.description.split()), figure_format=figure_format)
    parameters_section(report, scenario, requirements)
    report.section("Metrics", "Figures of the nonlinear run (SimResult.summary).").table(
        result.summary(0), "simulation metrics", id="table-metrics")
    ideal = ideal_parameters(loop).theta
    bound, theta_star = section7(loop)
    run_figures(report, "The run", loop, result, 0, trajectory, requirements=requirements,
                 ideal=ideal, bound=bound, theta_star=theta_star, key="run")
    theta, where = worst_theta_along(trajectory, loop)
    section = report.section("Frozen loop at the worst instant",
                             f"The frozen loop {where} of the run.")
    frozen_loop_figures(section, loop, theta, f"Frozen {where}.", "worst")
    rows, relevant = omega_grid(loop)
    if rows is not None:
        family_figures(report.section("Frozen family over Ω", "A grid over the projection box "
                                       "on the parameters the frozen loop depends on."),
                        loop, rows, relevant, requirements, "omega")
    return report


def multi_input_report(scenario, result=None, *, trajectory=None, title: str | None = None,
                       figure_format: str = "svg") -> Report:
    """The report of one simulated multi-input scenario (``simulation_report`` of a
    :class:`~raclab.loops.MultiInputLoop`'s scenario).

    Parameters
    ----------
    scenario : Scenario
        A scenario whose loop is a MultiInputLoop.
    result : SimResult, optional
        ``scenario.simulate()``; run here when not given.
    trajectory : MimoFrozenTrajectory, optional
        The MIMO frozen analysis along the run; computed here when not given.
    title : str, optional
    figure_format : str
        ``"svg"`` or ``"png"`` (see :class:`Report`).

    Returns
    -------
    Report
        Sections: parameters, metrics, the run (time response, θ̂(t), the frozen MIMO figures
        along it), and the frozen MIMO loop at its worst instant (singular values, loop at a
        time, multiloop disk margin).
    """
    scenario = checked_scenario(scenario)
    report = Report(title or f"raclab simulation: {scenario.name}",
                    subtitle=" ".join(scenario.description.split()), figure_format=figure_format)
    _multi_input_sections(report, scenario, result, trajectory, scenario.requirements)
    return report


def _multi_input_sections(report: Report, scenario, result, trajectory, requirements) -> None:
    """A multi-input scenario's sections: parameters, metrics, the run with its frozen MIMO
    figures, and the frozen MIMO loop at the worst instant."""
    from .. import plotting
    from ..frozen_mimo import frozen_mimo_trajectory
    from ..mimo import loop_at_a_time
    from ..workflow import ideal_parameters

    loop = scenario.loop
    result = scenario.simulate() if result is None else checked_result(result, loop)
    if trajectory is None:
        trajectory = frozen_mimo_trajectory(loop, result)
    parameters_section(report, scenario, requirements)
    report.section("Metrics", "Figures of the nonlinear run (SimResult.summary).").table(
        result.summary(0), "simulation metrics", id="table-metrics")
    section = report.section("The run")
    section.figure(plotting.time_response(result, 0, loop=loop), caption("time"),
                   id="fig-run-time-response")
    bound, theta_star = section7(loop)
    section.figure(plotting.parameter_trajectories(result, 0, loop=loop,
                                                   ideal=ideal_parameters(loop).theta),
                   caption("parameters"), id="fig-run-parameters")
    residual_figure(section, bound, theta_star, result, 0, "run")
    summary = trajectory.summary()
    section.table(summary.to_dict(), "worst frozen MIMO figures along the run (value, when, "
                  "which input channel)", id="table-run-frozen-summary")
    section.figure(plotting.mimo_frozen_margins(trajectory), caption("mimo_frozen"),
                   id="fig-run-mimo-frozen")
    if trajectory.t.size:
        i = int(np.argmin(trajectory.reserve("disk_margin")))
        theta, at = trajectory.theta_hat[i], float(trajectory.t[i])
        where = f"at t = {format_value(at)} s (the smallest multiloop disk margin)"
        worst = report.section("Frozen MIMO loop at the worst instant",
                               f"The frozen loop {where}: θ̄ = {theta_text(loop.parameter_names, theta)}.")
        if loop.has_input_delays:  # not rational: the delayed loop's response
            pair, delays = (loop.rational_frozen_plant, loop.frozen_gain(theta)), loop.input_delays_s
            nyquist = plotting.delayed_loop_at_a_time_nyquist(*pair, delays)
        else:
            pair, delays = loop.frozen_pair(theta), None
            nyquist = plotting.loop_at_a_time_nyquist(loop_at_a_time(*pair))
        worst.figure(plotting.singular_values(*pair, input_delays=delays),
                     caption("singular_values"), id="fig-worst-singular-values")
        worst.figure(nyquist, caption("loop_at_a_time"), id="fig-worst-loop-at-a-time")
        worst.figure(plotting.multiloop_disk_margin_plot(*pair, input_delays=delays),
                     caption("mimo_disk"), id="fig-worst-disk-margin")


def check_report(scenario, verdict, *, result=None, title: str | None = None,
                 figure_format: str = "svg") -> Report:
    """The report of a workflow check (``raclab check SCENARIO --report``).

    Parameters
    ----------
    scenario : Scenario
        The scenario the verdict was computed for.
    verdict : Verdict
        ``raclab.workflow.check(scenario)``.
    result : SimResult, optional
        The scenario's run (``scenario.simulate()``); run again here when not given (the
        verdict keeps only its summary).
    title : str, optional
    figure_format : str

    Returns
    -------
    Report
        Sections: the verdict (banner, criteria with hints, reserve chart), parameters and
        requirements, the family over Ω (worst figures, |T0·Wm| over Ω, Bode and Nyquist at
        the worst θ̄), the run (metrics, time response, θ̂(t), frozen margins, residual set).

    Raises
    ------
    InvalidTypeError
        ``verdict`` is not a Verdict.
    """
    from .. import plotting
    from ..workflow import Verdict, ideal_parameters

    from ..loops import MultiInputLoop

    scenario = checked_scenario(scenario)
    if not isinstance(verdict, Verdict):
        raise invalid_type("verdict", "a Verdict (raclab.workflow.check)", verdict)
    loop = scenario.loop
    if isinstance(loop, MultiInputLoop):  # the verdict, then the multi-input sections
        report = Report(title or f"raclab check: {verdict.scenario}",
                        subtitle=" ".join(scenario.description.split()), figure_format=figure_format)
        report.section("Verdict", "The spec's analysis workflow (section 10) with the frozen "
                       "MIMO figures: every criterion, in the flowchart's order.").raw_html(
                           verdict_html(verdict))
        _multi_input_sections(report, scenario, result, None, dict(verdict.requirements))
        return report
    result = scenario.simulate() if result is None else checked_result(result, loop)
    requirements = dict(verdict.requirements)
    report = Report(title or f"raclab check: {verdict.scenario}",
                    subtitle=" ".join(scenario.description.split()), figure_format=figure_format)
    section = report.section("Verdict", "The spec's analysis workflow (section 10) on this "
                             "scenario: every criterion, in the flowchart's order.")
    section.raw_html(verdict_html(verdict))
    section.figure(plotting.verdict_overview(verdict), caption("verdict"), id="fig-verdict")
    parameters_section(report, scenario, requirements)

    family = verdict.family
    rows, relevant = omega_grid(loop)
    names = loop.parameter_names
    if family is not None:
        section = report.section("Frozen family over Ω", family.note)
        section.table([{"figure": name, "worst": case.value,
                        "at θ̄": theta_text(names, case.theta), "refined": case.refined}
                       for name, case in family.worst.items()],
                      f"worst frozen figures over Ω ({family.evaluated} frozen loops, "
                      f"{family.unstable_count} unstable)", id="table-family")
        if rows is not None:
            family_figures(section, loop, rows, relevant, requirements, "omega",
                            highlight=family.worst["small_gain_index"].theta,
                            note="The thick curve is the worst θ̄ of the family certificate.")
        worst_pm = np.asarray(family.worst["phase_reserve_deg"].theta, dtype=float)
        frozen_loop_figures(section, loop, worst_pm, "At the θ̄ of Ω with the smallest phase "
                             "reserve (the family certificate).", "omega-worst")
    report.section("Simulation metrics", "The nonlinear run (SimResult.summary).").table(
        verdict.simulation or result.summary(0), "simulation metrics", id="table-metrics")
    ideal = ideal_parameters(loop).theta
    bound = verdict.ultimate_bound
    theta_star = ideal if bound is not None else None
    trajectory = trajectory_of(loop, result)
    run_figures(report, "Along the run", loop, result, 0, trajectory, requirements=requirements,
                 ideal=ideal, bound=bound, theta_star=theta_star, key="run")
    return report


def benchmark_report(table, *, max_cases: int = 4, record_points: int = 1000,
                     title: str | None = None, figure_format: str = "svg") -> Report:
    """The report of the actuator-poles benchmark (``raclab benchmark actuator-poles --report``).

    Each case is run again through the general engine (the same figures: forward Euler in
    the listing's order) for its trace, then frozen along the run.

    Parameters
    ----------
    table : ActuatorPolesTable
        From :func:`raclab.benchmarks.actuator_poles.run` or ``run_cases``.
    max_cases : int
        Cases that get their own figures (the first ones); every case is in the tables and
        the summary figure.
    record_points : int
        Samples of each trace.
    title : str, optional
    figure_format : str

    Returns
    -------
    Report
        Sections: parameters, metrics (with the summary figure), each case (time response,
        θ̂(t) with k* = a_m − a and k_r* = b_m, frozen margins, residual set, and the frozen
        loop at the peak gain: Bode, Nyquist, |T0·Wm|), and the family over Ω = [k_min, k_max].

    Raises
    ------
    InvalidTypeError
        ``table`` is not an ActuatorPolesTable.
    InvalidValueError
        An unusable ``max_cases`` or ``record_points``.
    """
    from .. import plotting
    from ..benchmarks import actuator_poles
    from ..frozen import frozen_trajectory
    from ..simulate import simulate
    from ..workflow import DEFAULT_REQUIREMENTS

    if not isinstance(table, actuator_poles.ActuatorPolesTable):
        raise invalid_type("table", "an ActuatorPolesTable (actuator_poles.run)", table)
    for name, value, low in (("max_cases", max_cases, 0), ("record_points", record_points, 2)):
        integer(name, value, low, f"an integer >= {low}")
    requirements = {k: v for k, v in DEFAULT_REQUIREMENTS.items() if REGISTRY[k].frozen}
    report = Report(title or "raclab benchmark: actuator poles (spec section 9)",
                    subtitle="Scalar plant x' = −a x + z2 + d through two actuator poles the "
                    "adaptive law does not model; u = sat(−k x + k_r r).",
                    figure_format=figure_format)
    inputs = [name for name in ("gamma", "sigma", "a", "am", "bm", "tau1", "tau2", "dt",
                                "t_final", "k_lower", "k_upper", "u_max", "disturbance_amplitude",
                                "disturbance_frequency_rad_s") if name in table.columns]
    rows = [{"case": str(table.case[i]), **{k: float(getattr(table, k)[i]) for k in inputs}}
            for i in range(len(table))]
    report.section("Parameters", "The inputs of each case; the reference is r = 1 + 0.30 sin(0.5t) "
                   "+ 0.15 sin(1.7t), the disturbance d = amplitude·sin(frequency·t) (the spec's: "
                   "0.05 sin(8t)).").table(rows, "benchmark inputs", transpose=len(rows) <= 6,
                                           id="table-parameters")
    metrics = [{"case": str(table.case[i]),
                **{k: float(getattr(table, k)[i]) for k in actuator_poles.CSV_COLUMNS[1:]},
                "status": str(table.status[i]), "diverged_at_s": float(table.diverged_at_s[i])}
               for i in range(len(table))]
    metrics_section = section = report.section(
        "Metrics", "The simulation columns come from raclab's simulation engine (forward Euler in "
        "the listing's order); the frozen "
        "columns are exact (loop_margins, small_gain_index) at the largest feedback gain reached.")
    section.table(metrics, "benchmark metrics", transpose=len(metrics) <= 6, id="table-metrics")
    section.figure(plotting.benchmark_summary(table), caption("summary"), id="fig-summary")

    shown = min(len(table), max_cases)
    disturbance = [name for name in ("disturbance_amplitude", "disturbance_frequency_rad_s")
                   if name in table.columns]
    loops = [actuator_poles.adaptive_loop(
        gamma=float(table.gamma[i]), sigma=float(table.sigma[i]), a=float(table.a[i]),
        am=float(table.am[i]), bm=float(table.bm[i]), tau1=float(table.tau1[i]),
        tau2=float(table.tau2[i]), k_bounds=(float(table.k_lower[i]), float(table.k_upper[i])),
        u_max=float(table.u_max[i]),
        **{name: float(getattr(table, name)[i]) for name in disturbance}) for i in range(shown)]
    if shown:
        groups = {}
        for i in range(shown):  # one batched run per (dt, t_final)
            groups.setdefault((float(table.dt[i]), float(table.t_final[i])), []).append(i)
        runs = {}
        for (dt, t_final), members in groups.items():
            result = simulate([loops[i] for i in members], t_final=t_final, dt=dt,
                              record_points=record_points)
            for position, i in enumerate(members):
                runs[i] = (result, position)
        summaries = []
        for i in range(shown):
            name = str(table.case[i])
            key = slug(name)
            result, position = runs[i]
            trajectory = frozen_trajectory(loops[i], result, index=position)
            summaries.append({"case": name, **trajectory.summary().to_dict()})
            ideal = [float(table.am[i] - table.a[i]), float(table.bm[i])]
            bound, theta_star = section7(loops[i])
            run_figures(report, f"Case {name}: the run", loops[i], result, position, trajectory,
                         requirements=requirements, ideal=ideal, bound=bound,
                         theta_star=theta_star, key=key)
            k_peak = max(float(table.max_k[i]), 1e-8)  # the table freezes at max(max_k, 1e-8)
            section = report.section(f"Case {name}: frozen loop at the peak gain",
                                     f"L(s; k) = k/((s + a)(1 + τ1 s)(1 + τ2 s)) at k = max k̂ = "
                                     f"{format_value(k_peak)}, the point of the table's frozen "
                                     "columns.")
            frozen_loop_figures(section, loops[i], [k_peak, float(table.max_kr[i])],
                                 "At the peak feedback gain of the run.", f"{key}-peak")
        metrics_section.table(summaries, "worst frozen figures along each run (general "
                                 "engine, frozen at every recorded instant)",
                                 transpose=len(summaries) <= 6, id="table-frozen-summaries")
        # Ω = [k_min, k_max]: L depends on k only (k_r acts outside the loop); one family per
        # distinct plant and box among the cases shown
        seen = set()
        for i in range(shown):
            plant = (float(table.a[i]), float(table.tau1[i]), float(table.tau2[i]),
                     float(table.k_lower[i]), float(table.k_upper[i]))
            if plant in seen:
                continue
            seen.add(plant)
            ks = np.linspace(plant[3], plant[4], 21)
            grid = np.column_stack([ks, np.full(ks.size, float(table.bm[i]))])
            section = report.section(
                f"Frozen family over Ω = [{format_value(plant[3])}, {format_value(plant[4])}]"
                + ("" if len(seen) == 1 and shown == len(table) else f" (a = {plant[0]:g}, "
                   f"τ1 = {plant[1]:g}, τ2 = {plant[2]:g})"),
                "Every frozen loop the projection admits, k on a grid of 21 points (k_r does not "
                "enter the frozen loop).")
            family_figures(section, loops[i], grid, [0], requirements, f"omega-{len(seen)}")
    if shown < len(table):
        metrics_section.text(f"Figures are drawn for the first {shown} of {len(table)} cases "
                                "(max_cases); the tables and the summary figure hold every case.")
    return report


def sweep_report(directory, *, title: str | None = None, pareto_rows: int = 30,
                 figure_format: str = "svg") -> Report:
    """The report of a sweep directory (``raclab sweep summary DIR --report``).

    Parameters
    ----------
    directory : path
        A sweep result directory (:func:`raclab.sweep.run_sweep`), complete or not.
    title : str, optional
    pareto_rows : int
        Rows of the Pareto-front table (those of lowest RMS error); the figure shows all.
    figure_format : str

    Returns
    -------
    Report
        Sections: the sweep (spec and counts), worst cases, certificates met, the Pareto
        front, metrics against each swept parameter, heat maps and the diverged region
        over the first two swept parameters.
    """
    from .. import plotting
    from ..sweep import read_results, summarize
    from ..sweep.summary import most_demanding_column

    summary = summarize(directory)
    frame, manifest = read_results(directory)
    spec = manifest["spec"]
    parameters = list(summary.parameters)
    report = Report(title or f"raclab sweep: {summary.name}",
                    subtitle=f"{summary.stored} of {summary.scenario_count} scenarios stored in "
                    f"{directory}", figure_format=figure_format)
    base = spec["benchmark"] and f"benchmark {spec['benchmark']}" or "a scenario file"
    section = report.section("The sweep", f"Base: {base}. One row per scenario in the Parquet "
                             "store; the spec is the manifest's.")
    section.table({"scenarios in the spec": summary.scenario_count, "stored": summary.stored,
                   "diverged": summary.diverged, "diverged fraction": summary.diverged_fraction,
                   "seed": spec["seed"], "frozen along the run": spec["frozen"]["along_run"],
                   **{f"base.{k}": v for k, v in spec["base"].items()}},
                  "counts and settings", id="table-sweep")
    section.table([{"axis": name, **{k: str(v) for k, v in axis.items()}}
                   for name, axis in spec["axes"].items()], "axes", id="table-axes")
    if summary.diverged_ranges:
        section.table([{"parameter": k, "lowest diverged": lo, "highest diverged": hi}
                       for k, (lo, hi) in summary.diverged_ranges.items()],
                      "where the diverged scenarios lie", id="table-diverged")

    report.section("Worst cases", "The worst value of every metric over the scenarios that "
                   "ran to the end, with the scenario and its parameters.").table(
        [{"metric": w.metric, "value": w.value, "scenario_id": w.scenario_id,
          **w.parameters} for w in summary.worst], "worst cases", id="table-worst")
    report.section("Certificates", "The fraction of all stored scenarios meeting each "
                   "requirement (a diverged scenario or an unstable frozen loop meets none)."
                   ).table([{"requirement": k, "bound": v["value"], "column": v["column"],
                             "fraction met": summary.meeting_fraction[k]}
                            for k, v in summary.requirements.items()]
                           + [{"requirement": "all", "fraction met": summary.meeting_fraction["all"]}],
                           "certificate requirements", id="table-certificates")

    section = report.section("Pareto front", "Spec section 17: do not tune the adaptation gain "
                             "from tracking error alone. The front of RMS error, RMS control and "
                             "the worst frozen phase reserve.")
    if "rms_control" in frame.columns and (frame["status"] == RunStatus.OK).any():
        section.figure(plotting.sweep_pareto(frame, summary),
                       caption("sweep_pareto"), id="fig-sweep-pareto")
    section.table(summary.pareto.sort_values("rms_error"), f"the front ({len(summary.pareto)} "
                  f"scenarios; lowest RMS error first)", max_rows=pareto_rows, id="table-pareto")

    if not summary.stored:  # a run interrupted before its first chunk: nothing to draw
        return report
    pm = most_demanding_column(frame, "phase_reserve_deg")
    rho = most_demanding_column(frame, "small_gain_index")
    section = report.section("Metrics against the swept parameters")
    for name in parameters[:4]:
        for metric in [m for m in ("rms_error", pm) if m]:
            other = next((p for p in parameters if p != name), None)
            section.figure(plotting.sweep_scatter(frame, name, metric, color=other),
                           caption("sweep_scatter", f"{metric} against {name}."),
                           id=f"fig-sweep-{slug(metric)}-{slug(name)}")
    if len(parameters) >= 2:
        x, y = parameters[:2]
        section = report.section(f"Over {x} and {y}")
        for metric, worst in ((pm, "min"), (rho, "max"), ("rms_error", "max")):
            if metric:
                section.figure(plotting.sweep_heatmap(frame, x, y, metric, worst=worst),
                               caption("sweep_heatmap", f"{metric}, the {worst} per cell."),
                               id=f"fig-sweep-heatmap-{slug(metric)}")
        section.figure(plotting.diverged_region(frame, x, y), caption("sweep_diverged"),
                       id="fig-sweep-diverged")
    elif parameters:
        section.figure(plotting.diverged_region(frame, parameters[0], "rms_error"),
                       caption("sweep_diverged"), id="fig-sweep-diverged")
    return report
