"""Lyapunov ultimate bounds of the σ-modified matched adaptive loop (spec section 7, Problem 3).

This module owns the Lyapunov side of raclab's certificates: the Lyapunov equation
A_mᵀP + PA_m = −Q, the constants of the ultimate bound, the residual set, and the comparison
envelope V(t) <= V(0)e^{−αt} + (β/α)(1 − e^{−αt}).

The setting is the spec's matched error model with the Γ-scaled leakage law

    ė = A_m e + Bθ̃ᵀφ + Bd(t),      θ̃ = θ̂ − θ*,      |d(t)| <= d_max,
    θ̂' = −Γφ eᵀPB − σΓθ̂,           Γ = Γᵀ > 0,  σ > 0,

(``raclab.laws.SigmaModification(convention="gamma_scaled")`` with a ``"lyapunov"`` error).
With V = eᵀPe + θ̃ᵀΓ⁻¹θ̃ the matched cross terms cancel, and Young's inequality applied to
2eᵀPBd and to 2σθ̃ᵀθ* gives, for 0 < ε_d < λmin(Q) and 0 < ε_θ < 2,

    V̇ <= −c_e‖e‖² − c_θ‖θ̃‖² + c_0,
    c_e = λmin(Q) − ε_d,   c_θ = σ(2 − ε_θ),   c_0 = ‖PB‖²d_max²/ε_d + (σ/ε_θ)‖θ*‖².

Outside the *residual set* c_e‖e‖² + c_θ‖θ̃‖² <= c_0 the function V decreases. Bounding
eᵀPe <= λmax(P)‖e‖² and θ̃ᵀΓ⁻¹θ̃ <= ‖θ̃‖²/λmin(Γ) turns the inequality into
V̇ <= −αV + β with

    α = min(c_e/λmax(P), c_θ·λmin(Γ)),    β = c_0,

whose comparison solution (Problem 3) bounds V(t) for all t >= 0, gives
limsup V <= β/α and, from V >= λmin(P)‖e‖², limsup ‖e‖ <= sqrt(β/(αλmin(P))). The
residual set lies inside the level set V <= β/α, so these are the bounds trajectories are
ultimately confined to; the residual set itself is where V̇ may be positive, not a set the
state must stay in.

**Several inputs.** With B n×m, Θ̃ = [θ̃_1 … θ̃_m] (one column per input), ‖d‖ <= d_max
(the 2-norm of d ∈ Rᵐ) and each column adapting with its own gain and leakage,

    ė = A_m e + B(Θ̃ᵀφ + d),    θ̂_j' = −Γ_jφ(eᵀPB)_j − σ_jΓ_jθ̂_j,

the same steps with V = eᵀPe + Σ_j θ̃_jᵀΓ_j⁻¹θ̃_j (the cross terms cancel column by column,
Young's inequality is applied to each 2σ_jθ̃_jᵀθ*_j) give the bound with

    c_θ = (2 − ε_θ)·min_j σ_j,    c_0 = ‖PB‖²d_max²/ε_d + (1/ε_θ)Σ_j σ_j‖θ*_j‖²,
    α = min(c_e/λmax(P), (2 − ε_θ)·min_j σ_jλmin(Γ_j)),

‖PB‖ the spectral norm and ‖θ̃‖ the Frobenius norm of Θ̃. With one input it is the
theorem above. (A multi-input loop of raclab, ε = (PB sgnΛ)ᵀe, is this model with B_s = BΛ,
Γ_j = Γ/|λ_j|, σ_j = σ|λ_j| and d_s = Λ⁻¹d: :func:`raclab.workflow.error_model`.)
"""


from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy import linalg

from ._validate import numeric_array
from ._validate import real_number
from ._values import ValueEquality
from .errors import invalid_value

__all__ = ["UltimateBound", "ultimate_bound"]

# Relative asymmetry ‖M − Mᵀ‖/‖M‖ accepted as rounding in a "symmetric" matrix argument.
_SYMMETRY_RTOL = 1e-10


