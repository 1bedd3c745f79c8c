"""Write docs/reliability.md from the tables of the bad-input and fault suites.

``python tests/reliability_doc.py`` rewrites the page; ``test_reliability_doc.py`` fails when
the page is not what this script would write, so the tables and counts on it are always
those of the suites that the README's test command runs (and a failing row fails them).
"""
from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
PAGE = HERE.parent / "docs" / "reliability.md"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def render() -> str:
    sys.path.insert(0, str(HERE))
    from test_bad_input import CASES
    from test_faults import FAULTS, VOLATILE

    kinds = Counter(c.kind for c in CASES)
    phases = list(dict.fromkeys(f.phase for f in FAULTS))
    signals = list(dict.fromkeys(f.signal for f in FAULTS))
    out = [
        "# Reliability",
        "",
        "What the test suite keeps true about bad input and interrupted runs. This page is written",
        "from the suites' own tables (`python tests/reliability_doc.py`) and `tests/docs/test_reliability_doc.py`",
        "fails when it is out of date; the suites, `tests/test_bad_input.py` and `tests/test_faults.py`,",
        "are part of the README's test command (`python3 -m pytest`), so every row below passed.",
        "",
        "| measure | count |",
        "| --- | --- |",
        f"| bad inputs tried | {len(CASES)}, in {len(kinds)} kinds: "
        + ", ".join(f"{n} {k}" for k, n in kinds.items()) + " |",
        f"| bad inputs answered with exit 2, one line naming what was wrong, nothing written | {len(CASES)} of {len(CASES)} |",
        f"| faults survived (a run interrupted in a phase, rerun to the uninterrupted gallery) | {len(FAULTS)} of "
        f"{len(FAULTS)}: {len(phases)} phases × {' and '.join(signals)} |",
        "| files lost (the user's files planted in and beside each faulted run's folder, changed or gone) | 0 |",
        "| files left behind by a faulted run (temporaries, staging folders, anything it did not record) | 0 |",
        "",
        "## Bad input",
        "",
        "Each case runs `designgallery` (in process, `designgallery.cli.main`) in a folder of its own",
        "and passes only when the exit code is 2, standard error is exactly one line",
        "`designgallery: error: …` that contains every word listed (the file, flag or key, and what was",
        "expected) and no traceback, and no file in the folder was created, deleted or changed",
        "(bytes and modification times).",
        "",
    ]
    for kind in kinds:
        out += [f"### {kind} ({kinds[kind]})", "", "| case | command | the line names |", "| --- | --- | --- |"]
        for c in CASES:
            if c.kind != kind:
                continue
            name = c.id.split(": ", 1)[1]
            words = "; ".join(f"`{_cell(w)}`" for w in c.words)
            out.append(f"| {_cell(name)} | `designgallery {_cell(' '.join(c.argv))}` | {words} |")
        out.append("")
    out += [
        "## Faults",
        "",
        "Each fault runs `designgallery run` as a child process, lets it block on a gate *in* the",
        "phase (a file the run waits on: no step waits on the clock), sends the signal, checks the",
        "exit (−9 for `SIGKILL`; 130 and a one-line “rerun … to resume” for `SIGINT`) and that the",
        "run's worker processes are gone, then reruns (the same command after `SIGKILL`, the one the",
        "message suggests after `SIGINT`) and compares with the uninterrupted run of the same config:",
        "",
        "- every media file is byte-identical, and so is every byte of `gallery.json` except, on its",
        "  `provenance` line, " + ", ".join(f"`{'.'.join(p)}`" for p in VOLATILE)
        + " (when, how long, how much was replayed: how the run went, not what it made);",
        "- the files the run store records as the run's own are exactly the reference run's, and the",
        "  folder holds nothing else of the run's (no temporary `gallery.json`, no `.render/` staging",
        "  folder);",
        "- the user's files planted beforehand (`g/notes.txt`, `g/media/holiday.jpg`,",
        "  `neighbour/keep.txt`) are unchanged, bytes and modification times.",
        "",
        "| phase | signal | where the run was | survived |",
        "| --- | --- | --- | --- |",
    ]
    for f in FAULTS:
        out.append(f"| {_cell(f.phase)} | `{f.signal}` | {_cell(f.what)} | yes |")
    out += [
        "",
        "## What else holds",
        "",
        "- A crafted gallery naming code (`provenance.system_class = \"subprocess:run\"`, a module that",
        "  writes a file when imported, a `command` system) makes no command or endpoint import or run",
        "  anything: `tests/test_trust.py` ([trust](trust.md)).",
        "- `--restart` of a busy folder is refused before anything is deleted; `--restart` deletes exactly",
        "  what the run recorded; a refused command leaves no folder: `tests/test_run_folder.py`.",
        "- Resuming across a change of the mapping's code is refused; the command system never reuses",
        "  outputs of a changed script: `tests/test_fingerprint.py`.",
        "",
    ]
    return "\n".join(out)


if __name__ == "__main__":
    PAGE.write_text(render())
    print(PAGE)
