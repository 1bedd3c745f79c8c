"""``hybrid``: novelty-driven sampling with a self-tuning threshold, and a pool of every
evaluated point from which the n members are kept well spread by swaps and fig. 4's rules.
Not in the paper: it combines its heuristics (fig. 1's farthest-point selection, fig. 4's
accept rules) with novelty search (Lehman & Stanley 2011) and swaps from the pool.

1. **Explore.** Map ``explore`` (default 3 %, at least n) of the budget at uniform random
   inputs; fit the output scaling on them; pick the initial n members by fig. 1's greedy
   farthest-point selection.
2. **Novelty archive.** A valid output joins the archive when its mean distance to its
   ``novelty_k`` (5) nearest archive outputs exceeds a threshold, which starts at ``novelty``
   (1.5) × the mean NN distance of the first n random outputs and is then steered (×/÷ 1.05
   per batch) so the archive grows linearly to ``archive`` (1/6) of the evaluations after
   exploration, at least 2 n and at most ``archive_max`` (4096, which bounds the ``O(m·d)``
   novelty test); ``archive=None`` keeps the threshold fixed, as in pyribs. The archive
   spreads to the edges of what the mapping can produce.
3. **Proposals.** Each proposal is drawn from a source with probabilities ``sources``
   (default ``{"novel": 1.0}``; ``None`` adapts them to each source's success rate, floor
   5 %): *novel* perturbs a uniformly chosen archive member by ``novel_sigma`` (0.1 of each
   range, log-normal spread ×e^{0.5 N(0,1)}); *crowded* perturbs one of the ``max(2, crowd·n)``
   members with the smallest NN distance (``crowd`` = 1/16) by an adaptive step (1/5 success
   rule from ``sigma0`` = 0.1: ×e^{1/3} on acceptance, ×e^{-1/12} on refusal, clamped to
   [1e-4, 0.5]); *uniform* perturbs any member likewise; *random* is a fresh uniform sample.
4. **Members.** Every valid output goes through fig. 4's rules (replace the worst member if
   ``is_better``, else the parent member), then into the pool (every valid evaluated point,
   with its distance to the nearest member) and the archive. After each batch, while it raises
   the minimum NN distance, a member of the closest pair is swapped for the pool point
   farthest from the other members (only when that distance exceeds the pair's). At the
   fractions ``restarts`` of the budget (0.5) and at the end (``polish``), a fresh
   farthest-point selection from the whole pool, polished by swaps, replaces the set if it
   is better.

Invariant: every rule only admits a point whose NN distance beats the member it evicts, and
a restart is adopted only when better, so the minimum NN distance never decreases after
step 1.

The defaults are the best of those measured at n = 64 and 3,000 evaluations
(``benchmarks/dispersion.py``); the measurements are in ``docs/dispersion-tuning.md``.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from ._evolution import in_flight_batches, ramped
from ._neighbors import REPLACED, NeighborSet, Pool, farthest_point, novelty_add, restart_from_pool, swap_refine

__all__ = ["hybrid"]

_SOURCES = ("crowded", "uniform", "random", "novel")
CROWDED, UNIFORM, RANDOM, NOVEL = range(4)


_DEFAULT_SOURCES = {"novel": 1.0}


def hybrid(space, run, *, n: int, budget: int, batch: int, rng, explore: float = 0.03,
           sigma0: float = 0.1, max_swaps: int = 8, crowd: float = 1 / 16, polish: bool = True,
           sampler: str = "random", novel_sigma: float = 0.1, novelty: float = 1.5, novelty_k: int = 5,
           archive: float | None = 1 / 6, archive_max: int = 4096,
           sources="default", restarts=(0.5,), pool_bytes: float = 2.5e8, inflight: int | None = None):
    """Run the hybrid method with ``budget`` evaluations in all; returns ``(inputs, outputs, info)``.

    ``inflight``: evaluations kept in flight, as in :func:`.evolution.evolution` (proposed
    from the state as it stands, ramped up, applied in order)."""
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
    X1, Y1 = run.explore(space, X0, n, rng, chunk=chunk, inflight=inflight)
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
    goal = int(min(archive_max, max(2 * n, (archive or 1 / 6) * (budget - n_explore))))
    cap_a = int(min(capacity, max(4 * n, 2 * goal)))
    A = np.empty((cap_a, d_out))
    AX = np.empty((cap_a, space.d))
    thr = float(novelty) * float(NeighborSet(Z1[:n], run.metric.code).mean_nn())
    acc = np.zeros(len(Z1), np.bool_)
    m_a = novelty_add(A, 0, Z1, int(novelty_k), thr, run.metric.code, acc)
    AX[:m_a] = X1[acc]
    m_a0 = m_a
    run.record(S, force=True)
    swaps = swap_refine(S, pool, X, Y, max_swaps=4 * n)
    run.record(S, force=True)

    sigma = float(sigma0)
    tries = np.zeros(len(_SOURCES))
    wins = np.zeros(len(_SOURCES))
    counts = {"replaced_worst": 0, "replaced_parent": 0, "swaps_initial": swaps, "swaps": 0}
    n_crowd = int(min(n, max(2, round(crowd * n))))
    restart_at = sorted(float(f) for f in (restarts or ()))
    counts["restarts_adopted"] = 0
    depth = in_flight_batches(inflight, batch)
    pending = deque()
    while run.n_submitted < budget or pending:
        while run.n_submitted < budget and len(pending) < depth and (
                not pending or ramped(len(pending) + 1, batch, run.n_submitted - n_explore)):  # propose
            if restart_at and run.n_evaluations >= restart_at[0] * budget:
                restart_at.pop(0)
                S, X, Y, adopted = restart_from_pool(S, pool, X, Y, n)
                counts["restarts_adopted"] += int(adopted)
            b = int(min(batch, budget - run.n_submitted))
            if sources is None:
                rate = (wins + 1) / (tries + 2)
                p = np.maximum(rate / rate.sum(), 0.05)
            else:
                p = np.array([float(sources.get(k, 0.0)) for k in _SOURCES])
                p = p / p.sum()
            src = rng.choice(len(_SOURCES), size=b, p=p / p.sum())
            order = S.by_crowding()
            J = np.where(src == CROWDED, order[rng.integers(0, n_crowd, size=b)], rng.integers(0, n, size=b))
            spread = np.exp(0.5 * rng.standard_normal(b))
            sig = np.where(src == NOVEL, novel_sigma, sigma) * spread
            parents = X[J]
            novel = src == NOVEL
            if novel.any():  # parents: members of the novelty archive
                parents[novel] = AX[rng.integers(0, m_a, size=int(novel.sum()))]
            U = space.perturb(parents, sig, rng)
            fresh = src == RANDOM
            if fresh.any():
                U[fresh] = space.sample(int(fresh.sum()), rng)
            J[fresh | novel] = -1  # no parent member: only the worst-member rule applies
            pending.append((src, J, U, run.submit(U)))
        src, J, U, ticket = pending.popleft()  # apply the oldest batch in flight
        b = len(U)
        V, ok = run.collect(ticket)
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
                counts[REPLACED[action]] += 1
            if src[t] in (CROWDED, UNIFORM):
                sigma = float(np.clip(sigma * np.exp(1 / 3 if action else -1 / 12), 1e-4, 0.5))
        if ok.any():
            pool.add(Z[ok], U[ok], V[ok], S, tag=src[ok])
            acc = np.zeros(int(ok.sum()), np.bool_)
            m_new = novelty_add(A, m_a, np.ascontiguousarray(Z[ok]), int(novelty_k), thr, run.metric.code, acc)
            AX[m_a:m_new] = U[ok][acc]
            m_a = m_new
        if archive is not None:  # steer the threshold so the archive reaches `goal` at the end
            frac = (run.n_evaluations - n_explore) / max(budget - n_explore, 1)
            target = m_a0 + (goal - m_a0) * frac
            if m_a > 1.1 * target + 1:
                thr *= 1.05
            elif m_a < 0.9 * target:
                thr /= 1.05
        counts["swaps"] += swap_refine(S, pool, X, Y, max_swaps, wins)
        run.record(S)
    if polish:  # costs no evaluations: restart from the whole pool, keep the better set
        counts["swaps_final"] = swap_refine(S, pool, X, Y, max_swaps=4 * n)
        S, X, Y, adopted = restart_from_pool(S, pool, X, Y, n)
        counts["restarts_adopted"] += int(adopted)
    run.record(S, force=True)
    info = dict(counts, explore=explore, explore_evaluations=n_explore, final_sigma=sigma,
                source_tries=dict(zip(_SOURCES, tries.astype(int).tolist())),
                source_wins=dict(zip(_SOURCES, wins.astype(int).tolist())), pool_capacity=capacity,
                archive_size=int(m_a), novelty_threshold=thr)
    if depth > 1:
        info["inflight"] = depth * batch
    return X, Y, info
