"""Benchmark: a whole lighting gallery on the demo room (Marks et al. 1997, §2.4).

From |L| = H × T candidate lights (default 500 × 8 = 4,000) to |I| = 584 gallery lights with
512×400 images: thumbnails and eq. 1 outputs for every candidate, the dim-light cutoff,
selection (fig. 1), the hierarchy (w = 8, h = 3) when the arrangement module is present,
and the media of every gallery light. The paper: about 5 h for the full-size images alone
on a MIPS R10000; the goal here is ≤ 120 s.

Baseline measured in the same run: rendering each light *from scratch* — re-tracing the
primary rays for every light and giving it its own shadow rays — on a sample of the same
lights at both resolutions, extrapolated to the whole workload. Printed: wall and CPU time
per phase (the machine is shared: CPU time is the steadier figure), rays per second, and
the ratio baseline / shared.

    PYTHONPATH=src python benchmarks/lighting.py [--positions 500] [--n 584] [--sample 16]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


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


def select(Y, n, metric_l1=True):
    """Fig. 1 selection, vectorised: repeatedly add the candidate farthest (L1) from the set."""
    try:
        import designgallery as dg
        res = dg.disperse(None, lambda X: Y[X[:, 0].astype(int)], n=n, method="selection",
                          candidates=np.arange(len(Y), dtype=float)[:, None], metric="manhattan")
        return res.inputs[:, 0].astype(int), "designgallery.disperse"
    except Exception:
        pass
    chosen = [int(np.argmax(Y.sum(1)))]
    d = np.abs(Y - Y[chosen[0]]).sum(1)
    for _ in range(n - 1):
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.abs(Y - Y[i]).sum(1))
    return np.array(chosen), "inline fig. 1"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--positions", type=int, default=500)
    ap.add_argument("--n", type=int, default=584)
    ap.add_argument("--sample", type=int, default=16, help="lights rendered from scratch for the baseline")
    ap.add_argument("--out", type=Path, default=None, help="keep the media here")
    a = ap.parse_args(argv)

    from designgallery.systems.lighting import LightingSystem
    from designgallery.systems.lighting._render import light_arrays, render_from_scratch, render_lights

    clock = Clock()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} "
          f"(shared machine: wall times vary with load)", flush=True)
    with clock("setup (scene, warm numba)"):
        s = LightingSystem(positions=a.positions)
        s.map(s.candidates()[:8])
    tr = s.tracer
    with clock("candidates"):
        C = s.candidates()
    r0 = tr.rays
    with clock(f"thumbnails + eq. 1 for {len(C)} candidates"):
        batch = s.defaults["batch"]
        Y = np.concatenate([s.map(C[i:i + batch]) for i in range(0, len(C), batch)])
    rays_thumb = tr.rays - r0
    with clock("dim-light cutoff + selection"):
        keep = np.flatnonzero(~s.reject(Y))
        n = min(a.n, len(keep))
        idx, how = select(Y[keep], n)
        chosen = keep[idx]
    arranged = "skipped (designgallery.arrange not available)"
    try:
        import designgallery as dg
        with clock("hierarchy arrangement (METIS)"):
            dg.arrange(Y[chosen], kind="hierarchy", metric="manhattan", branching=8, height=3)
        arranged = "done"
    except Exception as e:  # the arrangement module may not have landed yet
        arranged = f"skipped ({type(e).__name__}: {e})"[:100]
    r1 = tr.rays
    out = a.out or Path(tempfile.mkdtemp(prefix="dg-lighting-bench-"))
    with clock(f"media for {n} gallery lights (512x400 linear + PNGs)"):
        s.render(C[chosen], out / "media", [f"e{i:04d}" for i in range(n)])
    rays_full = tr.rays - r1

    # Baseline on a sample of the same lights, from scratch.
    rng = np.random.default_rng(0)
    smp_t = np.sort(rng.choice(len(C), a.sample, replace=False))
    smp_f = np.sort(rng.choice(chosen, min(a.sample, n), replace=False))
    G_t = s.gbuffer(64, 50)
    G_f = s.gbuffer(512, 400)
    Lt, Lf = light_arrays(C[smp_t], s.types), light_arrays(C[smp_f], s.types, full=True)
    t = time.perf_counter(); c = time.process_time()
    render_lights(tr, G_t, Lt, s.r0)
    shared_t = (time.perf_counter() - t, time.process_time() - c)
    t = time.perf_counter(); c = time.process_time()
    render_from_scratch(tr, s.scene, s.camera, 64, 50, Lt, s.r0)
    scratch_t = (time.perf_counter() - t, time.process_time() - c)
    t = time.perf_counter(); c = time.process_time()
    render_lights(tr, G_f, Lf, s.r0)
    shared_f = (time.perf_counter() - t, time.process_time() - c)
    t = time.perf_counter(); c = time.process_time()
    render_from_scratch(tr, s.scene, s.camera, 512, 400, Lf, s.r0)
    scratch_f = (time.perf_counter() - t, time.process_time() - c)

    total_w = sum(r[1] for r in clock.rows[1:])
    total_c = sum(r[2] for r in clock.rows[1:])
    print(f"\n{'phase':58s} {'wall s':>8s} {'cpu s':>8s}")
    for name, w, cpu in clock.rows:
        print(f"{name:58s} {w:8.2f} {cpu:8.2f}")
    print(f"{'whole gallery (after setup)':58s} {total_w:8.2f} {total_c:8.2f}   goal <= 120 s wall")
    print(f"\nselection: {how}; arrangement: {arranged}")
    tw = clock.rows[2][1]
    fw = clock.rows[-1][1]
    print(f"rays: thumbnails {rays_thumb / 1e6:.1f} M ({rays_thumb / tw / 1e6:.2f} M rays/s incl. shading), "
          f"full-size {rays_full / 1e6:.1f} M ({rays_full / fw / 1e6:.2f} M rays/s incl. shading)")
    for label, sh, sc in (("thumbnail (64x50 rays)", shared_t, scratch_t), ("full size (512x400)", shared_f, scratch_f)):
        print(f"baseline {label}: from scratch {sc[0]:.3f} s wall / {sc[1]:.3f} s cpu vs shared "
              f"{sh[0]:.3f} / {sh[1]:.3f} for {a.sample} lights -> ratio {sc[0] / sh[0]:.1f}x wall, "
              f"{sc[1] / max(sh[1], 1e-9):.1f}x cpu")
    est_w = scratch_t[0] / a.sample * len(C) + scratch_f[0] / len(smp_f) * n
    est_c = scratch_t[1] / a.sample * len(C) + scratch_f[1] / len(smp_f) * n
    ours_w = clock.rows[2][1] + clock.rows[-1][1]
    ours_c = clock.rows[2][2] + clock.rows[-1][2]
    print(f"whole workload, re-tracing primary rays for every light (extrapolated): {est_w:.1f} s wall, "
          f"{est_c:.1f} s cpu; shared: {ours_w:.1f} s wall, {ours_c:.1f} s cpu -> ratio "
          f"{est_w / ours_w:.1f}x wall, {est_c / ours_c:.1f}x cpu (goal >= 10x)")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}; media in {out}")


if __name__ == "__main__":
    sys.exit(main())
