"""The feedback loop u = −K y around a plant y = P u, as state-space realizations: the loop
broken at the plant input (L = K·P, m×m) or output (L = P·K, p×p), its sensitivities, one
channel of it with the other loops closed, and a SISO realization as a transfer function."""

from __future__ import annotations

import numpy as np

from ..errors import invalid_value
from ..lti import TransferFunction
from .statespace import StateSpace, StateSpaceStack, as_state_space

SIDES = ("input", "output")


def checked_side(at) -> str:
    """``at`` if it is "input" or "output"."""
    if at not in SIDES:
        raise invalid_value("at", '"input" or "output"', at)
    return at


def checked_pair(pair, name: str) -> tuple:
    """``pair`` if it is a (P, K) pair of a batch of loops."""
    if not isinstance(pair, (tuple, list)) or len(pair) != 2:
        raise invalid_value(name, "a (P, K) pair", pair)
    return tuple(pair)


def plant_and_controller(plant, controller) -> tuple[StateSpace, StateSpace]:
    """P (p×m) and K (m×p) as state space, refusing sizes that do not close a loop."""
    plant = as_state_space(plant, "P")
    controller = as_state_space(controller, "K")
    if (controller.inputs, controller.outputs) != (plant.outputs, plant.inputs):
        raise invalid_value(
            "K", f"{plant.inputs}×{plant.outputs} (inputs: the plant's {plant.outputs} "
            f"outputs; outputs: its {plant.inputs} inputs)",
            f"{controller.outputs}×{controller.inputs}")
    return plant, controller


def series(first: StateSpace, second: StateSpace) -> StateSpace:
    """second·first: the input goes through ``first``, then ``second``.

    Parameters
    ----------
    first, second : StateSpace
        The systems in the order the signal meets them (outputs of ``first`` as many as
        the inputs of ``second``).

    Returns
    -------
    StateSpace
        The state is (x_first, x_second).
    """
    n1, n2 = first.states, second.states
    a = np.zeros((n1 + n2, n1 + n2))  # [[A1, 0], [B2 C1, A2]], assembled in place
    a[:n1, :n1], a[n1:, :n1], a[n1:, n1:] = first.a, second.b @ first.c, second.a
    b = np.vstack([first.b, second.b @ first.d])
    c = np.hstack([second.d @ first.c, second.c])
    return StateSpace.derived(a, b, c, second.d @ first.d)


def loop_transfer(plant: StateSpace, controller: StateSpace, at: str) -> StateSpace:
    """L = K·P at the plant input, P·K at its output; the state is (x_P, x_K) at the
    input and (x_K, x_P) at the output."""
    if at == "input":
        return series(plant, controller)
    return series(controller, plant)


def _inverse_of_identity_plus(d: np.ndarray) -> np.ndarray:
    """(I + D)^{-1}, refusing an ill-posed loop (I + D singular to working precision)."""
    if not d.any():  # a strictly proper loop: (I + 0)^{-1} = I, exactly as inv gives it
        return np.eye(d.shape[0])
    matrix = np.eye(d.shape[0]) + d
    if d.size and np.linalg.cond(matrix) * np.finfo(float).eps * d.shape[0] >= 1.0:
        raise invalid_value(
            "P, K", "a well-posed loop: I + D_K·D_P invertible (no algebraic loop through -1)",
            f"I + D_K·D_P = {matrix.tolist()}")
    return np.linalg.inv(matrix)


def sensitivity(loop: StateSpace) -> StateSpace:
    """S = (I + L)^{-1}; its A matrix is the closed loop's."""
    e = _inverse_of_identity_plus(loop.d)
    return StateSpace.derived(loop.a - loop.b @ e @ loop.c, loop.b @ e, -e @ loop.c, e)


def complementary_sensitivity(loop: StateSpace) -> StateSpace:
    """T = I − S = L (I + L)^{-1}, on S's state."""
    s = sensitivity(loop)
    return StateSpace.derived(s.a, s.b, -s.c, np.eye(loop.outputs) - s.d)


