"""Generated volumes, so the demos and tests run without ``../shared/data``.

``synthetic:molecule``
    A made-up molecule: a helical backbone of carbon/nitrogen/oxygen "atoms", side-chain
    stubs and four iron-like heavy atoms, each a Gaussian of electrons (roughly ``Z`` electrons
    spread with σ ≈ 0.6 Å), on a 0.6 Å grid, like the simulated densities of §3. Units e/Å³.
``synthetic:ct-phantom``
    An abdomen-like phantom in Hounsfield units: air outside, an elliptic body with a
    subcutaneous fat layer over muscle, a liver-like soft-tissue organ, two lung-like air
    pockets at the top, a spine and two femoral heads of bone. Mild smoothed noise.
    Spacing 3 mm, like the abdomen CT of ``shared/data``.
"""
from __future__ import annotations

import numpy as np

from ._volume import Volume, VolumeError

__all__ = ["synthetic_volume", "GENERATORS"]


def _molecule(size: int = 56, seed: int = 7) -> Volume:
    rng = np.random.default_rng(seed)
    h = 0.6  # Å per voxel
    box = size * h
    atoms = []  # (x, y, z, electrons)
    # Two antiparallel helices of 36 residues each, 3 backbone atoms per residue.
    for helix, (cx, cy, sign) in enumerate([(0.35, 0.4, 1), (0.65, 0.6, -1)]):
        for i in range(36 * 3):
            t = i / 3.0
            ang = sign * t * 2 * np.pi / 3.6
            z = box * 0.15 + t * box * 0.7 / 36
            x, y = box * cx + 2.3 * np.cos(ang), box * cy + 2.3 * np.sin(ang)
            atoms.append((x, y, z if sign > 0 else box - z, (6, 7, 8)[i % 3]))
            if i % 3 == 1:  # a side-chain stub pointing outwards
                r = 2.3 + 1.5 + rng.uniform(0, 1.5)
                atoms.append((box * cx + r * np.cos(ang), box * cy + r * np.sin(ang),
                              (z if sign > 0 else box - z) + rng.normal(0, 0.4), 6))
    for k in range(4):  # heavy atoms between the helices
        atoms.append((box * (0.45 + 0.1 * (k % 2)), box * (0.45 + 0.1 * (k // 2)), box * (0.3 + 0.13 * k), 26))
    atoms = np.array(atoms)
    g = (np.arange(size) + 0.5) * h
    rho = np.zeros((size, size, size), np.float64)
    sigma = 0.65
    norm = 1.0 / ((2 * np.pi) ** 1.5 * sigma ** 3)
    for x, y, z, e in atoms:  # separable Gaussians, a few hundred atoms
        gx = np.exp(-0.5 * ((g - x) / sigma) ** 2)
        gy = np.exp(-0.5 * ((g - y) / sigma) ** 2)
        gz = np.exp(-0.5 * ((g - z) / sigma) ** 2)
        rho += e * norm * gz[:, None, None] * gy[None, :, None] * gx[None, None, :]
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


GENERATORS = {"molecule": _molecule, "ct-phantom": _ct_phantom}


def synthetic_volume(name: str, **options) -> Volume:
    """The generated volume ``name`` (``molecule`` or ``ct-phantom``); ``size`` in voxels per axis."""
    if name not in GENERATORS:
        raise VolumeError(f"synthetic:{name}: unknown generator; known: {', '.join(GENERATORS)}")
    return GENERATORS[name](**{k: v for k, v in options.items() if k in ("size", "seed")})
