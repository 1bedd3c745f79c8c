"""Shading a tile of pixels for a batch of lights: each (pixel, light)'s unshadowed
radiance times the visible fraction of its group, straight into the light's image.

This is the bulk of the renderer's arithmetic, so it runs light by light over the tile's
pixels, branch-free, on the G-buffer's structure-of-arrays copy (rows Px Py Pz Nx Ny Nz
jx jy Ar Ag Ab hit, and the normals in float32), where the loops vectorise: a point or
spot light's irradiance (:func:`._shading.point_spot_irradiance`), an area light's Σ E
(:func:`._emitter.emitter_sum`), then the diffuse term for every pixel.

The specular term is added over the few glossy pixels, over the nodes that integrate the
emitter (:mod:`._emitter`; the q²-node rule where the pixel is rough, else four nodes; a
point or spot light's one node, its position). Where the shininess is whole (the usual
case) it runs as vector loops over the tile's glossy pixels, gathered once for all
lights, each lane raising to its own exponent by squaring (:func:`._shading.powers`), or
over the nodes of a rough pixel; otherwise one node at a time with pow(). The two paths
agree to rounding.

Invariants: every value of a light's image in the tile is written (the diffuse store
first, the specular terms added on); a pixel with weight 0 (missed, or in full shadow)
gets no specular term; the image is linear radiance.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ..._numba import RENDER
from ._constants import AREA, SPOT
from ._emitter import emitter_sum, nodes
from ._shading import (WHOLE, area_integrand, exponent_bits, falloff_factors, half_cosine, highlight_node,
                       point_spot_irradiance, powers, specular_norm)

__all__ = ["shade_tile"]


@nb.njit(**RENDER)
def shade_tile(a, vis, soa, soa32, Ks, sh, V, hit, K, colour, r0, group_of, img):
    """Pixels a..a + len(vis) of every light's image ``img (lights, pixels, 3)``.

    ``vis (pixels, groups)``: the visible fraction of each pixel's visibility groups
    (``group_of`` each light's, −1 for an unshadowed light: fraction 1); ``soa``,
    ``soa32``: the G-buffer's structure-of-arrays copies; ``Ks``, ``sh``, ``V``, ``hit``
    its specular colour, shininess, direction to the eye and hit mask; ``K`` the light
    constants (:func:`._render.light_constants`), ``colour`` the lights' colours."""
    nt = vis.shape[0]
    b = a + nt
    P, N = (soa[0, a:b], soa[1, a:b], soa[2, a:b]), (soa[3, a:b], soa[4, a:b], soa[5, a:b])
    N32, Alb = (soa32[0, a:b], soa32[1, a:b], soa32[2, a:b]), (soa[8, a:b], soa[9, a:b], soa[10, a:b])
    H = soa[11, a:b]
    glossy = _glossy_pixels(a, nt, soa, V, Ks, sh, hit)
    n_s = 4
    for j in range(K.q.shape[0]):
        n_s = max(n_s, K.q[j] * K.q[j])
    nw = glossy[1]
    scratch = (np.empty(nw), np.empty(nw), np.empty(nw), np.empty(nw), np.empty(n_s), np.empty(n_s), np.empty(n_s),
               np.empty(n_s, np.int64))
    acc, wgt, rough = np.empty(nt), np.empty(nt), np.zeros(nt, np.int8)
    pix = (P, N, V, Ks, sh)
    for j in range(K.pos.shape[0]):
        g = group_of[j]
        for p in range(nt):
            wgt[p] = max(vis[p, g], 0.0) * H[p] if g >= 0 else H[p]
        lt = _light(K, j)
        if lt[0] == AREA:
            emitter_sum(P, N, N32, K, j, r0, acc, rough)
        else:
            _point_spot_sum(P, N, lt, r0, acc)
        _diffuse(img[j, a:b].reshape(-1), acc, wgt, colour[j], lt[8], Alb)  # flat, the stores vectorise
        _specular(img[j], colour[j], a, pix, glossy, scratch, wgt, rough, acc, lt, r0)


@nb.njit(inline="always", **RENDER)
def _light(K, j):
    """Light j's constants as scalars: class, centre, aim, strata U and V, grid side q,
    cone cos, inverse penumbra range, gain, falloff factors."""
    la, lb = falloff_factors(K.falloff[j])
    return (K.cls[j], (K.pos[j, 0], K.pos[j, 1], K.pos[j, 2]), (K.dir[j, 0], K.dir[j, 1], K.dir[j, 2]),
            (K.U[j, 0], K.U[j, 1], K.U[j, 2]), (K.Vq[j, 0], K.Vq[j, 1], K.Vq[j, 2]), K.q[j], K.cos_outer[j],
            K.inv_rng[j], K.gain[j], la, lb)


@nb.njit(inline="always", **RENDER)
def _point_spot_sum(P, N, lt, r0, acc):
    """``acc[p]``: a point or spot light's irradiance at every pixel, before its gain."""
    Px, Py, Pz = P
    Nx, Ny, Nz = N
    (cx, cy, cz), (dx, dy, dz), co, irng, la, lb = lt[1], lt[2], lt[6], lt[7], lt[9], lt[10]
    spot = 1.0 if lt[0] == SPOT else 0.0
    hard = 1.0 if irng <= 0 else 0.0
    for p in range(acc.shape[0]):
        acc[p] = point_spot_irradiance(cx - Px[p], cy - Py[p], cz - Pz[p], Nx[p], Ny[p], Nz[p], dx, dy, dz, co, irng,
                                       spot, hard, la, lb, r0)[0]


@nb.njit(inline="always", **RENDER)
def _diffuse(out, acc, wgt, col, gj, Alb):
    """The diffuse radiance colour · gain · E · weight · albedo/π into ``out`` (the
    tile's pixels of one image, flat)."""
    Ar, Ag, Ab = Alb
    inv_pi = 1.0 / np.pi
    k0, k1, k2 = col[0] * inv_pi * gj, col[1] * inv_pi * gj, col[2] * inv_pi * gj
    for p in range(acc.shape[0]):
        e = acc[p] * wgt[p]
        out[3 * p] = k0 * e * Ar[p]
        out[3 * p + 1] = k1 * e * Ag[p]
        out[3 * p + 2] = k2 * e * Ab[p]


@nb.njit(inline="always", **RENDER)
def _glossy_pixels(a, nt, soa, V, Ks, sh, hit):
    """The tile's glossy pixels (a specular colour and shininess): ``sp`` their offsets,
    those of a whole shininess first (``nw`` of them), then the others; and the whole
    ones gathered into contiguous arrays — position, normal, direction to the eye,
    exponent, its bits — so that the specular term runs as vector loops over them."""
    sp = np.empty(nt, np.int64)
    n_sp, nw = 0, 0
    for whole in (True, False):
        for p in range(nt):
            px = a + p
            s_ = sh[px]
            if hit[px] and s_ > 0 and (Ks[px, 0] > 0 or Ks[px, 1] > 0 or Ks[px, 2] > 0) and (
                    (s_ == int(s_) and s_ < WHOLE) == whole):
                sp[n_sp] = p
                n_sp += 1
        if whole:
            nw = n_sp
    gP, gN, gV = np.empty((3, nw)), np.empty((3, nw)), np.empty((3, nw))
    gk = np.empty(nw, np.int64)
    kmax = 0
    for i in range(nw):
        p = sp[i]
        for c in range(3):
            gP[c, i], gN[c, i], gV[c, i] = soa[c, a + p], soa[3 + c, a + p], V[a + p, c]
        gk[i] = int(sh[a + p])
        kmax = max(kmax, gk[i])
    return sp, nw, n_sp, gP, gN, gV, gk, exponent_bits(kmax)


@nb.njit(inline="always", **RENDER)
def _specular(img, col, a, pix, glossy, scratch, wgt, rough, acc, lt, r0):
    """Light ``lt``'s specular term added into its image ``img (pixels, 3)`` at the
    tile's glossy pixels: the whole shininess's vector loops (smooth pixels; an area
    light's rough ones), then pow() for the rest."""
    u, v, q = lt[3], lt[4], lt[5]
    point = np.zeros((3, 1))             # a point or spot light's one "node": its position
    smooth, fine = point, point
    if lt[0] == AREA:
        smooth = nodes(1, q, u[0], u[1], u[2], v[0], v[1], v[2])
        fine = nodes(max(q // 2, 1), q, u[0], u[1], u[2], v[0], v[1], v[2])
    gtot = scratch[3]
    _smooth_nodes(smooth, glossy, scratch, lt, r0)
    Ks, sh = pix[3], pix[4]
    sp, nw = glossy[0], glossy[1]
    for i in range(nw):
        p = sp[i]
        px = a + p
        if wgt[p] <= 0 or (lt[0] == AREA and rough[p] != 0):
            continue
        # a point or spot light's irradiance is acc (its cone and falloff included)
        s = wgt[p] * lt[8] * specular_norm(sh[px]) * gtot[i] * (q * q / 4.0 if lt[0] == AREA else acc[p])
        for ch in range(3):
            img[px, ch] += col[ch] * s * Ks[px, ch]
    if lt[0] == AREA:
        _rough_nodes(img, col, a, pix, glossy, scratch, wgt, rough, fine, lt, r0)
    _pow_nodes(img, col, a, pix, glossy, wgt, rough, smooth, fine, lt, r0)


@nb.njit(inline="always", **RENDER)
def _smooth_nodes(nd, glossy, scratch, lt, r0):
    """``gtot[i]``: Σ over the nodes ``nd`` of E · (N·H)^k at the whole-shininess glossy
    pixels, as vector loops over them (for a point or spot light, (N·H)^k alone)."""
    gP, gN, gV, gk, bits = glossy[3], glossy[4], glossy[5], glossy[6], glossy[7]
    gse, gnh, gpw, gtot = scratch[0], scratch[1], scratch[2], scratch[3]
    (cx, cy, cz), (dx, dy, dz), la, lb = lt[1], lt[2], lt[9], lt[10]
    nw = gk.shape[0]
    for i in range(nw):
        gtot[i] = 0.0
    for t in range(nd.shape[1]):
        ox, oy, oz = nd[0, t], nd[1, t], nd[2, t]
        for i in range(nw):
            gse[i], gnh[i] = highlight_node(cx + ox - gP[0, i], cy + oy - gP[1, i], cz + oz - gP[2, i], gN[0, i],
                                            gN[1, i], gN[2, i], gV[0, i], gV[1, i], gV[2, i], dx, dy, dz, r0, la, lb)
        powers(gnh, gk, bits, gpw, nw)
        if lt[0] == AREA:
            for i in range(nw):
                gtot[i] += gse[i] * gpw[i]
        else:
            for i in range(nw):
                gtot[i] = gpw[i]


@nb.njit(inline="always", **RENDER)
def _rough_nodes(img, col, a, pix, glossy, scratch, wgt, rough, fine, lt, r0):
    """An area light's highlight at the rough whole-shininess pixels: a vector loop over
    each one's nodes ``fine``."""
    P, N, V, Ks, sh = pix
    sp, nw, gk = glossy[0], glossy[1], glossy[6]
    se, snh, spw, sk = scratch[4], scratch[5], scratch[6], scratch[7]
    (cx, cy, cz), (dx, dy, dz), q, gj, la, lb = lt[1], lt[2], lt[5], lt[8], lt[9], lt[10]
    ns = fine.shape[1]
    for i in range(nw):
        p = sp[i]
        px = a + p
        if wgt[p] <= 0 or rough[p] == 0:
            continue
        bx, by, bz = cx - P[0][p], cy - P[1][p], cz - P[2][p]
        nx, ny, nz, Vx, Vy, Vz = N[0][p], N[1][p], N[2][p], V[px, 0], V[px, 1], V[px, 2]
        for t in range(ns):
            se[t], snh[t] = highlight_node(bx + fine[0, t], by + fine[1, t], bz + fine[2, t], nx, ny, nz, Vx, Vy, Vz,
                                           dx, dy, dz, r0, la, lb)
            sk[t] = gk[i]
        powers(snh, sk, exponent_bits(gk[i]), spw, ns)
        tot = 0.0
        for t in range(ns):
            tot += se[t] * spw[t]
        s = wgt[p] * gj * specular_norm(sh[px]) * tot * (q * q / ns)
        for ch in range(3):
            img[px, ch] += col[ch] * s * Ks[px, ch]


@nb.njit(inline="always", **RENDER)
def _pow_nodes(img, col, a, pix, glossy, wgt, rough, smooth, fine, lt, r0):
    """The highlight at the glossy pixels whose shininess is not whole (or too large to
    square): one node at a time, with pow()."""
    P, N, V, Ks, sh = pix
    sp, nw, n_sp = glossy[0], glossy[1], glossy[2]
    (cx, cy, cz), (dx, dy, dz), q, co, irng, gj, la, lb = lt[1], lt[2], lt[5], lt[6], lt[7], lt[8], lt[9], lt[10]
    spot = 1.0 if lt[0] == SPOT else 0.0
    hard = 1.0 if irng <= 0 else 0.0
    for i in range(nw, n_sp):
        p = sp[i]
        px = a + p
        if wgt[p] <= 0:
            continue
        nd = fine if rough[p] != 0 else smooth
        ns = nd.shape[1]
        bx, by, bz = cx - P[0][p], cy - P[1][p], cz - P[2][p]
        Nx, Ny, Nz, Vx, Vy, Vz, s_ = N[0][p], N[1][p], N[2][p], V[px, 0], V[px, 1], V[px, 2], sh[px]
        sv = 0.0
        for t in range(ns):
            wx, wy, wz = bx + nd[0, t], by + nd[1, t], bz + nd[2, t]
            if lt[0] == AREA:
                e, ir = area_integrand(wx, wy, wz, Nx, Ny, Nz, dx, dy, dz, r0, la, lb, 1.0, 1e-300)
            else:
                e, ir = point_spot_irradiance(wx, wy, wz, Nx, Ny, Nz, dx, dy, dz, co, irng, spot, hard, la, lb, r0)
            if e > 0:
                sv += gj * e * specular_norm(s_) * half_cosine(wx * ir, wy * ir, wz * ir, Nx, Ny, Nz, Vx, Vy, Vz) ** s_
        for ch in range(3):
            img[px, ch] += col[ch] * wgt[p] * sv * (q * q / ns) * Ks[px, ch]
