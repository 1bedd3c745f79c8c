"""The ray caster: trilinear sampling, gradient shading, front-to-back compositing.

World coordinates are the voxel grid scaled by the spacing: voxel ``[k, j, i]`` sits at
``(i dx, j dy, k dz)``, so the volume is the box ``[0, extent]`` and anisotropic voxels
are rendered at their true shape. A ray ``o + t d`` (``|d| = 1``) is clipped to the box
(slab test), giving ``[t0, t1]``; it is sampled at ``t_k = t0 + (k + ½) s`` for
``k = 0 .. round((t1 − t0)/s) − 1``, with step ``s`` (half the smallest voxel size by
default). At each sample:

- the value ``v`` is the trilinear interpolation of the 8 surrounding voxels (positions
  clamped to the grid, so outside values repeat the edge);
- the gradient is the central difference of trilinear values one voxel away along each
  axis, divided by the world distance ``2 dx`` (``2 dy``, ``2 dz``);
- shading is a head-light (light at the eye) Blinn–Phong: with ``c = |n · d|``,
  ``diffuse = k_a + k_d c`` and ``specular = k_s c^p`` (two-sided); where the gradient is
  below ``g_min`` (flat data) the sample is unshaded, ``diffuse = k_a + k_d``, no specular;
- the value picks a table bin ``round((v − lo) · inv_w)``; the table row gives
  ``(α c_rgb, α)`` (see ``_transfer``).

Front-to-back compositing (Levoy 1988): ``C += T (α c · diffuse + α · specular)``,
``T *= 1 − α``; the ray stops early once ``T < t_min`` (early ray termination). The pixel
is ``C + T · background``.

Everything before the table look-up (positions, values, bins, shading) does not depend on
the transfer function. :func:`cast_samples` computes it once per ray and stores it
(``bins`` uint16, ``diffuse``/``specular`` float32, in CSR layout by ray); after that
:func:`composite` makes a pixel for any number of tables with look-ups and compositing
only. :func:`cast_composite` is the plain path that samples afresh for every table; it
computes exactly the same numbers in the same order, so both paths agree to the bit.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["RenderParams", "orbit_camera", "pixel_rays", "image_pixels", "cast_samples", "composite", "composite_images",
           "cast_composite", "cast_composite_images"]


class RenderParams:
    """Everything the kernels need about a volume and the shading, as plain arrays/floats."""

    def __init__(self, data, spacing, lo, hi, n_bins, *, step=None, unit=None, ka=0.25, kd=0.75, ks=0.3,
                 shininess=20.0, t_min=1.0 / 512, background=(0.0, 0.0, 0.0)):
        self.vol = np.ascontiguousarray(data, np.float32)
        self.sp = np.asarray(spacing, np.float64)
        nz, ny, nx = self.vol.shape
        self.ext = np.array([(nx - 1) * self.sp[0], (ny - 1) * self.sp[1], (nz - 1) * self.sp[2]])
        self.unit = float(unit if unit is not None else self.sp.min())  # opacity unit length
        if not self.unit > 0:
            raise ValueError(f"the opacity unit length must be positive, got {unit}")
        self.step = float(step if step is not None else 0.5 * self.sp.min())
        self.lo, self.hi, self.n_bins = float(lo), float(hi), int(n_bins)
        if not (self.hi > self.lo) or not (2 <= self.n_bins <= 65535):
            raise ValueError(f"bad table range [{lo}, {hi}] or bin count {n_bins}")
        self.inv_w = (self.n_bins - 1) / (self.hi - self.lo)
        self.shade = np.array([ka, kd, ks, shininess, 1e-4 * (self.hi - self.lo) / self.unit])
        self.t_min = float(t_min)
        self.background = np.asarray(background, np.float64)

    @property
    def step_ratio(self) -> float:
        """Ray step in units of the opacity's unit length (for the α correction)."""
        return self.step / self.unit

    def args(self):
        return (self.vol, self.sp, self.ext, self.step, self.lo, self.inv_w, self.n_bins - 1, self.shade)


# -- camera -----------------------------------------------------------------------------

