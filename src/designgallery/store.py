"""The run store: every evaluation of a run, crash-safe, in the run folder.

A run folder holds ``run.sqlite``, an SQLite database in WAL mode (write-ahead log:
a process killed at any moment, even by ``SIGKILL``, leaves the last committed state
intact), with

``meta``
    key/value rows: ``config`` (canonical JSON of the run-defining configuration),
    ``config_hash`` (its SHA-256), ``seed``, ``state`` (``"running"`` or ``"done"``),
    ``created``, ``version``.
``batches``
    one row per call of the :class:`~designgallery.evaluation.Evaluator`: sequence
    number, inputs ``(b, d_in)`` and outputs ``(b, d_out)`` as little-endian float64
    blobs, one status byte per candidate (0 ok, 1 non-finite, 2 error, 3 timeout), the
    error messages and the elapsed time.
``media``
    the media record of each rendered entry (so an interrupted render resumes too).

**Resume.** A dispersion is a deterministic function of its seed and of its mapping
outputs, so a rerun replays the recorded batches in order (the evaluator checks that the
requested inputs equal the recorded ones) and maps only the batches that were never
recorded. The run fast-forwards to where it stopped and ends with exactly the result of an
uninterrupted run.

**Durability.** Commits are grouped: a batch is committed as soon as ``commit_every_s``
(0.25 s) has passed since the last commit, so a kill loses at most the batch in flight,
or the last quarter second of cheap batches.
"""
from __future__ import annotations

import fcntl
import hashlib
import json
import shutil
import sqlite3
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

__all__ = ["RunStore", "RunMismatchError", "RunConfigChanged", "RunBusyError", "config_hash"]

