"""Ray-cast light images from a shared G-buffer (Embree shadow rays + numba shading).

The camera is fixed for a gallery, so for each resolution the primary hits — position,
normal, albedo, specular — are traced once (:func:`gbuffer`) and shared by every light
(the "precompute what does not depend on the input vector" of DESIGN.md). A light's image
is then only shadow rays and shading (:func:`render_lights`):

1. *Visibility units.* A point or spot light's shadows depend only on its position, so all
   shadow-casting point/spot lights of a batch at the same position share one unit: one
   shadow ray per pixel. (Candidates come position-major, H × T, so the T types of a
   position arrive together.) An area light of S samples has S units; its sample points
   are a stratified √S × √S grid on the square emitter with a fixed per-pixel
   Cranley–Patterson rotation, which turns banding into fine noise (soft shadows).
2. Rays are made only where the unshadowed contribution is positive (the surface faces
   the emitter, inside a spot's cone), traced with Embree ``OCCLUDED`` queries in chunks
   over a thread pool (Embree releases the GIL).
3. A numba kernel shades: radiance = colour · E · (albedo/π + Ks (s+8)/(8π) (N·H)^s) with
   irradiance E = I · falloff(r) · cos θ · cone · visibility (per sample, weight 1/S, with the
   emitter's cosine for area lights). Radiance is linear.

:func:`render_from_scratch` re-traces the primary rays for one light — the baseline the
benchmark compares against, and the second method the tests check the sharing with.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba as nb
import numpy as np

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


def gbuffer(tracer: Tracer, scene, camera, width: int, height: int, albedo_image=None) -> GBuffer:
    """Trace the primary rays of a ``width × height`` image once.

    ``albedo_image`` (``(height, width, 3)``, linear) replaces the materials' albedo per
    pixel (the photograph of fig. 11 as the proxy's texture).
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
                   pixel_jitter(width * height), 1e-4 * scene.diagonal)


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


# -- kernels -----------------------------------------------------------------------------------

