"""The spec's robust-adaptive analysis workflow (its section 10) as one verdict with reasons.

The flowchart of section 10, and the design rules of section 17, run in order on a scenario:

1. *uncertainty listed* — the nonparametric uncertainty the loop carries (unmodeled actuator
   and sensor dynamics, delay, saturation, rate limit, disturbances, noise); informational.
2. *boundedness* — the adaptive law needs a robust modification with a boundedness result.
   With σ-modification, state feedback and the Lyapunov (or scalar output) error, the
   section-7 ultimate-bound constants are computed (:func:`raclab.lyapunov.ultimate_bound`).
3. *projected set* — the box Ω = [lower, upper] of the projection (finite on the parameters
   the frozen loop depends on, containing the ideal gains θ* when they are known).
4. *family over Ω* — worst phase margin, gain margin (two-sided), small-gain index ρ (and
   Ms, delay margin when required) of every frozen loop in Ω
   (:func:`raclab.design.frozen_family`; parameters the frozen loop does not depend on,
   such as k_r, are held fixed); a failure is answered with the projection bound that would
   meet the requirements (:func:`raclab.design.design_projection`).
5. *simulation* — the nonlinear run with its uncertainty and saturation: status, RMS
   tracking error, control effort, time in saturation, parameter rate.
6. *along the run* — the frozen margins of θ̂(t) (:func:`raclab.frozen.frozen_trajectory`),
   the crossover movement, and V(t) against the Lyapunov envelope of step 2 (the residual
   set monitored on the real loop, unmodeled dynamics included).

Each criterion is a :class:`Criterion` row; a failing row carries a concrete redesign hint
(the flowchart's "reduce adaptation rate, filter signals, tighten projection, redesign
baseline loop"), with numbers where raclab can compute them. The frozen figures are
diagnostics, not a stability proof of the time-varying loop (spec section 5); the
boundedness row is the proof's place in the verdict.

Requirements (:mod:`raclab.requirements`; defaults, overridden by the scenario's
``[requirements]`` table, itself overridden by the ``requirements`` argument of
:func:`check`). The frozen-loop ones bound reserves, never a signed convention: the phase
reserve is min_i |PM_i|, so a very robust loop whose crossovers read PM = −163° and +165°
has a phase reserve of 163°.

========================  =======  ==========================================================
``pm_min_deg``            45       worst frozen phase reserve >= this (deg), over Ω and the run
``gm_min_db``             6        worst frozen gain reserve >= this (dB, two-sided), likewise
``rho_max``               1.0      worst small-gain index ρ <= this (ρ < 1 when it is 1)
``saturation_max``        0.05     fraction of the run with the control saturated <= this
``ms_max``                —        worst peak sensitivity Ms <= this (optional)
``delay_margin_min_s``    —        worst frozen delay margin >= this (s) (optional)
``rms_error_max``         —        RMS tracking error <= this (optional; else informational)
``parameter_rate_max``    —        max ‖θ̂'‖ <= this (optional; else informational)
========================  =======  ==========================================================
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ._format import jsonable
from ._html import format_value
from .config import Scenario
from .design import design_projection, design_projection_box, frozen_family
from .errors import RaclabError, invalid_type
from .frozen import frozen_trajectory
from .laws import (BoxProjection, DeadZone, EModification, NormBallProjection, SigmaModification,
                   SwitchingSigma)
from .loops import (FirstOrderLag, SecondOrderMode, StateSpaceDynamics, TransportDelay)
from .lyapunov import UltimateBound, ultimate_bound
from .certificates import bandwidth_separation, closed_loop_matrices, common_lyapunov, slow_variation_bound
from .requirements import DEFAULTS, REGISTRY, merged
from .signals import (BandLimitedNoise, Constant, Sampled, Sinusoids, SquareWave, Step, Sum)

__all__ = ["Criterion", "Verdict", "check", "DEFAULT_REQUIREMENTS", "OPTIONAL_REQUIREMENTS"]

#: Requirements that always apply, with their defaults (:mod:`raclab.requirements`).
DEFAULT_REQUIREMENTS = dict(DEFAULTS)
#: Requirements that apply only when given.
OPTIONAL_REQUIREMENTS = tuple(k for k in REGISTRY if k not in DEFAULTS)
_PLAIN_HINT = ("add σ-modification, e-modification or projection: a plain gradient law has no "
               "boundedness guarantee under disturbances (spec section 7)")
_SPEC_SIGMA = 0.15  # the spec's robustified leakage (section 9), offered as a starting value


# -- results ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Criterion:
    """One row of the verdict.

    Attributes
    ----------
    name : str
        What is checked; units in the name where the value has one.
    value : float, int, str or None
        The figure found (a text for informational rows; None when it was not evaluated).
    requirement : str
        What the value is held to ("informational" when nothing).
    passed : bool
        The row does not fail (a requirement met, or an informational row).
    hint : str or None
        For a failing row, the redesign the spec's flowchart prescribes, with numbers.
    detail : str
        Where or when the value occurs, or how it was obtained.
    step : str
        The flowchart step (spec section 10) the row belongs to.
    warning : bool
        An informational row whose own condition does not hold (a rate above the
        slow-variation bound, no common Lyapunov function, bands too close): not a failure,
        as nothing was required, but not a pass either (status ``"warn"``).
    """

    name: str
    value: float | int | str | None
    requirement: str
    passed: bool
    hint: str | None = None
    detail: str = ""
    step: str = ""
    warning: bool = False

    @property
    def status(self) -> str:
        """``"pass"``, ``"warn"`` or ``"fail"``."""
        return "fail" if not self.passed else ("warn" if self.warning else "pass")

    def to_dict(self) -> dict:
        value = self.value
        if isinstance(value, (np.floating, np.integer)):
            value = value.item()
        return {"name": self.name, "value": value, "requirement": self.requirement,
                "passed": bool(self.passed), "status": self.status, "hint": self.hint,
                "detail": self.detail, "step": self.step}


@dataclass(frozen=True)
class Verdict:
    """The workflow's verdict on one scenario: its criteria, in the flowchart's order.

    Attributes
    ----------
    scenario : str
        The scenario's name; ``source`` where it came from.
    criteria : tuple of Criterion
    requirements : dict
        The requirements applied (defaults merged with the scenario's and the caller's).
    ultimate_bound : UltimateBound or None
        The section-7 constants, when they could be computed.
    family : FamilyCertificate or None
        The frozen family over Ω, when there is a bounded Ω.
    simulation : dict or None
        ``SimResult.summary()`` of the run.
    trajectory : FrozenSummary or None
        The worst frozen figures along the run.
    """

    scenario: str
    source: str
    criteria: tuple
    requirements: dict
    ultimate_bound: UltimateBound | None = field(default=None, repr=False)
    family: object = field(default=None, repr=False)
    simulation: dict | None = field(default=None, repr=False)
    trajectory: object = field(default=None, repr=False)

    @property
    def passed(self) -> bool:
        """Every criterion passes."""
        return all(c.passed for c in self.criteria)

    @property
    def failed(self) -> tuple:
        """The failing criteria."""
        return tuple(c for c in self.criteria if not c.passed)

    @property
    def warnings(self) -> tuple:
        """The informational criteria whose condition does not hold."""
        return tuple(c for c in self.criteria if c.status == "warn")

    def counts(self) -> str:
        """``"17 pass, 2 warn, 1 fail"`` (of the criteria)."""
        statuses = [c.status for c in self.criteria]
        return ", ".join(f"{statuses.count(s)} {s}" for s in ("pass", "warn", "fail"))

    def __getitem__(self, name: str) -> Criterion:
        for criterion in self.criteria:
            if criterion.name == name:
                return criterion
        raise KeyError(name)

    def names(self) -> tuple:
        return tuple(c.name for c in self.criteria)

    def to_dict(self) -> dict:
        """Plain values (strict JSON after ``raclab._format.jsonable``)."""
        return jsonable({
            "scenario": self.scenario, "source": self.source, "passed": self.passed,
            "requirements": dict(self.requirements),
            "criteria": [c.to_dict() for c in self.criteria],
            "ultimate_bound": (None if self.ultimate_bound is None
                               else self.ultimate_bound.to_dict()),
            "family": None if self.family is None else self.family.to_dict(),
            "simulation": self.simulation,
            "trajectory": None if self.trajectory is None else self.trajectory.to_dict(),
        })

    def table(self, width: int = 100) -> str:
        """A readable table: result, criterion, value (and where), requirement; hints below."""
        widths = (6, 40, 28, 24)
        lines = [f"Robust-adaptive workflow check (spec section 10): {self.scenario}",
                 _row(("result", "criterion", "value", "requirement"), widths)]
        step = None
        for c in self.criteria:
            if c.step != step:
                step = c.step
                lines.append(f"-- {step}")
            value = _show(c.value) + (f" ({c.detail})" if c.detail else "")
            lines.append(_row((c.status.upper(), c.name, value, c.requirement), widths))
            if c.hint:
                lines.extend(textwrap.wrap(f"hint: {c.hint}", width, initial_indent=" " * 8,
                                           subsequent_indent=" " * 14))
        lines.append(f"verdict: {'PASS' if self.passed else 'FAIL'} ({self.counts()})")
        lines.append("Frozen figures are diagnostics, not a proof: the boundedness row carries the "
                     "time-varying loop (spec sections 5 and 10).")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        """Notebook display: the verdict banner and the criteria with their hints."""
        from .report import verdict_html

        return verdict_html(self)

    def plot(self, *, ax=None):
        """Each numeric criterion relative to its bound (:func:`raclab.plotting.verdict_overview`)."""
        from . import plotting

        return plotting.verdict_overview(self, ax=ax)


def _row(cells, widths) -> str:
    wrapped = [textwrap.wrap(str(cell), w) or [""] for cell, w in zip(cells, widths)]
    height = max(len(w) for w in wrapped)
    out = []
    for i in range(height):
        parts = [(w[i] if i < len(w) else "").ljust(width) for w, width in zip(wrapped, widths)]
        out.append("  ".join(parts).rstrip())
    return "\n".join(out)


def _show(value) -> str:
    """Four significant digits in the verdict's text; an unevaluated figure says so."""
    return format_value(value, digits=4, missing="not evaluated")


