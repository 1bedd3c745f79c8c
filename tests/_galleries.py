"""Test galleries: the viewer's sample galleries (:mod:`designgallery.viewer`), written per
docs/gallery-format.md with designgallery.media, independent of the arrangement code."""
from designgallery.viewer import hierarchy_gallery, map_gallery, spotlight

__all__ = ["hierarchy_gallery", "map_gallery", "spotlight", "assert_spoiled_is_named"]


def assert_spoiled_is_named(folder, spoil, key, words):
    """Apply ``spoil(doc)`` to the folder's gallery.json; reading the folder must then fail
    with an error naming ``key`` whose problem contains ``words``."""
    import json

    import pytest

    from designgallery.gallery import GalleryError, read_gallery
    path = folder / "gallery.json"
    doc = json.loads(path.read_text())
    spoil(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(GalleryError) as e:
        read_gallery(folder)
    assert e.value.key == key, str(e.value)
    assert words in e.value.problem, str(e.value)
