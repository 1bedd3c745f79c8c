"""Export one gallery entry in the formats its system offers (``designgallery export``).

A gallery is a menu: once a person has picked an entry, its input vector goes back to the
tool it came from (Marks et al. 1997, §1). Each system lists its ``export_formats`` and
implements ``export(x, fmt) -> (suffix, bytes)``; JSON (the input vector by dimension
name) is always offered. :func:`export_entry` reads the gallery, re-creates its system
(:func:`system_of`) and asks it for the format; JSON works from ``gallery.json`` alone.

**A gallery is data, never code** (docs/trust.md). Galleries are shared, so
:func:`system_of` re-creates a *built-in* system by its registry name only, and nothing
else unless the caller names the code: a user's ``module:Class`` system only when the
caller passes it (``--system module:Class``, ``system=`` in Python), the ``command``
system (which runs the program its options name) only with ``--allow-command``
(``allow_command=True``). ``provenance.system_class`` and every other string of the
gallery are never imported; a refusal is one sentence saying which flag would allow it.

The exported file never overwrites an existing one unless asked to (``--force``).

CLI wiring (in ``cli.py``)::

    from .export import add_export_parser, cli_export
    add_export_parser(sub, parents=[common])        # then dispatch "export" → cli_export
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

# numpy and the gallery module load on first use, so that `designgallery --help` stays fast
if TYPE_CHECKING:
    import numpy as np
__all__ = ["export_entry", "write_export", "system_of", "rebuild_refusal", "entry_vector", "ExportError",
           "palette_lights",
           "add_export_parser", "cli_export"]


class ExportError(ValueError):
    """An export (or refine) that cannot be done: unknown entry, format or system."""


# -- re-creating the system of a gallery, from the caller's code only ---------------------
def _recorded_class(g) -> str | None:
    """The ``"module:Class"`` a build recorded (shown to the user, never imported)."""
    sysconf = (g.provenance.get("config") or {}).get("system") or {}
    for v in (g.provenance.get("system_class"), sysconf.get("class"), sysconf.get("name")):
        if isinstance(v, str) and ":" in v and not v.startswith(("__main__:", "__mp_main__:")):
            return v
    return None


def rebuild_refusal(gallery, system=None, *, allow_command: bool = False) -> str | None:
    """Why :func:`system_of` would refuse to re-create the gallery's system with these
    allowances (one sentence), or None when it would go ahead. Imports nothing."""
    from .gallery import Gallery, read_gallery
    from .systems import REGISTRY
    g = gallery if isinstance(gallery, Gallery) else read_gallery(gallery, check_media=False)
    if system is not None:
        return None
    name = g.system["name"]
    if name == "command":
        if allow_command:
            return None
        cmd = (g.system.get("options") or {}).get("command")
        return (f"{g.path}: system 'command' runs the program its options name ({cmd!r}), and a gallery never "
                f"chooses what runs on your machine; if you trust that command, allow it with --allow-command")
    if name in REGISTRY:
        return None
    recorded = _recorded_class(g)
    hint = (f"if you trust the module {recorded.partition(':')[0]!r}, name it yourself with --system {recorded}"
            if recorded else "name its class yourself with --system module:Class (system= in Python)")
    return (f"{g.path}: system {name!r} is not built in, and a gallery never chooses the code that is imported; "
            f"{hint}")


def _user_class(spec):
    """The class the caller named: a System subclass, a built-in name or ``"module:Class"``."""
    from .config import ConfigError, resolve_system_class
    from .systems import System
    if isinstance(spec, type):
        if not issubclass(spec, System):
            raise ExportError(f"system={spec.__name__} is not a designgallery.System subclass")
        return spec
    if not isinstance(spec, str):
        raise ExportError(f"system must be a System, a System subclass or 'module:Class', got {spec!r}")
    try:
        return resolve_system_class(spec, "--system", search=[Path.cwd()])
    except ConfigError as e:
        raise ExportError(str(e)) from None


def system_of(gallery, system=None, *, allow_command: bool = False):
    """Re-create the system a gallery was made with, from code the caller chose.

    Parameters
    ----------
    gallery : Gallery or path
    system : System, System subclass or str, optional
        The caller's own choice of code: an instance (returned as is), a class or
        ``"module:Class"`` (imported, then made with the gallery's ``system.options``), or
        a built-in name. Without it, only a built-in system is re-created, by the
        gallery's ``system.name``.
    allow_command : bool
        Let a ``command`` gallery's system be re-created (it runs the program named in
        its options).

    Raises
    ------
    ExportError
        When the system is not the caller's to run, or cannot be re-created, saying why.
    """
    from .gallery import Gallery, read_gallery
    from .systems import REGISTRY, System, load_system_class
    g = gallery if isinstance(gallery, Gallery) else read_gallery(gallery, check_media=False)
    if isinstance(system, System):
        return system
    name, options = g.system["name"], dict(g.system.get("options") or {})
    where = f"{g.path}: system {name!r}"
    if system is not None:
        cls = _user_class(system)
    else:
        why = rebuild_refusal(g, allow_command=allow_command)
        if why:
            raise ExportError(why)
        try:
            cls = load_system_class(name)       # a registry name: the package's own code
        except (ImportError, ValueError) as e:
            raise ExportError(f"{where} cannot be loaded: {e}") from None
        assert name in REGISTRY
    declared = getattr(cls, "name", None)
    if isinstance(declared, str) and declared != name:
        raise ExportError(f"{where}: the class {cls.__module__}:{cls.__qualname__} makes system "
                          f"{declared!r}; expected the gallery's {name!r}")
    try:
        sys_ = cls(**options)
    except Exception as e:
        raise ExportError(f"{where} could not be re-created with options {options}: "
                          f"{type(e).__name__}: {e}") from None
    if sys_.name != name:
        raise ExportError(f"{where}: the class {cls.__module__}:{cls.__qualname__} makes system "
                          f"{sys_.name!r}; expected the gallery's {name!r}")
    if sys_.space.names != g.space.names:
        raise ExportError(f"{where}: the re-created system's inputs {sys_.space.names} differ from the "
                          f"gallery's {g.space.names} (made by another version?)")
    return sys_


def palette_lights(design, space):
    """The lights of a palette design (the viewer's *export lighting* file: a dict or a
    path): ``(X (k, d) input vectors, intensities, rgb multipliers, the design dict)``.

    Raises ValueError naming the light when one has neither ``vector`` nor ``input`` or
    the wrong number of values."""
    import numpy as np
    if isinstance(design, (str, Path)):
        design = json.loads(Path(design).read_text())
    lights = design.get("lights") if isinstance(design, dict) else None
    if not lights:
        raise ValueError("a palette design needs a non-empty 'lights' list (the viewer's lighting.json)")
    rows, gains, cols = [], [], []
    for i, L in enumerate(lights):
        if "vector" in L:
            x = np.asarray(L["vector"], float)
        elif "input" in L:
            x = space.from_dicts([L["input"]])[0]
        else:
            raise ValueError(f"palette light {i} has neither 'vector' nor 'input'")
        if x.shape != (space.d,):
            raise ValueError(f"palette light {i}: vector has {x.size} values, the space has {space.d}")
        rows.append(x)
        gains.append(float(L.get("intensity", 1.0)))
        cols.append(tuple(float(c) for c in L.get("rgb", (1.0, 1.0, 1.0))))
    return np.array(rows), gains, cols, design


def _entry(gallery, entry_id: str) -> dict:
    try:
        return gallery.entry(entry_id)
    except KeyError:
        ids = gallery.ids
        raise ExportError(f"{gallery.path}: no entry {entry_id!r} (ids run {ids[0]} … {ids[-1]})") from None


def entry_vector(gallery, entry_id: str, space) -> np.ndarray:
    """The input vector ``(d,)`` of entry ``entry_id``, in ``space``'s native units."""
    return space.from_dicts([_entry(gallery, entry_id)["input"]])[0]


