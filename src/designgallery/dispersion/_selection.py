"""The selection-based dispersion heuristic of Marks et al. (1997), fig. 1.

::

    SELECTION_DISPERSE(L, n, c)
      L = L \\ find_dims(c, L)          # generalised: drop outputs where reject(outputs) is true
      I = {}
      repeat n times:
        add to I the q in L whose distance to its closest match in I is largest

The candidates ``L`` are ``samples`` random input vectors (or a given ``candidates`` pool),
mapped in batches; invalid outputs are dropped with the rejected ones. The greedy step keeps
one array with every candidate's distance to its closest selected vector and updates it
with one distance row per pick (``O(|L|·d)``), so the whole selection is ``O(n·|L|·d)``.

Seed: fig. 1 as printed starts with every score ∞, so its first pick is simply the first
candidate in ``L``; we do the same (the first valid, non-rejected candidate in order), which
keeps the result a plain function of the candidate order.
"""
from __future__ import annotations

import numpy as np

from ._neighbors import NeighborSet, farthest_point

__all__ = ["selection"]


def selection(space, run, *, n: int, samples: int | None, candidates, batch: int, rng,
              inflight: int | None = None):
    """Run fig. 1; returns ``(inputs, outputs, info)``. ``inflight`` evaluations are mapped
    at once (the candidates are known up front, so this changes nothing but the time)."""
    if candidates is not None:
        L = np.asarray(candidates, float)
        if L.ndim != 2 or L.shape[1] != space.d:
            raise ValueError(f"candidates must be (N, {space.d}) input vectors, got shape {L.shape}")
    else:
        L = space.sample(int(samples), rng)
    chunk = max(int(batch), 256)
    parts = run.map_chunks(L, chunk, inflight)
    Y = np.vstack([Y for Y, _ in parts])
    ok = np.concatenate([ok for _, ok in parts])
    keep = np.flatnonzero(ok)
    if keep.size < n:
        raise ValueError(f"{run.first_error or 'the mapping gave invalid outputs'}: selection needs at least "
                         f"n = {n} valid candidates, but only {keep.size} of {len(L)} were valid and not rejected")
    Lv, Yv = L[keep], Y[keep]
    run.fit_scaling(Yv)
    Z = run.transform(Yv)
    chosen, score = farthest_point(Z, n, run.metric.code, first=0)
    if n >= 2:
        # trace: the first n valid candidates (= a random set) and the final selection
        run.record(NeighborSet(Z[:n], run.metric.code), force=True, at=int(keep[n - 1]) + 1)
        run.record(NeighborSet(Z[chosen], run.metric.code), force=True)
    info = {"candidates": int(len(L)), "valid_candidates": int(keep.size),
            "last_pick_score": float(score[-1]) if n > 1 else None}
    return Lv[chosen], Yv[chosen], info
