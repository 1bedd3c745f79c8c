"""A Design Gallery for a system of your own: Lissajous figures.

A *system* is an input space, a mapping from input vectors to short output vectors, a
distance metric, and a way to draw media for the chosen entries (Marks et al. 1997, §1).
Subclass ``dg.System``, set those, and ``dg.build`` does the rest: dispersion, media,
arrangement and the gallery folder the viewer opens.

    python examples/custom_system.py                 # → galleries/lissajous
    designgallery serve galleries/lissajous

The same class also runs from a config: ``[system] name = "custom_system:Lissajous"``
(with examples/ on PYTHONPATH).
"""
from __future__ import annotations

import argparse

import numpy as np

import designgallery as dg
from designgallery.media import write_png


class Lissajous(dg.System):
    """x = sin(a t + φ), y = sin(b t), drawn for t in [0, 2π)."""

    name = "lissajous"
    media_kinds = ("thumb",)

    def __init__(self, *, points: int = 48):
        self.points = int(points)
        self._options = {"points": self.points}          # provenance: how it was made
        self.space = dg.Space([dg.Real("a", 1.0, 5.0), dg.Real("b", 1.0, 5.0),
                               dg.Real("phase", 0.0, np.pi), dg.Real("damping", 0.01, 1.0, log=True)])
        # output vector: the curve sampled at `points` instants (x then y), so the Euclidean
        # distance between output vectors compares the shapes point by point
        self.output_names = [f"x{i}" for i in range(self.points)] + [f"y{i}" for i in range(self.points)]
        self.metric = "euclidean"
        self.scale = None
        self.defaults = {"method": "packing", "n": 48, "trials": 1500, "batch": 8, "arrangement": "map"}

    def curve(self, X, k):
        """Curve points ``(b, k, 2)`` of the batch ``X (b, 4)``: vectorised over the batch."""
        X = np.asarray(X, float)
        t = np.linspace(0, 2 * np.pi, k, endpoint=False)[None, :]
        a, b, ph, damp = (X[:, i:i + 1] for i in range(4))
        env = np.exp(-damp * t)
        return np.stack([env * np.sin(a * t + ph), env * np.sin(b * t)], axis=-1)

    def map(self, X):
        C = self.curve(X, self.points)
        return np.concatenate([C[..., 0], C[..., 1]], axis=1)

    def render(self, X, folder, ids, progress=None):
        w, h = 128, 100
        C = self.curve(X, 4000)
        px = np.clip(((C[..., 0] + 1) * 0.47 + 0.03) * w, 0, w - 1).astype(int)
        py = np.clip(((1 - C[..., 1]) * 0.47 + 0.03) * h, 0, h - 1).astype(int)
        records = []
        for j, eid in enumerate(ids):
            img = np.zeros((h, w, 3), np.uint8)
            img[py[j], px[j]] = (255, 220, 150)
            write_png(folder / f"{eid}.thumb.png", img)
            records.append({"thumb": f"media/{eid}.thumb.png",
                            "detail": {"a:b": f"{X[j, 0]:.2f}:{X[j, 1]:.2f}"}})
        return records


if __name__ == "__main__":   # required: worker processes re-import this file
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="galleries/lissajous")
    ap.add_argument("--n", type=int, default=None)
    ap.add_argument("--trials", type=int, default=None)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    folder = dg.build(Lissajous(), out=args.out, n=args.n, trials=args.trials, workers=args.workers)
    print(folder)
