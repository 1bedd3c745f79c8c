"""Any external program as the mapping (the paper's closing point: a Design Gallery needs only
a measure of similarity, so it fits any parameter-driven process).

The config gives a command template, e.g. a Blender or Houdini batch render or any script::

    [system]
    name = "command"
    command = "python3 render.py --params {input} --out {output} --image {media}"
    space = [{name = "radius", low = 0.1, high = 1.0}, {name = "hue", low = 0, high = 1}]
    outputs = 64            # length of the output vector (or a list of names)
    timeout = 30            # seconds per candidate
    parallel = 2            # candidates run at once inside one batch

Placeholders: ``{input}`` a JSON file with the input vector by name, ``{output}`` the path
the program writes its output vector to (a JSON list, ``{"output": [...]}``, or ``.npy`` if
the template names ``{output}`` with that suffix via ``output_format = "npy"``), ``{media}``
an optional image path (PNG) the program may write for the gallery, ``{workdir}`` the
candidate's own folder.

Each candidate runs in its own folder under ``workdir`` keyed by a hash of its input vector
and of the mapping's fingerprint (the command template, the folder it runs in, and the
SHA-256 of its script files: every word of the template that names a file with a script
suffix such as ``.py`` or ``.sh``, the program itself when given as a path, and the files
listed in ``depends``). Rendering the chosen entries, and a resumed run, reuse the
program's outputs and media instead of running it again; after the script changes, the
key changes and nothing stale is reused (the run store refuses to resume, too).

A non-zero exit, a timeout, or a missing or garbled output makes that candidate invalid:
:meth:`CommandSystem.map` raises the first reason of its batch, so the evaluator isolates
the failing rows (a failure is remembered, so it is not run twice) and reports the real
cause ("exited with status 3", "timed out after 30 s") in the run's summary. The reason
and the tail of the program's stderr go to ``failures.jsonl`` in ``workdir``; nothing is
printed per failure, and the run goes on.

A command system is code chosen by whoever wrote its ``command``: a gallery that names one
is never re-run from the gallery alone (see docs/trust.md).
"""
from __future__ import annotations

import hashlib
import json
import os
import shlex
import shutil
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .._fingerprint import file_sha256
from ..space import Space
from ._base import System

__all__ = ["CommandSystem", "CommandFailure"]

_PLACEHOLDERS = ("input", "output", "media", "workdir")
#: words of a command template that name a script whose content defines the mapping
SCRIPT_SUFFIXES = frozenset({".py", ".sh", ".bash", ".zsh", ".r", ".jl", ".js", ".mjs", ".rb", ".pl", ".lua",
                             ".m", ".tcl", ".ps1", ".bat", ".cmd", ".mel", ".blend", ".hip", ".hipnc", ".ma",
                             ".mb", ".nk", ".c4d", ".max"})


class CommandFailure(Exception):
    """One candidate's program failed; carries the reason and stderr tail."""

    def __str__(self):
        reason = self.args[0] if self.args else "the command failed"
        tail = (self.args[1] if len(self.args) > 1 else "") or ""
        last = next((ln.strip() for ln in reversed(tail.splitlines()) if ln.strip()), "")
        return f"{reason} ({last[:200]})" if last else str(reason)


def _command_files(parts, cwd: Path, depends) -> dict[str, str]:
    """``{word: sha256}`` of the files a command template's words name (see the module docstring)."""
    files = {}
    for k, word in enumerate(parts):
        if "{" in word or not word:
            continue
        path = Path(word) if Path(word).is_absolute() else cwd / word
        if (path.suffix.lower() in SCRIPT_SUFFIXES or (k == 0 and os.sep in word)) and path.is_file():
            files[word] = file_sha256(path)
    for d in depends:
        path = Path(d) if Path(d).is_absolute() else cwd / d
        if not path.is_file():
            raise ValueError(f"depends names {d!r}, which is not a file (relative to the folder {cwd}); "
                             f"expected the files the program reads")
        files[str(d)] = file_sha256(path)
    return files


