"""Numba kernels of the lighting renderer (see :mod:`._render` for the algorithm).

All are ``nogil`` so that tiles run in parallel on the renderer's thread pool, and use
numpy's error model (no Python zero-division checks in the inner loops). Per-light
constants (the area grid's axes scaled to a stratum, the spot's penumbra range, the gain)
come precomputed from :func:`._render._constants`, so the inner loop over a light's
samples is only the arithmetic of one sample.

Embree's ``OCCLUDED`` answer is 0 for a blocked ray; the kernels keep that convention.
"""
from __future__ import annotations

import numba as nb
import numpy as np

# Reassociation lets LLVM vectorise the sums over a light's samples (about 2.7× on the area-light
# loop); no-NaN/no-inf flags stay off, so a degenerate sample still compares as it should.
_FAST = dict(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "contract", "arcp", "afn", "nsz"})


@nb.njit(**_FAST)
def _hits(o, d, prim, t, face_normal, face_albedo, face_specular, face_shininess, face_part, P, N, A, Ks, sh, part):
    """The G-buffer from the primary hits (triangle ``prim``, −1 miss, at distance ``t``):
    position, normal turned to face the camera, material, scene part (−1 miss)."""
    for i in range(prim.shape[0]):
        f = prim[i]
        if f < 0:
            for c in range(3):
                P[i, c], N[i, c], A[i, c], Ks[i, c] = o[i, c], face_normal[0, c], 0.0, face_specular[0, c]
            sh[i], part[i] = face_shininess[0], -1
            continue
        flip = face_normal[f, 0] * d[i, 0] + face_normal[f, 1] * d[i, 1] + face_normal[f, 2] * d[i, 2] > 0
        for c in range(3):
            P[i, c] = o[i, c] + t[i] * d[i, c]
            N[i, c] = -face_normal[f, c] if flip else face_normal[f, c]
            A[i, c] = face_albedo[f, c]
            Ks[i, c] = face_specular[f, c]
        sh[i], part[i] = face_shininess[f], face_part[f]


@nb.njit(**_FAST)
def _soa(P, N, jitter, A, hit):
    """``(12, n)`` rows Px Py Pz Nx Ny Nz jx jy Ar Ag Ab hit: the G-buffer as structure of
    arrays, for the shading loops that vectorise over pixels."""
    n = P.shape[0]
    out = np.empty((12, n))
    for i in range(n):
        for c in range(3):
            out[c, i] = P[i, c]
            out[3 + c, i] = N[i, c]
            out[8 + c, i] = A[i, c]
        out[6, i], out[7, i] = jitter[i, 0], jitter[i, 1]
        out[11, i] = 1.0 if hit[i] else 0.0
    return out


@nb.njit(inline="always", **_FAST)
def _first(j, px, P, jitter, pos, cls, q, U, Vq):
    """Vector from pixel px's surface point to sample 0 of light j: the centre of a point
    or spot light; for an area light the first stratum of its q × q grid, shifted within
    the stratum by the pixel's fixed jitter. Sample (row, col) lies row·Vq[j] + col·U[j]
    further on."""
    bx, by, bz = pos[j, 0] - P[px, 0], pos[j, 1] - P[px, 1], pos[j, 2] - P[px, 2]
    if cls[j] == 2:
        half = 0.5 * q[j]
        sa, sb = jitter[px, 0] - half, jitter[px, 1] - half
        bx += sa * U[j, 0] + sb * Vq[j, 0]
        by += sa * U[j, 1] + sb * Vq[j, 1]
        bz += sa * U[j, 2] + sb * Vq[j, 2]
    return bx, by, bz


@nb.njit(inline="always", **_FAST)
def _irradiance(wx, wy, wz, Nx, Ny, Nz, c, dx, dy, dz, cos_outer, inv_rng, fo, gain, r0):
    """Unshadowed irradiance ``e`` from one light sample at the end of the (unnormalised)
    vector w from a surface point with normal N, and 1/|w|. ``e`` is 0 where the sample
    does not contribute: behind the surface, outside a spot's cone (c = 1, aim d), behind
    an area emitter (c = 2). Scalars only, so that callers hoist the per-light values."""
    r2 = wx * wx + wy * wy + wz * wz
    if r2 <= 0:
        return 0.0, 0.0
    ir = 1.0 / np.sqrt(r2)
    cos_s = (Nx * wx + Ny * wy + Nz * wz) * ir
    if cos_s <= 0:
        return 0.0, ir
    f = 1.0
    if c != 0:
        cd = -(wx * dx + wy * dy + wz * dz) * ir
        if c == 1:
            if inv_rng > 0:
                t = min(max((cd - cos_outer) * inv_rng, 0.0), 1.0)
                f = t * t
            else:
                f = 1.0 if cd >= cos_outer else 0.0
        else:
            f = cd
        if f <= 0:
            return 0.0, ir
    if fo == 1:
        f *= r0 * ir
    elif fo == 2:
        f *= r0 * r0 * ir * ir
    return gain * f * cos_s, ir


