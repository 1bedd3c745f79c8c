"""``disperse``: the one entry point to every dispersion method."""
from __future__ import annotations

import numpy as np

from ..metrics import OutputScaling, as_metric
from ..space import Space
from ._run import DispersionResult, DispersionRun

__all__ = ["disperse", "METHODS", "DEFAULT_METHOD"]

METHODS = ("packing", "evolution", "selection", "hybrid", "random")
#: the method used when none is named (see :mod:`._packing` for why)
DEFAULT_METHOD = "packing"

_OPTIONS = {
    "evolution": {"sigma0", "schedule", "edges"},
    "hybrid": {"explore", "sigma0", "max_swaps", "crowd", "polish", "sampler", "novel_sigma",
               "novelty", "novelty_k", "archive", "archive_max", "sources", "restarts",
               "pool_bytes"},
    "packing": {"explore", "sigma", "crowded", "late", "polish", "pool_bytes", "adapt_steps", "shrink", "race", "top_up", "linear",
                "novelty"},
    "selection": set(),
    "random": set(),
}


def _evaluator(mapping):
    from ..evaluation import Evaluator
    if isinstance(mapping, Evaluator):
        return mapping  # as is: the runtime's executors, store and failure handling
    if hasattr(mapping, "map") and callable(mapping.map) and not callable(mapping):
        mapping = mapping.map  # a System
    if not callable(mapping):
        raise TypeError(f"mapping must be a callable on a (batch, d_in) array or an Evaluator, got {mapping!r}")
    return Evaluator(mapping)


def _positive_int(name, v, minimum=1):
    if v is None:
        return None
    if isinstance(v, bool) or int(v) != v or int(v) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    return int(v)


