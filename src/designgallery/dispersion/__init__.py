"""Dispersion: choose input vectors whose output vectors are maximally spread.

- ``selection`` — Marks et al. (1997), fig. 1: greedy farthest-point choice among random samples.
- ``evolution`` — fig. 4: perturb random members, keep the ones that raise nearest-neighbour distance.
- ``hybrid`` — selection then evolution aimed at crowded members, with a pool of every evaluated
  point and an adaptive step size (ours; see :mod:`.hybrid`).
- ``random`` — n random inputs, the baseline.

Dispersion sees arrays and a metric only; it knows nothing about graphics.
"""
from ._api import METHODS, disperse
from ._run import DispersionResult
from .neighbors import NeighborSet, farthest_point

__all__ = ["disperse", "DispersionResult", "METHODS", "NeighborSet", "farthest_point"]
