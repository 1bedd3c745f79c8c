"""The gallery writer: Python objects in, a validated ``gallery.json`` out, written atomically.

:func:`write_document` turns what a build holds (arrays, numpy scalars, a ``System``, an
arrangement object) into the plain JSON document of docs/gallery-format.md, checks it with
the same rules :func:`~designgallery.gallery.read_gallery` applies
(:mod:`._validate`), and only then writes it: to a temporary file in the gallery folder,
flushed to disk and renamed over ``gallery.json``, so a reader sees the old document or
the new one, never half of one.

The file holds one top-level key per line and one entry per line, outputs with
8 significant digits, so that a diff of two galleries shows the entries that differ.
"""
from __future__ import annotations

import datetime as _dt
import importlib.metadata as _metadata
import json
import math
import os
import platform
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..space import Space
from ._format import GALLERY_FILE, SCHEMA, VERSION, GalleryError
from ._validate import check_gallery, checked_space

__all__ = ["write_document", "make_entries", "system_dict", "library_versions"]

#: significant digits of a stored output value
_OUTPUT_DIGITS = 8
#: the libraries whose versions a gallery's provenance records unless the writer says otherwise
_RECORDED_LIBRARIES = ("numpy", "scipy", "pymetis")
_MISSING = object()


def write_document(folder: Path, *, title: str, system, entries: Sequence[dict], arrangement,
                   trace: dict | None = None, provenance: dict | None = None,
                   atlas: dict | None = None) -> dict:
    """Validate and write ``<folder>/gallery.json`` atomically; return the document written.

    The parameters are those of :meth:`designgallery.gallery.Gallery.write`.
    """
    sysd = system_dict(system)
    path = folder / GALLERY_FILE
    try:
        space = checked_space(sysd, path, folder)
    except GalleryError:
        space = None        # the inputs stay as given: check_gallery names the fault, in its order
    ents = [_plain_entry(e, space) for e in entries]
    if hasattr(arrangement, "to_json"):
        arrangement = arrangement.to_json([e.get("id") for e in ents])
    data = {"schema": SCHEMA, "version": VERSION, "title": title, "system": sysd,
            "entries": ents, "arrangement": _plain(arrangement),
            "trace": _plain(_trace_json(trace or {})), "provenance": _plain(_provenance_json(provenance or {}))}
    if atlas:
        data["atlas"] = _plain(atlas)
    check_gallery(data, path, folder)
    _write_atomically(folder, _dumps(data))
    return data


def _plain_entry(e: dict, space: Space | None) -> dict:
    """An entry with an input row given by dimension name and an output as a list of floats.

    What cannot be converted is left as it is, for the validator to name with its key path.
    """
    e = dict(e)
    inp = e.get("input")
    if space is not None and inp is not None and not isinstance(inp, dict):
        try:
            row = np.asarray(inp, float).reshape(-1)
        except (TypeError, ValueError):
            row = None
        if row is not None and row.size == space.d:
            e["input"] = space.to_dicts(row[None])[0]
    out = e.pop("output", _MISSING)
    if isinstance(out, (np.ndarray, list, tuple)):
        try:
            out = np.asarray(out, float).reshape(-1).tolist()
        except (TypeError, ValueError):
            out = _plain(out)
    e = _plain(e)
    if out is not _MISSING:
        e["output"] = out
    return e


def _trace_json(trace: dict) -> dict:
    """The trace with each numeric sequence a list of floats, NaN and infinity as ``null``."""
    return {k: [v if math.isfinite(v) else None for v in np.asarray(val, float).reshape(-1).tolist()]
            if _is_numeric_sequence(val) else val
            for k, val in trace.items()}


def _provenance_json(provenance: dict) -> dict:
    """The provenance with ``created`` (now, UTC) and ``versions`` filled in where missing."""
    prov = dict(provenance)
    prov.setdefault("created", _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))
    prov["versions"] = {**library_versions(), **dict(prov.get("versions") or {})}
    return prov


def _write_atomically(folder: Path, text: str) -> None:
    """Write ``gallery.json`` through a temporary file renamed over it (never half a file)."""
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{GALLERY_FILE}.{os.getpid()}.tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, folder / GALLERY_FILE)
    finally:
        if tmp.exists():
            tmp.unlink()