_UPS = {"z": (0, 0, 1), "-z": (0, 0, -1), "y": (0, 1, 0), "-y": (0, -1, 0), "x": (1, 0, 0), "-x": (-1, 0, 0)}


def orbit_camera(extent, *, azimuth=30.0, elevation=20.0, distance=3.0, zoom=1.0, width=300, height=300,
                 up="z") -> dict:
    """An orbit camera looking at the centre of the box ``[0, extent]``.

    The eye is at ``distance`` bounding-sphere radii from the centre, in the direction
    given by ``azimuth`` (degrees about the ``up`` axis) and ``elevation`` (degrees above
    the equator). The vertical field of view just holds the bounding sphere at
    ``zoom = 1`` and shrinks as ``1 / zoom``. Perspective projection.
    """
    ext = np.asarray(extent, float)
    centre = ext / 2
    radius = float(np.linalg.norm(ext) / 2)
    if up not in _UPS:
        raise ValueError(f"camera up must be one of {sorted(_UPS)}, got {up!r}")
    if not distance > 1.0:
        raise ValueError(f"camera distance is in bounding-sphere radii and must exceed 1, got {distance}")
    u = np.array(_UPS[up], float)
    # an orthonormal frame (a, b, u) around the up axis
    a = np.roll(np.abs(u), 1)
    a = a - u * np.dot(a, u)
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    az, el = math.radians(azimuth), math.radians(float(np.clip(elevation, -89.0, 89.0)))
    dirn = math.cos(el) * (math.cos(az) * a + math.sin(az) * b) + math.sin(el) * u
    eye = centre + distance * radius * dirn
    fwd = -dirn
    right = np.cross(fwd, u)
    right /= np.linalg.norm(right)
    upv = np.cross(right, fwd)
    tan_half = math.tan(math.asin(1.0 / distance)) / float(zoom)
    return {"eye": eye, "forward": fwd, "right": right, "up": upv, "tan_half": tan_half,
            "width": int(width), "height": int(height)}


def pixel_rays(cam: dict, pixels) -> tuple[np.ndarray, np.ndarray]:
    """Ray origins and unit directions ``(P, 3)`` for pixel positions ``(P, 2)`` = (column, row).

    Pixel ``(c, r)`` of a ``width × height`` image is sampled at its centre ``(c + ½, r + ½)``.
    """
    px = np.asarray(pixels, float).reshape(-1, 2)
    w, h = cam["width"], cam["height"]
    aspect = w / h
    sx = (2 * (px[:, 0] + 0.5) / w - 1) * cam["tan_half"] * aspect
    sy = (1 - 2 * (px[:, 1] + 0.5) / h) * cam["tan_half"]
    d = cam["forward"][None] + sx[:, None] * cam["right"][None] + sy[:, None] * cam["up"][None]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(cam["eye"], d.shape).copy()
    return o, d


def image_pixels(width: int, height: int) -> np.ndarray:
    """All pixel positions of an image, row by row: ``(height * width, 2)`` = (column, row)."""
    r, c = np.mgrid[0:height, 0:width]
    return np.stack([c.ravel(), r.ravel()], axis=1).astype(float)


# -- kernels ----------------------------------------------------------------------------

@njit(cache=True)
def _tri(vol, x, y, z):
    nz, ny, nx = vol.shape
    x = min(max(x, 0.0), nx - 1.0)
    y = min(max(y, 0.0), ny - 1.0)
    z = min(max(z, 0.0), nz - 1.0)
    i = min(int(x), nx - 2)
    j = min(int(y), ny - 2)
    k = min(int(z), nz - 2)
    fx, fy, fz = x - i, y - j, z - k
    c00 = vol[k, j, i] * (1 - fx) + vol[k, j, i + 1] * fx
    c01 = vol[k, j + 1, i] * (1 - fx) + vol[k, j + 1, i + 1] * fx
    c10 = vol[k + 1, j, i] * (1 - fx) + vol[k + 1, j, i + 1] * fx
    c11 = vol[k + 1, j + 1, i] * (1 - fx) + vol[k + 1, j + 1, i + 1] * fx
    c0 = c00 * (1 - fy) + c01 * fy
    c1 = c10 * (1 - fy) + c11 * fy
    return c0 * (1 - fz) + c1 * fz


