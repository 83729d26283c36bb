"""Compiled, batched simulation of adaptive loops: forward Euler (the spec's order) and RK4.

``simulate(loops, t_final=..., dt=...)`` checks a batch of loops of the same structure, packs
them into arrays (one row per loop) and runs them, on every core, in the kernel generated for
that structure (:mod:`raclab._engine`). Each step:

1. the signals at t (sampled once per batch on the step grid, shared where equal);
2. the measurement, the tracking error e and the regressor ω from the current states;
3. u = sat(rate_limit(θ̂ᵀω)), delayed into the actuator chain;
4. the derivatives of every state (plant, actuator, sensor, reference model, θ̂ with its
   modifications), all from the current states;
5. the update (Euler, or RK4 with the signals at the half step and the delay buffers held
   over the step), then the box projection of θ̂;
6. metrics, a decimated trace, and the divergence check (non-finite, or beyond ``bound``).

A diverged scenario stops with status ``diverged`` and its time; the others go on.

Sampled-data controllers (``AdaptiveLoop.sample_period_s = T_s``; ``None`` is continuous).
T_s must be an integer multiple N of dt (to 1e-9 relative; it is then taken as N·dt). At the
sample instants t_k = k·T_s (the steps k·N) the controller samples the measurement and the
signals, forms e, ω and u = sat(rate_limit(θ̂_kᵀω_k)) — the rate limit then allows
|u_k − u_{k−1}| <= rate_limit·T_s — and the rate θ̂'(t_k) of its law, modifications and
smooth projection included. u_k, ω_k and θ̂_k are held (zero-order hold) over [t_k, t_{k+1});
at t_{k+1} the discrete law θ̂_{k+1} = θ̂_k + T_s·θ̂'(t_k), then the box projection, takes
effect (a run that ends inside an interval ends with θ̂_k, the estimate in effect). The
plant, the unmodeled dynamics, the delay buffers, the reference model and the
metrics go on at every step dt (Euler, or RK4 whose stages hold u); metrics and trace see
the held u, θ̂ and θ̂'(t_k) (so δu = (θ̂_k − θ̄)ᵀω_k) and the tracking error of the moment.
With N = 1 the Euler run is the continuous Euler run, bit for bit: the continuous step
already forms u and θ̂' from the states at the step's start and moves θ̂ by dt·θ̂' at its
end, which is the discrete law over T_s = dt. (RK4 with N = 1 is not the continuous RK4
run: its stages hold u and θ̂, as a sampled controller does.)
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field

import numpy as np

from ._engine import (ARGUMENTS, CARRY_FIELDS, LAG, METRICS, MODE, STATE_SPACE, Structure,
                      compiling, kernel_for, metric_columns, trace_columns)
from ._plottable import Plottable
from ._threads import run_in_parts
from ._validate import integer, real_number
from ._values import ValueEquality, by_value
from .errors import invalid_type, invalid_value
from .laws import LAW_FIELDS, LAW_NEUTRAL
from .loops import AdaptiveLoop, FirstOrderLag, MultiInputLoop, SecondOrderMode, TransportDelay
from .status import RunStatus

__all__ = ["SimResult", "simulate", "check_step", "check_sample_period", "METRICS"]

_MAX_ELEMENT_PARAMS = 64


# ---------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SimResult(Plottable, ValueEquality):
    """A batch of simulated loops (a single loop is a batch of one).

    Attributes
    ----------
    t : ndarray (T,)
        Times of the decimated trace.
    error_norm, control : ndarray (B, T)
        ‖e‖ (|e| for output feedback; ‖ỹ − C x̂‖ for a multi-input loop on an observer)
        and the applied u; for a multi-input loop ``control`` is (B, T, m), one column per
        input.
    theta_hat : ndarray (B, T, q)
    x, x_m : ndarray (B, T, n), (B, T, n_m)
        The plant's and the reference model's states (the observer's x̂ for a multi-input
        loop on an observer).
    metrics : dict of ndarray (B,)
        ``METRICS``: RMS and max tracking error, RMS and max |u|, the fraction of steps in
        saturation, RMS and max ‖θ̂'‖, RMS and max of δu = (θ̂ − θ̄)ᵀω (spec section 5).
    theta_max_abs, theta_final : ndarray (B, q)
        max |θ̂_i| over the run, and θ̂ at its end (t = ``t_final``, after the last step).
    theta_max, theta_min : ndarray (B, q)
        The largest and the smallest θ̂_i over the run, θ̂(0) included (``theta_max_abs``
        is the larger of ``theta_max`` and ``−theta_min``).
    status : ndarray of str (B,)
        ``"ok"`` or ``"diverged"``; ``diverged_at_s`` is the time (NaN when ok).
    parameter_names : list of str
    excursion_theta, excursion_at_s : ndarray (B, q), (B,)
        θ̂ where Σ (θ̂_i − θ̂_i(0))² over the frozen loop's parameters is largest, and when.
    window_steps, window_theta : tuple of ndarray
        Per scenario, the steps of the ``windows`` asked for and θ̂ at each (NaN once
        diverged).
    steps, record_points, divergence_bound, theta_bar
        The settings of the run (``t_final`` is ``steps·dt``): enough to run one of its
        scenarios again, bit for bit.
    """

    t: np.ndarray
    error_norm: np.ndarray
    control: np.ndarray
    theta_hat: np.ndarray
    x: np.ndarray
    x_m: np.ndarray
    metrics: dict
    theta_max_abs: np.ndarray
    theta_final: np.ndarray
    status: np.ndarray
    diverged_at_s: np.ndarray
    parameter_names: list = field(default_factory=list)
    dt: float = 0.0
    method: str = "euler"
    excursion_theta: np.ndarray | None = None
    excursion_at_s: np.ndarray | None = None
    window_steps: tuple = ()
    window_theta: tuple = ()
    steps: int = 0
    record_points: int = 0
    divergence_bound: float = math.inf
    theta_bar: np.ndarray | None = None
    theta_max: np.ndarray | None = None
    theta_min: np.ndarray | None = None

    @property
    def t_final(self) -> float:
        """The end of the run: ``steps`` steps of ``dt``."""
        return self.steps * self.dt

    def __len__(self) -> int:
        return self.status.shape[0]

    def summary(self, index: int = 0) -> dict:
        """Scenario ``index``: metrics, status, final and max |θ̂| by name."""
        out = {name: float(values[index]) for name, values in self.metrics.items()}
        out["status"] = str(self.status[index])
        out["diverged_at_s"] = float(self.diverged_at_s[index])
        for j, name in enumerate(self.parameter_names):
            out[f"final_{name}"] = float(self.theta_final[index, j])
            out[f"max_abs_{name}"] = float(self.theta_max_abs[index, j])
        return out

    def to_dict(self) -> dict:
        return {"t": self.t.tolist(), "summaries": [self.summary(i) for i in range(len(self))],
                "parameter_names": list(self.parameter_names), "dt": self.dt, "method": self.method}

    def _repr_html_(self) -> str:
        """Notebook display: ``summary(i)`` as an HTML table, one row per scenario."""
        from ._html import MAX_ROWS, table

        rows = [{"scenario": i, **self.summary(i)} for i in range(min(len(self), MAX_ROWS))]
        return table(rows, caption=f"SimResult: {len(self)} scenario(s), {self.t.size} samples, "
                     f"{self.method}, dt = {self.dt:g} s", max_rows=MAX_ROWS,
                     total_rows=len(self))


# ---------------------------------------------------------------------------------------
# packing and the entry point
# ---------------------------------------------------------------------------------------
def _chain_tables(chain):
    """The (kind, states) of a chain's elements (its delay apart), their parameter rows
    (``_MAX_ELEMENT_PARAMS`` wide), and the chain's number of states (kept on the chain,
    which is immutable: a batch asks for them several times)."""
    if "_simulation_tables" not in chain.__dict__:
        chain.__dict__["_simulation_tables"] = _tables_of(chain)
    return chain.__dict__["_simulation_tables"]


def _tables_of(chain):
    elements, params = [], []
    for element in chain.dynamics:
        row = np.zeros(_MAX_ELEMENT_PARAMS)
        if isinstance(element, TransportDelay):
            continue
        if isinstance(element, FirstOrderLag):
            elements.append((LAG, 1))
            row[0] = element.tau
        elif isinstance(element, SecondOrderMode):
            elements.append((MODE, 2))
            row[:2] = element.wn, element.zeta
        else:
            k = element.A.shape[0]
            if 1 + k * k + 2 * k + 1 > _MAX_ELEMENT_PARAMS:
                raise invalid_value("StateSpaceDynamics", "at most 6 states per block", k)
            elements.append((STATE_SPACE, k))
            row[0] = k
            row[1:1 + k * k] = element.A.ravel()
            row[1 + k * k:1 + k * k + k] = element.B.ravel()
            row[1 + k * k + k:1 + k * k + 2 * k] = element.C.ravel()
            row[1 + k * k + 2 * k] = element.D
        params.append(row)
    params = np.array(params) if params else np.zeros((0, _MAX_ELEMENT_PARAMS))
    return tuple(elements), params, sum(width for _, width in elements)


_LOOPS = (AdaptiveLoop, MultiInputLoop)


def _kind(loop) -> str:
    return "state" if isinstance(loop, MultiInputLoop) else loop.controller.kind


def _batch_key(loop) -> tuple:
    """What must be equal across a batch: dimensions, element kinds, terms, law form."""
    ctrl = loop.control_regressor
    return (type(loop), loop.plant.order, loop.reference_model.order, _kind(loop),
            loop.plant.regressor.terms, id(loop.plant.regressor.function),
            ctrl and ctrl.terms, ctrl and id(ctrl.function),
            tuple(_chain_tables(actuator)[0] for actuator in loop.actuators),
            _chain_tables(loop.sensor)[0], _state_sensor_tables(loop), loop.law.error,
            loop.parameter_count, _observed_outputs(loop))


def _observed_outputs(loop) -> int:
    """p of a multi-input loop on an observer, else 0."""
    return loop.outputs if isinstance(loop, MultiInputLoop) and loop.has_observer else 0


def _per_state_sensors(loop) -> bool:
    return isinstance(loop, MultiInputLoop) and loop.has_sensor_dynamics


def _sensor_chains(loop) -> tuple:
    """The chains whose states the kernel's sensor block holds: each measurement's (a
    multi-input loop with sensor dynamics), else the sensor of y (none for several inputs)."""
    return loop.sensors if _per_state_sensors(loop) else (loop.sensor,)


def _state_sensor_tables(loop) -> tuple:
    """The (kind, states) of each measurement's sensor elements (a multi-input loop with
    sensor dynamics; () otherwise)."""
    if not _per_state_sensors(loop):
        return ()
    return tuple(_chain_tables(sensor)[0] for sensor in loop.sensors)


def _linear_map(regressor, n: int) -> np.ndarray:
    return np.asarray(regressor.linear_map, dtype=float) if regressor.linear_map is not None \
        else np.zeros((0, n))


def simulate(loops, *, t_final: float, dt: float, method: str = "euler",
             record_points: int = 2000, divergence_bound: float = 1e6,
             theta_bar=None, windows=None) -> SimResult:
    """Simulate one adaptive loop or a batch of loops of the same structure.

    Parameters
    ----------
    loops : AdaptiveLoop or MultiInputLoop, or a sequence of them
    t_final, dt : float
        Horizon and fixed step in seconds; t_final/dt steps run (rounded when it is an
        integer to 1e-9, else its floor: :func:`step_count`). dt is checked
        against the fastest mode of the loop, and must divide the ``sample_period_s`` of a
        sampled controller (see the module docstring; a batch may mix sampling periods and
        continuous controllers).
    method : str
        ``"euler"`` (the spec's forward Euler, update order as its listing) or ``"rk4"``.
    record_points : int
        About how many samples the decimated trace keeps.
    divergence_bound : float
        A state beyond this magnitude (or non-finite) marks the scenario diverged.
    theta_bar : array_like, optional
        θ̄ of the controller-variation term δu = (θ̂ − θ̄)ᵀω; θ̂(0) by default.
    windows : sequence, optional
        One entry per loop: None, or (start, stop) step ranges whose θ̂ is kept at every
        step start (``SimResult.window_steps`` and ``window_theta``), beside the decimated
        trace; how frozen analysis locates a worst instant at the simulation's resolution.

    Every run also keeps the θ̂ of its largest excursion Σ (θ̂_i − θ̂_i(0))² over the
    parameters the frozen loop depends on (``AdaptiveLoop.frozen_parameters``), and when.

    Returns
    -------
    SimResult
        One row per loop; a diverged run is a ``status``, not an exception.

    Raises
    ------
    InvalidTypeError
        ``loops`` is not an AdaptiveLoop nor a non-empty sequence of them, or a setting is
        not a number.
    InvalidValueError
        A setting out of range, loops of different structures, a dt too long for the
        fastest mode or not dividing a sampling period, a ``theta_bar`` of the wrong size,
        or a run beyond the limits (``MAX_STEP_SCENARIOS``, ``MEMORY_LIMIT_BYTES``).
    """
    batch = [loops] if isinstance(loops, _LOOPS) else list(loops)
    if not batch or not all(isinstance(loop, _LOOPS) for loop in batch):
        raise invalid_type("loops", "an AdaptiveLoop or MultiInputLoop, or a non-empty "
                           "sequence of them", loops)
    t_final, dt, divergence_bound = (
        real_number(name, value, lambda v: v > 0, "a finite number > 0") for name, value in
        (("t_final", t_final), ("dt", dt), ("divergence_bound", divergence_bound)))
    if dt > t_final:
        raise invalid_value("dt", f"a step no longer than t_final ({t_final:g} s)", dt)
    if method not in ("euler", "rk4"):
        raise invalid_value("method", "'euler' or 'rk4'", method)
    record_points = integer("record_points", record_points, 1, "an integer >= 1")
    key = _batch_key(batch[0])
    for i, loop in enumerate(batch[1:], start=1):
        if _batch_key(loop) != key:
            raise invalid_value(f"loops[{i}]", "the structure of loops[0] (same orders, elements, "
                                "regressors, controller and error form)", "a different structure")
    modes = _Memo("linear_modes", lambda loop: (loop.plant.A, loop.reference_model.A,
                                                loop.actuators, loop.sensor.dynamics,
                                                getattr(loop, "sensors", ())))
    checked = set()  # loops with equal linear parts share one modes array: one check each
    for i, loop in enumerate(batch):
        loop_modes = modes(loop)
        if id(loop_modes) not in checked:
            _check_modes(loop_modes, dt, method, f"loops[{i}]" if len(batch) > 1 else "dt")
            checked.add(id(loop_modes))
    # N of each sampled controller (T_s = N·dt), 0 when continuous; a batch may mix them
    sampling = np.array([check_sample_period(loop, dt, f"loops[{i}].sample_period_s"
                                             if len(batch) > 1 else "sample_period_s")
                         for i, loop in enumerate(batch)], dtype=np.int64)

    first = batch[0]
    n, nm, q = first.plant.order, first.reference_model.order, first.parameter_count
    m, w = len(first.actuators), first.regressor_size
    actuator = tuple(_chain_tables(chain)[0] for chain in first.actuators)
    na = sum(_chain_tables(chain)[2] for chain in first.actuators)
    state_sensors = _state_sensor_tables(first)
    sensor = _chain_tables(first.sensor)[0]
    ns = sum(_chain_tables(chain)[2] for chain in _sensor_chains(first))
    steps = step_count(t_final, dt)
    for i, loop in enumerate(batch):
        check_fits_run(loop, steps * dt, f"loops[{i}]." if len(batch) > 1 else "")
    record_every = max(1, steps // record_points)
    rows = (steps + record_every - 1) // record_every

    def stack(fn):
        return np.ascontiguousarray(np.array([fn(loop) for loop in batch], dtype=float))

    if theta_bar is None:
        theta_bar_rows = stack(lambda loop: loop.theta0)
    else:
        theta_bar_rows = np.asarray(theta_bar, dtype=float)
        if theta_bar_rows.shape not in ((q,), (len(batch), q)) or not np.isfinite(theta_bar_rows).all():
            raise invalid_value("theta_bar", f"{q} finite values (or one row of {q} per loop)",
                                theta_bar)
        # a writable C-ordered copy: a read-only view would compile a second kernel signature
        theta_bar_rows = np.array(np.broadcast_to(theta_bar_rows, (len(batch), q)), order="C")
    s0 = stack(lambda loop: np.concatenate([loop.x0, np.zeros(na + ns + nm), loop.theta0]))
    u_delays = np.array([[_delay_steps(chain.delay_s, dt) for chain in loop.actuators]
                         for loop in batch], dtype=np.int64)
    y_delays = np.array([_delay_steps(loop.sensor.delay_s, dt) for loop in batch], dtype=np.int64)
    streams, group = _signal_streams(batch)
    trace_at, metric_at = trace_columns(m, q, n, nm), metric_columns(q)
    block = _check_size(len(batch), steps, len(streams), rows, trace_at.width,
                        max(m * u_delays.max(), y_delays.max()))
    traces = np.empty((len(batch), rows, trace_at.width))  # NaN where a run never reached
    metrics = np.zeros((len(batch), metric_at.width))
    weights = np.zeros((len(batch), q))
    frozen_parameters = _Memo("frozen_parameters", lambda loop: (
        loop.plant, loop.regressor if isinstance(loop, MultiInputLoop) else loop.controller,
        loop.actuators, loop.sensor))
    for i, loop in enumerate(batch):
        weights[i, list(frozen_parameters(loop))] = 1.0
    ranges, window_steps = _windows(windows, len(batch), steps)
    window_traces = np.empty((len(batch), max(max((w.size for w in window_steps), default=0), 1), q))
    ctrl_regressor = first.control_regressor
    compiled_laws = [loop.law.compiled(q) for loop in batch]
    # a multi-input loop: the matrices row-major, entry (i, j) at i·m + j (B, PB n×m; Θ* p×m;
    # B_c, B_m n×k: k commands); its state is measured, so no output row (C, C_m) enters,
    # or, on an observer, C is p×n, C_m holds L (n×p) and PB holds Eᵀ (p×m)
    measured = isinstance(first, AdaptiveLoop)
    observed = _observed_outputs(first)
    packed = dict(
        s0=s0, A=stack(lambda loop: loop.plant.A),
        BL=stack(lambda loop: (loop.plant.B * loop.plant.input_effectiveness).ravel()),
        Bd=stack(lambda loop: loop.plant.B.ravel()),
        Bc=stack(lambda loop: loop.command_input.ravel() if not measured else np.zeros(n)),
        C=stack(lambda loop: loop.plant.C.ravel() if measured or observed else np.zeros(n)),
        theta_star=stack(lambda loop: loop.plant.theta_star).reshape(len(batch), -1),
        plant_map=stack(lambda loop: _linear_map(loop.plant.regressor, n)),
        ctrl_map=stack(lambda loop: _linear_map(loop.control_regressor, n))
        if ctrl_regressor is not None else np.zeros((len(batch), 0, n)),
        a_par=stack(lambda loop: np.concatenate([_chain_tables(chain)[1]
                                                 for chain in loop.actuators])
                    ).reshape(len(batch), -1, _MAX_ELEMENT_PARAMS),
        s_par=stack(lambda loop: np.concatenate([_chain_tables(chain)[1]
                                                 for chain in _sensor_chains(loop)])
                    ).reshape(len(batch), -1, _MAX_ELEMENT_PARAMS),
        Am=stack(lambda loop: loop.reference_model.A),
        Bm=stack(lambda loop: loop.reference_model.B.ravel()),
        Cm=stack(lambda loop: loop.reference_model.C.ravel() if measured else
                 loop.observer.gain.ravel() if observed else np.zeros(nm)),
        law=np.array([c[0] for c in compiled_laws]),
        # one Γ_j per column of θ̂, stacked by rows (m = 1: Γ itself)
        gamma=stack(lambda loop: loop.law.column_gammas(w, m).reshape(m * w, w)),
        PB=stack(lambda loop: loop.observer.error_gain.T.ravel() if observed else
                 loop.lyapunov_pb().ravel() if loop.law.error == "lyapunov" else np.zeros(n)),
        u_max=stack(lambda loop: [chain.u_max for chain in loop.actuators]),
        sample_steps=sampling, u_delay=u_delays, y_delay=y_delays,
        rate_limit=stack(lambda loop: [chain.rate_limit for chain in loop.actuators]),
        lower=np.array([c[1] for c in compiled_laws]), upper=np.array([c[2] for c in compiled_laws]),
        theta_bar=theta_bar_rows, excursion_weights=weights)
    kernel = kernel_for(_engine_structure(first, packed, (actuator, na), (sensor, ns), method, m,
                                          state_sensors))
    carry = np.zeros((len(batch), len(CARRY_FIELDS) + 2 * q + m))
    carry[:, CARRY_FIELDS.index("diverged")] = np.nan
    diverged = np.full(len(batch), np.nan)
    packed.update(
        group=group, dt=float(dt), steps=steps, bound=float(divergence_bound),
        record_every=record_every, traces=traces, metrics=metrics, windows=ranges,
        window_traces=window_traces, state=s0.copy(), carry=carry, diverged=diverged,
        u_buffers=np.zeros((len(batch), m, max(int(u_delays.max()), 1))),
        y_buffers=np.zeros((len(batch), max(int(y_delays.max()), 1))))
    for start in range(0, steps, block):
        stop = min(steps, start + block)
        packed.update(signals=_signal_block(streams, dt, start, stop, method == "rk4"),
                      start=start, stop=stop)
        with compiling() if not kernel.signatures else contextlib.nullcontext():
            run_in_parts(kernel, len(batch), *(packed[name] for name in ARGUMENTS))
        if not np.isnan(diverged).any():
            break  # every scenario diverged: nothing left to step
    theta_max, theta_min = metrics[:, metric_at["theta_max"]], metrics[:, metric_at["theta_min"]]
    return SimResult(
        t=np.arange(rows) * record_every * dt, error_norm=traces[:, :, trace_at.at("error_norm")],
        control=traces[:, :, trace_at.at("u")] if m == 1 else traces[:, :, trace_at["u"]],
        theta_hat=traces[:, :, trace_at["theta"]], x=traces[:, :, trace_at["x"]],
        x_m=traces[:, :, trace_at["x_m"]],
        metrics={name: metrics[:, metric_at.at(name)] for name in METRICS},
        theta_max_abs=np.maximum(theta_max, -theta_min),
        theta_final=metrics[:, metric_at["theta_final"]],
        status=np.where(np.isnan(diverged), RunStatus.OK, RunStatus.DIVERGED), diverged_at_s=diverged,
        parameter_names=first.parameter_names, dt=float(dt), method=method,
        excursion_theta=metrics[:, metric_at["excursion_theta"]],
        excursion_at_s=metrics[:, metric_at.at("excursion_step")] * dt,
        window_steps=window_steps,
        window_theta=tuple(window_traces[i, :w.size] for i, w in enumerate(window_steps)),
        steps=steps, record_points=record_points, divergence_bound=float(divergence_bound),
        theta_bar=theta_bar_rows, theta_max=theta_max, theta_min=theta_min)


def _terms(regressor, n: int) -> tuple:
    """(term, width) of each term of a regressor, for the generated kernel."""
    if regressor is None:
        return ()
    widths = {"bias": 1, "state": n, "abs_state_times_state": n, "cube": n,
              "linear": 0 if regressor.linear_map is None else np.shape(regressor.linear_map)[0],
              "function": regressor.function_size}
    return tuple((t, widths[t]) for t in regressor.terms)


def _engine_structure(first, packed: dict, actuator, sensor, method: str, m: int,
                      state_sensors: tuple = ()) -> Structure:
    """The structure the generated kernel is written for: sizes and kinds from the first
    loop, the features used and the nonzero entries from the whole packed batch."""

    def nonzero(array):
        flat = array.reshape(array.shape[0], -1)
        return tuple(int(i) for i in np.flatnonzero((flat != 0).any(axis=0)))

    n, q, w = first.plant.order, first.parameter_count, first.regressor_size
    gamma = nonzero(packed["gamma"])
    if all(i % (w * w) % (w + 1) == 0 for i in gamma):  # diagonal Γ_j: one kernel whatever its zeros
        gamma = tuple(j * w * w + i for j in range(m) for i in range(0, w * w, w + 1))
    # delays, the rate limit, sampling and law modifications beyond the leakage −σθ̂ (−σΓθ̂
    # included): all in the kernel (branching per scenario) when some member uses one, else
    # none (two kernels per structure, not one per combination)
    beyond_leakage = [i for i, name in enumerate(LAW_FIELDS) if name != "sigma"]
    used = ((packed["u_delay"] > 0).any(axis=1) | (packed["y_delay"] > 0)
            | (packed["sample_steps"] > 0) | (packed["rate_limit"] < math.inf).any(axis=1)
            | (packed["law"][:, beyond_leakage] != np.array(LAW_NEUTRAL)[beyond_leakage]).any(axis=1)
            ).any()
    ctrl = first.control_regressor
    return Structure(
        n=n, m=m, commands=first.commands,
        na=actuator[1], ns=sensor[1], nm=first.reference_model.order, q=q,
        p=packed["theta_star"].shape[1], actuator=actuator[0], sensor=sensor[0],
        plant_terms=_terms(first.plant.regressor, n),
        control_terms=_terms(ctrl, n), output_feedback=_kind(first) == "output",
        lyapunov=first.law.error == "lyapunov", rk4=method == "rk4",
        # (a multi-input loop has no sensor delay nor sampling)
        features=frozenset(() if not used else ("u_delay", "rate_limit", "law_modifications")
                           if isinstance(first, MultiInputLoop) else
                           ("u_delay", "y_delay", "sampled", "rate_limit", "law_modifications")),
        nonzero=(("gamma", gamma),) + tuple((name, nonzero(packed[name])) for name in (
            "A", "BL", "Bd", "Bc", "C", "theta_star", "plant_map", "ctrl_map", "Am", "Bm", "Cm", "PB",
            "excursion_weights")),
        functions=(first.plant.regressor.function, ctrl.function if ctrl is not None else None),
        state_sensors=state_sensors, observed_outputs=_observed_outputs(first))


class _Memo:
    """A cached property of the loops, computed once per distinct ``key(loop)`` (by value:
    the loops of a sweep share their plant, say, in equal but distinct objects). A loop
    that has it already (simulated before) gives it at once."""

    def __init__(self, attribute: str, key):
        self.attribute, self.key, self.known, self.same = attribute, key, {}, {}

    def __call__(self, loop):
        if self.attribute in loop.__dict__:
            return loop.__dict__[self.attribute]
        parts = self.key(loop)
        # the very parts of an earlier loop (a sweep's chunk shares them) need no image;
        # they are kept with the value, so that their ids are not reused
        seen = self.same.get(tuple(map(id, parts)))
        if seen is None:
            key = by_value(parts)
            if key not in self.known:
                self.known[key] = getattr(loop, self.attribute)
            seen = self.same[tuple(map(id, parts))] = (parts, self.known[key])
        # the property depends on the key's parts alone: this loop's value is the same
        loop.__dict__[self.attribute] = seen[1]
        return seen[1]


def _windows(windows, size: int, steps: int):
    """The kernel's (size, W, 2) step ranges (sorted, merged, clipped to the run; rows of −1
    pad) and, per scenario, the steps they record."""
    if windows is None:
        windows = [None] * size
    windows = list(windows)
    if len(windows) != size:
        raise invalid_value("windows", f"one entry per loop ({size})", f"{len(windows)} entries")
    merged = []
    for entry in windows:
        spans = []
        if entry is not None:
            pairs = np.asarray(entry, dtype=np.int64).reshape(-1, 2)
            for start, stop in sorted(pairs.tolist()):
                start, stop = max(0, start), min(steps, stop)
                if stop <= start:
                    continue
                if spans and start <= spans[-1][1]:
                    spans[-1][1] = max(spans[-1][1], stop)
                else:
                    spans.append([start, stop])
        merged.append(spans)
    width = max(1, max(len(spans) for spans in merged))
    ranges = np.full((size, width, 2), -1, dtype=np.int64)
    recorded = []
    for i, spans in enumerate(merged):
        if spans:
            ranges[i, :len(spans)] = spans
        recorded.append(np.concatenate([np.arange(a, b) for a, b in spans]) if spans
                        else np.zeros(0, dtype=np.int64))
    return ranges, tuple(recorded)


def _delay_steps(seconds: float, dt: float) -> int:
    return int(round(seconds / dt))


def check_sample_period(loop: AdaptiveLoop, dt: float, name: str = "sample_period_s") -> int:
    """N = T_s/dt of a sampled controller (0 for a continuous one), refusing a T_s that is
    not an integer multiple of dt (to 1e-9 relative) with a message naming ``name`` and the
    nearest valid sampling periods.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop; its ``sample_period_s`` is T_s.
    dt : float
        The simulation step in seconds.
    name : str, optional
        The field the message names.

    Returns
    -------
    int
        N >= 1, or 0 for a continuous controller.

    Raises
    ------
    InvalidValueError
        T_s is not an integer multiple of dt.
    """
    period = loop.sample_period_s
    if period is None:
        return 0
    ratio = period / dt
    steps = int(round(ratio))
    if steps >= 1 and abs(period - steps * dt) <= 1e-9 * period:
        return steps
    nearest = sorted({max(1, math.floor(ratio)), max(1, math.ceil(ratio))})
    listing = " or ".join(f"{k * dt:.12g} s" for k in nearest)
    raise invalid_value(name, f"an integer multiple of dt = {dt:g} s (nearest: {listing})", period)


def _signal_streams(batch):
    """One stream of the signals (``signal_set``: r, d_in, d_out, noise; r and d_in per input
    of a multi-input loop) per distinct set in the batch, and each loop's set."""
    streams, keys, same, group = [], {}, {}, []
    for loop in batch:
        key = loop.signal_set
        index = same.get(tuple(map(id, key)))  # the very signals of an earlier loop
        if index is None:
            index = keys.setdefault(key, len(keys))  # equal ones, by value
            same[tuple(map(id, key))] = index  # (key is kept alive in keys or by the loop)
        if index == len(streams):
            streams.append([signal.stream() for signal in key])
        group.append(index)
    return streams, np.array(group, dtype=np.int64)


