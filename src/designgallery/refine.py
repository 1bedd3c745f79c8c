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

CLI wiring (in ``cli.py``)::

    from .refine import add_refine_parser, cli_refine
    add_refine_parser(sub, parents=[common])        # then dispatch "refine" → cli_refine
"""
from __future__ import annotations

import math
import os
import sys
from pathlib import Path

from .export import ExportError, entry_vector, system_of

__all__ = ["refine", "add_refine_parser", "cli_refine"]


def refine(gallery_folder, entry_id: str, *, radius: float = 0.2, n: int = 64, out=None, seed: int = 0,
           system=None, **build_kw) -> Path:
    """Build a gallery of ``n`` entries in the ``±radius`` neighbourhood of one entry.

    Parameters
    ----------
    gallery_folder : path
        The parent gallery.
    entry_id : str
        The entry to refine around.
    radius : float
        Half-width of the neighbourhood as a fraction of each dimension's range, in
        ``(0, 1]``.
    n : int
        Entries of the new gallery.
    out : path, optional
        The new gallery folder; default ``<parent>-<entry>-r<radius>`` beside the parent.
    seed : int
    system : System, optional
        The parent's system, when it cannot be rebuilt from the gallery (a class defined
        in a script).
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
            or not 0 < radius <= 1:
        raise ExportError(f"refine radius must be a fraction in (0, 1] of each dimension's range, got {radius!r}")
    parent = Path(gallery_folder)
    g = read_gallery(parent, check_media=False)
    system = system if system is not None else system_of(g)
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
    p = subparsers.add_parser(
        "refine", parents=list(parents), help="build a gallery around one entry of a gallery",
        description="Build a new gallery in the neighbourhood of one entry's input vector (each "
                    "dimension within ±radius of its range), linked to its parent gallery.")
    p.add_argument("gallery", metavar="GALLERY", help="the parent gallery folder")
    p.add_argument("entry", metavar="ENTRY", help="entry id to refine around, e.g. e0012")
    p.add_argument("--radius", type=float, default=0.2, help="fraction of each range, in (0, 1] (default 0.2)")
    p.add_argument("--n", type=int, default=64, help="entries of the new gallery (default 64)")
    p.add_argument("--trials", type=int, help="dispersion trials (default: the system's)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--out", metavar="DIR", help="new gallery folder (default <gallery>-<entry>-r<radius>)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: all cores)")
    p.add_argument("--serial", action="store_true", help="run the mapping in this process")
    p.add_argument("--restart", action="store_true", help="discard an earlier run in the output folder")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cli_refine)
    return p


def cli_refine(args) -> int:
    """Run ``designgallery refine``; prints the new folder; 2 with one sentence on bad input."""
    from .gallery import GalleryError
    kw = {"radius": args.radius, "n": args.n, "out": args.out, "seed": args.seed,
          "progress": not args.quiet, "restart": args.restart}
    if args.trials is not None:
        kw["trials"] = args.trials
    if args.workers:
        kw["workers"] = args.workers
    if args.serial:
        kw["executor"] = "serial"
    try:
        print(refine(args.gallery, args.entry, **kw))
    except (ExportError, GalleryError) as e:
        if getattr(args, "debug", False):
            raise
        print(f"designgallery: error: {e}", file=sys.stderr, flush=True)
        return 2
    return 0
