"""Pictures and animations of double pendulums (the paper's fig. 14 thumbnails).

A *thumbnail* (128×100) and a *full* image (256×200) show the final state of the
pendulum with the trail of the lower bob over the last ``trail`` seconds, fading towards
the past; the *animation* is the whole run at ``fps`` frames per second, 128×100 per
frame, with a one-second trail, stored as one sprite sheet per entry
(``designgallery.media.write_animation``). *Stage* thumbnails (paper §4.3's "thumbnails from
different stages") are the thumbnail drawn at :data:`STAGE_FRACTIONS` of the run: ``start``
(T/8), ``middle`` (T/2) and ``end`` (the thumbnail itself), each with its own trail.

Drawing is a small compiled rasteriser: every primitive (rod, trail segment, bob, pivot)
is drawn with analytic coverage ``clip(half_width + ½ − distance, 0, 1)`` from each pixel
centre to the segment or disc, which antialiases without supersampling, and only the
pixels in each primitive's bounding box are visited. Frames are drawn in parallel
(``prange``). All pendulums share one scale, set by the longest pendulum the space
allows, so sizes compare across the gallery; the attachment point is the image centre.
"""
from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from numba import njit, prange

from ...media import write_animation, write_png

__all__ = ["render_media", "draw_frames", "world_to_pixel", "STAGE_FRACTIONS"]

#: stage name → the fraction of the run its thumbnail shows (the last stage is the thumbnail)
STAGE_FRACTIONS = {"start": 0.125, "middle": 0.5, "end": 1.0}

# A dark ground like the viewer's (overlapping thumbnails on the map stay legible).
BACKGROUND = np.array([24.0, 26.0, 31.0])
ROD = np.array([222.0, 222.0, 228.0])
BOB1 = np.array([80.0, 145.0, 255.0])
BOB2 = np.array([255.0, 105.0, 65.0])
TRAIL = np.array([255.0, 135.0, 80.0])


@njit(cache=True, inline="always")
def _blend_pixel(img, i, j, col, c):
    for k in range(3):
        img[i, j, k] += (col[k] - img[i, j, k]) * c


@njit(cache=True)
def _segment(img, x0, y0, x1, y1, hw, col, alpha):
    h, w, _ = img.shape
    i0 = max(0, int(math.floor(min(y0, y1) - hw - 1)))
    i1 = min(h - 1, int(math.ceil(max(y0, y1) + hw + 1)))
    j0 = max(0, int(math.floor(min(x0, x1) - hw - 1)))
    j1 = min(w - 1, int(math.ceil(max(x0, x1) + hw + 1)))
    dx = x1 - x0
    dy = y1 - y0
    L2 = dx * dx + dy * dy
    for i in range(i0, i1 + 1):
        py = i + 0.5
        for j in range(j0, j1 + 1):
            px = j + 0.5
            t = 0.0
            if L2 > 0.0:
                t = ((px - x0) * dx + (py - y0) * dy) / L2
                t = min(1.0, max(0.0, t))
            ex = px - (x0 + t * dx)
            ey = py - (y0 + t * dy)
            c = hw + 0.5 - math.sqrt(ex * ex + ey * ey)
            if c > 0.0:
                _blend_pixel(img, i, j, col, min(c, 1.0) * alpha)


@njit(cache=True)
def _disc(img, cx, cy, rad, col):
    h, w, _ = img.shape
    for i in range(max(0, int(cy - rad - 1)), min(h, int(cy + rad + 2))):
        for j in range(max(0, int(cx - rad - 1)), min(w, int(cx + rad + 2))):
            ex = j + 0.5 - cx
            ey = i + 0.5 - cy
            c = rad + 0.5 - math.sqrt(ex * ex + ey * ey)
            if c > 0.0:
                _blend_pixel(img, i, j, col, min(c, 1.0))


@njit(cache=True, parallel=True)
def draw_frames(pts, ends, trail_len, rad1, rad2, lw, h, w, bg, rod, bob1, bob2, trail):
    """Draw one frame per entry of ``ends``.

    Parameters
    ----------
    pts : float array (T, 4)
        Pixel coordinates ``x1, y1, x2, y2`` of the bobs per sample (the attachment
        point is the image centre).
    ends : int array (F,)
        Sample index shown by each frame.
    trail_len : int
        Samples of lower-bob trail behind each frame (opacity rising from 0.12 to 0.9).
    rad1, rad2, lw : float
        Bob radii and rod half-width (px).
    h, w : int
        Frame size (px).
    bg, rod, bob1, bob2, trail : float arrays (3,)
        Colours (sRGB 0–255).

    Returns
    -------
    uint8 array (F, h, w, 3)
    """
    F = ends.shape[0]
    out = np.empty((F, h, w, 3), np.uint8)
    cx = 0.5 * w
    cy = 0.5 * h
    for f in prange(F):
        img = np.empty((h, w, 3))
        for i in range(h):
            for j in range(w):
                for k in range(3):
                    img[i, j, k] = bg[k]
        e = ends[f]
        s = max(0, e - trail_len)
        n = e - s
        for q in range(s, e):
            a = 0.12 + 0.78 * (q - s + 1) / n
            _segment(img, pts[q, 2], pts[q, 3], pts[q + 1, 2], pts[q + 1, 3], 0.45 * lw, trail, a)
        _segment(img, cx, cy, pts[e, 0], pts[e, 1], lw, rod, 1.0)
        _segment(img, pts[e, 0], pts[e, 1], pts[e, 2], pts[e, 3], lw, rod, 1.0)
        _disc(img, cx, cy, 1.2 * lw / 0.6, rod)
        _disc(img, pts[e, 0], pts[e, 1], rad1, bob1)
        _disc(img, pts[e, 2], pts[e, 3], rad2, bob2)
        for i in range(h):
            for j in range(w):
                for k in range(3):
                    v = img[i, j, k]
                    out[f, i, j, k] = np.uint8(min(255.0, max(0.0, v + 0.5)))
    return out


