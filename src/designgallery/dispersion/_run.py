"""What every dispersion method shares: evaluation with failure accounting, the output
transform (scaling + metric weights), progress, and the convergence trace."""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..metrics import Metric, OutputScaling

__all__ = ["DispersionResult", "DispersionRun"]


@dataclass
class DispersionResult:
    """The outcome of :func:`designgallery.disperse`.

    Attributes
    ----------
    inputs : array (n, d_in)
        The chosen input vectors, native units.
    outputs : array (n, d_out)
        Their output vectors exactly as the mapping returned them.
    scaled_outputs : array (n, d_out)
        The outputs after the fitted :class:`~designgallery.OutputScaling` (equal to
        ``outputs`` when ``scale`` is None): what the metric measured.
    trace : dict of lists
        ``"evaluations"``, ``"min_nn"``, ``"mean_nn"``: minimum and mean nearest-neighbour
        distance of the current set against mapping evaluations so far (the paper's fig. 6).
    n_evaluations, n_invalid, n_rejected : int
        Mapping evaluations made (every row sent to the mapping, valid or not), those that
        were invalid (NaN/inf row or the mapping raised), and valid ones refused by ``reject``.
    first_error : str or None
        The first failure's message.
    scaling : OutputScaling or None
    metric : Metric
    method : str
    seed : int
    info : dict
        Method-specific facts (accept counts, final step size, …), JSON-able.
    """

    inputs: np.ndarray
    outputs: np.ndarray
    scaled_outputs: np.ndarray
    trace: dict
    n_evaluations: int
    n_invalid: int
    n_rejected: int
    first_error: str | None
    scaling: OutputScaling | None
    metric: Metric
    method: str
    seed: int
    info: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.inputs)

    def nearest_neighbor_distances(self) -> np.ndarray:
        """``(n,)`` distance from each chosen output to its nearest other one (brute force)."""
        D = self.metric.pairwise(self.scaled_outputs)
        np.fill_diagonal(D, np.inf)
        return D.min(axis=1)

    @property
    def min_nn(self) -> float:
        return float(self.nearest_neighbor_distances().min())

    @property
    def mean_nn(self) -> float:
        return float(self.nearest_neighbor_distances().mean())

    def summary(self) -> dict:
        """A JSON-able summary (for provenance)."""
        return {"method": self.method, "n": self.n, "seed": self.seed, "n_evaluations": self.n_evaluations,
                "n_invalid": self.n_invalid, "n_rejected": self.n_rejected, "first_error": self.first_error,
                "metric": self.metric.to_dict(),
                "scaling": None if self.scaling is None else self.scaling.to_dict(),
                "min_nn": self.min_nn, "mean_nn": self.mean_nn, "info": self.info}

    def __repr__(self):
        return (f"<DispersionResult {self.method}: n={self.n}, {self.n_evaluations} evaluations "
                f"({self.n_invalid} invalid), min NN {self.min_nn:.4g}, mean NN {self.mean_nn:.4g}>")


