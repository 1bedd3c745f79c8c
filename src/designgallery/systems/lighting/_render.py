"""Ray-cast light images from a shared G-buffer (Embree shadow rays + numba shading).

The camera is fixed for a gallery, so for each resolution the primary hits — position,
normal, albedo, specular — are traced once (:func:`gbuffer`) and shared by every light
(the "precompute what does not depend on the input vector" of DESIGN.md). A light's image
is then only shadow rays and shading (:func:`render_lights`):

1. *Visibility units.* A point or spot light's shadows depend only on its position, so all
   shadow-casting point/spot lights of a batch at the same position share one unit: one
   shadow ray per pixel. (Candidates come position-major, H × T, so the T types of a
   position arrive together.) An area light of S samples has S units; its sample points
   are a stratified √S × √S grid on the square emitter, jittered within the strata by a
   fixed per-pixel offset, which turns banding into fine noise (soft shadows).
2. Pixels are processed in tiles over a thread pool (the numba kernels are ``nogil`` and
   Embree releases the GIL). Pass 1 computes the unshadowed terms of every (pixel,
   light-sample) and makes a shadow ray only where the contribution is positive (the
   surface faces the emitter, inside a spot's cone), one per (pixel, unit); Embree
   answers ``OCCLUDED`` queries. Pass 2 (adaptive area shadows) traces an area light's
   other samples only where its four corner samples disagree — the penumbra.
3. The visible terms are summed: radiance = colour · Σ E · (albedo/π + Ks (s+8)/(8π)
   (N·H)^s), with irradiance E = I · falloff(r) · cos θ · cone weight (· emitter cosine / S
   for area lights). Radiance is linear.

:func:`render_from_scratch` re-traces the primary rays for one light — the baseline the
benchmark compares against, and the second method the tests check the sharing with.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ._kernels import _tile_combine, _tile_pass1, _tile_pass2

__all__ = ["Tracer", "GBuffer", "gbuffer", "LightArrays", "render_lights", "render_from_scratch",
           "downsample"]

CLS = {"point": 0, "spot": 1, "area": 2}
FALL = {"none": 0, "linear": 1, "quadratic": 2}
_POOL: ThreadPoolExecutor | None = None


def _threads() -> int:
    return max(1, int(os.environ.get("DESIGNGALLERY_RAY_THREADS", min(2, os.cpu_count() or 1))))


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(_threads(), thread_name_prefix="dg-rays")
    return _POOL


class Tracer:
    """Embree (``embreex``) scene over a triangle soup, queried directly.

    Coordinates are shifted to the scene's centre before the float32 conversion Embree
    needs, to keep precision. Counts every ray it traces in ``rays``.
    """

    CHUNK = 65536

    def __init__(self, vertices, faces):
        self.vertices = np.asarray(vertices, float)
        self.faces = np.asarray(faces, np.int32)
        self.origin = 0.5 * (self.vertices.min(0) + self.vertices.max(0))
        self._scene = None
        self.rays = 0

    def __getstate__(self):
        d = dict(self.__dict__)
        d["_scene"] = None
        return d

    @property
    def scene(self):
        if self._scene is None:
            try:
                from embreex import mesh_construction, rtcore_scene
            except ImportError:  # pragma: no cover
                raise ImportError("the lighting renderer needs embreex: pip install 'designgallery[lighting]'") from None
            s = rtcore_scene.EmbreeScene()
            mesh_construction.TriangleMesh(scene=s, vertices=(self.vertices - self.origin).astype(np.float32),
                                           indices=self.faces)
            self._scene = s
        return self._scene

    def _chunks(self, n):
        k = max(1, min(64, -(-n // self.CHUNK)))
        bounds = np.linspace(0, n, k + 1).astype(int)
        return list(zip(bounds[:-1], bounds[1:]))

    def occluded(self, origins, dirs, dists) -> np.ndarray:
        """Boolean ``(n,)``: is anything hit between each origin and origin + dist·dir?"""
        n = len(origins)
        out = np.zeros(n, bool)
        if n == 0:
            return out
        o = (np.asarray(origins) - self.origin).astype(np.float32)
        d = np.asarray(dirs, np.float32)
        t = np.asarray(dists, np.float32)
        scene = self.scene

        def job(ab):
            a, b = ab
            out[a:b] = scene.run(o[a:b], d[a:b], dists=t[a:b], query="OCCLUDED") == 0

        list(_pool().map(job, self._chunks(n)))
        self.rays += n
        return out

    def intersect(self, origins, dirs) -> tuple[np.ndarray, np.ndarray]:
        """First hits: triangle index ``(n,)`` (−1 = miss) and distance ``(n,)``."""
        n = len(origins)
        prim = np.full(n, -1, np.int64)
        tfar = np.full(n, np.inf)
        o = (np.asarray(origins) - self.origin).astype(np.float32)
        d = np.asarray(dirs, np.float32)
        scene = self.scene

        def job(ab):
            a, b = ab
            r = scene.run(o[a:b], d[a:b], output=1)
            prim[a:b] = r["primID"]
            tfar[a:b] = r["tfar"]

        list(_pool().map(job, self._chunks(n)))
        self.rays += n
        return prim, tfar


@dataclass
class GBuffer:
    """Primary hits of one resolution, ``n = width · height`` pixels row-major.

    ``P`` positions, ``N`` unit normals facing the camera, ``A`` albedo, ``Ks`` specular
    colour, ``sh`` shininess, ``V`` unit vectors to the eye, ``hit`` mask, ``jitter``
    per-pixel rotation of the area-light sample grid; ``eps`` the shadow-ray offset.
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

    @property
    def n(self) -> int:
        return self.width * self.height


