"""The lighting renderer against analytic truth (point-light irradiance, spot cones,
shadow geometry, area-light penumbrae) and the shared G-buffer against rendering from scratch."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("embreex")
pytest.importorskip("trimesh")

from designgallery.systems.lighting._camera import Camera  # noqa: E402
from designgallery.systems.lighting._lights import LightType  # noqa: E402
from designgallery.systems.lighting._gbuffer import Tracer, gbuffer  # noqa: E402
from designgallery.systems.lighting._lattice import auto_stride  # noqa: E402
from designgallery.systems.lighting._render import light_arrays, render_from_scratch, render_lights  # noqa: E402
from designgallery.systems.lighting._scene import Part, Scene  # noqa: E402

W, H = 80, 64


def plane_scene(extra=None):
    """A white Lambertian plane y = 0, |x|, |z| <= 10, optionally plus a mesh."""
    v = np.array([[-10, 0, -10], [10, 0, -10], [10, 0, 10], [-10, 0, 10]], float)
    f = np.array([[0, 2, 1], [0, 3, 2]])
    parts = [Part(("plane",), albedo=(1.0, 1.0, 1.0))]
    fp = [0, 0]
    if extra is not None:
        f = np.vstack([f, np.asarray(extra.faces) + 4])
        v = np.vstack([v, np.asarray(extra.vertices, float)])
        parts.append(Part(("box",), albedo=(0.5, 0.5, 0.5)))
        fp += [1] * len(extra.faces)
    return Scene(v, f, np.array(fp), parts, source="test")


def top_camera():
    return Camera.look_at((0.3, 6.0, 0.2), (0.0, 0.0, 0.0), up=(0, 0, -1), fov=40.0, aspect=W / H)


def plane_hits(cam):
    """Analytic camera-ray ∩ plane y = 0 for every pixel: (n, 3) points."""
    o, d = cam.rays(W, H)
    t = -o[:, 1] / d[:, 1]
    return o + t[:, None] * d


def lights(types, rows):
    return light_arrays(np.asarray(rows, float), types)


def setup(extra=None):
    scene = plane_scene(extra)
    cam = top_camera()
    tr = Tracer(scene.vertices, scene.faces)
    return scene, cam, tr, gbuffer(tr, scene, cam, W, H)


@pytest.mark.parametrize("stride", [1, 4])
@pytest.mark.parametrize("falloff,power", [("none", 0), ("linear", 1), ("quadratic", 2)])
def test_point_light_over_plane_gives_cos_over_r_power(falloff, power, stride):
    scene, cam, tr, G = setup()
    t = [LightType("p", "point", True, falloff, intensity=1.7)]
    pos = np.array([0.6, 1.5, -0.4])
    img = render_lights(tr, G, lights(t, [[*pos, 0, 0, 0, 0]]), r0=1.0, stride=stride)[0].reshape(-1, 3)
    P = plane_hits(cam)
    w = pos - P
    r = np.linalg.norm(w, axis=1)
    cos = w[:, 1] / r
    expected = 1.7 * cos / r ** power / np.pi        # albedo 1: radiance = E / π
    assert np.allclose(img[:, 0], expected, rtol=2e-4, atol=1e-7)
    assert np.allclose(img[:, 0], img[:, 2])


def test_reference_distance_scales_falloff():
    scene, cam, tr, G = setup()
    t = [LightType("p", "point", False, "quadratic")]
    L = lights(t, [[0, 2, 0, 0, 0, 0, 0]])
    a = render_lights(tr, G, L, r0=1.0)
    b = render_lights(tr, G, L, r0=2.0)
    assert np.allclose(b, 4 * a, rtol=1e-5)


@pytest.mark.parametrize("beam,penumbra", [(60.0, 0.0), (50.0, 10.0)])
def test_spot_cone_edge_lands_where_geometry_says(beam, penumbra):
    scene, cam, tr, G = setup()
    h = 2.0
    t = [LightType("s", "spot", False, "none", beam=beam, penumbra=penumbra)]
    img = render_lights(tr, G, lights(t, [[0, h, 0, 0, 0, 0, 0]]), r0=1.0)[0, :, :, 0].ravel()
    P = plane_hits(cam)
    rho = np.hypot(P[:, 0], P[:, 2])
    outer = h * np.tan(np.radians(beam / 2))
    inner = h * np.tan(np.radians(beam / 2 - penumbra))
    unshadowed = h / np.linalg.norm(P - [0, h, 0], axis=1) / np.pi   # E = cos θ, falloff none
    assert np.all(img[rho > outer * 1.02] == 0)
    full = rho < inner * 0.98
    assert full.sum() > 50
    assert np.allclose(img[full], unshadowed[full], rtol=2e-4)
    if penumbra > 0:
        edge = (rho > inner * 1.05) & (rho < outer * 0.95)
        assert edge.sum() > 10
        assert np.all((img[edge] > 0) & (img[edge] < unshadowed[edge]))


@pytest.mark.parametrize("stride", [1, 4])
def test_box_casts_the_shadow_geometry_predicts(stride):
    import trimesh
    box = trimesh.creation.box(extents=(0.5, 0.2, 0.5))
    box.apply_translation((0, 0.9, 0))               # top face at y = 1
    scene, cam, tr, G = setup(box)
    h = 2.0
    t = [LightType("p", "point", True, "none")]
    img = render_lights(tr, G, lights(t, [[0, h, 0, 0, 0, 0, 0]]), r0=1.0, stride=stride)[0, :, :, 0].ravel()
    on_plane = G.hit & (np.abs(G.P[:, 1]) < 1e-4)
    P = plane_hits(cam)
    half = 0.25 * h / (h - 1.0)                      # similar triangles: the top face's silhouette
    cheb = np.maximum(np.abs(P[:, 0]), np.abs(P[:, 2]))
    inside = on_plane & (cheb < half * 0.97)
    outside = on_plane & (cheb > half * 1.03)
    assert inside.sum() > 30 and outside.sum() > 1000
    assert np.all(img[inside] == 0)
    assert np.all(img[outside] > 0)
    # The same light with shadows off lights the shadowed region.
    t2 = [LightType("p", "point", False, "none")]
    img2 = render_lights(tr, G, lights(t2, [[0, h, 0, 0, 0, 0, 0]]), r0=1.0)[0, :, :, 0].ravel()
    assert np.all(img2[inside] > 0)


def _penumbra_fraction(size, stride=1):
    import trimesh
    box = trimesh.creation.box(extents=(0.6, 0.1, 0.6))
    box.apply_translation((0, 0.95, 0))
    scene, cam, tr, G = setup(box)
    shadowed = [LightType("a", "area", True, "none", size=size, samples=64)]
    free = [LightType("a", "area", False, "none", size=size, samples=64)]
    row = [[0, 2.0, 0, 0, 0, 0, 0]]
    a = render_lights(tr, G, lights(shadowed, row), r0=1.0, stride=stride)[0, :, :, 0].ravel()
    b = render_lights(tr, G, lights(free, row), r0=1.0, stride=stride)[0, :, :, 0].ravel()
    on_plane = G.hit & (np.abs(G.P[:, 1]) < 1e-4) & (b > 0)
    frac = a[on_plane] / b[on_plane]
    return np.mean((frac > 0.05) & (frac < 0.95)), np.mean(frac < 0.05)


@pytest.mark.parametrize("stride", [1, 4])
def test_area_light_penumbra_widens_with_size(stride):
    p_small, umbra_small = _penumbra_fraction(0.1, stride)
    p_large, umbra_large = _penumbra_fraction(0.4, stride)
    assert p_small > 0
    # Penumbra width ≈ size × (occluder-to-plane) / (light-to-occluder) = size here.
    assert p_large > 2.5 * p_small
    assert umbra_large < umbra_small


def _lambert(P, N, corners):
    """∫ cos θ_surface cos θ_emitter / r² dA over a planar polygon seen from points P with
    normals N, wholly above their horizon (Lambert's formula: half the sum over the edges
    of the angle each subtends times the normal of the plane through P and the edge)."""
    v = corners[None] - P[:, None]                            # (n, k, 3)
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    w = np.roll(v, -1, axis=1)
    c = np.cross(v, w)
    angle = np.arccos(np.clip((v * w).sum(-1), -1, 1))
    g = (c / np.linalg.norm(c, axis=-1, keepdims=True) * angle[..., None]).sum(1)
    return 0.5 * np.abs((g * N).sum(-1))


@pytest.mark.parametrize("height,aim", [(1.5, (0.9, 0.0, 0.4)), (0.35, (0.9, 0.0, 0.4)), (0.08, (0.21, 0.0, -0.095))])
def test_area_light_over_plane_gives_lamberts_polygon_irradiance(height, aim):
    """An unshadowed square emitter over a Lambertian plane, against Lambert's formula for
    the polygon's form factor (quadratic falloff: the physical one). The renderer
    integrates the emitter by Gauss–Legendre rules: two sizes away or more to a few parts
    in a thousand at worst (16 jittered samples were off by 3–9 % median here), and near
    the low lights — one almost touching the plane, where 1/r² peaks under each node
    unless they are split finer — to within 1 % overall (jittered samples: 12 %)."""
    from designgallery.systems.lighting._render import _bases
    scene, cam, tr, G = setup()
    size, pos, aim = 0.5, np.array([0.2, height, -0.1]), np.array(aim)
    t = [LightType("a", "area", False, "quadratic", size=size, intensity=1.3, samples=16)]
    img = render_lights(tr, G, lights(t, [[*pos, *aim, 0]]), r0=1.0)[0, :, :, 0].ravel()
    d = (aim - pos) / np.linalg.norm(aim - pos)
    u, v = (b[0] * size / 2 for b in _bases(d[None]))
    corners = np.array([pos - u - v, pos + u - v, pos + u + v, pos - u + v])
    P = plane_hits(cam)
    assert np.all(corners[:, 1] > 0)                           # above every point's horizon
    front = (P - pos) @ d > 0                                  # the emitter lights one side
    expected = np.where(front, 1.3 * _lambert(P, np.array([0.0, 1.0, 0.0]), corners) / size ** 2 / np.pi, 0.0)
    far = np.linalg.norm(P - pos, axis=1) > 3 * size
    assert far.sum() > 1000
    assert np.allclose(img[far], expected[far], rtol=5e-3, atol=1e-6 * expected.max())
    assert np.median(np.abs(img - expected)[far & front] / expected[far & front]) < 1e-3
    if (~far).sum():
        assert (~far).sum() > 100
        assert np.abs(img - expected)[~far].sum() < 0.01 * expected[~far].sum()


@pytest.mark.parametrize("stride", [1, 4])
def test_shared_shading_equals_rendering_each_light_from_scratch(stride):
    from designgallery.systems.lighting import LightingSystem
    s = LightingSystem(positions=4)
    X = s.candidates()                                # 4 positions × 8 types, all classes
    w, h = 40, 30
    G = s.gbuffer(w, h)
    L = light_arrays(X, s.types)
    s.tracer.rays = 0
    shared = render_lights(s.tracer, G, L, s.r0, stride=stride)
    rays_shared = s.tracer.rays
    scratch = render_from_scratch(s.tracer, s.scene, s.camera, w, h, L, s.r0, stride=stride)
    assert shared.shape == (len(X), h, w, 3) and shared.max() > 0
    assert np.allclose(shared, scratch, rtol=1e-5, atol=1e-7)
    assert s.tracer.rays - rays_shared > rays_shared  # from scratch really traced more


def test_adaptive_area_sampling_matches_tracing_every_sample():
    import trimesh
    box = trimesh.creation.box(extents=(0.6, 0.1, 0.6))
    box.apply_translation((0.2, 0.95, 0))
    scene, cam, tr, G = setup(box)
    t = [LightType("a", "area", True, "quadratic", size=0.5, samples=16)]
    L = lights(t, [[0, 2.0, 0, 0.3, 0, 0.1, 0]])
    tr.rays = 0
    full = render_lights(tr, G, L, r0=1.0, adaptive=False)
    rays_full = tr.rays
    tr.rays = 0
    fast = render_lights(tr, G, L, r0=1.0, adaptive=True)
    assert tr.rays < 0.6 * rays_full
    same = np.isclose(fast, full, rtol=1e-6, atol=1e-9).all(axis=-1)
    assert same.mean() > 0.98
    assert abs(fast.sum() - full.sum()) < 0.01 * full.sum()


def test_the_stride_is_one_below_256_pixels_so_output_vectors_trace_every_pixel():
    assert [auto_stride(w) for w in (32, 64, 128, 255)] == [1, 1, 1, 1]
    assert auto_stride(512) == 4 and auto_stride(4096) == 4


@pytest.mark.slow
def test_the_shadow_lattice_gives_hard_shadows_as_tracing_every_pixel_with_far_fewer_rays():
    """On the demo room at 256 × 200, lattice every 4 pixels: point and spot lights come out
    as tracing every pixel does (a shadow thinner than a cell could differ), for a
    fraction of the rays."""
    from designgallery.systems.lighting import LightingSystem
    s = LightingSystem(positions=6)
    X = s.candidates()
    X = X[np.array([s.types[int(t)].kind != "area" for t in X[:, 6]])]
    G = s.gbuffer(256, 200)
    L = light_arrays(X, s.types, full=True)
    s.tracer.rays = 0
    every = render_lights(s.tracer, G, L, s.r0, stride=1)
    rays_every = s.tracer.rays
    s.tracer.rays = 0
    lattice = render_lights(s.tracer, G, L, s.r0, stride=4)
    assert s.tracer.rays < 0.35 * rays_every
    diff = np.abs(lattice - every).sum(axis=-1)
    assert every.sum(axis=(1, 2, 3)).min() > 0
    same = (diff <= 1e-6 * every.max()).mean(axis=(1, 2))
    assert np.all(same > 0.995), same
    rel = diff.sum(axis=(1, 2)) / every.sum(axis=(1, 2, 3))
    assert np.all(rel < 0.005), rel


def _demo_area_lights(positions):
    """The demo room's area-light candidates of ``positions`` hook positions, at full size."""
    from designgallery.systems.lighting import LightingSystem
    s = LightingSystem(positions=positions)
    X = s.candidates()
    X = X[np.array([s.types[int(t)].kind == "area" for t in X[:, 6]])]
    return s, light_arrays(X, s.types, full=True)


