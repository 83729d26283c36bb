"""Compiled polynomial kernels: real roots, root counts in the half-planes, exact scaling.

Frequency-domain margins reduce to real roots of polynomials in x = ω² (see margins.py).

* ``real_roots`` finds every real root in an interval without a grid: by Rolle's theorem
  the real roots of p' split the interval into pieces on which p is monotone, so each
  piece holds at most one root. The roots of p' are found the same way from p'', down to
  a linear polynomial. A root that is also a critical point (p touches zero) is caught
  where |p| is at rounding level at that point.
* ``_bracketed_root`` refines a sign change by Newton's method safeguarded with bisection
  on the *bit patterns* of the bracket ends (the ordinal midpoint): a bracket of any width,
  [0, 1e300] included, shrinks to adjacent doubles in at most 64 bisections, so a root is
  never returned unconverged, and the work per root is bounded with no iteration cap.
* ``positive_roots`` first applies Descartes' rule of signs (no sign change, no root).
* ``half_plane_counts`` counts the roots of P(s) in the open right half-plane and on the
  imaginary axis from the argument of P(jω) = R(x) + jω·I(x): the curve changes quadrant
  only at the real roots of R and I, so the quadrant sequence between them gives the net
  turn (Hermite-Biehler, Cauchy index) — with no pivot to vanish and no tolerance tied to
  the scale of the coefficients.
* ``balance`` substitutes s = 2^e·ŝ and divides N and D by 2^g. Powers of two make the
  substitution exact, so nothing is lost; they keep every intermediate polynomial
  (squares, products) inside the range of double precision whatever the time constants.

Polynomials in x are stored lowest power first (ascending); polynomials in s highest power
first (descending), as in numpy and the public API.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, objmode

from ._threads import run_in_parts
from .errors import invalid_value

_EPS = 2.220446049250313e-16
# |log2| spread of the balanced coefficients of N and D beyond which squares and products
# of the x-polynomials (up to fourth powers of coefficients) could leave double range
MAX_SPREAD_LOG2 = 400.0


@njit(cache=True)
def poly_eval(p, degree, x):
    value = 0.0
    for i in range(degree, -1, -1):
        value = value * x + p[i]
    return value


@njit(cache=True)
def _value_and_scale(p, degree, x):
    """p(x) and Σ|p_i||x|^i in one pass."""
    value = 0.0
    scale = 0.0
    ax = abs(x)
    for i in range(degree, -1, -1):
        value = value * x + p[i]
        scale = scale * ax + abs(p[i])
    return value, scale


@njit(cache=True)
def trimmed_degree(p):
    """The degree of an ascending polynomial without its zero top coefficients (0 for p = 0)."""
    degree = p.shape[0] - 1
    while degree > 0 and p[degree] == 0.0:
        degree -= 1
    return degree


@njit(cache=True)
def leading_index(descending):
    """The index of the first nonzero coefficient of a descending polynomial (the last
    index for p = 0): ``trimmed_degree`` for the other storage order. (Not written as
    ``trimmed_degree`` of a reversed view: that would compile it a second time, for a
    non-contiguous array.)"""
    first = 0
    while first < descending.shape[0] - 1 and descending[first] == 0.0:
        first += 1
    return first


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
def value_and_slope(p, degree, x):
    """p(x) and p'(x) (Horner)."""
    value = 0.0
    slope = 0.0
    for i in range(degree, -1, -1):
        slope = slope * x + value
        value = value * x + p[i]
    return value, slope


@njit(cache=True)
def ordinal_midpoint(a, b, scratch):
    """The double halfway between a and b in bit pattern (0 <= a < b): a bisection step
    that halves a bracket's width in ulps whatever its width in value."""
    scratch[0] = a
    scratch[1] = b
    bits = scratch.view(np.int64)
    bits[0] = bits[0] + (bits[1] - bits[0]) // 2
    return scratch[0]


@njit(cache=True)
def ulps_between(a, b, scratch):
    scratch[0] = a
    scratch[1] = b
    bits = scratch.view(np.int64)
    return bits[1] - bits[0]


