"""The Blender side of a worker: one process, one ``.blend`` opened once, many renders.

``bpy`` is imported only here and only when a session is first needed, in whatever process
runs the mapping (a spawned worker of the product's pool, or this process with
``--serial``). Nothing of it crosses a fork: the pool spawns its workers, and a system
instance pickles without any Blender handle (:data:`_SESSION` is module state of the
process, rebuilt on first use after unpickling).

Renders are Cycles on the CPU into a 32-bit EXR in a private temporary folder, read back
as scene-linear RGB (the view transform is never applied to float output), so images add
in linear light.
"""
from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["bpy_module", "session", "render", "quiet"]

#: this process's open file: {"key": (path, mtime, size), "tmp": folder}
_SESSION: dict = {}


def bpy_module():
    """``import bpy``, or one sentence saying how to install it."""
    import sys
    if "bpy" not in sys.modules:
        # A spawned worker inherits its parent's sys.path, which importing bpy extended with
        # Blender's script folders; one of them holds a pure-Python ``bpy`` package that
        # would shadow the wheel's extension module ("No module named '_bpy'").
        sys.path[:] = [p for p in sys.path if not _blender_scripts(p)]
    try:
        import bpy
    except ModuleNotFoundError as e:
        if e.name != "bpy":
            raise
        raise ImportError("the blender systems need Blender as a Python module: "
                          "pip install 'designgallery[blender]' (bpy 4.2, CPython 3.11)") from None
    return bpy


def _blender_scripts(entry: str) -> bool:
    parts = Path(entry).parts
    return "bpy" in parts and "scripts" in parts[parts.index("bpy"):]


@contextlib.contextmanager
def quiet():
    """Send Blender's C-level chatter on stdout ("Fra:1 Mem: …", "Saved: …") to /dev/null:
    stdout may be a pipe the caller reads (``designgallery run`` prints the folder)."""
    import sys
    try:
        sys.stdout.flush()
        fd = os.dup(1)
    except (OSError, ValueError):
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        os.dup2(fd, 1)
        os.close(fd)
        os.close(null)


def session(path, stage=None, stage_key=None) -> object:
    """This process's ``bpy`` with ``path`` open (opened once; again only if the file on disk
    changed or another stage is asked for). ``stage(bpy)`` prepares the opened file once
    (the light-placement system hides the scene's own lights); ``stage_key`` names it.
    Returns the ``bpy`` module."""
    bpy = bpy_module()
    path = Path(path).resolve()
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size, stage_key)
    if _SESSION.get("key") != key:
        _SESSION["key"] = None
        with quiet():
            bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
        if stage is not None:
            stage(bpy)
        _SESSION["key"] = key
    return bpy


def _scratch() -> str:
    """This process's private folder for render output: made on first use, then reused,
    and removed with what the renders wrote there when the process exits (a worker killed
    outright leaves it behind; it holds one ``render.exr``)."""
    if "tmp" not in _SESSION:
        # made once: one folder per render had left thousands in /tmp after a test run
        _SESSION["tmp"] = tempfile.mkdtemp(prefix="dg-blender-")
        atexit.register(shutil.rmtree, _SESSION["tmp"], ignore_errors=True)
    return _SESSION["tmp"]


def reopen() -> None:
    """Forget the open file: the next :func:`session` opens it again (after an export
    changed it in place)."""
    _SESSION["key"] = None


def configure(scene, width: int, height: int, samples: int, denoise: bool, seed: int, threads: int = 1,
              cycles: dict | None = None):
    """Render settings of a Design Gallery render: Cycles on the CPU, a fixed seed (no
    animated seed), ``threads`` threads, the film and output linear and untouched by the
    compositor, sequencer or view transform; ``cycles``: more ``scene.cycles`` settings."""
    r = scene.render
    r.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = int(samples)
    scene.cycles.use_adaptive_sampling = False      # a fixed amount of work per pixel: same noise everywhere
    scene.cycles.seed = int(seed)
    scene.cycles.use_animated_seed = False
    scene.cycles.use_denoising = bool(denoise)
    if denoise:
        scene.cycles.denoiser = "OPENIMAGEDENOISE"
    r.resolution_x, r.resolution_y, r.resolution_percentage = int(width), int(height), 100
    r.threads_mode, r.threads = "FIXED", int(threads)
    # the BVH and shaders stay loaded between renders of a worker (only changed data is synced)
    r.use_persistent_data = True
    r.use_compositing = False
    r.use_sequencer = False
    r.film_transparent = False
    r.use_border = False
    for k, v in (cycles or {}).items():
        setattr(scene.cycles, k, v)
    s = r.image_settings
    s.file_format, s.color_depth, s.color_mode = "OPEN_EXR", "32", "RGB"
    s.exr_codec = "NONE"


def render(bpy, width: int, height: int, samples: int, denoise: bool, seed: int, threads: int = 1,
           cycles: dict | None = None) -> np.ndarray:
    """Render the open file's scene: scene-linear RGB ``(height, width, 3)`` float32, rows top
    to bottom."""
    scene = bpy.context.scene
    configure(scene, width, height, samples, denoise, seed, threads, cycles)
    out = os.path.join(_scratch(), "render.exr")
    scene.render.filepath = out
    with quiet():
        bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(out, check_existing=False)
    try:
        w, h = img.size
        px = np.empty(w * h * img.channels, np.float32)
        img.pixels.foreach_get(px)
    finally:
        bpy.data.images.remove(img)
    return px.reshape(h, w, -1)[::-1, :, :3].copy()   # Blender's rows run bottom to top