@dataclass(frozen=True, eq=False)
class UltimateBound(ValueEquality):
    """Constants of the spec's ultimate bound (section 7) and, with Γ, of its envelope.

    Attributes
    ----------
    P : numpy.ndarray
        (n, n) solution of A_mᵀP + PA_m = −Q (symmetric positive definite; read-only).
    PB_norm : float
        ‖PB‖, the 2-norm (the spectral norm for several inputs).
    lambda_min_Q : float
        λmin(Q).
    lambda_min_P, lambda_max_P : float
        Extreme eigenvalues of P.
    sigma, d_max, theta_star_norm : float
        The leakage σ, the disturbance bound and the bound on ‖θ*‖ the constants use. With
        several inputs ``sigma`` is the (m,) array of σ_j and ``theta_star_norm`` the bound
        given: one on ‖Θ*‖ (Frobenius) or the (m,) array of ‖θ*_j‖.
    eps_d, eps_theta : float
        The Young's-inequality weights ε_d and ε_θ (given, or chosen as described in
        `ultimate_bound`).
    c_e : float
        λmin(Q) − ε_d.
    c_theta : float
        σ(2 − ε_θ); (2 − ε_θ)·min σ_j with several inputs.
    c_0 : float
        ‖PB‖²d_max²/ε_d + (σ/ε_θ)‖θ*‖² (the first term is 0 when ‖PB‖d_max = 0); the
        leakage term is (1/ε_θ)Σσ_j‖θ*_j‖² with several inputs (max σ_j·‖Θ*‖² when only a
        bound on ‖Θ*‖ is given).
    error_radius : float
        sqrt(c_0/c_e): the largest ‖e‖ in the residual set. Not the ultimate bound of
        ‖e(t)‖; that is `asymptotic_error_bound`.
    parameter_error_radius : float
        sqrt(c_0/c_θ): the largest ‖θ̃‖ in the residual set.
    Gamma : float, numpy.ndarray or None
        The adaptation gain (a scalar γ means γI), when given: shared by the columns, or the
        (m, p, p) stack of the Γ_j.
    alpha, beta : float or None
        α = min(c_e/λmax(P), c_θλmin(Γ)) (min_j over (2 − ε_θ)σ_jλmin(Γ_j) with several
        inputs) and β = c_0 of V̇ <= −αV + β; None without Γ.
    inputs : int
        m, the columns of B (1: the spec's single-input theorem).
    """

    P: np.ndarray
    PB_norm: float
    lambda_min_Q: float
    lambda_min_P: float
    lambda_max_P: float
    sigma: float
    d_max: float
    theta_star_norm: float
    eps_d: float
    eps_theta: float
    c_e: float
    c_theta: float
    c_0: float
    error_radius: float
    parameter_error_radius: float
    Gamma: float | np.ndarray | None = None
    alpha: float | None = None
    beta: float | None = None
    inputs: int = 1

    # -- the residual set -------------------------------------------------------------------
    def residual_set(self, e_norm, theta_err_norm):
        """Whether (‖e‖, ‖θ̃‖) lies in the residual set c_e‖e‖² + c_θ‖θ̃‖² <= c_0.

        Parameters
        ----------
        e_norm, theta_err_norm : float or array_like
            Norms ‖e‖ and ‖θ̃‖ (>= 0); arrays broadcast together.

        Returns
        -------
        bool or numpy.ndarray of bool
            A bool for scalar inputs, else an array of the broadcast shape.

        Raises
        ------
        InvalidValueError
            ``theta_err_norm`` does not broadcast with ``e_norm``.
        """
        e_norm = _nonnegative_array("e_norm", e_norm)
        theta_err_norm = _nonnegative_array("theta_err_norm", theta_err_norm)
        try:
            inside = self.c_e * e_norm ** 2 + self.c_theta * theta_err_norm ** 2 <= self.c_0
        except ValueError:
            raise invalid_value("theta_err_norm", f"an array that broadcasts with e_norm "
                                f"{e_norm.shape}", f"shape {theta_err_norm.shape}") from None
        return bool(inside) if inside.ndim == 0 else inside

    # -- the envelope (needs Γ) -------------------------------------------------------------
    def lyapunov_function(self, e, theta_tilde):
        """V = eᵀPe + θ̃ᵀΓ⁻¹θ̃ (Σ_j θ̃_jᵀΓ_j⁻¹θ̃_j with several inputs), vectorised over leading
        (time) axes.

        Parameters
        ----------
        e : array_like
            State error(s), shape (..., n); a scalar is accepted when n = 1.
        theta_tilde : array_like
            Parameter error(s) θ̂ − θ*, shape (..., m·p): the columns θ̃_1, …, θ̃_m one after
            the other (p fixed by a matrix Γ); a scalar is accepted when m·p = 1.

        Returns
        -------
        float or numpy.ndarray
            V for each pair, the leading axes broadcast together.

        Raises
        ------
        InvalidValueError
            ``theta_tilde`` does not broadcast with ``e``.
        """
        self._require_gamma("lyapunov_function")
        n = self.P.shape[0]
        e = _trailing_vector("e", e, n)
        p = None if np.ndim(self.Gamma) == 0 else self.Gamma.shape[-1]
        theta_tilde = _trailing_vector("theta_tilde", theta_tilde,
                                       None if p is None else self.inputs * p)
        state = np.einsum("...i,ij,...j->...", e, self.P, e)
        if p is None:
            parameter = np.einsum("...i,...i->...", theta_tilde, theta_tilde) / self.Gamma
        else:
            # one column of Θ̃ per input, each in its own (or the shared) metric Γ_j⁻¹
            columns = theta_tilde.reshape(theta_tilde.shape[:-1] + (self.inputs, p))
            gamma_inv = np.broadcast_to(np.linalg.inv(self.Gamma), (self.inputs, p, p))
            parameter = np.einsum("...ki,kij,...kj->...", columns, gamma_inv, columns)
        try:
            value = state + parameter
        except ValueError:
            raise invalid_value("theta_tilde", f"leading axes that broadcast with e's "
                                f"{e.shape[:-1]}", f"shape {theta_tilde.shape}") from None
        return float(value) if np.ndim(value) == 0 else value

    def envelope(self, t, V0):
        """The comparison bound V(t) <= V0·e^{−αt} + (β/α)(1 − e^{−αt}) of Problem 3.

        It is the solution of W' = −αW + β, W(0) = V0, so it bounds every V with
        V̇ <= −αV + β and V(0) <= V0.

        Parameters
        ----------
        t : float or array_like
            Times >= 0 (s).
        V0 : float or array_like
            V(0) >= 0; broadcasts with ``t``.

        Returns
        -------
        float or numpy.ndarray

        Raises
        ------
        InvalidValueError
            ``V0`` does not broadcast with ``t``.
        """
        self._require_gamma("envelope")
        t = _nonnegative_array("t", t)
        V0 = _nonnegative_array("V0", V0)
        decay = np.exp(-self.alpha * t)
        # −expm1 keeps 1 − e^{−αt} accurate for small αt
        try:
            value = V0 * decay + (self.beta / self.alpha) * -np.expm1(-self.alpha * t)
        except ValueError:
            raise invalid_value("V0", f"an array that broadcasts with t {t.shape}",
                                f"shape {V0.shape}") from None
        return float(value) if value.ndim == 0 else value

    @property
    def asymptotic_V(self) -> float:
        """β/α, the bound on limsup V(t)."""
        self._require_gamma("asymptotic_V")
        return self.beta / self.alpha

    @property
    def asymptotic_error_bound(self) -> float:
        """sqrt(β/(αλmin(P))), the bound on limsup ‖e(t)‖ (Problem 3)."""
        return math.sqrt(self.asymptotic_V / self.lambda_min_P)

    @property
    def asymptotic_parameter_error_bound(self) -> float:
        """sqrt(β·λmax(Γ)/α), the bound on limsup ‖θ̃(t)‖ (from V >= ‖θ̃‖²/λmax(Γ))."""
        lambda_max_gamma = (float(self.Gamma) if np.ndim(self.Gamma) == 0
                            else float(np.max(np.linalg.eigvalsh(self.Gamma))))
        return math.sqrt(self.asymptotic_V * lambda_max_gamma)

    def to_dict(self) -> dict:
        """Plain Python values (lists for arrays); the asymptotic bounds when Γ was given."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        if self.Gamma is not None:
            out["asymptotic_V"] = self.asymptotic_V
            out["asymptotic_error_bound"] = self.asymptotic_error_bound
            out["asymptotic_parameter_error_bound"] = self.asymptotic_parameter_error_bound
        return out

    def _require_gamma(self, what: str) -> None:
        if self.Gamma is None:
            raise invalid_value("Gamma", f"an adaptation gain passed to ultimate_bound ({what} "
                                "needs alpha = min(c_e/lambda_max(P), c_theta*lambda_min(Gamma)))",
                                None)


def ultimate_bound(A_m, B, Q, *, sigma, d_max, theta_star_norm, eps_d=None, eps_theta=None,
                   Gamma=None) -> UltimateBound:
    """Ultimate-bound constants of the σ-modified matched loop (spec section 7, Problem 3).

    Parameters
    ----------
    A_m : array_like
        (n, n) Hurwitz reference-model matrix (a scalar for n = 1).
    B : array_like
        Input matrix of the matched error model: shape (n,) or (n, 1) for the spec's single
        input ė = A_m e + Bθ̃ᵀφ + Bd; (n, m) for m inputs (see the module docstring).
    Q : array_like
        (n, n) symmetric positive definite right-hand side of A_mᵀP + PA_m = −Q.
    sigma : float or array_like
        Leakage σ > 0 of θ̂' = −Γφ eᵀPB − σΓθ̂; with several inputs also one σ_j > 0 per
        column. Without leakage (σ = 0) nothing restores the parameter error and the bound
        does not exist.
    d_max : float
        Bound on |d(t)| (on ‖d(t)‖ with several inputs), >= 0.
    theta_star_norm : float or array_like
        Bound on ‖θ*‖ (>= 0); with several inputs a bound on ‖Θ*‖ (Frobenius) or the m
        column norms ‖θ*_j‖, which give the tighter c_0.
    eps_d : float, optional
        ε_d in 0 < ε_d < λmin(Q); ε_d = 0 is allowed when ‖PB‖d_max = 0 (no disturbance
        term to split). Chosen as below when omitted.
    eps_theta : float, optional
        ε_θ in 0 < ε_θ < 2. Chosen as below when omitted.
    Gamma : float or array_like, optional
        Adaptation gain Γ: a scalar γ > 0 (Γ = γI) or a (p, p) symmetric positive definite
        matrix, shared by the columns; also an (m, p, p) stack, one Γ_j
        per column. Given, the result also carries α, β and the envelope of Problem 3.

    Returns
    -------
    UltimateBound

    Raises
    ------
    InvalidValueError
        A_m not Hurwitz, B or Q of the wrong shape, σ <= 0, a negative bound, a per-column
        argument without one value per column, or ε_θ, ε_d outside their ranges.

    Notes
    -----
    The default ε's are chosen by one criterion, *smallest residual-set radii*, in order:

    * ε_θ = 1. The leakage part of the parameter radius² is
      (σ‖θ*‖²/ε_θ)/(σ(2 − ε_θ)) = ‖θ*‖²/(ε_θ(2 − ε_θ)), smallest at ε_θ = 1, where
      c_θ = σ: with d_max = 0 this is exactly the minimiser of `parameter_error_radius`
      (with several inputs the same factor 1/(ε_θ(2 − ε_θ)) multiplies it).
    * ε_d minimises the error radius² f(ε) = c_0/c_e = (a/ε + b)/(λ − ε) over (0, λ), with
      a = ‖PB‖²d_max², b the leakage term of c_0, λ = λmin(Q). Setting f'(ε) = 0 gives
      bε² + 2aε − aλ = 0, whose root in (0, λ) is

          ε_d = (−a + sqrt(a² + abλ))/b = aλ/(a + sqrt(a² + abλ))   (λ/2 when b = 0),

      the second form being free of cancellation. It always lies in (0, λ/2]. When a = 0
      there is no disturbance term and ε_d = 0 (the infimum, then attained).

    A user-given ε_θ is used in b, so the ε_d chosen is optimal for that ε_θ.

    Examples
    --------
    >>> bound = ultimate_bound(-2.0, 3.0, 4.0, sigma=0.5, d_max=0.2, theta_star_norm=2.0,
    ...                        eps_d=1.0, eps_theta=0.5, Gamma=2.0)
    >>> bound.c_e, bound.c_theta, round(bound.c_0, 12), bound.alpha
    (3.0, 0.75, 4.36, 1.5)
    """
    A_m = _square("A_m", A_m)
    n = A_m.shape[0]
    eigenvalues = np.linalg.eigvals(A_m)
    if not np.all(eigenvalues.real < 0):
        raise invalid_value("A_m", "a Hurwitz matrix (every eigenvalue with real part < 0)",
                            f"eigenvalues {np.round(eigenvalues, 6).tolist()}")
    B = numeric_array("B", B)
    if B.ndim == 0 and n == 1:
        B = B.reshape(1, 1)
    elif B.ndim == 1:
        B = B[:, None]
    if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
        raise invalid_value("B", f"a single-input vector of shape ({n},) or an ({n}, m) input "
                            "matrix (n = rows of A_m)", f"shape {B.shape}")
    m = B.shape[1]
    Q = _spd("Q", Q)
    if Q.shape != (n, n):
        raise invalid_value("Q", f"a ({n}, {n}) matrix like A_m", f"shape {Q.shape}")
    sigmas = _per_column("sigma", sigma, m)
    if not np.all(sigmas > 0):
        raise invalid_value(
            "sigma", "sigma > 0: the bound needs leakage, since with sigma = 0 nothing restores "
            "the parameter error (c_theta = sigma*(2 - eps_theta) = 0) and a bounded "
            "disturbance can make theta_hat drift without bound", sigma)
    d_max = _real("d_max", d_max)
    if d_max < 0:
        raise invalid_value("d_max", "a disturbance bound >= 0", d_max)
    norms = _per_column("theta_star_norm", theta_star_norm, m, allow_one=True)
    if np.any(norms < 0):
        raise invalid_value("theta_star_norm", "a norm bound >= 0", theta_star_norm)

    P = linalg.solve_continuous_lyapunov(A_m.T, -Q)
    P = 0.5 * (P + P.T)  # the solver's rounding asymmetry
    lambda_P = np.linalg.eigvalsh(P)
    lambda_min_Q = float(np.linalg.eigvalsh(Q)[0])
    PB_norm = float(np.linalg.norm(P @ B, 2))
    a = PB_norm ** 2 * d_max ** 2

    if eps_theta is None:
        eps_theta = 1.0
    else:
        eps_theta = _real("eps_theta", eps_theta)
        if not 0 < eps_theta < 2:
            raise invalid_value("eps_theta", "0 < eps_theta < 2 (so that c_theta = "
                                "sigma*(2 - eps_theta) > 0)", eps_theta)
    # Σσ_j‖θ*_j‖², or max σ_j·‖Θ*‖² from one bound on the whole Θ*
    leakage_weight = (float(sigmas.max() * norms[0] ** 2) if norms.size != m
                      else float(np.sum(sigmas * norms ** 2)))
    b = leakage_weight / eps_theta
    if eps_d is None:
        eps_d = 0.0 if a == 0 else a * lambda_min_Q / (a + math.sqrt(a * a + a * b * lambda_min_Q))
    else:
        eps_d = _real("eps_d", eps_d)
        low_ok = eps_d > 0 or (eps_d == 0 and a == 0)
        if not (low_ok and eps_d < lambda_min_Q):
            raise invalid_value("eps_d", f"0 < eps_d < lambda_min(Q) = {lambda_min_Q:.6g} (so "
                                "that c_e = lambda_min(Q) - eps_d > 0; eps_d = 0 only when "
                                "||PB|| d_max = 0)", eps_d)

    c_e = lambda_min_Q - eps_d
    column_c_theta = sigmas * (2.0 - eps_theta)
    c_theta = float(column_c_theta.min())
    c_0 = (a / eps_d if a > 0 else 0.0) + b

    gamma = alpha = beta = None
    if Gamma is not None:
        gamma = _gain("Gamma", Gamma, m)
        lambda_min_gamma = (gamma if np.ndim(gamma) == 0
                            else np.linalg.eigvalsh(gamma)[..., 0])
        alpha = min(c_e / float(lambda_P[-1]), float(np.min(column_c_theta * lambda_min_gamma)))
        beta = c_0

    P.setflags(write=False)
    if m == 1:  # the spec's theorem: its symbols as plain numbers
        sigma_value, norm_value = float(sigmas[0]), float(norms[0])
    else:
        sigma_value, norm_value = sigmas, float(norms[0]) if norms.size != m else norms
    return UltimateBound(
        P=P, PB_norm=PB_norm, lambda_min_Q=lambda_min_Q, lambda_min_P=float(lambda_P[0]),
        lambda_max_P=float(lambda_P[-1]), sigma=sigma_value, d_max=d_max,
        theta_star_norm=norm_value, eps_d=float(eps_d), eps_theta=float(eps_theta),
        c_e=c_e, c_theta=c_theta, c_0=c_0, error_radius=math.sqrt(c_0 / c_e),
        parameter_error_radius=math.sqrt(c_0 / c_theta), Gamma=gamma, alpha=alpha, beta=beta,
        inputs=m)


# -- argument checks --------------------------------------------------------------------------
def _real(name: str, value) -> float:
    """A finite number; a 0-d array counts as its value."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    return real_number(name, value)


