"""The `raclab` command: parse, call the library, print. Bad input: one line, exit 2."""

from __future__ import annotations

import argparse
import contextlib
import difflib
import json
import math
import os
import re
import sys
import warnings
from pathlib import Path

import numpy as np

from . import _interrupt
from ._files import replaced
from ._format import cell, fixed6, jsonable
from ._version import __version__
from .errors import InvalidValueError, RaclabError, invalid_value
from .lti import TransferFunction
from .margins import CROSSOVER_FLOOR, LoopMargins, loop_margins
from .status import RunStatus

BENCHMARKS = ("actuator-poles", "rohrs", "ghv-lateral")
FORMATS = ("table", "csv", "json")


class _UsageError(Exception):
    """A command-line mistake; printed as one line with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse would print usage and a traceback-free 2 lines
        wrong = re.match(r".*invalid choice: '([^']*)' \(choose from (.*)\)$", message)
        if wrong:
            message += _did_you_mean(wrong.group(1), re.findall(r"'([^']*)'", wrong.group(2)))
        raise _UsageError(message)


def _did_you_mean(word: str, choices) -> str:
    """`` (did you mean 'X'?)`` for the closest of ``choices`` to a mistyped ``word``."""
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.7)
    return f" (did you mean {close[0]!r}?)" if close else ""


def main(argv: list[str] | None = None) -> int:
    """Run one command; return its exit status (0 done, 1 a check failed, 2 an error).

    Every failure is one line on stderr, also those of the environment (a full disk, an
    unwritable path, memory). Warnings are one line each. Ctrl-C is handled by the
    executable (:mod:`raclab._main`): one line and status 130."""
    parser = _build_parser()
    with warnings.catch_warnings():
        warnings.showwarning = _one_line_warning
        try:
            args = parser.parse_args(argv)
            if not hasattr(args, "run"):
                parser.print_help()
                return 0
            return args.run(args)
        except (_UsageError, RaclabError) as error:
            return _fail(str(error))
        except BrokenPipeError:
            return 0
        except OSError as error:  # the environment: disk full, permissions, a path under a file
            where = f"{error.filename}: " if error.filename else ""
            return _fail(f"{where}{error.strerror or error}")
        except MemoryError:
            return _fail("out of memory: reduce the horizon, the step count or the sweep size")
        except RecursionError:
            return _fail("input nested too deeply to evaluate")
        except Exception as error:  # a bug: one line still, the traceback on request
            if os.environ.get("RACLAB_TRACEBACK"):
                raise
            return _fail(f"internal error (a bug in raclab; please report it, and set "
                         f"RACLAB_TRACEBACK=1 for the traceback): {type(error).__name__}: "
                         f"{error}")


def _fail(message: str) -> int:
    text = " ".join(message.split())  # one line, whatever the library's message held
    print(f"raclab: error: {text}", file=sys.stderr)
    return 2


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    text = " ".join(str(message).split())
    print(f"raclab: warning: {text}", file=sys.stderr)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="raclab", description="Robust adaptive control: MRAC simulation "
                     "and exact frozen-loop margins.")
    parser.add_argument("--version", action="version", version=f"raclab {__version__}")
    commands = parser.add_subparsers(title="commands", parser_class=_Parser)

    bench = commands.add_parser("benchmark", help="run the specification's benchmark",
                                description="The actuator-poles benchmark of the spec "
                                "(section 9): a robustified and an aggressive adaptive law.")
    bench.add_argument("name", nargs="?", default="actuator-poles",
                       help="benchmark to run: actuator-poles (default), rohrs, or ghv-lateral "
                       "(a two-input hypersonic-vehicle lateral axis, Wiese et al. 2015)")
    bench.add_argument("--format", default="table", help="table, csv or json")
    for option, (default, text) in _ACTUATOR_POLES_OPTIONS.items():
        # None: not given (the default then applies), so that an option the chosen
        # benchmark does not take can be refused
        bench.add_argument(option, type=_number, default=None, help=f"{text} "
                           f"(default {default:g})")
    bench.add_argument("--dt", type=_number, default=None,
                       help="step (s): forward Euler, default 0.0005; rohrs: RK4, default 0.001")
    bench.add_argument("--gamma", type=_numbers, default=None,
                       help="adaptation gain(s), comma separated: replaces the two spec cases "
                       "by one row per value")
    bench.add_argument("--sigma", type=_numbers, default=None,
                       help="sigma-modification rate(s), comma separated (with --gamma)")
    bench.add_argument("--trajectory", action="store_true",
                       help="actuator-poles: also freeze the loop along each run and report the "
                       "worst frozen margins and when they occur")
    _add_report_options(bench, "actuator-poles: ")
    bench.set_defaults(run=_run_benchmark)

    sim = commands.add_parser("simulate", help="simulate a scenario file (TOML)",
                              description="Simulate the adaptive loop a TOML scenario describes "
                              "(schema: docs/scenario.md).")
    sim.add_argument("scenario", help="path to the scenario .toml file")
    sim.add_argument("--format", default="table", help="table, csv or json")
    sim.add_argument("--trajectory", action="store_true",
                     help="also report the frozen margins along the run")
    sim.add_argument("--at", default="input", metavar="SIDE",
                     help="with --trajectory, for a multi-input loop: break the frozen loop at "
                     "the plant 'input' (default) or at its 'output' (the measured states)")
    _add_report_options(sim)
    sim.set_defaults(run=_run_simulate)

    margins = commands.add_parser("margins", help="exact margins of a loop L(s)",
                                  description="Every field of LoopMargins for L(s) = "
                                  "num/den · e^{-s·delay} in negative feedback.")
    margins.add_argument("--num", required=True, type=_numbers,
                         help='numerator coefficients, highest power first, e.g. "25"')
    margins.add_argument("--den", required=True, type=_numbers,
                         help='denominator coefficients, e.g. "1 10 10 10"')
    margins.add_argument("--delay", type=_number, default=0.0,
                         help="loop delay in seconds (default 0)")
    margins.add_argument("--skew", type=_number, default=0.0,
                         help="disk-margin skew in [-1, 1] (default 0, balanced)")
    margins.add_argument("--crossover-floor", type=_number, default=CROSSOVER_FLOOR,
                         help="with a delay, phase crossovers are listed where |L| is at least "
                         f"this (default {CROSSOVER_FLOOR:g})")
    margins.add_argument("--format", default="table", help="table or json")
    margins.set_defaults(run=_run_margins)

    mimo = commands.add_parser("mimo", help="frozen analysis of a MIMO loop file (TOML)",
                               description="Closed-loop stability, loop-at-a-time margins, "
                               "σ_max peaks of S and T and the multiloop disk margin of the MIMO "
                               "loop u = -K y a TOML file describes ([plant], [controller], "
                               "optional [analysis]; see raclab.mimo.config.load_mimo).")
    mimo.add_argument("file", help="path to the MIMO loop .toml file")
    mimo.add_argument("--format", default="text", help="text or json")
    mimo.add_argument("--plot", type=_png_file, default=None, metavar="FILE.png",
                      help="also write the singular values of S and T over frequency (at the "
                      "plant input, or its output when [analysis] at = \"output\")")
    mimo.set_defaults(run=_run_mimo)

    design = commands.add_parser("design", help="design quantities from the frozen family",
                                 description="Design checks over the frozen controller family "
                                 "(spec section 8, Problem 5).")
    design_commands = design.add_subparsers(title="design commands", parser_class=_Parser)
    design.set_defaults(run=_design_without_command)
    projection = design_commands.add_parser(
        "projection", help="largest projection bound k_max meeting margin requirements",
        description="The largest k_max such that every frozen loop with k in [k_min, k_max] "
        "meets the requirements (exact margins; spec Problem 5).")
    projection.add_argument("--benchmark", default="actuator-poles",
                            help="loop to design for: actuator-poles (default)")
    for option, text in (
            ("--pm-min-deg", "phase reserve min |PM_i| >= this (deg)"),
            ("--gm-min-db", "two-sided gain reserve >= this (dB)"),
            ("--rho-max", "small-gain index sup|T0 Dm| <= this (< 1)"),
            ("--ms-max", "peak sensitivity Ms <= this (> 1)"),
            ("--delay-margin-min-s", "delay margin >= this (s)"),
            ("--disk-margin-min", "disk margin alpha >= this")):
        projection.add_argument(option, type=_number, default=None, help=text)
    projection.add_argument("--k-min", type=_number, default=0.0,
                            help="lower projection bound (default 0)")
    projection.add_argument("--search-max", type=_number, default=100.0,
                            help="upper end of the search for k_max (default 100)")
    for option, default, text in (
            ("--a", 1.0, "plant pole a"), ("--am", 2.0, "reference model pole a_m"),
            ("--bm", 2.0, "reference model gain b_m"),
            ("--tau1", 0.05, "first actuator time constant (s)"),
            ("--tau2", 0.02, "second actuator time constant (s)")):
        projection.add_argument(option, type=_number, default=default,
                                help=f"{text} (default {default:g})")
    projection.add_argument("--format", default="table", help="table or json")
    projection.set_defaults(run=_run_design)

    check = commands.add_parser(
        "check", help="run the spec's analysis workflow on a scenario: PASS/FAIL with hints",
        description="The robust-adaptive analysis workflow (spec section 10) on a TOML scenario: "
        "uncertainty, boundedness, projected set, frozen family over it, nonlinear simulation and "
        "frozen margins along the run, each held to the scenario's [requirements]. Exit status 0 "
        "when every criterion passes, 1 when one fails, 2 for bad input.")
    check.add_argument("scenario", help="path to the scenario .toml file")
    check.add_argument("--format", default="table", help="table or json")
    _add_report_options(check)
    check.set_defaults(run=_run_check)
    _add_sweep_parser(commands)
    return parser


# -- argument types (argparse prefixes the option's name to these messages) -------------------
def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, received {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, received {text!r}")
    return value


def _numbers(text: str) -> list[float]:
    parts = text.replace(",", " ").split()
    try:
        values = [float(part) for part in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by spaces or commas, received {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected one or more finite numbers, received {text!r}")
    return values


def _checked_format(value: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise invalid_value("--format", " or ".join(allowed), value)
    return value


# -- reports: --report FILE.html and --save-figures DIR (raclab.report) ----------------------
def _add_report_options(parser, prefix: str = "") -> None:
    parser.add_argument("--report", type=_report_file, default=None, metavar="FILE.html",
                        help=f"{prefix}also write a self-contained HTML report (figures inline, "
                        "no network resources)")
    parser.add_argument("--save-figures", type=_figure_directory, default=None, metavar="DIR",
                        help=f"{prefix}also save the report's figures to DIR as PNG and SVG "
                        "(created when missing)")


def _report_file(text: str) -> Path:
    # checked before any work is done, so a typo costs no simulation
    path = Path(text)
    if path.suffix.lower() not in (".html", ".htm"):
        raise argparse.ArgumentTypeError(f"expected a file name ending in .html, received {text!r}")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"expected a file, received the directory {text!r}")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"expected a file in an existing directory, received "
                                         f"{text!r} ({str(path.parent)!r} is not a directory)")
    return path


def _png_file(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() != ".png":
        raise argparse.ArgumentTypeError(f"expected a file name ending in .png, received {text!r}")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"expected a file in an existing directory, received "
                                         f"{text!r} ({str(path.parent)!r} is not a directory)")
    return path


def _figure_directory(text: str) -> Path:
    path = Path(text)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise argparse.ArgumentTypeError(f"expected a directory (or one that can be made), "
                                         f"received {text!r} ({str(existing)!r} is a file)")
    return path


def _reports():
    from . import report  # imported when a report is asked for: it draws with matplotlib

    return report


def _write_report(args, build) -> None:
    """Build the report (``build()``) and write what --report/--save-figures ask for.

    Called before the command prints, so a failure leaves stdout empty; the command's own
    output and exit status are the same with or without these options.
    """
    if args.report is None and args.save_figures is None:
        return
    try:
        report = build()
    except ImportError as error:  # matplotlib missing from a minimal install
        raise invalid_value("--report", "matplotlib installed (pip install 'matplotlib>=3.7')",
                            str(error)) from None
    for option, target, write in (("--report", args.report, report.write),
                                  ("--save-figures", args.save_figures, report.save_figures)):
        if target is not None:
            with _written(option, target):
                write(target)


@contextlib.contextmanager
def _written(option: str, target):
    """An OSError while ``option`` writes ``target``: one line naming both, and the reason."""
    try:
        yield
    except OSError as error:
        raise InvalidValueError(f"{option}: expected a path raclab can write, received "
                                f"{str(target)!r} ({error.strerror or error})") from None


# -- benchmark --------------------------------------------------------------------------------
# the actuator-poles benchmark's own options: option -> (default, help)
_ACTUATOR_POLES_OPTIONS = {
    "--a": (1.0, "plant pole a in x' = -a x + z2 + d"),
    "--am": (2.0, "reference model pole a_m"),
    "--bm": (2.0, "reference model gain b_m"),
    "--tau1": (0.05, "first actuator time constant (s)"),
    "--tau2": (0.02, "second actuator time constant (s)"),
    "--t-final": (20.0, "horizon (s)"),
    "--u-max": (30.0, "control limit |u| <= u_max"),
    "--k-min": (0.0, "lower projection bound of k and kr"),
    "--k-max": (10.0, "upper projection bound of k and kr"),
}


def _option(args, option: str):
    """The value of an actuator-poles option: given, or its default."""
    value = getattr(args, option.lstrip("-").replace("-", "_"))
    return _ACTUATOR_POLES_OPTIONS[option][0] if value is None else value


def _run_benchmark(args) -> int:
    from .benchmarks import actuator_poles

    if args.name not in BENCHMARKS:
        raise _UsageError(f"benchmark: expected {' or '.join(BENCHMARKS)}, received {args.name!r}"
                          + _did_you_mean(args.name, BENCHMARKS))
    fmt = _checked_format(args.format, FORMATS)
    if args.name != "actuator-poles":
        given = [option for option in _ACTUATOR_POLES_OPTIONS
                 if getattr(args, option.lstrip("-").replace("-", "_")) is not None]
        given += [option for option, value in (("--gamma", args.gamma), ("--sigma", args.sigma),
                                               ("--report", args.report),
                                               ("--save-figures", args.save_figures))
                  if value is not None]
        if args.trajectory:
            given.append("--trajectory")
        if given:
            raise invalid_value(given[0], f"an option of the {args.name} benchmark (it takes "
                                "--dt and --format; the others are the actuator-poles "
                                "benchmark's)", f"given with {args.name}")
        return (_run_rohrs if args.name == "rohrs" else _run_ghv_lateral)(args, fmt)
    shared = dict(a=_option(args, "--a"), am=_option(args, "--am"), bm=_option(args, "--bm"),
                  tau1=_option(args, "--tau1"), tau2=_option(args, "--tau2"),
                  dt=5e-4 if args.dt is None else args.dt, t_final=_option(args, "--t-final"),
                  u_max=_option(args, "--u-max"),
                  k_bounds=(_option(args, "--k-min"), _option(args, "--k-max")))
    if args.gamma is None and args.sigma is None:
        table = actuator_poles.run_cases(**shared)
    else:
        gamma = np.asarray(args.gamma if args.gamma is not None else [8.0])
        sigma = np.asarray(args.sigma if args.sigma is not None else [0.15])
        if gamma.size > 1 and sigma.size > 1 and gamma.size != sigma.size:
            raise invalid_value("--gamma/--sigma", "lists of equal length (or one of length 1)",
                                f"{gamma.size} and {sigma.size} values")
        gamma, sigma = np.broadcast_arrays(gamma, sigma)
        names = [f"gamma={g:g};sigma={s:g}" for g, s in zip(gamma, sigma)]
        table = actuator_poles.run(**shared, gamma=gamma, sigma=sigma, names=names)
    trajectories = _benchmark_trajectories(table) if args.trajectory else None
    _write_report(args, lambda: _reports().benchmark_report(table))
    if fmt == "csv":
        sys.stdout.write(table.to_csv(_frozen_columns(trajectories)))
    elif fmt == "json":
        if trajectories:
            data = json.loads(table.to_json())
            data["frozen_trajectory"] = {name: summary.to_dict() for name, summary in trajectories}
            print(json.dumps(jsonable(data), indent=2, allow_nan=False))
        else:
            print(table.to_json(indent=2))
    else:
        print(_benchmark_table(table))
        if trajectories:
            print()
            print(_summaries_table(trajectories))
        print()
        print(_interpretation(table))
    return 0


def _benchmark_trajectories(table):
    """Each row rerun through the general engine (same figures) and frozen along the run."""
    from .benchmarks import actuator_poles
    from .frozen import frozen_trajectory
    from .simulate import simulate

    loops = [actuator_poles.adaptive_loop(
        gamma=float(table.gamma[i]), sigma=float(table.sigma[i]), a=float(table.a[i]),
        am=float(table.am[i]), bm=float(table.bm[i]), tau1=float(table.tau1[i]),
        tau2=float(table.tau2[i]), k_bounds=(float(table.k_lower[i]), float(table.k_upper[i])),
        u_max=float(table.u_max[i])) for i in range(len(table))]
    result = simulate(loops, t_final=float(table.t_final[0]), dt=float(table.dt[0]))
    return [(str(table.case[i]), frozen_trajectory(loops[i], result, index=i).summary())
            for i in range(len(table))]


_SUMMARY_ROWS = (
    ("worst_phase_reserve_deg", "worst_phase_reserve_at_s", "worst frozen phase reserve (deg)"),
    ("worst_gain_reserve_db", "worst_gain_reserve_at_s", "worst frozen gain reserve (dB)"),
    ("worst_delay_margin_s", "worst_delay_margin_at_s", "worst frozen delay margin (s)"),
    ("worst_peak_sensitivity", "worst_peak_sensitivity_at_s", "worst Ms"),
    ("worst_small_gain_index", "worst_small_gain_index_at_s", "worst small-gain index rho"),
)


def _summaries_table(trajectories) -> str:
    lines = ["Frozen loop along each run (value @ time):"]
    names = [name for name, _ in trajectories]
    width = max(len(label) for *_, label in _SUMMARY_ROWS) + 2
    cell = max(24, max(len(n) for n in names) + 2)
    lines.append(" " * width + "".join(n.rjust(cell) for n in names))
    for value, when, label in _SUMMARY_ROWS:
        cells = [f"{fixed6(getattr(s, value))} @ {getattr(s, when):.3f} s" for _, s in trajectories]
        lines.append(label.ljust(width) + "".join(c.rjust(cell) for c in cells))
    cells = [f"{fixed6(s.crossover_min_rad_s)}..{fixed6(s.crossover_max_rad_s)}" for _, s in trajectories]
    lines.append("gain crossover range (rad/s)".ljust(width) + "".join(c.rjust(cell) for c in cells))
    cells = ["never" if math.isnan(s.first_frozen_unstable_at_s) else f"{s.first_frozen_unstable_at_s:.3f} s"
             for _, s in trajectories]
    lines.append("frozen loop first unstable".ljust(width) + "".join(c.rjust(cell) for c in cells))
    return "\n".join(lines)


def _frozen_columns(trajectories) -> dict:
    """The frozen summaries as extra CSV columns (``frozen_<field>``, one value per row), so
    that a CSV stream stays one table."""
    if not trajectories:
        return {}
    keys = list(trajectories[0][1].to_dict())
    return {f"frozen_{key}": [summary.to_dict()[key] for _, summary in trajectories]
            for key in keys}


def _run_rohrs(args, fmt: str) -> int:
    from .benchmarks import rohrs

    table = rohrs.run(dt=rohrs.DT if args.dt is None else args.dt)
    if fmt == "json":
        print(table.to_json())
    elif fmt == "csv":
        sys.stdout.write(table.to_csv())
    else:
        print("Rohrs counterexample (Rohrs, Valavani, Athans & Stein 1985): plant "
              "2/(s+1)·229/(s²+30s+229), model 3/(s+3), u = k_r r + k_y y, γ = 1; "
              f"{table.rows[0].method.upper()} at dt = {table.rows[0].dt:g} s")
        header = f"{'case':15s}{'law':8s}{'status':10s}{'diverged at':>13s}{'frozen unstable':>17s}" \
                 f"{'final k_r':>12s}{'final k_y':>12s}{'min k_y':>11s}"
        print(header)
        for row in table.rows:
            div = "-" if math.isnan(row.diverged_at_s) else f"{row.diverged_at_s:.2f} s"
            fro = "never" if math.isnan(row.frozen_unstable_at_s) else f"{row.frozen_unstable_at_s:.2f} s"
            print(f"{row.case:15s}{row.law:8s}{row.status:10s}{div:>13s}{fro:>17s}"
                  f"{row.final_k_r:12.4f}{row.final_k_y:12.4f}{row.min_k_y:11.4f}")
        print()
        print(_ROHRS_MECHANISM)
    return 0


def _run_ghv_lateral(args, fmt: str) -> int:
    from .benchmarks import ghv_lateral

    table = ghv_lateral.run(dt=ghv_lateral.DT if args.dt is None else args.dt)
    if fmt == "json":
        print(table.to_json())
    elif fmt == "csv":
        sys.stdout.write(table.to_csv())
    else:
        published = ghv_lateral.PUBLISHED
        print("GHV lateral axis, Mach 6 (Wiese, Annaswamy, Muse, Bolender & Lavretsky, AIAA JGCD "
              "2015): 2 inputs (aileron, rudder), LQR baseline; singular-value margins at the "
              f"plant input; published: GM [{published['gain_margin_lower_db']:g}, "
              f"{published['gain_margin_upper_db']:g}] dB, PM {published['phase_margin_deg']:g} deg")
        print(f"{'case':11s}{'GM low dB':>10s}{'GM up dB':>10s}{'PM deg':>8s}{'union low':>11s}"
              f"{'rms |e|':>11s}{'worst disk α':>14s}{'worst PM':>10s}{'worst ρ':>9s}"
              f"{'status':>8s}")
        for row in table.rows:
            rms = "-" if math.isnan(row.rms_error) else f"{row.rms_error:.3e}"  # not run
            print(f"{row.case:11s}{row.gain_margin_lower_db:10.2f}{row.gain_margin_upper_db:10.2f}"
                  f"{row.phase_margin_deg:8.2f}{row.union_gain_margin_lower_db:11.2f}{rms:>11s}"
                  f"{row.worst_disk_margin:14.4f}{row.worst_phase_margin_deg:10.2f}"
                  f"{row.worst_small_gain_index:9.3f}{row.status:>8s}")
        print("\npublished: the paper's design (Λ = I, no actuator), analysed frozen (its plant "
              "follows the model exactly: nothing to run). baseline and adaptive: "
              f"Λ = {ghv_lateral.EFFECTIVENESS:g}·I and actuators ω_n = {ghv_lateral.ACTUATOR.wn:g} "
              f"rad/s, ζ = {ghv_lateral.ACTUATOR.zeta:g} (the paper's scenario); adaptive: "
              f"raclab's state-feedback MRAC, Γ = {ghv_lateral.GAMMA:g}, 45° bank command. The "
              "worst figures are of the frozen loop along each run. GM low/up: the guaranteed "
              "interval (the S or the T interval); union low: the lower end of their union, "
              "the paper's form, which is no guarantee (gains from both ends at once can "
              "destabilise).")
    return 0


_ROHRS_MECHANISM = """What happens:
- At 16.1 rad/s the unmodeled mode 229/(s²+30s+229) turns the true plant's phase past −180°.
  A reference (or output noise) with energy there makes the gradient law push k_y negative:
  the frozen loop L = −k_y·P(s) keeps positive margins while −k_y grows, then loses stability
  once −k_y passes 17.03 (Routh), and the adaptive loop bursts right after.
