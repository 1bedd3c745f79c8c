"""Transfer functions of the two volume systems (Marks et al. 1997, §3.1 and §3.4).

Both are turned into per-image *look-up tables* over ``n_bins`` equally spaced data values
``v_b = lo + b (hi - lo) / (n_bins - 1)``: row ``b`` holds ``(α c_r, α c_g, α c_b, α)``, the
opacity-weighted colour and the opacity of one ray step. A sample of value ``v`` uses bin
``round((v - lo) / (hi - lo) · (n_bins - 1))``. The renderer only reads these tables, so
rendering an image for a new transfer function is a table build plus compositing.

Protein (23 inputs)
    The opacity over data values [0, 255] is a polyline through 8 free control points
    ``(x_i, y_i)`` (inputs 0..15, sorted by x) and the two ends ``(0, y_lo)``,
    ``(255, y_hi)`` (inputs 16, 17), sampled at the 256 integer values and low-pass
    filtered (§3.1) by a triangle filter of half-width ``w`` (two passes of a ``2w+1``-wide
    moving average, edges replicated). Five breakpoints ``b_1..b_5`` (inputs 18..22,
    sorted) split [0, 255] into six subranges coloured red, yellow, green, cyan, blue,
    magenta; a value equal to a breakpoint belongs to the upper subrange. The paper counts
    23 inputs but names only 16 + 5; the two end heights are our reading of the other two.
CT (12 inputs)
    The opacity is the polyline through 12 control points at fixed HU positions (three
    spread inside each tissue class) whose heights are the inputs; no filtering. Colours
    are fixed per tissue class (air, fat, muscle/soft tissue, bone), the classes being
    HU intervals split at the thresholds (−200, −30, 150 by default; from the histogram
    in ``shared/data/README.md``).

Opacities ``y`` are per unit length (one ``unit`` of distance, the smallest voxel size);
a ray step of length ``s`` uses ``α = 1 − (1 − y)^(s/unit)`` so images do not depend on the
step size.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["PROTEIN_COLOURS", "PROTEIN_COLOUR_NAMES", "CT_COLOURS", "CT_CLASSES", "lowpass",
           "protein_opacity", "protein_bands", "protein_tables", "ct_control_x", "ct_opacity", "ct_tables",
           "bin_values"]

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
    """Centred moving average of width ``2w+1`` with edges replicated, O(n) by running sum."""
    n = a.shape[0]
    s = 0.0
    for k in range(-w, w + 1):
        s += a[min(max(k, 0), n - 1)]
    inv = 1.0 / (2 * w + 1)
    for i in range(n):
        out[i] = s * inv
        s += a[min(i + w + 1, n - 1)] - a[max(i - w, 0)]


@njit(cache=True)
def _moving_average(a, w):
    out = np.empty(a.shape[0])
    _moving_average_into(a, w, out)
    return out


@njit(cache=True)
def lowpass(a, w):
    """Triangle low-pass filter of half-width ``w`` (two moving averages); ``w = 0`` is identity."""
    if w <= 0:
        return a.copy()
    return _moving_average(_moving_average(a, w), w)


@njit(cache=True)
def _sorted_copy(v):
    out = v.copy()
    for i in range(1, out.shape[0]):  # insertion sort: 5 or 8 values
        t = out[i]
        j = i - 1
        while j >= 0 and out[j] > t:
            out[j + 1] = out[j]
            j -= 1
        out[j + 1] = t
    return out


@njit(cache=True)
def _protein_curve_into(row, w, xs, ys, curve, tmp):
    """Filtered opacity at the 256 integer data values of one 23-vector ``row``, into ``curve``.

    ``xs``, ``ys`` (10,) and ``tmp`` (256,) are scratch. The polyline's heights are in
    [0, 1] and the filter is a convex combination, so the result stays in [0, 1].
    """
    xs[0], ys[0] = 0.0, row[16]
    for i in range(8):  # stable insertion sort of the 8 control points by x into xs[1..8]
        x, y = row[2 * i], row[2 * i + 1]
        j = i
        while j > 0 and xs[j] > x:
            xs[j + 1], ys[j + 1] = xs[j], ys[j]
            j -= 1
        xs[j + 1], ys[j + 1] = x, y
    xs[9], ys[9] = 255.0, row[17]
    j = 0
    for v in range(256):  # walk the segments as v increases
        while j < 8 and v > xs[j + 1]:
            j += 1
        dx = xs[j + 1] - xs[j]
        curve[v] = ys[j + 1] if dx <= 0.0 else ys[j] + (v - xs[j]) / dx * (ys[j + 1] - ys[j])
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
def _alpha(y, r):
    """Opacity of one ray step of ``r`` unit lengths: ``1 − (1 − y)^r`` (fast for r = ½, 1)."""
    if r == 0.5:
        return 1.0 - math.sqrt(1.0 - y)
    if r == 1.0:
        return y
    return 1.0 - (1.0 - y) ** r


@njit(cache=True)
def _band(bps, v):
    k = 0
    for i in range(bps.shape[0]):
        if v >= bps[i]:
            k += 1
    return k


@njit(cache=True)
def protein_table_into(row, idx, n_bins, w, step_ratio, colours, out):
    """Fill ``out`` ``(len(idx), 4)`` with the table rows ``idx`` (sorted bin numbers; all of
    them for a full table) of one protein input vector ``row`` (23,)."""
    xs = np.empty(10)
    ys = np.empty(10)
    curve = np.empty(256)
    tmp = np.empty(256)
    _protein_curve_into(row, w, xs, ys, curve, tmp)
    bps = _sorted_copy(row[18:23])
    scale = 255.0 / (n_bins - 1)
    k = 0
    for q in range(idx.shape[0]):
        v = idx[q] * scale
        j = min(int(v), 254)
        f = v - j
        y = min(max(curve[j] + f * (curve[j + 1] - curve[j]), 0.0), 1.0)
        a = _alpha(y, step_ratio)
        while k < 5 and v >= bps[k]:
            k += 1
        out[q, 0] = a * colours[k, 0]
        out[q, 1] = a * colours[k, 1]
        out[q, 2] = a * colours[k, 2]
        out[q, 3] = a


@njit(cache=True)
def protein_tables(X, n_bins, w, step_ratio, colours):
    """Look-up tables ``(b, n_bins, 4)`` float32 for a batch ``(b, 23)`` of protein inputs (layout above)."""
    out = np.empty((X.shape[0], n_bins, 4), np.float32)
    idx = np.arange(n_bins)
    for i in range(X.shape[0]):
        protein_table_into(X[i], idx, n_bins, w, step_ratio, colours, out[i])
    return out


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
def ct_table_into(ys, idx, xs, thresholds, lo, hi, n_bins, step_ratio, colours, out):
    """Fill ``out`` ``(len(idx), 4)`` with the table rows ``idx`` (sorted bin numbers) of one
    CT input vector ``ys`` (12,)."""
    scale = (hi - lo) / (n_bins - 1)
    n = xs.shape[0]
    j = 0  # segment of the polyline, walked as v increases
    k = 0  # tissue class
    for q in range(idx.shape[0]):
        v = lo + idx[q] * scale
        while j < n - 1 and v > xs[j + 1]:
            j += 1
        if v <= xs[0]:
            y = ys[0]
        elif v >= xs[n - 1]:
            y = ys[n - 1]
        else:
            y = ys[j] + (v - xs[j]) / (xs[j + 1] - xs[j]) * (ys[j + 1] - ys[j])
        y = min(max(y, 0.0), 1.0)
        a = _alpha(y, step_ratio)
        while k < thresholds.shape[0] and v >= thresholds[k]:
            k += 1
        out[q, 0] = a * colours[k, 0]
        out[q, 1] = a * colours[k, 1]
        out[q, 2] = a * colours[k, 2]
        out[q, 3] = a


@njit(cache=True)
def ct_tables(Y, xs, thresholds, lo, hi, n_bins, step_ratio, colours):
    """Look-up tables ``(b, n_bins, 4)`` float32 for a batch ``(b, 12)`` of CT opacity heights."""
    out = np.empty((Y.shape[0], n_bins, 4), np.float32)
    idx = np.arange(n_bins)
    for i in range(Y.shape[0]):
        ct_table_into(Y[i], idx, xs, thresholds, lo, hi, n_bins, step_ratio, colours, out[i])
    return out


def ct_opacity(y, xs, at) -> np.ndarray:
    """CT opacity at the HU values ``at`` (the 12-point polyline, clipped to [0, 1])."""
    return np.clip(np.interp(np.asarray(at, float), np.asarray(xs, float), np.asarray(y, float)), 0, 1)
