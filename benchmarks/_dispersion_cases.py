"""The mappings the dispersion benchmarks disperse: five of the product's systems and two
synthetic cases built to be hard in different ways.

Each builder returns a :class:`Case`: the input space, a batch mapping, the metric and the
output scaling the system itself declares, so a benchmark measures spread exactly as a
gallery build would.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

import designgallery as dg


@dataclass
class Case:
    name: str
    space: dg.Space
    map: Callable
    metric: object
    scale: dict | None
    label: str


def _system_case(name, label, *, case=None, **options):
    def build():
        s = dg.system(name, **options)
        return Case(case or name, s.space, s.map, s.metric, s.scale, f"{label} ({s.space.d} → {len(s.output_names)})")
    return build


class InvalidIslands:
    """A smooth 8 → 6 mapping valid on five balls of the input cube only (22 % of it): NaN
    elsewhere, so a method must find the islands and stay on them.

    Outputs are bounded nonlinear features of the input; the balls are fixed by the seed.
    """

    def __init__(self, seed: int = 7, d: int = 8, balls: int = 5, radius: float = 0.62):
        rng = np.random.default_rng(seed)
        self.centres = rng.uniform(0.2, 0.8, size=(balls, d))
        self.radius = radius
        self.W = rng.normal(size=(d, 6)) * 2.0
        self.space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(d)])

    def __call__(self, X):
        X = np.asarray(X, float)
        Y = np.tanh(X @ self.W - self.W.sum(axis=0) / 2) + 0.3 * np.sin(4 * X[:, :6])
        dist = np.min(np.linalg.norm(X[:, None, :] - self.centres[None], axis=2), axis=1)
        Y[dist > self.radius] = np.nan
        return Y


class ThinHelix:
    """A 10 → 12 mapping whose reachable outputs are a thin tube around a long helix.

    The position along the helix is ``t = x0³`` (uniform samples crowd one end), the other
    nine inputs move the output only 1 % of the helix radius off the curve, and the 3-D
    helix is embedded in 12-D by a fixed rotation. The best spread puts the entries evenly
    along the curve.
    """

    def __init__(self, seed: int = 11, d: int = 10, turns: float = 3.0):
        rng = np.random.default_rng(seed)
        self.R = np.linalg.qr(rng.normal(size=(12, 12)))[0][:, :3 + (d - 1)]  # 12 × (3 + d-1)
        self.turns = turns
        self.space = dg.Space([dg.Real(f"x{i}", 0.0, 1.0) for i in range(d)])

    def __call__(self, X):
        X = np.asarray(X, float)
        t = X[:, 0] ** 3
        a = 2 * np.pi * self.turns * t
        curve = np.column_stack([np.cos(a), np.sin(a), 2.0 * t])
        off = 0.01 * (X[:, 1:] - 0.5)
        return np.column_stack([curve, off]) @ self.R.T


def _synthetic(name, cls, label):
    def build():
        m = cls()
        return Case(name, m.space, m, "euclidean", None, label)
    return build


#: Cases run only when named (``--cases lighting-linear``): the lighting system before its
#: eq. 1 vector was clipped at white, kept to compare with the measurements made on it.
EXTRA = {
    "lighting-linear": _system_case("lighting", "lighting thumbnails, eq. 1 vector of the linear image, L1",
                                    case="lighting-linear", clip_white=False),
}

CASES = {
    "pendulum": _system_case("pendulum", "double pendulum, motion statistics"),
    "blobs": _system_case("blobs", "blobs, eq. 1 image vector, L1"),
    "lighting": _system_case("lighting", "lighting thumbnails as shown (clipped at white), eq. 1 vector, L1"),
    "protein": _system_case("protein", "protein, 8-pixel YUV vector"),
    "particles": _system_case("particles", "particle beam, motion statistics"),
    "islands": _synthetic("islands", InvalidIslands, "synthetic: 78 % of the inputs invalid (8 → 6)"),
    "helix": _synthetic("helix", ThinHelix, "synthetic: a thin curved tube (10 → 12)"),
}
