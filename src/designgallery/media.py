"""Images and animations on disk, in the forms the viewer reads (docs/gallery-format.md).

- ``thumb`` / ``medium`` / ``full``: 8-bit sRGB PNG.
- ``linear``: linear-light float16 RGB, little-endian, rows top to bottom, gzip-compressed
  (``.f16.gz``), so the viewer's palette can add lights in linear light and tone-map after.
- ``animation``: a sprite sheet PNG of equal frames laid out in rows of ``columns``,
  played at ``fps``; one file per animation keeps a 256-entry gallery to 256 requests.
"""
from __future__ import annotations

import functools
import gzip
from pathlib import Path

import numba as nb
import numpy as np
from PIL import Image

__all__ = ["srgb_to_linear", "to_srgb8", "tonemap", "write_png", "write_linear", "read_linear", "write_animation",
           "read_animation_frames"]


def srgb_to_linear(c) -> np.ndarray:
    """sRGB-encoded values in [0, 1] → linear light: the inverse of the standard piecewise
    transfer curve (linear below 0.04045, the 2.4 power above). For 8-bit codes, divide by
    255 first. Every sRGB decoding in the package is this one (scene colours, photographs,
    and the code thresholds of :func:`to_srgb8`)."""
    c = np.asarray(c, float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _srgb8_formula(x: np.ndarray) -> np.ndarray:
    """The sRGB transfer curve, rounded to 8 bits, evaluated directly (the reference)."""
    x = np.clip(np.asarray(x, float), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(s * 255).astype(np.uint8)


def _code_thresholds() -> np.ndarray:
    """``t[k]``: the least linear value whose 8-bit code exceeds k (k = 0..254), exact for
    :func:`_srgb8_formula` — found from the inverse curve, then nudged by ulps."""
    t = srgb_to_linear((np.arange(255) + 0.5) / 255)
    for k in range(255):
        while _srgb8_formula(t[k]) > k:
            t[k] = np.nextafter(t[k], 0.0)
        while _srgb8_formula(t[k]) <= k:
            t[k] = np.nextafter(t[k], 2.0)
    return t


@functools.cache
def _code_table() -> tuple[np.ndarray, np.ndarray]:
    """The thresholds and a 4096-bin table of the code at each bin's lower edge (made on
    first use, not at import: every process imports this module)."""
    thresh = _code_thresholds()
    lut = np.searchsorted(thresh, np.arange(4096) / 4095, side="right").astype(np.int64)
    return lut, thresh


@nb.njit(cache=True, nogil=True)
def _encode(x, exposure, lut, thresh, out):
    n_1 = lut.shape[0] - 1
    for i in range(x.shape[0]):
        v = x[i] * exposure
        if not v > 0.0:                      # also NaN
            v = 0.0
        elif v > 1.0:
            v = 1.0
        k = lut[int(v * n_1)]                # the code at the bin's lower edge, then up to the exact one
        while k < 255 and v >= thresh[k]:
            k += 1
        out[i] = k


def to_srgb8(linear: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear values (× ``exposure``), clipped to [0, 1] → 8-bit sRGB: the standard piecewise
    transfer curve, rounded. A table of the 255 code thresholds gives the same codes as
    evaluating the curve, several times faster (tone mapping was most of writing media)."""
    x = np.asarray(linear)
    flat = np.ascontiguousarray(x, dtype=np.float32 if x.dtype == np.float32 else float).ravel()
    out = np.empty(flat.shape[0], np.uint8)
    _encode(flat, float(exposure), *_code_table(), out)
    return out.reshape(x.shape)


def tonemap(linear: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear radiance → 8-bit sRGB with exposure and clipping (what the viewer does too)."""
    return to_srgb8(linear, exposure)


def write_png(path: Path, image: np.ndarray, level: int = 6) -> None:
    """Write a ``(h, w)``, ``(h, w, 3)`` or ``(h, w, 4)`` uint8 array as PNG (zlib ``level``:
    1 encodes about twice as fast as 6, for files a few per cent larger)."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise TypeError(f"write_png wants uint8, got {image.dtype}; use tonemap() first")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path, optimize=False, compress_level=level)


def write_linear(path: Path, image: np.ndarray, level: int = 4) -> dict:
    """Write a linear-light ``(h, w, 3)`` float image as gzip float16 (``level``, 1–9);
    returns its media record."""
    image = np.asarray(image, np.float32)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"a linear image must be (h, w, 3), got {image.shape}")
    if not np.all(np.isfinite(image)):
        raise ValueError(f"linear image for {path} contains NaN or inf")
    h, w, _ = image.shape
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    data = np.clip(image, 0, 65000).astype("<f2").tobytes()
    with open(path, "wb") as f:
        f.write(gzip.compress(data, compresslevel=level, mtime=0))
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
