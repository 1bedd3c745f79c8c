"""Max-min moves on a linearised mapping (``dispersion/_linear.py``): the compiled linear
program against scipy's, and the moves against brute-force checks of what they do."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial.distance import pdist

import designgallery as dg
from designgallery.dispersion import NeighborSet, farthest_point
from designgallery.dispersion._linear import Jacobians, linear_moves, maxmin_step
from designgallery.dispersion._packing import _Pool
from designgallery.dispersion._run import DispersionRun
from designgallery.evaluation import Evaluator
from designgallery.metrics import Metric


def _scipy_maxmin(G, b, lo, hi):
    """max t s.t. t <= b_j + G_j·Δ, lo <= Δ <= hi, by HiGHS."""
    k, d = G.shape
    c = np.zeros(d + 1)
    c[-1] = -1.0
    A = np.hstack([-G, np.ones((k, 1))])
    res = linprog(c, A_ub=A, b_ub=b, bounds=list(zip(lo, hi)) + [(None, None)], method="highs")
    assert res.status == 0
    return -res.fun


@pytest.mark.parametrize("seed", range(40))
def test_maxmin_step_reaches_the_optimum_scipy_finds(seed):
    rng = np.random.default_rng(seed)
    k, d = int(rng.integers(1, 16)), int(rng.integers(1, 13))
    G = rng.normal(size=(k, d)) * rng.choice([0.1, 1.0, 10.0])
    b = rng.random(k) * rng.choice([1e-3, 1.0, 100.0])
    if seed % 4 == 0:
        b[: max(1, k // 2)] = b.min()  # ties at the minimum: a degenerate start
    r = rng.choice([1e-4, 0.01, 0.3])
    lo = -r * rng.random(d)
    hi = r * rng.random(d)
    lo[rng.random(d) < 0.2] = 0.0  # a coordinate on a bound of the cube
    step, t = maxmin_step(G, b, lo, hi)
    assert np.all(step >= lo) and np.all(step <= hi)
    want = _scipy_maxmin(G, b, lo, hi)
    assert t == pytest.approx(want, rel=1e-7, abs=1e-10)
    assert np.min(b + G @ step) == pytest.approx(want, rel=1e-6, abs=1e-9)  # the step achieves it


def test_maxmin_step_stays_put_where_no_direction_helps():
    G = np.array([[1.0, 0.0], [-1.0, 0.0]])  # moving along x brings one neighbour nearer
    step, t = maxmin_step(G, np.array([2.0, 2.0]), np.full(2, -0.1), np.full(2, 0.1))
    assert t == pytest.approx(2.0)
    assert step[0] == pytest.approx(0.0, abs=1e-12)


def _run(f, total):
    return DispersionRun(Evaluator(f), total=total, metric=Metric("euclidean"), scaling=None, reject=None,
                         progress=None)


def _identity(X):
    return np.asarray(X, float).copy()


def test_linear_moves_spread_a_set_under_a_smooth_mapping_and_keep_it_consistent():
    space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(3)])
    rng = np.random.default_rng(0)
    X = 0.3 + 0.4 * rng.random((16, 3))  # crowded in the middle of the cube
    run = _run(_identity, 10_000)
    run.fit_scaling(X)
    Y = X.copy()
    S = NeighborSet(run.transform(Y), 0)
    pool = _Pool(10_000)
    start = S.min_nn()
    counts = {"replaced_worst": 0, "replaced_parent": 0, "replaced_nearest": 0, "invalid_trials": 0}
    used, kept, gave_up = linear_moves(space, run, S, X, Y, pool, budget=800, rng=rng, counts=counts, rate=0.0,
                                       n_crowd=2)
    assert not gave_up and kept > 0
    assert used == run.n_evaluations <= 800
    assert S.min_nn() > 1.5 * start
    assert np.allclose(Y, _identity(X)) and np.allclose(S.Z, run.transform(Y))  # members stay paired
    assert S.min_nn() == pytest.approx(pdist(S.Z).min())
    assert np.all((X >= 0) & (X <= 1))
    assert kept == counts["replaced_worst"] + counts["replaced_parent"] + counts["replaced_nearest"]


def test_linear_moves_give_up_after_a_span_of_2n_evaluations_that_gains_too_little():
    space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(3)])
    rng = np.random.default_rng(2)
    X = 0.3 + 0.4 * rng.random((16, 3))
    run = _run(_identity, 10_000)
    Y = X.copy()
    S = NeighborSet(run.transform(Y), 0)
    counts = {"replaced_worst": 0, "replaced_parent": 0, "replaced_nearest": 0, "invalid_trials": 0}
    used, kept, gave_up = linear_moves(space, run, S, X, Y, _Pool(10_000), budget=5_000, rng=rng, counts=counts,
                                       rate=0.0, gain=np.inf, n_crowd=2)
    assert gave_up and kept > 0
    assert 2 * 16 <= used <= 2 * 16 + 3 + 4  # checked before each Jacobian


def _plateau(X):
    """Flat below 0.2 in every input: two members there share one output that no move changes."""
    return np.clip(np.asarray(X, float), 0.2, 1.0)


def _rippled_plateau(X):
    """``_plateau`` with a ripple of 1e-9 that is 0 on multiples of 0.05: two members there
    share one output, and every forward difference moves it, by a jump (the output moves
    further than their NN distance, 0)."""
    X = np.asarray(X, float)
    return _plateau(X) + 1e-9 * np.mod(np.round(X * 1e6), 5e4) / 5e4


def _on_plateau(f, n_crowd=2, **kw):
    """Linear moves of the ``n_crowd`` most crowded of 16 members, two of them on the plateau
    of ``f`` (sharing one output), for up to 2,000 evaluations: ``(S, used, kept, gave_up)``."""
    space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(3)])
    rng = np.random.default_rng(3)
    X = np.vstack([[0.05, 0.1, 0.1], [0.1, 0.05, 0.1], 0.3 + 0.6 * rng.random((14, 3))])
    run = _run(f, 10_000)
    Y = f(X)
    S = NeighborSet(run.transform(Y), 0)
    assert S.min_nn() == 0.0  # the two plateau members: the most crowded, and stuck
    counts = {"replaced_worst": 0, "replaced_parent": 0, "replaced_nearest": 0, "invalid_trials": 0}
    return (S, *linear_moves(space, run, S, X, Y, _Pool(10_000), budget=2_000, rng=rng, counts=counts, rate=0.0,
                             n_crowd=n_crowd, **kw))


def test_linear_moves_with_stall_give_up_after_a_span_that_leaves_the_minimum_where_it_was():
    """Two of the four crowded members are stuck on the plateau; the other two keep mapping
    steps, and the minimum moves only when one of their children takes a plateau slot.
    Nothing else makes the moves give up (the rate to beat is 0, no gain is asked for), and
    the stall rule draws no random numbers, so both runs follow one path until it fires."""
    S, used, kept, gave_up = _on_plateau(_plateau, n_crowd=4)
    assert not gave_up and used > 2_000 - 3 - 4
    S, stalled, kept, gave_up = _on_plateau(_plateau, n_crowd=4, stall=True)
    assert gave_up and 2 * 16 <= stalled < used


@pytest.mark.parametrize("f", [_plateau, _rippled_plateau])
def test_members_that_no_input_moves_cost_one_forward_difference_each_then_the_moves_give_up(f):
    """On the plateau every difference is zero; on the rippled one every difference is a
    jump. Either way nothing is left to step, and a member's Jacobian is not mapped again."""
    S, used, kept, gave_up = _on_plateau(f)
    assert gave_up and kept == 0 and S.min_nn() == 0.0
    assert used == 2 * 3  # each differenced once in its 3 inputs, and no step mapped


