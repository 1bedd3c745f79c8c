"""Input spaces: sampling, unit-cube round trips, perturbation, neighbourhoods, conversions."""
from __future__ import annotations

import numpy as np
import pytest

import designgallery as dg


def _space():
    return dg.Space([dg.Real("a", -1.0, 3.0), dg.Real("m", 0.1, 10.0, log=True),
                     dg.Integer("k", 2, 5), dg.Choice("c", ["x", "y", "z"])])


def test_sample_is_uniform_in_unit_coordinates_and_inside():
    s = _space()
    X = s.sample(20000, rng=0)
    assert X.shape == (20000, 4) and s.contains(X).all()
    U = s.to_unit(X)
    # log dimension uniform in log space: its median is the geometric mean of the bounds
    assert np.median(X[:, 1]) == pytest.approx(1.0, rel=0.05)
    assert np.mean(U[:, 0]) == pytest.approx(0.5, abs=0.01)
    # every integer and every option appears with about equal frequency
    assert np.allclose(np.bincount(X[:, 2].astype(int) - 2, minlength=4) / 20000, 0.25, atol=0.015)
    assert np.allclose(np.bincount(X[:, 3].astype(int), minlength=3) / 20000, 1 / 3, atol=0.015)


def test_same_rng_same_sample():
    s = _space()
    assert np.array_equal(s.sample(10, rng=5), s.sample(10, rng=5))
    assert not np.array_equal(s.sample(10, rng=5), s.sample(10, rng=6))


def test_unit_round_trip():
    s = _space()
    X = s.sample(100, rng=1)
    assert np.allclose(s.from_unit(s.to_unit(X)), X)


def test_perturb_stays_inside_and_scales():
    s = dg.Space([dg.Real("a", 0.0, 1.0), dg.Real("m", 0.1, 10.0, log=True)])
    X = np.tile([[0.99, 9.0]], (5000, 1))
    small = s.perturb(X, 0.01, rng=0)
    big = s.perturb(X, 0.3, rng=0)
    assert s.contains(small).all() and s.contains(big).all()
    # small steps: standard deviation ≈ the scale in unit coordinates (away from reflection)
    du = s.to_unit(small) - s.to_unit(X)
    assert np.std(du[:, 1]) == pytest.approx(0.01, rel=0.1)
    assert np.std(s.to_unit(big)[:, 0]) > 5 * np.std(s.to_unit(small)[:, 0])
    # per-row scales broadcast
    assert s.perturb(X[:3], np.array([0.0, 0.0, 0.0]), rng=1) == pytest.approx(X[:3])


def test_neighbourhood_is_within_fraction():
    s = _space()
    c = np.array([1.0, 1.0, 3.0, 1.0])
    nb = s.neighbourhood(c, 0.1)
    X = nb.sample(2000, rng=2)
    assert s.contains(X).all()
    du = np.abs(s.to_unit(X)[:, :2] - s.to_unit(c[None])[:, :2])
    assert du.max() <= 0.1 + 1e-9
    assert np.all(X[:, 2] >= 2) and np.all(X[:, 2] <= 5)


def test_neighbourhood_keeps_a_fixed_choice_in_original_units():
    s = _space()
    c = np.array([1.0, 1.0, 3.0, 1.0])
    X = s.neighbourhood(c, 0.1).sample(50, rng=2)
    assert np.all(X[:, 3] == 1.0)


def test_dict_round_trips_and_errors():
    s = _space()
    X = s.sample(5, rng=3)
    recs = s.to_dicts(X)
    assert recs[0]["c"] in ("x", "y", "z") and isinstance(recs[0]["k"], int)
    assert np.allclose(s.from_dicts(recs), X)
    assert dg.Space.from_dict_list(s.as_dicts()) == s
    with pytest.raises(ValueError, match="duplicate"):
        dg.Space([dg.Real("a", 0, 1), dg.Real("a", 0, 2)])
    with pytest.raises(ValueError, match="low > 0"):
        dg.Real("m", 0.0, 1.0, log=True)
    with pytest.raises(ValueError, match="shape"):
        s.to_unit(np.zeros((2, 3)))
    with pytest.raises(KeyError, match="lacks"):
        s.from_dicts([{"a": 1.0}])


def test_fixed_choice_round_trips_and_perturbs_within_allowed():
    s = _space()
    c = np.array([1.0, 1.0, 3.0, 2.0])
    n = s.neighbourhood(c, 0.1)
    assert dg.Space.from_dict_list(n.as_dicts()) == n
    X = n.perturb(n.sample(20, rng=0), 0.9, rng=1)
    assert np.all(X[:, 3] == 2.0)
    assert s.to_dicts(X[:1])[0]["c"] == s["c"].options[2]
