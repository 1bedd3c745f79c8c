"""Thumbnail stages (paper §4.3) and thumbnail sheets: the format, the renders, the build.

Truth comes from elsewhere than the code under test: stage pictures are compared with frames
the systems draw through their own frame functions at the stated instants, sheet tiles with
the per-entry PNG files, and the validator is fed hand-broken gallery.json files.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import designgallery as dg
from designgallery.gallery import Gallery, make_entries, read_gallery
from designgallery.media import write_png
from designgallery.viewer import STAGES, map_gallery

from _galleries import assert_spoiled_is_named
from toy_systems import Toy


def png(path) -> np.ndarray:
    return np.asarray(Image.open(path))


# -- the format -------------------------------------------------------------------------------
@pytest.fixture
def staged(tmp_path):
    return map_gallery(tmp_path / "g", n=7, frames=6, stages=True, grid=True)


def test_stages_round_trip_and_old_galleries_still_load(staged, tmp_path):
    g = read_gallery(staged)
    assert g.stages == list(STAGES)
    for e in g.entries:
        assert sorted(e["media"]["stages"]) == sorted(STAGES)
    plain = read_gallery(map_gallery(tmp_path / "old", n=5, atlas=False))   # no stages, no atlas
    assert plain.stages == [] and plain.atlas == {}
    assert "stages" not in plain.system and "stages" not in plain.entries[0]["media"]


BAD = [
    ("stages not a list", lambda d: d["system"].__setitem__("stages", "start"), "system.stages", "a list"),
    ("empty stages", lambda d: d["system"].__setitem__("stages", []), "system.stages", "is empty"),
    ("stage named thumb", lambda d: d["system"]["stages"].__setitem__(0, "thumb"), "system.stages[0]", "not 'thumb'"),
    ("odd stage name", lambda d: d["system"]["stages"].__setitem__(1, "mid way"), "system.stages[1]", "letters"),
    ("stage twice", lambda d: d["system"]["stages"].__setitem__(2, "start"), "system.stages[2]", "already"),
    ("entry lacks its stages", lambda d: d["entries"][2]["media"].pop("stages"), "entries[2].media.stages",
     "is missing"),
    ("a stage missing", lambda d: d["entries"][1]["media"]["stages"].pop("end"), "entries[1].media.stages",
     "no thumbnail for stage 'end'"),
    ("an extra stage", lambda d: d["entries"][0]["media"]["stages"].__setitem__("later", "media/p000.end.png"),
     "entries[0].media.stages", "'later', not in system.stages"),
    ("stage not a path", lambda d: d["entries"][0]["media"]["stages"].__setitem__("end", 3),
     "entries[0].media.stages.end", "path string"),
    ("stage file missing", lambda d: d["entries"][3]["media"]["stages"].__setitem__("start", "media/nope.png"),
     "entries[3].media.stages.start", "does not exist"),
    ("stage file outside", lambda d: d["entries"][3]["media"]["stages"].__setitem__("start", "../x.png"),
     "entries[3].media.stages.start", "leaves the gallery folder"),
    ("stages without system.stages", lambda d: d["system"].pop("stages"), "entries[0].media.stages",
     "needs system.stages"),
    ("atlas of no stage", lambda d: d["atlas"].__setitem__("later", d["atlas"]["thumb"]), "atlas.later",
     "'thumb' or a name"),
    ("atlas unknown entry", lambda d: d["atlas"]["start"]["entries"].__setitem__(0, "zz"), "atlas.start.entries[0]",
     "'zz' is not the id"),
    ("atlas entry twice", lambda d: d["atlas"]["thumb"]["entries"].__setitem__(1, "p000"), "atlas.thumb.entries",
     "twice"),
    ("atlas too small", lambda d: d["atlas"]["end"].__setitem__("height", 500), "atlas.end.path", "too small"),
    ("atlas no columns", lambda d: d["atlas"]["end"].pop("columns"), "atlas.end.columns", "is missing"),
]


@pytest.mark.parametrize("name,spoil,key,words", BAD, ids=[b[0] for b in BAD])
def test_bad_stages_and_atlas_are_named(staged, name, spoil, key, words):
    assert_spoiled_is_named(staged, spoil, key, words)


# -- the sheets -------------------------------------------------------------------------------
def test_sheet_tiles_are_the_entries_pictures(staged):
    g = read_gallery(staged)
    assert sorted(g.atlas) == sorted(["thumb", *STAGES])
    for name, rec in g.atlas.items():
        sheet = png(staged / rec["path"])
        w, h, cols = rec["width"], rec["height"], rec["columns"]
        for k, eid in enumerate(rec["entries"]):
            m = g.entry(eid)["media"]
            r, q = divmod(k, cols)
            want = png(staged / (m["thumb"] if name == "thumb" else m["stages"][name]))
            np.testing.assert_array_equal(sheet[r * h:(r + 1) * h, q * w:(q + 1) * w], want)


# -- the systems' stage pictures ----------------------------------------------------------------
def test_particle_stages_are_frames_at_start_middle_and_end(tmp_path):
    from designgallery.systems.particles import ParticleSystem
    system = ParticleSystem(duration=2.0, steps=48, size=(64, 48), fps=6, draft={"rate": 4000.0})
    X = system.space.sample(2, rng=3)
    recs = system.render(X, tmp_path / "media", ["a", "b"])
    assert list(system.stages) == ["start", "middle", "end"]
    steps = system.stage_steps()
    # T/8, T/2 and T of a 48-step run; the start falls on the nearest animation frame (every 4 steps)
    assert steps[1] == 24 and steps[2] == 48 and abs(steps[0] - 6) <= 2 and steps[0] % 4 == 0
    frames = system.frames(X, steps)                      # drawn afresh, every particle
    for i, rec in enumerate(recs):
        assert rec["stages"]["middle"] == rec["thumb"]   # the thumbnail is the middle stage
        pics = [png(tmp_path / rec["stages"][s]) for s in system.stages]
        for pic, want in zip(pics, frames[i]):
            np.testing.assert_array_equal(pic, want)
        assert not np.array_equal(pics[0], pics[2]) and not np.array_equal(pics[0], pics[1])
    json.dumps(recs)


def test_pendulum_start_stage_is_the_end_of_a_shorter_run(tmp_path):
    """The start stage (T/8) of a 4 s run must be what a 0.5 s run ends with: the thumbnail of
    the shorter run, whose last instant it is (same initial state, same integrator steps)."""
    from designgallery.systems.pendulum import PendulumSystem
    long = PendulumSystem(duration=4.0)
    X = long.space.sample(2, rng=5)
    recs = long.render(X, tmp_path / "long", ["a", "b"])
    short = PendulumSystem(duration=0.5)
    srec = short.render(X, tmp_path / "short", ["a", "b"])
    for r, s in zip(recs, srec):
        assert r["stages"]["end"] == r["thumb"]
        start = png(tmp_path / "long" / Path(r["stages"]["start"]).name)
        np.testing.assert_array_equal(start, png(tmp_path / "short" / Path(s["thumb"]).name))
        assert not np.array_equal(start, png(tmp_path / "long" / Path(r["thumb"]).name))


# -- the build ---------------------------------------------------------------------------------
class StagedToy(Toy):
    """Toy with three stage pictures of known colours (the stage's index in the red channel)."""
    stages = ("one", "two", "three")

    def render(self, X, folder, ids, progress=None):
        out = super().render(X, folder, ids, progress)
        for rec, eid in zip(out, ids):
            rec["stages"] = {}
            for k, s in enumerate(self.stages):
                write_png(Path(folder) / f"{eid}.{s}.png", np.full((8, 10, 3), 60 * k, np.uint8))
                rec["stages"][s] = f"media/{eid}.{s}.png"
        return out


def test_build_records_stages_sheets_and_the_grid(tmp_path):
    out = dg.build(StagedToy(), out=tmp_path / "g", executor="serial", progress=False,
                   arrangement={"kind": "map", "layout": "grid"})
    g = read_gallery(out)
    assert g.stages == ["one", "two", "three"]
    for e in g.entries:
        for k, s in enumerate(g.stages):
            assert png(out / e["media"]["stages"][s])[0, 0, 0] == 60 * k
    assert sorted(g.atlas) == ["one", "three", "thumb", "two"]
    arr = g.arrangement
    assert arr["layout"] == "grid" and len(arr["grid"]["cells"]) == len(g.entries)
    # a restart removes the sheets with everything else the run wrote
    dg.build(StagedToy(), out=out, executor="serial", progress=False, restart=True, n=6)
    assert sorted(p.name for p in (out / "media").glob("atlas-*")) == [
        "atlas-one.png", "atlas-three.png", "atlas-thumb.png", "atlas-two.png"]
    assert len(read_gallery(out).entries) == 6


def test_hierarchy_builds_write_no_sheets(tmp_path):
    out = dg.build(Toy(), out=tmp_path / "h", executor="serial", progress=False,
                   arrangement={"kind": "hierarchy", "branching": 3, "height": 3})
    g = read_gallery(out)
    assert g.atlas == {} and not list((out / "media").glob("atlas-*"))
    with pytest.raises(ValueError, match="layout 'grid' belongs to kind 'map'"):
        dg.build(Toy(), out=tmp_path / "h2", executor="serial", progress=False,
                 arrangement={"kind": "hierarchy", "layout": "grid"})
    assert not (tmp_path / "h2").exists()


def test_write_accepts_stages_from_a_system(tmp_path):
    system = StagedToy()
    X = system.space.sample(3, rng=0)
    recs = system.render(X, tmp_path / "media", ["a", "b", "c"])
    g = Gallery.write(tmp_path, title="t", system=system,
                      entries=make_entries(system.space, X, system.map(X), recs, ["a", "b", "c"]),
                      arrangement=dg.arrange(system.map(X), kind="map"))
    assert g.system["stages"] == ["one", "two", "three"]
    assert read_gallery(tmp_path).entry("b")["media"]["stages"]["two"] == "media/b.two.png"


def test_hopper_stages_are_frames_of_its_own_animation(tmp_path):
    pytest.importorskip("mujoco")
    from designgallery.media import read_animation_frames
    system = dg.system("hopper")
    X = system.space.sample(1, rng=0)
    rec = system.render(X, tmp_path / "media", ["h"])[0]
    anim = rec["animation"]
    frames = read_animation_frames(tmp_path / anim["path"], anim)[..., :3]
    F = anim["frames"]
    assert rec["stages"]["middle"] == rec["thumb"]
    np.testing.assert_array_equal(png(tmp_path / rec["stages"]["start"])[..., :3], frames[F // 8])
    np.testing.assert_array_equal(png(tmp_path / rec["stages"]["end"])[..., :3], frames[F - 1])
    assert not np.array_equal(frames[F // 8], frames[F - 1])