def make_entries(space: Space, inputs, outputs, media: Sequence[dict] | None = None,
                 ids: Sequence[str] | None = None) -> list[dict]:
    """Gallery-format entries from arrays and the media records ``System.render`` returns.

    Parameters
    ----------
    space : Space
    inputs : array_like, shape (n, d_in)
        Native units.
    outputs : array_like, shape (n, d_out)
    media : sequence of dict, optional
        One render record per entry; a ``"detail"`` that is a *dict* holds the pop-up's
        key/values and becomes the entry's ``detail``; a ``"detail"`` that is a path (or a
        dict with a ``"path"``) is the media kind ``detail`` (the system's picture).
    ids : sequence of str, optional
        Default ``e0000``, ``e0001``, …
    """
    X = np.asarray(inputs, float).reshape(-1, space.d)
    Y = np.asarray(outputs, float)
    Y = Y.reshape(len(X), -1)
    ids = list(ids) if ids is not None else [f"e{i:04d}" for i in range(len(X))]
    out = []
    for i, rec in enumerate(space.to_dicts(X)):
        e = {"id": ids[i], "input": rec, "output": Y[i].tolist(), "media": {}}
        if media is not None:
            m = dict(media[i])
            det = m.get("detail")
            if isinstance(det, dict):
                if "path" in det:
                    m["detail"] = det["path"]        # the system's picture, as a plain path
                else:
                    e["detail"] = m.pop("detail")    # pop-up key/values
            e["media"] = m
        out.append(e)
    return out


def system_dict(system) -> dict:
    """The gallery.json ``system`` dict of a ``System`` instance (dicts pass through)."""
    if isinstance(system, dict):
        return _plain(dict(system))
    metric = getattr(system, "metric", "euclidean")
    if not isinstance(metric, str):
        metric = metric.to_dict() if hasattr(metric, "to_dict") else {"kind": str(getattr(metric, "kind", metric))}
    out = {
        "name": system.name,
        "options": system.options() if hasattr(system, "options") else {},
        "space": system.space.as_dicts(),
        "output_names": list(system.output_names),
        "metric": metric,
        "media_kinds": list(getattr(system, "media_kinds", ("thumb",))),
        "palette": bool(getattr(system, "palette", False)),
    }
    stages = list(getattr(system, "stages", None) or ())
    if stages:                       # thumbnails at several instants (paper §4.3)
        out["stages"] = stages
    return _plain(out)


def library_versions(libraries: Sequence[str] = _RECORDED_LIBRARIES) -> dict:
    """``{name: version}`` of designgallery, Python and each installed one of ``libraries``.

    Versions come from the installed distributions' metadata, so nothing is imported; a
    library that is not installed is left out.
    """
    from .. import __version__
    out = {"designgallery": __version__, "python": platform.python_version()}
    for name in libraries:
        try:
            out[name] = _metadata.version(name)
        except _metadata.PackageNotFoundError:
            pass
    return out


def _is_numeric_sequence(v) -> bool:
    if isinstance(v, np.ndarray):
        return v.dtype.kind in "fiu"
    return isinstance(v, (list, tuple)) and all(
        x is None or (isinstance(x, (int, float, np.number)) and not isinstance(x, bool)) for x in v)


def _plain(o: Any):
    """Convert numpy scalars/arrays and tuples to plain JSON types (recursively)."""
    if isinstance(o, dict):
        return {(k if isinstance(k, str) else str(k) if isinstance(k, (int, np.integer)) else k): _plain(v)
                for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    if isinstance(o, np.ndarray):
        return _plain(o.tolist())
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return o.as_posix()
    return o


def _dumps(data: dict) -> str:
    """JSON with one top-level key per line and one entry per line (readable, compact)."""
    def d(v):
        return json.dumps(v, ensure_ascii=False, allow_nan=False, separators=(",", ":"))

    fmt = f"{{:.{_OUTPUT_DIGITS}g}}".format

    def entry(e):
        if "output" not in e:
            return d(e)
        rest = d({k: v for k, v in e.items() if k != "output"})
        return rest[:-1] + (',' if len(rest) > 2 else '') + '"output":[' + ",".join(map(fmt, e["output"])) + "]}"

    parts = []
    for k, v in data.items():
        if k == "entries":
            body = ",\n  ".join(entry(e) for e in v)
            parts.append(f'"entries": [\n  {body}\n ]')
        else:
            parts.append(f"{d(k)}: {d(v)}")
    return "{\n " + ",\n ".join(parts) + "\n}\n"