@njit(cache=True)
def _span(o, d, ext, step):
    """Clip the ray to the box; returns (t0, number of samples)."""
    t0, t1 = 0.0, 1e300
    for a in range(3):
        if abs(d[a]) < 1e-12:
            if o[a] < 0.0 or o[a] > ext[a]:
                return 0.0, 0
        else:
            ta = (0.0 - o[a]) / d[a]
            tb = (ext[a] - o[a]) / d[a]
            if ta > tb:
                ta, tb = tb, ta
            t0 = max(t0, ta)
            t1 = min(t1, tb)
    if t1 <= t0:
        return 0.0, 0
    return t0, int((t1 - t0) / step + 0.5)


@njit(cache=True)
def _pow(c, p):
    """``c ** p``, by repeated squaring when ``p`` is a whole number (the usual shininess)."""
    n = int(p)
    if n != p or n < 0 or n > 1024:
        return c ** p
    r = 1.0
    while n:
        if n & 1:
            r *= c
        c *= c
        n >>= 1
    return r


@njit(cache=True)
def _shade_sample(vol, sp, o, d, t, lo, inv_w, bmax, shade):
    """Bin, diffuse and specular factor of the sample at ``o + t d``."""
    px = (o[0] + t * d[0]) / sp[0]
    py = (o[1] + t * d[1]) / sp[1]
    pz = (o[2] + t * d[2]) / sp[2]
    v = _tri(vol, px, py, pz)
    gx = (_tri(vol, px + 1.0, py, pz) - _tri(vol, px - 1.0, py, pz)) / (2.0 * sp[0])
    gy = (_tri(vol, px, py + 1.0, pz) - _tri(vol, px, py - 1.0, pz)) / (2.0 * sp[1])
    gz = (_tri(vol, px, py, pz + 1.0) - _tri(vol, px, py, pz - 1.0)) / (2.0 * sp[2])
    g = math.sqrt(gx * gx + gy * gy + gz * gz)
    if g > shade[4]:
        c = abs(gx * d[0] + gy * d[1] + gz * d[2]) / g
        dif = shade[0] + shade[1] * c
        spec = shade[2] * _pow(c, shade[3])
    else:
        dif = shade[0] + shade[1]
        spec = 0.0
    b = int((v - lo) * inv_w + 0.5)
    b = min(max(b, 0), bmax)
    return b, np.float32(dif), np.float32(spec)


@njit(cache=True, parallel=True)
def cast_samples(vol, sp, ext, step, lo, inv_w, bmax, shade, O, D):
    """Precompute every ray's samples: ``(starts (P+1,), bins, diffuse, specular)``."""
    P = O.shape[0]
    counts = np.empty(P, np.int64)
    t0s = np.empty(P)
    for p in prange(P):
        t0s[p], counts[p] = _span(O[p], D[p], ext, step)
    starts = np.zeros(P + 1, np.int64)
    for p in range(P):
        starts[p + 1] = starts[p] + counts[p]
    n = starts[P]
    bins = np.empty(n, np.uint16)
    dif = np.empty(n, np.float32)
    spec = np.empty(n, np.float32)
    for p in prange(P):
        for k in range(counts[p]):
            b, df, sc = _shade_sample(vol, sp, O[p], D[p], t0s[p] + (k + 0.5) * step, lo, inv_w, bmax, shade)
            bins[starts[p] + k] = b
            dif[starts[p] + k] = df
            spec[starts[p] + k] = sc
    return starts, bins, dif, spec


@njit(cache=True, inline="always")
def over(r, g, bl, T, tab, b, df, sc):
    """One front-to-back compositing step of sample bin ``b`` (premultiplied colour table
    row, diffuse and specular shading terms): every path composites through this, so the
    fast and plain paths agree bit for bit."""
    a = tab[b, 3]
    return (r + T * (tab[b, 0] * df + a * sc), g + T * (tab[b, 1] * df + a * sc),
            bl + T * (tab[b, 2] * df + a * sc), T * (1.0 - a))


