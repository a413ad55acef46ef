"""A long lane function written as a sequence of parts, each its own ``omp simd`` loop.

GCC's time on one function grows faster than the function: the lane step of ``nmpc`` (about
260 k SX instructions, three Gauss-Newton passes over a 20-interval rollout) took 28 min of CPU
and 6.4 GB as one loop body, while the 81 k of the older two-pass step took about 2 min.  So a
function of more than :data:`PART_INSTRUCTIONS` instructions is cut, in the order of its SX
algorithm, into parts of that many; each part is a ``noinline`` function with its own lane loop,
and the work variables that one part computes and a later part reads pass through a lane buffer
(``s[slot * K + l]``, on the stack of the caller) instead of living in one huge body.

Only loads and stores of doubles are added between the parts: every operation is the one the
single-loop function performs, on the same operands, so the parts give its results to the bit
(a test compares them).  A function of at most :data:`PART_INSTRUCTIONS` instructions is written
as one loop, as before.
"""

from __future__ import annotations

import dataclasses

__all__ = ["PARTS_OPTIMISATION", "PART_INSTRUCTIONS", "Part", "Statement", "lane_function_text", "library_flags", "split"]

#: SX instructions per part.  GCC compiles a part in time about linear in its size up to some
#: thousands of instructions (docs/simd.md, "nmpc in lanes"); a longer part costs superlinear compile
#: time, a shorter one more buffer traffic between the parts.
PART_INSTRUCTIONS = 4000
#: The optimisation flags of a lane library with a function in parts, in place of -O3.  On 16 k of
#: nmpc's instructions (AVX-512 only) GCC took 10.1 s at -O3 (2.8 s of it in loop distribution, useless
#: on a straight-line body), 7.1 s at -O3 without it and 4.1 s at -O1, which keeps the forced
#: vectorisation of ``omp simd`` loops.  For AVX2 (two vectors a value, a loop of two iterations) -O1
#: took 10.9 s, 5.5 of them in induction-variable optimisation over the thousands of addresses of a
#: part; -fno-ivopts: 7.4 s.  Neither flag changes what an operation rounds to.
PARTS_OPTIMISATION = ("-O1", "-fno-ivopts")


@dataclasses.dataclass(frozen=True)
class Statement:
    """One C statement of the lane loop and the work variables (``w<slot>``) it reads and writes."""

    #: The C text, e.g. ``w3 = w1*w2;``.
    text: str
    #: Slots read.
    reads: tuple[int, ...] = ()
    #: Slots written.
    writes: tuple[int, ...] = ()


@dataclasses.dataclass(frozen=True)
class Part:
    """A run of consecutive statements with what it takes from earlier parts and leaves for later ones."""

    #: The statements, in order.
    statements: tuple[Statement, ...]
    #: Slots read before the part writes them: loaded from the lane buffer first.
    loads: tuple[int, ...]
    #: Slots the part writes that a later part reads (before writing them): stored to the buffer last.
    stores: tuple[int, ...]

    def slots(self) -> list[int]:
        """Every slot the part declares (read or written), sorted."""
        used = set(self.loads)
        for s in self.statements:
            used.update(s.reads)
            used.update(s.writes)
        return sorted(used)


def library_flags(flags: tuple, instructions, size: int = PART_INSTRUCTIONS) -> tuple:
    """A lane library's compiler ``flags``, with -O3 replaced by :data:`PARTS_OPTIMISATION` when one of its
    functions (``instructions``: their SX instruction counts) has more than ``size`` and is written in parts."""
    if max(instructions, default=0) <= size:
        return tuple(flags)
    return tuple(f for flag in flags for f in (PARTS_OPTIMISATION if flag == "-O3" else (flag,)))


def _first_reads(statements) -> tuple[set, set]:
    """``(read before written, written)`` slots of a run of statements."""
    read_first, written = set(), set()
    for s in statements:
        read_first.update(r for r in s.reads if r not in written)
        written.update(s.writes)
    return read_first, written


def split(statements: list[Statement], size: int = PART_INSTRUCTIONS) -> list[Part]:
    """Cut ``statements`` into parts of ``size`` statements and find what each part passes on.

    Backward liveness over the parts: what part p must store is what it writes and a later part reads
    before writing it (the live-in of the parts after p), and what it loads is what it reads first.
    """
    chunks = [tuple(statements[i:i + size]) for i in range(0, len(statements), size)] or [()]
    sets = [_first_reads(c) for c in chunks]
    live_after, parts = set(), []
    for chunk, (read_first, written) in zip(reversed(chunks), reversed(sets), strict=True):
        parts.append(Part(chunk, tuple(sorted(read_first)), tuple(sorted(written & live_after))))
        live_after = read_first | (live_after - written)
    if live_after:                                  # the first part reads a variable nothing wrote
        raise ValueError(f"work variables {sorted(live_after)[:5]} are read before any statement writes them")
    return parts[::-1]


def _declare(slots) -> list[str]:
    return [f"double {', '.join(f'w{i}' for i in slots[j:j + 16])};" for j in range(0, len(slots), 16)]


def _loop(head: str, statements: list[str]) -> str:
    return (f"{head}#pragma omp simd\n    for (int l = 0; l < K; l++) {{\n"
            + "".join(f"        {s}\n" for s in statements) + "    }\n}\n")


def lane_function_text(name: str, attr: str, n_in: int, n_out: int, parts: list[Part], n_work: int) -> str:
    """C text of ``static void <name>(const double *const *arg, double *const *res)`` running ``parts``.

    One part: the single lane loop.  More: ``<name>_p<j>`` per part, each a lane loop that loads its
    slots from the buffer ``s``, and ``<name>`` calling them in order on a buffer of its stack.
    ``attr`` is the functions' attributes (target and ``noinline``); ``n_work`` the function's work
    variables (``sz_w``), all declared by the single loop.
    """
    ins = "".join(f"    const double *restrict a{i} = arg[{i}];\n" for i in range(n_in))
    res = "".join(f"    double *restrict r{i} = res[{i}];\n" for i in range(n_out))
    signature = "(const double *const *arg, double *const *res"
    if len(parts) == 1:
        part = parts[0]
        return _loop(f"static {attr}void {name}{signature}) {{\n{ins}{res}",
                     _declare(list(range(n_work))) + [s.text for s in part.statements])
    buffered = sorted({slot for p in parts for slot in p.stores})
    index = {slot: k for k, slot in enumerate(buffered)}
    out = []
    for j, part in enumerate(parts):
        loads = [f"w{slot} = s[{index[slot]} * K + l];" for slot in part.loads]
        stores = [f"s[{index[slot]} * K + l] = w{slot};" for slot in part.stores]
        out.append(_loop(f"static {attr}void {name}_p{j}{signature}, double *restrict s) {{\n{ins}{res}",
                         _declare(part.slots()) + loads + [s.text for s in part.statements] + stores))
    calls = "".join(f"    {name}_p{j}(arg, res, s);\n" for j in range(len(parts)))
    out.append(f"static {attr}void {name}{signature}) {{\n"
               f"    double s[{max(len(buffered), 1)} * K] __attribute__((aligned(64)));\n{calls}}}\n")
    return "\n".join(out)
