"""A lane-batched closed-loop step, emitted as C from the step's SX algorithm.

The scalar library (:mod:`auvdepth.codegen.library`) compiles CasADi's own C
code: one call advances one run.  This module walks the same SX algorithm
(``Function.instruction_id/input/output/constant``) and writes a function
that advances ``K`` runs at once, one run per SIMD lane:

- every input and output is stored as a struct of arrays, element ``j`` of
  lane ``l`` at ``[j * K + l]``;
- the whole algorithm is the body of one ``#pragma omp simd`` loop over the
  lanes, each work variable a scalar local, so the compiler keeps every
  variable in a vector register (or spills it) and issues one vector
  instruction per SX instruction;
- the function is written once per instruction set (AVX-512, AVX2, and a
  baseline x86-64 fallback), each with its own ``target`` attribute; the lane
  driver (``codegen/lanes.c``) chooses one at run time with
  ``__builtin_cpu_supports``.

Each SX operation is written with the C semantics of CasADi's generated code
(comparisons give 0/1, ``if_else_zero(c, x) = c ? x : 0``, ``fmin``/``fmax``
as glibc's: the first operand on ties, the other operand of a NaN), and the
library is compiled without FMA contraction, so every arithmetic instruction
rounds exactly as in the scalar step.  Only the transcendentals can differ:

- ``math="libmvec"``: ``sin``, ``cos``, ``atan``, ... are declared
  ``simd("notinbranch")``, so GCC calls glibc's vector versions
  (``_ZGVeN8v_sin``, ``_ZGVdN4v_sin``); they are accurate to a few ulps, not
  bit-identical to the scalar ``sin`` (docs/simd.md has the measured bound);
- ``math="exact"``: the scalar glibc functions, one lane at a time, wrapped
  in ``declare simd`` functions; bit-identical to the scalar path and slower;
- ``math="shared"``: the functions of ``codegen/auv_math.h``
  (:mod:`.shared_math`), inlined and vectorised; bit-identical to a scalar
  library compiled with the same header, as the environment libraries are.

Sizes are never typed: :func:`lane_spec` derives them from the
``casadi.Function`` as ``library.step_spec`` does for the scalar driver.
"""

from __future__ import annotations

import ctypes
import functools
import json
import warnings

import casadi as ca
import numpy as np

from ..control.closed_loop import OPTS
from ..errors import BuildError, InputError
from .compilation import BuildResult, BuildSpec, build
from .lane_parts import PART_INSTRUCTIONS, Statement, lane_function_text, library_flags, split
from .loading import bind, check_identity, identity, load
from .run_structs import BatchArgs
from .shared_math import MATH_HEADER, lane_declarations
from .sources import RUN_HEADER, THREADS_HEADER, package_source

__all__ = [
    "DEFAULT_LANES",
    "ISAS",
    "ISA_NAMES",
    "MATH_MODES",
    "LaneLibrary",
    "LoadedLanes",
    "emit_lane_functions",
    "emit_lane_step",
    "flop_count",
    "isa_level",
    "lane_isa",
    "lane_library",
    "lane_spec",
    "lanes_or_scalar",
    "math_functions",
    "simd_supported",
]

#: Transcendental implementations of the lane step (see the module docstring).
MATH_MODES = ("libmvec", "exact", "shared")
#: Instruction sets a lane library is compiled for, best first: (name, target
#: attribute, ``__builtin_cpu_supports`` test).  ``baseline`` is plain x86-64
#: (SSE2), the fallback on any CPU.
ISAS = (("avx512", "avx512f,avx512dq,avx2,fma", 'cpu_supports("avx512f") && cpu_supports("avx512dq")'),
        ("avx2", "avx2,fma", 'cpu_supports("avx2") && cpu_supports("fma")'),
        ("baseline", "", "1"))
#: Runs per lane group: one AVX-512 vector of doubles (two AVX2 vectors).
#: 16 and 32 lanes measured as fast (docs/simd.md), and 8 leaves fewer lanes
#: idle at the end of a batch.
DEFAULT_LANES = 8

