"""The evaluation layer: failures become counted NaN rows; executors agree bit for bit."""
from __future__ import annotations

import os
import time

import numpy as np
import pytest

from designgallery.evaluation import Evaluator
from designgallery.store import RunStore


def smooth(X):
    """An analytic mapping (the truth the tests compare with)."""
    X = np.asarray(X, float)
    return np.column_stack([np.sin(3 * X[:, 0]) * X[:, 1], np.cos(X.sum(axis=1)), X[:, 0] ** 2])


def nan_when_negative(X):
    Y = smooth(X)
    Y[X[:, 0] < 0] = np.nan
    Y[X[:, 0] > 0.95, 1] = np.inf
    return Y


def raise_when_big(X):
    if np.any(X[:, 1] > 0.8):
        raise ValueError("x1 too big")
    return smooth(X)


#: how long a slow candidate takes: "for ever" next to the timeouts below (≤ 10 s), so a
#: timeout test cannot pass or fail by the machine's load
BLOCK_S = 300.0


def slow_when_big(X):
    if np.any(X[:, 0] > 0.5):
        time.sleep(BLOCK_S)
    return smooth(X)


def wrong_rows(X):
    return smooth(X)[:-1]


def _batch(n, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, (n, 2))


def _truth(X, bad):
    Y = smooth(X)
    Y[bad] = np.nan
    return Y


def test_nan_and_inf_rows_are_invalid_and_counted():
    X = _batch(200)
    ev = Evaluator(nan_when_negative)
    Y = ev(X)
    bad = (X[:, 0] < 0) | (X[:, 0] > 0.95)
    assert bad.any() and not bad.all()
    np.testing.assert_array_equal(Y, _truth(X, bad))
    assert ev.n_evaluations == 200 and ev.n_invalid == int(bad.sum())
    assert "non-finite" in ev.first_error


def test_a_raising_chunk_loses_only_its_bad_rows():
    X = _batch(100, 1)
    ev = Evaluator(raise_when_big)
    Y = ev(X)
    bad = X[:, 1] > 0.8
    np.testing.assert_array_equal(Y, _truth(X, bad))
    assert ev.n_invalid == int(bad.sum()) > 0
    assert ev.first_error.startswith("ValueError: x1 too big")


def test_a_batch_that_fails_entirely_before_any_output_is_nan_rows_not_an_exception():
    ev = Evaluator(raise_when_big)
    Y = ev(np.array([[0.1, 0.9], [0.2, 0.95]]))
    # no output seen yet, so no output width: NaN rows of width 1, counted
    assert Y.shape == (2, 1) and np.isnan(Y).all()
    assert (ev.n_evaluations, ev.n_invalid, ev.d_out) == (2, 2, None)
    assert ev.first_error.startswith("ValueError: x1 too big") and "0.9" in ev.first_error
    Y = ev(np.array([[0.1, 0.1], [0.2, 0.9]]))
    assert Y.shape == (2, 3) and np.isfinite(Y[0]).all() and np.isnan(Y[1]).all()
    assert (ev.n_evaluations, ev.n_invalid, ev.d_out) == (4, 3, 3)


def test_a_batch_of_unknown_width_is_not_recorded_and_maps_again_on_a_rerun(tmp_path):
    batches = [np.array([[0.1, 0.9], [0.2, 0.95]]), np.array([[0.1, 0.1], [0.2, 0.9]])]
    cfg = {"system": {"name": "t"}, "dispersion": {"n": 4, "seed": 1}}
    with RunStore.open(tmp_path, config=cfg) as store:
        ev = Evaluator(raise_when_big, store=store)
        first = [ev(X) for X in batches]
        assert store.n_batches() == 1  # a width-1 placeholder would set the width on replay
    with RunStore.open(tmp_path, config=cfg) as store:
        ev = Evaluator(raise_when_big, store=store)
        again = [ev(X) for X in batches]
        assert ev.n_replayed == 2 and ev.n_invalid == 3
    assert all(a.tobytes() == b.tobytes() for a, b in zip(first, again))


def test_wrong_shape_is_an_error_not_a_crash():
    ev = Evaluator(wrong_rows, d_out=3)
    Y = ev(_batch(5))
    # retried one by one, every single row returns 0 rows: all invalid
    assert np.isnan(Y).all() and ev.n_invalid == 5 and "shape" in ev.first_error


def test_counts_accumulate_over_batches():
    ev = Evaluator(nan_when_negative)
    for s in range(3):
        ev(_batch(10, s))
    X = np.vstack([_batch(10, s) for s in range(3)])
    assert ev.n_evaluations == 30
    assert ev.n_invalid == int(((X[:, 0] < 0) | (X[:, 0] > 0.95)).sum())


