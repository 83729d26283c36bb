"""The singular-value (multivariable) gain and phase margins of aerospace practice, from
the peaks of S and T at one break point.

With L the loop at the plant input (or output),

    α = min_ω σ_min(I + L(jω)) = 1/‖S‖∞,     β = min_ω σ_min(I + L(jω)⁻¹) = 1/‖T‖∞,

and every channel may take, simultaneously, a gain in [1/(1 + α), 1/(1 − α)] (no upper
limit when α >= 1) or in [1 − β, 1 + β], and a phase in ±2·asin(α/2) or ±2·asin(β/2),
without losing closed-loop stability (Lavretsky & Wise, *Robust and Adaptive Control with
Aerospace Applications*, Springer 2013, the multivariable stability margins of the
robust servomechanism LQR design; Wiese et al., AIAA JGCD 2015, quote their margins so).

Each interval comes from its own argument. With gains G = diag(g_j) at the break point,
I + L·G = (I + L + E)(I + E)⁻¹ for G = (I + E)⁻¹, nonsingular on the axis while σ_max(E) <
σ_min(I + L) = α; and I + L·G = (I + L)(I + T·E) for G = I + E, while σ_max(E) < 1/‖T‖∞ = β.
A G with some gains from one interval and some from the other is covered by neither
argument, so the union of the intervals is no guarantee (the spinning satellite with K = I
has α = β = 0.0995 and loses stability at the gains (0.9005, 1.1105), one end of each).
The gain interval reported is therefore one of them: the one whose nearer end is farther in
dB, S's when α >= β, else T's; its two-sided reserve is 20·log10(1 + max(α, β)). The phase
intervals are both symmetric about 0, so the wider one, ±2·asin(max(α, β)/2), is the union
and a guarantee.

The guarantee holds for full (unstructured) perturbations; the multiloop disk margin
(:func:`raclab.mimo.multiloop_disk_margin`, diagonal perturbations) is never smaller. Each
figure here is a reserve: 0 (and a gain interval of [1, 1]) when the nominal loop is not
stable. The peaks come from :func:`~raclab.mimo.sensitivity_peaks_of`, to its stated
relative tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._format import PlainFields
from .._values import ValueEquality
from ._interconnect import checked_pair, checked_side, plant_and_controller
from .peaks import peaks_at
from .stability import closed_loop_stable

__all__ = ["SingularValueMargins", "singular_value_margins", "singular_value_margins_of"]


@dataclass(frozen=True, eq=False)
class SingularValueMargins(PlainFields, ValueEquality):
    """The singular-value gain and phase margins at one break point (module docstring).

    Attributes
    ----------
    at : str
        "input" or "output".
    alpha : float
        min σ_min(I + L) = 1/‖S‖∞ (0 when the loop is not stable).
    beta : float
        min σ_min(I + L⁻¹) = 1/‖T‖∞ (0 when the loop is not stable).
    gain_interval : (float, float)
        The simultaneous gain factors guaranteed: the S interval [1/(1 + α), 1/(1 − α)]
        when α >= β, else the T interval [1 − β, 1 + β] (module docstring; their union is
        not a guarantee).
    gain_margin_lower_db, gain_margin_upper_db : float
        Its ends in dB (−inf and inf: no limit).
    phase_margin_deg : float
        The simultaneous phase variation guaranteed, in degrees.
    closed_loop_stable : bool
        The nominal loop's stability.
    """

    at: str
    alpha: float
    beta: float
    gain_interval: tuple[float, float]
    gain_margin_lower_db: float
    gain_margin_upper_db: float
    phase_margin_deg: float
    closed_loop_stable: bool

    @property
    def gain_reserve_db(self) -> float:
        """The two-sided gain reserve in dB: the nearer end of the gain interval, >= 0."""
        return min(-self.gain_margin_lower_db, self.gain_margin_upper_db)

    @property
    def gain_interval_from(self) -> str:
        """Which guarantee the gain interval is: ``"S"`` (α) or ``"T"`` (β)."""
        return "S" if self.alpha >= self.beta else "T"

    @property
    def union_gain_interval(self) -> tuple[float, float]:
        """The union of the S and T intervals, the form in which Lavretsky & Wise and the
        papers that use their margins quote them: **not a guarantee** (module docstring),
        kept to compare with published figures, as the signed phase margin is for display."""
        if not self.closed_loop_stable:
            return (1.0, 1.0)
        a, b = self.alpha, self.beta
        return (min(1.0 / (1.0 + a), max(1.0 - b, 0.0)),
                max(1.0 / (1.0 - a) if a < 1.0 else math.inf, 1.0 + b))


def singular_value_margins(P, K, *, at: str = "input") -> SingularValueMargins:
    """The singular-value margins of the loop u = −K y around y = P u.

    Parameters
    ----------
    P : StateSpace or anything :func:`~raclab.mimo.as_state_space` accepts
        The plant, p × m.
    K : StateSpace or anything :func:`~raclab.mimo.as_state_space` accepts
        The controller, m × p; negative feedback.
    at : {"input", "output"}, optional
        Where the loop is broken.

    Returns
    -------
    SingularValueMargins

    Raises
    ------
    InvalidValueError
        Sizes that do not close a loop, an ill-posed loop or an unknown ``at``.
    """
    return singular_value_margins_of([(P, K)], at=at)[0]


def singular_value_margins_of(loops, *, at: str = "input") -> list[SingularValueMargins]:
    """:func:`singular_value_margins` of every (P, K) pair, the peaks in one batch.

    Parameters
    ----------
    loops : iterable of pairs
        One (plant, controller) pair per loop.
    at : {"input", "output"}, optional
        Where the loops are broken.

    Returns
    -------
    list of SingularValueMargins
        One per pair, in order.
    """
    at = checked_side(at)
    pairs = [plant_and_controller(*checked_pair(pair, f"loops[{i}]")) for i, pair in enumerate(loops)]
    return [from_peaks(*peaks, closed_loop_stable(*pair).stable, at)
            for pair, peaks in zip(pairs, peaks_at(pairs, at))]


def from_peaks(s_peak, t_peak, stable: bool, at: str = "input") -> SingularValueMargins:
    """The margins of a loop whose peaks of S and T at ``at`` and stability are known (what
    a batch that already has them, e.g. a frozen trajectory, reads)."""
    if not stable:
        return SingularValueMargins(at, 0.0, 0.0, (1.0, 1.0), 0.0, 0.0, 0.0, False)
    # T ≡ 0 (no feedback, K = 0): every gain and phase is tolerated
    alpha, beta = (1.0 / peak.value if peak.value > 0 else math.inf for peak in (s_peak, t_peak))
    if alpha >= beta:  # the S interval (not the union with T's: module docstring)
        low, high = 1.0 / (1.0 + alpha), 1.0 / (1.0 - alpha) if alpha < 1.0 else math.inf
    else:
        low, high = max(1.0 - beta, 0.0), 1.0 + beta
    phase = 2.0 * math.degrees(math.asin(min(max(alpha, beta), 2.0) / 2.0))
    return SingularValueMargins(
        at, alpha, beta, (low, high), 20.0 * math.log10(low) if low > 0 else -math.inf,
        20.0 * math.log10(high) if math.isfinite(high) else math.inf, phase, True)
