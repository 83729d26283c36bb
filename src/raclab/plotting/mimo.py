"""Figures of one frozen MIMO loop (:mod:`raclab.mimo`): σ_max and σ_min of S and T over
frequency, each channel's Nyquist curve with the other channels closed, and the bounds of
the multiloop disk margin α(ω) = 1/μ(ω) over frequency.

:class:`~raclab.mimo.LoopAtATime` and :class:`~raclab.mimo.MimoMargins` hold the channels'
loops, so they draw themselves (``.plot()``). The σ and μ curves need the loop's frequency
response, which no result keeps: :func:`singular_values` and
:func:`multiloop_disk_margin_plot` take P and K, and their results
(:class:`~raclab.mimo.SensitivityPeaks`, :class:`~raclab.mimo.MultiloopDiskMargin`) have
no ``.plot()``. With ``input_delays`` (a transport delay on each plant input, K static) the
three figures draw the delayed loop (:mod:`raclab.mimo.delayed`): its exact response, on a
grid that resolves the delays, and its figures marked (:func:`delayed_loop_at_a_time_nyquist`
for the channels).
"""

from __future__ import annotations

import math

import numpy as np

from .._format import format_value
from ..mimo import (LoopAtATime, MimoMargins, closed_loop_stable, delayed_channel_responses,
                    delayed_mimo_margins, delayed_sensitivity_response, multiloop_disk_margin,
                    mu_lower_bounds, mu_upper_bounds, sensitivity_peaks, sensitivity_response)
from ._common import (_UNSTABLE_COLOR, _axes, _checked_frequencies, _nyquist_view,
                      _plain_log_axis, _require)
from ._dispatch import plot
from .frequency import _frequency_grid as _siso_frequency_grid

_GRID_POINTS = 400
_DECADES_BEYOND_POLES = 2
_DELAY_TURN = math.radians(2.0)  # the delays' largest turn between two drawn points
_MAX_DELAY_POINTS = 20_000


# -- the loop's frequency response ------------------------------------------------------------
def _frequency_grid(P, K, omega, exact) -> np.ndarray:
    """``omega`` (checked), or a log grid two decades beyond the closed-loop poles; the
    finite positive frequencies of ``exact`` added, so that the curves pass through the
    marked points."""
    exact = np.array([w for w in exact if np.isfinite(w) and w > 0], dtype=float)
    if omega is not None:
        grid = _checked_frequencies(omega)
    else:
        poles = closed_loop_stable(P, K).poles
        scales = np.concatenate([np.abs(poles[np.abs(poles) > 0]), exact])
        if scales.size == 0:
            scales = np.array([1.0])
        grid = np.logspace(math.floor(math.log10(scales.min())) - _DECADES_BEYOND_POLES,
                           math.ceil(math.log10(scales.max())) + _DECADES_BEYOND_POLES,
                           _GRID_POINTS)
    return np.unique(np.concatenate([grid, exact]))


def _delayed(input_delays) -> np.ndarray | None:
    """The input delays when some is positive, else None (the rational loop)."""
    if input_delays is None:
        return None
    delays = np.atleast_1d(np.asarray(input_delays, dtype=float))
    return delays if np.any(delays > 0.0) else None


def _resolving(grid: np.ndarray, delays: np.ndarray | None) -> np.ndarray:
    """``grid`` with points added so that the longest delay turns at most 2° between two
    (up to 20,000 of them, over the grid's range)."""
    if delays is None:
        return grid
    count = min(_MAX_DELAY_POINTS, int(math.ceil(grid.max() * delays.max() / _DELAY_TURN)) + 1)
    return np.unique(np.concatenate([grid, np.linspace(grid.min(), grid.max(), count)]))


def _on_log_axis(frequency: float, grid: np.ndarray) -> float:
    """Where a log axis shows ``frequency``: ω = 0 at the grid's first point, ω = ∞ at its
    last."""
    if frequency <= 0.0:
        return float(grid[0])
    return float(grid[-1]) if math.isinf(frequency) else frequency


def _at_frequency(frequency: float) -> str:
    return f"at {format_value(frequency)} rad/s"


