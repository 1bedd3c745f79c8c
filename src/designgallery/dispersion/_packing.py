"""``packing``: explore, select, evolve with steps of every scale, repack from the pool, polish.

Not in the paper: fig. 1 and fig. 4 (Marks et al. 1997) put together, with the changes
that measured best at the paper's scale (n = 256 and 584 entries, 2,000 to 100,000
evaluations; ``benchmarks/dispersion_scale.py``, table and history in docs/dispersion.md).

1. **Explore.** Map ``explore`` of the budget at uniform random inputs (default 10 %, at
   least n): the exploration sample. When fewer than n of them are valid, it is topped up
   by perturbing valid ones (relative step ``top_up``, 0.1; None: random inputs, as fig.
   4 does): where the invalid inputs form regions, a neighbour of a valid input is far
   likelier valid than a random one (the islands at 2,000 evaluations, 78 % invalid:
   exploring took 556-616 evaluations instead of 1,190-1,260, 3 seeds, and the spread
   rose 7.5 %, 4 seeds; a step of 0.05 or 0.2 gained 4.4 % and 4.8 %).

   When the budget holds 200 n trials or more (at n = 256: 51,200), ``novelty`` (0.3) of
   it explores by novelty search instead (:mod:`._novelty`: 2 n uniform inputs start an
   archive, then perturbations of archive members, each kept in the archive when far from
   its 10 nearest there). Uniform samples and the evolving set both stop reaching new
   outputs long before 100,000 evaluations, while an archive keeps spreading to the edges
   of what the mapping can produce. Measured at 100,000 evaluations (seed 0, ``packing``'s
   min NN): the pendulum 1.699 → 1.858, the particles 1.178 → 1.336. Chosen there: steps
   log-uniform in [0.03, 0.3] (a step of 0.1: 1.799 and 1.315; 0.2 and 0.3: 1.812 and
   1.834 on the pendulum; [0.05, 0.5] and [0.01, 0.5] 1.841 and 1.801 on its seed 1,
   where [0.03, 0.3] gave 1.820), a threshold of 2 × the uniform inputs' mean NN distance
   (1.5: 1.776, 3: 1.739, with the step 0.1), 10 nearest (3: 1.785). The share was half
   the budget at first (on the pendulum then, 0.3: 1.733, 0.65: 1.787, 0.7: 1.777); with
   the third rule of step 3 and the rounds of step 5 it is 0.3 (100,000 evaluations, seeds
   0-1, half → 0.3: the lighting space 45.66 → 45.83, the pendulum 1.842 → 1.880, the
   protein 0.847 → 0.863, the particles 1.344 → 1.335, the islands 1.005 → 0.995, blobs
   567.9 → 568.2, the helix 0.0778 either way; 0.2 lost 4 % on the particles and 0.6 % on
   the pendulum, and gave the lighting space 45.45). At 20,000 evaluations the same
   exploration on 30 % of the budget lost 3 % on the pendulum (1.576 → 1.528), hence the
   gate.
2. **Select.** The initial set is fig. 1's greedy farthest-point choice of n among the
   exploration sample, instead of fig. 4's n random inputs.
3. **Evolve.** Fig. 4's loop on the rest of the budget: perturb a member, map, replace the
   worst member if ``is_better``, else the parent if ``is_better``. Departures:

   - *a third rule*: else the member nearest to the child, if ``is_better``
     (:func:`._neighbors.trial` with ``nearest``). In a set packed tight, a child of a
     large step mostly lands beside some member other than its parent, where fig. 4 keeps
     nothing; taking that member's place moves it in one trial. It admits the child only
     when the child's NN distance beats the evicted member's, as the other two rules do.
     Measured at 20,000 evaluations (n = 256, seeds 0-1, ``packing``'s min NN with the
     benchmark's scaling, with the rule against without): the pendulum 1.555 → 1.598, the
     islands 0.906 → 0.921, the protein 0.554 → 0.587, the particles 1.079 → 1.120, blobs
     475 → 488, the lighting space 42.54 → 42.99, the helix 0.0756 either way; at 2,000
     within ±0.7 % (the final repack decides most there); the lighting space at 100,000
     (seed 0) 44.19 → 45.13;

   - *steps of every scale*: each perturbation's relative step (unit coordinates) is drawn
     log-uniformly within one of 8 equal bins of log σ between a floor and 0.3, the bin in
     proportion to its success rate so far (accepted over tried, Laplace-smoothed, each
     bin at least a quarter of its uniform share). The floor is fig. 4's own step,
     ``0.25 n / (n + i)`` at trial i, until it reaches 0.01. Fig. 4's one shrinking step
     stops trying the large moves (the worst member jumping into a hole) once it has
     shrunk; here they go on while the small ones polish;
   - *clipped at the bounds*: a step pushed past a bound stops on it
     (:meth:`~designgallery.Space.perturb`'s ``edges="clip"``), since the best spread sets
     put members on the bounds and a mirrored step never lands exactly there;
   - *crowded parents, each with its own step*: after ``late`` (a quarter) of the budget,
     each parent is, with probability ``crowded`` (0.25; 0.5 below 64 entries), one of the
     n/16 members with the smallest NN distance (ties: smaller mean distance), since only
     moving those raises the minimum. Such a trial uses the member's own step (first the step that made it), doubled
     for the child when the child is kept and × 0.84 for the member when it is not (about
     a 1/5 success rate at equilibrium): a trust region per crowded member, which finds the
     small relaxing moves a chain of members needs (the helix) without shrinking the other
     trials' steps;
   - *a race against fig. 4's step*, when the loop has at least 10 × ``race`` n trials
     (``race`` = 2: from about 5,000 trials at n = 256): its first ``race`` n trials run as
     above, the next ``race`` n run fig. 4's step and random parents on a copy of
     the initial set; if the copy's mean NN distance is then more than 1.1 × the set's, the
     copy goes on with that step and those parents for the rest of the budget, else the
     set goes on (both sides keep the third rule). Some
     mappings reward only a slow climb (the lighting system's continuous space: its spread
     grows tenfold from 2,000 to 20,000 evaluations under fig. 4, and any step above fig.
     4's, even 4 × it, halves it); the race finds them, and costs the others ``race`` n
     trials.

4. **Repack.** Every valid evaluated output joins a pool (up to ``pool_bytes``). At the
   end, members of the closest pair are swapped for the pool points farthest from the
   other members while that raises the minimum NN distance; fig. 1 is also run afresh on
   the whole pool and polished the same way; and the pool is *re-selected*: the largest
   spacing up to 1.3 × the set's at which the pool holds n points pairwise that far apart,
   by greedy independent sets of its neighbour graph (:mod:`._reselect`; outputs of up to
   32 values, and a graph of at most 50 edges a pool point, or a random part of the pool
   when the pool is a chain; else, in runs of fewer than 20 n trials of step 3, those too
   short for step 5, the pool's latest rows with the set, in a graph of at most 25 edges
   a pool point). The best of the three sets is kept. Re-selection moves every
   member at once, which single-point moves cannot: n points along a curve get evenly
   spaced (the helix, min NN ÷ the best peer's: 1.010 → 1.115 at 2,000 evaluations, 1.087
   → 1.207 at 20,000, 0.975 → 1.142 at 100,000), and at 2,000 evaluations, where the set
   is not yet packed tight, it added 2-6 % on the islands, the protein and the particles
   with no cap on the graph. Under the cap, the latest rows keep most of that (min NN ÷
   the best peer's, ``benchmarks/dispersion_scale.py``, 2 seeds): at 2,000 evaluations
   the pendulum 1.137 → 1.167, the particles 1.184 → 1.238, the protein 1.152 → 1.172.
   At 20,000 and more on outputs that fill many dimensions the latest rows found nothing
   better (the benchmark's cases and scaling: the islands −1.4 % and −0.3 %, the protein
   −0.6 % and 0, the particles +0.5 % and +0.6 %, at 2-4 × the time outside the mapping),
   hence only in short runs; there the estimate of the graph's size skips it in a few ms.

5. **Linear moves** (batch 1, from 20 n trials of step 3 on: at n = 256, 20,000 evaluations
   and more, not 2,000 or 5,000). The last ``linear`` (a quarter) of the budget: the set is
   repacked as in step 4, then its crowded members make max-min moves on the linearised
   mapping (:mod:`._linear`: a forward-difference Jacobian of the inputs that move the
   output smoothly, then the step that a linear program finds best against the member's 12
   nearest neighbours, in a trust box). Where
   the mapping is smooth at the scale of the members' spacing, this beats random
   perturbation by far: min NN ÷ the best peer's, the islands 1.074 → 1.131 at 20,000
   evaluations and 1.076 → 1.108 at 100,000, the helix 1.207 → 1.257 and 1.142 → 1.204
   (2 seeds each), blobs 1.395 → 1.553 and 1.420 → 1.648. Where it is not (the
   pendulum, the particles, the protein, the lighting space), the moves are outdone by the
   last 2 n trials of step 3, in kept steps or in the gain of mean NN per evaluation, and
   give up after 90-650 evaluations: step 3 goes on, and step 4 repacks at the end. A
   probe of ``5 (d + 1)`` evaluations comes before the repack, so that the usual give-up
   costs nothing else. Half the budget rather than a quarter gave the islands 0.901
   rather than 0.897 at 20,000 (2 seeds) and 0.983 rather than 0.978 at 100,000 (1 seed),
   within the seed spread; moving before the repack rather than after it, the helix lost
   2.4 % (the repack's even spacing is what the moves should polish).

   In runs of 200 n trials or more, the moves and step 3 take turns: the moves also give
   up when a span of 2 n evaluations leaves the set's minimum NN distance where it was,
   and a round that kept steps at least as often per evaluation as step 3 did before it
   earns another, after step 3 has run for half that round's evaluations (at least 2 n)
   and measured the rates to beat afresh. The moves raise the mean NN distance but cannot
   move a member to a hole elsewhere, which fig. 4's first rule does: in the lighting
   space at 100,000 evaluations the minimum stood still through the last 7,000 evaluations
   of the moves and then rose 1.7 % within 50 trials of step 3. Measured at 100,000
   (seed 0, half the budget explored by novelty, one round → rounds): the lighting space
   45.13 → 45.55, blobs 551.9 → 569.9, the islands 0.997 → 1.002, the helix and the
   protein unchanged (the protein's moves keep steps less often than step 3, so it gets
   one round). Dropped: step 3 for a whole round's evaluations between rounds (the
   lighting space 45.38) or a quarter (45.60 and 45.49 on seeds 0-1, against 45.55 and
   45.78), each member's trust half-width kept from round to round (44.96 and 45.28),
   rounds without the test of the rate (the protein −2.3 %), and rounds in runs of 20,000
   evaluations (the lighting space −0.2 %, blobs −0.4 %, 2 seeds).

Every rule only admits a point whose NN distance beats that of the member it evicts, and
the repacked set is kept only when better, so the minimum NN distance never decreases
after step 2 (within each of the race's two sets).

How the defaults were chosen (n = 256, min NN ÷ the best peer's, mean of 2 seeds unless
said, each against the alternatives in the same run; seed-to-seed spread about ±3 %):

- own steps for crowded parents: helix 1.079 rather than 1.056 at 20,000, islands and
  pendulum within 1 %;
- ``crowded`` 0.25 rather than 0.5 (2 seeds at 2,000 and 20,000, seed 0 at 100,000, all
  seven cases; ``packing``'s own min NN): 16 of 21 higher, by 1.1 % on average, the lowest
  0.995 (the pendulum and the helix at 100,000), the highest 1.055 (the lighting space at
  2,000); on the protein at 10,000 over 8 seeds 0.443 rather than 0.437. 0.1 did as well
  on the protein (0.447) and lost 2 % and 0.8 % on the islands and the pendulum at 20,000;
  0 (no crowded parents) came within 2 % of 0.25 either way on the islands, the helix,
  blobs and the pendulum at 2,000 and 20,000 and on the protein (0.445), not measured
  further. At n = 64 and 2,000 evaluations (3 seeds) 0.985-1.046, 1.008 on average; at n = 8 on
  the cube's corners (1,000 evaluations, 5 seeds) 0.820 of the optimum rather than 0.855,
  hence 0.5 below 64 entries;
- ``late`` 0.25 rather than 0.5 (with own steps): helix 1.099 rather than 1.079 at 20,000
  and 1.010 rather than 0.965 at 2,000, protein +1.6 % and blobs −1.5 % at 2,000, islands
  and pendulum within 1 %;
- the race at 20,000: lighting 0.730 rather than 0.43 (fig. 4 went on for one seed of the
  two: 0.84); it costs the pendulum about 2 %. A race of 4 n trials went fig. 4's way on
  both lighting seeds (0.88) and cost the pendulum and the islands another 1-1.5 %.
  Shorter races, at 2,000 evaluations (10 % of the loop, 174 trials a side), did not tell
  the lighting space apart (fig. 4 ahead by 1-20 %) and cost blobs 3 %, so none runs there;
  fig. 4 leads the islands and the pendulum early by 1-5 % and then loses
  (islands 1.041 rather than 1.067 at 20,000 when it went on), hence the margin of 1.1;
- not adopted, within noise or worse: a floor of 0.0005 rather than 0.01 (helix +0.2 %,
  islands −0.6 % at 100,000, 1 seed); bins weighted by the NN gain of their accepted trials
  or by the rise of the lowest eighth of NN distances (lighting at 2,000: 0.69-0.76
  against 0.70, none better elsewhere); a self-adapted step for every parent (lighting
  0.73-0.83 at 2,000, noisy); fig. 4's step as a ninth bin (lighting 0.75-0.80); a Sobol
  exploration sample (helix +1 %); fixed bins of log σ rather than bins between the
  floor and the ceiling (within noise).

Earlier measurements (fig. 4's schedule alone, the 1/5 rule, floors, ceilings, exploring
half the budget, the Riesz-energy move) are in docs/dispersion.md.

Batches (``batch`` > 1) are proposed from the set as it stands and applied in order, as in
:mod:`._evolution`; a child whose parent was replaced meanwhile is tested against the worst
member and its own nearest member only; the race and the crowded members' own steps are
for ``batch = 1`` only, which runs one compiled trial per mapping call (:mod:`._steps`).
"""
from __future__ import annotations

