"""The photo system's proxy reconstructed from a stereo pair (issue 22, item 1): semi-global
matching, the left-right check, planes by sequential RANSAC — checked against a pair rendered
here from known planes (independent truth), against the Middlebury ground truth of the
bundled pair, and for the one sentence that bad input gets."""
from __future__ import annotations

import socket

import numpy as np
import pytest

pytest.importorskip("cv2")
pytest.importorskip("embreex")
pytest.importorskip("skimage")

from designgallery.systems.lighting import (PhotoLightingSystem, bad_pixel_rate, fit_planes,  # noqa: E402
                                             motorcycle, sgbm_disparity)

# The synthetic rig: 320 × 240 pixels, f = 400 px, baseline 0.2 m, the right principal point
# 3 px right of the left one (Middlebury's doffs), so d = f B / Z − doffs.
W, H, F, CX, CY, B, DOFFS = 320, 240, 400.0, 160.0, 120.0, 0.2, 3.0
#: planes n · X = k (left camera coordinates, y down): a slanted back wall, the floor, and a
#: slanted board in front (bounded: |x − 0.1| < 0.45, |y + 0.05| < 0.35 around its centre)
PLANES = [((0.25, -0.1, 1.0), 5.0), ((0.0, 1.0, 0.15), 1.0), ((-0.3, 0.2, 1.0), 2.6)]
BOARD = (2, (0.1, -0.05), (0.45, 0.35))


def plane_disparity_coeffs(n, k):
    """d = a u + b v + c of the plane n · X = k seen by the left camera: on the ray
    ((u − cx)/f, (v − cy)/f, 1) the plane is at Z = k f / (n_x (u − cx) + n_y (v − cy) + n_z f)."""
    nx, ny, nz = n
    return np.array([B * nx / k, B * ny / k, B * (nz * F - nx * CX - ny * CY) / k - DOFFS])


def trace(u, v, cam_x, cx):
    """Nearest plane along each pixel ray of a camera at (cam_x, 0, 0): (Z, plane index, X, Y)."""
    r = np.stack([(u - cx) / F, (v - CY) / F, np.ones_like(u)], -1)
    best = np.full(u.shape, np.inf)
    idx = np.full(u.shape, -1)
    X = np.zeros(u.shape + (3,))
    for i, (n, k) in enumerate(PLANES):
        n = np.asarray(n, float)
        with np.errstate(divide="ignore", invalid="ignore"):      # rays parallel to the floor
            t = (k - n[0] * cam_x) / (r @ n)
        with np.errstate(invalid="ignore"):
            P = np.array([cam_x, 0, 0]) + t[..., None] * r
        ok = (t > 0) & (t < best)
        if i == BOARD[0]:
            ok &= (np.abs(P[..., 0] - BOARD[1][0]) < BOARD[2][0]) & (np.abs(P[..., 1] - BOARD[1][1]) < BOARD[2][1])
        best = np.where(ok, t, best)
        idx = np.where(ok, i, idx)
        X = np.where(ok[..., None], P, X)
    return best, idx, X


def render_pair(seed=0):
    """The left and right views (uint8 grey as RGB) of the textured planes, 2 × 2 supersampled:
    each plane carries its own band-limited random texture in its own coordinates, so the two
    views see the same surface; and the left view's true disparity and plane labels."""
    from scipy import ndimage
    rng = np.random.default_rng(seed)
    tex = [ndimage.gaussian_filter(rng.random((600, 600)), 1.2) for _ in PLANES]
    tex = [(t - t.mean()) / t.std() for t in tex]
    tone = [0.45, 0.6, 0.35]

    def view(cam_x, cx):
        ss = 2
        vv, uu = np.mgrid[0:H * ss, 0:W * ss]
        u, v = (uu + 0.5) / ss - 0.5, (vv + 0.5) / ss - 0.5
        _, idx, P = trace(u, v, cam_x, cx)
        img = np.zeros(u.shape)
        for i in range(len(PLANES)):
            m = idx == i
            a, b = (P[m, 0], P[m, 2]) if i == 1 else (P[m, 0], P[m, 1])   # in-plane coordinates
            c = ndimage.map_coordinates(tex[i], [300 + 120 * a, 300 + 120 * b], order=1, mode="wrap")
            img[m] = tone[i] + 0.12 * c
        img = img.reshape(H, ss, W, ss).mean(axis=(1, 3))
        return np.repeat(np.clip(255 * img, 0, 255).astype(np.uint8)[..., None], 3, -1)

    left, right = view(0.0, CX), view(B, CX + DOFFS)
    vv, uu = np.mgrid[0:H, 0:W].astype(float)
    Z, labels, _ = trace(uu, vv, 0.0, CX)
    return left, right, F * B / Z - DOFFS, labels


