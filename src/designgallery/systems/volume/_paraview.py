"""ParaView transfer-function presets: write one, read one back.

A ParaView preset file (``File → Import presets`` in the colour-map editor) is a JSON list
of dicts; the one written here holds ``ColorSpace``, ``Name``, ``RGBPoints``
(``[x, r, g, b, ...]``) and ``Points`` (``[x, opacity, midpoint, sharpness, ...]``, with
ParaView's defaults 0.5, 0.0 i.e. linear). ParaView interpolates both linearly and holds
the end values beyond the ends, as ``np.interp`` does. The colour bands of the systems are
step functions, which a linear colour map cannot hold exactly: each band is written as two
points, its start and its end pulled in by ``ε`` (10⁻⁶ of the data range), so the colour
is exact everywhere except inside those ε-wide seams. Values are in the data file's units.
"""
from __future__ import annotations

import json

import numpy as np

__all__ = ["to_paraview", "read_paraview", "evaluate_paraview"]


def to_paraview(tf: dict, name: str = "designgallery") -> list[dict]:
    """A preset (list of one dict) from a system's ``transfer_function(x)`` record."""
    bands = tf["colour_bands"]
    span = max(bands[-1]["to"] - bands[0]["from"], 1e-30)
    eps = 1e-6 * span
    rgb = []
    for k, b in enumerate(bands):
        a, e = float(b["from"]), float(b["to"])
        if e <= a and 0 < k < len(bands) - 1:
            continue  # an empty band
        end = e - eps if k < len(bands) - 1 else e
        rgb += [a, *b["rgb"]]
        if end > a:
            rgb += [end, *b["rgb"]]
    pts = []
    for x, y in zip(tf["opacity"]["x"], tf["opacity"]["y"]):
        pts += [float(x), float(y), 0.5, 0.0]
    return [{"ColorSpace": "RGB", "Name": name, "RGBPoints": [float(v) for v in rgb], "Points": pts}]


def read_paraview(content) -> dict:
    """Parse a preset (bytes, str or the loaded list/dict) into arrays.

    Returns ``{"name", "rgb_x" (n,), "rgb" (n, 3), "opacity_x" (m,), "opacity" (m,)}``.
    Raises ``ValueError`` naming the key that is missing or malformed.
    """
    if isinstance(content, (bytes, str)):
        content = json.loads(content)
    preset = content[0] if isinstance(content, list) else content
    if not isinstance(preset, dict):
        raise ValueError("a ParaView preset is a list of dicts")
    out = {"name": preset.get("Name", "")}
    rgbp = np.asarray(preset.get("RGBPoints", []), float)
    if rgbp.size == 0 or rgbp.size % 4:
        raise ValueError(f"ParaView preset: 'RGBPoints' must be a non-empty list of x, r, g, b quadruples "
                         f"(got {rgbp.size} numbers)")
    rgbp = rgbp.reshape(-1, 4)
    out["rgb_x"], out["rgb"] = rgbp[:, 0], rgbp[:, 1:]
    pts = np.asarray(preset.get("Points", []), float)
    if pts.size % 4:
        raise ValueError(f"ParaView preset: 'Points' must be x, opacity, midpoint, sharpness quadruples "
                         f"(got {pts.size} numbers)")
    pts = pts.reshape(-1, 4)
    out["opacity_x"], out["opacity"] = pts[:, 0], pts[:, 1]
    if np.any(np.diff(out["rgb_x"]) < 0) or np.any(np.diff(out["opacity_x"]) < 0):
        raise ValueError("ParaView preset: point x values must be non-decreasing")
    return out


def evaluate_paraview(preset: dict, x) -> tuple[np.ndarray, np.ndarray]:
    """Colour ``(k, 3)`` and opacity ``(k,)`` of a read preset at values ``x`` (linear, clamped)."""
    x = np.asarray(x, float)
    rgb = np.stack([np.interp(x, preset["rgb_x"], preset["rgb"][:, c]) for c in range(3)], axis=-1)
    return rgb, np.interp(x, preset["opacity_x"], preset["opacity"])
