"""Steps B–D of the workflow: the nonparametric uncertainty the loop carries (listed), and
the boundedness argument of its adaptive law (the section-7 ultimate bound when it applies)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import RaclabError
from ..laws import DeadZone, EModification, SigmaModification, SwitchingSigma
from ..loops import FirstOrderLag, SecondOrderMode, StateSpaceDynamics, TransportDelay
from ..signals import BandLimitedNoise, Constant, Sinusoids
from ._context import SPEC_SIGMA, Context
from .reduced_model import error_model, signal_bound
from .verdict import Criterion

_PLAIN_HINT = ("add σ-modification, e-modification or projection: a plain gradient law has no "
               "boundedness guarantee under disturbances (spec section 7)")


# -- B. uncertainty listed -------------------------------------------------------------------
def _signal_text(label: str, symbol: str, signal) -> str | None:
    if isinstance(signal, Constant) and signal.value == 0.0:
        return None
    if isinstance(signal, BandLimitedNoise):
        return f"{label} std {signal.std:g} (band {signal.bandwidth_rad_s:g} rad/s)"
    bound = signal_bound(signal)
    if bound == 0.0:
        return None
    text = f"{label} |{symbol}| <= {bound:g}" if bound is not None else label
    if isinstance(signal, Sinusoids) and signal.frequencies_rad_s:
        text += " at " + ", ".join(f"{w:g}" for w in signal.frequencies_rad_s) + " rad/s"
    return text


def _element_text(where: str, element) -> str:
    if isinstance(element, FirstOrderLag):
        return f"{where} lag tau = {element.tau:g} s"
    if isinstance(element, SecondOrderMode):
        return f"{where} mode wn = {element.wn:.4g} rad/s, zeta = {element.zeta:.3g}"
    if isinstance(element, TransportDelay):
        return f"{where} delay {element.seconds:g} s"
    return f"{where} state-space block ({element.A.shape[0]} states)"


def slowest_unmodeled_rad_s(loop) -> float | None:
    """The lowest corner frequency of the unmodeled dynamics (where Δm stops being small)."""
    corners = []
    for element in loop.actuator.dynamics + loop.sensor.dynamics:
        if isinstance(element, FirstOrderLag):
            corners.append(1.0 / element.tau)
        elif isinstance(element, SecondOrderMode):
            corners.append(element.wn)
        elif isinstance(element, TransportDelay) and element.seconds > 0:
            corners.append(1.0 / element.seconds)
        elif isinstance(element, StateSpaceDynamics):
            corners.append(float(np.min(np.abs(np.linalg.eigvals(element.A)))))
    if loop.sample_period_s is not None:
        # the ZOH of a sampled controller, as its half-sample delay: corner 2/T_s
        corners.append(1.0 / loop.sampling_delay_s)
    return min(corners) if corners else None


def uncertainty_row(ctx: Context) -> Criterion:
    loop = ctx.loop
    items = [_element_text("actuator", e) for e in loop.actuator.dynamics]
    items += [_element_text("sensor", e) for e in loop.sensor.dynamics]
    if loop.sample_period_s is not None:
        items.append(f"sampled controller T_s = {loop.sample_period_s * 1e3:g} ms, "
                     f"ZOH ≈ delay T_s/2 = {loop.sampling_delay_s:g} s")
    if math.isfinite(loop.actuator.u_max):
        items.append(f"saturation |u| <= {loop.actuator.u_max:g}")
    if math.isfinite(loop.actuator.rate_limit):
        items.append(f"rate limit |du/dt| <= {loop.actuator.rate_limit:g}")
    for label, symbol, signal in (("input disturbance", "d", loop.input_disturbance),
                                  ("output disturbance", "d_y", loop.output_disturbance),
                                  ("measurement noise", "n", loop.noise)):
        text = _signal_text(label, symbol, signal)
        if text:
            items.append(text)
    learnable = ", ".join(ctx.names)
    if not (loop.actuator.dynamics or loop.sensor.dynamics or loop.sample_period_s is not None):
        detail = (f"learnable: {learnable}; no unmodeled dynamics modeled, so the frozen figures "
                  "describe the reduced model only (spec section 17)")
    else:
        detail = f"learnable: {learnable}"
    return Criterion("uncertainty listed", "; ".join(items) if items else "none",
                     "informational", True, None, detail, "B. nonparametric uncertainty")


# -- D. boundedness --------------------------------------------------------------------------
def boundedness_row(ctx: Context):
    """The boundedness row, the UltimateBound and its error model (both None if not computed)."""
    law = ctx.loop.law
    step = "D. boundedness"
    requirement = "a robust modification; ultimate bound (spec 7)"

    def qualitative(value, detail):
        return Criterion("boundedness", value, requirement, True, None,
                         f"{detail}; constants not computed", step), None, None

    sigma_mod = law.modification(SigmaModification)
    if sigma_mod is not None and sigma_mod.sigma > 0:
        fit = error_model(ctx.loop, sigma_mod)
        model, why = fit.model, fit.reason
        if model is None:
            return qualitative(f"σ = {sigma_mod.sigma:g}", f"leakage bounds θ̂ ({why})")
        try:
            bound = model.ultimate_bound()
        except RaclabError as error:
            return qualitative(f"σ = {sigma_mod.sigma:g}", f"leakage bounds θ̂ ({error})")
        detail = (f"residual-set radius of ‖e‖ (reduced model); ‖θ̃‖ <= "
                  f"{bound.parameter_error_radius:.4g}, limsup ‖e‖ <= "
                  f"{bound.asymptotic_error_bound:.4g}; σ_s = {_numbers(model.sigma_s)}, "
                  f"d_max = {model.d_max:.4g}, ‖θ*‖ = {_numbers(bound.theta_star_norm)}")
        if model.inputs > 1:
            detail += " (σ_s and ‖θ*‖ per input column)"
        return Criterion("boundedness", bound.error_radius, requirement, True, None, detail,
                         step), bound, model
    if (mod := law.modification(EModification)) is not None and mod.nu > 0:
        return qualitative(f"e-modification ν = {mod.nu:g}", "bounded (Narendra & Annaswamy 1987)")
    if (mod := law.modification(SwitchingSigma)) is not None and mod.sigma0 > 0:
        return qualitative(f"switching σ0 = {mod.sigma0:g}", "bounded (Ioannou & Tsakalis 1986)")
    if (mod := law.modification(DeadZone)) is not None and mod.width > 0:
        return qualitative(f"dead zone {mod.width:g}", "bounded when the width exceeds the error "
                           "the disturbance and the unmodeled dynamics cause")
    if ctx.omega is not None:
        hint = ("add σ-modification (leakage) or e-modification: projection keeps θ̂ in Ω, but "
                "without leakage the estimates can drift to its bounds and no ultimate bound is "
                "certified (spec section 7)" + _sigma_suggestion(ctx))
        return Criterion("boundedness", "projection only, σ = 0", requirement, False, hint,
                         "no leakage term", step), None, None
    return Criterion("boundedness", "plain gradient law", requirement, False, _PLAIN_HINT,
                     "no robust modification", step), None, None


def _numbers(value) -> str:
    """A number, or the numbers of an array, to 4 significant digits."""
    return ", ".join(f"{v:.4g}" for v in np.atleast_1d(value))


def _sigma_suggestion(ctx: Context) -> str:
    """The ultimate bound the spec's σ = 0.15 would give this loop (a starting value)."""
    model = error_model(ctx.loop, SigmaModification(SPEC_SIGMA)).model
    if model is None:
        return ""
    try:
        bound = model.ultimate_bound()
    except RaclabError:
        return ""
    return (f"; e.g. σ = {SPEC_SIGMA:g} (the spec's robustified value) gives a residual-set "
            f"radius ‖e‖ <= {bound.error_radius:.4g} and ‖θ̃‖ <= "
            f"{bound.parameter_error_radius:.4g}")

