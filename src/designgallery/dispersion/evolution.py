"""The evolutionary dispersion heuristic of Marks et al. (1997), fig. 4.

::

    EVOLUTION_DISPERSE(I, O, t)
      for i = 1 to t:
        j = rand_int(1, n)
        u = perturb(I[j], i)            # magnitude decreasing with i
        v = map(u)
        k = worst_index(O)              # min NN distance, ties: smaller mean distance
        if is_better(v, O[k], O):  I[k], O[k] = u, v
        elif is_better(v, O[j], O): I[j], O[j] = u, v

``is_better(v, O[k], O)`` is true when ``v``'s nearest neighbour in ``O \\ {O[k]}`` is further
away than ``O[k]``'s nearest neighbour in ``O``, ties broken by mean distance to the same
sets. Because the worst member holds the set's minimum NN distance ``m``, and every rule only
admits ``v`` when its NN distance beats that of the member it evicts (≥ ``m``), the minimum NN
distance of the set never decreases.

Departures from the letter of fig. 4, each deliberate:

- *Step size.* "Inversely proportional to i" read literally (σ₀/i) collapses the step before
  most members were ever perturbed (measured: the final set is barely better than random;
  see FIELD-NOTES). The default schedule is ``σ_i = σ₀ · n / (n + i)`` (σ₀ = 0.25 of each
  dimension's range, in unit coordinates): the same 1/i decay, delayed by one pass over the
  set. ``schedule="paper"`` gives σ₀/i.
- *Parent replacement.* Fig. 4 writes only ``O[j] ← v``; we also set ``I[j] ← u`` (otherwise
  the input and output sets disagree).
- *Batches.* With ``batch = b > 1``, b perturbations (trial indices i … i+b-1, parents drawn
  independently) are mapped in one call and the rules applied in order; a child whose
  parent's slot was already replaced earlier in the same batch is tested only against the
  worst member. ``b = 1`` is fig. 4 exactly.
- *Invalid outputs* (NaN rows, raising mappings, rejected outputs) are discarded; the trial
  still counts. The initial set is drawn until it holds n valid members (those extra draws
  count as evaluations too).
"""
from __future__ import annotations

import numpy as np

from .neighbors import NeighborSet

__all__ = ["evolution", "step_sizes"]


def step_sizes(i, *, n: int, sigma0: float, schedule: str) -> np.ndarray:
    """Perturbation scale (unit coordinates) for trial indices ``i`` (1-based)."""
    i = np.asarray(i, float)
    if schedule == "hyperbolic":
        return sigma0 * n / (n + i)
    if schedule == "paper":
        return sigma0 / i
    if schedule == "constant":
        return np.full_like(i, sigma0)
    raise ValueError(f"unknown step schedule {schedule!r}; expected 'hyperbolic', 'paper' or 'constant'")


def evolution(space, run, *, n: int, trials: int, batch: int, rng, sigma0: float = 0.25,
              schedule: str = "hyperbolic"):
    """Run fig. 4; returns ``(inputs, outputs, info)``. ``run`` is a :class:`._run.Run`."""
    X, Y = run.first_valid(space, n, rng, chunk=n)
    X, Y = X[:n].copy(), Y[:n].copy()
    run.fit_scaling(Y)
    S = NeighborSet(run.transform(Y), run.metric.code)
    version = np.zeros(n, np.int64)  # bumped whenever a slot is replaced
    run.record(S, force=True)
    counts = {"replaced_worst": 0, "replaced_parent": 0, "rejected_trials": 0, "invalid_trials": 0}
    i = 0
    while i < trials:
        b = min(batch, trials - i)
        sig = step_sizes(np.arange(i + 1, i + b + 1), n=n, sigma0=sigma0, schedule=schedule)
        J = rng.integers(0, n, size=b)
        seen = version[J].copy()
        U = space.perturb(X[J], sig, rng)
        V, ok = run.evaluate(U)
        Z = run.transform(V)
        for t in range(b):
            if not ok[t]:
                counts["invalid_trials"] += 1
                continue
            j = int(J[t]) if version[J[t]] == seen[t] else -1
            action, slot = S.trial(Z[t], j)
            if action:
                X[slot], Y[slot] = U[t], V[t]
                version[slot] += 1
                counts["replaced_worst" if action == 1 else "replaced_parent"] += 1
            else:
                counts["rejected_trials"] += 1
        i += b
        run.record(S)
    run.record(S, force=True)
    info = dict(counts, sigma0=sigma0, schedule=schedule, batch=batch, trials=trials,
                final_sigma=float(step_sizes([max(trials, 1)], n=n, sigma0=sigma0, schedule=schedule)[0]))
    return X, Y, info
