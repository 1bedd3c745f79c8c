"""Workers come and go; evaluations do not.

A worker process is ``kill -9``'d while it is in the middle of a mapping call — at the
K-th call of the run, for several K, and while it renders media — on the ``processes``
executor and on a real Dask ``LocalCluster`` of worker processes (:mod:`_killing`: the call
blocks until the test kills it, so the kill lands mid-call whatever the load). The gallery
must equal the uninterrupted run's (made serially, in this process: the truth), with not
one evaluation more counted invalid (the toy's own invalid region gives a non-zero count
that must match), and the run must say how many workers it lost and how many evaluations
it ran again. A scheduler that goes away stops the run with one sentence; a rerun against
a new scheduler resumes to the same gallery.
"""
from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _killing import Killer, KillPlan, StopAt
from _waiting import DEADLINE, running, wait_until

REPO = Path(__file__).resolve().parents[1]

CONFIG = """
title = "Toy lost workers"
[system]
name = "_killing:KillableToy"
invalid_below = 0.05
plan = "{plan}"
[dispersion]
method = "evolution"
n = 12
trials = 160
batch = 4
seed = 11
{inflight}
[evaluation]
executor = "serial"
[arrangement]
kind = "hierarchy"
branching = 3
height = 2
"""


def _config(tmp_path, name, *, plan="", inflight=None):
    p = tmp_path / f"{name}.toml"
    p.write_text(CONFIG.format(plan=plan, inflight=f"inflight = {inflight}" if inflight else ""))
    return p


def _gallery(out):
    g = json.loads((out / "gallery.json").read_text())
    return g["entries"], g["trace"], g["arrangement"], g["provenance"]["evaluation"]


def _reference(tmp_path, inflight=None):
    from designgallery import run_config
    out = tmp_path / "reference"
    run_config(_config(tmp_path, "reference", inflight=inflight), out=out, progress=False)
    return out


def _same_gallery(out, ref):
    entries, trace, arrangement, ev = _gallery(out)
    want = _gallery(ref)
    assert entries == want[0] and trace == want[1] and arrangement == want[2]
    assert ev["n_evaluations"] == want[3]["n_evaluations"]
    assert ev["n_invalid"] == want[3]["n_invalid"] > 0      # the mapping's own failures, no more
    for e in entries:
        assert (out / e["media"]["thumb"]).read_bytes() == (ref / e["media"]["thumb"]).read_bytes()
    return ev


def _smooth(X):
    X = np.asarray(X, float)
    return np.column_stack([np.sin(3 * X[:, 0]) * X[:, 1], np.cos(X.sum(axis=1))])


# -- the processes executor ------------------------------------------------------------------
@pytest.mark.slow
def test_a_killed_pool_worker_costs_no_evaluation(tmp_path):
    """Four chunks of two rows on two workers; the worker running the second chunk is killed
    mid-call: the pool is rebuilt, the lost chunks run again, every row is right."""
    from designgallery.evaluation import Evaluator
    plan = KillPlan(tmp_path / "plan", points=[1])
    X = np.random.default_rng(0).uniform(-1, 1, (8, 2))
    killer = Killer(plan)
    killer.start()
    try:
        with Evaluator(StopAt(plan.folder, _smooth), executor="processes", workers=2, chunk=2) as ev:
            Y = ev(X)
            np.testing.assert_array_equal(ev(X[:3]), _smooth(X[:3]))     # the new pool keeps working
    finally:
        killer.finish()
    assert not killer.missed and len(killer.killed) == 1
    np.testing.assert_array_equal(Y, _smooth(X))
    assert ev.n_invalid == 0 and ev.first_error is None
    assert ev.workers_lost == 1 and ev.n_lost >= 2              # at least the killed chunk ran again


@pytest.mark.slow
def test_batches_in_flight_survive_a_killed_worker(tmp_path):
    """Three batches submitted before any is collected; a worker dies under the second one:
    all three come back right, collected in order."""
    from designgallery.evaluation import Evaluator
    plan = KillPlan(tmp_path / "plan", points=[3])
    rng = np.random.default_rng(1)
    batches = [rng.uniform(-1, 1, (4, 2)) for _ in range(3)]
    killer = Killer(plan)
    killer.start()
    try:
        with Evaluator(StopAt(plan.folder, _smooth), executor="processes", workers=2, chunk=2) as ev:
            tickets = [ev.submit(X) for X in batches]
            got = [ev.collect(t) for t in tickets]
    finally:
        killer.finish()
    assert len(killer.killed) == 1
    for X, Y in zip(batches, got):
        np.testing.assert_array_equal(Y, _smooth(X))
    assert (ev.n_evaluations, ev.n_invalid, ev.workers_lost) == (12, 0, 1)


