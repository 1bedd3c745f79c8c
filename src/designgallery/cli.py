"""The ``designgallery`` command.

::

    designgallery run CONFIG.toml [--out DIR] [--workers N] [--cluster ADDR] [--restart]
    designgallery demo NAME [--out DIR] [--no-serve]
    designgallery systems
    designgallery serve DIR [--port P] [--no-browser] [--allow-runs]

Exit codes: 0 done; 1 an unexpected error (one line; ``--debug`` shows the traceback), or
the Dask scheduler went away (one sentence: what is saved, how to resume);
2 bad input — a configuration, a flag, a gallery folder, a data file, a run folder that
cannot be used as asked (one sentence naming the file, flag or key and what was expected,
:mod:`designgallery._errors`); 130 interrupted (rerun the same command to resume). Output
into a closed pipe (``designgallery systems | head``) ends quietly.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from pathlib import Path

from ._args import Parser, cluster, port, serve_hint, workers_flag

__all__ = ["main", "parser"]

DEMOS = Path(__file__).resolve().parent / "demos"


def parser() -> argparse.ArgumentParser:
    """The ``designgallery`` command's argument parser (the docs' tests and the viewer's run
    endpoint read the same one)."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show full tracebacks on errors")
    p = Parser(
        prog="designgallery", parents=[common],
        description="Design Galleries (Marks et al., SIGGRAPH 1997): compute a broad selection of "
                    "perceptually different outputs of a graphics or animation process, arrange them, "
                    "and browse them.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    def executor_args(q):
        workers_flag(q)
        q.add_argument("--cluster", metavar="ADDR", type=cluster,
                       help="run the mapping on a Dask cluster: 'tcp://host:8786' or 'local:N'")
        q.add_argument("--serial", action="store_true", help="run the mapping in this process")
        q.add_argument("--restart", action="store_true",
                       help="discard an earlier run in the output folder (only the files it wrote) instead of "
                            "resuming it")
        q.add_argument("--accept-mapping-change", action="store_true",
                       help="resume although the mapping's code changed (when you know its outputs did not)")
        q.add_argument("--quiet", action="store_true", help="no progress bars")

    r = sub.add_parser("run", parents=[common], help="build the gallery a TOML config describes (resumable)",
                       description="Build the gallery a TOML config describes. Rerunning the same command "
                                   "after an interruption resumes where it stopped.")
    r.add_argument("config", metavar="CONFIG.toml")
    r.add_argument("--out", metavar="DIR", help="gallery folder (default: the config's [output] folder, "
                                                 "else galleries/<config name>)")
    executor_args(r)

    d = sub.add_parser("demo", parents=[common], help="build a built-in demo gallery and serve it",
                       description="Build the demo NAME (src/designgallery/demos/NAME.toml) and serve it.")
    d.add_argument("name", metavar="NAME", help=f"one of: {', '.join(_demo_names()) or '(none installed)'}")
    d.add_argument("--out", metavar="DIR", help="gallery folder (default: galleries/NAME)")
    d.add_argument("--no-serve", action="store_true", help="build only; print the folder")
    d.add_argument("--port", type=port, default=0, help="port to serve on (default: a free one)")
    d.add_argument("--no-browser", action="store_true", help="serve without opening a browser")
    executor_args(d)

    sub.add_parser("systems", parents=[common], help="list the built-in systems",
                   description="List the built-in systems and whether their dependencies are installed.")

    s = sub.add_parser("serve", parents=[common], help="serve a gallery folder to the browser",
                       description="Serve a gallery folder (read-only) on 127.0.0.1; prints the URL first.")
    s.add_argument("folder", metavar="DIR")
    s.add_argument("--port", type=port, default=0, help="port (default: a free one)")
    s.add_argument("--no-browser", action="store_true", help="do not open a browser")
    s.add_argument("--allow-runs", action="store_true",
                   help="let the page (at the printed URL, which holds a secret token) run refine")
    from .export import add_code_flags
    add_code_flags(s)

    from .export import add_export_parser
    from .refine import add_refine_parser
    add_refine_parser(sub, parents=[common])
    add_export_parser(sub, parents=[common])
    return p


def _demo_names() -> list[str]:
    return sorted(p.stem for p in DEMOS.glob("*.toml")) if DEMOS.is_dir() else []


def _run_kwargs(a) -> dict:
    kw = {"out": a.out, "workers": a.workers, "cluster": a.cluster, "restart": a.restart,
          "progress": not a.quiet, "accept_mapping_change": a.accept_mapping_change}
    if a.serial:
        kw["executor"] = "serial"
    return kw


def _cmd_run(a) -> int:
    from ._build import run_config
    folder = run_config(a.config, **_run_kwargs(a))
    print(folder)
    serve_hint(folder)
    return 0


def _cmd_demo(a) -> int:
    from ._build import run_config
    from .config import ConfigError
    path = DEMOS / f"{a.name}.toml"
    if not path.is_file():
        names = _demo_names()
        import difflib
        m = difflib.get_close_matches(a.name, names, n=1)
        raise ConfigError(f"there is no demo {a.name!r}" + (f" (did you mean {m[0]!r}?)" if m else "")
                          + f"; expected one of {', '.join(names) or '(none installed)'}.")
    kw = _run_kwargs(a)
    kw["out"] = a.out or Path("galleries") / a.name
    folder = run_config(path, **kw)
    if a.no_serve:
        print(folder)
        serve_hint(folder)
        return 0
    return _serve(folder, a.port, not a.no_browser)


def _cmd_systems(a) -> int:
    from .systems import REGISTRY
    width = max(len(k) for k in REGISTRY)
    for name, (module, _cls, summary) in REGISTRY.items():
        try:
            present = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            present = False
        print(f"{name:<{width}}  {summary}" + ("" if present else "  [not in this version]"))
    return 0


def _serve(folder, port, browser, allow_runs=False, run_options=None) -> int:
    if importlib.util.find_spec("designgallery.viewer") is None or \
            importlib.util.find_spec("designgallery.viewer.server") is None:
        print(folder)
        print("designgallery: the viewer is not part of this version; open the gallery folder above "
              "(gallery.json and media/) with another tool", file=sys.stderr)
        return 0
    from .config import ConfigError
    from .viewer.server import serve
    try:
        serve(Path(folder), port=port or None, open_browser=browser, allow_runs=allow_runs,
              run_options=run_options)
    except OSError as e:
        if e.errno is None or not port:
            raise
        raise ConfigError(f"--port {port} cannot be used ({e.strerror or e}); expected a free port, or "
                          f"--port 0 for any free one") from None
    return 0


def _cmd_serve(a) -> int:
    folder = Path(a.folder)
    if not (folder / "gallery.json").is_file():
        from .config import ConfigError
        raise ConfigError(f"{folder}: not a gallery folder (no gallery.json); expected a folder made by "
                          f"`designgallery run` or `designgallery demo`.")
    options = None
    if a.allow_runs:   # the page re-runs only the code the person who started the server named
        options = {"system": a.system, "allow_command": a.allow_command}
        from .export import rebuild_refusal
        why = rebuild_refusal(folder, a.system, allow_command=a.allow_command)
        if why:
            print(f"designgallery: warning: runs from the page will be refused: {why}", file=sys.stderr, flush=True)
    elif a.system or a.allow_command:
        from .config import ConfigError
        raise ConfigError("--system and --allow-command choose what the page's runs may re-create; expected "
                          "them with --allow-runs")
    return _serve(folder, a.port, not a.no_browser, a.allow_runs, options)


def _closed_pipe() -> int:
    """Output went into a closed pipe (``| head``): stop quietly, as Unix tools do."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 0


def main(argv=None) -> int:
    """Entry point of the ``designgallery`` command; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    a = parser().parse_args(argv)
    debug = getattr(a, "debug", False)
    from ._errors import report, user_errors
    from ._tasks import ClusterLost
    import signal

    def on_term(signum, frame):  # `kill` stops a run as cleanly as Ctrl-C
        raise KeyboardInterrupt

    if hasattr(signal, "SIGTERM"):
        signal.signal(signal.SIGTERM, on_term)
    try:
        from .export import cli_export
        from .refine import cli_refine
        rc = {"run": _cmd_run, "demo": _cmd_demo, "systems": _cmd_systems, "serve": _cmd_serve,
              "refine": cli_refine, "export": cli_export}[a.command](a)
        sys.stdout.flush()
        return rc
    except BrokenPipeError:
        return _closed_pipe()
    except KeyboardInterrupt:
        if debug:
            raise
        again = "the same command"
        if a.command in ("run", "demo", "refine"):
            again = f"`designgallery {' '.join(x for x in argv if x != '--restart')}`"
            print(f"\ndesigngallery: interrupted; the evaluations so far are saved, rerun {again} to resume.",
                  file=sys.stderr, flush=True)
        else:
            print("\ndesigngallery: interrupted.", file=sys.stderr, flush=True)
        return 130
    except user_errors() as e:
        if debug:
            raise
        report(e)
        return 2
    except ClusterLost as e:  # the Dask scheduler went away: one sentence, what was saved, how to resume
        if debug:
            raise
        report(e)
        return 1
    except Exception as e:  # one line, unless --debug
        if debug:
            raise
        from ._errors import first_line
        report(f"{type(e).__name__}: {first_line(e) if str(e) else ''} (rerun with --debug for the traceback)")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
