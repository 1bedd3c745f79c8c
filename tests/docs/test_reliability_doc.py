"""docs/reliability.md is the page the bad-input and fault suites' tables make (tests/reliability_doc.py)."""
from reliability_doc import PAGE, render


def test_the_reliability_page_is_written_from_the_suites_tables():
    assert PAGE.read_text() == render(), "docs/reliability.md is out of date: run `python tests/reliability_doc.py`"
