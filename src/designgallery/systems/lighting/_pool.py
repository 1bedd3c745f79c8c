"""The lighting renderer's thread pool, shared by the Embree queries, the shadow lattice
and the tiles (numba kernels are ``nogil`` and Embree releases the GIL), and the numba
options its kernels compile with."""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

_POOL: ThreadPoolExecutor | None = None

# Reassociation lets LLVM vectorise the sums over a light's samples (about 2.7× on the area-light
# loop); no-NaN/no-inf flags stay off, so a degenerate sample still compares as it should.
_FAST = dict(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "contract", "arcp", "afn", "nsz"})


def threads() -> int:
    """Worker threads: ``DESIGNGALLERY_RAY_THREADS``, else up to 2 (the machines' cores)."""
    return max(1, int(os.environ.get("DESIGNGALLERY_RAY_THREADS", min(2, os.cpu_count() or 1))))


def pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(threads(), thread_name_prefix="dg-rays")
    return _POOL


def spans(n: int, parts: int | None = None) -> list[tuple[int, int]]:
    """``[0, n)`` cut into ``parts`` (default two per thread) contiguous ranges."""
    k = max(1, min(n, parts or 2 * threads()))
    b = np.linspace(0, n, k + 1).astype(int)
    return list(zip(b[:-1], b[1:]))


def each_span(n: int, fn) -> None:
    """``fn(a, b)`` over :func:`spans` of ``[0, n)`` on the pool (a per-pixel numba loop)."""
    list(pool().map(lambda ab: fn(*ab), spans(n)))


def occluded(scene, O, D, T) -> np.ndarray:
    """Embree's ``OCCLUDED`` answers (int32, 0 = blocked) for float32 rays in the scene's
    frame (:mod:`._embree`), on the calling thread (empty in, empty out)."""
    return scene.occluded(O, D, T) if len(O) else np.zeros(0, np.int32)
