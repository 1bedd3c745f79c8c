"""The shadow lattice: probe shadows every ``stride`` pixels, and decide from the probes
what need not be traced per pixel (full-size images; see :mod:`._render` for where it sits).

The lattice probes (:mod:`._probe`) one ray per point/spot position and an area light's
four corner samples every ``stride`` pixels (all samples where the corners disagree). A
pixel inside a lattice cell takes its shadows from the corners that see its own surface
(:func:`_cells`: same scene part, normals within :data:`COHERENT_COS`, near its tangent
plane) when they agree — an area light's visible fraction blended where the corners
differ by at most :data:`MAX_SPREAD` inside a penumbra — and everything else is traced
per pixel (:data:`._constants.TRACE`). An area light's cells that cannot be blended, most
often those holding a penumbra's edge, are refined first: a fine level at half the stride
probes their other points, and blends edge cells too (within :data:`FINE_SPREAD`).

Invariants: a lattice pixel keeps its probe's answer; a point/spot group is decided in a
cell only where all four corners see the pixel's surface and agree (a hard shadow often
starts right at a silhouette); a corner a level did not probe decides nothing; where the
light reached no corner, :func:`_unreached` decides between "nothing to shade" and
tracing. The lattice's geometry depends on the G-buffer only and is cached on it. How the
thresholds were chosen: ``docs/systems/lighting-renderer-notes.md``.
"""
from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from ..._numba import RENDER
from ._constants import MIXED, QUEUED, TRACE, UNPROBED, UNREACHED
from ._parallel import each_span
from ._probe import probe_pairs

