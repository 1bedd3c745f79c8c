"""Worker processes never inherit thread pools, and numba gets its TBB layer in a venv."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from importlib import metadata
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


def _python(script: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True,
                          timeout=600, env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"})


def _has_tbb_wheel() -> bool:
    try:
        return any(f.name == "libtbb.so.12" for f in metadata.distribution("tbb").files or [])
    except metadata.PackageNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux") or not _has_tbb_wheel(),
                    reason="the tbb wheel (a Linux x86-64 dependency) is not installed")
@pytest.mark.slow
def test_numba_uses_tbb_from_the_wheel_whatever_the_loader_path():
    """Inside a venv the loader does not look in <venv>/lib; importing designgallery must
    still give numba the TBB layer (a clean interpreter, no LD_LIBRARY_PATH)."""
    p = _python("""
        import designgallery
        from designgallery import _threads
        print(_threads.threading_layer())
    """)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split()[-1] == "tbb", p.stdout + p.stderr[-2000:]


@pytest.mark.slow
def test_processes_after_a_parallel_kernel_ran():
    """numba's parallel kernels, then a process pool (and an explicit fork request, which
    must fall back to spawning): workers agree with the in-process result, nothing dies."""
    p = _python("""
        import numpy as np
        import designgallery as dg
        from designgallery.evaluation import Evaluator
        s = dg.system("pendulum")
        X = s.space.sample(8, rng=0)
        Y = s.map(X)                      # runs prange kernels in this process
        for method in (None, "fork"):
            with Evaluator(s.map, executor="processes", workers=2, start_method=method) as ev:
                assert ev.start_method == "spawn", ev.start_method
                Y2 = ev(X)
            assert np.array_equal(Y, Y2, equal_nan=True), "workers disagree"
        print("ok")
    """)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stderr[-2000:]
    assert "Terminating" not in p.stderr, p.stderr[-2000:]
