"""Resumable runs: kill -9 mid-dispersion and rerun gives exactly the uninterrupted result.

These tests run the real pipeline (``dg.disperse``, arrangement, gallery) in a child
process ``python -m designgallery run CONFIG``, on the toy system of ``toy_systems.py``
slowed down to 40 ms per batch so that a run can be interrupted while it disperses.
"""
from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest


REPO = Path(__file__).resolve().parents[1]

CONFIG = """
title = "Toy resume"
[system]
name = "toy_systems:Toy"
delay = {delay}
invalid_below = 0.05
[dispersion]
method = "{method}"
n = 12
{budget}
batch = 4
seed = 11
[evaluation]
executor = "{executor}"
[arrangement]
kind = "hierarchy"
branching = 3
height = 2
"""


def _config(tmp_path, name, *, delay, method="evolution", budget="trials = 160", executor="serial"):
    p = tmp_path / f"{name}.toml"
    p.write_text(CONFIG.format(delay=delay, method=method, budget=budget, executor=executor))
    return p


def _start(config, out):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), str(REPO / "tests"), env.get("PYTHONPATH", "")])
    return subprocess.Popen([sys.executable, "-m", "designgallery", "run", str(config), "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _batches(out) -> int:
    try:
        with sqlite3.connect(f"file:{out / 'run.sqlite'}?mode=ro", uri=True, timeout=1) as db:
            return db.execute("SELECT COUNT(*) FROM batches").fetchone()[0]
    except sqlite3.Error:
        return 0


def _wait_for(out, k, proc, limit=120):
    t0 = time.monotonic()
    while _batches(out) < k:
        assert proc.poll() is None, f"the run ended before {k} batches were recorded: {proc.communicate()}"
        assert time.monotonic() - t0 < limit, "the run recorded no batches"
        time.sleep(0.05)


def _gallery(out):
    g = json.loads((out / "gallery.json").read_text())
    return g["entries"], g["trace"], g["arrangement"], g["provenance"]


def _reference(tmp_path, **kw):
    """The uninterrupted run, in this process (no delay: it does not change the outputs)."""
    from designgallery import run_config
    out = tmp_path / "reference"
    run_config(_config(tmp_path, "reference", delay=0.0, **kw), out=out, progress=False)
    return _gallery(out)


@pytest.mark.slow
def test_sigkill_then_rerun_gives_the_uninterrupted_result(tmp_path):
    want = _reference(tmp_path)
    cfg = _config(tmp_path, "slow", delay=0.04)
    out = tmp_path / "run"

    # first attempt: Ctrl-C (SIGINT) → a clean message and exit 130
    p = _start(cfg, out)
    _wait_for(out, 5, p)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "rerun" in err and "resume" in err and "Traceback" not in err

    # second attempt: kill -9 in the middle of the dispersion
    p = _start(cfg, out)
    _wait_for(out, _batches(out) + 8, p)
    p.kill()
    p.wait()
    recorded = _batches(out)
    assert not (out / "gallery.json").exists()

    # third attempt runs to the end, replaying what was recorded
    p = _start(cfg, out)
    stdout, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    entries, trace, arrangement, prov = _gallery(out)
    assert prov["evaluation"]["replayed"] >= 4 * recorded - 4
    assert entries == want[0] and trace == want[1] and arrangement == want[2]
    assert prov["evaluation"]["n_evaluations"] == want[3]["evaluation"]["n_evaluations"]

    # a finished run is never recomputed
    mtime = (out / "gallery.json").stat().st_mtime_ns
    p = _start(cfg, out)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 0 and "nothing to recompute" in err
    assert (out / "gallery.json").stat().st_mtime_ns == mtime

    # a changed configuration is refused, with the way out
    cfg.write_text(cfg.read_text().replace("n = 12", "n = 13"))
    p = _start(cfg, out)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 2
    assert err.count("\n") == 1 and "dispersion.n: 12 → 13" in err and "--restart" in err and "--out" in err


@pytest.mark.slow
@pytest.mark.parametrize("method,budget,delay,wait", [("hybrid", "trials = 160", 0.04, 6),
                                                     ("selection", "samples = 1300", 0.3, 2)])
def test_resume_on_another_executor(method, budget, delay, wait, tmp_path):
    """A run killed on serial and finished on processes equals the uninterrupted one."""
    want = _reference(tmp_path, method=method, budget=budget)
    cfg = _config(tmp_path, "slow", delay=delay, method=method, budget=budget)
    out = tmp_path / "run"
    p = _start(cfg, out)
    _wait_for(out, wait, p)
    p.kill()
    p.wait()
    assert not (out / "gallery.json").exists()
    cfg.write_text(cfg.read_text().replace('executor = "serial"', 'executor = "processes"'))
    p = _start(cfg, out)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    entries, trace, arrangement, prov = _gallery(out)
    assert prov["evaluation"]["replayed"] > 0 and prov["evaluation"]["executor"] == "processes"
    assert entries == want[0] and trace == want[1] and arrangement == want[2]


@pytest.mark.slow
def test_build_on_a_dask_cluster_equals_serial(tmp_path):
    """Mapping and rendering on a Dask LocalCluster (media come back as bytes) = serial."""
    pytest.importorskip("distributed")
    from designgallery import run_config
    want = _reference(tmp_path)
    out = tmp_path / "dask"
    run_config(_config(tmp_path, "dask", delay=0.0), out=out, cluster="local:2", progress=False)
    entries, trace, arrangement, prov = _gallery(out)
    assert entries == want[0] and trace == want[1] and arrangement == want[2]
    assert prov["evaluation"]["executor"] == "local:2"
    for e in entries:
        a = (out / e["media"]["thumb"]).read_bytes()
        assert a == (tmp_path / "reference" / e["media"]["thumb"]).read_bytes()
