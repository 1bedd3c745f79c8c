"""Dispersion at the paper's scale: the product's default method against the best peer.

Run from the repository root::

    PYTHONPATH=src python benchmarks/dispersion_scale.py                       # every case, 2k and 20k
    PYTHONPATH=src python benchmarks/dispersion_scale.py --runs 256:100000 --seeds 1 --cases blobs helix
    PYTHONPATH=src python benchmarks/dispersion_scale.py --runs 256:300000 --seeds 1 --cases lighting --peers fig4 --no-match

For each case (``benchmarks/_dispersion_cases.py``: five of the product's systems and two
synthetic mappings) and each run ``n:budget`` (default 256 entries at 2,000 and 20,000
evaluations, and 584 entries at 4,000, the lighting setting) it runs, side by side in this
process and with the same budget of mapping evaluations:

- fig. 1 (``selection`` with ``samples = budget``) and fig. 4 (``evolution``, batch 1, its
  defaults), the paper's heuristics as the product implements them;
- pyribs novelty search at each threshold of ``--ribs-thresholds`` (fractions of the
  initial random set's mean NN distance); the best one is the peer;
- large-pool farthest-point selection with exchange refinement (``_dispersion_peers.py``);
- the product's default method (``--method``, default ``"packing"``).

Every method's outputs are measured in one output scaling per case, fitted once on 2,000
random inputs, so that all distances are comparable. It prints, per case and run, the mean
over ``--seeds`` seeds of the final minimum and mean nearest-neighbour distance and their
ratios to the best peer (the peer with the largest mean minimum NN distance), the time each
method spent outside the mapping per evaluation (wall, CPU), and, for budgets of 20,000,
evaluations-to-match: the smallest budget of 2,500, 5,000 or 10,000 at which the product's
method reaches the best peer's 20,000-evaluation minimum NN distance.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import designgallery as dg  # noqa: E402
from designgallery.metrics import OutputScaling, as_metric  # noqa: E402

from _dispersion_cases import CASES, EXTRA  # noqa: E402
from _dispersion_peers import nn_stats, pool_farthest_point, ribs_novelty, transformed  # noqa: E402


class Timed:
    """A mapping that adds up the wall and CPU time spent inside it."""

    def __init__(self, f):
        self.f = f
        self.wall = self.cpu = 0.0
        self.calls = 0

    def __call__(self, X):
        w, c = time.perf_counter(), time.process_time()
        try:
            return self.f(X)
        finally:
            self.wall += time.perf_counter() - w
            self.cpu += time.process_time() - c
            self.calls += 1


def fitted_scaling(case, seed=12345):
    scaling = OutputScaling.coerce(case.scale)
    if scaling is None:
        return None
    scaling = OutputScaling.from_dict(scaling.to_dict())
    Y = case.map(case.space.sample(2000, np.random.default_rng(seed)))
    return scaling.fit(Y[np.all(np.isfinite(Y), axis=1)])


def run_method(kind, case, metric, scaling, *, n, budget, seed, threshold=None, method=None, options=None):
    """One run: ``(min NN, mean NN, outside-mapping wall s, CPU s)``."""
    f = Timed(case.map)
    w0, c0 = time.perf_counter(), time.process_time()
    if kind == "ribs":
        Z = ribs_novelty(case.space, f, metric, scaling, n=n, budget=budget, seed=seed, threshold=threshold)
    elif kind == "pool":
        Z = pool_farthest_point(case.space, f, metric, scaling, n=n, budget=budget, seed=seed)
    else:
        kw = {"selection": dict(method="selection", samples=budget),
              "evolution": dict(method="evolution", trials=budget - n, batch=1)}.get(
                  kind, dict(method=method, trials=budget - n, **(options or {})))
        r = dg.disperse(case.space, f, n=n, seed=seed, metric=metric,
                        scale=None if scaling is None else OutputScaling.from_dict(scaling.to_dict()), **kw)
        Z = transformed(r.outputs, metric, scaling)
    wall, cpu = time.perf_counter() - w0 - f.wall, time.process_time() - c0 - f.cpu
    return (*nn_stats(Z, metric), wall, cpu)


#: the peers by the names ``--peers`` takes
PEERS = ("fig1", "fig4", "ribs", "pool")


def bench(case, *, n, budget, seeds, thresholds, method, match, options=None, peers=PEERS):
    metric = as_metric(case.metric)
    scaling = fitted_scaling(case)
    contenders = [("fig. 1 (selection)", "selection", None)] if "fig1" in peers else []
    contenders += [("fig. 4 (evolution, b=1)", "evolution", None)] if "fig4" in peers else []
    contenders += [(f"pyribs novelty thr={t:g}", "ribs", t) for t in thresholds] if "ribs" in peers else []
    contenders += [("large-pool FPS + swaps", "pool", None)] if "pool" in peers else []
    contenders += [(f"{method} (product default)", "ours", None)]
    rows = {}
    for label, kind, thr in contenders:
        res = []
        for s in seeds:
            try:
                res.append(run_method(kind, case, metric, scaling, n=n, budget=budget, seed=s, threshold=thr,
                                      method=method, options=options))
            except ValueError as e:  # e.g. fewer than n valid outputs in the whole budget
                print(f"  ({label}, seed {s}: {str(e)[-120:]})")
                res.append((np.nan,) * 4)
        rows[label] = (kind, np.mean(res, axis=0))
    peers = {k: v for k, v in rows.items() if v[0] != "ours"}
    best = max(peers, key=lambda k: np.nan_to_num(peers[k][1][0], nan=-1.0))
    bmin, bmean = peers[best][1][:2]
    print(f"\n== {case.name}: {case.label}; n = {n}, {budget} evaluations, seeds {list(seeds)}; best peer: {best}")
    print(f"  {'method':28s} {'min NN':>10s} {'÷ best':>7s} {'mean NN':>10s} {'÷ best':>7s} "
          f"{'outside µs/eval wall':>21s} {'CPU':>8s}")
    for label, (kind, (a, b, w, c)) in rows.items():
        print(f"  {label:28s} {a:10.4g} {a / bmin:7.4f} {b:10.4g} {b / bmean:7.4f} {w / budget * 1e6:21.1f} "
              f"{c / budget * 1e6:8.1f}")
    ours = rows[f"{method} (product default)"][1]
    out = {"case": case.name, "n": n, "budget": budget, "best_peer": best, "min_ratio": ours[0] / bmin,
           "mean_ratio": ours[1] / bmean, "outside_us": ours[3] / budget * 1e6}
    if match and budget == 20000:
        out["to_match"] = None
        for b2 in (2500, 5000, 10000):
            got = np.mean([run_method("ours", case, metric, scaling, n=n, budget=b2, seed=s, method=method,
                                      options=options)[0]
                           for s in seeds])
            if got >= bmin:
                out["to_match"] = b2
                break
        tm = out["to_match"]
        print(f"  evaluations-to-match the best peer's 20,000-evaluation min NN: "
              f"{'> 10,000' if tm is None else f'{tm:,} ({tm / 20000:.3g} × 20,000)'}")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", choices=sorted(CASES) + sorted(EXTRA), default=list(CASES),
                    help="default: every case but the extra ones (lighting-linear: the lighting system with "
                         "clip_white=False)")
    ap.add_argument("--runs", nargs="+", default=["256:2000", "256:20000", "584:4000"],
                    help="n:budget pairs (default 256:2000 256:20000 584:4000)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--method", default="packing", help="the product's method (default: packing)")
    ap.add_argument("--ribs-thresholds", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    ap.add_argument("--no-match", action="store_true", help="skip the evaluations-to-match runs")
    ap.add_argument("--peers", nargs="+", choices=PEERS, default=list(PEERS),
                    help="which peers run (default: all; e.g. --peers fig4 for long runs where fig. 4 is the best "
                         "peer, as on the lighting space)")
    ap.add_argument("--options", type=json.loads, default=None,
                    help='options of the product\'s method, as JSON (e.g. \'{"late": 0.5}\')')
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; every method runs on one "
          f"core here (the mappings may use more); times are outside the mapping")
    summary = []
    for name in args.cases:
        case = {**CASES, **EXTRA}[name]()
        case.map(case.space.sample(4, np.random.default_rng(0)))  # compile outside the timings
        for spec in args.runs:
            n, budget = (int(v) for v in spec.split(":"))
            summary.append(bench(case, n=n, budget=budget, seeds=range(args.seeds),
                                 thresholds=args.ribs_thresholds, method=args.method, match=not args.no_match,
                                 options=args.options, peers=args.peers))
    print(f"\n== summary: {args.method} against the best peer (mean of {args.seeds} seeds)")
    print(f"  {'case':15s} {'n':>4s} {'evals':>7s} {'min NN ÷ best':>14s} {'mean NN ÷ best':>15s} "
          f"{'to match':>9s} {'outside µs/eval CPU':>20s}  best peer")
    for s in summary:
        tm = s.get("to_match", "")
        tm = "> 10,000" if tm is None else (f"{tm:,}" if tm else "")
        print(f"  {s['case']:15s} {s['n']:4d} {s['budget']:7d} {s['min_ratio']:14.4f} {s['mean_ratio']:15.4f} "
              f"{tm:>9s} {s['outside_us']:20.1f}  {s['best_peer']}")


if __name__ == "__main__":
    main()
