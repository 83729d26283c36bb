"""Running one chunk of a sweep: parameter rows in, result rows out.

:func:`evaluate` is a pure function of the spec and the rows, and every scenario's figures
depend on that scenario alone (batches only share signal tables and compiled kernels), so
a chunk gives the same numbers, bit for bit, whatever chunk, process or machine runs it.

Routes:

* the benchmark as :func:`raclab.benchmarks.actuator_poles.run` gives it, with the exact
  frozen loop at the largest gain k reached;
* the benchmark as loops of its own when the spec needs what ``run`` does not model (a
  transport delay, sampled-data control, or frozen analysis along each run);
* a TOML scenario, frozen at the final θ̂ and along the run; a multi-input scenario's
  frozen figures are the MIMO ones at the plant input (:mod:`raclab.frozen_mimo`, refined
  as a single-input scenario's), under the same column names where the concept is the
  same (the loop-at-a-time reserves of the worst channel, Ms = sup σ_max(S), ρ) and the
  multiloop disk margin and singular-value margins beside them.

Every route simulates through the one engine, :func:`raclab.simulate.simulate`.
"""

from __future__ import annotations

import math

import numpy as np

from ..benchmarks import actuator_poles
from ..frozen import frozen_figures, frozen_trajectories
from ..loops import MultiInputLoop
from ..margins import loop_margins
from ..simulate import METRICS, simulate
from .spec import BENCHMARK_PARAMETERS, SweepSpec

__all__ = ["evaluate", "FROZEN_COLUMNS", "ALONG_RUN_COLUMNS", "MIMO_FROZEN_COLUMNS",
           "MIMO_ALONG_RUN_COLUMNS"]

#: Frozen-loop figures kept per scenario, with a suffix saying where the loop was frozen.
FROZEN_COLUMNS = ("phase_margin_deg", "phase_reserve_deg", "gain_margin_db", "gain_reserve_db",
                  "delay_margin_s", "peak_sensitivity", "small_gain_index", "disk_margin",
                  "frozen_stable")

# the FrozenTrajectory array of a frozen column of another name
_TRAJECTORY_FIELD = {"frozen_stable": "closed_loop_stable"}

#: A multi-input scenario's frozen figures (MimoFrozenTrajectory's; the reserves of the
#: worst input channel), with the suffix ``_final``.
MIMO_FROZEN_COLUMNS = ("phase_reserve_deg", "gain_reserve_db", "delay_margin_s",
                       "peak_sensitivity", "small_gain_index", "disk_margin",
                       "singular_value_phase_margin_deg", "singular_value_gain_reserve_db",
                       "frozen_stable")

#: The worst frozen figures along a multi-input run (:class:`raclab.frozen_mimo.MimoFrozenSummary`).
MIMO_ALONG_RUN_COLUMNS = ("worst_disk_margin", "worst_singular_value_phase_margin_deg",
                          "worst_singular_value_gain_reserve_db", "worst_phase_reserve_deg",
                          "worst_phase_reserve_channel", "worst_gain_reserve_db",
                          "worst_gain_reserve_channel", "worst_delay_margin_s",
                          "worst_delay_margin_channel", "worst_peak_sensitivity",
                          "worst_small_gain_index", "first_frozen_unstable_at_s")

#: The worst frozen figures along a run (from :class:`raclab.frozen.FrozenSummary`).
ALONG_RUN_COLUMNS = ("worst_phase_reserve_deg", "worst_gain_reserve_db", "worst_delay_margin_s",
                     "worst_peak_sensitivity", "worst_small_gain_index", "worst_disk_margin",
                     "crossover_min_rad_s",
                     "crossover_max_rad_s", "first_frozen_unstable_at_s")


def evaluate(spec: SweepSpec, rows):
    """Run the scenarios of ``rows`` (a slice of ``spec.scenarios()``); one result row each.

    Returns a pandas DataFrame: the columns of ``rows`` (``scenario_id`` and the swept
    parameters), then ``status``, ``diverged_at_s`` and the metrics.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    rows : pandas.DataFrame
        At least one row of ``spec.scenarios()``.

    Returns
    -------
    pandas.DataFrame
        One row per scenario.
    """
    import pandas

    if len(rows) == 0:
        raise ValueError("evaluate needs at least one row")
    if spec.benchmark is not None and not _needs_general_engine(spec):
        results = _benchmark_table(spec, rows)
    else:
        results = _general_engine(spec, rows)
    out = rows.reset_index(drop=True).copy()
    for name, column in results.items():
        out[name] = column
    return pandas.DataFrame(out)


def _needs_general_engine(spec: SweepSpec) -> bool:
    beyond_run = [name for name in ("delay_s", "sample_period_s")
                  if spec.base.get(name, 0.0) > 0.0 or name in spec.parameter_names]
    return bool(beyond_run) or spec.frozen_along_run