- With a constant reference and no noise nothing excites the mode: the plain law settles.
- Leakage (σ-modification, −σθ̂) and e-modification (−ν|e|γθ̂) stop the drift: bounded
  parameters in every case, at the price of a small tracking bias.
- The frozen margins were acceptable until just before the burst: they are diagnostics, not a
  proof of stability for the time-varying loop (spec section 5)."""


def _run_simulate(args) -> int:
    from .config import load_scenario
    from .frozen import frozen_trajectory
    from .loops import MultiInputLoop

    fmt = _checked_format(args.format, FORMATS)
    scenario = load_scenario(args.scenario)
    result = scenario.simulate()
    summary = result.summary(0)
    multi_input = isinstance(scenario.loop, MultiInputLoop)
    if args.at not in ("input", "output"):
        raise invalid_value("--at", "'input' or 'output'", args.at)
    if args.at == "output" and not (args.trajectory and multi_input):
        raise invalid_value("--at", "'output' only with --trajectory of a multi-input scenario "
                            "(a single-input loop has one loop to break)", "output " + (
                                "without --trajectory" if not args.trajectory
                                else "for a single-input scenario"))
    trajectory = None
    if args.trajectory and multi_input:  # the MIMO figures of a multi-input loop
        from .frozen_mimo import frozen_mimo_trajectory

        trajectory = frozen_mimo_trajectory(scenario.loop, result, at=args.at).summary()
    elif args.trajectory:
        trajectory = frozen_trajectory(scenario.loop, result).summary()
    _write_report(args, lambda: _reports().simulation_report(scenario, result))
    if fmt == "json":
        data = {"name": scenario.name, "summary": summary}
        if trajectory is not None:
            data["frozen_trajectory"] = trajectory.to_dict()
        print(json.dumps(jsonable(data), indent=2, allow_nan=False))
    elif fmt == "csv":
        columns = {**{key: [value] for key, value in summary.items()},
                   **_frozen_columns([(scenario.name, trajectory)] if trajectory else [])}
        print("scenario," + ",".join(columns))
        print(scenario.name + "," + ",".join(cell(values[0]) for values in columns.values()))
    else:
        print(f"{scenario.name}: {scenario.description}".rstrip(": "))
        for key, value in summary.items():
            print(f"{key:32s} {value if isinstance(value, str) else fixed6(value)}")
        if trajectory is not None and multi_input:
            print(f"\nFrozen MIMO loop along the run (at the plant {args.at}; worst value, "
                  "when, which channel):")
            for key, value in trajectory.to_dict().items():
                print(f"{key:40s} {fixed6(value) if isinstance(value, float) else value}")
        elif trajectory is not None:
            print()
            print(_summaries_table([(scenario.name, trajectory)]))
    return 0


_BENCHMARK_ROWS = (
    ("rms_error", "RMS tracking error"),
    ("max_error", "max |e|"),
    ("rms_control", "RMS control"),
    ("max_k", "peak feedback estimate k"),
    ("max_kr", "peak feedforward estimate kr"),
    ("final_k", "final k"),
    ("final_kr", "final kr"),
    ("phase_margin_deg_at_max_k", "frozen phase margin at peak k (deg)"),
    ("gain_margin_db_at_max_k", "frozen gain margin at peak k (dB)"),
    ("small_gain_index_at_max_k", "small-gain index sup|Dm T0| at peak k"),
    ("status", "status"),
)


def _benchmark_table(table) -> str:
    names = list(table.case)
    label_width = max(len(label) for _, label in _BENCHMARK_ROWS)
    widths = [max(12, len(name)) for name in names]
    lines = [f"actuator-poles benchmark (spec section 9): a={table.a[0]:g}, tau1={table.tau1[0]:g} s, "
             f"tau2={table.tau2[0]:g} s, dt={table.dt[0]:g} s, t_final={table.t_final[0]:g} s",
             "  ".join([" " * label_width] + [n.rjust(w) for n, w in zip(names, widths)])]
    for column, label in _BENCHMARK_ROWS:
        cells = []
        for value, width in zip(getattr(table, column), widths):
            cells.append(str(value).rjust(width) if column == "status"
                         else fixed6(float(value)).rjust(width))
        lines.append("  ".join([label.ljust(label_width)] + cells))
    return "\n".join(lines)


def _interpretation(table) -> str:
    """What the rows show, in the spec's reading (section 16), with this run's numbers; a
    diverged row proves nothing, so only the rows that ran to the end are read."""
    lines = ["What the numbers show:"]
    diverged = [str(name) for name, status in zip(table.case, table.status) if status != RunStatus.OK]
    ok = np.flatnonzero(np.asarray(table.status) == RunStatus.OK)
    if diverged:
        lines.append(f"- Diverged: {', '.join(diverged)}. Their metrics cover the time before the "
                     "divergence and their frozen figures are no reserve: nothing below is said "
                     "of them.")
    if ok.size == 0:
        return "\n".join(lines)
    if ok.size >= 2:
        low = int(ok[np.argmin(table.max_k[ok])])
        high = int(ok[np.argmax(table.max_k[ok])])
        at_limit = " (the projection limit)" if table.max_k[high] >= table.k_upper[high] else ""
        lines.append(
            f"- {table.case[low]} keeps the peak feedback gain at {table.max_k[low]:.3f}; "
            f"{table.case[high]} drives it to {table.max_k[high]:.3f}{at_limit}.")
        lines.append(
            f"- The larger gain pushes the frozen crossover toward the neglected actuator poles: "
            f"phase margin {table.phase_margin_deg_at_max_k[low]:.1f} -> "
            f"{table.phase_margin_deg_at_max_k[high]:.1f} deg, gain margin "
            f"{table.gain_margin_db_at_max_k[low]:.1f} -> {table.gain_margin_db_at_max_k[high]:.1f} dB, "
            f"small-gain index {table.small_gain_index_at_max_k[low]:.3f} -> "
            f"{table.small_gain_index_at_max_k[high]:.3f}.")
        lines.append(
            f"- Tracking and effort follow: RMS error {table.rms_error[low]:.3f} vs "
            f"{table.rms_error[high]:.3f}, RMS control {table.rms_control[low]:.3f} vs "
            f"{table.rms_control[high]:.3f}.")
    certified = np.all(table.small_gain_index_at_max_k[ok] < 1.0)
    every = "Every row" if ok.size == len(table) else "Every row that ran to the end"
    lines.append(
        f"- {every} keeps sup|Dm T0| < 1 at its peak gain: a sufficient frozen-loop certificate "
        "against the neglected poles." if certified else
        "- Some row has sup|Dm T0| >= 1 at its peak gain: the small-gain certificate is lost.")
    lines.append(
        "- Frozen margins describe one LTI loop with the estimates held still. They are "
        "diagnostics, not a proof: the adaptive loop is time varying, and its stability rests on "
        "the Lyapunov argument, bounded parameter rates and the projection set. Positive frozen "
        "margins in the aggressive case do not contradict its worse transient behaviour.")
    return "\n".join(lines)


# -- margins -----------------------------------------------------------------------------------
def _run_margins(args) -> int:
    fmt = _checked_format(args.format, ("table", "json"))
    if args.delay < 0:
        raise invalid_value("--delay", "a delay >= 0 s", args.delay)
    try:
        result = loop_margins(TransferFunction(args.num, args.den, args.delay), skew=args.skew,
                              crossover_floor=args.crossover_floor)
    except InvalidValueError as error:  # "loop" is what the user wrote as these options
        text = str(error)
        if not text.startswith("loop: "):
            raise
        field = "--delay" if args.delay and "delay" in text else "--num/--den"
        raise InvalidValueError(f"{field}: {text.removeprefix('loop: ')}") from None
    if fmt == "json":
        print(json.dumps(jsonable(result.to_dict()), indent=2, allow_nan=False))
    else:
        print(_margins_table(result, args))
    return 0


def _margins_table(result: LoopMargins, args) -> str:
    delay = f" e^(-{args.delay:g}s)" if args.delay else ""
    lines = [f"L(s) = [{' '.join(f'{c:g}' for c in args.num)}] / "
             f"[{' '.join(f'{c:g}' for c in args.den)}]{delay}"]
    if not result.closed_loop_stable:
        state, _, detail = result.closed_loop_description.partition(": ")
        lines.append(f"CLOSED LOOP {state.upper()} ({detail}): the figures below describe "
                     "crossings, not a reserve.")
    elif result.high_frequency_gain >= 1.0:
        lines.append(f"closed loop {result.closed_loop_description}")
    for name, value in result.to_dict().items():
        if isinstance(value, list):
            text = "[" + ", ".join(fixed6(float(v)) for v in value) + "]"
        elif isinstance(value, bool):
            text = "yes" if value else "no"
        elif isinstance(value, int):
            text = str(value)
        else:
            text = fixed6(float(value))
        lines.append(f"{name:48s} {text}")
    return "\n".join(lines)


# -- mimo --------------------------------------------------------------------------------------
_CHANNEL_COLUMNS = (("GM dB", "gain_margin_db"), ("at rad/s", "gain_margin_frequency_rad_s"),
                    ("PM deg", "phase_margin_deg"), ("at rad/s", "phase_margin_frequency_rad_s"),
                    ("delay s", "delay_margin_s"), ("at rad/s", "delay_margin_frequency_rad_s"),
                    ("disk", "disk_margin"), ("at rad/s", "disk_margin_frequency_rad_s"))


def _run_mimo(args) -> int:
    from .mimo import multiloop_disk_margin, mimo_margins
    from .mimo.config import load_mimo

    fmt = _checked_format(args.format, ("text", "json"))
    loop = load_mimo(args.file)
    margins = mimo_margins(loop.plant, loop.controller, skew=loop.skew)
    disks = {"input": margins.disk}
    if "output" in loop.sides:  # mimo_margins breaks the loop at the input only
        disks["output"] = multiloop_disk_margin(loop.plant, loop.controller, loop.skew,
                                                at="output")
    if args.plot is not None:
        _write_singular_values(loop, args.plot)
    if fmt == "json":
        data = {"file": str(args.file), "skew": loop.skew, "at": loop.at,
                "stability": margins.stability.to_dict(), "peaks": margins.peaks.to_dict()}
        for side in loop.sides:
            data[f"{side}_loops"] = getattr(margins, f"{side}_loops").to_dict()
            data[f"{side}_disk"] = disks[side].to_dict()
        print(json.dumps(jsonable(data), indent=2, allow_nan=False))
    else:
        print(_mimo_text(args.file, loop, margins, disks))
    return 0


def _write_singular_values(loop, path: Path) -> None:
    try:
        from .plotting.mimo import singular_values
    except ImportError as error:  # matplotlib missing from a minimal install
        raise invalid_value("--plot", "matplotlib installed (pip install 'matplotlib>=3.7')",
                            str(error)) from None
    at = "output" if loop.at == "output" else "input"
    figure = singular_values(loop.plant, loop.controller, at=at)
    with _written("--plot", path), replaced(path) as file:
        figure.savefig(file, format="png")


def _mimo_text(file, loop, margins, disks) -> str:
    plant, controller = loop.plant, loop.controller
    kind = (f"dynamic, {controller.states} states" if controller.states else "a static gain")
    lines = [f"MIMO loop {file}: plant {plant.outputs}×{plant.inputs} ({plant.states} states), "
             f"controller {controller.outputs}×{controller.inputs} ({kind}), u = -K y",
             f"disk-margin skew {loop.skew:g}"]
    stability = margins.stability
    poles = ", ".join(_complex_text(pole) for pole in stability.poles)
    if stability.stable:
        lines.append(f"closed loop stable: poles {poles}")
    else:
        lines.append(f"CLOSED LOOP UNSTABLE ({stability.unstable_poles} unstable, "
                     f"{stability.axis_poles} on the imaginary axis; poles {poles}): the "
                     "figures below describe crossings, not a reserve.")
    for side in loop.sides:
        lines += ["", f"loop at a time at the plant {side} (one channel broken, the others "
                  "closed)", "channel" + "".join(f"{name:>14s}" for name, _ in _CHANNEL_COLUMNS)]
        for index, channel in enumerate(getattr(margins, f"{side}_loops").channels):
            lines.append(f"{index + 1:<7d}" + "".join(f"{fixed6(getattr(channel, key)):>14s}"
                                                     for _, key in _CHANNEL_COLUMNS))
    lines += ["", f"{'peak sigma_max':24s}{'value':>14s}{'at rad/s':>14s}"]
    peaks = margins.peaks
    for side in ("input", "output"):
        for name, peak in ((f"S at the {side}", getattr(peaks, f"{side}_sensitivity")),
                           (f"T at the {side}",
                            getattr(peaks, f"{side}_complementary_sensitivity"))):
            lines.append(f"{name:24s}{fixed6(peak.value):>14s}{fixed6(peak.frequency_rad_s):>14s}")
    for side in loop.sides:
        disk = disks[side]
        low, high = disk.gain_interval
        factors = ", ".join(_complex_text(factor) for factor in disk.worst_factors)
        lines += ["", f"multiloop disk margin at the plant {side} (all channels at once)"]
        for name, text in (
                ("alpha, guaranteed", fixed6(disk.alpha_lower_bound)),
                ("alpha, destabilising", fixed6(disk.alpha_upper_bound)),
                ("relative gap", fixed6(disk.relative_gap)),
                ("gain margin dB", fixed6(disk.gain_margin_db)),
                ("gain interval", f"[{fixed6(low)}, {fixed6(high)}]"),
                ("phase margin deg", fixed6(disk.phase_margin_deg)),
                ("frequency rad/s", fixed6(disk.frequency_rad_s)),
                ("worst factors", f"[{factors}]")):
            lines.append(f"{name:24s}{text}")
    return "\n".join(lines)


def _complex_text(value: complex) -> str:
    """A pole or factor: its real part, and its imaginary part where six decimals show one
    (a factor's imaginary part of 1e-17 is rounding)."""
    value = complex(value)
    if fixed6(abs(value.imag)) == fixed6(0.0):
        return fixed6(value.real)
    sign = "-" if value.imag < 0 else "+"
    return f"{fixed6(value.real)}{sign}{fixed6(abs(value.imag))}j"


# -- check -------------------------------------------------------------------------------------
def _run_check(args) -> int:
    from .config import load_scenario
    from .workflow import check

    fmt = _checked_format(args.format, ("table", "json"))
    scenario = load_scenario(args.scenario)
    verdict = check(scenario)
    _write_report(args, lambda: _reports().check_report(scenario, verdict))
    if fmt == "json":
        print(json.dumps(verdict.to_dict(), indent=2, allow_nan=False))
    else:
        print(verdict.to_text())
    return 0 if verdict.passed else 1


# -- design ------------------------------------------------------------------------------------
def _run_design(args) -> int:
    from .benchmarks import actuator_poles
    from .design import design_projection

    fmt = _checked_format(args.format, ("table", "json"))
    if args.benchmark != "actuator-poles":
        raise invalid_value("--benchmark", "actuator-poles", args.benchmark)
    if args.tau1 <= 0 or args.tau2 <= 0:
        raise invalid_value("--tau1/--tau2", "time constants > 0 s", f"{args.tau1:g}, {args.tau2:g}")
    names = {"pm_min_deg": "--pm-min-deg", "gm_min_db": "--gm-min-db", "rho_max": "--rho-max",
             "ms_max": "--ms-max", "delay_margin_min_s": "--delay-margin-min-s",
             "disk_margin_min": "--disk-margin-min"}
    options = {**names, "search_max": "--search-max", "k_min": "--k-min"}
    given = {key: getattr(args, key) for key in names if getattr(args, key) is not None}
    if not given:
        raise invalid_value("requirements", "at least one of " + ", ".join(names.values()), "none")
    if args.search_max <= args.k_min:
        raise invalid_value("--search-max", f"a number > --k-min = {args.k_min:g}", args.search_max)
    loop = actuator_poles.adaptive_loop(a=args.a, am=args.am, bm=args.bm, tau1=args.tau1,
                                        tau2=args.tau2)
    ideal_k = args.am - args.a  # matching a_m = a + k*
    try:
        result = design_projection(loop, parameter="k", k_min=args.k_min,
                                   search_max=args.search_max, ideal=ideal_k,
                                   other_parameters={"k_r": args.bm}, **given)
    except RaclabError as error:  # name the command-line option, not the library argument
        key = str(error).split(":", 1)[0]
        raise type(error)(str(error).replace(key, options.get(key, key), 1)) from None
    data = result.to_dict()
    data["benchmark"] = args.benchmark
    data["ideal_gains"] = {"k": ideal_k, "k_r": args.bm}
    data["note"] = ("k_r does not enter the frozen loop L(s; k) (it acts outside the loop), so "
                    "the frozen margins do not constrain its projection bound; the ideal "
                    f"k_r* = b_m = {args.bm:g}.")

    def _design_table(result, args, note: str) -> str:  # the table format
        lines = [f"Projection-bound design, actuator-poles benchmark: L(s; k) = k/((s+{args.a:g})"
                 f"(1+{args.tau1:g}s)(1+{args.tau2:g}s)), k in [{result.k_min:g}, k_max]",
                 f"{'requirement':22s}{'bound':>14s}{'value at k_max':>18s}{'slack':>14s}"
                 f"{'first fails at k':>20s}"]
        labels = {"phase_margin": ("phase reserve (deg)", ">= "),
                  "gain_margin": ("gain reserve (dB)", ">= "),
                  "small_gain_index": ("small-gain index rho", "<= "),
                  "peak_sensitivity": ("peak sensitivity Ms", "<= "),
                  "delay_margin": ("delay margin (s)", ">= "), "stability": ("closed-loop stable", "")}
        for name, check in result.requirements.items():
            label, relation = labels[name]
            stability = check.sense == "stable"
            bound = "required" if stability else relation + f"{check.requirement:g}"
            value = ("yes" if check.value else "no") if stability else fixed6(check.value)
            slack = "-" if stability else fixed6(check.slack)
            first = "-" if math.isnan(check.first_failure) else fixed6(check.first_failure)
            marker = "  <- binds" if name == result.binding else ""
            lines.append(f"{label:22s}{bound:>14s}{value:>18s}{slack:>14s}{first:>20s}{marker}")
        lines.append("")
        lines.append(f"k_max = {fixed6(result.k_max)} (binding: {result.binding}); "
                     f"contains the ideal k* = {result.ideal[0]:g}: {'yes' if result.contains_ideal else 'no'}")
        lines.append(result.explanation().replace("K[0]", "k"))
        lines.append(note)
        return "\n".join(lines)

    if fmt == "json":
        print(json.dumps(jsonable(data), indent=2, allow_nan=False))
    else:
        print(_design_table(result, args, data["note"]))
    return 0


# -- sweep --------------------------------------------------------------------------------
def _add_sweep_parser(commands) -> None:
    sweep = commands.add_parser(
        "sweep", help="sweep uncertainty extremes into a resumable Parquet store",
        description="raclab sweep SPEC.toml --out DIR runs every scenario of a sweep spec "
        "(schema: docs/sweep.md) into DIR, resuming where an interrupted run stopped; "
        "raclab sweep summary DIR summarizes a sweep directory.")
    sweep.add_argument("spec", metavar="SPEC.toml | summary",
                       help="the sweep spec to run, or 'summary' followed by a directory")
    sweep.add_argument("directory", nargs="?", default=None, metavar="DIR",
                       help="with 'summary': the sweep directory")
    sweep.add_argument("--out", default=None, help="result directory (created; resumed)")
    sweep.add_argument("--workers", type=_count, default=None,
                       help="local threads (default: all cores); with --dask-local, threads "
                       "per worker")
    sweep.add_argument("--chunk-size", type=_count, default=None,
                       help="scenarios per chunk, the unit of work and of what an interruption "
                       "can lose (default 1000)")
    sweep.add_argument("--scheduler", default=None,
                       help="run on the Dask cluster at this address (tcp://HOST:PORT)")
    sweep.add_argument("--dask-local", type=_count, default=None, metavar="N",
                       help="run on an embedded Dask LocalCluster of N worker processes "
                       "(127.0.0.1, TLS, no dashboard)")
    for option, text in (("--tls-ca-file", "CA certificate the scheduler's must be signed by"),
                         ("--tls-cert", "this client's certificate"),
                         ("--tls-key", "this client's private key (if not in --tls-cert)")):
        sweep.add_argument(option, default=None, metavar="PEM",
                           help=f"with a tls:// --scheduler: {text}")
    sweep.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                       help="progress bar on stderr (default: when stderr is a terminal)")
    sweep.add_argument("--format", default="table", help="summary: table or json")
    sweep.add_argument("--pareto-rows", type=_count, default=10,
                       help="summary: Pareto-front rows to print (default 10)")
    _add_report_options(sweep, "summary, or after a run: ")
    sweep.set_defaults(run=_run_sweep)


