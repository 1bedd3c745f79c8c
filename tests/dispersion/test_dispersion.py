"""Dispersion: bookkeeping against brute force, the paper's rules, failures, determinism."""
from __future__ import annotations

import numpy as np
import pytest

import designgallery as dg
from designgallery.dispersion import NeighborSet, farthest_point
# the hybrid and packing methods' pool of evaluated points and novelty archive: internals
# whose bookkeeping disperse() never shows
from designgallery.dispersion._neighbors import Pool, novelty_add
from designgallery.dispersion._run import DispersionRun
from designgallery.evaluation import Evaluator
from designgallery.metrics import Metric, OutputScaling


def _distances(Z, kind):
    return Metric("euclidean" if kind == 0 else "manhattan").pairwise(Z)


def _brute_nn(Z, kind):
    D = _distances(Z, kind)
    np.fill_diagonal(D, np.inf)
    return D.min(axis=1)


@pytest.mark.parametrize("kind", [0, 1])
def test_incremental_bookkeeping_equals_brute_force(kind):
    rng = np.random.default_rng(kind)
    n, d = 40, 5
    # coarse grid values make exact ties and duplicates common
    Z = rng.integers(0, 4, size=(n, d)).astype(float)
    S = NeighborSet(Z, kind)
    for step in range(3000):
        k = int(rng.integers(n))
        v = rng.integers(0, 4, size=d).astype(float) if step % 2 else rng.normal(size=d)
        S.replace(k, v)
        if step % 100 == 99 or step > 2990:
            D = _distances(S.Z, kind)
            assert np.allclose(S.nn, _brute_nn(S.Z, kind), rtol=1e-12, atol=1e-12)
            assert np.allclose(S.sums, D.sum(axis=1), rtol=1e-9)
            assert np.allclose(S.D, D)
            # the stored index really is at the nearest distance
            assert np.allclose(S.D[np.arange(n), S.nn_idx], S.nn)
            assert np.all(S.nn_idx != np.arange(n))


def test_worst_index_and_is_better_follow_the_paper():
    # the pair (1, 0)-(1.5, 0) is closest; the tie breaks by mean distance: member 1's
    # distances sum to 1 + 0.5 + 3.0104, member 2's to 1.5 + 0.5 + 3.0104
    Z = np.array([[0.0, 0.0], [1.0, 0.0], [1.5, 0.0], [1.25, 3.0]])
    S = NeighborSet(Z, 0)
    assert S.worst_index() == 1
    k = 1
    assert S.is_better(S.distances_to([0.0, 1.5]), k)  # NN in O \ {O[k]}: (0, 0) at 1.5 > 0.5
    assert not S.is_better(S.distances_to([1.3, 0.0]), k)  # NN at 0.2 < 0.5
    # an exact tie in NN distance is broken by the mean distance to the same set
    assert S.is_better(S.distances_to([2.0, 0.0]), k)  # NN 0.5 (tie), mean (2 + .5 + 3.09)/3 larger
    assert not S.is_better(S.distances_to([1.0, 0.0]), k)  # itself: equal NN, equal mean


def test_trial_never_lowers_min_nn_brute_force_each_step():
    rng = np.random.default_rng(7)
    S = NeighborSet(rng.random((30, 3)), 1)
    prev = _brute_nn(S.Z, 1).min()
    accepted = 0
    for _ in range(2000):
        j = int(rng.integers(30))
        v = S.Z[j] + rng.normal(scale=0.05, size=3)
        action, slot = S.trial(v, j)
        accepted += action > 0
        cur = _brute_nn(S.Z, 1).min()
        assert cur >= prev - 1e-12
        prev = cur
    assert accepted > 20  # the test exercised replacements


def _is_better_brute(Z, v, k, kind):
    """The paper's is_better(v, O[k], O) from scratch: NN distances, then means, over O \\ {O[k]}."""
    rest = np.delete(Z, k, axis=0)
    r = _distances(np.vstack([v[None], rest]), kind)[0, 1:]
    Dk = _distances(Z, kind)[k]
    others = np.delete(Dk, k)
    return r.min() > others.min() or (r.min() == others.min() and r.sum() > others.sum())