@pytest.fixture(scope="module")
def pair():
    return render_pair()


def test_the_synthetic_pair_is_what_its_planes_say(pair):
    """The renderer's own check: a left pixel's true disparity, by the plane's coefficients,
    and the right view showing the same texture d pixels to the left."""
    left, right, disp, labels = pair
    vv, uu = np.mgrid[0:H, 0:W]
    for i, (n, k) in enumerate(PLANES):
        m = labels == i
        assert m.sum() > 3000
        a, b, c = plane_disparity_coeffs(n, k)
        assert np.allclose(disp[m], a * uu[m] + b * vv[m] + c, atol=1e-9)
    # away from the board's edges the right view at x − d matches the left at x (bilinear)
    from scipy import ndimage
    shifted = ndimage.map_coordinates(right[..., 0].astype(float), [vv, uu - disp], order=1)
    inner = ndimage.binary_erosion(labels == 2, iterations=4) & (uu - disp > 2)
    assert np.median(np.abs(shifted[inner] - left[inner, 0])) < 4


def test_sequential_ransac_recovers_the_planes_of_a_rendered_pair(pair):
    left, right, disp, labels = pair
    d = sgbm_disparity(left, right, max_disparity=64)
    # the matcher itself, on the pixels its left-right check keeps
    kept = np.isfinite(d)
    assert kept.mean() > 0.7
    assert np.mean(np.abs(d[kept] - disp[kept]) > 1) < 0.03
    fit = fit_planes(d, tolerance=0.5)
    # same pair, same planes (the matcher is deterministic, the sampling seeded)
    again = fit_planes(sgbm_disparity(left, right, max_disparity=64), tolerance=0.5)
    assert np.array_equal(again.coeffs, fit.coeffs) and np.array_equal(again.labels, fit.labels)
    vv, uu = np.mgrid[0:H, 0:W]
    assert fit.count == len(PLANES), fit.coeffs
    found = []
    for i, (n, k) in enumerate(PLANES):
        m = labels == i
        truth = plane_disparity_coeffs(n, k)
        # the fitted plane covering most of the true plane's pixels
        j = np.bincount(fit.labels[m][fit.labels[m] >= 0], minlength=fit.count).argmax()
        found.append(j)
        assert np.mean(fit.labels[m] == j) > 0.9, (i, np.mean(fit.labels[m] == j))
        got = fit.coeffs[j]
        err = np.abs((got[0] - truth[0]) * uu[m] + (got[1] - truth[1]) * vv[m] + got[2] - truth[2])
        assert err.max() < 0.25, (i, err.max(), got, truth)
    assert sorted(found) == list(range(fit.count))
    # the dense proxy disparity: planes everywhere, holes (the board's occlusion shadow, the
    # left border the right camera does not see) filled from the farther neighbour's plane
    assert bad_pixel_rate(fit.disparity, disp, 1.0) < 0.02


def _calib_txt(path, *, width=W, height=H, baseline_mm=1000 * B, doffs=DOFFS, ndisp=64):
    path.write_text(f"cam0=[{F} 0 {CX}; 0 {F} {CY}; 0 0 1]\ncam1=[{F} 0 {CX + doffs}; 0 {F} {CY}; 0 0 1]\n"
                    f"doffs={doffs}\nbaseline={baseline_mm}\nwidth={width}\nheight={height}\nndisp={ndisp}\n"
                    "isint=0\nvmin=10\nvmax=40\n")
    return path


def _write_pair(tmp_path, pair):
    from PIL import Image
    left, right, _, _ = pair
    Image.fromarray(left).save(tmp_path / "im0.png")
    Image.fromarray(right).save(tmp_path / "im1.png")
    return tmp_path / "im0.png", tmp_path / "im1.png", _calib_txt(tmp_path / "calib.txt")


