"""Batch evaluation of a mapping. (Minimal serial version; the runtime work extends it.)

The contract other modules rely on:

``Evaluator(mapping, *, executor="serial", workers=None, chunk=None, store=None, timeout=None)``
is called as ``evaluator(X)`` with a ``(b, d_in)`` batch and returns ``(b, d_out)`` float
outputs in which every invalid candidate (the mapping raised, returned NaN/inf, or timed
out) is a row of NaN. It never raises for a mapping's failure; it counts them
(``n_evaluations``, ``n_invalid``) and keeps the first error message (``first_error``).
"""
from __future__ import annotations

import traceback

import numpy as np

__all__ = ["Evaluator"]


class Evaluator:
    def __init__(self, mapping, *, executor="serial", workers=None, chunk=None, store=None, timeout=None):
        self.mapping = mapping
        self.executor = executor
        self.workers = workers
        self.chunk = chunk
        self.store = store
        self.timeout = timeout
        self.n_evaluations = 0
        self.n_invalid = 0
        self.first_error: str | None = None
        self.d_out: int | None = None

    def __call__(self, X) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, float))
        try:
            Y = np.asarray(self.mapping(X), float)
            if Y.ndim == 1:
                Y = Y[:, None]
            if Y.shape[0] != X.shape[0]:
                raise ValueError(f"mapping returned {Y.shape[0]} rows for a batch of {X.shape[0]}")
            self.d_out = Y.shape[1]
        except Exception as e:  # the run goes on; the batch is invalid
            if self.first_error is None:
                self.first_error = "".join(traceback.format_exception_only(type(e), e)).strip()
            if self.d_out is None:
                raise
            Y = np.full((X.shape[0], self.d_out), np.nan)
        bad = ~np.all(np.isfinite(Y), axis=1)
        Y[bad] = np.nan
        if bad.any() and self.first_error is None:
            self.first_error = f"mapping returned a non-finite output for input {X[np.argmax(bad)].tolist()}"
        self.n_evaluations += X.shape[0]
        self.n_invalid += int(bad.sum())
        return Y

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