def _security(args):
    """A distributed.Security from the --tls-* options (None: Dask's own configuration)."""
    given = {name: getattr(args, name) for name in ("tls_ca_file", "tls_cert", "tls_key")
             if getattr(args, name) is not None}
    if not given:
        return None
    if args.scheduler is None or not args.scheduler.startswith("tls://"):
        raise _UsageError("sweep: --tls-* options need a --scheduler tls://HOST:PORT address")
    if "tls_ca_file" not in given or "tls_cert" not in given:
        raise _UsageError("sweep: expected both --tls-ca-file and --tls-cert with a tls:// "
                          "scheduler")
    for name, path in given.items():
        if not Path(path).is_file():
            raise _UsageError(f"sweep: --{name.replace('_', '-')}: expected a PEM file, "
                              f"received {path!r} (no such file)")
    try:
        from distributed import Security
    except ImportError:
        raise _UsageError("sweep: a Dask sweep needs dask.distributed; install it with "
                          "pip install 'raclab[dask]'") from None
    return Security(tls_ca_file=given["tls_ca_file"], tls_client_cert=given["tls_cert"],
                    tls_client_key=given.get("tls_key"), require_encryption=True)


def _design_without_command(args) -> int:
    raise _UsageError("design: expected a design command (projection), received none; "
                      "see raclab design --help")


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, received {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, received {text!r}")
    return value


def _run_sweep(args) -> int:
    from . import sweep

    if args.spec == "summary":
        if args.directory is None:
            raise _UsageError("sweep summary: expected a sweep directory, received none")
        fmt = _checked_format(args.format, ("table", "json"))
        summary = sweep.summarize(args.directory)
        _write_report(args, lambda: _reports().sweep_report(args.directory))
        if fmt == "json":
            print(json.dumps(jsonable(summary.to_dict()), indent=2, allow_nan=False))
        else:
            print(summary.to_text(pareto_rows=args.pareto_rows))
        return 0
    hint = _did_you_mean(args.spec, ["summary"])
    if hint and not Path(args.spec).exists():  # `raclab sweep sumary DIR`
        raise _UsageError(f"sweep: expected a sweep spec file or 'summary', received "
                          f"{args.spec!r}{hint}")
    if args.directory is not None:
        raise _UsageError(f"sweep: unexpected argument {args.directory!r} (the result "
                          "directory goes after --out)")
    if args.out is None:
        raise _UsageError("sweep: expected --out DIR, the result directory")
    spec = sweep.load_sweep(args.spec)

    def stored():  # what an interruption keeps, said by raclab._interrupt
        return (f"{sweep.stored_count(args.out)} of {spec.size} scenarios stored in {args.out}; "
                "rerun the same command to resume")

    with _interrupt.note(stored):
        run = sweep.run_sweep(spec, args.out, workers=args.workers,
                              chunk_size=args.chunk_size or sweep.DEFAULT_CHUNK_SIZE,
                              scheduler=args.scheduler, dask_local=args.dask_local,
                              security=_security(args), progress=args.progress)
    _write_report(args, lambda: _reports().sweep_report(run.directory))
    print(f"sweep {spec.name}: {run.already_done + run.computed} of {run.scenario_count} "
          f"scenarios stored in {run.directory} ({run.computed} run now in "
          f"{run.wall_time_s:.2f} s, {run.backend}, {run.already_done} already there); "
          f"summarize with: raclab sweep summary {run.directory}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
