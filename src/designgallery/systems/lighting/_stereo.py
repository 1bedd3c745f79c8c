"""Disparity from a rectified stereo pair: semi-global matching, a left-right check, hole filling.

The photo system's proxy is reconstructed from the photographs, as the paper's §2.4 did from
its views, not read from a data set's ground truth. The matcher is OpenCV's semi-global
matching (Hirschmüller, PAMI 2008; ``cv2.StereoSGBM``, full 8-path mode): block costs on a
``block_size`` window, aggregated along 8 scanline directions with the smoothness penalties
P1 (disparity change of 1) and P2 (larger jumps), a uniqueness test and sub-pixel
interpolation (1/16 px). Two matchers run — left view as reference, and the mirrored pair
for the right view as reference — and a left pixel is kept only where the two agree within
``lr_tolerance`` px (the left-right consistency check: it removes occlusions and mismatches).
Both views are padded on the side OpenCV leaves unmatched (the first ``numDisparities``
columns), so pixels near the image borders whose match lies in the other view are matched
too (what that gains is in ``docs/systems/lighting-system-notes.md``).
Holes are filled along the scanline with the smaller (farther) of the nearest kept
disparities to the left and to the right, since most holes are regions the right camera
cannot see, which belong to the background.

Calibration follows the Middlebury 2014 ``calib.txt`` convention: focal length ``f`` and
principal point ``cx``, ``cy`` (pixels) of the left camera, ``doffs`` (the right principal
point's x minus the left's, pixels) and ``baseline``; depth ``Z = f · baseline / (d + doffs)``.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["read_calibration", "check_calibration", "check_pair", "sgbm_disparity", "lr_checked", "fill_holes",
           "bad_pixel_rate"]


def read_calibration(path) -> dict:
    """A Middlebury 2014 ``calib.txt`` (``cam0=[f 0 cx; 0 f cy; 0 0 1]``, ``doffs``,
    ``baseline`` in millimetres, ``width``, ``height``, ``ndisp``) as the photo system's
    calibration dict: ``f``, ``cx``, ``cy``, ``doffs`` (pixels), ``baseline`` (metres) and,
    where given, ``width``, ``height``, ``ndisp``."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"calibration file {path} does not exist")
    kv = {}
    for line in path.read_text(errors="replace").splitlines():
        if "=" in line:
            k, v = line.split("=", 1)
            kv[k.strip()] = v.strip()
    try:
        cam0 = [float(x) for x in re.split(r"[\s;\[\]]+", kv["cam0"]) if x]
        cal = {"f": cam0[0], "cx": cam0[2], "cy": cam0[5], "doffs": float(kv["doffs"]),
               "baseline": float(kv["baseline"]) / 1000.0}
        for k in ("width", "height", "ndisp"):
            if k in kv:
                cal[k] = int(float(kv[k]))
    except (KeyError, IndexError, ValueError):
        raise ValueError(f"calibration file {path} is not in the Middlebury calib.txt format "
                         f"(cam0=[f 0 cx; 0 f cy; 0 0 1], doffs=, baseline= in mm)") from None
    return cal


def check_calibration(cal: dict, shape, *, stereo: bool, where: str = "calibration") -> dict:
    """Check a calibration dict against an image of ``shape`` ``(h, w)``; return it with floats.

    ``f`` and (for a stereo pair or disparity map) ``baseline`` must be positive and finite,
    the principal point inside the image, ``doffs`` finite, and ``width``/``height``, where
    given, the image's. Raises ValueError with one sentence naming the key.
    """
    h, w = shape[:2]
    need = ("f", "cx", "cy") + (("baseline",) if stereo else ())
    missing = [k for k in need if cal.get(k) is None]
    if missing:
        raise ValueError(f"{where} needs {', '.join(missing)} "
                         f"(f, cx, cy in pixels{'; baseline in metres' if stereo else ''})")
    out = dict(cal)
    for k in need + (("doffs",) if stereo else ()):
        v = out.get(k, 0.0)
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{where} {k} must be a number, got {v!r}") from None
        if k in ("f", "baseline") and not (np.isfinite(v) and v > 0):
            unit = "metres" if k == "baseline" else "pixels"
            raise ValueError(f"{where} {k} must be a positive number of {unit}, got {v!r}")
        if not np.isfinite(v):
            raise ValueError(f"{where} {k} must be a finite number of pixels, got {v!r}")
        out[k] = v
    if not (-0.5 <= out["cx"] <= w - 0.5 and -0.5 <= out["cy"] <= h - 0.5):
        raise ValueError(f"{where}: the principal point ({out['cx']:g}, {out['cy']:g}) px lies outside the "
                         f"{w}×{h} photo; is the calibration for another image size?")
    for k, n in (("width", w), ("height", h)):
        if out.get(k) is not None and int(out[k]) != n:
            raise ValueError(f"{where} is for {out.get('width', '?')}×{out.get('height', '?')} images "
                             f"but the photo is {w}×{h}")
    return out


def check_pair(left: np.ndarray, right: np.ndarray, right_name="the right view") -> None:
    """A rectified pair is two images of one size; say so in one sentence if not."""
    if left.shape[:2] != right.shape[:2]:
        raise ValueError(f"{right_name} is {right.shape[1]}×{right.shape[0]} but the photo is "
                         f"{left.shape[1]}×{left.shape[0]}; a rectified stereo pair needs two images of one size")
    if min(left.shape[:2]) < 16:
        raise ValueError(f"the stereo pair is {left.shape[1]}×{left.shape[0]}; it needs at least 16×16 pixels")


