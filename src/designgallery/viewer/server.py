"""A small read-only HTTP server for one gallery folder and the static viewer.

``/`` and every path outside ``/gallery/`` are files of the static viewer (``static/``);
``/gallery/<path>`` are the files of the gallery folder (docs/gallery-format.md). Only GET and
HEAD are answered. A request is resolved to a real path (symlinks followed) and refused with
403 unless that path lies inside the folder it was asked of; ``..`` segments, encoded
traversal (``%2e%2e``, ``%2f``), backslashes and NUL bytes are refused before any file is
touched. The server binds to 127.0.0.1 by default and then also checks the ``Host`` header
(a page on another site cannot reach it through DNS rebinding).

Paper: the interfaces of §2.3 (fig. 2) and §3.3 (fig. 5) are the static page; this module only
hands it the gallery.
"""
from __future__ import annotations

import os
import socket
import sys
import threading
import webbrowser
from dataclasses import dataclass, field
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote, urlsplit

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
    def __init__(self, status: HTTPStatus, why: str):
        super().__init__(why)
        self.status = status
        self.why = why


def _resolve(root: Path, rel: str) -> Path:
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

    # set on the subclass made per server
    gallery: Path
    static: Path
    check_host: bool
    quiet: bool

    def log_message(self, fmt, *args):  # noqa: D401 - http.server hook
        if not self.quiet:
            sys.stderr.write("%s - %s\n" % (self.address_string(), fmt % args))

    def _refuse(self, status: HTTPStatus, why: str, head: bool = False):
        body = f"{status.value} {status.phrase}: {why}\n".encode()
        self.send_response(status)
        self.send_header("Content-Type", "text/plain; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("X-Content-Type-Options", "nosniff")
        if status == HTTPStatus.METHOD_NOT_ALLOWED:
            self.send_header("Allow", "GET, HEAD")
        self.end_headers()
        if not head:
            self.wfile.write(body)

    def _locate(self) -> Path:
        raw = urlsplit(self.path).path
        if not raw.startswith("/"):
            raise _Refused(HTTPStatus.BAD_REQUEST, "request target must start with '/'")
        # Refuse encoded separators outright: '%2f' would let a '..' hide inside one segment.
        low = raw.lower()
        if "%2f" in low or "%5c" in low or "%00" in low:
            raise _Refused(HTTPStatus.FORBIDDEN, "encoded separator in path")
        path = unquote(raw, errors="strict")
        if path == "/gallery":
            raise _Refused(HTTPStatus.NOT_FOUND, "no such file")
        if path.startswith("/gallery/"):
            return _resolve(self.gallery, path[len("/gallery/"):])
        return _resolve(self.static, path[1:])

    def _serve(self, head: bool):
        if self.check_host:
            host = (self.headers.get("Host") or "").rsplit(":", 1)[0].strip("[]")
            if host not in _LOOPBACK:
                return self._refuse(HTTPStatus.FORBIDDEN, "unexpected Host header", head)
        try:
            target = self._locate()
        except _Refused as e:
            return self._refuse(e.status, e.why, head)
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
        self._refuse(HTTPStatus.METHOD_NOT_ALLOWED, "the viewer is read-only")

    do_POST = do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _not_allowed  # noqa: N815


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

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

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
                 *, quiet: bool = True) -> ViewerServer:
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
        Reserved for a later refine-from-the-viewer feature; the server is read-only either
        way (GET and HEAD only) and the flag is only recorded.
    quiet : bool
        Do not log requests to stderr.

    Returns
    -------
    ViewerServer
        with ``.url``, ``.port`` and ``.shutdown()``.
    """
    folder = _check_folder(folder)
    handler = type("Handler", (_Handler,), {
        "gallery": folder, "static": STATIC, "check_host": host in _LOOPBACK, "quiet": quiet})
    httpd = _Server((host, int(port)), handler)
    thread = threading.Thread(target=httpd.serve_forever, args=(0.05,), name="designgallery-viewer",
                              daemon=True)
    thread.start()
    return ViewerServer(folder=folder, host=host, port=httpd.server_address[1],
                        allow_runs=bool(allow_runs), _httpd=httpd, _thread=thread)


def serve(folder, port: int | None = None, open_browser: bool = True, *,
          host: str = "127.0.0.1", quiet: bool = True, stop: threading.Event | None = None):
    """Serve a gallery until Ctrl-C (or until ``stop`` is set).

    Prints the URL as the first line of output (flushed, so a parent process can read it),
    then opens it with :mod:`webbrowser` unless ``open_browser`` is false.
    """
    srv = start_server(folder, port=port or 0, host=host, quiet=quiet)
    print(srv.url, flush=True)
    print(f"serving {srv.folder} (read-only); press Ctrl-C to stop", flush=True)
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
