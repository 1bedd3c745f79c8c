"""The shadow probe: the visible fraction of (pixel, visibility group) pairs, from Embree
shadow rays — the one place shadow rays are cast, for the lattice's points
(:mod:`._lattice`) and for the pixels it leaves undecided alike.

A visibility group is what one probe answers for (:mod:`._render`): the point and spot
lights at one position, or one area light. A point/spot group gets one ray wherever the
surface faces its position (whether a particular light of the group lights the pixel —
its cone — does not enter, so a group's probe is the same however lights are grouped).
An area light's samples are a stratified q × q grid on its emitter, jittered within the
strata by the pixel's fixed jitter; it gets its four corner samples first, and its other
samples only where those disagree (*adaptive*: the rays go to the penumbra). The fraction
is of the unshadowed irradiance, Σ visible E / Σ E over the samples cast, which is what
a pixel's unshadowed sum is multiplied by.

Invariants: a sample that does not contribute (E = 0) gets no ray; where none does, the
state is :data:`._constants.UNREACHED`; a ray stops about ``eps`` short of its sample and
starts ``eps`` off the surface along the normal.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ..._numba import RENDER
from ._constants import AREA, SPOT, TRACE, UNREACHED
from ._parallel import pool, spans, threads, unoccluded
from ._shading import area_integrand, falloff_factors, point_spot_irradiance

__all__ = ["probe_chunk", "probe_pairs", "undecided", "first_sample", "shadow_ray"]


@nb.njit(inline="always", **RENDER)
def first_sample(half, jx, jy, bx, by, bz, ux, uy, uz, vx, vy, vz):
    """Vector to sample 0 of an area light, given b, the vector to its centre: the first
    stratum of its q × q grid (``half`` = q/2, strata U and V), shifted within the stratum
    by the pixel's jitter (jx, jy). Sample (row, col) lies row·V + col·U further on."""
    sa, sb = jx - half, jy - half
    return bx + sa * ux + sb * vx, by + sa * uy + sb * vy, bz + sa * uz + sb * vz


@nb.njit(inline="always", **RENDER)
def shadow_ray(Px, Py, Pz, Nx, Ny, Nz, wx, wy, wz, ir, eps, ox, oy, oz):
    """Shadow ray from the surface point P (offset along its normal N by eps) to P + w
    (``ir`` = 1/|w|), in the Embree scene's frame (origin o): origin, direction, extent.
    The direction is the offset vector itself, unnormalised — Embree measures extent in
    units of the direction — so no square root or division is spent on it; the ray stops
    about eps short of the sample."""
    return (Px + eps * Nx - ox, Py + eps * Ny - oy, Pz + eps * Nz - oz, wx - eps * Nx, wy - eps * Ny, wz - eps * Nz,
            max(1.0 - eps * ir, 0.0))


@nb.njit(**RENDER)
def _ray_buffers(cap):
    """Room for ``cap`` shadow rays as Embree takes them: origins, directions (float32
    ``(cap, 3)``), extents, and each ray's weight (its sample's E)."""
    return (np.empty((cap, 3), np.float32), np.empty((cap, 3), np.float32), np.empty(cap, np.float32),
            np.empty(cap))


@nb.njit(inline="always", **RENDER)
def _area_rays(corners, slots, Pp, Np, b0, em, r0, eps, o, O, D, T, W, nr):
    """Rays from the point Pp (normal Np) to those samples of an area light that
    contribute — its four corners (``corners``: ``slots[s]`` gets corner s's ray, s =
    2·[last row] + [last column]) or all the others — from ray ``nr`` on, each weighted by
    its sample's E; returns the next free ray. ``b0``: the vector to sample 0
    (:func:`first_sample`); ``em``: the emitter's strata U, V, aim d, grid side q, falloff
    factors and gain. Scalars and the buffers only."""
    (Px, Py, Pz), (Nx, Ny, Nz), (bx, by, bz), (ox, oy, oz) = Pp, Np, b0, o
    (ux, uy, uz), (vx, vy, vz), (dx, dy, dz), q, la, lb, gj = em
    last = q - 1
    for row in range(q):
        edge = row == 0 or row == last
        if corners and not edge:
            continue
        for col in range(q):
            if (edge and (col == 0 or col == last)) != corners:
                continue
            wx, wy, wz = bx + row * vx + col * ux, by + row * vy + col * uy, bz + row * vz + col * uz
            e, ir = area_integrand(wx, wy, wz, Nx, Ny, Nz, dx, dy, dz, r0, la, lb, 1.0, 1e-300)
            e *= gj
            if e > 0:
                O[nr, 0], O[nr, 1], O[nr, 2], D[nr, 0], D[nr, 1], D[nr, 2], T[nr] = shadow_ray(
                    Px, Py, Pz, Nx, Ny, Nz, wx, wy, wz, ir, eps, ox, oy, oz)
                W[nr] = e
                if corners:
                    slots[(2 if row > 0 else 0) + (1 if col > 0 else 0)] = nr
                nr += 1
    return nr