# -- the workflow ----------------------------------------------------------------------------
def check(scenario: Scenario, *, requirements: Mapping | None = None) -> Verdict:
    """Run the spec's analysis workflow (section 10) on a scenario and return its verdict.

    Parameters
    ----------
    scenario : Scenario
        From :func:`raclab.config.load_scenario` or :func:`raclab.config.parse_scenario`.
    requirements : mapping, optional
        Requirements overriding the scenario's ``[requirements]`` and the defaults (module
        docstring).

    Returns
    -------
    Verdict

    Raises
    ------
    InvalidValueError, InvalidTypeError
        Not a scenario, or an unknown or out-of-range requirement (the message names it).
    """
    if not isinstance(scenario, Scenario):
        raise invalid_type("scenario", "a raclab Scenario (raclab.config.load_scenario)", scenario)
    reqs = _requirements(scenario.requirements, requirements)
    loop = scenario.loop
    ctx = _Context(loop, reqs)
    rows = [_uncertainty(ctx)]
    bound_row, bound, model = _boundedness(ctx)
    rows.append(bound_row)
    rows.append(_projected_set(ctx))
    family_rows, family = _family(ctx)
    rows.extend(family_rows)
    result = scenario.simulate()
    rows.extend(_simulation(ctx, result))
    run_rows, summary = _along_the_run(ctx, result, bound, model)
    rows.extend(run_rows)
    rows.extend(_beyond_frozen(ctx, result))
    return Verdict(scenario=scenario.name, source=scenario.source, criteria=tuple(rows),
                   requirements=dict(reqs), ultimate_bound=bound, family=family,
                   simulation=result.summary(0), trajectory=summary)