def gbuffer(tracer: Tracer, scene, camera, width: int, height: int, albedo_image=None,
            bias: float = 1e-4) -> GBuffer:
    """Trace the primary rays of a ``width × height`` image once.

    ``albedo_image`` (``(height, width, 3)``, linear) replaces the materials' albedo per
    pixel (the photograph of fig. 11 as the proxy's texture). ``bias``: shadow-ray offset
    as a fraction of the scene's diagonal.
    """
    o, d = camera.rays(width, height)
    prim, t = tracer.intersect(o, d)
    hit = prim >= 0
    f = np.where(hit, prim, 0)
    P = o + np.where(hit, t, 0)[:, None] * d
    N = scene.face_normals[f]
    N = np.where((np.einsum("ij,ij->i", N, d) > 0)[:, None], -N, N)
    A = scene.face_albedo()[f]
    if albedo_image is not None:
        A = np.asarray(albedo_image, float).reshape(-1, 3)
    A = np.where(hit[:, None], A, 0.0)
    return GBuffer(width, height, P, N, A, scene.face_specular()[f], scene.face_shininess()[f], -d, hit,
                   pixel_jitter(width * height), bias * scene.diagonal)


def pixel_jitter(n: int) -> np.ndarray:
    """Fixed per-pixel rotations in [0, 1)² (the same for every light and every run)."""
    return np.random.default_rng(0x5EED).random((n, 2))


@dataclass
class LightArrays:
    """A batch of m lights as flat arrays for the kernels (see :func:`light_arrays`)."""

    pos: np.ndarray       # (m, 3)
    dir: np.ndarray       # (m, 3) unit aim direction
    cls: np.ndarray       # (m,) 0 point, 1 spot, 2 area
    shadows: np.ndarray   # (m,) bool
    falloff: np.ndarray   # (m,) 0 none, 1 linear, 2 quadratic
    cos_outer: np.ndarray
    cos_inner: np.ndarray
    size: np.ndarray
    intensity: np.ndarray
    colour: np.ndarray    # (m, 3)
    samples: np.ndarray   # (m,) emitter samples (1 unless area)

    @property
    def m(self) -> int:
        return len(self.pos)


def light_arrays(X, types, *, full: bool = False) -> LightArrays:
    """Input vectors ``(m, 7)`` ``[px, py, pz, ax, ay, az, type]`` → :class:`LightArrays`."""
    X = np.asarray(X, float)
    ti = X[:, 6].astype(int)
    T = [types[i] for i in ti]
    pos = X[:, :3].copy()
    d = X[:, 3:6] - pos
    nd = np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(nd > 1e-12, d / np.maximum(nd, 1e-300), np.array([0.0, -1.0, 0.0]))
    cls = np.array([CLS[t.kind] for t in T], np.int64)
    samples = np.array([(t.samples_full if full else t.samples) if t.kind == "area" else 1 for t in T], np.int64)
    return LightArrays(
        pos, d, cls, np.array([t.shadows for t in T], bool), np.array([FALL[t.falloff] for t in T], np.int64),
        np.cos(np.array([t.outer for t in T])), np.cos(np.array([t.inner for t in T])),
        np.array([t.size for t in T], float), np.array([t.intensity for t in T], float),
        np.array([t.colour for t in T], float).reshape(-1, 3), samples)


