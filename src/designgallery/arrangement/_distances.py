"""Pairwise distances for the arrangement methods, and their validation.

Both arrangement methods (Marks et al. 1997, §2.3 and §3.3) see only a matrix of
distances between the chosen entries: either given directly, or measured on points
(output vectors, or features of the full-size media) with the dispersion's metric.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.distance import pdist, squareform

__all__ = ["entry_distances"]

_SCIPY_METRIC = {"euclidean": "euclidean", "manhattan": "cityblock", "cityblock": "cityblock"}


def entry_distances(points=None, *, distances=None, metric="euclidean") -> np.ndarray:
    """The ``(n, n)`` distances between the entries to arrange: measured, or given and checked.

    Parameters
    ----------
    points : array_like, shape (n, k), optional
        Points to measure; exactly one of ``points`` and ``distances`` is given.
    distances : array_like, shape (n, n), optional
        A symmetric matrix of non-negative finite distances with a zero diagonal.
    metric : {"euclidean", "manhattan"} or object with ``pairwise(A, B)``
        How to measure ``points`` (a ``designgallery.metrics.Metric`` works).

    Returns
    -------
    D : ndarray, shape (n, n), float64
    """
    if (points is None) == (distances is None):
        raise ValueError("give exactly one of points= or distances=")
    if distances is not None:
        D = np.array(distances, dtype=float)
        if D.ndim != 2 or D.shape[0] != D.shape[1]:
            raise ValueError(f"distances must be a square (n, n) matrix, got shape {D.shape}")
        if not np.all(np.isfinite(D)):
            i, j = np.argwhere(~np.isfinite(D))[0]
            raise ValueError(f"distances[{i}, {j}] is {D[i, j]}; distances must be finite")
        if np.any(D < 0):
            i, j = np.argwhere(D < 0)[0]
            raise ValueError(f"distances[{i}, {j}] = {D[i, j]} is negative")
        scale = max(float(D.max(initial=0.0)), 1e-300)
        if np.any(np.abs(np.diag(D)) > 1e-9 * scale):
            i = int(np.argmax(np.abs(np.diag(D))))
            raise ValueError(f"distances[{i}, {i}] = {D[i, i]}; the diagonal must be zero")
        asym = np.abs(D - D.T)
        if np.any(asym > 1e-9 * scale):
            i, j = np.unravel_index(int(np.argmax(asym)), D.shape)
            raise ValueError(f"distances is not symmetric: [{i}, {j}] = {D[i, j]} but [{j}, {i}] = {D[j, i]}")
        D = 0.5 * (D + D.T)
        np.fill_diagonal(D, 0.0)
        return D

    P = np.asarray(points, dtype=float)
    if P.ndim == 1:
        P = P[:, None]
    if P.ndim != 2:
        raise ValueError(f"points must be an (n, k) array, got shape {P.shape}")
    bad = ~np.all(np.isfinite(P), axis=1)
    if np.any(bad):
        raise ValueError(f"points row {int(np.argmax(bad))} is not finite (NaN rows are invalid outputs; drop them first)")
    n = P.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    if isinstance(metric, str):
        key = metric.lower()
        if key not in _SCIPY_METRIC:
            raise ValueError(f"unknown metric {metric!r} (expected 'euclidean' or 'manhattan', or a Metric object)")
        return squareform(pdist(P, _SCIPY_METRIC[key])) if n > 1 else np.zeros((1, 1))
    if hasattr(metric, "pairwise"):
        return entry_distances(distances=np.asarray(metric.pairwise(P, P), float))
    raise ValueError(f"metric must be 'euclidean', 'manhattan' or have a pairwise(A, B) method, got {metric!r}")
