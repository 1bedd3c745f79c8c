"""The hopper dog's controller, in the spirit of Raibert's one-legged hoppers (Raibert 1986).

Hopping is split into flight and stance by whether the foot touches the ground, and three
decoupled servos act:

- **Hopping height.** The leg is a spring (stiffness ``K_LEG``) whose rest length the
  controller sets. In stance, while the leg extends, the rest length is raised by a thrust
  δ; the energy added is about ``K_LEG·δ·Δq``. δ is adapted once per hop at the apex:
  ``δ ← δ + G_HEIGHT·(h_desired − h_apex)``, so the apex height of the foot tracks the desired
  hopping height.
- **Forward velocity.** In flight the hip places the foot at ``x_f = v·T_s/2 + K_V·(v − v_d)``
  ahead of the hip (``T_s`` the measured stance time): the neutral point plus a correction
  that makes the next stance accelerate the body towards the desired velocity ``v_d``.
  Sideways, the same law holds with ``v_d = 0``.
  An integral of the velocity error, updated once per hop, adds to ``x_f`` and removes
  the steady offset the neutral-point estimate leaves.
- **Attitude.** In stance the hip torques servo the body's pitch and roll to zero (the leg is
  loaded, so hip torque turns the body, not the leg).

The appendages (neck, ears, tail) are PD servos on their desired joint angles. Everything
runs in one numba function called once per simulation step, so a 30-second simulation
costs MuJoCo's step time plus a few microseconds of control.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["control", "heading", "new_state", "STATE_SIZE", "FOOT_RADIUS", "LEG_OFFSET"]

# Physical and gain constants (SI units). Gains were tuned on the basic motion and checked
# over the default input ranges (tests/systems/hopper/test_hopper.py).
K_LEG = 4000.0          # N/m, leg spring
C_LEG = 5.0             # N·s/m, leg damping in stance
REST = 0.05             # m, nominal rest extension of the leg slide
K_FLIGHT, C_FLIGHT = 800.0, 20.0   # leg length servo in flight
G_HEIGHT = 0.05         # thrust adaptation per hop (m of thrust per m of height error)
THRUST_MAX = 0.09       # m
K_V = 0.12              # s, foot placement velocity gain, forward
K_VY = 0.09             # s, sideways
V_ERR_MAX = 0.3         # m/s, largest velocity error one foot placement corrects
K_I, I_MAX = 0.02, 0.08 # m per (m/s) per hop, and its bound (m)
FOOT_MAX = 0.25         # m, largest foot offset the hip may ask for
KP_ATT, KD_ATT = 60.0, 6.0       # stance attitude servo
KP_HIP, KD_HIP = 40.0, 2.0       # flight hip position servo
FOOT_RADIUS = 0.03
LEG_OFFSET = 0.51       # m, hip joint to foot centre at zero slide extension
CONTACT = 0.034         # foot centre height under which the foot counts as on the ground

# Appendage servos: (qpos index, dof index, kp, kd, ctrl index) for neck, ears, tail.
# Ear roll of the right ear mirrors the left (its joint axis is flipped in the MJCF).
STATE_SIZE = 8   # phase, thrust, last apex, touchdown time, stance time, previous vz, hops, velocity integral


def new_state() -> np.ndarray:
    s = np.zeros(STATE_SIZE)
    s[1] = 0.02   # initial thrust
    s[4] = 0.17   # initial stance-time guess, s
    return s


@numba.njit(cache=True, nogil=True)
def heading(R):
    """cos and sin of the body's heading (its x axis projected on the ground)."""
    hx, hy = R[0], R[3]
    norm = np.sqrt(hx * hx + hy * hy) + 1e-12
    return hx / norm, hy / norm


