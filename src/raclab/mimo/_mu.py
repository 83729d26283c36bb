"""Bounds on the structured singular value μ_Δ(M) of a complex m×m matrix for diagonal
complex Δ = diag(δ_1, ..., δ_m): 1/μ is the size of the smallest such Δ with
det(I − ΔM) = 0.

* Upper bound (Doyle 1982): μ <= σ_max(D M D⁻¹) for every positive diagonal D; the bound
  is minimised over D = diag(e^x), in which it is convex (Sezginer & Overton 1990): in
  closed form for m = 2, by Nelder–Mead from Osborne's balancing beyond. For m <= 3 the
  minimum is μ.
* Lower bound: μ = max over unit-modulus diagonal Q of ρ(Q M) (Doyle 1982), so every Q
  gives one; the phases are searched on a grid per coordinate, then polished. Its
  eigenvalue λ of largest modulus gives the destabilising Δ = Q/λ (|δ_i| = 1/ρ).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

# log-scalings beyond e^±30 only chase a triangular M's limit max|M_ii|
_LOG_SCALE_BOUND = 30.0
_PHASE_GRID = np.linspace(0.0, 2.0 * np.pi, 73)[:-1]
_PHASE_SWEEPS = 3


def mu_upper_bounds(matrices: np.ndarray) -> np.ndarray:
    """min over positive diagonal D of σ_max(D M D⁻¹) for each m×m matrix of a stack
    (shape (..., m, m) -> (...))."""
    size = matrices.shape[-1]
    if size == 1:
        return np.abs(matrices[..., 0, 0])
    if size == 2:
        # det(DMD⁻¹) = det M, so σ_max² = (F + √(F² − 4|det M|²))/2 grows with
        # F = ‖DMD⁻¹‖_F² = |a|² + |e|² + |b|²t² + |c|²/t² (t = d1/d2), least at
        # t² = |c|/|b|: the optimal scaling in closed form
        a, b = matrices[..., 0, 0], matrices[..., 0, 1]
        c, e = matrices[..., 1, 0], matrices[..., 1, 1]
        frobenius = abs(a) ** 2 + abs(e) ** 2 + 2.0 * abs(b) * abs(c)
        det = abs(a * e - b * c)
        root = np.sqrt(np.maximum(frobenius ** 2 - 4.0 * det ** 2, 0.0))
        return np.sqrt(0.5 * (frobenius + root))
    flat = matrices.reshape((-1, size, size))
    return np.array([_scaled_minimum(m) for m in flat]).reshape(matrices.shape[:-2])


def _scaled_minimum(matrix: np.ndarray) -> float:
    """min over D of σ_max(D M D⁻¹) by Nelder–Mead in log D from Osborne's scaling."""
    def scaled(log_scales):
        d = np.exp(np.concatenate([[0.0], np.clip(log_scales, -_LOG_SCALE_BOUND,
                                                  _LOG_SCALE_BOUND)]))
        return np.linalg.norm(d[:, None] * matrix / d[None, :], 2)

    found = minimize(scaled, _osborne_start(matrix), method="Nelder-Mead",
                     options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000 * matrix.shape[0]})
    return float(min(found.fun, scaled(np.zeros(matrix.shape[0] - 1))))


def _osborne_start(matrix: np.ndarray) -> np.ndarray:
    """log D that balances the rows and columns of |M| (Osborne's iteration, a few sweeps):
    near the optimal scaling for most matrices."""
    magnitude = np.abs(matrix)
    log_d = np.zeros(matrix.shape[0])
    for _ in range(20):
        for i in range(matrix.shape[0]):
            off = np.arange(matrix.shape[0]) != i
            row = np.sum(magnitude[i, off] / np.exp(log_d[off]))
            column = np.sum(magnitude[off, i] * np.exp(log_d[off]))
            if row > 0.0 and column > 0.0:
                log_d[i] = 0.5 * np.log(column / row)
    return log_d[1:] - log_d[0]


def mu_lower_bound(matrix: np.ndarray) -> tuple[float, np.ndarray]:
    """max over unit-modulus diagonal Q of ρ(Q M), and the destabilising Δ = Q/λ."""
    mu, delta = mu_lower_bounds(matrix[None])
    return float(mu[0]), delta[0]