def _area_against_reference(positions, width, height):
    """Area lights of the demo room rendered three ways: a converged reference (144 samples,
    every pixel traced), every pixel traced with their 16 samples, and the lattice every 4
    pixels; with the shadow rays of the last two (and the system, G-buffer and lights)."""
    import dataclasses
    s, L = _demo_area_lights(positions)
    G = s.gbuffer(width, height)
    assert np.all(L.samples == 16)
    ref = render_lights(s.tracer, G, dataclasses.replace(L, samples=np.full(L.m, 144)), s.r0, stride=1,
                        adaptive=False)
    s.tracer.rays = 0
    every = render_lights(s.tracer, G, L, s.r0, stride=1)
    rays_every = s.tracer.rays
    s.tracer.rays = 0
    lattice = render_lights(s.tracer, G, L, s.r0, stride=4)
    return ref, every, rays_every, lattice, s.tracer.rays, (s, G, L)


@pytest.mark.slow
def test_the_shadow_lattice_renders_area_lights_as_well_as_tracing_every_pixel():
    """Area lights: the lattice blends the visible fraction across penumbrae, so its image
    differs from tracing every pixel by that image's own sampling noise. Against a
    converged reference (144 samples per pixel, every one traced) its error is no worse
    than tracing every pixel with the same 16 samples, and it keeps the energy."""
    ref, every, rays_every, lattice, rays_lattice, _ = _area_against_reference(3, 160, 120)
    assert rays_lattice < 0.6 * rays_every
    total = ref.sum(axis=(1, 2, 3))
    err = lambda im: np.abs(im - ref).sum(axis=(1, 2, 3)) / total           # noqa: E731
    assert np.all(err(lattice) <= 1.25 * err(every) + 0.01), (err(lattice), err(every))
    bias = lambda im: np.abs(im.sum(axis=(1, 2, 3)) - total) / total        # noqa: E731
    assert np.all(bias(lattice) <= bias(every) + 0.02), (bias(lattice), bias(every))




