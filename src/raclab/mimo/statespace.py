"""State-space systems x' = A x + B u, y = C x + D u: the validated type of the MIMO
analysis, its conversions (matrices, python-control, a SISO raclab transfer function) and
its frequency response."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import numeric_array
from .._values import ValueEquality
from ..errors import invalid_type, invalid_value
from ..lti import TransferFunction

__all__ = ["StateSpace", "StateSpaceStack", "as_state_space", "block_diagonal", "run_maxima"]

_ACCEPTED = ("a raclab.mimo.StateSpace, an (A, B, C, D) tuple of arrays, a static gain matrix, "
             "a python-control StateSpace or a SISO raclab.TransferFunction without delay")


@dataclass(frozen=True, eq=False)
class StateSpace(ValueEquality):
    """A continuous-time LTI system x' = A x + B u, y = C x + D u.

    Parameters
    ----------
    a, b, c, d : array_like
        A (n×n), B (n×m), C (p×n), D (p×m); n may be 0 (a static gain: give ``a`` as
        ``np.zeros((0, 0))`` or use :func:`as_state_space` with the matrix).

    Attributes
    ----------
    a, b, c, d : numpy.ndarray
        Read-only float copies of the matrices.

    Raises
    ------
    InvalidValueError
        Non-finite entries or shapes that do not fit together.
    InvalidTypeError
        Entries that are not numbers.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray

    def __post_init__(self):
        matrices = {}
        for name in ("a", "b", "c", "d"):
            value = numeric_array(name, getattr(self, name))
            if value.ndim != 2:
                raise invalid_value(name, "a 2-D matrix", f"shape {value.shape}")
            value = value.copy()
            value.flags.writeable = False
            matrices[name] = value
        n, m, p = matrices["a"].shape[0], matrices["d"].shape[1], matrices["d"].shape[0]
        for name, shape in (("a", (n, n)), ("b", (n, m)), ("c", (p, n))):
            if matrices[name].shape != shape:
                shapes = {key: value.shape for key, value in matrices.items()}
                raise invalid_value(name, f"shape {shape} beside the others", shapes)
        for name, value in matrices.items():
            object.__setattr__(self, name, value)

    @classmethod
    def derived(cls, a, b, c, d) -> "StateSpace":
        """A system raclab computed from validated ones (a series connection, a closed
        loop): float matrices of fitting shapes, so only made read-only, not checked
        again (the checks cost more than the arithmetic on small matrices).

        Parameters
        ----------
        a, b, c, d : numpy.ndarray
            The matrices, as :class:`StateSpace` takes them.

        Returns
        -------
        StateSpace
        """
        system = object.__new__(cls)
        for name, value in zip("abcd", (a, b, c, d)):
            value = np.array(value, dtype=float)
            value.flags.writeable = False
            object.__setattr__(system, name, value)
        return system

    @property
    def states(self) -> int:
        """n, the number of states."""
        return self.a.shape[0]

    @property
    def inputs(self) -> int:
        """m, the number of inputs."""
        return self.d.shape[1]

    @property
    def outputs(self) -> int:
        """p, the number of outputs."""
        return self.d.shape[0]

    def poles(self) -> np.ndarray:
        """The eigenvalues of A."""
        return np.linalg.eigvals(self.a)

    def frequency_response(self, omega) -> np.ndarray:
        """G(jω) = C (jωI − A)^{-1} B + D at each frequency.

        Parameters
        ----------
        omega : float or array_like
            Frequencies in rad/s; ``inf`` gives D.

        Returns
        -------
        numpy.ndarray
            Complex, shape ``omega.shape + (p, m)``.
        """
        omega = np.asarray(omega, dtype=float)
        flat = omega.reshape(-1)
        response = np.empty((flat.size, self.outputs, self.inputs), dtype=complex)
        response[:] = self.d
        finite = np.isfinite(flat)
        if self.states and finite.any():
            pencil = 1j * flat[finite, None, None] * np.eye(self.states) - self.a
            response[finite] += self.c @ np.linalg.solve(
                pencil, np.broadcast_to(self.b, (int(finite.sum()),) + self.b.shape))
        return response.reshape(omega.shape + (self.outputs, self.inputs))

    def to_dict(self) -> dict:
        """The four matrices as nested lists."""
        return {name: getattr(self, name).tolist() for name in ("a", "b", "c", "d")}


