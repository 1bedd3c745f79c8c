"""Light types and the candidate set L of Marks et al. (1997, §2.1–2.2).

A light *type* comes from a user-defined group and fixes the light's basic class (point,
spot, area), whether it casts shadows, its falloff law (none, linear, quadratic) and the
class parameters (a spot's beam angle and penumbra, an area light's size). A light is a
type plus a position on a light-hook surface plus, for directional classes (spot, area),
an aim point on a light-target surface.

The candidate set L is H positions distributed uniformly by area over the hook surfaces,
times the T types, each (position, type) pair aimed at its own random target point:
|L| = H × T (defaults 500 × 8 = 4,000).

Falloff laws, with ``r0`` the scene's reference distance: none → 1, linear → r0 / r,
quadratic → (r0 / r)²; so a light of intensity I gives irradiance ``I · falloff · cos θ`` on a
surface at distance r, and with ``r0 = 1`` the quadratic law is the textbook ``I cos θ / r²``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ._constants import FALLOFF, LIGHT_CLASS

__all__ = ["LightType", "default_types", "parse_types", "CLASSES", "FALLOFFS", "make_candidates"]

#: the names ``LightType.kind`` and ``LightType.falloff`` take: those the kernels have a code for
CLASSES = tuple(LIGHT_CLASS)
FALLOFFS = tuple(FALLOFF)


@dataclass(frozen=True)
class LightType:
    """One member of the light-type group.

    Parameters
    ----------
    name : str
    kind : "point" | "spot" | "area"
    shadows : bool
    falloff : "none" | "linear" | "quadratic"
    beam : float
        Spot: full cone angle, degrees (glTF ``outerConeAngle`` = beam / 2).
    penumbra : float
        Spot: width in degrees of the soft edge inside the cone (glTF
        ``innerConeAngle`` = beam / 2 − penumbra).
    size : float
        Area: side of the square emitter, scene units. The square faces its aim point.
    samples : int
        Area: emitter samples per pixel for thumbnails (a square number); full-size
        images use ``samples_full``.
    intensity : float
        Irradiance at the reference distance, head on.
    colour : (3,) linear RGB.
    """

    name: str
    kind: str = "point"
    shadows: bool = True
    falloff: str = "quadratic"
    beam: float = 45.0
    penumbra: float = 5.0
    size: float = 0.2
    samples: int = 4
    samples_full: int = 16
    intensity: float = 1.0
    colour: tuple = (1.0, 1.0, 1.0)

    def __post_init__(self):
        where = f"light type {self.name!r}"
        if self.kind not in CLASSES:
            raise ValueError(f"{where}: kind must be one of {CLASSES}, got {self.kind!r}")
        if self.falloff not in FALLOFFS:
            raise ValueError(f"{where}: falloff must be one of {FALLOFFS}, got {self.falloff!r}")
        if not 0 < self.beam < 180:
            raise ValueError(f"{where}: beam must be in (0, 180) degrees, got {self.beam}")
        if not 0 <= self.penumbra <= self.beam / 2:
            raise ValueError(f"{where}: penumbra must be in [0, beam/2], got {self.penumbra}")
        if self.size <= 0:
            raise ValueError(f"{where}: size must be > 0, got {self.size}")
        for key in ("samples", "samples_full"):
            s = int(getattr(self, key))
            if s < 1 or int(round(np.sqrt(s))) ** 2 != s:
                raise ValueError(f"{where}: {key} must be a square number (1, 4, 9, 16…), got {s}")
        if self.intensity <= 0:
            raise ValueError(f"{where}: intensity must be > 0, got {self.intensity}")
        object.__setattr__(self, "colour", tuple(float(c) for c in self.colour))
        if len(self.colour) != 3:
            raise ValueError(f"{where}: colour must be 3 numbers")

    @property
    def directional(self) -> bool:
        return self.kind != "point"

    @property
    def outer(self) -> float:
        """Half-angle of the cone, radians."""
        return np.radians(self.beam / 2)

    @property
    def inner(self) -> float:
        return np.radians(self.beam / 2 - self.penumbra)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["colour"] = list(self.colour)
        return d


def default_types(diagonal: float) -> list[LightType]:
    """The default group of T = 8 types, area sizes relative to the scene's diagonal."""
    s = float(diagonal)
    return [
        LightType("point", "point", True, "quadratic"),
        LightType("point-linear", "point", True, "linear", intensity=0.8),
        LightType("point-unshadowed", "point", False, "quadratic"),
        LightType("spot-narrow", "spot", True, "quadratic", beam=24.0, penumbra=3.0, intensity=2.0),
        LightType("spot-medium", "spot", True, "quadratic", beam=50.0, penumbra=8.0, intensity=1.5),
        LightType("spot-wide", "spot", True, "linear", beam=100.0, penumbra=25.0),
        LightType("area-small", "area", True, "quadratic", size=0.03 * s, intensity=1.2),
        LightType("area-large", "area", True, "quadratic", size=0.08 * s, intensity=1.2),
    ]


