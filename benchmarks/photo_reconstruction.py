"""Photo relighting: the proxy reconstructed from the stereo pair against the ground truth.

The figures of docs/systems/lighting.md, *Relighting a photograph*, on the Middlebury 2014
motorcycle pair that scikit-image ships (741×500, downsampled 4×). Its ground-truth disparity
is the yardstick only: the product's proxy is made from the two views.

1. Reconstruction error: Middlebury's bad-pixel rates — the share of pixels with valid ground
   truth whose disparity is off by more than 1 px and by more than 2 px (a pixel without a
   disparity counts as bad) — over the whole frame and over the gallery's 640×500 crop, for

   - OpenCV's block matcher (``StereoBM``, 15×15 window, the same left-right check and hole
     filling: the baseline, a local matcher);
   - semi-global matching (``StereoSGBM``, the product's settings), the pixels its left-right
     check keeps (with their density), then with its holes filled;
   - the product's proxy: the same matches aggregated into planes by sequential RANSAC
     (with the plane count and the share of pixels on a plane).

2. Cost: CPU and wall time of building the photo system from the pair (matching twice,
   planes, the mesh and its BVH) against building it from the ground-truth disparity (the
   same system without the reconstruction), in the same run, and the ratio.

3. The proxies as the renderer sees them: the angle between the stereo proxy's normals and the
   ground truth's (512×400 G-buffers), and 256 random candidate lights rendered on both
   (|stereo − ground truth| / |ground truth|, L1, 64×50); for scale, the same two figures for
   the ground-truth proxy meshed with σ = 4 px instead of 2.

4. With ``--images DIR``: the demo gallery (``src/designgallery/demos/photo.toml``) built
   from the reconstruction and again from the ground truth (``disparity = "ground-truth"``),
   each shown as the photograph and the eight lights of its hierarchy's top level
   (``DIR/photo-stereo.jpg``, ``DIR/photo-ground-truth.jpg``); the disparity maps
   (``DIR/photo-disparity.png``: ground truth, the matches kept, the planar proxy, its planes);
   and the stereo gallery's lights rendered on both proxies, the image difference
   |stereo − ground truth| / |ground truth| (L1): the eight top-level ones at full size, all
   of them at 64×50.

Run: PYTHONPATH=src python benchmarks/photo_reconstruction.py [--images docs/images]
    [--galleries DIR] [--repeat 3]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CROP = slice(50, 690)          # the gallery's 512 : 400 crop of the 741 columns


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def block_matching(left, right, nd):
    """The baseline: OpenCV's local block matcher under the same left-right check."""
    import cv2
    from designgallery.systems.lighting._stereo import lr_checked
    bm = cv2.StereoBM_create(numDisparities=nd, blockSize=15)
    grey = [cv2.cvtColor(np.ascontiguousarray(x), cv2.COLOR_RGB2GRAY) for x in (left, right)]
    return lr_checked(bm.compute, *grey, nd)


def accuracy():
    from designgallery.systems.lighting._photo import motorcycle
    from designgallery.systems.lighting._planes import fit_planes
    from designgallery.systems.lighting._stereo import (_num_disparities, bad_pixel_rate, fill_holes,
                                                        sgbm_disparity)
    left, right, truth, cal = motorcycle(views=True)
    nd = _num_disparities(cal["ndisp"], left.shape[1])
    rows = []
    bm, _, c_bm = _timed(lambda: block_matching(left, right, nd))
    rows.append(("block matching (StereoBM 15×15), holes filled", fill_holes(bm), None, c_bm))
    sg, _, c_sg = _timed(lambda: sgbm_disparity(left, right, max_disparity=cal["ndisp"]))
    rows.append(("SGM, pixels the left-right check keeps", sg, None, c_sg))
    rows.append(("SGM, holes filled", fill_holes(sg), None, c_sg))
    fit, _, c_pl = _timed(lambda: fit_planes(sg, tolerance=0.5))
    rows.append(("SGM + planes (the product's proxy)", fit.disparity, fit, c_sg + c_pl))
    valid = np.isfinite(truth)
    print(f"motorcycle, {left.shape[1]}×{left.shape[0]}, {valid.mean():.1%} of the pixels with ground truth; "
          f"disparities searched 0–{nd - 1} px")
    print(f"{'':48s} {'density':>8s} {'bad 1px':>8s} {'bad 2px':>8s} {'crop 1px':>9s} {'crop 2px':>9s} "
          f"{'planes':>7s} {'on planes':>9s} {'CPU s':>6s}")
    for name, d, f, cpu in rows:
        dens = np.isfinite(d)[valid].mean()
        b1, b2 = bad_pixel_rate(d, truth, 1), bad_pixel_rate(d, truth, 2)
        k1, k2 = bad_pixel_rate(d[:, CROP], truth[:, CROP], 1), bad_pixel_rate(d[:, CROP], truth[:, CROP], 2)
        kept = ""
        if dens < 1:
            ok = valid & np.isfinite(d)
            kept = f"   (on its {dens:.1%}: bad 1px {np.mean(np.abs(d[ok] - truth[ok]) > 1):.1%}, " \
                   f"2px {np.mean(np.abs(d[ok] - truth[ok]) > 2):.1%})"
        print(f"{name:48s} {dens:8.1%} {b1:8.1%} {b2:8.1%} {k1:9.1%} {k2:9.1%} "
              f"{f.count if f else '':>7} {f'{f.planar_fraction:.1%}' if f else '':>9s} {cpu:6.2f}{kept}")
    return left, truth, sg, fit


