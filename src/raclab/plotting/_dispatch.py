"""The drawer of each result type: :func:`plot`, which :class:`raclab._plottable.Plottable`
calls for ``result.plot()``.

The figure modules of this package register one drawer per result type they draw, next to
the figure functions the drawer calls.
"""

from __future__ import annotations

import functools

from ..errors import invalid_type

__all__ = ["plot"]


@functools.singledispatch
def plot(result, *args, **kwargs):
    """Draw ``result`` with the drawer registered for its type and return the Figure.

    ``result.plot(...)`` of every raclab result is ``plot(result, ...)``. The further
    arguments are the drawer's: ``help(plot.dispatch(type(result)))`` shows them.

    Parameters
    ----------
    result : SimResult, LoopMargins, FrozenTrajectory, Verdict, ...
        The result to draw.
    *args, **kwargs
        The drawer's arguments after the result (``ax``, ``index``, ``loop``, ...).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InvalidTypeError
        For a type no drawer is registered for.
    """
    drawn = ", ".join(sorted(cls.__name__ for cls in plot.registry if cls is not object))
    raise invalid_type("result", f"a raclab result with a figure ({drawn})", result)
