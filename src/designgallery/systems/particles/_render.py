"""Pictures of a particle system: additive glowing sprites in the beam's colour.

Every particle adds a bilinear point splat to an intensity image ``I`` (its weight fading
linearly with age, see ``_engine.render_frames``). The glow is the splat image plus two
Gaussian halos, ``I + 0.6·G(1.2 px) ∗ I + 0.35·G(3.5 px) ∗ I`` (widths for 120-pixel-high
frames, scaled with the size), and the colour is the
saturating exposure ``rgb = 1 − exp(−exposure · glow · c)`` per channel (c the beam colour
scaled so its largest channel is 1): sparse particles show the beam's colour and dense cores
burn to white, as additive sprites do. The scene's surfaces are drawn faintly behind. A fixed
exposure for every entry keeps brightness honest: a thinner beam looks dimmer.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ...media import to_srgb8
from . import _engine

__all__ = ["glow", "background"]

#: linear [0, 1] in 4096 steps → 8-bit sRGB (a table: the power law per pixel is the slow part)
_SRGB = to_srgb8(np.linspace(0.0, 1.0, 4096))
_BG_RGB = np.array([0.045, 0.05, 0.065], np.float32)


def _taps(sigma, truncate):
    r = int(math.ceil(sigma * truncate))
    x = np.arange(-r, r + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    return (k / k.sum()).astype(np.float32)


_K1, _K2 = _taps(1.2, 3.0), _taps(3.5, 2.5)


@njit(cache=True, inline="always")
def _blur(src, k, tmp, dst):
    """Separable Gaussian blur of one (H, W) image with zero padding."""
    H, W = src.shape
    r = k.shape[0] // 2
    for y in range(H):
        for x in range(W):
            acc = np.float32(0.0)
            for t in range(-r, r + 1):
                xx = x + t
                if 0 <= xx < W:
                    acc += k[t + r] * src[y, xx]
            tmp[y, x] = acc
    for y in range(H):
        for x in range(W):
            acc = np.float32(0.0)
            for t in range(-r, r + 1):
                yy = y + t
                if 0 <= yy < H:
                    acc += k[t + r] * tmp[yy, x]
            dst[y, x] = acc


@njit(parallel=True, cache=True)
def _glow_kernel(I, k1, k2, c, exposure, bg, bg_rgb, lut):
    N, H, W = I.shape
    out = np.empty((N, H, W, 3), np.uint8)
    for n in prange(N):
        tmp = np.empty((H, W), np.float32)
        g1 = np.empty((H, W), np.float32)
        g2 = np.empty((H, W), np.float32)
        _blur(I[n], k1, tmp, g1)
        _blur(I[n], k2, tmp, g2)
        for y in range(H):
            for x in range(W):
                v = exposure * (I[n, y, x] + np.float32(0.6) * g1[y, x] + np.float32(0.35) * g2[y, x])
                for ch in range(3):
                    lin = 1.0 - math.exp(-v * c[ch])
                    lin += bg[y, x] * bg_rgb[ch] * (1.0 - lin)
                    q = int(lin * 4095.0 + 0.5)
                    out[n, y, x, ch] = lut[min(max(q, 0), 4095)]
    return out


def background(surf, cam, height, width, samples_per_m=40.0) -> np.ndarray:
    """Faint line drawing of the collision surfaces, ``(H, W)`` intensity in [0, 1]."""
    img = np.zeros((height, width), np.float32)
    pts = []
    for a, b in surf.edges:
        n = max(2, int(np.linalg.norm(b - a) * samples_per_m))
        t = np.linspace(0, 1, n)[:, None]
        pts.append(a + t * (b - a))
    if pts:
        _engine.splat_points(img, cam, np.concatenate(pts), 1.0)
    return np.minimum(img, 1.0)


#: the frame height at which the halo widths and the exposure are stated
REFERENCE_HEIGHT = 120


def glow(frames: np.ndarray, colour, exposure: float, bg: np.ndarray | None = None) -> np.ndarray:
    """Intensity frames ``(..., H, W)`` → 8-bit sRGB ``(..., H, W, 3)``.

    Halo widths scale with ``H / 120`` and the intensity with ``(H / 120)²`` so that a
    picture looks the same at any size.
    """
    f = np.ascontiguousarray(frames, np.float32)
    lead, (H, W) = f.shape[:-2], f.shape[-2:]
    z = H / REFERENCE_HEIGHT
    k1, k2 = (_K1, _K2) if H == REFERENCE_HEIGHT else (_taps(1.2 * z, 3.0), _taps(3.5 * z, 2.5))
    c = np.asarray(colour, np.float32)
    c = c / max(float(c.max()), 1e-9)
    bg = np.zeros((H, W), np.float32) if bg is None else np.asarray(bg, np.float32)
    out = _glow_kernel(f.reshape(-1, H, W), k1, k2, c, np.float32(exposure * z * z), bg, _BG_RGB, _SRGB)
    return out.reshape(*lead, H, W, 3)
