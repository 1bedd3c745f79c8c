"""Transfer functions on hand cases, and the ParaView export round trip."""
from __future__ import annotations

import json

import numpy as np
import pytest

import designgallery as dg
from designgallery.systems.volume import (
    CT_CLASSES, CT_COLOURS, PROTEIN_COLOURS, PROTEIN_COLOUR_NAMES, ct_control_x, ct_tables,
    evaluate_paraview, lowpass, protein_bands, protein_opacity, protein_tables, read_paraview)


def test_lowpass_hand_cases():
    impulse = np.zeros(21)
    impulse[10] = 25.0
    out = lowpass(impulse, 2)  # box of 5 twice = triangle 1 2 3 4 5 4 3 2 1 (/25)
    np.testing.assert_allclose(out[6:15], [1, 2, 3, 4, 5, 4, 3, 2, 1], atol=1e-12)
    assert np.all(out[:6] == 0) and np.all(out[15:] == 0)
    np.testing.assert_allclose(lowpass(np.full(30, 0.3), 4), 0.3, atol=1e-15)
    ramp = np.arange(50.0)
    np.testing.assert_allclose(lowpass(ramp, 3)[6:-6], ramp[6:-6], atol=1e-12)  # linear kept inside
    step = np.r_[np.zeros(25), np.ones(25)]
    f = lowpass(step, 4)
    assert np.all(np.diff(f) >= -1e-15) and f[0] == 0 and f[-1] == 1
    np.testing.assert_allclose(f[24] + f[25], 1.0, atol=1e-12)  # odd symmetry about the step
    np.testing.assert_array_equal(lowpass(step, 0), step)


def _protein_x(points, bps, ends=None):
    x = np.zeros(23)
    x[0:16:2] = [p[0] for p in points]
    x[1:16:2] = [p[1] for p in points]
    x[16:18] = ends if ends is not None else (min(points)[1], max(points)[1])
    x[18:23] = bps
    return x


def test_protein_opacity_is_the_filtered_sorted_polyline():
    pts = [(254, 1.0), (20, 0.0), (100, 0.0), (101, 0.8), (150, 0.8), (151, 0.0), (200, 0.0), (230, 0.4)]
    x = _protein_x(pts, [50, 100, 150, 200, 250], ends=(0.5, 0.2))
    raw = protein_opacity(x, 0)
    assert raw[0] == 0.5 and raw[10] == pytest.approx(0.25) and raw[100] == 0 and raw[255] == pytest.approx(0.2)
    assert raw[101] == pytest.approx(0.8) and raw[125] == pytest.approx(0.8)
    assert raw[215] == pytest.approx(0.2) and raw[242] == pytest.approx(0.7)
    x2 = x.copy()
    x2[0:16] = x2[0:16].reshape(8, 2)[::-1].ravel()  # the order of the control points does not matter
    np.testing.assert_array_equal(protein_opacity(x2, 6), protein_opacity(x, 6))
    f = protein_opacity(x, 6)
    assert f[125] == pytest.approx(0.8) and f[50] == 0  # far from the corners nothing changes
    assert 0.2 < f[101] < 0.6 and f.max() <= 1.0  # the sharp edge is smoothed


def test_colour_segmentation_hand_case():
    x = _protein_x([(i * 30, 0.5) for i in range(8)], [200, 50, 100, 150, 250])  # unsorted on purpose
    vals = np.array([0, 49.75, 50, 99, 100, 199, 200, 254, 255])
    np.testing.assert_array_equal(protein_bands(x, vals), [0, 0, 1, 1, 2, 3, 4, 5, 5])
    n_bins = 1021  # bin width 0.25, so all these values are bin centres
    tab = protein_tables(x[None], n_bins, 0, 1.0, PROTEIN_COLOURS)[0]
    names = []
    for v in vals:
        row = tab[int(round(v / 0.25))]
        rgb = row[:3] / row[3]
        names.append(PROTEIN_COLOUR_NAMES[int(np.argmin(np.abs(PROTEIN_COLOURS - rgb).sum(1)))])
    assert names == ["red", "red", "yellow", "yellow", "green", "cyan", "blue", "magenta", "magenta"]


def test_opacity_step_correction():
    x = _protein_x([(0, 0.36)] * 8, [50, 100, 150, 200, 250], ends=(0.36, 0.36))
    a_half = protein_tables(x[None], 256, 0, 0.5, PROTEIN_COLOURS)[0, :, 3]
    np.testing.assert_allclose(a_half, 0.2, atol=1e-6)  # two half steps of α 0.2 = one unit of 0.36


