"""The designgallery command: help, systems, exit codes, demos."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from designgallery.cli import DEMOS, main
from designgallery.config import load_config
from designgallery.systems import REGISTRY

REPO = Path(__file__).resolve().parents[1]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), str(REPO / "tests"), env.get("PYTHONPATH", "")])
    return env


def _cli(*args, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "designgallery", *args], capture_output=True, text=True,
                          env=_env(), cwd=cwd, timeout=timeout)


@pytest.mark.parametrize("cmd", [[], ["run"], ["demo"], ["systems"], ["serve"]])
def test_help_on_each_command(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        main([*cmd, "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: designgallery")
    for word in {(): ["run", "demo", "systems", "serve"], ("run",): ["--out", "--workers", "--cluster", "--restart"],
                 ("demo",): ["--no-serve", "--out"], ("systems",): ["systems"],
                 ("serve",): ["--port", "--no-browser"]}[tuple(cmd)]:
        assert word in out


def test_systems_lists_every_registered_system(capsys):
    assert main(["systems"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == list(REGISTRY)
    for ln, (name, (_, _, summary)) in zip(lines, REGISTRY.items()):
        assert summary in ln


def test_bad_config_in_a_real_process_exits_2(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[system]\nname = 'toy_systems:Toy'\n[dispersion]\nn = 0\n")
    r = _cli("run", str(p))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "[dispersion] n" in r.stderr and "Traceback" not in r.stderr


def test_unknown_demo_and_missing_gallery_exit_2(tmp_path, capsys):
    assert main(["demo", "no_such_demo", "--no-serve"]) == 2
    assert "no demo 'no_such_demo'" in capsys.readouterr().err
    assert main(["serve", str(tmp_path), "--no-browser"]) == 2
    assert "no gallery.json" in capsys.readouterr().err


def test_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run"])
    assert e.value.code == 2


def _shipped_configs():
    """Every shipped config, marked ``data`` where it names the real data sets and ``slow``
    where building its system takes seconds (the lighting scenes build their BVH and lights)."""
    for path in (sorted(DEMOS.glob("*.toml")) + sorted((REPO / "examples").glob("*.toml"))
                 + sorted((REPO / "examples" / "paper").glob("*.toml"))):
        text = path.read_text()
        marks = [pytest.mark.data] if "shared/data/" in text else []
        if "name = \"lighting\"" in text or "name = \"photo\"" in text:
            marks.append(pytest.mark.slow)
        yield pytest.param(path, marks=marks, id=f"{path.parent.name}/{path.name}")


@pytest.mark.parametrize("path", list(_shipped_configs()))
def test_shipped_configs_load_and_build_their_system(path, request, monkeypatch):
    """A shipped config that does not load, or whose system refuses its options, is broken:
    this fails, it never skips (only the real data being absent skips, as everywhere)."""
    from designgallery.config import resolve_system_class, system_search_path
    from designgallery.systems import System
    if "shared/data/" in path.read_text():
        monkeypatch.setenv("DESIGNGALLERY_DATA", str(request.getfixturevalue("shared_data")))
    monkeypatch.chdir(REPO)  # the examples name their files from the repository root
    cfg = load_config(path)
    cls = resolve_system_class(cfg.system, search=system_search_path(cfg.path))
    system = cls(**cfg.system_options)   # what run_config builds: a bad option or file raises here
    assert isinstance(system, System)
    assert cfg.system in REGISTRY and REGISTRY[cfg.system][1] == cls.__name__


@pytest.mark.slow
def test_custom_system_example_builds_a_gallery(tmp_path):
    from designgallery.gallery import read_gallery
    out = tmp_path / "liss"
    r = subprocess.run([sys.executable, str(REPO / "examples" / "custom_system.py"), str(out), "--n", "10",
                        "--trials", "40", "--workers", "2"], capture_output=True, text=True, env=_env(),
                       timeout=300)
    assert r.returncode == 0, r.stderr
    g = read_gallery(out)
    assert len(g.entries) == 10 and g.system["name"] == "lissajous"
    assert all((out / e["media"]["thumb"]).is_file() for e in g.entries)


@pytest.mark.slow
def test_demo_blobs_builds_then_serve_prints_the_url_first(tmp_path):
    out = tmp_path / "blobs"
    r = _cli("demo", "blobs", "--no-serve", "--out", str(out), "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(out)
    from designgallery.gallery import read_gallery
    g = read_gallery(out)
    assert len(g.entries) == load_config(DEMOS / "blobs.toml").dispersion["n"]
    import urllib.request
    p = subprocess.Popen([sys.executable, "-m", "designgallery", "serve", str(out), "--no-browser"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    try:
        url = p.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/")  # read-only: no ?token=
        # `/` is the static viewer's page, byte for byte (the server injects nothing into it)
        with urllib.request.urlopen(url, timeout=10) as resp:
            assert resp.status == 200
            assert resp.headers.get_content_type() == "text/html"
            assert resp.read() == (REPO / "src" / "designgallery" / "viewer" / "static" / "index.html").read_bytes()
        # `/gallery/<path>` is the gallery folder: gallery.json exactly as it lies on disk
        with urllib.request.urlopen(url + "gallery/gallery.json", timeout=10) as resp:
            assert resp.status == 200
            assert resp.headers.get_content_type() == "application/json"
            assert resp.read() == (out / "gallery.json").read_bytes()
    finally:
        p.terminate()
        p.wait(timeout=30)


def test_dg_build_is_the_function_even_after_the_cli_imported_it():
    import importlib

    import designgallery as dg
    importlib.import_module("designgallery.cli")       # imports the build machinery
    importlib.import_module("designgallery._build")
    assert callable(dg.build) and dg.build.__name__ == "build"
    assert dg.run_config.__name__ == "run_config"


@pytest.mark.slow
def test_a_users_system_next_to_its_config_runs_on_processes(tmp_path):
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "my_sys.py").write_text("from toy_systems import Toy\n\nclass Mine(Toy):\n    name = 'mine'\n")
    (proj / "run.toml").write_text("[system]\nname = 'my_sys:Mine'\n[dispersion]\nn = 6\ntrials = 12\n"
                                   "[evaluation]\nexecutor = 'processes'\nworkers = 2\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = _cli("run", str(proj / "run.toml"), "--out", str(tmp_path / "g"), "--quiet", cwd=elsewhere, timeout=300)
    assert r.returncode == 0, r.stderr
    from designgallery.gallery import read_gallery
    assert read_gallery(tmp_path / "g").system["name"] == "mine"
