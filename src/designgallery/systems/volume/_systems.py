"""The two volume-rendering Design Gallery systems of Marks et al. (1997, §3).

``ProteinSystem`` ("protein"): 23 inputs (an 8-point opacity polyline, low-pass filtered,
and 5 colour breakpoints), a density mapped to [0, 255]. ``CTSystem`` ("ct"): 12 opacity
heights at fixed HU positions, tissue classes in standard colours. Both output the YUV
values of 8 pixels of the rendered image (24 values, Euclidean, §3.1).

The mapping never ray-casts: the samples along the 8 output rays (table bin, diffuse and
specular factor per sample) are computed once per data set and camera, and an evaluation
builds the transfer-function tables and composites them (``_render.composite``). Full-size
images likewise precompute every pixel's samples once, then each image is look-ups and
compositing (``_render.composite_images``).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from ...space import Real, Space
from .._base import System
from . import _mapping as M
from . import _render as R
from . import _transfer as TF
from ._loaders import load_volume

__all__ = ["VolumeSystem", "ProteinSystem", "CTSystem", "yuv", "choose_pixels"]


def _resolve(data: str) -> str:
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
        self.defaults = {"method": "evolution", "n": 256, "trials": 100_000, "batch": 64,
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

    def _prepare(self):
        if self._cache is not None:
            return self._cache
        o = self._options
        vol = load_volume(_resolve(o["data"]), **o["loader_options"])
        data, lo, hi = self._values(vol)
        ka, kd, ks, p = o["shading"]
        params = R.RenderParams(data, vol.spacing, lo, hi, o["n_bins"], step=o["step"], unit=o["opacity_unit"],
                                ka=ka, kd=kd, ks=ks, shininess=p, background=o["background"])
        cam = R.orbit_camera(params.ext, azimuth=o["azimuth"], elevation=o["elevation"], distance=o["distance"],
                             zoom=o["zoom"], width=o["width"], height=o["height"], up=o["up"])
        pixels = np.asarray(o["pixels"]) if "pixels" in o else choose_pixels(params, cam)
        Oo, Do = R.pixel_rays(cam, pixels)
        starts, bins, dif, spec = R.cast_samples(*params.args(), Oo, Do)
        used = np.unique(bins).astype(np.int64)  # the table rows these rays can read
        compact = np.searchsorted(used, bins).astype(np.uint16)
        self._cache = {"volume": vol, "params": params, "camera": cam, "pixels": pixels, "rays": (Oo, Do),
                       "samples": (starts, compact, dif, spec), "used_bins": used,
                       "all_bins": np.arange(params.n_bins), "image_samples": None}
        # where those rows (and all rows, for the plain path) fall on the transfer function
        self._cache["used_pos"] = self._positions(used, params)
        self._cache["all_pos"] = self._positions(self._cache["all_bins"], params)
        return self._cache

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
            c["image_samples"] = R.cast_samples(*c["params"].args(), O, D)
        return c["image_samples"]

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
    opacity_unit : float or None
        The length (in the data's length unit) over which an opacity ``y`` applies
        (ParaView's "scalar opacity unit distance"); default the smallest voxel size.
        Larger values make thick homogeneous regions (air, solvent) less often opaque.
    """

    name = "protein"
    _N_BINS = 1024

    def __init__(self, *, data="synthetic:molecule", window=None, lowpass=6, **kw):
        super().__init__(data=data, **kw)
        self._options["window"] = None if window is None else [float(w) for w in window]
        self._options["lowpass"] = int(lowpass)
        dims = []
        for i in range(8):
            dims += [Real(f"opacity_x{i}", 0.0, 255.0), Real(f"opacity_y{i}", 0.0, 1.0)]
        dims += [Real("opacity_at_0", 0.0, 1.0), Real("opacity_at_255", 0.0, 1.0)]
        dims += [Real(f"colour_b{i}", 0.0, 255.0) for i in range(5)]
        self.space = Space(dims)
        self._prepare()  # a bad file or option fails here, with its own message, not in the first map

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

    def _positions(self, idx, params):
        return TF.protein_positions(idx, params.n_bins)

    def _tf_args(self):
        p = self._prepare()["params"]
        return self._options["lowpass"], p.step_ratio, TF.PROTEIN_COLOURS

    def tables(self, X):
        return TF.protein_tables_at(self._check(X), *self._prepare()["all_pos"], *self._tf_args())

    def to_file_units(self, v):
        lo, hi = self._window(self.volume)
        return lo + np.asarray(v, float) * ((hi - lo) / 255.0)

    def transfer_function(self, x):
        x = np.asarray(x, float)
        vals = np.arange(256.0)
        op = TF.protein_opacity(x, self._options["lowpass"])
        bps = np.sort(x[18:23])
        edges = np.concatenate([[0.0], bps, [255.0]])
        bands = [{"from": float(self.to_file_units(a)), "to": float(self.to_file_units(b)), "colour": name,
                  "rgb": TF.PROTEIN_COLOURS[k].tolist()}
                 for k, (a, b, name) in enumerate(zip(edges[:-1], edges[1:], TF.PROTEIN_COLOUR_NAMES))]
        return {"units": self.volume.units, "opacity": {"x": self.to_file_units(vals).tolist(), "y": op.tolist()},
                "colour_bands": bands}


