"""Refine around an entry: a new gallery in the neighbourhood of one entry's input vector.

Marks et al. (1997, §4.2, §4.3) refine a design by building a second gallery whose inputs
are drawn "over a neighbourhood" of a chosen first draft: each input dimension is
restricted to ``±radius`` of its range around the entry (in unit coordinates, so a log
dimension gets a multiplicative neighbourhood; cut at the original bounds; a ``Choice`` is
kept fixed for ``radius < 0.5``, see :meth:`designgallery.Space.neighbourhood`). The
system is rebuilt from the parent gallery (:func:`designgallery.export.system_of`),
wrapped in :class:`~designgallery.systems.Restricted` with that neighbourhood, and built
with :func:`designgallery.build`. The new gallery's provenance links it to its parent::

    "parent": {"gallery": "../blobs", "entry": "e0012", "radius": 0.2}

(the parent folder relative to the new one). ``radius`` is always a fraction of the
*system's* full ranges, so refining a refined gallery with the same radius does not shrink
the neighbourhood; pass a smaller radius to zoom in.

The parent gallery is data: its system is re-created only from code the caller chose
(:func:`designgallery.export.system_of`: a built-in system by name; a user's class only
with ``--system module:Class``; a ``command`` system only with ``--allow-command``). Every
argument is checked before anything is written, so a refused refine leaves no folder.

CLI wiring (in ``cli.py``)::

    from .refine import add_refine_parser, cli_refine
    add_refine_parser(sub, parents=[common])        # then dispatch "refine" → cli_refine
"""
from __future__ import annotations

import math
import os
from pathlib import Path

from .export import ExportError, entry_vector, system_of

__all__ = ["refine", "add_refine_parser", "cli_refine", "MIN_RADIUS"]

#: the smallest radius: below it a neighbourhood holds no inputs that differ in any output
MIN_RADIUS = 1e-6


def refine(gallery_folder, entry_id: str, *, radius: float = 0.2, n: int = 64, out=None, seed: int = 0,
           system=None, allow_command: bool = False, **build_kw) -> Path:
    """Build a gallery of ``n`` entries in the ``±radius`` neighbourhood of one entry.

    Parameters
    ----------
    gallery_folder : path
        The parent gallery.
    entry_id : str
        The entry to refine around.
    radius : float
        Half-width of the neighbourhood as a fraction of each dimension's range, in
        ``[1e-6, 1]``.
    n : int
        Entries of the new gallery.
    out : path, optional
        The new gallery folder; default ``<parent>-<entry>-r<radius>`` beside the parent.
    seed : int
    system : System, System subclass or "module:Class", optional
        The parent's system, when it is not built in (a class of yours: the gallery never
        names the code that runs).
    allow_command : bool
        Re-create a ``command`` gallery's system, which runs the program its options name.
    **build_kw
        Passed to :func:`designgallery.build` (``method``, ``trials``, ``samples``,
        ``batch``, ``arrangement``, ``executor``, ``workers``, ``progress``, …).

    Returns
    -------
    Path
        The new gallery folder.
    """
    from ._build import build
    from .gallery import read_gallery
    from .systems import Restricted

    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not math.isfinite(radius) \
            or not MIN_RADIUS <= radius <= 1:
        raise ExportError(f"refine radius must be a fraction in [{MIN_RADIUS:g}, 1] of each dimension's range, "
                          f"got {radius!r}")
    parent = Path(gallery_folder)
    g = read_gallery(parent, check_media=False)
    system = system_of(g, system, allow_command=allow_command)
    x = entry_vector(g, entry_id, system.space)
    sub = system.space.neighbourhood(x, radius)
    out = Path(out) if out is not None else parent.resolve().parent / f"{parent.resolve().name}-{entry_id}-r{radius:g}"
    title = f"{g.title} · around {entry_id} (±{radius:g})"
    build_kw.setdefault("title", title)
    link = {"gallery": Path(os.path.relpath(parent.resolve(), out.resolve())).as_posix(),
            "entry": entry_id, "radius": float(radius)}
    # the wrapped class, for system_of (the build would record the Restricted wrapper's)
    cls = f"{type(system).__module__}:{type(system).__qualname__}"
    folder = Path(build(Restricted(system, sub), out=out, n=n, seed=seed,
                        provenance={"parent": link, "system_class": cls}, **build_kw))
    return folder


# -- command line ---------------------------------------------------------------------------
def add_refine_parser(subparsers, parents=()):
    """Add ``refine GALLERY ENTRY [--radius R] [--n N] [--out DIR] …`` to an argparse ``subparsers``."""
    from ._args import at_least, fraction, workers_flag
    from .export import add_code_flags, add_entry_command
    p = add_entry_command(
        subparsers, "refine", parents, help="build a gallery around one entry of a gallery",
        description="Build a new gallery in the neighbourhood of one entry's input vector (each "
                    "dimension within ±radius of its range), linked to its parent gallery.",
        gallery_help="the parent gallery folder", entry_help="entry id to refine around, e.g. e0012")
    p.add_argument("--radius", type=fraction(MIN_RADIUS), default=0.2,
                   help=f"fraction of each range, in [{MIN_RADIUS:g}, 1] (default 0.2)")
    p.add_argument("--n", type=at_least(2), default=64, help="entries of the new gallery (default 64)")
    p.add_argument("--trials", type=at_least(0), help="dispersion trials (default: the system's)")
    p.add_argument("--seed", type=at_least(0), default=0, help="seed (default 0)")
    p.add_argument("--out", metavar="DIR", help="new gallery folder (default <gallery>-<entry>-r<radius>)")
    workers_flag(p)
    p.add_argument("--serial", action="store_true", help="run the mapping in this process")
    p.add_argument("--restart", action="store_true",
                   help="discard an earlier run in the output folder (only the files it wrote)")
    p.add_argument("--accept-mapping-change", action="store_true",
                   help="resume although the mapping's code changed (when you know its outputs did not)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_code_flags(p)
    p.set_defaults(func=cli_refine)
    return p


def cli_refine(args) -> int:
    """Run ``designgallery refine``; prints the new folder; 2 with one sentence on bad input."""
    from ._errors import report, user_errors
    kw = {"radius": args.radius, "n": args.n, "out": args.out, "seed": args.seed,
          "progress": not args.quiet, "restart": args.restart,
          "accept_mapping_change": getattr(args, "accept_mapping_change", False),
          "system": getattr(args, "system", None), "allow_command": getattr(args, "allow_command", False)}
    if args.trials is not None:
        kw["trials"] = args.trials
    if args.workers is not None:
        kw["workers"] = args.workers
    if args.serial:
        kw["executor"] = "serial"
    try:
        folder = refine(args.gallery, args.entry, **kw)
    except user_errors() as e:
        if getattr(args, "debug", False):
            raise
        report(e)
        return 2
    print(folder)
    from ._args import serve_hint
    serve_hint(folder)
    return 0
