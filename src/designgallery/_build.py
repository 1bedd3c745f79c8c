"""Build a gallery: disperse → render media → arrange → write the gallery folder.

:func:`build` runs the whole data flow of a Design Gallery (Marks et al. 1997, §1) for
one system and writes a gallery folder the viewer opens. The folder is also the *run
folder*: its ``run.sqlite`` (:mod:`designgallery.store`) records every evaluation, so

- an interrupted build (Ctrl-C, ``kill -9``, a crash) rerun with the same arguments
  replays the recorded batches, maps only the missing ones and ends with exactly the
  result of an uninterrupted run (same seed, same entries, same trace);
- a finished build is never recomputed: rerunning returns the folder at once;
- a build with other run-defining arguments (system class and options, dispersion,
  arrangement, title, designgallery version) in the same folder is refused;
  ``restart=True`` discards the old run, or choose another ``out``;
- so is a build whose mapping has another fingerprint (``System.fingerprint()``: the
  package version, a hash of the system's source, a command and its script), since
  replayed outputs would hide the change; ``accept_mapping_change=True`` records the new
  fingerprint and resumes, for a change the user knows leaves the outputs alone.

Every argument is checked before the folder is touched, and a build that fails before it
recorded anything takes back the store it created: a refused build writes nothing. Files
are claimed in the run store before they are written (media are rendered into a recorded
temporary folder and moved in), so a later ``restart`` deletes exactly those, and no
build overwrites a file it did not write.

The executor (serial, processes, Dask) is not run-defining: results are identical on
every executor, so a run may be resumed on another one.

:func:`run_config` does the same from a TOML configuration (:mod:`designgallery.config`).
"""
from __future__ import annotations

import math
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .config import ConfigError, dispersion_methods
from .evaluation import Evaluator
from .store import RunStore

# The dispersion, the arrangement, the gallery writer and PIL are imported where they are
# used: a worker process imports this module to run _render_task and needs none of them.

__all__ = ["build", "run_config"]

#: the libraries whose versions a build records (Dask's too when it runs on a cluster)
_EXECUTOR_LIBRARIES = ("numpy", "scipy", "numba", "pymetis")


def _log(progress, msg):
    if progress:
        print(f"designgallery: {msg}", file=sys.stderr, flush=True)


def _metric_kind(metric):
    return metric if isinstance(metric, str) else getattr(metric, "kind", "euclidean")


def _render_task(system, X, ids, folder):
    """Render one chunk of entries into ``folder`` (the run's own staging folder, from which
    the caller moves the files into ``media/``). With ``folder`` None (a remote Dask worker),
    render into a temporary folder and return the files' bytes with the records."""
    if folder is not None:
        Path(folder).mkdir(parents=True, exist_ok=True)
        return system.render(X, Path(folder), list(ids), progress=None), None
    with tempfile.TemporaryDirectory() as tmp:
        records = system.render(X, Path(tmp), list(ids), progress=None)
        files = {p.relative_to(tmp).as_posix(): p.read_bytes() for p in sorted(Path(tmp).rglob("*")) if p.is_file()}
    return records, files


def _resolve_arrangement(arrangement, defaults):
    a = {"kind": defaults.get("arrangement", "map"), "branching": defaults.get("branching", 8),
         "height": defaults.get("height", 3), "on": defaults.get("arrange_on", "outputs")}
    if isinstance(arrangement, str):
        a["kind"] = arrangement
    elif isinstance(arrangement, dict):
        unknown = set(arrangement) - set(a) - {"layout"}
        if unknown:
            raise ValueError(f"arrangement: unknown key(s) {', '.join(sorted(unknown))}; "
                             f"expected kind, branching, height, on, layout")
        a.update({k: v for k, v in arrangement.items() if v is not None})
    elif arrangement is not None:
        raise ValueError(f"arrangement must be 'map', 'hierarchy' or a dict, got {arrangement!r}")
    if a["kind"] not in ("map", "hierarchy"):
        raise ValueError(f"arrangement kind must be 'map' or 'hierarchy', got {a['kind']!r}")
    if a["on"] not in ("outputs", "media"):
        raise ValueError(f"arrangement 'on' must be 'outputs' or 'media', got {a['on']!r}")
    if a.get("layout") is not None and a["layout"] not in ("mds", "grid"):
        raise ValueError(f"arrangement layout must be 'mds' or 'grid', got {a['layout']!r}")
    if a.get("layout") is not None and a["kind"] != "map":
        raise ValueError(f"arrangement layout {a['layout']!r} belongs to kind 'map', not {a['kind']!r}")
    if a["kind"] == "map":
        a.pop("branching"), a.pop("height")
    return a


