"""The package's import graph has no cycle: every import between zswarm's modules, at
module level or inside a function (those run too, later), drawn from the sources as they
install (scripts/ is zswarm, agents/ is zswarm.agents, ...). Imports under ``if
TYPE_CHECKING:`` are for the type checker only and are left out. A cycle would mean two
modules that need each other: the test names it."""
import ast
import os

from tests.conftest import ROOT

PARTS = {"scripts": "zswarm", "agents": "zswarm.agents", "world": "zswarm.world",
         "protocol": "zswarm.protocol"}


def modules() -> dict[str, str]:
    found = {}
    for folder, package in PARTS.items():
        base = os.path.join(ROOT, folder)
        for here, dirs, files in os.walk(base):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            for f in files:
                if f.endswith(".py"):
                    rel = os.path.relpath(os.path.join(here, f), base)[:-3].replace(os.sep, ".")
                    name = package if rel == "__init__" else f"{package}.{rel}".removesuffix(".__init__")
                    found[name] = os.path.join(here, f)
    return found


def imports_of(name: str, path: str, known: dict[str, str]) -> set[str]:
    with open(path, encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    typing_only = {id(n) for node in ast.walk(tree)
                   if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
                   for stmt in node.body for n in ast.walk(stmt)}
    package = name if path.endswith("__init__.py") else name.rpartition(".")[0]
    wanted = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            wanted |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
            wanted |= {base} | {f"{base}.{a.name}" for a in node.names}
    out = set()
    for w in wanted:
        while w and w not in known:
            w = w.rpartition(".")[0]
        if w and w != name:
            out.add(w)
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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
                found.append(sorted(comp))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_package_has_no_import_cycle():
    known = modules()
    graph = {name: imports_of(name, path, known) for name, path in known.items()}
    assert len(graph) > 80                                              # every module
    assert "zswarm.agents.laws" in graph["zswarm.agents.registry"]     # module-level imports
    assert "zswarm.centralized" in graph["zswarm.api"]                 # and those in functions
    assert cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
