"""The viewer's refine command and, with allow_runs, its run button, in real Chromium."""
from __future__ import annotations

import shlex

import pytest

import designgallery as dg
from designgallery.cli import parser
from designgallery.gallery import read_gallery

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def blobs(tmp_path_factory):
    out = tmp_path_factory.mktemp("run browser") / "blobs"      # a space: the command quotes it
    return dg.build(dg.system("blobs"), out=out, n=8, trials=16, executor="serial", progress=False)


def _open(page, url):
    page.goto(url)
    page.wait_for_selector("body[data-ready]", timeout=30000)
    assert page.evaluate("document.body.dataset.ready") == "1", page.js_errors


def _popup(page, eid):
    page.evaluate("(id) => dg.view.show(id)", eid)
    page.click("#dg-info")
    page.wait_for_selector(f"#dg-popup[data-entry='{eid}'] .dg-refine-cmd")
    return page.text_content(".dg-refine-cmd")


def test_refine_command_is_shown_and_parses(page, serve_gallery, blobs):
    _open(page, serve_gallery(blobs))
    cmd = _popup(page, "e0005")
    assert cmd == f"designgallery refine {shlex.quote(str(blobs.resolve()))} e0005 --radius 0.2 --n 64"
    argv = shlex.split(cmd)
    a = parser().parse_args(argv[1:])                  # what the shell would hand the CLI
    assert (a.command, a.gallery, a.entry, a.radius, a.n) == ("refine", str(blobs.resolve()), "e0005", 0.2, 64)
    page.fill(".dg-n", "12")
    assert page.text_content(".dg-refine-cmd").endswith("--radius 0.2 --n 12")
    assert page.locator(".dg-refine-run").count() == 0  # runs not allowed: the command only
    assert not page.js_errors


def test_run_button_opens_the_refined_gallery(page, serve_gallery, blobs):
    url = serve_gallery(blobs, allow_runs=True, run_options={"executor": "serial", "trials": 16})
    assert "?token=" in url
    _open(page, url)
    _popup(page, "e0002")
    page.fill(".dg-n", "6")
    with page.expect_navigation(url="**/g/**", timeout=120000):
        page.click(".dg-refine-run")
    page.wait_for_selector("body[data-ready]", timeout=30000)
    assert page.evaluate("document.body.dataset.ready") == "1", page.js_errors
    name = page.evaluate("decodeURIComponent(location.pathname.split('/')[2])")
    child = read_gallery(blobs.parent / name)
    assert child.provenance["parent"]["entry"] == "e0002"
    assert page.evaluate("dg.gallery.entries.map(e => e.id)") == [e["id"] for e in child.entries]
    assert len(child.entries) == 6
    assert "around e0002" in page.text_content("#dg-title")
    # the refined gallery's own pop-up names its own folder and can run again (token kept)
    cmd = _popup(page, child.entries[0]["id"])
    assert shlex.split(cmd)[2] == str((blobs.parent / name).resolve())
    assert page.locator(".dg-refine-run").count() == 1
    page.keyboard.press("Escape")
    # and links back to its parent, token kept
    with page.expect_navigation():
        page.click("#dg-parent")
    page.wait_for_selector("body[data-ready]", timeout=30000)
    assert page.evaluate("location.pathname + location.search") == "/" + url.split("/", 3)[3]
    assert page.evaluate("dg.gallery.entries.length") == 8
    assert not page.js_errors