def cost(repeat):
    from designgallery.systems.lighting import PhotoLightingSystem
    st, gt = [], []
    for _ in range(repeat):                    # alternating, so both see the same load
        st.append(_timed(lambda: PhotoLightingSystem(positions=2))[1:])
        gt.append(_timed(lambda: PhotoLightingSystem(positions=2, disparity="ground-truth"))[1:])
    (sw, sc), (gw, gc) = np.median(st, 0), np.median(gt, 0)
    print(f"\nbuilding the photo system (median of {repeat}): from the stereo pair {sw:.2f} s wall, {sc:.2f} s CPU; "
          f"from the ground truth {gw:.2f} s wall, {gc:.2f} s CPU; the reconstruction costs "
          f"{sc / gc:.1f}× the CPU time ({sc - gc:.2f} CPU-s more)")


def _rel(a, b):
    """L1 image difference |a − b| / |b| per light; NaN where b is black."""
    den = b.sum(axis=(1, 2, 3))
    return np.where(den > 0, np.abs(a - b).sum(axis=(1, 2, 3)) / np.where(den > 0, den, 1), np.nan)


def proxies(n=256):
    """The proxies as the renderer sees them: normals and the same lights, stereo against ground
    truth, beside the ground truth against itself meshed with σ = 4 px instead of 2 (the scale)."""
    from designgallery.systems.lighting import PhotoLightingSystem
    st = PhotoLightingSystem(positions=64)
    gt = PhotoLightingSystem(positions=2, disparity="ground-truth")
    g4 = PhotoLightingSystem(positions=2, disparity="ground-truth", smooth=4.0)
    C = st.candidates()
    X = C[np.random.default_rng(0).choice(len(C), min(n, len(C)), replace=False)]
    Gg, B = gt.gbuffer(512, 400), gt.images(X, 64, 50)
    print(f"\nproxies against the ground truth's (512×400 G-buffer normals; {len(X)} random candidate lights "
          f"of the stereo system at 64×50, |image − ground truth's| / |ground truth's|, L1):")
    for name, s in (("stereo reconstruction (the product)", st), ("ground truth meshed with σ = 4 px", g4)):
        G = s.gbuffer(512, 400)
        ang = np.degrees(np.arccos(np.clip(np.abs((G.N * Gg.N).sum(1)), 0, 1)))[G.hit & Gg.hit]
        r = _rel(s.images(X, 64, 50), B)
        print(f"  {name:36s} normals apart: median {np.median(ang):4.1f}°, "
              f"75th percentile {np.percentile(ang, 75):4.1f}°; "
              f"same lights: median {np.nanmedian(r):.0%}")