def _requirements(table: Mapping, override: Mapping | None) -> dict:
    return merged(table, override)


class _Context:
    """What several steps share: the loop, the requirements, Ω, the ideal gains."""

    def __init__(self, loop, reqs: dict):
        self.loop = loop
        self.reqs = reqs
        self.names = list(loop.parameter_names)
        self.q = loop.parameter_count
        self.relevant = list(loop.frozen_parameters)
        self.ideal, self.ideal_note = _ideal_parameters(loop)
        self.omega, self.omega_note = _projected_box(loop)

    def gamma_text(self) -> str:
        gamma = self.loop.law.gamma
        if gamma.ndim == 0:
            return f"γ (now {float(gamma):g})"
        norm = float(np.linalg.norm(self.loop.law.gamma_matrix(self.q), 2))
        return f"Γ (now ‖Γ‖ = {norm:.4g})"

    def leakage_text(self) -> str:
        sigma = self.loop.law.modification(SigmaModification)
        if sigma is not None and sigma.sigma > 0:
            return f"increase the leakage σ (now {sigma.sigma:g})"
        return f"add leakage (σ-modification, e.g. σ = {_SPEC_SIGMA:g})"

    def scalar_gamma(self) -> float | None:
        return float(self.loop.law.gamma) if self.loop.law.gamma.ndim == 0 else None

    def theta_text(self, theta, only_relevant: bool = True) -> str:
        idx = self.relevant if only_relevant and self.relevant else range(self.q)
        return ", ".join(f"{self.names[i]} = {float(theta[i]):.4g}" for i in idx)


def _ideal_parameters(loop):
    """θ* of state feedback: A − BΛK* = A_m, BΛk_r* = B_m, Θ* = θ*_plant (or None, why)."""
    if loop.controller.kind != "state":
        return None, "output feedback: the ideal gains are not computed"
    plant, model = loop.plant, loop.reference_model
    B = plant.B * plant.input_effectiveness
    K, *_ = np.linalg.lstsq(B, plant.A - model.A, rcond=None)
    kr, *_ = np.linalg.lstsq(B, model.B, rcond=None)
    residual = max(float(np.abs(B @ K - (plant.A - model.A)).max()),
                   float(np.abs(B @ kr - model.B).max()))
    if residual > 1e-9 * (1.0 + float(np.abs(plant.A).max()) + float(np.abs(model.A).max())):
        return None, (f"the matching conditions fail (A − A_m and B_m are off the range of BΛ "
                      f"by {residual:.3g}): no ideal gains exist")
    ctrl, plant_reg = loop.controller.regressor, plant.regressor
    p = ctrl.size(plant.order)
    if p == 0 and plant_reg.size(plant.order) == 0:
        theta_c = np.zeros(0)
    elif not plant_reg.terms:
        theta_c = np.zeros(p)
    elif _same_regressor(ctrl, plant_reg):
        theta_c = np.asarray(plant.theta_star, dtype=float)
    else:
        return None, "the controller's regressor differs from the plant's: Θ* is not known"
    return np.concatenate([K.ravel(), kr.ravel(), theta_c]), ""


