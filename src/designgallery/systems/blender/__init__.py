"""Design Galleries for Blender scenes (``pip install 'designgallery[blender]'``).

``dg.system("blender", blend=PATH, parameters=[...])``: any ``.blend`` file's parameters,
rendered by Cycles on the CPU; ``dg.system("blender-lights", blend=PATH, hooks=[...],
targets=[...])``: the paper's light placement (§2) on the user's own scene. ``bpy`` is
imported only when a file is opened. See ``docs/systems/blender.md``.
"""
from ._example import EXAMPLE_PARAMETERS, example_blend, write_example
from ._lights import BlenderLightsSystem
from ._system import BlenderSystem

__all__ = ["BlenderSystem", "BlenderLightsSystem", "example_blend", "write_example", "EXAMPLE_PARAMETERS"]
