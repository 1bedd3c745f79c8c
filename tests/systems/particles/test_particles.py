"""The particle-system system (paper §4.3): physics against analytic truth, subsampling
against the full simulation, reproducibility, media."""
from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

import designgallery as dg
from designgallery.media import read_animation_frames
from designgallery.systems.particles import ParticleSystem, compile_surfaces
# kernel-internal: the engine's compiled tracer and statistic sums, checked particle by particle
from designgallery.systems.particles import _engine as E, _stats

ORIGIN = np.array([0.0, 0.0, 1.0])


def _row(surf, **kw):
    vals = {"speed": 10.0, "speed_sd": 0.0, "lateral_sd": 0.0, "accel_x": 0.0, "accel_y": 0.0,
            "accel_z": 0.0, "rate": 10.0, "lifetime": 100.0, "resilience": 0.5, "friction": 0.0,
            "seed": 3}
    normals = kw.pop("normals", {})
    vals.update(kw)
    p = np.zeros(E.NP_BASE + 3 * surf.n_groups)
    for i, n in enumerate(E.PARAM_NAMES):
        p[i] = vals[n]
    for g, vec in normals.items():
        j = E.NP_BASE + 3 * surf.names.index(g)
        p[j:j + 3] = vec
    return p


def _beam(direction):
    return (ORIGIN, *E.beam_basis(direction))


def test_ballistic_particles_follow_the_parabola():
    surf = compile_surfaces([])
    beam = _beam([1.0, 0.5, 0.3])
    a = np.array([1.5, -2.0, -9.81])
    p = _row(surf, speed=7.0, speed_sd=1.3, lateral_sd=0.8, accel_x=a[0], accel_y=a[1], accel_z=a[2],
             rate=37.3, lifetime=10.0)
    dt = 0.05
    ks = np.arange(0, 60, 3)
    js = np.array([40, 57, 80])
    pos, vel, alive = E.trace(p, beam, surf, dt, ks, js)
    o, d, b1, b2 = beam
    z = E.normals(3, ks)
    v0 = (7.0 + 1.3 * z[:, :1]) * d + 0.8 * (z[:, 1:2] * b1 + z[:, 2:3] * b2)
    for i, j in enumerate(js):
        t = j * dt - ks / 37.3
        ok = t >= 0
        assert np.array_equal(alive[i], ok)
        expect = o + v0 * t[:, None] + 0.5 * a * t[:, None] ** 2
        np.testing.assert_allclose(pos[i][ok], expect[ok], rtol=0, atol=1e-9)
        np.testing.assert_allclose(vel[i][ok], (v0 + a * t[:, None])[ok], rtol=0, atol=1e-9)


def test_emitted_velocities_have_the_requested_mean_and_spread():
    z = E.normals(11, np.arange(200_000))
    assert np.all(np.abs(z.mean(axis=0)) < 5 / np.sqrt(len(z)))
    np.testing.assert_allclose(z.std(axis=0), 1.0, atol=5 / np.sqrt(2 * len(z)))
    assert abs(np.corrcoef(z.T)[0, 1]) < 5 / np.sqrt(len(z))


