"""Certificates beyond frozen margins: statements about x' = A(θ̂(t))x (spec 5, 8, Problem 2).

Every frozen loop of an adaptive controller can be stable while the time-varying loop is not
(spec section 5). This module owns the three checks that speak about the *time-varying*
closed loop rather than about one frozen member:

* **a common quadratic Lyapunov function** (CQLF) over the vertices of the admissible set
  (spec Problem 2): ``common_lyapunov`` → :class:`CQLFResult`, the frozen closed-loop state
  matrices of a loop by ``closed_loop_matrices``, and the affine parameter family
  A(θ) = A0 + Σθ_i A_i by :class:`AffineFamily`;
* **slow variation**: the frozen Lyapunov function xᵀP(θ)x with A(θ)ᵀP + PA(θ) = −Q and its
  exact parameter derivative (``frozen_lyapunov`` → :class:`FrozenLyapunov`) give a parameter
  rate below which x' = A(θ(t))x is exponentially stable (``slow_variation_bound`` →
  :class:`SlowVariationCheck`), compared with a simulated ‖θ̂'‖;
* **bandwidth separation** ω_cmd ≪ ω_cl ≪ ω_unmodeled of spec section 8
  (``bandwidth_separation`` → :class:`BandwidthSeparation`, ``closed_loop_bandwidth``) with the
  parameter-rate bound ‖θ̂'‖ <= ‖Γ‖‖ω‖|ε| evaluated along a simulation
  (``parameter_rate_bound`` → :class:`ParameterRateBound`).

The first two are sufficient conditions: a failed check is no proof of instability. The
third is the spec's design discipline, not a theorem; its figures are reported, and a
verdict only when the caller states the ratio that "≪" should mean.

cvxpy (with its open-source SDP solvers CLARABEL and SCS) is imported when
``common_lyapunov`` first runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg, optimize

from . import _poly
from ._box_search import grid_points, refine_maximum
from ._validate import integer, numeric_array, real_number
from .errors import invalid_type, invalid_value
from .laws import LAW_FIELDS, BoxProjection
from .lti import TransferFunction, as_transfer_function
from .margins import loop_margins
from .loops import (AdaptiveLoop, FirstOrderLag, SecondOrderMode, StateSpaceDynamics,
                    TransportDelay)
from .signals import Constant, Signal, Sinusoids, Step, Sum
from .simulate import SimResult

__all__ = [
    "CQLFResult", "common_lyapunov", "closed_loop_matrices", "AffineFamily",
    "FrozenLyapunov", "frozen_lyapunov", "SlowVariationCheck", "slow_variation_bound",
    "ParameterRateBound", "parameter_rate_bound", "BandwidthSeparation",
    "bandwidth_separation", "closed_loop_bandwidth",
]

_EPS = np.finfo(float).eps
#: cvxpy solvers that accept semidefinite constraints
_SDP_SOLVERS = ("CLARABEL", "SCS", "MOSEK", "CVXOPT", "COPT", "SDPA")
_REALIZATIONS = ("companion", "states")
#: a grid over Ω larger than this is refused (the sup is a grid search plus a local refinement)
_MAX_GRID_POINTS = 100_000


# =========================================================================================
# common quadratic Lyapunov function
# =========================================================================================
@dataclass(frozen=True, eq=False)
class CQLFResult:
    """Outcome of the LMI search for one P over every vertex.

    Attributes
    ----------
    feasible : bool
        True only when a P was found *and verified* in floating point: P = Pᵀ >= I and
        A_iᵀP + PA_i < 0 at every vertex with a margin above the rounding level.
    P : ndarray or None
        The certificate, scaled so that P >= I and A_iᵀP + PA_i <= −Q hold.
    worst_eigenvalue : float or None
        max_i λmax(A_iᵀP + PA_i + Q): <= 0 up to rounding when ``feasible``.
    decay_rate : float or None
        α = ½ min_i λmin(−(A_iᵀP + PA_i), P) (a generalized eigenvalue): along any
        A(t) in the convex hull, ‖x(t)‖ <= √κ(P)·e^{−αt}‖x(0)‖.
    status : str
        The solver's status (``"optimal"``, ``"infeasible"``, ...), or
        ``"vertex_not_hurwitz"`` / ``"mean_not_hurwitz"`` when the LMI was not needed to
        refute a CQLF, or ``"solver_error"``.
    solver : str or None
        The cvxpy solver used (None when no solve was needed).
    vertex_count, order : int
    statement : str
        What the outcome proves, in one sentence.
    """

    feasible: bool
    P: np.ndarray | None
    worst_eigenvalue: float | None
    decay_rate: float | None
    status: str
    solver: str | None
    vertex_count: int
    order: int
    statement: str

    def to_dict(self) -> dict:
        out = dict(self.__dict__)
        out["P"] = None if self.P is None else self.P.tolist()
        return out


def common_lyapunov(matrices, *, Q=None, margin: float = 1e-6, solver: str | None = None) -> CQLFResult:
    r"""Search one quadratic Lyapunov function for every vertex matrix (spec Problem 2).

    The LMI feasibility problem

    .. math::

        P = P^{\mathsf T} \succeq I, \qquad
        A_i^{\mathsf T}P + PA_i \preceq -Q \quad (i = 1, \dots, m)

    is solved with cvxpy. Because the constraints are affine in A, a solution holds on the
    whole convex hull: for every measurable A(t) ∈ conv{A_i} (arbitrary switching, or
    x' = A(θ(t))x with A affine in θ and θ(t) in a box whose corners gave the A_i),
    V = xᵀPx satisfies V̇ <= −xᵀQx, so the time-varying system is uniformly exponentially
    stable however fast A(t) moves.

    Feasibility does not depend on Q or on the normalization P >= I: the LMIs are
    homogeneous in P, so a solution exists for one Q > 0 exactly when a P > 0 with
    A_iᵀP + PA_i < 0 exists. Q and the normalization only set the scale of the P returned.

    Parameters
    ----------
    matrices : array_like, shape (m, n, n), or a sequence of n×n matrices
        The vertices A_i (a single n×n matrix is one vertex).
    Q : array_like, optional
        Symmetric positive definite n×n; ``margin``·I by default.
    margin : float
        The default Q's scale (> 0); ignored when Q is given.
    solver : str, optional
        A cvxpy SDP solver; CLARABEL if installed, else SCS.

    Returns
    -------
    CQLFResult

    Notes
    -----
    Two necessary conditions are checked first and refute a CQLF without a solve: every
    vertex must be Hurwitz, and so must their mean (a member of the hull). For the solve the
    vertices are put into common, well-scaled coordinates z = Rx, with RᵀR = X the Lyapunov
    solution of the mean matrix Ā (ĀᵀX + XĀ = −I), and divided by max_i ‖RA_iR⁻¹‖. A common
    similarity and a positive scale preserve CQLF existence. The P found is mapped back,
    *verified* in the original coordinates (A_iᵀP + PA_i must be negative definite by more
    than its rounding error), then multiplied by the smallest factor that meets P >= I and
    A_iᵀP + PA_i <= −Q exactly. A positive answer is therefore checked independently of the
    solver; a negative one (``"infeasible"``) rests on the solver's infeasibility
    certificate, which near the boundary of feasibility is only as good as its tolerances.
    """
    A = _matrix_stack("matrices", matrices)
    m, n = A.shape[0], A.shape[1]
    if Q is None:
        margin = _positive_number("margin", margin)
        Q = margin * np.eye(n)
    else:
        Q = _spd("Q", Q, n)

    def refuted(status: str, statement: str) -> CQLFResult:
        return CQLFResult(False, None, None, None, status, None, m, n, statement)

    for i in range(m):
        worst = float(np.max(np.linalg.eigvals(A[i]).real))
        if worst >= 0:
            return refuted("vertex_not_hurwitz", f"vertex {i} is not Hurwitz (an eigenvalue with "
                           f"real part {worst:.6g}): no Lyapunov function exists even for that "
                           "frozen matrix, let alone a common one")
    mean = A.mean(axis=0)
    worst = float(np.max(np.linalg.eigvals(mean).real))
    if worst >= 0:
        return refuted("mean_not_hurwitz", "the mean of the vertices, a member of their convex "
                       f"hull, is not Hurwitz (real part {worst:.6g}): no common quadratic Lyapunov "
                       "function exists; frozen stability of the vertices alone is not a proof")

    cp = _cvxpy()
    solver_name = _solver(cp, solver)
    R = _preconditioner(mean)
    R_inv = np.linalg.inv(R)
    scaled = np.einsum("ij,mjk,kl->mil", R, A, R_inv)
    scaled = scaled / max(float(np.max(np.linalg.norm(scaled, ord=2, axis=(1, 2)))), _EPS)

    identity = np.eye(n)
    Pz = cp.Variable((n, n), symmetric=True)
    constraints = [Pz >> identity]
    for Ai in scaled:
        lhs = Ai.T @ Pz + Pz @ Ai
        # Any fixed right-hand side −δI works (homogeneity); δ = 1 keeps the strict margin
        # far above the solver's tolerance in these normalized coordinates.
        constraints.append(0.5 * (lhs + lhs.T) << -identity)
    problem = cp.Problem(cp.Minimize(0), constraints)
    try:
        problem.solve(solver=solver_name)
    except cp.error.SolverError as error:
        return CQLFResult(False, None, None, None, "solver_error", solver_name, m, n,
                          f"the solver {solver_name} failed ({error}): inconclusive, neither "
                          "certified nor refuted")
    status = str(problem.status)
    if status.startswith("infeasible"):
        accuracy = "" if status == "infeasible" else " (to reduced accuracy)"
        return CQLFResult(False, None, None, None, status, solver_name, m, n,
                          "no common quadratic Lyapunov function exists for these vertices "
                          f"(infeasible LMI{accuracy}): frozen stability alone is not a proof")
    P0 = None if Pz.value is None else R.T @ (0.5 * (Pz.value + Pz.value.T)) @ R
    verified = P0 is not None and status.startswith("optimal") and _verified(A, P0)
    if not verified:
        return CQLFResult(False, None, None, None, status, solver_name, m, n,
                          f"the solver returned '{status}' without a P that verifies in floating "
                          "point: inconclusive, neither certified nor refuted")

    M0 = np.einsum("mji,jk->mik", A, P0) + P0 @ A          # A_iᵀP0 + P0A_i
    M0 = 0.5 * (M0 + np.swapaxes(M0, 1, 2))
    # the smallest c with c·P0 >= I and c·M0_i <= −Q: generalized eigenvalues of (Q, −M0_i)
    scale = 1.0 / float(np.linalg.eigvalsh(P0)[0])
    for Mi in M0:
        scale = max(scale, float(linalg.eigh(Q, -Mi, eigvals_only=True)[-1]))
    P = scale * (1.0 + 1e-9) * P0                          # a hair above, to absorb rounding
    P = 0.5 * (P + P.T)
    M = np.einsum("mji,jk->mik", A, P) + P @ A
    M = 0.5 * (M + np.swapaxes(M, 1, 2))
    worst_eigenvalue = max(float(np.linalg.eigvalsh(Mi + Q)[-1]) for Mi in M)
    decay = 0.5 * min(float(linalg.eigh(-Mi, P, eigvals_only=True)[0]) for Mi in M)
    P.setflags(write=False)
    return CQLFResult(True, P, worst_eigenvalue, decay, status, solver_name, m, n,
                      "a common P certifies exponential stability of x' = A(θ(t))x for every "
                      f"switching/variation within the convex hull of the {m} vertices")


def _verified(A: np.ndarray, P: np.ndarray) -> bool:
    """P > 0 and A_iᵀP + PA_i < 0, each by more than the rounding error of forming it."""
    n = P.shape[0]
    p_norm = float(np.linalg.norm(P, 2))
    eigenvalues = np.linalg.eigvalsh(P)
    if not eigenvalues[0] > 64 * n * _EPS * p_norm:
        return False
    for Ai in A:
        Mi = Ai.T @ P + P @ Ai
        Mi = 0.5 * (Mi + Mi.T)
        rounding = 64 * n * _EPS * float(np.linalg.norm(Ai, 2)) * p_norm
        if not float(np.linalg.eigvalsh(Mi)[-1]) < -rounding:
            return False
    return True


def _preconditioner(mean: np.ndarray) -> np.ndarray:
    """R with RᵀR = X, ĀᵀX + XĀ = −I: in z = Rx the mean matrix has the Lyapunov function zᵀz."""
    X = linalg.solve_continuous_lyapunov(mean.T, -np.eye(mean.shape[0]))
    X = 0.5 * (X + X.T)
    try:
        return linalg.cholesky(X / float(np.linalg.norm(X, 2)))
    except linalg.LinAlgError:  # X too ill-conditioned for Cholesky: plain coordinates
        return np.eye(mean.shape[0])


def _cvxpy():
    try:
        import cvxpy
    except ImportError:  # pragma: no cover - cvxpy is a dependency
        raise ImportError("common_lyapunov needs cvxpy; install it with pip install cvxpy") from None
    return cvxpy


def _solver(cp, solver) -> str:
    installed = [name for name in cp.installed_solvers() if name in _SDP_SOLVERS]
    if solver is None:
        for name in ("CLARABEL", "SCS"):
            if name in installed:
                return name
        raise invalid_value("solver", "an SDP solver installed with cvxpy (CLARABEL or SCS)",
                            cp.installed_solvers())
    if not isinstance(solver, str):
        raise invalid_type("solver", "a cvxpy solver name", solver)
    if solver.upper() not in installed:
        raise invalid_value("solver", f"an installed SDP solver among {installed}", solver)
    return solver.upper()


# =========================================================================================
# closed-loop matrices of a loop
# =========================================================================================
def closed_loop_matrices(loop: AdaptiveLoop, vertices, *, true: bool = True,
                         realization: str = "companion") -> np.ndarray:
    r"""The frozen closed-loop state matrices A(θ̄) of a loop, one per row of ``vertices``.

    The frozen controller C(θ̄) (``loop.frozen_controller``) closes the loop broken at the
    plant input in negative feedback; r, disturbances and noise are set to zero, and the
    reference model, which nothing feeds back from, is left out.

    With ``true=False`` (the nominal loop the law was designed for) and
    ``realization="states"`` the matrices are in the plant coordinates x:

    .. math::

        A(\bar\theta) = A + B\Lambda\left(\theta^{*\mathsf T} J_\phi - \bar K_{\mathrm{eff}}\right)
        \quad\text{(state feedback)},\qquad
        A(\bar\theta) = A + B\Lambda\,\theta^{*\mathsf T} J_\phi + B\Lambda\,\bar k_y C
        \quad\text{(output feedback)},

    with J_φ = ∂φ/∂x(0) (``plant.regressor.jacobian_at_zero``) and
    K̄_eff = K̄ + Θ̄ᵀ∂φ_c/∂x(0); with ``"companion"`` the nominal loop's characteristic
    polynomial is put in the companion form described below.

    ``true=True`` includes the actuator and sensor dynamics (a transport delay is refused:
    its state is infinite-dimensional; so is a sampled controller, whose ZOH the frozen loop
    carries as the delay T_s/2). Two realizations, both in coordinates that do not
    depend on θ̄ — which is what a statement about x' = A(θ(t))x needs, since CQLF existence
    and the slow-variation bound are invariant only under a *common* change of coordinates:

    * ``"companion"``: the controllable canonical form (scipy.signal.tf2ss's convention, the
      negated monic coefficients in the first row) of the closed-loop characteristic
      polynomial D(s) + N(s), where L(s; θ̄) = N/D is ``loop.frozen_loop(θ̄)``. It is a valid
      common coordinate system because the gain enters D + N affinely (D is fixed, N is
      linear in the gain) and because, with (A_o, b) the open loop from the plant input, the
      controllable canonical transformation T of (A_o, b) does not depend on θ̄:
      T⁻¹(A_o − bG(θ̄)c)T = comp(D + N(θ̄)). That needs (A_o, b) controllable, which is
      checked (PBH test); an uncontrollable loop is refused here — use ``"states"``.
    * ``"states"``: the simulator's own state coordinates [x, actuator states, sensor states]
      (first-order lag z' = (in − z)/τ, second-order mode [z, z'], a state-space block as
      given), A(θ̄) = A_o − b·G(θ̄)·c_m with c_m the measured signal (x, or the sensor output).

    The CQLF outcome is the same in both (a common similarity relates them); the
    slow-variation bound is not, since its Q = I is placed in different coordinates.

    Parameters
    ----------
    loop : AdaptiveLoop
    vertices : array_like, shape (m, q) or (q,)
        Frozen parameter vectors θ̄ (rows), q = ``loop.parameter_count``.
    true : bool
        Include the unmodeled dynamics (default) or not.
    realization : {"companion", "states"}

    Returns
    -------
    ndarray, shape (m, N, N), or (N, N) for a single θ̄
    """
    _require_loop(loop)
    if not isinstance(true, bool):
        raise invalid_type("true", "a bool", true)
    if realization not in _REALIZATIONS:
        raise invalid_value("realization", " or ".join(repr(r) for r in _REALIZATIONS), realization)
    theta = numeric_array("vertices", vertices)
    single = theta.ndim == 1
    theta = np.atleast_2d(theta)
    q = loop.parameter_count
    if theta.ndim != 2 or theta.shape[1] != q or theta.shape[0] == 0:
        raise invalid_value("vertices", f"rows of {q} parameters ({', '.join(loop.parameter_names)})",
                            f"shape {theta.shape}")
    if true and loop.unmodeled_delay_s > 0:
        raise invalid_value("loop", f"no {_delay_origin(loop)} when true=True (a delay has an "
                            "infinite-dimensional state: no finite closed-loop matrix exists; use "
                            "true=False or a Padé model of the delay as StateSpaceDynamics)",
                            f"a delay of {loop.unmodeled_delay_s:g} s")
    A_o, b, c_m = _open_loop(loop, true)
    if realization == "states":
        gains = np.atleast_2d(np.asarray(loop.frozen_controller(theta), dtype=float))
        gains = gains.reshape(theta.shape[0], c_m.shape[0])
        out = A_o[None] - np.einsum("i,mp,pj->mij", b.ravel(), gains, c_m)
    else:
        _require_controllable(A_o, b)
        num, den = loop.frozen_loop(theta, true=true).stacked()
        characteristic = den + num
        if characteristic.shape[1] - 1 != A_o.shape[0]:  # pragma: no cover - orders agree by construction
            raise invalid_value("loop", f"a characteristic polynomial of order {A_o.shape[0]}",
                                characteristic.shape[1] - 1)
        out = np.array([_companion(row) for row in characteristic])
    return out[0] if single else out


def _delay_origin(loop) -> str:
    """What the loop's unmodeled delay is: transport delays and/or a sampled controller's ZOH."""
    parts = []
    transport = loop.actuator.delay_s + loop.sensor.delay_s
    if transport > 0:
        parts.append("transport delay" if loop.sample_period_s is None
                     else f"transport delay ({transport:g} s)")
    if loop.sample_period_s is not None:
        parts.append(f"delay from the zero-order hold of the sampled controller (T_s = "
                     f"{loop.sample_period_s:g} s, ZOH ≈ delay T_s/2 = {loop.sampling_delay_s:g} s)")
    return " and no ".join(parts)


def _companion(coefficients: np.ndarray) -> np.ndarray:
    """Controllable canonical (tf2ss) companion matrix of a polynomial, highest power first."""
    lead = coefficients[0]
    if lead == 0:
        raise invalid_value("loop", "a well-posed loop (1 + L(∞) ≠ 0)", "1 + L(∞) = 0")
    c = coefficients / lead
    n = c.size - 1
    A = np.zeros((n, n))
    A[0, :] = -c[1:]
    A[1:, :-1] = np.eye(n - 1)
    return A


def _open_loop(loop: AdaptiveLoop, true: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_o, b, c_m) from the controller output u to the measured signal, states [x, z_a, z_s]."""
    plant = loop.plant
    n = plant.order
    J = plant.regressor.jacobian_at_zero(n)
    BL = plant.B * plant.input_effectiveness
    A_eff = plant.A + BL @ (np.asarray(plant.theta_star, dtype=float) @ J).reshape(1, -1)
    state = loop.controller.kind == "state"
    if not true:
        return A_eff, BL, (np.eye(n) if state else np.asarray(plant.C))
    Aa, Ba, Ca, Da = _chain_realization(loop.actuator.dynamics)
    As, Bs, Cs, Ds = _chain_realization(loop.sensor.dynamics)
    na, ns = Aa.shape[0], As.shape[0]
    size = n + na + ns
    A_o = np.zeros((size, size))
    A_o[:n, :n] = A_eff
    A_o[:n, n:n + na] = BL @ Ca
    A_o[n:n + na, n:n + na] = Aa
    A_o[n + na:, :n] = Bs @ plant.C
    A_o[n + na:, n + na:] = As
    b = np.vstack([BL * Da, Ba, np.zeros((ns, 1))])
    if state:
        c_m = np.hstack([np.eye(n), np.zeros((n, na + ns))])
    else:
        c_m = np.hstack([Ds * plant.C, np.zeros((1, na)), Cs])
    return A_o, b, c_m


