"""The volume demos end to end, small: config → system → evolution → media → MDS map on the
full-size images → a gallery folder that validates. (The CLI's `designgallery demo` runs the
same configs at full size.)"""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import procrustes
from scipy.spatial.distance import pdist, squareform

import designgallery as dg

DEMOS = Path(__file__).resolve().parents[3] / "src" / "designgallery" / "demos"


@pytest.mark.parametrize("name", ["protein", "ct"])
def test_demo_config_builds_a_gallery(name, tmp_path):
    from designgallery.gallery import Gallery, read_gallery
    cfg = tomllib.loads((DEMOS / f"{name}.toml").read_text())
    opts = {k: v for k, v in cfg["system"].items() if k != "name"}
    assert opts["data"].startswith("synthetic:")  # runs without ../shared
    opts.update(width=40, height=40, thumb_size=20)  # small for the test
    s = dg.system(cfg["system"]["name"], **opts)
    d = cfg["dispersion"]
    assert d["method"] == "packing" and d["n"] == 256 and cfg["arrangement"] == {"kind": "map", "on": "media"}
    res = dg.disperse(s.space, s.map, n=12, method=d["method"], trials=300, batch=d["batch"], seed=d["seed"])
    # every transfer function maps to an image: fig. 4 then makes the 12 initial draws and the
    # 300 trials, nothing more, and the trace ends at that count
    assert res.n_invalid == 0 and res.n_evaluations == 12 + 300
    assert res.trace["evaluations"][-1] == 12 + 300
    # the trace's last point is the returned set's nearest-neighbour distances, recomputed
    # here by brute force on the outputs (Euclidean, unscaled: disperse's defaults)
    nn = squareform(pdist(res.outputs)) + np.diag(np.full(12, np.inf))
    assert res.trace["min_nn"][-1] == pytest.approx(nn.min(axis=1).min(), rel=1e-9)
    assert res.trace["mean_nn"][-1] == pytest.approx(nn.min(axis=1).mean(), rel=1e-9)
    ids = [f"e{i:04d}" for i in range(12)]
    recs = s.render(res.inputs, tmp_path / "media", ids)
    feats = s.arrangement_features(tmp_path / "media", res.inputs)
    amap = dg.arrange(feats, kind="map")
    entries = [{"id": i, "input": x, "output": y, "media": r} for i, x, y, r in zip(ids, res.inputs, res.outputs, recs)]
    Gallery.write(tmp_path, title=cfg["title"], system=s, entries=entries, arrangement=amap.to_json(ids, on="media"),
                  trace=res.trace)
    g = read_gallery(tmp_path)
    assert len(g.entries) == 12
    # the stored map is classical scaling of the image features (§3.3): equal, up to rotation,
    # reflection and one scale factor, to the first two principal components of the centred
    # features, computed here by SVD (classical scaling of Euclidean points is PCA, Gower 1966)
    assert g.arrangement["kind"] == "map" and g.arrangement["on"] == "media"
    stored = np.array([g.arrangement["coords"][i] for i in ids])
    F = feats - feats.mean(axis=0)
    U, S, _ = np.linalg.svd(F, full_matrices=False)
    assert S[1] > S[2] * (1 + 1e-6)  # the plane of the first two components is well defined
    _, _, disparity = procrustes(U[:, :2] * S[:2], stored)
    assert disparity < 1e-9  # stored coordinates are rounded to 1e-6
