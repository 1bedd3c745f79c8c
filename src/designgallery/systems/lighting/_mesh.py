"""The scene model: one triangle soup whose faces belong to named parts.

Marks et al. (1997, §2.1) start from "a scene model comprising surfaces and viewing
parameters", some of whose surfaces are designated *light hooks* (where lights may sit)
and *light targets* (where directional lights aim). A :class:`Scene` is that model in the
plainest form the renderer needs: vertices, triangles and, per triangle, the index of the
:class:`Part` it came from; a part carries the names a user may designate it by and its
material. :func:`select_faces` turns the user's glob patterns into a face mask, and
:func:`join_parts` is the one way pieces of geometry become one soup (the loaders, the
demo room and the photograph's hook surfaces all build scenes through it).

This module imports no other module of the package but the camera, so the loaders
(``_scene``), the demo room (``_room``) and the photo system can all build on it without
importing one another.
"""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from ._camera import Camera

__all__ = ["Part", "Scene", "select_faces", "join_parts"]


@dataclass
class Part:
    """A named piece of a scene: its names (any of which a hook/target pattern may match)
    and its material (linear RGB albedo, specular colour, Blinn-Phong exponent)."""

    names: tuple[str, ...]
    albedo: tuple[float, float, float] = (0.7, 0.7, 0.7)
    specular: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shininess: float = 20.0


@dataclass
class Scene:
    """A triangle scene.

    Invariants (made by the constructor): ``vertices`` is C-contiguous float64, ``faces``
    and ``face_part`` C-contiguous int32, and there is at least one triangle. Corners are
    ordered so that the right-hand rule gives the geometric normal.

    Attributes
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int32
        Vertex indices of each triangle.
    face_part : (F,) int32
        Index into ``parts`` of each face.
    parts : list of Part
    camera : Camera or None
        The file's camera, if it had one.
    source : str
        Where the scene came from, for messages.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_part: np.ndarray
    parts: list
    camera: Camera | None = None
    source: str = ""
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, np.float64)
        self.faces = np.ascontiguousarray(self.faces, np.int32)
        self.face_part = np.ascontiguousarray(self.face_part, np.int32)
        if self.faces.size == 0:
            raise ValueError(f"scene {self.source or '(unnamed)'} has no triangles")

    def __getstate__(self):
        # the normals and areas are cheaper to recompute than to pickle to every worker
        d = dict(self.__dict__)
        d["_cache"] = {}
        return d

    # -- geometry facts ---------------------------------------------------------------
    @property
    def triangles(self) -> np.ndarray:
        """(F, 3, 3) corner positions."""
        return self.vertices[self.faces]

    @property
    def face_normals(self) -> np.ndarray:
        """(F, 3) unit geometric normals (right-hand rule on the corner order)."""
        if "fn" not in self._cache:
            t = self.triangles
            n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
            a = np.linalg.norm(n, axis=1)
            self._cache["fn"] = n / np.maximum(a, 1e-300)[:, None]
            self._cache["area"] = 0.5 * a
        return self._cache["fn"]

    @property
    def face_areas(self) -> np.ndarray:
        """(F,) triangle areas (computed with the normals, from the same cross products)."""
        self.face_normals
        return self._cache["area"]

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner."""
        return np.array([self.vertices.min(0), self.vertices.max(0)])

    @property
    def diagonal(self) -> float:
        """Length of the bounding box's diagonal: the scale every relative size refers to."""
        b = self.bounds
        return float(np.linalg.norm(b[1] - b[0]))

    @property
    def names(self) -> list[str]:
        """Every name a pattern can match, sorted."""
        return sorted({n for p in self.parts for n in p.names})

    def face_albedo(self) -> np.ndarray:
        """(F, 3) linear RGB albedo of each face's part."""
        return np.array([p.albedo for p in self.parts], np.float64)[self.face_part]

    def face_specular(self) -> np.ndarray:
        """(F, 3) specular colour of each face's part."""
        return np.array([p.specular for p in self.parts], np.float64)[self.face_part]

    def face_shininess(self) -> np.ndarray:
        """(F,) Blinn-Phong exponent of each face's part."""
        return np.array([p.shininess for p in self.parts], np.float64)[self.face_part]

    # -- surface sampling ---------------------------------------------------------------
    def sample_surface(self, mask: np.ndarray, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
        """``n`` points uniformly distributed by area over the faces in ``mask``.

        Returns positions ``(n, 3)`` and the face index of each ``(n,)``. Uniform by area:
        a face is drawn with probability proportional to its area, then a point uniformly
        in it (the square-root warp of two uniforms).
        """
        rng = np.random.default_rng(rng)
        idx = np.flatnonzero(mask)
        area = self.face_areas[idx]
        if area.sum() <= 0:
            raise ValueError("the selected surfaces have zero area")
        cdf = np.cumsum(area) / area.sum()
        f = idx[np.minimum(np.searchsorted(cdf, rng.random(n), side="right"), len(idx) - 1)]
        r1, r2 = rng.random(n), rng.random(n)
        s = np.sqrt(r1)
        t = self.triangles[f]
        p = ((1 - s)[:, None] * t[:, 0] + (s * (1 - r2))[:, None] * t[:, 1] + (s * r2)[:, None] * t[:, 2])
        return p, f


def select_faces(scene: Scene, patterns: Sequence[str], what: str) -> np.ndarray:
    """Boolean ``(F,)`` mask of the faces whose part has a name matching any glob pattern.

    Every pattern must match at least one name; one that matches nothing raises
    ``ValueError`` naming the pattern and listing the scene's names. ``what`` ("hooks",
    "targets") names the patterns in the messages.
    """
    if isinstance(patterns, str):
        patterns = [patterns]
    patterns = list(patterns)
    if not patterns:
        raise ValueError(f"no {what} given; the scene's names are: {', '.join(scene.names)}")
    chosen = np.zeros(len(scene.parts), bool)
    for pat in patterns:
        hit = np.array([any(fnmatch.fnmatchcase(n, pat) for n in p.names) for p in scene.parts])
        if not hit.any():
            raise ValueError(f"{what} pattern {pat!r} matches no surface of {scene.source or 'the scene'}; "
                             f"its names are: {', '.join(scene.names)}")
        chosen |= hit
    return chosen[scene.face_part]


def join_parts(pieces: Iterable[tuple]) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    """Join triangle soups into one: ``(vertices, faces, face_part, parts)``, the first four
    fields of a :class:`Scene`.

    Each piece is ``(vertices (v, 3), faces (f, 3), face_part (f,) or None, parts)``: its faces
    index its own vertices and its ``face_part`` its own ``parts`` (``None``: every face
    belongs to ``parts[0]``). In the result, pieces keep their order; a piece's faces are
    offset by the vertices of the pieces before it and its ``face_part`` by their parts, so
    every face keeps its corners and its part.
    """
    verts, faces, face_part, parts = [], [], [], []
    n_vertices = 0
    for v, f, fp, ps in pieces:
        f = np.asarray(f)
        verts.append(np.asarray(v, float))
        faces.append(f + n_vertices)
        face_part.append(np.full(len(f), len(parts)) if fp is None else np.asarray(fp) + len(parts))
        parts.extend(ps)
        n_vertices += len(v)
    if not verts:
        raise ValueError("no pieces of geometry to join")
    return np.vstack(verts), np.vstack(faces), np.concatenate(face_part), parts
