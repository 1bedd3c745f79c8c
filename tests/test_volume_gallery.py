"""The volume demos end to end, small: config → system → evolution → media → MDS map on the
full-size images → a gallery folder that validates. (The CLI's `designgallery demo` runs the
same configs at full size.)"""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

import designgallery as dg

DEMOS = Path(__file__).resolve().parents[1] / "src" / "designgallery" / "demos"


@pytest.mark.parametrize("name", ["protein", "ct"])
def test_demo_config_builds_a_gallery(name, tmp_path):
    from designgallery.gallery import Gallery, read_gallery
    cfg = tomllib.loads((DEMOS / f"{name}.toml").read_text())
    opts = {k: v for k, v in cfg["system"].items() if k != "name"}
    assert opts["data"].startswith("synthetic:")  # runs without ../shared
    opts.update(width=40, height=40, thumb_size=20)  # small for the test
    s = dg.system(cfg["system"]["name"], **opts)
    d = cfg["dispersion"]
    assert d["method"] == "evolution" and d["n"] == 256 and cfg["arrangement"] == {"kind": "map", "on": "media"}
    res = dg.disperse(s.space, s.map, n=12, method=d["method"], trials=300, batch=d["batch"], seed=d["seed"])
    assert res.trace["min_nn"][-1] >= res.trace["min_nn"][0]
    ids = [f"e{i:04d}" for i in range(12)]
    recs = s.render(res.inputs, tmp_path / "media", ids)
    feats = s.arrangement_features(tmp_path / "media", res.inputs)
    amap = dg.arrange(feats, kind="map")
    entries = [{"id": i, "input": x, "output": y, "media": r} for i, x, y, r in zip(ids, res.inputs, res.outputs, recs)]
    Gallery.write(tmp_path, title=cfg["title"], system=s, entries=entries, arrangement=amap.to_json(ids, on="media"),
                  trace=res.trace)
    g = read_gallery(tmp_path)
    assert len(g.entries) == 12
    # the map is computed from the images: entries with near-identical images sit close together
    D = np.linalg.norm(feats[:, None] - feats[None], axis=2)
    C = np.asarray(amap.coords)
    i, j = np.unravel_index(np.argmin(D + np.eye(12) * 1e9), D.shape)
    assert np.linalg.norm(C[i] - C[j]) <= np.median(np.linalg.norm(C[:, None] - C[None], axis=2))
