"""The pendulum integrator vectorised across pendulums: SIMD lanes with refill.

Same method as ``_scalar`` (today's scalar kernel, kept as the benchmarks' baseline):
classical RK4, each output step ``dt`` split into ``m = 1 + floor(max(|w1|, |w2|) dt / dθ)``
equal sub-steps (at most ``max_sub``), motor phases advanced by rotating their (sin, cos)
pair, statistics accumulated after every output step. What differs is the schedule:

- **Structure of arrays, one lane per pendulum.** ``L`` pendulums live in the lanes of one
  flat state array ``S[v * L + l]`` (variable ``v``, lane ``l``; one array, so LLVM can see
  that variables never alias and vectorises without run-time checks). One call of
  :func:`_step` advances *every* lane by one RK4 sub-step of its own length; its loop over
  lanes has no calls and no branches (``sincos`` is a polynomial, conditions are selects),
  so it compiles to AVX2 code working on four pendulums at once.
- **Lanes never wait for each other.** Each lane keeps its own sub-step counter ``j`` and
  count ``m``; when ``j`` reaches ``m`` the lane's output step is complete and, within the
  same vector pass, it accumulates its statistics, picks its next ``m`` and resets ``j``.
  A lane whose pendulum has finished its ``n_steps`` (or became non-finite) raises a flag;
  the scalar driver (:func:`_run`) then writes that pendulum's accumulators and refills the
  lane with the next pendulum of its chunk, so a slow, whipping pendulum never holds the
  other lanes idle. When the chunk runs dry, finished lanes are dropped by moving the last
  active lane into their place, and the vector loop runs over the active lanes only.
- **Shared sines.** ``sin``/``cos`` of the state after a sub-step serve both the
  statistics (bob positions) and the first RK4 stage of the next sub-step, so each
  sub-step costs eight ``sincos`` (three stages and the end state, two rods). The motors'
  half-sub-step rotation changes only when a lane's ``m`` does (about 4 % of sub-steps);
  the driver recomputes it then, instead of every lane paying for it on every sub-step.

Every lane performs the same IEEE operations on its own pendulum, whichever lane, chunk,
batch or thread it runs in, and no fast-math is used, so a row's result is bit-identical
whatever batch it arrives in. The statistics are those of ``_stats.accumulate`` applied to
the same samples (the tests compare them to ``trajectory_statistics`` of the recorded
trajectory, exactly).
"""
from __future__ import annotations

import math

import numpy as np
from numba import get_num_threads as numba_threads, njit, prange

from ._sincos import sincos
from ._stats import N_ACC, TWO_PI, init_acc

__all__ = ["simulate_statistics", "simulate_trajectory", "LANES"]

#: pendulums integrated side by side in one thread (two AVX2 vectors of 4 doubles; 16
#: measured no faster)
LANES = 8

L = LANES
# lane variables, S[v * L + l]
TH1, TH2, W1, W2, SN1, CS1, SN2, CS2 = 0, 1, 2, 3, 4, 5, 6, 7        # state and its sin/cos
PS1, PC1, PS2, PC2 = 8, 9, 10, 11                                  # motor phases (sin, cos)
MSUB, JSUB, KOUT, KREC, NEED = 12, 13, 14, 15, 16                  # schedule, flags
R1, R2, M1, M2, A1, HW1, A2, HW2 = 17, 18, 19, 20, 21, 22, 23, 24  # parameters (HW = ½ ω)
KW, KG1, KG2, I1, I2, MR1, M2R2 = 25, 26, 27, 28, 29, 30, 31       # derived constants
SH1, CH1, SH2, CH2 = 32, 33, 34, 35                                # motor rotation by half a sub-step
ACC = 36                                                           # N_ACC accumulators (_stats layout)
NV = ACC + N_ACC

NEED_RECORD, NEED_DONE, NEED_BAD, NEED_ROT = 1.0, 2.0, 4.0, 8.0


