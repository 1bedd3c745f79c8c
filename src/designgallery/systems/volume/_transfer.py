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
def _moving_average(a, w):
    """Centred moving average of width ``2w+1`` with edges replicated, O(n) by running sum."""
    n = a.shape[0]
    out = np.empty(n)
    s = 0.0
    for k in range(-w, w + 1):
        s += a[min(max(k, 0), n - 1)]
    inv = 1.0 / (2 * w + 1)
    for i in range(n):
        out[i] = s * inv
        s += a[min(i + w + 1, n - 1)] - a[max(i - w, 0)]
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
def _polyline(xs, ys, v):
    """Piecewise-linear through (xs, ys) (xs sorted), constant beyond the ends (as np.interp)."""
    n = xs.shape[0]
    if v <= xs[0]:
        return ys[0]
    if v >= xs[n - 1]:
        return ys[n - 1]
    for i in range(n - 1):
        if v <= xs[i + 1]:
            dx = xs[i + 1] - xs[i]
            if dx <= 0.0:
                return ys[i + 1]
            return ys[i] + (v - xs[i]) / dx * (ys[i + 1] - ys[i])
    return ys[n - 1]


@njit(cache=True)
def _protein_curve(row, w):
    """Filtered opacity at the 256 integer data values for one 23-vector ``row``."""
    order = np.argsort(row[0:16:2], kind="mergesort")
    xs = np.empty(10)
    ys = np.empty(10)
    xs[0], ys[0] = 0.0, row[16]
    xs[9], ys[9] = 255.0, row[17]
    for i in range(8):
        xs[i + 1] = row[2 * order[i]]
        ys[i + 1] = row[2 * order[i] + 1]
    raw = np.empty(256)
    for v in range(256):
        raw[v] = _polyline(xs, ys, float(v))
    out = lowpass(raw, w)
    for v in range(256):
        out[v] = min(max(out[v], 0.0), 1.0)
    return out


@njit(cache=True)
def _band(bps, v):
    k = 0
    for i in range(bps.shape[0]):
        if v >= bps[i]:
            k += 1
    return k


@njit(cache=True)
def protein_tables(X, n_bins, w, step_ratio, colours):
    """Look-up tables ``(b, n_bins, 4)`` float32 for a batch ``(b, 23)`` of protein inputs (layout above)."""
    B = X.shape[0]
    out = np.empty((B, n_bins, 4), np.float32)
    scale = 255.0 / (n_bins - 1)
    for i in range(B):
        curve = _protein_curve(X[i], w)
        bps = _sorted_copy(X[i, 18:23])
        for b in range(n_bins):
            v = b * scale
            j = min(int(v), 254)
            f = v - j
            y = curve[j] + f * (curve[j + 1] - curve[j])
            a = 1.0 - (1.0 - y) ** step_ratio
            k = _band(bps, v)
            out[i, b, 0] = a * colours[k, 0]
            out[i, b, 1] = a * colours[k, 1]
            out[i, b, 2] = a * colours[k, 2]
            out[i, b, 3] = a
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
def ct_tables(Y, xs, thresholds, lo, hi, n_bins, step_ratio, colours):
    """Look-up tables ``(b, n_bins, 4)`` float32 for a batch ``(b, 12)`` of CT opacity heights."""
    B = Y.shape[0]
    out = np.empty((B, n_bins, 4), np.float32)
    scale = (hi - lo) / (n_bins - 1)
    cls = np.empty(n_bins, np.int64)
    for b in range(n_bins):
        cls[b] = _band(thresholds, lo + b * scale)
    for i in range(B):
        ys = Y[i]
        for b in range(n_bins):
            y = min(max(_polyline(xs, ys, lo + b * scale), 0.0), 1.0)
            a = 1.0 - (1.0 - y) ** step_ratio
            k = cls[b]
            out[i, b, 0] = a * colours[k, 0]
            out[i, b, 1] = a * colours[k, 1]
            out[i, b, 2] = a * colours[k, 2]
            out[i, b, 3] = a
    return out


def ct_opacity(y, xs, at) -> np.ndarray:
    """CT opacity at the HU values ``at`` (the 12-point polyline, clipped to [0, 1])."""
    return np.clip(np.interp(np.asarray(at, float), np.asarray(xs, float), np.asarray(y, float)), 0, 1)
