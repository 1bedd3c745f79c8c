"""The double-pendulum system against independent truth.

Truth used here: an independent Cartesian constraint-force solution (``_reference``) at
rtol 1e-10, conservation of energy, the analytic normal modes of the linearised
pendulum, the analytic static equilibrium under constant torques, hand-built
trajectories whose statistics are known by construction, numpy's ``sin``/``cos`` for the
kernel's own polynomial ones, and the previous scalar kernel (``_scalar``: one pendulum
per thread, C-library sines) as a second implementation of the same method.
"""
from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest

from designgallery.systems.pendulum import (MAX_SUBSTEPS, PendulumSystem, cartesian_rhs, deriv, energy,
                                            reference_solution, simulate_statistics, simulate_statistics_scalar,
                                            simulate_trajectory, simulate_trajectory_scalar,
                                            trajectory_statistics)

G = 9.81


def vec(r1=1.0, r2=0.8, m1=1.0, m2=0.7, th1=0.0, th2=0.0, w1=0.0, w2=0.0,
        a1=0.0, f1=0.5, phi1=0.0, a2=0.0, f2=0.5, phi2=0.0):
    return np.array([r1, r2, m1, m2, th1, th2, w1, w2, a1, f1, phi1, a2, f2, phi2], float)


@pytest.fixture(scope="module")
def system():
    return PendulumSystem()


# -- equations of motion -------------------------------------------------------------------
def test_accelerations_match_cartesian_constraint_forces(system):
    """The closed-form Lagrangian accelerations equal an independent Newtonian solve."""
    rng = np.random.default_rng(7)
    X = system.space.sample(50, rng=rng)
    for x in X:
        t = rng.uniform(0, 20)
        s = np.array([x[4], x[5], x[6], x[7]]) + rng.normal(0, 2, 4)
        A1 = x[8] * (x[2] + x[3]) * G * x[0]
        A2 = x[11] * x[3] * G * x[1]
        tau1 = A1 * math.sin(2 * math.pi * x[9] * t + x[10])
        tau2 = A2 * math.sin(2 * math.pi * x[12] * t + x[13])
        a = deriv(s[0], s[1], s[2], s[3], tau1, tau2, x[2], x[3], x[0], x[1], G)
        ref = cartesian_rhs(t, s, x, G)[2:]
        np.testing.assert_allclose(a, ref, rtol=1e-9, atol=1e-9 * (1 + np.abs(ref).max()))


def _traj(x, duration=20.0, dt=0.01, dtheta=0.1, every=1):
    return simulate_trajectory(np.atleast_2d(x), int(round(duration / dt)), dt, G, every, dtheta, MAX_SUBSTEPS)


def test_trajectories_agree_with_tight_solve_ivp(system):
    """Driven pendulums follow the rtol 1e-10 reference over the first 2 s.

    At the default step the state error of typical pendulums is ~1e-5 rad at 2 s (the
    accuracy table in docs/systems/pendulum.md); 1e-3 rad leaves room for the faster of
    these cases while any wrong term in the equations or torque timing gives errors of
    order 0.1–1 rad.
    """
    X = system.space.sample(4, rng=2024)
    t_eval = np.arange(0, 201) * 0.01
    for x in X:
        ref = reference_solution(x, t_eval)
        got = _traj(x, duration=2.0, dtheta=0.025)[0]
        assert np.abs(got - ref)[:, :2].max() < 1e-3, x


def test_default_step_meets_its_documented_accuracy_against_the_reference(system):
    """At the default step (0.01 s, dθ 0.1) the state error at 2 s, driven, over the first
    8 candidates of ``benchmarks/pendulum_accuracy.py`` has a median of a few 1e-5
    (docs/systems/pendulum.md: 3.0e-5 over 24); 1e-4 allows for the smaller sample,
    while a kernel one order less accurate (RK4 at a fixed 0.02 s: 1.8e-3) fails."""
    P = system.space.sample(8, rng=12345)
    refs = np.array([reference_solution(p, [0.0, 2.0])[-1] for p in P])
    got = simulate_trajectory(P, 200, 0.01, G, 200, 0.1, MAX_SUBSTEPS)[:, -1]
    assert np.median(np.abs(got - refs).max(axis=1)) < 1e-4


