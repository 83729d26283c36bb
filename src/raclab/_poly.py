"""Compiled polynomial kernels: every real root of a real polynomial in an interval.

Frequency-domain margins reduce to real roots of polynomials in x = ω² (see margins.py).
``real_roots`` finds all of them without a grid: by Rolle's theorem the real roots of p'
split the interval into pieces on which p is monotone, so each piece holds at most one
root, found by a safeguarded Newton/bisection iteration to machine precision. The roots
of p' are found the same way from p'', down to a linear polynomial. A root that is also a
critical point (p touches zero) is caught where |p| is at rounding level at that point.

Polynomials here are stored lowest power first (ascending), unlike the public API.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_EPS = 2.220446049250313e-16


@njit(cache=True)
def poly_eval(p, degree, x):
    value = 0.0
    for i in range(degree, -1, -1):
        value = value * x + p[i]
    return value


@njit(cache=True)
def _eval_scale(p, degree, x):
    """Sum of |p_i||x|^i: the size rounding errors in poly_eval are measured against."""
    value = 0.0
    ax = abs(x)
    for i in range(degree, -1, -1):
        value = value * ax + abs(p[i])
    return value


@njit(cache=True)
def trimmed_degree(p):
    degree = p.shape[0] - 1
    while degree > 0 and p[degree] == 0.0:
        degree -= 1
    return degree


@njit(cache=True)
def poly_mul(a, b):
    out = np.zeros(a.shape[0] + b.shape[0] - 1)
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            out[i + j] += a[i] * b[j]
    return out


@njit(cache=True)
def poly_combine(a, ca, b, cb):
    """ca·a + cb·b, with coefficients that cancel to rounding level set to exactly zero.

    Exact zeros matter at the top: a leading coefficient left at 1e-17 instead of 0 would
    create a spurious root near 1e16.
    """
    n = max(a.shape[0], b.shape[0])
    out = np.zeros(n)
    for i in range(n):
        ta = ca * a[i] if i < a.shape[0] else 0.0
        tb = cb * b[i] if i < b.shape[0] else 0.0
        value = ta + tb
        if abs(value) <= 64.0 * _EPS * (abs(ta) + abs(tb)):
            value = 0.0
        out[i] = value
    return out


@njit(cache=True)
def poly_derivative(p, degree):
    out = np.zeros(max(degree, 1))
    for i in range(1, degree + 1):
        out[i - 1] = i * p[i]
    return out


@njit(cache=True)
def _value_and_slope(p, degree, x):
    value = 0.0
    slope = 0.0
    for i in range(degree, -1, -1):
        slope = slope * x + value
        value = value * x + p[i]
    return value, slope


@njit(cache=True)
def _bracketed_root(p, degree, a, b, fa):
    """The single root of p in [a, b] where p(a) and p(b) differ in sign."""
    x = 0.5 * (a + b)
    step = b - a
    step_before = step
    for _ in range(200):
        fx, slope = _value_and_slope(p, degree, x)
        if fx == 0.0:
            return x
        if (fx < 0.0) == (fa < 0.0):
            a = x
            fa = fx
        else:
            b = x
        if b - a <= 2.0 * _EPS * max(abs(a), abs(b)) + 1e-300:
            break
        # Newton where it stays inside the bracket and its steps at least halve every two
        # iterations (rtsafe's rule), bisection otherwise: far from the root of a high-degree
        # polynomial Newton only shrinks x by a factor 1 − 1/degree per step, too slow for a
        # bracket as wide as the Cauchy bound
        newton = x - fx / slope if slope != 0.0 else a
        if a < newton < b and 2.0 * abs(newton - x) <= step_before:
            step_before = step
            step = abs(newton - x)
            x = newton
        else:
            step_before = step
            step = 0.5 * (b - a)
            x = 0.5 * (a + b)
    return 0.5 * (a + b)


@njit(cache=True)
def real_roots(p, lo, hi):
    """All real roots of p (ascending coefficients) in [lo, hi], sorted, as a new array.

    Roots closer together than the rounding level of p may be reported once.
    """
    degree = trimmed_degree(p)
    out = np.empty(max(degree, 1))
    if degree == 0:
        return out[:0]
    # chain[l] holds the l-th derivative; start from the linear one and climb back up.
    chain = np.zeros((degree, degree + 1))
    chain[0, :degree + 1] = p[:degree + 1]
    for level in range(1, degree):
        d = degree - level + 1
        for i in range(1, d + 1):
            chain[level, i - 1] = i * chain[level - 1, i]
    critical = np.empty(degree)
    found = np.empty(degree)
    n_critical = 0
    for level in range(degree - 1, -1, -1):
        q = chain[level]
        d = degree - level
        n_found = 0
        a = lo
        fa = poly_eval(q, d, a)
        if fa == 0.0:
            found[n_found] = a
            n_found += 1
        for k in range(n_critical + 1):
            b = critical[k] if k < n_critical else hi
            if b <= a:
                continue
            fb = poly_eval(q, d, b)
            if fb == 0.0 or abs(fb) <= 8.0 * _EPS * _eval_scale(q, d, b) and k < n_critical:
                # A root at a critical point (a touching root), or exactly at b.
                if n_found == 0 or found[n_found - 1] != b:
                    found[n_found] = b
                    n_found += 1
                fb = 0.0
            elif fa != 0.0 and (fa < 0.0) != (fb < 0.0):
                found[n_found] = _bracketed_root(q, d, a, b, fa)
                n_found += 1
            a = b
            fa = fb
            if n_found == d:
                break
        critical[:n_found] = found[:n_found]
        n_critical = n_found
    out[:n_critical] = critical[:n_critical]
    return out[:n_critical]


@njit(cache=True)
def root_bound(p):
    """Cauchy's bound: every root of p has modulus below it."""
    degree = trimmed_degree(p)
    lead = abs(p[degree])
    bound = 0.0
    for i in range(degree):
        bound = max(bound, abs(p[i]) / lead)
    return 1.0 + bound


