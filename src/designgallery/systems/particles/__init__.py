"""The particle-system Design Gallery (Marks et al. 1997, §4.3).

``designgallery.system("particles", **options)`` builds a :class:`ParticleSystem`: a beam
of particles refined around an animator's first draft; see ``docs/systems/particles.md``.
"""
from ._engine import MAX_HITS, PARAM_NAMES
from ._scene import DEFAULT_CAMERA, DEFAULT_SURFACES, compile_surfaces
from ._system import CATALOGUE, DRAFT, ParticleSystem

__all__ = ["ParticleSystem", "CATALOGUE", "DRAFT", "DEFAULT_SURFACES", "DEFAULT_CAMERA",
           "compile_surfaces", "PARAM_NAMES", "MAX_HITS"]
