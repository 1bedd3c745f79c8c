"""The actuated 2-D double pendulum (Marks et al. 1997, §4.1).

``PendulumSystem`` is the Design Gallery system; ``simulate_statistics`` and
``simulate_trajectory`` are the compiled batched integrator; ``simulate_statistics_scalar``
and ``simulate_trajectory_scalar`` the same method one pendulum per thread with the C
library's sines (the benchmarks' baseline); ``trajectory_statistics`` is the output vector
of a given trajectory; ``reference_solution`` an independent Cartesian-coordinate solution
used as truth by the tests; ``world_to_pixel`` where the media draw the bobs.
"""
from ._physics import deriv, energy, simulate_statistics, simulate_trajectory
from ._reference import cartesian_rhs, reference_solution
from ._render import world_to_pixel
from ._scalar import simulate_statistics_scalar, simulate_trajectory_scalar
from ._stats import OUTPUT_NAMES, trajectory_statistics
from ._system import DEFAULT_DT, DEFAULT_DTHETA, MAX_SUBSTEPS, PendulumSystem, pendulum_space

__all__ = ["PendulumSystem", "pendulum_space", "DEFAULT_DT", "DEFAULT_DTHETA", "MAX_SUBSTEPS", "OUTPUT_NAMES",
           "simulate_statistics", "simulate_trajectory", "simulate_statistics_scalar",
           "simulate_trajectory_scalar", "trajectory_statistics", "energy", "deriv", "cartesian_rhs",
           "reference_solution", "world_to_pixel"]
