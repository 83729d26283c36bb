"""Independent arbitrary-precision reference for frozen-loop margins (test side only).

``reference(num, den, delay)`` analyses L(s) = N(s)/D(s)·e^{-sτ} under negative feedback and
returns a ``Reference``: gain and phase crossovers, phase and gain margins, delay margin,
peaks of |S|, |T| and |S + c| (the disk margin), closed-loop stability, well-posedness.
It shares no code with raclab and uses different algorithms, so that it can judge it.

Method
------
*Exact polynomial algebra.* Every float coefficient is an exact dyadic rational, so N and D
are scaled by one power of two to integer polynomials. With x = ω² and a(jω) = E(x) + jω·O(x),
|N|², |D|², Re(N·conj D) and Im(N·conj D)/ω are integer polynomials in x, built exactly.
For each polynomial whose positive roots matter, an exact Sturm chain (integer pseudo-
remainders) gives the number of distinct positive roots and gcd(P, P'), hence the square-free
part. Only then are the roots computed numerically: ``mpmath.polyroots`` (Durand–Kerner) at
60 digits on the square-free part, with the variable scaled so that every root lies in the unit
disk (polyroots' stopping test is absolute) and numpy's roots as starting points. The Sturm
count says how many of the computed roots are real and positive; they must be the ones with
negligible imaginary part, else the precision is raised. Each is polished by real Newton steps
and checked for a sign change. Common factors of N and D are removed exactly (gcd over Q) so
that cancelled modes do not create spurious stationary points; they still count for stability.

*Rational loops.* Gain crossovers: positive roots of |N|² − |D|². Phase crossovers: positive
roots of Im(N·conj D)/ω with Re(N·conj D) < 0, plus ω = 0 when L(0) < 0. Peaks of |A/B|:
the roots of the numerator of d(|A|²/|B|²)/dx plus x = 0 and x → ∞, each evaluated at 60
digits. Closed-loop poles: the roots of D + N (square-free decomposition first, so that
repeated roots converge), counted by the sign of their real parts.

*Delayed loops* (τ > 0, strictly proper). |L| does not depend on τ, so gain crossovers are as
above. Everything else uses the factored loop L = k·Π(jω − z)/Π(jω − p)·e^{-jωτ} with roots
from the exact algebra. The key device is a frequency grid on which each factor changes by a
bounded amount between neighbours: with u = asinh((ω − b)/|a|) for a root r = a + jb, both
the angle and the log-modulus of (jω − r) change by at most |Δu|, so a uniform grid in u for
every root (geometric in |ω − b| for a root on the axis) merged with a uniform grid in τω
bounds the change of ln L. For any interval the exact ranges of each factor's log-modulus
and angle give a rigorous |L(ω)/L(ω_j) − 1| <= B, and the distance to each root bounds
|Λ| and |Λ'|, Λ = L'/L. From these:

* phase crossings: the continuous phase θ(ω) = arg k + Σ∠(jω − z) − Σ∠(jω − p) − ωτ is
  sampled so that it varies by < 1° per step; each step where θ passes a level −π − 2πk is
  bisected in floats and finished by chord-Newton steps at 60 digits (60-digit bisection on
  the bracket when the feature is finer than a float step), and the result must lie on the
  negative real axis to 1e-20. Steps on which θ' changes sign are split at the stationary
  point first, so a near-tangent pair of crossings is not missed; θ is otherwise taken to be
  monotone within a step (it varies by < 1° there). Steps across a root on the axis are not
  bracketed: θ jumps by π there with L = 0 or ∞, which is no crossing. Only |L| >= floor
  counts, searched up to the largest root of |N|² − floor²|D|².
* peaks: on every interval an upper bound of |S|, |T| or |S + c|, first order (from the
  change of L and of 1/L) and second order (the exact slope at each end plus a bound on f''),
  the smallest kept. The best sample is polished by golden-section search at 60 digits and
  set aside with the neighbourhood on which f falls monotonically (checked on a 60-point
  geometric ladder) by 3e-6 relative; branch-and-bound then subdivides until no interval
  elsewhere can come within 1e-6 of the best (a rival that does is polished and set aside in
  turn, and makes the frequency ill-defined). The axis is searched up to ω_B beyond which
  |L| <= m for good, with m such that the tail bound (|S| <= 1/(1 − m), |T| <= m/(1 − m),
  |S + c| <= (|1 + c| + |c|m)/(1 − m)) is below the best; the limits at ω = 0, at open-loop
  axis poles and at ω → ∞ are candidates too.
* stability: the argument principle for the entire function F(s) = D(s) + N(s)e^{-sτ} on the
  imaginary axis and a large right semicircle. F has no poles, so open-loop poles on the axis
  need no indentation (they are zeros of D, where F = N·e^{-sτ} ≠ 0); a zero of F on or next
  to the axis (a step the bound cannot resolve) is located at 60 digits and passed on the
  right, and counted as an axis pole if |Re| <= 1e-30·(1 + |s|). arg F is tracked on a grid
  refined until the bound guarantees < π/8 change per step, up to the frequency beyond which
  |L| <= 1/2; beyond it arg F = arg D + arg(1 + L) with 1 + L within 1/2 of 1, exact from the
  roots of D. On the semicircle F ~ D winds by deg D·π (``semicircle_winding`` checks it
  numerically). Common factors of N and D are zeros of F counted from their roots.

Conventions: phase margins wrapped to [−180°, 180°); the delay margin is 0 for an unstable
closed loop and for a biproper loop with |L(∞)| >= 1 (any delay destabilizes it); a peak's
frequency is math.inf when the sup is only approached as ω → ∞. ``ReferenceDeclined`` is
raised rather than returning an uncertified number. Everything is returned as Python floats
rounded from 60-digit values, counts as ints.

Speed (2-core machine, 30 loops per class): rational loops 0.04–0.06 s mean (0.2 s max),
delayed loops 0.07–0.35 s mean, about 2 s for a loop with ~500 phase crossings.

The module also holds the loop generators used by the comparison (``LOOP_CLASSES``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import mpmath
import numpy as np

# A private context: tests that use mpmath elsewhere keep their own precision.
MP = mpmath.MPContext()
MP.dps = 60

# A root is on the imaginary axis when |Re| <= AXIS_TOL·(1 + |root|) at 60 digits.
AXIS_TOL = 1e-30
# Imaginary part, relative to the modulus, below which a computed root counts as real; the
# Sturm count must agree, so this is only a consistency check (real roots come out ~1e-55).
REAL_TOL = 1e-25

TWO_PI = 2.0 * math.pi

# A peak's frequency is compared only when no other candidate comes within RIVAL (relative)
# of the peak value and the peak falls by 3·RIVAL within ±50 % of its frequency.
RIVAL = 1e-6


class ReferenceDeclined(RuntimeError):
    """The reference could not certify a result (it never guesses)."""


# ---------------------------------------------------------------------------------------
# exact integer polynomials: ascending coefficient lists, no trailing zeros ([] is zero)
# ---------------------------------------------------------------------------------------
def _trim(p):
    p = list(p)
    while p and p[-1] == 0:
        p.pop()
    return p


def _add(p, q):
    n = max(len(p), len(q))
    return _trim([(p[i] if i < len(p) else 0) + (q[i] if i < len(q) else 0) for i in range(n)])


def _neg(p):
    return [-c for c in p]


def _sub(p, q):
    return _add(p, _neg(q))


def _mul(p, q):
    if not p or not q:
        return []
    out = [0] * (len(p) + len(q) - 1)
    for i, a in enumerate(p):
        if a:
            for j, b in enumerate(q):
                out[i + j] += a * b
    return _trim(out)


def _scale(p, k):
    return _trim([k * c for c in p])


def _times_x(p):
    return [0] + list(p) if p else []


def _deriv(p):
    return _trim([i * p[i] for i in range(1, len(p))])


def _primitive(p):
    """p divided by the gcd of its coefficients (a positive number, so signs are kept)."""
    g = 0
    for c in p:
        g = math.gcd(g, c)
    return [c // g for c in p] if g > 1 else list(p)


def _pdivmod(a, b):
    """Pseudo-division: (q, r, k) with lc(b)^k·a = q·b + r and deg r < deg b."""
    db, lb = len(b) - 1, b[-1]
    r, k = list(a), 0
    q = [0] * max(len(a) - db, 1)
    while r and len(r) - 1 >= db:
        shift, lr = len(r) - 1 - db, r[-1]
        r = [lb * c for c in r]
        q = [lb * c for c in q]
        q[shift] += lr
        for i, c in enumerate(b):
            r[i + shift] -= lr * c
        r = _trim(r)
        k += 1
    return _trim(q), r, k


def _quotient(a, b):
    """a/b for b dividing a, up to a positive constant (primitive)."""
    q, r, _ = _pdivmod(a, b)
    if r:
        raise ReferenceDeclined("inexact polynomial division")
    return _primitive(q)


def _gcd(a, b):
    """gcd over Q as a primitive integer polynomial with positive leading coefficient."""
    a, b = _primitive(a), _primitive(b)
    while b:
        _, r, _ = _pdivmod(a, b)
        a, b = b, (_primitive(r) if r else [])
    if a and a[-1] < 0:
        a = _neg(a)
    return a


def _sturm(p):
    """Sturm chain of p (exact): p, p', then −rem, each made primitive with its sign kept."""
    chain = [_primitive(p), _primitive(_deriv(p))]
    while len(chain[-1]) > 1:
        _, r, k = _pdivmod(chain[-2], chain[-1])
        if not r:
            break
        # rem = r/lc^k, so −rem has the sign of −r·sign(lc)^k
        sign = 1 if (chain[-1][-1] < 0 and k % 2) else -1
        chain.append(_primitive(_scale(r, sign)))
    return chain


def _sign_changes(values):
    signs = [v > 0 for v in values if v != 0]
    return sum(1 for s, t in zip(signs, signs[1:]) if s != t)


def _strip_x(p):
    """p/x^k with p(0) != 0, and k."""
    k = 0
    while k < len(p) and p[k] == 0:
        k += 1
    return list(p[k:]), k


# ---------------------------------------------------------------------------------------
# numerical roots at high precision
# ---------------------------------------------------------------------------------------
def _to_mp_desc(p):
    return [MP.mpf(c) for c in reversed(p)]


