"""Compiled, batched simulation of adaptive loops: forward Euler (the spec's order) and RK4.

``simulate(loops, t_final=..., dt=...)`` packs a batch of loops of the same structure into
arrays and runs them in one numba call, in parallel over scenarios. Each step:

1. the signals at t (sampled once per batch on the step grid, shared where equal);
2. the measurement, the tracking error e and the regressor ω from the current states;
3. u = sat(rate_limit(θ̂ᵀω)), delayed into the actuator chain;
4. the derivatives of every state (plant, actuator, sensor, reference model, θ̂ with its
   modifications), all from the current states;
5. the update (Euler, or RK4 with the signals at the half step and the delay buffers held
   over the step), then the box projection of θ̂;
6. metrics, a decimated trace, and the divergence check (non-finite, or beyond ``bound``).

A diverged scenario stops with status ``diverged`` and its time; the others go on.

Sampled-data controllers (``AdaptiveLoop.sample_period_s = T_s``; ``None`` is continuous).
T_s must be an integer multiple N of dt (to 1e-9 relative; it is then taken as N·dt). At the
sample instants t_k = k·T_s (the steps k·N) the controller samples the measurement and the
signals, forms e, ω and u = sat(rate_limit(θ̂_kᵀω_k)) — the rate limit then allows
|u_k − u_{k−1}| <= rate_limit·T_s — and the rate θ̂'(t_k) of its law, modifications and
smooth projection included. u_k, ω_k and θ̂_k are held (zero-order hold) over [t_k, t_{k+1});
at t_{k+1} the discrete law θ̂_{k+1} = θ̂_k + T_s·θ̂'(t_k), then the box projection, takes
effect (a run that ends inside an interval ends with θ̂_k, the estimate in effect). The
plant, the unmodeled dynamics, the delay buffers, the reference model and the
metrics go on at every step dt (Euler, or RK4 whose stages hold u); metrics and trace see
the held u, θ̂ and θ̂'(t_k) (so δu = (θ̂_k − θ̄)ᵀω_k) and the tracking error of the moment.
With N = 1 the Euler run is the continuous Euler run, bit for bit: the continuous step
already forms u and θ̂' from the states at the step's start and moves θ̂ by dt·θ̂' at its
end, which is the discrete law over T_s = dt. (RK4 with N = 1 is not the continuous RK4
run: its stages hold u and θ̂, as a sampled controller does.)
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ._threads import run_in_parts
from .errors import invalid_type, invalid_value
from .laws import LAW_FIELDS
from .loops import (REGRESSOR_TERMS, AdaptiveLoop, FirstOrderLag, SecondOrderMode,
                    StateSpaceDynamics, TransportDelay)

__all__ = ["SimResult", "simulate", "check_step", "check_sample_period", "METRICS"]

METRICS = ("rms_error", "max_error", "rms_control", "max_abs_control", "saturated_fraction",
           "parameter_rate_rms", "parameter_rate_max", "delta_u_rms", "delta_u_max")
_LAW = {name: i for i, name in enumerate(LAW_FIELDS)}
_LAG, _MODE, _SS = 0, 1, 2
_MAX_ELEMENT_PARAMS = 64


# ---------------------------------------------------------------------------------------
# compiled pieces. The step indexes one packed state array and one packed parameter array
# by offsets: no slices and few arrays in the step. The numpy error model (a division by
# zero gives inf, which the divergence check catches) lets LLVM drop a branch per division.
# ---------------------------------------------------------------------------------------
_JIT = dict(cache=True, error_model="numpy")
# Without numba's reference counting (its private ``_nrt`` flag, stable since numba 0.4x):
# for the functions that only compute on arrays they are handed.
_NO_NRT = dict(_JIT, _nrt=False)
# True in the kernels of a loop with a user regressor function (see _kernels_for), whose
# arrays need reference counting; False prunes that branch from the default kernels.
_USER_FUNCTIONS = False


@njit(**_JIT)
def _no_function(x):
    return np.empty(0)


# A loop whose regressor holds a user function gets its own copies of these kernels in
# which these two names are bound to that function (see _kernels_for).
_plant_function = _no_function
_control_function = _no_function


@njit(inline="always", **_JIT)
def _regressor(s, n, I, codes_at, n_codes, F, map_at, map_rows, out, plant_side):
    """Write φ(x) (library terms, in order) into ``out``; x is s[0:n]."""
    k = 0
    for c in range(n_codes):
        code = I[codes_at + c]
        if _USER_FUNCTIONS and code == 5:  # the user function (it allocates)
            values = _plant_function(s[:n]) if plant_side else _control_function(s[:n])
            for i in range(values.shape[0]):
                out[k] = values[i]
                k += 1
        elif code == 0:
            out[k] = 1.0
            k += 1
        elif code == 1 or code == 2 or code == 3:
            for i in range(n):
                v = s[i]
                out[k] = v if code == 1 else (abs(v) * v if code == 2 else v * v * v)
                k += 1
        else:
            for row in range(map_rows):
                acc = 0.0
                for i in range(n):
                    acc += F[map_at + row * n + i] * s[i]
                out[k] = acc
                k += 1


@njit(inline="always", **_JIT)
def _chain(I, kinds_at, offsets_at, count, F, params_at, s, base, u, ds, rates):
    """Output of a series of elements driven by u; their rates into ds when ``rates``."""
    signal = u
    for e in range(count):
        o = base + I[offsets_at + e]
        kind = I[kinds_at + e]
        par = params_at + e * _MAX_ELEMENT_PARAMS
        if kind == 0:  # first-order lag, written as the spec's listing writes it
            if rates:
                ds[o] = (-s[o] + signal) / F[par]
            signal = s[o]
        elif kind == 1:  # second-order mode
            if rates:
                wn = F[par]
                ds[o] = s[o + 1]
                ds[o + 1] = wn * wn * (signal - s[o]) - 2.0 * F[par + 1] * wn * s[o + 1]
            signal = s[o]
        else:  # state space: params = [k, A (k×k), B (k), C (k), D]
            k = int(F[par])
            if rates:
                for i in range(k):
                    acc = 0.0
                    for j in range(k):
                        acc += F[par + 1 + i * k + j] * s[o + j]
                    ds[o + i] = acc + F[par + 1 + k * k + i] * signal
            acc = F[par + 1 + k * k + 2 * k] * signal
            for i in range(k):
                acc += F[par + 1 + k * k + k + i] * s[o + i]
            signal = acc
    return signal


@njit(inline="always", **_JIT)
def _theta_rate(s, t_off, q, omega, eps, F, gamma_at, law_at, ds):
    """θ̂' = −Γωε (dead zone, normalization) + leakage terms, then projection, rate limit."""
    L = law_at
    active = abs(eps) > F[L + 5] if F[L + 5] >= 0.0 else True
    scale = 1.0
    if F[L + 6] > 0.0:
        norm2 = 0.0
        for i in range(q):
            norm2 += omega[i] * omega[i]
        scale = 1.0 / (1.0 + F[L + 6] * norm2)
    theta_norm = 0.0
    for i in range(q):
        theta_norm += s[t_off + i] * s[t_off + i]
    theta_norm = math.sqrt(theta_norm)
    # switching σ (Ioannou & Tsakalis): off below M0, linear up to 2M0, σ0 beyond
    sw = 0.0
    if F[L + 2] > 0.0:
        if theta_norm > 2.0 * F[L + 3]:
            sw = F[L + 2]
        elif theta_norm > F[L + 3]:
            sw = F[L + 2] * (theta_norm / F[L + 3] - 1.0)
    gamma_scaled = F[L] * F[L + 1] + sw + F[L + 4] * abs(eps)
    for i in range(q):
        g_omega = 0.0
        g_theta = 0.0
        for j in range(q):
            g = F[gamma_at + i * q + j]
            g_omega += g * omega[j]
            g_theta += g * s[t_off + j]
        value = -(g_omega * eps) * scale if active else 0.0
        if F[L + 1] == 0.0:
            value = value - F[L] * s[t_off + i]
        ds[t_off + i] = value - gamma_scaled * g_theta if gamma_scaled != 0.0 else value
    # smooth projection onto the ball (Lavretsky & Gibson)
    if F[L + 7] < math.inf:
        tmax2 = F[L + 7] * F[L + 7]
        tol = F[L + 8]
        f = ((1.0 + tol) * theta_norm * theta_norm - tmax2) / (tol * tmax2)
        if f > 0.0:
            grad_dot = 0.0
            grad_norm2 = 0.0
            for i in range(q):
                g = 2.0 * (1.0 + tol) * s[t_off + i] / (tol * tmax2)
                grad_dot += g * ds[t_off + i]
                grad_norm2 += g * g
            if grad_dot > 0.0:
                for i in range(q):
                    g = 2.0 * (1.0 + tol) * s[t_off + i] / (tol * tmax2)
                    ds[t_off + i] -= f * g * grad_dot / grad_norm2
    if F[L + 9] < math.inf:
        for i in range(q):
            ds[t_off + i] = min(F[L + 9], max(-F[L + 9], ds[t_off + i]))


