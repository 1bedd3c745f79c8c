"""Distance metrics on output vectors, output scaling, and the multi-resolution image distance.

Everything here works on plain arrays; dispersion and arrangement use it and know nothing
about graphics.

- :class:`Metric` — Manhattan (L1) or Euclidean (L2) distance with optional per-dimension
  weights. A weight multiplies the coordinate difference, so
  ``manhattan = Σ w_i |a_i - b_i|`` and ``euclidean = sqrt(Σ (w_i (a_i - b_i))²)``;
  equivalently the weights pre-multiply the coordinates (:meth:`Metric.premultiply`),
  which is how the dispersion kernels use them.
- :class:`OutputScaling` — the output scaling of Marks et al. (1997, §4.1, §4.3): the log of
  chosen (large-range, positive) dimensions, then every dimension shifted by its median and
  divided by its inter-quantile range (default 10 %–90 %) so all dimensions have about the
  same dynamic range and a few outliers cannot dominate. Fitted once, on the initial random
  sample, and stored with the run (:meth:`OutputScaling.to_dict`).
- :func:`multiresolution` / :class:`MultiResolution` — the paper's eq. 1,
  ``Σ_ρ Σ_{x,y} f(ρ) |Y_q^ρ(x,y) - Y_r^ρ(x,y)|`` over a luminance pyramid at
  ``ρ ∈ {1, 1/16, 1/256, …}``, turned into output vectors whose plain L1 distance *is* eq. 1
  (each level is pre-multiplied by ``f(ρ)`` and the levels are concatenated).
- :func:`luminance` — Rec. 709 luminance of linear RGB.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

__all__ = ["Metric", "OutputScaling", "MultiResolution", "multiresolution", "luminance",
           "pyramid", "default_level_weights", "as_metric"]

_METRIC_NAMES = {"euclidean": "euclidean", "l2": "euclidean", "manhattan": "manhattan", "l1": "manhattan",
                 "cityblock": "manhattan"}


# ----------------------------------------------------------------------------------------
# metrics
# ----------------------------------------------------------------------------------------
class Metric:
    """A distance on output vectors.

    Parameters
    ----------
    kind : {"euclidean", "manhattan"}
        L2 or L1 (``"l2"``, ``"l1"``, ``"cityblock"`` are accepted aliases).
    weights : array (d,) or None
        Non-negative per-dimension weights multiplying each coordinate difference.

    Examples
    --------
    >>> m = Metric(kind="manhattan", weights=[1.0, 2.0])
    >>> float(m.to_point(np.array([[0.0, 0.0]]), np.array([1.0, 1.0]))[0])
    3.0
    """

    def __init__(self, kind: str = "euclidean", weights=None):
        if isinstance(kind, Metric):
            kind, weights = kind.kind, kind.weights if weights is None else weights
        key = str(kind).lower()
        if key not in _METRIC_NAMES:
            raise ValueError(f"unknown metric {kind!r}; expected 'euclidean' or 'manhattan'")
        self.kind = _METRIC_NAMES[key]
        if weights is not None:
            weights = np.asarray(weights, float).ravel()
            if not np.all(np.isfinite(weights)) or np.any(weights < 0):
                raise ValueError("metric weights must be finite and non-negative")
        self.weights = weights

    @property
    def code(self) -> int:
        """0 for Euclidean, 1 for Manhattan (what the numba kernels take)."""
        return 0 if self.kind == "euclidean" else 1

    def premultiply(self, A) -> np.ndarray:
        """``A * weights`` (a copy as float64): the unweighted metric on it equals this metric."""
        A = np.asarray(A, float)
        if self.weights is None:
            return np.array(A, dtype=float, copy=True)
        if A.shape[-1] != self.weights.size:
            raise ValueError(f"metric has {self.weights.size} weights but vectors have {A.shape[-1]} dimensions")
        return A * self.weights

    def pairwise(self, A, B=None) -> np.ndarray:
        """Distance matrix ``(a, b)`` between rows of ``A (a, d)`` and ``B (b, d)`` (``B=A`` if omitted)."""
        from scipy.spatial.distance import cdist
        A = np.atleast_2d(self.premultiply(A))
        B = A if B is None else np.atleast_2d(self.premultiply(B))
        return cdist(A, B, "euclidean" if self.kind == "euclidean" else "cityblock")

    def to_point(self, A, b) -> np.ndarray:
        """Distances ``(a,)`` from each row of ``A (a, d)`` to the single vector ``b (d,)``."""
        A = np.atleast_2d(self.premultiply(A))
        diff = A - self.premultiply(np.asarray(b, float).ravel())[None, :]
        if self.kind == "euclidean":
            return np.sqrt(np.einsum("ij,ij->i", diff, diff))
        return np.abs(diff).sum(axis=1)

    def __call__(self, a, b) -> float:
        return float(self.to_point(np.asarray(a, float)[None], b)[0])

    def to_dict(self) -> dict:
        return {"kind": self.kind, "weights": None if self.weights is None else self.weights.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "Metric":
        return cls(d.get("kind", "euclidean"), d.get("weights"))

    def __eq__(self, other):
        return isinstance(other, Metric) and self.to_dict() == other.to_dict()

    def __repr__(self):
        w = "" if self.weights is None else f", weights=<{self.weights.size}>"
        return f"Metric({self.kind!r}{w})"


def as_metric(metric) -> Metric:
    """A :class:`Metric` from a name, a dict, or a Metric (returned as is)."""
    if isinstance(metric, Metric):
        return metric
    if isinstance(metric, dict):
        return Metric.from_dict(metric)
    if isinstance(metric, str):
        return Metric(metric)
    raise TypeError(f"metric must be 'euclidean', 'manhattan' or a Metric, got {metric!r}")


# ----------------------------------------------------------------------------------------
# output scaling
# ----------------------------------------------------------------------------------------
class OutputScaling:
    """Log of chosen dimensions, then robust per-dimension scaling to equal dynamic range.

    The transform is ``z_i = (g_i(y_i) - c_i) / s_i`` where ``g_i = log`` for the dimensions
    in ``log`` (values are floored at ``log_floor`` first, so zeros stay finite) and the
    identity otherwise; with ``equalize=True``, ``c_i`` is the median and ``s_i`` the
    inter-quantile range ``q_hi - q_lo`` of ``g_i(y_i)`` over the fitting sample (falling back
    to the full range, then to 1, for a constant dimension); with ``equalize=False``,
    ``c = 0`` and ``s = 1``. NaN rows are ignored when fitting and stay NaN.

    Parameters
    ----------
    log : sequence of int
        Output dimensions (indices) to take the log of.
    equalize : bool
        Scale every dimension to the same robust dynamic range.
    quantiles : (float, float)
        The quantiles whose difference measures a dimension's range (default 10 %, 90 %).
    log_floor : float
        Values below this are raised to it before the log.
    """

    def __init__(self, *, log: Sequence[int] = (), equalize: bool = True,
                 quantiles: tuple[float, float] = (0.1, 0.9), log_floor: float = 1e-12):
        try:
            self.log = sorted({int(i) for i in log})
        except (TypeError, ValueError):
            raise ValueError(f"OutputScaling log= must be a list of dimension indices, got {log!r}") from None
        self.equalize = bool(equalize)
        q = tuple(float(x) for x in quantiles)
        if len(q) != 2 or not 0 <= q[0] < q[1] <= 1:
            raise ValueError(f"OutputScaling quantiles must be 0 <= lo < hi <= 1, got {quantiles!r}")
        self.quantiles = q
        self.log_floor = float(log_floor)
        self.center: np.ndarray | None = None
        self.spread: np.ndarray | None = None
        self.d: int | None = None

    @classmethod
    def coerce(cls, scale) -> "OutputScaling | None":
        """``None``, an OutputScaling, or a dict of keyword arguments / :meth:`to_dict` output."""
        if scale is None or isinstance(scale, OutputScaling):
            return scale
        if isinstance(scale, dict):
            if "center" in scale:
                return cls.from_dict(scale)
            unknown = set(scale) - {"log", "equalize", "quantiles", "log_floor"}
            if unknown:
                raise ValueError(f"scale: unknown key(s) {sorted(unknown)}; expected log, equalize, "
                                 f"quantiles, log_floor")
            return cls(**scale)
        raise TypeError(f"scale must be None, a dict or an OutputScaling, got {scale!r}")

    @property
    def fitted(self) -> bool:
        return self.center is not None

    def _g(self, Y: np.ndarray) -> np.ndarray:
        Y = np.array(Y, dtype=float, copy=True)
        if Y.ndim != 2:
            raise ValueError(f"output vectors must be (b, d), got shape {Y.shape}")
        if self.log:
            if max(self.log) >= Y.shape[1]:
                raise ValueError(f"OutputScaling log dimension {max(self.log)} is out of range for "
                                 f"{Y.shape[1]}-dimensional outputs")
            with np.errstate(invalid="ignore"):
                Y[:, self.log] = np.log(np.maximum(Y[:, self.log], self.log_floor))
        return Y

    def fit(self, Y) -> "OutputScaling":
        """Fit centre and spread on ``Y (b, d)`` (NaN rows ignored); returns ``self``."""
        G = self._g(np.atleast_2d(Y))
        G = G[np.all(np.isfinite(G), axis=1)]
        d = G.shape[1]
        self.d = d
        if not self.equalize:
            self.center, self.spread = np.zeros(d), np.ones(d)
            return self
        if len(G) == 0:
            raise ValueError("OutputScaling.fit: no valid (finite) output vectors to fit on")
        lo, med, hi = np.quantile(G, [self.quantiles[0], 0.5, self.quantiles[1]], axis=0)
        spread = hi - lo
        full = G.max(axis=0) - G.min(axis=0)
        spread = np.where(spread > 0, spread, np.where(full > 0, full, 1.0))
        self.center, self.spread = med, spread
        return self

    def transform(self, Y) -> np.ndarray:
        """Scaled outputs ``(b, d)``; NaN rows stay NaN."""
        if not self.fitted:
            raise RuntimeError("OutputScaling.transform called before fit")
        G = self._g(np.atleast_2d(Y))
        if G.shape[1] != self.d:
            raise ValueError(f"OutputScaling was fitted on {self.d}-dimensional outputs, got {G.shape[1]}")
        return (G - self.center) / self.spread

    def fit_transform(self, Y) -> np.ndarray:
        return self.fit(Y).transform(Y)

    def to_dict(self) -> dict:
        return {"log": list(self.log), "equalize": self.equalize, "quantiles": list(self.quantiles),
                "log_floor": self.log_floor,
                "center": None if self.center is None else self.center.tolist(),
                "spread": None if self.spread is None else self.spread.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "OutputScaling":
        s = cls(log=d.get("log", ()), equalize=d.get("equalize", True),
                quantiles=tuple(d.get("quantiles", (0.1, 0.9))), log_floor=d.get("log_floor", 1e-12))
        if d.get("center") is not None:
            s.center = np.asarray(d["center"], float)
            s.spread = np.asarray(d["spread"], float)
            s.d = s.center.size
        return s

    def __repr__(self):
        state = "fitted" if self.fitted else "unfitted"
        return f"OutputScaling(log={self.log}, equalize={self.equalize}, {state})"


# ----------------------------------------------------------------------------------------
# images
# ----------------------------------------------------------------------------------------
def luminance(rgb) -> np.ndarray:
    """Rec. 709 luminance ``0.2126 R + 0.7152 G + 0.0722 B`` of linear RGB ``(..., 3)`` → ``(...)``."""
    rgb = np.asarray(rgb, float)
    if rgb.shape[-1] != 3:
        raise ValueError(f"luminance wants (..., 3) RGB, got shape {rgb.shape}")
    return rgb @ np.array([0.2126, 0.7152, 0.0722])


def _box4(images: np.ndarray) -> np.ndarray:
    """4×4 box filter and downsample of ``(b, h, w)``; partial edge blocks average what they have."""
    b, h, w = images.shape
    H, W = -(-h // 4), -(-w // 4)
    pad = np.zeros((b, H * 4, W * 4))
    pad[:, :h, :w] = images
    count = np.zeros((H * 4, W * 4))
    count[:h, :w] = 1.0
    s = pad.reshape(b, H, 4, W, 4).sum(axis=(2, 4))
    c = count.reshape(H, 4, W, 4).sum(axis=(1, 3))
    return s / c


def pyramid(images, levels: int = 3) -> list[np.ndarray]:
    """The luminance pyramid of eq. 1: level 0 is the image (ρ = 1); each next level is the
    4×4 box-filtered, 4×4-downsampled previous one (ρ = 1/16, 1/256, …: 1/16 the pixels).

    ``images``: ``(b, h, w)`` luminance or ``(b, h, w, 3)`` linear RGB. Returns ``levels``
    arrays ``(b, h_l, w_l)``. When a size is not a multiple of 4, the last block row/column
    is partial and averages only the pixels it covers (32×25 → 8×7 → 2×2 → 1×1).
    """
    images = np.asarray(images, float)
    if images.ndim == 4 and images.shape[-1] == 3:
        images = luminance(images)
    if images.ndim == 2:
        images = images[None]
    if images.ndim != 3:
        raise ValueError(f"multiresolution wants (b, h, w) luminance images, got shape {images.shape}")
    if int(levels) < 1:
        raise ValueError(f"levels must be >= 1, got {levels}")
    out = [images]
    for _ in range(int(levels) - 1):
        out.append(_box4(out[-1]))
    return out


def default_level_weights(levels: int) -> np.ndarray:
    """Default ``f(ρ) = ρ^-0.9`` for ``ρ = 16^-l``: 1, 12.1, 147, …

    A level at ρ has ρ times the pixels of the full image, so ``f(ρ) = 1/ρ`` would give every
    level the same total weight; the exponent 0.9 leaves the levels' totals at
    ``ρ^0.1`` = 1, 0.76, 0.57, …, weighting higher resolutions "slightly more than lower
    resolution ones" as the paper found preferable (§2.1).
    """
    rho = 16.0 ** -np.arange(int(levels))
    return rho ** -0.9


class MultiResolution:
    """Eq. 1 as an output-vector transform: ``MultiResolution(levels=3, weights=None)(images)``.

    Parameters
    ----------
    levels : int
        Pyramid levels (ρ = 1, 1/16, …, 16^-(levels-1)).
    weights : sequence of float, length ``levels``, or None
        ``f(ρ)`` per level; default :func:`default_level_weights`.

    The returned vectors ``(b, Σ_l h_l w_l)`` are the pyramid levels, each multiplied by its
    ``f(ρ)``, flattened row-major and concatenated; the L1 (``metric``) distance between two
    of them equals eq. 1 exactly.
    """

    metric = Metric("manhattan")

    def __init__(self, *, levels: int = 3, weights=None):
        self.levels = int(levels)
        if self.levels < 1:
            raise ValueError(f"levels must be >= 1, got {levels}")
        if weights is None:
            self.weights = default_level_weights(self.levels)
        else:
            self.weights = np.asarray(weights, float).ravel()
            if self.weights.size != self.levels:
                raise ValueError(f"need one weight f(rho) per level ({self.levels}), got {self.weights.size}")
            if np.any(self.weights < 0) or not np.all(np.isfinite(self.weights)):
                raise ValueError("multiresolution weights must be finite and non-negative")

    def shapes(self, h: int, w: int) -> list[tuple[int, int]]:
        """The ``(h_l, w_l)`` of each level for an ``h × w`` image."""
        out = [(h, w)]
        for _ in range(self.levels - 1):
            h, w = -(-h // 4), -(-w // 4)
            out.append((h, w))
        return out

    def size(self, h: int, w: int) -> int:
        """Length of the output vector for an ``h × w`` image."""
        return sum(a * b for a, b in self.shapes(h, w))

    def __call__(self, images) -> np.ndarray:
        levels = pyramid(images, self.levels)
        b = levels[0].shape[0]
        return np.concatenate([f * L.reshape(b, -1) for f, L in zip(self.weights, levels)], axis=1)

    def to_dict(self) -> dict:
        return {"levels": self.levels, "weights": self.weights.tolist()}

    def __repr__(self):
        return f"MultiResolution(levels={self.levels}, weights={np.round(self.weights, 3).tolist()})"


def multiresolution(images, levels: int = 3, weights=None) -> np.ndarray:
    """Output vectors ``(b, k)`` whose L1 distance equals the paper's eq. 1.

    ``images`` are ``(b, h, w)`` luminance (or ``(b, h, w, 3)`` linear RGB, converted with
    :func:`luminance`). See :class:`MultiResolution` for the construction and
    :func:`default_level_weights` for the default ``f(ρ)``.
    """
    return MultiResolution(levels=levels, weights=weights)(images)
