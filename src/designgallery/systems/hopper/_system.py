"""The hopper-dog Design Gallery system (Marks et al. 1997, §4.2)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...media import write_animation, write_png
from ...space import Real, Space
from .._base import System
from ._simulate import QUANTITIES, model, simulate, statistics

__all__ = ["HopperSystem", "BASIC_MOTION", "full_space"]

# (low, high) of the minimum/maximum of each desired sinusoid, in SI units (m/s, m, rad)
RANGES = {
    "forward_velocity": (-0.3, 1.0),
    "hopping_height": (0.05, 0.22),
    "ear_pitch": (-1.2, 1.2),
    "ear_roll": (-1.2, 1.2),
    "tail_pitch": (-1.2, 1.2),
    "tail_yaw": (-1.2, 1.2),
    "neck": (-0.8, 0.8),
}
FREQ = (0.05, 2.0)   # Hz, log scale

#: The basic, stable hopping motion the default gallery varies: steady 0.4 m/s hops of
#: 12 cm, appendages held still (their sinusoids have zero amplitude).
BASIC_MOTION = {
    "forward_velocity": (0.4, 0.4, 0.1), "hopping_height": (0.12, 0.12, 0.1),
    "ear_pitch": (0.0, 0.0, 0.5), "ear_roll": (0.0, 0.0, 0.5), "tail_pitch": (0.0, 0.0, 0.5),
    "tail_yaw": (0.0, 0.0, 0.5), "neck": (0.0, 0.0, 0.5),
}


def full_space() -> Space:
    dims = []
    for q in QUANTITIES:
        lo, hi = RANGES[q]
        dims += [Real(f"{q}_min", lo, hi), Real(f"{q}_max", lo, hi), Real(f"{q}_freq", *FREQ, log=True)]
    return Space(dims)


def basic_vector() -> np.ndarray:
    return np.array([v for q in QUANTITIES for v in BASIC_MOTION[q]], float)


class HopperSystem(System):
    """A hopping articulated figure whose gait style a gallery explores.

    Input vector (21): for each of the seven quantities (forward velocity, hopping height,
    ear pitch, ear roll, tail pitch, tail yaw, neck), the minimum, maximum and frequency of
    the sinusoid its desired value follows. Output vector (14): the mean and variance of
    the same seven quantities as measured over 30 s of simulation (after 2 s of settling).
    A run in which the figure falls is invalid (NaN).

    Parameters
    ----------
    neighbourhood : float or None
        By default the space is the neighbourhood ±0.25 of each range around the basic
        hopping motion (the paper's "random sample over neighbourhood"); ``None`` explores
        the whole space.
    center : dict, optional
        ``{name: value}`` overriding entries of the basic motion's input vector.
    duration : float, s
        Simulated time per evaluation (30 s in the paper).
    fps : float
        Frame rate of the gallery animations.
    size : (int, int)
        Animation frame size in pixels (width, height).
    renderer : {"auto", "mujoco", "sketch"}
    """

    name = "hopper"
    media_kinds = ("thumb", "full", "animation")
    export_formats = ("json", "params")

    def __init__(self, *, neighbourhood: float | None = 0.25, center: dict | None = None,
                 duration: float = 30.0, fps: float = 8.0, size=(128, 100), renderer: str = "auto",
                 n: int = 64, trials: int = 448, batch: int = 16):
        space = full_space()
        c = basic_vector()
        for k, v in (center or {}).items():
            c[space.names.index(k)] = float(v)
        self.space = space.neighbourhood(c, neighbourhood) if neighbourhood else space
        self.output_names = [f"{s}_{q}" for q in QUANTITIES for s in ("mean", "var")]
        self.metric = "euclidean"
        # means and variances have different units and ranges: equalise them, and take
        # logs of the variances, which span orders of magnitude between gaits (floored at
        # 1e-6, a millimetre or milliradian squared: below that is simulation noise)
        self.scale = {"log": list(range(1, 14, 2)), "equalize": True, "log_floor": 1e-6}
        self.duration, self.fps, self.size, self.renderer = float(duration), float(fps), tuple(size), renderer
        self.defaults = {"method": "packing", "n": n, "trials": trials, "batch": batch,
                         "arrangement": "map", "arrange_on": "outputs"}
        self._options = {"neighbourhood": neighbourhood, "center": center or {}, "duration": duration,
                         "fps": fps, "size": list(size), "renderer": renderer,
                         "n": n, "trials": trials, "batch": batch}

    def map(self, X) -> np.ndarray:
        """Simulate each row for ``duration`` seconds (MuJoCo; one row at a time, parallel
        across processes through the evaluation layer)."""
        X = np.atleast_2d(np.asarray(X, float))
        return np.array([statistics(simulate(x, duration=self.duration)) for x in X]).reshape(len(X), 14)

    #: thumbnail stages: the pose at T/8, T/2 (the thumbnail) and at the end of the run
    stages = ("start", "middle", "end")

    def render(self, X, folder, ids, progress=None):
        from ._render import FrameRenderer
        folder = Path(folder)
        w, h = self.size
        small = FrameRenderer(model(), w, h, backend=self.renderer)
        large = FrameRenderer(model(), 2 * w, 2 * h, backend=self.renderer)
        out = []
        try:
            for x, i in zip(np.atleast_2d(X), ids):
                run = simulate(x, duration=self.duration, fps=self.fps)
                frames = small.render_many(run.frames)
                mid = run.frames[len(run.frames) // 2]
                write_png(folder / f"{i}.thumb.png", small.render(mid))
                stages = {"middle": f"media/{i}.thumb.png"}
                for name, k in (("start", len(run.frames) // 8), ("end", len(run.frames) - 1)):
                    write_png(folder / f"{i}.{name}.png", frames[k])
                    stages[name] = f"media/{i}.{name}.png"
                write_png(folder / f"{i}.full.png", large.render(mid))
                anim = write_animation(folder / f"{i}.anim.png", frames, fps=self.fps)
                stats = statistics(run)
                detail = {"renderer": small.backend, "hops": int(len(run.apex_heights))}
                detail.update({n: round(float(v), 4) for n, v in zip(self.output_names, stats) if np.isfinite(v)})
                out.append({"thumb": f"media/{i}.thumb.png", "full": f"media/{i}.full.png",
                            "animation": {"path": f"media/{i}.anim.png", **anim}, "detail": detail,
                            "stages": {s: stages[s] for s in self.stages}})
                if progress:
                    progress(1)
        finally:
            small.close()
            large.close()
        return out

    def export(self, x, fmt="json"):
        if fmt == "params":
            rec = self.space.to_dicts(np.asarray(x, float)[None])[0]
            sinus = {q: {"min": rec[f"{q}_min"], "max": rec[f"{q}_max"], "frequency_hz": rec[f"{q}_freq"]}
                     for q in QUANTITIES}
            return ".params.json", json.dumps({"system": "hopper", "desired_sinusoids": sinus,
                                               "duration_s": self.duration}, indent=2).encode()
        return super().export(x, fmt)
