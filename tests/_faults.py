"""Faults on demand, at a chosen phase of a run: a toy system and a wrapper that block on a gate.

To kill a run *in* a phase (never before it, never after it, whatever the load), the run
must block there until the test has interrupted it. :class:`FaultToy` (config name
``_faults:FaultToy``) is ``toy_systems.Toy`` with a :class:`_waiting.Gate` in one of its
own phases, chosen by its option ``at``:

``"map"``       before each call of the mapping (dispersion);
``"render"``    before each chunk of media (rendering);
``"features"``  before it computes the arrangement's features from the media (arrangement,
                with ``[arrangement] on = "media"``).

The gated process marks itself blocked under the pid of the *run* (its own, or its parent's
in a worker process), so a test waits with ``gate.wait_blocked(run)`` on any executor, and a
worker whose run was killed stops at once.

Two phases are not the system's: writing ``gallery.json`` and deleting the old run on
``--restart``. For them this module is also a wrapper around the command::

    python _faults.py POINT GATE [designgallery arguments...]

which installs a gate at ``POINT`` and runs ``designgallery``: ``write`` blocks after the
temporary ``gallery.json`` is written and synced, before it is renamed into place;
``discard`` blocks after the first file of the old run was deleted. Only the test process
and files carry state, no clock.
"""
from __future__ import annotations

import multiprocessing
import os
import sys
from pathlib import Path

from _waiting import pass_gate

#: the smallest blobs run: one blob, 6 entries from 12 serial trials
BLOBS = """
[system]
name = "blobs"
blobs = 1
[dispersion]
n = 6
trials = 12
[evaluation]
executor = "serial"
"""

_HERE = Path(__file__).resolve().parent


def snapshot(root, skip=()) -> dict[str, tuple[str, int]]:
    """``{relative path: (sha256, mtime_ns)}`` of every file under ``root`` (not following links),
    except the relative paths in ``skip``: what "untouched" means for the tests."""
    import hashlib
    root = Path(root)
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if rel in skip or p.is_dir():
            continue
        st = p.lstat()
        data = os.readlink(p).encode() if p.is_symlink() else p.read_bytes()
        out[rel] = (hashlib.sha256(data).hexdigest(), st.st_mtime_ns)
    return out


def _owner() -> int:
    """The run's process id: ours, or our parent's in a spawned worker."""
    parent = multiprocessing.parent_process()
    return parent.pid if parent is not None else os.getpid()


if __name__ != "__main__":
    import numpy as np
    from PIL import Image

    from toy_systems import Toy

    class FaultToy(Toy):
        """``Toy`` that passes a gate at the phase ``at`` (see the module docstring)."""

        def __init__(self, *, gate: str = "", at: str = "map", delay: float = 0.0, invalid_below: float = 0.0):
            if at not in ("map", "render", "features"):
                raise ValueError(f"at must be 'map', 'render' or 'features', got {at!r}")
            super().__init__(delay=delay, invalid_below=invalid_below)
            self.gate, self.at = gate, at
            self._options.update(gate=gate, at=at)
            self._passed = 0

        def _pass(self, phase):
            if self.gate and self.at == phase:
                pass_gate(self.gate, self._passed, _owner())
                self._passed += 1

        def map(self, X):
            self._pass("map")
            return super().map(X)

        def render(self, X, folder, ids, progress=None):
            self._pass("render")
            return super().render(X, folder, ids, progress)

        def arrangement_features(self, media_folder, X):
            self._pass("features")
            if self.at != "features":
                return None
            files = sorted(Path(media_folder).glob("*.thumb.png"))
            return np.stack([np.asarray(Image.open(f), float).ravel() / 255 for f in files])


def _install(point: str, gate: str) -> None:
    """Patch the one place of the product where ``point`` happens to pass ``gate`` first."""
    if point == "write":
        import types

        import designgallery.gallery._writer as G   # where the gallery file is written and synced
        real = os

        def fsync(fd):                       # Gallery.write: written, synced, not yet renamed
            real.fsync(fd)
            pass_gate(gate, 0, os.getpid())

        G.os = types.SimpleNamespace(**{k: getattr(real, k) for k in dir(real) if not k.startswith("__")})
        G.os.fsync = fsync
    elif point == "discard":
        import designgallery.store as S
        real_unlink, count = S._unlink, [0]

        def unlink(path):                    # RunStore.discard: one file deleted, then blocked
            real_unlink(path)
            count[0] += 1
            if count[0] >= 2:
                pass_gate(gate, 0, os.getpid())

        S._unlink = unlink
    else:
        raise SystemExit(f"_faults.py: unknown point {point!r}; expected 'write' or 'discard'")


if __name__ == "__main__":  # python _faults.py POINT GATE designgallery-args...
    sys.path.insert(0, str(_HERE))
    point, gate, args = sys.argv[1], sys.argv[2], sys.argv[3:]
    _install(point, gate)
    from designgallery.cli import main
    sys.exit(main(args))
