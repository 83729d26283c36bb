"""The worst point of a function over a box: a grid, then a bounded local search.

Frozen families (:mod:`raclab.design`) and the slow-variation bound
(:mod:`raclab.certificates`) both estimate a supremum over a box Ω of parameters this way:
evaluate a grid whose axes include the corners, then search the grid cells around the worst
grid point for a worse value. Both are estimates of the supremum, never a bound on it.

The local search works in the unit cube of those cells. On one axis it is the bounded Brent
method; on several, Nelder–Mead: the figures searched (margins that switch crossovers, the
spectral norm of ∂P/∂θ) are only piecewise smooth, and a simplex method needs no gradient
where a finite-difference one would be wrong. Every value the search evaluates is kept, so
the result is never better than the grid's worst.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

#: values beyond this many times the start's scale are clipped for the optimizer only
_CLIP = 1.0e6


def grid_points(base: np.ndarray, free, axes) -> np.ndarray:
    """Rows θ: ``base`` with the ``free`` entries over the mesh of ``axes`` (C order)."""
    free = list(free)
    count = int(np.prod([axis.size for axis in axes])) if axes else 1
    theta = np.tile(np.asarray(base, dtype=float), (count, 1))
    if axes:
        mesh = np.meshgrid(*axes, indexing="ij")
        for j, column in zip(free, mesh):
            theta[:, j] = column.ravel()
    return theta


def refine_maximum(value, start: np.ndarray, start_value: float, free, axes, row: int):
    """A larger ``value(θ)`` near the grid point ``start`` (row ``row`` of ``grid_points``).

    Parameters
    ----------
    value : callable
        θ (a full parameter vector) → float; NaN counts as no improvement and ``inf`` is a
        valid (worst possible) answer.
    start : ndarray
        The grid point, whose value is ``start_value`` (finite).
    free, axes
        As given to :func:`grid_points`: the search stays within the grid cells next to
        ``start`` along each free axis.
    row : int
        The index of ``start`` among the grid rows.

    Returns
    -------
    best_value : float
        The largest value evaluated, ``start_value`` if none was larger.
    best_theta : ndarray
        Where it was evaluated (``start`` itself when nothing was larger).
    """
    index = np.unravel_index(row, tuple(axis.size for axis in axes))
    low = np.array([axis[max(i - 1, 0)] for axis, i in zip(axes, index)])
    high = np.array([axis[min(i + 1, axis.size - 1)] for axis, i in zip(axes, index)])
    moving = high > low              # an axis of one value has nothing to search
    searched = [j for j, move in zip(free, moving) if move]
    low, width = low[moving], (high - low)[moving]
    best = {"value": start_value, "theta": np.array(start, dtype=float)}
    if not searched:
        return best["value"], best["theta"]
    # a power of two: the optimizer sees the values scaled exactly, near ±1 at the start
    scale = math.ldexp(1.0, math.frexp(start_value)[1]) if start_value != 0 else 1.0
    cap = (abs(start_value) + _CLIP) / scale

    def theta_of(u):
        theta = np.array(start, dtype=float)
        theta[searched] = low + np.clip(u, 0.0, 1.0) * width
        return theta

    def objective(u):
        theta = theta_of(np.atleast_1d(u))
        found = float(value(theta))
        if found > best["value"]:
            best["value"], best["theta"] = found, theta
        # finite for the optimizer; the recorded best keeps the true value
        return cap if math.isnan(found) else float(np.clip(-found / scale, -cap, cap))

    if len(searched) == 1:
        optimize.minimize_scalar(objective, bounds=(0.0, 1.0), method="bounded",
                                 options={"xatol": 1e-10, "maxiter": 200})
    else:
        u0 = (np.asarray(start, dtype=float)[searched] - low) / width
        # a simplex one cell wide, pointing into the box (the default's 5 % of u0, or
        # 0.00025 at u0 = 0, would start degenerate on a box face)
        simplex = np.vstack([u0, u0 + np.diag(np.where(u0 <= 0.5, 0.5, -0.5))])
        # converged when the values agree to 1e-12 of the start's scale; the location is
        # not asked to converge (xatol: the whole cell), or a parameter the figure ignores
        # would keep the simplex shrinking along it for nothing
        optimize.minimize(objective, u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * u0.size,
                          options={"initial_simplex": simplex, "xatol": 1.0, "fatol": 1e-12,
                                   "maxiter": 2000})
    return best["value"], best["theta"]
