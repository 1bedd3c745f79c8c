"""A small read-only HTTP server for one gallery folder and the static viewer.

``/`` and every path outside ``/gallery/`` and ``/api/`` are files of the static viewer
(``static/``); ``/gallery/<path>`` are the files of the gallery folder (docs/gallery-format.md);
``/api/info`` is a small JSON record (the gallery's folder, for the refine command the page
shows, and whether runs are allowed). Only GET and HEAD are answered, except, when started
with ``allow_runs=True``, ``POST /api/refine`` (see below). A request is resolved to a real path (symlinks followed) and refused with
403 unless that path lies inside the folder it was asked of; ``..`` segments, encoded
traversal (``%2e%2e``, ``%2f``), backslashes and NUL bytes are refused before any file is
touched. The server binds to 127.0.0.1 by default and then also checks the ``Host`` header
(a page on another site cannot reach it through DNS rebinding).

Runs (``allow_runs=True``, loopback only): ``POST /api/refine`` with a JSON body
``{"entry", "radius", "n"}`` starts :func:`designgallery.refine.refine` in a background
thread (one at a time, :mod:`designgallery.viewer._runs`); ``GET /api/runs/<id>`` reports its
progress and result. Both require the secret token made at launch
(:func:`secrets.token_urlsafe`, in the printed URL ``…/?token=…``) in an ``X-DG-Token``
header (compared in constant time); the POST also needs an ``Origin`` header naming this
server, and any ``Sec-Fetch-Site`` other than ``same-origin`` is refused: no other web page
on the machine can start a run (it knows no token, and a cross-origin request with a custom
header would need a CORS preflight, which is refused). The refined gallery is written beside
its parent and then served under ``/g/<folder name>/`` (the viewer, its ``gallery/`` and its
``api/``, same rules); only folders a run of this server wrote are added, by name, so no
request can name a path.

Paper: the interfaces of §2.3 (fig. 2) and §3.3 (fig. 5) are the static page; this module only
hands it the gallery.
"""
from __future__ import annotations

import hmac
import json
import os
import secrets
import socket
import sys
import threading
import webbrowser
from dataclasses import dataclass, field
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import quote, unquote, urlsplit

from ._runs import MAX_N, RunRequestError, Runs, parse_request

__all__ = ["start_server", "serve", "ViewerServer", "STATIC"]

STATIC = Path(__file__).resolve().parent / "static"

#: MIME types by suffix; ``.js`` must be a JavaScript type for ES modules, ``.gz`` is bytes
#: the page decompresses itself (no Content-Encoding, or the browser would undo it first).
MIME = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json; charset=utf-8",
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".jpeg": "image/jpeg",
    ".webp": "image/webp",
    ".gif": "image/gif",
    ".svg": "image/svg+xml",
    ".gz": "application/octet-stream",
    ".bin": "application/octet-stream",
    ".txt": "text/plain; charset=utf-8",
    ".md": "text/plain; charset=utf-8",
    ".mp4": "video/mp4",
    ".webm": "video/webm",
    ".ico": "image/x-icon",
}

# The page may only talk to this server: no CDNs, no network.
CSP = ("default-src 'self'; img-src 'self' blob: data:; style-src 'self'; script-src 'self'; "
       "connect-src 'self'; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
       "frame-ancestors 'none'")

_LOOPBACK = {"127.0.0.1", "localhost", "::1"}


class _Refused(Exception):
    def __init__(self, status: HTTPStatus, why: str, location: str | None = None):
        super().__init__(why)
        self.status = status
        self.why = why
        self.location = location


@dataclass
class _State:
    """What the handlers of one server share."""

    allow_runs: bool = False
    token: str | None = None
    origins: frozenset = frozenset()
    galleries: dict = field(default_factory=dict)   # name -> folder, served under /g/<name>/
    runs: Runs | None = None


