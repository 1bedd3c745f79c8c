"""Colour temperature → linear RGB multipliers, the palette's temperature control.

The viewer's ``js/colour.js`` implements the same function; tests compute expected composite
pixels with this one.

Algorithm: the chromaticity (x, y) of a black body at ``T`` kelvin from the cubic-spline fit
of the Planckian locus by Kim et al. (2002; valid 1667–25000 K), taken to XYZ with Y = 1, then
to linear sRGB (IEC 61966-2-1 matrix); the result is divided channel by channel by the same
vector at 6500 K (so 6500 K is neutral, (1, 1, 1)), negative values are clipped to 0 and the
vector is scaled to unit Rec. 709 luminance, so the control changes hue, not brightness.
"""
from __future__ import annotations

import numpy as np

__all__ = ["kelvin_to_rgb", "T_MIN", "T_MAX", "T_NEUTRAL"]

T_MIN, T_MAX, T_NEUTRAL = 1667.0, 25000.0, 6500.0

_XYZ_TO_RGB = np.array([[3.2404542, -1.5371385, -0.4985314],
                        [-0.9692660, 1.8760108, 0.0415560],
                        [0.0556434, -0.2040259, 1.0572252]])
_LUM = np.array([0.2126, 0.7152, 0.0722])


def _planck_xy(t: float) -> tuple[float, float]:
    t = float(np.clip(t, T_MIN, T_MAX))
    if t <= 4000:
        x = -0.2661239e9 / t**3 - 0.2343589e6 / t**2 + 0.8776956e3 / t + 0.179910
    else:
        x = -3.0258469e9 / t**3 + 2.1070379e6 / t**2 + 0.2226347e3 / t + 0.240390
    if t <= 2222:
        y = -1.1063814 * x**3 - 1.34811020 * x**2 + 2.18555832 * x - 0.20219683
    elif t <= 4000:
        y = -0.9549476 * x**3 - 1.37418593 * x**2 + 2.09137015 * x - 0.16748867
    else:
        y = 3.0817580 * x**3 - 5.87338670 * x**2 + 3.75112997 * x - 0.37001483
    return x, y


def _raw_rgb(t: float) -> np.ndarray:
    x, y = _planck_xy(t)
    xyz = np.array([x / y, 1.0, (1.0 - x - y) / y])
    return _XYZ_TO_RGB @ xyz


_NEUTRAL = _raw_rgb(T_NEUTRAL)


def kelvin_to_rgb(t: float) -> np.ndarray:
    """Linear-RGB multipliers ``(3,)`` for a light of colour temperature ``t`` kelvin.

    ``kelvin_to_rgb(6500) == (1, 1, 1)``; lower temperatures are redder, higher bluer; the
    Rec. 709 luminance of the result is always 1. ``t`` is clipped to [1667, 25000] K.
    """
    m = np.maximum(_raw_rgb(t) / _NEUTRAL, 0.0)
    return m / float(_LUM @ m)