class _Batches:
    """The identity on x0 and x1, blind to x2, recording the size of every mapping call."""

    def __init__(self):
        self.sizes = []

    def __call__(self, X):
        self.sizes.append(len(X))
        X = np.asarray(X, float)
        return X[:, :2].copy()


def test_an_input_that_never_changes_the_output_is_differenced_once_per_member():
    space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(3)])
    rng = np.random.default_rng(5)
    X = 0.3 + 0.4 * rng.random((16, 3))
    f = _Batches()
    run = _run(f, 10_000)
    Y = f(X)
    f.sizes.clear()
    S = NeighborSet(run.transform(Y), 0)
    counts = {"replaced_worst": 0, "replaced_parent": 0, "replaced_nearest": 0, "invalid_trials": 0}
    linear_moves(space, run, S, X, Y, _Pool(10_000), budget=600, rng=rng, counts=counts, rate=0.0, n_crowd=4)
    # steps are one row a call; a Jacobian is 3 rows the first time a member is differenced,
    # then 2 (a child that takes another member's slot carries its parent's mask there)
    assert set(f.sizes) <= {1, 2, 3}
    assert f.sizes.count(2) > 4 * f.sizes.count(3) > 0


def _smooth3(X):
    X = np.asarray(X, float)
    return np.c_[np.sin(3 * X[:, 0]) + X[:, 1] ** 2, X[:, 1] * X[:, 2], np.cos(2 * X[:, 2]) + X[:, 0]]


