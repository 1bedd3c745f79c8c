"""Restricted: a system on a sub-space of its inputs (the neighbourhood galleries of refine)."""
import pickle

import numpy as np
import pytest

from _extras_systems import Tiny
from designgallery import Choice, Integer, Real, Space
from designgallery.systems import Restricted
from designgallery.testing import check_system


def _neighbourhood(radius=0.1):
    tiny = Tiny()
    x = np.array([0.5, 1.0, 4.0, 2.0])                     # shape = "bar" (option 2)
    return tiny, x, Restricted(tiny, tiny.space.neighbourhood(x, radius))


def test_samples_map_as_the_wrapped_system_on_translated_inputs():
    tiny, x, r = _neighbourhood()
    assert r.space.d == tiny.space.d and r.space["shape"].allowed == (2,)
    X = r.space.sample(50, rng=1)
    Xi = r.to_inner(X)
    assert np.all(Xi[:, 3] == 2)                            # "bar", fixed
    np.testing.assert_array_equal(Xi, X)                    # native units are shared
    np.testing.assert_array_equal(r.map(X), tiny.map(Xi))
    # inside ±radius of the centre, in the full space's unit coordinates (reals and log reals)
    du = np.abs(tiny.space.to_unit(Xi) - tiny.space.to_unit(x[None]))
    assert du[:, :2].max() <= 0.1 + 1e-12
    assert set(Xi[:, 2]) <= {3.0, 4.0, 5.0}                 # integer cells within ±0.1 of k = 4


def test_describes_itself_as_the_wrapped_system():
    tiny, x, r = _neighbourhood()
    assert (r.name, r.options(), r.output_names, r.metric, r.export_formats) == \
           (tiny.name, tiny.options(), tiny.output_names, tiny.metric, tiny.export_formats)
    assert r.defaults == tiny.defaults
    suffix, content = r.export(r.space.sample(1, rng=0)[0], "csv")
    assert suffix == ".csv" and content.decode().splitlines()[1].endswith(",bar")


def test_passes_the_contract_kit_and_pickles():
    tiny, x, r = _neighbourhood(0.3)
    check_system(r)
    r2 = pickle.loads(pickle.dumps(r))
    X = r.space.sample(5, rng=3)
    np.testing.assert_array_equal(r2.map(X), r.map(X))


def test_a_subset_of_options_is_translated_to_the_full_indices():
    tiny = Tiny()
    dims = list(tiny.space.dimensions[:3]) + [Choice("shape", ["bar", "dot"])]
    r = Restricted(tiny, Space(dims))
    X = np.array([[0.5, 1.0, 4, 0], [0.5, 1.0, 4, 1]])
    np.testing.assert_array_equal(r.to_inner(X)[:, 3], [2, 0])
    np.testing.assert_array_equal(r.map(X), tiny.map(r.to_inner(X)))
    with pytest.raises(ValueError, match="option index 2.0 is not one of 0..1"):
        r.map(np.array([[0.5, 1.0, 4.0, 2.0]]))


def test_rejects_inputs_outside_the_wrapped_space():
    tiny = Tiny()
    narrow = Space(list(tiny.space.dimensions[:3]) + [Choice("shape", ["dot", "ring", "bar"], allowed=(0, 2))])
    r = Restricted(Restricted(tiny, narrow), narrow)
    with pytest.raises(ValueError, match="input vector 0 .* outside tiny's space"):
        r.map(np.array([[0.5, 1.0, 4.0, 1.0]]))            # option 1 is not allowed in the wrapped space
    wide = Restricted(tiny, tiny.space)
    with pytest.raises(ValueError, match="input vector 1 .* outside tiny's space"):
        wide.map(np.array([[0.5, 1.0, 4, 0], [1.5, 1.0, 4, 0]]))


@pytest.mark.parametrize("dims, message", [
    ([Real("a", 0, 1), Real("b", 0.1, 10, log=True), Integer("k", 0, 9)], "differ from"),
    ([Real("a", 0, 2), Real("b", 0.1, 10, log=True), Integer("k", 0, 9), Choice("shape", ["dot"])], "'a'.*not inside"),
    ([Real("a", 0, 1), Real("b", 0.1, 10, log=True), Real("k", 0, 9), Choice("shape", ["dot"])], "'k'.*kind"),
    ([Real("a", 0, 1), Real("b", 0.1, 10, log=True), Integer("k", 0, 9), Choice("shape", ["star"])], "'star'"),
])
def test_refuses_a_space_that_is_not_a_sub_space(dims, message):
    with pytest.raises(ValueError, match=message):
        Restricted(Tiny(), Space(dims))


def test_refuses_options_the_wrapped_space_does_not_allow():
    tiny = Tiny()
    opts = ["dot", "ring", "bar"]
    inner = Restricted(tiny, Space(list(tiny.space.dimensions[:3]) + [Choice("shape", opts, allowed=(0,))]))
    with pytest.raises(ValueError, match=r"allowed options \[1\] are not among \[0\]"):
        Restricted(inner, Space(list(tiny.space.dimensions[:3]) + [Choice("shape", opts, allowed=(1,))]))
def test_neighbourhoods_at_the_bounds_stay_inside_them():
    tiny = Tiny()
    for x in ([0.0, 0.1, 0, 0], [1.0, 10.0, 9, 2], [0.999, 9.99, 8, 1]):
        for radius in (0.05, 0.2, 0.7):
            sub = tiny.space.neighbourhood(np.array(x, float), radius)
            assert np.all(sub.low >= tiny.space.low) and np.all(sub.high <= tiny.space.high), (x, radius)
            r = Restricted(tiny, sub)
            assert r.space.contains(r.space.sample(20, rng=0)).all()
            r.map(r.space.sample(20, rng=0))


def test_a_blobs_neighbourhood_passes_the_contract_kit():
    import designgallery as dg
    blobs = dg.system("blobs", blobs=2)
    r = Restricted(blobs, blobs.space.neighbourhood(blobs.space.sample(1, rng=5)[0], 0.15))
    check_system(r)
    X = r.space.sample(4, rng=0)
    np.testing.assert_array_equal(r.map(X), blobs.map(X))
