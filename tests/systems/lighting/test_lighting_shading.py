"""The shading arithmetic the kernels share (``_shading``) against its closed forms, and
the codes of ``_constants`` keeping one meaning per number."""
from __future__ import annotations

import numpy as np
import pytest

numba = pytest.importorskip("numba")

from designgallery.systems.lighting import _constants as codes  # noqa: E402
from designgallery.systems.lighting._shading import (area_integrand, exponent_bits, half_cosine,  # noqa: E402
                                                     point_spot_irradiance, powers)


def test_powers_by_squaring_equal_pow_lane_by_lane():
    rng = np.random.default_rng(0)
    base = rng.random(257)
    k = rng.integers(0, 300, 257)
    k[:3] = [0, 1, 4095]
    out = np.empty(257)
    powers(base.copy(), k, exponent_bits(int(k.max())), out, 257)
    np.testing.assert_allclose(out, base ** k, rtol=1e-12, atol=1e-300)
    assert [exponent_bits(v) for v in (0, 1, 2, 255, 256)] == [0, 1, 2, 8, 9]


@pytest.mark.parametrize("fo", [0, 1, 2])
def test_a_point_light_gives_cos_times_r0_over_r_to_the_falloff(fo):
    rng = np.random.default_rng(fo)
    la, lb = float(fo >= 1), float(fo == 2)
    for _ in range(50):
        w, n = rng.normal(size=3), rng.normal(size=3)
        n /= np.linalg.norm(n)
        r = np.linalg.norm(w)
        e, ir = point_spot_irradiance(*w, *n, 0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 1.0, la, lb, 0.7)
        assert ir == pytest.approx(1 / r)
        assert e == pytest.approx(max(n @ w / r, 0.0) * (0.7 / r) ** fo, rel=1e-12, abs=1e-15)


def test_a_spot_light_is_dark_outside_its_cone_and_smooth_across_its_penumbra():
    n = np.array([0.0, 1.0, 0.0])
    d = np.array([0.0, -1.0, 0.0])                     # aims down at the surface
    co, ci = np.cos(0.5), np.cos(0.3)
    for angle in np.linspace(0.0, 0.7, 29):
        w = np.array([np.sin(angle), np.cos(angle), 0.0]) * 2.0     # from the surface to the light
        e, _ = point_spot_irradiance(*w, *n, *d, co, 1 / (ci - co), 1.0, 0.0, 0.0, 0.0, 1.0)
        t = min(max((np.cos(angle) - co) / (ci - co), 0.0), 1.0)
        assert e == pytest.approx(np.cos(angle) * t * t, abs=1e-12)
        hard, _ = point_spot_irradiance(*w, *n, *d, co, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0)
        assert hard == pytest.approx(np.cos(angle) if np.cos(angle) >= co else 0.0, abs=1e-12)


def test_the_area_integrand_is_the_same_at_both_precisions_and_zero_behind_either_face():
    rng = np.random.default_rng(1)
    for _ in range(100):
        w, n, d = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        n, d = n / np.linalg.norm(n), d / np.linalg.norm(d)
        r = np.linalg.norm(w)
        want = max(n @ w / r, 0) * max(-(d @ w) / r, 0) * (0.5 / r) ** 2
        e64, _ = area_integrand(*w, *n, *d, 0.5, 1.0, 1.0, 1.0, 1e-300)
        e32, _ = area_integrand(*w.astype(np.float32), *n.astype(np.float32), *d.astype(np.float32), np.float32(0.5),
                                np.float32(1.0), np.float32(1.0), np.float32(1.0), np.float32(1e-30))
        assert e64 == pytest.approx(want, rel=1e-12, abs=1e-15)
        assert e32 == pytest.approx(want, rel=1e-5, abs=1e-7)
    # the float32 version stays float32 throughout (no float64 literal widens it)
    f32 = [sig for sig in area_integrand.nopython_signatures if sig.args[0] == numba.float32]
    assert f32 and all(str(sig.return_type) == "UniTuple(float32 x 2)" for sig in f32)


def test_the_half_vector_cosine_is_one_at_the_mirror_direction():
    n = np.array([0.0, 0.0, 1.0])
    u, v = np.array([0.6, 0.0, 0.8]), np.array([-0.6, 0.0, 0.8])
    assert half_cosine(*u, *n, *v) == pytest.approx(1.0)
    assert half_cosine(*u, *(-n), *v) == 0.0


def test_each_code_has_its_own_number():
    assert len({codes.POINT, codes.SPOT, codes.AREA}) == 3 == len(codes.LIGHT_CLASS)
    assert len(set(codes.FALLOFF.values())) == 3
    states = [codes.UNREACHED, codes.UNPROBED, codes.QUEUED, codes.MIXED, codes.TRACE]
    assert len(set(states)) == len(states) and max(states) < 0      # never a visible fraction
    # the lattice tells probed states (a fraction or UNREACHED) from the others by order
    assert codes.UNPROBED < codes.UNREACHED and codes.QUEUED < codes.UNREACHED
