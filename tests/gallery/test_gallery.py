"""The gallery folder (docs/gallery-format.md): round trip, and bad folders named clearly."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import designgallery as dg
from designgallery.gallery import Gallery, GalleryError, make_entries, read_gallery
from designgallery.media import write_animation, write_linear, write_png
from designgallery.systems import System

SPACE = dg.Space([dg.Real("r1", 0.3, 3.0, log=True), dg.Integer("k", 1, 5),
                  dg.Choice("type", ["point", "spot"])])
N = 6


def _media(folder: Path, ids):
    media = []
    for i, eid in enumerate(ids):
        write_png(folder / "media" / f"{eid}.thumb.png", np.full((4, 5, 3), 40 * i, np.uint8))
        rec = {"thumb": f"media/{eid}.thumb.png"}
        if i == 0:
            lin = write_linear(folder / "media" / f"{eid}.full.f16.gz", np.ones((2, 3, 3)) * 0.5)
            anim = write_animation(folder / "media" / f"{eid}.anim.png", np.zeros((3, 2, 2, 3), np.uint8), fps=10)
            rec["linear"] = {"path": f"media/{eid}.full.f16.gz", **lin}
            rec["animation"] = {"path": f"media/{eid}.anim.png", **anim}
            rec["detail"] = {"energy": 3.25}       # a render record's pop-up key/values
        if i == 1:
            write_png(folder / "media" / f"{eid}.detail.png", np.zeros((3, 3), np.uint8))
            rec["detail"] = {"path": f"media/{eid}.detail.png"}   # a render record's picture
        media.append(rec)
    return media


@pytest.fixture
def good(tmp_path):
    """A valid gallery folder with a hierarchy arrangement; returns its folder."""
    rng = np.random.default_rng(0)
    X = SPACE.sample(N, rng)
    Y = rng.normal(size=(N, 3))
    ids = [f"e{i:04d}" for i in range(N)]
    entries = make_entries(SPACE, X, Y, _media(tmp_path, ids), ids)
    system = {"name": "toy", "options": {"a": 1}, "space": SPACE.as_dicts(), "output_names": ["a", "b", "c"],
              "metric": "euclidean", "media_kinds": ["thumb"], "palette": False}
    Gallery.write(tmp_path, title="Toy", system=system, entries=entries,
                  arrangement=dg.arrange(Y, kind="hierarchy", branching=2, height=2),
                  trace={"evaluations": [6, 12], "min_nn": np.array([0.1, np.inf]), "mean_nn": [0.5, 0.6]},
                  provenance={"seed": 0, "config": {"n": N}, "timings": {"dispersion_s": 0.5}})
    return tmp_path, X, Y


def test_round_trip(good):
    folder, X, Y = good
    g = read_gallery(folder)
    assert g.title == "Toy" and len(g) == N and g.ids == [f"e{i:04d}" for i in range(N)]
    assert g.space == SPACE
    assert np.allclose(g.inputs_array(), X, rtol=1e-12)
    assert np.allclose(g.outputs_array(), Y, rtol=1e-7)
    assert g.entry("e0000")["detail"] == {"energy": 3.25}
    assert g.entry("e0001")["media"]["detail"] == "media/e0001.detail.png" and "detail" not in g.entry("e0001")
    assert g.entry("e0000")["media"]["animation"]["frames"] == 3
    assert g.media_path("e0002").is_file() and g.media_path("e0002", "full") is None
    assert g.arrangement["kind"] == "hierarchy" and g.arrangement["branching"] == 2
    assert g.trace["min_nn"] == [0.1, None]              # non-finite stored as null
    assert g.provenance["seed"] == 0 and "numpy" in g.provenance["versions"]
    assert g.provenance["created"].endswith("Z")
    data = json.loads((folder / "gallery.json").read_text())
    assert data["schema"] == "designgallery/gallery" and data["version"] == 1
    assert not list(folder.glob(".gallery.json*"))       # no temporary file left behind
    with pytest.raises(KeyError, match="e9999"):
        g.entry("e9999")


def test_write_from_system_and_map(tmp_path):
    class Toy(System):
        name = "toy"
        media_kinds = ("thumb",)
        palette = True

        def __init__(self, *, k=2):
            self.space, self.output_names, self.metric = SPACE, ["a", "b"], "manhattan"
            self._options = {"k": k}

    rng = np.random.default_rng(1)
    X, Y = SPACE.sample(4, rng), rng.normal(size=(4, 2))
    ids = [f"m{i}" for i in range(4)]
    media = _media(tmp_path, ids)
    entries = [{"id": i, "input": x, "output": y, "media": {"thumb": m["thumb"]}}
               for i, x, y, m in zip(ids, X, Y, media)]     # input as a native-unit row
    Gallery.write(tmp_path, title="Map", system=Toy(k=3), entries=entries,
                  arrangement=dg.arrange(Y, kind="map").to_json(ids, on="media"))
    g = read_gallery(tmp_path / "gallery.json")
    assert g.system["name"] == "toy" and g.system["options"] == {"k": 3}
    assert g.system["metric"] == "manhattan" and g.system["palette"] is True
    assert np.allclose(g.inputs_array(), X)
    assert set(g.arrangement["coords"]) == set(ids) and g.arrangement["on"] == "media"


def test_write_refuses_a_bad_gallery_and_keeps_the_old_one(good):
    folder, _, _ = good
    before = (folder / "gallery.json").read_text()
    g = read_gallery(folder)
    entries = [dict(e) for e in g.entries]
    entries[1] = {**entries[1], "id": entries[0]["id"]}
    with pytest.raises(GalleryError, match=r"entries\[1\]\.id"):
        Gallery.write(folder, title="x", system=g.system, entries=entries, arrangement=g.arrangement)
    assert (folder / "gallery.json").read_text() == before


def test_write_with_a_bad_system_names_the_system_not_the_inputs(good):
    folder, _, _ = good
    g = read_gallery(folder)
    rows = [{**e, "input": list(e["input"].values())} for e in g.entries]     # rows need the space
    with pytest.raises(GalleryError) as info:
        Gallery.write(folder, title="x", system={**g.system, "space": "r1, k, type"}, entries=rows,
                      arrangement=g.arrangement)
    assert info.value.key == "system.space" and "a list of dimensions" in info.value.problem


# -- bad folders: (how to spoil the JSON, the key path, words of the problem) ----------------
def _set(path, value):
    def f(d):
        obj = d
        for k in path[:-1]:
            obj = obj[k]
        obj[path[-1]] = value
    return f


def _del(path):
    def f(d):
        obj = d
        for k in path[:-1]:
            obj = obj[k]
        del obj[path[-1]]
    return f


def _twice(d):
    r = d["arrangement"]["roots"]
    r[1]["children"][0]["entry"] = r[0]["entry"]


def _too_wide(d):
    d["arrangement"]["roots"].append({"entry": "e0005", "children": []})


BAD = [
    (_set(["schema"], "something/else"), "schema", "must be 'designgallery/gallery'"),
    (_set(["version"], 7), "version", "newer than this reader"),
    (_del(["entries"]), "entries", "is missing"),
    (_set(["entries"], []), "entries", "is empty"),
    (_set(["title"], 3), "title", "must be a string"),
    (_set(["entries", 1, "id"], "e0000"), "entries[1].id", "already the id of entries[0]"),
    (_set(["entries", 2, "id"], "e 2/x"), "entries[2].id", "only letters, digits"),
    (_del(["entries", 3, "input", "r1"]), "entries[3].input.r1", "is missing"),
    (_set(["entries", 3, "input", "zz"], 1.0), "entries[3].input.zz", "not a dimension"),
    (_set(["entries", 0, "input", "type"], "flood"), "entries[0].input.type", "not one of the options"),
    (_set(["entries", 0, "input", "r1"], 99.0), "entries[0].input.r1", "outside the dimension's range"),
    (_set(["entries", 0, "input", "k"], 2.5), "entries[0].input.k", "must be an integer"),
    (_set(["entries", 4, "output"], [1.0, 2.0]), "entries[4].output", "has 2 values but"),
    (_set(["entries", 4, "output", 1], "big"), "entries[4].output[1]", "must be a number"),
    (_set(["entries", 3, "media", "thumb"], "media/nothere.png"), "entries[3].media.thumb", "does not exist"),
    (_set(["entries", 3, "media", "thumb"], "/etc/passwd"), "entries[3].media.thumb", "relative path"),
    (_set(["entries", 3, "media", "thumb"], "../outside.png"), "entries[3].media.thumb", "leaves the gallery"),
    (_del(["entries", 2, "media", "thumb"]), "entries[2].media.thumb", "needs a thumbnail"),
    (_del(["entries", 0, "media", "animation", "frames"]), "entries[0].media.animation.frames", "is missing"),
    (_set(["entries", 0, "media", "linear", "width"], 0), "entries[0].media.linear.width", "positive integer"),
    (_set(["system", "space", 1, "kind"], "complex"), "system.space[1]", "unknown kind"),
    (_set(["system", "space", 1, "low"], float("-inf")), "system.space[1]", "infinite bound"),
    (_del(["system", "output_names"]), "system.output_names", "is missing"),
    (_set(["arrangement", "kind"], "spiral"), "arrangement.kind", "'hierarchy' or 'map'"),
    (_set(["arrangement", "roots", 0, "entry"], "e0042"), "arrangement.roots[0].entry", "not the id of any entry"),
    (_twice, ".entry", "already placed at arrangement.roots[0]"),
    (_too_wide, "arrangement.roots", "more than the branching factor 2"),
    (_set(["arrangement"], {"kind": "map", "coords": {"e0000": [0.1, float("nan")]}}),
     "arrangement.coords.e0000[1]", "must be finite"),
    (_set(["arrangement"], {"kind": "map", "coords": {"e0000": [0.1]}}), "arrangement.coords.e0000", "[x, y]"),
    (_set(["trace", "mean_nn"], [0.5]), "trace", "equal lengths"),
    (_set(["provenance", "seed"], "zero"), "provenance.seed", "integer or null"),
    (_set(["entries", 1, "detail"], {"x": float("inf")}), "entries[1].detail.x", "must be finite"),
]


@pytest.mark.parametrize("spoil,key,words", BAD, ids=[f"{i}:{b[1]}" for i, b in enumerate(BAD)])
def test_bad_gallery_json_names_key_and_problem(good, spoil, key, words):
    folder, _, _ = good
    path = folder / "gallery.json"
    data = json.loads(path.read_text())
    spoil(data)
    path.write_text(json.dumps(data))                     # NaN/Infinity written as JSON extensions
    with pytest.raises(GalleryError) as info:
        read_gallery(folder)
    err = info.value
    assert err.file == str(path)
    assert key in err.key, (err.key, str(err))
    assert words in err.problem, str(err)
    assert str(err).startswith(f"{path}: ")


def test_missing_folder_file_and_broken_json(tmp_path):
    with pytest.raises(GalleryError, match="is not a folder"):
        read_gallery(tmp_path / "nowhere")
    with pytest.raises(GalleryError, match="gallery.json: is missing"):
        read_gallery(tmp_path)
    (tmp_path / "gallery.json").write_text('{"schema": "designgallery/gallery",\n "version": 1,,}')
    with pytest.raises(GalleryError, match="not valid JSON.*line 2 column 15"):
        read_gallery(tmp_path)
    (tmp_path / "gallery.json").write_text("[1, 2]")
    with pytest.raises(GalleryError, match="must hold a JSON object"):
        read_gallery(tmp_path)


def test_link_out_of_the_folder_is_refused(good, tmp_path_factory):
    folder, _, _ = good
    outside = tmp_path_factory.mktemp("elsewhere") / "secret.png"
    outside.write_bytes(b"not yours")
    link = folder / "media" / "e0003.thumb.png"
    link.unlink()
    os.symlink(outside, link)
    with pytest.raises(GalleryError, match=r"entries\[3\]\.media\.thumb: .*outside the gallery folder"):
        read_gallery(folder)
    read_gallery(folder, check_media=False)               # structure alone is fine