@njit(cache=True)
def positive_roots(p):
    """All real roots of p in (0, ∞), sorted."""
    degree = trimmed_degree(p)
    if degree == 0:
        return np.empty(0)
    roots = real_roots(p, 0.0, root_bound(p))
    n = 0
    for i in range(roots.shape[0]):
        if roots[i] > 0.0:
            roots[n] = roots[i]
            n += 1
    return roots[:n]


@njit(cache=True)
def split_on_imaginary_axis(descending):
    """Write P(jω) = R(x) + jω·I(x) with x = ω²; return (R, I) ascending in x.

    ``descending`` are the s-domain coefficients, highest power first.
    """
    n = descending.shape[0]
    size = n // 2 + 1
    real = np.zeros(size)
    imag = np.zeros(size)
    for k in range(n):
        c = descending[n - 1 - k]
        i = k // 2
        sign = 1.0 if i % 2 == 0 else -1.0
        if k % 2 == 0:
            real[i] += sign * c
        else:
            imag[i] += sign * c
    return real, imag


@njit(cache=True)
def squared_magnitude(real, imag):
    """|P(jω)|² = R² + x·I² as an ascending polynomial in x."""
    rr = poly_mul(real, real)
    ii = poly_mul(imag, imag)
    out = np.zeros(max(rr.shape[0], ii.shape[0] + 1))
    out[:rr.shape[0]] += rr
    out[1:ii.shape[0] + 1] += ii
    return out


def trim_leading_zeros(descending: np.ndarray) -> np.ndarray:
    """Drop the leading zero coefficients of a highest-first vector (keeps one entry)."""
    nonzero = np.flatnonzero(descending)
    return descending[nonzero[0]:] if nonzero.size else descending[-1:]