# -- singular values of S and T ---------------------------------------------------------------
def singular_values(P, K, *, at: str = "input", omega=None, ax=None, input_delays=None):
    """σ_max and σ_min of S(jω) and T(jω) over frequency, the exact peaks marked.

    Parameters
    ----------
    P : StateSpace or anything :func:`raclab.mimo.as_state_space` accepts
        The plant, p × m.
    K : StateSpace or anything :func:`raclab.mimo.as_state_space` accepts
        The controller, m × p; negative feedback u = −K y.
    at : {"input", "output"}, optional
        S = (I + K P)⁻¹ at the plant input, (I + P K)⁻¹ at its output; T = I − S.
    omega : array_like, optional
        Drawing grid (rad/s); two decades beyond the closed-loop poles by default. The
        peak frequencies are always added to it.
    ax : Axes, optional
    input_delays : sequence of float, optional
        A transport delay on each plant input (K static): the delayed loop, its peaks
        those of :func:`raclab.mimo.delayed_mimo_margins`.

    Returns
    -------
    matplotlib.figure.Figure
        Curves carry gids ``sigma_max_S``, ``sigma_min_S``, ``sigma_max_T`` and
        ``sigma_min_T``; the markers ``sensitivity_peak`` and
        ``complementary_sensitivity_peak`` sit at the exact peaks of
        :func:`raclab.mimo.sensitivity_peaks` (a peak at ω = 0 or ∞ at the grid's first
        or last frequency), annotated by texts of the same gid plus ``_label`` that read
        ``‖S‖∞ = <value> at <ω> rad/s``.

    Raises
    ------
    InvalidValueError
        An unknown ``at``, sizes that do not close a loop, an ill-posed loop, or fewer than
        two usable frequencies in ``omega``.
    """
    delays = _delayed(input_delays)
    if delays is None:
        s_peak, t_peak = sensitivity_peaks(P, K).at(at)
    else:
        found = delayed_mimo_margins(P, K, delays, at=at)
        s_peak, t_peak = found.sensitivity, found.complementary_sensitivity
    w = _resolving(_frequency_grid(P, K, omega, [s_peak.frequency_rad_s, t_peak.frequency_rad_s]),
                   delays)
    s = sensitivity_response(P, K, w, at=at) if delays is None else \
        delayed_sensitivity_response(P, K, delays, w, at=at)
    t = np.eye(s.shape[-1]) - s
    figure, (panel,) = _axes(ax, 1, (8.0, 5.0))
    for name, response, peak, color, norm in (
            ("S", s, s_peak, "tab:blue", "sensitivity"),
            ("T", t, t_peak, "tab:orange", "complementary_sensitivity")):
        sigma = np.linalg.svd(response, compute_uv=False)
        panel.loglog(w, sigma[:, 0], lw=1.6, color=color, gid=f"sigma_max_{name}",
                     label=f"σ_max({name})")
        panel.loglog(w, sigma[:, -1], lw=1.0, ls="--", color=color, gid=f"sigma_min_{name}",
                     label=f"σ_min({name})")
        x = _on_log_axis(peak.frequency_rad_s, w)
        panel.plot([x], [peak.value], marker="o", ms=7, color=color, ls="none",
                   gid=f"{norm}_peak")
        panel.annotate(f"‖{name}‖∞ = {format_value(peak.value)} "
                       f"{_at_frequency(peak.frequency_rad_s)}", xy=(x, peak.value),
                       xytext=(10, 6 if name == "S" else -14), textcoords="offset points",
                       fontsize="small", color=color, gid=f"{norm}_peak_label")
    panel.axhline(1.0, color="0.5", lw=0.8)
    panel.set_xlabel("ω (rad/s)")
    panel.set_ylabel("singular value")
    panel.set_title(f"singular values of S and T at the plant {at}", fontsize="medium")
    panel.legend(loc="lower left", fontsize="small")
    _plain_log_axis(panel.xaxis)
    panel.grid(True, alpha=0.3)
    return figure


# -- loop at a time ---------------------------------------------------------------------------
@plot.register(LoopAtATime)
def loop_at_a_time_nyquist(result, *, omega=None, ax=None):
    """The Nyquist curve of each channel's loop L_i (that channel open, the others closed),
    with −1, the unit circle and each channel's phase-margin crossover.

    Parameters
    ----------
    result : LoopAtATime
        From :func:`raclab.mimo.loop_at_a_time`; its ``loops`` are drawn, its
        ``channels`` give the crossovers.
    omega : array_like, optional
        Drawing grid (rad/s), for every channel; by default one over each loop's corners
        and crossovers. The exact crossover and peak frequencies are always added.
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids, for channel i (from 0): ``nyquist_channel_<i>`` (ω > 0),
        ``nyquist_mirror_channel_<i>`` (ω < 0), and where the channel crosses the unit
        circle the marker ``phase_margin_channel_<i>`` at L_i(jω_c), annotated by a text of
        the same gid plus ``_label`` reading ``PM = <value>°``; ``critical_point`` and
        ``unit_circle``.
    """
    _require("result", result, LoopAtATime, "a raclab.mimo.LoopAtATime (loop_at_a_time)")
    curves = []
    for loop, margins in zip(result.loops, result.channels):
        w = _siso_frequency_grid(loop, margins, omega, points=4000)
        crossover = margins.phase_margin_frequency_rad_s
        curves.append((loop(1j * w), complex(loop(1j * crossover)) if np.isfinite(crossover)
                       else None, margins))
    return _nyquist_channels(curves, result.at, ax)


