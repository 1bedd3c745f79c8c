"""The viewer in real Chromium (Playwright): both interfaces of the paper on generated galleries.

Expected pixels come from Python: the linear images on disk (media.read_linear), the documented
temperature function (viewer._colour.kelvin_to_rgb) and tone curve (media.tonemap).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from designgallery import media
from designgallery.viewer import kelvin_to_rgb

from _browser import canvas_pixels, centre, drag, open_gallery, topmost_thumbs
from _galleries import hierarchy_gallery, map_gallery

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def hier(tmp_path_factory):
    return hierarchy_gallery(tmp_path_factory.mktemp("hier") / "g", size=(64, 50))


@pytest.fixture(scope="module")
def mapg(tmp_path_factory):
    return map_gallery(tmp_path_factory.mktemp("map") / "g", n=30, frames=16, fps=20)


# --------------------------------------------------------------------------- hierarchy

def test_hierarchy_three_levels(page, serve_gallery, hier):
    doc = open_gallery(page, serve_gallery, hier)
    roots = doc["arrangement"]["roots"]
    row = lambda lvl: page.eval_on_selector_all(  # noqa: E731
        f".dg-row[data-level='{lvl}'] .dg-cell", "cs => cs.map(c => c.dataset.entry)")
    assert row(0) == [n["entry"] for n in roots]
    assert row(1) == [] and row(2) == []
    node = roots[2]
    page.click(f".dg-row[data-level='0'] [data-entry='{node['entry']}']")
    assert row(1) == [n["entry"] for n in node["children"]]
    child = node["children"][5]
    page.click(f".dg-row[data-level='1'] [data-entry='{child['entry']}']")
    assert row(2) == [n["entry"] for n in child["children"]]
    leaf = child["children"][7]["entry"]
    page.click(f".dg-row[data-level='2'] [data-entry='{leaf}']")
    assert page.get_attribute("#dg-chosen", "data-entry") == leaf
    # choosing another top image replaces the rows below it
    page.click(f".dg-row[data-level='0'] [data-entry='{roots[0]['entry']}']")
    assert row(1) == [n["entry"] for n in roots[0]["children"]] and row(2) == []
    # the images really load
    page.wait_for_function("() => [...document.querySelectorAll(\".dg-row[data-level='1'] img\")]"
                           ".every(i => i.complete)")
    sizes = page.eval_on_selector_all(".dg-row[data-level='1'] img",
                                      "is => is.map(i => [i.naturalWidth, i.complete])")
    assert sizes == [[64, True]] * 8
    # full size on demand: click a chosen image again
    page.click(f".dg-row[data-level='0'] [data-entry='{roots[0]['entry']}']")
    page.wait_for_selector("#dg-large img")
    assert page.get_attribute("#dg-large", "data-entry") == roots[0]["entry"]
    assert page.get_attribute("#dg-large img", "src").endswith(f"{roots[0]['entry']}.full.png")
    assert not page.js_errors


def test_trace_drawn(page, serve_gallery, hier):
    doc = open_gallery(page, serve_gallery, hier)
    drawn = dict(page.eval_on_selector_all(
        "#dg-trace polyline", "ps => ps.map(p => [p.dataset.series, [...p.points].map(q => [q.x, q.y])])"))
    W, H = (float(page.get_attribute("#dg-trace", k)) for k in ("width", "height"))
    tr = doc["trace"]
    ev = np.asarray(tr["evaluations"], float)
    assert sorted(drawn) == ["mean_nn", "min_nn"]
    # fig. 6 drawn as a chart: both series on one pair of linear axes, evaluations to the
    # right and distance upwards (SVG y grows downwards). So every vertex (px, py) of both
    # polylines must be  px = a + b * evaluations,  py = c + e * value,  b > 0 > e,
    # with the same a, b, c, e for the two series: fit those to what was drawn; every vertex
    # must then sit where its data point maps (the points are written with 0.1 px precision).
    P = {k: np.asarray(drawn[k], float) for k in drawn}
    assert all(P[k].shape == (len(ev), 2) for k in P)
    evs = np.concatenate([ev, ev])
    vals = np.concatenate([np.asarray(tr["min_nn"], float), np.asarray(tr["mean_nn"], float)])
    px = np.concatenate([P["min_nn"][:, 0], P["mean_nn"][:, 0]])
    py = np.concatenate([P["min_nn"][:, 1], P["mean_nn"][:, 1]])
    (b, a), *_ = np.linalg.lstsq(np.column_stack([evs, np.ones_like(evs)]), px, rcond=None)
    (e, c), *_ = np.linalg.lstsq(np.column_stack([vals, np.ones_like(vals)]), py, rcond=None)
    assert b > 0 > e
    np.testing.assert_allclose(a + b * evs, px, atol=0.1)
    np.testing.assert_allclose(c + e * vals, py, atol=0.1)
    assert px.min() >= 0 and px.max() <= W and py.min() >= 0 and py.max() <= H
    assert px.max() - px.min() > W / 2 and py.max() - py.min() > H / 2   # the data fill the plot
    marks = page.evaluate("performance.getEntriesByName('dg-first-paint').length")
    assert marks == 1 and page.evaluate("dg.firstPaint") > 0


@pytest.mark.parametrize("backend", ["gl", "js", "auto"])
def test_palette_composites_in_linear_light(page, serve_gallery, hier, backend):
    doc = open_gallery(page, serve_gallery, hier, f"?composite={backend}")
    want = {"gl": ["webgl2"], "js": ["js"], "auto": ["webgl2", "js"]}[backend]
    assert page.get_attribute("#dg-composite", "data-backend") in want
    a, b = doc["arrangement"]["roots"][1]["entry"], doc["arrangement"]["roots"][4]["entry"]
    byid = {e["id"]: e for e in doc["entries"]}
    L = {k: media.read_linear(hier / byid[k]["media"]["linear"]["path"], 64, 50) for k in (a, b)}

    drag(page, f".dg-row[data-level='0'] .dg-cell[data-entry='{a}']", ".dg-pslot[data-slot='0']")
    drag(page, f".dg-row[data-level='0'] .dg-cell[data-entry='{b}']", ".dg-pslot[data-slot='1']")
    page.wait_for_selector("#dg-composite[data-lights='2']", timeout=15000)
    assert page.get_attribute(".dg-pslot[data-slot='0']", "data-entry") == a
    assert page.get_attribute(".dg-pslot[data-slot='1']", "data-entry") == b
    if backend == "auto":   # both were timed on the real lights; the faster one is shown
        t = page.evaluate("dg.palette.timings")
        assert set(t["ms"]) == {"webgl2", "js"} and t["chosen"] == min(t["ms"], key=t["ms"].get)
        assert page.get_attribute("#dg-composite", "data-backend") == t["chosen"]
        assert page.locator("#dg-composite").count() == 1

    def check(expected_linear, exposure=1.0):
        got = canvas_pixels(page, "#dg-composite")[:, :, :3].astype(int)
        exp = media.tonemap(expected_linear, exposure).astype(int)
        err = np.abs(got - exp)
        assert err.max() <= 2 and err.mean() < 0.3, (err.max(), err.mean())
        return exp

    e0 = check(L[a] + L[b])
    page.evaluate("dg.palette.set(0, {intensity: 2.5})")
    e1 = check(2.5 * L[a] + L[b])
    page.evaluate("dg.palette.set(1, {kelvin: 3000})")
    e2 = check(2.5 * L[a] + kelvin_to_rgb(3000) * L[b])
    page.evaluate("""() => { const x = document.getElementById('dg-exposure');
                     x.value = '-1'; x.dispatchEvent(new Event('input')); }""")
    e3 = check(2.5 * L[a] + kelvin_to_rgb(3000) * L[b], 0.5)
    with page.expect_download() as dl:                  # the lighting design, as JSON
        page.click("#dg-palette-export")
    design = json.loads(open(dl.value.path()).read())
    assert design["exposure"] == 0.5
    assert [(x["slot"], x["entry"], x["intensity"], x["kelvin"]) for x in design["lights"]] == \
        [(0, a, 2.5, 6500), (1, b, 1.0, 3000)]
    assert design["lights"][1]["rgb"] == pytest.approx(kelvin_to_rgb(3000))
    assert design["lights"][0]["input"] == byid[a]["input"]
    # each step changed the picture a lot, so matching is not an accident
    for p, q in [(e0, e1), (e1, e2), (e2, e3)]:
        assert np.abs(p - q).max() > 20
    # the slider moves the light the other way too: remove one light
    page.click(".dg-pslot[data-slot='0'] .dg-remove")
    page.wait_for_selector("#dg-composite[data-lights='1']")
    check(kelvin_to_rgb(3000) * L[b], 0.5)
    assert not page.js_errors


# --------------------------------------------------------------------------- map

def test_map_pan_and_zoom(page, serve_gallery, mapg):
    open_gallery(page, serve_gallery, mapg)
    ids = topmost_thumbs(page)
    t = f".dg-thumb[data-entry='{ids[0]}']"
    before = page.locator(t).bounding_box()
    # find an empty spot of the panel to grab
    spot = page.evaluate("""() => {
        const p = document.getElementById('dg-panel').getBoundingClientRect();
        for (let y = p.top + 5; y < p.bottom; y += 7)
          for (let x = p.left + 5; x < p.right; x += 7) {
            const e = document.elementFromPoint(x, y);
            if (e && (e.id === 'dg-panel' || e.id === 'dg-world')) return [x, y];
        }}""")
    page.mouse.move(*spot)
    page.mouse.down()
    page.mouse.move(spot[0] + 60, spot[1] + 35, steps=5)
    page.mouse.up()
    after = page.locator(t).bounding_box()
    assert after["x"] - before["x"] == pytest.approx(60, abs=0.6)
    assert after["y"] - before["y"] == pytest.approx(35, abs=0.6)
    # zoom in about a point: that point stays put, distances from it grow by the factor
    s0 = float(page.get_attribute("#dg-world", "data-scale"))
    cx, cy = spot[0] + 100, spot[1] + 50
    page.mouse.move(cx, cy)
    page.mouse.wheel(0, -300)
    scale = "() => Number(document.getElementById('dg-world').dataset.scale)"
    page.wait_for_function(f"{scale} > {s0}")
    s1 = float(page.get_attribute("#dg-world", "data-scale"))
    f = s1 / s0
    assert f == pytest.approx(np.exp(300 * 0.0015), rel=1e-3)
    zoomed = page.locator(t).bounding_box()
    assert zoomed["width"] == pytest.approx(after["width"] * f, rel=1e-3)
    assert zoomed["x"] - cx == pytest.approx((after["x"] - cx) * f, abs=0.6)
    assert zoomed["y"] - cy == pytest.approx((after["y"] - cy) * f, abs=0.6)
    page.mouse.wheel(0, 300)
    page.wait_for_function(f"{scale} < {s1}")
    assert float(page.get_attribute("#dg-world", "data-scale")) == pytest.approx(s0, rel=1e-6)
    assert not page.js_errors


def test_map_select_drag_hover_lines(page, serve_gallery, mapg):
    open_gallery(page, serve_gallery, mapg)
    ids = topmost_thumbs(page)
    a, b = ids[0], ids[1]
    page.click(f".dg-thumb[data-entry='{a}']")                   # full-size image comes up
    assert page.get_attribute("#dg-preview", "data-entry") == a
    assert page.get_attribute("#dg-preview img", "src").endswith(f"{a}.full.png")
    drag(page, "#dg-preview img", ".dg-slot[data-slot='2']")      # … and goes into a slot
    drag(page, f".dg-thumb[data-entry='{b}']", ".dg-slot[data-slot='13']")
    assert page.get_attribute(".dg-slot[data-slot='2']", "data-entry") == a
    assert page.get_attribute(".dg-slot[data-slot='13']", "data-entry") == b
    hl = lambda sel: "dg-hl" in (page.get_attribute(sel, "class") or "")  # noqa: E731
    page.hover(".dg-slot[data-slot='2']")                          # slot → thumbnail
    assert hl(f".dg-thumb[data-entry='{a}']") and not hl(f".dg-thumb[data-entry='{b}']")
    page.mouse.move(2, 2)
    assert not hl(f".dg-thumb[data-entry='{a}']")
    page.hover(f".dg-thumb[data-entry='{b}']")                     # thumbnail → slot
    assert hl(".dg-slot[data-slot='13']") and not hl(".dg-slot[data-slot='2']")
    page.mouse.move(2, 2)
    assert not hl(".dg-slot[data-slot='13']")
    # lines from slots to thumbnails, off by default
    assert page.locator("#dg-lines line").count() == 0
    page.check("#dg-lines-toggle")
    lines = page.eval_on_selector_all("#dg-lines line", """ls => ls.map(l => [l.dataset.entry,
        l.x2.baseVal.value, l.y2.baseVal.value])""")
    root = page.locator("#dg-map").bounding_box()
    assert sorted(x[0] for x in lines) == sorted([a, b])
    for eid, x2, y2 in lines:
        cx, cy = centre(page.locator(f".dg-thumb[data-entry='{eid}']").bounding_box())
        assert x2 + root["x"] == pytest.approx(cx, abs=1)
        assert y2 + root["y"] == pytest.approx(cy, abs=1)
    page.uncheck("#dg-lines-toggle")
    assert page.locator("#dg-lines line").count() == 0
    # every picture of an entry says which entry it shows
    assert page.eval_on_selector_all("img, canvas.dg-anim",
                                     "es => es.filter(e => !e.dataset.entry).length") == 0
    assert not page.js_errors


def test_popup_and_export(page, serve_gallery, mapg):
    doc = open_gallery(page, serve_gallery, mapg)
    entry = doc["entries"][7]
    eid = entry["id"]
    page.evaluate(f"dg.view.show('{eid}')")
    page.click("#dg-preview .dg-info-btn")
    page.wait_for_selector("#dg-popup .dg-detail-img")
    assert page.get_attribute("#dg-popup", "data-entry") == eid
    params = page.eval_on_selector_all("#dg-popup .dg-params tr", """rs => rs.map(r =>
        [r.dataset.param, r.children[1].textContent])""")
    assert [p[0] for p in params] == [d["name"] for d in doc["system"]["space"]]
    for name, text in params:
        v = entry["input"][name]
        assert (float(text) == pytest.approx(v, rel=1e-4)) if isinstance(v, float) else text == v
    details = page.eval_on_selector_all("#dg-popup .dg-details tr", """rs => rs.map(r =>
        [r.dataset.detail, Number(r.children[1].textContent)])""")
    assert dict(details) == pytest.approx(entry["detail"], rel=1e-4)
    page.wait_for_function(
        "() => document.querySelector('#dg-popup .dg-detail-img').naturalWidth > 0")
    assert page.evaluate("document.querySelector('#dg-popup .dg-detail-img').naturalWidth") == 160
    with page.expect_download() as dl:
        page.click("#dg-popup .dg-dl")
    rec = json.loads(open(dl.value.path()).read())
    space = doc["system"]["space"]
    expected = [d["options"].index(entry["input"][d["name"]]) if d["kind"] == "choice"
                else entry["input"][d["name"]] for d in space]
    assert rec["entry"] == eid and rec["vector"] == expected and rec["input"] == entry["input"]
    page.click("#dg-popup .dg-cp")                       # clipboard (or its fallback) works
    page.wait_for_selector("#dg-popup .dg-cp:text('copied')")
    page.keyboard.press("Escape")
    assert page.locator("#dg-popup").count() == 0
    assert not page.js_errors


def test_animations_play_together(page, serve_gallery, mapg):
    doc = open_gallery(page, serve_gallery, mapg)
    byid = {e["id"]: e for e in doc["entries"]}
    ids = topmost_thumbs(page)[:2]
    for k, eid in enumerate(ids):
        drag(page, f".dg-thumb[data-entry='{eid}']", f".dg-slot[data-slot='{k}']")
    sel = [f"canvas.dg-anim[data-entry='{eid}']" for eid in ids]
    for s in sel:
        page.wait_for_selector(f"{s}[data-frame='0']")
    frames = {eid: media.read_animation_frames(mapg / byid[eid]["media"]["animation"]["path"],
                                               byid[eid]["media"]["animation"]) for eid in ids}

    def shown(eid, s):
        px = canvas_pixels(page, s)[:, :, :3]
        hits = [i for i, f in enumerate(frames[eid]) if np.array_equal(f[:, :, :3], px)]
        assert hits, "canvas shows no frame of its sprite sheet"
        return hits, px

    still = [shown(eid, s)[1] for eid, s in zip(ids, sel)]
    page.click(".dg-slot[data-slot='1']")                        # plays all slots
    # stop in the same task that sees frame 3: stopping from a later call let a loaded browser
    # wrap the 16-frame loop back to frame 0, the still, first
    page.wait_for_function(f"""() => {{
        if (Number(document.querySelector("{sel[0]}").dataset.frame) < 3) return false;
        dg.animator.stop();
        return true;
    }}""")
    idx = [int(page.get_attribute(s, "data-frame")) for s in sel]
    assert idx[0] == idx[1]                                      # one clock, same fps: in sync
    for (eid, s), before, i in zip(zip(ids, sel), still, idx):
        hits, px = shown(eid, s)
        assert i in hits and not np.array_equal(px, before)
    assert not page.js_errors


# --------------------------------------------------------------------------- server in the page

def test_page_cannot_read_outside(page, serve_gallery, tmp_path):
    g = hierarchy_gallery(tmp_path / "g", branching=2, height=2, size=(16, 10))
    (tmp_path / "secret.txt").write_text("top secret")
    open_gallery(page, serve_gallery, g)
    res = page.evaluate("""async () => {
        const out = {};
        for (const p of ['gallery/%2e%2e/secret.txt', 'gallery/..%2fsecret.txt',
                         '%2e%2e/%2e%2e/etc/passwd', 'gallery/gallery.json']) {
            const r = await fetch(p); out[p] = [r.status, (await r.text()).includes('top secret')];
        }
        return out; }""")
    assert res.pop("gallery/gallery.json") == [200, False]
    for p, (status, leaked) in res.items():
        assert status in (403, 404) and not leaked, p


def test_bad_gallery_says_what_is_wrong(page, serve_gallery, tmp_path):
    (tmp_path / "gallery.json").write_text(json.dumps(
        {"entries": [{"id": "a"}], "system": {}, "arrangement": {"kind": "grid"}}))
    page.goto(serve_gallery(tmp_path))
    page.wait_for_selector("body[data-ready='error']")
    assert "arrangement.kind" in page.text_content("#dg-error")


def test_js_colour_and_half_floats_match_python(page, serve_gallery, hier):
    """The page's temperature function and float16 decoder are the documented ones."""
    open_gallery(page, serve_gallery, hier)
    ts = [1000, 1667, 2000, 2222, 2500, 3000, 4000, 4001, 5000, 6500, 9000, 12000, 30000]
    got = page.evaluate("""async (ts) => {
        const m = await import('/js/colour.js');
        return ts.map(t => m.kelvinToRgb(t)); }""", ts)
    for t, g in zip(ts, got):
        assert g == pytest.approx(kelvin_to_rgb(t), rel=1e-9, abs=1e-12), t
    words = np.arange(0, 65536, 7, dtype=np.uint16)
    words = words[np.isfinite(words.view(np.float16))]
    js = page.evaluate("""async (w) => {
        const m = await import('/js/linear.js');
        return Array.from(m.halfToFloat(Uint16Array.from(w))); }""", words.tolist())
    assert np.array_equal(np.array(js, np.float32), words.view(np.float16).astype(np.float32))
