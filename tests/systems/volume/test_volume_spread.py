"""Random transfer functions look different from each other (issue 22, item 3), and a CT scan
not in Hounsfield units gets classes from its own histogram (item 5).

Definitions (as ``benchmarks/volume_spread.py`` prints them): of 256 uniform random input
vectors (seed 0), *uniform* outputs have all 8 pixels within 1/255 in each of Y, U, V, and
a *duplicate* is within 1/255 of another output in every component; a full-size image is
*flat* when one colour (8 levels a channel, bins of 32/255) covers more than half of the pixels whose ray
crosses data above the background floor. The checks here are written out independently
of the benchmark's code.
"""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import designgallery as dg
from designgallery.systems.volume import CT_COLOURS, fog_floor, histogram_warp, multi_otsu, synthetic_volume

REPO = Path(__file__).resolve().parents[3]


def _config(path: Path, data_root: Path | None = None):
    cfg = tomllib.loads(path.read_text())
    opts = {k: v for k, v in cfg["system"].items() if k != "name"}
    if data_root is not None:
        opts["data"] = str(data_root / opts["data"].split("shared/data/", 1)[1])
    return cfg["system"]["name"], opts


def _fractions(system):
    Y = system.map(system.space.sample(256, rng=0))
    P = Y.reshape(256, 8, 3)
    uniform = np.mean([all(np.ptp(P[i][:, c]) <= 1 / 255 for c in range(3)) for i in range(256)])
    dup = np.mean([any(np.max(np.abs(Y[i] - Y[j])) <= 1 / 255 for j in range(256) if j != i) for i in range(256)])
    return uniform, dup


def _flat_count(system, n_trials=1500):
    res = dg.disperse(system.space, system.map, n=16, method="evolution", trials=n_trials, batch=64, seed=0)
    imgs = np.clip(system.images(res.inputs), 0, 1)
    mask = system.footprint()
    flat = 0
    for img in imgs:
        q = np.minimum((img[mask] * 8).astype(int), 7)
        _, counts = np.unique(q, axis=0, return_counts=True)
        flat += counts.max() > 0.5 * mask.sum()
    return flat


BUNDLED = [REPO / "src/designgallery/demos/protein.toml", REPO / "src/designgallery/demos/ct.toml"]


@pytest.mark.slow
@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_random_transfer_functions_are_spread_on_the_bundled_volumes(path):
    name, opts = _config(path)
    s = dg.system(name, **opts)
    uniform, dup = _fractions(s)
    assert uniform <= 0.05 and dup <= 0.05, (uniform, dup)
    assert _flat_count(s) <= 2


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_the_old_parameterisation_was_flat(path):
    """The measure can fail: the raw value range with no floor gives many duplicates."""
    name, opts = _config(path)
    opts.update(floor="none", **({"equalize": 0.0, "opacity_unit": 0.6} if name == "protein" else {"classes": "hu"}))
    assert max(_fractions(dg.system(name, **opts))) > 0.2


@pytest.mark.data
@pytest.mark.slow
@pytest.mark.parametrize("stem", ["protein-ironprot", "protein-3gqp", "ct-abdomen", "ct-head"])
def test_random_transfer_functions_are_spread_on_the_shared_volumes(stem, shared_data):
    name, opts = _config(REPO / "examples" / f"{stem}.toml", shared_data)
    s = dg.system(name, **opts)
    uniform, dup = _fractions(s)
    assert uniform <= 0.05 and dup <= 0.05, (uniform, dup)
    assert _flat_count(s) <= 2


@pytest.mark.parametrize("name", ["protein", "ct"])
def test_background_is_transparent_by_construction(name):
    """Whatever the input vector, the rows at or below the floor have zero opacity, and every
    pixel whose ray meets only background shows the background colour exactly."""
    s = dg.system(name, width=40, height=40)
    c = s._prepare()
    p = c["params"]
    v = p.lo + np.arange(p.n_bins) * (p.hi - p.lo) / (p.n_bins - 1)
    fog = v <= c["floor"]
    assert 0 < fog.sum() < p.n_bins
    X = np.vstack([s.space.high, s.space.sample(20, rng=3)])
    tabs = s.tables(X)
    assert np.all(tabs[:, fog] == 0) and np.all(tabs[0, ~fog, 3] > 0)
    # by brute force: the voxels' values along a ray, none above the floor → background
    imgs = s.images(X)
    fp = s.footprint()
    assert 0.05 < fp.mean() < 0.95
    np.testing.assert_array_equal(imgs[:, ~fp], 0.0)  # black background
    assert np.all(imgs[0, fp].max(axis=1) > 0)  # all opaque: every footprint pixel is lit


def test_floor_and_warp_on_a_known_histogram():
    rng = np.random.default_rng(0)
    bg = np.zeros(70_000)  # 70 % background at exactly 0, like ironProt's solvent
    data = np.concatenate([bg, rng.uniform(20, 120, 27_000), rng.uniform(120, 255, 3_000)])
    floor = fog_floor(data, 0, 255)
    assert 0 < floor < 20  # above the background, below all the data
    kv, kt = histogram_warp(data, floor, 255, blend=1.0)
    # equalised: half the data above the floor lie below t = 127.5
    assert np.interp(np.median(data[data > floor]), kv, kt) == pytest.approx(127.5, abs=1.5)
    kv, kt = histogram_warp(data, floor, 255, blend=0.0)
    np.testing.assert_allclose(kt, (kv - floor) / (255 - floor) * 255, atol=1e-9)
    assert fog_floor(rng.uniform(0, 255, 50_000), 0, 255) is None  # no background mode at all


