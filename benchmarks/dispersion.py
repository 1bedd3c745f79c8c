"""Dispersion benchmark: bookkeeping cost, and every method's spread at equal evaluation budgets.

Run from the repository root::

    PYTHONPATH=src python benchmarks/dispersion.py            # default budget, ~2 min on 2 cores
    PYTHONPATH=src python benchmarks/dispersion.py --budget 20000 --n 256 --seeds 3

Part 1 — incremental nearest-neighbour bookkeeping (n = 256, d = 24): the cost of one fig. 4
trial step (:func:`designgallery.dispersion.neighbors.trial`: one distance row, the worst
member, ``is_better``, the replacement) against recomputing every nearest neighbour from
scratch (``O(n²·d)``), measured side by side. Goals: ≤ 20 µs per trial, ≥ 20× faster.

Part 2 — final minimum and mean nearest-neighbour distance of n chosen outputs, at the same
number of mapping evaluations, for: ``random`` (n random inputs, the baseline; it uses only n
evaluations), ``selection`` (fig. 1 over all the budget), ``evolution`` (fig. 4, b = 1: the
paper exactly; and b = 8), ``hybrid`` (ours, b = 8 and b = 1), and pyribs novelty search
(``ProximityArchive`` + ``GaussianEmitter``, its archive reduced to n by farthest-point
selection) when ``ribs`` is importable. Two cases: the double pendulum
(``dg.system("pendulum")`` when available, else a stand-in with the paper's 14 inputs and
12 outputs) and blobs images under the paper's eq. 1 metric. Each figure is the mean over
``--seeds`` seeds; ratios are against paper evolution (b = 1) in the same run.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

import designgallery as dg
from designgallery.dispersion.neighbors import NeighborSet, brute_force, farthest_point
from designgallery.metrics import Metric, OutputScaling


# ----------------------------------------------------------------------------------------
# a stand-in double pendulum (used only until dg.system("pendulum") exists)
# ----------------------------------------------------------------------------------------
def _standin_pendulum():
    from numba import njit

    @njit(cache=True)
    def _rhs(t, th1, th2, w1, w2, p):
        r1, r2, m1, m2 = p[0], p[1], p[2], p[3]
        tau1 = p[8] * math.sin(2 * math.pi * p[10] * t + p[12])
        tau2 = p[9] * math.sin(2 * math.pi * p[11] * t + p[13])
        c, s = math.cos(th1 - th2), math.sin(th1 - th2)
        a11, a12, a22 = (m1 + m2) * r1 * r1, m2 * r1 * r2 * c, m2 * r2 * r2
        b1 = -m2 * r1 * r2 * s * w2 * w2 - (m1 + m2) * 9.81 * r1 * math.sin(th1) + tau1 - tau2 - 0.05 * w1
        b2 = m2 * r1 * r2 * s * w1 * w1 - m2 * 9.81 * r2 * math.sin(th2) + tau2 - 0.05 * w2
        det = a11 * a22 - a12 * a12
        return w1, w2, (b1 * a22 - b2 * a12) / det, (a11 * b2 - a12 * b1) / det

    @njit(cache=True)
    def _simulate(X, T, dt):
        b = X.shape[0]
        out = np.empty((b, 12))
        steps = int(T / dt)
        for q in range(b):
            p = X[q]
            th1, th2, w1, w2 = p[4], p[5], p[6], p[7]
            sx1 = sy1 = sx2 = sy2 = sw1 = sw2 = 0.0
            rev1 = rev2 = 0
            a1 = th1
            a2 = th2
            prev1, prev2 = w1, w2
            t = 0.0
            ok = True
            for _ in range(steps):
                k1 = _rhs(t, th1, th2, w1, w2, p)
                k2 = _rhs(t + dt / 2, th1 + dt / 2 * k1[0], th2 + dt / 2 * k1[1], w1 + dt / 2 * k1[2], w2 + dt / 2 * k1[3], p)
                k3 = _rhs(t + dt / 2, th1 + dt / 2 * k2[0], th2 + dt / 2 * k2[1], w1 + dt / 2 * k2[2], w2 + dt / 2 * k2[3], p)
                k4 = _rhs(t + dt, th1 + dt * k3[0], th2 + dt * k3[1], w1 + dt * k3[2], w2 + dt * k3[3], p)
                th1 += dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
                th2 += dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
                w1 += dt / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
                w2 += dt / 6 * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3])
                t += dt
                if not (abs(w1) < 1e4 and abs(w2) < 1e4):
                    ok = False
                    break
                x1, y1 = p[0] * math.sin(th1), -p[0] * math.cos(th1)
                sx1 += x1
                sy1 += y1
                sx2 += x1 + p[1] * math.sin(th2)
                sy2 += y1 - p[1] * math.cos(th2)
                sw1 += abs(w1)
                sw2 += abs(w2)
                rev1 += (w1 * prev1 < 0)
                rev2 += (w2 * prev2 < 0)
                prev1, prev2 = w1, w2
            if not ok:
                out[q, :] = np.nan
                continue
            out[q, 0], out[q, 1] = p[0] - p[1], p[2] - p[3]
            out[q, 2], out[q, 3], out[q, 4], out[q, 5] = sx1 / steps, sy1 / steps, sx2 / steps, sy2 / steps
            out[q, 6], out[q, 7] = math.log1p(sw1 / steps), math.log1p(sw2 / steps)
            out[q, 8], out[q, 9] = math.log1p(rev1), math.log1p(rev2)
            out[q, 10] = math.log1p(abs(th1 - a1) / (2 * math.pi))
            out[q, 11] = math.log1p(abs(th2 - a2) / (2 * math.pi))
        return out

    space = dg.Space([dg.Real("r1", 0.3, 1.5), dg.Real("r2", 0.3, 1.5),
                      dg.Real("m1", 0.2, 3.0, log=True), dg.Real("m2", 0.2, 3.0, log=True),
                      dg.Real("theta1", -math.pi, math.pi), dg.Real("theta2", -math.pi, math.pi),
                      dg.Real("omega1", -5, 5), dg.Real("omega2", -5, 5),
                      dg.Real("a1", 0, 10), dg.Real("a2", 0, 5),
                      dg.Real("f1", 0.1, 3, log=True), dg.Real("f2", 0.1, 3, log=True),
                      dg.Real("phi1", 0, 2 * math.pi), dg.Real("phi2", 0, 2 * math.pi)])

    def mapping(X):
        return _simulate(np.ascontiguousarray(X, dtype=np.float64), 20.0, 0.01)

    return space, mapping, "euclidean", {"equalize": True}, "stand-in double pendulum (14 → 12)"


def pendulum_case():
    try:
        system = dg.system("pendulum")
    except (ValueError, ImportError) as e:  # not merged yet
        print(f"  (dg.system('pendulum') unavailable: {e}; using the stand-in)", file=sys.stderr)
        return _standin_pendulum()
    return system.space, system.map, system.metric, system.scale, f"dg.system('pendulum') ({system!r})"


def blobs_case():
    system = dg.system("blobs")
    return system.space, system.map, system.metric, system.scale, f"blobs, eq. 1 metric ({system!r})"


# ----------------------------------------------------------------------------------------
# part 1: bookkeeping
# ----------------------------------------------------------------------------------------
def bench_bookkeeping(n=256, d=24, trials=20000, brute_trials=300, seed=0):
    rng = np.random.default_rng(seed)
    S = NeighborSet(rng.random((n, d)), 0)
    J = rng.integers(0, n, trials)
    V = S.Z[J] + rng.normal(scale=0.05, size=(trials, d))
    S.trial(V[0], int(J[0]))  # compile
    t0 = time.perf_counter()
    accepted = 0
    for t in range(trials):
        a, _ = S.trial(V[t], int(J[t]))
        accepted += a > 0
    inc = (time.perf_counter() - t0) / trials
    # brute force: a trial that recomputes every nearest neighbour of the candidate set
    Z = S.Z.copy()
    brute_force(Z, 0)
    t0 = time.perf_counter()
    for t in range(brute_trials):
        k = int(np.argmin(brute_force(Z, 0)[0]))
        Zc = Z.copy()
        Zc[k] = V[t]
        brute_force(Zc, 0)
    brute = (time.perf_counter() - t0) / brute_trials
    return inc, brute, accepted / trials


# ----------------------------------------------------------------------------------------
# part 2: methods
# ----------------------------------------------------------------------------------------
def _final(Z, metric: Metric):
    D = metric.pairwise(Z)
    np.fill_diagonal(D, np.inf)
    nn = D.min(axis=1)
    return float(nn.min()), float(nn.mean())


def run_ribs(space, mapping, metric, scale, *, n, budget, seed, batch=8, sigma=0.1):
    """pyribs novelty search in unit coordinates; its archive reduced to n by farthest point."""
    from ribs.archives import ProximityArchive
    from ribs.emitters import GaussianEmitter
    from ribs.schedulers import Scheduler

    rng = np.random.default_rng(seed)
    metric = dg.Metric(metric) if isinstance(metric, str) else metric
    scaling = OutputScaling.coerce(scale)
    U0 = rng.random((n, space.d))
    Y0 = mapping(space.from_unit(U0))
    ok0 = np.all(np.isfinite(Y0), axis=1)
    if scaling is not None:
        scaling = OutputScaling.from_dict(scaling.to_dict()).fit(Y0[ok0])
    tf = (lambda Y: metric.premultiply(Y)) if scaling is None else (lambda Y: metric.premultiply(scaling.transform(Y)))
    Z0 = tf(Y0[ok0])
    # novelty threshold: a fraction of the initial random set's mean NN distance
    thr = 0.5 * _final(Z0, Metric("euclidean"))[1]
    archive = ProximityArchive(solution_dim=space.d, measure_dim=Z0.shape[1], k_neighbors=10,
                               novelty_threshold=thr, seed=seed)
    archive.add(U0[ok0], None, Z0)
    emitters = [GaussianEmitter(archive, sigma=sigma, x0=U0[0],
                                bounds=[(0.0, 1.0)] * space.d, batch_size=batch, seed=seed + 1)]
    sched = Scheduler(archive, emitters)
    evals = n
    allX, allY = [space.from_unit(U0[ok0])], [Y0[ok0]]
    while evals < budget:
        U = np.clip(sched.ask(), 0.0, 1.0)
        X = space.from_unit(U)
        Y = mapping(X)
        evals += len(U)
        ok = np.all(np.isfinite(Y), axis=1)
        Zm = np.empty((len(U), Z0.shape[1]))
        Zm[ok] = tf(Y[ok])
        Zm[~ok] = Z0[0]  # an invalid output gets an existing point: novelty 0, never added
        sched.tell(None, Zm)
        allX.append(X[ok])
        allY.append(Y[ok])
    sols = archive.data("solution")
    Ya = mapping(space.from_unit(sols))  # deterministic mapping: re-evaluating costs no budget in kind
    okA = np.all(np.isfinite(Ya), axis=1)
    Za = tf(Ya[okA])
    if len(Za) < n:  # archive too small: fall back to every evaluated point
        Za = tf(np.vstack(allY))
    chosen, _ = farthest_point(Za, n, metric.code)
    return _final(Za[chosen], metric), len(sols)


def bench_case(name, case, *, n, budget, seeds, have_ribs):
    space, mapping, metric, scale, label = case
    metric_obj = dg.Metric(metric) if isinstance(metric, str) else metric
    methods = [("random", dict(method="random")),
               ("selection (fig. 1)", dict(method="selection", samples=budget)),
               ("evolution b=1 (fig. 4)", dict(method="evolution", trials=budget - n, batch=1)),
               ("evolution b=8", dict(method="evolution", trials=budget - n, batch=8)),
               ("hybrid b=8 (ours)", dict(method="hybrid", trials=budget - n, batch=8)),
               ("hybrid b=1 (ours)", dict(method="hybrid", trials=budget - n, batch=1))]
    print(f"\n== {name}: {label}; n = {n}, budget = {budget} evaluations, seeds = {list(seeds)}")
    mapping(space.sample(2, 0))  # compile outside the timings
    rows = {}
    for label_m, kw in methods:
        mins, means, secs, evals = [], [], [], []
        for s in seeds:
            t0 = time.perf_counter()
            r = dg.disperse(space, mapping, n=n, seed=s, metric=metric, scale=scale, **kw)
            secs.append(time.perf_counter() - t0)
            a, b = _final(r.scaled_outputs, metric_obj) if False else (r.min_nn, r.mean_nn)
            mins.append(a)
            means.append(b)
            evals.append(r.n_evaluations)
        rows[label_m] = (np.mean(mins), np.mean(means), np.mean(secs), int(np.mean(evals)))
    if have_ribs:
        mins, means, secs = [], [], []
        for s in seeds:
            t0 = time.perf_counter()
            (a, b), size = run_ribs(space, mapping, metric_obj, scale, n=n, budget=budget, seed=s)
            secs.append(time.perf_counter() - t0)
            mins.append(a)
            means.append(b)
        rows["pyribs novelty search"] = (np.mean(mins), np.mean(means), np.mean(secs), budget)
    ref_min, ref_mean = rows["evolution b=1 (fig. 4)"][:2]
    print(f"  {'method':26s} {'evals':>6s} {'min NN':>10s} {'÷ fig.4':>8s} {'mean NN':>10s} {'÷ fig.4':>8s} {'seconds':>8s}")
    for k, (a, b, t, e) in rows.items():
        print(f"  {k:26s} {e:6d} {a:10.4g} {a / ref_min:8.3f} {b:10.4g} {b / ref_mean:8.3f} {t:8.2f}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=int, default=3000, help="mapping evaluations per method (default 3000)")
    ap.add_argument("--n", type=int, default=64, help="set size (default 64)")
    ap.add_argument("--seeds", type=int, default=2, help="seeds per method (default 2)")
    ap.add_argument("--case", choices=["both", "pendulum", "blobs"], default="both")
    ap.add_argument("--no-ribs", action="store_true", help="skip pyribs even if installed")
    args = ap.parse_args(argv)

    inc, brute, acc = bench_bookkeeping()
    print("== incremental nearest-neighbour bookkeeping, n = 256, d = 24 (Euclidean)")
    print(f"  incremental trial step: {inc * 1e6:8.2f} µs   (goal ≤ 20 µs; {acc:.1%} of trials accepted)")
    print(f"  brute-force recompute : {brute * 1e6:8.1f} µs")
    print(f"  ratio                 : {brute / inc:8.1f}×   (goal ≥ 20×)")

    try:
        import ribs  # noqa: F401
        have_ribs = not args.no_ribs
    except ImportError:
        have_ribs = False
        print("(ribs not installed: pyribs novelty search skipped)")
    seeds = range(args.seeds)
    if args.case in ("both", "pendulum"):
        bench_case("double pendulum", pendulum_case(), n=args.n, budget=args.budget, seeds=seeds, have_ribs=have_ribs)
    if args.case in ("both", "blobs"):
        bench_case("image case", blobs_case(), n=args.n, budget=args.budget, seeds=seeds, have_ribs=have_ribs)
    print("\n(timings are wall-clock on a shared machine; distances are the benchmark's figures of merit)")


if __name__ == "__main__":
    main()
