"""The media writers' tone curve: the table-driven sRGB encoding against the sRGB formula,
and the linear float16 format round trip."""
from __future__ import annotations

import numpy as np
import pytest

from designgallery import media


def srgb8(x):
    """IEC 61966-2-1, straight from the standard, rounded to 8 bits."""
    x = np.clip(np.asarray(x, float), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    return np.round(s * 255).astype(np.uint8)


def test_the_encoding_gives_the_formulas_codes_everywhere_including_at_every_threshold():
    s = (np.arange(255) + 0.5) / 255                 # where the codes change, from the inverse curve
    t = np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4)
    near = np.concatenate([t + d for d in (-1e-12, -1e-15, 0.0, 1e-15, 1e-12)])
    x = np.concatenate([np.linspace(-0.2, 1.2, 1_000_001), near, np.random.default_rng(0).random(50_000) ** 4])
    assert np.array_equal(media.to_srgb8(x), srgb8(x))
    assert media.to_srgb8(np.array([0.0, 1.0, 7.0, -3.0, np.nan])).tolist() == [0, 255, 255, 0, 0]


@pytest.mark.parametrize("exposure", [1.0, 0.37, 3.0])
def test_tonemap_of_a_float32_image_is_the_formula_after_exposure(exposure):
    img = (np.random.default_rng(1).random((40, 50, 3)) ** 3 * 1.3).astype(np.float32)
    got = media.tonemap(img, exposure)
    assert got.shape == img.shape and got.dtype == np.uint8
    assert np.array_equal(got, srgb8(img.astype(float) * exposure))


def test_linear_images_round_trip_through_float16(tmp_path):
    img = np.random.default_rng(2).random((20, 30, 3)).astype(np.float32) * 4
    rec = media.write_linear(tmp_path / "x.f16.gz", img)
    back = media.read_linear(tmp_path / "x.f16.gz", rec["width"], rec["height"])
    assert np.allclose(back, img, rtol=1e-3, atol=1e-4)
    with pytest.raises(ValueError, match="NaN or inf"):
        media.write_linear(tmp_path / "y.f16.gz", np.full((2, 2, 3), np.nan, np.float32))