@pytest.mark.parametrize("classes", [2, 3, 4])
def test_multi_otsu_matches_scikit_image(classes):
    from skimage.filters import threshold_multiotsu, threshold_otsu
    rng = np.random.default_rng(classes)
    v = np.concatenate([rng.normal(0, 1, 4000), rng.normal(6, 1.5, 2500), rng.normal(11, 1, 900),
                        rng.gamma(2, 2, 600) + 14])
    want = threshold_multiotsu(v, classes=classes) if classes > 2 else [threshold_otsu(v)]
    np.testing.assert_allclose(multi_otsu(v, classes), want, rtol=1e-12)


def _true_classes(hu):
    return np.digitize(hu, [-200.0, -30.0, 150.0], right=False)  # air 0, fat 1, muscle 2, bone 3


def test_ct_not_in_hu_gets_classes_from_its_histogram(capfd):
    """The phantom as raw 12-bit scanner values: the classes come from the data, the log
    line and the options (gallery provenance) say so, and they segment the phantom's
    tissues as its HU thresholds do."""
    s = dg.system("ct", data="synthetic:ct-raw", width=60, height=60)
    err = capfd.readouterr().err
    assert "not Hounsfield units" in err and "histogram" in err
    used = s.classes_used()
    assert used["method"] == "data"
    assert json.loads(json.dumps(s.options()))["derived"]["method"] == "data"
    from designgallery.gallery import system_dict
    assert system_dict(s)["options"]["derived"]["boundaries"] == used["boundaries"]
    hu = synthetic_volume("ct-phantom").data
    raw = synthetic_volume("ct-raw").data
    body = hu > -500
    got = np.digitize(raw, used["boundaries"], right=True)  # a value on a boundary: the upper class
    assert np.mean(got[body] == _true_classes(hu)[body]) > 0.98
    assert np.mean(got[~body] == 0) > 0.999
    # bone alone opaque: bone-coloured pixels, as on the HU phantom
    y = np.zeros(12)
    y[9:] = 1.0
    img = s.images(y[None])[0].reshape(-1, 3)
    hit = img.max(axis=1) > 0.05
    rgb = img[hit] / img[hit].max(axis=1, keepdims=True)
    ivory = CT_COLOURS[3] / CT_COLOURS[3].max()
    assert hit.mean() > 0.02 and np.median(np.abs(rgb - ivory).max(axis=1)) < 0.1
    # the HU thresholds applied to these values (the old behaviour) call most of the body bone
    old = dg.system("ct", data="synthetic:ct-raw", classes="hu", width=60, height=60)
    assert old.classes_used()["method"] == "hu"
    assert np.mean(np.digitize(raw[body] - 1024, [-200, -30, 150]) == 3) > 0.9


def test_ct_in_hu_and_given_boundaries(capfd):
    s = dg.system("ct", width=40, height=40)
    assert s.classes_used()["method"] == "hu" and "Hounsfield" in capfd.readouterr().err
    b = [600.0, 1600.0, 1900.0]
    u = dg.system("ct", data="synthetic:ct-raw", boundaries=b, width=40, height=40)
    assert u.classes_used()["method"] == "user" and u.classes_used()["boundaries"] == b
    tab = u.tables(np.full((1, 12), 0.5))[0]
    p = u._prepare()["params"]
    for val, k in [(800.0, 1), (1700.0, 2), (2500.0, 3)]:
        row = tab[int(round((val - p.lo) * p.inv_w))]
        assert int(np.argmin(np.abs(CT_COLOURS - row[:3] / row[3]).sum(1))) == k
    again = dg.system("ct", **json.loads(json.dumps(u.options())))  # provenance rebuilds it
    X = u.space.sample(4, rng=1)
    np.testing.assert_array_equal(again.map(X), u.map(X))
    with pytest.raises(ValueError, match="boundaries"):
        dg.system("ct", boundaries=[3, 2, 1])
    with pytest.raises(ValueError, match="classes"):
        dg.system("ct", classes="otsu")


@pytest.mark.data
def test_hu_detection_on_the_shared_scans(shared_data):
    head = dg.system("ct", data=str(shared_data / "ct_head_vtk_headsq/headsq.nhdr"), width=32, height=32)
    assert head.classes_used()["method"] == "hu" and head.to_file_units(0.0) == 1024.0
    ab = dg.system("ct", data=str(shared_data / "ct_abdomen_pelvis_totalseg/example_ct.nii.gz"), width=32, height=32)
    assert ab.classes_used()["method"] == "hu" and ab.to_file_units(0.0) == 0.0


def test_dicom_without_rescale_is_not_called_hu(tmp_path):
    """A CT series without rescale tags holds the scanner's raw numbers: the loader does not
    call them HU, and the ct system decides from the values (here: raw 12-bit, not HU)."""
    import pydicom

    from test_volume_loaders import _write_dicom_series
    raw = synthetic_volume("ct-raw", size=24).data
    _write_dicom_series(tmp_path, raw, (3.0, 3.0, 3.0), intercept=0.0)
    for f in tmp_path.glob("*.dcm"):
        ds = pydicom.dcmread(f)
        del ds.RescaleIntercept, ds.RescaleSlope
        ds.save_as(f, enforce_file_format=True)
    from designgallery.systems.volume import load_volume
    v = load_volume(tmp_path)
    np.testing.assert_array_equal(v.data, raw)
    assert v.units == "" and v.meta["rescale"] is None
    s = dg.system("ct", data=str(tmp_path), width=32, height=32)
    assert s.classes_used()["method"] == "data"
    (tmp_path / "hu").mkdir()  # with the tags (intercept -1024): HU, and the rescale recorded
    _write_dicom_series(tmp_path / "hu", synthetic_volume("ct-phantom", size=24).data, (3.0, 3.0, 3.0))
    h = load_volume(tmp_path / "hu")
    assert h.units == "HU" and h.meta["rescale"] == [1.0, -1024.0]
