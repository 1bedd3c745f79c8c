"""Faults, table-driven: a run killed in each phase, rerun, gives the uninterrupted gallery.

Each row of :data:`FAULTS` interrupts a real ``designgallery run`` (a child process) with
``SIGKILL`` or ``SIGINT`` *in* one phase — dispersion, rendering, arrangement, while
``gallery.json`` is written, during ``--restart``, and on a Dask cluster — by letting it
block on a gate there first (:mod:`_faults`; no step waits on the clock). The test then
reruns the same command and checks, against the uninterrupted run of the same config (the
reference, made in another folder with the same relative paths):

- every media file is byte-identical, and so is every byte of ``gallery.json`` except
  three values of its ``provenance`` line that record how the run went, not what it made
  (``created``, ``timings``, ``evaluation.replayed``);
- the run's own files (what its store records) are exactly the reference's, and nothing
  else is left in the folder: no temporary file, no staging folder;
- files of the user's planted beforehand — inside the gallery folder, inside its
  ``media/``, and beside it — are untouched (bytes and mtimes): files lost 0.

The rows are also the fault table of docs/reliability.md.
"""
from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from _faults import snapshot
from _waiting import DEADLINE, Gate, running, wait_gone

REPO = Path(__file__).resolve().parents[1]
TESTS = REPO / "tests"

CONFIG = """title = "Faults"
[system]
name = "_faults:FaultToy"
gate = "gate"
at = "{at}"
invalid_below = 0.05
[dispersion]
method = "evolution"
n = 12
trials = {trials}
batch = 4
seed = {seed}
[evaluation]
executor = "serial"
[arrangement]
{arrangement}
"""
HIERARCHY = 'kind = "hierarchy"\nbranching = 3\nheight = 2'
ON_MEDIA = 'kind = "map"\non = "media"'
STORE = ("run.lock", "run.sqlite", "run.sqlite-wal", "run.sqlite-shm")
#: provenance values that say how a run went (when, how long, how much was replayed), not what it made
VOLATILE = (("created",), ("timings",), ("evaluation", "replayed"))


@dataclass(frozen=True)
class Fault:
    id: str
    phase: str
    signal: str
    what: str
    at: str = "map"            # FaultToy's gated phase
    hold: int = 0              # the gate lets this many pass first
    wrapper: str | None = None  # _faults.py point, for phases outside the system
    cluster: str | None = None


def _faults():
    rows = []
    for sig in ("SIGKILL", "SIGINT"):
        rows += [
            Fault(f"dispersion-{sig}", "dispersion", sig, "after 5 mapping batches, the 6th blocked", "map", 5),
            Fault(f"render-{sig}", "rendering", sig, "4 of 12 entries' media moved in, the 5th blocked", "render", 4),
            Fault(f"arrangement-{sig}", "arrangement", sig, "all media written, arranging on them blocked",
                  "features", 0),
            Fault(f"write-{sig}", "writing gallery.json", sig,
                  "the temporary gallery.json written and synced, not yet renamed", "map", 0, wrapper="write"),
            Fault(f"restart-{sig}", "--restart", sig, "a finished run's files half deleted by --restart of a new config",
                  "map", 0, wrapper="discard"),
            Fault(f"dask-{sig}", "dispersion on Dask", sig, "on a 2-worker local Dask cluster, a worker blocked after 3 mapping tasks",
                  "map", 3, cluster="local:2"),
        ]
    return rows


FAULTS: list[Fault] = _faults()


def _config(fault: Fault, seed: int = 3) -> str:
    return CONFIG.format(at=fault.at, trials=60, seed=seed,
                         arrangement=ON_MEDIA if fault.at == "features" else HIERARCHY)


def _env():
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "src"), str(TESTS),
                                                       os.environ.get("PYTHONPATH", "")]))


def _run_args(fault: Fault, restart=False):
    args = ["run", "run.toml", "--out", "g", "--quiet"]
    if fault.cluster:
        args += ["--cluster", fault.cluster]
    return args + (["--restart"] if restart else [])


