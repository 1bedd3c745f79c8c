"""Run configurations in TOML: loading, defaults and validation.

A configuration names everything a run needs::

    title = "Gaussian blobs"

    [system]              # name = a built-in system (``designgallery systems``) or "module:Class"
    name = "blobs"        # (a module in the config's folder, the current one or on PYTHONPATH);
                          # every other key is one of the system's keyword options

    [dispersion]
    method = "packing"    # the default; "selection" (fig. 1), "evolution" (fig. 4), "hybrid"
    n = 64                # entries to choose
    trials = 2000         # packing, evolution: evaluations after the n initial inputs
    # samples = 4000      # selection: random candidates to choose from
    batch = 8             # candidates mapped together
    # inflight = 64       # evaluations in flight at once (a cluster: about its worker threads)
    seed = 0

    [evaluation]
    executor = "processes"   # "serial", "processes" or "dask"
    workers = 2              # processes: how many (default: all cores)
    # cluster = "local:4"    # dask: a scheduler address "tcp://host:8786" or "local:N"
    # timeout = 60           # seconds one batch may take
    # chunk = 16             # candidates per task (default: adapted to the mapping's cost)

    [arrangement]
    kind = "map"             # "map" (MDS, fig. 5) or "hierarchy" (METIS, fig. 2)
    branching = 8            # hierarchy: w
    height = 3               # hierarchy: h
    on = "outputs"           # "outputs" or "media" (the full-size images, paper §3.3)
    layout = "grid"          # map: the viewer starts with "mds" (raw positions) or "grid" (no overlap)

    [output]
    folder = "galleries/blobs"   # relative to the current directory

Keys left out take the system's ``defaults`` and then the library defaults. Every problem
is reported as a :class:`ConfigError` whose message is one sentence naming the file, the
key and what was expected.
"""
from __future__ import annotations

import difflib
import importlib
import inspect
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["ConfigError", "RunConfig", "load_config", "parse_config", "resolve_system_class", "KNOWN_METHODS",
           "dispersion_methods", "system_search_path"]

#: used when the dispersion package does not say which methods it has
KNOWN_METHODS = ("packing", "selection", "evolution", "hybrid")

_TABLES = {
    "title": None,
    "system": None,  # free keys: the system's options
    "dispersion": {"method", "n", "trials", "samples", "batch", "seed", "inflight"},
    "evaluation": {"executor", "workers", "cluster", "timeout", "chunk"},
    "arrangement": {"kind", "branching", "height", "on", "layout"},
    "output": {"folder"},
}


class ConfigError(ValueError):
    """A configuration problem; the message is one sentence naming file, key and expectation."""


@dataclass
class RunConfig:
    """A validated configuration (keys not given are ``None``: the system's defaults apply)."""

    path: Path | None
    title: str | None
    system: str
    system_options: dict = field(default_factory=dict)
    dispersion: dict = field(default_factory=dict)
    evaluation: dict = field(default_factory=dict)
    arrangement: dict = field(default_factory=dict)
    output: dict = field(default_factory=dict)

    def build_kwargs(self) -> dict:
        """Keyword arguments of :func:`designgallery.build` (besides the system)."""
        d, e, a = self.dispersion, self.evaluation, self.arrangement
        kw = {k: d.get(k) for k in ("n", "method", "trials", "samples", "batch")}
        if d.get("inflight") is not None:
            kw["inflight"] = d["inflight"]
        kw["seed"] = d.get("seed", 0)
        kw["title"] = self.title
        kw["arrangement"] = {k: v for k, v in a.items() if v is not None} or None
        kw["executor"] = e.get("executor", "processes")
        for k in ("workers", "cluster", "timeout", "chunk"):
            if e.get(k) is not None:
                kw[k] = e[k]
        kw["out"] = self.output.get("folder")
        return kw


def _did_you_mean(word, options) -> str:
    m = difflib.get_close_matches(str(word), list(options), n=1, cutoff=0.6)
    return f" (did you mean {m[0]!r}?)" if m else ""


def dispersion_methods() -> tuple[str, ...]:
    """The dispersion methods a config may name (``[dispersion] method``)."""
    try:
        mod = importlib.import_module("designgallery.dispersion")
    except ImportError:
        return KNOWN_METHODS
    methods = getattr(mod, "METHODS", None)
    return tuple(methods) if methods else KNOWN_METHODS


