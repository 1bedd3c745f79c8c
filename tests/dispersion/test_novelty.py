"""Novelty exploration (``dispersion/_novelty.py``): packing's first phase at large budgets."""
from __future__ import annotations

import numpy as np
import pytest

import designgallery as dg
from designgallery.dispersion import NeighborSet, farthest_point
from designgallery.dispersion._novelty import novelty_explore
from designgallery.dispersion._run import DispersionRun
from designgallery.evaluation import Evaluator
from designgallery.metrics import Metric

CUBE = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(3)])


def _sixth_power(X):
    """Onto the unit cube, but uniform inputs crowd its outputs into the corner at 0
    (P(y > 0.5) = 0.11 a coordinate)."""
    return np.asarray(X, float) ** 6


def _run(f, total):
    return DispersionRun(Evaluator(f), total=total, metric=Metric("euclidean"), scaling=None, reject=None,
                         progress=None)


def _spread(Y, n):
    return NeighborSet(Y[farthest_point(Y, n, 0)[0]], 0).min_nn()


@pytest.mark.parametrize("seed", range(4))
def test_novelty_search_reaches_outputs_that_as_many_uniform_samples_miss(seed):
    n, budget = 32, 3_000
    rng = np.random.default_rng(seed)
    run = _run(_sixth_power, budget)
    X, Y, Z, m = novelty_explore(CUBE, run, CUBE.sample(2 * n, rng), n, rng, evaluations=budget, chunk=256)
    assert run.n_evaluations == budget == len(X) and 2 * n <= m <= 4096
    assert np.allclose(_sixth_power(X), Y) and np.array_equal(Z, Y)  # no scaling, Euclidean: Z is Y
    U = CUBE.sample(budget, np.random.default_rng(100 + seed))
    # fig. 1 picks n farther apart from the novelty sample than from uniform samples (measured
    # 0.34-0.37 against 0.28-0.32 over 6 seeds; 32 points in the unit cube: at most about 0.5)
    assert _spread(Y, n) > 1.05 * _spread(_sixth_power(U), n)


def test_novelty_search_counts_invalid_rows_and_returns_only_valid_ones():
    def ball(X):
        Y = np.asarray(X, float).copy()
        Y[np.linalg.norm(Y - 0.5, axis=1) > 0.4] = np.nan  # 27 % of the cube valid
        return Y

    rng = np.random.default_rng(0)
    run = _run(ball, 2_000)
    X, Y, _, m = novelty_explore(CUBE, run, CUBE.sample(32, rng), 16, rng, evaluations=2_000, chunk=256)
    assert run.n_evaluations == 2_000 and run.n_invalid == 2_000 - len(X) > 0
    assert np.all(np.linalg.norm(X - 0.5, axis=1) <= 0.4) and np.allclose(ball(X), Y)
    # near the archive's valid members, far more inputs are valid than at random
    assert len(X) / 2_000 > 0.5


def test_packing_explores_by_novelty_only_at_large_budgets_and_spends_the_budget():
    big = dg.disperse(CUBE, _sixth_power, n=8, method="packing", trials=1_600, seed=0)   # 200 n trials
    small = dg.disperse(CUBE, _sixth_power, n=8, method="packing", trials=1_599, seed=0)
    off = dg.disperse(CUBE, _sixth_power, n=8, method="packing", trials=1_600, seed=0, novelty=0)
    assert "novelty_archive" in big.info and "novelty_archive" not in small.info | off.info
    assert big.info["explore_evaluations"] == round(0.3 * 1_608)  # the default share, 30 % of the budget
    for r, total in ((big, 1_608), (small, 1_607), (off, 1_608)):
        assert r.n_evaluations == total
        assert np.allclose(_sixth_power(r.inputs), r.outputs)
    with pytest.raises(ValueError, match="novelty"):
        dg.disperse(CUBE, _sixth_power, n=8, method="packing", trials=1_600, novelty=1.0)