#: Compiler flags of the lane libraries.  -ffp-contract=off: no FMA
#: contraction, so a*b+c rounds twice as in the scalar step; -fno-math-errno
#: lets GCC vectorise calls to the math functions (they set no errno then;
#: values are unchanged); -fopenmp-simd honours ``omp simd`` without OpenMP's
#: runtime. No -ffast-math.
CFLAGS = ("-O3", "-fPIC", "-shared", "-pthread", "-fvisibility=hidden", "-fopenmp-simd",
          "-ffp-contract=off", "-fno-math-errno")
LIBS = ("-lmvec", "-lm")

_OP = {getattr(ca, k): k[3:] for k in dir(ca) if k.startswith("OP_")}

# C expression of each binary/unary SX operation, as CasADi's code generator
# writes it (casadi/core/calculus.h), with x, y the operands.  Every select
# is written as bit masks (auv_pick, auv_keep from _HELPERS): GCC if-converts
# ternaries for AVX-512 (mask registers) but, for AVX2 and SSE2, threads the
# chains of comparisons of the reference-segment lookup into branches and
# then cannot vectorise the loop.
_EXPR = {
    "ASSIGN": "{x}", "ADD": "{x}+{y}", "SUB": "{x}-{y}", "MUL": "{x}*{y}", "DIV": "{x}/{y}",
    "NEG": "-{x}", "TWICE": "2.*{x}", "SQ": "{x}*{x}", "INV": "1./{x}",
    # comparisons give 1. or 0. as in C; c ? y : 0 is y with its bits kept or cleared
    "LT": "auv_keep({x}<{y}, 1.)", "LE": "auv_keep({x}<={y}, 1.)", "EQ": "auv_keep({x}=={y}, 1.)",
    "NE": "auv_keep({x}!={y}, 1.)", "NOT": "auv_keep({x}==0, 1.)",
    "AND": "auv_keep(({x}!=0) & ({y}!=0), 1.)", "OR": "auv_keep(({x}!=0) | ({y}!=0), 1.)",
    "IF_ELSE_ZERO": "auv_keep({x}!=0, {y})",
    "FABS": "fabs({x})", "SQRT": "sqrt({x})", "FLOOR": "floor({x})", "CEIL": "ceil({x})",
    "COPYSIGN": "copysign({x},{y})",
    # glibc's fmin/fmax (called by the scalar step): the first operand on ties
    # (so fmin(-0., 0.) = -0.), and C99's rule that a NaN operand yields the other.
    "FMIN": "auv_pick(({x}<={y}) | ({y}!={y}), {x}, {y})", "FMAX": "auv_pick(({x}>={y}) | ({y}!={y}), {x}, {y})",
    "SIGN": "auv_pick({x}<0, -1., auv_pick({x}>0, 1., {x}))",
}
#: Branch-free selects on the bits of doubles (memcpy is GCC's bit cast; vectorised as such).
_HELPERS = """#include <stdint.h>
#include <string.h>
static inline __attribute__((always_inline)) double auv_keep(int c, double y) {
    int64_t b; memcpy(&b, &y, 8); b &= -(int64_t)c; memcpy(&y, &b, 8); return y;
}
static inline __attribute__((always_inline)) double auv_pick(int c, double x, double y) {
    int64_t m = -(int64_t)c, bx, by; memcpy(&bx, &x, 8); memcpy(&by, &y, 8);
    bx = (bx & m) | (by & ~m); memcpy(&x, &bx, 8); return x;
}"""
#: Operations computed by a libm function of the same name (vectorised by libmvec).
_MATH1 = ("SIN", "COS", "TAN", "ASIN", "ACOS", "ATAN", "EXP", "LOG", "SINH", "COSH", "TANH",
          "ASINH", "ACOSH", "ATANH", "LOG1P", "EXPM1", "ERF")
_MATH2 = {"POW": "pow", "CONSTPOW": "pow", "ATAN2": "atan2", "FMOD": "fmod", "HYPOT": "hypot"}


