"""Arrangement: organise the chosen entries for browsing (Marks et al. 1997, §2.3, §3.3).

Two methods, both on a matrix of distances between entries (given, or measured on
points with a metric):

- ``kind="hierarchy"``: a balanced tree by recursive graph partitioning with METIS
  (:class:`Hierarchy`, the interface of the paper's fig. 2; its steps :func:`edge_costs`,
  :func:`balanced_partition` and :func:`cut_cost`);
- ``kind="map"``: a 2-D layout by Torgerson's classical scaling (:class:`MDSMap`, the
  interface of fig. 5), and its non-overlapping variant, the MDS positions assigned to
  grid cells (:func:`assign_grid`).
"""
from __future__ import annotations

from ._grid import assign_grid, grid_json, grid_shape, neighbourhood_preservation
from ._hierarchy import Hierarchy, balanced_partition, capacity, cut_cost, edge_costs
from ._mds import MDSMap

__all__ = ["arrange", "Hierarchy", "MDSMap", "assign_grid", "grid_json", "grid_shape",
           "neighbourhood_preservation", "balanced_partition", "capacity", "cut_cost", "edge_costs"]


def arrange(points=None, *, kind="map", distances=None, metric="euclidean",
            branching=8, height=3, seed=0):
    """Arrange entries as a hierarchy or a 2-D map.

    Parameters
    ----------
    points : array_like, shape (n, k), optional
        One row per entry: output vectors, or features of the full-size media.
    kind : {"map", "hierarchy"}
    distances : array_like, shape (n, n), optional
        Instead of ``points``: symmetric non-negative distances, zero diagonal.
    metric : {"euclidean", "manhattan"} or Metric
        How to measure ``points``.
    branching, height : int
        The hierarchy's ``w`` and ``h`` (ignored by the map).
    seed : int
        Seed of METIS and of the random baseline partitions (the map is deterministic).

    Returns
    -------
    Hierarchy or MDSMap
        Either has ``.to_json(ids)`` giving the gallery.json ``"arrangement"`` dict.
    """
    if kind == "hierarchy":
        return Hierarchy.fit(points, distances=distances, metric=metric,
                             branching=branching, height=height, seed=seed)
    if kind == "map":
        return MDSMap.fit(points, distances=distances, metric=metric)
    raise ValueError(f"arrangement kind must be 'map' or 'hierarchy', got {kind!r}")