@njit(**_NO_NRT)
def _stage(s, n, na, ns, nm, q, r, d_in, d_out, noise, u_in, y_in, use_u_buffer, use_y_buffer,
           u_lo, u_hi, control, u_hold, F, I, o, ds, omega, phi, phi_p):
    """Rates of the packed state s = [x, z_a, z_s, x_m, θ̂] into ``ds``, ω into ``omega``.

    ``F`` and ``I`` hold the scenario's parameters at the offsets ``o`` (see _LAYOUT).
    Without ``control`` (between the samples of a sampled controller, and in its RK4 stages)
    the controller is not evaluated: u = ``u_hold``, and ``omega`` and the θ̂ entries of
    ``ds`` are left as they are (they hold the last sample's values).
    Returns (u, u_command, e_norm, y_true).
    """
    (oA, oBL, oBd, oC, oTS, p, oPM, rp, oCM, rc, oAP, Ea, oSP, Es, oAm, oBm, oCm, oLaw, oG,
     oPB, oU) = o[0]
    iPC, npc, iCC, ncc, iAK, iAO, iSK, iSO, kind, lyapunov = o[1]
    a0 = n
    s0 = n + na
    m0 = n + na + ns
    t_off = m0 + nm
    u_max = F[oU]
    y_true = 0.0
    for i in range(n):
        y_true += F[oC + i] * s[i]
    y_meas = _chain(I, iSK, iSO, Es, F, oSP, s, s0, y_in if use_y_buffer else y_true, ds,
                    False) + d_out + noise
    if kind == 0:  # state feedback
        eps = 0.0 if lyapunov else s[0] - s[m0]  # the scalar output-error form when n = 1
        e_norm = 0.0
        for i in range(n):
            e_i = s[i] - s[m0 + i]
            e_norm += e_i * e_i
            if lyapunov:
                eps += e_i * F[oPB + i]
        e_norm = math.sqrt(e_norm)
        if control:
            for i in range(n):
                omega[i] = -s[i]
            omega[n] = r
            _regressor(s, n, I, iCC, ncc, F, oCM, rc, phi, False)
            for i in range(q - n - 1):
                omega[n + 1 + i] = -phi[i]
    else:  # output feedback (Rohrs form)
        ym = 0.0
        for i in range(nm):
            ym += F[oCm + i] * s[m0 + i]
        eps = y_meas - ym
        e_norm = abs(eps)
        if control:
            omega[0] = r
            omega[1] = y_meas
    if control:
        u_command = 0.0
        for i in range(q):
            u_command += s[t_off + i] * omega[i]
        # saturation, and the rate limit's window around the previous update's u
        u = min(min(u_max, u_hi), max(max(-u_max, u_lo), u_command))
    else:
        u_command = u_hold
        u = u_hold
    u_drive = u_in if use_u_buffer else u
    u_act = _chain(I, iAK, iAO, Ea, F, oAP, s, a0, u_drive, ds, True)
    # plant: x' = A x + BΛ(u_a + θ*ᵀφ(x)) + B d_in, summed in this order
    matched = 0.0
    if p > 0:
        _regressor(s, n, I, iPC, npc, F, oPM, rp, phi_p, True)
        for i in range(p):
            matched += F[oTS + i] * phi_p[i]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += F[oA + i * n + j] * s[j]
        bl = F[oBL + i]
        ds[i] = acc + bl * u_act + bl * matched + F[oBd + i] * d_in
    _chain(I, iSK, iSO, Es, F, oSP, s, s0, y_in if use_y_buffer else y_true, ds, True)
    for i in range(nm):
        acc = 0.0
        for j in range(nm):
            acc += F[oAm + i * nm + j] * s[m0 + j]
        ds[m0 + i] = acc + F[oBm + i] * r
    if control:
        _theta_rate(s, t_off, q, omega, eps, F, oG, oLaw, ds)
    return u, u_command, e_norm, y_true


@njit(inline="always", **_JIT)
def _put(F, at, values):
    """Copy an array of any shape into F from ``at``; return the next free offset."""
    flat = values.ravel()
    for i in range(flat.shape[0]):
        F[at + i] = flat[i]
    return at + flat.shape[0]


@njit(inline="always", **_NO_NRT)
def _excursion(s, s0, t_off, q, weights):
    """Σ w_i (θ̂_i − θ̂_i(0))²: how far θ̂ has moved, over the frozen loop's parameters."""
    excursion = 0.0
    for i in range(q):
        gap = s[t_off + i] - s0[t_off + i]
        excursion += weights[i] * gap * gap
    return excursion


