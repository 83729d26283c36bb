"""Frozen families: the worst frozen-loop figures over a parameter set Ω.

:func:`frozen_family` evaluates the frozen loops over a box (corners and a grid, then a
bounded local refinement of each worst point, :mod:`raclab._box_search`) or over given rows
θ̄, and reduces them to a :class:`FamilyCertificate` of :class:`FamilyWorstCase` entries.

A multi-input loop's family has the same figures, of its frozen MIMO loop at the plant
input (:mod:`raclab.frozen_mimo`): the reserves of the worst input channel broken alone,
Ms = sup σ_max(S), the multiloop disk margin α (every channel at once) and ρ = sup
σ_max(T0·W).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._box_search import grid_points, refine_maximum
from .._validate import integer
from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ..frozen import small_gain_indices
from ..loops import AdaptiveLoop, MultiInputLoop
from ..margins import loop_margins
from ..requirements import FIGURE_SENSE, worst_index
from .frozen_requirements import REQUIREMENT_ENTRIES, Requirements

__all__ = ["FIGURES", "MAX_LOOPS", "MIMO_MAX_LOOPS", "FamilyWorstCase", "FamilyCertificate",
           "frozen_family"]


#: The figures of a frozen family and whether their worst value is the smallest ("min") or
#: the largest ("max"), as :data:`raclab.requirements.FIGURE_SENSE` says.
FIGURES = {name: FIGURE_SENSE[name] for name in (
    "phase_reserve_deg", "gain_reserve_db", "delay_margin_s", "peak_sensitivity", "disk_margin",
    "small_gain_index")}


#: Default cap on the frozen loops one box family evaluates in its batched call.
MAX_LOOPS = 20_000
#: The same for a multi-input loop, whose frozen MIMO analysis costs about 2.5 ms a loop
#: (a single-input frozen loop: about 10 µs).
MIMO_MAX_LOOPS = 2_000


# -- fast batched frozen loops --------------------------------------------------------------
class FigureEvaluator:
    """Frozen loops of ``loop`` for stacks of θ̄, and their exact figures in batched calls
    (``AdaptiveLoop.frozen_loop`` builds a whole stack at once: its numerator is affine in
    θ̄ and its denominator does not depend on it)."""

    def __init__(self, loop: AdaptiveLoop):
        self.loop = loop

    def figures(self, theta, which=None) -> dict:
        """Raw exact figures of each row; ``which`` limits the work to what is needed."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        need_margins = which is None or which != {"small_gain_index"}
        need_rho = which is None or "small_gain_index" in which
        out = {}
        if need_margins:
            m = loop_margins(self.loop.frozen_loop(theta))
            stable = np.asarray(m.closed_loop_stable, dtype=bool)
            # reserves are 0 and Ms inf where the closed loop is not stable (loop_margins)
            out.update(
                phase_reserve_deg=m.phase_reserve_deg, gain_reserve_db=m.gain_reserve_db,
                delay_margin_s=m.delay_margin_s, peak_sensitivity=m.peak_sensitivity,
                disk_margin=m.disk_margin, closed_loop_stable=stable)
        if need_rho:
            # inf where the nominal loop is not stable (no certificate)
            out["small_gain_index"] = np.asarray(small_gain_indices(self.loop, theta), dtype=float)
        return out


class MimoFigureEvaluator:
    """The same figures for a multi-input loop, from its frozen MIMO loops (one batch of
    :func:`raclab.frozen_mimo.mimo_figures_of`, only the analyses ``which`` needs):
    per-channel reserves of the worst channel, the multiloop disk margin as
    ``disk_margin``."""

    def __init__(self, loop: MultiInputLoop):
        self.loop = loop

    def figures(self, theta, which=None) -> dict:
        from ..frozen_mimo import mimo_figures_of  # here: raclab.mimo loads scipy.optimize

        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        names = tuple(FIGURES) if which is None else tuple(which)
        trajectory, = mimo_figures_of([(self.loop, np.zeros(len(theta)), theta)], figures=names)
        out = {name: trajectory.worst_channel(name) for name in names}
        out["closed_loop_stable"] = trajectory.closed_loop_stable
        return out


