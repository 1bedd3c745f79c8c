"""Thumbnail stages in Chromium: a particle gallery's map and hierarchy switch every thumbnail
to the chosen stage (start, middle, end) at once. What is on screen is compared with the
stage PNGs the particle system rendered (cropped from a screenshot, against each stage's file
scaled to the thumbnail's box), so a thumbnail left at another stage, or a wrong tile of a
sheet, fails."""
from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

import designgallery as dg
from designgallery._atlas import write_atlases
from designgallery.gallery import Gallery, make_entries

from _browser import open_gallery

pytestmark = pytest.mark.browser

N = 9


def _particles(folder, kind, atlas):
    from designgallery.systems.particles import ParticleSystem
    system = ParticleSystem(duration=2.0, steps=48, size=(96, 72), fps=6, draft={"rate": 6000.0})
    X = system.space.sample(N, rng=2)
    Y = system.map(X)
    ids = [f"p{i}" for i in range(N)]
    recs = system.render(X, folder / "media", ids)
    entries = make_entries(system.space, X, Y, recs, ids)
    if kind == "map":
        arr = dg.arrange(Y, kind="map").to_json(ids)
        from designgallery.arrangement import grid_json
        arr["grid"] = grid_json(ids, [arr["coords"][i] for i in ids])
        arr["layout"] = "grid"
    else:
        arr = dg.arrange(Y, kind="hierarchy", branching=3, height=2)
    Gallery.write(folder, title="particles", system=system, entries=entries, arrangement=arr,
                  atlas=write_atlases(folder, entries, system.stages) if atlas else None)
    return folder


@pytest.fixture(scope="module", params=[True, False], ids=["sheets", "files"])
def pmap(request, tmp_path_factory):
    return _particles(tmp_path_factory.mktemp("pmap") / "g", "map", request.param)


@pytest.fixture(scope="module")
def phier(tmp_path_factory):
    return _particles(tmp_path_factory.mktemp("phier") / "g", "hierarchy", False)


def _shown(page, box):
    png = page.screenshot(clip=box)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), float)


def _error(shown, path):
    h, w = shown.shape[:2]
    want = np.asarray(Image.open(path).convert("RGB").resize((w, h), Image.BILINEAR), float)
    return float(np.abs(shown - want).mean())


def _choose_stage(page, stage):
    page.select_option("#dg-stage", stage)
    page.wait_for_function("() => !('busy' in document.getElementById('dg-view-ctl').dataset)")


def test_map_switches_every_thumbnail_between_three_stages(page, serve_gallery, pmap):
    doc = open_gallery(page, serve_gallery, pmap)
    stages = doc["system"]["stages"]
    assert stages == ["start", "middle", "end"]
    assert page.eval_on_selector_all("#dg-stage option", "os => os.map(o => o.value)") == ["", *stages]
    byid = {e["id"]: e for e in doc["entries"]}
    for stage in ["end", "start", "middle", "", "end"]:
        _choose_stage(page, stage)
        thumbs = page.locator(".dg-thumb")
        assert thumbs.count() == N
        for k in range(N):
            t = thumbs.nth(k)
            eid = t.get_attribute("data-entry")
            m = byid[eid]["media"]
            want = m["stages"][stage] if stage else m["thumb"]
            assert t.get_attribute("data-stage") == stage
            assert t.get_attribute("data-src").endswith(want), (stage, eid)
            shown = _shown(page, t.bounding_box())
            errs = {s: _error(shown, pmap / m["stages"][s]) for s in stages}
            mine = _error(shown, pmap / want)
            assert mine < 12, (stage, eid, mine)
            # it is this stage's picture, not another stage's (nor the sheet's neighbour tile)
            others = [e for s, e in errs.items() if pmap / m["stages"][s] != pmap / want]
            assert all(mine < e for e in others), (stage, eid, mine, errs)
    assert not page.js_errors


def test_hierarchy_rows_follow_the_stage(page, serve_gallery, phier):
    doc = open_gallery(page, serve_gallery, phier)
    byid = {e["id"]: e for e in doc["entries"]}
    root = doc["arrangement"]["roots"][1]

    def srcs(level):
        return page.eval_on_selector_all(f".dg-row[data-level='{level}'] img",
                                         "is => is.map(i => [i.dataset.entry, i.getAttribute('src'), "
                                         "i.complete && i.naturalWidth])")

    _choose_stage(page, "start")
    for eid, src, w in srcs(0):
        assert src.endswith(byid[eid]["media"]["stages"]["start"]) and w == 96
    page.click(f".dg-row[data-level='0'] [data-entry='{root['entry']}']")   # a row shown later
    page.wait_for_function("() => [...document.querySelectorAll(\".dg-row[data-level='1'] img\")]"
                           ".every(i => i.complete)")
    row1 = srcs(1)
    assert [r[0] for r in row1] == [c["entry"] for c in root["children"]]
    for eid, src, w in row1:
        assert src.endswith(byid[eid]["media"]["stages"]["start"]) and w == 96
    _choose_stage(page, "end")
    for level in (0, 1):
        for eid, src, _ in srcs(level):
            assert src.endswith(byid[eid]["media"]["stages"]["end"])
    cell = page.locator(f".dg-row[data-level='1'] img[data-entry='{row1[0][0]}']")
    shown = _shown(page, cell.bounding_box())
    m = byid[row1[0][0]]["media"]["stages"]
    assert _error(shown, phier / m["end"]) < min(_error(shown, phier / m["start"]), 12)
    _choose_stage(page, "")                         # back to the medium images (here: thumbnails)
    for eid, src, _ in srcs(0):
        assert src.endswith(byid[eid]["media"]["thumb"])
    assert not page.js_errors