@njit(inline="always", **_NO_NRT)
def _keep_excursion(s, t_off, q, metrics, at, step):
    """Record θ̂ and its step as the largest excursion so far."""
    for i in range(q):
        metrics[at + i] = s[t_off + i]
    metrics[at + q] = step


# the step loop's scalars that carry over from one block of steps to the next
(_CARRY_LARGEST, _CARRY_WINDOW, _CARRY_WINDOW_ROW, _CARRY_U_PREV, _CARRY_ERR2, _CARRY_CTRL2,
 _CARRY_MAX_ERR, _CARRY_MAX_U, _CARRY_SATURATED, _CARRY_RATE2, _CARRY_RATE_MAX, _CARRY_DU2,
 _CARRY_DU_MAX, _CARRY_DIVERGED, _CARRY_DONE, _CARRY_U_CMD, _CARRY_PHASE) = range(17)
CARRY_SIZE = 17


@njit(**_JIT)
def _run_one(s0, n, na, ns, nm, q, A, BL, Bd, C, theta_star, plant_codes, plant_map, ctrl_codes,
             ctrl_map, a_kinds, a_off, a_par, s_kinds, s_off, s_par, Am, Bm, Cm, law, gamma, PB,
             u_max, kind, lyapunov, sig, dt, steps, rk4, sample_steps, u_delay, y_delay,
             rate_limit, lower, upper, theta_bar, bound, record_every, trace, metrics,
             excursion_weights, windows, window_trace, start, stop, s, u_buffer, y_buffer,
             carry):
    """Steps ``start`` to ``stop`` of one scenario; returns the divergence time (NaN if none).

    A run goes block after block, so that its signals ``sig`` (the half-step grid of the
    block, from step ``start`` to ``stop``) need not be held whole: the state ``s``, the
    delay buffers and ``carry`` (the step loop's scalars, at the ``_CARRY_*`` indices) hold
    what goes on from one block to the next. The metrics are finished by the block that
    ends the run or diverges; later blocks return at once.

    ``sample_steps`` is N of a sampled controller (T_s = N·dt), 0 for a continuous one.
    ``metrics`` ends with max |θ̂_i| (q), the final θ̂ (q), the θ̂ of the largest excursion
    Σ w_i (θ̂_i − θ̂_i(0))² over the step starts and the end (q), and that step (1).
    ``windows`` are sorted disjoint step ranges [start, stop) (rows of −1: none) whose θ̂ at
    each step start goes, row after row, into ``window_trace``.
    """
    if not math.isnan(carry[_CARRY_DIVERGED]):
        return carry[_CARRY_DIVERGED]
    size = s.shape[0]
    t_off = n + na + ns + nm
    sampled = sample_steps > 0
    period = sample_steps * dt if sampled else dt  # the controller's update interval
    # the states the integrator moves: θ̂ of a sampled controller moves by its discrete law
    moved = t_off if sampled else size
    ds = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    trial = s.copy()  # its θ̂ entries are read only by stages that evaluate the controller
    omega = np.empty(q)
    stage_omega = np.empty(q)
    phi = np.empty(max(q - n - 1, 0))
    phi_p = np.empty(theta_star.shape[0])
    # every parameter in one float and one int array: an array handed to the step costs
    # two atomic reference-count updates per call, which dominated a step this small
    p = theta_star.shape[0]
    rp = plant_map.shape[0]
    rc = ctrl_map.shape[0]
    Ea = a_kinds.shape[0]
    Es = s_kinds.shape[0]
    F = np.empty(A.size + 3 * n + p + plant_map.size + ctrl_map.size + a_par.size + s_par.size
                 + Am.size + 2 * nm + law.size + gamma.size + n + 1)
    oA = 0
    oBL = _put(F, oA, A)
    oBd = _put(F, oBL, BL)
    oC = _put(F, oBd, Bd)
    oTS = _put(F, oC, C)
    oPM = _put(F, oTS, theta_star)
    oCM = _put(F, oPM, plant_map)
    oAP = _put(F, oCM, ctrl_map)
    oSP = _put(F, oAP, a_par)
    oAm = _put(F, oSP, s_par)
    oBm = _put(F, oAm, Am)
    oCm = _put(F, oBm, Bm)
    oLaw = _put(F, oCm, Cm)
    oG = _put(F, oLaw, law)
    oPB = _put(F, oG, gamma)
    oU = _put(F, oPB, PB)
    F[oU] = u_max
    I = np.empty(plant_codes.size + ctrl_codes.size + 2 * Ea + 2 * Es, dtype=np.int64)
    iPC = 0
    iCC = _put(I, iPC, plant_codes)
    iAK = _put(I, iCC, ctrl_codes)
    iAO = _put(I, iAK, a_kinds)
    iSK = _put(I, iAO, a_off)
    iSO = _put(I, iSK, s_kinds)
    _put(I, iSO, s_off)
    # two tuples: CPython builds a display of more than 30 items through a list (not in numba)
    o = ((oA, oBL, oBd, oC, oTS, p, oPM, rp, oCM, rc, oAP, Ea, oSP, Es, oAm, oBm, oCm, oLaw, oG,
          oPB, oU), (iPC, plant_codes.size, iCC, ctrl_codes.size, iAK, iAO, iSK, iSO, kind,
                     1 if lyapunov else 0))
    return _steps(s0, n, na, ns, nm, q, u_max, sig, dt, steps, rk4, sample_steps, u_delay,
                  y_delay, rate_limit, lower, upper, theta_bar, bound, record_every, trace,
                  metrics, excursion_weights, windows, window_trace, start, stop, s, u_buffer,
                  y_buffer, carry, F, I, o, ds, k2, k3, k4, trial, omega, stage_omega, phi,
                  phi_p, moved, period, sampled, size, t_off)


