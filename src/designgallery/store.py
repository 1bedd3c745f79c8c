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
``files``
    every path (relative to the run folder) the run writes, recorded *before* it is
    written: ``file`` (media, ``gallery.json``), ``dir`` (a folder the run made) or
    ``temp`` (a temporary file or folder, removed when the run reopens).

**Lock first, then touch.** :meth:`RunStore.open` takes the folder's lock (``run.lock``,
``flock``) before it reads, deletes or writes anything, so a second process on the same
folder is refused before it can harm the first. ``restart=True`` then deletes exactly the
files the ``files`` table records (and the folders it made, when empty), then the store:
a file the run never wrote is never deleted, and a kill in the middle leaves a store that
still lists what is left (a later open finishes the job). A command that is refused, or
fails before it recorded anything, leaves the folder as it found it.

**The mapping's fingerprint** (:mod:`designgallery._fingerprint`) is kept beside the
configuration; reopening with another one is refused (:class:`RunMappingChanged`, one
sentence saying what changed) unless the caller accepts the change.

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
import os
import shutil
import sqlite3
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

__all__ = ["RunStore", "RunMismatchError", "RunRefused", "RunConfigChanged", "RunMappingChanged",
           "RunStoreDamaged", "ForeignFileError", "RunBusyError", "config_hash"]

