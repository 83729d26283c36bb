"""The `raclab` executable: the interrupt handler first, then the command line."""

from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    from . import _interrupt

    _interrupt.install()  # before numpy, scipy or numba are imported
    from .cli import main as command_line

    _interrupt.finish(command_line(argv))
