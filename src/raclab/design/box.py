"""Projection design for a box of several parameters: the largest nominal ± s·scales whose
frozen family meets the requirements, by bisection on s."""

from __future__ import annotations

import numpy as np

from .._validate import real_number
from ..errors import invalid_value
from ..loops import AdaptiveLoop
from .family import FigureEvaluator, bounds_vector, check_loop, frozen_family
from .frozen_requirements import (REQUIREMENT_ENTRIES, REQUIREMENTS, Requirements,
                                  infeasible_at_start)
from .results import BoxDesign, RequirementCheck

__all__ = ["design_projection_box"]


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
    check_loop(loop)
    q = loop.parameter_count
    names = tuple(loop.parameter_names)
    requirements = Requirements(pm_min_deg, gm_min_db, rho_max, ms_max, delay_margin_min_s)
    if not requirements.active:
        raise invalid_value("requirements", "at least one of pm_min_deg, gm_min_db, rho_max, "
                            "ms_max, delay_margin_min_s", "none")
    nominal = bounds_vector("nominal", nominal, q)
    scales = bounds_vector("scales", scales, q)
    if np.any(scales < 0) or not np.any(scales > 0):
        raise invalid_value("scales", "half-widths >= 0, at least one > 0", scales.tolist())
    search_max = real_number("search_max", search_max, lambda v: v > 0, "a number > 0")
    rtol = real_number("rtol", rtol, lambda v: 0 < v < 0.5, "a tolerance in (0, 0.5)")
    evaluator = FigureEvaluator(loop)

    def family_at(s):
        return frozen_family(loop, nominal - s * scales, nominal + s * scales, grid=grid,
                             refine=refine, _evaluator=evaluator)

    def failing(fam):
        met = fam.meets(requirements)
        return [r for r in REQUIREMENTS if r in met and not met[r]]

    start = family_at(0.0)
    if failing(start):
        raise infeasible_at_start(failing(start)[0], requirements,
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
        requirement = REQUIREMENT_ENTRIES[req]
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
