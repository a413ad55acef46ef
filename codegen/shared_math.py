"""The transcendentals both environment drivers share (``codegen/auv_math.h``), and how each is wired to them.

glibc's scalar ``sin`` and libmvec's vector ``sin`` round a few ulps apart, and an environment run
(quantised sensors, rate limits) turns one ulp into a different run, so the environment lanes with
libmvec agree with the scalar environment driver only as a study.  ``auv_math.h`` writes each
function the environment's estimator, laws and plant call once, branch-free from +, -, *, /, sqrt
and bit operations (its header comment has the method and the accuracy): the scalar driver calls it
through :func:`redirect_header` (``-include``-d before CasADi's generated C, so its ``sin(a)`` is
``auv_m_sin(a)``), the lanes through :func:`lane_declarations` (inlined in the ``omp simd`` loop and
vectorised there).  Both are compiled without FMA contraction, so they agree to the bit.

A function outside :data:`SHARED_MATH` (no environment function calls one today) is glibc's in both:
the scalar code calls it, and the lanes call it once per lane (``math="exact"``'s wrapper), still
bit-identical, only slower.
"""

from __future__ import annotations

__all__ = ["MATH_HEADER", "REDIRECT_HEADER", "SHARED_MATH", "lane_declarations", "redirect_header"]

#: The header of the shared functions, shipped in this package.
MATH_HEADER = "auv_math.h"
#: The header the scalar environment library is compiled with (``-include``), written by :func:`redirect_header`.
REDIRECT_HEADER = "auv_math_redirect.h"
#: libm name -> arity of every function ``auv_math.h`` defines (as ``auv_m_<name>``).
SHARED_MATH = {"sin": 1, "cos": 1, "exp": 1, "tanh": 1, "atan": 1, "atan2": 2, "asin": 1, "atanh": 1}


def redirect_header() -> str:
    """C text that makes every call of a :data:`SHARED_MATH` function in the code after it call ``auv_m_<name>``.

    ``<math.h>`` is included first (through ``auv_math.h``), so its declarations are read before the
    macros exist and its include guard keeps the generated code's own ``#include <math.h>`` out.
    """
    lines = ["/* written by auvdepth.codegen.shared_math: the shared transcendentals (auv_math.h) for CasADi's C */",
             f'#include "{MATH_HEADER}"']
    for name, arity in SHARED_MATH.items():
        args = ", ".join(f"a{i}" for i in range(arity))
        lines.append(f"#define {name}({args}) auv_m_{name}({args})")
    return "\n".join(lines) + "\n"


def lane_declarations(names, arity) -> list[str]:
    """The lane step's ``auv_<name>`` of each of ``names`` (libm names; ``arity(name)`` its operands):
    ``auv_m_<name>`` inlined where the header has it, else glibc's, once per lane (``declare simd``)."""
    out = [f'#include "{MATH_HEADER}"']
    for name in names:
        args = ", ".join(f"double a{i}" for i in range(arity(name)))
        call = ", ".join(f"a{i}" for i in range(arity(name)))
        if name in SHARED_MATH:
            out.append(f"static inline __attribute__((always_inline)) double auv_{name}({args}) "
                       f"{{ return auv_m_{name}({call}); }}")
        else:                        # neither static nor inlined: else GCC leaves the loop scalar (simd.py)
            out.append(f"#pragma omp declare simd notinbranch\n"
                       f"__attribute__((noinline)) double auv_{name}({args}) {{ return {name}({call}); }}")
    return out