def _same_regressor(a, b) -> bool:
    """The controller cancels the plant's φ term by term (then Θ* = θ*)."""
    def linear(r):
        return np.zeros(0) if r.linear_map is None else np.asarray(r.linear_map)

    return (a.terms == b.terms and a.function is b.function
            and np.array_equal(linear(a), linear(b)))


def _projected_box(loop):
    """Ω as (lower, upper) arrays from the box (and the ball's enclosing box), or None."""
    q = loop.parameter_count
    lower, upper = np.full(q, -math.inf), np.full(q, math.inf)
    notes = []
    box = loop.law.modification(BoxProjection)
    if box is not None:
        lower, upper = box.bounds(q)
    ball = loop.law.modification(NormBallProjection)
    if ball is not None:
        lower = np.maximum(lower, -ball.theta_max)
        upper = np.minimum(upper, ball.theta_max)
        notes.append(f"the ball ‖θ̂‖ <= {ball.theta_max:g} enters as its enclosing box "
                     "(conservative)")
    if box is None and ball is None:
        return None, ""
    return (lower, upper), "; ".join(notes)


# -- 1. uncertainty --------------------------------------------------------------------------
def _signal_bound(signal) -> float | None:
    """sup |s(t)|, or None when the signal has no hard bound (Gaussian noise)."""
    if isinstance(signal, Constant):
        return abs(signal.value)
    if isinstance(signal, Step):
        return max(abs(signal.before), abs(signal.after))
    if isinstance(signal, Sinusoids):
        return abs(signal.offset) + float(np.sum(np.abs(signal.amplitudes)))
    if isinstance(signal, SquareWave):
        return abs(signal.offset) + abs(signal.amplitude)
    if isinstance(signal, Sampled):
        return float(np.max(np.abs(signal.values)))
    if isinstance(signal, Sum):
        bounds = [_signal_bound(term) for term in signal.terms]
        return None if any(b is None for b in bounds) else float(sum(bounds))
    return None


def _signal_text(label: str, symbol: str, signal) -> str | None:
    if isinstance(signal, Constant) and signal.value == 0.0:
        return None
    if isinstance(signal, BandLimitedNoise):
        return f"{label} std {signal.std:g} (band {signal.bandwidth_rad_s:g} rad/s)"
    bound = _signal_bound(signal)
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


def _slowest_unmodeled_rad_s(loop) -> float | None:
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


def _uncertainty(ctx: _Context) -> Criterion:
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


# -- 2. boundedness --------------------------------------------------------------------------
@dataclass(frozen=True)
class _ErrorModel:
    """The section-7 matched error model of a loop, in the spec's symbols.

    ė = A_m e + B_s(θ̃ᵀω + d_s), |d_s| <= d_max, θ̂' = −Γ_s ω eᵀPB_s − σ_sΓ_sθ̂ (P from Q).
    """

    A_m: np.ndarray
    B_s: np.ndarray
    Q: np.ndarray
    gamma_s: object
    sigma_s: float
    d_max: float
    theta_star: np.ndarray


def _error_model(ctx: _Context, sigma_mod: SigmaModification):
    """The section-7 model of the loop with leakage ``sigma_mod``, or (None, why not).

    raclab's law is θ̂' = −Γωε plus modifications, and the plant error is
    ė = A_m e + BΛθ̃ᵀω + Bd. With B_s = BΛ and d_s = d/Λ (Λ > 0) this is the spec's model:
    ε = eᵀPB = eᵀPB_s/Λ (Lyapunov error) gives Γ_s = Γ/Λ; the scalar output error ε = e is
    eᵀPB_s with P = 1/(BΛ), Q = −2a_mP, and Γ_s = Γ. Leakage −σΓθ̂ is −σ_sΓ_sθ̂ with
    σ_s = σΓ/Γ_s; leakage −σθ̂ needs Γ_s = γ_s·I and gives σ_s = σ/γ_s. Projection keeps the
    proof (V̇ only decreases) when θ* lies in the set and the projection is orthogonal in
    Γ_s's metric: box clipping with a diagonal Γ, the ball with Γ = γI. Any other
    modification changes V̇, and the constants are then not the theorem's.
    """
    loop, law = ctx.loop, ctx.loop.law
    if loop.controller.kind != "state":
        return None, "output feedback is outside the section-7 error model"
    if ctx.ideal is None:
        return None, ctx.ideal_note
    plant, model = loop.plant, loop.reference_model
    lam = plant.input_effectiveness
    if lam <= 0:
        return None, "Λ < 0 is outside the section-7 error model"
    B_s = (plant.B * lam).ravel()
    if law.error == "lyapunov":
        Q = law.Q if law.Q is not None else np.eye(model.order)
        ratio = 1.0 / lam
    else:
        if B_s[0] <= 0:
            return None, "the output error with BΛ < 0 is outside the section-7 error model"
        Q = -2.0 * model.A / B_s[0]
        ratio = 1.0
    Gamma = law.gamma_matrix(ctx.q) * ratio
    scalar = np.allclose(Gamma, Gamma[0, 0] * np.eye(ctx.q), rtol=1e-12, atol=0.0)
    if sigma_mod.convention == "gamma_scaled":
        sigma_s, gamma_s = sigma_mod.sigma / ratio, Gamma
    else:
        if not scalar:
            return None, ("leakage −σθ̂ with a non-scalar Γ is not of the section-7 form −σΓθ̂ "
                          "(use convention 'gamma_scaled')")
        gamma_s = float(Gamma[0, 0])
        if gamma_s <= 0:
            return None, "Γ = 0: nothing adapts"
        sigma_s = sigma_mod.sigma / gamma_s
    others = [type(m).__name__ for m in law.modifications
              if not isinstance(m, (SigmaModification, BoxProjection, NormBallProjection))]
    if others:
        return None, f"the law also has {', '.join(others)}, outside the section-7 law"
    box, ball = law.modification(BoxProjection), law.modification(NormBallProjection)
    if box is not None:
        lower, upper = box.bounds(ctx.q)
        if not np.all((lower <= ctx.ideal) & (ctx.ideal <= upper)):
            return None, "θ* lies outside the projection box"
        if not np.allclose(Gamma, np.diag(np.diag(Gamma))):
            return None, "box clipping with a non-diagonal Γ is not an orthogonal projection"
    if ball is not None:
        if (1.0 + ball.tolerance) * float(ctx.ideal @ ctx.ideal) > ball.theta_max ** 2:
            return None, "θ* lies outside the projection ball's inner set"
        if not scalar:
            return None, "the ball projection with a non-scalar Γ is not orthogonal in Γ's metric"
    d_max = _signal_bound(loop.input_disturbance)
    if d_max is None:
        return None, "the input disturbance has no hard bound (d_max)"
    return _ErrorModel(model.A, B_s, np.atleast_2d(Q), gamma_s, sigma_s, d_max / lam,
                       ctx.ideal), ""