def kill_self_when_big(X):
    """A mapping that takes its worker down (as a segfault would) for x0 > 0.9."""
    if np.any(np.asarray(X)[:, 0] > 0.9):
        os.kill(os.getpid(), signal.SIGKILL)
    return _smooth(X)


@pytest.mark.slow
def test_an_input_that_kills_its_worker_every_time_is_the_only_one_invalid():
    """The chunk holding the killer row is given up after max_lost + 1 deaths, split into
    single rows, and only the killer row (also given up) is invalid: the mapping's failure."""
    from designgallery.evaluation import Evaluator
    X = np.array([[0.1, 0.2], [0.3, 0.1], [0.2, 0.5], [0.4, 0.4], [0.95, 0.3], [0.5, 0.6]])
    with Evaluator(kill_self_when_big, executor="processes", workers=2, chunk=3, max_lost=1) as ev:
        Y = ev(X)
    want = _smooth(X)
    want[4] = np.nan
    np.testing.assert_array_equal(Y, want)
    assert ev.n_invalid == 1 and "died" in ev.first_error and "0.95" in ev.first_error


# -- Dask --------------------------------------------------------------------------------------
@pytest.mark.slow
def test_dask_keeps_the_mapping_when_every_worker_that_had_it_died():
    """The mapping reaches each worker once, also one that joins later: kill both workers of
    a LocalCluster between two batches (their nannies start new ones) and map again.
    (A scattered mapping was lost with the last worker holding it: every later task was
    cancelled, "already forgotten".)"""
    pytest.importorskip("distributed")
    from designgallery.evaluation import Evaluator
    X = np.random.default_rng(2).uniform(-1, 1, (6, 2))
    with Evaluator(_smooth, executor="local:2", chunk=3) as ev:
        np.testing.assert_array_equal(ev(X), _smooth(X))
        old = ev._client.run(os.getpid)
        for pid in old.values():
            os.kill(pid, signal.SIGKILL)
        wait_until(lambda: len(ev._client.nthreads()) == 2 and not set(ev._client.nthreads()) & set(old),
                   "two new workers to replace the killed ones")
        np.testing.assert_array_equal(ev(X), _smooth(X))
        assert ev.n_invalid == 0 and ev.workers_lost == 2


# -- whole runs ----------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("executor,inflight", [("processes", None), ("processes", 12),
                                               ("local:2", None), ("local:2", 12)])
def test_workers_killed_at_several_moments_of_a_run_cost_nothing(executor, inflight, tmp_path):
    """Kills at the run's first mapping call (the initial random set), in the middle, near the
    end, and while it renders media: the gallery is the uninterrupted one."""
    if executor.startswith("local:"):
        pytest.importorskip("distributed")
    from designgallery import run_config
    ref = _reference(tmp_path, inflight)
    plan = KillPlan(tmp_path / "plan", points=[0, 14, 29], render_points=[1])
    out = tmp_path / "run"
    killer = Killer(plan)
    killer.start()
    try:
        kw = {"cluster": executor} if executor.startswith("local:") else {"executor": executor, "workers": 2}
        run_config(_config(tmp_path, "run", plan=plan.folder, inflight=inflight), out=out, progress=False, **kw)
    finally:
        killer.finish()
    assert not killer.missed and len(killer.killed) == 4
    ev = _same_gallery(out, ref)
    assert ev["workers_lost"] >= 4 and ev["n_lost"] >= 3      # three mapping calls ran again


def _free_cluster(tmp_path, name, env):
    """A `dask scheduler` and a `dask worker` (one process, no nanny) as child processes of
    this test; ``(scheduler, worker, address)``."""
    f = tmp_path / f"{name}.json"
    common = ["--no-dashboard"]
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                              "--port", "0", "--scheduler-file", str(f), *common],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    wait_until(lambda: f.exists() and f.stat().st_size > 0, "the scheduler to write its address", proc=sched)
    address = json.loads(f.read_text())["address"]
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--no-nanny",
                               "--nthreads", "1", *common], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env=env)
    return sched, worker, address


def _stop(*procs):
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=60)


def _batches(out) -> int:
    with sqlite3.connect(f"file:{out / 'run.sqlite'}?mode=ro", uri=True, timeout=60) as db:
        return db.execute("SELECT COUNT(*) FROM batches").fetchone()[0]


