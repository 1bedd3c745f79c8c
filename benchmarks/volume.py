"""Volume-rendering DG benchmark (paper §3.4): the precomputed-sample fast path vs plain ray casting.

Prints, in one run on one data set, each ratio measured side by side and labelled:

1. the MAPPING RATIO: one 8-pixel evaluation with the precomputed samples vs casting the
   8 rays afresh, per evaluation, on the same inputs in the same batches (wall and CPU
   time): on ``--baseline-evals`` of the inputs the evolution of part 2 evaluated (it runs
   first), and on as many uniform random inputs, with how much of each is
   transfer-function work. Dispersed transfer functions are more transparent than random
   ones, so their rays run further: both paths cost more and the ratio differs;
2. the WHOLE-EVOLUTION times for ``--trials`` (default 500,000) fig. 4 evolution trials
   (paper: t = 500,000 in < 40 min on a MIPS R10000): the fast run is measured, the plain
   one is the same dispersion bookkeeping (measured in the fast run, identical for both)
   plus the trials at the plain per-evaluation cost of part 1;
3. the time for 256 full-size (300 × 300) images, by look-ups on per-pixel sample tables
   precomputed once (the precomputation reported and included), and its ratio to a plain
   per-image ray cast measured on ``--baseline-images`` images and extrapolated.
   Paper: about 4 h.

The load average (1, 5, 15 min) is printed with each part: the machine may be shared.

Usage (from the repository root)::

    PYTHONPATH=src python benchmarks/volume.py [--data ../shared/data/protein_density/ironProt.vtk]
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np


def _default_data() -> str:
    root = Path(os.environ.get("DESIGNGALLERY_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data"))
    p = root / "protein_density" / "ironProt.vtk"
    if not p.exists():
        sys.exit(f"benchmarks/volume.py: {p} not found; pass --data PATH or set DESIGNGALLERY_DATA")
    return str(p)


def _load() -> str:
    return "{:.1f} / {:.1f} / {:.1f}".format(*os.getloadavg())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="volume file (default: shared/data ironProt.vtk)")
    ap.add_argument("--system", default="protein", choices=["protein", "ct"])
    ap.add_argument("--trials", type=int, default=500_000)
    ap.add_argument("--batch", type=int, default=64, help="trials per mapping call")
    ap.add_argument("--baseline-evals", type=int, default=5_000)
    ap.add_argument("--images", type=int, default=256)
    ap.add_argument("--baseline-images", type=int, default=16)
    ap.add_argument("--size", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)

    import numba

    import designgallery as dg
    data = a.data or _default_data()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"numba threads {numba.get_num_threads()}, load average (1, 5, 15 min) {_load()} at start")
    print(f"data: {data}  system: {a.system}  image {a.size}x{a.size}")

    t = time.perf_counter()
    s = dg.system(a.system, data=data, width=a.size, height=a.size)
    c = s._prepare()
    t_setup = time.perf_counter() - t
    starts = c["samples"][0]
    print(f"setup (load, choose 8 pixels, precompute their samples): {t_setup:.2f} s; "
          f"{int(starts[-1])} samples on the 8 rays, {len(c['used_bins'])} of {c['params'].n_bins} table rows used")
    s.map(s.space.sample(2, rng=0))  # compile / load the numba cache
    s.map_plain(s.space.sample(2, rng=0))

    p = c["params"]
    O, D = c["rays"]

    # -- the evolution (run first: part 1 measures the mapping on the inputs it evaluated) --
    spent = [0.0, 0, 0.0]
    kept = []
    every = max(1, a.trials // max(a.baseline_evals, 1))  # keep about baseline_evals of its inputs

    def timed_map(X):
        t0, c0 = time.perf_counter(), time.process_time()
        Y = s.map(X)
        spent[0] += time.perf_counter() - t0
        spent[1] += len(X)
        spent[2] += time.process_time() - c0
        if (spent[1] // len(X)) % every == 0:
            kept.append(np.array(X))
        return Y

    t, c0 = time.perf_counter(), time.process_time()
    res = dg.disperse(s.space, timed_map, n=256, method="evolution", trials=a.trials, batch=a.batch, seed=a.seed)
    t_evo, c_evo = time.perf_counter() - t, time.process_time() - c0
    load_evo = _load()

    # -- 1. mapping alone, fast and plain on the same inputs ------------------------------
    def per_eval(f, X, reps):
        """Best of ``reps`` passes over X in batches: (wall s, CPU s) per evaluation."""
        best = (np.inf, np.inf)
        for _ in range(reps):
            t, c0 = time.perf_counter(), time.process_time()
            for i in range(0, len(X), a.batch):
                f(X[i:i + a.batch])
            w, cpu = (time.perf_counter() - t) / len(X), (time.process_time() - c0) / len(X)
            best = (min(best[0], w), min(best[1], cpu))
        return best

    no_rays = (np.zeros(9, np.int64),) + tuple(c["samples"][1:])
    print(f"\n1. the mapping alone: one 8-pixel evaluation, fast and plain on the same inputs in batches of "
          f"{a.batch} (best of 3; load {_load()})")
    sets = {"inputs the evolution evaluated": np.concatenate(kept)[: a.baseline_evals],
            "uniform random inputs": s.space.sample(a.baseline_evals, rng=a.seed + 1)}
    plain_evo = None
    for label, X in sets.items():
        fast_w, fast_c = per_eval(s.map, X, 3)
        plain_w, plain_c = per_eval(s.map_plain, X, 3)
        if plain_evo is None:
            plain_evo = (plain_w, plain_c)
        # the same kernels on no rays: what is left is the transfer-function work alone
        tf_f = per_eval(lambda x: s._fast(x, *c["used_pos"], *s._tf_args(), *no_rays, p.t_min, p.background), X, 3)[1]
        tf_p = per_eval(lambda x: s._plain(x, *c["all_pos"], *s._tf_args(), *p.args(), O[:0], D[:0], p.t_min,
                                           p.background), X, 3)[1]
        print(f"   {label} ({len(X):,}):")
        print(f"     fast (precomputed samples): {fast_w * 1e6:6.2f} us wall {fast_c * 1e6:6.2f} us CPU;  "
              f"plain (cast the 8 rays): {plain_w * 1e6:6.2f} us wall {plain_c * 1e6:6.2f} us CPU")
        print(f"     MAPPING RATIO: {plain_w / fast_w:.1f}x wall, {plain_c / fast_c:.1f}x CPU   (goal >= 20x)")
        print(f"     transfer-function work alone (no rays): fast {tf_f * 1e6:.2f} us CPU (the opacity curve; rows "
              f"are built lazily while compositing), plain {tf_p * 1e6:.2f} us CPU (all {p.n_bins} rows); ray work "
              f"alone (each minus that): {(plain_c - tf_p) / max(fast_c - tf_f, 1e-12):.0f}x")

    # -- 2. evolution ------------------------------------------------------------------
    bookkeeping = t_evo - spent[0]
    bookkeeping_cpu = c_evo - spent[2]
    t_evo_plain = bookkeeping + plain_evo[0] * spent[1]
    c_evo_plain = bookkeeping_cpu + plain_evo[1] * spent[1]
    print(f"\n2. whole evolution, n = 256, t = {a.trials:,} trials, batch {a.batch} "
          f"(min NN {res.trace['min_nn'][0]:.4f} -> {res.trace['min_nn'][-1]:.4f}; load {load_evo})")
    print(f"   fast path:  {t_evo:8.2f} s wall, {c_evo:6.2f} s CPU  (mapping {spent[0]:.2f} s wall = "
          f"{spent[0] / spent[1] * 1e6:.2f} us/eval, {spent[2] / spent[1] * 1e6:.2f} us CPU/eval; the dispersion's "
          f"own bookkeeping {bookkeeping:.2f} s wall, {bookkeeping_cpu:.2f} s CPU)")
    print(f"   plain rays: {t_evo_plain:8.2f} s wall, {c_evo_plain:6.2f} s CPU  extrapolated (the same bookkeeping "
          f"+ {spent[1]:,} evaluations at the plain cost of part 1 on the evolution's inputs)")
    print(f"   WHOLE-EVOLUTION RATIO: {t_evo_plain / t_evo:.1f}x wall, {c_evo_plain / c_evo:.1f}x CPU   "
          f"(goal: <= 30 s; the bookkeeping, identical for both, bounds this ratio)")

    # -- 3. full-size images -----------------------------------------------------------
    Xi = res.inputs[: a.images] if len(res.inputs) >= a.images else s.space.sample(a.images, rng=a.seed + 2)
    t, c0 = time.perf_counter(), time.process_time()
    s._image_samples()
    t_pre, c_pre = time.perf_counter() - t, time.process_time() - c0
    s.images(Xi[:2])  # warm
    s.images(Xi[:1], plain=True)
    t, c0 = time.perf_counter(), time.process_time()
    for i in range(0, len(Xi), 32):
        s.images(Xi[i:i + 32])
    t_img, c_img = time.perf_counter() - t, time.process_time() - c0
    t, c0 = time.perf_counter(), time.process_time()
    s.images(Xi[: a.baseline_images], plain=True)
    t_plain1 = (time.perf_counter() - t) / a.baseline_images
    c_plain1 = (time.process_time() - c0) / a.baseline_images
    t_img_plain = t_plain1 * len(Xi)
    n_samp = int(s._image_samples()[0][-1])
    print(f"\n3. {len(Xi)} full-size {a.size}x{a.size} images (load {_load()})")
    print(f"   fast path:  {t_pre + t_img:8.2f} s  (precompute {t_pre:.2f} s once, {n_samp:,} samples = "
          f"{n_samp * 10 / 2**20:.0f} MiB; then {t_img / len(Xi) * 1e3:.1f} ms/image)")
    print(f"   plain cast: {t_img_plain:8.2f} s  extrapolated ({t_plain1 * 1e3:.1f} ms/image measured on "
          f"{a.baseline_images} images)")
    print(f"   ratio: {t_img_plain / (t_pre + t_img):.1f}x including the precomputation, "
          f"{t_img_plain / t_img:.1f}x per image after it   (goal: <= 10 s, >= 5x)")
    print(f"   CPU time (both threads): fast {c_pre + c_img:.2f} s (precompute {c_pre:.2f} s), plain "
          f"{c_plain1 * len(Xi):.2f} s extrapolated ({c_plain1 * 1e3:.0f} ms/image) = "
          f"{c_plain1 * len(Xi) / (c_pre + c_img):.1f}x")
    print(f"\nload average {_load()} at the end (on a shared machine absolute times vary with the load; "
          "each ratio is measured side by side in this run; CPU times are less sensitive than wall times)")


if __name__ == "__main__":
    main()
