"""A non-overlapping map: the MDS positions assigned to the cells of a grid.

The paper's map (§3.3, fig. 5) places each thumbnail at its classical-scaling position,
so similar entries pile up and hide each other. Here each entry gets its own cell of a
``columns × rows`` grid while neighbours stay near each other:

1. stretch the 2-D positions affinely, each axis on its own, onto the grid's extent
   (column ``0 … columns−1`` from left to right, row ``0 … rows−1`` from the top; the
   map's ``y`` points up, so the largest ``y`` goes to row 0);
2. assign entries to distinct cells minimising the sum of squared distances between
   each stretched position and its cell's centre — a linear assignment problem, solved
   exactly by :func:`scipy.optimize.linear_sum_assignment` (Jonker–Volgenant) on the
   ``n × (columns·rows)`` cost matrix.

How well neighbours survive is :func:`neighbourhood_preservation`: the mean, over
entries, of the fraction of each entry's ``k`` nearest map neighbours that are also among
its ``k`` nearest in the grid.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

__all__ = ["grid_shape", "assign_grid", "neighbourhood_preservation", "grid_json"]


def grid_shape(n: int, aspect: float = 1.0) -> tuple[int, int]:
    """``(columns, rows)`` of the smallest grid holding ``n`` cells with columns/rows ≈ ``aspect``.

    Among the row counts near ``sqrt(n / aspect)`` (columns then ``ceil(n / rows)``), the
    one with the least ``empty cells / n + |log(columns / rows / aspect)|`` wins: nearly full,
    and near the wanted shape.
    """
    if n < 1:
        return 1, 1
    aspect = float(aspect) if aspect > 0 and math.isfinite(aspect) else 1.0
    r0 = math.sqrt(n / aspect)
    best = None
    for rows in range(max(1, math.floor(r0 * 0.8)), math.ceil(r0 * 1.25) + 2):
        cols = math.ceil(n / rows)
        key = (cols * rows - n) / n + abs(math.log(cols / rows / aspect))
        if best is None or key < best[0]:
            best = (key, cols, rows)
    return best[1], best[2]


def assign_grid(coords, columns: int | None = None, rows: int | None = None, *,
                aspect: float | None = None) -> tuple[np.ndarray, int, int]:
    """Assign 2-D positions to distinct grid cells, keeping neighbours together.

    Parameters
    ----------
    coords : array_like, shape (n, 2)
        Map positions (``y`` up), e.g. :meth:`MDSMap.normalised`.
    columns, rows : int, optional
        The grid; by default :func:`grid_shape` with ``aspect``.
    aspect : float, optional
        Wanted columns/rows; default the positions' bounding-box aspect, clipped to [1, 2]
        (screens are landscape).

    Returns
    -------
    cells : ndarray of int, shape (n, 2)
        ``[column, row]`` of each entry; row 0 is the top.
    columns, rows : int
    """
    P = np.asarray(coords, float).reshape(-1, 2)
    n = len(P)
    lo, hi = (P.min(axis=0), P.max(axis=0)) if n else (np.zeros(2), np.ones(2))
    span = np.where(hi - lo > 0, hi - lo, 1.0)
    if columns is None or rows is None:
        a = aspect if aspect is not None else float(np.clip(span[0] / span[1], 1.0, 2.0))
        columns, rows = grid_shape(n, a)
    columns, rows = int(columns), int(rows)
    if columns * rows < n:
        raise ValueError(f"a {columns} x {rows} grid has {columns * rows} cells, fewer than the {n} entries")
    # the stretched positions, in cell units; y flipped so that up on the map is row 0
    u = (P - lo) / span
    S = np.column_stack([u[:, 0] * (columns - 1), (1.0 - u[:, 1]) * (rows - 1)])
    cc, rr = np.meshgrid(np.arange(columns), np.arange(rows))
    C = np.column_stack([cc.ravel(), rr.ravel()]).astype(float)
    who, cell = linear_sum_assignment(cdist(S, C, "sqeuclidean"))
    cells = np.empty((n, 2), int)
    cells[who] = C[cell].astype(int)
    return cells, columns, rows


def _knn(X: np.ndarray, k: int) -> np.ndarray:
    """Indices of each row's ``k`` nearest other rows; ties go to the lower index (stable sort)."""
    D = cdist(X, X)
    np.fill_diagonal(D, np.inf)
    return np.argsort(D, axis=1, kind="stable")[:, :k]


def neighbourhood_preservation(coords, cells, k: int = 5) -> float:
    """Mean fraction of each entry's ``k`` nearest neighbours in ``coords`` that are also
    among its ``k`` nearest in ``cells`` (1: every neighbourhood kept; a random assignment
    gives about ``k / (n − 1)``). Grid distances tie often; ties are broken by index, the
    same way for every layout measured."""
    A = np.asarray(coords, float).reshape(-1, 2)
    B = np.asarray(cells, float).reshape(-1, 2)
    n = len(A)
    if n < 2:
        return 1.0
    k = min(int(k), n - 1)
    na, nb = _knn(A, k), _knn(B, k)
    return float(np.mean([len(set(a) & set(b)) / k for a, b in zip(na, nb)]))


#: columns per row of the stored grid: the viewer's map panel on a 16:10 screen holds about
#: 1.5 columns of 4:3 thumbnails per row, so thumbnails come out largest near this shape
GRID_ASPECT = 1.5


def grid_json(ids, coords, *, aspect: float | None = GRID_ASPECT, k: int = 5) -> dict:
    """The gallery.json ``arrangement.grid`` record for entries ``ids`` at map ``coords``:
    ``columns``, ``rows``, ``cells`` by id and the ``preservation`` of ``k`` neighbours."""
    cells, columns, rows = assign_grid(coords, aspect=aspect)
    return {"columns": columns, "rows": rows,
            "cells": {str(i): [int(c), int(r)] for i, (c, r) in zip(ids, cells)},
            "preservation": round(neighbourhood_preservation(coords, cells, k), 4)}