def resolve_system_class(name: str, where: str = "[system] name", *, search=()):
    """The class of a built-in system name, or of ``"module:Class"`` (a user's system).

    A user's module is looked up on ``sys.path`` after the folders in ``search`` (the
    config's folder and the current directory, for a config), which are added to it.
    """
    import sys
    from .systems import REGISTRY, System, load_system_class
    if ":" in name:
        mod_name, _, cls_name = name.partition(":")
        for folder in search:
            folder = str(Path(folder).resolve())
            if folder not in sys.path:
                sys.path.append(folder)  # worker processes inherit sys.path
        try:
            module = importlib.import_module(mod_name)
        except ImportError as e:
            raise ConfigError(f"{where} = {name!r} cannot be imported ({e}); expected 'module:Class' "
                              f"in the config's folder, the current directory or on PYTHONPATH") from None
        except SyntaxError as e:
            raise ConfigError(f"{where} = {name!r}: {e.filename}:{e.lineno}: the module has a syntax error "
                              f"({e.msg}); expected a Python module defining {cls_name}") from None
        except Exception as e:  # the user's module failed while it was imported
            raise ConfigError(f"{where} = {name!r}: importing {mod_name!r} raised {type(e).__name__}: {e}; "
                              f"expected a module that imports cleanly") from None
        cls = getattr(module, cls_name, None)
        if cls is None:
            raise ConfigError(f"{where} = {name!r}: the module {mod_name!r} ({getattr(module, '__file__', '?')}) "
                              f"has no {cls_name!r}{_did_you_mean(cls_name, [k for k in vars(module) if not k.startswith('_')])}; "
                              f"expected 'module:Class'")
        if not (isinstance(cls, type) and issubclass(cls, System)):
            raise ConfigError(f"{where} = {name!r} is not a designgallery.System subclass")
        return cls
    if name not in REGISTRY:
        raise ConfigError(f"{where} = {name!r} is not a known system{_did_you_mean(name, REGISTRY)}; "
                          f"expected one of {', '.join(sorted(REGISTRY))} or 'module:Class'")
    try:
        return load_system_class(name)
    except ValueError as e:
        raise ConfigError(f"{where} = {name!r}: {e}") from None


