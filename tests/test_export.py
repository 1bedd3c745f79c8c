"""designgallery.export: one entry in the formats its system offers."""
import argparse
import csv
import io
import json

import numpy as np
import pytest

from _extras_systems import Tiny, write_tiny_gallery
from designgallery.export import (ExportError, add_export_parser, export_entry, system_of,
                                  write_export)


@pytest.fixture
def gallery(tmp_path):
    g, X = write_tiny_gallery(tmp_path / "g", n=6, seed=4)
    return g, X


def test_json_round_trips_to_the_entry_input_vector(gallery):
    g, X = gallery
    suffix, content = export_entry(g.folder, "e0003", "json")
    rec = json.loads(content)
    assert suffix == ".json" and rec["system"] == "tiny"
    np.testing.assert_allclose(Tiny().space.from_dicts([rec["input"]])[0], X[3], rtol=1e-12)


def test_system_format_read_back_with_the_csv_module(gallery):
    g, X = gallery
    suffix, content = export_entry(g.folder, "e0001", "csv", system="_extras_systems:Tiny")
    (row,) = list(csv.DictReader(io.StringIO(content.decode())))
    assert suffix == ".csv"
    assert float(row["a"]) == pytest.approx(X[1, 0]) and float(row["b"]) == pytest.approx(X[1, 1])
    assert int(row["k"]) == X[1, 2] and row["shape"] == ["dot", "ring", "bar"][int(X[1, 3])]


def test_system_is_rebuilt_with_its_options(tmp_path):
    g, _ = write_tiny_gallery(tmp_path / "g", n=3, system=Tiny(gain=2.5))
    assert system_of(g, Tiny).gain == 2.5                      # the caller's class, the gallery's options
    assert system_of(g, "_extras_systems:Tiny").gain == 2.5


def test_unknown_format_lists_the_system_formats(gallery):
    g, _ = gallery
    with pytest.raises(ExportError, match=r"'tiny' exports 'json', 'csv'; not 'gltf'"):
        export_entry(g.folder, "e0000", "gltf", system=Tiny)


def test_unknown_entry_is_named(gallery):
    g, _ = gallery
    with pytest.raises(ExportError, match=r"no entry 'e9999' \(ids run e0000 … e0005\)"):
        export_entry(g.folder, "e9999")


@pytest.mark.parametrize("provenance", [{}, {"system_class": "__main__:Tiny"}, {"system_class": "_extras_systems:Tiny"}])
def test_a_system_that_cannot_be_rebuilt_still_exports_json(tmp_path, provenance):
    g, X = write_tiny_gallery(tmp_path / "g", n=3, provenance=provenance)
    rec = json.loads(export_entry(g.folder, "e0002", "json")[1])
    assert rec == {"system": "tiny", "input": g.entry("e0002")["input"]}
    with pytest.raises(ExportError, match="only 'json' can be exported"):
        export_entry(g.folder, "e0002", "csv")
    assert export_entry(g.folder, "e0002", "csv", system=Tiny())[0] == ".csv"   # given by the caller


def _cli(argv):
    p = argparse.ArgumentParser()
    add_export_parser(p.add_subparsers(dest="command"))
    a = p.parse_args(argv)
    return a.func(a)


def test_cli_writes_the_file(gallery, tmp_path, capsys):
    g, X = gallery
    out = tmp_path / "x.csv"
    assert _cli(["export", str(g.folder), "e0002", "--format", "csv", "--out", str(out),
                 "--system", "_extras_systems:Tiny"]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert out.read_bytes() == export_entry(g.folder, "e0002", "csv", system=Tiny)[1]
    folder = tmp_path / "exports"
    folder.mkdir()
    assert write_export(g.folder, "e0002", out=folder) == folder / "g-e0002.json"


def test_cli_to_stdout_and_bad_format(gallery, capsysbinary):
    g, _ = gallery
    assert _cli(["export", str(g.folder), "e0004", "--out", "-"]) == 0
    assert json.loads(capsysbinary.readouterr().out)["input"] == g.entry("e0004")["input"]
    assert _cli(["export", str(g.folder), "e0004", "-f", "obj", "--system", "_extras_systems:Tiny"]) == 2
    err = capsysbinary.readouterr().err.decode()
    assert err.startswith("designgallery: error:") and "'json', 'csv'" in err and err.count("\n") == 1


def test_a_built_in_system_is_rebuilt_by_name(tmp_path):
    import designgallery as dg
    from designgallery.gallery import Gallery, make_entries
    blobs = dg.system("blobs", blobs=2)
    X = blobs.space.sample(3, rng=0)
    folder = tmp_path / "b"
    media = blobs.render(X, folder / "media", ["a", "b", "c"])
    Gallery.write(folder, title="b", system=blobs, entries=make_entries(blobs.space, X, blobs.map(X), media, ["a", "b", "c"]),
                  arrangement={"kind": "map", "coords": {}})
    assert system_of(folder).options() == blobs.options()
    rec = json.loads(export_entry(folder, "b")[1])
    np.testing.assert_allclose(blobs.space.from_dicts([rec["input"]])[0], X[1], rtol=1e-12)
