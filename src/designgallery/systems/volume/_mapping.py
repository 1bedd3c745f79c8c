"""The mappings of the two systems as single numba calls: tables → compositing → YUV.

The fast kernels also build only the table rows the output rays use: which bins the
precomputed samples fall in does not depend on the transfer function either, so the
samples' bins are renumbered once into the sorted list ``idx`` of the bins used
(a few hundred of 1024–2048) and each evaluation fills just those rows.

One call per batch does everything, so the per-evaluation cost is the table build and the
look-ups, with no Python or array-allocation overhead per row (the evolution of fig. 4
evaluates one input vector at a time). Each row's table is built into one reused buffer.

``*_fast`` composite the precomputed samples of the output rays (``_render.cast_samples``);
``*_plain`` build the whole table and sample the rays afresh for every row (the baseline
the benchmark compares to; ``idx`` is then all bins).
Both give identical numbers.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ._render import _cast_ray, _composite_ray
from ._transfer import ct_rows_into, protein_rows_into

__all__ = ["protein_map_fast", "protein_map_plain", "ct_map_fast", "ct_map_plain"]


@njit(cache=True)
def _yuv_into(px, out, o):
    r = min(max(px[0], 0.0), 1.0)
    g = min(max(px[1], 0.0), 1.0)
    b = min(max(px[2], 0.0), 1.0)
    y = 0.299 * r + 0.587 * g + 0.114 * b
    out[o] = y
    out[o + 1] = 0.492 * (b - y)
    out[o + 2] = 0.877 * (r - y)


@njit(cache=True)
def _px32(px):
    # the image paths store float32 pixels; round the same way so map == YUV(image pixels)
    px[0] = np.float32(px[0])
    px[1] = np.float32(px[1])
    px[2] = np.float32(px[2])


@njit(cache=True)
def protein_map_fast(X, pv, pj, pf, w, step_ratio, colours, starts, bins, dif, spec, t_min, bg):
    B = X.shape[0]
    P = starts.shape[0] - 1
    out = np.empty((B, 3 * P))
    tab = np.empty((pv.shape[0], 4), np.float32)
    work = np.empty(537 + pv.shape[0])  # = _transfer.protein_work(len(pv))
    px = np.empty(3)
    for i in range(B):
        protein_rows_into(X[i], pv, pj, pf, w, step_ratio, colours, work, tab)
        for p in range(P):
            _composite_ray(tab, bins, dif, spec, starts[p], starts[p + 1], t_min, bg, px)
            _px32(px)
            _yuv_into(px, out[i], 3 * p)
    return out


@njit(cache=True)
def ct_map_fast(X, pv, pj, pt, thresholds, step_ratio, colours, starts, bins, dif, spec, t_min, bg):
    B = X.shape[0]
    P = starts.shape[0] - 1
    out = np.empty((B, 3 * P))
    tab = np.empty((pv.shape[0], 4), np.float32)
    work = np.empty(X.shape[1] + 1 + pv.shape[0])
    px = np.empty(3)
    for i in range(B):
        ct_rows_into(X[i], pv, pj, pt, thresholds, step_ratio, colours, work, tab)
        for p in range(P):
            _composite_ray(tab, bins, dif, spec, starts[p], starts[p + 1], t_min, bg, px)
            _px32(px)
            _yuv_into(px, out[i], 3 * p)
    return out


@njit(cache=True)
def protein_map_plain(X, pv, pj, pf, w, step_ratio, colours, vol, sp, ext, step, lo, inv_w, bmax, shade, O, D,
                      t_min, bg):
    B = X.shape[0]
    P = O.shape[0]
    out = np.empty((B, 3 * P))
    tab = np.empty((pv.shape[0], 4), np.float32)
    work = np.empty(537 + pv.shape[0])
    px = np.empty(3)
    for i in range(B):
        protein_rows_into(X[i], pv, pj, pf, w, step_ratio, colours, work, tab)
        for p in range(P):
            _cast_ray(tab, vol, sp, ext, step, lo, inv_w, bmax, shade, O[p], D[p], t_min, bg, px)
            _px32(px)
            _yuv_into(px, out[i], 3 * p)
    return out


@njit(cache=True)
def ct_map_plain(X, pv, pj, pt, thresholds, step_ratio, colours, vol, sp, ext, step, lo, inv_w, bmax, shade, O, D,
                 t_min, bg):
    B = X.shape[0]
    P = O.shape[0]
    out = np.empty((B, 3 * P))
    tab = np.empty((pv.shape[0], 4), np.float32)
    work = np.empty(X.shape[1] + 1 + pv.shape[0])
    px = np.empty(3)
    for i in range(B):
        ct_rows_into(X[i], pv, pj, pt, thresholds, step_ratio, colours, work, tab)
        for p in range(P):
            _cast_ray(tab, vol, sp, ext, step, lo, inv_w, bmax, shade, O[p], D[p], t_min, bg, px)
            _px32(px)
            _yuv_into(px, out[i], 3 * p)
    return out
