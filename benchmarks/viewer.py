"""Viewer benchmark in headless Chromium (Playwright + Debian chromium, SwiftShader, no GPU).

1. First paint of a 584-entry hierarchy gallery (w = 8, h = 3; 128×100 medium images): time from
   navigation start to the ``dg-first-paint`` mark (gallery.json parsed, the first row decoded,
   one animation frame later). Goal ≤ 1 s. Baseline in the same run: a page that only fetches and
   parses the same gallery.json (what any viewer must pay). Also the map interface with 256
   entries (the paper's volume-rendering count), where first paint waits for every thumbnail:
   drawn from the one thumbnail sheet a build writes (gallery.json ``atlas``), against the
   same gallery without the sheet (256 thumbnail files, as before) as the baseline, with where
   the time goes (fetching the thumbnails, decoding them, the rest: script and layout).
2. Palette recomposite rate with 8 full-size 512×400 linear lights, every weight changing every
   frame (intensity and temperature of all 8 slots), composite + tone map + read back from the
   canvas. Goal ≥ 30 frames/s. Both back ends are measured side by side (WebGL2 and the JS float
   loop; the ratio WebGL2 / JS is the baseline comparison), then "auto", the page's default,
   which times both itself and keeps the faster. Also: the live path through a slider
   ``input`` event (DOM event + label update + composite).

Usage::

    PYTHONPATH=src python benchmarks/viewer.py [--frames 60] [--repeats 5]
    PYTHONPATH=src python benchmarks/viewer.py --screenshots docs/images   # README pictures
    PYTHONPATH=src python benchmarks/viewer.py --map-only                  # only the 256-entry map
    PYTHONPATH=src python benchmarks/viewer.py --layouts GALLERY --screenshots docs/images
        # the map of a built gallery in both layouts (docs/images/map-mds.png, map-grid.png,
        # and map-grid-stage.png: the grid at the first thumbnail stage)
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from designgallery.viewer import start_server  # noqa: E402
from designgallery.viewer._sample import hierarchy_gallery, map_gallery  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]

FRAME_LOOP = """async ([n]) => {
  const p = dg.palette;
  const ids = dg.gallery.arrangement.roots.map(r => r.entry);
  await Promise.all(ids.map((id, k) => p.put(id, k)));
  if (Number(p.canvas.dataset.lights) !== 8) throw new Error('lights: ' + p.canvas.dataset.lights);
  p.render(); p.comp.finish();                    // warm-up (texture upload, JIT, decode)
  const t0 = performance.now();
  for (let f = 0; f < n; f++) {
    p.slots.forEach((s, k) => {
      s.intensity = 0.5 + ((f + k) % 7) / 7;
      s.kelvin = 2000 + 1000 * ((f + 3 * k) % 9);
    });
    p.render();
    p.comp.finish();
  }
  const t1 = performance.now();
  for (let f = 0; f < n; f++) p.set(f % 8, {intensity: 0.5 + (f % 5) / 5});
  p.comp.finish();
  const t2 = performance.now();
  return {fps: n / ((t1 - t0) / 1000), slider_fps: n / ((t2 - t1) / 1000), kind: p.comp.kind,
          race: p.timings,
          size: [p.canvas.width, p.canvas.height]};
}"""

JSON_ONLY = """async () => {
  const t = performance.now();
  const g = await (await fetch('gallery/gallery.json', {cache: 'no-cache'})).json();
  return {ms: performance.now() - t + performance.getEntriesByType('navigation')[0].responseEnd,
          n: g.entries.length};
}"""


def make_bench_gallery(root: Path) -> Path:
    t = time.perf_counter()
    g = hierarchy_gallery(root / "h584", size=(128, 100), linear_size=(512, 400),
                          linear_levels={0}, full=False)
    print(f"[gallery: 584 entries, 8 linear 512×400 lights, written in "
          f"{time.perf_counter() - t:.1f} s]")
    return g


MAP_TIMES = """() => {
  const res = performance.getEntriesByType('resource').filter(r => /thumb\.png$/.test(r.name));
  const fp = performance.getEntriesByName('dg-first-paint')[0].startTime;
  const json = performance.getEntriesByType('resource').find(r => r.name.endsWith('gallery.json'));
  const parsed = performance.getEntriesByName('dg-gallery-parsed')[0];
  return {fp, n: res.length, json_end: json ? json.responseEnd : null,
          parsed: parsed ? parsed.startTime : null,
          fetch: res.length ? Math.max(...res.map(r => r.responseEnd)) - Math.min(...res.map(r => r.startTime)) : 0,
          last_fetch: res.length ? Math.max(...res.map(r => r.responseEnd)) : 0};
}"""


def bench_map(browser, tmp: Path, repeats: int) -> None:
    """First paint of the 256-entry map: one thumbnail sheet against 256 thumbnail files."""
    rows = {}
    for name, atlas in (("256 files (baseline)", False), ("one sheet", True)):
        g = map_gallery(tmp / f"m256-{atlas}", n=256, frames=8, atlas=atlas, grid=True)
        srv = start_server(g)
        runs = []
        for _ in range(repeats):
            ctx = browser.new_context(viewport={"width": 1400, "height": 900})
            pg = ctx.new_page()
            pg.add_init_script("performance.setResourceTimingBufferSize(1000)")
            pg.goto(srv.url)
            pg.wait_for_selector("body[data-ready='1']", timeout=60000)
            runs.append(pg.evaluate(MAP_TIMES))
            ctx.close()
        srv.shutdown()
        rows[name] = runs
        fp = statistics.median(r["fp"] for r in runs)
        fetch = statistics.median(r["fetch"] for r in runs)
        after = statistics.median(r["fp"] - r["last_fetch"] for r in runs)
        parsed = statistics.median(r["parsed"] for r in runs)
        print(f"first paint, 256-entry map, {name}: median {fp:.0f} ms over {repeats} loads "
              f"(min {min(r['fp'] for r in runs):.0f}, max {max(r['fp'] for r in runs):.0f}); goal "
              f"1000 ms → ratio {1000 / fp:.2f}")
        print(f"  where the time goes: page, scripts and gallery.json parsed at {parsed:.0f} ms; "
              f"{runs[0]['n']} thumbnail request(s) spanning {fetch:.0f} ms; then {after:.0f} ms from "
              f"the last thumbnail to the paint (decode, 256 elements placed, one frame)")
    base, new = (statistics.median(r["fp"] for r in rows[k]) for k in rows)
    print(f"  256 files / one sheet = {base / new:.2f}")


def bench(frames: int, repeats: int, map_only: bool = False) -> None:
    from playwright.sync_api import sync_playwright
    c0 = time.process_time()
    if map_only:
        with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            try:
                bench_map(browser, Path(tmp), repeats)
            finally:
                browser.close()
        print(f"(headless Chromium on a shared 2-core machine; this process's CPU "
              f"{time.process_time() - c0:.1f} s, the browser's not counted)")
        return
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        g = make_bench_gallery(Path(tmp))
        srv = start_server(g)
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            paints, base = [], []
            for _ in range(repeats):
                ctx = browser.new_context(viewport={"width": 1400, "height": 900})
                pg = ctx.new_page()
                pg.goto(srv.url)
                pg.wait_for_selector("body[data-ready='1']", timeout=60000)
                paints.append(pg.evaluate(
                    "performance.getEntriesByName('dg-first-paint')[0].startTime"))
                pg.goto(srv.url + "favicon-none.html", wait_until="commit")  # any 404 page
                base.append(pg.evaluate(JSON_ONLY)["ms"])
                ctx.close()
            fp, fb = statistics.median(paints), statistics.median(base)
            print(f"first paint, 584 entries: median {fp:.0f} ms over {repeats} loads "
                  f"(min {min(paints):.0f}, max {max(paints):.0f}); goal 1000 ms → "
                  f"ratio goal/measured = {1000 / fp:.2f}")
            print(f"  baseline (fetch + parse gallery.json only): {fb:.0f} ms → viewer/baseline "
                  f"= {fp / fb:.2f}")
            bench_map(browser, Path(tmp), repeats)
            rates = {}
            for backend in ("gl", "js", "auto"):
                ctx = browser.new_context(viewport={"width": 1400, "height": 900})
                pg = ctx.new_page()
                pg.goto(srv.url + f"?composite={backend}")
                pg.wait_for_selector("body[data-ready='1']", timeout=60000)
                r = pg.evaluate(FRAME_LOOP, [frames])
                rates[backend] = r
                print(f"palette, 8 lights {r['size'][0]}×{r['size'][1]}, back end {r['kind']}: "
                      f"{r['fps']:.1f} frames/s all weights changing (goal 30 → ratio "
                      f"{r['fps'] / 30:.2f}); slider path {r['slider_fps']:.1f} frames/s")
                if backend == "auto":
                    print(f"  auto chose {r['kind']} from its own timing: {r['race']}")
                ctx.close()
            print(f"  WebGL2 / JS float loop = {rates['gl']['fps'] / rates['js']['fps']:.2f}")
        finally:
            browser.close()
            srv.shutdown()
    print("(headless Chromium, software GL (SwiftShader), on a shared 2-core machine: "
          f"figures vary with load; this process's CPU {time.process_time() - c0:.1f} s)")


def screenshots(out: Path) -> None:
    """Pictures of both interfaces for docs/ and the README."""
    from playwright.sync_api import sync_playwright
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        h = hierarchy_gallery(Path(tmp) / "h", size=(128, 100), linear_size=(512, 400),
                              linear_levels={0, 1}, full=False)
        m = map_gallery(Path(tmp) / "m", n=60, size=(256, 200), thumb=(64, 50))
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        pg = browser.new_page(viewport={"width": 1400, "height": 900})
        srv = start_server(h)
        pg.goto(srv.url)
        pg.wait_for_selector("body[data-ready='1']")
        pg.evaluate("""async () => {
            const v = dg.view, r = dg.gallery.arrangement.roots;
            await v.choose(0, r[3]); await v.choose(1, r[3].children[2]);
            const p = dg.palette;
            await p.put(r[1].entry, 0); await p.put(r[3].children[2].entry, 1);
            await p.put(r[6].entry, 2);
            p.set(0, {intensity: 0.9, kelvin: 3000}); p.set(1, {intensity: 0.7, kelvin: 9500});
            p.set(2, {intensity: 0.5, kelvin: 5200});
        }""")
        pg.wait_for_timeout(300)
        pg.screenshot(path=str(out / "hierarchy.png"))
        pg.locator("#dg-palette").screenshot(path=str(out / "palette.png"))
        srv.shutdown()
        srv = start_server(m)
        pg.goto(srv.url)
        pg.wait_for_selector("body[data-ready='1']")
        ids = pg.evaluate("dg.gallery.entries.map(e => e.id)")
        pg.evaluate("""(ids) => { const v = dg.view;
            [0, 2, 4, 7, 11, 13, 16].forEach((s, k) => v.put(ids[k * 7 + 3], s));
            v.show(ids[20]); }""", ids)
        pg.check("#dg-lines-toggle")
        pg.hover(".dg-slot[data-slot='4']")
        pg.wait_for_timeout(400)
        pg.screenshot(path=str(out / "map.png"))
        pg.evaluate("(id) => document.querySelector('#dg-preview .dg-info-btn').click()", ids[20])
        pg.wait_for_selector("#dg-popup .dg-detail-img")
        pg.wait_for_timeout(200)
        pg.locator("#dg-popup").screenshot(path=str(out / "popup.png"))
        srv.shutdown()
        browser.close()
    print("wrote", ", ".join(str(out / f) for f in
                             ("hierarchy.png", "palette.png", "map.png", "popup.png")))


def layouts(gallery: Path, out: Path) -> None:
    """The map of a built gallery in both layouts, and the share of thumbnails fully visible."""
    from playwright.sync_api import sync_playwright
    out.mkdir(parents=True, exist_ok=True)
    visible = """() => { const ts = [...document.querySelectorAll('.dg-thumb')];
      return [ts.filter(t => { const r = t.getBoundingClientRect(), e = 1.5;
        return [[(r.left + r.right) / 2, (r.top + r.bottom) / 2], [r.left + e, r.top + e],
                [r.right - e, r.top + e], [r.left + e, r.bottom - e], [r.right - e, r.bottom - e]]
          .every(([x, y]) => document.elementFromPoint(x, y) === t); }).length, ts.length]; }"""
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        pg = browser.new_page(viewport={"width": 1400, "height": 900})
        srv = start_server(gallery)
        for layout in ("mds", "grid"):
            pg.goto(srv.url + f"?layout={layout}")
            pg.wait_for_selector("body[data-ready='1']")
            pg.wait_for_timeout(300)
            seen, n = pg.evaluate(visible)
            print(f"{layout}: {seen} of {n} thumbnails fully visible at the initial zoom "
                  f"({100 * seen / n:.0f} %)")
            pg.locator("#dg-panel").screenshot(path=str(out / f"map-{layout}.png"))
        if pg.locator("#dg-stage").count():          # the grid at the first stage
            pg.select_option("#dg-stage", pg.eval_on_selector("#dg-stage option:nth-child(2)", "o => o.value"))
            pg.wait_for_function("() => !('busy' in document.getElementById('dg-view-ctl').dataset)")
            pg.wait_for_timeout(300)
            pg.locator("#dg-panel").screenshot(path=str(out / "map-grid-stage.png"))
        srv.shutdown()
        browser.close()
    from PIL import Image
    for f in sorted(out.glob("map-*.png")):      # 192 colours: a third of the bytes, same look
        Image.open(f).convert("RGB").quantize(192, method=Image.Quantize.MEDIANCUT,
                                              dither=Image.Dither.NONE).save(f, optimize=True)
    print("wrote", ", ".join(str(p) for p in sorted(out.glob("map-*.png"))))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--screenshots", type=Path, default=None,
                    help="write README pictures to this folder instead of benchmarking")
    ap.add_argument("--map-only", action="store_true", help="only the 256-entry map's first paint")
    ap.add_argument("--layouts", type=Path, default=None, metavar="GALLERY",
                    help="with --screenshots: the map of this gallery in both layouts")
    a = ap.parse_args()
    if a.layouts:
        layouts(a.layouts, a.screenshots or Path("docs/images"))
    elif a.screenshots:
        screenshots(a.screenshots)
    else:
        bench(a.frames, a.repeats, a.map_only)
