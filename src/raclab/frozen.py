"""Frozen-time analysis along a simulated run: margins as trajectories (spec sections 4–6).

At each recorded instant the estimate θ̂(t) is frozen and the loop L(s; θ̂(t)) (true plant,
unmodeled dynamics included) is analysed exactly by ``loop_margins``, all instants in one
batched call. The small-gain index ρ(t) = sup_ω |T0(jω; θ̂(t))·Δm(jω)| uses the nominal
loop L0 and the unmodeled dynamics written as a multiplicative error 1 + Δm = G_a·G_s·e^{-sτ}:
exact when there is no delay; with a delay, |Δm| <= |G − 1| + |G|·|W_τ| (W_τ the delay
cover of ``neglected_delay``) and ρ is the sum of the two exact peaks, a conservative bound.

τ is ``loop.unmodeled_delay_s``: the transport delays and, for a sampled-data controller
(``sample_period_s = T_s``), the zero-order hold as its half-sample delay e^{-sT_s/2}. The
ZOH belongs to the true loop, not to the continuous design model L0, so it is unmodeled
dynamics here and in the frozen margins. The exact ZOH is not rational; the half-sample
delay is its standard approximation, good below the Nyquist frequency π/T_s.

These are diagnostics, not a proof: the time-varying loop can misbehave while every frozen
loop is stable (spec section 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import invalid_type, invalid_value
from .loops import AdaptiveLoop
from .lti import TransferFunction, complementary_sensitivity
from .margins import loop_margins, peak_gain
from .simulate import SimResult
from .uncertainty import neglected_delay

__all__ = ["FrozenTrajectory", "FrozenSummary", "frozen_trajectory", "small_gain_indices"]


@dataclass(frozen=True)
class FrozenSummary:
    """The worst of each frozen figure along the run, when it occurred, and stability."""

    worst_phase_margin_deg: float
    worst_phase_margin_at_s: float
    worst_gain_margin_db: float
    worst_gain_margin_at_s: float
    worst_delay_margin_s: float
    worst_delay_margin_at_s: float
    worst_peak_sensitivity: float
    worst_peak_sensitivity_at_s: float
    worst_small_gain_index: float
    worst_small_gain_index_at_s: float
    crossover_min_rad_s: float
    crossover_max_rad_s: float
    first_frozen_unstable_at_s: float | None

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class FrozenTrajectory:
    """Frozen figures at the instants ``t`` of one simulated scenario (arrays over t)."""

    t: np.ndarray
    theta_hat: np.ndarray
    phase_margin_deg: np.ndarray
    gain_margin_db: np.ndarray
    delay_margin_s: np.ndarray
    peak_sensitivity: np.ndarray
    small_gain_index: np.ndarray
    gain_crossover_rad_s: np.ndarray
    closed_loop_stable: np.ndarray

    @classmethod
    def from_margins(cls, t, theta_hat, margins, small_gain_index) -> "FrozenTrajectory":
        """The trajectory of instants ``t`` from the first ``len(t)`` members of a
        ``loop_margins`` batch of their frozen loops and of their small-gain indices (what
        :func:`frozen_trajectory` computes; a longer batch may hold other loops after them)."""
        n = len(t)
        return cls(t=t, theta_hat=theta_hat, phase_margin_deg=margins.phase_margin_deg[:n],
                   gain_margin_db=margins.gain_margin_db[:n],
                   delay_margin_s=margins.delay_margin_s[:n],
                   peak_sensitivity=margins.peak_sensitivity[:n],
                   small_gain_index=np.asarray(small_gain_index)[:n],
                   gain_crossover_rad_s=margins.phase_margin_frequency_rad_s[:n],
                   closed_loop_stable=margins.closed_loop_stable[:n])

    def summary(self) -> FrozenSummary:
        def worst(values, lowest: bool):
            finite = np.where(np.isnan(values), np.inf if lowest else -np.inf, values)
            i = int(np.argmin(finite) if lowest else np.argmax(finite))
            return float(values[i]), float(self.t[i])

        unstable = np.flatnonzero(~self.closed_loop_stable)
        stable = self.closed_loop_stable
        # margins of unstable instants are no reserve: the worst reserve is then zero
        pm = np.where(stable, self.phase_margin_deg, 0.0)
        gm = np.where(stable, self.gain_margin_db, 0.0)
        crossover = self.gain_crossover_rad_s[np.isfinite(self.gain_crossover_rad_s)]
        return FrozenSummary(
            *worst(pm, True), *worst(gm, True), *worst(self.delay_margin_s, True),
            *worst(self.peak_sensitivity, False), *worst(self.small_gain_index, False),
            float(crossover.min()) if crossover.size else math.nan,
            float(crossover.max()) if crossover.size else math.nan,
            float(self.t[unstable[0]]) if unstable.size else None)

    def to_dict(self) -> dict:
        out = {name: getattr(self, name).tolist() for name in (
            "t", "theta_hat", "phase_margin_deg", "gain_margin_db", "delay_margin_s",
            "peak_sensitivity", "small_gain_index", "gain_crossover_rad_s", "closed_loop_stable")}
        out["summary"] = self.summary().to_dict()
        return out

    def _repr_html_(self) -> str:
        """Notebook display: the summary (worst figures and when) as an HTML table."""
        from ._html import table

        return table(self.summary().to_dict(), caption=f"FrozenTrajectory: {self.t.size} frozen "
                     "loops along the run (worst values and their times)")

    def plot(self, *, requirements=None, ax=None):
        """PM, GM, delay margin, Ms and ρ against t (:func:`raclab.plotting.frozen_margins`)."""
        from . import plotting

        return plotting.frozen_margins(self, requirements=requirements, ax=ax)


def small_gain_indices(loop: AdaptiveLoop, theta) -> np.ndarray:
    """ρ(θ̄) = sup|T0(θ̄)·Δm| for a stack of θ̄ (rows), as described in the module docstring.

    The delay in Δm is ``loop.unmodeled_delay_s``, which includes the half-sample delay
    T_s/2 standing for the ZOH of a sampled controller.
    """
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    t0 = complementary_sensitivity(loop.frozen_loop(theta, true=False))
    unmodeled = loop.unmodeled()
    # G − 1 = (N − D)/D exactly
    width = unmodeled.den.size
    num = np.pad(unmodeled.num, (width - unmodeled.num.size, 0)) - unmodeled.den
    if not np.any(num) and loop.unmodeled_delay_s == 0.0:
        return np.zeros(theta.shape[0])
    rho = np.zeros(theta.shape[0])
    if np.any(num):
        rho = rho + peak_gain(t0 * TransferFunction(num, unmodeled.den))[0]
    if loop.unmodeled_delay_s > 0.0:
        cover = neglected_delay(loop.unmodeled_delay_s).weight
        rho = rho + peak_gain(t0 * unmodeled * cover)[0]
    return np.asarray(rho)


def frozen_trajectory(loop: AdaptiveLoop, result: SimResult, *, every: int = 1,
                      index: int = 0) -> FrozenTrajectory:
    """Freeze θ̂ at every ``every``-th recorded instant of scenario ``index`` and analyse.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop that was simulated (scenario ``index`` of ``result``).
    result : SimResult
    every : int
        Use every ``every``-th sample of the decimated trace.
    index : int
        Which scenario of a batch.
    """
    if not isinstance(loop, AdaptiveLoop):
        raise invalid_type("loop", "an AdaptiveLoop", loop)
    if not isinstance(result, SimResult):
        raise invalid_type("result", "a SimResult from raclab.simulate", result)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise invalid_value("every", "an integer >= 1", every)
    if not isinstance(index, int) or not 0 <= index < len(result):
        raise invalid_value("index", f"a scenario index in [0, {len(result)})", index)
    theta = result.theta_hat[index, ::every]
    t = result.t[::every]
    recorded = np.all(np.isfinite(theta), axis=1)  # a diverged run stops recording
    theta, t = theta[recorded], t[recorded]
    if theta.shape[1] != loop.parameter_count:
        raise invalid_value("loop", f"the loop simulated in result ({theta.shape[1]} parameters)",
                            f"a loop with {loop.parameter_count}")
    return FrozenTrajectory.from_margins(t, theta, loop_margins(loop.frozen_loop(theta)),
                                         small_gain_indices(loop, theta))
