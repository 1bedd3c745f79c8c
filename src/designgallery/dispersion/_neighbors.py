"""Incremental nearest-neighbour bookkeeping shared by the dispersion heuristics.

:class:`NeighborSet` holds ``n`` output vectors ``Z (n, d)`` (already scaled and
weight-premultiplied, so the plain L1/L2 distance is the metric) and maintains, for every
member ``i``:

- ``nn[i]``: the distance to its nearest other member, and ``nn_idx[i]`` that member;
- ``sums[i]``: the sum of its distances to all other members (the tie-breaker of the paper's
  ``worst_index`` and ``is_better``, Marks et al. 1997, fig. 4);

plus the full distance matrix ``D (n, n)``. Replacing one member ``k`` by a new vector costs
one distance row (``O(n·d)``), an ``O(n)`` update of ``sums`` and of the ``nn`` of members
whose new distance to ``k`` is smaller, and an ``O(n)`` rescan of ``D``'s row only for the few
members whose nearest neighbour *was* ``k`` and moved away — instead of the ``O(n²·d)`` of
recomputing everything.

:func:`trial` runs one whole step of fig. 4's accept rules in a single compiled call.
:func:`farthest_point` is fig. 1's greedy selection with an incremental min-distance array.
:class:`Pool` keeps every valid evaluated point with its distance to the nearest member, for
the swaps of ``hybrid`` and ``packing`` (:func:`swap_refine`, :func:`restart_from_pool`).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .._numba import REDUCTION

__all__ = ["NeighborSet", "farthest_point", "Pool", "distance_row", "distance_matrix", "trial",
           "brute_force", "novelty_add", "swap_refine", "restart_from_pool"]


@njit(**REDUCTION)
def _dist(a, b, kind):
    s = 0.0
    if kind == 0:
        for t in range(a.shape[0]):
            x = a[t] - b[t]
            s += x * x
        return np.sqrt(s)
    for t in range(a.shape[0]):
        s += abs(a[t] - b[t])
    return s


@njit(**REDUCTION)
def distance_row(Z, v, kind):
    """Distances ``(n,)`` from each row of ``Z (n, d)`` to ``v (d,)``."""
    n, d = Z.shape
    r = np.empty(n)
    if kind == 0:
        for i in range(n):
            s = 0.0
            for t in range(d):
                x = Z[i, t] - v[t]
                s += x * x
            r[i] = np.sqrt(s)
    else:
        for i in range(n):
            s = 0.0
            for t in range(d):
                s += abs(Z[i, t] - v[t])
            r[i] = s
    return r


@njit(cache=True)
def distance_matrix(Z, kind):
    """The full symmetric distance matrix ``(n, n)`` of the rows of ``Z``."""
    n = Z.shape[0]
    D = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            x = _dist(Z[i], Z[j], kind)
            D[i, j] = x
            D[j, i] = x
    return D


@njit(cache=True)
def _init_stats(D, nn, nn_idx, sums):
    n = D.shape[0]
    for i in range(n):
        best, bj, s = np.inf, -1, 0.0
        for j in range(n):
            if j != i:
                x = D[i, j]
                s += x
                if x < best:
                    best, bj = x, j
        nn[i], nn_idx[i], sums[i] = best, bj, s


@njit(cache=True)
def _worst(nn, sums):
    """Index with the minimum nearest-neighbour distance; ties: the smaller sum of distances."""
    k = 0
    for i in range(1, nn.shape[0]):
        if nn[i] < nn[k] or (nn[i] == nn[k] and sums[i] < sums[k]):
            k = i
    return k


@njit(cache=True)
def _is_better(r, k, nn, sums):
    """Paper's is_better(v, O[k], O): v's nearest neighbour in O \\ {O[k]} is further than O[k]'s
    nearest neighbour in O; ties broken by the mean distance to the same sets."""
    n = r.shape[0]
    a, s = np.inf, 0.0
    for i in range(n):
        if i != k:
            s += r[i]
            if r[i] < a:
                a = r[i]
    if a > nn[k]:
        return True
    if a == nn[k]:
        return s > sums[k]  # both means are over the same n-1 vectors
    return False


@njit(cache=True)
def _replace(Z, D, nn, nn_idx, sums, k, v, r):
    """Replace member k by vector v whose distances to the current members are r (r[k] ignored)."""
    n = Z.shape[0]
    Z[k, :] = v
    best, bj, s = np.inf, -1, 0.0
    for i in range(n):
        if i == k:
            continue
        new = r[i]
        old = D[i, k]
        D[i, k] = new
        D[k, i] = new
        sums[i] += new - old
        s += new
        if new < best:
            best, bj = new, i
        if nn_idx[i] == k:
            if new <= nn[i]:
                nn[i] = new
            else:  # its nearest neighbour moved away: rescan its row
                b2, j2 = np.inf, -1
                for j in range(n):
                    if j != i and D[i, j] < b2:
                        b2, j2 = D[i, j], j
                nn[i], nn_idx[i] = b2, j2
        elif new < nn[i]:
            nn[i], nn_idx[i] = new, k
    D[k, k] = 0.0
    nn[k], nn_idx[k], sums[k] = best, bj, s


@njit(cache=True)
def trial(Z, D, nn, nn_idx, sums, v, j, kind, nearest=False):
    """One step of fig. 4 after ``map(u, v)``: returns ``(action, slot)``.

    ``k = worst_index(O)``; if ``is_better(v, O[k], O)`` replace ``k`` (action 1); else if
    ``j >= 0`` and ``is_better(v, O[j], O)`` replace the parent ``j`` (action 2); else 0.

    With ``nearest`` (``packing``'s rule, not the paper's), a third chance: the member ``m``
    nearest to ``v``, when it is neither, is replaced if ``is_better(v, O[m], O)`` (action
    3). In a set packed tight a child mostly lands beside some member other than its
    parent; taking that member's place moves it in one trial where fig. 4 needs the member
    itself to be drawn as parent. Like the other two, it admits ``v`` only when ``v``'s NN
    distance beats that of the member it evicts, so the minimum NN distance never drops.
    """
    r = distance_row(Z, v, kind)
    k = _worst(nn, sums)
    if _is_better(r, k, nn, sums):
        _replace(Z, D, nn, nn_idx, sums, k, v, r)
        return 1, k
    if j >= 0 and j != k and _is_better(r, j, nn, sums):
        _replace(Z, D, nn, nn_idx, sums, j, v, r)
        return 2, j
    if nearest:
        m = np.argmin(r)
        if m != k and m != j and _is_better(r, m, nn, sums):
            _replace(Z, D, nn, nn_idx, sums, m, v, r)
            return 3, m
    return 0, -1


#: the count in a run's info that each kept trial's action (:func:`trial`) adds to
REPLACED = {1: "replaced_worst", 2: "replaced_parent", 3: "replaced_nearest"}


class NeighborSet:
    """A set of ``n`` output vectors with incrementally maintained nearest-neighbour data.

    Parameters
    ----------
    Z : array (n, d)
        Output vectors, already scaled/premultiplied (copied).
    kind : int
        0 Euclidean, 1 Manhattan (``Metric.code``).
    """

    def __init__(self, Z, kind: int):
        Z = np.ascontiguousarray(Z, dtype=np.float64)
        if Z.ndim != 2 or Z.shape[0] < 2:
            raise ValueError(f"a neighbour set needs at least 2 vectors (n, d), got shape {Z.shape}")
        self.kind = int(kind)
        self.Z = Z.copy()
        self.D = distance_matrix(self.Z, self.kind)
        n = Z.shape[0]
        self.nn = np.empty(n)
        self.nn_idx = np.empty(n, np.int64)
        self.sums = np.empty(n)
        _init_stats(self.D, self.nn, self.nn_idx, self.sums)

    @property
    def n(self) -> int:
        return self.Z.shape[0]

    def distances_to(self, v) -> np.ndarray:
        return distance_row(self.Z, np.ascontiguousarray(v, dtype=np.float64), self.kind)

    def worst_index(self) -> int:
        return int(_worst(self.nn, self.sums))

    def is_better(self, r, k: int) -> bool:
        return bool(_is_better(np.asarray(r, float), int(k), self.nn, self.sums))

    def replace(self, k: int, v, r=None) -> None:
        v = np.ascontiguousarray(v, dtype=np.float64)
        if r is None:
            r = self.distances_to(v)
        _replace(self.Z, self.D, self.nn, self.nn_idx, self.sums, int(k), v, np.asarray(r, float))

    def trial(self, v, j: int = -1, nearest: bool = False) -> tuple[int, int]:
        """Fig. 4's accept rules for a new vector ``v`` perturbed from member ``j`` (with
        ``nearest``, also ``packing``'s: see :func:`trial`)."""
        a, s = trial(self.Z, self.D, self.nn, self.nn_idx, self.sums,
                     np.ascontiguousarray(v, dtype=np.float64), int(j), self.kind, bool(nearest))
        return int(a), int(s)

    def min_nn(self) -> float:
        return float(self.nn.min())

    def by_crowding(self) -> np.ndarray:
        """Member indices, most crowded first: smallest NN distance, ties by smaller mean
        distance (the order of fig. 4's worst member)."""
        return np.lexsort((self.sums, self.nn))

    def mean_nn(self) -> float:
        return float(self.nn.mean())