def delayed_loop_at_a_time_nyquist(P, K, input_delays, *, at: str = "input", omega=None,
                                   ax=None):
    """:func:`loop_at_a_time_nyquist` of the loop with a transport delay on each plant input
    (:func:`raclab.mimo.delayed_mimo_margins`): each channel's exact L_c(jω), its
    phase-margin crossover marked.

    Parameters
    ----------
    P : StateSpace or anything :func:`raclab.mimo.as_state_space` accepts
        The plant without its delays, strictly proper.
    K : array_like or StateSpace
        The static gain.
    input_delays : sequence of float
        τ_j of each plant input.
    at : {"input", "output"}, optional
    omega : array_like, optional
        Drawing grid (rad/s); two decades beyond the closed-loop poles of the loop without
        delays by default, with points that resolve the delays.
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        The gids of :func:`loop_at_a_time_nyquist`.
    """
    delays = np.atleast_1d(np.asarray(input_delays, dtype=float))
    found = delayed_mimo_margins(P, K, delays, at=at)
    crossovers = [c.phase_margin_frequency_rad_s for c in found.loops.channels]
    w = _resolving(_frequency_grid(P, K, omega, crossovers), delays if np.any(delays > 0) else None)
    responses = delayed_channel_responses(P, K, delays, w, at=at)
    curves = []
    for c, margins in enumerate(found.loops.channels):
        crossover = margins.phase_margin_frequency_rad_s
        point = complex(delayed_channel_responses(P, K, delays, [crossover], at=at)[0, c]) \
            if np.isfinite(crossover) else None
        curves.append((responses[:, c], point, margins))
    return _nyquist_channels(curves, at, ax)


def _nyquist_channels(curves, at: str, ax):
    """Each channel's curve (its response, the point of its phase-margin crossover or None,
    its margins), with −1 and the unit circle."""
    from matplotlib.patches import Circle

    figure, (panel,) = _axes(ax, 1, (6.5, 6.0))
    panel.plot([-1.0], [0.0], marker="+", ms=12, mew=2, color=_UNSTABLE_COLOR, ls="none",
               gid="critical_point", label="−1")
    panel.add_patch(Circle((0.0, 0.0), 1.0, fill=False, ec="0.6", lw=0.8, ls=":",
                           gid="unit_circle"))
    # the view: −1, the unit circle and the curves where they matter (|L| up to 3)
    view = [np.array([-1.0 - 1.0j, 1.0 + 1.0j])]
    for i, (response, point, margins) in enumerate(curves):
        (curve,) = panel.plot(response.real, response.imag, lw=1.5,
                              gid=f"nyquist_channel_{i}",
                              label=f"L{i + 1}(jω): {at} {i + 1} open")
        color = curve.get_color()
        panel.plot(response.real, -response.imag, lw=0.8, ls="--", color=color, alpha=0.6,
                   gid=f"nyquist_mirror_channel_{i}")
        near = response[np.abs(response) <= 3.0]
        view += [near, near.conj()]
        if point is not None:
            panel.plot([point.real], [point.imag], marker="o", ms=7, color=color, ls="none",
                       gid=f"phase_margin_channel_{i}")
            panel.annotate(f"PM = {format_value(margins.phase_margin_deg)}° "
                           f"{_at_frequency(margins.phase_margin_frequency_rad_s)}",
                           xy=(point.real, point.imag), xytext=(8, 8),
                           textcoords="offset points", fontsize="small", color=color,
                           gid=f"phase_margin_channel_{i}_label")
    _nyquist_view(panel, np.concatenate(view))
    panel.set_xlabel("Re L_i")
    panel.set_ylabel("Im L_i")
    panel.set_title(f"loop at a time at the plant {at} (the other channels closed)",
                    fontsize="medium")
    panel.legend(loc="upper right", fontsize="small")
    panel.grid(True, alpha=0.3)
    return figure


@plot.register(MimoMargins)
def _plot_mimo_margins(margins, *, omega=None, ax=None):
    """The loop-at-a-time Nyquist curves (:func:`loop_at_a_time_nyquist`) at the plant
    input and output, side by side; ``ax``: a sequence of 2 Axes."""
    figure, (ax_input, ax_output) = _axes(ax, 2, (13.0, 6.0), sharex=False, rows=1)
    loop_at_a_time_nyquist(margins.input_loops, omega=omega, ax=ax_input)
    loop_at_a_time_nyquist(margins.output_loops, omega=omega, ax=ax_output)
    return figure