def evaluator_for(loop):
    """The figure evaluator of a single- or multi-input loop."""
    return MimoFigureEvaluator(loop) if isinstance(loop, MultiInputLoop) else FigureEvaluator(loop)


def _needed(name: str) -> set:
    return {name}


# -- frozen family --------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FamilyWorstCase(ValueEquality):
    """The worst value of one frozen-loop figure over a parameter set Ω and a θ̄ where it
    occurs (an entry of :attr:`FamilyCertificate.worst`).

    Attributes
    ----------
    figure : str
        The figure, a key of :data:`FIGURES`.
    sense : str
        ``"min"`` for a reserve, whose worst is its smallest value (phase and gain reserve,
        delay margin, disk margin: each >= 0, 0 for an unstable member), ``"max"`` for a
        figure whose worst is its largest (Ms >= 1, inf for an unstable member; ρ >= 0, inf
        where the nominal loop L0 is unstable).
    value : float
        The worst value over Ω, in the figure's unit.
    theta : tuple of float
        A θ̄ where it occurs (the first in the order evaluated), in the family's
        ``parameter_names`` order.
    refined : bool
        The local search found a worse value off the grid: ``value`` and ``theta`` are
        its.
    """

    figure: str
    sense: str
    value: float
    theta: tuple[float, ...]
    refined: bool = False

    def to_dict(self) -> dict:
        return {"figure": self.figure, "sense": self.sense, "value": self.value,
                "theta": list(self.theta), "refined": self.refined}


@dataclass(frozen=True, eq=False)
class FamilyCertificate(ValueEquality):
    """The frozen loops over a parameter set Ω, reduced to their worst figures.

    Attributes
    ----------
    parameter_names : tuple of str
        The loop's parameter names, the order of every θ̄ here.
    kind : str
        ``"box"`` (Ω = [lower, upper]) or ``"points"`` (a given set of rows θ̄).
    lower, upper : tuple of float
        The box; only for a box.
    grid_per_axis : int
        Grid points per free axis of a box (``grid``, or fewer to stay within
        ``max_loops``); only for a box.
    evaluated : int
        Frozen loops of the batched call (the refinement evaluates more, one at a time).
    skipped : int
        Rows of ``points`` left out because they were not finite (a diverged run).
    worst : dict of str to FamilyWorstCase
        One entry per figure of :data:`FIGURES` (zero-reserve convention for unstable
        members, see :mod:`raclab.design`).
    any_unstable : bool
        Some evaluated frozen loop (grid or rows) is closed-loop unstable.
    unstable_count : int
        How many of the evaluated frozen loops are.
    unstable_example : tuple of float
        One θ̄ with an unstable frozen loop (the first evaluated); only when
        ``any_unstable``.
    note : str
        What the figures mean (and that they are not reserves when ``any_unstable``).
    """

    parameter_names: tuple[str, ...]
    kind: str
    lower: tuple[float, ...] | None
    upper: tuple[float, ...] | None
    grid_per_axis: int | None
    evaluated: int
    skipped: int
    worst: dict = field(repr=False)
    any_unstable: bool
    unstable_count: int
    unstable_example: tuple[float, ...] | None
    note: str

    def __getitem__(self, figure: str) -> FamilyWorstCase:
        return self.worst[figure]

    def worst_value(self, figure: str) -> float:
        return self.worst[figure].value

    def meets(self, requirements: Requirements) -> dict:
        """Per requirement (stability included): does the worst over Ω meet it? (To
        rounding, relative 1e-9, on its bound; ρ < 1 strictly for a bound of 1.)

        Parameters
        ----------
        requirements : Requirements
            The bounds; those not set are not checked.

        Returns
        -------
        dict of str to bool
            ``"stability"`` and each requirement set, by its name in :data:`REQUIREMENTS`.
        """
        out = {"stability": not self.any_unstable}
        for name in requirements.active:
            requirement = REQUIREMENT_ENTRIES[name]
            value = self.worst[requirement.figure].value
            out[name] = requirement.met(value, requirements.bound(name))
        return out

    def to_dict(self) -> dict:
        return {
            "parameter_names": list(self.parameter_names), "kind": self.kind,
            "lower": None if self.lower is None else list(self.lower),
            "upper": None if self.upper is None else list(self.upper),
            "grid_per_axis": self.grid_per_axis, "evaluated": self.evaluated,
            "skipped": self.skipped,
            "worst": {name: case.to_dict() for name, case in self.worst.items()},
            "any_unstable": self.any_unstable, "unstable_count": self.unstable_count,
            "unstable_example": None if self.unstable_example is None else list(self.unstable_example),
            "note": self.note,
        }


