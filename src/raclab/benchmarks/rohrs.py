"""The Rohrs counterexample (Rohrs, Valavani, Athans & Stein, IEEE TAC 30(9), 1985).

An MRAC designed for the first-order plant 2/(s+1) meets the true plant

    y = 2/(s+1) · 229/(s² + 30s + 229) · u

(an unmodeled, well-damped mode at 15.1 rad/s). Reference model 3/(s+3), controller
u = k_r r + k_y y, error e = y − y_m, gradient law k_r' = −γ e r, k_y' = −γ e y with γ = 1,
k_r(0) = 1.14, k_y(0) = −0.65. The paper's two mechanisms:

* a reference with a component at 16.1 rad/s, where the unmodeled mode turns the phase of
  the plant past −180°, drives k_y negative until the loop bursts;
* a constant reference with output noise at the same frequency makes k_y drift slowly to
  the same fate; with a constant reference and no noise the loop settles.

The frozen loop L = −k_y·P(s) loses stability once −k_y passes 17.03 (Routh on
(s+1)(s²+30s+229) − 458·k_y); frozen margins stay positive until then, while the adaptive
loop is already being pumped. σ-modification and e-modification keep it bounded.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from .._format import cell, jsonable
from .._values import ValueEquality
from ..errors import invalid_value
from ..frozen import frozen_trajectory
from ..laws import EModification, GradientLaw, SigmaModification
from ..loops import AdaptiveLoop, Actuator, OutputFeedback, Plant, ReferenceModel, SecondOrderMode
from ..signals import Constant, Sinusoids
from ..simulate import simulate
from ..status import RunStatus

__all__ = ["CASES", "LAWS", "RohrsRow", "RohrsTable", "rohrs_loop", "run"]

#: case name → (reference, output noise, horizon in seconds)
CASES = {
    "sinusoid-16.1": (Sinusoids((1.85,), (16.1,), offset=0.3), Constant(0.0), 40.0),
    "noise-16.1": (Constant(2.0), Sinusoids((0.5,), (16.1,)), 100.0),
    "constant": (Constant(2.0), Constant(0.0), 60.0),
}
#: law name → modifications. σ = 0.1 (leakage −σθ̂) and ν = 0.3 (−ν|e|γθ̂): the smaller
#: values that keep every case bounded over its horizon (ν = 0.1 still bursts in the
#: sinusoid case, at 33 s), without giving up tracking of the constant reference.
LAWS = {
    "plain": (),
    "sigma": (SigmaModification(0.1),),
    "e-mod": (EModification(0.3),),
}
#: The integration: RK4 at 1 ms has converged (halving the step moves the burst and the first
#: frozen-unstable instant by less than 1 ms: 20.364 s and 20.522 s for the sinusoid case);
#: forward Euler at the same step is 0.17 s early.
DT = 1e-3
METHOD = "rk4"
#: |y| beyond this counts as the burst (the loop's signals are of order 1 to 10 otherwise)
DIVERGENCE_BOUND = 1e3


def rohrs_loop(case: str = "sinusoid-16.1", law: str = "plain", *, gamma: float = 1.0) -> AdaptiveLoop:
    """The Rohrs loop for one case and one law.

    Parameters
    ----------
    case : str, optional
        A key of :data:`CASES` (reference, output noise, horizon).
    law : str, optional
        A key of :data:`LAWS`: ``"plain"``, ``"sigma"`` or ``"e-mod"``.
    gamma : float, optional
        The adaptation gain γ.

    Returns
    -------
    AdaptiveLoop

    Raises
    ------
    InvalidValueError
        An unknown case or law.
    """
    if case not in CASES:
        raise invalid_value("case", " or ".join(CASES), case)
    if law not in LAWS:
        raise invalid_value("law", " or ".join(LAWS), law)
    reference, noise, _ = CASES[case]
    return AdaptiveLoop(
        plant=Plant([[-1.0]], [2.0]),
        reference_model=ReferenceModel([[-3.0]], [3.0]),
        controller=OutputFeedback(),
        law=GradientLaw(gamma, "output", modifications=LAWS[law]),
        actuator=Actuator((SecondOrderMode(math.sqrt(229.0), 15.0 / math.sqrt(229.0)),)),
        reference=reference, noise=noise, theta0=(1.14, -0.65))


@dataclass(frozen=True, eq=False)
class RohrsRow(ValueEquality):
    """One case under one law.

    Attributes
    ----------
    case, law : str
        Keys of :data:`CASES` and :data:`LAWS`.
    status : str
        ``"ok"`` or ``"diverged"`` (:class:`raclab.status.RunStatus`) (|y| beyond ``DIVERGENCE_BOUND``).
    diverged_at_s : float
        When it diverged (NaN: never).
    frozen_unstable_at_s : float
        The first instant whose frozen loop is not stable, at the step (NaN: never).
    final_k_r, final_k_y : float
        The gains at the end of the run.
    min_k_y : float
        The smallest k_y over the run.
    t_final : float
        The horizon in seconds.
    method : str
        The integration method.
    dt : float
        The step in seconds.
    """

    case: str
    law: str
    status: str
    diverged_at_s: float
    frozen_unstable_at_s: float
    final_k_r: float
    final_k_y: float
    min_k_y: float
    t_final: float
    method: str = METHOD
    dt: float = DT

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class RohrsTable(ValueEquality):
    rows: tuple[RohrsRow, ...]

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(jsonable([row.to_dict() for row in self.rows]), indent=indent,
                          allow_nan=False)

    def to_csv(self) -> str:
        """One row per case and law (missing and infinite values as in ``raclab._format``)."""
        names = list(RohrsRow.__dataclass_fields__)
        lines = [",".join(names)]
        for row in self.rows:
            lines.append(",".join(cell(getattr(row, name)) for name in names))
        return "\n".join(lines) + "\n"


def run(cases=tuple(CASES), laws=tuple(LAWS), *, dt: float = DT,
        method: str = METHOD) -> RohrsTable:
    """Simulate every case under every law (one batch per case) and freeze along each run;
    the first frozen-unstable instant is located at the simulation's step.

    Parameters
    ----------
    cases : sequence of str, optional
        Keys of :data:`CASES` (default: all).
    laws : sequence of str, optional
        Keys of :data:`LAWS` (default: all).
    dt : float, optional
        The step in seconds.
    method : {"rk4", "euler"}, optional
        The integration method.

    Returns
    -------
    RohrsTable
        One row per case and law, case by case.

    Raises
    ------
    InvalidValueError
        An unknown case or law, or a step :func:`raclab.simulate.simulate` refuses.
    """
    rows = []
    for case in cases:
        loops = [rohrs_loop(case, law) for law in laws]
        horizon = CASES[case][2]
        result = simulate(loops, t_final=horizon, dt=dt, method=method, record_points=4000,
                          divergence_bound=DIVERGENCE_BOUND)
        for i, law in enumerate(laws):
            frozen = frozen_trajectory(loops[i], result, index=i)
            first = frozen.summary().first_frozen_unstable_at_s
            k_y = result.theta_hat[i, :, 1]
            diverged = bool(result.status[i] == RunStatus.DIVERGED)
            rows.append(RohrsRow(
                case=case, law=law, status=RunStatus.DIVERGED if diverged else RunStatus.OK,
                diverged_at_s=float(result.diverged_at_s[i]),
                frozen_unstable_at_s=first, final_k_r=float(result.theta_final[i, 0]),
                final_k_y=float(result.theta_final[i, 1]),
                min_k_y=float(min(np.nanmin(k_y), result.theta_final[i, 1])),
                t_final=horizon, method=method, dt=dt))
    return RohrsTable(tuple(rows))
