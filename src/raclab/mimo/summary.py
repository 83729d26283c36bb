"""The whole frozen analysis of a MIMO loop in one call: stability, loop-at-a-time margins
at the plant input and output, the σ_max peaks and the multiloop disk margin at the input."""

from __future__ import annotations

from dataclasses import dataclass

from .._plottable import Plottable
from .._format import PlainFields
from .._values import ValueEquality
from ._interconnect import plant_and_controller
from .disk import MultiloopDiskMargin, multiloop_disk_margin
from .loop_at_a_time import LoopAtATime, loop_at_a_time
from .peaks import SensitivityPeaks, sensitivity_peaks
from .stability import ClosedLoopStability, closed_loop_stable

__all__ = ["MimoMargins", "mimo_margins"]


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
        sup σ_max of S and T at the input and output.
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
    plant, controller = plant_and_controller(P, K)
    return MimoMargins(
        stability=closed_loop_stable(plant, controller),
        input_loops=loop_at_a_time(plant, controller, at="input", skew=skew),
        output_loops=loop_at_a_time(plant, controller, at="output", skew=skew),
        peaks=sensitivity_peaks(plant, controller),
        disk=multiloop_disk_margin(plant, controller, skew, at="input"))
