"""The figures of the reports, in groups (a run, a frozen loop, a family over Ω), each
with a caption that says what to look for."""

from __future__ import annotations

import numpy as np

from .._format import format_value
from .builder import Report, Section
from ._sections import theta_text


CAPTIONS = {
    "time": ("Time response. x follows x_m when the loop tracks; e (x − x_m, or |y − y_m| with "
             "output feedback) shows the transient and the residual error; orange bands are the "
             "intervals where |u| sits at "
             "its limit (saturation breaks the matching argument of the adaptive law, spec section "
             "8). Look for long or recurring bands and for e growing instead of settling."),
    "parameters": ("Parameter estimates. θ̂(t) against the ideal values θ* (dashed) and the "
                   "projection bounds (dotted). Look for drift toward a bound (no leakage), a "
                   "bias away from θ* (leakage), and fast oscillation (a large adaptation gain)."),
    "frozen": ("Frozen margins along the run (spec section 4). At each instant θ̂(t) is frozen "
               "and the LTI loop analysed exactly. Dashed lines are the requirements; a red line "
               "and band mark frozen-unstable instants; infinite values (no crossover) are not "
               "drawn. Look for where PM, GM and the delay margin are smallest and ρ largest — "
               "diagnostics, not a proof (spec section 5)."),
    "bode": ("Bode plot of the frozen loop. Green dotted lines are the gain crossovers "
             "(|L| = 1), orange the phase crossovers (∠L = −180°); the bars and labels are the "
             "exact phase and gain margins of loop_margins. Look for the crossover moving toward "
             "the neglected dynamics, where the phase falls fast."),
    "nyquist": ("Nyquist curve of the frozen loop. The orange circle has radius 1/Ms about "
                "−1 (the curve touches it at the peak of |S|); the red disk is the region the "
                "curve must avoid for the disk margin α (it touches it at the disk-margin "
                "frequency). Look for how close the curve comes to −1."),
    "small_gain_one": ("Small-gain test at one θ̄ (spec section 6). |T0|·|Wm| must stay "
                       "below 1 at every frequency; ρ is its exact peak. Look for where |T0| is "
                       "still large while |Wm| (the unmodeled dynamics) has grown."),
    "small_gain_family": ("Small-gain test over the projected set Ω. One curve per frozen "
                          "θ̄ of a grid over Ω, the worst point thick. Every curve below the "
                          "line 1 is the frozen-set certificate sup ρ < 1 (spec section 8)."),
    "family": ("Frozen margins over Ω. The exact frozen figures of the grid over the "
               "projected set. Look for the corner of Ω where the margins are smallest: the "
               "projection bound that the requirements allow."),
    "residual": ("Residual set (spec section 7). Outside the green set V decreases; dashed "
                 "lines are the ultimate bounds of ‖e‖ and ‖θ̃‖. The run's (‖e(t)‖, ‖θ̂(t) − θ*‖) "
                 "should end inside or near them; the bound is for the reduced model, so the "
                 "unmodeled dynamics may push the real loop beyond it."),
    "summary": ("The benchmark case by case. Tracking error, effort, the peak feedback gain "
                "and the frozen reserve at that gain. Look for the case with the larger gain "
                "losing phase reserve and gaining ρ (spec section 16)."),
    "sweep_pareto": ("Every scenario that ran to the end, RMS control against RMS error, "
                     "coloured by its worst frozen phase reserve; circled: the Pareto front of "
                     "the three. Look for the knee: past it, tracking improves little while "
                     "effort grows and the margin shrinks."),
    "sweep_scatter": ("One point per scenario; red crosses diverged (their metric covers the "
                      "run up to divergence). Look for where the metric turns, and where the "
                      "crosses begin."),
    "sweep_heatmap": ("The worst value over the scenarios in each cell of the two swept "
                      "parameters (one cell per grid value, equal bins for a sampled axis); "
                      "red crosses diverged. Look for the corner where the reserve is least."),
    "sweep_diverged": ("Where the runs diverge (red), where they end but a frozen loop was "
                       "unstable (orange), and where both hold (green). Look for the boundary: "
                       "the uncertainty extreme the design must stay clear of."),
    "mimo_frozen": ("Frozen MIMO loop along the run, at the plant input. At each instant θ̂(t) "
                    "is frozen and the loop u = −K̄x analysed: the multiloop disk margin α "
                    "(every channel perturbed at once; μ upper bound, with the size of a "
                    "destabilising perturbation found dotted), the simultaneous phase margins, "
                    "each channel's loop-at-a-time phase reserve and delay margin (the others "
                    "closed), and the peak of σ_max(S). Red bands: frozen-unstable instants "
                    "(no reserve). Look for where α is least."),
    "singular_values": ("σ_max and σ_min of S and T at the plant input over ω, exact peaks "
                        "marked. Look for the peak of σ_max(S): 1/‖S‖∞ is the singular-value "
                        "margin α."),
    "loop_at_a_time": ("Each input channel's loop with the others closed. Look for the channel "
                       "that comes closest to −1: loop-at-a-time margins can look safe while "
                       "the simultaneous one is small."),
    "mimo_disk": ("The multiloop disk margin's bounds 1/μ(ω) over ω, its minimum marked: "
                  "where the simultaneous perturbation is most dangerous."),
    "verdict": ("Criteria relative to their bounds. value/bound for a lower bound, bound/"
                "value for an upper one: a bar left of 1 (red) fails. Look for the criteria "
                "closest to 1: they bind first when the design changes."),
}


