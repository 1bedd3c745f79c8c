"""An area light's unshadowed irradiance, integrated over its square emitter by Gauss–Legendre rules.

A pixel's shading is v · Σ E (see :mod:`._render`): the visible fraction v comes from the
shadow rays to the light's S jittered samples, but the unshadowed sum Σ E need not be a
sum over those samples. The integrand — cos at the surface · cos at the emitter ·
falloff / r² — is smooth across the emitter wherever the whole emitter is above the
surface's tangent plane and a few sizes away, so the tensor 2-point Gauss–Legendre rule
(four nodes ±1/(2√3) of a side from the centre, equal weights) integrates it almost
exactly — its error, about 0.4 (size / distance)⁴ at worst (a pixel seeing the emitter
at a grazing angle), falls below 0.5 % three sizes away. On the demo room, two sizes away
or more, it is 5e-7 median and 0.6 % at worst, against 0.8 % median and 33 % at worst for
16 jittered samples; over a plane, against Lambert's polygon formula, 0.02–0.04 % median
where 16 jittered samples are off by 3–9 % (``tests/systems/lighting/test_lighting_render.py``). It costs
a quarter of 16 samples. The other pixels — within three sizes of the emitter, or seeing
it cross their horizon, where the clamp puts a kink in the integrand (3.6 % of a demo
light's pixels on average) — take the same rule composed over k × k sub-squares: k = q/2
(as many nodes as the light has samples, q² = S), and more right at the emitter, so that
nodes are no further apart than half the distance to it (1/r² peaks under each node
otherwise). Over the plane that is within 0.3 % where jittered samples are off by 12 %.
No jitter enters Σ E, so the unshadowed image is noise-free. A glossy pixel's highlight
is integrated over the same nodes (q²-node rule where rough, else four).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ._pool import _FAST

__all__ = ["emitter_sum", "nodes", "GAUSS", "MAX_SPLIT"]

#: a node of the 2-point Gauss–Legendre rule on a unit side, from its centre
GAUSS = 0.5 / np.sqrt(3.0)
#: at most this many sub-squares a side (4 × 12² nodes) for a pixel right at the emitter
MAX_SPLIT = 12


@nb.njit(inline="always", **_FAST)
def _sample32(wx, wy, wz, nx, ny, nz, dx, dy, dz, r0, la, lb):
    """The integrand at the end of w, in float32 and before the light's gain: cos at the
    surface (normal n) · cos at the emitter (aim d) · falloff / r²; la, lb switch on the
    falloff's two factors r0/r."""
    ir = np.float32(1.0) / np.sqrt(max(wx * wx + wy * wy + wz * wz, np.float32(1e-30)))
    kk = r0 * ir - np.float32(1.0)
    return (max(nx * wx + ny * wy + nz * wz, np.float32(0.0)) * max(-(wx * dx + wy * dy + wz * dz), np.float32(0.0))
            * ir * ir * (np.float32(1.0) + la * kk) * (np.float32(1.0) + lb * kk))


@nb.njit(**_FAST)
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


