"""Ray-cast light images from a shared G-buffer (Embree shadow rays + numba shading).

The camera is fixed for a gallery, so for each resolution the primary hits — position,
normal, albedo, specular — are traced once (:func:`gbuffer`) and shared by every light
(the "precompute what does not depend on the input vector" of DESIGN.md). A light's image
is then only shadow rays and shading (:func:`render_lights`):

1. *Visibility groups.* A point or spot light's shadows depend only on its position, so all
   shadow-casting point/spot lights of a batch at the same position share one group: one
   shadow ray per pixel. (Candidates come position-major, H × T, so the T types of a
   position arrive together.) An area light is a group of its own, with S rays per pixel;
   its sample points are a stratified √S × √S grid on the square emitter, jittered within
   the strata by a fixed per-pixel offset, which turns banding into fine noise (soft
   shadows).
2. *Shadow lattice* (:mod:`._lattice`; full-size images, ``stride`` > 1, see :func:`auto_stride`). Even after
   sharing the primary hits, shadow rays were most of a light's cost (at 512 × 400 about
   460 k per light against 205 k primary rays), so shadows are first probed every
   ``stride`` pixels: one ray per point/spot position, an area light's four corner
   samples, and all its samples where those disagree. A pixel inside a lattice cell then
   takes its shadows from the cell's corners when they see the pixel's own surface (same
   scene part, normal and tangent plane close; cached per G-buffer) and agree — for an
   area light, the blend of their visible fractions (Σ visible E / Σ E) where they differ
   little (a penumbra wide compared with a cell). An area light's cells that cannot be
   blended — most often those holding a penumbra's edge — are refined by a fine level at
   half the stride, which blends edge cells too. Everything else is traced per pixel as
   without the lattice. Hard shadows come out as tracing every pixel does, except a
   shadow thinner than a cell, which can fall between probes; area lights trade the
   per-pixel sampling noise for a smoother, slightly blotchy one of the same size
   (``tests/systems/lighting/test_lighting_render.py`` checks both against tracing every pixel and a
   144-sample reference). Thumbnails and output vectors use stride 1: every pixel traced.
3. Pixels are processed in tiles over a thread pool (the numba kernels are ``nogil`` and
   Embree, queried 16 rays at a time (:mod:`._embree`), releases the GIL). The (pixel,
   group) pairs the lattice left undecided — at stride 1 all of them — are probed as the
   lattice points are: one ray for a point/spot group where one of its lights reaches the
   pixel (it faces the light, inside a spot's cone), an area light's four corner samples,
   and its other samples only where those disagree (adaptive area shadows: the penumbra).
4. Every pixel is then shaded straight into the image, light by light over the tile's
   pixels, branch-free on a structure-of-arrays copy of the G-buffer (the loop
   vectorises; an area light's in float32): radiance = colour · v · Σ E · (albedo/π +
   Ks (s+8)/(8π) (N·H)^s), with unshadowed irradiance E = I · falloff(r) · cos θ · cone
   weight (· emitter cosine / S for area lights) and v its visible fraction. An area
   light's Σ E is its integral over the emitter by Gauss–Legendre rules (:mod:`._emitter`:
   four nodes where the integrand is smooth, finer near the emitter or across the
   horizon), more accurate than, and a quarter the cost of, summing its jittered samples;
   the samples' visible fraction still weighs it. A glossy pixel's highlight is integrated
   over the same nodes, weighted by the same fraction. Radiance is linear.

:func:`render_from_scratch` re-traces the primary rays for one light, then renders it with
the same algorithm — the baseline the benchmark compares against, and the second method the
tests check the sharing with.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ._embree import embree_scene
from ._kernels import _hits, _tile_direct, _undecided
from ._lattice import _classify, auto_stride, lattice_state, probe_chunk
from ._pool import each_span, occluded, pool, spans, threads

__all__ = ["Tracer", "GBuffer", "gbuffer", "LightArrays", "render_lights", "render_from_scratch",
           "render_chunks", "downsample", "CHUNK"]

CLS = {"point": 0, "spot": 1, "area": 2}
FALL = {"none": 0, "linear": 1, "quadratic": 2}
class Tracer:
    """Embree scene over a triangle soup (:func:`._embree.embree_scene`: embreex's scenes,
    or 16-ray packets with ``packets=True``), queried directly.

    Coordinates are shifted to the scene's centre before the float32 conversion Embree
    needs, to keep precision. Counts every ray it traces in ``rays``.
    """

    CHUNK = 65536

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
        return spans(n, max(1, min(64, -(-n // self.CHUNK))))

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
            out[a:b] = occluded(scene, o[a:b], d[a:b], t[a:b]) == 0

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
    args = (o, d, prim, t, scene.face_normals, scene.face_albedo(), scene.face_specular(), scene.face_shininess(),
            scene.face_part, jitter, P, N, A, Ks, sh, part, V, soa, soa32)
    each_span(n, lambda a, b: _hits(a, b, *args))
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

class _Constants(NamedTuple):
    """The kernels' per-light arguments, in their order (passed as ``*K``)."""

    pos: np.ndarray
    dir: np.ndarray
    cls: np.ndarray
    falloff: np.ndarray
    cos_outer: np.ndarray
    inv_rng: np.ndarray
    q: np.ndarray
    U: np.ndarray
    Vq: np.ndarray
    gain: np.ndarray