def _cv2():
    try:
        import cv2
    except ImportError:
        raise ValueError("stereo reconstruction needs OpenCV: pip install opencv-python-headless "
                         "(it is in the [lighting] extra)") from None
    return cv2


def _matcher(cv2, num, block, channels):
    # P1/P2 as OpenCV's documentation suggests (8 and 32 × channels × block²); the speckle
    # filter is left to the left-right check, which removes the same islands and occlusions.
    return cv2.StereoSGBM_create(minDisparity=0, numDisparities=num, blockSize=block,
                                 P1=8 * channels * block * block, P2=32 * channels * block * block,
                                 disp12MaxDiff=-1, uniquenessRatio=10, speckleWindowSize=0, speckleRange=0,
                                 preFilterCap=63, mode=cv2.STEREO_SGBM_MODE_HH)


def sgbm_disparity(left, right, *, max_disparity: float | None = None, block_size: int = 3,
                   lr_tolerance: float = 1.0) -> np.ndarray:
    """Left-view disparity ``(h, w)`` float32 in pixels, NaN where the left-right check fails.

    Parameters
    ----------
    left, right : (h, w, 3) or (h, w) uint8
        A rectified pair (corresponding pixels on the same row; ``x_right = x_left − d``).
    max_disparity : float, optional
        The largest disparity searched (Middlebury's ``ndisp``); default a quarter of the width.
        Rounded up to a multiple of 16, as OpenCV needs.
    block_size : int
        Odd matching window side, pixels.
    lr_tolerance : float
        Largest |d_left(x) − d_right(x − d_left(x))| kept, pixels.
    """
    cv2 = _cv2()
    check_pair(left, right)
    nd = _num_disparities(max_disparity, left.shape[1])
    bs = int(block_size) | 1
    m = _matcher(cv2, nd, bs, 1 if np.ndim(left) == 2 else left.shape[2])
    return lr_checked(m.compute, left, right, nd, lr_tolerance)


def _num_disparities(max_disparity, w):
    nd = int(np.ceil(max_disparity)) if max_disparity else w // 4
    return max(16, min(16 * ((nd + 15) // 16), 16 * ((w - 1) // 16)))


def lr_checked(compute, left, right, nd: int, lr_tolerance: float = 1.0) -> np.ndarray:
    """Run an OpenCV matcher's ``compute`` (fixed-point disparities × 16, minDisparity 0,
    ``nd`` disparities) with the left and with the mirrored right view as reference, and keep
    the left pixels the two agree on within ``lr_tolerance`` px; NaN elsewhere."""
    left, right = np.ascontiguousarray(left), np.ascontiguousarray(right)
    w = left.shape[1]

    def match(a, b):
        # OpenCV leaves the first nd columns unmatched (their search range leaves the image):
        # pad them with the edge, so that every pixel whose match lies inside the other view
        # is matched; the padding's own matches are cut off again.
        pad = [(0, 0), (nd, 0)] + [(0, 0)] * (a.ndim - 2)
        d = compute(np.pad(a, pad, mode="edge"), np.pad(b, pad, mode="edge"))[:, nd:]
        return d.astype(np.float32) / 16.0

    dl = match(left, right)
    # The right view's disparity is the same matcher on the mirrored pair, mirrored back.
    dr = match(np.ascontiguousarray(right[:, ::-1]), np.ascontiguousarray(left[:, ::-1]))[:, ::-1]
    ok = dl >= 0                                        # OpenCV marks unmatched pixels (minDisparity − 1) · 16
    xr = np.arange(w)[None, :] - np.rint(np.where(ok, dl, 0)).astype(int)
    ok &= xr >= 0
    back = np.take_along_axis(dr, np.clip(xr, 0, w - 1), 1)
    ok &= (back >= 0) & (np.abs(dl - back) <= lr_tolerance)
    return np.where(ok, dl, np.nan).astype(np.float32)


def fill_holes(disp: np.ndarray) -> np.ndarray:
    """Fill NaN pixels along each row with the smaller of the nearest valid disparities to the
    left and to the right (the farther surface: holes are mostly occlusions, which belong to the
    background); a row with none takes the nearest valid pixel of the image."""
    from scipy import ndimage
    d = np.asarray(disp, np.float64)
    bad = ~np.isfinite(d)
    if bad.all():
        raise ValueError("the stereo matcher found no reliable disparity: are the two views a rectified pair "
                         "of one scene (left first)?")
    h, w = d.shape
    idx = np.where(~bad, np.arange(w)[None, :], -1)
    lft = np.maximum.accumulate(idx, axis=1)                            # nearest valid at or left of x
    rgt = np.minimum.accumulate(np.where(~bad, np.arange(w)[None, :], w)[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(h)[:, None]
    dl = np.where(lft >= 0, d[rows, np.clip(lft, 0, w - 1)], np.inf)
    dr = np.where(rgt < w, d[rows, np.clip(rgt, 0, w - 1)], np.inf)
    out = np.where(bad, np.minimum(dl, dr), d)
    still = ~np.isfinite(out)
    if still.any():
        ii = ndimage.distance_transform_edt(~np.isfinite(out), return_distances=False, return_indices=True)
        out = out[tuple(ii)]
    return out


def bad_pixel_rate(disp, truth, threshold: float) -> float:
    """Middlebury's bad-pixel rate: the fraction of pixels with finite ``truth`` where
    |disp − truth| > ``threshold`` px (a NaN ``disp`` counts as bad)."""
    truth = np.asarray(truth, float)
    ok = np.isfinite(truth)
    e = np.abs(np.asarray(disp, float)[ok] - truth[ok])
    return float(np.mean(~(e <= threshold)))
