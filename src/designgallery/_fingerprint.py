"""Fingerprints of a mapping: what identifies the code that turned inputs into outputs.

A run is resumable because a dispersion is a deterministic function of its seed and of its
mapping's outputs (:mod:`designgallery.store`). Replayed outputs make the requested inputs
equal to the recorded ones, so a mapping whose *code* changed between two attempts would
go unnoticed and one gallery would mix two mappings. The run store therefore keeps a
fingerprint of the mapping and refuses to resume across a change of it.

A fingerprint (``System.fingerprint()``) is a JSON dict:

``designgallery``
    the package version;
``class``
    ``"module:Class"`` of the system;
``options``
    the system's keyword options;
``sources``
    ``{label: sha256}`` of the source of the system's class and its bases (below
    :class:`~designgallery.systems.System`): the module file of each; for a private module
    of a package (``pkg._impl``), every ``.py`` file of that package's folder, where the
    mapping's helpers usually live; for a class defined in ``__main__`` (a script, a
    notebook), the class's own source text;
``command``
    (command systems) the template, the folder it runs in and ``{file: sha256}`` of its
    script files (see :mod:`designgallery.systems.command`).

What it cannot see: a module the system imports from elsewhere, data files the mapping
reads (a command system lists those as ``depends``). Those changes still need ``--restart``
from a user who knows of them.
"""
from __future__ import annotations

import hashlib
import inspect
import json
import sys
from pathlib import Path

__all__ = ["source_hashes", "file_sha256", "describe_change"]

#: files larger than this are identified by size and modification time, not read
MAX_HASHED_BYTES = 256 * 1024 * 1024


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes (hex); a very large file by its size and mtime instead."""
    path = Path(path)
    st = path.stat()
    if st.st_size > MAX_HASHED_BYTES:
        return f"size={st.st_size},mtime_ns={st.st_mtime_ns}"
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _text_sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()


def _module_sources(module_name: str) -> dict[str, str]:
    mod = sys.modules.get(module_name)
    path = getattr(mod, "__file__", None)
    if not path or not str(path).endswith(".py") or not Path(path).is_file():
        return {}
    path = Path(path)
    leaf = module_name.rpartition(".")[2]
    if "." in module_name and leaf.startswith("_"):
        # a package's private module: the mapping's helpers are its siblings
        h = hashlib.sha256()
        for p in sorted(path.parent.glob("*.py")):
            h.update(p.name.encode() + b"\0" + bytes.fromhex(file_sha256(p)) + b"\0")
        return {module_name.rpartition(".")[0] + "/*.py": h.hexdigest()}
    return {module_name: file_sha256(path)}


def source_hashes(cls) -> dict[str, str]:
    """``{label: sha256}`` of the source of ``cls`` and its bases (see the module docstring)."""
    from .systems import System
    out: dict[str, str] = {}
    for klass in cls.__mro__:
        if klass is System or klass is object or klass.__module__ == "builtins":
            continue
        if klass.__module__ in ("__main__", "__mp_main__") or klass.__module__.startswith("__"):
            try:
                out[f"{klass.__module__}:{klass.__qualname__}"] = _text_sha256(inspect.getsource(klass))
            except (OSError, TypeError):
                out[f"{klass.__module__}:{klass.__qualname__}"] = "unavailable"
            continue
        try:
            out.update(_module_sources(klass.__module__))
        except OSError:
            out[klass.__module__] = "unavailable"
    return out


def _clipped(v, k: int = 60) -> str:
    s = v if isinstance(v, str) else json.dumps(v, sort_keys=True, default=str)
    return s if len(s) <= k else s[:k - 1] + "…"


def describe_change(old: dict | None, new: dict) -> str:
    """What differs between two fingerprints, as a short phrase ("the source of x changed")."""
    if not old:
        return "the run store records no fingerprint of its mapping (it was made by an earlier version)"
    parts = []
    if old.get("designgallery") != new.get("designgallery"):
        parts.append(f"designgallery {old.get('designgallery')} → {new.get('designgallery')}")
    if old.get("class") != new.get("class"):
        parts.append(f"the system class {old.get('class')} → {new.get('class')}")
    if old.get("options") != new.get("options"):
        parts.append("the system's options changed")
    a, b = old.get("sources") or {}, new.get("sources") or {}
    changed = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    if changed:
        parts.append("the source of " + ", ".join(changed[:3]) + (" …" if len(changed) > 3 else "") + " changed")
    ca, cb = old.get("command") or {}, new.get("command") or {}
    if ca.get("template") != cb.get("template"):
        parts.append(f"the command {_clipped(ca.get('template'))!s} → {_clipped(cb.get('template'))!s}")
    if ca.get("cwd") != cb.get("cwd"):
        parts.append(f"the command's folder {ca.get('cwd')} → {cb.get('cwd')}")
    sa, sb = ca.get("files") or {}, cb.get("files") or {}
    changed = sorted(k for k in set(sa) | set(sb) if sa.get(k) != sb.get(k))
    if changed:
        parts.append("the command's file " + ", ".join(changed[:3]) + (" …" if len(changed) > 3 else "") + " changed")
    rest = sorted(k for k in (set(old) | set(new)) - {"designgallery", "class", "options", "sources", "command"}
                  if old.get(k) != new.get(k))
    if rest and not parts:
        parts.append(", ".join(rest) + " changed")
    return "; ".join(parts) or "the fingerprint changed"
