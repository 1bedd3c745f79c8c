"""Synthetic gallery folders for the viewer's tests, benchmark and screenshots.

Media are written with :mod:`designgallery.media` and gallery.json with
:meth:`designgallery.gallery.Gallery.write` (which validates), without the dispersion or
arrangement code. Pictures are analytic, so what the browser shows can be predicted in Python:

- :func:`hierarchy_gallery`: ``sum(w**j, j=1..h)`` spotlights on a floor plane (the light
  design system of the paper's §2), arranged as a complete w-ary tree whose children sit
  near their parent; every entry has linear-light media for the palette.
- :func:`map_gallery`: swinging pendulums (§4.1) at 2-D map coordinates, with sprite-sheet
  animations, full-size images, a detail picture (a transfer-function-like plot, fig. 3) and
  detail key/values; optionally thumbnails at three stages of the swing (start, middle,
  end), the grid layout (cells from :func:`designgallery.arrangement.grid_json`) and, by
  default, the thumbnail sheets a build writes (:mod:`designgallery._atlas`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import media

__all__ = ["spotlight", "hierarchy_gallery", "map_gallery", "STAGES"]


def spotlight(width: int, height: int, cx: float, cy: float, z: float, cone: float,
              colour) -> np.ndarray:
    """Irradiance on the floor ``z = 0`` from a downward spotlight at ``(cx, cy, z)``.

    The floor spans [0, 1.28] × [0, 1] (aspect 512:400), rows top to bottom. Irradiance is
    ``cos³θ / z²`` (inverse square times the cosine at the floor times the cosine of the
    emitted direction) times a smooth cone falloff ``smoothstep(cone, 0.8·cone, θ)``.

    Returns
    -------
    (height, width, 3) float32 linear radiance.
    """
    xs = (np.arange(width) + 0.5) / width * 1.28
    ys = (np.arange(height) + 0.5) / height
    dx = xs[None, :] - cx
    dy = ys[:, None] - cy
    r2 = dx * dx + dy * dy + z * z
    cos = z / np.sqrt(r2)
    theta = np.arccos(np.clip(cos, -1, 1))
    t = np.clip((cone - theta) / (0.2 * cone), 0, 1)
    fall = t * t * (3 - 2 * t)
    e = cos**3 / (z * z) * fall * 0.05
    return (e[:, :, None] * np.asarray(colour, float)[None, None, :]).astype(np.float32)


def _write_json(folder: Path, doc: dict) -> None:
    """Write through the format's own writer (it validates), as any producer should."""
    from ..gallery import Gallery
    Gallery.write(folder, **{k: doc[k] for k in ("title", "system", "entries", "arrangement",
                                                 "trace", "provenance") + ("atlas",) * ("atlas" in doc)})


def _trace(n: int, rng) -> dict:
    ev = [int(n * k) for k in range(1, 21)]
    mn = np.cumsum(rng.uniform(0.0, 1.0, 20)) / 20 * 0.4 + 0.05
    mean = mn * 2.2 + 0.1
    return {"evaluations": ev, "min_nn": mn.round(4).tolist(), "mean_nn": mean.round(4).tolist()}


