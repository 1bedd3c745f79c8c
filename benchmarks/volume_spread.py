"""How varied random and dispersed transfer functions look, per volume (issue 22, items 3 and 5).

For each bundled volume (the demos' configs) and each shared one (``examples/protein-*.toml``,
``examples/ct-*.toml``, skipped when ``../shared/data`` is absent), plus the generated non-HU
CT phantom (``synthetic:ct-raw``), with the config's options, prints side by side for the
**old** parameterisation (no background floor, the polyline on the raw value range, opacity
per voxel for the protein; HU classes and no floor for CT) and the **new** defaults:

- ``uniform``: of 256 uniform random input vectors (seed 0), the fraction whose 8 output
  pixels agree to one 8-bit level (each Y, U, V within 1/255 over the 8 pixels);
- ``duplicate``: the fraction whose output is within 1/255 of another's in every component;
- ``flat/16``: in a 16-entry gallery (fig. 4 evolution, n = 16, ``--trials`` trials, seed 0)
  how many full-size images have one colour over half of the pixels the volume covers:
  colours rounded to 8 levels per channel (bins of 32/255), the covered pixels those whose
  ray crosses data above the background floor (``VolumeSystem.footprint``; the same mask
  for both rows);
- ``fogged/16``: of the same 16, how many colour more than half of the pixels whose ray
  crosses the volume's box but no data (empty space seen through fog: the "red box");
- the CT classes used (``CTSystem.classes_used``) and the CPU time of each row.

Usage (from the repository root)::

    PYTHONPATH=src python benchmarks/volume_spread.py [--trials 2000] [--only NAME,...]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TOL = 1 / 255


def configs() -> dict:
    """name → (system name, options) for every bundled and available shared volume."""
    out = {}
    data = Path(os.environ.get("DESIGNGALLERY_DATA", ROOT.parent / "shared" / "data"))
    for label, path in [("molecule (demo)", ROOT / "src/designgallery/demos/protein.toml"),
                        ("ct phantom (demo)", ROOT / "src/designgallery/demos/ct.toml"),
                        *[(p.stem, p) for p in sorted((ROOT / "examples").glob("protein-*.toml"))],
                        *[(p.stem, p) for p in sorted((ROOT / "examples").glob("ct-*.toml"))]]:
        cfg = tomllib.loads(path.read_text())
        opts = {k: v for k, v in cfg["system"].items() if k != "name"}
        if "shared/data/" in opts["data"]:
            opts["data"] = str(data / opts["data"].split("shared/data/", 1)[1])
            if not Path(opts["data"]).exists():
                continue
        out[label] = (cfg["system"]["name"], opts)
    name, opts = out["ct phantom (demo)"]
    out["ct-raw (12-bit, not HU)"] = (name, {**opts, "data": "synthetic:ct-raw"})
    return out


def old_options(name: str, opts: dict) -> dict:
    if name == "protein":
        return {**opts, "floor": "none", "equalize": 0.0, **({} if "opacity_unit" in opts else {"_voxel_unit": True})}
    return {**opts, "classes": "hu", "floor": "none"}


def spread(outputs: np.ndarray) -> tuple[float, float]:
    """(uniform, duplicate) fractions of a batch of 24-value outputs (module docstring)."""
    P = outputs.reshape(len(outputs), 8, 3)
    uniform = float(((P.max(axis=1) - P.min(axis=1)).max(axis=1) <= TOL).mean())
    d = np.abs(outputs[:, None, :] - outputs[None, :, :]).max(axis=2)
    np.fill_diagonal(d, np.inf)
    return uniform, float((d.min(axis=1) <= TOL).mean())


LEVELS = 8


def flat_images(imgs: np.ndarray, mask: np.ndarray) -> int:
    """How many images have one colour (8 levels a channel) over half of ``mask``'s pixels."""
    q = np.minimum((np.clip(imgs, 0, 1) * LEVELS).astype(np.int64), LEVELS - 1)
    code = (q[..., 0] * LEVELS + q[..., 1]) * LEVELS + q[..., 2]
    n = 0
    for c in code:
        _, counts = np.unique(c[mask], return_counts=True)
        n += int(counts.max() > 0.5 * mask.sum())
    return n


