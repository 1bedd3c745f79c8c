"""Benchmark: a whole lighting gallery on the demo room (Marks et al. 1997, §2.4).

From |L| = H × T candidate lights (default 500 × 8 = 4,000) to |I| = 584 gallery lights with
512×400 images: thumbnails and eq. 1 outputs for every candidate, the dim-light cutoff,
selection (fig. 1), the hierarchy (w = 8, h = 3) when the arrangement module is present,
and the media of every gallery light. The paper: about 5 h for the full-size images alone
on a MIPS R10000; the goal here is ≤ 120 s.

Baseline measured in the same run: rendering each light *from scratch* — re-tracing the
primary rays for every light and giving it its own shadow rays (the same shadow algorithm,
so the same image) — on a sample of the same lights at both resolutions, against the
shared path as the product runs it (the mapping's batches; the media's chunks of 16, by
class and position), extrapolated to the whole workload. Full-size lights are sampled per
class (point/spot, area: an area light costs several times a point light) and weighted
by the class's share of the gallery, so the sample's mix does not move the figure.
Shared and from-scratch runs alternate (``--repeat``) and the medians are printed. The from-scratch G-buffer is the
product's own (camera rays, hits and their structure-of-arrays copies, the lattice's
cells, all in numba over the pool), so the baseline carries no serial overhead a
from-scratch renderer would not. The wall-time ratio is the headline (what a user waits
for, as with the 120 s); the CPU-time ratio is printed beside it and is lower, mostly
because a 64×50 thumbnail rendered from scratch is too little work to keep two cores busy
(about 1.1 cores, against 1.7 for the shared path's batches). Also
printed: the shadow lattice's rays and image error against tracing every pixel; wall and
CPU time per phase (the machine is shared: CPU time is the steadier figure), rays per
second, and the ratio baseline / shared.

    PYTHONPATH=src python benchmarks/lighting.py [--positions 500] [--n 584] [--sample 32]
        [--thumb-sample 256] [--repeat 5]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _run(fn):
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def alternate(shared, scratch, repeat):
    """Median (wall, cpu) of ``shared()`` and of ``scratch()``, run alternately ``repeat``
    times, so that a change in the machine's load falls on both alike."""
    a, b = [], []
    for _ in range(repeat):
        a.append(_run(shared))
        b.append(_run(scratch))
    return tuple(np.median(a, axis=0)), tuple(np.median(b, axis=0))


