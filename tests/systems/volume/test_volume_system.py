"""The protein and ct systems end to end on generated volumes (no ../shared needed)."""
from __future__ import annotations

import pickle

import numpy as np
import pytest
from PIL import Image

import designgallery as dg
from designgallery.testing import check_system


@pytest.fixture(scope="module", params=["protein", "ct"])
def system(request):
    return dg.system(request.param, width=48, height=40, thumb_size=24)


def test_contract(system):
    passed = check_system(system)
    assert "media" in passed and "picklable" in passed


def test_spaces_and_defaults():
    p = dg.system("protein")
    assert p.space.d == 23 and len(p.output_names) == 24 and p.metric == "euclidean"
    assert p._options["data"] == "synthetic:molecule"
    c = dg.system("ct")
    assert c.space.d == 12 and c.space.names[0].endswith("air") and c.space.names[-1].endswith("bone")
    for s in (p, c):
        assert s.defaults["method"] == "packing" and s.defaults["n"] == 256
        assert s.defaults["arrangement"] == "map" and s.defaults["arrange_on"] == "media"


def test_automatic_pixels_are_spread_and_on_the_data(system):
    px = system.pixels
    assert px.shape == (8, 2) and len({tuple(p) for p in px}) == 8
    assert np.all((px[:, 0] >= 0) & (px[:, 0] < 48) & (px[:, 1] >= 0) & (px[:, 1] < 40))
    d = np.linalg.norm(px[:, None] - px[None], axis=2)[np.triu_indices(8, 1)]
    assert d.min() >= 2  # distinct points of the candidate grid (stride 2 on a 40-pixel image)
    # a fully opaque white transfer function shows the data at every output pixel
    x = system.space.high.copy()
    if system.name == "protein":
        x[18:23] = 255  # all values in the first (red) band
    img = system.images(x[None])[0]
    assert np.all(img[px[:, 1], px[:, 0]].max(axis=1) > 0.05)


def test_pixels_by_hand_and_bad_options():
    px = [[i * 5, i * 4] for i in range(8)]
    s = dg.system("ct", width=48, height=40, pixels=px)
    np.testing.assert_array_equal(s.pixels, px)
    with pytest.raises(ValueError, match="pixels"):
        dg.system("ct", width=48, height=40, pixels=[[0, 0]] * 7)
    with pytest.raises(ValueError, match="thresholds"):
        dg.system("ct", thresholds=(10, 0, 100))
    with pytest.raises(ValueError, match="up"):
        dg.system("protein", up="w", width=16, height=16)
    from designgallery.systems.volume import VolumeError
    with pytest.raises(VolumeError, match="nothing.nrrd: no such file"):
        dg.system("ct", data="nothing.nrrd")


def test_render_writes_media_and_pickles(system, tmp_path):
    X = system.space.sample(3, rng=2)
    media = tmp_path / "media"
    recs = system.render(X, media, ["a", "b", "c"])
    assert [r["thumb"] for r in recs] == ["media/a.thumb.png", "media/b.thumb.png", "media/c.thumb.png"]
    full = np.asarray(Image.open(tmp_path / recs[0]["full"]))
    assert full.shape == (40, 48, 3)
    assert Image.open(tmp_path / recs[0]["thumb"]).size == (24, 20)
    assert Image.open(tmp_path / recs[0]["detail"]).size == (360, 240)
    want = (np.clip(system.images(X[:1])[0], 0, 1) * 255 + 0.5).astype(np.uint8)
    np.testing.assert_array_equal(full, want)
    copy = pickle.loads(pickle.dumps(system))
    assert copy._cache is None
    np.testing.assert_array_equal(copy.map(X), system.map(X))
    f = system.arrangement_features(media, X)
    assert f.shape == (3, 10 * 12 * 3) and np.isfinite(f).all()
    np.testing.assert_allclose(copy.arrangement_features(media, X[::-1]), f[::-1], atol=1e-12)  # re-rendered
    from designgallery.systems.volume import yuv
    img = yuv(system.images(X[1:2]))[0]
    np.testing.assert_allclose(f[1].reshape(10, 12, 3)[2, 3], img[8:12, 12:16].mean(axis=(0, 1)), atol=1e-12)


def test_ct_colours_are_tissue_colours():
    """Only bone opaque: the image is bone-coloured (ivory) where it is not background."""
    s = dg.system("ct", width=48, height=40)
    y = np.zeros(12)
    y[9:] = 1.0
    img = s.images(y[None])[0].reshape(-1, 3)
    hit = img.max(axis=1) > 0.05
    assert hit.mean() > 0.02
    rgb = img[hit] / img[hit].max(axis=1, keepdims=True)
    from designgallery.systems.volume import CT_COLOURS
    ivory = CT_COLOURS[3] / CT_COLOURS[3].max()
    assert np.median(np.abs(rgb - ivory).max(axis=1)) < 0.1


def test_protein_window(tmp_path):
    import json
    rng = np.random.default_rng(9)
    u8 = rng.integers(0, 200, (8, 9, 10)).astype(np.uint8)
    u8.tofile(tmp_path / "u.raw")
    (tmp_path / "u.json").write_text(json.dumps({"data_file": "u.raw", "sizes": [10, 9, 8], "type": "uint8"}))
    s = dg.system("protein", data=str(tmp_path / "u.json"), width=16, height=16)
    np.testing.assert_array_equal(s._prepare()["params"].vol, u8)  # 8-bit data are used as they are
    f = rng.gamma(2.0, 0.5, (20, 20, 20)).astype(np.float32)
    f[3, 4, 5] = 1000.0  # one sharp peak
    f.tofile(tmp_path / "f.raw")
    (tmp_path / "f.json").write_text(json.dumps({"data_file": "f.raw", "sizes": [20, 20, 20], "type": "float32"}))
    s = dg.system("protein", data=str(tmp_path / "f.json"), width=16, height=16)
    lo, hi = float(f.min()), float(np.quantile(f, 0.9999))
    np.testing.assert_allclose(s._prepare()["params"].vol, np.clip((f - lo) * 255 / (hi - lo), 0, 255), rtol=1e-5)
    assert s.to_file_units([0, 255]) == pytest.approx([lo, hi])
    s = dg.system("protein", data=str(tmp_path / "f.json"), window=[0, 2], width=16, height=16)
    assert s.to_file_units([255]) == pytest.approx([2.0])


def test_options_rebuild_the_same_system(system):
    import json
    opts = json.loads(json.dumps(system.options()))  # as stored in gallery.json provenance
    again = dg.system(system.name, **opts)
    X = system.space.sample(5, rng=4)
    np.testing.assert_array_equal(again.map(X), system.map(X))
    np.testing.assert_array_equal(again.pixels, system.pixels)