def _section7_bound(model: _ErrorModel) -> UltimateBound:
    return ultimate_bound(model.A_m, model.B_s, model.Q, sigma=model.sigma_s, d_max=model.d_max,
                          theta_star_norm=float(np.linalg.norm(model.theta_star)),
                          Gamma=model.gamma_s)


def _boundedness(ctx: _Context):
    """The boundedness row, the UltimateBound and its error model (both None if not computed)."""
    law = ctx.loop.law
    step = "D. boundedness"
    requirement = "a robust modification; ultimate bound (spec 7)"

    def qualitative(value, detail):
        return Criterion("boundedness", value, requirement, True, None,
                         f"{detail}; constants not computed", step), None, None

    sigma_mod = law.modification(SigmaModification)
    if sigma_mod is not None and sigma_mod.sigma > 0:
        model, why = _error_model(ctx, sigma_mod)
        if model is None:
            return qualitative(f"σ = {sigma_mod.sigma:g}", f"leakage bounds θ̂ ({why})")
        try:
            bound = _section7_bound(model)
        except RaclabError as error:
            return qualitative(f"σ = {sigma_mod.sigma:g}", f"leakage bounds θ̂ ({error})")
        detail = (f"residual-set radius of ‖e‖ (reduced model); ‖θ̃‖ <= "
                  f"{bound.parameter_error_radius:.4g}, limsup ‖e‖ <= "
                  f"{bound.asymptotic_error_bound:.4g}; σ_s = {model.sigma_s:.4g}, d_max = "
                  f"{model.d_max:g}, ‖θ*‖ = {bound.theta_star_norm:.4g}")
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


def _sigma_suggestion(ctx: _Context) -> str:
    """The ultimate bound the spec's σ = 0.15 would give this loop (a starting value)."""
    model, _ = _error_model(ctx, SigmaModification(_SPEC_SIGMA))
    if model is None:
        return ""
    try:
        bound = _section7_bound(model)
    except RaclabError:
        return ""
    return (f"; e.g. σ = {_SPEC_SIGMA:g} (the spec's robustified value) gives a residual-set "
            f"radius ‖e‖ <= {bound.error_radius:.4g} and ‖θ̃‖ <= "
            f"{bound.parameter_error_radius:.4g}")


# -- 3. projected set ------------------------------------------------------------------------
_NO_PROJECTION_HINT = ("add a projection set chosen from the margin requirements "
                       "(raclab design projection)")


def _projected_set(ctx: _Context) -> Criterion:
    step = "E. projected set"
    requirement = "bounded on the loop parameters; contains θ*"
    if ctx.omega is None:
        hint = _NO_PROJECTION_HINT + _projection_suggestion(ctx)
        return Criterion("projected set", "none", requirement, False, hint,
                         "no box or ball projection", step)
    lower, upper = ctx.omega
    text = ", ".join(f"{ctx.names[i]} in [{lower[i]:g}, {upper[i]:g}]" for i in range(ctx.q))
    unbounded = [ctx.names[j] for j in ctx.relevant
                 if not (math.isfinite(lower[j]) and math.isfinite(upper[j]))]
    if unbounded:
        hint = (f"give {', '.join(unbounded)} finite bounds chosen from the margin requirements "
                "(raclab design projection)" + _projection_suggestion(ctx))
        return Criterion("projected set", text, requirement, False, hint,
                         f"{', '.join(unbounded)} unbounded", step)
    notes = [ctx.omega_note] if ctx.omega_note else []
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


