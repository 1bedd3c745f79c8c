"""The gallery validator: every rule of docs/gallery-format.md, checked on parsed JSON.

:func:`check_gallery` walks a parsed ``gallery.json`` once, top level first (schema,
version, title, system), then the entries, the arrangement, the trace, the provenance and
the thumbnail sheets, and stops at the first thing wrong with one :class:`GalleryError`
naming the file, the key path (``entries[3].media.thumb``) and the problem. Both reading
and writing use it, so a gallery this package writes is one it can read.

Invariants a valid gallery holds:

- entry ids are unique and made of letters, digits, ``_`` and ``-``; every id the
  arrangement or an atlas names is an entry's;
- every input has a value for each dimension of ``system.space``, inside its range;
  every output has ``len(system.output_names)`` finite numbers;
- a hierarchy places an entry at most once, no level holds more nodes than the branching
  factor and none lies deeper than the height; a map's grid gives each entry a distinct cell;
- every media path is relative, uses ``/`` and has no ``..``; with ``check_media`` it also
  resolves inside the gallery folder (through links too) to a file that exists;
- no number anywhere is NaN or infinite (a browser's ``JSON.parse`` rejects them).

The validator only reads: it never imports or runs anything a gallery names (a gallery is
data, docs/trust.md). With ``check_media`` it opens the atlas images' headers to check
their size.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path, PurePosixPath

import numpy as np

from ..space import Space
from ._format import SCHEMA, VERSION, GalleryError

__all__ = ["check_gallery", "checked_space"]

#: entry ids and stage names: safe in a file name, a URL and an HTML attribute
_ID = re.compile(r"[A-Za-z0-9_-]+\Z")
_PATH_KINDS = ("thumb", "medium", "full", "detail")
_RECORD_KINDS = {"linear": ("width", "height"),
                 "animation": ("frames", "fps", "columns", "width", "height")}
_TRACE_KEYS = ("evaluations", "min_nn", "mean_nn")
_ATLAS_KEYS = ("columns", "width", "height")
_NUM_TYPES = (int, float)


def check_gallery(data, path: Path, folder: Path, *, check_media: bool = True) -> None:
    """Check a parsed gallery.json; raise one :class:`GalleryError` for the first thing wrong.

    Parameters
    ----------
    data : object
        The parsed JSON document.
    path : Path
        The gallery.json the document is (or will be) in: named in the error.
    folder : Path
        The gallery folder, against which media paths are resolved.
    check_media : bool
        Also check that every media file exists inside the folder and that the
        thumbnail sheets are large enough.
    """
    _Validator(path, folder, check_media=check_media).gallery(data)


def checked_space(system: dict, path: Path, folder: Path) -> Space:
    """Check a gallery's ``system`` object alone and return its input space."""
    return _Validator(path, folder, check_media=False).system(system)


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _kind_name(v) -> str:
    name = {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null",
            int: "a number", float: "a number"}.get(type(v), type(v).__name__)
    if isinstance(v, (str, int, float, bool)) and len(repr(v)) <= 40:
        name += f" ({json.dumps(v) if isinstance(v, (bool, str)) else v!r})"
    return name


