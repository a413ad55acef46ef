"""Modules loaded on first use, so that a command imports only what it runs (issue 26).

``plots = lazy_module("..studies.paper.plots", __package__)`` at a module's top binds ``plots`` at once, but
the module's code (and matplotlib, which it imports) runs only when an attribute of ``plots`` is first
read, that is, when something is drawn. ``tests/test_layering.py`` reads these calls as imports.
"""

from __future__ import annotations

import importlib.util
import sys
import types


def lazy_module(name: str, package: str | None = None) -> types.ModuleType:
    """Return module ``name`` (relative to ``package`` if it starts with a dot), loaded on first use.

    Parameters
    ----------
    name : str
        Absolute or relative dotted module name.
    package : str, optional
        The importer's ``__package__``, for a relative ``name``.

    Returns
    -------
    types.ModuleType
        The module (already imported if something imported it before; else a lazy one whose code runs
        when an attribute is first read).
    """
    absolute = importlib.util.resolve_name(name, package)
    if absolute in sys.modules:
        return sys.modules[absolute]
    spec = importlib.util.find_spec(absolute)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"no module named {absolute!r}", name=absolute)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[absolute] = module
    spec.loader.exec_module(module)
    return module
