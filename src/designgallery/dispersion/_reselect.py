"""Re-selection from the pool: the n points farthest apart among every point evaluated,
found as a large independent set of the pool's neighbour graph.

Fig. 4 (Marks et al. 1997) and ``packing`` move one member at a time, so a set whose
members all sit one small shift from a better arrangement stays where it is: n points
along a curve, bunched in some places and spaced in others, get evenly spaced only by
moving all of them together. The points for the better arrangement are usually already in
the pool (every child ever mapped lies near some member). Re-selection looks for it there:

1. the *neighbour graph* at radius ``hi · r0`` (``r0``: the set's current minimum NN
   distance) joins every two pool points closer than that (found with a k-d tree, so for
   outputs of up to 32 values only);
2. for a radius r, an *independent set* of the graph restricted to distances below r is a
   set of pool points pairwise at least r apart; the greedy minimum-degree rule (take the
   point with the fewest neighbours left, drop its neighbours, repeat) finds a large one;
   on a curve it starts at an end and steps about one spacing at a time (98 % of even
   spacing or more in the tests, where fig. 1 reaches 60 %);
3. a search on r in ``[r0, hi · r0]`` (regula falsi on the log of the set's size against
   log r) finds the largest r whose set has at least n points; n of them are kept by fig.
   1's farthest-point rule (any n of them are at least r apart).

It costs ``steps`` passes over the graph's edges, and the graph is large when the outputs
fill many dimensions (each point then has thousands of neighbours within 1.3 r0). So
:func:`reselect` estimates the edges from a sample first; above ``max_edges`` it uses a
random part of the pool small enough if the pool is a chain (its neighbour counts grow
with the radius as along a curve), else, with ``recent``, as many of the pool's latest
rows as a graph of ``recent`` edges at 1.1 r0 holds, with the set's own members, and else
gives up. The latest rows are the children of the
evolved set, spread where the set is; the early ones (the exploration) crowd the middle of
what the mapping reaches, so a random part holds few points where an n-point set can use
them. Measured on the protein's pools at 10,000 evaluations (3 seeds, the set's min NN
after the swaps and fig. 1 afresh → re-selected): the whole pool +2.5 %, +2.6 %, +2.7 %
at 2-3 s; its latest 4,000 rows +2.2 %, +0.9 %, +2.0 % at 0.4 s; a random 70 % of it
nothing, and neither did the pool points within 0.6 r0 of a member. Where the outputs fill many
dimensions, the independent set also gains least (measured at n = 256 on the whole pool of
one 20,000-evaluation run: +24 % on the thin helix, fig. 4's pool; on ``packing``'s pools
+4 % on the pendulum's 12 statistics, at 15 s, and 0 on the islands case).
"""
from __future__ import annotations

import numpy as np
from numba import njit
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from .._numba import REDUCTION
from ._neighbors import _dist, farthest_point

__all__ = ["reselect"]

#: the search on the spacing stops within this relative width
_TOLERANCE = 2e-3
#: outputs up to this many values use a k-d tree for the neighbour graph
_TREE_DIMS = 32
#: when the graph would be too large, a random part of the pool is used if the pool is a
#: chain: a point has at most _CHAIN times as many neighbours within the radius as within
#: _NEAR of it (4 for a curve, 16 for a surface; measured on the pools of 20,000-evaluation
#: runs: the helix 2.4, the particles 47, the pendulum 1,000). A pool that fills more
#: dimensions gains least from re-selection, and its graph grows fastest with the radius
_NEAR, _CHAIN = 0.25, 8.0
#: the largest spacing sought, as a multiple of r0, on the latest rows of a pool that is not
#: a chain (such pools re-selected at 1.00-1.04 r0 from the whole pool, the protein's at
#: 10,000 evaluations, whose graph at 1.1 r0 is about half that at 1.3 r0)
_RECENT_HI = 1.1
#: pool points whose neighbours are counted to estimate the graph's size
_SAMPLE = 64


@njit(**REDUCTION)
def _pair_distances(P, I, J, kind):
    out = np.empty(I.shape[0], np.float32)
    for t in range(I.shape[0]):
        out[t] = _dist(P[I[t]], P[J[t]], kind)
    return out


