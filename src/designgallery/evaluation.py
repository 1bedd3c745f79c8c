"""Batch evaluation of a mapping on an executor: in-process, local processes, or Dask.

The contract other modules rely on:

``Evaluator(mapping, *, executor="serial", workers=None, chunk=None, store=None, timeout=None)``
is called as ``evaluator(X)`` with a ``(b, d_in)`` batch and returns ``(b, d_out)`` float
outputs in which every invalid candidate (the mapping raised, returned NaN/inf, or timed
out) is a row of NaN. It never raises for a mapping's failure; it counts them
(``n_evaluations``, ``n_invalid``) and keeps the first error message (``first_error``).
This is the one place that handles a mapping's failures: the dispersion methods only count
the NaN rows. Until some candidate has given an output (or ``d_out`` was given) the width is
unknown, so a batch in which every candidate failed before then is NaN rows of width 1; it
is counted but not recorded in a run store (a rerun maps it again).

Batches in flight
-----------------
``evaluator(X)`` is ``evaluator.collect(evaluator.submit(X))``. A caller that knows its
next batches before the current one is back (the dispersion methods with ``inflight``)
submits several and collects them in order; the executor keeps all their chunks busy
meanwhile. Batches are numbered, recorded, replayed and counted in submission order
whatever order their chunks finish in, so the outputs and the counts never depend on timing.

Executors
---------
``"serial"``
    The mapping runs in this process (a batch runs when it is collected).
``"processes"``
    :mod:`designgallery._pool`: ``workers`` spawned processes (default: every core this
    process may use), the mapping sent once per worker; each batch is split into at most
    ``workers`` chunks.
``"dask"`` with ``cluster=ADDR``, or ``ADDR`` itself
    :mod:`designgallery._dask`: ``"tcp://host:8786"`` connects to a running scheduler,
    ``"local:N"`` starts a :class:`~distributed.LocalCluster` of N single-threaded worker
    processes. The mapping is shipped to each worker once (a worker plugin). A Dask task
    costs about 1–4 ms, so a batch is cut into chunks of at least ``min_task_s`` (50 ms)
    of measured mapping time each.

Failures
--------
When a chunk raises (or returns the wrong shape) its rows are retried one at a time in
the worker, so only the candidates that really fail are lost. A row with a NaN or inf
output is invalid. With ``timeout`` (seconds a batch may take once the evaluator waits for
it) the rows not finished in time are invalid; their worker processes are terminated and
replaced (``processes``), cancelled (Dask: a task already running on a worker thread
finishes in the background), or interrupted by ``SIGALRM`` (``serial``, main thread only).

**A lost worker is not a failure.** A chunk whose worker died (``kill -9``, pre-emption,
the OOM killer, a node reboot) or whose task was cancelled or lost is submitted again
(:mod:`designgallery._tasks`); ``n_lost`` counts the evaluations resubmitted so, and
``workers_lost`` the workers that died. Only a chunk on ``max_lost`` + 1 (4) workers that
died is given up; it is then split into single rows, so an input that kills its worker every
time (a segfault) is the only one invalid. A Dask scheduler that goes away raises
:class:`ClusterLost`: the batches collected so far are in the run store.

Outputs do not depend on the executor, the chunking or lost workers as long as the mapping
is deterministic per row, which the :class:`~designgallery.systems.System` contract demands;
so the same seed gives the same dispersion on every executor.

Run store
---------
Given a :class:`~designgallery.store.RunStore`, the evaluator numbers its batches
(0, 1, 2 … in submission order). A batch the store already holds is *replayed*: its inputs
are checked against the recorded ones (a mismatch raises
:class:`~designgallery.store.RunMismatchError`) and the recorded outputs are returned
without calling the mapping. Batches are recorded when collected, in order, so the store
never has a gap. Since a dispersion is a deterministic function of its seed and its mapping
outputs, a rerun after a crash fast-forwards to where it stopped and ends with exactly the
uninterrupted result.
"""
from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections import deque

import numpy as np

from ._tasks import ERROR, NONFINITE, OK, OWNER, TIMEOUT, ClusterLost, Task, Timeout, eval_chunk, fmt

