"""The peers the dispersion benchmarks measure the product against, each written as a
competent person would write it with the libraries at hand.

- pyribs novelty search: a ``ProximityArchive`` (k = 10 nearest archive members) fed by a
  ``GaussianEmitter`` (σ = 0.1 of each range, batches of 8), its archive reduced to n by
  farthest-point selection;
- large-pool farthest-point selection: the whole budget as one scrambled Sobol pool, greedy
  farthest-point selection, then exchange refinement (swap a member of the closest pair for
  the pool point farthest from the other members while that raises the minimum).

The product's own fig. 1 and fig. 4 (``selection``, ``evolution``) are the other peers;
they are run through :func:`designgallery.disperse`.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.distance import cdist

from designgallery.dispersion import farthest_point


def transformed(Y, metric, scaling):
    """Outputs as the metric measures them (scaled, weight-premultiplied)."""
    return np.ascontiguousarray(metric.premultiply(scaling.transform(Y) if scaling is not None else Y))


def nn_stats(Z, metric):
    """(min, mean) nearest-neighbour distance of the rows of Z (already transformed)."""
    D = cdist(Z, Z, "cityblock" if metric.code == 1 else "euclidean")
    np.fill_diagonal(D, np.inf)
    nn = D.min(axis=1)
    return float(nn.min()), float(nn.mean())


def ribs_novelty(space, mapping, metric, scaling, *, n, budget, seed, threshold, batch=8, sigma=0.1):
    """pyribs novelty search with ``budget`` evaluations; ``threshold`` is a fraction of the
    initial random set's mean NN distance. Returns the chosen (n, d_out) transformed outputs."""
    from ribs.archives import ProximityArchive
    from ribs.emitters import GaussianEmitter
    from ribs.schedulers import Scheduler

    rng = np.random.default_rng(seed)
    U0 = rng.random((n, space.d))
    Y0 = mapping(space.from_unit(U0))
    ok0 = np.all(np.isfinite(Y0), axis=1)
    Z0 = transformed(Y0[ok0], metric, scaling)
    thr = threshold * nn_stats(Z0, metric)[1]
    archive = ProximityArchive(solution_dim=space.d, measure_dim=Z0.shape[1], k_neighbors=10,
                               novelty_threshold=thr, seed=seed)
    archive.add(U0[ok0], None, Z0)
    emitter = GaussianEmitter(archive, sigma=sigma, x0=U0[np.argmax(ok0)], bounds=[(0.0, 1.0)] * space.d,
                              batch_size=batch, seed=seed + 1)
    sched = Scheduler(archive, [emitter])
    evals, seen = n, [Z0]
    while evals < budget:
        U = np.clip(sched.ask(), 0.0, 1.0)[: budget - evals]
        Y = mapping(space.from_unit(U))
        evals += len(U)
        ok = np.all(np.isfinite(Y), axis=1)
        Zm = np.repeat(Z0[:1], len(U), axis=0)  # an invalid output: novelty 0, never archived
        if ok.any():
            Zm[ok] = transformed(Y[ok], metric, scaling)
            seen.append(Zm[ok])
        if len(Zm) < batch:  # the budget's last partial batch: pad with copies (never archived)
            Zm = np.vstack([Zm, np.repeat(Z0[:1], batch - len(Zm), axis=0)])
        sched.tell(None, Zm)
    Za = np.ascontiguousarray(archive.data("measures"))
    if len(Za) < n:  # archive smaller than n: choose among every evaluated point
        Za = np.vstack(seen)
    chosen, _ = farthest_point(Za, n, metric.code)
    return Za[chosen]


def pool_farthest_point(space, mapping, metric, scaling, *, n, budget, seed, max_swaps=None):
    """Farthest-point selection from a Sobol pool of ``budget`` inputs, then exchange
    refinement of the closest pair. Returns the chosen (n, d_out) transformed outputs."""
    from scipy.stats import qmc
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        U = qmc.Sobol(space.d, scramble=True, seed=seed).random(budget)
    Zs = []
    for s in range(0, budget, 4096):
        Y = mapping(space.from_unit(U[s:s + 4096]))
        ok = np.all(np.isfinite(Y), axis=1)
        if ok.any():
            Zs.append(transformed(Y[ok], metric, scaling))
    P = np.vstack(Zs)
    chosen = list(farthest_point(P, n, metric.code)[0])
    kind = "cityblock" if metric.code == 1 else "euclidean"
    M = cdist(P, P[chosen], kind)  # pool × members
    M[chosen, np.arange(n)] = 0.0
    for _ in range(max_swaps or 4 * n):
        S = M[chosen]  # members × members
        np.fill_diagonal(S, np.inf)
        i, j = np.unravel_index(np.argmin(S), S.shape)
        gap = S[i, j]
        best = None
        for c in (i, j):
            rest = np.delete(M, c, axis=1).min(axis=1)
            rest[chosen] = -1.0
            p = int(np.argmax(rest))
            if rest[p] > gap and (best is None or rest[p] > best[2]):
                best = (c, p, rest[p])
        if best is None:
            break
        c, p, _ = best
        chosen[c] = p
        M[:, c] = cdist(P, P[p:p + 1], kind)[:, 0]
    return P[chosen]