@njit(cache=True)   # inlined by LLVM (see _sincos)
def _accel(s1, c1, s2, c2, w1, w2, tau1, tau2, r1, r2, m1, m2, kw, kg1, kg2, i1, i2, mr1, m2r2):
    """``(α1, α2)`` from the sines and cosines of the rod angles: ``_physics.deriv``'s
    formula with its constant factors precomputed per lane (same operations, same order)."""
    sd = s1 * c2 - c1 * s2          # sin(th1 - th2)
    cd = c1 * c2 + s1 * s2          # cos(th1 - th2)
    f1 = tau1 - tau2 - kw * sd * w2 * w2 - kg1 * s1
    f2 = tau2 + kw * sd * w1 * w1 - kg2 * s2
    iD = 1.0 / (m1 + m2 * sd * sd)
    return (r2 * f1 - r1 * cd * f2) * i1 * iD, (mr1 * f2 - m2r2 * cd * f1) * i2 * iD


@njit(cache=True, inline="always")
def _substeps(w1, w2, dt, dtheta, max_sub):
    """Sub-steps of the next output step, ``1 + floor(max(|w1|, |w2|) dt / dθ)`` capped at
    ``max_sub``, as a float (NaN speeds give 1; such a lane is dropped at the step's end)."""
    a = abs(w1)
    b = abs(w2)
    q = (a if a > b else b) * dt / dtheta
    m = 1.0 + np.floor(q) if q > 1.0 else 1.0
    return float(max_sub) if q >= max_sub - 1 else m


