"""C code generation, build cache and loading of compiled CasADi functions."""

from .build import BuildResult, BuildSpec, bind, build, build_root, cache_key, generate, load, validate

__all__ = ["BuildSpec", "BuildResult", "build_root", "cache_key", "generate", "build", "validate", "load", "bind"]
