"""The viewer's colour-temperature function and the synthetic sample galleries it is tested on."""
from __future__ import annotations

import json

import numpy as np
import pytest

from designgallery import media
from designgallery.gallery import read_gallery
from designgallery.viewer import hierarchy_gallery, kelvin_to_rgb, map_gallery, spotlight


def test_kelvin_neutral_and_luminance():
    assert kelvin_to_rgb(6500) == pytest.approx([1, 1, 1], abs=1e-12)
    ts = np.linspace(1700, 12000, 60)
    m = np.array([kelvin_to_rgb(t) for t in ts])
    assert m @ [0.2126, 0.7152, 0.0722] == pytest.approx(np.ones(len(ts)), abs=1e-12)
    assert np.all(np.diff(m[:, 0]) < 0) and np.all(np.diff(m[:, 2]) >= 0)  # redder ← → bluer
    assert m[-1, 2] > 1.4 and m[0, 0] > 2.5
    assert np.all(m >= 0)


def test_kelvin_matches_blackbody_chromaticity():
    """Independent truth: published CIE 1931 xy of black bodies, 6500 K (0.31352, 0.32363),
    2856 K (illuminant A, 0.44757, 0.40745), 10000 K (0.28070, 0.28821). The multipliers are
    relative to 6500 K, so applied to the 6500 K black body's RGB they must give the others."""
    white = np.linalg.solve(_M, _xyz(0.31352, 0.32363))
    for t, xy in [(2856, (0.44757, 0.40745)), (10000, (0.28070, 0.28821)),
                  (6500, (0.31352, 0.32363))]:
        xyz = _M @ (kelvin_to_rgb(t) * white)
        assert tuple(xyz[:2] / xyz.sum()) == pytest.approx(xy, abs=1e-3), t


_M = np.array([[0.4124564, 0.3575761, 0.1804375],
               [0.2126729, 0.7151522, 0.0721750],
               [0.0193339, 0.1191920, 0.9503041]])   # linear sRGB → XYZ


def _xyz(x, y):
    return np.array([x / y, 1.0, (1 - x - y) / y])


def test_spotlight_is_inverse_square_cosine_cubed():
    z, cone = 0.5, 1.0
    img = spotlight(128, 100, 0.64, 0.5, z, cone, (1.0, 0.5, 0.25))
    # pixel centres nearest the light's foot: x = 0.635 or 0.645, y = 0.495 or 0.505
    r2 = 0.005**2 + 0.005**2
    cos = z / np.sqrt(r2 + z * z)
    assert img[49, 63] == pytest.approx(0.05 * cos**3 / z**2 * np.array([1, 0.5, 0.25]), rel=1e-5)
    assert img[0, 0].max() == 0.0             # outside the cone (θ at the corner > 1 rad)


def test_hierarchy_gallery_is_complete_tree(tmp_path):
    g = hierarchy_gallery(tmp_path / "g", branching=3, height=3, size=(16, 10),
                          linear_levels={0})
    assert len(read_gallery(g)) == 3 + 9 + 27            # the format's validator accepts it
    doc = json.loads((g / "gallery.json").read_text())
    assert len(doc["entries"]) == 3 + 9 + 27
    seen = []

    def walk(nodes, depth):
        assert len(nodes) == (3 if depth < 3 else 0)
        for n in nodes:
            seen.append(n["entry"])
            walk(n["children"], depth + 1)

    walk(doc["arrangement"]["roots"], 0)
    assert sorted(seen) == sorted(e["id"] for e in doc["entries"])
    byid = {e["id"]: e for e in doc["entries"]}
    roots = {n["entry"] for n in doc["arrangement"]["roots"]}
    for e in doc["entries"]:
        assert ("linear" in e["media"]) == (e["id"] in roots)
        for k in ("thumb", "medium", "full"):
            assert (g / e["media"][k]).is_file()
    r = byid[doc["arrangement"]["roots"][0]["entry"]]
    lin = media.read_linear(g / r["media"]["linear"]["path"], 16, 10)
    p = r["input"]
    want = spotlight(16, 10, p["cx"], p["cy"], p["z"], p["cone"], kelvin_to_rgb(p["kelvin"]))
    assert np.abs(lin - want).max() <= 1e-3 * max(1.0, want.max())   # float16 rounding


def test_map_gallery_media(tmp_path):
    g = map_gallery(tmp_path / "m", n=5, frames=6)
    assert len(read_gallery(g)) == 5
    doc = json.loads((g / "gallery.json").read_text())
    assert set(doc["arrangement"]["coords"]) == {e["id"] for e in doc["entries"]}
    for e in doc["entries"]:
        a = e["media"]["animation"]
        fr = media.read_animation_frames(g / a["path"], a)
        assert fr.shape == (6, a["height"], a["width"], 3)
        assert len({f.tobytes() for f in fr}) > 1                  # it moves
        assert set(e["input"]) == {d["name"] for d in doc["system"]["space"]}
