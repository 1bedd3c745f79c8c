"""Hopper-dog throughput (issue 8): simulated seconds per wall second per core, and the time
for 10,000 evolution trials of 30 s each, extrapolated from a measured run.

The baseline, measured in the same run, is the same simulation with the controller run as
plain Python (numba's ``py_func`` of the same function), which is what a straightforward
MuJoCo control loop costs.

Usage: python benchmarks/hopper.py [--evals N] [--workers W]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import numpy as np  # noqa: E402

import designgallery as dg  # noqa: E402
from designgallery.systems.hopper import _control, _simulate  # noqa: E402


def per_core(X, duration=30.0):
    """Wall time, simulated time (a fallen run stops early) and output rows on one core."""
    t0 = time.perf_counter()
    runs = [_simulate.simulate(x, duration=duration) for x in X]
    wall = time.perf_counter() - t0
    simulated = sum(r.times[-1] + _simulate.SAMPLE_EVERY * _simulate.model().opt.timestep for r in runs)
    return wall, simulated, np.array([_simulate.statistics(r) for r in runs])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--evals", type=int, default=24, help="evaluations per measurement")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    args = ap.parse_args()
    system = dg.system("hopper")
    X = system.space.sample(args.evals, rng=1)
    system.map(X[:1])  # compile / warm
    wall, simulated, Y = per_core(X)
    valid = np.isfinite(Y[:, 0])
    sim_rate = simulated / wall
    print(f"numba controller: {len(X)} evaluations in {wall:.2f} s on 1 core "
          f"({valid.mean():.0%} hopped 30 s without falling)")
    print(f"  simulated seconds per wall second per core: {sim_rate:.0f}")

    # baseline: the same controller, interpreted
    compiled = _control.control
    _simulate.control = compiled.py_func
    try:
        nb = max(3, args.evals // 8)
        base_wall, base_sim, _ = per_core(X[:nb])
        base = base_wall / base_sim
    finally:
        _simulate.control = compiled
    ours = wall / simulated
    print(f"plain-Python controller: {1 / base:.0f} simulated s per wall s; numba {1 / ours:.0f} "
          f"→ ratio {base / ours:.1f}x")

    # 10,000 trials through the evaluation layer on all cores
    from designgallery.evaluation import Evaluator
    n_par = max(args.workers * 16, 32)
    ev = Evaluator(system.map, executor="processes", workers=args.workers)
    try:
        ev(system.space.sample(n_par, rng=3))  # start every worker: model and compiled code loaded
        t0 = time.perf_counter()
        ev(system.space.sample(n_par, rng=2))
        par = (time.perf_counter() - t0) / n_par
    finally:
        ev.close()
    est = 10_000 * par
    print(f"{args.workers} workers: {par:.3f} s per evaluation → 10,000 trials of 30 s ≈ "
          f"{est / 60:.1f} min (goal ≤ 20 min: {'met' if est <= 1200 else 'NOT met'}; "
          f"{1200 / est:.2f}x the goal rate)")


if __name__ == "__main__":
    main()
