"""A contract-test kit for Design Gallery systems, in the spirit of scikit-learn's ``check_estimator``.

``check_system(system)`` runs every check a system must pass to work with dispersion,
arrangement, the run store and the viewer, and raises :class:`SystemCheckError` listing
each check that failed and why. The test suite runs it on every built-in system; users run
it on their own.

The checks
----------
space         ``system.space`` is a :class:`~designgallery.Space`; names are unique.
batch shape   ``map`` of a ``(b, d_in)`` batch returns a finite-or-NaN float ``(b, d_out)``
              array, ``d_out == len(output_names)``.
invalid rows  a row is either wholly finite or wholly NaN (partial NaN rows would leak
              into distances); no infinities.
determinism   the same inputs map to the same outputs, and a row's output does not depend
              on the batch it arrives in (needed for resume and for parallel evaluation).
bounds        inputs at the corners of the space map without raising.
picklable     the system pickles, and the copy maps the same (processes, Dask).
defaults      ``defaults`` names a known method and arrangement.
media         ``render`` of one entry returns a media record whose files (each stage's too) exist inside the
              gallery folder, with the shapes the gallery format documents.
export        ``export(x, "json")`` gives JSON that names the input vector.
"""
from __future__ import annotations

import json
import pickle
import tempfile
import traceback
from pathlib import Path

import numpy as np

from .dispersion import DEFAULT_METHOD
from .dispersion import METHODS as _DISPERSION_METHODS
from .space import Space

__all__ = ["check_system", "SystemCheckError", "CHECKS"]

_METHODS = set(_DISPERSION_METHODS)
_ARRANGEMENTS = {"map", "hierarchy"}


class SystemCheckError(AssertionError):
    """Raised by :func:`check_system`; ``failures`` maps check name → message."""

    def __init__(self, system, failures: dict[str, str]):
        self.failures = failures
        lines = [f"{getattr(system, 'name', type(system).__name__)} failed {len(failures)} "
                 f"contract check(s):"] + [f"  - {k}: {v}" for k, v in failures.items()]
        super().__init__("\n".join(lines))


def _input_batch(system, n, seed):
    return system.space.sample(n, rng=seed)


def _check_space(system, ctx):
    if not isinstance(system.space, Space):
        raise AssertionError(f"space is a {type(system.space).__name__}, not a designgallery.Space")
    if len(system.output_names) == 0:
        raise AssertionError("output_names is empty")


def _check_batch_shape(system, ctx):
    X = _input_batch(system, ctx["n"], ctx["seed"])
    Y = np.asarray(system.map(X))
    if Y.shape != (len(X), len(system.output_names)):
        raise AssertionError(f"map of a ({len(X)}, {system.space.d}) batch returned shape {Y.shape}, "
                             f"expected ({len(X)}, {len(system.output_names)})")
    if not np.issubdtype(Y.dtype, np.floating):
        raise AssertionError(f"map returned dtype {Y.dtype}, expected floats")
    ctx["X"], ctx["Y"] = X, Y.astype(float)


def _check_invalid_rows(system, ctx):
    Y = ctx.get("Y")
    if Y is None:
        raise AssertionError("skipped: batch shape check failed")
    if np.isinf(Y).any():
        raise AssertionError("map returned infinities; mark invalid outputs with a row of NaN")
    nan = np.isnan(Y)
    partial = nan.any(axis=1) & ~nan.all(axis=1)
    if partial.any():
        raise AssertionError(f"rows {np.flatnonzero(partial).tolist()} are partly NaN; an invalid output "
                             "must be a whole row of NaN")
    if nan.all(axis=1).all():
        raise AssertionError("every sampled row is invalid (NaN); the default space maps to nothing")


