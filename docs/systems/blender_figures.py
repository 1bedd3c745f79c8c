"""Make docs/images/blender-map.png and blender-lights-palette.png from the two demo galleries.

    PYTHONPATH=src python benchmarks/blender.py --demo --out /tmp/demos   # builds both
    PYTHONPATH=src python docs/systems/blender_figures.py /tmp/demos/blender /tmp/demos/blender-lights

Screenshots of the real viewer in headless Chromium: the parameter gallery's map with a few
entries in slots and one shown full size, and the light gallery's hierarchy with three
lights in the palette.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

IMAGES = Path(__file__).resolve().parents[1] / "images"
CHROMIUM = os.environ.get("DESIGNGALLERY_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def main(params: Path, lights: Path | None = None) -> None:
    from playwright.sync_api import sync_playwright

    from designgallery.viewer.server import start_server
    IMAGES.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        pg = browser.new_page(viewport={"width": 1400, "height": 900})
        srv = start_server(params, port=0)
        pg.goto(srv.url)
        pg.wait_for_selector("body[data-ready='1']")
        ids = pg.evaluate("dg.gallery.entries.map(e => e.id)")
        pg.evaluate("""(ids) => { const v = dg.view;
            [0, 2, 4, 7, 11, 13, 16].forEach((s, k) => v.put(ids[k * 8 + 3], s));
            v.show(ids[21]); }""", ids)
        pg.wait_for_timeout(600)
        pg.screenshot(path=str(IMAGES / "blender-map.png"))
        print("wrote", IMAGES / "blender-map.png")
        srv.shutdown()
        if lights is None:
            browser.close()
            return
        srv = start_server(lights, port=0)
        pg.goto(srv.url)
        pg.wait_for_selector("body[data-ready='1']")
        pg.evaluate("""async () => {
            const v = dg.view, r = dg.gallery.arrangement.roots;
            await v.choose(0, r[2]); await v.choose(1, r[2].children[1]);
            const p = dg.palette;
            await p.put(r[0].entry, 0); await p.put(r[2].children[1].entry, 1); await p.put(r[5].entry, 2);
            p.set(0, {intensity: 0.8, kelvin: 3200}); p.set(1, {intensity: 0.7, kelvin: 9000});
            p.set(2, {intensity: 0.6, kelvin: 5500});
        }""")
        pg.wait_for_timeout(600)
        pg.screenshot(path=str(IMAGES / "blender-lights-palette.png"))
        print("wrote", IMAGES / "blender-lights-palette.png")
        srv.shutdown()
        browser.close()


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    main(*[Path(a) for a in sys.argv[1:]])
