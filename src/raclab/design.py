"""Frozen families over a parameter set Ω and projection-bound design (spec sections 6, 8,
17 and Problem 5).

This module owns two questions about the frozen loops L(s; θ̄) = P(s)·C(s; θ̄) (true plant,
unmodeled dynamics included) of an :class:`~raclab.loops.AdaptiveLoop`:

* :func:`frozen_family` — how bad does it get over a set Ω of frozen parameters? Ω is a
  box [lower, upper] (corners and a grid, then a bounded local refinement of each worst
  point on the exact margins of one loop) or a set of rows θ̄ (for instance a simulated
  trajectory, ``points=result.theta_hat[i]``). The answer, a :class:`FamilyCertificate`,
  gives the worst value of every figure and the θ̄ where it occurs, and says whether some
  frozen loop is closed-loop unstable (then the margins over Ω are no reserve).
* :func:`design_projection` — how large may the projection bound k_max of one parameter
  be so that every frozen loop with that parameter in [k_min, k_max] meets the frequency
  domain requirements (the spec's ``inf PM >= PM_min``, ``inf GM >= GM_min``,
  ``sup ρ < 1``, plus Ms and delay margin)? :func:`design_projection_box` asks the same for
  a box of several parameters.

Definitions (the docstrings below rely on them):

* Requirements (:mod:`raclab.requirements`) bound reserve figures: the phase requirement
  PM >= PM_min the phase reserve min_i |PM_i| (the smallest phase change, lag or lead, that
  brings a crossover to −1), the gain requirement GM >= GM_min [dB] the two-sided gain
  reserve (the gain may neither grow nor shrink by GM_min, for conditionally stable loops).
* A requirement *fails* at θ̄ when the reserve violates it or the frozen loop is
  closed-loop unstable (margins of an unstable loop are not reserves). The small-gain
  requirement ρ = sup|T0·Δm| <= ρ_max is a certificate only when the nominal loop L0 is
  stable, so it also fails when L0 is unstable.
* In a family, an unstable member counts as zero reserve: phase and gain reserve 0, delay
  and disk margin 0, Ms = ∞; ρ is ∞ where L0 is unstable.

Projection design for one parameter: the *first failure* of a requirement is the smallest
k > k_min at which the frozen loop at k fails it. k_max is the smallest first failure over
the requirements, and the requirement that attains it *binds*. The worst case of a margin
over [k_min, k] need not sit at k, but this definition makes every frozen loop in
[k_min, k_max] meet every requirement by construction. The first failure is bracketed on a
dense batched sample of [k_min, search_max] and located by Brent's method on the exact
margin minus the requirement (absolute tolerance 1e-12); the set [k_min, k_max] is then
checked again as a family (grid plus local refinement), and a violation found inside it
(a dip narrower than the sample step) restarts the search below it.

These are frozen-set design checks, not a stability proof of the time-varying loop
(spec sections 5 and 8): the Lyapunov argument remains responsible for that.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from ._box_search import grid_points, refine_maximum
from ._validate import integer, numeric_array, real_number
from .errors import InvalidValueError, invalid_type, invalid_value
from .frozen import small_gain_indices
from .loops import AdaptiveLoop
from .margins import loop_margins
from .requirements import FROZEN as FROZEN_REQUIREMENTS

__all__ = [
    "FIGURES", "REQUIREMENTS", "Requirements", "FamilyWorstCase", "FamilyCertificate",
    "RequirementCheck", "ProjectionDesign", "BoxDesign", "frozen_family", "design_projection",
    "design_projection_box",
]

#: The figures of a frozen family and whether their worst value is the smallest ("min") or
#: the largest ("max").
FIGURES = {
    "phase_reserve_deg": "min",
    "gain_reserve_db": "min",
    "delay_margin_s": "min",
    "peak_sensitivity": "max",
    "disk_margin": "min",
    "small_gain_index": "max",
}

#: Requirement names, in tie-break order (stability last: a margin requirement that fails
#: at the same point is the more informative one).
REQUIREMENTS = ("phase_margin", "gain_margin", "small_gain_index", "peak_sensitivity",
                "delay_margin", "stability")

# requirement name -> its registry entry (the figure it bounds, the sense, the unit)
_REQUIREMENT_SPEC = {r.name: r for r in FROZEN_REQUIREMENTS.values()}

_LABELS = {
    "phase_margin": "phase reserve",
    "gain_margin": "gain reserve",
    "small_gain_index": "small-gain index rho = sup|T0 Dm|",
    "peak_sensitivity": "peak sensitivity Ms",
    "delay_margin": "delay margin",
    "stability": "closed-loop stability",
    "search_max": "search limit",
}

#: Default cap on the frozen loops one box family evaluates in its batched call.
MAX_LOOPS = 20_000
# A failing frozen loop in the scalar functions handed to Brent's method (finite: the
# method interpolates on these values).
_FAIL = -1.0
_BIG = 1.0e6
_XTOL = 1.0e-12
_RTOL = 4.0 * np.finfo(float).eps


# -- requirements ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Requirements:
    """Frequency-domain requirements on every frozen loop of a set (``None``: not required).

    Parameters
    ----------
    pm_min_deg : float, optional
        Phase reserve >= this, in (0, 180) degrees (see the module docstring).
    gm_min_db : float, optional
        Gain reserve (two-sided, see the module docstring) >= this, > 0 dB.
    rho_max : float, optional
        Small-gain index ρ <= this, in (0, 1]: ρ < 1 is the certificate (spec section 6), so
        1 means strictly below 1; a smaller bound keeps a reserve.
    ms_max : float, optional
        Peak sensitivity Ms <= this, > 1 (Ms >= 1 for every strictly proper loop).
    delay_margin_min_s : float, optional
        Delay margin >= this, > 0 s.

    Closed-loop stability of every frozen loop is always required.
    """

    pm_min_deg: float | None = None
    gm_min_db: float | None = None
    rho_max: float | None = None
    ms_max: float | None = None
    delay_margin_min_s: float | None = None

    def __post_init__(self):
        for requirement in FROZEN_REQUIREMENTS.values():
            value = getattr(self, requirement.key)
            if value is not None:
                object.__setattr__(self, requirement.key, requirement.checked(value, where=""))

    @property
    def active(self) -> tuple[str, ...]:
        """Names of the requirements set (stability, always required, not included)."""
        return tuple(name for name, r in _REQUIREMENT_SPEC.items()
                     if getattr(self, r.key) is not None)

    def bound(self, name: str) -> float | None:
        return getattr(self, _REQUIREMENT_SPEC[name].key)

    def to_dict(self) -> dict:
        return {r.key: getattr(self, r.key) for r in _REQUIREMENT_SPEC.values()}


# -- fast batched frozen loops --------------------------------------------------------------
class _Evaluator:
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
            # reserves: 0 where the closed loop is not stable (Ms: inf, no reserve either)
            out.update(
                phase_reserve_deg=m.phase_reserve_deg, gain_reserve_db=m.gain_reserve_db,
                delay_margin_s=m.delay_margin_s,
                peak_sensitivity=np.where(stable, m.peak_sensitivity, math.inf),
                disk_margin=m.disk_margin, closed_loop_stable=stable)
        if need_rho:
            # inf where the nominal loop is not stable (no certificate)
            out["small_gain_index"] = np.asarray(small_gain_indices(self.loop, theta), dtype=float)
        return out


def _slack(name: str, requirements: Requirements, figures: dict) -> np.ndarray:
    """Signed slack of one requirement per row (>= 0: met); failing rows get −∞."""
    if name == "stability":
        return np.where(figures["closed_loop_stable"], figures["disk_margin"], -math.inf)
    requirement = _REQUIREMENT_SPEC[name]
    slack = requirement.slack(figures[requirement.figure], requirements.bound(name))
    if name == "small_gain_index":
        return np.where(np.isfinite(figures["small_gain_index"]), slack, -math.inf)
    return np.where(figures["closed_loop_stable"], slack, -math.inf)


def _needed(name: str) -> set:
    return {"small_gain_index"} if name == "small_gain_index" else {"phase_reserve_deg"}


# -- frozen family --------------------------------------------------------------------------
@dataclass(frozen=True)
class FamilyWorstCase:
    """The worst value of one frozen-loop figure over a parameter set Ω and a θ̄ where it
    occurs (an entry of :attr:`FamilyCertificate.worst`).

    ``refined`` says whether the local optimization moved the point off the grid.
    """

    figure: str
    sense: str
    value: float
    theta: tuple[float, ...]
    refined: bool = False

    def to_dict(self) -> dict:
        return {"figure": self.figure, "sense": self.sense, "value": self.value,
                "theta": list(self.theta), "refined": self.refined}


@dataclass(frozen=True)
class FamilyCertificate:
    """The frozen loops over a parameter set Ω, reduced to their worst figures.

    Attributes
    ----------
    parameter_names : tuple of str
    kind : str
        ``"box"`` (Ω = [lower, upper]) or ``"points"`` (a given set of rows θ̄).
    lower, upper : tuple of float or None
        The box (None for points).
    grid_per_axis : int or None
        Grid points per free axis of a box.
    evaluated : int
        Frozen loops of the batched call (the refinement evaluates more, one at a time).
    skipped : int
        Rows of ``points`` left out because they were not finite (a diverged run).
    worst : dict of str to FamilyWorstCase
        One entry per figure of :data:`FIGURES` (zero-reserve convention for unstable
        members, see the module docstring).
    any_unstable : bool
        Some frozen loop of Ω is closed-loop unstable.
    unstable_count : int
        How many of the evaluated frozen loops are.
    unstable_example : tuple of float or None
        One θ̄ with an unstable frozen loop.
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
        rounding, relative 1e-9, on its bound; ρ < 1 strictly for a bound of 1.)"""
        out = {"stability": not self.any_unstable}
        for name in requirements.active:
            requirement = _REQUIREMENT_SPEC[name]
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


def _check_loop(loop) -> None:
    if not isinstance(loop, AdaptiveLoop):
        raise invalid_type("loop", "a raclab.loops.AdaptiveLoop", loop)


def _bounds_vector(name: str, value, q: int) -> np.ndarray:
    try:
        array = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise invalid_type(name, f"{q} real numbers (one per parameter)", value) from None
    if array.shape == (1,) and q > 1:
        array = np.full(q, array[0])
    if array.shape != (q,) or not np.all(np.isfinite(array)):
        raise invalid_value(name, f"{q} finite numbers (one per parameter)", value)
    return array


def frozen_family(loop: AdaptiveLoop, lower=None, upper=None, *, grid: int = 33, points=None,
                  refine: bool = True, max_loops: int = MAX_LOOPS,
                  _evaluator: _Evaluator | None = None) -> FamilyCertificate:
    """Worst frozen figures of ``loop`` over a parameter set Ω.

    Parameters
    ----------
    loop : AdaptiveLoop
    lower, upper : array_like
        The box Ω = [lower, upper], one bound per parameter (``loop.parameter_names``
        order); an equal pair fixes that parameter.
    grid : int
        Points per free axis, corners included (default 33). Lowered so that the grid
        stays within ``max_loops`` loops (never below 2: the corners are always evaluated).
    points : array_like, optional
        Instead of a box: rows θ̄ (shape (n, q)), e.g. a simulated trajectory
        ``result.theta_hat[i]``; rows that are not finite are skipped. No refinement.
    refine : bool
        Box only: refine the worst grid point of each figure by bounded local optimization
        (Brent's method on one free axis, Nelder–Mead on several) on the exact figure of a
        single frozen loop, within the neighbouring grid cells. The refined worst is kept
        only when it is worse than the grid's.
    max_loops : int
        Cap on the batched grid.

    Returns
    -------
    FamilyCertificate
    """
    _check_loop(loop)
    q = loop.parameter_count
    names = tuple(loop.parameter_names)
    evaluator = _evaluator or _Evaluator(loop)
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
        lo = _bounds_vector("lower", lower, q)
        hi = _bounds_vector("upper", upper, q)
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
        keyed = np.where(np.isnan(values), -np.inf if sense == "max" else np.inf, values)
        i = int(np.argmin(keyed) if sense == "min" else np.argmax(keyed))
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


# -- projection design, one parameter -------------------------------------------------------
@dataclass(frozen=True)
class RequirementCheck:
    """One requirement at the designed bound.

    Attributes
    ----------
    name : str
        One of :data:`REQUIREMENTS`.
    figure : str
        The figure it bounds (``closed_loop_stable`` for stability).
    sense : str
        ``"min"`` (figure >= requirement), ``"max"`` (figure <= requirement) or
        ``"stable"``.
    requirement : float or None
        The bound (None for stability).
    value : float or bool
        The reserve figure of the frozen loop at the designed bound.
    slack : float or None
        value − requirement for "min", requirement − value for "max" (>= 0: met).
    worst_over_set : float or bool
        The worst of the figure over the designed set (stability: every member stable).
    first_failure : float or None
        Smallest parameter value (scale, for a box) at which this requirement alone fails;
        None if it does not fail within the search range.
    met : bool
        Met over the whole designed set (to rounding, relative 1e-9).
    """

    name: str
    figure: str
    sense: str
    requirement: float | None
    value: float | bool
    slack: float | None
    worst_over_set: float | bool
    first_failure: float | None
    met: bool

    def to_dict(self) -> dict:
        return dict(self.__dict__)


_REASONS = {
    "phase_margin": "the phase lag of the neglected dynamics grows with frequency, and a larger "
                    "gain moves the crossover up until the phase margin falls to its minimum",
    "gain_margin": "the loop gain grows with the parameter, so the factor left before the Nyquist "
                   "curve reaches -1 shrinks to the required gain margin",
    "small_gain_index": "a larger gain raises |T0| near the neglected dynamics, where |Dm| is no "
                        "longer small, until sup|T0 Dm| reaches its bound (spec section 6)",
    "peak_sensitivity": "the Nyquist curve approaches -1 until sup|S| reaches its bound",
    "delay_margin": "the crossover frequency rises and the phase margin falls, so the delay "
                    "PM/wc the loop tolerates shrinks to its minimum",
    "stability": "the frozen loop loses closed-loop stability before any margin requirement "
                 "fails",
    "search_max": "no requirement fails within the search range: the bound is the search limit, "
                  "not a robustness limit",
}


@dataclass(frozen=True)
class ProjectionDesign:
    """The largest projection bound k_max of one parameter (spec section 8, Problem 5).

    Every frozen loop with the parameter in [k_min, k_max] (the others at
    ``other_parameters``) meets every requirement; at k_max the ``binding`` requirement
    is on its bound. ``family`` is the frozen family over the designed set.
    """

    parameter: str
    parameter_index: int
    k_min: float
    k_max: float
    binding: str
    search_max: float
    other_parameters: dict
    requirements: dict
    ideal: tuple[float, ...] | None
    contains_ideal: bool | None
    family: FamilyCertificate = field(repr=False)
    samples: int = 4001

    def explanation(self) -> str:
        """What binds and why, in a few sentences."""
        check = self.requirements.get(self.binding)
        lines = []
        if self.binding == "search_max":
            lines.append(f"k_max = {self.k_max:.6g} = search_max: {_REASONS['search_max']}.")
        else:
            at = (f"at {self.parameter} = {self.k_max:.6g} the frozen loop reaches "
                  f"{_LABELS[self.binding]} = {_fmt(check.requirement)}"
                  if check.requirement is not None else
                  f"beyond {self.parameter} = {self.k_max:.6g} the frozen loop is unstable")
            lines.append(f"The {_LABELS[self.binding]} requirement binds: {at}; "
                         f"{_REASONS[self.binding]}.")
        others = [f"{_LABELS[c.name]} at {c.first_failure:.6g}" for c in self.requirements.values()
                  if c.name != self.binding and c.first_failure is not None]
        if others:
            lines.append("The other requirements would first fail at " + ", ".join(others) + ".")
        failed = [_LABELS[c.name] for c in self.requirements.values() if not c.met]
        if failed:
            lines.append(f"WARNING: the family check over [{self.k_min:.6g}, {self.k_max:.6g}] "
                         f"still finds a violation of {', '.join(failed)}.")
        else:
            lines.append(f"Every frozen loop with {self.parameter} in [{self.k_min:.6g}, "
                         f"{self.k_max:.6g}] meets all requirements.")
        if self.contains_ideal is not None:
            ideal = ", ".join(f"{v:.6g}" for v in self.ideal)
            lines.append(f"The ideal gain(s) {ideal} {'lie inside' if self.contains_ideal else 'lie OUTSIDE'} "
                         "the set" + ("." if self.contains_ideal else
                                      ": the projection would exclude the matching gain."))
        lines.append("Projection bounds are therefore control-design quantities, not merely "
                     "numerical safeguards; the Lyapunov argument still carries the time-varying "
                     "loop.")
        return " ".join(lines)

    def to_dict(self) -> dict:
        return {
            "parameter": self.parameter, "parameter_index": self.parameter_index,
            "k_min": self.k_min, "k_max": self.k_max, "binding": self.binding,
            "search_max": self.search_max, "samples": self.samples,
            "other_parameters": dict(self.other_parameters),
            "requirements": {name: check.to_dict() for name, check in self.requirements.items()},
            "ideal": None if self.ideal is None else list(self.ideal),
            "contains_ideal": self.contains_ideal,
            "family": self.family.to_dict(),
            "explanation": self.explanation(),
        }


def _fmt(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _parameter_index(loop: AdaptiveLoop, parameter) -> int:
    names = list(loop.parameter_names)
    if isinstance(parameter, numbers.Integral) and not isinstance(parameter, bool):
        if not 0 <= parameter < len(names):
            raise invalid_value("parameter", f"an index in [0, {len(names)})", parameter)
        return int(parameter)
    if isinstance(parameter, str):
        if parameter in names:
            return names.index(parameter)
        # "k" for the scalar state-feedback gain "K[0]" (the spec's k̂)
        aliases = [i for i, n in enumerate(names) if n.lower().removesuffix("[0]") == parameter.lower()]
        if len(aliases) == 1 and f"{parameter.upper()}[1]" not in names:
            return aliases[0]
        raise invalid_value("parameter", f"one of {', '.join(names)} (or an index)", parameter)
    raise invalid_type("parameter", "a parameter name or index", parameter)


def _theta_template(loop: AdaptiveLoop, other_parameters) -> np.ndarray:
    q = loop.parameter_count
    names = list(loop.parameter_names)
    theta = np.array(loop.theta0, dtype=float)
    if other_parameters is None:
        return theta
    if isinstance(other_parameters, dict):
        for name, value in other_parameters.items():
            if name not in names:
                raise invalid_value("other_parameters", f"names among {', '.join(names)}", name)
            theta[names.index(name)] = real_number(f"other_parameters[{name!r}]", value)
        return theta
    return _bounds_vector("other_parameters", other_parameters, q)



def _infeasible_at_start(req: str, requirements: Requirements, figures: dict, where: str):
    """The error for a requirement the first frozen loop (row 0) already fails."""
    if req == "stability":
        return invalid_value("k_min" if "k_min" in where else "nominal",
                             f"a start whose frozen loop is closed-loop stable ({where} is not)",
                             where.rsplit("= ", 1)[-1])
    requirement = _REQUIREMENT_SPEC[req]
    value = figures[requirement.figure][0]
    stable = math.isfinite(value) if req == "small_gain_index" else figures["closed_loop_stable"][0]
    there = f"{float(value):.6g} {requirement.unit}".rstrip() if stable else "an unstable loop"
    return invalid_value(requirement.key, f"a bound the frozen loop at {where} meets "
                         f"({_LABELS[req]} there: {there}; no admissible set otherwise)",
                         requirements.bound(req))


def _violating_theta(family: FamilyCertificate, req: str, requirements: Requirements):
    """A θ̄ of the family where requirement ``req`` fails (its worst point)."""
    if req == "stability":
        return family.unstable_example
    return family.worst[_REQUIREMENT_SPEC[req].figure].theta


def _first_failure(scalar, ks, slack) -> float | None:
    """The first k of the sample where ``slack`` < 0, located by Brent's method.

    Returns None when the whole sample passes (the caller has checked ``slack[0]``).
    """
    failing = np.flatnonzero(slack < 0.0)
    if failing.size == 0:
        return None
    i = int(failing[0])
    a, b = float(ks[i - 1]), float(ks[i])
    fa = scalar(a)
    if fa == 0.0:
        return a
    if fa < 0.0:  # rounding between batched and single evaluation: the sample point fails
        return a
    root = optimize.brentq(scalar, a, b, xtol=_XTOL, rtol=_RTOL, maxiter=500)
    # keep the bound on the feasible side (Brent returns a point within xtol of the root)
    step = 2.0 * (_XTOL + _RTOL * abs(root))
    while root > a and scalar(root) < 0.0:
        root = max(a, root - step)
        step *= 2.0
    return root


def design_projection(loop: AdaptiveLoop, *, parameter=0, k_min: float = 0.0,
                      pm_min_deg: float | None = None, gm_min_db: float | None = None,
                      rho_max: float | None = None, ms_max: float | None = None,
                      delay_margin_min_s: float | None = None, search_max: float = 100.0,
                      samples: int = 4001, other_parameters=None, ideal=None,
                      verify_grid: int = 513) -> ProjectionDesign:
    """Largest k_max such that every frozen loop with the parameter in [k_min, k_max] meets
    the requirements (definitions and method in the module docstring).

    Parameters
    ----------
    loop : AdaptiveLoop
    parameter : str or int
        The projected parameter: a name of ``loop.parameter_names`` (``"k"`` is accepted
        for a scalar state-feedback gain ``"K[0]"``) or its index.
    k_min : float
        Lower projection bound.
    pm_min_deg, gm_min_db, rho_max, ms_max, delay_margin_min_s : float, optional
        The requirements (:class:`Requirements`); at least one. Stability is always required.
    search_max : float
        Upper end of the search (> k_min). If nothing fails below it, k_max = search_max and
        ``binding`` is ``"search_max"``.
    samples : int
        Points of the dense batched sample of [k_min, search_max] that brackets each first
        failure (>= 3). A failure confined between two samples is caught by the family check.
    other_parameters : dict or array_like, optional
        Values of the other parameters (by name, or a full θ̄ whose ``parameter`` entry is
        ignored); default ``loop.theta0``.
    ideal : float or array_like, optional
        Plausible ideal value(s) of the parameter; ``contains_ideal`` says whether all lie
        in [k_min, k_max] (spec Problem 5).
    verify_grid : int
        Grid of the family check over the designed set.

    Returns
    -------
    ProjectionDesign

    Raises
    ------
    InvalidValueError
        Bad input, or the frozen loop at k_min already fails a requirement (no admissible
        set exists).
    """
    _check_loop(loop)
    index = _parameter_index(loop, parameter)
    name = loop.parameter_names[index]
    requirements = Requirements(pm_min_deg, gm_min_db, rho_max, ms_max, delay_margin_min_s)
    if not requirements.active:
        raise invalid_value("requirements", "at least one of pm_min_deg, gm_min_db, rho_max, "
                            "ms_max, delay_margin_min_s", "none")
    k_min = real_number("k_min", k_min)
    search_max = real_number("search_max", search_max, lambda v: v > k_min,
                       f"a number > k_min = {k_min:g}")
    samples = integer("samples", samples, 3, "an integer >= 3")
    ideal_values = None
    if ideal is not None:
        ideal_values = tuple(np.atleast_1d(numeric_array("ideal", ideal)).ravel().tolist())
    template = _theta_template(loop, other_parameters)
    evaluator = _Evaluator(loop)
    names = list(REQUIREMENTS)
    active = [n for n in names if n == "stability" or n in requirements.active]

    def stack(ks):
        theta = np.tile(template, (np.size(ks), 1))
        theta[:, index] = ks
        return theta

    def scalar_for(req):
        def f(k):
            value = float(_slack(req, requirements, evaluator.figures(stack([k])))[0])
            if math.isinf(value) and value < 0:
                return _FAIL
            return float(np.clip(value, -_BIG, _BIG))
        return f

    try:  # the ends of the search, before anything else: can their frozen loops be analysed?
        evaluator.figures(stack([k_min, search_max]))
    except InvalidValueError as error:
        raise invalid_value("search_max", "a search range whose frozen loops double precision "
                            f"can analyse ({str(error).split(': ', 1)[-1][:120]}...)",
                            search_max) from None
    first: dict = {}
    upper = search_max
    for _round in range(8):
        ks = np.linspace(k_min, upper, samples)
        figures = evaluator.figures(stack(ks))
        found = {}
        for req in active:
            slack = _slack(req, requirements, figures)
            if slack[0] < 0.0:
                raise _infeasible_at_start(req, requirements, figures, f"{name} = k_min = {k_min:g}")
            found[req] = _first_failure(scalar_for(req), ks, slack)
        # a failure found in an earlier, wider search still describes that requirement
        first = {req: found[req] if found[req] is not None else first.get(req) for req in active}
        candidates = {req: k for req, k in found.items() if k is not None}
        if candidates:
            k_max = min(candidates.values())
            # ties within rounding: the earlier (more informative) requirement binds
            binding = next(req for req in names if req in candidates
                           and candidates[req] <= k_max + 1e-9 * max(1.0, abs(k_max)))
        else:
            binding, k_max = "search_max", upper
        lo, hi = template.copy(), template.copy()
        lo[index], hi[index] = k_min, k_max
        family = frozen_family(loop, lo, hi, grid=verify_grid, _evaluator=evaluator)
        met = family.meets(requirements)
        violated = [req for req, ok in met.items() if not ok]
        if not violated:
            break
        # a violation inside [k_min, k_max] that the sample stepped over: search below it
        new_upper = min(_violating_theta(family, req, requirements)[index] for req in violated)
        if not k_min < new_upper < upper:
            break
        upper = new_upper

    at_max = evaluator.figures(stack([k_max]))
    checks = {}
    for req in active:
        if req == "stability":
            value = bool(at_max["closed_loop_stable"][0])
            checks[req] = RequirementCheck(req, "closed_loop_stable", "stable", None, value, None,
                                           not family.any_unstable, first.get(req), met["stability"])
            continue
        requirement = _REQUIREMENT_SPEC[req]
        bound = requirements.bound(req)
        value = float(at_max[requirement.figure][0])
        worst = family.worst[requirement.figure].value
        slack = value - bound if requirement.sense == "min" else bound - value
        checks[req] = RequirementCheck(req, requirement.figure, requirement.sense, bound, value,
                                       slack, worst, first.get(req), met[req])
    contains = None
    if ideal_values is not None:
        contains = all(k_min <= v <= k_max for v in ideal_values)
    others = {n: float(template[i]) for i, n in enumerate(loop.parameter_names) if i != index}
    return ProjectionDesign(
        parameter=name, parameter_index=index, k_min=k_min, k_max=float(k_max), binding=binding,
        search_max=search_max, other_parameters=others, requirements=checks, ideal=ideal_values,
        contains_ideal=contains, family=family, samples=int(samples))


# -- projection design, a box of several parameters -----------------------------------------
@dataclass(frozen=True)
class BoxDesign:
    """The largest box nominal ± scale·scales whose frozen family meets the requirements.

    ``binding`` is the requirement the family fails just beyond ``scale`` (or
    ``"search_max"``); ``requirements`` holds the checks of the family at ``scale``
    (``first_failure`` is the scale of the smallest failing box found, for the binding one).
    """

    parameter_names: tuple[str, ...]
    nominal: tuple[float, ...]
    scales: tuple[float, ...]
    scale: float
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    binding: str
    search_max: float
    requirements: dict
    family: FamilyCertificate = field(repr=False)

    def to_dict(self) -> dict:
        return {
            "parameter_names": list(self.parameter_names), "nominal": list(self.nominal),
            "scales": list(self.scales), "scale": self.scale, "lower": list(self.lower),
            "upper": list(self.upper), "binding": self.binding, "search_max": self.search_max,
            "requirements": {n: c.to_dict() for n, c in self.requirements.items()},
            "family": self.family.to_dict(),
        }


def design_projection_box(loop: AdaptiveLoop, nominal, scales, *, pm_min_deg=None,
                          gm_min_db=None, rho_max=None, ms_max=None, delay_margin_min_s=None,
                          search_max: float = 100.0, rtol: float = 1e-6, grid: int = 17,
                          refine: bool = True) -> BoxDesign:
    """Largest s such that the frozen family over the box nominal ± s·scales meets every
    requirement, by bisection on s to relative tolerance ``rtol``.

    The boxes are nested (a larger s contains every smaller box), so "the family meets the
    requirements" is monotone in s and bisection is valid, up to the resolution of the
    family check (a grid of ``grid`` points per free axis, corners included, then local
    refinement; see :func:`frozen_family`). A zero entry of ``scales`` keeps that
    parameter at its nominal value.

    Raises
    ------
    InvalidValueError
        Bad input, or the nominal frozen loop already fails a requirement.
    """
    _check_loop(loop)
    q = loop.parameter_count
    names = tuple(loop.parameter_names)
    requirements = Requirements(pm_min_deg, gm_min_db, rho_max, ms_max, delay_margin_min_s)
    if not requirements.active:
        raise invalid_value("requirements", "at least one of pm_min_deg, gm_min_db, rho_max, "
                            "ms_max, delay_margin_min_s", "none")
    nominal = _bounds_vector("nominal", nominal, q)
    scales = _bounds_vector("scales", scales, q)
    if np.any(scales < 0) or not np.any(scales > 0):
        raise invalid_value("scales", "half-widths >= 0, at least one > 0", scales.tolist())
    search_max = real_number("search_max", search_max, lambda v: v > 0, "a number > 0")
    rtol = real_number("rtol", rtol, lambda v: 0 < v < 0.5, "a tolerance in (0, 0.5)")
    evaluator = _Evaluator(loop)

    def family_at(s):
        return frozen_family(loop, nominal - s * scales, nominal + s * scales, grid=grid,
                             refine=refine, _evaluator=evaluator)

    def failing(fam):
        met = fam.meets(requirements)
        return [r for r in REQUIREMENTS if r in met and not met[r]]

    start = family_at(0.0)
    if failing(start):
        raise _infeasible_at_start(failing(start)[0], requirements,
                                   evaluator.figures(nominal[None, :]), "the nominal θ̄")
    top = family_at(search_max)
    if not failing(top):
        lo, best, binding, first = search_max, top, "search_max", None
    else:
        lo, hi, best, hi_family = 0.0, search_max, start, top
        while hi - lo > rtol * hi:
            mid = 0.5 * (lo + hi)
            fam = family_at(mid)
            if failing(fam):
                hi, hi_family = mid, fam
            else:
                lo, best = mid, fam
        binding, first = failing(hi_family)[0], hi
    met = best.meets(requirements)
    checks = {}
    for req in REQUIREMENTS:
        if req not in met:
            continue
        if req == "stability":
            checks[req] = RequirementCheck(req, "closed_loop_stable", "stable", None,
                                           not best.any_unstable, None, not best.any_unstable,
                                           first if binding == req else None, met[req])
            continue
        requirement = _REQUIREMENT_SPEC[req]
        bound = requirements.bound(req)
        worst = best.worst[requirement.figure].value
        slack = worst - bound if requirement.sense == "min" else bound - worst
        checks[req] = RequirementCheck(req, requirement.figure, requirement.sense, bound, worst,
                                       slack, worst, first if binding == req else None, met[req])
    return BoxDesign(
        parameter_names=names, nominal=tuple(nominal.tolist()), scales=tuple(scales.tolist()),
        scale=float(lo), lower=tuple((nominal - lo * scales).tolist()),
        upper=tuple((nominal + lo * scales).tolist()), binding=binding, search_max=search_max,
        requirements=checks, family=best)
