"""Numba kernels of the lighting renderer (see :mod:`._render` for the algorithm).

All are ``nogil`` so that tiles run in parallel on the renderer's thread pool, and use
numpy's error model (no Python zero-division checks in the inner loops). Per-light
constants (the area grid's axes scaled to a stratum, the spot's penumbra range, the gain)
come precomputed from :func:`._render._constants`, so the inner loop over a light's
samples is only the arithmetic of one sample.

Embree's ``OCCLUDED`` answer is 0 for a blocked ray; the kernels keep that convention.

The small helpers the kernels inline (:func:`_first`, :func:`_irradiance`, :func:`_spec`,
:func:`_ray`) take and return scalars only: numba increments and decrements the reference
count of every array an inlined helper takes, on each call, and with a handful of arrays
that cost more (about 20 ns) than the arithmetic of a sample.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ._emitter import emitter_sum, nodes
from ._pool import _FAST

#: shininess below this, if whole, is raised by squaring rather than pow()
_WHOLE = 4096


@nb.njit(**_FAST)
def _hits(a, b, o, d, prim, t, face_normal, face_albedo, face_specular, face_shininess, face_part, jitter,
          P, N, A, Ks, sh, part, V, soa, soa32):
    """Pixels a..b of the G-buffer from the primary hits (triangle ``prim``, −1 miss, at
    distance ``t``): position, normal turned to face the camera, material, scene part (−1
    miss), the unit vector to the eye; and the structure-of-arrays copies the shading loops
    vectorise over — ``soa`` rows Px Py Pz Nx Ny Nz jx jy Ar Ag Ab hit, ``soa32`` the
    normals in float32."""
    for i in range(a, b):
        f = prim[i]
        for c in range(3):
            V[i, c] = -d[i, c]
        if f < 0:
            for c in range(3):
                P[i, c], N[i, c], A[i, c], Ks[i, c] = o[i, c], face_normal[0, c], 0.0, face_specular[0, c]
            sh[i], part[i] = face_shininess[0], -1
        else:
            flip = face_normal[f, 0] * d[i, 0] + face_normal[f, 1] * d[i, 1] + face_normal[f, 2] * d[i, 2] > 0
            for c in range(3):
                P[i, c] = o[i, c] + t[i] * d[i, c]
                N[i, c] = -face_normal[f, c] if flip else face_normal[f, c]
                A[i, c] = face_albedo[f, c]
                Ks[i, c] = face_specular[f, c]
            sh[i], part[i] = face_shininess[f], face_part[f]
        for c in range(3):
            soa[c, i], soa[3 + c, i], soa[8 + c, i] = P[i, c], N[i, c], A[i, c]
            soa32[c, i] = N[i, c]
        soa[6, i], soa[7, i] = jitter[i, 0], jitter[i, 1]
        soa[11, i] = 1.0 if f >= 0 else 0.0


@nb.njit(inline="always", **_FAST)
def _first(area, half, jx, jy, bx, by, bz, ux, uy, uz, vx, vy, vz):
    """Vector to sample 0 of a light, given b, the vector to its centre: b itself for a
    point or spot light; for an area light the first stratum of its q × q grid (``half`` =
    q/2, strata U and V), shifted within the stratum by the pixel's fixed jitter (jx, jy).
    Sample (row, col) lies row·V + col·U further on."""
    if area:
        sa, sb = jx - half, jy - half
        return bx + sa * ux + sb * vx, by + sa * uy + sb * vy, bz + sa * uz + sb * vz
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
def _spec(Nx, Ny, Nz, Vx, Vy, Vz, s, wx, wy, wz, e):
    """Specular term (normalised Blinn–Phong, shininess s) of irradiance e arriving along
    the unit vector w at a surface with normal N seen from the unit direction V."""
    hx, hy, hz = wx + Vx, wy + Vy, wz + Vz
    hn = np.sqrt(hx * hx + hy * hy + hz * hz)
    if hn <= 0:
        return 0.0
    nh = max((Nx * hx + Ny * hy + Nz * hz) / hn, 0.0)
    k = int(s)
    if k == s and k < _WHOLE:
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
def _glossy_node(wx, wy, wz, nx, ny, nz, Vx, Vy, Vz, dx, dy, dz, r0, la, lb):
    """An area light's node at the end of w, for a glossy pixel's highlight: the integrand
    of :func:`._emitter._sample32` (cos at the surface, normal n · cos at the emitter, aim d
    · falloff / r², la and lb its factors r0/r) in float64, and N·H, the cosine to the half
    vector towards the eye V that the highlight raises to the shininess."""
    ir = 1.0 / np.sqrt(max(wx * wx + wy * wy + wz * wz, 1e-300))
    kk = r0 * ir - 1.0
    e = (max(nx * wx + ny * wy + nz * wz, 0.0) * max(-(wx * dx + wy * dy + wz * dz), 0.0) * ir * ir
         * (1.0 + la * kk) * (1.0 + lb * kk))
    hx, hy, hz = wx * ir + Vx, wy * ir + Vy, wz * ir + Vz
    return e, max(nx * hx + ny * hy + nz * hz, 0.0) / np.sqrt(max(hx * hx + hy * hy + hz * hz, 1e-300))


@nb.njit(inline="always", **_FAST)
def _ray(Px, Py, Pz, Nx, Ny, Nz, wx, wy, wz, ir, eps, ox, oy, oz):
    """Shadow ray from the surface point P (offset along its normal N by eps) to P + w
    (``ir`` = 1/|w|), in the Embree scene's frame (origin o): origin, direction, extent.
    The direction is the offset vector itself, unnormalised — Embree measures extent in
    units of the direction — so no square root or division is spent on it; the ray stops
    about eps short of the sample."""
    return (Px + eps * Nx - ox, Py + eps * Ny - oy, Pz + eps * Nz - oz, wx - eps * Nx, wy - eps * Ny, wz - eps * Nz,
            max(1.0 - eps * ir, 0.0))


@nb.njit(**_FAST)
def _ray_buffers(cap):
    """Room for ``cap`` shadow rays as Embree takes them: origins, directions (float32
    ``(cap, 3)``) and lengths."""
    return np.empty((cap, 3), np.float32), np.empty((cap, 3), np.float32), np.empty(cap, np.float32)


# -- per tile: shade, and trace what the lattice could not decide ----------------------------------

@nb.njit(**_FAST)
def _tile_direct(a, vis, soa, soa32, Ks, sh, V, hit, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq,
                 gain, colour, r0, group_of, img):
    """Pixels a..a + len(vis): shade every (pixel, light) into ``img``, its unshadowed
    radiance times the visible fraction ``vis`` of its group (unshadowed lights: 1).

    This is the bulk of the arithmetic, so it runs light by light over the tile's pixels,
    branch-free, on the G-buffer's structure-of-arrays copy ``soa`` (rows Px Py Pz Nx Ny
    Nz jx jy Ar Ag Ab hit; ``soa32`` the normals in float32), where it vectorises; an area
    light's Σ E by :func:`._emitter.emitter_sum`. The specular term is added over the few
    glossy pixels, over the nodes that integrate the emitter. Where the shininess is whole
    (the usual case) it runs as vector loops over the tile's glossy pixels, gathered once
    for all lights, each lane raising to its own exponent by squaring (a point or spot
    light's one node; an area light's four where the pixel is smooth), or over the nodes
    of a pixel where the emitter is near (rough); otherwise one node at a time with pow().
    On the demo room that is a third (point, spot) to a half (area) of the cost of looping
    over each pixel's nodes."""
    nt = vis.shape[0]
    b = a + nt
    Px, Py, Pz, Nx, Ny, Nz = soa[0, a:b], soa[1, a:b], soa[2, a:b], soa[3, a:b], soa[4, a:b], soa[5, a:b]
    Ar, Ag, Ab, H = soa[8, a:b], soa[9, a:b], soa[10, a:b], soa[11, a:b]
    acc = np.empty(nt)
    wgt = np.empty(nt)
    # the glossy pixels: those of a whole shininess first (``nw`` of them), gathered into
    # contiguous arrays so that the specular term runs as vector loops over them, each lane
    # raising to its own exponent by squaring; the others (pow()) after, one by one
    sp = np.empty(nt, np.int64)
    n_sp, nw = 0, 0
    for whole in (True, False):
        for p in range(nt):
            px = a + p
            s_ = sh[px]
            if hit[px] and s_ > 0 and (Ks[px, 0] > 0 or Ks[px, 1] > 0 or Ks[px, 2] > 0) and (
                    (s_ == int(s_) and s_ < _WHOLE) == whole):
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
    bits = 0
    while kmax >> bits:
        bits += 1
    gse, gnh, gpw, gtot = np.empty(nw), np.empty(nw), np.empty(nw), np.empty(nw)
    n_s = 4
    for j in range(pos.shape[0]):
        n_s = max(n_s, q[j] * q[j])
    se, snh, spw = np.empty(n_s), np.empty(n_s), np.empty(n_s)
    rough = np.zeros(nt, np.int8)
    point = np.zeros((3, 1))             # a point or spot light's one "node": its position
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
            emitter_sum(Px, Py, Pz, Nx, Ny, Nz, Nx32, Ny32, Nz32, cx, cy, cz, dx, dy, dz, ux, uy, uz, vx, vy, vz, qq,
                        r0, la, lb, acc, rough)
        k0, k1, k2 = colour[j, 0] * inv_pi * gj, colour[j, 1] * inv_pi * gj, colour[j, 2] * inv_pi * gj
        out = img[j, a:b].reshape(-1)          # flat, the stores vectorise (about 30 % quicker)
        for p in range(nt):
            e = acc[p] * wgt[p]
            out[3 * p] = k0 * e * Ar[p]
            out[3 * p + 1] = k1 * e * Ag[p]
            out[3 * p + 2] = k2 * e * Ab[p]
        # the specular term where the material has one, over the nodes that integrate the
        # emitter (:mod:`._emitter`; the q²-node rule where the pixel is rough, else four).
        # Whole shininess: a point or spot light's one node, and an area light's four nodes
        # where the pixel is smooth, as vector loops over the glossy pixels
        smooth, fine = point, point
        if c == 2:
            smooth, fine = nodes(1, qq, ux, uy, uz, vx, vy, vz), nodes(max(qq // 2, 1), qq, ux, uy, uz, vx, vy, vz)
        for i in range(nw):
            gtot[i] = 0.0
        for t in range(1 if c != 2 else 4):
            ox, oy, oz = smooth[0, t], smooth[1, t], smooth[2, t]
            for i in range(nw):
                gse[i], gnh[i] = _glossy_node(cx + ox - gP[0, i], cy + oy - gP[1, i], cz + oz - gP[2, i], gN[0, i],
                                              gN[1, i], gN[2, i], gV[0, i], gV[1, i], gV[2, i], dx, dy, dz, r0, la, lb)
                gpw[i] = 1.0
            for bit in range(bits):              # nh ** k by squaring, each lane its own k
                for i in range(nw):
                    gpw[i] *= gnh[i] if (gk[i] >> bit) & 1 else 1.0
                    gnh[i] *= gnh[i]
            if c == 2:
                for i in range(nw):
                    gtot[i] += gse[i] * gpw[i]
            else:
                for i in range(nw):
                    gtot[i] = gpw[i]
        for i in range(nw):
            p = sp[i]
            px = a + p
            if wgt[p] <= 0 or (c == 2 and rough[p] != 0):
                continue
            # a point or spot light's irradiance is acc (its cone and falloff included)
            v = wgt[p] * gj * (sh[px] + 8.0) / (8.0 * np.pi) * gtot[i] * (qq * qq / 4.0 if c == 2 else acc[p])
            for ch in range(3):
                img[j, px, ch] += colour[j, ch] * v * Ks[px, ch]
        if c == 2:                                # rough pixels: a vector loop over their nodes
            for i in range(nw):
                p = sp[i]
                px = a + p
                if wgt[p] <= 0 or rough[p] == 0:
                    continue
                ns = fine.shape[1]
                bx, by, bz = cx - Px[p], cy - Py[p], cz - Pz[p]
                nx, ny, nz, Vx, Vy, Vz = Nx[p], Ny[p], Nz[p], V[px, 0], V[px, 1], V[px, 2]
                for t in range(ns):
                    se[t], snh[t] = _glossy_node(bx + fine[0, t], by + fine[1, t], bz + fine[2, t], nx, ny, nz, Vx, Vy,
                                                 Vz, dx, dy, dz, r0, la, lb)
                    spw[t] = 1.0
                k = gk[i]
                while k:                         # nh ** k by squaring, all nodes at once
                    if k & 1:
                        for t in range(ns):
                            spw[t] *= snh[t]
                    for t in range(ns):
                        snh[t] *= snh[t]
                    k >>= 1
                tot = 0.0
                for t in range(ns):
                    tot += se[t] * spw[t]
                v = wgt[p] * gj * (sh[px] + 8.0) / (8.0 * np.pi) * tot * (qq * qq / ns)
                for ch in range(3):
                    img[j, px, ch] += colour[j, ch] * v * Ks[px, ch]
        for i in range(nw, n_sp):            # a shininess that is not whole: pow(), one node at a time
            p = sp[i]
            px = a + p
            if wgt[p] <= 0:
                continue
            nd = fine if rough[p] != 0 else smooth
            ns = nd.shape[1]
            bx, by, bz = cx - Px[p], cy - Py[p], cz - Pz[p]
            Vx, Vy, Vz, s_ = V[px, 0], V[px, 1], V[px, 2], sh[px]
            sv = 0.0
            for t in range(ns):
                wx, wy, wz = bx + nd[0, t], by + nd[1, t], bz + nd[2, t]
                e, ir = _irradiance(wx, wy, wz, Nx[p], Ny[p], Nz[p], c, dx, dy, dz, co, irng, fo, gj, r0)
                if e > 0:
                    sv += _spec(Nx[p], Ny[p], Nz[p], Vx, Vy, Vz, s_, wx * ir, wy * ir, wz * ir, e)
            for ch in range(3):
                img[j, px, ch] += colour[j, ch] * wgt[p] * sv * (qq * qq / ns) * Ks[px, ch]


@nb.njit(**_FAST)
def _undecided(a, vis, hit, P, N, pos, dirs, cls, falloff, cos_outer, inv_rng, q, U, Vq, gain, r0, group_of):
    """The (pixel, group) pairs of pixels a..a + len(vis) that the lattice left to tracing
    (``vis`` −1; at stride 1 all of them), as pixel indices and groups. A pair no light of
    its point/spot group lights (the surface faces away, outside a spot's cone) and a
    missed pixel need no ray: ``vis`` 0 there (nothing to shade). An area light's samples
    are sorted out by its probe (:func:`._lattice.probe_chunk`)."""
    nt, ng = vis.shape
    m = pos.shape[0]
    pc = np.empty(nt * ng, np.int64)
    pg = np.empty(nt * ng, np.int64)
    need = np.zeros(max(ng, 1), np.bool_)
    n = 0
    for p in range(nt):
        px = a + p
        left = False
        for g in range(ng):
            need[g] = False
            if vis[p, g] == -1:
                if hit[px]:
                    left = True
                else:
                    vis[p, g] = 0.0
        if not left:
            continue
        Px, Py, Pz, Nx, Ny, Nz = P[px, 0], P[px, 1], P[px, 2], N[px, 0], N[px, 1], N[px, 2]
        for j in range(m):
            g = group_of[j]
            if g < 0 or vis[p, g] != -1 or need[g]:
                continue
            if cls[j] == 2:
                need[g] = True
                continue
            e, ir = _irradiance(pos[j, 0] - Px, pos[j, 1] - Py, pos[j, 2] - Pz, Nx, Ny, Nz, cls[j], dirs[j, 0],
                                dirs[j, 1], dirs[j, 2], cos_outer[j], inv_rng[j], falloff[j], gain[j], r0)
            need[g] = e > 0
        for g in range(ng):
            if vis[p, g] == -1:
                if need[g]:
                    pc[n], pg[n] = px, g
                    n += 1
                else:
                    vis[p, g] = 0.0
    return pc[:n], pg[:n]
