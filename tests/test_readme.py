"""The README's promises: two quick-start commands, CI runs the second, examples print what
is shown."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.S)


def quick_start() -> list[str]:
    section = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return [b.strip() for b in re.findall(r"```bash\n(.*?)```", section, flags=re.S)]


def test_quick_start_is_two_commands():
    """The quick start is exactly two commands: install + benchmark, install + tests."""
    commands = quick_start()
    assert len(commands) == 2 and all("\n" not in c for c in commands)
    assert "pip install" in commands[0] and "raclab benchmark" in commands[0]
    assert "pip install" in commands[1] and "pytest" in commands[1]


def test_ci_runs_the_readme_test_command():
    """.ci/run ends with the README's test command, verbatim."""
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1].strip() == quick_start()[1]


def python_examples() -> list[tuple[str, str]]:
    """(code, the output shown for it): each python block and the ```text block after it, with
    at most one line of prose between ("It prints:")."""
    return re.findall(r"```python\n(.*?)```\n\n(?:[^`\n]+\n\n)?```text\n(.*?)```", README,
                      flags=re.S)


def test_every_python_example_shows_its_output():
    """No python block of the README is left without the output it prints."""
    assert len(python_examples()) == len(blocks("python"))


@pytest.mark.parametrize("code, shown", python_examples(),
                         ids=[f"example-{i}" for i in range(len(python_examples()))])
def test_python_examples_print_what_is_shown(code, shown):
    """Every python block runs as written and prints, line for line, the output shown under it."""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    printed = [line.rstrip() for line in done.stdout.rstrip().splitlines()]
    assert printed == [line.rstrip() for line in shown.rstrip().splitlines()]


def console_commands() -> list[tuple[str, str]]:
    """(command, the output lines shown under it) for every `$ raclab ...` in the README."""
    return [(command, "\n".join(shown)) for block in blocks("console")
            for command, shown in _commands(block.strip().splitlines(), "$ raclab")]


def _commands(lines, prefix):
    """(command, the lines under it up to the next ``$ ``) for each line starting ``prefix``."""
    out = []
    for i, line in enumerate(lines):
        if line.startswith(prefix):
            shown = []
            for following in lines[i + 1:]:
                if following.startswith("$ "):
                    break
                shown.append(following)
            out.append((line[2:], shown))
    return out


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """One directory for all the examples, with the repository's examples at hand: nothing
    is written into the checkout."""
    path = tmp_path_factory.mktemp("readme")
    (path / "examples").symlink_to(ROOT / "examples")
    # the stores the examples read, made here: pytest-xdist may run a summary's test on
    # another worker than the sweep's (a sweep rerun into its store only verifies it)
    for command in [c for c, _ in console_commands()] + [c for c, _ in text_excerpts()]:
        argv = shlex.split(command)[1:]
        if argv[:1] == ["sweep"] and "--out" in argv:
            subprocess.run([sys.executable, "-m", "raclab", *argv], capture_output=True,
                           cwd=path, check=True)
    return path


@pytest.mark.parametrize("command, shown", console_commands())
def test_cli_examples_run_and_print_what_is_shown(command, shown, workdir):
    """Every `$ raclab` example runs; where output is shown, it is what the command prints."""
    argv = shlex.split(command)[1:]
    done = subprocess.run([sys.executable, "-m", "raclab", *argv], capture_output=True, text=True,
                          cwd=workdir)
    if "error:" in shown:
        assert done.returncode == 2 and done.stderr.strip() == shown.strip()
    else:
        assert done.returncode == 0, done.stderr
        if shown:
            assert done.stdout.strip() == shown.strip()


def text_excerpts() -> list[tuple[str, list[str]]]:
    """(command, lines) for every `$ raclab ...` line of a ```text block: the lines under it
    are an excerpt of what it prints (none: it only runs), `...` standing for lines left
    out."""
    out = []
    for block in blocks("text"):
        lines = block.rstrip().splitlines()
        if lines and lines[0].startswith("$ raclab "):
            out += _commands(lines, "$ raclab ")
    return out


@pytest.mark.parametrize("command, excerpt", text_excerpts())
def test_text_excerpts_are_what_the_commands_print(command, excerpt, workdir):
    """Every README excerpt of a command's output is in its output: each run of lines
    between `...` appears, line for line and in order."""
    argv = shlex.split(command)[1:]
    done = subprocess.run([sys.executable, "-m", "raclab", *argv], capture_output=True, text=True,
                          cwd=workdir)
    assert done.returncode in (0, 1), done.stderr
    printed = [line.rstrip() for line in done.stdout.splitlines()]
    runs, current = [], []
    for line in excerpt:
        if line.strip() == "...":
            if current:
                runs.append(current)
            current = []
        else:
            current.append(line.rstrip())
    if current:
        runs.append(current)
    position = 0
    for run in runs:
        found = next((i for i in range(position, len(printed) - len(run) + 1)
                      if printed[i:i + len(run)] == run), None)
        assert found is not None, f"not printed by `{command}` (after line {position}):\n" + \
            "\n".join(run)
        position = found + len(run)


def test_the_no_reserve_table_is_the_figure_senses():
    """The README's table of which direction is worse lists every figure of
    raclab.requirements.FIGURE_SENSE with its sense, and the value a frozen loop that is not
    stable gets is without_reserve's."""
    from raclab.requirements import FIGURE_SENSE, without_reserve

    rows = {}
    for line in README.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[1] in ("smaller", "larger"):
            for name in re.findall(r"`([a-z_]+)`", cells[0]):
                rows[name] = (cells[1], cells[2])
    for prefix in ("sensor_", "actuator_"):  # written as prefixes of small_gain_index
        rows[f"{prefix}small_gain_index"] = rows["small_gain_index"]
    rows = {name: row for name, row in rows.items() if not name.endswith("_")}
    assert set(rows) == set(FIGURE_SENSE)
    for name, (worse, value) in rows.items():
        assert worse == ("smaller" if FIGURE_SENSE[name] == "min" else "larger"), name
        assert value.startswith("inf" if without_reserve(name) == float("inf") else "0"), name