def _square(name: str, value) -> np.ndarray:
    matrix = numeric_array(name, value)
    if matrix.ndim == 0:
        matrix = matrix.reshape(1, 1)
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1] or matrix.shape[0] == 0:
        raise invalid_value(name, "a square matrix (or a scalar for one state)",
                            f"shape {matrix.shape}")
    return matrix


def _spd(name: str, value) -> np.ndarray:
    matrix = _square(name, value)
    scale = max(float(np.max(np.abs(matrix))), np.finfo(float).tiny)
    if np.max(np.abs(matrix - matrix.T)) > _SYMMETRY_RTOL * scale:
        raise invalid_value(name, "a symmetric positive definite matrix (it is not symmetric)",
                            matrix.tolist())
    matrix = 0.5 * (matrix + matrix.T)
    smallest = float(np.linalg.eigvalsh(matrix)[0])
    if not smallest > 0:
        raise invalid_value(name, "a symmetric positive definite matrix (smallest eigenvalue "
                            "> 0)", f"smallest eigenvalue {smallest:.6g}")
    return matrix


def _gain(name: str, value, inputs: int = 1):
    """A scalar gain, an SPD matrix, or (several inputs) an (m, p, p) stack of SPD matrices."""
    if np.ndim(value) == 0:
        gain = _real(name, value)
        if not gain > 0:
            raise invalid_value(name, "a gain > 0 or a symmetric positive definite matrix", gain)
        return gain
    if np.ndim(value) == 3:
        stack = numeric_array(name, value)
        if stack.shape[0] != inputs:
            raise invalid_value(name, f"one (p, p) gain per input column: an ({inputs}, p, p) "
                                "stack", f"shape {stack.shape}")
        stack = np.array([_spd(f"{name}[{j}]", g) for j, g in enumerate(stack)])
        stack.setflags(write=False)
        return stack
    matrix = _spd(name, value)
    matrix.setflags(write=False)
    return matrix


