"""raclab's exceptions: bad input says which argument, what was expected and what came."""

from __future__ import annotations


class RaclabError(Exception):
    """Base of every error raclab raises on purpose."""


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
    return InvalidValueError(f"{name}: expected {expected}, received {_show(received)}")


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
    return InvalidTypeError(
        f"{name}: expected {expected}, received {type(received).__name__} {_show(received)}"
    )


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
