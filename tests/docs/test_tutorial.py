"""docs/tutorial.md: its Python blocks, run in order as one script, do what the text says."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
TUTORIAL = REPO / "docs" / "tutorial.md"


def tutorial_script(text: str) -> str:
    """The tutorial's ```python blocks, in order, joined into one script."""
    return "\n\n".join(re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M))


def test_the_blocks_form_one_script_with_a_short_system():
    script = tutorial_script(TUTORIAL.read_text())
    compile(script, "tutorial.py", "exec")
    system = script.split("class Supershape", 1)[1].split("\nif __name__", 1)[0]
    assert len(system.strip().splitlines()) <= 35                    # "about 30 lines"
    for image in re.findall(r"\]\((images/[^)]+)\)", TUTORIAL.read_text()):
        assert (TUTORIAL.parent / image).is_file(), image


@pytest.mark.slow
def test_the_tutorial_runs(tmp_path):
    (tmp_path / "supershapes.py").write_text(tutorial_script(TUTORIAL.read_text()))
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"))
    r = subprocess.run([sys.executable, "supershapes.py"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    from designgallery.gallery import read_gallery
    parent = read_gallery(tmp_path / "galleries" / "supershapes")
    child = read_gallery(tmp_path / "galleries" / "supershapes-e0025-r0.1")
    assert (len(parent), len(child), parent.title) == (48, 24, "Supershapes")
    assert child.provenance["parent"] == {"gallery": "../supershapes", "entry": "e0025", "radius": 0.1}
    exported = json.loads(r.stdout[r.stdout.index("{"):r.stdout.rindex("}") + 1])
    assert exported == {"system": "supershape", "input": child.entry("e0003")["input"]}
