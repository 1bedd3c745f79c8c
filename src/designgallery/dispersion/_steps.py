"""Compiled one-row steps for the per-trial loops (fig. 4 at batch 1): perturbing one input
vector exactly as :meth:`designgallery.Space.perturb` does, from random numbers drawn in
blocks, so that a trial costs a few microseconds outside the mapping instead of the
hundreds that per-dimension numpy calls cost on a single row.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ._neighbors import trial

__all__ = ["UnitCodec"]

REAL, LOG, INTEGER, CHOICE = 0, 1, 2, 3


@njit(cache=True)
def _to_unit(x, kind, lo, hi, allowed, k):
    if kind == REAL:
        return (x - lo) / (hi - lo)
    if kind == LOG:
        return (np.log(x) - np.log(lo)) / (np.log(hi) - np.log(lo))
    if kind == INTEGER:
        return (x - lo + 0.5) / (hi - lo + 1)
    pos = 0  # choice: position of x among the allowed options (searchsorted, left)
    while pos < k and allowed[pos] < x:
        pos += 1
    if pos > k - 1:
        pos = k - 1
    return (pos + 0.5) / k


@njit(cache=True)
def _from_unit(u, kind, lo, hi, allowed, k):
    if kind == REAL:
        return lo + u * (hi - lo)
    if kind == LOG:
        return np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo)))
    if kind == INTEGER:
        c = np.floor(u * (hi - lo + 1))
        return lo + min(max(c, 0.0), hi - lo)
    c = np.floor(u * k)
    i = int(min(max(c, 0.0), k - 1))
    return allowed[i]


@njit(cache=True)
def _reflect_scalar(u):
    """:func:`designgallery.space._reflect` for one number, inside compiled loops."""
    u = u % 2.0
    return 2.0 - u if u > 1.0 else u


@njit(cache=True)
def _clip(u):
    return min(max(u, 0.0), 1.0)


@njit(cache=True)
def perturb_row(x, s, noise, flip, pick, kinds, lo, hi, allowed, nallowed, out, clip=False):
    """``out`` ← ``x`` perturbed by relative step ``s`` with the given standard normals
    ``noise`` and uniforms ``flip``, ``pick`` (the draws :meth:`Space.perturb` makes)."""
    for i in range(x.shape[0]):
        kind = kinds[i]
        k = nallowed[i]
        u = _to_unit(x[i], kind, lo[i], hi[i], allowed[i], k)
        if kind == CHOICE:
            cur = int(np.floor(u * k))
            if k > 1 and flip[i] < min(s, 1.0):
                cur = (cur + 1 + int(np.floor(pick[i] * (k - 1)))) % k
            v = (cur + 0.5) / k
        else:
            v = _clip(u + s * noise[i]) if clip else _reflect_scalar(u + s * noise[i])
        out[i] = _from_unit(v, kind, lo[i], hi[i], allowed[i], k)


class UnitCodec:
    """A :class:`~designgallery.Space` as flat arrays for the compiled steps."""

    def __init__(self, space):
        dims = space.dimensions
        d = len(dims)
        self.kinds = np.array([{"real": LOG if getattr(dm, "log", False) else REAL, "integer": INTEGER,
                                "choice": CHOICE}[dm.kind] for dm in dims], np.int64)
        self.lo = np.array([float(dm.low) for dm in dims])
        self.hi = np.array([float(dm.high) for dm in dims])
        width = max([len(dm.allowed) for dm in dims if dm.kind == "choice"] or [1])
        self.allowed = np.zeros((d, width))
        self.nallowed = np.ones(d, np.int64)
        for i, dm in enumerate(dims):
            if dm.kind == "choice":
                self.allowed[i, :len(dm.allowed)] = dm.allowed
                self.nallowed[i] = len(dm.allowed)
        self.d = d


@njit(cache=True)
def transform_row(y, center, spread, weights, logs, floor, z):
    """``z`` ← the output row ``y`` as the metric measures it (the run's scaling, then the
    metric's weights; see :meth:`._run.DispersionRun.transform`). Returns False when ``y`` is not
    finite (an invalid output)."""
    for t in range(y.shape[0]):
        v = y[t]
        if not np.isfinite(v):
            return False
        if logs[t]:
            v = np.log(max(v, floor))
        z[t] = (v - center[t]) / spread[t] * weights[t]
    return True


@njit(cache=True)
def measured_trial(Z, D, nn, nn_idx, sums, y, j, kind, nearest, center, spread, weights, logs, floor, z):
    """:func:`transform_row` then fig. 4's rules (:func:`.neighbors.trial`) in one call:
    ``(action, slot)``, action -1 when ``y`` is invalid."""
    if not transform_row(y, center, spread, weights, logs, floor, z):
        return -1, -1
    return trial(Z, D, nn, nn_idx, sums, z, j, kind, nearest)


class RowTrials:
    """One-row trials for a :class:`._run.DispersionRun`: perturb a member, map the row,
    measure it, apply fig. 4's rules.

    Maps through the mapping itself when the run allows it
    (:meth:`._run.DispersionRun.direct`), else through the run's evaluator; either way every
    row is counted, in order, as :meth:`._run.DispersionRun.evaluate` counts it. :meth:`step`
    returns the perturbed input and the raw output in buffers the next call reuses: copy
    what you keep.
    """

    def __init__(self, space, run, d_out: int, clip: bool = False, nearest: bool = False):
        self.clip = bool(clip)
        self.nearest = bool(nearest)  # packing's third rule (:func:`.neighbors.trial`)
        codec = UnitCodec(space)
        self._args = (codec.kinds, codec.lo, codec.hi, codec.allowed, codec.nallowed)
        self.run = run
        self.u = np.empty(space.d)
        self.U = self.u[None]  # the one-row batch the mapping sees (refilled in place)
        self.z = np.empty(d_out)
        direct = run.direct()
        self._call, self._tf = direct if direct is not None else (None, None)
        self._shape = (1, d_out)
        self.pending = 0  # valid rows mapped directly, not yet counted by the run
        self.evaluations = run.n_evaluations  # counted + pending
        self._mark = run.next_mark()

    def step(self, S, x, s, noise, flip, pick, j):
        """Perturb ``x``, map it and apply fig. 4's rules to the set ``S`` with parent ``j``:
        ``(action, slot, u, y)`` (action 0 none, 1 worst replaced, 2 parent replaced, 3 the
        child's nearest member replaced (with ``nearest``), -1 invalid output); the measured
        output is left in ``self.z``."""
        perturb_row(x, s, noise, flip, pick, *self._args, self.u, self.clip)
        call = self._call
        if call is not None:
            try:
                V = call(self.U)
                if type(V) is not np.ndarray or V.dtype != np.float64:
                    V = np.asarray(V, float)
            except Exception:  # the evaluator's way below isolates and reports it
                V = None
            if V is not None and V.shape == self._shape:
                a, slot = measured_trial(S.Z, S.D, S.nn, S.nn_idx, S.sums, V[0], j, S.kind, self.nearest, *self._tf,
                                         self.z)
                self.evaluations += 1
                if a >= 0:
                    self.pending += 1
                else:
                    self.flush()
                    self.run.count_direct(0, [self.U.copy()])
                return a, slot, self.u, V[0]
        self.flush()
        V, ok = self.run.evaluate_batch(self.U)
        self.evaluations = self.run.n_evaluations
        if not ok[0]:
            return -1, -1, self.u, V[0]
        self.z[:] = self.run.transform(V)[0]
        a, slot = trial(S.Z, S.D, S.nn, S.nn_idx, S.sums, self.z, j, S.kind, self.nearest)
        return a, slot, self.u, V[0]

    def flush(self) -> None:
        """Count the rows mapped directly so far (before anything reads the run's counts)."""
        if self.pending:
            self.run.count_direct(self.pending)
            self.pending = 0

    def record(self, S) -> None:
        """The run's trace, when a mark was passed."""
        if self.evaluations >= self._mark:
            self.flush()
            self.run.record(S)
            self._mark = self.run.next_mark()

