"""The hierarchy arrangement (paper §2.3), checked against brute force.

Truth used here is computed independently of the code under test: subtree membership
read off the tree, medoids and cut costs by explicit sums over the original points,
the expected cut of a random balanced partition in closed form, and the optimal
bisection of a tiny graph by enumeration.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest

import designgallery as dg
from designgallery.arrangement import balanced_partition, cut_cost, edge_costs
# the balancing step alone: its cheapest-move rule cannot be seen once the swaps have run
from designgallery.arrangement._hierarchy import _rebalance


def clustered(n_clusters, per, dim, rng, spread=6.0):
    centres = rng.normal(size=(n_clusters, dim)) * spread
    labels = np.repeat(np.arange(n_clusters), per)
    return centres[labels] + rng.normal(size=(labels.size, dim)), labels


def subtree(node):
    out = [node["entry"]]
    for c in node["children"]:
        out += subtree(c)
    return out


def walk(nodes, depth=1):
    for node in nodes:
        yield node, depth
        yield from walk(node["children"], depth + 1)


def check_tree(h, n, w):
    """Every entry exactly once; siblings' subtree sizes differ by at most one; depth and width bounded."""
    seen = sorted(e for e, in ((node["entry"],) for node, _ in walk(h.roots)))
    assert seen == list(range(n))
    assert sorted(h.entries()) == list(range(n))

    def siblings_balanced(nodes):
        if not nodes:
            return
        assert len(nodes) <= w
        sizes = [len(subtree(c)) for c in nodes]
        assert max(sizes) - min(sizes) <= 1, sizes
        for c in nodes:
            siblings_balanced(c["children"])

    siblings_balanced(h.roots)
    assert max((d for _, d in walk(h.roots)), default=0) <= h.height


def test_full_tree_584_is_exact_and_complete():
    rng = np.random.default_rng(1)
    P, _ = clustered(8, 73, 30, rng)
    h = dg.arrange(P, kind="hierarchy", branching=8, height=3, seed=0)
    check_tree(h, 584, 8)
    assert h.height == 3
    per_level = np.bincount([d for _, d in walk(h.roots)])
    assert per_level[1:].tolist() == [8, 64, 512]
    for node, depth in walk(h.roots):
        assert len(node["children"]) == (8 if depth < 3 else 0)


@pytest.mark.parametrize("n,w,height", [(1, 8, 3), (2, 8, 3), (7, 8, 3), (9, 8, 3), (100, 8, 3),
                                        (583, 8, 3), (13, 3, 2), (50, 4, 2)])
def test_odd_counts_give_most_balanced_tree(n, w, height):
    rng = np.random.default_rng(n)
    P = rng.normal(size=(n, 5))
    h = dg.arrange(P, kind="hierarchy", branching=w, height=height)
    check_tree(h, n, w)
    assert len(h.roots) == min(n, w)
    # the height grows only when the entries do not fit
    cap = lambda k: sum(w ** i for i in range(1, k + 1))
    assert cap(h.height) >= n and (h.height == height or cap(h.height - 1) < n)


def test_representatives_are_medoids_of_their_parts():
    rng = np.random.default_rng(2)
    P, _ = clustered(5, 20, 6, rng)
    h = dg.arrange(P, kind="hierarchy", branching=4, height=3)
    check_tree(h, 100, 4)
    for node, _ in walk(h.roots):
        members = subtree(node)
        assert node["entry"] in members
        sums = {i: sum(float(np.sqrt(np.sum((P[i] - P[j]) ** 2))) for j in members) for i in members}
        best = min(sums.values())
        assert sums[node["entry"]] == pytest.approx(best, rel=1e-12, abs=1e-12)


def test_cut_cost_is_reported_honestly_and_well_below_random_on_clusters():
    rng = np.random.default_rng(3)
    P, labels = clustered(8, 40, 20, rng, spread=20.0)
    h = dg.arrange(P, kind="hierarchy", branching=8, height=3)
    n = len(P)
    # brute-force cut of the top-level parts (root subtrees), edge cost 1/d
    part = np.empty(n, int)
    for k, root in enumerate(h.roots):
        part[subtree(root)] = k
    cut = sum(1.0 / np.linalg.norm(P[i] - P[j]) for i in range(n) for j in range(i + 1, n) if part[i] != part[j])
    assert h.cut_cost == pytest.approx(cut, rel=1e-9)
    # the random baseline agrees with its closed-form expectation
    sizes = np.bincount(part)
    p_cut = 1 - np.sum(sizes * (sizes - 1)) / (n * (n - 1))
    total = sum(1.0 / np.linalg.norm(P[i] - P[j]) for i in range(n) for j in range(i + 1, n))
    assert h.random_cut_cost == pytest.approx(p_cut * total, rel=0.03)
    # well separated clusters: far below random, and the clusters are found exactly
    assert h.cut_cost < 0.5 * h.random_cut_cost
    for k in range(8):
        assert len(np.unique(labels[part == k])) == 1