def test_the_fine_level_probes_exactly_the_coarse_cells_that_cannot_be_blended():
    """The fine level (half the stride) probes the points of an area light's coarse cells
    whose corners disagree and are not all inside the penumbra within MAX_SPREAD — each
    point once, none of the coarse points — checked against a direct enumeration."""
    from designgallery.systems.lighting._lattice import MAX_SPREAD, UNPROBED, _axis, _to_refine
    rng = np.random.default_rng(3)
    W_, H_, stride = 37, 29, 4
    xs, ys, xs2, ys2 = _axis(W_, stride), _axis(H_, stride), _axis(W_, stride // 2), _axis(H_, stride // 2)
    cw, ch, cw2 = len(xs), len(ys), len(xs2)
    ng = 3
    choices = np.array([-1.0, 0.0, 1.0, 0.3, 0.5, 0.9, 0.95])
    state = rng.choice(choices, (cw * ch, ng)).astype(np.float32)
    group_area = np.array([True, False, True])
    fx, fy = np.searchsorted(xs2, xs), np.searchsorted(ys2, ys)
    state2 = np.full((cw2 * len(ys2), ng), UNPROBED, np.float32)
    coarse = (fy[:, None] * cw2 + fx[None, :]).ravel()
    state2[coarse] = state
    pf, pg = _to_refine(state, cw, fx, fy, cw2, state2.copy(), group_area, MAX_SPREAD)
    want = set()
    for g in np.flatnonzero(group_area):
        for k in range(ch - 1):
            for i in range(cw - 1):
                c = state[[k * cw + i, k * cw + i + 1, (k + 1) * cw + i, (k + 1) * cw + i + 1], g]
                lo, hi = c.min(), c.max()
                if lo == hi or (lo > 0 and hi < 1 and hi - lo <= MAX_SPREAD):
                    continue
                for y in range(fy[k], fy[k + 1] + 1):
                    for x in range(fx[i], fx[i + 1] + 1):
                        if y * cw2 + x not in set(coarse):
                            want.add((y * cw2 + x, g))
    got = list(zip(pf.tolist(), pg.tolist()))
    assert len(got) == len(set(got)) and set(got) == want and len(want) > 0


@pytest.mark.slow
def test_the_fine_level_blends_penumbra_edges_with_fewer_rays_and_no_more_error(monkeypatch):
    """Area lights on the demo room at 512 × 400 (stride 4): against a converged reference
    (144 samples per pixel) the two-level lattice's error is no worse than tracing every
    pixel with the same 16 samples, for under a fifth of its rays. And where the fine level
    blends a penumbra's edge (corners within FINE_SPREAD) instead of tracing it, it saves
    rays and is about as close to the reference on those pixels as their 16 samples would
    be (within 10 %: 8 % further on these four lights, 10 % closer on 24 gallery lights)."""
    import designgallery.systems.lighting._lattice as lattice_module
    ref, every, rays_every, lattice, rays_lattice, (s, G, L) = _area_against_reference(2, 512, 400)
    assert rays_lattice < 0.2 * rays_every
    err = lambda im: np.abs(im - ref).sum(axis=(1, 2, 3)) / ref.sum(axis=(1, 2, 3))   # noqa: E731
    assert np.all(err(lattice) <= 1.1 * err(every) + 0.002), (err(lattice), err(every))
    monkeypatch.setattr(lattice_module, "FINE_SPREAD", 0.0)         # edge cells traced per pixel
    s.tracer.rays = 0
    traced = render_lights(s.tracer, G, L, s.r0, stride=4)
    assert s.tracer.rays > 1.1 * rays_lattice
    blended = np.abs(traced - lattice).sum(axis=-1) > 0
    assert blended.sum() > 1000
    near = lambda im: np.abs(im - ref).sum(axis=-1)[blended].sum() / ref.sum(axis=-1)[blended].sum()  # noqa: E731
    assert near(lattice) <= 1.1 * near(traced), (near(lattice), near(traced))


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["area", "point/spot"])
def test_glossy_lights_shade_the_same_in_the_vector_and_the_one_node_paths(kind):
    """A whole shininess takes the vector loops (over the glossy pixels, and over a rough
    pixel's nodes); a shininess a hair above it takes the one-node-at-a-time path with
    pow(): the images agree."""
    import dataclasses
    if kind == "area":
        s, L = _demo_area_lights(3)
    else:
        from designgallery.systems.lighting import LightingSystem
        s = LightingSystem(positions=3)
        X = s.candidates()
        L = light_arrays(X[np.array([s.types[int(t)].kind != "area" for t in X[:, 6]])], s.types, full=True)
        assert {0, 1} <= set(L.cls.tolist())
    G = s.gbuffer(256, 200)
    glossy = (G.sh > 0) & (G.Ks.max(axis=1) > 0) & G.hit
    assert glossy.sum() > 500 and np.all(G.sh[glossy] == np.round(G.sh[glossy]))
    G2 = dataclasses.replace(G, sh=np.where(G.sh > 0, G.sh * (1 + 1e-9), 0.0), cache={})
    a = render_lights(s.tracer, G, L, s.r0, stride=4).reshape(L.m, -1, 3)
    b = render_lights(s.tracer, G2, L, s.r0, stride=4).reshape(L.m, -1, 3)
    spec = a[:, glossy] - render_lights(s.tracer, dataclasses.replace(G, Ks=np.zeros_like(G.Ks), cache={}), L, s.r0,
                                        stride=4).reshape(L.m, -1, 3)[:, glossy]
    assert spec.max() > 0.05 * a[:, glossy].max()          # the specular term is really there
    assert np.allclose(a, b, rtol=1e-5, atol=1e-6 * a.max())


