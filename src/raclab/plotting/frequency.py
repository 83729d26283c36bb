"""Figures of one frozen loop over frequency: Bode and Nyquist with the exact margins written
on them (``LoopMargins.plot()``), and the small-gain test |T0·Wm| < 1 of spec section 6."""

from __future__ import annotations

import math

import numpy as np

from .._format import format_value
from ..errors import invalid_type, invalid_value
from ..frozen import small_gain_indices
from ..loops import AdaptiveLoop
from ..lti import TransferFunction, complementary_sensitivity
from ..margins import LoopMargins, loop_margins
from ..uncertainty import neglected_delay
from ._common import (_UNSTABLE_COLOR, _axes, _checked_frequencies, _nyquist_view,
                      _plain_log_axis, _require)
from ._dispatch import plot


# -- one frozen loop: Bode and Nyquist --------------------------------------------------------
def _single_loop(loop):
    _require("loop", loop, TransferFunction, "a raclab.TransferFunction (one frozen loop L)")
    if loop.is_batched:
        if loop.batch_size != 1:
            raise invalid_value("loop", "a single transfer function",
                                f"a batch of {loop.batch_size}")
        loop = loop[0]
    return loop


def _margins_of(loop, margins):
    if margins is None:
        return loop_margins(loop)
    return _require("margins", margins, LoopMargins, "a LoopMargins of this loop")


def _frequency_grid(loop, margins, omega, points: int = 1200) -> np.ndarray:
    """A log grid over the loop's corners and crossovers, with the exact frequencies added."""
    special = [margins.phase_margin_frequency_rad_s, margins.gain_margin_frequency_rad_s,
               margins.gain_margin_lower_frequency_rad_s, margins.delay_margin_frequency_rad_s,
               margins.peak_sensitivity_frequency_rad_s, margins.disk_margin_frequency_rad_s,
               margins.peak_complementary_sensitivity_frequency_rad_s]
    special += list(margins.gain_crossovers_rad_s) + list(margins.phase_crossovers_rad_s)
    special = np.array([w for w in special if np.isfinite(w) and w > 0], dtype=float)
    if omega is not None:
        grid = _checked_frequencies(omega)
    else:
        corners = np.abs(np.concatenate([np.roots(loop.num) if loop.num.size > 1 else [],
                                         np.roots(loop.den) if loop.den.size > 1 else []]))
        scales = np.concatenate([corners[corners > 0], special])
        if scales.size == 0:
            scales = np.array([1.0])
        low = math.floor(math.log10(scales.min())) - 1
        high = math.ceil(math.log10(scales.max())) + 1
        if loop.has_delay:  # past the last crossover a delay only winds the phase
            last = special.max() if special.size else 10.0 ** high
            high = min(high, math.ceil(math.log10(last)) + 1)
        grid = np.logspace(low, high, points)
        special = special[(special >= grid[0]) & (special <= grid[-1])]
    return np.unique(np.concatenate([grid, special]))


def _continuous_phase_deg(loop, omega) -> np.ndarray:
    """∠L(jω) continuous along the grid: the rational part unwrapped, minus ωτ."""
    rational = TransferFunction(loop.num, loop.den)(1j * omega)
    phase = np.unwrap(np.angle(rational)) - omega * loop.delay
    return np.degrees(phase)