# -- the benchmark's table -----------------------------------------------------------------
def _benchmark_table(spec: SweepSpec, rows) -> dict:
    params = _benchmark_columns(spec, rows)
    del params["delay_s"], params["sample_period_s"]
    k_bounds = np.column_stack([params.pop("k_lower"), params.pop("k_upper")])
    table = actuator_poles.run(**params, k_bounds=k_bounds)
    out = {"status": table.status, "diverged_at_s": table.diverged_at_s}
    for name in actuator_poles.SIMULATION_COLUMNS:
        out[name] = getattr(table, name)
    # the table carries PM, GM and ρ; the delay margin, Ms and stability need the margins
    # again (about 7 µs a loop, next to 250 µs of simulation)
    gain = np.maximum(table.max_k, 1.0e-8)
    margins = loop_margins(actuator_poles.frozen_loop(gain, params["a"], params["tau1"],
                                                      params["tau2"]))
    out.update(_frozen(margins, table.small_gain_index_at_max_k, "_at_max_k"))
    return out


def _benchmark_columns(spec: SweepSpec, rows) -> dict:
    """Every benchmark parameter as a column: swept, else the base override, else the default."""
    columns = {}
    for name, (default, _, _) in BENCHMARK_PARAMETERS.items():
        if name in spec.parameter_names:
            columns[name] = rows[name].to_numpy(dtype=float)
        else:
            columns[name] = np.full(len(rows), float(spec.base.get(name, default)))
    return columns


# -- the general engine --------------------------------------------------------------------
def _general_engine(spec: SweepSpec, rows) -> dict:
    records = rows.to_dict("records")
    if spec.benchmark is not None:
        cases = [_benchmark_case(spec, record) for record in records]
    else:
        sections: dict = {}  # the parts of the chunk's scenarios that its rows share
        cases = [_scenario_case(mapping, sections) for mapping in spec.scenario_mappings(records)]
    columns: dict = {}
    # one batch per simulation setting; the loops of a sweep share their structure
    groups: dict = {}
    for i, (_, settings) in enumerate(cases):
        groups.setdefault(settings, []).append(i)
    for settings, members in groups.items():
        t_final, dt, method, bound = settings
        loops = [cases[i][0] for i in members]
        record_points = spec.frozen_points if spec.frozen_along_run else 1
        result = simulate(loops, t_final=t_final, dt=dt, method=method,
                          record_points=record_points, divergence_bound=bound)
        multi_input = isinstance(loops[0], MultiInputLoop)
        if not spec.frozen_along_run:
            along = [None] * len(loops)
        elif multi_input:
            from ..frozen_mimo import frozen_mimo_trajectories  # raclab.mimo: scipy.optimize

            along = frozen_mimo_trajectories(loops, result, refine=spec.frozen_refine)
        else:
            along = frozen_trajectories(loops, result, refine=spec.frozen_refine)
        frozen = (_mimo_frozen_points if multi_input else _frozen_points)(spec, loops, result, along)
        along_columns = MIMO_ALONG_RUN_COLUMNS if multi_input else ALONG_RUN_COLUMNS
        for j, i in enumerate(members):
            for name, value in _scenario_row(spec, result, j, frozen[j], along[j],
                                             along_columns).items():
                columns.setdefault(name, [None] * len(cases))[i] = value
    return {name: np.array(values) for name, values in columns.items()}


def _benchmark_case(spec: SweepSpec, record):
    p = spec.benchmark_parameters(record)
    loop = actuator_poles.adaptive_loop(
        gamma=p["gamma"], sigma=p["sigma"], a=p["a"], am=p["am"], bm=p["bm"], tau1=p["tau1"],
        tau2=p["tau2"], k_bounds=(p["k_lower"], p["k_upper"]), u_max=p["u_max"],
        disturbance_amplitude=p["disturbance_amplitude"],
        disturbance_frequency_rad_s=p["disturbance_frequency_rad_s"], delay_s=p["delay_s"],
        sample_period_s=p["sample_period_s"] or None)
    return loop, (p["t_final"], p["dt"], "euler", actuator_poles.DIVERGENCE_LIMIT)


def _scenario_case(mapping, sections: dict):
    from ..config import parse_scenario

    scenario = parse_scenario(mapping, source="scenario", sections=sections)
    s = scenario.simulation
    return scenario.loop, (s.t_final, s.dt, s.method, s.divergence_bound)


