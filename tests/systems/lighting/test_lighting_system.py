"""The lighting system: scenes and names, the candidate set, eq. 1 outputs, the dim-light
cutoff, media and export."""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("embreex")
pytest.importorskip("trimesh")

import designgallery as dg  # noqa: E402

REC709 = np.array([0.2126, 0.7152, 0.0722])
from designgallery.systems.lighting import LightingSystem, load_scene, select_faces  # noqa: E402
from designgallery.metrics import MultiResolution, default_level_weights  # noqa: E402


# -- an independent renderer of point lights: float64 numpy, none of the package's code -------------
#
# The lighting system's shading model for a point light (``_lights`` and ``_render`` docstrings):
# irradiance E = I · (r0 / r)^k · cos θ (k = 0, 1, 2 for no, linear, quadratic falloff; θ at the
# surface, whose normal faces the eye), zero where the light is behind the surface or a shadow ray
# to it is blocked; a Lambertian surface's radiance is colour · albedo · E / π. Pixels are
# pinhole rays through the pixel centres, row-major from the top-left.

from _raycast import Triangles as _Triangles  # noqa: E402


def _pinhole(right, up, back, vfov_deg, width, height, shift=(0.0, 0.0)):
    """Unit ray directions of an OpenGL-style camera (looks down −back, +up is up), vertical
    field of view ``vfov_deg``, through the pixel centres (moved by ``shift`` pixels)."""
    tan = np.tan(np.radians(vfov_deg) / 2)
    x = ((np.arange(width) + 0.5 + shift[0]) / width * 2 - 1) * tan * width / height
    y = -((np.arange(height) + 0.5 + shift[1]) / height * 2 - 1) * tan
    X, Y = np.meshgrid(x, y)
    d = (X[..., None] * np.asarray(right) + Y[..., None] * np.asarray(up) - np.asarray(back)).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _point_light_images(tris, albedo, eye, axes, vfov, width, height, lights, r0):
    """Radiance ``(m, h·w, 3)`` of point lights ``(position, intensity, k, shadows, colour)``, and
    per light the pixels whose answer is unambiguous (``robust``: rays moved by 2 % of a pixel
    hit the same plane, or miss alike; shadow rays leaving 1e-5 and 1e-3 of the scene's diagonal
    off the surface — either side of the system's offset, 1e-4 — and going to six points 0.1 % of
    the diagonal around the light all agree) and those where the light faces the surface but is
    blocked (``shadowed``)."""
    tris = np.asarray(tris, float)
    caster = _Triangles(tris)
    fn = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    size = np.ptp(tris.reshape(-1, 3), axis=0)
    diag = np.linalg.norm(size)
    eye = np.asarray(eye, float)
    d = _pinhole(*axes, vfov, width, height)
    t, f = caster.cast(eye, d)
    hit = f >= 0
    robust = np.ones(len(d), bool)
    for shift in [(0.02, 0), (-0.02, 0), (0, 0.02), (0, -0.02)]:
        tj, fj = caster.cast(eye, _pinhole(*axes, vfov, width, height, shift))
        same_plane = ((np.abs(np.einsum("ij,ij->i", fn[fj], fn[f])) > 1 - 1e-9)
                      & (np.abs(np.where(fj >= 0, tj, 0.0) - np.where(hit, t, 0.0)) < 1e-2 * diag))
        robust &= np.where(hit, (fj >= 0) & same_plane, fj < 0)
    P = eye + np.where(hit, t, 0.0)[:, None] * d
    N = np.where((np.einsum("ij,ij->i", fn[f], d) > 0)[:, None], -fn[f], fn[f])
    A = np.where(hit[:, None], np.asarray(albedo, float)[f], 0.0)
    imgs, rob, shadowed, seen = [], [], [], {}
    for pos, intensity, k, shadows, colour in lights:
        pos = np.asarray(pos, float)
        w = pos - P
        r = np.linalg.norm(w, axis=1)
        E = np.where(hit, intensity * (r0 / r) ** k * np.maximum(np.einsum("ij,ij->i", N, w) / r, 0.0), 0.0)
        visible, ok = np.ones(len(d), bool), robust.copy()
        if shadows:
            key = pos.tobytes()
            if key not in seen:
                i = np.flatnonzero(hit)
                answers = []
                for off in (1e-5, 1e-3):
                    o = P[i] + off * diag * N[i]
                    for dl in [np.zeros(3)] + [s * 1e-3 * diag * e for e in np.eye(3) for s in (1, -1)]:
                        answers.append(np.isfinite(caster.cast(o, pos + dl - o, 1.0)[0]))
                answers = np.array(answers)
                vis, agree = np.ones(len(d), bool), np.ones(len(d), bool)
                vis[i], agree[i] = ~answers[0], answers.all(0) | ~answers.any(0)
                seen[key] = vis, agree
            visible, agree = seen[key]
            ok &= agree | (E == 0)
        imgs.append((E * visible)[:, None] * A * np.asarray(colour, float) / np.pi)
        rob.append(ok)
        shadowed.append((E > 0) & ~visible)
    return np.array(imgs), np.array(rob), np.array(shadowed), hit


