"""A branch-free ``sin``/``cos`` pair that LLVM can vectorise across SIMD lanes.

``math.sin`` compiles to a call into the C library, and a loop with a call in it stays
scalar. This version is plain arithmetic and selects, so a loop over pendulums that uses it
becomes AVX2 code (4 doubles a lane-group) without fast-math and without SVML.

Algorithm (fdlibm / musl, double precision):

1. Cody–Waite reduction by π/2: ``n = floor(x · 2/π + ½)``, ``r = (x − n·P1) − n·P1t``
   where ``P1`` holds the first 33 bits of π/2 (so ``n·P1`` is exact for ``|n| < 2²⁰``,
   ``|x| ≲ 1.6e6``) and ``P1t = π/2 − P1``. ``|r| ≤ π/4`` (a hair more at ties).
2. fdlibm's minimax kernels on ``[−π/4, π/4]`` (``__kernel_sin``, ``__kernel_cos`` in musl's
   branch-free form), each within 1 ulp.
3. The quadrant ``q = n mod 4`` picks ``(±sin r, ±cos r)`` by selects.

Accuracy: within about 2 ulp of the correctly rounded value for ``|x| ≤ 1e5`` (the tests
compare against numpy over that range); non-finite ``x`` gives NaN. Angles of the
pendulum are unwrapped but stay far below the reduction's limit (20 s at 100 rad/s is
2,000 rad). No ``fastmath``: every lane and the scalar remainder of a vectorised loop do
the same IEEE operations, so results do not depend on the lane a value lands in.
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["sincos"]

_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00      # first 33 bits of pi/2
_PIO2_1T = 6.07710050650619224932e-11     # pi/2 - _PIO2_1

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10

_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@njit(cache=True)   # LLVM inlines it into the lane loop; numba-level inlining only slows compiling
def sincos(x):
    """``(sin x, cos x)`` by Cody–Waite reduction and fdlibm's polynomial kernels (see module)."""
    n = np.floor(x * _INVPIO2 + 0.5)
    r = (x - n * _PIO2_1) - n * _PIO2_1T
    z = r * r
    w = z * z
    # __kernel_sin(r, 0)
    pr = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    sr = r + z * r * (_S1 + z * pr)
    # __kernel_cos(r, 0), musl's form: the 1 - z/2 head is split off to keep its rounding exact
    pc = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    one_hz = 1.0 - hz
    cr = one_hz + (((1.0 - one_hz) - hz) + z * pc)
    q = n - 4.0 * np.floor(n * 0.25)              # n mod 4, exact, in {0, 1, 2, 3}
    odd = (q == 1.0) | (q == 3.0)
    s = cr if odd else sr
    c = sr if odd else cr
    s = -s if q >= 2.0 else s
    c = -c if (q == 1.0) | (q == 2.0) else c
    return s, c
