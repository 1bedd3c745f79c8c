"""Particles: why the output vector is equalised (docs/systems/particles.md, "Output scaling").

Maps ``--n`` random inputs of the default ``particles`` space with the product's mapping and
prints, per output dimension:

- the raw 10–90 % range over those inputs (what ``OutputScaling(equalize=True)`` divides by);
- for ``--choose`` of them picked by farthest-point selection (fig. 1, the product's
  :func:`farthest_point`) on the raw outputs and on the equalised ones, the chosen set's
  standard deviation relative to the whole pool's: above 1, selection spread that measure.

Run: PYTHONPATH=src python benchmarks/particles_scaling.py [--n 4000] [--choose 256]
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

import designgallery as dg
from designgallery.dispersion._neighbors import farthest_point
from designgallery.metrics import OutputScaling


def _range(Y):
    q = np.nanquantile(Y, [0.1, 0.9], axis=0)
    return q[1] - q[0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--choose", type=int, default=256)
    args = ap.parse_args()
    system = dg.system("particles")
    X = system.space.sample(args.n, rng=0)
    w0, c0 = time.perf_counter(), time.process_time()
    Y = system.map(X)
    w, c = time.perf_counter() - w0, time.process_time() - c0
    ok = np.all(np.isfinite(Y), axis=1)
    Y = Y[ok]
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; {args.n} inputs mapped in "
          f"{w:.1f} s wall, {c:.1f} s CPU; {ok.sum()} valid")
    raw = _range(Y)
    Z = OutputScaling.coerce(system.scale).fit(Y).transform(Y)
    pick_raw = farthest_point(Y, args.choose, 0)[0]
    pick_eq = farthest_point(Z, args.choose, 0)[0]
    sd = Y.std(axis=0)
    rel_raw, rel_eq = Y[pick_raw].std(axis=0) / sd, Y[pick_eq].std(axis=0) / sd
    print(f"\n{'output':18s} {'raw 10-90 %':>12s} {'chosen/pool sd, raw':>20s} {'equalised':>10s}")
    for name, r, a, b in zip(system.output_names, raw, rel_raw, rel_eq):
        print(f"{name:18s} {r:12.3g} {a:20.2f} {b:10.2f}")
    print(f"\n{args.choose} of {ok.sum()} by farthest point: chosen/pool standard deviation {rel_raw.min():.2f}-"
          f"{rel_raw.max():.2f} on the raw outputs, {rel_eq.min():.2f}-{rel_eq.max():.2f} equalised")


if __name__ == "__main__":
    main()