def check_loop(loop) -> None:
    if not isinstance(loop, (AdaptiveLoop, MultiInputLoop)):
        raise invalid_type("loop", "a raclab.loops.AdaptiveLoop or MultiInputLoop", loop)


def bounds_vector(name: str, value, q: int) -> np.ndarray:
    try:
        array = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise invalid_type(name, f"{q} real numbers (one per parameter)", value) from None
    if array.shape == (1,) and q > 1:
        array = np.full(q, array[0])
    if array.shape != (q,) or not np.isfinite(array).all():
        raise invalid_value(name, f"{q} finite numbers (one per parameter)", value)
    return array


def frozen_family(loop, lower=None, upper=None, *, grid: int = 33, points=None,
                  refine: bool = True, max_loops: int | None = None,
                  _evaluator: FigureEvaluator | None = None) -> FamilyCertificate:
    """Worst frozen figures of ``loop`` over a parameter set Ω.

    The figures are those of :data:`FIGURES`, exact for each frozen loop L(s; θ̄) (true
    plant, unmodeled dynamics included), with unstable members counted as zero reserve
    (see :mod:`raclab.design`).

    Parameters
    ----------
    loop : AdaptiveLoop or MultiInputLoop
        The loop whose frozen loops are evaluated (a multi-input loop's: see the module
        docstring).
    lower, upper : float or array_like, shape (q,), optional
        The box Ω = [lower, upper], one finite bound per parameter (``loop.parameter_names``
        order; one value: all of them); an equal pair fixes that parameter. Required
        unless ``points`` is given.
    grid : int, optional
        Points per free axis, corners included (>= 2, default 33). Lowered so that the grid
        stays within ``max_loops`` loops (never below 2: the corners are always evaluated).
    points : array_like, optional
        Instead of a box: rows θ̄ (shape (n, q), or (q,) for one), e.g. a simulated
        trajectory ``result.theta_hat[i]``; rows that are not finite are skipped. No
        refinement.
    refine : bool, optional
        Box only: refine the worst grid point of each figure by bounded local optimization
        (Brent's method on one free axis, Nelder–Mead on several) on the exact figure of a
        single frozen loop, within the neighbouring grid cells. The refined worst is kept
        only when it is worse than the grid's (default True).
    max_loops : int, optional
        Cap on the batched grid (>= 2; default :data:`MAX_LOOPS`, :data:`MIMO_MAX_LOOPS` for
        a multi-input loop); a box may have at most log2(max_loops) free parameters.

    Returns
    -------
    FamilyCertificate
        The worst value of each figure over Ω with a θ̄ where it occurs, and how many of
        the evaluated frozen loops are closed-loop unstable (with one of them).

    Raises
    ------
    InvalidTypeError
        ``loop`` is not an AdaptiveLoop or MultiInputLoop, ``points``, ``lower`` or ``upper`` holds no
        numbers, or ``grid`` or ``max_loops`` is not an integer.
    InvalidValueError
        Both ``points`` and a bound, or neither ``points`` nor both bounds; ``points`` not
        of shape (n, q) or without a finite row; bounds that are not q finite numbers, or
        upper < lower; ``grid`` or ``max_loops`` < 2 (checked for a box); more free
        parameters than log2(max_loops).
    """
    check_loop(loop)
    q = loop.parameter_count
    names = tuple(loop.parameter_names)
    evaluator = _evaluator or evaluator_for(loop)
    if max_loops is None:
        max_loops = MIMO_MAX_LOOPS if isinstance(loop, MultiInputLoop) else MAX_LOOPS
    skipped = 0
    if points is not None:
        if lower is not None or upper is not None:
            raise invalid_value("points", "either points or a box (lower, upper), not both",
                                "both")
        try:
            theta = np.asarray(points, dtype=float)
        except (TypeError, ValueError):
            raise invalid_type("points", f"rows of {q} real numbers", points) from None
        if theta.ndim == 1 and theta.size == q:
            theta = theta[None, :]
        if theta.ndim != 2 or theta.shape[1] != q:
            raise invalid_value("points", f"an array of shape (n, {q}) ({', '.join(names)})",
                                f"shape {theta.shape}")
        finite = np.all(np.isfinite(theta), axis=1)
        skipped = int(np.sum(~finite))
        theta = theta[finite]
        if theta.shape[0] == 0:
            raise invalid_value("points", "at least one finite row", f"{skipped} non-finite rows")
        axes, free, per_axis, box = None, None, None, None
    else:
        if lower is None or upper is None:
            raise invalid_value("lower/upper", "a box (both bounds) or points=", "a missing bound")
        lo = bounds_vector("lower", lower, q)
        hi = bounds_vector("upper", upper, q)
        if np.any(hi < lo):
            i = int(np.argmax(hi < lo))
            raise invalid_value("upper", f"upper >= lower for every parameter ({names[i]}: "
                                f"lower {lo[i]:g})", float(hi[i]))
        grid = integer("grid", grid, 2, "an integer >= 2 (points per free axis)")
        max_loops = integer("max_loops", max_loops, 2, "an integer >= 2")
        free = np.flatnonzero(hi > lo)
        d = free.size
        if d and 2 ** d > max_loops:
            raise invalid_value("lower/upper", f"at most {int(math.log2(max_loops))} free "
                                f"parameters (2**d corners within max_loops={max_loops})", d)
        per_axis = int(grid)
        while d and per_axis > 2 and per_axis ** d > max_loops:
            per_axis -= 1
        axes = [np.linspace(lo[j], hi[j], per_axis) for j in free]
        theta = grid_points(lo, free, axes)
        box = (lo, hi)

    raw = evaluator.figures(theta)
    worst = {}
    for figure, sense in FIGURES.items():
        values = raw[figure]
        i = worst_index(values, figure)
        case = FamilyWorstCase(figure, sense, float(values[i]), tuple(theta[i].tolist()))
        if refine and box is not None and free.size and math.isfinite(case.value):
            case = _refine(evaluator, case, axes, free, theta[i], i)
        worst[figure] = case

    stable = raw["closed_loop_stable"]
    unstable = np.flatnonzero(~stable)
    any_unstable = bool(unstable.size)
    if any_unstable:
        example = tuple(theta[unstable[0]].tolist())
        note = (f"{unstable.size} of {theta.shape[0]} frozen loops are closed-loop unstable "
                f"(e.g. at {_show_theta(names, example)}): over this set the margins are not "
                "reserves; unstable members count as zero reserve.")
    else:
        example = None
        note = ("Every evaluated frozen loop is closed-loop stable. Worst frozen figures are "
                "frozen-set design checks, not a stability proof of the time-varying loop.")
    return FamilyCertificate(
        parameter_names=names, kind="points" if box is None else "box",
        lower=None if box is None else tuple(box[0].tolist()),
        upper=None if box is None else tuple(box[1].tolist()),
        grid_per_axis=per_axis, evaluated=int(theta.shape[0]), skipped=skipped, worst=worst,
        any_unstable=any_unstable, unstable_count=int(unstable.size), unstable_example=example,
        note=note)


def _show_theta(names, theta) -> str:
    return ", ".join(f"{n} = {v:.6g}" for n, v in zip(names, theta))


def _refine(evaluator, case: FamilyWorstCase, axes, free, start, row: int) -> FamilyWorstCase:
    """The grid's worst of one figure, made worse by a local search around its grid point."""
    which = _needed(case.figure)
    sign = -1.0 if case.sense == "min" else 1.0    # refine_maximum maximizes

    def value(theta):
        return sign * float(evaluator.figures(theta, which)[case.figure][0])

    found, theta = refine_maximum(value, start, sign * case.value, free, axes, row)
    return FamilyWorstCase(case.figure, case.sense, sign * found, tuple(theta.tolist()),
                     sign * found != case.value)