from collections import deque

import numpy as np

from ._steps import RowTrials
from ._evolution import apply_batch, in_flight_batches, ramped, step_sizes
from ._neighbors import REPLACED, NeighborSet, Pool, farthest_point, restart_from_pool, swap_refine
from ._reselect import reselect
from ._linear import Jacobians, linear_moves
from ._novelty import novelty_explore

__all__ = ["packing"]


class _Pool:
    """Append-only store of every valid evaluated point, up to ``cap`` rows."""

    def __init__(self, cap):
        self.cap, self.m = int(cap), 0
        self.parts = []

    def add(self, Z, X, Y):
        k = min(len(Z), self.cap - self.m)
        if k > 0:
            self.parts.append((np.array(Z[:k]), np.array(X[:k]), np.array(Y[:k])))
            self.m += k

    def arrays(self):
        return (np.vstack([p[i] for p in self.parts]) for i in range(3))


class _Steps:
    """Relative step sizes, log-uniform on ``[low, hi]`` in ``bins`` equal bins of log σ.

    ``low`` follows fig. 4's schedule, ``σ₀ n / (n + i)`` at trial i, down to ``lo``: early
    trials make only large moves, later ones every scale. With ``adapt`` each bin is drawn
    in proportion to its success rate so far (accepted over tried, Laplace-smoothed, at
    least a quarter of the uniform share)."""

    def __init__(self, lo, hi, rng, *, n, sigma0=0.25, bins=8, adapt=True):
        self.lo, self.hi, self.n, self.sigma0 = np.log(lo), np.log(hi), n, sigma0
        self.bins = bins
        self.rng = rng
        self.adapt = adapt
        self.tries = np.zeros(bins)
        self.wins = np.zeros(bins)

    def draw(self, b, i):
        """``(bins, σ)`` for ``b`` trials from trial index ``i`` on."""
        k = self.bins
        if self.adapt:
            p = (self.wins + 1) / (self.tries + 2)
            p = np.maximum(p / p.sum(), 0.25 / k)
            p /= p.sum()
        else:
            p = np.full(k, 1.0 / k)
        bins = self.rng.choice(k, size=b, p=p)
        low = self.lo if self.sigma0 <= 0 else min(max(np.log(self.sigma0 * self.n / (self.n + i)), self.lo), self.hi)
        t = (bins + self.rng.random(b)) / k
        return bins, np.exp(low + t * (self.hi - low))

    def tell(self, bins, success):
        np.add.at(self.tries, bins, 1)
        np.add.at(self.wins, bins, success)


