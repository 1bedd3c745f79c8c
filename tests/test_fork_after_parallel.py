"""Worker processes forked after a numba parallel kernel ran still work (TBB threading layer)."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.mark.slow
def test_processes_fork_after_a_parallel_kernel_ran():
    script = textwrap.dedent("""
        import numpy as np
        import designgallery as dg
        from designgallery.evaluation import Evaluator
        s = dg.system("pendulum")
        X = s.space.sample(8, rng=0)
        Y = s.map(X)                      # runs prange kernels in this process
        with Evaluator(s.map, executor="processes", workers=2, start_method="fork") as ev:
            Y2 = ev(X)
        assert np.array_equal(Y, Y2, equal_nan=True), "forked workers disagree"
        print("ok")
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                       env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"})
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stderr[-2000:]
