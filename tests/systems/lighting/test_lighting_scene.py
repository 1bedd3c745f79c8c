"""The scene side of the lighting package: joining triangle soups, sRGB colours, and the
order of construction (a loaded scene and camera taken as they are, the photo's hook plane,
the exposure fixed once). ``tests/test_import_graph.py`` checks that the modules import
one another without a circle."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("embreex")
pytest.importorskip("trimesh")

import designgallery.systems.lighting as lighting  # noqa: E402
from designgallery.media import srgb_to_linear, to_srgb8  # noqa: E402
from designgallery.systems.lighting import (ROOM_HOOKS, ROOM_TARGETS, Camera, LightingSystem, Part,  # noqa: E402
                                             Scene, build_room, join_parts)


def test_join_parts_keeps_every_face_s_corners_and_part():
    rng = np.random.default_rng(0)
    a = (rng.random((5, 3)), np.array([[0, 1, 2], [2, 3, 4], [0, 2, 4]]), np.array([1, 0, 1]),
         [Part(("a0",)), Part(("a1",))])
    b = (rng.random((3, 3)), np.array([[0, 2, 1]]), None, [Part(("b",))])
    c = (rng.random((4, 3)), np.array([[3, 1, 0], [1, 2, 3]]), np.array([0, 0]), [Part(("c",))])
    sc = Scene(*join_parts([a, b, c]))
    corners = np.concatenate([v[f] for v, f, _, _ in (a, b, c)])
    names = ["a1", "a0", "a1", "b", "c", "c"]
    assert np.array_equal(sc.triangles, corners)
    assert [sc.parts[i].names[0] for i in sc.face_part] == names
    with pytest.raises(ValueError, match="no pieces"):
        join_parts([])


def test_srgb_to_linear_inverts_the_8_bit_encoding():
    codes = np.arange(256)
    linear = srgb_to_linear(codes / 255)
    assert np.array_equal(to_srgb8(linear), codes)
    assert np.all(np.diff(linear) > 0) and linear[0] == 0 and linear[-1] == pytest.approx(1.0)


@pytest.mark.slow
def test_a_loaded_scene_and_camera_are_taken_as_they_are():
    scene = build_room()
    camera = Camera.look_at((0.0, 1.5, 2.0), (0.0, 1.0, -2.0), fov=50.0, aspect=512 / 400)
    s = LightingSystem(scene=scene, camera=camera, hooks=ROOM_HOOKS, targets=ROOM_TARGETS, positions=2)
    assert s.scene is scene and s.camera is camera and s.hook_scene is scene
    assert s.options()["scene"] == "<Scene>"
    with pytest.raises(ValueError, match="needs hooks="):
        LightingSystem(scene=scene, targets=ROOM_TARGETS, positions=2)


def test_the_exposure_is_fixed_at_construction():
    s = LightingSystem(positions=8)
    assert isinstance(s.exposure, float) and s.exposure > 0
    rays = s.tracer.rays
    s.reject(np.zeros((3, s.d_out)))                  # the cutoff reads it: nothing is rendered
    assert s.tracer.rays == rays
    assert s.auto_exposure() == s.exposure and s.tracer.rays > rays   # computing it renders 64 thumbnails
    assert LightingSystem(positions=8, exposure=2.5).exposure == 2.5
    with pytest.raises(ValueError, match='exposure must be "auto" or a positive number, got -1'):
        LightingSystem(positions=8, exposure=-1)


def test_the_photo_s_front_plane_holds_lights_but_is_not_traced():
    pytest.importorskip("skimage")
    s = lighting.PhotoLightingSystem(disparity="ground-truth", positions=4)
    n = len(s.scene.faces)
    front = [i for i, p in enumerate(s.hook_scene.parts) if p.names == ("front",)]
    assert len(front) == 1 and np.array_equal(np.flatnonzero(s.hook_scene.face_part == front[0]), [n, n + 1])
    assert np.array_equal(s.hook_scene.triangles[:n], s.scene.triangles)
    assert s.hook_mask[n:].all() and len(s.tracer.faces) == n
    # the plane lies between the eye (the origin) and the proxy's nearest point
    z = s.hook_scene.triangles[n:, :, 2]
    assert np.all((0 < z) & (z < s.scene.bounds[0, 2]))
    assert s.options()["photo"] == "motorcycle" and s.describe()["geometry"] == "ground-truth disparity"
