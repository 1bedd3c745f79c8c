"""Input vectors: the bounded, named parameter space a Design Gallery explores.

A :class:`Space` is an ordered list of dimensions. Input vectors are always handled as
float arrays of shape ``(batch, d)`` in *native units* (a rod length in metres, a
``Choice`` as the integer index of its option), so that mappings, dispersion and the
run store all see plain numbers.

Every dimension also has a *unit* coordinate in ``[0, 1]``: linear for ``Real`` and
``Integer``, logarithmic for ``Real(..., log=True)``. Sampling is uniform in unit
coordinates, so log dimensions are sampled uniformly in log space, as Marks et al.
(1997, §5) recommend for quantities with a large range.

Perturbation (the ``perturb`` of the paper's fig. 4) adds Gaussian noise of a given
relative scale in unit coordinates and by default **reflects** at the bounds, so that points
near a bound are not piled up on it; ``edges="clip"`` sets them to the bound instead, which
is what the dispersion methods ask for (spread-out sets have members on the bounds). A
``Choice`` dimension switches to a random other option with probability equal to the scale.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

__all__ = ["Real", "Integer", "Choice", "Space"]


def _reflect(u: np.ndarray) -> np.ndarray:
    """Fold any real numbers back into [0, 1] by mirror reflection at the bounds."""
    u = np.mod(u, 2.0)
    return np.where(u > 1.0, 2.0 - u, u)


@dataclass(frozen=True)
class Real:
    """A real-valued dimension on ``[low, high]``; ``log=True`` makes it uniform in log space."""

    name: str
    low: float
    high: float
    log: bool = False
    kind: str = field(default="real", init=False)

    def __post_init__(self):
        _check_name(self.name)
        if not (np.isfinite(self.low) and np.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"dimension {self.name!r}: need finite low < high, got {self.low}, {self.high}")
        if self.log and self.low <= 0:
            raise ValueError(f"dimension {self.name!r}: a log dimension needs low > 0, got {self.low}")

    def to_unit(self, x):
        if self.log:
            return (np.log(x) - np.log(self.low)) / (np.log(self.high) - np.log(self.low))
        return (x - self.low) / (self.high - self.low)

    def from_unit(self, u):
        if self.log:
            return np.exp(np.log(self.low) + u * (np.log(self.high) - np.log(self.low)))
        return self.low + u * (self.high - self.low)

    def as_dict(self) -> dict:
        return {"name": self.name, "kind": "real", "low": float(self.low), "high": float(self.high), "log": self.log}


@dataclass(frozen=True)
class Integer:
    """An integer dimension on ``[low, high]`` (both inclusive)."""

    name: str
    low: int
    high: int
    kind: str = field(default="integer", init=False)

    def __post_init__(self):
        _check_name(self.name)
        if int(self.low) != self.low or int(self.high) != self.high or self.low >= self.high:
            raise ValueError(f"dimension {self.name!r}: need integers low < high, got {self.low}, {self.high}")

    def to_unit(self, x):
        # Each integer owns an equal-width cell of the unit interval.
        return (np.asarray(x, float) - self.low + 0.5) / (self.high - self.low + 1)

    def from_unit(self, u):
        k = np.floor(np.asarray(u, float) * (self.high - self.low + 1))
        return self.low + np.clip(k, 0, self.high - self.low)

    def as_dict(self) -> dict:
        return {"name": self.name, "kind": "integer", "low": int(self.low), "high": int(self.high)}


@dataclass(frozen=True)
class Choice:
    """A categorical dimension; its native value is the index into ``options``.

    ``allowed`` restricts which options may be drawn (a neighbourhood fixes a choice this
    way) while native values stay indices into the full ``options``, so an input vector
    means the same thing in the restricted space as in the original one.
    """

    name: str
    options: tuple
    allowed: tuple | None = None
    kind: str = field(default="choice", init=False)

    def __post_init__(self):
        _check_name(self.name)
        object.__setattr__(self, "options", tuple(self.options))
        if len(self.options) < 1:
            raise ValueError(f"dimension {self.name!r}: a Choice needs at least one option")
        allowed = tuple(range(len(self.options))) if self.allowed is None else \
            tuple(sorted({int(a) for a in self.allowed}))
        if not allowed or allowed[0] < 0 or allowed[-1] >= len(self.options):
            raise ValueError(f"dimension {self.name!r}: allowed option indices {self.allowed} "
                             f"must lie in 0..{len(self.options) - 1}")
        object.__setattr__(self, "allowed", allowed)

    @property
    def low(self):
        return self.allowed[0]

    @property
    def high(self):
        return self.allowed[-1]

    def to_unit(self, x):
        pos = np.searchsorted(np.array(self.allowed), np.asarray(x, float))
        pos = np.clip(pos, 0, len(self.allowed) - 1)
        return (pos + 0.5) / len(self.allowed)

    def from_unit(self, u):
        k = np.clip(np.floor(np.asarray(u, float) * len(self.allowed)), 0, len(self.allowed) - 1)
        return np.array(self.allowed, float)[k.astype(int)]

    def as_dict(self) -> dict:
        rec = {"name": self.name, "kind": "choice", "options": [_jsonable(o) for o in self.options]}
        if self.allowed != tuple(range(len(self.options))):
            rec["allowed"] = list(self.allowed)
        return rec


def _jsonable(o):
    return o if isinstance(o, (str, int, float, bool)) or o is None else str(o)


def _check_name(name):
    if not isinstance(name, str) or not name:
        raise ValueError(f"a dimension needs a non-empty string name, got {name!r}")


Dimension = Real | Integer | Choice


class Space:
    """An ordered set of named dimensions.

    Parameters
    ----------
    dimensions : sequence of Real, Integer or Choice
        Names must be unique.

    Examples
    --------
    >>> space = Space([Real("r1", 0.5, 2.0), Real("m1", 0.1, 5.0, log=True), Choice("type", ["point", "spot"])])
    >>> X = space.sample(4, rng=0)          # (4, 3) in native units
    >>> space.to_dicts(X)[0]["type"]        # doctest: +SKIP
    'spot'
    """

    def __init__(self, dimensions: Sequence[Dimension]):
        self.dimensions = tuple(dimensions)
        if not self.dimensions:
            raise ValueError("a Space needs at least one dimension")
        names = [d.name for d in self.dimensions]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate dimension names: {', '.join(dup)}")
        self._discrete = np.array([d.kind != "real" for d in self.dimensions])
        self._choice = np.array([d.kind == "choice" for d in self.dimensions])

    # -- basic facts ----------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        return [d.name for d in self.dimensions]

    @property
    def d(self) -> int:
        return len(self.dimensions)

    def __len__(self):
        return len(self.dimensions)

    def __getitem__(self, name: str) -> Dimension:
        for dim in self.dimensions:
            if dim.name == name:
                return dim
        raise KeyError(f"no dimension {name!r}; the space has {', '.join(self.names)}")

    def __repr__(self):
        return f"Space([{', '.join(repr(d) for d in self.dimensions)}])"

    def __eq__(self, other):
        return isinstance(other, Space) and self.as_dicts() == other.as_dicts()

    @property
    def low(self) -> np.ndarray:
        return np.array([float(d.low) for d in self.dimensions])

    @property
    def high(self) -> np.ndarray:
        return np.array([float(d.high) for d in self.dimensions])

    # -- unit cube ------------------------------------------------------------------
    def to_unit(self, X) -> np.ndarray:
        """Native units ``(b, d)`` → unit-cube coordinates ``(b, d)``."""
        X = self._as_batch(X)
        return np.column_stack([dim.to_unit(X[:, i]) for i, dim in enumerate(self.dimensions)])

    def from_unit(self, U) -> np.ndarray:
        """Unit-cube coordinates ``(b, d)`` → native units; integers and choices are snapped."""
        U = self._as_batch(U)
        return np.column_stack([dim.from_unit(U[:, i]) for i, dim in enumerate(self.dimensions)]).astype(float)

    # -- sampling and perturbation -----------------------------------------------------
    def sample(self, n: int, rng=None) -> np.ndarray:
        """``n`` input vectors drawn uniformly (log dimensions uniformly in log space)."""
        rng = np.random.default_rng(rng)
        return self.from_unit(rng.random((int(n), self.d)))

    def perturb(self, X, scale, rng=None, *, edges: str = "reflect") -> np.ndarray:
        """Perturb each row of ``X`` with Gaussian noise of relative size ``scale``.

        Parameters
        ----------
        X : array (b, d) or (d,)
            Input vectors in native units.
        scale : float or array (b,) or (b, d)
            Standard deviation in unit-cube coordinates (1.0 = the whole range). Log
            dimensions are thus perturbed in log space. Out-of-range values are
            reflected back inside; a ``Choice`` switches to another option with
            probability ``min(scale, 1)``.
        edges : {"reflect", "clip"}
            What happens to a value pushed past a bound: mirrored back inside (the default),
            or set to the bound (which puts a share of the perturbations exactly on the
            bounds, where spread-out sets tend to have members).
        """
        if edges not in ("reflect", "clip"):
            raise ValueError(f"edges must be 'reflect' or 'clip', got {edges!r}")
        rng = np.random.default_rng(rng)
        X = self._as_batch(X)
        b = X.shape[0]
        s = np.broadcast_to(np.asarray(scale, float).reshape(-1, 1) if np.ndim(scale) == 1
                            else np.asarray(scale, float), (b, self.d))
        U = self.to_unit(X)
        noise = rng.standard_normal((b, self.d))
        flip = rng.random((b, self.d))
        pick = rng.random((b, self.d))
        V = _reflect(U + s * noise) if edges == "reflect" else np.clip(U + s * noise, 0.0, 1.0)
        if self._choice.any():
            for i in np.flatnonzero(self._choice):
                k = len(self.dimensions[i].allowed)
                cur = np.floor(U[:, i] * k).astype(int)      # position among allowed options
                if k > 1:
                    other = (cur + 1 + np.floor(pick[:, i] * (k - 1)).astype(int)) % k
                    new = np.where(flip[:, i] < np.minimum(s[:, i], 1.0), other, cur)
                else:
                    new = cur
                V[:, i] = (new + 0.5) / k
        return self.from_unit(V)

    def clip(self, X) -> np.ndarray:
        """Clip native values into the bounds (and snap discrete dimensions)."""
        X = self._as_batch(X)
        return self.from_unit(np.clip(self.to_unit(X), 0.0, 1.0 - 1e-12))

    def contains(self, X) -> np.ndarray:
        """Boolean ``(b,)``: which rows lie inside the bounds (integers/choices integral)."""
        X = self._as_batch(X)
        inside = np.all((X >= self.low - 1e-12) & (X <= self.high + 1e-12), axis=1)
        if self._discrete.any():
            Xd = X[:, self._discrete]
            inside &= np.all(np.abs(Xd - np.round(Xd)) < 1e-9, axis=1)
        return inside & np.all(np.isfinite(X), axis=1)

    def neighbourhood(self, center, fraction: float) -> "Space":
        """The space restricted to ``±fraction`` of each dimension's range around ``center``.

        This is the paper's "random sample over neighbourhood" (§4.2, §4.3): a gallery of
        variations on a hand-made first draft. Ranges are taken in unit coordinates (so a
        log dimension gets a multiplicative neighbourhood) and cut at the original bounds.
        ``Choice`` dimensions are kept whole when ``fraction >= 0.5``, else fixed at the
        centre's option (still indexed into the original options).
        """
        center = self._as_batch(center)[0]
        if not 0 < fraction:
            raise ValueError(f"neighbourhood fraction must be > 0, got {fraction}")
        u = self.to_unit(center[None])[0]
        dims = []
        for i, dim in enumerate(self.dimensions):
            lo_u, hi_u = max(0.0, u[i] - fraction), min(1.0, u[i] + fraction)
            if dim.kind == "real":
                # clamped: exp(log(low) + 1·(log(high) - log(low))) may round above high
                lo = min(max(float(dim.from_unit(lo_u)), dim.low), dim.high)
                hi = min(max(float(dim.from_unit(hi_u)), dim.low), dim.high)
                if hi <= lo:  # degenerate at a bound: keep a sliver
                    hi = np.nextafter(lo, np.inf)
                dims.append(Real(dim.name, lo, hi, log=dim.log))
            elif dim.kind == "integer":
                lo, hi = int(dim.from_unit(lo_u)), int(dim.from_unit(min(hi_u, 1 - 1e-12)))
                dims.append(Integer(dim.name, lo, hi) if hi > lo else
                            Integer(dim.name, lo, lo + 1) if lo < dim.high else Integer(dim.name, lo - 1, lo))
            else:
                dims.append(dim if fraction >= 0.5 else Choice(dim.name, dim.options, allowed=(int(center[i]),)))
        return Space(dims)

    # -- conversions ----------------------------------------------------------------
    def to_dicts(self, X) -> list[dict[str, Any]]:
        """Rows as ``{name: value}``, choices by option, integers as ``int``."""
        X = self._as_batch(X)
        out = []
        for row in X:
            rec = {}
            for v, dim in zip(row, self.dimensions):
                if dim.kind == "choice":
                    rec[dim.name] = _jsonable(dim.options[int(v)])
                elif dim.kind == "integer":
                    rec[dim.name] = int(v)
                else:
                    rec[dim.name] = float(v)
            out.append(rec)
        return out

    def from_dicts(self, records: Sequence[dict]) -> np.ndarray:
        """Inverse of :meth:`to_dicts`; a missing or unknown name is an error."""
        rows = []
        for r in records:
            missing = [n for n in self.names if n not in r]
            if missing:
                raise KeyError(f"input vector lacks {', '.join(missing)}")
            row = []
            for dim in self.dimensions:
                v = r[dim.name]
                if dim.kind == "choice":
                    opts = [_jsonable(o) for o in dim.options]
                    if v not in opts:
                        raise ValueError(f"{dim.name}: {v!r} is not one of {opts}")
                    v = opts.index(v)
                row.append(float(v))
            rows.append(row)
        return np.array(rows, float).reshape(len(rows), self.d)

    def as_dicts(self) -> list[dict]:
        return [dim.as_dict() for dim in self.dimensions]

    @classmethod
    def from_dict_list(cls, dims: Sequence[dict]) -> "Space":
        """Rebuild a space from :meth:`as_dicts` output (as stored in a gallery or a config)."""
        out = []
        for i, rec in enumerate(dims):
            kind = rec.get("kind", "real")
            try:
                if kind == "real":
                    out.append(Real(rec["name"], float(rec["low"]), float(rec["high"]), log=bool(rec.get("log", False))))
                elif kind == "integer":
                    out.append(Integer(rec["name"], int(rec["low"]), int(rec["high"])))
                elif kind == "choice":
                    out.append(Choice(rec["name"], rec["options"], allowed=rec.get("allowed")))
                else:
                    raise ValueError(f"unknown kind {kind!r} (expected real, integer or choice)")
            except KeyError as e:
                raise ValueError(f"dimension {i}: missing key {e.args[0]!r}") from None
        return cls(out)

    def _as_batch(self, X) -> np.ndarray:
        X = np.asarray(X, float)
        if X.ndim == 1:
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != self.d:
            raise ValueError(f"expected input vectors of shape (batch, {self.d}), got {X.shape}")
        return X
