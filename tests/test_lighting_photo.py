"""Relighting a photograph (fig. 11): the proxy's illumination modulates the photograph."""
from __future__ import annotations

import socket

import numpy as np
import pytest

pytest.importorskip("embreex")
pytest.importorskip("skimage")

from designgallery.systems.lighting import PhotoLightingSystem  # noqa: E402
from designgallery.systems.lighting._photo import _srgb_to_linear  # noqa: E402

F, Z0 = 400.0, 3.0


def flat_photo(tmp_path, rng=0):
    """A 512×400 random photo and a depth map of the plane z = Z0 (camera coordinates)."""
    from PIL import Image
    img = np.random.default_rng(rng).integers(0, 256, (400, 512, 3), dtype=np.uint8)
    Image.fromarray(img).save(tmp_path / "photo.png")
    np.save(tmp_path / "depth.npy", np.full((400, 512), Z0))
    return img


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
    expected = _srgb_to_linear(img) * (E / np.pi)[..., None]
    assert np.allclose(out, expected, rtol=1e-3, atol=1e-6)


def test_disparity_gives_depth_by_the_stereo_formula(tmp_path):
    from PIL import Image
    Image.fromarray(np.zeros((400, 512, 3), np.uint8) + 128).save(tmp_path / "p.png")
    d = np.full((400, 512), 20.0)
    d[:10, :10] = np.inf                                      # no ground truth: filled from neighbours
    np.save(tmp_path / "d.npy", d)
    cal = {"f": 500.0, "cx": 256.0, "cy": 200.0, "baseline": 0.2, "doffs": 5.0}
    s = PhotoLightingSystem(photo=tmp_path / "p.png", disparity=tmp_path / "d.npy", calibration=cal, smooth=0,
                            positions=2)
    assert np.allclose(s.scene.vertices[:, 2], 500.0 * 0.2 / 25.0)
    # Lights hang in front of the proxy (between it and the camera).
    X = s.candidates()
    assert np.all(X[:, 2] < 4.0) and np.all(X[:, 2] > 0)


def test_missing_calibration_is_one_clear_error(tmp_path):
    flat_photo(tmp_path)
    with pytest.raises(ValueError, match="calibration needs f, cx, cy"):
        PhotoLightingSystem(photo=tmp_path / "photo.png", depth=tmp_path / "depth.npy")


def test_motorcycle_demo_needs_no_network(monkeypatch):
    def no_network(*a, **k):
        raise AssertionError("the photo system tried to use the network")
    monkeypatch.setattr(socket.socket, "connect", no_network)
    monkeypatch.setattr(socket, "create_connection", no_network)
    s = PhotoLightingSystem(positions=2)
    assert s.photo.shape == (500, 640, 3)
    assert s.palette is True and s.name == "photo"
    Y = s.map(s.candidates())
    assert Y.shape == (16, s.d_out) and np.all(np.isfinite(Y)) and Y.sum() > 0


def test_the_shadow_lattice_on_the_motorcycle_proxy_matches_tracing_every_pixel():
    """A depth map's proxy is rough: lights at grazing angles reach few of its lattice
    pixels, and bumps shadow each other. Where the lattice's corners see nothing of a
    light, a pixel between them must be traced, not taken as unlit or unblocked: hard
    shadows come out as tracing every pixel does, and a light that reaches nothing stays
    black."""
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