def _signal_block(streams, dt: float, start: int, stop: int, half_steps: bool) -> np.ndarray:
    """The signals (``signal_set``), each contiguous, at the steps ``start`` to
    ``stop`` (both ends), and at the half steps between them for RK4."""
    if half_steps:
        t = np.arange(2 * start, 2 * stop + 1) * (0.5 * dt)
        t[::2] = np.arange(start, stop + 1) * dt  # the step times exactly as step·dt
    else:
        t = np.arange(start, stop + 1) * dt
    return np.ascontiguousarray(np.array([[stream.next(t) for stream in key] for key in streams]))


def step_count(t_final: float, dt: float) -> int:
    """The steps of a run: t_final/dt, rounded when it is an integer to 1e-9 (0.7/0.1 is 7,
    not the 6 of int(0.7/0.1) = int(6.9999...)), else its floor."""
    ratio = t_final / dt
    if not math.isfinite(ratio):  # a subnormal dt: more steps than a float holds
        raise invalid_value("dt", f"a step giving a finite number of steps over t_final = "
                            f"{t_final:g} s", dt)
    nearest = round(ratio)
    return int(nearest) if abs(ratio - nearest) <= 1e-9 * max(1.0, ratio) else math.floor(ratio)


#: The most steps × scenarios one call of :func:`simulate` takes (a sweep's limit is per
#: chunk): about three hours of the general engine on two cores. Longer work is refused.
MAX_STEP_SCENARIOS = 10 ** 11
#: The most memory one call may allocate for its traces, delay buffers and signal blocks.
MEMORY_LIMIT_BYTES = 4 * 2 ** 30
_SIGNAL_BLOCK_BYTES = 2 ** 25  # signals in blocks of at most 32 MiB (bounded memory)


