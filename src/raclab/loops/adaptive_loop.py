"""The adaptive loop (everything simulate and the frozen analysis need) and its frozen loops
L(s; θ̄), one or many loops in one batch."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .._validate import real_number
from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ..laws import GradientLaw
from ..lti import TransferFunction, polymul_stack, right_aligned, stack
from ..signals import Constant, Signal, as_signal
from ._checks import lyapunov_p, warn_redundant
from .controllers import OutputFeedback, StateFeedback
from .plant import Plant, ReferenceModel
from .unmodeled import Actuator, Sensor, element_modes


# -- the loop ------------------------------------------------------------------------------
_NO_ACTUATOR, _NO_SENSOR = Actuator(), Sensor()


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
    # one shared default part each (parts are immutable): the loops of a batch then share
    # them, which the simulation's memos recognise by identity
    actuator: Actuator = _NO_ACTUATOR
    sensor: Sensor = _NO_SENSOR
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
                signal = getattr(self, name)
                if not (isinstance(signal, Constant) and signal.value == 0.0):
                    raise invalid_value(name, "none with state feedback (the controller reads the "
                                        "state directly; use output feedback for a measured y)",
                                        getattr(self, name))
            if self.sensor.dynamics:
                raise invalid_value("sensor", "no sensor dynamics with state feedback (the state "
                                    "is measured directly)", self.sensor.dynamics)
            warn_redundant(self.controller.regressor)
        if self.law.error == "output" and self.plant.input_effectiveness < 0:
            raise invalid_value("plant.input_effectiveness", "> 0 with the output-error law "
                                "(ε = e adapts for a positive effectiveness; the Lyapunov form "
                                "ε = eᵀPB·sgn(Λ) takes its sign)", self.plant.input_effectiveness)
        q = self.controller.parameter_count(n)
        theta0 = np.zeros(q) if self.theta0 is None else np.atleast_1d(np.asarray(self.theta0, dtype=float))
        if theta0.shape != (q,) or not np.isfinite(theta0).all():
            raise invalid_value("theta0", f"{q} finite values ({', '.join(self.controller.parameter_names(n))})",
                                self.theta0)
        object.__setattr__(self, "theta0", tuple(theta0.tolist()))
        x0 = np.zeros(n) if self.x0 is None else np.atleast_1d(np.asarray(self.x0, dtype=float))
        if x0.shape != (n,) or not np.isfinite(x0).all():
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

    # what a multi-input loop has per input or command: one of each here
    @property
    def actuators(self) -> tuple:
        """The actuator of each input: this loop's one."""
        return (self.actuator,)

    @property
    def commands(self) -> int:
        """The entries of r: one."""
        return 1

    @property
    def regressor_size(self) -> int:
        """The entries of ω: Γ's size (every parameter of the single input)."""
        return self.parameter_count

    @property
    def control_regressor(self):
        """The φ(x) the controller cancels (None for output feedback)."""
        return getattr(self.controller, "regressor", None)

    @property
    def signal_set(self) -> tuple:
        """The signals the kernel reads: r, d_in, d_out, noise."""
        return self.reference, self.input_disturbance, self.output_disturbance, self.noise

    def lyapunov_pb(self) -> np.ndarray:
        """PB·sgn(Λ) with A_mᵀP + PA_m = −Q (the law's Q): the weighting of e in
        ε = eᵀPB·sgn(Λ) (the sign of the effectiveness, which the law must know)."""
        P = lyapunov_p(self.reference_model.A, self.law.Q)
        return (P @ self.plant.B).ravel() * np.sign(self.plant.input_effectiveness)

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
        return np.concatenate([self.plant.eigenvalues, self.reference_model.eigenvalues,
                               *element_modes(self.actuator.dynamics + self.sensor.dynamics)])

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
        from ..lti import complementary_sensitivity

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
