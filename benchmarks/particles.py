"""Benchmark of the particle-system system (paper §4.3) against a plain-numpy engine.

Prints, in one run:

1. the time for 100,000 evolution trials of the subsampled mapping (paper: about 6 h on a
   MIPS R10000; goal here ≤ 60 s), with particle·steps per second. With
   ``designgallery.disperse`` available it runs the real evolution (n = 256 + 100,000 trials);
   otherwise it maps 100,000 perturbations of 256 random members in the system's batches,
   which is the same mapping work;
2. the time for the 256 full animations with every particle (paper: a little under 5 h;
   goal ≤ 120 s), with particle·steps per second;
3. the same physics written in vectorised numpy (over particles, per step; the resting-
   contact rule left out), timed on the same candidates in the same run, and the ratio.

The load average is printed: on a shared machine all figures move with it.

    PYTHONPATH=src python benchmarks/particles.py [--trials 100000] [--n 256] [--quick]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import designgallery as dg
from designgallery.systems.particles import _engine as E
from designgallery.systems.particles._scene import camera_basis


def particle_steps(system, P, stride, js):
    """Exact number of particle-steps the engine takes for candidates P (every stride-th
    particle, each simulated from birth to the last instant of js at which it is alive)."""
    js = np.asarray(js)
    total = 0
    for p in P:
        rate, life = p[E.I_RATE], p[E.I_LIFE]
        k = np.arange(0, E.n_emitted(rate, js.max() * system.dt), stride)
        tb = k / rate
        j0 = np.ceil(tb / system.dt - 1e-12)
        last = np.full(len(k), -1.0)
        for j in js:
            alive = (j >= j0) & (j * system.dt - tb < life)
            last = np.where(alive, np.maximum(last, j), last)
        ok = last >= 0
        total += float((last[ok] - j0[ok] + 1).sum())
    return total


# -- the plain-numpy baseline -------------------------------------------------------------------
def numpy_steps(system, p, ks, n_steps):
    """Advance particles ``ks`` of candidate ``p`` from their births over ``n_steps`` grid steps,
    vectorised over particles with numpy (same emission, exact parabola, restitution and
    Coulomb friction on planes and triangles; no resting-contact rule). Returns positions."""
    s, dt = system.surf, system.dt
    o, d, b1, b2 = system.beam
    z = E.normals(int(p[E.I_SEED]), ks)
    v = (p[E.I_SPEED] + p[E.I_SPEED_SD] * z[:, :1]) * d + p[E.I_LAT] * (z[:, 1:2] * b1 + z[:, 2:3] * b2)
    x = np.tile(o, (len(ks), 1))
    a = p[[E.I_AX, E.I_AY, E.I_AZ]]
    e, mu = p[E.I_RES], p[E.I_FRIC]
    tb = ks / p[E.I_RATE]
    j0 = np.ceil(tb / dt)
    pert = p[E.NP_BASE:].reshape(-1, 3)
    life = p[E.I_LIFE]
    for j in range(1, n_steps + 1):
        act = np.flatnonzero((j >= j0) & ((j - 1) * dt - tb < life))     # alive during this step
        xs, vs = x[act], v[act]
        tau = np.clip(j * dt - np.maximum(tb[act], (j - 1) * dt), 0, dt)
        for _ in range(E.MAX_HITS):
            d0 = xs @ s.normal.T - s.offset                       # (M, S)
            vn, an = vs @ s.normal.T, a @ s.normal.T
            A = 0.5 * an
            disc = vn ** 2 - 4 * A * d0
            with np.errstate(all="ignore"):
                sq = np.sqrt(np.maximum(disc, 0))
                q = -0.5 * (vn + np.where(vn >= 0, sq, -sq))
                r1 = np.where(np.abs(A) > 1e-14, q / A, -d0 / vn)
                r2 = np.where(np.abs(A) > 1e-14, d0 / q, np.inf)
            best = np.full(len(xs), np.inf)
            hit = np.full(len(xs), -1)
            for r in (r1, r2):
                ok = (disc >= 0) & (r > 0) & (r <= tau[:, None])
                r = np.where(ok, r, 0.0)
                P = xs[:, None] + vs[:, None] * r[..., None] + 0.5 * a * r[..., None] ** 2 - s.a0
                q1, q2 = (P * s.e1).sum(-1), (P * s.e2).sum(-1)
                be = s.ginv[:, 0] * q1 + s.ginv[:, 1] * q2
                ga = s.ginv[:, 1] * q1 + s.ginv[:, 2] * q2
                ok &= (s.kind == 0) | ((be >= -1e-9) & (ga >= -1e-9) & (be + ga <= 1 + 1e-9))
                rr = np.where(ok, r, np.inf)
                m = rr.min(axis=1)
                better = m < best
                best = np.where(better, m, best)
                hit = np.where(better, rr.argmin(axis=1), hit)
            h = np.where(hit >= 0, best, tau)
            xs = xs + vs * h[:, None] + 0.5 * a * h[:, None] ** 2
            vs = vs + a * h[:, None]
            tau = tau - h
            bi = np.flatnonzero(hit >= 0)
            if bi.size == 0:
                break
            n = s.normal[hit[bi]]
            sg = np.where((s.kind[hit[bi]] == 0) | ((vs[bi] * n).sum(1) <= 0), 1.0, -1.0)[:, None]
            f = sg * n
            nb = f + pert[s.group[hit[bi]]]
            nb /= np.linalg.norm(nb, axis=1, keepdims=True)
            vb = vs[bi]
            u = -(vb * nb).sum(1, keepdims=True)
            nb = np.where(u > 0, nb, f)
            u = np.maximum(-(vb * nb).sum(1, keepdims=True), 0)
            vt = vb + u * nb
            tl = np.linalg.norm(vt, axis=1, keepdims=True)
            with np.errstate(all="ignore"):
                k = np.where(tl > 0, np.maximum(0, 1 - mu * (1 + e) * u / tl), 0)
            vb = e * u * nb + k * vt
            wn = np.minimum((vb * f).sum(1, keepdims=True), 0)
            vs[bi] = vb - wn * f
            xs[bi] += E.LIFT * f
        x[act], v[act] = xs, vs
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=100_000)
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--quick", action="store_true", help="10,000 trials, 32 animations")
    args = ap.parse_args(argv)
    if args.quick:
        args.trials, args.n = 10_000, 32
    system = dg.system("particles")
    batch = system.defaults["batch"]
    rng = np.random.default_rng(0)
    print(f"particles benchmark: {system}, stride {system.stride}, {system.steps} steps of "
          f"{system.dt * 1000:.1f} ms, {os.cpu_count()} CPUs, load average {os.getloadavg()}")
    X0 = system.space.sample(args.n, rng)
    system.map(X0[:2]); system.frames(X0[:1], [system.steps // 2])   # compile / load the cache

    # 1. evolution trials
    try:
        disperse = dg.disperse
    except (AttributeError, ImportError, ModuleNotFoundError):
        disperse = None
    t0, c0 = time.perf_counter(), time.process_time()
    if disperse is not None:
        res = disperse(system.space, system.map, n=args.n, method="evolution", trials=args.trials,
                       batch=batch, seed=0, metric=system.metric, scale=system.scale)
        Xall = None
        X_media = res.inputs
        how = f"dg.disperse(method='evolution', n={args.n}, trials={args.trials}, batch={batch})"
    else:
        system.map(X0)
        Xall = []
        for a in range(0, args.trials, batch):
            idx = rng.integers(0, args.n, min(batch, args.trials - a))
            Xb = system.space.perturb(X0[idx], 0.05, rng)
            system.map(Xb)
            Xall.append(Xb)
        X_media = X0
        how = f"{args.n} random + {args.trials} perturbations mapped in batches of {batch} (no dg.disperse on this branch)"
    t_evo, c_evo = time.perf_counter() - t0, time.process_time() - c0
    if Xall is not None:
        Xs = np.concatenate([X0] + Xall)
    else:
        Xs = system.space.perturb(X0[rng.integers(0, args.n, args.trials)], 0.05, rng)
    sub = rng.choice(len(Xs), size=min(2000, len(Xs)), replace=False)
    ps_evo = particle_steps(system, system.params(Xs[sub]), system.stride, system.js) * len(Xs) / len(sub)
    print(f"\n1. evolution: {how}")
    print(f"   {t_evo:.1f} s wall ({c_evo:.1f} s CPU)  [paper: ~6 h; goal ≤ 60 s]  "
          f"{ps_evo / t_evo / 1e6:.1f} M particle·steps/s  ({ps_evo / len(Xs):.0f} per candidate)")

    # 2. full animations
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        system.render(X_media, Path(tmp) / "media", [f"e{i:04d}" for i in range(len(X_media))])
        t_anim, c_anim = time.perf_counter() - t0, time.process_time() - c0
        size = sum(f.stat().st_size for f in (Path(tmp) / "media").iterdir())
    js = system.animation_steps()
    ps_anim = particle_steps(system, system.params(X_media), 1, js)
    ps_anim += particle_steps(system, system.params(X_media), 1, system.js)   # the detail statistics
    print(f"\n2. {len(X_media)} full animations ({len(js)} frames of {system.size[0]}x{system.size[1]}, every particle): "
          f"{t_anim:.1f} s wall ({c_anim:.1f} s CPU)  [paper: < 5 h; goal ≤ 120 s]  "
          f"{ps_anim / t_anim / 1e6:.1f} M particle·steps/s, {size / 1e6:.1f} MB of media")

    # 3. numpy baseline: the same job (every 25th particle of 3 candidates, to the end)
    P = system.params(X_media[:3])
    t_np = t_nb = ps = 0.0
    for p in P:
        ks = np.arange(0, E.n_emitted(p[E.I_RATE], system.duration), 25)
        t0 = time.perf_counter()
        numpy_steps(system, p, ks, system.steps)
        t_np += time.perf_counter() - t0
        t0 = time.perf_counter()
        # the engine's full-run path (each particle from birth to death or the end)
        E.render_frames(p[None], system.beam, system.surf, system.dt, np.arange(1, system.steps + 1),
                        camera_basis(system.camera, 1, 1), 1, 1, stride=25)
        t_nb += time.perf_counter() - t0
        ks_alive = ks / p[E.I_RATE]
        ps += float((np.minimum(np.ceil((ks_alive + p[E.I_LIFE]) / system.dt), system.steps)
                     - np.ceil(ks_alive / system.dt) + 1).sum())
    print(f"\n3. the same job in plain numpy (vectorised over particles): {t_np:.2f} s, "
          f"{ps / t_np / 1e6:.2f} M particle·steps/s; numba engine {t_nb:.3f} s, "
          f"{ps / t_nb / 1e6:.1f} M/s → ratio {t_np / t_nb:.0f}×")
    print(f"   at that rate numpy would need ≈ {ps_evo / (ps / t_np):.0f} s for the trials and "
          f"≈ {ps_anim / (ps / t_np):.0f} s for the animations' simulation")
    print(f"\nload average at the end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
