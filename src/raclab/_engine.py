"""The simulation kernel of one loop structure, generated as Python source, compiled once
and cached on disk.

:func:`kernel_for` writes the step loop of a :class:`Structure` (its sizes, element kinds,
regressor terms, whether some member of the batch has a delay, a rate limit or a sampled
controller, which matrix entries are nonzero anywhere in the batch, the integrator) as
straight-line code over scalar locals: the state lives in registers, the parameters are
read into locals once per scenario, no array crosses a call inside the step loop, and a term
no member uses is not there at all. Dropping a term that is zero in every member changes no
result (at most the sign of a zero), so a generated kernel gives, bit for bit, the
arithmetic of the same equations in the same order for every structure. A structure has two
kernels at most: without delays, rate limit, sampling and law modifications beyond
the leakage −σθ̂ and the box (the spec's loop; no branch on the law's fields in its step), and
with all of them, each behind a branch on its parameter (a kernel per combination would
multiply compiles).

The source goes to ``$NUMBA_CACHE_DIR/raclab-kernels`` (or ``~/.cache/raclab/kernels``), in
a file named by a hash of the structure, the raclab and numba versions and the code of
user regressor functions, so numba's own cache (keyed by that file) is reused by the next
process and a change of any of them gets a new file. Where that directory is not writable
the source goes to a temporary directory (compiled once per process).
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
import types
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from ._values import ValueEquality
from .errors import invalid_type, invalid_value
from .laws import LAW_FIELDS
from ._version import __version__

__all__ = ["ARGUMENTS", "CARRY_FIELDS", "METRICS", "Columns", "Structure", "compiling",
           "kernel_directory", "kernel_for", "metric_columns", "trace_columns"]

#: The arrays and settings a kernel takes after (first, last), in order: the packed batch
#: (one row per scenario), the signals and their group per scenario, the run's settings and
#: outputs, and the state that goes on from one block of steps to the next.
ARGUMENTS = ("s0", "A", "BL", "Bd", "Bc", "C", "theta_star", "plant_map", "ctrl_map", "a_par",
             "s_par", "Am", "Bm", "Cm", "law", "gamma", "PB", "u_max", "sample_steps", "u_delay",
             "y_delay", "rate_limit", "lower", "upper", "theta_bar", "excursion_weights",
             "signals", "group", "dt", "steps", "bound", "record_every", "traces", "metrics",
             "windows", "window_traces", "start", "stop", "state", "u_buffers", "y_buffers",
             "carry", "diverged")

# The step loop's scalars that carry over from one block of steps to the next, then the
# held θ̂' (q) and ω (q) of a sampled controller, then each input's last u (m).
CARRY_FIELDS = ("largest", "window", "window_row", "u_prev", "err_sq_integral",
                "u_sq_integral", "err_sq_max", "max_u", "saturated", "rate_sq_integral",
                "rate_sq_max", "du_sq_integral", "du_max", "diverged", "done", "u_cmd", "phase")
_C = {name: i for i, name in enumerate(CARRY_FIELDS)}
LAG, MODE, STATE_SPACE = 0, 1, 2
#: The run metrics a kernel computes, in the order of its metrics rows (SimResult.metrics).
METRICS = ("rms_error", "max_error", "rms_control", "max_abs_control", "saturated_fraction",
           "parameter_rate_rms", "parameter_rate_max", "delta_u_rms", "delta_u_max")


class Columns:
    """Named column ranges of a kernel's output rows: the generator writes by these names
    and :mod:`raclab.simulate` reads back by them (no offset computed twice)."""

    def __init__(self, *fields: tuple[str, int]):
        self.slices, at = {}, 0
        for name, width in fields:
            self.slices[name] = slice(at, at + width)
            at += width
        self.width = at

    def at(self, name: str, i: int = 0) -> int:
        """The column of entry ``i`` of field ``name``."""
        return self.slices[name].start + i

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]


def metric_columns(q: int) -> Columns:
    """A metrics row: the run metrics, then per parameter the largest θ̂, the final θ̂, θ̂ of
    the largest excursion, the step of that excursion, and the smallest θ̂."""
    return Columns(*((name, 1) for name in METRICS), ("theta_max", q), ("theta_final", q),
                   ("excursion_theta", q), ("excursion_step", 1), ("theta_min", q))


def trace_columns(m: int, q: int, n: int, nm: int) -> Columns:
    """A trace row: ‖e‖, u (m), θ̂ (q), x (n), x_m (nm)."""
    return Columns(("error_norm", 1), ("u", m), ("theta", q), ("x", n), ("x_m", nm))
_INLINED_STAGE_LINES = 120  # the largest stage inlined in the step loop (lines of source)


@dataclass(frozen=True, eq=False)
class Structure(ValueEquality):
    """What a batch shares and its kernel is generated for.

    Sizes: plant order ``n``, inputs ``m``, commands ``commands`` (the entries of r),
    actuator/sensor/reference-model states ``na``, ``ns``, ``nm``, parameters ``q`` (``q/m``
    per input: the entries of ω) and matched terms ``p``. ``actuator`` holds, per input
    channel, ``(kind, states)`` per element, and ``sensor`` ``(kind, states)`` per element
    (of y; ``state_sensors``: one such chain per measurement of a multi-input loop: each
    state, or each of its ``observed_outputs`` outputs when it runs on an observer);
    ``plant_terms`` and ``control_terms`` ``(term, width)`` per regressor term (a name of ``loops.REGRESSOR_TERMS``). ``features`` names what some
    member uses among ``u_delay``, ``y_delay``, ``sampled``, ``rate_limit`` and
    ``law_modifications`` (beyond the leakage −σθ̂ and the box). ``nonzero`` maps each parameter array to
    the flat indices nonzero in some member. ``functions`` holds the user regressor
    functions (plant, control) or None.
    """

    n: int
    m: int
    commands: int
    na: int
    ns: int
    nm: int
    q: int
    p: int
    actuator: tuple
    sensor: tuple
    plant_terms: tuple
    control_terms: tuple
    output_feedback: bool
    lyapunov: bool
    rk4: bool
    features: frozenset
    nonzero: tuple  # ((name, indices), ...)
    functions: tuple = (None, None)
    state_sensors: tuple = ()  # a multi-input loop: (kind, states) per element, per measurement
    observed_outputs: int = 0  # a multi-input loop on an observer: its p outputs (else 0)

    def key(self) -> str:
        """A hash of everything the generated source depends on."""
        parts = [repr((self.n, self.m, self.commands, self.na, self.ns, self.nm, self.q, self.p,
                       self.actuator, self.sensor, self.plant_terms, self.control_terms, self.output_feedback,
                       self.lyapunov, self.rk4, sorted(self.features),
                       self.nonzero, self.state_sensors, self.observed_outputs)), __version__,
                 numba.__version__, _SOURCE_HASH]
        parts += [_function_fingerprint(f) for f in self.functions]
        return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:24]


def _function_fingerprint(function) -> str:
    """A hash of everything a user function's kernel code depends on: its module and name,
    the code that is compiled (its bytecode and constants, nested code included) and the
    values it reads (closure cells, the globals and module attributes it loads: numbers,
    strings, arrays, tuples and lists of them by value, compiled functions it calls by their
    own fingerprint), so that a change to any of them gets a new kernel. A value that
    cannot be hashed so is refused: a kernel keyed without it could run stale code."""
    if function is None:
        return "-"
    return _fingerprint(function, 0)


def _fingerprint(function, depth: int) -> str:
    py_func = _compiled_form(function)
    code = py_func.__code__
    where = f"{py_func.__module__}.{py_func.__qualname__}"
    parts = [where, _code_digest(code)]
    cells = py_func.__closure__ or ()
    for name, cell in zip(code.co_freevars, cells):
        parts.append(f"cell {name}={_value_digest(cell.cell_contents, where, name, depth)}")
    namespace = py_func.__globals__
    loaded = _loaded_names(code)
    for name in loaded:
        if name in namespace:
            value = namespace[name]
            parts.append(f"global {name}={_value_digest(value, where, name, depth)}")
            if isinstance(value, types.ModuleType):  # the attributes it may load
                for attribute in loaded:
                    if attribute in vars(value):
                        parts.append(f"{name}.{attribute}=" + _value_digest(
                            vars(value)[attribute], where, f"{name}.{attribute}", depth))
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _loaded_names(code) -> list:
    """The global and attribute names the code (and the code nested in it) loads."""
    names = list(code.co_names)
    for constant in code.co_consts:
        if isinstance(constant, types.CodeType):
            names += _loaded_names(constant)
    return sorted(set(names))


def _code_digest(code) -> str:
    """Bytecode and constants, nested code objects by their own digest (their repr holds
    an address, not their content)."""
    constants = [_code_digest(c) if isinstance(c, types.CodeType) else repr(c)
                 for c in code.co_consts]
    return hashlib.sha256(repr((code.co_code.hex(), constants, code.co_names,
                                code.co_varnames, code.co_freevars)).encode()).hexdigest()


def _value_digest(value, where: str, name: str, depth: int) -> str:
    if isinstance(value, (bool, int, float, complex, str, bytes, type(None))):
        return repr(value)
    if isinstance(value, (np.ndarray, np.generic)):
        return f"{value.dtype}{np.shape(value)}:{np.ascontiguousarray(value).tobytes().hex()}"
    if isinstance(value, (tuple, list)):
        return type(value).__name__ + "(" + ",".join(
            _value_digest(v, where, name, depth) for v in value) + ")"
    if hasattr(value, "py_func"):  # a compiled function it calls
        if depth >= 16:
            raise invalid_value(f"{where}: {name}", "compiled functions nested at most 16 deep",
                                "a deeper chain")
        return "njit " + _fingerprint(value, depth + 1)
    if isinstance(value, types.ModuleType):
        return f"module {value.__name__}"
    if isinstance(value, (types.BuiltinFunctionType, np.ufunc)) or (
            callable(value) and getattr(value, "__module__", "") in ("math", "cmath", "numpy")):
        return f"function {getattr(value, '__module__', '')}.{getattr(value, '__name__', '')}"
    raise invalid_type(f"{where}: {name}", "a number, string, array, tuple or list of them, a "
                       "module or a compiled function (a user regressor's kernel is keyed by "
                       "the values it reads)", value)


# ---------------------------------------------------------------------------------------
# source generation
# ---------------------------------------------------------------------------------------
class _Source:
    """Lines of Python with an indentation level."""

    def __init__(self):
        self.lines: list[str] = []
        self.depth = 0

    def __call__(self, *lines: str) -> None:
        self.lines.extend("    " * self.depth + line for line in lines)

    def block(self, header: str):
        self(header)
        return _Indent(self)

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"


class _Indent:
    def __init__(self, source: _Source):
        self.source = source

    def __enter__(self):
        self.source.depth += 1

    def __exit__(self, *exc):
        self.source.depth -= 1


def _sum(terms, start: str = "") -> str:
    """``start + t0 + t1 ...``, summed left to right (0.0 when there is nothing)."""
    terms = ([start] if start else []) + list(terms)
    return " + ".join(terms) if terms else "0.0"


class _Generator:
    """Writes the kernel of one structure. The stage function computes the rates of the
    state (a tuple) and returns them with u, u_command, ‖e‖, y and ω; the batch function
    runs the step loop over scalar locals."""

    def __init__(self, st: Structure):
        self.st = st
        self.nonzero = {name: set(indices) for name, indices in st.nonzero}
        n, na, ns, nm, q = st.n, st.na, st.ns, st.nm, st.q
        self.size = n + na + ns + nm + q
        self.w = q // st.m  # the entries of ω, the parameters of one input channel
        self.metrics = metric_columns(q)
        # every local's name starts with its role (see the module docstring): the plant's
        # state x_, the actuators' xa_, the sensors' xs_, the reference model's (or the
        # observer's) xm_, the estimates th_, their rates dth_, the errors err_, ...
        self.x = [f"x_{i}" for i in range(n)]
        self.a = [f"xa_{i}" for i in range(na)]
        self.z = [f"xs_{i}" for i in range(ns)]
        self.m = [f"xm_{i}" for i in range(nm)]
        self.t = [f"th_{i}" for i in range(q)]
        self.rate = [f"dth_{i}" for i in range(q)]  # θ̂', as the law leaves it
        self.state = self.x + self.a + self.z + self.m + self.t  # the packed state, in order
        self.params: dict[str, str] = {}  # local name -> the array entry it holds
        self.user = st.functions != (None, None)

    # -- parameters: a flat tuple P read once per scenario ---------------------------------
    def ch(self, name: str, j: int) -> str:
        """The local ``name`` of input channel j (the name itself for a single input)."""
        return name if self.st.m == 1 else f"{name}_{j}"

    def r(self, j: int) -> str:
        """The local of command j (``r`` for a single command)."""
        return "r" if self.st.commands == 1 else f"r_{j}"

    def param(self, local: str, read: str) -> str:
        """The local ``p_<local>`` holding the array entry ``read`` (read once per
        scenario); one name never holds two entries."""
        name = f"p_{local}"
        if self.params.setdefault(name, read) != read:
            raise AssertionError(f"generated parameter {name} holds {self.params[name]} and {read}")
        return name

    def matrix(self, name: str, rows: int, columns: int, array: str) -> dict:
        """Locals of the nonzero entries of a (rows × columns) array: (i, j) -> name."""
        entries = {}
        for i in range(rows):
            for j in range(columns):
                if i * columns + j in self.nonzero.get(name, ()):
                    entries[i, j] = self.param(f"{name}_{i}_{j}", f"{array}[b, {i}, {j}]")
        return entries

    def vector(self, name: str, size: int, array: str) -> dict:
        return {i: self.param(f"{name}_{i}", f"{array}[b, {i}]") for i in range(size)
                if i in self.nonzero.get(name, ())}

    # -- pieces of the stage -------------------------------------------------------------
    def chain(self, src: _Source, elements, states, prefix: str, signal: str, rates: dict,
              params_array: str, first: int = 0) -> str:
        """Output of a chain of elements driven by ``signal``; their rates into ``rates``.
        Its elements are rows ``first``, ``first + 1``, ... of ``params_array``."""
        at = 0
        for e, (kind, width) in enumerate(elements, start=first):
            o = states[at:at + width]
            par = f"{prefix}{e}"
            if kind == LAG:
                tau = self.param(f"{par}_tau", f"{params_array}[b, {e}, 0]")
                rates[o[0]] = f"(-{o[0]} + {signal}) / {tau}"
                signal = o[0]
            elif kind == MODE:
                wn = self.param(f"{par}_wn", f"{params_array}[b, {e}, 0]")
                zeta = self.param(f"{par}_zeta", f"{params_array}[b, {e}, 1]")
                rates[o[0]] = o[1]
                rates[o[1]] = (f"{wn} * {wn} * ({signal} - {o[0]}) - 2.0 * {zeta} * {wn} * {o[1]}")
                signal = o[0]
            else:
                k = width
                base = 1
                A = [[self.param(f"{par}_A_{i}_{j}", f"{params_array}[b, {e}, {base + i * k + j}]")
                      for j in range(k)] for i in range(k)]
                B = [self.param(f"{par}_B_{i}", f"{params_array}[b, {e}, {base + k * k + i}]")
                     for i in range(k)]
                C = [self.param(f"{par}_C_{i}", f"{params_array}[b, {e}, {base + k * k + k + i}]")
                     for i in range(k)]
                D = self.param(f"{par}_D", f"{params_array}[b, {e}, {base + k * k + 2 * k}]")
                src(f"{par}_in = {signal}")
                for i in range(k):
                    acc = _sum([f"{A[i][j]} * {o[j]}" for j in range(k)])
                    rates[o[i]] = f"({acc}) + {B[i]} * {par}_in"
                src(f"{par}_out = " + _sum([f"{C[i]} * {o[i]}" for i in range(k)],
                                           start=f"{D} * {par}_in"))
                signal = f"{par}_out"
            at += width
        return signal

    def regressor(self, src: _Source, terms, side: str, map_name: str, map_array: str,
                  states=None) -> list:
        """Names of the values of φ(x), in order (library terms and the user function), of
        the plant's state or of ``states`` (the measured one)."""
        n = self.st.n
        x = self.x if states is None else states
        values = []
        rows_at = 0
        for term, width in terms:
            if term == "bias":
                values.append("1.0")
            elif term == "state":
                values.extend(x)
            elif term == "abs_state_times_state":
                values.extend(f"(abs({v}) * {v})" for v in x)
            elif term == "cube":
                values.extend(f"({v} * {v} * {v})" for v in x)
            elif term == "linear":
                K = self.matrix(map_name, width, n, map_array)
                for row in range(width):
                    name = f"phi_{side}_lin_{rows_at + row}"
                    src(f"{name} = " + _sum([f"{K[row, i]} * {x[i]}" for i in range(n)
                                             if (row, i) in K]))
                    values.append(name)
                rows_at += width
            else:
                for i in range(n):
                    src(f"xw[{i}] = {x[i]}")
                src(f"phi_{side}_call = _{side}_function(xw)")
                for i in range(width):
                    src(f"phi_{side}_f_{i} = phi_{side}_call[{i}]")
                    values.append(f"phi_{side}_f_{i}")
        return values

    def theta_rates(self, src: _Source, omega: list, rates: dict, eps: str, column: int) -> None:
        """θ̂_j' = −Γωε_j (dead zone, normalization) + leakage terms, projection, rate limit,
        of the parameters of input channel ``column`` (all of them for a single input).

        With ``law_modifications`` among the features every modification is there, behind
        a branch on its parameter (not a kernel per combination, which would multiply
        compiles); without, the leakage −σθ̂ alone: the full law at its neutral values, to
        the bit (a scale of 1.0 and zero terms left out). Each stage of the rate has its
        own name (gradient, leakage, projection, the limited ``dth_``)."""
        w, c = self.w, column
        t = self.t[c * w:(c + 1) * w]
        rate = self.rate[c * w:(c + 1) * w]
        rates.update(zip(t, rate))
        # Γ_j: rows column·w ... of the stacked gains (Γ itself for one input)
        G = {(i - c * w, j): name for (i, j), name in
             self.matrix("gamma", self.st.m * w, w, "gamma").items() if i // w == c}
        full = "law_modifications" in self.st.features
        # GradientLaw.compiled's fields by name (read once)
        law = {name: self.param(f"law_{name}", f"law[b, {LAW_FIELDS.index(name)}]")
               for name in (LAW_FIELDS if full else ("sigma",))}
        sigma = law["sigma"]
        if not full:  # −σθ̂ alone: no branch on the law's fields in the step
            for i in range(w):
                g_omega = _sum([f"{G[i, j]} * {omega[j]}" for j in range(w) if (i, j) in G])
                src(f"{rate[i]} = -(({g_omega}) * {eps}) - {sigma} * {t[i]}")
            return
        convention, sigma0, M0, nu = (law[name] for name in (
            "sigma_gamma_scaled", "switching_sigma0", "switching_M0", "e_mod_nu"))
        dead_zone, kappa, ball, tolerance, rate_max = (law[name] for name in (
            "dead_zone", "normalization_kappa", "ball_max", "ball_tolerance", "rate_max"))
        norm = f"th_norm_c{c}"
        src(f"adapting_c{c} = abs({eps}) > {dead_zone} if {dead_zone} >= 0.0 else True",
            f"scale_c{c} = 1.0 / (1.0 + {kappa} * ({_sum([f'{v} * {v}' for v in omega])})) "
            f"if {kappa} > 0.0 else 1.0",
            # ‖θ̂_j‖ only where it is used
            f"{norm} = math.sqrt({_sum([f'{v} * {v}' for v in t])}) "
            f"if {sigma0} > 0.0 or {ball} < math.inf else 0.0",
            # switching σ (Ioannou & Tsakalis): off below M0, linear up to 2M0, σ0 beyond
            f"switching_c{c} = ({sigma0} if {norm} > 2.0 * {M0} else {sigma0} * ({norm} / {M0} - 1.0) "
            f"if {norm} > {M0} else 0.0) if {sigma0} > 0.0 else 0.0",
            f"leak_gain_c{c} = {sigma} * {convention} + switching_c{c} + {nu} * abs({eps})")
        projected = [f"dth_projected_{c * w + i}" for i in range(w)]
        for i in range(w):
            g_omega = _sum([f"{G[i, j]} * {omega[j]}" for j in range(w) if (i, j) in G])
            g_theta = _sum([f"{G[i, j]} * {t[j]}" for j in range(w) if (i, j) in G])
            k = c * w + i
            src(f"dth_gradient_{k} = -(({g_omega}) * {eps}) * scale_c{c} if adapting_c{c} else 0.0",
                f"dth_sigma_{k} = dth_gradient_{k} - {sigma} * {t[i]} if {convention} == 0.0 "
                f"else dth_gradient_{k}",
                f"dth_leaky_{k} = dth_sigma_{k} - leak_gain_c{c} * ({g_theta}) if leak_gain_c{c} != 0.0 "
                f"else dth_sigma_{k}")
        leaky = [f"dth_leaky_{c * w + i}" for i in range(w)]
        # smooth projection onto the ball (Lavretsky & Gibson), of each column: the rate
        # loses its outward part where f > 0 and it points outward
        unchanged = [f"{a} = {b}" for a, b in zip(projected, leaky)]
        with src.block(f"if {ball} < math.inf:"):
            src(f"ball2_c{c} = {ball} * {ball}",
                f"ball_f_c{c} = ((1.0 + {tolerance}) * {norm} * {norm} - ball2_c{c}) / "
                f"({tolerance} * ball2_c{c})")
            with src.block(f"if ball_f_c{c} > 0.0:"):
                grad = [f"ball_grad_{c * w + i}" for i in range(w)]
                for i in range(w):
                    src(f"{grad[i]} = 2.0 * (1.0 + {tolerance}) * {t[i]} / ({tolerance} * ball2_c{c})")
                src(f"ball_dot_c{c} = " + _sum([f"{g} * {v}" for g, v in zip(grad, leaky)]),
                    f"ball_norm2_c{c} = " + _sum([f"{g} * {g}" for g in grad]))
                with src.block(f"if ball_dot_c{c} > 0.0:"):
                    for i in range(w):
                        src(f"{projected[i]} = {leaky[i]} - ball_f_c{c} * {grad[i]} * ball_dot_c{c} "
                            f"/ ball_norm2_c{c}")
                with src.block("else:"):
                    src(*unchanged)
            with src.block("else:"):
                src(*unchanged)
        with src.block("else:"):
            src(*unchanged)
        for i in range(w):
            src(f"{rate[i]} = min({rate_max}, max(-{rate_max}, {projected[i]})) "
                f"if {rate_max} < math.inf else {projected[i]}")

    def measured(self, src: _Source, rates: dict, signals: list) -> list:
        """The measurements, each of ``signals`` through its sensor chain (itself without
        one); the chains' elements are the rows of ``s_par`` in order."""
        if not self.st.state_sensors:
            return list(signals)
        out, at, first = [], 0, 0
        for i, elements in enumerate(self.st.state_sensors):
            width = sum(w for _, w in elements)
            out.append(self.chain(src, elements, self.z[at:at + width], "sx", signals[i], rates,
                                  "s_par", first))
            at += width
            first += len(elements)
        return out

    def stage(self) -> str:
        """The stage function: the rates of the packed state at one instant."""
        st = self.st
        n, m, nm, q, w = st.n, st.m, st.nm, st.q, self.w
        f = st.features
        ch = self.ch
        src = _Source()
        body = _Source()
        body.depth = 1
        rates: dict = {}
        outputs = st.observed_outputs
        if outputs:  # y = C x, C p×n row-major (y_true, the first output, is what is traced)
            C = self.vector("C", outputs * n, "C")
            for k in range(outputs):
                body(f"y_out_{k} = " + _sum([f"{C[k * n + i]} * {self.x[i]}" for i in range(n)
                                         if k * n + i in C]))
            body("y_true = y_out_0")
        else:
            C = self.vector("C", n, "C")
            body("y_true = " + _sum([f"{C[i]} * {self.x[i]}" for i in range(n) if i in C]))
        y_in = "(y_in if y_buffered else y_true)" if "y_delay" in f else "y_true"
        y_chain = self.chain(body, st.sensor, self.z, "sy", y_in, rates, "s_par")
        if st.output_feedback:
            body(f"y_meas = {y_chain} + d_out + noise")
            Cm = self.vector("Cm", nm, "Cm")
            body("ym = " + _sum([f"{Cm[i]} * {self.m[i]}" for i in range(nm) if i in Cm]),
                 "eps = y_meas - ym", "err_sq = eps * eps")
            omega = ["r", "y_meas"]
        else:
            # several inputs: PB is n×m row-major, ε_j = Σ_i e_i PB[i, j]; on an observer
            # e is the output error ỹ − C x̂ and PB holds Eᵀ (p×m)
            errors = outputs or n
            PB = self.vector("PB", errors * m, "PB") if st.lyapunov else {}
            if outputs:
                measured = self.measured(body, rates, [f"y_out_{k}" for k in range(outputs)])
                for k in range(outputs):
                    body(f"err_{k} = {measured[k]} - (" + _sum([f"{C[k * n + i]} * {self.m[i]}"
                                                              for i in range(n) if k * n + i in C]) + ")")
                fed_back = self.m  # the controller runs on x̂
            else:
                measured = self.measured(body, rates, self.x)
                for i in range(n):
                    body(f"err_{i} = {measured[i]} - {self.m[i]}")
                fed_back = measured
            body("err_sq = " + _sum([f"err_{i} * err_{i}" for i in range(errors)]))
            if st.lyapunov:
                for j in range(m):
                    body(f"{ch('eps', j)} = " + _sum([f"err_{i} * {PB[i * m + j]}" for i in range(errors)
                                                      if i * m + j in PB]))
            else:  # the first state's error (a single input: several need the Lyapunov form)
                body(f"eps = {self.x[0]} - {self.m[0]}")
            omega = [f"(-{v})" for v in fed_back] + [self.r(j) for j in range(st.commands)]
        names = [f"omega_{i}" for i in range(w)]
        sampled = "sampled" in f
        # a continuous controller is evaluated at every stage: no branch
        with (body.block("if control:") if sampled else _Indent(_Source())):
            if not st.output_feedback:
                phi = self.regressor(body, st.control_terms, "control", "ctrl_map", "ctrl_map",
                                     fed_back)
                omega += [f"(-{v})" for v in phi]
            for i in range(w):
                body(f"{names[i]} = {omega[i]}")
            for j in range(m):
                top, bottom = ("u_top", "u_bottom") if m == 1 else (f"u_top[{j}]", f"u_bottom[{j}]")
                body(f"{ch('u_command', j)} = " + _sum([f"{self.t[j * w + i]} * {names[i]}"
                                                        for i in range(w)]),
                     f"{ch('u', j)} = min({top}, max({bottom}, {ch('u_command', j)}))")
            for j in range(m):
                self.theta_rates(body, names, rates, ch("eps", j), j)
        if sampled:
            with body.block("else:"):
                body("u_command = u_hold", "u = u_hold")
                body(*(f"{v} = 0.0" for v in names + self.rate))
        u_act = []
        first = 0
        for j in range(m):  # each input channel's actuator chain, its states in order
            elements = st.actuator[j]
            at = sum(width for chain in st.actuator[:j] for _, width in chain)
            states = self.a[at:at + sum(width for _, width in elements)]
            u_drive = ch("u", j) if "u_delay" not in f else "(u_in if u_buffered else u)" \
                if m == 1 else f"(u_in[{j}] if u_buffered[{j}] else u_{j})"
            u_act.append(self.chain(body, elements, states, "ae", u_drive, rates, "a_par", first))
            first += len(elements)
        if st.p:
            phi_p = self.regressor(body, st.plant_terms, "plant", "plant_map", "plant_map")
            TS = self.vector("theta_star", st.p * m, "theta_star")  # Θ*, p×m row-major
            for j in range(m):
                body(f"{ch('matched', j)} = " + _sum([f"{TS[i * m + j]} * {phi_p[i]}"
                                                      for i in range(st.p) if i * m + j in TS]))
        A = self.matrix("A", n, n, "A")
        BL = self.vector("BL", n * m, "BL")  # BΛ and B, n×m row-major
        Bd = self.vector("Bd", n * m, "Bd")
        k = st.commands
        Bc = self.vector("Bc", n * k, "Bc")  # the commands' direct input, n×k row-major
        for i in range(n):
            terms = [f"({_sum([f'{A[i, j]} * {self.x[j]}' for j in range(n) if (i, j) in A])})"]
            for j in range(m):
                if i * m + j in BL:
                    terms.append(f"{BL[i * m + j]} * {u_act[j]}")
                    if st.p:
                        terms.append(f"{BL[i * m + j]} * {ch('matched', j)}")
            for j in range(m):
                if i * m + j in Bd:
                    terms.append(f"{Bd[i * m + j]} * {ch('d_in', j)}")
            terms += [f"{Bc[i * k + j]} * {self.r(j)}" for j in range(k) if i * k + j in Bc]
            rates[self.x[i]] = " + ".join(terms)
        Am = self.matrix("Am", nm, nm, "Am")
        Bm = self.vector("Bm", nm * k, "Bm")
        # the observer's gain L (n×p row-major) in the C_m slot a multi-input loop leaves free
        L = self.vector("Cm", nm * outputs, "Cm") if outputs else {}
        for i in range(nm):
            acc = f"({_sum([f'{Am[i, j]} * {self.m[j]}' for j in range(nm) if (i, j) in Am])})"
            rates[self.m[i]] = acc + "".join(f" + {Bm[i * k + j]} * {self.r(j)}"
                                             for j in range(k) if i * k + j in Bm) + "".join(
                f" + {L[i * outputs + j]} * err_{j}" for j in range(outputs) if i * outputs + j in L)
        # each rate in a local of its own (d<state>): the returned tuple holds names only (a
        # conditional expression inside a long tuple is a list numba cannot build)
        for v in self.state[:self.size - q]:
            body(f"d{v} = {rates.get(v, '0.0')}")
        outputs = [ch("u", j) for j in range(m)] + [ch("u_command", j) for j in range(m)]
        body(f"return ({', '.join(outputs)}, err_sq, y_true, " + ", ".join(
            [f"d{v}" for v in self.state[:self.size - q]] + self.rate + names) + ",)")
        state = ", ".join(self.state)
        signals = ", ".join([self.r(j) for j in range(k)] + [ch("d_in", j) for j in range(m)])
        # numba's IR inlining makes steps 1.4x faster but is slow to compile: a large stage
        # (inlined once for Euler, four times for RK4) would compile for minutes
        inline = len(body.lines) <= _INLINED_STAGE_LINES
        src(f"@njit({'inline=' + repr('always') + ', ' if inline else ''}**_OPTIONS)",
            f"def _stage(S, P, {signals}, d_out, noise, u_in, y_in, u_buffered, y_buffered, "
            "u_top, u_bottom, control, u_hold" + (", xw):" if self.user else "):"),
            f"    ({state},) = S" if self.size > 1 else f"    {state} = S[0]",
            f"    ({', '.join(self.params)},) = P" if self.params else "    pass")
        return "\n".join(src.lines + body.lines) + "\n"

    # -- the batch function ----------------------------------------------------------------
    def batch(self) -> str:
        st = self.st
        n, q, size = st.n, st.q, self.size
        f = st.features
        sampled = "sampled" in f
        src = _Source()
        src("@njit(nogil=True, **_OPTIONS)",
            f"def _run_batch(first, last, {', '.join(ARGUMENTS)}):")
        src.depth = 1
        state = self.state
        t = self.t
        t_off = size - q
        weights = sorted(self.nonzero.get("excursion_weights", ()))
        if self.user:
            src(f"xw = np.empty({n})  # x handed to the user functions")
        with src.block("for b in range(first, last):"):
            with src.block(f"if not math.isnan(carry[b, {_C['diverged']}]):"):
                src(f"diverged[b] = carry[b, {_C['diverged']}]", "continue")
            src("P = (" + "".join(f"{read}, " for read in self.params.values()) + ")")
            for i, local in enumerate(state):
                src(f"{local} = state[b, {i}]")
            for i in weights:
                src(f"excursion_weight_{i} = excursion_weights[b, {i}]", f"th0_{i} = s0[b, {t_off + i}]")
            if st.m == 1:
                src("um = u_max[b, 0]", "u_top0 = min(um, math.inf)", "u_bottom0 = max(-um, -math.inf)")
            else:  # the channels' limits as tuples, which the stage indexes
                src(*(f"um_{j} = u_max[b, {j}]" for j in range(st.m)),
                    "u_top0 = (" + "".join(f"min(um_{j}, math.inf), " for j in range(st.m)) + ")",
                    "u_bottom0 = (" + "".join(f"max(-um_{j}, -math.inf), " for j in range(st.m)) + ")")
            if "rate_limit" in f:
                src(*(f"{self.ch('rl', j)} = rate_limit[b, {j}]" for j in range(st.m)))
            if sampled:
                src("sample = sample_steps[b]", "is_sampled = sample > 0",
                    "period = sample * dt if is_sampled else dt")
            else:
                src("period = dt")
            if "u_delay" in f:  # several inputs: the stage reads u_buffered as a tuple
                for j in range(st.m):
                    src(f"{self.ch('ud', j)} = u_delay[b, {j}]",
                        f"{self.ch('u_buffered', j)} = {self.ch('ud', j)} > 0")
                if st.m > 1:
                    src("u_buffered = (" + "".join(f"u_buffered_{j}, " for j in range(st.m)) + ")")
            if "y_delay" in f:
                src("yd = y_delay[b]", "y_buffered = yd > 0")
            for i in range(q):
                src(f"th_lower_{i} = lower[b, {i}]", f"th_upper_{i} = upper[b, {i}]",
                    f"th_bar_{i} = theta_bar[b, {i}]")
            cols = self.metrics
            with src.block("if start == 0:"):
                for i in range(q):
                    src(f"metrics[b, {cols.at('theta_max', i)}] = {t[i]}",
                        f"metrics[b, {cols.at('theta_min', i)}] = {t[i]}",
                        f"metrics[b, {cols.at('excursion_theta', i)}] = {t[i]}")
                src(f"metrics[b, {cols.at('excursion_step')}] = 0.0")
            for i in range(q):
                src(f"th_max_{i} = metrics[b, {cols.at('theta_max', i)}]",
                    f"th_min_{i} = metrics[b, {cols.at('theta_min', i)}]")
            for name in CARRY_FIELDS[:_C["diverged"]] + CARRY_FIELDS[_C["diverged"] + 1:]:
                cast = "int(" if name in ("window", "window_row", "saturated", "done", "phase") else "("
                src(f"{name} = {cast}carry[b, {_C[name]}])")
            held = len(CARRY_FIELDS)
            if sampled:
                for i in range(q):
                    src(f"{self.rate[i]} = carry[b, {held + i}]", f"omega_{i} = carry[b, {held + q + i}]")
            if st.m > 1:  # each channel's last u (its rate limit's start), after the held values
                src(*(f"u_prev_{j} = carry[b, {held + 2 * q + j}]" for j in range(st.m)))
            # the trace's next row and the step it records (the steps k·record_every)
            src("row = (start + record_every - 1) // record_every",
                "next_record = row * record_every")
            src("diverged_at = np.nan", "sig = signals[group[b]]", "win = windows[b]",
                "window_start, window_stop = _window(win, window)",
                "wtrace = window_traces[b]", "trace = traces[b]")
            with src.block("for step in range(start, stop):"):
                self._step(src, state, weights)
            self._finish(src, state, weights)
        return src.text()

    def _stage_call(self, states: list, h: str, control: str, hold: str) -> str:
        f = self.st.features
        u_in = "u_in" if "u_delay" in f else "0.0"
        y_in = "y_in" if "y_delay" in f else "0.0"
        ub = "u_buffered" if "u_delay" in f else "False"
        yb = "y_buffered" if "y_delay" in f else "False"
        # the signal rows: r (commands), d_in (m), d_out, noise
        signals = "".join(f"sig[{k}, {h}], " for k in range(self.st.commands + self.st.m + 2))
        return (f"_stage(({', '.join(states)},), P, {signals}{u_in}, {y_in}, {ub}, {yb}, "
                f"u_top, u_bottom, {control}, {hold}" + (", xw)" if self.user else ")"))

    def _step(self, src: _Source, state: list, weights: list) -> None:
        st = self.st
        n, nm, q, size = st.n, st.nm, st.q, self.size
        f = st.features
        sampled = "sampled" in f
        t = self.t
        t_off = size - q
        m, ch = st.m, self.ch
        if "u_delay" in f:
            for j in range(m):
                src(f"{ch('u_in', j)} = u_buffers[b, {j}, step % {ch('ud', j)}] if "
                    f"{ch('u_buffered', j)} else 0.0")
            if m > 1:
                src("u_in = (" + "".join(f"u_in_{j}, " for j in range(m)) + ")")
        if "y_delay" in f:
            src("y_in = y_buffers[b, step % yd] if y_buffered else 0.0")
        if "rate_limit" in f:
            # a rate-limited command moves at most rate_limit·period per controller update
            for j in range(m):
                u_prev, rl = ch("u_prev", j), ch("rl", j)
                src(f"{ch('u_lo', j)} = {u_prev} - {rl} * period if {rl} < math.inf else -math.inf",
                    f"{ch('u_hi', j)} = {u_prev} + {rl} * period if {rl} < math.inf else math.inf")
            if m == 1:
                src("u_top = min(um, u_hi)", "u_bottom = max(-um, u_lo)")
            else:
                src("u_top = (" + "".join(f"min(um_{j}, u_hi_{j}), " for j in range(m)) + ")",
                    "u_bottom = (" + "".join(f"max(-um_{j}, u_lo_{j}), " for j in range(m)) + ")")
        else:
            src("u_top = u_top0", "u_bottom = u_bottom0")
        # the signals' index
        src("signal_index = 2 * (step - start)" if st.rk4 else "signal_index = step - start")
        if sampled:
            src("control = phase == 0", "last = phase + 1 >= sample")
        w = self.w
        omega = [f"omega_{i}" for i in range(w)]
        src(f"stage_0 = {self._stage_call(state, 'signal_index', 'control' if sampled else 'True', 'u_prev')}",
            *(f"{ch('u', j)} = stage_0[{j}]" for j in range(m)))
        rate_at = 2 * m + 2  # a stage: u (m), u_command (m), ‖e‖², y, the rates, ω
        with (src.block("if control:") if sampled else _Indent(_Source())):
            src(*(f"{ch('u_cmd', j)} = stage_0[{m + j}]" for j in range(m)))
            for i in range(q):
                src(f"{self.rate[i]} = stage_0[{rate_at + t_off + i}]")
            for i in range(w):
                src(f"{omega[i]} = stage_0[{rate_at + size + i}]")
        # ‖e‖²: its root only where ‖e‖ is reported
        src(f"err_sq = stage_0[{2 * m}]", *(f"{ch('u_prev', j)} = {ch('u', j)}" for j in range(m)))
        if "u_delay" in f:
            for j in range(m):
                with src.block(f"if {ch('u_buffered', j)}:"):
                    src(f"u_buffers[b, {j}, step % {ch('ud', j)}] = {ch('u', j)}")
        if "y_delay" in f:
            with src.block("if y_buffered:"):
                src(f"y_buffers[b, step % yd] = stage_0[{2 * m + 1}]")
        self._keep_excursion(src, weights, "step")
        with src.block("while step >= window_stop:"):  # the next window (rows of -1 end them)
            src("window += 1", "window_start, window_stop = _window(win, window)")
        with src.block("if step >= window_start:"):
            for i in range(q):
                src(f"wtrace[window_row, {i}] = {t[i]}")
            src("window_row += 1")
        with src.block("if step == next_record:"):  # every record_every-th step
            cols = trace_columns(m, q, n, nm)
            src("next_record += record_every",
                f"trace[row, {cols.at('error_norm')}] = math.sqrt(err_sq)",
                *(f"trace[row, {cols.at('u', j)}] = {ch('u', j)}" for j in range(m)))
            for name, values in (("theta", t), ("x", self.x), ("x_m", self.m)):
                src(*(f"trace[row, {cols.at(name, i)}] = {v}" for i, v in enumerate(values)))
            src("row += 1")
        # metrics at the step's start, as the spec's listing accumulates them
        # (the largest ‖e‖² and ‖θ̂'‖²: their roots, taken at the end, are the largest norms)
        src("err_sq_integral += err_sq * dt", "if err_sq > err_sq_max:", "    err_sq_max = err_sq")
        if m == 1:
            src("u_sq_integral += u * u * dt",
                "if abs(u) > max_u:", "    max_u = abs(u)",
                "if abs(u_cmd) > um:", "    saturated += 1",
                "du = " + _sum([f"({t[i]} - th_bar_{i}) * {omega[i]}" for i in range(q)]))
        else:  # ‖u‖² and ‖δu‖, the largest |u_j|; a step saturates when some channel does
            src("u_sq_integral += (" + _sum([f"u_{j} * u_{j}" for j in range(m)]) + ") * dt",
                "u_abs = max(" + ", ".join(f"abs(u_{j})" for j in range(m)) + ")",
                "if u_abs > max_u:", "    max_u = u_abs",
                "if " + " or ".join(f"abs(u_cmd_{j}) > um_{j}" for j in range(m)) + ":",
                "    saturated += 1",
                *(f"du_{j} = " + _sum([f"({t[j * w + i]} - th_bar_{j * w + i}) * {omega[i]}"
                                       for i in range(w)]) for j in range(m)),
                "du = math.sqrt(" + _sum([f"du_{j} * du_{j}" for j in range(m)]) + ")")
        src("rate_sq = " + _sum([f"{v} * {v}" for v in self.rate]),
            "rate_sq_integral += rate_sq * dt", "rate_sq_max = max(rate_sq_max, rate_sq)",
            "du_sq_integral += du * du * dt", "du_max = max(du_max, abs(du))")
        rates = [f"stage_0[{rate_at + i}]" for i in range(size)]
        if st.rk4:
            previous = rates
            stage_control = "not is_sampled" if sampled else "True"
            for k, (weight, h) in enumerate(((0.5, "signal_index + 1"), (0.5, "signal_index + 1"),
                                             (1.0, "signal_index + 2")), start=1):
                trial = [f"{s} + {weight} * dt * {p}" for s, p in zip(state, previous)]
                if sampled:
                    # stages that hold the control do not read θ̂ (nor are its rates set)
                    trial[t_off:] = [f"({v} if not is_sampled else {s})"
                                     for v, s in zip(trial[t_off:], t)]
                src(f"stage_{k} = {self._stage_call(trial, h, stage_control, self.ch('u', 0))}")
                previous = [f"stage_{k}[{rate_at + i}]" for i in range(size)]
            update = [f"{s} + dt / 6.0 * ({rates[i]} + 2.0 * stage_1[{rate_at + i}] + 2.0 * "
                      f"stage_2[{rate_at + i}] + stage_3[{rate_at + i}])" for i, s in enumerate(state)]
        else:
            update = [f"{s} + dt * {rates[i]}" for i, s in enumerate(state)]
        for s, value in zip(state[:t_off], update):
            src(f"{s} = {value}")
        # θ̂ moved (th_moved_), then clipped to the box (the upper bound, then the lower)
        moved = [f"th_moved_{i}" for i in range(q)]
        clipped = [f"th_clipped_{i}" for i in range(q)]
        box = []
        for i in range(q):
            box += [f"{clipped[i]} = {moved[i]} if {moved[i]} < th_upper_{i} else th_upper_{i}",
                    f"{t[i]} = {clipped[i]} if {clipped[i]} > th_lower_{i} else th_lower_{i}",
                    f"if {t[i]} > th_max_{i}:", f"    th_max_{i} = {t[i]}",
                    f"if {t[i]} < th_min_{i}:", f"    th_min_{i} = {t[i]}"]
        if sampled:
            # a sampled controller's θ̂ moves by its discrete law, θ̂_{k+1} = θ̂_k + T_s·θ̂'(t_k),
            # at the sample's last step (with the sample's rate), and is clipped then
            for i in range(q):
                src(f"{moved[i]} = ({update[t_off + i]}) if not is_sampled else "
                    f"({t[i]} + period * {self.rate[i]} if last else {t[i]})")
            with src.block("if last:"):
                src(*box)
            with src.block("else:"):
                src(*(f"{t[i]} = {moved[i]}" for i in range(q)))
            src("phase = 0 if last else phase + 1")
        else:
            src(*(f"{moved[i]} = {update[t_off + i]}" for i in range(q)), *box)
        src("done = step + 1")
        bounded = " & ".join(f"(abs({s}) <= bound)" for s in state)  # no branch per state
        with src.block(f"if not ({bounded}):"):
            src("diverged_at = done * dt", "break")

    def _keep_excursion(self, src: _Source, weights: list, instant: str, *, last: bool = False) -> None:
        """Record θ̂ and ``instant`` (a step) where Σ w_i (θ̂_i − θ̂_i(0))² is the largest
        so far: how far θ̂ has moved over the frozen loop's parameters (``last``: at the
        run's end, after which nothing reads the largest)."""
        t, q = self.t, self.st.q
        excursion = "excursion_end" if last else "excursion"
        src(f"{excursion} = " + _sum([f"excursion_weight_{i} * ({t[i]} - th0_{i}) * ({t[i]} - th0_{i})"
                                      for i in weights]))
        with src.block(f"if {excursion} > largest:"):
            if not last:
                src(f"largest = {excursion}")
            for i in range(q):
                src(f"metrics[b, {self.metrics.at('excursion_theta', i)}] = {t[i]}")
            src(f"metrics[b, {self.metrics.at('excursion_step')}] = {instant}")

    def _finish(self, src: _Source, state: list, weights: list) -> None:
        st = self.st
        q = st.q
        t = self.t
        for i, s in enumerate(state):
            src(f"state[b, {i}] = {s}")
        for i in range(q):
            src(f"metrics[b, {self.metrics.at('theta_max', i)}] = th_max_{i}",
                f"metrics[b, {self.metrics.at('theta_min', i)}] = th_min_{i}")
        for name in CARRY_FIELDS:
            src(f"carry[b, {_C[name]}] = {'diverged_at' if name == 'diverged' else name}")
        if "sampled" in st.features:
            held = len(CARRY_FIELDS)
            for i in range(q):
                src(f"carry[b, {held + i}] = {self.rate[i]}", f"carry[b, {held + q + i}] = omega_{i}")
        if st.m > 1:
            src(*(f"carry[b, {len(CARRY_FIELDS) + 2 * q + j}] = u_prev_{j}" for j in range(st.m)))
        src("diverged[b] = diverged_at")
        with src.block("if math.isnan(diverged_at) and stop < steps:"):
            src("continue  # the run goes on in the next block")
        # the rows a diverged run never reached (the arrays come uninitialised)
        with src.block("for rest in range(row, trace.shape[0]):"):
            src("trace[rest, :] = np.nan")
        with src.block("for rest in range(window_row, wtrace.shape[0]):"):
            src("wtrace[rest, :] = np.nan")
        with src.block("if math.isnan(diverged_at):"):
            # the end of the run is an instant too
            self._keep_excursion(src, weights, "steps", last=True)
        src("duration = done * dt")
        for metric, value in (("rms_error", "math.sqrt(err_sq_integral / duration)"),
                              ("max_error", "math.sqrt(err_sq_max)"),
                              ("rms_control", "math.sqrt(u_sq_integral / duration)"),
                              ("max_abs_control", "max_u"),
                              ("saturated_fraction", "saturated / max(done, 1)"),
                              ("parameter_rate_rms", "math.sqrt(rate_sq_integral / duration)"),
                              ("parameter_rate_max", "math.sqrt(rate_sq_max)"),
                              ("delta_u_rms", "math.sqrt(du_sq_integral / duration)"),
                              ("delta_u_max", "du_max")):
            src(f"metrics[b, {self.metrics.at(metric)}] = {value}")
        for i in range(q):
            src(f"metrics[b, {self.metrics.at('theta_final', i)}] = {t[i]} if math.isfinite({t[i]}) else np.nan")

    def module(self) -> str:
        stage = self.stage()  # first: it collects the parameters the batch function reads
        batch = self.batch()
        header = [
            '"""Generated by raclab._engine for one loop structure; do not edit."""',
            "import math", "import numpy as np", "from numba import njit",
            # reference counting only where a user function hands arrays around
            f"_OPTIONS = dict(cache=True, error_model='numpy'{'' if self.user else ', _nrt=False'})",
            "_plant_function = None", "_control_function = None", "",
            "",
            "@njit(**_OPTIONS)",
            "def _window(windows, index):",
            '    """[start, stop) of window ``index`` (never, when there is none)."""',
            "    if index < windows.shape[0] and windows[index, 0] >= 0:",
            "        return windows[index, 0], windows[index, 1]",
            "    return 1 << 62, 1 << 62", ""]
        return "\n".join(header) + "\n" + stage + "\n\n" + batch


_SOURCE_HASH = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
_LOADED: dict = {}
_COMPILED_FORMS: dict = {}  # (code, file, mtime, size) -> the function the kernel compiles
_COMPILE_RECURSION_LIMIT = 100_000
_RECURSION_LOCK = threading.Lock()
_compiling = [0, 0]  # callers inside compiling(), the recursion limit before the first
_LOCK = threading.Lock()


def kernel_directory() -> Path:
    """Where generated kernels are written (see the module docstring)."""
    numba_cache = os.environ.get("NUMBA_CACHE_DIR")
    if numba_cache:
        return Path(numba_cache) / "raclab-kernels"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "raclab" / "kernels"


@contextlib.contextmanager
def compiling():
    """Around a kernel's first call, which compiles it: numba's SSA pass recurses once per
    basic block between a local's definition and its use, and the kernel of a large
    structure has thousands. Python 3.11 runs that Python-to-Python recursion without
    growing the C stack; the usual limit is restored after (C code recursing that deep
    would overflow its stack instead of raising)."""
    with _RECURSION_LOCK:
        if _compiling[0] == 0:
            _compiling[1] = sys.getrecursionlimit()
            sys.setrecursionlimit(max(_compiling[1], _COMPILE_RECURSION_LIMIT))
        _compiling[0] += 1
    try:
        yield
    finally:
        with _RECURSION_LOCK:
            _compiling[0] -= 1
            if _compiling[0] == 0:
                sys.setrecursionlimit(_compiling[1])


def source_for(structure: Structure) -> str:
    """The generated source of a structure's kernel (for reading and tests)."""
    return _Generator(structure).module()


def kernel_for(structure: Structure):
    """The compiled batch kernel of ``structure``: ``(first, last, *arguments)`` as
    simulate packs them; generated and imported once per process, compiled once per
    machine (numba's cache of the generated file)."""
    key = structure.key()
    with _LOCK:
        if key in _LOADED:
            return _LOADED[key]
        text = source_for(structure)
        path = _write(f"k_{key}.py", text)
        name = f"raclab._kernels.k_{key}"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        plant, control = structure.functions
        if plant is not None:
            module._plant_function = _inlined(plant)
        if control is not None:
            module._control_function = _inlined(control)
        _LOADED[key] = module._run_batch
        return module._run_batch


def _inlined(function):
    """The user's function compiled to be inlined where the kernel calls it."""
    return numba.njit(inline="always", error_model="numpy")(_compiled_form(function))


def _compiled_form(function):
    """The Python function the kernel compiles for a user's numba function: its definition
    read from its source file with ``return np.array([a, b, ...])`` returning the tuple
    ``(a, b, ...)`` (the kernel only indexes the result, and a tuple costs no allocation at
    every step), when that file still compiles to the code in memory; else the function as
    it is (no file, a closure, a file edited since, or returns kept as arrays)."""
    py_func = function.py_func
    code = py_func.__code__
    try:
        stat = os.stat(code.co_filename)
    except (OSError, ValueError):  # no file (defined at a prompt)
        return py_func
    if code.co_freevars:  # a closure: its cells are its own, a copy would not have them
        return py_func
    memo = (code, code.co_filename, stat.st_mtime_ns, stat.st_size)
    if memo not in _COMPILED_FORMS:  # the copy, or None (compiled as it is)
        _COMPILED_FORMS[memo] = _rewritten(py_func)
    return _COMPILED_FORMS[memo] or py_func


def _rewritten(py_func):
    """The function's tuple-returning copy from its file, or None."""
    code = py_func.__code__
    try:
        tree = ast.parse(Path(code.co_filename).read_text())
        module = compile(tree, code.co_filename, "exec", dont_inherit=True)
    except (OSError, UnicodeDecodeError, SyntaxError, ValueError):
        return None
    if not any(_code_digest(c) == _code_digest(code) for c in _codes(module)):
        return None  # the file no longer holds the function that runs
    definition = next((node for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)
                       and node.name == code.co_name
                       and min([node.lineno] + [d.lineno for d in node.decorator_list])
                       == code.co_firstlineno), None)
    if definition is None:
        return None
    rewriter = _ArrayReturnsAsTuples()
    rewriter.visit(definition)
    if not rewriter.rewritten or rewriter.kept:
        return None
    definition.decorator_list = []
    namespace = {}
    exec(compile(ast.fix_missing_locations(ast.Module([definition], [])), code.co_filename,
                 "exec", dont_inherit=True), py_func.__globals__, namespace)
    return namespace[definition.name]