@nb.njit(inline="always", **_FAST)
def _sample_e(j, row, col, px, bx, by, bz, N, dirs, cls, falloff, cos_outer, inv_rng, U, Vq, gain, r0):
    """:func:`_irradiance` of sample (row, col) of light j at pixel px (b from :func:`_first`);
    also returns the vector to the sample."""
    wx = bx + row * Vq[j, 0] + col * U[j, 0]
    wy = by + row * Vq[j, 1] + col * U[j, 1]
    wz = bz + row * Vq[j, 2] + col * U[j, 2]
    e, ir = _irradiance(wx, wy, wz, N[px, 0], N[px, 1], N[px, 2], cls[j], dirs[j, 0], dirs[j, 1], dirs[j, 2],
                        cos_outer[j], inv_rng[j], falloff[j], gain[j], r0)
    return e, wx, wy, wz


@nb.njit(inline="always", **_FAST)
def _spec(px, N, V, sh, wx, wy, wz, e):
    hx, hy, hz = wx + V[px, 0], wy + V[px, 1], wz + V[px, 2]
    hn = np.sqrt(hx * hx + hy * hy + hz * hz)
    if hn <= 0:
        return 0.0
    nh = max((N[px, 0] * hx + N[px, 1] * hy + N[px, 2] * hz) / hn, 0.0)
    s = sh[px]
    k = int(s)
    if k == s and k <= 1024:
        # whole shininess (the usual case): power by squaring, much cheaper than pow()
        p, b = 1.0, nh
        while k:
            if k & 1:
                p *= b
            b *= b
            k >>= 1
    else:
        p = nh ** s
    return e * (s + 8.0) / (8.0 * np.pi) * p


@nb.njit(inline="always", **_FAST)
def _emit(px, wx, wy, wz, P, N, eps, origin, O, D, T, nr):
    """Shadow ray nr from pixel px (offset along its normal) to the point P[px] + w."""
    wx, wy, wz = wx - eps * N[px, 0], wy - eps * N[px, 1], wz - eps * N[px, 2]
    r = np.sqrt(wx * wx + wy * wy + wz * wz)
    O[nr, 0] = P[px, 0] + eps * N[px, 0] - origin[0]
    O[nr, 1] = P[px, 1] + eps * N[px, 1] - origin[1]
    O[nr, 2] = P[px, 2] + eps * N[px, 2] - origin[2]
    D[nr, 0], D[nr, 1], D[nr, 2] = wx / r, wy / r, wz / r
    T[nr] = max(r - eps, 0.0)


# -- coarse lattice: probe visibility every `stride` pixels ---------------------------------------

@nb.njit(inline="always", **_FAST)
def _lattice_sample(px, j, row, col, P, N, jitter, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq, gain, r0):
    """Unshadowed irradiance of sample (row, col) of area light j at lattice pixel px, and
    the vector to it (scalars throughout, so that the loops over pixels stay cheap)."""
    half = 0.5 * q[j]
    sa, sb = jitter[px, 0] - half + col, jitter[px, 1] - half + row
    wx = pos[j, 0] + sa * U[j, 0] + sb * Vq[j, 0] - P[px, 0]
    wy = pos[j, 1] + sa * U[j, 1] + sb * Vq[j, 1] - P[px, 1]
    wz = pos[j, 2] + sa * U[j, 2] + sb * Vq[j, 2] - P[px, 2]
    e, ir = _irradiance(wx, wy, wz, N[px, 0], N[px, 1], N[px, 2], 2, dirs[j, 0], dirs[j, 1], dirs[j, 2],
                        cos_outer[j], inv_rng[j], falloff[j], gain[j], r0)
    return e, wx, wy, wz