def _math_name(op: str) -> str:
    return _MATH2.get(op, op.lower())


def _c_double(value: float) -> str:
    """An exact C literal of a double (hex float; inf and NaN spelled out)."""
    if value != value:
        return "(0./0.)"
    if value in (float("inf"), float("-inf")):
        return "(1./0.)" if value > 0 else "(-1./0.)"
    return f"({float(value).hex()})"


def math_functions(f: ca.Function) -> list[str]:
    """The libm names of the transcendentals ``f``'s SX algorithm calls (``sin``, ``atan2``, ...), sorted."""
    names = set()
    for k in range(f.n_instructions()):
        op = _OP.get(f.instruction_id(k))
        if op in _MATH1 or op in _MATH2:
            names.add(_math_name(op))
    return sorted(names)


def _body(f: ca.Function, fn: dict, ablate=frozenset()) -> list[Statement]:
    """Statements of the lane loop: one per SX instruction (``ablate``: see :func:`emit_lane_step`)."""
    lines = []
    for i in range(f.n_out()):                 # structural zeros of an output are written as 0
        written = set(f.sparsity_out(i).row()) if f.sparsity_out(i).is_column() else set()
        lines += [Statement(f"r{i}[{j} * K + l] = 0.;") for j in range(f.numel_out(i)) if j not in written]
    dense_in = [f.sparsity_in(i).row() if f.sparsity_in(i).is_column() else None for i in range(f.n_in())]
    dense_out = [f.sparsity_out(i) for i in range(f.n_out())]
    for k in range(f.n_instructions()):
        op = _OP.get(f.instruction_id(k), str(f.instruction_id(k)))
        ins, outs = f.instruction_input(k), f.instruction_output(k)
        if op == "INPUT":
            i, nz = ins
            rows = dense_in[i]
            if rows is None:
                raise InputError(f"{f.name()}: input {f.name_in(i)} is not a column vector; the lane emitter needs one")
            lines.append(Statement(f"w{outs[0]} = a{i}[{rows[nz]} * K + l];", (), (outs[0],)))
        elif op == "OUTPUT":
            i, nz = outs
            lines.append(Statement(f"r{i}[{dense_out[i].row()[nz]} * K + l] = w{ins[0]};", (ins[0],)))
        elif op == "CONST":
            lines.append(Statement(f"w{outs[0]} = {_c_double(f.instruction_constant(k))};", (), (outs[0],)))
        else:
            lines.append(Statement(f"w{outs[0]} = {_expression(f, op, ins, fn, ablate)};", tuple(ins), (outs[0],)))
    return lines


def _expression(f: ca.Function, op: str, ins, fn: dict, ablate) -> str:
    """The C expression of one SX operation on the work variables ``ins``."""
    x = f"w{ins[0]}"
    y = f"w{ins[1]}" if len(ins) > 1 else ""
    if op == "DIV" and "div" in ablate:
        return f"{x}*{y}"
    if (op in _MATH1 or op in _MATH2) and "transcendental" in ablate:
        return x
    if op in _EXPR:
        return _EXPR[op].format(x=x, y=y)
    if op in _MATH1:
        return f"{fn[_math_name(op)]}({x})"
    if op in _MATH2:
        return f"{fn[_math_name(op)]}({x}, {y})"
    raise InputError(f"{f.name()}: SX operation OP_{op} has no lane version; add it to auvdepth.codegen.simd._EXPR")