def _option_names(cls):
    """Keyword options ``cls(...)`` accepts, or None when it takes ``**kwargs``."""
    try:
        params = inspect.signature(cls).parameters.values()
    except (TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    return [p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]


def _check_option_types(c, cls, options: dict) -> None:
    """An option whose default is a number, a boolean or a list takes a value of that kind
    (so ``blobs = "three"`` is refused naming the key, not deep inside the system)."""
    try:
        params = inspect.signature(cls).parameters
    except (TypeError, ValueError):
        return
    for k, v in options.items():
        p = params.get(k)
        if p is None or p.default is p.empty or p.default is None:
            continue
        dflt = p.default
        if isinstance(dflt, bool):
            ok, what = isinstance(v, bool), "true or false"
        elif isinstance(dflt, int):
            ok, what = isinstance(v, int) and not isinstance(v, bool), "an integer"
        elif isinstance(dflt, float):
            ok, what = isinstance(v, (int, float)) and not isinstance(v, bool), "a number"
        elif isinstance(dflt, (tuple, list)):
            ok, what = isinstance(v, list), "an array"
        else:
            continue
        if not ok:
            c.fail(f"[system] {k}", f"must be {what} (the default is {dflt!r}), got {v!r}")


class _Checker:
    def __init__(self, where: str):
        self.where = where

    def fail(self, key: str, msg: str):
        raise ConfigError(f"{self.where}: {key} {msg}.")

    def integer(self, table, key, lo, value):
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"[{table}] {key}", f"must be an integer ≥ {lo}, got {value!r}")
        if value < lo:
            self.fail(f"[{table}] {key}", f"= {value} is out of range; expected an integer ≥ {lo}")
        return value

    def number(self, table, key, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            self.fail(f"[{table}] {key}", f"must be a positive number, got {value!r}")
        return float(value)

    def choice(self, table, key, value, options):
        if not isinstance(value, str) or value not in options:
            self.fail(f"[{table}] {key}", f"= {value!r} is not allowed{_did_you_mean(value, options)}; "
                                          f"expected one of {', '.join(repr(o) for o in options)}")
        return value

    def string(self, table, key, value):
        if not isinstance(value, str) or not value:
            self.fail(f"[{table}] {key}" if table else key, f"must be a non-empty string, got {value!r}")
        return value


def parse_config(data: dict, *, where: str = "<config>", path: Path | None = None) -> RunConfig:
    """Validate an already-parsed TOML document (see the module docstring for the keys)."""
    c = _Checker(where)
    for key, value in data.items():
        if key not in _TABLES:
            raise ConfigError(f"{where}: unknown key {key!r}{_did_you_mean(key, _TABLES)}; "
                              f"expected title or the tables [system], [dispersion], [evaluation], "
                              f"[arrangement], [output].")
        if key != "title" and not isinstance(value, dict):
            c.fail(key, f"must be a table ([{key}]), got {value!r}")
        if isinstance(_TABLES[key], set):
            for k in value:
                if k not in _TABLES[key]:
                    raise ConfigError(f"{where}: unknown key {k!r} in [{key}]{_did_you_mean(k, _TABLES[key])}; "
                                      f"expected one of {', '.join(sorted(_TABLES[key]))}.")
    title = data.get("title")
    if title is not None:
        c.string("", "title", title)

    sysd = dict(data.get("system") or {})
    if "name" not in sysd:
        c.fail("[system] name", "is missing; expected the name of a system (see `designgallery systems`)")
    name = c.string("system", "name", sysd.pop("name"))
    try:
        cls = resolve_system_class(name, "[system] name", search=system_search_path(path))
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None
    allowed = _option_names(cls)
    if allowed is not None:
        for k in sysd:
            if k not in allowed:
                raise ConfigError(f"{where}: [system] {k} is not an option of system {name!r}"
                                  f"{_did_you_mean(k, allowed)}; expected one of "
                                  f"{', '.join(allowed) if allowed else '(no options)'}.")
    _check_option_types(c, cls, sysd)

    disp = dict(data.get("dispersion") or {})
    methods = dispersion_methods()
    if "method" in disp:
        c.choice("dispersion", "method", disp["method"], methods)
    method = disp.get("method") or (getattr(cls, "defaults", {}) or {}).get("method", "packing")
    if "n" in disp:
        c.integer("dispersion", "n", 2, disp["n"])
    if "batch" in disp:
        c.integer("dispersion", "batch", 1, disp["batch"])
    if "inflight" in disp:
        c.integer("dispersion", "inflight", 1, disp["inflight"])
    if "seed" in disp:
        c.integer("dispersion", "seed", 0, disp["seed"])
    if "trials" in disp:
        c.integer("dispersion", "trials", 0, disp["trials"])
        if method == "selection":
            c.fail("[dispersion] trials", "is given but method 'selection' draws from samples; "
                                          "expected samples = N instead (trials belong to evolution)")
    if "samples" in disp:
        c.integer("dispersion", "samples", 1, disp["samples"])
        if method != "selection":
            c.fail("[dispersion] samples", f"is given but method {method!r} runs trials; "
                                           f"expected trials = N instead (samples belong to selection)")
        if "n" in disp and disp["samples"] < disp["n"]:
            c.fail("[dispersion] samples", f"= {disp['samples']} is smaller than n = {disp['n']}; "
                                           f"expected at least n candidates to choose from")

    ev = dict(data.get("evaluation") or {})
    if "executor" in ev:
        c.choice("evaluation", "executor", ev["executor"], ("serial", "processes", "dask"))
    if "workers" in ev:
        c.integer("evaluation", "workers", 1, ev["workers"])
    if "chunk" in ev:
        c.integer("evaluation", "chunk", 1, ev["chunk"])
    if "timeout" in ev:
        ev["timeout"] = c.number("evaluation", "timeout", ev["timeout"])
    if "cluster" in ev:
        _check_cluster(c, ev["cluster"])
        if ev.get("executor", "dask") != "dask":
            c.fail("[evaluation] cluster", f"is given with executor = {ev['executor']!r}; "
                                           f"expected executor = 'dask' (or no executor)")
        ev["executor"] = "dask"
    elif ev.get("executor") == "dask":
        c.fail("[evaluation] cluster", "is missing for executor = 'dask'; expected a scheduler address "
                                       "'tcp://host:8786' or 'local:N'")

    arr = dict(data.get("arrangement") or {})
    if "kind" in arr:
        c.choice("arrangement", "kind", arr["kind"], ("map", "hierarchy"))
    if "branching" in arr:
        c.integer("arrangement", "branching", 2, arr["branching"])
    if "height" in arr:
        c.integer("arrangement", "height", 1, arr["height"])
    if "on" in arr:
        c.choice("arrangement", "on", arr["on"], ("outputs", "media"))
    if "layout" in arr:
        c.choice("arrangement", "layout", arr["layout"], ("mds", "grid"))

    out = dict(data.get("output") or {})
    if "folder" in out:
        c.string("output", "folder", out["folder"])
    return RunConfig(path=path, title=title, system=name, system_options=sysd, dispersion=disp,
                     evaluation=ev, arrangement=arr, output=out)


def system_search_path(path: Path | None) -> list[Path]:
    """Where a config's ``module:Class`` system is looked for: its folder, then the current one."""
    return ([path.parent] if path is not None else []) + [Path.cwd()]


def _check_cluster(c: _Checker, value):
    if not isinstance(value, str) or not (
            value.startswith(("tcp://", "tls://", "inproc://", "ucx://"))
            or (value.startswith("local:") and value[6:].isdigit() and int(value[6:]) >= 1)):
        c.fail("[evaluation] cluster", f"= {value!r} is not a cluster; expected a scheduler address "
                                       f"'tcp://host:8786' or 'local:N' with N ≥ 1")


def load_config(path) -> RunConfig:
    """Read and validate the TOML configuration at ``path``; raises :class:`ConfigError`."""
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise ConfigError(f"{where}: no such config file" + (" (it is a folder)" if path.is_dir() else "") + ".")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{where}: TOML syntax error: {e}.") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{where}: not a UTF-8 text file; expected a TOML config.") from None
    return parse_config(data, where=where, path=path)
