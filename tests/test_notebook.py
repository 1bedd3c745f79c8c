"""Gallery._repr_html_: the gallery in a notebook, self-contained."""
import base64
from html.parser import HTMLParser


from _extras_systems import write_tiny_gallery
from designgallery.gallery import read_gallery


class _Cells(HTMLParser):
    """Collects (data-entry, img src) of every figure, and the text."""

    def __init__(self):
        super().__init__()
        self.cells, self.text, self._entry = [], [], None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "figure":
            self._entry = a["data-entry"]
            self.cells.append([self._entry, None])
        elif tag == "img":
            self.cells[-1][1] = a["src"]

    def handle_data(self, data):
        self.text.append(data)


def _parse(html):
    p = _Cells()
    p.feed(html)
    return p.cells, " ".join(p.text)


def test_embeds_the_first_64_thumbnails_in_map_order(tmp_path):
    g, _ = write_tiny_gallery(tmp_path / "g", n=70, seed=2)
    g = read_gallery(g.folder)
    cells, text = _parse(g._repr_html_())
    coords = g.arrangement["coords"]
    by_x = sorted(coords, key=lambda k: coords[k][0])
    assert [c[0] for c in cells] == by_x[:64]
    for eid, src in cells:
        head, b64 = src.split(",", 1)
        assert head == "data:image/png;base64"
        assert base64.b64decode(b64) == g.media_path(eid, "thumb").read_bytes()
    assert "showing 64 of 70 entries" in text
    assert f"designgallery serve {g.folder}" in text


def test_hierarchy_order_is_breadth_first_and_text_is_escaped(tmp_path):
    tree = {"kind": "hierarchy", "branching": 2, "height": 2, "roots": [
        {"entry": "e0003", "children": [{"entry": "e0000", "children": []}]},
        {"entry": "e0001", "children": [{"entry": "e0002", "children": []}]}]}
    g, _ = write_tiny_gallery(tmp_path / "a <b>", n=5, arrangement=tree)
    g.title = "<script>alert(1)</script>"
    html = g._repr_html_()
    cells, text = _parse(html)
    assert [c[0] for c in cells] == ["e0003", "e0001", "e0000", "e0002", "e0004"]
    assert "<script>" not in html and "<script>alert(1)</script>" in text
    assert "designgallery serve 'a <b>'" in text.replace(str(tmp_path) + "/", "")
    assert "5 entries;" in text


def test_missing_thumbnail_shows_a_placeholder(tmp_path):
    g, _ = write_tiny_gallery(tmp_path / "g", n=3)
    g.media_path("e0001").unlink()
    cells, _ = _parse(g._repr_html_())
    assert dict(cells)["e0001"] is None and dict(cells)["e0000"].startswith("data:image/png")