def channel_with_others_closed(loop: StateSpace, channel: int) -> StateSpace:
    """L_i: the SISO loop of ``channel`` when every other channel of L is closed by unit
    negative feedback (w_r = −z_r) and this one is open, on L's whole state."""
    rest = [j for j in range(loop.inputs) if j != channel]
    keep = [channel]
    e = _inverse_of_identity_plus(loop.d[np.ix_(rest, rest)])
    b_rest, c_rest = loop.b[:, rest], loop.c[rest, :]
    d_from_channel, d_to_channel = loop.d[np.ix_(rest, keep)], loop.d[np.ix_(keep, rest)]
    return StateSpace.derived(loop.a - b_rest @ e @ c_rest,
                              loop.b[:, keep] - b_rest @ e @ d_from_channel,
                              loop.c[keep, :] - d_to_channel @ e @ c_rest,
                              loop.d[np.ix_(keep, keep)] - d_to_channel @ e @ d_from_channel)


def siso_transfer_function(system: StateSpace) -> TransferFunction:
    """N(s)/D(s) of a SISO realization by Cramer's rule: G = (C adj(sI − A) B + D·det(sI − A))
    / det(sI − A).

    D(s) = det(sI − A) = s^n + c_1 s^{n−1} + ... + c_n, from the eigenvalues of A
    (the product of the s − λ_i). The adjugate expands as adj(sI − A) = Σ_k s^{n−1−k}
    Σ_{j<=k} c_j A^{k−j} (Faddeev–LeVerrier), so N's coefficient of s^{n−1−k} is
    Σ_{j<=k} c_j·h_{k−j} + D·c_{k+1} with the Markov parameters h_i = C A^i B. Unlike the
    difference det(sI − A + BC) − det(sI − A) of ``scipy.signal.ss2tf`` this loses no
    digits when L is small, and a zero Markov parameter gives an exactly zero leading
    coefficient. Uncontrollable or unobservable modes stay as common factors of N and D:
    they are closed-loop poles of the other channels. :func:`siso_transfer_functions`
    converts many realizations at once.

    The Markov parameters of a realization whose modes span many decades cancel in the low
    coefficients of N: its N/D then departs from the realization's own frequency response
    (a 15-state loop with modes from 0.6 to 10⁴ rad/s put its gain crossover where
    |L| = 1 − 2.6e-5, test_mimo.py). So N/D is checked against the realization's response (``C(jωI − A)⁻¹B
    + D`` by a solve, well conditioned) at every pole's frequency and on a log grid across
    them; where it departs by more than 1e-9 relative, N is rebuilt from its roots instead,
    the finite eigenvalues of the system pencil [[A, B], [C, D]] − s[[I, 0], [0, 0]], times
    the first nonzero Markov parameter (for stable poles and zeros the product of the
    factors cancels nothing), and the better of the two is kept.
    """
    return siso_transfer_functions([system])[0]


def siso_transfer_functions(systems) -> list[TransferFunction]:
    """:func:`siso_transfer_function` of each SISO realization, those of one order
    converted together in stacked arrays (each its own numbers, whatever the batch)."""
    out: list = [None] * len(systems)
    orders: dict = {}
    for i, system in enumerate(systems):
        orders.setdefault(system.states, []).append(i)
    for members in orders.values():
        stack = StateSpaceStack([systems[i] for i in members])
        nums, dens = _cramer(stack.a, stack.b[:, :, 0], stack.c[:, 0, :], stack.d[:, 0, 0])
        departures = _departure(stack, nums, dens)
        for k in np.flatnonzero(departures > _DEPARTURE):
            num = _from_roots(stack.a[k], stack.b[k], stack.c[k], stack.d[k, 0, 0])
            if num is not None and _departure(StateSpaceStack([systems[members[k]]]), num[None],
                                              dens[k:k + 1])[0] < departures[k]:
                nums[k] = num
        for i, num, den in zip(members, nums, dens):
            out[i] = TransferFunction(num, den)
    return out


# N/D departing from the realization's response by more than this (relative): N from roots
_DEPARTURE = 1e-9
_CHECK_POINTS = 24


