"""A hopper-dog gallery plays its animations in the viewer."""
from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

import designgallery as dg
from _browser import assert_animation_plays

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_hopper_gallery_plays_an_animation(page, serve_gallery, tmp_path):
    system = dg.system("hopper", duration=8.0, fps=2)
    folder = dg.build(system, out=tmp_path / "g", n=3, trials=3, batch=3, executor="serial", progress=False)
    assert_animation_plays(page, serve_gallery, folder)
