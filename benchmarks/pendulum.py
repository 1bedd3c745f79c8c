"""Throughput of the pendulum mapping, against a per-pendulum ``solve_ivp`` baseline.

Prints, in one run:
- evaluations per second of ``PendulumSystem.map`` (20 s of motion each, default step),
  measured on at least 20,000 evaluations drawn from the space, in one batch and in
  batches of 64 (what a dispersion sends);
- the time for 170,000 evaluations (the paper's plateau, 6.5 h on a MIPS R10000)
  extrapolated from that run; goal ≤ 60 s on a 2-core machine;
- the ratio to a per-pendulum baseline measured in the same run: ``scipy.integrate.
  solve_ivp`` (RK45, rtol 1e-6, atol 1e-9) of the same equations in plain Python, with
  the statistics computed from its 0.01 s dense output; goal ≥ 50×.

The machine's load average is printed before and after: on a shared machine the wall-clock
figures move by tens of percent (or several times). CPU time (``time.process_time``) is
printed too, with the projection to idle cores it implies.

Run: PYTHONPATH=src python benchmarks/pendulum.py [--n 20000] [--baseline 30]
"""
from __future__ import annotations

import argparse
import math
import os
import time

import numba
import numpy as np
from scipy.integrate import solve_ivp

from designgallery.systems.pendulum import PendulumSystem, trajectory_statistics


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


def baseline(system, X, rtol=1e-6, atol=1e-9):
    t_eval = np.arange(system.n_steps + 1) * system.dt
    out = []
    for x in X:
        sol = solve_ivp(angle_rhs, (0, system.duration), x[4:8], t_eval=t_eval, args=(x, system.gravity),
                        rtol=rtol, atol=atol)
        out.append(trajectory_statistics(sol.y.T, x))
    return np.array(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--baseline", type=int, default=30)
    args = ap.parse_args()
    system = PendulumSystem()
    print(f"cpus: {os.cpu_count()}, numba threads: {numba.get_num_threads()}, load average before: "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    X = system.space.sample(args.n, rng=2026)
    system.map(X[:8])                                   # compile / load the cache
    t0, c0 = time.perf_counter(), time.process_time()
    Y = system.map(X)
    t_one, c_one = time.perf_counter() - t0, time.process_time() - c0
    t0 = time.perf_counter()
    for i in range(0, args.n, 64):
        system.map(X[i:i + 64])
    t_64 = time.perf_counter() - t0
    from designgallery.systems.pendulum import simulate_statistics, MAX_SUBSTEPS
    sub = simulate_statistics(X[:2000], system.n_steps, system.dt, system.gravity, system.dtheta, MAX_SUBSTEPS)[:, -1]
    Xb = X[:args.baseline]
    t0, c0 = time.perf_counter(), time.process_time()
    Yb = baseline(system, Xb)
    t_base = (time.perf_counter() - t0) / len(Xb)
    c_base = (time.process_time() - c0) / len(Xb)
    rate_one, rate_64 = args.n / t_one, args.n / t_64
    print(f"mapping, one batch of {args.n}: {t_one:.2f} s = {rate_one:,.0f} evaluations/s "
          f"({np.nanmean(sub) * rate_one / 1e6:.1f} M RK4 sub-steps/s, {np.nanmean(sub):.0f} sub-steps per evaluation)")
    print(f"mapping, batches of 64:       {t_64:.2f} s = {rate_64:,.0f} evaluations/s")
    print(f"invalid (NaN) rows: {int(np.isnan(Y[:, 0]).sum())} of {args.n}")
    print(f"170,000 evaluations of 20 s: {170000 / rate_one:.1f} s in one batch, {170000 / rate_64:.1f} s in "
          f"batches of 64 (goal <= 60 s; the paper: 6.5 h)")
    print(f"baseline solve_ivp per pendulum ({len(Xb)} measured): {t_base * 1e3:.1f} ms = {1 / t_base:.1f} evaluations/s")
    print(f"speed-up over the baseline: {rate_one * t_base:.0f}x one batch, {rate_64 * t_base:.0f}x batches of 64 "
          f"(goal >= 50x)")
    t0 = time.perf_counter()
    baseline(system, Xb[:10], rtol=1e-3, atol=1e-6)
    t_loose = (time.perf_counter() - t0) / 10
    print(f"(solve_ivp at its default, looser tolerances, rtol 1e-3: {t_loose * 1e3:.1f} ms per pendulum, "
          f"speed-up {rate_one * t_loose:.0f}x)")
    ncpu = os.cpu_count() or 1
    cpu_per_1000 = c_one / args.n * 1000
    print(f"CPU time (steadier under load): mapping {cpu_per_1000:.2f} core-s per 1,000 evaluations -> "
          f"170,000 evaluations = {170 * cpu_per_1000 / ncpu:.1f} s if {ncpu} idle cores; baseline "
          f"{c_base * 1e3:.1f} core-ms per pendulum; speed-up per core {c_base * 1000 / cpu_per_1000:.0f}x, "
          f"on {ncpu} cores {ncpu * c_base * 1000 / cpu_per_1000:.0f}x")
    agree = np.nanmedian(np.abs(Yb - Y[:len(Xb)]), axis=0)
    print(f"median |output difference| to the baseline per dimension: {np.array2string(agree, precision=3)}")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
