"""Light selection and placement (Marks et al. 1997, §2) and relighting a photograph (fig. 11).

``dg.system("lighting", scene=PATH, hooks=[...], targets=[...])`` and ``dg.system("photo")``.
See ``docs/systems/lighting.md``.
"""
from ._camera import Camera
from ._lights import LightType, default_types
from ._photo import PhotoLightingSystem
from ._scene import Scene, load_scene
from ._systems import LightingSystem

__all__ = ["LightingSystem", "PhotoLightingSystem", "Camera", "LightType", "default_types", "Scene", "load_scene"]
