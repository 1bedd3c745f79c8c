"""Max-min moves on a linearised mapping: ``packing``'s last phase on smooth mappings.

Late in a run, fig. 4's random perturbations of a crowded member rarely land where its
nearest-neighbour (NN) distance grows: in d input dimensions, most directions move its
output towards some neighbour. Where the mapping is smooth, the direction can be computed
instead:

1. pick a member among the n/16 most crowded (smallest NN distance);
2. estimate the Jacobian ``J`` (d_out × d, unit input coordinates) of the mapping at its input
   by forward differences of 0.001 (at most ``d`` evaluations, one mapping call), a tenth of
   the first trust half-width: a secant at the scale of the steps rather than a tangent,
   which on a rendered image is steeper than any step's effect where shadow edges cross
   pixels. Two kinds of input are left out:

   - one whose difference left the member's output exactly as it was (a spot's aim on a
     point light) is not differenced again for that member, nor for a child that takes a
     slot from it, in this call of the moves;
   - one whose difference moved the output by more than a tenth of the member's NN
     distance: a jump, not a slope (a light on the edge of a slit), where a linear program
     would promise a gain that no step gets.

   A member picked again where it stands (its steps were lost) reuses its last Jacobian
   (:class:`Jacobians`, kept through all of ``packing``'s rounds of moves) rather than
   mapping the same differences again: on the lighting space at 100,000 evaluations a
   quarter of them (499 of 1,954, seed 0) had been such repeats;
3. solve the linear program of the max-min move: for the member's ``k`` nearest
   neighbours ``z_j``, with ``g_j`` the gradient of its distance to ``z_j`` (Euclidean: the
   unit vector from ``z_j``; Manhattan: its signs) times ``J``, find the input step ``Δ``
   inside a trust box of half-width ``r`` (and the unit cube) maximising
   ``min_j (d_j + g_j · Δ)`` (:func:`maxmin_step`, a dense simplex compiled by numba);
4. map the stepped input and apply ``packing``'s rules (fig. 4's and the nearest member's,
   :func:`._neighbors.trial`) with the member as parent; a kept step
   doubles the member's ``r``, a lost one halves it; up to ``tries`` steps a Jacobian, none
   once the program finds no step at all.

Measured at n = 256 (``packing``'s min NN, the benchmark's scaling, against the same code
without the difference of 0.001, the two kinds of input left out and the rule on zero
steps): the lighting space at 100,000 evaluations 45.68 → 46.02 (3 seeds; 45.81 without
the difference of 0.001) and 42.99 → 43.49 at 20,000 (2 seeds); the difference alone,
against 0.0001 (2 seeds): at 20,000 the islands +0.8 %, the protein +1.1 %, blobs +0.4 %,
the pendulum 0, the helix and the particles −0.6 %; at 100,000 the islands +0.9 %, the
protein +0.4 %, blobs −0.1 %, the helix −0.6 %.
A difference of 0.003 did as well on the lighting space (46.05) and lost 0.5 % on blobs.
Reusing the Jacobians, at 100,000 evaluations: the protein 0.872 → 0.877 (6 seeds), the
islands +0.4 %, blobs +0.2 %, the helix +0.1 %, the particles +0.2 %, the pendulum −0.8 %
(its chaotic mapping: another path from the probe on; 2 seeds), the lighting space 45.98
→ 45.99 (5 seeds; 46.02 → 46.13 on seeds 0-2); at 20,000 within 0.1 % but for the protein's
seed 0 (−1.1 %) and the pendulum's (+0.6 %). Reusing a member's Jacobian after its own
kept steps too, as a secant, lost 0.5 % on the lighting space (2 seeds).

The moves give up, handing the rest of their budget back to the evolution, when they are
outdone by the evolution's last 2 n trials before them (``packing`` measures those):

- after ``5 (d + 1)`` evaluations or more, when they keep steps less than half as often
  per evaluation. A mapping that is not smooth at the scale of the members' spacing (the
  double pendulum's chaotic motion, where a forward difference predicts a step's output
  change no better than zero) then costs about that many evaluations: measured 90-177 on
  the pendulum, 115 on the particles at 20,000 evaluations;
- over any span of 2 n evaluations, when they raise the set's mean NN distance less per
  evaluation. Where the evolution is climbing (the lighting space: its spread grows
  tenfold from 2,000 to 20,000 evaluations) that takes one span (556-566 evaluations);
  on the protein, which passes the first test, 648; the islands at 100,000 gave up after
  5,724 of 25,000, when the moves had polished what they could;
- when the crowded members picked ``4 n_crowd`` times in a row mapped nothing: every input
  left out, or a model that sees no step up;
- in runs of 200 n trials or more, also over any span of 2 n evaluations that does not
  raise the set's minimum NN distance; ``packing`` then lets its evolution run for a while
  and calls the moves again (its step 5).

Measured at n = 256, min NN with the benchmark's scaling (``benchmarks/
dispersion_scale.py``), the last quarter of the budget in this phase against the same
evaluations of evolution, in a first prototype (seed 0, the moves after a whole
``packing`` run of three quarters of the budget): the islands 0.857 → 0.919 at 20,000
evaluations and 0.949 → 0.968 at 100,000; the helix 0.0724 → 0.0751 at 20,000. At 2,000
it lost on the helix (0.0608 → 0.0553), so ``packing`` runs it only from 20 n trials of
evolution on. Variants measured there and dropped: a soft-min gradient step instead of
the linear program (islands at 20,000: 0.848), a subgradient ascent on the linear model
(0.889), Broyden updates of ``J`` between steps (0.951-0.955 at 100,000), one step per
Jacobian (0.964), stopping at a Jacobian's first lost step (0.962), the 24 nearest
neighbours rather than 12 (within 0.1 %), first trust half-width 0.001 rather than 0.01
(islands at 10,000: 0.839 against 0.861, 2 seeds). The give-up rules, as first written
(the rate of kept steps alone, after 20 (d + 1) evaluations), cost the protein 1.7 % at
10,000 evaluations (8 seeds) and the lighting space 10 % at 20,000; judged by the mean
of the 16 most crowded NN distances, the lighting space still lost 9 %; as above, it is
within the seed spread (798 against 808, 2 seeds), and so is the protein.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ._neighbors import REPLACED, distance_row

__all__ = ["Jacobians", "linear_moves", "maxmin_step"]


@njit(cache=True)
def maxmin_step(G, b, lo, hi):
    """The step ``Δ`` maximising ``min_j (b_j + G_j · Δ)`` subject to ``lo ≤ Δ ≤ hi``.

    Parameters
    ----------
    G : array (k, d)
        Gradients of the k distances with respect to the step.
    b : array (k,)
        The distances at ``Δ = 0``.
    lo, hi : arrays (d,)
        Bounds of the step, ``lo ≤ 0 ≤ hi``.

    Returns
    -------
    (Δ, t) : array (d,), float
        The step and the linear model's minimum distance after it (``t ≥ min b``).

    A dense tableau simplex with Bland's rule on the standard form ``Δ = p − q``,
    ``t = min b + s``: maximise ``s`` subject to ``s − G_j (p − q) ≤ b_j − min b``,
    ``p ≤ hi``, ``q ≤ −lo``, ``p, q, s ≥ 0``; the slack basis is feasible at zero, so one
    phase suffices. Returns ``Δ = 0`` if it has not converged after 50 (k + 2d) pivots.
    """
    k, d = G.shape
    m, nv = k + 2 * d, 2 * d + 1
    cols = nv + m + 1
    T = np.zeros((m + 1, cols))
    b0 = b.min()
    for j in range(k):
        for i in range(d):
            T[j, i] = -G[j, i]
            T[j, d + i] = G[j, i]
        T[j, 2 * d] = 1.0
        T[j, cols - 1] = b[j] - b0
    for i in range(d):
        T[k + i, i] = 1.0
        T[k + i, cols - 1] = hi[i]
        T[k + d + i, d + i] = 1.0
        T[k + d + i, cols - 1] = -lo[i]
    for r in range(m):
        T[r, nv + r] = 1.0
    T[m, 2 * d] = -1.0  # objective row: reduced costs of maximising s
    basis = np.empty(m, np.int64)
    for r in range(m):
        basis[r] = nv + r
    converged = False
    for _ in range(50 * m):
        e = -1
        for c in range(cols - 1):  # Bland: the first column that improves
            if T[m, c] < -1e-12:
                e = c
                break
        if e < 0:
            converged = True
            break
        leave, best = -1, np.inf
        for r in range(m):
            a = T[r, e]
            if a > 1e-12:
                q = T[r, cols - 1] / a
                if q < best - 1e-15 or (abs(q - best) <= 1e-15 and leave >= 0 and basis[r] < basis[leave]):
                    best, leave = q, r
        if leave < 0:  # unbounded: impossible with the box, kept as a guard
            break
        piv = T[leave, e]
        for c in range(cols):
            T[leave, c] /= piv
        for r in range(m + 1):
            if r != leave:
                f = T[r, e]
                if f != 0.0:
                    for c in range(cols):
                        T[r, c] -= f * T[leave, c]
        basis[leave] = e
    step = np.zeros(d)
    if not converged:
        return step, b0
    s = 0.0
    for r in range(m):
        v = basis[r]
        if v < d:
            step[v] += T[r, cols - 1]
        elif v < 2 * d:
            step[v - d] -= T[r, cols - 1]
        elif v == 2 * d:
            s = T[r, cols - 1]
    for i in range(d):  # round-off must not leave the box
        step[i] = min(max(step[i], lo[i]), hi[i])
    return step, b0 + s


#: forward-difference step (unit coordinates), first trust half-width, its ceiling
_H, _R0, _RMAX = 1e-3, 0.01, 0.3

#: evaluations per input dimension (plus one) before the moves may give up, and the share
#: of the evolution's rate of kept trials below which they do
_CHECK, _KEEP = 5, 0.5

#: a forward difference that moves the output by more than this share of the member's NN
#: distance is a jump, not a slope: that input is left out of the linear program
_JUMP = 0.1


def linear_moves(space, run, S, X, Y, pool, *, budget, rng, counts, rate, n_crowd, gain=None, stall=False,
                 probe=False, k=12, tries=4, jacobians=None):
    """Max-min moves on the linearised mapping until ``run`` has submitted ``budget``
    evaluations, or until they give up: after ``_CHECK (d + 1)`` evaluations or more, when
    they keep less than ``_KEEP`` (half) of ``rate`` steps per evaluation; with ``gain``,
    also when, over any span of 2 n evaluations, they raise the set's mean NN distance by
    less than ``gain`` per evaluation; with ``stall``, also when such a span does not raise
    its minimum NN distance at all. With ``probe``, they stop after the first test of the
    rate, passed or failed.

    ``S, X, Y`` (the set, its inputs and raw outputs) are updated in place, every valid
    output joins ``pool``; the member moved is one of the ``n_crowd`` most crowded. Returns
    ``(evaluations, steps kept, gave_up)``."""
    n, d = S.n, space.d
    real = np.array([dm.kind == "real" for dm in space.dimensions])
    if not real.any():  # nothing to differentiate: integers and choices only
        return 0, 0, True
    k = int(min(k, n - 1))
    radius = np.full(n, _R0)
    # inputs whose forward difference left a member's output exactly as it was (a spot's aim
    # on a point light): not differenced again for that member, nor its children, in this call
    dead = np.zeros((n, d), np.bool_)
    start, kept, idle = run.n_submitted, 0, 0
    n_real = int(real.sum())
    span, mark, level, low = 2 * n, start, S.mean_nn(), S.min_nn()
    jac = jacobians if jacobians is not None else Jacobians(n, S.Z.shape[1], d)
    while run.n_submitted + (n_real + 1) <= budget:
        used = run.n_submitted - start
        if used >= _CHECK * (d + 1) and kept < _KEEP * rate * used:
            return used, kept, True
        if (gain is not None or stall) and run.n_submitted - mark >= span:
            now, least = S.mean_nn(), S.min_nn()
            if gain is not None and now - level < gain * (run.n_submitted - mark) or stall and least <= low:
                return used, kept, True
            mark, level, low = run.n_submitted, now, least
        if probe and used >= _CHECK * (d + 1):
            return used, kept, False
        a = int(S.by_crowding()[rng.integers(0, n_crowd)])
        before = run.n_submitted
        if not dead[a][real].all():
            u0 = space.to_unit(X[a][None])[0]
            got = jac.get(a, X[a])
            if got is None:
                got = _difference(space, run, S, pool, a, u0, real, dead)
                jac.put(a, X[a], *got)
            J, free = got
            if free.any():
                kept += _steps(space, run, S, X, Y, pool, a, u0, J, free, radius, dead, counts, budget=budget, k=k,
                               tries=tries)
        if run.n_submitted == before:  # nothing mapped: no input moves it, or none its model trusts
            idle += 1
            if idle > 4 * n_crowd:  # every crowded member is stuck where it is
                return run.n_submitted - start, kept, True
            continue
        idle = 0
        run.record(S)
    return run.n_submitted - start, kept, False


def _steps(space, run, S, X, Y, pool, a, u0, J, free, radius, dead, counts, *, budget, k, tries):
    """Up to ``tries`` max-min steps of member ``a`` on the linear model ``J``; returns the
    number kept."""
    kept = 0
    l1 = S.kind == 1
    for _ in range(tries):
        if run.n_submitted >= budget:
            break
        near = np.argsort(S.D[a])[1:k + 1]  # the member itself is at distance 0
        diff = S.Z[a] - S.Z[near]
        if l1:
            b, g = np.abs(diff).sum(axis=1), np.sign(diff)
        else:
            b = np.sqrt((diff * diff).sum(axis=1))
            g = diff / np.maximum(b, 1e-300)[:, None]
        r = radius[a]
        lo = np.where(free, np.maximum(-r, -u0), 0.0)
        hi = np.where(free, np.minimum(r, 1.0 - u0), 0.0)
        step, _ = maxmin_step(np.ascontiguousarray(g @ J), b, lo, hi)
        if not step.any():  # the model sees no way up: mapping the member again tells nothing
            break
        u = np.clip(u0 + step, 0.0, 1.0)
        x = space.from_unit(u[None])
        V, ok = run.evaluate_batch(x)
        if not ok[0]:
            counts["invalid_trials"] += 1
            radius[a] = max(0.5 * r, 1e-6)
            continue
        z = run.transform(V)
        pool.add(z, x, V)
        action, slot = S.trial(z[0], a, nearest=True)
        if action == 0:
            radius[a] = max(0.5 * r, 1e-6)
            continue
        X[slot], Y[slot] = x[0], V[0]
        counts[REPLACED[action]] += 1
        radius[slot] = min(2.0 * r, _RMAX)
        dead[slot] = dead[a]  # a's step: the same inputs are idle there
        kept += 1
        if slot != a:  # the child took the worst member's place: ``a`` is unchanged
            break
        u0 = u
    return kept


class Jacobians:
    """Each slot's last forward-difference Jacobian and the inputs it frees, kept with the
    member's input: a crowded member revisited unmoved (its steps were lost, or it was
    not picked) reuses them instead of mapping its differences again (on the lighting
    space at 100,000 evaluations, a quarter of the differences were such repeats)."""

    def __init__(self, n, d_out, d):
        self.key = np.full((n, d), np.nan)
        self.J = np.zeros((n, d_out, d))
        self.free = np.zeros((n, d), np.bool_)

    def get(self, a, x):
        if np.array_equal(self.key[a], x):
            return self.J[a], self.free[a]
        return None

    def put(self, a, x, J, free):
        self.key[a], self.J[a], self.free[a] = x, J, free


def _difference(space, run, S, pool, a, u0, real, dead):
    """Forward differences of member ``a`` at unit input ``u0``: ``(J, free)``, ``free`` the
    inputs whose difference was valid and smooth (``dead`` marks those that left its output
    exactly as it was)."""
    live = ~dead[a][real]
    sgn = np.where(u0[real] + _H <= 1.0, _H, -_H)[live]
    at = np.flatnonzero(real)[live]
    P = np.repeat(u0[None], len(at), axis=0)
    P[np.arange(len(at)), at] += sgn
    XP = space.from_unit(P)
    J = np.zeros((S.Z.shape[1], space.d))
    free = np.zeros(space.d, np.bool_)
    V, ok = run.evaluate_batch(XP)
    if not ok.any():
        return J, free
    Zp = run.transform(V[ok])
    pool.add(Zp, XP[ok], V[ok])
    dZ = Zp - S.Z[a]
    moved = distance_row(np.ascontiguousarray(Zp, dtype=np.float64), S.Z[a], S.kind)
    dead[a, at[ok][moved == 0.0]] = True
    smooth = moved <= _JUMP * S.nn[a]
    cols = at[ok][smooth]
    J[:, cols] = (dZ[smooth] / sgn[ok][smooth][:, None]).T
    free[cols] = True
    return J, free
