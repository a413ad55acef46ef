"""The package's data flows one way: model -> control -> codegen -> scripts.

Every module's syntax tree is walked (imports inside functions included, and the dynamic imports
``importlib.import_module("...")`` and ``__import__("...")``): an import that goes up a layer, an import
cycle between modules (package ``__init__`` edges included), a dynamic import whose module is not a
literal, or an import inside a function that :data:`OPTIONAL_IMPORTS` does not list, fails.  So does a
private name taken from another module (``from .x import _y``, or ``x._y`` of an imported module ``x``):
what another module needs is public (python-control's docstrings_test walks its package the same way).
The checker is tested on injected violations, each of which must fail it (the ``test_checker_*`` tests).
"""

from __future__ import annotations

import ast
import dataclasses
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: Layer of each top-level part of the package; a module may import its own layer and those below.
LAYERS = {"errors": 0, "files": 0, "layout": 0, "lazy": 0, "model": 1, "control": 2, "codegen": 3, "scripts": 4,
          "__main__": 5}
#: The imports allowed inside a function: an optional heavy dependency, imported only when asked for.
#: Module -> the modules it may import there (package modules by full name, others by top-level name).
OPTIONAL_IMPORTS = {
    "auvdepth.scripts.studies.robustness.cluster": frozenset({"auvdepth.scripts.studies.robustness.dask_cluster"}),
    "auvdepth.scripts.simulation.mcap_log": frozenset({"mcap"}),          # sim --log mcap (issue 27)
    # the public API (issue 26): each name's module is imported when the name is first used (PEP 562)
    "auvdepth": frozenset({"auvdepth.model.parameters", "auvdepth.control.reference", "auvdepth.control.registry",
                           "auvdepth.scripts.simulation.settings", "auvdepth.scripts.simulation.simulate",
                           "auvdepth.scripts.simulation.result", "auvdepth.scripts.simulation.metrics",
                           "auvdepth.scripts.simulation.environment", "auvdepth.scripts.simulation.saved_run",
                           "auvdepth.scripts.studies.robustness.plants", "auvdepth.scripts.studies.robustness.montecarlo",
                           "auvdepth.scripts.studies.design.gain_design", "auvdepth.scripts.studies.paper.plots"}),
}
#: Modules that import an optional extra at their top (imported only on demand), and that extra's module.
OPTIONAL_MODULES = {"auvdepth.scripts.studies.robustness.dask_cluster": "distributed"}
#: Calls that import a module named by their first argument (``lazy_module``, auvdepth.lazy: on first use).
DYNAMIC_IMPORTS = ("import_module", "__import__", "lazy_module")


@dataclasses.dataclass(frozen=True)
class Edge:
    """One import of a module: ``target`` a package module, or an outside module's top-level name."""

    importer: str
    target: str | None
    line: int
    inside: bool
    internal: bool
    dynamic: bool = False


