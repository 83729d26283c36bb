"""Step A of the workflow: the reduced model and its matched parameters, read off a loop.

What every later step (and :mod:`raclab.report`) needs to know about a loop before judging
it, each as a named result:

* :func:`ideal_parameters` — the ideal gains θ* that match the plant to the reference model
  (:class:`IdealParameters`, or why they are not known);
* :func:`projected_box` — the projected set Ω of the law as a box (:class:`ProjectedBox`);
* :func:`signal_bound` — sup |s(t)| of a disturbance or reference signal;
* :func:`error_model` — the loop as the spec's section-7 matched error model
  (:class:`MatchedErrorModel`), from which :meth:`MatchedErrorModel.ultimate_bound` gives
  the Lyapunov ultimate-bound constants; or why the loop is outside that model
  (:class:`ErrorModelFit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._format import PlainFields
from .._values import ValueEquality
from ..laws import BoxProjection, NormBallProjection, SigmaModification
from ..loops import MultiInputLoop
from ..lyapunov import UltimateBound, ultimate_bound
from ..signals import Constant, Sampled, Sinusoids, SquareWave, Step, Sum

__all__ = ["IdealParameters", "ideal_parameters", "ProjectedBox", "projected_box",
           "signal_bound", "MatchedErrorModel", "ErrorModelFit", "error_model"]


# -- the ideal gains θ* ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class IdealParameters(PlainFields, ValueEquality):
    """The ideal parameters θ* of a loop, in the order of ``loop.parameter_names``.

    Attributes
    ----------
    theta : numpy.ndarray or None
        θ* (feedback gains, feedforward gains, then the regressor's Θ*); None when they
        are not known.
    note : str
        Why θ* is not known (empty when it is).
    """

    theta: np.ndarray | None
    note: str


def ideal_parameters(loop) -> IdealParameters:
    """θ* of a state-feedback loop: A − BΛK* = A_m, BΛk_r* = B_m and Θ* = θ*_plant (a
    multi-input loop: K* m×n, BΛK_r* + B_c = B_m, Θ* p×m, in θ̂'s order column by column).

    Parameters
    ----------
    loop : AdaptiveLoop or MultiInputLoop

    Returns
    -------
    IdealParameters
        θ* when the matching conditions hold and the controller's regressor is the
        plant's; otherwise None and the reason (output feedback, matching conditions
        off the range of BΛ, a different regressor).
    """
    multi_input = isinstance(loop, MultiInputLoop)  # state feedback
    if not multi_input and loop.controller.kind != "state":
        return IdealParameters(None, "output feedback: the ideal gains are not computed")
    plant, model = loop.plant, loop.reference_model
    B = plant.B * plant.input_effectiveness
    # several inputs: BΛ K_r* + B_c = B_m (the commands that enter the plant directly)
    commands = model.B - loop.command_input if multi_input else model.B
    K, *_ = np.linalg.lstsq(B, plant.A - model.A, rcond=None)
    kr, *_ = np.linalg.lstsq(B, commands, rcond=None)
    residual = max(float(np.abs(B @ K - (plant.A - model.A)).max()),
                   float(np.abs(B @ kr - commands).max()))
    if residual > 1e-9 * (1.0 + float(np.abs(plant.A).max()) + float(np.abs(model.A).max())):
        return IdealParameters(None, f"the matching conditions fail (A − A_m and B_m are off "
                               f"the range of BΛ by {residual:.3g}): no ideal gains exist")
    ctrl, plant_reg = (loop.regressor if multi_input else loop.controller.regressor), plant.regressor
    p, m = ctrl.size(plant.order), B.shape[1]
    if p == 0 and plant_reg.size(plant.order) == 0:
        theta_c = np.zeros((0, m))
    elif not plant_reg.terms:
        theta_c = np.zeros((p, m))
    elif _same_regressor(ctrl, plant_reg):
        theta_c = np.asarray(plant.theta_star, dtype=float).reshape(p, m)
    else:
        return IdealParameters(None, "the controller's regressor differs from the plant's: "
                               "Θ* is not known")
    # one column per input (θ̂'s order, column by column): [K_j, K_r,j, Θ*_j]
    columns = np.vstack([K.T, kr.T.reshape(-1, m), theta_c])
    return IdealParameters(columns.T.ravel(), "")


def _same_regressor(a, b) -> bool:
    """The controller cancels the plant's φ term by term (then Θ* = θ*)."""
    def linear(r):
        return np.zeros(0) if r.linear_map is None else np.asarray(r.linear_map)

    return (a.terms == b.terms and a.function is b.function
            and np.array_equal(linear(a), linear(b)))


# -- the projected set Ω ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ProjectedBox(PlainFields, ValueEquality):
    """The projected set Ω of a law as the box [lower, upper] (bounds may be infinite).

    Attributes
    ----------
    lower, upper : numpy.ndarray
        One bound per parameter, in the order of ``loop.parameter_names``.
    note : str
        How Ω was obtained when it is not exactly the law's box (a norm ball enters as
        its enclosing box); empty otherwise.
    """

    lower: np.ndarray
    upper: np.ndarray
    note: str


def projected_box(loop) -> ProjectedBox | None:
    """Ω of the loop's law: its box projection, the enclosing box of its ball projection,
    or their intersection.

    Parameters
    ----------
    loop : AdaptiveLoop

    Returns
    -------
    ProjectedBox or None
        None when the law projects onto no set.
    """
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
        return None
    return ProjectedBox(lower, upper, "; ".join(notes))


# -- signal bounds ---------------------------------------------------------------------------
def signal_bound(signal) -> float | None:
    """sup |s(t)| of a signal, or None when it has no hard bound (Gaussian noise)."""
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
        bounds = [signal_bound(term) for term in signal.terms]
        return None if any(b is None for b in bounds) else float(sum(bounds))
    return None


# -- the section-7 matched error model -------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MatchedErrorModel(PlainFields, ValueEquality):
    """The section-7 matched error model of a loop, in the spec's symbols.

    ė = A_m e + B_s(θ̃ᵀω + d_s), |d_s| <= d_max, θ̂' = −Γ_s ω eᵀPB_s − σ_sΓ_sθ̂ (P from Q);
    with m inputs each column θ̂_j has its own Γ_s,j and σ_s,j (:mod:`raclab.lyapunov`).

    Attributes
    ----------
    A_m, B_s, Q : numpy.ndarray
        The reference model's matrix, the scaled input matrix BΛ (n, or n×m) and the
        Lyapunov weight.
    gamma_s : float or numpy.ndarray
        The adaptation gain of the model: a scalar γ_s or the matrix Γ_s; with several
        inputs the (m, w, w) stack of the Γ_s,j.
    sigma_s : float or numpy.ndarray
        The leakage of the model (the m σ_s,j with several inputs).
    d_max : float
        The bound of the scaled disturbance d_s = Λ⁻¹d (of ‖d_s‖ with several inputs).
    theta_star : numpy.ndarray
        The ideal parameters θ* (column by column with several inputs).
    """

    A_m: np.ndarray
    B_s: np.ndarray
    Q: np.ndarray
    gamma_s: object
    sigma_s: object
    d_max: float
    theta_star: np.ndarray

    @property
    def inputs(self) -> int:
        return 1 if self.B_s.ndim == 1 else self.B_s.shape[1]

    def ultimate_bound(self) -> UltimateBound:
        """The section-7 ultimate-bound constants (:func:`raclab.lyapunov.ultimate_bound`);
        with several inputs from the column norms ‖θ*_j‖."""
        m = self.inputs
        norm = (float(np.linalg.norm(self.theta_star)) if m == 1
                else np.linalg.norm(self.theta_star.reshape(m, -1), axis=1))
        return ultimate_bound(self.A_m, self.B_s, self.Q, sigma=self.sigma_s, d_max=self.d_max,
                              theta_star_norm=norm, Gamma=self.gamma_s)


@dataclass(frozen=True, eq=False)
class ErrorModelFit(PlainFields, ValueEquality):
    """Whether a loop is the section-7 matched error model, and the model when it is.

    Attributes
    ----------
    model : MatchedErrorModel or None
        The model; None when the loop is outside it.
    reason : str
        Why the loop is outside the model (empty when it fits).
    """

    model: MatchedErrorModel | None
    reason: str


def error_model(loop, leakage: SigmaModification | None = None) -> ErrorModelFit:
    """The loop as the spec's section-7 matched error model, with leakage ``leakage``.

    raclab's law is θ̂' = −Γωε plus modifications, and the plant error is
    ė = A_m e + BΛθ̃ᵀω + Bd. With B_s = BΛ and d_s = d/Λ (Λ > 0) this is the spec's model:
    ε = eᵀPB = eᵀPB_s/Λ (Lyapunov error) gives Γ_s = Γ/Λ; the scalar output error ε = e is
    eᵀPB_s with P = 1/(BΛ), Q = −2a_mP, and Γ_s = Γ. Leakage −σΓθ̂ is −σ_sΓ_sθ̂ with
    σ_s = σΓ/Γ_s; leakage −σθ̂ needs Γ_s = γ_s·I and gives σ_s = σ/γ_s. Projection keeps the
    proof (V̇ only decreases) when θ* lies in the set and the projection is orthogonal in
    Γ_s's metric: box clipping with a diagonal Γ, the ball with Γ = γI. Any other
    modification changes V̇, and the constants are then not the theorem's.

    A multi-input loop (ε = (PB sgnΛ)ᵀe, Λ = diag(λ_j) of known signs) is the model column
    by column: ε_j = (eᵀPB_s)_j/|λ_j|, so Γ_s,j = Γ_j/|λ_j| (Γ_j the column's gain, or the
    shared Γ) and, by the same conversion, σ_s,j; the disturbance d_s = Λ⁻¹d has
    ‖d_s‖ <= (Σ_j (d_max,j/|λ_j|)²)^½, and a ball projects each column (θ* inside it
    column by column).

    Parameters
    ----------
    loop : AdaptiveLoop or MultiInputLoop
    leakage : SigmaModification, optional
        The leakage to model: the loop's own σ-modification when not given (a different
        one answers "what bound would this σ give?").

    Returns
    -------
    ErrorModelFit
        The model, or None and why the loop is outside it (no leakage, output feedback,
        unknown θ*, Λ <= 0, another modification, θ* outside the projection, an unbounded
        disturbance, ...).
    """
    law = loop.law
    if leakage is None:
        leakage = law.modification(SigmaModification)
        if leakage is None or leakage.sigma <= 0:
            return ErrorModelFit(None, "no σ-modification: the section-7 law has leakage")
    multi_input = isinstance(loop, MultiInputLoop)
    if (multi_input and loop.has_observer) or (not multi_input and loop.controller.kind != "state"):
        return ErrorModelFit(None, "output feedback is outside the section-7 error model")
    ideal = ideal_parameters(loop)
    if ideal.theta is None:
        return ErrorModelFit(None, ideal.note)
    q = loop.parameter_count
    plant, model = loop.plant, loop.reference_model
    lam = np.atleast_1d(plant.input_effectiveness)
    if multi_input:
        # the law's sgn(Λ) makes every column the model's, whatever the sign of λ_j
        B_s, Q = plant.B * lam, law.Q if law.Q is not None else np.eye(model.order)
        ratios, size = 1.0 / np.abs(lam), loop.regressor_size
    else:
        if lam[0] <= 0:
            return ErrorModelFit(None, "Λ < 0 is outside the section-7 error model")
        B_s = (plant.B * lam[0]).ravel()
        if law.error == "lyapunov":
            Q = law.Q if law.Q is not None else np.eye(model.order)
            ratios = 1.0 / lam
        else:
            if B_s[0] <= 0:
                return ErrorModelFit(None, "the output error with BΛ < 0 is outside the "
                                     "section-7 error model")
            Q = -2.0 * model.A / B_s[0]
            ratios = np.ones(1)
        size = q
    stack = law.column_gammas(size, lam.size)  # Γ_j of each column (one for one input)
    gains = stack[:, 0, 0]
    scalar = np.allclose(stack, gains[:, None, None] * np.eye(size), rtol=1e-12, atol=0.0)
    if leakage.convention == "gamma_scaled":
        gammas, sigmas = stack * ratios[:, None, None], leakage.sigma / ratios
    else:
        if not scalar:
            return ErrorModelFit(None, "leakage −σθ̂ with a non-scalar Γ is not of the section-7 "
                                 "form −σΓθ̂ (use convention 'gamma_scaled')")
        if np.any(gains <= 0):
            return ErrorModelFit(None, "Γ = 0: nothing adapts")
        gammas = gains[:, None, None] * ratios[:, None, None] * np.eye(size)
        sigmas = leakage.sigma / (gains * ratios)
    others = [type(m).__name__ for m in law.modifications
              if not isinstance(m, (SigmaModification, BoxProjection, NormBallProjection))]
    if others:
        return ErrorModelFit(None, f"the law also has {', '.join(others)}, outside the "
                             "section-7 law")
    theta_star = ideal.theta
    box, ball = law.modification(BoxProjection), law.modification(NormBallProjection)
    if box is not None:
        lower, upper = box.bounds(q)
        if not np.all((lower <= theta_star) & (theta_star <= upper)):
            return ErrorModelFit(None, "θ* lies outside the projection box")
        if not np.allclose(stack, stack * np.eye(size)):
            return ErrorModelFit(None, "box clipping with a non-diagonal Γ is not an orthogonal "
                                 "projection")
    if ball is not None:
        columns = theta_star.reshape(lam.size, -1)
        if (1.0 + ball.tolerance) * float(np.max(np.sum(columns ** 2, axis=1))) > ball.theta_max ** 2:
            return ErrorModelFit(None, "θ* lies outside the projection ball's inner set")
        if not scalar:
            return ErrorModelFit(None, "the ball projection with a non-scalar Γ is not "
                                 "orthogonal in Γ's metric")
    disturbances = loop.input_disturbances if multi_input else (loop.input_disturbance,)
    bounds = [signal_bound(d) for d in disturbances]
    if any(b is None for b in bounds):
        return ErrorModelFit(None, "the input disturbance has no hard bound (d_max)")
    if not multi_input:
        gamma_s = gammas[0] if leakage.convention == "gamma_scaled" else float(gammas[0, 0, 0])
        return ErrorModelFit(MatchedErrorModel(model.A, B_s, np.atleast_2d(Q), gamma_s,
                                               float(sigmas[0]), bounds[0] / lam[0], theta_star), "")
    d_max = float(np.linalg.norm(np.array(bounds) / np.abs(lam)))
    return ErrorModelFit(MatchedErrorModel(model.A, B_s, np.atleast_2d(Q), gammas, sigmas,
                                           d_max, theta_star), "")
