"""The :class:`Volume` every loader returns, and the error every loader raises."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Volume", "VolumeError"]


class VolumeError(ValueError):
    """A volume file is missing, malformed or truncated; the message names the file."""


@dataclass
class Volume:
    """A scalar volume on a regular grid.

    Attributes
    ----------
    data : ndarray, float32, shape (nz, ny, nx)
        Sample values, indexed ``[z, y, x]`` (x varies fastest in memory), in the file's
        units after any rescaling the file itself asks for (DICOM rescale slope/intercept,
        NIfTI ``scl_slope``/``scl_inter``).
    spacing : tuple of 3 floats
        Voxel size ``(dx, dy, dz)`` along x, y, z, in the file's length unit (mm for medical
        images, Å for densities; 1 where a file gives none).
    origin : tuple of 3 floats
        World position ``(x, y, z)`` of voxel ``[0, 0, 0]``, informational (the renderer
        centres the volume).
    source : str
        Path or generator name the volume came from.
    units : str
        What the values are (``"HU"``, ``"e/A^3"``, ``""`` when unknown).
    meta : dict
        Format-specific extras (header fields), JSON-able.
    """

    data: np.ndarray
    spacing: tuple = (1.0, 1.0, 1.0)
    origin: tuple = (0.0, 0.0, 0.0)
    source: str = ""
    units: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        data = np.ascontiguousarray(self.data, dtype=np.float32)
        if data.ndim != 3:
            raise VolumeError(f"{self.source or 'volume'}: expected a 3-D array, got shape {data.shape}")
        if min(data.shape) < 2:
            raise VolumeError(f"{self.source or 'volume'}: every axis needs at least 2 samples, "
                              f"got shape (z, y, x) = {data.shape}")
        if not np.all(np.isfinite(data)):
            bad = int(np.count_nonzero(~np.isfinite(data)))
            raise VolumeError(f"{self.source or 'volume'}: {bad} voxels are NaN or infinite")
        sp = tuple(float(s) for s in self.spacing)
        if len(sp) != 3 or not all(np.isfinite(s) and s > 0 for s in sp):
            raise VolumeError(f"{self.source or 'volume'}: voxel spacing must be 3 positive numbers, got {sp}")
        self.data = data
        self.spacing = sp
        self.origin = tuple(float(o) for o in self.origin)

    @property
    def shape(self) -> tuple:
        """``(nz, ny, nx)``."""
        return self.data.shape

    @property
    def value_range(self) -> tuple:
        """``(min, max)`` of the data values."""
        return float(self.data.min()), float(self.data.max())

    @property
    def extent(self) -> tuple:
        """Physical size ``(x, y, z)`` between the first and last voxel centres."""
        nz, ny, nx = self.data.shape
        return ((nx - 1) * self.spacing[0], (ny - 1) * self.spacing[1], (nz - 1) * self.spacing[2])

    def describe(self) -> dict:
        lo, hi = self.value_range
        return {"source": self.source, "shape_zyx": list(self.shape), "spacing_xyz": list(self.spacing),
                "origin_xyz": list(self.origin), "value_range": [lo, hi], "units": self.units}
