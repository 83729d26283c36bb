"""Steps E–I of the workflow: the projected set Ω, the frozen family over it (margins,
sensitivity and small-gain index of every frozen loop in Ω), and the redesign the flowchart
prescribes when the family fails ("tighten projection"), with the bounds
:mod:`raclab.design` finds."""

from __future__ import annotations

import math

import numpy as np

from ..design import design_projection, design_projection_box, frozen_family
from ..errors import RaclabError
from ..requirements import REGISTRY
from ._context import ROW_NAMES, Context
from .verdict import Criterion


# -- E. projected set ------------------------------------------------------------------------
_NO_PROJECTION_HINT = ("add a projection set chosen from the margin requirements "
                       "(raclab design projection)")


def projected_set_row(ctx: Context) -> Criterion:
    step = "E. projected set"
    requirement = "bounded on the loop parameters; contains θ*"
    if ctx.omega is None:
        hint = _NO_PROJECTION_HINT + _projection_suggestion(ctx)
        return Criterion("projected set", "none", requirement, False, hint,
                         "no box or ball projection", step)
    lower, upper = ctx.omega.lower, ctx.omega.upper
    text = ", ".join(f"{ctx.names[i]} in [{lower[i]:g}, {upper[i]:g}]" for i in range(ctx.q))
    unbounded = [ctx.names[j] for j in ctx.relevant
                 if not (math.isfinite(lower[j]) and math.isfinite(upper[j]))]
    if unbounded:
        hint = (f"give {', '.join(unbounded)} finite bounds chosen from the margin requirements "
                "(raclab design projection)" + _projection_suggestion(ctx))
        return Criterion("projected set", text, requirement, False, hint,
                         f"{', '.join(unbounded)} unbounded", step)
    notes = [ctx.omega.note] if ctx.omega.note else []
    if ctx.ideal is not None:
        outside = [i for i in range(ctx.q)
                   if not lower[i] <= ctx.ideal[i] <= upper[i]]
        ideal = ", ".join(f"{ctx.names[i]} = {ctx.ideal[i]:.4g}" for i in range(ctx.q))
        if outside:
            miss = ", ".join(f"{ctx.names[i]} = {ctx.ideal[i]:.4g} outside "
                             f"[{lower[i]:g}, {upper[i]:g}]" for i in outside)
            return Criterion("projected set", text, requirement, False,
                             f"widen the projection to contain the ideal gains ({miss}), or "
                             "redesign the reference model so that they fit the robust set "
                             "(spec Problem 5)", f"θ*: {ideal}", step)
        notes.insert(0, f"contains θ*: {ideal}")
    else:
        notes.insert(0, ctx.ideal_note)
    return Criterion("projected set", text, requirement, True, None,
                     "; ".join(n for n in notes if n), step)


def _projection_suggestion(ctx: Context) -> str:
    """For one state-feedback gain: the k_max design_projection finds from θ̂(0) upward."""
    if ctx.loop.controller.kind != "state" or len(ctx.relevant) != 1:
        return ""
    j = ctx.relevant[0]
    start = float(ctx.loop.theta0[j])
    try:
        design = design_projection(ctx.loop, parameter=j, k_min=start,
                                   other_parameters=np.array(ctx.loop.theta0),
                                   **_design_requirements(ctx.reqs))
    except RaclabError:
        return ""
    if design.binding == "search_max":
        return ""
    return (f", e.g. {ctx.names[j]} in [{start:g}, {_floor(design.k_max)}] (k_max = "
            f"{_floor(design.k_max)}, binding: {design.binding})")


# -- F-I. frozen family over Ω, and the redesign ---------------------------------------------
def _design_requirements(reqs: dict) -> dict:
    """The frozen-loop requirements, as design's keyword arguments."""
    return {key: value for key, value in reqs.items() if REGISTRY[key].frozen}