def brute_force(Z, kind: int):
    """Reference: ``(nn, nn_idx, sums)`` recomputed from scratch (``O(n²·d)``)."""
    D = distance_matrix(np.ascontiguousarray(Z, dtype=np.float64), int(kind))
    n = D.shape[0]
    nn, nn_idx, sums = np.empty(n), np.empty(n, np.int64), np.empty(n)
    _init_stats(D, nn, nn_idx, sums)
    return nn, nn_idx, sums


# ----------------------------------------------------------------------------------------
# fig. 1: greedy farthest-point selection
# ----------------------------------------------------------------------------------------
@njit(cache=True)
def _farthest_point(Z, n, first, kind):
    N = Z.shape[0]
    mind = np.full(N, np.inf)
    chosen = np.empty(n, np.int64)
    score = np.empty(n)
    p = first
    score[0] = np.inf
    for m in range(n):
        if m > 0:
            p, best = -1, -np.inf
            for q in range(N):
                if mind[q] > best:  # strict: the first maximum wins, as in fig. 1
                    best, p = mind[q], q
            score[m] = best
        chosen[m] = p
        zp = Z[p]
        for q in range(N):
            if mind[q] >= 0.0:
                x = _dist(Z[q], zp, kind)
                if x < mind[q]:
                    mind[q] = x
        mind[p] = -1.0  # never chosen twice
    return chosen, score