def _check_point_lights(s, X, tris, albedo, eye, axes, vfov):
    """The system's supersampled thumbnail G-buffer images and its eq. 1 output vectors' finest
    level (the thumbnail's luminance, f(1) = 1) for point lights X, against the independent render
    at every pixel it decides unambiguously."""
    tw, th = s.THUMB
    ss = s.supersample
    w, h = tw * ss, th * ss
    tris = np.asarray(tris, float)
    r0 = np.linalg.norm(np.ptp(tris.reshape(-1, 3), axis=0)) / 4        # default: a quarter of the diagonal
    lights = []
    for x in X:
        t = s.types[int(x[6])]
        assert t.kind == "point"
        lights.append((x[:3], t.intensity, {"none": 0, "linear": 1, "quadratic": 2}[t.falloff], t.shadows, t.colour))
    want, robust, shadowed, hit = _point_light_images(tris, albedo, eye, axes, vfov, w, h, lights, r0)
    # The independent render decides nearly every pixel, misses, light and shadow among them.
    assert np.all(robust.mean(1) > 0.95)
    assert (shadowed & robust).sum(1).max() > 20
    assert (hit.mean() < 1) and np.all((robust & (want.max(-1) > 0)).sum(1) > 100)
    # Tolerance: the system shades in float64 and stores float32 (6e-8); its hit points come from
    # Embree's float32 ray casting, which moves radiance by a few 1e-6 relative (rtol 1e-4), and at
    # grazing incidence cos θ by ~1e-6 absolute (atol 1e-5 of the image's brightest value).
    got = s.images(X, w, h).reshape(len(X), -1, 3)
    for j in range(len(X)):
        assert np.allclose(got[j][robust[j]], want[j][robust[j]], rtol=1e-4, atol=1e-5 * want[j].max()), j
    # eq. 1's finest level is the luminance of the 2 × 2 box-filtered thumbnail as shown: each
    # channel clipped at the exposure's full white
    Y = s.map(X)[:, :tw * th].reshape(len(X), th, tw)
    thumb = np.minimum(want.reshape(len(X), th, ss, tw, ss, 3).mean(axis=(2, 4)), 1.0 / s.exposure) @ REC709
    ok = robust.reshape(len(X), th, ss, tw, ss).all(axis=(2, 4))
    assert np.all(ok.mean(axis=(1, 2)) > 0.9)
    for j in range(len(X)):
        assert np.allclose(Y[j][ok[j]], thumb[j][ok[j]], rtol=1e-4, atol=1e-5 * thumb[j].max()), j


@pytest.fixture(scope="module")
def room():
    return LightingSystem(positions=6)


def test_registered_and_palette_flag():
    s = dg.system("lighting", positions=2)
    assert isinstance(s, LightingSystem) and s.palette is True
    assert s.metric == "manhattan" and s.scale is None
    d = s.defaults
    assert d["method"] == "selection" and d["candidates"] is True and d["arrangement"] == "hierarchy"
    assert (d["branching"], d["height"]) == (8, 3)
    assert LightingSystem(positions=500).defaults["n"] == 584
    assert LightingSystem(positions=500).defaults["samples"] == 4000


def _room_box(scene):
    """The demo room's half width W, height H and back and front wall z (Z0, Z1), read off its
    bounds: the floor is at y = 0, the walls enclose the figures."""
    (x0, y0, z0), (x1, y1, z1) = scene.bounds
    assert x0 == -x1 and y0 == 0
    return x1, y1, z0, z1


