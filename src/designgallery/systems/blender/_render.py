"""What the blender systems share: the output vector, the media files, the file's hash.

The output vector is the paper's eq. 1 (Marks et al. 1997, §2.1), built by the core's
:func:`designgallery.metrics.multiresolution` exactly as the lighting system builds it:
luminance of the thumbnail (box-filtered 2× from the render, which halves the sampling
noise's standard deviation) and of its 1/16 and 1/256 filtered versions, weighted by
f(ρ) = ρ^-0.9 and concatenated, so the L1 distance of two vectors is eq. 1. ``colour``
does the same for each linear RGB channel.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from ...media import tonemap, write_linear, write_png
from ...metrics import luminance, multiresolution

__all__ = ["box", "render_output_vector", "output_size", "write_media", "file_hash"]

LEVELS = 3


def box(img: np.ndarray, f: int) -> np.ndarray:
    """Box-filter ``(..., h, w, c)`` by ``f`` (h and w multiples of f)."""
    if f == 1:
        return img
    *lead, h, w, c = img.shape
    return img.reshape(*lead, h // f, f, w // f, f, c).mean(axis=(-4, -2))


def render_output_vector(img: np.ndarray, supersample: int, colour: bool, clip: float | None) -> np.ndarray:
    """One linear render ``(h, w, 3)`` → its eq. 1 output vector ``(k,)``. ``clip``: the
    linear value shown as white; above it the display saturates, so the vector does too
    (``None`` keeps linear light, as the light-placement system wants)."""
    t = box(np.asarray(img, float), supersample)
    if clip is not None:
        t = np.minimum(t, clip)
    if colour:
        return np.concatenate([multiresolution(t[None, :, :, c], levels=LEVELS)[0] for c in range(3)])
    return np.asarray(multiresolution(luminance(t)[None], levels=LEVELS)[0], float)


def output_size(h: int, w: int, colour: bool) -> int:
    n = len(multiresolution(np.zeros((1, h, w)), levels=LEVELS)[0])
    return 3 * n if colour else n


def write_media(folder: Path, eid: str, img: np.ndarray, exposure: float, linear: bool, medium: int) -> dict:
    """PNG media of one render (× ``exposure``, sRGB): ``full`` as rendered, ``medium`` and
    ``thumb`` box-filtered from it; with ``linear`` the float image the palette adds."""
    img = np.asarray(img, np.float32) * np.float32(exposure)
    h, w, _ = img.shape
    rec = {}
    if linear:
        rec["linear"] = {"path": f"media/{eid}.full.f16.gz", **write_linear(folder / f"{eid}.full.f16.gz", img)}
    write_png(folder / f"{eid}.full.png", tonemap(img), level=3)
    f = max(1, w // medium)
    while h % f or w % f:
        f -= 1
    med = box(img, f)
    write_png(folder / f"{eid}.medium.png", tonemap(med), level=3)
    g = 2 if med.shape[0] % 2 == 0 and med.shape[1] % 2 == 0 else 1
    write_png(folder / f"{eid}.thumb.png", tonemap(box(med, g)), level=3)
    rec.update({"thumb": f"media/{eid}.thumb.png", "medium": f"media/{eid}.medium.png",
                "full": f"media/{eid}.full.png"})
    return rec


def file_hash(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
