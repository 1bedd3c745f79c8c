"""``hybrid``: novelty-driven sampling, fig. 4's rules on the crowded members, and a pool of
every evaluated point from which members are swapped in. Not in the paper: it combines both
of its heuristics (fig. 1's farthest-point selection, fig. 4's accept rules) with novelty
search (Lehman & Stanley 2011) and the pool swaps of FIELD-NOTES' "ideas that measured better".

1. **Explore.** Spend a fraction ``explore`` (default 10 %, at least n) of the evaluation
   budget on uniform random inputs; fit the output scaling on them; pick the initial n by
   fig. 1's greedy farthest-point selection.
2. **Pool.** Keep every valid evaluated point with its distance to the nearest current member.
   After each batch, while it raises the minimum NN distance, swap a member of the closest pair
   for the pool point farthest from the other members (accepted only if that distance exceeds
   the pair's, so the minimum never decreases).
3. **Novelty archive.** Every valid output whose mean distance to its ``novelty_k`` (10)
   nearest archive outputs exceeds ``novelty`` (2.0) × the mean NN distance of the first n
   random outputs joins an archive (at most 16 n). The archive spreads to the edges of what
   the mapping can produce; the members can't (they stay n).
4. **Proposals.** Each proposal is drawn from a source with fixed probabilities ``sources``
   (default ``{"novel": 0.7, "crowded": 0.3}``; ``None`` adapts them to each source's success
   rate, floor 5 %): *novel* perturbs a uniformly chosen archive member by ``novel_sigma``
   (0.1 of each range); *crowded* perturbs one of the ``max(2, crowd·n)`` members with the
   smallest NN distance (``crowd`` = 1/16) by an adaptive step; *uniform* perturbs any member;
   *random* is a fresh uniform sample. Every valid output goes through fig. 4's rules (replace
   the worst member if ``is_better``, else the parent member), then into the pool and archive.
5. **Adaptive step** (members' perturbations): the 1/5 success rule (×e^{1/3} on an accepted
   perturbation, ×e^{-1/12} on a refused one, clamped to [1e-4, 0.5]), starting at ``sigma0``
   (0.1), with a log-normal spread (×e^{0.5 N(0,1)}) per proposal.

With ``polish=True`` the swaps are run to a local optimum once more at the end (no evaluations).

Defaults were measured on the benchmark's two cases (``benchmarks/dispersion.py``, n = 64,
3,000 evaluations, 3 seeds). Without the novelty source (random exploration 25–65 % of the
budget, then adaptive perturbation of members) the method beat fig. 4 by 11 % (pendulum) and
28 % (blobs) but lost to a tuned pyribs novelty search; sampling mostly around a novelty
archive, with a 10 % random start and 30 % crowded-member refinement, beat both. The novelty
threshold 2.0 was best of {1.5, 2.0}; 70/30 was best of {70/30, 80/20, 90/10, 100/0} on the
pendulum (80/20 and 90/10 did better on blobs).

Every rule only admits a point whose NN distance beats the member it evicts, so, as in fig. 4,
the minimum NN distance never decreases after step 1.
"""
from __future__ import annotations

import numpy as np

from .neighbors import NeighborSet, Pool, farthest_point, novelty_add

__all__ = ["hybrid"]

_SOURCES = ("crowded", "uniform", "random", "novel")
CROWDED, UNIFORM, RANDOM, NOVEL = range(4)


def _swaps(S: NeighborSet, pool: Pool, X, Y, max_swaps: int, wins=None) -> int:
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
        if wins is not None:
            wins[pool.tag[p]] += 1
        S.replace(c, pool.P[p].copy())
        X[c], Y[c] = pool.X[p], pool.Y[p]
        pool.member_replaced(S, c)
        done += 1
    return done


_DEFAULT_SOURCES = {"novel": 0.7, "crowded": 0.3}


