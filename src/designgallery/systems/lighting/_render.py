"""Light images from the shared G-buffer: the renderer's drivers (Embree shadow rays, numba shading).

The camera is fixed for a gallery, so the primary hits are traced once per resolution
(:mod:`._gbuffer`) and shared by every light; a light's image is then only shadow rays
and shading (:func:`render_lights`):

1. *Visibility groups* (:func:`_groups`): what one shadow probe per pixel answers for. A
   point or spot light's shadows depend only on its position, so all shadow-casting
   point/spot lights of a batch at one position share a group: one shadow ray per pixel
   (candidates come position-major, H × T, so the T types of a position arrive
   together). An area light is a group of its own, with S rays per pixel to a stratified
   √S × √S grid of samples on its emitter, jittered within the strata by a fixed
   per-pixel offset, which turns banding into fine noise.
2. *Shadow lattice* (:mod:`._lattice`; full-size images, stride > 1, see
   :func:`._lattice.auto_stride`): shadows are first probed every ``stride`` pixels, and a
   pixel inside a lattice cell takes them from the cell's corners where they see its own
   surface and agree (an area light's fractions blended inside a penumbra). Thumbnails
   and output vectors use stride 1: every pixel traced.
3. *Tiles* over the thread pool (:mod:`._parallel`): per tile, the lattice's decisions,
   then the (pixel, group) pairs left undecided are probed as lattice points are
   (:mod:`._probe`: one ray for a point/spot group where one of its lights reaches the
   pixel, an area light's four corner samples, and its other samples only where those
   disagree), then every pixel is shaded (:mod:`._tiles`).
4. *Shading*: radiance = colour · v · Σ E · (albedo/π + Ks (s+8)/(8π) (N·H)^s), with
   unshadowed irradiance E = I · falloff(r) · cos θ · cone weight (· emitter cosine / S
   for area lights) and v its visible fraction (:mod:`._shading`). An area light's Σ E is
   its integral over the emitter by Gauss–Legendre rules (:mod:`._emitter`), the
   samples' visible fraction still weighing it. Radiance is linear.

Invariants: the images do not depend on how lights are batched, grouped or chunked
(``share=False`` gives every light its own rays: the same images, more rays); hard
shadows come out as tracing every pixel does, except a shadow thinner than a lattice
cell; light classes, falloffs and visibility states are the codes of :mod:`._constants`.
:func:`render_from_scratch` re-traces the primary rays for each light and renders it
with the same algorithm — the benchmark's baseline, and a second method the tests check
the sharing against. Measurements behind the tile and chunk sizes:
``docs/systems/lighting-renderer-notes.md``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._constants import AREA, FALLOFF, LIGHT_CLASS, TRACE
from ._gbuffer import GBuffer, Tracer, gbuffer
from ._lattice import auto_stride, classify, lattice_state
from ._parallel import pool, spans, threads
from ._probe import probe_chunk, undecided
from ._tiles import shade_tile

__all__ = ["LightArrays", "light_arrays", "LightConstants", "light_constants", "render_lights", "render_chunked",
           "render_from_scratch", "plan_chunks", "downsample", "LIGHTS_PER_CHUNK", "TILE"]


@dataclass
class LightArrays:
    """A batch of m lights as flat arrays for the kernels (see :func:`light_arrays`)."""

    pos: np.ndarray       # (m, 3)
    dir: np.ndarray       # (m, 3) unit aim direction
    cls: np.ndarray       # (m,) light class: POINT, SPOT, AREA (:mod:`._constants`)
    shadows: np.ndarray   # (m,) bool
    falloff: np.ndarray   # (m,) falloff law: FALLOFF_NONE, _LINEAR, _QUADRATIC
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
    cls = np.array([LIGHT_CLASS[t.kind] for t in T], np.int64)
    samples = np.array([(t.samples_full if full else t.samples) if t.kind == "area" else 1 for t in T], np.int64)
    return LightArrays(
        pos, d, cls, np.array([t.shadows for t in T], bool), np.array([FALLOFF[t.falloff] for t in T], np.int64),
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

class LightConstants(NamedTuple):
    """The kernels' per-light arrays (passed whole; the kernels read the fields by name):
    position, unit aim, class, falloff law, cone cos, the inverse of a spot's penumbra
    range in cos (0 for a hard edge), samples a side q of an area grid, its axes scaled
    to one stratum (U, Vq), the gain (intensity, shared among an area light's samples) and
    the emitter's size."""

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
    size: np.ndarray


def light_constants(L: LightArrays) -> LightConstants:
    """The per-light constants of the kernels (:class:`LightConstants`) of a batch."""
    area = L.cls == AREA
    q = np.where(area, np.rint(np.sqrt(L.samples)), 1).astype(np.int64)
    bu, bv = _bases(L.dir)
    step = (L.size / q)[:, None]
    gain = np.where(area, L.intensity / L.samples, L.intensity)
    rng = L.cos_inner - L.cos_outer
    inv_rng = np.where(rng > 1e-12, 1.0 / np.where(rng > 1e-12, rng, 1.0), 0.0)
    return LightConstants(L.pos, L.dir, L.cls, L.falloff, L.cos_outer, inv_rng, q, bu * step, bv * step, gain,
                          L.size)


def _groups(L: LightArrays, share: bool = True):
    """Visibility groups: what one shadow probe per pixel answers for — the point and spot
    lights at one position (when ``share``; else each its own), or one area light.
    Returns ``group_of (m,)`` (−1 unshadowed) and per group its first light and whether it
    is an area light."""
    group_of = np.full(L.m, -1, np.int64)
    group_light, by_pos = [], {}
    for j in np.flatnonzero(L.shadows):
        key = L.pos[j].tobytes() if share and L.cls[j] != AREA else ("light", j)
        if key not in by_pos:
            by_pos[key] = len(group_light)
            group_light.append(j)
        group_of[j] = by_pos[key]
    group_light = np.array(group_light, np.int64)
    return group_of, group_light, L.cls[group_light] == AREA


#: pixels a tile (twice as many without area lights, whose pixels cost a quarter as much)
TILE = 16384


def render_lights(tracer: Tracer, G: GBuffer, L: LightArrays, r0: float, share: bool = True,
                  adaptive: bool = True, stride: int | None = None) -> np.ndarray:
    """Linear radiance images ``(m, height, width, 3)`` float32 of a batch of lights.

    With ``stride`` > 1 (default :func:`._lattice.auto_stride`) shadows are first probed
    on a coarse lattice and taken from it wherever it decides them. Pixels are then
    processed in tiles over the thread pool; per tile: the lattice's decisions, then the
    (pixel, group) pairs left over are probed — one ray for a point/spot group, an area
    light's four corner samples and, where those disagree (always, unless ``adaptive``),
    the others — and every pixel is shaded with its visible fractions. ``share=False``
    gives every light its own shadow rays: the same images, more rays.
    """
    group_of, group_light, group_area = _groups(L, share)
    K = light_constants(L)
    r0 = float(r0)
    origin = tracer.origin.astype(np.float64)
    stride = auto_stride(G.width) if stride is None else int(stride)
    levels = lattice_state(tracer, G, K, r0, group_light, group_area, stride, G.eps, origin)
    img = np.empty((L.m, G.n, 3), np.float32)          # every value is written by shade_tile
    scene = tracer.scene
    counts = []

    def tile(ab):
        a, b = ab
        vis = np.full((b - a, len(group_light)), TRACE, np.float32)
        for level in levels:
            classify(a, vis, level, group_area, G.P, G.N, K, group_light)
        pc, pg = undecided(a, vis, G.hit, G.P, G.N, K, r0, group_of)
        if len(pc):
            state, n = probe_chunk(scene, G, K, r0, group_light, pc, pg, G.eps, origin, adaptive)
            vis[pc - a, pg] = np.maximum(state, 0.0)           # UNREACHED: nothing to shade
            counts.append(n)
        shade_tile(a, vis, G.soa, G.soa32, G.Ks, G.sh, G.V, G.hit, K, L.colour, r0, group_of, img)

    # at least two tiles per thread, so that small images (thumbnails) use every core too
    size = TILE if group_area.any() else 2 * TILE
    list(pool().map(tile, spans(G.n, max(2 * threads(), -(-G.n // size)))))
    tracer.rays += int(sum(counts))
    return img.reshape(L.m, G.height, G.width, 3)


#: lights rendered together at full size (the media): a chunk's own costs — the lattice's
#: set-up, the tiles, the pool's hand-offs — are shared by more lights
LIGHTS_PER_CHUNK = 16


def plan_chunks(pos, cls, size: int = LIGHTS_PER_CHUNK) -> list[np.ndarray]:
    """The media's chunks: groups of at most ``size`` lights (indices into positions
    ``(m, 3)``, classes ``(m,)``) to render together, each of one class, by position —
    only area lights need the lattice's fine level, and point/spot lights at one position
    share their shadow rays — with the classes' chunks interleaved evenly, so that
    progress (and its ETA) advances at a steady rate."""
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
    return LightArrays(**{f: getattr(L, f)[idx] for f in L.__dataclass_fields__})


def render_chunked(tracer, G, L: LightArrays, r0, max_samples: int = 16 * LIGHTS_PER_CHUNK, share: bool = True,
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