def test_bisection_of_tiny_graph_is_optimal():
    rng = np.random.default_rng(4)
    P, _ = clustered(2, 5, 3, rng, spread=3.0)
    D = np.linalg.norm(P[:, None] - P[None], axis=-1)
    C = edge_costs(D)
    labels = balanced_partition(C, 2, seed=0)
    assert np.bincount(labels).tolist() == [5, 5]
    best = min(cut_cost(C, np.isin(np.arange(10), s).astype(int))
               for s in itertools.combinations(range(10), 5))
    assert cut_cost(C, labels) == pytest.approx(best)


def test_rebalance_makes_the_cheapest_moves():
    rng = np.random.default_rng(5)
    P = rng.normal(size=(7, 3))
    C = edge_costs(np.linalg.norm(P[:, None] - P[None], axis=-1))
    start = np.array([0, 0, 0, 0, 0, 1, 1])            # 5 + 2 → must become 4 + 3
    out = _rebalance(C, start, 2)
    assert sorted(np.bincount(out).tolist()) == [3, 4]
    assert np.sum(out != start) == 1
    best = min(cut_cost(C, np.where(np.arange(7) == v, 1, start)) for v in range(5))
    assert cut_cost(C, out) == pytest.approx(best)


def test_metis_near_balance_is_repaired_exactly():
    # 100 entries into 8 parts: METIS alone gives sizes like 11..14
    rng = np.random.default_rng(6)
    P = rng.normal(size=(100, 10))
    C = edge_costs(np.linalg.norm(P[:, None] - P[None], axis=-1))
    labels = balanced_partition(C, 8, seed=0)
    assert sorted(np.bincount(labels, minlength=8).tolist()) == [12] * 4 + [13] * 4


def test_no_single_swap_improves_the_partition():
    # (METIS plus balancing alone leaves improving swaps on this graph)
    P = np.random.default_rng(1).normal(size=(40, 3))
    C = edge_costs(np.linalg.norm(P[:, None] - P[None], axis=-1))
    labels = balanced_partition(C, 4, seed=0)
    base = cut_cost(C, labels)
    for u in range(40):
        for v in range(u + 1, 40):
            if labels[u] != labels[v]:
                sw = labels.copy()
                sw[u], sw[v] = labels[v], labels[u]
                assert cut_cost(C, sw) >= base - 1e-9


def test_deterministic_and_distances_equal_points():
    rng = np.random.default_rng(7)
    P = rng.normal(size=(120, 8))
    a = dg.arrange(P, kind="hierarchy", seed=3)
    b = dg.arrange(P, kind="hierarchy", seed=3)
    assert a.roots == b.roots and a.cut_cost == b.cut_cost
    D = np.abs(P[:, None] - P[None]).sum(-1)
    c = dg.arrange(P, kind="hierarchy", metric="manhattan", seed=3)
    d = dg.arrange(distances=D, kind="hierarchy", seed=3)
    assert c.roots == d.roots


def test_duplicates_and_to_json():
    P = np.zeros((10, 3))
    P[5:] = 1.0                                         # two groups of identical points
    h = dg.arrange(P, kind="hierarchy", branching=2, height=3)
    check_tree(h, 10, 2)
    ids = [f"e{i:04d}" for i in range(10)]
    js = h.to_json(ids)
    assert js["kind"] == "hierarchy" and js["branching"] == 2 and js["height"] == 3
    assert np.isfinite(js["cut_cost"]) and np.isfinite(js["random_cut_cost"])
    names = [n["entry"] for n, _ in walk(js["roots"])]
    assert sorted(names) == ids
    with pytest.raises(ValueError, match="ids"):
        h.to_json(ids[:3])


@pytest.mark.parametrize("kwargs,match", [
    (dict(points=[[0.0], [np.nan]]), "row 1"),
    (dict(distances=[[0, 1], [2, 0]]), "symmetric"),
    (dict(distances=[[0, -1], [-1, 0]]), "negative"),
    (dict(points=np.zeros((3, 2)), branching=1), "branching"),
    (dict(points=np.zeros((3, 2)), height=0), "height"),
    (dict(points=np.zeros((3, 2)), metric="cosine"), "metric"),
])
def test_bad_input_is_one_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dg.arrange(kind="hierarchy", **kwargs)


def test_an_unbalanced_partition_stops_the_build_with_one_sentence(monkeypatch):
    # not reachable from input (the height grows to hold every entry and the parts are
    # exactly balanced), so the partition is spoiled: every vertex in part 0
    monkeypatch.setattr("designgallery.arrangement._hierarchy.balanced_partition",
                        lambda C, w, seed=0: np.zeros(len(C), np.int64))
    with pytest.raises(RuntimeError, match=r"left 2 entries in one part at the last level of a tree of height 2"):
        dg.arrange(np.arange(3.0)[:, None], kind="hierarchy", branching=2, height=1)