def bode(loop, *, margins=None, omega=None, title: str | None = None, ax=None):
    """Magnitude and phase of one frozen loop L(jω), crossovers and margins annotated.

    Parameters
    ----------
    loop : TransferFunction
        The frozen loop L(s; θ̄) (e.g. ``AdaptiveLoop.frozen_loop(theta)``).
    margins : LoopMargins, optional
        ``loop_margins(loop)`` when not given; its exact figures are written on the plot.
    omega : array_like, optional
        Drawing grid (rad/s); a grid over the loop's corners and crossovers by default. The
        exact crossover and margin frequencies are always added to it.
    title : str, optional
    ax : sequence of 2 Axes, optional
        (magnitude, phase).

    Returns
    -------
    matplotlib.figure.Figure
        Curves carry gids ``magnitude_db`` and ``phase_deg``; vertical lines
        ``gain_crossover`` and ``phase_crossover``; the annotations ``phase_margin`` and
        ``gain_margin``, whose texts read ``PM = <value>°`` and ``GM = <value> dB``.
    """
    loop = _single_loop(loop)
    m = _margins_of(loop, margins)
    w = _frequency_grid(loop, m, omega)
    figure, (ax_mag, ax_phase) = _axes(ax, 2, (8.0, 6.5))
    response = loop(1j * w)
    with np.errstate(divide="ignore"):
        magnitude_db = 20.0 * np.log10(np.abs(response))
    phase = _continuous_phase_deg(loop, w)
    ax_mag.semilogx(w, magnitude_db, lw=1.5, gid="magnitude_db", label="|L(jω)|")
    ax_phase.semilogx(w, phase, lw=1.5, gid="phase_deg", label="∠L(jω)")
    ax_mag.axhline(0.0, color="0.5", lw=0.8)
    # the levels −180° − k·360° the phase reaches (−180° always shown)
    k_low = math.ceil((-180.0 - phase.max()) / 360.0)
    k_high = math.floor((-180.0 - phase.min()) / 360.0)
    for k in range(min(k_low, 0), max(k_high, 0) + 1):
        ax_phase.axhline(-180.0 - 360.0 * k, color="0.5", lw=0.8, gid="phase_level")
    for k, wc in enumerate(m.gain_crossovers_rad_s):
        for panel in (ax_mag, ax_phase):
            panel.axvline(wc, color="tab:green", ls=":", lw=1.0, gid="gain_crossover",
                          label="gain crossover |L| = 1" if k == 0 and panel is ax_mag else None)
    for k, wp in enumerate(w_ for w_ in m.phase_crossovers_rad_s if w_ > 0):
        for panel in (ax_mag, ax_phase):
            label = "phase crossover ∠L = −180°" if k == 0 and panel is ax_mag else None
            panel.axvline(wp, color="tab:orange", ls=":", lw=1.0, gid="phase_crossover",
                          label=label)
    if np.isfinite(m.phase_margin_frequency_rad_s):
        wc = m.phase_margin_frequency_rad_s
        x, at = _drawn_at(wc, w, phase)
        reference = at - m.phase_margin_deg  # the −180° − k·360° level the margin is read from
        ax_phase.plot([x, x], [reference, at], color="tab:green", lw=2.0, gid="phase_margin_bar")
        ax_phase.annotate(f"PM = {format_value(m.phase_margin_deg)}° at {format_value(wc)} rad/s",
                          xy=(x, at), xytext=(8, 8), textcoords="offset points",
                          fontsize="small", color="tab:green", gid="phase_margin")
    if np.isfinite(m.gain_margin_frequency_rad_s):
        wp = m.gain_margin_frequency_rad_s
        x, at = _drawn_at(wp, w, magnitude_db)
        ax_mag.plot([x, x], [at, 0.0], color="tab:orange", lw=2.0, gid="gain_margin_bar")
        ax_mag.annotate(f"GM = {format_value(m.gain_margin_db)} dB at {format_value(wp)} rad/s",
                        xy=(x, at), xytext=(8, 4), textcoords="offset points",
                        fontsize="small", color="tab:orange", gid="gain_margin")
    ax_mag.text(0.01, 0.03, _margins_text(m), transform=ax_mag.transAxes, fontsize="small",
                va="bottom", family="monospace", gid="margins_summary",
                bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9))
    ax_mag.set_ylabel("|L| (dB)")
    ax_phase.set_ylabel("∠L (deg)")
    ax_phase.set_xlabel("ω (rad/s)")
    ax_mag.set_title(title or "frozen loop L(jω)", fontsize="medium")
    ax_mag.legend(loc="upper right", fontsize="small")
    for panel in (ax_mag, ax_phase):
        _plain_log_axis(panel.xaxis)
        panel.grid(True, alpha=0.3)
    return figure


def _drawn_at(frequency: float, w: np.ndarray, curve: np.ndarray) -> tuple[float, float]:
    """Where a margin read at ``frequency`` is drawn on the log grid ``w``, and the curve
    there: a crossing at ω = 0 (L(0) < 0 puts a phase crossover there), which a log axis
    cannot show, at the grid's left edge (a decade below the loop's corners by default)."""
    x = min(max(frequency, w[0]), w[-1])
    return x, float(np.interp(math.log(x), np.log(w), curve))