@njit(cache=True, error_model="numpy")   # no ZeroDivisionError branch: it would block vectorising
def _step(S, nl, dt, dtheta, max_sub, n_steps, every, stop_bad):
    """One RK4 sub-step in each of the first ``nl`` lanes (the vectorised loop).

    A lane whose output step completes accumulates its statistics (``_stats.accumulate``
    written with selects) and chooses its next sub-step count. Its ``NEED`` flag is set
    (bit 1: record the state, every ``every`` output steps; bit 2: the pendulum is done,
    after ``n_steps`` or, with ``stop_bad``, at a non-finite state; bit 4: non-finite;
    bit 8: its sub-step count changed, so its motor rotation must be recomputed; that
    happens in about 4 % of sub-steps, and doing it here would cost every lane two more
    ``sincos`` per sub-step).
    Returns how many lanes raised a flag.
    """
    cnt = 0
    for l in range(nl):
        th1 = S[TH1 * L + l]; th2 = S[TH2 * L + l]; w1 = S[W1 * L + l]; w2 = S[W2 * L + l]
        s1 = S[SN1 * L + l]; c1 = S[CS1 * L + l]; s2 = S[SN2 * L + l]; c2 = S[CS2 * L + l]
        P1 = S[PS1 * L + l]; Q1 = S[PC1 * L + l]; P2 = S[PS2 * L + l]; Q2 = S[PC2 * L + l]
        r1 = S[R1 * L + l]; r2 = S[R2 * L + l]; m1 = S[M1 * L + l]; m2 = S[M2 * L + l]
        A1_ = S[A1 * L + l]; A2_ = S[A2 * L + l]
        kw = S[KW * L + l]; kg1 = S[KG1 * L + l]; kg2 = S[KG2 * L + l]
        i1 = S[I1 * L + l]; i2 = S[I2 * L + l]; mr1 = S[MR1 * L + l]; m2r2 = S[M2R2 * L + l]
        m = S[MSUB * L + l]
        h = dt / m
        # motor phases at t + h/2 (b) and t + h (c): rotate by half a sub-step (the
        # rotation changes only with m, so the driver recomputes it then: _rotation)
        sh1 = S[SH1 * L + l]; ch1 = S[CH1 * L + l]; sh2 = S[SH2 * L + l]; ch2 = S[CH2 * L + l]
        P1b = P1 * ch1 + Q1 * sh1; Q1b = Q1 * ch1 - P1 * sh1
        P2b = P2 * ch2 + Q2 * sh2; Q2b = Q2 * ch2 - P2 * sh2
        P1c = P1b * ch1 + Q1b * sh1; Q1c = Q1b * ch1 - P1b * sh1
        P2c = P2b * ch2 + Q2b * sh2; Q2c = Q2b * ch2 - P2b * sh2
        t1a = A1_ * P1; t2a = A2_ * P2; t1b = A1_ * P1b; t2b = A2_ * P2b; t1c = A1_ * P1c; t2c = A2_ * P2c
        # classical RK4 (the stages of _scalar._rk4)
        k1a, k1b = _accel(s1, c1, s2, c2, w1, w2, t1a, t2a, r1, r2, m1, m2, kw, kg1, kg2, i1, i2, mr1, m2r2)
        hh = 0.5 * h
        p1 = th1 + hh * w1
        p2 = th2 + hh * w2
        q1 = w1 + hh * k1a
        q2 = w2 + hh * k1b
        x1s, x1c = sincos(p1)
        x2s, x2c = sincos(p2)
        k2a, k2b = _accel(x1s, x1c, x2s, x2c, q1, q2, t1b, t2b, r1, r2, m1, m2, kw, kg1, kg2, i1, i2, mr1, m2r2)
        u1 = th1 + hh * q1
        u2 = th2 + hh * q2
        v1 = w1 + hh * k2a
        v2 = w2 + hh * k2b
        x1s, x1c = sincos(u1)
        x2s, x2c = sincos(u2)
        k3a, k3b = _accel(x1s, x1c, x2s, x2c, v1, v2, t1b, t2b, r1, r2, m1, m2, kw, kg1, kg2, i1, i2, mr1, m2r2)
        e1 = th1 + h * v1
        e2 = th2 + h * v2
        z1 = w1 + h * k3a
        z2 = w2 + h * k3b
        x1s, x1c = sincos(e1)
        x2s, x2c = sincos(e2)
        k4a, k4b = _accel(x1s, x1c, x2s, x2c, z1, z2, t1c, t2c, r1, r2, m1, m2, kw, kg1, kg2, i1, i2, mr1, m2r2)
        s6 = h / 6.0
        th1 = th1 + s6 * (w1 + 2.0 * q1 + 2.0 * v1 + z1)
        th2 = th2 + s6 * (w2 + 2.0 * q2 + 2.0 * v2 + z2)
        w1 = w1 + s6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
        w2 = w2 + s6 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)
        s1, c1 = sincos(th1)
        s2, c2 = sincos(th2)
        S[TH1 * L + l] = th1; S[TH2 * L + l] = th2; S[W1 * L + l] = w1; S[W2 * L + l] = w2
        S[SN1 * L + l] = s1; S[CS1 * L + l] = c1; S[SN2 * L + l] = s2; S[CS2 * L + l] = c2
        S[PS1 * L + l] = P1c; S[PC1 * L + l] = Q1c; S[PS2 * L + l] = P2c; S[PC2 * L + l] = Q2c
        S[(ACC + 15) * L + l] += 1.0                          # sub-steps taken

        # -- end of an output step? (every branch below is a select) --
        j = S[JSUB * L + l] + 1.0
        done = j >= m
        S[JSUB * L + l] = 0.0 if done else j
        mn = _substeps(w1, w2, dt, dtheta, max_sub) if done else m
        S[MSUB * L + l] = mn
        # _stats.accumulate of the new sample, where done. Written as "+= (x if done else 0)":
        # "S[b] + x if done else S[b]" puts a load under the condition, which stops LLVM
        # vectorising the loop. (A sum is never -0.0, so adding +0.0 changes no bit.)
        x1 = r1 * s1
        y1 = -r1 * c1
        b = ACC * L + l
        S[b] += x1 if done else 0.0
        S[b + L] += y1 if done else 0.0
        S[b + 2 * L] += (x1 + r2 * s2) if done else 0.0
        S[b + 3 * L] += (y1 - r2 * c2) if done else 0.0
        S[b + 4 * L] += abs(w1) if done else 0.0
        S[b + 5 * L] += abs(w2) if done else 0.0
        sg = 1.0 if w1 > 0.0 else (-1.0 if w1 < 0.0 else 0.0)
        last = S[b + 6 * L]
        flip = done & (sg != 0.0) & (last != 0.0) & (sg != last)
        S[b + 8 * L] += 1.0 if flip else 0.0
        S[b + 6 * L] = sg if done & (sg != 0.0) else last
        sg = 1.0 if w2 > 0.0 else (-1.0 if w2 < 0.0 else 0.0)
        last = S[b + 7 * L]
        flip = done & (sg != 0.0) & (last != 0.0) & (sg != last)
        S[b + 9 * L] += 1.0 if flip else 0.0
        S[b + 7 * L] = sg if done & (sg != 0.0) else last
        kq = np.floor((th1 + math.pi) / TWO_PI)
        last = S[b + 10 * L]
        S[b + 12 * L] += abs(kq - last) if done else 0.0
        S[b + 10 * L] = kq if done else last
        kq = np.floor((th2 + math.pi) / TWO_PI)
        last = S[b + 11 * L]
        S[b + 13 * L] += abs(kq - last) if done else 0.0
        S[b + 11 * L] = kq if done else last
        S[b + 14 * L] += 1.0 if done else 0.0
        # flags for the driver
        k = S[KOUT * L + l] + 1.0 if done else S[KOUT * L + l]
        S[KOUT * L + l] = k
        kr = S[KREC * L + l] + 1.0 if done else S[KREC * L + l]
        rec = done & (kr >= every)
        S[KREC * L + l] = 0.0 if rec else kr
        finite = (th1 - th1 == 0.0) & (th2 - th2 == 0.0) & (w1 - w1 == 0.0) & (w2 - w2 == 0.0)
        bad = done & (not finite)
        fin = done & ((k >= n_steps) | (bad & stop_bad))
        need = ((NEED_RECORD if rec else 0.0) + (NEED_DONE if fin else 0.0) + (NEED_BAD if bad else 0.0)
                + (NEED_ROT if mn != m else 0.0))
        S[NEED * L + l] = need
        cnt += 1 if need != 0.0 else 0
    return cnt


