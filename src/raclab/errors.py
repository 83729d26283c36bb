"""raclab's exceptions: bad input says which argument, what was expected and what came."""

from __future__ import annotations


class RaclabError(Exception):
    """Base of every error raclab raises on purpose.

    ``field`` (the argument or dotted key), ``expected`` (in words) and ``received`` (the
    value given) say what was wrong where raclab knows them, None otherwise; the message
    then reads ``field: expected ..., received ...``.
    """

    field = expected = received = None

    def relocated(self, field: str) -> "RaclabError":
        """The same error about ``field`` (a key path in a file, say) instead of its own."""
        if self.field is None:
            return _with(type(self)(f"{field}: {self}"), field, None, None)
        rest = str(self)[len(self.field) + 2:]
        return _with(type(self)(f"{field}: {rest}"), field, self.expected, self.received)


class InvalidValueError(RaclabError, ValueError):
    """An argument has the right type but an unusable value."""


class InvalidTypeError(RaclabError, TypeError):
    """An argument has a type raclab cannot use."""


class RedundantParametersWarning(UserWarning):
    """Two adapted parameters multiply the same signal: they adapt together, and only their
    sum acts on the loop (a regressor term linear in x next to the state feedback K̂x)."""


def invalid_value(name: str, expected: str, received: object) -> InvalidValueError:
    """Build the standard message: ``name: expected ..., received ...``.

    Parameters
    ----------
    name : str
        The argument or key (a dotted path for a scenario key).
    expected : str
        What would have been accepted, in words.
    received : object
        The value given; shown by its repr, cut at 80 characters.

    Returns
    -------
    InvalidValueError
        The error to raise.
    """
    return _with(InvalidValueError(f"{name}: expected {expected}, received {_show(received)}"),
                 name, expected, received)


def invalid_type(name: str, expected: str, received: object) -> InvalidTypeError:
    """Build the standard message of a wrong type: ``name: expected ..., received TYPE ...``.

    Parameters
    ----------
    name : str
        The argument or key.
    expected : str
        What would have been accepted, in words.
    received : object
        The value given; shown with its type name and repr.

    Returns
    -------
    InvalidTypeError
        The error to raise.
    """
    return _with(InvalidTypeError(
        f"{name}: expected {expected}, received {type(received).__name__} {_show(received)}"),
        name, expected, received)


def _with(error: RaclabError, field, expected, received) -> RaclabError:
    error.field, error.expected, error.received = field, expected, received
    return error


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