@pytest.mark.slow
def test_a_scheduler_that_goes_away_stops_the_run_and_a_new_one_resumes(tmp_path):
    """`designgallery run --cluster tcp://…`: the scheduler is killed while a worker is in the
    middle of the 11th mapping call. The run stops with one sentence (exit 1), the batches
    mapped before are in the run store, and the same command against a new scheduler ends
    with the uninterrupted gallery."""
    pytest.importorskip("distributed")
    ref = _reference(tmp_path)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), str(REPO / "tests"), env.get("PYTHONPATH", "")])
    plan = KillPlan(tmp_path / "plan", points=[10])
    cfg = _config(tmp_path, "run", plan=plan.folder)
    out = tmp_path / "run"

    def command(address):
        return running([sys.executable, "-m", "designgallery", "run", str(cfg), "--out", str(out), "--quiet",
                        "--cluster", address], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)

    sched, worker, address = _free_cluster(tmp_path, "first", env)
    try:
        killer = Killer(plan, target=lambda pid: (sched.kill(), sched.wait(), plan.release()))
        killer.start()
        with command(address) as p:
            _, err = p.communicate(timeout=DEADLINE)
        killer.finish()
    finally:
        _stop(sched, worker)
    assert killer.killed and not killer.missed
    assert p.returncode == 1, err
    lines = [ln for ln in err.splitlines() if ln.startswith("designgallery:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "scheduler" in lines[0] and "went away" in lines[0] and "resume" in lines[0], lines
    recorded = _batches(out)
    assert 1 <= recorded < 42 and not (out / "gallery.json").exists()
    assert f"the {recorded} batches mapped so far are saved" in lines[0]

    sched, worker, address = _free_cluster(tmp_path, "second", env)
    try:
        with command(address) as p:
            _, err = p.communicate(timeout=DEADLINE)
    finally:
        _stop(sched, worker)
    assert p.returncode == 0, err
    ev = _same_gallery(out, ref)
    assert ev["replayed"] >= 4 * recorded - 4 and ev["executor"] == address


# -- batches in flight ---------------------------------------------------------------------------
def _disperse_on(executor, method="evolution", **kw):
    import designgallery as dg
    from designgallery.evaluation import Evaluator
    from toy_systems import Toy
    s = Toy(invalid_below=0.3)
    with Evaluator(s.map, executor=executor, **kw) as ev:
        return dg.disperse(s.space, ev, n=10, method=method, trials=90, batch=3, seed=5, metric=s.metric,
                           inflight=12)


@pytest.mark.parametrize("method", ["evolution", "hybrid"])
def test_batches_in_flight_give_the_same_result_on_every_executor(method):
    a, b = _disperse_on("serial", method), _disperse_on("processes", method, workers=2)
    assert a.inputs.tobytes() == b.inputs.tobytes() and a.trace == b.trace
    assert (a.n_evaluations, a.n_invalid) == (b.n_evaluations, b.n_invalid) and a.n_invalid > 0
    assert a.info["inflight"] == 12
    # the minimum NN distance never decreases once the initial set is drawn, in flight or not
    assert all(y >= x - 1e-12 for x, y in zip(a.trace["min_nn"][1:], a.trace["min_nn"][2:]))


@pytest.mark.slow
def test_batches_in_flight_give_the_same_result_on_dask():
    pytest.importorskip("distributed")
    a, b = _disperse_on("serial"), _disperse_on("local:2")
    assert a.inputs.tobytes() == b.inputs.tobytes() and a.trace == b.trace and a.n_invalid == b.n_invalid



def test_inflight_is_checked_and_run_defining(tmp_path):
    """A bad `inflight` is one sentence naming the key; a run resumes only with the same value
    (it changes which set each proposal sees), and an older run without it stays resumable."""
    from designgallery import run_config
    from designgallery.config import ConfigError, load_config
    from designgallery.store import RunConfigChanged
    bad = _config(tmp_path, "bad", inflight=None)
    bad.write_text(bad.read_text().replace("batch = 4", "batch = 4\ninflight = 0"))
    with pytest.raises(ConfigError, match=r"\[dispersion\] inflight"):
        load_config(bad)
    out = tmp_path / "run"
    run_config(_config(tmp_path, "a", inflight=12), out=out, progress=False)
    with pytest.raises(RunConfigChanged, match="inflight"):
        run_config(_config(tmp_path, "b", inflight=16), out=out, progress=False)
