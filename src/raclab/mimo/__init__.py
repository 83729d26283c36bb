"""Frozen analysis of a MIMO loop: the plant P (p outputs × m inputs) and the controller
K (m × p) as state space, negative feedback u = −K y, broken at the plant input (the loop
K·P, sensitivity S = (I + KP)⁻¹) or output (P·K).

* :func:`closed_loop_stable`: the eigenvalues of the closed-loop A matrix, for a
  well-posed loop (I + D_K·D_P invertible).
* :func:`loop_at_a_time`: each channel broken alone, the others closed, as an exact SISO
  transfer function (Cramer's rule on the state space, ``_interconnect``) analysed by
  :func:`raclab.margins.loop_margins`: gain, phase, delay and disk margins per channel.
* :func:`sensitivity_peaks`, :func:`small_gain_index`: sup σ_max of S, T and T0·W by the
  Hamiltonian iteration of Boyd–Balakrishnan and Bruinsma–Steinbuch (:mod:`.hinf`), to a
  stated relative tolerance.
* :func:`joint_small_gain_index` (:mod:`.joint`): the small-gain certificate of
  multiplicative uncertainty at the plant input and output at once, a D-scaled H∞ norm.
* :func:`multiloop_disk_margin`: the simultaneous disk margin of Seiler, Packard & Gahinet
  (2020), between an upper and a lower bound of μ (:mod:`.disk`);
  :func:`multiloop_disk_margins` of many loops at once, in stacked arrays.
* :func:`singular_value_margins`: the multivariable gain and phase margins of aerospace
  practice from 1/‖S‖∞ and 1/‖T‖∞ (Lavretsky & Wise 2013).
* :func:`mimo_margins`: all of them in one result.
* :func:`mu_upper_bounds`, :func:`mu_lower_bound`, :func:`mu_lower_bounds`: the bounds of
  μ at one frequency (of a stack of matrices) that the multiloop disk margin is searched
  with (the disk-margin figure draws them over ω).
* :func:`delayed_mimo_margins` (:mod:`.delayed`): a loop with a transport delay on each
  plant input, which is not rational: stability by the argument principle on its
  characteristic function, the peaks, the disk margin and each channel's margins from the
  exact frequency response searched on a grid that resolves the delays.

Each analysis has a form over many (P, K) pairs (:func:`loops_at_a_time`,
:func:`sensitivity_peaks_of`, :func:`multiloop_disk_margins`, :func:`mimo_margins_of`,
:func:`singular_value_peaks` of systems) that runs on all of them at once, in stacked arrays
and one batched SISO call; the single-loop functions are batches of one, so a loop's figures
are the same either way. It is exact where the SISO engine is (a 1×1 loop gives the SISO
figures).
"""

from ._mu import mu_lower_bound, mu_lower_bounds, mu_upper_bounds
from .delayed import (DelayedChannelMargins, DelayedLoopAtATime, DelayedMimoMargins,
                      delayed_channel_responses, delayed_mimo_margins, delayed_mimo_margins_of,
                      delayed_sensitivity_response, delayed_small_gain_indices)
from .disk import MultiloopDiskMargin, multiloop_disk_margin, multiloop_disk_margins
from .hinf import SingularValuePeak, singular_value_peak, singular_value_peaks
from .joint import (JointSmallGainIndex, delayed_joint_small_gain_indices, joint_small_gain_index,
                    joint_small_gain_indices)
from .loop_at_a_time import LoopAtATime, loop_at_a_time, loops_at_a_time
from .peaks import (MimoSmallGainIndex, SensitivityPeaks, sensitivity_peaks, sensitivity_peaks_of,
                    peaks_at, sensitivity_response, small_gain_index, small_gain_indices)
from .singular_value_margins import (SingularValueMargins, singular_value_margins,
                                     singular_value_margins_of)
from .stability import ClosedLoopStability, closed_loop_stable
from ._interconnect import series
from .statespace import StateSpace, as_state_space, block_diagonal
from .summary import MimoMargins, mimo_margins, mimo_margins_of

__all__ = ["StateSpace", "as_state_space", "block_diagonal", "series",
           "ClosedLoopStability", "closed_loop_stable",
           "LoopAtATime", "loop_at_a_time", "loops_at_a_time",
           "SingularValuePeak", "singular_value_peak", "singular_value_peaks",
           "SensitivityPeaks", "sensitivity_peaks", "sensitivity_peaks_of", "sensitivity_response", "MimoSmallGainIndex", "small_gain_index", "small_gain_indices", "peaks_at",
           "JointSmallGainIndex", "joint_small_gain_index", "joint_small_gain_indices",
           "delayed_joint_small_gain_indices",
           "MultiloopDiskMargin", "multiloop_disk_margin", "multiloop_disk_margins",
           "mu_upper_bounds", "mu_lower_bound", "mu_lower_bounds",
           "SingularValueMargins", "singular_value_margins", "singular_value_margins_of",
           "MimoMargins", "mimo_margins", "mimo_margins_of",
           "DelayedChannelMargins", "DelayedLoopAtATime", "DelayedMimoMargins",
           "delayed_channel_responses", "delayed_mimo_margins", "delayed_mimo_margins_of",
           "delayed_sensitivity_response", "delayed_small_gain_indices"]
