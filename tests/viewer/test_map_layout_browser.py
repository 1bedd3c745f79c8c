"""The map's grid layout in Chromium: every thumbnail fully visible at the initial zoom, the
switch to the raw MDS positions and back, and the first paint from one thumbnail sheet."""
from __future__ import annotations

import numpy as np
import pytest

from _browser import open_gallery
from _galleries import map_gallery

pytestmark = pytest.mark.browser

BOXES = """() => [...document.querySelectorAll('.dg-thumb')].map(t => {
  const r = t.getBoundingClientRect();
  return [t.dataset.entry, r.left, r.top, r.right, r.bottom];
})"""

# a point is visible when the topmost element there is the thumbnail itself
HIDDEN = """() => [...document.querySelectorAll('.dg-thumb')].filter(t => {
  const r = t.getBoundingClientRect(), e = 1.5;
  const pts = [[(r.left + r.right) / 2, (r.top + r.bottom) / 2], [r.left + e, r.top + e],
               [r.right - e, r.top + e], [r.left + e, r.bottom - e], [r.right - e, r.bottom - e]];
  return !pts.every(([x, y]) => document.elementFromPoint(x, y) === t);
}).map(t => t.dataset.entry)"""


@pytest.fixture(scope="module")
def grid256(tmp_path_factory):
    return map_gallery(tmp_path_factory.mktemp("grid") / "g", n=256, frames=4, grid=True, layout="grid")


def _boxes(page):
    rows = page.evaluate(BOXES)
    return [r[0] for r in rows], np.array([r[1:] for r in rows], float)


