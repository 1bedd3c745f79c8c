"""The command system: an external program per candidate, failures isolated."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import designgallery as dg
from designgallery.systems.command import CommandSystem

REPO = Path(__file__).resolve().parents[2]
STAR = REPO / "examples" / "command" / "render_star.py"
SPACE = [{"name": "x", "low": 0.25, "high": 0.75}, {"name": "y", "low": 0.25, "high": 0.75},
         {"name": "radius", "low": 0.2, "high": 0.9}, {"name": "pinch", "low": 0.2, "high": 0.9},
         {"name": "spin", "low": 0.0, "high": 1.2566}, {"name": "points", "kind": "integer", "low": 3, "high": 8},
         {"name": "hue", "low": 0.0, "high": 1.0}]

# A program that misbehaves according to its input: x < 0.2 fails, 0.2-0.4 hangs (for 300 s:
# for ever, next to the timeout), 0.4-0.6 prints garbage, 0.6-0.8 writes the wrong length,
# else a correct output of [x, 2x].
HANG_S = 300
MISBEHAVE = r'''
import json, sys, time
p = json.load(open(sys.argv[1])); x = p["x"]
if x < 0.2: sys.stderr.write("boom: cannot render\n"); sys.exit(3)
if x < 0.4: time.sleep(HANG_S)
if x < 0.6: open(sys.argv[2], "w").write("{not json"); sys.exit(0)
if x < 0.8: json.dump([x], open(sys.argv[2], "w")); sys.exit(0)
json.dump({"output": [x, 2 * x]}, open(sys.argv[2], "w"))
'''.replace("HANG_S", str(HANG_S))


def test_example_star_program_maps_in_parallel(tmp_path):
    s = CommandSystem(command=f"{sys.executable} {STAR} {{input}} {{output}} {{media}}", space=SPACE,
                      outputs=120, workdir=tmp_path / "work", parallel=2, timeout=120)
    X = s.space.sample(4, rng=1)
    Y = s.map(X)
    assert Y.shape == (4, 120) and np.isfinite(Y).all()
    # independent truth: the script's output is the mean-preserving box-downsampled luminance,
    # so the mean of the vector equals the mean luminance of the picture it wrote
    from PIL import Image
    for x, y in zip(X, Y):
        img = np.asarray(Image.open(s._folder(x) / "media.png").convert("L"), float) / 255
        assert abs(img.mean() - y.mean()) < 0.01
    # different stars give different outputs
    assert np.abs(Y[0] - Y[1]).sum() > 0.1


@pytest.mark.slow
def test_failing_hanging_and_garbage_programs_are_invalid_and_recorded(tmp_path):
    """The hanging program sleeps HANG_S; the others end as soon as Python has started, which a
    10 s timeout leaves room for on a busy machine (a timed-out good one would be NaN)."""
    prog = tmp_path / "misbehave.py"
    prog.write_text(MISBEHAVE)
    s = CommandSystem(command=f"{sys.executable} {prog} {{input}} {{output}}",
                      space=[{"name": "x", "low": 0.0, "high": 1.0}], outputs=2,
                      workdir=tmp_path / "work", parallel=5, timeout=10)
    X = np.array([[0.1], [0.3], [0.5], [0.7], [0.9]])
    t0 = time.perf_counter()
    import warnings
    from designgallery.evaluation import Evaluator
    ev = Evaluator(s.map, executor="serial", d_out=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")           # nothing is printed per failure
        Y = ev(X)
    assert time.perf_counter() - t0 < HANG_S / 2  # the hanging one was killed, not waited for (nor twice)
    assert np.isnan(Y[:4]).all()
    np.testing.assert_allclose(Y[4], [0.9, 1.8])
    # the real cause comes first, not "non-finite output"
    assert ev.n_invalid == 4 and "exited with status 3" in ev.first_error and "boom" in ev.first_error
    failures = [json.loads(l) for l in (tmp_path / "work" / "failures.jsonl").read_text().splitlines()]
    assert len(failures) == 4                     # each failing program ran once, though its batch was retried
    reasons = {round(f["input"]["x"], 1): f for f in failures}
    assert "status 3" in reasons[0.1]["reason"] and "boom" in reasons[0.1]["stderr_tail"]
    assert "timed out" in reasons[0.3]["reason"]
    assert "garbled" in reasons[0.5]["reason"]
    assert "expected 2" in reasons[0.7]["reason"]


def test_finished_candidates_are_not_rerun(tmp_path):
    counter = tmp_path / "count.txt"
    prog = tmp_path / "count.py"
    prog.write_text("import json,sys\nopen(sys.argv[3],'a').write('x')\n"
                    "json.dump([json.load(open(sys.argv[1]))['x']], open(sys.argv[2],'w'))\n")
    s = CommandSystem(command=f"{sys.executable} {prog} {{input}} {{output}} {counter}",
                      space=[{"name": "x", "low": 0.0, "high": 1.0}], outputs=1, workdir=tmp_path / "w")
    X = np.array([[0.25], [0.5]])
    np.testing.assert_allclose(s.map(X), X)
    np.testing.assert_allclose(s.map(X), X)
    assert counter.read_text() == "xx"


@pytest.mark.parametrize("command, words", [
    ("render {output}", "{input}"),
    ("render {input} {output} {colour}", "unknown placeholder"),
    ("render '{input} {output}", "cannot be split"),
])
def test_bad_command_templates_are_refused(command, words):
    with pytest.raises(ValueError, match=words.replace("{", r"\{").replace("}", r"\}")):
        CommandSystem(command=command, space=[{"name": "x", "low": 0, "high": 1}], outputs=1)


def test_command_system_passes_the_contract(tmp_path):
    from designgallery.testing import check_system
    s = dg.system("command", command=f"{sys.executable} {STAR} {{input}} {{output}} {{media}}",
                  space=SPACE, outputs=120, workdir=str(tmp_path / "work"))
    check_system(s, n=3)


COMMAND_CONFIG = """
title = "Stars, resumable"
[system]
name = "command"
command = "{python} {gated} {gate} {star} {{input}} {{output}} {{media}}"
outputs = 120
parallel = 2
timeout = 120
metric = "manhattan"
workdir = "{workdir}"
space = [{{name = "x", low = 0.25, high = 0.75}}, {{name = "y", low = 0.25, high = 0.75}},
         {{name = "radius", low = 0.2, high = 0.9}}, {{name = "pinch", low = 0.2, high = 0.9}},
         {{name = "spin", low = 0.0, high = 1.2566}}, {{name = "points", kind = "integer", low = 3, high = 8}},
         {{name = "hue", low = 0.0, high = 1.0}}]
