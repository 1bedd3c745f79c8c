"""Test galleries: thin wrappers over :mod:`designgallery.viewer._sample` (written per
docs/gallery-format.md with designgallery.media, independent of the arrangement code)."""
from designgallery.viewer._sample import hierarchy_gallery, map_gallery, spotlight  # noqa: F401
