"""Figures of simulated runs: the signals, the parameter estimates, and the run against the
residual set of its Lyapunov bound (spec section 7); the drawer of ``SimResult.plot()``."""

from __future__ import annotations

import math

import numpy as np

from .._format import format_value
from ..errors import invalid_type, invalid_value
from ..laws import BoxProjection
from ..lyapunov import UltimateBound
from ..simulate import SimResult
from ..status import RunStatus
from ._common import (_REQUIREMENT_COLOR, _UNSTABLE_COLOR, _axes, _index, _require, _shade,
                      saturation_intervals)
from ._dispatch import plot


# -- time response ----------------------------------------------------------------------------
def time_response(result, index: int = 0, *, loop=None, u_max: float | None = None, ax=None):
    """x and x_m, the tracking error e and the control u of one simulated scenario.

    Parameters
    ----------
    result : SimResult
    index : int
        Which scenario of the batch.
    loop : AdaptiveLoop or MultiInputLoop, optional
        The loop simulated; its actuator limit ``u_max`` (one per input of a multi-input
        loop) is used when ``u_max`` is not given, and with output feedback the recorded
        |y − y_m| is drawn as the error (without a loop, e = x − x_m is drawn when x and x_m
        have the same size); a multi-input loop on an observer has its x_m drawn as x̂ and
        the recorded ‖ỹ − C x̂‖ as the error.
    u_max : float or sequence of float, optional
        The control limit (one per input): the intervals where some |u_j| sits at its limit
        are shaded on every panel (see :func:`saturation_intervals`). No shading when
        neither is given.
    ax : sequence of 3 Axes, optional
        Panels for (x and x_m, e, u).

    Returns
    -------
    matplotlib.figure.Figure
        Lines carry gids ``x[i]``, ``x_m[i]``, ``e[i]`` (or ``e_norm``) and ``u`` (``u[j]``
        for each input of a multi-input run); the shaded spans ``saturation``.
    """
    _require("result", result, SimResult, "a SimResult from raclab.simulate")
    i = _index("index", index, len(result))
    control = result.control[i].reshape(result.t.size, -1)  # a column per input
    if u_max is None and loop is not None:
        u_max = [a.u_max for a in loop.actuators]
    limits = None if u_max is None else np.broadcast_to(np.asarray(u_max, dtype=float),
                                                        (control.shape[1],))
    figure, (ax_x, ax_e, ax_u) = _axes(ax, 3, (8.0, 7.0))
    t = result.t
    x, x_m = result.x[i], result.x_m[i]
    for j in range(x.shape[1]):
        suffix = f"[{j + 1}]" if x.shape[1] > 1 else ""
        ax_x.plot(t, x[:, j], lw=1.4, label=f"x{suffix}", gid=f"x[{j}]")
    observer = getattr(loop, "has_observer", False)  # x_m is the observer's x̂
    for j in range(x_m.shape[1]):
        suffix = f"[{j + 1}]" if x_m.shape[1] > 1 else ""
        ax_x.plot(t, x_m[:, j], lw=1.2, ls="--", label=("x̂" if observer else "x_m") + suffix,
                  gid=f"x_m[{j}]")
    output_feedback = getattr(getattr(loop, "controller", None), "kind", "state") != "state"
    if observer:  # the law's error, the recorded ‖ỹ − C x̂‖
        ax_e.plot(t, result.error_norm[i], lw=1.2, label="‖ỹ − C x̂‖", gid="e_norm")
    elif x.shape[1] == x_m.shape[1] and not output_feedback:  # state feedback: e = x − x_m
        e = x - x_m
        for j in range(e.shape[1]):
            suffix = f"[{j + 1}]" if e.shape[1] > 1 else ""
            ax_e.plot(t, e[:, j], lw=1.2, label=f"e{suffix} = x − x_m", gid=f"e[{j}]")
    else:  # output feedback: the recorded |e| = |y − y_m| (y as measured)
        ax_e.plot(t, result.error_norm[i], lw=1.2, label="|e| = |y − y_m|", gid="e_norm")
    ax_e.axhline(0.0, color="0.6", lw=0.6)
    single = control.shape[1] == 1
    for j in range(control.shape[1]):
        ax_u.plot(t, control[:, j], lw=1.0, color="tab:purple" if single else None,
                  label="u" if single else f"u[{j + 1}]", gid="u" if single else f"u[{j}]")
    intervals = []
    for j in range(control.shape[1]) if limits is not None else ():
        if math.isfinite(limits[j]):
            for level in (limits[j], -limits[j]):
                ax_u.axhline(level, color=_REQUIREMENT_COLOR, ls=":", lw=1.0, gid="u_limit")
            intervals += saturation_intervals(t, control[:, j], limits[j])
    if intervals:
        text = format_value(limits[0]) if single else "its limit"
        for k, panel in enumerate((ax_x, ax_e, ax_u)):
            _shade(panel, intervals, "tab:orange", "saturation",
                   f"|u| = {text} (saturated)" if k == 2 else None)
    status = str(result.status[i])
    if status != RunStatus.OK:
        at = float(result.diverged_at_s[i])
        for panel in (ax_x, ax_e, ax_u):
            panel.axvline(at, color=_UNSTABLE_COLOR, lw=1.2, gid="diverged")
    ax_x.set_ylabel("state")
    ax_e.set_ylabel("tracking error")
    ax_u.set_ylabel("control u")
    ax_u.set_xlabel("t (s)")
    title = f"time response ({status}"
    title += f", diverged at {format_value(result.diverged_at_s[i])} s)" if status != RunStatus.OK else ")"
    ax_x.set_title(title)
    for panel in (ax_x, ax_e, ax_u):
        panel.legend(loc="best", fontsize="small")
        panel.grid(True, alpha=0.3)
    return figure