def _constants(L: LightArrays) -> _Constants:
    """Per-light constants of the kernels: grid side q, the area grid's axes scaled to one
    stratum (U, V), the gain (intensity, shared among an area light's samples) and the
    inverse of a spot's penumbra range in cos (0 for a hard edge)."""
    q = np.where(L.cls == 2, np.rint(np.sqrt(L.samples)), 1).astype(np.int64)
    bu, bv = _bases(L.dir)
    step = (L.size / q)[:, None]
    gain = np.where(L.cls == 2, L.intensity / L.samples, L.intensity)
    rng = L.cos_inner - L.cos_outer
    inv_rng = np.where(rng > 1e-12, 1.0 / np.where(rng > 1e-12, rng, 1.0), 0.0)
    return _Constants(L.pos, L.dir, L.cls, L.falloff, L.cos_outer, inv_rng, q, bu * step, bv * step, gain)


def _groups(L: LightArrays, share: bool = True):
    """Visibility groups: what one shadow probe per pixel answers for — the point and spot
    lights at one position (when ``share``; else each its own), or one area light.
    Returns ``group_of (m,)`` (−1 unshadowed) and per group its first light and whether it
    is an area light."""
    group_of = np.full(L.m, -1, np.int64)
    group_light, by_pos = [], {}
    for j in np.flatnonzero(L.shadows):
        key = L.pos[j].tobytes() if share and L.cls[j] != 2 else ("light", j)
        if key not in by_pos:
            by_pos[key] = len(group_light)
            group_light.append(j)
        group_of[j] = by_pos[key]
    group_light = np.array(group_light, np.int64)
    return group_of, group_light, L.cls[group_light] == 2


TILE = 16384