@pytest.fixture(scope="module")
def references(tmp_path_factory):
    """The uninterrupted gallery of a config, made once per config (a child process, the same
    relative paths as the faulted run)."""
    made = {}

    def get(config: str, cluster: str | None) -> Path:
        key = (config, cluster)
        if key not in made:
            d = tmp_path_factory.mktemp("reference")
            (d / "run.toml").write_text(config)
            args = ["run", "run.toml", "--out", "g", "--quiet"] + (["--cluster", cluster] if cluster else [])
            r = subprocess.run([sys.executable, "-m", "designgallery", *args], cwd=d, env=_env(),
                               capture_output=True, text=True, timeout=DEADLINE)
            assert r.returncode == 0, r.stderr
            made[key] = d / "g"
        return made[key]
    return get


def _plant(case: Path) -> dict:
    """The user's files: in the gallery folder, in its media/, and beside it."""
    (case / "g" / "media").mkdir(parents=True, exist_ok=True)
    (case / "g" / "media" / "holiday.jpg").write_bytes(b"\xff\xd8 the user's photo")
    (case / "g" / "notes.txt").write_text("the user's notes")
    (case / "neighbour").mkdir(exist_ok=True)
    (case / "neighbour" / "keep.txt").write_text("beside the gallery")
    return {k: v for k, v in snapshot(case).items()
            if k in ("g/media/holiday.jpg", "g/notes.txt", "neighbour/keep.txt")}


def _own(folder: Path) -> set[str]:
    """The files the run store records as the run's own."""
    db = sqlite3.connect(f"file:{folder / 'run.sqlite'}?mode=ro", uri=True)
    try:
        return {p for p, k in db.execute("SELECT path, kind FROM files") if k == "file"}
    finally:
        db.close()


def _batches(folder: Path) -> int:
    try:
        db = sqlite3.connect(f"file:{folder / 'run.sqlite'}?mode=ro", uri=True, timeout=60)
        try:
            return db.execute("SELECT COUNT(*) FROM batches").fetchone()[0]
        finally:
            db.close()
    except sqlite3.Error:
        return 0


def _same_gallery_json(a: Path, b: Path) -> None:
    """Byte for byte, except the volatile provenance values (on the provenance line only)."""
    la, lb = a.read_bytes().split(b"\n"), b.read_bytes().split(b"\n")
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        if x.startswith(b' "provenance": '):
            px, py = (json.loads(v[len(b' "provenance": '):].rstrip(b",")) for v in (x, y))
            for path in VOLATILE:
                for p in (px, py):
                    obj = p
                    for k in path[:-1]:
                        obj = obj[k]
                    obj[path[-1]] = "volatile"
            assert px == py
        else:
            assert x == y


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(c) for c in (task / "children").read_text().split()]
            except (OSError, ValueError):
                kids = []
            out += kids
            todo += kids
    return out


def _blocked_evidence(fault: Fault, g: Path, pid: int) -> None:
    """The run is where the row says, not before, not after."""
    assert not (g / "gallery.json").exists()
    thumbs = list((g / "media").glob("e*.thumb.png"))
    if fault.phase in ("dispersion", "dispersion on Dask"):
        assert thumbs == [] and _batches(g) <= fault.hold * 2
    elif fault.phase == "rendering":
        assert len(thumbs) == fault.hold and (g / ".render").is_dir()
    elif fault.phase == "arrangement":
        assert len(thumbs) == 12
    elif fault.phase == "writing gallery.json":
        assert (g / f".gallery.json.{pid}.tmp").is_file() and len(thumbs) == 12


