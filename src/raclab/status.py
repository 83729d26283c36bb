"""How a simulated run ended: the one vocabulary of every result's ``status``.

:class:`raclab.simulate.SimResult`, the benchmarks' tables (actuator poles, Rohrs, drift),
a sweep's rows and its summary all say ``"ok"`` or ``"diverged"``, from :class:`RunStatus`.
A ``StrEnum``, so status arrays and tables hold plain strings and ``status == "ok"`` reads
as before. What a run's trajectory did within an ``"ok"`` run (the drift benchmark's
``drifting``, the workflow's PASS/WARN/FAIL of a criterion) is a separate figure, never a
third status.
"""

from __future__ import annotations

import enum

__all__ = ["RunStatus"]


class RunStatus(enum.StrEnum):
    """``status`` of one run.

    Attributes
    ----------
    OK : str
        ``"ok"``: the run reached t_final with every state within the divergence bound.
    DIVERGED : str
        ``"diverged"``: it left the divergence bound (or overflowed) at ``diverged_at_s``;
        its figures cover the time before.
    """

    OK = "ok"
    DIVERGED = "diverged"
