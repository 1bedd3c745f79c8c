"""Embree scenes for the lighting renderer: embreex's, or 16-ray packets from numba.

:func:`embree_scene` builds an :class:`EmbreexScene` by default: embreex's scene, queried a
ray array at a time (its loop releases the GIL, so the renderer's threads share it), with a
robust (watertight) BVH for primary hits and a fast one for shadow rays.

:class:`PacketScene` feeds the same Embree 4 library (the one the embreex wheel ships)
16 rays at a time from ``nogil`` numba kernels through ``rtcOccluded16`` /
``rtcIntersect16``. It is used only when asked for (``packets=True``): called from two
threads at once it returned wrong answers for some 2 % of a batch's rays in about one run
of three, and worker processes rendering the photo demo through it died of heap
corruption ("corrupted double-linked list", SIGSEGV/SIGBUS) in about half the runs, always
with a thread inside its packet call; embreex's path gave exact answers and no crash under
the same load, at the same speed per ray here (``tests/systems/lighting/test_lighting_embree.py`` checks
both against each other and against geometry). The packets' layouts are Embree 4's
``RTCRay16`` / ``RTCRayHit16`` (``embree4/rtcore_ray.h``): structure of arrays, 64-byte
aligned, rays of a packet that are not in use masked off by ``valid``.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import functools
import glob
import importlib
import os

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["embree_scene", "PacketScene", "EmbreexScene"]

_INVALID = 0xFFFFFFFF            # RTC_INVALID_GEOMETRY_ID
_F3, _U3 = 0x9003, 0x5003        # RTC_FORMAT_FLOAT3, RTC_FORMAT_UINT3
_INDEX, _VERTEX, _TRIANGLE = 0, 1, 0
_ROBUST = 1 << 2                 # RTC_SCENE_FLAG_ROBUST
# RTCRay16 fields, in 16-float rows: org xyz, tnear, dir xyz, time, tfar, mask, id, flags
_TFAR, _MASK, _RAY_ROWS = 8, 9, 12
# RTCHit16 follows: Ng xyz, u, v, primID, geomID, instID (one instance level) -> room for more
_PRIM, _GEOM, _HIT_ROWS = _RAY_ROWS + 5, _RAY_ROWS + 6, 32


@intrinsic
def _call4(typingctx, fn, a, b, c, d):
    """Call the C function at address ``fn`` with four pointer-sized arguments.

    The address is a run-time value, so the kernels that use this stay cacheable
    (a ctypes function object would be frozen into the code as a constant)."""
    sig = types.void(types.uint64, types.uint64, types.uint64, types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [i64] * 4).as_pointer())
        builder.call(f, list(args[1:]))
        return context.get_dummy_value()

    return sig, codegen


@nb.njit(cache=True, nogil=True)
def _aligned(n, dtype):
    raw = np.empty(n + 16, dtype)
    off = ((64 - raw.ctypes.data % 64) % 64) // raw.itemsize
    return raw[off:off + n]


@nb.njit(cache=True, nogil=True)
def _packet(rows):
    """An aligned packet buffer of ``rows`` 16-float rows and its ``valid`` mask, the rows
    Embree reads but never writes set once: tnear, time 0, mask all ones, id and flags 0."""
    buf, valid = _aligned(16 * rows, np.float32), _aligned(16, np.int32)
    buf[:] = 0.0
    buf.view(np.uint32)[16 * _MASK:16 * _MASK + 16] = _INVALID
    valid[:] = -1
    return buf, valid


@nb.njit(cache=True, nogil=True)
def _fill(buf, valid, O, D, T, a, m):
    """Rays a..a + m (m ≤ 16), extent ``T``, into the packet; the lanes past m masked off."""
    for k in range(m):
        i = a + k
        buf[k], buf[16 + k], buf[32 + k] = O[i, 0], O[i, 1], O[i, 2]
        buf[64 + k], buf[80 + k], buf[96 + k] = D[i, 0], D[i, 1], D[i, 2]
        buf[16 * _TFAR + k] = T[i]
    if m < 16:                           # only the last packet of a call
        for k in range(16):
            valid[k] = -1 if k < m else 0


@nb.njit(cache=True, nogil=True)
def _occluded16(fn, scene, O, D, T, out):
    """``out[i]`` = 0 where ray i is blocked before ``T[i]``, else −1 (embreex's convention)."""
    buf, valid = _packet(_RAY_ROWS)
    pb, pv = buf.ctypes.data, valid.ctypes.data
    n = O.shape[0]
    for a in range(0, n, 16):
        m = min(16, n - a)
        _fill(buf, valid, O, D, T, a, m)
        _call4(fn, pv, scene, pb, 0)
        for k in range(m):
            out[a + k] = 0 if buf[16 * _TFAR + k] < 0 else -1   # Embree sets tfar = −inf when blocked


@nb.njit(cache=True, nogil=True)
def _intersect16(fn, scene, O, D, prim, tfar):
    buf, valid = _packet(_HIT_ROWS)
    bi = buf.view(np.uint32)
    pb, pv = buf.ctypes.data, valid.ctypes.data
    n = O.shape[0]
    far = np.full(n, np.inf, np.float32)
    for a in range(0, n, 16):
        m = min(16, n - a)
        _fill(buf, valid, O, D, far, a, m)
        for k in range(16):
            bi[16 * _GEOM + k] = _INVALID
        _call4(fn, pv, scene, pb, 0)
        for k in range(m):
            hit = bi[16 * _GEOM + k] != _INVALID
            prim[a + k] = bi[16 * _PRIM + k] if hit else -1
            tfar[a + k] = buf[16 * _TFAR + k] if hit else np.inf


def _candidates():
    """Where an Embree 4 library may be: the one the embreex wheel ships, then the system's."""
    try:
        import embreex
    except ImportError:  # pragma: no cover
        return []
    here = os.path.dirname(os.path.abspath(embreex.__file__))
    found = []
    for pattern in ("embreex.libs/*embree4*", "embreex/.dylibs/*embree4*", "embreex.libs/embree4*.dll"):
        found += sorted(glob.glob(os.path.join(os.path.dirname(here), pattern)))
    system = ctypes.util.find_library("embree4")
    return found + ([system] if system else [])


_vp, _int = ctypes.c_void_p, ctypes.c_int
#: the Embree 4 calls made through ctypes: name, result type, argument types
_SIGNATURES = (
    ("rtcNewDevice", _vp, [ctypes.c_char_p]),
    ("rtcGetDeviceProperty", ctypes.c_ssize_t, [_vp, _int]),
    ("rtcGetDeviceError", _int, [_vp]),
    ("rtcNewScene", _vp, [_vp]),
    ("rtcSetSceneFlags", None, [_vp, _int]),
    ("rtcNewGeometry", _vp, [_vp, _int]),
    ("rtcSetNewGeometryBuffer", _vp, [_vp, _int, ctypes.c_uint, _int, ctypes.c_size_t, ctypes.c_size_t]),
    ("rtcCommitGeometry", None, [_vp]),
    ("rtcAttachGeometry", ctypes.c_uint, [_vp, _vp]),
    ("rtcReleaseGeometry", None, [_vp]),
    ("rtcCommitScene", None, [_vp]),
    ("rtcReleaseScene", None, [_vp]),
)


@functools.lru_cache(maxsize=1)
def _library():
    """``(library, device)`` of the first Embree 4 that loads and answers 16-ray packet
    queries (:func:`_answers`), or None."""
    for path in _candidates():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name, res, args in _SIGNATURES:
            fn = getattr(lib, name, None)
            if fn is None:
                break
            fn.restype, fn.argtypes = res, args
        else:
            if not (hasattr(lib, "rtcOccluded16") and hasattr(lib, "rtcIntersect16")):
                continue
            device = lib.rtcNewDevice(None)
            # RTC_DEVICE_PROPERTY_VERSION_MAJOR = 1
            if device and lib.rtcGetDeviceProperty(device, 1) == 4 and _answers((lib, device)):
                return lib, device
    return None


def _answers(library) -> bool:
    """Whether the library's packet calls really answer (a build without ray packets
    leaves the rays as they were): two rays at one triangle, one through it, one beside."""
    try:
        s = PacketScene([[0, 0, 1], [1, 0, 1], [0, 1, 1]], [[0, 1, 2]], library)
        O = np.zeros((2, 3), np.float32)
        O[1, 0] = 2.0
        D = np.tile(np.float32([0, 0, 1]), (2, 1))
        prim, _ = s.intersect(O + np.float32([0.25, 0.25, 0]), D)
        occ = s.unoccluded(O + np.float32([0.25, 0.25, 0]), D, np.full(2, 2.0, np.float32))
        return prim.tolist() == [0, -1] and occ.tolist() == [0, -1]
    except Exception:  # pragma: no cover - a broken library: fall back to embreex
        return False


def _build(lib, device, V, F, flags):
    """A committed Embree scene of one triangle mesh (float32 ``V``, uint32 ``F``)."""
    geom = lib.rtcNewGeometry(device, _TRIANGLE)
    # Embree's own buffers are padded for its vector loads; shared numpy ones are not
    vb = lib.rtcSetNewGeometryBuffer(geom, _VERTEX, 0, _F3, 12, len(V))
    ib = lib.rtcSetNewGeometryBuffer(geom, _INDEX, 0, _U3, 12, len(F))
    ctypes.memmove(vb, V.ctypes.data, V.nbytes)
    ctypes.memmove(ib, F.ctypes.data, F.nbytes)
    lib.rtcCommitGeometry(geom)
    scene = lib.rtcNewScene(device)
    lib.rtcSetSceneFlags(scene, flags)
    lib.rtcAttachGeometry(scene, geom)
    lib.rtcReleaseGeometry(geom)
    lib.rtcCommitScene(scene)
    err = lib.rtcGetDeviceError(device)
    if err:
        lib.rtcReleaseScene(scene)
        raise RuntimeError(f"Embree could not build the scene ({len(F)} triangles): error code {err}")
    return scene


class PacketScene:
    """A triangle mesh in an Embree 4 scene of our own, queried 16 rays at a time.

    Parameters
    ----------
    vertices : (v, 3) float array, already in the frame the rays come in
    faces : (f, 3) int array
    """

    def __init__(self, vertices, faces, library):
        lib, device = library
        V = np.ascontiguousarray(vertices, np.float32)
        F = np.ascontiguousarray(faces, np.uint32)
        self._lib = lib
        # Two BVHs over the same triangles. Primary rays come on a regular pixel grid, which can
        # run exactly along a mesh's edges (a depth proxy's grid, a wall's seams): Embree's fast
        # mode then lets some through both triangles, so hits use the robust (watertight) mode.
        # Shadow rays start and end at jittered, continuous points, so they keep the fast
        # mode, about 25 % quicker per ray.
        self._scene = _build(lib, device, V, F, 0)
        self._robust = _build(lib, device, V, F, _ROBUST)
        self._occ = ctypes.cast(lib.rtcOccluded16, ctypes.c_void_p).value
        self._isect = ctypes.cast(lib.rtcIntersect16, ctypes.c_void_p).value

    def __del__(self):
        for name in ("_scene", "_robust"):
            if getattr(self, name, None):
                self._lib.rtcReleaseScene(getattr(self, name))
                setattr(self, name, None)

    def unoccluded(self, O, D, T) -> np.ndarray:
        """Embree's ``OCCLUDED`` answer, int32 ``(n,)``: 0 where the float32 ray (O, D) is blocked
        before T, −1 where it is free (so the answer is true where the ray is unoccluded)."""
        out = np.empty(len(O), np.int32)
        _occluded16(self._occ, self._scene, O, D, T, out)
        return out

    def intersect(self, O, D) -> tuple[np.ndarray, np.ndarray]:
        """First hits of the float32 rays: triangle ``(n,)`` int64 (−1 miss), distance ``(n,)``."""
        prim, tfar = np.empty(len(O), np.int64), np.empty(len(O))
        _intersect16(self._isect, self._robust, O, D, prim, tfar)
        return prim, tfar


class EmbreexScene:
    """The same queries through embreex's scenes: as :class:`PacketScene`, a robust
    (watertight) BVH for first hits and a fast one for shadow rays."""

    def __init__(self, vertices, faces):
        from embreex import mesh_construction, rtcore_scene
        V, F = np.asarray(vertices, np.float32), np.asarray(faces, np.int32)
        self._s = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(scene=self._s, vertices=V, indices=F)
        self._robust = rtcore_scene.EmbreeScene(robust=True)
        mesh_construction.TriangleMesh(scene=self._robust, vertices=V, indices=F)

    def unoccluded(self, O, D, T) -> np.ndarray:
        if len(O) == 0:
            return np.zeros(0, np.int32)
        return np.asarray(self._s.run(O, D, dists=T, query="OCCLUDED"), np.int32)

    def intersect(self, O, D) -> tuple[np.ndarray, np.ndarray]:
        if len(O) == 0:
            return np.zeros(0, np.int64), np.zeros(0)
        r = self._robust.run(O, D, output=1)
        prim = np.asarray(r["primID"], np.int64)
        return prim, np.where(prim >= 0, r["tfar"], np.inf)


def embree_scene(vertices, faces, packets: bool | None = None):
    """An Embree scene over a triangle soup: :class:`EmbreexScene`, or with ``packets=True``
    a :class:`PacketScene` (raises where no Embree 4 library with 16-ray packets is found;
    not safe to query from several threads at once, see the module docstring)."""
    try:
        importlib.import_module("embreex")
    except ImportError:
        raise ImportError("the lighting renderer needs embreex: pip install 'designgallery[lighting]'") from None
    lib = _library() if packets else None
    if lib is None and packets:
        raise RuntimeError(f"no Embree 4 library with 16-ray packets; looked at {_candidates()}")
    return PacketScene(vertices, faces, lib) if lib is not None else EmbreexScene(vertices, faces)
