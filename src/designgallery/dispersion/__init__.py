"""Dispersion: choose input vectors whose output vectors are maximally spread.

- ``selection`` — Marks et al. (1997), fig. 1: greedy farthest-point choice among random samples.
- ``evolution`` — fig. 4: perturb random members, keep the ones that raise nearest-neighbour distance.
- ``packing`` — the default (ours; see :mod:`._packing`): fig. 1 on an exploration sample,
  fig. 4 with steps of every scale and crowded parents, then a repack from every point
  evaluated. It measured best at the paper's scale (``benchmarks/dispersion_scale.py``).
- ``hybrid`` — novelty-archive sampling with a pool of every evaluated point (ours, tuned at
  n = 64; see :mod:`._hybrid`).
- ``random`` — n random inputs, the baseline.

Dispersion sees arrays and a metric only; it knows nothing about graphics.
"""
from ._api import DEFAULT_METHOD, METHODS, disperse
from ._evolution import in_flight_batches
from ._run import DispersionResult
from ._neighbors import NeighborSet, farthest_point

__all__ = ["disperse", "DEFAULT_METHOD", "DispersionResult", "METHODS", "NeighborSet", "farthest_point",
           "in_flight_batches"]