@nb.njit(cache=True)
def _emitter(j, k, px, pos, cls, size, samples, bu, bv, jitter):
    """Position (x, y, z) of sample k of light j as seen from pixel px."""
    if cls[j] != 2:
        return pos[j, 0], pos[j, 1], pos[j, 2]
    q = int(np.sqrt(samples[j]) + 0.5)
    a = ((k % q) + 0.5) / q + jitter[px, 0]
    b = ((k // q) + 0.5) / q + jitter[px, 1]
    a = (a - np.floor(a) - 0.5) * size[j]
    b = (b - np.floor(b) - 0.5) * size[j]
    return (pos[j, 0] + a * bu[j, 0] + b * bv[j, 0], pos[j, 1] + a * bu[j, 1] + b * bv[j, 1],
            pos[j, 2] + a * bu[j, 2] + b * bv[j, 2])


@nb.njit(cache=True)
def _irradiance(j, px, P, N, ex, ey, ez, dirs, cls, falloff, cos_outer, cos_inner, intensity, samples, r0):
    """Unshadowed irradiance at pixel px from emitter point e of light j; also the unit
    vector (wx, wy, wz) towards the emitter."""
    wx, wy, wz = ex - P[px, 0], ey - P[px, 1], ez - P[px, 2]
    r = np.sqrt(wx * wx + wy * wy + wz * wz)
    if r <= 0:
        return 0.0, 0.0, 0.0, 0.0
    wx, wy, wz = wx / r, wy / r, wz / r
    cos_s = N[px, 0] * wx + N[px, 1] * wy + N[px, 2] * wz
    if cos_s <= 0:
        return 0.0, wx, wy, wz
    f = 1.0
    if cls[j] != 0:
        cd = -(wx * dirs[j, 0] + wy * dirs[j, 1] + wz * dirs[j, 2])
        if cls[j] == 1:
            if cos_inner[j] - cos_outer[j] > 1e-12:
                t = (cd - cos_outer[j]) / (cos_inner[j] - cos_outer[j])
                t = min(max(t, 0.0), 1.0)
                f = t * t
            else:
                f = 1.0 if cd >= cos_outer[j] else 0.0
        else:
            f = max(cd, 0.0) / samples[j]
    if f <= 0:
        return 0.0, wx, wy, wz
    if falloff[j] == 1:
        f *= r0 / r
    elif falloff[j] == 2:
        f *= (r0 / r) ** 2
    return intensity[j] * f * cos_s, wx, wy, wz


@nb.njit(cache=True, parallel=True)
def _contrib(P, N, Ks, sh, V, hit, jitter, pos, dirs, cls, falloff, cos_outer, cos_inner, size, intensity, samples,
             r0, bu, bv, ls0, ls_unit, n_units):
    """Unshadowed diffuse irradiance E and specular term S per (pixel, light-sample), and
    need[px, u]: does visibility unit u matter at pixel px?"""
    n = P.shape[0]
    m = pos.shape[0]
    n_ls = ls_unit.shape[0]
    E = np.zeros((n, n_ls), np.float32)
    S = np.zeros((n, n_ls), np.float32)
    need = np.zeros((n, max(n_units, 1)), np.bool_)
    for px in nb.prange(n):
        if not hit[px]:
            continue
        spec = sh[px] > 0 and (Ks[px, 0] > 0 or Ks[px, 1] > 0 or Ks[px, 2] > 0)
        for j in range(m):
            for k in range(samples[j]):
                ex, ey, ez = _emitter(j, k, px, pos, cls, size, samples, bu, bv, jitter)
                e, wx, wy, wz = _irradiance(j, px, P, N, ex, ey, ez, dirs, cls, falloff, cos_outer, cos_inner,
                                            intensity, samples, r0)
                if e <= 0:
                    continue
                ls = ls0[j] + k
                E[px, ls] = e
                if ls_unit[ls] >= 0:
                    need[px, ls_unit[ls]] = True
                if spec:
                    hx, hy, hz = wx + V[px, 0], wy + V[px, 1], wz + V[px, 2]
                    hn = np.sqrt(hx * hx + hy * hy + hz * hz)
                    if hn > 0:
                        nh = max((N[px, 0] * hx + N[px, 1] * hy + N[px, 2] * hz) / hn, 0.0)
                        S[px, ls] = e * (sh[px] + 8.0) / (8.0 * np.pi) * nh ** sh[px]
    return E, S, need


@nb.njit(cache=True, parallel=True)
def _rays(pi, ui, unit_light, unit_sample, P, N, jitter, pos, cls, size, samples, bu, bv, eps):
    """Shadow rays (origin, unit direction, length) for the (pixel, unit) pairs."""
    k = ui.shape[0]
    O = np.empty((k, 3))
    D = np.empty((k, 3), np.float32)
    T = np.empty(k, np.float32)
    for i in nb.prange(k):
        j = unit_light[ui[i]]
        px = pi[i]
        ex, ey, ez = _emitter(j, max(unit_sample[ui[i]], 0), px, pos, cls, size, samples, bu, bv, jitter)
        ox, oy, oz = P[px, 0] + eps * N[px, 0], P[px, 1] + eps * N[px, 1], P[px, 2] + eps * N[px, 2]
        wx, wy, wz = ex - ox, ey - oy, ez - oz
        r = np.sqrt(wx * wx + wy * wy + wz * wz)
        O[i, 0], O[i, 1], O[i, 2] = ox, oy, oz
        D[i, 0], D[i, 1], D[i, 2] = wx / r, wy / r, wz / r
        T[i] = max(r - eps, 0.0)
    return O, D, T


@nb.njit(cache=True, parallel=True)
def _combine(E, S, A, Ks, colour, samples, ls0, ls_unit, vis):
    """Radiance images (m, n, 3): colour · Σ_samples visible (E · A/π + S · Ks)."""
    n = E.shape[0]
    m = colour.shape[0]
    img = np.zeros((m, n, 3), np.float32)
    inv_pi = 1.0 / np.pi
    for px in nb.prange(n):
        for j in range(m):
            acc = 0.0
            sacc = 0.0
            for k in range(samples[j]):
                ls = ls0[j] + k
                if E[px, ls] <= 0:
                    continue
                u = ls_unit[ls]
                if u >= 0 and vis[px, u] == 0:
                    continue
                acc += E[px, ls]
                sacc += S[px, ls]
            if acc > 0:
                for c in range(3):
                    img[j, px, c] = colour[j, c] * (acc * A[px, c] * inv_pi + sacc * Ks[px, c])
    return img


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


def render_lights(tracer: Tracer, G: GBuffer, L: LightArrays, r0: float, share: bool = True) -> np.ndarray:
    """Linear radiance images ``(m, height, width, 3)`` float32 of a batch of lights.

    ``share=False`` gives every light its own shadow rays (no sharing between lights at
    one position): the same images, more rays.
    """
    ls0, ls_unit, unit_light, unit_sample = _units(L, share)
    bu, bv = _bases(L.dir)
    E, S, need = _contrib(G.P, G.N, G.Ks, G.sh, G.V, G.hit, G.jitter, L.pos, L.dir, L.cls, L.falloff, L.cos_outer,
                          L.cos_inner, L.size, L.intensity, L.samples, float(r0), bu, bv, ls0, ls_unit,
                          len(unit_light))
    vis = np.ones(need.shape, np.uint8)
    if len(unit_light):
        pi, ui = np.nonzero(need)
        del need
        O, D, T = _rays(pi, ui, unit_light, unit_sample, G.P, G.N, G.jitter, L.pos, L.cls, L.size, L.samples,
                        bu, bv, G.eps)
        occ = tracer.occluded(O, D, T)
        vis[pi[occ], ui[occ]] = 0
    img = _combine(E, S, G.A, G.Ks, L.colour, L.samples, ls0, ls_unit, vis)
    return img.reshape(L.m, G.height, G.width, 3)


def _take(L: LightArrays, idx) -> LightArrays:
    return LightArrays(*(getattr(L, f)[idx] for f in L.__dataclass_fields__))


def render_chunked(tracer, G, L: LightArrays, r0, max_rays: int = 6_000_000, share: bool = True):
    """:func:`render_lights` in chunks of lights whose shadow rays fit ``max_rays``."""
    cost = np.where(L.shadows, L.samples, 0) * G.n + G.n
    out, start, acc = [], 0, 0
    for j in range(L.m):
        if acc + cost[j] > max_rays and j > start:
            out.append(render_lights(tracer, G, _take(L, np.arange(start, j)), r0, share))
            start, acc = j, 0
        acc += cost[j]
    out.append(render_lights(tracer, G, _take(L, np.arange(start, L.m)), r0, share))
    return np.concatenate(out)


def render_from_scratch(tracer, scene, camera, width, height, L: LightArrays, r0, albedo_image=None):
    """Baseline: re-trace the primary rays for each light, then shade it alone."""
    out = []
    for j in range(L.m):
        G = gbuffer(tracer, scene, camera, width, height, albedo_image)
        out.append(render_lights(tracer, G, _take(L, [j]), r0, share=False))
    return np.concatenate(out)


def downsample(img: np.ndarray, factor: int) -> np.ndarray:
    """Box-filter ``(..., h, w, c)`` by an integer factor (h, w divisible by it)."""
    if factor == 1:
        return img
    *lead, h, w, c = img.shape
    return img.reshape(*lead, h // factor, factor, w // factor, factor, c).mean(axis=(-4, -2))
