"""The interface every Design Gallery system implements.

A *system* bundles what the paper's four elements need (Marks et al. 1997, §1): an input
space, a mapping from input vectors to output vectors, a distance metric on output
vectors, and a way to render media (images, animations) for the chosen entries. Systems
know nothing about dispersion or arrangement: they map batches and render media.

Subclasses must be picklable (the mapping is shipped to worker processes or a Dask
cluster): keep open files and compiled handles out of the instance state, or rebuild
them lazily.
"""
from __future__ import annotations

from pathlib import Path
from types import MappingProxyType
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np

from ..space import Space

__all__ = ["System"]


class System:
    """Base class of a Design Gallery system.

    Attributes a subclass sets (usually in ``__init__``)
    ----------------------------------------------------
    space : Space
        The input space.
    output_names : list of str
        One name per output-vector dimension (``d_out`` of them).
    metric : str or designgallery.metrics.Metric
        ``"euclidean"`` or ``"manhattan"`` (or a weighted metric object).
    scale : dict or None
        Output scaling the dispersion should apply, as keyword arguments of
        ``designgallery.metrics.OutputScaling`` (e.g. ``{"log": [6, 7], "equalize": True}``);
        ``None`` when the output vector already carries its own weights (eq. 1).
    defaults : dict
        Dispersion and arrangement defaults, keys as in a config's ``[dispersion]`` and
        ``[arrangement]`` tables: ``method``, ``n``, ``trials`` or ``samples``, ``batch``,
        ``arrangement`` (``"map"`` or ``"hierarchy"``), ``branching``, ``height``.
        A subclass assigns its own dict; the base class's is empty and read-only.
    """

    name: ClassVar[str] = "system"
    #: media kinds this system's ``render`` produces (see docs/gallery-format.md)
    media_kinds: ClassVar[tuple[str, ...]] = ("thumb",)

    space: Space
    output_names: list[str]
    metric: Any = "euclidean"
    scale: dict | None = None
    # read-only: a class-level dict would be one object shared by every system that does
    # not assign its own, so one system's change would reach all of them
    defaults: Mapping[str, Any] = MappingProxyType({})

    # -- the mapping ----------------------------------------------------------------
    def map(self, X: np.ndarray) -> np.ndarray:
        """Map a batch ``(b, d_in)`` of input vectors (native units) to ``(b, d_out)``.

        A row of NaN marks an invalid output (a simulation that blew up, a figure that
        fell); it is discarded by the dispersion. Deterministic: the same row gives the
        same output whatever batch it arrives in.
        """
        raise NotImplementedError

    # -- media ------------------------------------------------------------------------
    def render(self, X: np.ndarray, folder: Path, ids: Sequence[str], progress=None) -> list[dict]:
        """Render media for the chosen entries into ``folder`` (the gallery's ``media/``).

        Returns one dict per row, in the gallery format's ``media`` shape (paths relative
        to the gallery folder, e.g. ``{"thumb": "media/e0001.thumb.png", ...}``), plus an
        optional ``"detail"`` dict of extra key/values for the pop-up.
        """
        raise NotImplementedError

    def arrangement_features(self, media_folder: Path, X: np.ndarray) -> np.ndarray | None:
        """Optional features ``(n, k)`` on which the arrangement measures distance.

        The paper (§3.3) computes the map from the full-size images rather than from the
        short output vectors; a system that can, returns them here (called after
        ``render``). ``None`` means: arrange on the output vectors.
        """
        return None

    # -- exports -----------------------------------------------------------------------
    export_formats: ClassVar[tuple[str, ...]] = ("json",)

    def export(self, x: np.ndarray, fmt: str = "json") -> tuple[str, bytes]:
        """Export one input vector: returns ``(file_suffix, content)``."""
        import json
        if fmt != "json":
            raise ValueError(f"{self.name} exports {', '.join(self.export_formats)}, not {fmt!r}")
        rec = self.space.to_dicts(np.asarray(x, float)[None])[0]
        return ".json", json.dumps({"system": self.name, "input": rec}, indent=2).encode()

    # -- description -------------------------------------------------------------------
    def options(self) -> dict:
        """The keyword options this instance was made with (stored in provenance)."""
        return dict(getattr(self, "_options", {}))

    def fingerprint(self) -> dict:
        """What identifies this system's mapping (see :mod:`designgallery._fingerprint`).

        The run store keeps it and refuses to resume a run whose fingerprint changed, since
        replayed outputs would otherwise hide a change of the mapping's code. A subclass
        whose mapping depends on more (an external program, a file) adds it here.
        """
        from .. import __version__
        from .._fingerprint import source_hashes
        cls = type(self)
        return {"designgallery": __version__, "class": f"{cls.__module__}:{cls.__qualname__}",
                "options": self.options(), "sources": source_hashes(cls)}

    @property
    def d_in(self) -> int:
        return self.space.d

    @property
    def d_out(self) -> int:
        return len(self.output_names)

    def __repr__(self):
        return f"<{type(self).__name__} {self.name!r}: {self.d_in} inputs → {self.d_out} outputs>"
