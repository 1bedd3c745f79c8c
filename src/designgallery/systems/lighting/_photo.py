"""Synthetic lighting of a photograph (Marks et al. 1997, §2.4, fig. 11).

A photograph plus proxy geometry registered to its camera is lit by the same light
machinery as a 3-D scene; the proxy's illumination *modulates the photograph's
intensity*: each pixel's radiance is (photo pixel, linear) × E / π, i.e. the photograph is
the proxy's albedo texture, seen through the photo's own camera.

Where the proxy comes from, as a user has it:

- a rectified **stereo pair** with its calibration (the photo is the left view, ``right=`` the
  right one; a calibration dict or a Middlebury ``calib.txt``): the proxy is *reconstructed*,
  as the paper's was from its views — disparity by semi-global matching with a left-right
  check (:mod:`._stereo`), aggregated into planes by sequential RANSAC (:mod:`._planes`);
- a **depth map** or **disparity map** of the photo's own (``depth=``, ``disparity=``);
- a **mesh** in the photo's camera coordinates (``proxy=``).

A depth map (given, or the reconstruction's) becomes a grid mesh, one vertex every ``step``
pixels, depth smoothed, holes filled from the nearest valid pixel.

Light hooks are the proxy's surfaces (``proxy``; lights sit ``hook_offset`` in front of
them, as the paper's lights sat on its recovered planes) and a virtual plane between the
proxy and the camera (``front``), which holds lights but casts no shadow and is not seen.
Faces of the depth mesh seen edge-on (across depth discontinuities) are ``proxy_edges``:
they cast shadows but hold no lights. The target is ``proxy``.

World coordinates are the photo camera's: x right, y down, z forward, metres.
The demo photograph is the Middlebury 2014 "motorcycle" pair (Scharstein et al., GCPR 2014)
that scikit-image ships (read from the installed package's files, never fetched); its
proxy is reconstructed from the two views, and its ground-truth disparity serves only as the
yardstick (``disparity="ground-truth"`` builds the proxy from it, for comparison).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...media import srgb_to_linear
from ._camera import Camera
from ._mesh import Part, Scene, join_parts
from ._planes import fit_planes
from ._scene import load_scene
from ._stereo import check_calibration, check_pair, fill_holes, read_calibration, sgbm_disparity
from ._systems import LightingSystem

__all__ = ["PhotoLightingSystem", "motorcycle", "depth_mesh", "reconstruct"]

#: Calibration of scikit-image's motorcycle pair, downsampled 4× from Middlebury's: f, cx, cy,
#: doffs and baseline from scikit-image's ``stereo_motorcycle`` docstring; ndisp, the largest
#: disparity to search, Middlebury's calib.txt ``ndisp=270`` / 4.
MOTORCYCLE = {"f": 994.978, "cx": 311.193, "cy": 254.877, "doffs": 31.086, "baseline": 0.193001,
              "width": 741, "height": 500, "ndisp": 68}


def motorcycle(views: bool = False):
    """(left image uint8 (500, 741, 3), ground-truth disparity float (500, 741), calibration)
    from the installed scikit-image package, without any network access; with ``views`` the
    right image too: (left, right, disparity, calibration)."""
    import skimage
    from PIL import Image
    root = Path(skimage.__file__).parent / "data"
    left, right, disp = root / "motorcycle_left.png", root / "motorcycle_right.png", root / "motorcycle_disp.npz"
    if not all(p.exists() for p in (left, right, disp)):
        raise FileNotFoundError(f"scikit-image's bundled motorcycle files are missing from {root}")
    with np.load(disp) as d:
        disparity = d["arr_0"].astype(float)
    L = np.asarray(Image.open(left).convert("RGB"))
    if views:
        return L, np.asarray(Image.open(right).convert("RGB")), disparity, dict(MOTORCYCLE)
    return L, disparity, dict(MOTORCYCLE)


#: the smallest share of the photo's pixels the left-right check must keep
MIN_KEPT = 0.10


def reconstruct(left, right, cal, *, planes: bool = True, block_size: int = 3, plane_tolerance: float = 0.5,
                seed: int = 0):
    """Disparity of the left view reconstructed from a rectified pair (:func:`._stereo.sgbm_disparity`,
    searching up to ``cal["ndisp"]`` px when given) and, with ``planes``, aggregated into planes
    (:func:`._planes.fit_planes`). Returns ``(dense disparity (h, w), PlaneFit or None)``."""
    if not (isinstance(block_size, int) and 1 <= block_size <= 11 and block_size % 2):
        raise ValueError(f"block_size must be an odd number of pixels from 1 to 11, got {block_size!r}")
    if not plane_tolerance > 0:
        raise ValueError(f"plane_tolerance must be a positive number of pixels, got {plane_tolerance!r}")
    disp = sgbm_disparity(left, right, max_disparity=cal.get("ndisp"), block_size=block_size)
    kept = float(np.isfinite(disp).mean())
    # a real pair keeps most pixels (the motorcycle 88 %); unrelated images keep a few
    if kept < MIN_KEPT:
        raise ValueError(f"the stereo matcher found a reliable disparity for only {kept:.1%} of the photo's pixels "
                         f"(at least {MIN_KEPT:.0%} needed): are the photo and right view a rectified stereo "
                         f"pair of one scene, the photo the left view?")
    if not planes:
        return fill_holes(disp), None
    fit = fit_planes(disp, tolerance=plane_tolerance, seed=seed)
    return fit.disparity, fit


def _fill_and_smooth(depth, sigma):
    from scipy import ndimage
    bad = ~np.isfinite(depth) | (depth <= 0)
    if bad.all():
        raise ValueError("the depth map has no valid pixel")
    if bad.any():
        idx = ndimage.distance_transform_edt(bad, return_distances=False, return_indices=True)
        depth = depth[tuple(idx)]
    return ndimage.gaussian_filter(depth, sigma) if sigma > 0 else depth


def depth_mesh(depth, f, cx, cy, step=4):
    """Grid mesh of a depth map ``(h, w)`` (metres along the optical axis) in camera
    coordinates; one vertex every ``step`` pixels (and at the last row/column, the border
    pushed one pixel outwards)."""
    h, w = depth.shape
    ys = np.unique(np.r_[np.arange(0, h, step), h - 1])
    xs = np.unique(np.r_[np.arange(0, w, step), w - 1])
    X, Y = np.meshgrid(xs, ys)
    Z = depth[Y, X]
    # The border vertices reach a pixel beyond the image, so every pixel's ray hits the mesh.
    Xc, Yc = X.astype(float), Y.astype(float)
    Xc[:, 0], Xc[:, -1], Yc[0, :], Yc[-1, :] = -1.0, w, -1.0, h
    V = np.stack([(Xc - cx) / f * Z, (Yc - cy) / f * Z, Z], -1).reshape(-1, 3)
    nx = len(xs)
    i = np.arange(len(ys) - 1)[:, None] * nx + np.arange(nx - 1)[None, :]
    i = i.ravel()
    F = np.concatenate([np.stack([i, i + 1, i + nx + 1], 1), np.stack([i, i + nx + 1, i + nx], 1)])
    return V, F


def _front_plane(bounds) -> tuple[np.ndarray, np.ndarray]:
    """A virtual plane between the camera and the proxy's nearest point (y is down)."""
    (x0, y0, z0), (x1, y1, z1) = bounds
    zf, k = 0.5 * z0, 0.5 * 0.5
    q = [(x0 * k, y0 * k, zf), (x0 * k, y1 * k, zf), (x1 * k, y1 * k, zf), (x1 * k, y0 * k, zf)]
    return np.array(q, float), np.array([[0, 1, 2], [0, 2, 3]])


