r"""Parameter drift: a persistent disturbance drives a pure gradient estimate to infinity.

The spec's section 3.4 warns that a persistent disturbance can drive a pure gradient law, and
its section 17 that "persistent disturbances and model mismatch otherwise create parameter
drift" unless leakage or a dead zone is used. This module owns the textbook example of that
mechanism, where the drift has a closed form, and its leakage (sigma-modification) cure.

The example
-----------
A static plant with one unknown gain and an additive disturbance is estimated from its
output error,

.. math::

    y = \theta^* u + d(t), \qquad \varepsilon = y - \hat\theta u, \qquad
    \dot{\hat\theta} = \gamma\,\varepsilon\,u - \sigma\hat\theta ,

(``sigma = 0``: plain gradient; ``sigma > 0``: sigma-modification with the spec's
:math:`-\sigma\hat\theta` convention), driven by a vanishing input and a disturbance that
vanishes more slowly,

.. math::

    u(t) = (1+t)^{-1/2}, \qquad d(t) = \tfrac54 (1+t)^{-1/4}.

The ratio :math:`d/u = \tfrac54(1+t)^{1/4}` grows: relative to the excitation the disturbance
is persistent, and that is what drift needs.

Closed form of the drift (sigma = 0)
------------------------------------
With :math:`\tilde\theta = \hat\theta - \theta^*` the output error is
:math:`\varepsilon = -\tilde\theta u + d`, so the error equation is linear,

.. math::

    \dot{\tilde\theta} = -\gamma u^2\tilde\theta + \gamma u d
                       = -\frac{\gamma}{1+t}\,\tilde\theta + \frac{5\gamma}{4}(1+t)^{-3/4}.

The integrating factor is :math:`(1+t)^\gamma`:
:math:`\tfrac{d}{dt}\big[(1+t)^\gamma\tilde\theta\big] = \tfrac{5\gamma}{4}(1+t)^{\gamma-3/4}`,
and integrating from 0 to t gives the exact solution

.. math::

    \tilde\theta(t) = c\,(1+t)^{1/4} + \big(\tilde\theta(0) - c\big)(1+t)^{-\gamma},
    \qquad c = \frac{5\gamma}{4\gamma + 1},

    \varepsilon(t) = \Big(\tfrac54 - c\Big)(1+t)^{-1/4}
                   - \big(\tilde\theta(0) - c\big)(1+t)^{-\gamma-1/2}.

For :math:`\gamma = 1` and :math:`\tilde\theta(0) = 1` (the defaults: ``theta0 = theta_star +
1``) the transient vanishes, c = 1, and

.. math::

    \hat\theta(t) = \theta^* + (1+t)^{1/4}, \qquad \varepsilon(t) = \tfrac14 (1+t)^{-1/4}.

Check by substitution: :math:`\dot{\tilde\theta} = \tfrac14(1+t)^{-3/4}` and
:math:`-(1+t)^{-1}(1+t)^{1/4} + (1+t)^{-1/2}\cdot\tfrac54(1+t)^{-1/4}
= (-1 + \tfrac54)(1+t)^{-3/4}`. The output error vanishes while the estimate grows without
bound: a small error does not mean a converging parameter. Since c > 0 for every
:math:`\gamma > 0`, no adaptation gain avoids it.

Bound with leakage (sigma > 0)
------------------------------
Write the law as :math:`\dot{\hat\theta} = -a(t)\hat\theta + b(t)` with
:math:`a = \sigma + \gamma u^2 \ge \sigma > 0` and :math:`b = \gamma u(u\theta^* + d)`. For
:math:`V = \hat\theta^2/2`, :math:`\dot V \le -a|\hat\theta|\big(|\hat\theta| - |b|/a\big)`,
so :math:`|\hat\theta|` decreases whenever it exceeds :math:`M = \sup_t |b(t)|/a(t)`, and

.. math::

    |\hat\theta(t)| \le \max\big(|\hat\theta(0)|, M\big) \quad\text{for all } t \ge 0.

With :math:`x = (1+t)^{-1/4} \in (0, 1]`, :math:`|b|/a \le
\gamma(|\theta^*| x^4 + \tfrac54 x^3)/(\sigma + \gamma x^4)`. The first part is at most
:math:`|\theta^*|`; the second peaks over x > 0 at :math:`x^4 = 3\sigma/\gamma`, where it is
:math:`\tfrac{5}{16}\,3^{3/4}(\gamma/\sigma)^{1/4}`. Hence the bound returned by
:func:`leakage_bound`,

.. math::

    |\hat\theta(t)| \le \max\Big(|\hat\theta(0)|,\;
        |\theta^*| + \tfrac{5}{16}\,3^{3/4}\,(\gamma/\sigma)^{1/4}\Big).

Ultimately :math:`b/a \to 0` (the input vanishes), so :math:`\hat\theta \to 0`: leakage stops
the drift but also forgets :math:`\theta^*` once excitation is gone — the bias the spec's
Problem 3 warns about.

The simulation is a compiled, batched kernel (one scenario per row, run in parallel) using
classical RK4 by default — its O(dt^4) global error makes the closed-form comparison tight —
or forward Euler. :class:`DriftResult` holds the recorded trajectories and the figures.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields

import numba
import numpy as np

from .._format import jsonable
from .._validate import broadcast_columns, integer, numeric_array, require
from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ..status import RunStatus

__all__ = [
    "DRIFT_RTOL",
    "DRIFT_WINDOW",
    "METHODS",
    "DriftResult",
    "closed_form",
    "closed_form_epsilon",
    "leakage_bound",
    "run",
]

#: Integration methods accepted by :func:`run`.
METHODS = ("rk4", "euler")

#: ``drifting`` looks at the last ``DRIFT_WINDOW`` fraction of the run.
DRIFT_WINDOW = 0.1

#: A new maximum of |theta_hat| must beat the old one by this relative margin to count, so
#: that rounding on a trajectory that has settled is not read as growth.
DRIFT_RTOL = 1.0e-9

# About this many recorded intervals when record_every is not given.
_DEFAULT_RECORDS = 1000

_INPUTS = ("theta_star", "gamma", "sigma", "theta0")


# -- compiled simulation ----------------------------------------------------------------
@numba.njit(cache=True, fastmath=False)
def _rate(t, theta_hat, theta_star, gamma, sigma):
    """theta_hat' = gamma eps u - sigma theta_hat, with u, d of the example at time t."""
    s = 1.0 + t
    u = 1.0 / math.sqrt(s)
    d = 1.25 / math.sqrt(math.sqrt(s))
    eps = (theta_star - theta_hat) * u + d
    return gamma * eps * u - sigma * theta_hat


