"""Aggregating a disparity map into planes (the paper's §2.4: the reconstruction "aggregated
into planes"), by sequential RANSAC in disparity space.

A plane n · X = k of the left camera's space is a plane of disparity space too: with
X = ((u − cx) Z / f, (v − cy) Z / f, Z) and Z = f B / (d + doffs),
d = a u + b v + c exactly (a = B n_x / k, b = B n_y / k, c = B (f n_z − cx n_x − cy n_y) / k − doffs).
So planes are fitted to the points (u, v, d) of the pixels the stereo matcher kept, with a
residual in pixels of disparity, where its tolerance means what the matcher's error means.

Sequential RANSAC: draw ``hypotheses`` planes through three kept pixels — one at random, two
within ``window`` pixels of it (local sampling: a plane's pixels are near each other, so
three pixels drawn across the image rarely lie on one surface) — score each by the inliers
(|residual| ≤ ``tolerance``) among a random subset of the still-free pixels, refine the best
by least squares on its inliers, and keep those of its inlier pixels that form connected
regions of at least ``min_area`` pixels (a plane also passes through scattered pixels of
other surfaces; those do not form large regions). Remove them and repeat until no plane
gathers ``min_area`` pixels or ``max_planes`` are found.

Then every other pixel is assigned: a kept pixel joins the plane of its nearest plane pixel
when it lies within the tolerance of it; a hole (no kept disparity) takes, of its nearest
non-hole neighbours to the left and to the right on its row, the one that puts it farther
(smaller disparity: holes are mostly occlusions, the background's), that neighbour's plane
extended or, off every plane, its disparity. Pixels on no plane keep the matcher's disparity:
the proxy is planes where the scene is planar and the dense reconstruction where it is not.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PlaneFit", "fit_planes"]


@dataclass
class PlaneFit:
    """Planes ``coeffs`` ``(k, 3)`` (d = a u + b v + c, u the column, v the row) and the
    per-pixel ``labels`` ``(h, w)`` (−1: on no plane); ``disparity`` the dense proxy disparity
    (planes where labelled, the matcher's disparity with holes filled elsewhere)."""

    coeffs: np.ndarray
    labels: np.ndarray
    disparity: np.ndarray

    @property
    def count(self) -> int:
        return len(self.coeffs)

    @property
    def planar_fraction(self) -> float:
        """Fraction of the pixels on a plane."""
        return float(np.mean(self.labels >= 0))


def _lstsq(u, v, d):
    A = np.stack([u, v, np.ones_like(u)], 1)
    return np.linalg.lstsq(A, d, rcond=None)[0]


def _ransac_round(u, v, d, free_idx, free_mask, shape, rng, *, tolerance, hypotheses, window, score_n):
    """One plane hypothesis set on the free pixels; the refined best plane, or None."""
    h, w = shape
    n = len(free_idx)
    s0 = free_idx[rng.integers(n, size=hypotheses)]
    y0, x0 = np.divmod(s0, w)
    off = rng.integers(-window, window + 1, size=(2, hypotheses, 2))
    y, x = np.clip(y0[:, None] + off[0], 0, h - 1), np.clip(x0[:, None] + off[1], 0, w - 1)
    tri = np.concatenate([s0[:, None], y * w + x], 1)                   # (H, 3) flat pixel indices
    ok = free_mask.ravel()[tri].all(1)
    tri = tri[ok]
    if not len(tri):
        return None
    A = np.stack([u[tri], v[tri], np.ones(tri.shape)], -1)               # (H, 3, 3)
    det = np.linalg.det(A)
    good = np.abs(det) > 1.0                                            # three pixels not (nearly) collinear
    if not good.any():
        return None
    coef = np.linalg.solve(A[good], d[tri[good]][..., None])[..., 0]    # (H', 3)
    sub = free_idx[rng.choice(n, min(n, score_n), replace=False)]
    res = np.abs(coef[:, :1] * u[sub] + coef[:, 1:2] * v[sub] + coef[:, 2:] - d[sub])
    best = coef[np.argmax((res <= tolerance).sum(1))]
    for _ in range(3):                                                  # least-squares refinement
        inl = free_idx[np.abs(best[0] * u[free_idx] + best[1] * v[free_idx] + best[2] - d[free_idx]) <= tolerance]
        if len(inl) < 3:
            return None
        best = _lstsq(u[inl], v[inl], d[inl])
    return best


def fit_planes(disp, *, tolerance: float = 1.0, min_area: int | None = None, max_planes: int = 64,
               hypotheses: int = 512, window: int = 16, score_n: int = 20000, seed: int = 0) -> PlaneFit:
    """Sequential-RANSAC planes of a disparity map ``(h, w)`` (NaN: no disparity).

    Parameters
    ----------
    disp : (h, w) float
        Disparity in pixels; NaN where the matcher kept none.
    tolerance : float
        Inlier residual, pixels of disparity.
    min_area : int, optional
        Smallest connected region a plane keeps, pixels; default 0.2 % of the image.
    max_planes : int
        At most this many planes.
    hypotheses, window, score_n : int
        Plane hypotheses per round, the local-sampling window (pixels) and the size of the
        random subset they are scored on.
    seed : int
        Seed of the sampling (same seed, same planes).
    """
    from scipy import ndimage
    d2 = np.asarray(disp, np.float64)
    h, w = d2.shape
    valid = np.isfinite(d2)
    if not valid.any():
        raise ValueError("the disparity map has no valid pixel to fit planes to")
    min_area = int(min_area) if min_area else max(64, int(0.002 * h * w))
    vv, uu = np.mgrid[0:h, 0:w]
    u, v, d = uu.ravel().astype(float), vv.ravel().astype(float), np.where(valid, d2, 0.0).ravel()
    rng = np.random.default_rng(seed)
    labels = np.full(h * w, -1, np.int32)
    free = valid.copy()
    coeffs, misses = [], 0
    eight = np.ones((3, 3), bool)
    while len(coeffs) < max_planes and free.sum() >= min_area and misses < 4:
        free_idx = np.flatnonzero(free)
        best = _ransac_round(u, v, d, free_idx, free, (h, w), rng, tolerance=tolerance, hypotheses=hypotheses,
                             window=window, score_n=score_n)
        keep = None
        if best is not None:
            inl = np.zeros(h * w, bool)
            inl[free_idx] = np.abs(best[0] * u[free_idx] + best[1] * v[free_idx] + best[2] - d[free_idx]) <= tolerance
            cc, _ = ndimage.label(inl.reshape(h, w), structure=eight)
            sizes = np.bincount(cc.ravel())
            sizes[0] = 0
            big = np.flatnonzero(sizes >= min_area)
            if len(big):
                keep = np.isin(cc.ravel(), big)
        if keep is None:
            misses += 1                                                 # a fresh draw may still find one
            continue
        misses = 0
        coef = _lstsq(u[keep], v[keep], d[keep])
        labels[keep] = len(coeffs)
        free.ravel()[keep] = False
        coeffs.append(coef)
    C = np.array(coeffs, float).reshape(-1, 3)
    labels = _assign(labels.reshape(h, w), C, d2, valid, tolerance)
    return PlaneFit(C, labels, _dense(labels, C, d2, valid))


def _plane_at(C, labels, rows, cols):
    c = C[np.maximum(labels, 0)]
    return c[..., 0] * cols + c[..., 1] * rows + c[..., 2]


def _assign(labels, C, d, valid, tolerance):
    """Kept pixels off every plane join their nearest plane pixel's plane where it fits."""
    from scipy import ndimage
    if not len(C):
        return labels
    far = labels < 0
    idx = ndimage.distance_transform_edt(far, return_distances=False, return_indices=True)
    near = labels[tuple(idx)]
    rows, cols = np.mgrid[0:labels.shape[0], 0:labels.shape[1]]
    fits = far & valid & (np.abs(_plane_at(C, near, rows, cols) - np.where(valid, d, 0)) <= tolerance)
    return np.where(fits, near, labels)


def _dense(labels, C, d, valid):
    """The dense proxy disparity; holes filled from the farther of their row neighbours."""
    h, w = labels.shape
    rows, cols = np.mgrid[0:h, 0:w]
    lo, hi = float(np.min(d[valid])), float(np.max(d[valid]))
    base = np.where(valid, d, np.nan)
    if len(C):
        base = np.where(labels >= 0, np.clip(_plane_at(C, labels, rows, cols), lo, hi), base)
    hole = ~np.isfinite(base)
    if not hole.any():
        return base
    # nearest non-hole column to the left / right of each pixel on its row
    col = np.arange(w)[None, :]
    left = np.maximum.accumulate(np.where(~hole, col, -1), axis=1)
    right = np.minimum.accumulate(np.where(~hole, col, w)[:, ::-1], axis=1)[:, ::-1]
    cands, labs = [], []
    for nb in (left, right):
        ok = (nb >= 0) & (nb < w)
        nbc = np.clip(nb, 0, w - 1)
        lab = np.where(ok, labels[rows, nbc], -1)
        val = np.where(lab >= 0, _plane_at(C, lab, rows, cols) if len(C) else np.nan, base[rows, nbc])
        cands.append(np.where(ok, np.clip(val, lo, hi), np.inf))
        labs.append(lab)
    pick_right = cands[1] < cands[0]
    fill = np.where(pick_right, cands[1], cands[0])
    labels[hole] = np.where(pick_right, labs[1], labs[0])[hole]
    out = np.where(hole, fill, base)
    rest = ~np.isfinite(out)                                            # rows with no pixel at all
    if rest.any():
        from scipy import ndimage
        ii = ndimage.distance_transform_edt(rest, return_distances=False, return_indices=True)
        out = out[tuple(ii)]
        labels[rest] = labels[tuple(ii)][rest]
    return out
