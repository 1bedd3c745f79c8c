"""Waiting on events, never on the clock: helpers for tests that drive subprocesses and signals.

A test that sleeps, or waits a few seconds, fails when the machine is busy. These helpers
wait for the event itself (a line printed by a subprocess, a file present, a condition on
the run store) with generous deadlines (minutes) that a normal run never comes near; a
deadline is only there so that a broken build fails instead of hanging.

To interrupt a run mid-way, a test makes the run *block until told* with a :class:`Gate`:
a file the mapping waits on. ``gate.hold(k)`` lets a process map ``k`` batches, then it
blocks (and says so with a marker file) until ``gate.release()``. The interrupt then can
never arrive after the run finished, whatever the load.

``GatedToy`` is the toy system of ``toy_systems.py`` behind such a gate (config name
``_waiting:GatedToy``, option ``gate = "PATH"``). For an external program (the command
system) this module is also a wrapper: ``python _waiting.py GATE PROGRAM ARGS...`` takes a
ticket, blocks on the gate while ``GATE`` holds fewer tickets than it needs, then execs
``python PROGRAM ARGS...``. Only files carry the state, so it works the same whether
worker processes are forked, spawned or started by a fork server.
"""
from __future__ import annotations

import os
import queue
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

#: the deadline of every wait (seconds): never reached by a run that works, even on a busy machine
DEADLINE = 300.0
#: how long a gated process waits for its gate before giving up (it was abandoned by its test)
ABANDONED = 900.0


# -- waiting --------------------------------------------------------------------------
def _report(proc) -> str:
    try:
        out, err = proc.communicate(timeout=60)
    except (subprocess.TimeoutExpired, ValueError, OSError):
        return "(no output)"
    return f"stdout={out!r} stderr={err!r}"


def wait_until(cond, what: str, *, proc=None, limit: float = DEADLINE, poll: float = 0.05):
    """Return ``cond()`` once it is true; fail if ``proc`` ends first or after ``limit`` s."""
    t0 = time.monotonic()
    while True:
        v = cond()
        if v:
            return v
        if proc is not None and proc.poll() is not None:
            v = cond()
            if v:
                return v
            raise AssertionError(f"the process ended (status {proc.returncode}) before {what}: {_report(proc)}")
        if time.monotonic() - t0 > limit:
            raise AssertionError(f"{what}: not within {limit:g} s")
        time.sleep(poll)


def alive(pid: int) -> bool:
    """Whether process ``pid`` still runs (a zombie waiting to be reaped does not)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def wait_gone(pids, what: str = "processes to exit", limit: float = DEADLINE):
    """Wait until none of ``pids`` runs any more."""
    pids = list(pids)
    wait_until(lambda: not any(alive(p) for p in pids), f"{what} (still running: "
               f"{[p for p in pids if alive(p)]})", limit=limit)


def meet(folder, n: int, limit: float = DEADLINE) -> int:
    """A rendezvous: mark this process as arrived in ``folder`` and return (its pid) once ``n``
    different processes have. Run as ``n`` tasks on a pool of ``n`` workers, it proves that
    every worker is started and idle."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / str(os.getpid())).touch()
    wait_until(lambda: len(list(folder.iterdir())) >= n, f"{n} processes meeting in {folder}", limit=limit)
    return os.getpid()


class Lines:
    """The lines of a subprocess's text pipe, read in a thread, so a test can wait for the
    next one with a deadline instead of a ``readline()`` that may block for ever."""

    def __init__(self, stream):
        self._q: queue.Queue = queue.Queue()
        self.seen: list[str] = []

        def pump():
            try:
                for line in iter(stream.readline, ""):
                    self._q.put(line)
            finally:
                self._q.put(None)

        threading.Thread(target=pump, daemon=True, name="test-lines").start()

    def next(self, what: str = "a line", limit: float = DEADLINE) -> str:
        try:
            line = self._q.get(timeout=limit)
        except queue.Empty:
            raise AssertionError(f"{what}: no line within {limit:g} s (got {self.seen})") from None
        if line is None:
            self._q.put(None)
            raise AssertionError(f"the output ended before {what} (got {self.seen})")
        self.seen.append(line)
        return line.rstrip("\n")


@contextmanager
def running(*args, **kw):
    """``subprocess.Popen(*args, **kw)`` that is killed (and reaped) when the block is left."""
    p = subprocess.Popen(*args, **kw)
    try:
        yield p
    finally:
        if p.poll() is None:
            p.kill()
        try:
            p.communicate(timeout=60)
        except (subprocess.TimeoutExpired, ValueError, OSError):
            pass


