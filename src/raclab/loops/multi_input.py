"""Multi-input adaptive loops: a plant with m inputs under state-feedback MRAC, and its
frozen loops as MIMO state space (the plant input broken, for :mod:`raclab.mimo`).

    x' = A x + B(Λ(u_a + Θ*ᵀφ(x)) + d_in) + B_c r   B n×m, Λ = diag(λ) (signs known)
    u_a,j = G_a,j(s)·sat_j(u_j)                        one actuator per input channel
    x̃_i = G_s,i(s)·x_i                                 one sensor per measured state
    x_m' = A_m x_m + B_m r                             r: k commands (k = m usually)
    u = −K̂_xᵀx̃ + K̂_rᵀr − Θ̂ᵀφ(x̃) = Θ̂_allᵀω,  ω = [−x̃, r, −φ(x̃)]
    Θ̂_all' = −Γ ω εᵀ,  ε = B_sᵀ P e,  B_s = B·sgn(Λ),  e = x̃ − x_m   (plus modifications)

A plant that measures p outputs y = C x instead of its state runs the controller on an
observer (:class:`OutputObserver`): the reference model corrected by the output error,

    ỹ_k = G_s,k(s)·y_k                                 one sensor per measured output
    x̂' = A_m x̂ + B_m r + L(ỹ − C x̂)                   (x_m of the run is x̂)
    u = Θ̂_allᵀω,  ω = [−x̂, r, −φ(x̂)],  Θ̂_all' = −Γ ω εᵀ,  ε = E(ỹ − C x̂)

the output-feedback MRAC of Lavretsky & Wise (2013, ch. 14; Lavretsky, IEEE TAC 57(6),
2012), whose L and E :func:`lavretsky_wise_observer` designs. Its frozen controller is
dynamic, K(s) = K̄(sI − A_m + LC)⁻¹L from ỹ to u.

B_c (zero by default) carries commands that enter the plant directly, as the integral of
the tracking error of an integral-augmented plant does (x_e' = r − z; Lavretsky & Wise 2013,
ch. 10). θ̂ is Θ̂_all (n + k + p rows, one column per input) flattened column by column: the
parameters of channel j are θ̂[j·w : (j+1)·w], w = n + k + p, and channel j's law is the
single-input law with ε_j (so every modification acts per column: the dead zone and the
e-modification on |ε_j|, the norm ball and the switching σ on ‖θ̂_j‖). Γ (w×w) is shared
by the columns; a box may bound every entry. A single-input loop is this loop with m = 1.

The controller and the law see the measured state x̃; the plant's own φ(x) is of the true
state. Without sensor dynamics x̃ = x. A sensor's states start at 0, as a single-input
loop's do.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .._validate import real_number
from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ..laws import GradientLaw
from ..signals import Constant, Signal, as_signal
from ._checks import hurwitz, lyapunov_p, matrix, positive, square, warn_redundant
from .plant import Regressor, _StateMatrix
from .unmodeled import (Actuator, FirstOrderLag, SecondOrderMode, Sensor, TransportDelay,
                        element_modes)

__all__ = ["MultiInputPlant", "MultiInputReferenceModel", "MultiInputLoop", "OutputObserver",
           "lavretsky_wise_observer"]

_NO_ACTUATOR, _NO_SENSOR = Actuator(), Sensor()


@dataclass(frozen=True, eq=False)
class MultiInputPlant(_StateMatrix, ValueEquality):
    """x' = A x + B(Λ(u + Θ*ᵀφ(x)) + d_in) + B_c r with m inputs; its state is measured,
    or p outputs y = C x.

    Parameters
    ----------
    A, B : array_like
        n×n and n×m (B of full column rank).
    input_effectiveness : array_like, optional
        The diagonal of Λ, m nonzero numbers (ones by default): the unknown control
        effectiveness of each input, its sign known to the law.
    regressor : Regressor, optional
        φ(x) of the matched uncertainty (p entries).
    theta_star : array_like, optional
        Θ*, p×m: its true coefficients, one column per input (zeros by default).
    command_input : array_like, optional
        B_c, n×k: how the k commands enter the plant directly (none by default).
    C : array_like, optional
        p×n: the measured outputs y = C x when the state is not measured (a loop on such
        a plant needs an :class:`OutputObserver`). None (the default): the state.

    Raises
    ------
    InvalidTypeError
        A regressor that is not a Regressor.
    InvalidValueError
        Matrices of the wrong shapes, a B without full column rank, a zero Λ entry, a
        Θ* of the wrong shape, or a C without full row rank.
    """

    A: np.ndarray
    B: np.ndarray
    input_effectiveness: tuple | np.ndarray | None = None
    regressor: Regressor = field(default_factory=Regressor)
    theta_star: np.ndarray | None = None
    command_input: np.ndarray | None = None
    C: np.ndarray | None = None

    def __post_init__(self):
        A = square("A", self.A)
        n = A.shape[0]
        object.__setattr__(self, "A", A)
        B = matrix("B", self.B, (n, None))
        if np.linalg.matrix_rank(B) < B.shape[1]:
            raise invalid_value("B", "an n×m input matrix of full column rank (every input "
                                "acts, and differently)", B.tolist())
        object.__setattr__(self, "B", B)
        m = B.shape[1]
        lam = np.ones(m) if self.input_effectiveness is None else np.atleast_1d(
            np.asarray(self.input_effectiveness, dtype=float))
        if lam.shape != (m,) or not np.isfinite(lam).all() or np.any(lam == 0):
            raise invalid_value("input_effectiveness", f"{m} finite nonzero numbers (the "
                                "diagonal of Λ, one per input)", self.input_effectiveness)
        lam.setflags(write=False)
        object.__setattr__(self, "input_effectiveness", lam)
        if not isinstance(self.regressor, Regressor):
            raise invalid_type("regressor", "a raclab Regressor", self.regressor)
        p = self.regressor.size(n)
        theta = np.zeros((p, m)) if self.theta_star is None else self.theta_star
        object.__setattr__(self, "theta_star", matrix("theta_star", theta, (p, m)) if p
                           else np.zeros((0, m)))
        if self.command_input is not None:
            object.__setattr__(self, "command_input", matrix("command_input", self.command_input,
                                                             (n, None)))
        if self.C is not None:
            C = matrix("C", self.C, (None, n))
            if np.linalg.matrix_rank(C) < C.shape[0]:
                raise invalid_value("C", "a p×n output matrix of full row rank (every output "
                                    "measures something else)", C.tolist())
            object.__setattr__(self, "C", C)

    @property
    def inputs(self) -> int:
        return self.B.shape[1]

    @property
    def outputs(self) -> int:
        """p, the measured outputs (n when the state is measured)."""
        return self.order if self.C is None else self.C.shape[0]

    @property
    def output_matrix(self) -> np.ndarray:
        """C, or the identity when the state is measured."""
        return np.eye(self.order) if self.C is None else self.C

    @functools.cached_property
    def effective_A(self) -> np.ndarray:
        """A + BΛΘ*ᵀ∂φ/∂x(0): the state matrix with the matched term at its linear part."""
        jacobian = self.regressor.jacobian_at_zero(self.order)
        return self.A + (self.B * self.input_effectiveness) @ self.theta_star.T @ jacobian


@dataclass(frozen=True, eq=False)
class MultiInputReferenceModel(_StateMatrix, ValueEquality):
    """x_m' = A_m x_m + B_m r with k commands, A_m Hurwitz.

    Parameters
    ----------
    A, B : array_like
        A_m n×n (Hurwitz) and B_m n×k.
    """

    A: np.ndarray
    B: np.ndarray

    def __post_init__(self):
        A = square("A_m", self.A)
        hurwitz("A_m", A)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", matrix("B_m", self.B, (A.shape[0], None)))


@dataclass(frozen=True, eq=False)
class OutputObserver(ValueEquality):
    """The observer of an output-feedback multi-input loop: x̂' = A_m x̂ + B_m r + L(ỹ − C x̂)
    (the reference model corrected by the measured outputs' error), and the law's error
    ε = E(ỹ − C x̂) (module docstring).

    Parameters
    ----------
    gain : array_like
        L, n×p (n the plant order, p its measured outputs).
    error_gain : array_like
        E, m×p: how the output error drives each input channel's law (its rows carry
        sgn(Λ)). :func:`lavretsky_wise_observer` designs both.

    Raises
    ------
    InvalidValueError
        A matrix with non-finite entries (the shapes are checked by the loop).
    """

    gain: np.ndarray
    error_gain: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "gain", matrix("observer.gain", self.gain, (None, None)))
        object.__setattr__(self, "error_gain", matrix("observer.error_gain", self.error_gain,
                                                      (None, None)))


def lavretsky_wise_observer(plant: MultiInputPlant, *, nu: float, q0=None, r0=None,
                            eta: float = 0.0) -> OutputObserver:
    """The observer gain L and the error gain E of the output-feedback MRAC of Lavretsky
    & Wise (2013, sec. 14.4; Lavretsky 2012) for a plant with as many outputs as inputs.

    L = P_v Cᵀ R_v⁻¹ with P_v the solution of the Riccati equation

        P_v(A + ηI)ᵀ + (A + ηI)P_v − P_v Cᵀ R_v⁻¹ C P_v + Q_v = 0,
        Q_v = Q_0 + (1 + 1/ν)·B Bᵀ,  R_v = ν/(1 + ν)·R_0,

    and E = sgn(Λ)·Wᵀ R_0^{-1/2}, W the orthogonal matrix that makes Bᵀ Cᵀ R_0^{-1/2} W
    symmetric positive definite (its polar factor). As ν → 0, P_v⁻¹B → Cᵀ R_0^{-1/2} W: the
    output error then stands in for the unmeasured state error of the state-feedback law
    (ε = Bᵀ P e). A plant with more outputs than inputs needs the squared-up input
    matrix of the paper, which this design does not build (give L and E directly).

    Parameters
    ----------
    plant : MultiInputPlant
        With C (p = m outputs), C·B nonsingular and no transmission zero in the closed
        right half-plane (the design's conditions).
    nu : float
        ν > 0: smaller is closer to the state-feedback law, with a faster observer.
    q0, r0 : array_like, optional
        Q_0 (n×n, symmetric, >= 0) and R_0 (p×p, symmetric, > 0); identities by default.
    eta : float, optional
        η >= 0: the observer's poles are left of −η (a stability margin).

    Returns
    -------
    OutputObserver

    Raises
    ------
    InvalidValueError
        A plant without C or with p ≠ m, C·B singular, a transmission zero with real part
        >= 0, or ν, η, Q_0, R_0 out of range.
    """
    from scipy.linalg import eigvals, solve_continuous_are, sqrtm

    if not isinstance(plant, MultiInputPlant):
        raise invalid_type("plant", "a raclab MultiInputPlant", plant)
    n, m = plant.order, plant.inputs
    if plant.C is None or plant.outputs != m:
        raise invalid_value("plant.C", f"{m} measured outputs (as many as inputs)",
                            "the state" if plant.C is None else f"{plant.outputs} outputs")
    nu = positive("nu", nu)
    eta = real_number("eta", eta, lambda v: v >= 0, "a finite number >= 0")
    q0 = np.eye(n) if q0 is None else matrix("q0", q0, (n, n))
    r0 = np.eye(m) if r0 is None else matrix("r0", r0, (m, m))
    for name, value, low in (("q0", q0, -1e-12), ("r0", r0, 1e-300)):
        if not np.allclose(value, value.T) or np.min(np.linalg.eigvalsh(value)) < low:
            raise invalid_value(name, "a symmetric " + ("positive semidefinite" if low < 0
                                                        else "positive definite") + " matrix",
                                value.tolist())
    A, B, C = plant.A, plant.B, plant.C
    if np.linalg.matrix_rank(C @ B) < m:
        raise invalid_value("plant", "C·B nonsingular (relative degree one in every output)",
                            (C @ B).tolist())
    pencil = np.block([[A, B], [C, np.zeros((m, m))]])
    mass = np.zeros((n + m, n + m))
    mass[:n, :n] = np.eye(n)
    zeros = eigvals(pencil, mass)
    zeros = zeros[np.isfinite(zeros)]
    if zeros.size and np.max(zeros.real) >= 0.0:
        raise invalid_value("plant", "no transmission zero in the closed right half-plane "
                            "(minimum phase from u to y)",
                            f"a zero at {complex(zeros[np.argmax(zeros.real)]):.6g}")
    q_v = q0 + (1.0 + 1.0 / nu) * B @ B.T
    r_v = nu / (1.0 + nu) * r0
    p_v = solve_continuous_are((A + eta * np.eye(n)).T, C.T, q_v, r_v)
    gain = p_v @ C.T @ np.linalg.inv(r_v)
    r0_half = np.real(np.linalg.inv(sqrtm(r0)))
    u, _, vh = np.linalg.svd(B.T @ C.T @ r0_half)
    w = (u @ vh).T
    error_gain = np.sign(plant.input_effectiveness)[:, None] * (w.T @ r0_half)
    return OutputObserver(gain, error_gain)


def _per_channel(name: str, value, m: int, kind, convert=None, what: str = "input") -> tuple:
    """One entry per input channel (or command): a sequence of m, or one value for all."""
    values = tuple(value) if isinstance(value, (list, tuple)) else (value,) * m
    if len(values) != m:
        raise invalid_value(name, f"one entry per {what} ({m}), or one for every {what}",
                            f"{len(values)} entries")
    if convert is not None:
        values = tuple(convert(v, f"{name}[{j}]") for j, v in enumerate(values))
    for j, v in enumerate(values):
        if not isinstance(v, kind):
            raise invalid_type(f"{name}[{j}]", f"a raclab {kind.__name__}", v)
    return values


@dataclass(frozen=True, eq=False)
class MultiInputLoop(ValueEquality):
    """State-feedback MRAC of a plant with m inputs (see the module docstring).

    Parameters
    ----------
    plant : MultiInputPlant
    reference_model : MultiInputReferenceModel
        Of the plant's order; its k commands are r (the plant's ``command_input``, when
        given, takes the same k).
    law : GradientLaw
        ``error="lyapunov"``; Γ a scalar, w gains or a w×w matrix (w = n + k + p, the
        entries of ω), shared by the columns; a box with one bound or n_θ = w·m of them
        (θ̂'s order: column by column).
    regressor : Regressor, optional
        The φ(x) the controller cancels (usually the plant's).
    actuators : Actuator or sequence of m Actuator, optional
        Each input channel's unmodeled dynamics (lags, modes, blocks, a transport delay),
        saturation and rate limit (one for all channels, or one per channel).
    references : Signal or float, or a sequence of k of them
        The commands r (one value for every command, or one each).
    input_disturbances : Signal or float, or a sequence of m of them
        d_in,j per input (one value for every input, or one each).
    theta0 : array_like, optional
        Θ̂_all(0), w×m (or n_θ values column by column); zeros by default.
    x0 : array_like, optional
        x(0), n values; zeros by default.
    sensors : Sensor or sequence of Sensor, optional
        Each measurement's unmodeled dynamics x̃_i = G_s,i(s)·x_i (one for all, or one per
        measured state, or per measured output with an observer; none by default). A
        sensor delay is refused: the measurements of a multi-input loop are not buffered.
    observer : OutputObserver, optional
        Output feedback on the plant's p measured outputs (the plant must have C): the
        controller and the law run on the observer's x̂ (module docstring). None (the
        default): state feedback.

    Raises
    ------
    InvalidTypeError
        A part of the wrong kind.
    InvalidValueError
        Parts that do not fit together (orders, inputs, the error form, a plant with C
        but no observer), or θ̂(0), x(0), Γ, a box or the observer's gains of the wrong
        size.
    """

    plant: MultiInputPlant
    reference_model: MultiInputReferenceModel
    law: GradientLaw
    regressor: Regressor = field(default_factory=Regressor)
    actuators: Actuator | tuple = _NO_ACTUATOR
    references: Signal | float | tuple = 1.0
    input_disturbances: Signal | float | tuple = 0.0
    theta0: np.ndarray | None = None
    x0: tuple[float, ...] | None = None
    sensors: Sensor | tuple = _NO_SENSOR
    observer: OutputObserver | None = None

    # what simulate reads of every loop, fixed for this structure (the single-input sensor
    # of y; a multi-input loop's sensors are per measured state)
    sensor = _NO_SENSOR
    sample_period_s = None
    output_disturbance = noise = Constant(0.0)

    def __post_init__(self):
        for name, kind in (("plant", MultiInputPlant), ("reference_model", MultiInputReferenceModel),
                           ("law", GradientLaw), ("regressor", Regressor)):
            if not isinstance(getattr(self, name), kind):
                raise invalid_type(name, f"a raclab {kind.__name__}", getattr(self, name))
        n, m, k = self.plant.order, self.plant.inputs, self.reference_model.B.shape[1]
        if self.reference_model.order != n:
            raise invalid_value("reference_model", f"order {n} (the plant's)",
                                self.reference_model.order)
        if self.plant.command_input is not None and self.plant.command_input.shape[1] != k:
            raise invalid_value("plant.command_input", f"{k} columns (the reference model's "
                                "commands)", f"shape {self.plant.command_input.shape}")
        if self.law.error != "lyapunov":
            raise invalid_value("law.error", "'lyapunov' (ε = B_sᵀPe) for a multi-input loop",
                                self.law.error)
        object.__setattr__(self, "actuators", _per_channel("actuators", self.actuators, m, Actuator))
        self._check_observer()
        warn_redundant(self.regressor)
        object.__setattr__(self, "sensors", _per_channel(
            "sensors", self.sensors, self.outputs, Sensor,
            what="measured output" if self.has_observer else "measured state"))
        for i, sensor in enumerate(self.sensors):
            if sensor.delay_s > 0:
                raise invalid_value(f"sensors[{i}]", "no transport delay (the measurements of a "
                                    "multi-input loop are not buffered)",
                                    f"a delay of {sensor.delay_s:g} s")
        for name, size, what in (("references", k, "command"), ("input_disturbances", m, "input")):
            object.__setattr__(self, name, _per_channel(name, getattr(self, name), size, Signal,
                                                        as_signal, what))
        w, q = self.regressor_size, self.parameter_count
        theta0 = np.zeros(q) if self.theta0 is None else np.asarray(self.theta0, dtype=float)
        if theta0.shape == (w, m):
            theta0 = theta0.T.ravel()
        if theta0.shape != (q,) or not np.isfinite(theta0).all():
            raise invalid_value("theta0", f"a {w}×{m} matrix (or {q} finite values, column by "
                                "column)", self.theta0)
        object.__setattr__(self, "theta0", tuple(theta0.tolist()))
        x0 = np.zeros(n) if self.x0 is None else np.atleast_1d(np.asarray(self.x0, dtype=float))
        if x0.shape != (n,) or not np.isfinite(x0).all():
            raise invalid_value("x0", f"{n} finite values", self.x0)
        object.__setattr__(self, "x0", tuple(x0.tolist()))
        self.law.check_size(w, parameters=q)
        if self.law.Q is not None and self.law.Q.shape[0] != n:
            raise invalid_value("law.Q", f"a {n}x{n} matrix (the reference model's order)",
                                f"shape {self.law.Q.shape}")
        if self.law.Q is not None and self.has_observer:
            raise invalid_value("law.Q", "none with an observer (its law's error is "
                                "ε = E(ỹ − C x̂), E the observer's error_gain)", "a Q")

    def _check_observer(self) -> None:
        n, m, p = self.plant.order, self.plant.inputs, self.plant.outputs
        if self.observer is None:
            if self.plant.C is not None:
                raise invalid_value("observer", f"an OutputObserver (the plant measures {p} "
                                    "outputs y = C x, not its state)", None)
            return
        if not isinstance(self.observer, OutputObserver):
            raise invalid_type("observer", "a raclab OutputObserver", self.observer)
        for name, value, shape in (("observer.gain", self.observer.gain, (n, p)),
                                   ("observer.error_gain", self.observer.error_gain, (m, p))):
            if value.shape != shape:
                raise invalid_value(name, f"a {shape[0]}×{shape[1]} matrix", f"shape {value.shape}")

    @property
    def has_observer(self) -> bool:
        """Output feedback through an observer (else state feedback)."""
        return self.observer is not None

    @property
    def outputs(self) -> int:
        """The measurements the controller reads: the p outputs, or the n states."""
        return self.plant.outputs

    # -- what the simulation reads -----------------------------------------------------------
    @property
    def inputs(self) -> int:
        return self.plant.inputs

    @property
    def control_regressor(self) -> Regressor:
        """The φ(x) the controller cancels."""
        return self.regressor

    @property
    def commands(self) -> int:
        """k, the entries of r."""
        return self.reference_model.B.shape[1]

    @property
    def command_input(self) -> np.ndarray:
        """B_c (n×k): the plant's, or zeros."""
        given = self.plant.command_input
        return np.zeros((self.plant.order, self.commands)) if given is None else given

    @property
    def regressor_size(self) -> int:
        """w, the entries of ω = [−x, r, −φ(x)]: the parameters of one channel."""
        return self.plant.order + self.commands + self.regressor.size(self.plant.order)

    @property
    def parameter_count(self) -> int:
        return self.regressor_size * self.inputs

    @property
    def parameter_names(self) -> list[str]:
        n, p = self.plant.order, self.regressor.size(self.plant.order)
        return [name for j in range(self.inputs) for name in
                [f"K_x[{i},{j}]" for i in range(n)] + [f"K_r[{k},{j}]" for k in range(self.commands)]
                + [f"Theta[{i},{j}]" for i in range(p)]]

    @property
    def signal_set(self) -> tuple:
        """The signals the kernel reads: r (k), d_in (m), d_out, noise."""
        return self.references + self.input_disturbances + (self.output_disturbance, self.noise)

    def lyapunov_pb(self) -> np.ndarray:
        """P·B·sgn(Λ) (n×m) with A_mᵀP + PA_m = −Q (the law's Q): ε = (P B sgn Λ)ᵀ e."""
        P = lyapunov_p(self.reference_model.A, self.law.Q)
        return P @ self.plant.B * np.sign(self.plant.input_effectiveness)

    @functools.cached_property
    def linear_modes(self) -> np.ndarray:
        """Eigenvalues of the linear parts: the modes a simulation step must follow (the
        observer's A_m − LC among them)."""
        observer = [np.linalg.eigvals(self.observer_system.a)] if self.has_observer else []
        return np.concatenate([self.plant.eigenvalues, self.reference_model.eigenvalues,
                               *observer, *element_modes(e for chain in self.actuators + self.sensors
                                                         for e in chain.dynamics)])

    @functools.cached_property
    def frozen_parameters(self) -> tuple[int, ...]:
        """The parameters the frozen loop depends on: K̂_x, and Θ̂ where φ has a linear part
        (K̂_r never enters the loop)."""
        n, m, w = self.plant.order, self.inputs, self.regressor_size
        jacobian = self.regressor.jacobian_at_zero(n)
        moves = np.concatenate([np.ones(n), np.zeros(self.commands), np.abs(jacobian).max(axis=1)
                                if jacobian.size else np.zeros(0)])
        return tuple(j * w + i for j in range(m) for i in range(w) if moves[i] > 0)

    # -- frozen loops ------------------------------------------------------------------------
    def frozen_gain(self, theta) -> np.ndarray:
        """K̄ (m×n, u = −K̄x̃ in the loop, −K̄x̂ with an observer): K̂_xᵀ + Θ̂ᵀ∂φ/∂x(0) at θ̄, for one θ̄ or a stack
        (shape (..., m, n)). K̂_r is outside the loop."""
        n, m, w = self.plant.order, self.inputs, self.regressor_size
        theta = np.asarray(theta, dtype=float)
        columns = theta.reshape(theta.shape[:-1] + (m, w))
        return columns[..., :n] + columns[..., n + self.commands:] @ self.regressor.jacobian_at_zero(n)

    @functools.cached_property
    def frozen_plant(self):
        """The plant the frozen gain K̄ closes (u = −K̄·x̃, or −K̄·x̂), as a MIMO StateSpace
        from u (m): the actuator chains (block diagonal) in series with (A_eff, BΛ, C),
        then the sensor chains when some measurement has one, then, with an observer, the
        observer from ỹ to x̂ (``observer_system``). A transport delay is refused (see
        ``rational_frozen_plant``)."""
        self._refuse_delays()
        return self.rational_frozen_plant

    def _refuse_delays(self) -> None:
        for j, actuator in enumerate(self.actuators):
            _rational_only(actuator, f"actuators[{j}]")

    @functools.cached_property
    def rational_frozen_plant(self):
        """``frozen_plant`` without the actuators' transport delays (``input_delays_s``),
        which :mod:`raclab.mimo.delayed` puts back at the plant input."""
        return self._closed_by_gain(self.measured_plant)

    @functools.cached_property
    def measured_plant(self):
        """From u to the measurements ỹ (x̃ under state feedback), the actuators' delays
        apart: the actuator chains, (A_eff, BΛ, C), the sensor chains."""
        from ..mimo import block_diagonal, series

        plant = series(self.actuator_chains, self._nominal_measured)
        if self.has_sensor_dynamics:
            plant = series(plant, block_diagonal([_chain_state_space(s)
                                                  for s in self.sensors]))
        return plant

    @functools.cached_property
    def observer_system(self):
        """The observer from ỹ to x̂ without the commands: (A_m − LC, L, I, 0)."""
        from ..mimo import StateSpace

        n, gain = self.plant.order, self.observer.gain
        return StateSpace(self.reference_model.A - gain @ self.plant.output_matrix, gain,
                          np.eye(n), np.zeros((n, self.outputs)))

    def _closed_by_gain(self, plant):
        """``plant`` (to ỹ) followed by the observer, when there is one: to what K̄ multiplies."""
        from ..mimo import series

        return series(plant, self.observer_system) if self.has_observer else plant

    @functools.cached_property
    def actuator_chains(self):
        """diag(G_a,j(s)): the rational part of each input channel's actuator (m × m)."""
        from ..mimo import block_diagonal

        return block_diagonal([_chain_state_space(a) for a in self.actuators])

    @property
    def input_delays_s(self) -> tuple:
        """Each input channel's transport delay τ_j in seconds."""
        return tuple(actuator.delay_s for actuator in self.actuators)

    @property
    def has_input_delays(self) -> bool:
        return any(tau > 0 for tau in self.input_delays_s)

    @property
    def has_actuator_dynamics(self) -> bool:
        """Some input channel has rational actuator dynamics (G_a,j ≠ 1, delays aside)."""
        return not all(actuator.is_rational_unity for actuator in self.actuators)

    @property
    def has_sensor_dynamics(self) -> bool:
        """Some measurement has sensor dynamics (x̃ ≠ x, ỹ ≠ y)."""
        return not all(sensor.is_rational_unity for sensor in self.sensors)

    @functools.cached_property
    def nominal_plant(self):
        """``frozen_plant`` of the plant the law was designed for, without actuators or
        sensors: (A_eff, BΛ, C, 0), then the observer when there is one."""
        return self._closed_by_gain(self._nominal_measured)

    @functools.cached_property
    def _nominal_measured(self):
        from ..mimo import StateSpace

        return StateSpace(self.plant.effective_A, self.plant.B * self.plant.input_effectiveness,
                          self.plant.output_matrix, np.zeros((self.outputs, self.inputs)))

    @functools.cached_property
    def multiplicative_weight(self):
        """W = diag(G_a,j(s) − 1): the actuators as multiplicative uncertainty at the plant
        input, P = P0(I + W) (0 on a channel without dynamics), for the small-gain index."""
        return _error_weight(self.actuators, "actuators")

    @functools.cached_property
    def output_multiplicative_weight(self):
        """W_o = diag(G_s,i − 1): the sensors as multiplicative uncertainty at the plant
        output, ỹ = (I + W_o)y (0 on a measurement without dynamics)."""
        return _error_weight(self.sensors, "sensors")

    def frozen_pair(self, theta, *, true: bool = True):
        """(P, K) of the frozen loop at θ̄ for :mod:`raclab.mimo`: u = −K ỹ.

        Parameters
        ----------
        theta : array_like
            θ̄, n_θ values (column by column).
        true : bool, optional
            P with the actuators and sensors (the true loop), or the nominal plant.

        Returns
        -------
        tuple of StateSpace
            P (u to the measurements ỹ, or x̃) and the controller: the static gain K̄
            under state feedback, K(s) = K̄(sI − A_m + LC)⁻¹L with an observer. A
            transport delay is refused (``frozen_plant``).
        """
        from ..mimo import StateSpace

        gain = self.frozen_gain(theta)
        plant = self._nominal_measured
        if true:
            self._refuse_delays()
            plant = self.measured_plant
        if self.has_observer:
            observer = self.observer_system
            return plant, StateSpace.derived(observer.a, observer.b, gain,
                                             np.zeros((self.inputs, self.outputs)))
        return plant, StateSpace.derived(
            np.zeros((0, 0)), np.zeros((0, gain.shape[1])), np.zeros((gain.shape[0], 0)), gain)