FILE = "run.sqlite"
LOCK = "run.lock"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS batches (
    seq INTEGER PRIMARY KEY, n INTEGER NOT NULL, d_in INTEGER NOT NULL, d_out INTEGER NOT NULL,
    inputs BLOB NOT NULL, outputs BLOB NOT NULL, status BLOB NOT NULL, errors TEXT NOT NULL,
    elapsed REAL NOT NULL, created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS media (entry TEXT PRIMARY KEY, record TEXT NOT NULL);
"""


class RunMismatchError(BaseException):
    """The inputs asked for differ from those recorded for the same batch.

    A ``BaseException`` (like ``KeyboardInterrupt``), on purpose: it must abort the run,
    and not be taken by a dispersion's ``except Exception`` for a failing candidate.
    """


class RunConfigChanged(ValueError):
    """The run folder was made with a different configuration."""


class RunBusyError(RuntimeError):
    """Another process is running in the same folder."""


def canonical(config: dict) -> str:
    return json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)


def config_hash(config: dict) -> str:
    """SHA-256 of the canonical JSON of ``config`` (hex)."""
    return hashlib.sha256(canonical(config).encode()).hexdigest()


def _flat(d, prefix=""):
    out = {}
    for k, v in (d or {}).items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "."))
        else:
            out[key] = v
    return out


def _diff(old: dict, new: dict) -> str:
    a, b = _flat(old), _flat(new)
    parts = []
    for k in sorted(set(a) | set(b)):
        if a.get(k, "<unset>") != b.get(k, "<unset>"):
            parts.append(f"{k}: {a.get(k, '<unset>')!r} → {b.get(k, '<unset>')!r}")
    return "; ".join(parts[:4]) + (" …" if len(parts) > 4 else "")


class RunStore:
    """An open run store in ``folder`` (see the module docstring).

    Use :meth:`open` to create or reopen one with a configuration check.
    """

    def __init__(self, folder, *, commit_every_s: float = 0.25):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / FILE
        self.commit_every_s = commit_every_s
        self._lock = open(self.folder / LOCK, "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise RunBusyError(f"another designgallery process is running in {self.folder}; "
                               f"wait for it or use another --out folder") from None
        self.db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(_SCHEMA)
        self._in_tx = False
        self._last_commit = time.monotonic()

    # -- opening with a configuration check ------------------------------------------
    @classmethod
    def open(cls, folder, *, config: dict, seed: int = 0, restart: bool = False, **kw) -> "RunStore":
        """Open (or create) the store of ``folder`` for a run of ``config``.

        A folder made with another configuration is refused with
        :class:`RunConfigChanged`; ``restart=True`` deletes the earlier run's files
        (store, ``gallery.json``, ``media/``) and starts afresh.
        """
        folder = Path(folder)
        if restart:
            cls.remove_run(folder)
        elif (folder / "gallery.json").exists() and not (folder / FILE).exists():
            raise RunConfigChanged(f"{folder} holds a gallery that no run store describes; "
                                   f"use --out NEW_FOLDER for a new run, or --restart to replace it")
        store = cls(folder, **kw)
        old = store.get_meta("config")
        if old is None:
            store.set_meta("config", canonical(config))
            store.set_meta("config_hash", config_hash(config))
            store.set_meta("seed", str(int(seed)))
            store.set_meta("state", "running")
            store.set_meta("created", datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))
            from . import __version__
            store.set_meta("version", __version__)
        elif store.get_meta("config_hash") != config_hash(config):
            store.close()
            raise RunConfigChanged(
                f"the run in {folder} was made with a different configuration "
                f"({_diff(json.loads(old), json.loads(canonical(config)))}); "
                f"use --out NEW_FOLDER for a new run, or --restart to discard the old one")
        return store

    @staticmethod
    def remove_run(folder) -> None:
        """Delete the files a run wrote in ``folder`` (only those)."""
        folder = Path(folder)
        for name in (FILE, FILE + "-wal", FILE + "-shm", "gallery.json"):
            (folder / name).unlink(missing_ok=True)
        if (folder / "media").is_dir():
            shutil.rmtree(folder / "media")

    # -- metadata -----------------------------------------------------------------------
    def get_meta(self, key: str, default=None):
        row = self.db.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
        return default if row is None else row[0]

    def set_meta(self, key: str, value) -> None:
        self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, str(value)))

    @property
    def state(self) -> str:
        return self.get_meta("state", "running")

    def set_state(self, state: str) -> None:
        if state not in ("running", "done"):
            raise ValueError(f"state must be 'running' or 'done', got {state!r}")
        self.flush()
        self.set_meta("state", state)

    @property
    def config(self) -> dict:
        return json.loads(self.get_meta("config", "{}"))

    # -- batches ------------------------------------------------------------------------
    def n_batches(self) -> int:
        return self.db.execute("SELECT COUNT(*) FROM batches").fetchone()[0]

    def get_batch(self, seq: int):
        return self.db.execute("SELECT n, d_in, d_out, inputs, outputs, status, errors FROM batches WHERE seq=?",
                               (int(seq),)).fetchone()

    def check_replay(self, seq: int, rec, X: np.ndarray):
        """Decode a recorded batch after checking its inputs equal ``X``; returns ``(Y, status, errors)``."""
        n, d_in, d_out, xin, yout, st, errs = rec
        Xr = np.frombuffer(xin, "<f8").reshape(n, d_in)
        if Xr.shape != X.shape or not np.array_equal(Xr, X):
            where = "a different batch size" if Xr.shape != X.shape else "different input vectors"
            raise RunMismatchError(
                f"the run store in {self.folder} recorded {where} for batch {seq} than this run asks for, "
                f"so the code or its configuration changed since it was recorded; "
                f"use --out NEW_FOLDER for a new run, or --restart to discard the old one")
        Y = np.frombuffer(yout, "<f8").reshape(n, d_out).copy()
        status = np.frombuffer(st, np.int8).copy()
        return Y, status, [tuple(e) for e in json.loads(errs)]

    def put_batch(self, seq, X, Y, status, errors, elapsed: float) -> None:
        X = np.ascontiguousarray(X, "<f8")
        Y = np.ascontiguousarray(Y, "<f8")
        if not self._in_tx:
            self.db.execute("BEGIN")
            self._in_tx = True
        self.db.execute("INSERT OR REPLACE INTO batches VALUES (?,?,?,?,?,?,?,?,?,?)",
                        (int(seq), X.shape[0], X.shape[1], Y.shape[1], X.tobytes(), Y.tobytes(),
                         np.asarray(status, np.int8).tobytes(), json.dumps([list(e) for e in errors]),
                         float(elapsed), time.time()))
        if time.monotonic() - self._last_commit >= self.commit_every_s:
            self.flush()

    def flush(self) -> None:
        """Commit what is pending."""
        if self._in_tx:
            self.db.execute("COMMIT")
            self._in_tx = False
        self._last_commit = time.monotonic()

    def evaluations(self):
        """All recorded evaluations: ``(seq (m,), inputs (m, d_in), outputs (m, d_out), status (m,))``."""
        seqs, xs, ys, sts = [], [], [], []
        for seq, n, d_in, d_out, xin, yout, st in self.db.execute(
                "SELECT seq, n, d_in, d_out, inputs, outputs, status FROM batches ORDER BY seq"):
            seqs.append(np.full(n, seq))
            xs.append(np.frombuffer(xin, "<f8").reshape(n, d_in))
            ys.append(np.frombuffer(yout, "<f8").reshape(n, d_out))
            sts.append(np.frombuffer(st, np.int8))
        if not seqs:
            return np.zeros(0, int), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0, np.int8)
        return np.concatenate(seqs), np.vstack(xs), np.vstack(ys), np.concatenate(sts)

    # -- media ------------------------------------------------------------------------
    def put_media(self, records: dict) -> None:
        """Record ``{entry_id: media record}`` (committed at once)."""
        self.flush()
        self.db.execute("BEGIN")
        self.db.executemany("INSERT OR REPLACE INTO media VALUES (?, ?)",
                            [(k, json.dumps(v)) for k, v in records.items()])
        self.db.execute("COMMIT")

    def get_media(self) -> dict:
        return {k: json.loads(v) for k, v in self.db.execute("SELECT entry, record FROM media")}

    # -- closing ------------------------------------------------------------------------
    def close(self) -> None:
        if self.db is not None:
            self.flush()
            self.db.close()
            self.db = None
        if self._lock is not None:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
