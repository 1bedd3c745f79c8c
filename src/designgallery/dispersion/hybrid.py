"""``hybrid``: selection, then evolution aimed at the crowded members, with a pool of every
evaluated point. Not in the paper; it combines both of its heuristics (figs. 1 and 4) with
what measured better on test mappings (FIELD-NOTES, "ideas that measured better").

1. **Explore.** Spend a fraction ``explore`` (default 35 %) of the evaluation budget on
   uniform random inputs; fit the output scaling on them; pick the initial n by fig. 1's
   greedy farthest-point selection.
2. **Pool.** Keep every valid evaluated point, with its distance to the nearest current
   member. After each batch, while it raises the minimum NN distance, swap a member of the
   closest pair for the pool point farthest from the other members (accepted only if that
   distance exceeds the pair's distance, so the minimum never decreases).
3. **Refine.** Each proposal is, by a source drawn with probabilities that follow each
   source's success rate (floor 5 %): a perturbation of one of the crowded members (the
   ``max(2, n/16)`` smallest NN distances), a perturbation of a uniformly chosen member, or a
   fresh uniform sample. Its output goes through fig. 4's rules (replace the worst member if
   ``is_better``, else the parent), then into the pool.
4. **Adaptive step.** The perturbation scale follows the 1/5 success rule (×e^{1/3} on an
   accepted perturbation, ×e^{-1/12} on a refused one, clamped to [1e-4, 0.5]), with a
   log-normal spread (×e^{0.5 N(0,1)}) per proposal.

Every rule only admits a point whose NN distance beats the member it evicts, so, as in fig. 4,
the minimum NN distance never decreases after step 1.
"""
from __future__ import annotations

import numpy as np

from .neighbors import NeighborSet, Pool, farthest_point

__all__ = ["hybrid"]

_SOURCES = ("crowded", "uniform", "random")


def _swaps(S: NeighborSet, pool: Pool, X, Y, max_swaps: int) -> int:
    done = 0
    for _ in range(max_swaps):
        k = S.worst_index()
        best = None
        for c in (k, int(S.nn_idx[k])):
            p, s = pool.best_without(S, c)
            if p >= 0 and s > S.nn[c] and (best is None or s > best[2]):
                best = (c, p, s)
        if best is None:
            break
        c, p, _ = best
        S.replace(c, pool.P[p].copy())
        X[c], Y[c] = pool.X[p], pool.Y[p]
        pool.member_replaced(S, c)
        done += 1
    return done


def hybrid(space, run, *, n: int, budget: int, batch: int, rng, explore: float = 0.35,
           sigma0: float = 0.1, max_swaps: int = 8, pool_bytes: float = 2.5e8):
    """Run the hybrid method with ``budget`` evaluations in all; returns ``(inputs, outputs, info)``."""
    if not 0 < explore <= 1:
        raise ValueError(f"explore must be in (0, 1], got {explore}")
    n_explore = int(min(budget, max(n, round(explore * budget))))
    chunk = max(int(batch), 256)
    Xs, Ys = [], []
    for s in range(0, n_explore, chunk):
        Xc = space.sample(min(chunk, n_explore - s), rng)
        Yc, ok = run.evaluate(Xc)
        Xs.append(Xc[ok])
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
    d_out = Z1.shape[1]
    capacity = int(max(4 * n, min(max(budget, len(X1)) + 1, pool_bytes / (8 * (2 * d_out + space.d + 2)))))
    pool = Pool(capacity, d_out, space.d, run.metric.code)
    pool.add(Z1, X1, Y1, S)
    run.record(S, force=True)
    swaps = _swaps(S, pool, X, Y, max_swaps=4 * n)
    run.record(S, force=True)

    sigma = float(sigma0)
    tries = np.zeros(3)
    wins = np.zeros(3)
    counts = {"replaced_worst": 0, "replaced_parent": 0, "swaps_initial": swaps, "swaps": 0}
    n_crowd = max(2, n // 16)
    while run.n_evaluations < budget:
        b = int(min(batch, budget - run.n_evaluations))
        rate = (wins + 1) / (tries + 2)
        p = np.maximum(rate / rate.sum(), 0.05)
        src = rng.choice(3, size=b, p=p / p.sum())
        order = np.lexsort((S.sums, S.nn))  # most crowded first (ties: smaller mean distance)
        J = np.where(src == 0, order[rng.integers(0, n_crowd, size=b)], rng.integers(0, n, size=b))
        sig = sigma * np.exp(0.5 * rng.standard_normal(b))
        U = space.perturb(X[J], sig, rng)
        fresh = src == 2
        if fresh.any():
            U[fresh] = space.sample(int(fresh.sum()), rng)
            J[fresh] = -1
        V, ok = run.evaluate(U)
        Z = run.transform(V)
        for t in range(b):
            if not ok[t]:
                continue
            action, slot = S.trial(Z[t], int(J[t]))
            tries[src[t]] += 1
            if action:
                wins[src[t]] += 1
                X[slot], Y[slot] = U[t], V[t]
                pool.member_replaced(S, slot)
                counts["replaced_worst" if action == 1 else "replaced_parent"] += 1
            if src[t] != 2:
                sigma = float(np.clip(sigma * np.exp(1 / 3 if action else -1 / 12), 1e-4, 0.5))
        if ok.any():
            pool.add(Z[ok], U[ok], V[ok], S)
        counts["swaps"] += _swaps(S, pool, X, Y, max_swaps)
        run.record(S)
    run.record(S, force=True)
    info = dict(counts, explore=explore, explore_evaluations=n_explore, final_sigma=sigma,
                source_tries=dict(zip(_SOURCES, tries.astype(int).tolist())),
                source_wins=dict(zip(_SOURCES, wins.astype(int).tolist())), pool_capacity=capacity)
    return X, Y, info
