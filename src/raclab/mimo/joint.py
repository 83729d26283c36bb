"""The joint small-gain index of multiplicative uncertainty at the plant input and at its
output at once: actuators and sensors both unmodeled.

With u_p = (I + W_i Δ_i)u entering the plant and ỹ = (I + W_o Δ_o)y measured, the loop
u = −K ỹ, y = P u_p sees the block-diagonal Δ = diag(Δ_i, Δ_o) through

    M = [[−T_i W_i,    −S_i K W_o],      S_i = (I + KP)⁻¹,  T_i = I − S_i,
         [ P S_i W_i,  −T_o W_o  ]]      T_o = PK(I + PK)⁻¹,

(inputs w_i, w_o after the weights, outputs u and y). For every d > 0, D = diag(I, d·I)
commutes with Δ, so ‖D M D⁻¹‖∞ < 1 with the nominal loop stable certifies stability for
every stable Δ_i, Δ_o with ‖Δ_i‖∞, ‖Δ_o‖∞ <= 1 (the scaled small-gain theorem; full
blocks, so a diagonal Δ of per-channel errors is covered too). The index is the smallest
such norm over one constant d: each norm is exact (:func:`~raclab.mimo.singular_value_peaks`,
the Hamiltonian iteration), and log ‖D M D⁻¹‖∞ is convex in log d (a supremum over ω of
functions convex in it, Sezginer & Overton 1990), so a golden-section search finds the
minimum (comparing norms to 1e-6, d to 1 %); whatever d it stops at, the value reported
is the norm at that d to the caller's tolerance, a valid certificate. It is at least each
side's own index (the diagonal blocks: ρ at the input, ρ_o at the output) and equals that
index when the other side's weight is zero. A frequency-dependent D would be tighter (μ
with two full blocks is its D-scaled bound); a constant one keeps the certificate exact
and cheap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._format import PlainFields
from .._values import ValueEquality
from ..errors import invalid_value
from ._interconnect import checked_pair, plant_and_controller, series
from ._mu import golden_maximum
from .delayed import (_BEYOND, _LEVEL, _band_top, _delays, _figure_grid, _peaks, _sigma_max,
                      delayed_small_gain_indices, _weight_peak)
from .hinf import (_D_GAP, RELATIVE_TOLERANCE, _imaginary_eigenvalues, checked_tolerance,
                   singular_value_peaks)
from .peaks import Certifying, _checked_weight
from .stability import stability_of
from .statespace import StateSpace, StateSpaceStack, block_diagonal

__all__ = ["JointSmallGainIndex", "delayed_joint_small_gain_indices", "joint_small_gain_index",
           "joint_small_gain_indices"]

_LOG_SPAN = math.log(1e4)  # the search for d: four decades either side of the balancing d
_LOG_TOLERANCE = 1e-2      # on log d: the norm is flat at its minimum
_SEARCH_TOLERANCE = 1e-6   # of the norms compared in the search (the value: the caller's)


@dataclass(frozen=True, eq=False)
class JointSmallGainIndex(Certifying, PlainFields, ValueEquality):
    """inf over d of ‖D M D⁻¹‖∞: the small-gain certificate of uncertainty at the plant
    input and output at once (module docstring).

    Attributes
    ----------
    value : float
        The index (inf when the nominal loop is not stable: no certificate).
    scaling : float
        The d of D = diag(I, d·I) it is attained at (nan without both weights).
    frequency_rad_s : float
        Where ‖D M D⁻¹‖ peaks at that d.
    relative_tolerance : float
        Of each norm, as in :class:`SingularValuePeak`.
    nominal_stable : bool
    """

    value: float
    scaling: float
    frequency_rad_s: float
    relative_tolerance: float
    nominal_stable: bool


def joint_small_gain_index(P, K, input_weight, output_weight, *,
                           relative_tolerance: float = RELATIVE_TOLERANCE) -> JointSmallGainIndex:
    """The joint small-gain index of multiplicative weights at the plant input and output.

    Parameters
    ----------
    P : StateSpace or anything :func:`as_state_space` accepts
        The nominal plant, p × m.
    K : StateSpace or anything :func:`as_state_space` accepts
        The controller, m × p; negative feedback u = −K y.
    input_weight, output_weight : StateSpace or anything :func:`as_state_space` accepts
        W_i (m × m) and W_o (p × p), stable, full or diagonal.
    relative_tolerance : float, optional
        Of each H∞ norm.

    Returns
    -------
    JointSmallGainIndex

    Raises
    ------
    InvalidValueError
        Weights of the wrong size or not stable, sizes that do not close a loop, an
        ill-posed loop or a bad tolerance.
    """
    return joint_small_gain_indices([(P, K)], [(input_weight, output_weight)],
                                    relative_tolerance=relative_tolerance)[0]


def joint_small_gain_indices(loops, weights, *, relative_tolerance: float = RELATIVE_TOLERANCE
                             ) -> list[JointSmallGainIndex]:
    """:func:`joint_small_gain_index` of every (P, K) pair with its (W_i, W_o), the
    searches over d of all of them run in step, each norm in one batch.

    Parameters
    ----------
    loops : iterable of pairs
        One (plant, controller) pair per loop.
    weights : iterable of pairs
        (W_i, W_o) of each loop.
    relative_tolerance : float, optional

    Returns
    -------
    list of JointSmallGainIndex
        One per loop, in order.
    """
    tol = checked_tolerance(relative_tolerance)
    loops, weights = list(loops), list(weights)
    if len(weights) != len(loops):
        raise invalid_value("weights", f"one (W_i, W_o) pair per loop ({len(loops)})",
                            f"{len(weights)}")
    out: list = [None] * len(loops)
    blocks, members, checked = [], [], {}
    for i, (pair, (w_in, w_out)) in enumerate(zip(loops, weights)):
        plant, controller = plant_and_controller(*checked_pair(pair, f"loops[{i}]"))
        for key, weight, size, side in ((0, w_in, plant.inputs, "input"),
                                        (1, w_out, plant.outputs, "output")):
            if (id(weight), key) not in checked:  # a trajectory's loops share their weights
                checked[id(weight), key] = (weight, _checked_weight(weight, size, side))
        w_in, w_out = checked[id(w_in), 0][1], checked[id(w_out), 1][1]
        system = _weighted_closed_loop(plant, controller, w_in, w_out)
        if not stability_of(system.a).stable:
            out[i] = JointSmallGainIndex(math.inf, math.nan, math.nan, tol, False)
            continue
        blocks.append((system, plant.inputs, _is_zero(w_in), _is_zero(w_out)))
        members.append(i)
    for i, found in zip(members, _searched(blocks, tol)):
        out[i] = found
    return out


def _is_zero(weight: StateSpace) -> bool:
    return not np.any(weight.d) and not (weight.states and np.any(weight.c) and np.any(weight.b))


def _weighted_closed_loop(plant: StateSpace, controller: StateSpace, w_in: StateSpace,
                          w_out: StateSpace) -> StateSpace:
    """M from (w_i, w_o) to (u, y): the closed loop with v_i = W_i w_i added to u at the
    plant input and v_o = W_o w_o to y at the controller input."""
    ap, bp, cp, dp = plant.a, plant.b, plant.c, plant.d
    ak, bk, ck, dk = controller.a, controller.b, controller.c, controller.d
    m, p = plant.inputs, plant.outputs
    e = np.eye(m) + dk @ dp
    if np.linalg.cond(e) * np.finfo(float).eps * m >= 1.0:
        raise invalid_value("P, K", "a well-posed loop: I + D_K·D_P invertible", e.tolist())
    e = np.linalg.inv(e)
    # u = E(−D_K C_P x_P − C_K x_K − D_K D_P v_i − D_K v_o), y = C_P x_P + D_P (u + v_i)
    u_x = e @ np.hstack([-dk @ cp, -ck])
    u_v = e @ np.hstack([-dk @ dp, -dk])
    y_x = np.hstack([cp, np.zeros((p, ak.shape[0]))]) + dp @ u_x
    y_v = np.hstack([dp, np.zeros((p, p))]) + dp @ u_v
    n_p, n_k = ap.shape[0], ak.shape[0]
    a = np.zeros((n_p + n_k, n_p + n_k))
    a[:n_p, :n_p] = ap
    a[n_p:, n_p:] = ak
    a[:n_p] += bp @ u_x
    a[n_p:] += bk @ y_x
    b = np.vstack([bp @ (u_v + np.hstack([np.eye(m), np.zeros((m, p))])), bk @ (y_v + np.hstack(
        [np.zeros((p, m)), np.eye(p)]))])
    loop = StateSpace.derived(a, b, np.vstack([u_x, y_x]), np.vstack([u_v, y_v]))
    # the weights in front: (w_i, w_o) -> (v_i, v_o), block diagonal, then the loop
    return series(block_diagonal([w_in, w_out]), loop)


def _scaled_norms(systems, log_d, tol: float, polish: bool = True) -> list:
    """‖D M D⁻¹‖∞ of each (M, m) at its log d, D = diag(I_m, d·I)."""
    scaled = []
    for (system, m), x in zip(systems, log_d):
        scale = np.concatenate([np.ones(m), np.full(system.outputs - m, math.exp(x))])
        scaled.append(StateSpace.derived(system.a, system.b / scale[None, :],
                                         system.c * scale[:, None],
                                         system.d * scale[:, None] / scale[None, :]))
    return singular_value_peaks(scaled, tol, polish=polish)


def _block(system: StateSpace, rows: slice, columns: slice) -> StateSpace:
    return StateSpace.derived(system.a, system.b[:, columns], system.c[rows],
                              system.d[rows, columns])


def _searched(blocks, tol: float) -> list[JointSmallGainIndex]:
    """The index of every (M, m, W_i = 0, W_o = 0): the golden-section search over log d
    of all of them in step."""
    out: list = [None] * len(blocks)
    searched = []
    for k, (system, m, zero_in, zero_out) in enumerate(blocks):
        if zero_in or zero_out:
            # one side without a weight: its block column is zero, and the other side's
            # index (the diagonal block) is the limit d → 0 or d → ∞, exactly
            side = slice(m, None) if zero_in else slice(0, m)
            peak = singular_value_peaks([_block(system, side, side)], tol)[0]
            out[k] = JointSmallGainIndex(peak.value, math.nan, peak.frequency_rad_s, tol, True)
        else:
            searched.append(k)
    if not searched:
        return out
    systems = [(blocks[k][0], blocks[k][1]) for k in searched]
    # centred on the d that balances the off-diagonal blocks' norms, ‖M12‖/d = d‖M21‖
    off = singular_value_peaks([block for system, m in systems for block in (
        _block(system, slice(0, m), slice(m, None)), _block(system, slice(m, None), slice(0, m)))],
        tol)
    centre = np.array([0.5 * math.log(max(upper.value, 1e-300) / max(lower.value, 1e-300))
                       for upper, lower in zip(off[::2], off[1::2])])
    search = max(tol, _SEARCH_TOLERANCE)
    best = golden_maximum(lambda x: -np.array([peak.value for peak in _scaled_norms(
        systems, x, search, polish=False)]), centre - _LOG_SPAN, centre + _LOG_SPAN, _LOG_TOLERANCE)
    for k, x, peak in zip(searched, best, _scaled_norms(systems, best, tol)):
        out[k] = JointSmallGainIndex(peak.value, math.exp(x), peak.frequency_rad_s, tol, True)
    return out


# -- actuators with transport delays ----------------------------------------------------------
_SEARCH_POINTS = 24  # per block of M: the grid points the search over d keeps


def delayed_joint_small_gain_indices(loops, weights) -> list[float]:
    """The joint index of nominal loops whose input weights carry transport delays,
    W_i = diag(G_j(s)·e^{-sτ_j} − 1), W_o rational: not rational, so the norm at each d is
    searched on the grid of :mod:`raclab.mimo.delayed` (refined at its peak) and bounded
    beyond its band.

    Beyond the band, where σ_max(P0)·sup‖K‖ < ℓ = 1e-3, the blocks of D M D⁻¹ are bounded
    by b = ℓ/(1 − ℓ) (T_i, T_o), (1 + b) times the peak of ‖K·W_o‖ beyond the band
    (S_i K W_o; by bisection on the Hamiltonian's crossings) and ℓ/(sup‖K‖(1 − ℓ)) (P S_i),
    times the weights' peaks, and σ_max of the matrix of these four bounds bounds
    σ_max(D M D⁻¹): the value at each d is at least that bound (never optimistic on that
    account). The search over d reads the grid points where a block of M peaks; the value
    is then the whole grid's (refined) at the d found. Where W_o is 0 this is
    :func:`~raclab.mimo.delayed_small_gain_indices`'s ρ_i.

    Parameters
    ----------
    loops : iterable of pairs
        (P0, K) of each nominal loop: P0 rational and strictly proper, K any controller.
    weights : iterable of triples
        (G, τ, W_o) of each loop: the actuators' rational parts (a diagonal m × m
        StateSpace), their m delays, and the p × p output weight.

    Returns
    -------
    list of float
        One per loop (inf where the nominal loop is not stable).
    """
    out, w_in_peaks, outputs = [], {}, {}  # the weights' checks and peaks, once per object
    for i, (pair, (chains, tau, w_out)) in enumerate(zip(loops, weights)):
        plant, controller = plant_and_controller(*checked_pair(pair, f"loops[{i}]"))
        m, p = plant.inputs, plant.outputs
        tau = np.asarray(tau, dtype=float)
        if id(w_out) not in outputs:
            checked = _checked_weight(w_out, p, "output")
            outputs[id(w_out)] = (w_out, checked, singular_value_peaks([checked])[0].value)
        _, w_out, w_out_peak = outputs[id(w_out)]
        if _is_zero(w_out):
            if controller.states:
                raise invalid_value(f"loops[{i}]: K", "a static gain where W_o is 0 (the "
                                    "actuators' delayed index)", f"{controller.states} states")
            out.append(delayed_small_gain_indices([(plant, controller.d)], [(chains, tau)])[0])
            continue
        identity = [StateSpace.derived(np.zeros((0, 0)), np.zeros((0, k)), np.zeros((k, 0)),
                                       np.eye(k)) for k in (m, p)]
        nominal = _weighted_closed_loop(plant, controller, *identity)
        if not stability_of(nominal.a).stable:
            out.append(math.inf)
            continue
        k_peak = singular_value_peaks([controller])[0].value
        if k_peak == 0.0:  # no feedback: M has its (2, 1) block only, μ = 0
            out.append(0.0)
            continue
        w_in_peak = _weight_peak(chains, w_in_peaks)
        top = _band_top(plant, _LEVEL / k_peak)
        kw_peak = _peak_beyond(series(w_out, controller), top)
        # the delays turn W_i's columns of M only where N's input columns times G are not
        # small: beyond, the steps of 2°/τ are not needed
        inputs = _block(nominal, slice(None), slice(0, m))
        turning = min(top, _band_top(series(chains, inputs), _LEVEL)) if not np.any(
            inputs.d) else top
        grid = _figure_grid(top, np.concatenate([nominal.poles(), chains.poles(), w_out.poles()]),
                            tau, turning)

        def weighted(omega, nominal=nominal, chains=chains, tau=tau, w_out=w_out, m=m):
            omega = np.atleast_1d(omega)
            w = np.zeros((omega.size, m + p, m + p), dtype=complex)
            w[:, :m, :m] = chains.frequency_response(omega) * _delays(tau, omega)[:, None, :] \
                - np.eye(m)
            w[:, m:, m:] = w_out.frequency_response(omega)
            return nominal.frequency_response(omega) @ w

        def tail(log_d, b=_BEYOND):
            # σ_max of a block matrix is at most that of the matrix of its blocks' norms
            d = math.exp(log_d)
            bounds = np.array([[b * w_in_peak, (1.0 + b) * kw_peak / d],
                               [d * (1.0 + b) * _LEVEL * w_in_peak / k_peak, b * w_out_peak]])
            return float(np.linalg.svd(bounds, compute_uv=False)[0])

        def scaled(matrices, log_d):
            scale = np.concatenate([np.ones(m), np.full(p, math.exp(log_d))])
            return matrices * scale[:, None] / scale[None, :]

        values = weighted(grid)
        blocks = [_sigma_max(values[:, rows, columns]) for rows, columns in (
            (slice(0, m), slice(0, m)), (slice(0, m), slice(m, None)),
            (slice(m, None), slice(0, m)), (slice(m, None), slice(m, None)))]
        centre = 0.5 * math.log(max(blocks[1].max(), 1e-300) / max(blocks[2].max(), 1e-300))
        # the search reads the points where a block peaks (D M D⁻¹ scales the blocks)
        kept = values[sorted(set().union(*(np.argsort(block)[-_SEARCH_POINTS:]
                                           for block in blocks)))]

        def searched(x):
            return np.array([max(_sigma_max(scaled(kept, float(v))).max(), tail(float(v)))
                             for v in np.atleast_1d(x)])

        best = float(golden_maximum(lambda x: -searched(x), np.array([centre - _LOG_SPAN]),
                                    np.array([centre + _LOG_SPAN]), _LOG_TOLERANCE)[0])

        def at_best(_, omega, x=best):
            return _sigma_max(scaled(weighted(omega), x))

        peak = _peaks(at_best, [grid], at_best(None, grid), float(tail(best)))[0]
        out.append(peak.value)
    return out


def _peak_beyond(system: StateSpace, omega0: float) -> float:
    """An upper bound of sup over ω >= ω0 of σ_max(system(jω)), to 1e-9 relative: the
    global peak if it lies there, else the level, bisected, above which σ_max has no
    crossing beyond ω0 (the Hamiltonian's imaginary eigenvalues, kept clear of σ_max(D)
    as in :mod:`raclab.mimo.hinf`)."""
    peak = singular_value_peaks([system])[0]
    if peak.frequency_rad_s >= omega0 or not system.states:
        return peak.value * (1.0 + 2.0 * peak.relative_tolerance)
    stack = StateSpaceStack([system])
    d_gain = float(np.linalg.svd(system.d, compute_uv=False)[0]) if system.d.size else 0.0
    at_start = float(np.linalg.svd(system.frequency_response(omega0), compute_uv=False)[0])
    low = max(at_start, d_gain)
    high = peak.value * (1.0 + 2.0 * peak.relative_tolerance)
    floor = d_gain * (1.0 + _D_GAP)
    while high - low > 1e-9 * high:
        level = 0.5 * (low + high)
        if level <= floor:
            break
        crossings = _imaginary_eigenvalues(stack, np.zeros(1, dtype=int), np.array([level]))[0]
        if np.any(crossings[np.isfinite(crossings)] > omega0):
            low = level
        else:
            high = level
    return high
