"""Pictures of a particle system: additive glowing sprites in the beam's colour.

Every particle adds a bilinear point splat to an intensity image (its weight fading
linearly with age, see ``_engine.render_frames``). The glow is the splat image plus two
Gaussian halos (σ = 1.2 and 3.5 pixels, weights 0.6 and 0.35), and the colour is the
saturating exposure ``rgb = 1 − exp(−exposure · I · c)`` per channel (c the beam colour
scaled so its largest channel is 1): sparse particles look the beam's colour and dense cores
burn to white, as additive sprites do. The scene's surfaces are drawn faintly behind.
A fixed exposure for every entry keeps brightness honest: a thinner beam looks dimmer.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from ...media import to_srgb8
from . import _engine

__all__ = ["glow", "background"]


def background(surf, cam, height, width, samples_per_m=40.0) -> np.ndarray:
    """Faint line drawing of the collision surfaces, ``(H, W)`` intensity."""
    img = np.zeros((height, width), np.float32)
    pts = []
    for a, b in surf.edges:
        n = max(2, int(np.linalg.norm(b - a) * samples_per_m))
        t = np.linspace(0, 1, n)[:, None]
        pts.append(a + t * (b - a))
    if pts:
        _engine.splat_points(img, cam, np.concatenate(pts), 1.0)
    return np.minimum(img, 1.0)


def glow(frames: np.ndarray, colour, exposure: float, bg: np.ndarray | None = None) -> np.ndarray:
    """Intensity frames ``(..., H, W)`` → 8-bit sRGB ``(..., H, W, 3)``."""
    f = np.asarray(frames, np.float32)
    sig = [0] * (f.ndim - 2)
    halo = f + 0.6 * gaussian_filter(f, sigma=sig + [1.2, 1.2]) + 0.35 * gaussian_filter(f, sigma=sig + [3.5, 3.5])
    c = np.asarray(colour, float)
    c = c / max(c.max(), 1e-9)
    lin = 1.0 - np.exp(-exposure * halo[..., None] * c.astype(np.float32))
    if bg is not None:
        lin = lin + (0.10 * bg)[..., None] * np.array([0.6, 0.65, 0.8], np.float32) * (1 - lin)
    return to_srgb8(lin)