class CommandSystem(System):
    """Map input vectors by running an external program once per candidate.

    Parameters
    ----------
    command : str
        Command template with ``{input}``, ``{output}`` and optionally ``{media}``,
        ``{workdir}`` placeholders. Split with shell rules; no shell is involved.
    space : list of dict or Space
        The input dimensions (``{name, low, high, log}``, ``{name, kind="integer", ...}``,
        ``{name, kind="choice", options}``).
    outputs : int or list of str
        Output-vector length or names.
    workdir : str
        Folder for the candidates' files (default ``./command-work``).
    cwd : str
        Folder the program runs in (default: the current folder), so relative paths in
        ``command`` are relative to where ``designgallery run`` was started.
    timeout : float
        Seconds a candidate may run before it is killed and marked invalid.
    parallel : int
        How many candidates of a batch run at once.
    metric : {"euclidean", "manhattan"}
    output_format : {"json", "npy"}
    defaults : dict
        Dispersion/arrangement defaults (method, n, trials, ...).
    depends : list of str
        Further files the program's outputs depend on (data, a scene), relative to ``cwd``;
        their SHA-256 joins the mapping's fingerprint beside the script files found in
        ``command``.
    """

    name = "command"
    media_kinds = ("thumb", "full")

    def __init__(self, *, command: str, space, outputs, workdir: str = "command-work", timeout: float = 60.0,
                 parallel: int = 2, metric: str = "euclidean", output_format: str = "json", defaults=None,
                 scale=None, cwd: str = ".", depends=()):
        if not isinstance(command, str) or "{input}" not in command or "{output}" not in command:
            raise ValueError("command must be a string naming both {input} and {output}, "
                             f"got {command!r}")
        try:
            parts = shlex.split(command)
        except ValueError as e:
            raise ValueError(f"command {command!r} cannot be split: {e}") from None
        for p in parts:
            try:
                p.format(**{k: "" for k in _PLACEHOLDERS})
            except (KeyError, IndexError) as e:
                raise ValueError(f"command has unknown placeholder {e} in {p!r}; use "
                                 f"{', '.join('{%s}' % k for k in _PLACEHOLDERS)}") from None
            except ValueError as e:
                raise ValueError(f"command word {p!r} is not a valid template ({e}); write a literal "
                                 f"brace as {{{{ or }}}}") from None
        if output_format not in ("json", "npy"):
            raise ValueError(f"output_format must be 'json' or 'npy', got {output_format!r}")
        if isinstance(depends, str) or not all(isinstance(d, str) for d in depends):
            raise ValueError(f"depends must be a list of file names, got {depends!r}")
        program = parts[0]
        if "{" not in program:          # a program that cannot start fails every candidate: say so now
            where = Path(program) if Path(program).is_absolute() else Path(cwd) / program
            if (os.sep in program and not where.is_file()) or (os.sep not in program and shutil.which(program) is None):
                raise ValueError(f"command names the program {program!r}, which "
                                 + ("does not exist" if os.sep in program else "is not on PATH")
                                 + "; expected an installed program or the path to one")
        self.command = command
        self.space = space if isinstance(space, Space) else Space.from_dict_list(space)
        self.output_names = [f"y{i}" for i in range(outputs)] if isinstance(outputs, int) else list(outputs)
        if not self.output_names:
            raise ValueError("outputs must be a positive count or a non-empty list of names")
        # Resolved now, so worker processes started elsewhere agree on the folders.
        self.workdir = str(Path(workdir).resolve())
        self.cwd = str(Path(cwd).resolve())
        self.timeout = float(timeout)
        self.parallel = max(1, int(parallel))
        self.metric = metric
        self.scale = scale
        self.output_format = output_format
        self.defaults = {"method": "packing", "n": 32, "trials": 96, "batch": 8, "arrangement": "map",
                         **(defaults or {})}
        self._options = {"command": command, "space": self.space.as_dicts(), "outputs": outputs,
                         "workdir": str(workdir), "cwd": str(cwd), "timeout": self.timeout, "parallel": self.parallel,
                         "metric": metric, "output_format": output_format, "defaults": defaults or {},
                         "scale": scale}
        if depends:
            self._options["depends"] = list(depends)
        # what defines the outputs: the run store's fingerprint, which also keys the cache (read
        # once, here, so that every worker process agrees on it)
        self._command_fp = {"template": command, "cwd": self.cwd,
                            "files": _command_files(parts, Path(self.cwd), list(depends))}
        self._cache_key = hashlib.sha256(json.dumps(self.fingerprint(), sort_keys=True, default=str)
                                         .encode()).digest()
        self._failed: dict[str, CommandFailure] = {}

    def fingerprint(self) -> dict:
        return {**super().fingerprint(), "command": dict(self._command_fp)}

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_failed"] = {}           # remembered failures belong to one process
        return state

    # -- one candidate ------------------------------------------------------------------
    def _folder(self, x: np.ndarray) -> Path:
        key = hashlib.sha1(np.asarray(x, "<f8").tobytes() + self._cache_key).hexdigest()[:16]
        return Path(self.workdir) / f"c-{key}"

    def _run_one(self, x: np.ndarray) -> np.ndarray:
        folder = self._folder(x)
        if folder.name in self._failed:  # failed in this process already (a retry of its batch's rows)
            raise self._failed[folder.name]
        try:
            return self._attempt(x, folder)
        except CommandFailure as e:
            self._record_failure(x, e)
            self._failed[folder.name] = e
            raise

    def _attempt(self, x: np.ndarray, folder: Path) -> np.ndarray:
        out_path = folder / f"output.{self.output_format}"
        if out_path.exists():  # already computed by this mapping (resume, or render after dispersion)
            try:
                return self._read_output(out_path)
            except CommandFailure:
                pass
        folder.mkdir(parents=True, exist_ok=True)
        in_path = folder / "input.json"
        in_path.write_text(json.dumps(self.space.to_dicts(x[None])[0], indent=1))
        subs = {"input": str(in_path), "output": str(out_path), "media": str(folder / "media.png"),
                "workdir": str(folder)}
        argv = [p.format(**subs) for p in shlex.split(self.command)]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(argv, cwd=self.cwd, capture_output=True, timeout=self.timeout,
                                  stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired as e:
            raise CommandFailure(f"timed out after {self.timeout:g} s", _tail(e.stderr)) from None
        except OSError as e:
            raise CommandFailure(f"could not start {argv[0]!r}: {e.strerror}", "") from None
        (folder / "stderr.txt").write_bytes(proc.stderr or b"")
        if proc.returncode != 0:
            raise CommandFailure(f"exited with status {proc.returncode}", _tail(proc.stderr))
        if not out_path.exists():
            raise CommandFailure(f"wrote no output file {out_path.name}", _tail(proc.stderr))
        y = self._read_output(out_path)
        (folder / "time.txt").write_text(f"{time.perf_counter() - t0:.3f}\n")
        return y

    def _read_output(self, path: Path) -> np.ndarray:
        try:
            if self.output_format == "npy":
                y = np.load(path, allow_pickle=False)
            else:
                rec = json.loads(path.read_text())
                y = rec["output"] if isinstance(rec, dict) else rec
            y = np.asarray(y, float).ravel()
        except Exception as e:
            raise CommandFailure(f"garbled output file {path.name}: {type(e).__name__}: {e}", "") from None
        if y.shape != (len(self.output_names),):
            raise CommandFailure(f"output has {y.size} values, expected {len(self.output_names)}", "")
        return y

    def _record_failure(self, x, err: CommandFailure):
        Path(self.workdir).mkdir(parents=True, exist_ok=True)
        rec = {"input": self.space.to_dicts(x[None])[0], "reason": err.args[0], "stderr_tail": err.args[1]}
        with open(Path(self.workdir) / "failures.jsonl", "a") as f:
            f.write(json.dumps(rec) + "\n")

    # -- the mapping --------------------------------------------------------------------
    def map(self, X) -> np.ndarray:
        """Run the program for every row; raise the first row's failure after all have run
        (the evaluator then keeps the good rows and marks only the failed ones invalid)."""
        X = np.atleast_2d(np.asarray(X, float))
        Y = np.full((len(X), len(self.output_names)), np.nan)
        failed: dict[int, CommandFailure] = {}

        def one(i):
            try:
                Y[i] = self._run_one(X[i])
            except CommandFailure as e:
                failed[i] = e

        with ThreadPoolExecutor(self.parallel) as pool:
            list(pool.map(one, range(len(X))))
        if failed:
            raise failed[min(failed)]
        return Y

    def render(self, X, folder, ids, progress=None):
        folder = Path(folder)
        records = []
        for x, i in zip(np.atleast_2d(X), ids):
            src = self._folder(x) / "media.png"
            if not src.exists() and not (self._folder(x) / f"output.{self.output_format}").exists():
                try:
                    self._run_one(x)
                except CommandFailure:
                    pass
            if src.exists():
                shutil.copyfile(src, folder / f"{i}.full.png")
                _thumbnail(folder / f"{i}.full.png", folder / f"{i}.thumb.png")
                records.append({"thumb": f"media/{i}.thumb.png", "full": f"media/{i}.full.png"})
            else:  # the program makes no pictures: show its output vector as a bar chart
                y = self._run_one(x) if not (self._folder(x) / f"output.{self.output_format}").exists() \
                    else self._read_output(self._folder(x) / f"output.{self.output_format}")
                _bars(y, folder / f"{i}.thumb.png")
                records.append({"thumb": f"media/{i}.thumb.png"})
        return records


def _tail(data, n=2000) -> str:
    if not data:
        return ""
    text = data.decode(errors="replace") if isinstance(data, bytes) else str(data)
    return text[-n:]


def _thumbnail(src: Path, dst: Path, size=(128, 100)):
    from PIL import Image
    with Image.open(src) as im:
        im = im.convert("RGB")
        im.thumbnail(size)
        im.save(dst)


def _bars(y: np.ndarray, dst: Path, size=(128, 100)):
    from ..media import write_png
    w, h = size
    img = np.full((h, w, 3), 32, np.uint8)
    y = np.asarray(y, float)
    span = np.ptp(y) or 1.0
    v = (y - y.min()) / span
    bw = max(1, w // len(y))
    for k, val in enumerate(v[: w // bw]):
        top = int((1 - val) * (h - 4)) + 2
        img[top:h - 2, k * bw:(k + 1) * bw - (bw > 2)] = (200, 200, 200)
    write_png(dst, img)
