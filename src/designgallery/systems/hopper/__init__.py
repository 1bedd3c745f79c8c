"""The hopper dog (Marks et al. 1997, §4.2): a hopping articulated figure in MuJoCo.

Needs the ``hopper`` extra (``pip install 'designgallery[hopper]'``).
"""
import os

# MuJoCo picks its OpenGL backend when it is first imported, and its default (GLFW) aborts
# the process on a machine without a display. Headless EGL (Mesa) works everywhere here;
# a user's own MUJOCO_GL setting wins.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from ._simulate import FALL_HEIGHT, MIN_HOPS, QUANTITIES, SETTLE, Run, desired, simulate, statistics
from ._system import BASIC_MOTION, HopperSystem, basic_vector, full_space

__all__ = ["HopperSystem", "BASIC_MOTION", "basic_vector", "QUANTITIES", "Run", "simulate", "statistics",
           "desired", "full_space", "SETTLE", "MIN_HOPS", "FALL_HEIGHT"]
