"""Bandwidth separation ω_cmd ≪ ω_cl ≪ ω_unmodeled (spec section 8).

``bandwidth_separation`` → :class:`BandwidthSeparation` at one frozen θ̄, with
``closed_loop_bandwidth`` for ω_cl. The spec's design discipline, not a theorem: the ratios
are reported, and a verdict only when the caller states the ratio that "≪" should mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from .. import _poly
from .._validate import numeric_array
from .._values import ValueEquality
from ..errors import invalid_value
from ..lti import TransferFunction, as_transfer_function
from ..loops import AdaptiveLoop, MultiInputLoop
from ..loops.unmodeled import element_modes
from ..margins import loop_margins
from ..signals import Constant, Signal, Sinusoids, Step, Sum
from ..simulate import SimResult
from ._checks import nonnegative_number, positive_number, require_loop
from .rate_bound import ParameterRateBound, parameter_rate_bound

__all__ = ["BandwidthSeparation", "bandwidth_separation", "closed_loop_bandwidth"]

_EPS = np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class BandwidthSeparation(ValueEquality):
    r"""ω_cmd ≪ ω_cl ≪ ω_unmodeled at one frozen θ̄ (spec section 8).

    Attributes
    ----------
    theta : tuple of float
        The frozen θ̄, in ``loop.parameter_names`` order.
    command_bandwidth_rad_s : float
        ω_cmd in rad/s, >= 0: the reference's highest frequency (0 for a constant command),
        or the ``reference_bandwidth_rad_s`` the caller gave.
    closed_loop_bandwidth_rad_s : float
        ω_cl in rad/s, where |T(jω)| first falls below |T(0)|/√2 (T = L/(1+L) of the true
        frozen loop, unmodeled dynamics included); inf when it never does.
    unmodeled_bandwidth_rad_s : float
        ω_unmodeled in rad/s: the smallest |pole| of the unmodeled dynamics, or 1/τ for
        their total delay τ if smaller (inf when there are none).
    unmodeled_source : str
        What sets ω_unmodeled: ``"pole"``, ``"delay"`` or ``"none"``.
    command_ratio : float
        ω_cl/ω_cmd, a separation factor >= 0 (larger: better separated; inf for a
        constant command).
    unmodeled_ratio : float
        ω_unmodeled/ω_cl, a separation factor >= 0 (larger: better separated; inf
        without unmodeled dynamics, NaN when ω_cl is inf as well).
    dc_gain : float
        |T(0)|, the level ω_cl is measured from.
    closed_loop_stable : bool
        The frozen loop at θ̄ is stable (a bandwidth of an unstable loop means little).
    required_ratio : float
        The factor the caller lets "≪" mean (> 0); NaN when none was given.
    separated : bool
        Both ratios >= ``required_ratio`` and the frozen loop stable; decided only when a
        ``required_ratio`` was given.
    rate_bound : ParameterRateBound
        The spec's parameter-rate bound along a run; only when a ``result`` was given.
    """

    theta: tuple
    command_bandwidth_rad_s: float
    closed_loop_bandwidth_rad_s: float
    unmodeled_bandwidth_rad_s: float
    unmodeled_source: str
    command_ratio: float
    unmodeled_ratio: float
    dc_gain: float
    closed_loop_stable: bool
    required_ratio: float
    separated: bool | None
    rate_bound: ParameterRateBound | None = field(default=None)

    def to_dict(self) -> dict:
        out = dict(self.__dict__)
        out["rate_bound"] = None if self.rate_bound is None else self.rate_bound.to_dict()
        return out


def bandwidth_separation(loop: AdaptiveLoop | MultiInputLoop, theta, *, reference_bandwidth_rad_s: float | None = None,
                         required_ratio: float | None = None, result: SimResult | None = None,
                         index: int = 0) -> BandwidthSeparation:
    r"""The three bandwidths of spec section 8 at the frozen θ̄, and their ratios.

    .. math::

        \omega_{\mathrm{cmd}} \ll \omega_{\mathrm{cl}} \ll \omega_{\mathrm{unmodeled}}

    * ω_cmd: for ``Sinusoids`` the largest frequency with a non-zero amplitude; 0 for a
      ``Constant`` or ``Step`` (constant after its switching instant); the largest over the
      terms of a ``Sum`` of those. Any other reference needs ``reference_bandwidth_rad_s``,
      which, when given, is used in every case.
    * ω_cl: ``closed_loop_bandwidth(loop.frozen_loop(θ̄))``.
    * ω_unmodeled: min |p| over the poles p of ``loop.unmodeled()``, and 1/τ for a total
      delay τ (the frequency where its phase lag reaches one radian), whichever is smaller.

    For a multi-input loop: ω_cmd over its commands, ω_cl where σ_max(T(jω)) of the frozen
    loop at the plant input first falls below σ_max(T(0))/√2 (bracketed on a grid, as for
    a delay), ω_unmodeled over every input channel's dynamics and delay, and the MIMO
    closed-loop stability.

    The spec calls the separation a design discipline, not a theorem: the ratios are
    reported, and a verdict (``separated``) only for a ``required_ratio`` the caller
    chooses. With ``result`` the spec's rate bound ‖θ̂'‖ <= ‖Γ‖‖ω‖|ε| is evaluated along
    that run (``parameter_rate_bound``).

    Parameters
    ----------
    loop : AdaptiveLoop or MultiInputLoop
        The loop: its frozen loop at θ̄ gives ω_cl, its reference ω_cmd and its unmodeled
        dynamics (``loop.unmodeled()``, ``loop.unmodeled_delay_s``) ω_unmodeled.
    theta : array_like, shape (q,)
        The frozen θ̄, q = ``loop.parameter_count``, in ``loop.parameter_names`` order.
    reference_bandwidth_rad_s : float, optional
        ω_cmd in rad/s (>= 0), used instead of the one read from ``loop.reference``;
        required for a reference raclab cannot read one from.
    required_ratio : float, optional
        The factor (> 0) both ratios must reach for "≪"; without it ``separated`` is not
        decided.
    result : SimResult, optional
        A simulation of ``loop``; with it ``rate_bound`` is evaluated along scenario
        ``index``.
    index : int, optional
        The scenario of ``result`` (default 0).

    Returns
    -------
    BandwidthSeparation
        The three bandwidths in rad/s, their ratios, |T(0)| and the frozen loop's
        stability; the verdict with a ``required_ratio``, the rate bound with a ``result``.

    Raises
    ------
    InvalidTypeError
        ``loop`` is not an AdaptiveLoop, ``result`` not a SimResult, ``index`` not an
        integer, or ``theta``, ``reference_bandwidth_rad_s`` or ``required_ratio`` not
        numbers.
    InvalidValueError
        ``theta`` is not q finite numbers; ``reference_bandwidth_rad_s`` < 0 or
        ``required_ratio`` <= 0; the reference is not a ``Constant``, ``Step``,
        ``Sinusoids`` or a ``Sum`` of them and no ``reference_bandwidth_rad_s`` is given;
        the frozen loop has no ω_cl (see :func:`closed_loop_bandwidth`); ``index`` is not a
        scenario of ``result`` or ``result`` has another number of parameters.
    """
    require_loop(loop, multi_input=True)
    theta = numeric_array("theta", theta)
    q = loop.parameter_count
    if theta.shape != (q,):
        raise invalid_value("theta", f"{q} parameters ({', '.join(loop.parameter_names)})",
                            f"shape {theta.shape}")
    multi_input = isinstance(loop, MultiInputLoop)
    if reference_bandwidth_rad_s is not None:
        omega_cmd = nonnegative_number("reference_bandwidth_rad_s", reference_bandwidth_rad_s)
    else:
        references = loop.references if multi_input else (loop.reference,)
        omega_cmd = max(_command_bandwidth(r) for r in references)
    if required_ratio is not None:
        required_ratio = positive_number("required_ratio", required_ratio)
    if multi_input:
        omega_cl, dc_gain, stable = _multi_input_closed_loop(loop, theta)
        poles = np.concatenate([np.zeros(0), *element_modes(
            e for chain in loop.actuators + loop.sensors for e in chain.dynamics)])
        delay = max(a.delay_s for a in loop.actuators)
    else:
        L = loop.frozen_loop(theta, true=True)
        omega_cl = closed_loop_bandwidth(L)
        num, den = L.stacked()
        dc_gain = abs(float(num[0, -1] / (den[0, -1] + num[0, -1])))
        stable = _frozen_stable(L)
        poles = loop.unmodeled().poles()
        delay = loop.unmodeled_delay_s
    omega_pole = float(np.min(np.abs(poles))) if poles.size else math.inf
    omega_delay = 1.0 / delay if delay > 0 else math.inf
    omega_unmodeled = min(omega_pole, omega_delay)
    source = "none" if not math.isfinite(omega_unmodeled) else (
        "delay" if omega_delay < omega_pole else "pole")
    command_ratio = omega_cl / omega_cmd if omega_cmd > 0 else math.inf
    unmodeled_ratio = omega_unmodeled / omega_cl if omega_cl > 0 else math.inf
    separated = None
    if required_ratio is not None:
        separated = bool(stable and command_ratio >= required_ratio
                         and unmodeled_ratio >= required_ratio)
    rate = parameter_rate_bound(loop, result, index=index) if result is not None else None
    return BandwidthSeparation(
        tuple(theta.tolist()), omega_cmd, omega_cl, omega_unmodeled, source, command_ratio,
        unmodeled_ratio, dc_gain, stable, math.nan if required_ratio is None else required_ratio,
        separated, rate)


def closed_loop_bandwidth(loop: TransferFunction) -> float:
    r"""ω_cl: the lowest frequency at which |T(jω)| falls below |T(0)|/√2, T = L/(1+L).

    For a rational L = N/D the crossing is exact: with D_cl = D + N and x = ω²,

    .. math::

        f(x) = |N(j\omega)|^2 - \tfrac12 |T(0)|^2 |D_{\mathrm{cl}}(j\omega)|^2

    is a real polynomial in x with f(0) > 0, and ω_cl = √x at its first positive root where
    f changes sign (raclab's compiled all-real-roots search; a touching root is skipped).
    With a delay |T| is not rational: the first sign change of |T(jω)|² − |T(0)|²/2 is
    bracketed on a grid of 200 points per decade from 10⁻⁶ to 10⁶ rad/s and refined by
    Brent's method (a dip below −3 dB narrower than one grid step would be missed).
    ``inf`` when |T| never falls below the level.

    Parameters
    ----------
    loop : TransferFunction
        One open loop L(s), not a batch; a python-control or ``scipy.signal`` LTI system
        is converted (:func:`raclab.lti.as_transfer_function`).

    Returns
    -------
    float
        ω_cl in rad/s, > 0, or inf.

    Raises
    ------
    InvalidTypeError
        ``loop`` is not a system raclab can convert.
    InvalidValueError
        For a batch, for T(0) = 0 (no reference level) or a closed-loop pole at s = 0.
    """
    loop = as_transfer_function(loop)
    if loop.is_batched:
        raise invalid_value("loop", "a single loop (index the batch)", f"a batch of {loop.batch_size}")
    num, den = loop.stacked()
    N, D_cl = num[0], den[0] + num[0]
    if D_cl[-1] == 0:
        raise invalid_value("loop", "a closed loop without a pole at s = 0 (finite |T(0)|)",
                            "1 + L(0) = 0")
    t0 = abs(N[-1] / D_cl[-1])
    if t0 == 0:
        raise invalid_value("loop", "|T(0)| > 0 (the bandwidth is measured from the DC gain)",
                            "T(0) = 0")
    if not loop.has_delay:
        # on the frequency-balanced polynomials (exact, see _poly.balance): T(0) is kept
        n_hat, d_hat, exponent = _poly.balance(N[None, :], D_cl[None, :])
        nr, ni = _poly.split_on_imaginary_axis(n_hat[0])
        dr, di = _poly.split_on_imaginary_axis(d_hat[0])
        n_sq = _poly.squared_magnitude(nr, ni)
        d_sq = _poly.squared_magnitude(dr, di)
        f = _poly.poly_combine(n_sq, 1.0, d_sq, -0.5 * t0 * t0)
        degree = _poly.trimmed_degree(f)
        roots = _poly.positive_roots(f)
        for k, root in enumerate(roots):
            beyond = 0.5 * (root + roots[k + 1]) if k + 1 < roots.size else 2.0 * root
            if _poly.poly_eval(f, degree, beyond) < 0:
                return math.ldexp(math.sqrt(root), int(exponent[0]))
        return math.inf
    level = 0.5 * t0 * t0

    def excess(w):
        value = loop.frequency_response(np.atleast_1d(w))
        return np.abs(value / (1.0 + value)) ** 2 - level

    return _first_fall(excess)


def _first_fall(excess) -> float:
    """The first ω where ``excess`` (> 0 at low frequency) turns negative: bracketed on a grid
    of 200 points per decade from 10⁻⁶ to 10⁶ rad/s and refined by Brent's method; inf
    when it never does."""
    omega = np.logspace(-6, 6, 12 * 200 + 1)
    values = excess(omega)
    below = np.flatnonzero(values < 0)
    if below.size == 0:
        return math.inf
    k = int(below[0])
    if k == 0:  # pragma: no cover - |T| ~ |T(0)| at 1e-6 rad/s for any practical loop
        return float(omega[0])
    return float(optimize.brentq(lambda w: float(excess(w)[0]), omega[k - 1], omega[k],
                                 xtol=1e-14, rtol=4 * _EPS))


def _multi_input_closed_loop(loop: MultiInputLoop, theta) -> tuple[float, float, bool]:
    """(ω_cl, σ_max(T(0)), stable) of a multi-input loop's frozen loop at the plant input.

    ω_cl is where σ_max(T(jω)), T = I − S the complementary sensitivity at the input, first
    falls below σ_max(T(0))/√2: the single-input definition with the largest gain over the
    input directions. σ_max is not rational, so the crossing is found as for a delay. With
    actuator delays, T and the stability are the delayed loop's (:mod:`raclab.mimo.delayed`)."""
    from ..mimo import (closed_loop_stable, delayed_mimo_margins_of, delayed_sensitivity_response,
                        sensitivity_response)

    identity = np.eye(loop.inputs)
    if loop.has_input_delays:
        P, K, delays = loop.rational_frozen_plant, loop.frozen_gain(theta), loop.input_delays_s

        def response(w):
            return delayed_sensitivity_response(P, K, delays, w)

        def stable():
            return delayed_mimo_margins_of([(P, K)], [delays], figures=())[0].closed_loop_stable
    else:
        P, K = loop.frozen_pair(theta)

        def response(w):
            return sensitivity_response(P, K, w)

        def stable():
            return closed_loop_stable(P, K).stable

    def sigma_max(w):
        return np.linalg.svd(identity - response(np.atleast_1d(w)), compute_uv=False)[..., 0]

    t0 = float(sigma_max(0.0)[0])
    if not (math.isfinite(t0) and t0 > 0):
        raise invalid_value("loop", "a frozen loop with 0 < σ_max(T(0)) < inf (the bandwidth "
                            "is measured from the DC gain)", f"σ_max(T(0)) = {t0:g}")
    level = 0.5 * t0 * t0
    omega_cl = _first_fall(lambda w: sigma_max(w) ** 2 - level)
    return omega_cl, t0, bool(stable())


def _command_bandwidth(reference: Signal) -> float:
    if isinstance(reference, (Constant, Step)):
        return 0.0
    if isinstance(reference, Sinusoids):
        frequencies = [abs(w) for a, w in zip(reference.amplitudes, reference.frequencies_rad_s) if a != 0]
        return float(max(frequencies)) if frequencies else 0.0
    if isinstance(reference, Sum) and all(isinstance(term, (Constant, Step, Sinusoids, Sum))
                                          for term in reference.terms):
        return max((_command_bandwidth(term) for term in reference.terms), default=0.0)
    raise invalid_value("reference_bandwidth_rad_s", "a command bandwidth in rad/s for a reference "
                        f"of type {type(reference).__name__} (only Constant, Step, Sinusoids and their "
                        "sums have one raclab can read)", None)


def _frozen_stable(loop: TransferFunction) -> bool:
    """Closed-loop stability of the frozen loop (Routh on D + N; Nyquist with a delay)."""
    return bool(loop_margins(loop).closed_loop_stable)
