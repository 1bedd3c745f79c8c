"""The shadow lattice: probe shadows every ``stride`` pixels, and decide from the probes
what need not be traced per pixel (see :mod:`._render` for where it sits in the renderer).

At 512 × 400 a light's shadow rays outnumbered the primary rays, so they — not the primary
hits the renderer shares between lights — were most of a light's cost. The lattice probes
one ray per point/spot position and an area light's four corner samples every ``stride``
pixels (all samples where the corners disagree). A pixel inside a lattice cell takes its
shadows from the corners that see its own surface when they agree — an area light's
visible fraction blended where the corners differ little — and everything else is traced
per pixel. An area light's cells that cannot be blended, most often those holding a
penumbra's edge, are refined first: a fine level at half the stride probes their other
points, and blends edge cells too (within :data:`FINE_SPREAD`). The lattice's geometry
depends on the G-buffer only and is cached on it.
"""
from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from ._kernels import _first, _irradiance, _ray, _ray_buffers
from ._pool import _FAST, each_span, occluded, pool, spans, threads

__all__ = ["auto_stride", "lattice_state", "probe_chunk", "Level", "COHERENT_COS", "COHERENT_PLANE", "MAX_SPREAD",
           "FINE_SPREAD"]

#: lattice cells interpolate visibility only across one surface: corners on the pixel's scene
#: part, normals within ~18° of its normal (a tessellated curve's facets pass, a box's edge
#: does not), and within 25 % of their distance off its tangent plane (a part seen in front of
#: itself does not pass)
COHERENT_COS = 0.95
COHERENT_PLANE = 0.25
#: an area light's visible fraction is blended across a cell only where the corners differ by
#: at most this much (a penumbra at least ~2 cells wide); sharper ones are traced per pixel
MAX_SPREAD = 0.5
#: on the fine level (half the stride) cells holding the penumbra's edge are blended too,
#: where the corners differ by at most this much: bilinear blending across the edge's kink
#: is then off by at most an eighth of full light (two samples' weight of 16), about what
#: the 16 samples' own noise is there. Measured against a converged reference (144 samples
#: per pixel, 24 gallery lights of the demo room), on the pixels it decides, 0.5 is 10 %
#: closer than tracing them with 16 samples and 6 % closer than 0.25 was, and takes 15 %
#: fewer of an area light's rays than 0.25 (1.0 would be further off than 0.25)
FINE_SPREAD = 0.5