# -- exporting ------------------------------------------------------------------------------
def export_entry(gallery_folder, entry_id: str, fmt: str = "json", *, system=None,
                 allow_command: bool = False) -> tuple[str, bytes]:
    """Export entry ``entry_id`` of a gallery in format ``fmt``.

    Parameters
    ----------
    gallery_folder : path
    entry_id : str
    fmt : str
        One of the system's ``export_formats`` (``"json"`` always).
    system : System, System subclass or "module:Class", optional
        The gallery's system, when it is not built in (see :func:`system_of`).
    allow_command : bool
        Re-create a ``command`` system (see :func:`system_of`).

    Returns
    -------
    (suffix, content) : (str, bytes)
        File suffix (e.g. ``".json"``) and the file's content.

    Raises
    ------
    ExportError
        Unknown entry; a format the system does not offer (the message lists those it
        does); a system that cannot be rebuilt, for a format other than JSON.
    """
    from .gallery import read_gallery
    g = read_gallery(gallery_folder, check_media=False)
    if fmt == "json" and system is None and rebuild_refusal(g, allow_command=allow_command):
        e = _entry(g, entry_id)                  # from gallery.json alone: no code needed
        return ".json", json.dumps({"system": g.system["name"], "input": e["input"]}, indent=2).encode()
    try:
        system = system_of(g, system, allow_command=allow_command)
    except ExportError as why:
        if fmt != "json":
            raise ExportError(f"{why}; only 'json' can be exported without it") from None
        raise
    formats = tuple(getattr(system, "export_formats", ("json",)))
    if fmt not in formats:
        raise ExportError(f"system {system.name!r} exports {', '.join(repr(f) for f in formats)}; "
                          f"not {fmt!r}")
    x = entry_vector(g, entry_id, system.space)
    suffix, content = system.export(x, fmt)
    if isinstance(content, str):
        content = content.encode()
    return suffix, bytes(content)