def _margins_text(m) -> str:
    lines = [f"PM  {format_value(m.phase_margin_deg)} deg (reserve {format_value(m.phase_reserve_deg)})",
             f"GM  {format_value(m.gain_margin_db)} dB (two-sided reserve {format_value(m.gain_reserve_db)})",
             f"DM  {format_value(m.delay_margin_s)} s", f"Ms  {format_value(m.peak_sensitivity)}",
             f"disk margin α  {format_value(m.disk_margin)}"]
    if not m.closed_loop_stable:
        lines.append(m.closed_loop_description)
    return "\n".join(lines)


def disk_exclusion_circle(alpha: float, skew: float = 0.0):
    """Centre and radius of the region L(jω) must avoid for the disk margin α (skew σ).

    The loop tolerates every gain f of the disk D(α, σ) (Seiler, Packard & Gahinet 2020)
    when 1 + L·f ≠ 0, i.e. when L avoids {−1/f : f ∈ D}: a disk on the real axis through
    −1/γ_min and −1/γ_max, with γ_min = (2 − α(1−σ))/(2 + α(1+σ)) and
    γ_max = (2 + α(1−σ))/(2 − α(1+σ)) (−1/γ_max = 0 when γ_max is infinite). For σ = 0 this
    is the Apollonius circle |L − 1|/|L + 1| = 2/α, which the Nyquist curve touches at
    the disk-margin frequency.

    Parameters
    ----------
    alpha : float
        The disk margin α >= 0.
    skew : float, optional
        The skew σ in [−1, 1].

    Returns
    -------
    (complex, float) or None
        None when α = 0 or when the region is a half-plane (α(1−σ) >= 2).
    """
    alpha, skew = float(alpha), float(skew)
    if not alpha > 0 or alpha * (1.0 - skew) >= 2.0:
        return None
    first = -(2.0 + alpha * (1.0 + skew)) / (2.0 - alpha * (1.0 - skew))  # −1/γ_min
    second = -(2.0 - alpha * (1.0 + skew)) / (2.0 + alpha * (1.0 - skew))  # −1/γ_max
    return complex(0.5 * (first + second), 0.0), 0.5 * abs(first - second)


def nyquist(loop, *, margins=None, omega=None, title: str | None = None, ax=None):
    """The Nyquist curve of one frozen loop with −1, the disk-margin disk and the Ms circle.

    The Ms circle is the circle of radius 1/Ms about −1: the curve touches it at the peak
    of |S| (its distance to −1 is 1/|S|). The disk is the region the curve must avoid for
    the disk margin α (:func:`disk_exclusion_circle`); the curve touches it at the
    disk-margin frequency.

    Parameters
    ----------
    loop : TransferFunction
    margins : LoopMargins, optional
    omega : array_like, optional
        Drawing grid (rad/s); the exact peak frequencies are always added.
    title : str, optional
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids: ``nyquist`` (ω > 0), ``nyquist_mirror`` (ω < 0), ``critical_point``,
        ``ms_circle`` and ``disk_margin`` (Circle patches), ``margins_summary``.
    """
    from matplotlib.patches import Circle

    loop = _single_loop(loop)
    m = _margins_of(loop, margins)
    w = _frequency_grid(loop, m, omega, points=4000)
    figure, (panel,) = _axes(ax, 1, (6.5, 6.0))
    response = loop(1j * w)
    panel.plot(response.real, response.imag, lw=1.5, gid="nyquist", label="L(jω), ω > 0")
    panel.plot(response.real, -response.imag, lw=1.0, ls="--", color="0.5", gid="nyquist_mirror",
               label="ω < 0")
    panel.plot([-1.0], [0.0], marker="+", ms=12, mew=2, color=_UNSTABLE_COLOR, ls="none",
               gid="critical_point", label="−1")
    extent = [complex(-1.0, 0.0), 0j]
    stable = bool(m.closed_loop_stable)
    if stable and np.isfinite(m.peak_sensitivity) and m.peak_sensitivity > 0:
        radius = 1.0 / m.peak_sensitivity
        panel.add_patch(Circle((-1.0, 0.0), radius, fill=False, ec="tab:orange", lw=1.3,
                               gid="ms_circle", label=f"radius 1/Ms = {format_value(radius)}"))
        extent += [complex(-1.0 - radius, -radius), complex(-1.0 + radius, radius)]
    circle = disk_exclusion_circle(m.disk_margin, m.disk_margin_skew) if stable else None
    if circle is not None:
        center, radius = circle
        panel.add_patch(Circle((center.real, center.imag), radius, fc="tab:red", alpha=0.15,
                               ec="tab:red", lw=1.0, gid="disk_margin",
                               label=f"disk margin α = {format_value(m.disk_margin)}"))
        # not in the view's extent: a large α makes a disk far wider than the region of
        # interest; the point where the curve touches it is on the curve, hence in view
    # the view: −1, the Ms circle and the curve where it matters (|L| up to 3)
    near = response[np.abs(response) <= 3.0]
    _nyquist_view(panel, np.concatenate([np.array(extent), near, near.conj()]))
    panel.text(0.02, 0.02, _margins_text(m), transform=panel.transAxes, fontsize="small",
               va="bottom", family="monospace", gid="margins_summary",
               bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9))
    panel.set_xlabel("Re L")
    panel.set_ylabel("Im L")
    panel.set_title(title or "Nyquist curve of the frozen loop", fontsize="medium")
    panel.legend(loc="upper right", fontsize="small")
    panel.grid(True, alpha=0.3)
    return figure


