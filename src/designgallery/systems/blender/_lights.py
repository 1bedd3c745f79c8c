"""The ``blender-lights`` system: the paper's light placement (Marks et al. 1997, §2) on a
``.blend`` scene of the user's own.

Light hooks and light targets are Blender objects or collections (glob patterns over their
names). The candidate set is H hook positions (area-weighted samples of the hooks'
evaluated, world-space triangles, pushed off the surface along its normal) × the T light
types of :data:`TYPES` (point, spot and area lights, with and without shadows, soft and
hard), each aimed at a sample of the target surfaces. Input vector
``[px, py, pz, ax, ay, az, type]`` as in the built-in ``lighting`` system.

Each candidate is rendered *alone* by Cycles: the scene's own lights are hidden and the
world is black, so images are the light's own contribution in scene-linear light (EXR,
no view transform) and the palette's sum of images is the render of the lights together,
up to sampling noise (indirect light is clamped per sample and caustics are off, see
:attr:`BlenderLightsSystem.cycles_settings`). (Emissive materials would be counted in every
image; the example has none.) The mapping is eq. 1 on the linear thumbnail (Manhattan), with the paper's
dim-light cutoff; the gallery is selection to 584 in an 8-way hierarchy of height 3.
"""
from __future__ import annotations

import fnmatch
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ...space import Choice, Real, Space
from ..lighting._output import mean_luminance_functional
from ..lighting._systems import DIMS
from . import _bpy
from ._render import LEVELS, output_size, render_output_vector, write_media
from ._system import _Blend, _save_copy

__all__ = ["BlenderLightsSystem", "BlenderLightType", "TYPES"]

STAGE = "dg-lights"


@dataclass(frozen=True)
class BlenderLightType:
    """A light type: Blender light ``kind`` (POINT, SPOT, AREA), shadows, size (radius of a
    point or spot light, side of a square area light) and spot cone, relative to the
    scene's diagonal; ``intensity`` multiplies the power P = intensity × (diagonal / 4)²."""

    name: str
    kind: str
    shadows: bool = True
    size: float = 0.005
    spot: float = 45.0
    blend: float = 0.15
    intensity: float = 1.0


TYPES = (
    BlenderLightType("point", "POINT", True, 0.005),
    BlenderLightType("point-soft", "POINT", True, 0.04),
    BlenderLightType("point-unshadowed", "POINT", False, 0.005, intensity=0.7),
    # a Blender spot of power P is as bright on its axis as a point light of P, masked by its
    # cone: the narrower ones get more power, so they are not all lost to the dim-light cutoff
    BlenderLightType("spot-narrow", "SPOT", True, 0.005, spot=24.0, blend=0.1, intensity=24.0),
    BlenderLightType("spot-medium", "SPOT", True, 0.01, spot=50.0, blend=0.2, intensity=8.0),
    BlenderLightType("spot-wide", "SPOT", True, 0.02, spot=100.0, blend=0.3, intensity=3.0),
    BlenderLightType("area-small", "AREA", True, 0.03, intensity=2.0),
    BlenderLightType("area-large", "AREA", True, 0.08, intensity=2.0),
)

#: Cycles' point light of power P gives radiance P / (4π² r²) on a white diffuse surface at
#: distance r; the base power makes that ≈ 1 at the reference distance (exposure 'auto' sets the rest)
_BASE_POWER = 4 * math.pi ** 2


def _triangles(bpy, objects) -> np.ndarray:
    """World-space triangles ``(m, 3, 3)`` of the objects' evaluated meshes (modifiers applied)."""
    dg = bpy.context.evaluated_depsgraph_get()
    out = []
    for ob in objects:
        ev = ob.evaluated_get(dg)
        me = ev.to_mesh()
        try:
            me.calc_loop_triangles()
            v = np.empty(len(me.vertices) * 3)
            me.vertices.foreach_get("co", v)
            t = np.empty(len(me.loop_triangles) * 3, np.int64)
            me.loop_triangles.foreach_get("vertices", t)
            M = np.array(ev.matrix_world)
            v = v.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]
            out.append(v[t.reshape(-1, 3)])
        finally:
            ev.to_mesh_clear()
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


