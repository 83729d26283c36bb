"""Frozen-time analysis along a simulated multi-input run: the MIMO figures of the frozen
loop u = −K̄(θ̂(t))x at every recorded instant, broken at the plant input (or, with
``at="output"``, at its output: the n measured states, each a channel).

At each instant the frozen plant (actuator chains, then A_eff, BΛ, then the sensor chain of
each measured state, when there are sensors) and
the static gain K̄ = K̂_xᵀ + Θ̂ᵀ∂φ/∂x(0) go through :mod:`raclab.mimo` in one batch for the
whole run (:func:`raclab.mimo.loops_at_a_time`, :func:`~raclab.mimo.multiloop_disk_margins`,
:func:`~raclab.mimo.sensitivity_peaks_of`, :func:`~raclab.mimo.closed_loop_stable`). A loop
with actuator delays is not rational: its instants go through
:func:`raclab.mimo.delayed_mimo_margins_of` (the delays at the plant input; ρ's weights
W_j = G_a,j·e^{-sτ_j} − 1), whose method that module states.

Every figure compared with a requirement is a reserve (how far from instability, >= 0): the
multiloop disk margin α (its guaranteed value, the μ upper bound's), and per input channel
the loop-at-a-time phase and gain reserves and the delay margin, each 0 at an instant whose
frozen loop is not stable. ``peak_sensitivity`` (sup σ_max of S at the input) and the
small-gain indices are peaks: larger is worse, inf where the nominal frozen loop (no
actuators, no sensors) is not stable. The actuators are multiplicative uncertainty at the
input, W_i = diag(G_a,j − 1), the sensors at the output, W_o = diag(G_s,k − 1), whichever
side the other figures are broken at:

* ``small_gain_index`` ρ, the certificate of all of them (what ``rho_max`` reads): ρ < 1
  certifies the frozen loop for every such uncertainty of that size (the small-gain
  theorem, spec section 6). Without sensor dynamics it is the actuators' index
  sup σ_max(T_i0·W_i); without actuator dynamics the sensors'; with both, the joint index
  of :mod:`raclab.mimo.joint` (inputs and outputs perturbed at once, a D-scaled norm).
* ``actuator_small_gain_index`` ρ_i = sup σ_max(T_i0·W_i) and ``sensor_small_gain_index``
  ρ_o = sup σ_max(T_o0·W_o): each side alone, the other nominal (0 without its dynamics);
  ρ >= both.

With actuator delays ρ_i is :func:`raclab.mimo.delayed_small_gain_indices`'s and the
joint index :func:`raclab.mimo.delayed_joint_small_gain_indices`'s, both searched on the
delayed module's grid and bounded beyond its band.

At the output the loop is L_o = P K (n×n of rank m under state feedback; p×p on an
observer, broken at the measured outputs): its disk margin and loop-at-a-time reserves are
what each measurement, or all of them at once, tolerates in gain and phase before the
frozen loop is lost. The input is the usual place for a state-feedback
design, since the actuators' uncertainty enters there; the output side shows whether the
feedback leans on one measurement.

The instants are the run's recorded samples, its end and its largest excursion; with
``refine`` (the default, as for a single-input loop) the run is simulated again, bit for
bit, keeping θ̂ at every step around the worst recorded samples of each figure a
requirement reads and around the first frozen-unstable one, and those worst instants are
located at the simulation's own step (:func:`raclab.frozen.trajectories_of`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._plottable import Plottable
from ._values import ValueEquality
from .errors import invalid_value
from .frozen import Refinement, checked_loops, checked_scenario, trajectories_of
from .loops import MultiInputLoop
from .mimo import (closed_loop_stable, delayed_joint_small_gain_indices, delayed_mimo_margins_of,
                   delayed_small_gain_indices, joint_small_gain_indices, loops_at_a_time,
                   multiloop_disk_margins, peaks_at, small_gain_indices)
from .mimo.singular_value_margins import from_peaks
from .requirements import without_reserve, worst_index
from .simulate import SimResult

__all__ = ["MimoFrozenSummary", "MimoFrozenTrajectory", "frozen_mimo_trajectory",
           "frozen_mimo_trajectories", "mimo_figures", "mimo_figures_of"]


@dataclass(frozen=True, eq=False)
class MimoFrozenSummary(ValueEquality):
    """The worst of each frozen reserve of a multi-input run, when, and on which channel.

    Attributes
    ----------
    worst_disk_margin, worst_disk_margin_at_s : float
        The smallest guaranteed multiloop disk margin α at the plant input, and its time.
    worst_singular_value_phase_margin_deg, worst_singular_value_phase_margin_at_s : float
        The smallest singular-value phase margin at the input, and when.
    worst_singular_value_gain_reserve_db, worst_singular_value_gain_reserve_at_s : float
        The smallest singular-value gain reserve in dB, and when.
    worst_phase_reserve_deg, worst_phase_reserve_at_s : float
        The smallest loop-at-a-time phase reserve over the channels, in degrees, and when.
    worst_phase_reserve_channel : int
        The channel it is on (an input, or a measured state when ``at`` is "output").
    worst_gain_reserve_db, worst_gain_reserve_at_s, worst_gain_reserve_channel
        The same for the two-sided gain reserve in dB.
    worst_delay_margin_s, worst_delay_margin_at_s, worst_delay_margin_channel
        The same for the delay margin in seconds.
    worst_peak_sensitivity, worst_peak_sensitivity_at_s : float
        The largest sup σ_max(S) at the input, and when.
    worst_small_gain_index, worst_small_gain_index_at_s : float
        The largest ρ, the small-gain certificate of all the unmodeled dynamics, and when.
    worst_sensor_small_gain_index, worst_sensor_small_gain_index_at_s : float
        The largest ρ_o of the sensors at the output, and when.
    worst_actuator_small_gain_index, worst_actuator_small_gain_index_at_s : float
        The largest ρ_i of the actuators at the input, and when.
    first_frozen_unstable_at_s : float
        The first instant whose frozen loop is not stable (NaN: none).
    t_final : float
        The run's horizon in seconds.
    at : str
        Where the loop is broken: "input" or "output".
    refined : bool
        The worst instants were located at the simulation's step.
    """

    worst_disk_margin: float
    worst_disk_margin_at_s: float
    worst_singular_value_phase_margin_deg: float
    worst_singular_value_phase_margin_at_s: float
    worst_singular_value_gain_reserve_db: float
    worst_singular_value_gain_reserve_at_s: float
    worst_phase_reserve_deg: float
    worst_phase_reserve_at_s: float
    worst_phase_reserve_channel: int
    worst_gain_reserve_db: float
    worst_gain_reserve_at_s: float
    worst_gain_reserve_channel: int
    worst_delay_margin_s: float
    worst_delay_margin_at_s: float
    worst_delay_margin_channel: int
    worst_peak_sensitivity: float
    worst_peak_sensitivity_at_s: float
    worst_small_gain_index: float
    worst_small_gain_index_at_s: float
    first_frozen_unstable_at_s: float
    t_final: float
    at: str = "input"
    refined: bool = False
    worst_sensor_small_gain_index: float = 0.0
    worst_sensor_small_gain_index_at_s: float = 0.0
    worst_actuator_small_gain_index: float = 0.0
    worst_actuator_small_gain_index_at_s: float = 0.0

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class MimoFrozenTrajectory(Plottable, ValueEquality):
    """MIMO frozen figures at the instants ``t`` of one multi-input run (arrays over t).

    Attributes
    ----------
    t : numpy.ndarray
        The instants in seconds, sorted, shape (T,).
    theta_hat : numpy.ndarray
        θ̂ at each instant, shape (T, q).
    closed_loop_stable : numpy.ndarray of bool
        The frozen MIMO loop is stable.
    disk_margin, disk_margin_upper_bound : numpy.ndarray
        The multiloop disk margin α at the plant input (skew 0): guaranteed (from the μ
        upper bound; 0 where unstable), and the size of a destabilising perturbation found
        (from the μ lower bound), shape (T,).
    disk_margin_frequency_rad_s : numpy.ndarray
        Where μ peaks.
    disk_gain_margin_db, disk_phase_margin_deg : numpy.ndarray
        The simultaneous gain and phase variations α guarantees on every channel at once.
    singular_value_phase_margin_deg, singular_value_gain_reserve_db : numpy.ndarray
        The singular-value margins at the input (:func:`raclab.mimo.singular_value_margins`,
        full perturbations): the phase margin and the two-sided gain reserve in dB.
    phase_reserve_deg, gain_reserve_db, delay_margin_s : numpy.ndarray
        Loop-at-a-time reserves, each channel broken alone with the others closed, shape
        (T, m) at the plant input, (T, n) at its output; 0 where the frozen loop is not
        stable.
    peak_sensitivity, peak_complementary_sensitivity : numpy.ndarray
        sup σ_max of S and T, Ms and Mt of the MIMO loop (inf where the frozen loop is not
        stable).
    small_gain_index : numpy.ndarray
        ρ, the small-gain certificate of the actuators and the sensors together (module
        docstring; inf where the nominal frozen loop is not stable).
    sensor_small_gain_index : numpy.ndarray
        ρ_o = sup σ_max(T_o0·W_o) at the output, of the sensors (0 without sensor dynamics,
        inf where the nominal frozen loop is not stable).
    actuator_small_gain_index : numpy.ndarray
        ρ_i = sup σ_max(T_i0·W_i) at the input, of the actuators (0 without their dynamics).
    t_final : float
        The run's horizon in seconds.
    at : str
        Where the loop is broken for every figure but ρ: "input" (the plant input, the
        default) or "output" (the measured states).
    refined : bool
        The worst instants were located at the simulation's step.
    """

    t: np.ndarray
    theta_hat: np.ndarray
    closed_loop_stable: np.ndarray
    disk_margin: np.ndarray
    disk_margin_upper_bound: np.ndarray
    disk_margin_frequency_rad_s: np.ndarray
    disk_gain_margin_db: np.ndarray
    disk_phase_margin_deg: np.ndarray
    singular_value_phase_margin_deg: np.ndarray
    singular_value_gain_reserve_db: np.ndarray
    phase_reserve_deg: np.ndarray
    gain_reserve_db: np.ndarray
    delay_margin_s: np.ndarray
    peak_sensitivity: np.ndarray
    peak_complementary_sensitivity: np.ndarray
    small_gain_index: np.ndarray
    sensor_small_gain_index: np.ndarray
    actuator_small_gain_index: np.ndarray
    t_final: float = math.nan
    at: str = "input"
    refined: bool = False

    def reserve(self, figure: str) -> np.ndarray:
        """``figure`` with the reserve convention: none where the frozen loop is not stable
        (0, or inf for the sensitivity peak); shape (T,) or (T, m)."""
        values = np.asarray(getattr(self, figure), dtype=float)
        if figure.endswith("small_gain_index"):  # inf already where the nominal loop is not stable
            return values
        stable = self.closed_loop_stable.reshape((-1,) + (1,) * (values.ndim - 1))
        return np.where(stable, values, without_reserve(figure))

    def worst_channel(self, figure: str) -> np.ndarray:
        """:meth:`reserve`, of the worst channel for a per-channel figure; shape (T,)."""
        values = self.reserve(figure)
        if values.ndim == 1:
            return values
        return values.min(axis=1) if values.size else np.zeros(values.shape[0])

    def summary(self) -> MimoFrozenSummary:
        def worst(figure):
            values = self.reserve(figure)
            at = np.unravel_index(worst_index(values, figure), values.shape)
            found = (float(values[at]), float(self.t[at[0]]))
            return found + ((int(at[1]),) if values.ndim == 2 else ())

        unstable = np.flatnonzero(~self.closed_loop_stable)
        return MimoFrozenSummary(
            *worst("disk_margin"), *worst("singular_value_phase_margin_deg"),
            *worst("singular_value_gain_reserve_db"), *worst("phase_reserve_deg"), *worst("gain_reserve_db"),
            *worst("delay_margin_s"), *worst("peak_sensitivity"), *worst("small_gain_index"),
            float(self.t[unstable[0]]) if unstable.size else math.nan, self.t_final, self.at,
            self.refined, *worst("sensor_small_gain_index"), *worst("actuator_small_gain_index"))

    def to_dict(self) -> dict:
        out = {name: np.asarray(value).tolist() for name, value in self.__dict__.items()
               if isinstance(value, np.ndarray)}
        out["at"], out["refined"] = self.at, self.refined
        out["summary"] = self.summary().to_dict()
        return out


def frozen_mimo_trajectory(loop: MultiInputLoop, result: SimResult, *, every: int = 1,
                           index: int = 0, at: str = "input",
                           refine: int | bool = True) -> MimoFrozenTrajectory:
    """Freeze θ̂ along scenario ``index`` of a multi-input run and analyse every frozen loop.

    Parameters
    ----------
    loop : MultiInputLoop
        The loop that was simulated (scenario ``index`` of ``result``).
    result : SimResult
    every : int, optional
        Use every ``every``-th sample of the decimated trace (the end of the run and the
        largest excursion are always used).
    index : int, optional
        Which scenario of a batch.
    at : {"input", "output"}, optional
        Where the loop is broken (see the module docstring).
    refine : int or bool, optional
        How many recorded local worsts of each figure to locate at the simulation's step
        (True: ``raclab.frozen.REFINED_CANDIDATES``; 0 or False: the recorded instants only).

    Returns
    -------
    MimoFrozenTrajectory
        Sorted by t.

    Raises
    ------
    InvalidTypeError
        ``loop`` is not a MultiInputLoop or ``result`` not a SimResult.
    InvalidValueError
        ``index`` is not a scenario of ``result``, ``every`` is not an integer >= 1,
        ``loop`` is not the loop simulated, or ``at`` or ``refine`` is unknown.
    """
    checked_scenario(loop, result, index, MultiInputLoop)
    return _trajectories([loop], result, [index], every, at, refine)[0]


def frozen_mimo_trajectories(loops, result: SimResult, *, every: int = 1, at: str = "input",
                             refine: int | bool = True) -> list[MimoFrozenTrajectory]:
    """:func:`frozen_mimo_trajectory` of every scenario of ``result`` (``loops`` in the order
    simulated), the frozen loops of all of them in one batch of each analysis.

    Parameters
    ----------
    loops : sequence of MultiInputLoop
        The loops simulated, one per scenario of ``result``.
    result : SimResult
        Their simulation.
    every : int, optional
        Use every ``every``-th sample of the decimated trace.
    at : {"input", "output"}, optional
        Where the loop is broken.
    refine : int or bool, optional
        As for :func:`frozen_mimo_trajectory`; the refining simulation runs once for the
        whole batch.

    Returns
    -------
    list of MimoFrozenTrajectory
        One per scenario.

    Raises
    ------
    InvalidTypeError
        ``result`` is not a SimResult.
    InvalidValueError
        ``loops`` is not one MultiInputLoop per scenario of ``result``.
    """
    loops = checked_loops(loops, result, MultiInputLoop)
    return _trajectories(loops, result, list(range(len(result))), every, at, refine)


# the figures whose worst the refinement locates: those requirements read, with α
_REFINED = ("disk_margin", "phase_reserve_deg", "gain_reserve_db", "delay_margin_s",
            "peak_sensitivity", "small_gain_index")


def _trajectories(loops, result, indices, every, at, refine) -> list[MimoFrozenTrajectory]:
    def analysed(loops, parts, t_final):
        return mimo_figures_of([(loop, t, theta) for loop, (t, theta) in zip(loops, parts)],
                               t_final, at=at)

    # ρ_o too where there are sensors (elsewhere it is 0 at every instant: nothing to locate)
    refined = _REFINED + (("sensor_small_gain_index",) if any(
        loop.has_sensor_dynamics for loop in loops) else ())
    refinement = Refinement(refined,
                            lambda trajectory, figure: trajectory.worst_channel(figure), analysed)
    return trajectories_of(loops, result, indices, every, refine, refinement)


def mimo_figures(loop: MultiInputLoop, t, theta, t_final: float = math.nan, *,
                 at: str = "input") -> MimoFrozenTrajectory:
    """The MIMO frozen figures of ``loop`` at the estimates ``theta`` (one row per instant
    ``t``), all the frozen loops in one batch of each analysis.

    Parameters
    ----------
    loop : MultiInputLoop
        The loop.
    t : array_like
        The instants in seconds.
    theta : array_like
        θ̂ at each instant, one row each.
    t_final : float, optional
        The run's horizon in seconds.
    at : {"input", "output"}, optional
        Where the loop is broken.

    Returns
    -------
    MimoFrozenTrajectory
    """
    return mimo_figures_of([(loop, t, theta)], t_final, at=at)[0]


# which batched analysis each figure comes from
_ANALYSIS = {"disk_margin": "disk", "disk_margin_upper_bound": "disk",
             "disk_margin_frequency_rad_s": "disk", "disk_gain_margin_db": "disk",
             "disk_phase_margin_deg": "disk", "singular_value_phase_margin_deg": "peaks",
             "singular_value_gain_reserve_db": "peaks", "phase_reserve_deg": "channels",
             "gain_reserve_db": "channels", "delay_margin_s": "channels",
             "peak_sensitivity": "peaks", "peak_complementary_sensitivity": "peaks",
             "small_gain_index": "rho", "sensor_small_gain_index": "rho",
             "actuator_small_gain_index": "rho"}


def mimo_figures_of(parts, t_final: float = math.nan, *, figures=None,
                    at: str = "input") -> list[MimoFrozenTrajectory]:
    """:func:`mimo_figures` of every ``(loop, t, theta)`` of ``parts``, in one batch of each
    analysis (each loop's figures are its own, whatever the batch).

    Parameters
    ----------
    parts : iterable of (MultiInputLoop, array_like, array_like)
        A loop, its instants and its θ̂ at them (one row per instant).
    t_final : float, optional
        The runs' horizon in seconds.
    figures : iterable of str, optional
        Only these figures (fields of :class:`MimoFrozenTrajectory`; the others are NaN),
        by only the analyses they need: what a search evaluating one figure at a time asks.
        Stability is always computed. All of them by default.
    at : {"input", "output"}, optional
        Where the loop is broken (ρ is at the input either way).

    Returns
    -------
    list of MimoFrozenTrajectory
        One per part, in order.
    """
    if at not in ("input", "output"):  # checked here: a figure subset may run no analysis
        raise invalid_value("at", '"input" or "output"', at)
    needs = set(_ANALYSIS.values()) if figures is None else {_ANALYSIS[f] for f in figures}
    parts = [(loop, np.asarray(t, dtype=float), np.asarray(theta, dtype=float).reshape(
        -1, loop.parameter_count)) for loop, t, theta in parts]
    frozen = [(loop, row) for loop, _, theta in parts for row in theta]
    count = len(frozen)
    if not count:  # no instant at all (a refinement window of a diverged run)
        needs = set()
    missing = [None] * count
    # per instant: stability, the channels, the disk margin, the (S, T) peaks, ρ and ρ_o;
    # a loop with input delays by raclab.mimo.delayed, the others by the rational analyses
    found = [None] * count
    delayed = [i for i, (loop, _) in enumerate(frozen) if loop.has_input_delays]
    rational = sorted(set(range(count)) - set(delayed))
    for indices, analyse in ((rational, _rational_analyses), (delayed, _delayed_analyses)):
        if indices:
            for i, record in zip(indices, analyse([frozen[i] for i in indices], needs, at)):
                found[i] = record
    stable = np.array([record[0] for record in found], dtype=bool)
    channels, disks, peaks = ([record[k] for record in found] if key in needs else missing
                              for k, key in ((1, "channels"), (2, "disk"), (3, "peaks")))
    rho, rho_o, rho_i = (np.array([record[k] for record in found], dtype=float)
                         for k in (4, 5, 6))
    singular = [from_peaks(s_peak, t_peak, s) for (s_peak, t_peak), s in zip(peaks, stable)] \
        if "peaks" in needs else missing
    out, start = [], 0
    for loop, t, theta in parts:
        rows = range(start, start + len(theta))
        start += len(theta)
        width = loop.inputs if at == "input" else loop.outputs

        def over_channels(name):
            if channels is missing:
                return np.full((len(rows), width), np.nan)
            return np.array([channels[i].figure(name) for i in rows], dtype=float).reshape(
                len(rows), width)

        def of(items, name, field=None):
            if items is missing:
                return np.full(len(rows), np.nan)
            return np.array([getattr(items[i] if field is None else items[i][field], name)
                             for i in rows], dtype=float)

        def peak(index):  # Ms, Mt: inf where the frozen loop is not stable
            values = of(peaks, "value", index)
            return np.where(stable[rows.start:rows.stop] | np.isnan(values), values,
                            without_reserve("peak_sensitivity"))

        out.append(MimoFrozenTrajectory(
            t=t, theta_hat=theta, closed_loop_stable=stable[rows.start:rows.stop],
            disk_margin=of(disks, "alpha_lower_bound"),
            disk_margin_upper_bound=of(disks, "alpha_upper_bound"),
            disk_margin_frequency_rad_s=of(disks, "frequency_rad_s"),
            disk_gain_margin_db=of(disks, "gain_margin_db"),
            disk_phase_margin_deg=of(disks, "phase_margin_deg"),
            singular_value_phase_margin_deg=of(singular, "phase_margin_deg"),
            singular_value_gain_reserve_db=of(singular, "gain_reserve_db"),
            phase_reserve_deg=over_channels("phase_reserve_deg"),
            gain_reserve_db=over_channels("gain_reserve_db"),
            delay_margin_s=over_channels("delay_margin_s"),
            peak_sensitivity=peak(0), peak_complementary_sensitivity=peak(1),
            small_gain_index=rho[rows.start:rows.stop],
            sensor_small_gain_index=rho_o[rows.start:rows.stop],
            actuator_small_gain_index=rho_i[rows.start:rows.stop], t_final=float(t_final), at=at))
    return out


def _rational_analyses(frozen, needs, at) -> list[tuple]:
    """(stable, channels, disk margin, (S peak, T peak), ρ, ρ_o, ρ_i) of each frozen
    (loop, θ̄), each analysis in one batch."""
    pairs = [loop.frozen_pair(row) for loop, row in frozen]
    count = len(pairs)
    missing = [None] * count
    channels = loops_at_a_time(pairs, at=at) if "channels" in needs else missing
    disks = multiloop_disk_margins(pairs, 0.0, at=at) if "disk" in needs else missing
    # the disk margin's stability is the closed loop's (the input sensitivity's A matrix)
    stable = [disk.closed_loop_stable for disk in disks] if "disk" in needs else [
        closed_loop_stable(*pair).stable for pair in pairs]
    peaks = peaks_at(pairs, at) if "peaks" in needs else missing
    rho = rho_o = rho_i = np.full(count, math.nan)
    if "rho" in needs:
        nominal = [loop.frozen_pair(row, true=False) for loop, row in frozen]
        rho_i = np.array([r.value for r in small_gain_indices(
            nominal, [loop.multiplicative_weight for loop, _ in frozen])])
        rho_o = _sensor_indices(frozen, nominal, rho_i)
        rho = _joint_indices(frozen, nominal, rho_i, rho_o)
    return list(zip(stable, channels, disks, peaks, rho, rho_o, rho_i))


def _delayed_analyses(frozen, needs, at) -> list[tuple]:
    """:func:`_rational_analyses` of loops with input delays (:mod:`raclab.mimo.delayed`):
    the delays at the plant input, and in ρ's weights W_j = G_a,j·e^{-sτ_j} − 1."""
    for loop, _ in frozen:
        if at == "output" and loop.has_observer:  # K̄ closes the loop at x̂, not at ỹ
            raise invalid_value("at", '"input" for a loop with input delays and an observer '
                                "(the delayed analysis takes a static gain, which the "
                                "observer's K(s) is only at the plant input)", at)
    # the static form: K̄ on the plant to what it multiplies (x̃, or the observer's x̂)
    pairs = [(loop.rational_frozen_plant, loop.frozen_gain(row)) for loop, row in frozen]
    delays = [loop.input_delays_s for loop, _ in frozen]
    margins = delayed_mimo_margins_of(pairs, delays, at=at, figures=needs)
    count = len(pairs)
    rho = rho_o = rho_i = np.full(count, math.nan)
    if "rho" in needs:
        nominal = [loop.frozen_pair(row, true=False) for loop, row in frozen]
        rho_i = np.array(delayed_small_gain_indices(
            [(loop.nominal_plant, gain) for (loop, _), (_, gain) in zip(frozen, pairs)],
            [(loop.actuator_chains, loop.input_delays_s) for loop, _ in frozen]))
        rho_o = _sensor_indices(frozen, nominal, rho_i)
        rho = rho_i.copy()  # the joint index where there are sensors, on the delayed grid
        sensed = [i for i, (loop, _) in enumerate(frozen)
                  if loop.has_sensor_dynamics and np.isfinite(rho_i[i])]
        rho[sensed] = delayed_joint_small_gain_indices(
            [nominal[i] for i in sensed],
            [(frozen[i][0].actuator_chains, frozen[i][0].input_delays_s,
              frozen[i][0].output_multiplicative_weight) for i in sensed])
    return [(m.closed_loop_stable, m.loops, m.disk_margin,
             (m.sensitivity, m.complementary_sensitivity), r, r_o, r_i)
            for m, r, r_o, r_i in zip(margins, rho, rho_o, rho_i)]


def _sensor_indices(frozen, nominal, rho_i) -> np.ndarray:
    """ρ_o, the sensors' index at the output (0 without them: W_o = 0; inf with ρ_i where
    the nominal loop is not stable)."""
    rho_o = np.where(np.isfinite(rho_i), 0.0, math.inf)
    sensed = [i for i, (loop, _) in enumerate(frozen) if loop.has_sensor_dynamics]
    rho_o[sensed] = [r.value for r in small_gain_indices(
        [nominal[i] for i in sensed], [frozen[i][0].output_multiplicative_weight
                                       for i in sensed], at="output")]
    return rho_o


def _joint_indices(frozen, nominal, rho_i, rho_o) -> np.ndarray:
    """ρ of rational loops: the joint index where both the actuators and the sensors have
    dynamics; elsewhere one weight is 0 and ρ is the other side's index, exactly."""
    rho = np.maximum(rho_i, rho_o)
    both = [i for i, (loop, _) in enumerate(frozen) if np.isfinite(rho[i])
            and loop.has_sensor_dynamics and loop.has_actuator_dynamics]
    rho[both] = [r.value for r in joint_small_gain_indices(
        [nominal[i] for i in both], [(frozen[i][0].multiplicative_weight,
                                      frozen[i][0].output_multiplicative_weight) for i in both])]
    return rho