def test_nearest_rule_replaces_the_childs_nearest_member_only_where_fig_4_keeps_nothing():
    # on a line: the pair 2-2.9 is closest (the worst member is 2, its sum the smaller); a
    # child of member 0 at 3.05 lands beside member 3: fig. 4 keeps nothing (it is 0.15 from
    # member 3 whichever of 2 or 0 it replaces), the nearest rule moves member 3 there,
    # which lifts the minimum NN distance from 0.9 to 1
    Z = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.9, 0.0], [10.0, 0.0]])
    v = np.array([3.05, 0.0])
    for kind in (0, 1):
        plain, near = NeighborSet(Z, kind), NeighborSet(Z, kind)
        assert plain.worst_index() == 2
        assert not _is_better_brute(Z, v, 2, kind) and not _is_better_brute(Z, v, 0, kind)
        assert _is_better_brute(Z, v, 3, kind)
        assert plain.trial(v, 0) == (0, -1)
        assert np.array_equal(plain.Z, Z)
        assert near.trial(v, 0, nearest=True) == (3, 3)
        assert np.array_equal(near.Z[3], v) and np.array_equal(np.delete(near.Z, 3, 0), np.delete(Z, 3, 0))
        assert _brute_nn(near.Z, kind).min() == pytest.approx(1.0)
        # a child on the crowded side of member 3 would not be better there: nothing changes
        w = np.array([2.7, 0.0])
        again = NeighborSet(Z, kind)
        assert not _is_better_brute(Z, w, 3, kind)
        assert again.trial(w, 0, nearest=True) == (0, -1)
        assert np.array_equal(again.Z, Z)


@pytest.mark.parametrize("kind", [0, 1])
def test_nearest_rule_follows_brute_force_and_never_lowers_min_nn(kind):
    # large steps in the unit square (mirrored at its edges): children often land beside a
    # member other than their parent, the case the third rule is for
    rng = np.random.default_rng(11 + kind)
    n, d = 60, 2
    S = NeighborSet(rng.random((n, d)), kind)
    prev = _brute_nn(S.Z, kind).min()
    actions = np.zeros(4, int)
    for _ in range(3000):
        j = int(rng.integers(n))
        v = 1.0 - np.abs(1.0 - np.abs(S.Z[j] + rng.normal(scale=0.2, size=d)))  # mirrored, no exact ties
        Z0 = S.Z.copy()
        k = int(np.lexsort((_distances(Z0, kind).sum(axis=1), _brute_nn(Z0, kind)))[0])
        m = int(np.argmin(_distances(np.vstack([v[None], Z0]), kind)[0, 1:]))
        want = (1, k) if _is_better_brute(Z0, v, k, kind) else (2, j) if j != k and _is_better_brute(
            Z0, v, j, kind) else (3, m) if m not in (k, j) and _is_better_brute(Z0, v, m, kind) else (0, -1)
        got = S.trial(v, j, nearest=True)
        assert got == want
        actions[got[0]] += 1
        cur = _brute_nn(S.Z, kind).min()
        assert cur >= prev - 1e-12
        prev = cur
    assert actions[3] > 20 and actions[2] > 5 and actions[1] > 0  # every rule was exercised


def test_farthest_point_matches_a_brute_force_greedy():
    rng = np.random.default_rng(3)
    Z = rng.random((300, 4))
    chosen, _ = farthest_point(Z, 25, 0, first=0)
    D = Metric("euclidean").pairwise(Z)
    ref = [0]
    for _ in range(24):
        score = D[:, ref].min(axis=1)
        score[ref] = -1
        ref.append(int(np.argmax(score)))
    assert chosen.tolist() == ref


def test_pool_tracks_nearest_member_like_brute_force():
    rng = np.random.default_rng(5)
    S = NeighborSet(rng.random((20, 3)), 0)
    pool = Pool(500, 3, 2, 0)
    pool.add(rng.random((300, 3)), rng.random((300, 2)), rng.random((300, 3)), S)
    for _ in range(200):
        k = int(rng.integers(20))
        S.replace(k, rng.random(3))
        pool.member_replaced(S, k)
    D = Metric("euclidean").pairwise(pool.P[:pool.m], S.Z)
    assert np.allclose(pool.pnn[:pool.m], D.min(axis=1))
    k = 4
    p, s = pool.best_without(S, k)
    Dk = np.delete(D, k, axis=1).min(axis=1)
    assert s == pytest.approx(Dk.max()) and Dk[p] == pytest.approx(s)