def parse_types(spec, diagonal: float) -> list[LightType]:
    """Light types from a config: ``None`` → the defaults; else a list of tables with the
    :class:`LightType` fields (``name`` and ``kind`` at least)."""
    if spec is None:
        return default_types(diagonal)
    if isinstance(spec, dict):
        spec = [dict(v, name=k) if "name" not in v else v for k, v in spec.items()]
    out, fields = [], set(LightType.__dataclass_fields__)
    for i, t in enumerate(spec):
        if isinstance(t, LightType):
            out.append(t)
            continue
        if not isinstance(t, dict):
            raise ValueError(f"types[{i}] must be a table of light-type fields, got {t!r}")
        unknown = set(t) - fields
        if unknown:
            raise ValueError(f"types[{i}]: unknown keys {sorted(unknown)}; known: {sorted(fields)}")
        t = dict(t)
        t.setdefault("name", f"type{i}")
        out.append(LightType(**t))
    names = [t.name for t in out]
    if len(set(names)) != len(names):
        raise ValueError(f"light type names must be unique, got {names}")
    if not out:
        raise ValueError("the light-type group is empty")
    return out


def make_candidates(scene, hook_mask, target_mask, n_positions: int, types, offset: float, seed,
                    target_scene=None):
    """The candidate set L: ``(H·T, 7)`` rows ``[px, py, pz, ax, ay, az, type]``.

    Rows are position-major (row = h·T + t), so the T types of one position are
    consecutive and a batch of whole multiples of T lets the renderer share shadow rays
    between the point and spot lights of a position. Positions are area-uniform on the
    hook surfaces, pushed ``offset`` along the face normal towards the scene's centre (a
    light *on* a surface would be shadowed by it); an area light is pushed a further 0.75 ×
    its size, so its square emitter, whichever way it faces, stays clear of a flat hook.
    Aim points are area-uniform on the target surfaces, one per row.
    """
    n_types = len(types)
    extra = np.array([0.75 * t.size if t.kind == "area" else 0.0 for t in types])
    rng = np.random.default_rng(seed)
    p, f = scene.sample_surface(hook_mask, n_positions, rng)
    n = scene.face_normals[f]
    centre = scene.bounds.mean(0)
    n = np.where((np.einsum("ij,ij->i", n, centre - p) < 0)[:, None], -n, n)
    a, _ = (target_scene or scene).sample_surface(target_mask, n_positions * n_types, rng)
    rows = np.empty((n_positions * n_types, 7))
    rows[:, 0:3] = (p[:, None, :] + (offset + extra)[None, :, None] * n[:, None, :]).reshape(-1, 3)
    rows[:, 3:6] = a
    rows[:, 6] = np.tile(np.arange(n_types), n_positions)
    return rows