@njit(cache=True)
def _bracketed_root(p, degree, a, b, fa, fb, scratch):
    """The root of p in [a, b] (0 <= a < b) where p(a) = fa and p(b) = fb differ in sign.

    A Newton step is taken while it stays inside the bracket and is at most half the
    previous one (rtsafe's rule); otherwise the ordinal midpoint, which halves the width in
    ulps. The loop ends when Newton's correction is below rounding, p(x) = 0, or a and b
    are adjacent doubles: it cannot stop early, and its work is bounded (a run of halving
    Newton steps spans at most the binary orders between the bracket's width and the
    rounding of its ends, a run of bisections 64).
    """
    x = ordinal_midpoint(a, b, scratch)
    before = b - a
    while True:
        fx, slope = value_and_slope(p, degree, x)
        if fx == 0.0:
            return x
        if (fx < 0.0) == (fa < 0.0):
            a, fa = x, fx
        else:
            b, fb = x, fx
        if ulps_between(a, b, scratch) <= 1:
            return a if abs(fa) <= abs(fb) else b
        newton = x - fx / slope if slope != 0.0 else -1.0
        step = abs(newton - x)
        if a < newton < b and step <= 0.5 * before:
            if step <= 4.0 * _EPS * abs(x):
                return newton  # the correction is below rounding: converged
            x, before = newton, step
        else:
            x, before = ordinal_midpoint(a, b, scratch), b - a


@njit(cache=True)
def real_roots(p, lo, hi):
    """All real roots of p (ascending coefficients) in [lo, hi] (0 <= lo), sorted.

    Roots closer together than the rounding level of p may be reported once.
    """
    degree = trimmed_degree(p)
    if degree <= 1:
        # one correctly rounded division
        root = -p[0] / p[1] if degree == 1 else math.nan
        out = np.empty(1)
        out[0] = root
        return out[:1] if lo <= root <= hi else out[:0]
    # one workspace: the derivative chain, the critical points, the roots found, scratch
    work = np.zeros(degree * (degree + 1) + 2 * degree + 2)
    chain = work[:degree * (degree + 1)].reshape((degree, degree + 1))
    critical = work[degree * (degree + 1):degree * (degree + 2)]
    found = work[degree * (degree + 2):degree * (degree + 3)]
    scratch = work[degree * (degree + 3):]
    # chain[l] holds the l-th derivative; start from the linear one and climb back up.
    for i in range(degree + 1):  # loops, not slice assignment: its error path compiles for 4 s
        chain[0, i] = p[i]
    for level in range(1, degree):
        d = degree - level + 1
        for i in range(1, d + 1):
            chain[level, i - 1] = i * chain[level - 1, i]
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
            fb, scale = _value_and_scale(q, d, b)
            if fb == 0.0 or abs(fb) <= 8.0 * _EPS * scale and k < n_critical:
                # A root at a critical point (a touching root), or exactly at b.
                if n_found == 0 or found[n_found - 1] != b:
                    found[n_found] = b
                    n_found += 1
                fb = 0.0
            elif fa != 0.0 and (fa < 0.0) != (fb < 0.0):
                found[n_found] = _bracketed_root(q, d, a, b, fa, fb, scratch)
                n_found += 1
            a = b
            fa = fb
            if n_found == d:
                break
        for i in range(n_found):
            critical[i] = found[i]
        n_critical = n_found
    return critical[:n_critical]