class _Validator:
    """Checks a parsed gallery.json; every failure is one GalleryError with a key path."""

    def __init__(self, path: Path, folder: Path, check_media: bool = True):
        self.path, self.folder, self.check_media = path, folder, check_media

    def fail(self, key: str, problem: str):
        raise GalleryError(self.path, key, problem)

    def need(self, obj: dict, key: str, where: str, kinds: tuple, what: str):
        full = f"{where}.{key}" if where else key
        if key not in obj:
            self.fail(full, f"is missing (expected {what})")
        v = obj[key]
        if not isinstance(v, kinds) or (isinstance(v, bool) and bool not in kinds):
            self.fail(full, f"must be {what}, got {_kind_name(v)}")
        return v

    def number(self, v, key: str, *, allow_none=False, positive=False):
        if v is None and allow_none:
            return
        if not _is_num(v):
            self.fail(key, f"must be a number{' or null' if allow_none else ''}, got {_kind_name(v)}")
        if not math.isfinite(v):
            self.fail(key, f"must be finite, got {v}")
        if positive and v <= 0:
            self.fail(key, f"must be positive, got {v}")

    def posint(self, v, key: str):
        if not _is_int(v) or v < 1:
            self.fail(key, f"must be a positive integer, got {v!r}")

    # -- top level ------------------------------------------------------------------
    def gallery(self, data):
        if not isinstance(data, dict):
            self.fail("", f"must hold a JSON object, got {_kind_name(data)}")
        schema = data.get("schema")
        if schema != SCHEMA:
            self.fail("schema", f"must be {SCHEMA!r}, got {schema!r}" if "schema" in data else
                      f"is missing (expected {SCHEMA!r}): this is not a designgallery gallery")
        version = self.need(data, "version", "", (int,), "an integer")
        if version > VERSION:
            self.fail("version", f"is {version}, newer than this reader understands ({VERSION}); update designgallery")
        if version < 1:
            self.fail("version", f"must be >= 1, got {version}")
        self.need(data, "title", "", (str,), "a string")
        space = self.system(self.need(data, "system", "", (dict,), "an object"))
        entries = self.need(data, "entries", "", (list,), "a list of entries")
        if not entries:
            self.fail("entries", "is empty: a gallery needs at least one entry")
        ids = self.entries(entries, space, data["system"])
        self.arrangement(self.need(data, "arrangement", "", (dict,), "an object (a hierarchy or a map)"), ids)
        if data.get("trace") is not None:
            self.trace(self.need(data, "trace", "", (dict,), "an object"))
        if data.get("provenance") is not None:
            self.provenance(self.need(data, "provenance", "", (dict,), "an object"))
        if data.get("atlas") is not None:
            self.atlas(self.need(data, "atlas", "", (dict,), "an object of thumbnail sheets"), ids,
                       data["system"].get("stages") or [])
        self.finite_everywhere(data, "")

    def system(self, s: dict) -> Space:
        name = self.need(s, "name", "system", (str,), "a string")
        if not name:
            self.fail("system.name", "is empty")
        if "options" in s:
            self.need(s, "options", "system", (dict,), "an object")
        dims = self.need(s, "space", "system", (list,), "a list of dimensions")
        for i, rec in enumerate(dims):
            if not isinstance(rec, dict):
                self.fail(f"system.space[{i}]", f"must be an object, got {_kind_name(rec)}")
            try:
                Space.from_dict_list([rec])
            except (ValueError, TypeError) as e:
                self.fail(f"system.space[{i}]", str(e).replace("dimension 0: ", ""))
            except OverflowError:       # int(±Infinity): JSON readers accept Infinity
                self.fail(f"system.space[{i}]", "has an infinite bound; an integer dimension's low and "
                                                "high must be finite")
        try:
            space = Space.from_dict_list(dims)
        except (ValueError, TypeError) as e:
            self.fail("system.space", str(e))
        names = self.need(s, "output_names", "system", (list,), "a list of strings")
        for i, n in enumerate(names):
            if not isinstance(n, str):
                self.fail(f"system.output_names[{i}]", f"must be a string, got {_kind_name(n)}")
        if "metric" in s:
            m = s["metric"]
            if isinstance(m, dict):
                self.need(m, "kind", "system.metric", (str,), "a string")
            elif not isinstance(m, str):
                self.fail("system.metric", f"must be a string such as 'euclidean' or an object with 'kind', got {_kind_name(m)}")
        if "media_kinds" in s:
            for i, k in enumerate(self.need(s, "media_kinds", "system", (list,), "a list of strings")):
                if not isinstance(k, str):
                    self.fail(f"system.media_kinds[{i}]", f"must be a string, got {_kind_name(k)}")
        if "palette" in s:
            self.need(s, "palette", "system", (bool,), "true or false")
        if "stages" in s:
            self.stages(self.need(s, "stages", "system", (list,), "a list of stage names"))
        return space

    def stages(self, names: list):
        """``system.stages``: the instants at which every entry has a thumbnail (§4.3)."""
        if not names:
            self.fail("system.stages", "is empty; leave it out when the thumbnails have no stages")
        for i, n in enumerate(names):
            key = f"system.stages[{i}]"
            if not isinstance(n, str):
                self.fail(key, f"must be a string, got {_kind_name(n)}")
            if not _ID.match(n) or n == "thumb":
                self.fail(key, f"{n!r} must be made of letters, digits, '_' and '-', and not 'thumb'")
            if n in names[:i]:
                self.fail(key, f"{n!r} is already the name of system.stages[{names.index(n)}]")

    # -- entries ----------------------------------------------------------------------
    def entries(self, entries: list, space: Space, system: dict) -> set:
        seen: dict[str, int] = {}
        d_out = len(system["output_names"])
        for i, e in enumerate(entries):
            where = f"entries[{i}]"
            if not isinstance(e, dict):
                self.fail(where, f"must be an object, got {_kind_name(e)}")
            eid = self.need(e, "id", where, (str,), "a string")
            if not _ID.match(eid):
                self.fail(f"{where}.id", f"{eid!r} may hold only letters, digits, '_' and '-'")
            if eid in seen:
                self.fail(f"{where}.id", f"{eid!r} is already the id of entries[{seen[eid]}]; ids must be unique")
            seen[eid] = i
            self.input(self.need(e, "input", where, (dict,), "an object {dimension name: value}"),
                       space, f"{where}.input")
            out = self.need(e, "output", where, (list,), "a list of numbers")
            if len(out) != d_out:
                self.fail(f"{where}.output", f"has {len(out)} values but system.output_names has {d_out}")
            if not (all(type(v) in _NUM_TYPES for v in out) and np.isfinite(np.asarray(out, float)).all()):
                for j, v in enumerate(out):
                    self.number(v, f"{where}.output[{j}]")
            self.media(self.need(e, "media", where, (dict,), "an object of media paths"), f"{where}.media",
                       system.get("stages") or [])
            if "detail" in e and e["detail"] is not None:
                self.need(e, "detail", where, (dict,), "an object of key/values for the pop-up")
        return set(seen)

    def input(self, rec: dict, space: Space, where: str):
        for name in rec:
            if name not in space.names:
                self.fail(f"{where}.{name}", f"is not a dimension of system.space ({', '.join(space.names)})")
        for dim in space.dimensions:
            key = f"{where}.{dim.name}"
            if dim.name not in rec:
                self.fail(key, "is missing: every input dimension needs a value")
            v = rec[dim.name]
            if dim.kind == "choice":
                opts = [o.item() if isinstance(o, np.generic) else o for o in dim.options]
                if not any(o == v and isinstance(o, bool) == isinstance(v, bool) for o in opts):
                    self.fail(key, f"{v!r} is not one of the options {opts}")
                continue
            self.number(v, key)
            if dim.kind == "integer" and float(v) != int(v):
                self.fail(key, f"must be an integer, got {v}")
            tol = 1e-9 * (dim.high - dim.low)
            if not (dim.low - tol <= v <= dim.high + tol):
                self.fail(key, f"{v} is outside the dimension's range [{dim.low}, {dim.high}]")

    def media(self, m: dict, where: str, stages: list = ()):
        if "thumb" not in m:
            self.fail(f"{where}.thumb", "is missing: every entry needs a thumbnail")
        if stages and "stages" not in m:
            self.fail(f"{where}.stages", f"is missing: system.stages names {', '.join(stages)}, so every "
                                         f"entry needs a thumbnail of each")
        for kind, v in m.items():
            key = f"{where}.{kind}"
            if kind == "stages":
                self.stage_thumbs(v, key, stages)
            elif kind in _PATH_KINDS:
                if not isinstance(v, str):
                    self.fail(key, f"must be a path string, got {_kind_name(v)}")
                self.media_file(v, key)
            elif kind in _RECORD_KINDS or isinstance(v, dict):
                if not isinstance(v, dict):
                    self.fail(key, f"must be an object with 'path'{', ' + ', '.join(_RECORD_KINDS[kind])}, got {_kind_name(v)}")
                self.media_file(self.need(v, "path", key, (str,), "a path string"), f"{key}.path")
                for k in _RECORD_KINDS.get(kind, ()):
                    if k not in v:
                        self.fail(f"{key}.{k}", "is missing")
                    if k == "fps":
                        self.number(v[k], f"{key}.{k}", positive=True)
                    else:
                        self.posint(v[k], f"{key}.{k}")
            elif isinstance(v, str):
                self.media_file(v, key)
            else:
                self.fail(key, f"must be a path string or an object with 'path', got {_kind_name(v)}")

    def stage_thumbs(self, v, key: str, stages: list):
        """``media.stages``: one thumbnail path for each name of ``system.stages``."""
        if not stages:
            self.fail(key, "needs system.stages, the list of stage names, which is missing")
        if not isinstance(v, dict):
            self.fail(key, f"must be an object {{stage name: path}}, got {_kind_name(v)}")
        if set(v) != set(stages):
            extra, missing = sorted(set(v) - set(stages)), [s for s in stages if s not in v]
            self.fail(key, (f"has no thumbnail for stage {', '.join(map(repr, missing))}" if missing else
                            f"names {', '.join(map(repr, extra))}, not in system.stages") +
                      f"; expected exactly {', '.join(map(repr, stages))}")
        for name in stages:
            if not isinstance(v[name], str):
                self.fail(f"{key}.{name}", f"must be a path string, got {_kind_name(v[name])}")
            self.media_file(v[name], f"{key}.{name}")

    def atlas(self, a: dict, ids: set, stages: list):
        """``atlas``: sheets of every thumbnail (``thumb``) or stage thumbnail, by name."""
        for name, rec in a.items():
            key = f"atlas.{name}"
            if name != "thumb" and name not in stages:
                self.fail(key, "must be named 'thumb' or a name in system.stages")
            if not isinstance(rec, dict):
                self.fail(key, f"must be an object with path, columns, width, height, entries, got {_kind_name(rec)}")
            path = self.need(rec, "path", key, (str,), "a path string")
            self.media_file(path, f"{key}.path")
            for k in _ATLAS_KEYS:
                if k not in rec:
                    self.fail(f"{key}.{k}", "is missing")
                self.posint(rec[k], f"{key}.{k}")
            listed = self.need(rec, "entries", key, (list,), "a list of entry ids")
            for i, eid in enumerate(listed):
                if eid not in ids:
                    self.fail(f"{key}.entries[{i}]", f"{eid!r} is not the id of any entry")
            if len(set(listed)) != len(listed):
                self.fail(f"{key}.entries", "lists an entry twice")
            if self.check_media and listed:
                from PIL import Image                # the header only: cheap
                with Image.open(self.folder / path) as im:
                    size = im.size
                cols, w, h = rec["columns"], rec["width"], rec["height"]
                rows = -(-len(listed) // cols)
                if size[0] < min(cols, len(listed)) * w or size[1] < rows * h:
                    self.fail(f"{key}.path", f"{path!r} is {size[0]}x{size[1]} pixels, too small for "
                                             f"{len(listed)} tiles of {w}x{h} in {cols} columns")

    def media_file(self, p: str, key: str):
        if not p:
            self.fail(key, "is an empty path")
        if "\\" in p or PurePosixPath(p).is_absolute() or re.match(r"[A-Za-z]:", p):
            self.fail(key, f"{p!r} must be a relative path with '/' separators, inside the gallery folder")
        if ".." in PurePosixPath(p).parts:
            self.fail(key, f"{p!r} leaves the gallery folder ('..' is not allowed)")
        if not self.check_media:
            return
        full = self.folder / p
        try:
            inside = full.resolve().is_relative_to(self.folder.resolve())
        except OSError:
            inside = False
        if not inside:
            self.fail(key, f"{p!r} points outside the gallery folder (through a link)")
        if not full.is_file():
            self.fail(key, f"file {p!r} does not exist in {self.folder}")

    # -- arrangement --------------------------------------------------------------------
    def arrangement(self, a: dict, ids: set):
        kind = self.need(a, "kind", "arrangement", (str,), "'hierarchy' or 'map'")
        if "on" in a:
            self.need(a, "on", "arrangement", (str,), "a string ('outputs' or 'media')")
        if kind == "hierarchy":
            w = self.need(a, "branching", "arrangement", (int,), "an integer")
            h = self.need(a, "height", "arrangement", (int,), "an integer")
            self.posint(w, "arrangement.branching")
            self.posint(h, "arrangement.height")
            for k in ("cut_cost", "random_cut_cost"):
                if k in a:
                    self.number(a[k], f"arrangement.{k}", allow_none=True)
            roots = self.need(a, "roots", "arrangement", (list,), "a list of nodes")
            placed: dict[str, str] = {}
            stack = [(roots, "arrangement.roots", 1)]
            while stack:
                nodes, where, depth = stack.pop()
                if len(nodes) > w:
                    self.fail(where, f"has {len(nodes)} nodes, more than the branching factor {w}")
                if depth > h and nodes:
                    self.fail(where, f"is at level {depth}, deeper than the height {h}")
                for i, node in enumerate(nodes):
                    nkey = f"{where}[{i}]"
                    if not isinstance(node, dict):
                        self.fail(nkey, f"must be an object {{'entry': id, 'children': [...]}}, got {_kind_name(node)}")
                    eid = self.need(node, "entry", nkey, (str,), "an entry id")
                    if eid not in ids:
                        self.fail(f"{nkey}.entry", f"{eid!r} is not the id of any entry")
                    if eid in placed:
                        self.fail(f"{nkey}.entry", f"{eid!r} is already placed at {placed[eid]}; an entry appears at most once")
                    placed[eid] = nkey
                    stack.append((self.need(node, "children", nkey, (list,), "a list of nodes"),
                                  f"{nkey}.children", depth + 1))
        elif kind == "map":
            coords = self.need(a, "coords", "arrangement", (dict,), "an object {entry id: [x, y]}")
            for eid, xy in coords.items():
                key = f"arrangement.coords.{eid}"
                if eid not in ids:
                    self.fail(key, f"{eid!r} is not the id of any entry")
                if not isinstance(xy, list) or len(xy) != 2:
                    self.fail(key, f"must be a list [x, y], got {xy!r}")
                self.number(xy[0], f"{key}[0]")
                self.number(xy[1], f"{key}[1]")
            if "stress" in a:
                self.number(a["stress"], "arrangement.stress", allow_none=True)
            if "grid" in a:
                self.grid(self.need(a, "grid", "arrangement", (dict,), "an object {columns, rows, cells}"), coords)
            if "layout" in a and a["layout"] not in ("mds", "grid"):
                self.fail("arrangement.layout", f"must be 'mds' or 'grid', got {_kind_name(a['layout'])}")
            if a.get("layout") == "grid" and "grid" not in a:
                self.fail("arrangement.layout", "is 'grid' but arrangement.grid is missing")
        else:
            self.fail("arrangement.kind", f"must be 'hierarchy' or 'map', got {kind!r}")

    def grid(self, g: dict, coords: dict):
        """``arrangement.grid``: a non-overlapping layout, one distinct cell per mapped entry."""
        cols = self.need(g, "columns", "arrangement.grid", (int,), "an integer")
        rows = self.need(g, "rows", "arrangement.grid", (int,), "an integer")
        self.posint(cols, "arrangement.grid.columns")
        self.posint(rows, "arrangement.grid.rows")
        cells = self.need(g, "cells", "arrangement.grid", (dict,), "an object {entry id: [column, row]}")
        if set(cells) != set(coords):
            odd = sorted(set(cells) ^ set(coords))[0]
            self.fail("arrangement.grid.cells", f"must place exactly the entries of arrangement.coords "
                                                f"({odd!r} is in one but not the other)")
        taken: dict = {}
        for eid, cr in cells.items():
            key = f"arrangement.grid.cells.{eid}"
            if (not isinstance(cr, list) or len(cr) != 2 or not all(_is_int(v) for v in cr)
                    or not (0 <= cr[0] < cols and 0 <= cr[1] < rows)):
                self.fail(key, f"must be [column, row], integers in [0, {cols}) and [0, {rows}), got {cr!r}")
            if tuple(cr) in taken:
                self.fail(key, f"cell {cr} is already the cell of {taken[tuple(cr)]!r}; cells must differ")
            taken[tuple(cr)] = eid
        if "preservation" in g:
            self.number(g["preservation"], "arrangement.grid.preservation", allow_none=True)

    def trace(self, t: dict):
        lengths = {}
        for k, v in t.items():
            key = f"trace.{k}"
            if not isinstance(v, list):
                self.fail(key, f"must be a list of numbers, got {_kind_name(v)}")
            for j, x in enumerate(v):
                self.number(x, f"{key}[{j}]", allow_none=True)
            if k in _TRACE_KEYS:
                lengths[k] = len(v)
        if len(set(lengths.values())) > 1:
            self.fail("trace", "lists " + ", ".join(f"{k} ({n})" for k, n in lengths.items()) +
                      " must have equal lengths")

    def provenance(self, p: dict):
        types = {"config": ((dict,), "an object"), "versions": ((dict,), "an object"),
                 "timings": ((dict,), "an object"), "created": ((str,), "a string")}
        for k, (kinds, what) in types.items():
            if k in p:
                self.need(p, k, "provenance", kinds, what)
        if "seed" in p and p["seed"] is not None and not _is_int(p["seed"]):
            self.fail("provenance.seed", f"must be an integer or null, got {p['seed']!r}")
        for k, v in (p.get("timings") or {}).items():
            self.number(v, f"provenance.timings.{k}")
        parent = p.get("parent")
        if parent is not None:
            par = self.need(p, "parent", "provenance", (dict,), "null or an object {gallery, entry, radius}")
            self.need(par, "gallery", "provenance.parent", (str,), "a path string")
            self.need(par, "entry", "provenance.parent", (str,), "an entry id")
            if "radius" in par:
                self.number(par["radius"], "provenance.parent.radius", positive=True)

    def finite_everywhere(self, obj, where: str):
        """No NaN or infinity anywhere (a browser's JSON.parse rejects them)."""
        if isinstance(obj, float):
            if not math.isfinite(obj):
                self.fail(where, f"is {obj}; JSON numbers must be finite")
        elif isinstance(obj, dict):
            for k, v in obj.items():
                if not isinstance(k, str):
                    self.fail(where, f"has a non-string key {k!r}")
                if where.startswith("entries[") and where.count(".") == 0 and k == "output":
                    continue                                    # checked already, and long
                self.finite_everywhere(v, f"{where}.{k}" if where else k)
        elif isinstance(obj, list):
            for i, v in enumerate(obj):
                self.finite_everywhere(v, f"{where}[{i}]")
        elif not isinstance(obj, (str, int, type(None))):
            self.fail(where, f"holds a {type(obj).__name__}, which JSON cannot store")
