"""The actuator-poles benchmark's former dedicated kernel, kept as a speed baseline.

raclab simulates the benchmark through its general engine (``raclab.simulate``); until it
was retired, ``raclab.benchmarks.actuator_poles.run`` had this hand-written numba kernel of
its own: the listing's Euler step over scalar locals, nothing else. issue 13 asked that the
general engine reach at least 0.7x its rate before it went, and ``simulation_throughput.py``
keeps measuring the engine against it in the same run (and checks that both give the same
figures, bit for bit).
"""

from __future__ import annotations

import math

import numba
import numpy as np

DIVERGENCE_LIMIT = 1.0e6

# fastmath stays off: the figures must come out of the same IEEE operations, in the same
# order, as the spec's listing.
@numba.njit(cache=True, fastmath=False)
def _clamp(value, lower, upper):
    # Written as the listing's max(lower, min(upper, value)) evaluates.
    bounded = value if value < upper else upper
    return bounded if bounded > lower else lower


@numba.njit(cache=True, fastmath=False)
def benchmark_signals(dt, t_final, disturbance_amplitude=0.05, disturbance_frequency=8.0):
    """Reference r(t) and disturbance d(t) at t = step·dt, step = 0 .. int(t_final/dt) − 1.

    d(t) = amplitude·sin(frequency·t); the defaults are the spec's 0.05·sin(8t).
    """
    steps = int(t_final / dt)
    r = np.empty(steps)
    d = np.empty(steps)
    for step in range(steps):
        t = step * dt
        r[step] = 1.0 + 0.30 * math.sin(0.50 * t) + 0.15 * math.sin(1.70 * t)
        d[step] = disturbance_amplitude * math.sin(disturbance_frequency * t)
    return r, d


@numba.njit(cache=True, fastmath=False)
def _simulate_one(a, am, bm, tau1, tau2, gamma, sigma, k_lower, k_upper, u_max, dt, t_final,
                  reference, disturbance, out):
    """Run one scenario, write its metrics to ``out``; return the divergence time or NaN."""
    steps = int(t_final / dt)
    x = 0.0
    z1 = 0.0
    z2 = 0.0
    xm = 0.0
    k = 0.0
    kr = 0.0
    error_energy = 0.0
    control_energy = 0.0
    max_error = 0.0
    max_k = 0.0
    max_kr = 0.0
    duration = t_final
    diverged_at = np.nan
    for step in range(steps):
        r = reference[step]
        d = disturbance[step]
        e = x - xm
        u = _clamp(-k * x + kr * r, -u_max, u_max)

        dx = -a * x + z2 + d
        dz1 = (-z1 + u) / tau1
        dz2 = (-z2 + z1) / tau2
        dxm = -am * xm + bm * r
        dk = gamma * x * e - sigma * k
        dkr = -gamma * r * e - sigma * kr

        x += dt * dx
        z1 += dt * dz1
        z2 += dt * dz2
        xm += dt * dxm
        k = _clamp(k + dt * dk, k_lower, k_upper)
        kr = _clamp(kr + dt * dkr, k_lower, k_upper)

        error_energy += e * e * dt
        control_energy += u * u * dt
        abs_e = abs(e)
        if abs_e > max_error:
            max_error = abs_e
        if k > max_k:
            max_k = k
        if kr > max_kr:
            max_kr = kr

        # e and u above came from the previous, finite states, so every metric is still
        # finite here; only the new states can have blown up.
        if not (math.isfinite(x) and math.isfinite(z1) and math.isfinite(z2)
                and math.isfinite(xm)) or abs(x) > DIVERGENCE_LIMIT:
            diverged_at = (step + 1) * dt
            duration = diverged_at
            break

    out[0] = math.sqrt(error_energy / duration)
    out[1] = max_error
    out[2] = math.sqrt(control_energy / duration)
    out[3] = max_k
    out[4] = max_kr
    out[5] = k
    out[6] = kr
    return diverged_at


@numba.njit(cache=True, parallel=True, fastmath=False)
def _simulate_kernel(a, am, bm, tau1, tau2, gamma, sigma, k_lower, k_upper, u_max, dt, t_final,
                     references, disturbances, group):
    n = a.shape[0]
    metrics = np.empty((n, 7))
    diverged_at_s = np.empty(n)
    for i in numba.prange(n):
        g = group[i]
        diverged_at_s[i] = _simulate_one(
            a[i], am[i], bm[i], tau1[i], tau2[i], gamma[i], sigma[i], k_lower[i], k_upper[i],
            u_max[i], dt[i], t_final[i], references[g], disturbances[g], metrics[i],
        )
    return metrics, diverged_at_s


def simulate_batch(a, am, bm, tau1, tau2, gamma, sigma, k_lower, k_upper, u_max, dt, t_final,
                   disturbance_amplitude=None, disturbance_frequency_rad_s=None):
    """Simulate a batch of benchmark scenarios in parallel (forward Euler, all states 0).

    The signals r(t) and d(t) are computed once for each distinct (dt, t_final, disturbance)
    of the batch and shared by its scenarios.

    Parameters
    ----------
    a, am, bm, tau1, tau2, gamma, sigma, k_lower, k_upper, u_max, dt, t_final : ndarray
        1-D float64 arrays of one common length, one entry per scenario. ``k_lower`` and
        ``k_upper`` bound both estimates; ``u_max`` bounds |u|. Nothing is validated here:
        :func:`run` is the checked entry point.
    disturbance_amplitude, disturbance_frequency_rad_s : ndarray, optional
        d(t) = amplitude·sin(frequency·t) per scenario; the spec's 0.05 and 8 rad/s by default.

    Returns
    -------
    metrics : ndarray, shape (n, 7)
        Columns as in :data:`SIMULATION_COLUMNS`. RMS values are taken over the simulated
        interval: ``t_final``, or up to the divergence time for a diverged scenario.
    diverged_at_s : ndarray, shape (n,)
        Time at which a state became non-finite or |x| exceeded :data:`DIVERGENCE_LIMIT`;
        NaN for a scenario that ran to ``t_final``.
    """
    if disturbance_amplitude is None:
        disturbance_amplitude = np.full(dt.shape, 0.05)
    if disturbance_frequency_rad_s is None:
        disturbance_frequency_rad_s = np.full(dt.shape, 8.0)
    pairs, group = np.unique(np.column_stack([dt, t_final, disturbance_amplitude,
                                              disturbance_frequency_rad_s]),
                             axis=0, return_inverse=True)
    steps = max(int(t / h) for h, t, _, _ in pairs)
    references = np.zeros((len(pairs), steps))
    disturbances = np.zeros((len(pairs), steps))
    for g, (h, t, amplitude, frequency) in enumerate(pairs):
        r, d = benchmark_signals(h, t, amplitude, frequency)
        references[g, :r.size] = r
        disturbances[g, :d.size] = d
    return _simulate_kernel(a, am, bm, tau1, tau2, gamma, sigma, k_lower, k_upper, u_max, dt,
                            t_final, references, disturbances, group.ravel().astype(np.int64))