def farthest_point(Z, n: int, kind: int, first: int = 0):
    """Fig. 1's greedy selection: indices ``(n,)`` into ``Z (N, d)`` and each pick's score.

    Starts from ``first`` (fig. 1 as printed picks the first candidate, since every score is
    ∞ while the selected set is empty); then repeatedly adds the candidate whose distance to
    its closest already-selected vector is largest (ties: the lowest index), keeping that
    min-distance for every candidate in one array updated in ``O(N·d)`` per pick.
    """
    Z = np.ascontiguousarray(Z, dtype=np.float64)
    if not 1 <= n <= Z.shape[0]:
        raise ValueError(f"cannot select {n} of {Z.shape[0]} candidates")
    return _farthest_point(Z, int(n), int(first), int(kind))


# ----------------------------------------------------------------------------------------
# the hybrid method's pool of evaluated points
# ----------------------------------------------------------------------------------------
#: outputs of up to this many values find their nearest member through the members'
#: transpose (:func:`_nearest`); longer rows vectorise well enough on their own
_TRANSPOSED_DIMS = 64


@njit(**REDUCTION)
def _nearest(z, Zs, ZsT, kind, acc):
    """``(distance, index)`` of the member of ``Zs (n, d)`` nearest ``z``, exactly as a scan
    with :func:`_dist` finds it (the first of equals). With ``ZsT (d, n)``: sums over all
    members at once, coordinate by coordinate, a loop the compiler vectorises (20 × the
    scan's speed at 12 values and n = 256), then :func:`_dist` on the members whose sum is
    within 1e-9 of the least (the two sums differ by ~d·1e-16 relative, so the scan's choice
    is among them)."""
    n = Zs.shape[0]
    best, bj = np.inf, -1
    if ZsT.shape[1] != n:  # no transpose: the plain scan
        for i in range(n):
            x = _dist(z, Zs[i], kind)
            if x < best:
                best, bj = x, i
        return best, bj
    for i in range(n):
        acc[i] = 0.0
    for t in range(ZsT.shape[0]):
        v = z[t]
        row = ZsT[t]
        if kind == 0:
            for i in range(n):
                x = v - row[i]
                acc[i] += x * x
        else:
            for i in range(n):
                acc[i] += abs(v - row[i])
    lim = acc.min() * (1.0 + 1e-9)
    for i in range(n):
        if acc[i] <= lim:
            x = _dist(z, Zs[i], kind)
            if x < best:
                best, bj = x, i
    return best, bj


