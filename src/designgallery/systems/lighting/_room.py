"""The demo room, built from trimesh primitives (no data files needed).

In the spirit of the paper's fig. 9: a room whose floor, ceiling and four walls are the
light hooks, with a few figures standing in it; the figures and the back wall are the
light targets. Units are metres; y is up; the camera looks down -z at the back wall.
"""
from __future__ import annotations

import numpy as np

from ._camera import Camera
from ._mesh import Part, Scene, join_parts

__all__ = ["build_room", "ROOM_CAMERA", "ROOM_HOOKS", "ROOM_TARGETS"]

W, H, Z0, Z1 = 3.0, 3.0, -4.0, 2.5   # half width, height, back wall z, front wall z

ROOM_HOOKS = ["floor", "ceiling", "wall_*"]
ROOM_TARGETS = ["figure_*", "wall_back"]
ROOM_CAMERA = {"position": [0.0, 1.5, 2.3], "target": [0.0, 1.1, -2.0], "fov": 58.0}


def _quad(a, b, c, d):
    """Two triangles a-b-c, a-c-d (normal by the right-hand rule on a, b, c)."""
    return np.array([a, b, c, d], float), np.array([[0, 1, 2], [0, 2, 3]])


def build_room() -> Scene:
    """The room as a :class:`Scene` with parts ``floor``, ``ceiling``, ``wall_back``,
    ``wall_front``, ``wall_left``, ``wall_right``, ``figure_tall``, ``figure_box``,
    ``figure_ball``, ``plinth``."""
    import trimesh

    # Walls with normals pointing into the room (the corners' order, by the right-hand rule).
    walls = [(((-W, 0, Z1), (W, 0, Z1), (W, 0, Z0), (-W, 0, Z0)),
              Part(("floor", "room"), albedo=(0.55, 0.5, 0.42))),
             (((-W, H, Z0), (W, H, Z0), (W, H, Z1), (-W, H, Z1)),
              Part(("ceiling", "room"), albedo=(0.8, 0.8, 0.8))),
             (((-W, 0, Z0), (W, 0, Z0), (W, H, Z0), (-W, H, Z0)),
              Part(("wall_back", "room"), albedo=(0.75, 0.72, 0.65))),
             (((W, 0, Z1), (-W, 0, Z1), (-W, H, Z1), (W, H, Z1)),
              Part(("wall_front", "room"), albedo=(0.75, 0.72, 0.65))),
             (((-W, 0, Z1), (-W, 0, Z0), (-W, H, Z0), (-W, H, Z1)),
              Part(("wall_left", "room"), albedo=(0.62, 0.3, 0.25))),
             (((W, 0, Z0), (W, 0, Z1), (W, H, Z1), (W, H, Z0)),
              Part(("wall_right", "room"), albedo=(0.3, 0.45, 0.6)))]
    # (vertices, faces, None, [part]): one part each, as join_parts takes them
    pieces = [(*_quad(*corners), None, [part]) for corners, part in walls]

    def add(mesh, part, at):
        mesh = mesh.copy()
        mesh.apply_translation(at)
        pieces.append((np.asarray(mesh.vertices, float), np.asarray(mesh.faces), None, [part]))

    add(trimesh.creation.capsule(height=1.3, radius=0.28, count=[24, 24]).apply_transform(
        trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])),
        Part(("figure_tall", "figures"), albedo=(0.8, 0.75, 0.7), specular=(0.15, 0.15, 0.15), shininess=40),
        (-1.1, 0.93, -2.2))
    add(trimesh.creation.box(extents=(0.9, 0.9, 0.9)).apply_transform(
        trimesh.transformations.rotation_matrix(0.5, [0, 1, 0])),
        Part(("figure_box", "figures"), albedo=(0.7, 0.55, 0.3)), (0.3, 0.45, -2.9))
    upright = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])
    add(trimesh.creation.cylinder(radius=0.3, height=0.8, sections=32).apply_transform(upright),
        Part(("plinth", "figures"), albedo=(0.6, 0.6, 0.62)), (1.35, 0.4, -1.7))
    add(trimesh.creation.icosphere(subdivisions=3, radius=0.38),
        Part(("figure_ball", "figures"), albedo=(0.85, 0.85, 0.9), specular=(0.3, 0.3, 0.3), shininess=60),
        (1.35, 1.18, -1.7))

    cam = Camera.from_config(ROOM_CAMERA, None)
    return Scene(*join_parts(pieces), camera=cam, source="room")