@njit(cache=True)
def _composite_ray(tab, bins, dif, spec, s0, s1, t_min, bg, out):
    r = 0.0
    g = 0.0
    bl = 0.0
    T = 1.0
    for s in range(s0, s1):
        b = bins[s]
        if tab[b, 3] > 0.0:
            r, g, bl, T = over(r, g, bl, T, tab, b, dif[s], spec[s])
            if T < t_min:
                break
    out[0] = r + T * bg[0]
    out[1] = g + T * bg[1]
    out[2] = bl + T * bg[2]


@njit(cache=True)
def composite(tables, starts, bins, dif, spec, t_min, bg):
    """The fast path, serial: pixels ``(B, P, 3)`` float32 of tables ``(B, n_bins, 4)``."""
    B = tables.shape[0]
    P = starts.shape[0] - 1
    out = np.empty((B, P, 3), np.float32)
    px = np.empty(3)
    for i in range(B):
        for p in range(P):
            _composite_ray(tables[i], bins, dif, spec, starts[p], starts[p + 1], t_min, bg, px)
            out[i, p, 0] = px[0]
            out[i, p, 1] = px[1]
            out[i, p, 2] = px[2]
    return out


@njit(cache=True, parallel=True)
def composite_images(tables, starts, bins, dif, spec, t_min, bg):
    """The fast path for whole images, parallel over tiles of 64 pixels (samples stay in cache)."""
    B = tables.shape[0]
    P = starts.shape[0] - 1
    out = np.empty((B, P, 3), np.float32)
    ntile = (P + 63) // 64
    for t in prange(ntile):
        px = np.empty(3)
        for i in range(B):
            for p in range(t * 64, min(P, t * 64 + 64)):
                _composite_ray(tables[i], bins, dif, spec, starts[p], starts[p + 1], t_min, bg, px)
                out[i, p, 0] = px[0]
                out[i, p, 1] = px[1]
                out[i, p, 2] = px[2]
    return out


@njit(cache=True)
def _cast_ray(tab, vol, sp, ext, step, lo, inv_w, bmax, shade, o, d, t_min, bg, out):
    t0, n = _span(o, d, ext, step)
    r = 0.0
    g = 0.0
    bl = 0.0
    T = 1.0
    for k in range(n):
        b, df, sc = _shade_sample(vol, sp, o, d, t0 + (k + 0.5) * step, lo, inv_w, bmax, shade)
        if tab[b, 3] > 0.0:
            r, g, bl, T = over(r, g, bl, T, tab, b, df, sc)
            if T < t_min:
                break
    out[0] = r + T * bg[0]
    out[1] = g + T * bg[1]
    out[2] = bl + T * bg[2]


@njit(cache=True)
def cast_composite(tables, vol, sp, ext, step, lo, inv_w, bmax, shade, O, D, t_min, bg):
    """The plain path, serial: sample every ray afresh for every table ``(B, n_bins, 4)``."""
    B = tables.shape[0]
    P = O.shape[0]
    out = np.empty((B, P, 3), np.float32)
    px = np.empty(3)
    for i in range(B):
        for p in range(P):
            _cast_ray(tables[i], vol, sp, ext, step, lo, inv_w, bmax, shade, O[p], D[p], t_min, bg, px)
            out[i, p, 0] = px[0]
            out[i, p, 1] = px[1]
            out[i, p, 2] = px[2]
    return out


@njit(cache=True, parallel=True)
def cast_composite_images(tables, vol, sp, ext, step, lo, inv_w, bmax, shade, O, D, t_min, bg):
    """The plain path for whole images, parallel over pixels (a plain per-image ray cast)."""
    B = tables.shape[0]
    P = O.shape[0]
    out = np.empty((B, P, 3), np.float32)
    for i in range(B):
        for p in prange(P):
            px = np.empty(3)
            _cast_ray(tables[i], vol, sp, ext, step, lo, inv_w, bmax, shade, O[p], D[p], t_min, bg, px)
            out[i, p, 0] = px[0]
            out[i, p, 1] = px[1]
            out[i, p, 2] = px[2]
    return out
