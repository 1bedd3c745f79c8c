"""Trajectory statistics of the double pendulum, accumulated on the fly.

The output vector (Marks et al. 1997, §4.1) summarises 20 s of motion in 12 numbers. They
are accumulated sample by sample while integrating, so dispersion never stores a
trajectory; the same accumulator runs over a given trajectory in
:func:`trajectory_statistics` (which the tests feed hand-built trajectories).

For each sample ``(th1, th2, w1, w2)`` (absolute rod angles from the downward vertical,
unwrapped, and angular velocities):

- sums of the bob positions ``x1, y1, x2, y2`` (m) → their time averages;
- sums of ``|w1|``, ``|w2|`` → the average angular speed of each rod (rad/s);
- *velocity reversals*: the number of sign changes of ``w_i`` (an exact zero keeps the
  previous sign, so touching zero and going on is not a reversal);
- *revolutions*: the number of times rod ``i`` passes the upward vertical, i.e. the total
  change ``Σ |Δ floor((th_i + π) / 2π)|``. A rod turning exactly ``k`` times one way
  from hanging down counts ``k``; swinging over the top and back counts 2 (it went over the
  top twice); an oscillation that never reaches the top counts 0.

Averages are plain means over the samples ``t = 0, dt, …, T`` (``n_steps + 1`` of them).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._sincos import sincos

__all__ = ["N_ACC", "OUTPUT_NAMES", "start_acc", "add_sample", "init_acc", "accumulate", "finalize",
           "trajectory_statistics", "finalize_batch"]

N_ACC = 16   # the last slot is left to the integrator (its count of RK4 sub-steps)
TWO_PI = 2.0 * math.pi

OUTPUT_NAMES = ["dr", "dm", "x1", "y1", "x2", "y2",
                "log_speed1", "log_speed2", "log_reversals1", "log_reversals2",
                "log_revolutions1", "log_revolutions2"]


@njit(cache=True, inline="always")
def _sign(w):
    return 1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0)


@njit(cache=True, inline="always")
def start_acc(a, th1, th2, w1, w2):
    """Clear the accumulator ``a`` (N_ACC,) and set the signs and turn counts the first
    sample starts from (the sample itself is added by :func:`add_sample`)."""
    for j in range(N_ACC):
        a[j] = 0.0
    a[6] = _sign(w1)
    a[7] = _sign(w2)
    a[10] = np.floor((th1 + math.pi) / TWO_PI)
    a[11] = np.floor((th2 + math.pi) / TWO_PI)


@njit(cache=True, inline="always")
def add_sample(a, th1, th2, w1, w2, x1, y1, x2, y2):
    """Add one sample to the accumulator ``a``, its bob positions ``(x1, y1)``, ``(x2, y2)``
    given: how they are computed (which sines) is the caller's."""
    a[0] += x1
    a[1] += y1
    a[2] += x2
    a[3] += y2
    a[4] += abs(w1)
    a[5] += abs(w2)
    s = _sign(w1)
    if s != 0.0:
        if a[6] != 0.0 and s != a[6]:
            a[8] += 1.0
        a[6] = s
    s = _sign(w2)
    if s != 0.0:
        if a[7] != 0.0 and s != a[7]:
            a[9] += 1.0
        a[7] = s
    k = np.floor((th1 + math.pi) / TWO_PI)
    a[12] += abs(k - a[10])
    a[10] = k
    k = np.floor((th2 + math.pi) / TWO_PI)
    a[13] += abs(k - a[11])
    a[11] = k
    a[14] += 1.0


@njit(cache=True, inline="always")
def init_acc(a, th1, th2, w1, w2, r1, r2):
    """Start the accumulator ``a`` (N_ACC,) with the initial sample."""
    start_acc(a, th1, th2, w1, w2)
    accumulate(a, th1, th2, w1, w2, r1, r2)


@njit(cache=True, inline="always")
def accumulate(a, th1, th2, w1, w2, r1, r2):
    """Add one sample to the accumulator ``a``."""
    # the kernel's own sincos, so that statistics of a recorded trajectory equal the
    # on-the-fly ones bit for bit (_lanes reuses these sines for its next RK4 stage)
    s1, c1 = sincos(th1)
    s2, c2 = sincos(th2)
    x1 = r1 * s1
    y1 = -r1 * c1
    add_sample(a, th1, th2, w1, w2, x1, y1, x1 + r2 * s2, y1 - r2 * c2)


@njit(cache=True)
def finalize_batch(acc, P):
    """Accumulators ``(b, N_ACC)`` and inputs ``(b, 14)`` → output vectors ``(b, 12)``.

    ``dr = r1 - r2`` (m), ``dm = m1 - m2`` (kg), mean bob positions (m), then
    ``log1p`` of the mean angular speed (rad/s), of the reversal count and of the
    revolution count of each rod (``log1p`` keeps zero at zero and compresses the large
    values, the paper's "log of quantities with a large dynamic range", §5). A row with a
    non-finite accumulator is all NaN.
    """
    b = acc.shape[0]
    out = np.empty((b, 12))
    for i in range(b):
        a = acc[i]
        n = a[14]
        out[i, 0] = P[i, 0] - P[i, 1]
        out[i, 1] = P[i, 2] - P[i, 3]
        out[i, 2] = a[0] / n
        out[i, 3] = a[1] / n
        out[i, 4] = a[2] / n
        out[i, 5] = a[3] / n
        out[i, 6] = math.log1p(a[4] / n)
        out[i, 7] = math.log1p(a[5] / n)
        out[i, 8] = math.log1p(a[8])
        out[i, 9] = math.log1p(a[9])
        out[i, 10] = math.log1p(a[12])
        out[i, 11] = math.log1p(a[13])
        ok = True
        for j in range(12):
            if not math.isfinite(out[i, j]):
                ok = False
        if not ok:
            out[i, :] = np.nan
    return out


finalize = finalize_batch


@njit(cache=True, parallel=True)
def _acc_traj(traj, P):
    b, T, _ = traj.shape
    acc = np.empty((b, N_ACC))
    for i in prange(b):
        r1 = P[i, 0]
        r2 = P[i, 1]
        init_acc(acc[i], traj[i, 0, 0], traj[i, 0, 1], traj[i, 0, 2], traj[i, 0, 3], r1, r2)
        for t in range(1, T):
            accumulate(acc[i], traj[i, t, 0], traj[i, t, 1], traj[i, t, 2], traj[i, t, 3], r1, r2)
    return acc


def trajectory_statistics(traj, P) -> np.ndarray:
    """The 12-number output vector of given trajectories.

    Parameters
    ----------
    traj : array (b, T, 4) or (T, 4)
        Samples ``(th1, th2, w1, w2)`` in rad and rad/s, angles unwrapped.
    P : array (b, 14) or (14,)
        The input vectors (only r1, r2, m1, m2 are read).

    Returns
    -------
    array (b, 12) or (12,)
    """
    traj = np.asarray(traj, float)
    P = np.asarray(P, float)
    single = traj.ndim == 2
    traj = np.atleast_3d(traj[None] if single else traj)
    P = np.atleast_2d(P)
    if traj.shape[2] != 4 or traj.shape[0] != P.shape[0]:
        raise ValueError(f"trajectory_statistics: need traj (b, T, 4) and P (b, 14), got {traj.shape}, {P.shape}")
    out = finalize_batch(_acc_traj(np.ascontiguousarray(traj), np.ascontiguousarray(P)), np.ascontiguousarray(P))
    return out[0] if single else out