@pytest.mark.parametrize("kind", [0, 1])
@pytest.mark.parametrize("d", [3, 12, 40, 100])
def test_pool_nearest_member_is_the_scans_choice_exactly(kind, d):
    # the vectorised sums over the members' transpose (up to 64 values) must pick what a
    # scan with the package's own distance picks: the same member (first of equals) and
    # the same distance bit for bit, also where members repeat and pool points coincide
    from designgallery.dispersion._neighbors import _dist
    rng = np.random.default_rng(d + 7 * kind)
    members = rng.random((64, d))
    members[10] = members[3]  # equal members: the first wins
    pts = np.vstack([rng.random((400, d)), members[[3, 5, 63]], members[5] + 1e-12])
    S = NeighborSet(members, kind)
    pool = Pool(1000, d, 1, kind)
    pool.add(pts[:200], np.zeros((200, 1)), pts[:200], S)
    pool.add(pts[200:], np.zeros((len(pts) - 200, 1)), pts[200:], S)
    first = (pool.pnn[:pool.m].copy(), pool.pidx[:pool.m].copy())
    pool.recompute(S)
    for pnn, pidx in (first, (pool.pnn[:pool.m], pool.pidx[:pool.m])):
        for p in range(pool.m):
            scan = [_dist(pool.P[p], members[i], kind) for i in range(len(members))]
            j = int(np.argmin(scan))  # the first of equals
            assert pidx[p] == j and pnn[p] == scan[j]


# --------------------------------------------------------------------------------------
# disperse()
# --------------------------------------------------------------------------------------
SPACE = dg.Space([dg.Real("a", 0.0, 1.0), dg.Real("b", 0.0, 1.0)])


def curve(X):
    X = np.asarray(X, float)
    return np.column_stack([np.sin(3 * X[:, 0]) * X[:, 1], X[:, 0] ** 2, X[:, 1]])


def test_selection_picks_the_expected_points():
    space = dg.Space([dg.Real("x", 0.0, 20.0)])
    L = np.array([[0.0], [1.0], [2.0], [10.0], [5.0], [9.5]])
    ident = lambda X: np.asarray(X, float)  # noqa: E731
    res = dg.disperse(space, ident, n=3, method="selection", candidates=L)
    # first candidate (fig. 1), then the farthest from it (10), then the farthest from both (5)
    assert res.inputs[:, 0].tolist() == [0.0, 10.0, 5.0]
    # a reject predicate drops candidates before selection
    res = dg.disperse(space, ident, n=3, method="selection", candidates=L, reject=lambda Y: Y[:, 0] < 0.5)
    assert res.inputs[:, 0].tolist() == [1.0, 10.0, 5.0]
    assert res.n_rejected == 1 and res.n_evaluations == 6


@pytest.mark.parametrize("method,kw", [("evolution", {"trials": 600}), ("evolution", {"trials": 600, "batch": 7}),
                                       ("hybrid", {"trials": 600}), ("hybrid", {"trials": 600, "batch": 8})])
def test_min_nn_never_decreases(method, kw):
    res = dg.disperse(SPACE, curve, n=24, method=method, seed=1, **kw)
    tr = res.trace
    assert len(tr["min_nn"]) >= 3 and tr["evaluations"] == sorted(tr["evaluations"])
    start = 1 if method == "hybrid" else 0  # hybrid's first point is its explore sample's selection
    assert np.all(np.diff(tr["min_nn"][start:]) >= -1e-12)
    assert tr["min_nn"][-1] == pytest.approx(res.min_nn)  # trace agrees with a brute-force recomputation
    assert tr["mean_nn"][-1] == pytest.approx(res.mean_nn)
    assert tr["evaluations"][-1] == res.n_evaluations == 624
    assert np.allclose(curve(res.inputs), res.outputs)  # inputs and outputs stay paired


def test_evolution_beats_random_and_uses_the_budget():
    rnd = dg.disperse(SPACE, curve, n=24, method="random", seed=2)
    evo = dg.disperse(SPACE, curve, n=24, method="evolution", trials=800, seed=2)
    assert rnd.n_evaluations == 24 and evo.n_evaluations == 824
    assert evo.min_nn > 2 * rnd.min_nn
    # evolution starts from the same n random inputs the random method returns
    assert evo.trace["min_nn"][0] == pytest.approx(rnd.min_nn)


