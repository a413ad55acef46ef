"""A compiled closed-loop library as text, for workers that share no filesystem with the sender.

A task for a remote worker carries a :class:`ShippedStep`: the serialized
CasADi step (``casadi.Function.serialize()``) and the C driver source, plus
the sender's cache key.  :func:`install_step` on the worker turns it back
into a :class:`~auvdepth.codegen.compilation.BuildSpec`, builds it through
the worker's own build cache (a hit when the worker has built it before,
a compile otherwise) and registers it, so that every later
:func:`~auvdepth.codegen.library.compiled_step` with the same arguments uses
exactly the shipped function.
"""

from __future__ import annotations

import dataclasses

import casadi

from ..model.parameters import Vehicle
from .compilation import BuildSpec, cache_key
from .library import CompiledStep, compiled_step, is_registered, register_spec, step_spec


@dataclasses.dataclass(frozen=True)
class ShippedStep:
    """A closed-loop library in a form another machine can build: text only, picklable.

    Attributes
    ----------
    vehicle : Vehicle
        The controller's nominal vehicle (what :func:`compiled_step` is called with).
    controller : str
    substeps : int
    key : str
        The sender's cache key (:func:`auvdepth.codegen.compilation.cache_key`); the receiver's
        differs if its compiler or CasADi version does.
    name : str
    functions : tuple of str
        ``casadi.Function.serialize()`` of each generated function.
    extra_sources : tuple of (str, str)
        The driver source (with its preamble), as in :class:`BuildSpec`.
    extra_key : str
    cflags : tuple of str
    libs : tuple of str
    generated_cflags : tuple of str
        As in :class:`BuildSpec`.
    """

    vehicle: Vehicle
    controller: str
    substeps: int
    key: str
    name: str
    functions: tuple
    extra_sources: tuple
    extra_key: str
    cflags: tuple
    libs: tuple
    generated_cflags: tuple = ()

    @property
    def size_bytes(self) -> int:
        """Bytes of text shipped (serialized functions and sources)."""
        return sum(len(f) for f in self.functions) + sum(len(s) for _, s in self.extra_sources)

    def build_spec(self) -> BuildSpec:
        """The :class:`BuildSpec` this describes (the functions deserialized)."""
        funcs = tuple(casadi.Function.deserialize(f) for f in self.functions)
        return BuildSpec(name=self.name, functions=funcs, extra_sources=self.extra_sources,
                         extra_key=self.extra_key, cflags=self.cflags, libs=self.libs,
                         generated_cflags=self.generated_cflags)


def ship_step(vehicle: Vehicle, controller: str, substeps: int = 1) -> ShippedStep:
    """The library of :func:`compiled_step` as text, to send with a task.

    Parameters
    ----------
    vehicle : Vehicle
    controller : str
    substeps : int

    Returns
    -------
    ShippedStep
    """
    spec = step_spec(vehicle, controller, substeps)
    return ShippedStep(vehicle=vehicle, controller=controller, substeps=int(substeps), key=cache_key(spec), name=spec.name,
                       functions=tuple(f.serialize() for f in spec.functions), extra_sources=spec.extra_sources, extra_key=spec.extra_key,
                       cflags=spec.cflags, libs=spec.libs, generated_cflags=spec.generated_cflags)


def install_step(shipped: ShippedStep) -> CompiledStep:
    """Build (only if this process's build cache misses), load and register a shipped library.

    Parameters
    ----------
    shipped : ShippedStep

    Returns
    -------
    CompiledStep
        Its ``build_result.rebuilt`` says whether this call compiled. Afterwards
        :func:`compiled_step` with the same vehicle, controller and substeps uses the
        shipped function instead of deriving it again.
    """
    if not is_registered(shipped.vehicle, shipped.controller, shipped.substeps):
        register_spec(shipped.vehicle, shipped.controller, shipped.substeps, shipped.build_spec())
    return compiled_step(shipped.vehicle, shipped.controller, shipped.substeps)
