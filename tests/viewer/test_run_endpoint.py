"""The viewer's run endpoint over plain HTTP: who may start a refine run, and what it makes."""
from __future__ import annotations

import http.client
import json
import time

import numpy as np
import pytest

import designgallery as dg
from designgallery.gallery import read_gallery
from designgallery.viewer import start_server

FAST = {"executor": "serial", "trials": 16}


@pytest.fixture(scope="module")
def blobs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "blobs"
    return dg.build(dg.system("blobs"), out=out, n=8, trials=16, executor="serial", progress=False)


@pytest.fixture
def served(blobs):
    srv = start_server(blobs, allow_runs=True, run_options=FAST)
    yield srv
    srv.runs.wait(60)
    srv.shutdown()


def _req(srv, method, path, body=None, headers=None, *, origin=True, token=True):
    h = {"Content-Type": "application/json"}
    if origin:
        h["Origin"] = srv.origin if origin is True else origin
    if token and (token is not True or srv.token):
        h["X-DG-Token"] = srv.token if token is True else token
    h.update(headers or {})
    data = json.dumps(body).encode() if body is not None else None
    c = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=30)
    c.request(method, path, body=data, headers=h)
    r = c.getresponse()
    out = r.read()
    c.close()
    return r.status, out


def _started(srv):
    return bool(srv.runs._runs)  # noqa: SLF001 - has any run been recorded?


GOOD = {"entry": "e0003", "radius": 0.2, "n": 6}


def test_url_carries_the_token(served):
    assert served.url == f"http://127.0.0.1:{served.port}/?token={served.token}"
    assert len(served.token) >= 32
    other = start_server(served.folder, allow_runs=True)
    assert other.token != served.token                    # made per launch
    other.shutdown()


@pytest.mark.parametrize("case, kw", [
    ("no token", {"token": False}),
    ("wrong token", {"token": "x" * 32}),
    ("foreign origin", {"origin": "http://evil.example"}),
    ("other local port", {"origin": "http://127.0.0.1:1"}),
    ("null origin", {"origin": "null"}),
    ("no origin", {"origin": False}),
    ("cross-site fetch", {"headers": {"Sec-Fetch-Site": "cross-site"}}),
    ("same-site fetch", {"headers": {"Sec-Fetch-Site": "same-site"}}),
])
def test_refused(served, case, kw):
    status, body = _req(served, "POST", "/api/refine", GOOD, **kw)
    assert status == 403, (case, body)
    assert not _started(served), case
    assert not (served.folder.parent / f"{served.folder.name}-e0003-r0.2").exists()


def test_foreign_host_refused(served):
    status, _ = _req(served, "POST", "/api/refine", GOOD, headers={"Host": "evil.example"})
    assert status == 403 and not _started(served)


def test_runs_off_is_read_only(blobs):
    srv = start_server(blobs)
    try:
        assert srv.token is None and "token" not in srv.url
        for tok in (False, "anything"):
            status, _ = _req(srv, "POST", "/api/refine", GOOD, token=tok)
            assert status == 405
        assert _req(srv, "GET", "/api/refine")[0] == 404
        status, body = _req(srv, "GET", "/api/info")
        info = json.loads(body)
        assert status == 200 and info["runs"] is False and info["folder"] == str(blobs.resolve())
    finally:
        srv.shutdown()


def test_get_on_the_endpoint(served):
    status, _ = _req(served, "GET", "/api/refine")
    assert status == 405
    assert _req(served, "GET", "/api/runs/nope")[0] == 404
    assert _req(served, "GET", "/api/runs/nope", token=False)[0] == 403


@pytest.mark.parametrize("body, status", [
    ({"entry": "e9999", "radius": 0.2, "n": 6}, 400),          # not an entry of the gallery
    ({"entry": "../x", "radius": 0.2, "n": 6}, 400),
    ({"entry": "e0003", "radius": 0, "n": 6}, 400),
    ({"entry": "e0003", "radius": 2, "n": 6}, 400),
    ({"entry": "e0003", "radius": 0.2, "n": 10**6}, 400),
    ({"entry": "e0003", "radius": 0.2, "n": 6, "out": "/tmp/x"}, 400),   # no paths from the page
    (["e0003"], 400),
])
def test_bad_bodies(served, body, status):
    got, text = _req(served, "POST", "/api/refine", body)
    assert got == status, text
    assert "error" in json.loads(text) and not _started(served)


def test_wrong_content_type(served):
    assert _req(served, "POST", "/api/refine", GOOD, headers={"Content-Type": "text/plain"})[0] == 415
    assert not _started(served)