@njit(**REDUCTION)
def _adjacency(M, I, J, D):
    """Both directions of each pair as compressed rows ``(start, neighbour, distance)``."""
    count = np.zeros(M + 1, np.int64)
    for t in range(I.shape[0]):
        count[I[t] + 1] += 1
        count[J[t] + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    nb = np.empty(2 * I.shape[0], np.int32)  # 8 bytes an edge a direction: graphs of millions of edges
    dd = np.empty(2 * I.shape[0], np.float32)
    for t in range(I.shape[0]):
        a, b = I[t], J[t]
        nb[fill[a]], dd[fill[a]] = b, D[t]
        fill[a] += 1
        nb[fill[b]], dd[fill[b]] = a, D[t]
        fill[b] += 1
    return start, nb, dd


@njit(**REDUCTION)
def _bucket_remove(v, d, head, nxt, prv):
    if prv[v] >= 0:
        nxt[prv[v]] = nxt[v]
    else:
        head[d] = nxt[v]
    if nxt[v] >= 0:
        prv[nxt[v]] = prv[v]


@njit(**REDUCTION)
def _bucket_insert(v, d, head, nxt, prv):
    prv[v], nxt[v] = -1, head[d]
    if head[d] >= 0:
        prv[head[d]] = v
    head[d] = v


@njit(**REDUCTION)
def independent_set(start, nb, dd, radius, order):
    """Greedy minimum-degree independent set of the graph's edges shorter than ``radius``:
    pool indices pairwise at least ``radius`` apart. Points wait in buckets by degree
    (doubly linked, so a degree falls in O(1)); among equal degrees the one linked last in
    ``order``, or whose degree fell last, goes first."""
    M = start.shape[0] - 1
    r32 = np.float32(radius)
    deg = np.zeros(M, np.int64)
    for i in range(M):
        c = 0
        for t in range(start[i], start[i + 1]):
            if dd[t] < r32:
                c += 1
        deg[i] = c
    head = np.full(deg.max() + 1 if M else 1, -1, np.int64)
    nxt = np.empty(M, np.int64)
    prv = np.empty(M, np.int64)
    for v in order:
        _bucket_insert(v, deg[v], head, nxt, prv)
    alive = np.ones(M, np.bool_)
    out = np.empty(M, np.int64)
    k, low, left = 0, 0, M
    while left > 0:
        while head[low] < 0:
            low += 1
        v = head[low]
        _bucket_remove(v, low, head, nxt, prv)
        alive[v] = False
        left -= 1
        out[k] = v
        k += 1
        for t in range(start[v], start[v + 1]):
            u = nb[t]
            if dd[t] >= r32 or not alive[u]:
                continue
            _bucket_remove(u, deg[u], head, nxt, prv)
            alive[u] = False
            left -= 1
            for s in range(start[u], start[u + 1]):
                w = nb[s]
                if dd[s] < r32 and alive[w]:
                    _bucket_remove(w, deg[w], head, nxt, prv)
                    deg[w] -= 1
                    _bucket_insert(w, deg[w], head, nxt, prv)
                    if deg[w] < low:
                        low = deg[w]
    return out[:k]


def _neighbour_counts(P, S, radii, kind):
    """Mean numbers of other points of ``P`` within each of ``radii`` of the points ``S``
    (indices): a brute-force scan (scipy's cdist), which in 12 or 24 dimensions beats a
    k-d tree."""
    metric = "cityblock" if kind == 1 else "euclidean"
    counts = np.zeros(len(radii))
    rows = max(1, int(2e6 // max(len(P), 1)))  # blocks of about 16 MB of distances
    for b in range(0, len(S), rows):
        D = cdist(P[S[b:b + rows]], P, metric)
        counts += [np.count_nonzero(D < r) for r in radii]
    return [float(c - len(S)) / len(S) for c in counts]  # less each point itself


def _latest_part(P, n, radius, kind, rng, max_edges, degree):
    """How many of P's last rows make a graph of about ``max_edges`` at ``radius`` (None
    when under 2 n would). Edges grow as the square of the rows in a part of even density;
    the latest rows are denser or sparser than the pool, so the size is corrected three
    times, each on the neighbour counts of the part it gives."""
    M = len(P)
    for _ in range(3):
        M = int(min(len(P), M * np.sqrt(max_edges / max(M * degree / 2, 1.0))))
        if M < 2 * n:
            return None
        sample = rng.choice(M, size=min(_SAMPLE, M), replace=False)
        degree, = _neighbour_counts(P[len(P) - M:], sample, [radius], kind)
    M = int(min(M, M * np.sqrt(max_edges / max(M * degree / 2, 1.0))))
    return M if M >= 2 * n else None


def reselect(P, n: int, r0: float, kind: int, rng, *, hi: float = 1.3, max_edges: float = 2e6,
             chain_edges: float = 0.0, steps: int = 5, recent: float = 0.0, members=None):
    """The n points of ``P`` farthest apart, by independent sets of its neighbour graph.

    Parameters
    ----------
    P : array (M, d)
        Pool of output vectors as the metric measures them (scaled, premultiplied).
    n : int
        Points wanted.
    r0 : float
        A spacing already reached (the current set's minimum NN distance); the search is
        for spacings in ``[r0, hi · r0]``.
    kind : int
        0 Euclidean, 1 Manhattan.
    rng : numpy.random.Generator
        Ties between points of equal degree.
    max_edges : float
        The most edges the graph at ``hi · r0`` may have (estimated from a sample of 64
        points); beyond it, a random part of the pool, if the pool is a chain.
    chain_edges : float
        The edges of that part (at least ``max_edges``): a chain is worth more, since
        re-selection gains most there.
    steps : int
        The most passes over the graph in the search on the spacing.
    recent : float
        If positive, P's rows are in the order they were evaluated: a graph too large for
        a pool that is not a chain is then made of its latest rows, as many as a graph of
        ``recent`` edges holds, and of ``members``.
    members : array (n, d), optional
        The current set's outputs, joined to the latest rows (those not among them
        already); index ``len(P) + i`` in the result is ``members[i]``.

    Returns
    -------
    (indices into P, spacing) or None
        None when no spacing above ``r0`` holds n points, when the outputs have more
        than 32 values, or when the graph is too large and the pool not a chain. Distances
        in the graph are float32: the spacing is within ~1e-7 of the chosen points' true
        minimum distance, which the caller measures anew.
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    M = len(P)
    if M <= n or not r0 > 0 or P.shape[1] > _TREE_DIMS:
        return None
    radius = hi * r0
    sample = rng.choice(M, size=min(_SAMPLE, M), replace=False)
    small = min(radius, _RECENT_HI * r0)  # the radius on the latest rows (below)
    degree, near, close = _neighbour_counts(P, sample, [radius, _NEAR * radius, small], kind)
    take = np.arange(M)
    if M * degree / 2 > max_edges:  # part of the pool: a random part of a chain, or the latest rows
        if degree <= _CHAIN * near:
            part = min(1.0, np.sqrt(max(chain_edges, max_edges) / (M * degree / 2)))  # degrees fall as its size
            M = max(int(M * part), n + 1)
            take = np.sort(rng.choice(len(P), size=M, replace=False))
            P = P[take]
        elif recent > 0:  # spacings up to 1.1 r0 only: a smaller graph, so more of the latest rows
            radius, degree = small, close
            M = _latest_part(P, n, radius, kind, rng, recent, degree)
            if M is None:
                return None
            take = np.arange(len(P) - M, len(P))
            part = P[take]
            if members is not None:  # the set itself is in the part, once
                Zm = np.asarray(members, np.float64)
                seen = {row.tobytes() for row in part}
                extra = np.array([i for i, z in enumerate(Zm) if z.tobytes() not in seen], np.int64)
                part, take = np.vstack([part, Zm[extra]]), np.concatenate([take, len(P) + extra])
                M = len(take)
            P = part
        else:
            return None
    tree = cKDTree(P)
    pairs = tree.query_pairs(radius, p=1 if kind == 1 else 2, output_type="ndarray")
    # number the points in the tree's leaf order, so that neighbours sit near in memory (the
    # passes over the graph are bound by memory access: 8 passes over 10⁷ edges took 3.9 s
    # so numbered, 4.9 s in the pool's order)
    leaf = tree.indices
    label = np.empty(M, np.int32)
    label[leaf] = np.arange(M, dtype=np.int32)
    I, J = label[pairs[:, 0]], label[pairs[:, 1]]
    del pairs
    P, take = P[leaf], take[leaf]
    D = _pair_distances(P, I, J, kind)
    start, nb, dd = _adjacency(M, I, J, D)
    del I, J, D
    order = rng.permutation(M).astype(np.int64)
    # the spacing whose set holds n points, by regula falsi on log(size) against log(r): the
    # size of the independent set falls as a power of r (its exponent, the dimension)
    lo, up = r0, radius
    at_lo, at_up, best = None, None, None
    for _ in range(steps):
        if at_up is None:
            r = up
        elif at_lo is None:
            r = lo
        else:
            dim = np.log(at_lo / at_up) / np.log(up / lo)
            r = lo * (at_lo / n) ** (1.0 / max(dim, 1e-3))
            r = min(max(r, lo + 0.05 * (up - lo)), up - 0.05 * (up - lo))
        found = independent_set(start, nb, dd, r, order)
        if len(found) >= n:
            lo, at_lo, best = r, len(found), found
            if r == radius or at_up is not None and up / lo < 1 + _TOLERANCE:
                break
        elif r == r0:  # greedy misses even the spacing reached
            break
        else:
            up, at_up = r, max(len(found), 1)
    if best is None:
        return None
    keep, _ = farthest_point(P[best], n, kind, first=0)
    return take[best[keep]], lo