def _check_size(size: int, steps: int, signal_sets: int, rows: int, columns: int,
                delay_steps: int) -> int:
    """Refuse a run too long or too large to do; return the steps per signal block."""
    if size * steps > MAX_STEP_SCENARIOS:
        raise invalid_value("t_final", f"at most {MAX_STEP_SCENARIOS:.0e} steps × scenarios in "
                            "one run (about three hours of computing); shorten the horizon, "
                            "lengthen dt or split the batch", f"{steps:,} steps × {size} "
                            f"scenario(s)")
    block = int(min(steps, max(256, _SIGNAL_BLOCK_BYTES // (signal_sets * 2 * 4 * 8))))
    memory = 8 * (size * rows * columns + 2 * size * delay_steps
                  + signal_sets * (2 * block + 1) * 4)
    if memory > MEMORY_LIMIT_BYTES:
        raise invalid_value("record_points", f"a run that fits in {MEMORY_LIMIT_BYTES / 2 ** 30:g}"
                            " GiB (the traces hold scenarios × record points, a delay buffers "
                            "its steps); record fewer points, shorten the delay or split the "
                            "batch", f"{memory / 2 ** 30:.3g} GiB")
    return block


def check_fits_run(loop: AdaptiveLoop, t_final: float, prefix: str = "") -> None:
    """Refuse a sampling period or a transport delay longer than the run: the controller
    would never sample, or the input never arrive (and the delay's buffer would be the
    delay's steps, however long)."""
    for name, seconds in (("controller.sample_period_s", loop.sample_period_s),
                          ("actuator delay (s)", max(chain.delay_s for chain in loop.actuators)),
                          ("sensor delay (s)", loop.sensor.delay_s)):
        if seconds is not None and seconds > t_final:
            raise invalid_value(prefix + name, f"at most the run's length (t_final = "
                                f"{t_final:g} s)", seconds)


def check_step(loop: AdaptiveLoop, dt: float, method: str, name: str) -> None:
    """Refuse a step that cannot follow the loop's fastest modes.

    Forward Euler keeps a stable mode λ stable only if |1 + λdt| < 1, i.e. dt < 2|Re λ|/|λ|²;
    raclab asks for half of that (1/|λ| for a real mode). A mode that is not stable (the
    plant's, before adaptation) only needs dt <= 1/|λ|. RK4: dt <= 2.5/|λ|, inside its
    stability region (2.78/|λ| on the real axis).

    The check is the same for a sampled controller: dt is the step of the plant, unmodeled
    dynamics and reference model, which are integrated at dt whatever T_s (the discrete
    closed loop's own stability is the loop's property, reported by the run, not refused).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop whose ``linear_modes`` are checked.
    dt : float
        The step in seconds.
    method : {"euler", "rk4"}
        The integration method.
    name : str
        The field the message names.

    Raises
    ------
    InvalidValueError
        dt is too long for some mode; the message names the mode and the largest step.
    """
    _check_modes(loop.linear_modes, dt, method, name)


def _check_modes(modes: np.ndarray, dt: float, method: str, name: str) -> None:
    modes = modes[np.abs(modes) > 0]
    if modes.size == 0:
        return
    size = np.abs(modes)
    if method == "euler":
        limits = np.where(modes.real < 0, -modes.real / size ** 2, 1.0 / size)
    else:
        limits = 2.5 / size
    worst = int(np.argmin(limits))
    if dt > limits[worst]:
        raise invalid_value(name, f"a step of at most {limits[worst]:.3g} s for {method} (mode "
                            f"{modes[worst]:.4g} rad/s)", dt)
