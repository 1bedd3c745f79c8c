"""The camera's side of the renderer, traced once per resolution: the Embree tracer and
the G-buffer of primary hits that every light of a gallery shares.

The camera is fixed for a gallery, so for each resolution the primary hits — position,
normal, albedo, specular — are traced once (:func:`gbuffer`) and shared by every light:
precompute what does not depend on the input vector. The G-buffer also holds the
per-pixel jitter of the area-light sample grid (the same for every light and every run)
and, in ``cache``, what is derived from it once for all lights: the structure-of-arrays
copies the shading loops vectorise over, and the shadow lattice's cells
(:mod:`._lattice`).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from ..._numba import RENDER
from ._embree import embree_scene
from ._parallel import each_span, pool, spans, unoccluded

__all__ = ["Tracer", "GBuffer", "gbuffer", "pixel_jitter"]


class Tracer:
    """Embree scene over a triangle soup (:func:`._embree.embree_scene`: embreex's scenes,
    or 16-ray packets with ``packets=True``), queried directly.

    Coordinates are shifted to the scene's centre before the float32 conversion Embree
    needs, to keep precision. Counts every ray it traces in ``rays``.
    """

    #: rays per Embree call: a batch is cut into calls of this many over the pool
    RAYS_PER_CALL = 65536

    def __init__(self, vertices, faces, packets: bool | None = None):
        self.vertices = np.asarray(vertices, float)
        self.faces = np.asarray(faces, np.int32)
        self.origin = 0.5 * (self.vertices.min(0) + self.vertices.max(0))
        self.packets = packets
        self._scene = None
        self.rays = 0

    def __getstate__(self):
        d = dict(self.__dict__)
        d["_scene"] = None
        return d

    @property
    def scene(self):
        """The Embree scene, in the frame centred on ``origin`` (built on first use)."""
        if self._scene is None:
            self._scene = embree_scene(self.vertices - self.origin, self.faces, self.packets)
        return self._scene

    def _chunks(self, n):
        return spans(n, max(1, min(64, -(-n // self.RAYS_PER_CALL))))

    def _rays(self, origins, dirs):
        o = np.asarray(origins)
        if o.ndim == 2 and o.strides[0] == 0:               # one origin for all (a camera's rays)
            o = np.broadcast_to((o[0] - self.origin).astype(np.float32), o.shape)
        else:
            o = (o - self.origin).astype(np.float32)
        return o, np.ascontiguousarray(dirs, np.float32)

    def occluded(self, origins, dirs, dists) -> np.ndarray:
        """Boolean ``(n,)``: is anything hit between each origin and origin + dist·dir?"""
        o, d = self._rays(origins, dirs)
        t = np.ascontiguousarray(dists, np.float32)
        out = np.zeros(len(o), bool)
        scene = self.scene

        def job(ab):
            a, b = ab
            out[a:b] = unoccluded(scene, o[a:b], d[a:b], t[a:b]) == 0

        list(pool().map(job, self._chunks(len(o))))
        self.rays += len(o)
        return out

    def intersect(self, origins, dirs) -> tuple[np.ndarray, np.ndarray]:
        """First hits: triangle index ``(n,)`` (−1 = miss) and distance ``(n,)`` (inf = miss)."""
        o, d = self._rays(origins, dirs)
        prim, tfar = np.full(len(o), -1, np.int64), np.full(len(o), np.inf)
        scene = self.scene

        def job(ab):
            a, b = ab
            prim[a:b], tfar[a:b] = scene.intersect(o[a:b], d[a:b])

        list(pool().map(job, self._chunks(len(o))))
        self.rays += len(o)
        return prim, tfar


@dataclass
class GBuffer:
    """Primary hits of one resolution, ``n = width · height`` pixels row-major.

    ``P`` positions, ``N`` unit normals facing the camera, ``A`` albedo, ``Ks`` specular
    colour, ``sh`` shininess, ``V`` unit vectors to the eye, ``hit`` mask, ``jitter``
    per-pixel rotation of the area-light sample grid; ``eps`` the shadow-ray offset;
    ``part`` the scene part seen.
    """

    width: int
    height: int
    P: np.ndarray
    N: np.ndarray
    A: np.ndarray
    Ks: np.ndarray
    sh: np.ndarray
    V: np.ndarray
    hit: np.ndarray
    jitter: np.ndarray
    eps: float
    #: scene part seen by each pixel (−1 = miss): the shadow lattice interpolates only within a part
    part: np.ndarray
    #: arrays derived from the G-buffer once, for all lights: the structure-of-arrays copies and,
    #: per lattice stride, where each pixel sits on the lattice (:mod:`._lattice`)
    cache: dict = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        return self.width * self.height

    @property
    def soa(self) -> np.ndarray:
        """``(12, n)`` structure-of-arrays copy — rows Px Py Pz Nx Ny Nz jx jy Ar Ag Ab hit —
        for the shading loops that vectorise over pixels (:func:`gbuffer` writes it with
        the hits; made here for a G-buffer built or replaced otherwise)."""
        if "soa" not in self.cache:
            self.cache["soa"] = np.ascontiguousarray(np.vstack([self.P.T, self.N.T, self.jitter.T, self.A.T,
                                                                self.hit[None]]), float)
        return self.cache["soa"]

    @property
    def soa32(self) -> np.ndarray:
        """``(3, n)`` float32 normals for the area-light loop."""
        if "soa32" not in self.cache:
            self.cache["soa32"] = np.ascontiguousarray(self.N.T, np.float32)
        return self.cache["soa32"]


def gbuffer(tracer: Tracer, scene, camera, width: int, height: int, albedo_image=None,
            bias: float = 1e-4) -> GBuffer:
    """Trace the primary rays of a ``width × height`` image once.

    ``albedo_image`` (``(height, width, 3)``, linear) replaces the materials' albedo per
    pixel (the photograph of fig. 11 as the proxy's texture). ``bias``: shadow-ray offset
    as a fraction of the scene's diagonal.
    """
    o, d = camera.rays(width, height)
    prim, t = tracer.intersect(o, d)
    n = width * height
    P, N, A, Ks, V = (np.empty((n, 3)) for _ in range(5))
    sh, part = np.empty(n), np.empty(n, np.int32)
    soa, soa32 = np.empty((12, n)), np.empty((3, n), np.float32)
    jitter = pixel_jitter(n)
    faces = (scene.face_normals, scene.face_albedo(), scene.face_specular(), scene.face_shininess(), scene.face_part)
    out = (P, N, A, Ks, sh, part, V, soa, soa32)
    each_span(n, lambda a, b: _hits(a, b, o, d, prim, t, faces, jitter, out))
    hit = prim >= 0
    if albedo_image is not None:
        A = np.where(hit[:, None], np.asarray(albedo_image, float).reshape(-1, 3), 0.0)
        soa[8:11] = A.T
    return GBuffer(width, height, P, N, A, Ks, sh, V, hit, jitter, bias * scene.diagonal, part,
                   cache={"soa": soa, "soa32": soa32})


@functools.lru_cache(maxsize=8)
def pixel_jitter(n: int) -> np.ndarray:
    """Fixed per-pixel rotations in [0, 1)² (the same for every light and every run)."""
    j = np.random.default_rng(0x5EED).random((n, 2))
    j.flags.writeable = False
    return j


@nb.njit(**RENDER)
def _hits(a, b, o, d, prim, t, faces, jitter, out):
    """Pixels a..b of the G-buffer from the primary hits (triangle ``prim``, −1 miss, at
    distance ``t`` along the camera rays o + t·d), into ``out``: position, normal turned to
    face the camera, albedo, specular colour and shininess, scene part (−1 miss), the unit
    vector to the eye; and the structure-of-arrays copies the shading loops vectorise
    over — ``soa`` rows Px Py Pz Nx Ny Nz jx jy Ar Ag Ab hit, ``soa32`` the normals in
    float32. ``faces``: the scene's per-face normal, albedo, specular, shininess, part."""
    face_normal, face_albedo, face_specular, face_shininess, face_part = faces
    P, N, A, Ks, sh, part, V, soa, soa32 = out
    for i in range(a, b):
        f = prim[i]
        for c in range(3):
            V[i, c] = -d[i, c]
        if f < 0:
            for c in range(3):
                P[i, c], N[i, c], A[i, c], Ks[i, c] = o[i, c], face_normal[0, c], 0.0, face_specular[0, c]
            sh[i], part[i] = face_shininess[0], -1
        else:
            flip = face_normal[f, 0] * d[i, 0] + face_normal[f, 1] * d[i, 1] + face_normal[f, 2] * d[i, 2] > 0
            for c in range(3):
                P[i, c] = o[i, c] + t[i] * d[i, c]
                N[i, c] = -face_normal[f, c] if flip else face_normal[f, c]
                A[i, c] = face_albedo[f, c]
                Ks[i, c] = face_specular[f, c]
            sh[i], part[i] = face_shininess[f], face_part[f]
        for c in range(3):
            soa[c, i], soa[3 + c, i], soa[8 + c, i] = P[i, c], N[i, c], A[i, c]
            soa32[c, i] = N[i, c]
        soa[6, i], soa[7, i] = jitter[i, 0], jitter[i, 1]
        soa[11, i] = 1.0 if f >= 0 else 0.0
