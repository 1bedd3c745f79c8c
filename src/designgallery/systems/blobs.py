"""``blobs``: a tiny built-in system — a few coloured Gaussian blobs on a dark image.

Input vector (per blob ``b``): centre ``x{b}``, ``y{b}`` (fractions of width/height),
size ``s{b}`` (standard deviation as a fraction of the width, log scale) and intensity
``i{b}``. The mapping renders the blobs' luminance at 32×25 (the paper's thumbnail size,
§2.1) and returns :func:`~designgallery.metrics.multiresolution` vectors, so the Manhattan
distance between outputs is the paper's eq. 1 (no further scaling). It is cheap, smooth,
deterministic and fully vectorised: the system for tests, tutorials and the image-case
benchmark. ``render`` draws the same blobs in colour at thumbnail (128×100) and full
(256×200) size.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..media import tonemap, write_png
from ..metrics import MultiResolution, luminance
from ..space import Real, Space
from ._base import System

__all__ = ["BlobsSystem"]

# one colour per blob, each normalised to luminance 1, so the luminance image is Σ i·g
_PALETTE = np.array([[1.0, 0.45, 0.15], [0.2, 0.6, 1.0], [0.35, 1.0, 0.35], [1.0, 0.3, 0.9],
                     [1.0, 0.9, 0.2], [0.3, 1.0, 0.9]])
_PALETTE = _PALETTE / luminance(_PALETTE)[:, None]


class BlobsSystem(System):
    """Gaussian blobs rendered to a small luminance image.

    Parameters
    ----------
    blobs : int
        Number of blobs (1–6); the input vector has 4 dimensions per blob.
    width, height : int
        Size of the image the output vector is computed from (default 32×25).
    levels : int
        Pyramid levels of the eq. 1 output vector (default 3: 32×25, 8×7, 2×2 → 860 values).
    """

    name = "blobs"
    media_kinds = ("thumb", "full")
    metric = "manhattan"
    scale = None

    def __init__(self, *, blobs: int = 3, width: int = 32, height: int = 25, levels: int = 3):
        if not 1 <= int(blobs) <= len(_PALETTE):
            raise ValueError(f"blobs must be between 1 and {len(_PALETTE)}, got {blobs}")
        if int(width) < 4 or int(height) < 4:
            raise ValueError(f"width and height must be >= 4, got {width}x{height}")
        self.blobs, self.width, self.height, self.levels = int(blobs), int(width), int(height), int(levels)
        self._options = {"blobs": self.blobs, "width": self.width, "height": self.height, "levels": self.levels}
        dims = []
        for b in range(self.blobs):
            dims += [Real(f"x{b}", 0.0, 1.0), Real(f"y{b}", 0.0, 1.0),
                     Real(f"s{b}", 0.03, 0.3, log=True), Real(f"i{b}", 0.1, 1.0)]
        self.space = Space(dims)
        self._mr = MultiResolution(levels=self.levels)
        self.output_names = [f"L{lv}_{k}" for lv, (h, w) in enumerate(self._mr.shapes(self.height, self.width))
                             for k in range(h * w)]
        self.defaults = {"method": "packing", "n": 64, "trials": 2000, "batch": 8,
                         "arrangement": "map", "arrange_on": "outputs", "branching": 4, "height": 2}

    # -- rendering ---------------------------------------------------------------------
    def _layers(self, X: np.ndarray, w: int, h: int) -> np.ndarray:
        """Per-blob intensity images ``(b, blobs, h, w)``; pixel centres, aspect kept."""
        X = self.space._as_batch(X).reshape(-1, self.blobs, 4)
        px = (np.arange(w) + 0.5) / w
        py = (np.arange(h) + 0.5) / h
        aspect = h / w
        cx, cy, s, inten = (X[..., t][..., None, None] for t in range(4))
        dx = px[None, None, None, :] - cx
        dy = (py[None, None, :, None] - cy) * aspect
        return inten * np.exp(-(dx * dx + dy * dy) / (2 * s * s))

    def image(self, X, width: int | None = None, height: int | None = None) -> np.ndarray:
        """Linear RGB images ``(b, h, w, 3)`` of the blobs."""
        L = self._layers(X, width or self.width, height or self.height)
        return np.einsum("bkhw,kc->bhwc", L, _PALETTE[: self.blobs])

    def luminance_image(self, X) -> np.ndarray:
        """Luminance ``(b, height, width)`` at the output resolution."""
        return self._layers(X, self.width, self.height).sum(axis=1)

    def map(self, X: np.ndarray) -> np.ndarray:
        return self._mr(self.luminance_image(X))

    def render(self, X: np.ndarray, folder: Path, ids: Sequence[str], progress=None) -> list[dict]:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        X = self.space._as_batch(X)
        out = []
        for t, eid in enumerate(ids):
            rec = {}
            for kind, (w, h) in (("thumb", (128, 100)), ("full", (256, 200))):
                img = self.image(X[t:t + 1], w, h)[0]
                write_png(folder / f"{eid}.{kind}.png", tonemap(img))
                rec[kind] = f"media/{eid}.{kind}.png"
            out.append(rec)
            if progress is not None:
                progress(t + 1, len(ids))
        return out
