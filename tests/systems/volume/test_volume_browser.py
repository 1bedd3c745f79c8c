"""A protein gallery in the viewer: a map of thumbnails arranged on the full-size images,
and the pop-up showing the entry's transfer functions (paper fig. 3)."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import designgallery as dg
from _browser import open_gallery

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_protein_gallery_popup_shows_the_transfer_functions(page, serve_gallery, tmp_path):
    system = dg.system("protein", width=60, height=60, thumb_size=30)
    folder = dg.build(system, out=tmp_path / "g", n=8, trials=64, executor="serial", progress=False)
    doc = open_gallery(page, serve_gallery, folder)
    # the protein system arranges on its full-size images (§3.3), and the gallery says so
    assert doc["arrangement"]["kind"] == "map" and doc["arrangement"]["on"] == "media"
    assert page.locator(".dg-thumb").count() == 8
    entry = doc["entries"][3]
    eid = entry["id"]
    page.evaluate(f"dg.view.show('{eid}')")
    page.click("#dg-preview .dg-info-btn")
    page.wait_for_selector(f"#dg-popup .dg-detail-img[data-entry='{eid}']")
    page.wait_for_function("() => document.querySelector('#dg-popup .dg-detail-img').naturalWidth > 0")
    size = page.evaluate("[document.querySelector('#dg-popup .dg-detail-img').naturalWidth,"
                         " document.querySelector('#dg-popup .dg-detail-img').naturalHeight]")
    assert size == [360, 240]
    assert page.get_attribute("#dg-popup .dg-detail-img", "src").endswith(entry["media"]["detail"].split("/")[-1])
    # the pop-up's picture is this entry's: its colour strip shows the entry's own bands
    img = np.asarray(Image.open(folder / entry["media"]["detail"]).convert("RGB"))
    strip = img[240 - 62 + 6 + 10, 34:350]  # middle row of the colour strip
    bps = sorted(entry["input"][f"colour_b{i}"] for i in range(5))
    edges = [0.0, *bps, 255.0]
    colours = {(255, 0, 0), (255, 255, 0), (0, 255, 0), (0, 255, 255), (0, 0, 255), (255, 0, 255)}
    seen = {tuple(int(c) for c in px) for px in strip} & colours
    wide = sum(1 for a, b in zip(edges[:-1], edges[1:]) if (b - a) / 255 * 316 > 3)
    assert len(seen) >= wide
    params = page.eval_on_selector_all("#dg-popup .dg-params tr", "rs => rs.map(r => r.dataset.param)")
    assert params == system.space.names
    assert not page.js_errors
