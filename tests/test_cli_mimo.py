"""`raclab mimo FILE`: the MIMO frozen analysis of a TOML loop file, as text or JSON, and its
one-line errors with exit status 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from raclab import mimo
from raclab._format import jsonable
from raclab.cli import main
from raclab.mimo.config import load_mimo

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "spinning_satellite.toml"
SATELLITE_PLANT = mimo.StateSpace([[0, 10], [-10, 0]], np.eye(2), [[1, 10], [-10, 1]],
                                  np.zeros((2, 2)))
SATELLITE_GAIN = [[1.0, -2.0], [0.0, 1.0]]

# The example with K realized as a one-state system whose DC gain is the static K
# (K(s) = K·10/(s + 10) in each channel): a dynamic controller through the file's A, B, C, D.
DYNAMIC = """
[plant]
A = [[0, 10], [-10, 0]]
B = [[1, 0], [0, 1]]
C = [[1, 10], [-10, 1]]

[controller]
A = [[-10, 0], [0, -10]]
B = [[10, 0], [0, 10]]
C = [[1, -2], [0, 1]]

[analysis]
skew = 0.5
at = "input"
"""


def run(capsys, *argv):
    code = main([str(arg) for arg in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_text_prints_every_section_with_the_library_figures(capsys):
    """The text report shows stability, both loop-at-a-time tables, the four peaks and the
    multiloop disk margins, figures as mimo_margins gives them (six decimals)."""
    code, out, err = run(capsys, "mimo", EXAMPLE)
    assert code == 0 and err == ""
    expected = mimo.mimo_margins(SATELLITE_PLANT, SATELLITE_GAIN)
    assert "closed loop stable: poles -21.000000, -1.000000" in out
    assert "loop at a time at the plant input" in out and "at the plant output" in out
    assert f"{expected.peaks.input_sensitivity.value:.6f}" in out
    lines = out.splitlines()
    alpha = [line for line in lines if line.startswith("alpha, guaranteed")]
    assert alpha == [f"alpha, guaranteed       {expected.disk.alpha_lower_bound:.6f}"] * 2
    assert f"phase margin deg        {expected.disk.phase_margin_deg:.6f}" in lines


def test_json_disk_margin_equals_the_library_result(capsys):
    """--format json holds the results' to_dict(): the input disk margin is mimo_margins'
    one, the output one multiloop_disk_margin's at the output, infinities as strings."""
    code, out, err = run(capsys, "mimo", EXAMPLE, "--format", "json")
    assert code == 0 and err == ""
    data = json.loads(out)
    expected = mimo.mimo_margins(SATELLITE_PLANT, SATELLITE_GAIN)
    output = mimo.multiloop_disk_margin(SATELLITE_PLANT, SATELLITE_GAIN, at="output")
    assert data["input_disk"] == jsonable(expected.disk.to_dict())  # same computation: exact
    assert data["output_disk"] == jsonable(output.to_dict())
    assert data["stability"] == expected.stability.to_dict()
    assert data["input_loops"]["channels"][1]["gain_margin_db"] == "infinity"
    assert data["skew"] == 0.0 and data["at"] == "both"


def test_a_static_gain_file_is_the_gain_matrix():
    """controller.K reads as the static gain D of a stateless controller."""
    loop = load_mimo(EXAMPLE)
    assert loop.controller.states == 0
    np.testing.assert_array_equal(loop.controller.d, SATELLITE_GAIN)
    np.testing.assert_array_equal(loop.plant.d, np.zeros((2, 2)))  # D left out: zeros
    assert loop.sides == ("input", "output")


def test_a_dynamic_controller_and_the_options(tmp_path, capsys):
    """A controller given by A, B, C (D zeros) is analysed with the file's skew, at the
    input only."""
    path = tmp_path / "dynamic.toml"
    path.write_text(DYNAMIC)
    code, out, err = run(capsys, "mimo", path, "--format", "json")
    assert code == 0 and err == ""
    data = json.loads(out)
    controller = mimo.StateSpace(-10 * np.eye(2), 10 * np.eye(2), SATELLITE_GAIN,
                                 np.zeros((2, 2)))
    expected = mimo.mimo_margins(SATELLITE_PLANT, controller, skew=0.5)
    assert data["input_disk"] == jsonable(expected.disk.to_dict())
    assert data["input_loops"] == jsonable(expected.input_loops.to_dict())  # NaN: null
    assert "output_loops" not in data and "output_disk" not in data
    code, out, err = run(capsys, "mimo", path)
    assert "at the plant output" not in out and "(dynamic, 2 states)" in out


