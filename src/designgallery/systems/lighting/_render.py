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


# -- kernels -----------------------------------------------------------------------------------

@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _emitter(j, k, px, pos, cls, size, samples, bu, bv, jitter):
    """Position (x, y, z) of sample k of light j as seen from pixel px: the centre of a point
    or spot light; for an area light, stratum (k mod q, k div q) of the q × q grid on the
    square, shifted within its stratum by the pixel's fixed jitter."""
    if cls[j] != 2:
        return pos[j, 0], pos[j, 1], pos[j, 2]
    q = samples[j]
    if q > 1:
        q = int(np.sqrt(q) + 0.5)
    row = k // q
    col = k - row * q
    a = ((col + jitter[px, 0]) / q - 0.5) * size[j]
    b = ((row + jitter[px, 1]) / q - 0.5) * size[j]
    return (pos[j, 0] + a * bu[j, 0] + b * bv[j, 0], pos[j, 1] + a * bu[j, 1] + b * bv[j, 1],
            pos[j, 2] + a * bu[j, 2] + b * bv[j, 2])


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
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
        q = r0 / r
        f *= q * q
    return intensity[j] * f * cos_s, wx, wy, wz


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _spec(px, N, V, sh, wx, wy, wz, e):
    hx, hy, hz = wx + V[px, 0], wy + V[px, 1], wz + V[px, 2]
    hn = np.sqrt(hx * hx + hy * hy + hz * hz)
    if hn <= 0:
        return 0.0
    nh = max((N[px, 0] * hx + N[px, 1] * hy + N[px, 2] * hz) / hn, 0.0)
    return e * (sh[px] + 8.0) / (8.0 * np.pi) * nh ** sh[px]


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _emit(px, ex, ey, ez, P, N, eps, origin, O, D, T, nr):
    ox, oy, oz = P[px, 0] + eps * N[px, 0], P[px, 1] + eps * N[px, 1], P[px, 2] + eps * N[px, 2]
    wx, wy, wz = ex - ox, ey - oy, ez - oz
    r = np.sqrt(wx * wx + wy * wy + wz * wz)
    O[nr, 0], O[nr, 1], O[nr, 2] = ox - origin[0], oy - origin[1], oz - origin[2]
    D[nr, 0], D[nr, 1], D[nr, 2] = wx / r, wy / r, wz / r
    T[nr] = max(r - eps, 0.0)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _tile_pass1(a, b, P, N, Ks, sh, V, hit, jitter, pos, dirs, cls, falloff, cos_outer, cos_inner, size, intensity,
                samples, r0, bu, bv, ls0, ls_unit, deferred, n_units, eps, origin):
    """Pixels a..b: unshadowed E and S per (pixel, light-sample), and the shadow rays of
    pass 1 (one per needed (pixel, unit); deferred area samples wait for pass 2).

    ``ray_of[p, ls]``: ≥ 0 index of the ray deciding visibility, −1 visible (unshadowed or
    no contribution), −3 deferred to pass 2.
    """
    nt = b - a
    m = pos.shape[0]
    n_ls = ls_unit.shape[0]
    E = np.zeros((nt, n_ls), np.float32)
    S = np.zeros((nt, n_ls), np.float32)
    ray_of = np.full((nt, n_ls), -1, np.int32)
    cap = nt * max(n_units, 1)
    O = np.empty((cap, 3), np.float32)
    D = np.empty((cap, 3), np.float32)
    T = np.empty(cap, np.float32)
    unit_ray = np.full(max(n_units, 1), -1, np.int64)
    nr = 0
    inv_outer_range = np.zeros(m)
    for j in range(m):
        if cos_inner[j] - cos_outer[j] > 1e-12:
            inv_outer_range[j] = 1.0 / (cos_inner[j] - cos_outer[j])
    for p in range(nt):
        px = a + p
        if not hit[px]:
            continue
        spec = sh[px] > 0 and (Ks[px, 0] > 0 or Ks[px, 1] > 0 or Ks[px, 2] > 0)
        for u in range(n_units):
            unit_ray[u] = -1
        Px, Py, Pz = P[px, 0], P[px, 1], P[px, 2]
        Nx, Ny, Nz = N[px, 0], N[px, 1], N[px, 2]
        jx, jy = jitter[px, 0], jitter[px, 1]
        for j in range(m):
            # per-light constants, hoisted (the inner loop runs over area samples)
            c = cls[j]
            dx, dy, dz = dirs[j, 0], dirs[j, 1], dirs[j, 2]
            cx, cy, cz = pos[j, 0], pos[j, 1], pos[j, 2]
            ns = samples[j]
            q = 1
            if c == 2:
                q = int(np.sqrt(ns) + 0.5)
            hs = size[j] / q
            ux, uy, uz = bu[j, 0] * hs, bu[j, 1] * hs, bu[j, 2] * hs
            vx, vy, vz = bv[j, 0] * hs, bv[j, 1] * hs, bv[j, 2] * hs
            half = 0.5 * q
            fo = falloff[j]
            gain = intensity[j] / ns if c == 2 else intensity[j]
            for k in range(ns):
                ex, ey, ez = cx, cy, cz
                if c == 2:
                    row = k // q
                    col = k - row * q
                    sa = col + jx - half
                    sb = row + jy - half
                    ex += sa * ux + sb * vx
                    ey += sa * uy + sb * vy
                    ez += sa * uz + sb * vz
                wx, wy, wz = ex - Px, ey - Py, ez - Pz
                r2 = wx * wx + wy * wy + wz * wz
                if r2 <= 0:
                    continue
                ir = 1.0 / np.sqrt(r2)
                wx, wy, wz = wx * ir, wy * ir, wz * ir
                cos_s = Nx * wx + Ny * wy + Nz * wz
                if cos_s <= 0:
                    continue
                f = 1.0
                if c != 0:
                    cd = -(wx * dx + wy * dy + wz * dz)
                    if c == 1:
                        if inv_outer_range[j] > 0:
                            t = (cd - cos_outer[j]) * inv_outer_range[j]
                            t = min(max(t, 0.0), 1.0)
                            f = t * t
                        else:
                            f = 1.0 if cd >= cos_outer[j] else 0.0
                    else:
                        f = cd
                    if f <= 0:
                        continue
                if fo == 1:
                    f *= r0 * ir
                elif fo == 2:
                    f *= r0 * r0 * ir * ir
                e = gain * f * cos_s
                ls = ls0[j] + k
                E[p, ls] = e
                if spec:
                    S[p, ls] = _spec(px, N, V, sh, wx, wy, wz, e)
                u = ls_unit[ls]
                if u < 0:
                    continue
                if deferred[ls]:
                    ray_of[p, ls] = -3
                    continue
                if unit_ray[u] < 0:
                    _emit(px, ex, ey, ez, P, N, eps, origin, O, D, T, nr)
                    unit_ray[u] = nr
                    nr += 1
                ray_of[p, ls] = unit_ray[u]
    return E, S, ray_of, O[:nr], D[:nr], T[:nr]


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _tile_pass2(a, b, P, N, jitter, pos, cls, size, samples, bu, bv, ls0, deferred, ray_of, occ, n0, eps, origin):
    """Adaptive area shadows: where an area light's (≥ 2) probe samples agree at a pixel,
    its deferred samples take their visibility (−1 visible, −2 occluded); elsewhere they
    get rays (indices from n0 on)."""
    nt = b - a
    m = pos.shape[0]
    cap = 0
    for p in range(nt):
        for ls in range(ray_of.shape[1]):
            if ray_of[p, ls] == -3:
                cap += 1
    O = np.empty((cap, 3), np.float32)
    D = np.empty((cap, 3), np.float32)
    T = np.empty(cap, np.float32)
    nr = 0
    for p in range(nt):
        px = a + p
        for j in range(m):
            if cls[j] != 2:
                continue
            pending = False
            n_vis, n_occ = 0, 0
            for k in range(samples[j]):
                ls = ls0[j] + k
                r = ray_of[p, ls]
                if r == -3:
                    pending = True
                elif r >= 0 and not deferred[ls]:
                    if occ[r] == 0:
                        n_occ += 1
                    else:
                        n_vis += 1
            if not pending:
                continue
            agree = (n_vis + n_occ >= 2) and (n_vis == 0 or n_occ == 0)
            for k in range(samples[j]):
                ls = ls0[j] + k
                if ray_of[p, ls] != -3:
                    continue
                if agree:
                    ray_of[p, ls] = -1 if n_vis > 0 else -2
                else:
                    ex, ey, ez = _emitter(j, k, px, pos, cls, size, samples, bu, bv, jitter)
                    _emit(px, ex, ey, ez, P, N, eps, origin, O, D, T, nr)
                    ray_of[p, ls] = n0 + nr
                    nr += 1
    return O[:nr], D[:nr], T[:nr]


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _tile_combine(a, E, S, A, Ks, colour, samples, ls0, ray_of, occ, img):
    """img[j, px] = colour · Σ_visible samples (E · A/π + S · Ks)   (Embree: occ 0 = hit)."""
    nt = E.shape[0]
    m = colour.shape[0]
    inv_pi = 1.0 / np.pi
    for p in range(nt):
        px = a + p
        for j in range(m):
            acc = 0.0
            sacc = 0.0
            for k in range(samples[j]):
                ls = ls0[j] + k
                if E[p, ls] <= 0:
                    continue
                r = ray_of[p, ls]
                if r == -2 or (r >= 0 and occ[r] == 0):
                    continue
                acc += E[p, ls]
                sacc += S[p, ls]
            if acc > 0:
                for c in range(3):
                    img[j, px, c] = colour[j, c] * (acc * A[px, c] * inv_pi + sacc * Ks[px, c])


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