@numba.njit(cache=True, fastmath=False)
def _epsilon(t, theta_hat, theta_star):
    s = 1.0 + t
    return (theta_star - theta_hat) / math.sqrt(s) + 1.25 / math.sqrt(math.sqrt(s))


@numba.njit(cache=True, fastmath=False)
def _simulate_one(theta_star, gamma, sigma, theta0, h, steps, rk4, record_steps,
                  window_start, theta_out, eps_out, metrics):
    """Integrate one scenario; fill its recorded row and ``metrics``; return divergence time.

    metrics = (final theta_hat, max |theta_hat|, max |theta_hat| up to window_start,
    final |eps|). After a divergence the remaining records are NaN.
    """
    theta = theta0
    max_abs = abs(theta)
    max_abs_before = max_abs
    theta_out[0] = theta
    eps_out[0] = _epsilon(0.0, theta, theta_star)
    j = 1
    diverged_at = np.nan
    for k in range(steps):
        t = k * h  # not accumulated, so the grid carries no rounding drift
        if rk4:
            k1 = _rate(t, theta, theta_star, gamma, sigma)
            k2 = _rate(t + 0.5 * h, theta + 0.5 * h * k1, theta_star, gamma, sigma)
            k3 = _rate(t + 0.5 * h, theta + 0.5 * h * k2, theta_star, gamma, sigma)
            k4 = _rate(t + h, theta + h * k3, theta_star, gamma, sigma)
            theta = theta + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        else:
            theta = theta + h * _rate(t, theta, theta_star, gamma, sigma)
        if not math.isfinite(theta):
            diverged_at = (k + 1) * h
            break
        magnitude = abs(theta)
        if magnitude > max_abs:
            max_abs = magnitude
        if k + 1 <= window_start:
            max_abs_before = max_abs
        if j < record_steps.size and record_steps[j] == k + 1:
            theta_out[j] = theta
            eps_out[j] = _epsilon((k + 1) * h, theta, theta_star)
            j += 1

    if math.isnan(diverged_at):
        metrics[0] = theta
        metrics[1] = max_abs
        metrics[2] = max_abs_before
        metrics[3] = abs(_epsilon(steps * h, theta, theta_star))
    else:
        metrics[0] = np.nan
        metrics[1] = np.inf
        metrics[2] = max_abs_before
        metrics[3] = np.nan
        for i in range(j, record_steps.size):
            theta_out[i] = np.nan
            eps_out[i] = np.nan
    return diverged_at