def hierarchy_gallery(folder, *, branching: int = 8, height: int = 3, size=(64, 50),
                      linear_size=None, linear_levels=None, full: bool = True,
                      seed: int = 0, title: str = "Spotlights (synthetic)") -> Path:
    """Write a hierarchy gallery of ``sum(branching**j)`` spotlights; returns the folder.

    Parameters
    ----------
    size : (width, height)
        of the medium and full PNGs (thumbnails are half of it).
    linear_size : (width, height) or None
        of the linear-light images (default: ``size``).
    linear_levels : set of int or None
        only entries at these tree levels (0 = the top row) get linear media (None: all).
    full : bool
        also write full-size PNGs.
    """
    folder = Path(folder)
    md = folder / "media"
    md.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    w, h = size
    lw, lh = linear_size or size
    entries, params, levels = [], [], []

    def make(parent, level):
        nodes = []
        for _ in range(branching):
            if parent is None:
                p = dict(cx=rng.uniform(0.15, 1.13), cy=rng.uniform(0.15, 0.85),
                         z=rng.uniform(0.35, 0.8), cone=rng.uniform(0.6, 1.2),
                         kelvin=rng.uniform(2500, 9000))
            else:
                s = 0.5 ** level
                p = dict(cx=float(np.clip(parent["cx"] + rng.normal(0, 0.25 * s), 0, 1.28)),
                         cy=float(np.clip(parent["cy"] + rng.normal(0, 0.2 * s), 0, 1)),
                         z=float(np.clip(parent["z"] * np.exp(rng.normal(0, 0.2)), 0.2, 0.8)),
                         cone=float(np.clip(parent["cone"] + rng.normal(0, 0.1), 0.4, 1.2)),
                         kelvin=float(np.clip(parent["kelvin"] + rng.normal(0, 600), 2000, 10000)))
            idx = len(params)
            params.append(p)
            levels.append(level)
            node = {"entry": idx, "children": []}
            nodes.append(node)
            if level + 1 < height:
                node["children"] = make(p, level + 1)
        return nodes

    roots = make(None, 0)
    from ._colour import kelvin_to_rgb
    for i, p in enumerate(params):
        eid = f"e{i:04d}"
        colour = kelvin_to_rgb(p["kelvin"])
        img = spotlight(w, h, p["cx"], p["cy"], p["z"], p["cone"], colour)
        rec = {"thumb": f"media/{eid}.thumb.png", "medium": f"media/{eid}.medium.png"}
        media.write_png(md / f"{eid}.medium.png", media.tonemap(img))
        media.write_png(md / f"{eid}.thumb.png", media.tonemap(img[::2, ::2]))
        if full:
            rec["full"] = f"media/{eid}.full.png"
            media.write_png(md / f"{eid}.full.png", media.tonemap(img))
        if linear_levels is None or levels[i] in linear_levels:
            lin = img if (lw, lh) == (w, h) else spotlight(lw, lh, p["cx"], p["cy"], p["z"],
                                                          p["cone"], colour)
            rec["linear"] = {"path": f"media/{eid}.full.f16.gz",
                             **media.write_linear(md / f"{eid}.full.f16.gz", lin)}
        entries.append({"id": eid, "input": {k: round(float(v), 5) for k, v in p.items()},
                        "output": [round(float(v), 5) for v in img[::h // 4, ::w // 4, 1].ravel()],
                        "media": rec, "detail": {"peak": round(float(img.max()), 4)}})

    def to_ids(nodes):
        return [{"entry": f"e{n['entry']:04d}", "children": to_ids(n["children"])} for n in nodes]

    doc = {
        "schema": "designgallery/gallery", "version": 1, "title": title,
        "system": {"name": "spotlights", "options": {},
                   "space": [{"name": "cx", "kind": "real", "low": 0, "high": 1.28, "log": False},
                             {"name": "cy", "kind": "real", "low": 0, "high": 1, "log": False},
                             {"name": "z", "kind": "real", "low": 0.2, "high": 0.8, "log": False},
                             {"name": "cone", "kind": "real", "low": 0.4, "high": 1.2,
                              "log": False},
                             {"name": "kelvin", "kind": "real", "low": 2000, "high": 10000,
                              "log": False}],
                   "output_names": [f"px{k}" for k in range(len(entries[0]["output"]))],
                   "metric": "euclidean",
                   "media_kinds": ["thumb", "medium", "full", "linear"], "palette": True},
        "entries": entries,
        "arrangement": {"kind": "hierarchy", "branching": branching, "height": height,
                        "roots": to_ids(roots), "cut_cost": 1.0, "random_cut_cost": 2.0},
        "trace": _trace(len(entries), rng),
        "provenance": {"config": {"generator": "designgallery.viewer._sample"}, "seed": seed,
                       "versions": {}, "timings": {}, "created": "2026-12-12T00:00:00Z",
                       "parent": None},
    }
    _write_json(folder, doc)
    return folder


def _pendulum_frames(length, theta0, damping, frames, w, h, hue):
    """Frames ``(t, h, w, 3)`` uint8 of a damped pendulum; also the bob's path."""
    t = np.arange(frames) / frames * 4.0
    theta = theta0 * np.exp(-damping * t) * np.cos(np.sqrt(9.81 / length) * t)
    px, py = w / 2, h * 0.15
    L = length * h * 0.6
    bx = px + L * np.sin(theta)
    by = py + L * np.cos(theta)
    yy, xx = np.mgrid[0:h, 0:w]
    out = np.empty((frames, h, w, 3), np.uint8)
    out[:] = 28
    col = np.array(hue) * 255
    for k in range(frames):  # frames of one small animation; vectorised over pixels
        d2 = (xx - bx[k]) ** 2 + (yy - by[k]) ** 2
        # the rod: distance to the segment pivot→bob
        ux, uy = bx[k] - px, by[k] - py
        s = np.clip(((xx - px) * ux + (yy - py) * uy) / (ux * ux + uy * uy), 0, 1)
        rod = ((xx - px - s * ux) ** 2 + (yy - py - s * uy) ** 2) < 1.0
        out[k][rod] = 150
        out[k][d2 < (0.06 * h) ** 2] = col
    return out, bx, by


def _detail_picture(a: float, b: float, w: int = 160, h: int = 80) -> np.ndarray:
    """A transfer-function-like plot (opacity ramp and a colour band), as in fig. 3."""
    img = np.full((h, w, 3), 240, np.uint8)
    x = np.linspace(0, 1, w)
    opacity = 1 / (1 + np.exp(-(x - a) * 18 * b))
    rows = np.clip(((1 - opacity) * (h - 20)).astype(int) + 2, 0, h - 19)
    for dy in (0, 1):
        img[rows + dy, np.arange(w)] = (20, 20, 20)
    band = np.stack([x, np.full(w, a), 1 - x], -1) * 255
    img[h - 14:h - 2] = band[None].astype(np.uint8)
    return img


STAGES = ("start", "middle", "end")


def map_gallery(folder, *, n: int = 40, size=(128, 100), thumb=(64, 50), frames: int = 24,
                fps: float = 12.0, seed: int = 1, title: str = "Pendulums (synthetic)",
                stages: bool = False, grid: bool = False, layout: str | None = None,
                atlas: bool = True) -> Path:
    """Write a map gallery of ``n`` animated pendulums; returns the folder.

    ``stages``: also thumbnails of the first, middle and last frame (:data:`STAGES`);
    ``grid``: also ``arrangement.grid``; ``layout``: the arrangement's initial layout;
    ``atlas``: write the thumbnail sheets (as a build does).
    """
    folder = Path(folder)
    md = folder / "media"
    md.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    w, h = size
    tw, th = thumb
    entries, coords = [], {}
    for i in range(n):
        eid = f"p{i:03d}"
        length = float(rng.uniform(0.3, 1.2))
        theta0 = float(rng.uniform(0.3, 1.4))
        damping = float(rng.uniform(0.0, 0.6))
        hue = np.array([0.4 + 0.6 * theta0 / 1.4, 0.4 + 0.5 * length / 1.2, 1 - damping])
        fr, bx, by = _pendulum_frames(length, theta0, damping, frames, w, h, hue)
        still = fr[-1].copy()
        for k in range(max(0, frames - 8), frames):       # trail of the bob (§4.1 thumbnails)
            yi, xi = int(np.clip(by[k], 0, h - 1)), int(np.clip(bx[k], 0, w - 1))
            still[max(0, yi - 1):yi + 1, max(0, xi - 1):xi + 1] = (255, 220, 80)
        media.write_png(md / f"{eid}.full.png", still)
        media.write_png(md / f"{eid}.thumb.png", still[::h // th, ::w // tw][:th, :tw])
        stage_rec = {}
        for name, k in zip(STAGES, (0, frames // 2, frames - 1)) if stages else ():
            stage_rec[name] = f"media/{eid}.{name}.png"
            media.write_png(md / f"{eid}.{name}.png", fr[k][::h // th, ::w // tw][:th, :tw])
        media.write_png(md / f"{eid}.detail.png", _detail_picture(theta0 / 1.4, 0.5 + damping))
        anim = media.write_animation(md / f"{eid}.anim.png", fr, fps=fps, columns=8)
        entries.append({
            "id": eid,
            "input": {"length": round(length, 4), "theta0": round(theta0, 4),
                      "damping": round(damping, 4), "bob": ["small", "large"][i % 2]},
            "output": [round(length, 4), round(theta0, 4), round(damping, 4)],
            "media": {"thumb": f"media/{eid}.thumb.png", "full": f"media/{eid}.full.png",
                      "animation": {"path": f"media/{eid}.anim.png", **anim},
                      "detail": f"media/{eid}.detail.png",
                      **({"stages": stage_rec} if stages else {})},
            "detail": {"energy": round(9.81 * length * (1 - np.cos(theta0)), 4),
                       "period_s": round(2 * np.pi * np.sqrt(length / 9.81), 4)},
        })
        coords[eid] = [round(theta0 * 2 - 1.4 + rng.normal(0, 0.05), 4),
                       round(length * 2 - 1.5 + damping, 4)]
    doc = {
        "schema": "designgallery/gallery", "version": 1, "title": title,
        "system": {"name": "pendulum-sample", "options": {},
                   "space": [{"name": "length", "kind": "real", "low": 0.3, "high": 1.2,
                              "log": False},
                             {"name": "theta0", "kind": "real", "low": 0.3, "high": 1.4,
                              "log": False},
                             {"name": "damping", "kind": "real", "low": 0.0, "high": 0.6,
                              "log": False},
                             {"name": "bob", "kind": "choice", "options": ["small", "large"]}],
                   "output_names": ["length", "theta0", "damping"], "metric": "euclidean",
                   "media_kinds": ["thumb", "full", "animation", "detail"], "palette": False,
                   **({"stages": list(STAGES)} if stages else {})},
        "entries": entries,
        "arrangement": {"kind": "map", "on": "outputs", "coords": coords, "stress": 0.05},
        "trace": _trace(n, rng),
        "provenance": {"config": {"generator": "designgallery.viewer._sample"}, "seed": seed,
                       "versions": {}, "timings": {}, "created": "2026-12-12T00:00:00Z",
                       "parent": None},
    }
    if grid:
        from ..arrangement import grid_json
        doc["arrangement"]["grid"] = grid_json(list(coords), list(coords.values()))
    if layout:
        doc["arrangement"]["layout"] = layout
    if atlas:
        from .._atlas import write_atlases
        doc["atlas"] = write_atlases(folder, entries, STAGES if stages else ())
    _write_json(folder, doc)
    return folder
