"""Generated volumes, so the demos and tests run without ``../shared/data``.

``synthetic:molecule``
    A made-up globular molecule: a folded backbone of carbon/nitrogen/oxygen "atoms" with
    side chains, and four iron-like heavy atoms in rings of light atoms (haem-like), each atom
    a Gaussian of ``Z`` electrons (σ = 0.9 Å, about a 2.5 Å resolution density) on a 0.6 Å
    grid, like the simulated densities of §3. Units e/Å³.
``synthetic:ct-phantom``
    An abdomen-like phantom in Hounsfield units: air outside, an elliptic body with a
    subcutaneous fat layer over muscle, a liver-like soft-tissue organ, two lung-like air
    pockets at the top, a spine and two femoral heads of bone. Mild smoothed noise.
    Spacing 3 mm, like the abdomen CT of ``shared/data``.
``synthetic:ct-raw``
    The same phantom stored as raw 12-bit scanner values, not Hounsfield units:
    ``round(1.6 HU + 1700)`` clipped to [0, 4095] (air near 100, fat near 1540, muscle
    near 1760, bone above 2500), no rescale and no units, as some scanners and NRRD
    exports hand it over. Its classes are known: those of the HU phantom.
"""
from __future__ import annotations

import numpy as np

from ._volume import Volume, VolumeError

__all__ = ["synthetic_volume", "GENERATORS"]


def _molecule(size: int = 56, seed: int = 7) -> Volume:
    rng = np.random.default_rng(seed)
    h = 0.6  # Å per voxel
    box = size * h
    c = np.full(3, box / 2)
    R = 0.36 * box  # the globule's radius
    atoms = []  # (x, y, z, electrons)
    # a backbone: a persistent random walk of 1.5 Å steps folded inside a sphere
    p, d = c.copy(), np.array([1.0, 0.0, 0.0])
    for i in range(420):
        d = d + rng.normal(0, 0.45, 3)
        if np.linalg.norm(p + 1.5 * d - c) > R:  # turn back towards the centre at the surface
            d = d + 1.2 * (c - p) / np.linalg.norm(c - p)
        d /= np.linalg.norm(d)
        p = p + 1.5 * d
        atoms.append((*p, (6, 7, 6, 8)[i % 4]))
        if i % 4 == 1:  # a side chain
            q = p + rng.normal(0, 1.0, 3)
            atoms.append((*q, 6))
    # four heavy atoms, each in a ring of 16 light atoms (a haem-like cofactor)
    for k in range(4):
        fe = c + 0.55 * R * np.array([np.cos(k * np.pi / 2), np.sin(k * np.pi / 2), 0.5 * (-1) ** k])
        atoms.append((*fe, 26))
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        u = np.cross(n, [0.0, 0.0, 1.0])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        for t in np.linspace(0, 2 * np.pi, 16, endpoint=False):
            atoms.append((*(fe + 3.4 * (np.cos(t) * u + np.sin(t) * v)), 6))
    atoms = np.array(atoms)
    g = (np.arange(size) + 0.5) * h
    rho = np.zeros((size, size, size), np.float64)
    sigma = 0.9  # Å: blurred as a density at about 2.5 Å resolution
    norm = 1.0 / ((2 * np.pi) ** 1.5 * sigma ** 3)
    r = int(np.ceil(4.5 * sigma / h))  # each Gaussian is added within ±4.5 σ (it is < 4e-5 beyond)
    for x, y, z, e in atoms:  # separable Gaussians on a local window
        i, j, k = (int(np.clip(round(q / h - 0.5), 0, size - 1)) for q in (x, y, z))
        sx, sy, sz = (slice(max(t - r, 0), min(t + r + 1, size)) for t in (i, j, k))
        gx = np.exp(-0.5 * ((g[sx] - x) / sigma) ** 2)
        gy = np.exp(-0.5 * ((g[sy] - y) / sigma) ** 2)
        gz = np.exp(-0.5 * ((g[sz] - z) / sigma) ** 2)
        rho[sz, sy, sx] += e * norm * gz[:, None, None] * gy[None, :, None] * gx[None, None, :]
    return Volume(rho.astype(np.float32), spacing=(h, h, h), source="synthetic:molecule", units="e/A^3",
                  meta={"format": "synthetic", "atoms": int(len(atoms))})


