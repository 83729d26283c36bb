"""The frozen closed-loop state matrices A(θ̄) of a loop, and their affine family in θ̄.

``closed_loop_matrices`` realizes the frozen loop in coordinates that do not depend on θ̄
(the statements about x' = A(θ(t))x need a *common* change of coordinates);
:class:`AffineFamily` holds A(θ) = A0 + Σθ_i A_i and the corners of a box of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import numeric_array
from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ..loops import (AdaptiveLoop, FirstOrderLag, MultiInputLoop, SecondOrderMode,
                     StateSpaceDynamics, TransportDelay)
from ._checks import parameter_box, require_loop

__all__ = ["closed_loop_matrices", "AffineFamily"]

_REALIZATIONS = ("companion", "states")


def closed_loop_matrices(loop: AdaptiveLoop | MultiInputLoop, vertices, *, true: bool = True,
                         realization: str | None = None) -> np.ndarray:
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

    A multi-input loop (``MultiInputLoop``) has the ``"states"`` realization only:
    A(θ̄) = a − b·K̄(θ̄)·c with (a, b, c) its frozen plant from u to x̃ (``loop.frozen_plant``
    with ``true=True``: the actuator chains, the plant, the sensors; ``loop.nominal_plant``, in x,
    otherwise) and K̄(θ̄) = ``loop.frozen_gain(θ̄)``, affine in θ̄.

    Parameters
    ----------
    loop : AdaptiveLoop or MultiInputLoop
        The loop whose frozen controller C(θ̄) closes the loop.
    vertices : array_like, shape (m, q) or (q,)
        Frozen parameter vectors θ̄ (rows, finite), q = ``loop.parameter_count``.
    true : bool, optional
        Include the actuator and sensor dynamics (default) or not.
    realization : {"companion", "states"}, optional
        The common coordinates, as described above: ``"companion"`` by default for a
        single-input loop, ``"states"`` (the only one) for a multi-input loop.

    Returns
    -------
    numpy.ndarray, shape (m, N, N), or (N, N) for a single θ̄
        A(θ̄) per row of ``vertices``; N is the plant order plus, with ``true=True``, the
        actuator and sensor states.

    Raises
    ------
    InvalidTypeError
        ``loop`` is not a loop, ``true`` not a bool, or ``vertices`` not numeric.
    InvalidValueError
        ``realization`` is unknown (or ``"companion"`` for a multi-input loop); ``vertices``
        are not rows of q finite numbers;
        ``true=True`` for a loop with an unmodeled delay (a transport delay, or the ZOH of
        a sampled controller); ``"companion"`` for a loop whose open loop from the plant
        input is not controllable, or that is ill-posed (1 + L(∞) = 0).
    """
    require_loop(loop, multi_input=True)
    if not isinstance(true, bool):
        raise invalid_type("true", "a bool", true)
    multi_input = isinstance(loop, MultiInputLoop)
    if realization is None:
        realization = "states" if multi_input else "companion"
    if realization not in _REALIZATIONS or (multi_input and realization != "states"):
        raise invalid_value("realization", "'states' for a multi-input loop (the companion "
                            "form is of one characteristic polynomial: a single input's)"
                            if multi_input else " or ".join(repr(r) for r in _REALIZATIONS),
                            realization)
    theta = numeric_array("vertices", vertices)
    single = theta.ndim == 1
    theta = np.atleast_2d(theta)
    q = loop.parameter_count
    if theta.ndim != 2 or theta.shape[1] != q or theta.shape[0] == 0:
        raise invalid_value("vertices", f"rows of {q} parameters ({', '.join(loop.parameter_names)})",
                            f"shape {theta.shape}")
    if multi_input:
        plant = loop.frozen_plant if true else loop.nominal_plant  # refuses a delay by channel
        out = plant.a[None] - plant.b @ loop.frozen_gain(theta) @ plant.c
        return out[0] if single else out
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


# -- the affine family A(θ) -----------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class AffineFamily(ValueEquality):
    r"""A(θ) = A0 + Σ_i θ_i A_i: the closed-loop matrices as a function of the frozen θ̄.

    Parameters
    ----------
    A0 : array_like, shape (N, N)
        A(0), finite (a scalar for N = 1); stored read-only.
    terms : array_like, shape (p, N, N)
        A_i = ∂A/∂θ_i (constant: the family is affine), p >= 1, finite; for N = 1 also p
        scalars, for p = 1 also one N×N matrix; stored read-only as (p, N, N).
    parameter_names : sequence of str, optional
        One name per parameter; ``theta[i]`` by default.

    Raises
    ------
    InvalidTypeError
        ``A0`` or ``terms`` is not numeric.
    InvalidValueError
        ``A0`` is not a square matrix or ``terms`` not p >= 1 matrices of its shape, an
        entry is not finite, or ``parameter_names`` does not hold p strings.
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

        Parameters
        ----------
        lower, upper : float or array_like, shape (p,)
            The box, finite: one bound for every parameter or one per parameter, lower <=
            upper.

        Returns
        -------
        numpy.ndarray, shape (2^a, N, N)
            A at each corner, a = ``len(self.active)``; in corner k the j-th active
            parameter is at its upper bound when bit j of k is set.

        Raises
        ------
        InvalidValueError
            The bounds are not one or p numbers each, some lower > upper, or a bound is
            not finite.
        """
        lower, upper = parameter_box(lower, upper, self.parameter_count)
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
    def from_loop(cls, loop: AdaptiveLoop | MultiInputLoop, *, true: bool = True,
                  realization: str | None = None) -> "AffineFamily":
        """The family of ``closed_loop_matrices(loop, θ̄, true=..., realization=...)``.

        A_0 = A(0) and A_i = A(e_i) − A(0), exact because the frozen controller is linear in
        θ̄ (checked at one more point).

        Parameters
        ----------
        loop : AdaptiveLoop or MultiInputLoop
            The loop; its ``parameter_names`` name the family's parameters.
        true : bool, optional
            Include the actuator and sensor dynamics (default).
        realization : {"companion", "states"}, optional
            The common coordinates (the loop kind's default; see
            :func:`closed_loop_matrices`).

        Returns
        -------
        AffineFamily
            A(θ) = A0 + Σθ_i A_i of the loop's frozen closed-loop matrices.

        Raises
        ------
        InvalidTypeError, InvalidValueError
            As :func:`closed_loop_matrices` raises them; InvalidValueError also when the
            closed loop is not affine in θ̄.
        """
        require_loop(loop, multi_input=True)
        q = loop.parameter_count
        points = np.vstack([np.zeros(q), np.eye(q), np.full(q, 2.0)])
        A = closed_loop_matrices(loop, points, true=true, realization=realization)
        family = cls(A[0], A[1:q + 1] - A[0], tuple(loop.parameter_names))
        predicted = family(np.full(q, 2.0))
        if np.max(np.abs(predicted - A[-1])) > 1e-9 * (1.0 + float(np.max(np.abs(A)))):
            raise invalid_value("loop", "a closed loop affine in θ̄", "a non-affine dependence")
        return family
