"""Today's scalar pendulum kernel, kept unchanged as the benchmarks' baseline and the tests' second method.

This is the integrator the pendulum system used before ``_lanes`` (one pendulum per
thread, ``math.sin``/``math.cos`` from the C library, statistics accumulated with the C
library's sines). ``benchmarks/pendulum.py`` times it beside the product in the same run
(the ratio the docs quote), and ``tests/systems/pendulum/test_pendulum.py`` checks that the vectorised
kernel follows the same trajectories: both implement the same method (RK4 with
velocity-adaptive sub-steps, ``_physics`` documents it), so they differ only by the
rounding of ``sin``/``cos`` until chaos amplifies it.

Do not optimise this module: it is the yardstick.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._physics import deriv
from ._stats import N_ACC, add_sample, start_acc

__all__ = ["simulate_statistics_scalar", "simulate_trajectory_scalar"]


@njit(cache=True, inline="always")
def _accumulate(a, th1, th2, w1, w2, r1, r2):
    """Add one sample to the accumulator ``a``, its bob positions from the C library's sines."""
    x1 = r1 * math.sin(th1)
    y1 = -r1 * math.cos(th1)
    add_sample(a, th1, th2, w1, w2, x1, y1, x1 + r2 * math.sin(th2), y1 - r2 * math.cos(th2))


@njit(cache=True, inline="always")
def _rk4(th1, th2, w1, w2, t1a, t2a, t1b, t2b, t1c, t2c, m1, m2, r1, r2, g, h):
    """One RK4 step; torques at t (a), t + h/2 (b) and t + h (c)."""
    k1a, k1b = deriv(th1, th2, w1, w2, t1a, t2a, m1, m2, r1, r2, g)
    hh = 0.5 * h
    p1 = th1 + hh * w1
    p2 = th2 + hh * w2
    q1 = w1 + hh * k1a
    q2 = w2 + hh * k1b
    k2a, k2b = deriv(p1, p2, q1, q2, t1b, t2b, m1, m2, r1, r2, g)
    u1 = th1 + hh * q1
    u2 = th2 + hh * q2
    v1 = w1 + hh * k2a
    v2 = w2 + hh * k2b
    k3a, k3b = deriv(u1, u2, v1, v2, t1b, t2b, m1, m2, r1, r2, g)
    e1 = th1 + h * v1
    e2 = th2 + h * v2
    z1 = w1 + h * k3a
    z2 = w2 + h * k3b
    k4a, k4b = deriv(e1, e2, z1, z2, t1c, t2c, m1, m2, r1, r2, g)
    s6 = h / 6.0
    nth1 = th1 + s6 * (w1 + 2.0 * q1 + 2.0 * v1 + z1)
    nth2 = th2 + s6 * (w2 + 2.0 * q2 + 2.0 * v2 + z2)
    nw1 = w1 + s6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
    nw2 = w2 + s6 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)
    return nth1, nth2, nw1, nw2


@njit(cache=True, inline="always")
def _unpack(P, i, g):
    r1 = P[i, 0]; r2 = P[i, 1]; m1 = P[i, 2]; m2 = P[i, 3]
    A1 = P[i, 8] * (m1 + m2) * g * r1
    A2 = P[i, 11] * m2 * g * r2
    W1 = 2.0 * math.pi * P[i, 9]
    W2 = 2.0 * math.pi * P[i, 12]
    return r1, r2, m1, m2, A1, W1, P[i, 10], A2, W2, P[i, 13]


@njit(cache=True, inline="always")
def _motors(ph1, W1, ph2, W2, dt):
    """The motors' phases at t = 0 as (sin, cos) pairs, and their rotation by half a step ``dt``."""
    return (math.sin(ph1), math.cos(ph1), math.sin(ph2), math.cos(ph2),
            math.sin(0.5 * W1 * dt), math.cos(0.5 * W1 * dt), math.sin(0.5 * W2 * dt), math.cos(0.5 * W2 * dt))


@njit(cache=True, inline="always")
def _rot(s, c, sh, ch):
    return s * ch + c * sh, c * ch - s * sh