def test_processes_equal_serial_bit_for_bit():
    batches = [_batch(n, s) for s, n in enumerate([1, 7, 64, 3])]
    ser = Evaluator(raise_when_big)
    want = [ser(X) for X in batches]
    with Evaluator(raise_when_big, executor="processes", workers=2) as par:
        got = [par(X) for X in batches]
        for w, g in zip(want, got):
            assert w.tobytes() == g.tobytes()
        assert (par.n_evaluations, par.n_invalid, par.first_error) == (ser.n_evaluations, ser.n_invalid, ser.first_error)
        # media-style coarse tasks run on the same pool, results in order
        assert par.run_tasks(pow, [(2, k) for k in range(6)]) == [2 ** k for k in range(6)]


def test_chunks_follow_measured_cost():
    ev = Evaluator(smooth, executor="processes", workers=4)
    assert len(ev._slices(100)) == 4          # no measurement yet: one chunk per worker
    ev._sec_per_row = 1e-6                   # cheap rows: 100 rows = 0.1 ms, not worth splitting
    assert len(ev._slices(100)) == 1
    ev._sec_per_row = 1e-3
    assert len(ev._slices(100)) == 4
    assert [s.stop - s.start for s in Evaluator(smooth, chunk=30)._slices(100)] == [30, 30, 30, 10]


@pytest.mark.slow
def test_timeout_makes_slow_rows_invalid(tmp_path):
    """Row 1 blocks for BLOCK_S; the three others take microseconds on a started worker, so a
    10 s timeout separates them on any machine."""
    from _waiting import meet
    X = np.array([[0.1, 0.1], [0.9, 0.1], [0.2, 0.3], [0.3, 0.2]])
    with Evaluator(slow_when_big, executor="processes", workers=2, chunk=1, timeout=10.0) as ev:
        # both workers started (a spawned one imports numpy and this module): not part of the timing
        assert len(set(ev.run_tasks(meet, [(tmp_path / "meet", 2)] * 2))) == 2
        t0 = time.perf_counter()
        Y = ev(X)
        assert time.perf_counter() - t0 < BLOCK_S / 2          # the slow row was abandoned, not awaited
        bad = X[:, 0] > 0.5
        np.testing.assert_array_equal(Y, _truth(X, bad))
        assert "timed out" in ev.first_error and ev.n_invalid == 1
        # the pool was replaced and keeps working
        np.testing.assert_array_equal(ev(X[~bad]), smooth(X[~bad]))


def test_serial_timeout_interrupts_python_code():
    # one chunk holding the row that blocks for BLOCK_S: it times out whatever the load
    ev = Evaluator(slow_when_big, timeout=0.3, d_out=3)
    Y = ev(np.array([[0.9, 0.0], [0.1, 0.0]]))
    assert np.isnan(Y).all() and "timed out" in ev.first_error


def test_bad_executor_is_refused():
    with pytest.raises(ValueError, match="unknown executor"):
        Evaluator(smooth, executor="threads")
    import threading
    lock = threading.Lock()  # no pickler can send a lock to another process
    with pytest.raises(ValueError, match="cannot be sent"):
        Evaluator(lambda X: (lock, X)[1], executor="processes")


def test_a_lambda_runs_on_spawned_processes():
    k = 2.0  # a closure over a local: sent by value
    ev = Evaluator(lambda X: k * X, executor="processes", workers=2)
    assert ev.start_method == "spawn"
    with ev:
        X = _batch(9)
        np.testing.assert_array_equal(ev(X), 2 * X)
        pids = {p.pid for p in ev._pool._processes.values()}
    assert len(pids) == 2 and os.getpid() not in pids


def test_fork_asked_for_in_a_threaded_process_spawns_and_says_so(capsys):
    import threading
    from designgallery._threads import os_threads
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert os_threads() > 1
        ev = Evaluator(smooth, executor="processes", workers=1, start_method="fork")
    finally:
        stop.set()
        t.join()
    assert ev.start_method == "spawn"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not forking" in err[0] and "spawning" in err[0], err
    with ev:
        X = _batch(4)
        np.testing.assert_array_equal(ev(X), smooth(X))


@pytest.mark.slow
def test_dask_local_cluster_equals_serial():
    pytest.importorskip("distributed")
    batches = [_batch(n, s) for s, n in enumerate([5, 40])]
    ser = Evaluator(raise_when_big)
    want = [ser(X) for X in batches]
    with Evaluator(raise_when_big, executor="local:2") as ev:
        got = [ev(X) for X in batches]
        assert ev.n_workers == 2
        assert ev.run_tasks(pow, [(3, k) for k in range(4)]) == [3 ** k for k in range(4)]
    for w, g in zip(want, got):
        assert w.tobytes() == g.tobytes()
    assert (ev.n_invalid, ev.first_error) == (ser.n_invalid, ser.first_error)