#: what :func:`_nearest` takes for no transpose (its plain scan)
_NO_TRANSPOSE = np.empty((0, 0))


def _transposed(Zs):
    """The members' transpose for :func:`_nearest`, or none for long rows."""
    if Zs.shape[1] > _TRANSPOSED_DIMS:
        return _NO_TRANSPOSE
    return np.ascontiguousarray(Zs.T)


@njit(cache=True)
def _pool_add_many(P, pnn, pidx, m, Znew, Zs, ZsT, kind):
    acc = np.empty(Zs.shape[0])
    for t in range(Znew.shape[0]):
        P[m + t, :] = Znew[t]
        pnn[m + t], pidx[m + t] = _nearest(Znew[t], Zs, ZsT, kind, acc)


@njit(cache=True)
def _pool_member_replaced(P, pnn, pidx, m, Zs, k, kind):
    """Members' row k now holds a new vector: update every pool point's nearest member.

    Few points need a full scan here (those whose nearest was k), and this runs after every
    replacement: :func:`_nearest`'s plain scan, no transpose to copy."""
    zk = Zs[k]
    noT, acc = np.empty((0, 0)), np.empty(0)
    for p in range(m):
        x = _dist(P[p], zk, kind)
        if pidx[p] == k:
            if x <= pnn[p]:
                pnn[p] = x
            else:
                pnn[p], pidx[p] = _nearest(P[p], Zs, noT, kind, acc)
        elif x < pnn[p]:
            pnn[p], pidx[p] = x, k


@njit(cache=True)
def _pool_best_without(P, pnn, pidx, m, Zs, k, kind):
    """The pool point farthest from the members other than k: (index, its distance)."""
    bestp, bests = -1, -1.0
    for p in range(m):
        if pidx[p] != k:
            s = pnn[p]
        else:
            s = np.inf
            for i in range(Zs.shape[0]):
                if i != k:
                    y = _dist(P[p], Zs[i], kind)
                    if y < s:
                        s = y
        if s > bests:
            bests, bestp = s, p
    return bestp, bests


@njit(**REDUCTION)
def _knn_raw(A, m, z, kk, kind, buf):
    """The ``kk`` smallest squared Euclidean (``kind`` 0) or Manhattan distances from ``z`` to
    ``A[:m]``, sorted into ``buf[:kk]``. Each row's sum is one plain loop, which the compiler
    vectorises: 15-20 × faster than through :func:`_dist`, or than stopping a row's sum early
    once it passes the buffer's largest (measured at m = 2,000 rows of 12 and 860 values)."""
    d = A.shape[1]
    for j in range(kk):
        buf[j] = np.inf
    for i in range(m):
        s = 0.0
        if kind == 0:
            for u in range(d):
                x = A[i, u] - z[u]
                s += x * x
        else:
            for u in range(d):
                s += abs(A[i, u] - z[u])
        if s < buf[kk - 1]:  # insertion into the sorted buffer
            j = kk - 1
            while j > 0 and buf[j - 1] > s:
                buf[j] = buf[j - 1]
                j -= 1
            buf[j] = s


@njit(cache=True)
def novelty_add(A, m, Znew, k, thr, kind, accepted):
    """Sequential novelty-archive insertion (novelty search, Lehman & Stanley 2011): each row
    of ``Znew`` whose mean distance to its ``k`` nearest archive rows ``A[:m]`` exceeds ``thr``
    is appended to ``A`` while there is room; marks ``accepted`` and returns the new count.
    ``O(m·d)`` per row at most (:func:`_knn_raw`)."""
    buf = np.empty(max(k, 1))
    for t in range(Znew.shape[0]):
        accepted[t] = False
        if m >= A.shape[0]:
            continue
        if m == 0:
            nov = np.inf
        else:
            kk = min(k, m)
            _knn_raw(A, m, Znew[t], kk, kind, buf)
            nov = (np.sqrt(buf[:kk]) if kind == 0 else buf[:kk]).mean()
        if nov > thr:
            A[m, :] = Znew[t]
            accepted[t] = True
            m += 1
    return m


@njit(cache=True)
def _pool_recompute(P, pnn, pidx, m, Zs, ZsT, kind):
    acc = np.empty(Zs.shape[0])
    for p in range(m):
        pnn[p], pidx[p] = _nearest(P[p], Zs, ZsT, kind, acc)


