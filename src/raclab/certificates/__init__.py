"""Certificates beyond frozen margins: statements about x' = A(θ̂(t))x (spec 5, 8, Problem 2).

Every frozen loop of an adaptive controller can be stable while the time-varying loop is not
(spec section 5). This package owns the checks that speak about the *time-varying* closed
loop rather than about one frozen member, one module a concept:

* :mod:`.realization` — the frozen closed-loop state matrices of a loop
  (``closed_loop_matrices``) and the affine parameter family A(θ) = A0 + Σθ_i A_i
  (:class:`AffineFamily`) in coordinates that do not depend on θ;
* :mod:`.cqlf` — **a common quadratic Lyapunov function** over the vertices of the
  admissible set (spec Problem 2): ``common_lyapunov`` → :class:`CQLFResult`;
* :mod:`.slow_variation` — the frozen Lyapunov function xᵀP(θ)x with
  A(θ)ᵀP + PA(θ) = −Q and its exact parameter derivative (``frozen_lyapunov`` →
  :class:`FrozenLyapunov`) give a parameter rate below which x' = A(θ(t))x is exponentially
  stable (``slow_variation_bound`` → :class:`SlowVariationCheck`), compared with a
  simulated ‖θ̂'‖;
* :mod:`.rate_bound` — the parameter-rate bound ‖θ̂'‖ <= ‖Γ‖‖ω‖|ε| evaluated along a
  simulation (``parameter_rate_bound`` → :class:`ParameterRateBound`);
* :mod:`.bandwidth` — **bandwidth separation** ω_cmd ≪ ω_cl ≪ ω_unmodeled of spec section 8
  (``bandwidth_separation`` → :class:`BandwidthSeparation`, ``closed_loop_bandwidth``).

The CQLF and slow-variation checks are sufficient conditions: a failed check is no proof of
instability. Bandwidth separation is the spec's design discipline, not a theorem; its
figures are reported, and a verdict only when the caller states the ratio that "≪" should
mean.

Every public name is importable from ``raclab.certificates`` itself.
"""

from .bandwidth import BandwidthSeparation, bandwidth_separation, closed_loop_bandwidth
from .cqlf import CQLFResult, common_lyapunov
from .rate_bound import ParameterRateBound, parameter_rate_bound
from .realization import AffineFamily, closed_loop_matrices
from .slow_variation import (FrozenLyapunov, SlowVariationCheck, frozen_lyapunov,
                             slow_variation_bound)

__all__ = [
    "CQLFResult", "common_lyapunov", "closed_loop_matrices", "AffineFamily",
    "FrozenLyapunov", "frozen_lyapunov", "SlowVariationCheck", "slow_variation_bound",
    "ParameterRateBound", "parameter_rate_bound", "BandwidthSeparation",
    "bandwidth_separation", "closed_loop_bandwidth",
]
