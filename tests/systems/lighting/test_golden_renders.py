"""The lighting renders do not change under refactoring: the room's and the photograph's
output vectors, thumbnails and full-size shadowed renders match ``data/golden_renders.npz``
(written by ``make_golden.py`` before the renderer was reorganised) to float32 rounding."""
from __future__ import annotations

import numpy as np
import pytest

from make_golden import OUT, renders, systems

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def golden():
    with np.load(OUT) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("name", ["room", "photo"])
def test_renders_match_the_golden_file(golden, name):
    got = renders(systems()[name])
    np.testing.assert_array_equal(got["X"], golden[f"{name}.X"], err_msg="the candidate lights changed")
    np.testing.assert_array_equal(got["full_rows"], golden[f"{name}.full_rows"])
    for key in ("Y", "thumbs", "full", "exposure"):
        want = golden[f"{name}.{key}"]
        scale = float(np.abs(want).max())
        assert scale > 0, f"{name}.{key} of the golden file is all zero"
        # float32 rounding: a summation reordered by a refactor moves the last bits only
        np.testing.assert_allclose(got[key], want, rtol=1e-5, atol=1e-6 * scale,
                                   err_msg=f"{name}: {key} differs from the golden render")