def _disperse_on(executor, **kw):
    import designgallery as dg
    from toy_systems import Toy
    sys_ = Toy(invalid_below=0.1)
    with Evaluator(sys_.map, executor=executor, **kw) as ev:
        return dg.disperse(sys_.space, ev, n=10, method="evolution", trials=60, batch=6, seed=7,
                           metric=sys_.metric)


def _same(a, b):
    assert a.inputs.tobytes() == b.inputs.tobytes()
    assert a.outputs.tobytes() == b.outputs.tobytes()
    assert a.trace == b.trace
    assert (a.n_evaluations, a.n_invalid) == (b.n_evaluations, b.n_invalid) and a.n_invalid > 0


def test_dispersion_identical_serial_and_processes():
    _same(_disperse_on("serial"), _disperse_on("processes", workers=2))


@pytest.mark.slow
def test_dispersion_identical_on_dask_local_cluster():
    pytest.importorskip("distributed")
    _same(_disperse_on("serial"), _disperse_on("local:2"))


SPAWNED = """
import time
import numpy as np
from designgallery.evaluation import Evaluator
from test_evaluation import smooth
if __name__ == "__main__":
    ev = Evaluator(smooth, executor="processes", workers=2, start_method="spawn")
    ev(np.zeros((8, 2)))
    print(ev.start_method, *[p.pid for p in ev._pool._processes.values()], flush=True)
    time.sleep(600)
"""

# a script without a main guard, its mapping defined in the script: spawned workers get the
# mapping by value and must not run the script again (it would start workers of its own)
UNGUARDED = """
import time
import numpy as np
from designgallery.evaluation import Evaluator
def double(X):
    return 2.0 * X
ev = Evaluator(double, executor="processes", workers=2)
assert (ev(np.ones((8, 2))) == 2.0).all()
print(ev.start_method, *[p.pid for p in ev._pool._processes.values()], flush=True)
time.sleep(600)
"""


@pytest.mark.slow
@pytest.mark.parametrize("script,method", [(SPAWNED, "spawn"), (UNGUARDED, "spawn")], ids=["guarded", "unguarded"])
def test_workers_stop_when_the_parent_is_killed(script, method, tmp_path):
    """kill -9 of a run must not leave orphaned worker processes behind."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path
    from _waiting import DEADLINE, Lines, running, wait_gone
    path = tmp_path / "parent.py"
    path.write_text(script)
    here = Path(__file__).resolve().parent
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(here.parent / "src"), str(here)]))
    with running([sys.executable, str(path)], stdout=subprocess.PIPE, text=True, env=env) as p:
        got = Lines(p.stdout).next("the start method and the workers' pids", limit=DEADLINE).split()
        assert got[0] == method
        pids = [int(x) for x in got[1:]]
        assert len(pids) == 2
        p.send_signal(signal.SIGKILL)
        p.wait()
    # a worker checks its parent every 0.5 s: 120 s is only there to fail instead of hanging
    wait_gone(pids, "the worker processes to stop after their parent was killed", limit=120)


@pytest.mark.slow
def test_dask_scheduler_address_equals_serial():
    distributed = pytest.importorskip("distributed")
    import logging
    X = _batch(30, 4)
    want = Evaluator(raise_when_big)(X)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp://",
                                  dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        with Evaluator(raise_when_big, executor="dask", cluster=cluster.scheduler_address) as ev:
            got = ev(X)
            assert ev.n_workers == 2
    assert want.tobytes() == got.tobytes()


@pytest.mark.slow
def test_dask_timeout_makes_the_slow_chunk_invalid():
    """Row 1 blocks for BLOCK_S; the other chunk takes microseconds once scheduled (the cluster's
    start and the mapping's scatter happen before the timed wait), so 10 s cannot flip it."""
    pytest.importorskip("distributed")
    X = np.array([[0.1, 0.1], [0.9, 0.1], [0.2, 0.3], [0.3, 0.2]])
    with Evaluator(slow_when_big, executor="local:2", timeout=10.0, d_out=3, chunk=2) as ev:
        t0 = time.perf_counter()
        Y = ev(X)
        assert time.perf_counter() - t0 < BLOCK_S / 2          # the slow chunk was abandoned, not awaited
    # two chunks of two rows: the first holds the slow row and is lost whole
    bad = np.array([True, True, False, False])
    np.testing.assert_array_equal(Y, _truth(X, bad))
    assert ev.n_invalid == 2 and "timed out after 10.0 s" in ev.first_error
