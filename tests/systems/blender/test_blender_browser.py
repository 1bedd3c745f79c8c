"""Both blender galleries in Chromium: the parameter gallery's map shows its Cycles renders,
and the light-placement gallery's palette adds two lights in linear light."""
from __future__ import annotations

import importlib.util

import pytest

if importlib.util.find_spec("bpy") is None:
    pytest.skip("bpy is not installed (pip install 'designgallery[blender]')", allow_module_level=True)

import designgallery as dg  # noqa: E402

from _browser import check_palette_composite, open_gallery, topmost_thumbs  # noqa: E402

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_the_blender_gallery_opens_and_shows_a_full_size_render(page, serve_gallery, tmp_path):
    system = dg.system("blender", thumbnail=[32, 24], samples=4, full=[96, 72], full_samples=4, full_denoise=False)
    folder = dg.build(system, out=tmp_path / "g", n=6, samples=12, batch=6, progress=False)
    doc = open_gallery(page, serve_gallery, folder)
    assert doc["system"]["name"] == "blender" and doc["arrangement"]["kind"] == "map"
    a = topmost_thumbs(page)[0]
    page.click(f".dg-thumb[data-entry='{a}']")
    assert page.get_attribute("#dg-preview img", "src").endswith(f"{a}.full.png")
    page.wait_for_function("() => document.querySelector('#dg-preview img').naturalWidth === 96")
    assert not page.js_errors


def test_two_blender_lights_in_the_palette_composite(page, serve_gallery, tmp_path):
    system = dg.system("blender-lights", positions=3, full=[64, 50], full_samples=8)
    folder = dg.build(system, out=tmp_path / "g", n=6, method="selection", samples=24, batch=24,
                      arrangement={"kind": "hierarchy", "branching": 2, "height": 2}, executor="serial",
                      progress=False)
    check_palette_composite(page, serve_gallery, folder, 64, 50)
    assert not page.js_errors
