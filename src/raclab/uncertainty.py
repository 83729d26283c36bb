"""Unmodeled dynamics as uncertainty weights, and the small-gain index (spec 3.2, 3.3, 6).

* additive:        P = P0 + Wa·Δa,        ‖Δa‖∞ <= 1
* multiplicative:  P = P0·(1 + Wm·Δm),    ‖Δm‖∞ <= 1
* neglected poles: 1 + Δm = 1/∏(1 + τ_i s), so Δm ≈ −(Σ τ_i)·s at low frequency (Problem 4)
* neglected delay: 1 + Δm = e^{-sτ}, |Δm(jω)| = 2|sin(ωτ/2)|, covered by a rational weight
* small-gain index ρ = sup_ω |T0(jω)·W(jω)|; ρ < 1 with a stable nominal loop certifies
  robust stability for every ‖Δ‖∞ <= 1 (spec section 6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import real_number
from ._values import ValueEquality
from .errors import invalid_type, invalid_value
from .lti import TransferFunction, as_transfer_function
from .margins import is_hurwitz, peak_gain

# c in the delay cover c·τs/(τs + 1): the smallest c that covers e^{-sτ} − 1 is 2.1029
DELAY_COVER_GAIN = 2.11

__all__ = ["NeglectedDynamics", "SmallGainIndex", "neglected_poles", "neglected_delay",
           "multiplicative_error", "additive_error", "first_order_weight", "small_gain_index"]


@dataclass(frozen=True, eq=False)
class NeglectedDynamics(ValueEquality):
    """Unmodeled dynamics written as a relative (multiplicative) plant error.

    Attributes
    ----------
    weight : TransferFunction
        A rational W(s) with |Δm(jω)| <= |W(jω)| for all ω. For neglected poles it *is*
        the exact Δm; for a delay it is the cover c·τs/(τs + 1), c = DELAY_COVER_GAIN.
    exact_is_rational : bool
        Whether ``weight`` equals Δm exactly (poles) or only bounds it (delay).
    low_frequency_slope : float
        c in Δm(s) ≈ c·s for small |s|: −Σ τ_i for poles, −τ for a delay.
    description : str
    """

    weight: TransferFunction
    exact_is_rational: bool
    low_frequency_slope: float
    description: str
    delay_s: float = 0.0

    def delta_m(self, s) -> np.ndarray:
        """The exact Δm(s) (for a delay, e^{-sτ} − 1)."""
        if self.exact_is_rational:
            return self.weight(s)
        return np.exp(-np.asarray(s, dtype=complex) * self.delay_s) - 1.0

    def low_frequency(self, s) -> np.ndarray:
        """The first-order approximation c·s of Δm."""
        return self.low_frequency_slope * np.asarray(s, dtype=complex)

    def to_dict(self) -> dict:
        return {"description": self.description, "num": self.weight.num.tolist(),
                "den": self.weight.den.tolist(), "exact_is_rational": self.exact_is_rational,
                "low_frequency_slope": self.low_frequency_slope, "delay_s": self.delay_s}


def neglected_poles(taus) -> NeglectedDynamics:
    """Δm(s) = 1/∏(1 + τ_i s) − 1 for stable neglected poles with time constants τ_i > 0."""
    try:
        values = np.atleast_1d(np.asarray(taus, dtype=float))
    except (TypeError, ValueError):
        raise invalid_type("taus", "a sequence of time constants in seconds", taus) from None
    if values.ndim != 1 or values.size == 0 or not np.isfinite(values).all() or np.any(values <= 0):
        raise invalid_value("taus", "one or more finite time constants > 0 s", taus)
    den = np.array([1.0])
    for tau in values:
        den = np.polymul(den, [tau, 1.0])
    num = -den.copy()
    num[-1] += 1.0  # 1 − ∏(1 + τ_i s): its constant term cancels exactly
    weight = TransferFunction(num, den)
    text = ", ".join(f"{t:g}" for t in values)
    return NeglectedDynamics(weight, True, -float(values.sum()),
                             f"neglected poles with time constants {text} s")


def neglected_delay(tau: float) -> NeglectedDynamics:
    """Δm(s) = e^{-sτ} − 1 with the rational cover W(s) = c·τs/(τs + 1), c = 2.11.

    |e^{-jωτ} − 1| = 2|sin(ωτ/2)| grows like ωτ and saturates at 2; W grows like c·ωτ and
    tends to c. A cover of this form holds at every ω only for c >= 2.1029 (the binding
    frequency is ωτ ≈ 3.0, where the error is 1.9957 while 2.1τs/(τs + 1) gives 1.9929);
    c = 2.11 keeps a small reserve. Tests check the cover on a dense grid.
    """
    tau = real_number("tau", tau, lambda v: v > 0, "a finite delay > 0 s")
    weight = TransferFunction([DELAY_COVER_GAIN * tau, 0.0], [tau, 1.0])
    return NeglectedDynamics(weight, False, -float(tau), f"neglected delay of {tau:g} s",
                             delay_s=float(tau))


def multiplicative_error(plant: TransferFunction, nominal: TransferFunction) -> TransferFunction:
    """The exact relative error Δm = P/P0 − 1 of two rational plants.

    Parameters
    ----------
    plant : TransferFunction
        The true plant P (single, without delay).
    nominal : TransferFunction
        The nominal plant P0 the adaptive law models (single, without delay, not ≡ 0).

    Returns
    -------
    TransferFunction
        Δm = (N·D0 − N0·D)/(D·N0), not reduced.

    Raises
    ------
    InvalidValueError
        A batch, a delay, or a nominal plant that is identically zero.
    """
    plant = _check_rational(plant, "plant")
    nominal = _check_rational(nominal, "nominal")
    if np.all(nominal.num == 0):
        raise invalid_value("nominal", "a nominal plant that is not identically zero", nominal)
    num = np.polysub(np.polymul(plant.num, nominal.den), np.polymul(nominal.num, plant.den))
    return TransferFunction(num, np.polymul(plant.den, nominal.num))


def additive_error(plant: TransferFunction, nominal: TransferFunction) -> TransferFunction:
    """The exact absolute error Δa = P − P0 of two rational plants.

    Parameters
    ----------
    plant : TransferFunction
        The true plant P (single, without delay).
    nominal : TransferFunction
        The nominal plant P0 (single, without delay).

    Returns
    -------
    TransferFunction
        Δa = (N·D0 − N0·D)/(D·D0), not reduced.

    Raises
    ------
    InvalidValueError
        A batch or a delay.
    """
    plant = _check_rational(plant, "plant")
    nominal = _check_rational(nominal, "nominal")
    num = np.polysub(np.polymul(plant.num, nominal.den), np.polymul(nominal.num, plant.den))
    return TransferFunction(num, np.polymul(plant.den, nominal.den))


def first_order_weight(low_frequency_error: float, high_frequency_error: float,
                       crossover_rad_s: float) -> TransferFunction:
    """W(s) = (s/ω_c + r0)/(s/(r∞·ω_c) + 1): |W| rises from r0 to r∞ and crosses 1 near ω_c.

    The usual first-order uncertainty weight (Skogestad & Postlethwaite, section 7.4):
    r0 is the relative error at steady state, r∞ at high frequency.

    Parameters
    ----------
    low_frequency_error : float
        r0 in (0, 1).
    high_frequency_error : float
        r∞ > 1.
    crossover_rad_s : float
        ω_c > 0 in rad/s.

    Returns
    -------
    TransferFunction

    Raises
    ------
    InvalidTypeError
        A value that is not a real number.
    InvalidValueError
        A value that is not a finite number > 0, or not r0 < 1 < r∞.
    """
    for name, value in (("low_frequency_error", low_frequency_error),
                        ("high_frequency_error", high_frequency_error),
                        ("crossover_rad_s", crossover_rad_s)):
        real_number(name, value, lambda v: v > 0, "a finite number > 0")
    if not low_frequency_error < 1.0 < high_frequency_error:
        raise invalid_value("low_frequency_error/high_frequency_error",
                            "r0 < 1 < r∞ so that |W| crosses 1",
                            (low_frequency_error, high_frequency_error))
    tau = 1.0 / crossover_rad_s
    return TransferFunction([tau, low_frequency_error], [tau / high_frequency_error, 1.0])


@dataclass(frozen=True, eq=False)
class SmallGainIndex(ValueEquality):
    """ρ = sup_ω |T0(jω)·W(jω)| with its frequency, and the certificate it gives.

    ``certified`` is ρ < 1 with T0 stable: robust stability for every admissible Δ
    (a sufficient condition, spec section 6). Arrays for a batch.

    Attributes
    ----------
    value : float or numpy.ndarray
        ρ, the peak of |T0·W| over ω >= 0.
    frequency_rad_s : float or numpy.ndarray
        The frequency of the peak in rad/s.
    nominal_stable : bool or numpy.ndarray
        T0 has all its poles in the open left half-plane.
    """

    value: np.ndarray | float
    frequency_rad_s: np.ndarray | float
    nominal_stable: np.ndarray | bool

    @property
    def certified(self):
        result = np.logical_and(np.asarray(self.value) < 1.0, self.nominal_stable)
        return bool(result) if np.ndim(result) == 0 else result

    def to_dict(self) -> dict:
        return {"value": np.asarray(self.value).tolist(),
                "frequency_rad_s": np.asarray(self.frequency_rad_s).tolist(),
                "nominal_stable": np.asarray(self.nominal_stable).tolist(),
                "certified": np.asarray(self.certified).tolist()}


def small_gain_index(T0: TransferFunction, weight) -> SmallGainIndex:
    """ρ = sup_ω |T0(jω)·W(jω)| as an exact peak (spec section 6).

    Parameters
    ----------
    T0 : TransferFunction
        Nominal complementary sensitivity (single or batch), e.g.
        ``complementary_sensitivity(L0)``.
    weight : TransferFunction or NeglectedDynamics
        The uncertainty weight W (a delay in it does not change |W(jω)|).

    Returns
    -------
    SmallGainIndex
        Arrays for a batch T0.

    Raises
    ------
    InvalidTypeError
        T0 or weight is not a transfer function (nor convertible to one).
    """
    T0 = as_transfer_function(T0, "T0")
    if isinstance(weight, NeglectedDynamics):
        weight = weight.weight
    weight = as_transfer_function(weight, "weight")
    rational_t0 = TransferFunction(T0.num, T0.den)
    value, frequency = peak_gain(rational_t0 * TransferFunction(weight.num, weight.den))
    return SmallGainIndex(value, frequency, is_hurwitz(rational_t0))


def _check_rational(system, name: str) -> TransferFunction:
    system = as_transfer_function(system, name)
    if system.is_batched:
        raise invalid_value(name, "a single transfer function", f"a batch of {system.batch_size}")
    if system.has_delay:
        raise invalid_value(name, "a rational plant without delay", system)
    return system
