"""designgallery: Design Galleries (Marks et al., SIGGRAPH 1997) for graphics and animation.

The public API is re-exported here; heavy parts load on first use so that
``import designgallery`` and the CLI's ``--help`` stay fast.

>>> import designgallery as dg
>>> space = dg.Space([dg.Real("x", 0, 1), dg.Real("y", 0.1, 10, log=True)])
"""
from __future__ import annotations

import importlib

from . import _threads
from .space import Choice, Integer, Real, Space

__version__ = "0.1.0"

# before any numba kernel picks its threading layer: the tbb wheel's library is not on the
# loader's path inside a virtual environment (see _threads)
_threads.load_tbb()

# public name -> module that defines it
_LAZY = {
    "System": "designgallery.systems",
    "system": "designgallery.systems",
    "available": "designgallery.systems",
    "disperse": "designgallery.dispersion",
    "DispersionResult": "designgallery.dispersion",
    "Metric": "designgallery.metrics",
    "OutputScaling": "designgallery.metrics",
    "MultiResolution": "designgallery.metrics",
    "Evaluator": "designgallery.evaluation",
    "arrange": "designgallery.arrangement",
    "Hierarchy": "designgallery.arrangement",
    "MDSMap": "designgallery.arrangement",
    "Gallery": "designgallery.gallery",
    "read_gallery": "designgallery.gallery",
    "build": "designgallery._build",
    "run_config": "designgallery._build",
}

# the public subpackages and modules, reachable as ``dg.dispersion`` etc. without an import
_SUBMODULES = ("arrangement", "config", "dispersion", "evaluation", "export", "gallery", "media",
               "metrics", "refine", "space", "store", "systems", "testing", "viewer")

__all__ = ["Space", "Real", "Integer", "Choice", "__version__", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'designgallery' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
