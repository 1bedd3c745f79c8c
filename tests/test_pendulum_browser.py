"""A pendulum gallery in the real viewer (Chromium via Playwright): its animations play.

Expected pixels come from the sprite sheets on disk (designgallery.media.read_animation_frames).
"""
from __future__ import annotations

import base64
import io
import json

import numpy as np
import pytest
from PIL import Image

from designgallery import media

from test_pendulum import build_small_gallery

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def gallery(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pendulum") / "g"
    build_small_gallery(folder, n=8, trials=16)
    return folder


def _centre(page, sel):
    b = page.locator(sel).bounding_box()
    return b["x"] + b["width"] / 2, b["y"] + b["height"] / 2


def _drag(page, src, dst):
    x0, y0 = _centre(page, src)
    x1, y1 = _centre(page, dst)
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x0 + 8, y0 + 8, steps=2)
    page.mouse.move(x1, y1, steps=6)
    page.mouse.up()


def _pixels(page, sel):
    url = page.evaluate("""(sel) => {
        const c = document.querySelector(sel);
        const o = document.createElement('canvas'); o.width = c.width; o.height = c.height;
        o.getContext('2d').drawImage(c, 0, 0);
        return o.toDataURL('image/png');
    }""", sel)
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB"))


def test_pendulum_animation_plays_in_a_slot(page, serve_gallery, gallery):
    page.goto(serve_gallery(gallery))
    page.wait_for_selector("body[data-ready]", timeout=30000)
    assert page.evaluate("document.body.dataset.ready") == "1", page.js_errors
    doc = json.loads((gallery / "gallery.json").read_text())
    assert doc["arrangement"]["kind"] == "map"
    eid = page.evaluate("""[...document.querySelectorAll('.dg-thumb')].find(t => {
        const r = t.getBoundingClientRect();
        return document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2) === t;
    }).dataset.entry""")
    _drag(page, f".dg-thumb[data-entry='{eid}']", ".dg-slot[data-slot='0']")
    sel = f"canvas.dg-anim[data-entry='{eid}']"
    page.wait_for_selector(f"{sel}[data-frame='0']")
    rec = next(e for e in doc["entries"] if e["id"] == eid)["media"]["animation"]
    frames = media.read_animation_frames(gallery / rec["path"], rec)
    first = _pixels(page, sel)
    assert np.array_equal(first, frames[0][:, :, :3])             # the initial state, as rendered
    page.click(".dg-slot[data-slot='0']")                          # a click plays it
    page.wait_for_function(f"() => Number(document.querySelector(\"{sel}\").dataset.frame) >= 5",
                           timeout=20000)
    page.evaluate("dg.animator.stop()")
    i = int(page.get_attribute(sel, "data-frame"))
    now = _pixels(page, sel)
    assert np.array_equal(now, frames[i][:, :, :3])                # shows the frame it says it shows
    assert not np.array_equal(now, first)                          # and the pendulum has moved
    assert not page.js_errors