def _served_file(root: Path, rel: str) -> Path:
    """Map a decoded, ``/``-separated relative path to a file inside ``root`` or raise."""
    if "\x00" in rel or "\\" in rel:
        raise _Refused(HTTPStatus.FORBIDDEN, "NUL or backslash in path")
    parts = [p for p in rel.split("/") if p not in ("", ".")]
    if any(p == ".." for p in parts):
        raise _Refused(HTTPStatus.FORBIDDEN, "'..' in path")
    if parts and parts[0].endswith(":"):
        raise _Refused(HTTPStatus.FORBIDDEN, "drive-letter path")
    real_root = Path(os.path.realpath(root))
    target = Path(os.path.realpath(real_root.joinpath(*parts))) if parts else real_root
    if target != real_root and real_root not in target.parents:
        raise _Refused(HTTPStatus.FORBIDDEN, "path leaves the served folder")
    if target.is_dir():
        target = target / "index.html"
    if not target.is_file():
        raise _Refused(HTTPStatus.NOT_FOUND, "no such file")
    return target


class _Handler(BaseHTTPRequestHandler):
    server_version = "designgallery"
    sys_version = ""
    protocol_version = "HTTP/1.1"
    # headers and body go out in two writes: with Nagle's algorithm and the client's delayed
    # ACK every kept-alive response would wait ~40 ms (256 thumbnails: 2.5 s instead of 0.3 s)
    disable_nagle_algorithm = True

    # set on the subclass made per server
    gallery: Path
    static: Path
    check_host: bool
    quiet: bool
    state: _State

    def log_message(self, fmt, *args):  # noqa: D401 - http.server hook
        if not self.quiet:
            sys.stderr.write("%s - %s\n" % (self.address_string(), fmt % args))

    def _refuse(self, status: HTTPStatus, why: str, head: bool = False, allow: str = "GET, HEAD",
                location: str | None = None):
        body = f"{status.value} {status.phrase}: {why}\n".encode()
        self.send_response(status)
        self.send_header("Content-Type", "text/plain; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("X-Content-Type-Options", "nosniff")
        if status == HTTPStatus.METHOD_NOT_ALLOWED:
            self.send_header("Allow", allow)
        if location:
            self.send_header("Location", location)
        self.end_headers()
        if not head:
            self.wfile.write(body)

    def _json(self, status: HTTPStatus, obj, head: bool = False):
        body = (json.dumps(obj) + "\n").encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Content-Security-Policy", CSP)
        self.end_headers()
        if not head:
            self.wfile.write(body)

    def _route(self) -> tuple[str, Path, str]:
        """``(base URL, gallery folder, path below base)`` of the request, or raise."""
        raw = urlsplit(self.path).path
        if not raw.startswith("/"):
            raise _Refused(HTTPStatus.BAD_REQUEST, "request target must start with '/'")
        # Refuse encoded separators outright: '%2f' would let a '..' hide inside one segment.
        low = raw.lower()
        if "%2f" in low or "%5c" in low or "%00" in low:
            raise _Refused(HTTPStatus.FORBIDDEN, "encoded separator in path")
        path = unquote(raw, errors="strict")
        if path == "/g" or path.startswith("/g/"):
            # a gallery a run of this server wrote: looked up by name, never a path
            name, sep, rest = path[3:].partition("/")
            folder = self.state.galleries.get(name)
            if folder is None:
                raise _Refused(HTTPStatus.NOT_FOUND, "no such gallery")
            base = f"/g/{quote(name)}/"
            if not sep:
                raise _Refused(HTTPStatus.MOVED_PERMANENTLY, "see " + base, location=base)
            return base, folder, "/" + rest
        return "/", self.gallery, path

    def _host_ok(self) -> bool:
        if not self.check_host:
            return True
        raw = (self.headers.get("Host") or "").strip()
        host = raw[1:raw.find("]")] if raw.startswith("[") else raw.rsplit(":", 1)[0]
        return host in _LOOPBACK

    def _run_refusal(self, post: bool) -> str | None:
        """Why this request may not touch runs (None: it may)."""
        st = self.state
        site = self.headers.get("Sec-Fetch-Site")
        if site is not None and site != "same-origin":
            return f"runs are only started by this server's own page (Sec-Fetch-Site: {site})"
        if post:
            origin = self.headers.get("Origin")
            if origin is None:
                return "no Origin header"
            if origin not in st.origins:
                return "Origin is not this server"
        token = self.headers.get("X-DG-Token") or ""
        if not hmac.compare_digest(token.encode("utf-8", "replace"), st.token.encode()):
            return "missing or wrong X-DG-Token (use the URL the server printed)"
        return None

    def _parent_url(self, gallery: Path) -> str | None:
        """URL of the gallery's ``provenance.parent`` when this server serves it, else None."""
        try:
            link = json.loads((gallery / "gallery.json").read_text())["provenance"]["parent"]["gallery"]
            target = Path(os.path.realpath(gallery / link))
        except (OSError, ValueError, KeyError, TypeError):
            return None
        if target == Path(os.path.realpath(self.gallery)):
            return "/"
        for name, folder in list(self.state.galleries.items()):
            if Path(os.path.realpath(folder)) == target:
                return f"/g/{quote(name)}/"
        return None

    def _api(self, base: str, gallery: Path, path: str, head: bool):
        st = self.state
        if path == "/api/info":
            return self._json(HTTPStatus.OK, {"folder": str(gallery), "name": gallery.name, "base": base,
                                              "runs": st.allow_runs, "max_n": MAX_N,
                                              "parent": self._parent_url(gallery)}, head)
        if st.allow_runs and path == "/api/refine":
            return self._refuse(HTTPStatus.METHOD_NOT_ALLOWED, "POST a JSON body {entry, radius, n}",
                                head, allow="POST")
        if st.allow_runs and path.startswith("/api/runs/"):
            why = self._run_refusal(post=False)
            if why:
                return self._refuse(HTTPStatus.FORBIDDEN, why, head)
            run = st.runs.status(path[len("/api/runs/"):])
            if run is None:
                return self._refuse(HTTPStatus.NOT_FOUND, "no such run", head)
            return self._json(HTTPStatus.OK, run, head)
        return self._refuse(HTTPStatus.NOT_FOUND, "no such file", head)

    def _serve(self, head: bool):
        if not self._host_ok():
            return self._refuse(HTTPStatus.FORBIDDEN, "unexpected Host header", head)
        try:
            base, gallery, path = self._route()
            if path == "/api" or path.startswith("/api/"):
                return self._api(base, gallery, path, head)
            if path == "/gallery":
                raise _Refused(HTTPStatus.NOT_FOUND, "no such file")
            if path.startswith("/gallery/"):
                target = _served_file(gallery, path[len("/gallery/"):])
            else:
                target = _served_file(self.static, path[1:])
        except _Refused as e:
            return self._refuse(e.status, e.why, head, location=e.location)
        except UnicodeDecodeError:
            return self._refuse(HTTPStatus.BAD_REQUEST, "path is not UTF-8", head)
        try:
            data = target.read_bytes()
        except OSError:
            return self._refuse(HTTPStatus.NOT_FOUND, "unreadable file", head)
        ctype = MIME.get(target.suffix.lower(), "application/octet-stream")
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(data)))
        self.send_header("Cache-Control", "no-cache")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Content-Security-Policy", CSP)
        self.send_header("Referrer-Policy", "no-referrer")
        self.end_headers()
        if not head:
            self.wfile.write(data)

    def do_GET(self):  # noqa: N802 - http.server names
        self._serve(head=False)

    def do_HEAD(self):  # noqa: N802
        self._serve(head=True)

    def _not_allowed(self):
        self.close_connection = True          # a body may follow that nobody reads
        self._refuse(HTTPStatus.METHOD_NOT_ALLOWED, "the viewer is read-only")

    do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _not_allowed  # noqa: N815

    def do_POST(self):  # noqa: N802
        """``POST /api/refine`` (runs allowed, token, own origin); everything else is 405."""
        self.close_connection = True
        st = self.state
        if not self._host_ok():
            return self._refuse(HTTPStatus.FORBIDDEN, "unexpected Host header")
        try:
            base, gallery, path = self._route()
        except (_Refused, UnicodeDecodeError):
            return self._not_allowed()
        if not st.allow_runs or path != "/api/refine":
            return self._not_allowed()
        why = self._run_refusal(post=True)
        if why:
            return self._refuse(HTTPStatus.FORBIDDEN, why)
        ctype = (self.headers.get("Content-Type") or "").split(";")[0].strip().lower()
        if ctype != "application/json":
            return self._refuse(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "the body must be application/json")
        try:
            length = int(self.headers.get("Content-Length") or "")
        except ValueError:
            return self._refuse(HTTPStatus.LENGTH_REQUIRED, "Content-Length required")
        if not 0 <= length <= 4096:
            return self._refuse(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, "the body is limited to 4096 bytes")
        body = self.rfile.read(length)
        try:
            entry, radius, n = parse_request(body, gallery)
            run = st.runs.start(gallery, entry, radius, n)
        except RunRequestError as e:
            return self._json(HTTPStatus(e.status), {"error": str(e)})
        return self._json(HTTPStatus.ACCEPTED, run)


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, *a, **kw):
        self.open_connections: set = set()
        self._lock = threading.Lock()
        super().__init__(*a, **kw)

    def process_request(self, request, client_address):
        with self._lock:
            self.open_connections.add(request)
        super().process_request(request, client_address)

    def shutdown_request(self, request):
        with self._lock:
            self.open_connections.discard(request)
        super().shutdown_request(request)

    def handle_error(self, request, client_address):
        # a client (or shutdown) closing a kept-alive connection is not an error worth a traceback
        if isinstance(sys.exc_info()[1], (ConnectionResetError, BrokenPipeError)):
            return
        super().handle_error(request, client_address)

    def close_connections(self):
        """End kept-alive connections too, so a stopped server serves nothing more."""
        with self._lock:
            conns = list(self.open_connections)
        for c in conns:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass


