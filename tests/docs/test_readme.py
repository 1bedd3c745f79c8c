"""The README opens with the two set-up commands, and .ci/run runs the second one verbatim."""
from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _bash_blocks(text):
    return re.findall(r"^```bash\n(.*?)^```", text, flags=re.S | re.M)


def test_readme_opens_with_the_two_commands():
    text = (REPO / "README.md").read_text()
    head = text.split("## ", 1)[0]
    blocks = _bash_blocks(head)
    assert len(blocks) == 2 and all(b.count("\n") == 1 for b in blocks), blocks
    demo, tests = (b.strip() for b in blocks)
    assert demo.startswith("python3 -m pip install -e") and "designgallery demo" in demo
    assert tests.startswith("python3 -m pip install -e") and tests.endswith("python3 -m pytest")


@pytest.mark.slow
def test_ci_runs_the_readme_test_command(tmp_path):
    """Run .ci/run with apt-get and bash stubbed, and see which command it runs."""
    text = (REPO / "README.md").read_text()
    want = _bash_blocks(text)[1].strip()
    stub = tmp_path / "bin"
    stub.mkdir()
    (stub / "apt-get").write_text("#!/bin/sh\necho apt-get \"$@\" >> \"$LOG\"\n")
    (stub / "sudo").write_text("#!/bin/sh\nexec \"$@\"\n")   # never the real apt-get
    log = tmp_path / "log"
    # a fake `bash -c CMD` that records CMD and the environment, and exits 5 (no tests)
    (stub / "bash").write_text(f"#!/bin/sh\nif [ \"$1\" = -c ]; then echo \"CMD $2\" >> \"$LOG\"; "
                               f"echo \"REQ $DESIGNGALLERY_REQUIRE_ALL\" >> \"$LOG\"; "
                               f"echo \"VENV $VIRTUAL_ENV\" >> \"$LOG\"; "
                               f"[ -f \"$VIRTUAL_ENV/bin/activate\" ] && echo ACTIVATE >> \"$LOG\"; "
                               f"exit ${{RC:-5}}; fi\n"
                               f"exec /bin/bash \"$@\"\n")
    # a fake designgallery that records the demos it is asked to build (and builds none)
    (stub / "designgallery").write_text("#!/bin/sh\necho \"DEMO $*\" >> \"$LOG\"\n")
    for f in stub.iterdir():
        f.chmod(0o755)
    env = dict(os.environ, PATH=f"{stub}:{os.environ['PATH']}", LOG=str(log))
    env.pop("SUDO", None)
    r = subprocess.run(["/bin/bash", str(REPO / ".ci" / "run")], capture_output=True, text=True, env=env,
                       timeout=120)
    lines = log.read_text().splitlines()
    assert "apt-get update" in lines and "apt-get install -y chromium" in lines
    assert f"CMD {want}" in lines and "REQ 1" in lines
    assert r.returncode == 1 and "collected no tests" in r.stderr   # exit 5 is not a pass
    venv = Path(next(x for x in lines if x.startswith("VENV "))[5:])
    assert "ACTIVATE" in lines and REPO not in venv.parents   # a fresh venv, outside the checkout
    assert not venv.parent.exists()   # and its temporary folder is gone when the run ends

    # the suite passes: then every demo of the README's table is built, and one that does not
    # leave a valid gallery fails the run
    log.unlink()
    r = subprocess.run(["/bin/bash", str(REPO / ".ci" / "run")], capture_output=True, text=True,
                       env=dict(env, RC="0"), timeout=120)
    table = set(re.findall(r"^\| `designgallery demo ([\w-]+)`", text, flags=re.M))
    demos = [x.split() for x in log.read_text().splitlines() if x.startswith("DEMO ")]
    asked = [x[2] for x in demos]
    assert len(table) >= 7 and sorted(asked) == sorted(table), (asked, table)
    assert all(x[1] == "demo" and "--no-serve" in x and "--serial" not in x for x in demos), demos
    assert r.returncode == 1 and "demos that failed" in r.stderr, r.stderr[-2000:]