def fogged_images(imgs: np.ndarray, empty: np.ndarray) -> int:
    """How many images colour (any channel > 4/255) over half of the ``empty`` pixels."""
    if not empty.any():
        return 0
    return int(sum((im[empty].max(axis=1) > 4 / 255).mean() > 0.5 for im in imgs))


def _grid(imgs: np.ndarray, cell: int = 110):
    from PIL import Image
    tiles = [Image.fromarray((np.clip(im, 0, 1) * 255 + 0.5).astype(np.uint8)).resize((cell, cell), Image.BOX)
             for im in imgs]
    g = Image.new("RGB", (4 * cell + 3 * 4, 4 * cell + 3 * 4), (40, 40, 44))
    for k, t in enumerate(tiles):
        g.paste(t, ((k % 4) * (cell + 4), (k // 4) * (cell + 4)))
    return g


def figure(path: Path, old_imgs, new_imgs, title: str, ct: bool = False):
    """Old (left) and new (right) 16-entry galleries side by side, labelled."""
    from PIL import Image, ImageDraw
    a, b = _grid(old_imgs), _grid(new_imgs)
    out = Image.new("RGB", (a.width + b.width + 24, a.height + 26), (24, 24, 28))
    out.paste(a, (0, 26))
    out.paste(b, (a.width + 24, 26))
    d = ImageDraw.Draw(out)
    before, after = (("HU classes, no floor", "air floor, classes for the file's units") if ct else
                     ("raw range, no floor, opacity per voxel", "floor, histogram axis, depth unit"))
    d.text((4, 6), f"{title}: before ({before})", fill=(220, 220, 230))
    d.text((a.width + 28, 6), f"after ({after})", fill=(220, 220, 230))
    path.parent.mkdir(parents=True, exist_ok=True)
    out.save(path)


def measure(name: str, opts: dict, trials: int, mask=None):
    import designgallery as dg
    opts = dict(opts)
    voxel = opts.pop("_voxel_unit", False)
    if voxel:  # the old default: opacity per smallest voxel
        probe = dg.system(name, **{**opts, "width": 16, "height": 16})
        opts["opacity_unit"] = float(min(probe.volume.spacing))
    t0 = time.process_time()
    s = dg.system(name, **opts)
    u, d = spread(s.map(s.space.sample(256, rng=0)))
    res = dg.disperse(s.space, s.map, n=16, method="evolution", trials=trials, batch=64, seed=0)
    mask = s.footprint() if mask is None else mask
    imgs = s.images(res.inputs)
    flat = flat_images(imgs, mask)
    fog = fogged_images(imgs, s.box() & ~mask)
    info = s.classes_used()["method"] if name == "ct" else f"floor {s.floor if s.floor is None else round(s.floor, 2)}"
    return u, d, flat, info, time.process_time() - t0, mask, imgs, fog


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2000, help="evolution trials of the 16-entry gallery")
    ap.add_argument("--only", default="", help="labels (substrings, separated by '+') to run")
    ap.add_argument("--figures", default=None, help="folder for before/after gallery figures (docs/systems/img)")
    a = ap.parse_args(argv)
    sys.stderr = open(os.devnull, "w")  # the ct system's class line per construction
    print(f"volume_spread: 256 random inputs (seed 0), 16-entry galleries of {a.trials} trials; "
          f"load {'{:.1f} / {:.1f} / {:.1f}'.format(*os.getloadavg())}")
    print(f"{'volume':28s} {'':4s} {'uniform':>8s} {'duplicate':>10s} {'flat/16':>8s} {'fogged/16':>10s}  "
          f"{'classes/floor':16s} {'CPU s':>6s}")
    for label, (name, opts) in configs().items():
        if a.only and not any(w in label for w in a.only.split("+")):
            continue
        new = measure(name, opts, a.trials)
        old = measure(name, old_options(name, opts), a.trials, mask=new[5])
        for tag, r in (("old", old), ("new", new)):
            print(f"{label:28s} {tag:4s} {r[0]:8.1%} {r[1]:10.1%} {r[2]:8d} {r[7]:10d}  {r[3]:16s} {r[4]:6.1f}",
                  flush=True)
        if a.figures:
            stem = label.split(" ")[0].replace("(", "")
            figure(Path(a.figures) / f"volume-spread-{stem}.png", old[6], new[6], label.split(" (")[0], name == "ct")


if __name__ == "__main__":
    main()
