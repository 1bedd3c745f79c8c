"""The output vector of Marks et al. (1997, §2.1): eq. 1 on thumbnail luminances.

Luminances of the 32×25 thumbnail and of its filtered 1/16 and 1/256 versions, weighted
by f(ρ), concatenated, so that the plain L1 (Manhattan) distance between two output
vectors *is* eq. 1. The core helper ``designgallery.metrics.multiresolution`` does the
filtering and weighting; the fallback below (same contract: 4×4 box filtering per level,
partial blocks at the edges averaged over what they cover, f = 1, 0.8, 0.64) is used only
while that helper is not importable.
"""
from __future__ import annotations

import numpy as np

__all__ = ["luminance", "output_vectors", "mean_luminance_functional"]

REC709 = np.array([0.2126, 0.7152, 0.0722])


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of linear RGB ``(..., 3)`` → ``(...)``."""
    try:
        from designgallery.metrics import luminance as core
        return np.asarray(core(rgb))
    except ImportError:
        return np.asarray(rgb, float) @ REC709


def _fallback(images, levels=3, weights=None):
    images = np.asarray(images, float)
    w = weights if weights is not None else [0.8 ** i for i in range(levels)]
    out, cur = [], images
    for lev in range(levels):
        out.append(w[lev] * cur.reshape(len(cur), -1))
        b, h, wd = cur.shape
        H, W = -(-h // 4), -(-wd // 4)
        pad = np.full((b, H * 4, W * 4), np.nan)
        pad[:, :h, :wd] = cur
        cur = np.nanmean(pad.reshape(b, H, 4, W, 4), axis=(2, 4))
    return np.concatenate(out, axis=1)


def multiresolution(images, levels=3, weights=None):
    try:
        from designgallery.metrics import multiresolution as core
    except ImportError:
        core = _fallback
    return np.asarray(core(images, levels=levels, weights=weights), float)


def output_vectors(thumbs_rgb: np.ndarray, levels: int = 3, weights=None) -> np.ndarray:
    """Linear RGB thumbnails ``(b, 25, 32, 3)`` → eq. 1 output vectors ``(b, k)``."""
    return multiresolution(luminance(thumbs_rgb), levels=levels, weights=weights)


def mean_luminance_functional(shape, levels: int = 3, weights=None) -> np.ndarray:
    """The vector c ``(k,)`` with ``output · c`` = the thumbnail's mean luminance.

    Eq. 1's output is linear in the thumbnail, Y = M · vec(image); c solves Mᵀ c = 1/n in
    the least-squares sense (exactly, since the full-resolution level is a scaled copy of
    the image), so the dim-light cutoff needs no knowledge of the helper's layout.
    """
    n = int(np.prod(shape))
    M = multiresolution(np.eye(n).reshape(n, *shape), levels=levels, weights=weights)   # (n, k) = Mᵀ
    c, *_ = np.linalg.lstsq(M, np.full(n, 1.0 / n), rcond=None)
    return c
