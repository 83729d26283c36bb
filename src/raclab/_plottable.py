"""The ``.plot()`` method of raclab's results, without an import of plotting in their modules.

A result draws itself (``result.plot()``, python-control's model), yet the analysis modules
that define the results sit below :mod:`raclab.plotting` and never import it: imports point
one way, and importing an analysis module loads no matplotlib. The link between the two is
this mixin and nothing else. A result class inherits :class:`Plottable`; its ``plot`` looks
up :mod:`raclab.plotting` only when called and hands the result to
:func:`raclab.plotting.plot`, which dispatches on the result's type to the one drawer
registered for it there. The arguments a ``.plot()`` accepts, and their checks, are that
drawer's (see ``raclab.plotting.plot.dispatch(type(result))``).
"""

from __future__ import annotations

__all__ = ["Plottable"]


class Plottable:
    """Mixin giving a result class ``plot(...)``: the figure of :func:`raclab.plotting.plot`."""

    __slots__ = ()

    def plot(self, *args, **kwargs):
        """Draw this result with its drawer in :mod:`raclab.plotting`; return the Figure.

        The arguments are the drawer's, after the result (e.g. ``SimResult.plot(index,
        kind=..., loop=..., ax=...)``); ``help(raclab.plotting.plot.dispatch(type(self)))``
        documents them.

        Parameters
        ----------
        *args, **kwargs
            The drawer's arguments after the result.

        Returns
        -------
        matplotlib.figure.Figure
        """
        # at call time, and only here: the modules of the results sit below plotting
        from . import plotting

        return plotting.plot(self, *args, **kwargs)