FILE = "run.sqlite"
LOCK = "run.lock"
GALLERY = "gallery.json"
#: the store's own files (besides the lock, which is never deleted: it may be held)
STORE_FILES = (FILE, FILE + "-wal", FILE + "-shm")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS batches (
    seq INTEGER PRIMARY KEY, n INTEGER NOT NULL, d_in INTEGER NOT NULL, d_out INTEGER NOT NULL,
    inputs BLOB NOT NULL, outputs BLOB NOT NULL, status BLOB NOT NULL, errors TEXT NOT NULL,
    elapsed REAL NOT NULL, created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS media (entry TEXT PRIMARY KEY, record TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS files (path TEXT PRIMARY KEY, kind TEXT NOT NULL);
"""
_CLAIM_KINDS = ("file", "dir", "temp")


class RunMismatchError(BaseException):
    """The inputs asked for differ from those recorded for the same batch.

    A ``BaseException`` (like ``KeyboardInterrupt``), on purpose: it must abort the run,
    and not be taken by a dispersion's ``except Exception`` for a failing candidate.
    """


class RunRefused(ValueError):
    """The run folder cannot be used as asked; the message says why and the way out."""


class RunConfigChanged(RunRefused):
    """The run folder was made with a different configuration."""


class RunMappingChanged(RunConfigChanged):
    """The run folder was made by a mapping with another fingerprint."""


class RunStoreDamaged(RunRefused):
    """``run.sqlite`` is not a readable run store."""


class ForeignFileError(RunRefused):
    """The run would overwrite a file it did not write."""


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


def _unlink(path: Path) -> None:
    """Delete one file the run store recorded (the one place a run deletes a file); a
    folder found where a file was recorded is not the run's and stays."""
    if path.is_dir() and not path.is_symlink():
        return
    path.unlink(missing_ok=True)


def _rmtree(path: Path) -> None:
    """Delete a temporary folder the run store recorded (its contents are the run's)."""
    shutil.rmtree(path, ignore_errors=True)


def _rel(path) -> str:
    p = Path(path).as_posix()
    if Path(p).is_absolute() or ".." in Path(p).parts or p in ("", "."):
        raise ValueError(f"a run records paths inside its folder, got {path!r}")
    return p


class RunStore:
    """An open run store in ``folder`` (see the module docstring).

    Use :meth:`open` to create or reopen one with a configuration check.
    """

    def __init__(self, folder, *, commit_every_s: float = 0.25, _connect: bool = True):
        self.folder = Path(folder)
        self.path = self.folder / FILE
        self.commit_every_s = commit_every_s
        self.db = None
        self._in_tx = False
        self._last_commit = time.monotonic()
        # what this call created, so that a refused or failed-at-once command can take it back
        # the folder and every missing folder above it: what abandon() may take back
        self._made_dirs = [d for d in (self.folder, *self.folder.parents) if not d.exists()]
        self._made_lock = not (self.folder / LOCK).exists()
        self._made_store = False
        self.folder.mkdir(parents=True, exist_ok=True)
        self._lock = open(self.folder / LOCK, "a")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            self._lock = None
            raise RunBusyError(f"another designgallery process is running in {self.folder}; "
                               f"wait for it to end or use another --out folder (nothing was changed)") from None
        if _connect:
            try:
                self._connect()
            except BaseException:
                self.close()
                raise

    def _connect(self) -> None:
        """Open (or create) ``run.sqlite``; a file that is not a run store is refused."""
        self._made_store = self._made_store or not self.path.exists()
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            legacy = self.db.execute("SELECT name FROM sqlite_master WHERE type='table' AND name='meta'") \
                .fetchone() is not None and self.db.execute(
                    "SELECT name FROM sqlite_master WHERE type='table' AND name='files'").fetchone() is None
            self.db.executescript(_SCHEMA)
            if legacy:
                self._adopt_legacy()
        except sqlite3.DatabaseError as e:
            if self.db is not None:
                self.db.close()
                self.db = None
            raise RunStoreDamaged(
                f"{self.path} is not a readable run store ({e}); expected the store a designgallery run "
                f"wrote: use --out NEW_FOLDER, or --restart to discard it (only run.sqlite goes, the "
                f"folder's other files stay)") from None

    def _adopt_legacy(self) -> None:
        """A store from before the ``files`` table: its gallery and its media records are its own."""
        paths = [GALLERY] if (self.folder / GALLERY).is_file() else []
        for rec in self.get_media().values():
            for kind, v in rec.items():
                p = v.get("path") if isinstance(v, dict) else v
                if isinstance(p, str) and not (kind == "detail" and isinstance(v, dict) and "path" not in v):
                    paths.append(p)
        rows = [(_rel(p), "file") for p in paths]
        if (self.folder / "media").is_dir():
            rows.append(("media", "dir"))
        self.db.executemany("INSERT OR IGNORE INTO files VALUES (?, ?)", rows)

    # -- opening with a configuration check ------------------------------------------
    @classmethod
    def open(cls, folder, *, config: dict, seed: int = 0, restart: bool = False, fingerprint: dict | None = None,
             accept_change: bool = False, **kw) -> "RunStore":
        """Open (or create) the store of ``folder`` for a run of ``config``, lock first.

        A folder made with another configuration is refused with :class:`RunConfigChanged`,
        one made by a mapping with another ``fingerprint`` with :class:`RunMappingChanged`
        (unless ``accept_change``: the new fingerprint is then recorded and the run resumes);
        ``restart=True`` deletes the files the earlier run recorded and starts afresh. A
        gallery in ``folder`` that no run store describes is never touched.
        """
        folder = Path(folder)
        store = cls(folder, _connect=False, **kw)
        try:
            store._open(config=config, seed=seed, restart=restart, fingerprint=fingerprint,
                        accept_change=accept_change)
        except BaseException:
            store.abandon()
            raise
        return store

    def _open(self, *, config, seed, restart, fingerprint, accept_change):
        folder = self.folder
        had_store = self.path.exists()
        if had_store:
            try:
                self._connect()
            except RunStoreDamaged:
                if not restart or (folder / GALLERY).exists():
                    if restart:
                        raise RunStoreDamaged(
                            f"{self.path} is not a readable run store, so the gallery in {folder} cannot be told "
                            f"apart from files of yours; expected a folder a designgallery run made: use "
                            f"--out NEW_FOLDER (nothing was changed)") from None
                    raise
                for name in STORE_FILES:           # damaged beyond reading: only the store itself goes
                    _unlink(folder / name)
                had_store = False
        if os.path.lexists(folder / GALLERY) and (not had_store or GALLERY not in self.owned()):
            raise RunConfigChanged(f"{folder} holds a gallery that no run store describes, and a run never "
                                   f"overwrites what it did not write; use --out NEW_FOLDER for a new run "
                                   f"(nothing was changed)")
        if had_store and (restart or self.state == "discarding"):
            self.discard()                          # (a restart killed half-way is finished first)
            had_store = False
        if not had_store:
            self._connect()
        old = self.get_meta("config")
        if old is None:
            self.set_meta("config", canonical(config))
            self.set_meta("config_hash", config_hash(config))
            self.set_meta("seed", str(int(seed)))
            self.set_meta("state", "running")
            self.set_meta("created", datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))
            from . import __version__
            self.set_meta("version", __version__)
            if fingerprint is not None:
                self.set_meta("fingerprint", canonical(fingerprint))
            return
        self._check(folder, old, config, fingerprint, accept_change)
        self.clear_temporaries()                    # what a killed attempt left half-written

    def _check(self, folder, old, config, fingerprint, accept_change):
        if self.get_meta("config_hash") != config_hash(config):
            raise RunConfigChanged(
                f"the run in {folder} was made with a different configuration "
                f"({_diff(json.loads(old), json.loads(canonical(config)))}); "
                f"use --out NEW_FOLDER for a new run, or --restart to discard the old one")
        if fingerprint is None:
            return
        recorded = self.get_meta("fingerprint")
        if recorded == canonical(fingerprint):
            return
        from ._fingerprint import describe_change
        what = describe_change(json.loads(recorded) if recorded else None, json.loads(canonical(fingerprint)))
        if not accept_change:
            raise RunMappingChanged(
                f"the mapping changed since the run in {folder} was recorded ({what}), and resuming would mix "
                f"the outputs of two mappings; use --restart to recompute, --accept-mapping-change if the "
                f"change leaves every output as it was, or --out NEW_FOLDER")
        accepted = json.loads(self.get_meta("accepted_changes", "[]"))
        accepted.append({"when": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"), "change": what})
        self.set_meta("accepted_changes", json.dumps(accepted))
        self.set_meta("fingerprint", canonical(fingerprint))

    # -- the files a run writes ------------------------------------------------------------
    def claim(self, paths, kind: str = "file") -> None:
        """Record that the run is about to write ``paths`` (relative to the folder); committed
        at once, before the caller writes. A path that exists and is not the run's is
        refused with :class:`ForeignFileError` (nothing of the user's is overwritten)."""
        if kind not in _CLAIM_KINDS:
            raise ValueError(f"kind must be one of {_CLAIM_KINDS}, got {kind!r}")
        rows = [_rel(p) for p in paths]
        owned = self.owned()
        for p in rows:
            if p not in owned and os.path.lexists(self.folder / p):
                raise ForeignFileError(
                    f"{self.folder / p} exists and was not written by this run, and a run never overwrites "
                    f"what it did not write; move it away, or use --out NEW_FOLDER")
        new = [(p, kind) for p in rows if owned.get(p) != kind]
        if new:
            self.flush()
            self.db.execute("BEGIN")
            self.db.executemany("INSERT OR REPLACE INTO files VALUES (?, ?)", new)
            self.db.execute("COMMIT")

    def release(self, paths) -> None:
        """Forget temporary ``paths`` once they are gone (or renamed into recorded files)."""
        self.flush()
        self.db.executemany("DELETE FROM files WHERE path=? AND kind='temp'", [(_rel(p),) for p in paths])

    def owned(self) -> dict[str, str]:
        """``{path: kind}`` of everything the run recorded as its own."""
        return dict(self.db.execute("SELECT path, kind FROM files"))

    def clear_temporaries(self) -> None:
        """Delete the temporary files and folders an interrupted attempt left (recorded ones only)."""
        temps = [p for p, k in self.owned().items() if k == "temp"]
        for p in temps:
            target = self.folder / p
            if target.is_dir() and not target.is_symlink():
                _rmtree(target)
            else:
                _unlink(target)
        if temps:
            self.release(temps)

    def discard(self) -> None:
        """Delete what the run recorded as written (files, then its empty folders, then the
        store itself); nothing else. Safe to interrupt: the store goes last."""
        self.flush()
        self.set_meta("state", "discarding")       # a kill from here on: the next open finishes this
        owned = self.owned()
        for p, kind in sorted(owned.items()):
            target = self.folder / p
            if kind == "temp" and target.is_dir() and not target.is_symlink():
                _rmtree(target)
            elif kind != "dir":
                _unlink(target)
        for p in sorted((p for p, k in owned.items() if k == "dir"), key=lambda p: -p.count("/")):
            try:
                (self.folder / p).rmdir()           # only when empty: files of yours stay, and their folder
            except OSError:
                pass
        self.flush()
        self.db.close()
        self.db = None
        for name in STORE_FILES:
            _unlink(self.folder / name)

    def abandon(self) -> None:
        """Close; and when this call created the store and nothing was recorded in it, take
        back what it created (store, lock file, folder): a refused command writes nothing."""
        fresh = self._made_store
        if fresh and self.db is not None:
            try:
                fresh = (self.n_batches() == 0 and not self.owned()
                         and self.db.execute("SELECT 1 FROM media LIMIT 1").fetchone() is None)
            except sqlite3.Error:
                fresh = False
        self.close()
        if fresh:
            for name in STORE_FILES:
                _unlink(self.folder / name)
        if self._made_lock and (fresh or not self._made_store):   # no store of this call's stays behind
            _unlink(self.folder / LOCK)
        for d in self._made_dirs:                   # innermost first, each only when empty
            try:
                d.rmdir()
            except OSError:
                break

    @staticmethod
    def remove_run(folder) -> None:
        """Delete the files the run in ``folder`` recorded as written (only those), taking
        the folder's lock first; a folder without a store is left alone."""
        folder = Path(folder)
        if not (folder / FILE).exists():
            return
        store = RunStore(folder)
        try:
            store.discard()
        finally:
            store.close()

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
        # a last resort for a store nobody closed: a database or lock that fails to close now
        # (a damaged file, a vanished folder) or a store whose open failed half-way (no
        # attributes yet) has nothing left to save, and __del__ cannot report to anyone
        try:
            self.close()
        except (sqlite3.Error, OSError, AttributeError):
            pass
