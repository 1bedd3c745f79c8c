"""What the transfer functions learn from a volume's value histogram, once per data set.

``fog_floor``
    The value at and below which voxels are *background* (solvent, air outside a body):
    the highest-valued big peak of the histogram plus three times its spread (details in
    the function). Both systems give such voxels zero opacity by
    construction: they fill most of a density's box (66–88 % of the voxels in the shared
    data) and of a CT's field of view, and any opacity on them fogs every pixel alike.
``histogram_warp``
    A monotone map of the table domain ``[floor, hi]`` onto ``[0, 255]``, the axis on which
    the protein's opacity polyline, its low-pass filter and its colour breakpoints live:
    ``t(v) = 255 (λ F(v) + (1 − λ)(v − floor)/(hi − floor))``, ``F`` the empirical
    distribution of the voxels above the floor. ``λ = 1`` is histogram equalisation (every
    stretch of ``t`` holds as many voxels), ``λ = 0`` the raw value range; a blend keeps the
    rare high values (heavy-atom cores) from being squeezed into a filter width.
``multi_otsu``
    Multi-level Otsu thresholds (Otsu 1979; Liao, Chen & Chung 2001): the ``k − 1`` bin
    boundaries of a 256-bin histogram that maximise the between-class variance
    ``Σ_c w_c μ_c²``, found exactly by dynamic programming over the bins, O(k n²).
    Thresholds are bin centres, a value above a threshold belongs to the upper class (the
    convention of scikit-image's ``threshold_multiotsu``, which the tests compare with).
``ct_classes_from_data``
    Air | fat | muscle | bone boundaries of a CT scan whose values are not Hounsfield
    units: Otsu's threshold splits air from the body, then 3-class Otsu on the body's voxels
    (up to their 99.5th percentile, so a few metal or dense-bone voxels do not stretch the
    histogram) splits fat | muscle | bone.
``looks_like_hu``
    Whether values (after the usual offset) can be Hounsfield units: Otsu splits air from
    body; air must have its median in [−1150, −750] and the body in [−250, 250].
"""
from __future__ import annotations

import numpy as np

__all__ = ["fog_floor", "histogram_warp", "multi_otsu", "ct_classes_from_data", "looks_like_hu", "sample"]


def sample(values, n: int = 2_000_000, seed: int = 0) -> np.ndarray:
    """The values as a flat float64 array, a fixed random subset of ``n`` when larger."""
    v = np.asarray(values, np.float64).ravel()
    if v.size > n:
        v = v[np.random.default_rng(seed).choice(v.size, n, replace=False)]
    return v