@njit(**_NO_NRT)
def _steps(s0, n, na, ns, nm, q, u_max, sig, dt, steps, rk4, sample_steps, u_delay, y_delay,
           rate_limit, lower, upper, theta_bar, bound, record_every, trace, metrics,
           excursion_weights, windows, window_trace, start, stop, s, u_buffer, y_buffer, carry,
           F, I, o, ds, k2, k3, k4, trial, omega, stage_omega, phi, phi_p, moved, period,
           sampled, size, t_off):
    """The step loop of :func:`_run_one`, over workspace it allocated: compiled without
    numba's reference counting, so that handing arrays to ``_stage`` costs no atomic
    updates (they were most of a step's time; nothing here allocates)."""
    k_metrics = metrics.shape[0] - 3 * q - 1
    k_excursion = k_metrics + 2 * q
    if start == 0:
        for i in range(q):
            metrics[k_metrics + i] = abs(s[t_off + i])
            metrics[k_excursion + i] = s[t_off + i]
        metrics[k_excursion + q] = 0.0
    largest = carry[_CARRY_LARGEST]
    window = int(carry[_CARRY_WINDOW])
    window_row = int(carry[_CARRY_WINDOW_ROW])
    u_prev = carry[_CARRY_U_PREV]
    err2 = carry[_CARRY_ERR2]
    ctrl2 = carry[_CARRY_CTRL2]
    max_err = carry[_CARRY_MAX_ERR]
    max_u = carry[_CARRY_MAX_U]
    saturated = int(carry[_CARRY_SATURATED])
    rate2 = carry[_CARRY_RATE2]
    rate_max = carry[_CARRY_RATE_MAX]
    du2 = carry[_CARRY_DU2]
    du_max = carry[_CARRY_DU_MAX]
    diverged = np.nan
    done = int(carry[_CARRY_DONE])
    u_cmd = carry[_CARRY_U_CMD]
    phase = int(carry[_CARRY_PHASE])  # steps since the controller's last update (0 if continuous)
    for step in range(start, stop):
        u_in = u_buffer[step % u_delay] if u_delay > 0 else 0.0
        y_in = y_buffer[step % y_delay] if y_delay > 0 else 0.0
        # a rate-limited command moves at most rate_limit·period per controller update
        u_lo = u_prev - rate_limit * period if rate_limit < math.inf else -math.inf
        u_hi = u_prev + rate_limit * period if rate_limit < math.inf else math.inf
        g = 2 * (step - start)
        control = phase == 0
        # last: the step that ends a sample interval (every step when continuous)
        last = phase + 1 >= sample_steps
        u, u_new, e_norm, y_true = _stage(
            s, n, na, ns, nm, q, sig[g, 0], sig[g, 1], sig[g, 2], sig[g, 3], u_in, y_in,
            u_delay > 0, y_delay > 0, u_lo, u_hi, control, u_prev, F, I, o, ds, omega, phi,
            phi_p)
        if control:
            u_cmd = u_new
        u_prev = u
        if u_delay > 0:
            u_buffer[step % u_delay] = u
        if y_delay > 0:
            y_buffer[step % y_delay] = y_true
        excursion = _excursion(s, s0, t_off, q, excursion_weights)
        if excursion > largest:
            largest = excursion
            _keep_excursion(s, t_off, q, metrics, k_excursion, step)
        while window < windows.shape[0] and windows[window, 0] >= 0 and step >= windows[window, 1]:
            window += 1
        if window < windows.shape[0] and windows[window, 0] >= 0 and step >= windows[window, 0]:
            for i in range(q):
                window_trace[window_row, i] = s[t_off + i]
            window_row += 1
        if record_every > 0 and step % record_every == 0:
            row = step // record_every
            trace[row, 0] = e_norm
            trace[row, 1] = u
            for i in range(q):
                trace[row, 2 + i] = s[t_off + i]
            for i in range(n):
                trace[row, 2 + q + i] = s[i]
            for i in range(nm):
                trace[row, 2 + q + n + i] = s[n + na + ns + i]
        # metrics at the step's start, as the spec's listing accumulates them
        err2 += e_norm * e_norm * dt
        ctrl2 += u * u * dt
        if e_norm > max_err:
            max_err = e_norm
        if abs(u) > max_u:
            max_u = abs(u)
        if abs(u_cmd) > u_max:
            saturated += 1
        rate = 0.0
        du = 0.0
        for i in range(q):
            rate += ds[t_off + i] * ds[t_off + i]
            du += (s[t_off + i] - theta_bar[i]) * omega[i]
        rate2 += rate * dt
        rate_max = max(rate_max, math.sqrt(rate))
        du2 += du * du * dt
        du_max = max(du_max, abs(du))
        if rk4:
            # the stages hold the delayed inputs and the rate-limit window of the step
            for stage in range(3):
                previous = ds if stage == 0 else (k2 if stage == 1 else k3)
                target = k2 if stage == 0 else (k3 if stage == 1 else k4)
                weight = 0.5 if stage < 2 else 1.0
                h = g + 1 if stage < 2 else g + 2
                for i in range(moved):
                    trial[i] = s[i] + weight * dt * previous[i]
                _stage(trial, n, na, ns, nm, q, sig[h, 0], sig[h, 1], sig[h, 2], sig[h, 3], u_in,
                       y_in, u_delay > 0, y_delay > 0, u_lo, u_hi, not sampled, u, F, I, o,
                       target, stage_omega, phi, phi_p)
            for i in range(moved):
                s[i] += dt / 6.0 * (ds[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        else:
            for i in range(moved):
                s[i] += dt * ds[i]
        if sampled and last:
            # the discrete law, θ̂_{k+1} = θ̂_k + T_s·θ̂'(t_k): ds still holds the sample's rate
            for i in range(q):
                s[t_off + i] += period * ds[t_off + i]
        if last:
            for i in range(q):
                v = s[t_off + i]
                v = v if v < upper[i] else upper[i]
                v = v if v > lower[i] else lower[i]
                s[t_off + i] = v
                if abs(v) > metrics[k_metrics + i]:
                    metrics[k_metrics + i] = abs(v)
        phase = 0 if last else phase + 1
        done = step + 1
        finite = True
        for i in range(size):
            if not math.isfinite(s[i]) or abs(s[i]) > bound:
                finite = False
        if not finite:
            diverged = done * dt
            break
    carry[_CARRY_LARGEST] = largest
    carry[_CARRY_WINDOW] = window
    carry[_CARRY_WINDOW_ROW] = window_row
    carry[_CARRY_U_PREV] = u_prev
    carry[_CARRY_ERR2] = err2
    carry[_CARRY_CTRL2] = ctrl2
    carry[_CARRY_MAX_ERR] = max_err
    carry[_CARRY_MAX_U] = max_u
    carry[_CARRY_SATURATED] = saturated
    carry[_CARRY_RATE2] = rate2
    carry[_CARRY_RATE_MAX] = rate_max
    carry[_CARRY_DU2] = du2
    carry[_CARRY_DU_MAX] = du_max
    carry[_CARRY_DIVERGED] = diverged
    carry[_CARRY_DONE] = done
    carry[_CARRY_U_CMD] = u_cmd
    carry[_CARRY_PHASE] = phase
    if math.isnan(diverged) and stop < steps:
        return diverged  # the run goes on in the next block
    if math.isnan(diverged):
        # the end of the run (after the last step) is an instant too
        if _excursion(s, s0, t_off, q, excursion_weights) > largest:
            _keep_excursion(s, t_off, q, metrics, k_excursion, steps)
    duration = done * dt
    metrics[0] = math.sqrt(err2 / duration)
    metrics[1] = max_err
    metrics[2] = math.sqrt(ctrl2 / duration)
    metrics[3] = max_u
    metrics[4] = saturated / max(done, 1)
    metrics[5] = math.sqrt(rate2 / duration)
    metrics[6] = rate_max
    metrics[7] = math.sqrt(du2 / duration)
    metrics[8] = du_max
    for i in range(q):
        v = s[t_off + i]
        metrics[k_metrics + q + i] = v if math.isfinite(v) else np.nan
    return diverged


@njit(nogil=True, **_JIT)
def _run_batch(first, last, s0, dims, A, BL, Bd, C, theta_star, plant_codes, plant_map,
               ctrl_codes, ctrl_map, a_kinds, a_off, a_par, s_kinds, s_off, s_par, Am, Bm, Cm,
               law, gamma, PB, u_max, kind, lyapunov, signals, group, dt, steps, rk4,
               sample_steps, u_delay, y_delay, rate_limit, lower, upper, theta_bar, bound,
               record_every, traces, metrics, excursion_weights, windows, window_traces, start,
               stop, state, u_buffers, y_buffers, carry, diverged):
    """Scenarios ``first`` to ``last`` (one part of the batch, see _threads.run_in_parts)."""
    n, na, ns, nm, q = dims[0], dims[1], dims[2], dims[3], dims[4]
    for b in range(first, last):
        diverged[b] = _run_one(
            s0[b], n, na, ns, nm, q, A[b], BL[b], Bd[b], C[b], theta_star[b], plant_codes,
            plant_map[b], ctrl_codes, ctrl_map[b], a_kinds, a_off, a_par[b], s_kinds, s_off,
            s_par[b], Am[b], Bm[b], Cm[b], law[b], gamma[b], PB[b], u_max[b], kind, lyapunov,
            signals[group[b]], dt, steps, rk4, sample_steps[b], u_delay[b], y_delay[b],
            rate_limit[b], lower[b], upper[b], theta_bar[b], bound, record_every, traces[b],
            metrics[b], excursion_weights[b], windows[b], window_traces[b], start, stop,
            state[b], u_buffers[b], y_buffers[b], carry[b])


_KERNEL_OPTIONS = {"_regressor": dict(inline="always"), "_chain": dict(inline="always"),
                   "_theta_rate": dict(inline="always"), "_stage": {}, "_put": dict(inline="always"),
                   "_excursion": dict(inline="always"), "_keep_excursion": dict(inline="always"),
                   "_run_one": {}, "_steps": {}, "_run_batch": dict(nogil=True)}
_KERNELS: dict = {}


def _kernels_for(plant_function, control_function):
    """``_run_batch`` compiled with the user regressor functions bound (cached per pair).

    numba resolves globals when it compiles, so each kernel is re-created from its Python
    source in a namespace where the two function names point at the user's functions. Such
    a kernel is compiled once per process (not cached on disk); the default one is.
    """
    if plant_function is None and control_function is None:
        return _run_batch
    key = (plant_function, control_function)
    if key not in _KERNELS:
        namespace = dict(globals())
        namespace["_plant_function"] = plant_function or _no_function
        namespace["_control_function"] = control_function or _no_function
        namespace["_USER_FUNCTIONS"] = True
        for name, options in _KERNEL_OPTIONS.items():
            source = globals()[name].py_func
            copy = types.FunctionType(source.__code__, namespace, name, source.__defaults__)
            namespace[name] = njit(error_model="numpy", **options)(copy)
        _KERNELS[key] = namespace["_run_batch"]
    return _KERNELS[key]


# ---------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SimResult:
    """A batch of simulated loops (a single loop is a batch of one).

    Attributes
    ----------
    t : ndarray (T,)
        Times of the decimated trace.
    error_norm, control : ndarray (B, T)
        ‖e‖ (|e| for output feedback) and the applied u.
    theta_hat : ndarray (B, T, q)
    x, x_m : ndarray (B, T, n), (B, T, n_m)
    metrics : dict of ndarray (B,)
        ``METRICS``: RMS and max tracking error, RMS and max |u|, the fraction of steps in
        saturation, RMS and max ‖θ̂'‖, RMS and max of δu = (θ̂ − θ̄)ᵀω (spec section 5).
    theta_max_abs, theta_final : ndarray (B, q)
        max |θ̂_i| over the run, and θ̂ at its end (t = ``t_final``, after the last step).
    status : ndarray of str (B,)
        ``"ok"`` or ``"diverged"``; ``diverged_at_s`` is the time (NaN when ok).
    parameter_names : list of str
    excursion_theta, excursion_at_s : ndarray (B, q), (B,)
        θ̂ where Σ (θ̂_i − θ̂_i(0))² over the frozen loop's parameters is largest, and when.
    window_steps, window_theta : tuple of ndarray
        Per scenario, the steps of the ``windows`` asked for and θ̂ at each (NaN once
        diverged).
    steps, record_points, divergence_bound, theta_bar
        The settings of the run (``t_final`` is ``steps·dt``): enough to run one of its
        scenarios again, bit for bit.
    """

    t: np.ndarray
    error_norm: np.ndarray
    control: np.ndarray
    theta_hat: np.ndarray
    x: np.ndarray
    x_m: np.ndarray
    metrics: dict
    theta_max_abs: np.ndarray
    theta_final: np.ndarray
    status: np.ndarray
    diverged_at_s: np.ndarray
    parameter_names: list = field(default_factory=list)
    dt: float = 0.0
    method: str = "euler"
    excursion_theta: np.ndarray | None = None
    excursion_at_s: np.ndarray | None = None
    window_steps: tuple = ()
    window_theta: tuple = ()
    steps: int = 0
    record_points: int = 0
    divergence_bound: float = math.inf
    theta_bar: np.ndarray | None = None

    @property
    def t_final(self) -> float:
        """The end of the run: ``steps`` steps of ``dt``."""
        return self.steps * self.dt

    def __len__(self) -> int:
        return self.status.shape[0]

    def summary(self, index: int = 0) -> dict:
        """Scenario ``index``: metrics, status, final and max |θ̂| by name."""
        out = {name: float(values[index]) for name, values in self.metrics.items()}
        out["status"] = str(self.status[index])
        out["diverged_at_s"] = float(self.diverged_at_s[index])
        for j, name in enumerate(self.parameter_names):
            out[f"final_{name}"] = float(self.theta_final[index, j])
            out[f"max_abs_{name}"] = float(self.theta_max_abs[index, j])
        return out

    def to_dict(self) -> dict:
        return {"t": self.t.tolist(), "summaries": [self.summary(i) for i in range(len(self))],
                "parameter_names": list(self.parameter_names), "dt": self.dt, "method": self.method}

    def _repr_html_(self) -> str:
        """Notebook display: ``summary(i)`` as an HTML table, one row per scenario."""
        from ._html import MAX_ROWS, table

        rows = [{"scenario": i, **self.summary(i)} for i in range(min(len(self), MAX_ROWS))]
        return table(rows, caption=f"SimResult: {len(self)} scenario(s), {self.t.size} samples, "
                     f"{self.method}, dt = {self.dt:g} s", max_rows=MAX_ROWS,
                     total_rows=len(self))

    def plot(self, index: int = 0, *, kind: str = "response", loop=None, ax=None):
        """Draw scenario ``index`` with :mod:`raclab.plotting` and return the Figure.

        ``kind="response"``: x, x_m, e and u (``time_response``; ``loop`` gives the
        saturation limit); ``kind="parameters"``: θ̂(t) (``parameter_trajectories``;
        ``loop`` gives the projection bounds).
        """
        from . import plotting

        if kind == "response":
            return plotting.time_response(self, index, loop=loop, ax=ax)
        if kind == "parameters":
            return plotting.parameter_trajectories(self, index, loop=loop, ax=ax)
        raise invalid_value("kind", "'response' or 'parameters'", kind)


# ---------------------------------------------------------------------------------------
# packing and the entry point
# ---------------------------------------------------------------------------------------
def _chain_tables(chain, size: int):
    kinds, offsets, params = [], [], []
    offset = 0
    for element in chain.dynamics:
        row = np.zeros(_MAX_ELEMENT_PARAMS)
        if isinstance(element, TransportDelay):
            continue
        if isinstance(element, FirstOrderLag):
            kinds.append(_LAG)
            row[0] = element.tau
            width = 1
        elif isinstance(element, SecondOrderMode):
            kinds.append(_MODE)
            row[:2] = element.wn, element.zeta
            width = 2
        else:
            k = element.A.shape[0]
            if 1 + k * k + 2 * k + 1 > _MAX_ELEMENT_PARAMS:
                raise invalid_value("StateSpaceDynamics", "at most 6 states per block", k)
            kinds.append(_SS)
            row[0] = k
            row[1:1 + k * k] = element.A.ravel()
            row[1 + k * k:1 + k * k + k] = element.B.ravel()
            row[1 + k * k + k:1 + k * k + 2 * k] = element.C.ravel()
            row[1 + k * k + 2 * k] = element.D
            width = k
        offsets.append(offset)
        params.append(row)
        offset += width
    params = np.array(params) if params else np.zeros((0, _MAX_ELEMENT_PARAMS))
    return np.array(kinds, dtype=np.int64), np.array(offsets, dtype=np.int64), params, offset


def _structure(loop: AdaptiveLoop) -> tuple:
    """What must be equal across a batch: dimensions, element kinds, codes, law form."""
    a = _chain_tables(loop.actuator, 0)
    s = _chain_tables(loop.sensor, 0)
    ctrl = getattr(loop.controller, "regressor", None)
    return (loop.plant.order, loop.reference_model.order, loop.controller.kind,
            loop.plant.regressor.terms, id(loop.plant.regressor.function),
            ctrl and ctrl.terms, ctrl and id(ctrl.function), tuple(a[0]), tuple(s[0]), a[3], s[3],
            loop.law.error, loop.parameter_count)


def _codes(regressor) -> np.ndarray:
    return np.array([REGRESSOR_TERMS[t] for t in regressor.terms], dtype=np.int64)


def _linear_map(regressor, n: int) -> np.ndarray:
    return np.asarray(regressor.linear_map, dtype=float) if regressor.linear_map is not None \
        else np.zeros((0, n))


def simulate(loops, *, t_final: float, dt: float, method: str = "euler",
             record_points: int = 2000, divergence_bound: float = 1e6,
             theta_bar=None, windows=None) -> SimResult:
    """Simulate one adaptive loop or a batch of loops of the same structure.

    Parameters
    ----------
    loops : AdaptiveLoop or sequence of AdaptiveLoop
    t_final, dt : float
        Horizon and fixed step in seconds; t_final/dt steps run (rounded when it is an
        integer to 1e-9, else its floor: :func:`step_count`). dt is checked
        against the fastest mode of the loop, and must divide the ``sample_period_s`` of a
        sampled controller (see the module docstring; a batch may mix sampling periods and
        continuous controllers).
    method : str
        ``"euler"`` (the spec's forward Euler, update order as its listing) or ``"rk4"``.
    record_points : int
        About how many samples the decimated trace keeps.
    divergence_bound : float
        A state beyond this magnitude (or non-finite) marks the scenario diverged.
    theta_bar : array_like, optional
        θ̄ of the controller-variation term δu = (θ̂ − θ̄)ᵀω; θ̂(0) by default.
    windows : sequence, optional
        One entry per loop: None, or (start, stop) step ranges whose θ̂ is kept at every
        step start (``SimResult.window_steps`` and ``window_theta``), beside the decimated
        trace; how frozen analysis locates a worst instant at the simulation's resolution.

    Every run also keeps the θ̂ of its largest excursion Σ (θ̂_i − θ̂_i(0))² over the
    parameters the frozen loop depends on (``AdaptiveLoop.frozen_parameters``), and when.
    """
    batch = [loops] if isinstance(loops, AdaptiveLoop) else list(loops)
    if not batch or not all(isinstance(loop, AdaptiveLoop) for loop in batch):
        raise invalid_type("loops", "an AdaptiveLoop or a non-empty sequence of them", loops)
    for name, value in (("t_final", t_final), ("dt", dt), ("divergence_bound", divergence_bound)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise invalid_value(name, "a finite number > 0", value)
    if dt > t_final:
        raise invalid_value("dt", f"a step no longer than t_final ({t_final:g} s)", dt)
    if method not in ("euler", "rk4"):
        raise invalid_value("method", "'euler' or 'rk4'", method)
    if not isinstance(record_points, int) or record_points < 1:
        raise invalid_value("record_points", "an integer >= 1", record_points)
    structure = _structure(batch[0])
    for i, loop in enumerate(batch[1:], start=1):
        if _structure(loop) != structure:
            raise invalid_value(f"loops[{i}]", "the structure of loops[0] (same orders, elements, "
                                "regressors, controller and error form)", "a different structure")
    for i, loop in enumerate(batch):
        check_step(loop, dt, method, f"loops[{i}]" if len(batch) > 1 else "dt")
    # N of each sampled controller (T_s = N·dt), 0 when continuous; a batch may mix them
    sampling = np.array([check_sample_period(loop, dt, f"loops[{i}].sample_period_s"
                                             if len(batch) > 1 else "sample_period_s")
                         for i, loop in enumerate(batch)], dtype=np.int64)

    first = batch[0]
    n, nm, q = first.plant.order, first.reference_model.order, first.parameter_count
    a_kinds, a_off, _, na = _chain_tables(first.actuator, 0)
    s_kinds, s_off, _, ns = _chain_tables(first.sensor, 0)
    steps = step_count(t_final, dt)
    for i, loop in enumerate(batch):
        check_fits_run(loop, steps * dt, f"loops[{i}]." if len(batch) > 1 else "")
    record_every = max(1, steps // record_points)
    rows = (steps + record_every - 1) // record_every

    def stack(fn):
        return np.ascontiguousarray(np.array([fn(loop) for loop in batch], dtype=float))

    if theta_bar is None:
        theta_bar_rows = stack(lambda loop: loop.theta0)
    else:
        theta_bar_rows = np.asarray(theta_bar, dtype=float)
        if theta_bar_rows.shape not in ((q,), (len(batch), q)) or not np.all(np.isfinite(theta_bar_rows)):
            raise invalid_value("theta_bar", f"{q} finite values (or one row of {q} per loop)",
                                theta_bar)
        # a writable C-ordered copy: a read-only view would compile a second kernel signature
        theta_bar_rows = np.array(np.broadcast_to(theta_bar_rows, (len(batch), q)), order="C")
    compiled_laws = [loop.law.compiled(q) for loop in batch]
    s0 = stack(lambda loop: np.concatenate([loop.x0, np.zeros(na + ns + nm), loop.theta0]))
    u_delays = np.array([_delay_steps(loop.actuator.delay_s, dt) for loop in batch], dtype=np.int64)
    y_delays = np.array([_delay_steps(loop.sensor.delay_s, dt) for loop in batch], dtype=np.int64)
    streams, group = _signal_streams(batch)
    block = _check_size(len(batch), steps, len(streams), rows, 2 + q + n + nm,
                        max(u_delays.max(), y_delays.max()))
    traces = np.full((len(batch), rows, 2 + q + n + nm), np.nan)
    metrics = np.zeros((len(batch), len(METRICS) + 3 * q + 1))
    weights = np.zeros((len(batch), q))
    for i, loop in enumerate(batch):
        weights[i, list(loop.frozen_parameters)] = 1.0
    ranges, window_steps = _windows(windows, len(batch), steps)
    window_traces = np.full((len(batch), max(max((w.size for w in window_steps), default=0), 1), q),
                            np.nan)
    ctrl_regressor = getattr(first.controller, "regressor", None)
    kernel = _kernels_for(first.plant.regressor.function,
                          ctrl_regressor.function if ctrl_regressor is not None else None)
    arguments = (
        s0, np.array([n, na, ns, nm, q], dtype=np.int64),
        stack(lambda loop: loop.plant.A),
        stack(lambda loop: loop.plant.B.ravel() * loop.plant.input_effectiveness),
        stack(lambda loop: loop.plant.B.ravel()), stack(lambda loop: loop.plant.C.ravel()),
        stack(lambda loop: loop.plant.theta_star).reshape(len(batch), -1),
        _codes(first.plant.regressor), stack(lambda loop: _linear_map(loop.plant.regressor, n)),
        _codes(ctrl_regressor) if ctrl_regressor is not None else np.zeros(0, dtype=np.int64),
        stack(lambda loop: _linear_map(loop.controller.regressor, n)) if ctrl_regressor is not None
        else np.zeros((len(batch), 0, n)),
        a_kinds, a_off, stack(lambda loop: _chain_tables(loop.actuator, 0)[2]).reshape(len(batch), -1, _MAX_ELEMENT_PARAMS),
        s_kinds, s_off, stack(lambda loop: _chain_tables(loop.sensor, 0)[2]).reshape(len(batch), -1, _MAX_ELEMENT_PARAMS),
        stack(lambda loop: loop.reference_model.A), stack(lambda loop: loop.reference_model.B.ravel()),
        stack(lambda loop: loop.reference_model.C.ravel()),
        np.array([c[0] for c in compiled_laws]), stack(lambda loop: loop.law.gamma_matrix(q)),
        stack(lambda loop: loop.lyapunov_pb() if loop.law.error == "lyapunov" else np.zeros(n)),
        stack(lambda loop: loop.actuator.u_max), 0 if first.controller.kind == "state" else 1,
        first.law.error == "lyapunov")
    settings = (group, float(dt), steps, method == "rk4", sampling, u_delays, y_delays,
                stack(lambda loop: loop.actuator.rate_limit),
                np.array([c[1] for c in compiled_laws]), np.array([c[2] for c in compiled_laws]),
                theta_bar_rows, float(divergence_bound), record_every, traces, metrics, weights,
                ranges, window_traces)
    state = s0.copy()
    u_buffers = np.zeros((len(batch), max(int(u_delays.max()), 1)))
    y_buffers = np.zeros((len(batch), max(int(y_delays.max()), 1)))
    carry = np.zeros((len(batch), CARRY_SIZE))
    carry[:, _CARRY_DIVERGED] = np.nan
    diverged = np.full(len(batch), np.nan)
    for start in range(0, steps, block):
        stop = min(steps, start + block)
        signals = _signal_block(streams, dt, start, stop)
        run_in_parts(kernel, len(batch), *arguments, signals, *settings, start, stop, state,
                     u_buffers, y_buffers, carry, diverged)
        if not np.isnan(diverged).any():
            break  # every scenario diverged: nothing left to step
    k = len(METRICS)
    return SimResult(
        t=np.arange(rows) * record_every * dt, error_norm=traces[:, :, 0], control=traces[:, :, 1],
        theta_hat=traces[:, :, 2:2 + q], x=traces[:, :, 2 + q:2 + q + n],
        x_m=traces[:, :, 2 + q + n:], metrics={name: metrics[:, i] for i, name in enumerate(METRICS)},
        theta_max_abs=metrics[:, k:k + q], theta_final=metrics[:, k + q:k + 2 * q],
        status=np.where(np.isnan(diverged), "ok", "diverged"), diverged_at_s=diverged,
        parameter_names=first.parameter_names, dt=float(dt), method=method,
        excursion_theta=metrics[:, k + 2 * q:k + 3 * q], excursion_at_s=metrics[:, k + 3 * q] * dt,
        window_steps=window_steps,
        window_theta=tuple(window_traces[i, :w.size] for i, w in enumerate(window_steps)),
        steps=steps, record_points=record_points, divergence_bound=float(divergence_bound),
        theta_bar=theta_bar_rows)


def _windows(windows, size: int, steps: int):
    """The kernel's (size, W, 2) step ranges (sorted, merged, clipped to the run; rows of −1
    pad) and, per scenario, the steps they record."""
    if windows is None:
        windows = [None] * size
    windows = list(windows)
    if len(windows) != size:
        raise invalid_value("windows", f"one entry per loop ({size})", f"{len(windows)} entries")
    merged = []
    for entry in windows:
        spans = []
        if entry is not None:
            pairs = np.asarray(entry, dtype=np.int64).reshape(-1, 2)
            for start, stop in sorted(pairs.tolist()):
                start, stop = max(0, start), min(steps, stop)
                if stop <= start:
                    continue
                if spans and start <= spans[-1][1]:
                    spans[-1][1] = max(spans[-1][1], stop)
                else:
                    spans.append([start, stop])
        merged.append(spans)
    width = max(1, max(len(spans) for spans in merged))
    ranges = np.full((size, width, 2), -1, dtype=np.int64)
    recorded = []
    for i, spans in enumerate(merged):
        if spans:
            ranges[i, :len(spans)] = spans
        recorded.append(np.concatenate([np.arange(a, b) for a, b in spans]) if spans
                        else np.zeros(0, dtype=np.int64))
    return ranges, tuple(recorded)


def _delay_steps(seconds: float, dt: float) -> int:
    return int(round(seconds / dt))


def check_sample_period(loop: AdaptiveLoop, dt: float, name: str = "sample_period_s") -> int:
    """N = T_s/dt of a sampled controller (0 for a continuous one), refusing a T_s that is
    not an integer multiple of dt (to 1e-9 relative) with a message naming ``name`` and the
    nearest valid sampling periods."""
    period = loop.sample_period_s
    if period is None:
        return 0
    ratio = period / dt
    steps = int(round(ratio))
    if steps >= 1 and abs(period - steps * dt) <= 1e-9 * period:
        return steps
    nearest = sorted({max(1, math.floor(ratio)), max(1, math.ceil(ratio))})
    listing = " or ".join(f"{k * dt:.12g} s" for k in nearest)
    raise invalid_value(name, f"an integer multiple of dt = {dt:g} s (nearest: {listing})", period)


def _signal_streams(batch):
    """One stream of the four signals per distinct set in the batch, and each loop's set."""
    streams, keys, group = [], {}, []
    for loop in batch:
        key = (loop.reference, loop.input_disturbance, loop.output_disturbance, loop.noise)
        index = keys.setdefault(key, len(keys))
        if index == len(streams):
            streams.append([signal.stream() for signal in key])
        group.append(index)
    return streams, np.array(group, dtype=np.int64)


def _signal_block(streams, dt: float, start: int, stop: int) -> np.ndarray:
    """The signals on the half-step grid of steps ``start`` to ``stop`` (both ends)."""
    t = np.arange(2 * start, 2 * stop + 1) * (0.5 * dt)
    t[::2] = np.arange(start, stop + 1) * dt  # the step times exactly as step·dt
    return np.ascontiguousarray(np.array(
        [np.column_stack([stream.next(t) for stream in key]) for key in streams]))


def step_count(t_final: float, dt: float) -> int:
    """The steps of a run: t_final/dt, rounded when it is an integer to 1e-9 (0.7/0.1 is 7,
    not the 6 of int(0.7/0.1) = int(6.9999...)), else its floor."""
    ratio = t_final / dt
    nearest = round(ratio)
    return int(nearest) if abs(ratio - nearest) <= 1e-9 * max(1.0, ratio) else math.floor(ratio)


#: The most steps × scenarios one call of :func:`simulate` takes (a sweep's limit is per
#: chunk): about three hours of the general engine on two cores. Longer work is refused.
MAX_STEP_SCENARIOS = 10 ** 11
#: The most memory one call may allocate for its traces, delay buffers and signal blocks.
MEMORY_LIMIT_BYTES = 4 * 2 ** 30
_SIGNAL_BLOCK_BYTES = 2 ** 25  # signals in blocks of at most 32 MiB (bounded memory)


def _check_size(size: int, steps: int, signal_sets: int, rows: int, columns: int,
                delay_steps: int) -> int:
    """Refuse a run too long or too large to do; return the steps per signal block."""
    if size * steps > MAX_STEP_SCENARIOS:
        raise invalid_value("t_final", f"at most {MAX_STEP_SCENARIOS:.0e} steps × scenarios in "
                            "one run (about three hours of computing); shorten the horizon, "
                            "lengthen dt or split the batch", f"{steps:,} steps × {size} "
                            f"scenario(s)")
    block = int(min(steps, max(256, _SIGNAL_BLOCK_BYTES // (signal_sets * 2 * 4 * 8))))
    memory = 8 * (size * rows * columns + 2 * size * delay_steps
                  + signal_sets * (2 * block + 1) * 4)
    if memory > MEMORY_LIMIT_BYTES:
        raise invalid_value("record_points", f"a run that fits in {MEMORY_LIMIT_BYTES / 2 ** 30:g}"
                            " GiB (the traces hold scenarios × record points, a delay buffers "
                            "its steps); record fewer points, shorten the delay or split the "
                            "batch", f"{memory / 2 ** 30:.3g} GiB")
    return block


def _modes(loop: AdaptiveLoop) -> np.ndarray:
    """Eigenvalues of the loop's linear parts: plant, reference model, unmodeled elements."""
    modes = [np.linalg.eigvals(loop.plant.A), np.linalg.eigvals(loop.reference_model.A)]
    for element in loop.actuator.dynamics + loop.sensor.dynamics:
        if isinstance(element, FirstOrderLag):
            modes.append(np.array([-1.0 / element.tau]))
        elif isinstance(element, SecondOrderMode):
            modes.append(np.roots([1.0, 2.0 * element.zeta * element.wn, element.wn ** 2]))
        elif isinstance(element, StateSpaceDynamics):
            modes.append(np.linalg.eigvals(element.A))
    return np.concatenate(modes)


def check_fits_run(loop: AdaptiveLoop, t_final: float, prefix: str = "") -> None:
    """Refuse a sampling period or a transport delay longer than the run: the controller
    would never sample, or the input never arrive (and the delay's buffer would be the
    delay's steps, however long)."""
    for name, seconds in (("controller.sample_period_s", loop.sample_period_s),
                          ("actuator delay (s)", loop.actuator.delay_s),
                          ("sensor delay (s)", loop.sensor.delay_s)):
        if seconds is not None and seconds > t_final:
            raise invalid_value(prefix + name, f"at most the run's length (t_final = "
                                f"{t_final:g} s)", seconds)


def check_step(loop: AdaptiveLoop, dt: float, method: str, name: str) -> None:
    """Refuse a step that cannot follow the loop's fastest modes.

    Forward Euler keeps a stable mode λ stable only if |1 + λdt| < 1, i.e. dt < 2|Re λ|/|λ|²;
    raclab asks for half of that (1/|λ| for a real mode). A mode that is not stable (the
    plant's, before adaptation) only needs dt <= 1/|λ|. RK4: dt <= 2.5/|λ|, inside its
    stability region (2.78/|λ| on the real axis).

    The check is the same for a sampled controller: dt is the step of the plant, unmodeled
    dynamics and reference model, which are integrated at dt whatever T_s (the discrete
    closed loop's own stability is the loop's property, reported by the run, not refused).
    """
    modes = _modes(loop)
    modes = modes[np.abs(modes) > 0]
    if modes.size == 0:
        return
    size = np.abs(modes)
    if method == "euler":
        limits = np.where(modes.real < 0, -modes.real / size ** 2, 1.0 / size)
    else:
        limits = 2.5 / size
    worst = int(np.argmin(limits))
    if dt > limits[worst]:
        raise invalid_value(name, f"a step of at most {limits[worst]:.3g} s for {method} (mode "
                            f"{modes[worst]:.4g} rad/s)", dt)
