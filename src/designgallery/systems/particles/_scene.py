"""The fixed scene of a particle-system gallery: collision surfaces and the camera.

Collision surfaces are given as a list of dicts (a config's ``[[system.surfaces]]``
tables), each with a ``name`` and a ``kind``:

- ``plane``: ``point`` (3,) and ``normal`` (3,); infinite, and the boundary of a solid
  half-space: the normal points to the free side, and a particle found behind the plane is
  put back on it.
- ``quad``: ``corners`` (4, 3), counter-clockwise; two triangles.
- ``box``: ``center`` (3,) and ``size`` (3,); an axis-aligned box of twelve triangles.
- ``mesh``: ``vertices`` (v, 3) and ``faces`` (f, 3) integer indices, or ``path`` to a mesh
  file read with ``trimesh`` (an optional dependency).

Every triangle is **two-sided**: a particle bounces off whichever side it arrives from. A
surface's *name* is the group its triangles belong to; each group has its own
perturbation vector for the bounce normals (the paper's "perturbation vectors for
surface normals", §4.3), which the input vector may tweak.

:func:`compile_surfaces` flattens the groups into the arrays the numba engine reads:
one row per plane or triangle.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["DEFAULT_SURFACES", "DEFAULT_CAMERA", "Surfaces", "compile_surfaces", "camera_basis"]

#: The default scene, z up (metres): a deck at z = 0, a block the beam grazes and a tilted
#: shield plate at x ≈ 7 that the beam strikes.
DEFAULT_SURFACES = [
    {"name": "deck", "kind": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
    {"name": "block", "kind": "box", "center": [3.5, 0.6, 0.4], "size": [1.0, 1.0, 0.8]},
    {"name": "shield", "kind": "quad",
     "corners": [[7.0, -2.5, 0.0], [7.0, 2.5, 0.0], [6.0, 2.5, 3.5], [6.0, -2.5, 3.5]]},
]

#: A fixed pinhole camera: eye, target, up (z), vertical field of view in degrees.
DEFAULT_CAMERA = {"eye": [-3.0, -9.0, 4.5], "target": [4.0, 0.0, 1.0], "up": [0.0, 0.0, 1.0],
                  "fov": 40.0}


@dataclass
class Surfaces:
    """Flattened collision geometry for the engine (``S`` rows, ``G`` groups).

    Attributes
    ----------
    kind : (S,) int64       0 = infinite plane, 1 = triangle
    normal : (S, 3) float   unit geometric normal
    offset : (S,) float     ``normal · x = offset`` on the surface
    a0, e1, e2 : (S, 3)     triangle vertex and edge vectors (zero for planes)
    ginv : (S, 3)           inverse Gram matrix of (e1, e2) as (g11, g12, g22)
    group : (S,) int64      group index of each row
    gcenter : (G, 3), gradius : (G,)  bounding sphere per group (radius inf for planes)
    names : list of str     group names, in group order
    edges : (E, 2, 3)       line segments for drawing the scene faintly behind the particles
    """

    kind: np.ndarray
    normal: np.ndarray
    offset: np.ndarray
    a0: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    ginv: np.ndarray
    group: np.ndarray
    gcenter: np.ndarray
    gradius: np.ndarray
    names: list
    edges: np.ndarray

    @property
    def n_groups(self) -> int:
        return len(self.names)


def _vec(spec, key, where, shape=(3,)):
    if key not in spec:
        raise ValueError(f"surface {where}: missing key {key!r}")
    a = np.asarray(spec[key], float)
    if shape is not None and a.shape != shape:
        raise ValueError(f"surface {where}: {key!r} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"surface {where}: {key!r} must be finite")
    return a


def _box_triangles(center, size):
    c, h = np.asarray(center, float), np.asarray(size, float) / 2
    if np.any(h <= 0):
        raise ValueError(f"box size must be positive, got {size}")
    V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * h + c
    F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return V, F


def _mesh_of(spec, where):
    kind = spec.get("kind")
    if kind == "quad":
        P = _vec(spec, "corners", where, (4, 3))
        return P, np.array([[0, 1, 2], [0, 2, 3]])
    if kind == "box":
        return _box_triangles(_vec(spec, "center", where), _vec(spec, "size", where))
    if kind == "mesh":
        if "path" in spec:
            try:
                import trimesh
            except ImportError:
                raise ImportError(f"surface {where}: reading a mesh file needs trimesh "
                                  "(pip install 'designgallery[lighting]')") from None
            m = trimesh.load(Path(spec["path"]), force="mesh")
            return np.asarray(m.vertices, float), np.asarray(m.faces, int)
        V = _vec(spec, "vertices", where, None)
        F = np.asarray(spec.get("faces"), int) if "faces" in spec else None
        if V.ndim != 2 or V.shape[1] != 3 or F is None or F.ndim != 2 or F.shape[1] != 3:
            raise ValueError(f"surface {where}: a mesh needs vertices (v, 3) and faces (f, 3)")
        if F.min() < 0 or F.max() >= len(V):
            raise ValueError(f"surface {where}: face indices must lie in [0, {len(V) - 1}]")
        return V, F
    raise ValueError(f"surface {where}: unknown kind {kind!r} (expected plane, quad, box or mesh)")


def compile_surfaces(specs) -> Surfaces:
    """Flatten surface dicts (see module docstring) into :class:`Surfaces`."""
    kind, normal, offset, a0, e1, e2, ginv, group = [], [], [], [], [], [], [], []
    gcenter, gradius, names, edges = [], [], [], []
    for gi, spec in enumerate(specs):
        name = spec.get("name", f"surface{gi}")
        where = f"{gi} ({name!r})"
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"surface {where}: name must be an identifier (it names input dimensions)")
        if name in names:
            raise ValueError(f"surface {where}: duplicate name")
        names.append(name)
        if spec.get("kind") == "plane":
            p, n = _vec(spec, "point", where), _vec(spec, "normal", where)
            if np.linalg.norm(n) == 0:
                raise ValueError(f"surface {where}: normal must be non-zero")
            n = n / np.linalg.norm(n)
            kind.append(0); normal.append(n); offset.append(n @ p)
            a0.append(np.zeros(3)); e1.append(np.zeros(3)); e2.append(np.zeros(3))
            ginv.append(np.zeros(3)); group.append(gi)
            gcenter.append(p); gradius.append(np.inf)
            # a faint 1 m grid on the plane, 12 m across
            u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0]); u /= np.linalg.norm(u)
            w = np.cross(n, u)
            for s in np.arange(-6, 7, 1.0):
                edges.append([p + s * u - 6 * w, p + s * u + 6 * w])
                edges.append([p + s * w - 6 * u, p + s * w + 6 * u])
            continue
        V, F = _mesh_of(spec, where)
        for f in F:
            A, B, C = V[f[0]], V[f[1]], V[f[2]]
            u, v = B - A, C - A
            n = np.cross(u, v)
            if np.linalg.norm(n) < 1e-12:
                continue  # degenerate triangle
            n = n / np.linalg.norm(n)
            G = np.array([[u @ u, u @ v], [u @ v, v @ v]])
            Gi = np.linalg.inv(G)
            kind.append(1); normal.append(n); offset.append(n @ A)
            a0.append(A); e1.append(u); e2.append(v)
            ginv.append([Gi[0, 0], Gi[0, 1], Gi[1, 1]]); group.append(gi)
            for P, Q in ((A, B), (B, C), (C, A)):
                edges.append([P, Q])
        c = V.mean(axis=0)
        gcenter.append(c); gradius.append(float(np.max(np.linalg.norm(V - c, axis=1))))
    if not kind:
        # no surfaces at all: keep one harmless far-away plane so arrays are non-empty
        return compile_surfaces([{"name": "none", "kind": "plane", "point": [0, 0, -1e9],
                                  "normal": [0, 0, 1]}])
    f = lambda a: np.ascontiguousarray(np.asarray(a, float))
    return Surfaces(np.asarray(kind, np.int64), f(normal), f(offset), f(a0), f(e1), f(e2), f(ginv),
                    np.asarray(group, np.int64), f(gcenter), f(gradius), names,
                    f(edges).reshape(-1, 2, 3))


def camera_basis(camera: dict, width: int, height: int) -> np.ndarray:
    """Camera as a (5, 3) array: eye, right, up, forward, (focal length in pixels, w, h)."""
    try:
        eye, target, up = (np.asarray(camera[k], float) for k in ("eye", "target", "up"))
        fov = float(camera.get("fov", 40.0))
    except KeyError as e:
        raise ValueError(f"camera: missing key {e.args[0]!r} (needs eye, target, up, fov)") from None
    fwd = target - eye
    if np.linalg.norm(fwd) == 0:
        raise ValueError("camera: eye and target must differ")
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("camera: up must not be parallel to the viewing direction")
    right /= np.linalg.norm(right)
    upv = np.cross(right, fwd)
    focal = 0.5 * height / np.tan(np.radians(fov) / 2)
    return np.array([eye, right, upv, fwd, [focal, width, height]], float)