# -- parameters -------------------------------------------------------------------------------
def _projection_bounds(loop, q: int):
    box = loop.law.modification(BoxProjection)
    if box is None:
        return None
    return box.bounds(q)


def _vector(name: str, value, q: int) -> np.ndarray:
    try:
        entries = np.ravel(np.asarray(value, dtype=object))
        array = np.array([np.nan if v is None else v for v in entries], dtype=float)
    except (TypeError, ValueError):
        raise invalid_type(name, f"{q} numbers (None or NaN where unknown)", value) from None
    if array.shape != (q,):
        raise invalid_value(name, f"{q} numbers (one per parameter)", value)
    return array


def parameter_trajectories(result, index: int = 0, *, loop=None, bounds=None, ideal=None,
                           ax=None):
    """θ̂(t) of one scenario, with projection bounds and ideal values as reference lines.

    Parameters
    ----------
    result : SimResult
    index : int
    loop : AdaptiveLoop, optional
        Its box projection gives the bounds when ``bounds`` is not given.
    bounds : (array_like, array_like), optional
        (lower, upper), one entry per parameter; infinite entries are not drawn.
    ideal : array_like, optional
        The ideal values θ* (e.g. the benchmark's k* = a_m − a, k_r* = b_m), one per
        parameter, None or NaN where unknown; drawn dashed in the parameter's colour.
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Lines carry gids ``theta[name]``, ``ideal[name]``, ``lower[name]`` and ``upper[name]``.

    Raises
    ------
    InvalidValueError
        ``bounds`` that is not a (lower, upper) pair of one value per parameter, or an
        unusable ``index`` or ``ax``.
    """
    _require("result", result, SimResult, "a SimResult from raclab.simulate")
    i = _index("index", index, len(result))
    q = result.theta_hat.shape[2]
    names = list(result.parameter_names) or [f"θ{j + 1}" for j in range(q)]
    if bounds is None and loop is not None:
        bounds = _projection_bounds(loop, q)
    if bounds is not None:
        if not (isinstance(bounds, (tuple, list)) and len(bounds) == 2):
            raise invalid_value("bounds", "a (lower, upper) pair", bounds)
        lower, upper = _vector("bounds[0]", bounds[0], q), _vector("bounds[1]", bounds[1], q)
    ideal = None if ideal is None else _vector("ideal", ideal, q)
    figure, (panel,) = _axes(ax, 1, (8.0, 4.0))
    for j, name in enumerate(names):
        line, = panel.plot(result.t, result.theta_hat[i, :, j], lw=1.5, label=f"{name}(t)",
                           gid=f"theta[{name}]")
        color = line.get_color()
        if ideal is not None and np.isfinite(ideal[j]):
            panel.axhline(ideal[j], color=color, ls="--", lw=1.1, gid=f"ideal[{name}]",
                          label=f"{name}* = {format_value(ideal[j])}")
        if bounds is not None:
            for which, value in (("lower", lower[j]), ("upper", upper[j])):
                if np.isfinite(value):
                    panel.axhline(value, color=color, ls=":", lw=1.0, alpha=0.8,
                                  gid=f"{which}[{name}]")
    if bounds is not None:
        text = ", ".join(f"{n} ∈ [{format_value(lo)}, {format_value(hi)}]"
                         for n, lo, hi in zip(names, lower, upper))
        panel.set_title(f"parameter estimates; projection (dotted): {text}", fontsize="medium")
    else:
        panel.set_title("parameter estimates", fontsize="medium")
    panel.set_xlabel("t (s)")
    panel.set_ylabel("θ̂")
    panel.grid(True, alpha=0.3)
    panel.legend(loc="best", fontsize="small", ncol=2)
    return figure