@numba.njit(cache=True, parallel=True, fastmath=False)
def _simulate_kernel(theta_star, gamma, sigma, theta0, h, steps, rk4, record_steps,
                     window_start):
    n = theta_star.shape[0]
    m = record_steps.shape[0]
    theta_out = np.empty((n, m))
    eps_out = np.empty((n, m))
    metrics = np.empty((n, 4))
    diverged_at_s = np.empty(n)
    for i in numba.prange(n):
        diverged_at_s[i] = _simulate_one(
            theta_star[i], gamma[i], sigma[i], theta0[i], h, steps, rk4, record_steps,
            window_start, theta_out[i], eps_out[i], metrics[i],
        )
    return theta_out, eps_out, metrics, diverged_at_s


# -- closed forms --------------------------------------------------------------------------
def closed_form(t, *, theta_star=2.0, gamma=1.0, theta0=None) -> np.ndarray:
    r"""Exact :math:`\hat\theta(t)` of the plain gradient law (sigma = 0).

    :math:`\theta^* + c(1+t)^{1/4} + (\hat\theta(0) - \theta^* - c)(1+t)^{-\gamma}` with
    :math:`c = 5\gamma/(4\gamma+1)` (derived in the module docstring); for the defaults
    (gamma = 1, theta0 = theta_star + 1) this is :math:`\theta^* + (1+t)^{1/4}`.
    Arguments broadcast with numpy rules.

    Parameters
    ----------
    t : array_like
        Times in seconds, >= 0.
    theta_star : array_like, optional
        The ideal parameter θ*.
    gamma : array_like, optional
        The adaptation gain γ > 0.
    theta0 : array_like, optional
        The initial estimate θ̂(0) (default: θ* + 1).

    Returns
    -------
    numpy.ndarray
        θ̂(t), broadcast.
    """
    t, theta_star, gamma, theta0 = _closed_form_args(t, theta_star, gamma, theta0)
    c = 5.0 * gamma / (4.0 * gamma + 1.0)
    return theta_star + c * (1.0 + t) ** 0.25 + (theta0 - theta_star - c) * (1.0 + t) ** -gamma


def closed_form_epsilon(t, *, theta_star=2.0, gamma=1.0, theta0=None) -> np.ndarray:
    r"""Exact output error :math:`\varepsilon(t)` of the plain gradient law (sigma = 0).

    :math:`(5/4 - c)(1+t)^{-1/4} - (\hat\theta(0) - \theta^* - c)(1+t)^{-\gamma-1/2}`; for the
    defaults :math:`\tfrac14(1+t)^{-1/4}`. Arguments broadcast with numpy rules.

    Parameters
    ----------
    t, theta_star, gamma, theta0 : array_like
        As for :func:`closed_form` (only ``t`` required).

    Returns
    -------
    numpy.ndarray
        ε(t), broadcast.
    """
    t, theta_star, gamma, theta0 = _closed_form_args(t, theta_star, gamma, theta0)
    c = 5.0 * gamma / (4.0 * gamma + 1.0)
    return ((1.25 - c) * (1.0 + t) ** -0.25
            - (theta0 - theta_star - c) * (1.0 + t) ** (-gamma - 0.5))