__all__ = ["auto_stride", "lattice_state", "classify", "Level", "COHERENT_COS", "COHERENT_PLANE", "MAX_SPREAD",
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
#: the 16 samples' own noise is there (read when the lattice is probed, so it can be varied)
FINE_SPREAD = 0.5


def auto_stride(width: int) -> int:
    """Lattice spacing of the coarse shadow pass: 1 (every pixel traced) below 256 pixels
    wide — thumbnails and output vectors stay exact — then one probe every width/128 pixels
    (4 at 512 × 400)."""
    return max(1, min(4, width // 128))


class Level(NamedTuple):
    """One level of the lattice: ``cw`` columns, where each pixel sits on it (:func:`_cells`),
    the visible fraction ``state (points, groups)`` of its probed points, the answer of each
    cell whose four corners agree (``uniform``, :func:`_uniform`), and how far
    :func:`classify` blends an area light's corners there (``max_spread``; ``edges``:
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


@nb.njit(**RENDER)
def _uniform(a, b, state, cw, out):
    """``out (points, groups)``, cells a..b: for the cell whose top-left corner is each
    lattice point, the visible fraction its four corners agree on, else left
    :data:`MIXED` (they differ, one was not probed, or the light reached none of them).
    Most cells are uniform, so :func:`classify` decides their pixels from one value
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
        kind, idx, tx, ty = cells
        each_span(G.n, lambda a, b: _cells(a, b, G.width, G.P, G.N, G.part, xs, ys, COHERENT_COS, COHERENT_PLANE,
                                           kind, idx, tx, ty))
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
    state = probe_pairs(tracer, G, K, r0, group_light, np.repeat(cpx, ng), np.tile(np.arange(ng), nc), eps,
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
        state2[pf, pg] = probe_pairs(tracer, G, K, r0, group_light, cpx2[pf], pg, eps, origin)
    return levels + (_level(len(xs2), kind2, idx2, tx2, ty2, state2, FINE_SPREAD, True),)


@nb.njit(**RENDER)
def _to_refine(state, cw, fx, fy, cw2, state2, group_area, max_spread):
    """The (fine point, area group) pairs to probe: the fine points not probed yet of every
    coarse cell whose corners disagree and cannot be blended (see :func:`classify`).
    Marks them :data:`QUEUED` in ``state2`` so that neighbouring cells list each once."""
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
                            state2[f, g] = QUEUED
                            pf[n] = f
                            pg[n] = g
                            n += 1
    return pf[:n], pg[:n]


@nb.njit(**RENDER)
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


@nb.njit(inline="always", **RENDER)
def _facing(same_part, ax, ay, az, bx, by, bz, normal_cos):
    """Do two pixels see the same scene part, with normals a and b within ``normal_cos``?
    (Scalars only, as the kernels' helpers.)"""
    return same_part and ax * bx + ay * by + az * bz >= normal_cos


@nb.njit(**RENDER)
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


@nb.njit(**RENDER)
def classify(a, vis, level, group_area, P, N, K, group_light):
    """Fill in the visibility ``vis (pixels a.., groups)`` that one lattice ``level``
    decides, where it is still :data:`TRACE`.

    A lattice pixel keeps its probe's answer. Another pixel looks at the corners of its
    cell that see its own surface (:func:`_cells`): a point/spot group needs all four and
    takes their answer when they agree; an area light needs two and takes the blend of
    their fractions, bilinear weights renormalised over those corners, when they differ
    by at most ``level.max_spread`` and all lie inside the penumbra — or, with
    ``level.edges`` (the fine level), hold its edge too (an area light's visible fraction
    varies continuously, so half a cell next to a silhouette is enough, where a hard
    shadow's edge could hide). ``K``: the light constants (:func:`._render.light_constants`)."""
    nt, ng = vis.shape
    state, uniform, cw = level.state, level.uniform, level.cw
    if state.shape[0] == 0:
        return
    for p in range(nt):
        px = a + p
        kd = level.kind[px]
        if kd == 0:
            continue
        c0 = level.idx[px]
        Px, Py, Pz, Nx, Ny, Nz = P[px, 0], P[px, 1], P[px, 2], N[px, 0], N[px, 1], N[px, 2]
        if kd == 1:
            for g in range(ng):
                sc = state[c0, g]
                if vis[p, g] == TRACE and sc >= UNREACHED:
                    j = group_light[g]
                    vis[p, g] = sc if sc >= 0 else _unreached(K.pos[j, 0] - Px, K.pos[j, 1] - Py, K.pos[j, 2] - Pz,
                                                              Nx, Ny, Nz, K.dir[j, 0], K.dir[j, 1], K.dir[j, 2],
                                                              K.size[j], group_area[g])
            continue
        mask = kd >> 1
        wx, wy = level.tx[px], level.ty[px]
        w0 = (1 - wx) * (1 - wy) if mask & 1 else 0.0
        w1 = wx * (1 - wy) if mask & 2 else 0.0
        w2 = (1 - wx) * wy if mask & 4 else 0.0
        w3 = wx * wy if mask & 8 else 0.0
        for g in range(ng):
            if vis[p, g] != TRACE:
                continue
            if mask == 15:
                u = uniform[c0, g]
                if u >= 0:
                    vis[p, g] = u
                    continue
            elif not group_area[g]:
                continue                 # a hard shadow often starts right at a silhouette
            v = _blend(state[c0, g], state[c0 + 1, g], state[c0 + cw, g], state[c0 + cw + 1, g], mask, w0, w1, w2,
                       w3, group_area[g], level.edges, level.max_spread)
            if v == UNREACHED:
                j = group_light[g]
                v = _unreached(K.pos[j, 0] - Px, K.pos[j, 1] - Py, K.pos[j, 2] - Pz, Nx, Ny, Nz, K.dir[j, 0],
                               K.dir[j, 1], K.dir[j, 2], K.size[j], group_area[g])
            vis[p, g] = v


@nb.njit(inline="always", **RENDER)
def _blend(s0, s1, s2, s3, mask, w0, w1, w2, w3, area, edges, max_spread):
    """What the corners in ``mask`` (bilinear weights w) of a cell decide: the fraction
    they agree on (:data:`UNREACHED` where the light reached none of them), an area
    light's blend inside its penumbra, else :data:`TRACE` (they disagree, or one was not
    probed on this level). Scalars only."""
    m0, m1, m2, m3 = mask & 1 != 0, mask & 2 != 0, mask & 4 != 0, mask & 8 != 0
    lo = min(min(s0 if m0 else np.inf, s1 if m1 else np.inf), min(s2 if m2 else np.inf, s3 if m3 else np.inf))
    hi = max(max(s0 if m0 else -np.inf, s1 if m1 else -np.inf), max(s2 if m2 else -np.inf, s3 if m3 else -np.inf))
    wsum = w0 + w1 + w2 + w3
    if lo < UNREACHED:
        return TRACE
    if lo == hi:
        return lo
    # inside a penumbra. On the coarse level a cell holding its edge (a corner fully lit or
    # in umbra, the others not) is left to the fine level: blending there cuts the
    # penumbra's faint tail at cell borders, a 4-pixel staircase
    if area and lo >= 0 and (edges or (lo > 0 and hi < 1)) and hi - lo <= max_spread and wsum > 0:
        return (w0 * s0 + w1 * s1 + w2 * s2 + w3 * s3) / wsum
    return TRACE


@nb.njit(inline="always", **RENDER)
def _unreached(wx, wy, wz, Nx, Ny, Nz, dx, dy, dz, size, area):
    """Visibility for a pixel whose lattice corners the light did not reach (they face
    away from it, or lie behind an area emitter): 0 — nothing to shade — when the pixel
    cannot receive light either; :data:`TRACE` when it might, as at a curved or noisy
    surface's terminator. For an area light: in front of the emitter's plane (aim d) and
    facing some point within the emitter's half-diagonal of its centre (w: the vector to
    the centre, N the pixel's normal)."""
    facing = Nx * wx + Ny * wy + Nz * wz
    if not area:
        return TRACE if facing > 0 else 0.0
    return TRACE if -(wx * dx + wy * dy + wz * dz) > 0 and facing > -0.7072 * size else 0.0