def write_export(gallery_folder, entry_id: str, fmt: str = "json", out=None, *, system=None,
                 allow_command: bool = False, force: bool = False) -> Path:
    """Write :func:`export_entry`'s content to ``out``; return the path written.

    ``out`` defaults to ``<gallery name>-<entry><suffix>`` in the current folder; a folder
    ``out`` receives that file name. An existing file is refused unless ``force`` (then it
    is replaced atomically); nothing is written when the export is refused.
    """
    suffix, content = export_entry(gallery_folder, entry_id, fmt, system=system, allow_command=allow_command)
    name = f"{Path(gallery_folder).resolve().name}-{entry_id}{suffix}"
    out = Path(out) if out is not None else Path(name)
    if out.is_dir():
        out = out / name
    if out.is_dir():
        raise ExportError(f"--out {out} is a folder; expected a file name")
    if os.path.lexists(out) and not force:
        what = "a gallery's gallery.json" if out.name == "gallery.json" else "a file"
        raise ExportError(f"--out {out} exists ({what}) and is never overwritten without --force; "
                          f"expected a new file name")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(content)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


# -- command line ---------------------------------------------------------------------------
def add_export_parser(subparsers, parents=()):
    """Add ``export GALLERY ENTRY --format F [--out PATH]`` to an argparse ``subparsers``."""
    p = add_entry_command(
        subparsers, "export", parents, help="export one entry (JSON, or the system's own formats)",
        description="Export the input vector of one gallery entry in a format its system offers "
                    "(json always; e.g. a ParaView transfer-function preset, glTF lights).",
        gallery_help="gallery folder", entry_help="entry id, e.g. e0012")
    p.add_argument("--format", "-f", dest="format", default="json", metavar="F",
                   help="export format (default json); a wrong one lists the system's formats")
    p.add_argument("--out", "-o", metavar="PATH",
                   help="file or folder to write ('-' for stdout; default <gallery>-<entry><suffix> here)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    add_code_flags(p)
    p.set_defaults(func=cli_export)
    return p


def add_entry_command(subparsers, name: str, parents=(), *, help: str, description: str, gallery_help: str,
                      entry_help: str):
    """Add the command ``name GALLERY ENTRY …`` (one entry of a gallery folder) to an argparse
    ``subparsers``; returns its parser, for the command's own flags."""
    p = subparsers.add_parser(name, parents=list(parents), help=help, description=description)
    p.add_argument("gallery", metavar="GALLERY", help=gallery_help)
    p.add_argument("entry", metavar="ENTRY", help=entry_help)
    return p


def add_code_flags(p) -> None:
    """``--system`` and ``--allow-command``: the code a command may run for a gallery."""
    p.add_argument("--system", metavar="CLASS",
                   help="the gallery's system, when it is not built in: 'module:Class' (imported from here "
                        "or PYTHONPATH; only for code you trust)")
    p.add_argument("--allow-command", action="store_true",
                   help="re-create a 'command' gallery's system, which runs the program its options name")


def cli_export(args) -> int:
    """Run ``designgallery export``; returns the exit code (2 with one sentence on bad input)."""
    from ._errors import report, user_errors
    kw = {"system": getattr(args, "system", None), "allow_command": getattr(args, "allow_command", False)}
    try:
        if args.out == "-":
            sys.stdout.buffer.write(export_entry(args.gallery, args.entry, args.format, **kw)[1])
            sys.stdout.flush()
        else:
            print(write_export(args.gallery, args.entry, args.format, args.out, force=args.force, **kw))
    except user_errors() as e:
        if getattr(args, "debug", False):
            raise
        report(e)
        return 2
    return 0
