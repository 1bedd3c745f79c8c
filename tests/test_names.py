"""One meaning per name: no module-level name is defined in two modules of the package.

A name defined twice is either the same logic written twice (write it once and import it)
or two meanings under one name (a reader who finds one assumes the other). Imports do not
count — a name imported from where it is defined is the same object. Read with :mod:`ast`.
"""
from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "src" / "designgallery"

#: names every module may define for itself, with one meaning wherever they appear
CONVENTIONAL = {"__all__", "__getattr__", "__dir__", "log", "main"}


def definitions() -> dict[str, list[str]]:
    """``{name: [modules defining it at module level]}``."""
    found = defaultdict(list)
    for path in sorted(PKG.rglob("*.py")):
        for node in ast.parse(path.read_text(), str(path)).body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names = [node.name]
            elif isinstance(node, ast.Assign):
                names = [e.id for t in node.targets for e in (t.elts if isinstance(t, ast.Tuple) else [t])
                         if isinstance(e, ast.Name)]
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names = [node.target.id]
            else:
                continue
            for name in names:
                if name not in CONVENTIONAL:
                    found[name].append(str(path.relative_to(PKG)))
    return found


def test_the_scan_finds_the_definitions():
    defs = definitions()
    assert defs["disperse"] == ["dispersion/_api.py"]
    assert "LightingSystem" in defs


def test_no_module_level_name_is_defined_twice():
    twice = {k: sorted(set(v)) for k, v in definitions().items() if len(set(v)) > 1}
    assert not twice, "names defined in more than one module: " + "; ".join(
        f"{k} ({', '.join(v)})" for k, v in sorted(twice.items()))
