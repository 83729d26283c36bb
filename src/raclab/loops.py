"""What an adaptive loop is made of: plant, unmodeled dynamics, reference model, controller.

    x' = A x + B·(Λ·(u_a + θ*ᵀφ(x)) + d_in),   y = C x          (plant, spec 2 and 3.1)
    u_a = G_a(s)·e^{-s τ_a}·sat(u)                               (actuator: unmodeled)
    y_m = G_s(s)·e^{-s τ_s}·y + d_out + n                        (sensor: unmodeled)
    x_m' = A_m x_m + B_m r,   y_m = C_m x_m                      (reference model)
    u = θ̂ᵀω                                                      (controller structure)

Controller structures fix ω and so the meaning of θ̂:

* ``StateFeedback``:  ω = [−x, r, −φ(x)], θ̂ = [K̂, k̂_r, Θ̂]: u = −K̂x + k̂_r r − Θ̂ᵀφ(x)
* ``OutputFeedback``: ω = [r, y_m],       θ̂ = [k̂_r, k̂_y]:   u = k̂_r r + k̂_y y (Rohrs)

Each structure builds its frozen loop L(s; θ̄) = P(s)·C(s, θ̄), broken at the plant input
in negative feedback, with the unmodeled dynamics (``true=True``) or without (the nominal
L0), for ``loop_margins``.

A loop with ``sample_period_s = T_s`` runs its controller as a sampled-data controller
(sample, compute, zero-order hold; see ``raclab.simulate``). The adaptive law is designed for
the continuous loop, so the ZOH is unmodeled dynamics: the true frozen loop carries it as
its standard half-sample delay approximation e^{-s·T_s/2} (``sampling_delay_s``, part of
``unmodeled_delay_s``).
"""

from __future__ import annotations

import cmath
import functools
import math
import numbers
import operator
from dataclasses import dataclass, field

import numpy as np

from ._validate import integer, real_number
from ._values import ValueEquality
from .errors import invalid_type, invalid_value
from .laws import GradientLaw
from .lti import TransferFunction, polymul_stack, right_aligned, stack
from .signals import Constant, Signal, as_signal

__all__ = ["Plant", "Regressor", "FirstOrderLag", "SecondOrderMode", "StateSpaceDynamics",
           "TransportDelay", "Actuator", "Sensor", "ReferenceModel", "StateFeedback",
           "OutputFeedback", "AdaptiveLoop", "frozen_loops"]


def _matrix(name: str, value, shape: tuple[int | None, int | None]) -> np.ndarray:
    if isinstance(value, str):
        raise invalid_type(name, "a numeric matrix", value)
    try:
        array = np.atleast_2d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise invalid_type(name, "a numeric matrix", value) from None
    rows, cols = shape
    if array.ndim != 2 or (rows is not None and array.shape[0] != rows) or (
            cols is not None and array.shape[1] != cols):
        want = f"{rows if rows is not None else 'n'}x{cols if cols is not None else 'n'}"
        raise invalid_value(name, f"a {want} matrix", f"shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise invalid_value(name, "finite entries", value)
    array.setflags(write=False)
    return array


def _square(name: str, value) -> np.ndarray:
    matrix = _matrix(name, value, (None, None))
    if matrix.shape[0] != matrix.shape[1]:
        raise invalid_value(name, "a square matrix", f"shape {matrix.shape}")
    return matrix


def _column(name: str, value, rows: int) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1, 1) if not isinstance(value, str) else value
    return _matrix(name, array, (rows, 1))


def _positive(name: str, value) -> float:
    return real_number(name, value, lambda v: v > 0, "a finite number > 0")


def _hurwitz(name: str, A: np.ndarray) -> None:
    worst = float(np.max(np.linalg.eigvals(A).real)) if A.size else -1.0
    if worst >= 0:
        raise invalid_value(name, "a Hurwitz matrix (every eigenvalue with negative real part)",
                            f"an eigenvalue with real part {worst:g}")


