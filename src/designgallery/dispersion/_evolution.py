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
  most members were ever perturbed. The default schedule is ``σ_i = σ₀ · n / (n + i)``
  (σ₀ = 0.25 of each dimension's range, in unit coordinates): the same 1/i decay, delayed
  by one pass over the set. ``schedule="paper"`` gives σ₀/i.
- *Bounds.* Fig. 4 does not say what a perturbation past a bound does. We clip it to
  the bound (``edges="clip"``; ``"reflect"`` mirrors it back inside), which puts a share
  of the children exactly on the bounds: spread-out sets have members there (the
  corners of the box for the identity mapping), and the inputs at a bound are often the
  ones with the most extreme outputs. Clipping measured a few per cent better.
- *Parent replacement.* Fig. 4 writes only ``O[j] ← v``; we also set ``I[j] ← u`` (otherwise
  the input and output sets disagree).
- *Batches.* With ``batch = b > 1``, b perturbations (trial indices i … i+b-1, parents drawn
  independently) are mapped in one call and the rules applied in order; a child whose
  parent's slot was already replaced earlier in the same batch is tested only against the
  worst member. ``b = 1`` is fig. 4 exactly.
- *Batches in flight* (``inflight``, ours). To keep a cluster busy, up to ``depth =
  ceil(inflight / b)`` batches are mapped at once: a batch is proposed (parents, steps,
  perturbations drawn) from the set as it stands when a batch in flight less is allowed,
  and the batches are applied strictly in the order they were proposed. Which set a
  proposal sees is thus fixed by the trial counts alone, never by which evaluation finished
  first: the result is a function of the seed, b and depth, on every executor. The version
  check above covers a parent replaced meanwhile, and the accept rules compare against the
  set as it stands when applied, so the minimum NN distance still never decreases. Two
  rules keep the staleness from costing spread (with both, the final minimum NN distance
  is within 1 % of the synchronous batch's):

  * *a ramp*: early on most trials succeed, so the set changes fast; a batch is proposed
    only while the evaluations in flight stay within a quarter (``1/LAG``) of the trials
    proposed so far (the first batch always), so the full depth is reached after
    ``4 · inflight`` trials;
  * *least-busy parents*: the b parents of a batch are the members with the fewest
    children in flight (ties at random), not b independent draws: children of one parent
    in flight together compete for its slot, and once one has replaced it the others lose
    the parent rule.

  ``depth = 1`` is the loop above, exactly (the same draws from the generator).
- *Invalid outputs* (NaN rows, raising mappings, rejected outputs) are discarded; the trial
  still counts. The initial set is drawn until it holds n valid members (those extra draws
  count as evaluations too).

The measurements behind the step schedule, the clipping and the two rules are in
``docs/dispersion-tuning.md`` and ``docs/dispersion.md``.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from ._steps import RowTrials
from ._neighbors import REPLACED, NeighborSet

__all__ = ["evolution", "step_sizes", "in_flight_batches", "ramped", "apply_batch"]


#: evaluations in flight stay within 1/LAG of the trials proposed so far (see the docstring)
LAG = 4


def in_flight_batches(inflight: int | None, batch: int) -> int:
    """How many batches to keep in flight for ``inflight`` evaluations (at least one)."""
    return 1 if not inflight else max(1, math.ceil(int(inflight) / int(batch)))


def ramped(batches: int, batch: int, proposed: int) -> bool:
    """Whether ``batches`` batches may be in flight once ``proposed`` trials were proposed."""
    return batches * batch <= proposed / LAG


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


def _evolve_one_by_one(space, run, S, X, Y, *, n, trials, rng, sigma0, schedule, counts, edges, block=1024):
    """Fig. 4 at batch 1 with nothing in flight: one trial per mapping call, the parent
    indices and the perturbations' random numbers drawn ``block`` trials at a time, the
    perturbation compiled (:mod:`._steps`); the rules are those of the loop below."""
    d = space.d
    rows = RowTrials(space, run, S.Z.shape[1], clip=edges == "clip")
    i = 0
    while i < trials:
        m = min(block, trials - i)
        J = rng.integers(0, n, size=m)
        noise, flip, pick = rng.standard_normal((m, d)), rng.random((m, d)), rng.random((m, d))
        sig = step_sizes(np.arange(i + 1, i + m + 1), n=n, sigma0=sigma0, schedule=schedule)
        for t in range(m):
            j = int(J[t])
            action, slot, u, y = rows.step(S, X[j], sig[t], noise[t], flip[t], pick[t], j)
            if action > 0:
                X[slot], Y[slot] = u, y
                counts[REPLACED[action]] += 1
            else:
                counts["invalid_trials" if action < 0 else "rejected_trials"] += 1
            rows.record(S)
        i += m
    rows.flush()


def apply_batch(S, X, Y, version, J, seen, U, V, ok, Z, counts, nearest=False) -> np.ndarray:
    """Fig. 4's rules for each child of a collected batch, in order: ``U`` (b, d_in) the
    children, ``V`` their raw outputs, ``ok`` which are valid, ``Z`` the measured outputs,
    ``J`` their parents and ``seen`` the parents' versions when proposed. A child whose
    parent's slot was replaced meanwhile (``version[j] != seen``) is tested against the
    worst member only (and, with ``nearest``, its nearest member: ``packing``'s rule,
    :func:`._neighbors.trial`). Updates ``X``, ``Y``, ``version`` and ``counts``; returns
    the mask (b,) of accepted children."""
    won = np.zeros(len(U), np.bool_)
    for t in range(len(U)):
        if not ok[t]:
            counts["invalid_trials"] += 1
            continue
        j = int(J[t]) if version[J[t]] == seen[t] else -1
        action, slot = S.trial(Z[t], j, nearest)
        if action:
            won[t] = True
            X[slot], Y[slot] = U[t], V[t]
            version[slot] += 1
            counts[REPLACED[action]] += 1
    return won


def evolution(space, run, *, n: int, trials: int, batch: int, rng, sigma0: float = 0.25,
              schedule: str = "hyperbolic", inflight: int | None = None, edges: str = "clip"):
    """Run fig. 4; returns ``(inputs, outputs, info)``. ``run`` is a :class:`._run.DispersionRun`.

    Up to ``inflight`` evaluations (``ceil(inflight / batch)`` batches, at least one) are
    kept in flight, ramped up and with least-busy parents (see the module docstring);
    ``None`` or ≤ batch is fig. 4's propose-map-apply loop.
    """
    if edges not in ("reflect", "clip"):
        raise ValueError(f"edges must be 'reflect' or 'clip', got {edges!r}")
    X, Y = run.first_valid(space, n, rng, chunk=n)
    X, Y = X[:n].copy(), Y[:n].copy()
    run.fit_scaling(Y)
    S = NeighborSet(run.transform(Y), run.metric.code)
    version = np.zeros(n, np.int64)  # bumped whenever a slot is replaced
    run.record(S, force=True)
    counts = {"replaced_worst": 0, "replaced_parent": 0, "rejected_trials": 0, "invalid_trials": 0}
    depth = in_flight_batches(inflight, batch)
    if depth == 1 and batch == 1:
        _evolve_one_by_one(space, run, S, X, Y, n=n, trials=trials, rng=rng, sigma0=sigma0, schedule=schedule,
                    counts=counts, edges=edges)
        trials_done = trials
    else:
        trials_done = 0
    busy = np.zeros(n, np.int64)  # children in flight per member
    pending = deque()
    i = trials_done
    while i < trials or pending:
        while i < trials and len(pending) < depth and (not pending or ramped(len(pending) + 1, batch, i)):
            b = min(batch, trials - i)
            sig = step_sizes(np.arange(i + 1, i + b + 1), n=n, sigma0=sigma0, schedule=schedule)
            if depth == 1 or b > n:
                J = rng.integers(0, n, size=b)
            else:  # the b members with the fewest children in flight, ties at random
                J = np.argsort(busy + rng.random(n), kind="stable")[:b]
            np.add.at(busy, J, 1)
            seen = version[J].copy()
            U = space.perturb(X[J], sig, rng, edges=edges)
            pending.append((J, seen, U, run.submit(U)))
            i += b
        J, seen, U, ticket = pending.popleft()  # apply: the oldest batch in flight
        np.add.at(busy, J, -1)
        V, ok = run.collect(ticket)
        won = apply_batch(S, X, Y, version, J, seen, U, V, ok, run.transform(V), counts)
        counts["rejected_trials"] += int(ok.sum() - won.sum())
        run.record(S)
    run.record(S, force=True)
    info = dict(counts, sigma0=sigma0, schedule=schedule, batch=batch, trials=trials,
                final_sigma=float(step_sizes([max(trials, 1)], n=n, sigma0=sigma0, schedule=schedule)[0]))
    if depth > 1:
        info["inflight"] = depth * batch
    return X, Y, info
