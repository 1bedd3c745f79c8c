"""The shadow lattice: probe shadows every ``stride`` pixels, and decide from the probes
what need not be traced per pixel (see :mod:`._render` for where it sits in the renderer).

At 512 × 400 a light's shadow rays outnumbered the primary rays, so they — not the primary
hits the renderer shares between lights — were most of a light's cost. The lattice probes
one ray per point/spot position and an area light's four corner samples every ``stride``
pixels (all samples where the corners disagree). A pixel inside a lattice cell takes its
shadows from the corners that see its own surface when they agree — an area light's
visible fraction blended where the corners differ little — and everything else is traced
per pixel. The lattice's geometry depends on the G-buffer only and is cached on it.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ._kernels import _FAST, _emit, _first, _irradiance
from ._pool import occluded, pool, threads

__all__ = ["auto_stride", "lattice_state", "COHERENT_COS", "COHERENT_PLANE", "MAX_SPREAD"]

#: lattice cells interpolate visibility only across one surface: corners on the pixel's scene
#: part, normals within ~18° of its normal (a tessellated curve's facets pass, a box's edge
#: does not), and within 25 % of their distance off its tangent plane (a part seen in front of
#: itself does not pass)
COHERENT_COS = 0.95
COHERENT_PLANE = 0.25
#: an area light's visible fraction is blended across a cell only where the corners differ by
#: at most this much (a penumbra at least ~2 cells wide); sharper ones are traced per pixel
MAX_SPREAD = 0.5


def auto_stride(width: int) -> int:
    """Lattice spacing of the coarse shadow pass: 1 (every pixel traced) below 256 pixels
    wide — thumbnails and output vectors stay exact — then one probe every width/128 pixels
    (4 at 512 × 400)."""
    return max(1, min(4, width // 128))


_NONE = (0, np.zeros(0, np.int8), np.zeros(0, np.int64), np.zeros(0, np.float32), np.zeros(0, np.float32))


def lattice_state(tracer, G, K, r0, group_light, group_area, stride: int, eps, origin):
    """Probe the coarse lattice: its geometry (cached on the G-buffer) and its state
    ``(cells, groups)``; an empty state (every pixel traced) at stride 1 or when no light
    casts shadows."""
    if stride <= 1 or len(group_light) == 0:
        return (*_NONE, np.zeros((0, len(group_light)), np.float32))
    key = ("lattice", stride)
    if key not in G.cache:
        W, H = G.width, G.height
        xs = np.unique(np.r_[np.arange(0, W, stride), W - 1]).astype(np.int64)
        ys = np.unique(np.r_[np.arange(0, H, stride), H - 1]).astype(np.int64)
        cpx = (ys[:, None] * W + xs[None, :]).ravel()
        G.cache[key] = (len(xs), cpx, *_cells(W, G.P, G.N, G.part, xs, ys, COHERENT_COS, COHERENT_PLANE))
    cw, cpx, kind, idx, tx, ty = G.cache[key]
    scene = tracer.scene
    counts = []

    def probe(ab):                       # one band of lattice rows, on the thread pool
        c = cpx[ab[0]:ab[1]]
        ray, O, D, T, Wt = _probe(c, G.P, G.N, G.hit, G.jitter, *K, r0, group_light, eps, origin)
        occ = occluded(scene, O, D, T)
        state, start, end, wvis, wall, O2, D2, T2, W2 = _probe_more(c, G.P, G.N, G.jitter, *K, r0, group_light, ray,
                                                                     occ, Wt, eps, origin)
        _probe_finish(state, start, end, wvis, wall, W2, occluded(scene, O2, D2, T2))
        counts.append(len(O) + len(O2))
        return state

    rows = np.linspace(0, len(cpx) // cw, 2 * threads() + 1).astype(int) * cw
    state = np.concatenate(list(pool().map(probe, zip(rows[:-1], rows[1:]))))
    tracer.rays += int(sum(counts))
    if group_area.any():
        state = _smooth(state, cpx, cw, G.part, G.N, group_area, COHERENT_COS, MAX_SPREAD)
    return cw, kind, idx, tx, ty, state


@nb.njit(inline="always", **_FAST)
def _lattice_sample(px, j, row, col, P, N, jitter, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq, gain, r0):
    """Unshadowed irradiance of sample (row, col) of area light j at lattice pixel px, and
    the vector to it — the sample the per-pixel path would trace there."""
    bx, by, bz = _first(j, px, P, jitter, pos, cls, q, U, Vq)
    wx = bx + row * Vq[j, 0] + col * U[j, 0]
    wy = by + row * Vq[j, 1] + col * U[j, 1]
    wz = bz + row * Vq[j, 2] + col * U[j, 2]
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
                    if not _same_part_and_facing(pc, cpx[n], N, part, normal_cos):
                        continue
                    w = (2.0 - abs(dx)) * (2.0 - abs(dy))
                    acc += w * sn
                    wsum += w
            out[c, g] = acc / wsum
    return out


@nb.njit(inline="always", **_FAST)
def _same_part_and_facing(a, b, N, part, normal_cos):
    """Do pixels a and b see the same scene part, with normals within ``normal_cos``?"""
    return part[a] == part[b] and N[a, 0] * N[b, 0] + N[a, 1] * N[b, 1] + N[a, 2] * N[b, 2] >= normal_cos


@nb.njit(inline="always", **_FAST)
def _coherent(px, cp, P, N, part, normal_cos, plane_tol):
    """Does coarse pixel cp see the same surface as px (same scene part, normals close, cp
    near px's tangent plane)? Interpolating visibility across a silhouette or a crease is
    not safe."""
    if not _same_part_and_facing(px, cp, N, part, normal_cos):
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
    when they differ by at most ``max_spread`` and all lie inside the penumbra (a penumbra
    wide compared with a cell; an area light's visible fraction varies continuously, so
    half a cell next to a silhouette is enough, where a hard shadow's edge could hide).
    Where the light reached none of them, :func:`_unreached` decides."""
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
            elif group_area[g] and lo > 0 and hi < 1 and hi - lo <= max_spread and wsum > 0:
                # inside a penumbra. A cell holding its edge (a corner fully lit or in umbra,
                # the others not) is traced: blending there cuts the penumbra's faint tail at
                # cell borders, a visible 4-pixel staircase
                vis[p, g] = blend / wsum
    return vis
