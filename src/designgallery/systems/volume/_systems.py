"""The two volume-rendering Design Gallery systems of Marks et al. (1997, §3).

``ProteinSystem`` ("protein"): 23 inputs (an 8-point opacity polyline, low-pass filtered,
and 5 colour breakpoints), a density mapped to [0, 255], the polyline's axis warped by the
data's histogram. ``CTSystem`` ("ct"): 12 opacity heights at fixed positions inside four
tissue classes (HU thresholds, or found in the histogram when the values are not HU), in
standard colours. In both, the background (solvent, air around the body: at or below
``_histogram.fog_floor``) is transparent by construction, and the default opacity unit is a
quarter of the data's depth (``depth_unit``). Both output the YUV values of 8 pixels of
the rendered image (24 values, Euclidean, §3.1).

The mapping never ray-casts: the samples along the 8 output rays (table bin, diffuse and
specular factor per sample) are computed once per data set and camera, and an evaluation
builds the transfer-function tables and composites them (``_render.composite``). Full-size
images likewise precompute every pixel's samples once, then each image is look-ups and
compositing (``_render.composite_images``).
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from ...space import Real, Space
from .._base import System
from . import _mapping as M
from . import _render as R
from . import _histogram as H
from . import _transfer as TF
from ._loaders import load_volume

__all__ = ["VolumeSystem", "ProteinSystem", "CTSystem", "yuv", "choose_pixels"]


def _locate_data_file(data: str) -> str:
    """A path as given; a missing ``…/shared/data/REST`` is looked up under ``$DESIGNGALLERY_DATA``.

    The example configs name the real data as ``../shared/data/...`` (from a checkout next
    to ``shared/``); the same variable the tests use points elsewhere.
    """
    import os
    if data.startswith("synthetic:") or Path(data).exists() or "shared/data/" not in data.replace("\\", "/"):
        return data
    root = os.environ.get("DESIGNGALLERY_DATA")
    if root:
        alt = Path(root) / data.replace("\\", "/").split("shared/data/", 1)[1]
        if alt.exists():
            return str(alt)
    return data


def yuv(rgb: np.ndarray) -> np.ndarray:
    """BT.601 YUV of display RGB clipped to [0, 1]: ``(..., 3) → (..., 3)``."""
    c = np.clip(np.asarray(rgb, np.float64), 0.0, 1.0)
    y = 0.299 * c[..., 0] + 0.587 * c[..., 1] + 0.114 * c[..., 2]
    return np.stack([y, 0.492 * (c[..., 2] - y), 0.877 * (c[..., 0] - y)], axis=-1)


def choose_pixels(params: R.RenderParams, cam: dict, k: int = 8, stride: int = 5) -> np.ndarray:
    """Pick ``k`` output pixels whose rays cross the most varied data, spread over the image.

    Rays of a ``stride``-spaced grid of pixels are sampled; each is scored by the standard
    deviation of the data values along it. Among the top quarter of scores (rays crossing
    data at all), the best ray is taken first, then greedily the ray farthest (in image
    distance) from those already chosen (farthest-point sampling), so the pixels cover
    different parts of the image, as the paper's hand-chosen eight did.
    """
    w, h = cam["width"], cam["height"]
    stride = max(1, min(stride, min(w, h) // 16))  # at least a 16 × 16 grid of candidates
    r, c = np.mgrid[stride // 2:h:stride, stride // 2:w:stride]
    cand = np.stack([c.ravel(), r.ravel()], axis=1).astype(float)
    O, D = R.pixel_rays(cam, cand)
    starts, bins, _, _ = R.cast_samples(*params.args(), O, D)
    vals = params.lo + bins.astype(np.float64) / params.inv_w
    n = np.diff(starts)
    ids = np.repeat(np.arange(len(cand)), n)
    s1 = np.bincount(ids, vals, len(cand))
    s2 = np.bincount(ids, vals * vals, len(cand))
    with np.errstate(invalid="ignore", divide="ignore"):
        score = np.where(n > 1, np.sqrt(np.maximum(s2 / np.maximum(n, 1) - (s1 / np.maximum(n, 1)) ** 2, 0)), 0)
    ok = np.flatnonzero(score > 0)
    if len(ok) < k:
        raise ValueError(f"only {len(ok)} rays cross varied data; set the camera or the pixels by hand")
    pool = ok[score[ok] >= np.quantile(score[ok], 0.75)] if len(ok) >= 4 * k else ok
    chosen = [pool[np.argmax(score[pool])]]
    dmin = np.linalg.norm(cand[pool] - cand[chosen[0]], axis=1)
    for _ in range(k - 1):
        j = int(np.argmax(dmin))
        chosen.append(pool[j])
        dmin = np.minimum(dmin, np.linalg.norm(cand[pool] - cand[pool[j]], axis=1))
    return cand[chosen].astype(int)


def depth_unit(params: R.RenderParams, cam: dict, floor, fraction: float, grid: int = 32) -> float:
    """``fraction`` × the median length of data above ``floor`` along the rays that meet any.

    Rays of a ``grid × grid`` pixel grid of the camera are sampled; each sample above the
    floor counts one step of length. An opacity ``y`` per this unit then leaves a ray through
    the typical depth of data at ``y`` everywhere with transmittance ``(1 − y)^(1/fraction)``,
    so only the highest opacities saturate; per voxel (the old default), ``y`` ≥ 0.1 already
    made every such ray opaque at the data's first layer. Rounded to a power-of-two multiple
    of the step (in log scale), so that a step's opacity is square roots, not ``pow``.
    Falls back to the smallest voxel.
    """
    px = np.stack(np.meshgrid((np.arange(grid) + 0.5) * cam["width"] / grid,
                              (np.arange(grid) + 0.5) * cam["height"] / grid), -1).reshape(-1, 2) - 0.5
    O, D = R.pixel_rays(cam, px)
    starts, bins, _, _ = R.cast_samples(*params.args(), O, D)
    above = bins > (-1 if floor is None else (floor - params.lo) * params.inv_w)  # as the positions split
    ids = np.repeat(np.arange(len(px)), np.diff(starts))
    n = np.bincount(ids[above], minlength=len(px))
    n = n[n > 0]
    if not n.size:
        return float(params.sp.min())
    # a power-of-two multiple of the step, so a step's opacity is square roots (_transfer.halvings)
    return float(params.step * 2.0 ** max(0, round(math.log2(fraction * np.median(n)))))


class VolumeSystem(System):
    """Shared machinery: data, camera, output pixels, the precomputed samples, media."""

    media_kinds = ("thumb", "full", "detail")
    export_formats = ("json", "paraview")
    metric = "euclidean"
    scale = None

    _N_BINS = 1024

    def __init__(self, *, data, azimuth=30.0, elevation=20.0, distance=3.0, zoom=1.0, width=300, height=300,
                 up="z", pixels=None, thumb_size=100, step=None, n_bins=None, background=(0.0, 0.0, 0.0),
                 shading=(0.25, 0.75, 0.3, 20.0), opacity_unit=None, loader_options=None):
        if data is None:
            raise ValueError(f"{self.name}: the option 'data' (a volume file, DICOM folder or synthetic:NAME) is required")
        self._options = {"data": str(data), "azimuth": float(azimuth), "elevation": float(elevation),
                         "distance": float(distance), "zoom": float(zoom), "width": int(width),
                         "height": int(height), "up": str(up), "thumb_size": int(thumb_size),
                         "step": None if step is None else float(step),
                         "n_bins": int(n_bins or self._N_BINS), "background": [float(b) for b in background],
                         "shading": [float(s) for s in shading],
                         "opacity_unit": None if opacity_unit is None else float(opacity_unit),
                         "loader_options": dict(loader_options or {})}
        if not (int(width) >= 8 and int(height) >= 8 and int(thumb_size) >= 1 and float(zoom) > 0):
            raise ValueError(f"{self.name}: need width, height >= 8, thumb_size >= 1 and zoom > 0, got "
                             f"{width}, {height}, {thumb_size}, {zoom}")
        if pixels is not None:
            px = np.asarray(pixels, float)
            if px.shape != (8, 2) or np.any(px < 0) or np.any(px[:, 0] >= width) or np.any(px[:, 1] >= height):
                raise ValueError(f"{self.name}: 'pixels' must be 8 [column, row] pairs inside the "
                                 f"{width}x{height} image, got {pixels!r}")
            self._options["pixels"] = px.astype(int).tolist()
        self.output_names = [f"p{i}_{c}" for i in range(8) for c in "YUV"]
        # fig. 4 evolution, 256 entries (§3.4); 64 trials per mapping call keeps the
        # dispersion's own bookkeeping from dominating the ~10 µs evaluations
        self.defaults = {"method": "packing", "n": 256, "trials": 100_000, "batch": 64,
                         "arrangement": "map", "arrange_on": "media"}
        self._cache = None

    # -- state that is rebuilt after unpickling ------------------------------------------
    def __getstate__(self):
        d = dict(self.__dict__)
        d["_cache"] = None
        return d

    def _values(self, volume):
        """Map the file's values to the table domain; returns (data, lo, hi)."""
        raise NotImplementedError

    def _floor_value(self, volume, data, lo, hi):
        """The background floor in table units (None: none); see ``_histogram.fog_floor``."""
        raise NotImplementedError

    def _domain_ready(self, cache):
        """Called once the samples are cached, before the table rows' positions are computed."""

    #: the default opacity unit is this fraction of the median depth of data above the floor
    _DEPTH_FRACTION = 0.25

    def _prepare(self):
        if self._cache is not None:
            return self._cache
        o = self._options
        vol = load_volume(_locate_data_file(o["data"]), **o["loader_options"])
        data, lo, hi = self._values(vol)
        floor = self._floor_value(vol, data, lo, hi)
        ka, kd, ks, p = o["shading"]
        unit = o["opacity_unit"]
        cam_opts = dict(azimuth=o["azimuth"], elevation=o["elevation"], distance=o["distance"], zoom=o["zoom"],
                        width=o["width"], height=o["height"], up=o["up"])
        if unit is None:  # scaled to the data's depth as this camera sees it
            probe = R.RenderParams(data, vol.spacing, lo, hi, o["n_bins"], step=o["step"])
            unit = depth_unit(probe, R.orbit_camera(probe.ext, **cam_opts), floor, self._DEPTH_FRACTION)
        params = R.RenderParams(data, vol.spacing, lo, hi, o["n_bins"], step=o["step"], unit=unit,
                                ka=ka, kd=kd, ks=ks, shininess=p, background=o["background"])
        cam = R.orbit_camera(params.ext, **cam_opts)
        pixels = np.asarray(o["pixels"]) if "pixels" in o else choose_pixels(params, cam)
        Oo, Do = R.pixel_rays(cam, pixels)
        self._cache = {"volume": vol, "params": params, "camera": cam, "pixels": pixels, "rays": (Oo, Do),
                       "all_bins": np.arange(params.n_bins), "image_samples": None, "floor": floor}
        self._domain_ready(self._cache)
        # where all rows (for the plain path) fall on the transfer function, which are background
        self._cache["all_pos"] = all_pos = self._positions(self._cache["all_bins"], params)
        self._cache["background"] = self._background_rows(self._cache["all_bins"], all_pos)
        starts, bins, dif, spec = self._drop_background(R.cast_samples(*params.args(), Oo, Do))
        used = np.unique(bins).astype(np.int64)  # the table rows these rays can read
        compact = np.searchsorted(used, bins).astype(np.uint16)
        self._cache.update(samples=(starts, compact, dif, spec), used_bins=used, used_pos=self._positions(used, params))
        return self._cache

    def _drop_background(self, samples):
        """The samples without those in background rows, and each ray's count before.

        A background row's opacity is 0 for every input vector, and compositing a zero
        opacity adds exact zeros and leaves the transmittance as it is, so dropping them
        changes no pixel by a bit; they are most of the samples (the solvent, the air).
        """
        starts, bins, dif, spec = samples
        keep = ~self._cache["background"][bins]
        ids = np.repeat(np.arange(len(starts) - 1), np.diff(starts))
        n = np.bincount(ids[keep], minlength=len(starts) - 1)
        return np.r_[0, np.cumsum(n)].astype(np.int64), bins[keep], dif[keep], spec[keep]

    @property
    def volume(self):
        return self._prepare()["volume"]

    @property
    def pixels(self) -> np.ndarray:
        """The 8 output pixels ``(8, 2)`` as (column, row) of the full-size image."""
        return self._prepare()["pixels"]

    def _image_samples(self):
        c = self._prepare()
        if c["image_samples"] is None:
            cam = c["camera"]
            O, D = R.pixel_rays(cam, R.image_pixels(cam["width"], cam["height"]))
            full = R.cast_samples(*c["params"].args(), O, D)
            c["box"] = (np.diff(full[0]) > 0).reshape(cam["height"], cam["width"])
            c["image_samples"] = self._drop_background(full)
        return c["image_samples"]

    def box(self) -> np.ndarray:
        """Pixels ``(height, width)`` bool whose ray crosses the volume's box."""
        self._image_samples()
        return self._cache["box"]

    def footprint(self) -> np.ndarray:
        """Pixels ``(height, width)`` bool whose ray crosses data above the background floor.

        These are the pixels a transfer function can colour (the others show the background
        whatever the input vector): where "one colour over half of the pixels the volume
        covers" is measured.
        """
        c = self._prepare()
        starts = self._image_samples()[0]  # background samples are dropped: what is left is data
        return (np.diff(starts) > 0).reshape(c["camera"]["height"], c["camera"]["width"])

    def _background_rows(self, idx, pos) -> np.ndarray:
        """Which table rows ``idx`` are background (transparent by construction)."""
        raise NotImplementedError

    # -- transfer functions ------------------------------------------------------------
    def tables(self, X) -> np.ndarray:
        """Look-up tables ``(b, n_bins, 4)`` for a batch of input vectors."""
        raise NotImplementedError

    def _check(self, X) -> np.ndarray:
        X = np.ascontiguousarray(X, np.float64)
        if X.ndim != 2 or X.shape[1] != self.space.d:
            raise ValueError(f"{self.name}: expected input vectors of shape (b, {self.space.d}), got {X.shape}")
        return X

    # -- the mapping -------------------------------------------------------------------
    def _positions(self, idx, params) -> tuple:
        """Per-row constants of the table rows ``idx`` (``_transfer.*_positions``)."""
        raise NotImplementedError

    def _tf_args(self) -> tuple:
        """The transfer-function arguments of this system's ``_mapping`` kernels (after the positions)."""
        raise NotImplementedError

    def map(self, X) -> np.ndarray:
        """YUV of the 8 output pixels ``(b, 24)``, by table look-ups on precomputed samples."""
        X = self._check(X)
        c = self._prepare()
        p = c["params"]
        return self._fast(X, *c["used_pos"], *self._tf_args(), *c["samples"], p.t_min, p.background)

    def map_plain(self, X) -> np.ndarray:
        """The same mapping by casting the 8 rays afresh for every input (the baseline)."""
        X = self._check(X)
        c = self._prepare()
        p = c["params"]
        O, D = c["rays"]
        return self._plain(X, *c["all_pos"], *self._tf_args(), *p.args(), O, D, p.t_min, p.background)

    def images(self, X, *, plain: bool = False) -> np.ndarray:
        """Full-size images ``(b, height, width, 3)`` float32 display RGB (not clipped)."""
        X = self._check(X)
        c = self._prepare()
        p, cam = c["params"], c["camera"]
        tabs = self.tables(X)
        if plain:
            O, D = R.pixel_rays(cam, R.image_pixels(cam["width"], cam["height"]))
            rgb = R.cast_composite_images(tabs, *p.args(), O, D, p.t_min, p.background)
        else:
            rgb = R.composite_images(tabs, *self._image_samples(), p.t_min, p.background)
        return rgb.reshape(len(X), cam["height"], cam["width"], 3)

    # -- media -------------------------------------------------------------------------
    def render(self, X, folder: Path, ids: Sequence[str], progress=None) -> list[dict]:
        from PIL import Image

        from ._detail import detail_image
        X = self._check(X)
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        ts = self._options["thumb_size"]
        records = []
        feats = self._prepare().setdefault("features", {})
        for s in range(0, len(X), 32):
            imgs = self.images(X[s:s + 32])
            for row, f in zip(X[s:s + 32], self._features(imgs)):  # kept for arrangement_features
                feats[row.tobytes()] = f
            for j, img in enumerate(imgs):
                i = s + j
                eid = ids[i]
                im8 = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
                full = Image.fromarray(im8)
                full.save(folder / f"{eid}.full.png", compress_level=1)
                full.resize((ts, max(1, round(ts * im8.shape[0] / im8.shape[1]))), Image.BOX).save(
                    folder / f"{eid}.thumb.png", compress_level=1)
                detail_image(self, X[i]).save(folder / f"{eid}.detail.png", compress_level=1)
                records.append({"thumb": f"media/{eid}.thumb.png", "full": f"media/{eid}.full.png",
                                "detail": f"media/{eid}.detail.png"})
                if progress:
                    progress(i + 1, len(X))
        return records

    def arrangement_features(self, media_folder, X) -> np.ndarray:
        """YUV of the full-size images, box-filtered 4×4 (§3.3: arrange on full images).

        Taken from the float images ``render`` made in this process (no PNG rounding), or
        re-rendered from ``X`` with the fast path where it ran elsewhere (worker processes).
        """
        X = self._check(X)
        known = self._prepare().get("features", {})
        out = [known.get(row.tobytes()) for row in X]
        todo = [i for i, f in enumerate(out) if f is None]
        for s in range(0, len(todo), 32):
            idx = todo[s:s + 32]
            for i, f in zip(idx, self._features(self.images(X[idx]))):
                out[i] = f
        return np.stack(out)

    @staticmethod
    def _features(imgs) -> np.ndarray:
        # YUV is linear after the clip, so average the clipped RGB first (16× less work)
        c = np.clip(imgs, 0.0, 1.0)
        b, h, w, _ = c.shape
        h4, w4 = h // 4, w // 4
        c = c[:, :h4 * 4, :w4 * 4].reshape(b, h4, 4, w4, 4, 3).mean(axis=(2, 4), dtype=np.float64)
        return yuv(c).reshape(b, -1)

    # -- export ------------------------------------------------------------------------
    def to_file_units(self, v) -> np.ndarray:
        """Table-domain values → the data file's own values (for exports)."""
        raise NotImplementedError

    def transfer_function(self, x) -> dict:
        """The transfer function of one input vector as control points in file units."""
        raise NotImplementedError

    def export(self, x, fmt: str = "json") -> tuple[str, bytes]:
        """``"json"``: the input vector and its transfer function; ``"paraview"``: a preset."""
        from ._paraview import to_paraview
        x = np.asarray(x, float).ravel()
        tf = self.transfer_function(x)
        if fmt == "json":
            rec = {"system": self.name, "data": self._options["data"],
                   "opacity_unit_distance": self._prepare()["params"].unit,
                   "input": self.space.to_dicts(x[None])[0], "transfer_function": tf}
            return ".json", json.dumps(rec, indent=2).encode()
        if fmt == "paraview":
            return ".paraview.json", json.dumps(to_paraview(tf, name=f"designgallery {self.name}"), indent=2).encode()
        raise ValueError(f"{self.name} exports {', '.join(self.export_formats)}, not {fmt!r}")