@nb.njit(**_FAST)
def emitter_sum(Px, Py, Pz, Nx, Ny, Nz, Nx32, Ny32, Nz32, cx, cy, cz, dx, dy, dz, ux, uy, uz, vx, vy, vz, q, r0,
                la, lb, acc, rough):
    """``acc[p]``: Σ E at pixels P (float64), normals N (and their float32 copy), in units
    of the light's samples — the value of the sum over its q² samples, before its gain —
    for an emitter centred at c, aim d, side q strata U, V.

    Where a pixel is rough (the emitter near — within three sizes — or straddling its
    horizon; in front of the emitter either way, else the integrand is 0 over all of it)
    the composed rule is used, else the four-node one (see the module docstring); ``rough``
    (int8) says which."""
    nt = acc.shape[0]
    fx, fy, fz = np.empty(nt, np.float32), np.empty(nt, np.float32), np.empty(nt, np.float32)
    h = 0.5 * q
    hux, huy, huz, hvx, hvy, hvz = h * ux, h * uy, h * uz, h * vx, h * vy, h * vz
    side = 2.0 * np.sqrt(hux * hux + huy * huy + huz * huz)
    near2 = (3.0 * side) ** 2
    for p in range(nt):
        bx, by, bz = cx - Px[p], cy - Py[p], cz - Pz[p]
        fx[p], fy[p], fz[p] = bx, by, bz
        nb_ = Nx[p] * bx + Ny[p] * by + Nz[p] * bz
        lim = abs(Nx[p] * hux + Ny[p] * huy + Nz[p] * huz) + abs(Nx[p] * hvx + Ny[p] * hvy + Nz[p] * hvz)
        front = bx * dx + by * dy + bz * dz < 0
        rough[p] = 1 if front and (abs(nb_) <= lim or (bx * bx + by * by + bz * bz <= near2 and nb_ > -lim)) else 0
    r0f, laf, lbf = np.float32(r0), np.float32(la), np.float32(lb)
    dxf, dyf, dzf = np.float32(dx), np.float32(dy), np.float32(dz)
    g = nodes(1, q, ux, uy, uz, vx, vy, vz).astype(np.float32)    # float64 nodes would make it all float64
    g0x, g0y, g0z, g1x, g1y, g1z = g[0, 0], g[1, 0], g[2, 0], g[0, 1], g[1, 1], g[2, 1]
    g2x, g2y, g2z, g3x, g3y, g3z = g[0, 2], g[1, 2], g[2, 2], g[0, 3], g[1, 3], g[2, 3]
    w = np.float32(0.25 * q * q)
    for p in range(nt):
        x, y, z, nx, ny, nz = fx[p], fy[p], fz[p], Nx32[p], Ny32[p], Nz32[p]
        acc[p] = w * (_sample32(x + g0x, y + g0y, z + g0z, nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf)
                      + _sample32(x + g1x, y + g1y, z + g1z, nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf)
                      + _sample32(x + g2x, y + g2y, z + g2z, nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf)
                      + _sample32(x + g3x, y + g3y, z + g3z, nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf))
    k0 = max(q // 2, 1)
    # the composed rules' nodes, k × k sub-squares from k0 to MAX_SPLIT in one table, each
    # made the first time a pixel needs it
    tab = np.empty((MAX_SPLIT + 1, 3, 4 * MAX_SPLIT * MAX_SPLIT), np.float32)
    made = np.zeros(MAX_SPLIT + 1, np.bool_)
    plain = np.empty(nt, np.int64)       # the rough pixels that take the k0 rule, for the vector loop below
    n0 = 0
    for p in range(nt):
        if rough[p] == 0:
            continue
        # nodes no further apart than half the distance to the nearest point of the emitter,
        # which 1/r² makes a spike under each node otherwise
        bx, by, bz = cx - Px[p], cy - Py[p], cz - Pz[p]
        eu = max(abs(bx * hux + by * huy + bz * huz) / (0.5 * side) - 0.5 * side, 0.0)
        ev = max(abs(bx * hvx + by * hvy + bz * hvz) / (0.5 * side) - 0.5 * side, 0.0)
        ed = bx * dx + by * dy + bz * dz
        k = min(max(k0, int(np.ceil(side / np.sqrt(max(ed * ed + eu * eu + ev * ev, 1e-300))))), MAX_SPLIT)
        if k == k0:
            plain[n0] = p
            n0 += 1
            continue
        n = 4 * k * k
        if not made[k]:
            tab[k, :, :n] = nodes(k, q, ux, uy, uz, vx, vy, vz)
            made[k] = True
        g = tab[k]
        x, y, z, nx, ny, nz = fx[p], fy[p], fz[p], Nx32[p], Ny32[p], Nz32[p]
        tot = np.float32(0.0)
        for t in range(n):
            tot += _sample32(x + g[0, t], y + g[1, t], z + g[2, t], nx, ny, nz, dxf, dyf, dzf, r0f, laf, lbf)
        acc[p] = np.float32(q * q / (4 * k * k)) * tot
    if n0 == 0:
        return
    # most rough pixels take the k0 rule: gathered, node by node over all of them (the loop
    # over pixels vectorises; a loop over each pixel's nodes ends in a reduction per pixel)
    g = nodes(k0, q, ux, uy, uz, vx, vy, vz).astype(np.float32)
    x, y, z = np.empty(n0, np.float32), np.empty(n0, np.float32), np.empty(n0, np.float32)
    nx, ny, nz = np.empty(n0, np.float32), np.empty(n0, np.float32), np.empty(n0, np.float32)
    tot = np.zeros(n0, np.float32)
    for i in range(n0):
        p = plain[i]
        x[i], y[i], z[i], nx[i], ny[i], nz[i] = fx[p], fy[p], fz[p], Nx32[p], Ny32[p], Nz32[p]
    for t in range(g.shape[1]):
        gx, gy, gz = g[0, t], g[1, t], g[2, t]
        for i in range(n0):
            tot[i] += _sample32(x[i] + gx, y[i] + gy, z[i] + gz, nx[i], ny[i], nz[i], dxf, dyf, dzf, r0f, laf, lbf)
    w0 = np.float32(q * q / (4 * k0 * k0))
    for i in range(n0):
        acc[plain[i]] = w0 * tot[i]