def auto_stride(width: int) -> int:
    """Lattice spacing of the coarse shadow pass: 1 (every pixel traced) below 256 pixels
    wide — thumbnails and output vectors stay exact — then one probe every width/128 pixels
    (4 at 512 × 400)."""
    return max(1, min(4, width // 128))


#: the state of a lattice pixel a finer level did not probe
UNPROBED = -2.0


class Level(NamedTuple):
    """One level of the lattice: ``cw`` columns, where each pixel sits on it (:func:`_cells`),
    the visible fraction ``state (points, groups)`` of its probed points, the answer of each
    cell whose four corners agree (``uniform``, :func:`_uniform`), and how far
    :func:`_classify` blends an area light's corners there (``max_spread``; ``edges``:
    also in cells holding a penumbra's edge)."""

    cw: int
    kind: np.ndarray
    idx: np.ndarray
    tx: np.ndarray
    ty: np.ndarray
    state: np.ndarray
    uniform: np.ndarray
    max_spread: float
    edges: bool


def _level(cw, kind, idx, tx, ty, state, max_spread, edges) -> Level:
    uniform = np.full(state.shape, MIXED, np.float32)
    each_span(max(len(state) - cw - 1, 0), lambda a, b: _uniform(a, b, state, cw, uniform))
    return Level(cw, kind, idx, tx, ty, state, uniform, max_spread, edges)


#: a cell whose corners do not all agree on a visible fraction (:func:`_uniform`)
MIXED = -3.0


@nb.njit(**_FAST)
def _uniform(a, b, state, cw, out):
    """``out (points, groups)``, cells a..b: for the cell whose top-left corner is each
    lattice point, the visible fraction its four corners agree on, else left
    :data:`MIXED` (they differ, one was not probed, or the light reached none of them).
    Most cells are uniform, so :func:`_classify` decides their pixels from one value
    instead of four corners."""
    ng = state.shape[1]
    for c in range(a, b):
        for g in range(ng):
            s0 = state[c, g]
            if s0 >= 0 and state[c + 1, g] == s0 and state[c + cw, g] == s0 and state[c + cw + 1, g] == s0:
                out[c, g] = s0


def _axis(n: int, stride: int) -> np.ndarray:
    return np.unique(np.r_[np.arange(0, n, stride), n - 1]).astype(np.int64)


def _geometry(G, stride: int):
    """Columns, rows, pixels and :func:`_cells` of the lattice every ``stride`` pixels,
    cached on the G-buffer."""
    key = ("lattice", stride)
    if key not in G.cache:
        xs, ys = _axis(G.width, stride), _axis(G.height, stride)
        cpx = (ys[:, None] * G.width + xs[None, :]).ravel()
        cells = (np.zeros(G.n, np.int8), np.zeros(G.n, np.int64), np.zeros(G.n, np.float32), np.zeros(G.n, np.float32))
        each_span(G.n, lambda a, b: _cells(a, b, G.width, G.P, G.N, G.part, xs, ys, COHERENT_COS, COHERENT_PLANE,
                                           *cells))
        G.cache[key] = (xs, ys, cpx, *cells)
    return G.cache[key]


def lattice_state(tracer, G, K, r0, group_light, group_area, stride: int, eps, origin) -> tuple[Level, ...]:
    """Probe the lattice, coarse level first, and return its levels (none — every pixel
    traced — at stride 1 or when no light casts shadows).

    An area light's cells that the coarse level cannot blend — its corners disagree and
    are not all inside the penumbra within ``MAX_SPREAD``, most often a cell holding the
    penumbra's edge — are refined: a second level at half the stride probes their other
    points (an even stride ≥ 4)."""
    ng = len(group_light)
    if stride <= 1 or ng == 0:
        return ()
    xs, ys, cpx, kind, idx, tx, ty = _geometry(G, stride)
    nc = len(cpx)
    # pixel-major pairs: every chunk of the pool gets the same mix of lights
    state = _probe_pairs(tracer, G, K, r0, group_light, np.repeat(cpx, ng), np.tile(np.arange(ng), nc), eps,
                         origin).reshape(nc, ng)
    if group_area.any():
        raw, state = state, state.copy()
        each_span(nc, lambda a, b: _smooth(a, b, raw, cpx, len(xs), G.part, G.N, group_area, COHERENT_COS,
                                           MAX_SPREAD, state))
    levels = (_level(len(xs), kind, idx, tx, ty, state, MAX_SPREAD, False),)
    if stride < 4 or stride % 2 or not group_area.any():
        return levels
    xs2, ys2, cpx2, kind2, idx2, tx2, ty2 = _geometry(G, stride // 2)
    fx, fy = np.searchsorted(xs2, xs), np.searchsorted(ys2, ys)
    state2 = np.full((len(cpx2), ng), UNPROBED, np.float32)
    state2[(fy[:, None] * len(xs2) + fx[None, :]).ravel()] = state
    pf, pg = _to_refine(state, len(xs), fx, fy, len(xs2), state2, group_area, MAX_SPREAD)
    if len(pf):
        state2[pf, pg] = _probe_pairs(tracer, G, K, r0, group_light, cpx2[pf], pg, eps, origin)
    return levels + (_level(len(xs2), kind2, idx2, tx2, ty2, state2, FINE_SPREAD, True),)


def probe_chunk(scene, G, K, r0, group_light, pc, pg, eps, origin, adaptive: bool = True):
    """Visible fraction ``(pairs,)`` of each (pixel ``pc``, group ``pg``) pair on the
    calling thread, and the number of rays it took (:func:`_probe`, :func:`_probe_more`,
    :func:`_probe_finish`): 1 or 0 for a point/spot group; for an area light Σ visible E /
    Σ E over its samples, all of them traced only where its four corner samples disagree
    (every sample when not ``adaptive``); −1 where nothing contributes."""
    ray, O, D, T, Wt = _probe(pc, pg, G.P, G.N, G.hit, G.jitter, *K, r0, group_light, eps, origin)
    occ = occluded(scene, O, D, T)
    state, start, end, wvis, wall, O2, D2, T2, W2 = _probe_more(pc, pg, G.P, G.N, G.jitter, *K, r0, group_light,
                                                                 ray, occ, Wt, eps, origin, adaptive)
    _probe_finish(state, start, end, wvis, wall, W2, occluded(scene, O2, D2, T2))
    return state, len(O) + len(O2)


def _probe_pairs(tracer, G, K, r0, group_light, pc, pg, eps, origin) -> np.ndarray:
    """:func:`probe_chunk` of the lattice's (pixel, group) pairs, in chunks over the pool —
    six per thread: a penumbra's pairs cost four times the others and cluster in the
    image, and with two per thread the threads were busy 1.7 of 2 cores' time, 1.8–1.9
    with six."""
    scene = tracer.scene
    counts = []

    def probe(ab):
        state, n = probe_chunk(scene, G, K, r0, group_light, pc[ab[0]:ab[1]], pg[ab[0]:ab[1]], eps, origin)
        counts.append(n)
        return state

    state = np.concatenate(list(pool().map(probe, spans(len(pc), 6 * threads()))))
    tracer.rays += int(sum(counts))
    return state


@nb.njit(**_FAST)
def _to_refine(state, cw, fx, fy, cw2, state2, group_area, max_spread):
    """The (fine point, area group) pairs to probe: the fine points not probed yet of every
    coarse cell whose corners disagree and cannot be blended (see :func:`_classify`).
    Marks them in ``state2`` (−3) so that neighbouring cells list each once."""
    ch = state.shape[0] // cw
    cap = 0
    for g in range(state.shape[1]):
        if group_area[g]:
            cap += state2.shape[0]
    pf = np.empty(cap, np.int64)
    pg = np.empty(cap, np.int64)
    n = 0
    for g in range(state.shape[1]):
        if not group_area[g]:
            continue
        for k in range(ch - 1):
            for i in range(cw - 1):
                c = k * cw + i
                s0, s1, s2, s3 = state[c, g], state[c + 1, g], state[c + cw, g], state[c + cw + 1, g]
                lo, hi = min(min(s0, s1), min(s2, s3)), max(max(s0, s1), max(s2, s3))
                if lo == hi or (lo > 0 and hi < 1 and hi - lo <= max_spread):
                    continue
                for y in range(fy[k], fy[k + 1] + 1):
                    for x in range(fx[i], fx[i + 1] + 1):
                        f = y * cw2 + x
                        if state2[f, g] == UNPROBED:
                            state2[f, g] = -3.0
                            pf[n] = f
                            pg[n] = g
                            n += 1
    return pf[:n], pg[:n]


@nb.njit(inline="always", **_FAST)
def _area_sample(bx, by, bz, row, col, ux, uy, uz, vx, vy, vz, Nx, Ny, Nz, dx, dy, dz, fo, gj, r0):
    """Unshadowed irradiance from sample (row, col) of an area light (sample 0 at b, strata
    U and V) at a surface point with normal N, 1/distance, and the vector to it. Scalars
    only (see :mod:`._kernels`)."""
    wx, wy, wz = bx + row * vx + col * ux, by + row * vy + col * uy, bz + row * vz + col * uz
    e, ir = _irradiance(wx, wy, wz, Nx, Ny, Nz, 2, dx, dy, dz, 0.0, 0.0, fo, gj, r0)
    return e, ir, wx, wy, wz


@nb.njit(**_FAST)
def _probe(pc, pg, P, N, hit, jitter, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq, gain, r0,
           group_light, eps, origin):
    """Probe rays of the (lattice pixel ``pc[k]``, visibility group ``pg[k]``) pairs.

    A point/spot group gets one ray wherever the surface faces its position — whether a
    particular light of the group lights the pixel (its cone) does not enter, so a group's
    probe is the same however lights are grouped. An area light gets its four corner
    samples where they contribute. ``ray[k, s]``: ray index, −1 none; ``Wt`` each ray's
    unshadowed irradiance (the weight of its sample in the visible fraction).
    """
    npair = pc.shape[0]
    ray = np.full((npair, 4), -1, np.int32)
    cap = npair * 4
    O, D, T = _ray_buffers(cap)
    Wt = np.empty(cap)
    ox, oy, oz = origin[0], origin[1], origin[2]
    nr = 0
    for k in range(npair):
        px = pc[k]
        if not hit[px]:
            continue
        j = group_light[pg[k]]
        Px, Py, Pz, Nx, Ny, Nz = P[px, 0], P[px, 1], P[px, 2], N[px, 0], N[px, 1], N[px, 2]
        bx, by, bz = pos[j, 0] - Px, pos[j, 1] - Py, pos[j, 2] - Pz
        if cls[j] != 2:
            if Nx * bx + Ny * by + Nz * bz > 0:
                O[nr, 0], O[nr, 1], O[nr, 2], D[nr, 0], D[nr, 1], D[nr, 2], T[nr] = _ray(
                    Px, Py, Pz, Nx, Ny, Nz, bx, by, bz, 1.0 / np.sqrt(bx * bx + by * by + bz * bz), eps, ox, oy, oz)
                ray[k, 0] = nr
                Wt[nr] = 1.0
                nr += 1
            continue
        ux, uy, uz, vx, vy, vz = U[j, 0], U[j, 1], U[j, 2], Vq[j, 0], Vq[j, 1], Vq[j, 2]
        bx, by, bz = _first(True, 0.5 * q[j], jitter[px, 0], jitter[px, 1], bx, by, bz, ux, uy, uz, vx, vy, vz)
        last = q[j] - 1
        for s in range(4 if last > 0 else 1):
            e, ir, wx, wy, wz = _area_sample(bx, by, bz, last if s >= 2 else 0, last if s % 2 == 1 else 0, ux, uy,
                                             uz, vx, vy, vz, Nx, Ny, Nz, dirs[j, 0], dirs[j, 1], dirs[j, 2],
                                             falloff[j], gain[j], r0)
            if e > 0:
                O[nr, 0], O[nr, 1], O[nr, 2], D[nr, 0], D[nr, 1], D[nr, 2], T[nr] = _ray(
                    Px, Py, Pz, Nx, Ny, Nz, wx, wy, wz, ir, eps, ox, oy, oz)
                ray[k, s] = nr
                Wt[nr] = e
                nr += 1
    return ray, O[:nr], D[:nr], T[:nr], Wt[:nr]


@nb.njit(**_FAST)
def _probe_more(pc, pg, P, N, jitter, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq, gain, r0,
                group_light, ray, occ, Wt, eps, origin, adaptive):
    """Visible fraction of every (lattice pixel, group) pair from the probes: ``state`` 1
    or 0 where the probes agree, −1 where nothing contributes. Where an area light's
    corners disagree (or not all contribute) its other contributing samples get rays
    ``[start, end)`` (weights ``W2``); :func:`_probe_finish` then makes the fraction — of
    the unshadowed irradiance, Σ visible E / Σ E, which is what a pixel's unshadowed sum
    is multiplied by."""
    npair = pc.shape[0]
    state = np.full(npair, -1.0, np.float32)
    start = np.zeros(npair, np.int64)
    end = np.zeros(npair, np.int64)
    wvis = np.zeros(npair)
    wall = np.zeros(npair)
    cap = 0
    for k in range(npair):
        j = group_light[pg[k]]
        if cls[j] == 2 and q[j] > 1 and ray[k, 0] + ray[k, 1] + ray[k, 2] + ray[k, 3] > -4:
            cap += q[j] * q[j] - 4
    O, D, T = _ray_buffers(cap)
    W2 = np.empty(cap)
    ox, oy, oz = origin[0], origin[1], origin[2]
    nr = 0
    for k in range(npair):
        px = pc[k]
        j = group_light[pg[k]]
        n, v, wv, wa = 0, 0, 0.0, 0.0
        for s in range(4):
            r = ray[k, s]
            if r >= 0:
                n += 1
                wa += Wt[r]
                if occ[r] != 0:
                    v += 1
                    wv += Wt[r]
        if n == 0:
            continue
        if cls[j] != 2 or q[j] == 1 or (adaptive and n == 4 and (v == 0 or v == 4)):
            state[k] = wv / wa
            continue
        start[k] = nr
        Px, Py, Pz, Nx, Ny, Nz = P[px, 0], P[px, 1], P[px, 2], N[px, 0], N[px, 1], N[px, 2]
        ux, uy, uz, vx, vy, vz = U[j, 0], U[j, 1], U[j, 2], Vq[j, 0], Vq[j, 1], Vq[j, 2]
        dx, dy, dz, fo, gj = dirs[j, 0], dirs[j, 1], dirs[j, 2], falloff[j], gain[j]
        bx, by, bz = _first(True, 0.5 * q[j], jitter[px, 0], jitter[px, 1], pos[j, 0] - Px, pos[j, 1] - Py,
                            pos[j, 2] - Pz, ux, uy, uz, vx, vy, vz)
        last = q[j] - 1
        for row in range(q[j]):
            for col in range(q[j]):
                if (row == 0 or row == last) and (col == 0 or col == last):
                    continue
                e, ir, wx, wy, wz = _area_sample(bx, by, bz, row, col, ux, uy, uz, vx, vy, vz, Nx, Ny, Nz, dx, dy, dz,
                                                 fo, gj, r0)
                if e > 0:
                    O[nr, 0], O[nr, 1], O[nr, 2], D[nr, 0], D[nr, 1], D[nr, 2], T[nr] = _ray(
                        Px, Py, Pz, Nx, Ny, Nz, wx, wy, wz, ir, eps, ox, oy, oz)
                    W2[nr] = e
                    nr += 1
        end[k] = nr
        wvis[k] = wv
        wall[k] = wa
    return state, start, end, wvis, wall, O[:nr], D[:nr], T[:nr], W2[:nr]


@nb.njit(**_FAST)
def _probe_finish(state, start, end, wvis, wall, W2, occ):
    for k in range(state.shape[0]):
        if end[k] == start[k] and wall[k] == 0:
            continue
        wv, wa = wvis[k], wall[k]
        for r in range(start[k], end[k]):
            wa += W2[r]
            if occ[r] != 0:
                wv += W2[r]
        if wa > 0:
            state[k] = wv / wa


@nb.njit(**_FAST)
def _smooth(a, b, state, cpx, cw, part, N, group_area, normal_cos, max_step, out):
    """Denoised copy of an area light's lattice fractions inside penumbrae.

    Each lattice fraction comes from one pixel's 16 jittered samples, and blending noisy
    corners would show as 4-pixel blotches; so inside a penumbra (0 < fraction < 1) it is
    replaced by the [1 2 1] ⊗ [1 2 1] average of the lattice neighbours on the same
    surface (same part, normals close) that are inside the penumbra too, with a fraction
    within ``max_step`` of it. The average keeps a linear ramp as it is and leaves the
    penumbra's edges (fully lit, umbra) and steeper steps alone. Points a..b, into ``out``
    (a copy of ``state``)."""
    nc, ng = state.shape
    ch = nc // cw
    for g in range(ng):
        if not group_area[g]:
            continue
        for c in range(a, b):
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
                    if not _facing(part[pc] == part[pn], N[pc, 0], N[pc, 1], N[pc, 2], N[pn, 0], N[pn, 1], N[pn, 2],
                                   normal_cos):
                        continue
                    w = (2.0 - abs(dx)) * (2.0 - abs(dy))
                    acc += w * sn
                    wsum += w
            out[c, g] = acc / wsum


@nb.njit(inline="always", **_FAST)
def _facing(same_part, ax, ay, az, bx, by, bz, normal_cos):
    """Do two pixels see the same scene part, with normals a and b within ``normal_cos``?
    (Scalars only, as the kernels' helpers.)"""
    return same_part and ax * bx + ay * by + az * bz >= normal_cos


@nb.njit(**_FAST)
def _cells(a, b, W, P, N, part, xs, ys, normal_cos, plane_tol, kind, idx, tx, ty):
    """Where pixels a..b sit on the coarse lattice (columns ``xs``, rows ``ys``): ``kind``
    1 a lattice pixel (``idx`` its cell); otherwise ``idx`` the top-left corner of its
    cell, bilinear weights (tx, ty), and ``kind`` the bit mask (``<< 1``, so ≥ 2) of the
    corners that see the pixel's surface, set only where at least two do; 0 else.
    Depends on the G-buffer only, so it is computed once per resolution and stride (the
    arrays come zeroed)."""
    cw, ch = xs.shape[0], ys.shape[0]
    if cw < 2 or ch < 2:
        return
    s = xs[1] - xs[0]
    for px in range(a, b):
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
        # the corners that see the same surface as px: same part, normals close, near its
        # tangent plane (interpolating visibility across a silhouette or a crease is not safe)
        Px, Py, Pz, Nx, Ny, Nz = P[px, 0], P[px, 1], P[px, 2], N[px, 0], N[px, 1], N[px, 2]
        mask, count = 0, 0
        for dk in range(2):
            for di in range(2):
                cp = ys[k + dk] * W + xs[i + di]
                if not _facing(part[cp] == part[px], Nx, Ny, Nz, N[cp, 0], N[cp, 1], N[cp, 2], normal_cos):
                    continue
                dx, dy, dz = P[cp, 0] - Px, P[cp, 1] - Py, P[cp, 2] - Pz
                if abs(dx * Nx + dy * Ny + dz * Nz) <= plane_tol * np.sqrt(dx * dx + dy * dy + dz * dz):
                    mask |= 1 << (2 * dk + di)
                    count += 1
        if count >= 2:
            kind[px] = mask << 1
            idx[px] = k * cw + i
            tx[px] = (x - xs[i]) / (xs[i + 1] - xs[i])
            ty[px] = (y - ys[k]) / (ys[k + 1] - ys[k])


@nb.njit(inline="always", **_FAST)
def _unreached(wx, wy, wz, Nx, Ny, Nz, dx, dy, dz, size, area):
    """Visibility for a pixel whose lattice corners the light did not reach (they face
    away from it, or lie behind an area emitter): 0 — nothing to shade — when the pixel
    cannot receive light either; −1 (trace it) when it might, as at a curved or noisy
    surface's terminator. For an area light: in front of the emitter's plane (aim d) and
    facing some point within the emitter's half-diagonal of its centre (w: the vector to
    the centre, N the pixel's normal)."""
    facing = Nx * wx + Ny * wy + Nz * wz
    if not area:
        return -1.0 if facing > 0 else 0.0
    return -1.0 if -(wx * dx + wy * dy + wz * dz) > 0 and facing > -0.7072 * size else 0.0



@nb.njit(**_FAST)
def _classify(a, vis, cw, kind, idx, tx, ty, state, uniform, max_spread, edges, group_area, P, N, pos, dirs, size,
              group_light):
    """Fill in the visibility ``vis (pixels a.., groups)`` that one lattice level decides,
    where it is still −1 (to be traced). A lattice pixel keeps its probe's answer. Another
    pixel looks at the corners of its cell that see its own surface (:func:`_cells`): a
    point/spot group needs all four and takes their answer when they agree; an area light
    needs two and takes the blend of their fractions, bilinear weights renormalised over
    those corners, when they differ by at most ``max_spread`` and all lie inside the
    penumbra — or, with ``edges`` (the fine level), hold its edge too (an area light's
    visible fraction varies continuously, so half a cell next to a silhouette is enough,
    where a hard shadow's edge could hide). Where the light reached none of them,
    :func:`_unreached` decides; a corner this level did not probe decides nothing."""
    nt, ng = vis.shape
    if state.shape[0] == 0:
        return
    for p in range(nt):
        px = a + p
        kd = kind[px]
        if kd == 0:
            continue
        c0 = idx[px]
        Px, Py, Pz, Nx, Ny, Nz = P[px, 0], P[px, 1], P[px, 2], N[px, 0], N[px, 1], N[px, 2]
        if kd == 1:
            for g in range(ng):
                sc = state[c0, g]
                if vis[p, g] == -1 and sc >= -1:
                    j = group_light[g]
                    vis[p, g] = sc if sc >= 0 else _unreached(pos[j, 0] - Px, pos[j, 1] - Py, pos[j, 2] - Pz, Nx, Ny,
                                                              Nz, dirs[j, 0], dirs[j, 1], dirs[j, 2], size[j],
                                                              group_area[g])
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
            if vis[p, g] != -1:
                continue
            if mask == 15:
                u = uniform[c0, g]
                if u >= 0:
                    vis[p, g] = u
                    continue
            elif not group_area[g]:
                # a hard shadow often starts right at a silhouette: half a cell is not enough
                continue
            s0, s1, s2, s3 = state[c0, g], state[c0 + 1, g], state[c0 + cw, g], state[c0 + cw + 1, g]
            lo = min(min(s0 if m0 else 2.0, s1 if m1 else 2.0), min(s2 if m2 else 2.0, s3 if m3 else 2.0))
            hi = max(max(s0 if m0 else -2.0, s1 if m1 else -2.0), max(s2 if m2 else -2.0, s3 if m3 else -2.0))
            if lo < -1:
                continue
            if lo == hi:
                # the corners agree; where the light reached none of them (−1), see _unreached
                j = group_light[g]
                vis[p, g] = lo if lo >= 0 else _unreached(pos[j, 0] - Px, pos[j, 1] - Py, pos[j, 2] - Pz, Nx, Ny, Nz,
                                                          dirs[j, 0], dirs[j, 1], dirs[j, 2], size[j], group_area[g])
            elif (group_area[g] and lo >= 0 and (edges or (lo > 0 and hi < 1)) and hi - lo <= max_spread
                  and wsum > 0):
                # inside a penumbra. On the coarse level a cell holding its edge (a corner
                # fully lit or in umbra, the others not) is left to the fine level: blending
                # there cuts the penumbra's faint tail at cell borders, a 4-pixel staircase
                vis[p, g] = (w0 * s0 + w1 * s1 + w2 * s2 + w3 * s3) / wsum