# -- small gain (spec section 6) --------------------------------------------------------------
def _weight_magnitude(loop, w) -> np.ndarray:
    """|Wm(jω)| as raclab.frozen.small_gain_indices bounds Δm (see its module docstring)."""
    g = loop.unmodeled()(1j * w)
    magnitude = np.abs(g - 1.0)
    if loop.unmodeled_delay_s > 0.0:
        cover = neglected_delay(loop.unmodeled_delay_s).weight(1j * w)
        magnitude = magnitude + np.abs(g * cover)
    return magnitude


def small_gain(loop, theta, *, highlight=None, omega=None, title: str | None = None, ax=None):
    """|T0(jω; θ̄)|·|Wm(jω)| against ω with the line 1: the small-gain test of spec section 6.

    Parameters
    ----------
    loop : AdaptiveLoop
        Gives the nominal loop L0(θ̄) (T0 = L0/(1+L0)) and the unmodeled dynamics (Wm).
    theta : array_like
        One θ̄ (q values) — then |T0|, |Wm| and the product are drawn — or a family of rows
        θ̄ (shape (m, q), e.g. a grid over Ω), drawn as one thin curve each.
    highlight : array_like, optional
        A θ̄ drawn thick and annotated (e.g. the worst point of
        :func:`raclab.design.frozen_family`); by default the row of ``theta`` with the
        largest ρ.
    omega : array_like, optional
        Drawing grid (rad/s).
    title : str, optional
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids: ``T0Wm`` (one per row), ``T0Wm_highlight``, ``T0``, ``Wm``, ``unit_line``; the
        annotation ``rho`` reads ``ρ = <value>``, the exact
        :func:`raclab.frozen.small_gain_indices` of the highlighted θ̄.

    Raises
    ------
    InvalidTypeError
        A ``theta`` that is not numbers.
    InvalidValueError
        A ``theta`` or ``highlight`` of the wrong size, or fewer than two usable frequencies
        in ``omega``.
    """
    _require("loop", loop, AdaptiveLoop, "a raclab.loops.AdaptiveLoop")
    q = loop.parameter_count
    try:
        rows = np.asarray(theta, dtype=float)
    except (TypeError, ValueError):
        raise invalid_type("theta", f"{q} numbers or rows of {q}", theta) from None
    single = rows.ndim == 1
    rows = np.atleast_2d(rows)
    if rows.ndim != 2 or rows.shape[1] != q or rows.shape[0] == 0 or not np.isfinite(rows).all():
        raise invalid_value("theta", f"{q} finite numbers or rows of {q} "
                            f"({', '.join(loop.parameter_names)})", f"shape {rows.shape}")
    rho = small_gain_indices(loop, rows)
    if highlight is None:
        best = rows[int(np.argmax(np.where(np.isnan(rho), -np.inf, rho)))]
    else:
        best = np.asarray(highlight, dtype=float).ravel()
        if best.shape != (q,) or not np.isfinite(best).all():
            raise invalid_value("highlight", f"{q} finite numbers", highlight)
    best_rho = float(small_gain_indices(loop, best[None, :])[0])
    t0 = complementary_sensitivity(loop.frozen_loop(np.vstack([rows, best]), true=False))
    if omega is None:
        den = np.atleast_2d(t0.den)
        corners = np.concatenate([np.abs(np.roots(d)) for d in den[:: max(1, len(den) // 8)]]
                                 + [np.abs(loop.unmodeled().poles())])
        corners = corners[(corners > 0) & np.isfinite(corners)]
        if loop.unmodeled_delay_s > 0:
            corners = np.append(corners, 1.0 / loop.unmodeled_delay_s)
        if corners.size == 0:
            corners = np.array([1.0])
        w = np.logspace(math.floor(math.log10(corners.min())) - 2,
                        math.ceil(math.log10(corners.max())) + 2, 2000)
    else:
        w = _checked_frequencies(omega)
    t0_mag = np.abs(np.atleast_2d(t0(1j * w)))
    weight = _weight_magnitude(loop, w)
    product = t0_mag * weight
    figure, (panel,) = _axes(ax, 1, (8.0, 4.8))
    names = loop.parameter_names
    if single:
        panel.loglog(w, t0_mag[0], lw=1.0, color="tab:blue", alpha=0.7, gid="T0", label="|T0(jω)|")
        panel.loglog(w, weight, lw=1.0, color="tab:gray", ls="--", gid="Wm", label="|Wm(jω)|")
    else:
        for k in range(rows.shape[0]):
            panel.loglog(w, product[k], lw=0.7, color="tab:blue", alpha=0.35, gid="T0Wm",
                         label=f"|T0·Wm|, {rows.shape[0]} θ̄ over Ω" if k == 0 else None)
        panel.loglog(w, weight, lw=1.0, color="tab:gray", ls="--", gid="Wm", label="|Wm(jω)|")
    panel.loglog(w, product[-1], lw=2.0, color="tab:red", gid="T0Wm_highlight",
                 label="|T0·Wm| at " + ", ".join(f"{n} = {format_value(v)}" for n, v in zip(names, best)))
    panel.axhline(1.0, color="black", lw=1.0, gid="unit_line", label="1 (small-gain limit)")
    peak = int(np.argmax(product[-1]))
    verdict = "< 1: certified" if best_rho < 1.0 else "≥ 1: no certificate"
    panel.annotate(f"ρ = {format_value(best_rho)} ({verdict})", xy=(w[peak], product[-1, peak]),
                   xytext=(10, 10), textcoords="offset points", fontsize="small",
                   color="tab:red", gid="rho", arrowprops=dict(arrowstyle="->", color="tab:red"))
    panel.set_xlabel("ω (rad/s)")
    panel.set_ylabel("magnitude")
    floor = max(float(np.nanmin(product[:, product.shape[1] // 10:])), 1e-6 * max(best_rho, 1e-12))
    panel.set_ylim(max(floor, 1e-4), max(2.0, 2.0 * float(np.nanmax(product)),
                                         2.0 * float(np.nanmax(t0_mag))))
    panel.set_title(title or "small-gain test |T0(jω)|·|Wm(jω)| < 1 (spec section 6)",
                    fontsize="medium")
    panel.legend(loc="lower left", fontsize="small")
    _plain_log_axis(panel.xaxis)
    _plain_log_axis(panel.yaxis)
    panel.grid(True, alpha=0.3)
    return figure


@plot.register(LoopMargins)
def _plot_loop_margins(margins, loop=None, *, kind: str = "bode", ax=None):
    """Draw ``loop`` (the L these margins are of; by default the one :func:`loop_margins`
    analysed) annotated with them: ``kind="bode"`` (:func:`bode`) or ``"nyquist"``
    (:func:`nyquist`)."""
    if loop is None:
        loop = margins.analysed_loop
        if loop is None:
            raise invalid_value("loop", "the loop L these margins are of (margins built by "
                                "hand do not know it)", None)
    if kind == "bode":
        return bode(loop, margins=margins, ax=ax)
    if kind == "nyquist":
        return nyquist(loop, margins=margins, ax=ax)
    raise invalid_value("kind", "'bode' or 'nyquist'", kind)
