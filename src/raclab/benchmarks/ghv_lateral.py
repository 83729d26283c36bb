"""A published multi-input benchmark: the lateral-directional axis of a generic hypersonic
vehicle, two inputs (aileron, rudder), baseline LQR plus adaptive augmentation.

Source: D. P. Wiese, A. M. Annaswamy, J. A. Muse, M. A. Bolender and E. Lavretsky,
"Adaptive Output Feedback Based on Closed-Loop Reference Models for Hypersonic Vehicles",
AIAA Journal of Guidance, Control, and Dynamics, 2015 (the numerical example's lateral
subsystem and its Appendix B: Mach 6, 80,000 ft). The data below are the paper's:

* x_p = [β, p, r, φ] (sideslip, roll rate, yaw rate, bank), u = [δ_a, δ_r], z = φ;
  x_p' = A_p x_p + B_p Λ u, integral augmentation x_e' = φ_cmd − φ (x = [x_p, x_e]);
* the baseline: LQR with Q = diag(0, 0.2, 40, 0, 0.2), R = diag(0.005, 0.005) on the
  augmented plant, u = −K_lqr x;
* its published margins at the plant input, the singular-value margins of Lavretsky & Wise:
  gain margin [−6.5, 161] dB and phase margin 60° (the upper limit is infinite for this
  design, α = 1/‖S‖∞ >= 1 as for every LQR loop with R = ρI; 161 dB is the paper's
  frequency grid's value). The −6.5 dB is the lower end of the union of the S and T
  intervals (1 − β, with β = 1/‖T‖∞ = 0.528), which is no guarantee; the guaranteed
  interval, the S interval here, is [−6.02 dB, ∞) (:mod:`raclab.mimo.singular_value_margins`);
* the uncertainty of its scenario: 60 % control effectiveness on every surface (Λ = 0.6 I),
  and second-order actuators with ω_n = 150 rad/s, ζ = 0.7.

The paper's adaptive law is an output-feedback design run on a nonlinear six-degree-of-freedom
model; it prints neither its gains nor its results. The adaptive part here is raclab's own,
and says so: state-feedback MRAC (:class:`raclab.loops.MultiInputLoop`) with the baseline
closed loop as reference model (A_m = A − B K_lqr, B_m = B_c, K_r* = 0), θ̂(0) the baseline
gains, Γ = ``GAMMA``·I, a 45° bank command at t = 1 s; the matching gains are K_x* = K_lqrᵀΛ⁻¹.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from .._format import cell, jsonable
from .._values import ValueEquality
from ..frozen_mimo import frozen_mimo_trajectories, mimo_figures
from ..laws import GradientLaw
from ..loops import Actuator, MultiInputLoop, MultiInputPlant, MultiInputReferenceModel, SecondOrderMode
from ..mimo import singular_value_margins
from ..signals import Step
from ..simulate import simulate

__all__ = ["A_P", "B_P", "Q_LQR", "R_LQR", "PUBLISHED", "GhvLateralRow", "GhvLateralTable",
           "CASES", "augmented_plant", "baseline_gain", "ghv_loop", "run"]

#: The plant at Mach 6, 80,000 ft (Wiese et al. 2015, Appendix B), x_p = [β, p, r, φ].
A_P = np.array([[-0.0699, -0.0105, -1.0000, 0.0053],
                [-1331.0, -2.0308, -0.0076, 0.0],
                [1.9465, -0.0016, -0.0533, 0.0],
                [-0.0002, 0.8536, 0.0, 0.0]])
B_P = np.array([[0.0, 0.0002], [-8.1073, 10.4560], [0.0320, -0.2884], [0.0, 0.0]])
#: The LQR weights on x = [β, p, r, φ, x_e] and u = [δ_a, δ_r].
Q_LQR = np.diag([0.0, 0.2, 40.0, 0.0, 0.2])
R_LQR = np.diag([0.005, 0.005])
#: The baseline's published singular-value margins at the plant input.
PUBLISHED = {"gain_margin_lower_db": -6.5, "gain_margin_upper_db": 161.0, "phase_margin_deg": 60.0}
#: The scenario's uncertainty and actuators, and raclab's adaptive settings.
EFFECTIVENESS = 0.6
ACTUATOR = SecondOrderMode(150.0, 0.7)
GAMMA = 1000.0
COMMAND_RAD = math.radians(45.0)
T_FINAL, DT = 20.0, 1e-3


def augmented_plant() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, B_c) of the integral-augmented plant x = [β, p, r, φ, x_e], x_e' = φ_cmd − φ."""
    A = np.zeros((5, 5))
    A[:4, :4] = A_P
    A[4, 3] = -1.0
    B = np.vstack([B_P, np.zeros((1, 2))])
    B_c = np.eye(5, 1, -4)
    return A, B, B_c


def baseline_gain() -> np.ndarray:
    """K_lqr (2×5), u = −K_lqr x: the LQR of the augmented plant with Q_LQR, R_LQR."""
    from scipy.linalg import solve_continuous_are

    A, B, _ = augmented_plant()
    return np.linalg.solve(R_LQR, B.T @ solve_continuous_are(A, B, Q_LQR, R_LQR))