def _budget(system, disp: dict, defaults: dict) -> dict:
    """The dispersion budget keywords: trials for evolution; for selection either random
    samples or, when the system offers one (``defaults["candidates"]``), its own candidate
    set (the paper's H positions x T light types), of which ``samples`` rows are drawn with
    the run's seed when fewer are asked for."""
    if "trials" in disp:
        return {"trials": disp["trials"]}
    if defaults.get("candidates") and hasattr(system, "candidates"):
        pool = np.asarray(system.candidates(disp["seed"]), float)
        if disp["samples"] < len(pool):
            keep = np.random.default_rng(disp["seed"]).choice(len(pool), disp["samples"], replace=False)
            pool = pool[np.sort(keep)]
        return {"candidates": pool}
    return {"samples": disp["samples"]}


def _checked_int(name, value, lo):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise ConfigError(f"{name} must be an integer ≥ {lo}, got {value!r}")
    return int(value)


def _check_executor(executor, workers, cluster, timeout, chunk):
    """The executor arguments, checked before anything starts (one sentence each)."""
    from .evaluation import parse_executor
    try:
        kind, address = parse_executor(executor, cluster)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    if isinstance(address, str) and not (address.startswith(("tcp://", "tls://", "inproc://", "ucx://"))
                                         or re.fullmatch(r"local:[1-9][0-9]*", address)):
        raise ConfigError(f"cluster {address!r} is not a cluster; expected a scheduler address "
                          f"'tcp://host:8786' or 'local:N' with N ≥ 1")
    if workers is not None:
        _checked_int("workers", workers, 1)
    if chunk is not None:
        _checked_int("chunk", chunk, 1)
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float))
                                or not math.isfinite(timeout) or timeout <= 0):
        raise ConfigError(f"timeout must be a positive number of seconds, got {timeout!r}")


def _distinct_inputs(space) -> int | None:
    """How many different input vectors ``space`` holds (None: as many as floats allow)."""
    count = 1
    for dim in space.dimensions:
        if dim.kind == "integer":
            count *= int(dim.high) - int(dim.low) + 1
        elif dim.kind == "choice":
            count *= len(dim.allowed)
        else:
            return None
    return count


