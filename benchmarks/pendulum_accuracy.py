"""How accurate is the pendulum's fixed-step RK4, step by step? (chooses DEFAULT_DT)

Prints, for each step dt:
  A. the state error at t = 2 s of driven pendulums against the independent Cartesian
     reference (DOP853, rtol = atol = 1e-10), median and max over candidates
     (``_pendulum_error.py``, which benchmarks/pendulum.py uses to match its baseline);
  B. the energy drift of unforced pendulums over 20 s, max_t |E(t) − E(0)| divided by
     the potential-energy scale (m1 + m2) g r1 + m2 g r2, median / 99 % / max;
  C. how much the 12-number output vector moves against dt_ref = 0.00125 s, in units of
     each output's standard deviation over the candidates (median over dims of the
     median and of the 90th percentile over candidates): chaos makes long-run statistics
     of chaotic pendulums depend on any perturbation, so C's floor is not zero;
  D. the cost, in RK4 sub-steps per 20 s evaluation (mean over candidates).
Each configuration is (output step dt, largest turn per sub-step dθ); dθ = 9 means plain
fixed-step RK4. All rows use the product's kernel (``_lanes``, SIMD lanes) except the last,
which repeats the default (0.01, 0.1) with today's scalar kernel (``_scalar``, C-library
sines), so the two kernels' accuracy can be compared on the same candidates.

Run: PYTHONPATH=src python benchmarks/pendulum_accuracy.py [--n 200]
"""
from __future__ import annotations

import argparse
import os

import numpy as np

from _pendulum_error import T_ERROR, error_inputs, product_states, reference_states, state_error
from designgallery.systems.pendulum import MAX_SUBSTEPS, PendulumSystem, energy, simulate_statistics, simulate_trajectory
from designgallery.systems.pendulum._scalar import simulate_statistics_scalar, simulate_trajectory_scalar
from designgallery.systems.pendulum._stats import finalize_batch


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--n-ref", type=int, default=24)
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}")
    sysm = PendulumSystem()
    g = sysm.gravity
    P = error_inputs(sysm, args.n)
    lanes = (simulate_trajectory, simulate_statistics)
    scalar = (simulate_trajectory_scalar, simulate_statistics_scalar)
    configs = [(dt, dth, lanes) for dt, dth in
               [(0.02, 9.0), (0.01, 9.0), (0.005, 9.0), (0.0025, 9.0),
                (0.01, 0.1), (0.01, 0.07), (0.01, 0.05), (0.01, 0.025), (0.005, 0.05), (0.005, 0.025)]]
    configs.append((0.01, 0.1, scalar))
    refs = reference_states(P[:args.n_ref], T_ERROR, g)
    P0 = P.copy()
    P0[:, 8] = 0.0
    P0[:, 11] = 0.0
    r1, r2, m1, m2 = P0[:, 0], P0[:, 1], P0[:, 2], P0[:, 3]
    Escale = (m1 + m2) * g * r1 + m2 * g * r2
    dt_ref = 0.00125
    Yref = finalize_batch(simulate_statistics(P, int(round(20 / dt_ref)), dt_ref, g, 0.01, 64), P)
    sd = np.nanstd(Yref, axis=0)
    sd[sd == 0] = 1
    print(f"{'kernel':>6} {'dt':>8} {'dθ':>5} {'A med':>9} {'A max':>9} {'B med':>9} {'B 99%':>9} {'B max':>9} {'C med':>7} {'C 90%':>7} {'nan':>4} {'steps':>6}")
    for dt, dth, (sim_traj, sim_stats) in configs:
        err = state_error(product_states(P[:args.n_ref], dt, dth, g, T_ERROR, simulate=sim_traj), refs)
        N = int(round(20 / dt))
        tr = sim_traj(P0, N, dt, g, 1, dth, MAX_SUBSTEPS)
        E = energy(tr[:, :, 0], tr[:, :, 1], tr[:, :, 2], tr[:, :, 3], r1[:, None], r2[:, None],
                   m1[:, None], m2[:, None], g)
        drift = np.nanmax(np.abs(E - E[:, :1]), axis=1) / Escale
        acc = sim_stats(P, N, dt, g, dth, MAX_SUBSTEPS)
        steps = np.nanmean(acc[:, -1])
        Y = finalize_batch(acc, P)
        nan = int(np.isnan(Y[:, 0]).sum())
        D = np.abs(Y - Yref) / sd
        cm = np.median(np.nanmedian(D, axis=0))
        c9 = np.median(np.nanquantile(D, 0.9, axis=0))
        name = "lanes" if sim_traj is simulate_trajectory else "scalar"
        print(f"{name:>6} {dt:8.4f} {dth:5.3f} {np.median(err):9.2e} {np.max(err):9.2e} {np.median(drift):9.2e} "
              f"{np.quantile(drift, .99):9.2e} {np.max(drift):9.2e} {cm:7.3f} {c9:7.3f} {nan:4d} {steps:6.0f}")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
