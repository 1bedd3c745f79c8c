"""The particle engine (numba): emission, exact ballistic steps, bounces off planes and triangles.

Model (Reeves 1983, as used by Marks et al. 1997, §4.3)
-------------------------------------------------------
- **Emission.** Particle ``k = 0, 1, 2, …`` is born at ``t_k = k / rate`` at the fixed beam
  origin ``o`` with velocity ``v_k = (speed + speed_sd·z₀) d + lateral_sd·(z₁ b₁ + z₂ b₂)``,
  where ``d`` is the fixed beam direction, ``b₁, b₂`` complete an orthonormal basis and
  ``z₀, z₁, z₂`` are standard normals drawn from a **counter-based** generator keyed on
  ``(seed, k)`` (SplitMix64 of the key, Box–Muller). Particle ``k`` is therefore the same
  particle whichever other particles are simulated: a run that simulates only every
  ``stride``-th particle (the paper's every 500th) simulates exactly particles
  ``0, stride, 2·stride, …`` of the full run.
- **Life.** A particle lives ``lifetime`` seconds: it is alive at time ``t`` iff
  ``t_k ≤ t < t_k + lifetime``.
- **Motion.** Constant acceleration ``a`` (gravity, wind). Time advances on the global grid
  ``t_j = j·dt`` (a newborn first steps from ``t_k`` to the next grid point). Within a step the
  parabola ``x(s) = x + v s + a s²/2`` is integrated exactly, so without collisions the
  positions are exact whatever ``dt``.
- **Collisions.** The first crossing of a surface within a step is found exactly (the root of
  ``n·x(s) − c = 0``; for a triangle, the root whose point lies inside it). Surfaces are
  two-sided; ``n_f`` is the geometric normal facing the arriving particle. The bounce normal
  is ``n_b = normalize(n_f + p_g)``, with ``p_g`` the perturbation vector of the surface's
  group (if the particle is not approaching along ``n_b``, ``n_b = n_f``). With incoming
  normal speed ``u = −v·n_b > 0`` and tangential velocity ``v_t = v + u n_b``, the bounce is an
  impulse with **restitution** ``e`` (resilience) and **Coulomb friction** ``μ``::

      v' = e·u·n_b + max(0, 1 − μ(1+e)·u/|v_t|) · v_t

  i.e. the normal speed becomes ``e`` times the incoming one and the tangential speed is
  reduced by ``μ`` times the normal impulse per unit mass, ``μ(1+e)u``, but never reversed
  (it sticks instead). Any remaining component of ``v'`` into the surface (possible with a
  tilted ``n_b``) is removed. The particle is lifted ``1e-7`` m off the surface.
- **Resting contact.** If after a bounce the particle would leave with normal speed below
  ``a_in·dt`` (``a_in`` the acceleration towards the surface) it would land again within
  two steps: it then rests on the surface for the rest of the step, sliding under the
  tangential part of ``a`` and decelerated by kinetic friction ``μ·a_in`` (applied to the
  tangential velocity at the end of the step). A particle that starts a step resting on a
  plane (within ``2·LIFT``, no normal speed, pressed onto it) slides for the whole step
  straight away. At most ``MAX_HITS`` collisions are handled per
  step; time left after that is dropped (the particle waits in place).

Parameters of one candidate are a row of ``NP_BASE + 3·G`` numbers in the order of
``PARAM_NAMES`` followed by ``(nx, ny, nz)`` for each surface group.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["PARAM_NAMES", "NP_BASE", "MAX_HITS", "trace", "stats_sums", "render_frames",
           "n_emitted", "beam_basis", "normals"]

PARAM_NAMES = ("speed", "speed_sd", "lateral_sd", "accel_x", "accel_y", "accel_z", "rate",
               "lifetime", "resilience", "friction", "seed")
NP_BASE = len(PARAM_NAMES)
I_SPEED, I_SPEED_SD, I_LAT, I_AX, I_AY, I_AZ, I_RATE, I_LIFE, I_RES, I_FRIC, I_SEED = range(NP_BASE)
MAX_HITS = 6
#: batches smaller than this are mapped on one thread: waking the thread pool for a few
#: candidates costs more than it saves (measured: 4× the CPU time for batches of 16)
PARALLEL_MIN = 64
LIFT = 1e-7
_M64 = np.uint64(0xFFFFFFFFFFFFFFFF)


# -- counter-based random numbers ------------------------------------------------------------
@njit(cache=True, inline="always")
def _splitmix(z):
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def _hash_uniform(seed, k, j):
    """A uniform in (0, 1) that depends only on (seed, particle k, stream j)."""
    h = _splitmix(_splitmix(np.uint64(seed) ^ (np.uint64(k) * np.uint64(0xD1B54A32D192ED03)))
                  + np.uint64(j))
    return (np.float64(h >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _normal3(seed, k):
    u0, u1 = _hash_uniform(seed, k, 0), _hash_uniform(seed, k, 1)
    u2, u3 = _hash_uniform(seed, k, 2), _hash_uniform(seed, k, 3)
    r0 = math.sqrt(-2.0 * math.log(u0))
    r1 = math.sqrt(-2.0 * math.log(u2))
    return (r0 * math.cos(2 * math.pi * u1), r0 * math.sin(2 * math.pi * u1),
            r1 * math.cos(2 * math.pi * u3))


@njit(cache=True)
def _normals_kernel(seed, ks):
    out = np.empty((ks.shape[0], 3))
    for i in range(ks.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _normal3(seed, ks[i])
    return out


def normals(seed: int, ks) -> np.ndarray:
    """The three standard normals ``(M, 3)`` of particles ``ks`` (for tests and the baseline)."""
    return _normals_kernel(np.int64(seed), np.asarray(ks, np.int64))


# -- one exact step with collisions -------------------------------------------------------------
@njit(cache=True, inline="always")
def _roots(d0, vn, an, tau):
    """Roots of d0 + vn s + an s²/2 in (0, tau], ascending; inf where absent."""
    r1 = np.inf
    r2 = np.inf
    if abs(an) < 1e-14:
        if vn != 0.0:
            s = -d0 / vn
            if 0.0 < s <= tau:
                r1 = s
        return r1, r2
    a = 0.5 * an
    disc = vn * vn - 4.0 * a * d0
    if disc < 0.0:
        return r1, r2
    sq = math.sqrt(disc)
    q = -0.5 * (vn + (sq if vn >= 0 else -sq))
    s1 = q / a
    s2 = d0 / q if q != 0.0 else np.inf
    lo, hi = (s1, s2) if s1 <= s2 else (s2, s1)
    if 0.0 < lo <= tau:
        r1 = lo
        if 0.0 < hi <= tau:
            r2 = hi
    elif 0.0 < hi <= tau:
        r1 = hi
    return r1, r2


@njit(cache=True)
def _advance(x0, x1, x2, v0, v1, v2, h0, n, p, dt, tab, near):
    """Advance one particle by a step of ``h0`` seconds then ``n`` steps of ``dt`` (the law is
    in the module docstring). ``near`` is scratch space, one entry per surface group."""
    e, mu = p[I_RES], p[I_FRIC]
    S = tab.shape[0]
    G = near.shape[0]
    for it in range(n + 1):
        h = h0 if it == 0 else dt
        if h <= 0.0:
            continue
        ax, ay, az = p[I_AX], p[I_AY], p[I_AZ]
        tau = h
        slide = False
        sn0 = sn1 = sn2 = 0.0
        slide_a = 0.0
        slide_t = 0.0
        for s in range(S):
            # still resting on a plane from the step before (on it, no normal speed, pressed
            # onto it): slide at once, without the tiny bounce that would find it again
            if tab[s, 0] != 0:
                continue
            n0, n1, n2 = tab[s, 1], tab[s, 2], tab[s, 3]
            an = n0 * ax + n1 * ay + n2 * az
            if an < 0.0 and n0 * x0 + n1 * x1 + n2 * x2 - tab[s, 4] <= 2 * LIFT and \
                    abs(n0 * v0 + n1 * v1 + n2 * v2) <= 1e-9:
                ax -= an * n0
                ay -= an * n1
                az -= an * n2
                slide = True
                sn0, sn1, sn2 = n0, n1, n2
                slide_a = -an
                slide_t = tau
                break
        for _ in range(MAX_HITS):
            if tau <= 0.0:
                break
            vv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            aa = math.sqrt(ax * ax + ay * ay + az * az)
            reach = vv * tau + 0.5 * aa * tau * tau + 1e-6   # no surface farther than this can be hit
            for g in range(G):
                near[g] = 0   # 0: not yet tested, 1: near, 2: far
            best = tau
            hit = -1
            s = -1
            while s + 1 < S:
                s += 1
                if tab[s, 0] == 1:     # a triangle: skip its whole group when it is far
                    g = int(tab[s, 17])
                    if near[g] == 0:
                        dx, dy, dz = x0 - tab[s, 18], x1 - tab[s, 19], x2 - tab[s, 20]
                        near[g] = 1 if dx * dx + dy * dy + dz * dz <= (tab[s, 21] + reach) ** 2 else 2
                    if near[g] == 2:
                        s = int(tab[s, 22]) - 1   # the group's last row
                        continue
                n0, n1, n2 = tab[s, 1], tab[s, 2], tab[s, 3]
                d0 = n0 * x0 + n1 * x1 + n2 * x2 - tab[s, 4]
                if tab[s, 0] == 0 and d0 < 0.0:
                    # a plane bounds a solid half-space: a particle found behind it (pushed
                    # through by round-off where another surface meets it) is put back on it
                    x0 += (LIFT - d0) * n0
                    x1 += (LIFT - d0) * n1
                    x2 += (LIFT - d0) * n2
                    d0 = LIFT
                if abs(d0) > reach:
                    continue
                vn = n0 * v0 + n1 * v1 + n2 * v2
                an = n0 * ax + n1 * ay + n2 * az
                r1, r2 = _roots(d0, vn, an, best)
                if r1 == np.inf:
                    continue
                if tab[s, 0] == 0:
                    best = r1
                    hit = s
                    continue
                for r in (r1, r2):
                    if r == np.inf or r > best:
                        continue
                    wx = x0 + v0 * r + 0.5 * ax * r * r - tab[s, 5]
                    wy = x1 + v1 * r + 0.5 * ay * r * r - tab[s, 6]
                    wz = x2 + v2 * r + 0.5 * az * r * r - tab[s, 7]
                    q1 = wx * tab[s, 8] + wy * tab[s, 9] + wz * tab[s, 10]
                    q2 = wx * tab[s, 11] + wy * tab[s, 12] + wz * tab[s, 13]
                    beta = tab[s, 14] * q1 + tab[s, 15] * q2
                    gam = tab[s, 15] * q1 + tab[s, 16] * q2
                    if beta >= -1e-9 and gam >= -1e-9 and beta + gam <= 1.0 + 1e-9:
                        best = r
                        hit = s
                        break
            # advance to the hit (or to the end of the step)
            r = best
            x0 += v0 * r + 0.5 * ax * r * r
            x1 += v1 * r + 0.5 * ay * r * r
            x2 += v2 * r + 0.5 * az * r * r
            v0 += ax * r
            v1 += ay * r
            v2 += az * r
            tau -= r
            if hit < 0:
                tau = 0.0
                break
            # bounce: facing normal, perturbed bounce normal
            n0, n1, n2 = tab[hit, 1], tab[hit, 2], tab[hit, 3]
            d0 = n0 * x0 + n1 * x1 + n2 * x2 - tab[hit, 4]
            vn = n0 * v0 + n1 * v1 + n2 * v2
            sg = 1.0 if tab[hit, 0] == 0 or vn <= 0 else -1.0   # the side the particle came from
            f0, f1, f2 = sg * n0, sg * n1, sg * n2
            g = int(tab[hit, 17])
            b0 = f0 + p[NP_BASE + 3 * g]
            b1 = f1 + p[NP_BASE + 3 * g + 1]
            b2 = f2 + p[NP_BASE + 3 * g + 2]
            bl = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
            if bl > 1e-12:
                b0 /= bl
                b1 /= bl
                b2 /= bl
            u = -(v0 * b0 + v1 * b1 + v2 * b2)
            if bl <= 1e-12 or u <= 0.0:
                b0, b1, b2 = f0, f1, f2
                u = -(v0 * b0 + v1 * b1 + v2 * b2)
            if u < 0.0:
                u = 0.0
            t0, t1, t2 = v0 + u * b0, v1 + u * b1, v2 + u * b2
            tl = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            k = 0.0
            if tl > 0.0:
                k = 1.0 - mu * (1.0 + e) * u / tl
                if k < 0.0:
                    k = 0.0
            v0 = e * u * b0 + k * t0
            v1 = e * u * b1 + k * t1
            v2 = e * u * b2 + k * t2
            wn = v0 * f0 + v1 * f1 + v2 * f2
            if wn < 0.0:
                v0 -= wn * f0
                v1 -= wn * f1
                v2 -= wn * f2
                wn = 0.0
            a_in = -(ax * f0 + ay * f1 + az * f2)
            if a_in > 0.0 and wn < a_in * dt:
                # resting contact: slide for the rest of the step
                v0 -= wn * f0
                v1 -= wn * f1
                v2 -= wn * f2
                ax += a_in * f0
                ay += a_in * f1
                az += a_in * f2
                slide = True
                sn0, sn1, sn2 = f0, f1, f2
                slide_a = a_in
                slide_t = tau
            x0 += LIFT * f0
            x1 += LIFT * f1
            x2 += LIFT * f2
        if slide and mu > 0.0:
            wn = v0 * sn0 + v1 * sn1 + v2 * sn2
            t0, t1, t2 = v0 - wn * sn0, v1 - wn * sn1, v2 - wn * sn2
            tl = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            if tl > 0.0:
                k = 1.0 - mu * slide_a * slide_t / tl
                if k < 0.0:
                    k = 0.0
                v0 = wn * sn0 + k * t0
                v1 = wn * sn1 + k * t1
                v2 = wn * sn2 + k * t2
    return x0, x1, x2, v0, v1, v2


@njit(cache=True, inline="always")
def _emit(p, k, origin, d, bb1, bb2):
    z0, z1, z2 = _normal3(np.int64(p[I_SEED]), k)
    sp = p[I_SPEED] + p[I_SPEED_SD] * z0
    lat = p[I_LAT]
    v0 = sp * d[0] + lat * (z1 * bb1[0] + z2 * bb2[0])
    v1 = sp * d[1] + lat * (z1 * bb1[1] + z2 * bb2[1])
    v2 = sp * d[2] + lat * (z1 * bb1[2] + z2 * bb2[2])
    return origin[0], origin[1], origin[2], v0, v1, v2


@njit(cache=True, inline="always")
def _birth_index(tb, dt):
    j0 = int(math.ceil(tb / dt))
    if j0 * dt < tb:
        j0 += 1
    return j0


@njit(cache=True, inline="always")
def _n_emitted(rate, T):
    """Particles k = 0 … n−1 with k / rate ≤ T."""
    n = int(math.floor(rate * T)) + 1
    while n > 1 and (n - 1) / rate > T:
        n -= 1
    return n


# -- kernels -------------------------------------------------------------------------------------
@njit(parallel=True, cache=True)
def _trace_kernel(p, origin, d, bb1, bb2, dt, ks, js, tab, ng):
    """States of particles ``ks`` at the ascending grid instants ``js``."""
    M, NI = ks.shape[0], js.shape[0]
    pos = np.full((NI, M, 3), np.nan)
    vel = np.full((NI, M, 3), np.nan)
    alive = np.zeros((NI, M), np.bool_)
    rate, life = p[I_RATE], p[I_LIFE]
    for m in prange(M):
        near = np.empty(ng, np.int8)
        k = ks[m]
        tb = k / rate
        j0 = _birth_index(tb, dt)
        x0, x1, x2, v0, v1, v2 = _emit(p, k, origin, d, bb1, bb2)
        h0 = j0 * dt - tb
        j = j0
        for i in range(NI):
            if js[i] < j0:
                continue
            if js[i] * dt - tb >= life:
                break
            x0, x1, x2, v0, v1, v2 = _advance(x0, x1, x2, v0, v1, v2, h0, js[i] - j, p, dt, tab, near)
            h0 = 0.0
            j = js[i]
            pos[i, m, 0], pos[i, m, 1], pos[i, m, 2] = x0, x1, x2
            vel[i, m, 0], vel[i, m, 1], vel[i, m, 2] = v0, v1, v2
            alive[i, m] = True
    return pos, vel, alive


@njit(cache=True)
def _stats_one(p, origin, d, bb1, bb2, dt, js, stride, tab, ng, sums):
    """Add one candidate's sums ``(len(js), 8)``: count, Σr, Σr², Σρ, Σv (3), Σ|v|² over every
    ``stride``-th particle at the ascending grid instants ``js`` (r: distance from the origin,
    ρ: distance from the beam axis)."""
    NI = js.shape[0]
    jmax = js[NI - 1]
    near = np.empty(ng, np.int8)
    rate, life = p[I_RATE], p[I_LIFE]
    n = _n_emitted(rate, jmax * dt)
    for k in range(0, n, stride):
        tb = k / rate
        j0 = _birth_index(tb, dt)
        started = False
        h0 = j0 * dt - tb
        j = j0
        x0 = x1 = x2 = v0 = v1 = v2 = 0.0
        for i in range(NI):
            if js[i] < j0:
                continue
            if js[i] * dt - tb >= life:
                break
            if not started:
                x0, x1, x2, v0, v1, v2 = _emit(p, k, origin, d, bb1, bb2)
                started = True
            x0, x1, x2, v0, v1, v2 = _advance(x0, x1, x2, v0, v1, v2, h0, js[i] - j, p, dt, tab, near)
            h0 = 0.0
            j = js[i]
            rx, ry, rz = x0 - origin[0], x1 - origin[1], x2 - origin[2]
            r2 = rx * rx + ry * ry + rz * rz
            al = rx * d[0] + ry * d[1] + rz * d[2]
            sums[i, 0] += 1.0
            sums[i, 1] += math.sqrt(r2)
            sums[i, 2] += r2
            sums[i, 3] += math.sqrt(max(r2 - al * al, 0.0))
            sums[i, 4] += v0
            sums[i, 5] += v1
            sums[i, 6] += v2
            sums[i, 7] += v0 * v0 + v1 * v1 + v2 * v2


@njit(parallel=True, cache=True)
def _stats_parallel(P, origin, d, bb1, bb2, dt, js, stride, tab, ng):
    sums = np.zeros((P.shape[0], js.shape[0], 8))
    for b in prange(P.shape[0]):
        _stats_one(P[b], origin, d, bb1, bb2, dt, js, stride, tab, ng, sums[b])
    return sums


@njit(cache=True)
def _stats_serial(P, origin, d, bb1, bb2, dt, js, stride, tab, ng):
    sums = np.zeros((P.shape[0], js.shape[0], 8))
    for b in range(P.shape[0]):
        _stats_one(P[b], origin, d, bb1, bb2, dt, js, stride, tab, ng, sums[b])
    return sums


@njit(cache=True, inline="always")
def _splat(img, cam, x0, x1, x2, w):
    px, py, pz = x0 - cam[0, 0], x1 - cam[0, 1], x2 - cam[0, 2]
    z = px * cam[3, 0] + py * cam[3, 1] + pz * cam[3, 2]
    if z <= 0.05:
        return
    f, W, H = cam[4, 0], img.shape[1], img.shape[0]
    u = 0.5 * W + f * (px * cam[1, 0] + py * cam[1, 1] + pz * cam[1, 2]) / z - 0.5
    v = 0.5 * H - f * (px * cam[2, 0] + py * cam[2, 1] + pz * cam[2, 2]) / z - 0.5
    if u < -1.0 or v < -1.0 or u >= W or v >= H:
        return
    iu, iv = int(math.floor(u)), int(math.floor(v))
    fu, fv = u - iu, v - iv
    for dv in range(2):
        yy = iv + dv
        if yy < 0 or yy >= H:
            continue
        wv = fv if dv else 1.0 - fv
        for du in range(2):
            xx = iu + du
            if xx < 0 or xx >= W:
                continue
            img[yy, xx] += w * wv * (fu if du else 1.0 - fu)


@njit(parallel=True, cache=True)
def _render_kernel(P, origin, d, bb1, bb2, dt, js, stride, cam, H, W, fade, tab, ng):
    """Additive splats of every ``stride``-th particle into ``(B, F, H, W)`` intensity frames at
    the ascending grid instants ``js``; a particle's weight falls linearly from 1 at birth to
    ``1 − fade`` at death."""
    B, F = P.shape[0], js.shape[0]
    jmax = js[F - 1]
    out = np.zeros((B, F, H, W), np.float32)
    for b in prange(B):
        p = P[b]
        near = np.empty(ng, np.int8)
        rate, life = p[I_RATE], p[I_LIFE]
        n = _n_emitted(rate, jmax * dt)
        for k in range(0, n, stride):
            tb = k / rate
            j0 = _birth_index(tb, dt)
            if j0 > jmax:
                continue
            x0, x1, x2, v0, v1, v2 = _emit(p, k, origin, d, bb1, bb2)
            h0 = j0 * dt - tb
            j = j0
            for i in range(F):
                if js[i] < j0:
                    continue
                age = js[i] * dt - tb
                if age >= life:
                    break
                x0, x1, x2, v0, v1, v2 = _advance(x0, x1, x2, v0, v1, v2, h0, js[i] - j, p, dt, tab, near)
                h0 = 0.0
                j = js[i]
                _splat(out[b, i], cam, x0, x1, x2, 1.0 - fade * age / life)
    return out


@njit(cache=True)
def _splat_points(img, cam, pts, w):
    for i in range(pts.shape[0]):
        _splat(img, cam, pts[i, 0], pts[i, 1], pts[i, 2], w)


# -- Python entry points ----------------------------------------------------------------------------
def beam_basis(direction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit beam direction ``d`` and two unit vectors ``b1, b2`` perpendicular to it."""
    d = np.asarray(direction, float)
    if d.shape != (3,) or not np.linalg.norm(d) > 0:
        raise ValueError(f"beam direction must be a non-zero 3-vector, got {direction!r}")
    d = d / np.linalg.norm(d)
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    b1 = np.cross(d, helper)
    b1 /= np.linalg.norm(b1)
    return d, b1, np.cross(d, b1)