def _declarations(names: list[str], math: str) -> list[str]:
    """Declarations of the lane loop's math functions ``auv_<name>``.

    ``libmvec``: ``auv_sin`` is glibc's ``sin`` under another C name (an asm
    label), declared ``simd("notinbranch")`` and ``const``, so GCC calls
    libmvec's ``_ZGVeN8v_sin``/``_ZGVdN4v_sin``/``_ZGVbN2v_sin`` (the vector
    name follows the symbol) and, not seeing the builtin ``sin``, does not
    fuse sin/cos pairs into a scalar ``sincos`` call, which stops vectorisation.
    ``exact``: ``auv_sin`` is a ``declare simd`` wrapper whose clones call the
    scalar ``sin`` once per lane.  It is ``noinline`` with external linkage
    (hidden by the flags): GCC 12 vectorises no loop that calls a *static*
    ``declare simd`` function, nor one into which the wrappers were inlined
    (both "no vectype"), and the whole lane loop then ran one lane at a time
    (measured: as slow as the scalar batch).
    ``shared``: :func:`.shared_math.lane_declarations`.
    """
    if math == "shared":
        return lane_declarations(names, lambda name: 2 if name in _MATH2.values() else 1)
    out = []
    for name in names:
        arity = 2 if name in _MATH2.values() else 1
        if math == "libmvec":
            params = ", ".join(["double"] * arity)
            out.append(f'double auv_{name}({params}) __asm__("{name}") '
                       f'__attribute__((simd("notinbranch"), const));')
        else:
            args = ", ".join(f"double a{i}" for i in range(arity))
            call = ", ".join(f"a{i}" for i in range(arity))
            out.append(f"#pragma omp declare simd notinbranch\n"
                       f"__attribute__((noinline)) double auv_{name}({args}) {{ return {name}({call}); }}")
    return out


def emit_lane_step(f: ca.Function, lanes: int = DEFAULT_LANES, math: str = "libmvec", ablate=frozenset(),
                   part_size: int = PART_INSTRUCTIONS) -> str:
    """C source of the lane step of ``f``, once per instruction set.

    Parameters
    ----------
    f : casadi.Function
        An SX function with column-vector inputs and outputs.
    lanes : int
        K, runs per call.
    math : {"libmvec", "exact", "shared"}
        Transcendentals (module docstring).
    ablate : set of {"div", "transcendental"}
        For measuring what bounds the step only (wrong results): each
        division becomes a multiplication, each transcendental the identity.
    part_size : int
        SX instructions per lane loop: a longer function is written in parts (:mod:`.lane_parts`).

    Returns
    -------
    str
        Defines ``static void auv_lanes_<isa>(const double *const *arg,
        double *const *res)`` for each of :data:`ISAS`: ``arg[i]`` holds
        input i as ``numel_in(i) * K`` doubles (element-major, lane-minor),
        ``res[i]`` output i likewise.
    """
    return emit_lane_functions({"auv_lanes": f}, lanes, math, ablate, part_size)


def emit_lane_functions(functions: dict, lanes: int = DEFAULT_LANES, math: str = "libmvec",
                        ablate=frozenset(), part_size: int = PART_INSTRUCTIONS) -> str:
    """C source of the lane versions of several functions, sharing one header (K, helpers, math).

    Parameters
    ----------
    functions : dict
        C name prefix -> SX function: each gets ``static void <prefix>_<isa>(arg, res)`` per
        instruction set, as :func:`emit_lane_step` writes ``auv_lanes_<isa>``.
    lanes, math, ablate, part_size
        As for :func:`emit_lane_step`.

    Returns
    -------
    str
    """
    if math not in MATH_MODES:
        raise InputError(f"math must be one of {', '.join(MATH_MODES)}, got {math!r}")
    for f in functions.values():
        if not f.is_a("SXFunction"):
            raise InputError(f"{f.name()} is not an SX function; the lane emitter reads SX instructions")
    names = sorted(set().union(*(math_functions(f) for f in functions.values())))
    fn = {n: f"auv_{n}" for n in names}
    heads = [f"/* lane step of {f.name()}: {f.n_instructions()} SX instructions, K = {lanes}, math = {math} */"
             for f in functions.values()]
    out = [*heads, f"#define K {lanes}", "#include <math.h>", _HELPERS, *_declarations(names, math), ""]
    for prefix, f in functions.items():
        out += _lane_function(f, prefix, fn, frozenset(ablate), part_size)
    return "\n".join(out)


