"""Map layouts: how many neighbours the non-overlapping grid keeps, and what it costs.

For 256-entry maps (classical scaling of synthetic output sets, and of any built gallery
folders named on the command line, e.g. the particle and pendulum demos), prints the
neighbourhood preservation of three assignments of the MDS positions to grid cells — the
fraction of each entry's 5 nearest MDS neighbours that are among its 5 nearest cells,
averaged over entries (designgallery.arrangement.neighbourhood_preservation):

- ``grid``: the layout a build stores (optimal linear assignment of the stretched positions
  to cells, ``assign_grid``);
- ``sorted``: the usual quick fix, measured in the same run as the baseline — sort by y into
  rows of ``columns`` entries, then each row by x;
- ``random``: entries in random cells (the floor, about 5 / (n − 1)).

Also the assignment's time beside the classical scaling's, and this process's CPU time.

    PYTHONPATH=src python benchmarks/map_layout.py [GALLERY ...]
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial.distance import pdist, squareform

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import designgallery as dg  # noqa: E402
from designgallery.arrangement import assign_grid, grid_shape, neighbourhood_preservation  # noqa: E402
from designgallery.arrangement._grid import GRID_ASPECT  # noqa: E402


def sorted_grid(P, columns, rows):
    """Rows by y (top first), each row by x: a non-overlapping layout without optimisation."""
    order = np.argsort(-P[:, 1], kind="stable")
    cells = np.empty((len(P), 2), int)
    for r in range(rows):
        chunk = order[r * columns:(r + 1) * columns]
        chunk = chunk[np.argsort(P[chunk, 0], kind="stable")]
        cells[chunk, 0] = np.arange(len(chunk))
        cells[chunk, 1] = r
    return cells


def synthetic(rng, n=256):
    d = 850
    centres = rng.normal(size=(8, d)) * 0.5
    yield "clustered 850-d", centres[np.arange(n) % 8] + rng.normal(size=(n, d)) * 0.5
    t = np.linspace(0, 1, d)
    c, w, a = rng.uniform(0.1, 0.9, n), rng.uniform(0.02, 0.2, n), rng.uniform(0.5, 2.0, n)
    yield "smooth family", a[:, None] * np.exp(-0.5 * ((t[None] - c[:, None]) / w[:, None]) ** 2)
    yield "gaussian 12-d", rng.normal(size=(n, 12)) * np.linspace(2, 0.2, 12)


def measure(name, P, rng, t_mds=None):
    t0 = time.perf_counter()
    cells, C, R = assign_grid(P, aspect=GRID_ASPECT)
    t_grid = time.perf_counter() - t0
    g = neighbourhood_preservation(P, cells)
    s = neighbourhood_preservation(P, sorted_grid(P, C, R))
    r = np.mean([neighbourhood_preservation(P, cells[rng.permutation(len(P))]) for _ in range(5)])
    mds = f", classical scaling {t_mds * 1e3:.1f} ms" if t_mds is not None else ""
    print(f"  {name:28s} n={len(P):3d} grid {C}x{R}: preservation grid {g:.3f}, sorted {s:.3f}, "
          f"random {r:.3f}; grid / sorted = {g / s:.2f}; assignment {t_grid * 1e3:.1f} ms{mds}")
    return g


def main(folders):
    c0 = time.process_time()
    rng = np.random.default_rng(0)
    print("neighbourhood preservation (k = 5) of non-overlapping map layouts")
    for name, Y in synthetic(rng):
        D = squareform(pdist(Y))
        t0 = time.perf_counter()
        m = dg.arrange(distances=D, kind="map")
        measure(name, m.normalised(), rng, time.perf_counter() - t0)
    for f in folders:
        doc = json.loads((Path(f) / "gallery.json").read_text())
        coords = doc["arrangement"].get("coords")
        if not coords:
            print(f"  {f}: not a map gallery, skipped")
            continue
        measure(f"{doc['system']['name']} ({Path(f).name})", np.array(list(coords.values()), float), rng)
    print(f"(grid shapes from grid_shape(n, {GRID_ASPECT}); e.g. n = 256 → {grid_shape(256, GRID_ASPECT)}; "
          f"this process's CPU {time.process_time() - c0:.1f} s)")


if __name__ == "__main__":
    main(sys.argv[1:])
