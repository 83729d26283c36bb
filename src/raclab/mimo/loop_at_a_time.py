"""Loop-at-a-time margins of a MIMO loop: each channel broken alone, the others closed,
analysed exactly by the SISO engine (:func:`raclab.margins.loop_margins`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._plottable import Plottable
from .._format import PlainFields
from .._values import ValueEquality
from ..lti import TransferFunction, stack
from ..margins import LoopMargins, loop_margins
from ._interconnect import (channel_with_others_closed, checked_pair, checked_side, loop_transfer,
                            plant_and_controller, siso_transfer_functions)

__all__ = ["LoopAtATime", "loop_at_a_time", "loops_at_a_time"]


class ChannelFigures:
    """What a loop-at-a-time result with ``channels`` offers: its length, a channel by
    index, and one field over the channels."""

    def __len__(self) -> int:
        return len(self.channels)

    def __getitem__(self, channel: int):
        return self.channels[channel]

    def figure(self, name: str) -> np.ndarray:
        """One field of every channel's margins, as an array over the channels.

        Parameters
        ----------
        name : str
            A scalar field of the channels' margins, e.g. ``"gain_margin_db"`` or
            ``"delay_margin_s"``.

        Returns
        -------
        numpy.ndarray
        """
        return np.array([getattr(channel, name) for channel in self.channels])


@dataclass(frozen=True, eq=False)
class LoopAtATime(ChannelFigures, Plottable, PlainFields, ValueEquality):
    """One :class:`~raclab.margins.LoopMargins` per channel, the other channels closed.

    Each channel's ``closed_loop_stable`` is the whole MIMO loop's: its loop transfer
    keeps the other channels' states (as common factors of N and D). ``plot()`` draws each
    channel's Nyquist curve (:func:`raclab.plotting.loop_at_a_time_nyquist`).

    Attributes
    ----------
    at : str
        "input" or "output": where the channels are broken.
    loops : tuple of TransferFunction
        L_i(s), the SISO loop seen at channel i.
    channels : tuple of LoopMargins
        ``loop_margins(L_i)`` for each channel.
    """

    at: str
    loops: tuple[TransferFunction, ...]
    channels: tuple[LoopMargins, ...]


def loop_at_a_time(P, K, *, at: str = "input", skew: float = 0.0) -> LoopAtATime:
    """Gain, phase, delay and disk margins of each channel, the others closed.

    L_i is realized from the state space of L (K·P at the input, P·K at the output) with
    the other channels closed, converted to N/D by the determinant formula (see
    ``raclab.mimo._interconnect.siso_transfer_function``), and analysed exactly by
    :func:`raclab.margins.loop_margins`. :func:`loops_at_a_time` does the same for many
    loops in one batch.

    Parameters
    ----------
    P : StateSpace or anything :func:`as_state_space` accepts
        The plant, p × m.
    K : StateSpace or anything :func:`as_state_space` accepts
        The controller, m × p; negative feedback u = −K y.
    at : {"input", "output"}, optional
        Break the m plant inputs or the p plant outputs.
    skew : float, optional
        Skew σ in [−1, 1] of each channel's disk margin.

    Returns
    -------
    LoopAtATime

    Raises
    ------
    InvalidValueError
        Sizes that do not close a loop, an ill-posed loop (also with one channel open),
        an unknown ``at`` or a skew outside [−1, 1].
    """
    return loops_at_a_time([(P, K)], at=at, skew=skew)[0]


def loops_at_a_time(loops, *, at: str = "input", skew: float = 0.0) -> list[LoopAtATime]:
    """:func:`loop_at_a_time` of every (P, K) pair of ``loops``: the channels of all of
    them analysed by one batched :func:`raclab.margins.loop_margins` call (each channel's
    figures are its own, whatever the batch).

    Parameters
    ----------
    loops : iterable of pairs
        One (plant, controller) pair per loop, each as :func:`loop_at_a_time` takes them.
    at, skew : optional
        As for :func:`loop_at_a_time`, the same for every loop.

    Returns
    -------
    list of LoopAtATime
        One per pair, in order.

    Raises
    ------
    InvalidValueError
        What :func:`loop_at_a_time` refuses, or an entry that is not a (P, K) pair.
    """
    side = checked_side(at)
    realizations, counts = [], []
    for i, pair in enumerate(loops):
        plant, controller = plant_and_controller(*checked_pair(pair, f"loops[{i}]"))
        loop = loop_transfer(plant, controller, side)
        realizations += [channel_with_others_closed(loop, c) for c in range(loop.inputs)]
        counts.append(loop.inputs)
    flat = siso_transfer_functions(realizations)
    bounds = np.cumsum([0] + counts)
    channels = [tuple(flat[bounds[k]:bounds[k + 1]]) for k in range(len(counts))]
    margins = loop_margins(stack([(L.num[None, :], L.den, 0.0) for L in flat]), skew=skew) \
        if flat else None
    out, first = [], 0
    for loop in channels:
        out.append(LoopAtATime(at, loop, tuple(margins[first + c] for c in range(len(loop)))))
        first += len(loop)
    return out
