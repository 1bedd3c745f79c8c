"""The gallery model: :class:`Gallery`, a validated gallery folder in memory, and its
reading and writing (:func:`read_gallery`, :meth:`Gallery.write`).

A gallery is the product of a Design Gallery run (Marks et al. 1997): the chosen
entries (input vector, output vector, media), their arrangement (a hierarchy, §2.3, or
a 2-D map, §3.3), the dispersion's convergence trace and the provenance of the run. It
lives in one folder — ``gallery.json`` plus media files — so that any program that
writes the format can be browsed, and the viewer needs nothing outside it.

A :class:`Gallery` only ever holds a document that passed the validator: reading checks
before it builds one, and writing checks before it writes (:mod:`._writer`).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..space import Space
from ._format import GALLERY_FILE, GalleryError
from ._validate import check_gallery
from ._writer import write_document

__all__ = ["Gallery", "read_gallery", "write_gallery"]

@dataclass
class Gallery:
    """A validated gallery folder (see docs/gallery-format.md for every field).

    Attributes
    ----------
    folder : Path
    title : str
    system : dict
        ``name``, ``options``, ``space``, ``output_names``, ``metric``, ``media_kinds``, ``palette``.
    entries : list of dict
        ``id``, ``input`` (by dimension name), ``output``, ``media``, optional ``detail``.
    arrangement : dict
        ``{"kind": "hierarchy", ...}`` or ``{"kind": "map", ...}``.
    trace : dict
        Convergence trace (lists ``evaluations``, ``min_nn``, ``mean_nn``); may be empty.
    provenance : dict
    atlas : dict
        Thumbnail sheets by picture name (``thumb`` or a stage name); may be empty.
    """

    folder: Path
    title: str
    system: dict
    entries: list
    arrangement: dict
    trace: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    atlas: dict = field(default_factory=dict)

    @property
    def stages(self) -> list[str]:
        """Names of the thumbnail stages (``system.stages``; empty when the gallery has none)."""
        return list(self.system.get("stages") or [])

    @property
    def path(self) -> Path:
        return self.folder / GALLERY_FILE

    @property
    def space(self) -> Space:
        return Space.from_dict_list(self.system["space"])

    @property
    def ids(self) -> list[str]:
        return [e["id"] for e in self.entries]

    def __len__(self) -> int:
        return len(self.entries)

    def index(self, id: str) -> int:
        """Position of entry ``id`` in :attr:`entries`."""
        idx = self.__dict__.get("_index")
        if idx is None or len(idx) != len(self.entries):
            idx = self.__dict__["_index"] = {e["id"]: i for i, e in enumerate(self.entries)}
        if id not in idx:
            raise KeyError(f"{self.path}: no entry {id!r}")
        return idx[id]

    def entry(self, id: str) -> dict:
        """The entry record with this id."""
        return self.entries[self.index(id)]

    def inputs_array(self) -> np.ndarray:
        """Input vectors ``(n, d_in)`` in native units (a choice as its option index)."""
        return self.space.from_dicts([e["input"] for e in self.entries])

    def outputs_array(self) -> np.ndarray:
        """Output vectors ``(n, d_out)``."""
        return np.array([e["output"] for e in self.entries], dtype=float).reshape(len(self.entries), -1)

    def media_path(self, id: str, kind: str = "thumb") -> Path | None:
        """Absolute path of an entry's media file of ``kind`` (None when it has none)."""
        m = self.entry(id)["media"].get(kind)
        if m is None:
            return None
        return self.folder / (m["path"] if isinstance(m, dict) else m)

    # -- notebooks -------------------------------------------------------------------
    #: how many thumbnails :meth:`_repr_html_` embeds
    html_limit = 64


    def _repr_html_(self) -> str:
        """The gallery in a Jupyter notebook: a grid of the first :attr:`html_limit` thumbnails.

        Thumbnails are embedded as ``data:`` URIs, so the page works in a static notebook
        (nbviewer, an exported HTML file); each carries ``data-entry="<id>"`` and a tooltip
        with its input vector. A last line says how to browse the whole gallery
        (``designgallery serve FOLDER``).
        """
        from .._notebook import gallery_html
        return gallery_html(self, limit=self.html_limit)

    # -- writing ---------------------------------------------------------------------
    @classmethod
    def write(cls, folder, *, title: str, system, entries: Sequence[dict], arrangement,
              trace: dict | None = None, provenance: dict | None = None,
              atlas: dict | None = None) -> "Gallery":
        """Validate and write ``<folder>/gallery.json`` atomically; return the :class:`Gallery`.

        Parameters
        ----------
        folder : path
            The gallery folder (created if missing); media files named by the entries
            must already be in it.
        title : str
        system : dict or designgallery.System
            A ``System`` instance is described by its name, options, space, output names,
            metric, media kinds and ``palette`` attribute.
        entries : sequence of dict
            Gallery-format entries; ``input`` may also be a row ``(d_in,)`` in native
            units, ``output`` an array (stored with 8 significant digits).
        arrangement : dict, Hierarchy or MDSMap
            An arrangement object is converted with ``to_json(ids)``.
        trace : dict, optional
            Lists of numbers; non-finite values are stored as ``null``.
        provenance : dict, optional
            ``created`` and ``versions`` are filled in when missing.
        atlas : dict, optional
            Thumbnail sheets (one image holding every thumbnail, so a viewer loads one file
            instead of n; see :mod:`designgallery._atlas`), by picture name.
        """
        folder = Path(folder)
        data = write_document(folder, title=title, system=system, entries=entries, arrangement=arrangement,
                              trace=trace, provenance=provenance, atlas=atlas)
        return cls(folder=folder, title=title, system=data["system"], entries=data["entries"],
                   arrangement=data["arrangement"], trace=data["trace"], provenance=data["provenance"],
                   atlas=data.get("atlas") or {})


def write_gallery(folder, **kwargs) -> Gallery:
    """Same as :meth:`Gallery.write`."""
    return Gallery.write(folder, **kwargs)


def read_gallery(folder, *, check_media: bool = True) -> Gallery:
    """Read and validate a gallery folder (or its gallery.json).

    Reading parses JSON and checks it; it never imports or runs anything the gallery
    names (a gallery is data, docs/trust.md).

    Raises
    ------
    GalleryError
        Naming the file, the key path and the problem, for the first thing wrong.
    """
    folder = Path(folder)
    if folder.name == GALLERY_FILE and folder.is_file():
        folder = folder.parent
    path = folder / GALLERY_FILE
    if not folder.is_dir():
        raise GalleryError(folder, "", "is not a folder (a gallery is a folder holding gallery.json)")
    if not path.is_file():
        raise GalleryError(path, "", "is missing: this folder is not a gallery")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise GalleryError(path, "", f"is not UTF-8 text ({e.reason} at byte {e.start})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise GalleryError(path, "", f"is not valid JSON: {e.msg} at line {e.lineno} column {e.colno}") from None
    check_gallery(data, path, folder, check_media=check_media)
    return Gallery(folder=folder, title=data["title"], system=data["system"], entries=data["entries"],
                   arrangement=data["arrangement"], trace=data.get("trace") or {},
                   provenance=data.get("provenance") or {}, atlas=data.get("atlas") or {})