@pytest.mark.parametrize("method,kw", [("evolution", {"trials": 300}), ("selection", {"samples": 300}),
                                       ("hybrid", {"trials": 300, "batch": 4}), ("random", {})])
def test_same_seed_same_result(method, kw):
    a = dg.disperse(SPACE, curve, n=16, method=method, seed=3, **kw)
    b = dg.disperse(SPACE, curve, n=16, method=method, seed=3, **kw)
    c = dg.disperse(SPACE, curve, n=16, method=method, seed=4, **kw)
    assert np.array_equal(a.inputs, b.inputs) and np.array_equal(a.outputs, b.outputs)
    assert a.trace == b.trace
    assert not np.array_equal(a.inputs, c.inputs)


class Recorder:
    """A mapping that is invalid for a > 0.6, either by NaN rows or by raising; it records
    every distinct bad input it was asked about."""

    def __init__(self, mode, cut=0.6):
        self.mode, self.bad, self.cut = mode, set(), cut

    def __call__(self, X):
        X = np.asarray(X, float)
        bad = X[:, 0] > self.cut
        self.bad |= {tuple(x) for x in X[bad]}
        if self.mode == "raise" and bad.any():
            raise RuntimeError("simulation blew up")
        Y = curve(X)
        Y[bad] = np.nan
        return Y


@pytest.mark.parametrize("mode", ["nan", "raise"])
@pytest.mark.parametrize("method,kw", [("evolution", {"trials": 400}), ("selection", {"samples": 400}),
                                       ("hybrid", {"trials": 400})])
def test_invalid_outputs_never_enter_and_are_counted(mode, method, kw):
    f = Recorder(mode)
    res = dg.disperse(SPACE, f, n=16, method=method, seed=5, **kw)
    assert np.all(res.inputs[:, 0] <= 0.6)
    assert np.all(np.isfinite(res.outputs))
    assert res.n_invalid == len(f.bad) > 0
    assert res.first_error is not None
    if mode == "raise":
        assert "blew up" in res.first_error


def test_a_raising_mapping_inside_an_evaluator_never_enters():
    # a plain Evaluator invalidates a whole raising batch; disperse still keeps only valid rows
    f = Recorder("raise", cut=0.9)
    res = dg.disperse(SPACE, Evaluator(f), n=16, method="evolution", trials=300, seed=8)
    assert np.all(res.inputs[:, 0] <= 0.9) and np.all(np.isfinite(res.outputs))
    assert res.n_invalid >= len(f.bad) > 0 and "blew up" in res.first_error


def test_an_evaluator_is_used_as_is_and_counts_every_row():
    ev = Evaluator(curve)
    res = dg.disperse(SPACE, ev, n=10, method="evolution", trials=50, batch=5)
    assert ev.n_evaluations == res.n_evaluations == 60


def test_always_failing_mapping_is_one_clear_error():
    def boom(X):
        raise ValueError("no licence")
    with pytest.raises(ValueError, match="no licence"):
        dg.disperse(SPACE, boom, n=4, method="evolution", trials=5)


def _raise_when_far(X):
    if np.any(X[:, 0] > 0.3):
        raise RuntimeError("out of range")
    return curve(X)


@pytest.mark.parametrize("method,kw", [
    ("evolution", {"trials": 40}), ("selection", {"samples": 64}), ("hybrid", {"trials": 40}),
    ("random", {}), ("packing", {"trials": 40}),
])
def test_a_first_batch_that_fails_entirely_is_counted_and_the_run_goes_on(method, kw):
    # seed 4: every one of the first 4 random inputs has a > 0.3, so the evaluator sees no
    # output (and no output width) in the first batch
    assert (SPACE.sample(4, np.random.default_rng(4))[:, 0] > 0.3).all()
    res = dg.disperse(SPACE, _raise_when_far, n=4, method=method, seed=4, **kw)
    assert res.outputs.shape == (4, 3) and np.all(res.inputs[:, 0] <= 0.3)
    assert res.n_invalid > 0 and res.first_error.startswith("RuntimeError: out of range")


