"""Adaptive laws and robust modifications, as small composable parts.

The base law is the gradient / Lyapunov law

    θ̂' = −Γ ω ε,      ε = e (output error)  or  ε = eᵀPB·sgn(Λ) (state error, A_mᵀP + PA_m = −Q)

for u = θ̂ᵀω. Modifications add to it or constrain it (Ioannou & Sun, *Robust Adaptive
Control*, ch. 8; the spec's sections 7 to 9):

* ``SigmaModification``  −σθ̂ (``convention="leakage"``, spec section 9) or −σΓθ̂
  (``convention="gamma_scaled"``, spec section 7)
* ``SwitchingSigma``     −σ_s(‖θ̂‖)Γθ̂ with σ_s = 0 below M0, σ0(‖θ̂‖/M0 − 1) up to 2M0, σ0 above
* ``EModification``      −ν|ε|Γθ̂ (Narendra & Annaswamy 1987)
* ``DeadZone``           no adaptation while |ε| <= width
* ``Normalization``      the gradient term divided by m² = 1 + κ ωᵀω
* ``NormBallProjection`` the smooth projection of Lavretsky & Gibson on ‖θ̂‖ <= θ_max with
                         tolerance ε: f(θ) = ((1 + ε)‖θ‖² − θ_max²)/(ε θ_max²), and where f > 0
                         and ∇fᵀy > 0 the rate y becomes y − f ∇f∇fᵀy/‖∇f‖²
* ``RateLimit``          each component of θ̂' clipped to ±max_rate
* ``BoxProjection``      θ̂ clipped to [lower, upper] after each step (as the spec's benchmark)

Terms are applied in that order: gradient (dead zone, normalization), then leakage terms,
then the smooth projection, then the rate limit; the box clip follows the state update.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._validate import real_number
from ._values import ValueEquality
from .errors import invalid_type, invalid_value

__all__ = ["GradientLaw", "SigmaModification", "SwitchingSigma", "EModification", "DeadZone",
           "Normalization", "BoxProjection", "NormBallProjection", "RateLimit"]


def _nonnegative(name: str, value, *, positive: bool = False) -> float:
    if positive:
        return real_number(name, value, lambda v: v > 0, "a finite number > 0")
    return real_number(name, value, lambda v: v >= 0, "a finite number >= 0")


@dataclass(frozen=True, eq=False)
class SigmaModification(ValueEquality):
    """Leakage: −σθ̂ (``"leakage"``, spec section 9) or −σΓθ̂ (``"gamma_scaled"``, section 7).

    Parameters
    ----------
    sigma : float
        σ >= 0 in 1/s.
    convention : {"leakage", "gamma_scaled"}, optional
        Whether the leakage term is −σθ̂ or −σΓθ̂.

    Raises
    ------
    InvalidValueError
        A negative σ or an unknown convention.
    """

    sigma: float
    convention: str = "leakage"

    def __post_init__(self):
        object.__setattr__(self, "sigma", _nonnegative("sigma", self.sigma))
        if self.convention not in ("leakage", "gamma_scaled"):
            raise invalid_value("convention", "'leakage' (−σθ̂) or 'gamma_scaled' (−σΓθ̂)",
                                self.convention)


@dataclass(frozen=True, eq=False)
class SwitchingSigma(ValueEquality):
    """−σ_s Γθ̂ with σ_s switching on smoothly above ‖θ̂‖ = M0 (Ioannou & Tsakalis 1986).

    Parameters
    ----------
    sigma0 : float
        σ_0 >= 0, the leakage reached at ‖θ̂‖ >= 2·M0.
    M0 : float
        M0 > 0, the norm below which there is no leakage.
    """

    sigma0: float
    M0: float

    def __post_init__(self):
        object.__setattr__(self, "sigma0", _nonnegative("sigma0", self.sigma0))
        object.__setattr__(self, "M0", _nonnegative("M0", self.M0, positive=True))


@dataclass(frozen=True, eq=False)
class EModification(ValueEquality):
    """−ν|ε|Γθ̂: leakage that fades as the error does (Narendra & Annaswamy 1987)."""

    nu: float

    def __post_init__(self):
        object.__setattr__(self, "nu", _nonnegative("nu", self.nu))


@dataclass(frozen=True, eq=False)
class DeadZone(ValueEquality):
    """No adaptation while |ε| <= width (the noise and disturbance level)."""

    width: float

    def __post_init__(self):
        object.__setattr__(self, "width", _nonnegative("width", self.width))


@dataclass(frozen=True, eq=False)
class Normalization(ValueEquality):
    """Divide the gradient term by m² = 1 + κ·ωᵀω."""

    kappa: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "kappa", _nonnegative("kappa", self.kappa, positive=True))


@dataclass(frozen=True, eq=False)
class BoxProjection(ValueEquality):
    """Clip θ̂ to [lower, upper] after each step (scalars or one bound per parameter).

    Parameters
    ----------
    lower, upper : float or tuple of float, optional
        The bounds (±inf: none), checked against the parameter count where they are read
        (lower < upper for every parameter).
    """

    lower: float | tuple = -math.inf
    upper: float | tuple = math.inf

    def bounds(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper), one per parameter: read-only, computed once per size (the
        projection is immutable)."""
        known = self.__dict__.setdefault("_bounds", {})
        if size not in known:
            known[size] = tuple(_read_only(a) for a in self._bounds_of(size))
        return known[size]

    def _bounds_of(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        try:
            lower = np.broadcast_to(np.asarray(self.lower, dtype=float), (size,)).copy()
            upper = np.broadcast_to(np.asarray(self.upper, dtype=float), (size,)).copy()
        except ValueError:
            raise invalid_value("BoxProjection", f"one bound or {size} bounds (one per parameter)",
                                (self.lower, self.upper)) from None
        if np.isnan(lower).any() or np.isnan(upper).any() or (lower >= upper).any():
            raise invalid_value("BoxProjection", "lower < upper for every parameter",
                                (self.lower, self.upper))
        return lower, upper


@dataclass(frozen=True, eq=False)
class NormBallProjection(ValueEquality):
    """Smooth projection onto ‖θ̂‖ <= θ_max (Lavretsky & Gibson 2011), tolerance ε in (0, 1].

    Parameters
    ----------
    theta_max : float
        θ_max > 0, the radius of the ball θ̂ stays in.
    tolerance : float, optional
        ε in (0, 1]: the projection starts acting at ‖θ̂‖ = θ_max/√(1 + ε).

    Raises
    ------
    InvalidValueError
        θ_max <= 0 or a tolerance outside (0, 1].
    """

    theta_max: float
    tolerance: float = 0.1

    def __post_init__(self):
        object.__setattr__(self, "theta_max", _nonnegative("theta_max", self.theta_max, positive=True))
        tol = _nonnegative("tolerance", self.tolerance, positive=True)
        if tol > 1:
            raise invalid_value("tolerance", "a number in (0, 1]", tol)
        object.__setattr__(self, "tolerance", tol)


@dataclass(frozen=True, eq=False)
class RateLimit(ValueEquality):
    """|θ̂'_i| <= max_rate for every component."""

    max_rate: float

    def __post_init__(self):
        object.__setattr__(self, "max_rate", _nonnegative("max_rate", self.max_rate, positive=True))


MODIFICATIONS = (SigmaModification, SwitchingSigma, EModification, DeadZone, Normalization,
                 BoxProjection, NormBallProjection, RateLimit)

# Layout of the compiled law's parameter vector (see simulate.py), and each field's value
# when its modification is absent: a law at these values is the plain gradient law
LAW_FIELDS = ("sigma", "sigma_gamma_scaled", "switching_sigma0", "switching_M0", "e_mod_nu",
              "dead_zone", "normalization_kappa", "ball_max", "ball_tolerance", "rate_max")
LAW_NEUTRAL = (0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, math.inf, 0.0, math.inf)


def _read_only(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class GradientLaw(ValueEquality):
    """θ̂' = −Γωε plus modifications.

    Parameters
    ----------
    gamma : float, sequence or matrix
        Γ: a scalar, a diagonal (one gain per parameter) or a full symmetric positive
        definite matrix; for a multi-input loop, shared by the columns of Θ̂, or an
        (m, w, w) stack with one Γ_j per column (a block-diagonal Γ: a Γ coupling the
        columns would need to commute with the unknown Λ for the Lyapunov proof).
    error : str
        ``"output"`` (ε = e, the scalar output-error form, for a positive control
        effectiveness Λ) or ``"lyapunov"`` (ε = eᵀPB·sgn(Λ)).
    Q : matrix, optional
        Q of the Lyapunov equation (identity by default), for ``"lyapunov"``.
    modifications : sequence
        Any of the parts above, at most one of each kind.

    Raises
    ------
    InvalidTypeError
        A modification that is not a raclab modification.
    InvalidValueError
        An unknown error form, a negative or non-symmetric Γ, two modifications of one kind,
        or a Q that is not symmetric positive definite.
    """

    gamma: float | tuple | np.ndarray = 1.0
    error: str = "output"
    Q: np.ndarray | None = None
    modifications: tuple = ()

    def __post_init__(self):
        if self.error not in ("output", "lyapunov"):
            raise invalid_value("error", "'output' (ε = e) or 'lyapunov' (ε = eᵀPB)", self.error)
        gamma = np.asarray(self.gamma, dtype=float) if not isinstance(self.gamma, str) else None
        if gamma is None or gamma.ndim > 3 or not np.isfinite(gamma).all():
            raise invalid_value("gamma", "a finite number, vector, matrix or stack of matrices",
                                self.gamma)
        if gamma.ndim >= 2:
            if gamma.shape[-2] != gamma.shape[-1] or not np.allclose(gamma, np.swapaxes(gamma, -1, -2)) \
                    or np.min(np.linalg.eigvalsh(gamma)) < 0:
                raise invalid_value("gamma", "symmetric positive semidefinite matrices", self.gamma)
        elif np.any(gamma < 0):
            raise invalid_value("gamma", "gains >= 0", self.gamma)
        object.__setattr__(self, "gamma", gamma)
        mods = tuple(self.modifications) if not isinstance(self.modifications, MODIFICATIONS) \
            else (self.modifications,)
        kinds = set()
        for mod in mods:
            if not isinstance(mod, MODIFICATIONS):
                raise invalid_type("modifications", "raclab modification objects", mod)
            if type(mod) in kinds:
                raise invalid_value("modifications", "at most one of each kind", type(mod).__name__)
            kinds.add(type(mod))
        object.__setattr__(self, "modifications", mods)
        if self.Q is not None:
            Q = np.atleast_2d(np.asarray(self.Q, dtype=float))
            if Q.shape[0] != Q.shape[1] or not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh(Q)) <= 0:
                raise invalid_value("Q", "a symmetric positive definite matrix", self.Q)
            object.__setattr__(self, "Q", Q)

    def modification(self, kind):
        """The modification of that class, or None."""
        for mod in self.modifications:
            if isinstance(mod, kind):
                return mod
        return None

    def check_size(self, size: int, parameters: int | None = None) -> None:
        """Refuse a Γ or a box that does not fit the loop.

        Parameters
        ----------
        size : int
            Γ's size: the entries of ω.
        parameters : int, optional
            The box's size: the parameters (``size`` unless a multi-input loop shares Γ
            between the columns of θ̂, or gives one per column).

        Raises
        ------
        InvalidValueError
            Γ or the box of another size.
        """
        columns = 1 if parameters is None else parameters // size
        if self.gamma.ndim == 3 and self.gamma.shape != (columns, size, size):
            raise invalid_value("gamma", f"one {size}x{size} Γ_j per column of θ̂: a stack of "
                                f"shape ({columns}, {size}, {size})" if columns > 1 else
                                "a number, vector or matrix (a stack of Γ_j is for the "
                                "columns of a multi-input loop)", f"shape {self.gamma.shape}")
        if 1 <= self.gamma.ndim <= 2 and self.gamma.shape[0] != size:
            raise invalid_value("gamma", f"{size} gains (one per parameter) or a {size}x{size} matrix",
                                f"shape {self.gamma.shape}")
        box = self.modification(BoxProjection)
        if box is not None:
            box.bounds(size if parameters is None else parameters)

    def gamma_matrix(self, size: int) -> np.ndarray:
        """Γ of ``size`` parameters (a stack of Γ_j: its block-diagonal matrix)."""
        if self.gamma.ndim == 0:
            return float(self.gamma) * np.eye(size)
        if self.gamma.ndim == 3:
            m, w, _ = self.gamma.shape
            matrix = np.zeros((m * w, m * w))
            for j, block in enumerate(self.gamma):
                matrix[j * w:(j + 1) * w, j * w:(j + 1) * w] = block
            return matrix
        return np.diag(self.gamma) if self.gamma.ndim == 1 else np.array(self.gamma)

    def column_gammas(self, size: int, columns: int) -> np.ndarray:
        """The Γ_j of each column of θ̂: the stack given, or the shared Γ repeated.

        Parameters
        ----------
        size : int
            The entries of one column (w).
        columns : int
            The columns of θ̂ (m; 1 for a single-input loop).

        Returns
        -------
        numpy.ndarray
            Shape (columns, size, size).
        """
        if self.gamma.ndim == 3:
            return np.array(self.gamma)
        return np.repeat(self.gamma_matrix(size)[None], columns, axis=0)

    def compiled(self, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(parameters by LAW_FIELDS, box lower, box upper) for the kernel (computed once per
        size: the law is immutable; the arrays are read only)."""
        known = self.__dict__.setdefault("_compiled", {})
        if size not in known:
            known[size] = tuple(_read_only(a) for a in self._compile(size))
        return known[size]

    def _compile(self, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        values = dict(zip(LAW_FIELDS, LAW_NEUTRAL))  # a dead zone of -1: even |ε| = 0 adapts
        if (mod := self.modification(SigmaModification)) is not None:
            values["sigma"] = mod.sigma
            values["sigma_gamma_scaled"] = 1.0 if mod.convention == "gamma_scaled" else 0.0
        if (mod := self.modification(SwitchingSigma)) is not None:
            values["switching_sigma0"], values["switching_M0"] = mod.sigma0, mod.M0
        if (mod := self.modification(EModification)) is not None:
            values["e_mod_nu"] = mod.nu
        if (mod := self.modification(DeadZone)) is not None:
            values["dead_zone"] = mod.width
        if (mod := self.modification(Normalization)) is not None:
            values["normalization_kappa"] = mod.kappa
        if (mod := self.modification(NormBallProjection)) is not None:
            values["ball_max"], values["ball_tolerance"] = mod.theta_max, mod.tolerance
        if (mod := self.modification(RateLimit)) is not None:
            values["rate_max"] = mod.max_rate
        box = self.modification(BoxProjection)
        lower, upper = box.bounds(size) if box is not None else (np.full(size, -math.inf),
                                                                  np.full(size, math.inf))
        return np.array([values[k] for k in LAW_FIELDS]), lower, upper