__all__ = ["Evaluator", "OK", "NONFINITE", "ERROR", "TIMEOUT", "ClusterLost", "parse_executor"]


def _short_vector(x, k: int = 8) -> str:
    """An input vector for a message: ``[0.4613, 0.2946, … 21 values]``."""
    vals = ", ".join(f"{v:.6g}" for v in x[:k])
    return f"[{vals}{f', … {len(x)} values' if len(x) > k else ''}]"


def parse_executor(executor, cluster=None):
    """Normalise an executor spec to ``("serial"|"processes"|"dask", address or None)``."""
    if executor is None:
        executor = "processes"
    if not isinstance(executor, str):  # a distributed.Client
        return "dask", executor
    if executor == "dask":
        if not cluster:
            raise ValueError("executor 'dask' needs a cluster: a scheduler address 'tcp://host:port' or 'local:N'")
        return "dask", cluster
    if executor.startswith(("tcp://", "tls://", "inproc://", "ucx://", "local:")):
        return "dask", executor
    if executor in ("serial", "processes"):
        if cluster:
            return "dask", cluster
        return executor, None
    raise ValueError(f"unknown executor {executor!r}; expected 'serial', 'processes', 'dask', "
                     f"a scheduler address 'tcp://host:port' or 'local:N'")


class Ticket:
    """A submitted batch: its number, inputs, tasks (or recorded outputs), and its result."""

    __slots__ = ("seq", "X", "tasks", "replay", "Y", "t0")

    def __init__(self, seq: int, X):
        self.seq, self.X = seq, X
        self.tasks: list[Task] = []
        self.replay = None
        self.Y = None
        self.t0 = time.perf_counter()