def _floor(value: float, digits: int = 4) -> str:
    """``value`` rounded down to ``digits`` significant digits (a bound stays feasible)."""
    if value == 0 or not math.isfinite(value):
        return f"{value:g}"
    decimals = digits - 1 - math.floor(math.log10(abs(value)))
    factor = 10.0 ** decimals
    floored = math.floor(value * factor * (1 + 1e-15)) / factor
    return f"{floored:.{max(decimals, 0)}f}"


def _ceil(value: float, digits: int = 4) -> str:
    """``value`` rounded up to ``digits`` significant digits (a lower bound stays feasible)."""
    return "-" + _floor(-value, digits) if value < 0 else _ceil_positive(value, digits)


def _ceil_positive(value: float, digits: int) -> str:
    if value == 0 or not math.isfinite(value):
        return f"{value:g}"
    decimals = digits - 1 - math.floor(math.log10(abs(value)))
    factor = 10.0 ** decimals
    ceiled = math.ceil(value * factor * (1 - 1e-15)) / factor
    return f"{ceiled:.{max(decimals, 0)}f}"


def _ceil_value(value: float) -> float:
    return float(_ceil(value))


def _family_checks(ctx: Context, family) -> list:
    """(requirement, row name, worst value, θ̄ where, requirement text, met) per requirement:
    each frozen-loop requirement against the worst reserve over Ω."""
    out = [("stability", "family: frozen loops unstable", family.unstable_count,
            family.unstable_example, "0 (every frozen loop stable)", not family.any_unstable)]
    for key, bound in ctx.reqs.items():
        requirement = REGISTRY[key]
        if not requirement.frozen:
            continue
        worst = family.worst[requirement.figure]
        out.append((requirement.name, f"family: worst {ROW_NAMES[key]}", worst.value,
                    worst.theta, requirement.text(bound), requirement.met(worst.value, bound)))
    return out


def family_rows(ctx: Context):
    step = "F-H. frozen family over Ω"
    omega = ctx.omega
    bounded = omega is not None and all(
        math.isfinite(omega.lower[j]) and math.isfinite(omega.upper[j]) for j in ctx.relevant)
    if not bounded:
        return [Criterion("family: frozen loops over Ω", None, "a bounded Ω", False,
                          "define a bounded projected set first (see 'projected set')",
                          "", step)], None
    lo, hi = ctx.family_box()
    family = frozen_family(ctx.loop, lo, hi)
    checks = _family_checks(ctx, family)
    hint = None
    if not all(ok for *_, ok in checks):
        hint = _tighten_hint(ctx, lo, hi, family)
    rows = []
    for requirement, name, value, theta, text, ok in checks:
        where = f"at {ctx.theta_text(theta)}" if ctx.relevant and theta is not None else ""
        if requirement == "stability":
            where = f"of {family.evaluated}" + (f"; e.g. {where}" if not ok else "")
        rows.append(Criterion(name, value, text, ok, None if ok else hint, where, step))
    return rows, family


def _point_failures(ctx: Context, theta) -> list:
    """The requirements the frozen loop at θ̄ fails (empty: it meets them all)."""
    family = frozen_family(ctx.loop, points=np.asarray(theta, dtype=float)[None, :])
    return [requirement for requirement, *_, ok in _family_checks(ctx, family) if not ok]


def _raise_lower_bound(ctx: Context, j: int, theta, lower: float, anchor: float):
    """Smallest k_min (to 1e-9 relative) with the frozen loop at k_min passing, bisecting from
    a failing ``lower`` toward a passing ``anchor``; and what fails just below it."""
    def at(k):
        point = np.array(theta, dtype=float)
        point[j] = k
        return _point_failures(ctx, point)

    bad, good = lower, anchor
    failing = at(bad)
    while abs(good - bad) > 1e-9 * max(1.0, abs(good)):
        mid = 0.5 * (bad + good)
        failures = at(mid)
        if failures:
            bad, failing = mid, failures
        else:
            good = mid
    return good, failing[0] if failing else "stability"