class Pool:
    """Every valid evaluated point (scaled output and input), with its nearest member.

    Holds at most ``capacity`` points; when full, the half nearest to the current members
    (least useful for swaps) is dropped, keeping the order of the rest.
    """

    def __init__(self, capacity: int, d_out: int, d_in: int, kind: int):
        self.capacity = int(max(capacity, 4))
        self.kind = int(kind)
        self.P = np.empty((self.capacity, d_out))
        self.X = np.empty((self.capacity, d_in))
        self.Y = np.empty((self.capacity, 0))  # raw outputs, allocated on first add
        self.pnn = np.empty(self.capacity)
        self.pidx = np.empty(self.capacity, np.int64)
        self.tag = np.zeros(self.capacity, np.int64)  # caller's label per point (e.g. its source)
        self.m = 0

    def add(self, Z, X, Y, members: NeighborSet, tag=0) -> None:
        """Add rows ``Z (b, d_out)`` (scaled), ``X (b, d_in)``, ``Y (b, d_out)`` (raw), labelled ``tag``."""
        Z = np.ascontiguousarray(np.atleast_2d(Z), dtype=np.float64)
        b = Z.shape[0]
        if b == 0:
            return
        if self.Y.shape[1] != np.shape(Y)[1]:
            self.Y = np.empty((self.capacity, np.shape(Y)[1]))
        if self.m + b > self.capacity:
            self._compact()
        tag = np.broadcast_to(np.asarray(tag, np.int64), (b,))
        if b > self.capacity - self.m:  # a batch larger than the room left: keep its tail
            room = self.capacity - self.m
            Z, X, Y, tag = Z[-room:], X[-room:], Y[-room:], tag[-room:]
            b = Z.shape[0]
        _pool_add_many(self.P, self.pnn, self.pidx, self.m, Z, members.Z, _transposed(members.Z), self.kind)
        self.X[self.m:self.m + b] = X
        self.Y[self.m:self.m + b] = Y
        self.tag[self.m:self.m + b] = tag
        self.m += b

    def _compact(self) -> None:
        keep = np.sort(np.argsort(-self.pnn[:self.m], kind="stable")[: self.m // 2])
        k = keep.size
        for arr in (self.P, self.X, self.Y, self.pnn, self.pidx, self.tag):
            arr[:k] = arr[keep]
        self.m = k

    def recompute(self, members: NeighborSet) -> None:
        """Recompute every pool point's nearest member (after the member set was rebuilt)."""
        _pool_recompute(self.P, self.pnn, self.pidx, self.m, members.Z, _transposed(members.Z), self.kind)

    def member_replaced(self, members: NeighborSet, k: int) -> None:
        _pool_member_replaced(self.P, self.pnn, self.pidx, self.m, members.Z, int(k), self.kind)

    def best_without(self, members: NeighborSet, k: int) -> tuple[int, float]:
        p, s = _pool_best_without(self.P, self.pnn, self.pidx, self.m, members.Z, int(k), self.kind)
        return int(p), float(s)


def swap_refine(S: NeighborSet, pool: Pool, X, Y, max_swaps: int, wins=None) -> int:
    """Swap a member of the closest pair for the pool point farthest from the other members
    while that raises the minimum NN distance; returns the number of swaps made. ``X``,
    ``Y`` (the members' inputs and raw outputs) follow; ``wins[pool.tag[p]]`` counts each
    swapped-in point by its tag when given."""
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


def restart_from_pool(S: NeighborSet, pool: Pool, X, Y, n: int, keep_pool: bool = True):
    """Fig. 1's greedy farthest-point selection afresh from the whole pool, polished by
    :func:`swap_refine`: ``(S, X, Y, adopted)``, the better (by min, then mean NN distance)
    of it and the current set. ``keep_pool``: leave the pool's nearest members those of the
    set returned (skip when the pool is not used again)."""
    chosen, _ = farthest_point(pool.P[:pool.m], n, pool.kind, first=0)
    S2 = NeighborSet(pool.P[chosen], pool.kind)
    X2, Y2 = pool.X[chosen].copy(), pool.Y[chosen].copy()
    pool.recompute(S2)
    swap_refine(S2, pool, X2, Y2, 4 * n)
    if (S2.min_nn(), S2.mean_nn()) > (S.min_nn(), S.mean_nn()):
        return S2, X2, Y2, True
    if keep_pool:
        pool.recompute(S)
    return S, X, Y, False