@dataclass
class ViewerServer:
    """A running viewer server (see :func:`start_server`)."""

    folder: Path
    host: str
    port: int
    allow_runs: bool
    _httpd: _Server = field(repr=False)
    _thread: threading.Thread = field(repr=False)
    _state: _State = field(repr=False, default_factory=_State)

    @property
    def origin(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    @property
    def url(self) -> str:
        """The viewer's URL; with runs allowed it carries the secret token (``?token=…``)."""
        return f"{self.origin}/" + (f"?token={self.token}" if self.allow_runs else "")

    @property
    def token(self) -> str | None:
        """The secret a run request must carry (None unless runs are allowed)."""
        return self._state.token

    @property
    def runs(self) -> Runs | None:
        return self._state.runs

    @property
    def galleries(self) -> dict:
        """``{name: folder}`` of the refined galleries served under ``/g/<name>/``."""
        return dict(self._state.galleries)

    def shutdown(self) -> None:
        """Stop serving and close the socket (idempotent)."""
        if self._thread.is_alive():
            self._httpd.shutdown()
            self._thread.join(5)
        self._httpd.server_close()
        self._httpd.close_connections()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.shutdown()


def _check_folder(folder) -> Path:
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"gallery folder {folder} does not exist or is not a folder")
    if not (folder / "gallery.json").is_file():
        raise FileNotFoundError(f"{folder} is not a gallery: {folder / 'gallery.json'} is missing "
                                "(see docs/gallery-format.md)")
    return folder.resolve()


