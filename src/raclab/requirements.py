"""Requirements: one registry of what a figure is held to, used by every layer.

A requirement names the figure it bounds, whether that figure must stay above (``"min"``)
or below (``"max"``) the bound, its unit, the values it accepts and its default. Design
(projection bounds), the workflow (``raclab check``), sweeps (certificates, Pareto), plots
and reports all read them here.

The frequency-domain requirements bound **reserve** figures of
:class:`raclab.margins.LoopMargins`, never a figure with a sign convention:

* ``pm_min_deg`` — the phase reserve: the smallest phase change, lag or lead, that brings
  some gain crossover to −1 (min_i |PM_i|); 0 for a loop that is not stable;
* ``gm_min_db`` — the gain reserve: the smaller of the upper (the gain may grow by) and the
  lower (it may shrink by) reserve, in dB, both >= 0; 0 for a loop that is not stable;
* ``delay_margin_min_s`` — the delay margin (0 for a loop that is not stable);
* ``ms_max`` — the peak sensitivity of a stable loop (inf when it is not stable);
* ``rho_max`` — the small-gain index of a stable nominal loop (inf otherwise); ρ < 1 is
  the certificate (spec section 6), so a bound of 1 means strictly below 1.

The signed phase margin (python-control's and MATLAB's convention, in [−180°, 180°)) stays
in ``LoopMargins.phase_margin_deg`` for display and interop; a requirement never reads it.

:data:`FIGURE_SENSE` is the one table of which direction is worse for every frozen figure
raclab ranks (trajectories, families, sweeps and their summaries read it), with one
convention for a frozen loop that is not stable: it has no reserve, so a reserve is 0 there
and a peak (Ms, Mt, ρ) is inf (:func:`without_reserve`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ._validate import real_number
from ._values import ValueEquality
from .errors import InvalidValueError, invalid_type

__all__ = ["Requirement", "REGISTRY", "FROZEN", "DEFAULTS", "checked", "merged",
           "effective_bound", "FIGURE_SENSE", "larger_is_worse", "without_reserve", "worst_first",
           "worst_index"]

# relative: a worst value that sits on its bound (rounding) still meets it
RTOL = 1e-9

#: Every frozen-loop figure and its sense: ``"min"`` for a reserve (how far from instability,
#: >= 0: the worst is the smallest), ``"max"`` for a peak (the worst is the largest).
FIGURE_SENSE = {
    "phase_reserve_deg": "min", "gain_reserve_db": "min", "delay_margin_s": "min",
    "disk_margin": "min", "singular_value_phase_margin_deg": "min",
    "singular_value_gain_reserve_db": "min",
    "peak_sensitivity": "max", "peak_complementary_sensitivity": "max",
    "small_gain_index": "max", "sensor_small_gain_index": "max",
    "actuator_small_gain_index": "max",
}


def larger_is_worse(figure: str) -> bool:
    """Whether the worst of frozen ``figure`` is its largest value (a peak)."""
    return FIGURE_SENSE[figure] == "max"


def without_reserve(figure: str) -> float:
    """``figure`` where the frozen loop is not stable: 0 for a reserve, inf for a peak."""
    return math.inf if larger_is_worse(figure) else 0.0


def worst_index(values, figure: str) -> int:
    """Where ``values`` of frozen ``figure`` are worst; NaN never is.

    Parameters
    ----------
    values : array_like
        The figure's values (any shape: the index is into the flattened array).
    figure : str
        A key of :data:`FIGURE_SENSE`.

    Returns
    -------
    int
        The flat index of the worst value (the first of equal ones; 0 when all are NaN).
    """
    return int(np.argmin(worst_first(np.ravel(values), figure)))


def worst_first(values, figure: str) -> np.ndarray:
    """``values`` of frozen ``figure`` keyed so that the worst is the least.

    Parameters
    ----------
    values : array_like
        The figure's values.
    figure : str
        A key of :data:`FIGURE_SENSE`.

    Returns
    -------
    numpy.ndarray
        The values negated for a peak, with NaN as +inf (never the worst).
    """
    values = np.asarray(values, dtype=float)
    keyed = -values if larger_is_worse(figure) else values
    return np.where(np.isnan(keyed), np.inf, keyed)


@dataclass(frozen=True, eq=False)
class Requirement(ValueEquality):
    """One requirement: ``figure`` >= bound (``sense == "min"``) or <= bound (``"max"``).

    Attributes
    ----------
    key : str
        Its name in TOML tables and keyword arguments (``pm_min_deg``).
    name : str
        Its short name in verdicts and designs (``phase_margin``: what binds).
    figure : str
        The reserve figure it bounds (``phase_reserve_deg``).
    sense : str
        ``"min"`` or ``"max"``.
    unit : str
        The figure's unit (``deg``, ``dB``, ``s``; empty for a ratio).
    label : str
        The figure in words.
    expected : str
        What values it accepts, for error messages.
    default : float or None
        The value applied when none is given (None: optional).
    frozen : bool
        A frozen-loop figure (True) or a figure of the simulated run.
    low, high : float
        The range a bound must lie in.
    low_open, high_open : bool
        Whether ``low`` and ``high`` themselves are excluded.
    """

    key: str
    name: str
    figure: str
    sense: str
    unit: str
    label: str
    expected: str
    default: float | None
    frozen: bool
    low: float
    high: float
    low_open: bool = True
    high_open: bool = True

    def accepts(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return math.isfinite(value) and above and below

    def checked(self, value, where: str = "requirements") -> float:
        """``value`` as a float, or an error naming ``where.key``.

        Parameters
        ----------
        value : float
            The bound given.
        where : str, optional
            The table it came from, prefixed to the key in messages ("" for none).

        Returns
        -------
        float

        Raises
        ------
        InvalidTypeError
            Not a real number.
        InvalidValueError
            Outside the requirement's range.
        """
        name = f"{where}.{self.key}" if where else self.key
        return real_number(name, value, self.accepts, self.expected, finite=False)

    def met(self, value: float, bound: float) -> bool:
        """Whether ``value`` meets ``bound`` (rounding on the bound tolerated; ρ < 1 strict).

        Parameters
        ----------
        value : float
            The worst figure.
        bound : float
            The requirement's bound.

        Returns
        -------
        bool
        """
        if self.key == "rho_max" and bound >= 1.0:
            return bool(value < 1.0)
        tol = RTOL * max(1.0, abs(bound))
        return bool(value >= bound - tol if self.sense == "min" else value <= bound + tol)

    def slack(self, value, bound):
        """value − bound ("min") or bound − value ("max"): >= 0 when met (arrays work).

        Parameters
        ----------
        value : float or numpy.ndarray
            The figure.
        bound : float
            The requirement's bound (:func:`effective_bound` of it).

        Returns
        -------
        float or numpy.ndarray
        """
        bound = effective_bound(self.key, bound)
        return value - bound if self.sense == "min" else bound - value

    def text(self, bound: float) -> str:
        """The requirement in words: ``>= 45 deg``, ``< 1 (small-gain certificate)``."""
        if self.key == "rho_max" and bound >= 1.0:
            return "< 1 (small-gain certificate)"
        unit = f" {self.unit}" if self.unit else ""
        return f"{'>=' if self.sense == 'min' else '<='} {bound:g}{unit}"


def _frozen(key, name, figure, unit, label, expected, default, low, high, **bounds):
    """A frozen-loop requirement: it bounds ``figure`` on the side :data:`FIGURE_SENSE`
    says is worse."""
    return Requirement(key, name, figure, FIGURE_SENSE[figure], unit, label, expected, default,
                       True, low, high, **bounds)


_ENTRIES = (
    _frozen("pm_min_deg", "phase_margin", "phase_reserve_deg", "deg", "phase reserve",
            "a phase margin in (0, 180) degrees", 45.0, 0.0, 180.0),
    _frozen("gm_min_db", "gain_margin", "gain_reserve_db", "dB", "gain reserve (two-sided)",
            "a gain margin > 0 dB", 6.0, 0.0, math.inf),
    _frozen("rho_max", "small_gain_index", "small_gain_index", "",
            "small-gain index rho = sup|T0 Dm|",
            "a small-gain bound in (0, 1] (rho < 1 is the certificate)", 1.0, 0.0, 1.0,
            high_open=False),
    _frozen("ms_max", "peak_sensitivity", "peak_sensitivity", "", "peak sensitivity Ms",
            "a peak sensitivity > 1 (Ms >= 1 for strictly proper loops)", None, 1.0, math.inf),
    _frozen("delay_margin_min_s", "delay_margin", "delay_margin_s", "s", "delay margin",
            "a delay margin > 0 s", None, 0.0, math.inf),
    _frozen("disk_margin_min", "disk_margin", "disk_margin", "",
            "disk margin alpha (skew 0; all input channels at once for a multi-input loop)",
            "a disk margin > 0", None, 0.0, math.inf),
    Requirement("saturation_max", "saturation", "saturated_fraction", "max", "",
                "fraction of the run saturated", "a fraction of time in [0, 1]", 0.05, False,
                0.0, 1.0, low_open=False, high_open=False),
    Requirement("rms_error_max", "rms_error", "rms_error", "max", "", "RMS tracking error",
                "an RMS tracking error > 0", None, False, 0.0, math.inf),
    Requirement("parameter_rate_max", "parameter_rate", "parameter_rate_max", "max", "",
                "max parameter rate", "a parameter rate > 0", None, False, 0.0, math.inf),
)

#: Every requirement by its key.
REGISTRY = {r.key: r for r in _ENTRIES}
#: The frozen-loop requirements, by key (design's and the sweeps' certificates).
FROZEN = {k: r for k, r in REGISTRY.items() if r.frozen}
#: The requirements that apply when none is given, with their defaults.
DEFAULTS = {k: r.default for k, r in REGISTRY.items() if r.default is not None}


def effective_bound(key: str, bound: float) -> float:
    """The bound a slack is taken against: ρ < 1 (the certificate) is strict.

    Parameters
    ----------
    key : str
        The requirement's key.
    bound : float
        Its bound.

    Returns
    -------
    float
        ``bound``, or the double just below 1 for ``rho_max`` >= 1.
    """
    return math.nextafter(1.0, 0.0) if key == "rho_max" and bound >= 1.0 else float(bound)


def _known(keys) -> dict:
    """The registry's entries of ``keys`` (all of them when None)."""
    return REGISTRY if keys is None else {k: REGISTRY[k] for k in keys}