@njit(cache=True, inline="always")
def _macro(th1, th2, w1, w2, S1, C1, S2, C2, msub, sh1, ch1, sh2, ch2,
           A1, W1, A2, W2, m1, m2, r1, r2, g, dt, dtheta, max_sub):
    """Advance one output step ``dt`` by ``m`` equal RK4 sub-steps.

    ``m = 1 + floor(max(|w1|, |w2|) dt / dtheta)`` (at most ``max_sub``) so that no rod
    turns more than about ``dtheta`` rad in one sub-step: a fixed step where the motion is
    slow, finer ones through the fast whips of a light lower bob. (S, C) are the sin and
    cos of each motor's phase; (sh, ch) the rotation by half a sub-step for the current
    ``msub``.
    """
    wmax = max(abs(w1), abs(w2))
    m = 1
    q = wmax * dt / dtheta
    if q >= max_sub - 1:
        m = max_sub
    elif q > 1.0:
        m = 1 + int(q)
    h = dt / m
    if m != msub:
        sh1 = math.sin(0.5 * W1 * h); ch1 = math.cos(0.5 * W1 * h)
        sh2 = math.sin(0.5 * W2 * h); ch2 = math.cos(0.5 * W2 * h)
    for j in range(m):
        S1b, C1b = _rot(S1, C1, sh1, ch1)
        S2b, C2b = _rot(S2, C2, sh2, ch2)
        S1c, C1c = _rot(S1b, C1b, sh1, ch1)
        S2c, C2c = _rot(S2b, C2b, sh2, ch2)
        th1, th2, w1, w2 = _rk4(th1, th2, w1, w2, A1 * S1, A2 * S2, A1 * S1b, A2 * S2b,
                                A1 * S1c, A2 * S2c, m1, m2, r1, r2, g, h)
        S1 = S1c; C1 = C1c; S2 = S2c; C2 = C2c
    return th1, th2, w1, w2, S1, C1, S2, C2, m, sh1, ch1, sh2, ch2


@njit(cache=True, parallel=True)
def simulate_statistics_scalar(P, n_steps, dt, g, dtheta, max_sub):
    """Integrate every row of ``P`` and return its accumulated statistics.

    Parameters and result as :func:`._lanes.simulate_statistics`, of which this is the
    scalar yardstick (the sub-step rule that ``dtheta`` and ``max_sub`` set: :func:`_macro`).
    """
    b = P.shape[0]
    acc = np.empty((b, N_ACC))
    for i in prange(b):
        r1, r2, m1, m2, A1, W1, ph1, A2, W2, ph2 = _unpack(P, i, g)
        th1 = P[i, 4]; th2 = P[i, 5]; w1 = P[i, 6]; w2 = P[i, 7]
        start_acc(acc[i], th1, th2, w1, w2)
        _accumulate(acc[i], th1, th2, w1, w2, r1, r2)
        S1, C1, S2, C2, sh1, ch1, sh2, ch2 = _motors(ph1, W1, ph2, W2, dt)
        ok = True
        nsub = 0
        msub = 1
        for k in range(n_steps):
            th1, th2, w1, w2, S1, C1, S2, C2, msub, sh1, ch1, sh2, ch2 = _macro(
                th1, th2, w1, w2, S1, C1, S2, C2, msub, sh1, ch1, sh2, ch2,
                A1, W1, A2, W2, m1, m2, r1, r2, g, dt, dtheta, max_sub)
            nsub += msub
            if not (math.isfinite(w1) and math.isfinite(w2) and math.isfinite(th1) and math.isfinite(th2)):
                ok = False
                break
            _accumulate(acc[i], th1, th2, w1, w2, r1, r2)
        acc[i, N_ACC - 1] = nsub
        if not ok:
            acc[i, :] = np.nan
    return acc


@njit(cache=True, parallel=True)
def simulate_trajectory_scalar(P, n_steps, dt, g, every, dtheta, max_sub):
    """Integrate every row of ``P`` and record the state every ``every`` steps.

    Same arithmetic as :func:`simulate_statistics_scalar` (the same trajectory, bit for bit).

    Returns
    -------
    traj : float64 array (b, n_steps // every + 1, 4)
        ``(th1, th2, w1, w2)`` at ``t = j * every * dt``, j = 0 … n_steps // every.
    """
    b = P.shape[0]
    n_rec = n_steps // every + 1
    traj = np.empty((b, n_rec, 4))
    for i in prange(b):
        r1, r2, m1, m2, A1, W1, ph1, A2, W2, ph2 = _unpack(P, i, g)
        th1 = P[i, 4]; th2 = P[i, 5]; w1 = P[i, 6]; w2 = P[i, 7]
        traj[i, 0, 0] = th1; traj[i, 0, 1] = th2; traj[i, 0, 2] = w1; traj[i, 0, 3] = w2
        S1, C1, S2, C2, sh1, ch1, sh2, ch2 = _motors(ph1, W1, ph2, W2, dt)
        j = 1
        msub = 1
        for k in range(n_steps):
            th1, th2, w1, w2, S1, C1, S2, C2, msub, sh1, ch1, sh2, ch2 = _macro(
                th1, th2, w1, w2, S1, C1, S2, C2, msub, sh1, ch1, sh2, ch2,
                A1, W1, A2, W2, m1, m2, r1, r2, g, dt, dtheta, max_sub)
            if (k + 1) % every == 0:
                traj[i, j, 0] = th1; traj[i, j, 1] = th2; traj[i, j, 2] = w1; traj[i, j, 3] = w2
                j += 1
    return traj
