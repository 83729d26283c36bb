"""The spec's actuator-poles benchmark (its sections 9, 11 and 16), batched.

A first-order plant ``x' = -a x + z2 + d(t)`` is driven through two actuator poles
(``tau1 z1' = -z1 + u``, ``tau2 z2' = -z2 + z1``) that the adaptive controller does not model:
it is designed as if ``z2 = u``. The controller ``u = sat(-k x + kr r)`` adapts ``k`` and ``kr``
by a gradient law with sigma-modification and projection onto a box, and tracks the
reference model ``xm' = -am xm + bm r``.

This module builds the benchmark as an :class:`~raclab.loops.AdaptiveLoop`
(:func:`adaptive_loop`) and runs it through the general engine, :func:`raclab.simulate.simulate`,
whose forward Euler keeps the order of updates of the spec's listing, so its figures are
reproduced to rounding; it adds the frozen loop at the largest feedback gain reached and
:class:`ActuatorPolesTable`, the result with one row per scenario. Every numeric argument of
:func:`run` broadcasts, so one call (one batch of the engine) runs a sweep.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, fields

import numpy as np

from .._format import cell, fixed6, jsonable
from .._plottable import Plottable
from .._validate import broadcast_columns, numeric_array, require
from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ..laws import BoxProjection, GradientLaw, SigmaModification
from ..loops import (Actuator, AdaptiveLoop, FirstOrderLag, Plant, ReferenceModel, StateFeedback,
                     TransportDelay)
from ..lti import TransferFunction, complementary_sensitivity
from ..margins import loop_margins
from ..signals import Sinusoids
from ..simulate import simulate
from ..status import RunStatus
from ..uncertainty import small_gain_index

__all__ = [
    "CASES",
    "CSV_COLUMNS",
    "DIVERGENCE_LIMIT",
    "SIMULATION_COLUMNS",
    "ActuatorPolesTable",
    "frozen_loop",
    "neglected_actuator_poles",
    "run",
    "run_cases",
    "adaptive_loop",
]

#: The spec's two cases as ``(name, gamma, sigma)``.
CASES = (("robustified", 8.0, 0.15), ("aggressive_plain", 60.0, 0.0))

#: The simulation's columns of :class:`ActuatorPolesTable`, in the listing's order.
SIMULATION_COLUMNS = (
    "rms_error", "max_error", "rms_control", "max_k", "max_kr", "final_k", "final_kr",
)

#: The header of the spec listing's CSV output, which :meth:`ActuatorPolesTable.to_csv` keeps.
CSV_COLUMNS = ("case",) + SIMULATION_COLUMNS + (
    "phase_margin_deg_at_max_k", "gain_margin_db_at_max_k", "small_gain_index_at_max_k",
)

#: A state above this in magnitude counts as divergence (the benchmark's x stays of order 1
#: when it works; the other states are bounded by u_max and the box).
DIVERGENCE_LIMIT = 1.0e6

# The listing freezes the loop at max(max_k, 1e-8) so that k = 0 still gives a loop.
_SMALLEST_FROZEN_GAIN = 1.0e-8

_INPUTS = ("a", "am", "bm", "tau1", "tau2", "dt", "t_final", "gamma", "sigma",
           "k_lower", "k_upper", "u_max", "disturbance_amplitude", "disturbance_frequency_rad_s")


# -- frozen loop --------------------------------------------------------------------------
def frozen_loop(k, a, tau1, tau2) -> TransferFunction:
    """Batched frozen regulation loop L(s; k) = k / ((s + a)(1 + tau1 s)(1 + tau2 s)).

    All arguments are 1-D arrays of one length (or broadcast to it); the result always has a
    batch axis, even for a single scenario.

    Parameters
    ----------
    k : array_like
        The frozen feedback gain k̄ per scenario.
    a : array_like
        The plant pole parameter (pole at −a).
    tau1, tau2 : array_like
        The actuator time constants in seconds.

    Returns
    -------
    TransferFunction
        A batch, one loop per scenario.
    """
    k, a, tau1, tau2 = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float))
                                             for v in (k, a, tau1, tau2)))
    # (s + a)(tau1 tau2 s^2 + (tau1 + tau2) s + 1), expanded
    product, total = tau1 * tau2, tau1 + tau2
    den = np.column_stack([product, total + a * product, 1.0 + a * total, a])
    return TransferFunction(k[:, None], den)


def neglected_actuator_poles(tau1, tau2) -> TransferFunction:
    """Batched multiplicative error of the omitted poles, 1/((1+tau1 s)(1+tau2 s)) - 1.

    Returned in the form (-(tau1 tau2) s^2 - (tau1 + tau2) s) / ((1 + tau1 s)(1 + tau2 s)),
    one member per entry of the (broadcast) 1-D arrays ``tau1`` and ``tau2``.

    Parameters
    ----------
    tau1, tau2 : array_like
        The omitted poles' time constants in seconds.

    Returns
    -------
    TransferFunction
        A batch of Δm, one per entry.
    """
    tau1, tau2 = np.broadcast_arrays(np.atleast_1d(np.asarray(tau1, dtype=float)),
                                     np.atleast_1d(np.asarray(tau2, dtype=float)))
    product, total = tau1 * tau2, tau1 + tau2
    num = np.column_stack([-product, -total, np.zeros_like(total)])
    den = np.column_stack([product, total, np.ones_like(total)])
    return TransferFunction(num, den)


# -- result ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ActuatorPolesTable(Plottable, ValueEquality):
    """Benchmark results, one row per scenario, as read-only numpy columns.

    Attributes
    ----------
    case : ndarray of str
        Scenario names.
    rms_error, max_error, rms_control, max_k, max_kr, final_k, final_kr : ndarray
        Simulation metrics. RMS values are taken over the simulated interval: ``t_final``,
        or up to ``diverged_at_s`` for a diverged scenario. ``max_k`` and ``max_kr`` are
        the largest values reached, from 0 (the listing's ``max(max_k, k)``).
    phase_margin_deg_at_max_k, gain_margin_db_at_max_k, small_gain_index_at_max_k : ndarray
        Exact frozen-loop figures at k = max(max_k, 1e-8), from
        :func:`raclab.margins.loop_margins` and :func:`raclab.uncertainty.small_gain_index`:
        phase margin in degrees (+inf when |L| never reaches 1, where the spec's listing
        prints N/A), gain margin in dB (+inf when the phase never crosses -180 deg) and
        sup_w |Delta_m T0| for the nominal loop k/(s + a).
    status : ndarray of str
        ``"ok"``, or ``"diverged"`` when the run stopped early; the metrics of a diverged row
        cover the interval up to ``diverged_at_s``.
    diverged_at_s : ndarray
        Divergence time in seconds; NaN exactly when ``status`` is ``"ok"``.
    a, am, bm, tau1, tau2, dt, t_final, gamma, sigma, k_lower, k_upper, u_max : ndarray
        The inputs of each scenario after broadcasting.
    disturbance_amplitude, disturbance_frequency_rad_s : ndarray
        The input disturbance d(t) = amplitude·sin(frequency·t) of each scenario.

    Raises
    ------
    InvalidValueError
        Columns that are not 1-D or of different lengths, or a status other than
        "ok"/"diverged" or not matching ``diverged_at_s``.
    """

    case: np.ndarray
    rms_error: np.ndarray
    max_error: np.ndarray
    rms_control: np.ndarray
    max_k: np.ndarray
    max_kr: np.ndarray
    final_k: np.ndarray
    final_kr: np.ndarray
    phase_margin_deg_at_max_k: np.ndarray
    gain_margin_db_at_max_k: np.ndarray
    small_gain_index_at_max_k: np.ndarray
    status: np.ndarray
    diverged_at_s: np.ndarray
    a: np.ndarray
    am: np.ndarray
    bm: np.ndarray
    tau1: np.ndarray
    tau2: np.ndarray
    dt: np.ndarray
    t_final: np.ndarray
    gamma: np.ndarray
    sigma: np.ndarray
    k_lower: np.ndarray
    k_upper: np.ndarray
    u_max: np.ndarray
    disturbance_amplitude: np.ndarray
    disturbance_frequency_rad_s: np.ndarray

    def __post_init__(self):
        size = None
        for field in fields(self):
            text = field.name in ("case", "status")
            column = np.array(getattr(self, field.name), dtype=str if text else float)
            if column.ndim != 1:
                raise invalid_value(field.name, "a 1-D column", f"shape {column.shape}")
            if size is None:
                size = column.size
            elif column.size != size:
                raise invalid_value(field.name, f"a column of {size} rows",
                                    f"{column.size} rows")
            column.setflags(write=False)
            object.__setattr__(self, field.name, column)
        unknown = set(self.status.tolist()) - set(RunStatus)
        if unknown:
            raise invalid_value("status", "'ok' or 'diverged'", sorted(unknown))
        if np.any(np.isnan(self.diverged_at_s) != (self.status == RunStatus.OK)):
            raise invalid_value("diverged_at_s", "NaN exactly on the rows whose status is 'ok'",
                                self.diverged_at_s)

    def __len__(self) -> int:
        return self.case.size

    @property
    def columns(self) -> tuple[str, ...]:
        """Every column name, in order."""
        return tuple(field.name for field in fields(self))

    def row(self, index: int) -> dict:
        """Scenario ``index`` as a dict of Python scalars."""
        if not -len(self) <= index < len(self):
            raise IndexError(f"row {index} out of range for a table of {len(self)} rows")
        return {name: getattr(self, name)[index].item() for name in self.columns}

    def to_dict(self) -> dict:
        """Column name -> list of Python scalars."""
        return {name: getattr(self, name).tolist() for name in self.columns}

    def to_dataframe(self):
        """The table as a pandas DataFrame, one row per scenario."""
        import pandas  # a dependency, imported here because only tables need it

        return pandas.DataFrame({name: getattr(self, name) for name in self.columns})

    def to_csv(self, extra: dict | None = None) -> str:
        """The spec listing's CSV, :data:`CSV_COLUMNS` with 6 decimals, then ``status`` and
        any ``extra`` columns (name -> one value per row).

        NaN is written ``N/A`` and infinity ``infinity`` as the listing does
        (``raclab._format``). The inputs are not part of this format; use :meth:`to_json` or
        :meth:`to_dataframe` for them.
        """
        extra = extra or {}
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(CSV_COLUMNS + ("status",) + tuple(extra))
        for i in range(len(self)):
            writer.writerow([self.case[i]] + [fixed6(getattr(self, name)[i])
                                              for name in CSV_COLUMNS[1:]]
                            + [self.status[i]] + [cell(values[i]) for values in extra.values()])
        return buffer.getvalue()

    def to_json(self, indent: int | None = None) -> str:
        """:meth:`to_dict` as strict JSON: NaN becomes null, ±inf ``"infinity"``/``"-infinity"``."""
        return json.dumps(jsonable(self.to_dict()), indent=indent, allow_nan=False)

    def _repr_html_(self) -> str:
        """Notebook display: the listing's columns and the status, one row per scenario."""
        from .._html import MAX_ROWS, table

        names = CSV_COLUMNS + ("status", "diverged_at_s")
        rows = [{name: getattr(self, name)[i].item() for name in names}
                for i in range(min(len(self), MAX_ROWS))]
        return table(rows, caption=f"actuator-poles benchmark: {len(self)} scenario(s)",
                     max_rows=MAX_ROWS, total_rows=len(self))


# -- entry points --------------------------------------------------------------------------
def run(*, a=1.0, am=2.0, bm=2.0, tau1=0.05, tau2=0.02, dt=5.0e-4, t_final=20.0, gamma=8.0,
        sigma=0.15, k_bounds=(0.0, 10.0), u_max=30.0, disturbance_amplitude=0.05,
        disturbance_frequency_rad_s=8.0, names=None) -> ActuatorPolesTable:
    """Simulate the actuator-poles benchmark and freeze each loop at its largest gain.

    Every numeric argument is a scalar or an array; together they broadcast (numpy rules)
    to the batch of scenarios, which is flattened in C order to one row per scenario.
    The defaults are the spec's robustified case.

    Parameters
    ----------
    a : float or array_like
        Plant pole: x' = -a x + z2 + d.
    am, bm : float or array_like
        Reference model xm' = -am xm + bm r.
    tau1, tau2 : float or array_like
        Time constants (s) of the unmodelled actuator poles, > 0.
    dt, t_final : float or array_like
        Euler step and horizon in seconds; 0 < dt <= t_final; t_final/dt steps run
        (:func:`raclab.simulate.step_count`).
    gamma, sigma : float or array_like
        Adaptation gain and sigma-modification rate, both >= 0.
    k_bounds : (float, float) or array_like of shape (..., 2)
        Projection box [lower, upper] shared by k and kr, lower < upper.
    u_max : float or array_like
        Control saturation |u| <= u_max, > 0.
    disturbance_amplitude, disturbance_frequency_rad_s : float or array_like
        The input disturbance d(t) = amplitude·sin(frequency·t); frequency >= 0.
    names : sequence of str, optional
        One name per scenario; ``"scenario_0"``, ``"scenario_1"``, ... by default.

    Returns
    -------
    ActuatorPolesTable
        A scenario that diverges is a row with ``status == "diverged"``, not an exception.

    Raises
    ------
    InvalidValueError, InvalidTypeError
        A non-numeric, non-finite or out-of-range argument, shapes that do not broadcast,
        or names of the wrong count. The message names the argument.
    """
    given = {name: numeric_array(name, value) for name, value in
             (("a", a), ("am", am), ("bm", bm), ("tau1", tau1), ("tau2", tau2), ("dt", dt),
              ("t_final", t_final), ("gamma", gamma), ("sigma", sigma), ("u_max", u_max),
              ("disturbance_amplitude", disturbance_amplitude),
              ("disturbance_frequency_rad_s", disturbance_frequency_rad_s))}
    bounds = numeric_array("k_bounds", k_bounds)
    if bounds.ndim == 0 or bounds.shape[-1] != 2:
        raise invalid_value("k_bounds", "a (lower, upper) pair, or an array of pairs with a "
                            "last axis of length 2", k_bounds)
    given["k_lower"], given["k_upper"] = bounds[..., 0], bounds[..., 1]

    require("dt", given["dt"] > 0.0, "a step > 0 s", given["dt"])
    require("t_final", given["t_final"] > 0.0, "a horizon > 0 s", given["t_final"])
    require("am", given["am"] > 0.0, "a stable reference model (a_m > 0)", given["am"])
    for name in ("tau1", "tau2", "u_max"):
        require(name, given[name] > 0.0, "values > 0", given[name])
    for name in ("gamma", "sigma", "disturbance_frequency_rad_s"):
        require(name, given[name] >= 0.0, "values >= 0", given[name])
    require("k_bounds", given["k_lower"] < given["k_upper"], "lower < upper", bounds)

    columns, _ = broadcast_columns(given, _INPUTS)
    size = columns["a"].size
    # Checked after broadcasting because dt and t_final may pair up element by element.
    require("dt", columns["dt"] <= columns["t_final"], "a step no longer than t_final",
             columns["dt"])
    # forward Euler follows a real mode λ only while dt <= 1/|λ| (what simulate.check_step
    # asks of a scenario): the plant, the reference model and both actuator poles
    fastest = np.max(np.abs(np.column_stack([columns["a"], columns["am"], 1.0 / columns["tau1"],
                                             1.0 / columns["tau2"]])), axis=1)
    if np.any(columns["dt"] * fastest > 1.0):
        i = int(np.argmax(columns["dt"] * fastest))
        raise invalid_value("dt", f"a step of at most {1.0 / fastest[i]:.3g} s for forward "
                            f"Euler (the fastest mode is {fastest[i]:.4g} rad/s)",
                            float(columns["dt"][i]))
    case = _names(names, size)

    simulation, diverged_at_s = _simulate(columns)

    frozen_gain = np.maximum(simulation["max_k"], _SMALLEST_FROZEN_GAIN)
    margins = loop_margins(frozen_loop(frozen_gain, columns["a"], columns["tau1"],
                                       columns["tau2"]))
    nominal_loop = TransferFunction(frozen_gain[:, None],
                                    np.column_stack([np.ones(size), columns["a"]]))
    small_gain = small_gain_index(complementary_sensitivity(nominal_loop),
                                  neglected_actuator_poles(columns["tau1"], columns["tau2"]))

    return ActuatorPolesTable(
        case=case,
        **simulation,
        phase_margin_deg_at_max_k=margins.phase_margin_deg,
        gain_margin_db_at_max_k=margins.gain_margin_db,
        small_gain_index_at_max_k=small_gain.value,
        status=np.where(np.isnan(diverged_at_s), RunStatus.OK, RunStatus.DIVERGED),
        diverged_at_s=diverged_at_s,
        **columns,
    )


def run_cases(*, a=1.0, am=2.0, bm=2.0, tau1=0.05, tau2=0.02, dt=5.0e-4, t_final=20.0,
              k_bounds=(0.0, 10.0), u_max=30.0) -> ActuatorPolesTable:
    """Run the spec's two cases (:data:`CASES`) in one batch, sharing the other settings.

    The shared settings are scalars (``k_bounds`` one pair) with the meaning they have in
    :func:`run`; the defaults are the spec's. Rows come in the order of :data:`CASES`.

    Parameters
    ----------
    a, am, bm, tau1, tau2, dt, t_final, u_max : float
        As in :func:`run`, one value for both cases.
    k_bounds : (float, float)
        The projection box of both cases.

    Returns
    -------
    ActuatorPolesTable
        Two rows, ``robustified`` and ``aggressive_plain``.

    Raises
    ------
    InvalidValueError
        An array where a scalar is expected, or what :func:`run` refuses.
    """
    shared = {"a": a, "am": am, "bm": bm, "tau1": tau1, "tau2": tau2, "dt": dt,
              "t_final": t_final, "u_max": u_max}
    for name, value in shared.items():
        if np.ndim(value) != 0:
            raise invalid_value(name, "a scalar shared by both cases", value)
    if np.shape(k_bounds) != (2,):
        raise invalid_value("k_bounds", "one (lower, upper) pair shared by both cases", k_bounds)
    return run(**shared, k_bounds=k_bounds,
               gamma=np.array([gamma for _, gamma, _ in CASES]),
               sigma=np.array([sigma for _, _, sigma in CASES]),
               names=[name for name, _, _ in CASES])


# -- validation helpers ----------------------------------------------------------------------
def _names(names, size: int) -> np.ndarray:
    if names is None:
        return np.array([f"scenario_{i}" for i in range(size)])
    if isinstance(names, str):
        names = [names]
    try:
        names = list(names)
    except TypeError:
        raise invalid_type("names", f"a sequence of {size} strings", names) from None
    if len(names) != size:
        raise invalid_value("names", f"one name per scenario ({size})", names)
    if not all(isinstance(name, str) and name for name in names):
        raise invalid_value("names", "non-empty strings", names)
    return np.array(names)


# -- the benchmark as a general loop -------------------------------------------------------
def adaptive_loop(*, gamma: float = 8.0, sigma: float = 0.15, a: float = 1.0, am: float = 2.0,
                  bm: float = 2.0, tau1: float = 0.05, tau2: float = 0.02,
                  k_bounds=(0.0, 10.0), u_max: float = 30.0, disturbance_amplitude: float = 0.05,
                  disturbance_frequency_rad_s: float = 8.0, delay_s: float = 0.0,
                  sample_period_s: float | None = None):
    """The benchmark as a general ``AdaptiveLoop``: what :func:`run` simulates (forward
    Euler, the listing's order of updates), and a trace for the frozen trajectory.

    ``delay_s`` adds a transport delay after the actuator poles and ``sample_period_s`` makes
    the controller sampled-data (zero-order hold), which :func:`run` does not model.

    Parameters
    ----------
    gamma, sigma : float
        The adaptation gain γ and the leakage rate σ of −σθ̂.
    a, am, bm : float
        The plant x' = −a x and the reference model x_m' = −a_m x_m + b_m r.
    tau1, tau2 : float
        Time constants in seconds of the two first-order actuator lags.
    k_bounds : (float, float)
        The box both gains are projected onto.
    u_max : float
        The actuator's saturation level.
    disturbance_amplitude, disturbance_frequency_rad_s : float
        The input disturbance amplitude·sin(frequency·t), frequency in rad/s.
    delay_s : float
        Transport delay in seconds after the actuator lags (0: none).
    sample_period_s : float, optional
        The controller's sampling period in seconds (None: continuous).

    Returns
    -------
    AdaptiveLoop

    Raises
    ------
    InvalidValueError, InvalidTypeError
        A value the loop's parts refuse; the message names the part's field.
    """
    return _loop(lambda build, *args: build(*args), gamma, sigma, a, am, bm, tau1, tau2,
                 k_bounds[0], k_bounds[1], u_max, disturbance_amplitude,
                 disturbance_frequency_rad_s, delay_s, sample_period_s)


def _loop(part, gamma, sigma, a, am, bm, tau1, tau2, k_lower, k_upper, u_max,
          disturbance_amplitude, disturbance_frequency_rad_s, delay_s=0.0, sample_period_s=None):
    """The benchmark loop, each part made by ``part(build, *numbers)``: :func:`run` shares
    one part among the scenarios whose numbers are equal (a sweep varies a few)."""
    return AdaptiveLoop(
        plant=part(_plant, a), reference_model=part(_reference_model, am, bm),
        controller=part(_controller), law=part(_law, gamma, sigma, k_lower, k_upper),
        actuator=part(_actuator, tau1, tau2, delay_s, u_max), reference=part(_reference),
        input_disturbance=part(_disturbance, disturbance_amplitude, disturbance_frequency_rad_s),
        sample_period_s=sample_period_s)


def _plant(a):
    return Plant([[-a]], [1.0])


def _reference_model(am, bm):
    return ReferenceModel([[-am]], [bm])


def _controller():
    return StateFeedback()


def _law(gamma, sigma, k_lower, k_upper):
    return GradientLaw(gamma, "output", modifications=(SigmaModification(sigma),
                                                       BoxProjection(k_lower, k_upper)))


def _actuator(tau1, tau2, delay_s, u_max):
    dynamics = (FirstOrderLag(tau1), FirstOrderLag(tau2))
    if delay_s > 0.0:
        dynamics += (TransportDelay(delay_s),)
    return Actuator(dynamics, u_max=u_max)


def _reference():
    return Sinusoids((0.30, 0.15), (0.50, 1.70), offset=1.0)


def _disturbance(amplitude, frequency_rad_s):
    return Sinusoids((amplitude,), (frequency_rad_s,))


def _simulate(columns: dict) -> tuple[dict, np.ndarray]:
    """The simulation columns and the divergence times of the scenarios of ``columns``
    (one value of each input per scenario), through the general engine: one batch per
    distinct (dt, t_final)."""
    size = columns["a"].size
    parts: dict = {}

    def part(build, *numbers):
        key = (build, *numbers)
        if key not in parts:
            parts[key] = build(*numbers)
        return parts[key]

    names = ("gamma", "sigma", "a", "am", "bm", "tau1", "tau2", "k_lower", "k_upper", "u_max",
             "disturbance_amplitude", "disturbance_frequency_rad_s")
    values = np.column_stack([columns[name] for name in names]).tolist()
    loops = [_loop(part, *row) for row in values]
    simulation = {name: np.empty(size) for name in SIMULATION_COLUMNS}
    diverged_at_s = np.empty(size)
    settings = np.column_stack([columns["dt"], columns["t_final"]])
    pairs, group = np.unique(settings, axis=0, return_inverse=True)
    for g, (dt, t_final) in enumerate(pairs.tolist()):
        members = np.flatnonzero(group.ravel() == g)
        result = simulate([loops[i] for i in members], t_final=t_final, dt=dt,
                          record_points=1, divergence_bound=DIVERGENCE_LIMIT)
        for name in ("rms_error", "max_error", "rms_control"):
            simulation[name][members] = result.metrics[name]
        # θ̂ = (k, k_r); θ̂(0) = 0, so the largest θ̂ is the listing's max(max_k, k) from 0
        simulation["max_k"][members], simulation["max_kr"][members] = result.theta_max.T
        simulation["final_k"][members], simulation["final_kr"][members] = result.theta_final.T
        diverged_at_s[members] = result.diverged_at_s
    return simulation, diverged_at_s