def package_sources(root: pathlib.Path = ROOT) -> dict:
    """Module name (``auvdepth.x.y``) -> (is a package ``__init__``, source text), for every module."""
    modules = {}
    for path in root.rglob("*.py"):
        rel = path.relative_to(root)
        if rel.parts[0] in ("tests", "build", "docs", "examples") or rel.parts[0].startswith("."):
            continue
        parts = ["auvdepth", *rel.with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = (path.name == "__init__.py", path.read_text())
    return modules


def _absolute(module: str, is_init: bool, level: int, name: str | None) -> str:
    """The absolute name of a (possibly relative) import in ``module``."""
    if not level:
        return name or ""
    base = (module if is_init else module.rsplit(".", 1)[0]).split(".")
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _static_targets(module, is_init, node, modules) -> list:
    """(target, internal) of an ``import`` / ``from ... import`` node."""
    if isinstance(node, ast.Import):
        return [(a.name, True) if a.name.startswith("auvdepth") else (a.name.split(".")[0], False) for a in node.names]
    target = _absolute(module, is_init, node.level, node.module)
    if not target.startswith("auvdepth"):
        return [(target.split(".")[0], False)]
    return [(f"{target}.{a.name}" if f"{target}.{a.name}" in modules else target, True) for a in node.names]


def _dynamic_target(module, is_init, call) -> tuple | None:
    """(target, internal) of ``import_module("...")`` / ``__import__("...")``; (None, True) if not a literal."""
    func = call.func
    name = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else None
    if name not in DYNAMIC_IMPORTS:
        return None
    arg = call.args[0] if call.args else next((k.value for k in call.keywords if k.arg == "name"), None)
    if not (isinstance(arg, ast.Constant) and isinstance(arg.value, str)):
        return None, True
    text = arg.value
    level = len(text) - len(text.lstrip("."))
    target = _absolute(module, is_init, level, text[level:] or None)
    return (target, True) if target.startswith("auvdepth") else (target.split(".")[0], False)


def module_edges(module: str, is_init: bool, text: str, modules) -> list:
    """Every import of one module's source text (:class:`Edge`)."""
    tree = ast.parse(text)
    nested = set()
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            nested.update(id(n) for n in ast.walk(fn) if n is not fn)
    edges = []
    for node in ast.walk(tree):
        inside = id(node) in nested
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            edges += [Edge(module, t, node.lineno, inside, internal)
                      for t, internal in _static_targets(module, is_init, node, modules)]
        elif isinstance(node, ast.Call):
            found = _dynamic_target(module, is_init, node)
            if found is not None:
                edges.append(Edge(module, found[0], node.lineno, inside, found[1], dynamic=True))
    return edges


def layer(module: str) -> int:
    parts = module.split(".")
    # the package itself is the public API (issue 26): it fronts every layer, lazily
    return LAYERS[parts[1]] if len(parts) > 1 else LAYERS["__main__"]


def upward(edges) -> list:
    # ``from ... import __version__`` reads the package itself, which Python imports before any module of it
    return [f"{e.importer}:{e.line} imports {e.target} ({layer(e.importer)} -> {layer(e.target)})"
            for e in edges if e.internal and e.target not in (None, "auvdepth") and layer(e.target) > layer(e.importer)]


def non_literal(edges) -> list:
    return [f"{e.importer}:{e.line}: a dynamic import of a module that is not a literal name"
            for e in edges if e.dynamic and e.target is None]


def inside_functions(edges, allowed=OPTIONAL_IMPORTS) -> list:
    return [f"{e.importer}:{e.line}: imports {e.target} inside a function (not in OPTIONAL_IMPORTS)"
            for e in edges if e.inside and e.target is not None and e.target not in allowed.get(e.importer, ())]


def _cycles(graph: dict) -> list:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def graph_of(edges) -> dict:
    """Importer -> package modules imported (every edge kept, a package ``__init__``'s included)."""
    graph = {}
    for e in edges:
        # ``from ... import __version__`` (the package itself, whose API loads its modules on first use,
        # issue 26) is not an edge of the data flow
        if e.internal and e.target not in (None, e.importer, "auvdepth"):
            graph.setdefault(e.importer, set()).add(e.target)
    return graph


def all_edges(sources: dict) -> list:
    return [e for m, (is_init, text) in sources.items() for e in module_edges(m, is_init, text, sources)]


def violations(sources: dict, allowed=OPTIONAL_IMPORTS) -> list:
    """Every rule broken by a package given as ``{module: (is_init, source)}``."""
    edges = all_edges(sources)
    return (upward(edges) + non_literal(edges) + inside_functions(edges, allowed)
            + [f"import cycle: {' -> '.join(c)}" for c in _cycles(graph_of(edges))])


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_uses(module: str, is_init: bool, text: str, modules) -> list:
    """Private names one module takes from other package modules: ``from .x import _y`` and ``x._y``."""
    tree = ast.parse(text)
    found, bound = [], {}                           # local name -> the package module it is bound to
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom):
            continue
        target = _absolute(module, is_init, node.level, node.module)
        if not target.startswith("auvdepth"):
            continue
        for a in node.names:
            if _private(a.name):
                found.append(f"{module}:{node.lineno}: takes the private {a.name} from {target}")
            if f"{target}.{a.name}" in modules:
                bound[a.asname or a.name] = f"{target}.{a.name}"
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in bound
                and _private(node.attr)):
            found.append(f"{module}:{node.lineno}: takes the private {node.attr} from {bound[node.value.id]}")
    return found