def leakage_bound(*, theta_star=2.0, gamma=1.0, sigma, theta0=None) -> np.ndarray:
    r"""Bound on :math:`|\hat\theta(t)|` for all t under leakage (derived in the module docstring).

    :math:`\max\big(|\hat\theta(0)|,\ |\theta^*| + \tfrac{5}{16}3^{3/4}(\gamma/\sigma)^{1/4}\big)`,
    +inf where sigma = 0 (the plain law drifts: no finite bound exists). Arguments broadcast.

    Parameters
    ----------
    theta_star, gamma : array_like, optional
        θ* and γ, as for :func:`closed_form`.
    sigma : array_like
        The leakage rate σ >= 0.
    theta0 : array_like, optional
        θ̂(0) (default: θ* + 1).

    Returns
    -------
    numpy.ndarray
        The bound on |θ̂(t)|, broadcast.
    """
    theta_star, gamma, sigma = (np.asarray(v, dtype=float) for v in (theta_star, gamma, sigma))
    theta0 = theta_star + 1.0 if theta0 is None else np.asarray(theta0, dtype=float)
    with np.errstate(divide="ignore"):
        peak = np.abs(theta_star) + (5.0 / 16.0) * 3.0 ** 0.75 * (gamma / sigma) ** 0.25
    return np.maximum(np.abs(theta0), peak)


def _closed_form_args(t, theta_star, gamma, theta0):
    t = np.asarray(t, dtype=float)
    theta_star = np.asarray(theta_star, dtype=float)
    gamma = np.asarray(gamma, dtype=float)
    theta0 = theta_star + 1.0 if theta0 is None else np.asarray(theta0, dtype=float)
    return t, theta_star, gamma, theta0