@pytest.mark.slow
def test_the_gbuffer_writes_the_same_structure_of_arrays_copy_it_would_derive():
    """gbuffer() writes the SoA copies with the hits (over the pool); a G-buffer replaced
    otherwise derives them from its rows: both must agree, row for row."""
    import dataclasses
    from designgallery.systems.lighting import LightingSystem
    s = LightingSystem(positions=2)
    G = s.gbuffer(97, 61)                          # spans that do not divide evenly
    fresh = dataclasses.replace(G, cache={})
    assert G.hit.mean() > 0.5
    assert np.array_equal(G.soa, fresh.soa) and np.array_equal(G.soa32, fresh.soa32)
    assert np.allclose(np.linalg.norm(G.N[G.hit], axis=1), 1.0)
    assert np.array_equal(G.V, -s.camera.rays(97, 61)[1])


def test_plan_chunks_are_one_class_each_by_position_and_interleaved():
    """render() renders chunks of one class (only area lights need the fine level) in
    position order (point/spot lights at one position share rays), every light once, the
    classes interleaved so that progress advances steadily."""
    from designgallery.systems.lighting._render import plan_chunks
    rng = np.random.default_rng(4)
    cls = rng.choice([0, 1, 2], 203, p=[0.3, 0.2, 0.5])
    pos = rng.integers(0, 40, (203, 3)).astype(float)
    chunks = plan_chunks(pos, cls, 8)
    flat = np.concatenate(chunks)
    assert sorted(flat.tolist()) == list(range(203))
    for c in chunks:
        assert 1 <= len(c) <= 8 and len(set(cls[c])) == 1
    for k in range(3):                                   # within a class, in position order
        seq = flat[cls[flat] == k]
        keys = [tuple(p) for p in pos[seq]]
        assert keys == sorted(keys)
    half = np.concatenate(chunks[:len(chunks) // 2])
    for k in range(3):                                   # halfway through, every class about half done
        done = np.isin(np.flatnonzero(cls == k), half).mean()
        assert 0.3 < done < 0.7, (k, done)
    assert plan_chunks(np.zeros((0, 3)), np.zeros(0, int)) == []