def proxy_scene(V, F, source) -> Scene:
    """The proxy as a scene: faces seen nearly edge-on from the camera (the "curtains" a depth
    map makes across depth discontinuities) form part ``proxy_edges``, the rest ``proxy``."""
    t = V[F]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    c = t.mean(1)
    cos = np.abs(np.einsum("ij,ij->i", n, c)) / np.maximum(np.linalg.norm(n, axis=1) * np.linalg.norm(c, axis=1),
                                                            1e-300)
    edge = cos < 0.25
    parts = [Part(("proxy",), albedo=(1.0, 1.0, 1.0)), Part(("proxy_edges",), albedo=(1.0, 1.0, 1.0))]
    return Scene(V, F, edge.astype(int), parts, source=source)


class PhotoLightingSystem(LightingSystem):
    """Lights for a photograph with proxy geometry (fig. 11).

    Parameters
    ----------
    photo : "motorcycle" or path
        The photograph (any image Pillow reads); of a stereo pair, the left view.
        ``"motorcycle"``: scikit-image's Middlebury pair, its proxy reconstructed from both views.
    right : path, optional
        The right view of a rectified stereo pair (the photo's size): the proxy is reconstructed
        by semi-global matching and aggregated into planes. Needs ``calibration`` with
        ``baseline`` (and ``doffs``; ``ndisp``, the largest disparity, is read when given).
    depth : path, optional
        A depth map (``.npy``/``.npz``, metres, the photo's size); or give ``disparity``
        (``.npy``/``.npz``, pixels) with ``calibration``. For the motorcycle,
        ``disparity="ground-truth"`` takes the data set's ground truth (the yardstick).
    calibration : dict or path
        ``f``, ``cx``, ``cy`` in pixels (and ``baseline`` metres, ``doffs`` pixels for a stereo
        pair or disparity map: Z = f · baseline / (d + doffs)); or a Middlebury ``calib.txt``.
    proxy : path, optional
        A mesh in the photo's camera coordinates (instead of a depth map).
    planes : bool
        Aggregate the stereo reconstruction into planes (sequential RANSAC; off: the matcher's
        dense disparity, holes filled).
    block_size : int
        Matching window of the stereo matcher, pixels (odd).
    plane_tolerance : float
        Inlier residual of the plane fit, pixels of disparity.
    step : int
        Grid step of the depth-map mesh, pixels.
    smooth : float
        Gaussian σ (pixels) applied to the depth before meshing.
    hooks, targets : list of str
        Default ``["proxy", "front"]`` and ``["proxy"]``.

    Other keywords as :class:`LightingSystem`.

    Notes
    -----
    Construction reads the photo and builds its proxy and camera, then runs the parent's
    construction on them (:meth:`_hook_scene` adds the front plane to the hook surfaces);
    the photograph is set first, since the parent's ``exposure="auto"`` renders with it.
    """

    name = "photo"
    #: a depth-map proxy is bumpy at the pixel scale: a larger shadow offset avoids acne
    shadow_bias = 2e-3

    def __init__(self, *, photo="motorcycle", right=None, depth=None, disparity=None, calibration=None, proxy=None,
                 planes: bool = True, block_size: int = 3, plane_tolerance: float = 0.5,
                 step: int = 4, smooth: float = 2.0, hooks=None, targets=None, types=None, positions: int = 500,
                 reference_distance=None, exposure="auto", cutoff: float = 0.02, supersample: int = 2,
                 hook_offset: float = 0.02, clip_white: bool = True, seed: int = 0):
        image, Z, cal = self._load(photo, right, depth, disparity, calibration, proxy, smooth,
                                   dict(planes=bool(planes), block_size=block_size,
                                        plane_tolerance=float(plane_tolerance)))
        # Crop to the gallery's 512 : 400 aspect, centred.
        h, w = image.shape[:2]
        fw, fh = self.FULL
        cw, ch = (min(w, round(h * fw / fh)), min(h, round(w * fh / fw)))
        x0, y0 = (w - cw) // 2, (h - ch) // 2
        # the albedo texture, set before the parent's construction renders the auto exposure
        self.photo = srgb_to_linear(np.asarray(image[y0:y0 + ch, x0:x0 + cw], float) / 255.0).astype(np.float32)
        f, cx, cy = float(cal["f"]), float(cal["cx"]) - x0, float(cal["cy"]) - y0
        camera = Camera(np.zeros(3), np.eye(3), fx=f / cw, fy=f / ch, cx=(cx + 0.5) / cw, cy=(cy + 0.5) / ch)
        if proxy is not None:
            scene = load_scene(str(proxy))
        else:
            V, F = depth_mesh(Z[y0:y0 + ch, x0:x0 + cw], f, cx, cy, int(step))
            scene = proxy_scene(V, F, f"{self.geometry} of {photo}")
        super().__init__(scene=scene, hooks=hooks or ["proxy", "front"], targets=targets or ["proxy"], camera=camera,
                         types=types, positions=positions, reference_distance=reference_distance, exposure=exposure,
                         cutoff=cutoff, supersample=supersample, hook_offset=hook_offset,
                         clip_white=clip_white, seed=seed)
        self._options = {"photo": str(photo), "right": right and str(right), "depth": depth and str(depth),
                         "disparity": disparity and str(disparity),
                         "calibration": str(calibration) if isinstance(calibration, Path) else calibration,
                         "proxy": proxy and str(proxy), "planes": bool(planes), "block_size": block_size,
                         "plane_tolerance": plane_tolerance, "step": step, "smooth": smooth,
                         "hooks": hooks, "targets": targets, "types": types, "positions": positions,
                         "reference_distance": reference_distance, "exposure": exposure, "cutoff": cutoff,
                         "supersample": supersample, "hook_offset": hook_offset, "clip_white": clip_white,
                         "seed": seed}

    def _hook_scene(self) -> Scene:
        """The proxy's own surfaces (lights sit just in front of them, like the paper's
        recovered planes) plus a virtual plane in front, part ``front``: a hook surface only,
        outside the traced scene, so it casts no shadow and is not seen."""
        fv, ff = _front_plane(self.scene.bounds)
        return Scene(*join_parts([(self.scene.vertices, self.scene.faces, self.scene.face_part, self.scene.parts),
                                  (fv, ff, None, [Part(("front",))])]), source="photo hooks")

    def _load(self, photo, right, depth, disparity, calibration, proxy, smooth, stereo):
        """The photo, its depth map (filled and smoothed; None with a proxy mesh) and calibration.
        Sets ``self.geometry`` (what the proxy was made from), ``self.disparity`` (the proxy's
        dense disparity, where it came from one) and ``self.planes`` (the plane fit, or None)."""
        from PIL import Image
        self.disparity, self.planes = None, None
        gt = isinstance(disparity, str) and disparity.replace("_", "-") == "ground-truth"
        if isinstance(calibration, (str, Path)):
            calibration = read_calibration(calibration)
        if str(photo) == "motorcycle":
            image, right_img, truth, cal = motorcycle(views=True)
            cal.update(calibration or {})
            if right is not None:
                raise ValueError("right is for a photo of your own; the motorcycle's right view is bundled")
            if depth is None and disparity is None and proxy is None:
                right = "the bundled right view"
        else:
            if gt:
                raise ValueError("disparity = 'ground-truth' is only for photo = 'motorcycle' (the data set's own "
                                 "ground truth); give a disparity map's path")
            p = Path(photo)
            if not p.exists():
                raise FileNotFoundError(f"photo {p} does not exist")
            image = np.asarray(Image.open(p).convert("RGB"))
            cal = dict(calibration or {})
            right_img = None
            if right is not None:
                if not Path(right).exists():
                    raise FileNotFoundError(f"right view {right} does not exist")
                right_img = np.asarray(Image.open(right).convert("RGB"))
                check_pair(image, right_img, f"right view {right}")
        stereo_input = right is not None or disparity is not None
        cal = check_calibration(cal, image.shape, stereo=stereo_input)
        cal.setdefault("doffs", 0.0)
        if proxy is not None:
            self.geometry = "proxy mesh"
            return image, None, cal
        if right is not None:
            disp, self.planes = reconstruct(image, right_img, cal, seed=0, **stereo)
            self.geometry = (f"stereo reconstruction ({self.planes.count} planes)" if self.planes
                             else "stereo reconstruction")
        elif gt:
            disp, self.geometry = truth, "ground-truth disparity"
        elif disparity is not None:
            disp, self.geometry = _read_array(disparity), "disparity map"
        elif depth is not None:
            disp, self.geometry = None, "depth map"
        else:
            raise ValueError("the photo system needs right= (a stereo pair), depth=, disparity= or proxy=")
        if disp is not None:
            self.disparity = np.asarray(disp, float)
            Z = cal["f"] * cal["baseline"] / (self.disparity + cal["doffs"])
        else:
            Z = _read_array(depth)
        if Z.shape != image.shape[:2]:
            raise ValueError(f"depth/disparity map is {Z.shape}, the photo is {image.shape[:2]}")
        return image, _fill_and_smooth(np.asarray(Z, float), smooth), cal

    def describe(self) -> dict:
        """The parent's record plus what the proxy was made from (and its plane count)."""
        d = super().describe()
        d["geometry"] = self.geometry
        if self.planes is not None:
            d["planes"] = self.planes.count
        return d

    def _albedo_image(self, width, height):
        """The photograph, box-filtered to ``width × height``: the proxy's albedo texture."""
        from PIL import Image
        ph = self.photo.astype(np.float32)
        chans = [np.asarray(Image.fromarray(ph[:, :, c]).resize((width, height), Image.BOX)) for c in range(3)]
        return np.stack(chans, -1).astype(float)


def _read_array(path):
    path = Path(path)
    if path.suffix == ".npz":
        with np.load(path) as d:
            return np.asarray(d[list(d.keys())[0]], float)
    return np.asarray(np.load(path), float)
