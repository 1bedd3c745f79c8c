"""The lighting renderer's thread pool, shared by the Embree queries, the shadow probes
and the tiles: numba kernels are ``nogil`` and Embree releases the GIL, so threads run
them side by side. Work is cut into contiguous spans of pixels (or rays, or pairs)."""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

__all__ = ["threads", "pool", "spans", "each_span", "unoccluded"]

_POOL: ThreadPoolExecutor | None = None


def threads() -> int:
    """Worker threads: ``DESIGNGALLERY_RAY_THREADS``, else up to 2 (the machines' cores)."""
    return max(1, int(os.environ.get("DESIGNGALLERY_RAY_THREADS", min(2, os.cpu_count() or 1))))


def pool() -> ThreadPoolExecutor:
    """The renderer's pool of :func:`threads` workers, made on first use."""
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


def unoccluded(scene, O, D, T) -> np.ndarray:
    """Embree's ``OCCLUDED`` answers (int32, nonzero where the ray is free, 0 where it is
    blocked) for float32 rays in the scene's frame (:mod:`._embree`), on the calling
    thread (empty in, empty out)."""
    return scene.unoccluded(O, D, T) if len(O) else np.zeros(0, np.int32)