def _tiles(folder, photo_lin, size=(256, 200)):
    """The photograph and the hierarchy's top-level lights, 3 × 3 tiles."""
    import json
    from PIL import Image
    from designgallery.media import tonemap
    g = json.loads((folder / "gallery.json").read_text())
    ids = [r["entry"] for r in g["arrangement"]["roots"]][:8]
    by_id = {e["id"]: e for e in g["entries"]}
    ims = [Image.fromarray(tonemap(photo_lin)).resize(size, Image.BOX)]
    ims += [Image.open(folder / by_id[i]["media"]["full"]).convert("RGB").resize(size, Image.BOX) for i in ids]
    sheet = Image.new("RGB", (3 * size[0] + 4, 3 * size[1] + 4), "white")
    for k, im in enumerate(ims):
        sheet.paste(im, ((k % 3) * (size[0] + 2), (k // 3) * (size[1] + 2)))
    return sheet, [by_id[i] for i in ids]


def images(out, galleries):
    from designgallery._build import run_config
    from designgallery.systems.lighting import PhotoLightingSystem
    out.mkdir(parents=True, exist_ok=True)
    demo = REPO / "src" / "designgallery" / "demos" / "photo.toml"
    cfg_gt = galleries / "photo-ground-truth.toml"
    cfg_gt.write_text(demo.read_text().replace('photo = "motorcycle"',
                                               'photo = "motorcycle"\ndisparity = "ground-truth"', 1))
    built = {}
    for name, cfg in (("stereo", demo), ("ground-truth", cfg_gt)):
        folder = galleries / f"photo-{name}"
        if not (folder / "gallery.json").exists():
            _, w, c = _timed(lambda: run_config(cfg, out=folder, progress=False))
            print(f"built the {name} gallery ({cfg.name}) in {w:.1f} s wall, {c:.1f} s CPU (this process)")
        built[name] = folder
    st = PhotoLightingSystem(positions=2)
    gt = PhotoLightingSystem(positions=2, disparity="ground-truth")
    sheet, roots = _tiles(built["stereo"], st.photo)
    sheet.save(out / "photo-stereo.jpg", quality=88)
    _tiles(built["ground-truth"], gt.photo)[0].save(out / "photo-ground-truth.jpg", quality=88)

    rel = _rel
    # The same lights on both proxies: the eight top-level ones at full size, and every light
    # of the stereo gallery as its 64×50 thumbnail rendering (the mapping's G-buffer).
    X = st.space.from_dicts([e["input"] for e in roots])
    r8 = rel(st.images(X, 512, 400, 1, full_samples=True), gt.images(X, 512, 400, 1, full_samples=True))
    import json
    entries = json.loads((built["stereo"] / "gallery.json").read_text())["entries"]
    XA = st.space.from_dicts([e["input"] for e in entries])
    ra = np.concatenate([rel(st.images(XA[i:i + 64], 64, 50), gt.images(XA[i:i + 64], 64, 50))
                         for i in range(0, len(XA), 64)])
    print(f"\nthe stereo gallery's lights rendered on both proxies, |stereo − ground truth| / |ground truth| (L1): "
          f"8 top-level lights at 512×400 median {np.nanmedian(r8):.0%} "
          f"(range {np.nanmin(r8):.0%}–{np.nanmax(r8):.0%}); "
          f"all {len(XA)} at 64×50 median {np.nanmedian(ra):.0%}, quartiles {np.nanpercentile(ra, 25):.0%}–"
          f"{np.nanpercentile(ra, 75):.0%}")


def disparity_figure(out, truth, sg, fit):
    from PIL import Image

    def grey(d):
        g = np.where(np.isfinite(d), np.clip(d / 60 * 255, 0, 255), 0).astype(np.uint8)
        return np.repeat(g[..., None], 3, -1)

    pal = np.random.default_rng(1).integers(50, 256, (fit.count + 1, 3)).astype(np.uint8)
    pal[-1] = 0
    tiles = [grey(truth), grey(sg), grey(fit.disparity), pal[fit.labels]]
    h, w = truth.shape
    sheet = np.full((2 * h + 2, 2 * w + 2, 3), 255, np.uint8)
    for k, t in enumerate(tiles):
        y, x = divmod(k, 2)
        sheet[y * (h + 2):y * (h + 2) + h, x * (w + 2):x * (w + 2) + w] = t
    Image.fromarray(sheet).resize((w, h), Image.BOX).save(out / "photo-disparity.png", optimize=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=Path, help="write photo-stereo.jpg, photo-ground-truth.jpg, "
                                                "photo-disparity.png here (builds two demo galleries)")
    ap.add_argument("--galleries", type=Path, help="where the two galleries go (default a temporary folder); "
                                                   "existing ones are reused")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    left, truth, sg, fit = accuracy()
    cost(args.repeat)
    proxies()
    if args.images:
        with tempfile.TemporaryDirectory() as tmp:
            galleries = args.galleries or Path(tmp)
            galleries.mkdir(parents=True, exist_ok=True)
            images(args.images, galleries)
        disparity_figure(args.images, truth, sg, fit)


if __name__ == "__main__":
    main()