@pytest.mark.slow
@pytest.mark.parametrize("fault", FAULTS, ids=[f.id for f in FAULTS])
def test_a_run_killed_in_a_phase_reruns_to_the_uninterrupted_gallery(fault, references, tmp_path):
    if fault.cluster:
        pytest.importorskip("distributed")
    case = tmp_path / "case"
    case.mkdir()
    g = case / "g"
    gate = Gate(case / ("gate" if fault.wrapper is None else "point-gate"))   # the system's, or the wrapper's
    config = _config(fault)
    if fault.phase == "--restart":                 # a finished run of another config, to be replaced
        (case / "run.toml").write_text(_config(fault, seed=8))
        r = subprocess.run([sys.executable, "-m", "designgallery", *_run_args(fault)], cwd=case, env=_env(),
                           capture_output=True, text=True, timeout=DEADLINE)
        assert r.returncode == 0, r.stderr
    mine = _plant(case)
    (case / "run.toml").write_text(config)
    reference = references(config, fault.cluster)

    restart = fault.phase == "--restart"
    if fault.wrapper:
        cmd = [sys.executable, str(TESTS / "_faults.py"), fault.wrapper, str(gate.path), *_run_args(fault, restart)]
    else:
        cmd = [sys.executable, "-m", "designgallery", *_run_args(fault, restart)]
    gate.hold(fault.hold)
    with running(cmd, cwd=case, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as p:
        gate.wait_blocked(p)
        if restart:
            assert (g / "run.sqlite").exists() and not (g / "gallery.json").exists()
        else:
            _blocked_evidence(fault, g, p.pid)
        kids = _descendants(p.pid)
        p.send_signal(getattr(signal, fault.signal))
        _, err = p.communicate(timeout=DEADLINE)
    if fault.signal == "SIGINT":
        assert p.returncode == 130, err
        assert "interrupted" in err and "Traceback" not in err
    else:
        assert p.returncode == -signal.SIGKILL
    wait_gone(kids, "the killed run's worker processes to stop")
    gate.release()

    # rerun: the same command after a kill -9; after Ctrl-C the one the message suggests (it drops --restart:
    # a half-done restart is finished by any rerun)
    again = _run_args(fault, restart and fault.signal == "SIGKILL")
    if fault.signal == "SIGINT":
        assert f"rerun `designgallery {' '.join(again)}`" in err
    r = subprocess.run([sys.executable, "-m", "designgallery", *again],
                       cwd=case, env=_env(), capture_output=True, text=True, timeout=DEADLINE)
    assert r.returncode == 0, r.stderr

    # the uninterrupted gallery, byte for byte
    own, want = _own(g), _own(reference)
    assert own == want and "gallery.json" in own
    for rel in sorted(own - {"gallery.json"}):
        assert (g / rel).read_bytes() == (reference / rel).read_bytes(), rel
    _same_gallery_json(g / "gallery.json", reference / "gallery.json")
    # nothing but the run's own files and the user's: no temporary file, no staging folder
    left = {k for k in snapshot(g)} - set(STORE)
    assert left == own | {"media/holiday.jpg", "notes.txt"}
    assert not any(p.name.startswith(".") for p in g.rglob("*"))
    # the user's files: none lost, none changed
    assert {k: v for k, v in snapshot(case).items() if k in mine} == mine


def test_the_fault_table_covers_every_phase_with_both_signals():
    phases = {"dispersion", "rendering", "arrangement", "writing gallery.json", "--restart", "dispersion on Dask"}
    assert {(f.phase, f.signal) for f in FAULTS} == {(p, s) for p in phases for s in ("SIGKILL", "SIGINT")}
    assert len({f.id for f in FAULTS}) == len(FAULTS)


def test_the_gates_block_where_they_say(tmp_path, monkeypatch):
    """The wrapper's two points, in this process: they patch exactly the write and the delete."""
    import designgallery.gallery._writer as G
    import designgallery.store as S
    from _faults import _install
    monkeypatch.setattr(G, "os", G.os)
    monkeypatch.setattr(S, "_unlink", S._unlink)
    calls = []
    monkeypatch.setattr("_faults.pass_gate", lambda *a: calls.append(a))
    _install("write", str(tmp_path / "gate"))
    _install("discard", str(tmp_path / "gate"))
    fd = os.open(tmp_path / "f", os.O_CREAT | os.O_WRONLY)
    G.os.fsync(fd)
    os.close(fd)
    for _ in range(2):
        S._unlink(tmp_path / "nothing")
    assert [c[0] for c in calls] == [str(tmp_path / "gate")] * 2     # fsync once, the second deletion once