# -- gates ----------------------------------------------------------------------------
class Gate:
    """A file that gated processes block on (see the module docstring).

    ``hold(k)``: each gated process may pass ``k`` times, then blocks; ``release()``: all
    pass. ``marker(pid)`` is the file the run whose process id is ``pid`` creates when it
    blocks; ``wait_blocked(proc)`` waits for it.
    """

    def __init__(self, path):
        self.path = Path(path)

    def hold(self, k: int) -> None:
        _write_number(self.path, k)

    def release(self) -> None:
        self.path.unlink(missing_ok=True)

    def marker(self, pid: int) -> Path:
        return self.path.with_name(f"{self.path.name}.blocked-{pid}")

    def wait_blocked(self, proc, limit: float = DEADLINE) -> None:
        wait_until(self.marker(proc.pid).exists, f"the run (pid {proc.pid}) blocking on its gate",
                   proc=proc, limit=limit)
        assert proc.poll() is None

    def watch(self, pid: int) -> None:
        """Name the run that gated programs wait for (``python _waiting.py GATE ...``): they
        give up as soon as ``pid`` is gone. Without it they take their parent at start-up,
        which is the run only if it still ran when they got that far: one forked just
        before a kill took init instead, and waited out ``ABANDONED``."""
        _write_number(_owner_file(self.path), pid)

    def pids(self) -> list[int]:
        """The processes the wrapper ran (``python _waiting.py GATE ...``)."""
        d = self.path.with_name(self.path.name + ".pids")
        return [int(p.name) for p in d.iterdir()] if d.is_dir() else []


def _write_number(path: Path, k: int) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(str(int(k)))
    os.replace(tmp, path)   # atomic: a reader never sees a half-written number


def _owner_file(gate: Path) -> Path:
    """Where :meth:`Gate.watch` names the run."""
    return gate.with_name(gate.name + ".owner")


def pass_gate(path, passed: int, owner: int) -> None:
    """Return once the gate at ``path`` lets a process that passed ``passed`` times pass.

    While blocked, create the marker of ``owner`` (the run's process id). Exit at once
    (status 4) if ``owner`` is not this process and no longer runs (the run was killed),
    and give up (status 3) after ``ABANDONED`` seconds.
    """
    path = Path(path)
    marker = path.with_name(f"{path.name}.blocked-{owner}")
    t0 = time.monotonic()
    while True:
        try:
            allowed = int(path.read_text())
        except FileNotFoundError:
            return
        if passed < allowed:
            return
        if not marker.exists():
            marker.write_text(str(passed))
        if owner != os.getpid() and not alive(owner):
            os._exit(4)
        if time.monotonic() - t0 > ABANDONED:
            print(f"_waiting: gate {path} not released within {ABANDONED:g} s; giving up", file=sys.stderr)
            os._exit(3)
        time.sleep(0.05)


def _ticket(path: Path) -> int:
    """The number of tickets taken before this one (atomic across processes)."""
    d = path.with_name(path.name + ".tickets")
    d.mkdir(exist_ok=True)
    i = 0
    while True:
        try:
            os.close(os.open(d / str(i), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            return i
        except FileExistsError:
            i += 1


if __name__ != "__main__":  # (the command wrapper below needs neither numpy nor designgallery)
    from toy_systems import Toy

    class GatedToy(Toy):
        """``toy_systems.Toy`` whose mapping passes a :class:`Gate` before each batch."""

        def __init__(self, *, delay: float = 0.0, invalid_below: float = 0.0, scale_y: float = 1.0,
                     gate: str = ""):
            super().__init__(delay=delay, invalid_below=invalid_below, scale_y=scale_y)
            self.gate = gate
            self._options["gate"] = gate
            self._mapped = 0

        def map(self, X):
            if self.gate:
                pass_gate(self.gate, self._mapped, os.getpid())
            self._mapped += 1
            return super().map(X)


if __name__ == "__main__":  # python _waiting.py GATE PROGRAM ARGS...: a gated external program
    gate, argv = Path(sys.argv[1]), sys.argv[2:]
    if gate.exists():
        pids = gate.with_name(gate.name + ".pids")
        pids.mkdir(exist_ok=True)
        (pids / str(os.getpid())).touch()
        owner = os.getppid()                 # first: the file below, if any, was written before
        watched = _owner_file(gate)
        if watched.exists():
            owner = int(watched.read_text())
        pass_gate(gate, _ticket(gate), owner)
    os.execv(sys.executable, [sys.executable, *argv])
