"""``packing``: explore, select, evolve with steps of every scale, then repack from the pool.

Not in the paper: fig. 1 and fig. 4 (Marks et al. 1997) put together, with the changes
that measured best at the paper's scale (n = 256 and 584 entries, 2,000 to 100,000
evaluations; ``benchmarks/dispersion_scale.py``, table in docs/dispersion.md).

1. **Explore.** Map ``explore`` of the budget at uniform random inputs (default 10 %, at
   least n): the exploration sample.
2. **Select.** The initial set is fig. 1's greedy farthest-point choice of n among the
   exploration sample, instead of fig. 4's n random inputs.
3. **Evolve.** Fig. 4's loop on the rest of the budget: perturb a member, map, replace the
   worst member if ``is_better``, else the parent if ``is_better``. Three departures:

   - *steps of every scale*: each perturbation's relative step (unit coordinates) is drawn
     log-uniformly within one of 8 equal bins of log σ between a floor and 0.3, the bin in
     proportion to its success rate so far (accepted over tried, Laplace-smoothed, each
     bin at least a quarter of its uniform share). The floor is fig. 4's own step,
     ``0.25 n / (n + i)`` at trial i, until it reaches 0.01: the first trials make only
     large moves, later ones moves of every scale down to 1 % of the range. Fig. 4's one
     shrinking step stops trying the large moves (the worst member jumping into a hole)
     once it has shrunk; here they go on, while the small ones polish, and the bins'
     success rates steer away from the scales that mostly fall on invalid inputs;
   - *clipped at the bounds*: a step pushed past a bound stops on it instead of being
     mirrored back (:meth:`~designgallery.Space.perturb`'s ``edges="clip"``), since the
     best spread sets put members on the bounds (the corners of a box, for the identity
     mapping) and a mirrored step never lands exactly there;
   - *crowded parents late*: after ``late`` (half) of the budget, each parent is, with
     probability ``crowded`` (0.5), one of the n/16 members with the smallest NN
     distance (ties: smaller mean distance), since only moving those raises the minimum.

4. **Repack.** Every valid evaluated output joins a pool (up to ``pool_bytes``). At the
   end, members of the closest pair are swapped for the pool points farthest from the
   other members while that raises the minimum NN distance; fig. 1 is also run afresh on
   the whole pool and polished the same way, and the better of the two sets is kept.

Every rule only admits a point whose NN distance beats that of the member it evicts, and
the repacked set is kept only when better, so the minimum NN distance never decreases
after step 2.

How the defaults were chosen (n = 256, 2,000 and 20,000 evaluations, 1 to 4 seeds, each
against the alternatives in the same run; seed-to-seed spread about ±3 %): fig. 4's
shrinking schedule in place of the steps of every scale gave 0.82-1.0 of the result
(blobs 0.82, protein 0.94); a 1/5-success rule on one step size collapsed the step on the
protein (0.27 of fig. 4's spread); a floor of 0.001 rather than 0.01 was within noise on
the helix and islands and 6 % lower on blobs; the floor following fig. 4's schedule
rather than fixed gained 12 % on blobs at 2,000 evaluations and 1-4 % at 20,000, and cost
5 % on the helix at 2,000; a ceiling of 0.3 rather than 0.5 gained 5 % on the islands at
2,000 and was within noise elsewhere; the success-weighted bins gained 2 % on the islands
(4 seeds) and were within noise elsewhere; clipping rather than mirroring gained 1-3 %
(and -2 to +7 % at the known optima of ``tests/dispersion/test_dispersion_optima.py``); crowded
parents gained 3 % on the helix and were within noise elsewhere; exploring half of a
2,000 budget (fig. 1 then picks from 1,000) instead of 10 % (at least n, so no choice at
all) lost 4-7 % on the pendulum, 1-5 % on blobs and 15-20 % on the lighting system's
continuous space, and gained 2-3 % on the islands; a ceiling of 0.1 rather than 0.3 gained
5 % on the islands and 33 % on the lighting space and lost 3-8 % on the pendulum, blobs,
protein and helix; a Riesz-energy rule for the parent
move (members relaxing in chains) changed nothing measurable and was left out.

Batches (``batch`` > 1) are proposed from the set as it stands and applied in order, as in
:mod:`._evolution`; a child whose parent was replaced meanwhile is tested against the worst
member only. ``batch = 1`` runs one compiled trial per mapping call (:mod:`._steps`).
"""
from __future__ import annotations

from collections import deque

import numpy as np