def _projection_suggestion(ctx: _Context) -> str:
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


# -- 4. frozen family over Ω -----------------------------------------------------------------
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


def _family_box(ctx: _Context):
    """Ω restricted to the loop's parameters (the others fixed inside their bounds)."""
    lower, upper = ctx.omega
    theta = np.clip(np.array(ctx.loop.theta0, dtype=float), lower, upper)
    lo, hi = theta.copy(), theta.copy()
    lo[ctx.relevant], hi[ctx.relevant] = lower[ctx.relevant], upper[ctx.relevant]
    return lo, hi


def _family_checks(ctx: _Context, family) -> list:
    """(requirement, row name, worst value, θ̄ where, requirement text, met) per requirement:
    each frozen-loop requirement against the worst reserve over Ω."""
    out = [("stability", "family: frozen loops unstable", family.unstable_count,
            family.unstable_example, "0 (every frozen loop stable)", not family.any_unstable)]
    for key, bound in ctx.reqs.items():
        requirement = REGISTRY[key]
        if not requirement.frozen:
            continue
        worst = family.worst[requirement.figure]
        out.append((requirement.name, f"family: worst {_ROW_NAMES[key]}", worst.value,
                    worst.theta, requirement.text(bound), requirement.met(worst.value, bound)))
    return out


# the rows' names of the frozen-loop requirements (over Ω and along the run)
_ROW_NAMES = {"pm_min_deg": "phase reserve (deg)", "gm_min_db": "gain reserve (dB)",
              "rho_max": "small-gain index rho", "ms_max": "peak sensitivity Ms",
              "delay_margin_min_s": "delay margin (s)"}


def _family(ctx: _Context):
    step = "F-H. frozen family over Ω"
    bounded = ctx.omega is not None and all(
        math.isfinite(ctx.omega[0][j]) and math.isfinite(ctx.omega[1][j]) for j in ctx.relevant)
    if not bounded:
        return [Criterion("family: frozen loops over Ω", None, "a bounded Ω", False,
                          "define a bounded projected set first (see 'projected set')",
                          "", step)], None
    lo, hi = _family_box(ctx)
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


def _point_failures(ctx: _Context, theta) -> list:
    """The requirements the frozen loop at θ̄ fails (empty: it meets them all)."""
    family = frozen_family(ctx.loop, points=np.asarray(theta, dtype=float)[None, :])
    return [requirement for requirement, *_, ok in _family_checks(ctx, family) if not ok]


def _raise_lower_bound(ctx: _Context, j: int, theta, lower: float, anchor: float):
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


def _tighten_hint(ctx: _Context, lo, hi, family) -> str:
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


# -- 5. nonlinear simulation -----------------------------------------------------------------
def _simulation(ctx: _Context, result) -> list:
    step = "J. nonlinear simulation"
    reqs, loop = ctx.reqs, ctx.loop
    m = {name: float(values[0]) for name, values in result.metrics.items()}
    status = str(result.status[0])
    rows = []
    if status == "ok":
        rows.append(Criterion("simulation: status", status, "ok (not diverged)", True, None,
                              f"t_final = {result.t_final:g} s", step))
    else:
        at = float(result.diverged_at_s[0])
        rows.append(Criterion(
            "simulation: status", status, "ok (not diverged)", False,
            f"the run diverged at t = {at:.4g} s: {ctx.leakage_text()}, reduce "
            f"{ctx.gamma_text()} and project θ̂ onto a set whose frozen loops keep their margins",
            f"at t = {at:.4g} s", step))
    sigma = loop.law.modification(SigmaModification)
    if "rms_error_max" in reqs:
        ok = REGISTRY["rms_error_max"].met(m["rms_error"], reqs["rms_error_max"])
        if sigma is not None and sigma.sigma > 0:
            fix = (f"leakage biases the estimates: reduce σ (now {sigma.sigma:g}) or use "
                   "e-modification, which fades with the error")
        else:
            fix = (f"raise {ctx.gamma_text()} moderately or speed up the baseline loop, keeping "
                   "the frozen margins")
        rows.append(Criterion("simulation: RMS tracking error", m["rms_error"],
                              f"<= {reqs['rms_error_max']:g}", ok, None if ok else fix,
                              f"max |e| = {m['max_error']:.4g}", step))
    else:
        rows.append(Criterion("simulation: RMS tracking error", m["rms_error"], "informational",
                              True, None, f"max |e| = {m['max_error']:.4g}", step))
    rows.append(Criterion("simulation: RMS control effort", m["rms_control"], "informational",
                          True, None, f"max |u| = {m['max_abs_control']:.4g}", step))
    limit = reqs["saturation_max"]
    saturated = m["saturated_fraction"]
    ok = REGISTRY["saturation_max"].met(saturated, limit)
    u_max = loop.actuator.u_max
    rows.append(Criterion(
        "simulation: time saturated (fraction)", saturated, f"<= {limit:g}", ok,
        None if ok else (f"reduce {ctx.gamma_text()} or widen the actuator limits "
                         f"(|u| <= {u_max:g} now): saturation invalidates the matching argument "
                         "(spec section 8)"),
        "no actuator limit" if not math.isfinite(u_max) else f"|u| <= {u_max:g}", step))
    rate = m["parameter_rate_max"]
    detail = f"RMS {m['parameter_rate_rms']:.4g}"
    if "parameter_rate_max" in reqs:
        bound = reqs["parameter_rate_max"]
        ok = REGISTRY["parameter_rate_max"].met(rate, bound)
        gamma = ctx.scalar_gamma()
        scaled = (f" to about γ = {gamma * bound / rate:.3g} (now {gamma:g}; the rate bound "
                  "scales with Γ, spec section 8)") if gamma and rate > 0 else ""
        rows.append(Criterion("simulation: max parameter rate", rate, f"<= {bound:g}", ok,
                              None if ok else f"reduce γ{scaled} or filter the regressor",
                              detail, step))
    else:
        rows.append(Criterion("simulation: max parameter rate", rate, "informational",
                              True, None, detail, step))
    return _failed_if_diverged(rows, result)