def test_the_lane_kernel_follows_the_scalar_kernel(system):
    """The SIMD-lane kernel and the previous scalar kernel implement the same method and
    differ only in the rounding of sin/cos (polynomial vs C library, ~1e-16): over 2 s of
    256 random driven pendulums the states agree to 1e-8 (measured: ≤ 3e-11), while a
    stage evaluated at the wrong time or a lost sub-step moves them by ≥ 1e-4. The batch
    (256 rows in chunks of 32 through 8 refilled lanes) exercises refill and dropping."""
    X = system.space.sample(256, rng=99)
    for every in (1, 7):
        a = simulate_trajectory(X, 200, 0.01, G, every, 0.1, MAX_SUBSTEPS)
        b = simulate_trajectory_scalar(X, 200, 0.01, G, every, 0.1, MAX_SUBSTEPS)
        assert a.shape == b.shape == (256, 200 // every + 1, 4)
        assert np.abs(a - b).max() < 1e-8
    # the statistics over 2 s: counts equal, averages to rounding
    acc = simulate_statistics(X, 200, 0.01, G, 0.1, MAX_SUBSTEPS)
    ref = simulate_statistics_scalar(X, 200, 0.01, G, 0.1, MAX_SUBSTEPS)
    np.testing.assert_array_equal(acc[:, 15], ref[:, 15])           # RK4 sub-steps taken
    np.testing.assert_array_equal(acc[:, 14], ref[:, 14])           # samples
    np.testing.assert_allclose(acc[:, :6], ref[:, :6], rtol=0, atol=1e-7)


def test_polynomial_sincos_matches_numpy():
    """The kernel's vectorisable sincos is within ~1 ulp of numpy's on the angles a
    pendulum reaches (unwrapped, |θ| ≤ 1e5), at quadrant boundaries, and gives NaN for
    non-finite input."""
    from numba import njit
    # kernel-internal: the polynomial the lane kernel inlines, not part of the package's API
    from designgallery.systems.pendulum._sincos import sincos

    @njit
    def both(x):
        s = np.empty_like(x)
        c = np.empty_like(x)
        for i in range(x.size):
            s[i], c[i] = sincos(x[i])
        return s, c

    rng = np.random.default_rng(3)
    k = np.arange(-2000, 2001)
    x = np.concatenate([rng.uniform(-4, 4, 100_000), rng.uniform(-1e5, 1e5, 100_000),
                        k * (math.pi / 4), k * (math.pi / 2), np.nextafter(k * (math.pi / 4), np.inf),
                        [0.0, -0.0, 1e-300, -1e-300]])
    s, c = both(x)
    assert np.abs(s - np.sin(x)).max() <= 2.3e-16 and np.abs(c - np.cos(x)).max() <= 2.3e-16
    s, c = both(np.array([np.nan, np.inf, -np.inf]))
    assert np.isnan(s).all() and np.isnan(c).all()


def test_rk4_converges_at_fourth_order():
    """Halving the fixed step cuts the error against the reference ≈16× (RK4's order).

    A torque evaluated at the wrong stage time would drop the order to 1 or 2.
    """
    x = vec(th1=0.8, th2=-0.5, w1=1.0, a1=0.5, f1=0.7, phi1=0.3, a2=0.4, f2=1.3, phi2=2.0)
    t = np.arange(0, 51) * 0.04
    ref = reference_solution(x, t, rtol=1e-12, atol=1e-12)
    errs = []
    for h in (0.02, 0.01, 0.005):
        tr = _traj(x, duration=2.0, dt=h, dtheta=1e9, every=int(round(0.04 / h)))[0]
        errs.append(np.abs(tr - ref).max())
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(10 < r < 30 for r in ratios), (errs, ratios)


@pytest.mark.parametrize("case", [
    dict(th1=0.3, th2=-0.2),                       # small swing
    dict(th1=2.0, th2=2.5, m1=0.5, m2=1.5),        # large, chaotic
    dict(th1=0.5, th2=0.0, w1=4.0, w2=-3.0),       # goes over the top
])
def test_energy_is_conserved_without_torque(case):
    """With no torque E = T + V stays constant over 20 s.

    RK4's local error is O((Ω h)⁵) of the energy scale, Ω being the fastest rod's rate;
    the sub-steps keep Ω h ≤ 0.1, so 2000 steps of 0.01 s err by at most about
    2000 × 0.1⁵ / 120 ≈ 2e-4 of the potential-energy scale (m1 + m2) g r1 + m2 g r2, and
    much less at these cases' rates (Ω h ≈ 0.03 → ~5e-7); the table in
    docs/systems/pendulum.md measured a median of 1.5e-5 over random pendulums. The
    tolerance 1e-3 is five times the bound; a wrong Coriolis or gravity term drifts by
    order one. Energy is computed here from Cartesian bob velocities, independently of
    the integrator's formula.
    """
    x = vec(**case)
    tr = _traj(x)[0]
    r1, r2, m1, m2 = x[:4]
    th1, th2, w1, w2 = tr.T
    v1 = r1 * w1[:, None] * np.column_stack([np.cos(th1), np.sin(th1)])
    v2 = v1 + r2 * w2[:, None] * np.column_stack([np.cos(th2), np.sin(th2)])
    y1 = -r1 * np.cos(th1)
    y2 = y1 - r2 * np.cos(th2)
    E = 0.5 * m1 * (v1 ** 2).sum(1) + 0.5 * m2 * (v2 ** 2).sum(1) + G * (m1 * y1 + m2 * y2)
    scale = (m1 + m2) * G * r1 + m2 * G * r2
    drift = np.abs(E - E[0]).max() / scale
    assert drift < 1e-3
    np.testing.assert_allclose(E, energy(th1, th2, w1, w2, r1, r2, m1, m2, G), rtol=1e-9, atol=1e-9 * scale)


def test_energy_drift_shrinks_with_the_step():
    """The drift of a chaotic unforced pendulum falls at least 8× per halved step (order 4 → 16)."""
    x = vec(th1=2.0, th2=2.5, m1=0.5, m2=1.5)
    r1, r2, m1, m2 = x[:4]
    drifts = []
    for h in (0.01, 0.005):
        tr = _traj(x, dt=h, dtheta=1e9)[0]
        E = energy(tr[:, 0], tr[:, 1], tr[:, 2], tr[:, 3], r1, r2, m1, m2, G)
        drifts.append(np.abs(E - E[0]).max())
    assert drifts[0] / drifts[1] > 8, drifts


@pytest.mark.parametrize("m1,m2,r1,r2", [(1.0, 0.5, 1.0, 0.7), (0.3, 2.0, 1.5, 0.6)])
def test_small_angles_follow_the_analytic_normal_modes(m1, m2, r1, r2):
    """Linearised: M0 θ'' + K θ = 0; started in a normal mode, θ(t) = v cos(ω t).

    ω² solves m1 r1 r2 λ² − (m1 + m2) g (r1 + r2) λ + (m1 + m2) g² = 0 and
    v2 / v1 = (m1 + m2)(g − λ r1) / (λ m2 r2). At amplitude 1e-4 rad the nonlinear
    frequency shift (~amplitude²) is negligible over 20 s; so is RK4's phase error.
    """
    M = m1 + m2
    disc = math.sqrt((M * (r1 + r2)) ** 2 - 4 * m1 * M * r1 * r2)
    amp = 1e-4
    t = np.arange(2001) * 0.01
    for lam in (G * (M * (r1 + r2) - disc) / (2 * m1 * r1 * r2), G * (M * (r1 + r2) + disc) / (2 * m1 * r1 * r2)):
        v = np.array([1.0, M * (G - lam * r1) / (lam * m2 * r2)])
        v *= amp / np.abs(v).max()
        x = vec(r1=r1, r2=r2, m1=m1, m2=m2, th1=v[0], th2=v[1])
        tr = _traj(x)[0]
        expect = np.outer(np.cos(math.sqrt(lam) * t), v)
        assert np.abs(tr[:, :2] - expect).max() < 1e-3 * amp


def test_constant_torques_hold_the_static_equilibrium(system):
    """Constant torques (f = 0, phase π/2) balance gravity at the analytic angles:
    sin θ2 = a2 and sin θ1 = a1 − a2 m2 r2 / ((m1 + m2) r1) (rod 1 feels τ1 − τ2)."""
    r1, r2, m1, m2, a1, a2 = 1.2, 0.9, 0.8, 1.3, 0.7, 0.35
    th2 = math.asin(a2)
    th1 = math.asin(a1 - a2 * m2 * r2 / ((m1 + m2) * r1))
    x = vec(r1=r1, r2=r2, m1=m1, m2=m2, th1=th1, th2=th2, a1=a1, f1=0.0, phi1=math.pi / 2,
            a2=a2, f2=0.0, phi2=math.pi / 2)
    tr = _traj(x)[0]
    assert np.abs(tr[:, 0] - th1).max() < 1e-9 and np.abs(tr[:, 1] - th2).max() < 1e-9
    # ... and the mean bob position in the output vector is that of the equilibrium
    y = system.map(x[None])[0]
    np.testing.assert_allclose(y[2:6], [r1 * math.sin(th1), -r1 * math.cos(th1),
                                        r1 * math.sin(th1) + r2 * math.sin(th2),
                                        -r1 * math.cos(th1) - r2 * math.cos(th2)], atol=1e-8)
    # the wrong torque sign (rod 1 feeling τ1 + τ2) would put it elsewhere
    assert abs(math.asin(a1 + a2 * m2 * r2 / ((m1 + m2) * r1)) - th1) > 0.1


# -- statistics on hand-built trajectories ---------------------------------------------------
P0 = vec(r1=1.3, r2=0.6, m1=2.0, m2=0.5)


def _stats(th1, th2, w1, w2):
    return trajectory_statistics(np.column_stack([th1, th2, w1, w2]), P0)


@pytest.mark.parametrize("k", [1, 3, 7])
@pytest.mark.parametrize("direction", [1, -1])
def test_a_rod_turning_k_times_counts_k_revolutions(k, direction):
    t = np.linspace(0, 20, 2001)
    w = direction * 2 * math.pi * k / 20
    th1 = w * t
    zero = np.zeros_like(t)
    y = _stats(th1, zero, np.full_like(t, w), zero)
    assert np.expm1(y[10]) == pytest.approx(k)            # revolutions of rod 1
    assert np.expm1(y[11]) == 0.0                         # rod 2 hangs still
    assert np.expm1(y[8]) == 0.0                          # never reverses
    assert np.expm1(y[6]) == pytest.approx(abs(w))        # mean angular speed
    assert y[0] == pytest.approx(1.3 - 0.6) and y[1] == pytest.approx(2.0 - 0.5)
    np.testing.assert_allclose(y[2:4], [np.mean(1.3 * np.sin(th1)), np.mean(-1.3 * np.cos(th1))], atol=1e-12)
    np.testing.assert_allclose(y[4:6], [np.mean(1.3 * np.sin(th1)), np.mean(-1.3 * np.cos(th1) - 0.6)], atol=1e-12)


def test_an_oscillating_rod_counts_its_reversals():
    """ω2 = cos(2π·1.5 t) on [0, 20] s is zero at t = (2j+1)/6: 60 reversals, no revolution."""
    t = np.linspace(0, 20, 20001)
    w2 = np.cos(2 * math.pi * 1.5 * t)
    th2 = np.sin(2 * math.pi * 1.5 * t) / (2 * math.pi * 1.5)
    zero = np.zeros_like(t)
    y = _stats(zero, th2, zero, w2)
    assert np.expm1(y[9]) == pytest.approx(60)
    assert np.expm1(y[11]) == 0.0
    assert np.expm1(y[7]) == pytest.approx(2 / math.pi, rel=1e-3)   # mean |cos|


def test_swinging_over_the_top_and_back_counts_each_pass():
    """θ = π + 0.4 sin(2π t + 0.3) on [0, 3] s passes the top 6 times and reverses 6 times."""
    t = np.linspace(0, 3, 3001)
    th = math.pi + 0.4 * np.sin(2 * math.pi * t + 0.3)
    w = 0.8 * math.pi * np.cos(2 * math.pi * t + 0.3)
    zero = np.zeros_like(t)
    y = _stats(th, zero, w, zero)
    assert np.expm1(y[10]) == pytest.approx(6)
    assert np.expm1(y[8]) == pytest.approx(6)


def test_on_the_fly_statistics_equal_those_of_the_recorded_trajectory(system):
    X = system.space.sample(8, rng=5)
    traj, _ = system.trajectory(X)
    np.testing.assert_array_equal(system.map(X), trajectory_statistics(traj, X))


# -- the system contract ------------------------------------------------------------------
def test_same_row_same_output_whatever_the_batch(system):
    X = system.space.sample(40, rng=11)
    Y = system.map(X)
    perm = np.random.default_rng(0).permutation(40)
    np.testing.assert_array_equal(system.map(X[perm]), Y[perm])
    np.testing.assert_array_equal(system.map(X[7:8]), Y[7:8])
    np.testing.assert_array_equal(system.map(X[3:23]), Y[3:23])


def test_same_output_whatever_the_thread_count(system):
    """Lanes and chunks are scheduling only: one thread or two, the rows are bit-identical."""
    import numba
    X = system.space.sample(100, rng=12)
    n0 = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        Y1 = system.map(X)
    finally:
        numba.set_num_threads(n0)
    np.testing.assert_array_equal(system.map(X), Y1)


def test_invalid_rows_become_nan_and_others_survive(system):
    X = system.space.sample(4, rng=1)
    X[1, 0] = np.nan
    X[2, 2] = -1.0                     # negative mass
    Y = system.map(X)
    assert np.isnan(Y[1]).all() and np.isnan(Y[2]).all()
    assert np.isfinite(Y[[0, 3]]).all()
    np.testing.assert_array_equal(Y[[0, 3]], system.map(X[[0, 3]]))


def test_bad_shapes_and_options_get_one_clear_error(system):
    with pytest.raises(ValueError, match=r"\(batch, 14\)"):
        system.map(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="dt"):
        PendulumSystem(dt=-1)
    with pytest.raises(ValueError, match="params"):
        system.export(system.space.sample(1, rng=0)[0], "obj")


def test_declares_a_consistent_system(system):
    assert system.d_in == 14 and system.d_out == 12 == len(system.output_names)
    assert system.metric == "euclidean" and system.scale["equalize"]
    assert system.defaults["method"] == "packing" and system.defaults["n"] == 256
    assert system.defaults["arrangement"] == "map"
    clone = pickle.loads(pickle.dumps(system))
    X = system.space.sample(3, rng=0)
    np.testing.assert_array_equal(clone.map(X), system.map(X))
    import designgallery as dg
    assert isinstance(dg.system("pendulum", trail=2.0), PendulumSystem)


def test_exports(system):
    x = system.space.sample(1, rng=3)[0]
    suffix, data = system.export(x, "json")
    assert suffix == ".json" and json.loads(data)["input"]["r1"] == pytest.approx(x[0])
    suffix, data = system.export(x, "params")
    rec = json.loads(data)
    assert rec["motors"][0]["amplitude_N_m"] == pytest.approx(x[8] * (x[2] + x[3]) * G * x[0])
    assert rec["motors"][1]["amplitude_N_m"] == pytest.approx(x[11] * x[3] * G * x[1])
    assert rec["rod_lengths_m"] == pytest.approx(list(x[:2]))


# -- media ----------------------------------------------------------------------------------
def test_render_writes_thumbnails_and_animations_that_show_the_pendulum(system, tmp_path):
    from PIL import Image
    from designgallery.media import read_animation_frames
    from designgallery.systems.pendulum import world_to_pixel
    X = system.space.sample(3, rng=9)
    media = tmp_path / "media"
    recs = system.render(X, media, ["a0", "a1", "a2"])
    traj, _ = system.trajectory(X)
    reach = system.space["r1"].high + system.space["r2"].high
    for i, rec in enumerate(recs):
        thumb = np.asarray(Image.open(tmp_path / rec["thumb"]))
        assert thumb.shape == (100, 128, 3)
        full = np.asarray(Image.open(tmp_path / rec["full"]))
        assert full.shape == (200, 256, 3)
        # the lower bob (red) is drawn where the final state puts it
        x2, y2 = world_to_pixel(traj[i][-1:], X[i, 0], X[i, 1], reach, 200, 256)[0, 2:]
        px = full[int(y2), int(x2)].astype(int)
        assert px[0] > 150 and px[2] < 120, px
        anim = rec["animation"]
        assert anim["path"] == "media/a%d.anim.png" % i and anim["frames"] == 201 and anim["fps"] == 10
        frames = read_animation_frames(tmp_path / anim["path"], anim)
        assert frames.shape == (201, 100, 128, 3)
        # the animation moves, and its first frame shows the initial state
        assert np.abs(frames[0].astype(int) - frames[100]).sum() > 0
        x1, y1 = world_to_pixel(traj[i][:1], X[i, 0], X[i, 1], reach, 100, 128)[0, :2]
        px = frames[0][int(y1), int(x1)].astype(int)
        assert px[2] > 150 and px[0] < 120, px          # bob 1 is blue


def test_passes_the_system_contract_kit(system):
    from designgallery.testing import check_system
    assert "media" in check_system(system, n=6)


def build_small_gallery(folder, n=12, trials=48):
    """Disperse, render, arrange and write a small pendulum gallery (used by the browser test)."""
    import designgallery as dg
    from designgallery.gallery import Gallery, make_entries
    system = dg.system("pendulum")
    res = dg.disperse(system.space, system.map, n=n, method="evolution", trials=trials, batch=16, seed=0,
                      metric=system.metric, scale=system.scale)
    ids = [f"e{i:04d}" for i in range(n)]
    media = system.render(res.inputs, folder / "media", ids)
    amap = dg.arrange(res.scaled_outputs, kind="map", seed=0)
    return Gallery.write(folder, title="Double pendulum (test)", system=system,
                         entries=make_entries(system.space, res.inputs, res.outputs, media, ids),
                         arrangement=amap, trace=res.trace, provenance={"seed": 0})


@pytest.mark.slow
def test_a_small_gallery_is_valid_end_to_end(tmp_path):
    from designgallery.gallery import read_gallery
    build_small_gallery(tmp_path)
    g = read_gallery(tmp_path)
    assert len(g) == 12 and g.arrangement["kind"] == "map"
    e = g.entry(g.ids[0])
    assert set(e["media"]) >= {"thumb", "full", "animation"} and "rod lengths (m)" in e["detail"]
    assert g.system["media_kinds"] == ["thumb", "full", "animation"]
