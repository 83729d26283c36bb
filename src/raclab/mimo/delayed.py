"""Frozen analysis of a MIMO loop with a transport delay on each plant input channel:

    L(s) = K·P(s)·D(s) at the plant input, P(s)·D(s)·K at its output, D = diag(e^{-sτ_j}),

P strictly proper (n states, m inputs, p outputs), K a static m×p gain, u = −K y: the frozen
loop of a multi-input adaptive loop whose actuators have delays. Such a loop is not
rational, so the state-space methods of the rational loop (closed-loop eigenvalues, the
Hamiltonian peaks, transfer functions per channel) do not apply. What does:

* **Stability** by the argument principle on the characteristic function
  f(s) = det(sI − A + B·D(s)·K·C), which is entire (no pole to go around). Its roots in the
  closed right half-plane lie in |s| < R = 2(‖A‖ + ‖B‖·‖KC‖), since |e^{-sτ}| <= 1 there; on
  the arc |s| = R, f = sᴺ·det(I − M(s)/s) with every eigenvalue of I − M/s in the disc
  |z − 1| <= 1/2, so the arc turns f by Nπ plus a known, continuous angle. On the axis,
  arg f(jω) is followed over [0, R] on a grid that resolves the delays' turn (steps of at
  most 5°/τ_max) and the poles of P, each step halved until arg f turns by at most 45°
  on it. The count of roots must come out a whole number; a step that cannot be resolved
  (a root on the axis) or a count that is not whole makes the loop not stable.
* **The figures of the frequency response** — σ_max of S and T, the μ bounds of the
  multiloop disk margin, each channel's loop with the others closed
  (L_c = L_cc − L_cr(I + L_rr)⁻¹L_rc), σ_max(T0·W) of the small-gain index — on one grid
  per loop: 0, log-spaced points from three decades below the slowest pole to ω_ℓ, steps
  of at most 2°/τ_max up to ω_ℓ, each pole's |Im λ| and |λ| and |Im λ| ± |Re λ|/2, and ∞.
  ω_ℓ is the last frequency where σ_max(P(jω))·‖K‖ reaches ℓ = 1e-3 (the Hamiltonian of P,
  exactly; for ρ, where σ_max(T0) reaches ℓ/sup‖W‖, with the delays' steps only where
  σ_max(T0·G) >= ℓ). Beyond it ‖L‖ < ℓ, so no channel crosses |L_c| = 1 and each figure is
  bounded by ‖L‖ alone: ‖S‖ <= 1 + b, ‖T‖ <= b, μ(S + (σ−1)/2·I) <= (1 + σ)/2 + b and
  |L_c| <= b, b = ℓ/(1 − ℓ). Each peak is refined by golden-section search between the
  neighbours of its best grid point and is reported as at least that bound (at ω = inf when
  the bound is larger: never optimistic); each channel's gain and phase crossovers are
  bracketed by sign changes on the grid and bisected to the last bit, and its upper gain
  margin is at most 1/b (60 dB) when no crossover in the band limits it.

The figures are exact at the frequencies searched; a resonance narrower than a grid step
is found only if the grid sees it, as in the rational loop's disk-margin search. The cost
grows with the band and the delay (ω_ℓ·τ_max/2° points): about 10 ms a loop for a loop
that rolls off as 1/ω² past its actuators, 50 ms for one that rolls off as 1/ω (the
spinning satellite, ω_ℓ = 12,000 rad/s). With every delay 0 the figures are the rational
loop's to that search's accuracy, and with one delayed channel the delayed SISO engine's of
that channel (the tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import matrix_balance

from .._format import PlainFields
from .._values import ValueEquality
from ..errors import invalid_value
from ._interconnect import checked_pair, checked_side, plant_and_controller, series
from ._mu import frequency_maximum, mu_lower_bounds, mu_upper_bounds
from .disk import MultiloopDiskMargin, _result
from .hinf import SingularValuePeak, _imaginary_eigenvalues, singular_value_peaks
from .loop_at_a_time import ChannelFigures
from .stability import AXIS_TOLERANCE, stability_of
from .statespace import StateSpace, StateSpaceStack, run_maxima

__all__ = ["DelayedChannelMargins", "DelayedLoopAtATime", "DelayedMimoMargins",
           "delayed_channel_responses", "delayed_mimo_margins", "delayed_mimo_margins_of",
           "delayed_sensitivity_response", "delayed_small_gain_indices"]

_LEVEL = 1e-3                    # ‖L‖ (σ_max(T0·W) for ρ) beyond the band searched
_BEYOND = _LEVEL / (1.0 - _LEVEL)  # then ‖T‖, |L_c| <= this and ‖S‖ <= 1 + this
_STABILITY_TURN = math.radians(5.0)
_FIGURE_TURN = math.radians(2.0)
_LOG_POINTS = 400
_MAX_POINTS = 2_000_000          # per loop: beyond it the delay is too long for its dynamics
_MAX_HALVINGS = 60


@dataclass(frozen=True, eq=False)
class DelayedChannelMargins(PlainFields, ValueEquality):
    """One channel of a delayed loop broken alone, the others closed (the fields and
    conventions of :class:`raclab.margins.LoopMargins` that a frozen trajectory reads).

    Attributes
    ----------
    gain_crossovers_rad_s, phase_margins_deg : numpy.ndarray
        Every ω > 0 with |L_c(jω)| = 1 on the grid's band, and 180° + ∠L_c there, wrapped
        to [−180°, 180°).
    phase_crossovers_rad_s, gain_margins : numpy.ndarray
        Every ω >= 0 where L_c(jω) is on the negative real axis with |L_c| >= 1e-6, and
        1/|L_c| there.
    phase_margin_deg, phase_margin_frequency_rad_s : float
        The phase margin of smallest magnitude (inf without a gain crossover), and where
        (NaN without one).
    phase_reserve_deg : float
        min |PM_i| (0 when the loop is not stable).
    gain_margin, gain_margin_lower : float
        The smallest factor > 1 and the largest < 1 at a phase crossover (inf, 0: none).
    gain_reserve_up_db, gain_reserve_down_db, gain_reserve_db : float
        20·log10 of them, >= 0, and the smaller (0 when the loop is not stable).
    delay_margin_s, delay_margin_frequency_rad_s : float
        min (PM_i mod 360°)/ω_i: the extra delay on this channel that destabilizes (0 when
        the loop is not stable), and where.
    closed_loop_stable : bool
        The whole loop's stability.
    """

    gain_crossovers_rad_s: np.ndarray
    phase_margins_deg: np.ndarray
    phase_crossovers_rad_s: np.ndarray
    gain_margins: np.ndarray
    phase_margin_deg: float
    phase_margin_frequency_rad_s: float
    phase_reserve_deg: float
    gain_margin: float
    gain_margin_lower: float
    gain_reserve_up_db: float
    gain_reserve_down_db: float
    gain_reserve_db: float
    delay_margin_s: float
    delay_margin_frequency_rad_s: float
    closed_loop_stable: bool


@dataclass(frozen=True, eq=False)
class DelayedLoopAtATime(ChannelFigures, PlainFields, ValueEquality):
    """One :class:`DelayedChannelMargins` per channel, the others closed.

    Attributes
    ----------
    at : str
        "input" or "output".
    channels : tuple of DelayedChannelMargins
    """

    at: str
    channels: tuple


@dataclass(frozen=True, eq=False)
class DelayedMimoMargins(PlainFields, ValueEquality):
    """The frozen figures of a delayed MIMO loop at one break point (module docstring).

    Attributes
    ----------
    at : str
        "input" or "output".
    input_delays_s : tuple of float
        τ_j of each plant input.
    closed_loop_stable : bool
        No root of the characteristic function in the closed right half-plane.
    unstable_roots : int
        Its roots in the open right half-plane (−1: a root on the axis, or a count the
        sampling could not make whole).
    sensitivity, complementary_sensitivity : SingularValuePeak
        sup σ_max of S and T (``relative_tolerance`` NaN: a grid search, not the
        Hamiltonian test).
    disk_margin : MultiloopDiskMargin
        The multiloop disk margin (both μ bounds at the worst frequency found).
    loops : DelayedLoopAtATime
        Each channel broken alone.
    """

    at: str
    input_delays_s: tuple
    closed_loop_stable: bool
    unstable_roots: int
    sensitivity: SingularValuePeak
    complementary_sensitivity: SingularValuePeak
    disk_margin: MultiloopDiskMargin
    loops: DelayedLoopAtATime


def delayed_mimo_margins(P, K, input_delays_s, *, at: str = "input",
                         skew: float = 0.0) -> DelayedMimoMargins:
    """Stability and the frozen figures of the loop u = −K y, y = P·D(s)·u, D the input
    delays (module docstring for the method).

    Parameters
    ----------
    P : StateSpace or anything :func:`as_state_space` accepts
        The plant without its delays, p × m, strictly proper.
    K : array_like or StateSpace
        The static gain, m × p (a StateSpace without states).
    input_delays_s : sequence of float
        τ_j >= 0 of each of the m plant inputs.
    at : {"input", "output"}, optional
        Where the loop is broken.
    skew : float, optional
        Of the multiloop disk margin.

    Returns
    -------
    DelayedMimoMargins

    Raises
    ------
    InvalidValueError
        Sizes that do not close a loop, a K with states or a P that is not strictly proper,
        delays of the wrong number or sign, an unknown ``at``, or a delay too long for the
        loop's dynamics to sample.
    """
    return delayed_mimo_margins_of([(P, K)], [input_delays_s], at=at, skew=skew)[0]


def delayed_mimo_margins_of(loops, delays, *, at: str = "input", skew: float = 0.0,
                            figures=("peaks", "disk", "channels")) -> list[DelayedMimoMargins]:
    """:func:`delayed_mimo_margins` of every (P, K) pair of ``loops`` with its delays.

    Parameters
    ----------
    loops : iterable of pairs
        One (plant, gain) pair per loop.
    delays : iterable
        The input delays of each loop.
    at, skew : optional
        As for :func:`delayed_mimo_margins`.
    figures : iterable of str, optional
        Which of ``"peaks"``, ``"disk"`` and ``"channels"`` to compute (stability always);
        the others are None.

    Returns
    -------
    list of DelayedMimoMargins
        One per pair, in order.
    """
    side = checked_side(at)
    loops, delays = list(loops), list(delays)
    if len(delays) != len(loops):
        raise invalid_value("delays", f"one set of input delays per loop ({len(loops)})",
                            f"{len(delays)}")
    checked = [_checked(pair, tau, f"loops[{i}]") for i, (pair, tau) in enumerate(zip(loops, delays))]
    out: list = [None] * len(checked)
    groups: dict = {}  # loops of one size run together, in stacked arrays
    for i, (plant, gain, tau) in enumerate(checked):
        groups.setdefault((plant.states, plant.inputs, plant.outputs), []).append(i)
    for members in groups.values():
        batch = _Batch([checked[i] for i in members], side)
        stability = [_stability(*checked[i]) for i in members]
        stable = np.array([found[0] for found in stability], dtype=bool)
        peaks, disks, channels = [(None, None)] * len(members), [None] * len(members), [None] * len(members)
        if set(figures) & {"peaks", "disk", "channels"}:
            # ‖L(jω)‖ <= ‖K‖·σ_max(P(jω)) on either side: the band is where it reaches ℓ
            grids = [_figure_grid(_band_top(plant, _LEVEL / np.linalg.norm(gain, 2))
                                  if np.any(gain) else 0.0, plant.poles(), tau)
                     for plant, gain, tau in (checked[i] for i in members)]
            owner, omega, _ = _layout(grids)
            response = batch.response(owner, omega)
        if "peaks" in figures:
            found = [_peaks(lambda who, w, f=f: _sigma_max(f(batch.response(who, w))), grids,
                            _sigma_max(f(response)), beyond)
                     for f, beyond in ((_sensitivity, 1.0 + _BEYOND), (_complementary, _BEYOND))]
            peaks = list(zip(*found))
        if "disk" in figures:
            disks = _disk_margins(batch, grids, response, skew, stable, side)
        if "channels" in figures:
            channels = _channels(batch, grids, owner, omega, response, stable, side)
        for k, i in enumerate(members):
            out[i] = DelayedMimoMargins(side, tuple(checked[i][2].tolist()), bool(stable[k]),
                                        stability[k][1], *peaks[k], disks[k], channels[k])
    return out


def delayed_sensitivity_response(P, K, input_delays_s, omega, *, at: str = "input") -> np.ndarray:
    """S(jω) = (I + L(jω))⁻¹ of the delayed loop, L = K·P·D at the plant input (P·D·K at
    its output): the response the figures of :func:`delayed_mimo_margins` are read from.

    Parameters
    ----------
    P, K, input_delays_s : as for :func:`delayed_mimo_margins`
    omega : float or array_like
        Frequencies in rad/s (not a pole of P on the axis).
    at : {"input", "output"}, optional

    Returns
    -------
    numpy.ndarray
        Complex, shape ``omega.shape + (m, m)`` (``(p, p)`` at the output).
    """
    omega = np.asarray(omega, dtype=float)
    response = _sensitivity(_loop_response(P, K, input_delays_s, omega.reshape(-1), at))
    return response.reshape(omega.shape + response.shape[1:])


def delayed_channel_responses(P, K, input_delays_s, omega, *, at: str = "input") -> np.ndarray:
    """L_c(jω) of each channel c of the delayed loop, that channel open and the others
    closed: what :func:`delayed_mimo_margins`'s channel margins are read from.

    Parameters
    ----------
    P, K, input_delays_s : as for :func:`delayed_mimo_margins`
    omega : array_like
        Frequencies in rad/s.
    at : {"input", "output"}, optional

    Returns
    -------
    numpy.ndarray
        Complex, shape (len(omega), channels).
    """
    return _channel_responses(_loop_response(P, K, input_delays_s, np.atleast_1d(
        np.asarray(omega, dtype=float)), at))


def _loop_response(P, K, input_delays_s, omega: np.ndarray, at: str) -> np.ndarray:
    """L(jω) of one delayed loop at the frequencies ``omega`` (1-D)."""
    side = checked_side(at)
    loop = _checked((P, K), input_delays_s, "loop")
    return _Batch([loop], side).response(np.zeros(omega.size, dtype=int), omega)


def delayed_small_gain_indices(loops, weights) -> list[float]:
    """sup_ω σ_max(T0(jω)·W(jω)) of nominal loops T0 = L0(I + L0)⁻¹, L0 = K·P0 at the plant
    input, with delayed diagonal weights W_j = G_j(s)·e^{-sτ_j} − 1 (inf where the nominal
    loop is not stable): the small-gain index of actuators with delays.

    Parameters
    ----------
    loops : iterable of pairs
        (P0, K) of each nominal loop (rational, strictly proper P0, static K).
    weights : iterable of pairs
        (G, τ) of each loop: G the actuators' rational parts, a diagonal StateSpace
        (m × m), and τ their m delays.

    Returns
    -------
    list of float
    """
    loops, weights = list(loops), list(weights)
    out = [math.inf] * len(loops)
    nominal, grids, members, w_max_of = [], [], [], {}
    for i, (pair, (chains, tau)) in enumerate(zip(loops, weights)):
        plant, gain, tau = _checked(pair, tau, f"loops[{i}]")
        t0 = StateSpace(plant.a - plant.b @ gain @ plant.c, plant.b, gain @ plant.c,
                        np.zeros((tau.size, tau.size)))
        if not stability_of(t0.a).stable:
            continue  # the nominal loop is not stable: inf
        # beyond the band where σ_max(T0) reaches ℓ/sup‖W‖, σ_max(T0·W) < ℓ
        w_max = _weight_peak(chains, w_max_of)
        # the delays turn T0·W = T0·G·D − T0 only where T0·G is not small: beyond the last
        # frequency where σ_max(T0·G) reaches ℓ, T0·W is −T0 within ℓ, which turns slowly
        top = _band_top(t0, _LEVEL / w_max)
        turning = min(top, _band_top(series(chains, t0), _LEVEL)) if not np.any(chains.d) \
            else top
        grids.append(_figure_grid(top, np.concatenate([t0.poles(), chains.poles()]), tau,
                                  turning))
        nominal.append((t0, chains, tau))
        members.append(i)
    by_size: dict = {}
    for k, (t0, chains, tau) in enumerate(nominal):
        by_size.setdefault((t0.states, chains.states, tau.size), []).append(k)
    for group in by_size.values():
        t0s = StateSpaceStack([nominal[k][0] for k in group])
        chains = StateSpaceStack([nominal[k][1] for k in group])
        taus = np.array([nominal[k][2] for k in group])

        def weighted(who, w, t0s=t0s, chains=chains, taus=taus):
            weight = chains.response(who, w) * _delays(taus[who], w)[:, None, :]
            return _sigma_max(t0s.response(who, w) @ (weight - np.eye(taus.shape[1])))

        group_grids = [grids[k] for k in group]
        owner, omega, _ = _layout(group_grids)
        for k, peak in zip(group, _peaks(weighted, group_grids, weighted(owner, omega), _LEVEL)):
            out[members[k]] = peak.value
    return out


def _weight_peak(chains: StateSpace, cache: dict) -> float:
    """1 + sup_ω σ_max(G(jω)) of the actuators' rational parts G: a bound of the delayed
    weight ‖G·D − I‖ whatever the delays D, once per ``chains`` object in ``cache`` (a
    trajectory's loops share their actuators)."""
    if id(chains) not in cache:
        cache[id(chains)] = (chains, 1.0 + (singular_value_peaks([chains])[0].value
                                            if chains.states else float(np.max(np.abs(chains.d)))))
    return cache[id(chains)][1]


# ---------------------------------------------------------------------------------------
def _checked(pair, tau, name: str):
    plant, controller = plant_and_controller(*checked_pair(pair, name))
    if controller.states:
        raise invalid_value(f"{name}: K", "a static gain (a delayed loop's controller has no "
                            "states)", f"{controller.states} states")
    if np.any(plant.d != 0.0):
        raise invalid_value(f"{name}: P", "a strictly proper plant (D = 0) when the inputs "
                            "are delayed", "a nonzero D")
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    if tau.shape != (plant.inputs,) or not np.all(np.isfinite(tau)) or np.any(tau < 0.0):
        raise invalid_value(f"{name}: input delays", f"{plant.inputs} finite delays >= 0 s",
                            tau.tolist())
    return plant, controller.d, tau


def _delays(tau: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """e^{-jωτ_j} at each ω (1 at ω = ∞, where P vanishes), shape (K, m); ``tau`` one row
    of m delays, or one per ω."""
    finite = np.where(np.isfinite(omega), omega, 0.0)
    return np.exp(-1j * finite[:, None] * tau)


class _Batch:
    """L(jω) of delayed loops of one size, at (member, ω) pairs."""

    def __init__(self, loops, side: str):
        self.plants = StateSpaceStack([plant for plant, _, _ in loops])
        self.gains = np.array([gain for _, gain, _ in loops])
        self.taus = np.array([tau for _, _, tau in loops])
        self.side = side

    def response(self, owner, omega) -> np.ndarray:
        owner = np.atleast_1d(np.asarray(owner))
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        delayed = self.plants.response(owner, omega) * _delays(self.taus[owner], omega)[:, None, :]
        gains = self.gains[owner]
        return gains @ delayed if self.side == "input" else delayed @ gains


def _layout(grids) -> tuple[np.ndarray, np.ndarray, list]:
    """The members' grids one after the other: (owner, ω, sizes)."""
    sizes = [grid.size for grid in grids]
    return np.repeat(np.arange(len(grids)), sizes), np.concatenate(grids), sizes


def _sensitivity(loop: np.ndarray) -> np.ndarray:
    return np.linalg.inv(np.eye(loop.shape[-1]) + loop)


def _complementary(loop: np.ndarray) -> np.ndarray:
    return np.eye(loop.shape[-1]) - _sensitivity(loop)


def _sigma_max(matrices: np.ndarray) -> np.ndarray:
    if matrices.shape[-2:] == (2, 2):  # σ_max² = (F + √(F² − 4|det|²))/2, F = ‖M‖_F²
        frobenius = np.sum(np.abs(matrices) ** 2, axis=(-2, -1))
        det = np.abs(matrices[..., 0, 0] * matrices[..., 1, 1] - matrices[..., 0, 1] * matrices[..., 1, 0])
        return np.sqrt(0.5 * (frobenius + np.sqrt(np.maximum(frobenius ** 2 - 4.0 * det ** 2, 0.0))))
    return np.linalg.svd(matrices, compute_uv=False)[..., 0]


# -- stability ----------------------------------------------------------------------------
def _stability(plant: StateSpace, gain: np.ndarray, tau: np.ndarray) -> tuple[bool, int]:
    """(stable, roots in the open right half-plane; −1 when not resolved)."""
    n = plant.states
    if n == 0:
        return True, 0
    # f is the same for T⁻¹AT, T⁻¹B, KCT, and for |d_j| <= 1 every T⁻¹(A − BDKC)T is
    # bounded entrywise by T⁻¹NT, N = |A| + |B||KC|: with T balancing N, ‖T⁻¹NT‖ is near the
    # size of the modes (a mode realized with ω_n² in A would otherwise set R, and the
    # samples, ω_n times too far)
    kc = gain @ plant.c
    _, scale = matrix_balance(np.abs(plant.a) + np.abs(plant.b) @ np.abs(kc), permute=False)
    scale = np.diag(scale)
    a = plant.a * scale[None, :] / scale[:, None]
    b, kc = plant.b / scale[:, None], kc * scale[None, :]
    bound = np.linalg.norm(np.abs(a) + np.abs(b) @ np.abs(kc), 2)
    radius = 2.0 * bound if bound > 0.0 else 1.0

    def matrix(omega):  # M(jω) = A − B·D(jω)·K·C, shape (K, n, n)
        return a - (b * _delays(tau, omega)[:, None, :]) @ kc

    def angle(omega):
        sign, _ = np.linalg.slogdet(1j * omega[:, None, None] * np.eye(n) - matrix(omega))
        return np.angle(sign)

    at_zero = np.linalg.svd(matrix(np.zeros(1))[0], compute_uv=False)
    if at_zero[-1] <= 1e-13 * max(at_zero[0], 1e-300):
        return False, -1  # a root at s = 0
    poles = np.linalg.eigvals(a)
    points = [np.zeros(1), _pole_points(poles), np.linspace(0.0, radius, 65),
              _turn_points(radius, tau, _STABILITY_TURN)]
    low = np.min(np.abs(poles), initial=radius)
    points.append(np.geomspace(max(low, 1e-6 * radius) * 1e-3, radius, _LOG_POINTS))
    omega = np.unique(np.clip(np.concatenate(points), 0.0, radius))
    angles = angle(omega)
    for _ in range(_MAX_HALVINGS):
        turn = np.angle(np.exp(1j * np.diff(angles)))
        coarse = np.flatnonzero(np.abs(turn) > math.pi / 4.0)
        if not coarse.size:
            break
        if np.any(np.diff(omega)[coarse] <= 1e-13 * np.maximum(omega[coarse + 1], 1e-300)):
            return False, -1  # a root on the axis: the turn cannot be resolved
        middle = 0.5 * (omega[coarse] + omega[coarse + 1])
        order = np.argsort(np.concatenate([omega, middle]), kind="stable")
        omega = np.concatenate([omega, middle])[order]
        angles = np.concatenate([angles, angle(middle)])[order]
    else:
        return False, -1
    turn = float(np.sum(np.angle(np.exp(1j * np.diff(angles)))))
    arc = np.linalg.eigvals(matrix(np.array([radius]))[0] / (1j * radius))
    psi = float(np.sum(np.angle(1.0 - arc)))
    roots = (-2.0 * turn + n * math.pi + 2.0 * psi) / (2.0 * math.pi)
    whole = round(roots)
    if abs(roots - whole) > 0.05 or whole < 0:
        return False, -1
    return whole == 0, int(whole)


# -- the frequency grid and the peaks ---------------------------------------------------------
def _pole_points(poles: np.ndarray) -> np.ndarray:
    """Each pole's |Im λ|, |λ| and |Im λ| ± |Re λ|/2: where a lightly damped mode peaks."""
    poles = np.asarray(poles)
    half = 0.5 * np.abs(poles.real)
    return np.abs(np.concatenate([poles.imag, np.abs(poles), np.abs(poles.imag) + half,
                                  np.abs(poles.imag) - half]))


def _turn_points(top: float, tau: np.ndarray, turn: float) -> np.ndarray:
    """Points on [0, top] at most ``turn`` of the longest delay's phase apart."""
    if top <= 0.0 or np.max(tau, initial=0.0) == 0.0:
        return np.zeros(0)
    count = int(math.ceil(top * np.max(tau) / turn)) + 1
    if count > _MAX_POINTS:
        raise invalid_value("input delays", "a delay the frequency search can resolve: this "
                            f"loop needs more than {_MAX_POINTS:,} samples", tau.tolist())
    return np.linspace(0.0, top, count)


def _band_top(system: StateSpace, level: float) -> float:
    """The last frequency where σ_max(system(jω)) reaches ``level`` (0 if it never does):
    the largest imaginary eigenvalue of the Hamiltonian at that level, exactly."""
    if not system.states or level <= 0.0:
        return 0.0
    crossings = _imaginary_eigenvalues(StateSpaceStack([system]), np.zeros(1, dtype=int),
                                       np.array([level]))[0]
    return float(np.nanmax(crossings, initial=0.0))


def _figure_grid(top: float, poles: np.ndarray, tau: np.ndarray,
                 turning: float | None = None) -> np.ndarray:
    """0, the poles' points, log-spaced points up to ``top``, steps of at most 2°/τ_max up
    to ``turning`` (``top`` by default), and ∞; never the frequency of a pole on the axis,
    where L is infinite."""
    turning = top if turning is None else turning
    magnitudes = np.abs(poles[np.abs(poles) > 0.0])
    slowest = magnitudes.min() if magnitudes.size else max(top, 1.0)
    pole_points = _pole_points(poles)
    points = [np.zeros(1), pole_points[pole_points <= top], [math.inf]]
    if top > 0.0:
        points += [np.geomspace(min(1e-3 * slowest, 1e-3 * top), top, _LOG_POINTS),
                   _turn_points(turning, tau, _FIGURE_TURN)]
    grid = np.unique(np.concatenate(points))
    scale = np.max(np.abs(poles), initial=1.0)
    axis = np.abs(poles.imag[np.abs(poles.real) <= AXIS_TOLERANCE * scale])
    if axis.size:
        with np.errstate(invalid="ignore"):
            near = np.min(np.abs(grid[:, None] - axis[None, :]), axis=1) <= 1e-9 * np.maximum(
                grid, scale)
        grid = grid[~near | np.isinf(grid)]
    return grid


def _peaks(function, grids, values: np.ndarray, beyond: float) -> list[SingularValuePeak]:
    """Each member's largest of ``values`` (its grid's run), refined between its grid
    neighbours by :func:`~raclab.mimo._mu.frequency_maximum`, all members in step;
    at least ``beyond``, the bound of the function beyond the band the grids cover (then at
    ω = inf: never optimistic). ``function(members, ω)`` evaluates at one ω per member."""
    bests, maxima = run_maxima(values, [grid.size for grid in grids])
    frequency = np.array([grid[best] for grid, best in zip(grids, bests)])
    inner = np.flatnonzero(np.isfinite(frequency))
    if inner.size:
        low = np.array([grids[g][bests[g] - 1] if bests[g] else 0.0 for g in inner])
        high = np.array([grids[g][bests[g] + 1] if math.isfinite(grids[g][bests[g] + 1])
                         else 10.0 * max(frequency[g], 1.0) for g in inner])
        candidate, found = frequency_maximum(lambda w: function(inner, w), low, high)
        better = found > maxima[inner] * (1.0 + 4.0 * np.finfo(float).eps)  # a grid point wins ties
        frequency[inner[better]], maxima[inner[better]] = candidate[better], found[better]
    outside = beyond > maxima
    frequency[outside], maxima[outside] = math.inf, beyond
    return [SingularValuePeak(float(v), float(f), math.nan) for v, f in zip(maxima, frequency)]


def _disk_margins(batch: _Batch, grids, response, skew: float, stable, side: str) -> list:
    size = response.shape[1]
    out = [_result(side, skew, 0.0, 0.0, math.nan, np.zeros(size, dtype=complex), False)
           for _ in grids]
    members = np.flatnonzero(stable)
    if not members.size:
        return out
    shift = 0.5 * (skew - 1.0) * np.eye(size)

    def bound(who, w):
        return mu_upper_bounds(_sensitivity(batch.response(who, w)) + shift)

    runs = np.repeat(stable, [grid.size for grid in grids])  # the stable members' points
    # beyond the band M = S + shift is within ‖T‖ <= _BEYOND of (1 + σ)/2·I
    peaks = _peaks(lambda who, w: bound(members[who], w), [grids[g] for g in members],
                   mu_upper_bounds(_sensitivity(response[runs]) + shift),
                   0.5 * (1.0 + skew) + _BEYOND)
    frequency = np.array([peak.frequency_rad_s for peak in peaks])
    mu_lower, delta = mu_lower_bounds(_sensitivity(batch.response(members, frequency)) + shift)
    for k, g in enumerate(members):
        mu_upper = max(peaks[k].value, float(mu_lower[k]))
        alpha_low = math.inf if mu_upper == 0.0 else 1.0 / mu_upper
        alpha_high = math.inf if mu_lower[k] == 0.0 else 1.0 / float(mu_lower[k])
        out[g] = _result(side, skew, alpha_low, alpha_high, float(frequency[k]), delta[k], True)
    return out


# -- one channel, the others closed ---------------------------------------------------------
def _channel_response(loop_matrix: np.ndarray, c) -> np.ndarray:
    """L_c = L_cc − L_cr (I + L_rr)⁻¹ L_rc at each frequency (``c`` one channel, or one per
    frequency)."""
    size = loop_matrix.shape[1]
    c = np.broadcast_to(np.asarray(c), loop_matrix.shape[:1])
    if size == 1:
        return loop_matrix[:, 0, 0]
    # permute channel c first, then the Schur complement of the rest
    order = np.array([[k] + [i for i in range(size) if i != k] for k in range(size)])[c]
    rows = np.arange(loop_matrix.shape[0])[:, None, None]
    permuted = loop_matrix[rows, order[:, :, None], order[:, None, :]]
    closed = np.eye(size - 1) + permuted[:, 1:, 1:]
    # where the others' closed loop has a pole on the axis L_c is infinite: NaN there,
    # which no crossing search brackets
    singular = np.linalg.det(closed) == 0.0
    closed[singular] = np.eye(size - 1)
    coupling = np.linalg.solve(closed, permuted[:, 1:, :1])[:, :, 0]
    coupling[singular] = np.nan
    return permuted[:, 0, 0] - np.einsum("kr,kr->k", permuted[:, 0, 1:], coupling)


def _channel_responses(loop_matrix: np.ndarray) -> np.ndarray:
    """Every channel's L_c at each frequency, shape (K, channels)."""
    return np.stack([_channel_response(loop_matrix, c) for c in range(loop_matrix.shape[1])],
                    axis=1)


def _bisected(function, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """A root of ``function`` (of an array of points) in each [low, high] where it changes
    sign, all brackets in step: bisection to the last bit (60 halvings of the bracket)."""
    f_low = function(low)
    for _ in range(60):
        middle = 0.5 * (low + high)
        f_middle = function(middle)
        left = np.sign(f_middle) == np.sign(f_low)
        low, f_low = np.where(left, middle, low), np.where(left, f_middle, f_low)
        high = np.where(left, high, middle)
    return 0.5 * (low + high)


def _channels(batch: _Batch, grids, owner, omega, response, stable, side: str) -> list:
    """Each member's DelayedLoopAtATime: every channel's crossings bracketed on the grid
    and bisected, all brackets of all members and channels in step."""
    size = response.shape[1]
    finite = np.isfinite(omega)
    owner, omega, response = owner[finite], omega[finite], response[finite]
    values = _channel_responses(response)  # (K, c)
    same = owner[:-1] == owner[1:]  # consecutive points of one member's grid

    def brackets(samples):
        """(member, channel, low, high) of each sign change, and each exact zero."""
        change = (np.sign(samples[:-1]) * np.sign(samples[1:]) < 0.0) & same[:, None]
        k, c = np.nonzero(change)
        zero_k, zero_c = np.nonzero(samples == 0.0)
        return (np.concatenate([owner[k], owner[zero_k]]), np.concatenate([c, zero_c]),
                np.concatenate([omega[k], omega[zero_k]]),
                np.concatenate([omega[k + 1], omega[zero_k]]))

    def at(who, channel, w):
        return _channel_response(batch.response(who, w), channel)

    def located(samples, function):
        who, channel, low, high = brackets(samples)
        if not who.size:
            return who, channel, low
        return who, channel, _bisected(lambda w: function(at(who, channel, w)), low, high)

    gain_who, gain_channel, gain_w = located(np.abs(values) - 1.0, lambda v: np.abs(v) - 1.0)
    phase_who, phase_channel, phase_w = located(values.imag, lambda v: v.imag)
    gain_values = at(gain_who, gain_channel, gain_w) if gain_who.size else np.zeros(0, complex)
    phase_values = at(phase_who, phase_channel, phase_w) if phase_who.size else np.zeros(0, complex)
    out = []
    for g in range(len(grids)):
        channels = []
        for c in range(size):
            pick = (gain_who == g) & (gain_channel == c) & (gain_w > 0.0)
            order = np.argsort(gain_w[pick])
            crossovers, values_at = gain_w[pick][order], gain_values[pick][order]
            # on the negative real axis, not at a pole of L_c (a sign change through ∞)
            pick = (phase_who == g) & (phase_channel == c) & (phase_values.real < 0.0) & (
                np.abs(phase_values.imag) <= 1e-8 * np.abs(phase_values))
            order = np.argsort(phase_w[pick])
            channels.append(_channel_margins(crossovers, values_at, phase_w[pick][order],
                                             phase_values[pick][order], bool(stable[g])))
        out.append(DelayedLoopAtATime(side, tuple(channels)))
    return out


def _channel_margins(gain_crossovers, at_gain, phase_crossovers, at_phase,
                     stable: bool) -> DelayedChannelMargins:
    """The margins and reserves of one channel from its crossings (LoopMargins' rules)."""
    gain_crossovers, keep = np.unique(gain_crossovers, return_index=True)
    margins = (np.degrees(np.angle(at_gain[keep])) + 360.0) % 360.0 - 180.0
    phase_crossovers, keep = np.unique(phase_crossovers, return_index=True)
    gain_margins = 1.0 / np.abs(at_phase[keep])
    above, below = gain_margins[gain_margins > 1.0], gain_margins[gain_margins < 1.0]
    # beyond the band |L_c| <= _BEYOND: a phase crossover there has 1/|L_c| >= 1/_BEYOND,
    # which bounds the upper gain margin without locating it (a reserve, never optimistic)
    gain_margin = min(float(above.min()) if above.size else math.inf, 1.0 / _BEYOND)
    gain_margin_lower = float(below.max()) if below.size else 0.0
    if margins.size:
        smallest = int(np.argmin(np.abs(margins)))
        delays = np.deg2rad(np.mod(margins, 360.0)) / gain_crossovers
        worst = int(np.argmin(delays))
        phase_margin, delay_margin = float(margins[smallest]), float(delays[worst])
        phase_frequency, delay_frequency = float(gain_crossovers[smallest]), float(gain_crossovers[worst])
    else:
        phase_margin, delay_margin = math.inf, math.inf
        phase_frequency = delay_frequency = math.nan
    up = 20.0 * math.log10(gain_margin) if stable else 0.0
    down = (-20.0 * math.log10(gain_margin_lower) if gain_margin_lower > 0.0 else math.inf) \
        if stable else 0.0
    return DelayedChannelMargins(
        gain_crossovers, margins, phase_crossovers, gain_margins, phase_margin, phase_frequency,
        abs(phase_margin) if stable else 0.0, gain_margin, gain_margin_lower, up, down,
        min(up, down), delay_margin if stable else 0.0, delay_frequency, stable)
