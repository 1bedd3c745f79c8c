"""Relighting a photograph (fig. 11): the proxy's illumination modulates the photograph."""
from __future__ import annotations

import socket
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("embreex")
pytest.importorskip("skimage")

from designgallery.systems.lighting import PhotoLightingSystem  # noqa: E402

F, Z0 = 400.0, 3.0
REC709 = np.array([0.2126, 0.7152, 0.0722])


from _raycast import Triangles as _Triangles  # noqa: E402


def srgb_to_linear(u8):
    """IEC 61966-2-1 decoding of 8-bit sRGB."""
    c = np.asarray(u8, float) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _point_lights_on_a_photo(tris, texture, f, cx, cy, lights, bias, thumb_pixels, white=np.inf):
    """What the 32 × 25 thumbnail's luminance may be at ``thumb_pixels`` (row-major indices)
    for point lights ``(position, LightType)`` on a proxy seen by the photo's camera (at the
    origin looking down +z, y down: pixel (u, v) along ((u − cx)/f, (v − cy)/f, 1)), its 64 × 50
    ``texture`` the albedo; 2 × 2 rays a thumbnail pixel, box-filtered.

    A ray that runs along an edge of the proxy (on a depth map's grid half the rays do) may take
    either face: every face it meets at its nearest distance counts, and the thumbnail pixel may
    be any mean of its rays' choices. Shadow rays leave at half and twice the offset ``bias`` ×
    the diagonal, and at the offset go to six points 0.1 % of the diagonal around the light; a
    pixel where they disagree is not ``robust``. E = I (r0 / r)^k cos θ, radiance texture · E / π,
    r0 a quarter of the proxy's diagonal; the thumbnail as shown, each channel of a pixel clipped
    at ``white`` before its luminance. Returns ``(m, k)`` lists of candidate values and ``(m, k)``
    robust."""
    import itertools
    caster = _Triangles(tris, block=256)
    fn = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    diag = np.linalg.norm(np.ptp(tris.reshape(-1, 3), axis=0))
    r0 = diag / 4
    ty, tx = np.divmod(np.asarray(thumb_pixels), 32)
    gy = (2 * ty[:, None] + np.array([0, 0, 1, 1])).ravel()           # the G-buffer pixels, 64 × 50
    gx = (2 * tx[:, None] + np.array([0, 1, 0, 1])).ravel()
    k = 640 // 64
    u, v = (gx + 0.5) * k - 0.5, (gy + 0.5) * k - 0.5
    d = np.stack([(u - cx) / f, (v - cy) / f, np.ones(len(u))], -1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ray, face, t = caster.hits(np.zeros(3), d, fat=1e-4)
    tmin = np.full(len(d), np.inf)
    np.minimum.at(tmin, ray, t)
    assert np.all(np.isfinite(tmin))
    keep = t <= tmin[ray] * (1 + 1e-4)
    ray, face, t = ray[keep], face[keep], t[keep]
    P = t[:, None] * d[ray]
    N = np.where((np.einsum("ij,ij->i", fn[face], d[ray]) > 0)[:, None], -fn[face], fn[face])
    A = texture[gy[ray], gx[ray]]
    values, robust, seen = [], [], {}
    variants = [(bias / 2, np.zeros(3)), (2 * bias, np.zeros(3))] + [
        (bias, sg * 1e-3 * diag * e) for e in np.eye(3) for sg in (1, -1)]
    for pos, typ in lights:
        w = pos - P
        r = np.linalg.norm(w, axis=1)
        E = typ.intensity * (r0 / r) ** {"none": 0, "linear": 1, "quadratic": 2}[typ.falloff] * np.maximum(
            np.einsum("ij,ij->i", N, w) / r, 0.0)
        agree = np.ones(len(ray), bool)
        if typ.shadows:
            if pos.tobytes() not in seen:
                o = np.concatenate([P + off * diag * N for off, _ in variants])
                to = np.concatenate([pos + dl - P - off * diag * N for off, dl in variants])
                seen[pos.tobytes()] = np.isfinite(caster.cast(o, to, 1.0)[0]).reshape(len(variants), -1)
            answers = seen[pos.tobytes()]
            agree = answers.all(0) | ~answers.any(0) | (E == 0)
            E = np.where(answers[0], 0.0, E)
        L = A * (E / np.pi)[:, None] * np.asarray(typ.colour)                  # RGB, per ray and face
        per_ray = [np.unique(L[(ray == q)], axis=0) for q in range(len(d))]
        values.append([np.array([np.minimum(np.mean(c, axis=0), white) @ REC709
                                 for c in itertools.product(*per_ray[4 * p:4 * p + 4])])
                       for p in range(len(thumb_pixels))])
        robust.append(np.array([agree[(ray // 4) == p].all() for p in range(len(thumb_pixels))]))
    return values, np.array(robust)


def flat_photo(tmp_path, rng=0):
    """A 512×400 random photo and a depth map of the plane z = Z0 (camera coordinates)."""
    from PIL import Image
    img = np.random.default_rng(rng).integers(0, 256, (400, 512, 3), dtype=np.uint8)
    Image.fromarray(img).save(tmp_path / "photo.png")
    np.save(tmp_path / "depth.npy", np.full((400, 512), Z0))
    return img


@pytest.mark.slow
def test_proxy_illumination_modulates_the_photograph(tmp_path):
    img = flat_photo(tmp_path)
    types = [{"name": "p", "kind": "point", "shadows": True, "falloff": "quadratic", "intensity": 2.0}]
    s = PhotoLightingSystem(photo=tmp_path / "photo.png", depth=tmp_path / "depth.npy",
                            calibration={"f": F, "cx": 255.5, "cy": 199.5}, smooth=0, step=16, types=types,
                            reference_distance=1.0, positions=3)
    light = np.array([0.4, -0.3, 1.2])
    x = np.r_[light, 0.0, 0.0, Z0, 0]
    out = s.images(x[None], 512, 400)[0]
    # Truth: pixel (i, j) sees the plane point ((j - cx) Z0 / f, (i - cy) Z0 / f, Z0), normal −z.
    jj, ii = np.meshgrid(np.arange(512), np.arange(400))
    P = np.stack([(jj - 255.5) * Z0 / F, (ii - 199.5) * Z0 / F, np.full(jj.shape, Z0)], -1)
    w = light - P
    r = np.linalg.norm(w, axis=-1)
    E = 2.0 * (-w[..., 2] / r) / r ** 2
    expected = srgb_to_linear(img) * (E / np.pi)[..., None]
    assert np.allclose(out, expected, rtol=1e-4, atol=1e-6)
    # The output vector's finest level: the 32 × 25 thumbnail, rendered at 64 × 50 (the photo's
    # 8 × 8 block means as texture, rays through those pixels' centres) then box-filtered 2 × 2.
    k = 512 // 64
    u, v = np.meshgrid((np.arange(64) + 0.5) * k - 0.5, (np.arange(50) + 0.5) * k - 0.5)   # photo pixels
    P = np.stack([(u - 255.5) * Z0 / F, (v - 199.5) * Z0 / F, np.full(u.shape, Z0)], -1)
    w = light - P
    r = np.linalg.norm(w, axis=-1)
    E = 2.0 * (-w[..., 2] / r) / r ** 2
    tex = srgb_to_linear(img).reshape(50, k, 64, k, 3).mean(axis=(1, 3))
    thumb = (tex * (E / np.pi)[..., None]).reshape(25, 2, 32, 2, 3).mean(axis=(1, 3)) @ REC709
    Y = s.map(x[None])[0]
    assert np.allclose(Y[:800].reshape(25, 32), thumb, rtol=1e-4, atol=1e-7)
    # A light behind the proxy reaches none of the photographed surface: nothing at all.
    behind = np.r_[0.4, -0.3, Z0 + 0.2, 0.0, 0.0, Z0, 0]
    assert s.space.contains(behind[None])[0]
    assert not s.images(behind[None], 512, 400).any()
    Yb = s.map(behind[None])
    assert not Yb.any() and s.reject(Yb)[0]


def test_a_proxy_mesh_shadows_the_photograph(tmp_path):
    """A proxy given as a mesh in the photo's camera coordinates: the plane z = Z0 and, in front
    of it, a square at z = 2 that the photograph sees and that shadows the plane. Shadowed
    pixels are black; the others the photograph × E / π of the surface each pixel sees."""
    import trimesh
    img = flat_photo(tmp_path, rng=1)
    x0, x1, y0, y1, zs = -0.3, 0.5, -0.2, 0.4, 2.0
    V = [[-2.5, -2, Z0], [2.5, -2, Z0], [2.5, 2, Z0], [-2.5, 2, Z0],
         [x0, y0, zs], [x1, y0, zs], [x1, y1, zs], [x0, y1, zs]]
    trimesh.Trimesh(V, [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], process=False).export(tmp_path / "proxy.ply")
    types = [{"name": "p", "kind": "point", "shadows": True, "falloff": "quadratic", "intensity": 2.0}]
    s = PhotoLightingSystem(photo=tmp_path / "photo.png", proxy=tmp_path / "proxy.ply", types=types,
                            calibration={"f": F, "cx": 255.5, "cy": 199.5}, reference_distance=1.0, positions=3)
    light = np.array([0.4, -0.3, 1.2])
    x = np.r_[light, 0.0, 0.0, Z0, 0]
    out = s.images(x[None], 512, 400)[0]
    jj, ii = np.meshgrid(np.arange(512), np.arange(400))
    ray = np.stack([(jj - 255.5) / F, (ii - 199.5) / F, np.ones(jj.shape)], -1)     # z = 1

    def inside(q):
        """Inside the square, and how far from its edges."""
        m = np.minimum.reduce([q[..., 0] - x0, x1 - q[..., 0], q[..., 1] - y0, y1 - q[..., 1]])
        return m > 0, np.abs(m)

    on_square, margin = inside(ray * zs)
    P = np.where(on_square[..., None], ray * zs, ray * Z0)

    def blocked(o):
        """Does the way from o to the light cross the square (at z = zs)? And how far from its edges."""
        q = o + (light - o) * ((o[..., 2] - zs) / (o[..., 2] - light[2]))[..., None]
        hit, m = inside(q)
        return hit & ~on_square, m

    shadow, margin2 = blocked(P)
    # shadow rays leave the surface shadow_bias × the diagonal towards the eye (−z): where that
    # changes the answer, either is right
    eps = s.shadow_bias * np.linalg.norm(np.ptp(np.array(V), axis=0))
    shadow_eps, margin3 = blocked(P - [0, 0, eps])
    w = light - P
    r = np.linalg.norm(w, axis=-1)
    E = np.where(shadow, 0.0, 2.0 * (-w[..., 2] / r) / r ** 2)
    expected = srgb_to_linear(img) * (E / np.pi)[..., None]
    # pixels whose ray or shadow ray passes within 1 mm of the square's edges could go either way
    clear = (margin > 1e-3) & (((margin2 > 1e-3) & (margin3 > 1e-3) & (shadow == shadow_eps)) | on_square)
    assert clear.mean() > 0.97 and (shadow & clear).sum() > 10000 and (on_square & clear).sum() > 5000
    assert np.all(out[shadow & clear] == 0)
    assert np.allclose(out[clear], expected[clear], rtol=1e-4, atol=1e-6)


@pytest.mark.slow
def test_disparity_gives_depth_by_the_stereo_formula(tmp_path):
    from PIL import Image
    Image.fromarray(np.zeros((400, 512, 3), np.uint8) + 128).save(tmp_path / "p.png")
    jj, ii = np.meshgrid(np.arange(512), np.arange(400))
    d = 20.0 + 0.03 * jj + 0.02 * ii                          # disparity, pixels
    d[:, :10] = np.inf                                        # no ground truth: filled from the nearest valid pixel
    np.save(tmp_path / "d.npy", d)
    f, cx, cy, B, doffs = 500.0, 256.0, 200.0, 0.2, 5.0
    s = PhotoLightingSystem(photo=tmp_path / "p.png", disparity=tmp_path / "d.npy", smooth=0, positions=2,
                            calibration={"f": f, "cx": cx, "cy": cy, "baseline": B, "doffs": doffs})
    # Middlebury's Z = f · B / (d + doffs); a hole takes the depth of the nearest pixel with one,
    # the same row's column 10
    depth = f * B / (np.where(np.isfinite(d), d, d[:, 10:11]) + doffs)
    # Vertices every 4 pixels (and at the last row and column), back-projected through the
    # pinhole: pixel (u, v) at depth Z is ((u − cx) Z / f, (v − cy) Z / f, Z); the border ones
    # one pixel further out, so that every pixel's ray meets the proxy.
    xs, ys = np.r_[0:512:4, 511], np.r_[0:400:4, 399]
    u = np.r_[-1, xs[1:-1], 512].astype(float)
    v = np.r_[-1, ys[1:-1], 400].astype(float)
    Z = depth[np.ix_(ys, xs)]
    want = np.stack([(u[None, :] - cx) * Z / f, (v[:, None] - cy) * Z / f, Z], -1).reshape(-1, 3)
    from scipy.spatial import cKDTree
    gap, nearest = cKDTree(s.scene.vertices).query(want)
    assert len(s.scene.vertices) == len(want) and np.all(gap < 1e-12) and len(np.unique(nearest)) == len(want)
    # The renderer sees the proxy there: the ray through an inner vertex's pixel meets it at that
    # depth (where it meets it at all: see the next test).
    G = s.gbuffer(512, 400)
    inner = np.ix_(ys[1:-1], xs[1:-1])
    hit = G.hit.reshape(400, 512)[inner]
    assert hit.mean() > 0.98
    assert np.allclose(G.P[:, 2].reshape(400, 512)[inner][hit], depth[inner][hit], rtol=1e-5)
    assert np.allclose(G.P[:, 0].reshape(400, 512)[inner][hit], ((jj - cx) * depth / f)[inner][hit], rtol=1e-5,
                       atol=1e-6)
    # Lights hang between the camera and the proxy: in front of the camera, and nearer than the
    # proxy along the line of sight through them.
    X = s.candidates()
    assert np.all(X[:, 2] > 0)
    pu = np.clip(np.rint(X[:, 0] / X[:, 2] * f + cx), 0, 511).astype(int)
    pv = np.clip(np.rint(X[:, 1] / X[:, 2] * f + cy), 0, 399).astype(int)
    assert np.all(X[:, 2] < depth[pv, pu])


@pytest.mark.xfail(strict=True, reason="src: primary rays exactly through a depth proxy's vertex slip "
                   "through Embree's robust BVH (27 of the ~13,000 vertex pixels here), so those pixels render black")
def test_every_pixel_sees_the_depth_proxy(tmp_path):
    """The depth proxy's border reaches beyond the image so that every pixel's ray meets it
    (:func:`depth_mesh`); at the photo's own resolution each vertex lies exactly on a pixel's ray."""
    flat_photo(tmp_path)
    s = PhotoLightingSystem(photo=tmp_path / "photo.png", depth=tmp_path / "depth.npy", smooth=0, positions=2,
                            calibration={"f": F, "cx": 255.5, "cy": 199.5})
    G = s.gbuffer(512, 400)
    assert G.hit.all(), np.argwhere(~G.hit.reshape(400, 512))[:8].tolist()


def test_missing_calibration_is_one_clear_error(tmp_path):
    flat_photo(tmp_path)
    with pytest.raises(ValueError, match="calibration needs f, cx, cy"):
        PhotoLightingSystem(photo=tmp_path / "photo.png", depth=tmp_path / "depth.npy")


def test_motorcycle_demo_needs_no_network(monkeypatch):
    def no_network(*a, **k):
        raise AssertionError("the photo system tried to use the network")
    monkeypatch.setattr(socket.socket, "connect", no_network)
    monkeypatch.setattr(socket, "create_connection", no_network)
    # the ground-truth proxy (the yardstick; the default reconstructs it from the two views,
    # tests/systems/lighting/test_photo_stereo.py), whose geometry this test can derive independently
    s = PhotoLightingSystem(positions=2, disparity="ground-truth")
    assert s.palette is True and s.name == "photo" and s.geometry == "ground-truth disparity"
    # The photograph: scikit-image's left view, its 741 columns cropped to the gallery's 512:400
    # (640, centred: 50 off the left), linear.
    import skimage
    from PIL import Image
    from scipy import ndimage
    root = Path(skimage.__file__).parent / "data"
    photo = srgb_to_linear(np.asarray(Image.open(root / "motorcycle_left.png").convert("RGB"))[:, 50:690])
    assert s.photo.shape == photo.shape == (500, 640, 3)
    assert np.allclose(s.photo, photo, rtol=1e-6, atol=1e-7)
    # The proxy: Middlebury's Z = f B / (d + doffs), with the calibration scikit-image's
    # stereo_motorcycle documents for the pair (focal length 994.978 px, principal point
    # (311.193, 254.877) px, dx 31.086 px, baseline 193.001 mm), smoothed by the default Gaussian
    # of σ = 2 px. Away from holes and borders (scipy's kernel reaches 4σ) that is the plain
    # smoothing of the formula's depth; on the photo's own pixel grid each vertex (every 4
    # pixels) lies on a pixel's ray.
    f, cx, cy, doffs, B = 994.978, 311.193 - 50, 254.877, 31.086, 0.193001
    disp = np.load(root / "motorcycle_disp.npz")["arr_0"].astype(float)
    Z = np.where(np.isfinite(disp), f * B / (disp + doffs), np.nan)
    depth = ndimage.gaussian_filter(Z, 2.0)[:, 50:690]
    G = s.gbuffer(640, 500)
    vy, vx = np.meshgrid(np.arange(8, 492, 4), np.arange(4, 640, 4), indexing="ij")
    ok = np.isfinite(depth[vy, vx]) & G.hit.reshape(500, 640)[vy, vx]
    assert ok.sum() > 5000
    P = G.P.reshape(500, 640, 3)[vy[ok], vx[ok]]
    assert np.allclose(P[:, 2], depth[vy[ok], vx[ok]], rtol=1e-5)
    assert np.allclose(P[:, :2], np.stack([vx[ok] - cx, vy[ok] - cy], -1) * depth[vy[ok], vx[ok], None] / f,
                       rtol=1e-5, atol=1e-6)
    assert np.all(np.isfinite(s.map(s.candidates())))
    # The output vectors of the demo's point lights (above the camera's line of sight, and
    # just in front of the motorcycle) at 24 thumbnail pixels, against an independent render of
    # that proxy: the photo's 10 × 10 block means its texture, 2 × 2 rays a thumbnail pixel
    # through the photo's pixels (10 x + 4.5, 10 y + 4.5).
    X = np.array([[0.4, -0.5, 1.5, 0, 0, 3, t] for t in range(3)] + [[-0.6, 0.2, 2.0, 0, 0, 3, t] for t in range(3)])
    assert np.all(s.space.contains(X)) and [s.types[t].kind for t in range(3)] == ["point"] * 3
    Y = s.map(X)
    pixels = np.random.default_rng(3).choice(800, 24, replace=False)
    want, robust = _point_lights_on_a_photo(s.scene.vertices[s.scene.faces],
                                            photo.reshape(50, 10, 64, 10, 3).mean(axis=(1, 3)), f, cx, cy,
                                            [(x[:3], s.types[int(x[6])]) for x in X], s.shadow_bias, pixels,
                                            white=1.0 / s.exposure)
    assert np.all(robust.mean(1) > 0.8)
    assert all(sum(c.max() > 0 for c in w) >= 10 for w in want)          # lit pixels in every image
    assert sum(c.max() == 0 for c in want[0]) >= 2                       # and dark ones (shadows)
    for j in range(len(X)):
        top = max(c.max() for c in want[j])
        for p in np.flatnonzero(robust[j]):
            y = Y[j, pixels[p]]
            assert np.any(np.isclose(y, want[j][p], rtol=1e-4, atol=1e-5 * top)), (j, p, y, want[j][p])


@pytest.mark.slow
def test_the_shadow_lattice_on_the_motorcycle_proxy_matches_tracing_every_pixel():
    """A depth map's proxy is rough: lights at grazing angles reach few of its lattice
    pixels, and bumps shadow each other. Where the lattice's corners see nothing of a
    light, a pixel between them must be traced, not taken as unlit or unblocked: hard
    shadows come out as tracing every pixel does, and a light that reaches nothing stays
    black."""
    # the renderer's own entry point, private: only it takes the lattice's stride
    from designgallery.systems.lighting._render import light_arrays, render_lights
    s = PhotoLightingSystem(positions=40)
    C = s.candidates()
    X = C[np.random.default_rng(1).choice(len(C), 16, replace=False)]
    X = X[[s.types[int(t)].kind != "area" for t in X[:, 6]]]
    G = s.gbuffer(512, 400)
    L = light_arrays(X, s.types, full=True)
    every = render_lights(s.tracer, G, L, s.r0, stride=1)
    lattice = render_lights(s.tracer, G, L, s.r0, stride=4)
    lit_every, lit_lattice = every.sum(-1) > 0, lattice.sum(-1) > 0
    assert np.all((lit_every != lit_lattice).mean(axis=(1, 2)) < 0.002)
    dark = every.sum(axis=(1, 2, 3)) == 0
    assert np.all(lattice[dark] == 0)
    rel = np.abs(lattice - every).sum(axis=(1, 2, 3)) / np.maximum(every.sum(axis=(1, 2, 3)), 1e-30)
    assert np.all(rel[~dark] < 0.005), rel
