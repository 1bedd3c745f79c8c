"""Off-screen pictures of the hopper dog.

MuJoCo's own renderer is used through EGL (Mesa's software EGL works on a machine without a
GPU or display). Where no OpenGL context can be made, a small orthographic side-view renderer
of the body poses draws each capsule and sphere as a shaded stroke with Pillow, so a gallery
can always be built.
"""
from __future__ import annotations

import numpy as np

__all__ = ["FrameRenderer"]


class FrameRenderer:
    """Render ``qpos`` frames of the hopper dog to ``(h, w, 3)`` uint8 images.

    Parameters
    ----------
    model : mujoco.MjModel
    width, height : int, pixels
    backend : {"auto", "mujoco", "sketch"}
        ``auto`` tries MuJoCo's renderer and falls back to the sketch renderer.
    """

    def __init__(self, model, width: int = 128, height: int = 100, backend: str = "auto"):
        import mujoco
        self.model, self.width, self.height = model, width, height
        self.data = mujoco.MjData(model)
        self._gl = None
        if backend in ("auto", "mujoco"):
            try:
                self._gl = mujoco.Renderer(model, height, width)
                # shadows cost 4x the frame time and add little at thumbnail size
                self._gl.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            except Exception:
                if backend == "mujoco":
                    raise
                self._gl = None
        self.backend = "mujoco" if self._gl is not None else "sketch"

    def render(self, qpos: np.ndarray) -> np.ndarray:
        import mujoco
        self.data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self.data)
        if self._gl is not None:
            self._gl.update_scene(self.data, camera="track")
            return self._gl.render().copy()
        return self._sketch()

    def render_many(self, frames: np.ndarray) -> np.ndarray:
        return np.stack([self.render(q) for q in frames])

    def _sketch(self) -> np.ndarray:
        from PIL import Image, ImageDraw
        import mujoco
        m, d = self.model, self.data
        w, h = self.width, self.height
        scale = h / 1.3                      # pixels per metre
        cx = d.subtree_com[m.body("torso").id][0]
        img = Image.new("RGB", (w, h), (92, 98, 104))
        draw = ImageDraw.Draw(img)
        ground = h - 8
        draw.rectangle([0, ground, w, h], fill=(70, 74, 78))

        def px(p):
            return (w / 2 + (p[0] - cx) * scale, ground - p[2] * scale)

        order = np.argsort(d.geom_xpos[:, 1])[::-1]   # far side first
        for g in order:
            kind = m.geom_type[g]
            if m.geom_bodyid[g] == 0:
                continue
            rgba = m.geom_rgba[g]
            col = tuple(int(255 * c) for c in rgba[:3])
            size = m.geom_size[g]
            pos = d.geom_xpos[g]
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                axis = d.geom_xmat[g].reshape(3, 3)[:, 2] * size[1]
                a, b = px(pos - axis), px(pos + axis)
                r = max(1.0, size[0] * scale)
                draw.line([a, b], fill=col, width=int(round(2 * r)))
                for c in (a, b):
                    draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=col)
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                c, r = px(pos), max(1.0, size[0] * scale)
                draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=col)
        return np.asarray(img)

    def close(self):
        if self._gl is not None:
            self._gl.close()
            self._gl = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