def _lane_function(f: ca.Function, prefix: str, fn: dict, ablate: frozenset, part_size: int) -> list[str]:
    """``<prefix>_<isa>`` of ``f`` for each of :data:`ISAS` (the body of :func:`emit_lane_functions`), in
    parts of ``part_size`` instructions where it is longer (:mod:`.lane_parts`)."""
    parts = split(_body(f, fn, ablate), part_size)
    out = []
    for isa, target, _ in ISAS:
        attr = f'__attribute__((target("{target}"), noinline)) ' if target else "__attribute__((noinline)) "
        out.append(lane_function_text(f"{prefix}_{isa}", attr, f.n_in(), f.n_out(), parts, f.sz_w()))
    return out


def flop_count(f: ca.Function) -> dict:
    """Floating-point operations of one step, by kind.

    Parameters
    ----------
    f : casadi.Function

    Returns
    -------
    dict
        ``arith`` (add, sub, mul, neg, twice, sq), ``div``, ``transcendental``
        (sin, cos, ...), ``select`` (comparisons, if_else_zero, not, fmin,
        fmax, fabs: work done by blend and mask instructions), ``moves``
        (inputs, outputs, constants), ``total`` (all but moves).
    """
    kinds = {"arith": 0, "div": 0, "transcendental": 0, "select": 0, "moves": 0}
    for k in range(f.n_instructions()):
        op = _OP.get(f.instruction_id(k))
        if op in ("INPUT", "OUTPUT", "CONST", "ASSIGN"):
            kinds["moves"] += 1
        elif op in ("DIV", "INV", "SQRT"):
            kinds["div"] += 1
        elif op in _MATH1 or op in _MATH2:
            kinds["transcendental"] += 1
        elif op in ("ADD", "SUB", "MUL", "NEG", "TWICE", "SQ"):
            kinds["arith"] += 1
        else:
            kinds["select"] += 1
    kinds["total"] = sum(v for k, v in kinds.items() if k != "moves")
    return kinds


def lane_spec(f: ca.Function, key: str, lanes: int = DEFAULT_LANES, math: str = "libmvec",
              ablate=frozenset(), part_size: int = PART_INSTRUCTIONS) -> BuildSpec:
    """The build specification of the lane library of a closed-loop step.

    Parameters
    ----------
    f : casadi.Function
        The step ``(x, xc, t, ...) -> (x_next, xc_next, y)`` of
        :func:`auvdepth.control.closed_loop.closed_loop_step`.
    key : str
        What else identifies the step (the scalar spec's ``extra_key``).
    lanes : int
        Runs per lane group.
    math : {"libmvec", "exact", "shared"}
    ablate : set of str
        As for :func:`emit_lane_step` (a separately named probe library).
    part_size : int
        As for :func:`emit_lane_step`.

    Returns
    -------
    BuildSpec
        ``<name>_lanes``: no CasADi-generated code, the emitted
        ``lane_step.h`` and ``lanes.c`` behind a preamble of sizes derived
        from ``f``.
    """
    if f.n_out() != 3 or f.numel_in(2) != 1:
        raise InputError(f"{f.name()}: the lane driver expects (x, xc, t, ...) -> (x_next, xc_next, y)")
    sizes = lambda n, get: "{" + ", ".join(str(get(i)) for i in range(n)) + "}"
    tests = {isa: test for isa, _, test in ISAS}
    preamble = [f"/* preamble written by auvdepth.codegen.simd for {f.name()} */",
                f"#define AUV_NIN {f.n_in()}", f"#define AUV_NOUT {f.n_out()}",
                f"#define AUV_IN_SIZES {sizes(f.n_in(), f.numel_in)}",
                f"#define AUV_OUT_SIZES {sizes(f.n_out(), f.numel_out)}",
                f"#define AUV_NX {f.numel_in(0)}", f"#define AUV_NXC {f.numel_in(1)}",
                f"#define AUV_NY {f.numel_out(2)}", f"#define AUV_DT_INDEX {OPTS.offset['dt']}",
                f"#define AUV_ISA_AVX512_TEST ({tests['avx512']})",
                f"#define AUV_ISA_AVX2_TEST ({tests['avx2']})"]
    ablate = frozenset(ablate)
    name = f"{f.name()}_lanes" + "".join(f"_no_{a}" for a in sorted(ablate))
    preamble.append(f'#define AUV_IDENTITY "{identity(name, [f])}"')          # checked at load
    shared = ((MATH_HEADER, package_source(MATH_HEADER)),) if math == "shared" else ()
    return BuildSpec(name=name, functions=(),
                     extra_sources=(("lane_step.h", emit_lane_step(f, lanes, math, ablate, part_size)), *shared,
                                    (THREADS_HEADER, package_source(THREADS_HEADER)),
                                    (RUN_HEADER, package_source(RUN_HEADER)),
                                    ("lanes.c", "\n".join(preamble) + "\n\n" + package_source("lanes.c"))),
                     extra_key=json.dumps({"step": key, "lanes": lanes, "math": math}, sort_keys=True),
                     cflags=library_flags(CFLAGS, [f.n_instructions()], part_size), libs=LIBS)


