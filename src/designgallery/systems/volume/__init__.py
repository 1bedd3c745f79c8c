"""Volume rendering Design Galleries (Marks et al. 1997, §3): transfer functions for a
protein density (``"protein"``) and a CT scan (``"ct"``), on real files or generated volumes.

See ``docs/systems/volume.md``.
"""
from ._loaders import load_volume, loader_for
from ._paraview import evaluate_paraview, read_paraview, to_paraview
from ._systems import CTSystem, ProteinSystem, VolumeSystem, choose_pixels, yuv
from ._volume import Volume, VolumeError

__all__ = ["ProteinSystem", "CTSystem", "VolumeSystem", "Volume", "VolumeError", "load_volume", "loader_for",
           "to_paraview", "read_paraview", "evaluate_paraview", "choose_pixels", "yuv"]
