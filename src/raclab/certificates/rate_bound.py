"""The spec's parameter-rate bound ‖θ̂'‖ <= ‖Γ‖‖ω‖|ε| along a simulation (spec section 8).

``parameter_rate_bound`` → :class:`ParameterRateBound`: the bound rebuilt from the recorded
trace, with the terms the law's modifications add, against the simulated rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._values import ValueEquality
from ..errors import invalid_value
from ..laws import LAW_FIELDS
from ..loops import AdaptiveLoop
from ..simulate import SimResult
from ._checks import require_loop, require_result

__all__ = ["ParameterRateBound", "parameter_rate_bound"]


@dataclass(frozen=True, eq=False)
class ParameterRateBound(ValueEquality):
    r"""The spec's rate bound ‖θ̂'‖ <= ‖Γ‖‖ω‖|ε| along a run, against the simulated rate.

    Attributes
    ----------
    gamma_norm : float
        ‖Γ‖₂, the spectral norm of the adaptation gain.
    gradient_bound_max : float
        max_t ‖Γ‖‖ω(t)‖|ε(t)| (spec section 8, the plain gradient law), in θ̂ units per
        second like every rate here.
    rate_bound_max : float
        max_t of the same plus the modification terms the law adds: σ‖θ̂‖ (leakage), and
        (σ_Γ + σ_s(‖θ̂‖) + ν|ε|)‖Γ‖‖θ̂‖ (Γ-scaled σ, switching σ, e-modification). Dead zone,
        normalization, smooth projection and rate limit only shrink θ̂'.
    simulated_max_rate : float
        ``metrics["parameter_rate_max"]``: max over every step of ‖θ̂'‖₂.
    bound_holds : bool
        rate_bound_max >= simulated_max_rate (to rounding, relative 1e-9).
    every_step : bool
        The trace holds every step; if not, the bound is evaluated at the recorded instants
        only and can fall short of the max over all steps without contradiction.
    regressor_norm_max, error_max : float
        max_t ‖ω(t)‖ and max_t |ε(t)| used.
    regressor_exact : bool
        False for output feedback: the trace keeps |ε| but not the measured y, so
        |y_meas| = |y_m ± |ε|| is bounded by |y_m| + |ε| (exact up to the sign of ε).
    """

    gamma_norm: float
    gradient_bound_max: float
    rate_bound_max: float
    simulated_max_rate: float
    bound_holds: bool
    every_step: bool
    regressor_norm_max: float
    error_max: float
    regressor_exact: bool

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def parameter_rate_bound(loop: AdaptiveLoop, result: SimResult, *, index: int = 0) -> ParameterRateBound:
    r"""Evaluate ‖θ̂'‖ <= ‖Γ‖‖ω‖|ε| (spec section 8) along scenario ``index`` of a run.

    The regressor ω and the error ε are rebuilt from the recorded trace:

    * state feedback: ω = [−x, r, −φ(x)] (exact; φ the controller's regressor), and
      ε = x₁ − x_{m,1} (``error="output"``) or ε = (x − x_m)ᵀPB (``"lyapunov"``);
    * output feedback: ω = [r, y_meas] with |ε| from the trace and
      |y_meas| <= |y_m| + |ε| (y_m = C_m x_m), since the trace does not keep y_meas.

    For the plain gradient law with a scalar Γ = γI the bound is attained at every step
    (θ̂' = −γωε); modifications are added as described in :class:`ParameterRateBound`.
    Simulate with ``record_points`` at least the number of steps for a trace of every step.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop that was simulated: its law (Γ, σ and the modifications), controller
        (regressor, error signal) and reference rebuild the bound.
    result : SimResult
        A simulation of ``loop``; recorded instants that are not finite (after a
        divergence) are left out.
    index : int, optional
        The scenario of ``result`` (default 0).

    Returns
    -------
    ParameterRateBound
        The maxima over the run of the gradient bound and of the bound with the law's
        modification terms, against the simulated max ‖θ̂'‖₂.

    Raises
    ------
    InvalidTypeError
        ``loop`` is not an AdaptiveLoop, ``result`` not a SimResult or ``index`` not an
        integer.
    InvalidValueError
        ``index`` is not a scenario of ``result``, or ``result`` has another number of
        parameters than ``loop``.
    """
    require_loop(loop)
    require_result(result, index)
    q = loop.parameter_count
    if result.theta_hat.shape[2] != q:
        raise invalid_value("result", f"a simulation of this loop ({q} parameters)",
                            f"{result.theta_hat.shape[2]} parameters")
    theta = result.theta_hat[index]
    x, x_m, error_norm = result.x[index], result.x_m[index], result.error_norm[index]
    finite = (np.all(np.isfinite(theta), axis=1) & np.all(np.isfinite(x), axis=1)
              & np.all(np.isfinite(x_m), axis=1) & np.isfinite(error_norm))
    t, theta, x, x_m, error_norm = (result.t[finite], theta[finite], x[finite], x_m[finite],
                                    error_norm[finite])
    r = loop.reference.sample(t)
    if loop.controller.kind == "state":
        regressor = loop.controller.regressor
        phi_sq = (np.array([np.sum(regressor(row) ** 2) for row in x]) if regressor.terms
                  else np.zeros(t.size))
        omega_norm = np.sqrt(np.sum(x ** 2, axis=1) + r ** 2 + phi_sq)
        if loop.law.error == "lyapunov":
            eps = np.abs((x - x_m) @ loop.lyapunov_pb())
        else:
            eps = np.abs(x[:, 0] - x_m[:, 0])
        exact = True
    else:
        y_m = x_m @ np.asarray(loop.reference_model.C).ravel()
        eps = np.abs(error_norm)
        omega_norm = np.sqrt(r ** 2 + (np.abs(y_m) + eps) ** 2)
        exact = False
    gamma_norm = float(np.linalg.norm(loop.law.gamma_matrix(q), 2))
    gradient = gamma_norm * omega_norm * eps
    values = dict(zip(LAW_FIELDS, loop.law.compiled(q)[0]))
    theta_norm = np.linalg.norm(theta, axis=1)
    sigma = values["sigma"]
    leakage = 0.0 if values["sigma_gamma_scaled"] else sigma
    switching = np.zeros_like(theta_norm)
    if values["switching_sigma0"] > 0:
        M0, s0 = values["switching_M0"], values["switching_sigma0"]
        switching = np.where(theta_norm > 2 * M0, s0,
                             np.where(theta_norm > M0, s0 * (theta_norm / M0 - 1.0), 0.0))
    scaled = sigma * values["sigma_gamma_scaled"] + switching + values["e_mod_nu"] * eps
    bound = gradient + leakage * theta_norm + scaled * gamma_norm * theta_norm
    simulated = float(result.metrics["parameter_rate_max"][index])
    rate_bound_max = float(np.max(bound)) if bound.size else 0.0
    every_step = t.size < 2 or abs(float(result.t[1] - result.t[0]) - result.dt) <= 1e-9 * result.dt
    return ParameterRateBound(
        gamma_norm=gamma_norm,
        gradient_bound_max=float(np.max(gradient)) if gradient.size else 0.0,
        rate_bound_max=rate_bound_max, simulated_max_rate=simulated,
        # rounding: the bound and the kernel's rate are sums of the same terms in another order
        bound_holds=bool(rate_bound_max >= simulated * (1.0 - 1e-9)),
        every_step=bool(every_step),
        regressor_norm_max=float(np.max(omega_norm)) if omega_norm.size else 0.0,
        error_max=float(np.max(eps)) if eps.size else 0.0, regressor_exact=exact)
