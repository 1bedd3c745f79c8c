"""The hierarchy arrangement: balanced graph partitioning (Marks et al. 1997, §2.3).

A complete graph is formed over the entries, with the cost of edge ``(i, j)`` the
inverse of their distance ``1 / d_ij``. A balanced ``w``-way partition that minimises
the cost of the cut set (the total cost of edges between different parts) groups similar
entries together; it is computed with METIS (Karypis & Kumar, the software the paper
used, through ``pymetis``). One *representative* per part is installed in the hierarchy —
the member closest to the rest of its part (smallest sum of distances, the medoid) — and
each part minus its representative is partitioned the same way, until a tree of
branching factor ``w`` and height ``h`` is complete: ``w + w² + … + wʰ`` entries
(584 for ``w = 8, h = 3``).

Details that the paper leaves open, as done here:

- METIS wants integer edge weights. Inverse distances are mapped *affinely* onto
  ``1 … 1000`` per subgraph. Every exactly balanced partition cuts the same number of
  edges, so an affine map of the costs does not change which partition is best, while it
  uses the whole integer range even when distances fall in a narrow band (as 850-d ones
  do). A zero distance (duplicate entries) gets the cost of the smallest non-zero one.
- METIS (k-way, ``ufactor=1``) is only *near* balanced. A refinement pass makes the
  parts exactly balanced (sizes differ by at most one): while a part is over-full, the
  single move of a vertex from an over-full to an under-full part that raises the cut
  least is made. Then pairs of vertices in different parts are swapped, best first,
  while a swap lowers the cut (a Kernighan–Lin-style local optimum; METIS's own
  refinement leaves little, typically under 1 %, but the balancing moves may).
- Counts other than ``w + … + wʰ`` give the most balanced tree: at every node the
  sibling subtrees differ in size by at most one. If there are more entries than a tree
  of height ``h`` holds, the height grows to the smallest that holds them all
  (``Hierarchy.height`` is the height built).
- Siblings are ordered along the first classical-scaling axis of their
  representatives, so that similar groups sit next to each other in a row.

Cut costs are reported in the paper's units (sums of ``1 / d``) for the top-level
partition, with the mean cut cost of random balanced partitions of the same graph (with
the same part sizes) as the baseline.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator, Sequence

import numpy as np

from ._distances import entry_distances
from ._mds import classical_scaling

__all__ = ["Hierarchy", "capacity", "edge_costs", "cut_cost", "balanced_partition"]

_WEIGHT_MAX = 1000
_RANDOM_PARTITIONS = 16


def capacity(branching: int, height: int) -> int:
    """Entries a full tree holds: ``w + w² + … + wʰ``."""
    return sum(branching ** k for k in range(1, height + 1))


def edge_costs(D: np.ndarray) -> np.ndarray:
    """Edge costs ``1 / d`` of the complete graph, zero on the diagonal.

    A zero off-diagonal distance gets the largest finite cost; if all distances are
    zero every edge costs 1.
    """
    n = D.shape[0]
    off = ~np.eye(n, dtype=bool)
    pos = D[off & (D > 0)]
    C = np.zeros_like(D, dtype=float)
    if pos.size == 0:
        C[off] = 1.0
        return C
    floor = float(pos.min())
    C[off] = 1.0 / np.maximum(D[off], floor)
    return C


def cut_cost(C: np.ndarray, labels: np.ndarray) -> float:
    """Total cost of the edges whose ends lie in different parts."""
    same = labels[:, None] == labels[None, :]
    return float(C[~same].sum() / 2.0)


def _integer_weights(C: np.ndarray) -> np.ndarray:
    """Affine map of the off-diagonal costs onto integers 1..1000 (CSR order, row-major)."""
    n = C.shape[0]
    c = C[~np.eye(n, dtype=bool)]
    lo, hi = float(c.min()), float(c.max())
    if hi - lo <= 1e-12 * max(abs(hi), 1e-300):
        return np.ones(c.size, dtype=np.int64)
    return np.rint(1.0 + (_WEIGHT_MAX - 1) * (c - lo) / (hi - lo)).astype(np.int64)


def _target_sizes(m: int, w: int) -> np.ndarray:
    """Part sizes of an exactly balanced partition: ``m // w`` plus one for ``m % w`` parts."""
    sizes = np.full(w, m // w, dtype=np.int64)
    sizes[: m % w] += 1
    return sizes


def _rebalance(C: np.ndarray, labels: np.ndarray, w: int) -> np.ndarray:
    """Make a near-balanced partition exactly balanced by cheapest single-vertex moves.

    The part sizes are matched to the targets largest-to-largest (fewest moves); then,
    while some part is over-full, the move ``v: p → q`` (``p`` over-full, ``q`` under-full)
    with the smallest cut increase ``conn[v, p] − conn[v, q]`` is made, where
    ``conn[v, k]`` is the total cost of ``v``'s edges into part ``k``.
    """
    labels = labels.copy()
    m = labels.size
    sizes = np.bincount(labels, minlength=w)
    order = np.lexsort((np.arange(w), -sizes))          # biggest parts first, ties by label
    target = np.empty(w, dtype=np.int64)
    target[order] = _target_sizes(m, w)
    if np.array_equal(sizes, target):
        return labels
    onehot = np.zeros((m, w))
    onehot[np.arange(m), labels] = 1.0
    conn = C @ onehot                                    # (m, w)
    while True:
        over = sizes > target
        if not over.any():
            return labels
        under = sizes < target
        cand = over[labels]                              # vertices in over-full parts
        delta = conn[np.arange(m), labels][:, None] - conn  # cost increase of moving v to q
        delta[~cand, :] = np.inf
        delta[:, ~under] = np.inf
        v, q = np.unravel_index(int(np.argmin(delta)), delta.shape)
        p = labels[v]
        labels[v] = q
        sizes[p] -= 1
        sizes[q] += 1
        conn[:, p] -= C[:, v]
        conn[:, q] += C[:, v]


def _kernighan_lin_swaps(C: np.ndarray, labels: np.ndarray, w: int, max_swaps: int | None = None) -> np.ndarray:
    """Greedy pair swaps between parts while one lowers the cut (sizes stay exact).

    Swapping ``u ∈ p`` and ``v ∈ q`` lowers the cut by
    ``conn[u, q] − conn[u, p] + conn[v, p] − conn[v, q] − 2 C[u, v]``; the best swap is
    made while that is positive (at most ``max_swaps``, default ``m``), so the result is
    a local optimum under swaps.
    """
    labels = labels.copy()
    m = labels.size
    max_swaps = m if max_swaps is None else max_swaps
    onehot = np.zeros((m, w))
    onehot[np.arange(m), labels] = 1.0
    conn = C @ onehot
    for _ in range(max_swaps):
        own = conn[np.arange(m), labels]
        G = conn[:, labels] - own[:, None]              # G[u, v] = conn[u, part(v)] - conn[u, part(u)]
        gain = G + G.T - 2.0 * C
        gain[labels[:, None] == labels[None, :]] = -np.inf
        u, v = np.unravel_index(int(np.argmax(gain)), gain.shape)
        if not gain[u, v] > 1e-12 * max(float(own.max(initial=0.0)), 1e-300):
            break
        p, q = labels[u], labels[v]
        labels[u], labels[v] = q, p
        d = C[:, u] - C[:, v]
        conn[:, p] -= d
        conn[:, q] += d
    return labels


def balanced_partition(C: np.ndarray, w: int, *, seed: int = 0) -> np.ndarray:
    """An exactly balanced ``w``-way partition of the complete graph with costs ``C``.

    Parameters
    ----------
    C : ndarray, shape (m, m)
        Symmetric edge costs, zero diagonal.
    w : int
        Number of parts; if ``m <= w`` every vertex is its own part.
    seed : int
        METIS's random seed.

    Returns
    -------
    labels : ndarray of int, shape (m,)
        Part of each vertex, ``0 … w-1``; part sizes differ by at most one, and no swap
        of two vertices between parts lowers the cut (unless the cap of ``m`` swaps
        was reached).
    """
    m = C.shape[0]
    if m <= w:
        return np.arange(m)
    import pymetis

    xadj = np.arange(0, m * (m - 1) + 1, m - 1, dtype=np.int64)
    adjncy = np.nonzero(~np.eye(m, dtype=bool))[1].astype(np.int64)
    _, parts = pymetis.part_graph(
        w,
        pymetis.CSRAdjacency(adj_starts=xadj, adjacent=adjncy),
        eweights=_integer_weights(C),
        options=pymetis.Options(ufactor=1, seed=int(seed)),
    )
    labels = np.asarray(parts, dtype=np.int64)
    return _kernighan_lin_swaps(C, _rebalance(C, labels, w), w)


def _medoid(D: np.ndarray, members: np.ndarray) -> int:
    """The member with the smallest sum of distances to the others (lowest index on ties)."""
    s = D[np.ix_(members, members)].sum(axis=1)
    return int(members[int(np.argmin(s))])


def _order_siblings(D: np.ndarray, reps: list[int]) -> list[int]:
    """Order sibling positions along the first classical-scaling axis of their representatives."""
    if len(reps) < 3:
        return list(range(len(reps)))
    x, _ = classical_scaling(D[np.ix_(reps, reps)], 1)
    return [int(i) for i in np.lexsort((np.arange(len(reps)), x[:, 0]))]


@dataclass
class Hierarchy:
    """A balanced hierarchy of the entries (paper §2.3).

    Attributes
    ----------
    roots : list of dict
        The top row, nested ``{"entry": i, "children": [...]}`` with entry *indices*.
    branching, height : int
        ``w`` and the height of the tree actually built: larger than ``requested_height``
        only when ``w + … + wʰ`` entries do not hold them all.
    cut_cost : float
        Cost (sum of ``1/d``) of the edges cut by the top-level partition.
    random_cut_cost : float
        Mean cut cost of random partitions of the same graph with the same part sizes.
    """

    roots: list
    branching: int
    height: int
    requested_height: int
    n: int
    cut_cost: float
    random_cut_cost: float
    top_labels: np.ndarray = field(repr=False)

    @classmethod
    def fit(cls, points=None, *, distances=None, metric="euclidean",
            branching: int = 8, height: int = 3, seed: int = 0) -> "Hierarchy":
        """Build the hierarchy of ``points (n, k)`` (measured with ``metric``) or ``distances (n, n)``."""
        if int(branching) != branching or branching < 2:
            raise ValueError(f"branching must be an integer >= 2, got {branching!r}")
        if int(height) != height or height < 1:
            raise ValueError(f"height must be an integer >= 1, got {height!r}")
        w, h_req = int(branching), int(height)
        D = entry_distances(points, distances=distances, metric=metric)
        n = D.shape[0]
        h = h_req
        while capacity(w, h) < n:
            h += 1
        C = edge_costs(D)

        def build(idx: np.ndarray, depth_left: int, top: bool = False):
            m = idx.size
            if m == 0:
                return [], None
            sub = C[np.ix_(idx, idx)]
            labels = balanced_partition(sub, w, seed=seed)
            parts = [idx[labels == k] for k in range(int(labels.max()) + 1)]
            parts = [p for p in parts if p.size]
            reps = [_medoid(D, p) for p in parts]
            nodes = []
            for p, r in zip(parts, reps):
                rest = p[p != r]
                if depth_left == 1 and rest.size:
                    # not an input condition: h holds every entry, and exactly balanced parts
                    # of m <= capacity(w, d) entries hold at most 1 + capacity(w, d - 1)
                    raise RuntimeError(f"balanced_partition left {rest.size + 1} entries in one part at the "
                                       f"last level of a tree of height {h}; its parts are not balanced")
                children, _ = build(rest, depth_left - 1)
                nodes.append({"entry": r, "children": children})
            order = _order_siblings(D, reps)
            return [nodes[i] for i in order], (labels if top else None)

        roots, top_labels = build(np.arange(n), h, top=True)
        if top_labels is None:
            top_labels = np.zeros(0, dtype=np.int64)
        cut = cut_cost(C, top_labels) if n else 0.0
        rnd = _random_cut_cost(C, top_labels, seed) if n else 0.0
        return cls(roots=roots, branching=w, height=h, requested_height=h_req, n=n,
                   cut_cost=cut, random_cut_cost=rnd, top_labels=top_labels)

    # -- walking the tree ------------------------------------------------------------
    def nodes(self) -> Iterator[tuple[dict, int]]:
        """Every node with its depth (1 = top row), depth first."""
        stack = [(node, 1) for node in reversed(self.roots)]
        while stack:
            node, depth = stack.pop()
            yield node, depth
            stack.extend((c, depth + 1) for c in reversed(node["children"]))

    def entries(self) -> list[int]:
        """Entry indices in depth-first order (each exactly once)."""
        return [node["entry"] for node, _ in self.nodes()]

    def to_json(self, ids: Sequence[str], *, on: str | None = None) -> dict:
        """The gallery.json ``"arrangement"`` dict, entries named by ``ids`` (see docs/gallery-format.md)."""
        ids = list(ids)
        if len(ids) != self.n:
            raise ValueError(f"need {self.n} ids, got {len(ids)}")

        def conv(node):
            return {"entry": str(ids[node["entry"]]), "children": [conv(c) for c in node["children"]]}

        out = {"kind": "hierarchy", "branching": self.branching, "height": self.height,
               "roots": [conv(r) for r in self.roots],
               "cut_cost": float(self.cut_cost), "random_cut_cost": float(self.random_cut_cost)}
        if on is not None:
            out["on"] = str(on)
        return out


def _random_cut_cost(C: np.ndarray, labels: np.ndarray, seed: int) -> float:
    """Mean cut cost of random relabellings with the same part sizes (the baseline)."""
    rng = np.random.default_rng(seed)
    costs = [cut_cost(C, rng.permutation(labels)) for _ in range(_RANDOM_PARTITIONS)]
    return float(np.mean(costs))