def fog_floor(values, lo: float, hi: float, bins: int = 256) -> float | None:
    """The background level (module docstring) of ``values`` within ``[lo, hi]``, or None.

    Background peaks are the local maxima of the 256-bin histogram (smoothed over 3 bins)
    holding at least a fifth of the fullest bin and three times the median bin, in the lower
    half of the range; None when there is none (no background mode). The highest-valued one is the background
    the data sit on (a CT's air inside the field of view, above the padding outside it).
    Its spread is read on its upper side: the floor is its value plus 2.55 half-widths at
    half maximum (3 σ of a Gaussian), and at least 1 % of the range above it.
    """
    v = sample(values)
    v = v[(v >= lo) & (v <= hi)]
    if v.size == 0 or not hi > lo:
        return None
    counts, edges = np.histogram(v, bins=bins, range=(lo, hi))
    sm = np.convolve(counts, np.ones(3) / 3, mode="same")
    pad = np.r_[-1.0, sm, -1.0]
    peak = (sm >= pad[:-2]) & (sm >= pad[2:]) & (sm >= 0.2 * sm.max()) & (sm >= 3 * np.median(sm))
    peak[bins // 2:] = False  # background lies low: a peak at the top is saturation (a window), not fog
    if not peak.any():
        return None
    k = int(np.flatnonzero(peak).max())
    j = k
    while j + 1 < bins and sm[j + 1] > 0.5 * sm[k]:
        j += 1
    inside = v[(v >= edges[k]) & (v <= edges[k + 1])]
    m = float(np.median(inside)) if inside.size else float((edges[k] + edges[k + 1]) / 2)
    hwhm = edges[j + 1] - m
    return float(min(m + max(2.55 * hwhm, 0.01 * (hi - lo)), hi))


def histogram_warp(values, floor: float, hi: float, blend: float = 0.5, knots: int = 1025):
    """Knots ``(v, t)`` of the warp ``t(v)`` (module docstring), for ``np.interp``.

    ``t`` rises strictly from 0 at ``floor`` to 255 at ``hi`` when ``blend < 1``.
    """
    v = np.sort(sample(values))
    v = v[(v > floor) & (v <= hi)]
    kv = np.linspace(floor, hi, knots)
    lin = (kv - floor) / (hi - floor)
    F = np.searchsorted(v, kv, side="right") / v.size if v.size else lin
    t = 255.0 * (blend * F + (1.0 - blend) * lin)
    t[0], t[-1] = 0.0, 255.0
    return kv, np.maximum.accumulate(t)


def _otsu_table(counts, centres):
    """Prefix sums so the class score ``(Σ p c)² / Σ p`` of bins ``[i, j)`` is O(1)."""
    p = counts / counts.sum()
    return np.concatenate([[0.0], np.cumsum(p)]), np.concatenate([[0.0], np.cumsum(p * centres)])


def multi_otsu(values, classes: int = 3, bins: int = 256, value_range=None) -> np.ndarray:
    """``classes − 1`` thresholds maximising the between-class variance (module docstring)."""
    v = sample(values)
    rng = (float(v.min()), float(v.max())) if value_range is None else value_range
    if not rng[1] > rng[0]:
        raise ValueError(f"multi-level Otsu needs values that vary, all are {rng[0]}")
    counts, edges = np.histogram(v, bins=bins, range=rng)
    centres = (edges[:-1] + edges[1:]) / 2
    W, M = _otsu_table(counts.astype(np.float64), centres)
    n = bins

    def score(i, j):  # classes of bins [i, j) for arrays of i at one j
        w = W[j] - W[i]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(w > 0, (M[j] - M[i]) ** 2 / np.where(w > 0, w, 1.0), 0.0)

    # best[c, j]: best score of c + 1 classes over bins [0, j); arg[c, j] the last class's start
    best = np.full((classes, n + 1), -np.inf)
    arg = np.zeros((classes, n + 1), np.int64)
    best[0, 1:] = score(np.zeros(n, np.int64), np.arange(1, n + 1))
    for c in range(1, classes):
        for j in range(c + 1, n + 1):
            i = np.arange(c, j)  # every class keeps at least one bin
            s = best[c - 1, i] + score(i, j)
            k = int(np.argmax(s))
            best[c, j], arg[c, j] = s[k], i[k]
    cuts, j = [], n
    for c in range(classes - 1, 0, -1):
        j = arg[c, j]
        cuts.append(j)
    return centres[np.array(cuts[::-1]) - 1]  # the last bin of each lower class


def _air_body(v):
    t = float(multi_otsu(v, 2)[0])
    return t, v[v <= t], v[v > t]


def looks_like_hu(values) -> tuple[bool, str]:
    """Whether ``values`` can be Hounsfield units, and a sentence saying why (not)."""
    v = sample(values)
    t, air, body = _air_body(v)
    a, b = float(np.median(air)), float(np.median(body))
    ok = -1150 <= a <= -750 and -250 <= b <= 250
    return ok, (f"air (below Otsu's {t:.0f}) has median {a:.0f} and the body {b:.0f}; "
                f"Hounsfield units put them near -1000 and within [-250, 250]")


def ct_classes_from_data(values) -> np.ndarray:
    """Air | fat | muscle | bone boundaries ``(3,)`` in the values' own units (module docstring)."""
    v = sample(values)
    t, _, body = _air_body(v)
    top = float(np.quantile(body, 0.995))
    fat_muscle, muscle_bone = multi_otsu(body[body <= top], 3)
    return np.array([t, fat_muscle, muscle_bone])
