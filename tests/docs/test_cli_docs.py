"""docs/cli.md documents exactly the options each command's parser accepts, and links resolve."""
import argparse
import re
from pathlib import Path


DOCS = Path(__file__).resolve().parents[2] / "docs"


def _sections(text):
    """{command: text of its '## `designgallery CMD`' section}."""
    parts = re.split(r"^## `designgallery (\w+)`\n", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


def _options(parser):
    return {s for a in parser._actions for s in a.option_strings if s.startswith("--")} - {"--help"}


def _parsers():
    from designgallery import cli
    from designgallery.export import add_export_parser
    from designgallery.refine import add_refine_parser
    p = cli.parser()
    subs = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction)).choices
    out = dict(subs)
    for name, add in (("refine", add_refine_parser), ("export", add_export_parser)):
        if name not in out:               # not wired into cli.py yet: the helper's own parser
            out[name] = add(argparse.ArgumentParser().add_subparsers())
    return out


def test_every_option_is_documented_and_every_documented_option_exists():
    text = (DOCS / "cli.md").read_text()
    sections = _sections(text)
    parsers = _parsers()
    assert set(sections) == set(parsers)
    for cmd, parser in parsers.items():
        documented = set(re.findall(r"`(--[a-z][a-z-]*)", sections[cmd]))
        accepted = _options(parser) - {"--debug"}
        assert documented == accepted, (cmd, sorted(documented ^ accepted))
    assert "`--debug`" in text.split("## ", 1)[0]


def test_docs_index_links_every_page_and_links_resolve():
    index = (DOCS / "index.md").read_text()
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")} - {"index.md"}
    linked = set(re.findall(r"\]\(([^)#]+\.md)\)", index))
    assert pages <= linked, sorted(pages - linked)
    for page in DOCS.rglob("*.md"):
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", page.read_text()):
            assert (page.parent / target).exists(), f"{page.name}: broken link {target}"
