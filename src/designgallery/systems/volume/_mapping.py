"""The mappings of the two systems as single numba calls: tables → compositing → YUV.

Which bins the precomputed samples fall in does not depend on the transfer function, so
the samples' bins are renumbered once into the sorted list of the bins used (a few
hundred of 1024–2048), and where each used row falls on the transfer function (the
``*_positions`` of ``_transfer``) is computed once per data set too.

``*_fast`` composite the precomputed samples of the output rays (``_render.cast_samples``)
and build each table row only when a composited sample first reads it: with early ray
termination an evaluation reads about a fifth of the samples and a quarter of the rows.
``*_plain`` build the whole table (``_transfer.*_rows_into``) and sample the rays afresh
for every input (the baseline the benchmark compares to). Both give identical numbers,
bit for bit: the lazy rows use the table kernels' arithmetic in the same order.

One call per batch does everything, with no Python, allocation or array view per input
(the evolution of fig. 4 evaluates one input vector at a time).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ._render import _cast_ray, over
from ._transfer import _WORK, _protein_curve_into, ct_rows_into, halvings, protein_rows_into, step_alpha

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


@njit(cache=True, inline="always")
def _plain_buffers(B, P, n_rows, n_work):
    """The plain paths' output ``(B, 3P)``, table ``(n_rows, 4)``, table workspace and pixel."""
    return np.empty((B, 3 * P)), np.empty((n_rows, 4), np.float32), np.empty(n_work), np.empty(3)


@njit(cache=True, inline="always")
def _cast_yuv(tab, vol, sp, ext, step, lo, inv_w, bmax, shade, O, D, t_min, bg, px, out_row):
    """YUV of every ray ``(O, D)`` sampled afresh through table ``tab``, into ``out_row``."""
    for p in range(O.shape[0]):
        _cast_ray(tab, vol, sp, ext, step, lo, inv_w, bmax, shade, O[p], D[p], t_min, bg, px)
        _px32(px)
        _yuv_into(px, out_row, 3 * p)


@njit(cache=True, inline="always")
def _pixels_lazy(A, bounds, pv, pj, pf, r, colours, tab, stamp, i, starts, bins, dif, spec, t_min, bg, out):
    """YUV of the precomputed rays into ``out[i]``, on a table whose rows are made when first read.

    Row ``b`` is valid for evaluation ``i`` when ``stamp[b] == i``; otherwise it is built
    first, with the arithmetic of ``_transfer.*_rows_into`` for one row (``A`` the opacity at the
    points ``(pj, pf)`` interpolate, ``bounds`` the colour subrange boundaries). Rays
    stop early (here usually after a fifth of their samples), so an evaluation builds
    only the few dozen rows it reads, not every row the rays could reach. Compositing is
    ``_render._composite_ray``'s arithmetic without its ``if a > 0`` (a zero opacity adds
    exact zeros and leaves ``T``, so the numbers are the same, minus a mispredicted
    branch), then ``_px32`` and ``_yuv_into``. Everything is inlined and writes by
    index: views and calls per ray cost more than the rays here.
    """
    nb = bounds.shape[0]
    kh = halvings(r)
    for p in range(starts.shape[0] - 1):
        red = 0.0
        g = 0.0
        bl = 0.0
        T = 1.0
        for s in range(starts[p], starts[p + 1]):
            b = bins[s]
            if stamp[b] != i:
                j = pj[b]
                c0 = A[j]
                y = min(max(c0 + pf[b] * (A[j + 1] - c0), 0.0), 1.0)
                a = step_alpha(y, r, kh)
                v = pv[b]
                k = 0
                for q in range(nb):
                    if v >= bounds[q]:
                        k += 1
                tab[b, 0] = a * colours[k, 0]
                tab[b, 1] = a * colours[k, 1]
                tab[b, 2] = a * colours[k, 2]
                tab[b, 3] = a
                stamp[b] = i
            red, g, bl, T = over(red, g, bl, T, tab, b, dif[s], spec[s])
            if T < t_min:
                break
        # _px32 then _yuv_into
        rr = min(max(np.float64(np.float32(red + T * bg[0])), 0.0), 1.0)
        gg = min(max(np.float64(np.float32(g + T * bg[1])), 0.0), 1.0)
        bb = min(max(np.float64(np.float32(bl + T * bg[2])), 0.0), 1.0)
        yy = 0.299 * rr + 0.587 * gg + 0.114 * bb
        out[i, 3 * p] = yy
        out[i, 3 * p + 1] = 0.492 * (bb - yy)
        out[i, 3 * p + 2] = 0.877 * (rr - yy)


