"""An independent reference for raclab's simulation engine: the loop equations as the docs
write them (``raclab.loops``, ``raclab.laws``, ``raclab.simulate``), stepped in plain numpy,
one loop at a time, with no code shared with the generated kernels.

    plant       x' = A x + B(Λ(u_a + Θ*ᵀφ(x)) + d_in) + B_c r,   y = C x
    actuator    u_a,j = G_a,j(s)·e^{−sτ_j}·sat_j(rate_limit_j(u_j))
    sensor      ỹ = G_s(s)·e^{−sτ_s}·y + d_out + n     (single input, output feedback)
                x̃_i = G_s,i(s)·x_i (or ỹ_k of the outputs on an observer)
    reference   x_m' = A_m x_m + B_m r   (on an observer: x̂' = A_m x̂ + B_m r + L(ỹ − C x̂))
    control     u_j = θ̂_jᵀω, ω = [−x̃, r, −φ(x̃)] (state), [r, ỹ] (output), [−x̂, r, −φ(x̂)]
    law         θ̂_j' = −Γ_j ω ε_j·[|ε_j| > dead zone]/(1 + κωᵀω) − σθ̂_j (or −σΓ_jθ̂_j)
                       − σ_s(‖θ̂_j‖)Γ_jθ̂_j − ν|ε_j|Γ_jθ̂_j, then the norm ball's smooth
                       projection, then each entry clipped to ±max_rate; the box after the
                       update. ε = (P B sgn Λ)ᵀe (state error),
                       ε = e (output error), ε = E(ỹ − C x̂) (observer).

Each step: the signals at t_k; the rates of every state from the step's start (RK4: four
stages, the signals at the half step, the delay buffers held over the step); the update;
the box. A delay of τ is round(τ/dt) steps of a buffer of the limited command (or of y),
zero before. A sampled controller (period N·dt) forms u, ω and θ̂' at the steps k·N and
holds them; θ̂ moves by N·dt·θ̂' at the sample's last step. Metrics at each step's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from raclab.laws import (BoxProjection, DeadZone, EModification, NormBallProjection,
                         Normalization, RateLimit, SigmaModification, SwitchingSigma)
from raclab.loops import (AdaptiveLoop, FirstOrderLag, SecondOrderMode, StateSpaceDynamics,
                          TransportDelay)


class Chain:
    """Elements in series, each its own (A, B, C, D) from its transfer function."""

    def __init__(self, elements, dt: float):
        self.blocks = []
        for e in elements:
            if isinstance(e, FirstOrderLag):  # 1/(1 + τs)
                self.blocks.append((np.array([[-1 / e.tau]]), np.array([1 / e.tau]),
                                    np.array([1.0]), 0.0))
            elif isinstance(e, SecondOrderMode):  # ω²/(s² + 2ζωs + ω²): (z, z')
                w = e.wn
                self.blocks.append((np.array([[0.0, 1.0], [-w * w, -2 * e.zeta * w]]),
                                    np.array([0.0, w * w]), np.array([1.0, 0.0]), 0.0))
            elif isinstance(e, StateSpaceDynamics):
                self.blocks.append((e.A, e.B.ravel(), e.C.ravel(), e.D))
        self.size = sum(len(b[1]) for b in self.blocks)
        self.delay = round(sum(e.seconds for e in elements if isinstance(e, TransportDelay)) / dt)

    def rates(self, z, signal):
        """(z', the chain's output) for input ``signal``."""
        dz, at = np.empty(self.size), 0
        for A, B, C, D in self.blocks:
            k = len(B)
            zb = z[at:at + k]
            dz[at:at + k] = A @ zb + B * signal
            signal = C @ zb + D * signal
            at += k
        return dz, signal


@dataclass
class Reference:
    """Every step's values at its start (x, x_m, θ̂, u, ‖e‖), and the run's end."""

    x: np.ndarray
    x_m: np.ndarray
    theta: np.ndarray
    u: np.ndarray
    error_norm: np.ndarray
    theta_final: np.ndarray
    theta_max: np.ndarray
    theta_min: np.ndarray
    metrics: dict
    status: str
    diverged_at_s: float


class _Loop:
    """The equations of one loop, whichever class states them."""

    def __init__(self, loop, dt):
        law = loop.law
        self.single = isinstance(loop, AdaptiveLoop)
        plant, model = loop.plant, loop.reference_model
        self.A, self.Am = plant.A, model.A
        n = self.n = plant.order
        if self.single:
            self.kind = loop.controller.kind  # "state" or "output"
            self.B = plant.B.reshape(n, 1)
            self.lam = np.array([plant.input_effectiveness])
            self.theta_star = np.array(plant.theta_star).reshape(-1, 1)
            self.Bc = np.zeros((n, 1))
            self.Bm = model.B.reshape(-1, 1)
            self.C, self.Cm = plant.C.ravel(), model.C.ravel()
            self.phi_plant = plant.regressor
            self.phi_ctrl = loop.controller.regressor if self.kind == "state" else None
            self.refs = [loop.reference]
            self.d_in = [loop.input_disturbance]
            self.d_out, self.noise = loop.output_disturbance, loop.noise
            self.actuators = [loop.actuator]
            self.sensors = [Chain(loop.sensor.dynamics, dt)] if self.kind == "output" else []
            self.period = loop.sample_period_s
        else:
            self.kind = "observer" if loop.observer is not None else "state"
            self.B = plant.B
            self.lam = np.asarray(plant.input_effectiveness, dtype=float)
            self.theta_star = (np.zeros((0, plant.inputs)) if plant.theta_star is None
                               else np.asarray(plant.theta_star).reshape(-1, plant.inputs))
            self.Bm = model.B
            self.Bc = (np.zeros(self.Bm.shape) if plant.command_input is None
                       else plant.command_input)
            self.C = plant.C
            self.phi_plant, self.phi_ctrl = plant.regressor, loop.regressor
            self.refs, self.d_in = list(loop.references), list(loop.input_disturbances)
            self.d_out = self.noise = None
            self.actuators = list(loop.actuators)
            self.sensors = [Chain(s.dynamics, dt) for s in loop.sensors]
            self.period = None
        self.m = self.B.shape[1]
        self.chains = [Chain(a.dynamics, dt) for a in self.actuators]
        self.u_max = np.array([a.u_max for a in self.actuators])
        self.slew = np.array([a.rate_limit for a in self.actuators])
        if self.kind == "observer":
            self.L, self.E = loop.observer.gain, loop.observer.error_gain
        elif law.error == "lyapunov":
            Q = np.eye(n) if law.Q is None else law.Q
            P = solve_continuous_lyapunov(self.Am.T, -Q)
            self.PB = P @ self.B * np.sign(self.lam)  # ε = (P B sgn Λ)ᵀe
        self.lyapunov = law.error == "lyapunov"
        q = len(loop.theta0)
        self.w = q // self.m
        self.gammas = law.column_gammas(self.w, self.m)
        self.law = law
        lower, upper = (law.modification(BoxProjection).bounds(q)
                        if law.modification(BoxProjection) else (np.full(q, -np.inf),
                                                                 np.full(q, np.inf)))
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.theta0, self.x0 = np.array(loop.theta0), np.array(loop.x0)
        self.sizes = [n, sum(c.size for c in self.chains), sum(s.size for s in self.sensors),
                      self.Am.shape[0], q]

    # -- the law of one column ---------------------------------------------------------------
    def column_rate(self, theta, omega, eps, gamma):
        law = self.law
        dead = law.modification(DeadZone)
        norm = law.modification(Normalization)
        active = dead is None or abs(eps) > dead.width
        scale = 1.0 / (1.0 + norm.kappa * (omega @ omega)) if norm else 1.0
        rate = -(gamma @ omega) * eps * scale if active else np.zeros_like(theta)
        if (mod := law.modification(SigmaModification)) is not None:
            rate = rate - mod.sigma * (gamma @ theta if mod.convention == "gamma_scaled" else theta)
        if (mod := law.modification(SwitchingSigma)) is not None:
            size = np.linalg.norm(theta)
            sigma_s = (0.0 if size <= mod.M0 else mod.sigma0 * (size / mod.M0 - 1.0)
                       if size <= 2 * mod.M0 else mod.sigma0)
            rate = rate - sigma_s * (gamma @ theta)
        if (mod := law.modification(EModification)) is not None:
            rate = rate - mod.nu * abs(eps) * (gamma @ theta)
        if (ball := law.modification(NormBallProjection)) is not None:
            top2, tol = ball.theta_max ** 2, ball.tolerance
            f = ((1 + tol) * (theta @ theta) - top2) / (tol * top2)
            g = 2 * (1 + tol) * theta / (tol * top2)
            if f > 0 and g @ rate > 0:
                rate = rate - f * g * (g @ rate) / (g @ g)
        if (mod := law.modification(RateLimit)) is not None:
            rate = np.clip(rate, -mod.max_rate, mod.max_rate)
        return rate

    # -- the rates at one instant ------------------------------------------------------------
    def split(self, s):
        parts, at = [], 0
        for size in self.sizes:
            parts.append(s[at:at + size])
            at += size
        return parts

    def rates(self, s, sig, u_in, y_in, top, bottom, hold):
        """The rates of the packed state; ``hold``: the held (u, ω, θ̂') of a sampled
        controller between samples (None: the controller acts now). Also the instant's
        u, its unlimited command, ‖e‖², y, ω and θ̂'."""
        x, za, zs, xm, theta = self.split(s)
        r, d_in, d_out, noise = sig
        n, m = self.n, self.m
        y = None
        dzs = np.empty(len(zs))
        at = 0
        if self.kind == "state":
            measured = np.empty(n)
            for i in range(n):
                if self.sensors:
                    chain = self.sensors[i]
                    dzs[at:at + chain.size], measured[i] = chain.rates(zs[at:at + chain.size], x[i])
                    at += chain.size
                else:
                    measured[i] = x[i]
            e = measured - xm
            eps = self.PB.T @ e if self.lyapunov else e
            omega = np.concatenate([-measured, r, -self.phi_ctrl(measured)])
            dxm = self.Am @ xm + self.Bm @ r
        elif self.kind == "output":
            y = self.C @ x
            chain = self.sensors[0]
            sensed_input = y_in if chain.delay else y
            dzs[:], sensed = chain.rates(zs, sensed_input)
            measured = sensed + d_out + noise
            e = np.array([measured - self.Cm @ xm])
            eps = e
            omega = np.concatenate([r, [measured]])
            dxm = self.Am @ xm + self.Bm @ r
        else:  # an observer of p outputs
            outputs = self.C @ x
            measured = np.empty(len(outputs))
            for k, chain in enumerate(self.sensors):
                dzs[at:at + chain.size], measured[k] = chain.rates(zs[at:at + chain.size], outputs[k])
                at += chain.size
            e = measured - self.C @ xm
            eps = self.E @ e
            omega = np.concatenate([-xm, r, -self.phi_ctrl(xm)])
            dxm = self.Am @ xm + self.Bm @ r + self.L @ e
        err_sq = float(e @ e)
        columns = theta.reshape(m, self.w)
        if hold is None:
            command = columns @ omega
            u = np.minimum(np.maximum(command, bottom), top)
            dtheta = np.concatenate([self.column_rate(columns[j], omega, eps[j], self.gammas[j])
                                     for j in range(m)])
        else:
            u, command, omega, dtheta = hold
        dza = np.empty(len(za))
        applied = np.empty(m)
        at = 0
        for j, chain in enumerate(self.chains):
            into = u_in[j] if chain.delay else u[j]
            dza[at:at + chain.size], applied[j] = chain.rates(za[at:at + chain.size], into)
            at += chain.size
        dx = (self.A @ x + self.B @ (self.lam * (applied + self.theta_star.T @ self.phi_plant(x))
                                     + d_in) + self.Bc @ r)
        rates = np.concatenate([dx, dza, dzs, dxm, dtheta])
        return rates, u, command, err_sq, y, omega, dtheta


def _signals(loop_eq, t):
    """The signals on a time grid: r (k, T), d_in (m, T), d_out (T), noise (T)."""
    r = np.array([s.sample(t) for s in loop_eq.refs])
    d_in = np.array([s.sample(t) for s in loop_eq.d_in])
    zero = np.zeros_like(t)
    d_out = loop_eq.d_out.sample(t) if loop_eq.d_out is not None else zero
    noise = loop_eq.noise.sample(t) if loop_eq.noise is not None else zero
    return r, d_in, d_out, noise


def reference_run(loop, *, t_final: float, dt: float, method: str = "euler",
                  bound: float = 1e6, theta_bar=None) -> Reference:
    """Step ``loop`` for round(t_final/dt) steps of ``dt`` (Euler or RK4)."""
    eq = _Loop(loop, dt)
    m, q = eq.m, eq.sizes[-1]
    steps = round(t_final / dt)
    rk4 = method == "rk4"
    grid = np.arange(2 * steps + 1) * (0.5 * dt) if rk4 else np.arange(steps + 1) * dt
    if rk4:
        grid[::2] = np.arange(steps + 1) * dt
    r, d_in, d_out, noise = _signals(eq, grid)
    at = (lambda i: (r[:, i], d_in[:, i], d_out[i], noise[i]))
    theta_bar = eq.theta0 if theta_bar is None else np.asarray(theta_bar, float)
    sample = 1 if eq.period is None else round(eq.period / dt)
    period = dt * sample
    s = np.concatenate([eq.x0, np.zeros(sum(eq.sizes[1:4])), eq.theta0])
    u_buffer = [[] for _ in range(m)]
    y_buffer = []
    u_prev = np.zeros(m)
    hold = None
    trace = {key: [] for key in ("x", "x_m", "theta", "u", "error_norm")}
    theta_max, theta_min = eq.theta0.copy(), eq.theta0.copy()
    sums = dict(err=0.0, u=0.0, rate=0.0, du=0.0)
    peaks = dict(err=0.0, u=0.0, rate=0.0, du=0.0)
    saturated = 0
    status, diverged_at, done = "ok", math.nan, 0
    for k in range(steps):
        i = 2 * k if rk4 else k
        u_in = [buffer[k - c.delay] if c.delay and k >= c.delay else 0.0
                for buffer, c in zip(u_buffer, eq.chains)]
        y_in = (y_buffer[k - eq.sensors[0].delay] if eq.kind == "output" and eq.sensors[0].delay
                and k >= eq.sensors[0].delay else 0.0)
        reach = eq.slew * period
        top = np.minimum(eq.u_max, u_prev + reach)
        bottom = np.maximum(-eq.u_max, u_prev - reach)
        control_now = k % sample == 0
        if eq.period is not None and control_now:
            hold = None
        rates0, u, command, err_sq, y, omega, dtheta = eq.rates(s, at(i), u_in, y_in, top, bottom, hold)
        if eq.period is not None:
            hold = (u, command, omega, dtheta)
        u_prev = u
        for j in range(m):
            u_buffer[j].append(u[j])
        y_buffer.append(y)
        x, _, _, xm, theta = eq.split(s)
        trace["x"].append(x.copy()), trace["x_m"].append(xm.copy())
        trace["theta"].append(theta.copy()), trace["u"].append(u.copy())
        trace["error_norm"].append(math.sqrt(err_sq))
        # metrics at the step's start
        du_channels = ((theta - theta_bar).reshape(m, eq.w) @ omega)
        du = du_channels[0] if m == 1 else np.linalg.norm(du_channels)
        for key, value in (("err", err_sq), ("u", float(u @ u)), ("rate", float(dtheta @ dtheta)),
                           ("du", du * du)):
            sums[key] += value * dt
        peaks["err"] = max(peaks["err"], err_sq)
        peaks["u"] = max(peaks["u"], np.abs(u).max())
        peaks["rate"] = max(peaks["rate"], float(dtheta @ dtheta))
        peaks["du"] = max(peaks["du"], abs(du))
        saturated += bool(np.any(np.abs(command) > eq.u_max))
        # the update
        moves_theta = eq.period is None
        if rk4:
            stages = [rates0]
            for weight, j in ((0.5, i + 1), (0.5, i + 1), (1.0, i + 2)):
                trial = s + weight * dt * stages[-1]
                if not moves_theta:
                    trial[-q:] = s[-q:]
                stages.append(eq.rates(trial, at(j), u_in, y_in, top, bottom, hold)[0])
            k1, k2, k3, k4 = stages
            new = s + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        else:
            new = s + dt * rates0
        theta = s[-q:]
        if moves_theta:
            moved, clip = new[-q:], True
        else:
            last = (k % sample) + 1 >= sample
            moved, clip = (theta + period * hold[3], True) if last else (theta, False)
        if clip:
            moved = np.maximum(np.minimum(moved, eq.upper), eq.lower)
        new[-q:] = moved
        s = new
        theta_max, theta_min = np.maximum(theta_max, s[-q:]), np.minimum(theta_min, s[-q:])
        done = k + 1
        if not np.all(np.abs(s) <= bound):
            status, diverged_at = "diverged", done * dt
            break
    duration = done * dt
    metrics = dict(
        rms_error=math.sqrt(sums["err"] / duration), max_error=math.sqrt(peaks["err"]),
        rms_control=math.sqrt(sums["u"] / duration), max_abs_control=peaks["u"],
        saturated_fraction=saturated / done,
        parameter_rate_rms=math.sqrt(sums["rate"] / duration),
        parameter_rate_max=math.sqrt(peaks["rate"]),
        delta_u_rms=math.sqrt(sums["du"] / duration), delta_u_max=peaks["du"])
    return Reference(**{key: np.array(v) for key, v in trace.items()},
                     theta_final=s[-q:].copy(), theta_max=theta_max, theta_min=theta_min,
                     metrics=metrics, status=status, diverged_at_s=diverged_at)