class DispersionRun:
    """Evaluation bookkeeping for one dispersion run, on an :class:`~designgallery.Evaluator`.

    ``evaluate(X)`` returns ``(Y, ok)``: raw outputs and a mask of rows that are valid and
    not rejected; ``submit(X)`` then ``collect(ticket)`` do the same for batches kept in
    flight, counted (``n_evaluations``, the trace, progress) when collected, in order. The
    evaluator owns the mapping's failures (it isolates the failing rows and makes them NaN,
    never raising for them); here a NaN row is counted as invalid, each row once. A batch
    that failed entirely before any output was seen has NaN rows of width 1, so
    :meth:`map_chunks` and :meth:`first_valid` widen such batches to the output width.
    """

    def __init__(self, evaluator, *, total: int, metric: Metric, scaling: OutputScaling | None,
                 reject: Callable | None, progress, trace_points: int = 256):
        self.ev = evaluator
        self.total = int(total)
        self.metric = metric
        self.scaling = scaling
        self.reject = reject
        self.n_evaluations = 0
        self.n_submitted = 0
        self.n_invalid = 0
        self.n_rejected = 0
        self.first_error: str | None = None
        self.trace = {"evaluations": [], "min_nn": [], "mean_nn": []}
        self._marks = self._trace_marks(trace_points)
        self._next_mark = 0
        self._bar = None
        self._cb = None
        if progress is True:
            from tqdm.auto import tqdm
            self._bar = tqdm(total=self.total, file=sys.stderr, unit="eval", desc="dispersion",
                             dynamic_ncols=True, smoothing=0.05)
        elif callable(progress):
            self._cb = progress

    # -- trace ----------------------------------------------------------------------
    def _trace_marks(self, k: int) -> np.ndarray:
        """Evaluation counts at which to record: ~k/2 linear and ~k/2 geometric points."""
        t = max(self.total, 2)
        return np.unique(np.concatenate([np.linspace(1, t, k // 2), np.geomspace(1, t, k // 2)]).round())

    def record(self, members, force: bool = False, at: int | None = None) -> None:
        """Append the current set's min/mean NN if a trace mark was passed (or ``force``),
        at ``at`` evaluations (default: the evaluations made so far)."""
        e = self.n_evaluations if at is None else int(at)
        if not force and (self._next_mark >= len(self._marks) or e < self._marks[self._next_mark]):
            return
        while self._next_mark < len(self._marks) and self._marks[self._next_mark] <= e:
            self._next_mark += 1
        tr = self.trace
        if tr["evaluations"] and tr["evaluations"][-1] == e:
            tr["min_nn"][-1], tr["mean_nn"][-1] = members.min_nn(), members.mean_nn()
            return
        tr["evaluations"].append(int(e))
        tr["min_nn"].append(members.min_nn())
        tr["mean_nn"].append(members.mean_nn())

    # -- outputs --------------------------------------------------------------------
    def fit_scaling(self, Y: np.ndarray) -> None:
        if self.scaling is not None and not self.scaling.fitted:
            self.scaling.fit(Y)

    def scaled(self, Y: np.ndarray) -> np.ndarray:
        return Y if self.scaling is None else self.scaling.transform(Y)

    def transform(self, Y: np.ndarray) -> np.ndarray:
        """Raw outputs → the vectors the numba kernels measure (scaled, weight-premultiplied)."""
        return np.ascontiguousarray(self.metric.premultiply(self.scaled(Y)))

    # -- evaluation -------------------------------------------------------------------
    def submit(self, X: np.ndarray):
        """Start mapping ``X`` (a batch known before the earlier ones are back); returns the
        ticket :meth:`collect` takes. Batches are counted when collected, in order."""
        X = np.atleast_2d(np.asarray(X, float))
        self.n_submitted += len(X)
        return X, self.ev.submit(X)

    def collect(self, ticket) -> tuple[np.ndarray, np.ndarray]:
        """``(Y, ok)`` of a submitted batch (as :meth:`evaluate`)."""
        X, t = ticket
        return self._finish(X, np.asarray(self.ev.collect(t), float))

    def map_chunks(self, L: np.ndarray, chunk: int, inflight: int | None = None) -> list:
        """``[(Y, ok)]`` of ``L`` mapped ``chunk`` rows at a time, ``inflight`` rows (at least
        one chunk) in flight; the same batches, in the same order, as one by one. Every
        ``Y`` has the output width (see the class docstring)."""
        from collections import deque
        from ._evolution import in_flight_batches
        depth = in_flight_batches(inflight, chunk)
        out, pending = [], deque()
        for s in range(0, len(L), chunk):
            pending.append(self.submit(L[s:s + chunk]))
            if len(pending) >= depth:
                out.append(self.collect(pending.popleft()))
        out.extend(self.collect(t) for t in pending)
        width = max((Y.shape[1] for Y, _ in out), default=0)
        return [(Y if Y.shape[1] == width else np.full((len(Y), width), np.nan), ok) for Y, ok in out]

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.evaluate_batch(np.atleast_2d(np.asarray(X, float)))

    def direct(self):
        """``(mapping, transform arrays)`` when one-row trials may call the mapping directly
        (a serial evaluator with no store, timeout or batch pending, its output width known,
        no ``reject``), else None. The caller then counts each row with :meth:`count_direct`."""
        call = getattr(self.ev, "direct_mapping", lambda: None)()
        if call is None or self.reject is not None:
            return None
        d = self.ev.d_out
        sc = self.scaling
        center = np.zeros(d) if sc is None else np.asarray(sc.center, float)
        spread = np.ones(d) if sc is None else np.asarray(sc.spread, float)
        weights = np.ones(d) if self.metric.weights is None else np.asarray(self.metric.weights, float)
        logs = np.zeros(d, np.bool_)
        if sc is not None and sc.log:
            logs[list(sc.log)] = True
        floor = 0.0 if sc is None else float(sc.log_floor)
        return call, (center, spread, weights, logs, floor)

    def count_direct(self, valid: int, invalid_rows=()) -> None:
        """Account for ``valid`` directly mapped valid rows and the invalid rows
        ``invalid_rows`` (each ``(1, d_in)``), as :meth:`evaluate` would have."""
        k = valid + len(invalid_rows)
        self.n_submitted += k
        self.n_evaluations += k
        self.ev.count_direct(valid, invalid_rows)
        if invalid_rows:
            self.n_invalid += len(invalid_rows)
            if self.first_error is None:
                self.first_error = self.ev.first_error
        self._tick(k)

    def next_mark(self) -> float:
        """The evaluation count at which :meth:`record` next records (inf when none is left)."""
        return float(self._marks[self._next_mark]) if self._next_mark < len(self._marks) else np.inf

    def evaluate_batch(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`evaluate` for ``X`` that is already a float ``(b, d_in)`` array."""
        self.n_submitted += len(X)
        return self._finish(X, np.asarray(self.ev.map_direct(X), float))

    def _finish(self, X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if Y.ndim == 1:
            Y = Y[:, None]
        if Y.shape[0] != X.shape[0]:
            raise ValueError(f"the mapping returned {Y.shape[0]} rows for a batch of {X.shape[0]} inputs")
        if np.isfinite(Y).all():  # the common case, without per-row work
            ok = np.ones(len(Y), np.bool_)
        else:
            ok = np.all(np.isfinite(Y), axis=1)
            Y = np.where(ok[:, None], Y, np.nan)
            self.n_invalid += int((~ok).sum())
        self.n_evaluations += len(X)
        if self.first_error is None:
            self.first_error = getattr(self.ev, "first_error", None)
        if self.first_error is None and not ok.all():
            self.first_error = f"mapping returned a non-finite output for input {X[np.argmax(~ok)].tolist()}"
        if self.reject is not None and ok.any():
            rej = np.zeros(len(X), bool)
            r = np.asarray(self.reject(Y[ok]), bool).ravel()
            if r.shape != (int(ok.sum()),):
                raise ValueError(f"reject(outputs) must return one boolean per row ({int(ok.sum())}), "
                                 f"got shape {r.shape}")
            rej[ok] = r
            self.n_rejected += int(rej.sum())
            ok &= ~rej
        self._tick(len(X))
        return Y, ok

    def _tick(self, k: int) -> None:
        if self._bar is not None:
            self._bar.update(k)
        elif self._cb is not None:
            self._cb(self.n_evaluations, self.total)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def first_valid(self, space, n: int, rng, *, chunk: int, max_factor: int = 20, draw=None,
                    what: str = "random input vectors"):
        """Draw random inputs (``chunk`` at a time) until ``n`` valid ones: ``(X, Y)`` of those.
        ``draw(k)``, when given, draws the ``k`` inputs instead (``what`` names them).

        Raises ValueError when ``max_factor · n`` draws gave fewer than ``n`` valid outputs.
        """
        Xs, Ys, got, drawn = [], [], 0, 0
        while got < n:
            if drawn >= max_factor * n:
                # the cause first: it is what the user has to fix
                raise ValueError(f"{self.first_error or 'the mapping gave invalid outputs'}: only {got} of "
                                 f"{drawn} {what} mapped to valid outputs (need {n})")
            need = n - got
            if drawn:  # top up, expecting the valid fraction seen so far
                need = int(np.ceil(need * drawn / max(got, 1)))
            k = max(1, min(need, max(chunk, n - got), max_factor * n - drawn))
            X = space.sample(k, rng) if draw is None else draw(k)
            Y, ok = self.evaluate(X)
            drawn += k
            if ok.any():  # an all-invalid batch may be NaN rows of width 1 (see the class docstring)
                Xs.append(X[ok])
                Ys.append(Y[ok])
                got += int(ok.sum())
        return np.vstack(Xs), np.vstack(Ys)

    def explore(self, space, X0: np.ndarray, n: int, rng, *, chunk: int, inflight: int | None = None,
                near: float | None = None):
        """The valid rows ``(X, Y)`` of the exploration sample ``X0``, mapped by
        :meth:`map_chunks` and topped up to at least ``n`` rows when too many were invalid:
        by :meth:`first_valid` (random inputs), or, with ``near`` and some rows valid, by
        perturbing valid rows by the relative step ``near`` (an input near a valid one is
        likelier valid than a random one where the invalid inputs form regions)."""
        Xs, Ys = [], []
        for s, (Y, ok) in zip(range(0, len(X0), chunk), self.map_chunks(X0, chunk, inflight)):
            if ok.any():
                Xs.append(X0[s:s + chunk][ok])
                Ys.append(Y[ok])
        got = sum(len(X) for X in Xs)
        if got < n:
            near_valid = {}
            if near is not None and got > 0:
                V = np.vstack(Xs)
                near_valid = dict(what="input vectors near valid ones",
                                  draw=lambda k: space.perturb(V[rng.integers(0, len(V), size=k)], near, rng,
                                                               edges="clip"))
            Xa, Ya = self.first_valid(space, n - got, rng, chunk=chunk, **near_valid)
            Xs.append(Xa)
            Ys.append(Ya)
        return np.vstack(Xs), np.vstack(Ys)

    def result(self, X, Y, *, method: str, seed: int, info: dict) -> DispersionResult:
        self.close()
        return DispersionResult(inputs=np.asarray(X, float), outputs=np.asarray(Y, float),
                                scaled_outputs=np.asarray(self.scaled(Y), float), trace=self.trace,
                                n_evaluations=self.n_evaluations, n_invalid=self.n_invalid,
                                n_rejected=self.n_rejected, first_error=self.first_error,
                                scaling=self.scaling, metric=self.metric, method=method, seed=int(seed),
                                info=info)

