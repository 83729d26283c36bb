"""Transfer functions N(s)/D(s)·e^{-s·delay}, single or stacked in a batch.

A batch is a stack of loops of the same orders (for instance L(s; k) = k·G(s) over many k):
``num`` and ``den`` then carry a leading batch axis and every operation works on the
whole stack at once. Coefficients are ordered highest power first, as in numpy and
python-control.
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import InvalidValueError, invalid_type, invalid_value

__all__ = ["TransferFunction", "sensitivity", "complementary_sensitivity", "FeedbackTransfer",
           "as_transfer_function", "stack", "right_aligned"]


def _coefficients(name: str, value) -> np.ndarray:
    """Validate a coefficient vector (or a stack of them) and return it as float64."""
    if isinstance(value, str):
        raise invalid_type(name, "a sequence of numbers, highest power first", value)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise invalid_type(name, "a sequence of numbers, highest power first", value) from None
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim > 2 or array.shape[-1] == 0:
        raise invalid_value(
            name, "a non-empty 1-D coefficient vector or a 2-D (batch, order+1) stack", value
        )
    if not np.isfinite(array).all():
        raise invalid_value(name, "finite coefficients", value)
    return array


def _strip_leading_zeros(array: np.ndarray) -> np.ndarray:
    """Drop leading coefficient columns that are zero in every member of the stack (one
    column is kept)."""
    return array[:, array.shape[-1] - 1 - max(int(_degrees(array).max()), 0):]


def _degrees(array: np.ndarray) -> np.ndarray:
    """Effective degree of each member (−1 for the zero polynomial)."""
    nonzero = array != 0.0
    width = array.shape[-1]
    first = np.where(nonzero.any(axis=1), nonzero.argmax(axis=1), width)
    return width - 1 - first


class TransferFunction:
    """A rational transfer function with an optional delay, or a batch of them.

    Parameters
    ----------
    num, den : array_like
        Numerator and denominator coefficients, highest power first. A 2-D array is a
        batch: row ``i`` is member ``i``. A 1-D side is shared by every member.
    delay : float or array_like, optional
        Input/output delay in seconds (the factor e^{-s·delay}); one per member in a batch.

    Raises
    ------
    InvalidValueError, InvalidTypeError
        Non-finite or non-numeric coefficients, a zero denominator, an improper
        function or a negative delay. The message names the argument.
    """

    __slots__ = ("_num", "_den", "_delay", "_batched")
    __array_ufunc__ = None  # so that ndarray * TransferFunction reaches __rmul__ (a batch)

    def __init__(self, num, den, delay=0.0):
        num2 = _coefficients("num", num)
        den2 = _coefficients("den", den)
        delay_array = _delay_array(delay)
        batched = num2.ndim == 2 or den2.ndim == 2 or delay_array.ndim == 1
        num2 = num2.reshape(-1, num2.shape[-1])
        den2 = den2.reshape(-1, den2.shape[-1])
        size = _batch_size(num2.shape[0], den2.shape[0], delay_array.size if delay_array.ndim else 1)
        # checked before a shared side is repeated over the batch: the same verdicts, less work
        den_degree = _degrees(den2)
        if (den_degree < 0).any():
            raise invalid_value("den", "a denominator that is not identically zero", den)
        num2 = _strip_leading_zeros(num2)
        den2 = _strip_leading_zeros(den2)
        if (_degrees(num2) > den_degree).any():
            raise invalid_value(
                "num", f"a proper function: degree of num at most degree of den ({den_degree.max()})",
                num,
            )
        self._num = _frozen(num2, size)
        self._den = _frozen(den2, size)
        self._delay = _frozen(delay_array.reshape(-1), size)
        self._batched = batched

    # -- shape -------------------------------------------------------------------
    @property
    def is_batched(self) -> bool:
        return self._batched

    @property
    def batch_size(self) -> int:
        """Number of members (1 for a single function)."""
        return self._num.shape[0]

    def __len__(self) -> int:
        if not self._batched:
            raise TypeError("a single TransferFunction has no len(); check is_batched")
        return self.batch_size

    def __getitem__(self, index) -> "TransferFunction":
        """Member ``index`` of a batch (an int) or a sub-batch (a slice or index array)."""
        if not self._batched:
            raise TypeError("a single TransferFunction cannot be indexed")
        if isinstance(index, numbers.Integral):
            return TransferFunction(self._num[index], self._den[index], float(self._delay[index]))
        return TransferFunction(
            np.atleast_2d(self._num[index]), np.atleast_2d(self._den[index]), self._delay[index]
        )

    # -- coefficients --------------------------------------------------------------
    @property
    def num(self) -> np.ndarray:
        """Numerator coefficients, highest first; (batch, m) for a batch."""
        return self._num if self._batched else self._num[0]

    @property
    def den(self) -> np.ndarray:
        return self._den if self._batched else self._den[0]

    @property
    def delay(self):
        """Delay in seconds: a float, or an array with one value per member."""
        return self._delay if self._batched else float(self._delay[0])

    @property
    def has_delay(self) -> bool:
        return bool(np.any(self._delay > 0.0))

    @property
    def is_strictly_proper(self) -> bool:
        return bool(np.all(_degrees(self._num) < _degrees(self._den)))

    def to_dict(self) -> dict:
        """The coefficients as lists, highest power first, and the delay when there is one."""
        out = {"num": self.num.tolist(), "den": self.den.tolist()}
        if self.has_delay:
            out["delay"] = self.delay.tolist() if self._batched else self.delay
        return out

    def stacked(self) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) as 2-D stacks with num padded to the denominator's width."""
        width = self._den.shape[1]
        num = np.zeros((self.batch_size, width))
        num[:, width - self._num.shape[1]:] = self._num
        return num, np.array(self._den)

    # -- evaluation ------------------------------------------------------------------
    def __call__(self, s) -> np.ndarray:
        """Evaluate at complex ``s`` (any shape); a batch adds a leading axis."""
        s = np.asarray(s, dtype=complex)
        value = _polyval(self._num, s) / _polyval(self._den, s)
        if self.has_delay:
            value = value * np.exp(-np.multiply.outer(self._delay, s))
        return value if self._batched else value[0]

    def frequency_response(self, omega) -> np.ndarray:
        """Complex response at s = jω for real frequencies ``omega`` in rad/s."""
        return self(1j * np.asarray(omega, dtype=float))

    def poles(self) -> np.ndarray:
        return _single_roots(self, self._den, "poles")

    def zeros(self) -> np.ndarray:
        return _single_roots(self, self._num, "zeros")

    # -- algebra ------------------------------------------------------------------
    def __mul__(self, other) -> "TransferFunction":
        if isinstance(other, TransferFunction):
            batched = self._batched or other._batched
            num = polymul_stack(self._num, other._num)
            den = polymul_stack(self._den, other._den)
            delay = self._delay + other._delay
            return _build(num, den, delay, batched)
        gain = _gain(other)
        batched = self._batched or gain.ndim == 1
        gain = np.atleast_1d(gain)
        size = _batch_size(self.batch_size, gain.size)
        return _build(self._num * gain[:, None], np.broadcast_to(self._den, (size, self._den.shape[1])),
                      np.broadcast_to(self._delay, (size,)), batched)

    __rmul__ = __mul__

    def __neg__(self) -> "TransferFunction":
        return self * -1.0

    def __repr__(self) -> str:
        if self._batched:
            return (f"TransferFunction(batch of {self.batch_size}, num order "
                    f"{self._num.shape[1] - 1}, den order {self._den.shape[1] - 1})")
        delay = f", delay={self.delay:g}" if self.has_delay else ""
        return f"TransferFunction(num={self.num.tolist()}, den={self.den.tolist()}{delay})"

    # -- python-control interop ------------------------------------------------------------
    @classmethod
    def from_control(cls, system) -> "TransferFunction":
        """Build from a SISO python-control TransferFunction or StateSpace."""
        import control

        if not isinstance(system, (control.TransferFunction, control.StateSpace)):
            raise invalid_type("system", "a python-control TransferFunction or StateSpace", system)
        if not system.issiso():
            raise invalid_value("system", "a SISO system", f"{system.noutputs}x{system.ninputs}")
        if not system.isctime():
            raise invalid_value("system", "a continuous-time system", f"dt={system.dt}")
        tf = control.tf(system)
        return cls(tf.num[0][0], tf.den[0][0])

    def to_control(self, pade_order: int | None = None):
        """Convert to a python-control TransferFunction.

        python-control has no pure delay, so a delayed function is refused unless
        ``pade_order`` asks for a Padé approximation of e^{-s·delay} of that order.
        """
        import control

        if self._batched:
            raise invalid_value("self", "a single transfer function (index the batch first)",
                                f"a batch of {self.batch_size}")
        rational = control.tf(self.num, self.den)
        if not self.has_delay:
            return rational
        if pade_order is None:
            raise invalid_value("pade_order", "an order for the Padé approximation of the delay "
                                f"{self.delay:g} s (python-control has no pure delay)", None)
        if not isinstance(pade_order, numbers.Integral) or pade_order < 1:
            raise invalid_value("pade_order", "a positive integer", pade_order)
        pade_num, pade_den = control.pade(self.delay, int(pade_order))
        return rational * control.tf(pade_num, pade_den)


