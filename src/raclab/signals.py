"""Exogenous signals of a loop: reference, disturbances, measurement noise.

Each signal is a frozen, validated description with ``sample(t)``, which evaluates it on an
array of times. The simulator samples every signal once on the step grid of a run and
shares the arrays among the scenarios of a batch that use the same signal and grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ._validate import integer, real_number
from ._values import ValueEquality
from .errors import invalid_type, invalid_value

__all__ = ["Signal", "Constant", "Step", "Sinusoids", "SquareWave", "BandLimitedNoise",
           "Sampled", "Sum", "as_signal"]


def _number(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    if positive:
        return real_number(name, value, lambda v: v > 0, "a finite number > 0")
    if nonnegative:
        return real_number(name, value, lambda v: v >= 0, "a finite number >= 0")
    return real_number(name, value)


def _vector(name: str, value) -> tuple[float, ...]:
    try:
        values = None if isinstance(value, str) else np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        values = None
    if values is None or values.ndim != 1 or not np.isfinite(values).all():
        raise invalid_value(name, "a list of finite numbers", value)
    return tuple(values.tolist())


class Signal(ValueEquality):
    """Base of all signals: ``sample(t)`` returns the values at the times ``t``.

    ``stream()`` samples one increasing time grid block after block (how a long simulation
    keeps its memory bounded): each block starts at the previous block's last time, and
    the blocks together give exactly ``sample`` of the whole grid, bit for bit.
    """

    _constant_image = True  # numbers and tuples of them: compared by value, imaged once

    def sample(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def stream(self) -> "_Stream":
        return _Stream(self)

    def __add__(self, other: "Signal") -> "Sum":
        return Sum((self, as_signal(other, "other")))

    def __radd__(self, other) -> "Sum":  # number + signal, and sum() of signals
        return Sum((as_signal(other, "other"), self))


@dataclass(frozen=True, eq=False)
class Constant(Signal):
    """r(t) = value."""

    value: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "value", _number("value", self.value))

    def sample(self, t):
        return np.full(np.shape(t), self.value)


@dataclass(frozen=True, eq=False)
class Step(Signal):
    """``before`` until ``time``, ``after`` from then on.

    Parameters
    ----------
    time : float, optional
        The step time in seconds.
    after, before : float, optional
        The values from ``time`` on and before it.
    """

    time: float = 0.0
    after: float = 1.0
    before: float = 0.0

    def __post_init__(self):
        for name in ("time", "after", "before"):
            object.__setattr__(self, name, _number(name, getattr(self, name)))

    def sample(self, t):
        return np.where(np.asarray(t) >= self.time, self.after, self.before)


@njit(cache=True)
def _sines(t, offset, amplitudes, frequencies, phases):
    out = np.empty(t.shape[0])
    for i in range(t.shape[0]):
        value = offset
        for j in range(amplitudes.shape[0]):
            value = value + amplitudes[j] * math.sin(frequencies[j] * t[i] + phases[j])
        out[i] = value
    return out


@dataclass(frozen=True, eq=False)
class Sinusoids(Signal):
    """offset + Σ a_i·sin(ω_i t + φ_i), frequencies in rad/s.

    Evaluated term by term in the written order (compiled ``math.sin``), so that the
    spec's reference 1 + 0.30 sin 0.5t + 0.15 sin 1.7t has the listing's exact values.

    Parameters
    ----------
    amplitudes : sequence of float, optional
        a_i.
    frequencies_rad_s : sequence of float, optional
        ω_i in rad/s, one per amplitude.
    offset : float, optional
        The constant term.
    phases_rad : sequence of float, optional
        φ_i in rad, one per amplitude (default: all 0).

    Raises
    ------
    InvalidValueError
        Lists of different lengths or values that are not finite.
    """

    amplitudes: tuple[float, ...] = ()
    frequencies_rad_s: tuple[float, ...] = ()
    offset: float = 0.0
    phases_rad: tuple[float, ...] | None = None

    def __post_init__(self):
        amplitudes = _vector("amplitudes", self.amplitudes) if len(np.atleast_1d(self.amplitudes)) else ()
        frequencies = _vector("frequencies_rad_s", self.frequencies_rad_s) if len(
            np.atleast_1d(self.frequencies_rad_s)) else ()
        if len(amplitudes) != len(frequencies):
            raise invalid_value("frequencies_rad_s", f"one frequency per amplitude ({len(amplitudes)})",
                                self.frequencies_rad_s)
        phases = (0.0,) * len(amplitudes) if self.phases_rad is None else _vector("phases_rad", self.phases_rad)
        if len(phases) != len(amplitudes):
            raise invalid_value("phases_rad", f"one phase per amplitude ({len(amplitudes)})", self.phases_rad)
        object.__setattr__(self, "amplitudes", amplitudes)
        object.__setattr__(self, "frequencies_rad_s", frequencies)
        object.__setattr__(self, "phases_rad", phases)
        object.__setattr__(self, "offset", _number("offset", self.offset))

    def sample(self, t):
        t = np.ascontiguousarray(t, dtype=float)
        return _sines(t.ravel(), self.offset, np.array(self.amplitudes, dtype=float),
                      np.array(self.frequencies_rad_s, dtype=float),
                      np.array(self.phases_rad, dtype=float)).reshape(t.shape)


@dataclass(frozen=True, eq=False)
class SquareWave(Signal):
    """offset ± amplitude, switching every half period (+ first).

    Parameters
    ----------
    amplitude : float, optional
        The half swing.
    period_s : float, optional
        The period > 0 in seconds.
    offset : float, optional
        The mean value.
    """

    amplitude: float = 1.0
    period_s: float = 1.0
    offset: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _number("amplitude", self.amplitude))
        object.__setattr__(self, "period_s", _number("period_s", self.period_s, positive=True))
        object.__setattr__(self, "offset", _number("offset", self.offset))

    def sample(self, t):
        phase = np.mod(np.asarray(t, dtype=float), self.period_s)
        return self.offset + np.where(phase < 0.5 * self.period_s, self.amplitude, -self.amplitude)


@dataclass(frozen=True, eq=False)
class BandLimitedNoise(Signal):
    """Seeded Gaussian noise of standard deviation ``std`` passed through a first-order
    low-pass filter of bandwidth ``bandwidth_rad_s`` (the filter is stepped exactly, so the
    stationary standard deviation is ``std`` whatever the sample spacing).

    The same seed and time grid give the same samples.

    Parameters
    ----------
    std : float, optional
        Stationary standard deviation >= 0.
    bandwidth_rad_s : float, optional
        Filter bandwidth > 0 in rad/s.
    seed : int, optional
        Seed >= 0 of the generator.
    """

    std: float = 1.0
    bandwidth_rad_s: float = 100.0
    seed: int = 0

    def __post_init__(self):
        object.__setattr__(self, "std", _number("std", self.std, nonnegative=True))
        object.__setattr__(self, "bandwidth_rad_s",
                           _number("bandwidth_rad_s", self.bandwidth_rad_s, positive=True))
        object.__setattr__(self, "seed", integer("seed", self.seed, 0, "an integer >= 0"))

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        return self.stream().next(t.ravel()).reshape(t.shape)

    def stream(self) -> "_NoiseStream":
        return _NoiseStream(self)


@dataclass(frozen=True, eq=False)
class Sampled(Signal):
    """Values given at times, linearly interpolated (held constant outside the range).

    Parameters
    ----------
    times_s : sequence of float
        Strictly increasing times in seconds.
    values : sequence of float
        One value per time.

    Raises
    ------
    InvalidValueError
        Times not increasing, values not finite, or counts that differ.
    """

    times_s: tuple[float, ...] = field(default=(0.0,))
    values: tuple[float, ...] = field(default=(0.0,))

    def __post_init__(self):
        times = _vector("times_s", self.times_s)
        values = _vector("values", self.values)
        if len(times) != len(values) or len(times) == 0:
            raise invalid_value("values", f"one value per time ({len(times)})", self.values)
        if np.any(np.diff(times) <= 0):
            raise invalid_value("times_s", "strictly increasing times", self.times_s)
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "values", values)

    def sample(self, t):
        return np.interp(np.asarray(t, dtype=float), self.times_s, self.values)


@dataclass(frozen=True, eq=False)
class Sum(Signal):
    """The sum of several signals."""

    terms: tuple[Signal, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "terms", tuple(as_signal(s, "terms") for s in self.terms))

    def sample(self, t):
        total = np.zeros(np.shape(t))
        for term in self.terms:
            total = total + term.sample(t)
        return total

    def stream(self) -> "_SumStream":
        return _SumStream(self)


class _Stream:
    """Block after block of a signal without memory: each block sampled as it comes."""

    def __init__(self, signal: Signal):
        self.signal = signal

    def next(self, t: np.ndarray) -> np.ndarray:
        return self.signal.sample(t)


class _NoiseStream(_Stream):
    """Band-limited noise continued across blocks: the filter state and the generator carry
    over, so the blocks draw the same normals as one grid would (a generator's draws do not
    depend on how they are split)."""

    def __init__(self, signal: "BandLimitedNoise"):
        super().__init__(signal)
        self.rng = np.random.default_rng(signal.seed)
        self.last_t = self.last = None

    def next(self, t: np.ndarray) -> np.ndarray:
        noise = self.signal
        out = np.empty(t.size)
        if t.size == 0:
            return out
        if self.last is None:
            # exact discretization of dn = −ω n dt + std·sqrt(2ω) dW: AR(1), stationary std
            out[0] = noise.std * self.rng.standard_normal()
        else:
            if t[0] != self.last_t:
                raise ValueError("a noise block must start at the previous block's last time")
            out[0] = self.last
        decay = np.exp(-noise.bandwidth_rad_s * np.diff(t))
        kicks = noise.std * np.sqrt(1.0 - decay * decay) * self.rng.standard_normal(decay.size)
        for i in range(decay.size):
            out[i + 1] = decay[i] * out[i] + kicks[i]
        self.last_t, self.last = t[-1], out[-1]
        return out


class _SumStream(_Stream):
    def __init__(self, signal: "Sum"):
        super().__init__(signal)
        self.terms = [term.stream() for term in signal.terms]

    def next(self, t: np.ndarray) -> np.ndarray:
        total = np.zeros(np.shape(t))
        for term in self.terms:
            total = total + term.next(t)
        return total


def as_signal(value, name: str) -> Signal:
    """A Signal as it is, a number as a Constant; anything else is refused.

    Parameters
    ----------
    value : Signal or float
        The signal or the constant.
    name : str
        The argument's name in error messages.

    Returns
    -------
    Signal

    Raises
    ------
    InvalidTypeError
        Anything else (a bool included).
    """
    if isinstance(value, Signal):
        return value
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        return Constant(float(value))
    raise invalid_type(name, "a raclab signal (Constant, Sinusoids, ...) or a number", value)
