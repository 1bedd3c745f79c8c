"""Under DESIGNGALLERY_REQUIRE_ALL=1 every kind of skip fails the run; without it they skip."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path


HERE = Path(__file__).resolve().parent

MODULES = {
    "test_imports.py": """
        import pytest
        pytest.importorskip("no_such_module_for_designgallery")

        def test_never():
            pass
    """,
    "test_kinds.py": """
        import pytest

        def test_runs():
            assert True

        def test_body_skip():
            pytest.skip("not here")

        @pytest.mark.skipif(True, reason="never on this machine")
        def test_marker_skip():
            pass

        @pytest.fixture
        def missing():
            pytest.skip("the fixture's resource is absent")

        def test_fixture_skip(missing):
            pass

        @pytest.mark.xfail(reason="a known bug", strict=True)
        def test_expected_failure():
            assert False
    """,
}


def _run(tmp_path: Path, require: bool) -> subprocess.CompletedProcess:
    (tmp_path / "conftest.py").write_text(
        "from _require_all import pytest_make_collect_report, pytest_runtest_makereport  # noqa: F401\n")
    for name, body in MODULES.items():
        (tmp_path / name).write_text(textwrap.dedent(body))
    env = {k: v for k, v in os.environ.items() if k != "DESIGNGALLERY_REQUIRE_ALL"}
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    if require:
        env["DESIGNGALLERY_REQUIRE_ALL"] = "1"
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "-rA",
                           "--rootdir", str(tmp_path), "--continue-on-collection-errors", str(tmp_path)],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)


def _summary(out: str) -> str:
    return out.strip().splitlines()[-1]


def test_without_the_variable_skips_are_skips(tmp_path):
    p = _run(tmp_path, require=False)
    assert p.returncode == 0, p.stdout[-3000:]
    last = _summary(p.stdout)
    assert "1 passed" in last and "4 skipped" in last and "1 xfailed" in last, last
    assert " failed" not in last and "error" not in last, last


def test_with_the_variable_every_skip_fails(tmp_path):
    p = _run(tmp_path, require=True)
    assert p.returncode == 1, p.stdout[-3000:]
    last = _summary(p.stdout)
    # the module-level importorskip and the two set-up skips (marker, fixture) are errors,
    # the body's skip a failure
    assert "1 passed" in last and "1 failed" in last and "3 errors" in last and "1 xfailed" in last, last
    assert "skipped" not in last, last
    for reason in ("not here", "never on this machine", "the fixture's resource is absent",
                   "no_such_module_for_designgallery"):
        assert reason in p.stdout, reason
    assert p.stdout.count("DESIGNGALLERY_REQUIRE_ALL=1 makes every skip a failure") >= 4
