"""The gallery folder: write, read and validate (docs/gallery-format.md).

:func:`read_gallery` validates everything the format promises and raises one
:class:`GalleryError` naming the file, the key path (``entries[3].media.thumb``) and
the problem. :meth:`Gallery.write` validates with the same rules before it writes, and
writes atomically (a temporary file renamed over ``gallery.json``).

Where things are:

``_format``
    the schema name and version, the file name ``gallery.json``, :class:`GalleryError`;
``_model``
    :class:`Gallery` (the folder in memory), :func:`read_gallery`, :func:`write_gallery`;
``_writer``
    Python objects to the JSON document (:func:`make_entries`, :func:`system_dict`), and
    the atomic write;
``_validate``
    every rule of the format, one :class:`GalleryError` for the first thing wrong.

Imports run one way: ``_model`` → ``_writer`` → ``_validate`` → ``_format``.
"""
from __future__ import annotations

from ._format import GALLERY_FILE, SCHEMA, VERSION, GalleryError
from ._model import Gallery, read_gallery, write_gallery
from ._writer import library_versions, make_entries, system_dict

__all__ = ["Gallery", "GalleryError", "read_gallery", "write_gallery", "make_entries",
           "SCHEMA", "VERSION", "GALLERY_FILE", "system_dict", "library_versions"]
