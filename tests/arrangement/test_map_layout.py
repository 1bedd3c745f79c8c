"""The non-overlapping map layout (MDS positions assigned to grid cells): the assignment
against brute force, the neighbourhood measure against a direct count, the config key, and
the format's checks of arrangement.grid."""
from __future__ import annotations

import itertools
import textwrap

import numpy as np
import pytest

from designgallery.arrangement import assign_grid, grid_shape, neighbourhood_preservation
from designgallery.cli import main
from designgallery.gallery import read_gallery
from designgallery.viewer import map_gallery

from _galleries import assert_spoiled_is_named


def _stretched(P, columns, rows):
    """The docstring's stretch, written out: each axis onto the grid, y up → row 0 on top."""
    lo, hi = P.min(0), P.max(0)
    u = (P - lo) / (hi - lo)
    return np.column_stack([u[:, 0] * (columns - 1), (1 - u[:, 1]) * (rows - 1)])


@pytest.mark.parametrize("seed", range(4))
def test_assignment_is_the_cheapest_by_brute_force(seed):
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(6, 2))
    cells, C, R = assign_grid(P, 3, 3)                    # 6 entries, 9 cells: 60480 placements
    S = _stretched(P, C, R)
    grid = [(c, r) for r in range(R) for c in range(C)]
    cost = lambda cs: sum((S[i, 0] - c) ** 2 + (S[i, 1] - r) ** 2 for i, (c, r) in enumerate(cs))  # noqa: E731
    best = min(cost(p) for p in itertools.permutations(grid, 6))
    assert len({tuple(c) for c in cells}) == 6
    assert cost([tuple(c) for c in cells]) == pytest.approx(best, rel=1e-9)


def test_a_jittered_grid_lands_on_its_own_cells():
    rng = np.random.default_rng(1)
    cc, rr = np.meshgrid(np.arange(12), np.arange(8))
    truth = np.column_stack([cc.ravel(), rr.ravel()])
    P0 = np.column_stack([truth[:, 0], 7 - truth[:, 1]]) + rng.uniform(-0.2, 0.2, truth.shape)
    cells, C, R = assign_grid(P0 * [0.3, 2.0] + 5, 12, 8)   # any affine stretch of each axis
    np.testing.assert_array_equal(cells, truth)
    # the 4 side neighbours are kept; the fifth is one of 4 diagonals, which jitter and index decide
    assert neighbourhood_preservation(P0, cells) >= 0.8


@pytest.mark.parametrize("n,aspect", [(1, 1), (7, 1), (64, 1.5), (256, 1.5), (257, 1), (584, 2)])
def test_grid_shape_holds_n_and_wastes_little(n, aspect):
    C, R = grid_shape(n, aspect)
    assert C * R >= n and C * R - n < max(C, R)          # less than one row or column empty
    assert 0.5 * aspect <= C / R <= 2 * aspect or n < 4


def _count(A, B, k):
    """Neighbourhood preservation by direct loops (ties by index, as documented)."""
    n, fr = len(A), []
    for i in range(n):
        da = sorted((float(np.hypot(*(A[i] - A[j]))), j) for j in range(n) if j != i)
        db = sorted((float(np.hypot(*(B[i] - B[j]))), j) for j in range(n) if j != i)
        fr.append(len({j for _, j in da[:k]} & {j for _, j in db[:k]}) / k)
    return float(np.mean(fr))


def test_preservation_matches_a_direct_count_and_random_is_low():
    rng = np.random.default_rng(2)
    P = rng.normal(size=(60, 2))
    cells, _, _ = assign_grid(P)
    assert neighbourhood_preservation(P, cells) == pytest.approx(_count(P, cells.astype(float), 5))
    shuffled = cells[rng.permutation(len(cells))]
    assert neighbourhood_preservation(P, shuffled) < 0.25 < neighbourhood_preservation(P, cells)
    assert neighbourhood_preservation(P, P) == 1.0


def test_too_small_a_grid_is_refused():
    with pytest.raises(ValueError, match="fewer than the 10 entries"):
        assign_grid(np.zeros((10, 2)), 3, 3)


# -- the format ---------------------------------------------------------------------------------
@pytest.fixture
def gridded(tmp_path):
    return map_gallery(tmp_path / "g", n=9, frames=4, grid=True, layout="grid", atlas=False)


GRID_BAD = [
    ("bad layout", lambda a: a.__setitem__("layout", "tsne"), "arrangement.layout", "'mds' or 'grid'"),
    ("grid layout without grid", lambda a: a.pop("grid"), "arrangement.layout", "arrangement.grid is missing"),
    ("cell taken twice", lambda a: a["grid"]["cells"].__setitem__("p001", a["grid"]["cells"]["p000"]),
     "arrangement.grid.cells.p001", "already the cell of 'p000'"),
    ("cell outside", lambda a: a["grid"]["cells"].__setitem__("p002", [0, 99]), "arrangement.grid.cells.p002",
     "integers in"),
    ("cell not integers", lambda a: a["grid"]["cells"].__setitem__("p002", [0.5, 1]),
     "arrangement.grid.cells.p002", "[column, row]"),
    ("entry without a cell", lambda a: a["grid"]["cells"].pop("p003"), "arrangement.grid.cells", "'p003'"),
    ("zero columns", lambda a: a["grid"].__setitem__("columns", 0), "arrangement.grid.columns", "positive"),
]


@pytest.mark.parametrize("name,spoil,key,words", GRID_BAD, ids=[b[0] for b in GRID_BAD])
def test_bad_grid_is_named(gridded, name, spoil, key, words):
    assert_spoiled_is_named(gridded, lambda doc: spoil(doc["arrangement"]), key, words)


# -- the config -----------------------------------------------------------------------------------
CONFIG = """
title = "Toy"
[system]
name = "toy_systems:Toy"
[dispersion]
n = 8
trials = 16
[evaluation]
executor = "serial"
[arrangement]
kind = "map"
layout = {layout}
[output]
folder = "out"
"""


def test_config_layout_reaches_the_gallery(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = tmp_path / "grid.toml"
    p.write_text(CONFIG.format(layout='"grid"'))
    assert main(["run", str(p), "--quiet"]) == 0
    arr = read_gallery(tmp_path / "out").arrangement
    assert arr["layout"] == "grid" and len(arr["grid"]["cells"]) == 8


@pytest.mark.parametrize("value,words", [('"tsne"', ["'tsne' is not allowed", "'mds', 'grid'"]),
                                         ("3", ["= 3 is not allowed"]),
                                         ('"gird"', ["did you mean 'grid'"])])
def test_bad_layout_in_config_exit_2_one_line(value, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = tmp_path / "bad.toml"
    p.write_text(textwrap.dedent(CONFIG.format(layout=value)))
    rc = main(["run", str(p), "--quiet"])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, err
    assert str(p) in lines[0] and "[arrangement] layout" in lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not (tmp_path / "out").exists()
