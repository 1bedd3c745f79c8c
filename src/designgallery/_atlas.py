"""Thumbnail sheets: every entry's thumbnail (or stage thumbnail) in one PNG.

A browser fetches a map of 256 thumbnails as 256 requests; over HTTP/1.1 (six
connections to the local server) the requests queue behind each other and that queue,
not decoding or layout, was most of the map's first paint (about 1.2–1.3 s of 1.6–1.8 s
on a busy 2-core machine, ``benchmarks/viewer.py --map-only``). One sheet per picture name
is one request and one decode. Tiles are laid out like an animation sprite sheet: tile ``k`` (left to right in
rows of ``columns``) is the picture of ``entries[k]``. The per-entry files stay: the
sheet is an optional copy for speed (docs/gallery-format.md, ``atlas``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image

from .media import write_png

__all__ = ["atlas_names", "write_atlases"]

#: widest sheet in pixels (browsers decode far larger; this keeps the PNG's rows short)
_MAX_WIDTH = 4096


def atlas_names(entries, stages=()) -> dict[str, list[str]]:
    """``{picture name: [media path of each entry]}`` for ``thumb`` and each stage."""
    out = {"thumb": [e["media"]["thumb"] for e in entries]}
    for s in stages:
        out[s] = [e["media"]["stages"][s] for e in entries]
    return out


def sheet_path(name: str) -> str:
    """The sheet's media path (relative to the gallery folder)."""
    return f"media/atlas-{name}.png"


def write_atlases(folder, entries, stages=(), claim=None) -> dict:
    """Write one sheet per picture name into ``<folder>/media``; return the ``atlas`` record.

    Pictures of one name that do not all share one size and number of channels get no
    sheet (the viewer then loads the files one by one); a stage whose pictures are the
    thumbnails shares their sheet. ``claim(paths)``
    is called with the sheet's path before it is written (the run store's claim).
    """
    folder = Path(folder)
    ids = [e["id"] for e in entries]
    out, made = {}, {}
    for name, paths in atlas_names(entries, stages).items():
        if tuple(paths) in made:                 # a stage that is the thumbnail: one sheet
            if made[tuple(paths)] in out:
                out[name] = out[made[tuple(paths)]]
            continue
        made[tuple(paths)] = name
        pics = []
        for p in paths:
            with Image.open(folder / p) as im:
                pics.append(np.asarray(im.convert("RGBA" if im.mode in ("RGBA", "LA", "P") else "RGB")))
        shapes = {a.shape for a in pics}
        if len(shapes) != 1:
            continue
        h, w, c = shapes.pop()
        cols = max(1, min(len(pics), _MAX_WIDTH // w, math.ceil(math.sqrt(len(pics) * h / w))))
        rows = -(-len(pics) // cols)
        sheet = np.zeros((rows * h, cols * w, c), np.uint8)
        for k, a in enumerate(pics):
            r, q = divmod(k, cols)
            sheet[r * h:(r + 1) * h, q * w:(q + 1) * w] = a
        rel = sheet_path(name)
        if claim is not None:
            claim([rel])
        write_png(folder / rel, sheet)
        out[name] = {"path": rel, "columns": int(cols), "width": int(w), "height": int(h), "entries": ids}
    return out
