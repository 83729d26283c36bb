"""Frozen families over a parameter set Ω and projection-bound design (spec sections 6, 8,
17 and Problem 5).

This package owns two questions about the frozen loops L(s; θ̄) = P(s)·C(s; θ̄) (true plant,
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

Definitions (the docstrings of its modules rely on them):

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

One module a concept: :mod:`.frozen_requirements` (what every frozen loop must meet),
:mod:`.family` (the worst frozen figures over Ω), :mod:`.projection` and :mod:`.box` (the
two designs) and :mod:`.results` (what a design found, and its explanation). Every public
name is importable from ``raclab.design`` itself.
"""

from .box import design_projection_box
from .family import FIGURES, MAX_LOOPS, FamilyCertificate, FamilyWorstCase, frozen_family
from .projection import design_projection
from .frozen_requirements import REQUIREMENTS, Requirements
from .results import BoxDesign, ProjectionDesign, RequirementCheck

__all__ = [
    "FIGURES", "REQUIREMENTS", "Requirements", "FamilyWorstCase", "FamilyCertificate",
    "RequirementCheck", "ProjectionDesign", "BoxDesign", "frozen_family", "design_projection",
    "design_projection_box", "MAX_LOOPS",
]
