"""Evaluation-layer overheads, measured side by side in one run.

Prints, for the ``blobs`` system (an eq. 1 image mapping of ~70 µs per candidate):

- time per batch on each executor (serial, processes, a Dask LocalCluster), and its ratio
  to serial, for a small batch (overhead-bound) and a large one (compute-bound);
- the run store's cost: recording a batch and replaying it, as ratios to mapping it.

    PYTHONPATH=src python benchmarks/evaluation.py [--workers 2] [--repeat 20]

Numbers vary with load; compare only the ratios of one run.
"""
from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np


def per_batch(ev, X, repeat):
    ev(X)  # warm-up: starts the workers, measures the cost per row
    t = time.perf_counter()
    for _ in range(repeat):
        ev(X)
    return (time.perf_counter() - t) / repeat


def main():
    import designgallery as dg
    from designgallery.evaluation import Evaluator
    from designgallery.store import RunStore

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--no-dask", action="store_true")
    a = ap.parse_args()
    system = dg.system("blobs")
    rng = np.random.default_rng(0)
    executors = ["serial", "processes"] + ([] if a.no_dask else [f"local:{a.workers}"])
    for b in (8, 512):
        X = system.space.sample(b, rng)
        base = None
        for ex in executors:
            with Evaluator(system.map, executor=ex, workers=a.workers) as ev:
                t = per_batch(ev, X, a.repeat)
                chunks = len(ev._slices(b))
            base = base or t
            print(f"batch {b:4d}  {ex:10s} {t * 1e3:8.2f} ms/batch  {chunks} chunk(s)  "
                  f"ratio to serial {t / base:5.2f}")
    X = system.space.sample(8, rng)
    with tempfile.TemporaryDirectory() as tmp:
        t_map = per_batch(Evaluator(system.map), X, 200)
        with RunStore.open(tmp, config={"bench": 1}) as store:
            ev = Evaluator(system.map, store=store)
            t0 = time.perf_counter()
            for _ in range(200):
                ev(X)
            t_rec = (time.perf_counter() - t0) / 200
        with RunStore.open(tmp, config={"bench": 1}) as store:
            ev = Evaluator(system.map, store=store)
            t0 = time.perf_counter()
            for _ in range(200):
                ev(X)
            t_rep = (time.perf_counter() - t0) / 200
    print(f"store, batch 8 x {system.d_out} outputs: map {t_map * 1e6:.0f} µs, map+record {t_rec * 1e6:.0f} µs "
          f"(x{t_rec / t_map:.2f}), replay {t_rep * 1e6:.0f} µs (x{t_rep / t_map:.2f} of mapping)")


if __name__ == "__main__":
    main()