class FeedbackTransfer:
    """S = 1/(1+L) or T = L/(1+L) of a delayed loop, which is not rational.

    Evaluates like a TransferFunction; ``loop`` holds the open loop it was built from.
    :func:`sensitivity` and :func:`complementary_sensitivity` build it.

    Parameters
    ----------
    loop : TransferFunction
        The open loop L, with its delay.
    kind : {"sensitivity", "complementary_sensitivity"}
        Which closed-loop function: S (any other value is read as T).
    """

    __slots__ = ("loop", "kind")

    def __init__(self, loop: TransferFunction, kind: str):
        self.loop = loop
        self.kind = kind

    def __call__(self, s) -> np.ndarray:
        value = self.loop(s)
        return 1.0 / (1.0 + value) if self.kind == "sensitivity" else value / (1.0 + value)

    def frequency_response(self, omega) -> np.ndarray:
        return self(1j * np.asarray(omega, dtype=float))

    def __repr__(self) -> str:
        return f"FeedbackTransfer({self.kind} of {self.loop!r})"


def sensitivity(loop: TransferFunction):
    """S = 1/(1+L): D/(D+N) for a rational loop, a FeedbackTransfer for a delayed one."""
    loop = as_transfer_function(loop)
    if loop.has_delay:
        return FeedbackTransfer(loop, "sensitivity")
    num, den = loop.stacked()
    return _build(den, den + num, np.zeros(loop.batch_size), loop.is_batched)


