"""The lighting gallery in Chromium: drag two lights to the palette and the composite is
their sum in linear light (the paper's palette, §2.3)."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("embreex")

import designgallery as dg  # noqa: E402
from designgallery import media  # noqa: E402

from _browser import canvas_pixels, drag, open_gallery  # noqa: E402

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_two_lights_in_the_palette_composite(page, serve_gallery, tmp_path):
    system = dg.system("lighting", positions=4)
    folder = dg.build(system, out=tmp_path / "g", n=6, method="selection", samples=32, batch=32,
                      arrangement={"kind": "hierarchy", "branching": 2, "height": 2}, executor="serial",
                      progress=False)
    doc = open_gallery(page, serve_gallery, folder)
    assert doc["system"]["palette"] is True
    a, b = doc["arrangement"]["roots"][0]["entry"], doc["arrangement"]["roots"][1]["entry"]
    byid = {e["id"]: e for e in doc["entries"]}
    L = {k: media.read_linear(folder / byid[k]["media"]["linear"]["path"], 512, 400) for k in (a, b)}
    drag(page, f".dg-row[data-level='0'] .dg-cell[data-entry='{a}']", ".dg-pslot[data-slot='0']")
    page.wait_for_selector("#dg-composite[data-lights='1']", timeout=15000)
    one = canvas_pixels(page, "#dg-composite")[:, :, :3].astype(int)
    drag(page, f".dg-row[data-level='0'] .dg-cell[data-entry='{b}']", ".dg-pslot[data-slot='1']")
    page.wait_for_selector("#dg-composite[data-lights='2']", timeout=15000)
    two = canvas_pixels(page, "#dg-composite")[:, :, :3].astype(int)
    assert np.abs(two - one).max() > 20                    # adding the second light changed the picture
    for got, lin in ((one, L[a]), (two, L[a] + L[b])):
        err = np.abs(got - media.tonemap(lin).astype(int))
        assert err.max() <= 2 and err.mean() < 0.3, (err.max(), err.mean())