@nb.njit(inline="always", **RENDER)
def _area_frame(K, j, Pp, jx, jy):
    """The vector to area light j's sample 0 from the point Pp, and its emitter's scalars
    for :func:`_area_rays`."""
    ux, uy, uz, vx, vy, vz = K.U[j, 0], K.U[j, 1], K.U[j, 2], K.Vq[j, 0], K.Vq[j, 1], K.Vq[j, 2]
    la, lb = falloff_factors(K.falloff[j])
    b0 = first_sample(0.5 * K.q[j], jx, jy, K.pos[j, 0] - Pp[0], K.pos[j, 1] - Pp[1], K.pos[j, 2] - Pp[2],
                      ux, uy, uz, vx, vy, vz)
    return b0, ((ux, uy, uz), (vx, vy, vz), (K.dir[j, 0], K.dir[j, 1], K.dir[j, 2]), K.q[j], la, lb, K.gain[j])


@nb.njit(**RENDER)
def _probe(pc, pg, P, N, hit, jitter, K, r0, group_light, eps, origin):
    """First rays of the (pixel ``pc[k]``, group ``pg[k]``) pairs: one for a point/spot
    group where the surface faces its position (weight 1), an area light's four corner
    samples where they contribute. ``ray[k, s]``: ray index, −1 none; then the rays and
    their weights."""
    npair = pc.shape[0]
    ray = np.full((npair, 4), -1, np.int32)
    O, D, T, Wt = _ray_buffers(npair * 4)
    o = (origin[0], origin[1], origin[2])
    nr = 0
    for k in range(npair):
        px = pc[k]
        if not hit[px]:
            continue
        j = group_light[pg[k]]
        Pp, Np = (P[px, 0], P[px, 1], P[px, 2]), (N[px, 0], N[px, 1], N[px, 2])
        if K.cls[j] == AREA:
            b0, em = _area_frame(K, j, Pp, jitter[px, 0], jitter[px, 1])
            nr = _area_rays(True, ray[k], Pp, Np, b0, em, r0, eps, o, O, D, T, Wt, nr)
            continue
        bx, by, bz = K.pos[j, 0] - Pp[0], K.pos[j, 1] - Pp[1], K.pos[j, 2] - Pp[2]
        if Np[0] * bx + Np[1] * by + Np[2] * bz > 0:
            O[nr, 0], O[nr, 1], O[nr, 2], D[nr, 0], D[nr, 1], D[nr, 2], T[nr] = shadow_ray(
                Pp[0], Pp[1], Pp[2], Np[0], Np[1], Np[2], bx, by, bz, 1.0 / np.sqrt(bx * bx + by * by + bz * bz), eps,
                o[0], o[1], o[2])
            ray[k, 0] = nr
            Wt[nr] = 1.0
            nr += 1
    return ray, O[:nr], D[:nr], T[:nr], Wt[:nr]


@nb.njit(**RENDER)
def _probe_more(pc, pg, P, N, jitter, K, r0, group_light, ray, free, Wt, eps, origin, adaptive):
    """Visible fraction of every pair from its first rays (``free`` nonzero where a ray
    is unblocked): ``state`` where they agree or a point/spot group, :data:`UNREACHED`
    where nothing contributes. Where an area light's corners disagree (or not all
    contribute; always, unless ``adaptive``) its other contributing samples get rays
    ``[start, end)`` (weights ``W2``), and :func:`_probe_finish` makes the fraction."""
    npair = pc.shape[0]
    state = np.full(npair, UNREACHED, np.float32)
    start, end = np.zeros(npair, np.int64), np.zeros(npair, np.int64)
    wvis, wall = np.zeros(npair), np.zeros(npair)
    cap = 0
    for k in range(npair):
        j = group_light[pg[k]]
        if K.cls[j] == AREA and K.q[j] > 1 and ray[k, 0] + ray[k, 1] + ray[k, 2] + ray[k, 3] > -4:
            cap += K.q[j] * K.q[j] - 4
    O, D, T, W2 = _ray_buffers(cap)
    o = (origin[0], origin[1], origin[2])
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
                if free[r] != 0:
                    v += 1
                    wv += Wt[r]
        if n == 0:
            continue
        if K.cls[j] != AREA or K.q[j] == 1 or (adaptive and n == 4 and (v == 0 or v == 4)):
            state[k] = wv / wa
            continue
        Pp, Np = (P[px, 0], P[px, 1], P[px, 2]), (N[px, 0], N[px, 1], N[px, 2])
        b0, em = _area_frame(K, j, Pp, jitter[px, 0], jitter[px, 1])
        start[k] = nr
        nr = _area_rays(False, ray[k], Pp, Np, b0, em, r0, eps, o, O, D, T, W2, nr)
        end[k] = nr
        wvis[k], wall[k] = wv, wa
    return state, start, end, wvis, wall, O[:nr], D[:nr], T[:nr], W2[:nr]


