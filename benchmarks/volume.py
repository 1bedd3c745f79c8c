"""Volume-rendering DG benchmark (paper §3.4): the precomputed-sample fast path vs plain ray casting.

Prints, in one run on one data set:

1. the time for ``--trials`` (default 500,000) fig. 4 evolution trials with the 8-pixel
   output vectors, and its ratio to the same run with the 8 rays cast afresh each trial.
   The baseline mapping is measured on ``--baseline-evals`` evaluations in the same batches
   and extrapolated to the trial count; the dispersion's own bookkeeping (measured in the
   fast run) is added to both sides. Paper: t = 500,000 in < 40 min on a MIPS R10000.
2. the time for 256 full-size (300 × 300) images, by look-ups on per-pixel sample tables
   precomputed once (the precomputation reported and included), and its ratio to a plain
   per-image ray cast measured on ``--baseline-images`` images and extrapolated.
   Paper: about 4 h.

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
          f"numba threads {numba.get_num_threads()}, load average {os.getloadavg()[0]:.1f} at start")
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

    # -- 1. evolution ------------------------------------------------------------------
    spent = [0.0, 0, 0.0]

    def timed_map(X):
        t0, c0 = time.perf_counter(), time.process_time()
        Y = s.map(X)
        spent[0] += time.perf_counter() - t0
        spent[1] += len(X)
        spent[2] += time.process_time() - c0
        return Y

    t, c0 = time.perf_counter(), time.process_time()
    res = dg.disperse(s.space, timed_map, n=256, method="evolution", trials=a.trials, batch=a.batch, seed=a.seed)
    t_evo, c_evo = time.perf_counter() - t, time.process_time() - c0
    fast_per_eval = spent[0] / spent[1]
    fast_cpu = spent[2] / spent[1]
    bookkeeping = t_evo - spent[0]
    X = s.space.sample(a.baseline_evals, rng=a.seed + 1)
    t, c0 = time.perf_counter(), time.process_time()
    for i in range(0, len(X), a.batch):
        s.map_plain(X[i:i + a.batch])
    plain_per_eval = (time.perf_counter() - t) / len(X)
    plain_cpu = (time.process_time() - c0) / len(X)
    t_evo_plain = bookkeeping + plain_per_eval * spent[1]
    # where the fast evaluation's time goes: the same kernel with no rays builds the tables only
    no_rays = (np.zeros(9, np.int64),) + tuple(c["samples"][1:])
    p = c["params"]
    c0 = time.process_time()
    for i in range(0, len(X), a.batch):
        s._fast(X[i:i + a.batch], c["used_bins"], *s._tf_args(), *no_rays, p.t_min, p.background)
    tf_cpu = (time.process_time() - c0) / len(X)
    print(f"\n1. evolution, n = 256, t = {a.trials:,} trials, batch {a.batch} "
          f"(min NN {res.trace['min_nn'][0]:.4f} -> {res.trace['min_nn'][-1]:.4f})")
    print(f"   fast path:  {t_evo:8.2f} s  (mapping {spent[0]:.2f} s = {fast_per_eval * 1e6:.1f} us/eval, "
          f"dispersion bookkeeping {bookkeeping:.2f} s)")
    print(f"   plain rays: {t_evo_plain:8.2f} s  extrapolated ({plain_per_eval * 1e6:.1f} us/eval measured on "
          f"{a.baseline_evals:,} evals, same bookkeeping)")
    print(f"   ratio: {t_evo_plain / t_evo:.1f}x for the whole evolution, "
          f"{plain_per_eval / fast_per_eval:.1f}x for the mapping alone   (goal: <= 30 s, >= 20x)")
    print(f"   CPU time (this process only, less sensitive to the load): evolution {c_evo:.2f} s; mapping "
          f"{fast_cpu * 1e6:.2f} us/eval fast vs {plain_cpu * 1e6:.2f} us/eval plain = {plain_cpu / fast_cpu:.1f}x")
    print(f"   of a fast evaluation's CPU time, {tf_cpu * 1e6:.2f} us build the transfer-function table rows the "
          f"rays use and {max(fast_cpu - tf_cpu, 1e-9) * 1e6:.2f} us composite;\n   the ray work alone "
          f"(plain minus the same table build, over the compositing, approximate): "
          f"{(plain_cpu - tf_cpu) / max(fast_cpu - tf_cpu, 1e-9):.0f}x")

    # -- 2. full-size images -----------------------------------------------------------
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
    print(f"\n2. {len(Xi)} full-size {a.size}x{a.size} images")
    print(f"   fast path:  {t_pre + t_img:8.2f} s  (precompute {t_pre:.2f} s once, {n_samp:,} samples = "
          f"{n_samp * 10 / 2**20:.0f} MiB; then {t_img / len(Xi) * 1e3:.1f} ms/image)")
    print(f"   plain cast: {t_img_plain:8.2f} s  extrapolated ({t_plain1 * 1e3:.1f} ms/image measured on "
          f"{a.baseline_images} images)")
    print(f"   ratio: {t_img_plain / (t_pre + t_img):.1f}x including the precomputation, "
          f"{t_img_plain / t_img:.1f}x per image after it   (goal: <= 10 s, >= 5x)")
    print(f"   CPU time (both threads): fast {c_pre + c_img:.2f} s (precompute {c_pre:.2f} s), plain "
          f"{c_plain1 * len(Xi):.2f} s extrapolated ({c_plain1 * 1e3:.0f} ms/image) = "
          f"{c_plain1 * len(Xi) / (c_pre + c_img):.1f}x")
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end (the machine is shared: absolute times vary; "
          "the ratios are measured side by side)")


if __name__ == "__main__":
    main()