# -- result ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class DriftResult(ValueEquality):
    """Recorded trajectories and figures of a batch of drift scenarios (one row each).

    Attributes
    ----------
    t : ndarray, shape (times,)
        Recorded times in seconds: every ``record_every``-th step, and always 0 and t_final.
    theta_hat, epsilon : ndarray, shape (batch, times)
        The estimate and the output error y - theta_hat u at the recorded times; NaN after a
        divergence.
    final_theta_hat : ndarray, shape (batch,)
        theta_hat(t_final); NaN for a diverged row.
    max_abs_theta_hat : ndarray, shape (batch,)
        max |theta_hat| over every step (not only the recorded ones); +inf for a diverged row.
    final_abs_epsilon : ndarray, shape (batch,)
        |epsilon(t_final)|; NaN for a diverged row.
    status : ndarray of str, shape (batch,)
        ``"ok"``, or ``"diverged"`` when the numerical solution overflowed (a step too large
        for the method), at ``diverged_at_s`` (:class:`raclab.status.RunStatus`).
    drifting : ndarray of bool, shape (batch,)
        True when |theta_hat(t_final)| exceeds the largest |theta_hat| of the steps up to
        ``(1 - DRIFT_WINDOW) * t_final`` by more than the relative margin :data:`DRIFT_RTOL`,
        i.e. the magnitude was still setting new highs in the last 10 % of the run; False
        for a run that settled, and for a diverged one. The label describes this horizon,
        it is not a proof: the bound that is one is :attr:`leakage_bound`.
    diverged_at_s : ndarray, shape (batch,)
        Time of the overflow; NaN exactly on rows that are not ``"diverged"``.
    leakage_bound : ndarray, shape (batch,)
        Analytical bound on |theta_hat(t)| for all t (:func:`leakage_bound`); +inf where
        sigma = 0.
    theta_star, gamma, sigma, theta0 : ndarray, shape (batch,)
        The inputs of each scenario after broadcasting.
    dt : float
        Requested step; the step used is ``t_final / steps``.
    t_final : float
        Horizon in seconds.
    steps : int
        Number of integration steps, ``max(1, round(t_final / dt))``.
    record_every : int
        Steps between recorded samples.
    method : str
        ``"rk4"`` or ``"euler"``.

    Raises
    ------
    InvalidValueError
        Arrays of the wrong shapes, an unknown status or method, or ``diverged_at_s`` not
        matching the status.
    """

    t: np.ndarray
    theta_hat: np.ndarray
    epsilon: np.ndarray
    final_theta_hat: np.ndarray
    max_abs_theta_hat: np.ndarray
    final_abs_epsilon: np.ndarray
    status: np.ndarray
    drifting: np.ndarray
    diverged_at_s: np.ndarray
    leakage_bound: np.ndarray
    theta_star: np.ndarray
    gamma: np.ndarray
    sigma: np.ndarray
    theta0: np.ndarray
    dt: float
    t_final: float
    steps: int
    record_every: int
    method: str

    def __post_init__(self):
        t = np.array(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise invalid_value("t", "a 1-D array of at least 2 times", f"shape {t.shape}")
        t.setflags(write=False)
        object.__setattr__(self, "t", t)
        batch = None
        for name in ("theta_hat", "epsilon"):
            array = np.array(getattr(self, name), dtype=float)
            if array.ndim != 2 or array.shape[1] != t.size:
                raise invalid_value(name, f"a (batch, {t.size}) array", f"shape {array.shape}")
            if batch is None:
                batch = array.shape[0]
            elif array.shape[0] != batch:
                raise invalid_value(name, f"{batch} rows", f"{array.shape[0]} rows")
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        kinds = {"status": str, "drifting": bool}
        for name in ("final_theta_hat", "max_abs_theta_hat", "final_abs_epsilon", "status",
                     "drifting", "diverged_at_s", "leakage_bound") + _INPUTS:
            array = np.array(getattr(self, name), dtype=kinds.get(name, float))
            if array.shape != (batch,):
                raise invalid_value(name, f"a column of {batch} rows", f"shape {array.shape}")
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        unknown = set(self.status.tolist()) - set(RunStatus)
        if unknown:
            raise invalid_value("status", "'ok' or 'diverged'", sorted(unknown))
        if np.any(np.isnan(self.diverged_at_s) != (self.status != RunStatus.DIVERGED)):
            raise invalid_value("diverged_at_s", "NaN exactly on the rows not 'diverged'",
                                self.diverged_at_s)
        if self.method not in METHODS:
            raise invalid_value("method", " or ".join(map(repr, METHODS)), self.method)
        for name in ("dt", "t_final"):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("steps", "record_every"):
            object.__setattr__(self, name, int(getattr(self, name)))

    def __len__(self) -> int:
        return self.status.size

    def closed_form(self, t=None) -> np.ndarray:
        """Exact theta_hat of every row at times ``t`` (default :attr:`t`), shape (batch, times).

        :func:`closed_form` with each row's theta_star, gamma and theta0; for the defaults
        theta_star + (1+t)^(1/4). The closed form exists for the plain law only, so every row
        must have sigma = 0.
        """
        return self._closed(closed_form, t)

    def closed_form_epsilon(self, t=None) -> np.ndarray:
        """Exact epsilon of every row at times ``t`` (default :attr:`t`); sigma = 0 rows only."""
        return self._closed(closed_form_epsilon, t)

    def _closed(self, function, t):
        if np.any(self.sigma != 0.0):
            raise invalid_value("sigma", "0 in every row (the closed form is the plain "
                                "gradient law's)", self.sigma.tolist())
        t = self.t if t is None else np.asarray(t, dtype=float)
        if t.ndim != 1:
            raise invalid_value("t", "a 1-D array of times", f"shape {t.shape}")
        return function(t[None, :], theta_star=self.theta_star[:, None],
                        gamma=self.gamma[:, None], theta0=self.theta0[:, None])

    def to_dict(self) -> dict:
        """Field name -> Python value: lists for arrays (nested for trajectories), scalars."""
        return {field.name: (value.tolist() if isinstance(value, np.ndarray) else value)
                for field in fields(self) for value in (getattr(self, field.name),)}

    def to_json(self, indent: int | None = None) -> str:
        """:meth:`to_dict` as strict JSON: NaN becomes null, ±inf ``"infinity"``/``"-infinity"``."""
        return json.dumps(jsonable(self.to_dict()), indent=indent, allow_nan=False)


# -- entry point ---------------------------------------------------------------------------
def run(*, theta_star=2.0, gamma=1.0, sigma=0.0, dt=1.0e-3, t_final=1000.0, theta0=None,
        method="rk4", record_every=None) -> DriftResult:
    """Simulate the drift example for a batch of scenarios.

    ``theta_star``, ``gamma``, ``sigma`` and ``theta0`` are scalars or arrays; together they
    broadcast (numpy rules) to the batch, flattened in C order to one row per scenario. All
    scenarios share the time grid.

    Parameters
    ----------
    theta_star : float or array_like
        True plant gain.
    gamma : float or array_like
        Adaptation gain, > 0.
    sigma : float or array_like
        Leakage rate, >= 0 (0: plain gradient law, which drifts).
    dt : float
        Nominal step in seconds, 0 < dt <= t_final. The run takes ``max(1, round(t_final /
        dt))`` equal steps so that it ends exactly at ``t_final``.
    t_final : float
        Horizon in seconds, > 0.
    theta0 : float or array_like, optional
        Initial estimate; ``theta_star + 1`` by default, the start for which the closed
        form has no transient.
    method : {"rk4", "euler"}
        Classical fourth-order Runge-Kutta (default) or forward Euler.
    record_every : int, optional
        Steps between recorded samples, >= 1; by default about 1000 intervals are recorded.
        The final step is always recorded.

    Returns
    -------
    DriftResult
        A run whose numerical solution overflows is a row with status ``"diverged"``
        (its ``drifting`` is False).

    Raises
    ------
    InvalidValueError, InvalidTypeError
        A non-numeric, non-finite or out-of-range argument, shapes that do not broadcast, or
        an unknown method. The message names the argument.
    """
    if not isinstance(method, str):
        raise invalid_type("method", "'rk4' or 'euler'", method)
    if method not in METHODS:
        raise invalid_value("method", "'rk4' or 'euler'", method)
    dt = _scalar("dt", dt)
    t_final = _scalar("t_final", t_final)
    if not dt > 0.0:
        raise invalid_value("dt", "a step > 0 s", dt)
    if not t_final > 0.0:
        raise invalid_value("t_final", "a horizon > 0 s", t_final)
    if dt > t_final:
        raise invalid_value("dt", f"a step no longer than t_final = {t_final}", dt)

    given = {name: numeric_array(name, value) for name, value in
             (("theta_star", theta_star), ("gamma", gamma), ("sigma", sigma))}
    given["theta0"] = (given["theta_star"] + 1.0 if theta0 is None
                       else numeric_array("theta0", theta0))
    require("gamma", given["gamma"] > 0.0, "values > 0", given["gamma"])
    require("sigma", given["sigma"] >= 0.0, "values >= 0", given["sigma"])
    columns, _ = broadcast_columns(given, _INPUTS)

    steps = max(1, round(t_final / dt))
    if record_every is None:
        record_every = max(1, steps // _DEFAULT_RECORDS)
    record_every = integer("record_every", record_every, 1, "a positive integer number of steps")
    record_steps = np.arange(0, steps + 1, record_every, dtype=np.int64)
    if record_steps[-1] != steps:
        record_steps = np.append(record_steps, np.int64(steps))
    h = t_final / steps
    window_start = int(math.floor((1.0 - DRIFT_WINDOW) * steps))

    theta_out, eps_out, metrics, diverged_at_s = _simulate_kernel(
        columns["theta_star"], columns["gamma"], columns["sigma"], columns["theta0"],
        h, steps, method == "rk4", record_steps, window_start,
    )
    final, max_abs, max_abs_before, final_abs_eps = metrics.T
    diverged = ~np.isnan(diverged_at_s)
    with np.errstate(invalid="ignore"):
        drifting = np.abs(final) > (1.0 + DRIFT_RTOL) * max_abs_before

    return DriftResult(
        t=record_steps * h,
        theta_hat=theta_out,
        epsilon=eps_out,
        final_theta_hat=final,
        max_abs_theta_hat=max_abs,
        final_abs_epsilon=final_abs_eps,
        status=np.where(diverged, RunStatus.DIVERGED, RunStatus.OK),
        drifting=drifting & ~diverged,
        diverged_at_s=diverged_at_s,
        leakage_bound=leakage_bound(theta_star=columns["theta_star"], gamma=columns["gamma"],
                                    sigma=columns["sigma"], theta0=columns["theta0"]),
        **columns,
        dt=dt,
        t_final=t_final,
        steps=steps,
        record_every=record_every,
        method=method,
    )


# -- validation helpers ----------------------------------------------------------------------
def _scalar(name: str, value) -> float:
    array = numeric_array(name, value)
    if array.ndim != 0:
        raise invalid_value(name, "a scalar shared by every scenario", value)
    return float(array)