def ghv_loop(effectiveness: float = EFFECTIVENESS, *, gamma: float = GAMMA,
             actuators: bool = True) -> MultiInputLoop:
    """The adaptive loop: Λ = ``effectiveness``·I, the baseline closed loop as reference
    model, θ̂(0) the baseline gains.

    Parameters
    ----------
    effectiveness : float, optional
        The control effectiveness of both surfaces (the diagonal of Λ; 1 is the model).
    gamma : float, optional
        Γ = gamma·I (0: the baseline alone).
    actuators : bool, optional
        The scenario's second-order actuators on both channels (else none).

    Returns
    -------
    MultiInputLoop
    """
    A, B, B_c = augmented_plant()
    K = baseline_gain()
    return MultiInputLoop(
        MultiInputPlant(A, B, [effectiveness] * 2, command_input=B_c),
        MultiInputReferenceModel(A - B @ K, B_c), GradientLaw(gamma, "lyapunov"),
        actuators=Actuator(ACTUATOR) if actuators else Actuator(),
        references=Step(1.0, COMMAND_RAD), theta0=np.vstack([K.T, np.zeros((1, 2))]))


@dataclass(frozen=True, eq=False)
class GhvLateralRow(ValueEquality):
    """One case: its singular-value margins at θ̂(0), its run, and the frozen figures along it.

    Attributes
    ----------
    case : str
        ``"published"`` (the paper's design: Λ = I, no actuator, the baseline alone),
        ``"baseline"`` (Λ = 0.6, actuators, Γ = 0) or ``"adaptive"`` (the same, Γ = GAMMA).
    gain_margin_lower_db, gain_margin_upper_db, phase_margin_deg : float
        The guaranteed singular-value margins of the frozen loop at θ̂(0) (upper: inf, none).
    union_gain_margin_lower_db : float
        The lower end of the union of the S and T intervals, as the paper quotes it (no
        guarantee: compared with the published −6.5 dB only).
    rms_error, max_error : float
        RMS and largest ‖x − x_m‖ over the run (NaN for the published case: not run).
    worst_disk_margin : float
        The smallest multiloop disk margin α at the input along the run (frozen; at the
        baseline gains for the published case).
    worst_phase_margin_deg, worst_gain_reserve_db : float
        The smallest singular-value phase margin and gain reserve along the run (frozen).
    worst_small_gain_index : float
        The largest ρ = sup σ_max(T0·W) along the run, the actuators as multiplicative
        uncertainty at the input (0 without actuators; ρ < 1 certifies every frozen loop).
    status : str
        ``"ok"`` or ``"diverged"``; ``"frozen"`` for the published case (analysed, not run).
    """

    case: str
    gain_margin_lower_db: float
    gain_margin_upper_db: float
    phase_margin_deg: float
    union_gain_margin_lower_db: float
    rms_error: float
    max_error: float
    worst_disk_margin: float
    worst_phase_margin_deg: float
    worst_gain_reserve_db: float
    worst_small_gain_index: float
    status: str

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class GhvLateralTable(ValueEquality):
    rows: tuple[GhvLateralRow, ...]

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(jsonable({"published": PUBLISHED,
                                    "rows": [row.to_dict() for row in self.rows]}),
                          indent=indent, allow_nan=False)

    def to_csv(self) -> str:
        names = list(GhvLateralRow.__dataclass_fields__)
        return "\n".join([",".join(names)] + [",".join(cell(getattr(row, name)) for name in names)
                                              for row in self.rows]) + "\n"


CASES = {"published": (1.0, 0.0, False), "baseline": (EFFECTIVENESS, 0.0, True),
         "adaptive": (EFFECTIVENESS, GAMMA, True)}


def run(*, dt: float = DT, t_final: float = T_FINAL) -> GhvLateralTable:
    """Every case of :data:`CASES`: the baseline and adaptive cases simulated (one batch) and
    frozen along their runs; the published design analysed frozen at its gains (its
    plant follows the model exactly: A − BK_lqr = A_m, so there is no run to make).

    Parameters
    ----------
    dt, t_final : float, optional
        The step and the horizon in seconds (forward Euler).

    Returns
    -------
    GhvLateralTable
    """
    loops = {case: ghv_loop(lam, gamma=gamma, actuators=act)
             for case, (lam, gamma, act) in CASES.items()}
    run_cases = ["baseline", "adaptive"]
    result = simulate([loops[case] for case in run_cases], t_final=t_final, dt=dt,
                      record_points=200)
    along = dict(zip(run_cases, frozen_mimo_trajectories([loops[c] for c in run_cases], result)))
    published = loops["published"]
    along["published"] = mimo_figures(published, [0.0], np.array([published.theta0]))
    rows = []
    for case, loop in loops.items():
        start = singular_value_margins(*loop.frozen_pair(loop.theta0))
        summary = along[case].summary()
        i = run_cases.index(case) if case in run_cases else None
        rows.append(GhvLateralRow(
            case, start.gain_margin_lower_db, start.gain_margin_upper_db, start.phase_margin_deg,
            20.0 * math.log10(start.union_gain_interval[0]),
            math.nan if i is None else float(result.metrics["rms_error"][i]),
            math.nan if i is None else float(result.metrics["max_error"][i]),
            summary.worst_disk_margin, summary.worst_singular_value_phase_margin_deg,
            summary.worst_singular_value_gain_reserve_db, summary.worst_small_gain_index,
            "frozen" if i is None else str(result.status[i])))
    return GhvLateralTable(tuple(rows))

