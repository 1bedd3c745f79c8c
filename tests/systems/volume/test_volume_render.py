"""The volume ray caster against a slow, obviously-correct reference, and fast path == plain path."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from designgallery.systems.volume import (
    PROTEIN_COLOURS, RenderParams, cast_composite, cast_composite_images, cast_samples, composite,
    composite_images, image_pixels, orbit_camera, pixel_rays, protein_tables)


def _smooth_volume(shape=(7, 9, 11), seed=0):
    rng = np.random.default_rng(seed)
    z, y, x = np.meshgrid(*[np.linspace(-1, 1, n) for n in shape], indexing="ij")
    v = 200 * np.exp(-((x - 0.2) ** 2 + (y + 0.1) ** 2 * 2 + z ** 2) * 2) + rng.uniform(0, 40, shape)
    return np.clip(v, 0, 255).astype(np.float32)


def _reference_table(x, n_bins, w, step_ratio):
    """Protein table straight from the definition, with numpy (no numba code)."""
    pts = [(0.0, x[16])] + sorted(zip(x[0:16:2], x[1:16:2]), key=lambda p: p[0]) + [(255.0, x[17])]
    xs, ys = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    raw = np.interp(np.arange(256.0), xs, ys)
    curve = raw
    for _ in range(2):  # two box filters = a triangle filter, each pass with the edges replicated
        padded = np.concatenate([np.full(w, curve[0]), curve, np.full(w, curve[-1])])
        curve = np.convolve(padded, np.ones(2 * w + 1) / (2 * w + 1), mode="valid")
    curve = np.clip(curve, 0, 1)
    v = np.linspace(0, 255, n_bins)
    y = np.interp(v, np.arange(256.0), curve)
    a = 1 - (1 - y) ** step_ratio
    band = np.searchsorted(np.sort(x[18:23]), v, side="right")
    rgb = PROTEIN_COLOURS[band]
    return a, rgb


def _reference_ray(vol, sp, o, d, step, a_tab, rgb_tab, lo, hi, shade, t_min, bg):
    """One ray by the textbook: clip, sample, interpolate (scipy), shade, composite."""
    nz, ny, nx = vol.shape
    box = np.array([(nx - 1) * sp[0], (ny - 1) * sp[1], (nz - 1) * sp[2]])
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (0 - o) / d, (box - o) / d
    tn = np.nanmax(np.minimum(ta, tb))
    tf = np.nanmin(np.maximum(ta, tb))
    tn = max(tn, 0.0)
    colour, trans = np.zeros(3), 1.0
    if tf <= tn:
        return colour + trans * np.asarray(bg)
    n = int((tf - tn) / step + 0.5)
    nb = len(a_tab)
    ka, kd, ks, shin, gmin = shade
    for k in range(n):
        p = o + (tn + (k + 0.5) * step) * d
        idx = p / sp  # (x, y, z) index coordinates

        def f(ix, iy, iz):
            return map_coordinates(vol.astype(np.float64), [[iz], [iy], [ix]], order=1, mode="nearest")[0]

        v = f(*idx)
        g = np.array([(f(idx[0] + 1, idx[1], idx[2]) - f(idx[0] - 1, idx[1], idx[2])) / (2 * sp[0]),
                      (f(idx[0], idx[1] + 1, idx[2]) - f(idx[0], idx[1] - 1, idx[2])) / (2 * sp[1]),
                      (f(idx[0], idx[1], idx[2] + 1) - f(idx[0], idx[1], idx[2] - 1)) / (2 * sp[2])])
        gn = np.linalg.norm(g)
        if gn > gmin:
            c = abs(g @ d) / gn
            dif, spec = ka + kd * c, ks * c ** shin
        else:
            dif, spec = ka + kd, 0.0
        b = int(np.clip(np.floor((v - lo) / (hi - lo) * (nb - 1) + 0.5), 0, nb - 1))
        a = a_tab[b]
        colour += trans * a * (rgb_tab[b] * dif + spec)
        trans *= 1 - a
        if trans < t_min:
            break
    return colour + trans * np.asarray(bg)


@pytest.mark.parametrize("spacing", [(1.0, 1.0, 1.0), (0.7, 1.3, 2.0)])
def test_renderer_matches_reference_ray_caster(spacing):
    vol = _smooth_volume()
    params = RenderParams(vol, spacing, 0, 255, 512, background=(0.1, 0.2, 0.3))
    cam = orbit_camera(params.ext, azimuth=40, elevation=25, distance=2.5, width=24, height=20)
    pix = np.array([[12, 10], [5, 4], [18, 15], [3, 17], [20, 2], [0, 0], [23, 19]])
    O, D = pixel_rays(cam, pix)
    x = np.array([10, 0.0, 40, 0.05, 80, 0.2, 120, 0.1, 160, 0.6, 200, 0.3, 230, 0.9, 250, 1.0, 0.02, 0.7,
                  60, 100, 140, 180, 220], float)
    tab = protein_tables(x[None], params.n_bins, 4, params.step_ratio, PROTEIN_COLOURS)
    a_ref, rgb_ref = _reference_table(x, params.n_bins, 4, params.step_ratio)
    np.testing.assert_allclose(tab[0, :, 3], a_ref, atol=1e-6)
    np.testing.assert_allclose(tab[0, :, :3], a_ref[:, None] * rgb_ref, atol=1e-6)
    got = cast_composite(tab, *params.args(), O, D, params.t_min, params.background)[0]
    want = np.array([_reference_ray(vol, np.array(spacing), O[i], D[i], params.step, a_ref, rgb_ref, 0, 255,
                                    params.shade, params.t_min, params.background) for i in range(len(pix))])
    np.testing.assert_allclose(got, want, atol=2e-5)
    assert np.abs(want[:5] - np.asarray(params.background)).max() > 0.05  # the rays did hit something
    np.testing.assert_allclose(want[5], params.background, atol=1e-12)   # a corner ray misses the box


def test_early_termination_is_the_only_approximation():
    vol = _smooth_volume(seed=1)
    p_exact = RenderParams(vol, (1, 1, 1), 0, 255, 256, t_min=0.0)
    p_early = RenderParams(vol, (1, 1, 1), 0, 255, 256)
    cam = orbit_camera(p_exact.ext, width=16, height=16)
    O, D = pixel_rays(cam, image_pixels(16, 16))
    x = np.array([0, 0.5, 40, 0.5, 80, 0.6, 120, 0.7, 160, 0.8, 200, 0.9, 230, 0.9, 255, 1.0, 0.5, 1.0,
                  50, 90, 130, 170, 210.])
    tab = protein_tables(x[None], 256, 3, 0.5, PROTEIN_COLOURS)
    a = cast_composite(tab, *p_exact.args(), O, D, 0.0, p_exact.background)
    b = cast_composite(tab, *p_early.args(), O, D, p_early.t_min, p_early.background)
    assert np.abs(a - b).max() <= 1.3 * p_early.t_min  # what is left behind T < t_min is at most T·(1 + k_s)


def test_fast_path_equals_plain_path_rays_and_images():
    vol = _smooth_volume((12, 10, 14), seed=2)
    params = RenderParams(vol, (1.0, 1.5, 0.8), 0, 255, 1024)
    cam = orbit_camera(params.ext, azimuth=-70, elevation=50, width=32, height=24)
    O, D = pixel_rays(cam, image_pixels(32, 24))
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(0, 255, (9, 1)), rng.uniform(0, 0.5, (9, 1))] * 8
                        + [rng.uniform(0, 0.5, (9, 2)), rng.uniform(0, 255, (9, 5))])
    tabs = protein_tables(X, 1024, 6, params.step_ratio, PROTEIN_COLOURS)
    S = cast_samples(*params.args(), O, D)
    fast = composite(tabs, *S, params.t_min, params.background)
    fast_img = composite_images(tabs, *S, params.t_min, params.background)
    plain = cast_composite(tabs, *params.args(), O, D, params.t_min, params.background)
    plain_img = cast_composite_images(tabs, *params.args(), O, D, params.t_min, params.background)
    assert np.array_equal(fast, plain) and np.array_equal(fast_img, plain_img) and np.array_equal(fast, fast_img)
    assert fast.std() > 0.01


def test_system_fast_map_equals_plain_map(tmp_path):
    import designgallery as dg
    vol = _smooth_volume((16, 14, 12), seed=4)
    vol.astype("<u1").tofile(tmp_path / "v.raw")
    (tmp_path / "v.json").write_text(json.dumps({"data_file": "v.raw", "sizes": [12, 14, 16], "type": "uint8",
                                                 "spacing": [1, 1, 2]}))
    s = dg.system("protein", data=str(tmp_path / "v.json"), width=40, height=40)
    X = s.space.sample(20, rng=5)
    assert np.array_equal(s.map(X), s.map_plain(X))
    assert np.array_equal(s.images(X[:3]), s.images(X[:3], plain=True))
    # the output is the YUV of the images at the output pixels
    img = s.images(X[:3])
    px = s.pixels
    from designgallery.systems.volume import yuv
    np.testing.assert_allclose(s.map(X[:3]).reshape(3, 8, 3), yuv(img[:, px[:, 1], px[:, 0]]), atol=1e-12)


@pytest.mark.parametrize("step", [None, 1.0, 0.7])  # step ratios 0.5 (sqrt), 1 (identity), 0.7 (pow)
def test_fast_map_equals_plain_map_both_systems(tmp_path, step):
    """The lazy-row fast mappings equal the whole-table plain ones bit for bit, ties included."""
    import designgallery as dg
    vol = _smooth_volume((16, 14, 12), seed=7)
    vol.astype("<u1").tofile(tmp_path / "v.raw")
    (tmp_path / "v.json").write_text(json.dumps({"data_file": "v.raw", "sizes": [12, 14, 16], "type": "uint8",
                                                 "spacing": [1, 1, 2]}))
    opts = dict(width=40, height=40, step=step, opacity_unit=None if step is None else 1.0)
    s = dg.system("protein", data=str(tmp_path / "v.json"), **opts)
    X = s.space.sample(40, rng=8)
    X[:10, 2] = X[:10, 0]  # tied control points (the rank sort must stay stable)
    X[:10, 19] = X[:10, 18]  # tied colour breakpoints
    X[10:20, 0:16:2] = np.round(X[10:20, 0:16:2])  # control points on the integer grid
    X[20:25, 1:16:2] = 0.0  # transparent: rays run to the end
    used_v = s._prepare()["used_pos"][0]  # breakpoints exactly at the data values of used rows
    X[25:30, 18:23] = np.random.default_rng(1).choice(used_v, (5, 5))
    fast, plain = s.map(X), s.map_plain(X)
    assert np.array_equal(fast, plain) and np.isfinite(fast).all() and fast[:, 0::3].std() > 1e-3
    ct = dg.system("ct", data=str(tmp_path / "v.json"), hu_offset=-1024.0, **opts)
    Y = ct.space.sample(40, rng=9)
    Y[:5] = 0.0
    Y[5:10] = 1.0
    hu = ct._prepare()["used_pos"][0]
    hu = hu[hu > -990]
    ct2 = dg.system("ct", data=str(tmp_path / "v.json"), hu_offset=-1024.0,  # thresholds at rows' values
                    thresholds=hu[[0, len(hu) // 3, 2 * len(hu) // 3]].tolist(), **opts)
    assert np.array_equal(ct2.map(Y), ct2.map_plain(Y))
    fast, plain = ct.map(Y), ct.map_plain(Y)
    assert np.array_equal(fast, plain) and fast[:, 0::3].std() > 1e-3


def test_camera_geometry():
    cam = orbit_camera((10, 20, 30), azimuth=0, elevation=0, distance=4, width=11, height=11)
    O, D = pixel_rays(cam, [[5, 5]])
    centre = np.array([5, 10, 15])
    r = np.linalg.norm([10, 20, 30]) / 2
    np.testing.assert_allclose(np.linalg.norm(O[0] - centre), 4 * r)
    np.testing.assert_allclose(D[0], (centre - O[0]) / np.linalg.norm(centre - O[0]), atol=1e-12)
    # the corner ray of the vertical edge is tangent to the bounding sphere at zoom 1
    O, D = pixel_rays(cam, [[5, -0.5]])
    assert math.isclose(np.degrees(np.arccos(D[0] @ cam["forward"])), np.degrees(np.arcsin(1 / 4)), rel_tol=1e-9)
    assert np.dot(cam["up"], [0, 0, 1]) > 0.99
