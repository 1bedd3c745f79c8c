"""The hopper dog: stable hopping, falls discarded, controller tracking, statistics."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

import designgallery as dg
from designgallery.systems.hopper import (FALL_HEIGHT, MIN_HOPS, QUANTITIES, SETTLE, Run, basic_vector, desired,
                                          simulate, statistics)


def steady(v, h, **appendages):
    p = basic_vector().reshape(7, 3)
    p[0] = [v, v, 0.1]
    p[1] = [h, h, 0.1]
    for name, (lo, hi, f) in appendages.items():
        p[QUANTITIES.index(name)] = [lo, hi, f]
    return p


@pytest.fixture(scope="module")
def basic_run():
    return simulate(basic_vector(), fps=10)


def test_basic_motion_hops_stably_for_30_seconds(basic_run):
    r = basic_run
    assert r.fell_at is None
    assert r.times[-1] >= 29.9
    # hopping, not standing: at 12 cm hops the cycle is about 0.45 s, so ~60 hops in 30 s
    assert len(r.apex_heights) > 40
    torso_z = r.frames[:, 2]
    assert torso_z.min() > FALL_HEIGHT + 0.1
    # torso stays upright: the z axis of its quaternion frame within 20° of vertical
    w, x, y, z = r.frames[:, 3:7].T
    cos_tilt = 1 - 2 * (x * x + y * y)
    assert cos_tilt.min() > np.cos(np.radians(20))


def test_a_hand_made_fall_is_detected_and_discarded():
    # asking for a 1.2 m/s sprint from standstill with 5 cm hops gives the foot no
    # flight time to be placed: the figure pitches over within a few seconds
    p = steady(1.2, 0.05)
    run = simulate(p, fps=50)
    assert run.fell_at is not None and run.fell_at < 10
    # independent evidence from the recorded poses: torso low or tilted past 55°
    w, x, y, z = run.frames[-1, 3:7]
    assert run.frames[-1, 2] < FALL_HEIGHT + 0.05 or 1 - 2 * (x * x + y * y) < np.cos(np.radians(50))
    system = dg.system("hopper", neighbourhood=None)
    out = system.map(np.vstack([p.ravel(), basic_vector()]))
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()


@pytest.mark.slow
@pytest.mark.parametrize("v, h", [(0.4, 0.12), (0.2, 0.15), (0.0, 0.10)])
def test_controller_tracks_constant_velocity_and_height(v, h):
    run = simulate(steady(v, h))
    assert run.fell_at is None
    late = run.times > 15
    # Tolerances: 0.05 m/s is 12 % of the 0.4 m/s gait; the velocity integral leaves a few
    # per cent (measured 4 %), and the per-hop foot placement makes the speed ripple
    # within each hop, so the mean over the last 15 s is the fair comparison.
    assert abs(run.samples[late, 0].mean() - v) < 0.05
    # The apex height is servoed once per hop; 1 cm is 8 % of the height asked for.
    assert abs(run.apex_heights[run.apex_times > 15].mean() - h) < 0.01


def test_appendage_servo_follows_its_sinusoid():
    p = steady(0.3, 0.12, neck=(-0.4, 0.4, 0.25))
    run = simulate(p)
    late = run.times > 5
    want = desired(p, run.times[late])[:, QUANTITIES.index("neck")]
    got = run.samples[late, 5]
    # a PD servo lags a slow sinusoid slightly; it must follow it, not sit still
    assert np.corrcoef(want, got)[0, 1] > 0.9
    assert np.abs(got - want).mean() < 0.1


def test_statistics_on_a_recorded_trajectory():
    t = np.arange(0, 30, 0.01)
    samples = np.column_stack([
        0.5 + 0.1 * np.sin(2 * np.pi * t),      # forward velocity: mean 0.5, var 0.1²/2
        np.full_like(t, 0.2),                    # ear pitch constant
        0.3 * np.sign(np.sin(2 * np.pi * 0.5 * t)),   # ear roll ±0.3 square wave: var 0.09
        np.zeros_like(t), t, -0.25 * np.ones_like(t)])
    apex_t = np.arange(0.25, 30, 0.5)
    apex_h = np.where(np.arange(len(apex_t)) % 2 == 0, 0.10, 0.14)
    run = Run(t, samples, apex_t, apex_h, None)
    s = statistics(run)
    keep = t >= SETTLE
    assert s[0] == pytest.approx(0.5, abs=1e-3) and s[1] == pytest.approx(0.005, rel=1e-2)
    hops = apex_h[apex_t >= SETTLE]
    assert s[2] == pytest.approx(hops.mean()) and s[3] == pytest.approx(0.02 ** 2, rel=0.05)
    assert s[4] == pytest.approx(0.2) and s[5] == pytest.approx(0.0, abs=1e-12)
    assert s[6] == pytest.approx(0.0, abs=0.01) and s[7] == pytest.approx(0.09, rel=0.01)
    tk = t[keep]
    assert s[10] == pytest.approx(tk.mean()) and s[11] == pytest.approx(tk.var())
    assert s[12] == pytest.approx(-0.25)
    # a fall or too few hops makes the whole row invalid
    assert np.isnan(statistics(Run(t, samples, apex_t, apex_h, 12.0))).all()
    assert np.isnan(statistics(Run(t, samples, apex_t[:MIN_HOPS], apex_h[:MIN_HOPS], None))).all()


def test_desired_sinusoid_spans_min_to_max():
    p = basic_vector().reshape(7, 3)
    p[2] = [-0.5, 0.7, 0.5]
    v = desired(p, np.linspace(0, 2, 2001))[:, 2]
    assert v.min() == pytest.approx(-0.5, abs=1e-4) and v.max() == pytest.approx(0.7, abs=1e-4)


def test_default_space_is_a_neighbourhood_of_the_basic_motion():
    s = dg.system("hopper")
    assert s.space.d == 21 and len(s.output_names) == 14
    assert s.space.contains(basic_vector()[None]).all()
    full = dg.system("hopper", neighbourhood=None).space
    width = full.to_unit(s.space.high[None]) - full.to_unit(s.space.low[None])
    assert (width <= 0.5 + 1e-9).all() and (width > 0.1).all()


@pytest.mark.slow
def test_hopper_passes_the_system_contract():
    from designgallery.testing import check_system
    check_system(dg.system("hopper", duration=8.0, fps=2), n=3)


def test_params_export_round_trips_to_the_input_vector():
    import json
    s = dg.system("hopper")
    x = s.space.sample(1, rng=4)[0]
    suffix, data = s.export(x, "params")
    sinus = json.loads(data)["desired_sinusoids"]
    back = np.array([[sinus[q]["min"], sinus[q]["max"], sinus[q]["frequency_hz"]] for q in QUANTITIES]).ravel()
    np.testing.assert_array_equal(back, x)
    assert suffix.endswith(".json")
    with pytest.raises(ValueError, match="json, params"):
        s.export(x, "gltf")
