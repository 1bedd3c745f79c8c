"""The particle system's output vector (Marks et al. 1997, §4.3): six measures at two instants.

At each instant (midway and end of the animation), over the particles alive then:

1. ``log_count``   log(1 + N), N the number of particles (estimated for the full run as
   ``stride × `` the subsample's count);
2. ``log_dist``    log(1 + mean r), r = |x − o| the distance from the beam origin;
3. ``log_dist_sd`` log(1 + std r), the individual variation of that distance;
4. ``spread``      mean ρ, ρ the perpendicular distance from the beam axis (no log, as in
   the paper);
5. ``log_speed``   log(1 + |v̄|), v̄ the average velocity of the whole system;
6. ``log_speed_sd`` log(1 + sqrt(mean |v − v̄|²)), the individual variation from v̄.

The paper takes logs of "all of these quantities except the beam spread"; we take
``log(1 + ·)`` rather than ``log`` so an empty instant or a single particle (std 0) gives a
finite, unexaggerated value instead of −∞: the degenerate "few particles, huge variance"
systems the paper warns about (§5) then cannot grab spread in a log-of-zero coordinate.
With no particle alive at an instant all six measures are 0.
"""
from __future__ import annotations

import numpy as np

__all__ = ["MEASURES", "output_names", "output_vectors_from_sums"]

MEASURES = ("log_count", "log_dist", "log_dist_sd", "spread", "log_speed", "log_speed_sd")


def output_names(instants=("mid", "end")) -> list[str]:
    return [f"{m}_{t}" for t in instants for m in MEASURES]


def measures(sums: np.ndarray, stride: int) -> np.ndarray:
    """Raw sums ``(B, I, 8)`` → un-logged measures ``(B, I, 6)``:
    count, mean r, std r, mean ρ, |v̄|, velocity std."""
    n = sums[..., 0]
    safe = np.maximum(n, 1.0)
    mean_r = sums[..., 1] / safe
    sd_r = np.sqrt(np.maximum(sums[..., 2] / safe - mean_r ** 2, 0.0))
    rho = sums[..., 3] / safe
    vbar = sums[..., 4:7] / safe[..., None]
    speed = np.linalg.norm(vbar, axis=-1)
    sd_v = np.sqrt(np.maximum(sums[..., 7] / safe - speed ** 2, 0.0))
    out = np.stack([n * stride, mean_r, sd_r, rho, speed, sd_v], axis=-1)
    out[n == 0] = 0.0
    return out


def output_vectors_from_sums(sums: np.ndarray, stride: int) -> np.ndarray:
    """Raw sums ``(B, I, 8)`` from the engine → output vectors ``(B, 6·I)``."""
    m = measures(sums, stride)
    logged = np.log1p(m)
    logged[..., 3] = m[..., 3]
    return logged.reshape(m.shape[0], -1)


def sums_from_states(pos: np.ndarray, vel: np.ndarray, alive: np.ndarray, origin, d) -> np.ndarray:
    """The engine's raw sums computed in numpy from traced states ``(I, M, 3)`` (a second route
    used by the tests)."""
    I = pos.shape[0]
    out = np.zeros((1, I, 8))
    for i in range(I):
        x, v = pos[i][alive[i]] - origin, vel[i][alive[i]]
        r = np.linalg.norm(x, axis=1)
        rho = np.linalg.norm(x - np.outer(x @ d, d), axis=1)
        out[0, i] = [len(x), r.sum(), (r ** 2).sum(), rho.sum(), *v.sum(axis=0), (v ** 2).sum()]
    return out