class ProteinSystem(VolumeSystem):
    """Opacity and colour transfer functions for a protein density (paper §3.1).

    Parameters (keyword-only)
    -------------------------
    data : str
        Any supported volume file (``.vtk``, ``.nhdr``, ``.mrc``, a ``.pdb``/``.cif``
        model → simulated density, …) or ``synthetic:molecule``.
    window : (lo, hi) or None
        Data values mapped linearly to [0, 255] (clipped outside). Default: integer data
        within [0, 255] (such as ironProt) are left as they are; other data go from their
        minimum to their 99.99th percentile (the few voxels above saturate), so that a few
        sharp heavy-atom peaks do not squeeze the rest of a density into a few levels.
    lowpass : int
        Half-width, in data units of [0, 255], of the triangle filter on the opacity polyline.
    azimuth, elevation, distance, zoom, width, height, up
        The orbit camera (``_render.orbit_camera``); the full-size image is ``width × height``.
    pixels : 8 × [column, row] or None
        Output pixels in full-image coordinates; default chosen by :func:`choose_pixels`.
    thumb_size, step, n_bins, background, shading
        Thumbnail width; ray step (default half the smallest voxel); table bins; background
        RGB; ``(k_a, k_d, k_s, shininess)``.
    floor : float, "none" or None
        Data values (file units) at and below which voxels are background and transparent
        whatever the input vector. Default: found from the histogram
        (``_histogram.fog_floor``: the solvent mode plus three times its spread); "none":
        no floor.
    derived : dict or None
        Ignored: what this system derived from the data (floor in file values, opacity unit),
        which ``options()`` reports for the gallery's provenance.
    equalize : float in [0, 1]
        How much the axis of the opacity polyline and the colour breakpoints follows the
        data's histogram above the floor (``_histogram.histogram_warp``): 0 is the raw
        value range, 1 histogram equalisation; default 0.5.
    opacity_unit : float or None
        The length (in the data's length unit) over which an opacity ``y`` applies
        (ParaView's "scalar opacity unit distance"); default the smallest voxel size.
        Larger values make thick homogeneous regions (air, solvent) less often opaque.
    """

    name = "protein"
    _N_BINS = 1024

    def __init__(self, *, data="synthetic:molecule", window=None, lowpass=6, floor=None, equalize=0.5, derived=None,
                 **kw):
        super().__init__(data=data, **kw)
        self._options["window"] = None if window is None else [float(w) for w in window]
        self._options["lowpass"] = int(lowpass)
        self._options["floor"] = _floor_option(self.name, floor)
        if not 0.0 <= float(equalize) <= 1.0:
            raise ValueError(f"protein: 'equalize' must be in [0, 1], got {equalize!r}")
        self._options["equalize"] = float(equalize)
        dims = []
        for i in range(8):
            dims += [Real(f"opacity_x{i}", 0.0, 255.0), Real(f"opacity_y{i}", 0.0, 1.0)]
        dims += [Real("opacity_at_0", 0.0, 1.0), Real("opacity_at_255", 0.0, 1.0)]
        dims += [Real(f"colour_b{i}", 0.0, 255.0) for i in range(5)]
        self.space = Space(dims)
        self._prepare()  # a bad file or option fails here, with its own message, not in the first map
        fl = self.floor
        self._options["derived"] = {"floor": None if fl is None else float(self.to_file_units(fl)),
                                    "opacity_unit": self._prepare()["params"].unit}

    def _window(self, vol):
        w = self._options["window"]
        if w is not None:
            lo, hi = w
        else:
            lo, hi = vol.value_range
            d = vol.data
            if lo >= 0 and hi <= 255 and np.all(d == np.round(d)):
                lo, hi = 0.0, 255.0
            else:
                # not 8-bit data: a few sharp peaks (heavy atoms, low B factors) would squeeze
                # the bulk into a few levels, so the top 0.01 % saturate at 255
                hi = float(np.quantile(d, 0.9999))
                if not hi > lo:
                    hi = vol.value_range[1]
        if not hi > lo:
            raise ValueError(f"{vol.source}: the data are constant ({lo}); nothing to render")
        return float(lo), float(hi)

    def _values(self, vol):
        lo, hi = self._window(vol)
        data = np.clip((vol.data - lo) * (255.0 / (hi - lo)), 0.0, 255.0).astype(np.float32)
        return data, 0.0, 255.0

    _fast = staticmethod(M.protein_map_fast)
    _plain = staticmethod(M.protein_map_plain)

    def _domain(self):
        """The background floor (table units, or None) and the warp knots (``_histogram``)."""
        c = self._cache
        if "domain" not in c:
            floor = c["floor"]
            base = -1e-9 if floor is None else floor  # without a floor the axis starts at 0
            c["domain"] = (floor, H.histogram_warp(c["params"].vol, base, 255.0, self._options["equalize"]))
        return c["domain"]

    def _floor_value(self, vol, data, lo, hi):
        o = self._options
        if o["floor"] == "none":
            return None
        if o["floor"] is None:
            floor = H.fog_floor(data, 0.0, 255.0)
        else:
            wlo, whi = self._window(vol)
            floor = float(np.clip((o["floor"] - wlo) * (255.0 / (whi - wlo)), 0.0, 255.0))
        if floor is not None and not np.any(data > floor):
            wlo, whi = self._window(vol)
            raise ValueError(f"{vol.source}: no voxel lies above the background floor "
                             f"{wlo + floor * (whi - wlo) / 255.0:.4g}; set the option 'floor' lower")
        return floor

    def _positions(self, idx, params):
        floor, warp = self._domain()
        return TF.protein_positions(idx, params.n_bins, floor, warp)

    def _background_rows(self, idx, pos):
        return pos[1] == TF.FLOOR_ROW

    def curve_values(self, t=None) -> np.ndarray:
        """Table-domain values ``[0, 255]`` at the curve coordinates ``t`` (default the 256 integers)."""
        _, (kv, kt) = self._domain()
        t = np.arange(256.0) if t is None else np.asarray(t, float)
        return np.clip(np.interp(t, kt, kv), 0.0, 255.0)

    @property
    def floor(self):
        """The background floor in table units [0, 255] (None: no floor)."""
        self._prepare()
        return self._domain()[0]

    def _tf_args(self):
        p = self._prepare()["params"]
        return self._options["lowpass"], p.step_ratio, TF.PROTEIN_COLOURS

    def tables(self, X):
        return TF.protein_tables_at(self._check(X), *self._prepare()["all_pos"], *self._tf_args())

    def to_file_units(self, v):
        lo, hi = self._window(self.volume)
        return lo + np.asarray(v, float) * ((hi - lo) / 255.0)

    def transfer_function(self, x):
        """Opacity points and colour bands in file units.

        The opacity is 0 up to the floor, then the filtered curve at its 256 points, placed
        at their data values; a band's edges are its breakpoints' data values.
        """
        x = np.asarray(x, float)
        op = TF.protein_opacity(x, self._options["lowpass"])
        vals = self.curve_values()
        floor = self.floor
        if floor is not None:  # a step at the floor: 0 on it, the curve just above
            vals = np.concatenate([[0.0, floor], np.maximum(vals, floor + 1e-6 * 255)])
            op = np.concatenate([[0.0, 0.0], op])
            keep = np.r_[True, np.diff(vals) > 0]
            vals, op = vals[keep], op[keep]
        bps = self.curve_values(np.sort(x[18:23]))
        edges = np.concatenate([[0.0], bps, [255.0]])
        bands = [{"from": float(self.to_file_units(a)), "to": float(self.to_file_units(b)), "colour": name,
                  "rgb": TF.PROTEIN_COLOURS[k].tolist()}
                 for k, (a, b, name) in enumerate(zip(edges[:-1], edges[1:], TF.PROTEIN_COLOUR_NAMES))]
        return {"units": self.volume.units, "opacity": {"x": self.to_file_units(vals).tolist(), "y": op.tolist()},
                "colour_bands": bands}


