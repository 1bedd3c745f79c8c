"""The light-selection-and-placement system (Marks et al. 1997, §2).

Input vector ``[px, py, pz, ax, ay, az, type]``: a light position (on a hook surface), an
aim point (on a target surface; ignored by point lights) and the index of a light type.
The dispersion is *selection* (fig. 1) over the candidate set L = H positions × T types
(:meth:`LightingSystem.candidates`), after the dim-light cutoff (:meth:`LightingSystem.reject`).
The mapping renders each light's thumbnail from the shared G-buffer and returns the eq. 1
output vector (Manhattan metric). Media: 32×25 thumb, 128×100 medium, 512×400 full-size
PNGs, and the 512×400 linear image the viewer's palette adds up (radiance × the gallery's
exposure, so 1.0 is white).
"""
from __future__ import annotations

import numbers
from pathlib import Path
from typing import Sequence

import numpy as np

from ...export import palette_lights
from ...media import tonemap, write_linear, write_png
from .._base import System
from ...space import Choice, Real, Space
from ._camera import Camera
from ._constants import LIGHT_CLASS
from ._export import export_lights
from ._gbuffer import Tracer, gbuffer
from ._lights import make_candidates, parse_types
from ._mesh import Scene, select_faces
from ._output import luminance, mean_luminance_functional, output_vectors
from ._render import LIGHTS_PER_CHUNK, downsample, light_arrays, plan_chunks, render_chunked
from ._room import ROOM_HOOKS, ROOM_TARGETS
from ._scene import load_scene

__all__ = ["LightingSystem"]

DIMS = ("px", "py", "pz", "ax", "ay", "az")
#: the media's chunk class of lights outside the space: rendered black, apart from every light class
OUTSIDE_SPACE = max(LIGHT_CLASS.values()) + 1