class StateSpaceStack:
    """Systems of one size (n states, m inputs, p outputs) as stacked arrays, for analyses
    that run on many at once: their frequency responses at any (member, ω) pairs, in
    blocks of bounded memory. Each response is the member's
    :meth:`StateSpace.frequency_response`, computed the same way."""

    _BLOCK = 16_384

    def __init__(self, systems):
        self.a = np.array([s.a for s in systems]).reshape(len(systems), *systems[0].a.shape)
        self.b = np.array([s.b for s in systems]).reshape(len(systems), *systems[0].b.shape)
        self.c = np.array([s.c for s in systems]).reshape(len(systems), *systems[0].c.shape)
        self.d = np.array([s.d for s in systems]).reshape(len(systems), *systems[0].d.shape)

    def __len__(self) -> int:
        return self.a.shape[0]

    def response(self, owner: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """G_owner[k](jω_k) for each k.

        Parameters
        ----------
        owner : numpy.ndarray
            The member of each point, integers in [0, len(stack)).
        omega : numpy.ndarray
            The frequency of each point in rad/s (inf gives D).

        Returns
        -------
        numpy.ndarray
            Complex, shape (K, p, m).
        """
        out = self.d[owner].astype(complex)
        finite = np.flatnonzero(np.isfinite(omega))
        states = self.a.shape[1]
        for first in range(0, finite.size if states else 0, self._BLOCK):
            rows = finite[first:first + self._BLOCK]
            who = owner[rows]
            pencil = 1j * omega[rows, None, None] * np.eye(states) - self.a[who]
            out[rows] += self.c[who] @ np.linalg.solve(pencil, self.b[who])
        return out


def run_maxima(values: np.ndarray, sizes) -> tuple[np.ndarray, np.ndarray]:
    """The first largest of each run of ``sizes[k]`` consecutive ``values`` (the layout of
    :meth:`StateSpaceStack.response` over each member's own frequencies): its index within
    the run, and the value.

    Parameters
    ----------
    values : numpy.ndarray
        The runs one after the other, ``sum(sizes)`` values, each run non-empty.
    sizes : sequence of int
        The length of each run.

    Returns
    -------
    index, value : numpy.ndarray
        One of each per run.
    """
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    index = np.array([int(np.argmax(values[first:first + size]))
                      for first, size in zip(offsets, sizes)], dtype=np.int64)
    return index, values[offsets + index]


def as_state_space(value, name: str = "system") -> StateSpace:
    """``value`` as a :class:`StateSpace`.

    Parameters
    ----------
    value : StateSpace, tuple, array_like, control.StateSpace or TransferFunction
        A state-space system; an (A, B, C, D) tuple; a matrix (or a number), read as a
        static gain D; a continuous-time python-control StateSpace; or a single SISO
        raclab TransferFunction without delay (realized by ``scipy.signal.tf2ss``).
    name : str, optional
        The argument's name in error messages.

    Returns
    -------
    StateSpace

    Raises
    ------
    InvalidValueError
        A discrete-time, delayed or batched system, or matrices that do not fit.
    InvalidTypeError
        Anything else.
    """
    if isinstance(value, StateSpace):
        return value
    if type(value).__module__.split(".")[0] == "control":
        import control

        if not isinstance(value, control.StateSpace):
            raise invalid_type(name, _ACCEPTED, value)
        if not value.isctime():
            raise invalid_value(name, "a continuous-time system", f"dt={value.dt}")
        return _named(name, value.A, value.B, value.C, value.D)
    if isinstance(value, TransferFunction):
        if value.is_batched or value.has_delay:
            raise invalid_value(name, "a single transfer function without delay", value)
        if value.den.size == 1:  # tf2ss would give a state that nothing reaches
            return as_state_space(value.num[-1] / value.den[0], name)
        from scipy.signal import tf2ss

        return _named(name, *tf2ss(value.num, value.den))
    if isinstance(value, tuple):
        if len(value) != 4:
            raise invalid_value(name, "an (A, B, C, D) tuple", f"a tuple of {len(value)}")
        return _named(name, *value)
    if isinstance(value, (str, bytes, dict)):
        raise invalid_type(name, _ACCEPTED, value)
    gain = numeric_array(name, value)
    if gain.ndim > 2:
        raise invalid_value(name, "a static gain matrix (at most 2-D)", f"shape {gain.shape}")
    gain = gain.reshape(gain.shape + (1,) * (2 - gain.ndim))
    return StateSpace(np.zeros((0, 0)), np.zeros((0, gain.shape[1])),
                      np.zeros((gain.shape[0], 0)), gain)


def _named(name, a, b, c, d) -> StateSpace:
    """A StateSpace whose errors name the argument it came from (``P.b: ...``)."""
    try:
        return StateSpace(a, b, c, d)
    except (ValueError, TypeError) as error:
        raise type(error)(f"{name}.{error}") from None


def block_diagonal(systems) -> StateSpace:
    """diag(G_1, ..., G_k): the systems side by side, input i to output i.

    Parameters
    ----------
    systems : sequence
        Each anything :func:`as_state_space` accepts (a diagonal weight: SISO
        TransferFunctions, one per channel).

    Returns
    -------
    StateSpace
    """
    parts = [as_state_space(system, f"systems[{i}]") for i, system in enumerate(systems)]
    if not parts:
        raise invalid_value("systems", "at least one system", systems)
    from scipy.linalg import block_diag

    return StateSpace(*(block_diag(*(getattr(part, key) for part in parts))
                        for key in ("a", "b", "c", "d")))