def _floor_option(name, floor):
    if floor is None or (isinstance(floor, str) and floor == "none"):
        return floor
    try:
        return float(floor)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: 'floor' must be a data value, \"none\" or left out, got {floor!r}") from None


class CTSystem(VolumeSystem):
    """Opacity transfer function of a CT scan pre-segmented into tissues (paper §3.4).

    Parameters (keyword-only)
    -------------------------
    data : str
        Any supported volume file of a CT scan, or ``synthetic:ct-phantom``.
    classes : "auto", "hu" or "data"
        Where the four classes (air, fat, muscle, bone) come from. ``"hu"``: the HU
        ``thresholds``; ``"data"``: the histogram (``_histogram.ct_classes_from_data``,
        Otsu then 3-level Otsu on the body); ``"auto"`` (default): ``"hu"`` when the values
        are Hounsfield units (``hu_offset`` given, the file says so — a DICOM rescale, or a
        generated phantom — or the air and body medians lie where HU put them,
        ``_histogram.looks_like_hu``), else ``"data"``. Ignored when ``boundaries``
        is given.
    boundaries : 3 floats or None
        The user's class boundaries air|fat, fat|muscle, muscle|bone in the file's own
        values (used as they are, no HU conversion).
    hu_offset : float or None
        Added to the file's values to get Hounsfield units. Default: 0 when the data have
        negative values (already HU), −1024 when they are all ≥ 0 (CT numbers stored
        with the usual +1024 offset, as VTK's headsq).
    thresholds : 3 floats
        HU boundaries air|fat, fat|muscle, muscle|bone (default −200, −30, 150).
    floor : float, "none" or None
        Values (file units) at and below which voxels are the air around the body and
        transparent whatever the input vector; default ``_histogram.fog_floor`` of the air
        class (its mode plus three times its spread).
    derived : dict or None
        Ignored: the classes this system derived, which ``options()`` reports for the
        gallery's provenance; accepted so the options rebuild the system.
    Other options as :class:`ProteinSystem`.
    """

    name = "ct"
    _N_BINS = 2048

    def __init__(self, *, data="synthetic:ct-phantom", classes="auto", boundaries=None, hu_offset=None,
                 thresholds=(-200.0, -30.0, 150.0), floor=None, derived=None, **kw):
        super().__init__(data=data, **kw)
        th = [float(t) for t in thresholds]
        if len(th) != 3 or not (-1000 < th[0] < th[1] < th[2] < 1500):
            raise ValueError(f"ct: 'thresholds' must be 3 increasing HU values in (-1000, 1500), got {thresholds!r}")
        if classes not in ("auto", "hu", "data"):
            raise ValueError(f"ct: 'classes' must be \"auto\", \"hu\" or \"data\", got {classes!r}")
        if boundaries is not None:
            try:
                b = [float(v) for v in boundaries]
            except (TypeError, ValueError):
                b = []
            if len(b) != 3 or not (b[0] < b[1] < b[2]):
                raise ValueError(f"ct: 'boundaries' must be 3 increasing data values, got {boundaries!r}")
            boundaries = b
        self._options.update(thresholds=th, hu_offset=None if hu_offset is None else float(hu_offset),
                             classes=classes, boundaries=boundaries, floor=_floor_option(self.name, floor))
        self.space = Space([Real(f"opacity_y{i}_{TF.CT_CLASSES[i // 3]}", 0.0, 1.0) for i in range(12)])
        c = self._prepare()  # a bad file or option fails here, with its own message, not in the first map
        self._options["derived"] = self.classes_used()
        print(f"designgallery: ct: {c['classes']['sentence']}", file=sys.stderr, flush=True)

    # -- the classes -----------------------------------------------------------------
    def _classes(self, vol):
        """How the values become classes: a dict with ``method`` ("hu", "data" or "user"),
        ``offset`` (added to the file's values to get the table domain), the ``boundaries``
        and ``sentence`` (the log line)."""
        o = self._options
        if o["boundaries"] is not None:
            return {"method": "user", "offset": 0.0, "boundaries": list(o["boundaries"]),
                    "sentence": f"classes from the given boundaries {_fmt(o['boundaries'])} (file values)"}
        off = self._offset(vol)
        why = "classes = \"hu\""
        if o["classes"] == "auto":
            if o["hu_offset"] is not None:
                is_hu, why = True, f"hu_offset {o['hu_offset']:g} given"
            elif vol.units == "HU":
                is_hu, why = True, "the file says its values are HU"
            else:
                is_hu, why = H.looks_like_hu(vol.data + np.float32(off))
        else:
            is_hu = o["classes"] == "hu"
            why = f"classes = \"{o['classes']}\""
        if is_hu:
            return {"method": "hu", "offset": off, "boundaries": list(o["thresholds"]),
                    "sentence": f"classes from Hounsfield units (file value {off:+g}), boundaries "
                                f"{_fmt(o['thresholds'])} HU ({why})"}
        b = H.ct_classes_from_data(vol.data)
        return {"method": "data", "offset": 0.0, "boundaries": [float(v) for v in b],
                "sentence": f"the values are not Hounsfield units ({why}); classes from the histogram "
                            f"(Otsu, then 3-level Otsu on the body): boundaries {_fmt(b)} (file values)"}

    def classes_used(self) -> dict:
        """Which classes this system uses: method, boundaries and floor in file values, the opacity unit."""
        c = self._prepare()["classes"]
        fl = self._prepare()["floor"]
        return {"method": c["method"], "boundaries": [float(self.to_file_units(b)) for b in c["boundaries"]],
                "floor": None if fl is None else float(self.to_file_units(fl)),
                "opacity_unit": self._prepare()["params"].unit, "sentence": c["sentence"]}

    def _offset(self, vol):
        off = self._options["hu_offset"]
        return float(off) if off is not None else (0.0 if vol.value_range[0] < 0 else -1024.0)

    def _values(self, vol):
        cl = self._classes(vol)
        self._pending_classes = cl  # picked up by _prepare's cache (below)
        v = vol.data + np.float32(cl["offset"])
        if cl["method"] == "hu":
            return v, -1024.0, max(float(v.max()), 1500.0)
        lo, hi = float(v.min()), float(v.max())
        if not hi > lo:
            raise ValueError(f"{vol.source}: the data are constant ({lo}); nothing to render")
        return v, lo, hi

    def _floor_value(self, vol, data, lo, hi):
        cl = self._pending_classes
        o = self._options
        if o["floor"] == "none":
            return None
        if o["floor"] is not None:
            return float(o["floor"]) + cl["offset"]
        return H.fog_floor(data, lo, cl["boundaries"][0])

    def _domain_ready(self, c):
        if "classes" not in c:
            c["classes"] = self.__dict__.pop("_pending_classes")
            b = c["classes"]["boundaries"]
            if c["classes"]["method"] == "hu":
                c["control_x"] = TF.ct_control_x(b)
            else:  # the class intervals of the data: from the floor (or minimum) to the 99.9th percentile
                p = c["params"]
                top = float(np.quantile(H.sample(p.vol), 0.999))
                base = p.lo if c["floor"] is None else c["floor"]
                c["control_x"] = TF.ct_control_x(b, min(base, b[0] - 1e-6 * (p.hi - p.lo)),
                                                 max(top, b[2] + 1e-6 * (p.hi - p.lo)))

    def __getstate__(self):
        d = super().__getstate__()
        d.pop("_pending_classes", None)
        return d

    @property
    def control_x(self) -> np.ndarray:
        """The 12 control points' positions in the table domain (HU, or file values)."""
        return self._prepare()["control_x"]

    @property
    def boundaries(self) -> np.ndarray:
        """The 3 class boundaries in the table domain (HU, or file values)."""
        return np.asarray(self._prepare()["classes"]["boundaries"], float)

    _fast = staticmethod(M.ct_map_fast)
    _plain = staticmethod(M.ct_map_plain)

    def _positions(self, idx, params):
        fl = self._cache["floor"]
        return TF.ct_positions(np.asarray(idx, np.int64), self._cache["control_x"], params.lo, params.hi,
                               params.n_bins, -np.inf if fl is None else fl)

    def _background_rows(self, idx, pos):
        return pos[1] == len(self.control_x) + 1

    def _tf_args(self):
        c = self._prepare()
        if "ct_args" not in c:
            c["ct_args"] = (self.boundaries, c["params"].step_ratio, TF.CT_COLOURS)
        return c["ct_args"]

    def tables(self, X):
        return TF.ct_tables_at(self._check(X), *self._prepare()["all_pos"], *self._tf_args())

    def to_file_units(self, v):
        return np.asarray(v, float) - self._prepare()["classes"]["offset"]

    def transfer_function(self, x):
        x = np.clip(np.asarray(x, float), 0, 1)
        c = self._prepare()
        p = c["params"]
        edges = np.concatenate([[p.lo], self.boundaries, [p.hi]])
        bands = [{"from": float(self.to_file_units(a)), "to": float(self.to_file_units(b)), "tissue": name,
                  "rgb": TF.CT_COLOURS[k].tolist()}
                 for k, (a, b, name) in enumerate(zip(edges[:-1], edges[1:], TF.CT_CLASSES))]
        xs, ys = self.control_x, x
        if c["floor"] is not None:  # transparent up to the floor, then the polyline
            fl = c["floor"]
            first = float(np.interp(fl, xs, ys))
            keep = xs > fl
            xs = np.concatenate([[p.lo, fl, fl + 1e-6 * (p.hi - p.lo)], xs[keep]])
            ys = np.concatenate([[0.0, 0.0, first], ys[keep]])
            keep = np.r_[True, np.diff(xs) > 0]
            xs, ys = xs[keep], ys[keep]
        cl = c["classes"]
        return {"units": "file values", "hu_offset": cl["offset"] if cl["method"] == "hu" else None,
                "classes": cl["method"], "opacity": {"x": self.to_file_units(xs).tolist(), "y": ys.tolist()},
                "colour_bands": bands}


def _fmt(vals) -> str:
    return " / ".join(f"{float(v):.4g}" for v in vals)
