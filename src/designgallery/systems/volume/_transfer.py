"""Transfer functions of the two volume systems (Marks et al. 1997, §3.1 and §3.4).

Both are turned into per-image *look-up tables* over ``n_bins`` equally spaced data values
``v_b = lo + b (hi - lo) / (n_bins - 1)``: row ``b`` holds ``(α c_r, α c_g, α c_b, α)``, the
opacity-weighted colour and the opacity of one ray step. A sample of value ``v`` uses bin
``round((v - lo) / (hi - lo) · (n_bins - 1))``. The renderer only reads these tables, so
rendering an image for a new transfer function is a table build plus compositing.

Protein (23 inputs)
    The opacity is a polyline through 8 free control points ``(x_i, y_i)`` (inputs 0..15,
    sorted by x) and the two ends ``(0, y_lo)``, ``(255, y_hi)`` (inputs 16, 17), sampled
    at the 256 integer points of its axis and low-pass filtered (§3.1) by a triangle filter
    of half-width ``w`` (two passes of a ``2w+1``-wide moving average, edges replicated).
    Five breakpoints ``b_1..b_5`` (inputs 18..22, sorted) split the axis into six subranges
    coloured red, yellow, green, cyan, blue, magenta; a point on a breakpoint belongs to
    the upper subrange. The paper counts 23 inputs but names only 16 + 5; the two end
    heights are our reading of the other two. The axis is the data's value range [0, 255]
    warped by its histogram (``_histogram.histogram_warp``; the identity without a warp),
    and values at or below the background floor read two entries kept at 0 after the curve
    (``FLOOR_ROW``): they are transparent whatever the input vector.
CT (12 inputs)
    The opacity is the polyline through 12 control points at fixed positions (three
    spread inside each tissue class) whose heights are the inputs; no filtering. Colours
    are fixed per tissue class (air, fat, muscle/soft tissue, bone), the classes being
    value intervals split at three boundaries (HU −200, −30, 150 by default, or found in
    the data's histogram); values at or below the air floor read two heights kept at 0.

Opacities ``y`` are per unit length (one ``unit`` of distance, the smallest voxel size);
a ray step of length ``s`` uses ``α = 1 − (1 − y)^(s/unit)`` so images do not depend on the
step size.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["PROTEIN_COLOURS", "PROTEIN_COLOUR_NAMES", "CT_COLOURS", "CT_CLASSES", "lowpass",
           "protein_opacity", "protein_bands", "protein_positions", "protein_work", "protein_rows_into",
           "protein_tables_at", "protein_tables", "ct_control_x", "ct_opacity", "ct_positions", "ct_rows_into",
           "ct_tables_at", "ct_tables", "bin_values"]

PROTEIN_COLOUR_NAMES = ("red", "yellow", "green", "cyan", "blue", "magenta")
PROTEIN_COLOURS = np.array([[1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1], [1, 0, 1]], np.float64)

CT_CLASSES = ("air", "fat", "muscle", "bone")
#: conventional display colours: air pale blue, fat yellow, muscle/soft tissue red, bone ivory
CT_COLOURS = np.array([[0.55, 0.7, 0.9], [0.95, 0.8, 0.45], [0.8, 0.25, 0.2], [1.0, 0.97, 0.88]], np.float64)


def bin_values(lo: float, hi: float, n_bins: int) -> np.ndarray:
    """Data values ``(n_bins,)`` at the table bins."""
    return lo + np.arange(n_bins) * ((hi - lo) / (n_bins - 1))


# -- protein ----------------------------------------------------------------------------

@njit(cache=True)
def _moving_average_into(a, w, out):
    """Centred moving average of width ``2w+1`` with edges replicated, O(n) by running sum.

    (Direct vectorised sums over a padded copy, and four interleaved running sums, were
    both measured slower here for w = 6.)
    """
    n = a.shape[0]
    s = 0.0
    for k in range(-w, w + 1):
        s += a[min(max(k, 0), n - 1)]
    inv = 1.0 / (2 * w + 1)
    for i in range(n):
        out[i] = s * inv
        s += a[min(i + w + 1, n - 1)] - a[max(i - w, 0)]


@njit(cache=True)
def lowpass(a, w):
    """Triangle low-pass filter of half-width ``w`` (two moving averages); ``w = 0`` is identity."""
    if w <= 0:
        return a.copy()
    tmp = np.empty(a.shape[0])
    out = np.empty(a.shape[0])
    _moving_average_into(a, w, tmp)
    _moving_average_into(tmp, w, out)
    return out


@njit(cache=True)
def _sort_into(v, out):
    for i in range(v.shape[0]):  # insertion sort: 5 or 8 values
        t = v[i]
        j = i - 1
        while j >= 0 and out[j] > t:
            out[j + 1] = out[j]
            j -= 1
        out[j + 1] = t


@njit(cache=True)
def _protein_curve_into(row, w, xs, ys, curve, tmp):
    """Filtered opacity at the 256 integer data values of one 23-vector ``row``, into ``curve``.

    ``xs``, ``ys`` (10,) and ``tmp`` (256,) are scratch. The polyline
    is filled segment by segment (a vectorisable loop each); value ``v`` lies on the first
    segment whose right end is ``>= v``. Its heights are in [0, 1] and the filter is a
    convex combination, so the result stays in [0, 1].
    """
    xs[0], ys[0] = 0.0, row[16]
    for i in range(8):  # the 8 control points in stable order of x, into xs[1..8], by rank
        x = row[2 * i]  # (branch-free counting: 30 % faster than an insertion sort on random inputs)
        r = 1
        for k in range(i):
            r += row[2 * k] <= x
        for k in range(i + 1, 8):
            r += row[2 * k] < x
        xs[r] = x
        ys[r] = row[2 * i + 1]
    xs[9], ys[9] = 255.0, row[17]
    v0 = 0
    for j in range(9):
        x0, x1, y0, y1 = xs[j], xs[j + 1], ys[j], ys[j + 1]
        v1 = 256 if j == 8 else min(int(x1) + 1, 256)  # integers v <= x1 (x1 >= 0)
        dx = x1 - x0
        dy = y1 - y0
        if dx <= 0.0:
            for v in range(v0, v1):
                curve[v] = y1
        else:
            for v in range(v0, v1):
                curve[v] = y0 + (v - x0) / dx * dy
        v0 = max(v0, v1)
    if w > 0:
        _moving_average_into(curve, w, tmp)
        _moving_average_into(tmp, w, curve)


@njit(cache=True)
def _protein_curve(row, w):
    """Filtered opacity at the 256 integer data values for one 23-vector ``row``."""
    curve = np.empty(256)
    _protein_curve_into(row, w, np.empty(10), np.empty(10), curve, np.empty(256))
    for v in range(256):
        curve[v] = min(max(curve[v], 0.0), 1.0)
    return curve


@njit(cache=True)
def halvings(r):
    """``k`` when the step ratio ``r = 2^-k`` (k = 1..8), else 0: then ``(1 − y)^r`` is ``k``
    square roots, several times faster than ``pow`` (the default opacity unit is a
    power-of-two multiple of the step for this reason)."""
    k = 0
    q = r
    while k < 8 and q < 1.0:
        q *= 2.0
        k += 1
    return k if q == 1.0 and k > 0 else 0


@njit(cache=True, inline="always")
def step_alpha(y, r, k):
    """Opacity of one ray step of ``r`` unit lengths, ``1 − (1 − y)^r``; ``k = halvings(r)``."""
    if k > 0:
        t = 1.0 - y
        for _ in range(k):
            t = math.sqrt(t)
        return 1.0 - t
    if r == 1.0:
        return y
    return 1.0 - (1.0 - y) ** r


@njit(cache=True)
def _alpha_into(a, r):
    """Opacity of one ray step of ``r`` unit lengths, in place: ``a ← 1 − (1 − a)^r``.

    ``r = 2^-k`` (the defaults: a half-voxel step, a power-of-two unit) is ``k`` square
    roots (:func:`step_alpha`); r = 1 the identity; otherwise ``pow`` per entry.
    """
    n = a.shape[0]
    k = halvings(r)
    if k > 0:
        for q in range(n):
            t = 1.0 - a[q]
            for _ in range(k):
                t = math.sqrt(t)
            a[q] = 1.0 - t
    elif r != 1.0:
        for q in range(n):
            a[q] = 1.0 - (1.0 - a[q]) ** r


@njit(cache=True)
def _first_at_least(v, q0, x):
    """First index ``q >= q0`` of the sorted ``v`` with ``v[q] >= x`` (``len(v)`` if none)."""
    lo, hi = q0, v.shape[0]
    while lo < hi:
        m = (lo + hi) >> 1
        if v[m] < x:
            lo = m + 1
        else:
            hi = m
    return lo


@njit(cache=True)
def _colour_rows(a, v, bounds, colours, out):
    """``out[q] = (a c_k, a)`` where ``k`` = number of ``bounds`` (sorted) ``<= v[q]`` (``v`` sorted)."""
    n = a.shape[0]
    q = 0
    nb = bounds.shape[0]
    for k in range(nb + 1):
        e = n if k == nb else _first_at_least(v, q, bounds[k])
        c0, c1, c2 = colours[k, 0], colours[k, 1], colours[k, 2]
        for i in range(q, e):
            ai = a[i]
            out[i, 0] = ai * c0
            out[i, 1] = ai * c1
            out[i, 2] = ai * c2
            out[i, 3] = ai
        q = max(q, e)


def protein_positions(idx, n_bins: int, floor: float | None = None, warp=None):
    """Where the table rows ``idx`` (sorted bin numbers) fall on the 256-point curve.

    The row's table value is ``u = idx · 255 / (n_bins − 1)``; its curve coordinate is
    ``v = t(u)`` for the monotone ``warp = (knots_u, knots_t)`` (``_histogram.histogram_warp``;
    identity when None). Returns ``(v, j, f)``: ``v``, the curve index ``j = min(⌊v⌋, 254)``
    and the fraction ``f = v − j``. Rows at or below ``floor`` (the background) get
    ``(0, FLOOR_ROW, 0)``: they read the two zero entries after the curve, so their
    opacity is 0 whatever the input vector. They depend only on the bins, so a system
    computes them once per data set (for the bins its rays use).
    """
    u = np.asarray(idx, np.int64) * (255.0 / (n_bins - 1))
    v = u if warp is None else np.interp(u, warp[0], warp[1])
    j = np.minimum(v.astype(np.int64), 254)
    f = v - j
    if floor is not None:
        fog = u <= floor
        v, j, f = np.where(fog, 0.0, v), np.where(fog, FLOOR_ROW, j), np.where(fog, 0.0, f)
    return v, j, f


#: where the background rows of :func:`protein_positions` read: two entries kept at 0 after the curve
FLOOR_ROW = 256
_WORK = 539  # protein scratch before the per-row opacities: xs 10, ys 10, bps 5, curve 258, tmp 256


def protein_work(n_rows: int) -> np.ndarray:
    """Scratch buffer for :func:`protein_rows_into` (allocated once per batch)."""
    return np.empty(_WORK + n_rows)  # xs, ys, bps, curve (+2 zeros), tmp, then a (n_rows)


@njit(cache=True)
def protein_rows_into(row, pv, pj, pf, w, step_ratio, colours, work, out):
    """Fill ``out`` ``(len(pv), 4)`` with the table rows at positions ``(pv, pj, pf)``
    (:func:`protein_positions`, ``pv`` sorted) of one protein input vector ``row`` (23,).

    The filtered curve is built at the 256 integer values, linearly interpolated at each
    row, corrected for the step length and coloured by subrange; ``work`` is
    :func:`protein_work` scratch.
    """
    n = pv.shape[0]
    xs = work[0:10]
    ys = work[10:20]
    bps = work[20:25]
    curve = work[25:283]
    tmp = work[283:539]
    a = work[539:539 + n]
    _protein_curve_into(row, w, xs, ys, curve[:256], tmp)
    curve[256] = 0.0  # FLOOR_ROW: the background is transparent by construction
    curve[257] = 0.0
    for q in range(n):
        j = pj[q]
        c0 = curve[j]
        a[q] = min(max(c0 + pf[q] * (curve[j + 1] - c0), 0.0), 1.0)
    _alpha_into(a, step_ratio)
    _sort_into(row[18:23], bps)
    _colour_rows(a, pv, bps, colours, out)


@njit(cache=True)
def protein_tables_at(X, pv, pj, pf, w, step_ratio, colours):
    """Table rows ``(b, len(pv), 4)`` float32 at positions ``(pv, pj, pf)`` for a batch ``(b, 23)``."""
    out = np.empty((X.shape[0], pv.shape[0], 4), np.float32)
    work = np.empty(_WORK + pv.shape[0])  # = protein_work(len(pv))
    for i in range(X.shape[0]):
        protein_rows_into(X[i], pv, pj, pf, w, step_ratio, colours, work, out[i])
    return out


def protein_tables(X, n_bins, w, step_ratio, colours):
    """Look-up tables ``(b, n_bins, 4)`` float32 for a batch ``(b, 23)`` of protein inputs (layout above)."""
    return protein_tables_at(np.ascontiguousarray(X, np.float64), *protein_positions(np.arange(n_bins), n_bins),
                             int(w), float(step_ratio), colours)


def protein_opacity(x, width: int = 6, at=None) -> np.ndarray:
    """Filtered opacity of one protein input vector, at the 256 integer values or at ``at``."""
    curve = _protein_curve(np.asarray(x, np.float64), int(width))
    if at is None:
        return curve
    return np.interp(np.asarray(at, float), np.arange(256.0), curve)


def protein_bands(x, at) -> np.ndarray:
    """Colour subrange index 0..5 of the data values ``at`` for one protein input vector."""
    bps = np.sort(np.asarray(x, float)[18:23])
    return np.searchsorted(bps, np.asarray(at, float), side="right")


# -- CT ---------------------------------------------------------------------------------

def ct_control_x(thresholds=(-200.0, -30.0, 150.0), lo: float = -1000.0, hi: float = 1500.0) -> np.ndarray:
    """The 12 fixed HU positions: three per tissue class, at 1/6, 1/2, 5/6 of its interval."""
    edges = [lo, *thresholds, hi]
    xs = []
    for a, b in zip(edges[:-1], edges[1:]):
        xs += [a + (b - a) * f for f in (1 / 6, 1 / 2, 5 / 6)]
    return np.array(xs)


@njit(cache=True)
def ct_positions(idx, xs, lo, hi, n_bins, floor=-np.inf):
    """Where the table rows ``idx`` (sorted bin numbers) fall on the CT polyline ``xs`` (12,).

    Returns ``(v, j, t)``: the value ``v = lo + idx (hi − lo)/(n_bins − 1)``, its segment
    ``j`` and the fraction ``t = (v − x_j)/(x_{j+1} − x_j)``, so the opacity is
    ``y_j + t (y_{j+1} − y_j)``; values left of ``x_0`` get ``(0, 0)`` and values right of
    the last point ``(11, 0)`` (the heights are padded with a copy of the last). Values at
    or below ``floor`` (the air outside the body) get ``(n + 1, 0)``: they read two heights
    kept at 0 after the pad, so they are transparent whatever the input vector. They do
    not depend on the heights, so a system computes them once per data set.
    """
    m = idx.shape[0]
    v = np.empty(m)
    jj = np.empty(m, np.int64)
    t = np.empty(m)
    scale = (hi - lo) / (n_bins - 1)
    n = xs.shape[0]
    j = 0  # segment of the polyline, walked as v increases
    for q in range(m):
        v[q] = lo + idx[q] * scale
        while j < n - 1 and v[q] > xs[j + 1]:
            j += 1
        if v[q] <= floor:
            jj[q], t[q] = n + 1, 0.0
        elif v[q] <= xs[0]:
            jj[q], t[q] = 0, 0.0
        elif v[q] >= xs[n - 1]:
            jj[q], t[q] = n - 1, 0.0
        else:
            jj[q], t[q] = j, (v[q] - xs[j]) / (xs[j + 1] - xs[j])
    return v, jj, t


@njit(cache=True)
def ct_rows_into(ys, pv, pj, pt, thresholds, step_ratio, colours, work, out):
    """Fill ``out`` ``(len(pv), 4)`` with the table rows at positions ``(pv, pj, pt)``
    (:func:`ct_positions`) of one CT input vector ``ys`` (12,); ``work`` is
    ``len(pv) + 15`` scratch."""
    n = pv.shape[0]
    m = ys.shape[0]
    y = work[0:m + 3]
    a = work[m + 3:m + 3 + n]
    for i in range(m):
        y[i] = ys[i]
    y[m] = ys[m - 1]
    y[m + 1] = 0.0  # the background rows
    y[m + 2] = 0.0
    for q in range(n):
        j = pj[q]
        a[q] = min(max(y[j] + pt[q] * (y[j + 1] - y[j]), 0.0), 1.0)
    _alpha_into(a, step_ratio)
    _colour_rows(a, pv, thresholds, colours, out)


@njit(cache=True)
def ct_tables_at(Y, pv, pj, pt, thresholds, step_ratio, colours):
    """Table rows ``(b, len(pv), 4)`` float32 at positions ``(pv, pj, pt)`` for a batch ``(b, 12)``."""
    out = np.empty((Y.shape[0], pv.shape[0], 4), np.float32)
    work = np.empty(Y.shape[1] + 3 + pv.shape[0])
    for i in range(Y.shape[0]):
        ct_rows_into(Y[i], pv, pj, pt, thresholds, step_ratio, colours, work, out[i])
    return out


def ct_tables(Y, xs, thresholds, lo, hi, n_bins, step_ratio, colours, floor=-np.inf):
    """Look-up tables ``(b, n_bins, 4)`` float32 for a batch ``(b, 12)`` of CT opacity heights."""
    pos = ct_positions(np.arange(n_bins), np.asarray(xs, np.float64), float(lo), float(hi), int(n_bins),
                       float(floor))
    return ct_tables_at(np.ascontiguousarray(Y, np.float64), *pos, np.asarray(thresholds, np.float64),
                        float(step_ratio), colours)


def ct_opacity(y, xs, at) -> np.ndarray:
    """CT opacity at the HU values ``at`` (the 12-point polyline, clipped to [0, 1])."""
    return np.clip(np.interp(np.asarray(at, float), np.asarray(xs, float), np.asarray(y, float)), 0, 1)
