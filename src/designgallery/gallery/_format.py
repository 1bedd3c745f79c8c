"""The gallery format's fixed vocabulary: its schema name, version, file name and error.

Everything the model, the writer and the validator share without depending on one
another lives here, so the three import this module and never each other in a circle.
"""
from __future__ import annotations

__all__ = ["SCHEMA", "VERSION", "GALLERY_FILE", "GalleryError"]

SCHEMA = "designgallery/gallery"
VERSION = 1
GALLERY_FILE = "gallery.json"


class GalleryError(ValueError):
    """A gallery folder or gallery.json that breaks the format.

    Attributes
    ----------
    file : str
        The file (or folder) concerned.
    key : str
        Key path inside gallery.json, e.g. ``entries[3].media.thumb`` ("" for the whole file).
    problem : str
        What is wrong, in one sentence.
    """

    def __init__(self, file, key: str, problem: str):
        self.file, self.key, self.problem = str(file), key, problem
        super().__init__(f"{self.file}: {key}: {problem}" if key else f"{self.file}: {problem}")