# -- multiloop disk margin --------------------------------------------------------------------
def multiloop_disk_margin_plot(P, K, *, skew: float = 0.0, at: str = "input", omega=None,
                               ax=None, input_delays=None):
    """The bounds of the multiloop disk margin α(ω) = 1/μ(ω) over frequency, its minimum
    (the disk margin of :func:`raclab.mimo.multiloop_disk_margin`) marked.

    At each frequency of the grid, M = S + (σ−1)/2·I gives 1/(upper bound of μ), the
    disk margin guaranteed there, and 1/(lower bound of μ), the size of a destabilising
    perturbation (:func:`raclab.mimo.mu_upper_bounds`, :func:`raclab.mimo.mu_lower_bounds`).

    Parameters
    ----------
    P : StateSpace or anything :func:`raclab.mimo.as_state_space` accepts
        The plant, p × m.
    K : StateSpace or anything :func:`raclab.mimo.as_state_space` accepts
        The controller, m × p; negative feedback u = −K y.
    skew : float, optional
        σ in [−1, 1].
    at : {"input", "output"}, optional
        Where the loop is broken.
    omega : array_like, optional
        Drawing grid (rad/s); two decades beyond the closed-loop poles by default. The
        disk margin's frequency is always added to it.
    ax : Axes, optional
    input_delays : sequence of float, optional
        A transport delay on each plant input (K static): the delayed loop, its disk margin
        that of :func:`raclab.mimo.delayed_mimo_margins`.

    Returns
    -------
    matplotlib.figure.Figure
        Curves carry gids ``alpha_guaranteed`` (from the upper bound of μ) and
        ``alpha_destabilising`` (from its lower bound); the marker ``disk_margin_minimum``
        sits at the disk margin's frequency (ω = 0 or ∞ at the grid's first or last
        frequency) and height ``alpha_lower_bound``, annotated by ``disk_margin_label``
        reading ``α = <value> ... at <ω> rad/s``. For an unstable closed loop there is no
        marker and the label says so.

    Raises
    ------
    InvalidValueError
        A skew outside [−1, 1], an unknown ``at``, sizes that do not close a loop, an
        ill-posed loop, or fewer than two usable frequencies in ``omega``.
    """
    delays = _delayed(input_delays)
    margin = multiloop_disk_margin(P, K, skew, at=at) if delays is None else \
        delayed_mimo_margins(P, K, delays, at=at, skew=skew).disk_margin
    w = _resolving(_frequency_grid(P, K, omega, [margin.frequency_rad_s]), delays)
    m = sensitivity_response(P, K, w, at=at) if delays is None else \
        delayed_sensitivity_response(P, K, delays, w, at=at)
    m = m + 0.5 * (margin.skew - 1.0) * np.eye(m.shape[-1])
    mu_upper = mu_upper_bounds(m)
    mu_lower = mu_lower_bounds(m)[0]
    with np.errstate(divide="ignore"):  # μ = 0: no diagonal perturbation destabilises
        alpha_guaranteed, alpha_destabilising = 1.0 / mu_upper, 1.0 / mu_lower
    figure, (panel,) = _axes(ax, 1, (8.0, 5.0))
    panel.loglog(w, alpha_guaranteed, lw=1.6, color="tab:blue", gid="alpha_guaranteed",
                 label="1/(upper bound of μ): guaranteed")
    panel.loglog(w, alpha_destabilising, lw=1.0, ls="--", color="tab:red",
                 gid="alpha_destabilising", label="1/(lower bound of μ): destabilising")
    if margin.closed_loop_stable:
        x = _on_log_axis(margin.frequency_rad_s, w)
        panel.plot([x], [margin.alpha_lower_bound], marker="o", ms=8, color="black", ls="none",
                   gid="disk_margin_minimum")
        panel.annotate(f"α = {format_value(margin.alpha_lower_bound)} "
                       f"({format_value(margin.gain_margin_db)} dB, "
                       f"{format_value(margin.phase_margin_deg)}°) "
                       f"{_at_frequency(margin.frequency_rad_s)}",
                       xy=(x, margin.alpha_lower_bound), xytext=(10, -14),
                       textcoords="offset points", fontsize="small", gid="disk_margin_label")
    else:
        panel.text(0.02, 0.95, "closed loop unstable: no disk margin (α = 0)",
                   transform=panel.transAxes, va="top", fontsize="small",
                   color=_UNSTABLE_COLOR, gid="disk_margin_label")
    panel.set_xlabel("ω (rad/s)")
    panel.set_ylabel("α(ω) = 1/μ(ω)")
    panel.set_title(f"multiloop disk margin at the plant {at} (skew σ = "
                    f"{format_value(margin.skew)})", fontsize="medium")
    panel.legend(loc="upper right", fontsize="small")
    _plain_log_axis(panel.xaxis)
    panel.grid(True, alpha=0.3)
    return figure
