"""The README opens with the two set-up commands, and .ci/run runs the second one verbatim."""
from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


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
                               f"echo \"REQ $DESIGNGALLERY_REQUIRE_ALL\" >> \"$LOG\"; exit 5; fi\n"
                               f"exec /bin/bash \"$@\"\n")
    for f in stub.iterdir():
        f.chmod(0o755)
    env = dict(os.environ, PATH=f"{stub}:{os.environ['PATH']}", LOG=str(log))
    env.pop("SUDO", None)
    r = subprocess.run(["/bin/bash", str(REPO / ".ci" / "run")], capture_output=True, text=True, env=env,
                       timeout=60)
    lines = log.read_text().splitlines()
    assert "apt-get update" in lines and "apt-get install -y chromium" in lines
    assert f"CMD {want}" in lines and "REQ 1" in lines
    assert r.returncode == 1 and "collected no tests" in r.stderr   # exit 5 is not a pass