def _failed_if_diverged(rows: list, result) -> list:
    """A diverged run proves nothing: every one of its rows fails, its figures said to cover
    the time before the divergence only."""
    if result.status[0] == "ok":
        return rows
    at = float(result.diverged_at_s[0])
    note = f"until the divergence at t = {at:.4g} s only"
    return [row if not row.passed else dataclasses.replace(
        row, passed=False, warning=False, requirement=f"{row.requirement}; a run that ran to "
        "its end", detail=f"{row.detail}; {note}" if row.detail else note,
        hint="the run diverged: this figure says nothing about the loop (see 'simulation: "
        "status')") for row in rows]


# -- 6. monitoring along the run ------------------------------------------------------------
def _along_the_run(ctx: _Context, result, bound, model):
    step = "K. monitoring along the run"
    reqs = ctx.reqs
    finite = np.all(np.isfinite(result.theta_hat[0]), axis=1)
    if not np.any(finite):
        return [Criterion("run: frozen loops along θ̂(t)", None, "a recorded run", False,
                          "the run diverged before its first sample: add leakage and reduce γ",
                          "", step)], None
    trajectory = frozen_trajectory(ctx.loop, result)
    s = trajectory.summary()

    def theta_at(t):
        i = int(np.argmin(np.abs(trajectory.t - t)))
        return ctx.theta_text(trajectory.theta_hat[i])

    def fix(t):
        return (f"reduce {ctx.gamma_text()} or {ctx.leakage_text()} so that θ̂ stays where the "
                f"frozen loop keeps its reserve (worst at t = {t:.4g} s, {theta_at(t)})")

    rows = []
    unstable_at = s.first_frozen_unstable_at_s
    if math.isnan(unstable_at):
        rows.append(Criterion("run: first frozen-unstable time (s)", "never", "never", True, None,
                              f"{trajectory.t.size} instants", step))
    else:
        rows.append(Criterion(
            "run: first frozen-unstable time (s)", unstable_at, "never", False,
            f"the frozen loop is unstable from t = {unstable_at:.4g} s ({theta_at(unstable_at)}): "
            f"reduce {ctx.gamma_text()}, {ctx.leakage_text()} and project θ̂ onto a set whose "
            "frozen loops are stable",
            f"at {theta_at(unstable_at)}", step))
    worst = {"pm_min_deg": (s.worst_phase_reserve_deg, s.worst_phase_reserve_at_s),
             "gm_min_db": (s.worst_gain_reserve_db, s.worst_gain_reserve_at_s),
             "rho_max": (s.worst_small_gain_index, s.worst_small_gain_index_at_s),
             "ms_max": (s.worst_peak_sensitivity, s.worst_peak_sensitivity_at_s),
             "delay_margin_min_s": (s.worst_delay_margin_s, s.worst_delay_margin_at_s)}
    for key, (value, at) in worst.items():
        if key not in reqs:
            continue
        requirement = REGISTRY[key]
        ok = requirement.met(value, reqs[key])
        rows.append(Criterion(f"run: worst frozen {_ROW_NAMES[key]}", value,
                              requirement.text(reqs[key]), ok, None if ok else fix(at),
                              f"t = {at:.4g} s", step))
    corner = _slowest_unmodeled_rad_s(ctx.loop)
    crossover = (f"{s.crossover_min_rad_s:.4g} .. {s.crossover_max_rad_s:.4g}"
                 if math.isfinite(s.crossover_max_rad_s) else "none")
    rows.append(Criterion("run: gain crossover range (rad/s)", crossover, "informational", True,
                          None, "" if corner is None else
                          f"slowest unmodeled dynamics at {corner:.4g} rad/s", step))
    envelope = _envelope_row(ctx, result, bound, model, step)
    if envelope is not None:
        rows.append(envelope)
    return _failed_if_diverged(rows, result), s


