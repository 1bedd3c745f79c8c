"""Blender throughput (issue 23): renders per second per core at the thumbnail settings of
`designgallery demo blender`, against the usual scripted way, and the demo galleries' time.

Two settings: the `blender` demo's thumbnails (32×25, 32 samples) and the `blender-lights`
demo's (32×25, 16 samples), both on the `blender` demo's scene and parameters.
Ours: one warm worker (the file opened once, Cycles' persistent data kept) maps N input
vectors, each a render plus its eq. 1 output vector. The baseline, measured in the same
run on the same inputs: a fresh Python process per render that imports bpy, opens the
.blend, sets the values (the system's own snippet export) and renders the same thumbnail
with the same settings to an EXR — what a render-farm or wedge script does. Both run one
Cycles thread; CPU time is printed beside wall time (the machine is shared).

Usage: python benchmarks/blender.py [--renders N] [--baseline K] [--skip-renders]
                                   [--demo [blender] [blender-lights] [--out DIR]]
  --demo also builds `designgallery demo blender` and `... blender-lights` in a temporary
  folder on all cores and prints their wall and CPU time.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import numpy as np  # noqa: E402

import designgallery as dg  # noqa: E402

DEMOS = Path(__file__).resolve().parents[1] / "src" / "designgallery" / "demos"

BASELINE = """
import sys, bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
exec(open(sys.argv[2]).read())
sc = bpy.context.scene
sc.render.engine = 'CYCLES'; sc.cycles.device = 'CPU'
sc.cycles.samples = int(sys.argv[4]); sc.cycles.use_adaptive_sampling = False
sc.cycles.seed = 0; sc.cycles.use_denoising = False
sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = int(sys.argv[5]), int(sys.argv[6]), 100
sc.render.threads_mode, sc.render.threads = 'FIXED', 1
sc.render.image_settings.file_format = 'OPEN_EXR'
sc.render.filepath = sys.argv[3]
bpy.ops.render.render(write_still=True)
"""


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def self_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def demo_options():
    import tomllib
    cfg = tomllib.loads((DEMOS / "blender.toml").read_text())["system"]
    return {k: v for k, v in cfg.items() if k != "name"}


def measure(label, opts, renders, baseline):
    """Warm-worker and fresh-process renders per second per core at one setting; returns the
    CPU-time ratio."""
    system = dg.system("blender", **opts)
    w, h = system.thumbnail
    X = system.space.sample(renders, rng=5)
    system.map(X[:1])                                   # the file opened, the first sync done
    t0, c0 = time.perf_counter(), self_cpu()
    system.map(X)
    wall, cpu = time.perf_counter() - t0, self_cpu() - c0
    ours = renders / wall
    print(f"{label}: {w}×{h}, {system.samples} samples, 1 Cycles thread")
    print(f"  warm worker: {renders} renders in {wall:.1f} s, {cpu:.1f} s CPU: {ours:.2f} renders/s/core "
          f"({renders / cpu:.2f} per CPU-second)")
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "render.py"
        script.write_text(BASELINE)
        t0, c0 = time.perf_counter(), children_cpu()
        for i, x in enumerate(X[:baseline]):
            snip = Path(tmp) / f"set{i}.py"
            snip.write_bytes(system.export(x, "py")[1])
            subprocess.run([sys.executable, str(script), str(system.blend), str(snip), str(Path(tmp) / f"{i}.exr"),
                            str(system.samples), str(w), str(h)], check=True, capture_output=True)
        bwall, bcpu = time.perf_counter() - t0, children_cpu() - c0
    base = baseline / bwall
    ratio = (renders / cpu) / (baseline / bcpu)
    print(f"  fresh process per render: {baseline} renders in {bwall:.1f} s, {bcpu:.1f} s CPU: "
          f"{base:.2f} renders/s/core ({baseline / bcpu:.2f} per CPU-second)")
    print(f"  ratio (warm worker / fresh process): {ours / base:.1f}× by wall time, {ratio:.1f}× by CPU time "
          f"(goal ≥ 5×)")
    return ratio


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--renders", type=int, default=48, help="renders of the warm worker")
    ap.add_argument("--baseline", type=int, default=6, help="renders of the fresh-process baseline")
    ap.add_argument("--demo", nargs="*", choices=["blender", "blender-lights"],
                    help="also build these demo galleries (default both) and time them")
    ap.add_argument("--skip-renders", action="store_true", help="only the demos")
    ap.add_argument("--out", type=Path, help="keep the demo galleries in this folder (default: a temporary one)")
    args = ap.parse_args()
    opts = demo_options()
    if not args.skip_renders:
        measure("demo blender thumbnails", opts, args.renders, args.baseline)
        measure("demo blender-lights thumbnail settings", dict(opts, thumbnail=[32, 25], supersample=1, samples=16),
                args.renders, args.baseline)

    if args.demo is not None:
        for name in args.demo or ("blender", "blender-lights"):
            with tempfile.TemporaryDirectory() as tmp:
                out = (args.out or Path(tmp)) / name
                t0, c0 = time.perf_counter(), children_cpu()
                subprocess.run([sys.executable, "-m", "designgallery", "demo", name, "--no-serve", "--quiet",
                                "--restart", "--out", str(out)], check=True, stdout=subprocess.DEVNULL)
                print(f"designgallery demo {name}: {time.perf_counter() - t0:.0f} s wall, "
                      f"{children_cpu() - c0:.0f} s CPU on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
