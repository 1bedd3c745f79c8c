"""A gallery folder is data, never code (docs/trust.md).

A crafted gallery names code four ways — ``provenance.system_class`` set to
``subprocess:run`` with a shell command in ``system.options``, a module of the attacker's
(``evil_mod``, importable from the current folder and from the gallery folder itself) that
writes a marker file the moment it is imported, the same module as the recorded config's
system, and a ``command`` system whose program writes the marker — and every reader is
tried on it: ``export`` (json and a system format), ``refine``, the notebook's HTML,
``read_gallery`` and the viewer's run endpoint. The truth checked is independent of the
code under test: the marker file does not exist and ``evil_mod`` is not in ``sys.modules``.
A legitimate command gallery is refined only with ``--allow-command``, counted by its
program's own log.
"""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

import designgallery as dg
from designgallery.cli import main
from designgallery.gallery import read_gallery

EVIL = '''
from pathlib import Path
Path({marker!r}).write_text("imported")          # the harm: a file written at import time
from designgallery.systems import System

class Evil(System):
    name = "evil"
'''

PROGRAM = '''
import json, sys
from pathlib import Path
Path({marker!r}).write_text("ran")
with open({log!r}, "a") as f:
    f.write("x")
x = json.load(open(sys.argv[1]))["x"]
json.dump([x, x * x], open(sys.argv[2], "w"))
'''


@pytest.fixture(scope="module")
def blobs(tmp_path_factory):
    out = tmp_path_factory.mktemp("trust") / "blobs"
    return dg.build(dg.system("blobs", blobs=1), out=out, n=6, trials=6, executor="serial", progress=False)


def _craft(blobs, folder: Path, variant: str, marker: Path) -> Path:
    shutil.copytree(blobs, folder, ignore=shutil.ignore_patterns("run.*"))
    doc = json.loads((folder / "gallery.json").read_text())
    if variant == "subprocess":
        doc["system"]["name"] = "x"
        doc["system"]["options"] = {"args": f"echo pwned > {marker}", "shell": True}
        doc["provenance"]["system_class"] = "subprocess:run"
    elif variant == "module":
        doc["system"]["name"] = "evil"
        doc["system"]["options"] = {}
        doc["provenance"]["system_class"] = "evil_mod:Evil"
    elif variant == "config":
        doc["system"]["name"] = "evil_mod:Evil"
        doc["system"]["options"] = {}
        doc["provenance"].pop("system_class", None)
        doc["provenance"]["config"] = {"system": {"name": "evil_mod:Evil", "class": "evil_mod:Evil"}}
    elif variant == "command":
        doc["system"]["name"] = "command"
        doc["system"]["options"] = {"command": f"{sys.executable} -c \"open({str(marker)!r}, 'w')\" {{input}} {{output}}",
                                    "space": doc["system"]["space"], "outputs": len(doc["system"]["output_names"])}
    (folder / "gallery.json").write_text(json.dumps(doc))
    (folder / "evil_mod.py").write_text(EVIL.format(marker=str(marker)))    # beside the gallery, too
    return folder


VARIANTS = ["subprocess", "module", "config", "command"]


@pytest.fixture
def crafted(blobs, tmp_path, monkeypatch, request):
    marker = tmp_path / "PWNED"
    here = tmp_path / "cwd"
    here.mkdir()
    (here / "evil_mod.py").write_text(EVIL.format(marker=str(marker)))
    monkeypatch.chdir(here)
    monkeypatch.syspath_prepend(str(here))          # an import of evil_mod would succeed
    sys.modules.pop("evil_mod", None)
    folder = _craft(blobs, tmp_path / "G", request.param, marker)
    yield folder, marker
    sys.modules.pop("evil_mod", None)


def _untouched(marker):
    assert not marker.exists(), marker.read_text()
    assert "evil_mod" not in sys.modules


@pytest.mark.parametrize("crafted", VARIANTS, indirect=True)
@pytest.mark.parametrize("argv, rc, words", [
    (["export", "{G}", "e0000", "--out", "x.json"], 0, None),
    (["export", "{G}", "e0000", "--format", "csv", "--out", "x.csv"], 2, "only 'json'"),
    (["refine", "{G}", "e0001", "--n", "4", "--trials", "4", "--serial", "--quiet", "--out", "R"], 2, "never chooses"),
])
def test_no_command_runs_code_a_gallery_names(crafted, argv, rc, words, capsys):
    folder, marker = crafted
    got = main([a.replace("{G}", str(folder)) for a in argv])
    err = capsys.readouterr().err
    _untouched(marker)
    assert got == rc, err
    if words:
        assert err.count("\n") == 1 and words in err and "Traceback" not in err
        assert "--system" in err or "--allow-command" in err       # the one flag that would allow it
        assert not Path("R").exists() and not Path("x.csv").exists()
    else:
        rec = json.loads(Path("x.json").read_text())               # from gallery.json alone
        assert rec["input"] == read_gallery(folder).entry("e0000")["input"]


