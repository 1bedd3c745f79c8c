"""Lighting: the shadow-ray figures of docs/systems/lighting.md, measured on the demo room.

1. Embree packets: the same shadow rays (from every pixel a 512×400 camera ray hits to
   ``--lights`` hook positions of the candidate set) answered by the product's
   :class:`PacketScene` (``rtcOccluded16`` from numba) and by embreex's own single-ray scene
   (the baseline, what embreex offers), each on one thread, alternating ``--repeat`` times
   (medians): ns per ray, wall and CPU, the ratio, and the share of answers that agree.
2. The shadow lattice on the gallery: the demo room's ``--n`` gallery lights (selection from
   its candidates, as ``benchmarks/lighting.py`` builds them), each rendered at 512×400 in the
   media's chunks with the lattice (the product) and tracing every pixel: shadow rays per
   light of each class, and the image difference ``|lattice − every pixel| / |every pixel|``
   (L1 over the image), median and max per class.
3. Against a converged reference (144 samples per pixel, every pixel traced, no adaptive
   sampling): for the ``--worst`` area lights with the largest difference in 2, the error
   ``|image − reference| / |reference|`` of the lattice and of tracing every pixel with the
   same 16 samples.
4. The fine level's edge blending (``FINE_SPREAD``, 0.5): on ``--fine-sample`` random area
   gallery lights (and the reference of each), rendered with it, with 0.25, and with 0 (edge
   cells traced per pixel): shadow rays of each, and, on the pixels 0.5 blends that 0 traces,
   the error against the reference of each.

The machine is shared: wall times move with the load (CPU time is printed beside them).

Run: PYTHONPATH=src python benchmarks/lighting_shadows.py [--positions 500] [--n 584]
    [--worst 8] [--fine-sample 8] [--lights 16] [--repeat 3]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def embree_part(s, lights: int, repeat: int):
    from designgallery.systems.lighting._embree import EmbreexScene, embree_scene
    tr = s.tracer
    G = s.gbuffer(512, 400)
    P, N = G.P[G.hit], G.N[G.hit]
    C = s.candidates()
    T = len(s.types)
    pos = C[::T][:lights, :3]                                  # hook positions, one per position
    origin = P + G.eps * N
    O = np.concatenate([origin] * len(pos))
    D = np.concatenate([p - origin for p in pos])              # unnormalised: the light at t = 1
    O, D = tr._rays(O, D)
    Tf = np.full(len(O), 1.0 - 1e-4, np.float32)
    ours = embree_scene(tr.vertices - tr.origin, tr.faces, packets=True)
    theirs = EmbreexScene(tr.vertices - tr.origin, tr.faces)
    ours.unoccluded(O[:64], D[:64], Tf[:64])                      # compile / warm
    theirs.unoccluded(O[:64], D[:64], Tf[:64])
    a, b = [], []
    for _ in range(repeat):
        r_ours, w, c = _timed(lambda: ours.unoccluded(O, D, Tf))
        a.append((w, c))
        r_theirs, w, c = _timed(lambda: theirs.unoccluded(O, D, Tf))
        b.append((w, c))
    (wo, co), (wt, ct) = np.median(a, axis=0), np.median(b, axis=0)
    n = len(O)
    agree = np.mean((r_ours == 0) == (r_theirs == 0))
    print(f"\n== 1. shadow rays, one thread: {n / 1e6:.2f} M rays (512x400 hits to {len(pos)} hook positions), "
          f"medians of {repeat}")
    print(f"  product, Embree 4 rtcOccluded16 from numba: {wo / n * 1e9:6.1f} ns/ray wall, {co / n * 1e9:6.1f} ns CPU")
    print(f"  baseline, embreex single-ray scene:         {wt / n * 1e9:6.1f} ns/ray wall, {ct / n * 1e9:6.1f} ns CPU")
    print(f"  ratio: {wt / wo:.1f}x wall, {ct / co:.1f}x CPU; answers agree on {agree:.4%} of the rays; "
          f"{np.mean(r_ours == 0):.1%} blocked")


def lattice_part(s, n: int, worst: int, fine_sample: int):
    import designgallery as dg
    import designgallery.systems.lighting._lattice as lattice_module
    from designgallery.systems.lighting._render import (_take, auto_stride, light_arrays, plan_chunks,
                                                        render_chunked, render_lights)
    tr = s.tracer
    C = s.candidates()
    res = dg.disperse(s.space, s.map, n=n, method="selection", candidates=C, batch=s.defaults["batch"],
                      metric="manhattan", reject=s.reject)
    L = light_arrays(res.inputs, s.types, full=True)
    G = s.gbuffer(512, 400)
    primary = int(G.hit.size)
    m = L.m
    err = np.empty(m)
    rays = {"lattice": np.zeros(3), "every": np.zeros(3)}      # by class: point, spot, area
    count = np.bincount(L.cls, minlength=3)
    w_l = c_l = w_e = c_e = 0.0
    for idx in plan_chunks(L.pos, L.cls):
        Lc = _take(L, idx)
        cls = int(Lc.cls[0])
        r0 = tr.rays
        lat, w, c = _timed(lambda: render_chunked(tr, G, Lc, s.r0))
        w_l, c_l = w_l + w, c_l + c
        r1 = tr.rays
        every, w, c = _timed(lambda: render_chunked(tr, G, Lc, s.r0, stride=1))
        w_e, c_e = w_e + w, c_e + c
        rays["lattice"][cls] += r1 - r0
        rays["every"][cls] += tr.rays - r1
        err[idx] = np.abs(lat - every).sum(axis=(1, 2, 3)) / np.maximum(every.sum(axis=(1, 2, 3)), 1e-30)
    area = L.cls == 2
    print(f"\n== 2. shadow lattice (every {auto_stride(512)} pixels) on the {m} gallery lights at 512x400 "
          f"({primary / 1e3:.0f} k primary rays per image, shared)")
    print(f"  {'class':12s} {'lights':>6s} {'rays/light, every pixel':>24s} {'lattice':>9s} {'ratio':>6s} "
          f"{'|diff| median':>14s} {'max':>7s}")
    for k, label in ((0, "point"), (1, "spot"), (2, "area")):
        if count[k]:
            sel = L.cls == k
            e, lt = rays["every"][k] / count[k], rays["lattice"][k] / count[k]
            print(f"  {label:12s} {count[k]:6d} {e / 1e3:22.0f} k {lt / 1e3:7.0f} k {e / lt:5.1f}x "
                  f"{np.median(err[sel]):14.2%} {err[sel].max():7.2%}")
    e, lt = rays["every"].sum() / m, rays["lattice"].sum() / m
    print(f"  {'all':12s} {m:6d} {e / 1e3:22.0f} k {lt / 1e3:7.0f} k {e / lt:5.1f}x {np.median(err):14.2%} "
          f"{err.max():7.2%}")
    print(f"  rendering time, all {m}: lattice {w_l:.1f} s wall / {c_l:.1f} s CPU; every pixel {w_e:.1f} s / "
          f"{c_e:.1f} s CPU")

    def reference(Li):
        return render_lights(tr, G, dataclasses.replace(Li, samples=np.full(Li.m, 144)), s.r0, stride=1,
                             adaptive=False)

    def rel(im, ref):
        return np.abs(im - ref).sum(axis=(1, 2, 3)) / ref.sum(axis=(1, 2, 3))

    aidx = np.flatnonzero(area)
    if worst and len(aidx):
        wi = aidx[np.argsort(-err[aidx])[:worst]]
        Lw = _take(L, wi)
        ref = reference(Lw)
        lat = render_lights(tr, G, Lw, s.r0)
        every = render_lights(tr, G, Lw, s.r0, stride=1)
        el, ee = rel(lat, ref), rel(every, ref)
        print(f"\n== 3. the {len(wi)} area lights that differ most (|lattice - every pixel| "
              f"{err[wi].min():.1%}-{err[wi].max():.1%}), against a 144-sample reference")
        print(f"  lattice {el.min():.1%}-{el.max():.1%} (median {np.median(el):.1%}); every pixel, 16 samples "
              f"{ee.min():.1%}-{ee.max():.1%} (median {np.median(ee):.1%}); the lattice is closer on "
              f"{int((el < ee).sum())} of {len(wi)}")
    if fine_sample and len(aidx):
        rng = np.random.default_rng(0)
        fi = np.sort(rng.choice(aidx, min(fine_sample, len(aidx)), replace=False))
        Lf = _take(L, fi)
        ref = reference(Lf)
        out = {}
        spread = lattice_module.FINE_SPREAD
        try:
            for value in (spread, 0.25, 0.0):
                lattice_module.FINE_SPREAD = value
                r0 = tr.rays
                out[value] = (render_lights(tr, G, Lf, s.r0, stride=4), tr.rays - r0)
        finally:
            lattice_module.FINE_SPREAD = spread
        blended = np.abs(out[0.0][0] - out[spread][0]).sum(axis=-1) > 0

        def near(im):
            return np.abs(im - ref).sum(axis=-1)[blended].sum() / ref.sum(axis=-1)[blended].sum()

        print(f"\n== 4. the fine level's edge blending, {len(fi)} random area gallery lights, "
              f"{blended.sum() / len(fi) / 1e3:.1f} k pixels a light blended at FINE_SPREAD = {spread:g} "
              f"that 0 traces per pixel")
        for value, (im, r) in out.items():
            print(f"  FINE_SPREAD = {value:<4g}: {r / len(fi) / 1e3:6.1f} k shadow rays a light; error on those "
                  f"pixels against the reference {near(im):.2%}")
        print(f"  {spread:g} against 0 (those pixels traced with 16 samples): error x{near(out[spread][0]) / near(out[0.0][0]):.2f}, "
              f"rays x{out[spread][1] / out[0.0][1]:.2f}; against 0.25: error x"
              f"{near(out[spread][0]) / near(out[0.25][0]):.2f}, rays x{out[spread][1] / out[0.25][1]:.2f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--positions", type=int, default=500, help="hook positions of the demo room (default 500)")
    ap.add_argument("--n", type=int, default=584, help="gallery lights (default 584)")
    ap.add_argument("--worst", type=int, default=8, help="area lights of part 3 (default 8; 0 skips)")
    ap.add_argument("--fine-sample", type=int, default=8, help="area lights of part 4 (default 8; 0 skips)")
    ap.add_argument("--lights", type=int, default=16, help="hook positions of part 1 (default 16)")
    ap.add_argument("--repeat", type=int, default=3, help="alternations of part 1 (default 3)")
    a = ap.parse_args(argv)
    from designgallery.systems.lighting import LightingSystem
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (shared: wall times vary)")
    s = LightingSystem(positions=a.positions)
    s.map(s.candidates()[:8])                                  # scene, numba warm
    embree_part(s, a.lights, a.repeat)
    lattice_part(s, a.n, a.worst, a.fine_sample)
    print(f"\nload average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
