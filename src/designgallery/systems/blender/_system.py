"""The ``blender`` system: any ``.blend`` file's parameters, rendered by Cycles.

Input vector: one dimension per parameter (a Blender data path with a range, see
:mod:`._params`). Mapping: for each input vector, set every parameter in the open file,
render a thumbnail with Cycles on the CPU (fixed seed, fixed sample count, one thread per
worker) and return the eq. 1 output vector of it (:func:`._render.render_output_vector`; Manhattan
metric). Each worker process opens the file once, on its first batch, and renders every
input it is sent (:func:`._bpy.session`). Media: the chosen entries rendered at full size
(more samples, optionally denoised), with medium and thumbnail images filtered from them.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .._base import System
from ...space import Space
from . import _bpy, _params
from ._render import file_hash, output_size, render_output_vector, write_media

__all__ = ["BlenderSystem"]


def _size(value, what) -> tuple[int, int]:
    if not (isinstance(value, (list, tuple)) and len(value) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) and v >= 2 for v in value)):
        raise ValueError(f"{what} must be [width, height] in pixels (integers ≥ 2), got {value!r}")
    return int(value[0]), int(value[1])


def resolve_blend(blend) -> Path:
    """``"example"`` → the generated example file; else the path, which must exist."""
    if str(blend) == "example":
        from ._example import example_blend
        return example_blend()
    p = Path(blend).expanduser()
    if not p.is_file():
        raise ValueError(f"blend = {str(blend)!r}: no such file; expected a .blend file (or 'example')")
    with p.open("rb") as f:
        magic = f.read(7)
    # plain, gzip (before 3.0) or zstd (3.0 on) compressed
    if not (magic == b"BLENDER" or magic[:2] == b"\x1f\x8b" or magic[:4] == b"\x28\xb5\x2f\xfd"):
        raise ValueError(f"blend = {str(blend)!r} is not a .blend file (it does not start with 'BLENDER')")
    return p.resolve()


class _Blend(System):
    """What both blender systems share: the file, the render settings, the session."""

    metric = "manhattan"
    scale = None
    media_kinds = ("thumb", "medium", "full")

    def _init_render(self, blend, thumbnail, supersample, samples, denoise, full, full_samples, full_denoise,
                     exposure, seed, threads):
        self.blend_option = str(blend)
        self.blend = resolve_blend(blend)
        self.thumbnail = _size(thumbnail, "thumbnail")
        self.full = _size(full, "full")
        self.supersample = int(supersample)
        if self.supersample < 1 or self.thumbnail[0] % self.supersample or self.thumbnail[1] % self.supersample:
            raise ValueError(f"thumbnail {list(self.thumbnail)} must be a multiple of supersample = {supersample}")
        for k, v in (("samples", samples), ("full_samples", full_samples), ("threads", threads)):
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if k == "threads" else 1):
                raise ValueError(f"{k} must be a positive integer, got {v!r}")
        self.samples, self.full_samples, self.threads = int(samples), int(full_samples), int(threads)
        self.denoise, self.full_denoise = bool(denoise), bool(full_denoise)
        self.seed = int(seed)
        if isinstance(exposure, bool) or not isinstance(exposure, (int, float)) or not exposure > 0:
            raise ValueError(f"exposure must be a number > 0, got {exposure!r}")
        self._hash = None

    def _session(self):
        return _bpy.session(self.blend)

    #: extra ``scene.cycles`` settings of every render (none: the file's own)
    cycles_settings: dict = {}

    def _render(self, bpy, full=False):
        if full:
            return _bpy.render(bpy, *self.full, self.full_samples, self.full_denoise, self.seed, self.threads,
                               self.cycles_settings)
        return _bpy.render(bpy, *self.thumbnail, self.samples, self.denoise, self.seed, self.threads,
                           self.cycles_settings)

    def fingerprint(self) -> dict:
        """The base fingerprint plus what the mapping reads: the ``.blend`` file's content
        (the example's name carries a hash of the generator that makes it) and Blender's version."""
        fp = super().fingerprint()
        if self.blend_option == "example":
            fp["blend"] = self.blend.name
        else:
            fp["blend"] = self._hash = self._hash or file_hash(self.blend)
        try:
            from importlib.metadata import version
            fp["bpy"] = version("bpy")
        except Exception:  # pragma: no cover - bpy from a Blender build, not a wheel
            pass
        return fp


class BlenderSystem(_Blend):
    """Design Galleries over any ``.blend`` file's parameters.

    Parameters
    ----------
    blend : path or "example"
        The ``.blend`` file (opened read-only; never written), or ``"example"``: the
        still life generated from Blender primitives (:mod:`._example`).
    parameters : list of dict
        ``{path, low, high, log, type, choices, name}`` per parameter (:mod:`._params`);
        every path is resolved and every range checked before anything renders.
    thumbnail : [width, height]
        The mapping's render size; the output vector is measured on it box-filtered by
        ``supersample`` (default 64×50 → 32×25, the paper's thumbnail).
    samples, denoise : int, bool
        Cycles samples per pixel of a thumbnail render, and OpenImageDenoise on it.
    full, full_samples, full_denoise :
        Size, samples and denoising of the chosen entries' media.
    output : {"luminance", "colour"}
        Eq. 1 on luminance, or on each linear RGB channel.
    exposure : float
        Linear multiplier before display (and before the output vector clips at white).
    seed : int
        Cycles' seed (the same in every render, so two renders of one input are identical).
    threads : int
        Cycles threads per worker (1: the product's pool runs one worker per core).
    """

    name = "blender"

    def __init__(self, *, blend="example", parameters: Sequence[dict] = (), thumbnail=(64, 50), supersample: int = 2,
                 samples: int = 16, denoise: bool = False, full=(256, 200), full_samples: int = 16,
                 full_denoise: bool = True, output: str = "luminance", exposure: float = 1.0, seed: int = 0,
                 threads: int = 1):
        self._options = {"blend": str(blend), "parameters": [dict(p) if isinstance(p, dict) else p for p in parameters],
                         "thumbnail": list(thumbnail), "supersample": supersample, "samples": samples,
                         "denoise": denoise, "full": list(full), "full_samples": full_samples,
                         "full_denoise": full_denoise, "output": output, "exposure": exposure, "seed": seed,
                         "threads": threads}
        if blend == "example" and not parameters:
            from ._example import EXAMPLE_PARAMETERS
            parameters = EXAMPLE_PARAMETERS
        self.params = _params.parse_params(list(parameters))
        if output not in ("luminance", "colour"):
            raise ValueError(f"output must be 'luminance' or 'colour', got {output!r}")
        self.colour = output == "colour"
        self._init_render(blend, thumbnail, supersample, samples, denoise, full, full_samples, full_denoise,
                          exposure, seed, threads)
        self.exposure = float(exposure)
        self.space = Space([p.dimension() for p in self.params])
        w, h = self.thumbnail[0] // self.supersample, self.thumbnail[1] // self.supersample
        self.output_names = [f"y{i}" for i in range(output_size(h, w, self.colour))]
        self.defaults = {"method": "selection", "n": 64, "samples": 512, "batch": 8, "arrangement": "map"}
        # every path resolves and every range fits, before anything renders
        self.current = _params.check(self._session(), self.params)

    def __getstate__(self):
        return dict(self.__dict__)            # no Blender handle lives on the instance

    def map(self, X):
        """Eq. 1 output vectors ``(b, k)`` of the inputs' thumbnail renders; NaN rows for
        input vectors outside the space."""
        X = np.atleast_2d(np.asarray(X, float))
        Y = np.full((len(X), self.d_out), np.nan)
        ok = self.space.contains(X)
        bpy = self._session() if ok.any() else None
        for i in np.flatnonzero(ok):
            Y[i] = render_output_vector(self.image(X[i], bpy), self.supersample, self.colour, 1.0)
        return Y

    def image(self, x, bpy=None, full: bool = False) -> np.ndarray:
        """The linear render ``(h, w, 3)`` of one input vector, × ``exposure``."""
        bpy = bpy or self._session()
        _params.apply(bpy, self.params, x)
        return self._render(bpy, full) * np.float32(self.exposure)

    def render(self, X, folder, ids, progress=None):
        """Full-size renders of the chosen entries (PNG full, medium and thumbnail)."""
        X = np.atleast_2d(np.asarray(X, float))
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        bpy = self._session()
        out = []
        for k, (x, eid) in enumerate(zip(X, ids)):
            rec = write_media(folder, eid, self.image(x, bpy, full=True), 1.0, False, medium=128)
            rec["detail"] = {p.name: _readable(p.value(v)) for p, v in zip(self.params, x)}
            out.append(rec)
            if progress:
                progress(k + 1, len(X))
        return out

    # -- export ---------------------------------------------------------------------------------
    export_formats = ("json", "py", "blend")

    def export(self, x, fmt="json"):
        """``py``: a snippet that sets the values in the file open in Blender; ``blend``: a
        copy of the file with the values applied; ``json``: the input vector."""
        x = np.asarray(x, float).ravel()
        if fmt == "json":
            return super().export(x, fmt)
        if fmt == "py":
            return ".py", _params.snippet(self.params, x, f"values from a Design Gallery of {self.blend.name}").encode()
        if fmt == "blend":
            bpy = self._session()
            _params.apply(bpy, self.params, x)
            return ".blend", _save_copy(bpy)
        raise ValueError(f"{self.name} exports {', '.join(self.export_formats)}, not {fmt!r}")

    def describe(self) -> dict:
        return {"blend": str(self.blend), "parameters": [p.path for p in self.params],
                "current": [_readable(v) for v in self.current]}

    def __repr__(self):
        return f"<BlenderSystem {self.blend.name}: {self.d_in} parameters → {self.d_out} outputs>"


def _readable(v):
    return round(v, 4) if isinstance(v, float) else v


def _save_copy(bpy) -> bytes:
    """The open file, as it is now, saved as a copy (the session's file is not renamed or
    touched); returns its bytes."""
    import os
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "export.blend")
        with _bpy.quiet():
            bpy.ops.wm.save_as_mainfile(filepath=path, copy=True, compress=True)
        with open(path, "rb") as f:
            return f.read()
