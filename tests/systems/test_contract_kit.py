"""check_system passes a well-behaved system and names the check a broken one fails."""
from __future__ import annotations

import threading

import numpy as np
import pytest

import designgallery as dg
from designgallery.media import write_png
from designgallery.systems import System
from designgallery.testing import SystemCheckError, check_system


class Good(System):
    name = "good"

    def __init__(self):
        self.space = dg.Space([dg.Real("a", 0, 1), dg.Real("b", 0.1, 10, log=True), dg.Choice("c", ["x", "y"])])
        self.output_names = ["s", "p"]
        self.defaults = {"method": "evolution", "n": 8, "arrangement": "map"}

    def map(self, X):
        X = np.asarray(X, float)
        return np.column_stack([X.sum(1), X[:, 0] * X[:, 1]])

    def render(self, X, folder, ids, progress=None):
        out = []
        for x, i in zip(X, ids):
            write_png(folder / f"{i}.thumb.png", np.full((10, 12, 3), int(255 * x[0]), np.uint8))
            out.append({"thumb": f"media/{i}.thumb.png"})
        return out


def test_good_system_passes_every_check():
    passed = check_system(Good())
    assert set(passed) >= {"batch shape", "determinism", "media", "picklable", "export"}


def _broken(**overrides):
    cls = type("Broken", (Good,), overrides)
    return cls()


@pytest.mark.parametrize("override, check, words", [
    ({"map": lambda self, X: np.zeros((len(X), 3))}, "batch shape", "expected"),
    ({"map": lambda self, X: np.column_stack([X[:, 0], np.where(X[:, 0] > 0.5, np.nan, 1.0)])},
     "invalid rows", "partly NaN"),
    ({"map": lambda self, X: np.column_stack([X[:, 0], np.full(len(X), np.inf)])}, "invalid rows", "infinities"),
    ({"map": lambda self, X: np.column_stack([X[:, 0], np.random.random(len(X))])}, "determinism", "twice"),
    ({"map": lambda self, X: np.column_stack([X[:, 0], np.arange(len(X), dtype=float)])},
     "determinism", "position in the batch"),
    ({"render": lambda self, X, folder, ids, progress=None: [{"thumb": "../outside.png"}]}, "media", "outside"),
    ({"render": lambda self, X, folder, ids, progress=None: [{"thumb": "media/none.png"}]}, "media", "not written"),
    ({"render": lambda self, X, folder, ids, progress=None: [{"full": "media/x.png"}]}, "media", "no 'thumb'"),
])
def test_broken_system_fails_the_right_check(override, check, words):
    with pytest.raises(SystemCheckError) as err:
        check_system(_broken(**override))
    assert check in err.value.failures, err.value.failures
    assert words in err.value.failures[check]
    assert f"- {check}:" in str(err.value)


def test_unpicklable_system_is_named():
    s = Good()
    s.lock = threading.Lock()
    with pytest.raises(SystemCheckError) as err:
        check_system(s)
    assert set(err.value.failures) == {"picklable"}


def test_bad_defaults_are_named():
    s = Good()
    s.defaults = {"method": "annealing"}
    with pytest.raises(SystemCheckError) as err:
        check_system(s)
    assert "annealing" in err.value.failures["defaults"]
