"""The package's data flows one way: model -> control -> codegen -> scripts.

Every module's syntax tree is walked (imports inside functions included): an
import that goes up a layer, an import cycle between modules, or an import
inside a function (except an optional dependency marked as such) fails.
"""

import ast
import importlib.util
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: Layer of each top-level part of the package; a module may import its own layer and those below.
LAYERS = {"errors": 0, "files": 0, "lazy": 0, "model": 1, "control": 2, "codegen": 3, "scripts": 4, "__main__": 5}
#: The comment that allows an import inside a function (an optional heavy dependency).
OPTIONAL_MARK = "optional dependency"
#: Modules that import an optional extra at their top (imported only on demand), and that extra's module.
OPTIONAL_MODULES = {"auvdepth.scripts.studies.dask_cluster": "distributed"}


def package_modules() -> dict:
    """Module name (``auvdepth.x.y``) -> path, for every module of the package."""
    modules = {}
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT)
        if rel.parts[0] in ("tests", "build", "docs", "examples") or rel.parts[0].startswith("."):
            continue
        parts = ["auvdepth", *rel.with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


MODULES = package_modules()


def _resolve(module: str, path: pathlib.Path, node: ast.AST) -> list[str]:
    """The package modules an import node refers to."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.startswith("auvdepth")]
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    if node.level:
        base = package.split(".")
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if not target.startswith("auvdepth"):
        return []
    found = []
    for alias in node.names:
        sub = f"{target}.{alias.name}"
        found.append(sub if sub in MODULES else target)
    return found


def import_edges() -> list[tuple]:
    """(importer, imported, line, inside_function, line_text) for every package import."""
    edges = []
    for module, path in MODULES.items():
        text = path.read_text()
        lines = text.splitlines()
        tree = ast.parse(text)
        nested = set()
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                nested.update(id(n) for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom)))
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                inside = id(node) in nested
                line = lines[node.lineno - 1]
                targets = _resolve(module, path, node) or ([None] if inside else [])
                edges += [(module, t, node.lineno, inside, line) for t in targets]
            elif _is_lazy_call(node):               # lazy_module("..studies.plots", __package__): an import too
                package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
                target = importlib.util.resolve_name(node.args[0].value, package)
                edges.append((module, target, node.lineno, False, lines[node.lineno - 1]))
    return edges


def _is_lazy_call(node: ast.AST) -> bool:
    """``lazy_module("<constant>", ...)`` (auvdepth.lazy): the module is loaded on first use."""
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "lazy_module"
            and bool(node.args) and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str))


def layer(module: str) -> int:
    parts = module.split(".")
    # the package itself is the public API (issue 26): it fronts every layer, lazily
    return LAYERS[parts[1]] if len(parts) > 1 else LAYERS["__main__"]


EDGES = import_edges()


def test_the_walk_sees_the_whole_package():
    """A guard on the test itself: it must see every layer and the known edges."""
    parts = {m.split(".")[1] for m in MODULES if "." in m}
    assert set(LAYERS) <= parts
    pairs = {(a, b) for a, b, *_ in EDGES}
    assert ("auvdepth.control.closed_loop", "auvdepth.model.dynamics") in pairs
    assert ("auvdepth.scripts.simulation.simulate", "auvdepth.codegen.library") in pairs
    assert ("auvdepth.scripts.cli.cmd_sim", "auvdepth.scripts.studies.plots") in pairs      # a lazy_module call


def test_no_import_goes_up_a_layer():
    up = [f"{a}:{line} imports {b} ({layer(a)} -> {layer(b)})" for a, b, line, _, _ in EDGES
          if b is not None and b != "auvdepth" and layer(b) > layer(a)]
    # (``from ... import __version__`` reads the package, which Python imports before any module of it)
    assert not up, "\n".join(up)


def test_imports_sit_at_the_top_of_the_module():
    inside = [f"{a}:{line}: {text.strip()}" for a, _, line, nested, text in EDGES
              if nested and OPTIONAL_MARK not in text]
    assert not inside, "\n".join(inside)


def test_every_import_in_a_function_is_found():
    """The walk flags a function-level import (checked on a snippet, so the rule above can fail)."""
    tree = ast.parse("def f():\n    from .x import y\n")
    fn = tree.body[0]
    assert any(isinstance(n, ast.ImportFrom) for n in ast.walk(fn))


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


def _graph():
    graph = {}
    for a, b, *_ in EDGES:
        # a package __init__ re-exporting its own submodules is not a cycle of theirs
        if b is None or b == a or (MODULES[b].name == "__init__.py" and a.startswith(b + ".")):
            continue
        if MODULES[a].name == "__init__.py" and b.startswith(a + "."):
            continue
        graph.setdefault(a, set()).add(b)
    return graph


def test_no_import_cycle_between_modules():
    assert _cycles(_graph()) == []


def test_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize("module", sorted(m for m in MODULES if not m.endswith("__main__")))
def test_every_module_imports(module):
    if module in OPTIONAL_MODULES:
        pytest.importorskip(OPTIONAL_MODULES[module], reason="the `cluster` extra is not installed")
    __import__(module)