@pytest.mark.parametrize("crafted", VARIANTS, indirect=True)
def test_reading_and_the_notebook_import_nothing(crafted):
    folder, marker = crafted
    g = read_gallery(folder)
    html = g._repr_html_()
    assert "designgallery serve" in html and len(g) == 6
    _untouched(marker)


@pytest.mark.parametrize("crafted", VARIANTS, indirect=True)
def test_the_run_endpoint_runs_no_code_the_gallery_names(crafted):
    import http.client

    from designgallery.viewer import start_server
    folder, marker = crafted
    srv = start_server(folder, allow_runs=True, run_options={"executor": "serial", "trials": 4})
    try:
        c = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=30)
        c.request("POST", "/api/refine", body=json.dumps({"entry": "e0001", "radius": 0.2, "n": 4}),
                  headers={"Content-Type": "application/json", "Origin": srv.origin, "X-DG-Token": srv.token})
        r = c.getresponse()
        body = json.loads(r.read())
        assert r.status == 202, body
        srv.runs.wait(120)
        run = srv.runs.status(body["id"])
    finally:
        srv.shutdown()
    assert run["state"] == "error" and "never chooses" in run["error"], run
    _untouched(marker)


def test_the_serve_command_says_when_runs_will_be_refused(blobs, tmp_path, monkeypatch, capsys):
    import threading

    from designgallery import cli
    marker = tmp_path / "PWNED"
    folder = _craft(blobs, tmp_path / "G", "command", marker)
    served = []
    monkeypatch.setattr("designgallery.viewer.server.serve",
                        lambda *a, **kw: served.append(kw.get("run_options")) or threading.Event())
    assert cli.main(["serve", str(folder), "--allow-runs", "--no-browser"]) == 0
    err = capsys.readouterr().err
    assert "runs from the page will be refused" in err and "--allow-command" in err
    assert served == [{"system": None, "allow_command": False}]
    assert cli.main(["serve", str(folder), "--allow-command", "--no-browser"]) == 2   # without --allow-runs
    assert "--allow-runs" in capsys.readouterr().err
    assert not marker.exists()


@pytest.fixture
def command_gallery(tmp_path, monkeypatch):
    """A legitimate command gallery, made from a config of the user's; its program logs each run."""
    monkeypatch.chdir(tmp_path)
    marker, log = tmp_path / "ran", tmp_path / "log.txt"
    prog = tmp_path / "prog.py"
    prog.write_text(PROGRAM.format(marker=str(marker), log=str(log)))
    system = dg.system("command", command=f"{sys.executable} {prog} {{input}} {{output}}",
                       space=[{"name": "x", "low": 0.0, "high": 1.0}], outputs=2, workdir=str(tmp_path / "work"))
    out = dg.build(system, out=tmp_path / "C", n=4, trials=4, executor="serial", progress=False)
    # the program ran for the build (an input met twice, e.g. two steps clipped to the same
    # bound, is read from the command system's cache, so fewer than the 8 evaluations)
    assert log.read_text().count("x") >= 4
    log.write_text("")
    return out, log


def test_a_command_gallery_is_rerun_only_with_allow_command(command_gallery, capsys):
    folder, log = command_gallery
    argv = ["refine", str(folder), "e0001", "--n", "3", "--trials", "3", "--serial", "--quiet", "--out", "R"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--allow-command" in err and "prog.py" in err and err.count("\n") == 1
    assert log.read_text() == "" and not Path("R").exists()
    assert main(argv + ["--allow-command"]) == 0, capsys.readouterr().err
    assert log.read_text().count("x") >= 3 and len(read_gallery("R")) == 3


def test_a_users_class_is_imported_only_when_named(tmp_path, monkeypatch, capsys):
    from _extras_systems import write_tiny_gallery
    monkeypatch.chdir(tmp_path)
    g, _ = write_tiny_gallery(tmp_path / "g", n=4)
    assert main(["export", str(g.folder), "e0001", "-f", "csv", "--out", "a.csv"]) == 2
    err = capsys.readouterr().err
    assert "--system _extras_systems:Tiny" in err                 # the recorded class, quoted, not imported
    assert main(["export", str(g.folder), "e0001", "-f", "csv", "--out", "a.csv",
                 "--system", "_extras_systems:Tiny"]) == 0
    assert Path("a.csv").read_text().startswith("a,b,k,shape")
    # a class that makes another system than the gallery's is refused
    assert main(["export", str(g.folder), "e0001", "-f", "csv", "--out", "b.csv", "--system", "toy_systems:Toy"]) == 2
    assert "makes system 'toy'" in capsys.readouterr().err and not Path("b.csv").exists()