def _select(bpy, patterns, what) -> list:
    """Mesh objects named by ``patterns`` (an object's name, or a collection's: all its
    mesh objects, nested collections included)."""
    if isinstance(patterns, str):
        patterns = [patterns]
    if not patterns:
        raise ValueError(f"{what} must name at least one object or collection")
    chosen = {}
    for pat in patterns:
        hit = [o for o in bpy.data.objects if fnmatch.fnmatchcase(o.name, pat)]
        for c in bpy.data.collections:
            if fnmatch.fnmatchcase(c.name, pat):
                hit += list(c.all_objects)
        hit = [o for o in hit if o.type in ("MESH", "CURVE", "SURFACE", "META", "FONT")]
        if not hit:
            names = sorted(o.name for o in bpy.data.objects if o.type == "MESH") + \
                sorted(f"{c.name} (collection)" for c in bpy.data.collections)
            raise ValueError(f"{what} {pat!r} names no mesh object or collection; the file has: {', '.join(names)}")
        chosen.update({o.name: o for o in hit})
    return list(chosen.values())


def _surface_points(tris: np.ndarray, k: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """``k`` area-weighted uniform points on triangles, with the triangles' unit normals."""
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    n = np.cross(e1, e2)
    area = np.linalg.norm(n, axis=1)
    keep = area > 0
    tris, e1, e2, n, area = tris[keep], e1[keep], e2[keep], n[keep], area[keep]
    i = rng.choice(len(tris), k, p=area / area.sum())
    u, v = rng.random(k), rng.random(k)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    p = tris[i, 0] + u[:, None] * e1[i] + v[:, None] * e2[i]
    return p, n[i] / area[i, None]


def _stage(bpy):
    """Prepare the open file for lone-light renders: hide the scene's lights, a black world,
    one hidden light object per type (shown one at a time)."""
    sc = bpy.context.scene
    for ob in sc.objects:
        if ob.type == "LIGHT":
            ob.hide_render = True
    w = bpy.data.worlds.new(STAGE)
    w.use_nodes = False
    w.color = (0.0, 0.0, 0.0)
    sc.world = w
    coll = bpy.data.collections.new(STAGE)
    sc.collection.children.link(coll)
    for i, t in enumerate(TYPES):
        ob = bpy.data.objects.new(f"{STAGE}-{i}", bpy.data.lights.new(f"{STAGE}-{i}", t.kind))
        coll.objects.link(ob)
        ob.hide_render = True


def place(bpy, ob, t: BlenderLightType, x, diag: float, gain: float = 1.0, rgb=(1.0, 1.0, 1.0)) -> None:
    """Set light object ``ob`` to type ``t`` at ``x[:3]`` aimed at ``x[3:6]``."""
    from mathutils import Vector
    L = ob.data
    if L.type != t.kind:
        L.type = t.kind
    r0 = diag / 4
    L.energy = float(t.intensity * gain * _BASE_POWER * r0 * r0)
    L.color = tuple(float(c) for c in rgb)
    L.use_shadow = bool(t.shadows)
    if t.kind == "AREA":
        L.shape, L.size = "SQUARE", float(t.size * diag)
    else:
        L.shadow_soft_size = float(t.size * diag)
    if t.kind == "SPOT":
        L.spot_size, L.spot_blend = math.radians(t.spot), float(t.blend)
    ob.location = Vector(np.asarray(x[:3], float).tolist())
    d = Vector(np.asarray(x[3:6], float).tolist()) - ob.location
    if d.length > 0:
        ob.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()
    ob.visible_camera = False           # a light is what it does to the scene, not a bright dot


class BlenderLightsSystem(_Blend):
    """The paper's light selection and placement on a ``.blend`` scene.

    Parameters
    ----------
    blend : path or "example"
    hooks, targets : list of str
        Object or collection names (glob patterns): light-hook and light-target surfaces.
        Default for the example: ``["Floor", "Wall"]`` and ``["Props"]``.
    positions : int
        H, hook positions (|L| = H × 8).
    hook_offset : float
        How far lights sit off their hooks, a fraction of the scene's diagonal (area
        lights add half their size).
    cutoff : float
        Dim-light cutoff c: lights whose thumbnail's mean luminance is under c × the
        luminance shown as white (1 / exposure) are dropped.
    exposure : float or "auto"
        ``"auto"``: maps the 99th percentile of thumbnail luminance over the first 32
        candidates to 0.9 (one constant for every entry, so sums stay physical).
    thumbnail, supersample, samples : the mapping's render (default 32×25, 16 samples).
    full, full_samples : the entries' media; never denoised (a denoised image is not linear in the light).
    seed : int
        Seed of the candidate set and of Cycles.
    """

    name = "blender-lights"
    media_kinds = ("thumb", "medium", "full", "linear")
    palette = True
    export_formats = ("json", "py", "blend")

    def __init__(self, *, blend="example", hooks: Sequence[str] | None = None, targets: Sequence[str] | None = None,
                 positions: int = 100, hook_offset: float = 0.01, cutoff: float = 0.02, exposure="auto",
                 thumbnail=(32, 25), supersample: int = 1, samples: int = 16, full=(128, 100),
                 full_samples: int = 32, seed: int = 0, threads: int = 1):
        self._options = {"blend": str(blend), "hooks": hooks, "targets": targets, "positions": positions,
                         "hook_offset": hook_offset, "cutoff": cutoff, "exposure": exposure,
                         "thumbnail": list(thumbnail), "supersample": supersample, "samples": samples,
                         "full": list(full), "full_samples": full_samples, "seed": seed, "threads": threads}
        if str(blend) == "example":
            hooks = ["Floor", "Wall"] if hooks is None else hooks
            targets = ["Props"] if targets is None else targets
        for what, v in (("hooks", hooks), ("targets", targets)):
            if v is None:
                raise ValueError(f"the blender-lights system needs {what}= (object or collection names)")
        if exposure != "auto" and (isinstance(exposure, bool) or not isinstance(exposure, (int, float))):
            raise ValueError(f"exposure must be a number or 'auto', got {exposure!r}")
        self._init_render(blend, thumbnail, supersample, samples, False, full, full_samples, False,
                          1.0 if exposure == "auto" else exposure, seed, threads)
        self._exposure = exposure if exposure == "auto" else float(exposure)
        if isinstance(positions, bool) or not isinstance(positions, int) or positions < 1:
            raise ValueError(f"positions must be an integer ≥ 1, got {positions!r}")
        self.positions, self.cutoff, self.hook_offset = positions, float(cutoff), float(hook_offset)
        self.types = TYPES
        bpy = _bpy.session(self.blend)         # the file as it is (nothing staged yet)
        hook_obs, target_obs = _select(bpy, hooks, "hooks"), _select(bpy, targets, "targets")
        self.hook_tris, self.target_tris = _triangles(bpy, hook_obs), _triangles(bpy, target_obs)
        for what, t in (("hooks", self.hook_tris), ("targets", self.target_tris)):
            if not len(t):
                raise ValueError(f"{what} {list(hooks if what == 'hooks' else targets)} have no surface (no triangles)")
        pts = []
        for ob in bpy.context.scene.objects:
            if ob.type == "MESH" or ob.type == "CAMERA":
                pts += [np.array(ob.matrix_world) @ np.r_[c[:], 1.0] for c in ob.bound_box] if ob.type == "MESH" \
                    else [np.r_[np.array(ob.matrix_world.translation), 1.0]]
        pts = np.array(pts)[:, :3]
        lo, hi = pts.min(0), pts.max(0)
        self.diagonal = float(np.linalg.norm(hi - lo))
        m = 0.05 * self.diagonal + self.hook_offset * self.diagonal + max(t.size for t in TYPES) * self.diagonal
        self.space = Space([Real(n, float(lo[i % 3] - m), float(hi[i % 3] + m)) for i, n in enumerate(DIMS)]
                           + [Choice("type", [t.name for t in TYPES])])
        w, h = self.thumbnail[0] // self.supersample, self.thumbnail[1] // self.supersample
        self.output_names = [f"y{i}" for i in range(output_size(h, w, False))]
        self._lum_c = mean_luminance_functional((h, w), levels=LEVELS)
        n_cand = self.positions * len(TYPES)
        self.defaults = {"method": "selection", "n": min(584, n_cand), "samples": n_cand, "candidates": True,
                         "batch": 16, "arrangement": "hierarchy", "branching": 8, "height": 3,
                         "arrange_on": "outputs"}

    #: Lone lights are rendered with few samples: indirect light is clamped per sample at the
    #: reference radiance (a light of intensity 1 at a quarter of the diagonal gives ≈ 1, see
    #: _BASE_POWER; white is several times that), and caustics are off, so a stray path through the
    #: glossy props does not leave white fireflies. Both are per-light-path operations, so
    #: images still add (the palette test holds the sum to the noise of a render of both).
    cycles_settings = {"sample_clamp_direct": 0.0, "sample_clamp_indirect": 1.0,
                       "caustics_reflective": False, "caustics_refractive": False}

    def _session(self):
        return _bpy.session(self.blend, _stage, STAGE)

    # -- candidates and the cutoff ---------------------------------------------------------------
    def candidates(self, seed: int | None = None) -> np.ndarray:
        """The candidate set ``(H·T, 7)``, position-major: H hook points, each pushed off
        its surface (towards the side the target lies on), one aim point per position,
        every light type. Same seed, same set."""
        rng = np.random.default_rng(self.seed if seed is None else seed)
        p, n = _surface_points(self.hook_tris, self.positions, rng)
        a, _ = _surface_points(self.target_tris, self.positions, rng)
        side = np.sign(np.einsum("ij,ij->i", a - p, n))
        side[side == 0] = 1
        X = []
        for j, t in enumerate(TYPES):
            off = self.hook_offset * self.diagonal + (t.size * self.diagonal / 2 if t.kind == "AREA" else 0)
            q = p + (side * off)[:, None] * n
            X.append(np.c_[q, a, np.full(self.positions, j)])
        X = np.stack(X, 1).reshape(-1, 7)
        return X

    def mean_luminance(self, Y) -> np.ndarray:
        return np.asarray(Y, float) @ self._lum_c

    @property
    def exposure(self) -> float:
        if self._exposure == "auto":
            from ...metrics import luminance
            from ._render import box
            X = self.candidates()[:32]
            bpy = self._session()
            Y = np.concatenate([luminance(box(self._image(x, bpy), self.supersample)).ravel() for x in X])
            p = float(np.percentile(Y, 99))
            self._exposure = 0.9 / p if p > 0 else 1.0
        return self._exposure

    def reject(self, Y) -> np.ndarray:
        """The dim-light cutoff (fig. 1's ``find_dims``): a fixed threshold, cutoff × the
        luminance the gallery's exposure shows as white, so a row's fate does not depend on
        its batch."""
        m = self.mean_luminance(Y)
        return ~np.isfinite(m) | (m < self.cutoff / self.exposure)

    # -- mapping ----------------------------------------------------------------------------------
    def _image(self, x, bpy, full=False) -> np.ndarray:
        """The lone light ``x`` rendered in linear light (unscaled)."""
        j = int(x[6])
        for i in range(len(TYPES)):
            bpy.data.objects[f"{STAGE}-{i}"].hide_render = i != j
        place(bpy, bpy.data.objects[f"{STAGE}-{j}"], TYPES[j], x, self.diagonal)
        return self._render(bpy, full)

    def map(self, X):
        """Eq. 1 output vectors of the lone lights' linear thumbnails; NaN rows outside the space."""
        X = np.atleast_2d(np.asarray(X, float))
        Y = np.full((len(X), self.d_out), np.nan)
        ok = self.space.contains(X)
        bpy = self._session() if ok.any() else None
        for i in np.flatnonzero(ok):
            Y[i] = render_output_vector(self._image(X[i], bpy), self.supersample, False, None)
        return Y

    def render(self, X, folder, ids, progress=None):
        """Full-size linear renders (the palette's images, × the gallery's exposure: 1.0 is
        white) and their PNGs."""
        X = np.atleast_2d(np.asarray(X, float))
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        exposure = self.exposure
        bpy = self._session()
        out = []
        for k, (x, eid) in enumerate(zip(X, ids)):
            rec = write_media(folder, eid, self._image(x, bpy, full=True), exposure, True, medium=self.full[0])
            t = TYPES[int(x[6])]
            rec["detail"] = {"type": t.name, "class": t.kind.lower(), "shadows": t.shadows,
                             "position": [round(float(v), 4) for v in x[:3]],
                             "aim": [round(float(v), 4) for v in x[3:6]], "exposure": round(float(exposure), 6)}
            out.append(rec)
            if progress:
                progress(k + 1, len(X))
        return out

    # -- export -----------------------------------------------------------------------------------
    def export(self, x, fmt="json"):
        """One light (or a ``(k, 7)`` set): ``py`` a snippet adding it to the open file,
        ``blend`` the file with it added (the scene's own lights and world untouched)."""
        X = np.atleast_2d(np.asarray(x, float))
        if fmt == "json" and len(X) == 1:
            return super().export(X[0], fmt)
        return self._export(X, [1.0] * len(X), [(1.0, 1.0, 1.0)] * len(X), None, fmt)

    def export_palette(self, design, fmt: str = "blend") -> tuple[str, bytes]:
        """A palette design (the viewer's *export lighting* file, a dict or a path) as a
        ``.blend`` with its lights added, or a ``.py`` snippet: each slot's light, its power
        times the slot's intensity, its colour the slot's. The palette's exposure (× the
        gallery's) becomes the scene's view exposure, in stops, with the Standard view."""
        from ...export import palette_lights
        X, gains, cols, design = palette_lights(design, self.space)
        exposure = float(design.get("exposure", 1.0)) * self.exposure
        return self._export(X, gains, cols, exposure, fmt)

    def _export(self, X, gains, cols, exposure, fmt):
        if fmt == "json":
            recs = [{"type": TYPES[int(x[6])].name, "position": x[:3].tolist(), "aim": x[3:6].tolist(),
                     "intensity": g, "rgb": list(c)} for x, g, c in zip(X, gains, cols)]
            return ".json", json.dumps({"system": self.name, "lights": recs, "exposure": exposure}, indent=2).encode()
        specs = [(asdict(TYPES[int(x[6])]), [float(v) for v in x[:6]], g, list(c)) for x, g, c in zip(X, gains, cols)]
        if fmt == "py":
            return ".py", _snippet(specs, self.diagonal, exposure).encode()
        if fmt == "blend":
            bpy = _bpy.session(self.blend)      # the user's file as it is, not the lone-light stage
            try:
                ns = {}
                exec(_snippet(specs, self.diagonal, exposure), ns)
                return ".blend", _save_copy(bpy)
            finally:
                _bpy.reopen()
        raise ValueError(f"{self.name} exports {', '.join(self.export_formats)}, not {fmt!r}")


def _snippet(specs, diag, exposure) -> str:
    """A self-contained script adding the lights to the open file (collection 'Design Gallery')."""
    import inspect
    src = inspect.getsource(place).replace("np.asarray(x[:3], float).tolist()", "list(x[:3])") \
        .replace("np.asarray(x[3:6], float).tolist()", "list(x[3:6])")
    lines = ["# lights chosen in a Design Gallery (designgallery blender-lights)", "import math", "import bpy",
             "from types import SimpleNamespace as BlenderLightType", f"_BASE_POWER = {_BASE_POWER!r}", "",
             src, "",
             "coll = bpy.data.collections.new('Design Gallery')", "bpy.context.scene.collection.children.link(coll)",
             f"diag = {diag!r}"]
    for i, (t, x, g, c) in enumerate(specs):
        lines.append(f"t = BlenderLightType(**{t!r})")
        name = f"DG {t['name']} {i}"
        lines.append(f"ob = bpy.data.objects.new({name!r}, bpy.data.lights.new({name!r}, t.kind))")
        lines.append("coll.objects.link(ob)")
        lines.append(f"place(bpy, ob, t, {x!r}, diag, {g!r}, {tuple(c)!r})")
    if exposure is not None:
        lines.append("vs = bpy.context.scene.view_settings")
        lines.append(f"vs.view_transform, vs.look, vs.exposure = 'Standard', 'None', math.log2({exposure!r})")
    return "\n".join(lines) + "\n"
