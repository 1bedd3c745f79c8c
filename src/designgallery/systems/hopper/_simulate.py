"""Simulating the hopper dog in MuJoCo and summarising a run by its statistics.

The seven quantities of the paper's §4.2 each follow a desired sinusoid given by its
minimum, maximum and frequency, ``q_d(t) = (min+max)/2 + (max-min)/2 · sin(2π f t)``
(``min > max`` is allowed: the same sinusoid half a period later). The ears' two DOF
(pitch and roll) are commanded to both ears alike, mirrored, so "ear pitch" and "ear
roll" are two of the seven quantities; the tail's two DOF (pitch, yaw) are two more.

The output vector holds the mean and variance over the run (after a settling time) of the
same seven quantities as *measured*: the body's forward velocity (along its heading), the foot's height at
the top of each hop, the ears' pitch and roll (averaged over both ears), the tail's pitch
and yaw, and the neck angle.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ._control import control, heading, new_state

__all__ = ["QUANTITIES", "Run", "simulate", "statistics", "desired", "model", "fell"]

QUANTITIES = ("forward_velocity", "hopping_height", "ear_pitch", "ear_roll", "tail_pitch", "tail_yaw", "neck")
MJCF = Path(__file__).with_name("hopper_dog.xml")
SETTLE = 2.0          # s excluded from the statistics: the drop onto the leg at the start
SAMPLE_EVERY = 5      # steps between recorded samples (50 Hz at the 4 ms step)
MIN_HOPS = 5          # a run with fewer hops after settling is not hopping: invalid
FALL_HEIGHT = 0.35    # m, torso centre below this → fallen
FALL_TILT = np.cos(np.radians(55.0))   # torso z axis more than 55° from vertical → fallen


@lru_cache(maxsize=1)
def model():
    """The compiled MuJoCo model (one per process)."""
    import mujoco
    return mujoco.MjModel.from_xml_path(str(MJCF))


def desired(params: np.ndarray, t) -> np.ndarray:
    """Desired values of the seven quantities at time(s) ``t``.

    ``params`` is ``(7, 3)``: minimum, maximum, frequency (Hz) per quantity.
    Returns ``(7,)`` for scalar ``t`` or ``(len(t), 7)``.
    """
    p = np.asarray(params, float).reshape(7, 3)
    mid, amp, f = (p[:, 0] + p[:, 1]) / 2, (p[:, 1] - p[:, 0]) / 2, p[:, 2]
    t = np.asarray(t, float)
    return mid + amp * np.sin(2 * np.pi * f * t[..., None])


@dataclass
class Run:
    """A recorded run: ``times`` (s), ``samples`` (n, 6) of the six continuously measured
    quantities (all but hopping height), ``apexes`` (hop apex times and heights), whether
    and when it fell, and, when asked, ``frames`` of ``qpos`` for animation."""

    times: np.ndarray
    samples: np.ndarray
    apex_times: np.ndarray
    apex_heights: np.ndarray
    fell_at: float | None
    frames: np.ndarray | None = None
    frame_times: np.ndarray | None = None


def fell(z: float, cos_tilt: float) -> bool:
    return z < FALL_HEIGHT or cos_tilt < FALL_TILT


def simulate(params: np.ndarray, *, duration: float = 30.0, fps: float | None = None) -> Run:
    """Simulate ``duration`` seconds from the standard drop; stop early if the figure falls.

    Parameters
    ----------
    params : array (21,) or (7, 3)
        The input vector: min, max, frequency for each quantity in ``QUANTITIES`` order.
    duration : float, s
    fps : float, optional
        Also record ``qpos`` at this frame rate, for rendering an animation.
    """
    import mujoco
    m = model()
    d = mujoco.MjData(m)
    d.qpos[2] = 0.8
    mujoco.mj_forward(m, d)
    p = np.asarray(params, float).reshape(7, 3)
    mid, amp, w = (p[:, 0] + p[:, 1]) / 2, (p[:, 1] - p[:, 0]) / 2, 2 * np.pi * p[:, 2]
    st, apex = new_state(), np.zeros(1)
    torso, foot = m.body("torso").id, m.body("foot").id
    R, xpos, qpos, qvel, ctrl = d.xmat[torso], d.xpos, d.qpos, d.qvel, d.ctrl
    dt = m.opt.timestep
    n = int(round(duration / dt))
    times, samples, at, ah, frames, ftimes = [], [], [], [], [], []
    frame_every = int(round(1.0 / (fps * dt))) if fps else 0
    fell_at = None
    for i in range(n):
        t = i * dt
        des = mid + amp * np.sin(w * t)
        control(t, qpos, qvel, R, xpos[foot, 2], ctrl, st, des, apex)
        if apex[0] >= 0.0:
            at.append(t)
            ah.append(apex[0])
        if frame_every and i % frame_every == 0:
            frames.append(qpos.copy())
            ftimes.append(t)
        mujoco.mj_step(m, d)
        if i % SAMPLE_EVERY == 0:
            times.append(t)
            ch, sh = heading(R)
            samples.append((ch * qvel[0] + sh * qvel[1], 0.5 * (qpos[8] + qpos[11]), 0.5 * (qpos[9] + qpos[12]),
                            qpos[14], qpos[15], qpos[7]))
            if fell(qpos[2], R[8]) or not np.isfinite(qpos[2]):
                fell_at = t
                break
    return Run(np.array(times), np.array(samples, float).reshape(-1, 6), np.array(at), np.array(ah),
               fell_at, np.array(frames) if frames else None, np.array(ftimes) if ftimes else None)


def statistics(run: Run, settle: float = SETTLE) -> np.ndarray:
    """The 14-value output vector of a run: mean and variance of each quantity.

    Order: ``mean(q0), var(q0), mean(q1), var(q1), …`` for the quantities in
    ``QUANTITIES``. NaN when the figure fell or hopped fewer than ``MIN_HOPS`` times after
    the settling time. Variances are population variances (``ddof=0``).
    """
    if run.fell_at is not None:
        return np.full(14, np.nan)
    keep = run.times >= settle
    hops = run.apex_heights[run.apex_times >= settle]
    if keep.sum() < 2 or len(hops) < MIN_HOPS:
        return np.full(14, np.nan)
    s = run.samples[keep]
    cols = [s[:, 0], hops, s[:, 1], s[:, 2], s[:, 3], s[:, 4], s[:, 5]]
    out = np.empty(14)
    for k, c in enumerate(cols):
        out[2 * k] = np.mean(c)
        out[2 * k + 1] = np.var(c)
    return out
