"""Novelty exploration: ``packing``'s first phase at large budgets.

At 100,000 evaluations and n = 256, uniform random samples and the evolution of a set of
n members both stop reaching new outputs long before the budget is spent: on the double
pendulum, pyribs' novelty search (its min NN distance rising 19 % from 20,000 to 100,000
evaluations) outgrew ``packing`` (8 %). Its archive keeps spreading to the edges of what
the mapping can produce, because it samples near what is novel, not near what is kept.
So, when the budget is large, ``packing`` explores that way before it selects:

1. map ``2 n`` uniform random inputs (topped up to n valid ones as the exploration always
   is); they start the archive, and fix its threshold: ``threshold`` (2) × their mean NN
   distance, in the run's output scaling;
2. repeat, ``batch`` (32) inputs a mapping call: perturb archive members chosen at random
   by a relative step drawn log-uniformly in ``sigma`` ([0.03, 0.3]; a float: that one
   step) and clipped at the bounds; a valid output joins the
   archive when its mean distance to its ``k`` (10) nearest archive outputs exceeds the
   threshold (novelty search, Lehman & Stanley 2011; :func:`._neighbors.novelty_add`);
3. every valid output is returned: the exploration sample that fig. 1 selects the initial
   set from, and that joins the pool of step 4.

The archive holds at most ``capacity`` rows (4,096): the novelty test costs ``O(m · d_out)``
a row. Once full, members are still drawn from it as parents.

This is pyribs 0.12's ``ProximityArchive`` fed by a ``GaussianEmitter`` (the benchmark's
peer) with steps of every scale instead of one, written over the run's compiled kernels:
at n = 256 and 100,000 evaluations of a near-free 12-value mapping, ``packing`` spends
51 µs an evaluation outside the mapping with it and 40 without (``benchmarks/
dispersion.py --runs-only``). :mod:`._packing` (step 1) has the measurements that chose the
share of the budget, the steps and the threshold.
"""
from __future__ import annotations

import numpy as np

from ._neighbors import NeighborSet, novelty_add

__all__ = ["novelty_explore"]


def novelty_explore(space, run, X0, n, rng, *, evaluations: int, chunk: int, inflight=None, near=None,
                    threshold: float = 2.0, k: int = 10, sigma=(0.03, 0.3), batch: int = 32,
                    capacity: int = 4096):
    """The exploration sample of a large budget: ``(X, Y, Z, m)``, every valid row of
    ``evaluations`` mapped inputs (at least ``n``), ``2 n`` of them uniform (``X0``'s first
    rows), the rest novelty search (module docstring), their outputs as the metric measures
    them (``run.transform``), and ``m``, the archive's size. Fits the run's output scaling
    on the uniform rows."""
    k0 = int(min(len(X0), 2 * n, evaluations))
    X, Y = run.explore(space, X0[:k0], n, rng, chunk=chunk, inflight=inflight, near=near)
    run.fit_scaling(Y)
    Z = run.transform(Y)
    kind = run.metric.code
    thr = float(threshold) * float(NeighborSet(Z, kind).mean_nn())
    A = np.empty((int(max(capacity, len(Z))), Z.shape[1]))
    AX = np.empty((len(A), X.shape[1]))
    acc = np.zeros(len(Z), np.bool_)
    m = novelty_add(A, 0, Z, int(k), thr, kind, acc)
    AX[:m] = X[acc]
    Xs, Ys, Zs = [X], [Y], [Z]
    end = max(int(evaluations), run.n_submitted)
    while run.n_submitted < end:
        b = int(min(batch, end - run.n_submitted))
        sig = sigma if np.isscalar(sigma) else np.exp(rng.uniform(*np.log(sigma), size=b))
        U = space.perturb(AX[rng.integers(0, m, size=b)], sig, rng, edges="clip")
        V, ok = run.collect(run.submit(U))
        if not ok.any():
            continue
        U, V = U[ok], V[ok]
        W = run.transform(V)
        Xs.append(U)
        Ys.append(V)
        Zs.append(W)
        if m < len(A):
            acc = np.zeros(len(U), np.bool_)
            m2 = novelty_add(A, m, W, int(k), thr, kind, acc)
            AX[m:m2] = U[acc]
            m = m2
    return np.vstack(Xs), np.vstack(Ys), np.vstack(Zs), m
