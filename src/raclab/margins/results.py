"""The results of the frozen-loop analysis: LoopMargins (one loop), LoopMarginsBatch (a
batch, as arrays), DiskMargin, and the disk formulas of Seiler, Packard & Gahinet (2020)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from .._format import plain_fields
from .._plottable import Plottable
from .._values import ValueEquality

# the attribute (not a field) holding the loop a result is of
_ANALYSED = "_analysed_loop"


def analysed(loop, result):
    """``result`` remembering the loop it is of, for its figures (``analysed_loop``).

    Parameters
    ----------
    loop : TransferFunction or None
        The loop (a batch for a LoopMarginsBatch); None leaves ``result`` as it is.
    result : LoopMargins or LoopMarginsBatch

    Returns
    -------
    LoopMargins or LoopMarginsBatch
        ``result`` itself.
    """
    if loop is not None:
        object.__setattr__(result, _ANALYSED, loop)
    return result


# ---------------------------------------------------------------------------------------
# result types
# ---------------------------------------------------------------------------------------
def _finite_alpha(alpha) -> np.ndarray:
    """α with inf (S + c ≡ 0, as for L ≡ 1) as the largest double, where the formulas below
    take their limits."""
    return np.minimum(np.asarray(alpha, dtype=float), np.finfo(float).max)


def _disk_intercepts(alpha, skew: float):
    """Real-axis intercepts of the disk D(α, σ): γ_min and γ_max (negative past α(1+σ) = 2)."""
    alpha = _finite_alpha(alpha)
    with np.errstate(all="ignore"):
        low = (2.0 - alpha * (1.0 - skew)) / (2.0 + alpha * (1.0 + skew))
        high = (2.0 + alpha * (1.0 - skew)) / (2.0 - alpha * (1.0 + skew))
    return low, high


def disk_gain_interval(alpha, skew: float = 0.0):
    """Gain factors [γ_min, γ_max] the disk D(α, σ) allows (Seiler, Packard & Gahinet 2020).

    γ_min = (2 − α(1−σ))/(2 + α(1+σ)), γ_max = (2 + α(1−σ))/(2 − α(1+σ)), inf once
    α(1+σ) >= 2. Works elementwise on arrays of α.

    Parameters
    ----------
    alpha : float or numpy.ndarray
        Disk margin α >= 0 (inf allowed).
    skew : float, optional
        Skew σ in [−1, 1] of the disk (0: balanced).

    Returns
    -------
    (low, high) : pair of float or of numpy.ndarray
        γ_min (clipped at 0) and γ_max, as scalars for a scalar α.
    """
    low, high = _disk_intercepts(alpha, skew)
    high = np.where(2.0 - np.asarray(alpha) * (1.0 + skew) > 0.0, high, np.inf)
    return _maybe_scalar(np.maximum(low, 0.0)), _maybe_scalar(high)


def disk_gain_margin_db(alpha, skew: float = 0.0):
    """The gain variation guaranteed both ways: min(1/γ_min, γ_max) in dB.

    The convention of python-control's ``disk_margins``; equal to 20·log10 γ_max when
    balanced.

    Parameters
    ----------
    alpha : float or numpy.ndarray
        Disk margin α >= 0.
    skew : float, optional
        Skew σ in [−1, 1] of the disk.

    Returns
    -------
    float or numpy.ndarray
        The gain margin in dB (inf once α(1+σ) >= 2), elementwise.
    """
    low, high = (np.asarray(v) for v in disk_gain_interval(alpha, skew))
    with np.errstate(divide="ignore"):
        return _maybe_scalar(20.0 * np.log10(np.minimum(1.0 / low, high)))


def disk_phase_margin_deg(alpha, skew: float = 0.0):
    """Phase variation the disk allows: where its boundary meets the unit circle.

    With the intercepts γ_min, γ_max of the boundary circle, cos φ = (1 + γ_min·γ_max)/
    (γ_min + γ_max) (γ_min for the half-plane α(1+σ) = 2; past it the disk is the outside
    of a circle and the same formula holds with γ_max < 0); 2·atan(α/2) when balanced.
    Written as 1 − cos φ = (1 − γ_min)(γ_max − 1)/(γ_min + γ_max), whose factors are
    2α/(2 + α(1+σ)) and 2α/(2 − α(1+σ)), and φ = 2·asin(√((1 − cos φ)/2)): no digits are
    lost for small α (arccos of a cosine near 1 keeps only half of them).
    Clipped to [0°, 180°]. Works elementwise on arrays of α.

    Parameters
    ----------
    alpha : float or numpy.ndarray
        Disk margin α >= 0 (inf allowed).
    skew : float, optional
        Skew σ in [−1, 1] of the disk.

    Returns
    -------
    float or numpy.ndarray
        The phase margin φ in degrees, 0 where α = 0.
    """
    alpha = _finite_alpha(alpha)
    low, high = _disk_intercepts(alpha, skew)
    with np.errstate(all="ignore"):
        below = 2.0 * alpha / (2.0 + alpha * (1.0 + skew))      # 1 − γ_min
        above = 2.0 * alpha / (2.0 - alpha * (1.0 + skew))      # γ_max − 1
        versine = np.where(np.isinf(high), below, below * above / (low + high))
    phase = np.degrees(2.0 * np.arcsin(np.sqrt(np.clip(0.5 * versine, 0.0, 1.0))))
    return _maybe_scalar(np.where(alpha > 0.0, phase, 0.0))


def describe_closed_loop(stable: bool, unstable_poles: int, axis_poles: int, well_posed: bool,
                         high_frequency_gain: float = 0.0) -> str:
    """The closed-loop state in words, with the pole counts that make it so.

    Parameters
    ----------
    stable : bool
        ``LoopMargins.closed_loop_stable``.
    unstable_poles : int
        Closed-loop poles in the open right half-plane.
    axis_poles : int
        Closed-loop poles on the imaginary axis.
    well_posed : bool
        1 + L(∞) != 0.
    high_frequency_gain : float, optional
        |L(∞)|; at 1 or above the text adds that any delay leaves no delay margin.

    Returns
    -------
    str
        E.g. ``"unstable: 2 poles in the right half-plane"``.
    """
    if not well_posed:
        return "ill-posed: 1 + L(∞) = 0, the closed loop is not proper"
    parts = []
    for count, where in ((unstable_poles, "in the right half-plane"),
                         (axis_poles, "on the imaginary axis")):
        if count:
            noun = "" if parts else (" poles" if count != 1 else " pole")
            parts.append(f"{count}{noun} {where}")
    if stable:
        text = "stable"
    else:
        text = ("unstable: " if unstable_poles else "marginally stable: ") + " and ".join(parts)
    if high_frequency_gain == 1.0:
        text += "; |L(∞)| = 1: any delay leaves it at best marginally stable (delay margin 0)"
    elif high_frequency_gain > 1.0:
        text += "; |L(∞)| > 1: any delay destabilizes it (delay margin 0)"
    return text


def _maybe_scalar(array: np.ndarray):
    return float(array) if array.ndim == 0 else array


@dataclass(frozen=True, eq=False)
class DiskMargin(ValueEquality):
    """Disk margin α of a loop for one skew σ, with the gain and phase variation it allows.

    Attributes
    ----------
    alpha : float
        α_max = 1/sup_ω |S(jω) + (σ−1)/2| (0 when the closed loop is unstable).
    skew : float
        σ in [−1, 1]: −1 tests gain decrease (T-based), 0 is balanced, 1 gain increase.
    frequency_rad_s : float
        Where the peak occurs (inf when it is approached as ω → ∞).
    gain_interval : (float, float)
        Simultaneous-free gain factors [γ_min, γ_max] covered by the disk.
    phase_margin_deg : float
        Phase variation covered by the disk.
    """

    alpha: float
    skew: float
    frequency_rad_s: float
    gain_interval: tuple[float, float]
    phase_margin_deg: float

    @property
    def gain_margin_db(self) -> float:
        """min(1/γ_min, γ_max) in dB: the gain variation guaranteed in both directions."""
        return disk_gain_margin_db(self.alpha, self.skew)

    def to_dict(self) -> dict:
        return {"alpha": self.alpha, "skew": self.skew, "frequency_rad_s": self.frequency_rad_s,
                "gain_interval": list(self.gain_interval), "gain_margin_db": self.gain_margin_db,
                "phase_margin_deg": self.phase_margin_deg}


@dataclass(frozen=True, eq=False)
class LoopMargins(Plottable, ValueEquality):
    """Exact frozen-loop analysis of one loop L(s) (see the module docstring).

    A closed loop that is not stable has no reserve (:mod:`raclab.requirements`):
    ``closed_loop_stable`` is then False, the reserves, ``delay_margin_s`` and
    ``disk_margin`` are 0, Ms and Mt are inf (at no frequency: NaN), and the conventional
    gain and phase figures only describe where the Nyquist curve crosses the unit circle
    and the real axis.

    Attributes
    ----------
    gain_crossovers_rad_s : ndarray
        Every ω > 0 with |L(jω)| = 1, sorted.
    phase_margins_deg : ndarray
        180° + ∠L at each gain crossover, wrapped to [−180°, 180°).
    phase_crossovers_rad_s : ndarray
        Every ω >= 0 where L(jω) lies on the negative real axis, sorted. With a delay they
        are endless: those where |L| >= ``crossover_floor``, and of those the lowest 10,000
        when there are more and the rest provably cannot change the gain margins (their
        |L| is bounded by its exact supremum beyond the last one listed).
    gain_margins : ndarray
        1/|L| at each phase crossover.
    phase_crossover_count : int
        How many phase crossovers there are (above the floor with a delay); more than
        listed when the list was cut.
    phase_reserve_deg : float
        The phase reserve: the smallest phase change, lag or lead, that brings some gain
        crossover to −1, i.e. min_i |PM_i| in [0°, 180°] (inf without a crossover, 0 when
        the closed loop is not stable). Requirements on the phase margin are held to this.
    gain_reserve_up_db, gain_reserve_down_db, gain_reserve_db : float
        The gain reserves in dB, each >= 0: how much the loop gain may grow
        (20·log10 ``gain_margin``) and shrink (−20·log10 ``gain_margin_lower``) before the
        closed loop loses stability, and the smaller of the two; inf where no crossing
        limits it, 0 when the closed loop is not stable. Requirements on the gain margin
        are held to ``gain_reserve_db``.
    gain_margin, gain_margin_db, gain_margin_frequency_rad_s
        Smallest factor > 1 by which the gain may grow (inf if none), in dB, and where.
    gain_margin_lower, gain_margin_lower_frequency_rad_s
        Largest factor < 1 to which the gain may shrink (0 if none), and where.
    phase_margin_deg, phase_margin_frequency_rad_s
        The phase margin of smallest magnitude, signed and wrapped to [−180°, 180°), as
        python-control and MATLAB report it: a convention, not a reserve (a stable loop can
        have −163°; see ``phase_reserve_deg``).
    delay_margin_s, delay_margin_frequency_rad_s
        Smallest extra delay that destabilizes: min_i (PM_i mod 360°)/ω_i over all gain
        crossovers (inf without one); 0 when the closed loop is not stable or
        |L(∞)| >= 1 (see ``high_frequency_gain``).
    peak_sensitivity, peak_sensitivity_frequency_rad_s
        Ms = sup|S(jω)|, S = 1/(1+L) (inf when the closed loop is not stable).
    peak_complementary_sensitivity, peak_complementary_sensitivity_frequency_rad_s
        Mt = sup|T(jω)|, T = L/(1+L) (inf when the closed loop is not stable).
    disk_margin, disk_margin_skew, disk_margin_frequency_rad_s, disk_gain_margin_db,
    disk_gain_interval, disk_phase_margin_deg
        The disk margin α for skew σ and the gain and phase variations it guarantees:
        the interval [γ_min, γ_max], min(1/γ_min, γ_max) in dB, and the phase.
    closed_loop_stable : bool
        The loop is well posed and all closed-loop poles lie in the open left half-plane.
    closed_loop_unstable_poles : int
        How many closed-loop poles lie in the open right half-plane.
    closed_loop_axis_poles : int
        How many lie on the imaginary axis (a marginal loop; for a rational loop they are
        the roots of 1 + L whose real part vanishes within rounding).
    well_posed : bool
        1 + L(∞) != 0. An ill-posed loop (a biproper L with L(∞) = −1) has no proper
        closed loop: it is never stable, its peaks are infinite and its margins 0.
    high_frequency_gain : float
        |L(∞)|: 0 for a strictly proper loop. At 1 or above any added delay makes the loop
        of neutral type with roots on or across the axis, so ``delay_margin_s`` is 0.
    delay_s : float
        The loop's own delay.
    """

    gain_crossovers_rad_s: np.ndarray
    phase_margins_deg: np.ndarray
    phase_crossovers_rad_s: np.ndarray
    gain_margins: np.ndarray
    phase_reserve_deg: float
    gain_reserve_db: float
    gain_reserve_up_db: float
    gain_reserve_down_db: float
    gain_margin: float
    gain_margin_db: float
    gain_margin_frequency_rad_s: float
    gain_margin_lower: float
    gain_margin_lower_frequency_rad_s: float
    phase_margin_deg: float
    phase_margin_frequency_rad_s: float
    delay_margin_s: float
    delay_margin_frequency_rad_s: float
    peak_sensitivity: float
    peak_sensitivity_frequency_rad_s: float
    peak_complementary_sensitivity: float
    peak_complementary_sensitivity_frequency_rad_s: float
    disk_margin: float
    disk_margin_skew: float
    disk_margin_frequency_rad_s: float
    disk_gain_margin_db: float
    disk_gain_interval: tuple[float, float]
    disk_phase_margin_deg: float
    closed_loop_stable: bool
    closed_loop_unstable_poles: int
    closed_loop_axis_poles: int
    well_posed: bool
    high_frequency_gain: float
    phase_crossover_count: int
    delay_s: float = 0.0

    @property
    def gain_margin_lower_db(self) -> float:
        return -math.inf if self.gain_margin_lower == 0.0 else 20.0 * math.log10(self.gain_margin_lower)

    @property
    def analysed_loop(self):
        """The loop L these margins are of (what ``plot()`` draws), None when not known (a
        LoopMargins built by hand). Not a field: it takes no part in ``==`` or ``to_dict``."""
        return self.__dict__.get(_ANALYSED)

    @property
    def closed_loop_description(self) -> str:
        """One line on the closed loop: stable, unstable, marginal or ill-posed."""
        return describe_closed_loop(self.closed_loop_stable, self.closed_loop_unstable_poles,
                                    self.closed_loop_axis_poles, self.well_posed,
                                    self.high_frequency_gain)

    @property
    def disk(self) -> DiskMargin:
        return DiskMargin(self.disk_margin, self.disk_margin_skew, self.disk_margin_frequency_rad_s,
                          self.disk_gain_interval, self.disk_phase_margin_deg)

    def to_dict(self) -> dict:
        """Plain Python values (lists for arrays) for JSON and tables."""
        out = plain_fields(self)
        out["gain_margin_lower_db"] = self.gain_margin_lower_db
        return out

    def _repr_html_(self) -> str:
        """Notebook display: every field (``to_dict``) as an HTML table."""
        from .._html import table

        state = self.closed_loop_description
        if not self.closed_loop_stable:
            state += " (figures are crossings, not a reserve)"
        return table(self.to_dict(), caption=f"LoopMargins: closed loop {state}")


_SCALARS = [f.name for f in fields(LoopMargins)
            if f.name not in ("gain_crossovers_rad_s", "phase_margins_deg",
                              "phase_crossovers_rad_s", "gain_margins", "disk_gain_interval")]


@dataclass(frozen=True, eq=False)
class LoopMarginsBatch(Plottable, ValueEquality):
    """``loop_margins`` of a batch: every scalar field of LoopMargins as an array.

    The per-crossover fields are ragged; they are held padded (with a count per loop)
    and handed out per loop by ``batch[i]`` or as lists by the properties below.

    Attributes
    ----------
    phase_reserve_deg, gain_reserve_db, gain_reserve_up_db, gain_reserve_down_db : numpy.ndarray
        Shape (batch,), as in :class:`LoopMargins`; so are all the scalar fields below.
    gain_margin, gain_margin_db, gain_margin_frequency_rad_s : numpy.ndarray
        Upper gain margin (factor, dB) and its frequency in rad/s.
    gain_margin_lower, gain_margin_lower_frequency_rad_s : numpy.ndarray
        Lower gain margin (factor) and its frequency in rad/s.
    phase_margin_deg, phase_margin_frequency_rad_s : numpy.ndarray
        Signed phase margin in degrees and its frequency in rad/s.
    delay_margin_s, delay_margin_frequency_rad_s : numpy.ndarray
        Delay margin in seconds and its frequency in rad/s.
    peak_sensitivity, peak_sensitivity_frequency_rad_s : numpy.ndarray
        Ms and its frequency in rad/s.
    peak_complementary_sensitivity, peak_complementary_sensitivity_frequency_rad_s : numpy.ndarray
        Mt and where (NaN from :func:`sensitivity_margins`).
    disk_margin, disk_margin_skew, disk_margin_frequency_rad_s, disk_gain_margin_db : numpy.ndarray
        Disk margin α, its skew σ, its frequency and its gain margin in dB.
    disk_gain_interval_low, disk_gain_interval_high, disk_phase_margin_deg : numpy.ndarray
        The gain interval [γ_min, γ_max] and the phase margin the disk allows.
    closed_loop_stable, well_posed : numpy.ndarray of bool
        As in :class:`LoopMargins`.
    closed_loop_unstable_poles, closed_loop_axis_poles, phase_crossover_count : numpy.ndarray of int
        Pole counts and phase-crossover counts per loop.
    high_frequency_gain, delay_s : numpy.ndarray
        |L(∞)| and each loop's own delay in seconds.
    gain_crossovers_padded, phase_margins_padded : numpy.ndarray
        Shape (batch, width): gain crossovers in rad/s and the phase margin at each,
        NaN-padded; ``gain_crossovers_stored`` counts the valid entries per row.
    phase_crossovers_padded, gain_margins_padded : numpy.ndarray
        Phase crossovers in rad/s and 1/|L| at each, NaN-padded; counted by
        ``phase_crossovers_stored``.
    gain_crossovers_stored, phase_crossovers_stored : numpy.ndarray of int
        Valid entries per row of the padded arrays.
    """

    phase_reserve_deg: np.ndarray
    gain_reserve_db: np.ndarray
    gain_reserve_up_db: np.ndarray
    gain_reserve_down_db: np.ndarray
    gain_margin: np.ndarray
    gain_margin_db: np.ndarray
    gain_margin_frequency_rad_s: np.ndarray
    gain_margin_lower: np.ndarray
    gain_margin_lower_frequency_rad_s: np.ndarray
    phase_margin_deg: np.ndarray
    phase_margin_frequency_rad_s: np.ndarray
    delay_margin_s: np.ndarray
    delay_margin_frequency_rad_s: np.ndarray
    peak_sensitivity: np.ndarray
    peak_sensitivity_frequency_rad_s: np.ndarray
    peak_complementary_sensitivity: np.ndarray
    peak_complementary_sensitivity_frequency_rad_s: np.ndarray
    disk_margin: np.ndarray
    disk_margin_skew: np.ndarray
    disk_margin_frequency_rad_s: np.ndarray
    disk_gain_margin_db: np.ndarray
    disk_gain_interval_low: np.ndarray
    disk_gain_interval_high: np.ndarray
    disk_phase_margin_deg: np.ndarray
    closed_loop_stable: np.ndarray
    closed_loop_unstable_poles: np.ndarray
    closed_loop_axis_poles: np.ndarray
    well_posed: np.ndarray
    high_frequency_gain: np.ndarray
    phase_crossover_count: np.ndarray
    delay_s: np.ndarray
    gain_crossovers_padded: np.ndarray = field(repr=False)
    phase_margins_padded: np.ndarray = field(repr=False)
    gain_crossovers_stored: np.ndarray = field(repr=False)
    phase_crossovers_padded: np.ndarray = field(repr=False)
    gain_margins_padded: np.ndarray = field(repr=False)
    phase_crossovers_stored: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return self.gain_margin.shape[0]

    @property
    def analysed_loop(self):
        """The batch of loops these margins are of, None when not known (as
        :attr:`LoopMargins.analysed_loop`)."""
        return self.__dict__.get(_ANALYSED)

    def __getitem__(self, index: int) -> LoopMargins:
        n_gc = int(self.gain_crossovers_stored[index])
        n_pc = int(self.phase_crossovers_stored[index])
        values = {name: _python_scalar(getattr(self, name)[index]) for name in _SCALARS}
        margins = LoopMargins(
            gain_crossovers_rad_s=self.gain_crossovers_padded[index, :n_gc].copy(),
            phase_margins_deg=self.phase_margins_padded[index, :n_gc].copy(),
            phase_crossovers_rad_s=self.phase_crossovers_padded[index, :n_pc].copy(),
            gain_margins=self.gain_margins_padded[index, :n_pc].copy(),
            disk_gain_interval=(float(self.disk_gain_interval_low[index]),
                                float(self.disk_gain_interval_high[index])),
            **values)
        loops = self.analysed_loop
        return analysed(loops[index] if loops is not None and loops.is_batched else loops,
                        margins)

    @property
    def gain_crossovers_rad_s(self) -> list[np.ndarray]:
        return _ragged(self.gain_crossovers_padded, self.gain_crossovers_stored)

    @property
    def phase_margins_deg(self) -> list[np.ndarray]:
        return _ragged(self.phase_margins_padded, self.gain_crossovers_stored)

    @property
    def phase_crossovers_rad_s(self) -> list[np.ndarray]:
        return _ragged(self.phase_crossovers_padded, self.phase_crossovers_stored)

    @property
    def gain_margins(self) -> list[np.ndarray]:
        return _ragged(self.gain_margins_padded, self.phase_crossovers_stored)

    def to_dict(self) -> dict:
        """Lists per field, one entry per loop."""
        out = {name: getattr(self, name).tolist() for name in _SCALARS}
        for name in ("gain_crossovers_rad_s", "phase_margins_deg", "phase_crossovers_rad_s",
                     "gain_margins"):
            out[name] = [row.tolist() for row in getattr(self, name)]
        out["disk_gain_interval"] = [[lo, hi] for lo, hi in zip(
            self.disk_gain_interval_low.tolist(), self.disk_gain_interval_high.tolist())]
        return out

    def _repr_html_(self) -> str:
        """Notebook display: the scalar fields, one row per loop (the first rows of a large
        batch)."""
        from .._html import MAX_ROWS, table

        rows = [{"loop": i, **{name: getattr(self, name)[i] for name in _SCALARS}}
                for i in range(min(len(self), MAX_ROWS))]
        return table(rows, caption=f"LoopMarginsBatch: {len(self)} frozen loops, "
                     f"{int(np.sum(~self.closed_loop_stable))} unstable", max_rows=MAX_ROWS,
                     total_rows=len(self))


def _ragged(padded: np.ndarray, counts: np.ndarray) -> list[np.ndarray]:
    return [padded[i, :counts[i]].copy() for i in range(padded.shape[0])]


def _python_scalar(value):
    return value.item() if isinstance(value, np.generic) else value