@numba.njit(cache=True, nogil=True)
def control(t, qpos, qvel, R, foot_z, ctrl, st, des, apex):
    """One control step.

    Parameters
    ----------
    t : float, s
    qpos, qvel : arrays (25,), (24,)
        MuJoCo state (free joint first).
    R : array (9,)
        The torso's rotation matrix, row-major (``data.xmat[torso]``).
    foot_z : float, m
        Height of the foot centre.
    ctrl : array (10,)
        Actuator controls, written.
    st : array (STATE_SIZE,)
        Controller state, updated.
    des : array (7,)
        Desired forward velocity (m/s), hopping height (m), ear pitch, ear roll, tail
        pitch, tail yaw, neck (rad) at time t.
    apex : array (1,)
        Set to the measured apex height (m) on the step where an apex happens, else -1.
    """
    # Work in the heading frame: the hip has no yaw actuator, so the body's heading drifts
    # (the tail's yaw swings turn it), and "forward" must follow the heading.
    ch, sh = heading(R)
    zx = ch * R[2] + sh * R[5]
    zy = -sh * R[2] + ch * R[5]
    pitch = np.arctan2(zx, R[8])
    roll = np.arctan2(-zy, R[8])
    wx, wy = qvel[3], qvel[4]
    vx = ch * qvel[0] + sh * qvel[1]
    vy = -sh * qvel[0] + ch * qvel[1]
    vz = qvel[2]
    q_leg, qd_leg = qpos[22], qvel[21]
    length = LEG_OFFSET + q_leg
    apex[0] = -1.0
    if foot_z < CONTACT:                       # stance
        if st[0] == 0.0:
            st[0] = 1.0
            st[3] = t
        rest = REST + (st[1] if qd_leg > 0.0 else 0.0)
        ctrl[2] = K_LEG * (rest - q_leg) - C_LEG * qd_leg
        ctrl[0] = KP_ATT * pitch + KD_ATT * wy
        ctrl[1] = KP_ATT * roll + KD_ATT * wx
    else:                                       # flight
        if st[0] == 1.0:
            st[4] = 0.7 * st[4] + 0.3 * (t - st[3])
            st[0] = 0.0
            st[6] += 1.0
            # integral of the velocity error, once per hop: removes the steady offset that
            # the neutral-point estimate v·T_s/2 leaves (measured 13 % without it)
            st[7] = min(I_MAX, max(-I_MAX, st[7] + K_I * (vx - des[0])))
        if st[5] > 0.0 and vz <= 0.0:           # apex of the hop
            h = foot_z - FOOT_RADIUS
            st[1] = min(THRUST_MAX, max(0.0, st[1] + G_HEIGHT * (des[1] - h)))
            st[2] = h
            apex[0] = h
        ctrl[2] = K_FLIGHT * (REST - q_leg) - C_FLIGHT * qd_leg
        # the correction is bounded so a large change of desired speed is reached over
        # several hops instead of one foot placement that trips the figure
        xf = vx * st[4] / 2.0 + K_V * min(V_ERR_MAX, max(-V_ERR_MAX, vx - des[0])) + st[7]
        yf = vy * st[4] / 2.0 + K_VY * vy
        xf = min(FOOT_MAX, max(-FOOT_MAX, xf))
        yf = min(FOOT_MAX, max(-FOOT_MAX, yf))
        hp = -np.arcsin(xf / length) - pitch
        hr = np.arcsin(yf / length) - roll
        ctrl[0] = KP_HIP * (hp - qpos[20]) - KD_HIP * qvel[19]
        ctrl[1] = KP_HIP * (hr - qpos[21]) - KD_HIP * qvel[20]
    st[5] = vz
    # appendage PD servos: neck; ears (both, mirrored roll); tail
    ctrl[3] = 6.0 * (des[6] - qpos[7]) - 0.15 * qvel[6]
    ctrl[4] = 0.3 * (des[2] - qpos[8]) - 0.004 * qvel[7]
    ctrl[5] = 0.3 * (des[3] - qpos[9]) - 0.004 * qvel[8]
    ctrl[6] = 0.3 * (des[2] - qpos[11]) - 0.004 * qvel[10]
    ctrl[7] = 0.3 * (des[3] - qpos[12]) - 0.004 * qvel[11]
    ctrl[8] = 1.5 * (des[4] - qpos[14]) - 0.02 * qvel[13]
    ctrl[9] = 1.5 * (des[5] - qpos[15]) - 0.02 * qvel[14]