class LightingSystem(System):
    """Light selection and placement in a 3-D scene.

    Parameters
    ----------
    scene : str, path, list, trimesh object or Scene
        ``"room"`` (the built-in demo room), a ``.obj``/``.gltf``/``.glb``/``.ply`` file, a
        list of files placed by tables (:func:`compose`: a mesh set into a box), or a scene
        already loaded.
    hooks, targets : list of str
        Glob patterns over the scene's group/object/material/node names: the light-hook
        and light-target surfaces. Default for the room: floor, ceiling, walls / figures
        and back wall.
    camera : dict or Camera, optional
        ``{"position", "target", "up", "fov"}`` (or the camera itself); default the file's
        camera, else one that frames the bounding box.
    types : list of dict, optional
        The light-type group (see :class:`LightType`); default the 8 types of
        :func:`default_types`.
    positions : int
        H, the number of hook positions (|L| = H × T).
    reference_distance : float, optional
        r0 of the falloff laws; default a quarter of the scene's diagonal.
    exposure : float or "auto"
        Display exposure of the media: ``"auto"``, :meth:`auto_exposure`'s, computed once
        here at construction (it renders 64 thumbnails) and stored as ``exposure``, a float,
        so all entries share it and the dim-light cutoff never changes.
    cutoff : float
        Dim-light cutoff c: lights whose thumbnail's mean luminance is under c × the maximum
        luminance value (the luminance shown as white, 1 / exposure) are dropped.
    supersample : int
        Thumbnail G-buffer supersampling (2 → 64×50 rays box-filtered to 32×25).
    clip_white : bool
        Eq. 1 on the thumbnail as it is shown (the default): each linear channel clipped at
        the exposure's full white (1 / exposure) before the luminance is taken. The paper's
        output vector summarises what a person perceives, and its cutoff speaks of "the
        maximum luminance value": past white, a brighter hot spot looks no different.
        Without the clip the distance grows without bound as a light nears a surface, and
        a dispersion of the continuous space chases hot spots (docs/dispersion.md).
        ``False``: eq. 1 on the linear thumbnail, unbounded.
    seed : int
        Seed of the candidate set.

    Notes
    -----
    Construction is one sequence: load the scene, select the hook and target faces (on
    :meth:`_hook_scene`, the scene itself here; the photo system adds a virtual plane), fix
    the camera, then the light types, the space, the tracer and the exposure. A subclass
    that makes its own scene and camera (:class:`PhotoLightingSystem`) passes them in.
    """

    name = "lighting"
    media_kinds = ("thumb", "medium", "full", "linear")
    export_formats = ("json", "gltf")
    #: the gallery's ``system.palette`` flag: media are additive lights
    palette = True
    metric = "manhattan"
    scale = None
    THUMB = (32, 25)
    MEDIUM = (128, 100)
    FULL = (512, 400)

    def __init__(self, *, scene="room", hooks: Sequence[str] | None = None, targets: Sequence[str] | None = None,
                 camera: dict | Camera | None = None, types=None, positions: int = 500,
                 reference_distance: float | None = None, exposure="auto", cutoff: float = 0.02,
                 supersample: int = 2, hook_offset: float = 0.01, clip_white: bool = True, seed: int = 0):
        if not isinstance(clip_white, bool):
            raise ValueError(f"clip_white must be true or false, got {clip_white!r}")
        self.clip_white = clip_white
        self._options = {"scene": str(scene) if isinstance(scene, Path) else
                         scene if isinstance(scene, (str, list, tuple)) else f"<{type(scene).__name__}>",
                         "hooks": hooks, "targets": targets, "camera": camera, "types": types,
                         "positions": positions, "reference_distance": reference_distance, "exposure": exposure,
                         "cutoff": cutoff, "supersample": supersample, "hook_offset": hook_offset,
                         "clip_white": clip_white, "seed": seed}
        auto = isinstance(exposure, str) and exposure == "auto"
        if not (auto or isinstance(exposure, numbers.Real) and not isinstance(exposure, bool) and exposure > 0):
            raise ValueError(f'exposure must be "auto" or a positive number, got {exposure!r}')
        self.scene = load_scene(str(scene) if isinstance(scene, Path) else scene)
        if isinstance(scene, str) and scene == "room":
            hooks = ROOM_HOOKS if hooks is None else hooks
            targets = ROOM_TARGETS if targets is None else targets
        for what, val in (("hooks", hooks), ("targets", targets)):
            if val is None:
                raise ValueError(f"the lighting system needs {what}= (glob patterns); the scene's names are: "
                                 f"{', '.join(self.scene.names)}")
        self.hook_scene = self._hook_scene()
        self.hook_mask = select_faces(self.hook_scene, hooks, "hooks")
        self.target_mask = select_faces(self.scene, targets, "targets")
        aspect = self.FULL[0] / self.FULL[1]
        if isinstance(camera, Camera):
            self.camera = camera
        elif camera is not None:
            self.camera = Camera.from_config(camera, self.scene.bounds, aspect)
        elif self.scene.camera is not None:
            self.camera = self.scene.camera
        else:
            self.camera = Camera.frame(self.scene.bounds, aspect)
        self._setup(types, positions, reference_distance, cutoff, supersample, hook_offset, seed)
        # resolved once, here: every entry's media and the dim-light cutoff share it
        self.exposure = self.auto_exposure() if auto else float(exposure)

    def _hook_scene(self) -> Scene:
        """The scene whose faces the hook patterns select: the scene itself."""
        return self.scene

    def _setup(self, types, positions, reference_distance, cutoff, supersample, hook_offset, seed):
        """The light types, the space (a box around the scene, the hooks and the eye), the
        eq. 1 layout, the dispersion defaults and the tracer: what follows from the scene,
        its hooks and targets and the camera."""
        diag = self.scene.diagonal
        self.types = parse_types(types, diag)
        self.positions = int(positions)
        if self.positions < 1:
            raise ValueError(f"positions must be >= 1, got {positions}")
        self.r0 = float(reference_distance) if reference_distance else diag / 4
        self.cutoff = float(cutoff)
        self.supersample = int(supersample)
        self.hook_offset = float(hook_offset) * diag
        self.seed = int(seed)
        # The space's box holds the scene, the hooks and the eye.
        b = np.array([np.minimum.reduce([self.scene.bounds[0], self.hook_scene.bounds[0], self.camera.position]),
                      np.maximum.reduce([self.scene.bounds[1], self.hook_scene.bounds[1], self.camera.position])])
        # margin: lights are pushed off their hooks by up to hook_offset + 0.75 × area size
        margin = 0.05 * diag + self.hook_offset + 0.75 * max([t.size for t in self.types if t.kind == "area"] + [0])
        lo, hi = b[0] - margin, b[1] + margin
        self.space = Space([Real(n, lo[i % 3], hi[i % 3]) for i, n in enumerate(DIMS)]
                           + [Choice("type", [t.name for t in self.types])])
        tw, th = self.THUMB
        self._levels = 3
        self.output_names = [f"y{i}" for i in range(len(output_vectors(np.zeros((1, th, tw, 3)))[0]))]
        self._lum_c = mean_luminance_functional((th, tw), self._levels)
        n_cand = self.positions * len(self.types)
        self.defaults = {"method": "selection", "n": min(584, n_cand), "samples": n_cand, "candidates": True,
                         "batch": 8 * len(self.types), "arrangement": "hierarchy", "branching": 8, "height": 3,
                         "arrange_on": "outputs"}
        self.tracer = Tracer(self.scene.vertices, self.scene.faces)
        self._gb = {}

    def __getstate__(self):
        # workers retrace the G-buffers they need rather than receive every one pickled
        d = dict(self.__dict__)
        d["_gb"] = {}
        return d

    # -- shared G-buffers -----------------------------------------------------------------------
    #: shadow-ray offset, fraction of the scene's diagonal
    shadow_bias = 1e-4

    def _albedo_image(self, width, height):
        """A per-pixel albedo ``(height, width, 3)`` replacing the surfaces' (the photo
        system's photograph), or None: the parts' materials."""
        return None

    def gbuffer(self, width: int, height: int):
        """The primary hits at ``width × height`` (traced once, then cached)."""
        key = (width, height)
        if key not in self._gb:
            self._gb[key] = gbuffer(self.tracer, self.scene, self.camera, width, height,
                                    self._albedo_image(width, height), self.shadow_bias)
        return self._gb[key]

    def auto_exposure(self) -> float:
        """The exposure that maps the 99th percentile of thumbnail luminance over the first 64
        candidates to 0.9 (1.0 where they are all black). Renders those 64 thumbnails; the
        constructor calls it once for ``exposure="auto"`` and stores the result."""
        Y = luminance(self.images(self.candidates()[:64], *self.THUMB, self.supersample))
        p = float(np.percentile(Y, 99))
        return 0.9 / p if p > 0 else 1.0

    # -- candidates and the cutoff --------------------------------------------------------------
    def candidates(self, seed: int | None = None) -> np.ndarray:
        """The candidate set L, ``(H·T, 7)`` input vectors, position-major (see
        :func:`make_candidates`). Same seed, same set."""
        return make_candidates(self.hook_scene, self.hook_mask, self.target_mask, self.positions, self.types,
                               self.hook_offset, self.seed if seed is None else seed, target_scene=self.scene)

    def mean_luminance(self, Y: np.ndarray) -> np.ndarray:
        """Mean thumbnail luminance ``(b,)`` recovered from eq. 1 output vectors ``(b, k)``."""
        return np.asarray(Y, float) @ self._lum_c

    def reject(self, Y: np.ndarray) -> np.ndarray:
        """The dim-light cutoff (fig. 1's ``find_dims``): True for rows whose mean thumbnail
        luminance is under ``cutoff`` × the maximum luminance value, taken as the luminance
        the gallery's exposure shows as full white (1 / exposure). A fixed threshold, so a
        row's fate does not depend on the batch it is evaluated in."""
        m = self.mean_luminance(Y)
        return ~np.isfinite(m) | (m < self.cutoff / self.exposure)

    # -- mapping ----------------------------------------------------------------------------------
    def _check(self, X):
        X = np.asarray(X, float)
        if X.ndim == 1:
            X = X[None]
        if X.ndim != 2 or X.shape[1] != self.space.d:
            raise ValueError(f"lighting input vectors must be (b, {self.space.d}) "
                             f"[{', '.join(self.space.names)}], got shape {X.shape}")
        return X

    def images(self, X, width: int, height: int, supersample: int = 1, full_samples: bool = False) -> np.ndarray:
        """Linear radiance images ``(b, height, width, 3)`` of the lights ``X``."""
        X = self._check(X)
        G = self.gbuffer(width * supersample, height * supersample)
        ok = self.space.contains(X)
        if not ok.any():
            return np.zeros((len(X), height, width, 3), np.float32)
        imgs = downsample(render_chunked(self.tracer, G, light_arrays(X[ok], self.types, full=full_samples), self.r0),
                          supersample)
        if ok.all():
            return imgs                   # no copy into a second buffer: the usual case
        out = np.zeros((len(X), height, width, 3), np.float32)
        out[ok] = imgs
        return out

    def map(self, X):
        """Eq. 1 output vectors ``(b, k)`` of the lights' thumbnails, as shown (each channel
        clipped at full white, unless ``clip_white=False``); NaN rows for input vectors
        outside the space."""
        X = self._check(X)
        tw, th = self.THUMB
        thumbs = self.images(X, tw, th, self.supersample)
        if self.clip_white:
            np.minimum(thumbs, np.float32(1.0 / self.exposure), out=thumbs)
        Y = output_vectors(thumbs, self._levels)
        Y[~self.space.contains(X)] = np.nan
        return Y

    # -- media ------------------------------------------------------------------------------------
    def render(self, X, folder, ids, progress=None):
        """Media of the gallery lights, rendered in chunks of ``LIGHTS_PER_CHUNK`` from the
        shared 512×400 G-buffer (:func:`._render.plan_chunks`: one light class each, by
        position); files are encoded on two writer threads (zlib and PNG encoding release the
        GIL) while the next chunk renders, and at most about four chunks of images wait for
        them. Records come back in the order of ``X``."""
        from concurrent.futures import ThreadPoolExecutor
        X = self._check(X)
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        fw, fh = self.FULL
        chunk = LIGHTS_PER_CHUNK
        exposure = self.exposure
        futures = []
        ok = self.space.contains(X)
        cls = np.full(len(X), OUTSIDE_SPACE)
        cls[ok] = light_arrays(X[ok], self.types).cls
        chunks = plan_chunks(X[:, :3], cls, chunk)            # the files do not care in which order
        done = 0
        with ThreadPoolExecutor(2, thread_name_prefix="dg-media") as writer:
            for rows in chunks:
                imgs = self.images(X[rows], fw, fh, 1, full_samples=True)
                for img, r in zip(imgs, rows):
                    futures.append(writer.submit(self._write_media, folder, ids[r], img, X[r], exposure))
                # at most ~4 chunks of images wait for the writers (bounded memory)
                for f in futures[max(0, len(futures) - 5 * chunk):len(futures) - 4 * chunk]:
                    f.result()
                done += len(rows)
                if progress:
                    progress(done, len(X))
            records = [f.result() for f in futures]
        out = [None] * len(X)                                   # back in the caller's order
        for r, rec in zip(np.concatenate(chunks) if chunks else [], records):
            out[r] = rec
        return out

    def _write_media(self, folder, eid, img, x, exposure):
        """Write one light's media. The linear image is the radiance times the gallery's
        exposure (one constant for all entries, so sums stay physical): 1.0 is white, and
        the viewer's palette at exposure 1 shows what the PNGs show."""
        img = np.asarray(img, np.float32) * np.float32(exposure)
        # PNGs at zlib level 3, not 6: writing media, not rendering, bounds a gallery's time
        # (docs/systems/lighting-system-notes.md has the measurements)
        lin = write_linear(folder / f"{eid}.full.f16.gz", img)
        write_png(folder / f"{eid}.full.png", tonemap(img), level=3)
        medium = downsample(img, self.FULL[0] // self.MEDIUM[0])
        write_png(folder / f"{eid}.medium.png", tonemap(medium), level=3)
        # box filters compose: the thumbnail is the medium image's box filter
        thumb = downsample(medium, self.MEDIUM[0] // self.THUMB[0])
        write_png(folder / f"{eid}.thumb.png", tonemap(thumb), level=3)
        t = self.types[int(x[6])]
        return {"thumb": f"media/{eid}.thumb.png", "medium": f"media/{eid}.medium.png",
                "full": f"media/{eid}.full.png", "linear": {"path": f"media/{eid}.full.f16.gz", **lin},
                "detail": {"type": t.name, "class": t.kind, "shadows": t.shadows, "falloff": t.falloff,
                           "position": [round(float(v), 4) for v in x[:3]],
                           "aim": [round(float(v), 4) for v in x[3:6]], "exposure": round(float(exposure), 6)}}

    # -- export -----------------------------------------------------------------------------------
    def export(self, x, fmt="json"):
        """One light (or a ``(k, 7)`` set) as ``.json`` or ``.gltf`` (KHR_lights_punctual)."""
        return export_lights(self, np.atleast_2d(np.asarray(x, float)), fmt)

    def export_palette(self, design, fmt: str = "gltf") -> tuple[str, bytes]:
        """Export a palette design — the viewer's *export lighting* file (``lighting.json``,
        a dict or a path) — as glTF or JSON: each slot's light with its intensity times the
        slot's intensity and its colour times the slot's temperature multipliers.

        The display exposure (the palette's × the gallery's) is kept as ``exposure`` (JSON)
        or in the glTF asset's ``extras``.
        """
        X, gains, rgb, design = palette_lights(design, self.space)
        cols = [np.asarray(self.types[int(x[6])].colour) * np.asarray(c) for x, c in zip(X, rgb)]
        exposure = float(design.get("exposure", 1.0)) * self.exposure
        return export_lights(self, X, fmt, intensities=gains, colours=cols, exposure=exposure)

    def describe(self) -> dict:
        """The gallery's record of the scene: its source and names, the camera, the light
        types and the reference distance."""
        return {"scene": self.scene.source, "names": self.scene.names, "camera": self.camera.to_dict(),
                "types": [t.to_dict() for t in self.types], "reference_distance": self.r0}

    def __repr__(self):
        return (f"<{type(self).__name__} {self.scene.source!r}: {len(self.scene.faces)} triangles, "
                f"{self.positions}×{len(self.types)} candidate lights → {self.d_out} outputs>")