def _same(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and np.array_equal(np.isnan(a), np.isnan(b)) and \
        np.allclose(np.nan_to_num(a), np.nan_to_num(b), rtol=1e-9, atol=1e-12)


def _check_determinism(system, ctx):
    X, Y = ctx.get("X"), ctx.get("Y")
    if X is None:
        raise AssertionError("skipped: batch shape check failed")
    if not _same(system.map(X), Y):
        raise AssertionError("mapping the same batch twice gave different outputs")
    rev = system.map(X[::-1])[::-1]
    if not _same(rev, Y):
        raise AssertionError("a row's output depends on its position in the batch")
    one = system.map(X[:1])
    if not _same(one, Y[:1]):
        raise AssertionError("a row's output depends on the size of the batch")


def _check_bounds(system, ctx):
    space = system.space
    corners = np.vstack([space.clip(space.low[None]), space.clip(space.high[None])])
    Y = np.asarray(system.map(corners))
    if Y.shape != (2, len(system.output_names)):
        raise AssertionError(f"map of the space's corners returned shape {Y.shape}")


def _check_picklable(system, ctx):
    copy = pickle.loads(pickle.dumps(system))
    X, Y = ctx.get("X"), ctx.get("Y")
    if X is not None and not _same(copy.map(X[:2]), Y[:2]):
        raise AssertionError("an unpickled copy maps differently from the original")


def _check_defaults(system, ctx):
    d = dict(getattr(system, "defaults", {}) or {})
    if d.get("method", DEFAULT_METHOD) not in _METHODS:
        raise AssertionError(f"defaults['method'] = {d.get('method')!r}, expected one of {sorted(_METHODS)}")
    if d.get("arrangement", "map") not in _ARRANGEMENTS:
        raise AssertionError(f"defaults['arrangement'] = {d.get('arrangement')!r}, "
                             f"expected one of {sorted(_ARRANGEMENTS)}")
    if int(d.get("n", 1)) < 1:
        raise AssertionError(f"defaults['n'] = {d.get('n')!r}, expected a positive count")


def _check_media(system, ctx):
    X, Y = ctx.get("X"), ctx.get("Y")
    if X is None:
        raise AssertionError("skipped: batch shape check failed")
    valid = np.flatnonzero(~np.isnan(Y).any(axis=1))
    if len(valid) == 0:
        raise AssertionError("skipped: no sampled row was valid, so there is no entry to render")
    x = X[valid[:1]]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        media = root / "media"
        media.mkdir()
        records = system.render(x, media, ["e0000"])
        if not isinstance(records, list) or len(records) != 1 or not isinstance(records[0], dict):
            raise AssertionError(f"render of one entry returned {type(records).__name__} "
                                 f"{records!r:.80}, expected a list of one dict")
        rec = records[0]
        if "thumb" not in rec:
            raise AssertionError(f"media record has no 'thumb' (keys: {sorted(rec)})")
        files = []
        for key, val in rec.items():
            if key == "detail" and isinstance(val, dict) and "path" not in val:
                continue  # pop-up key/values
            if key == "stages":  # one thumbnail path per stage name
                if not isinstance(val, dict) or not val:
                    raise AssertionError(f"media['stages'] is {val!r}, expected an object of stage name -> path")
                files += [(f"stages.{name}", p) for name, p in val.items()]
                continue
            files.append((key, val["path"] if isinstance(val, dict) else val))
        for key, path in files:
            if not isinstance(path, str):
                raise AssertionError(f"media[{key!r}] is {path!r}, expected a relative path or a record with 'path'")
            full = (root / path).resolve()
            if root.resolve() not in full.parents:
                raise AssertionError(f"media[{key!r}] = {path!r} is outside the gallery folder")
            if not full.is_file() or full.stat().st_size == 0:
                raise AssertionError(f"media[{key!r}] = {path!r} was not written")
        for key, val in rec.items():
            if key == "animation":
                missing = {"frames", "fps", "columns", "width", "height"} - set(val)
                if missing:
                    raise AssertionError(f"animation record lacks {sorted(missing)}")
            if key == "linear":
                missing = {"width", "height"} - set(val)
                if missing:
                    raise AssertionError(f"linear record lacks {sorted(missing)}")


def _check_export(system, ctx):
    x = system.space.sample(1, rng=ctx["seed"])[0]
    suffix, content = system.export(x, "json")
    rec = json.loads(content)
    text = json.dumps(rec)
    missing = [n for n in system.space.names if n not in text]
    if missing:
        raise AssertionError(f"JSON export does not name {missing}")


#: name → check function, in the order they run
CHECKS = {
    "space": _check_space,
    "batch shape": _check_batch_shape,
    "invalid rows": _check_invalid_rows,
    "determinism": _check_determinism,
    "bounds": _check_bounds,
    "picklable": _check_picklable,
    "defaults": _check_defaults,
    "media": _check_media,
    "export": _check_export,
}


def check_system(system, *, n: int = 6, seed: int = 0, media: bool = True, skip=()) -> list[str]:
    """Run the system contract checks; return the names of the checks that passed.

    Parameters
    ----------
    system : designgallery.System
        The system to check.
    n : int
        Batch size for the mapping checks.
    seed : int
        Seed of the sampled inputs.
    media : bool
        Also render one entry (slow systems may switch this off for quick runs).
    skip : iterable of str
        Names of checks not to run.

    Raises
    ------
    SystemCheckError
        Listing every failed check with its reason.
    """
    ctx = {"n": int(n), "seed": seed}
    failures, passed = {}, []
    for name, check in CHECKS.items():
        if name in skip or (name == "media" and not media):
            continue
        try:
            check(system, ctx)
            passed.append(name)
        except AssertionError as e:
            failures[name] = str(e)
        except Exception as e:  # a crash is a failure of that check, reported, not raised
            failures[name] = f"raised {''.join(traceback.format_exception_only(type(e), e)).strip()}"
    if failures:
        raise SystemCheckError(system, failures)
    return passed