def _explore_size(n, budget, explore):
    share = 0.1 if explore is None else explore
    if not 0 < share <= 1:
        raise ValueError(f"explore must be in (0, 1], got {explore}")
    return int(min(budget, max(n, round(share * budget))))


def packing(space, run, *, n: int, budget: int, batch: int, rng, explore: float | None = None,
            sigma=(0.01, 0.3), crowded: float | None = None, late: float = 0.25, polish: bool = True,
            pool_bytes: float = 2.5e8, inflight: int | None = None, adapt_steps: bool = True, shrink: bool = True,
            race: float = 2.0, top_up: float | None = 0.1, linear: float = 0.25, novelty: float = 0.3):
    """Run ``packing`` with ``budget`` evaluations in all; returns ``(inputs, outputs, info)``."""
    lo, hi = (float(s) for s in sigma)
    if not race >= 0:
        raise ValueError(f"race must be >= 0 (trials per member), got {race!r}")
    if not 0 <= linear < 1:
        raise ValueError(f"linear must be a share of the budget in [0, 1), got {linear!r}")
    if top_up is not None and not 0 < top_up <= 1:
        raise ValueError(f"top_up must be a relative step in (0, 1] or None, got {top_up!r}")
    if not 0 < lo <= hi:
        raise ValueError(f"sigma must be (low, high) with 0 < low <= high, got {sigma!r}")
    if crowded is None:  # the default: measured at n = 256 and 64 (0.25) and on 8 corners (0.5)
        crowded = 0.25 if n >= _CROWDED_FROM else 0.5
    if not 0 <= crowded <= 1 or not 0 <= late <= 1:
        raise ValueError(f"crowded and late must lie in [0, 1], got {crowded!r}, {late!r}")
    if not 0 <= novelty < 1:
        raise ValueError(f"novelty must be a share of the budget in [0, 1), got {novelty!r}")
    chunk = max(int(batch), 256)
    extra = {}
    if novelty and budget - n >= _NOVELTY_FROM * n:  # step 1 as a novelty search (it fits the scaling)
        X1, Y1, Z1, extra["novelty_archive"] = novelty_explore(
            space, run, space.sample(2 * n, rng), n, rng, evaluations=int(max(2 * n, round(novelty * budget))),
            chunk=chunk, inflight=inflight, near=top_up, batch=max(32, int(batch)))
        n_explore = run.n_submitted
    else:
        n_explore = _explore_size(n, budget, explore)
        X0 = space.sample(n_explore, rng)
        X1, Y1 = run.explore(space, X0, n, rng, chunk=chunk, inflight=inflight, near=top_up)  # valid rows, ≥ n
        run.fit_scaling(Y1)
        Z1 = run.transform(Y1)
    chosen, _ = farthest_point(Z1, n, run.metric.code, first=0)
    X, Y = X1[chosen].copy(), Y1[chosen].copy()
    S = NeighborSet(Z1[chosen], run.metric.code)
    run.record(S, force=True)
    d_out = Z1.shape[1]
    pool = _Pool(max(4 * n, min(budget + 1, pool_bytes / (8 * (2 * d_out + space.d + 2)))))
    pool.add(Z1, X1, Y1)
    counts = {**dict.fromkeys(REPLACED.values(), 0), "invalid_trials": 0}
    n_crowd = int(min(n, max(2, n // 16)))
    late_at = n_explore + late * (budget - n_explore)
    steps = _Steps(lo, hi, rng, n=n, sigma0=0.25 if shrink else 0.0, adapt=adapt_steps)
    depth = in_flight_batches(inflight, batch)

    def parents(b, S):
        J = rng.integers(0, n, size=b)
        pick = np.zeros(b, np.bool_)
        if crowded and run.n_submitted >= late_at:
            pick = rng.random(b) < crowded
            if pick.any():
                J[pick] = S.by_crowding()[rng.integers(0, n_crowd, size=int(pick.sum()))]
        return J, pick

    if batch == 1 and depth == 1:
        r = int(race * n)
        i0, r = 0, (r if budget - n_explore >= 10 * r else 0)
        msig = np.full(n, np.nan)  # a member's own step, for crowded parents
        if r > 0:
            S, X, Y, steps, parents, i0, msig = _race(space, run, S, X, Y, pool, r, rng=rng, parents=parents,
                                                      steps=steps, counts=counts)
        loop = dict(rng=rng, parents=parents, steps=steps, counts=counts, msig=msig)
        start = run.n_submitted - i0  # where the loop's trial index is 0
        tail = int(linear * budget) if budget - n_explore >= _LINEAR_FROM * n else 0
        if tail > 0:
            S, X, Y, polish = _evolve_then_move(space, run, S, X, Y, pool, budget=budget, tail=tail, start=start,
                                                polish=polish, loop=loop, n_crowd=n_crowd,
                                                rounds=budget - n >= _ROUNDS_FROM * n)
        _one_by_one(space, run, S, X, Y, pool, budget=budget, i0=run.n_submitted - start, **loop)
    else:
        version = np.zeros(n, np.int64)
        pending = deque()
        while run.n_submitted < budget or pending:
            while run.n_submitted < budget and len(pending) < depth and (
                    not pending or ramped(len(pending) + 1, batch, run.n_submitted - n_explore)):
                b = int(min(batch, budget - run.n_submitted))
                J, _ = parents(b, S)
                bins, sig = steps.draw(b, run.n_submitted - n_explore)
                U = space.perturb(X[J], sig, rng, edges="clip")
                pending.append((J, version[J].copy(), bins, U, run.submit(U)))
            J, seen, bins, U, ticket = pending.popleft()
            V, ok = run.collect(ticket)
            Z = run.transform(V)
            steps.tell(bins, apply_batch(S, X, Y, version, J, seen, U, V, ok, Z, counts, nearest=True))
            if ok.any():
                pool.add(Z[ok], U[ok], V[ok])
            run.record(S)
    if polish:
        # after the linear moves' repack, re-selection again found nothing (the helix at
        # 100,000 evaluations, seeds 0 and 1: the same sets, at 86 rather than 115 µs an
        # evaluation outside the mapping): swaps and fig. 1 afresh only
        S, X, Y, info = _repack(S, X, Y, pool, n, space.d, run.metric.code, rng,
                                reselection="swaps_final" not in counts,
                                recent=budget - n_explore < _LINEAR_FROM * n)
        _add_repack(counts, info)
    run.record(S, force=True)
    info = dict(counts, explore_evaluations=n_explore, pool=pool.m, sigma=[lo, hi], crowded=crowded, **extra)
    if depth > 1:
        info["inflight"] = depth * batch
    return X, Y, info


#: the linear moves run when the loop has at least this many trials per member
_LINEAR_FROM = 20
#: step 1 is a novelty search when the budget has at least this many trials per member
_NOVELTY_FROM = 200
#: the linear moves and the evolution alternate (step 5) when the budget has at least this
#: many trials per member
_ROUNDS_FROM = 200
#: from this many entries on, ``crowded`` defaults to 0.25 (below it, 0.5)
_CROWDED_FROM = 64


def _evolve_then_move(space, run, S, X, Y, pool, *, budget, tail, start, polish, loop, n_crowd, rounds=False):
    """Step 3 up to the last ``tail`` evaluations, then step 5 (:func:`._linear.linear_moves`)
    on the repacked set until the budget is spent or the moves give up; with ``rounds``, the
    two alternate after such a give-up (see step 5). Returns ``(S, X, Y, polish)``: whether
    step 4 must still repack at the end (not when the moves ran to the end: they polished a
    repacked set and only raised it since)."""
    n, counts = S.n, loop["counts"]
    rate, gain = _evolve_measured(space, run, S, X, Y, pool, stop=budget - tail, start=start, loop=loop)
    moves = dict(budget=budget, rng=loop["rng"], counts=counts, rate=rate, gain=gain, n_crowd=n_crowd, stall=rounds,
                 jacobians=Jacobians(n, S.Z.shape[1], space.d))
    # a probe first, so that on a mapping that is not smooth the moves cost nothing else
    used, kept, gave_up = linear_moves(space, run, S, X, Y, pool, probe=True, **moves)
    done = 0
    if not gave_up and run.n_submitted < budget:
        if polish:  # the moves polish the repacked set (re-selection's even spacing: the helix)
            S, X, Y, info = _repack(S, X, Y, pool, n, space.d, run.metric.code, loop["rng"])
            _add_repack(counts, info)
            loop["msig"] = np.full(n, np.nan)  # the slots hold other members now
        while True:
            last = linear_moves(space, run, S, X, Y, pool, **moves)
            used, kept, gave_up, done = used + last[0], kept + last[1], last[2], done + 1
            # a round that kept steps at least as often as the evolution did earns another,
            # after the evolution has moved the members the moves could not
            if not (rounds and gave_up and last[1] >= moves["rate"] * last[0] and run.n_submitted < budget):
                break
            stop = min(budget, run.n_submitted + max(2 * n, last[0] // 2))
            moves["rate"], moves["gain"] = _evolve_measured(space, run, S, X, Y, pool, stop=stop, start=start,
                                                            loop=loop)
            if run.n_submitted >= budget:
                break
    counts["linear"] = {"evaluations": used, "kept": kept, "gave_up": gave_up, "rounds": done,
                        "rate_to_beat": rate, "gain_to_beat": gain}
    return S, X, Y, polish and gave_up


def _evolve_measured(space, run, S, X, Y, pool, *, stop, start, loop):
    """Step 3 until ``run`` has submitted ``stop`` evaluations; returns the rate of kept trials
    and the gain of mean NN distance per evaluation over its last 2 n trials (the figures
    the linear moves must beat)."""
    counts = loop["counts"]
    _one_by_one(space, run, S, X, Y, pool, budget=stop - 2 * S.n, i0=run.n_submitted - start, **loop)
    before, t0, level = _accepted(counts), run.n_submitted, S.mean_nn()
    _one_by_one(space, run, S, X, Y, pool, budget=stop, i0=run.n_submitted - start, **loop)
    done = max(run.n_submitted - t0, 1)
    return (_accepted(counts) - before) / done, (S.mean_nn() - level) / done


def _accepted(counts):
    return sum(counts[key] for key in REPLACED.values())


#: how much larger fig. 4's mean NN distance must be after the race for it to go on
_RACE_MARGIN = 1.1


class _Fig4Steps:
    """Fig. 4's one shrinking step (:func:`._evolution.step_sizes`, hyperbolic) as
    :class:`_Steps` draws. Trial indices here start at 0 (fig. 4's at 1): one trial ahead,
    a relative difference in σ under 1/n."""

    def __init__(self, n, sigma0=0.25):
        self.n, self.sigma0 = n, sigma0

    def draw(self, b, i):
        sigma = step_sizes(i + np.arange(b), n=self.n, sigma0=self.sigma0, schedule="hyperbolic")
        return np.zeros(b, np.int64), sigma

    def tell(self, bins, success):
        pass


def _race(space, run, S, X, Y, pool, r, *, rng, parents, steps, counts):
    """Step 3's first ``2 r`` trials: ``r`` with steps of every scale on the set, ``r`` with fig.
    4's step and parents on a copy; the one whose mean NN distance is larger goes on.
    Returns ``(S, X, Y, steps, parents, trials done, own steps)`` of the winner (its
    trials done: ``r``; its crowded members' own steps, NaN where none yet)."""
    S2, X2, Y2 = NeighborSet(S.Z, S.kind), X.copy(), Y.copy()
    fig4 = _Fig4Steps(S.n)

    def uniform(b, S):
        return rng.integers(0, S.n, size=b), np.zeros(b, np.bool_)

    m1, m2 = np.full(S.n, np.nan), np.full(S.n, np.nan)
    _one_by_one(space, run, S, X, Y, pool, budget=run.n_submitted + r, rng=rng, parents=parents, steps=steps,
                counts=counts, msig=m1)
    _one_by_one(space, run, S2, X2, Y2, pool, budget=run.n_submitted + r, rng=rng, parents=uniform, steps=fig4,
                counts=counts, msig=m2)
    won = S2.mean_nn() > _RACE_MARGIN * S.mean_nn()
    counts["race_mean_nn"] = [S.mean_nn(), S2.mean_nn()]
    counts["race_won"] = "fig. 4" if won else "every scale"
    if won:
        return S2, X2, Y2, fig4, uniform, r, m2
    return S, X, Y, steps, parents, r, m1


#: a crowded member's own step: × _GROW for a child kept, × _SHRINK when not (a 1/5 rule)
_GROW, _SHRINK = 2.0, 0.84


def _one_by_one(space, run, S, X, Y, pool, *, budget, rng, parents, steps, counts, msig, i0=0, block=256):
    """Step 3 at batch 1: one compiled trial per mapping call, random numbers drawn per block."""
    d = space.d
    d_out = S.Z.shape[1]
    rows = RowTrials(space, run, d_out, clip=True, nearest=True)
    start = run.n_submitted
    bufZ, bufX, bufY = np.empty((block, d_out)), np.empty((block, d)), np.empty((block, Y.shape[1]))
    while run.n_submitted + rows.pending < budget:
        m = int(min(block, budget - run.n_submitted - rows.pending))
        J, crowd = parents(m, S)
        bins, sig = steps.draw(m, i0 + run.n_submitted + rows.pending - start)
        won = np.zeros(m)
        noise, flip, pick = rng.standard_normal((m, d)), rng.random((m, d)), rng.random((m, d))
        got = 0
        for t in range(m):
            j = int(J[t])
            c = crowd[t]
            if c and msig[j] == msig[j]:
                sig[t] = msig[j]
            action, slot, u, y = rows.step(S, X[j], sig[t], noise[t], flip[t], pick[t], j)
            if action > 0:
                msig[slot] = min(sig[t] * _GROW, 0.5) if c else sig[t]
            elif c:
                msig[j] = max(sig[t] * _SHRINK, 1e-5)
            if action < 0:
                counts["invalid_trials"] += 1
            else:
                if action:
                    won[t] = 1
                    X[slot], Y[slot] = u, y
                    counts[REPLACED[action]] += 1
                bufZ[got], bufX[got], bufY[got] = rows.z, u, y
                got += 1
            rows.record(S)
        rows.flush()
        steps.tell(bins[~crowd], won[~crowd])
        pool.add(bufZ[:got], bufX[:got], bufY[:got])


def _add_repack(counts, info):
    """Count a repack's swaps, and whether any repack adopted fig. 1 afresh or re-selection."""
    counts["swaps_final"] = counts.get("swaps_final", 0) + info["swaps_final"]
    for key in ("repacked", "reselected"):
        counts[key] = bool(counts.get(key, False) or info[key])


def _repack(S, X, Y, store, n, d_in, kind, rng, reselection=True, recent=False):
    """Step 4: swaps from the pool, fig. 1 afresh on the pool, and (with ``reselection``)
    re-selection by independent sets (:func:`._reselect.reselect`; with ``recent``, on the
    pool's latest rows when the whole pool's graph is too large); the best set."""
    P, PX, PY = store.arrays()
    pool = Pool(len(P) + 1, P.shape[1], d_in, kind)
    pool.add(P, PX, PY, S)
    info = {"swaps_final": swap_refine(S, pool, X, Y, 4 * n)}
    S, X, Y, info["repacked"] = restart_from_pool(S, pool, X, Y, n, keep_pool=False)
    got = None
    if reselection:
        got = reselect(P, n, S.min_nn(), kind, rng, max_edges=min(_EDGES_PER_POINT * len(P), _MAX_EDGES),
                       chain_edges=min(2 * _EDGES_PER_POINT * len(P), _MAX_EDGES),
                       recent=min(_RECENT_PER_POINT * len(P), _MAX_EDGES) if recent else 0.0,
                       members=S.Z if recent else None)
        if got is not None and got[0].max() >= len(P):  # it kept some of the set's own members
            P, PX, PY = np.vstack([P, S.Z]), np.vstack([PX, X]), np.vstack([PY, Y])
    info["reselected"] = False
    if got is not None:  # (swaps from the pool after it measured no gain: a chain has no hole)
        S2 = NeighborSet(P[got[0]], kind)
        if (S2.min_nn(), S2.mean_nn()) > (S.min_nn(), S.mean_nn()):
            S, X, Y, info["reselected"] = S2, PX[got[0]].copy(), PY[got[0]].copy(), True
    return S, X, Y, info


#: re-selection's graph: at most this many edges per pool point (twice as many for a chain;
#: about 0.3 µs an edge in all), and in all (about 32 bytes an edge at the peak: 160 MB)
_EDGES_PER_POINT, _MAX_EDGES = 50, 5e6
#: re-selection's graph on the latest rows of a pool that is neither small nor a chain, in
#: runs too short for the linear moves: at most this many edges per pool point (about 0.4
#: µs an edge in all; 50 gained within the seed spread at 2,000 evaluations, at twice the
#: time)
_RECENT_PER_POINT = 25
