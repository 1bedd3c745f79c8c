"""Throughput of the pendulum mapping, against a per-pendulum ``solve_ivp`` baseline at matched
accuracy and on the same cores.

Prints, in one run:
- a header: cores, numba's thread count and the threading layer in use
  (``numba.threading_layer()`` once the mapping's parallel kernel has run), the load average;
- evaluations per second of ``PendulumSystem.map`` (20 s of motion each, default step),
  measured on 20,000 evaluations drawn from the space, in one batch and in batches of 64
  (what a dispersion sends); wall and CPU time;
- the time for 170,000 evaluations (the paper's plateau, 6.5 h on a MIPS R10000)
  extrapolated from that run; goal ≤ 60 s on a 2-core machine;
- the kernel against today's kernel (``_scalar.simulate_statistics_scalar``: one pendulum
  per thread, C-library sines; the kernel the product used before the SIMD-lane one), on
  the same 20,000 inputs, threads and settings, in the same run: CPU seconds per 1,000
  evaluations of each, their ratio, and how far the outputs of the two differ. Goal
  (issue 22): ≤ 0.35 core-s per 1,000 on the slower machine of this kind, where today's
  kernel costs 1.04; machines of this kind differ 1.6× per core, so the script also prints
  the figure scaled to that machine (1.04 / ratio) and the 0.35 / 1.6 = 0.22 that this
  machine must reach if it happens to be the fastest kind;
- the accuracy match: the product's state error at t = 2 s against the independent Cartesian
  reference (the measure of ``pendulum_accuracy.py``'s column A, shared through
  ``_pendulum_error.py``), median over its 24 candidates, and the loosest ``solve_ivp``
  tolerance (RK45, ``atol = rtol / 1000``, log-bisected) whose median error on the same
  candidates is no larger; both errors (median and max) are printed;
- the baseline at that tolerance: ``scipy.integrate.solve_ivp`` of the same equations in
  plain Python, one pendulum per call, the statistics computed from its 0.01 s dense output
  (``trajectory_statistics``), run on as many worker processes (spawned) as the product has
  numba threads, so both sides use the same cores; its wall time per pendulum and its CPU
  time (the workers' own) per pendulum; the speed-up, wall and CPU; goal ≥ 50×;
- the media's cost (``--render``, default 16 entries): wall and CPU seconds per entry.

The machine's load average is printed before and after: on a shared machine the wall-clock
figures move by tens of percent (or several times); CPU time is the steadier figure.

Run: PYTHONPATH=src python benchmarks/pendulum.py [--n 20000] [--baseline 32]
"""
from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from scipy.integrate import solve_ivp

from _pendulum_error import T_ERROR, error_inputs, product_states, reference_states, state_error
from designgallery.systems.pendulum import MAX_SUBSTEPS, PendulumSystem, simulate_statistics, trajectory_statistics
from designgallery.systems.pendulum._scalar import simulate_statistics_scalar
from designgallery.systems.pendulum._stats import finalize_batch

SLOW_MACHINE_TODAY = 1.04      # core-s per 1,000 evaluations of today's kernel on the slower machine (issue 22)
GOAL = 0.35                    # core-s per 1,000 evaluations there
SPREAD = 1.6                   # per-core speed spread between machines of this kind


def angle_rhs(t, s, p, g):
    """The same equations of motion as the compiled kernel, in plain Python."""
    r1, r2, m1, m2 = p[0], p[1], p[2], p[3]
    tau1 = p[8] * (m1 + m2) * g * r1 * math.sin(2 * math.pi * p[9] * t + p[10])
    tau2 = p[11] * m2 * g * r2 * math.sin(2 * math.pi * p[12] * t + p[13])
    th1, th2, w1, w2 = s
    sd, cd = math.sin(th1 - th2), math.cos(th1 - th2)
    M = m1 + m2
    f1 = tau1 - tau2 - m2 * r1 * r2 * sd * w2 * w2 - M * g * r1 * math.sin(th1)
    f2 = tau2 + m2 * r1 * r2 * sd * w1 * w1 - m2 * g * r2 * math.sin(th2)
    D = m1 + m2 * sd * sd
    return [w1, w2, (r2 * f1 - r1 * cd * f2) / (r1 * r1 * r2 * D),
            (M * r1 * f2 - m2 * r2 * cd * f1) / (m2 * r1 * r2 * r2 * D)]


def baseline_states(X, T, g, rtol):
    """The baseline's states ``(len(X), 4)`` at ``T``."""
    return np.array([solve_ivp(angle_rhs, (0.0, T), x[4:8], args=(x, g), rtol=rtol, atol=rtol * 1e-3).y[:, -1]
                     for x in X])