def test_scaling_is_fitted_on_the_initial_random_sample_and_used_for_distances():
    f = lambda X: np.column_stack([1000 * X[:, 0], np.exp(10 * X[:, 1])])  # noqa: E731
    res = dg.disperse(SPACE, f, n=12, method="evolution", trials=100, seed=6, scale={"log": [1]})
    X0 = SPACE.sample(12, np.random.default_rng(6))  # the initial random sample, reproduced
    ref = OutputScaling(log=[1]).fit(f(X0))
    assert np.allclose(res.scaling.center, ref.center) and np.allclose(res.scaling.spread, ref.spread)
    assert np.allclose(res.scaled_outputs, res.scaling.transform(res.outputs))
    # the same dispersion as on a mapping that applies the fitted scaling itself
    pre = dg.disperse(SPACE, lambda X: ref.transform(f(X)), n=12, method="evolution", trials=100, seed=6)
    assert np.array_equal(pre.inputs, res.inputs)
    # a fitted scaling is used as is, not refitted
    again = dg.disperse(SPACE, f, n=12, method="evolution", trials=100, seed=7, scale=ref.to_dict())
    assert np.array_equal(again.scaling.center, ref.center)


def test_unscaled_outputs_are_measured_as_returned():
    res = dg.disperse(SPACE, curve, n=8, method="selection", samples=100, metric="manhattan")
    assert res.scaling is None and np.array_equal(res.scaled_outputs, res.outputs)
    D = np.abs(res.outputs[:, None] - res.outputs[None]).sum(-1)
    np.fill_diagonal(D, np.inf)
    assert res.min_nn == pytest.approx(D.min())