def world_to_pixel(traj, r1, r2, reach, h, w):
    """Bob positions of ``traj`` (T, 4) in pixel coordinates (T, 4): x1, y1, x2, y2.

    The attachment point is the image centre, y grows downwards, and ``reach`` metres
    (the longest possible pendulum) map to 47 % of the image height.
    """
    s = 0.47 * h / reach
    th1, th2 = traj[:, 0], traj[:, 1]
    x1 = r1 * np.sin(th1)
    y1 = -r1 * np.cos(th1)
    x2 = x1 + r2 * np.sin(th2)
    y2 = y1 - r2 * np.cos(th2)
    return np.column_stack([0.5 * w + s * x1, 0.5 * h - s * y1, 0.5 * w + s * x2, 0.5 * h - s * y2])


def _radii(m1, m2, h):
    k = h / 100.0
    return k * (1.1 + 0.9 * m1 ** (1 / 3)), k * (1.1 + 0.9 * m2 ** (1 / 3)), 0.6 * k


def _stages(pool, pending, folder, eid, pts, n_frames, draw, cols, thumb_path) -> dict:
    """Write the stage thumbnails other than the last (which is the thumbnail); their records."""
    *drawn, last = STAGE_FRACTIONS
    ends = [min(n_frames - 1, max(0, int(round(f * (n_frames - 1))))) for f in STAGE_FRACTIONS.values()]
    n_trail, a, b, lw, h, w = draw
    imgs = draw_frames(pts, np.array(ends[:-1]), n_trail, a, b, lw, h, w, *cols)
    out = {}
    for name, img in zip(drawn, imgs):
        path = folder / f"{eid}.{name}.png"
        pending.append(pool.submit(write_png, path, img))
        out[name] = f"media/{path.name}"
    out[last] = thumb_path
    return out


def render_media(system, X, folder: Path, ids, progress=None, thumb=(128, 100), full=(256, 200),
                 anim=(128, 100)) -> list[dict]:
    """Write ``<id>.thumb.png``, ``<id>.full.png`` and ``<id>.anim.png`` for each row of ``X``.

    Returns the gallery-format media records (paths relative to the gallery folder).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if len(ids) != X.shape[0]:
        raise ValueError(f"pendulum render: {X.shape[0]} input vectors but {len(ids)} ids")
    traj, t = system.trajectory(X, every=1)
    reach = float(system.space["r1"].high + system.space["r2"].high)
    dt = system.dt
    n_trail = max(1, int(round(system.trail / dt)))
    every_frame = max(1, int(round(1.0 / (system.fps * dt))))
    fps = 1.0 / (every_frame * dt)
    frame_ends = np.arange(0, traj.shape[1], every_frame)
    anim_trail = max(1, int(round(1.0 / dt)))
    cols = (BACKGROUND, ROD, BOB1, BOB2, TRAIL)
    out = []
    # Frames are drawn here (compiled, parallel over frames); PNG encoding, which releases
    # the GIL inside zlib, overlaps in two writer threads.
    with ThreadPoolExecutor(max_workers=2) as pool:
        pending = []
        for n, (x, eid) in enumerate(zip(X, ids)):
            r1, r2, m1, m2 = x[:4]
            finite = bool(np.all(np.isfinite(traj[n])))
            T = traj[n] if finite else np.zeros_like(traj[n])
            rec = {}
            last = np.array([T.shape[0] - 1])
            for kind, (w, h) in (("thumb", thumb), ("full", full)):
                pts = world_to_pixel(T, r1, r2, reach, h, w)
                a, b, lw = _radii(m1, m2, h)
                img = draw_frames(pts, last, n_trail, a, b, lw, h, w, *cols)[0]
                path = folder / f"{eid}.{kind}.png"
                pending.append(pool.submit(write_png, path, img))
                rec[kind] = f"media/{path.name}"
                if kind == "thumb":
                    rec["stages"] = _stages(pool, pending, folder, eid, pts, T.shape[0],
                                            (n_trail, a, b, lw, h, w), cols, rec["thumb"])
            w, h = anim
            pts = world_to_pixel(T, r1, r2, reach, h, w)
            a, b, lw = _radii(m1, m2, h)
            frames = draw_frames(pts, frame_ends, anim_trail, a, b, lw, h, w, *cols)
            path = folder / f"{eid}.anim.png"
            cols_sheet = max(1, min(len(frame_ends), 4096 // w))
            rec["animation"] = {"path": f"media/{path.name}", "frames": int(len(frame_ends)), "fps": float(fps),
                                "columns": cols_sheet, "width": int(w), "height": int(h)}
            pending.append(pool.submit(write_animation, path, frames, fps, cols_sheet))
            rec["detail"] = {"rod lengths (m)": [round(float(r1), 3), round(float(r2), 3)],
                             "bob masses (kg)": [round(float(m1), 3), round(float(m2), 3)],
                             "simulated (s)": system.duration}
            if not finite:
                rec["detail"]["note"] = "the simulation became non-finite; the picture is blank"
            out.append(rec)
            while len(pending) > 8:          # bound the frames held in memory
                pending.pop(0).result()
            if callable(progress):
                progress(n + 1, len(ids))
        for f in pending:
            f.result()
    return out