@njit(cache=True)
def root_bound(p):
    """Fujiwara's bound, every root's modulus below 2·max |p_i/p_n|^(1/(n−i)) (the constant
    term halved), rounded up to a power of two from the binary exponents (cheap, and it
    cannot overflow for balanced polynomials)."""
    degree = trimmed_degree(p)
    _, lead = math.frexp(p[degree])
    largest = -1100
    for i in range(degree):
        if p[i] != 0.0:
            _, exponent = math.frexp(p[i])
            # |p_i/p_n| < 2^(e_i − e_n + 1)
            power = exponent - lead + 1 - (1 if i == 0 else 0)
            largest = max(largest, -((-power) // (degree - i)))  # ceil
    if largest == -1100:
        return 1.0
    return math.ldexp(1.0, min(largest + 1, 1023))


@njit(cache=True)
def positive_roots(p):
    """All real roots of p in (0, ∞), sorted.

    Descartes' rule of signs settles a common case exactly before any isolation: with no
    sign change in the coefficients there is no positive root.
    """
    degree = trimmed_degree(p)
    if degree == 0:
        return np.empty(0)
    last = 0.0
    for i in range(degree + 1):
        if p[i] != 0.0:
            if last != 0.0 and (p[i] < 0.0) != (last < 0.0):
                break
            last = p[i]
    else:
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
    for i in range(rr.shape[0]):  # loops: slice assignment's error path compiles for 4 s
        out[i] += rr[i]
    for i in range(ii.shape[0]):
        out[i + 1] += ii[i]
    return out


@njit(cache=True)
def parts_squared(real, imag, x):
    """R(x)² + x·I(x)² from the parts: |P(jω)|² without the cancellation of the expanded
    square (which loses digits where |P(jω)| is small against its terms)."""
    r = poly_eval(real, real.shape[0] - 1, x)
    i = poly_eval(imag, imag.shape[0] - 1, x)
    return r * r + x * i * i


@njit(cache=True)
def prefer_end_points(best, best_x, at_zero, at_infinity):
    """A peak within rounding of the value at ω = 0 or of the limit at ∞ is that end point:
    an interior maximum found there by rounding has a meaningless frequency."""
    if 0.0 < best_x < math.inf:
        if at_zero >= best * (1.0 - 32.0 * _EPS):
            return at_zero, 0.0
        if at_infinity >= best * (1.0 - 32.0 * _EPS):
            return at_infinity, math.inf
    return best, best_x


# ---------------------------------------------------------------------------------------
# roots in the half-planes
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _vanishes(p, x):
    """p(x) is zero within the rounding of its evaluation at a root x known to about 4 ulps."""
    degree = trimmed_degree(p)
    value, scale = _value_and_scale(p, degree, x)
    _, slope = value_and_slope(p, degree, x)
    return abs(value) <= 64.0 * _EPS * (scale + abs(slope) * abs(x))


@njit(cache=True)
def _lowest_sign(p):
    """The sign of p just above x = 0: that of its lowest nonzero coefficient."""
    for c in p:
        if c != 0.0:
            return 1 if c > 0.0 else -1
    return 0


@njit(cache=True)
def _sign(value):
    return 1 if value > 0.0 else (-1 if value < 0.0 else 0)


@njit(cache=True)
def _quadrant(sign_real, sign_imag):
    """0..3 counter-clockwise from the open first quadrant."""
    if sign_imag > 0:
        return 0 if sign_real > 0 else 1
    return 3 if sign_real > 0 else 2


def _rhp_of_companion(descending, axis) -> int:
    """Right-half-plane roots from the companion matrix (numpy), the ``axis`` roots nearest
    the axis set aside."""
    roots = np.roots(descending)
    return int(np.count_nonzero(roots[np.argsort(np.abs(roots.real))[axis:]].real > 0.0))


@njit(cache=True)
def _rhp_by_eigenvalues(descending, axis):
    """:func:`_rhp_of_companion`, called in object mode. Used only where the quadrant
    sequence is degenerate (an axis root passed along a coordinate axis) or inconsistent,
    which exact isolation should not give: numba's own np.roots and argsort would cost
    6 s of compile for this rare path."""
    with objmode(rhp="int64"):
        rhp = _rhp_of_companion(descending, axis)
    return rhp


@njit(cache=True)
def ascending_order(values):
    """Indices that sort ``values`` ascending, equal values in their order (an insertion
    sort: the arrays are a polynomial's roots, and numba's quicksort costs 2 s of compile)."""
    order = np.arange(values.shape[0])
    for i in range(1, values.shape[0]):
        current = order[i]
        j = i
        while j > 0 and values[order[j - 1]] > values[current]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = current
    return order


@njit(cache=True)
def half_plane_counts(descending):
    """(open right-half-plane roots, imaginary-axis roots, smallest axis frequency) of a
    real polynomial, highest power first. The frequency is inf when no root is on the axis.

    Roots at s = 0 are the trailing zero coefficients. For Q = P/s^m, P(jω) = R + jωI turns
    by (π/2)(n_left − n_right) over ω in [0, ∞), not counting the half-turn jump at each
    axis root jb (a common root of R and I at x = b²: R and I vanish there within rounding).
    The turn is read from the quadrant of Q(jω) on each interval between the roots of R and
    I (signs sampled inside, exact signs at 0⁺ and ∞), so it is exact once the roots are.
    """
    first = 0
    while first < descending.shape[0] - 1 and descending[first] == 0.0:
        first += 1
    c = descending[first:]
    degree = c.shape[0] - 1
    at_origin = 0
    while at_origin < degree and c[degree - at_origin] == 0.0:
        at_origin += 1
    n = degree - at_origin
    axis_x = 0.0 if at_origin > 0 else math.inf
    if n == 0:
        return 0, at_origin, math.sqrt(axis_x)
    q = c[:c.shape[0] - at_origin]
    real, imag = split_on_imaginary_axis(q)
    imag_zero = True
    for v in imag:
        if v != 0.0:
            imag_zero = False
    roots_r = positive_roots(real)
    roots_i = np.empty(0) if imag_zero else positive_roots(imag)
    # break points: every root of R and I; a root of one where the other vanishes is an
    # axis root (kind 2), and the matching root of the other is dropped
    size = roots_r.shape[0] + roots_i.shape[0]
    xs = np.empty(size)
    kinds = np.empty(size, dtype=np.int64)
    used_r = np.zeros(roots_r.shape[0], dtype=np.bool_)
    count = 0
    for x in roots_i:
        kind = 1
        if _vanishes(real, x):
            kind = 2
            nearest = -1
            for j in range(roots_r.shape[0]):
                if not used_r[j] and (nearest < 0 or abs(roots_r[j] - x) < abs(roots_r[nearest] - x)):
                    nearest = j
            if nearest >= 0 and abs(roots_r[nearest] - x) <= 1e-6 * x:
                used_r[nearest] = True
        xs[count] = x
        kinds[count] = kind
        count += 1
    for j in range(roots_r.shape[0]):
        if used_r[j]:
            continue
        xs[count] = roots_r[j]
        kinds[count] = 2 if (imag_zero or _vanishes(imag, roots_r[j])) else 0
        count += 1
    order = ascending_order(xs[:count])
    xs = xs[:count][order]
    kinds = kinds[:count][order]
    # signs of R and I on each of the count + 1 intervals
    sr = np.empty(count + 1, dtype=np.int64)
    si = np.empty(count + 1, dtype=np.int64)
    for k in range(count + 1):
        if k == count:
            sr[k] = _sign(real[trimmed_degree(real)])
            si[k] = _sign(imag[trimmed_degree(imag)])
        elif k == 0:
            sr[k] = _sign(real[0])
            si[k] = _lowest_sign(imag)
        else:
            mid = math.sqrt(xs[k - 1]) * math.sqrt(xs[k])
            sr[k] = _sign(poly_eval(real, real.shape[0] - 1, mid))
            si[k] = _sign(poly_eval(imag, imag.shape[0] - 1, mid))
    if count > 0:
        sr[0] = _sign(real[0])  # R(0) = Q(0) != 0, exact
    axis = at_origin
    consistent = True
    for k in range(count):
        if kinds[k] != 2:
            continue
        axis_x = min(axis_x, xs[k])
        if imag_zero:
            # Q even, on the real axis: a sign change of R is a simple pair ±jb
            axis += 2 if sr[k] != sr[k + 1] else 4
        else:
            # a simple pair changes quadrant by 2; no change means an even multiplicity
            step = (_quadrant(sr[k + 1], si[k + 1]) - _quadrant(sr[k], si[k])) % 4
            axis += 4 if step == 0 else 2
            consistent = consistent and step % 2 == 0
    off_axis = n - (axis - at_origin)
    if imag_zero:
        # Q even: its roots pair as ±s, so those off the axis split evenly
        if off_axis < 0 or off_axis % 2:
            return _rhp_by_eigenvalues(c, axis), axis, math.sqrt(axis_x)
        return off_axis // 2, axis, math.sqrt(axis_x)
    for k in range(count + 1):
        consistent = consistent and sr[k] != 0 and si[k] != 0
    if not consistent:
        return _rhp_by_eigenvalues(c, axis), axis, math.sqrt(axis_x)
    # net turn in half-quarters: ±1 from the real axis at ω = 0 into the first interval,
    # ±2 per crossing of a coordinate axis, ±1 into the direction at ∞
    half = 1 if _quadrant(sr[0], si[0]) == (0 if real[0] > 0.0 else 2) else -1
    for k in range(count):
        step = (_quadrant(sr[k + 1], si[k + 1]) - _quadrant(sr[k], si[k])) % 4
        if step == 1:
            half += 2
        elif step == 3:
            half -= 2
        elif step == 2 and kinds[k] != 2:
            consistent = False
    end = (n + (2 if q[0] < 0.0 else 0)) % 4
    half += 1 if end == (_quadrant(sr[count], si[count]) + 1) % 4 else -1
    rhp2 = off_axis - half // 2
    if not consistent or half % 2 or rhp2 < 0 or rhp2 % 2:
        return _rhp_by_eigenvalues(c, axis), axis, math.sqrt(axis_x)
    return rhp2 // 2, axis, math.sqrt(axis_x)


# ---------------------------------------------------------------------------------------
# exact scaling (compiled, over a batch)
# ---------------------------------------------------------------------------------------
def balance(num: np.ndarray, den: np.ndarray, name: str = "loop"):
    """Exact power-of-two scaling of each row of N/D (highest power first, same widths).

    Substitutes s = 2^e·ŝ and divides both polynomials by 2^g, with e from a least-squares
    fit of log2|c_k| against the power k over the nonzero coefficients of N and D together
    (so that they neither grow nor shrink with k) and g centring them about 1. Returns
    (num_hat, den_hat, e): L̂(ŝ) = L(2^e·ŝ), so frequencies of L̂ times 2^e are those of L.

    Raises InvalidValueError naming ``name`` when the balanced coefficients still span
    more than 2^400 (about 1e120): double precision cannot then hold |L(jω)|².
    """
    width = den.shape[1]
    coefficients = np.ascontiguousarray(np.concatenate([num, den], axis=1), dtype=float)
    scaled = np.empty_like(coefficients)
    e = np.empty(coefficients.shape[0], dtype=np.int64)
    spread = np.empty(coefficients.shape[0])
    run_in_parts(_balance_rows, coefficients.shape[0], coefficients, width, scaled, e, spread,
                 serial_below=20_000)
    if np.any(spread > MAX_SPREAD_LOG2):
        i = int(np.argmax(spread))
        member = f" (member {i})" if num.shape[0] > 1 else ""
        raise invalid_value(
            name, "coefficients that double precision can hold once frequency-scaled: at "
            f"most 1e120 between the largest and smallest of N and D together{member}",
            f"a spread of 1e{spread[i] * math.log10(2.0):.0f}")
    return (np.ascontiguousarray(scaled[:, :width]), np.ascontiguousarray(scaled[:, width:]), e)


@njit(cache=True, nogil=True)
def _balance_rows(first, last, coefficients, width, scaled, e_out, spread_out):
    """:func:`balance` of rows ``first`` to ``last`` of [N D]. The sums are numpy's
    (``_row_sum``), so that the exponents are those of the numpy form this replaced, to
    the bit, even where the fit's slope is a tie between two integers."""
    m = coefficients.shape[1]
    powers = np.empty(m)
    logs = np.empty(m)
    mask = np.empty(m)
    dk = np.empty(m)
    work = np.empty(m)
    for i in range(m):
        powers[i] = float(width - 1 - i % width)
    for r in range(first, last):
        c = coefficients[r]
        count = 0
        for i in range(m):
            nonzero = c[i] != 0.0
            logs[i] = math.log2(abs(c[i])) if nonzero else 0.0
            mask[i] = 1.0 if nonzero else 0.0
            count += nonzero
        for i in range(m):
            work[i] = powers[i] * mask[i]
        k_mean = _row_sum(work) / count
        for i in range(m):
            work[i] = logs[i] * mask[i]
        log_mean = _row_sum(work) / count
        for i in range(m):
            dk[i] = (powers[i] - k_mean) * mask[i]
            work[i] = dk[i] * dk[i]
        variance = _row_sum(work)
        for i in range(m):
            work[i] = dk[i] * (logs[i] - log_mean)
        covariance = _row_sum(work)
        e = int(np.rint(-(covariance / variance))) if variance > 0.0 else 0
        high, low = -math.inf, math.inf
        for i in range(m):
            if c[i] != 0.0:
                shifted = logs[i] + powers[i] * e
                high, low = max(high, shifted), min(low, shifted)
        g = int(np.rint(0.5 * (high + low)))
        for i in range(m):
            scaled[r, i] = math.ldexp(c[i], int(powers[i]) * e - g)
        e_out[r] = e
        spread_out[r] = high - low


@njit(cache=True)
def _row_sum(v):
    """Σ v as numpy's add.reduce sums a contiguous row: in order below 8 terms, else in 8
    interleaved partial sums joined pairwise (its pairwise summation, up to 128 terms)."""
    n = v.shape[0]
    if n < 8:
        total = 0.0
        for i in range(n):
            total += v[i]
        return total
    r0, r1, r2, r3, r4, r5, r6, r7 = v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]
    i = 8
    while i < n - n % 8:
        r0, r1, r2, r3 = r0 + v[i], r1 + v[i + 1], r2 + v[i + 2], r3 + v[i + 3]
        r4, r5, r6, r7 = r4 + v[i + 4], r5 + v[i + 5], r6 + v[i + 6], r7 + v[i + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        total += v[i]
        i += 1
    return total
