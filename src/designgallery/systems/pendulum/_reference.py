"""An independent reference solution: the double pendulum in Cartesian coordinates.

Used by the tests and by ``benchmarks/pendulum_accuracy.py`` as truth for the compiled
integrator. It shares no code and no derivation with ``_physics``: the bobs are point
masses at ``p1``, ``p2`` in the plane, held by rod tensions ``λ1``, ``λ2`` (Lagrange
multipliers of the constraints ``|p1| = r1``, ``|p2 - p1| = r2``), so each evaluation of
the right-hand side solves the 6×6 linear system

    m1 a1 = m1 g + F1 − λ1 u1 + λ2 u2
    m2 a2 = m2 g + F2 − λ2 u2
    u1 · a1 = −|v1|² / r1                 (second derivative of |p1|² = r1²)
    u2 · (a2 − a1) = −|v2 − v1|² / r2

with ``u1 = p1 / r1``, ``u2 = (p2 − p1) / r2``. The motors act on massless rods, so a
torque is transmitted as a force perpendicular to the rod at its far end: rod 2 carries
``tau2`` (moment balance about bob 1: ``F2 = tau2 / r2 · n2``, and bob 1 feels the
reaction ``−F2``); rod 1 carries ``tau1 − tau2`` (``F1 = (tau1 − tau2) / r1 · n1 − F2``),
``n`` being the counter-clockwise normal of each rod. Angular accelerations follow from
``α = (u × a_rel) / r``.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["cartesian_rhs", "reference_solution"]


def cartesian_rhs(t, s, p, g=9.81):
    """``d/dt (th1, th2, w1, w2)`` by the Cartesian constraint-force method (one pendulum)."""
    r1, r2, m1, m2 = p[0], p[1], p[2], p[3]
    A1 = p[8] * (m1 + m2) * g * r1
    A2 = p[11] * m2 * g * r2
    tau1 = A1 * math.sin(2 * math.pi * p[9] * t + p[10])
    tau2 = A2 * math.sin(2 * math.pi * p[12] * t + p[13])
    th1, th2, w1, w2 = s
    u1 = np.array([math.sin(th1), -math.cos(th1)])
    u2 = np.array([math.sin(th2), -math.cos(th2)])
    n1 = np.array([math.cos(th1), math.sin(th1)])
    n2 = np.array([math.cos(th2), math.sin(th2)])
    v1 = r1 * w1 * n1
    v21 = r2 * w2 * n2                      # velocity of bob 2 relative to bob 1
    F2 = tau2 / r2 * n2
    F1 = (tau1 - tau2) / r1 * n1 - F2
    grav = np.array([0.0, -g])
    # unknowns: a1x, a1y, a2x, a2y, λ1, λ2
    A = np.zeros((6, 6))
    rhs = np.zeros(6)
    A[0:2, 0:2] = m1 * np.eye(2); A[0:2, 4] = u1; A[0:2, 5] = -u2
    rhs[0:2] = m1 * grav + F1
    A[2:4, 2:4] = m2 * np.eye(2); A[2:4, 5] = u2
    rhs[2:4] = m2 * grav + F2
    A[4, 0:2] = u1; rhs[4] = -(v1 @ v1) / r1
    A[5, 0:2] = -u2; A[5, 2:4] = u2; rhs[5] = -(v21 @ v21) / r2
    x = np.linalg.solve(A, rhs)
    a1, a2 = x[0:2], x[2:4]
    al1 = (u1[0] * a1[1] - u1[1] * a1[0]) / r1
    rel = a2 - a1
    al2 = (u2[0] * rel[1] - u2[1] * rel[0]) / r2
    return np.array([w1, w2, al1, al2])


def reference_solution(p, t_eval, *, g=9.81, rtol=1e-10, atol=1e-10):
    """Integrate one pendulum (input vector ``p``, shape (14,)) with DOP853 at tight tolerance.

    Returns ``(len(t_eval), 4)`` states ``(th1, th2, w1, w2)``.
    """
    p = np.asarray(p, float)
    t_eval = np.asarray(t_eval, float)
    sol = solve_ivp(cartesian_rhs, (0.0, float(t_eval[-1])), p[4:8], method="DOP853", t_eval=t_eval,
                    args=(p, g), rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"reference solve_ivp failed: {sol.message}")
    return sol.y.T
