"""Every dispersion method against spreads whose optimum is known, and the default method
against fig. 4 on the benchmark's cases (correctness at a small budget, not timing)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import designgallery as dg
from designgallery.dispersion import DEFAULT_METHOD

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from _dispersion_cases import InvalidIslands, ThinHelix  # noqa: E402

SQUARE = dg.Space([dg.Real("a", 0, 1), dg.Real("b", 0, 1)])
CUBE = dg.Space([dg.Real(f"x{i}", 0, 1) for i in range(3)])
ANGLE = dg.Space([dg.Real("t", 0, 2 * np.pi)])


def identity(X):
    return np.asarray(X, float)


def circle(X):
    return np.column_stack([np.cos(X[:, 0]), np.sin(X[:, 0])])


# (space, mapping, n, the largest possible minimum NN distance)
OPTIMA = {
    "square, n = 4 (the corners)": (SQUARE, identity, 4, 1.0),
    "square, n = 5 (corners and centre)": (SQUARE, identity, 5, np.sqrt(2) / 2),
    "square, n = 9 (a 3 x 3 grid)": (SQUARE, identity, 9, 0.5),
    "cube, n = 8 (the corners)": (CUBE, identity, 8, 1.0),
    "circle, n = 12 (a regular 12-gon)": (ANGLE, circle, 12, 2 * np.sin(np.pi / 12)),
}

# mean over 5 seeds of min NN / optimum with 1,000 evaluations must reach this; measured
# (24 December 2026): selection 0.64-0.77, evolution 0.66-0.98, packing 0.91-1.00 (0.83-1.00 before
# its linear moves, `dispersion/_linear.py`)
FLOOR = {"selection": 0.55, "evolution": 0.55, "packing": 0.85}


@pytest.mark.parametrize("case", list(OPTIMA))
@pytest.mark.parametrize("method", list(FLOOR))
def test_spread_is_within_a_stated_fraction_of_the_known_optimum(method, case):
    space, mapping, n, best = OPTIMA[case]
    budget = {"samples": 1000} if method == "selection" else {"trials": 1000 - n}
    got = np.array([dg.disperse(space, mapping, n=n, method=method, seed=s, **budget).min_nn for s in range(5)])
    assert np.all(got <= best * (1 + 1e-9)), "a spread above the optimum: the distances are wrong"
    assert got.mean() >= FLOOR[method] * best, f"{method}: {got / best}"


def _cases():
    out = {"islands": (InvalidIslands(), "euclidean", None), "helix": (ThinHelix(), "euclidean", None)}
    s = dg.system("blobs")
    out["blobs"] = (s, s.metric, s.scale)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["islands", "helix", "blobs", "pendulum"])
def test_the_default_method_spreads_at_least_as_far_as_fig4_at_equal_budget(name):
    if name == "pendulum":
        s = dg.system("pendulum")
        mapping, space, metric, scale = s.map, s.space, s.metric, s.scale
    else:
        m, metric, scale = _cases()[name]
        mapping, space = (m.map, m.space) if hasattr(m, "output_names") else (m, m.space)
    n, budget = 32, 1200
    if scale is not None:  # one scaling for both, so that their distances compare
        Y = mapping(space.sample(1000, np.random.default_rng(99)))
        scale = dg.OutputScaling.coerce(scale).fit(Y[np.all(np.isfinite(Y), axis=1)])
    got = {}
    for method in ("evolution", DEFAULT_METHOD):
        got[method] = np.mean([dg.disperse(space, mapping, n=n, method=method, trials=budget - n, seed=seed,
                                           metric=metric, scale=scale).min_nn for seed in range(3)])
    assert got[DEFAULT_METHOD] >= got["evolution"], got