def _error_weight(chains, name: str):
    """diag(G_j − 1) of the chains: their multiplicative errors, block diagonal."""
    from ..mimo import StateSpace, block_diagonal

    errors = []
    for j, chain in enumerate(chains):
        part = _chain_state_space(_rational_only(chain, f"{name}[{j}]"))
        errors.append(StateSpace(part.a, part.b, part.c, part.d - 1.0))
    return block_diagonal(errors)


def _rational_only(chain, name: str):
    """``chain``, if it has no transport delay: what a state-space analysis can take."""
    if chain.delay_s > 0:
        raise invalid_value(name, "no transport delay in a rational (state-space) analysis "
                            "(the frozen MIMO figures take delays through raclab.mimo.delayed; "
                            "the certificates do not)", f"a delay of {chain.delay_s:g} s")
    return chain


def _chain_state_space(chain):
    """One channel's rational dynamics in series (its delays apart), 1×1 state space (1
    when there are none), realized element by element: the realization of
    ``chain.rational()``'s product polynomial (``mimo.as_state_space``) would mix time
    constants many decades apart in one set of coefficients."""
    from ..mimo import StateSpace, series

    system = StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)))
    for element in chain.dynamics:
        if isinstance(element, TransportDelay):
            continue
        if isinstance(element, FirstOrderLag):
            part = StateSpace([[-1.0 / element.tau]], [[1.0 / element.tau]], [[1.0]], [[0.0]])
        elif isinstance(element, SecondOrderMode):
            w2 = element.wn * element.wn
            part = StateSpace([[0.0, 1.0], [-w2, -2.0 * element.zeta * element.wn]],
                              [[0.0], [w2]], [[1.0, 0.0]], [[0.0]])
        else:
            part = StateSpace(element.A, element.B, element.C, [[element.D]])
        system = series(system, part)
    return system