# -- regressors --------------------------------------------------------------------------
REGRESSOR_TERMS = {"bias": 0, "state": 1, "abs_state_times_state": 2, "cube": 3, "linear": 4,
                   "function": 5}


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
            object.__setattr__(self, "linear_map", _matrix("linear_map", self.linear_map, (None, None)))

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
@dataclass(frozen=True, eq=False)
class Plant(ValueEquality):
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
        A = _square("A", self.A)
        n = A.shape[0]
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", _column("B", self.B, n))
        if not np.any(self.B):
            raise invalid_value("B", "an input matrix with a nonzero entry (with B = 0 the "
                                "input never reaches the plant)", self.B.ravel().tolist())
        C = np.eye(1, n) if self.C is None else self.C
        object.__setattr__(self, "C", _matrix("C", np.atleast_2d(np.asarray(C, dtype=float)), (1, n)))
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

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @functools.cached_property
    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of A (once per object: the loops of a sweep's chunk share it)."""
        return np.linalg.eigvals(self.A)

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
        A0 = _square("A0", A0)
        n = A0.shape[0]
        B = _column("B", B, n)
        rows = []
        for i, Ai in enumerate(A_terms):
            Ai = _matrix(f"A_terms[{i}]", Ai, (n, n))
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


# -- unmodeled dynamics ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FirstOrderLag(ValueEquality):
    """1/(1 + τs): z' = (in − z)/τ."""

    tau: float

    def __post_init__(self):
        object.__setattr__(self, "tau", _positive("tau", self.tau))

    def transfer_function(self) -> TransferFunction:
        return TransferFunction([1.0], [self.tau, 1.0])


@dataclass(frozen=True, eq=False)
class SecondOrderMode(ValueEquality):
    """ω_n²/(s² + 2ζω_n s + ω_n²), ζ > 0.

    Parameters
    ----------
    wn : float
        Natural frequency ω_n > 0 in rad/s.
    zeta : float
        Damping ratio ζ > 0.
    """

    wn: float
    zeta: float

    def __post_init__(self):
        object.__setattr__(self, "wn", _positive("wn", self.wn))
        object.__setattr__(self, "zeta", _positive("zeta", self.zeta))

    def transfer_function(self) -> TransferFunction:
        w2 = self.wn * self.wn
        return TransferFunction([w2], [1.0, 2 * self.zeta * self.wn, w2])


@dataclass(frozen=True, eq=False)
class StateSpaceDynamics(ValueEquality):
    """A stable SISO block z' = A z + B·in, out = C z + D·in.

    Parameters
    ----------
    A : array_like
        k×k, Hurwitz.
    B, C : array_like
        k×1 and 1×k.
    D : float, optional
        The feedthrough.

    Raises
    ------
    InvalidValueError
        A matrix of the wrong shape, an A that is not Hurwitz, or a D that is not finite.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float = 0.0

    def __post_init__(self):
        A = _square("A", self.A)
        k = A.shape[0]
        _hurwitz("A", A)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", _column("B", self.B, k))
        object.__setattr__(self, "C", _matrix("C", np.atleast_2d(np.asarray(self.C, dtype=float)), (1, k)))
        if isinstance(self.D, bool) or not isinstance(self.D, numbers.Real) or not math.isfinite(self.D):
            raise invalid_value("D", "a finite number", self.D)
        object.__setattr__(self, "D", float(self.D))

    def transfer_function(self) -> TransferFunction:
        return _ss_to_tf(self.A, self.B, self.C, np.array([[self.D]]))


@dataclass(frozen=True, eq=False)
class TransportDelay(ValueEquality):
    """e^{-s·seconds}: a buffer of round(seconds/dt) steps in the simulation."""

    seconds: float

    def __post_init__(self):
        object.__setattr__(self, "seconds", real_number("seconds", self.seconds, lambda v: v >= 0,
                                                        "a finite delay >= 0 s"))


DYNAMICS = (FirstOrderLag, SecondOrderMode, StateSpaceDynamics, TransportDelay)


def _chain(name: str, elements) -> tuple:
    elements = (elements,) if isinstance(elements, DYNAMICS) else tuple(elements)
    for element in elements:
        if not isinstance(element, DYNAMICS):
            raise invalid_type(name, "FirstOrderLag, SecondOrderMode, StateSpaceDynamics or "
                               "TransportDelay elements", element)
    return elements


@dataclass(frozen=True, eq=False)
class _Chain(ValueEquality):
    """Shared by Actuator and Sensor: a series of unmodeled elements."""

    dynamics: tuple = ()

    @property
    def delay_s(self) -> float:
        return sum(e.seconds for e in self.dynamics if isinstance(e, TransportDelay))

    def rational(self) -> TransferFunction:
        """The product of the rational elements (1 when there are none)."""
        return self._rational

    @functools.cached_property
    def _rational(self) -> TransferFunction:
        parts = [e.transfer_function() for e in self.dynamics if not isinstance(e, TransportDelay)]
        if not parts:
            return TransferFunction([1.0], [1.0])
        return functools.reduce(operator.mul, parts)  # products with the unit 1 are exact

    @property
    def is_rational_unity(self) -> bool:
        """No rational element (delays aside): the chain's rational part is 1."""
        return all(isinstance(element, TransportDelay) for element in self.dynamics)


@dataclass(frozen=True, eq=False)
class Actuator(_Chain):
    """Unmodeled input dynamics, with control saturation |u| <= u_max and a rate limit.

    Parameters
    ----------
    dynamics : element or sequence of elements, optional
        FirstOrderLag, SecondOrderMode, StateSpaceDynamics or TransportDelay, in series
        between the controller and the plant.
    u_max : float, optional
        Saturation level > 0 of the control (inf: none).
    rate_limit : float, optional
        Largest |du/dt| > 0 in units per second (inf: none).
    """

    u_max: float = math.inf
    rate_limit: float = math.inf

    def __post_init__(self):
        object.__setattr__(self, "dynamics", _chain("dynamics", self.dynamics))
        for name in ("u_max", "rate_limit"):
            object.__setattr__(self, name, real_number(name, getattr(self, name), lambda v: v > 0,
                                                       "a number > 0 (inf for none)", finite=False))


@dataclass(frozen=True, eq=False)
class Sensor(_Chain):
    """Unmodeled output (measurement) dynamics."""

    def __post_init__(self):
        object.__setattr__(self, "dynamics", _chain("dynamics", self.dynamics))


# -- reference model -------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ReferenceModel(ValueEquality):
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
        A = _square("A_m", self.A)
        n = A.shape[0]
        _hurwitz("A_m", A)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", _column("B_m", self.B, n))
        C = np.eye(1, n) if self.C is None else self.C
        object.__setattr__(self, "C", _matrix("C_m", np.atleast_2d(np.asarray(C, dtype=float)), (1, n)))

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @functools.cached_property
    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of A (once per object: the loops of a sweep's chunk share it)."""
        return np.linalg.eigvals(self.A)


# -- controller structures ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class StateFeedback(ValueEquality):
    """u = −K̂x + k̂_r r − Θ̂ᵀφ(x); θ̂ = [K̂ (n), k̂_r, Θ̂ (p)], e = x − x_m.

    ``regressor`` is the φ the controller cancels (usually the plant's).
    """

    regressor: Regressor = field(default_factory=Regressor)

    kind = "state"

    def parameter_count(self, n: int) -> int:
        return n + 1 + self.regressor.size(n)

    def parameter_names(self, n: int) -> list[str]:
        return ([f"K[{i}]" for i in range(n)] + ["k_r"]
                + [f"Theta[{i}]" for i in range(self.regressor.size(n))])

    def feedback_gain(self, theta: np.ndarray, n: int) -> np.ndarray:
        """The linear state feedback the frozen controller applies: K̄ + Θ̄ᵀ∂φ/∂x(0).

        Parameters
        ----------
        theta : numpy.ndarray
            θ̄ = [K̄, k̄_r, Θ̄], one row per frozen loop (or one vector).
        n : int
            The plant order.

        Returns
        -------
        numpy.ndarray
            The gains on x, shape (..., n).
        """
        theta = np.asarray(theta, dtype=float)
        return theta[..., :n] + theta[..., n + 1:] @ self.regressor.jacobian_at_zero(n)


@dataclass(frozen=True, eq=False)
class OutputFeedback(ValueEquality):
    """u = k̂_r r + k̂_y y (the Rohrs form); θ̂ = [k̂_r, k̂_y], e = y − y_m."""

    kind = "output"

    def parameter_count(self, n: int) -> int:
        return 2

    def parameter_names(self, n: int) -> list[str]:
        return ["k_r", "k_y"]


# -- the loop ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class AdaptiveLoop(ValueEquality):
    """A complete adaptive loop: everything ``simulate`` and the frozen analysis need.

    Parameters
    ----------
    plant, reference_model, controller, law
        See the module docstring.
    actuator, sensor
        Unmodeled dynamics in series at the plant input and output.
    reference, input_disturbance, output_disturbance, noise : Signal or float
    theta0 : array_like, optional
        Initial estimates (zeros by default).
    x0 : array_like, optional
        Initial plant state (zeros by default).
    sample_period_s : float, optional
        T_s of a sampled-data controller (seconds, finite, > 0): the controller samples the
        measurement at t_k = k·T_s, forms e, ω, u and one Euler step of the adaptive law
        over T_s, and holds u and θ̂ until the next sample (zero-order hold). ``None`` (the
        default) is the continuous controller. The simulation step dt must divide T_s.

    Raises
    ------
    InvalidTypeError
        A part of the wrong kind.
    InvalidValueError
        Parts that do not fit together (orders, error form, a sensor or output signals with
        state feedback), or θ̂(0), x(0) or Q of the wrong size.
    """

    plant: Plant
    reference_model: ReferenceModel
    controller: StateFeedback | OutputFeedback
    law: GradientLaw
    actuator: Actuator = field(default_factory=Actuator)
    sensor: Sensor = field(default_factory=Sensor)
    reference: Signal = 1.0
    input_disturbance: Signal = 0.0
    output_disturbance: Signal = 0.0
    noise: Signal = 0.0
    theta0: tuple[float, ...] | None = None
    x0: tuple[float, ...] | None = None
    sample_period_s: float | None = None

    def __post_init__(self):
        for name, kind in (("plant", Plant), ("reference_model", ReferenceModel),
                           ("controller", (StateFeedback, OutputFeedback)), ("law", GradientLaw),
                           ("actuator", Actuator), ("sensor", Sensor)):
            if not isinstance(getattr(self, name), kind):
                raise invalid_type(name, f"a raclab {kind.__name__ if isinstance(kind, type) else 'controller'}",
                                   getattr(self, name))
        for name in ("reference", "input_disturbance", "output_disturbance", "noise"):
            object.__setattr__(self, name, as_signal(getattr(self, name), name))
        n = self.plant.order
        if self.controller.kind == "state":
            if self.reference_model.order != n:
                raise invalid_value("reference_model", f"order {n} (the plant's) for state feedback",
                                    self.reference_model.order)
            if n > 1 and self.law.error != "lyapunov":
                raise invalid_value("law.error", "'lyapunov' (ε = eᵀPB) for state feedback of "
                                    "order > 1", self.law.error)
            for name in ("noise", "output_disturbance"):
                if getattr(self, name) != Constant(0.0):
                    raise invalid_value(name, "none with state feedback (the controller reads the "
                                        "state directly; use output feedback for a measured y)",
                                        getattr(self, name))
            if self.sensor.dynamics:
                raise invalid_value("sensor", "no sensor dynamics with state feedback (the state "
                                    "is measured directly)", self.sensor.dynamics)
        q = self.controller.parameter_count(n)
        theta0 = np.zeros(q) if self.theta0 is None else np.atleast_1d(np.asarray(self.theta0, dtype=float))
        if theta0.shape != (q,) or not np.all(np.isfinite(theta0)):
            raise invalid_value("theta0", f"{q} finite values ({', '.join(self.controller.parameter_names(n))})",
                                self.theta0)
        object.__setattr__(self, "theta0", tuple(theta0.tolist()))
        x0 = np.zeros(n) if self.x0 is None else np.atleast_1d(np.asarray(self.x0, dtype=float))
        if x0.shape != (n,) or not np.all(np.isfinite(x0)):
            raise invalid_value("x0", f"{n} finite values", self.x0)
        object.__setattr__(self, "x0", tuple(x0.tolist()))
        self.law.check_size(q)
        if self.sample_period_s is not None:
            object.__setattr__(self, "sample_period_s", real_number(
                "sample_period_s", self.sample_period_s, lambda v: v > 0,
                "None (a continuous controller) or a finite sampling period > 0 s"))
        if self.law.Q is not None and self.law.Q.shape[0] != self.reference_model.order:
            raise invalid_value("law.Q", f"a {self.reference_model.order}x{self.reference_model.order} "
                                "matrix (the reference model's order)", f"shape {self.law.Q.shape}")

    @property
    def parameter_count(self) -> int:
        return self.controller.parameter_count(self.plant.order)

    @property
    def parameter_names(self) -> list[str]:
        return self.controller.parameter_names(self.plant.order)

    def lyapunov_pb(self) -> np.ndarray:
        """PB with A_mᵀP + PA_m = −Q (the law's Q): the weighting of e in ε = eᵀPB."""
        Q = self.law.Q if self.law.Q is not None else np.eye(self.reference_model.order)
        from scipy.linalg import solve_continuous_lyapunov

        P = solve_continuous_lyapunov(self.reference_model.A.T, -np.asarray(Q))
        return (P @ self.plant.B).ravel()

    # -- frozen loops ------------------------------------------------------------------------
    def unmodeled(self) -> TransferFunction:
        """The rational unmodeled dynamics G_a·G_s (1 when there are none)."""
        return self._unmodeled

    @functools.cached_property
    def _unmodeled(self) -> TransferFunction:  # built once: frozen analysis asks often
        if self.sensor.is_rational_unity:
            return self.actuator.rational()
        if self.actuator.is_rational_unity:
            return self.sensor.rational()
        return self.actuator.rational() * self.sensor.rational()

    @property
    def sampling_delay_s(self) -> float:
        """T_s/2: the delay that stands for the zero-order hold of a sampled controller.

        The exact ZOH, (1 − e^{-sT_s})/(sT_s) = e^{-sT_s/2}·sinc(ωT_s/2), is not rational;
        its phase is that of e^{-sT_s/2} below the Nyquist frequency π/T_s, and the sinc
        gain (<= 1) and the aliasing of the sampler are left out. 0 for a continuous loop.
        """
        return 0.0 if self.sample_period_s is None else 0.5 * self.sample_period_s

    @property
    def unmodeled_delay_s(self) -> float:
        """Total delay of the true loop that the design model leaves out: the actuator's and
        the sensor's transport delays, plus the ZOH's ``sampling_delay_s``."""
        return self.actuator.delay_s + self.sensor.delay_s + self.sampling_delay_s

    def frozen_controller(self, theta) -> np.ndarray:
        """C(θ̄): static for both structures, in negative feedback at the plant input.

        State feedback: the gain K̄ + Θ̄ᵀ∂φ/∂x(0) on x (one row per θ̄); output feedback: −k̄_y
        on y. The reference path (k̄_r) is outside the loop and does not enter L.
        """
        theta = np.asarray(theta, dtype=float)
        if self.controller.kind == "state":
            return self.controller.feedback_gain(theta, self.plant.order)
        return -theta[..., 1:2]

    def frozen_loop(self, theta, *, true: bool = True) -> TransferFunction:
        """L(s; θ̄) broken at the plant input, for one θ̄ or a stack of them (a batch).

        With ``true`` the unmodeled dynamics (and delay) are included; without, it is the
        nominal L0 the adaptive law was designed for. The delay of the true loop includes,
        for a sampled controller, the ZOH as the half-sample delay e^{-s·T_s/2} (an
        approximation: see ``sampling_delay_s``).

        Parameters
        ----------
        theta : array_like
            θ̄, one vector or a 2-D stack of them (one per row).
        true : bool, optional
            Include the unmodeled dynamics and delay.

        Returns
        -------
        TransferFunction
            Single for one θ̄, a batch for a stack.
        """
        theta = np.asarray(theta, dtype=float)
        loop = frozen_loops([self], [np.atleast_2d(theta)], true=true)
        return loop[0] if theta.ndim == 1 else loop

    def _nominal_parts(self, theta: np.ndarray):
        """(numerators, one per row of ``theta``; their denominator) of the nominal frozen
        loops L0, as arrays: what :func:`frozen_loops` stacks over many loops."""
        if self.controller.kind == "state":
            # L = K (sI − A)⁻¹ BΛ is linear in the gain K: its numerator is K times the
            # numerators of the n unit gains, one state-space conversion each for any batch
            basis, den = self.plant.state_feedback_basis
            return self.frozen_controller(theta) @ basis, den
        base = self.plant.transfer_function()
        return self.frozen_controller(theta) * base.num[None, :], base.den

    @functools.cached_property
    def linear_modes(self) -> np.ndarray:
        """Eigenvalues of the loop's linear parts (plant, reference model, unmodeled
        elements): the modes a simulation step must follow."""
        modes = [self.plant.eigenvalues, self.reference_model.eigenvalues]
        for element in self.actuator.dynamics + self.sensor.dynamics:
            if isinstance(element, FirstOrderLag):
                modes.append(np.array([-1.0 / element.tau]))
            elif isinstance(element, SecondOrderMode):  # ω_n(−ζ ± √(ζ² − 1))
                root = cmath.sqrt(element.zeta * element.zeta - 1.0)
                modes.append(element.wn * np.array([-element.zeta + root, -element.zeta - root]))
            elif isinstance(element, StateSpaceDynamics):
                modes.append(np.linalg.eigvals(element.A))
        return np.concatenate(modes)

    @functools.cached_property
    def frozen_parameters(self) -> tuple[int, ...]:
        """Indices of the parameters the frozen loop depends on (k_r, for one, never does):
        those whose unit change moves the numerator of L(s; θ̄) (it is affine in θ̄)."""
        q = self.parameter_count
        num, _ = self._nominal_parts(np.vstack([np.zeros(q), np.eye(q)]))
        moves = np.abs(num[1:] - num[0]).max(axis=1)
        scale = max(float(np.abs(num).max()), 1e-300)
        return tuple(j for j in range(q) if moves[j] > 1e-12 * scale)

    def nominal_complementary_sensitivity(self, theta) -> TransferFunction:
        from .lti import complementary_sensitivity

        return complementary_sensitivity(self.frozen_loop(theta, true=False))


def frozen_loops(loops, thetas, *, true: bool = True) -> TransferFunction:
    """``loops[i].frozen_loop(thetas[i])`` of every i (``thetas[i]`` 2-D, one θ̄ per row),
    as one batch, rows in order: loop 0's, then loop 1's, ...

    The nominal loops come from each loop; the unmodeled dynamics of all of them enter in
    two row-wise products (and, for a sampled controller, the ZOH's half sample in the
    delay). Each row's coefficients are those of its own loop alone: bit for bit the same
    whatever else is in the batch.

    Parameters
    ----------
    loops : sequence of AdaptiveLoop
        The loops.
    thetas : sequence of numpy.ndarray
        Per loop, its θ̄ values, 2-D with one row each.
    true : bool, optional
        Include the unmodeled dynamics and delay (else the nominal loops L0).

    Returns
    -------
    TransferFunction
        A batch of sum(len(thetas[i])) loops.
    """
    parts = [loop._nominal_parts(theta) for loop, theta in zip(loops, thetas)]
    if not true:
        return stack([(num, den, 0.0) for num, den in parts])
    counts = [num.shape[0] for num, _ in parts]
    unmodeled = [loop.unmodeled() for loop in loops]
    num = polymul_stack(right_aligned([num for num, _ in parts]),
                        np.repeat(right_aligned([np.atleast_2d(g.num) for g in unmodeled]),
                                  counts, axis=0))
    den = polymul_stack(right_aligned([np.atleast_2d(den) for _, den in parts]),
                        right_aligned([np.atleast_2d(g.den) for g in unmodeled]))
    return TransferFunction(num, np.repeat(den, counts, axis=0),
                            np.repeat([loop.unmodeled_delay_s for loop in loops], counts))
