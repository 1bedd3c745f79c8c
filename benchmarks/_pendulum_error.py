"""The pendulum integrator's state error against the independent reference, shared by
``pendulum_accuracy.py`` (column A) and ``pendulum.py`` (the baseline's matched tolerance).

The error of one candidate is ``max`` over the 4 state variables ``(th1, th2, w1, w2)`` of
``|state(T) − reference(T)|`` at ``T = 2 s``, driven (motors on), the reference being the
Cartesian constraint-force solution (``reference_solution``: DOP853, rtol = atol = 1e-10).
The candidates are the first ``n`` of ``space.sample(·, rng=12345)``.
"""
from __future__ import annotations

import numpy as np

from designgallery.systems.pendulum import MAX_SUBSTEPS, reference_solution, simulate_trajectory

T_ERROR = 2.0
SEED = 12345


def error_inputs(system, n: int) -> np.ndarray:
    """The candidates the error is measured on: ``(n, 14)``."""
    return system.space.sample(n, rng=SEED)


def reference_states(P, T: float = T_ERROR, g: float = 9.81) -> np.ndarray:
    """Reference states ``(len(P), 4)`` at ``T``."""
    return np.array([reference_solution(p, [0.0, T], g=g)[-1] for p in P])


def product_states(P, dt: float, dtheta: float, g: float, T: float = T_ERROR, simulate=simulate_trajectory) -> np.ndarray:
    """The product's integrator (output step ``dt``, largest turn per sub-step ``dtheta``)
    at ``T``: ``(len(P), 4)``. Rows are bit-identical whatever the batch. ``simulate``
    may name another kernel with the same signature (today's scalar kernel, for instance)."""
    n = int(round(T / dt))
    return simulate(np.ascontiguousarray(P, dtype=np.float64), n, dt, g, n, dtheta, MAX_SUBSTEPS)[:, -1]


def state_error(states, refs) -> np.ndarray:
    """Per-candidate error ``(len(states),)``: the largest absolute state difference."""
    return np.abs(np.asarray(states) - np.asarray(refs)).max(axis=1)