def _surf_args(surf):
    """The surfaces as one table ``(S, 23)``: kind, n (3), offset, a0 (3), e1 (3), e2 (3),
    ginv (3), group, group centre (3), group radius, first row after the group; and the
    number of groups."""
    end = np.searchsorted(surf.group, surf.group, side="right")   # rows of a group are contiguous
    tab = np.column_stack([surf.kind, surf.normal, surf.offset, surf.a0, surf.e1, surf.e2, surf.ginv,
                           surf.group, surf.gcenter[surf.group], surf.gradius[surf.group], end])
    return np.ascontiguousarray(tab, dtype=float), np.int64(surf.n_groups)


def _check_params(P, surf):
    P = np.ascontiguousarray(np.atleast_2d(np.asarray(P, float)))
    need = NP_BASE + 3 * surf.n_groups
    if P.shape[1] != need:
        raise ValueError(f"particle parameters must have {need} columns "
                         f"({NP_BASE} + 3 per surface group), got {P.shape[1]}")
    if np.any(P[:, I_RATE] <= 0) or np.any(P[:, I_LIFE] <= 0):
        raise ValueError("rate and lifetime must be positive")
    return P


def n_emitted(rate: float, T: float) -> int:
    """Number of particles born in ``[0, T]`` (particles ``k`` with ``k / rate ≤ T``)."""
    return int(_n_emitted(float(rate), float(T)))