def test_packing_alternates_the_linear_moves_with_the_evolution_only_in_long_runs():
    """Whether a round earns another depends on the run; over ten seeds, most long runs
    alternate and no short one does."""
    space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(3)])
    n = 8
    alternated = 0
    for seed in range(10):
        long = dg.disperse(space, _smooth3, n=n, method="packing", trials=200 * n, seed=seed)
        short = dg.disperse(space, _smooth3, n=n, method="packing", trials=200 * n - 1, seed=seed)
        alternated += long.info["linear"]["rounds"] >= 2  # gave up, the evolution ran, the moves came back
        assert short.info["linear"]["rounds"] <= 1
        for r, trials in ((long, 200 * n), (short, 200 * n - 1)):
            assert r.n_evaluations == n + trials
            assert np.allclose(_smooth3(r.inputs), r.outputs)
    assert alternated >= 5


def _knife(X):
    """The identity in x0 and x1 on the plane x2 = 0.5 only; off it every output falls into
    a small patch at the centre, as a light leaving a slit goes dark."""
    X = np.asarray(X, float)
    on = np.abs(X[:, 2] - 0.5) < 1e-9
    Z = np.c_[X[:, :2], np.zeros(len(X))]
    Z[~on, :2] = 0.5 + 0.01 * (X[~on, :2] - 0.5)
    return Z


def test_linear_moves_leave_out_an_input_whose_forward_difference_jumps():
    """A forward difference across a jump predicts a huge gain that no step realises; left
    out, the moves spread the members along the inputs that are smooth."""
    space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(3)])
    rng = np.random.default_rng(4)
    X = np.c_[0.3 + 0.4 * rng.random((16, 2)), np.full(16, 0.5)]  # all on the plane, crowded
    run = _run(_knife, 10_000)
    Y = _knife(X)
    S = NeighborSet(run.transform(Y), 0)
    start = S.min_nn()
    counts = {"replaced_worst": 0, "replaced_parent": 0, "replaced_nearest": 0, "invalid_trials": 0}
    used, kept, gave_up = linear_moves(space, run, S, X, Y, _Pool(10_000), budget=800, rng=rng, counts=counts,
                                       rate=0.0, n_crowd=2)
    assert not gave_up and kept > 0
    assert np.all(X[:, 2] == 0.5)  # no member left the plane
    assert S.min_nn() > 1.5 * start


def _rough(X):
    """The identity plus a deterministic roughness of ±0.004 that changes with every input
    bit: smooth to a forward difference (it moves the output far less than the members'
    spacing), yet its slopes are noise, so a step the linear model promises is a gamble."""
    X = np.asarray(X, float)
    h = np.sin(X @ np.array([12.9898e3, 78.233e3, 37.719e3])[:, None] * np.array([1.0, 1.7, 2.3]))
    return X + 0.004 * (2 * np.mod(h * 43758.5453, 1.0) - 1)