def test_the_photo_system_lights_the_planes_it_reconstructed(tmp_path, pair):
    """A user's pair in Middlebury's layout (im0.png, im1.png, calib.txt): the system's proxy,
    seen through its own camera, lies on the true planes (ray-traced here, not from the
    reconstruction)."""
    im0, im1, calib = _write_pair(tmp_path, pair)
    s = PhotoLightingSystem(photo=im0, right=im1, calibration=calib, positions=2)
    assert s.geometry == "stereo reconstruction (3 planes)" and s.describe()["planes"] == 3
    from scipy import ndimage
    G = s.gbuffer(512, 400)
    assert G.hit.mean() > 0.99
    P = np.where(G.hit[:, None], G.P, 1.0)
    # the true depth along each pixel's ray (the camera sits at the origin)
    r = P / P[:, 2:]
    Z, idx, _ = trace(r[:, 0] * F + CX, r[:, 1] * F + CY, 0.0, CX)
    rel = (np.abs(P[:, 2] - Z) / Z).reshape(400, 512)
    # off the board's depth jumps, which the mesh smooths (σ = 2 photo pixels, a vertex every 4:
    # 14 pixels here are 8.4 of the photo's), the proxy is the planes
    board = (idx == BOARD[0]).reshape(400, 512)
    jump = board ^ ndimage.binary_erosion(board)
    off = (ndimage.distance_transform_edt(~jump) > 14) & G.hit.reshape(400, 512)
    # and seen by the right camera too (the left view's first d columns are not: no matcher
    # measures them; the proxy extends its neighbours' planes there)
    seen = (r[:, 0] * F + CX - (F * B / Z - DOFFS) >= 2).reshape(400, 512)
    assert (off & seen).mean() > 0.8
    assert np.mean(rel[off & seen] < 0.01) > 0.98
    assert np.mean(rel[off] < 0.01) > 0.95
    assert np.all(np.isfinite(s.map(s.candidates())))


def test_without_planes_the_proxy_is_the_matched_disparity(tmp_path, pair):
    im0, im1, calib = _write_pair(tmp_path, pair)
    s = PhotoLightingSystem(photo=im0, right=im1, calibration=calib, planes=False, positions=2)
    assert s.geometry == "stereo reconstruction" and s.planes is None and "planes" not in s.describe()
    assert np.all(np.isfinite(s.disparity))
    assert bad_pixel_rate(s.disparity, pair[2], 1.0) < 0.05


@pytest.mark.slow
def test_the_bundled_pair_is_reconstructed_within_the_stated_bound(monkeypatch):
    """The demo's default: the motorcycle's proxy from its two views, no network; against the
    Middlebury ground truth (the yardstick, on its valid pixels) the planar proxy's bad-pixel
    rates stay within the bound docs/systems/lighting.md states (measured 9.7 % and 7.2 %:
    benchmarks/photo_reconstruction.py)."""
    def no_network(*a, **k):
        raise AssertionError("the photo system tried to use the network")
    monkeypatch.setattr(socket.socket, "connect", no_network)
    monkeypatch.setattr(socket, "create_connection", no_network)
    s = PhotoLightingSystem(positions=2)
    assert s.geometry.startswith("stereo reconstruction (") and s.planes.count >= 4
    _, _, truth, _ = motorcycle(views=True)
    assert bad_pixel_rate(s.disparity, truth, 1.0) < 0.12
    assert bad_pixel_rate(s.disparity, truth, 2.0) < 0.09
    assert s.planes.planar_fraction > 0.6
    # and the proxy is made of it: on the photo's own pixel grid (cropped 50 px off the left)
    # the vertices, every 4 pixels, lie at Z = f B / (d + doffs) of that disparity, smoothed
    # by the default σ = 2 px
    from scipy import ndimage
    f, cx, cy, doffs, base = 994.978, 311.193 - 50, 254.877, 31.086, 0.193001
    depth = ndimage.gaussian_filter(f * base / (s.disparity + doffs), 2.0)[:, 50:690]
    G = s.gbuffer(640, 500)
    vy, vx = np.meshgrid(np.arange(8, 492, 4), np.arange(4, 640, 4), indexing="ij")
    ok = G.hit.reshape(500, 640)[vy, vx]
    assert ok.mean() > 0.99
    P = G.P.reshape(500, 640, 3)[vy[ok], vx[ok]]
    assert np.allclose(P[:, 2], depth[vy[ok], vx[ok]], rtol=1e-5)
    assert np.allclose(P[:, :2], np.stack([vx[ok] - cx, vy[ok] - cy], -1) * depth[vy[ok], vx[ok], None] / f,
                       rtol=1e-5, atol=1e-6)


