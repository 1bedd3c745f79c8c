"""The gallery figures of docs/systems/volume.md: 32 of 256 entries of the ironProt and head-CT
example configs (fig. 4 evolution, the configs' 100,000 trials, seed 0), and the pop-up of one
ironProt entry beside its full-size image.

Usage (from the repository root, with ../shared/data present)::

    python docs/systems/volume_figure.py [--trials 100000] [--out docs/systems/img]
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

import numpy as np
from PIL import Image

import designgallery as dg
from designgallery.systems.volume._detail import detail_image

ROOT = Path(__file__).resolve().parents[2]


def _system(stem: str):
    cfg = tomllib.loads((ROOT / "examples" / f"{stem}.toml").read_text())
    opts = {k: v for k, v in cfg["system"].items() if k != "name"}
    opts["data"] = str(ROOT.parent / "shared" / "data" / opts["data"].split("shared/data/", 1)[1])
    return dg.system(cfg["system"]["name"], **opts), cfg["dispersion"]


def gallery(stem: str, trials: int, cell: int = 75):
    s, d = _system(stem)
    res = dg.disperse(s.space, s.map, n=256, method="evolution", trials=trials, batch=d["batch"], seed=d["seed"])
    X = res.inputs[::8][:32]
    imgs = (np.clip(s.images(X), 0, 1) * 255 + 0.5).astype(np.uint8)
    g = Image.new("RGB", (8 * cell, 4 * cell))
    for k, im in enumerate(imgs):
        g.paste(Image.fromarray(im).resize((cell, cell), Image.BOX), ((k % 8) * cell, (k // 8) * cell))
    return s, X, g


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100_000)
    ap.add_argument("--out", default=str(ROOT / "docs" / "systems" / "img"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    s, X, g = gallery("protein-ironprot", a.trials)
    g.save(out / "volume-protein-gallery.png")
    full = Image.fromarray((np.clip(s.images(X[5:6])[0], 0, 1) * 255 + 0.5).astype(np.uint8)).resize((240, 240))
    pop = detail_image(s, X[5])
    both = Image.new("RGB", (240 + 8 + pop.width, 240), (24, 24, 28))
    both.paste(full, (0, 0))
    both.paste(pop, (248, 0))
    both.save(out / "volume-popup.png")
    _, _, g = gallery("ct-head", a.trials)
    g.save(out / "volume-ct-head-gallery.png")
    print(f"wrote {out}/volume-protein-gallery.png, volume-popup.png, volume-ct-head-gallery.png", file=sys.stderr)


if __name__ == "__main__":
    main()
