"""Codes the lighting kernels share with the Python side: light classes, falloff laws and
visibility states. numba kernels take integers and floats, so each named thing has one
number here, and every module that dispatches on one imports it from here (numba reads a
module-level number as a compile-time constant, so a name costs nothing in a kernel).

Visibility states. A visible fraction is a number in [0, 1]; the states below are the
negative codes the shadow arrays hold where there is no fraction yet, each with its own
number, so that a value means the same thing in whichever array it travels:

- a pixel's visibility ``vis (pixels, groups)`` (:mod:`._render`): a fraction, or
  :data:`TRACE`;
- a probe's answer and a lattice level's ``state (points, groups)`` (:mod:`._probe`,
  :mod:`._lattice`): a fraction, :data:`UNREACHED`, or on the fine level :data:`UNPROBED`
  (:data:`QUEUED` while its probes are listed); probed states are ``>= UNREACHED``;
- a lattice level's ``uniform (points, groups)``: a fraction, or :data:`MIXED`.
"""
from __future__ import annotations

__all__ = ["POINT", "SPOT", "AREA", "LIGHT_CLASS", "FALLOFF_NONE", "FALLOFF_LINEAR",
           "FALLOFF_QUADRATIC", "FALLOFF", "UNREACHED", "UNPROBED", "QUEUED", "MIXED", "TRACE"]

#: light classes (``LightType.kind``)
POINT, SPOT, AREA = 0, 1, 2
LIGHT_CLASS = {"point": POINT, "spot": SPOT, "area": AREA}

#: falloff laws (``LightType.falloff``): irradiance × (r0 / r) ** code
FALLOFF_NONE, FALLOFF_LINEAR, FALLOFF_QUADRATIC = 0, 1, 2
FALLOFF = {"none": FALLOFF_NONE, "linear": FALLOFF_LINEAR, "quadratic": FALLOFF_QUADRATIC}

#: probe state: no sample of the light contributes at the point (it faces away, lies
#: outside a spot's cone or behind an area emitter), so no ray was cast
UNREACHED = -1.0
#: probe state of a fine-level lattice point that was not probed (it decides nothing)
UNPROBED = -2.0
#: probe state of a fine-level point listed for probing, until its probe answers
QUEUED = -3.0
#: uniform state of a lattice cell whose corners do not all agree on one fraction
MIXED = -4.0
#: pixel visibility still to be decided by tracing the pixel's own shadow rays
TRACE = -5.0
