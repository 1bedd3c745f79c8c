"""The double-pendulum Design Gallery system (Marks et al. 1997, §4.1, fig. 14)."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ...space import Real, Space
from .._base import System
from ._physics import simulate_statistics, simulate_trajectory
from ._render import STAGE_FRACTIONS, render_media
from ._stats import OUTPUT_NAMES, finalize_batch

__all__ = ["PendulumSystem", "DEFAULT_DT", "DEFAULT_DTHETA", "MAX_SUBSTEPS", "pendulum_space"]

#: output step (s) and largest rod turn per RK4 sub-step (rad), chosen by the measurement in
#: docs/systems/pendulum.md (benchmarks/pendulum_accuracy.py)
DEFAULT_DT = 0.01
DEFAULT_DTHETA = 0.1
MAX_SUBSTEPS = 64


def pendulum_space() -> Space:
    """The 14-dimensional input space (native units: m, kg, rad, rad/s, ×, Hz, rad)."""
    tau = 2 * math.pi
    return Space([
        Real("r1", 0.5, 2.0, log=True),      # rod lengths (m)
        Real("r2", 0.5, 2.0, log=True),
        Real("m1", 0.25, 4.0, log=True),     # bob masses (kg)
        Real("m2", 0.25, 4.0, log=True),
        Real("th1", -math.pi, math.pi),      # initial absolute rod angles from the downward vertical (rad)
        Real("th2", -math.pi, math.pi),
        Real("w1", -4.0, 4.0),               # initial angular velocities (rad/s)
        Real("w2", -4.0, 4.0),
        Real("a1", 0.0, 1.0),                # motor at h: amplitude / ((m1 + m2) g r1)
        Real("f1", 0.1, 2.0, log=True),      # frequency (Hz)
        Real("phi1", 0.0, tau),              # phase (rad)
        Real("a2", 0.0, 1.0),                # motor at bob 1: amplitude / (m2 g r2)
        Real("f2", 0.1, 2.0, log=True),
        Real("phi2", 0.0, tau),
    ])


class PendulumSystem(System):
    """A motor-driven 2-D double pendulum simulated for ``duration`` seconds.

    Parameters
    ----------
    duration : float
        Simulated time (s); the paper's 20 s.
    dt : float
        Output step (s): the statistics are sampled every ``dt``.
    dtheta : float
        Largest angle (rad) a rod may turn in one RK4 sub-step; each output step is split
        into ``1 + floor(max|w| dt / dtheta)`` equal sub-steps. The defaults (0.01 s,
        0.1 rad) were chosen by measured accuracy and cost (``docs/systems/pendulum.md``).
    gravity : float
        m/s².
    trail : float
        Seconds of the lower bob's trail drawn on the thumbnail (fig. 14).
    fps : float
        Frames per second of the animation sprite sheet.

    Input vector (14)
    -----------------
    ``r1, r2`` rod lengths, 0.5–2 m (log); ``m1, m2`` bob masses, 0.25–4 kg (log);
    ``th1, th2`` initial absolute angles from the downward vertical, −π…π rad; ``w1, w2``
    initial angular velocities, ±4 rad/s; for the motor at the attachment point ``a1``
    (amplitude as a fraction 0–1 of the holding torque ``(m1 + m2) g r1``), ``f1``
    0.1–2 Hz (log) and ``phi1`` 0–2π rad; the same three ``a2, f2, phi2`` for the motor at
    bob 1 (amplitude relative to ``m2 g r2``). The torque is
    ``tau_i(t) = A_i sin(2π f_i t + phi_i)``.

    Output vector (12)
    ------------------
    ``r1 - r2``, ``m1 - m2``, the time-averaged positions ``x1, y1, x2, y2`` of the bobs
    (m, attachment point at the origin, y up), ``log1p`` of each rod's mean angular speed
    (rad/s), of its number of velocity reversals and of its number of revolutions (passes
    over the top). See ``_stats``. Non-finite trajectories give a NaN row.
    """

    name = "pendulum"
    media_kinds = ("thumb", "full", "animation")
    export_formats = ("json", "params")

    def __init__(self, *, duration: float = 20.0, dt: float = DEFAULT_DT, dtheta: float = DEFAULT_DTHETA,
                 gravity: float = 9.81, trail: float = 3.0, fps: float = 10.0):
        for key, v in (("duration", duration), ("dt", dt), ("dtheta", dtheta), ("gravity", gravity),
                       ("trail", trail), ("fps", fps)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"pendulum: option {key!r} must be a positive number, got {v!r}")
        if dt > duration:
            raise ValueError(f"pendulum: dt ({dt}) must not exceed duration ({duration})")
        self.duration = float(duration)
        self.dt = float(dt)
        self.dtheta = float(dtheta)
        self.gravity = float(gravity)
        self.trail = float(trail)
        self.fps = float(fps)
        self.n_steps = int(round(self.duration / self.dt))
        self._options = {"duration": self.duration, "dt": self.dt, "dtheta": self.dtheta, "gravity": self.gravity,
                         "trail": self.trail, "fps": self.fps}
        self.space = pendulum_space()
        self.output_names = list(OUTPUT_NAMES)
        self.metric = "euclidean"
        # The logs are already in the output vector; equalise the dynamic ranges (§5).
        self.scale = {"log": [], "equalize": True}
        self.defaults = {"method": "packing", "n": 256, "trials": 80000, "batch": 64,
                         "arrangement": "map", "arrange_on": "outputs"}

    # -- the mapping ----------------------------------------------------------------
    def _check(self, X) -> np.ndarray:
        X = np.asarray(X, float)
        if X.ndim == 1:
            X = X[None]
        if X.ndim != 2 or X.shape[1] != 14:
            raise ValueError(f"pendulum: input vectors must be (batch, 14) "
                             f"({', '.join(self.space.names)}), got shape {X.shape}")
        return np.ascontiguousarray(X)

    def map(self, X: np.ndarray) -> np.ndarray:
        """Simulate each row for ``duration`` s and return its output vector ``(b, 12)``."""
        X = self._check(X)
        if X.shape[0] == 0:
            return np.empty((0, 12))
        bad = ~np.all(np.isfinite(X), axis=1) | np.any(X[:, :4] <= 0, axis=1)
        Xs = np.where(bad[:, None], self.space.low[None], X)   # keep the kernel safe
        Y = finalize_batch(simulate_statistics(Xs, self.n_steps, self.dt, self.gravity, self.dtheta, MAX_SUBSTEPS), Xs)
        Y[bad] = np.nan
        return Y

    def trajectory(self, X: np.ndarray, every: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """States ``(b, T, 4)`` (th1, th2, w1, w2) every ``every`` steps, and the times ``(T,)``."""
        X = self._check(X)
        traj = simulate_trajectory(X, self.n_steps, self.dt, self.gravity, int(every), self.dtheta,
                                   MAX_SUBSTEPS)
        t = np.arange(traj.shape[1]) * every * self.dt
        return traj, t

    # -- media ------------------------------------------------------------------------
    #: thumbnail stages: the state and trail at T/8, T/2 and T (the thumbnail); see ._render
    stages = tuple(STAGE_FRACTIONS)

    def render(self, X: np.ndarray, folder: Path, ids: Sequence[str], progress=None) -> list[dict]:
        return render_media(self, self._check(X), Path(folder), list(ids), progress=progress)

    # -- exports -----------------------------------------------------------------------
    def export(self, x: np.ndarray, fmt: str = "json") -> tuple[str, bytes]:
        """``"json"``: the input vector by name; ``"params"``: the physical parameters
        with the motor amplitudes in N·m, ready for another simulator."""
        if fmt == "json":
            return super().export(x, "json")
        if fmt != "params":
            raise ValueError(f"pendulum exports {', '.join(self.export_formats)}, not {fmt!r}")
        x = self._check(x)[0]
        r1, r2, m1, m2, th1, th2, w1, w2, a1, f1, p1, a2, f2, p2 = (float(v) for v in x)
        g = self.gravity
        rec = {
            "model": "planar double pendulum, massless rods, point bobs; angles absolute from the "
                     "downward vertical, counter-clockwise; tau_i(t) = amplitude_i sin(2 pi f_i t + phase_i); "
                     "motor 1 at the attachment point turns rod 1, motor 2 at bob 1 turns rod 2 against rod 1",
            "gravity_m_s2": g, "duration_s": self.duration, "integrator": {"method": "rk4", "output_step_s": self.dt,
                                                                     "max_turn_per_substep_rad": self.dtheta},
            "rod_lengths_m": [r1, r2], "bob_masses_kg": [m1, m2],
            "initial_angles_rad": [th1, th2], "initial_angular_velocities_rad_s": [w1, w2],
            "motors": [
                {"at": "attachment point", "amplitude_N_m": a1 * (m1 + m2) * g * r1, "frequency_Hz": f1, "phase_rad": p1},
                {"at": "bob 1", "amplitude_N_m": a2 * m2 * g * r2, "frequency_Hz": f2, "phase_rad": p2},
            ],
        }
        return ".params.json", json.dumps(rec, indent=2).encode()
