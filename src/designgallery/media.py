"""Images and animations on disk, in the forms the viewer reads (docs/gallery-format.md).

- ``thumb`` / ``medium`` / ``full``: 8-bit sRGB PNG.
- ``linear``: linear-light float16 RGB, little-endian, rows top to bottom, gzip-compressed
  (``.f16.gz``), so the viewer's palette can add lights in linear light and tone-map after.
- ``animation``: a sprite sheet PNG of equal frames laid out in rows of ``columns``,
  played at ``fps``; one file per animation keeps a 256-entry gallery to 256 requests.
"""
from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
from PIL import Image

__all__ = ["to_srgb8", "tonemap", "write_png", "write_linear", "read_linear", "write_animation",
           "read_animation_frames"]


def to_srgb8(linear: np.ndarray) -> np.ndarray:
    """Linear values in [0, 1] → 8-bit sRGB (the standard piecewise transfer curve)."""
    x = np.clip(np.asarray(linear, float), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(s * 255).astype(np.uint8)


def tonemap(linear: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear radiance → 8-bit sRGB with exposure and clipping (what the viewer does too)."""
    return to_srgb8(np.asarray(linear, float) * exposure)


def write_png(path: Path, image: np.ndarray) -> None:
    """Write a ``(h, w)``, ``(h, w, 3)`` or ``(h, w, 4)`` uint8 array as PNG."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise TypeError(f"write_png wants uint8, got {image.dtype}; use tonemap() first")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path, optimize=False, compress_level=6)


def write_linear(path: Path, image: np.ndarray) -> dict:
    """Write a linear-light ``(h, w, 3)`` float image as gzip float16; returns its media record."""
    image = np.asarray(image, np.float32)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"a linear image must be (h, w, 3), got {image.shape}")
    if not np.all(np.isfinite(image)):
        raise ValueError(f"linear image for {path} contains NaN or inf")
    h, w, _ = image.shape
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    data = np.clip(image, 0, 65000).astype("<f2").tobytes()
    with open(path, "wb") as f:
        f.write(gzip.compress(data, compresslevel=4, mtime=0))
    return {"width": w, "height": h}


def read_linear(path: Path, width: int, height: int) -> np.ndarray:
    """Inverse of :func:`write_linear`: ``(height, width, 3)`` float32."""
    raw = gzip.decompress(Path(path).read_bytes())
    return np.frombuffer(raw, "<f2").astype(np.float32).reshape(height, width, 3)


def write_animation(path: Path, frames: np.ndarray, fps: float, columns: int | None = None) -> dict:
    """Write ``(t, h, w, 3)`` uint8 frames as a sprite sheet; returns its media record."""
    frames = np.asarray(frames)
    if frames.dtype != np.uint8 or frames.ndim != 4:
        raise ValueError(f"frames must be uint8 (t, h, w, c), got {frames.dtype} {frames.shape}")
    t, h, w, c = frames.shape
    columns = int(columns or max(1, min(t, 4096 // w)))
    rows = -(-t // columns)
    sheet = np.zeros((rows * h, columns * w, c), np.uint8)
    for i in range(t):
        r, q = divmod(i, columns)
        sheet[r * h:(r + 1) * h, q * w:(q + 1) * w] = frames[i]
    write_png(path, sheet)
    return {"frames": int(t), "fps": float(fps), "columns": columns, "width": int(w), "height": int(h)}


def read_animation_frames(path: Path, record: dict) -> np.ndarray:
    """Cut a sprite sheet back into ``(t, h, w, c)`` frames."""
    sheet = np.asarray(Image.open(path))
    w, h, cols = record["width"], record["height"], record["columns"]
    out = []
    for i in range(record["frames"]):
        r, q = divmod(i, cols)
        out.append(sheet[r * h:(r + 1) * h, q * w:(q + 1) * w])
    return np.stack(out)
