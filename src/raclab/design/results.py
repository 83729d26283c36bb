"""What a projection design found, and the text that explains it.

:class:`RequirementCheck` (one requirement at the designed bound), :class:`ProjectionDesign`
(one parameter, with :meth:`ProjectionDesign.explanation`) and :class:`BoxDesign` (a box of
several parameters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .._format import format_value
from .._values import ValueEquality
from .family import FamilyCertificate
from .frozen_requirements import LABELS

__all__ = ["RequirementCheck", "ProjectionDesign", "BoxDesign"]


@dataclass(frozen=True, eq=False)
class RequirementCheck(ValueEquality):
    """One requirement at the designed bound.

    Attributes
    ----------
    name : str
        One of :data:`REQUIREMENTS`.
    figure : str
        The figure it bounds, a key of :data:`FIGURES` (``closed_loop_stable`` for
        stability).
    sense : str
        ``"min"`` (figure >= requirement: a reserve), ``"max"`` (figure <= requirement)
        or ``"stable"``.
    requirement : float
        The bound, in the figure's unit; NaN for stability.
    value : float or bool
        The figure at the designed bound: of the frozen loop at k_max for one parameter,
        its worst over the box for a box. Reserves (phase and gain reserve, delay margin)
        are >= 0 and 0 for an unstable loop; Ms >= 1 is inf and ρ >= 0 is inf where the
        loop, respectively the nominal loop L0, is unstable. Stability: that frozen loop
        (for a box: every member) is stable.
    slack : float
        value − requirement for "min", requirement − value for "max", in the figure's
        unit: signed, >= 0 when met; NaN for stability.
    worst_over_set : float or bool
        The worst of the figure over the designed set (stability: every member stable).
    first_failure : float
        Smallest parameter value at which this requirement alone fails in the search (for
        a box: the scale of the smallest failing box found, for the binding requirement
        only); NaN when it does not fail within the search range.
    met : bool
        Met over the whole designed set (to rounding, relative 1e-9).
    """

    name: str
    figure: str
    sense: str
    requirement: float
    value: float | bool
    slack: float
    worst_over_set: float | bool
    first_failure: float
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


@dataclass(frozen=True, eq=False)
class ProjectionDesign(ValueEquality):
    """The largest projection bound k_max of one parameter (spec section 8, Problem 5).

    Every frozen loop with the parameter in [k_min, k_max] (the others at
    ``other_parameters``) meets every requirement; at k_max the ``binding`` requirement
    is on its bound. ``family`` is the frozen family over the designed set.

    Attributes
    ----------
    parameter : str
        The projected parameter's name, one of the loop's ``parameter_names``.
    parameter_index : int
        Its index in θ̄.
    k_min : float
        The lower projection bound.
    k_max : float
        The designed upper projection bound: the smallest first failure over the
        requirements, or ``search_max`` when none fails below it.
    binding : str
        The requirement that attains k_max, a name of :data:`REQUIREMENTS` (the earlier
        one on a tie), or ``"search_max"``.
    search_max : float
        The upper end of the search.
    other_parameters : dict of str to float
        The values of the other parameters, by name.
    requirements : dict of str to RequirementCheck
        One check per requirement given and ``"stability"``, in :data:`REQUIREMENTS`
        order.
    ideal : tuple of float
        The plausible ideal values given; only when some were.
    contains_ideal : bool
        Every ideal value lies in [k_min, k_max] (spec Problem 5); only when some were
        given.
    family : FamilyCertificate
        The frozen family over [k_min, k_max] (grid ``verify_grid``); a requirement it
        still finds violated has ``met`` False, and :meth:`explanation` warns.
    samples : int
        Points of the dense sample that bracketed the first failures.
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
                  f"{LABELS[self.binding]} = {format_value(check.requirement)}"
                  if not math.isnan(check.requirement) else
                  f"beyond {self.parameter} = {self.k_max:.6g} the frozen loop is unstable")
            lines.append(f"The {LABELS[self.binding]} requirement binds: {at}; "
                         f"{_REASONS[self.binding]}.")
        others = [f"{LABELS[c.name]} at {c.first_failure:.6g}" for c in self.requirements.values()
                  if c.name != self.binding and not math.isnan(c.first_failure)]
        if others:
            lines.append("The other requirements would first fail at " + ", ".join(others) + ".")
        failed = [LABELS[c.name] for c in self.requirements.values() if not c.met]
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


# -- projection design, a box of several parameters -----------------------------------------
@dataclass(frozen=True, eq=False)
class BoxDesign(ValueEquality):
    """The largest box nominal ± scale·scales whose frozen family meets the requirements.

    ``binding`` is the requirement the family fails just beyond ``scale`` (or
    ``"search_max"``); ``requirements`` holds the checks of the family at ``scale``
    (``first_failure`` is the scale of the smallest failing box found, for the binding one).

    Attributes
    ----------
    parameter_names : tuple of str
        The loop's parameter names, the order of every tuple here.
    nominal : tuple of float
        The centre of the box.
    scales : tuple of float
        Its half-width per unit of scale, per parameter (>= 0; 0 keeps a parameter at its
        nominal value).
    scale : float
        The largest s found (to the bisection's ``rtol``) whose box meets every
        requirement, >= 0; ``search_max`` when the box at ``search_max`` meets them.
    lower, upper : tuple of float
        The designed box, nominal − scale·scales and nominal + scale·scales.
    binding : str
        The requirement the smallest failing box found fails, a name of
        :data:`REQUIREMENTS` (the first in that order when it fails several), or
        ``"search_max"``.
    search_max : float
        The largest scale tried.
    requirements : dict of str to RequirementCheck
        One check per requirement given and ``"stability"``, in :data:`REQUIREMENTS`
        order, of the family at ``scale``.
    family : FamilyCertificate
        The frozen family over the designed box.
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
