"""Build the paper-budget galleries (examples/paper/*.toml), time them, and plot their traces.

    python docs/paper_budgets.py build SYSTEM [--trials N] [--root /tmp/paper]
    python docs/paper_budgets.py report [SYSTEM ...] [--root /tmp/paper]

``build`` runs ``nice -n 5 designgallery run examples/paper/SYSTEM.toml --out ROOT/SYSTEM``
and writes ``ROOT/SYSTEM.timing.json``: wall time, CPU time (user + sys of the run and every
process it waited for, from ``getrusage(RUSAGE_CHILDREN)``) and the 1-minute load average
sampled every 15 s. ``--trials N`` builds a copy of the config with ``trials = N`` into
``ROOT/SYSTEM-tN`` (a budget cut to what fits the machine, or one past the paper's to find
the plateau; the example itself keeps the paper's); ``report SYSTEM-tN`` reports it, its
plot ``paper-SYSTEM-tN.png``. Reruns resume.

``report`` reads each built gallery's ``gallery.json`` trace (the paper's fig. 6: minimum and
mean nearest-neighbour distance of the set against evaluations), draws
docs/images/paper-SYSTEM.png (log x), and prints one Markdown table row per system.

For fig. 1 (``selection``, the lighting systems) the run's trace has only two points (the
first n valid candidates, the final choice), so ``report`` reruns fig. 1 on the first k of
the stored candidate outputs (``run.sqlite``; nothing is mapped again) for k from n up to
the whole candidate set in half-doublings: the curve says whether more candidate lights would still spread
the choice. The last point is checked against the built gallery's trace.

Plateau: the smallest traced evaluation count e such that from every traced e' in
[e, E/2] (E: the last count) doubling the budget raises min NN by less than ``--tol``
(1 %); "still rising" when no such e exists (the last doubling gained 1 % or more).
For ``packing`` the trace's last point comes after its final repack (step 4), a jump made
once at the end whatever the budget: the plateau and the last doubling are measured on the
points before it, and the repack's own gain is printed apart. Also printed: the first
traced count at which min NN reached 95 % of its final value (before the repack).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "examples" / "paper"
IMAGES = REPO / "docs" / "images"
ORDER = ["pendulum", "particles", "hopper", "lighting", "photo", "protein", "ct"]


def _load() -> float:
    return float(Path("/proc/loadavg").read_text().split()[0])


def build(system: str, root: Path, trials: int | None) -> dict:
    """Run one paper-budget config under ``nice -n 5``; return and save its timing."""
    config = CONFIGS / f"{system}.toml"
    text = config.read_text()
    if trials is not None:
        # a copy with trials replaced (the paper configs name no files, so it may live anywhere)
        text, k = re.subn(r"(?m)^trials\s*=\s*\d+", f"trials = {int(trials)}", text)
        if k != 1:
            sys.exit(f"{config} has no single 'trials = N' line to replace")
        fd, tmp = tempfile.mkstemp(suffix=".toml", prefix=f"paper-{system}-")
        os.write(fd, text.encode())
        os.close(fd)
        config = Path(tmp)
    name = system if trials is None else f"{system}-t{int(trials)}"
    out = root / name
    loads, stop = [_load()], threading.Event()

    def sample():
        while not stop.wait(15):
            loads.append(_load())

    threading.Thread(target=sample, daemon=True).start()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        rc = subprocess.call(["nice", "-n", "5", sys.executable, "-m", "designgallery", "run",
                              str(config), "--out", str(out), "--quiet"], cwd=REPO)
    finally:
        if trials is not None:
            config.unlink()
    wall = time.perf_counter() - t0
    stop.set()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    timing = {"system": system, "rc": rc, "wall_s": round(wall, 1), "cpu_s": round(cpu, 1),
              "trials": trials, "load_mean": round(float(np.mean(loads)), 2),
              "load_max": round(float(np.max(loads)), 2), "cores": os.cpu_count(),
              "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(time.time() - wall))}
    (root / f"{name}.timing.json").write_text(json.dumps(timing, indent=1) + "\n")
    print(json.dumps(timing))
    return timing


def plateau(evals, mins, tol: float = 0.01):
    """``(e, last_gain)``: the plateau's evaluation count (None: still rising) and the relative
    rise of min NN over the last doubling (E/2 → E). The trace is a step function."""
    e, m = np.asarray(evals, float), np.asarray(mins, float)
    ok = np.isfinite(m) & (m > 0)
    e, m = e[ok], m[ok]

    def at(x):
        return m[max(np.searchsorted(e, x, side="right") - 1, 0)]

    E = e[-1]
    last_gain = at(E) / at(E / 2) - 1
    starts = e[2 * e <= E]
    for s in starts:
        if all(at(2 * x) / at(x) < 1 + tol for x in starts[starts >= s]):
            return int(s), float(last_gain)
    return None, float(last_gain)


def selection_curve(folder: Path, config: Path):
    """Fig. 1 rerun on the first k stored candidates, k = n, 1.4 n, 2 n, ..., all: the trace
    a selection run cannot record. Uses the system's own metric, scaling and rejection."""
    from designgallery import disperse
    from designgallery.config import _search, load_config, resolve_system_class
    from designgallery.store import RunStore

    cfg = load_config(config)
    system = resolve_system_class(cfg.system, search=_search(cfg.path))(**cfg.system_options)
    store = RunStore(folder)
    try:
        _, X, Y, status = store.evaluations()
    finally:
        store.close()
    Y = np.where((status == 0)[:, None], Y, np.nan)
    rows = {x.tobytes(): y for x, y in zip(X, Y)}
    n = int(cfg.dispersion["n"])
    N = len(X)
    # half-doublings from n, and N / 2 so that the last doubling is measured exactly
    ks = sorted({*(int(n * 2 ** (j / 2)) for j in range(40) if n * 2 ** (j / 2) < N), N // 2, N})
    ev, mn, me = [], [], []
    for k in ks:
        try:
            r = disperse(system.space, lambda B: np.array([rows[b.tobytes()] for b in B]), n=n,
                         method="selection", candidates=X[:k], batch=int(cfg.dispersion.get("batch", 64)),
                         metric=system.metric, scale=system.scale, reject=getattr(system, "reject", None))
        except ValueError:
            continue  # fewer than n valid candidates among the first k
        ev.append(k)
        mn.append(r.trace["min_nn"][-1])
        me.append(r.trace["mean_nn"][-1])
    return {"evaluations": ev, "min_nn": mn, "mean_nn": me}


def draw(system: str, trace: dict, n: int, method: str, pe, xlabel: str, path: Path, repacked: bool) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    e = np.asarray(trace["evaluations"], float)
    fig, ax = plt.subplots(figsize=(6.4, 3.4), dpi=100)
    ax.plot(e, np.asarray(trace["min_nn"], float), "-", color="tab:blue", label="min NN")
    ax.plot(e, np.asarray(trace["mean_nn"], float), "-", color="tab:orange", label="mean NN")
    if len(e) <= 12:
        ax.plot(e, trace["min_nn"], "o", color="tab:blue", ms=4)
        ax.plot(e, trace["mean_nn"], "o", color="tab:orange", ms=4)
    if repacked:
        ax.plot(e[-1:], trace["min_nn"][-1:], "o", color="tab:blue", ms=5, label="after the repack")
    if pe is not None:
        ax.axvline(pe, color="grey", ls="--", lw=1, label=f"plateau: {pe:,}")
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("nearest-neighbour distance")
    ax.set_title(f"{system}: n = {n}, {method}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _duration(s: float) -> str:
    return f"{s:.0f} s" + (f" ({s / 60:.1f} min)" if s >= 600 else "")


def report(systems, root: Path, tol: float) -> None:
    print("| system | n | evaluations | method | wall | CPU | load (mean/max) | plateau (< 1 % per doubling) "
          "| min NN gain, last doubling | 95 % of final min NN at | repack gain | built (UTC) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in systems:
        folder = root / s
        if not (folder / "gallery.json").exists():
            print(f"| {s} | not built | | | | | | | | | | |")
            continue
        gal = json.loads((folder / "gallery.json").read_text())
        method = gal["provenance"]["config"]["dispersion"]["method"]
        trace = gal["trace"]
        xlabel = "evaluations (log)"
        if method == "selection":
            built = trace
            trace = selection_curve(folder, CONFIGS / f"{s.split('-t')[0]}.toml")
            # the whole candidate set must give the built gallery's selection
            assert np.isclose(trace["min_nn"][-1], built["min_nn"][-1]), (trace["min_nn"][-1], built["min_nn"][-1])
            xlabel = "candidate lights selected from (log)"
        repack = None
        if method == "packing" and len(trace["evaluations"]) > 2:
            # the last point is after the repack (packing step 4), taken once at the end:
            # the plateau is the evolution's (the points before it); the repack's gain apart
            repack = trace["min_nn"][-1] / trace["min_nn"][-2] - 1
            evo = {k: v[:-1] for k, v in trace.items()}
        else:
            evo = trace
        pe, gain = plateau(evo["evaluations"], evo["min_nn"], tol)
        m = np.asarray(evo["min_nn"], float)
        at95 = int(np.asarray(evo["evaluations"])[np.flatnonzero(m >= 0.95 * m[-1])[0]])
        draw(s, trace, len(gal["entries"]), method, pe, xlabel, IMAGES / f"paper-{s}.png", repack is not None)
        t = json.loads((root / f"{s}.timing.json").read_text()) if (root / f"{s}.timing.json").exists() else {}
        wall, cpu = (_duration(t["wall_s"]), _duration(t["cpu_s"])) if t else ("?", "?")
        tm = gal["provenance"].get("timings") or {}
        if "dispersion_s" in tm:
            wall += f": {tm['dispersion_s']:.0f} s dispersion, {tm['render_s']:.0f} s media"
        bad = gal["provenance"].get("evaluation", {}).get("n_invalid")
        load = f"{t['load_mean']:.1f} / {t['load_max']:.1f}" if t else "?"
        where = f"{pe:,}" if pe is not None else "still rising"
        print(f"| {s} | {len(gal['entries'])} | {int(trace['evaluations'][-1]):,}"
              f"{f' ({bad:,} invalid)' if bad else ''} | {method} | {wall} | {cpu} | "
              f"{load} | {where} | {gain:+.1%} | {at95:,} | {'' if repack is None else f'{repack:+.1%}'} | "
              f"{t.get('started', '?')[11:16]} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build")
    b.add_argument("system", choices=ORDER)
    b.add_argument("--trials", type=int)
    r = sub.add_parser("report")
    r.add_argument("systems", nargs="*", help=f"default: {' '.join(ORDER)}")
    r.add_argument("--tol", type=float, default=0.01)
    for q in (b, r):
        q.add_argument("--root", type=Path, default=Path("/tmp/paper"))
    a = p.parse_args(argv)
    a.root.mkdir(parents=True, exist_ok=True)
    if a.cmd == "build":
        return build(a.system, a.root, a.trials)["rc"]
    unknown = sorted({s for s in a.systems if s.split("-t")[0] not in ORDER})
    if unknown:
        p.error(f"no paper-budget system {unknown[0]!r}; choose from {', '.join(ORDER)}")
    report(a.systems or ORDER, a.root, a.tol)
    return 0


if __name__ == "__main__":
    sys.exit(main())