def baseline_outputs(args):
    """Worker task: output vectors of the rows ``X`` and this process's CPU seconds for them."""
    X, duration, dt, n_steps, g, rtol = args
    c0 = time.process_time()
    t_eval = np.arange(n_steps + 1) * dt
    out = [trajectory_statistics(solve_ivp(angle_rhs, (0.0, duration), x[4:8], t_eval=t_eval, args=(x, g),
                                           rtol=rtol, atol=rtol * 1e-3).y.T, x)
           for x in X]
    return np.array(out), time.process_time() - c0


def _warm(_):
    trajectory_statistics(np.zeros((3, 4)), np.full(14, 1.0))
    return os.getpid()


def matched_rtol(P, refs, target, g, lo=-10.0, hi=-3.0, steps=8):
    """Log-bisect ``rtol`` in [10^lo, 10^hi] for the loosest whose median error ≤ ``target``.
    Returns ``(rtol, errors at it)``."""
    err_lo = state_error(baseline_states(P, T_ERROR, g, 10.0 ** lo), refs)
    if np.median(err_lo) > target:
        raise RuntimeError(f"solve_ivp at rtol 1e{lo:g} is less accurate than the product "
                           f"({np.median(err_lo):.2e} > {target:.2e}): widen the search")
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        err = state_error(baseline_states(P, T_ERROR, g, 10.0 ** mid), refs)
        if np.median(err) <= target:
            lo, err_lo = mid, err
        else:
            hi = mid
    return 10.0 ** lo, err_lo


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20000, help="product evaluations (default 20000)")
    ap.add_argument("--baseline", type=int, default=32, help="pendulums given to the baseline (default 32)")
    ap.add_argument("--n-ref", type=int, default=24, help="candidates of the accuracy match (default 24, "
                    "as pendulum_accuracy.py)")
    ap.add_argument("--render", type=int, default=16, help="entries whose media are rendered and timed "
                    "(thumbnail, full image, sprite sheet; default 16, 0 to skip)")
    args = ap.parse_args()
    system = PendulumSystem()
    g = system.gravity
    X = system.space.sample(args.n, rng=2026)
    load0 = os.getloadavg()
    system.map(X[:8])                                   # compile / load the cache: the parallel kernel has run
    threads = numba.get_num_threads()
    print(f"cpus: {os.cpu_count()}; numba: {threads} threads, threading layer {numba.threading_layer()!r}; "
          f"load average before: {' '.join(f'{v:.2f}' for v in load0)}")

    t0, c0 = time.perf_counter(), time.process_time()
    Y = system.map(X)
    t_one, c_one = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(0, args.n, 64):
        system.map(X[i:i + 64])
    t_64, c_64 = time.perf_counter() - t0, time.process_time() - c0
    sub = simulate_statistics(X[:2000], system.n_steps, system.dt, g, system.dtheta, MAX_SUBSTEPS)[:, -1]
    rate_one, rate_64 = args.n / t_one, args.n / t_64
    print(f"\nproduct: PendulumSystem.map on {threads} numba threads (dt {system.dt}, dθ {system.dtheta})")
    print(f"  one batch of {args.n}: {t_one:.2f} s wall, {c_one:.2f} s CPU = {rate_one:,.0f} evaluations/s "
          f"({np.nanmean(sub) * rate_one / 1e6:.1f} M RK4 sub-steps/s, {np.nanmean(sub) * args.n / c_one / 1e6:.1f} M "
          f"per CPU-second, {np.nanmean(sub):.0f} sub-steps per evaluation)")
    print(f"  batches of 64:       {t_64:.2f} s wall, {c_64:.2f} s CPU = {rate_64:,.0f} evaluations/s")
    print(f"  invalid (NaN) rows: {int(np.isnan(Y[:, 0]).sum())} of {args.n}")
    print(f"  170,000 evaluations of 20 s: {170000 / rate_one:.1f} s in one batch, {170000 / rate_64:.1f} s in "
          f"batches of 64 (goal <= 60 s; the paper: 6.5 h); {170 * c_one / args.n * 1000:.1f} CPU-s")

    # the kernel against today's scalar kernel: same inputs, threads, settings
    args_k = (system.n_steps, system.dt, g, system.dtheta, MAX_SUBSTEPS)
    simulate_statistics_scalar(X[:8], *args_k)          # compile / load the cache
    t0, c0 = time.perf_counter(), time.process_time()
    acc_s = simulate_statistics_scalar(X, *args_k)
    Ys = finalize_batch(acc_s, X)
    t_s, c_s = time.perf_counter() - t0, time.process_time() - c0
    k_new, k_old = 1000 * c_one / args.n, 1000 * c_s / args.n
    ratio = k_old / k_new
    print(f"\nkernel: SIMD lanes (_lanes) against today's scalar kernel (_scalar), {args.n} evaluations, "
          f"{threads} threads, CPU time")
    print(f"  today's kernel: {t_s:.2f} s wall, {c_s:.2f} s CPU = {k_old:.3f} core-s per 1,000 evaluations "
          f"({np.nanmean(acc_s[:, -1]) * args.n / c_s / 1e6:.1f} M RK4 sub-steps per CPU-second)")
    print(f"  product:        {t_one:.2f} s wall, {c_one:.2f} s CPU = {k_new:.3f} core-s per 1,000 evaluations")
    print(f"  ratio {ratio:.2f}x CPU ({t_s / t_one:.2f}x wall); on the slower machine (today's kernel "
          f"{SLOW_MACHINE_TODAY} core-s) that is {SLOW_MACHINE_TODAY / ratio:.3f} core-s per 1,000 "
          f"(goal <= {GOAL}); here {k_new:.3f} (<= {GOAL / SPREAD:.2f} meets the goal even if this machine is "
          f"{SPREAD}x faster per core than the slowest)")
    d = np.abs(Y - Ys)
    print(f"  outputs, product vs today's kernel: identical NaN rows: {bool(np.array_equal(np.isnan(Y), np.isnan(Ys)))}; "
          f"median |difference| per dimension {np.array2string(np.nanmedian(d, axis=0), precision=1)}; "
          f"rows within 1e-6 in every dimension: {np.mean(np.nanmax(d, axis=1) <= 1e-6):.0%} (the rest are "
          f"chaotic: rounding of sin/cos grows over 20 s)")

    # accuracy match, on pendulum_accuracy.py's candidates and measure
    P = error_inputs(system, args.n_ref)
    refs = reference_states(P, T_ERROR, g)
    err_p = state_error(product_states(P, system.dt, system.dtheta, g, T_ERROR), refs)
    rtol, err_b = matched_rtol(P, refs, float(np.median(err_p)), g)
    print(f"\naccuracy: state error at t = {T_ERROR:g} s against the Cartesian reference (DOP853, 1e-10), "
          f"{args.n_ref} candidates (as pendulum_accuracy.py column A)")
    print(f"  product (dt {system.dt}, dθ {system.dtheta}): median {np.median(err_p):.2e}, max {err_p.max():.2e}")
    print(f"  baseline solve_ivp RK45 at rtol {rtol:.2e}, atol {rtol * 1e-3:.2e} (the loosest with median error "
          f"<= the product's): median {np.median(err_b):.2e}, max {err_b.max():.2e}")

    # the baseline at that tolerance, on as many processes as the product has threads
    Xb = X[:args.baseline]
    ctx = mp.get_context("spawn")                       # no fork after a parallel kernel ran
    with ctx.Pool(threads) as pool:
        pool.map(_warm, range(threads), chunksize=1)    # imports done outside the timing
        chunks = [(c, system.duration, system.dt, system.n_steps, g, rtol) for c in np.array_split(Xb, len(Xb))]
        t0 = time.perf_counter()
        res = pool.map(baseline_outputs, chunks, chunksize=1)
        wall_b = time.perf_counter() - t0
    Yb = np.vstack([r[0] for r in res])
    t_base = wall_b / len(Xb)
    c_base = sum(r[1] for r in res) / len(Xb)
    print(f"\nbaseline: solve_ivp per pendulum, {len(Xb)} pendulums on {threads} spawned worker processes")
    print(f"  {t_base * 1e3:.1f} ms wall per pendulum = {1 / t_base:.1f} evaluations/s; "
          f"{c_base * 1e3:.1f} CPU-ms per pendulum")
    c_prod = c_one / args.n
    print(f"speed-up over the baseline, same {threads} cores, matched accuracy: wall {rate_one * t_base:.0f}x one "
          f"batch, {rate_64 * t_base:.0f}x batches of 64 (goal >= 50x); CPU {c_base / c_prod:.0f}x "
          f"({c_prod * 1e3:.2f} vs {c_base * 1e3:.1f} CPU-ms per evaluation)")
    agree = np.nanmedian(np.abs(Yb - Y[:len(Xb)]), axis=0)
    print(f"median |output difference| to the baseline per dimension: {np.array2string(agree, precision=3)}")
    if args.render:
        with tempfile.TemporaryDirectory() as folder:
            system.render(X[:1], Path(folder), ["warm"])
            t0, c0 = time.perf_counter(), time.process_time()
            system.render(X[:args.render], Path(folder), [f"e{i:03d}" for i in range(args.render)])
            w_r, c_r = (time.perf_counter() - t0) / args.render, (time.process_time() - c0) / args.render
        print(f"media (thumbnail, full image, {system.n_steps // round(1 / (system.fps * system.dt)) + 1}-frame sprite "
              f"sheet), {args.render} entries: {w_r:.2f} s wall, {c_r:.2f} CPU-s per entry -> 256 entries "
              f"{256 * w_r:.0f} s wall, {256 * c_r:.0f} CPU-s")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
