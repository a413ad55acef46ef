"""The optimisation level of a generated function too large for GCC to optimise in reasonable time.

Policy only: :class:`auvdepth.codegen.compilation.BuildSpec`'s ``generated_cflags`` is the mechanism (the
generated file compiled on its own with these flags appended); the lane libraries' own rule for a function
in parts is :func:`auvdepth.codegen.lane_parts.library_flags`.
"""

from __future__ import annotations

__all__ = ["LARGE_FUNCTION_INSTRUCTIONS", "large_function_cflags"]

#: A generated function of more SX instructions than this is compiled at -O0 (:func:`large_function_cflags`).
#: GCC's time on one straight-line function grows faster than the function: nmpc's step of 259 k
#: instructions took 2 min at -O3, its step of 559 k (four RK4 steps an interval) 32 min of wall time,
#: 470 s of CPU and 7.1 GB at -O1, 28 s and 4.1 GB at -O0.  Without fast-math and FMA contraction
#: (no -march) every optimisation level performs the same IEEE operations, so the results are the same
#: to the bit (the same nmpc run's table at -O3 and -O0: byte-identical); -O0 costs run time instead
#: (about 1.5x on a whole nmpc sim).  Every other law's step is under 20 k instructions.
LARGE_FUNCTION_INSTRUCTIONS = 100_000


def large_function_cflags(functions) -> tuple:
    """``generated_cflags`` for ``functions``: ``("-O0",)`` if one of them has more SX instructions than
    :data:`LARGE_FUNCTION_INSTRUCTIONS` (MX functions count as small), else ``()``."""
    sizes = [f.n_instructions() for f in functions if f.is_a("SXFunction")]
    return ("-O0",) if sizes and max(sizes) > LARGE_FUNCTION_INSTRUCTIONS else ()