@nb.njit(**_FAST)
def _probe(cpx, P, N, hit, jitter, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq, gain, r0,
           group_light, eps, origin):
    """Probe rays of every (coarse pixel, visibility group).

    A point/spot group gets one ray wherever the surface faces its position — whether a
    particular light of the group lights the pixel (its cone) does not enter, so a group's
    probe is the same however lights are grouped. An area light gets its four corner
    samples where they contribute. ``ray[c, g, s]``: ray index, −1 none; ``Wt`` each
    ray's unshadowed irradiance (the weight of its sample in the visible fraction).
    """
    nc, ng = cpx.shape[0], group_light.shape[0]
    ray = np.full((nc, ng, 4), -1, np.int32)
    cap = nc * ng * 4
    O = np.empty((cap, 3), np.float32)
    D = np.empty((cap, 3), np.float32)
    T = np.empty(cap, np.float32)
    Wt = np.empty(cap)
    nr = 0
    for g in range(ng):
        j = group_light[g]
        cx, cy, cz = pos[j, 0], pos[j, 1], pos[j, 2]
        last = q[j] - 1
        for c in range(nc):
            px = cpx[c]
            if not hit[px]:
                continue
            if cls[j] != 2:
                wx, wy, wz = cx - P[px, 0], cy - P[px, 1], cz - P[px, 2]
                if N[px, 0] * wx + N[px, 1] * wy + N[px, 2] * wz > 0:
                    _emit(px, wx, wy, wz, P, N, eps, origin, O, D, T, nr)
                    ray[c, g, 0] = nr
                    Wt[nr] = 1.0
                    nr += 1
                continue
            for s in range(4 if last > 0 else 1):
                row = last if s >= 2 else 0
                col = last if s % 2 == 1 else 0
                e, wx, wy, wz = _lattice_sample(px, j, row, col, P, N, jitter, pos, dirs, cls, falloff, cos_outer,
                                                inv_rng, q, U, Vq, gain, r0)
                if e > 0:
                    _emit(px, wx, wy, wz, P, N, eps, origin, O, D, T, nr)
                    ray[c, g, s] = nr
                    Wt[nr] = e
                    nr += 1
    return ray, O[:nr], D[:nr], T[:nr], Wt[:nr]


@nb.njit(**_FAST)
def _probe_more(cpx, P, N, jitter, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq, gain, r0,
                group_light, ray, occ, Wt, eps, origin):
    """Visible fraction of every (coarse pixel, group) from the probes: ``state`` 1 or 0
    where the probes agree, −1 where nothing contributes. Where an area light's corners
    disagree (or not all contribute) its other contributing samples get rays ``[start,
    end)`` (weights ``W2``); :func:`_probe_finish` then makes the fraction — of the
    unshadowed irradiance, Σ visible E / Σ E, which is what a pixel's unshadowed sum
    is multiplied by."""
    nc, ng = cpx.shape[0], group_light.shape[0]
    state = np.full((nc, ng), -1.0, np.float32)
    start = np.zeros((nc, ng), np.int64)
    end = np.zeros((nc, ng), np.int64)
    wvis = np.zeros((nc, ng))
    wall = np.zeros((nc, ng))
    cap = 0
    for c in range(nc):
        for g in range(ng):
            j = group_light[g]
            if cls[j] == 2 and q[j] > 1 and ray[c, g, 0] + ray[c, g, 1] + ray[c, g, 2] + ray[c, g, 3] > -4:
                cap += q[j] * q[j] - 4
    O = np.empty((cap, 3), np.float32)
    D = np.empty((cap, 3), np.float32)
    T = np.empty(cap, np.float32)
    W2 = np.empty(cap)
    nr = 0
    for c in range(nc):
        px = cpx[c]
        for g in range(ng):
            j = group_light[g]
            n, v, wv, wa = 0, 0, 0.0, 0.0
            for s in range(4):
                r = ray[c, g, s]
                if r >= 0:
                    n += 1
                    wa += Wt[r]
                    if occ[r] != 0:
                        v += 1
                        wv += Wt[r]
            if n == 0:
                continue
            if cls[j] != 2 or q[j] == 1 or (n == 4 and (v == 0 or v == 4)):
                state[c, g] = wv / wa
                continue
            start[c, g] = nr
            last = q[j] - 1
            for row in range(q[j]):
                for col in range(q[j]):
                    if (row == 0 or row == last) and (col == 0 or col == last):
                        continue
                    e, wx, wy, wz = _lattice_sample(px, j, row, col, P, N, jitter, pos, dirs, cls, falloff,
                                                    cos_outer, inv_rng, q, U, Vq, gain, r0)
                    if e > 0:
                        _emit(px, wx, wy, wz, P, N, eps, origin, O, D, T, nr)
                        W2[nr] = e
                        nr += 1
            end[c, g] = nr
            wvis[c, g] = wv
            wall[c, g] = wa
    return state, start, end, wvis, wall, O[:nr], D[:nr], T[:nr], W2[:nr]


