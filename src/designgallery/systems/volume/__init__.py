"""Volume rendering Design Galleries (Marks et al. 1997, §3): transfer functions for a
protein density (``"protein"``) and a CT scan (``"ct"``), on real files or generated volumes.

The parts, each usable on its own: the transfer functions (``protein_tables``,
``ct_tables`` and their colour tables), the data-driven ranges they use (``fog_floor``,
``histogram_warp``, ``multi_otsu``), the ray caster (``cast_composite`` on ``pixel_rays``
of an ``orbit_camera``, with ``cast_samples`` + ``composite`` when many transfer functions
share one view) and generated test volumes (``synthetic_volume``). See
``docs/systems/volume.md``.
"""
from ._histogram import fog_floor, histogram_warp, multi_otsu
from ._loaders import load_volume, loader_for
from ._paraview import evaluate_paraview, read_paraview, to_paraview
from ._render import (RenderParams, cast_composite, cast_composite_images, cast_samples, composite,
                      composite_images, image_pixels, orbit_camera, pixel_rays)
from ._synthetic import synthetic_volume
from ._systems import CTSystem, ProteinSystem, VolumeSystem, choose_pixels, yuv
from ._transfer import (CT_CLASSES, CT_COLOURS, PROTEIN_COLOUR_NAMES, PROTEIN_COLOURS, ct_control_x, ct_tables,
                        lowpass, protein_bands, protein_opacity, protein_tables)
from ._volume import Volume, VolumeError

__all__ = ["ProteinSystem", "CTSystem", "VolumeSystem", "Volume", "VolumeError", "load_volume", "loader_for",
           "to_paraview", "read_paraview", "evaluate_paraview", "choose_pixels", "yuv",
           # transfer functions
           "PROTEIN_COLOURS", "PROTEIN_COLOUR_NAMES", "CT_COLOURS", "CT_CLASSES", "lowpass", "protein_opacity",
           "protein_bands", "protein_tables", "ct_control_x", "ct_tables",
           # data-driven ranges
           "fog_floor", "histogram_warp", "multi_otsu",
           # the ray caster
           "RenderParams", "orbit_camera", "pixel_rays", "image_pixels", "cast_samples", "composite",
           "composite_images", "cast_composite", "cast_composite_images",
           "synthetic_volume"]