def _tighten_hint(ctx: Context, lo, hi, family) -> str:
    """The flowchart's 'tighten projection', with the bounds design_projection finds."""
    kwargs = _design_requirements(ctx.reqs)
    if len(ctx.relevant) == 1:
        j = ctx.relevant[0]
        name = ctx.names[j]
        ideal = None if ctx.ideal is None else float(ctx.ideal[j])
        k_min, lower_binding = float(lo[j]), None
        if _point_failures(ctx, lo):
            # the lower end fails (e.g. k_y of output feedback): raise it toward a passing anchor
            candidates = [float(np.clip(ctx.loop.theta0[j], lo[j], hi[j])), float(hi[j])]
            if ideal is not None and lo[j] <= ideal <= hi[j]:
                candidates.insert(0, ideal)
            anchor = None
            for value in candidates:
                point = np.array(lo, dtype=float)
                point[j] = value
                if not _point_failures(ctx, point):
                    anchor = value
                    break
            if anchor is None:
                return (f"no frozen loop of Ω passes (tried {name} = "
                        f"{', '.join(f'{c:.4g}' for c in candidates)}): redesign the baseline loop "
                        "(reference model, actuator) or relax the requirements")
            k_min, lower_binding = _raise_lower_bound(ctx, j, lo, float(lo[j]), anchor)
            k_min = _ceil_value(k_min)
        if k_min >= hi[j]:
            return (f"tighten projection to {name} = {k_min:.4g} ({lower_binding} fails below it)")
        try:
            design = design_projection(ctx.loop, parameter=j, k_min=k_min,
                                       search_max=float(hi[j]), other_parameters=lo,
                                       ideal=ideal, **kwargs)
        except RaclabError:
            return (f"the frozen loop already fails at the lower bound {name} = {k_min:.4g}: raise "
                    "that bound, or redesign the baseline loop (reference model, actuator) or "
                    "relax the requirements")
        parts = []
        if lower_binding is not None:
            parts.append(f"k_min = {_ceil(k_min)} (binding: {lower_binding})")
        if design.binding != "search_max":
            parts.append(f"k_max = {_floor(design.k_max)} (binding: {design.binding})")
        k_hi = _floor(design.k_max) if design.binding != "search_max" else f"{hi[j]:g}"
        k_lo = _ceil(k_min) if lower_binding is not None else f"{k_min:g}"
        if not parts:
            return (f"tighten the projection of {name} away from its worst point "
                    f"({_worst_text(ctx, family)}), or redesign the baseline loop")
        text = (f"tighten projection to {' and '.join(parts)} for {name}: every frozen loop with "
                f"{name} in [{k_lo}, {k_hi}] meets the requirements")
        if design.contains_ideal is False:
            text += (f"; that set excludes the ideal {name} = {ideal:.4g}, so redesign the "
                     "baseline loop (slower reference model, faster actuator) instead")
        return text
    if not ctx.relevant:
        return "the frozen loop does not depend on θ̂: redesign the baseline loop"
    nominal, scales = 0.5 * (lo + hi), 0.5 * (hi - lo)
    try:
        design = design_projection_box(ctx.loop, nominal, scales, search_max=1.0, **kwargs)
    except RaclabError:
        return ("even the centre of Ω fails: move the projection box, or redesign the baseline "
                "loop (reference model, actuator) or relax the requirements")
    box = ", ".join(f"{ctx.names[i]} in [{design.lower[i]:.4g}, {design.upper[i]:.4g}]"
                    for i in ctx.relevant)
    return (f"tighten projection: shrink Ω about its centre to scale {design.scale:.3g} ({box}; "
            f"binding: {design.binding})")


def _worst_text(ctx, family) -> str:
    return ctx.theta_text(family.worst["small_gain_index"].theta)