#: Names of auv_lane_isa's levels.
ISA_NAMES = ("baseline", "avx2", "avx512")
_P, _D, _I64 = ctypes.c_void_p, ctypes.c_double, ctypes.c_int64


@functools.cache
def lane_isa() -> str:
    """The instruction set the lane libraries choose on this CPU (from /proc/cpuinfo).

    Returns
    -------
    str
        One of :data:`ISA_NAMES`, by the tests of :data:`ISAS` (``baseline``
        where the flags cannot be read).
    """
    flags = set()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    break
    except OSError:
        pass
    if {"avx512f", "avx512dq"} <= flags:
        return "avx512"
    return "avx2" if {"avx2", "fma"} <= flags else "baseline"


def simd_supported() -> bool:
    """Whether batches run in lanes by default: the CPU has AVX2 and FMA (or AVX-512).

    Returns
    -------
    bool
        False where the CPU flags cannot be read (then the scalar batch runs).
    """
    return lane_isa() != "baseline"


def isa_level(isa: str | None) -> int:
    """The C drivers' number of an instruction set (:data:`ISA_NAMES`' index); None: -1, the best the CPU runs."""
    return -1 if isa is None else ISA_NAMES.index(isa)


def lanes_or_scalar(build_lanes, required: bool, lanes: str, scalar: str):
    """``build_lanes()``, the lane library a batch runs in, or, when it cannot be built and the lanes were
    not ``required``, None with one warning naming the library (``lanes``) and the scalar driver the batch
    runs instead (``scalar``).

    Raises
    ------
    BuildError
        If the build fails and ``required``.
    """
    try:
        return build_lanes()
    except BuildError as err:
        if required:
            raise
        warnings.warn(f"the {lanes} lane library could not be built, running the {scalar} "
                      f"(simd=False silences this): {str(err).splitlines()[0]}", RuntimeWarning, stacklevel=3)
        return None


class LoadedLanes:
    """A loaded lane library with its C functions bound once: the parts every lane driver exports
    (``<prefix>_count``, ``<prefix>_isa``, ``<prefix>_batch``).

    Attributes
    ----------
    build_result : BuildResult
    lanes : int
        Runs per lane group (K).
    isa : str
        The best instruction set of this CPU the library runs (:data:`ISA_NAMES`).
    math : str
    """

    #: The C drivers' name prefix (``auv_lane`` for lanes.c).
    prefix = "auv_lane"

    def __init__(self, result: BuildResult, math: str):
        self._lib = lib = load(result)
        self.build_result, self.math = result, math
        self.lanes = bind(lib, f"{self.prefix}_count", ctypes.c_int, [])()
        self.isa = ISA_NAMES[bind(lib, f"{self.prefix}_isa", ctypes.c_int, [])()]
        self._batch = bind(lib, f"{self.prefix}_batch", ctypes.c_int,
                           [ctypes.POINTER(BatchArgs), ctypes.c_int, ctypes.c_int])

    def batch(self, args: BatchArgs, n_threads: int, isa: str | None = None) -> int:
        """Call ``<prefix>_batch``: the scalar driver's batch on lane groups, the same arguments.

        Parameters
        ----------
        args : BatchArgs
            The batch (:meth:`~.run_structs.BatchArrays.args`): the driver's inputs, their strides,
            the grid and the output arrays.
        n_threads : int
        isa : str, optional
            Force one of :data:`ISA_NAMES` (clamped to what the CPU runs).

        Returns
        -------
        int
            Threads used.
        """
        used = self._batch(ctypes.byref(args), int(n_threads), isa_level(isa))
        if used < 0:
            raise MemoryError("the lane batch could not allocate its lane buffers")
        return used


