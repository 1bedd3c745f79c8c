"""A fixed pinhole camera, resolution-independent.

The camera is fixed for a whole gallery (Marks et al. 1997, §2.1: "surfaces and viewing
parameters"), which is what lets the renderer trace primary rays once per resolution and
share the hits among all lights. Intrinsics are stored normalised by the image size
(``fx`` in image widths, ``fy`` in image heights, principal point in [0, 1]), so one
camera serves the 32×25 thumbnail and the 512×400 full-size image alike.
World axes: right-handed; the camera's local axes are x right, y down, z forward.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

__all__ = ["Camera"]


def _unit(v):
    v = np.asarray(v, float)
    n = np.linalg.norm(v)
    if n == 0:
        raise ValueError("zero-length camera vector")
    return v / n


@nb.njit(cache=True, nogil=True)
def _directions(R, fx, fy, cx, cy, width, height, out):
    # a loop, not numpy: numpy's inner loops over a trailing axis of 3 cost ~10× this
    for y in range(height):
        v = ((y + 0.5) / height - cy) / fy                # camera-space y of the row
        for x in range(width):
            u = ((x + 0.5) / width - cx) / fx             # camera-space x of the column
            i = y * width + x
            dx = u * R[0, 0] + v * R[0, 1] + R[0, 2]
            dy = u * R[1, 0] + v * R[1, 1] + R[1, 2]
            dz = u * R[2, 0] + v * R[2, 1] + R[2, 2]
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            out[i, 0], out[i, 1], out[i, 2] = dx / r, dy / r, dz / r


@dataclass
class Camera:
    """Pinhole camera.

    Parameters
    ----------
    position : (3,) world position of the eye.
    rotation : (3, 3) columns are the camera's right, down and forward axes in world space.
    fx, fy : focal lengths in image widths and image heights.
    cx, cy : principal point as fractions of the width and height.
    """

    position: np.ndarray
    rotation: np.ndarray
    fx: float
    fy: float
    cx: float = 0.5
    cy: float = 0.5

    def __post_init__(self):
        self.position = np.asarray(self.position, float).reshape(3)
        self.rotation = np.asarray(self.rotation, float).reshape(3, 3)

    @classmethod
    def look_at(cls, position, target, up=(0, 1, 0), fov=45.0, aspect=1.28) -> "Camera":
        """A camera at ``position`` looking at ``target``; ``fov`` vertical, degrees;
        ``aspect`` = width / height."""
        f = _unit(np.asarray(target, float) - np.asarray(position, float))
        r = np.cross(f, _unit(up))
        if np.linalg.norm(r) < 1e-9:
            r = np.cross(f, [0, 0, 1.0]) if abs(f[2]) < 0.9 else np.cross(f, [1.0, 0, 0])
        r = _unit(r)
        d = np.cross(f, r)
        fy = 0.5 / np.tan(np.radians(fov) / 2)
        return cls(position, np.column_stack([r, d, f]), fx=fy / aspect, fy=fy)

    @classmethod
    def frame(cls, bounds, aspect=1.28, fov=40.0, direction=(0.35, 0.45, 1.0), up=(0, 1, 0)) -> "Camera":
        """A camera that frames a bounding box: looks at its centre from ``direction``,
        far enough that the bounding sphere fits the narrower field of view."""
        b = np.asarray(bounds, float)
        c = b.mean(0)
        radius = 0.5 * np.linalg.norm(b[1] - b[0])
        half = np.radians(fov) / 2
        half_min = min(half, np.arctan(np.tan(half) * aspect))
        dist = radius / np.sin(half_min) * 1.02
        return cls.look_at(c + _unit(direction) * dist, c, up=up, fov=fov, aspect=aspect)

    @classmethod
    def from_config(cls, cfg: dict, bounds, aspect=1.28) -> "Camera":
        """From a config table: ``position``, ``target`` (default: the box centre), ``up``, ``fov``."""
        if not isinstance(cfg, dict):
            raise ValueError(f"camera must be a table with position/target/up/fov, got {cfg!r}")
        unknown = set(cfg) - {"position", "target", "up", "fov"}
        if unknown:
            raise ValueError(f"camera: unknown keys {sorted(unknown)}; expected position, target, up, fov")
        target = cfg["target"] if "target" in cfg else np.asarray(bounds, float).mean(0)
        if "position" not in cfg:
            return cls.frame(bounds, aspect=aspect, fov=float(cfg.get("fov", 40.0)), up=cfg.get("up", (0, 1, 0)))
        return cls.look_at(cfg["position"], target, up=cfg.get("up", (0, 1, 0)),
                           fov=float(cfg.get("fov", 40.0)), aspect=aspect)

    @classmethod
    def from_trimesh(cls, scene, aspect=1.28) -> "Camera":
        """The camera of a trimesh scene (glTF files carry one)."""
        T = np.asarray(scene.camera_transform, float)
        fov_y = float(scene.camera.fov[1])
        # trimesh/glTF cameras look down their local -z with +y up.
        r, u, back = T[:3, 0], T[:3, 1], T[:3, 2]
        fy = 0.5 / np.tan(np.radians(fov_y) / 2)
        return cls(T[:3, 3], np.column_stack([r, -u, -back]), fx=fy / aspect, fy=fy)

    @property
    def forward(self) -> np.ndarray:
        return self.rotation[:, 2]

    def rays(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Unit directions through the pixel centres, row-major from the top-left.

        Returns ``origins (h*w, 3)`` (a read-only view of the one position) and
        ``directions (h*w, 3)``.
        """
        d = np.empty((width * height, 3))
        _directions(self.rotation, float(self.fx), float(self.fy), float(self.cx), float(self.cy), width, height, d)
        # one eye for all: a read-only broadcast view, not n copies
        return np.broadcast_to(self.position, d.shape), d

    def project(self, points) -> np.ndarray:
        """World points → (x, y) in pixels of a unit image (fractions of width/height)."""
        p = (np.asarray(points, float) - self.position) @ self.rotation
        return np.stack([self.cx + self.fx * p[:, 0] / p[:, 2], self.cy + self.fy * p[:, 1] / p[:, 2]], -1)

    def to_dict(self) -> dict:
        return {"position": self.position.tolist(), "rotation": self.rotation.tolist(),
                "fx": float(self.fx), "fy": float(self.fy), "cx": float(self.cx), "cy": float(self.cy)}

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        return cls(d["position"], d["rotation"], d["fx"], d["fy"], d.get("cx", 0.5), d.get("cy", 0.5))
