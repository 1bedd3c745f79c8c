"""Export one gallery entry in the formats its system offers (``designgallery export``).

A gallery is a menu: once a person has picked an entry, its input vector goes back to the
tool it came from (Marks et al. 1997, §1). Each system lists its ``export_formats`` and
implements ``export(x, fmt) -> (suffix, bytes)``; JSON (the input vector by dimension
name) is always offered. :func:`export_entry` reads the gallery, rebuilds its system from
the gallery's ``system.name`` and ``system.options`` (a built-in name, or the
``"module:Class"`` a build recorded in its provenance) and asks it for the format. A
system that cannot be rebuilt (a class defined in a script) still exports JSON, from
``gallery.json`` alone.

CLI wiring (in ``cli.py``)::

    from .export import add_export_parser, cli_export
    add_export_parser(sub, parents=[common])        # then dispatch "export" → cli_export
"""
from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

# numpy and the gallery module load on first use, so that `designgallery --help` stays fast
__all__ = ["export_entry", "write_export", "system_of", "entry_vector", "ExportError",
           "add_export_parser", "cli_export"]


class ExportError(ValueError):
    """An export (or refine) that cannot be done: unknown entry, format or system."""


# -- rebuilding the system of a gallery --------------------------------------------------
def _class_path(g: Gallery) -> str | None:
    """``"module:Class"`` of a user's system, as a build recorded it in the provenance."""
    sysconf = (g.provenance.get("config") or {}).get("system") or {}
    for v in (g.provenance.get("system_class"), sysconf.get("class"), sysconf.get("name")):
        if isinstance(v, str) and ":" in v:
            return v
    return None


def system_of(gallery):
    """Rebuild the system a gallery was made with.

    Parameters
    ----------
    gallery : Gallery or path
        A built-in system is rebuilt by name with ``system.options``; a user's system
        from the ``"module:Class"`` recorded in ``provenance.config.system`` (the module
        must be importable).

    Returns
    -------
    System

    Raises
    ------
    ExportError
        When the system cannot be rebuilt, saying why.
    """
    from .gallery import Gallery, read_gallery
    from .systems import REGISTRY, system as make_system
    g = gallery if isinstance(gallery, Gallery) else read_gallery(gallery)
    name, options = g.system["name"], dict(g.system.get("options") or {})
    where = f"{g.path}: system {name!r}"
    try:
        if name in REGISTRY:
            sys_ = make_system(name, **options)
        else:
            path = _class_path(g)
            if path is None or path.startswith("__main__:") or path.startswith("__mp_main__:"):
                raise ExportError(f"{where} is not built in, and its class was "
                                  + ("defined in a script (__main__)" if path else "not recorded")
                                  + "; pass the system yourself (system=...)")
            module, _, cls = path.partition(":")
            sys_ = getattr(importlib.import_module(module), cls)(**options)
    except ExportError:
        raise
    except Exception as e:
        raise ExportError(f"{where} could not be rebuilt with options {options}: "
                          f"{type(e).__name__}: {e}") from None
    if sys_.space.names != g.space.names:
        raise ExportError(f"{where}: the rebuilt system's inputs {sys_.space.names} differ from the "
                          f"gallery's {g.space.names} (made by another version?)")
    return sys_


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
def export_entry(gallery_folder, entry_id: str, fmt: str = "json", *, system=None) -> tuple[str, bytes]:
    """Export entry ``entry_id`` of a gallery in format ``fmt``.

    Parameters
    ----------
    gallery_folder : path
    entry_id : str
    fmt : str
        One of the system's ``export_formats`` (``"json"`` always).
    system : System, optional
        The gallery's system, when it cannot be rebuilt from the gallery.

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
    if system is None:
        try:
            system = system_of(g)
        except ExportError as why:
            if fmt != "json":
                raise ExportError(f"{why}; only 'json' can be exported without it") from None
            e = _entry(g, entry_id)
            return ".json", json.dumps({"system": g.system["name"], "input": e["input"]}, indent=2).encode()
    formats = tuple(getattr(system, "export_formats", ("json",)))
    if fmt not in formats:
        raise ExportError(f"system {system.name!r} exports {', '.join(repr(f) for f in formats)}; "
                          f"not {fmt!r}")
    x = entry_vector(g, entry_id, system.space)
    suffix, content = system.export(x, fmt)
    if isinstance(content, str):
        content = content.encode()
    return suffix, bytes(content)


def write_export(gallery_folder, entry_id: str, fmt: str = "json", out=None, *, system=None) -> Path:
    """Write :func:`export_entry`'s content to ``out``; return the path written.

    ``out`` defaults to ``<gallery name>-<entry><suffix>`` in the current folder; a folder
    ``out`` receives that file name.
    """
    suffix, content = export_entry(gallery_folder, entry_id, fmt, system=system)
    name = f"{Path(gallery_folder).resolve().name}-{entry_id}{suffix}"
    out = Path(out) if out is not None else Path(name)
    if out.is_dir():
        out = out / name
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(content)
    return out


# -- command line ---------------------------------------------------------------------------
def add_export_parser(subparsers, parents=()):
    """Add ``export GALLERY ENTRY --format F [--out PATH]`` to an argparse ``subparsers``."""
    p = subparsers.add_parser(
        "export", parents=list(parents), help="export one entry (JSON, or the system's own formats)",
        description="Export the input vector of one gallery entry in a format its system offers "
                    "(json always; e.g. a ParaView transfer-function preset, glTF lights).")
    p.add_argument("gallery", metavar="GALLERY", help="gallery folder")
    p.add_argument("entry", metavar="ENTRY", help="entry id, e.g. e0012")
    p.add_argument("--format", "-f", dest="format", default="json", metavar="F",
                   help="export format (default json); a wrong one lists the system's formats")
    p.add_argument("--out", "-o", metavar="PATH",
                   help="file or folder to write ('-' for stdout; default <gallery>-<entry><suffix> here)")
    p.set_defaults(func=cli_export)
    return p


def cli_export(args) -> int:
    """Run ``designgallery export``; returns the exit code (2 with one sentence on bad input)."""
    from .gallery import GalleryError
    try:
        if args.out == "-":
            sys.stdout.buffer.write(export_entry(args.gallery, args.entry, args.format)[1])
            sys.stdout.flush()
        else:
            print(write_export(args.gallery, args.entry, args.format, args.out))
    except (ExportError, GalleryError) as e:
        if getattr(args, "debug", False):
            raise
        print(f"designgallery: error: {e}", file=sys.stderr, flush=True)
        return 2
    return 0
