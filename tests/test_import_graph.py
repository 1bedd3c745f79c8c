"""The package's import graph has no circle.

Edges are the module-level imports between ``designgallery`` modules, read from the source
with :mod:`ast` (nothing is imported): ``from .x import y`` is an edge to ``x`` (to ``x.y``
when that is a module), ``from . import y`` to ``y`` or to the package's ``__init__``.
Imports inside functions are left out: a function-level import that only exists to break
a circle is what this test is here to rule out, and is checked for separately below.
"""
from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PKG = SRC / "designgallery"


def _modules() -> dict[str, Path]:
    mods = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


def _resolve(mod: str, path: Path, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    base = package[: len(package) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _targets(mod, path, node, mods):
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.startswith("designgallery")]
    target = _resolve(mod, path, node)
    if not target.startswith("designgallery"):
        return []
    subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in mods]
    return subs or [target]


def imports(*, nested: bool) -> dict[str, set[str]]:
    """``{module: {imported designgallery modules}}``; ``nested`` takes the imports inside
    functions instead of the module-level ones."""
    mods = _modules()
    graph = {}
    for mod, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
        # module-level imports under `if`/`try` still run at import time
        for n in tree.body:
            if isinstance(n, (ast.If, ast.Try)):
                top += [m for m in ast.walk(n) if isinstance(m, (ast.Import, ast.ImportFrom))]
        if nested:
            every = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
            chosen = [n for n in every if n not in top]
        else:
            chosen = top
        graph[mod] = {t for n in chosen for t in _targets(mod, path, n, mods) if t in mods and t != mod}
    return graph


def _cycle(graph):
    """One circle of ``graph`` as a list of modules, or None (iterative depth-first search)."""
    colour, parent = {}, {}
    for root in graph:
        if colour.get(root):
            continue
        stack = [(root, iter(sorted(graph[root])))]
        colour[root] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                colour[node] = 2
                stack.pop()
            elif colour.get(nxt) == 1:
                path = [node]
                while path[-1] != nxt:
                    path.append(parent[path[-1]])
                return path[::-1] + [node]
            elif not colour.get(nxt):
                colour[nxt], parent[nxt] = 1, node
                stack.append((nxt, iter(sorted(graph.get(nxt, ())))))
    return None


def test_the_finder_sees_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) is not None
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_module_level_imports_have_no_circle():
    graph = imports(nested=False)
    assert len(graph) > 100, "the source tree was not found"
    cycle = _cycle(graph)
    assert cycle is None, "import circle: " + " → ".join(cycle)


def test_no_function_level_import_closes_a_circle():
    """A function-level import is fine for an optional or heavy dependency, but not one that
    would be a circle if it were at module level."""
    top, nested = imports(nested=False), imports(nested=True)
    bad = []
    for mod, targets in nested.items():
        for t in targets:
            merged = {k: set(v) for k, v in top.items()}
            merged[mod].add(t)
            if _cycle(merged):
                bad.append(f"{mod} → {t}")
    assert not bad, "function-level imports that close a circle: " + "; ".join(sorted(bad))