@njit(cache=True)
def _rotation(S, l, dt):
    """The motors' rotation by half a sub-step, ``(sin, cos)(½ ω h)``, for lane ``l``'s ``m``."""
    h = dt / S[MSUB * L + l]
    s, c = sincos(S[HW1 * L + l] * h)
    S[SH1 * L + l] = s; S[CH1 * L + l] = c
    s, c = sincos(S[HW2 * L + l] * h)
    S[SH2 * L + l] = s; S[CH2 * L + l] = c


@njit(cache=True)
def _load(S, l, P, i, g, dt, dtheta, max_sub, tmp):
    """Put pendulum ``P[i]`` into lane ``l`` at t = 0, its initial sample accumulated."""
    r1 = P[i, 0]; r2 = P[i, 1]; m1 = P[i, 2]; m2 = P[i, 3]
    th1 = P[i, 4]; th2 = P[i, 5]; w1 = P[i, 6]; w2 = P[i, 7]
    M = m1 + m2
    S[R1 * L + l] = r1; S[R2 * L + l] = r2; S[M1 * L + l] = m1; S[M2 * L + l] = m2
    S[A1 * L + l] = P[i, 8] * M * g * r1
    S[A2 * L + l] = P[i, 11] * m2 * g * r2
    S[HW1 * L + l] = 0.5 * (2.0 * math.pi * P[i, 9])
    S[HW2 * L + l] = 0.5 * (2.0 * math.pi * P[i, 12])
    S[KW * L + l] = m2 * r1 * r2
    S[KG1 * L + l] = M * g * r1
    S[KG2 * L + l] = m2 * g * r2
    S[I1 * L + l] = 1.0 / (r1 * r1 * r2)
    S[I2 * L + l] = 1.0 / (m2 * r1 * r2 * r2)
    S[MR1 * L + l] = M * r1
    S[M2R2 * L + l] = m2 * r2
    S[TH1 * L + l] = th1; S[TH2 * L + l] = th2; S[W1 * L + l] = w1; S[W2 * L + l] = w2
    s, c = sincos(th1)
    S[SN1 * L + l] = s; S[CS1 * L + l] = c
    s, c = sincos(th2)
    S[SN2 * L + l] = s; S[CS2 * L + l] = c
    s, c = sincos(P[i, 10])
    S[PS1 * L + l] = s; S[PC1 * L + l] = c
    s, c = sincos(P[i, 13])
    S[PS2 * L + l] = s; S[PC2 * L + l] = c
    S[MSUB * L + l] = _substeps(w1, w2, dt, dtheta, max_sub)
    _rotation(S, l, dt)
    S[JSUB * L + l] = 0.0; S[KOUT * L + l] = 0.0; S[KREC * L + l] = 0.0; S[NEED * L + l] = 0.0
    init_acc(tmp, th1, th2, w1, w2, r1, r2)
    for v in range(N_ACC):
        S[(ACC + v) * L + l] = tmp[v]


