"""The σ_max peaks of a MIMO loop's sensitivities at the plant input and output, and the
small-gain index sup_ω σ_max(T0(jω)·W(jω)) against a multiplicative weight, each by the
Hamiltonian iteration of :mod:`raclab.mimo.hinf`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._format import PlainFields
from .._values import ValueEquality
from ..errors import invalid_value
from ._interconnect import (checked_pair, checked_side, complementary_sensitivity, loop_transfer,
                            plant_and_controller, sensitivity, series)
from .hinf import RELATIVE_TOLERANCE, SingularValuePeak, checked_tolerance, singular_value_peaks
from .stability import AXIS_TOLERANCE, stability_of
from .statespace import as_state_space

__all__ = ["SensitivityPeaks", "sensitivity_peaks", "sensitivity_peaks_of", "sensitivity_response",
           "MimoSmallGainIndex", "small_gain_index", "small_gain_indices", "peaks_at"]


@dataclass(frozen=True, eq=False)
class SensitivityPeaks(PlainFields, ValueEquality):
    """‖S‖∞ and ‖T‖∞ at the plant input and output (L∞ peaks when the loop is unstable;
    :func:`~raclab.mimo.mimo_margins`, a loop's figures, reports them inf there).

    Attributes
    ----------
    input_sensitivity : SingularValuePeak
        sup σ_max(S_i), S_i = (I + K P)⁻¹.
    input_complementary_sensitivity : SingularValuePeak
        sup σ_max(T_i), T_i = I − S_i = K P (I + K P)⁻¹.
    output_sensitivity : SingularValuePeak
        sup σ_max(S_o), S_o = (I + P K)⁻¹.
    output_complementary_sensitivity : SingularValuePeak
        sup σ_max(T_o), T_o = I − S_o.
    """

    input_sensitivity: SingularValuePeak
    input_complementary_sensitivity: SingularValuePeak
    output_sensitivity: SingularValuePeak
    output_complementary_sensitivity: SingularValuePeak

    def at(self, side: str) -> tuple[SingularValuePeak, SingularValuePeak]:
        """(the peak of S, the peak of T) at the plant ``"input"`` or ``"output"``."""
        side = checked_side(side)
        return (getattr(self, f"{side}_sensitivity"),
                getattr(self, f"{side}_complementary_sensitivity"))


def sensitivity_peaks(P, K, relative_tolerance: float = RELATIVE_TOLERANCE
                      ) -> SensitivityPeaks:
    """The peaks of σ_max of S and T at the plant input and output.

    Parameters
    ----------
    P : StateSpace or anything :func:`as_state_space` accepts
        The plant, p × m.
    K : StateSpace or anything :func:`as_state_space` accepts
        The controller, m × p; negative feedback u = −K y.
    relative_tolerance : float, optional
        Of each peak (see :class:`SingularValuePeak`).

    Returns
    -------
    SensitivityPeaks

    Raises
    ------
    InvalidValueError
        Sizes that do not close a loop, an ill-posed loop or a bad tolerance.
    """
    return sensitivity_peaks_of([(P, K)], relative_tolerance)[0]


def sensitivity_peaks_of(loops, relative_tolerance: float = RELATIVE_TOLERANCE
                         ) -> list[SensitivityPeaks]:
    """:func:`sensitivity_peaks` of every (P, K) pair of ``loops``, their four peaks each
    in one batch of :func:`~raclab.mimo.singular_value_peaks`.

    Parameters
    ----------
    loops : iterable of pairs
        One (plant, controller) pair per loop, each as :func:`sensitivity_peaks` takes them.
    relative_tolerance : float, optional
        Of each peak (see :class:`SingularValuePeak`).

    Returns
    -------
    list of SensitivityPeaks
        One per pair, in order.

    Raises
    ------
    InvalidValueError
        What :func:`sensitivity_peaks` refuses, or an entry that is not a (P, K) pair.
    """
    systems = []
    for i, pair in enumerate(loops):
        plant, controller = plant_and_controller(*checked_pair(pair, f"loops[{i}]"))
        for side in ("input", "output"):
            loop = loop_transfer(plant, controller, side)
            systems += [sensitivity(loop), complementary_sensitivity(loop)]
    peaks = singular_value_peaks(systems, relative_tolerance)
    return [SensitivityPeaks(*peaks[first:first + 4]) for first in range(0, len(peaks), 4)]


def peaks_at(loops, at: str = "input", relative_tolerance: float = RELATIVE_TOLERANCE
             ) -> list[tuple[SingularValuePeak, SingularValuePeak]]:
    """(sup σ_max(S), sup σ_max(T)) at one break point of every (P, K) pair, in one batch of
    :func:`~raclab.mimo.singular_value_peaks`: the half of :func:`sensitivity_peaks_of` an
    analysis at one side needs (the same values, bit for bit).

    Parameters
    ----------
    loops : iterable of pairs
        One (plant, controller) pair per loop.
    at : {"input", "output"}, optional
        Where the loops are broken.
    relative_tolerance : float, optional
        Of each peak.

    Returns
    -------
    list of (SingularValuePeak, SingularValuePeak)
        One pair of peaks per loop, in order.
    """
    side = checked_side(at)
    systems = []
    for i, pair in enumerate(loops):
        loop = loop_transfer(*plant_and_controller(*checked_pair(pair, f"loops[{i}]")), side)
        systems += [sensitivity(loop), complementary_sensitivity(loop)]
    peaks = singular_value_peaks(systems, relative_tolerance)
    return list(zip(peaks[::2], peaks[1::2]))


def sensitivity_response(P, K, omega, *, at: str = "input") -> np.ndarray:
    """S(jω) = (I + L(jω))⁻¹ with L = K·P at the plant input, P·K at its output: the
    response of the same state-space S whose peaks :func:`sensitivity_peaks` gives.

    Parameters
    ----------
    P : StateSpace or anything :func:`as_state_space` accepts
        The plant, p × m.
    K : StateSpace or anything :func:`as_state_space` accepts
        The controller, m × p; negative feedback u = −K y.
    omega : float or array_like
        Frequencies in rad/s.
    at : {"input", "output"}, optional
        Where the loop is broken.

    Returns
    -------
    numpy.ndarray
        Complex, shape ``omega.shape + (n, n)`` (n = m at the input, p at the output).

    Raises
    ------
    InvalidValueError
        An unknown ``at``, sizes that do not close a loop, or an ill-posed loop.
    """
    plant, controller = plant_and_controller(P, K)
    loop = loop_transfer(plant, controller, checked_side(at))
    return sensitivity(loop).frequency_response(omega)


class Certifying:
    """A small-gain index with ``value`` and ``nominal_stable``: what it certifies."""

    @property
    def certified(self) -> bool:
        """The index < 1 and the nominal loop stable: the small-gain certificate."""
        return self.nominal_stable and self.value < 1.0


@dataclass(frozen=True, eq=False)
class MimoSmallGainIndex(Certifying, PlainFields, ValueEquality):
    """ρ = sup_ω σ_max(T0(jω)·W(jω)) and the robust-stability certificate it gives.

    ρ < 1 with the nominal loop stable guarantees stability for every stable Δ with
    ‖Δ‖∞ <= 1 in P(I + W Δ) at the input ((I + W Δ)P at the output): the small-gain
    theorem, a sufficient condition.

    Attributes
    ----------
    at : str
        "input" (T0 = K P (I + K P)⁻¹) or "output" (T0 = P K (I + P K)⁻¹).
    value : float
        ρ (inf when the nominal loop is unstable: no certificate).
    frequency_rad_s : float
        Where ρ is attained.
    relative_tolerance : float
        Of ρ, as in :class:`SingularValuePeak`.
    nominal_stable : bool
        The nominal closed loop is stable.
    """

    at: str
    value: float
    frequency_rad_s: float
    relative_tolerance: float
    nominal_stable: bool


def small_gain_index(P, K, weight, *, at: str = "input",
                     relative_tolerance: float = RELATIVE_TOLERANCE) -> MimoSmallGainIndex:
    """The small-gain index sup_ω σ_max(T0(jω)·W(jω)) of a multiplicative weight.

    Parameters
    ----------
    P : StateSpace or anything :func:`as_state_space` accepts
        The plant, p × m.
    K : StateSpace or anything :func:`as_state_space` accepts
        The controller, m × p; negative feedback u = −K y.
    weight : StateSpace or anything :func:`as_state_space` accepts
        W, stable and square (m × m at the input, p × p at the output), full or diagonal
        (:func:`block_diagonal` of SISO weights).
    at : {"input", "output"}, optional
        Where the uncertainty enters.
    relative_tolerance : float, optional
        Of ρ (see :class:`SingularValuePeak`).

    Returns
    -------
    MimoSmallGainIndex

    Raises
    ------
    InvalidValueError
        A weight of the wrong size or not stable, sizes that do not close a loop, an
        ill-posed loop, an unknown ``at`` or a bad tolerance.
    """
    return small_gain_indices([(P, K)], [weight], at=at, relative_tolerance=relative_tolerance)[0]


def small_gain_indices(loops, weights, *, at: str = "input",
                       relative_tolerance: float = RELATIVE_TOLERANCE) -> list[MimoSmallGainIndex]:
    """:func:`small_gain_index` of every (P, K) pair of ``loops`` with its weight, the peaks
    in one batch of :func:`~raclab.mimo.singular_value_peaks`.

    Parameters
    ----------
    loops : iterable of pairs
        One (plant, controller) pair per loop.
    weights : iterable
        One weight W per loop, as :func:`small_gain_index` takes it.
    at : {"input", "output"}, optional
        Where the uncertainty enters.
    relative_tolerance : float, optional
        Of each ρ.

    Returns
    -------
    list of MimoSmallGainIndex
        One per loop, in order.
    """
    tolerance = checked_tolerance(relative_tolerance)
    at = checked_side(at)
    loops, weights = list(loops), list(weights)
    if len(weights) != len(loops):
        raise invalid_value("weights", f"one weight per loop ({len(loops)})", f"{len(weights)}")
    systems, stable, checked = [], [], {}
    for i, (pair, weight) in enumerate(zip(loops, weights)):
        plant, controller = plant_and_controller(*checked_pair(pair, f"loops[{i}]"))
        loop = loop_transfer(plant, controller, at)
        key = (id(weight), loop.inputs)  # a trajectory's loops share one weight: one check
        if key not in checked:
            checked[key] = (weight, _checked_weight(weight, loop.inputs, at))
        weight = checked[key][1]
        t0 = complementary_sensitivity(loop)
        stable.append(stability_of(t0.a).stable)
        if stable[-1]:
            systems.append(series(weight, t0))
    peaks = iter(singular_value_peaks(systems, tolerance))
    out = []
    for nominal_stable in stable:
        if not nominal_stable:
            out.append(MimoSmallGainIndex(at, float("inf"), float("nan"), tolerance, False))
            continue
        peak = next(peaks)
        out.append(MimoSmallGainIndex(at, peak.value, peak.frequency_rad_s,
                                      peak.relative_tolerance, True))
    return out


def _checked_weight(weight, size: int, at: str):
    weight = as_state_space(weight, "weight")
    if (weight.outputs, weight.inputs) != (size, size):
        raise invalid_value("weight", f"a {size}×{size} weight (the loop's {at} channels)",
                            f"{weight.outputs}×{weight.inputs}")
    poles = weight.poles()
    scale = max(float(abs(poles).max()), 1.0) if poles.size else 1.0
    if poles.size and poles.real.max() >= -AXIS_TOLERANCE * scale:
        raise invalid_value("weight", "a stable weight (poles in the open left half-plane)",
                            f"a pole at {poles[poles.real.argmax()]}")
    return weight
