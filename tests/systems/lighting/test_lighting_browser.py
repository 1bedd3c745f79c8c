"""The lighting gallery in Chromium: drag two lights to the palette and the composite is
their sum in linear light (the paper's palette, §2.3)."""
from __future__ import annotations

import pytest

pytest.importorskip("embreex")

import designgallery as dg  # noqa: E402

from _browser import check_palette_composite  # noqa: E402

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_two_lights_in_the_palette_composite(page, serve_gallery, tmp_path):
    system = dg.system("lighting", positions=4)
    folder = dg.build(system, out=tmp_path / "g", n=6, method="selection", samples=32, batch=32,
                      arrangement={"kind": "hierarchy", "branching": 2, "height": 2}, executor="serial",
                      progress=False)
    check_palette_composite(page, serve_gallery, folder, 512, 400)
