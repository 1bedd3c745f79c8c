"""A pendulum gallery in the real viewer (Chromium via Playwright): its animations play.

Expected pixels come from the sprite sheets on disk (designgallery.media.read_animation_frames).
"""
from __future__ import annotations

import json

import pytest

from _browser import assert_animation_plays
from test_pendulum import build_small_gallery

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def gallery(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pendulum") / "g"
    build_small_gallery(folder, n=8, trials=16)
    return folder


def test_pendulum_animation_plays_in_a_slot(page, serve_gallery, gallery):
    assert json.loads((gallery / "gallery.json").read_text())["arrangement"]["kind"] == "map"
    assert_animation_plays(page, serve_gallery, gallery, min_frames=5)
