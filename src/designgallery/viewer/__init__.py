"""The browser viewer: a read-only server for one gallery folder and the static interfaces.

``start_server(folder)`` serves in a background thread (tests, notebooks); ``serve(folder)``
blocks until Ctrl-C (the ``designgallery serve`` command). See docs/viewer.md.

``hierarchy_gallery`` and ``map_gallery`` write synthetic gallery folders whose pictures are
analytic (``spotlight``), for the viewer's tests, benchmark and screenshots;
``kelvin_to_rgb`` is the palette's colour-temperature scale, as the browser computes it.
"""
from ._colour import kelvin_to_rgb
from .server import STATIC, ViewerServer, serve, start_server

__all__ = ["start_server", "serve", "ViewerServer", "STATIC", "hierarchy_gallery", "map_gallery", "spotlight",
           "STAGES", "kelvin_to_rgb"]

_SAMPLES = ("hierarchy_gallery", "map_gallery", "spotlight", "STAGES")


def __getattr__(name):
    # the sample galleries need the media writers (numba, ~0.2 s to import), which serving
    # a gallery never does: they load on first use
    if name in _SAMPLES:
        from . import _sample
        return getattr(_sample, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
