"""Make docs/images/tutorial-*.png by running docs/tutorial.md (needs the viewer and Chromium).

    PYTHONPATH=src python docs/make_tutorial_images.py [WORKDIR]

Runs the tutorial's Python blocks as one script in WORKDIR (default a temporary folder),
then draws a contact sheet of the gallery, a refined-gallery sheet, and screenshots of the
viewer and of the notebook display in headless Chromium.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from PIL import Image, ImageDraw

DOCS = Path(__file__).resolve().parent
IMAGES = DOCS / "images"
CHROMIUM = dict(executable_path=os.environ.get("DESIGNGALLERY_CHROMIUM", "/usr/bin/chromium"),
                args=["--headless", "--no-sandbox", "--disable-gpu"])


def sheet(paths, cols, size=96, pad=4, lead=None):
    """Thumbnails in a grid; ``lead`` (a path) shown twice as large on the left."""
    rows = (len(paths) + cols - 1) // cols
    left = (2 * size + 3 * pad) if lead else 0
    img = Image.new("RGB", (left + cols * (size + pad) + pad, max(rows * (size + pad) + pad, left)), (12, 12, 12))
    if lead:
        img.paste(Image.open(lead).convert("RGB").resize((2 * size, 2 * size)), (pad, pad))
        ImageDraw.Draw(img).rectangle([pad - 2, pad - 2, pad + 2 * size + 1, pad + 2 * size + 1], outline=(90, 160, 255), width=2)
    for k, p in enumerate(paths):
        img.paste(Image.open(p).convert("RGB"), (left + pad + (k % cols) * (size + pad), pad + (k // cols) * (size + pad)))
    return img


def main(work: Path):
    from designgallery._notebook import display_order
    from designgallery.gallery import read_gallery
    from designgallery.viewer.server import start_server
    from playwright.sync_api import sync_playwright

    text = (DOCS / "tutorial.md").read_text()
    (work / "supershapes.py").write_text("\n\n".join(re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(DOCS.parent / "src"), os.environ.get("PYTHONPATH", "")]))
    subprocess.run([sys.executable, "supershapes.py"], cwd=work, check=True, env=env)
    parent = read_gallery(work / "galleries" / "supershapes")
    child = read_gallery(work / "galleries" / "supershapes-e0025-r0.1")
    IMAGES.mkdir(exist_ok=True)
    sheet([parent.media_path(i) for i in display_order(parent)], 8).save(IMAGES / "tutorial-thumbnails.png")
    sheet([child.media_path(i) for i in display_order(child)], 8,
          lead=parent.media_path("e0025")).save(IMAGES / "tutorial-refine.png")
    with sync_playwright() as p:
        browser = p.chromium.launch(**CHROMIUM)
        page = browser.new_page(viewport={"width": 1000, "height": 660})
        srv = start_server(parent.folder, port=0)
        try:
            page.goto(srv.url)
            page.wait_for_selector("[data-entry]")
            time.sleep(1.5)
            page.locator('[data-entry="e0044"]').first.click(force=True)   # an entry on top of the map
            time.sleep(1.0)
            page.screenshot(path=IMAGES / "tutorial-viewer.png")
        finally:
            srv.shutdown()
        page = browser.new_page(viewport={"width": 760, "height": 300})   # a fresh page: no viewer CSP
        page.set_content(f'<body style="font-family:sans-serif;margin:12px">{child._repr_html_()}</body>')
        page.screenshot(path=IMAGES / "tutorial-notebook.png", full_page=True)
        browser.close()
    for f in sorted(IMAGES.glob("tutorial-*.png")):    # 8-bit palettes: a quarter of the bytes
        Image.open(f).convert("RGB").quantize(128, dither=Image.Dither.NONE).save(f, optimize=True)
        print(f, Image.open(f).size, f.stat().st_size)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        Path(sys.argv[1]).mkdir(parents=True, exist_ok=True)
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))