@pytest.mark.parametrize("text, message", [
    ("[plant]\nA = [[0]]\nB = [[1]]\nC = [[1]]\n",
     "controller: missing required table"),
    ("[plant]\nA = [[0, 10], [-10, 0]]\nB = [[1, 0, 0]]\nC = [[1, 0], [0, 1]]\n"
     "[controller]\nK = [[1, 0], [0, 1]]\n",
     "plant.B: expected a 2-row matrix, received '1×3'"),
    ("[plant]\nA = [[0]]\nB = [[1]]\nC = [[1]]\n[controller]\nK = [[1, 2]]\n",
     "controller.K: expected a 1-column matrix, received '1×2'"),
    ("[plant]\nA = [[0]]\nB = [[1]]\nC = [[1]]\n[controller]\nK = [[1]]\n"
     "[analysis]\nat = \"middle\"\n",
     "analysis.at: expected \"input\", \"output\" or \"both\", received 'middle'"),
    ("[plant\nA = 1\n", "invalid TOML at line 1"),
])
def test_bad_files_are_one_line_and_exit_2(tmp_path, capsys, text, message):
    """A missing table, a wrong shape, a bad option or a file that is not TOML: one line on
    stderr naming the field, exit status 2, nothing on stdout."""
    path = tmp_path / "loop.toml"
    path.write_text(text)
    code, out, err = run(capsys, "mimo", path)
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith("raclab: error: ")
    assert message in err


def test_plot_writes_a_png(tmp_path, capsys):
    """--plot FILE.png writes the singular-value figure; the printed report is unchanged."""
    figure = tmp_path / "sv.png"
    code, out, err = run(capsys, "mimo", EXAMPLE, "--plot", figure)
    assert code == 0 and err == ""
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, plain, err = run(capsys, "mimo", EXAMPLE)
    assert plain == out


def test_plot_needs_a_png_name(tmp_path, capsys):
    """--plot refuses a name that does not end in .png before any work."""
    code, out, err = run(capsys, "mimo", EXAMPLE, "--plot", tmp_path / "sv.pdf")
    assert code == 2 and "expected a file name ending in .png" in err


def _diagonal_plant(states: int, pole: float = -1.0) -> str:
    """[plant] of ``states`` decoupled modes at ``pole``, one input and one output."""
    rows = ", ".join("[" + ", ".join(str(pole) if i == j else "0" for j in range(states)) + "]"
                     for i in range(states))
    return (f"[plant]\nA = [{rows}]\nB = [{', '.join(['[1]'] * states)}]\n"
            f"C = [[{', '.join(['1'] * states)}]]\n")


@pytest.mark.parametrize("text, message", [
    (_diagonal_plant(400) + "[controller]\nK = [[1]]\n",
     "plant.A: expected at most 60 states in the loop; beyond, the transfer functions of its "
     "order behind the loop-at-a-time figures lose their digits in double precision, "
     "received '400 states'"),
    (_diagonal_plant(55) + "[controller]\nA = " + str([[-1.0 if i == j else 0.0 for j in range(10)]
                                                      for i in range(10)])
     + "\nB = " + str([[1.0]] * 10) + "\nC = " + str([[1.0] * 10]) + "\n",
     "controller.A: expected at most 60 states in the loop (the plant's and the controller's "
     "together); beyond"),
    ("[plant]\nA = [[0, 1e300], [-1e300, 0]]\nB = [[1, 0], [0, 1]]\nC = [[1, 0], [0, 1]]\n"
     "[controller]\nK = [[1, 0], [0, 1]]\n",
     "plant.A: expected a matrix of finite numbers, at most 1e+100 in magnitude, received 1e+300"),
    (_diagonal_plant(40, -1e10) + "[controller]\nK = [[1]]\n",
     "plant.A: expected entries of at most 3.16e+07 in magnitude in a loop of 40 states"),
    (_diagonal_plant(1) + "[controller]\nK = [[1]]\n# " + "x" * (4 * 2 ** 20) + "\n",
     "loop.toml: expected a MIMO loop file of at most 4,194,304 bytes, received a longer one"),
], ids=["400 states", "65 states with the controller's", "1e300 entries", "1e10 in 40 states",
        "a file of 4 MiB"])
def test_a_loop_beyond_the_limits_is_refused_before_any_work(tmp_path, capsys, text, message):
    """A 2,000-state plant worked 66 s and ran out of memory, a 400-state one printed
    warnings, 1e300 entries ended on an internal `den`: each is refused on the field the
    user wrote, before the analysis."""
    path = tmp_path / "loop.toml"
    path.write_text(text)
    code, out, err = run(capsys, "mimo", path)
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert message in err, err