def build(system, *, out, n=None, method=None, trials=None, samples=None, batch=None, seed=0,
          arrangement=None, executor="processes", workers=None, progress=True, title=None,
          cluster=None, timeout=None, chunk=None, restart=False, config=None, provenance=None,
          accept_mapping_change=False, inflight=None) -> Path:
    """Run a Design Gallery for ``system`` and write its gallery folder ``out``.

    Parameters
    ----------
    system : System or str
        A system instance, or the name of a built-in one.
    out : path
        The gallery (and run) folder.
    n, method, trials, samples, batch : optional
        Dispersion settings (see :func:`designgallery.disperse`); ``None`` takes
        ``system.defaults`` (then n = 64, method "packing", trials = 20 n or
        samples = 10 n, batch = 8).
    inflight : int, optional
        Evaluations kept in flight at once (see :func:`designgallery.disperse`; default one
        batch). Run-defining: it changes which set each proposal sees.
    seed : int
        Seed of the dispersion and of the arrangement.
    arrangement : {"map", "hierarchy"} or dict, optional
        Or a dict with ``kind``, ``branching``, ``height``, ``on``
        (``"outputs"``: the dispersion's scaled output vectors; ``"media"``: the system's
        ``arrangement_features`` of the rendered media, paper §3.3) and, for a map,
        ``layout`` (``"mds"`` or ``"grid"``: the viewer's first layout). A map always
        stores its grid layout too (``arrangement.grid``) and thumbnail sheets (``atlas``,
        one per stage of a system with ``stages``).
    executor, workers, cluster, timeout, chunk :
        Where the mapping and the rendering run (:class:`~designgallery.evaluation.Evaluator`).
    progress : bool
        Progress bars with ETA and stage messages on stderr.
    title : str, optional
    restart : bool
        Discard an earlier run in ``out`` (exactly the files it recorded as written)
        instead of resuming it or refusing a change.
    accept_mapping_change : bool
        Resume although the mapping's fingerprint changed (the new one is recorded): for a
        change the caller knows leaves every output as it was.
    config : dict, optional
        The configuration this build came from, stored in the provenance.
    provenance : dict, optional
        Extra provenance keys (e.g. ``parent`` for a refined gallery); not run-defining.

    Returns
    -------
    Path
        The gallery folder.
    """
    system = _system_instance(system)
    out = Path(out)
    defaults = dict(getattr(system, "defaults", {}) or {})
    disp, arr = _checked_settings(system, defaults, method=method, n=n, batch=batch, seed=seed,
                                  inflight=inflight, trials=trials, samples=samples, arrangement=arrangement,
                                  executor=executor, workers=workers, cluster=cluster, timeout=timeout, chunk=chunk)
    title = title or getattr(system, "title", None) or f"{system.name} gallery"
    run_def = _run_definition(system, title, disp, arr)

    t_start = time.perf_counter()
    store = RunStore.open(out, config=run_def, seed=disp["seed"], restart=restart,
                          fingerprint=system.fingerprint() if hasattr(system, "fingerprint") else None,
                          accept_change=accept_mapping_change)
    if _finished(store, out):
        return out
    resumed = store.n_batches()
    ev = _open_evaluator(system, store, executor=executor, workers=workers, cluster=cluster, timeout=timeout,
                         chunk=chunk)
    try:
        _announce(progress, out, system, disp, ev, resumed)
        timings = {}
        t0 = time.perf_counter()
        res = _disperse(system, ev, store, disp, defaults, progress)
        timings["dispersion_s"] = time.perf_counter() - t0

        ids = [f"e{i:04d}" for i in range(len(res.inputs))]
        _warn_repeats(res.inputs, disp["n"])
        t0 = time.perf_counter()
        records = _render(system, ev, store, res.inputs, ids, out, progress)
        timings["render_s"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        entries, arr_json = _entries_and_arrangement(system, res, records, ids, arr, out, disp["seed"])
        timings["arrangement_s"] = time.perf_counter() - t0
        atlas = _atlases(out, entries, system, store) if arr["kind"] == "map" else None

        timings["total_s"] = time.perf_counter() - t_start
        _write_gallery(out, store, title=title, system=system, entries=entries, arrangement=arr_json,
                       trace=res.trace, atlas=atlas,
                       provenance=_provenance(run_def, config, ev, res, timings, provenance))
        _report_end(progress, out, ev, res, len(ids), timings["total_s"])
    except KeyboardInterrupt:
        ev.terminate()
        store.close()
        raise
    except BaseException:
        ev.close()
        store.abandon()            # a store this call created and recorded nothing in goes again
        raise
    finally:
        ev.close()
        store.close()
    return out


def _system_instance(system):
    """The system a build runs: an instance, or the built-in one of that name."""
    from .systems import System, system as make_system
    if isinstance(system, str):
        system = make_system(system)
    if not isinstance(system, System):
        raise TypeError(f"build needs a designgallery.System (or a system name), got {type(system).__name__}")
    return system


def _checked_settings(system, defaults: dict, *, method, n, batch, seed, inflight, trials, samples,
                      arrangement, executor, workers, cluster, timeout, chunk) -> tuple[dict, dict]:
    """Every argument checked before the folder is touched: the run-defining dispersion and
    arrangement settings, and the executor's arguments (a ConfigError for the first bad one)."""
    disp = _dispersion_settings(defaults, method=method, n=n, batch=batch, seed=seed,
                                inflight=inflight, trials=trials, samples=samples)
    _check_executor(executor, workers, cluster, timeout, chunk)
    try:
        arr = _resolve_arrangement(arrangement, defaults)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    _check_distinct(system, disp["n"])
    return disp, arr


def _dispersion_settings(defaults: dict, *, method, n, batch, seed, inflight, trials, samples) -> dict:
    """The run-defining dispersion settings: each argument, else the system's default, else
    the library's (method "packing", n = 64, batch = 8, trials = 20 n or samples = 10 n),
    checked in this order so the first bad one is named."""
    method = method if method is not None else defaults.get("method", "packing")
    if method not in dispersion_methods():
        raise ConfigError(f"method {method!r} is not a dispersion method; expected one of "
                          f"{', '.join(repr(m) for m in dispersion_methods())}")
    n = _checked_int("n", n if n is not None else defaults.get("n", 64), 2)
    batch = _checked_int("batch", batch if batch is not None else defaults.get("batch", 8), 1)
    seed = _checked_int("seed", seed, 0)
    disp = {"method": method, "n": n, "batch": batch, "seed": seed}
    if inflight is not None:  # only when asked for: older run stores stay resumable
        disp["inflight"] = _checked_int("inflight", inflight, 1)
    if method == "selection":
        if trials is not None:
            raise ConfigError("trials belong to evolution; method 'selection' takes samples")
        disp["samples"] = _checked_int("samples", samples if samples is not None
                                       else defaults.get("samples", 10 * n), n)
    else:
        if samples is not None:
            raise ConfigError(f"samples belong to selection; method {method!r} takes trials")
        disp["trials"] = _checked_int("trials", trials if trials is not None else defaults.get("trials", 20 * n), 0)
    return disp


def _check_distinct(system, n: int) -> None:
    """Refuse an ``n`` larger than the number of different inputs: entries would repeat."""
    distinct = _distinct_inputs(system.space)
    if distinct is not None and n > distinct:
        raise ConfigError(f"n = {n} is more than the {distinct} different input vectors system "
                          f"{system.name!r} has here, so entries would repeat; expected n ≤ {distinct}")


def _run_definition(system, title: str, disp: dict, arr: dict) -> dict:
    """What defines the run: the run store refuses to resume under another definition."""
    from . import __version__
    return {"title": title, "designgallery": __version__,
            "system": {"name": system.name, "class": f"{type(system).__module__}:{type(system).__qualname__}",
                       "options": system.options()},
            "dispersion": disp, "arrangement": arr}


def _finished(store, out: Path) -> bool:
    """Whether the run in ``out`` is done already (its store is then closed: nothing to do)."""
    if store.state == "done" and (out / "gallery.json").is_file():
        store.close()
        _log(True, f"the run in {out} is finished; nothing to recompute (use --restart to run it again)")
        return True
    return False


def _open_evaluator(system, store, **executor) -> Evaluator:
    """The evaluator of ``system.map`` on the run store; a store that cannot get one is
    taken back (a build that recorded nothing leaves nothing behind)."""
    try:
        return Evaluator(system.map, store=store, d_out=len(getattr(system, "output_names", []) or []) or None,
                         **executor)
    except BaseException:
        store.abandon()
        raise


def _announce(progress, out: Path, system, disp: dict, ev, resumed: int) -> None:
    """Say what the build runs and where; warn when a Dask cluster would sit idle."""
    where = {"serial": "in this process", "processes": f"on {ev.n_workers} processes"}.get(
        ev.kind, f"on Dask {ev.address}")
    budget = f"{disp['trials']} trials" if "trials" in disp else f"{disp['samples']} samples"
    _log(progress, f"{'resuming' if resumed else 'building'} {out}: {system.name}, n = {disp['n']}, "
                   f"{disp['method']} with {budget}, batch {disp['batch']}, {where}"
                   + (f" ({resumed} batches recorded)" if resumed else ""))
    from .dispersion import in_flight_batches
    in_flight = disp["batch"] * in_flight_batches(disp.get("inflight"), disp["batch"])
    if ev.kind == "dask" and disp["method"] != "selection" and ev.n_workers > in_flight:
        _log(progress, f"the cluster has {ev.n_workers} worker threads but {in_flight} evaluations are in "
                       f"flight; set [dispersion] inflight = {ev.n_workers} to keep every worker busy "
                       f"(docs/cluster.md)")


def _disperse(system, ev, store, disp: dict, defaults: dict, progress):
    """The dispersion (paper §2.1) on the evaluator; every batch it mapped is committed."""
    from .dispersion import disperse
    res = disperse(system.space, ev, n=disp["n"], method=disp["method"], **_budget(system, disp, defaults),
                   batch=disp["batch"], seed=disp["seed"], metric=system.metric, scale=system.scale,
                   inflight=disp.get("inflight"), reject=getattr(system, "reject", None), progress=progress)
    store.flush()
    return res


def _warn_repeats(inputs, n: int) -> None:
    """Warn (even with --quiet) when entries repeat an input vector: the space is too small."""
    repeats = len(inputs) - len(np.unique(np.asarray(inputs, float), axis=0))
    if repeats:
        _log(True, f"warning: {repeats} of the {len(inputs)} entries repeat another entry's input vector "
                   f"(the space holds fewer different inputs than n = {n} can spread over)")


def _entries_and_arrangement(system, res, records: dict, ids: list, arr: dict, out: Path,
                             seed: int) -> tuple[list, dict]:
    """The gallery entries, and the arrangement's gallery.json object: a hierarchy, or a map
    with its grid layout beside the raw positions.

    ``arr["on"] == "media"`` arranges on the system's ``arrangement_features`` of the
    rendered media (paper §3.3); a system that offers none falls back to the scaled outputs.
    """
    from .arrangement import arrange, grid_json
    from .gallery import make_entries
    on = arr["on"]
    points, metric = None, None
    if on == "media":
        points = system.arrangement_features(out / "media", res.inputs)
        metric = _metric_kind(system.metric)
    if points is None:
        on, points, metric = "outputs", res.scaled_outputs, res.metric
    entries = make_entries(system.space, res.inputs, res.outputs, [records[eid] for eid in ids], ids)
    if arr["kind"] == "hierarchy":
        A = arrange(np.asarray(points, float), kind="hierarchy", metric=metric,
                    branching=arr["branching"], height=arr["height"], seed=seed)
        return entries, A.to_json(ids)
    A = arrange(np.asarray(points, float), kind="map", metric=metric, seed=seed)
    arr_json = A.to_json(ids, on=on)
    arr_json["grid"] = grid_json(ids, [arr_json["coords"][i] for i in ids])
    if arr.get("layout"):
        arr_json["layout"] = arr["layout"]
    return entries, arr_json


def _atlases(out: Path, entries: list, system, store) -> dict:
    """The map's thumbnail sheets (one file for all thumbnails, per stage: the first paint)."""
    from ._atlas import write_atlases
    return write_atlases(out, entries, getattr(system, "stages", None) or (), claim=store.claim)


def _provenance(run_def: dict, config, ev, res, timings: dict, extra) -> dict:
    """The gallery's provenance: configuration, seed, versions, timings and the evaluation's
    account (executor, evaluations, invalid ones, replayed batches, lost workers)."""
    from .gallery import library_versions
    return {
        "config": config if config is not None else run_def, "seed": int(run_def["dispersion"]["seed"]),
        "versions": library_versions(_EXECUTOR_LIBRARIES + (("dask", "distributed") if ev.kind == "dask" else ())),
        "timings": timings, "parent": None,
        "evaluation": {"executor": ev.kind if ev.kind != "dask" else str(ev.address),
                       "workers": ev.n_workers if ev.kind != "dask" else None,
                       "n_evaluations": int(res.n_evaluations), "n_invalid": int(res.n_invalid),
                       "first_error": res.first_error, "replayed": int(ev.n_replayed),
                       "workers_lost": int(ev.workers_lost), "n_lost": int(ev.n_lost)},
        "system_class": run_def["system"]["class"],
        **(extra or {}),
    }


def _write_gallery(out: Path, store, **gallery) -> None:
    """Write gallery.json and mark the run done.

    The file and the writer's temporary are claimed in the store first: a later
    ``--restart`` deletes them, and a kill leaves only a recorded temporary."""
    from .gallery import Gallery
    tmp = f".gallery.json.{os.getpid()}.tmp"
    store.claim(["gallery.json"])
    store.claim([tmp], kind="temp")
    Gallery.write(out, **gallery)
    store.release([tmp])
    store.set_state("done")


def _report_end(progress, out: Path, ev, res, n_entries: int, total_s: float) -> None:
    """The closing lines: invalid evaluations (said even with --quiet, the cause first) and
    what was written."""
    if res.n_invalid:
        _log(True, f"{_first_error_text(res.first_error)}: that and {res.n_invalid - 1} more of the "
                   f"{res.n_evaluations} evaluations were invalid and left out")
    lost = (f" ({ev.workers_lost} worker{'s' * (ev.workers_lost != 1)} lost, {ev.n_lost} evaluations "
            f"run again)") if ev.workers_lost or ev.n_lost else ""
    _log(progress, f"wrote {out / 'gallery.json'}: {n_entries} entries from {res.n_evaluations} evaluations"
                   f"{lost} in {total_s:.1f} s")


def _first_error_text(error: str | None) -> str:
    """A mapping's first error without the exception's module path (the cause first)."""
    return re.sub(r"^(?:[A-Za-z_]\w*\.)+(?=[A-Za-z_]\w*: )", "", error or "") or "an invalid output"


def _media_present(folder: Path, record: dict) -> bool:
    """Whether every file a media record names exists under the gallery ``folder``."""
    for kind, v in record.items():
        if kind == "detail" and isinstance(v, dict) and "path" not in v:
            continue  # pop-up key/values, not a file
        if kind == "stages" and isinstance(v, dict):
            if not all(isinstance(p, str) and (folder / p).is_file() for p in v.values()):
                return False
            continue
        path = v.get("path") if isinstance(v, dict) else v
        if isinstance(path, str) and not (folder / path).is_file():
            return False
    return True


def _render(system, ev, store, X, ids, out, progress):
    """Render the entries' media in chunks on the evaluator's executor, resumably.

    Each chunk renders into its own folder under the run's recorded staging folder
    ``.render/``; its files are then claimed in the store and moved into ``media/`` (a
    file there that the run did not write is never overwritten) before the chunk's media
    records are stored. So a kill at any moment leaves only recorded files behind."""
    media = out / "media"
    done = {k: v for k, v in store.get_media().items() if _media_present(out, v)}
    todo = [i for i, eid in enumerate(ids) if eid not in done]
    if not todo:
        return done
    if not media.is_dir():
        store.claim(["media"], kind="dir")
        media.mkdir(parents=True, exist_ok=True)
    remote = ev.kind == "dask"
    staging = out / ".render"
    if not remote:
        store.claim([".render"], kind="temp")
        staging.mkdir(exist_ok=True)
    if ev.kind == "serial":  # small chunks: a fine progress bar, little lost when interrupted
        size = max(1, min(16, math.ceil(len(todo) / 32)))
    else:  # a few chunks per worker, for load balance
        size = max(1, math.ceil(len(todo) / (4 * ev.n_workers)))
    groups = [todo[j:j + size] for j in range(0, len(todo), size)]
    args = [(system, X[g], [ids[i] for i in g], None if remote else staging / str(j)) for j, g in enumerate(groups)]
    from tqdm.auto import tqdm
    bar = tqdm(total=len(todo), desc="render", unit="entry", file=sys.stderr, disable=not progress,
               dynamic_ncols=True)

    def on_done(j, result):
        records, files = result
        g = groups[j]
        if len(records) != len(g):
            raise ValueError(f"{type(system).__name__}.render returned {len(records)} records for {len(g)} entries")
        chunk = staging / str(j)
        if files is None:
            files = {p.relative_to(chunk).as_posix(): p for p in sorted(chunk.rglob("*")) if p.is_file()}
        names = sorted(files)
        for folder in sorted({Path(f"media/{n}").parent.as_posix() for n in names} - {"media"}):
            if not (out / folder).is_dir():
                store.claim([folder], kind="dir")
                (out / folder).mkdir(parents=True, exist_ok=True)
        store.claim([f"media/{n}" for n in names])
        for n in names:
            src = files[n]
            if isinstance(src, Path):
                os.replace(src, media / n)
            else:
                (media / n).write_bytes(src)
        if not remote:
            shutil.rmtree(chunk, ignore_errors=True)
        new = {ids[i]: r for i, r in zip(g, records)}
        store.put_media(new)
        done.update(new)
        bar.update(len(g))

    try:
        ev.run_tasks(_render_task, args, on_done=on_done)
    finally:
        bar.close()
    if not remote:
        shutil.rmtree(staging, ignore_errors=True)
        store.release([".render"])
    return done


def run_config(path, *, out=None, workers=None, cluster=None, executor=None, restart=False, progress=True,
               accept_mapping_change=False, **overrides) -> Path:
    """Build the gallery a TOML configuration describes (see :mod:`designgallery.config`).

    ``out``, ``workers``, ``cluster`` and ``executor`` override the config's
    ``[output] folder`` and ``[evaluation]``; other keyword ``overrides`` go to
    :func:`build` (e.g. ``n=32``). The output folder defaults to ``galleries/<config name>``.
    """
    from .config import load_config, resolve_system_class, system_search_path

    cfg = load_config(path)
    kw = cfg.build_kwargs()
    cls = resolve_system_class(cfg.system, search=system_search_path(cfg.path))
    try:
        system = cls(**cfg.system_options)
    except (TypeError, ValueError, OSError) as e:
        msg = str(e).rstrip(".")
        key = msg.split(" ", 1)[0].rstrip(":")
        if key in cfg.system_options:   # the system's message names its option: say which table it is in
            raise ConfigError(f"{path}: [system] {msg}.") from None
        raise ConfigError(f"{path}: [system] options of {cfg.system!r} were refused: {msg}.") from None
    if cluster:
        kw["executor"], kw["cluster"] = "dask", cluster
    elif executor:
        kw["executor"] = executor
    if workers is not None:
        kw["workers"] = workers
        if kw["executor"] == "serial":
            kw["executor"] = "processes"
    kw["out"] = Path(out or kw["out"] or Path("galleries") / Path(path).stem)
    kw.update(overrides)
    raw = {"file": str(path), "title": cfg.title, "system": {"name": cfg.system, **cfg.system_options},
           "dispersion": cfg.dispersion, "evaluation": cfg.evaluation, "arrangement": cfg.arrangement,
           "output": {"folder": str(kw["out"])}}
    try:
        return build(system, restart=restart, progress=progress, config=raw,
                     accept_mapping_change=accept_mapping_change, **kw)
    except ConfigError as e:          # an argument check in build: name the config and its table
        msg = str(e)
        word = re.match(r"\w+", msg)
        table = {"n": "dispersion", "method": "dispersion", "trials": "dispersion", "samples": "dispersion",
                 "batch": "dispersion", "seed": "dispersion", "workers": "evaluation", "timeout": "evaluation",
                 "chunk": "evaluation", "cluster": "evaluation", "arrangement": "arrangement"}.get(
            word.group(0) if word else "")
        if table is None or msg.startswith(str(path)):
            raise
        raise ConfigError(f"{path}: [{table}] {msg}") from None
