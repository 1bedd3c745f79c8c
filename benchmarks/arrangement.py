"""Arrangement benchmark: the paper's full hierarchy (w = 8, h = 3: 584 entries) on 850-d outputs.

Prints, for two kinds of output set, the time to build the hierarchy (METIS + exact
balancing + medoids, recursively) against the time of the distance matrix it needs, and
the top-level cut cost against random balanced partitions of the same graph (the
paper's §2.3 claim that partitioning groups similar entries). In 850 dimensions all
distances lie in a narrow band, so cut ratios in the paper's units (1/d) stay near 1
even for a perfect grouping; the same ratio on the affinely rescaled weights METIS sees,
and the purity of the recovered clusters, show the structure. Also the
classical-scaling map's time and stress.

    PYTHONPATH=src python benchmarks/arrangement.py
"""
from __future__ import annotations

import time

import numpy as np
from scipy.spatial.distance import pdist, squareform

import designgallery as dg
from designgallery.arrangement._hierarchy import cut_cost, edge_costs


def clustered(rng, n=584, d=850, k=8):
    """Eight equal clusters (73 each) whose spread equals their separation."""
    centres = rng.normal(size=(k, d)) * 0.5
    return centres[np.arange(n) % k] + rng.normal(size=(n, d)) * 0.5


def smooth_family(rng, n=584, d=850):
    """Outputs of a smooth 3-parameter process: a bump of random place, width and height."""
    t = np.linspace(0, 1, d)
    c, w, a = rng.uniform(0.1, 0.9, n), rng.uniform(0.02, 0.2, n), rng.uniform(0.5, 2.0, n)
    return a[:, None] * np.exp(-0.5 * ((t[None] - c[:, None]) / w[:, None]) ** 2)


def main():
    rng = np.random.default_rng(0)
    dg.arrange(rng.normal(size=(80, 4)), kind="hierarchy")          # warm up imports
    print("hierarchy w=8 h=3, 584 entries x 850-d outputs (timings under shared load)")
    for name, make in [("clustered", clustered), ("smooth family", smooth_family)]:
        P = make(rng)
        t0 = time.perf_counter()
        D = squareform(pdist(P))
        t_dist = time.perf_counter() - t0
        t0 = time.perf_counter()
        h = dg.arrange(distances=D, kind="hierarchy", branching=8, height=3, seed=0)
        t_h = time.perf_counter() - t0
        C = edge_costs(D)
        best_random = min(cut_cost(C, rng.permutation(h.top_labels)) for _ in range(200))
        t0 = time.perf_counter()
        m = dg.arrange(distances=D, kind="map")
        t_m = time.perf_counter() - t0
        if name == "clustered":
            truth = np.arange(len(P)) % 8
            purity = sum(np.bincount(truth[h.top_labels == j]).max() for j in range(8)) / len(P)
            print(f"  clustered: top-level parts recover the 8 clusters with purity {purity:.3f}")
        # the same ratio on the affinely rescaled weights METIS optimises (1 … 1000)
        Ci = 1 + 999 * (C - C[C > 0].min()) / (C.max() - C[C > 0].min())
        np.fill_diagonal(Ci, 0)
        r_int = cut_cost(Ci, h.top_labels) / np.mean([cut_cost(Ci, rng.permutation(h.top_labels)) for _ in range(16)])
        print(f"  {name:14s} hierarchy {t_h * 1e3:7.1f} ms = {t_h / t_dist:5.1f} x the distance matrix "
              f"({t_dist * 1e3:.1f} ms); cut / random mean = {h.cut_cost / h.random_cut_cost:.3f}, "
              f"cut / best of 200 random = {h.cut_cost / best_random:.3f}, "
              f"on METIS's 1..1000 weights {r_int:.3f}; "
              f"map {t_m * 1e3:.1f} ms, stress {m.stress:.3f}")


if __name__ == "__main__":
    main()