# -- bad input: one sentence ----------------------------------------------------------------
def test_mismatched_views_are_one_clear_sentence(tmp_path, pair):
    from PIL import Image
    im0, im1, calib = _write_pair(tmp_path, pair)
    Image.fromarray(pair[1][:200, :300]).save(tmp_path / "small.png")
    with pytest.raises(ValueError, match=r"^right view \S+small.png is 300×200 but the photo is 320×240; "
                                         r"a rectified stereo pair needs two images of one size$"):
        PhotoLightingSystem(photo=im0, right=tmp_path / "small.png", calibration=calib)


@pytest.mark.parametrize("calibration, words", [
    ({"f": F, "cx": CX, "cy": CY}, r"^calibration needs baseline"),
    ({"f": F, "cx": CX, "cy": CY, "baseline": -0.2}, r"^calibration baseline must be a positive number of "
                                                      r"metres, got -0.2$"),
    ({"f": 0, "cx": CX, "cy": CY, "baseline": 0.2}, r"^calibration f must be a positive number of pixels"),
    ({"f": F, "cx": 900.0, "cy": CY, "baseline": 0.2}, r"^calibration: the principal point \(900, 120\) px lies "
                                                        r"outside the 320×240 photo"),
    ("wrong-size", r"^calibration is for 2964×1988 images but the photo is 320×240$"),
    ("not-middlebury", r"^calibration file \S+ is not in the Middlebury calib.txt format"),
])
def test_bad_calibration_is_one_clear_sentence(tmp_path, pair, calibration, words):
    im0, im1, _ = _write_pair(tmp_path, pair)
    if calibration == "wrong-size":
        calibration = _calib_txt(tmp_path / "c.txt", width=2964, height=1988)
    elif calibration == "not-middlebury":
        (tmp_path / "c.txt").write_text("focal=400\n")
        calibration = tmp_path / "c.txt"
    with pytest.raises(ValueError, match=words) as e:
        PhotoLightingSystem(photo=im0, right=im1, calibration=calibration)
    assert "\n" not in str(e.value)


def test_a_bad_pair_in_a_config_exits_2_with_one_line(tmp_path, pair, capsys):
    from PIL import Image

    from designgallery.cli import main
    im0, im1, calib = _write_pair(tmp_path, pair)
    Image.fromarray(pair[1][:, :300]).save(tmp_path / "narrow.png")
    cfg = tmp_path / "p.toml"
    cfg.write_text(f'[system]\nname = "photo"\nphoto = "{im0}"\nright = "{tmp_path / "narrow.png"}"\n'
                   f'calibration = "{calib}"\n[dispersion]\nn = 4\n[output]\nfolder = "{tmp_path / "g"}"\n')
    assert main(["run", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("designgallery: error: ") and "p.toml" in err[0]
    assert "right view" in err[0] and "300×240 but the photo is 320×240" in err[0]
    assert not (tmp_path / "g").exists()


@pytest.mark.parametrize("option, words", [
    ({"block_size": 4}, r"^block_size must be an odd number of pixels from 1 to 11, got 4$"),
    ({"plane_tolerance": 0.0}, r"^plane_tolerance must be a positive number of pixels, got 0.0$"),
])
def test_bad_stereo_options_are_one_clear_sentence(tmp_path, pair, option, words):
    im0, im1, calib = _write_pair(tmp_path, pair)
    with pytest.raises(ValueError, match=words):
        PhotoLightingSystem(photo=im0, right=im1, calibration=calib, **option)


def test_two_unrelated_views_are_one_clear_sentence(tmp_path):
    """Noise against a black image: the left-right check keeps almost nothing (0.5 %), and
    the system says so rather than lighting a proxy made of nothing."""
    from PIL import Image
    rng = np.random.default_rng(5)
    Image.fromarray(rng.integers(0, 256, (H, W, 3), dtype=np.uint8)).save(tmp_path / "a.png")
    Image.fromarray(np.zeros((H, W, 3), np.uint8)).save(tmp_path / "b.png")
    with pytest.raises(ValueError, match=r"^the stereo matcher found a reliable disparity for only \d\.\d% of the "
                                         r"photo's pixels \(at least 10% needed\): are the photo and right view a "
                                         r"rectified stereo pair of one scene, the photo the left view\?$"):
        PhotoLightingSystem(photo=tmp_path / "a.png", right=tmp_path / "b.png",
                            calibration=_calib_txt(tmp_path / "calib.txt"))


def test_ground_truth_is_only_the_motorcycle_s(tmp_path, pair):
    im0, im1, calib = _write_pair(tmp_path, pair)
    with pytest.raises(ValueError, match="only for photo = 'motorcycle'"):
        PhotoLightingSystem(photo=im0, disparity="ground-truth", calibration=calib)
