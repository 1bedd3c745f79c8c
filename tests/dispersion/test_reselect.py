"""Re-selection by independent sets (``dispersion/_reselect.py``) against spreads whose
optimum is known and against brute-force checks of what it returns."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.distance import cdist, pdist

import designgallery as dg

from designgallery.dispersion import farthest_point
from designgallery.dispersion._reselect import _adjacency, independent_set, reselect

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from _dispersion_cases import ThinHelix  # noqa: E402


def _graph(P, radius, kind):
    D = cdist(P, P, "cityblock" if kind == 1 else "euclidean")
    I, J = np.nonzero(np.triu(D < radius, 1))
    return _adjacency(len(P), I.astype(np.int64), J.astype(np.int64), D[I, J])


@pytest.mark.parametrize("kind", [0, 1])
def test_independent_set_is_independent_and_maximal(kind):
    rng = np.random.default_rng(3)
    P = rng.random((400, 3))
    radius = 0.2
    start, nb, dd = _graph(P, 0.3, kind)  # the graph holds longer edges than the radius
    got = independent_set(start, nb, dd, radius, rng.permutation(len(P)))
    D = cdist(P, P, "cityblock" if kind == 1 else "euclidean")
    assert len(set(got.tolist())) == len(got)
    inner = D[np.ix_(got, got)][~np.eye(len(got), dtype=bool)]
    assert inner.min() >= radius  # pairwise at least the radius apart
    others = np.setdiff1d(np.arange(len(P)), got)
    assert (D[np.ix_(others, got)].min(axis=1) < radius).all()  # none could be added


@pytest.mark.parametrize("kind", [0, 1])
def test_spacing_along_a_segment_is_nearly_even(kind):
    # n points on a segment of length 1: the best spacing is 1 / (n - 1); fig. 1's greedy
    # farthest-point pick from the same pool halves its spacing each time: 1/64 for n = 40
    rng = np.random.default_rng(0)
    t = np.sort(rng.random(20000))
    P = np.column_stack([t, 0.002 * rng.random(20000)])  # a thin strip
    n = 40
    metric = "cityblock" if kind == 1 else "euclidean"
    fig1, _ = farthest_point(P, n, kind)
    assert pdist(P[fig1], metric).min() < 0.7 / (n - 1)
    got = reselect(P, n, 0.8 / (n - 1), kind, rng)
    assert got is not None
    idx, spacing = got
    assert len(idx) == n == len(set(idx.tolist()))
    assert pdist(P[idx], metric).min() >= spacing * (1 - 1e-6)
    assert spacing >= 0.98 / (n - 1)


def test_points_on_a_circle_reach_the_regular_polygon():
    rng = np.random.default_rng(1)
    a = rng.random(8000) * 2 * np.pi
    P = np.column_stack([np.cos(a), np.sin(a)])
    n = 24
    best = 2 * np.sin(np.pi / n)  # the regular 24-gon's side
    idx, spacing = reselect(P, n, 0.8 * best, 0, rng)
    assert pdist(P[idx]).min() >= 0.98 * best


def test_no_spacing_above_the_one_reached_gives_none():
    # 30 points on a 6 x 5 grid of spacing 1: no 30 of them are more than 1 apart
    P = np.array([(i, j) for i in range(6) for j in range(5)], float)
    assert reselect(P, 30, 1.0, 0, np.random.default_rng(0)) is None


def test_outputs_of_more_than_32_values_are_left_alone():
    P = np.random.default_rng(0).random((500, 33))
    assert reselect(P, 10, 0.1, 1, np.random.default_rng(0)) is None


def test_a_graph_too_large_uses_part_of_a_chain_and_skips_a_pool_that_fills_dimensions():
    rng = np.random.default_rng(2)
    t = rng.random(30000)
    curve = np.column_stack([np.cos(3 * t), np.sin(3 * t), t])  # a curve: neighbour counts grow as the radius
    n = 30
    full = reselect(curve, n, 0.05, 0, rng)
    part = reselect(curve, n, 0.05, 0, rng, max_edges=2e5)
    assert full is not None and part is not None
    assert part[1] >= 0.97 * full[1]
    cube = rng.random((30000, 8))  # 8 dimensions: counts grow as the radius⁸
    assert reselect(cube, 256, 0.3, 0, rng, max_edges=2e5) is None


def test_a_pool_that_fills_dimensions_is_reselected_on_its_latest_rows():
    # the early rows bunch in the middle (an exploration sample where the mapping's outputs
    # crowd), the latest ones spread over the cube; the set's members join them
    rng = np.random.default_rng(4)
    early = 0.5 + 0.1 * rng.standard_normal((20000, 4))
    late = rng.random((6000, 4))
    n = 64
    chosen, _ = farthest_point(late[:1000], n, 0)
    members = late[:1000][chosen]
    P = np.vstack([early, late])
    r0 = pdist(members).min()
    assert reselect(P, n, r0, 0, rng, max_edges=2e5) is None  # too large, and not a chain
    got = reselect(P, n, r0, 0, rng, max_edges=2e5, recent=2e5, members=members)
    assert got is not None
    idx, spacing = got
    assert len(idx) == n == len(set(idx.tolist()))
    assert idx.min() >= len(early) + 1000  # the latest rows only: fewer than the whole pool
    assert pdist(np.vstack([P, members])[idx]).min() >= spacing * (1 - 1e-6)
    assert spacing > 1.02 * r0  # better spread than the set it started from


def test_packing_spaces_entries_along_the_helix_nearly_evenly():
    # the helix case of the benchmark: n points evenly spaced along the curve are 0.30 apart
    # for n = 64 (its turns are 0.67 apart); single-point moves (fig. 4) stall near 0.78 of it
    helix = ThinHelix()
    n = 64
    t = np.array([0.0, 1.0 / (n - 1)])
    a = 2 * np.pi * helix.turns * t
    even = np.linalg.norm(np.diff(np.column_stack([np.cos(a), np.sin(a), 2.0 * t]), axis=0))
    for seed in range(2):
        got = dg.disperse(helix.space, helix, n=n, seed=seed, method="packing", trials=2000 - n)
        fig4 = dg.disperse(helix.space, helix, n=n, seed=seed, method="evolution", trials=2000 - n)
        assert got.info["reselected"]
        assert pdist(got.outputs).min() >= 0.9 * even
        assert pdist(got.outputs).min() >= 1.1 * pdist(fig4.outputs).min()
