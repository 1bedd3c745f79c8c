"""A tiny system for the export / refine / notebook tests (``_extras_systems:Tiny``).

Its mapping is analytic, so tests know the truth: the output vector is the input vector
in unit coordinates of the full space, plus the option index of ``shape``.
"""
from __future__ import annotations

import numpy as np

from designgallery import Choice, Integer, Real, Space
from designgallery.media import write_png
from designgallery.systems import System


class Tiny(System):
    name = "tiny"
    export_formats = ("json", "csv")

    def __init__(self, *, gain: float = 1.0):
        self.gain = float(gain)
        self._options = {"gain": self.gain}
        self.space = Space([Real("a", 0.0, 1.0), Real("b", 0.1, 10.0, log=True), Integer("k", 0, 9),
                            Choice("shape", ["dot", "ring", "bar"])])
        self.output_names = ["ua", "ub", "uk", "shape"]
        self.metric = "euclidean"
        self.scale = None
        self.defaults = {"method": "selection", "n": 8, "samples": 40, "batch": 8, "arrangement": "map"}

    def map(self, X):
        X = self.space._as_batch(X)
        U = self.space.to_unit(X)
        return np.column_stack([self.gain * U[:, :3], X[:, 3]])

    def render(self, X, folder, ids, progress=None):
        out = []
        for x, eid in zip(self.space._as_batch(X), ids):
            img = np.zeros((10, 12, 3), np.uint8)
            img[..., 0] = int(255 * x[0])
            img[..., 1] = 20 * int(x[2])
            img[..., 2] = 100 * int(x[3])
            write_png(folder / f"{eid}.thumb.png", img)
            out.append({"thumb": f"media/{eid}.thumb.png"})
        return out

    def export(self, x, fmt="json"):
        if fmt == "csv":
            rec = self.space.to_dicts(np.asarray(x, float)[None])[0]
            return ".csv", (",".join(rec) + "\n" + ",".join(str(v) for v in rec.values()) + "\n").encode()
        return super().export(x, fmt)


def write_tiny_gallery(folder, n=10, seed=0, system=None, provenance=None, arrangement=None):
    """A gallery of ``n`` random Tiny entries written without dg.build (the format only)."""
    from designgallery.gallery import Gallery, make_entries
    system = system or Tiny()
    X = system.space.sample(n, rng=seed)
    ids = [f"e{i:04d}" for i in range(n)]
    (folder / "media").mkdir(parents=True, exist_ok=True)
    media = system.render(X, folder / "media", ids)
    if arrangement is None:
        rng = np.random.default_rng(seed)
        arrangement = {"kind": "map", "coords": {i: rng.uniform(-1, 1, 2).tolist() for i in ids}}
    prov = {"system_class": "_extras_systems:Tiny"} if provenance is None else provenance
    return Gallery.write(folder, title="tiny", system=system, entries=make_entries(system.space, X, system.map(X), media, ids),
                         arrangement=arrangement, provenance=prov), X