def hybrid(space, run, *, n: int, budget: int, batch: int, rng, explore: float = 0.1,
           sigma0: float = 0.1, max_swaps: int = 8, crowd: float = 1 / 16, polish: bool = True,
           sampler: str = "random", novel_sigma: float = 0.1, novelty: float = 2.0, novelty_k: int = 10,
           sources="default", pool_bytes: float = 2.5e8):
    """Run the hybrid method with ``budget`` evaluations in all; returns ``(inputs, outputs, info)``."""
    if not 0 < explore <= 1:
        raise ValueError(f"explore must be in (0, 1], got {explore}")
    if isinstance(sources, str) and sources == "default":
        sources = _DEFAULT_SOURCES
    if sources is not None:
        bad = set(sources) - set(_SOURCES)
        if bad or not sources or any(float(v) < 0 for v in sources.values()) or sum(sources.values()) <= 0:
            raise ValueError(f"sources must map some of {', '.join(_SOURCES)} to non-negative weights, "
                             f"got {sources!r}")
    n_explore = int(min(budget, max(n, round(explore * budget))))
    chunk = max(int(batch), 256)
    if sampler == "sobol":
        import warnings
        from scipy.stats import qmc
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            U = qmc.Sobol(space.d, scramble=True, seed=rng).random(n_explore)
        X0 = space.from_unit(U)
    elif sampler == "random":
        X0 = space.sample(n_explore, rng)
    else:
        raise ValueError(f"unknown sampler {sampler!r}; expected 'random' or 'sobol'")
    Xs, Ys = [], []
    for s in range(0, n_explore, chunk):
        Xc = X0[s:s + chunk]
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
    pool.add(Z1, X1, Y1, S, tag=RANDOM)
    # a novelty archive over everything evaluated: its members are the parents of the "novel"
    # source (threshold: `novelty` x the mean NN distance of the first n random outputs)
    cap_a = int(max(4 * n, min(capacity, 16 * n)))
    A = np.empty((cap_a, d_out))
    AX = np.empty((cap_a, space.d))
    thr = float(novelty) * float(NeighborSet(Z1[:n], run.metric.code).mean_nn())
    acc = np.zeros(len(Z1), np.bool_)
    m_a = novelty_add(A, 0, Z1, int(novelty_k), thr, run.metric.code, acc)
    AX[:m_a] = X1[acc]
    run.record(S, force=True)
    swaps = _swaps(S, pool, X, Y, max_swaps=4 * n)
    run.record(S, force=True)

    sigma = float(sigma0)
    tries = np.zeros(len(_SOURCES))
    wins = np.zeros(len(_SOURCES))
    counts = {"replaced_worst": 0, "replaced_parent": 0, "swaps_initial": swaps, "swaps": 0}
    n_crowd = int(min(n, max(2, round(crowd * n))))
    while run.n_evaluations < budget:
        b = int(min(batch, budget - run.n_evaluations))
        if sources is None:
            rate = (wins + 1) / (tries + 2)
            p = np.maximum(rate / rate.sum(), 0.05)
        else:
            p = np.array([float(sources.get(k, 0.0)) for k in _SOURCES])
            p = p / p.sum()
        src = rng.choice(len(_SOURCES), size=b, p=p / p.sum())
        order = np.lexsort((S.sums, S.nn))  # most crowded first (ties: smaller mean distance)
        J = np.where(src == CROWDED, order[rng.integers(0, n_crowd, size=b)], rng.integers(0, n, size=b))
        spread = np.exp(0.5 * rng.standard_normal(b))
        sig = np.where(src == NOVEL, novel_sigma, sigma) * spread
        parents = X[J]
        gap = src == NOVEL
        if gap.any():  # parents: members of the novelty archive
            parents[gap] = AX[rng.integers(0, m_a, size=int(gap.sum()))]
        U = space.perturb(parents, sig, rng)
        fresh = src == RANDOM
        if fresh.any():
            U[fresh] = space.sample(int(fresh.sum()), rng)
        J[fresh | gap] = -1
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
            if src[t] in (CROWDED, UNIFORM):
                sigma = float(np.clip(sigma * np.exp(1 / 3 if action else -1 / 12), 1e-4, 0.5))
        if ok.any():
            pool.add(Z[ok], U[ok], V[ok], S, tag=src[ok])
            acc = np.zeros(int(ok.sum()), np.bool_)
            m_new = novelty_add(A, m_a, np.ascontiguousarray(Z[ok]), int(novelty_k), thr, run.metric.code, acc)
            AX[m_a:m_new] = U[ok][acc]
            m_a = m_new
        counts["swaps"] += _swaps(S, pool, X, Y, max_swaps, wins)
        run.record(S)
    if polish:  # swaps cost no evaluations: run them to a local optimum at the end
        counts["swaps_final"] = _swaps(S, pool, X, Y, max_swaps=4 * n)
    run.record(S, force=True)
    info = dict(counts, explore=explore, explore_evaluations=n_explore, final_sigma=sigma,
                source_tries=dict(zip(_SOURCES, tries.astype(int).tolist())),
                source_wins=dict(zip(_SOURCES, wins.astype(int).tolist())), pool_capacity=capacity,
                archive_size=int(m_a), novelty_threshold=thr)
    return X, Y, info