def _spread_on_rough(seed):
    space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(3)])
    rng = np.random.default_rng(seed)
    P = rng.random((2_000, 3))
    X = P[farthest_point(_rough(P), 16, 0)[0]]  # spread already: a random output rarely beats one
    return space, rng, X


def test_linear_moves_give_up_where_the_mapping_is_not_smooth():
    space, rng, X = _spread_on_rough(1)
    run = _run(_rough, 10_000)
    Y = _rough(X)
    S = NeighborSet(run.transform(Y), 0)
    counts = {"replaced_worst": 0, "replaced_parent": 0, "replaced_nearest": 0, "invalid_trials": 0}
    used, kept, gave_up = linear_moves(space, run, S, X, Y, _Pool(10_000), budget=5_000, rng=rng, counts=counts,
                                       rate=0.5, n_crowd=2)
    assert gave_up
    # checked before each Jacobian: the first check after 5 (d + 1) evaluations gives up
    assert 5 * 4 <= used <= 5 * 4 + 3 + 4
    assert kept < 0.5 * 0.5 * used  # half the rate


class _Calls:
    """A mapping's calls, row by row, around ``f``."""

    def __init__(self, f):
        self.f, self.calls = f, []

    def __call__(self, X):
        self.calls.append(np.array(X, float))
        return self.f(X)


def test_a_member_revisited_unmoved_reuses_its_jacobian_across_calls_of_the_moves():
    """On the rough mapping most steps are lost, so the crowded members are picked again
    where they stand; with one :class:`Jacobians` for both calls, no point is differenced
    twice (every multi-row call is a forward difference, and each has its own rows)."""
    space, rng, X = _spread_on_rough(2)
    f = _Calls(_rough)
    run = _run(f, 10_000)
    Y = _rough(X)
    S = NeighborSet(run.transform(Y), 0)
    counts = {"replaced_worst": 0, "replaced_parent": 0, "replaced_nearest": 0, "invalid_trials": 0}
    jac = Jacobians(16, 3, 3)
    lost = 0
    for budget in (300, 600):
        used, kept, _ = linear_moves(space, run, S, X, Y, _Pool(10_000), budget=budget, rng=rng, counts=counts,
                                     rate=0.0, n_crowd=2, jacobians=jac)
        lost += used - kept
    differences = [c.tobytes() for c in f.calls if len(c) > 1]
    steps = sum(len(c) == 1 for c in f.calls)
    assert steps > 2 * len(differences) > 0 and lost > steps // 2  # revisits happened, and were stepped from
    assert len(set(differences)) == len(differences)


def test_packing_with_linear_moves_uses_the_whole_budget_and_counts_invalid_rows():
    space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(4)])

    def ball(X):
        Y = np.asarray(X, float).copy()
        Y[np.linalg.norm(Y - 0.5, axis=1) > 0.45] = np.nan
        return Y

    r = dg.disperse(space, ball, n=16, method="packing", trials=1_500, seed=0)
    assert r.n_evaluations == 1_516
    assert r.info["linear"]["evaluations"] > 0
    assert np.all(np.linalg.norm(r.inputs - 0.5, axis=1) <= 0.45)
    assert np.allclose(ball(r.inputs), r.outputs)


def test_packing_rejects_a_linear_share_outside_0_1():
    space = dg.Space([dg.Real("a", 0.0, 1.0)])
    with pytest.raises(ValueError, match="linear"):
        dg.disperse(space, _identity, n=4, method="packing", trials=50, linear=1.0)


def test_packing_on_choices_alone_skips_the_linear_moves_and_still_spends_the_budget():
    space = dg.Space([dg.Choice("a", [0.0, 1.0, 2.0, 3.0]), dg.Integer("b", 0, 9)])
    r = dg.disperse(space, _identity, n=8, method="packing", trials=992, seed=0)
    assert r.n_evaluations == 1_000
    assert r.info["linear"]["evaluations"] == 0 and r.info["linear"]["gave_up"]
    assert np.allclose(_identity(r.inputs), r.outputs)