def _chain_realization(elements) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(A, B, C, D) of a series of rational elements, states in chain order (as simulate)."""
    A, B, C, D = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 1.0
    for element in elements:
        if isinstance(element, TransportDelay):
            continue
        if isinstance(element, FirstOrderLag):
            Ae, Be, Ce, De = (np.array([[-1.0 / element.tau]]), np.array([[1.0 / element.tau]]),
                              np.array([[1.0]]), 0.0)
        elif isinstance(element, SecondOrderMode):
            w2 = element.wn ** 2
            Ae = np.array([[0.0, 1.0], [-w2, -2.0 * element.zeta * element.wn]])
            Be, Ce, De = np.array([[0.0], [w2]]), np.array([[1.0, 0.0]]), 0.0
        elif isinstance(element, StateSpaceDynamics):
            Ae, Be, Ce, De = (np.asarray(element.A), np.asarray(element.B),
                              np.asarray(element.C), float(element.D))
        else:  # pragma: no cover - the chain validates its elements
            raise invalid_type("dynamics", "raclab dynamics elements", element)
        k, ke = A.shape[0], Ae.shape[0]
        A_new = np.zeros((k + ke, k + ke))
        A_new[:k, :k] = A
        A_new[k:, :k] = Be @ C
        A_new[k:, k:] = Ae
        A, B, C, D = A_new, np.vstack([B, Be * D]), np.hstack([De * C, Ce]), De * D
    return A, B, C, D


def _require_controllable(A: np.ndarray, b: np.ndarray) -> None:
    """PBH test: rank [A − λI, b] = N at every eigenvalue λ of A."""
    N = A.shape[0]
    scale = max(float(np.linalg.norm(np.hstack([A, b]), 2)), 1.0)
    for lam in np.linalg.eigvals(A):
        block = np.hstack([A - lam * np.eye(N), b.astype(complex)])
        smallest = float(np.linalg.svd(block, compute_uv=False)[-1])
        if smallest <= 1e-9 * scale:
            raise invalid_value("realization", "'states' for this loop: its open loop from the "
                                "plant input is not controllable (mode "
                                f"{complex(lam):.6g}), so the companion form of D + N is not a "
                                "common change of coordinates of the loop", "'companion'")


def _require_loop(loop) -> None:
    if not isinstance(loop, AdaptiveLoop):
        raise invalid_type("loop", "a raclab AdaptiveLoop", loop)


# =========================================================================================
# affine family and the frozen Lyapunov function
# =========================================================================================
@dataclass(frozen=True, eq=False)
class AffineFamily:
    r"""A(θ) = A0 + Σ_i θ_i A_i: the closed-loop matrices as a function of the frozen θ̄.

    Parameters
    ----------
    A0 : array_like, shape (N, N)
    terms : array_like, shape (p, N, N)
        A_i = ∂A/∂θ_i (constant: the family is affine).
    parameter_names : sequence of str, optional
    """

    A0: np.ndarray
    terms: np.ndarray
    parameter_names: tuple[str, ...] = ()

    def __post_init__(self):
        A0 = numeric_array("A0", self.A0)
        if A0.ndim == 0:
            A0 = A0.reshape(1, 1)
        if A0.ndim != 2 or A0.shape[0] != A0.shape[1] or A0.shape[0] == 0:
            raise invalid_value("A0", "a square matrix", f"shape {A0.shape}")
        N = A0.shape[0]
        terms = numeric_array("terms", self.terms)
        if N == 1 and terms.ndim < 3:
            terms = terms.reshape(-1, 1, 1)     # one scalar per parameter
        elif terms.ndim == 2 and terms.shape == (N, N):
            terms = terms[None]                 # a single parameter
        if terms.ndim != 3 or terms.shape[1:] != (N, N) or terms.shape[0] == 0:
            raise invalid_value("terms", f"p >= 1 matrices of shape ({N}, {N}): an array (p, {N}, {N})",
                                f"shape {terms.shape}")
        names = tuple(self.parameter_names) or tuple(f"theta[{i}]" for i in range(terms.shape[0]))
        if len(names) != terms.shape[0] or not all(isinstance(s, str) for s in names):
            raise invalid_value("parameter_names", f"{terms.shape[0]} names", self.parameter_names)
        A0.setflags(write=False)
        terms.setflags(write=False)
        object.__setattr__(self, "A0", A0)
        object.__setattr__(self, "terms", terms)
        object.__setattr__(self, "parameter_names", names)

    @property
    def order(self) -> int:
        return self.A0.shape[0]

    @property
    def parameter_count(self) -> int:
        return self.terms.shape[0]

    @property
    def active(self) -> tuple[int, ...]:
        """Indices of the parameters that move A (a zero term leaves it unchanged)."""
        return tuple(i for i in range(self.parameter_count) if np.any(self.terms[i]))

    def __call__(self, theta) -> np.ndarray:
        """A(θ) for one θ (shape (p,)) or a stack (..., p) → (..., N, N)."""
        theta = numeric_array("theta", theta)
        if theta.ndim == 0 and self.parameter_count == 1:
            theta = theta.reshape(1)
        if theta.ndim == 0 or theta.shape[-1] != self.parameter_count:
            raise invalid_value("theta", f"{self.parameter_count} parameters (last axis)",
                                f"shape {theta.shape}")
        return self.A0 + np.tensordot(theta, self.terms, axes=(-1, 0))

    def corners(self, lower, upper) -> np.ndarray:
        """A at the corners of the box [lower, upper] over the active parameters (2^a of them).

        Since A is affine in θ, the convex hull of these matrices contains A(θ) for every θ
        in the box, so a CQLF for them certifies the whole box. Inactive parameters sit at
        ``lower`` (they do not change A).
        """
        lower, upper = _box(lower, upper, self.parameter_count)
        active = self.active
        rows = []
        for bits in range(2 ** len(active)):
            theta = lower.copy()
            for j, i in enumerate(active):
                if bits >> j & 1:
                    theta[i] = upper[i]
            rows.append(theta)
        return self(np.array(rows))

    @classmethod
    def from_loop(cls, loop: AdaptiveLoop, *, true: bool = True,
                  realization: str = "companion") -> "AffineFamily":
        """The family of ``closed_loop_matrices(loop, θ̄, true=..., realization=...)``.

        A_0 = A(0) and A_i = A(e_i) − A(0), exact because the frozen controller is linear in
        θ̄ (checked at one more point).
        """
        _require_loop(loop)
        q = loop.parameter_count
        points = np.vstack([np.zeros(q), np.eye(q), np.full(q, 2.0)])
        A = closed_loop_matrices(loop, points, true=true, realization=realization)
        family = cls(A[0], A[1:q + 1] - A[0], tuple(loop.parameter_names))
        predicted = family(np.full(q, 2.0))
        if np.max(np.abs(predicted - A[-1])) > 1e-9 * (1.0 + float(np.max(np.abs(A)))):
            raise invalid_value("loop", "a closed loop affine in θ̄", "a non-affine dependence")
        return family


@dataclass(frozen=True, eq=False)
class FrozenLyapunov:
    r"""P(θ) with A(θ)ᵀP + PA(θ) = −Q, and ∂P/∂θ_i for every parameter.

    Attributes
    ----------
    theta : ndarray (p,)
    P : ndarray (N, N)
    derivatives : ndarray (p, N, N)
        ∂P/∂θ_i, the exact solution of the differentiated Lyapunov equation
        A(θ)ᵀP_i + P_iA(θ) = −(A_iᵀP + PA_i).
    """

    theta: np.ndarray
    P: np.ndarray
    derivatives: np.ndarray

    def to_dict(self) -> dict:
        return {"theta": self.theta.tolist(), "P": self.P.tolist(),
                "derivatives": self.derivatives.tolist()}


def frozen_lyapunov(family: AffineFamily, theta, *, Q=None) -> FrozenLyapunov:
    r"""The frozen Lyapunov matrix P(θ) and its exact parameter derivatives.

    .. math::

        A(\theta)^{\mathsf T}P + PA(\theta) = -Q, \qquad
        A(\theta)^{\mathsf T}\frac{\partial P}{\partial\theta_i}
        + \frac{\partial P}{\partial\theta_i}A(\theta)
        = -\left(A_i^{\mathsf T}P + PA_i\right),

    the second obtained by differentiating the first (Q constant, A_i = ∂A/∂θ_i); it has a
    unique solution because A(θ) is Hurwitz. No finite difference is involved.

    Raises
    ------
    InvalidValueError
        When A(θ) is not Hurwitz (then P does not exist), or on a malformed θ or Q.
    """
    if not isinstance(family, AffineFamily):
        raise invalid_type("family", "a raclab AffineFamily", family)
    theta = numeric_array("theta", theta)
    if theta.ndim == 0:
        theta = theta.reshape(1)
    if theta.shape != (family.parameter_count,):
        raise invalid_value("theta", f"{family.parameter_count} parameters", f"shape {theta.shape}")
    Q = np.eye(family.order) if Q is None else _spd("Q", Q, family.order)
    result = _frozen_lyapunov(family, theta, Q, range(family.parameter_count))
    if result is None:
        worst = float(np.max(np.linalg.eigvals(family(theta)).real))
        raise invalid_value("theta", "a parameter where A(θ) is Hurwitz (P exists only there)",
                            f"θ = {theta.tolist()} with an eigenvalue of real part {worst:.6g}")
    P, derivatives = result
    P.setflags(write=False)
    derivatives.setflags(write=False)
    theta = theta.copy()
    theta.setflags(write=False)
    return FrozenLyapunov(theta, P, derivatives)


def _frozen_lyapunov(family, theta, Q, indices):
    """(P, ∂P/∂θ for ``indices``, zeros elsewhere), or None where A(θ) is not Hurwitz."""
    A = family(theta)
    if not float(np.max(np.linalg.eigvals(A).real)) < 0:
        return None
    P = linalg.solve_continuous_lyapunov(A.T, -Q)
    P = 0.5 * (P + P.T)
    derivatives = np.zeros_like(family.terms)
    for i in indices:
        Ai = family.terms[i]
        D = linalg.solve_continuous_lyapunov(A.T, -(Ai.T @ P + P @ Ai))
        derivatives[i] = 0.5 * (D + D.T)
    return P, derivatives


# =========================================================================================
# slow variation
# =========================================================================================
@dataclass(frozen=True)
class SlowVariationCheck:
    r"""The slow-variation rate bound over Ω and its comparison with a simulated ‖θ̂'‖.

    Attributes
    ----------
    allowed_rate : float
        ρ* = λmin(Q)/sup_Ω g(θ): x' = A(θ(t))x is exponentially stable for every θ(t) ∈ Ω
        with ‖θ'(t)‖ <= ρ < ρ* (0 when some A(θ) is not Hurwitz; inf when A does not move).
    rate_norm : str
        The norm of ‖θ'‖: ``"2"`` (g = (Σ‖∂P/∂θ_i‖²)^½) or ``"inf"`` (g = Σ‖∂P/∂θ_i‖).
    derivative_norm_sup : tuple of float
        sup_Ω ‖∂P/∂θ_i‖₂ for each parameter (0 for one that does not move A).
    worst_theta : tuple of float or None
        Where sup g was found.
    lambda_min_P, lambda_max_P : float
        c1 = inf_Ω λmin(P), c2 = sup_Ω λmax(P) (over the grid).
    hurwitz : bool
        Every A(θ) examined is Hurwitz.
    grid_points : int
    lower, upper : tuple of float
        The box Ω.
    simulated_max_rate : float or None
        max_t ‖θ̂'(t)‖₂ (``SimResult.metrics["parameter_rate_max"]``) of every parameter.
    trajectory_in_box : bool or None
        The parameters that move A stayed in Ω along the recorded trace (the theorem
        needs it).
    satisfied : bool or None
        ``trajectory_in_box`` and simulated_max_rate < allowed_rate.
    decay_rate : float or None
        When satisfied: the guaranteed rate (λmin(Q) − ρ_sim·sup g)/(2c2) of ‖x(t)‖.
    statement : str
    """

    allowed_rate: float
    rate_norm: str
    derivative_norm_sup: tuple
    worst_theta: tuple | None
    lambda_min_P: float
    lambda_max_P: float
    hurwitz: bool
    grid_points: int
    lower: tuple
    upper: tuple
    simulated_max_rate: float | None
    trajectory_in_box: bool | None
    satisfied: bool | None
    decay_rate: float | None
    statement: str

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def slow_variation_bound(system, lower=None, upper=None, *, Q=None, norm: str = "2",
                         points_per_axis: int = 41, result: SimResult | None = None,
                         index: int = 0, true: bool = True,
                         realization: str = "companion") -> SlowVariationCheck:
    r"""Largest parameter rate for which the frozen Lyapunov function still decreases.

    The argument is the frozen-Lyapunov-function theorem for slowly varying linear systems
    (Desoer, "Slowly varying system ẋ = A(t)x", IEEE TAC 14(6), 1969; in Lyapunov form
    Khalil, *Nonlinear Systems*, 3rd ed., sec. 9.6 "Slowly varying systems"). Let A(θ) be
    Hurwitz on the compact box Ω, P(θ) solve A(θ)ᵀP + PA(θ) = −Q, and
    c1 I <= P(θ) <= c2 I on Ω. Along x' = A(θ(t))x with θ(t) ∈ Ω and V = xᵀP(θ(t))x,

    .. math::

        \dot V = -x^{\mathsf T}Qx + \sum_i \dot\theta_i\, x^{\mathsf T}\frac{\partial P}
        {\partial\theta_i}x
        \le -\Bigl(\lambda_{\min}(Q) - \sum_i \Bigl\|\frac{\partial P}{\partial\theta_i}\Bigr\|
        |\dot\theta_i|\Bigr)\|x\|^2
        \le -\bigl(\lambda_{\min}(Q) - g(\theta)\,\|\dot\theta\|\bigr)\|x\|^2,

    with g = (Σ_i‖∂P/∂θ_i‖²)^½ for the 2-norm of θ' (Cauchy–Schwarz) or g = Σ_i‖∂P/∂θ_i‖
    for its ∞-norm. Hence ‖θ'(t)‖ <= ρ < ρ* = λmin(Q)/sup_Ω g gives
    V̇ <= −(λmin(Q) − ρ sup g)/c2 · V and

    .. math::

        \|x(t)\| \le \sqrt{c_2/c_1}\; e^{-(\lambda_{\min}(Q) - \rho \sup g)\,t/(2c_2)}\|x(0)\|.

    ∂P/∂θ_i is exact (``frozen_lyapunov``). The sup over Ω is taken on a grid of
    ``points_per_axis`` values per parameter that moves A (corners included) and refined by a
    bounded local search from the worst grid point: an estimate of the supremum, as every
    frozen-set figure in raclab is. The bound depends on the coordinates of A and on Q
    (the same loop gives different ρ* in ``"companion"`` and ``"states"`` realizations);
    every such choice is a valid sufficient condition. A failed check is no proof of
    instability.

    With a ``result`` the bound is compared with the simulated max_t ‖θ̂'‖₂, which covers all
    parameters (those that do not move A only make the comparison conservative) and is
    taken before the box projection clips θ̂ (so it is >= the true rate). For the ∞-norm
    bound the 2-norm rate is used, an upper bound of the ∞-norm. The adaptive loop is
    x' = A(θ̂(t))x driven by r and d once θ̂(t) is regarded as a given signal: exponential
    stability of this homogeneous part gives bounded states for bounded inputs (before
    saturation, which the matrices do not model).

    Parameters
    ----------
    system : AffineFamily or AdaptiveLoop
        A loop becomes ``AffineFamily.from_loop(loop, true=true, realization=realization)``.
    lower, upper : array_like, optional
        The box Ω (one bound, or one per parameter); for a loop, its law's ``BoxProjection``
        by default.
    Q : array_like, optional
        Of the frozen Lyapunov equation; I by default.
    norm : {"2", "inf"}
    points_per_axis : int
        Grid values per moving parameter (>= 2).
    result : SimResult, optional
        A simulation of the loop, scenario ``index``.
    true, realization
        For a loop only; see ``closed_loop_matrices``.

    Returns
    -------
    SlowVariationCheck
    """
    if isinstance(system, AdaptiveLoop):
        family = AffineFamily.from_loop(system, true=true, realization=realization)
        if lower is None and upper is None:
            lower, upper = _loop_box(system)
    elif isinstance(system, AffineFamily):
        if true is not True or realization != "companion":
            raise invalid_value("true/realization", "their defaults for an AffineFamily (they "
                                "choose how a loop becomes a family)", (true, realization))
        family = system
    else:
        raise invalid_type("system", "a raclab AffineFamily or AdaptiveLoop", system)
    if lower is None or upper is None:
        raise invalid_value("lower/upper", "the box Ω of the parameters (both bounds)", (lower, upper))
    p = family.parameter_count
    lower, upper = _box(lower, upper, p)
    if norm not in ("2", "inf"):
        raise invalid_value("norm", "'2' or 'inf'", norm)
    points_per_axis = integer("points_per_axis", points_per_axis, 2, "an integer >= 2")
    Q = np.eye(family.order) if Q is None else _spd("Q", Q, family.order)
    lambda_min_Q = float(np.linalg.eigvalsh(Q)[0])
    active = family.active
    for i in active:
        if not (math.isfinite(lower[i]) and math.isfinite(upper[i])):
            raise invalid_value("lower/upper", f"finite bounds for {family.parameter_names[i]}, "
                                "which moves A", (lower[i], upper[i]))

    axes = [np.unique(np.linspace(lower[i], upper[i], points_per_axis)) for i in active]
    count = int(np.prod([axis.size for axis in axes])) if axes else 1
    if count > _MAX_GRID_POINTS:
        raise invalid_value("points_per_axis", f"a grid of at most {_MAX_GRID_POINTS} points over "
                            f"the {len(active)} moving parameters", f"{count} points")

    def combine(norms: np.ndarray) -> float:
        return float(np.sqrt(np.sum(norms ** 2)) if norm == "2" else np.sum(norms))

    def derivative_norms(theta):
        frozen = _frozen_lyapunov(family, theta, Q, active)
        if frozen is None:
            return None
        P, derivatives = frozen
        norms = np.array([float(np.max(np.abs(np.linalg.eigvalsh(D)))) for D in derivatives])
        return P, norms

    def g_at(theta) -> float:
        frozen = derivative_norms(theta)
        return math.inf if frozen is None else combine(frozen[1])   # no P: no rate at all

    grid = grid_points(np.where(np.isfinite(lower), lower, 0.0), active, axes)
    sup_each = np.zeros(p)
    sup_g, worst, worst_row, c1, c2 = 0.0, None, 0, math.inf, 0.0
    unstable_at = None
    for row, theta in enumerate(grid):
        frozen = derivative_norms(theta)
        if frozen is None:
            unstable_at = theta
            break
        P, norms = frozen
        eigenvalues = np.linalg.eigvalsh(P)
        c1, c2 = min(c1, float(eigenvalues[0])), max(c2, float(eigenvalues[-1]))
        sup_each = np.maximum(sup_each, norms)
        g = combine(norms)
        if worst is None or g > sup_g:
            sup_g, worst, worst_row = g, theta, row
    if unstable_at is None and active:
        sup_g, worst = refine_maximum(g_at, worst, sup_g, active, axes, worst_row)
    lower_t, upper_t = tuple(lower.tolist()), tuple(upper.tolist())

    simulated = inside = None
    if result is not None:
        simulated, inside = _simulated_rate(result, index, p, lower, upper, active)

    if unstable_at is not None:
        eig = float(np.max(np.linalg.eigvals(family(unstable_at)).real))
        return SlowVariationCheck(
            0.0, norm, tuple(sup_each.tolist()), tuple(unstable_at.tolist()), math.nan,
            math.nan, False, count, lower_t, upper_t, simulated, inside,
            None if simulated is None else False, None,
            f"A(θ) is not Hurwitz at θ = {unstable_at.tolist()} (real part {eig:.6g}): no frozen "
            "Lyapunov function exists there, so no parameter rate is allowed")

    allowed = lambda_min_Q / sup_g if sup_g > 0 else math.inf
    label = "‖θ'‖₂" if norm == "2" else "‖θ'‖∞"
    satisfied = decay = None
    if simulated is None:
        statement = (f"x' = A(θ(t))x is exponentially stable for every θ(t) in Ω with {label} < "
                     f"{allowed:.6g} (frozen Lyapunov function, slow-variation argument)")
    else:
        satisfied = bool(inside and simulated < allowed)
        if satisfied:
            decay = (lambda_min_Q - simulated * sup_g) / (2.0 * c2)
            statement = (f"the simulated max ‖θ̂'‖₂ = {simulated:.6g} is below the allowed "
                         f"{allowed:.6g} and θ̂ stayed in Ω: x' = A(θ̂(t))x is exponentially "
                         f"stable along this run (‖x‖ decays at >= {decay:.6g}/s)")
        elif not inside:
            statement = ("θ̂ left the box Ω along the run: the slow-variation argument over Ω "
                         "does not apply")
        else:
            statement = (f"the simulated max ‖θ̂'‖₂ = {simulated:.6g} exceeds the allowed "
                         f"{allowed:.6g}: the sufficient slow-variation condition fails (which "
                         "is no proof of instability)")
    return SlowVariationCheck(
        allowed, norm, tuple(sup_each.tolist()),
        None if worst is None else tuple(np.asarray(worst).tolist()), c1, c2, True, count,
        lower_t, upper_t, simulated, inside, satisfied, decay, statement)


def _simulated_rate(result, index, p, lower, upper, active):
    """(max ‖θ̂'‖₂ of the run, whether the parameters that move A stayed in the box)."""
    _require_result(result, index)
    if result.theta_hat.shape[2] != p:
        raise invalid_value("result", f"a simulation with {p} parameters (the family's)",
                            f"{result.theta_hat.shape[2]} parameters")
    theta = result.theta_hat[index]
    theta = theta[np.all(np.isfinite(theta), axis=1)][:, list(active)]
    lo, hi = lower[list(active)], upper[list(active)]
    slack = 1e-12 * np.maximum(1.0, np.abs(lo))   # the recorded θ̂ is the clipped value
    inside = bool(np.all(theta >= lo - slack) and np.all(theta <= hi + slack))
    return float(result.metrics["parameter_rate_max"][index]), inside


def _loop_box(loop: AdaptiveLoop):
    box = loop.law.modification(BoxProjection)
    if box is None:
        raise invalid_value("lower/upper", "the box Ω (the loop's law has no BoxProjection to "
                            "take it from)", None)
    return box.bounds(loop.parameter_count)


# =========================================================================================
# parameter-rate bound and bandwidth separation (spec section 8)
# =========================================================================================
@dataclass(frozen=True)
class ParameterRateBound:
    r"""The spec's rate bound ‖θ̂'‖ <= ‖Γ‖‖ω‖|ε| along a run, against the simulated rate.

    Attributes
    ----------
    gamma_norm : float
        ‖Γ‖₂.
    gradient_bound_max : float
        max_t ‖Γ‖‖ω(t)‖|ε(t)| (spec section 8, the plain gradient law).
    rate_bound_max : float
        max_t of the same plus the modification terms the law adds: σ‖θ̂‖ (leakage), and
        (σ_Γ + σ_s(‖θ̂‖) + ν|ε|)‖Γ‖‖θ̂‖ (Γ-scaled σ, switching σ, e-modification). Dead zone,
        normalization, smooth projection and rate limit only shrink θ̂'.
    simulated_max_rate : float
        ``metrics["parameter_rate_max"]``: max over every step of ‖θ̂'‖₂.
    bound_holds : bool
        rate_bound_max >= simulated_max_rate (to rounding).
    every_step : bool
        The trace holds every step; if not, the bound is evaluated at the recorded instants
        only and can fall short of the max over all steps without contradiction.
    regressor_norm_max, error_max : float
        max_t ‖ω(t)‖ and max_t |ε(t)| used.
    regressor_exact : bool
        False for output feedback: the trace keeps |ε| but not the measured y, so
        |y_meas| = |y_m ± |ε|| is bounded by |y_m| + |ε| (exact up to the sign of ε).
    """

    gamma_norm: float
    gradient_bound_max: float
    rate_bound_max: float
    simulated_max_rate: float
    bound_holds: bool
    every_step: bool
    regressor_norm_max: float
    error_max: float
    regressor_exact: bool

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def parameter_rate_bound(loop: AdaptiveLoop, result: SimResult, *, index: int = 0) -> ParameterRateBound:
    r"""Evaluate ‖θ̂'‖ <= ‖Γ‖‖ω‖|ε| (spec section 8) along scenario ``index`` of a run.

    The regressor ω and the error ε are rebuilt from the recorded trace:

    * state feedback: ω = [−x, r, −φ(x)] (exact; φ the controller's regressor), and
      ε = x₁ − x_{m,1} (``error="output"``) or ε = (x − x_m)ᵀPB (``"lyapunov"``);
    * output feedback: ω = [r, y_meas] with |ε| from the trace and
      |y_meas| <= |y_m| + |ε| (y_m = C_m x_m), since the trace does not keep y_meas.

    For the plain gradient law with a scalar Γ = γI the bound is attained at every step
    (θ̂' = −γωε); modifications are added as described in :class:`ParameterRateBound`.
    Simulate with ``record_points`` at least the number of steps for a trace of every step.
    """
    _require_loop(loop)
    _require_result(result, index)
    q = loop.parameter_count
    if result.theta_hat.shape[2] != q:
        raise invalid_value("result", f"a simulation of this loop ({q} parameters)",
                            f"{result.theta_hat.shape[2]} parameters")
    theta = result.theta_hat[index]
    x, x_m, error_norm = result.x[index], result.x_m[index], result.error_norm[index]
    finite = (np.all(np.isfinite(theta), axis=1) & np.all(np.isfinite(x), axis=1)
              & np.all(np.isfinite(x_m), axis=1) & np.isfinite(error_norm))
    t, theta, x, x_m, error_norm = (result.t[finite], theta[finite], x[finite], x_m[finite],
                                    error_norm[finite])
    r = loop.reference.sample(t)
    if loop.controller.kind == "state":
        regressor = loop.controller.regressor
        phi_sq = (np.array([np.sum(regressor(row) ** 2) for row in x]) if regressor.terms
                  else np.zeros(t.size))
        omega_norm = np.sqrt(np.sum(x ** 2, axis=1) + r ** 2 + phi_sq)
        if loop.law.error == "lyapunov":
            eps = np.abs((x - x_m) @ loop.lyapunov_pb())
        else:
            eps = np.abs(x[:, 0] - x_m[:, 0])
        exact = True
    else:
        y_m = x_m @ np.asarray(loop.reference_model.C).ravel()
        eps = np.abs(error_norm)
        omega_norm = np.sqrt(r ** 2 + (np.abs(y_m) + eps) ** 2)
        exact = False
    gamma_norm = float(np.linalg.norm(loop.law.gamma_matrix(q), 2))
    gradient = gamma_norm * omega_norm * eps
    values = dict(zip(LAW_FIELDS, loop.law.compiled(q)[0]))
    theta_norm = np.linalg.norm(theta, axis=1)
    sigma = values["sigma"]
    leakage = 0.0 if values["sigma_gamma_scaled"] else sigma
    switching = np.zeros_like(theta_norm)
    if values["switching_sigma0"] > 0:
        M0, s0 = values["switching_M0"], values["switching_sigma0"]
        switching = np.where(theta_norm > 2 * M0, s0,
                             np.where(theta_norm > M0, s0 * (theta_norm / M0 - 1.0), 0.0))
    scaled = sigma * values["sigma_gamma_scaled"] + switching + values["e_mod_nu"] * eps
    bound = gradient + leakage * theta_norm + scaled * gamma_norm * theta_norm
    simulated = float(result.metrics["parameter_rate_max"][index])
    rate_bound_max = float(np.max(bound)) if bound.size else 0.0
    every_step = t.size < 2 or abs(float(result.t[1] - result.t[0]) - result.dt) <= 1e-9 * result.dt
    return ParameterRateBound(
        gamma_norm=gamma_norm,
        gradient_bound_max=float(np.max(gradient)) if gradient.size else 0.0,
        rate_bound_max=rate_bound_max, simulated_max_rate=simulated,
        # rounding: the bound and the kernel's rate are sums of the same terms in another order
        bound_holds=bool(rate_bound_max >= simulated * (1.0 - 1e-9)),
        every_step=bool(every_step),
        regressor_norm_max=float(np.max(omega_norm)) if omega_norm.size else 0.0,
        error_max=float(np.max(eps)) if eps.size else 0.0, regressor_exact=exact)


@dataclass(frozen=True)
class BandwidthSeparation:
    r"""ω_cmd ≪ ω_cl ≪ ω_unmodeled at one frozen θ̄ (spec section 8).

    Attributes
    ----------
    theta : tuple of float
    command_bandwidth_rad_s : float
        ω_cmd, the reference's highest frequency.
    closed_loop_bandwidth_rad_s : float
        ω_cl, where |T(jω)| first falls below |T(0)|/√2 (T = L/(1+L), the true frozen loop).
    unmodeled_bandwidth_rad_s : float
        ω_unmodeled: the smallest |pole| of the unmodeled dynamics, or 1/delay if smaller
        (inf when there are none).
    unmodeled_source : str
        ``"pole"``, ``"delay"`` or ``"none"``.
    command_ratio : float
        ω_cl/ω_cmd (inf for a constant command).
    unmodeled_ratio : float
        ω_unmodeled/ω_cl.
    dc_gain : float
        |T(0)|.
    closed_loop_stable : bool
        The frozen loop at θ̄ is stable (a bandwidth of an unstable loop means little).
    required_ratio : float or None
        The factor the caller lets "≪" mean; ``separated`` is None without it.
    separated : bool or None
        Both ratios >= required_ratio and the frozen loop stable.
    rate_bound : ParameterRateBound or None
        The spec's parameter-rate bound along a run, when one was given.
    """

    theta: tuple
    command_bandwidth_rad_s: float
    closed_loop_bandwidth_rad_s: float
    unmodeled_bandwidth_rad_s: float
    unmodeled_source: str
    command_ratio: float
    unmodeled_ratio: float
    dc_gain: float
    closed_loop_stable: bool
    required_ratio: float | None
    separated: bool | None
    rate_bound: ParameterRateBound | None = field(default=None)

    def to_dict(self) -> dict:
        out = dict(self.__dict__)
        out["rate_bound"] = None if self.rate_bound is None else self.rate_bound.to_dict()
        return out


def bandwidth_separation(loop: AdaptiveLoop, theta, *, reference_bandwidth_rad_s: float | None = None,
                         required_ratio: float | None = None, result: SimResult | None = None,
                         index: int = 0) -> BandwidthSeparation:
    r"""The three bandwidths of spec section 8 at the frozen θ̄, and their ratios.

    .. math::

        \omega_{\mathrm{cmd}} \ll \omega_{\mathrm{cl}} \ll \omega_{\mathrm{unmodeled}}

    * ω_cmd: for ``Sinusoids`` the largest frequency with a non-zero amplitude; 0 for a
      ``Constant`` or ``Step`` (constant after its switching instant); the largest over the
      terms of a ``Sum`` of those. Any other reference needs ``reference_bandwidth_rad_s``,
      which, when given, is used in every case.
    * ω_cl: ``closed_loop_bandwidth(loop.frozen_loop(θ̄))``.
    * ω_unmodeled: min |p| over the poles p of ``loop.unmodeled()``, and 1/τ for a total
      delay τ (the frequency where its phase lag reaches one radian), whichever is smaller.

    The spec calls the separation a design discipline, not a theorem: the ratios are
    reported, and a verdict (``separated``) only for a ``required_ratio`` the caller
    chooses. With ``result`` the spec's rate bound ‖θ̂'‖ <= ‖Γ‖‖ω‖|ε| is evaluated along
    that run (``parameter_rate_bound``).
    """
    _require_loop(loop)
    theta = numeric_array("theta", theta)
    q = loop.parameter_count
    if theta.shape != (q,):
        raise invalid_value("theta", f"{q} parameters ({', '.join(loop.parameter_names)})",
                            f"shape {theta.shape}")
    if reference_bandwidth_rad_s is not None:
        omega_cmd = _nonnegative_number("reference_bandwidth_rad_s", reference_bandwidth_rad_s)
    else:
        omega_cmd = _command_bandwidth(loop.reference)
    if required_ratio is not None:
        required_ratio = _positive_number("required_ratio", required_ratio)
    L = loop.frozen_loop(theta, true=True)
    omega_cl = closed_loop_bandwidth(L)
    num, den = L.stacked()
    dc_gain = abs(float(num[0, -1] / (den[0, -1] + num[0, -1])))
    stable = _frozen_stable(L)

    poles = loop.unmodeled().poles()
    omega_pole = float(np.min(np.abs(poles))) if poles.size else math.inf
    delay = loop.unmodeled_delay_s
    omega_delay = 1.0 / delay if delay > 0 else math.inf
    omega_unmodeled = min(omega_pole, omega_delay)
    source = "none" if not math.isfinite(omega_unmodeled) else (
        "delay" if omega_delay < omega_pole else "pole")
    command_ratio = omega_cl / omega_cmd if omega_cmd > 0 else math.inf
    unmodeled_ratio = omega_unmodeled / omega_cl if omega_cl > 0 else math.inf
    separated = None
    if required_ratio is not None:
        separated = bool(stable and command_ratio >= required_ratio
                         and unmodeled_ratio >= required_ratio)
    rate = parameter_rate_bound(loop, result, index=index) if result is not None else None
    return BandwidthSeparation(
        tuple(theta.tolist()), omega_cmd, omega_cl, omega_unmodeled, source, command_ratio,
        unmodeled_ratio, dc_gain, stable, required_ratio, separated, rate)


def closed_loop_bandwidth(loop: TransferFunction) -> float:
    r"""ω_cl: the lowest frequency at which |T(jω)| falls below |T(0)|/√2, T = L/(1+L).

    For a rational L = N/D the crossing is exact: with D_cl = D + N and x = ω²,

    .. math::

        f(x) = |N(j\omega)|^2 - \tfrac12 |T(0)|^2 |D_{\mathrm{cl}}(j\omega)|^2

    is a real polynomial in x with f(0) > 0, and ω_cl = √x at its first positive root where
    f changes sign (raclab's compiled all-real-roots search; a touching root is skipped).
    With a delay |T| is not rational: the first sign change of |T(jω)|² − |T(0)|²/2 is
    bracketed on a grid of 200 points per decade from 10⁻⁶ to 10⁶ rad/s and refined by
    Brent's method (a dip below −3 dB narrower than one grid step would be missed).
    ``inf`` when |T| never falls below the level.

    Raises
    ------
    InvalidValueError
        For a batch, for T(0) = 0 (no reference level) or a closed-loop pole at s = 0.
    """
    loop = as_transfer_function(loop)
    if loop.is_batched:
        raise invalid_value("loop", "a single loop (index the batch)", f"a batch of {loop.batch_size}")
    num, den = loop.stacked()
    N, D_cl = num[0], den[0] + num[0]
    if D_cl[-1] == 0:
        raise invalid_value("loop", "a closed loop without a pole at s = 0 (finite |T(0)|)",
                            "1 + L(0) = 0")
    t0 = abs(N[-1] / D_cl[-1])
    if t0 == 0:
        raise invalid_value("loop", "|T(0)| > 0 (the bandwidth is measured from the DC gain)",
                            "T(0) = 0")
    if not loop.has_delay:
        # on the frequency-balanced polynomials (exact, see _poly.balance): T(0) is kept
        n_hat, d_hat, exponent = _poly.balance(N[None, :], D_cl[None, :])
        nr, ni = _poly.split_on_imaginary_axis(n_hat[0])
        dr, di = _poly.split_on_imaginary_axis(d_hat[0])
        n_sq = _poly.squared_magnitude(nr, ni)
        d_sq = _poly.squared_magnitude(dr, di)
        f = _poly.poly_combine(n_sq, 1.0, d_sq, -0.5 * t0 * t0)
        degree = _poly.trimmed_degree(f)
        roots = _poly.positive_roots(f)
        for k, root in enumerate(roots):
            beyond = 0.5 * (root + roots[k + 1]) if k + 1 < roots.size else 2.0 * root
            if _poly.poly_eval(f, degree, beyond) < 0:
                return math.ldexp(math.sqrt(root), int(exponent[0]))
        return math.inf
    omega = np.logspace(-6, 6, 12 * 200 + 1)
    level = 0.5 * t0 * t0

    def excess(w):
        value = loop.frequency_response(np.atleast_1d(w))
        return np.abs(value / (1.0 + value)) ** 2 - level

    values = excess(omega)
    below = np.flatnonzero(values < 0)
    if below.size == 0:
        return math.inf
    k = int(below[0])
    if k == 0:  # pragma: no cover - |T| ~ |T(0)| at 1e-6 rad/s for any practical loop
        return float(omega[0])
    return float(optimize.brentq(lambda w: float(excess(w)[0]), omega[k - 1], omega[k],
                                 xtol=1e-14, rtol=4 * _EPS))


def _command_bandwidth(reference: Signal) -> float:
    if isinstance(reference, (Constant, Step)):
        return 0.0
    if isinstance(reference, Sinusoids):
        frequencies = [abs(w) for a, w in zip(reference.amplitudes, reference.frequencies_rad_s) if a != 0]
        return float(max(frequencies)) if frequencies else 0.0
    if isinstance(reference, Sum) and all(isinstance(term, (Constant, Step, Sinusoids, Sum))
                                          for term in reference.terms):
        return max((_command_bandwidth(term) for term in reference.terms), default=0.0)
    raise invalid_value("reference_bandwidth_rad_s", "a command bandwidth in rad/s for a reference "
                        f"of type {type(reference).__name__} (only Constant, Step, Sinusoids and their "
                        "sums have one raclab can read)", None)


def _frozen_stable(loop: TransferFunction) -> bool:
    """Closed-loop stability of the frozen loop (Routh on D + N; Nyquist with a delay)."""
    return bool(loop_margins(loop).closed_loop_stable)


# =========================================================================================
# argument checks
# =========================================================================================
def _matrix_stack(name: str, value) -> np.ndarray:
    array = numeric_array(name, value)
    if array.ndim == 2:
        array = array[None]
    if array.ndim != 3 or array.shape[0] == 0 or array.shape[1] != array.shape[2] or array.shape[1] == 0:
        raise invalid_value(name, "square matrices of one size: an (m, n, n) array or a list of "
                            "n×n matrices", f"shape {array.shape}")
    return array


def _spd(name: str, value, n: int) -> np.ndarray:
    matrix = numeric_array(name, value)
    if matrix.ndim == 0 and n == 1:
        matrix = matrix.reshape(1, 1)
    if matrix.shape != (n, n):
        raise invalid_value(name, f"a symmetric positive definite {n}x{n} matrix", f"shape {matrix.shape}")
    if np.max(np.abs(matrix - matrix.T)) > 1e-12 * max(float(np.max(np.abs(matrix))), 1e-300):
        raise invalid_value(name, "a symmetric matrix", matrix.tolist())
    matrix = 0.5 * (matrix + matrix.T)
    smallest = float(np.linalg.eigvalsh(matrix)[0])
    if not smallest > 0:
        raise invalid_value(name, "a positive definite matrix", f"smallest eigenvalue {smallest:.6g}")
    return matrix


def _box(lower, upper, p: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        lo = np.array(np.broadcast_to(np.asarray(lower, dtype=float), (p,)))
        hi = np.array(np.broadcast_to(np.asarray(upper, dtype=float), (p,)))
    except (TypeError, ValueError):
        raise invalid_value("lower/upper", f"one bound or {p} bounds each", (lower, upper)) from None
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise invalid_value("lower/upper", "lower <= upper for every parameter", (lower, upper))
    return lo, hi


def _positive_number(name: str, value) -> float:
    number = _nonnegative_number(name, value)
    if number <= 0:
        raise invalid_value(name, "a finite number > 0", value)
    return number


def _nonnegative_number(name: str, value) -> float:
    return real_number(name, value, lambda v: v >= 0, "a finite number >= 0")


def _require_result(result, index) -> None:
    if not isinstance(result, SimResult):
        raise invalid_type("result", "a SimResult from raclab.simulate", result)
    expected = f"a scenario index in [0, {len(result)})"
    if integer("index", index, 0, expected) >= len(result):
        raise invalid_value("index", expected, index)