def start_server(folder, port: int = 0, host: str = "127.0.0.1", allow_runs: bool = False,
                 *, quiet: bool = True, run_options: dict | None = None) -> ViewerServer:
    """Serve ``folder`` and the viewer from a background thread.

    Parameters
    ----------
    folder : path
        A gallery folder (holds ``gallery.json``).
    port : int
        TCP port; 0 picks a free one (read it back from ``.port`` / ``.url``).
    host : str
        Interface to bind; loopback by default (then the ``Host`` header is checked too).
    allow_runs : bool
        Accept ``POST /api/refine`` from this server's own page carrying the token (see the
        module docstring); only on a loopback ``host``. Off: GET and HEAD only.
    quiet : bool
        Do not log requests to stderr.
    run_options : dict, optional
        Extra keywords for :func:`designgallery.refine.refine` in runs (``executor``,
        ``workers``, ``trials``, …), including what runs may re-create: ``system`` (a
        ``"module:Class"`` the server's user named) and ``allow_command``. Without them a
        run re-creates only a built-in system; nothing the gallery names is imported.

    Returns
    -------
    ViewerServer
        with ``.url``, ``.port`` and ``.shutdown()``.
    """
    folder = _check_folder(folder)
    if allow_runs and host not in _LOOPBACK:
        raise ValueError(f"allow_runs needs a loopback host (127.0.0.1, localhost, ::1), not {host!r}")
    state = _State(allow_runs=bool(allow_runs))
    if allow_runs:
        state.token = secrets.token_urlsafe(24)
        state.runs = Runs(state.galleries, run_options)
    handler = type("Handler", (_Handler,), {
        "gallery": folder, "static": STATIC, "check_host": host in _LOOPBACK, "quiet": quiet,
        "state": state})
    httpd = _Server((host, int(port)), handler)
    bound = httpd.server_address[1]
    state.origins = frozenset(f"http://{h}:{bound}" for h in ("127.0.0.1", "localhost", "[::1]"))
    thread = threading.Thread(target=httpd.serve_forever, args=(0.05,), name="designgallery-viewer",
                              daemon=True)
    thread.start()
    return ViewerServer(folder=folder, host=host, port=bound, allow_runs=bool(allow_runs),
                        _httpd=httpd, _thread=thread, _state=state)


