"""matplotlib figures of raclab's results: what the numbers look like, never new numbers.

This package owns the drawing. Every function takes result objects (and, where a figure
needs it, the loop or transfer function they came from), an optional ``ax`` — one Axes, or
a sequence of Axes for a figure of several panels — and returns the matplotlib Figure.
Without ``ax`` a new :class:`matplotlib.figure.Figure` is made directly (no pyplot, no
window, no global state), so the functions work under any backend, Agg included.

The figures and what each is for:

==================================  =============================================================
:func:`time_response`               x, x_m, e and u against t, saturated intervals shaded
:func:`parameter_trajectories`      θ̂(t) with the projection bounds and the ideal values
:func:`frozen_margins`              PM, GM, delay margin, Ms and ρ of the frozen loop along a run
:func:`margin_family`               the same figures over a batch of frozen loops (any parameter)
:func:`mimo_frozen_margins`         a multi-input run's frozen MIMO figures along t: disk margin α,
                                    simultaneous PM, each channel's reserves, σ_max(S)
:func:`bode`                        |L| and ∠L at one θ̄, crossovers and margins annotated
:func:`nyquist`                     L(jω) with −1, the disk-margin disk and the Ms circle
:func:`small_gain`                  |T0·Wm| against ω with the line 1 (spec section 6), one θ̄ or a
                                    family over Ω
:func:`residual_set`                the section-7 residual set against the run's (‖e‖, ‖θ̃‖)
:func:`benchmark_summary`           the actuator-poles table, case by case
:func:`verdict_overview`            each numeric criterion of a verdict relative to its bound
:func:`sweep_scatter`               a sweep's metric against a swept parameter, diverged marked
:func:`sweep_heatmap`               the worst metric over each cell of two swept parameters
:func:`diverged_region`             where in two swept parameters runs diverge or freeze unstable
:func:`sweep_pareto`                RMS control against RMS error, worst frozen PM, Pareto front
:func:`singular_values`             σ_max and σ_min of a MIMO loop's S and T, exact peaks marked
:func:`loop_at_a_time_nyquist`      each channel's L_i (the others closed) with its PM crossover
                                    (:func:`delayed_loop_at_a_time_nyquist`: with input delays)
:func:`multiloop_disk_margin_plot`  the multiloop disk margin's bounds 1/μ(ω), its minimum marked
==================================  =============================================================

Frequency grids here are for drawing only: the numbers written on the figures (margins,
crossovers, Ms, α, ρ) are the exact ones of :func:`raclab.margins.loop_margins` and
:func:`raclab.frozen.small_gain_indices`, and the grids include the exact crossover and
peak frequencies so that the curves pass through the annotated points.

Every raclab result that has a figure also draws itself: ``result.plot(...)`` is
:func:`plot` ``(result, ...)``, which dispatches on the result's type to the drawer
registered for it in the module of its figures (:mod:`raclab._plottable` says why the
results reach this package only through it). The modules, one concept each:

=========================  ===================================================================
:mod:`.runs`               a simulated run: time response, parameters, residual set
:mod:`.reserves`           frozen loops against time or a parameter, with requirement lines
:mod:`.frequency`          one frozen loop over ω: Bode, Nyquist, the small-gain test
:mod:`.summaries`          the benchmark table and a verdict's criteria
:mod:`.sweeps`             a sweep's result table
:mod:`.mimo`               one frozen MIMO loop: singular values, loop at a time, disk margin
:mod:`._common`            Axes, checks, the label number format, colours, shaded intervals
:mod:`._dispatch`          :func:`plot`, the drawer of each result type
=========================  ===================================================================

The analysis modules never import this package; matplotlib is imported inside the functions.
"""

from ._common import saturation_intervals
from ._dispatch import plot
from .frequency import bode, disk_exclusion_circle, nyquist, small_gain
from .mimo import (delayed_loop_at_a_time_nyquist, loop_at_a_time_nyquist,
                   multiloop_disk_margin_plot, singular_values)
from .reserves import REQUIREMENT_PANELS, frozen_margins, margin_family, mimo_frozen_margins
from .runs import parameter_trajectories, residual_set, time_response
from .summaries import benchmark_summary, verdict_overview
from .sweeps import diverged_region, sweep_cells, sweep_heatmap, sweep_pareto, sweep_scatter

__all__ = [
    "plot",
    "time_response", "parameter_trajectories", "frozen_margins", "margin_family", "bode",
    "nyquist", "small_gain", "residual_set", "benchmark_summary", "verdict_overview",
    "saturation_intervals", "disk_exclusion_circle", "REQUIREMENT_PANELS",
    "sweep_scatter", "sweep_heatmap", "sweep_cells", "diverged_region", "sweep_pareto",
    "singular_values", "loop_at_a_time_nyquist", "delayed_loop_at_a_time_nyquist",
    "multiloop_disk_margin_plot",
    "mimo_frozen_margins",
]