def _sorted_steps(js):
    js = np.asarray(js, np.int64).ravel()
    if js.size == 0 or js.min() < 0:
        raise ValueError("instants must be a non-empty list of non-negative step indices")
    u, inv = np.unique(js, return_inverse=True)
    return u, inv


def trace(p, beam, surf, dt, ks, js):
    """States of particles ``ks`` at grid instants ``js`` (times ``js·dt``) for one candidate.

    Returns ``pos (S, M, 3)``, ``vel (S, M, 3)`` (NaN where not alive) and ``alive (S, M)``.
    ``beam`` is ``(origin, d, b1, b2)``.
    """
    p = _check_params(p, surf)[0]
    u, inv = _sorted_steps(js)
    pos, vel, alive = _trace_kernel(p, *beam, float(dt), np.asarray(ks, np.int64), u, *_surf_args(surf))
    return pos[inv], vel[inv], alive[inv]


def stats_sums(P, beam, surf, dt, js, stride):
    """Raw sums ``(B, len(js), 8)`` of every ``stride``-th particle's state at grid instants ``js``."""
    P = _check_params(P, surf)
    u, inv = _sorted_steps(js)
    kernel = _stats_parallel if len(P) >= PARALLEL_MIN else _stats_serial
    return kernel(P, *beam, float(dt), u, int(stride), *_surf_args(surf))[:, inv]


def render_frames(P, beam, surf, dt, frame_js, cam, height, width, stride=1, fade=0.7):
    """Intensity frames ``(B, F, H, W)`` float32 at grid instants ``frame_js`` (ascending)."""
    P = _check_params(P, surf)
    frame_js = np.asarray(frame_js, np.int64)
    if np.any(np.diff(frame_js) <= 0) or frame_js.min() < 0:
        raise ValueError("frame steps must be ascending non-negative integers")
    return _render_kernel(P, *beam, float(dt), frame_js, int(stride), np.asarray(cam, float), int(height),
                          int(width), float(fade), *_surf_args(surf))


def splat_points(img, cam, pts, weight):
    """Add bilinear splats of points ``(n, 3)`` into ``img (H, W)`` float32 in place."""
    _splat_points(img, np.asarray(cam, float), np.ascontiguousarray(pts, dtype=float), float(weight))