def _envelope_row(ctx: _Context, result, bound, model, step):
    """V(t) of the real run against the section-7 comparison envelope of the reduced model."""
    if bound is None or model is None:
        return None
    finite = np.all(np.isfinite(result.theta_hat[0]), axis=1) & np.all(
        np.isfinite(result.x[0]), axis=1)
    t = result.t[finite]
    e = (result.x[0] - result.x_m[0])[finite]
    theta_tilde = result.theta_hat[0][finite] - model.theta_star
    V = np.atleast_1d(bound.lyapunov_function(e, theta_tilde))
    envelope = np.atleast_1d(bound.envelope(t, V[0]))
    ratio = V / np.maximum(envelope, np.finfo(float).tiny)
    i = int(np.argmax(ratio))
    worst = float(ratio[i])
    ok = worst <= 1.0 + 1e-6
    hint = None if ok else (
        f"the real loop leaves the reduced model's Lyapunov envelope at t = {t[i]:.4g} s: the "
        "unmodeled dynamics or saturation break the matched error model; reduce "
        f"{ctx.gamma_text()} or filter the regressor")
    return Criterion("run: V(t) / Lyapunov envelope (max)", worst, "<= 1 (residual set, spec 7)",
                     ok, hint, f"t = {t[i]:.4g} s; limsup V <= {bound.asymptotic_V:.4g}", step)


#: The factor "≪" means in the bandwidth-separation row (a rule of thumb: the spec gives
#: none, "not a universal theorem expressed by one scalar inequality"): below it, WARN.
SEPARATION_RATIO = 5.0

# what a certificate raises when the loop is outside its assumptions (a delay, an unstable
# frozen corner, a diverged run): reported on its row, the verdict goes on
_NUMERICAL = (RaclabError, ValueError, np.linalg.LinAlgError)


def _beyond_frozen(ctx: _Context, result) -> list:
    """Spec section 5, section 8 and Problem 2: what frozen margins cannot show, reported.

    Informational rows (they strengthen the case when they hold, and say why it is weaker
    when they do not): a common quadratic Lyapunov function over the corners of Ω, the
    slow-variation rate bound against the simulated ‖θ̂'‖, and the bandwidth separation at
    the corner of Ω with the largest gains.
    """
    step = "L. beyond frozen margins"
    if ctx.omega is None:
        return [Criterion("beyond frozen margins", "not evaluated", "informational", True, None,
                          "needs a projected set Ω for its corners", step)]
    rows = []
    lo, hi = _family_box(ctx)
    corners = np.array(np.meshgrid(*[[a, b] if a < b else [a] for a, b in zip(lo, hi)],
                                   indexing="ij")).reshape(len(lo), -1).T
    try:
        cqlf = common_lyapunov(closed_loop_matrices(ctx.loop, corners, realization="states"))
        rows.append(Criterion(
            "CQLF over the corners of Ω", "found" if cqlf.feasible else "none",
            "informational (spec Problem 2)", True,
            None, cqlf.statement, step, warning=not cqlf.feasible))
    except _NUMERICAL as error:
        rows.append(Criterion("CQLF over the corners of Ω", "not evaluated", "informational",
                              True, None, str(error), step))
    try:
        slow = slow_variation_bound(ctx.loop, lo, hi, result=result, realization="states")
        rows.append(Criterion(
            "slow variation: allowed rate", _show(slow.allowed_rate),
            "informational (frozen-Lyapunov bound, Desoer 1969)", True, None,
            f"simulated max ‖θ̂'‖ = {_show(slow.simulated_max_rate)}: "
            + ("within the bound" if slow.satisfied else "above it: the frozen stability "
               "of each θ̄ does not carry over by this argument"), step,
            warning=not slow.satisfied))
    except _NUMERICAL as error:
        rows.append(Criterion("slow variation: allowed rate", "not evaluated",
                              "informational", True, None, str(error), step))
    try:
        band = bandwidth_separation(ctx.loop, hi, required_ratio=SEPARATION_RATIO)
        rows.append(Criterion(
            "bandwidth separation (largest gains)",
            f"ω_cl/ω_cmd = {_show(band.command_ratio)}, ω_un/ω_cl = "
            f"{_show(band.unmodeled_ratio)}",
            f"informational (ω_cmd ≪ ω_cl ≪ ω_unmodeled, spec section 8: each ratio >= "
            f"{SEPARATION_RATIO:g})", True, None,
            f"ω_cmd = {_show(band.command_bandwidth_rad_s)}, ω_cl = {_show(band.closed_loop_bandwidth_rad_s)}, "
            f"ω_unmodeled = {_show(band.unmodeled_bandwidth_rad_s)} rad/s", step,
            warning=not band.separated))
    except _NUMERICAL as error:
        rows.append(Criterion("bandwidth separation (largest gains)", "not evaluated",
                              "informational", True, None, str(error), step))
    return rows