def test_progress_callable_reaches_the_total():
    seen = []
    dg.disperse(SPACE, curve, n=8, method="evolution", trials=40, batch=4, progress=lambda d, t: seen.append((d, t)))
    assert seen[-1] == (48, 48) and [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_paper_schedule_is_available():
    res = dg.disperse(SPACE, curve, n=8, method="evolution", trials=40, schedule="paper", sigma0=0.2)
    assert res.info["schedule"] == "paper" and res.info["final_sigma"] == pytest.approx(0.2 / 40)


@pytest.mark.parametrize("kwargs,match", [
    ({"method": "annealing"}, "unknown dispersion method"),
    ({"n": 1}, "n must be"),
    ({"trials": -3}, "trials must be"),
    ({"batch": 0}, "batch must be"),
    ({"metric": "cosine"}, "unknown metric"),
    ({"method": "selection", "samples": 3}, "at least n"),
    ({"candidates": np.zeros((20, 2))}, "for method=.selection. only"),
])
def test_bad_arguments_raise_clear_errors(kwargs, match):
    kw = {"n": 8, **kwargs}
    with pytest.raises(ValueError, match=match):
        dg.disperse(SPACE, curve, **kw)


def test_unknown_option_names_the_allowed_ones():
    with pytest.raises(TypeError, match="allowed: edges, schedule, sigma0"):
        dg.disperse(SPACE, curve, n=8, method="evolution", trials=5, sigma_zero=0.1)
    with pytest.raises(TypeError, match="allowed: adapt_steps, crowded, explore, late, linear, novelty, polish, pool_bytes, race, shrink, sigma, top_up$"):
        dg.disperse(SPACE, curve, n=8, trials=5, sigma_zero=0.1)  # the default method's own


def test_blobs_system_with_eq1_metric():
    system = dg.system("blobs")
    res = dg.disperse(system.space, system.map, n=12, method="hybrid", trials=300, batch=8,
                      metric=system.metric, scale=system.scale)
    assert res.outputs.shape == (12, 860) and res.min_nn > 0
    rnd = dg.disperse(system.space, system.map, n=12, method="random", metric=system.metric)
    assert res.min_nn > rnd.min_nn


def test_progress_bar_goes_to_stderr(capsys):
    dg.disperse(SPACE, curve, n=8, method="hybrid", trials=40, batch=4, progress=True)
    cap = capsys.readouterr()
    assert cap.out == "" and "48/48" in cap.err


@pytest.mark.parametrize("kind, d, thr", [(1, 3, 0.35), (1, 40, 13.0), (0, 3, 0.3), (0, 40, 2.5)])
def test_novelty_archive_insertion_matches_a_direct_rule(kind, d, thr):
    # d = 40: archive rows' sums stop early once past the k-th nearest (16 coordinates a step);
    # the first case fills the archive's 60 rows, the others stop short of it
    rng = np.random.default_rng(9)
    Z = rng.random((200, d))
    A = np.empty((60, d))
    acc = np.zeros(200, np.bool_)
    m = novelty_add(A, 0, Z, 4, thr, kind, acc)
    ref = []
    for z in Z:  # the rule written out: mean distance to the 4 nearest archive rows
        if len(ref) >= 60:
            continue
        diff = np.array(ref) - z if ref else None
        dist = (np.abs(diff).sum(1) if kind == 1 else np.sqrt((diff ** 2).sum(1))) if ref else np.array([np.inf])
        if np.sort(dist)[:4].mean() > thr:
            ref.append(z)
    assert 10 < m == len(ref) <= 60 and np.allclose(A[:m], ref) and acc.sum() == m


def test_hybrid_options_are_checked():
    with pytest.raises(ValueError, match="sources must map"):
        dg.disperse(SPACE, curve, n=8, method="hybrid", trials=40, sources={"novelty": 1.0})
    res = dg.disperse(SPACE, curve, n=8, method="hybrid", trials=80, sources=None, sampler="sobol")
    assert res.n_evaluations == 88 and set(res.info["source_tries"]) == {"crowded", "uniform", "random", "novel"}


def _ball(X):
    """Valid only within 0.4 of the cube's centre (12.6 % of the 4-D cube): NaN elsewhere."""
    X = np.asarray(X, float)
    Y = X.copy()
    Y[np.linalg.norm(X - 0.5, axis=1) > 0.4] = np.nan
    return Y


@pytest.mark.parametrize("near", [None, 0.1])
def test_exploration_tops_up_to_n_valid_rows_and_counts_every_evaluation(near):
    space = dg.Space([dg.Real(f"x{i}", 0, 1) for i in range(4)])
    calls = []

    def f(X):
        calls.append(len(X))
        return _ball(X)

    run = DispersionRun(Evaluator(f), total=10_000, metric=Metric("euclidean"), scaling=None, reject=None,
                      progress=None)
    rng = np.random.default_rng(0)
    X, Y = run.explore(space, space.sample(64, rng), 48, rng, chunk=64, near=near)
    assert len(X) >= 48 and np.all(np.isfinite(Y))
    assert np.all(np.linalg.norm(X - 0.5, axis=1) <= 0.4)
    assert np.array_equal(Y, X)  # each valid row with its own output
    assert run.n_evaluations == sum(calls)


def test_topping_up_near_valid_inputs_costs_fewer_evaluations_where_invalid_inputs_form_regions():
    space = dg.Space([dg.Real(f"x{i}", 0, 1) for i in range(4)])
    cost = {}
    for near in (None, 0.1):
        run = DispersionRun(Evaluator(_ball), total=10_000, metric=Metric("euclidean"), scaling=None, reject=None,
                      progress=None)
        rng = np.random.default_rng(1)
        run.explore(space, space.sample(64, rng), 48, rng, chunk=64, near=near)
        cost[near] = run.n_evaluations
    # random inputs: about 48 / 0.126 = 380; of those near valid ones most stay inside the ball
    assert cost[0.1] < 0.5 * cost[None]


def test_packing_rejects_a_top_up_step_outside_0_1():
    with pytest.raises(ValueError, match="top_up"):
        dg.disperse(SPACE, curve, n=8, method="packing", trials=50, top_up=1.5)


def test_packing_picks_crowded_parents_less_often_from_64_entries_on():
    # the default measured best at the paper's scale (n = 256 and 64) is one trial in four;
    # with 8 entries (the cube's corners) one in two did better, and a value given is kept
    share = {n: dg.disperse(SPACE, curve, n=n, method="packing", trials=200, seed=0).info["crowded"]
             for n in (8, 63, 64)}
    assert share == {8: 0.5, 63: 0.5, 64: 0.25}
    kept = dg.disperse(SPACE, curve, n=64, method="packing", trials=200, seed=0, crowded=0.4)
    assert kept.info["crowded"] == 0.4