# -- residual set (spec section 7) -------------------------------------------------------------
def residual_set(bound, result, index: int = 0, *, theta_star, ax=None):
    """The residual set c_e‖e‖² + c_θ‖θ̃‖² <= c_0 against the run's (‖e(t)‖, ‖θ̂(t) − θ*‖).

    Outside the set V decreases (spec section 7). With Γ in the bound, the ultimate bounds
    limsup ‖e‖ and limsup ‖θ̃‖ are drawn as dashed lines.

    Parameters
    ----------
    bound : UltimateBound
        From :func:`raclab.lyapunov.ultimate_bound` (or ``Verdict.ultimate_bound``).
    result : SimResult
    index : int
    theta_star : array_like
        The ideal parameters θ* (θ̃ = θ̂ − θ*).
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
        Gids: ``residual_set`` (the filled set; its boundary line ``residual_boundary``),
        ``trajectory``, ``start``, ``end``, ``ultimate_bound_e``, ``ultimate_bound_theta``.

    Raises
    ------
    InvalidValueError
        A ``theta_star`` without one finite value per parameter, or an unusable ``index`` or
        ``ax``.
    """
    _require("bound", bound, UltimateBound, "an UltimateBound (raclab.lyapunov.ultimate_bound)")
    _require("result", result, SimResult, "a SimResult from raclab.simulate")
    i = _index("index", index, len(result))
    q = result.theta_hat.shape[2]
    theta_star = _vector("theta_star", theta_star, q)
    if not np.isfinite(theta_star).all():
        raise invalid_value("theta_star", f"{q} finite numbers", theta_star)
    e = result.error_norm[i]
    theta_error = np.linalg.norm(result.theta_hat[i] - theta_star, axis=1)
    recorded = np.isfinite(e) & np.isfinite(theta_error)
    e, theta_error = e[recorded], theta_error[recorded]
    figure, (panel,) = _axes(ax, 1, (6.5, 5.5))
    e_radius, theta_radius = bound.error_radius, bound.parameter_error_radius
    s = np.linspace(0.0, e_radius, 400)
    boundary = np.sqrt(np.maximum(bound.c_0 - bound.c_e * s ** 2, 0.0) / bound.c_theta)
    panel.fill_between(s, 0.0, boundary, color="tab:green", alpha=0.2, gid="residual_set",
                       label="residual set c_e‖e‖² + c_θ‖θ̃‖² ≤ c_0")
    panel.plot(s, boundary, color="tab:green", lw=1.2, gid="residual_boundary")
    panel.plot(e, theta_error, lw=1.0, color="tab:blue", gid="trajectory",
               label="run (‖e(t)‖, ‖θ̂(t) − θ*‖)")
    if e.size:
        panel.plot(e[:1], theta_error[:1], "o", color="tab:blue", gid="start", label="t = 0")
        panel.plot(e[-1:], theta_error[-1:], "s", color="tab:blue", gid="end",
                   label=f"t = {format_value(result.t[recorded][-1])} s")
    if bound.Gamma is not None:
        panel.axvline(bound.asymptotic_error_bound, color="0.3", ls="--", lw=1.0,
                      gid="ultimate_bound_e",
                      label=f"limsup ‖e‖ ≤ {format_value(bound.asymptotic_error_bound)}")
        panel.axhline(bound.asymptotic_parameter_error_bound, color="0.3", ls=":", lw=1.0,
                      gid="ultimate_bound_theta",
                      label=f"limsup ‖θ̃‖ ≤ {format_value(bound.asymptotic_parameter_error_bound)}")
    panel.set_xlabel("‖e‖")
    panel.set_ylabel("‖θ̃‖ = ‖θ̂ − θ*‖")
    right = [e_radius] + ([float(e.max())] if e.size else [])
    top = [theta_radius] + ([float(theta_error.max())] if e.size else [])
    if bound.Gamma is not None:
        right.append(bound.asymptotic_error_bound)
        top.append(bound.asymptotic_parameter_error_bound)
    panel.set_xlim(0.0, 1.08 * max(right))
    panel.set_ylim(0.0, 1.25 * max(top))  # room for the legend above the set
    panel.set_title(f"residual set (spec section 7): ‖e‖ ≤ {format_value(e_radius)}, "
                    f"‖θ̃‖ ≤ {format_value(theta_radius)} in it", fontsize="medium")
    panel.legend(loc="upper right", fontsize="small", ncol=2)
    panel.grid(True, alpha=0.3)
    return figure



@plot.register(SimResult)
def _plot_sim_result(result, index: int = 0, *, kind: str = "response", loop=None, ax=None):
    """Draw scenario ``index`` of ``result`` and return the Figure.

    ``kind="response"``: x, x_m, e and u (:func:`time_response`; ``loop`` gives the
    saturation limit); ``kind="parameters"``: θ̂(t) (:func:`parameter_trajectories`;
    ``loop`` gives the projection bounds).
    """
    if kind == "response":
        return time_response(result, index, loop=loop, ax=ax)
    if kind == "parameters":
        return parameter_trajectories(result, index, loop=loop, ax=ax)
    raise invalid_value("kind", "'response' or 'parameters'", kind)
