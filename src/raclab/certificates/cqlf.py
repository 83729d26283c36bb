"""A common quadratic Lyapunov function over the vertices of a set (spec Problem 2).

``common_lyapunov`` → :class:`CQLFResult`: one P with A_iᵀP + PA_i < 0 at every vertex
certifies x' = A(t)x for every A(t) in their convex hull, however fast it moves. cvxpy
(with its open-source SDP solvers CLARABEL and SCS) is imported when ``common_lyapunov``
first runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ._checks import matrix_stack, positive_number, symmetric_positive_definite

__all__ = ["CQLFResult", "common_lyapunov"]

_EPS = np.finfo(float).eps
#: cvxpy solvers that accept semidefinite constraints
_SDP_SOLVERS = ("CLARABEL", "SCS", "MOSEK", "CVXOPT", "COPT", "SDPA")


@dataclass(frozen=True, eq=False)
class CQLFResult(ValueEquality):
    """Outcome of the LMI search for one P over every vertex.

    Attributes
    ----------
    feasible : bool
        True only when a P was found *and verified* in floating point: P = Pᵀ >= I and
        A_iᵀP + PA_i < 0 at every vertex with a margin above the rounding level.
    P : numpy.ndarray, shape (n, n)
        The certificate, read-only, scaled so that P >= I and A_iᵀP + PA_i <= −Q hold;
        only when ``feasible``.
    worst_eigenvalue : float
        max_i λmax(A_iᵀP + PA_i + Q), signed: <= 0 up to rounding (its negative is what
        A_iᵀP + PA_i keeps beyond −Q); NaN unless ``feasible``.
    decay_rate : float
        α > 0 in 1/s, α = ½ min_i λmin(−(A_iᵀP + PA_i), P) (a generalized eigenvalue):
        along any A(t) in the convex hull, ‖x(t)‖ <= √κ(P)·e^{−αt}‖x(0)‖; NaN unless
        ``feasible``.
    status : str
        The solver's status (``"optimal"``, ``"infeasible"``, ...), or
        ``"vertex_not_hurwitz"`` / ``"mean_not_hurwitz"`` when the LMI was not needed to
        refute a CQLF, or ``"solver_error"``.
    solver : str
        The cvxpy solver used; only when a solve was needed.
    vertex_count : int
        m, the number of vertices A_i.
    order : int
        n, the size of each A_i.
    statement : str
        What the outcome proves, in one sentence.
    """

    feasible: bool
    P: np.ndarray | None
    worst_eigenvalue: float
    decay_rate: float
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
        The vertices A_i, finite (a single n×n matrix is one vertex).
    Q : array_like, optional
        The decrease A_iᵀP + PA_i <= −Q asked of the P returned: symmetric positive
        definite n×n; ``margin``·I by default.
    margin : float, optional
        The default Q's scale (> 0, default 1e-6); ignored when Q is given.
    solver : str, optional
        A cvxpy SDP solver installed (CLARABEL, SCS, MOSEK, CVXOPT, COPT or SDPA, in any
        case); CLARABEL if installed, else SCS.

    Returns
    -------
    CQLFResult
        ``feasible`` with a P verified in floating point, or why none was found: refuted
        (a vertex or their mean not Hurwitz, an infeasible LMI) or inconclusive.

    Raises
    ------
    InvalidTypeError
        ``matrices`` or ``Q`` is not numeric, ``margin`` not a number, or ``solver`` not a
        string.
    InvalidValueError
        ``matrices`` are not square matrices of one size with finite entries, ``Q`` is not
        symmetric positive definite n×n, ``margin`` is not a finite number > 0, or ``solver``
        is not an installed SDP solver (with no ``solver``: neither CLARABEL nor SCS is
        installed); the solver is checked only when a solve is needed.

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
    A = matrix_stack("matrices", matrices)
    m, n = A.shape[0], A.shape[1]
    if Q is None:
        margin = positive_number("margin", margin)
        Q = margin * np.eye(n)
    else:
        Q = symmetric_positive_definite("Q", Q, n)

    def refuted(status: str, statement: str) -> CQLFResult:
        return CQLFResult(False, None, math.nan, math.nan, status, None, m, n, statement)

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
        return CQLFResult(False, None, math.nan, math.nan, "solver_error", solver_name, m, n,
                          f"the solver {solver_name} failed ({error}): inconclusive, neither "
                          "certified nor refuted")
    status = str(problem.status)
    if status.startswith("infeasible"):
        accuracy = "" if status == "infeasible" else " (to reduced accuracy)"
        return CQLFResult(False, None, math.nan, math.nan, status, solver_name, m, n,
                          "no common quadratic Lyapunov function exists for these vertices "
                          f"(infeasible LMI{accuracy}): frozen stability alone is not a proof")
    P0 = None if Pz.value is None else R.T @ (0.5 * (Pz.value + Pz.value.T)) @ R
    verified = P0 is not None and status.startswith("optimal") and _verified(A, P0)
    if not verified:
        return CQLFResult(False, None, math.nan, math.nan, status, solver_name, m, n,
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
