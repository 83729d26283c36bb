"""Frozen-time analysis along a simulated run: margins as trajectories (spec sections 4–6).

At each instant the estimate θ̂(t) is frozen and the loop L(s; θ̂(t)) (true plant,
unmodeled dynamics included) is analysed exactly by ``loop_margins``, all instants in one
batched call. The small-gain index ρ(t) = sup_ω |T0(jω; θ̂(t))·Δm(jω)| uses the nominal
loop L0 and the unmodeled dynamics written as a multiplicative error 1 + Δm = G_a·G_s·e^{-sτ}:
exact when there is no delay; with a delay, |Δm| <= |G − 1| + |G|·|W_τ| (W_τ the delay
cover of ``neglected_delay``) and ρ is the sum of the two exact peaks, a conservative bound.

The instants of a run are its recorded samples, t = 0 among them, its end t_final (after the
last step) and the instant of its largest parameter excursion (``SimResult.excursion_*``).
The figures are continuous in θ̂, but θ̂ moves between samples: with ``refine`` the run is
simulated again (bit for bit) keeping θ̂ at every step around the worst recorded samples
of each figure and around the first frozen-unstable one, and the worst and the first
unstable instant are located at the simulation's own step (``_refined_all``).

Requirements read the reserve figures (``phase_reserve_deg``, ``gain_reserve_db``; see
:mod:`raclab.requirements`): the summary's worst values are worst reserves, with the
convention that an instant whose frozen loop is not stable has none (0, or inf for Ms).

τ is ``loop.unmodeled_delay_s``: the transport delays and, for a sampled-data controller
(``sample_period_s = T_s``), the zero-order hold as its half-sample delay e^{-sT_s/2}. The
ZOH belongs to the true loop, not to the continuous design model L0, so it is unmodeled
dynamics here and in the frozen margins. The exact ZOH is not rational; the half-sample
delay is its standard approximation, good below the Nyquist frequency π/T_s.

These are diagnostics, not a proof: the time-varying loop can misbehave while every frozen
loop is stable (spec section 5).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ._plottable import Plottable
from ._validate import integer
from ._values import ValueEquality
from .errors import invalid_type, invalid_value
from .loops import AdaptiveLoop, frozen_loops
from .lti import TransferFunction, complementary_sensitivity, stack
from .margins import is_hurwitz, loop_margins, peak_gain, sensitivity_margins
from .requirements import without_reserve, worst_first, worst_index
from .simulate import SimResult, simulate
from .status import RunStatus
from .uncertainty import neglected_delay

__all__ = ["FrozenTrajectory", "FrozenSummary", "frozen_trajectory", "frozen_trajectories",
           "small_gain_indices", "frozen_figures", "REFINED_CANDIDATES"]

#: Recorded local worsts per figure refined at the simulation's step by default.
REFINED_CANDIDATES = 4

# the figures a summary ranks (their senses: raclab.requirements.FIGURE_SENSE)
_FIGURES = ("phase_reserve_deg", "gain_reserve_db", "delay_margin_s", "peak_sensitivity",
            "small_gain_index", "disk_margin")
# the figures whose worst recorded instants the refinement locates at the step (the disk
# margin, which moves with the phase and gain reserves, is read at the instants found)
_REFINED = tuple(name for name in _FIGURES if name != "disk_margin")
# the per-instant arrays of a FrozenTrajectory
_ARRAYS = ("t", "theta_hat", "phase_margin_deg", "phase_reserve_deg", "gain_margin_db",
           "gain_reserve_db", "delay_margin_s", "peak_sensitivity", "small_gain_index",
           "phase_margin_frequency_rad_s", "closed_loop_stable", "disk_margin")


@dataclass(frozen=True, eq=False)
class FrozenSummary(ValueEquality):
    """The worst of each frozen reserve along the run, when it occurred, and stability.

    ``worst_phase_reserve_deg`` and ``worst_gain_reserve_db`` are reserves (>= 0; see
    :mod:`raclab.requirements`), 0 at an instant whose frozen loop is not stable; Ms and ρ
    count such an instant as inf. ``first_frozen_unstable_at_s`` is NaN when every frozen
    loop is stable (a time that never came is NaN throughout the API, ``raclab._format``);
    ``refined`` says whether the worst instants were located at the simulation's step.

    Attributes
    ----------
    worst_phase_reserve_deg, worst_phase_reserve_at_s : float
        The smallest phase reserve in degrees and its time in seconds.
    worst_gain_reserve_db, worst_gain_reserve_at_s : float
        The smallest two-sided gain reserve in dB and its time.
    worst_delay_margin_s, worst_delay_margin_at_s : float
        The smallest delay margin in seconds and its time.
    worst_peak_sensitivity, worst_peak_sensitivity_at_s : float
        The largest Ms and its time.
    worst_small_gain_index, worst_small_gain_index_at_s : float
        The largest ρ and its time.
    worst_disk_margin, worst_disk_margin_at_s : float
        The smallest disk margin α (skew 0) and its time.
    crossover_min_rad_s, crossover_max_rad_s : float
        The range of the phase-margin crossover frequency in rad/s (NaN without one).
    first_frozen_unstable_at_s : float
        The first instant whose frozen loop is not stable (NaN: none).
    t_final : float
        The run's horizon in seconds.
    refined : bool
        The worst instants were located at the simulation's step.
    """

    worst_phase_reserve_deg: float
    worst_phase_reserve_at_s: float
    worst_gain_reserve_db: float
    worst_gain_reserve_at_s: float
    worst_delay_margin_s: float
    worst_delay_margin_at_s: float
    worst_peak_sensitivity: float
    worst_peak_sensitivity_at_s: float
    worst_small_gain_index: float
    worst_small_gain_index_at_s: float
    worst_disk_margin: float
    worst_disk_margin_at_s: float
    crossover_min_rad_s: float
    crossover_max_rad_s: float
    first_frozen_unstable_at_s: float
    t_final: float
    refined: bool = False

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class FrozenTrajectory(Plottable, ValueEquality):
    """Frozen figures at the instants ``t`` of one simulated scenario (arrays over t).

    ``phase_margin_deg`` and ``gain_margin_db`` are the signed conventional figures (for
    display); ``phase_reserve_deg`` and ``gain_reserve_db`` the reserves requirements read.
    ``phase_margin_frequency_rad_s`` is the crossover of the phase margin.

    Attributes
    ----------
    t : numpy.ndarray
        The instants in seconds, sorted, shape (T,).
    theta_hat : numpy.ndarray
        θ̂ at each instant, shape (T, q).
    phase_margin_deg, phase_reserve_deg : numpy.ndarray
        The signed phase margin and the phase reserve in degrees.
    gain_margin_db, gain_reserve_db : numpy.ndarray
        The upper gain margin and the two-sided gain reserve in dB.
    delay_margin_s : numpy.ndarray
        The delay margin in seconds.
    peak_sensitivity : numpy.ndarray
        Ms.
    small_gain_index : numpy.ndarray
        ρ (inf where the nominal frozen loop is not stable).
    phase_margin_frequency_rad_s : numpy.ndarray
        The frequency of the phase margin in rad/s.
    closed_loop_stable : numpy.ndarray of bool
        The frozen loop is stable.
    disk_margin : numpy.ndarray
        The disk margin α (skew 0; 0 where the frozen loop is not stable).
    t_final : float
        The run's horizon in seconds.
    refined : bool
        Worst instants were located at the simulation's step (the disk margin's worst is
        read at the instants located for the other figures).
    """

    t: np.ndarray
    theta_hat: np.ndarray
    phase_margin_deg: np.ndarray
    phase_reserve_deg: np.ndarray
    gain_margin_db: np.ndarray
    gain_reserve_db: np.ndarray
    delay_margin_s: np.ndarray
    peak_sensitivity: np.ndarray
    small_gain_index: np.ndarray
    phase_margin_frequency_rad_s: np.ndarray
    closed_loop_stable: np.ndarray
    disk_margin: np.ndarray
    t_final: float = math.nan
    refined: bool = False

    @classmethod
    def from_margins(cls, t, theta_hat, margins, small_gain_index, *, t_final=math.nan,
                     refined: bool = False, start: int = 0) -> "FrozenTrajectory":
        """The trajectory of instants ``t`` from the ``len(t)`` members of a
        ``loop_margins`` batch of their frozen loops, and of their small-gain indices, from
        member ``start`` on (what :func:`frozen_trajectory` computes; the batch may hold
        other loops, e.g. other scenarios', around them).

        Parameters
        ----------
        t : array_like
            The instants in seconds.
        theta_hat : array_like
            θ̂ at each instant, one row each.
        margins : LoopMarginsBatch
            The margins of the frozen loops.
        small_gain_index : array_like
            ρ of the same members.
        t_final : float, optional
            The run's horizon in seconds.
        refined : bool, optional
            Whether the instants include those located at the simulation's step.
        start : int, optional
            The member of ``margins`` of the first instant.

        Returns
        -------
        FrozenTrajectory
        """
        rows = slice(start, start + len(t))
        return cls(t=np.asarray(t, dtype=float), theta_hat=np.asarray(theta_hat, dtype=float),
                   phase_margin_deg=margins.phase_margin_deg[rows],
                   phase_reserve_deg=margins.phase_reserve_deg[rows],
                   gain_margin_db=margins.gain_margin_db[rows],
                   gain_reserve_db=margins.gain_reserve_db[rows],
                   delay_margin_s=margins.delay_margin_s[rows],
                   peak_sensitivity=margins.peak_sensitivity[rows],
                   small_gain_index=np.asarray(small_gain_index)[rows],
                   phase_margin_frequency_rad_s=margins.phase_margin_frequency_rad_s[rows],
                   closed_loop_stable=margins.closed_loop_stable[rows],
                   disk_margin=margins.disk_margin[rows], t_final=float(t_final),
                   refined=refined)

    def reserve(self, figure: str) -> np.ndarray:
        """``figure`` with the reserve convention: no reserve where the frozen loop is not
        stable (:func:`raclab.requirements.without_reserve`; ρ is inf where the nominal
        loop is not)."""
        values = np.asarray(getattr(self, figure), dtype=float)
        if figure == "small_gain_index":
            return values
        return np.where(self.closed_loop_stable, values, without_reserve(figure))

    def summary(self) -> FrozenSummary:
        def worst(figure):
            values = self.reserve(figure)
            i = worst_index(values, figure)
            return float(values[i]), float(self.t[i])

        unstable = np.flatnonzero(~self.closed_loop_stable)
        crossover = self.phase_margin_frequency_rad_s[np.isfinite(self.phase_margin_frequency_rad_s)]
        return FrozenSummary(
            *worst("phase_reserve_deg"), *worst("gain_reserve_db"), *worst("delay_margin_s"),
            *worst("peak_sensitivity"), *worst("small_gain_index"), *worst("disk_margin"),
            float(crossover.min()) if crossover.size else math.nan,
            float(crossover.max()) if crossover.size else math.nan,
            float(self.t[unstable[0]]) if unstable.size else math.nan, self.t_final, self.refined)

    def to_dict(self) -> dict:
        out = {name: getattr(self, name).tolist() for name in _ARRAYS}
        out["summary"] = self.summary().to_dict()
        return out

    def _repr_html_(self) -> str:
        """Notebook display: the summary (worst figures and when) as an HTML table."""
        from ._html import table

        return table(self.summary().to_dict(), caption=f"FrozenTrajectory: {self.t.size} frozen "
                     "loops along the run (worst values and their times)")


def small_gain_indices(loop: AdaptiveLoop, theta) -> np.ndarray:
    """ρ(θ̄) = sup|T0(θ̄)·Δm| for a stack of θ̄ (rows), as described in the module docstring;
    inf where the nominal frozen loop is not stable (ρ certifies nothing there).

    The delay in Δm is ``loop.unmodeled_delay_s``, which includes the half-sample delay
    T_s/2 standing for the ZOH of a sampled controller.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop; Δm is its unmodeled dynamics.
    theta : array_like
        θ̄ values, one per row (or one vector).

    Returns
    -------
    numpy.ndarray
        ρ per row.
    """
    return _small_gain_all([loop], [np.atleast_2d(np.asarray(theta, dtype=float))])


def _repeated(parts, counts) -> TransferFunction:
    """The rational functions ``parts[i] = (num, den)`` ``counts[i]`` times each, as one
    batch."""
    return stack([(np.tile(num, (count, 1)), den, 0.0) for (num, den), count in zip(parts, counts)])


def frozen_figures(loops, thetas):
    """The exact margins (a ``LoopMarginsBatch``) and small-gain indices of the frozen loops
    of ``loops[i]`` at the rows of ``thetas[i]``, for loops of one structure, in one batch
    (rows in order: loop 0's, then loop 1's, ...).

    Parameters
    ----------
    loops : sequence of AdaptiveLoop
        The loops.
    thetas : sequence of array_like
        Per loop, its θ̄ values, one per row.

    Returns
    -------
    (margins, small_gain_index) : (LoopMarginsBatch, numpy.ndarray)
        Of every row, in order.
    """
    thetas = [np.atleast_2d(np.asarray(theta, dtype=float)) for theta in thetas]
    return loop_margins(frozen_loops(loops, thetas)), _small_gain_all(loops, thetas)


def _trajectory_figures(loops, thetas):
    """:func:`frozen_figures` with only the margins a FrozenTrajectory keeps."""
    return sensitivity_margins(frozen_loops(loops, thetas)), _small_gain_all(loops, thetas)


def _small_gain_all(loops, thetas) -> np.ndarray:
    """:func:`small_gain_indices` of several loops of one structure (``thetas[i]`` the
    rows of ``loops[i]``), in batched calls over all of them."""
    counts = [theta.shape[0] for theta in thetas]
    t0 = complementary_sensitivity(frozen_loops(loops, thetas, true=False))
    nominal_stable = np.atleast_1d(is_hurwitz(t0))
    unmodeled = [loop.unmodeled() for loop in loops]
    rho = np.zeros(sum(counts))
    # G − 1 = (N − D)/D exactly
    misfits = [(np.pad(g.num, (g.den.size - g.num.size, 0)) - g.den, g.den) for g in unmodeled]
    if any(np.any(num) for num, _ in misfits):
        rho = rho + peak_gain(t0 * _repeated(misfits, counts))[0]
    delays = np.repeat([loop.unmodeled_delay_s for loop in loops], counts)
    if np.any(delays > 0.0):
        delayed = [i for i, loop in enumerate(loops) if loop.unmodeled_delay_s > 0.0]
        rows = delays > 0.0
        delayed_counts = [counts[i] for i in delayed]
        g = _repeated([(unmodeled[i].num, unmodeled[i].den) for i in delayed], delayed_counts)
        weights = [neglected_delay(loops[i].unmodeled_delay_s).weight for i in delayed]
        cover = _repeated([(w.num, w.den) for w in weights], delayed_counts)
        rho[rows] = rho[rows] + peak_gain(t0[rows] * g * cover)[0]
    return np.where(nominal_stable, rho, math.inf)


def frozen_trajectory(loop: AdaptiveLoop, result: SimResult, *, every: int = 1,
                      index: int = 0, refine: int | bool = True) -> FrozenTrajectory:
    """Freeze θ̂ along scenario ``index`` of ``result`` and analyse every frozen loop.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop that was simulated (scenario ``index`` of ``result``).
    result : SimResult
    every : int
        Use every ``every``-th sample of the decimated trace (the end of the run and the
        largest excursion are always used).
    index : int
        Which scenario of a batch.
    refine : int or bool
        How many recorded local worsts of each figure to locate at the simulation's step,
        by simulating the scenario again with θ̂ kept around them (True:
        ``REFINED_CANDIDATES``; 0 or False: the recorded instants only). The first
        frozen-unstable instant is then located at the step as well.

    Returns
    -------
    FrozenTrajectory
        Sorted by t; refined instants are among its rows.

    Raises
    ------
    InvalidTypeError
        ``loop`` is not an AdaptiveLoop or ``result`` not a SimResult.
    InvalidValueError
        ``index`` is not a scenario of ``result``, or ``every``/``refine`` is not usable.
    """
    checked_scenario(loop, result, index, AdaptiveLoop)
    return trajectories_of([loop], result, [index], every, refine, _SINGLE_INPUT)[0]


def frozen_trajectories(loops, result: SimResult, *, every: int = 1,
                        refine: int | bool = True) -> list[FrozenTrajectory]:
    """:func:`frozen_trajectory` of every scenario of ``result`` (``loops`` in the order
    simulated), the refining simulation run once for the whole batch.

    Parameters
    ----------
    loops : sequence of AdaptiveLoop
        The loops simulated, one per scenario of ``result``.
    result : SimResult
        Their simulation.
    every : int, optional
        Use every ``every``-th sample of the decimated trace.
    refine : int or bool, optional
        As for :func:`frozen_trajectory`.

    Returns
    -------
    list of FrozenTrajectory
        One per scenario.

    Raises
    ------
    InvalidTypeError
        ``result`` is not a SimResult.
    InvalidValueError
        ``loops`` is not one AdaptiveLoop per scenario of ``result``.
    """
    loops = checked_loops(loops, result, AdaptiveLoop)
    return trajectories_of(loops, result, list(range(len(result))), every, refine,
                           _SINGLE_INPUT)


def checked_scenario(loop, result, index, kind) -> None:
    """Refuse a ``loop`` that is not a ``kind`` loop, a ``result`` that is not a SimResult or
    an ``index`` that is not one of its scenarios."""
    if not isinstance(loop, kind):
        raise invalid_type("loop", f"a raclab {kind.__name__}", loop)
    if not isinstance(result, SimResult):
        raise invalid_type("result", "a SimResult from raclab.simulate", result)
    expected = f"a scenario index in [0, {len(result)})"
    if integer("index", index, 0, expected) >= len(result):
        raise invalid_value("index", expected, index)


def checked_loops(loops, result, kind) -> list:
    """``loops`` as a list, refused unless it is one ``kind`` loop per scenario of ``result``."""
    loops = list(loops)
    if not isinstance(result, SimResult):
        raise invalid_type("result", "a SimResult from raclab.simulate", result)
    if len(loops) != len(result) or not all(isinstance(loop, kind) for loop in loops):
        raise invalid_value("loops", f"the {len(result)} {kind.__name__}s simulated in result",
                            f"{len(loops)} items")
    return loops


@dataclass(frozen=True)
class Refinement:
    """What locating a trajectory's worst instants at the simulation's step needs of its
    kind (single-input here, multi-input in :mod:`raclab.frozen_mimo`).

    Attributes
    ----------
    figures : tuple of str
        The figures located (their senses: :data:`raclab.requirements.FIGURE_SENSE`).
    values : callable
        (trajectory, figure) → the figure's reserve at each instant, shape (T,).
    analysed : callable
        (loops, [(t, θ̂), ...], t_final) → the trajectories of those instants, one batch.
    """

    figures: tuple
    values: object
    analysed: object


def trajectories_of(loops, result, indices, every, refine, refinement) -> list:
    """The trajectories of scenarios ``indices`` of ``result`` (simulated from ``loops``):
    ``refinement.analysed`` at the recorded instants, then, with ``refine``, the worst
    instants of ``refinement.figures`` and the first unstable one located at the step."""
    every = integer("every", every, 1, "an integer >= 1")
    if isinstance(refine, float) or not isinstance(refine, (bool, int)) or refine < 0:
        raise invalid_value("refine", "True, False or a number of candidates >= 0", refine)
    candidates = REFINED_CANDIDATES if refine is True else int(refine)
    for loop in loops:
        if result.theta_hat.shape[2] != loop.parameter_count:
            raise invalid_value("loop", f"the loop simulated in result ({result.theta_hat.shape[2]} "
                                "parameters)", f"a loop with {loop.parameter_count}")
    trajectories = refinement.analysed(
        loops, [instants_of(result, index, every) for index in indices], result.t_final)
    if candidates == 0 or result.steps == 0 or result.t.size < 2:
        return trajectories
    ranges = [_refinement_steps(trajectory, result, every, candidates, refinement)
              for trajectory in trajectories]
    rerun = simulate(loops, t_final=result.t_final, dt=result.dt, method=result.method,
                     record_points=1, divergence_bound=result.divergence_bound,
                     theta_bar=result.theta_bar[indices], windows=ranges)
    return _refined_all(loops, rerun, trajectories, ranges, refinement)


def instants_of(result: SimResult, index: int, every: int):
    """The recorded samples (finite: a diverged run stops recording), the end of the run
    when it ran to it, and the largest excursion; sorted by t, without repeats."""
    t = [result.t[::every]]
    theta = [result.theta_hat[index, ::every]]
    extras = []
    if result.status[index] == RunStatus.OK and result.steps:
        extras.append((result.t_final, result.theta_final[index]))
    if result.excursion_theta is not None:
        extras.append((float(result.excursion_at_s[index]), result.excursion_theta[index]))
    for at, value in extras:
        t.append(np.array([at]))
        theta.append(np.asarray(value, dtype=float)[None, :])
    t, theta = np.concatenate(t), np.vstack(theta)
    finite = np.all(np.isfinite(theta), axis=1)
    t, theta = t[finite], theta[finite]
    t, first = np.unique(t, return_index=True)
    return t, theta[first]


def _analysed_all(loops, parts, t_final, refined: bool = False) -> list[FrozenTrajectory]:
    """The trajectories of the instants ``parts[i] = (t, θ̂)`` of ``loops[i]``: the frozen
    loops of all of them in one batch, through one ``loop_margins`` call."""
    used = [(loop, theta) for loop, (_, theta) in zip(loops, parts) if theta.shape[0]]
    if used:
        margins, rho = _trajectory_figures(*zip(*used))
    out, start = [], 0
    for loop, (t, theta) in zip(loops, parts):
        if theta.shape[0] == 0:
            empty = np.zeros(0)
            out.append(FrozenTrajectory(empty, np.zeros((0, loop.parameter_count)),
                                        *(empty,) * 8, np.zeros(0, dtype=bool), empty,
                                        t_final=t_final, refined=refined))
            continue
        out.append(FrozenTrajectory.from_margins(t, theta, margins, rho, t_final=t_final,
                                                 refined=refined, start=start))
        start += len(t)
    return out


def _refinement_steps(trajectory, result: SimResult, every: int, candidates: int,
                      refinement: Refinement) -> np.ndarray:
    """The steps around the worst recorded samples of each figure and before the first
    unstable one: (start, stop) step ranges, one per candidate."""
    dt = result.dt
    spacing = int(round((result.t[1] - result.t[0]) / dt)) * every
    grid = result.t[::every]  # the recorded samples' times, ascending like trajectory.t
    where = np.minimum(np.searchsorted(grid, trajectory.t), grid.size - 1)
    at = np.flatnonzero(grid[where] == trajectory.t)
    ranges = []
    # every figure at once, a row each, keyed so that the worst is the least (NaN never)
    keyed = np.array([worst_first(refinement.values(trajectory, figure)[at], figure)
                      for figure in refinement.figures])
    # local worsts of the recorded samples (plateaus included), worst first
    padded = np.full((keyed.shape[0], keyed.shape[1] + 2), np.inf)
    padded[:, 1:-1] = keyed
    local = (keyed <= padded[:, :-2]) & (keyed <= padded[:, 2:]) & np.isfinite(keyed)
    for row, mask in zip(keyed, local):
        found = np.flatnonzero(mask)
        for i in found[np.argsort(row[found], kind="stable")][:candidates]:
            step = int(round(trajectory.t[at[i]] / dt))
            ranges.append((step - spacing, step + spacing + 1))
    unstable = np.flatnonzero(~trajectory.closed_loop_stable[at])
    if unstable.size and unstable[0] > 0:
        step = int(round(trajectory.t[at[unstable[0]]] / dt))
        ranges.append((step - spacing, step + 1))
    return np.array(ranges, dtype=np.int64).reshape(-1, 2)


def _refined_all(loops, rerun, trajectories, ranges, refinement: Refinement) -> list:
    """Each trajectory with the frozen loops at every step of its ``ranges`` where they
    matter.

    ``rerun`` simulated the scenarios again (the same steps, so the same θ̂, bit for bit)
    keeping θ̂ in those windows. Each window is read in two passes, so that its frozen
    loops stay few: every ``stride``-th step, then every step within a stride of the worst
    of the first pass (and of its first unstable step); each pass is one batch over all
    scenarios."""
    windows = []
    for i, spans in enumerate(ranges):
        steps, theta = rerun.window_steps[i], rerun.window_theta[i]
        finite = np.all(np.isfinite(theta), axis=1)
        steps, theta = steps[finite], theta[finite]
        width = int(np.max(spans[:, 1] - spans[:, 0])) if spans.size else 1
        windows.append((steps, theta, max(1, int(math.isqrt(max(width, 1))))))
    coarse = [steps % stride == 0 for steps, _, stride in windows]
    first = refinement.analysed(loops, [(steps[c] * rerun.dt, theta[c]) for (steps, theta, _), c
                                        in zip(windows, coarse)], rerun.t_final)
    near = [_near_the_worst(pass_one, steps, c, stride, spans, refinement)
            for pass_one, (steps, _, stride), c, spans in zip(first, windows, coarse, ranges)]
    second = refinement.analysed(loops, [(steps[m] * rerun.dt, theta[m]) for (steps, theta, _), m
                                         in zip(windows, near)], rerun.t_final)
    return [_merged((trajectory, a, b)) if spans.size
            else dataclasses.replace(trajectory, refined=True)
            for trajectory, a, b, spans in zip(trajectories, first, second, ranges)]


def _near_the_worst(first, steps, coarse, stride, ranges, refinement: Refinement) -> np.ndarray:
    """The steps off the coarse grid within a stride of each window's worst coarse step
    (``steps`` ascending)."""
    grid = steps[coarse]
    inside = (grid >= ranges[:, :1]) & (grid < ranges[:, 1:])  # (windows, coarse steps)
    used = inside.any(axis=1)
    inside = inside[used]
    picks = []
    for figure in refinement.figures:
        # worst_index in each window: outside it every value is +inf, so the first
        # least value is the window's unless all of the window's are +inf too
        keyed = worst_first(refinement.values(first, figure), figure)
        best = np.argmin(np.where(inside, keyed, np.inf), axis=1)
        none_finite = ~inside[np.arange(best.size), best]
        picks.append(np.where(none_finite, np.argmax(inside, axis=1), best))
    unstable = inside & ~first.closed_loop_stable
    picks.append(np.argmax(unstable, axis=1)[unstable.any(axis=1)])
    centers = grid[np.concatenate(picks)]
    # every step in (center − stride, center + stride): a slice of the ascending steps
    marks = np.zeros(steps.size + 1, dtype=np.int64)
    np.add.at(marks, np.searchsorted(steps, centers - stride, side="right"), 1)
    np.add.at(marks, np.searchsorted(steps, centers + stride, side="left"), -1)
    return (np.cumsum(marks[:-1]) > 0) & ~coarse


def _merged(parts):
    """One trajectory of the instants of ``parts`` (the same kind and run), sorted by t."""
    joined = {name: np.concatenate([getattr(p, name) for p in parts])
              for name, value in vars(parts[0]).items() if isinstance(value, np.ndarray)}
    t, first = np.unique(joined["t"], return_index=True)
    return dataclasses.replace(parts[0], **{name: values[first] for name, values in joined.items()},
                               refined=True)


_SINGLE_INPUT = Refinement(_REFINED, lambda trajectory, figure: trajectory.reserve(figure),
                           _analysed_all)