def _ct_phantom(size: int = 64, seed: int = 3) -> Volume:
    rng = np.random.default_rng(seed)
    n = size
    z, y, x = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n), np.linspace(-1, 1, n), indexing="ij")
    hu = np.full((n, n, n), -1000.0)

    def ell(cx, cy, cz, rx, ry, rz):
        return ((x - cx) / rx) ** 2 + ((y - cy) / ry) ** 2 + ((z - cz) / rz) ** 2 <= 1.0

    body_out = ell(0, 0, 0, 0.85, 0.62, 0.95)
    body_in = ell(0, 0, 0, 0.75, 0.52, 0.93)
    hu[body_out] = -100.0           # subcutaneous fat
    hu[body_in] = 40.0              # muscle / soft tissue
    hu[ell(-0.3, -0.05, 0.1, 0.3, 0.25, 0.35)] = 55.0     # liver-like organ
    hu[ell(0.25, 0.1, -0.2, 0.18, 0.15, 0.2) & body_in] = -90.0  # visceral fat pad
    for sx in (-0.3, 0.3):
        hu[ell(sx, -0.05, 0.75, 0.22, 0.28, 0.25)] = -800.0  # lung bases
    spine = ((x / 0.1) ** 2 + ((y - 0.32) / 0.1) ** 2 <= 1) & (np.abs(z) < 0.9)
    hu[spine] = 700.0
    for sx in (-0.45, 0.45):
        hu[ell(sx, 0.1, -0.75, 0.13, 0.13, 0.13)] = 900.0  # femoral heads
        hu[ell(sx, 0.15, -0.45, 0.08, 0.2, 0.25) & ~ell(sx, 0.15, -0.45, 0.05, 0.15, 0.2)] = 500.0  # hip rims
    noise = rng.normal(0, 12.0, hu.shape)
    noise = (noise + np.roll(noise, 1, 0) + np.roll(noise, 1, 1) + np.roll(noise, 1, 2)) / 2
    hu = np.where(body_out, hu + noise, hu)
    return Volume(hu.astype(np.float32), spacing=(3.0, 3.0, 3.0), source="synthetic:ct-phantom", units="HU",
                  meta={"format": "synthetic"})


#: the affine map of ``synthetic:ct-raw``: raw = RAW_SLOPE · HU + RAW_INTERCEPT (then rounded, clipped)
RAW_SLOPE, RAW_INTERCEPT = 1.6, 1700.0


def _ct_raw(size: int = 64, seed: int = 3) -> Volume:
    hu = _ct_phantom(size, seed).data.astype(np.float64)
    raw = np.clip(np.round(RAW_SLOPE * hu + RAW_INTERCEPT), 0, 4095).astype(np.uint16)
    return Volume(raw.astype(np.float32), spacing=(3.0, 3.0, 3.0), source="synthetic:ct-raw", units="",
                  meta={"format": "synthetic", "raw_from_hu": [RAW_SLOPE, RAW_INTERCEPT]})


GENERATORS = {"molecule": _molecule, "ct-phantom": _ct_phantom, "ct-raw": _ct_raw}


def synthetic_volume(name: str, **options) -> Volume:
    """The generated volume ``name`` (``molecule``, ``ct-phantom``, ``ct-raw``); ``size`` in voxels per axis."""
    if name not in GENERATORS:
        raise VolumeError(f"synthetic:{name}: unknown generator; known: {', '.join(GENERATORS)}")
    return GENERATORS[name](**{k: v for k, v in options.items() if k in ("size", "seed")})
