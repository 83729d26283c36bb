"""Slow variation: the frozen Lyapunov function and the parameter rate it allows.

xᵀP(θ)x with A(θ)ᵀP + PA(θ) = −Q and its exact parameter derivative
(``frozen_lyapunov`` → :class:`FrozenLyapunov`) give a parameter rate below which
x' = A(θ(t))x is exponentially stable (``slow_variation_bound`` → :class:`SlowVariationCheck`),
compared with a simulated ‖θ̂'‖. A sufficient condition: a failed check is no proof of
instability.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from .._box_search import grid_points, refine_maximum
from .._validate import integer, numeric_array
from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ..laws import BoxProjection
from ..loops import AdaptiveLoop, MultiInputLoop
from ..simulate import SimResult
from ._checks import parameter_box, require_result, symmetric_positive_definite
from .realization import AffineFamily

__all__ = ["FrozenLyapunov", "frozen_lyapunov", "SlowVariationCheck", "slow_variation_bound"]

#: a grid over Ω larger than this is refused (the sup is a grid search plus a local refinement)
_MAX_GRID_POINTS = 100_000
_DEFAULT_POINTS = 41  # per axis (its square bounds the grid of many parameters)


@dataclass(frozen=True, eq=False)
class FrozenLyapunov(ValueEquality):
    r"""P(θ) with A(θ)ᵀP + PA(θ) = −Q, and ∂P/∂θ_i for every parameter.

    Attributes
    ----------
    theta : numpy.ndarray, shape (p,)
        The θ where P is taken.
    P : numpy.ndarray, shape (N, N)
        P(θ), symmetric positive definite.
    derivatives : numpy.ndarray, shape (p, N, N)
        ∂P/∂θ_i, the exact solution of the differentiated Lyapunov equation
        A(θ)ᵀP_i + P_iA(θ) = −(A_iᵀP + PA_i).

    The arrays are read-only.
    """

    theta: np.ndarray
    P: np.ndarray
    derivatives: np.ndarray

    def to_dict(self) -> dict:
        return {"theta": self.theta.tolist(), "P": self.P.tolist(),
                "derivatives": self.derivatives.tolist()}


def frozen_lyapunov(family: AffineFamily, theta, *, Q=None) -> FrozenLyapunov:
    r"""The frozen Lyapunov matrix P(θ) and its exact parameter derivatives.

    .. math::

        A(\theta)^{\mathsf T}P + PA(\theta) = -Q, \qquad
        A(\theta)^{\mathsf T}\frac{\partial P}{\partial\theta_i}
        + \frac{\partial P}{\partial\theta_i}A(\theta)
        = -\left(A_i^{\mathsf T}P + PA_i\right),

    the second obtained by differentiating the first (Q constant, A_i = ∂A/∂θ_i); it has a
    unique solution because A(θ) is Hurwitz. No finite difference is involved.

    Parameters
    ----------
    family : AffineFamily
        A(θ) = A0 + Σθ_i A_i.
    theta : array_like, shape (p,)
        The frozen θ, finite (a scalar for p = 1).
    Q : array_like, optional
        Symmetric positive definite N×N; I by default.

    Returns
    -------
    FrozenLyapunov
        θ, P(θ) and ∂P/∂θ_i for every parameter.

    Raises
    ------
    InvalidTypeError
        ``family`` is not an AffineFamily, or ``theta`` or ``Q`` is not numeric.
    InvalidValueError
        When A(θ) is not Hurwitz (then P does not exist), or on a malformed θ or Q.
    """
    if not isinstance(family, AffineFamily):
        raise invalid_type("family", "a raclab AffineFamily", family)
    theta = numeric_array("theta", theta)
    if theta.ndim == 0:
        theta = theta.reshape(1)
    if theta.shape != (family.parameter_count,):
        raise invalid_value("theta", f"{family.parameter_count} parameters", f"shape {theta.shape}")
    Q = np.eye(family.order) if Q is None else symmetric_positive_definite("Q", Q, family.order)
    result = _frozen_lyapunov(family, theta, Q, range(family.parameter_count))
    if result is None:
        worst = float(np.max(np.linalg.eigvals(family(theta)).real))
        raise invalid_value("theta", "a parameter where A(θ) is Hurwitz (P exists only there)",
                            f"θ = {theta.tolist()} with an eigenvalue of real part {worst:.6g}")
    P, derivatives = result
    P.setflags(write=False)
    derivatives.setflags(write=False)
    theta = theta.copy()
    theta.setflags(write=False)
    return FrozenLyapunov(theta, P, derivatives)


def _frozen_lyapunov(family, theta, Q, indices):
    """(P, ∂P/∂θ for ``indices``, zeros elsewhere), or None where A(θ) is not Hurwitz."""
    A = family(theta)
    if not float(np.max(np.linalg.eigvals(A).real)) < 0:
        return None
    P = linalg.solve_continuous_lyapunov(A.T, -Q)
    P = 0.5 * (P + P.T)
    derivatives = np.zeros_like(family.terms)
    for i in indices:
        Ai = family.terms[i]
        D = linalg.solve_continuous_lyapunov(A.T, -(Ai.T @ P + P @ Ai))
        derivatives[i] = 0.5 * (D + D.T)
    return P, derivatives


@dataclass(frozen=True, eq=False)
class SlowVariationCheck(ValueEquality):
    r"""The slow-variation rate bound over Ω and its comparison with a simulated ‖θ̂'‖.

    Attributes
    ----------
    allowed_rate : float
        ρ* = λmin(Q)/sup_Ω g(θ) >= 0, in θ units per second: x' = A(θ(t))x is exponentially
        stable for every θ(t) ∈ Ω with ‖θ'(t)‖ <= ρ < ρ* (0 when some A(θ) is not Hurwitz;
        inf when A does not move).
    rate_norm : str
        The norm of ‖θ'‖: ``"2"`` (g = (Σ‖∂P/∂θ_i‖²)^½) or ``"inf"`` (g = Σ‖∂P/∂θ_i‖).
    derivative_norm_sup : tuple of float
        max over the grid of ‖∂P/∂θ_i‖₂ for each parameter (0 for one that does not move
        A); without ``hurwitz``, over the grid points before the first non-Hurwitz one.
    worst_theta : tuple of float
        Where sup g was found (a grid point, or the refined point); without ``hurwitz``,
        the θ where A(θ) was found not Hurwitz.
    lambda_min_P, lambda_max_P : float
        c1 = inf_Ω λmin(P), c2 = sup_Ω λmax(P) (over the grid); NaN when some A(θ) is not
        Hurwitz.
    hurwitz : bool
        Every A(θ) of the grid is Hurwitz (the search stops at the first that is not).
    grid_points : int
        How many points the grid over the parameters that move A has.
    lower, upper : tuple of float
        The box Ω.
    simulated_max_rate : float
        max_t ‖θ̂'(t)‖₂ (``SimResult.metrics["parameter_rate_max"]``) of every parameter;
        NaN without a ``result``.
    trajectory_in_box : bool
        The parameters that move A stayed in Ω along the recorded trace (the theorem
        needs it); only with a ``result``.
    satisfied : bool
        ``trajectory_in_box`` and simulated_max_rate < allowed_rate; only with a
        ``result``.
    decay_rate : float
        The guaranteed exponential rate (λmin(Q) − ρ_sim·sup g)/(2c2) > 0 of ‖x(t)‖, in
        1/s; NaN unless ``satisfied``.
    statement : str
        What the check shows, in one sentence.
    """

    allowed_rate: float
    rate_norm: str
    derivative_norm_sup: tuple
    worst_theta: tuple | None
    lambda_min_P: float
    lambda_max_P: float
    hurwitz: bool
    grid_points: int
    lower: tuple
    upper: tuple
    simulated_max_rate: float
    trajectory_in_box: bool | None
    satisfied: bool | None
    decay_rate: float
    statement: str

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def slow_variation_bound(system, lower=None, upper=None, *, Q=None, norm: str = "2",
                         points_per_axis: int | None = None, result: SimResult | None = None,
                         index: int = 0, true: bool = True,
                         realization: str | None = None) -> SlowVariationCheck:
    r"""Largest parameter rate for which the frozen Lyapunov function still decreases.

    The argument is the frozen-Lyapunov-function theorem for slowly varying linear systems
    (Desoer, "Slowly varying system ẋ = A(t)x", IEEE TAC 14(6), 1969; in Lyapunov form
    Khalil, *Nonlinear Systems*, 3rd ed., sec. 9.6 "Slowly varying systems"). Let A(θ) be
    Hurwitz on the compact box Ω, P(θ) solve A(θ)ᵀP + PA(θ) = −Q, and
    c1 I <= P(θ) <= c2 I on Ω. Along x' = A(θ(t))x with θ(t) ∈ Ω and V = xᵀP(θ(t))x,

    .. math::

        \dot V = -x^{\mathsf T}Qx + \sum_i \dot\theta_i\, x^{\mathsf T}\frac{\partial P}
        {\partial\theta_i}x
        \le -\Bigl(\lambda_{\min}(Q) - \sum_i \Bigl\|\frac{\partial P}{\partial\theta_i}\Bigr\|
        |\dot\theta_i|\Bigr)\|x\|^2
        \le -\bigl(\lambda_{\min}(Q) - g(\theta)\,\|\dot\theta\|\bigr)\|x\|^2,

    with g = (Σ_i‖∂P/∂θ_i‖²)^½ for the 2-norm of θ' (Cauchy–Schwarz) or g = Σ_i‖∂P/∂θ_i‖
    for its ∞-norm. Hence ‖θ'(t)‖ <= ρ < ρ* = λmin(Q)/sup_Ω g gives
    V̇ <= −(λmin(Q) − ρ sup g)/c2 · V and

    .. math::

        \|x(t)\| \le \sqrt{c_2/c_1}\; e^{-(\lambda_{\min}(Q) - \rho \sup g)\,t/(2c_2)}\|x(0)\|.

    ∂P/∂θ_i is exact (``frozen_lyapunov``). The sup over Ω is taken on a grid of
    ``points_per_axis`` values per parameter that moves A (corners included) and refined by a
    bounded local search from the worst grid point: an estimate of the supremum, as every
    frozen-set figure in raclab is. The bound depends on the coordinates of A and on Q
    (the same loop gives different ρ* in ``"companion"`` and ``"states"`` realizations);
    every such choice is a valid sufficient condition. A failed check is no proof of
    instability.

    With a ``result`` the bound is compared with the simulated max_t ‖θ̂'‖₂, which covers all
    parameters (those that do not move A only make the comparison conservative) and is
    taken before the box projection clips θ̂ (so it is >= the true rate). For the ∞-norm
    bound the 2-norm rate is used, an upper bound of the ∞-norm. The adaptive loop is
    x' = A(θ̂(t))x driven by r and d once θ̂(t) is regarded as a given signal: exponential
    stability of this homogeneous part gives bounded states for bounded inputs (before
    saturation, which the matrices do not model).

    Parameters
    ----------
    system : AffineFamily, AdaptiveLoop or MultiInputLoop
        A loop becomes ``AffineFamily.from_loop(loop, true=true, realization=realization)``.
    lower, upper : float or array_like, optional
        The box Ω (one bound, or one per parameter; finite for every parameter that moves
        A); for a loop, its law's ``BoxProjection`` by default.
    Q : array_like, optional
        Of the frozen Lyapunov equation: symmetric positive definite N×N; I by default.
    norm : {"2", "inf"}, optional
        The norm of θ' the rate is stated in (default ``"2"``).
    points_per_axis : int, optional
        Grid values per moving parameter (>= 2; the grid at most 100,000 points). By default
        41, up to three moving parameters; for more (a multi-input loop's gains), the most
        that keep the grid within 41² = 1,681 points (6 for four), whose worst point the
        local search then refines.
    result : SimResult, optional
        A simulation of the system (the same parameters), scenario ``index``.
    index : int, optional
        The scenario of ``result`` (default 0).
    true : bool, optional
        For a loop only: include the actuator and sensor dynamics (default).
    realization : {"companion", "states"}, optional
        For a loop only: its coordinates (the loop kind's default; see
        :func:`closed_loop_matrices`).

    Returns
    -------
    SlowVariationCheck
        ρ*, the suprema it rests on and, with a ``result``, its comparison with the
        simulated rate.

    Raises
    ------
    InvalidTypeError
        ``system`` is neither an AffineFamily nor a loop, ``Q`` is not numeric,
        ``points_per_axis`` or ``index`` is not an integer, or ``result`` is not a
        SimResult; for a loop, as :meth:`AffineFamily.from_loop` raises.
    InvalidValueError
        No box (a bound missing; for a loop, both missing and its law without a
        ``BoxProjection``), bounds that are not one or p numbers each, lower > upper or a
        bound of a moving parameter not finite; ``norm`` not ``"2"`` or ``"inf"``;
        ``points_per_axis`` < 2 or a grid of more than 100,000 points; ``Q`` not symmetric
        positive definite; ``true`` or ``realization`` other than the default for an
        AffineFamily; ``index`` not a scenario of ``result`` or ``result`` with another number
        of parameters; for a loop, as :meth:`AffineFamily.from_loop` raises.
    """
    if isinstance(system, (AdaptiveLoop, MultiInputLoop)):
        family = AffineFamily.from_loop(system, true=true, realization=realization)
        if lower is None and upper is None:
            lower, upper = _loop_box(system)
    elif isinstance(system, AffineFamily):
        if true is not True or realization not in (None, "companion"):
            raise invalid_value("true/realization", "their defaults for an AffineFamily (they "
                                "choose how a loop becomes a family)", (true, realization))
        family = system
    else:
        raise invalid_type("system", "a raclab AffineFamily, AdaptiveLoop or MultiInputLoop",
                           system)
    if lower is None or upper is None:
        raise invalid_value("lower/upper", "the box Ω of the parameters (both bounds)", (lower, upper))
    p = family.parameter_count
    lower, upper = parameter_box(lower, upper, p)
    if norm not in ("2", "inf"):
        raise invalid_value("norm", "'2' or 'inf'", norm)
    active = family.active
    if points_per_axis is None:  # 41 where the grid allows it; beyond, a family-sized grid
        points_per_axis = (_DEFAULT_POINTS if _DEFAULT_POINTS ** len(active) <= _MAX_GRID_POINTS
                           else max(2, _largest_root(_DEFAULT_POINTS ** 2, len(active))))
    points_per_axis = integer("points_per_axis", points_per_axis, 2, "an integer >= 2")
    Q = np.eye(family.order) if Q is None else symmetric_positive_definite("Q", Q, family.order)
    lambda_min_Q = float(np.linalg.eigvalsh(Q)[0])
    for i in active:
        if not (math.isfinite(lower[i]) and math.isfinite(upper[i])):
            raise invalid_value("lower/upper", f"finite bounds for {family.parameter_names[i]}, "
                                "which moves A", (lower[i], upper[i]))

    axes = [np.unique(np.linspace(lower[i], upper[i], points_per_axis)) for i in active]
    count = int(np.prod([axis.size for axis in axes])) if axes else 1
    if count > _MAX_GRID_POINTS:
        raise invalid_value("points_per_axis", f"a grid of at most {_MAX_GRID_POINTS} points over "
                            f"the {len(active)} moving parameters", f"{count} points")

    def combine(norms: np.ndarray) -> float:
        return float(np.sqrt(np.sum(norms ** 2)) if norm == "2" else np.sum(norms))

    def derivative_norms(theta):
        frozen = _frozen_lyapunov(family, theta, Q, active)
        if frozen is None:
            return None
        P, derivatives = frozen
        norms = np.array([float(np.max(np.abs(np.linalg.eigvalsh(D)))) for D in derivatives])
        return P, norms

    def g_at(theta) -> float:
        frozen = derivative_norms(theta)
        return math.inf if frozen is None else combine(frozen[1])   # no P: no rate at all

    grid = grid_points(np.where(np.isfinite(lower), lower, 0.0), active, axes)
    sup_each = np.zeros(p)
    sup_g, worst, worst_row, c1, c2 = 0.0, None, 0, math.inf, 0.0
    unstable_at = None
    for row, theta in enumerate(grid):
        frozen = derivative_norms(theta)
        if frozen is None:
            unstable_at = theta
            break
        P, norms = frozen
        eigenvalues = np.linalg.eigvalsh(P)
        c1, c2 = min(c1, float(eigenvalues[0])), max(c2, float(eigenvalues[-1]))
        sup_each = np.maximum(sup_each, norms)
        g = combine(norms)
        if worst is None or g > sup_g:
            sup_g, worst, worst_row = g, theta, row
    if unstable_at is None and active:
        sup_g, worst = refine_maximum(g_at, worst, sup_g, active, axes, worst_row)
    lower_t, upper_t = tuple(lower.tolist()), tuple(upper.tolist())

    simulated = inside = None
    if result is not None:
        simulated, inside = _simulated_rate(result, index, p, lower, upper, active)

    if unstable_at is not None:
        eig = float(np.max(np.linalg.eigvals(family(unstable_at)).real))
        return SlowVariationCheck(
            0.0, norm, tuple(sup_each.tolist()), tuple(unstable_at.tolist()), math.nan,
            math.nan, False, count, lower_t, upper_t, _number(simulated), inside,
            None if simulated is None else False, math.nan,
            f"A(θ) is not Hurwitz at θ = {unstable_at.tolist()} (real part {eig:.6g}): no frozen "
            "Lyapunov function exists there, so no parameter rate is allowed")

    allowed = lambda_min_Q / sup_g if sup_g > 0 else math.inf
    label = "‖θ'‖₂" if norm == "2" else "‖θ'‖∞"
    satisfied = decay = None
    if simulated is None:
        statement = (f"x' = A(θ(t))x is exponentially stable for every θ(t) in Ω with {label} < "
                     f"{allowed:.6g} (frozen Lyapunov function, slow-variation argument)")
    else:
        satisfied = bool(inside and simulated < allowed)
        if satisfied:
            decay = (lambda_min_Q - simulated * sup_g) / (2.0 * c2)
            statement = (f"the simulated max ‖θ̂'‖₂ = {simulated:.6g} is below the allowed "
                         f"{allowed:.6g} and θ̂ stayed in Ω: x' = A(θ̂(t))x is exponentially "
                         f"stable along this run (‖x‖ decays at >= {decay:.6g}/s)")
        elif not inside:
            statement = ("θ̂ left the box Ω along the run: the slow-variation argument over Ω "
                         "does not apply")
        else:
            statement = (f"the simulated max ‖θ̂'‖₂ = {simulated:.6g} exceeds the allowed "
                         f"{allowed:.6g}: the sufficient slow-variation condition fails (which "
                         "is no proof of instability)")
    return SlowVariationCheck(
        allowed, norm, tuple(sup_each.tolist()),
        None if worst is None else tuple(np.asarray(worst).tolist()), c1, c2, True, count,
        lower_t, upper_t, _number(simulated), inside, satisfied, _number(decay), statement)


def _largest_root(count: int, power: int) -> int:
    """The largest k with k**power <= count (exact, unlike a floating-point root)."""
    k = int(round(count ** (1.0 / power)))
    while k ** power > count:
        k -= 1
    while (k + 1) ** power <= count:
        k += 1
    return k


def _number(value) -> float:
    """A figure of the check: NaN where there is none (no run given, no decay shown)."""
    return math.nan if value is None else value


def _simulated_rate(result, index, p, lower, upper, active):
    """(max ‖θ̂'‖₂ of the run, whether the parameters that move A stayed in the box)."""
    require_result(result, index)
    if result.theta_hat.shape[2] != p:
        raise invalid_value("result", f"a simulation with {p} parameters (the family's)",
                            f"{result.theta_hat.shape[2]} parameters")
    theta = result.theta_hat[index]
    theta = theta[np.all(np.isfinite(theta), axis=1)][:, list(active)]
    lo, hi = lower[list(active)], upper[list(active)]
    slack = 1e-12 * np.maximum(1.0, np.abs(lo))   # the recorded θ̂ is the clipped value
    inside = bool(np.all(theta >= lo - slack) and np.all(theta <= hi + slack))
    return float(result.metrics["parameter_rate_max"][index]), inside


def _loop_box(loop: AdaptiveLoop):
    box = loop.law.modification(BoxProjection)
    if box is None:
        raise invalid_value("lower/upper", "the box Ω (the loop's law has no BoxProjection to "
                            "take it from)", None)
    return box.bounds(loop.parameter_count)