class CTSystem(VolumeSystem):
    """Opacity transfer function of a CT scan pre-segmented into tissues (paper §3.4).

    Parameters (keyword-only)
    -------------------------
    data : str
        Any supported volume file in CT numbers, or ``synthetic:ct-phantom``.
    hu_offset : float or None
        Added to the file's values to get Hounsfield units. Default: 0 when the data have
        negative values (already HU), −1024 when they are all ≥ 0 (CT numbers stored
        with the usual +1024 offset, as VTK's headsq).
    thresholds : 3 floats
        HU boundaries air|fat, fat|muscle, muscle|bone (default −200, −30, 150).
    Other options as :class:`ProteinSystem`.
    """

    name = "ct"
    _N_BINS = 2048

    def __init__(self, *, data="synthetic:ct-phantom", hu_offset=None, thresholds=(-200.0, -30.0, 150.0), **kw):
        super().__init__(data=data, **kw)
        th = [float(t) for t in thresholds]
        if len(th) != 3 or not (-1000 < th[0] < th[1] < th[2] < 1500):
            raise ValueError(f"ct: 'thresholds' must be 3 increasing HU values in (-1000, 1500), got {thresholds!r}")
        self._options["thresholds"] = th
        self._options["hu_offset"] = None if hu_offset is None else float(hu_offset)
        self.control_x = TF.ct_control_x(th)
        self.space = Space([Real(f"opacity_y{i}_{TF.CT_CLASSES[i // 3]}", 0.0, 1.0) for i in range(12)])
        self._prepare()  # a bad file or option fails here, with its own message, not in the first map

    def _offset(self, vol):
        off = self._options["hu_offset"]
        return float(off) if off is not None else (0.0 if vol.value_range[0] < 0 else -1024.0)

    def _values(self, vol):
        hu = vol.data + np.float32(self._offset(vol))
        return hu, -1024.0, max(float(hu.max()), 1500.0)

    _fast = staticmethod(M.ct_map_fast)
    _plain = staticmethod(M.ct_map_plain)

    def _positions(self, idx, params):
        return TF.ct_positions(np.asarray(idx, np.int64), TF.ct_control_x(self._options["thresholds"]), params.lo,
                               params.hi, params.n_bins)

    def _tf_args(self):
        c = self._prepare()
        if "ct_args" not in c:
            c["ct_args"] = (np.asarray(self._options["thresholds"], float), c["params"].step_ratio, TF.CT_COLOURS)
        return c["ct_args"]

    def tables(self, X):
        return TF.ct_tables_at(self._check(X), *self._prepare()["all_pos"], *self._tf_args())

    def to_file_units(self, v):
        return np.asarray(v, float) - self._offset(self.volume)

    def transfer_function(self, x):
        x = np.clip(np.asarray(x, float), 0, 1)
        p = self._prepare()["params"]
        edges = np.concatenate([[p.lo], self._options["thresholds"], [p.hi]])
        bands = [{"from": float(self.to_file_units(a)), "to": float(self.to_file_units(b)), "tissue": name,
                  "rgb": TF.CT_COLOURS[k].tolist()}
                 for k, (a, b, name) in enumerate(zip(edges[:-1], edges[1:], TF.CT_CLASSES))]
        return {"units": "file values", "hu_offset": self._offset(self.volume),
                "opacity": {"x": self.to_file_units(self.control_x).tolist(), "y": x.tolist()},
                "colour_bands": bands}