def _frozen_points(spec: SweepSpec, loops, result, along) -> list[dict]:
    """The frozen figures of each scenario where the benchmark freezes it (its largest k),
    else at the final estimate: one batch for all of them. A scenario's trajectory along
    the run ends with the loop frozen at its final estimate, and gives them as they are."""
    benchmark = spec.benchmark is not None
    suffix = "_at_max_k" if benchmark else "_final"
    points = result.theta_final.copy()
    if benchmark:
        points[:, 0] = np.maximum(result.theta_max[:, 0], 1.0e-8)
    rows = [_frozen_missing(suffix) for _ in loops]
    ends = set() if benchmark else {j for j, trajectory in enumerate(along) if trajectory is not None
                                    and trajectory.t.size and trajectory.t[-1] == result.t_final}
    for j in ends:
        rows[j] = {f"{name}{suffix}": getattr(along[j], _TRAJECTORY_FIELD.get(name, name))[-1].item()
                   for name in FROZEN_COLUMNS}
    finite = [j for j in range(len(loops)) if np.isfinite(points[j]).all() and j not in ends]
    if finite:
        margins, rho = frozen_figures([loops[j] for j in finite], [points[j] for j in finite])
        figures = _frozen(margins, rho, suffix)
        for k, j in enumerate(finite):
            rows[j] = {name: value[k].item() for name, value in figures.items()}
    return rows


def _scenario_row(spec: SweepSpec, result, j: int, frozen: dict, trajectory,
                  along_columns) -> dict:
    row = {"status": str(result.status[j]), "diverged_at_s": float(result.diverged_at_s[j])}
    benchmark = spec.benchmark is not None
    names = ("k", "kr") if benchmark else result.parameter_names  # the table's names
    for name in METRICS:
        row[name] = float(result.metrics[name][j])
    for i, name in enumerate(names):
        # the benchmark's max_k is the listing's largest k (from 0), a scenario's max |θ̂_i|
        row[f"max_{name}" if benchmark else f"max_abs_{name}"] = float(
            result.theta_max[j, i] if benchmark else result.theta_max_abs[j, i])
        row[f"final_{name}"] = float(result.theta_final[j, i])
    row.update(frozen)
    if trajectory is not None:
        if trajectory.t.size:
            values = trajectory.summary().to_dict()
            row.update({name: values[name] for name in along_columns})
        else:
            row.update({name: math.nan for name in along_columns})
    return row


def _mimo_frozen_points(spec: SweepSpec, loops, result, along) -> list[dict]:
    """A multi-input scenario's frozen figures at its final estimate (``_final``): its
    trajectory's last instant when it ends there, else one batch for all of them."""
    from ..frozen_mimo import mimo_figures_of

    ends = {j: trajectory for j, trajectory in enumerate(along) if trajectory is not None
            and trajectory.t.size and trajectory.t[-1] == result.t_final}
    finite = [j for j in range(len(loops)) if np.isfinite(result.theta_final[j]).all() and j not in ends]
    computed = mimo_figures_of([(loops[j], [result.t_final], result.theta_final[j:j + 1])
                                for j in finite], result.t_final)
    known = {**ends, **dict(zip(finite, computed))}
    rows = []
    for j in range(len(loops)):
        if j not in known:
            row = {f"{name}_final": math.nan for name in MIMO_FROZEN_COLUMNS}
            row["frozen_stable_final"] = False
        else:
            row = {f"{name}_final": _last(known[j], name) for name in MIMO_FROZEN_COLUMNS}
        rows.append(row)
    return rows


def _last(trajectory, name: str):
    """The figure at the trajectory's last instant: a reserve (0 where unstable), of the
    worst channel for a per-channel figure."""
    if name == "frozen_stable":
        return bool(trajectory.closed_loop_stable[-1])
    return float(trajectory.worst_channel(name)[-1])


def _frozen(margins, small_gain, suffix: str) -> dict:
    return {
        f"phase_margin_deg{suffix}": np.asarray(margins.phase_margin_deg, dtype=float),
        f"phase_reserve_deg{suffix}": np.asarray(margins.phase_reserve_deg, dtype=float),
        f"gain_margin_db{suffix}": np.asarray(margins.gain_margin_db, dtype=float),
        f"gain_reserve_db{suffix}": np.asarray(margins.gain_reserve_db, dtype=float),
        f"delay_margin_s{suffix}": np.asarray(margins.delay_margin_s, dtype=float),
        f"peak_sensitivity{suffix}": np.asarray(margins.peak_sensitivity, dtype=float),
        f"small_gain_index{suffix}": np.asarray(small_gain, dtype=float),
        f"disk_margin{suffix}": np.asarray(margins.disk_margin, dtype=float),
        f"frozen_stable{suffix}": np.asarray(margins.closed_loop_stable, dtype=bool),
    }


def _frozen_missing(suffix: str) -> dict:
    out = {f"{name}{suffix}": math.nan for name in FROZEN_COLUMNS}
    out[f"frozen_stable{suffix}"] = False
    return out
