"""C code generation, build cache and loading of compiled CasADi functions.

Import from the submodules, e.g. ``from auvdepth.codegen.build import BuildSpec,
build, load``. (``build`` is deliberately not re-exported here: a package
attribute named ``build`` would shadow the ``auvdepth.codegen.build`` module.)
"""

from .runner import (BatchResult, CompiledStep, compiled_step, regen, run_batch, simulate,
                     simulate_generated, step_spec)

__all__ = ["BatchResult", "CompiledStep", "compiled_step", "regen", "run_batch", "simulate",
           "simulate_generated", "step_spec"]