class Evaluator:
    """Evaluate a mapping on batches of input vectors; failures become NaN rows.

    Parameters
    ----------
    mapping : callable
        ``mapping(X (b, d_in)) -> (b, d_out)``; must be picklable for processes/Dask.
    executor : {"serial", "processes", "dask"} or str or distributed.Client
        Where the mapping runs (see the module docstring); a scheduler address or
        ``"local:N"`` means Dask. A ``Client`` passed in stays open after :meth:`close`.
    workers : int, optional
        Number of worker processes for ``"processes"`` (default: all usable cores).
    chunk : int, optional
        Rows per task; default: adapted to the measured cost per row (at most one chunk
        per worker, each at least ``min_task_s`` of work).
    store : designgallery.store.RunStore, optional
        Record every batch; replay recorded batches on a rerun.
    timeout : float, optional
        Seconds a batch may take; unfinished rows are invalid.
    cluster : str, optional
        Scheduler address or ``"local:N"`` for ``executor="dask"``.
    d_out : int, optional
        Output width, when known in advance (a batch that fails entirely before any output
        was seen then has NaN rows of this width rather than of width 1).
    min_task_s : float, optional
        Smallest worth-while task, seconds (default 0.05 for Dask, 0.005 for processes).
    start_method : {"spawn", "fork", "forkserver"}, optional
        How worker processes start. Default ``"spawn"``: clean interpreters that receive
        the mapping by cloudpickle. ``"fork"`` is honoured only while this process runs a
        single thread (else one line on stderr, and spawn).
    max_lost : int, optional
        How often a task may be on a worker that died before it is given up (default 3).
    """

    def __init__(self, mapping, *, executor="serial", workers=None, chunk=None, store=None, timeout=None,
                 cluster=None, d_out=None, min_task_s=None, start_method=None, max_lost=None):
        from ._tasks import MAX_LOST
        self.mapping = mapping
        self.kind, self.address = parse_executor(executor, cluster)
        self.executor = executor
        if workers is not None and (int(workers) != workers or workers < 1):
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        if chunk is not None and (int(chunk) != chunk or chunk < 1):
            raise ValueError(f"chunk must be a positive integer, got {chunk!r}")
        if timeout is not None and not timeout > 0:
            raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
        self.workers = workers
        self.chunk = chunk
        self.store = store
        self.timeout = timeout
        self.max_lost = MAX_LOST if max_lost is None else int(max_lost)
        self.min_task_s = min_task_s if min_task_s is not None else (0.05 if self.kind == "dask" else 0.005)
        self.n_evaluations = 0
        self.n_invalid = 0
        self.n_replayed = 0
        self.n_batches = 0
        self.first_error: str | None = None
        self.d_out: int | None = d_out
        self._sec_per_row: float | None = None
        self._pending: deque[Ticket] = deque()
        self._collected = 0
        self._backend = None
        self.start_method = start_method
        if self.kind == "processes":
            from ._pool import ProcessBackend, dumps, start_method as _method
            self.start_method = _method(start_method)
            try:
                payload = dumps(mapping)
            except Exception as e:  # noqa: BLE001 — any pickling failure
                if self.start_method != "fork":
                    raise ValueError(f"the mapping cannot be sent to worker processes ({fmt(e)}); "
                                     f"make it picklable or use executor='serial'") from None
                payload = None
            self._backend = ProcessBackend(mapping, payload, workers=self.n_workers, method=self.start_method,
                                           max_lost=self.max_lost)
        elif self.kind == "dask":
            from ._dask import DaskBackend
            self._backend = DaskBackend(self.address, mapping, None, max_lost=self.max_lost)

    # -- public -------------------------------------------------------------------------
    @property
    def n_workers(self) -> int:
        """Workers (Dask: worker threads) the mapping runs on now."""
        if self.kind == "serial":
            return 1
        if self.kind == "processes":
            return self.workers or len(os.sched_getaffinity(0))
        return self._backend.n_threads()

    @property
    def n_lost(self) -> int:
        """Evaluations submitted again because the worker running them was lost."""
        return 0 if self._backend is None else self._backend.rows_lost

    @property
    def workers_lost(self) -> int:
        """Workers that died (processes) or left the cluster (Dask) during the run."""
        return 0 if self._backend is None else self._backend.workers_lost

    @property
    def _pool(self):
        """The current stdlib process pool (``processes``), or None."""
        return getattr(self._backend, "pool", None)

    @property
    def _client(self):
        """The Dask client (``dask``), or None."""
        return getattr(self._backend, "client", None)

    def __call__(self, X) -> np.ndarray:
        return self.collect(self.submit(X))

    def map_direct(self, X) -> np.ndarray:
        """``self(X)`` by a plain call of the mapping when nothing else can intervene (serial,
        no store, no timeout, nothing pending, the output width known): the per-trial loops'
        path, a few microseconds instead of a ticket's tens. Counts and marks invalid rows
        as :meth:`__call__` does; a mapping that raises or returns a wrong shape goes the
        full way (the mapping is then called again on the batch, to isolate its rows)."""
        call = self.direct_mapping()
        if call is None:
            return self(X)
        try:
            Y = np.asarray(call(X), float)
        except Exception:
            return self(X)
        if Y.shape != (len(X), self.d_out):
            return self(X)
        self.n_batches += 1
        if np.isfinite(Y).all():
            self.n_evaluations += len(X)
            return Y
        ok = np.isfinite(Y).all(axis=1)
        Y = Y.copy()
        Y[~ok] = np.nan
        self._account(X, np.where(ok, OK, NONFINITE).astype(np.int8), [])
        return Y

    def direct_mapping(self):
        """The mapping itself when :meth:`map_direct`'s conditions hold, else None; whoever
        calls it counts each row with :meth:`count_direct`."""
        if self.kind != "serial" or self.store is not None or self.timeout is not None or self._pending \
                or self.d_out is None:
            return None
        return self.mapping

    def count_direct(self, valid: int, invalid_rows=()) -> None:
        """Count ``valid`` one-row batches mapped through :meth:`direct_mapping` and the
        invalid ones, ``invalid_rows`` (each ``(1, d_in)``)."""
        self.n_batches += valid + len(invalid_rows)
        self.n_evaluations += valid
        for X in invalid_rows:
            self._account(X, np.full(len(X), NONFINITE, np.int8), [])

    def submit(self, X) -> Ticket:
        """Start mapping the batch ``X``; returns the ticket :meth:`collect` takes."""
        X = np.ascontiguousarray(np.atleast_2d(np.asarray(X, float)))
        t = Ticket(self.n_batches, X)
        self.n_batches += 1
        if self.store is not None:
            rec = self.store.get_batch(t.seq)
            if rec is not None:
                t.replay = self.store.check_replay(t.seq, rec, X)
        if t.replay is None and self._backend is not None:
            try:
                t.tasks = [Task(X[s], s.start) for s in self._slices(len(X))]
            except ClusterLost as e:
                raise self._lost_cluster(e) from None
            self._submit(t.tasks)
        self._pending.append(t)
        return t

    def collect(self, ticket: Ticket) -> np.ndarray:
        """The ``(b, d_out)`` outputs of a submitted batch; earlier batches are collected first."""
        while ticket.Y is None:
            self._finish(self._pending.popleft())
        return ticket.Y

    def run_tasks(self, fn, args_list, on_done=None):
        """Run ``fn(*args)`` for each args tuple on this executor; results in order.

        For coarse jobs such as rendering the chosen entries' media (``fn`` must be
        picklable). Exceptions propagate; a job whose worker died runs again. ``on_done(i,
        result)`` is called in this process as each task finishes.
        """
        total = len(args_list)
        out = [None] * total
        if self.kind == "serial" or total <= 1:
            for i, a in enumerate(args_list):
                out[i] = fn(*a)
                if on_done:
                    on_done(i, out[i])
            return out
        owner = getattr(self.mapping, "__self__", None)  # the system: the workers have it already
        tasks = [Task(fn=fn, args=tuple(OWNER if owner is not None and x is owner else x for x in a))
                 for a in args_list]
        index = {t.id: i for i, t in enumerate(tasks)}
        self._submit(tasks)
        left = list(tasks)
        while left:
            self._wait(left, None, first=True)
            for t in [t for t in left if t.done]:
                if t.error is not None:
                    raise t.error
                if t.gave_up is not None:
                    raise RuntimeError(f"a {getattr(fn, '__name__', 'job')} task was given up: {t.gave_up}")
                i = index[t.id]
                out[i] = t.value
                if on_done:
                    on_done(i, out[i])
            left = [t for t in left if not t.done]
        return out

    def close(self):
        """Shut the worker pool or the Dask client (and a LocalCluster it started) down."""
        self._pending.clear()
        if self._backend is not None:
            self._backend.close()
        if self.store is not None:
            self.store.flush()

    def terminate(self):
        """Stop at once (on Ctrl-C): kill worker processes without waiting for them."""
        if self.kind == "processes" and self._backend is not None:
            self._backend.kill()
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is KeyboardInterrupt:
            self.terminate()
        else:
            self.close()

    def __getstate__(self):
        raise TypeError("an Evaluator holds worker pools and cannot be pickled; pass its mapping instead")

    # -- internals ------------------------------------------------------------------
    def _lost_cluster(self, e: ClusterLost):
        if self.store is None:
            return ClusterLost(f"{e}; the outputs of the batches in flight are lost")
        self.store.flush()
        return ClusterLost(f"{e}; the {self._collected} batches mapped so far are saved in {self.store.folder}: "
                           f"rerun against a running scheduler (--cluster ADDRESS) to resume")

    def _submit(self, tasks):
        try:
            self._backend.submit_all(tasks)
        except ClusterLost as e:
            raise self._lost_cluster(e) from None

    def _wait(self, tasks, timeout, first=False):
        try:
            return self._backend.wait(tasks, timeout, first=first)
        except ClusterLost as e:
            raise self._lost_cluster(e) from None

    def _account(self, X, status, errors):
        self.n_evaluations += len(X)
        bad = status != OK
        self.n_invalid += int(bad.sum())
        if bad.any() and self.first_error is None:
            i = int(np.argmax(bad))
            msg = dict(errors).get(i)
            if msg is None:
                msg = {NONFINITE: "mapping returned a non-finite output",
                       TIMEOUT: f"timed out after {self.timeout} s"}.get(int(status[i]), "invalid output")
            self.first_error = f"{msg} (input {_short_vector(X[i])})"

    def _slices(self, b: int) -> list[slice]:
        if self.chunk:
            size = self.chunk
        else:
            k = self.n_workers
            if self._sec_per_row is not None:
                k = int(min(k, max(1, b * self._sec_per_row / self.min_task_s)))
            size = math.ceil(b / max(1, k))
        return [slice(i, min(i + size, b)) for i in range(0, b, size)]

    def _finish(self, t: Ticket) -> None:
        """Collect the oldest pending batch: wait for it, record it, count it."""
        if t.replay is not None:
            Y, status, errors = t.replay
            self.n_replayed += len(t.X)
            if self.d_out is None:
                self.d_out = Y.shape[1]
        else:
            Y, status, errors = self._evaluate(t)
            if self.store is not None and self.d_out is not None:  # else Y's width is a placeholder
                self.store.put_batch(t.seq, t.X, Y, status, errors, time.perf_counter() - t.t0)
        self._account(t.X, status, errors)
        t.Y, t.tasks, t.replay = Y, [], None
        self._collected += 1

    def _chunks(self, t: Ticket):
        """Wait for the ticket's tasks; ``[(slice, chunk result)]``. A task given up after
        lost workers is split into single rows (submitted again); a single row given up is
        an error."""
        tasks = t.tasks
        while True:
            unfinished = self._wait(tasks, self.timeout)
            if unfinished:
                self._backend.abandon(unfinished)
                for u in unfinished:
                    u.finish(value=(None, [(i, f"timed out after {self.timeout} s") for i in range(u.rows)],
                                    0.0, TIMEOUT))
            split = [u for u in tasks if u.gave_up is not None and u.rows > 1]
            if not split:
                break
            rows = [Task(u.X[i:i + 1], u.offset + i) for u in split for i in range(u.rows)]
            tasks = [u for u in tasks if u not in split] + rows
            self._submit(rows)
        out = []
        for u in sorted(tasks, key=lambda u: u.offset):
            r = u.value if u.gave_up is None else (None, [(0, f"the mapping was given up: {u.gave_up}")], 0.0)
            out.append((slice(u.offset, u.offset + u.rows), r))
        return out

    def _evaluate(self, t: Ticket):
        X = t.X
        b = len(X)
        parts = [(slice(0, b), self._serial(X))] if self._backend is None else self._chunks(t)
        widths = {r[0].shape[1] for _, r in parts if r[0] is not None}
        if self.d_out is None and widths:
            self.d_out = widths.pop() if len(widths) == 1 else max(widths)
        status = np.zeros(b, np.int8)
        errors: list[tuple[int, str]] = []
        Y = np.full((b, self.d_out or 1), np.nan)
        elapsed = 0.0
        for s, r in parts:
            # a chunk result is (Y or None, [(row, message)], seconds[, status code of its errors])
            Yc, errs, dt, code = r if len(r) == 4 else (*r, ERROR)
            elapsed += dt
            if Yc is not None and Yc.shape[1] == self.d_out:
                Y[s] = Yc
            elif Yc is not None:
                errs = [(i, f"ValueError: mapping returned {Yc.shape[1]} outputs, expected {self.d_out}")
                        for i in range(s.stop - s.start)]
            else:
                errs = errs or [(i, "no output") for i in range(s.stop - s.start)]
            for i, m in errs:
                status[s.start + i] = code
                errors.append((s.start + i, m))
                Y[s.start + i] = np.nan
        nonfinite = (status == OK) & ~np.all(np.isfinite(Y), axis=1)
        status[nonfinite] = NONFINITE
        Y[status != OK] = np.nan
        if elapsed > 0:
            rate = elapsed / b
            self._sec_per_row = rate if self._sec_per_row is None else 0.5 * (self._sec_per_row + rate)
        return Y, status, sorted(errors)

    # serial ---------------------------------------------------------------------------
    def _serial(self, X):
        if self.timeout is None or threading.current_thread() is not threading.main_thread():
            return eval_chunk(self.mapping, X)

        def on_alarm(signum, frame):
            raise Timeout()

        old = signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, self.timeout)
        try:
            return eval_chunk(self.mapping, X)
        except Timeout:
            return (None, [(i, f"timed out after {self.timeout} s") for i in range(len(X))], self.timeout, TIMEOUT)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
