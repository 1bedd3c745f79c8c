"""Equations of motion of the actuated 2-D double pendulum and a batched RK4 integrator.

The model (Marks et al. 1997, §4.1, fig. 7): an attachment point ``h`` at the origin, two
massless rods of lengths ``r1``, ``r2`` (m) and two point bobs of masses ``m1``, ``m2``
(kg), gravity ``g`` (m/s², along −y), and two motors: one at ``h`` applying a torque
``tau1(t)`` to rod 1, one at bob 1 applying ``tau2(t)`` to rod 2 and, by reaction,
``-tau2(t)`` to rod 1.

Coordinates
-----------
``th1``, ``th2`` are the *absolute* angles of the rods from the downward vertical,
counter-clockwise positive (rad); ``w1``, ``w2`` their angular velocities (rad/s). Bob
positions: ``x1 = r1 sin th1``, ``y1 = -r1 cos th1``, ``x2 = x1 + r2 sin th2``,
``y2 = y1 - r2 cos th2``.

Lagrangian derivation
---------------------
With ``d = th1 - th2``,

    T = ½ (m1 + m2) r1² w1² + ½ m2 r2² w2² + m2 r1 r2 w1 w2 cos d
    V = −(m1 + m2) g r1 cos th1 − m2 g r2 cos th2

The motor torques do virtual work ``tau1 δth1 + tau2 (δth2 − δth1)``, so the generalised
forces are ``Q1 = tau1 − tau2`` and ``Q2 = tau2``. Lagrange's equations
``d/dt ∂L/∂w_i − ∂L/∂th_i = Q_i`` give the linear system ``M [α1, α2] = [f1, f2]``:

    M = [[(m1 + m2) r1²,       m2 r1 r2 cos d],
         [m2 r1 r2 cos d,      m2 r2²        ]]
    f1 = tau1 − tau2 − m2 r1 r2 sin d · w2² − (m1 + m2) g r1 sin th1
    f2 = tau2        + m2 r1 r2 sin d · w1² − m2 g r2 sin th2

with ``det M = m2 r1² r2² (m1 + m2 sin² d) > 0`` (computed in this closed form, which has
no cancellation), hence

    α1 = (r2 f1 − r1 cos d · f2) / (r1² r2 (m1 + m2 sin² d))
    α2 = ((m1 + m2) r1 f2 − m2 r2 cos d · f1) / (m2 r1 r2² (m1 + m2 sin² d))

Energy ``E = T + V`` is conserved when both torques are zero (the tests check this and the
whole right-hand side against an independent ``scipy.integrate.solve_ivp`` solution).

Motors
------
``tau_i(t) = A_i sin(2π f_i t + phi_i)``. The amplitudes are given relative to the static
holding torque of the part each motor turns: ``A1 = a1 (m1 + m2) g r1`` and
``A2 = a2 m2 g r2``, so ``a = 1`` is a motor that can just hold its outstretched rods
horizontal whatever the pendulum's size (see ``_system.py``).

Integrator
----------
Classical RK4 with *velocity-adaptive sub-steps*: each output step ``dt`` (0.01 s; the
statistics are sampled there) is split into ``m = 1 + floor(max(|w1|, |w2|) dt / dθ)``
equal RK4 sub-steps (dθ = 0.1 rad, m ≤ 64), so no rod turns more than about dθ in one
sub-step. Slow pendulums take one 0.01 s step; the rare fast whips of a light lower bob
(|w| up to ~100 rad/s), which dominate the error of any fixed step, get finer
ones. One candidate per thread (``prange`` over the batch) and no fast-math: every
candidate is integrated by the same scalar arithmetic whatever batch it arrives in, so
results are bit-identical across batch sizes and thread counts. The motor sinusoids are
advanced by rotating their (sin, cos) pair by the half-sub-step angle (no ``sin`` per
stage).

Measured (``benchmarks/pendulum_accuracy.py``, 200 candidates from the space, 24 against
the Cartesian reference; energy drift = max over 20 s of |E(t) − E(0)| over the
potential scale (m1 + m2) g r1 + m2 g r2, unforced; state error at t = 2 s, driven;
sub-steps per 20 s evaluation):

    ==================  ==========  =========  =========  ==========  =========
    integrator          drift med   drift 99%  drift max  err@2s max  sub-steps
    ==================  ==========  =========  =========  ==========  =========
    RK4 fixed 0.01 s    4.1e-05     0.87       1.2        4.7 rad     2000
    RK4 fixed 0.005 s   1.3e-06     0.079      0.18       1.35 rad    4000
    RK4 fixed 0.0025 s  6.7e-08     0.0039     0.012      0.041 rad   8000
    0.01 s, dθ 0.1      1.5e-05     0.028      0.099      1.37 rad    3120
    0.01 s, dθ 0.07     4.3e-06     0.0099     0.043      0.048 rad   4120
    0.01 s, dθ 0.05     1.1e-06     0.0021     0.014      0.023 rad   5300
    ==================  ==========  =========  =========  ==========  =========

Fixed steps have a fat tail (a few whipping pendulums lose or gain their whole energy);
the adaptive sub-steps cut it tenfold at equal cost. The default (0.01 s, dθ = 0.1) is
the most accurate setting within the issue's budget (170,000 evaluations in ≤ 60 s on 2
cores, ≈ 3,400 sub-steps per evaluation at ~10 M sub-steps/s): 99 % of unforced
pendulums keep their energy within 2.8 % of m g r over 20 s, i.e. within about one
pixel of swing height on the 256×200 full image. ``dtheta=0.05`` buys another tenfold
for 1.7× the time.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._stats import N_ACC, accumulate, finalize, init_acc

__all__ = ["deriv", "energy", "simulate_statistics", "simulate_trajectory", "STATE_NAMES"]

STATE_NAMES = ("th1", "th2", "w1", "w2")


@njit(cache=True, inline="always")
def deriv(th1, th2, w1, w2, tau1, tau2, m1, m2, r1, r2, g):
    """Angular accelerations ``(α1, α2)`` (rad/s²) of the actuated double pendulum."""
    s1 = math.sin(th1)
    c1 = math.cos(th1)
    s2 = math.sin(th2)
    c2 = math.cos(th2)
    sd = s1 * c2 - c1 * s2          # sin(th1 - th2)
    cd = c1 * c2 + s1 * s2          # cos(th1 - th2)
    M = m1 + m2
    f1 = tau1 - tau2 - m2 * r1 * r2 * sd * w2 * w2 - M * g * r1 * s1
    f2 = tau2 + m2 * r1 * r2 * sd * w1 * w1 - m2 * g * r2 * s2
    iD = 1.0 / (m1 + m2 * sd * sd)
    # the constant factors are loop-invariant: the compiler hoists their divisions
    a1 = (r2 * f1 - r1 * cd * f2) * (1.0 / (r1 * r1 * r2)) * iD
    a2 = (M * r1 * f2 - m2 * r2 * cd * f1) * (1.0 / (m2 * r1 * r2 * r2)) * iD
    return a1, a2


def energy(th1, th2, w1, w2, r1, r2, m1, m2, g=9.81):
    """Total mechanical energy ``T + V`` (J) of states (numpy arrays broadcast together)."""
    d = th1 - th2
    T = 0.5 * (m1 + m2) * r1 ** 2 * w1 ** 2 + 0.5 * m2 * r2 ** 2 * w2 ** 2 \
        + m2 * r1 * r2 * w1 * w2 * np.cos(d)
    V = -(m1 + m2) * g * r1 * np.cos(th1) - m2 * g * r2 * np.cos(th2)
    return T + V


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
def simulate_statistics(P, n_steps, dt, g, dtheta, max_sub):
    """Integrate every row of ``P`` and return its accumulated statistics.

    Parameters
    ----------
    P : float64 array (b, 14)
        Input vectors in native units, columns as ``PendulumSystem.space`` (r1, r2, m1, m2,
        th1, th2, w1, w2, a1, f1, phi1, a2, f2, phi2).
    n_steps : int
        Number of output steps (duration = ``n_steps * dt`` s); statistics are sampled
        after each.
    dt : float
        Output step (s).
    g : float
        Gravity (m/s²).
    dtheta : float
        Largest angle (rad) a rod may turn in one RK4 sub-step (see ``_macro``).
    max_sub : int
        Cap on the sub-steps per output step.

    Returns
    -------
    acc : float64 array (b, N_ACC)
        Raw accumulators (see ``_stats``); ``finalize`` turns them into output vectors.
        A row whose state became non-finite is all NaN.
    """
    b = P.shape[0]
    acc = np.empty((b, N_ACC))
    for i in prange(b):
        r1, r2, m1, m2, A1, W1, ph1, A2, W2, ph2 = _unpack(P, i, g)
        th1 = P[i, 4]; th2 = P[i, 5]; w1 = P[i, 6]; w2 = P[i, 7]
        init_acc(acc[i], th1, th2, w1, w2, r1, r2)
        S1 = math.sin(ph1); C1 = math.cos(ph1); S2 = math.sin(ph2); C2 = math.cos(ph2)
        sh1 = math.sin(0.5 * W1 * dt); ch1 = math.cos(0.5 * W1 * dt)
        sh2 = math.sin(0.5 * W2 * dt); ch2 = math.cos(0.5 * W2 * dt)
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
            accumulate(acc[i], th1, th2, w1, w2, r1, r2)
        acc[i, N_ACC - 1] = nsub
        if not ok:
            acc[i, :] = np.nan
    return acc


@njit(cache=True, parallel=True)
def simulate_trajectory(P, n_steps, dt, g, every, dtheta, max_sub):
    """Integrate every row of ``P`` and record the state every ``every`` steps.

    Same arithmetic as :func:`simulate_statistics` (the same trajectory, bit for bit).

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
        S1 = math.sin(ph1); C1 = math.cos(ph1); S2 = math.sin(ph2); C2 = math.cos(ph2)
        sh1 = math.sin(0.5 * W1 * dt); ch1 = math.cos(0.5 * W1 * dt)
        sh2 = math.sin(0.5 * W2 * dt); ch2 = math.cos(0.5 * W2 * dt)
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
