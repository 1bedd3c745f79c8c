"""Loading scenes for light selection and placement: files, built-in scenes, compositions.

Every loader returns a :class:`._mesh.Scene` (the scene model: one triangle soup with, per
face, the index of the named *part* it came from) and builds it through
:func:`._mesh.join_parts`. A part's names are what a user designates hooks and targets by:
a file's group, object and material names, and the node/geometry names of glTF files.

OBJ (+MTL) is parsed here line by line so that ``g``/``o``/``usemtl`` names survive
(trimesh's OBJ loader drops groups when it splits a file into a scene); glTF/GLB, PLY, STL
and ``trimesh.Scene``/``Trimesh`` objects go through trimesh. Colours a file gives in sRGB
(MTL-less vertex/face colours, non-PBR diffuse colours) are decoded to linear albedo; glTF's
``baseColorFactor`` is linear already.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...media import srgb_to_linear
from ._camera import Camera
from ._mesh import Part, Scene, join_parts
from ._room import build_room

__all__ = ["load_scene", "compose", "load_obj", "BUILTIN"]

#: the built-in scenes, by the name a config gives as ``scene``
BUILTIN = {"room": build_room}


# -- loaders ---------------------------------------------------------------------------------

def load_scene(source) -> Scene:
    """Load a scene from a path (``.obj``, ``.gltf``, ``.glb``, ``.ply``, ``.stl``, ``.off``),
    the name of a built-in scene (``"room"``), a ``trimesh.Scene``/``Trimesh``, or a list of
    pieces to compose (see :func:`compose`); a :class:`Scene` is returned as it is."""
    if isinstance(source, Scene):
        return source
    if isinstance(source, (list, tuple)):
        return compose(source)
    if isinstance(source, str) and source in BUILTIN:
        return BUILTIN[source]()
    try:
        import trimesh
    except ImportError:  # pragma: no cover
        raise ImportError("the lighting system needs trimesh: pip install 'designgallery[lighting]'") from None
    if isinstance(source, (trimesh.Scene, trimesh.Trimesh)):
        return _from_trimesh(source, "scene object")
    path = Path(source)
    if not path.exists():
        raise FileNotFoundError(f"scene file {path} does not exist (built-in scenes: {', '.join(BUILTIN)})")
    if path.suffix.lower() == ".obj":
        return load_obj(path)
    try:
        loaded = trimesh.load(str(path))
    except Exception as e:   # each of trimesh's parsers fails in its own way; the file is at fault
        raise ValueError(f"cannot read scene file {path}: {e}") from None
    return _from_trimesh(loaded, str(path))


def compose(pieces) -> Scene:
    """One scene from several files, each placed by a table.

    Each piece is a path or a table ``{path, name, scale, rotate_y, translate, fit,
    albedo}``: ``scale`` (number) then ``rotate_y`` (degrees about +y) then ``translate``
    (xyz); or ``fit = [[x0, y0, z0], [x1, y1, z1]]`` scales uniformly and centres the piece
    in that box, resting on its bottom. ``name`` is added to every part's names (so a
    single-mesh file can be a hook or target), ``albedo`` overrides its materials.
    """
    if not pieces:
        raise ValueError("an empty list of scene pieces")
    joined, src = [], []
    for i, piece in enumerate(pieces):
        if isinstance(piece, (str, Path)):
            piece = {"path": str(piece)}
        if not isinstance(piece, dict) or "path" not in piece:
            raise ValueError(f"scene[{i}] must be a path or a table with 'path', got {piece!r}")
        unknown = set(piece) - {"path", "name", "scale", "rotate_y", "translate", "fit", "albedo"}
        if unknown:
            raise ValueError(f"scene[{i}]: unknown keys {sorted(unknown)}")
        sc = load_scene(piece["path"])
        v = sc.vertices.copy()
        if "fit" in piece:
            lo, hi = np.asarray(piece["fit"], float)
            b0, b1 = v.min(0), v.max(0)
            k = np.min((hi - lo) / np.maximum(b1 - b0, 1e-300))
            v = (v - [(b0[0] + b1[0]) / 2, b0[1], (b0[2] + b1[2]) / 2]) * k + [(lo[0] + hi[0]) / 2, lo[1],
                                                                                 (lo[2] + hi[2]) / 2]
        else:
            v = v * float(piece.get("scale", 1.0))
            a = np.radians(float(piece.get("rotate_y", 0.0)))
            R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
            v = v @ R.T + np.asarray(piece.get("translate", (0, 0, 0)), float)
        parts = []
        for p in sc.parts:
            names = p.names + ((piece["name"],) if piece.get("name") else ())
            alb = tuple(piece["albedo"]) if "albedo" in piece else p.albedo
            parts.append(Part(names=tuple(dict.fromkeys(names)), albedo=alb, specular=p.specular,
                              shininess=p.shininess))
        joined.append((v, sc.faces, sc.face_part, parts))
        src.append(Path(str(piece["path"])).name)
    return Scene(*join_parts(joined), source=" + ".join(src))


def load_obj(path) -> Scene:
    """Parse a Wavefront OBJ (and its MTL) keeping ``g``, ``o`` and ``usemtl`` names per face.

    Polygons are fan-triangulated; negative (relative) indices are resolved; ``#``
    comments are stripped anywhere on a line (the McGuire MTL has ``Ka ... # Red``).
    """
    path = Path(path)
    verts, faces, keys = [], [], []
    group, obj, mtl = "default", None, None
    mtllibs = []
    for lineno, raw in enumerate(path.read_text(errors="replace").splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tok = line.split()
        head = tok[0]
        if head == "v":
            try:
                if len(tok) < 4:
                    raise ValueError
                verts.append([float(x) for x in tok[1:4]])
            except ValueError:
                raise ValueError(f"{path}:{lineno}: a vertex line must be 'v x y z' with three numbers, "
                                 f"got {line!r}") from None
        elif head == "f":
            idx = []
            for t in tok[1:]:
                try:
                    i = int(t.split("/")[0])
                except ValueError:
                    raise ValueError(f"{path}:{lineno}: a face line must be 'f i j k …' with vertex numbers, "
                                     f"got {line!r}") from None
                if i == 0:
                    raise ValueError(f"{path}:{lineno}: face refers to vertex 0 (OBJ counts from 1)")
                idx.append(i - 1 if i > 0 else len(verts) + i)
            if any(i < 0 or i >= len(verts) for i in idx):
                raise ValueError(f"{path}:{lineno}: face refers to a vertex that does not exist")
            for k in range(1, len(idx) - 1):
                faces.append((idx[0], idx[k], idx[k + 1]))
                keys.append((group, obj, mtl))
        elif head == "g":
            group = " ".join(tok[1:]) or "default"
        elif head == "o":
            obj = " ".join(tok[1:]) or None
        elif head == "usemtl":
            mtl = " ".join(tok[1:]) or None
        elif head == "mtllib":
            mtllibs.extend(tok[1:])
    if not faces:
        raise ValueError(f"{path}: no faces")
    materials = {}
    for lib in mtllibs:
        mp = path.parent / lib
        if mp.exists():
            materials.update(_parse_mtl(mp))
    part_of, parts, face_part = {}, [], []
    for k in keys:
        if k not in part_of:
            g, o, m = k
            mat = materials.get(m, {})
            names = tuple(dict.fromkeys(n for n in (g, o, m) if n))
            part_of[k] = len(parts)
            parts.append(Part(names=names, albedo=tuple(mat.get("Kd", (0.7, 0.7, 0.7))),
                              specular=tuple(mat.get("Ks", (0.0, 0.0, 0.0))),
                              shininess=float(mat.get("Ns", 20.0))))
        face_part.append(part_of[k])
    return Scene(np.array(verts, float), np.array(faces), np.array(face_part), parts, source=str(path))


def _parse_mtl(path: Path) -> dict:
    out, cur = {}, None
    for lineno, raw in enumerate(path.read_text(errors="replace").splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tok = line.split()
        if tok[0] == "newmtl":
            cur = " ".join(tok[1:])
            out[cur] = {}
        try:
            if cur is not None and tok[0] in ("Kd", "Ks", "Ke") and len(tok) >= 4:
                out[cur][tok[0]] = tuple(float(x) for x in tok[1:4])
            elif cur is not None and tok[0] == "Ns" and len(tok) >= 2:
                out[cur]["Ns"] = float(tok[1])
        except ValueError:
            raise ValueError(f"{path}:{lineno}: {tok[0]} must be followed by numbers, got {line!r}") from None
    return out


def _material_of(geom) -> tuple[str | None, tuple, tuple, float]:
    """(name, albedo, specular, shininess) from a trimesh geometry's visual.

    A PBR material's ``baseColorFactor`` is linear albedo; a plain material's ``diffuse``
    and vertex/face colours (their mean over the faces) are sRGB, decoded. A geometry with
    neither keeps the default grey.
    """
    albedo, spec, shin, name = (0.7, 0.7, 0.7), (0.0, 0.0, 0.0), 20.0, None
    vis = getattr(geom, "visual", None)
    mat = getattr(vis, "material", None)
    if mat is not None:
        name = getattr(mat, "name", None)
        bc = getattr(mat, "baseColorFactor", None)
        if bc is None:
            bc = getattr(mat, "diffuse", None)
        if bc is not None:
            bc = np.asarray(bc, float)[:3]
            if bc.max() > 1.0:
                bc = bc / 255.0
            albedo = tuple(srgb_to_linear(bc)) if getattr(mat, "baseColorFactor", None) is None else tuple(bc)
    elif vis is not None and getattr(vis, "kind", None) in ("vertex", "face"):
        c = np.asarray(vis.face_colors, float)[:, :3].mean(0) / 255.0
        albedo = tuple(srgb_to_linear(c))
    return name, albedo, spec, shin


def _from_trimesh(obj, source: str) -> Scene:
    import trimesh
    if isinstance(obj, trimesh.Trimesh):
        obj = trimesh.Scene({Path(source).stem if source != "scene object" else "mesh": obj})
    pieces = []
    for node in obj.graph.nodes_geometry:
        transform, gname = obj.graph[node]
        geom = obj.geometry[gname]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        v = trimesh.transform_points(np.asarray(geom.vertices, float), transform)
        mname, albedo, spec, shin = _material_of(geom)
        meta = getattr(geom, "metadata", {}) or {}
        extra = [meta.get("name"), meta.get("node")] if isinstance(meta, dict) else []
        names = tuple(dict.fromkeys(str(n) for n in (node, gname, mname, *extra) if n))
        pieces.append((v, geom.faces, None, [Part(names=names, albedo=albedo, specular=spec, shininess=shin)]))
    if not pieces:
        raise ValueError(f"{source}: no triangle meshes found")
    camera = None
    if getattr(obj, "has_camera", False) and source.lower().endswith((".gltf", ".glb")):
        try:
            camera = Camera.from_trimesh(obj)
        except (KeyError, ValueError):
            # trimesh keeps a camera whose node its scene graph cannot reach (KeyError: a node it
            # does not know; ValueError: one not connected to the root); the geometry is still
            # good, so the scene is framed as if the file had no camera
            camera = None
    return Scene(*join_parts(pieces), camera=camera, source=source)