@njit(cache=True)
def _run(P, i0, i1, n_steps, dt, g, dtheta, max_sub, every, stop_bad, acc, traj):
    """Integrate rows ``i0 … i1 - 1`` of ``P`` in ``L`` refilled lanes (one thread)."""
    S = np.zeros(NV * L)
    row = np.empty(L, np.int64)
    jrec = np.empty(L, np.int64)
    tmp = np.empty(N_ACC)
    record = traj.shape[0] > 0
    nxt = i0
    nl = 0
    while nl < L and nxt < i1:
        _load(S, nl, P, nxt, g, dt, dtheta, max_sub, tmp)
        row[nl] = nxt
        jrec[nl] = 0
        nl += 1
        nxt += 1
    if record:
        for l in range(nl):
            for v in range(4):
                traj[row[l], 0, v] = S[v * L + l]
            jrec[l] = 1
    while nl > 0:
        if _step(S, nl, dt, dtheta, max_sub, n_steps, every, stop_bad) == 0:
            continue
        l = 0
        while l < nl:
            need = int(S[NEED * L + l])
            if need == 0:
                l += 1
                continue
            S[NEED * L + l] = 0.0
            i = row[l]
            if need & 8:
                _rotation(S, l, dt)
            if record and (need & 1):
                for v in range(4):
                    traj[i, jrec[l], v] = S[v * L + l]
                jrec[l] += 1
            if not (need & 2):
                l += 1
                continue
            for v in range(N_ACC):
                acc[i, v] = np.nan if need & 4 else S[(ACC + v) * L + l]
            if nxt < i1:                            # refill the lane
                _load(S, l, P, nxt, g, dt, dtheta, max_sub, tmp)
                row[l] = nxt
                jrec[l] = 0
                if record:
                    for v in range(4):
                        traj[nxt, 0, v] = S[v * L + l]
                    jrec[l] = 1
                nxt += 1
                l += 1
            else:                                   # drop it: the last active lane moves in
                nl -= 1
                if l < nl:
                    for v in range(NV):
                        S[v * L + l] = S[v * L + nl]
                    row[l] = row[nl]
                    jrec[l] = jrec[nl]


@njit(cache=True, parallel=True)
def _run_all(P, n_steps, dt, g, dtheta, max_sub, every, stop_bad, acc, traj, nt):
    b = P.shape[0]
    # about four chunks per thread (balance), but at least four lanes' worth each (refill)
    size = max(4 * L, (b + 4 * nt - 1) // (4 * nt))
    nch = (b + size - 1) // size
    for c in prange(nch):
        _run(P, c * size, min(b, (c + 1) * size), n_steps, dt, g, dtheta, max_sub, every, stop_bad, acc, traj)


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
        Largest angle (rad) a rod may turn in one RK4 sub-step.
    max_sub : int
        Cap on the sub-steps per output step.

    Returns
    -------
    acc : float64 array (b, N_ACC)
        Raw accumulators (see ``_stats``; the last column counts RK4 sub-steps);
        ``finalize_batch`` turns them into output vectors. A row whose state became
        non-finite is all NaN.
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    acc = np.empty((P.shape[0], N_ACC))
    if int(n_steps) < 1:                    # only the initial sample
        for i in range(P.shape[0]):
            init_acc(acc[i], P[i, 4], P[i, 5], P[i, 6], P[i, 7], P[i, 0], P[i, 1])
    elif P.shape[0]:
        _run_all(P, int(n_steps), float(dt), float(g), float(dtheta), int(max_sub), float(n_steps) + 1.0,
                 True, acc, np.empty((0, 1, 4)), numba_threads())
    return acc


def simulate_trajectory(P, n_steps, dt, g, every, dtheta, max_sub):
    """Integrate every row of ``P`` and record the state every ``every`` output steps.

    The same arithmetic as :func:`simulate_statistics` (the same trajectory, bit for bit);
    a pendulum that becomes non-finite is integrated on and records NaN.

    Returns
    -------
    traj : float64 array (b, n_steps // every + 1, 4)
        ``(th1, th2, w1, w2)`` at ``t = j * every * dt``, j = 0 … n_steps // every.
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    every = int(every)
    traj = np.empty((P.shape[0], int(n_steps) // every + 1, 4))
    if int(n_steps) < 1:
        traj[:, 0] = P[:, 4:8]
    elif P.shape[0]:
        _run_all(P, int(n_steps), float(dt), float(g), float(dtheta), int(max_sub), float(every), False,
                 np.empty((P.shape[0], N_ACC)), traj, numba_threads())
    return traj
