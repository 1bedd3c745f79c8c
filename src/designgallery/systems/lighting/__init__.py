r"""Light selection and placement (Marks et al. 1997, §2) and relighting a photograph (fig. 11).

``dg.system("lighting", scene=PATH, hooks=[...], targets=[...])`` and ``dg.system("photo")``.
See ``docs/systems/lighting.md``; the renderer's measurements are in
``docs/systems/lighting-renderer-notes.md``, the system's in ``lighting-system-notes.md``.

The package map
---------------
Where to look, by what you are after (one module each):

======================  ==============  ====================================================
                        module          what it holds
======================  ==============  ====================================================
**scene**               ``_mesh``       the scene model: ``Scene`` (one triangle soup of named
                                        parts), ``select_faces`` (glob → face mask), the one
                                        triangle-soup join
\                       ``_scene``      loaders: OBJ+MTL, glTF/PLY through trimesh, ``compose``
\                       ``_room``       the built-in demo room
\                       ``_camera``     the fixed pinhole camera (primary rays)
\                       ``_stereo``     the proxy from a stereo pair: semi-global matching
\                       ``_planes``     the reconstruction aggregated into planes (RANSAC)
**render**              ``_embree``     Embree scenes (embreex's, or numba 16-ray packets)
\                       ``_parallel``   the renderer's thread pool and ``unoccluded``
\                       ``_gbuffer``    ``Tracer`` and the G-buffer of primary hits, traced once
\                       ``_constants``  the codes of light classes, falloffs, visibility states
\                       ``_shading``    the arithmetic of one light sample: point/spot
                                        irradiance, the area integrand, N·H, powers
\                       ``_emitter``    an area light's sum over its emitter (Gauss–Legendre)
\                       ``_tiles``      shading a tile of pixels for a batch of lights
\                       ``_probe``      the one place shadow rays are cast
\                       ``_lattice``    full-size shadows: probes every few pixels, then
                                        classification of the pixels between them
\                       ``_render``     the drivers: light arrays, visibility groups, chunks
**system**              ``_lights``     light types and the candidate set L (hooks × types)
\                       ``_output``     the eq. 1 output vector (multi-resolution luminance)
\                       ``_systems``    ``LightingSystem``: mapping, dim-light cutoff,
                                        exposure, media
\                       ``_photo``      the photo system (fig. 11): a photograph and its proxy
\                       ``_export``     JSON and glTF (``KHR_lights_punctual``) export
======================  ==============  ====================================================

Three questions a newcomer asks, answered by the map:

- *Where would a new light class go?* ``_shading`` (its arithmetic; it registers a code in
  ``_constants`` beside point, spot and area, and a kind in ``_lights``).
- *Where are full-size shadows computed?* ``_lattice`` (its rays go through ``_probe``).
- *Where is the eq. 1 vector built?* ``_output``.

Imports run one way: the system modules use the render and scene modules, which never import
a system module; no module imports one that imports it back (``tests/test_import_graph.py``).
"""
from ._camera import Camera
from ._lights import LightType, default_types
from ._mesh import Part, Scene, join_parts, select_faces
from ._photo import PhotoLightingSystem, depth_mesh, motorcycle, reconstruct
from ._planes import PlaneFit, fit_planes
from ._room import ROOM_CAMERA, ROOM_HOOKS, ROOM_TARGETS, build_room
from ._scene import compose, load_obj, load_scene
from ._stereo import bad_pixel_rate, read_calibration, sgbm_disparity
from ._systems import LightingSystem

__all__ = ["LightingSystem", "PhotoLightingSystem", "Camera", "LightType", "default_types",
           "Part", "Scene", "load_scene", "load_obj", "compose", "select_faces", "join_parts",
           "build_room", "ROOM_HOOKS", "ROOM_TARGETS", "ROOM_CAMERA",
           "motorcycle", "reconstruct", "depth_mesh", "fit_planes", "PlaneFit", "sgbm_disparity",
           "bad_pixel_rate", "read_calibration"]