def checked(table: Mapping | None, where: str = "requirements", keys=None) -> dict:
    """A ``[requirements]`` table with every key known and every bound in its range.

    Every reader of a requirements table (a scenario, a sweep spec, a caller's
    ``requirements=``) checks it here, so a typo or a bound out of range is one error that
    names the field, whatever the command.

    Parameters
    ----------
    table : Mapping or None
        Requirement keys to bounds (None: empty).
    where : str, optional
        The table's name in messages (the field is ``where.key``).
    keys : iterable of str, optional
        The accepted keys (default: all of :data:`REGISTRY`).

    Returns
    -------
    dict
        Key to bound as a float, the table's keys only (no default added).

    Raises
    ------
    InvalidTypeError
        A table that is not a mapping, or a bound that is not a number.
    InvalidValueError
        An unknown key or a bound out of its range.
    """
    known = _known(keys)
    if table is None:
        return {}
    if not isinstance(table, Mapping):
        raise invalid_type(where, "a mapping of requirement names to numbers", table)
    out = {}
    for key, value in table.items():
        key = str(key)
        if key not in known:
            raise InvalidValueError(f"{where}.{key}: unknown requirement: expected one of "
                                    f"{', '.join(known)}, received {key!r}")
        out[key] = known[key].checked(value, where)
    return out


def merged(*tables: Mapping | None, where: str = "requirements", keys=None) -> dict:
    """The defaults overridden by each table in turn, every value checked (:func:`checked`).

    Parameters
    ----------
    *tables : Mapping or None
        Requirement keys to bounds, later tables overriding earlier ones (None: skipped).
    where : str, optional
        The tables' name in messages.
    keys : iterable of str, optional
        The accepted keys (default: all of :data:`REGISTRY`); an unknown one is an error
        that lists the known ones.

    Returns
    -------
    dict
        Key to bound: the defaults among ``keys``, then every table's values.

    Raises
    ------
    InvalidTypeError
        A table that is not a mapping, or a bound that is not a number.
    InvalidValueError
        An unknown key or a bound out of its range.
    """
    known = _known(keys)
    out = {k: v for k, v in DEFAULTS.items() if k in known}
    for table in tables:
        out.update(checked(table, where, keys))
    return out