[dispersion]
method = "evolution"
n = 6
trials = 30
batch = 3
seed = 4
[evaluation]
executor = "serial"
[arrangement]
kind = "map"
"""


@pytest.mark.slow
def test_command_run_resumes_after_a_kill(tmp_path):
    """kill -9 while the external program runs, rerun: the same gallery as an uninterrupted run.

    The program runs behind a gate (``python _waiting.py GATE render_star.py ...``): the first
    run may start 24 programs (its first 7 batches: 6 + 6 × 3 candidates), then the next ones
    block until the test kills the run; so the kill always lands mid-dispersion."""
    import os
    import subprocess

    from _waiting import DEADLINE, Gate, running, wait_gone
    from test_resume import _batches, _gallery

    def config(name):
        p = tmp_path / f"{name}.toml"
        p.write_text(COMMAND_CONFIG.format(python=sys.executable, gated=REPO / "tests" / "_waiting.py",
                                           gate=tmp_path / f"gate-{name}", star=STAR,
                                           workdir=tmp_path / f"work-{name}"))
        return p

    from designgallery import run_config
    run_config(config("reference"), out=tmp_path / "reference", progress=False)   # its gate is never set
    want = _gallery(tmp_path / "reference")
    total = _batches(tmp_path / "reference")                                     # 11

    gate = Gate(tmp_path / "gate-run")
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"))
    cmd = [sys.executable, "-m", "designgallery", "run", str(config("run")), "--out", str(tmp_path / "run"), "--quiet"]
    gate.hold(24)
    with running(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as p:
        gate.watch(p.pid)
        gate.wait_blocked(p)
        # a batch takes ≥ 2 program starts and the store commits every 0.25 s: ≥ 4 of the 7 are recorded
        assert 4 <= _batches(tmp_path / "run") <= 7 < total
        p.kill()
        p.wait()
    wait_gone(gate.pids(), "the killed run's programs to stop")   # blocked ones exit when their parent dies
    assert not (tmp_path / "run" / "gallery.json").exists()
    gate.release()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=2 * DEADLINE)
    assert p.returncode == 0, p.stderr
    got = _gallery(tmp_path / "run")
    assert got[0] == want[0] and got[1] == want[1] and got[2] == want[2]
    assert got[3]["evaluation"]["replayed"] >= 3 * 4 - 3