def test_ct_tables_hand_case():
    xs = ct_control_x((-200, -30, 150))
    assert len(xs) == 12 and np.all(np.diff(xs) > 0)
    assert np.all(xs[:3] < -200) and np.all((xs[3:6] > -200) & (xs[3:6] < -30))
    assert np.all((xs[6:9] > -30) & (xs[6:9] < 150)) and np.all(xs[9:] > 150)
    y = np.linspace(0.05, 0.6, 12)
    lo, hi, nb = -1024.0, 3071.0, 4096  # bin width 1 HU
    tab = ct_tables(y[None], xs, np.array([-200.0, -30, 150]), lo, hi, nb, 1.0, CT_COLOURS)[0]
    hu = np.array([-1000, -500, -201, -200, -100, -31, -30, 40, 149, 150, 700, 3000])
    rows = tab[(hu - lo).astype(int)]
    np.testing.assert_allclose(rows[:, 3], np.clip(np.interp(hu, xs, y), 0, 1), atol=1e-6)
    cls = [int(np.argmin(np.abs(CT_COLOURS - r[:3] / r[3]).sum(1))) for r in rows]
    assert [CT_CLASSES[c] for c in cls] == ["air", "air", "air", "fat", "fat", "fat", "muscle", "muscle",
                                               "muscle", "bone", "bone", "bone"]


@pytest.fixture(scope="module")
def protein():
    return dg.system("protein", data="synthetic:molecule", width=48, height=48, window=[0, 4.0])


@pytest.fixture(scope="module")
def ct():
    return dg.system("ct", data="synthetic:ct-phantom", width=48, height=48)


def _table_opacity(system, x):
    """The per-unit opacity the renderer's table holds at every bin (step correction undone)."""
    a = system.tables(x[None])[0, :, 3].astype(np.float64)
    r = system._prepare()["params"].step_ratio
    return 1 - (1 - a) ** (1 / r)


def test_paraview_round_trip_protein(protein):
    """The preset, read back and evaluated at the table's bin values in file units, gives the
    opacity and colours the renderer's own table holds there (independent of how the system
    places its curve on the data axis)."""
    x = protein.space.sample(1, rng=11)[0]
    suffix, content = protein.export(x, "paraview")
    preset = json.loads(content)
    assert suffix.endswith(".json") and isinstance(preset, list) and len(preset) == 1
    assert {"ColorSpace", "Name", "RGBPoints", "Points"} <= set(preset[0])
    back = read_paraview(content)
    p = protein._prepare()["params"]
    u = np.arange(p.n_bins) * 255.0 / (p.n_bins - 1)
    vfile = u * 4.0 / 255  # window [0, 4] → [0, 255]
    rgb, op = evaluate_paraview(back, vfile)
    want = _table_opacity(protein, x)
    fog = u <= protein.floor
    assert fog.any() and np.all(op[fog] == 0) and np.all(want[fog] == 0)  # the background, transparent
    # above the floor: the preset's 256 points interpolate in value, the table in the warped
    # axis, so they differ by the curvature between neighbouring points only
    np.testing.assert_allclose(op[~fog], want[~fog], atol=0.02)
    tab = protein.tables(x[None])[0]
    lit = tab[:, 3] > 1e-3
    bps = [b["from"] for b in back_bands(protein, x)[1:]]
    away = lit & (np.min(np.abs(vfile[:, None] - np.array(bps)[None]), axis=1) > 0.02)
    np.testing.assert_allclose(rgb[away], tab[away, :3] / tab[away, 3:], atol=1e-5)


def back_bands(system, x):
    return system.transfer_function(x)["colour_bands"]


def test_paraview_round_trip_ct(ct):
    x = ct.space.sample(1, rng=12)[0]
    back = read_paraview(ct.export(x, "paraview")[1])
    cl = ct.classes_used()
    assert cl["method"] == "hu" and ct.to_file_units(0.0) == 0.0  # the phantom is in HU already
    fl = cl["floor"]
    assert -1000 < fl < -900  # just above the phantom's air at -1000 HU
    keep = ct.control_x > fl
    np.testing.assert_allclose(back["opacity_x"][-keep.sum():], ct.control_x[keep])
    np.testing.assert_allclose(back["opacity"][-keep.sum():], x[keep])
    hu = np.array([-1000.0, -995, fl])
    np.testing.assert_array_equal(evaluate_paraview(back, hu)[1], 0.0)  # outside air: transparent
    hu = np.array([-900.0, -100, 40, 800])
    rgb, op = evaluate_paraview(back, hu)
    np.testing.assert_allclose(rgb, CT_COLOURS, atol=1e-12)
    np.testing.assert_allclose(op, np.interp(hu, ct.control_x, x), atol=1e-12)
    # and the renderer's table agrees with the preset at its bins
    p = ct._prepare()["params"]
    v = p.lo + np.arange(p.n_bins) * (p.hi - p.lo) / (p.n_bins - 1)
    np.testing.assert_allclose(evaluate_paraview(back, v)[1], _table_opacity(ct, x), atol=2e-3)


def test_json_export_and_bad_presets(protein):
    x = protein.space.sample(1, rng=1)[0]
    rec = json.loads(protein.export(x, "json")[1])
    assert rec["system"] == "protein" and set(rec["input"]) == set(protein.space.names)
    assert len(rec["transfer_function"]["colour_bands"]) == 6
    with pytest.raises(ValueError, match="RGBPoints"):
        read_paraview(json.dumps([{"Name": "x", "RGBPoints": [0, 1, 0], "Points": []}]))
    with pytest.raises(ValueError, match="exports"):
        protein.export(x, "vtk")
