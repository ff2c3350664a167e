"""labkit's own modules import one another without a cycle, imports inside functions included."""

from __future__ import annotations

import ast
from pathlib import Path

import labkit

ROOT = Path(labkit.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = ("labkit", *path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def _target(name: str, modules: dict[str, Path]) -> str | None:
    """The labkit module ``name`` refers to (the longest known prefix), None outside labkit."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> dict[str, set[str]]:
    """module -> the labkit modules it imports anywhere in its text (``from . import x`` of a
    submodule counts as an import of that submodule)."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(module, package, node)
                names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for name in names:
                target = _target(name, modules)
                if target and target != module:
                    graph[module].add(target)
    return graph


def _parents(module: str) -> set[str]:
    """The packages whose ``__init__`` runs before ``module``: an import of them is no edge back."""
    parts = module.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts))}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected parts of more than one module (Tarjan), each as a closed path.

    An import of a module's own parent package is left out: Python has run that ``__init__``
    already (or is running it) when the module is imported, so it cannot make a cycle of its own.
    """
    edges = {m: {t for t in ts if t not in _parents(m)} for m, ts in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                out.append(_path(sorted(part), edges))
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def _path(part: list[str], edges: dict[str, set[str]]) -> list[str]:
    """One closed import path through the strongly connected ``part`` from its first module."""
    start, inside = part[0], set(part)
    seen, todo = {start: None}, [start]
    while todo:                           # breadth first, back to start
        v = todo.pop(0)
        for w in sorted(edges[v] & inside):
            if w == start:
                path = [v]
                while seen[path[-1]] is not None:
                    path.append(seen[path[-1]])
                return [start, *reversed(path[:-1]), start] if len(path) > 1 else [start, v, start]
            if w not in seen:
                seen[w] = v
                todo.append(w)
    return part


def test_the_graph_sees_imports_inside_functions_and_relative_ones():
    graph = import_graph()
    assert "labkit.instructor.verdicts" in graph["labkit.handin"]        # inside a function
    assert "labkit.checks.result" in graph["labkit.checks.findings"]      # from .result import
    assert "labkit.checks.context" in graph["labkit.checks._exact"]
    toy = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(toy) == [["a", "b", "c", "a"]]


def test_labkit_has_no_import_cycle():
    found = cycles(import_graph())
    assert found == [], "import cycles in labkit/:\n" + "\n".join(" -> ".join(c) for c in found)