def complementary_sensitivity(loop: TransferFunction):
    """T = L/(1+L): N/(D+N) for a rational loop, a FeedbackTransfer for a delayed one."""
    loop = as_transfer_function(loop)
    if loop.has_delay:
        return FeedbackTransfer(loop, "complementary_sensitivity")
    num, den = loop.stacked()
    return _build(num, den + num, np.zeros(loop.batch_size), loop.is_batched)


# -- helpers -----------------------------------------------------------------------------
_CONVERTIBLE = ("a raclab.TransferFunction, a SISO python-control TransferFunction or "
                "StateSpace, or a continuous scipy.signal LTI system (anything else: build "
                "raclab.TransferFunction(num, den, delay))")


def as_transfer_function(value, name: str = "loop") -> TransferFunction:
    """``value`` as a raclab TransferFunction: itself, or converted from python-control
    (:meth:`TransferFunction.from_control`) or ``scipy.signal`` (``lti``: its ``to_tf()``).

    Parameters
    ----------
    value : TransferFunction, control.TransferFunction, control.StateSpace or scipy.signal.lti
        The system; a converted one must be SISO and continuous-time.
    name : str, optional
        The argument's name in error messages.

    Returns
    -------
    TransferFunction

    Raises
    ------
    InvalidValueError
        A MIMO or discrete-time system, or one python-control cannot convert.
    InvalidTypeError
        Anything else.
    """
    if isinstance(value, TransferFunction):
        return value
    module = type(value).__module__.split(".")[0]
    if module == "control":
        import control

        if isinstance(value, (control.TransferFunction, control.StateSpace)):
            try:
                return TransferFunction.from_control(value)
            except InvalidValueError as error:
                raise InvalidValueError(str(error).replace("system:", f"{name}:", 1)) from None
    if module == "scipy":
        from scipy import signal

        if isinstance(value, signal.dlti):
            raise invalid_value(name, "a continuous-time system", f"a discrete {type(value).__name__}")
        if isinstance(value, signal.lti):
            tf = value.to_tf()
            if np.ndim(tf.num) > 1 and np.shape(tf.num)[0] > 1:
                raise invalid_value(name, "a SISO system", f"{np.shape(tf.num)[0]} outputs")
            return TransferFunction(np.ravel(tf.num), tf.den)
    raise invalid_type(name, _CONVERTIBLE, value)


