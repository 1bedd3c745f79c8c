"""The shading arithmetic of one light sample, written once for every kernel that needs it.

A pixel's radiance from a light is colour · v · Σ E · (albedo/π + Ks (s+8)/(8π) (N·H)^s)
(:mod:`._render`): E the unshadowed irradiance of a sample, v the visible fraction. The
helpers here are that arithmetic for one sample — :func:`point_spot_irradiance` for a
point or spot light, :func:`area_integrand` for a node of an area emitter, the
half-vector cosine N·H of the highlight and the specular normalisation — and
:func:`powers`, (N·H)^s by squaring over a vector of lanes.

Invariants the kernels rely on:

- The per-sample helpers take and return scalars only: numba increments and decrements
  the reference count of every array an inlined helper takes, on each call, and with a
  handful of arrays that costs more (about 20 ns) than the arithmetic of a sample. Per-light
  values (the falloff's factors ``la``, ``lb``, a spot's ``hard`` and ``spot`` switches)
  come in as numbers so that the loops over a light's pixels stay branch-free and
  vectorise.
- :func:`area_integrand` runs at the precision of its arguments: the emitter's Σ E in
  float32 (its loops vectorise twice as wide), a highlight's nodes and the probes' sample
  weights in float64 — the same expression at both, so they differ by rounding only.
- An irradiance is 0 exactly where the sample does not contribute (behind the surface,
  outside a spot's cone, behind an area emitter): the probes cast no ray there.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ..._numba import RENDER
from ._constants import FALLOFF_LINEAR, FALLOFF_QUADRATIC

__all__ = ["falloff_factors", "point_spot_irradiance", "area_integrand", "half_cosine", "highlight_node", "specular_norm", "powers",
           "exponent_bits", "WHOLE"]

#: shininess below this, if whole, is raised by squaring (:func:`powers`) rather than pow()
WHOLE = 4096


@nb.njit(inline="always", **RENDER)
def falloff_factors(fo):
    """The falloff (r0/r)^fo (fo a code of :data:`._constants.FALLOFF`: 0, 1 or 2) as two
    optional factors (1 + la·k)(1 + lb·k) with k = r0/r − 1: ``(la, lb)``, each 0 or 1."""
    return (1.0 if fo >= FALLOFF_LINEAR else 0.0), (1.0 if fo == FALLOFF_QUADRATIC else 0.0)


@nb.njit(inline="always", **RENDER)
def point_spot_irradiance(wx, wy, wz, Nx, Ny, Nz, dx, dy, dz, co, irng, spot, hard, la, lb, r0):
    """Unshadowed irradiance, before the light's gain, of a point or spot light at the end
    of the (unnormalised) vector w from a surface point with normal N, and 1/|w|.

    ``spot`` 1 for a spot light (aim d, cone cos ``co``; ``irng`` the inverse of its
    penumbra range in cos, ``hard`` 1 where it has none), 0 for a point light; ``la``,
    ``lb`` from :func:`falloff_factors`. Branch-free: the loop over a light's pixels that
    calls it vectorises."""
    ir = 1.0 / np.sqrt(max(wx * wx + wy * wy + wz * wz, 1e-300))
    cos_s = (Nx * wx + Ny * wy + Nz * wz) * ir
    cd = -(wx * dx + wy * dy + wz * dz) * ir
    t = min(max((cd - co) * irng, 0.0), 1.0)
    cone = hard * (1.0 if cd >= co else 0.0) + (1.0 - hard) * t * t
    kk = r0 * ir - 1.0
    return max(cos_s, 0.0) * (1.0 + spot * (cone - 1.0)) * (1.0 + la * kk) * (1.0 + lb * kk), ir


@nb.njit(inline="always", **RENDER)
def area_integrand(wx, wy, wz, nx, ny, nz, dx, dy, dz, r0, la, lb, one, tiny):
    """An area emitter's integrand at the end of w, before the light's gain: cos at the
    surface (normal n) · cos at the emitter (aim d) · falloff, and 1/|w|.

    At the precision of the arguments: ``one`` is 1 and ``tiny`` the floor of |w|² in
    that precision (1e-30 in float32, 1e-300 in float64), so that no float64 literal
    widens a float32 loop."""
    zero = one - one
    ir = one / np.sqrt(max(wx * wx + wy * wy + wz * wz, tiny))
    kk = r0 * ir - one
    return (max(nx * wx + ny * wy + nz * wz, zero) * max(-(wx * dx + wy * dy + wz * dz), zero) * ir * ir
            * (one + la * kk) * (one + lb * kk)), ir


@nb.njit(inline="always", **RENDER)
def half_cosine(ux, uy, uz, Nx, Ny, Nz, Vx, Vy, Vz):
    """N·H, clamped at 0: the cosine between the normal N and the half vector of the unit
    vectors u (to the light) and V (to the eye) — what a highlight raises to the
    shininess."""
    hx, hy, hz = ux + Vx, uy + Vy, uz + Vz
    return max(Nx * hx + Ny * hy + Nz * hz, 0.0) / np.sqrt(max(hx * hx + hy * hy + hz * hz, 1e-300))


@nb.njit(inline="always", **RENDER)
def specular_norm(s):
    """(s + 8) / (8π): the normalisation of a Blinn–Phong lobe of shininess s."""
    return (s + 8.0) / (8.0 * np.pi)


@nb.njit(inline="always", **RENDER)
def exponent_bits(k):
    """How many bits the whole exponent k ≥ 0 has (the rounds of :func:`powers`)."""
    bits = 0
    while k >> bits:
        bits += 1
    return bits


@nb.njit(inline="always", **RENDER)
def powers(base, k, bits, out, n):
    """``out[i] = base[i] ** k[i]`` for lanes i < n, whole exponents of at most ``bits``
    bits, by squaring — much cheaper than pow(), and written as vector loops over the
    lanes, each raising to its own exponent (``base`` is squared in place)."""
    for i in range(n):
        out[i] = 1.0
    for bit in range(bits):
        for i in range(n):
            out[i] *= base[i] if (k[i] >> bit) & 1 else 1.0
            base[i] *= base[i]


@nb.njit(inline="always", **RENDER)
def highlight_node(wx, wy, wz, nx, ny, nz, Vx, Vy, Vz, dx, dy, dz, r0, la, lb):
    """A glossy pixel's node of an area light at the end of w, in float64:
    :func:`area_integrand` there, and :func:`half_cosine` towards the eye V (for a point
    or spot light only the cosine is used)."""
    e, ir = area_integrand(wx, wy, wz, nx, ny, nz, dx, dy, dz, r0, la, lb, 1.0, 1e-300)
    return e, half_cosine(wx * ir, wy * ir, wz * ir, nx, ny, nz, Vx, Vy, Vz)