def caption(key: str, extra: str = "") -> str:
    return f"{CAPTIONS[key]} {extra}".strip()


def run_figures(report: Report, heading: str, loop, result, index: int, trajectory, *,
                 requirements: dict, ideal, bound, theta_star, key: str) -> None:
    """The figures of one simulated run: time response, θ̂(t), frozen margins, residual set."""
    from .. import plotting

    section = report.section(heading)
    section.figure(plotting.time_response(result, index, loop=loop), caption("time"),
                   id=f"fig-{key}-time-response")
    section.figure(plotting.parameter_trajectories(result, index, loop=loop, ideal=ideal),
                   caption("parameters"), id=f"fig-{key}-parameters")
    if trajectory is not None:
        section.table(trajectory.summary().to_dict(), "worst frozen figures along the run "
                      "(value, and the time it occurs)", id=f"table-{key}-frozen-summary")
        section.figure(plotting.frozen_margins(trajectory, requirements=requirements),
                       caption("frozen"), id=f"fig-{key}-frozen-margins")
    residual_figure(section, bound, theta_star, result, index, key)


def residual_figure(section: Section, bound, theta_star, result, index: int, key: str) -> None:
    """The run in the section-7 residual set, or why it is not drawn."""
    from .. import plotting

    if bound is not None and theta_star is not None:
        section.figure(plotting.residual_set(bound, result, index, theta_star=theta_star),
                       caption("residual", f"c_e = {format_value(bound.c_e)}, c_θ = "
                                f"{format_value(bound.c_theta)}, c_0 = {format_value(bound.c_0)}."),
                       id=f"fig-{key}-residual-set")
    else:
        section.text("Residual set: not drawn — the section-7 ultimate bound needs σ-modification "
                     "with state feedback and a known θ* (see the boundedness criterion).")


def frozen_loop_figures(section: Section, loop, theta, what: str, key: str) -> None:
    """Bode, Nyquist and the one-θ̄ small-gain figure of the frozen loop at ``theta``."""
    from .. import plotting
    from ..margins import loop_margins

    frozen = loop.frozen_loop(np.asarray(theta, dtype=float))
    margins = loop_margins(frozen)
    where = theta_text(loop.parameter_names, theta)
    section.table({"θ̄": where, **{k: v for k, v in margins.to_dict().items()}},
                  f"exact frozen-loop figures (loop_margins) at {where}",
                  id=f"table-{key}-margins")
    section.figure(plotting.bode(frozen, margins=margins, title=f"frozen loop at {where}"),
                   caption("bode", what), id=f"fig-{key}-bode")
    section.figure(plotting.nyquist(frozen, margins=margins, title=f"Nyquist at {where}"),
                   caption("nyquist", what), id=f"fig-{key}-nyquist")
    section.figure(plotting.small_gain(loop, theta, title=f"|T0·Wm| at {where}"),
                   caption("small_gain_one", what), id=f"fig-{key}-small-gain")


def family_figures(section: Section, loop, rows, relevant, requirements: dict, key: str, *,
                    highlight=None, note: str = "") -> None:
    """|T0·Wm| over a grid of Ω and the frozen margins of that grid."""
    from .. import plotting
    from ..frozen import small_gain_indices
    from ..margins import loop_margins

    section.figure(plotting.small_gain(loop, rows, highlight=highlight,
                                       title="|T0·Wm| over the projected set Ω"),
                   caption("small_gain_family", note), id=f"fig-{key}-small-gain-family")
    if len(relevant) == 1:
        j = relevant[0]
        batch = loop_margins(loop.frozen_loop(rows))
        section.figure(plotting.margin_family(batch, rows[:, j], xlabel=loop.parameter_names[j],
                                              small_gain_index=small_gain_indices(loop, rows),
                                              requirements=requirements),
                       caption("family"), id=f"fig-{key}-family-margins")
