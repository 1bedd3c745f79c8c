"""The particle-system Design Gallery (Marks et al. 1997, §4.3).

An animator's hand-made first draft of a beam effect (``draft``) is refined by a gallery
of variations: the input vector is the subset of particle controls the animator wants
tweaked (``controls``), by default each over a neighbourhood of the draft
(:meth:`Space.neighbourhood`, the paper's "random sample over neighbourhood"). The origin,
direction and colour of the beam stay fixed.

The mapping is subsampled as in the paper: only every ``stride``-th (500th) particle is
simulated and the state is examined at two instants, midway and at the end; the output
vector is the six measures of :mod:`._stats` at each instant (12 numbers), compared with
the Euclidean metric. Media are rendered with every particle.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Sequence

import numpy as np

from ...media import write_animation, write_png
from ...space import Integer, Real, Space
from .._base import System
from . import _engine, _render, _stats
from ._scene import DEFAULT_CAMERA, DEFAULT_SURFACES, camera_basis, compile_surfaces

__all__ = ["ParticleSystem", "CATALOGUE", "DRAFT"]

#: every control: name → (low, high, log) — the widest range an animator may ask for
CATALOGUE = {
    "speed": (0.5, 50.0, True),        # mean speed along the beam, m/s
    "speed_sd": (0.0, 10.0, False),    # std of the speed along the beam, m/s
    "lateral_sd": (0.0, 10.0, False),  # std of each velocity component across the beam, m/s
    "accel_x": (-20.0, 20.0, False),   # constant acceleration (gravity + wind), m/s²
    "accel_y": (-20.0, 20.0, False),
    "accel_z": (-20.0, 20.0, False),
    "rate": (500.0, 200_000.0, True),  # particles per second
    "lifetime": (0.1, 8.0, True),      # seconds
    "resilience": (0.0, 1.0, False),   # coefficient of restitution of the surfaces
    "friction": (0.0, 2.0, False),     # Coulomb friction coefficient of the surfaces
}
NORMAL_RANGE = (-1.0, 1.0)             # each component of a surface-normal perturbation vector

#: the animator's hand-made first draft (a blue beam striking a shield)
DRAFT = {"speed": 10.0, "speed_sd": 1.0, "lateral_sd": 0.5, "accel_x": 0.0, "accel_y": 0.0,
         "accel_z": -4.0, "rate": 20_000.0, "lifetime": 1.5, "resilience": 0.5, "friction": 0.3}


class ParticleSystem(System):
    """A particle beam refined around an animator's sketch.

    Parameters (keyword-only)
    ----------
    controls : list of str or dict, optional
        The controls to tweak. A string names a control (one of :data:`CATALOGUE`,
        ``seed``, or ``<surface>_nx|ny|nz`` for a surface-normal perturbation); its range is
        the ``neighbourhood`` of the draft. A dict ``{name, low, high[, log]}`` gives the
        range explicitly. Default: all of :data:`CATALOGUE` plus the normal perturbations of
        every surface.
    draft : dict, optional
        Values of the controls in the first draft (also the fixed values of the controls not
        tweaked); overrides :data:`DRAFT`.
    neighbourhood : float
        Half-width of each named control's range around the draft, as a fraction of its
        catalogue range in unit coordinates (log controls: multiplicative). Default 0.2.
    duration : float
        Animation length T in seconds (default 4).
    steps : int
        Simulation steps over T (even; default 96, so ``dt = T/steps``). The midway instant is
        step ``steps/2``.
    stride : int
        Simulate only every ``stride``-th particle in the mapping (paper: 500).
    seed : int
        The fixed random seed of every candidate (unless ``seed`` is a control): all
        candidates share their random numbers, so the mapping is a smooth function of the
        controls and every animation is reproducible.
    origin, direction, colour : 3 floats
        The fixed beam origin (m), average direction and linear RGB colour.
    surfaces : list of dict
        Collision surfaces (see :mod:`._scene`); default a deck, a block and a shield.
    camera : dict
        ``eye``, ``target``, ``up``, ``fov`` (degrees).
    size : (width, height)
        Thumbnail and animation frame size in pixels (default 160×120).
    fps : float
        Animation frame rate (frames fall on simulation steps; default 12).
    still_time : float, optional
        Also render a larger still (``full`` medium) at this time in seconds.
    still_size : (width, height)
        Size of that still (default 320×240).
    exposure : float
        Fixed exposure of the glow (see :mod:`._render`).
    equalize : bool
        Ask the dispersion to scale the 12 outputs to equal dynamic ranges
        (``scale = {"equalize": True}``); ``False`` is the paper's plain Euclidean metric.
    """

    name = "particles"
    metric = "euclidean"

    def __init__(self, *, controls: Sequence | None = None, draft: dict | None = None,
                 neighbourhood: float = 0.2, duration: float = 4.0, steps: int = 96, stride: int = 500,
                 seed: int = 0, origin=(0.0, 0.0, 1.2), direction=(1.0, 0.0, -0.15),
                 colour=(0.35, 0.65, 1.0), surfaces: list | None = None, camera: dict | None = None,
                 size=(160, 120), fps: float = 12.0, still_time: float | None = None,
                 still_size=(320, 240), exposure: float = 0.03, equalize: bool = True):
        self._options = {k: v for k, v in dict(
            controls=controls, draft=draft, neighbourhood=neighbourhood, duration=duration, steps=steps,
            stride=stride, seed=seed, origin=list(origin), direction=list(direction), colour=list(colour),
            surfaces=surfaces, camera=camera, size=list(size), fps=fps, still_time=still_time,
            still_size=list(still_size), exposure=exposure, equalize=equalize).items() if v is not None}
        if not (duration > 0 and np.isfinite(duration)):
            raise ValueError(f"particles: duration must be a positive number of seconds, got {duration!r}")
        if int(steps) != steps or steps < 2 or steps % 2:
            raise ValueError(f"particles: steps must be an even integer ≥ 2, got {steps!r}")
        if int(stride) != stride or stride < 1:
            raise ValueError(f"particles: stride must be a positive integer, got {stride!r}")
        self.duration, self.steps, self.stride = float(duration), int(steps), int(stride)
        self.dt = self.duration / self.steps
        self.seed = int(seed)
        self.origin = np.asarray(origin, float)
        if self.origin.shape != (3,):
            raise ValueError(f"particles: origin must be 3 numbers, got {origin!r}")
        d, b1, b2 = _engine.beam_basis(direction)
        self.beam = (self.origin, d, b1, b2)
        self.colour = np.asarray(colour, float)
        if self.colour.shape != (3,) or np.any(self.colour < 0) or not self.colour.max() > 0:
            raise ValueError(f"particles: colour must be 3 non-negative numbers, not all 0, got {colour!r}")
        self.surf = compile_surfaces(DEFAULT_SURFACES if surfaces is None else surfaces)
        self.camera = dict(DEFAULT_CAMERA if camera is None else camera)
        self.size = (int(size[0]), int(size[1]))
        self.still_time = None if still_time is None else float(still_time)
        if self.still_time is not None and not 0 <= self.still_time <= self.duration:
            raise ValueError(f"particles: still_time must lie in [0, {self.duration}], got {still_time}")
        self.still_size = (int(still_size[0]), int(still_size[1]))
        if min(self.size + self.still_size) < 1:
            raise ValueError(f"particles: size and still_size must be positive pixel counts, got "
                             f"{size!r}, {still_size!r}")
        if not (fps > 0 and np.isfinite(fps)):
            raise ValueError(f"particles: fps must be a positive number, got {fps!r}")
        self.exposure = float(exposure)
        self.frame_step = max(1, int(round(1.0 / (fps * self.dt))))
        self.fps = 1.0 / (self.frame_step * self.dt)
        camera_basis(self.camera, *self.size)   # validate now

        # -- controls and the input space -------------------------------------------------
        self.catalogue = dict(CATALOGUE)
        for g in self.surf.names:
            for c in "xyz":
                self.catalogue[f"{g}_n{c}"] = (*NORMAL_RANGE, False)
        self.draft = {**DRAFT, **{f"{g}_n{c}": 0.0 for g in self.surf.names for c in "xyz"}}
        for k, v in (draft or {}).items():
            if k not in self.draft:
                raise ValueError(f"particles: draft has unknown control {k!r}; controls are "
                                 f"{', '.join(self.draft)}")
            self.draft[k] = float(v)
            if not np.isfinite(self.draft[k]) or (k in ("rate", "lifetime") and self.draft[k] <= 0):
                raise ValueError(f"particles: draft {k} must be a finite{' positive' if k in ('rate', 'lifetime') else ''} "
                                 f"number, got {v!r}")
        if controls is None:
            controls = list(CATALOGUE) + [f"{g}_n{c}" for g in self.surf.names for c in "xyz"]
        if not 0 < neighbourhood:
            raise ValueError(f"particles: neighbourhood must be > 0, got {neighbourhood}")
        dims = []
        for i, c in enumerate(controls):
            if isinstance(c, str):
                dims.append(self._neighbourhood_dim(c, neighbourhood))
            elif isinstance(c, dict):
                if "name" not in c or "low" not in c or "high" not in c:
                    raise ValueError(f"particles: controls[{i}] needs name, low and high, got {c!r}")
                self._check_control(c["name"])
                if c["name"] != "seed":
                    lo, hi, _ = self.catalogue[c["name"]]
                    if not lo <= float(c["low"]) < float(c["high"]) <= hi:
                        raise ValueError(f"particles: controls[{i}] ({c['name']}) needs {lo:g} <= low < high "
                                         f"<= {hi:g}, got {c['low']}, {c['high']}")
                if c["name"] == "seed":
                    dims.append(Integer("seed", int(c["low"]), int(c["high"])))
                else:
                    dims.append(Real(c["name"], float(c["low"]), float(c["high"]), log=bool(c.get("log", False))))
            else:
                raise ValueError(f"particles: controls[{i}] must be a name or a table, got {c!r}")
        self.space = Space(dims)
        self._cols = [self._param_index(n) for n in self.space.names]
        self.output_names = _stats.output_names()
        # Equal dynamic ranges (OutputScaling, median / 10–90 % range): with raw values the
        # beam spread in metres (10–90 % range ≈ 4.7 at the end) outweighs the log count (≈ 2.2)
        # and the log distances (≈ 0.7); see docs/systems/particles.md for the measurement.
        self.scale = {"equalize": True} if equalize else None
        self.media_kinds = ("thumb", "animation") + (("full",) if self.still_time is not None else ())
        self.defaults = {"method": "packing", "n": 256, "trials": 100_000, "batch": 16,
                         "arrangement": "map", "arrange_on": "outputs"}
        self.js = np.array([self.steps // 2, self.steps])

    # -- controls ---------------------------------------------------------------------------
    def _check_control(self, name):
        if name != "seed" and name not in self.catalogue:
            raise ValueError(f"particles: unknown control {name!r}; controls are "
                             f"{', '.join(self.catalogue)}, seed")

    def _neighbourhood_dim(self, name, fraction):
        self._check_control(name)
        if name == "seed":
            return Integer("seed", 0, 2 ** 31 - 1)
        lo, hi, log = self.catalogue[name]
        v = float(np.clip(self.draft[name], lo, hi))
        full = Space([Real(name, lo, hi, log=log)])
        return full.neighbourhood([v], fraction).dimensions[0]

    def _param_index(self, name):
        if name in _engine.PARAM_NAMES:
            return _engine.PARAM_NAMES.index(name)
        g, c = name.rsplit("_n", 1)
        return _engine.NP_BASE + 3 * self.surf.names.index(g) + "xyz".index(c)

    def params(self, X) -> np.ndarray:
        """Input vectors ``(b, d_in)`` → full engine parameter rows ``(b, NP)``."""
        X = np.atleast_2d(np.asarray(X, float))
        if X.shape[1] != self.space.d:
            raise ValueError(f"particles: expected input vectors of shape (batch, {self.space.d}), got {X.shape}")
        row = np.zeros(_engine.NP_BASE + 3 * self.surf.n_groups)
        for name, v in self.draft.items():
            row[self._param_index(name)] = v
        row[_engine.I_SEED] = self.seed
        P = np.tile(row, (X.shape[0], 1))
        P[:, self._cols] = X
        return P

    # -- export -----------------------------------------------------------------------------
    export_formats = ("json", "toml")

    def export(self, x, fmt: str = "json") -> tuple[str, bytes]:
        """``json``: the input vector; ``toml``: a ``[system]`` table whose ``draft`` is this
        entry (every control, tweaked or fixed), to start the next round of refinement from."""
        if fmt != "toml":
            return super().export(x, fmt)
        p = self.params(np.asarray(x, float))[0]
        vals = {n: float(p[self._param_index(n)]) for n in self.draft}
        seed = int(p[_engine.I_SEED])
        lines = ["# a particle-system draft exported from a Design Gallery entry",
                 "[system]", 'name = "particles"', f"seed = {seed}",
                 "draft = {" + ", ".join(f"{k} = {v!r}" for k, v in vals.items()) + "}", ""]
        return ".toml", "\n".join(lines).encode()

    # -- mapping ----------------------------------------------------------------------------
    def map(self, X) -> np.ndarray:
        """Subsampled simulation → ``(b, 12)`` output vectors (see :mod:`._stats`)."""
        P = self.params(X)
        bad = ~np.all(np.isfinite(P), axis=1) | (P[:, _engine.I_RATE] <= 0) | (P[:, _engine.I_LIFE] <= 0)
        P[bad, _engine.I_RATE] = 1.0
        P[bad, _engine.I_LIFE] = 1.0
        P[bad] = np.nan_to_num(P[bad])
        sums = _engine.stats_sums(P, self.beam, self.surf, self.dt, self.js, self.stride)
        Y = _stats.output_vectors_from_sums(sums, self.stride)
        Y[bad] = np.nan
        return Y

    def measures(self, X, stride=None) -> np.ndarray:
        """Un-logged measures ``(b, 2, 6)`` (count, mean r, std r, spread, |v̄|, velocity std)."""
        s = self.stride if stride is None else int(stride)
        return _stats.measures(_engine.stats_sums(self.params(X), self.beam, self.surf, self.dt, self.js, s), s)

    # -- media ------------------------------------------------------------------------------
    def frames(self, X, js=None, size=None, stride=1) -> np.ndarray:
        """Glowing sRGB frames ``(b, F, H, W, 3)`` uint8 at steps ``js`` (default: the animation's)."""
        w, h = size or self.size
        js = self.animation_steps() if js is None else np.asarray(js, int)
        cam = camera_basis(self.camera, w, h)
        I = _engine.render_frames(self.params(X), self.beam, self.surf, self.dt, js, cam, h, w, stride=stride)
        return _render.glow(I * stride, self.colour, self.exposure, _render.background(self.surf, cam, h, w))

    def animation_steps(self) -> np.ndarray:
        return np.arange(self.frame_step, self.steps + 1, self.frame_step)

    #: thumbnail stages (paper §4.3: "thumbnails from different stages" of the animation), as
    #: fractions of the duration: "start" at T/8, when the beam has just formed (at the first
    #: frames it is a dot at the nozzle), the midway instant the mapping examines, and the end
    stages = ("start", "middle", "end")
    stage_fractions = (0.125, 0.5, 1.0)

    def stage_steps(self) -> list[int]:
        """Simulation step of each stage (see :attr:`stages`), on an animation frame when one is near."""
        js = self.animation_steps()
        out = []
        for f in self.stage_fractions:
            j = max(1, int(round(f * self.steps)))
            if j == self.steps // 2:              # the thumbnail's own instant
                out.append(j)
                continue
            near = js[np.argmin(np.abs(js - j))]
            out.append(int(near) if abs(near - j) <= self.frame_step // 2 else j)
        return out

    def render(self, X, folder: Path, ids: Sequence[str], progress=None, chunk: int = 8) -> list[dict]:
        """Thumbnail (midway still), stage thumbnails (start, middle, end; the middle one is the
        thumbnail), animation sprite sheet and optional still, every particle."""
        X = np.atleast_2d(np.asarray(X, float))
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        js = self.animation_steps()
        mid = self.steps // 2
        mid_in = int(np.flatnonzero(js == mid)[0]) if mid in js else None
        sj = self.stage_steps()
        extra = [j for j in sj if j not in js and j != mid]        # stages between frames
        out = []
        pool = ThreadPoolExecutor(max_workers=2)   # PNG encoding releases the GIL
        pending = []
        for a in range(0, len(X), chunk):
            Xc = X[a:a + chunk]
            anim = self.frames(Xc, js)
            thumbs = anim[:, mid_in] if mid_in is not None else self.frames(Xc, [mid])[:, 0]
            more = dict(zip(extra, np.moveaxis(self.frames(Xc, extra), 1, 0))) if extra else {}
            staged = [thumbs if j == mid else anim[:, int(np.flatnonzero(js == j)[0])] if j in js else more[j]
                      for j in sj]
            stills = (self.frames(Xc, [int(round(self.still_time / self.dt))], size=self.still_size)[:, 0]
                      if self.still_time is not None else None)
            M = self.measures(Xc)   # what the (subsampled) mapping saw
            first = len(pending)
            for i in range(len(Xc)):
                eid = ids[a + i]
                pending.append(pool.submit(write_png, folder / f"{eid}.thumb.png", thumbs[i]))
                pending.append(pool.submit(write_animation, folder / f"{eid}.anim.png", anim[i], self.fps))
                media = {"thumb": f"media/{eid}.thumb.png", "animation": pending[-1], "stages": {}}
                for name, j, pics in zip(self.stages, sj, staged):
                    if j == mid:                  # the thumbnail itself: no second file
                        media["stages"][name] = media["thumb"]
                        continue
                    pending.append(pool.submit(write_png, folder / f"{eid}.{name}.png", pics[i]))
                    media["stages"][name] = f"media/{eid}.{name}.png"
                if stills is not None:
                    pending.append(pool.submit(write_png, folder / f"{eid}.full.png", stills[i]))
                    media["full"] = f"media/{eid}.full.png"
                m = M[i]
                media["detail"] = {"particles_mid": int(m[0, 0]), "particles_end": int(m[1, 0]),
                                   "spread_mid_m": round(float(m[0, 3]), 3),
                                   "spread_end_m": round(float(m[1, 3]), 3)}
                out.append(media)
            # keep at most two chunks of frames in memory: finish the previous chunk's writes
            n_now = len(pending) - first
            for f in pending[:-n_now]:
                f.result()
            pending = pending[-n_now:]
            if callable(progress):
                progress(min(a + chunk, len(X)), len(X))
        for f in pending:
            f.result()
        for eid, media in zip(ids, out):
            media["animation"] = {"path": f"media/{eid}.anim.png", **media["animation"].result()}
        pool.shutdown()
        return out
