"""The top-level package: every public name and subpackage is reachable from a bare
``import designgallery``, in a fresh interpreter (where nothing else has imported them)."""
from __future__ import annotations

import subprocess
import sys

import designgallery as dg


def test_every_public_name_and_subpackage_resolves_after_a_bare_import():
    code = ("import designgallery as dg, types\n"
            "missing = [n for n in dg.__all__ if getattr(dg, n, None) is None]\n"
            "mods = [n for n in dg._SUBMODULES if not isinstance(getattr(dg, n), types.ModuleType)]\n"
            "print(missing, mods, dg.dispersion.DEFAULT_METHOD in dg.dispersion.METHODS)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["[]", "[]", "True"]


def test_an_unknown_name_is_an_attribute_error():
    try:
        dg.no_such_thing
    except AttributeError as e:
        assert "no_such_thing" in str(e)
    else:
        raise AssertionError("dg.no_such_thing resolved")