@nb.njit(**RENDER)
def _probe_finish(state, start, end, wvis, wall, W2, free):
    """The fractions of the pairs that took more rays: Σ visible E / Σ E over all their rays."""
    for k in range(state.shape[0]):
        if end[k] == start[k] and wall[k] == 0:
            continue
        wv, wa = wvis[k], wall[k]
        for r in range(start[k], end[k]):
            wa += W2[r]
            if free[r] != 0:
                wv += W2[r]
        if wa > 0:
            state[k] = wv / wa


def probe_chunk(scene, G, K, r0, group_light, pc, pg, eps, origin, adaptive: bool = True):
    """Visible fraction ``(pairs,)`` of each (pixel ``pc``, group ``pg``) pair, on the
    calling thread, and the number of rays it took: 1 or 0 for a point/spot group; for an
    area light Σ visible E / Σ E over its samples, all of them traced only where its four
    corner samples disagree (every sample when not ``adaptive``); :data:`UNREACHED` where
    nothing contributes. ``K``: the light constants (:func:`._render.light_constants`)."""
    ray, O, D, T, Wt = _probe(pc, pg, G.P, G.N, G.hit, G.jitter, K, r0, group_light, eps, origin)
    state, start, end, wvis, wall, O2, D2, T2, W2 = _probe_more(pc, pg, G.P, G.N, G.jitter, K, r0, group_light, ray,
                                                                 unoccluded(scene, O, D, T), Wt, eps, origin,
                                                                 adaptive)
    _probe_finish(state, start, end, wvis, wall, W2, unoccluded(scene, O2, D2, T2))
    return state, len(O) + len(O2)


def probe_pairs(tracer, G, K, r0, group_light, pc, pg, eps, origin) -> np.ndarray:
    """:func:`probe_chunk` of many pairs (the lattice's), in chunks over the pool — six
    per thread: a penumbra's pairs cost four times the others and cluster in the image,
    so fewer chunks leave a thread idle. Counts the rays on the tracer."""
    scene = tracer.scene
    counts = []

    def probe(ab):
        state, n = probe_chunk(scene, G, K, r0, group_light, pc[ab[0]:ab[1]], pg[ab[0]:ab[1]], eps, origin)
        counts.append(n)
        return state

    state = np.concatenate(list(pool().map(probe, spans(len(pc), 6 * threads()))))
    tracer.rays += int(sum(counts))
    return state


@nb.njit(**RENDER)
def undecided(a, vis, hit, P, N, K, r0, group_of):
    """The (pixel, group) pairs of pixels a..a + len(vis) still to be traced (``vis``
    :data:`TRACE`; at stride 1 all of them), as pixel indices and groups. A pair no light
    of its point/spot group lights (the surface faces away, outside a spot's cone) and a
    missed pixel need no ray: ``vis`` 0 there (nothing to shade). An area light's samples
    are sorted out by its probe."""
    nt, ng = vis.shape
    pc, pg = np.empty(nt * ng, np.int64), np.empty(nt * ng, np.int64)
    need = np.zeros(max(ng, 1), np.bool_)
    n = 0
    for p in range(nt):
        px = a + p
        left = False
        for g in range(ng):
            need[g] = False
            if vis[p, g] == TRACE:
                if hit[px]:
                    left = True
                else:
                    vis[p, g] = 0.0
        if not left:
            continue
        _lit_groups(vis[p], P[px, 0], P[px, 1], P[px, 2], N[px, 0], N[px, 1], N[px, 2], K, r0, group_of, need)
        for g in range(ng):
            if vis[p, g] == TRACE:
                if need[g]:
                    pc[n], pg[n] = px, g
                    n += 1
                else:
                    vis[p, g] = 0.0
    return pc[:n], pg[:n]


@nb.njit(inline="always", **RENDER)
def _lit_groups(vis, Px, Py, Pz, Nx, Ny, Nz, K, r0, group_of, need):
    """``need[g]``: does some light of group g, still to be traced at the pixel P (normal
    N), light it? An area light's group always does (its probe decides)."""
    for j in range(K.pos.shape[0]):
        g = group_of[j]
        if g < 0 or vis[g] != TRACE or need[g]:
            continue
        if K.cls[j] == AREA:
            need[g] = True
            continue
        la, lb = falloff_factors(K.falloff[j])
        irng = K.inv_rng[j]
        e, _ = point_spot_irradiance(K.pos[j, 0] - Px, K.pos[j, 1] - Py, K.pos[j, 2] - Pz, Nx, Ny, Nz, K.dir[j, 0],
                                     K.dir[j, 1], K.dir[j, 2], K.cos_outer[j], irng,
                                     1.0 if K.cls[j] == SPOT else 0.0, 1.0 if irng <= 0 else 0.0, la, lb, r0)
        need[g] = e * K.gain[j] > 0
