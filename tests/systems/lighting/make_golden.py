"""Write ``data/golden_renders.npz``: renders of the lighting systems to hold the images fixed
across refactors of the renderer (``test_golden_renders.py`` compares against them).

Regenerate only when a change is *meant* to alter the images, and say so in the commit:

    PYTHONPATH=src python tests/systems/lighting/make_golden.py

What is stored: for the built-in room and the photograph (ground-truth proxy), 24 candidate
lights spread over every light type — their eq. 1 output vectors, their supersampled
thumbnails, and for 4 of them (one per class and a shadowless one) the full-size
512×400 render with full shadow sampling, box-filtered 4× to keep the file small (a changed
pixel still moves its block's mean).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

import designgallery as dg

HERE = Path(__file__).resolve().parent
OUT = HERE / "data" / "golden_renders.npz"


def systems():
    """The systems and the options that built the golden file (the test builds the same)."""
    # clip_white=False: the file holds the linear eq. 1 vectors it was written with (the clip
    # at white came later, and test_lighting_system checks it against these linear thumbnails)
    return {"room": dg.system("lighting", scene="room", positions=12, seed=3, clip_white=False),
            "photo": dg.system("photo", disparity="ground-truth", positions=12, seed=3, clip_white=False)}


def pick(system):
    """24 candidates over every type (candidates are position-major: H positions × T types)."""
    X = system.candidates()
    T = len(system.types)
    rows = np.concatenate([np.arange(p * T, (p + 1) * T) for p in (1, 5, 9)])
    return X[rows]


def full_rows(system, X):
    """One light of each class, plus a shadowless one where the types have it."""
    kinds = [system.types[int(x[6])] for x in X]
    rows, seen = [], set()
    for i, t in enumerate(kinds):
        key = (t.kind, t.shadows)
        if key not in seen:
            seen.add(key)
            rows.append(i)
    return np.array(rows[:4])


def renders(system):
    from designgallery.systems.lighting._render import downsample
    X = pick(system)
    tw, th = system.THUMB
    out = {"X": X, "Y": system.map(X), "thumbs": system.images(X, tw, th, system.supersample)}
    rows = full_rows(system, X)
    fw, fh = system.FULL
    full = system.images(X[rows], fw, fh, 1, full_samples=True)
    out["full_rows"] = rows
    out["full"] = downsample(full, 4)
    out["exposure"] = np.float64(system.exposure)
    return out


def main():
    data = {}
    for name, s in systems().items():
        for k, v in renders(s).items():
            data[f"{name}.{k}"] = v
    OUT.parent.mkdir(exist_ok=True)
    np.savez_compressed(OUT, **data)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
