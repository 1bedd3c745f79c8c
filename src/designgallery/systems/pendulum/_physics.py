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
ones. The motor sinusoids are advanced by rotating their (sin, cos) pair by the
half-sub-step angle (no ``sin`` of the phase per stage).

The batched kernel (``simulate_statistics``, ``simulate_trajectory``) is ``_lanes``: eight
pendulums side by side in SIMD lanes (structure of arrays, AVX2), each lane refilled with
the next pendulum as soon as its own finishes, so pendulums with many sub-steps never hold
the others idle; ``sin``/``cos`` are ``_sincos``'s branch-free polynomials (within ~1 ulp
of the C library's, which cannot be vectorised). No fast-math: every pendulum goes
through the same IEEE operations whatever lane, batch or thread it lands in, so results
are bit-identical across batch sizes and thread counts. Today's scalar kernel (one
pendulum per thread, C-library sines) is kept in ``_scalar`` as the benchmarks' baseline
and the tests' second implementation; the two agree to ~1e-11 rad over 2 s, and to
rounding on every non-chaotic 20 s statistic.

Measured (``benchmarks/pendulum_accuracy.py``, 200 candidates from the space, 24 against
the Cartesian reference; energy drift = max over 20 s of |E(t) − E(0)| over the
potential scale (m1 + m2) g r1 + m2 g r2, unforced; state error at t = 2 s, driven;
sub-steps per 20 s evaluation):

    ==================  ==========  =========  =========  ==========  =========
    integrator          drift med   drift 99%  drift max  err@2s max  sub-steps
    ==================  ==========  =========  =========  ==========  =========
    RK4 fixed 0.01 s    4.1e-05     0.95       1.2        4.7 rad     2000
    RK4 fixed 0.005 s   1.3e-06     0.11       0.18       1.35 rad    4000
    RK4 fixed 0.0025 s  6.7e-08     0.0044     0.012      0.041 rad   8000
    0.01 s, dθ 0.1      1.5e-05     0.027      0.099      1.37 rad    3130
    0.01 s, dθ 0.07     4.3e-06     0.011      0.043      0.048 rad   4120
    0.01 s, dθ 0.05     1.1e-06     0.0026     0.014      0.023 rad   5290
    ==================  ==========  =========  =========  ==========  =========

Today's scalar kernel gives the same medians and maxima on these rows; the 99 % column,
set by the two or three chaotic whipping pendulums among 200, moves by up to 40 % between
the kernels (fixed 0.005 s: 0.079 scalar, 0.11 lanes; default: 0.028, 0.027), as it does
under any change of rounding. Fixed
steps have a fat tail (a few whipping pendulums lose or gain their whole energy); the
adaptive sub-steps cut it tenfold at equal cost. The default (0.01 s, dθ = 0.1) was
chosen as the most accurate setting within the budget of the time (170,000 evaluations in
≤ 60 s on 2 cores): 99 % of unforced pendulums keep their energy within 2.7 % of m g r
over 20 s, i.e. within about one pixel of swing height on the 256×200 full image.
``dtheta=0.05`` buys another tenfold for 1.7× the time.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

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


# the batched integrator lives in _lanes (imported last: it needs nothing from here)
from ._lanes import simulate_statistics, simulate_trajectory  # noqa: E402
