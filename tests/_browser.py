"""Helpers for browser tests of galleries: open, drag into a slot, read canvas pixels, and
check that an animation plays frames of its own sprite sheet."""
from __future__ import annotations

import base64
import io
import json

import numpy as np
from PIL import Image

from designgallery import media


def open_gallery(page, serve_gallery, folder, query=""):
    page.goto(serve_gallery(folder) + query)
    page.wait_for_selector("body[data-ready]", timeout=30000)
    assert page.evaluate("document.body.dataset.ready") == "1", page.js_errors
    return json.loads((folder / "gallery.json").read_text())


def centre(box):
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def drag(page, src, dst):
    """Press on `src`, move in steps, release over `dst` (selectors)."""
    x0, y0 = centre(page.locator(src).bounding_box())
    x1, y1 = centre(page.locator(dst).bounding_box())
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x0 + 8, y0 + 8, steps=2)
    page.mouse.move(x1, y1, steps=6)
    page.mouse.up()


def canvas_pixels(page, selector):
    """RGBA uint8 pixels of a canvas (2-D or WebGL) as (h, w, 4), copied losslessly via PNG."""
    url = page.evaluate("""(sel) => {
        const c = document.querySelector(sel);
        const o = document.createElement('canvas'); o.width = c.width; o.height = c.height;
        o.getContext('2d').drawImage(c, 0, 0);
        return o.toDataURL('image/png');
    }""", selector)
    png = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGBA"))


def topmost_thumbs(page):
    """Entry ids of map thumbnails whose centre is not covered by another thumbnail."""
    return page.evaluate("""[...document.querySelectorAll('.dg-thumb')].filter(t => {
        const r = t.getBoundingClientRect();
        return document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2) === t;
    }).map(t => t.dataset.entry)""")


def assert_animation_plays(page, serve_gallery, folder, min_frames=3):
    """Drag a thumbnail of a map gallery into a slot, click it, and check that its canvas
    shows successive frames of the entry's own sprite sheet."""
    doc = open_gallery(page, serve_gallery, folder)
    byid = {e["id"]: e for e in doc["entries"]}
    eid = topmost_thumbs(page)[0]
    drag(page, f".dg-thumb[data-entry='{eid}']", ".dg-slot[data-slot='0']")
    sel = f"canvas.dg-anim[data-entry='{eid}']"
    page.wait_for_selector(f"{sel}[data-frame='0']")
    rec = byid[eid]["media"]["animation"]
    frames = media.read_animation_frames(folder / rec["path"], rec)

    def shown():
        px = canvas_pixels(page, sel)[:, :, :3]
        hits = [i for i, f in enumerate(frames) if np.array_equal(f[:, :, :3], px)]
        assert hits, "the slot's canvas shows no frame of the entry's sprite sheet"
        return hits, px

    _, before = shown()
    page.click(".dg-slot[data-slot='0']")
    # stop in the same task that sees the frame: a later stop() call let a loaded browser wrap
    # the loop back to the first frame
    page.wait_for_function(f"""() => {{
        if (Number(document.querySelector("{sel}").dataset.frame) < {min_frames}) return false;
        dg.animator.stop();
        return true;
    }}""")
    hits, after = shown()
    assert int(page.get_attribute(sel, "data-frame")) in hits
    assert not np.array_equal(before, after), "the animation did not change its canvas"
    assert not page.js_errors


def check_palette_composite(page, serve_gallery, folder, width, height):
    """Drag the first two root entries of a palette gallery into the palette, one after the
    other, and check each composite against the tone-mapped sum of the lights' linear
    media (within 2 levels, 0.3 on average), and that the second light changed it."""
    doc = open_gallery(page, serve_gallery, folder)
    assert doc["system"]["palette"] is True
    a, b = doc["arrangement"]["roots"][0]["entry"], doc["arrangement"]["roots"][1]["entry"]
    byid = {e["id"]: e for e in doc["entries"]}
    L = {k: media.read_linear(folder / byid[k]["media"]["linear"]["path"], width, height) for k in (a, b)}
    drag(page, f".dg-row[data-level='0'] .dg-cell[data-entry='{a}']", ".dg-pslot[data-slot='0']")
    page.wait_for_selector("#dg-composite[data-lights='1']", timeout=15000)
    one = canvas_pixels(page, "#dg-composite")[:, :, :3].astype(int)
    drag(page, f".dg-row[data-level='0'] .dg-cell[data-entry='{b}']", ".dg-pslot[data-slot='1']")
    page.wait_for_selector("#dg-composite[data-lights='2']", timeout=15000)
    two = canvas_pixels(page, "#dg-composite")[:, :, :3].astype(int)
    assert np.abs(two - one).max() > 20                    # adding the second light changed the picture
    for got, lin in ((one, L[a]), (two, L[a] + L[b])):
        assert got.shape == lin.shape
        err = np.abs(got - media.tonemap(lin).astype(int))
        assert err.max() <= 2 and err.mean() < 0.3, (err.max(), err.mean())
    return doc
