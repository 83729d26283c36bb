"""MIMO loop files (TOML): the plant, the controller and the analysis options that
``raclab mimo FILE`` reads (the schema: :func:`load_mimo`).

Every error names the field (``plant.B: expected a 2-row matrix, received ...``); the file's
own failures (missing, not TOML) come from :func:`raclab._toml.read_toml`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._toml import read_toml
from ..errors import InvalidValueError, invalid_type, invalid_value
from .statespace import StateSpace

__all__ = ["MimoFile", "load_mimo", "AT_CHOICES", "MAX_LOOP_STATES", "MAX_ENTRY"]

AT_CHOICES = ("input", "output", "both")
#: The most states of a loop file (plant and controller together). The loop-at-a-time
#: figures rest on transfer functions of the loop's order, whose coefficients stop
#: representing the loop in double precision near there (random 80-state loops already
#: depart from their realization by 3e-5, 100-state ones by 5%).
MAX_LOOP_STATES = 60
#: The largest magnitude of a matrix entry; and of an A entry, its power by the loop's
#: states at most 1e300 (the scale of the characteristic polynomial's coefficients).
MAX_ENTRY = 1e100
_MAX_DECADES = 300
#: The longest loop file read: a loop of MAX_LOOP_STATES takes some 100 kB.
MAX_FILE_BYTES = 4 * 2 ** 20

_TABLES = {"plant": True, "controller": True, "analysis": False}  # name -> required
_STATE_SPACE_KEYS = ("A", "B", "C", "D")


@dataclass(frozen=True)
class MimoFile:
    """A MIMO loop file: u = −K y around y = P u, and what to report of it.

    Attributes
    ----------
    plant : StateSpace
        P, p outputs × m inputs.
    controller : StateSpace
        K, m × p (a static gain has no states).
    skew : float
        Skew σ in [−1, 1] of the disk margins.
    at : str
        "input", "output" or "both": the break points reported.
    """

    plant: StateSpace
    controller: StateSpace
    skew: float
    at: str

    @property
    def sides(self) -> tuple[str, ...]:
        """The break points reported, ("input",), ("output",) or both."""
        return ("input", "output") if self.at == "both" else (self.at,)


def load_mimo(path) -> MimoFile:
    """Read a MIMO loop file.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file: ``[plant]`` with ``A``, ``B``, ``C`` and optionally ``D`` (zeros
        when left out); ``[controller]`` with ``K`` (a static gain) or ``A``, ``B``, ``C``
        and optionally ``D``; optionally ``[analysis]`` with ``skew`` (default 0) and
        ``at`` ("input", "output" or "both", the default).

    Returns
    -------
    MimoFile

    Raises
    ------
    InvalidValueError
        The file is missing or not TOML, a table or key is missing or unknown, a matrix
        has the wrong shape, or an option is out of range.
    InvalidTypeError
        A value of the wrong kind (a matrix that is not a list of lists of numbers).
    """
    document = read_toml(path, "MIMO loop", MAX_FILE_BYTES)
    _known_keys(str(path), document, tuple(_TABLES))
    for name, required in _TABLES.items():
        if required and name not in document:
            raise InvalidValueError(f"{name}: missing required table (a MIMO loop file needs "
                                    "[plant] and [controller])")
    plant = _plant(_table("plant", document["plant"]))
    controller = _controller(_table("controller", document["controller"]), plant)
    _check_scale(plant, controller)
    analysis = _table("analysis", document.get("analysis", {}))
    _known_keys("analysis", analysis, ("skew", "at"))
    skew = _number("analysis.skew", analysis.get("skew", 0.0))
    if not -1.0 <= skew <= 1.0:
        raise invalid_value("analysis.skew", "a number in [-1, 1]", skew)
    at = analysis.get("at", "both")
    if at not in AT_CHOICES:
        raise invalid_value("analysis.at", '"input", "output" or "both"', at)
    return MimoFile(plant, controller, skew, at)


def _plant(table) -> StateSpace:
    _known_keys("plant", table, _STATE_SPACE_KEYS)
    _required("plant", table, ("A", "B", "C"), "the plant needs A, B and C")
    return _state_space("plant", table, inputs=None, outputs=None)


def _controller(table, plant: StateSpace) -> StateSpace:
    # K maps the plant's p outputs to its m inputs
    inputs, outputs = plant.outputs, plant.inputs
    if "K" in table:
        _known_keys("controller", table, ("K",))
        gain = _matrix("controller.K", table["K"], rows=outputs, columns=inputs)
        return StateSpace(np.zeros((0, 0)), np.zeros((0, inputs)), np.zeros((outputs, 0)), gain)
    _known_keys("controller", table, ("K", *_STATE_SPACE_KEYS))
    _required("controller", table, ("A", "B", "C"),
              "the controller needs K (a static gain) or A, B and C")
    return _state_space("controller", table, inputs=inputs, outputs=outputs,
                        other_states=plant.states)


def _state_space(path, table, *, inputs, outputs, other_states=0) -> StateSpace:
    """A, B, C and D (zeros when absent) of ``table``, each shape checked against the others
    and, when given, against the input and output counts the loop needs."""
    _check_states(path, table["A"], other_states)
    a = _matrix(f"{path}.A", table["A"])
    states = a.shape[0]
    if a.shape[1] != states:
        raise invalid_value(f"{path}.A", "a square matrix", _shape(a))
    b = _matrix(f"{path}.B", table["B"], rows=states, columns=inputs)
    c = _matrix(f"{path}.C", table["C"], rows=outputs, columns=states)
    shape = (c.shape[0], b.shape[1])
    d = (_matrix(f"{path}.D", table["D"], rows=shape[0], columns=shape[1]) if "D" in table
         else np.zeros(shape))
    return StateSpace(a, b, c, d)


def _matrix(path, value, *, rows=None, columns=None) -> np.ndarray:
    """A list of equally long lists of finite numbers, with ``rows`` rows and ``columns``
    columns when these are given."""
    if not (isinstance(value, list) and value and all(isinstance(row, list) for row in value)):
        raise invalid_type(path, "a matrix: a list of rows, each a list of numbers", value)
    for row in value:
        for entry in row:
            if not isinstance(entry, numbers.Real) or isinstance(entry, bool):
                raise invalid_type(path, "a matrix of numbers", entry)
            if not math.isfinite(entry) or abs(entry) > MAX_ENTRY:
                raise invalid_value(path, f"a matrix of finite numbers, at most {MAX_ENTRY:g} "
                                    "in magnitude", entry)
    lengths = {len(row) for row in value}
    if len(lengths) != 1 or 0 in lengths:
        raise invalid_value(path, "rows of one (nonzero) length", value)
    matrix = np.array(value, dtype=float)
    if rows is not None and matrix.shape[0] != rows:
        raise invalid_value(path, f"a {rows}-row matrix", _shape(matrix))
    if columns is not None and matrix.shape[1] != columns:
        raise invalid_value(path, f"a {columns}-column matrix", _shape(matrix))
    return matrix


def _check_states(path, rows, other_states: int) -> None:
    """Refuse a loop of more than MAX_LOOP_STATES states from A's row count, before its
    entries are read (``other_states``: the plant's, when this is the controller)."""
    if not isinstance(rows, list):
        return  # _matrix says what is wrong with it
    states = len(rows) + other_states
    if states > MAX_LOOP_STATES:
        together = " (the plant's and the controller's together)" if other_states else ""
        raise invalid_value(f"{path}.A", f"at most {MAX_LOOP_STATES} states in the loop"
                            f"{together}; beyond, the transfer functions of its order behind "
                            "the loop-at-a-time figures lose their digits in double precision",
                            f"{states} states")


def _check_scale(plant: StateSpace, controller: StateSpace) -> None:
    """|A|max^states <= 1e300 for the loop: its characteristic polynomial must fit."""
    states = plant.states + controller.states
    for path, system in (("plant", plant), ("controller", controller)):
        if not system.states:
            continue
        largest = float(np.max(np.abs(system.a)))
        if largest > 1.0 and states * math.log10(largest) > _MAX_DECADES:
            bound = 10.0 ** (_MAX_DECADES / states)
            raise invalid_value(f"{path}.A", f"entries of at most {bound:.3g} in magnitude "
                                f"in a loop of {states} states (the largest to the power of "
                                "the states at most 1e300: the scale of its characteristic "
                                "polynomial)", largest)


def _shape(matrix: np.ndarray) -> str:
    return f"{matrix.shape[0]}×{matrix.shape[1]}"


def _number(path, value) -> float:
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise invalid_type(path, "a number", value)
    return float(value)


def _table(path, value) -> Mapping:
    if not isinstance(value, Mapping):
        raise invalid_type(path, "a table", value)
    return value


def _known_keys(path, table, allowed) -> None:
    for key in table:
        if key not in allowed:
            raise InvalidValueError(f"{path}: unknown key {key!r} (expected one of: "
                                    f"{', '.join(allowed)})")


def _required(path, table, keys, why) -> None:
    for key in keys:
        if key not in table:
            raise InvalidValueError(f"{path}.{key}: missing required key ({why})")
