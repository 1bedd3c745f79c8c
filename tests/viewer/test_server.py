"""The viewer's HTTP server, over plain HTTP (no browser): what it serves and what it refuses."""
from __future__ import annotations

import gzip
import http.client
import json
import os
import signal
import subprocess
import sys
import threading

import pytest

from designgallery.gallery import GalleryError
from designgallery.viewer import STATIC, hierarchy_gallery, serve, start_server

from _waiting import DEADLINE, Lines, running


@pytest.fixture
def served(tmp_path):
    """A gallery folder next to a secret file and a symlink pointing out of the folder."""
    root = tmp_path / "g"
    (root / "media").mkdir(parents=True)
    (root / "gallery.json").write_text(json.dumps({"schema": "designgallery/gallery"}))
    payload = gzip.compress(b"\x00\x3c" * 12)
    (root / "media" / "e0.full.f16.gz").write_bytes(payload)
    (root / "media" / "e0.thumb.png").write_bytes(b"\x89PNG\r\n\x1a\nfake")
    secret = tmp_path / "secret.txt"
    secret.write_text("top secret")
    os.symlink(secret, root / "media" / "leak.txt")
    os.symlink(tmp_path, root / "up")
    srv = start_server(root, port=0)
    yield srv, payload
    srv.shutdown()


def _get(srv, path, method="GET", host=None):
    c = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=60)  # in-process server; generous
    c.putrequest(method, path, skip_host=host is not None, skip_accept_encoding=True)
    if host is not None:
        c.putheader("Host", host)
    c.endheaders()
    r = c.getresponse()
    body = r.read()
    c.close()
    return r, body


def test_serves_viewer_and_gallery(served):
    srv, payload = served
    assert srv.url == f"http://127.0.0.1:{srv.port}/"
    r, body = _get(srv, "/")
    assert r.status == 200 and r.getheader("Content-Type").startswith("text/html")
    assert body == (STATIC / "index.html").read_bytes()
    r, body = _get(srv, "/gallery/gallery.json")
    assert r.status == 200 and json.loads(body)["schema"] == "designgallery/gallery"
    assert r.getheader("Content-Type").startswith("application/json")


def test_mime_types(served):
    srv, payload = served
    r, _ = _get(srv, "/js/main.js")
    assert r.status == 200 and r.getheader("Content-Type").startswith("text/javascript")
    r, _ = _get(srv, "/css/viewer.css")
    assert r.getheader("Content-Type").startswith("text/css")
    r, body = _get(srv, "/gallery/media/e0.full.f16.gz")
    assert r.status == 200 and body == payload          # bytes as stored, not decompressed
    assert r.getheader("Content-Type") == "application/octet-stream"
    assert r.getheader("Content-Encoding") is None
    r, _ = _get(srv, "/gallery/media/e0.thumb.png")
    assert r.getheader("Content-Type") == "image/png"


def test_head_has_no_body(served):
    srv, payload = served
    r, body = _get(srv, "/gallery/media/e0.full.f16.gz", method="HEAD")
    assert r.status == 200 and body == b"" and int(r.getheader("Content-Length")) == len(payload)


@pytest.mark.parametrize("path", [
    "/gallery/../secret.txt",
    "/gallery/media/../../secret.txt",
    "/gallery/%2e%2e/secret.txt",
    "/gallery/media/%2E%2E/%2e%2e/secret.txt",
    "/gallery/..%2fsecret.txt",
    "/gallery/media%5c..%5c..%5csecret.txt",
    "/gallery/media/leak.txt",          # symlink to a file outside
    "/gallery/up/secret.txt",           # symlink to a folder outside
    "/../secret.txt",
    "/%2e%2e/%2e%2e/etc/passwd",
    "/gallery/C:/Windows/win.ini",
    "/gallery/media/e0.thumb.png%00.txt",
])
def test_refuses_paths_outside(served, path):
    srv, _ = served
    r, body = _get(srv, path)
    assert r.status in (403, 404), (path, r.status)
    assert b"top secret" not in body


