"""Dispersion benchmark: bookkeeping cost, and every method's spread at equal evaluation budgets.

Run from the repository root::

    PYTHONPATH=src python benchmarks/dispersion.py            # default budget: 3 min on a loaded 2-core machine
    PYTHONPATH=src python benchmarks/dispersion.py --budget 20000 --n 256 --seeds 3

Part 1 — the cost of one fig. 4 trial step (n = 256, d = 24, Euclidean), on one core every
side, same start set and same 20,000 candidates for each contender:

- product: :meth:`designgallery.dispersion._neighbors.NeighborSet.trial` (numba: one distance
  row, the worst member, ``is_better``, the replacement with incremental nearest neighbours);
- baseline: :class:`MatrixFig4`, the same rules in plain numpy over a maintained n×n distance
  matrix (one vectorised distance call per trial, one row/column and the nearest-neighbour
  distances updated per replacement: ``O(n·d + n²)``). The benchmark asserts that both take
  the same decision at every trial and end with the same set, so the ratio is at matched
  result. Ratio printed in wall and CPU time;
- for scale only: recomputing every nearest neighbour from scratch (``O(n²·d)``) per trial,
  the naive reference the original goal (≥ 20×) was stated against.

Goal: ≤ 20 µs per trial.

Part 2 — final minimum and mean nearest-neighbour distance of n chosen outputs, at the same
number of mapping evaluations, for: ``random`` (n random inputs, the baseline; it uses only n
evaluations), ``selection`` (fig. 1 over all the budget), ``evolution`` (fig. 4, b = 1: the
paper exactly; and b = 8), ``hybrid`` (ours, b = 8 and b = 1), and pyribs novelty search
(``ProximityArchive`` with k = 10 + ``GaussianEmitter`` σ = 0.1 in unit coordinates, batch 8,
its archive reduced to n by farthest-point selection; ``ribs`` is a dev dependency and the
run fails without it unless ``--no-ribs``), at each novelty threshold of
``--ribs-thresholds`` (fractions of the initial random set's mean NN distance: the peer is
tuned, not a straw man; 1.5–2.0 was best of 0.25–3). Two cases, both the product's systems:
the double pendulum (``dg.system("pendulum")``, 14 inputs, 12 outputs) and blobs images
(``dg.system("blobs")``, 860-value eq. 1 vectors, Manhattan). Each figure is the mean over
``--seeds`` seeds; ratios are against paper evolution (b = 1) in the same run.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

import designgallery as dg
from designgallery.dispersion._neighbors import NeighborSet, brute_force, farthest_point
from designgallery.metrics import Metric, OutputScaling


def pendulum_case():
    system = dg.system("pendulum")
    return system.space, system.map, system.metric, system.scale, f"dg.system('pendulum') ({system!r})"


def blobs_case():
    system = dg.system("blobs")
    return system.space, system.map, system.metric, system.scale, f"blobs, eq. 1 metric ({system!r})"


# ----------------------------------------------------------------------------------------
# part 1: bookkeeping
# ----------------------------------------------------------------------------------------
class MatrixFig4:
    """The plain-numpy baseline: fig. 4's trial step over a maintained n×n distance matrix.

    What a competent person writes without a compiler: ``D (n, n)`` (diagonal ∞), each
    member's nearest-neighbour distance ``nn`` and index ``nn_idx`` and its sum of distances
    ``sums``, kept up to date. A trial computes the candidate's n distances in one vectorised
    call (``O(n·d)``); a replacement rewrites one row and column of ``D``, updates ``sums``
    and ``nn`` with whole-array operations and rescans only the rows whose nearest neighbour
    was the replaced member and moved away (``O(n)`` usually, ``O(n²)`` at worst). The same
    rules and tie-breaks as :func:`designgallery.dispersion._neighbors.trial`, Euclidean.
    """

    def __init__(self, Z):
        from scipy.spatial.distance import cdist
        self.Z = np.array(Z, dtype=np.float64)
        n = len(self.Z)
        self.D = cdist(self.Z, self.Z)
        np.fill_diagonal(self.D, 0.0)
        self.sums = self.D.sum(axis=1)
        np.fill_diagonal(self.D, np.inf)
        self.nn_idx = self.D.argmin(axis=1)
        self.nn = self.D[np.arange(n), self.nn_idx]
        self.k = self._worst()

    def _worst(self):
        ties = np.flatnonzero(self.nn == self.nn.min())
        return int(ties[0]) if len(ties) == 1 else int(ties[np.argmin(self.sums[ties])])

    def _is_better(self, r, k):
        rk = r[k]
        r[k] = np.inf
        a = r.min()
        if a == self.nn[k]:  # tie: the larger sum of distances to the other n - 1 members
            r[k] = 0.0
            better = r.sum() > self.sums[k]
        else:
            better = a > self.nn[k]
        r[k] = rk
        return better

    def _replace(self, k, v, r):
        r = r.copy()
        old = self.D[:, k].copy()
        old[k] = r[k] = 0.0
        self.sums += r - old
        self.sums[k] = r.sum()
        r[k] = np.inf
        self.D[k, :] = r
        self.D[:, k] = r
        self.Z[k] = v
        was = self.nn_idx == k
        was[k] = False
        stay = was & (r <= self.nn)          # its nearest neighbour was k and came closer
        self.nn[stay] = r[stay]
        moved = was & ~stay                  # ... and moved away: rescan those rows
        closer = ~was & (r < self.nn)
        self.nn[closer] = r[closer]
        self.nn_idx[closer] = k
        if moved.any():
            rows = self.D[moved]
            idx = rows.argmin(axis=1)
            self.nn_idx[moved] = idx
            self.nn[moved] = rows[np.arange(len(idx)), idx]
        self.nn_idx[k] = int(r.argmin())
        self.nn[k] = r[self.nn_idx[k]]
        self.k = self._worst()  # the worst member only changes here

    def trial(self, v, j=-1):
        d = self.Z - v
        r = np.sqrt(np.einsum("ij,ij->i", d, d))
        k = self.k
        if self._is_better(r, k):
            self._replace(k, v, r)
            return 1, k
        if j >= 0 and j != k and self._is_better(r, j):
            self._replace(j, v, r)
            return 2, j
        return 0, -1


def _clock():
    return time.perf_counter(), time.process_time()


def bench_bookkeeping(n=256, d=24, trials=20000, brute_trials=300, seed=0, block=500):
    """Per-trial wall and CPU seconds of the product's step, the numpy matrix baseline and a
    from-scratch recompute, on the same start set and the same sequence of trials."""
    rng = np.random.default_rng(seed)
    Z0 = rng.random((n, d))
    J = rng.integers(0, n, trials)
    # candidates: members perturbed (of the start set: the same inputs for every contender)
    V = Z0[J] + rng.normal(scale=0.05, size=(trials, d))
    NeighborSet(Z0, 0).trial(V[0], int(J[0]))  # compile / load the cache outside the timing

    # product and baseline alternate in blocks of trials, so a change in the machine's load
    # falls on both alike; each keeps its own state from block to block
    S, B = NeighborSet(Z0, 0), MatrixFig4(Z0)
    acts, acts_b = np.empty((trials, 2), np.int64), np.empty((trials, 2), np.int64)
    t_ours, t_base = np.zeros(2), np.zeros(2)
    for lo in range(0, trials, block):
        hi = min(lo + block, trials)
        w0, c0 = _clock()
        for t in range(lo, hi):
            acts[t] = S.trial(V[t], int(J[t]))
        w1, c1 = _clock()
        for t in range(lo, hi):
            acts_b[t] = B.trial(V[t], int(J[t]))
        w2, c2 = _clock()
        t_ours += (w1 - w0, c1 - c0)
        t_base += (w2 - w1, c2 - c1)
    ours, base = tuple(t_ours / trials), tuple(t_base / trials)
    # matched result: the same decision at every trial, hence the same final set
    first = np.flatnonzero(np.any(acts != acts_b, axis=1))
    assert first.size == 0, f"numpy baseline diverges from the product at trial {first[0]}"
    assert np.array_equal(S.Z, B.Z), "final sets differ"
    assert np.allclose(S.nn, B.nn, rtol=1e-12, atol=0) and np.array_equal(S.nn_idx, B.nn_idx)

    # from scratch: one O(n²·d) recomputation of every nearest neighbour (and distance sum) per
    # trial, with the candidate in the worst member's place (the least a naive trial needs)
    Z = S.Z.copy()
    k = int(np.argmin(brute_force(Z, 0)[0]))
    w0, c0 = _clock()
    for t in range(brute_trials):
        Zc = Z.copy()
        Zc[k] = V[t]
        brute_force(Zc, 0)
    w1, c1 = _clock()
    brute = ((w1 - w0) / brute_trials, (c1 - c0) / brute_trials)
    return ours, base, brute, float(np.mean(acts[:, 0] > 0))


# ----------------------------------------------------------------------------------------
# part 1b: whole runs, outside the mapping
# ----------------------------------------------------------------------------------------
class _Timed:
    """A near-free mapping ``tanh(X W)`` that adds up the CPU time spent inside it."""

    def __init__(self, d_in, d_out, seed=0):
        self.W = np.random.default_rng(seed).normal(size=(d_in, d_out)) / np.sqrt(d_in)
        self.cpu = 0.0

    def __call__(self, X):
        c = time.process_time()
        Y = np.tanh(X @ self.W)
        self.cpu += time.process_time() - c
        return Y


def numpy_fig4(space, mapping, *, n, trials, seed, sigma0=0.25):
    """The baseline: fig. 4 at batch 1 as a competent person writes it in numpy, with the
    same perturbation (reflected Gaussian steps, σ₀·n/(n+i)) and :class:`MatrixFig4`'s
    rules; one mapping call per trial."""
    rng = np.random.default_rng(seed)
    X = rng.random((n, space.d))
    B = MatrixFig4(mapping(X))
    for i in range(1, trials + 1):
        j = int(rng.integers(n))
        u = X[j] + sigma0 * n / (n + i) * rng.standard_normal(space.d)
        u = np.mod(u, 2.0)
        u = np.where(u > 1.0, 2.0 - u, u)
        v = mapping(u[None])[0]
        action, slot = B.trial(v, j)
        if action:
            X[slot] = u
    return B


def bench_runs(n=256, trials=20000):
    """CPU µs per evaluation outside a near-free mapping: fig. 4 (batch 1) through
    ``dg.disperse`` against :func:`numpy_fig4`, and the default method at d_out 12 and 1,040."""
    rows = []
    space24 = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(24)])
    for label, fn in (("product: dg.disperse(method='evolution'), batch 1", lambda f: dg.disperse(
            space24, f, n=n, method="evolution", trials=trials, seed=0)),
                      ("baseline: the same loop in numpy (numpy_fig4)", lambda f: numpy_fig4(
                          space24, f, n=n, trials=trials, seed=0))):
        f = _Timed(24, 24)
        fn(_Timed(24, 24))  # compile / warm up
        c0 = time.process_time()
        fn(f)
        rows.append((label, (time.process_time() - c0 - f.cpu) / (n + trials) * 1e6))
    space12 = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(12)])
    for d_out, budget, goal in ((12, 20000, 100.0), (12, 100000, 100.0), (1040, 4000, 1000.0)):
        f = _Timed(12, d_out)
        dg.disperse(space12, _Timed(12, d_out), n=n, trials=6000, seed=1)  # warm-up: compiles every phase,
        dg.disperse(space12, _Timed(12, d_out), n=16, trials=4000, seed=1)  # the novelty search's too
        c0 = time.process_time()
        dg.disperse(space12, f, n=n, trials=budget - n, seed=0)
        rows.append((f"product: default method ({dg.dispersion.DEFAULT_METHOD}), d_out = {d_out}, "
                     f"{budget} evaluations", (time.process_time() - c0 - f.cpu) / budget * 1e6, goal))
    return rows


# ----------------------------------------------------------------------------------------
# part 2: methods
# ----------------------------------------------------------------------------------------
def _final(Z, metric: Metric):
    D = metric.pairwise(Z)
    np.fill_diagonal(D, np.inf)
    nn = D.min(axis=1)
    return float(nn.min()), float(nn.mean())


def run_ribs(space, mapping, metric, scale, *, n, budget, seed, batch=8, sigma=0.1, threshold=0.5):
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
    thr = threshold * _final(Z0, Metric("euclidean"))[1]
    archive = ProximityArchive(solution_dim=space.d, measure_dim=Z0.shape[1], k_neighbors=10,
                               novelty_threshold=thr, seed=seed)
    archive.add(U0[ok0], None, Z0)
    emitters = [GaussianEmitter(archive, sigma=sigma, x0=U0[0],
                                bounds=[(0.0, 1.0)] * space.d, batch_size=batch, seed=seed + 1)]
    sched = Scheduler(archive, emitters)
    evals = n
    allY = [Y0[ok0]]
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
        allY.append(Y[ok])
    sols = archive.data("solution")
    Ya = mapping(space.from_unit(sols))  # deterministic mapping: re-evaluating costs no budget in kind
    okA = np.all(np.isfinite(Ya), axis=1)
    Za = tf(Ya[okA])
    small = len(Za) < n
    if small:  # archive too small to hold n: choose among every evaluated point (reported)
        Za = tf(np.vstack(allY))
    chosen, _ = farthest_point(Za, n, metric.code)
    return _final(Za[chosen], metric), small


def bench_case(name, case, *, n, budget, seeds, have_ribs, ribs_thresholds=(0.5,)):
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
        mins, means, secs, cpus, evals = [], [], [], [], []
        for s in seeds:
            w0, c0 = _clock()
            r = dg.disperse(space, mapping, n=n, seed=s, metric=metric, scale=scale, **kw)
            w1, c1 = _clock()
            secs.append(w1 - w0)
            cpus.append(c1 - c0)
            mins.append(r.min_nn)
            means.append(r.mean_nn)
            evals.append(r.n_evaluations)
        rows[label_m] = (np.mean(mins), np.mean(means), np.mean(secs), np.mean(cpus), int(np.mean(evals)))
    filled = 0
    if have_ribs:
        for thr in ribs_thresholds:
            mins, means, secs, cpus = [], [], [], []
            for s in seeds:
                w0, c0 = _clock()
                (a, b), small = run_ribs(space, mapping, metric_obj, scale, n=n, budget=budget, seed=s,
                                         threshold=thr)
                w1, c1 = _clock()
                secs.append(w1 - w0)
                cpus.append(c1 - c0)
                mins.append(a)
                means.append(b)
                filled += small
            rows[f"pyribs novelty thr={thr:g}"] = (np.mean(mins), np.mean(means), np.mean(secs), np.mean(cpus),
                                                   budget)
    ref_min, ref_mean = rows["evolution b=1 (fig. 4)"][:2]
    print(f"  {'method':26s} {'evals':>6s} {'min NN':>10s} {'÷ fig.4':>8s} {'mean NN':>10s} {'÷ fig.4':>8s} "
          f"{'wall s':>7s} {'CPU s':>7s}")
    for k, (a, b, t, c, e) in rows.items():
        print(f"  {k:26s} {e:6d} {a:10.4g} {a / ref_min:8.3f} {b:10.4g} {b / ref_mean:8.3f} {t:7.2f} {c:7.2f}")
    if filled:
        print(f"  ({filled} pyribs run(s) ended with an archive smaller than n: chosen among all its evaluations)")
    return rows


def bench_edges(*, seeds, n=256, budgets=(2000, 20000)):
    """Fig. 4 (batch 1) on the double pendulum with steps past a bound clipped or mirrored,
    both measured in one output scaling fitted on 2,000 random inputs."""
    space, mapping, metric, scale, label = pendulum_case()
    sc = OutputScaling.coerce(scale)
    Y = mapping(space.sample(2000, np.random.default_rng(12345)))
    sc.fit(Y[np.all(np.isfinite(Y), axis=1)])
    print(f"\n== fig. 4 at the bounds: {label}; n = {n}, seeds {list(seeds)}")
    for budget in budgets:
        got = {}
        for edges in ("reflect", "clip"):
            got[edges] = np.mean([dg.disperse(space, mapping, n=n, method="evolution", trials=budget - n, seed=s,
                                              metric=metric, scale=OutputScaling.from_dict(sc.to_dict()),
                                              edges=edges).min_nn for s in seeds])
        print(f"  {budget:6d} evaluations: min NN mirrored {got['reflect']:.4g}, clipped {got['clip']:.4g} "
              f"(ratio {got['clip'] / got['reflect']:.3f})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=int, default=3000, help="mapping evaluations per method (default 3000)")
    ap.add_argument("--n", type=int, default=64, help="set size (default 64)")
    ap.add_argument("--seeds", type=int, default=2, help="seeds per method (default 2)")
    ap.add_argument("--case", choices=["both", "pendulum", "blobs"], default="both")
    ap.add_argument("--no-ribs", action="store_true", help="skip the pyribs novelty-search peer")
    ap.add_argument("--bk-n", type=int, default=256, help="set size of the trial-step benchmark (default 256)")
    ap.add_argument("--bk-trials", type=int, default=20000, help="trials of the trial-step benchmark (default 20000)")
    ap.add_argument("--ribs-thresholds", type=float, nargs="+", default=[1.5, 2.0],
                    help="pyribs novelty thresholds, as fractions of the initial random set's mean NN "
                         "distance, each reported (default 1.5 2.0, the best of 0.25-3 measured)")
    ap.add_argument("--runs-only", action="store_true", help="stop after the whole-run bookkeeping figures")
    ap.add_argument("--edges", action="store_true",
                    help="fig. 4 on the pendulum with steps past a bound clipped (the default) or mirrored")
    args = ap.parse_args(argv)

    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (shared machine: wall "
          f"times move with the load; CPU time is the steadier figure)")
    ours, base, brute, acc = bench_bookkeeping(n=args.bk_n, trials=args.bk_trials)
    print(f"\n== fig. 4 trial step, n = {args.bk_n}, d = 24 (Euclidean), {args.bk_trials} trials, one core on "
          f"every side ({acc:.1%} of trials accepted)")
    print(f"  {'':44s} {'wall µs':>9s} {'CPU µs':>9s}")
    print(f"  {'product: NeighborSet.trial (numba)':44s} {ours[0] * 1e6:9.2f} {ours[1] * 1e6:9.2f}   goal ≤ 20 µs")
    print(f"  {'baseline: numpy, maintained distance matrix':44s} {base[0] * 1e6:9.2f} {base[1] * 1e6:9.2f}")
    print(f"  {'ratio baseline / product':44s} {base[0] / ours[0]:8.1f}× {base[1] / ours[1]:8.1f}×"
          f"   (same decision at every trial, same final set: asserted)")
    print(f"  {'from scratch, O(n²·d) per trial (for scale)':44s} {brute[0] * 1e6:9.1f} {brute[1] * 1e6:9.1f}"
          f"   → {brute[0] / ours[0]:.0f}× the product's wall time")

    print("\n== whole runs: CPU µs per evaluation outside a near-free mapping (tanh(X W)), n = 256, one core")
    rows = bench_runs()
    for row in rows:
        label, us = row[:2]
        goal = f"goal ≤ {row[2]:g} µs" if len(row) > 2 else ("goal ≤ 20 µs" if "product" in label else "")
        print(f"  {label:66s} {us:9.1f}   {goal}")
    print(f"  {'ratio baseline / product (fig. 4)':66s} {rows[1][1] / rows[0][1]:8.1f}×")
    if args.runs_only:
        return
    if args.edges:
        bench_edges(seeds=range(args.seeds))
        return

    have_ribs = not args.no_ribs
    if have_ribs:
        import ribs  # noqa: F401  (a dev dependency: the peer comparison fails loudly without it)
    seeds = range(args.seeds)
    if args.case in ("both", "pendulum"):
        bench_case("double pendulum", pendulum_case(), n=args.n, budget=args.budget, seeds=seeds, have_ribs=have_ribs,
                   ribs_thresholds=args.ribs_thresholds)
    if args.case in ("both", "blobs"):
        bench_case("image case", blobs_case(), n=args.n, budget=args.budget, seeds=seeds, have_ribs=have_ribs,
                   ribs_thresholds=args.ribs_thresholds)
    print("\n(distances are the figures of merit; seconds are per run, the mean over the seeds; the "
          "mappings may use every core)")


if __name__ == "__main__":
    main()