class Clock:
    def __init__(self):
        self.rows = []

    def __call__(self, name):
        clock = self

        class _T:
            def __enter__(self):
                self.w, self.c = time.perf_counter(), time.process_time()
                return self

            def __exit__(self, *a):
                self.wall = time.perf_counter() - self.w
                self.cpu = time.process_time() - self.c
                clock.rows.append((name, self.wall, self.cpu))
        return _T()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--positions", type=int, default=500)
    ap.add_argument("--n", type=int, default=584)
    ap.add_argument("--sample", type=int, default=32,
                    help="full-size lights of each class (point/spot, area) rendered from scratch for the baseline")
    ap.add_argument("--thumb-sample", type=int, default=256, help="thumbnail lights rendered from scratch")
    ap.add_argument("--repeat", type=int, default=5,
                    help="alternate shared and from-scratch runs this often; medians are printed")
    ap.add_argument("--out", type=Path, default=None, help="keep the media here")
    ap.add_argument("--packets", action="store_true",
                    help="query Embree 16 rays at a time from numba (not thread-safe; see _embree) instead of "
                         "through embreex's scenes, the default")
    a = ap.parse_args(argv)

    from designgallery.systems.lighting import LightingSystem
    from designgallery.systems.lighting._gbuffer import Tracer
    from designgallery.systems.lighting._render import (_take, auto_stride, light_arrays, plan_chunks,
                                                        render_chunked, render_from_scratch)

    clock = Clock()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} "
          f"(shared machine: wall times vary with load)", flush=True)
    with clock("setup (scene, warm numba)"):
        s = LightingSystem(positions=a.positions)
        if a.packets:                                       # 16-ray packets instead of embreex's scenes
            s.tracer = Tracer(s.scene.vertices, s.scene.faces, packets=True)
        s.map(s.candidates()[:8])
    print(f"Embree queried through {type(s.tracer.scene).__name__}", flush=True)
    tr = s.tracer
    with clock("candidates"):
        C = s.candidates()
    import designgallery as dg
    r0 = tr.rays
    batch = s.defaults["batch"]
    with clock(f"thumbnails + eq. 1 + cutoff + selection ({len(C)} -> {a.n})"):
        res = dg.disperse(s.space, s.map, n=a.n, method="selection", candidates=C, batch=batch,
                          metric="manhattan", reject=s.reject)
    rays_thumb = tr.rays - r0
    chosen = res.inputs
    n = len(chosen)
    with clock("hierarchy arrangement (METIS)"):
        dg.arrange(res.outputs, kind="hierarchy", metric="manhattan", branching=8, height=3)
    out = a.out or Path(tempfile.mkdtemp(prefix="dg-lighting-bench-"))
    media = out / "media"
    media.mkdir(parents=True, exist_ok=True)
    r1 = tr.rays
    with clock(f"media of {n} gallery lights: 512x400 render + linear f16.gz + 3 PNGs"):
        s.render(chosen, media, [f"e{k:04d}" for k in range(n)])
    rays_full = tr.rays - r1

    # Baseline on a sample of the same lights, from scratch.
    rng = np.random.default_rng(0)
    # thumbnails: whole hook positions (all T types), as the mapping's position-major batches see them
    T = len(s.types)
    pos_t = np.sort(rng.choice(len(C) // T, max(1, a.thumb_sample // T), replace=False))
    smp_t = (pos_t[:, None] * T + np.arange(T)).ravel()
    # full size: a sample of each class (point/spot, area — an area light's 16-sample soft shadows
    # cost several times a point light's), weighted by the class's share of the gallery
    area_c = light_arrays(chosen, s.types, full=True).cls == 2
    classes = [(label, np.flatnonzero(mask)) for label, mask in (("point/spot", ~area_c), ("area", area_c))
               if mask.any()]
    smp_c = [(label, np.sort(rng.choice(idx, min(a.sample, len(idx)), replace=False)), len(idx))
             for label, idx in classes]
    smp_f = np.sort(np.concatenate([sm for _, sm, _ in smp_c]))
    G_t = s.gbuffer(64, 50)
    G_f = s.gbuffer(512, 400)
    Lt, Lf = light_arrays(C[smp_t], s.types), light_arrays(chosen[smp_f], s.types, full=True)
    shared_t, scratch_t = alternate(lambda: render_chunked(tr, G_t, Lt, s.r0),          # as the mapping does
                                    lambda: render_from_scratch(tr, s.scene, s.camera, 64, 50, Lt, s.r0), a.repeat)
    by_class = []
    for label, sm, count in smp_c:
        Lc = light_arrays(chosen[sm], s.types, full=True)
        cs = [_take(Lc, c) for c in plan_chunks(Lc.pos, Lc.cls)]          # the media's chunks, as render() makes them
        sh, sc = alternate(lambda: [render_chunked(tr, G_f, L, s.r0) for L in cs],
                           lambda: render_from_scratch(tr, s.scene, s.camera, 512, 400, Lc, s.r0), a.repeat)
        by_class.append((label, Lc.m, count, sh, sc))
    # per gallery light: each class's cost per light, weighted by its share of the gallery
    shared_f = tuple(sum(cnt * sh[k] / m for _, m, cnt, sh, _ in by_class) / n for k in (0, 1))
    scratch_f = tuple(sum(cnt * sc[k] / m for _, m, cnt, _, sc in by_class) / n for k in (0, 1))
    chunks = [_take(Lf, c) for c in plan_chunks(Lf.pos, Lf.cls)]
    rr = tr.rays
    t0 = time.perf_counter()
    for L in chunks:
        render_chunked(tr, G_f, L, s.r0)
    wall_f_sample = time.perf_counter() - t0
    rays_f_sample = tr.rays - rr
    rr, err = tr.rays, []
    for L in chunks:                                         # the lattice's error: against every pixel traced
        lat, every = render_chunked(tr, G_f, L, s.r0), render_chunked(tr, G_f, L, s.r0, stride=1)
        err.extend(np.abs(lat - every).sum(axis=(1, 2, 3)) / np.maximum(every.sum(axis=(1, 2, 3)), 1e-30))
    rays_exact = tr.rays - rr - rays_f_sample
    err = np.array(err)

    total_w = sum(r[1] for r in clock.rows[1:])
    total_c = sum(r[2] for r in clock.rows[1:])
    print(f"\n{'phase':62s} {'wall s':>8s} {'cpu s':>8s}")
    for name, w, cpu in clock.rows:
        print(f"{name:62s} {w:8.2f} {cpu:8.2f}")
    print(f"{'whole gallery (after setup)':62s} {total_w:8.2f} {total_c:8.2f}   goal <= 120 s wall")
    print(f"\n{res.n_evaluations} candidates evaluated, {res.n_rejected} dropped by the dim-light cutoff, "
          f"{res.n_invalid} invalid")
    tw, fw = clock.rows[2][1], clock.rows[4][1]
    print(f"rays: thumbnails {rays_thumb / 1e6:.1f} M ({rays_thumb / tw / 1e6:.2f} M rays/s wall, incl. shading "
          f"and selection), full size {rays_full / 1e6:.1f} M ({rays_full / fw / 1e6:.2f} M rays/s wall, incl. "
          f"shading and writing the media)")
    sw = wall_f_sample
    print(f"full-size rendering alone, on the sample: {Lf.m * 512 * 400 / 1e3:.0f} k pixels, "
          f"{rays_f_sample / 1e6:.1f} M shadow rays in {sw:.2f} s wall ({rays_f_sample / sw / 1e6:.2f} M rays/s "
          f"incl. shading)")
    print(f"shadow lattice every {auto_stride(512)} pixels at 512x400: {rays_f_sample / 1e6:.1f} M rays where tracing "
          f"every pixel takes {rays_exact / 1e6:.1f} M; image difference |lattice - every pixel| / |every pixel|: "
          f"median {np.median(err):.4f}, max {err.max():.4f} over the {Lf.m} sampled lights")
    sh, sc, m = shared_t, scratch_t, len(smp_t)
    print(f"per light, thumbnail (64x50 rays): from scratch {sc[0] / m * 1e3:.1f} ms wall / {sc[1] / m * 1e3:.1f} "
          f"ms cpu; shared {sh[0] / m * 1e3:.1f} / {sh[1] / m * 1e3:.1f} -> ratio {sc[0] / sh[0]:.1f}x wall, "
          f"{sc[1] / max(sh[1], 1e-9):.1f}x cpu")
    for label, m, count, sh, sc in by_class:
        print(f"per light, full size, {label} ({count} of the gallery, {m} sampled): from scratch "
              f"{sc[0] / m * 1e3:.1f} ms wall / {sc[1] / m * 1e3:.1f} cpu, shared {sh[0] / m * 1e3:.1f} / "
              f"{sh[1] / m * 1e3:.1f} -> {sc[0] / sh[0]:.1f}x wall, {sc[1] / max(sh[1], 1e-9):.1f}x cpu")
    sh, sc = shared_f, scratch_f
    print(f"per light, full size (512x400), weighted by class: from scratch {sc[0] * 1e3:.1f} ms wall / "
          f"{sc[1] * 1e3:.1f} ms cpu; shared {sh[0] * 1e3:.1f} / {sh[1] * 1e3:.1f} -> ratio {sc[0] / sh[0]:.1f}x "
          f"wall, {sc[1] / max(sh[1], 1e-9):.1f}x cpu")
    nt, nf = len(C), n
    for k, label in ((0, "wall"), (1, "cpu")):
        base = scratch_t[k] / len(smp_t) * nt + scratch_f[k] * nf
        ours = shared_t[k] / len(smp_t) * nt + shared_f[k] * nf
        print(f"rendering the whole workload ({nt} thumbnails + {nf} full size), extrapolated from the samples: "
              f"re-tracing primary rays per light {base:.1f} s {label}, shared {ours:.1f} s -> ratio "
              f"{base / ours:.1f}x (goal >= 10x)")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}; media in {out}")


if __name__ == "__main__":
    sys.exit(main())
