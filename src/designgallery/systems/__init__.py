"""Built-in Design Gallery systems, loaded lazily so the core stays light.

``designgallery.system(name, **options)`` builds one; ``available()`` lists them.
"""
from __future__ import annotations

import importlib
import importlib.util

from ._base import System
from ._restrict import Restricted

__all__ = ["System", "Restricted", "system", "available", "load_system_class", "REGISTRY"]

#: name → ("module", "class", one-line summary). Heavy systems import their extras only here.
REGISTRY: dict[str, tuple[str, str, str]] = {
    "blobs": ("designgallery.systems.blobs", "BlobsSystem",
              "Gaussian blobs on a 32x25 image: a tiny system for tests and tutorials"),
    "pendulum": ("designgallery.systems.pendulum", "PendulumSystem",
                 "motor-driven 2-D double pendulum (paper §4.1)"),
    "protein": ("designgallery.systems.volume", "ProteinSystem",
                "opacity and colour transfer functions for a protein electron density (paper §3)"),
    "ct": ("designgallery.systems.volume", "CTSystem",
           "opacity transfer function for a CT scan segmented into air, fat, muscle, bone (paper §3.4)"),
    "lighting": ("designgallery.systems.lighting", "LightingSystem",
                 "light selection and placement in a 3-D scene (paper §2)"),
    "photo": ("designgallery.systems.lighting", "PhotoLightingSystem",
              "synthetic lighting of a photograph (paper §2.4, fig. 11)"),
    "particles": ("designgallery.systems.particles", "ParticleSystem",
                  "a particle beam refined around an animator's sketch (paper §4.3)"),
    "hopper": ("designgallery.systems.hopper", "HopperSystem",
               "a hopping articulated figure in MuJoCo (paper §4.2)"),
    "blender": ("designgallery.systems.blender", "BlenderSystem",
                "any .blend file's parameters, rendered by Cycles (pip install 'designgallery[blender]')"),
    "blender-lights": ("designgallery.systems.blender", "BlenderLightsSystem",
                       "the paper's light placement (§2) on a .blend scene, rendered by Cycles"),
    "command": ("designgallery.systems.command", "CommandSystem",
                "any external program as the mapping"),
}


def load_system_class(name: str) -> type[System]:
    """The class of the built-in system ``name``, its module imported on first use.

    Raises
    ------
    ValueError
        When ``name`` is not in :data:`REGISTRY`.
    ImportError
        When the system needs an optional package that is not installed (the message names
        it), or when a module of the package itself cannot be imported.
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown system {name!r}; built-in systems are: {', '.join(sorted(REGISTRY))}")
    module, cls, _ = REGISTRY[name]
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name and (e.name == "designgallery" or e.name.startswith("designgallery.")):
            # every registered module ships with the package: this is a broken install or a
            # bug, never a system that "is not available"
            raise ImportError(f"system {name!r} could not be imported ({e}); "
                              f"the designgallery installation is broken") from e
        raise ImportError(f"system {name!r} needs the package {e.name!r}: "
                          f"pip install 'designgallery[all]'") from None
    return getattr(mod, cls)


def system(name: str, **options) -> System:
    """Build the built-in system ``name`` with its keyword options."""
    return load_system_class(name)(**options)


def available() -> dict[str, str]:
    """``{name: summary}`` of the systems whose modules exist in this install."""
    out = {}
    for name, (module, _, summary) in REGISTRY.items():
        if importlib.util.find_spec(module) is not None:
            out[name] = summary
    return out