@pytest.mark.parametrize("e,mu", [(0.5, 0.0), (0.8, 0.2), (0.3, 0.6), (0.5, 5.0)])
def test_bounce_off_a_plane_restitution_and_coulomb_friction(e, mu):
    surf = compile_surfaces([{"name": "floor", "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}])
    beam = _beam([1.0, 0.0, -1.0])
    p = _row(surf, speed=10.0, resilience=e, friction=mu)
    dt = 0.01
    pos, vel, alive = E.trace(p, beam, surf, dt, [0], [30])
    u = 10 / np.sqrt(2)                       # incoming normal and tangential speeds
    t_hit = 1.0 / u
    vt_out = max(0.0, u - mu * (1 + e) * u)   # Coulomb: tangential impulse ≤ μ × normal impulse
    v_out = np.array([vt_out, 0.0, e * u])
    np.testing.assert_allclose(vel[0, 0], v_out, atol=1e-9)
    hit = np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(pos[0, 0], hit + v_out * (0.30 - t_hit), atol=1e-6)


def test_bounce_with_gravity_scales_the_impact_normal_speed():
    surf = compile_surfaces([{"name": "floor", "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}])
    beam = _beam([1.0, 0.0, 0.5])
    g = -9.81
    p = _row(surf, speed=6.0, accel_z=g, resilience=0.7, friction=0.1)
    d = beam[1]
    v0 = 6.0 * d
    # first impact: 1 + v0z t + g t²/2 = 0
    t1 = (-v0[2] - np.sqrt(v0[2] ** 2 - 2 * g)) / g
    vin = v0 + np.array([0, 0, g]) * t1
    u, vt = -vin[2], vin[0]
    vout = np.array([vt - 0.1 * 1.7 * u, 0.0, 0.7 * u])
    dt = 0.02
    j = int(np.ceil(t1 / dt)) + 1                 # one step after the impact
    pos, vel, _ = E.trace(p, beam, surf, dt, [0], [j])
    s = j * dt - t1
    np.testing.assert_allclose(vel[0, 0], vout + np.array([0, 0, g]) * s, atol=1e-9)
    np.testing.assert_allclose(pos[0, 0], np.array([v0[0] * t1, 0, 0]) + vout * s
                               + 0.5 * np.array([0, 0, g]) * s ** 2, atol=1e-6)


def test_triangles_are_hit_inside_and_missed_outside():
    surf = compile_surfaces([{"name": "wall", "kind": "quad",
                              "corners": [[2, -1, 0], [2, 1, 0], [2, 1, 2], [2, -1, 2]]}])
    p = _row(surf, speed=4.0, resilience=1.0)
    inside = E.trace(p, _beam([1.0, 0.0, 0.0]), surf, 0.1, [0], [10])[1][0, 0]
    np.testing.assert_allclose(inside, [-4.0, 0.0, 0.0], atol=1e-9)     # straight back
    miss = E.trace(p, _beam([1.0, 0.0, 0.6]), surf, 0.1, [0], [10])[1][0, 0]   # passes over the top
    np.testing.assert_allclose(miss, 4.0 * np.array([1.0, 0.0, 0.6]) / np.linalg.norm([1, 0, 0.6]), atol=1e-9)


def test_perturbed_normal_tilts_the_bounce():
    surf = compile_surfaces([{"name": "floor", "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}])
    p = _row(surf, speed=10.0, resilience=1.0, normals={"floor": [0.0, 0.4, 0.0]})
    v = E.trace(p, _beam([1.0, 0.0, -1.0]), surf, 0.01, [0], [30])[1][0, 0]
    vin = 10 / np.sqrt(2) * np.array([1.0, 0, -1.0])
    nb = np.array([0, 0.4, 1.0]) / np.linalg.norm([0, 0.4, 1.0])
    np.testing.assert_allclose(v, vin - 2 * (vin @ nb) * nb, atol=1e-9)   # elastic reflection about n_b


def test_sliding_particle_decelerates_by_kinetic_friction():
    surf = compile_surfaces([{"name": "floor", "kind": "plane", "point": [0, 0, -1], "normal": [0, 0, 1]}])
    beam = _beam([1.0, 0.0, 0.0])
    p = _row(surf, speed=5.0, accel_z=-10.0, resilience=0.0, friction=0.2)
    dt = 0.01
    t_land = np.sqrt(2 * 2.0 / 10)                # falls 2 m (origin z = 1, floor z = -1)
    js = np.array([70, 100, 150])
    vel = E.trace(p, beam, surf, dt, [0], js)[1][:, 0]
    # landing with e = 0: tangential speed 5 − μ·u (u = g t_land), then μ g deceleration
    v_land = 5.0 - 0.2 * 10 * t_land
    expect = np.maximum(v_land - 0.2 * 10 * (js * dt - t_land), 0)
    np.testing.assert_allclose(vel[:, 0], expect, atol=0.02 * 5.0)
    assert np.all(np.abs(vel[:, 2]) < 1e-6)


def test_particle_counts_follow_rate_and_lifetime():
    surf = compile_surfaces([])
    beam = _beam([1.0, 0.0, 0.0])
    dt = 4.0 / 96
    js = np.array([12, 48, 96])
    for rate, life in [(1234.567, 0.777), (333.3, 2.5), (52.1, 8.1)]:
        P = _row(surf, rate=rate, lifetime=life)[None]
        sums = E.stats_sums(P, beam, surf, dt, js, 1)
        for i, j in enumerate(js):
            t = j * dt
            k_new = np.floor(rate * t)                       # youngest alive: born at k/rate ≤ t
            k_old = np.floor(rate * (t - life)) + 1 if t >= life else 0   # oldest: k/rate > t − L
            assert sums[0, i, 0] == k_new - k_old + 1, (rate, life, t)
        # the subsample counts every 500th of them
        sub = E.stats_sums(P, beam, surf, dt, js, 500)[0, :, 0]
        assert np.all(np.abs(500 * sub - sums[0, :, 0]) <= 500)


def test_subsampled_statistics_match_the_full_simulation():
    system = ParticleSystem(seed=5)
    X = system.space.sample(4, rng=2)
    P = system.params(X)
    full = system.measures(X, stride=1)       # (b, 2, 6)
    sub = system.measures(X, stride=500)
    for b in range(len(X)):
        p = P[b]
        n_all = E.n_emitted(p[E.I_RATE], system.duration)
        pos, vel, alive = E.trace(p, system.beam, system.surf, system.dt, np.arange(n_all), system.js)
        # a second route to the full sums (numpy on traced states) agrees with the kernel's
        m_np = _stats.measures(_stats.sums_from_states(pos, vel, alive, system.origin, system.beam[1]), 1)[0]
        np.testing.assert_allclose(full[b], m_np, rtol=1e-9, atol=1e-9)
        # and the stride-500 kernel sees exactly particles 0, 500, 1000, … of the full run
        s500 = _stats.sums_from_states(pos[:, ::500], vel[:, ::500], alive[:, ::500], system.origin,
                                       system.beam[1])
        np.testing.assert_allclose(sub[b], _stats.measures(s500, 500)[0], rtol=1e-9, atol=1e-9)
        for i in range(2):
            a = alive[i]
            r = np.linalg.norm(pos[i][a] - system.origin, axis=1)
            n_sub = sub[b, i, 0] / 500
            assert abs(sub[b, i, 0] - full[b, i, 0]) <= 500
            se = max(r.std(), 1e-9) / np.sqrt(n_sub)
            assert abs(sub[b, i, 1] - full[b, i, 1]) < 5 * se              # mean distance
            assert abs(sub[b, i, 2] - full[b, i, 2]) < 5 * r.std() / np.sqrt(2 * n_sub) + 0.1 * r.std()
            x = pos[i][a] - system.origin
            rho = np.linalg.norm(x - np.outer(x @ system.beam[1], system.beam[1]), axis=1)
            assert abs(sub[b, i, 3] - full[b, i, 3]) < 5 * max(rho.std(), 1e-9) / np.sqrt(n_sub)
            v = vel[i][a]
            se_v = np.sqrt((v.var(axis=0)).sum() / n_sub)
            assert abs(sub[b, i, 4] - full[b, i, 4]) < 5 * se_v + 1e-9     # |mean velocity|


def test_output_vector_shape_logs_and_batch_independence():
    system = dg.system("particles")
    assert system.d_out == 12 and len(system.output_names) == 12
    X = system.space.sample(5, rng=1)
    Y = system.map(X)
    assert Y.shape == (5, 12) and np.all(np.isfinite(Y))
    np.testing.assert_array_equal(Y[3], system.map(X[3:4])[0])
    big = np.concatenate([X, system.space.sample(E.PARALLEL_MIN, rng=2)])   # the threaded kernel
    np.testing.assert_array_equal(system.map(big)[:5], Y)
    m = system.measures(X)
    np.testing.assert_allclose(Y[:, 0], np.log1p(m[:, 0, 0]))
    np.testing.assert_allclose(Y[:, 3], m[:, 0, 3])          # the spread is not logged
    np.testing.assert_allclose(Y[:, 11], np.log1p(m[:, 1, 5]))
    system2 = pickle.loads(pickle.dumps(system))
    np.testing.assert_array_equal(system2.map(X), Y)


def test_default_space_is_a_neighbourhood_of_the_draft():
    system = ParticleSystem(neighbourhood=0.1)
    draft = np.array([[system.draft[n] for n in system.space.names]])
    assert system.space.contains(draft).all()
    assert system.space["rate"].low < 20_000 < system.space["rate"].high
    assert system.space["rate"].high / system.space["rate"].low < 400 ** 0.2 + 1e-9
    s2 = ParticleSystem(controls=["speed", {"name": "lifetime", "low": 1.0, "high": 2.0}])
    assert s2.space.names == ["speed", "lifetime"]
    assert s2.defaults["n"] == 256 and s2.defaults["method"] == "packing"
    assert s2.defaults["arrangement"] == "map"


def test_bad_options_get_one_clear_error():
    with pytest.raises(ValueError, match="unknown control 'sped'"):
        ParticleSystem(controls=["sped"])
    with pytest.raises(ValueError, match="steps must be an even"):
        ParticleSystem(steps=95)
    with pytest.raises(ValueError, match="surface 0 .*'normal'"):
        ParticleSystem(surfaces=[{"name": "x", "kind": "plane", "point": [0, 0, 0]}])
    with pytest.raises(ValueError, match="unknown kind"):
        ParticleSystem(surfaces=[{"name": "x", "kind": "sphere"}])
    with pytest.raises(ValueError, match="draft has unknown control"):
        ParticleSystem(draft={"colour": 1})
    with pytest.raises(ValueError, match=r"controls\[0\] \(rate\) needs 500 <= low"):
        ParticleSystem(controls=[{"name": "rate", "low": 0, "high": 1000}])
    with pytest.raises(ValueError, match="draft lifetime must be a finite positive"):
        ParticleSystem(draft={"lifetime": 0})
    with pytest.raises(ValueError, match="fps must be a positive"):
        ParticleSystem(fps=0)


def test_same_seed_same_animation_and_media(tmp_path):
    kw = dict(duration=2.0, steps=48, size=(64, 48), fps=6, draft={"rate": 4000.0})
    system = ParticleSystem(**kw, still_time=1.5, still_size=(80, 60))
    X = system.space.sample(2, rng=4)
    a = system.frames(X)
    np.testing.assert_array_equal(a, system.frames(X))
    other = ParticleSystem(**kw, seed=9).frames(X)
    assert not np.array_equal(a, other)
    recs = system.render(X, tmp_path / "media", ["e0", "e1"])
    assert recs[0]["thumb"] == "media/e0.thumb.png" and recs[1]["full"] == "media/e1.full.png"
    anim = recs[0]["animation"]
    assert anim["path"] == "media/e0.anim.png" and anim["frames"] == 12 and anim["fps"] == 6.0
    frames = read_animation_frames(tmp_path / anim["path"], anim)
    np.testing.assert_array_equal(frames, a[0])
    from PIL import Image
    thumb = np.asarray(Image.open(tmp_path / recs[0]["thumb"]))
    np.testing.assert_array_equal(thumb, a[0, 5])          # the midway frame (t = 1 s)
    assert thumb.shape == (48, 64, 3) and thumb.max() > 100  # something glows
    json.dumps(recs)
    # rendering again gives byte-identical files
    system.render(X, tmp_path / "again", ["e0", "e1"])
    assert (tmp_path / "again/e0.anim.png").read_bytes() == (tmp_path / "media/e0.anim.png").read_bytes()


# -- in the viewer ------------------------------------------------------------------------------
@pytest.mark.browser
def test_viewer_plays_a_particle_animation_in_a_slot(tmp_path, page, serve_gallery):
    from _browser import assert_animation_plays
    from designgallery.gallery import Gallery, make_entries

    system = ParticleSystem(duration=2.0, steps=48, size=(64, 48), fps=6, draft={"rate": 4000.0})
    X = system.space.sample(6, rng=0)
    Y = system.map(X)
    ids = [f"p{i}" for i in range(len(X))]
    folder = tmp_path / "g"
    recs = system.render(X, folder / "media", ids)
    Gallery.write(folder, title="particles", system=system, entries=make_entries(system.space, X, Y, recs, ids),
                  arrangement=dg.arrange(Y, kind="map", seed=0))
    assert_animation_plays(page, serve_gallery, folder)


def test_toml_export_is_a_draft_that_reproduces_the_entry():
    import tomllib
    system = ParticleSystem(controls=["speed", "rate", "shield_nx"], seed=4)
    x = system.space.sample(1, rng=3)[0]
    suffix, data = system.export(x, "toml")
    conf = tomllib.loads(data.decode())["system"]
    again = ParticleSystem(draft=conf["draft"], seed=conf["seed"], controls=["lifetime"])
    lifetime = again.draft["lifetime"]
    np.testing.assert_array_equal(again.params([[lifetime]]), system.params(x))
    assert json.loads(system.export(x, "json")[1])["input"]["speed"] == x[0]