def _wait(srv, rid, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        status, body = _req(srv, "GET", f"/api/runs/{rid}", origin=False)
        assert status == 200, body
        run = json.loads(body)
        if run["state"] != "running":
            return run
        time.sleep(0.1)
    raise AssertionError("the run did not finish")


def test_accepted_run_writes_and_serves_the_refined_gallery(served, blobs):
    status, body = _req(served, "POST", "/api/refine", GOOD)
    assert status == 202, body
    rid = json.loads(body)["id"]
    run = _wait(served, rid)
    assert run["state"] == "done", run
    assert run["total"] and run["done"] == run["total"]
    child = blobs.parent / run["gallery"]
    assert child.parent == blobs.parent and child.name.startswith("blobs-e0003-r0.2")
    g = read_gallery(child)
    assert len(g) == 6
    assert g.provenance["parent"] == {"gallery": "../blobs", "entry": "e0003", "radius": 0.2}
    # the entries lie within ±0.2 of the entry's unit coordinates
    space = dg.system("blobs").space
    parent = read_gallery(blobs)
    c = space.to_unit(space.from_dicts([parent.entry("e0003")["input"]]))[0]
    U = space.to_unit(space.from_dicts([e["input"] for e in g.entries]))
    assert np.abs(U - c).max() <= 0.2 + 1e-9
    # the server now serves it, viewer and files, under /g/<name>/
    assert run["url"] == f"/g/{run['gallery']}/"
    s, page = _req(served, "GET", run["url"])
    assert s == 200 and b"<!doctype html>" in page.lower()
    s, doc = _req(served, "GET", run["url"] + "gallery/gallery.json")
    assert s == 200 and json.loads(doc)["provenance"]["parent"]["entry"] == "e0003"
    s, info = _req(served, "GET", run["url"] + "api/info")
    assert json.loads(info)["folder"] == str(child.resolve())
    assert json.loads(info)["parent"] == "/"                              # provenance.parent, as a URL
    assert json.loads(_req(served, "GET", "/api/info")[1])["parent"] is None
    s, _ = _req(served, "GET", run["url"] + "gallery/../../blobs/gallery.json")
    assert s in (403, 404)
    assert _req(served, "GET", "/g/blobs/gallery/gallery.json")[0] == 404   # only run results
    # a second run with the same settings gets a fresh folder beside the first
    status, body = _req(served, "POST", "/api/refine", GOOD)
    assert status == 202
    second = _wait(served, json.loads(body)["id"])
    assert second["state"] == "done" and second["gallery"] == run["gallery"] + "-2"
    assert len(read_gallery(blobs.parent / second["gallery"])) == 6


def test_one_run_at_a_time_and_errors_reported(served, monkeypatch):
    import threading

    import designgallery.refine
    release = threading.Event()
    calls = []

    def fake_refine(parent, entry, **kw):               # holds the run until released, then fails
        calls.append((parent, entry, kw["radius"], kw["n"]))
        release.wait(30)
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(designgallery.refine, "refine", fake_refine)
    status, body = _req(served, "POST", "/api/refine", GOOD)
    assert status == 202
    rid = json.loads(body)["id"]
    status, body = _req(served, "POST", "/api/refine", {**GOOD, "entry": "e0001"})
    assert status == 409 and "in progress" in json.loads(body)["error"]
    release.set()
    run = _wait(served, rid)
    assert run["state"] == "error" and run["error"] == "RuntimeError: boom"
    assert calls == [(served.folder, "e0003", 0.2, 6)]
    # the server goes on: the next request is accepted again
    status, _ = _req(served, "POST", "/api/refine", GOOD)
    assert status == 202


def test_serve_prints_the_token_url_first(blobs, capsys):
    import threading

    from designgallery.viewer import serve
    stop = threading.Event()
    stop.set()
    srv = serve(blobs, open_browser=False, stop=stop, allow_runs=True)
    first = capsys.readouterr().out.splitlines()[0]
    assert first == srv.url and first.endswith(f"/?token={srv.token}")


def test_cli_serve_has_the_flag():
    from designgallery.cli import parser
    assert parser().parse_args(["serve", "g", "--allow-runs"]).allow_runs is True
    assert parser().parse_args(["serve", "g"]).allow_runs is False


def test_runs_need_a_loopback_host(blobs):
    with pytest.raises(ValueError, match="loopback"):
        start_server(blobs, host="0.0.0.0", allow_runs=True)