def test_candidates_lie_on_hooks_aim_at_targets(room):
    X = room.candidates()
    T = len(room.types)
    assert X.shape == (6 * T, 7)
    assert np.array_equal(X, room.candidates()) and not np.array_equal(X, room.candidates(seed=1))
    assert np.all(room.space.contains(X))
    assert np.array_equal(X[:, 6], np.tile(np.arange(T), 6))
    # Each point/spot light is the hook offset away from one of the room's six hook planes.
    W, H, Z0, Z1 = _room_box(room.scene)
    P = X[[t.kind != "area" for t in (room.types[int(i)] for i in X[:, 6])], :3]
    d = np.stack([P[:, 1], H - P[:, 1], W - P[:, 0], W + P[:, 0], P[:, 2] - Z0, Z1 - P[:, 2]])
    assert np.all(d > 0)
    assert np.all(np.isclose(d, room.hook_offset, atol=1e-9).any(axis=0))
    # Aim points lie on a target part (figures or the back wall): the closest face is one.
    import trimesh
    sc = room.scene
    mesh = trimesh.Trimesh(sc.vertices, sc.faces, process=False)
    _, dist, tri = trimesh.proximity.closest_point(mesh, X[:, 3:6])
    assert np.all(dist < 1e-6) and np.all(room.target_mask[tri])