@nb.njit(**_FAST)
def _probe_finish(state, start, end, wvis, wall, W2, occ):
    for c in range(state.shape[0]):
        for g in range(state.shape[1]):
            if end[c, g] == start[c, g] and wall[c, g] == 0:
                continue
            wv, wa = wvis[c, g], wall[c, g]
            for r in range(start[c, g], end[c, g]):
                wa += W2[r]
                if occ[r] != 0:
                    wv += W2[r]
            if wa > 0:
                state[c, g] = wv / wa


@nb.njit(**_FAST)
def _smooth(state, cpx, cw, part, N, group_area, normal_cos, max_step):
    """Denoised copy of an area light's lattice fractions inside penumbrae.

    Each lattice fraction comes from one pixel's 16 jittered samples, and blending noisy
    corners would show as 4-pixel blotches; so inside a penumbra (0 < fraction < 1) it is
    replaced by the [1 2 1] ⊗ [1 2 1] average of the lattice neighbours on the same
    surface (same part, normals close) that are inside the penumbra too, with a fraction
    within ``max_step`` of it. The average keeps a linear ramp as it is and leaves the
    penumbra's edges (fully lit, umbra) and steeper steps alone."""
    out = state.copy()
    nc, ng = state.shape
    ch = nc // cw
    for g in range(ng):
        if not group_area[g]:
            continue
        for c in range(nc):
            sc = state[c, g]
            if not (sc > 0 and sc < 1):
                continue
            y, x = c // cw, c % cw
            pc = cpx[c]
            acc, wsum = 0.0, 0.0
            for dy in range(-1, 2):
                yy = y + dy
                if yy < 0 or yy >= ch:
                    continue
                for dx in range(-1, 2):
                    xx = x + dx
                    if xx < 0 or xx >= cw:
                        continue
                    n = yy * cw + xx
                    sn = state[n, g]
                    if not (sn > 0 and sn < 1) or abs(sn - sc) > max_step:
                        continue
                    pn = cpx[n]
                    if part[pn] != part[pc] or (N[pn, 0] * N[pc, 0] + N[pn, 1] * N[pc, 1]
                                                + N[pn, 2] * N[pc, 2]) < normal_cos:
                        continue
                    w = (2.0 - abs(dx)) * (2.0 - abs(dy))
                    acc += w * sn
                    wsum += w
            out[c, g] = acc / wsum
    return out


@nb.njit(inline="always", **_FAST)
def _coherent(px, cp, P, N, part, normal_cos, plane_tol):
    """Does coarse pixel cp see the same surface as px (same scene part, normals close, cp
    near px's tangent plane)? Interpolating visibility across a silhouette or a crease is
    not safe."""
    if part[cp] != part[px]:
        return False
    if N[px, 0] * N[cp, 0] + N[px, 1] * N[cp, 1] + N[px, 2] * N[cp, 2] < normal_cos:
        return False
    dx, dy, dz = P[cp, 0] - P[px, 0], P[cp, 1] - P[px, 1], P[cp, 2] - P[px, 2]
    off = abs(dx * N[px, 0] + dy * N[px, 1] + dz * N[px, 2])
    return off <= plane_tol * np.sqrt(dx * dx + dy * dy + dz * dz)