def serve(folder, port: int | None = None, open_browser: bool = True, *,
          host: str = "127.0.0.1", quiet: bool = True, validate: bool = True,
          stop: threading.Event | None = None, allow_runs: bool = False,
          run_options: dict | None = None):
    """Serve a gallery until Ctrl-C (or until ``stop`` is set).

    With ``validate`` the folder is first checked with
    :func:`designgallery.gallery.read_gallery`, so a bad gallery fails here with one
    :class:`~designgallery.gallery.GalleryError` naming the file, key and problem, instead of
    as a broken page. Then prints the URL as the first line of output (flushed, so a parent
    process can read it) and opens it with :mod:`webbrowser` unless ``open_browser`` is false.
    With ``allow_runs`` the page may start refine runs (see :func:`start_server`); the
    printed URL then carries the secret token.
    """
    _check_folder(folder)
    if validate:
        from ..gallery import read_gallery
        read_gallery(folder)
    srv = start_server(folder, port=port or 0, host=host, quiet=quiet, allow_runs=allow_runs,
                       run_options=run_options)
    print(srv.url, flush=True)
    what = ("refine runs allowed from the page at the URL above (it holds the secret token); "
            f"new galleries are written beside {srv.folder.name}" if allow_runs else "read-only")
    print(f"serving {srv.folder} ({what}); press Ctrl-C to stop", flush=True)
    if open_browser:
        try:
            webbrowser.open(srv.url)
        except Exception as e:  # a missing browser must not stop the server
            print(f"could not open a browser: {e}", file=sys.stderr, flush=True)
    stop = stop or threading.Event()
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        srv.shutdown()
    return srv
