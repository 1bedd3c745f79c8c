"""Codes the lighting kernels share with the Python side: light classes, falloff laws and
visibility states. numba kernels take integers and floats, so each named thing has one
number here, and every module that dispatches on one imports it from here.
"""
from __future__ import annotations

__all__ = ["POINT", "SPOT", "AREA", "LIGHT_CLASS", "FALLOFF_NONE", "FALLOFF_LINEAR",
           "FALLOFF_QUADRATIC", "FALLOFF"]

#: light classes (``LightType.kind``)
POINT, SPOT, AREA = 0, 1, 2
LIGHT_CLASS = {"point": POINT, "spot": SPOT, "area": AREA}

#: falloff laws (``LightType.falloff``): irradiance × (r0 / r) ** code
FALLOFF_NONE, FALLOFF_LINEAR, FALLOFF_QUADRATIC = 0, 1, 2
FALLOFF = {"none": FALLOFF_NONE, "linear": FALLOFF_LINEAR, "quadratic": FALLOFF_QUADRATIC}