def test_map_is_eq1_and_batch_independent(room):
    X = room.candidates()[:16]
    Y = room.map(X)
    # d_out is the eq. 1 vector's length: the pixels of every pyramid level, ρ = 1, 1/16, 1/256,
    # each a 4 × 4 box filter of the previous one (a partial block at an edge still counts)
    tw, th = room.THUMB
    assert (tw, th) == (32, 25)
    n, (h, w) = 0, (th, tw)
    for _ in range(3):
        n += h * w
        h, w = -(-h // 4), -(-w // 4)
    assert n == 32 * 25 + 8 * 7 + 2 * 2
    assert room.d_out == n == len(room.output_names) and Y.shape == (16, n)
    assert MultiResolution(levels=3)(np.zeros((1, th, tw))).shape == (1, n)
    assert np.allclose(room.map(X[5:9]), Y[5:9], rtol=1e-6, atol=1e-9)
    # Direct eq. 1 on the thumbnails as shown (each linear channel clipped at full white, 1 /
    # exposure): Σ_ρ f(ρ) Σ_xy |Y_q − Y_r|.
    linear = room.images(X, 32, 25, room.supersample)
    white = 1.0 / room.exposure
    assert (linear > white).any(axis=(1, 2, 3)).sum() >= 2      # the clip is exercised
    thumbs = np.minimum(linear, white) @ REC709
    f = default_level_weights(3)                      # f(ρ) for ρ = 1, 1/16, 1/256

    def levels(img):
        out = [img]
        for _ in range(2):
            h, w = out[-1].shape
            pad = np.full((-(-h // 4) * 4, -(-w // 4) * 4), np.nan)
            pad[:h, :w] = out[-1]
            out.append(np.nanmean(pad.reshape(pad.shape[0] // 4, 4, pad.shape[1] // 4, 4), axis=(1, 3)))
        return out

    for q, r in [(0, 1), (2, 9), (3, 15)]:
        direct = sum(fw * np.abs(a - b).sum() for fw, a, b in zip(f, levels(thumbs[q]), levels(thumbs[r])))
        assert np.isclose(np.abs(Y[q] - Y[r]).sum(), direct, rtol=1e-5)


def test_mean_luminance_and_dim_light_cutoff(room):
    X = room.candidates()[:16]
    Y = room.map(X)
    thumbs = np.minimum(room.images(X, 32, 25, room.supersample), 1.0 / room.exposure) @ REC709
    assert np.allclose(room.mean_luminance(Y), thumbs.mean(axis=(1, 2)), rtol=1e-5)
    m = thumbs.mean(axis=(1, 2))
    drop = room.reject(Y)
    white = 1.0 / room.exposure                       # the luminance shown as full white
    assert np.array_equal(drop, m < 0.02 * white)
    assert np.array_equal(room.reject(Y[:5]), drop[:5])   # a row's fate does not depend on its batch
    Yd = Y.copy()
    Yd[3] *= 0.001
    assert room.reject(Yd)[3]
    Yd[4] = np.nan
    assert room.reject(Yd)[4]


def test_hot_spots_are_clipped_at_white_and_the_linear_vector_stays_available(room):
    # A point light slid along the ray to its aim point on a target surface: its hot spot
    # grows as 1/r² in linear light, but the thumbnail as shown stops at full white.
    linear = LightingSystem(positions=6, clip_white=False)
    assert linear.exposure == room.exposure
    x = room.candidates()[0]
    assert room.types[int(x[6])].kind == "point"
    X = np.repeat(x[None], 4, axis=0)
    X[:, :3] = x[3:6] + np.array([1.0, 0.3, 0.1, 0.03])[:, None] * (x[:3] - x[3:6])
    Yc, Yl = room.map(X), linear.map(X)
    white = 1.0 / room.exposure
    tw, th = room.THUMB
    assert Yl[0, :tw * th].max() < white and np.allclose(Yc[0], Yl[0], rtol=1e-6)  # nothing to clip
    assert Yl[1:, :tw * th].max(axis=1).min() > 5 * white                        # hot spots in linear light
    assert np.all(Yc[:, :tw * th] <= white * (1 + 1e-6))                         # shown: never past white
    assert np.all(Yc <= Yl + 1e-6 * white)
    with pytest.raises(ValueError, match="clip_white"):
        LightingSystem(positions=6, clip_white="yes")


def test_outside_space_gives_nan_row(room):
    X = room.candidates()[:2].copy()
    X[1, 0] = 1e6
    Y = room.map(X)
    assert np.all(np.isfinite(Y[0])) and np.all(np.isnan(Y[1]))
    with pytest.raises(ValueError, match=r"\(b, 7\)"):
        room.map(np.zeros((2, 3)))


def test_unmatched_hook_name_lists_scene_names():
    with pytest.raises(ValueError) as e:
        LightingSystem(hooks=["floor", "chandelier*"], positions=2)
    msg = str(e.value)
    assert "chandelier*" in msg and "wall_back" in msg and "figure_ball" in msg
    with pytest.raises(ValueError, match="targets"):
        LightingSystem(targets=["nothing"], positions=2)


def test_glob_patterns_select_parts(room):
    sc = room.scene
    m = select_faces(sc, ["wall_*"], "hooks")
    names = {sc.parts[p].names[0] for p in np.unique(sc.face_part[m])}
    assert names == {"wall_back", "wall_front", "wall_left", "wall_right"}


def test_obj_groups_survive(tmp_path):
    obj = tmp_path / "two.obj"
    (tmp_path / "two.mtl").write_text("newmtl red # comment\nKd 0.8 0.1 0.1 # Red\nnewmtl blue\nKd 0.1 0.1 0.8\n")
    obj.write_text("mtllib two.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n"
                   "g left\nusemtl red\nf 1 2 3 4\ng right\nusemtl blue\nf -1 -4 -3\n")
    sc = load_scene(obj)
    assert sc.names == ["blue", "left", "red", "right"]
    assert len(sc.faces) == 3
    assert np.allclose(sc.face_albedo()[0], [0.8, 0.1, 0.1]) and np.allclose(sc.face_albedo()[2], [0.1, 0.1, 0.8])
    assert select_faces(sc, ["right"], "hooks").sum() == 1
    assert np.array_equal(sc.faces[2], [4, 1, 2])


@pytest.mark.slow
@pytest.mark.data
def test_cornell_box_groups_survive(shared_data):
    path = shared_data / "scene_cornell_box" / "mcguire" / "CornellBox-Original.obj"
    sc = load_scene(path)
    counts = {"floor": 1, "ceiling": 1, "backWall": 1, "leftWall": 1, "rightWall": 1, "shortBox": 6, "tallBox": 6,
              "light": 1}
    for name, polys in counts.items():
        assert select_faces(sc, [name], "hooks").sum() == 2 * polys      # quads → 2 triangles
    assert np.allclose(sc.face_albedo()[select_faces(sc, ["leftWall"], "x")][0], [0.63, 0.065, 0.05])
    eye, target, fov = np.array([0, 1, 3.4]), np.array([0, 1, 0]), 39.0
    s = LightingSystem(scene=str(path), hooks=["floor", "ceiling", "*Wall"], targets=["*Box"], positions=2,
                       camera={"position": eye.tolist(), "target": target.tolist(), "fov": fov})
    C = s.candidates()
    assert np.all(np.isfinite(s.map(C)))
    # The point lights of the candidate set against an independent render of the box, read from
    # the files here: OBJ polygons fan-triangulated, each face's albedo the Kd of its usemtl.
    verts, tris, kd, mtl = [], [], {}, None
    for line in path.read_text().splitlines():
        tok = line.split("#")[0].split()
        if tok and tok[0] == "v":
            verts.append([float(v) for v in tok[1:4]])
        elif tok and tok[0] == "usemtl":
            mtl = tok[1]
        elif tok and tok[0] == "f":
            idx = [int(v.split("/")[0]) for v in tok[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            tris += [([verts[idx[0]], verts[idx[k]], verts[idx[k + 1]]], mtl) for k in range(1, len(idx) - 1)]
    for line in path.with_suffix(".mtl").read_text().splitlines():
        tok = line.split("#")[0].split()
        if tok and tok[0] == "newmtl":
            mtl = tok[1]
        elif tok and tok[0] == "Kd":
            kd[mtl] = [float(v) for v in tok[1:4]]
    back = (eye - target) / np.linalg.norm(eye - target)
    right = np.cross([0, 1, 0], back)
    right /= np.linalg.norm(right)
    X = C[[s.types[int(t)].kind == "point" for t in C[:, 6]]]
    assert len(X) == 6
    _check_point_lights(s, X, [t for t, _ in tris], [kd[m] for _, m in tris], eye, (right, np.cross(back, right), back),
                        fov)


def test_gltf_export_round_trips(room, tmp_path):
    import pygltflib
    X = room.candidates()[:8]
    suffix, data = room.export(X, "gltf")
    assert suffix == ".gltf"
    (tmp_path / "l.gltf").write_bytes(data)
    g = pygltflib.GLTF2().load(str(tmp_path / "l.gltf"))
    assert "KHR_lights_punctual" in g.extensionsUsed
    lights = g.extensions["KHR_lights_punctual"]["lights"]
    nodes = [n for n in g.nodes if n.extensions and "KHR_lights_punctual" in n.extensions]
    assert len(lights) == len(nodes) == 8
    from scipy.spatial.transform import Rotation
    for x, node in zip(X, nodes):
        t = room.types[int(x[6])]
        light = lights[node.extensions["KHR_lights_punctual"]["light"]]
        assert np.allclose(node.translation, x[:3])
        d = (x[3:6] - x[:3]) / np.linalg.norm(x[3:6] - x[:3])
        assert np.allclose(Rotation.from_quat(node.rotation).apply([0, 0, -1]), d, atol=1e-9)
        assert light["type"] == ("point" if t.kind == "point" else "spot")
        assert light["extras"]["kind"] == t.kind
        assert np.isclose(light["intensity"], t.intensity * room.r0 ** 2)
        if t.kind == "spot":
            assert np.isclose(light["spot"]["outerConeAngle"], np.radians(t.beam / 2))
    cam = [n for n in g.nodes if n.camera is not None][0]
    assert np.allclose(cam.translation, room.camera.position)
    assert np.allclose(Rotation.from_quat(cam.rotation).apply([0, 0, -1]), room.camera.forward, atol=1e-9)


def test_json_export(room):
    X = room.candidates()[:3]
    suffix, data = room.export(X, "json")
    rec = json.loads(data)
    assert suffix == ".json" and len(rec["lights"]) == 3
    L = rec["lights"][1]
    assert set(L) >= {"position", "direction", "type", "intensity", "colour"}
    assert np.allclose(L["position"], X[1, :3]) and L["type"] == room.types[1].name
    with pytest.raises(ValueError, match="gltf"):
        room.export(X, "fbx")


def test_render_writes_media(room, tmp_path):
    from designgallery.media import read_linear
    from PIL import Image
    X = room.candidates()[:2]
    media = tmp_path / "media"
    recs = room.render(X, media, ["e0000", "e0001"])
    r = recs[1]
    assert r["linear"] == {"path": "media/e0001.full.f16.gz", "width": 512, "height": 400}
    lin = read_linear(tmp_path / r["linear"]["path"], 512, 400)
    assert lin.max() > 0
    assert Image.open(tmp_path / r["medium"]).size == (128, 100)
    assert Image.open(tmp_path / r["thumb"]).size == (32, 25)
    assert Image.open(tmp_path / r["full"]).size == (512, 400)
    # The full-size image is the same light as the thumbnail the output vector saw.
    small = room.images(X[1:2], 32, 25, 16)[0] * room.exposure   # linear media are scaled by the exposure
    assert r["detail"]["exposure"] == pytest.approx(room.exposure)
    assert np.allclose(lin.reshape(25, 16, 32, 16, 3).mean(axis=(1, 3)), small, rtol=0.02, atol=1e-3)


def test_render_keeps_each_light_with_its_id(room, tmp_path):
    """render() renders in its own order (by class, then position); every file and record
    still belongs to the light given with that id."""
    from PIL import Image
    from designgallery.media import read_linear, tonemap
    C = room.candidates()
    X = C[np.random.default_rng(5).choice(len(C), 12, replace=False)]
    kinds = [room.types[int(t)].kind for t in X[:, 6]]
    assert len(set(kinds)) == 3 and kinds != sorted(kinds)       # the render order differs from X's
    ids = [f"e{k:04d}" for k in range(len(X))]
    recs = room.render(X, tmp_path, ids)
    alone = room.images(X, 512, 400, full_samples=True) * room.exposure
    for k, r in enumerate(recs):
        assert r["linear"]["path"] == f"media/{ids[k]}.full.f16.gz"
        assert r["detail"]["position"] == pytest.approx(X[k, :3], abs=1e-4)
        assert r["detail"]["type"] == room.types[int(X[k, 6])].name
        lin = read_linear(tmp_path / f"{ids[k]}.full.f16.gz", 512, 400)
        assert np.allclose(lin, alone[k], rtol=2e-3, atol=1e-4)
        # the thumbnail PNG is the full image's 16 x 16 box filter, tone mapped
        thumb = np.asarray(Image.open(tmp_path / f"{ids[k]}.thumb.png")).astype(int)
        want = tonemap(alone[k].reshape(25, 16, 32, 16, 3).mean(axis=(1, 3))).astype(int)
        assert np.abs(thumb - want).max() <= 1


def test_system_pickles(room):
    import pickle
    s = pickle.loads(pickle.dumps(room))
    X = room.candidates()[:4]
    assert np.allclose(s.map(X), room.map(X))


def test_contract_kit(room):
    from designgallery.testing import check_system
    passed = check_system(room, n=4)
    assert "determinism" in passed and "media" in passed


def test_gltf_scene_names_material_and_camera(tmp_path):
    import trimesh
    floor = trimesh.creation.box(extents=(4, 0.1, 4))
    floor.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        name="floormat", baseColorFactor=[204, 102, 51, 255]))
    ball = trimesh.creation.icosphere(subdivisions=2)
    ball.apply_translation((0, 1.2, 0))
    ball.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        name="ballmat", baseColorFactor=[51, 153, 230, 255]))
    sc = trimesh.Scene()
    sc.add_geometry(floor, node_name="floor", geom_name="floor_mesh")
    sc.add_geometry(ball, node_name="ball", geom_name="ball_mesh")
    sc.set_camera(angles=(0.3, 0, 0), distance=8, center=(0, 0.5, 0))
    eye_to_world, fov = np.array(sc.camera_transform), float(sc.camera.fov[1])
    sc.export(tmp_path / "s.glb")
    s = LightingSystem(scene=tmp_path / "s.glb", hooks=["floor*"], targets=["ball"], positions=2)
    assert {"floor", "floor_mesh", "floormat", "ball", "ball_mesh", "ballmat"} <= set(s.scene.names)
    part = next(p for p in s.scene.parts if "floormat" in p.names)
    assert np.allclose(part.albedo, [0.8, 0.4, 0.2])
    # The file's camera looks at the centre it was set on, from the distance it was set at.
    cam = s.camera
    assert np.isclose(np.linalg.norm(cam.position - [0, 0.5, 0]), 8.0)
    assert np.allclose(cam.position + 8.0 * cam.forward, [0, 0.5, 0], atol=1e-6)
    assert np.all(np.isfinite(s.map(s.candidates())))
    # Point lights under the floor (it shadows the ball) and in front, against an independent
    # render of the meshes given to the file, seen through the camera set on it: its vertical
    # field of view, the gallery's 512:400 aspect; glTF's baseColorFactor is linear albedo.
    X = np.array([[1.0, -1.0, 1.0, 0, 0, 0, t] for t in range(3)] + [[0.5, 2.5, 2.5, 0, 0, 0, t] for t in range(3)])
    assert np.all(s.space.contains(X))
    tris = np.vstack([floor.triangles, ball.triangles])
    albedo = [[0.8, 0.4, 0.2]] * len(floor.faces) + [[0.2, 0.6, 230 / 255]] * len(ball.faces)
    _check_point_lights(s, X, tris, albedo, eye_to_world[:3, 3], eye_to_world[:3, :3].T, fov)


def test_hook_positions_are_area_uniform():
    s = LightingSystem(positions=4000, types=[{"name": "p", "kind": "point"}])
    X = s.candidates()
    W, H, Z0, Z1 = _room_box(s.scene)
    areas = {"floor": 2 * W * (Z1 - Z0), "ceiling": 2 * W * (Z1 - Z0), "x": 2 * H * (Z1 - Z0), "z": 2 * 2 * W * H}
    total = sum(areas.values())
    off = s.hook_offset
    counts = {"floor": np.isclose(X[:, 1], off).sum(), "ceiling": np.isclose(X[:, 1], H - off).sum(),
              "x": np.isclose(np.abs(X[:, 0]), W - off).sum(),
              "z": (np.isclose(X[:, 2], Z0 + off) | np.isclose(X[:, 2], Z1 - off)).sum()}
    for k, a in areas.items():
        p = a / total
        sigma = np.sqrt(len(X) * p * (1 - p))
        assert abs(counts[k] - len(X) * p) < 4 * sigma, (k, counts[k], len(X) * p)


def test_composed_scene_places_and_names_pieces(tmp_path):
    import trimesh
    trimesh.creation.box(extents=(2, 2, 2)).export(tmp_path / "cube.ply")
    obj = tmp_path / "floor.obj"
    obj.write_text("v -5 0 -5\nv 5 0 -5\nv 5 0 5\nv -5 0 5\ng ground\nf 1 4 3 2\n")
    s = LightingSystem(scene=[str(obj), {"path": str(tmp_path / "cube.ply"), "name": "statue",
                                          "fit": [[1, 0, 1], [2, 3, 2]], "albedo": [0.9, 0.1, 0.1]}],
                       hooks=["ground"], targets=["statue"], positions=3)
    m = select_faces(s.scene, ["statue"], "targets")
    v = s.scene.vertices[np.unique(s.scene.faces[m])]
    assert np.allclose(v.min(0), [1, 0, 1]) and np.allclose(v.max(0), [2, 1, 2])   # uniform scale 0.5
    assert np.allclose(s.scene.face_albedo()[m][0], [0.9, 0.1, 0.1])
    with pytest.raises(ValueError, match="unknown keys"):
        LightingSystem(scene=[{"path": str(obj), "colour": 1}], hooks=["ground"], targets=["ground"])


def test_palette_design_exports_with_slot_intensity_and_colour(room, tmp_path):
    import pygltflib
    X = room.candidates()[[1, 4]]
    design = {"system": "lighting", "exposure": 0.5, "names": room.space.names,
              "lights": [{"slot": 0, "vector": X[0].tolist(), "intensity": 2.5, "rgb": [1.2, 1.0, 0.7]},
                         {"slot": 3, "input": room.space.to_dicts(X[1:2])[0], "intensity": 0.5,
                          "rgb": [1.0, 1.0, 1.0]}]}
    (tmp_path / "lighting.json").write_text(json.dumps(design))
    suffix, data = room.export_palette(tmp_path / "lighting.json", "gltf")
    (tmp_path / "p.gltf").write_bytes(data)
    g = pygltflib.GLTF2().load(str(tmp_path / "p.gltf"))
    lights = g.extensions["KHR_lights_punctual"]["lights"]
    t0, t1 = room.types[1], room.types[4]
    assert np.isclose(lights[0]["intensity"], 2.5 * t0.intensity * room.r0 ** 2)
    assert np.allclose(lights[0]["color"], [1.2, 1.0, 0.7])
    assert np.isclose(lights[1]["intensity"], 0.5 * t1.intensity * room.r0 ** 2)
    assert np.allclose(g.nodes[1].translation, X[1, :3])
    assert np.isclose(g.asset.extras["exposure"], 0.5 * room.exposure)
    _, js = room.export_palette(design, "json")
    assert [L["type"] for L in json.loads(js)["lights"]] == [t0.name, t1.name]
    with pytest.raises(ValueError, match="lights"):
        room.export_palette({"lights": []})
