"""Numba kernels of the lighting renderer (see :mod:`._render` for the algorithm).

All are ``nogil`` so that tiles run in parallel on the renderer's thread pool, and use
numpy's error model (no Python zero-division checks in the inner loops). Pass 1 is written
with the per-light constants hoisted out of the loop over area-light samples: the inner
loop is what the renderer spends its arithmetic on.
"""
from __future__ import annotations

import numba as nb
import numpy as np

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