class LaneLibrary(LoadedLanes):
    """The lane library of a closed-loop step (built by :func:`lane_library`), and its timers."""

    def __init__(self, result: BuildResult, math: str):
        super().__init__(result, math)
        lib = self._lib
        self._time_step = bind(lib, "auv_lane_time_step", _D, [_P, _P, ctypes.c_int, _I64])
        self._tsc = bind(lib, "auv_lane_tsc", ctypes.c_uint64, [])
        self._mul_chain = bind(lib, "auv_lane_mul_chain", _D, [_I64])
        self._peak = bind(lib, "auv_lane_peak", _D, [ctypes.c_int, _I64])

    def tsc(self) -> int:
        """The CPU's time-stamp counter (``__rdtsc``)."""
        return self._tsc()

    def mul_chain_ticks(self, n: int = 1_000_000, rounds: int = 50) -> float:
        """TSC ticks per multiplication of a dependent chain (4 core cycles each on Intel since Skylake).

        The fastest of many short rounds counts: a round in which the thread was
        preempted only reads slower.
        """
        return min(self._mul_chain(int(n)) for _ in range(rounds))

    def peak_flops_per_tick(self, isa: str | None = None, n: int = 20_000, rounds: int = 50) -> float:
        """Measured add/multiply peak in flops per TSC tick (independent chains; the fastest round counts)."""
        return max(self._peak(isa_level(isa), int(n)) for _ in range(rounds))

    def step_cycles(self, inputs, strides, isa: str | None = None, reps: int = 500, rounds: int = 20) -> float:
        """TSC cycles of one lane-step call (K runs), the lanes loaded with the first K runs.

        Parameters
        ----------
        inputs, strides
            As for :meth:`batch` (at least one run).
        isa : str, optional
        reps : int
            Calls timed per round.
        rounds : int
            Rounds; the fastest counts (a preempted round only reads slower).
        """
        ptrs = (ctypes.c_void_p * len(inputs))(*(a.ctypes.data for a in inputs))
        stride = np.asarray(strides, dtype=np.int64)
        return min(self._time_step(ptrs, stride.ctypes.data, isa_level(isa), int(reps)) for _ in range(rounds))


_LANE_LIBRARIES: dict[str, LaneLibrary] = {}
_SPECS: dict[tuple, BuildSpec] = {}


def lane_library(f: ca.Function, key: str, lanes: int = DEFAULT_LANES, math: str = "libmvec",
                 ablate=frozenset(), part_size: int = PART_INSTRUCTIONS) -> LaneLibrary:
    """Build (or reuse) and load the lane library of a step (:func:`lane_spec`).

    Parameters
    ----------
    f, key, lanes, math, ablate, part_size
        As for :func:`lane_spec`.

    Returns
    -------
    LaneLibrary
        Kept in-process by cache key.

    Raises
    ------
    BuildError
        If the compile fails.
    """
    spec_key = (f.name(), key, int(lanes), math, frozenset(ablate), int(part_size))
    if spec_key not in _SPECS:                 # emitting takes ~20 ms; the build cache is checked every call
        _SPECS[spec_key] = lane_spec(f, key, lanes, math, ablate, part_size)
    result = build(_SPECS[spec_key])
    if result.key not in _LANE_LIBRARIES:
        name = _SPECS[spec_key].name
        check_identity(load(result), identity(name, [f]), result.path)             # before binding
        _LANE_LIBRARIES[result.key] = LaneLibrary(result, math)
    return _LANE_LIBRARIES[result.key]