def _bases(dirs):
    """Orthonormal (u, v) ⟂ each aim direction: the area emitter's square axes."""
    a = np.where((np.abs(dirs[:, 0]) < 0.9)[:, None], [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(dirs, a)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(dirs, u)


# -- drivers -----------------------------------------------------------------------------------

def _units(L: LightArrays, share: bool = True):
    """Assign visibility units.

    Returns ``ls0 (m,)`` (first light-sample of each light), ``ls_unit (n_ls,)`` (unit of
    each light-sample, −1 = unshadowed) and per unit its light and sample index. Point and
    spot lights at one position share a unit when ``share``; area lights have a unit per
    sample.
    """
    ls0 = np.concatenate([[0], np.cumsum(L.samples)[:-1]]).astype(np.int64)
    ls_unit = np.full(int(L.samples.sum()), -1, np.int64)
    unit_light, unit_sample, by_pos = [], [], {}
    for j in np.flatnonzero(L.shadows):
        if L.cls[j] == 2:
            ls_unit[ls0[j]:ls0[j] + L.samples[j]] = np.arange(L.samples[j]) + len(unit_light)
            unit_light.extend([j] * int(L.samples[j]))
            unit_sample.extend(range(int(L.samples[j])))
        else:
            key = L.pos[j].tobytes() if share else j
            if key not in by_pos:
                by_pos[key] = len(unit_light)
                unit_light.append(j)
                unit_sample.append(-1)
            ls_unit[ls0[j]] = by_pos[key]
    return ls0, ls_unit, np.array(unit_light, np.int64), np.array(unit_sample, np.int64)


def _deferred(L: LightArrays, ls0, adaptive: bool) -> np.ndarray:
    """Light-samples left to pass 2: all but the four corner strata of area lights with
    ≥ 9 samples (when ``adaptive``)."""
    d = np.zeros(int(L.samples.sum()), bool)
    if adaptive:
        for j in np.flatnonzero((L.cls == 2) & (L.samples >= 9)):
            q = int(round(np.sqrt(L.samples[j])))
            d[ls0[j]:ls0[j] + L.samples[j]] = True
            for k in (0, q - 1, q * (q - 1), q * q - 1):
                d[ls0[j] + k] = False
    return d


TILE = 2048


def render_lights(tracer: Tracer, G: GBuffer, L: LightArrays, r0: float, share: bool = True,
                  adaptive: bool = True) -> np.ndarray:
    """Linear radiance images ``(m, height, width, 3)`` float32 of a batch of lights.

    Pixels are processed in tiles over the thread pool (numba kernels and Embree both
    release the GIL); per tile: pass 1 computes the unshadowed terms and traces one
    shadow ray per needed (pixel, visibility unit); pass 2 (``adaptive``) traces an area
    light's remaining samples only where its four corner samples disagree (the penumbra);
    then the visible terms are summed. ``share=False`` gives every light its own shadow
    rays: the same images, more rays.
    """
    ls0, ls_unit, unit_light, unit_sample = _units(L, share)
    bu, bv = _bases(L.dir)
    deferred = _deferred(L, ls0, adaptive)
    n_units = len(unit_light)
    img = np.zeros((L.m, G.n, 3), np.float32)
    scene = tracer.scene
    origin = tracer.origin.astype(np.float64)
    counts = []

    def tile(ab):
        a, b = ab
        E, S, ray_of, O, D, T = _tile_pass1(a, b, G.P, G.N, G.Ks, G.sh, G.V, G.hit, G.jitter, L.pos, L.dir, L.cls,
                                            L.falloff, L.cos_outer, L.cos_inner, L.size, L.intensity, L.samples,
                                            float(r0), bu, bv, ls0, ls_unit, deferred, n_units, G.eps, origin)
        occ = scene.run(O, D, dists=T, query="OCCLUDED") if len(O) else np.zeros(0, np.int32)
        n = len(O)
        if deferred.any():
            O2, D2, T2 = _tile_pass2(a, b, G.P, G.N, G.jitter, L.pos, L.cls, L.size, L.samples, bu, bv, ls0,
                                     deferred, ray_of, occ, len(occ), G.eps, origin)
            if len(O2):
                occ = np.concatenate([occ, scene.run(O2, D2, dists=T2, query="OCCLUDED")])
                n += len(O2)
        _tile_combine(a, E, S, G.A, G.Ks, L.colour, L.samples, ls0, ray_of, np.asarray(occ, np.int32), img)
        counts.append(n)

    bounds = list(range(0, G.n, TILE)) + [G.n]
    list(_pool().map(tile, zip(bounds[:-1], bounds[1:])))
    tracer.rays += int(sum(counts))
    return img.reshape(L.m, G.height, G.width, 3)


def _take(L: LightArrays, idx) -> LightArrays:
    return LightArrays(*(getattr(L, f)[idx] for f in L.__dataclass_fields__))


def render_chunked(tracer, G, L: LightArrays, r0, max_samples: int = 128, share: bool = True):
    """:func:`render_lights` in chunks of lights of at most ``max_samples`` light-samples
    (bounds the per-tile buffers)."""
    cost = L.samples
    out, start, acc = [], 0, 0
    for j in range(L.m):
        if acc + cost[j] > max_samples and j > start:
            out.append(render_lights(tracer, G, _take(L, np.arange(start, j)), r0, share))
            start, acc = j, 0
        acc += cost[j]
    out.append(render_lights(tracer, G, _take(L, np.arange(start, L.m)), r0, share))
    return np.concatenate(out)


def render_from_scratch(tracer, scene, camera, width, height, L: LightArrays, r0, albedo_image=None, bias=1e-4):
    """Baseline: re-trace the primary rays for each light, then shade it alone."""
    out = []
    for j in range(L.m):
        G = gbuffer(tracer, scene, camera, width, height, albedo_image, bias)
        out.append(render_lights(tracer, G, _take(L, [j]), r0, share=False))
    return np.concatenate(out)


def downsample(img: np.ndarray, factor: int) -> np.ndarray:
    """Box-filter ``(..., h, w, c)`` by an integer factor (h, w divisible by it)."""
    if factor == 1:
        return img
    *lead, h, w, c = img.shape
    return img.reshape(*lead, h // factor, factor, w // factor, factor, c).mean(axis=(-4, -2))