def _per_column(name: str, value, inputs: int, allow_one: bool = False) -> np.ndarray:
    """One finite number, or one per input column, as a new read-only float array (1 or m
    entries)."""
    if np.ndim(value) == 0 or isinstance(value, str):
        array = np.full(1 if allow_one else inputs, _real(name, value))
    else:
        array = numeric_array(name, value)
        if array.shape != (inputs,) or not np.all(np.isfinite(array)):
            raise invalid_value(name, f"one finite number, or one per input column ({inputs})",
                                f"shape {array.shape}" if array.shape != (inputs,)
                                else array.tolist())
        array = array.astype(float)  # a copy: the caller's array stays its own
    array.setflags(write=False)
    return array


def _nonnegative_array(name: str, value) -> np.ndarray:
    array = numeric_array(name, value)
    if np.any(array < 0):
        raise invalid_value(name, "values >= 0", array[array < 0].ravel()[0].item())
    return array


def _trailing_vector(name: str, value, size: int | None) -> np.ndarray:
    """``value`` as (..., size); a scalar becomes (1,) when size is 1 (or free)."""
    array = numeric_array(name, value)
    if array.ndim == 0 and size in (1, None):
        array = array.reshape(1)
    if array.ndim == 0 or (size is not None and array.shape[-1] != size):
        expected = "(..., p) with any p" if size is None else f"(..., {size})"
        raise invalid_value(name, f"an array of shape {expected}", f"shape {array.shape}")
    return array