def mu_lower_bounds(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mu_lower_bound` of each m×m matrix of a stack (G, m, m): (G,) and (G, m).

    Up to two channels all matrices are searched together: the phase grid in one batch of
    eigenvalues, the polish by a golden-section search run on all of them in step."""
    size = matrices.shape[-1]
    if size > 2:
        found = [_lower_bound_of(matrix) for matrix in matrices]
        return (np.array([mu for mu, _ in found]),
                np.array([delta for _, delta in found]).reshape(matrices.shape[:-1]))
    phases = np.zeros(matrices.shape[:-1])
    if size == 2:
        # Q_1 = 1 (a common phase leaves ρ(QM) unchanged): θ_2 on the grid, then polished
        grid = np.abs(_radius(_PHASE_GRID[None, :], matrices[:, None]))
        start = _PHASE_GRID[np.argmax(grid, axis=1)]
        step = _PHASE_GRID[1]
        polished = golden_maximum(lambda t: np.abs(_radius(t, matrices)), start - step,
                                   start + step, 1e-12)
        better = np.abs(_radius(polished, matrices)) > np.abs(_radius(start, matrices))
        phases[:, 1] = np.where(better, polished, start)
    eigenvalue = _radius(phases[:, 1] if size == 2 else np.zeros(len(matrices)), matrices)
    q = np.exp(1j * phases)
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(eigenvalue[:, None] == 0.0, np.inf + 0j, q / eigenvalue[:, None])
    return np.abs(eigenvalue), delta


def _radius(theta, matrices) -> np.ndarray:
    """The eigenvalue of largest modulus of diag(1, e^{jθ})·M (of M itself for one
    channel), broadcast over the leading axes of ``theta`` and ``matrices``."""
    if matrices.shape[-1] == 1:
        return matrices[..., 0, 0] + 0.0 * theta
    scaled = matrices * np.stack([np.ones_like(theta), np.exp(1j * theta)], axis=-1)[..., :, None]
    eigenvalues = np.linalg.eigvals(scaled)
    return np.take_along_axis(eigenvalues, np.argmax(np.abs(eigenvalues), axis=-1)[..., None],
                              axis=-1)[..., 0]


def golden_maximum(function, low, high, tolerance) -> np.ndarray:
    """Where ``function`` (of an array of points, one per member) is largest in each
    [low, high], by golden-section search run on every member in step, to ``tolerance``
    (one, or one per member; the best point seen is returned). Each member takes its own
    number of steps, so its result does not depend on the others."""
    ratio = 0.5 * (np.sqrt(5.0) - 1.0)
    width = np.asarray(high - low, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        needed = np.where(width > tolerance, np.ceil(np.log(tolerance / width) / np.log(ratio)), 0)
    c, d = high - ratio * (high - low), low + ratio * (high - low)
    fc, fd = function(c), function(d)
    best = np.where(fc >= fd, c, d)
    best_value = np.maximum(fc, fd)
    for step in range(int(min(np.max(needed, initial=0), 200))):
        active = step < needed
        left = fc >= fd  # the maximum lies in [low, d]
        low, high = np.where(left, low, c), np.where(left, d, high)
        c, d = (np.where(left, high - ratio * (high - low), d),
                np.where(left, c, low + ratio * (high - low)))
        new = np.where(left, c, d)
        value = function(new)
        fc, fd = np.where(left, value, fd), np.where(left, fc, value)
        improved = active & (value > best_value)
        best, best_value = np.where(improved, new, best), np.where(improved, value, best_value)
    return best


def frequency_maximum(function, low, high) -> tuple[np.ndarray, np.ndarray]:
    """Where ``function`` (of one frequency per member, rad/s) is largest in each
    [low, high]: :func:`golden_maximum` on log ω, or on ω where the interval starts at 0,
    to 1e-12 (relative on ω), all members in step. Returns (ω, the value there)."""
    logarithmic = low > 0.0
    with np.errstate(divide="ignore"):
        lo = np.where(logarithmic, np.log(np.where(logarithmic, low, 1.0)), low)
        hi = np.where(logarithmic, np.log(high), high)

    def omega(x):
        return np.where(logarithmic, np.exp(np.where(logarithmic, x, 0.0)), x)

    x = golden_maximum(lambda x: function(omega(x)), lo, hi,
                       np.where(logarithmic, 1e-12, 1e-12 * high))
    return omega(x), function(omega(x))


def _lower_bound_of(matrix: np.ndarray) -> tuple[float, np.ndarray]:
    """mu_lower_bound of one matrix of three channels or more (Nelder–Mead polish)."""
    size = matrix.shape[0]

    def radius(phases):
        eigenvalues = np.linalg.eigvals(np.exp(1j * phases)[:, None] * matrix)
        return eigenvalues[np.argmax(np.abs(eigenvalues))]

    phases = np.zeros(size)
    for _ in range(_PHASE_SWEEPS):
        for i in range(1, size):  # Q_1 = 1: a common phase leaves ρ(QM) unchanged
            trial = np.repeat(phases[None, :], _PHASE_GRID.size, axis=0)
            trial[:, i] = _PHASE_GRID
            products = np.exp(1j * trial)[:, :, None] * matrix
            phases = trial[np.argmax(np.max(np.abs(np.linalg.eigvals(products)), axis=1))]
    found = minimize(lambda t: -abs(radius(np.concatenate([[0.0], t]))), phases[1:],
                     method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14})
    polished = np.concatenate([[0.0], found.x])
    if abs(radius(polished)) > abs(radius(phases)):
        phases = polished
    eigenvalue = radius(phases)
    if eigenvalue == 0.0:
        return 0.0, np.full(size, np.inf + 0j)
    return float(abs(eigenvalue)), np.exp(1j * phases) / eigenvalue