def _roots_squarefree(p):
    """All complex roots of a square-free integer polynomial (ascending), at MP precision."""
    n = len(p) - 1
    if n < 1:
        return []
    if n == 1:
        return [MP.mpc(MP.mpf(-p[0]) / p[1])]
    # x = 2^e·y puts every root in |y| <= 1 (Fujiwara's bound): polyroots stops on an
    # absolute step size, which is then also a relative accuracy for the large roots.
    top = math.log2(abs(p[-1]))
    e = math.ceil(1.0 + max((math.log2(abs(p[n - k])) - top) / k
                            for k in range(1, n + 1) if p[n - k]))
    scaled = [MP.ldexp(MP.mpf(c), e * (i - n)) for i, c in enumerate(p)]  # ascending in y
    desc = scaled[::-1]
    big = max(abs(c) for c in desc)
    init = None
    try:
        approx = np.roots([float(c / big) for c in desc])
        if approx.size == n and np.all(np.isfinite(approx)):
            init = [MP.mpc(complex(z)) for z in approx]
    except (np.linalg.LinAlgError, ValueError, OverflowError):
        init = None
    attempts = [(init, 60, 40), (None, 200, 80), (None, 600, 200), (None, 2000, 400)]
    last = None
    for start, steps, extra in attempts:
        try:
            roots = MP.polyroots(desc, maxsteps=steps, extraprec=extra, roots_init=start,
                                 cleanup=False)
            return [MP.mpc(MP.ldexp(r.real, e), MP.ldexp(r.imag, e))
                    for r in (MP.mpc(z) for z in roots)]
        except MP.NoConvergence as exc:
            last = exc
    raise ReferenceDeclined(f"polyroots did not converge (degree {n}): {last}")


def _positive_real_roots(p):
    """Distinct roots x > 0 of an integer polynomial (ascending), sorted, as mpf.

    The exact Sturm count fixes how many there are; the numerical roots must agree."""
    p, _ = _strip_x(_trim(p))
    if len(p) < 2:
        return []
    chain = _sturm(p)
    count = (_sign_changes([c[0] if c else 0 for c in chain])
             - _sign_changes([c[-1] for c in chain]))
    if count == 0:
        return []
    gcd = chain[-1]
    q = p if len(gcd) == 1 else _quotient(p, gcd)
    for dps in (MP.dps, 2 * MP.dps, 4 * MP.dps):
        with MP.workdps(dps):
            roots = _roots_squarefree(q)
            ranked = sorted(((abs(r.imag) / abs(r), r) for r in roots if r.real > 0),
                            key=lambda t: t[0])
            if len(ranked) < count or ranked[count - 1][0] > REAL_TOL or (
                    len(ranked) > count and ranked[count][0] < REAL_TOL):
                continue
            desc = _to_mp_desc(q)
            out = []
            for _, r in ranked[:count]:
                out.append(_newton_real(desc, r.real))
        return sorted(+x for x in out)
    raise ReferenceDeclined("real roots of a polynomial could not be separated from complex ones")


