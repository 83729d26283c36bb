"""The plant x' = A x + B(Λ(u + θ*ᵀφ(x)) + d_in), y = C x, its regressors φ, and the reference model."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .._validate import integer, real_number
from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ..lti import TransferFunction
from ._checks import column, hurwitz, matrix, square


# -- regressors --------------------------------------------------------------------------
#: The terms a regressor φ is made of (the engine writes each by name: no codes).
REGRESSOR_TERMS = ("bias", "state", "abs_state_times_state", "cube", "linear", "function")


@dataclass(frozen=True, eq=False)
class Regressor(ValueEquality):
    """φ(x): a concatenation of compiled library terms, and optionally a user function.

    Terms: ``bias`` (1), ``state`` (x), ``abs_state_times_state`` (|x_i|·x_i),
    ``cube`` (x_i³), ``linear`` (K·x, K given as ``linear_map``), ``function``: a
    ``numba.njit`` function of x returning ``function_size`` values, inlined in the
    simulation's kernel (compiled once per machine and function code). Return a tuple, or
    ``np.array([...])`` of the values from every ``return`` (the kernel's copy returns the
    tuple: no allocation per step); any other array costs an allocation at every step.

    Parameters
    ----------
    terms : str or tuple of str, optional
        The terms in order, among ``bias``, ``state``, ``abs_state_times_state``, ``cube``,
        ``linear`` and ``function`` (at most once); none: φ is empty.
    linear_map : array_like, optional
        K of the ``linear`` term (p×n), given exactly when that term is used.
    function : numba dispatcher, optional
        The ``numba.njit`` function of x of the ``function`` term, given exactly when that
        term is used.
    function_size : int, optional
        How many values ``function`` returns (>= 1 with a function).

    Raises
    ------
    InvalidValueError
        An unknown term, a ``linear_map`` or ``function`` without its term (or the term
        without it), or ``function`` twice.
    InvalidTypeError
        A ``function`` that is not numba-compiled.
    """

    terms: tuple[str, ...] = ()
    linear_map: np.ndarray | None = None
    function: object = None
    function_size: int = 0

    def __post_init__(self):
        terms = (self.terms,) if isinstance(self.terms, str) else tuple(self.terms)
        for term in terms:
            if term not in REGRESSOR_TERMS:
                raise invalid_value("terms", f"terms among {sorted(REGRESSOR_TERMS)}", term)
        if ("linear" in terms) != (self.linear_map is not None):
            raise invalid_value("linear_map", "a matrix exactly when the 'linear' term is used",
                                self.linear_map)
        if ("function" in terms) != (self.function is not None):
            raise invalid_value("function", "a numba.njit function exactly when the 'function' "
                                "term is used", self.function)
        if terms.count("function") > 1:
            raise invalid_value("terms", "the 'function' term at most once", terms)
        if self.function is not None:
            if not hasattr(self.function, "py_func"):
                raise invalid_type("function", "a numba.njit-compiled function of x", self.function)
            object.__setattr__(self, "function_size", integer(
                "function_size", self.function_size, 1,
                "the number of values the function returns (>= 1)"))
        object.__setattr__(self, "terms", terms)
        if self.linear_map is not None:
            object.__setattr__(self, "linear_map", matrix("linear_map", self.linear_map, (None, None)))

    def size(self, n: int) -> int:
        sizes = {"bias": 1, "state": n, "abs_state_times_state": n, "cube": n,
                 "linear": 0 if self.linear_map is None else self.linear_map.shape[0],
                 "function": self.function_size}
        return sum(sizes[t] for t in self.terms)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        parts = []
        for term in self.terms:
            if term == "function":
                value = np.atleast_1d(np.asarray(self.function(x), dtype=float))
                if value.shape != (self.function_size,):
                    raise invalid_value("function", f"{self.function_size} values", f"shape {value.shape}")
                parts.append(value)
                continue
            parts.append({"bias": lambda: np.ones(1), "state": lambda: x,
                          "abs_state_times_state": lambda: np.abs(x) * x, "cube": lambda: x ** 3,
                          "linear": lambda: self.linear_map @ x}[term]())
        return np.concatenate(parts) if parts else np.empty(0)

    def jacobian_at_zero(self, n: int) -> np.ndarray:
        """dφ/dx at x = 0: the linear part a frozen loop sees (central differences for a
        user function)."""
        rows = []
        for term in self.terms:
            if term == "bias":
                rows.append(np.zeros((1, n)))
            elif term == "state":
                rows.append(np.eye(n))
            elif term in ("abs_state_times_state", "cube"):
                rows.append(np.zeros((n, n)))
            elif term == "linear":
                rows.append(np.asarray(self.linear_map))
            else:
                step = 1e-6
                columns = [(np.asarray(self.function(step * e), dtype=float)
                            - np.asarray(self.function(-step * e), dtype=float)) / (2 * step)
                           for e in np.eye(n)]
                rows.append(np.column_stack(columns).reshape(self.function_size, n))
        return np.vstack(rows) if rows else np.zeros((0, n))


# -- plant ---------------------------------------------------------------------------------
class _StateMatrix:
    """The order and the eigenvalues of a part with a state matrix ``A`` (plant, reference
    model); the eigenvalues once per object: the loops of a sweep's chunk share it."""

    __slots__ = ()

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @functools.cached_property
    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of A."""
        return np.linalg.eigvals(self.A)


@dataclass(frozen=True, eq=False)
class Plant(_StateMatrix, ValueEquality):
    """x' = A x + B(Λ(u + θ*ᵀφ(x)) + d_in), y = C x; single input, single output.

    Parameters
    ----------
    A, B, C : array_like
        n×n, n×1 and 1×n.
    input_effectiveness : float
        Λ, the unknown control effectiveness (its sign must be known to the law).
    regressor : Regressor, optional
        φ of the matched uncertainty; ``theta_star`` its true coefficients.

    Raises
    ------
    InvalidTypeError
        A regressor that is not a Regressor.
    InvalidValueError
        Matrices of the wrong shapes, B = 0, Λ = 0, or a θ* of the wrong size.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray | None = None
    input_effectiveness: float = 1.0
    regressor: Regressor = field(default_factory=Regressor)
    theta_star: tuple[float, ...] = ()

    def __post_init__(self):
        A = square("A", self.A)
        n = A.shape[0]
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", column("B", self.B, n))
        if not np.any(self.B):
            raise invalid_value("B", "an input matrix with a nonzero entry (with B = 0 the "
                                "input never reaches the plant)", self.B.ravel().tolist())
        C = np.eye(1, n) if self.C is None else self.C
        object.__setattr__(self, "C", matrix("C", np.atleast_2d(np.asarray(C, dtype=float)), (1, n)))
        object.__setattr__(self, "input_effectiveness", real_number(
            "input_effectiveness", self.input_effectiveness, lambda v: v != 0,
            "a finite non-zero number"))
        if not isinstance(self.regressor, Regressor):
            raise invalid_type("regressor", "a raclab Regressor", self.regressor)
        theta = tuple(float(v) for v in np.atleast_1d(np.asarray(self.theta_star, dtype=float)))
        if len(theta) != self.regressor.size(n):
            raise invalid_value("theta_star", f"{self.regressor.size(n)} coefficients (one per "
                                "regressor entry)", self.theta_star)
        object.__setattr__(self, "theta_star", theta)

    @classmethod
    def from_parametric(cls, A0, A_terms, theta_star, B, C=None) -> "Plant":
        """x' = (A0 + Σθ*_i A_i)x + Bu with the matching condition checked.

        The uncertainty is matched when every A_i = B·k_iᵀ (its columns lie in the range of
        B); then θ*ᵀφ(x) with φ(x) = [k_1ᵀx, ..., k_pᵀx] (a ``linear`` regressor) carries it.

        Parameters
        ----------
        A0 : array_like
            The known part of the state matrix, n×n.
        A_terms : sequence of array_like
            The uncertain directions A_i, each n×n.
        theta_star : array_like
            Their true coefficients θ*_i, one per A_i.
        B : array_like
            The input matrix, n×1.
        C : array_like, optional
            The output matrix, 1×n (default: the first state).

        Returns
        -------
        Plant
            With a ``linear`` regressor K = [k_1, ..., k_p]ᵀ and ``theta_star``.

        Raises
        ------
        InvalidValueError
            A term off the range of B (unmatched), a count of θ* other than of A_i, or a
            matrix of the wrong shape.
        """
        A0 = square("A0", A0)
        n = A0.shape[0]
        B = column("B", B, n)
        rows = []
        for i, Ai in enumerate(A_terms):
            Ai = matrix(f"A_terms[{i}]", Ai, (n, n))
            k, *_ = np.linalg.lstsq(B, Ai, rcond=None)
            residual = float(np.max(np.abs(B @ k - Ai)))
            if residual > 1e-10 * (1.0 + float(np.max(np.abs(Ai)))):
                raise invalid_value(f"A_terms[{i}]", "a matched term A_i = B·k_iᵀ (columns in the "
                                    "range of B) so that the adaptive law can cancel it",
                                    f"a term off the range of B by {residual:.3g}")
            rows.append(k.ravel())
        theta = np.atleast_1d(np.asarray(theta_star, dtype=float))
        if theta.size != len(rows):
            raise invalid_value("theta_star", f"{len(rows)} values (one per A_i)", theta_star)
        regressor = Regressor(("linear",), np.array(rows)) if rows else Regressor()
        return cls(A0, B, C, regressor=regressor, theta_star=tuple(theta.tolist()))

    def transfer_function(self) -> TransferFunction:
        """P(s) = Λ·C(sI − A)⁻¹B with the matched term frozen at its linear part."""
        return self._transfer_function

    # Built once per plant: the loops of a sweep's chunk share their plant object (see
    # config.parse_scenario's section memo), and frozen analysis asks for these per loop.
    @functools.cached_property
    def _transfer_function(self) -> TransferFunction:
        return _ss_to_tf(self._effective_A, self.B * self.input_effectiveness, self.C,
                         np.zeros((1, 1)))

    @property
    def _effective_A(self) -> np.ndarray:
        """A + BΛθ*ᵀ∂φ/∂x(0): the state matrix with the matched term at its linear part."""
        return self.A + self.input_effectiveness * self.B @ (
            np.asarray(self.theta_star) @ self.regressor.jacobian_at_zero(self.order)).reshape(1, -1)

    @functools.cached_property
    def state_feedback_basis(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerators (rows, n + 1 coefficients) of e_iᵀ(sI − A_eff)⁻¹BΛ, and their common
        denominator det(sI − A_eff): a state-feedback gain K gives the loop K·rows/den."""
        n = self.order
        rows, den = [], None
        for unit in np.eye(n):
            tf = _ss_to_tf(self._effective_A, self.B * self.input_effectiveness,
                           unit.reshape(1, -1), np.zeros((1, 1)))
            rows.append(np.pad(tf.num, (n + 1 - tf.num.size, 0)))
            den = tf.den
        return np.array(rows), den


def _ss_to_tf(A, B, C, D) -> TransferFunction:
    from scipy.signal import ss2tf  # here: scipy.signal costs 0.5 s to import

    num, den = ss2tf(A, B, C, D)
    return TransferFunction(np.atleast_1d(num[0]), den)



# -- reference model -------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ReferenceModel(_StateMatrix, ValueEquality):
    """x_m' = A_m x_m + B_m r, y_m = C_m x_m, with A_m Hurwitz.

    Parameters
    ----------
    A : array_like
        A_m, n×n and Hurwitz.
    B : array_like
        B_m, n×1.
    C : array_like, optional
        C_m, 1×n (default: the first state).

    Raises
    ------
    InvalidValueError
        A matrix of the wrong shape or an A_m that is not Hurwitz.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray | None = None

    def __post_init__(self):
        A = square("A_m", self.A)
        n = A.shape[0]
        hurwitz("A_m", A)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", column("B_m", self.B, n))
        C = np.eye(1, n) if self.C is None else self.C
        object.__setattr__(self, "C", matrix("C_m", np.atleast_2d(np.asarray(C, dtype=float)), (1, n)))