def test_absolute_path_stays_inside(served):
    srv, _ = served
    r, body = _get(srv, "/gallery//etc/passwd")
    assert r.status == 404 and b"root:" not in body
    r, _ = _get(srv, "http://127.0.0.1/gallery/gallery.json")  # absolute-form target
    assert r.status == 200


def test_missing_file_is_404(served):
    srv, _ = served
    assert _get(srv, "/gallery/media/nope.png")[0].status == 404
    assert _get(srv, "/nope.js")[0].status == 404


def test_read_only(served):
    srv, _ = served
    for method in ("POST", "PUT", "DELETE"):
        r, _ = _get(srv, "/gallery/gallery.json", method=method)
        assert r.status == 405 and "GET" in r.getheader("Allow")


def test_foreign_host_header_refused(served):
    srv, _ = served
    assert _get(srv, "/", host="evil.example:80")[0].status == 403
    assert _get(srv, "/", host=f"localhost:{srv.port}")[0].status == 200
    assert _get(srv, "/", host="[::1]")[0].status == 200
    assert _get(srv, "/", host="[::1]:80")[0].status == 200
    assert _get(srv, "/", host="[evil::1]:80")[0].status == 403
    assert _get(srv, "/", host="")[0].status == 403


def test_not_a_gallery(tmp_path):
    with pytest.raises(FileNotFoundError, match="gallery.json"):
        start_server(tmp_path)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        start_server(tmp_path / "absent")


def test_shutdown_frees_port(served):
    srv, _ = served
    kept = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=5)
    kept.request("GET", "/gallery/gallery.json")
    assert kept.getresponse().read()                      # a kept-alive connection …
    srv.shutdown()
    with pytest.raises((OSError, http.client.HTTPException)):
        kept.request("GET", "/gallery/gallery.json")      # … is closed by shutdown too
        kept.getresponse()
    with pytest.raises(OSError):
        c = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=2)
        c.request("GET", "/")
        c.getresponse()
    srv.shutdown()  # idempotent


def test_serve_prints_url_first(tmp_path, capsys):
    g = hierarchy_gallery(tmp_path / "g", branching=2, height=1, size=(8, 5))
    stop = threading.Event()
    stop.set()
    srv = serve(g, open_browser=False, stop=stop)
    first = capsys.readouterr().out.splitlines()[0]
    assert first == srv.url


def test_serve_validates_first(tmp_path, capsys):
    g = hierarchy_gallery(tmp_path / "g", branching=2, height=1, size=(8, 5))
    (g / "media" / "e0001.thumb.png").unlink()
    with pytest.raises(GalleryError, match=r"entries\[1\]\.media\.thumb"):
        serve(g, open_browser=False)
    assert capsys.readouterr().out == ""                  # no URL for a broken gallery


def test_serve_subprocess_prints_url_first_line(tmp_path):
    """A parent process can read the URL from the first line while the server runs.

    Each step waits for its event (a printed line, the process's exit) with a deadline of
    minutes, never reached when it works. Ctrl-C is sent only after the second line
    ("... press Ctrl-C to stop"), which serve() prints once it has the server running, and
    after a request was answered."""
    (tmp_path / "gallery.json").write_text('{"title": "x"}')
    code = ("import sys; from designgallery.viewer import serve; "
            "serve(sys.argv[1], open_browser=False, validate=False)")
    env = dict(os.environ, PYTHONPATH=str(STATIC.parents[2]))
    with running([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, env=env, text=True) as p:
        lines = Lines(p.stdout)
        url = lines.next("the URL")
        assert url.startswith("http://127.0.0.1:") and url.endswith("/")
        assert "press Ctrl-C to stop" in lines.next("the serving line")
        port = int(url.rsplit(":", 1)[1].rstrip("/"))
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=DEADLINE)
        c.request("GET", "/gallery/gallery.json")
        assert json.loads(c.getresponse().read()) == {"title": "x"}
        c.close()
        p.send_signal(signal.SIGINT)                     # Ctrl-C stops it cleanly
        assert p.wait(DEADLINE) == 0
