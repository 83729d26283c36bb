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

The package: ``plant`` (the plant, its regressors, the reference model), ``unmodeled``
(the actuator's and sensor's dynamics), ``controllers`` (the structures), ``adaptive_loop``
(the loop and its frozen loops), ``multi_input`` (MRAC of a plant with m inputs, on its state
or on an observer of its p outputs, and its frozen MIMO loop).
"""

from .adaptive_loop import AdaptiveLoop, frozen_loops
from .controllers import OutputFeedback, StateFeedback
from .multi_input import (MultiInputLoop, MultiInputPlant, MultiInputReferenceModel, OutputObserver,
                          lavretsky_wise_observer)
from .plant import REGRESSOR_TERMS, Plant, ReferenceModel, Regressor
from .unmodeled import (Actuator, FirstOrderLag, SecondOrderMode, Sensor, StateSpaceDynamics,
                        TransportDelay)

__all__ = ["Plant", "Regressor", "FirstOrderLag", "SecondOrderMode", "StateSpaceDynamics",
           "TransportDelay", "Actuator", "Sensor", "ReferenceModel", "StateFeedback",
           "OutputFeedback", "AdaptiveLoop", "frozen_loops", "REGRESSOR_TERMS",
           "MultiInputPlant", "MultiInputReferenceModel", "MultiInputLoop",
           "OutputObserver", "lavretsky_wise_observer"]