def _require_tf(value, name: str) -> None:
    if not isinstance(value, TransferFunction):
        raise invalid_type(name, "a raclab.TransferFunction", value)


def _build(num, den, delay, batched) -> TransferFunction:
    return TransferFunction(num if batched else num[0], den if batched else den[0],
                            delay if batched else float(delay[0]))


def _delay_array(delay) -> np.ndarray:
    try:
        array = np.asarray(delay, dtype=float)
    except (TypeError, ValueError):
        raise invalid_type("delay", "a number of seconds >= 0", delay) from None
    if array.ndim > 1 or not np.isfinite(array).all() or (array < 0.0).any():
        raise invalid_value("delay", "a finite number of seconds >= 0 (one per batch member)", delay)
    return array


def _batch_size(*sizes: int) -> int:
    size = max(sizes)
    if any(s not in (1, size) for s in sizes):
        raise invalid_value("num/den/delay", "batch axes of equal length (or 1)", sizes)
    return size


def _gain(value) -> np.ndarray:
    if isinstance(value, (str, bytes)):
        raise invalid_type("gain", "a real number or a 1-D array of gains", value)
    try:
        gain = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise invalid_type("gain", "a real number or a 1-D array of gains", value) from None
    if gain.ndim > 1 or not np.isfinite(gain).all():
        raise invalid_value("gain", "a finite real number or a 1-D array of them", value)
    return gain


def _frozen(array: np.ndarray, rows: int | None = None) -> np.ndarray:
    """A read-only float copy of ``array``; a single row (or value) repeated to ``rows``."""
    if rows is not None and array.shape[0] != rows:
        array = np.repeat(array, rows, axis=0)
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


def _polyval(coefficients: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Horner evaluation of each row at every point of ``s``: shape (batch,) + s.shape."""
    result = np.zeros((coefficients.shape[0],) + s.shape, dtype=complex)
    for column in coefficients.T:
        result = result * s + column.reshape((-1,) + (1,) * s.ndim)
    return result


def right_aligned(stacks) -> np.ndarray:
    """Coefficient stacks (2-D, highest power first) of any widths as one 2-D array, their
    rows in order, each padded on the left with zeros to the widest."""
    width = max(rows.shape[1] for rows in stacks)
    if all(rows.shape[1] == width for rows in stacks):
        return np.concatenate(stacks).astype(float, copy=False)  # nothing to pad
    out = np.zeros((sum(rows.shape[0] for rows in stacks), width))
    at = 0
    for rows in stacks:
        out[at:at + rows.shape[0], width - rows.shape[1]:] = rows
        at += rows.shape[0]
    return out


def stack(parts) -> TransferFunction:
    """One batch from ``(numerators, denominator, delay)`` parts (a 2-D stack of numerators
    sharing a 1-D denominator and a delay), each part's rows in order. Each member's figures
    depend on its coefficients alone, so one batched call gives each part its own numbers,
    bit for bit, whatever else is in the batch."""
    counts = [num.shape[0] for num, _, _ in parts]
    dens = right_aligned([np.atleast_2d(den) for _, den, _ in parts])
    return TransferFunction(right_aligned([num for num, _, _ in parts]),
                            np.repeat(dens, counts, axis=0),
                            np.repeat([delay for _, _, delay in parts], counts))


def polymul_stack(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise products of two stacks of polynomials (highest power first; a stack of
    one row is shared by every row of the other)."""
    size = _batch_size(a.shape[0], b.shape[0])  # mismatched batches: a raclab error
    out = np.zeros((size, a.shape[1] + b.shape[1] - 1))  # a shared row broadcasts below
    for i in range(a.shape[1]):
        out[:, i:i + b.shape[1]] += a[:, i:i + 1] * b
    return out


def _single_roots(tf: TransferFunction, coefficients: np.ndarray, what: str) -> np.ndarray:
    if tf.is_batched:
        raise invalid_value("self", f"a single transfer function for {what}() (index the batch)",
                            f"a batch of {tf.batch_size}")
    row = coefficients[0]
    nonzero = np.flatnonzero(row)
    return np.roots(row[nonzero[0]:]) if nonzero.size else np.array([], dtype=complex)