def disperse(space: Space, mapping, *, n: int, method: str = DEFAULT_METHOD, trials: int | None = None,
             samples: int | None = None, candidates=None, batch: int = 1, seed: int = 0,
             metric="euclidean", scale=None, reject=None, progress=False, inflight: int | None = None,
             **options) -> DispersionResult:
    """Choose ``n`` input vectors whose outputs are maximally spread (Marks et al. 1997).

    Parameters
    ----------
    space : Space
        The input space.
    mapping : callable or Evaluator
        ``mapping(X (b, d_in)) -> (b, d_out)``; a NaN/inf row marks an invalid output. A plain
        callable is wrapped in a serial :class:`~designgallery.Evaluator`; pass an Evaluator to
        map on processes or a Dask cluster, or through a run store.
    n : int
        How many input vectors to choose (≥ 2).
    method : {"packing", "evolution", "selection", "hybrid", "random"}
        ``"packing"`` (the default): explore, fig. 1, fig. 4 with steps of every scale,
        repack (:mod:`._packing`; ``n + trials`` evaluations in all). ``"evolution"``: fig. 4 (n random inputs, then ``trials`` perturbation trials; n +
        trials evaluations). ``"selection"``: fig. 1 (greedy farthest-point choice among
        ``samples`` random inputs, or among ``candidates``). ``"hybrid"``: the improved method
        of :mod:`._hybrid`, ``n + trials`` (or ``samples``) evaluations in all. ``"random"``:
        the first n valid random inputs (the baseline).
    trials, samples : int
        The evaluation budget (see ``method``). Defaults: ``trials = 100 n`` for packing,
        evolution and hybrid, ``samples = 16 n`` for selection.
    candidates : array (N, d_in), optional
        Selection only: map and select among these instead of random samples.
    batch : int
        Perturbation trials per mapping call (evolution, hybrid); selection maps in chunks of
        ``max(batch, 256)``. ``batch=1`` is fig. 4 exactly.
    seed : int
        Same seed and same mapping → identical result.
    metric : "euclidean", "manhattan" or Metric
    scale : None, dict or OutputScaling
        Output scaling (keyword arguments of :class:`~designgallery.OutputScaling`), fitted on
        the initial random sample unless already fitted. ``None``: outputs as returned.
    reject : callable, optional
        ``reject(outputs (b, d_out)) -> bool (b,)``: valid outputs to discard (fig. 1's dim-light
        cutoff, generalised); counted in ``n_rejected``.
    progress : bool or callable
        ``True``: a tqdm bar with ETA on stderr; a callable gets ``(done, total)`` evaluations.
    inflight : int, optional
        Evaluations kept in flight at once, to keep a cluster of many workers busy (default:
        one batch, fig. 4's map-then-apply loop). Evolution and hybrid propose each batch
        from the set as it stands, keep up to ceil(inflight / batch) batches in flight
        (ramped up over the first 4 · inflight trials) and apply them in order, so the
        result depends on ``inflight`` (and the seed and batch) but never on timing or the
        executor; selection's candidates are known up front, so its result does not depend
        on it at all.
    **options
        Method options: packing ``explore`` (None: 10 %, at least n; where the novelty
        search runs, its share instead), ``sigma`` ((0.01, 0.3)), ``crowded`` (0.25, or 0.5
        below 64 entries), ``late`` (0.25), ``polish`` (True), ``pool_bytes`` (2.5e8), ``adapt_steps`` (True), ``shrink`` (True), ``race`` (2.0: trials
        per member in the race against fig. 4's step; 0: none), ``top_up`` (0.1: the relative
        step that tops up a short exploration; None: random inputs), ``linear`` (0.25: the
        share of a long run's budget for max-min moves on the linearised mapping; 0: none),
        ``novelty`` (0.3: the share of a budget of 200 n trials or more explored by novelty
        search instead of random samples; 0: random samples at every budget);
        evolution
        ``sigma0`` (0.25), ``schedule`` ("hyperbolic" | "paper" | "constant"), ``edges``
        ("clip" | "reflect": a step past a bound); hybrid ``explore`` (0.03), ``sources``
        ({"novel": 1.0}; None adapts them), ``novelty`` (1.5), ``archive`` (1/6 of the evaluations; None: fixed threshold),
        ``archive_max`` (4096), ``novelty_k`` (5),
        ``novel_sigma`` (0.1), ``sigma0`` (0.1), ``crowd`` (1/16), ``max_swaps`` (8),
        ``restarts`` ((0.5,)), ``polish`` (True), ``sampler`` ("random" | "sobol"),
        ``pool_bytes`` (2.5e8: the pool's memory cap). See :mod:`._hybrid`.

    Returns
    -------
    DispersionResult
    """
    if not isinstance(space, Space):
        raise TypeError(f"space must be a designgallery.Space, got {type(space).__name__}")
    if method not in METHODS:
        raise ValueError(f"unknown dispersion method {method!r}; expected one of {', '.join(METHODS)}")
    unknown = set(options) - _OPTIONS[method]
    if unknown:
        allowed = ", ".join(sorted(_OPTIONS[method])) or "none"
        raise TypeError(f"disperse(method={method!r}) got unknown option(s) {', '.join(sorted(unknown))}; "
                        f"allowed: {allowed}")
    n = _positive_int("n", n, 2)
    trials = _positive_int("trials", trials, 0)
    samples = _positive_int("samples", samples, 1)
    batch = _positive_int("batch", batch, 1)
    inflight = _positive_int("inflight", inflight, 1)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    metric = as_metric(metric)
    scaling = OutputScaling.coerce(scale)
    if scaling is not None:
        scaling = OutputScaling.from_dict(scaling.to_dict())  # never mutate the caller's object
    if reject is not None and not callable(reject):
        raise TypeError("reject must be a callable outputs -> boolean mask")
    if candidates is not None and method != "selection":
        raise ValueError("candidates= is for method='selection' only")

    if method == "selection":
        if candidates is not None:
            if samples is not None and samples != len(candidates):
                raise ValueError("give either samples= or candidates= for selection, not both")
            total = len(candidates)
        else:
            samples = samples if samples is not None else 16 * n
            total = samples
        if total < n:
            raise ValueError(f"selection needs at least n = {n} candidates, got {total}")
    elif method == "random":
        total = n
    else:
        if trials is None and samples is not None and method in ("hybrid", "packing"):
            trials = samples - n
        trials = trials if trials is not None else 100 * n
        total = n + trials

    ev = _evaluator(mapping)
    rng = np.random.default_rng(int(seed))
    run = DispersionRun(ev, total=total, metric=metric, scaling=scaling, reject=reject, progress=progress)
    try:
        if method == "evolution":
            from ._evolution import evolution
            X, Y, info = evolution(space, run, n=n, trials=trials, batch=batch, rng=rng, inflight=inflight,
                                   **options)
        elif method == "selection":
            from ._selection import selection
            X, Y, info = selection(space, run, n=n, samples=samples, candidates=candidates, batch=batch, rng=rng,
                                   inflight=inflight)
        elif method == "packing":
            from ._packing import packing
            X, Y, info = packing(space, run, n=n, budget=total, batch=batch, rng=rng, inflight=inflight, **options)
        elif method == "hybrid":
            from ._hybrid import hybrid
            X, Y, info = hybrid(space, run, n=n, budget=total, batch=batch, rng=rng, inflight=inflight, **options)
        else:
            X, Y = run.first_valid(space, n, rng, chunk=n)
            X, Y = X[:n], Y[:n]
            run.fit_scaling(Y)
            from ._neighbors import NeighborSet
            run.record(NeighborSet(run.transform(Y), metric.code), force=True)
            info = {}
    finally:
        run.close()
    return run.result(X, Y, method=method, seed=int(seed), info=info)