def _overlaps(B):
    """Pairs of boxes (l, t, r, b) whose interiors intersect."""
    ix = np.minimum(B[:, None, 2], B[None, :, 2]) - np.maximum(B[:, None, 0], B[None, :, 0])
    iy = np.minimum(B[:, None, 3], B[None, :, 3]) - np.maximum(B[:, None, 1], B[None, :, 1])
    hit = (ix > 0.01) & (iy > 0.01)
    np.fill_diagonal(hit, False)
    return int(hit.sum() // 2)


def test_grid_layout_shows_every_thumbnail_whole(page, serve_gallery, grid256):
    doc = open_gallery(page, serve_gallery, grid256)
    assert page.get_attribute("#dg-world", "data-layout") == "grid"
    assert page.input_value("#dg-layout") == "grid"
    ids, B = _boxes(page)
    assert len(ids) == 256
    panel = page.locator("#dg-panel").bounding_box()
    vw, vh = page.viewport_size["width"], page.viewport_size["height"]
    assert (B[:, 0] >= panel["x"]).all() and (B[:, 2] <= panel["x"] + panel["width"]).all()
    assert (B[:, 1] >= panel["y"]).all() and (B[:, 3] <= panel["y"] + panel["height"]).all()
    assert (B[:, 2] <= vw).all() and (B[:, 3] <= vh).all()
    assert _overlaps(B) == 0
    assert page.evaluate(HIDDEN) == []
    assert (B[:, 2] - B[:, 0]).min() >= 24              # big enough to see what each one is
    # shown in the stored cells: column order is left-to-right order, row order top-to-bottom
    cells = doc["arrangement"]["grid"]["cells"]
    col = np.array([cells[i][0] for i in ids]); row = np.array([cells[i][1] for i in ids])
    cx, cy = (B[:, 0] + B[:, 2]) / 2, (B[:, 1] + B[:, 3]) / 2
    for a in range(0, 256, 7):
        same_row = row == row[a]
        assert np.all((col[same_row] > col[a]) == (cx[same_row] > cx[a] + 1e-6))
        same_col = col == col[a]
        assert np.all((row[same_col] > row[a]) == (cy[same_col] > cy[a] + 1e-6))
    assert not page.js_errors


def test_switch_to_mds_and_back(page, serve_gallery, grid256):
    doc = open_gallery(page, serve_gallery, grid256)
    _, grid_boxes = _boxes(page)
    page.select_option("#dg-layout", "mds")
    assert page.get_attribute("#dg-world", "data-layout") == "mds"
    ids, B = _boxes(page)
    # the raw positions: centres an affine image of the coordinates (y up), one scale for both axes
    xy = np.array([doc["arrangement"]["coords"][i] for i in ids])
    cx, cy = (B[:, 0] + B[:, 2]) / 2, (B[:, 1] + B[:, 3]) / 2
    kx = np.polyfit(xy[:, 0], cx, 1)[0]
    ky = np.polyfit(xy[:, 1], cy, 1)[0]
    assert kx > 0 and ky == pytest.approx(-kx, rel=1e-3)
    assert np.abs(np.polyval(np.polyfit(xy[:, 0], cx, 1), xy[:, 0]) - cx).max() < 0.6
    # … where they pile up: the very failure the grid layout is for
    assert _overlaps(B) > 100 and len(page.evaluate(HIDDEN)) > 50
    page.select_option("#dg-layout", "grid")
    np.testing.assert_allclose(_boxes(page)[1], grid_boxes, atol=0.01)
    assert not page.js_errors


def test_layout_from_the_url_and_default_mds(page, serve_gallery, grid256, tmp_path):
    open_gallery(page, serve_gallery, grid256, "?layout=mds")
    assert page.get_attribute("#dg-world", "data-layout") == "mds"
    plain = map_gallery(tmp_path / "plain", n=12, frames=4, grid=True)      # no layout stored
    open_gallery(page, serve_gallery, plain)
    assert page.get_attribute("#dg-world", "data-layout") == "mds"
    assert page.locator("#dg-stage").count() == 0                         # no stages: no control
    assert not page.js_errors


def test_a_gallery_without_a_stored_grid_gets_the_same_grid_from_the_viewer(page, serve_gallery, tmp_path):
    """Galleries written before arrangement.grid: the page computes the grid itself, with the
    same algorithm; its assignment must cost what scipy's optimum costs on the same input."""
    from scipy.optimize import linear_sum_assignment
    from designgallery.arrangement import grid_json
    old = map_gallery(tmp_path / "old", n=90, frames=4)                     # no grid stored
    doc = open_gallery(page, serve_gallery, old)
    page.select_option("#dg-layout", "grid")
    assert page.get_attribute("#dg-world", "data-grid-source") == "viewer"
    ids, B = _boxes(page)
    assert _overlaps(B) == 0 and page.evaluate(HIDDEN) == []
    js = page.evaluate("() => dg.view.grid()")
    coords = doc["arrangement"]["coords"]
    py = grid_json(list(coords), list(coords.values()))
    assert (js["columns"], js["rows"]) == (py["columns"], py["rows"])
    P = np.array(list(coords.values()), float)
    lo, span = P.min(0), np.ptp(P, 0)
    S = np.column_stack([(P[:, 0] - lo[0]) / span[0] * (js["columns"] - 1),
                         (1 - (P[:, 1] - lo[1]) / span[1]) * (js["rows"] - 1)])
    cost = lambda cells: float(sum(((S[k] - cells[i]) ** 2).sum() for k, i in enumerate(coords)))  # noqa: E731
    cc, rr = np.meshgrid(np.arange(js["columns"]), np.arange(js["rows"]))
    grid = np.column_stack([cc.ravel(), rr.ravel()])
    a, b = linear_sum_assignment(((S[:, None, :] - grid[None]) ** 2).sum(-1))
    optimum = float(((S[a] - grid[b]) ** 2).sum())
    js_cells = {i: np.array(c) for i, c in js["cells"].items()}
    assert len({tuple(c) for c in js["cells"].values()}) == 90
    assert cost(js_cells) == pytest.approx(optimum, rel=1e-9)
    assert cost({i: np.array(c) for i, c in py["cells"].items()}) == pytest.approx(optimum, rel=1e-9)
    assert not page.js_errors


def test_first_paint_fetches_one_sheet_not_every_thumbnail(page, serve_gallery, grid256):
    open_gallery(page, serve_gallery, grid256)
    names = page.evaluate("performance.getEntriesByType('resource').map(r => r.name.split('/').pop())")
    assert "atlas-thumb.png" in names
    assert not [n for n in names if n.endswith(".thumb.png")]          # no thumbnail file
    assert page.get_attribute("#dg-world", "data-sheet") == "media/atlas-thumb.png"