def _newton_real(desc, x):
    """Polish a simple real root with Newton steps and check that the polynomial changes sign."""
    for _ in range(30):
        value, slope = MP.polyval(desc, x, derivative=True)
        if slope == 0:
            break
        step = value / slope
        x -= step
        if abs(step) <= abs(x) * MP.eps * 16:
            break
    eta = MP.mpf(10) ** (-(MP.dps * 2) // 3)
    lo, hi = MP.polyval(desc, x * (1 - eta)), MP.polyval(desc, x * (1 + eta))
    if lo * hi > 0:
        raise ReferenceDeclined(f"no sign change at the refined root {MP.nstr(x, 20)}")
    return x


def _roots_with_multiplicity(p):
    """All roots of an integer s-polynomial (ascending) as [(mpc root, multiplicity)].

    Square-free decomposition by repeated gcds: g_k = gcd(g_{k-1}, g_{k-1}'), the roots of
    multiplicity exactly k are those of (g_{k-1}/g_k)/(g_k/g_{k+1}); each piece is
    square-free, so Durand–Kerner converges on it."""
    p, zero_mult = _strip_x(_trim(p))
    out = [(MP.mpc(0), zero_mult)] if zero_mult else []
    if len(p) < 2:
        return out
    gs = [_primitive(p)]
    while len(gs[-1]) > 1:
        gs.append(_gcd(gs[-1], _deriv(gs[-1])))
    hs = [_quotient(gs[k - 1], gs[k]) for k in range(1, len(gs))] + [[1]]
    for k in range(1, len(hs)):
        piece = _quotient(hs[k - 1], hs[k])
        out.extend((r, k) for r in _roots_squarefree(piece))
    return out


def _on_axis(r):
    return abs(r.real) <= AXIS_TOL * (1 + abs(r))


def _count_half_planes(roots):
    rhp = sum(m for r, m in roots if r.real > 0 and not _on_axis(r))
    axis = sum(m for r, m in roots if _on_axis(r))
    return rhp, axis


# ---------------------------------------------------------------------------------------
# x = ω² polynomials of s-polynomials
# ---------------------------------------------------------------------------------------
def _even_odd(p):
    """a(jω) = E(x) + jω·O(x) for an ascending integer s-polynomial a."""
    even = _trim([p[i] * (-1) ** (i // 2) for i in range(0, len(p), 2)])
    odd = _trim([p[i] * (-1) ** (i // 2) for i in range(1, len(p), 2)])
    return even, odd


def _abs2(p):
    e, o = _even_odd(p)
    return _add(_mul(e, e), _times_x(_mul(o, o)))


def _re_cross(a, b):
    """Re(a·conj b) on s = jω, in x."""
    ea, oa = _even_odd(a)
    eb, ob = _even_odd(b)
    return _add(_mul(ea, eb), _times_x(_mul(oa, ob)))


def _im_cross_over_omega(a, b):
    """Im(a·conj b)/ω on s = jω, in x."""
    ea, oa = _even_odd(a)
    eb, ob = _even_odd(b)
    return _sub(_mul(oa, eb), _mul(ea, ob))


def _dyadic(values):
    """Exact integer numerators of floats over one common power of two: (ints, exponent)."""
    fr = [Fraction(float(v)) for v in values]
    k = max((f.denominator.bit_length() - 1 for f in fr), default=0)
    return [f.numerator * (1 << (k - (f.denominator.bit_length() - 1))) for f in fr], k


def _ints_over_common_scale(*coefficient_lists):
    """Descending float lists -> ascending integer lists, all scaled by one power of two."""
    flat = [v for p in coefficient_lists for v in p]
    ints, _ = _dyadic(flat)
    out, pos = [], 0
    for p in coefficient_lists:
        out.append(_trim(ints[pos:pos + len(p)][::-1]))
        pos += len(p)
    return out


def _largest_positive_root(p):
    roots = _positive_real_roots(p)
    return roots[-1] if roots else None


def _level_polynomial(num, den, level):
    """|N|² − level²·|D|² (exact, for a float level)."""
    f = Fraction(float(level))
    a, b = f.numerator, f.denominator
    return _sub(_scale(_abs2(num), b * b), _scale(_abs2(den), a * a))


# ---------------------------------------------------------------------------------------
# the result
# ---------------------------------------------------------------------------------------
@dataclass
class Reference:
    """Frozen-loop figures of L = N/D·e^{-sτ} (negative feedback), from 60-digit values.

    ``delay_margin_s`` is min_i (PM_i mod 360°)/ω_i over the gain crossovers (inf without
    one), 0 for an unstable closed loop, and 0 for a biproper loop with |L(∞)| >= 1, which
    any delay destabilizes (noted in ``notes``).

    ``*_well_defined`` say whether a peak's frequency is worth comparing: the peak exceeds
    the ω → ∞ limit, its values at ω·(1 ± 1e-3) and every other local peak by more than
    1e-6 relative (a flat or doubled peak has no well-conditioned frequency)."""

    gain_crossovers: list[float]
    phase_margins_deg: list[float]
    phase_crossovers: list[float]
    gain_margins: list[float]
    delay_margin_s: float
    peak_sensitivity: float
    peak_sensitivity_frequency: float
    peak_complementary_sensitivity: float
    peak_complementary_sensitivity_frequency: float
    disk_margin: float
    disk_margin_frequency: float
    rhp_poles: int
    axis_poles: int
    closed_loop_stable: bool
    well_posed: bool
    high_frequency_gain: float
    delay: float = 0.0
    skew: float = 0.0
    floor: float = 1e-6
    peak_sensitivity_well_defined: bool = True
    peak_complementary_sensitivity_well_defined: bool = True
    disk_margin_well_defined: bool = True
    notes: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------------------
# the loop in exact, 60-digit and factored float form
# ---------------------------------------------------------------------------------------
class _Loop:
    """L = N/D·e^{-sτ} after exact removal of common factors of N and D (L is unchanged)."""

    def __init__(self, num, den, delay):
        num = _strip_leading([float(c) for c in num])
        den = _strip_leading([float(c) for c in den])
        if not den or all(c == 0 for c in den):
            raise ValueError("den is identically zero")
        if not all(math.isfinite(c) for c in num + den) or not math.isfinite(delay):
            raise ValueError("non-finite coefficients or delay")
        if len(num) > len(den):
            raise ValueError("improper loop")
        if delay < 0:
            raise ValueError("negative delay")
        self.tau = float(delay)
        self.num_int, self.den_int = _ints_over_common_scale(num or [0.0], den)
        self.zero_loop = not self.num_int
        common = _gcd(self.num_int, self.den_int) if not self.zero_loop else [1]
        self.common = common
        if len(common) > 1:
            qn, _, kn = _pdivmod(self.num_int, common)
            qd, _, kd = _pdivmod(self.den_int, common)
            lc = common[-1]
            # N/D = (qn/lc^kn)/(qd/lc^kd) = (qn·lc^kd)/(qd·lc^kn), all integers
            self.n = _scale(qn, lc ** kd)
            self.d = _scale(qd, lc ** kn)
            g = 0
            for c in self.n + self.d:
                g = math.gcd(g, c)
            self.n = [c // g for c in self.n]
            self.d = [c // g for c in self.d]
            self.num_mp = _to_mp_desc(self.n)
            self.den_mp = _to_mp_desc(self.d)
        else:
            self.n, self.d = list(self.num_int), list(self.den_int)
            self.num_mp = [MP.mpf(c) for c in (num or [0.0])]
            self.den_mp = [MP.mpf(c) for c in den]
        self.tau_mp = MP.mpf(self.tau)
        self.deg_n = len(self.n) - 1
        self.deg_d = len(self.d) - 1

    # -- 60-digit evaluation --
    def L(self, w):
        s = MP.mpc(0, w)
        value = MP.polyval(self.num_mp, s) / MP.polyval(self.den_mp, s)
        return value * MP.expj(-w * self.tau_mp) if self.tau else value

    def factor(self):
        """Float roots for the sampled parts: (gain, zeros, poles), roots as (a, b, m)."""
        zeros = [] if self.zero_loop else _roots_with_multiplicity(self.n)
        poles = _roots_with_multiplicity(self.d)
        gain = float(MP.mpf(self.n[-1]) / self.d[-1]) if not self.zero_loop else 0.0
        self.zeros_mp, self.poles_mp = zeros, poles
        return gain, [_float_root(r, m) for r, m in zeros], [_float_root(r, m) for r, m in poles]


def _strip_leading(p):
    k = 0
    while k < len(p) - 1 and p[k] == 0.0:
        k += 1
    return p[k:]


def _float_root(r, m):
    a = 0.0 if _on_axis(r) else float(r.real)
    return (a, float(r.imag), m)


def _phase_margin(loop, w):
    """(∠L(jω) + 180°) wrapped to [−180°, 180°), ∠ including −ωτ, at 60 digits (mpf)."""
    value = MP.polyval(loop.num_mp, MP.mpc(0, w)) / MP.polyval(loop.den_mp, MP.mpc(0, w))
    angle = MP.degrees(MP.arg(value) - w * loop.tau_mp + MP.pi)
    return (angle + 180) % 360 - 180


# ---------------------------------------------------------------------------------------
# rational pieces shared by both kinds of loop
# ---------------------------------------------------------------------------------------
def _gain_crossovers(loop):
    p = _sub(_abs2(loop.n), _abs2(loop.d))
    if not p:
        raise ReferenceDeclined("|L(jω)| = 1 for every ω (all-pass loop)")
    return [MP.sqrt(x) for x in _positive_real_roots(p)]


def _rational_phase_crossovers(loop):
    """ω > 0 with Im(N·conj D) = 0 and Re(N·conj D) < 0, plus ω = 0 when L(0) < 0."""
    out = []
    if loop.d[0] != 0 and loop.n and loop.n[0] * loop.d[0] < 0:
        out.append(MP.mpf(0))
    p = _im_cross_over_omega(loop.n, loop.d)
    for x in (_positive_real_roots(p) if p else []):
        w = MP.sqrt(x)
        s = MP.mpc(0, w)
        nv, dv = MP.polyval(loop.num_mp, s), MP.polyval(loop.den_mp, s)
        size_n = sum(abs(c) * w ** k for k, c in enumerate(reversed(loop.num_mp)))
        size_d = sum(abs(c) * w ** k for k, c in enumerate(reversed(loop.den_mp)))
        if abs(nv) <= 1e-40 * size_n or abs(dv) <= 1e-40 * size_d:
            continue  # L = 0 or L = ∞ there: not a crossing of the negative real axis
        value = nv / dv
        if value.real < 0:
            if abs(value.imag) > 1e-30 * abs(value):
                raise ReferenceDeclined("phase crossover root off the real axis")
            out.append(w)
    return out


def _limits(loop, c):
    """L(∞) and the ω → ∞ limits of |S|, |T|, |S + c| of a rational or strictly proper loop."""
    if loop.zero_loop or loop.deg_n < loop.deg_d:
        return MP.mpf(0), MP.mpf(1), MP.mpf(0), abs(1 + c)
    l_inf = MP.mpf(loop.n[-1]) / loop.d[-1]
    if loop.n[-1] + loop.d[-1] == 0:
        return l_inf, MP.inf, MP.inf, MP.inf
    s_inf = 1 / (1 + l_inf)
    return l_inf, abs(s_inf), abs(l_inf * s_inf), abs(s_inf + c)


def _peak_at(loop, kind, w, c):
    """f(ω) at 60 digits, with its limit at an open-loop pole on the axis (L = ∞)."""
    s = MP.mpc(0, w)
    d = MP.polyval(loop.den_mp, s)
    size = MP.fsum(abs(a) * w ** k for k, a in enumerate(reversed(loop.den_mp)))
    if abs(d) <= MP.mpf(10) ** -40 * size:
        return {"S": MP.mpf(0), "T": MP.mpf(1), "D": abs(c)}[kind]
    return _peak_value(kind, loop.L(w), c)


def _peak_value(kind, L, c):
    if kind == "S":
        return 1 / abs(1 + L)
    if kind == "T":
        return abs(L) / abs(1 + L)
    return abs(1 / (1 + L) + c)


def _value_at_zero(loop, kind, c):
    """f(0) of |S|, |T|, |S + c| (limits when L(0) is infinite; inf at a closed-loop pole)."""
    n0 = loop.n[0] if loop.n else 0
    d0 = loop.d[0]
    if d0 == 0:
        return {"S": MP.mpf(0), "T": MP.mpf(1), "D": abs(MP.mpf(c))}[kind]
    if n0 + d0 == 0:
        return MP.inf
    return _peak_value(kind, MP.mpf(n0) / d0, c)


def _kind_polys(loop, kind, c_frac):
    """(|A|², |B|²) in x with f = |A/B| for the peak of kind S, T or D (= S + c)."""
    f = _add(loop.d, loop.n)
    if kind == "S":
        a = loop.d
    elif kind == "T":
        a = loop.n
    else:  # S + c = ((1 + c)D + cN)/(D + N), c = p/q
        p, q = c_frac.numerator, c_frac.denominator
        a = _add(_scale(loop.d, q + p), _scale(loop.n, p))
    return _abs2(a), _abs2(f)


def _closed_loop_axis_frequencies_rational(loop):
    """ω >= 0 of the closed-loop poles of the reduced loop on the axis (sups are infinite)."""
    f = _add(loop.d, loop.n)
    return sorted(abs(r.imag) for r, _ in _roots_with_multiplicity(f) if _on_axis(r))


def _rational_peak(loop, kind, c, c_frac, axis_w):
    """sup_ω f and where, from the stationary points of |A|²/|B|² in x; plus well-definedness."""
    s_inf = _limits(loop, c)[{"S": 1, "T": 2, "D": 3}[kind]]
    if axis_w:  # closed-loop pole on the axis: f is unbounded there
        return MP.inf, MP.mpf(axis_w[0]), False
    if s_inf == MP.inf:
        return MP.inf, MP.inf, False
    a2, b2 = _kind_polys(loop, kind, c_frac)
    stationary = _sub(_mul(_deriv(a2), b2), _mul(a2, _deriv(b2)))
    xs = _positive_real_roots(stationary) if stationary else []
    cands = [(_value_at_zero(loop, kind, c), MP.mpf(0))]
    for x in xs:
        w = MP.sqrt(x)
        cands.append((_peak_at(loop, kind, w, c), w))
    best_value, best_w = max(cands, key=lambda t: t[0])
    if s_inf > best_value * (1 + MP.mpf(10) ** -40):
        return s_inf, MP.inf, False
    return best_value, best_w, _well_defined(
        best_value, best_w, s_inf, [v for v, w in cands if _far(w, best_w)],
        lambda w: _peak_at(loop, kind, w, c))


def _far(w, w_best):
    return abs(w - w_best) > 1e-3 * max(abs(w_best), MP.mpf(10) ** -300)


def _well_defined(best, w_best, f_inf, others, f):
    """The peak's frequency is conditioned: best exceeds the ω → ∞ limit and every other
    candidate by more than RIVAL relative, and f falls by 3·RIVAL within ±50 % of ω."""
    if not MP.isfinite(best) or not MP.isfinite(w_best):
        return False
    gap = best * RIVAL
    if best - f_inf <= gap or any(best - v <= gap for v in others):
        return False
    if w_best == 0:  # an even function's maximum at ω = 0: found exactly as x = 0
        return True
    return not _neighbourhood(f, best, w_best, w_best, 3 * gap)[1]


# ---------------------------------------------------------------------------------------
# delayed loops: factored evaluation, root-adapted grids and interval bounds
# ---------------------------------------------------------------------------------------
MAX_GRID = 30_000_000  # points; beyond this the reference declines rather than run for ages


def _angle(a, b, w):
    """Continuous angle of (jω − (a + jb)) in ω (floats; a = 0: a root on the axis)."""
    d = w - b
    if a < 0:
        return np.arctan2(d, -a)
    if a > 0:
        return math.pi - np.arctan2(d, a)
    return np.where(d > 0, 0.5 * math.pi, -0.5 * math.pi)


def _angle_mp(a, b, w):
    d = w - b
    if a < 0:
        return MP.atan2(d, -a)
    if a > 0:
        return MP.pi - MP.atan2(d, a)
    return MP.pi / 2 if d > 0 else -MP.pi / 2


class _Factored:
    """L(jω) = k·Π(jω − z)/Π(jω − p)·e^{-jωτ} with roots from the exact algebra."""

    def __init__(self, loop):
        gain, zeros, poles = loop.factor()
        if gain == 0.0:
            raise ValueError("a delayed loop must have a nonzero numerator")
        self.loop = loop
        self.tau = loop.tau
        self.lnk = math.log(abs(gain))
        self.argk = 0.0 if gain > 0 else math.pi
        self.zeros, self.poles = zeros, poles
        self.count = sum(m for _, _, m in zeros + poles)
        # mp roots with the same axis snapping as the floats, for θ at 60 digits
        self.zeros_mp = [(MP.mpf(0) if _on_axis(r) else r.real, r.imag, m)
                         for r, m in loop.zeros_mp]
        self.poles_mp = [(MP.mpf(0) if _on_axis(r) else r.real, r.imag, m)
                         for r, m in loop.poles_mp]
        moduli = [math.hypot(a, b) for a, b, _ in zeros + poles if math.hypot(a, b) > 0]
        if self.tau > 0:
            moduli.append(1.0 / self.tau)
        self.small_scale = min(moduli) if moduli else 1.0
        self.large_scale = max(moduli) if moduli else 1.0

    # -- float evaluation --
    def _parts(self, roots, w):
        lm = np.zeros_like(w)
        an = np.zeros_like(w)
        with np.errstate(divide="ignore"):
            for a, b, m in roots:
                lm += m * np.log(np.hypot(a, w - b))
                an += m * _angle(a, b, w)
        return lm, an

    def log_and_theta(self, w):
        """ln|L| and the continuous phase θ(ω) (including −ωτ)."""
        lz, az = self._parts(self.zeros, w)
        lp, ap = self._parts(self.poles, w)
        return self.lnk + lz - lp, self.argk + az - ap - self.tau * w

    def L(self, w):
        lm, th = self.log_and_theta(w)
        return np.exp(np.clip(lm, -745.0, 709.0)) * np.exp(1j * th)

    def theta(self, w):
        return self.log_and_theta(w)[1]

    def dtheta(self, w):
        out = np.full_like(w, -self.tau)
        for sign, roots in ((1, self.zeros), (-1, self.poles)):
            for a, b, m in roots:
                if a != 0:
                    out += sign * m * (-a) / (a * a + (w - b) ** 2)
        return out

    def theta_mp(self, w):
        total = (MP.pi if self.argk else MP.mpf(0)) - w * self.loop.tau_mp
        for a, b, m in self.zeros_mp:
            total += m * _angle_mp(a, b, w)
        for a, b, m in self.poles_mp:
            total -= m * _angle_mp(a, b, w)
        return total

    def dtheta_mp(self, w):
        total = -self.loop.tau_mp
        for sign, roots in ((1, self.zeros_mp), (-1, self.poles_mp)):
            for a, b, m in roots:
                if a != 0:
                    total += sign * m * (-a) / (a * a + (w - b) ** 2)
        return total

    # -- grids --
    def gap_width(self, b):
        """Half-width of the neighbourhood of an axis root left out of a sample."""
        return 1e-12 * (abs(b) if b != 0 else self.small_scale)

    def grid(self, lo, hi, budget, gaps=()):
        """Sorted frequencies on [lo, hi] between which Σ m·|Δu| over the roots plus τ|Δω|
        is at most ``budget`` (u = asinh((ω − b)/|a|), ln|ω − b| for a root on the axis):
        half of it for the roots, half for the delay. Points within ``gap_width`` of a
        frequency in ``gaps`` are left out and the interval across each gap is marked
        invalid. Returns (ω, valid) with valid[i] for [ω_i, ω_i+1]."""
        step = 0.5 * budget / max(self.count, 1)
        pieces = [np.array([lo, hi], dtype=float)]
        seen = set()
        for a, b, _ in self.zeros + self.poles:
            if (a, b) in seen:
                continue
            seen.add((a, b))
            if a != 0:
                s = abs(a)
                u0, u1 = math.asinh((lo - b) / s), math.asinh((hi - b) / s)
                k = math.ceil((u1 - u0) / step)
                if k > 0:
                    pieces.append(b + s * np.sinh(np.linspace(u0, u1, k + 1)))
            else:
                dmin = self.gap_width(b)
                for d0, d1, sign in ((max(lo - b, dmin), hi - b, 1.0), (dmin, b - lo, -1.0)):
                    if d1 > d0:
                        k = math.ceil(math.log(d1 / d0) / step)
                        pieces.append(b + sign * np.geomspace(d0, d1, k + 1))
            if sum(p.size for p in pieces) > MAX_GRID:
                raise ReferenceDeclined("frequency grid too large")
        if self.tau > 0:
            k = math.ceil((hi - lo) * self.tau / (0.5 * budget))
            if k + sum(p.size for p in pieces) > MAX_GRID:
                raise ReferenceDeclined("frequency grid too large (delay × band)")
            pieces.append(np.linspace(lo, hi, k + 1))
        w = np.unique(np.concatenate(pieces))
        w = w[(w >= lo) & (w <= hi)]
        for b in gaps:
            w = w[np.abs(w - b) >= self.gap_width(b)]
        valid = np.ones(max(w.size - 1, 0), dtype=bool)
        for b in gaps:
            valid &= ~((w[:-1] < b) & (w[1:] > b))
        return w, valid

    # -- interval bounds --
    @staticmethod
    def _root_ranges(a, b, w1, w2):
        """ln|jω − r| at both ends, its min and max over [ω1, ω2], and the angle's variation."""
        d1, d2 = w1 - b, w2 - b
        with np.errstate(divide="ignore"):
            if a == 0:
                l1, l2 = np.log(np.abs(d1)), np.log(np.abs(d2))
                inside = (d1 <= 0) & (d2 >= 0)
                lmin = np.where(inside, -np.inf, np.minimum(l1, l2))
                dang = np.where(inside, math.pi, 0.0)
            else:
                l1, l2 = np.log(np.hypot(a, d1)), np.log(np.hypot(a, d2))
                nearest = np.where((d1 <= 0) & (d2 >= 0), 0.0, np.minimum(np.abs(d1), np.abs(d2)))
                lmin = np.log(np.hypot(a, nearest))
                dang = np.abs(_angle(a, b, w2) - _angle(a, b, w1))
        return l1, l2, lmin, np.maximum(l1, l2), dang

    def log_bounds(self, w1, w2, parts, delay, derivatives=False):
        """For G = Π over ``parts`` [(roots, ±1)] (times e^{-jωτ} if ``delay``): for each end j
        of [ω1, ω2], the range [x_lo, x_hi] of ln|G(ω)/G(ω_j)| and a bound Y on the change
        of its angle over the interval. Returns ((xlo1, xhi1), (xlo2, xhi2), Y), and with
        ``derivatives`` also bounds on |Λ| and |Λ'| over the interval, Λ = G'/G (d/dω)."""
        zero = np.zeros_like(w1)
        xlo = [zero.copy(), zero.copy()]
        xhi = [zero.copy(), zero.copy()]
        ytot = self.tau * (w2 - w1) if delay else zero.copy()
        lam = np.full(w1.shape, self.tau if delay else 0.0)
        dlam = zero.copy()
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            for roots, sign in parts:
                for a, b, m in roots:
                    l1, l2, lmin, lmax, dang = self._root_ranges(a, b, w1, w2)
                    ytot = ytot + m * dang
                    if derivatives:  # |d/dω ln(jω − r)| = 1/ρ, |d²/dω²| = 1/ρ²
                        inv = np.exp(-lmin)
                        lam = lam + m * inv
                        dlam = dlam + m * inv * inv
                    for j, lj in enumerate((l1, l2)):
                        up, down = lmax - lj, lmin - lj
                        if sign < 0:
                            up, down = -down, -up
                        xhi[j] = xhi[j] + m * np.where(np.isnan(up), np.inf, up)
                        xlo[j] = xlo[j] + m * np.where(np.isnan(down), -np.inf, down)
        if derivatives:
            return (xlo[0], xhi[0]), (xlo[1], xhi[1]), ytot, lam, dlam
        return (xlo[0], xhi[0]), (xlo[1], xhi[1]), ytot

    def log_derivative(self, w):
        """Λ(ω) = (dL/dω)/L = Σ ±m·j/(jω − r) − jτ."""
        out = np.full(w.shape, -1j * self.tau, dtype=complex)
        with np.errstate(divide="ignore", invalid="ignore"):  # inf at a root: no bound there
            for roots, sign in ((self.zeros, 1), (self.poles, -1)):
                for a, b, m in roots:
                    out += sign * m * 1j / (1j * w - complex(a, b))
        return out


def _relative_change(xlo, xhi, y):
    """Bound on |e^{x + jy'} − 1| for x in [xlo, xhi], |y'| <= y."""
    with np.errstate(over="ignore", invalid="ignore"):
        out = np.maximum(np.abs(np.expm1(xlo)), np.abs(np.expm1(xhi))) + np.exp(xhi) * np.minimum(y, 2.0)
    return np.where(np.isnan(out), np.inf, out)


# ---------------------------------------------------------------------------------------
# delayed loops: phase crossings
# ---------------------------------------------------------------------------------------
def _bisect_float(func, lo, hi, target, iterations=64):
    """Vectorized bisection of func(ω) = target on brackets [lo, hi] (func − target changes sign)."""
    lo, hi = lo.copy(), hi.copy()
    below = func(lo) < target
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        same = (func(mid) < target) == below
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    return 0.5 * (lo + hi)


def _delayed_phase_crossings(loop, fac, floor):
    """ω >= 0 with θ(ω) = −π − 2πk and |L| >= floor (mp values)."""
    out = []
    n0 = loop.n[0] if loop.n else 0
    d0 = loop.d[0]
    if d0 != 0 and n0 * d0 < 0 and abs(MP.mpf(n0) / d0) >= floor:
        out.append(MP.mpf(0))
    top = _largest_positive_root(_level_polynomial(loop.n, loop.d, floor))
    if top is None:
        return out
    hi = float(MP.sqrt(top))
    # θ jumps by π at every root on the axis: never bracket across one
    gaps = sorted({b for a, b, _ in fac.zeros + fac.poles if a == 0 and b >= 0})
    w, valid = fac.grid(0.0, hi, math.radians(1.0), gaps)
    th, dth = fac.theta(w), fac.dtheta(w)
    lo_w, hi_w = w[:-1][valid], w[1:][valid]
    lo_t, hi_t = th[:-1][valid], th[1:][valid]
    tangent = []
    # θ is taken as monotone between samples; where θ' changes sign, split at the stationary
    # point first, so that a level touched twice in one step gives two brackets.
    turn = np.sign(dth[:-1][valid]) * np.sign(dth[1:][valid]) < 0
    if turn.any():
        a, b = lo_w[turn], hi_w[turn]
        ws = _bisect_float(fac.dtheta, a, b, 0.0)
        ts = fac.theta(ws)
        phis = (ts - math.pi) / TWO_PI
        near = np.abs(phis - np.round(phis)) < 1e-12
        tangent = [(float(x), int(round(p))) for x, p in zip(ws[near], phis[near])]
        lo_w = np.concatenate([lo_w[~turn], a, ws])
        hi_w = np.concatenate([hi_w[~turn], ws, b])
        lo_t = np.concatenate([lo_t[~turn], lo_t[turn], ts])
        hi_t = np.concatenate([hi_t[~turn], ts, hi_t[turn]])
    k_lo = np.floor((lo_t - math.pi) / TWO_PI)
    k_hi = np.floor((hi_t - math.pi) / TWO_PI)
    cross = k_lo != k_hi
    if out:  # L(0) < 0: θ(0) is on a level itself, and θ leaves it within float rounding
        j0 = round((float(fac.theta(np.array([0.0]))[0]) - math.pi) / TWO_PI)
        cross &= ~((np.maximum(k_lo, k_hi) == j0) & (lo_w < 1e-6 * fac.small_scale))
    if np.any(np.abs(k_lo - k_hi) > 1):
        raise ReferenceDeclined("phase sample too coarse")
    level = np.maximum(k_lo, k_hi)[cross]
    found = []
    if cross.any():
        a, b = lo_w[cross], hi_w[cross]
        # φ = (θ − π)/2π crosses the integer k on each bracket; bisect the very expression
        # that flagged the bracket, so that a crossing on a grid point is not lost to rounding
        roots = _bisect_float(lambda x: (fac.theta(x) - math.pi) / TWO_PI - level, a, b, 0.0)
        found = list(zip(roots.tolist(), level.astype(int).tolist(), a.tolist(), b.tolist()))
    found += [(w0, k, None, None) for w0, k in tangent]
    tiny = 1e-12 * fac.small_scale
    for w0, k, a0, b0 in found:
        target = MP.pi * (2 * k + 1)
        x = _refine_crossing(fac, w0, target, a0, b0)
        if x <= tiny:
            continue  # the crossing at ω = 0 is decided by L(0) above
        value = loop.L(x)
        if not (value.real < 0 and abs(value.imag) <= 1e-20 * abs(value)):
            raise ReferenceDeclined(f"phase crossing near {w0!r} did not refine onto the axis")
        if abs(value) >= floor:
            out.append(x)
    return sorted(out)


def _refine_crossing(fac, w0, target, a0, b0):
    """θ(ω) = target at 60 digits: Newton from the double-precision root, kept only if it
    stays in the float bracket; else bisection at 60 digits on the bracket (a feature finer
    than a float step, e.g. a pole 1e-17 off the axis)."""
    x = MP.mpf(w0)
    if a0 is None:  # a tangency: the stationary point itself
        return x
    slope = fac.dtheta_mp(x)
    if slope != 0:  # chord steps: from a double-precision start each gains ~16 digits
        for _ in range(4):
            g = fac.theta_mp(x) - target
            if abs(g) < MP.mpf(10) ** -40:
                break
            x -= g / slope
    # the float bracket, widened by a few units in the last place (a crossing on a grid
    # point may sit just outside it)
    lo, hi = MP.mpf(a0) * (1 - MP.mpf(2) ** -50), MP.mpf(b0) * (1 + MP.mpf(2) ** -50)
    if slope != 0 and lo <= x <= hi and abs(g) < MP.mpf(10) ** -40:
        return x
    g_lo = fac.theta_mp(lo) - target
    if (g_lo < 0) == (fac.theta_mp(hi) - target < 0):
        raise ReferenceDeclined(f"phase crossing bracket near {w0!r} has no sign change")
    for _ in range(400):
        mid = (lo + hi) / 2
        g_mid = fac.theta_mp(mid) - target
        if (g_mid < 0) == (g_lo < 0):
            lo, g_lo = mid, g_mid
        else:
            hi = mid
        if hi - lo <= hi * MP.mpf(10) ** -45:
            break
    return (lo + hi) / 2


# ---------------------------------------------------------------------------------------
# delayed loops: peaks of |S|, |T|, |S + c| by branch-and-bound on the grid
# ---------------------------------------------------------------------------------------
_KINDS = ("S", "T", "D")


def _peak_float(kind, c, L):
    with np.errstate(divide="ignore", invalid="ignore"):
        if kind == "S":
            return 1.0 / np.abs(1.0 + L)
        if kind == "T":
            return np.abs(L) / np.abs(1.0 + L)
        return np.abs(1.0 / (1.0 + L) + c)


def _loop_bounds(fac, w1, w2):
    """The kind-independent part of ``_interval_upper`` (shared by S, T and S + c)."""
    e1, e2, y, lam, dlam = fac.log_bounds(w1, w2, [(fac.zeros, 1), (fac.poles, -1)], True,
                                          derivatives=True)
    return e1, e2, y, lam, dlam, fac.log_derivative(w1), fac.log_derivative(w2)


def _interval_upper(fac, kind, c, w1, w2, L1, L2, shared=None):
    """Upper bound of f = |S|, |T| or |S + c| on each [ω1, ω2].

    First order: from each end's value and the bound on the change of L (and of 1/L) over
    the interval. Second order: f(ω_j ± t) <= f_j ± f'_j·t + K·t²/2 with the exact slope at
    each end and K >= |f''| on the interval, from |L|, |Λ| and |Λ'| bounds (Λ = L'/L); this
    one is what proves plateaus and the shoulders of peaks. The smallest bound is kept."""
    e1, e2, y, lam, dlam, lam1, lam2 = shared if shared is not None else _loop_bounds(fac, w1, w2)
    alpha, beta = {"S": (0.0, 1.0), "T": (1.0, -1.0), "D": (c, 1.0)}[kind]
    best = np.full(w1.shape, np.inf)
    lmax = np.full(w1.shape, np.inf)    # >= |L| on the interval
    den = np.full(w1.shape, -np.inf)    # <= |1 + L| on the interval
    gmin = np.full(w1.shape, -np.inf)   # <= f on the interval
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for (xlo, xhi), lj in ((e1, L1), (e2, L2)):
            b_l = _relative_change(xlo, xhi, y)
            b_m = _relative_change(-xhi, -xlo, y)
            m = 1.0 / lj
            r_l, r_m = b_l * np.abs(lj), b_m * np.abs(m)
            den_l = np.abs(1.0 + lj) - r_l
            den_m = np.abs(1.0 + m) - r_m
            if kind == "S":
                u_l = 1.0 / den_l
                u_m = np.abs(m) * np.exp(-xlo) / den_m
            elif kind == "T":
                u_l = np.abs(lj) * np.exp(xhi) / den_l
                u_m = 1.0 / den_m
            else:
                u_l = (np.abs(1.0 + c + c * lj) + abs(c) * r_l) / den_l
                u_m = (np.abs((1.0 + c) * m + c) + abs(1.0 + c) * r_m) / den_m
            for u, d in ((u_l, den_l), (u_m, den_m)):
                u = np.where((d > 0) & ~np.isnan(u), u, np.inf)
                best = np.minimum(best, u)
            lmax = np.minimum(lmax, np.where(np.isnan(xhi), np.inf, np.abs(lj) * np.exp(xhi)))
            den = np.maximum(den, np.where(np.isnan(den_l), -np.inf, den_l))
            fj = _peak_float(kind, c, lj)
            gmin = np.maximum(gmin, fj - r_l / (np.maximum(den_l, 0.0) * np.abs(1.0 + lj)))
        # g = α + β/(1 + L): g' = −β·L'/(1+L)², g'' = −β·(L''/(1+L)² − 2L'²/(1+L)³)
        dl = lmax * lam
        ddl = lmax * (lam * lam + dlam)
        g1 = dl / den ** 2
        g2 = ddl / den ** 2 + 2.0 * dl * dl / den ** 3
        curv = g2 + g1 * g1 / gmin  # |f''| <= |g''| + |g'|²/|g|
        curv = np.where((den > 0) & (gmin > 0) & ~np.isnan(curv), curv, np.inf)
        h = w2 - w1
        for lamj, lj, sign in ((lam1, L1, 1.0), (lam2, L2, -1.0)):
            g = alpha + beta / (1.0 + lj)
            dg = -beta * lj * lamj / (1.0 + lj) ** 2
            slope = np.real(np.conj(g) * dg) / np.abs(g)
            u = np.abs(g) + np.maximum(0.0, sign * slope * h + 0.5 * curv * h * h)
            best = np.minimum(best, np.where(np.isnan(u), np.inf, u))
    return best * (1.0 + 1e-13)


def _tail_level(kind, best, c):
    """m such that |L| <= m bounds f below ``best`` (half of the largest such m)."""
    if kind == "S":
        need = 1.0 - 1.0 / best
    elif kind == "T":
        need = best / (1.0 + best)
    else:
        need = (best - abs(1.0 + c)) / (best + abs(c))
    return 0.5 * need if need > 0 else None  # the sup may be the ω → ∞ limit itself


def _golden_max(f, lo, hi):
    """(max, argmax) of a unimodal f on [lo, hi] by golden-section search at MP precision."""
    lo, hi = MP.mpf(lo), MP.mpf(hi)
    g = (MP.sqrt(5) - 1) / 2
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = f(x1), f(x2)
    tol = max(abs(lo), abs(hi)) * MP.mpf(10) ** -22
    while hi - lo > tol:
        if f1 >= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = f(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = f(x2)
    return (f1, x1) if f1 >= f2 else (f2, x2)


# A polished maximum is set aside on the neighbourhood where f falls monotonically (checked
# on a geometric ladder of 60 distances) to value·(1 − 3·RIVAL); subdivision must then show
# f < value·(1 − RIVAL) elsewhere. A rival within RIVAL makes the frequency ill-defined.


def _neighbourhood(f, value, center, scale, drop, sides=(-1, 1)):
    """((lo, hi), flat): the range around ``center`` on which f falls monotonically (on a
    geometric ladder of 60 distances up to 0.5·scale) until it is ``drop`` below ``value``.
    flat: on some side it did not fall that far (a plateau, or f rose again first)."""
    ends = {-1: float(center), 1: float(center)}
    flat = False
    for sign in sides:
        last = value
        for d in scale * np.logspace(-14, math.log10(0.5), 60):
            x = center + sign * MP.mpf(d)
            fx = f(x)
            if fx > last:
                flat = True
                break
            last = fx
            ends[sign] = float(x)
            if fx <= value - drop:
                break
        else:
            flat = True
    return (ends[-1], ends[1]), flat


class _Peak:
    """Branch-and-bound for sup f on the sampled axis, around polished local maxima.

    Near a maximum the interval bound is only first-order in the step, so proving a
    maximum by subdivision alone needs ~1/sqrt(tol) intervals. Instead each local maximum
    found is polished at 60 digits and set aside with a neighbourhood on which f falls
    monotonically (``_neighbourhood``); subdivision then only has to show that nothing
    outside these neighbourhoods comes within RIVAL (relative) of the best value. A second
    maximum that does is polished and set aside in turn, and makes the frequency ill-defined."""

    def __init__(self, fac, kind, c, cf, loop, limit, scale):
        self.fac, self.kind, self.c, self.cf = fac, kind, c, cf
        self.f = lambda x: _peak_value(kind, loop.L(x), c)
        self.limit, self.scale = limit, scale
        self.peaks = []     # (value, where) at 60 digits
        self.excluded = []  # (lo, hi) float ranges set aside
        self.flat = False
        self.polished = 0
        self.uncertainty = 0.0  # relative: how far above the value the bound still allows

    def _outside(self, x):
        out = np.ones(x.shape, dtype=bool)
        for lo, hi in self.excluded:
            out &= (x < lo) | (x > hi)
        return out

    def _set_aside(self, value, where, sides=(-1, 1), scale=None):
        drop = 3 * RIVAL * value
        box, flat = _neighbourhood(self.f, value, where, scale or where, drop, sides)
        # a plateau has no well-conditioned frequency (but a maximum at ω = 0 is exact)
        if where > 0 and (flat or drop >= 0.9 * (value - self.limit)):
            self.flat = True
        self.excluded.append(box)

    def add_special(self, value, where):
        """A maximum at ω = 0 (one-sided) when it is the best so far."""
        self.peaks.append((value, where))
        self._set_aside(value, where, sides=(1,), scale=self.scale)

    def add_peak(self, w0):
        self.polished += 1
        value, where = _polish_around(self.f, w0)
        for i, (lo, hi) in enumerate(self.excluded):  # climbed back into a known peak
            if lo * (1 - 1e-9) <= float(where) <= hi * (1 + 1e-9):
                self.flat = True
                self.excluded[i] = (min(lo, w0), max(hi, w0))
                return
        self.peaks.append((value, where))
        self._set_aside(value, where)

    def best(self):
        return max(self.peaks, key=lambda t: t[0])[0] if self.peaks else MP.mpf(0)

    def run(self, a, b, la, lb, start_w, shared=None):
        fac, kind, cf = self.fac, self.kind, self.cf
        if start_w > 0 and math.isfinite(start_w):
            self.add_peak(start_w)
        upper = _interval_upper(fac, kind, cf, a, b, la, lb, shared)
        for _ in range(200):
            a, b, la, lb, upper = self._split_at_boxes(a, b, la, lb, upper)
            v = float(self.best())
            # once the frequency is known to be ill-defined only the value matters
            rel = 1e-10 if (self.flat or self.polished > 30) else -RIVAL
            keep = (upper > v * (1 + rel)) & self._outside(0.5 * (a + b))
            a, b, la, lb = a[keep], b[keep], la[keep], lb[keep]
            if a.size == 0:
                return
            split = (b - a) > 4e-16 * b
            if a.size > 200_000 or not split.any():
                # unresolved within float resolution or count: only a plateau does this
                self.flat = True
                self.uncertainty = max(self.uncertainty, float(np.max(upper[keep])) / v - 1)
                return
            pa, pb = a[split], b[split]
            pts = pa[:, None] + (pb - pa)[:, None] * (np.arange(1, 8) / 8.0)[None, :]
            lp = fac.L(pts.ravel()).reshape(pts.shape)
            fp = np.where(self._outside(pts.ravel()).reshape(pts.shape),
                          _peak_float(kind, cf, lp), -np.inf)
            i = np.unravel_index(np.nanargmax(fp), fp.shape)
            if fp[i] > v * (1 + rel):
                self.add_peak(float(pts[i]))
            na = np.concatenate([pa[:, None], pts], axis=1).ravel()
            nb = np.concatenate([pts, pb[:, None]], axis=1).ravel()
            nla = np.concatenate([la[split][:, None], lp], axis=1).ravel()
            nlb = np.concatenate([lp, lb[split][:, None]], axis=1).ravel()
            a = np.concatenate([a[~split], na])
            b = np.concatenate([b[~split], nb])
            la = np.concatenate([la[~split], nla])
            lb = np.concatenate([lb[~split], nlb])
            upper = _interval_upper(fac, kind, cf, a, b, la, lb)
        self.flat = True

    def _split_at_boxes(self, a, b, la, lb, upper):
        """Cut intervals at the edges of set-aside neighbourhoods so none straddles one."""
        edges = np.array([e for box in self.excluded for e in box])
        if edges.size == 0:
            return a, b, la, lb, upper
        hit = np.zeros(a.shape, dtype=bool)
        for e in edges:
            hit |= (a < e) & (b > e)
        if not hit.any():
            return a, b, la, lb, upper
        pieces = [np.concatenate([[a[i]], np.sort(edges[(edges > a[i]) & (edges < b[i])]), [b[i]]])
                  for i in np.flatnonzero(hit)]
        na = np.concatenate([p[:-1] for p in pieces])
        nb = np.concatenate([p[1:] for p in pieces])
        inner = np.concatenate([p[1:-1] for p in pieces])
        lmap = dict(zip(inner.tolist(), self.fac.L(inner).tolist()))
        for i in np.flatnonzero(hit):
            lmap[a[i]], lmap[b[i]] = la[i], lb[i]
        nla = np.array([lmap[x] for x in na.tolist()])
        nlb = np.array([lmap[x] for x in nb.tolist()])
        nu = _interval_upper(self.fac, self.kind, self.cf, na, nb, nla, nlb)
        keep = ~hit
        return (np.concatenate([a[keep], na]), np.concatenate([b[keep], nb]),
                np.concatenate([la[keep], nla]), np.concatenate([lb[keep], nlb]),
                np.concatenate([upper[keep], nu]))


def _delayed_peaks(loop, fac, c, axis_w, notes=None, kinds=_KINDS):
    """{kind: (sup value, frequency, well defined)} for a strictly proper delayed loop."""
    if axis_w:
        return {k: (MP.inf, MP.mpf(axis_w[0]), False) for k in kinds}
    cf = float(c)
    pole_axis = sorted({b for a, b, _ in fac.poles if a == 0 and b >= 0})
    specials = {k: [(_value_at_zero(loop, k, c), MP.mpf(0))] for k in _KINDS}
    for k, v in (("S", MP.mpf(1)), ("T", MP.mpf(0)), ("D", abs(1 + c))):
        specials[k].append((v, MP.inf))  # the ω → ∞ limits
    for b in pole_axis:  # at an open-loop axis pole: S -> 0, T -> 1, S + c -> c
        if b > 0:
            for k, v in (("S", MP.mpf(0)), ("T", MP.mpf(1)), ("D", abs(c))):
                specials[k].append((v, MP.mpf(b)))
    step = math.radians(0.5)
    hi = 10.0 * fac.large_scale
    while True:
        w, valid = fac.grid(0.0, hi, step, pole_axis)
        lw = fac.L(w)
        samples = {}
        for k in kinds:
            fw = _peak_float(k, cf, lw)
            i = int(np.nanargmax(fw))
            samples[k] = (float(fw[i]), float(w[i]))
        best = {k: max([samples[k][0]] + [float(v) for v, _ in specials[k]]) for k in kinds}
        levels = {k: _tail_level(k, best[k], cf) for k in kinds}
        if None in levels.values() and loop.tau > 0:  # a delay always lifts f above its limit
            raise ReferenceDeclined("no tail bound for a delayed loop's peak")
        m = min(v for v in levels.values() if v is not None)
        top = _largest_positive_root(_level_polynomial(loop.n, loop.d, m))
        if top is None or float(MP.sqrt(top)) <= hi:
            break
        hi = 1.01 * float(MP.sqrt(top))
    a, b = w[:-1][valid], w[1:][valid]
    la, lb = lw[:-1][valid], lw[1:][valid]
    shared = _loop_bounds(fac, a, b)
    out = {}
    for k in kinds:
        if levels[k] is None:  # τ = 0 only (``sampled_figures``): left undetermined
            out[k] = (MP.nan, MP.nan, False)
            continue
        limit = specials[k][1][0]
        peak = _Peak(fac, k, c, cf, loop, limit, fac.small_scale)
        zero_value = specials[k][0][0]
        at_zero = zero_value >= samples[k][0] * (1 - 1e-12)
        if at_zero:
            peak.add_special(zero_value, MP.mpf(0))  # f(0) is the best: an even maximum
        peak.run(a, b, la, lb, 0.0 if at_zero else samples[k][1], shared)
        value, where = max(peak.peaks + specials[k], key=lambda t: t[0])
        gap = value * RIVAL
        rivals = [v for v, x in peak.peaks + specials[k] if x != where]
        defined = (not peak.flat and MP.isfinite(where) and value > 0
                   and all(value - v > gap for v in rivals))
        if peak.uncertainty > 1e-12 and notes is not None:
            notes.append(f"{k} peak on a plateau: value certified to {peak.uncertainty:.1e} "
                         "relative")
        out[k] = (value, where, defined)
    return out


def _polish_around(f, w0):
    """Golden-section maximum near a sample point, on a bracket widened until f is lower at
    both ends than in the middle."""
    center = MP.mpf(w0)
    fc = f(center)
    for rel in (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-3, 1e-2):
        lo, hi = center * (1 - rel), center * (1 + rel)
        flo, fhi = f(lo), f(hi)
        if flo < fc and fhi < fc:
            return _golden_max(f, lo, hi)
        if flo > fc or fhi > fc:  # climb towards the larger side and start again
            center, fc = (lo, flo) if flo > fhi else (hi, fhi)
    return fc, center


# ---------------------------------------------------------------------------------------
# delayed loops: closed-loop stability by the argument principle
# ---------------------------------------------------------------------------------------
def _F_mp(loop, s):
    return MP.polyval(loop.den_mp, s) + MP.polyval(loop.num_mp, s) * MP.exp(-s * loop.tau_mp)


def _zero_multiplicity_at_origin(loop):
    """Order of the zero of F(s) = D(s) + N(s)e^{-sτ} at s = 0, from its Taylor coefficients."""
    if loop.n[0] + loop.d[0] != 0:
        return 0
    tau = loop.tau_mp
    for k in range(1, 4 * (loop.deg_d + 2)):
        dk = MP.mpf(loop.d[k]) if k < len(loop.d) else MP.mpf(0)
        terms = [MP.mpf(loop.n[i]) * (-tau) ** (k - i) / MP.factorial(k - i)
                 for i in range(min(k, len(loop.n) - 1) + 1)]
        total = dk + MP.fsum(terms)
        size = abs(dk) + MP.fsum(abs(t) for t in terms)
        if abs(total) > MP.mpf(10) ** -40 * size:
            return k
    raise ReferenceDeclined("F vanishes to high order at s = 0")


def _track_argument(loop, fac, lo, hi):
    """Continuous change of arg F(jω) on [lo, hi] (F = D + N·e^{-sτ}, divided by lc(D)), with
    axis zeros of F found on the way: (change, [ω of axis zeros])."""
    sin_limit = math.sin(math.pi / 8)
    w, _ = fac.grid(lo, hi, math.pi / 8, ())

    def values(x):
        ld, ad = fac._parts(fac.poles, x)
        ln_, an = fac._parts(fac.zeros, x)
        ln_ = ln_ + fac.lnk
        an = an + fac.argk - fac.tau * x
        top = np.maximum(ld, ln_)
        dv = np.exp(ld - top + 1j * ad)
        nv = np.exp(ln_ - top + 1j * an)
        return dv + nv, np.abs(dv), np.abs(nv)

    fw, dw, nw = values(w)
    stuck = set()  # steps at float resolution the bound cannot certify
    while True:
        a, b = w[:-1], w[1:]
        d1, d2, yd = fac.log_bounds(a, b, [(fac.poles, 1)], delay=False)
        n1, n2, yn = fac.log_bounds(a, b, [(fac.zeros, 1)], delay=True)
        with np.errstate(invalid="ignore"):  # 0·inf at a root of D: that end gives no bound
            r1 = dw[:-1] * _relative_change(*d1, yd) + nw[:-1] * _relative_change(*n1, yn)
            r2 = dw[1:] * _relative_change(*d2, yd) + nw[1:] * _relative_change(*n2, yn)
        r1 = np.where(np.isnan(r1), np.inf, r1)
        r2 = np.where(np.isnan(r2), np.inf, r2)
        ok = (r1 < sin_limit * np.abs(fw[:-1])) | (r2 < sin_limit * np.abs(fw[1:]))
        bad = ~ok
        tiny = (b - a) <= 1e-13 * b
        stuck.update((float(a[i]), float(b[i])) for i in np.flatnonzero(bad & tiny))
        bad &= ~tiny
        if not bad.any():
            break
        pa, pb = a[bad], b[bad]
        t = np.arange(1, 8) / 8.0
        new = (pa[:, None] + (pb - pa)[:, None] * t[None, :]).ravel()
        nf, nd, nn = values(new)
        w = np.concatenate([w, new])
        order = np.argsort(w, kind="stable")
        w = w[order]
        fw = np.concatenate([fw, nf])[order]
        dw = np.concatenate([dw, nd])[order]
        nw = np.concatenate([nw, nn])[order]
        if w.size > MAX_GRID:
            raise ReferenceDeclined("argument tracking did not resolve")
    unresolved = []  # merged runs of stuck steps
    for x1, x2 in sorted(stuck):
        if unresolved and x1 <= unresolved[-1][1]:
            unresolved[-1] = (unresolved[-1][0], max(unresolved[-1][1], x2))
        else:
            unresolved.append((x1, x2))
    steps = np.angle(fw[1:] / fw[:-1])
    skip = np.zeros(steps.size, dtype=bool)
    axis_zeros = []
    change = 0.0
    for x1, x2 in unresolved:
        i1, i2 = np.searchsorted(w, x1), np.searchsorted(w, x2)
        skip[i1:i2] = True
        # a zero r of F at or near the axis: its own angle change (passed on the right when
        # on the axis) plus the rest of F, which varies slowly there
        root = MP.findroot(lambda s: _F_mp(loop, s), MP.mpc(0, 0.5 * (x1 + x2)))
        if abs(root - MP.mpc(0, 0.5 * (x1 + x2))) > 1e-6 * x2:
            raise ReferenceDeclined("argument tracking: no zero of F near an unresolved step")
        a_r = MP.mpf(0) if _on_axis(root) else root.real
        if a_r == 0:
            axis_zeros.append(float(root.imag))
        lo_, hi_ = MP.mpf(w[i1]), MP.mpf(w[i2])
        g = lambda x: _F_mp(loop, MP.mpc(0, x)) / (MP.mpc(0, x) - root)
        change += float(_angle_mp(a_r, root.imag, hi_) - _angle_mp(a_r, root.imag, lo_)
                        + MP.arg(g(hi_) / g(lo_)))
    change += float(np.sum(steps[~skip]))
    return change, axis_zeros


def _delayed_stability(loop, fac):
    """(open-RHP zeros, axis zeros, ω of axis zeros of the reduced F) of D + N·e^{-sτ}."""
    rhp, axis = 0, 0
    if len(loop.common) > 1:  # cancelled factors are zeros of F as they stand
        rhp, axis = _count_half_planes(_roots_with_multiplicity(loop.common))
    m0 = _zero_multiplicity_at_origin(loop)
    top = _largest_positive_root(_level_polynomial(loop.n, loop.d, 0.5))
    hi = float(MP.sqrt(top)) if top is not None else 0.0
    lo = 0.0 if m0 == 0 else fac.gap_width(0.0)
    change, axis_w = (0.0, []) if hi <= lo else _track_argument(loop, fac, lo, hi)
    # beyond hi: arg F = arg D + arg(1 + L) with |L| <= 1/2, so 1 + L stays near 1
    x = np.array([max(hi, lo)])
    tail = sum(m * (0.5 * math.pi - float(_angle(a, b, x)[0])) for a, b, m in fac.poles)
    tail -= float(np.angle(1.0 + fac.L(x))[0])
    z = 0.5 * loop.deg_d - (change + tail) / math.pi - 0.5 * m0
    if abs(z - round(z)) > 0.05:
        raise ReferenceDeclined(f"argument principle gave a non-integer count {z}")
    axis_w = sorted(axis_w)
    return rhp + int(round(z)), axis + m0 + 2 * len(axis_w), ([0.0] if m0 else []) + axis_w


def semicircle_winding(num, den, delay, radius, points=200_001):
    """Change of arg F(s) along s = R·e^{jφ}, φ from −π/2 to π/2 (a numerical check of the
    asymptotic deg D·π used by the argument principle)."""
    phi = np.linspace(-0.5 * math.pi, 0.5 * math.pi, points)
    s = radius * np.exp(1j * phi)
    f = np.polyval(den, s) + np.polyval(num, s) * np.exp(-s * delay)
    return float(np.sum(np.angle(f[1:] / f[:-1])))


# ---------------------------------------------------------------------------------------
# entry point
# ---------------------------------------------------------------------------------------
def reference(num, den, delay=0.0, *, skew=0.0, floor=1e-6) -> Reference:
    """Reference analysis of L(s) = N(s)/D(s)·e^{-s·delay} (coefficients highest power first)."""
    loop = _Loop(num, den, float(delay))
    c = (MP.mpf(skew) - 1) / 2
    c_frac = (Fraction(float(skew)) - 1) / 2
    full_n, full_d = loop.num_int, loop.den_int
    well_posed = not (len(full_n) == len(full_d) and full_n[-1] + full_d[-1] == 0)
    if loop.tau > 0 and loop.deg_n >= loop.deg_d and not loop.zero_loop:
        raise ValueError("a delayed loop must be strictly proper")
    notes = []
    gc = _gain_crossovers(loop)
    pm = [_phase_margin(loop, w) for w in gc]
    if loop.tau == 0:
        closed = _add(full_d, full_n)
        if not closed:
            raise ValueError("L = −1 identically")
        rhp, axis = _count_half_planes(_roots_with_multiplicity(closed))
        pc = _rational_phase_crossovers(loop)
        axis_w = _closed_loop_axis_frequencies_rational(loop)
        peaks = {k: _rational_peak(loop, k, c, c_frac, axis_w) for k in _KINDS}
    else:
        fac = _Factored(loop)
        pc = _delayed_phase_crossings(loop, fac, floor)
        rhp, axis, axis_w = _delayed_stability(loop, fac)
        peaks = _delayed_peaks(loop, fac, c, axis_w, notes)
    gm = [1 / abs(loop.L(w)) for w in pc]
    stable = rhp == 0 and axis == 0 and well_posed
    l_inf = _limits(loop, c)[0]
    if not stable:
        dm = 0.0
    elif abs(l_inf) >= 1:
        # 1 + L(∞)e^{-sτ} then has zeros with Re s >= 0 for every τ > 0 (neutral type): the
        # formula below would report a reserve that does not exist
        dm = 0.0
        notes.append("|L(∞)| >= 1: any delay destabilizes, delay margin 0")
    elif not gc:
        dm = math.inf
    else:
        dm = float(min(MP.radians(p % 360) / w for p, w in zip(pm, gc)))
    s_v, s_w, s_ok = peaks["S"]
    t_v, t_w, t_ok = peaks["T"]
    d_v, d_w, d_ok = peaks["D"]
    alpha = float(1 / d_v) if stable and MP.isfinite(d_v) else 0.0
    return Reference(
        gain_crossovers=[float(w) for w in gc],
        phase_margins_deg=[float(p) for p in pm],
        phase_crossovers=[float(w) for w in pc],
        gain_margins=[float(g) for g in gm],
        delay_margin_s=dm,
        peak_sensitivity=float(s_v), peak_sensitivity_frequency=float(s_w),
        peak_complementary_sensitivity=float(t_v),
        peak_complementary_sensitivity_frequency=float(t_w),
        disk_margin=alpha, disk_margin_frequency=float(d_w),
        rhp_poles=int(rhp), axis_poles=int(axis), closed_loop_stable=bool(stable),
        well_posed=bool(well_posed), high_frequency_gain=float(abs(l_inf)),
        delay=loop.tau, skew=float(skew), floor=float(floor),
        peak_sensitivity_well_defined=bool(s_ok),
        peak_complementary_sensitivity_well_defined=bool(t_ok),
        disk_margin_well_defined=bool(d_ok), notes=notes)


# ---------------------------------------------------------------------------------------
# helpers for tests: other views of the same machinery
# ---------------------------------------------------------------------------------------
def closed_loop_poles(num, den):
    """Roots of D + N (rational loop) with multiplicities, as [(complex, m)]."""
    n, d = _ints_over_common_scale(_strip_leading([float(c) for c in num]) or [0.0],
                                   _strip_leading([float(c) for c in den]))
    return [(complex(r), m) for r, m in _roots_with_multiplicity(_add(d, n))]


def peak_gain(num, den):
    """(sup_ω |N/D(jω)|, where) of a rational function, from the stationary points in x."""
    loop = _Loop(num, den, 0.0)
    a2, b2 = _abs2(loop.n), _abs2(loop.d)
    stationary = _sub(_mul(_deriv(a2), b2), _mul(a2, _deriv(b2)))
    cands = [(abs(loop.L(MP.sqrt(x))), MP.sqrt(x)) for x in _positive_real_roots(stationary)]
    if loop.d[0] != 0:
        cands.append((abs(MP.mpf(loop.n[0]) / loop.d[0]) if loop.n else MP.mpf(0), MP.mpf(0)))
    value, where = max(cands, key=lambda t: t[0])
    return float(value), float(where)


def sampled_figures(num, den, delay=0.0, *, skew=0.0, kinds=_KINDS):
    """The delayed-loop (sampling) machinery on any strictly proper loop, τ = 0 included:
    {'S'|'T'|'D': (value, frequency)}, rhp, axis. Lets tests check it against the exact
    rational algebra."""
    loop = _Loop(num, den, float(delay))
    if loop.deg_n >= loop.deg_d:
        raise ValueError("strictly proper loops only")
    fac = _Factored(loop)
    c = (MP.mpf(skew) - 1) / 2
    rhp, axis, axis_w = _delayed_stability(loop, fac)
    peaks = _delayed_peaks(loop, fac, c, axis_w, kinds=kinds)
    return {k: (float(v), float(w)) for k, (v, w, _) in peaks.items()}, rhp, axis


# ---------------------------------------------------------------------------------------
# loop generators: lists of (num, den, delay) with float coefficients, highest power first
# ---------------------------------------------------------------------------------------
def _random_roots(rng, count, lo, hi, unstable=0.0, zeta_lo=-2.0):
    """Real roots and complex pairs with moduli log-uniform on [10^lo, 10^hi]."""
    roots = []
    while len(roots) < count:
        mod = 10.0 ** rng.uniform(lo, hi)
        sign = -1.0 if rng.random() < unstable else 1.0
        if count - len(roots) >= 2 and rng.random() < 0.5:
            zeta = min(10.0 ** rng.uniform(zeta_lo, 0.0), 0.99)
            re, im = -sign * zeta * mod, mod * math.sqrt(1.0 - zeta * zeta)
            roots += [complex(re, im), complex(re, -im)]
        else:
            roots.append(complex(-sign * mod, 0.0))
    return roots


def _poly(roots):
    return [float(c) for c in np.real(np.poly(roots))] if roots else [1.0]


def _gain_for(num, den, omega, target):
    """Gain k such that |k·N/D(jω)| = target at ω (for loops that cross over somewhere)."""
    value = abs(np.polyval(num, 1j * omega) / np.polyval(den, 1j * omega))
    return target / value if value > 0 and math.isfinite(value) else 1.0


def wide_scale_loops(rng, n):
    """Rational loops with real and complex poles (some unstable) and zeros whose moduli
    are spread log-uniformly over 1e-4 … 1e4; orders 1–8; gains placing |L| near 1
    somewhere in the band so that most have crossovers."""
    out = []
    for _ in range(n):
        order = int(rng.integers(1, 9))
        poles = _random_roots(rng, order, -4, 4, unstable=0.15)
        zcount = int(rng.integers(0, order + 1)) if rng.random() < 0.1 else int(rng.integers(0, order))
        zeros = _random_roots(rng, zcount, -4, 4, unstable=0.2)
        den, num = _poly(poles), _poly(zeros)
        k = _gain_for(num, den, 10.0 ** rng.uniform(-4, 4), 10.0 ** rng.uniform(-1, 1))
        out.append(([k * c for c in num], den, 0.0))
    return out


def fast_lag_loops(rng, n):
    """g/(τs+1)^m, g/((s+a)(τs+1)^m) and g(s+a)/(s(τs+1)^m): τ in 1e-7 … 1e-2, m in 1–6."""
    out = []
    for i in range(n):
        tau = 10.0 ** rng.uniform(-7, -2)
        m = int(rng.integers(1, 7))
        lag = [float(c) for c in (np.poly1d([tau, 1.0]) ** m).coeffs]
        kind = i % 3
        a = 10.0 ** rng.uniform(-1, 1)
        if kind == 0:
            num, den = [10.0 ** rng.uniform(-0.5, 1.0)], lag
        elif kind == 1:
            num, den = [a * 10.0 ** rng.uniform(0, 3)], [float(c) for c in np.polymul([1.0, a], lag)]
        else:
            g = 10.0 ** rng.uniform(-1, 2)
            num, den = [g, g * a], [float(c) for c in np.polymul([1.0, 0.0], lag)]
        out.append((num, den, 0.0))
    return out


def _min_abs_on_axis(den):
    """min_ω |D(jω)| at 60 digits (from the stationary points of |D|² in x)."""
    d = [mpmath.mpf(c) for c in den][::-1]  # ascending
    e = [d[i] * (-1) ** (i // 2) for i in range(0, len(d), 2)]
    o = [d[i] * (-1) ** (i // 2) for i in range(1, len(d), 2)]
    sq = [mpmath.mpf(0)] * (2 * max(len(e), len(o) + 1))
    for i, a in enumerate(e):
        for j, b in enumerate(e):
            sq[i + j] += a * b
    for i, a in enumerate(o):
        for j, b in enumerate(o):
            sq[i + j + 1] += a * b
    while sq and sq[-1] == 0:
        sq.pop()
    deriv = [i * sq[i] for i in range(1, len(sq))]
    with mpmath.workdps(50):
        xs = [r.real for r in mpmath.polyroots(deriv[::-1], maxsteps=200, extraprec=100)
              if abs(mpmath.im(r)) < 1e-30 * abs(r) and mpmath.re(r) > 0] if len(deriv) > 1 else []
        return min(mpmath.sqrt(mpmath.polyval(sq[::-1], x)) for x in xs + [mpmath.mpf(0)])


def near_tangent_loops(rng, n):
    """Lightly damped resonant loops scaled so that max|L| = 1 + δ, δ = ±1e-6 … 1e-3
    (mostly +: two gain crossovers close together), some with a far extra pole."""
    out = []
    for i in range(n):
        zeta = 10.0 ** rng.uniform(-2.5, -0.5)
        wn = 10.0 ** rng.uniform(-3, 3)
        den = [1.0, 2.0 * zeta * wn, wn * wn]
        if i % 2:
            p = wn * 10.0 ** rng.uniform(1, 3)
            den = [float(c) for c in np.polymul(den, [1.0 / p, 1.0])]
        delta = 10.0 ** rng.uniform(-6, -3) * (1.0 if rng.random() < 0.8 else -1.0)
        k = float((1 + delta) * _min_abs_on_axis(den))
        out.append(([k], den, 0.0))
    return out


def _floor_frequency(num, den, floor=1e-6):
    """Rough largest ω with |N/D(jω)| >= floor (for keeping the number of crossings modest)."""
    w = np.logspace(-6, 12, 4000)
    mag = np.abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
    above = np.flatnonzero(mag >= floor)
    return float(w[above[-1]]) if above.size else 0.0


def _delay_for(rng, num, den, lo, hi, max_turns=1500.0):
    """A delay log-uniform on [10^lo, 10^hi], reduced so that ω_floor·τ stays <= max_turns
    (at most ~240 phase crossings above |L| = 1e-6)."""
    tau = 10.0 ** rng.uniform(lo, hi)
    wf = _floor_frequency(num, den)
    return min(tau, max_turns / wf) if wf > 0 else tau


def delayed_small_gain_loops(rng, n):
    """k·e^{-sτ}/(s + a), k·e^{-sτ}/((s + a)(s + b)), k·e^{-sτ}/(s(s + a)), k in 1e-5 … 1e-2."""
    out = []
    for i in range(n):
        k = 10.0 ** rng.uniform(-5, -2)
        a = 10.0 ** rng.uniform(-2, 1)
        kind = i % 3
        if kind == 0:
            den = [1.0, a]
        elif kind == 1:
            den = [float(c) for c in np.polymul([1.0, a], [1.0, 10.0 ** rng.uniform(-2, 1)])]
        else:
            den = [1.0, a, 0.0]
        out.append(([k], den, _delay_for(rng, [k], den, -2, 0)))
    return out


def _dyadic_round(x, bits=6):
    """x rounded to a multiple of 2^-bits: products of a few such numbers are exact floats,
    so s² + w² stays a factor of the expanded denominator and its roots stay on the axis."""
    return max(round(x * 2 ** bits), 1) / 2 ** bits


def delayed_undamped_loops(rng, n):
    """Delayed loops with an open-loop pole pair exactly on the axis, s² + w², and a zero at
    the origin or a PD-like zero, so that the closed loop can be stable:
    K·s·e^{-sτ}/((s² + w²)(s + a)) and K·(s + z)·e^{-sτ}/((s² + w²)(s + a)(s + b)); w, a, b
    dyadic so that the expanded coefficients are exact."""
    out = []
    for i in range(n):
        w = _dyadic_round(10.0 ** rng.uniform(-0.5, 1.5))
        a = _dyadic_round(10.0 ** rng.uniform(-1, 1))
        tau = 10.0 ** rng.uniform(-3, -1)
        base = np.polymul([1.0, 0.0, w * w], [1.0, a])
        if i % 2 == 0:
            k = w * 10.0 ** rng.uniform(-3, -1)
            num, den = [k, 0.0], [float(c) for c in base]
        else:
            b = _dyadic_round(w * 10.0 ** rng.uniform(0, 1))
            z = w * 10.0 ** rng.uniform(-3, -1)
            k = w * b * 10.0 ** rng.uniform(-3, -1)
            num, den = [k, k * z], [float(c) for c in np.polymul(base, [1.0, b])]
        out.append((num, den, tau))
    return out


def delayed_loops(rng, n):
    """Strictly proper delayed loops of orders 1–6 (poles 1e-2 … 1e2, a few unstable, some
    zeros) with delays 1e-3 … 1 and gains that put |L| near 1 somewhere."""
    out = []
    for _ in range(n):
        order = int(rng.integers(1, 7))
        poles = _random_roots(rng, order, -2, 2, unstable=0.1, zeta_lo=-1.5)
        zeros = _random_roots(rng, int(rng.integers(0, order)), -2, 2, unstable=0.2)
        den, num = _poly(poles), _poly(zeros)
        k = _gain_for(num, den, 10.0 ** rng.uniform(-2, 2), 10.0 ** rng.uniform(-0.7, 0.7))
        num = [k * c for c in num]
        out.append((num, den, _delay_for(rng, num, den, -3, 0)))
    return out


LOOP_CLASSES = {
    "wide_scale": wide_scale_loops,
    "fast_lag": fast_lag_loops,
    "near_tangent": near_tangent_loops,
    "delayed_small_gain": delayed_small_gain_loops,
    "delayed_undamped": delayed_undamped_loops,
    "delayed": delayed_loops,
}