from ._steps import RowTrials
from ._evolution import apply_batch, in_flight_batches, ramped
from ._neighbors import NeighborSet, Pool, farthest_point, restart_from_pool, swap_refine

__all__ = ["packing"]


class _Pool:
    """Append-only store of every valid evaluated point, up to ``cap`` rows."""

    def __init__(self, cap):
        self.cap, self.m = int(cap), 0
        self.parts = []

    def add(self, Z, X, Y):
        k = min(len(Z), self.cap - self.m)
        if k > 0:
            self.parts.append((np.array(Z[:k]), np.array(X[:k]), np.array(Y[:k])))
            self.m += k

    def arrays(self):
        return (np.vstack([p[i] for p in self.parts]) for i in range(3))


class _Steps:
    """Relative step sizes, log-uniform on ``[low, hi]`` in ``bins`` equal bins of log σ.

    ``low`` follows fig. 4's schedule, ``σ₀ n / (n + i)`` at trial i, down to ``lo``: early
    trials make only large moves, later ones every scale. With ``adapt`` each bin is drawn
    in proportion to its success rate so far (accepted over tried, Laplace-smoothed, at
    least a quarter of the uniform share)."""

    def __init__(self, lo, hi, rng, *, n, sigma0=0.25, bins=8, adapt=True):
        self.lo, self.hi, self.n, self.sigma0 = np.log(lo), np.log(hi), n, sigma0
        self.bins = bins
        self.rng = rng
        self.adapt = adapt
        self.tries = np.zeros(bins)
        self.wins = np.zeros(bins)

    def draw(self, b, i):
        """``(bins, σ)`` for ``b`` trials from trial index ``i`` on."""
        k = self.bins
        if self.adapt:
            p = (self.wins + 1) / (self.tries + 2)
            p = np.maximum(p / p.sum(), 0.25 / k)
            p /= p.sum()
        else:
            p = np.full(k, 1.0 / k)
        bins = self.rng.choice(k, size=b, p=p)
        low = self.lo if self.sigma0 <= 0 else min(max(np.log(self.sigma0 * self.n / (self.n + i)), self.lo), self.hi)
        t = (bins + self.rng.random(b)) / k
        return bins, np.exp(low + t * (self.hi - low))

    def tell(self, bins, success):
        np.add.at(self.tries, bins, 1)
        np.add.at(self.wins, bins, success)


def _explore_size(n, budget, explore):
    if explore is None:
        return int(min(budget, max(n, round(0.1 * budget))))
    if not 0 < explore <= 1:
        raise ValueError(f"explore must be in (0, 1], got {explore}")
    return int(min(budget, max(n, round(explore * budget))))