def render_lights(tracer: Tracer, G: GBuffer, L: LightArrays, r0: float, share: bool = True,
                  adaptive: bool = True, stride: int | None = None) -> np.ndarray:
    """Linear radiance images ``(m, height, width, 3)`` float32 of a batch of lights.

    With ``stride`` > 1 (default :func:`auto_stride`) shadows are first probed on a coarse
    lattice and taken from it wherever it decides them (see the module docstring). Pixels
    are then processed in tiles over the thread pool (numba kernels and Embree both
    release the GIL); per tile: the lattice's decisions, then the (pixel, group) pairs
    left over are probed as lattice points are — one ray for a point/spot group, an area
    light's four corner samples and, where those disagree (always, unless ``adaptive``),
    the others — and every pixel is shaded with its visible fractions. ``share=False``
    gives every light its own shadow rays: the same images, more rays.
    """
    group_of, group_light, group_area = _groups(L, share)
    K = _constants(L)
    origin = tracer.origin.astype(np.float64)
    stride = auto_stride(G.width) if stride is None else int(stride)
    levels = lattice_state(tracer, G, K, float(r0), group_light, group_area, stride, G.eps, origin)
    img = np.empty((L.m, G.n, 3), np.float32)          # every value is written by _tile_direct
    scene = tracer.scene
    counts = []

    def tile(ab):
        a, b = ab
        vis = np.full((b - a, len(group_light)), -1.0, np.float32)
        for level in levels:
            _classify(a, vis, *level, group_area, G.P, G.N, L.pos, L.dir, L.size, group_light)
        pc, pg = _undecided(a, vis, G.hit, G.P, G.N, *K, float(r0), group_of)
        if len(pc):
            state, n = probe_chunk(scene, G, K, float(r0), group_light, pc, pg, G.eps, origin, adaptive)
            vis[pc - a, pg] = np.maximum(state, 0.0)           # −1: no sample contributes
            counts.append(n)
        _tile_direct(a, vis, G.soa, G.soa32, G.Ks, G.sh, G.V, G.hit, *K, L.colour, float(r0),
                     group_of, img)

    # at least two tiles per thread, so that small images (thumbnails) use every core too;
    # without area lights a tile's pixels cost a quarter as much, and twice the pixels per
    # tile then make up for the tiles' own cost (at 512 x 400, in chunks of 16 lights:
    # 16,384 pixels a tile took 4 % less wall time than 8,192 or 32,768 for area lights;
    # point lights 12 % less with 32,768 than with 8,192)
    size = TILE if group_area.any() else 2 * TILE
    list(pool().map(tile, spans(G.n, max(2 * threads(), -(-G.n // size)))))
    tracer.rays += int(sum(counts))
    return img.reshape(L.m, G.height, G.width, 3)


#: lights rendered together at full size (the media): a chunk's own costs — the lattice's
#: set-up, the tiles, the pool's hand-offs — are shared by more lights; 16 area lights a
#: chunk took 5 % less wall time than 8 at 512 × 400 (A/B, eight alternations)
CHUNK = 16


def render_chunks(pos, cls, size: int = CHUNK) -> list[np.ndarray]:
    """Chunks of at most ``size`` lights (indices into positions ``(m, 3)``, classes
    ``(m,)``) to render together: each of one class, by position — only area lights need
    the lattice's fine level, and point/spot lights at one position share their shadow
    rays — with the classes' chunks interleaved evenly, so that progress (and its ETA)
    advances at a steady rate."""
    pos, cls = np.asarray(pos, float), np.asarray(cls)
    chunks, keys = [], []
    for c in np.unique(cls):
        idx = np.flatnonzero(cls == c)
        idx = idx[np.lexsort((pos[idx, 2], pos[idx, 1], pos[idx, 0]))]
        n = -(-len(idx) // size)
        for k in range(n):
            chunks.append(idx[k * size:(k + 1) * size])
            keys.append((k + 0.5) / n)
    return [chunks[i] for i in np.argsort(keys, kind="stable")]


def _take(L: LightArrays, idx) -> LightArrays:
    return LightArrays(*(getattr(L, f)[idx] for f in L.__dataclass_fields__))


def render_chunked(tracer, G, L: LightArrays, r0, max_samples: int = 16 * CHUNK, share: bool = True,
                   stride: int | None = None):
    """:func:`render_lights` in chunks of lights of at most ``max_samples`` light-samples
    (bounds the per-tile buffers)."""
    cost = L.samples
    out, start, acc = [], 0, 0
    for j in range(L.m):
        if acc + cost[j] > max_samples and j > start:
            out.append(render_lights(tracer, G, _take(L, np.arange(start, j)), r0, share, stride=stride))
            start, acc = j, 0
        acc += cost[j]
    out.append(render_lights(tracer, G, _take(L, np.arange(start, L.m)), r0, share, stride=stride))
    return out[0] if len(out) == 1 else np.concatenate(out)


def render_from_scratch(tracer, scene, camera, width, height, L: LightArrays, r0, albedo_image=None, bias=1e-4,
                        stride: int | None = None):
    """Baseline: re-trace the primary rays for each light, then shade it alone (the same
    shadow algorithm, so the same image)."""
    out = []
    for j in range(L.m):
        G = gbuffer(tracer, scene, camera, width, height, albedo_image, bias)
        out.append(render_lights(tracer, G, _take(L, [j]), r0, share=False, stride=stride))
    return np.concatenate(out)


def downsample(img: np.ndarray, factor: int) -> np.ndarray:
    """Box-filter ``(..., h, w, c)`` by an integer factor (h, w divisible by it)."""
    if factor == 1:
        return img
    *lead, h, w, c = img.shape
    return img.reshape(*lead, h // factor, factor, w // factor, factor, c).mean(axis=(-4, -2))