def _codes(code):
    """A code object and every code object nested in it."""
    yield code
    for constant in code.co_consts:
        if isinstance(constant, types.CodeType):
            yield from _codes(constant)


class _ArrayReturnsAsTuples(ast.NodeTransformer):
    """``return np.array([...])`` (or ``numpy.array``, ``np.asarray``) as ``return (...)``,
    counting the returns rewritten and those kept (used only when none is kept: a
    function returning a tuple here and an array there would not compile)."""

    def __init__(self):
        self.rewritten = self.kept = 0

    def visit_Return(self, node):
        value = node.value
        if (isinstance(value, ast.Call) and isinstance(value.func, ast.Attribute)
                and value.func.attr in ("array", "asarray") and isinstance(value.func.value, ast.Name)
                and value.func.value.id in ("np", "numpy") and len(value.args) == 1
                and not value.keywords and isinstance(value.args[0], (ast.List, ast.Tuple))):
            node.value = ast.Tuple(elts=value.args[0].elts, ctx=ast.Load())
            self.rewritten += 1
        else:
            self.kept += 1
        return node

    def visit_FunctionDef(self, node):  # nested functions keep their own returns
        node.body = [self.visit(statement) if not isinstance(statement, ast.FunctionDef)
                     else statement for statement in node.body]
        return node


def _write(filename: str, text: str) -> Path:
    """The file holding ``text``: left alone when it exists with that content (rewriting it
    would change its time stamp and void numba's cache of it); else written atomically."""
    for directory in (kernel_directory(), Path(tempfile.gettempdir()) / f"raclab-kernels-{os.getpid()}"):
        path = directory / filename
        try:
            if path.is_file() and path.read_text() == text:
                return path
            directory.mkdir(parents=True, exist_ok=True)
            partial = directory / f".{filename}.{os.getpid()}.{threading.get_ident()}"
            partial.write_text(text)
            os.replace(partial, path)
            return path
        except OSError:
            continue
    raise OSError(f"cannot write the simulation kernel {filename} to {kernel_directory()} or "
                  f"a temporary directory")
