"""The whole frozen analysis of a MIMO loop in one call: stability, loop-at-a-time margins
at the plant input and output, the σ_max peaks and the multiloop disk margin at the input."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .._plottable import Plottable
from .._format import PlainFields
from .._values import ValueEquality
from ._interconnect import checked_pair, plant_and_controller
from .disk import MultiloopDiskMargin, multiloop_disk_margins
from .loop_at_a_time import LoopAtATime, loops_at_a_time
from .peaks import SensitivityPeaks, sensitivity_peaks_of
from .stability import ClosedLoopStability, closed_loop_stable

__all__ = ["MimoMargins", "mimo_margins", "mimo_margins_of"]


@dataclass(frozen=True, eq=False)
class MimoMargins(Plottable, PlainFields, ValueEquality):
    """Frozen analysis of the MIMO loop u = −K y around y = P u.

    ``plot()`` draws the loop-at-a-time Nyquist curves at the plant input and output side
    by side.

    Attributes
    ----------
    stability : ClosedLoopStability
        The closed-loop poles and their counts.
    input_loops : LoopAtATime
        Each plant input broken alone, the others closed.
    output_loops : LoopAtATime
        Each plant output broken alone, the others closed.
    peaks : SensitivityPeaks
        sup σ_max of S and T at the input and output; inf (at no frequency: NaN) when the
        closed loop is not stable, which has no reserve (:mod:`raclab.requirements`).
    disk : MultiloopDiskMargin
        The simultaneous disk margin at the plant input.
    """

    stability: ClosedLoopStability
    input_loops: LoopAtATime
    output_loops: LoopAtATime
    peaks: SensitivityPeaks
    disk: MultiloopDiskMargin


def mimo_margins(P, K, *, skew: float = 0.0) -> MimoMargins:
    """Every frozen figure of a MIMO loop (see :class:`MimoMargins`).

    Parameters
    ----------
    P : StateSpace or anything :func:`as_state_space` accepts
        The plant, p × m.
    K : StateSpace or anything :func:`as_state_space` accepts
        The controller, m × p; negative feedback u = −K y.
    skew : float, optional
        Skew σ in [−1, 1] of the disk margins (loop-at-a-time and multiloop).

    Returns
    -------
    MimoMargins

    Raises
    ------
    InvalidValueError
        Sizes that do not close a loop, an ill-posed loop or a skew outside [−1, 1].
    """
    return mimo_margins_of([(P, K)], skew=skew)[0]


def mimo_margins_of(loops, *, skew: float = 0.0) -> list[MimoMargins]:
    """:func:`mimo_margins` of every (P, K) pair of ``loops``, each analysis run on all of
    them at once (:func:`loops_at_a_time`, :func:`sensitivity_peaks_of`,
    :func:`multiloop_disk_margins`); each loop's figures are its own, whatever the batch.

    Parameters
    ----------
    loops : iterable of pairs
        One (plant, controller) pair per loop, each as :func:`mimo_margins` takes them.
    skew : float, optional
        Skew σ in [−1, 1] of the disk margins (loop-at-a-time and multiloop).

    Returns
    -------
    list of MimoMargins
        One per pair, in order.

    Raises
    ------
    InvalidValueError
        What :func:`mimo_margins` refuses, or an entry that is not a (P, K) pair.
    """
    pairs = [plant_and_controller(*checked_pair(pair, f"loops[{i}]"))
             for i, pair in enumerate(loops)]
    stabilities = [closed_loop_stable(*pair) for pair in pairs]
    figures = zip(stabilities, loops_at_a_time(pairs, at="input", skew=skew),
                  loops_at_a_time(pairs, at="output", skew=skew), sensitivity_peaks_of(pairs),
                  multiloop_disk_margins(pairs, skew, at="input"))
    return [MimoMargins(stability=stability, input_loops=inputs, output_loops=outputs,
                        peaks=peaks if stability.stable else _without_reserve(peaks), disk=disk)
            for stability, inputs, outputs, peaks, disk in figures]


def _without_reserve(peaks: SensitivityPeaks) -> SensitivityPeaks:
    """The peaks of a loop that is not stable: inf, as the single-input engine's Ms and Mt
    (the H∞ norm of an unstable system), attained at no frequency."""
    return SensitivityPeaks(*(replace(peak, value=math.inf, frequency_rad_s=math.nan)
                              for peak in (peaks.input_sensitivity,
                                           peaks.input_complementary_sensitivity,
                                           peaks.output_sensitivity,
                                           peaks.output_complementary_sensitivity)))