def private_imports(sources: dict) -> list:
    return [v for m, (is_init, text) in sources.items() for v in private_uses(m, is_init, text, sources)]


SOURCES = package_sources()
EDGES = all_edges(SOURCES)


def test_the_walk_sees_the_whole_package():
    """A guard on the test itself: it must see every layer and the known edges."""
    parts = {m.split(".")[1] for m in SOURCES if "." in m}
    assert set(LAYERS) <= parts
    pairs = {(e.importer, e.target) for e in EDGES}
    assert ("auvdepth.control.closed_loop", "auvdepth.model.dynamics") in pairs
    assert ("auvdepth.scripts.simulation.simulate", "auvdepth.codegen.library") in pairs
    assert ("auvdepth.control", "auvdepth.control.closed_loop") in pairs         # a package __init__'s edge
    assert ("auvdepth.scripts.cli.cmd_sim", "auvdepth.scripts.studies.paper.plots") in pairs      # a lazy_module call


def test_no_import_goes_up_a_layer():
    assert not upward(EDGES), "\n".join(upward(EDGES))


def test_no_dynamic_import_of_a_computed_name():
    assert not non_literal(EDGES), "\n".join(non_literal(EDGES))


def test_imports_sit_at_the_top_of_the_module():
    inside = inside_functions(EDGES)
    assert not inside, "\n".join(inside)


def test_optional_imports_table_is_used():
    """Every entry of the table is an import inside a function of that module (no stale whitelist)."""
    used = {(e.importer, e.target) for e in EDGES if e.inside}
    for module, targets in OPTIONAL_IMPORTS.items():
        for target in targets:
            assert (module, target) in used, (module, target)


def test_no_module_takes_another_modules_private_names():
    found = private_imports(SOURCES)
    assert not found, "\n".join(found) + "\n(make the name public, or move it where it belongs)"


@pytest.mark.parametrize(("text", "needle"), [
    ("from ..model.dynamics import _f\n", "auvdepth.control.gains:1: takes the private _f from auvdepth.model.dynamics"),
    ("from ..model.dynamics import (\n    N,\n    _f,\n)\n", "takes the private _f from auvdepth.model.dynamics"),
    ("from ..model import dynamics\nX = dynamics._f(1)\n", "auvdepth.control.gains:2: takes the private _f from auvdepth.model.dynamics"),
    ("from ..model import dynamics as dyn\nX = dyn._F\n", "takes the private _F from auvdepth.model.dynamics"),
])
def test_checker_catches_a_private_name_from_another_module(text, needle):
    found = private_imports(_inject("auvdepth.control.gains", text))
    assert any(needle in v for v in found), found


@pytest.mark.parametrize("text", ["from ..model.dynamics import N as _N\n", "from ..model import __version__\n",
                                  "import math\nX = math._private\n", "from numpy import _typing\n"])
def test_checker_passes_a_private_alias_a_dunder_and_outside_modules(text):
    assert private_imports(_inject("auvdepth.control.gains", text)) == []


def test_no_import_cycle_between_modules():
    assert _cycles(graph_of(EDGES)) == []


def test_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


# --- the checker on injected violations: the clean package passes, each injected hole fails it -----------

