"""The output vector of Marks et al. (1997, §2.1): eq. 1 on thumbnail luminances.

Luminances of the 32×25 thumbnail and of its filtered 1/16 and 1/256 versions, weighted
by f(ρ), concatenated, so that the plain L1 (Manhattan) distance between two output
vectors *is* eq. 1 — built by the core's :func:`designgallery.metrics.multiresolution`
(4×4 box pyramid 32×25 → 8×7 → 2×2, default f(ρ) = ρ^-0.9): 860 values.
"""
from __future__ import annotations

import numpy as np

from ...metrics import luminance, multiresolution

__all__ = ["luminance", "output_vectors", "mean_luminance_functional"]


def output_vectors(thumbs_rgb: np.ndarray, levels: int = 3, weights=None) -> np.ndarray:
    """Linear RGB thumbnails ``(b, 25, 32, 3)`` → eq. 1 output vectors ``(b, k)``."""
    return np.asarray(multiresolution(luminance(thumbs_rgb), levels=levels, weights=weights), float)


def mean_luminance_functional(shape, levels: int = 3, weights=None) -> np.ndarray:
    """The vector c ``(k,)`` with ``output · c`` = the thumbnail's mean luminance.

    Eq. 1's output is linear in the thumbnail, Y = M · vec(image); c solves Mᵀ c = 1/n in
    the least-squares sense (exactly, since the full-resolution level is a scaled copy of
    the image), so the dim-light cutoff needs no knowledge of the output's layout.
    """
    n = int(np.prod(shape))
    M = multiresolution(np.eye(n).reshape(n, *shape), levels=levels, weights=weights)   # (n, k) = Mᵀ
    c, *_ = np.linalg.lstsq(M, np.full(n, 1.0 / n), rcond=None)
    return c