def _departure(stack: StateSpaceStack, nums: np.ndarray, dens: np.ndarray) -> np.ndarray:
    """The largest |N/D − G|/|G| of each member over its poles' frequencies and a log
    grid across them (G by the realization; points where G vanishes left out)."""
    size, n = stack.a.shape[:2]
    if n == 0:
        return np.zeros(size)
    eigenvalues = np.linalg.eigvals(stack.a)
    poles = np.abs(eigenvalues)
    low = np.maximum(np.min(np.where(poles > 0.0, poles, np.inf), axis=1), 1e-300)
    high = np.maximum(np.max(poles, axis=1), low)
    low = np.where(np.isfinite(low), low, 1.0)
    grid = np.geomspace(0.1 * low, 10.0 * high, _CHECK_POINTS, axis=1)
    # each mode's resonance (its |Im λ|), nudged off a pole on the axis, where G is infinite
    resonance = np.abs(eigenvalues.imag) + np.maximum(np.abs(eigenvalues.real), 1e-3 * poles)
    omega = np.concatenate([grid, np.where(resonance > 0.0, resonance, grid[:, :1])], axis=1)
    owner = np.repeat(np.arange(size), omega.shape[1])
    exact = stack.response(owner, omega.ravel())[:, 0, 0].reshape(omega.shape)
    s = 1j * omega
    # Horner on each row (N and D share the layout: n + 1 coefficients)
    value_n, value_d = np.zeros_like(s), np.zeros_like(s)
    for j in range(n + 1):
        value_n = value_n * s + nums[:, j:j + 1]
        value_d = value_d * s + dens[:, j:j + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        error = np.abs(value_n / value_d - exact) / np.abs(exact)
    return np.max(np.where(np.isfinite(error), error, 0.0), axis=1)


def _from_roots(a, b, c, d) -> np.ndarray | None:
    """N's n + 1 coefficients (leading zeros for the relative degree) from the finite
    zeros of the system pencil and the first nonzero Markov parameter, on ŝ = s/2^e like
    :func:`_cramer`; None when the zeros cannot be told from the infinite ones."""
    from scipy.linalg import eigvals

    n = a.shape[0]
    largest = np.max(np.abs(np.linalg.eigvals(a)), initial=0.0)
    e = int(np.round(np.log2(largest))) if largest > 0.0 else 0
    a_hat, b_hat = np.ldexp(a, -e), np.ldexp(b, -e)
    pencil = np.block([[a_hat, b_hat], [c, np.array([[d]])]])
    mass = np.zeros((n + 1, n + 1))
    mass[:n, :n] = np.eye(n)
    alpha, beta = eigvals(pencil, mass, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-9 * np.abs(alpha)
    zeros = alpha[finite] / beta[finite]
    degree = n - zeros.size  # the relative degree
    if degree < 0:
        return None
    gain = d if degree == 0 else float((c @ np.linalg.matrix_power(a_hat, degree - 1) @ b_hat).item())
    if gain == 0.0:
        return None
    num = np.zeros(n + 1)
    num[degree:] = gain * np.real(np.poly(zeros)) if zeros.size else gain
    return np.ldexp(num, e * np.arange(n + 1))


def _cramer(a, b, c, d):
    """Numerators and denominators (rows) of G = C (sI − A)⁻¹ B + D for stacks of SISO
    realizations of one order n (see :func:`siso_transfer_function`)."""
    size, n = b.shape
    eigenvalues = np.linalg.eigvals(a) if n else np.zeros((size, 0), dtype=complex)
    # on ŝ = s/2^e with 2^e near the spectral radius, where A^k neither over- nor
    # underflows; a coefficient of ŝ^(n−k) times 2^(e·k) is that of s^(n−k) (exact)
    largest = np.max(np.abs(eigenvalues), axis=1, initial=0.0)
    with np.errstate(divide="ignore"):
        exponent = np.where(largest > 0.0, np.round(np.log2(np.where(largest > 0.0, largest, 1.0))),
                            0.0).astype(np.int64)
    a_hat = np.ldexp(a, -exponent[:, None, None])
    roots = (np.ldexp(eigenvalues.real, -exponent[:, None])
             + 1j * np.ldexp(eigenvalues.imag, -exponent[:, None]))
    den = np.ones((size, 1), dtype=complex)
    for k in range(n):  # times (ŝ − λ_k)
        den = np.concatenate([den, np.zeros((size, 1))], axis=1) - roots[:, k:k + 1] * \
            np.concatenate([np.zeros((size, 1)), den], axis=1)
    den = den.real
    markov = np.empty((size, n))
    column = np.ldexp(b, -exponent[:, None])
    for i in range(n):
        markov[:, i] = np.sum(c * column, axis=1)
        column = (a_hat @ column[:, :, None])[:, :, 0]
    num = d[:, None] * den
    for k in range(n):  # Σ_{j<=k} c_j·h_{k−j}, the coefficient of ŝ^(n−1−k)
        num[:, k + 1] += np.sum(den[:, :k + 1] * markov[:, k::-1], axis=1)
    powers = exponent[:, None] * np.arange(n + 1)
    return np.ldexp(num, powers), np.ldexp(den, powers)