CLEAN = {
    "auvdepth": (True, ""),
    "auvdepth.control": (True, "from .gains import N\n"),
    "auvdepth.control.gains": (False, "from ..model import dynamics\nN = 1\n"),
    "auvdepth.model": (True, ""),
    "auvdepth.model.dynamics": (False, "import math\n"),
    "auvdepth.scripts": (True, ""),
    "auvdepth.scripts.cli": (True, "from . import cmd\n"),
    "auvdepth.scripts.cli.cmd": (False, "from ..simulation import run\n"),
    "auvdepth.scripts.simulation": (True, ""),
    "auvdepth.scripts.simulation.run": (False, "from ...control import gains\n"),
}


def _inject(module: str, text: str, is_init: bool = False) -> dict:
    return {**CLEAN, module: (is_init, text)}


def test_checker_passes_the_clean_package():
    assert violations(CLEAN, allowed={}) == []


@pytest.mark.parametrize("call", ['importlib.import_module("auvdepth.scripts.cli")',
                                  'import_module("auvdepth.scripts.cli")',
                                  'importlib.import_module("..scripts.cli", __package__)',
                                  '__import__("auvdepth.scripts.cli")'])
def test_checker_catches_an_upward_dynamic_import(call):
    text = "import importlib\nfrom importlib import import_module\n" + f"MOD = {call}\n"
    found = violations(_inject("auvdepth.control.gains", text), allowed={})
    assert any("auvdepth.control.gains:3 imports auvdepth.scripts.cli (2 -> 4)" in v for v in found), found


@pytest.mark.parametrize("call", ["importlib.import_module(NAME)", "__import__(NAME)",
                                  'importlib.import_module("auvdepth." + NAME)'])
def test_checker_refuses_a_dynamic_import_of_a_computed_name(call):
    text = f"import importlib\nNAME = 'scripts.cli'\nMOD = {call}\n"
    found = violations(_inject("auvdepth.control.gains", text), allowed={})
    assert found == ["auvdepth.control.gains:3: a dynamic import of a module that is not a literal name"]


def test_checker_catches_a_cycle_through_a_package_init():
    """scripts.cli (its __init__) -> cli.cmd -> simulation.run -> scripts.cli: the __init__ edge closes it."""
    text = "from ...control import gains\nfrom ..cli import cmd\n"
    found = violations(_inject("auvdepth.scripts.simulation.run", text), allowed={})
    assert any(v.startswith("import cycle:") and "auvdepth.scripts.cli" in v and "auvdepth.scripts.cli.cmd" in v
               for v in found), found
    # the same through the package itself, not one of its modules
    found = violations(_inject("auvdepth.scripts.simulation.run", "from .. import cli\n"), allowed={})
    assert found == ["import cycle: auvdepth.scripts.cli -> auvdepth.scripts.cli.cmd -> auvdepth.scripts.simulation.run"]


def test_checker_does_not_whitelist_by_comment():
    text = "def f():\n    from ..model import dynamics  # optional dependency\n"
    module = "auvdepth.control.gains"
    assert violations(_inject(module, text), allowed={}) == [
        "auvdepth.control.gains:2: imports auvdepth.model.dynamics inside a function (not in OPTIONAL_IMPORTS)"]
    assert violations(_inject(module, text), allowed={module: frozenset({"auvdepth.model.dynamics"})}) == []


@pytest.mark.parametrize("body", ["    import dask\n", "    from dask import distributed\n",
                                  '    return importlib.import_module("dask")\n', "    lam = lambda: __import__('dask')\n"])
def test_checker_finds_an_import_inside_a_function(body):
    text = "import importlib\n\ndef f():\n" + body
    found = violations(_inject("auvdepth.model.dynamics", text), allowed={})
    assert found == ["auvdepth.model.dynamics:4: imports dask inside a function (not in OPTIONAL_IMPORTS)"], found
    assert violations(_inject("auvdepth.model.dynamics", text), allowed={"auvdepth.model.dynamics": {"dask"}}) == []


@pytest.mark.parametrize("module", sorted(m for m in SOURCES if not m.endswith("__main__")))
def test_every_module_imports(module):
    if module in OPTIONAL_MODULES:
        pytest.importorskip(OPTIONAL_MODULES[module], reason="the `cluster` extra is not installed")
    __import__(module)