def packing(space, run, *, n: int, budget: int, batch: int, rng, explore: float | None = None,
            sigma=(0.01, 0.3), crowded: float = 0.5, late: float = 0.5, polish: bool = True,
            pool_bytes: float = 2.5e8, inflight: int | None = None, adapt_steps: bool = True, shrink: bool = True):
    """Run ``packing`` with ``budget`` evaluations in all; returns ``(inputs, outputs, info)``."""
    lo, hi = (float(s) for s in sigma)
    if not 0 < lo <= hi:
        raise ValueError(f"sigma must be (low, high) with 0 < low <= high, got {sigma!r}")
    if not 0 <= crowded <= 1 or not 0 <= late <= 1:
        raise ValueError(f"crowded and late must lie in [0, 1], got {crowded!r}, {late!r}")
    n_explore = _explore_size(n, budget, explore)
    chunk = max(int(batch), 256)
    X0 = space.sample(n_explore, rng)
    Xs, Ys = [], []
    for s, (Yc, ok) in zip(range(0, n_explore, chunk), run.map_chunks(X0, chunk, inflight)):
        Xs.append(X0[s:s + chunk][ok])
        Ys.append(Yc[ok])
    X1, Y1 = np.vstack(Xs), np.vstack(Ys)
    if len(X1) < n:  # too many invalid: top up to n valid
        Xa, Ya = run.first_valid(space, n - len(X1), rng, chunk=chunk)
        X1, Y1 = np.vstack([X1, Xa]), np.vstack([Y1, Ya])
    run.fit_scaling(Y1)
    Z1 = run.transform(Y1)
    chosen, _ = farthest_point(Z1, n, run.metric.code, first=0)
    X, Y = X1[chosen].copy(), Y1[chosen].copy()
    S = NeighborSet(Z1[chosen], run.metric.code)
    run.record(S, force=True)
    d_out = Z1.shape[1]
    pool = _Pool(max(4 * n, min(budget + 1, pool_bytes / (8 * (2 * d_out + space.d + 2)))))
    pool.add(Z1, X1, Y1)
    counts = {"replaced_worst": 0, "replaced_parent": 0, "invalid_trials": 0}
    n_crowd = int(min(n, max(2, n // 16)))
    late_at = n_explore + late * (budget - n_explore)
    steps = _Steps(lo, hi, rng, n=n, sigma0=0.25 if shrink else 0.0, adapt=adapt_steps)
    depth = in_flight_batches(inflight, batch)

    def parents(b):
        J = rng.integers(0, n, size=b)
        if crowded and run.n_submitted >= late_at:
            pick = rng.random(b) < crowded
            if pick.any():
                order = np.lexsort((S.sums, S.nn))
                J[pick] = order[rng.integers(0, n_crowd, size=int(pick.sum()))]
        return J

    if batch == 1 and depth == 1:
        _one_by_one(space, run, S, X, Y, pool, budget=budget, rng=rng, parents=parents, steps=steps,
                    counts=counts)
    else:
        version = np.zeros(n, np.int64)
        pending = deque()
        while run.n_submitted < budget or pending:
            while run.n_submitted < budget and len(pending) < depth and (
                    not pending or ramped(len(pending) + 1, batch, run.n_submitted - n_explore)):
                b = int(min(batch, budget - run.n_submitted))
                J = parents(b)
                bins, sig = steps.draw(b, run.n_submitted - n_explore)
                U = space.perturb(X[J], sig, rng, edges="clip")
                pending.append((J, version[J].copy(), bins, U, run.submit(U)))
            J, seen, bins, U, ticket = pending.popleft()
            V, ok = run.collect(ticket)
            Z = run.transform(V)
            steps.tell(bins, apply_batch(S, X, Y, version, J, seen, U, V, ok, Z, counts))
            if ok.any():
                pool.add(Z[ok], U[ok], V[ok])
            run.record(S)
    if polish:
        S, X, Y, info = _repack(S, X, Y, pool, n, space.d, run.metric.code)
        counts.update(info)
    run.record(S, force=True)
    info = dict(counts, explore_evaluations=n_explore, pool=pool.m, sigma=[lo, hi], crowded=crowded)
    if depth > 1:
        info["inflight"] = depth * batch
    return X, Y, info


def _one_by_one(space, run, S, X, Y, pool, *, budget, rng, parents, steps, counts, block=256):
    """Step 3 at batch 1: one compiled trial per mapping call, random numbers drawn per block."""
    d = space.d
    d_out = S.Z.shape[1]
    rows = RowTrials(space, run, d_out, clip=True)
    start = run.n_submitted
    bufZ, bufX, bufY = np.empty((block, d_out)), np.empty((block, d)), np.empty((block, Y.shape[1]))
    while run.n_submitted + rows.pending < budget:
        m = int(min(block, budget - run.n_submitted - rows.pending))
        J = parents(m)
        bins, sig = steps.draw(m, run.n_submitted + rows.pending - start)
        won = np.zeros(m)
        noise, flip, pick = rng.standard_normal((m, d)), rng.random((m, d)), rng.random((m, d))
        got = 0
        for t in range(m):
            j = int(J[t])
            action, slot, u, y = rows.step(S, X[j], sig[t], noise[t], flip[t], pick[t], j)
            if action < 0:
                counts["invalid_trials"] += 1
            else:
                if action:
                    won[t] = 1
                    X[slot], Y[slot] = u, y
                    counts["replaced_worst" if action == 1 else "replaced_parent"] += 1
                bufZ[got], bufX[got], bufY[got] = rows.z, u, y
                got += 1
            rows.record(S)
        rows.flush()
        steps.tell(bins, won)
        pool.add(bufZ[:got], bufX[:got], bufY[:got])


def _repack(S, X, Y, store, n, d_in, kind):
    """Step 4: swaps from the pool, and fig. 1 afresh on the pool; the better set."""
    P, PX, PY = store.arrays()
    pool = Pool(len(P) + 1, P.shape[1], d_in, kind)
    pool.add(P, PX, PY, S)
    info = {"swaps_final": swap_refine(S, pool, X, Y, 4 * n)}
    S, X, Y, info["repacked"] = restart_from_pool(S, pool, X, Y, n, keep_pool=False)
    return S, X, Y, info
