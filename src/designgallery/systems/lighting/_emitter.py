"""An area light's unshadowed irradiance, integrated over its square emitter by Gauss–Legendre rules.

A pixel's shading is v · Σ E (see :mod:`._render`): the visible fraction v comes from the
shadow rays to the light's S jittered samples, but the unshadowed sum Σ E need not be a
sum over those samples. The integrand (:func:`._shading.area_integrand`: cos at the
surface · cos at the emitter · falloff) is smooth across the emitter wherever the whole
emitter is above the surface's tangent plane and a few sizes away, so the tensor 2-point
Gauss–Legendre rule (four nodes ±1/(2√3) of a side from the centre, equal weights)
integrates it almost exactly: its error, about 0.4 (size / distance)⁴ at worst (a pixel
seeing the emitter at a grazing angle), falls below 0.5 % three sizes away. The other
pixels — *rough* ones: within three sizes of the emitter, or seeing it cross their
horizon, where the clamp puts a kink in the integrand — take the same rule composed over
k × k sub-squares: k = q/2 (as many nodes as the light has samples, q² = S), and more
right at the emitter, so that nodes are no further apart than half the distance to it
(1/r² peaks under each node otherwise), at most :data:`MAX_SPLIT`.

Invariants: no jitter enters Σ E, so the unshadowed image is noise-free; Σ E is in units
of the light's samples (the sum over its q² samples, before its gain); the sums run in
float32. A glossy pixel's highlight is integrated over the same nodes (:func:`nodes`; the
q²-node rule where the pixel is rough, else four). Accuracy figures:
``docs/systems/lighting-renderer-notes.md``.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ..._numba import RENDER
from ._shading import area_integrand, falloff_factors

__all__ = ["emitter_sum", "nodes", "GAUSS", "MAX_SPLIT"]

#: a node of the 2-point Gauss–Legendre rule on a unit side, from its centre
GAUSS = 0.5 / np.sqrt(3.0)
#: at most this many sub-squares a side (4 × 12² nodes) for a pixel right at the emitter
MAX_SPLIT = 12

_ONE, _TINY = np.float32(1.0), np.float32(1e-30)


@nb.njit(**RENDER)
def nodes(k, q, ux, uy, uz, vx, vy, vz):
    """Offsets ``(3, 4k²)`` from the emitter's centre of the 2-point rule composed over
    k × k sub-squares of an emitter whose side is q strata U (and V); the nodes weigh
    alike, q²/(4k²) samples each."""
    n = 2 * k
    out = np.empty((3, n * n))
    for r in range(n):
        a = ((r // 2 + 0.5) / k - 0.5 + (2 * (r % 2) - 1) * GAUSS / k) * q
        for c in range(n):
            b = ((c // 2 + 0.5) / k - 0.5 + (2 * (c % 2) - 1) * GAUSS / k) * q
            t = r * n + c
            out[0, t], out[1, t], out[2, t] = a * vx + b * ux, a * vy + b * uy, a * vz + b * uz
    return out


@nb.njit(**RENDER)
def emitter_sum(P, N, N32, K, j, r0, acc, rough):
    """``acc[p]``: Σ E of area light ``j`` of the light constants ``K`` (:mod:`._render`)
    at the pixels with positions ``P`` and normals ``N`` (tuples of x, y, z rows, float64;
    ``N32`` the normals' float32 copy), in units of the light's samples.

    ``rough`` (int8) says which pixels took the composed rule: those in front of the
    emitter that are near it (within three sizes) or see it straddle their horizon (the
    integrand is 0 over all of it behind the emitter)."""
    c = (K.pos[j, 0], K.pos[j, 1], K.pos[j, 2])
    d = (K.dir[j, 0], K.dir[j, 1], K.dir[j, 2])
    u, v = (K.U[j, 0], K.U[j, 1], K.U[j, 2]), (K.Vq[j, 0], K.Vq[j, 1], K.Vq[j, 2])
    q = K.q[j]
    h = 0.5 * q
    hu, hv = (h * u[0], h * u[1], h * u[2]), (h * v[0], h * v[1], h * v[2])
    # the emitter's frame, scalars only: centre, aim, strata, half sides, side, samples a side
    em = (c, d, u, v, hu, hv, 2.0 * np.sqrt(hu[0] * hu[0] + hu[1] * hu[1] + hu[2] * hu[2]), q)
    la, lb = falloff_factors(K.falloff[j])
    nt = acc.shape[0]
    f = np.empty((3, nt), np.float32)            # the vectors to the centre, in float32
    _rough(P, N, em, f, rough)
    c32 = (np.float32(d[0]), np.float32(d[1]), np.float32(d[2]), np.float32(r0), np.float32(la), np.float32(lb))
    _four_nodes(f, N32, _nodes32(1, em), c32, np.float32(0.25 * q * q), acc)
    k0 = max(q // 2, 1)
    plain = np.empty(nt, np.int64)       # the rough pixels that take the k0 rule, for the vector loop
    n0 = _finer(f, N32, P, em, k0, c32, rough, acc, plain)
    if n0:
        _gathered(f, N32, plain[:n0], _nodes32(k0, em), c32, np.float32(q * q / (4 * k0 * k0)), acc)


@nb.njit(inline="always", **RENDER)
def _nodes32(k, em):
    """:func:`nodes` of the emitter frame ``em`` in float32 (float64 nodes would make the
    sums float64)."""
    u, v, q = em[2], em[3], em[7]
    return nodes(k, q, u[0], u[1], u[2], v[0], v[1], v[2]).astype(np.float32)


@nb.njit(inline="always", **RENDER)
def _rough(P, N, em, f, rough):
    """The vectors ``f`` from each pixel to the emitter's centre (float32), and whether
    the pixel is rough (see :func:`emitter_sum`)."""
    Px, Py, Pz = P
    Nx, Ny, Nz = N
    (cx, cy, cz), (dx, dy, dz), hu, hv, side = em[0], em[1], em[4], em[5], em[6]
    near2 = (3.0 * side) ** 2
    for p in range(f.shape[1]):
        bx, by, bz = cx - Px[p], cy - Py[p], cz - Pz[p]
        f[0, p], f[1, p], f[2, p] = bx, by, bz
        nb_ = Nx[p] * bx + Ny[p] * by + Nz[p] * bz
        lim = (abs(Nx[p] * hu[0] + Ny[p] * hu[1] + Nz[p] * hu[2])
               + abs(Nx[p] * hv[0] + Ny[p] * hv[1] + Nz[p] * hv[2]))
        front = bx * dx + by * dy + bz * dz < 0
        rough[p] = 1 if front and (abs(nb_) <= lim or (bx * bx + by * by + bz * bz <= near2 and nb_ > -lim)) else 0


@nb.njit(inline="always", **RENDER)
def _four_nodes(f, N32, g, c32, w, acc):
    """``acc[p]``: the four-node rule (nodes ``g``, each of weight ``w``) at every pixel."""
    dxf, dyf, dzf, r0f, laf, lbf = c32
    Nx, Ny, Nz = N32[0], N32[1], N32[2]
    g0x, g0y, g0z, g1x, g1y, g1z = g[0, 0], g[1, 0], g[2, 0], g[0, 1], g[1, 1], g[2, 1]
    g2x, g2y, g2z, g3x, g3y, g3z = g[0, 2], g[1, 2], g[2, 2], g[0, 3], g[1, 3], g[2, 3]
    for p in range(acc.shape[0]):
        x, y, z, nx, ny, nz = f[0, p], f[1, p], f[2, p], Nx[p], Ny[p], Nz[p]
        acc[p] = w * (area_integrand(x + g0x, y + g0y, z + g0z, nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf, _ONE,
                                     _TINY)[0]
                      + area_integrand(x + g1x, y + g1y, z + g1z, nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf, _ONE,
                                       _TINY)[0]
                      + area_integrand(x + g2x, y + g2y, z + g2z, nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf, _ONE,
                                       _TINY)[0]
                      + area_integrand(x + g3x, y + g3y, z + g3z, nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf, _ONE,
                                       _TINY)[0])


@nb.njit(inline="always", **RENDER)
def _split(bx, by, bz, em, k0):
    """Sub-squares a side for a rough pixel at b from the emitter's centre: nodes no
    further apart than half the distance to the emitter's nearest point, which 1/r² makes
    a spike under each node otherwise (k0 at least, :data:`MAX_SPLIT` at most)."""
    (dx, dy, dz), hu, hv, side = em[1], em[4], em[5], em[6]
    eu = max(abs(bx * hu[0] + by * hu[1] + bz * hu[2]) / (0.5 * side) - 0.5 * side, 0.0)
    ev = max(abs(bx * hv[0] + by * hv[1] + bz * hv[2]) / (0.5 * side) - 0.5 * side, 0.0)
    ed = bx * dx + by * dy + bz * dz
    return min(max(k0, int(np.ceil(side / np.sqrt(max(ed * ed + eu * eu + ev * ev, 1e-300))))), MAX_SPLIT)


@nb.njit(inline="always", **RENDER)
def _finer(f, N32, P, em, k0, c32, rough, acc, plain):
    """``acc[p]`` of the rough pixels that need more than k0 sub-squares a side (each
    rule's nodes made the first time a pixel needs them); the others are listed in
    ``plain``, their number returned."""
    dxf, dyf, dzf, r0f, laf, lbf = c32
    Px, Py, Pz = P
    (cx, cy, cz), q = em[0], em[7]
    tab = np.empty((MAX_SPLIT + 1, 3, 4 * MAX_SPLIT * MAX_SPLIT), np.float32)
    made = np.zeros(MAX_SPLIT + 1, np.bool_)
    n0 = 0
    for p in range(acc.shape[0]):
        if rough[p] == 0:
            continue
        k = _split(cx - Px[p], cy - Py[p], cz - Pz[p], em, k0)
        if k == k0:
            plain[n0] = p
            n0 += 1
            continue
        n = 4 * k * k
        if not made[k]:
            tab[k, :, :n] = _nodes32(k, em)
            made[k] = True
        g = tab[k]
        x, y, z, nx, ny, nz = f[0, p], f[1, p], f[2, p], N32[0][p], N32[1][p], N32[2][p]
        tot = np.float32(0.0)
        for t in range(n):
            tot += area_integrand(x + g[0, t], y + g[1, t], z + g[2, t], nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf,
                                  _ONE, _TINY)[0]
        acc[p] = np.float32(q * q / (4 * k * k)) * tot
    return n0


@nb.njit(inline="always", **RENDER)
def _gathered(f, N32, plain, g, c32, w, acc):
    """``acc`` of the ``plain`` pixels by the rule of nodes ``g`` (weight ``w`` each),
    gathered and node by node over all of them: the loop over pixels vectorises, where a
    loop over each pixel's nodes ends in a reduction per pixel."""
    dxf, dyf, dzf, r0f, laf, lbf = c32
    n0 = plain.shape[0]
    x, y, z = np.empty(n0, np.float32), np.empty(n0, np.float32), np.empty(n0, np.float32)
    nx, ny, nz = np.empty(n0, np.float32), np.empty(n0, np.float32), np.empty(n0, np.float32)
    tot = np.zeros(n0, np.float32)
    for i in range(n0):
        p = plain[i]
        x[i], y[i], z[i], nx[i], ny[i], nz[i] = f[0, p], f[1, p], f[2, p], N32[0][p], N32[1][p], N32[2][p]
    for t in range(g.shape[1]):
        gx, gy, gz = g[0, t], g[1, t], g[2, t]
        for i in range(n0):
            tot[i] += area_integrand(x[i] + gx, y[i] + gy, z[i] + gz, nx[i], ny[i], nz[i], dxf, dyf, dzf, r0f, laf,
                                     lbf, _ONE, _TINY)[0]
    for i in range(n0):
        acc[plain[i]] = w * tot[i]