@nb.njit(**_FAST)
def _cells(W, P, N, part, xs, ys, normal_cos, plane_tol):
    """Where each pixel sits on the coarse lattice (columns ``xs``, rows ``ys``): ``kind``
    1 a lattice pixel (``idx`` its cell); otherwise ``idx`` the top-left corner of its
    cell, bilinear weights (tx, ty), and ``kind`` the bit mask (``<< 1``, so ≥ 2) of the
    corners that see the pixel's surface, set only where at least two do; 0 else.
    Depends on the G-buffer only, so it is computed once per resolution and stride."""
    n = P.shape[0]
    kind = np.zeros(n, np.int8)
    idx = np.zeros(n, np.int64)
    tx = np.zeros(n, np.float32)
    ty = np.zeros(n, np.float32)
    cw, ch = xs.shape[0], ys.shape[0]
    if cw < 2 or ch < 2:
        return kind, idx, tx, ty
    s = xs[1] - xs[0]
    for px in range(n):
        if part[px] < 0:
            continue
        y = px // W
        x = px - y * W
        i = min(x // s, cw - 2)
        k = min(y // s, ch - 2)
        cx = i if x == xs[i] else (i + 1 if x == xs[i + 1] else -1)
        cy = k if y == ys[k] else (k + 1 if y == ys[k + 1] else -1)
        if cx >= 0 and cy >= 0:
            kind[px] = 1
            idx[px] = cy * cw + cx
            continue
        mask, count = 0, 0
        for dk in range(2):
            for di in range(2):
                if _coherent(px, ys[k + dk] * W + xs[i + di], P, N, part, normal_cos, plane_tol):
                    mask |= 1 << (2 * dk + di)
                    count += 1
        if count >= 2:
            kind[px] = mask << 1
            idx[px] = k * cw + i
            tx[px] = (x - xs[i]) / (xs[i + 1] - xs[i])
            ty[px] = (y - ys[k]) / (ys[k + 1] - ys[k])
    return kind, idx, tx, ty


@nb.njit(inline="always", **_FAST)
def _unreached(px, j, P, N, pos, dirs, size, area):
    """Visibility for a pixel whose lattice corners the light did not reach (they face
    away from it, or lie behind an area emitter): 0 — nothing to shade — when the pixel
    cannot receive light either; −1 (trace it) when it might, as at a curved or noisy
    surface's terminator. For an area light: in front of the emitter's plane and facing
    some point within the emitter's half-diagonal of its centre."""
    wx, wy, wz = pos[j, 0] - P[px, 0], pos[j, 1] - P[px, 1], pos[j, 2] - P[px, 2]
    facing = N[px, 0] * wx + N[px, 1] * wy + N[px, 2] * wz
    if not area:
        return -1.0 if facing > 0 else 0.0
    front = -(wx * dirs[j, 0] + wy * dirs[j, 1] + wz * dirs[j, 2])
    return -1.0 if front > 0 and facing > -0.7072 * size[j] else 0.0


@nb.njit(**_FAST)
def _classify(a, b, cw, kind, idx, tx, ty, state, group_area, max_spread, P, N, pos, dirs, size, group_light):
    """Visibility ``(b − a, groups)`` of pixels a..b taken from the coarse lattice, −1 where
    it must be traced. A lattice pixel keeps its probe's answer. Another pixel looks at
    the corners of its cell that see its own surface (:func:`_cells`): a point/spot group
    needs all four and takes their answer when they agree; an area light needs two and
    takes the blend of their fractions, bilinear weights renormalised over those corners,
    when they differ by at most ``max_spread`` (a penumbra wide compared with a cell; an
    area light's visible fraction varies continuously, so half a cell next to a
    silhouette is enough, where a hard shadow's edge could hide). Where the light reached
    none of them, :func:`_unreached` decides."""
    nt = b - a
    ng = state.shape[1]
    vis = np.full((nt, ng), -1.0, np.float32)
    if state.shape[0] == 0:
        return vis
    for p in range(nt):
        px = a + p
        kd = kind[px]
        if kd == 0:
            continue
        c0 = idx[px]
        if kd == 1:
            for g in range(ng):
                vis[p, g] = state[c0, g] if state[c0, g] >= 0 else _unreached(px, group_light[g], P, N, pos, dirs,
                                                                                size, group_area[g])
            continue
        mask = kd >> 1
        wx, wy = tx[px], ty[px]
        w0 = (1 - wx) * (1 - wy) if mask & 1 else 0.0
        w1 = wx * (1 - wy) if mask & 2 else 0.0
        w2 = (1 - wx) * wy if mask & 4 else 0.0
        w3 = wx * wy if mask & 8 else 0.0
        wsum = w0 + w1 + w2 + w3
        m0, m1, m2, m3 = mask & 1 != 0, mask & 2 != 0, mask & 4 != 0, mask & 8 != 0
        for g in range(ng):
            if not group_area[g] and mask != 15:
                # a hard shadow often starts right at a silhouette: half a cell is not enough
                continue
            s0, s1, s2, s3 = state[c0, g], state[c0 + 1, g], state[c0 + cw, g], state[c0 + cw + 1, g]
            lo = min(min(s0 if m0 else 2.0, s1 if m1 else 2.0), min(s2 if m2 else 2.0, s3 if m3 else 2.0))
            hi = max(max(s0 if m0 else -2.0, s1 if m1 else -2.0), max(s2 if m2 else -2.0, s3 if m3 else -2.0))
            blend = w0 * s0 + w1 * s1 + w2 * s2 + w3 * s3
            if lo == hi:
                # the corners agree; where the light reached none of them (−1), see _unreached
                vis[p, g] = lo if lo >= 0 else _unreached(px, group_light[g], P, N, pos, dirs, size, group_area[g])
            elif lo >= 0 and group_area[g] and wsum > 0 and (
                    hi - lo <= (max_spread if lo > 0 and hi < 1 else 0.5 * max_spread)):
                # inside a penumbra; half the spread where the cell holds its edge (a corner
                # fully lit or in umbra), where the fraction has a kink
                vis[p, g] = blend / wsum
    return vis


# -- per tile: shade, and trace what the lattice could not decide ----------------------------------

@nb.njit(**_FAST)
def _tile_direct(a, vis, soa, soa32, P, N, Ks, sh, V, hit, jitter, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq,
                 gain, colour, r0, group_of, img):
    """Pixels a..a + len(vis): shade every (pixel, light) whose visibility ``vis`` knows
    (unshadowed lights: 1) straight into ``img``. This is the bulk of the arithmetic, so
    it runs light by light and sample by sample over the tile's pixels, branch-free, on
    the G-buffer's structure-of-arrays copy ``soa`` (rows Px Py Pz Nx Ny Nz jx jy Ar Ag Ab
    hit; ``soa32`` the normals in float32), where it vectorises; pairs left to tracing get 0 here. The specular term, on the
    few glossy pixels, is added by a second, scalar loop."""
    nt = vis.shape[0]
    b = a + nt
    Px, Py, Pz, Nx, Ny, Nz = soa[0, a:b], soa[1, a:b], soa[2, a:b], soa[3, a:b], soa[4, a:b], soa[5, a:b]
    jx, jy, Ar, Ag, Ab, H = soa[6, a:b], soa[7, a:b], soa[8, a:b], soa[9, a:b], soa[10, a:b], soa[11, a:b]
    acc = np.empty(nt)
    wgt = np.empty(nt)
    fx32, fy32, fz32 = np.empty(nt, np.float32), np.empty(nt, np.float32), np.empty(nt, np.float32)
    sp = np.empty(nt, np.int64)          # the glossy pixels
    n_sp = 0
    for p in range(nt):
        px = a + p
        if hit[px] and sh[px] > 0 and (Ks[px, 0] > 0 or Ks[px, 1] > 0 or Ks[px, 2] > 0):
            sp[n_sp] = p
            n_sp += 1
    acc32 = np.empty(nt, np.float32)
    Nx32, Ny32, Nz32 = soa32[0, a:b], soa32[1, a:b], soa32[2, a:b]
    inv_pi = 1.0 / np.pi
    for j in range(pos.shape[0]):
        g = group_of[j]
        c, qq, fo, gj = cls[j], q[j], falloff[j], gain[j]
        cx, cy, cz = pos[j, 0], pos[j, 1], pos[j, 2]
        dx, dy, dz = dirs[j, 0], dirs[j, 1], dirs[j, 2]
        ux, uy, uz = U[j, 0], U[j, 1], U[j, 2]
        vx, vy, vz = Vq[j, 0], Vq[j, 1], Vq[j, 2]
        co, irng = cos_outer[j], inv_rng[j]
        la = 1.0 if fo >= 1 else 0.0          # falloff (r0/r)^0, ^1 or ^2 as two optional factors
        lb = 1.0 if fo == 2 else 0.0
        spot = 1.0 if c == 1 else 0.0
        hard = 1.0 if irng <= 0 else 0.0
        for p in range(nt):
            wgt[p] = max(vis[p, g], 0.0) * H[p] if g >= 0 else H[p]
        if c != 2:
            for p in range(nt):
                wx, wy, wz = cx - Px[p], cy - Py[p], cz - Pz[p]
                ir = 1.0 / np.sqrt(max(wx * wx + wy * wy + wz * wz, 1e-300))
                cos_s = (Nx[p] * wx + Ny[p] * wy + Nz[p] * wz) * ir
                cd = -(wx * dx + wy * dy + wz * dz) * ir
                t = min(max((cd - co) * irng, 0.0), 1.0)
                cone = hard * (1.0 if cd >= co else 0.0) + (1.0 - hard) * t * t
                kk = r0 * ir - 1.0
                acc[p] = max(cos_s, 0.0) * (1.0 + spot * (cone - 1.0)) * (1.0 + la * kk) * (1.0 + lb * kk)
        else:
            half = 0.5 * qq
            for p in range(nt):              # vector to the first sample, per pixel (its jitter)
                sa, sb = jx[p] - half, jy[p] - half
                fx32[p] = cx + sa * ux + sb * vx - Px[p]
                fy32[p] = cy + sa * uy + sb * vy - Py[p]
                fz32[p] = cz + sa * uz + sb * vz - Pz[p]
            # float32 here: twice the lanes for the loop that dominates an area light's cost
            zero, one, tiny = np.float32(0.0), np.float32(1.0), np.float32(1e-30)
            r0f, laf, lbf = np.float32(r0), np.float32(la), np.float32(lb)
            dxf, dyf, dzf = np.float32(dx), np.float32(dy), np.float32(dz)
            for p in range(nt):
                acc32[p] = zero
            for row in range(qq):
                for col in range(qq):
                    ox = np.float32(row * vx + col * ux)
                    oy = np.float32(row * vy + col * uy)
                    oz = np.float32(row * vz + col * uz)
                    for p in range(nt):
                        wx, wy, wz = fx32[p] + ox, fy32[p] + oy, fz32[p] + oz
                        ir = one / np.sqrt(max(wx * wx + wy * wy + wz * wz, tiny))
                        ir2 = ir * ir
                        kk = r0f * ir - one
                        acc32[p] += (max(Nx32[p] * wx + Ny32[p] * wy + Nz32[p] * wz, zero)
                                     * max(-(wx * dxf + wy * dyf + wz * dzf), zero)
                                     * ir2 * (one + laf * kk) * (one + lbf * kk))
            for p in range(nt):
                acc[p] = acc32[p]
        k0, k1, k2 = colour[j, 0] * inv_pi * gj, colour[j, 1] * inv_pi * gj, colour[j, 2] * inv_pi * gj
        for p in range(nt):
            e = acc[p] * wgt[p]
            img[j, a + p, 0] = k0 * e * Ar[p]
            img[j, a + p, 1] = k1 * e * Ag[p]
            img[j, a + p, 2] = k2 * e * Ab[p]
        # the specular term where the material has one (few pixels; scalar)
        for i in range(n_sp):
            p = sp[i]
            px = a + p
            if wgt[p] <= 0:
                continue
            bx, by, bz = _first(j, px, P, jitter, pos, cls, q, U, Vq)
            sv = 0.0
            for row in range(qq):
                for col in range(qq):
                    wx = bx + row * vx + col * ux
                    wy = by + row * vy + col * uy
                    wz = bz + row * vz + col * uz
                    e, ir = _irradiance(wx, wy, wz, Nx[p], Ny[p], Nz[p], c, dx, dy, dz, co, irng, fo, gj, r0)
                    if e > 0:
                        sv += _spec(px, N, V, sh, wx * ir, wy * ir, wz * ir, e)
            for ch in range(3):
                img[j, px, ch] += colour[j, ch] * wgt[p] * sv * Ks[px, ch]


@nb.njit(**_FAST)
def _tile_pass1(a, vis, P, N, Ks, sh, V, hit, jitter, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq, gain,
                samples, r0, group_of, ls_unit, deferred, n_units, eps, origin):
    """Pixels a..a + len(vis), the (pixel, light) *pairs* the lattice left undecided: each
    keeps the unshadowed E and S of its light's samples (entries ``off[i]..off[i + 1]``),
    and pass 1's shadow rays are made, one per needed (pixel, visibility unit); deferred
    area samples wait for pass 2.

    ``ray_of[entry]``: ≥ 0 the ray deciding visibility, −1 visible (or no contribution),
    −3 deferred to pass 2. ``ls_unit`` and ``deferred`` are indexed by light-sample, whose
    first index per light is ``ls0`` (here recomputed as the prefix sum of ``samples``).
    """
    nt = vis.shape[0]
    m = pos.shape[0]
    n_pairs, n_entries = 0, 0
    for p in range(nt):
        if not hit[a + p]:
            continue
        for j in range(m):
            g = group_of[j]
            if g >= 0 and vis[p, g] < 0:
                n_pairs += 1
                n_entries += samples[j]
    ls0 = np.zeros(m, np.int64)
    for j in range(1, m):
        ls0[j] = ls0[j - 1] + samples[j - 1]
    pair_px = np.empty(n_pairs, np.int64)
    pair_light = np.empty(n_pairs, np.int64)
    off = np.empty(n_pairs + 1, np.int64)
    E = np.zeros(n_entries, np.float32)
    S = np.zeros(n_entries, np.float32)
    ray_of = np.full(n_entries, -1, np.int32)
    O = np.empty((n_entries, 3), np.float32)
    D = np.empty((n_entries, 3), np.float32)
    T = np.empty(n_entries, np.float32)
    unit_ray = np.full(max(n_units, 1), -1, np.int64)
    nr, i, en = 0, 0, 0
    for p in range(nt):
        px = a + p
        if not hit[px]:
            continue
        fresh = True
        spec = sh[px] > 0 and (Ks[px, 0] > 0 or Ks[px, 1] > 0 or Ks[px, 2] > 0)
        Nx, Ny, Nz = N[px, 0], N[px, 1], N[px, 2]
        for j in range(m):
            g = group_of[j]
            if g < 0 or vis[p, g] >= 0:
                continue
            if fresh:                        # a new pixel: its units have no ray yet
                for u in range(n_units):
                    unit_ray[u] = -1
                fresh = False
            pair_px[i], pair_light[i], off[i] = px, j, en
            i += 1
            # per-light values hoisted out of the loop over the q × q samples
            c, qq, fo, gj = cls[j], q[j], falloff[j], gain[j]
            dx, dy, dz = dirs[j, 0], dirs[j, 1], dirs[j, 2]
            ux, uy, uz = U[j, 0], U[j, 1], U[j, 2]
            vx, vy, vz = Vq[j, 0], Vq[j, 1], Vq[j, 2]
            co, irng = cos_outer[j], inv_rng[j]
            bx, by, bz = _first(j, px, P, jitter, pos, cls, q, U, Vq)
            for row in range(qq):
                rx, ry, rz = bx + row * vx, by + row * vy, bz + row * vz
                for col in range(qq):
                    k = row * qq + col
                    wx, wy, wz = rx + col * ux, ry + col * uy, rz + col * uz
                    e, ir = _irradiance(wx, wy, wz, Nx, Ny, Nz, c, dx, dy, dz, co, irng, fo, gj, r0)
                    if e <= 0:
                        continue
                    E[en + k] = e
                    if spec:
                        S[en + k] = _spec(px, N, V, sh, wx * ir, wy * ir, wz * ir, e)
                    ls = ls0[j] + k
                    if deferred[ls]:
                        ray_of[en + k] = -3
                        continue
                    u = ls_unit[ls]
                    if unit_ray[u] < 0:
                        _emit(px, wx, wy, wz, P, N, eps, origin, O, D, T, nr)
                        unit_ray[u] = nr
                        nr += 1
                    ray_of[en + k] = unit_ray[u]
            en += samples[j]
    off[n_pairs] = en
    return pair_px, pair_light, off, E, S, ray_of, O[:nr], D[:nr], T[:nr]


@nb.njit(**_FAST)
def _tile_pass2(pair_px, pair_light, off, P, N, jitter, pos, cls, q, U, Vq, ray_of, occ, n0, eps, origin):
    """Adaptive area shadows: where an area light's (≥ 2) corner samples agree at a pixel,
    its deferred samples take their visibility (−1 visible, −2 occluded); elsewhere they
    get rays (indices from n0 on)."""
    cap = 0
    for e in range(ray_of.shape[0]):
        if ray_of[e] == -3:
            cap += 1
    O = np.empty((cap, 3), np.float32)
    D = np.empty((cap, 3), np.float32)
    T = np.empty(cap, np.float32)
    nr = 0
    for i in range(pair_px.shape[0]):
        j = pair_light[i]
        if cls[j] != 2:
            continue
        px = pair_px[i]
        pending = False
        n_vis, n_occ = 0, 0
        for e in range(off[i], off[i + 1]):
            r = ray_of[e]
            if r == -3:
                pending = True
            elif r >= 0:
                if occ[r] == 0:
                    n_occ += 1
                else:
                    n_vis += 1
        if not pending:
            continue
        agree = (n_vis + n_occ >= 2) and (n_vis == 0 or n_occ == 0)
        bx, by, bz = _first(j, px, P, jitter, pos, cls, q, U, Vq)
        for e in range(off[i], off[i + 1]):
            if ray_of[e] != -3:
                continue
            if agree:
                ray_of[e] = -1 if n_vis > 0 else -2
            else:
                k = e - off[i]
                row = k // q[j]
                col = k - row * q[j]
                _emit(px, bx + row * Vq[j, 0] + col * U[j, 0], by + row * Vq[j, 1] + col * U[j, 1],
                      bz + row * Vq[j, 2] + col * U[j, 2], P, N, eps, origin, O, D, T, nr)
                ray_of[e] = n0 + nr
                nr += 1
    return O[:nr], D[:nr], T[:nr]


@nb.njit(**_FAST)
def _tile_combine(pair_px, pair_light, off, E, S, A, Ks, colour, ray_of, occ, img):
    """img[j, px] = colour · Σ_visible samples (E · A/π + S · Ks) for the traced pairs."""
    inv_pi = 1.0 / np.pi
    for i in range(pair_px.shape[0]):
        px, j = pair_px[i], pair_light[i]
        acc = 0.0
        sacc = 0.0
        for e in range(off[i], off[i + 1]):
            if E[e] <= 0:
                continue
            r = ray_of[e]
            if r == -2 or (r >= 0 and occ[r] == 0):
                continue
            acc += E[e]
            sacc += S[e]
        for c in range(3):
            img[j, px, c] = colour[j, c] * (acc * A[px, c] * inv_pi + sacc * Ks[px, c])