@njit(cache=True)
def protein_map_fast(X, pv, pj, pf, w, step_ratio, colours, starts, bins, dif, spec, t_min, bg):
    B = X.shape[0]
    P = starts.shape[0] - 1
    out = np.empty((B, 3 * P))
    tab = np.empty((pv.shape[0], 4), np.float32)
    stamp = np.full(pv.shape[0], -1, np.int64)
    xs = np.empty(10)
    ys = np.empty(10)
    curve = np.zeros(258)  # [256], [257] stay 0: the background rows (_transfer.FLOOR_ROW)
    tmp = np.empty(256)
    row = np.empty(X.shape[1])
    bps = np.empty(5)
    for i in range(B):
        for k in range(X.shape[1]):
            row[k] = X[i, k]
        for k in range(5):
            bps[k] = X[i, 18 + k]
        _protein_curve_into(row, w, xs, ys, curve[:256], tmp)
        _pixels_lazy(curve, bps, pv, pj, pf, step_ratio, colours, tab, stamp, i, starts, bins, dif, spec, t_min, bg,
                     out)
    return out


@njit(cache=True)
def ct_map_fast(X, pv, pj, pt, thresholds, step_ratio, colours, starts, bins, dif, spec, t_min, bg):
    B = X.shape[0]
    P = starts.shape[0] - 1
    m = X.shape[1]
    out = np.empty((B, 3 * P))
    tab = np.empty((pv.shape[0], 4), np.float32)
    stamp = np.full(pv.shape[0], -1, np.int64)
    y = np.zeros(m + 3)  # [m + 1], [m + 2] stay 0: the background rows (_transfer.ct_positions)
    for i in range(B):
        for k in range(m):
            y[k] = X[i, k]
        y[m] = X[i, m - 1]
        _pixels_lazy(y, thresholds, pv, pj, pt, step_ratio, colours, tab, stamp, i, starts, bins, dif, spec, t_min, bg,
                     out)
    return out


@njit(cache=True)
def protein_map_plain(X, pv, pj, pf, w, step_ratio, colours, vol, sp, ext, step, lo, inv_w, bmax, shade, O, D,
                      t_min, bg):
    out, tab, work, px = _plain_buffers(X.shape[0], O.shape[0], pv.shape[0], _WORK + pv.shape[0])
    for i in range(X.shape[0]):
        protein_rows_into(X[i], pv, pj, pf, w, step_ratio, colours, work, tab)
        _cast_yuv(tab, vol, sp, ext, step, lo, inv_w, bmax, shade, O, D, t_min, bg, px, out[i])
    return out


@njit(cache=True)
def ct_map_plain(X, pv, pj, pt, thresholds, step_ratio, colours, vol, sp, ext, step, lo, inv_w, bmax, shade, O, D,
                 t_min, bg):
    out, tab, work, px = _plain_buffers(X.shape[0], O.shape[0], pv.shape[0], X.shape[1] + 3 + pv.shape[0])
    for i in range(X.shape[0]):
        ct_rows_into(X[i], pv, pj, pt, thresholds, step_ratio, colours, work, tab)
        _cast_yuv(tab, vol, sp, ext, step, lo, inv_w, bmax, shade, O, D, t_min, bg, px, out[i])
    return out
