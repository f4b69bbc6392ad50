"""Shared machinery of the optimizers: the counted objective, bounds, the method record.

Every update step in the method modules is vectorized over the swarm; the only Python
loop over iterations is in :func:`planners.optimize.minimize`, and the only loop over
points is the per-point adapter for users' own ``vectorized=False`` objectives.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

Arr = NDArray[np.float64]


class Objective:
    """The user's objective, counted and guarded.

    * counts every evaluated point in ``nfev`` (one point = one evaluation);
    * never evaluates more than ``max_nfev`` points: rows past the budget are not passed
      to ``fun`` and get ``+inf``;
    * NaN becomes ``+inf`` so that every comparison (``<``, ``argmin``) stays meaningful;
    * remembers the best point ever evaluated (``best_x``, ``best_f``): what is reported.
    """

    def __init__(self, fun: Callable[..., Any], dim: int, *, vectorized: bool, max_nfev: int | None):
        self.fun = fun
        self.dim = dim
        self.vectorized = vectorized
        self.max_nfev = max_nfev
        self.nfev = 0
        self.ncalls = 0  # calls of ``fun`` (vectorized) or batches (per-point)
        self.best_f = np.inf
        self.best_x: Arr | None = None

    @property
    def exhausted(self) -> bool:
        return self.max_nfev is not None and self.nfev >= self.max_nfev

    def __call__(self, x: Arr) -> Arr:
        k = x.shape[0]
        if k == 0:  # an empty group (e.g. DBO's at a tiny population): nothing to evaluate
            return np.empty(0)
        allowed = k if self.max_nfev is None else max(0, min(self.max_nfev - self.nfev, k))
        if allowed == k:  # fmin: a fresh array (the caller's stays untouched), NaN -> inf
            f = np.fmin(self._evaluate(x), np.inf)
        else:
            f = np.full(k, np.inf)
            if allowed:
                f[:allowed] = np.fmin(self._evaluate(x[:allowed]), np.inf)
        if allowed:
            self.nfev += allowed
            self.ncalls += 1
        i = int(f.argmin())
        if self.best_x is None or f[i] < self.best_f:
            self.best_f = float(f[i])
            self.best_x = x[i].copy()
        return f

    def _evaluate(self, x: Arr) -> Arr:
        if self.vectorized:
            y = np.asarray(self.fun(x), dtype=np.float64)
            if y.shape != (x.shape[0],):
                raise ValueError(f"vectorized objective must return shape ({x.shape[0]},), got {y.shape}")
            return y
        # A user's one-point function: the one place a loop over points is allowed.
        y = np.array([float(self.fun(xi)) for xi in x], dtype=np.float64)
        return y


def as_bounds(bounds: Any) -> tuple[Arr, Arr]:
    """``(dim, 2)`` array-like or ``scipy.optimize.Bounds`` -> ``(lb, ub)``, checked."""
    if hasattr(bounds, "lb") and hasattr(bounds, "ub"):
        lb = np.atleast_1d(np.asarray(bounds.lb, dtype=np.float64))
        ub = np.atleast_1d(np.asarray(bounds.ub, dtype=np.float64))
        lb, ub = np.broadcast_arrays(lb, ub)
    else:
        b = np.asarray(bounds, dtype=np.float64)
        if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
            raise ValueError(f"bounds must be (dim, 2), got shape {b.shape}")
        lb, ub = b[:, 0], b[:, 1]
    if not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
        raise ValueError("bounds must be finite")
    if np.any(lb >= ub):
        raise ValueError("every lower bound must be below its upper bound")
    return lb.copy(), ub.copy()


def uniform(rng: np.random.Generator, lb: Arr, ub: Arr, n: int) -> Arr:
    """``(n, dim)`` points uniform in the box."""
    return lb + rng.random((n, lb.size)) * (ub - lb)


def round_half_up(v: float) -> int:
    """MATLAB's ``round`` (the original DBO and SSA codes use it), not banker's rounding."""
    return int(np.floor(v + 0.5))


@dataclass(frozen=True)
class Method:
    """One optimizer: its parameter class and its two pure functions.

    ``init(obj, lb, ub, pop_size, rng, params) -> state`` evaluates the first population;
    ``step(state, obj, t, T, rng, params) -> state`` does iteration ``t`` of ``T`` (1-based).
    A state has ``pop_x`` ``(pop, dim)`` and ``pop_f`` ``(pop,)`` (the population to report)
    and ``info() -> dict`` (method-specific counters, may be empty).
    """

    name: str
    params: type
    init: Callable[..., Any] | None
    step: Callable[..., Any] | None
    evals_per_iter: Callable[[int, Any, int, int], float]
    """Expected evaluations of iteration ``t`` of ``T`` for ``pop`` and params (documentation, bench)."""
    run: Callable[..., Any] | None = None
    """For a library that owns its iteration loop (SciPy's ``differential_evolution``):
    ``run(obj, lb, ub, pop_size, max_iter, rng, params, after_iteration) -> (state, message)``
    instead of ``init``/``step``. It calls ``after_iteration(state) -> bool`` once per
    iteration and stops when that returns True; ``message`` is ``""`` when it ran all of
    ``max_iter`` or was stopped, else the library's own reason to stop (convergence).
    A ``step`` may likewise end a run early: a state whose ``stop`` attribute is a
    non-empty string ends it with that message (pycma's termination criteria)."""
    adapter: bool = False
    """True for a thin wrapper around another library's optimizer (not our own code)."""
    batched: bool = True
    """True when the objective sees whole populations; False when the library asks for one
    point at a time (pagmo's DE variants), so calls per iteration grow with the population."""


T = TypeVar("T")


def evolve(state: T, **changes: Any) -> T:
    """``dataclasses.replace`` for the optimizers' state records: a shallow copy with some
    fields changed. The states are plain frozen dataclasses (no ``__post_init__``), so the
    copy needs none of ``replace``'s re-validation; a swarm step builds five or six of
    them, and at ~1 us instead of ~9 us each this is 5% of a map1 plan. Unknown field
    names raise ``TypeError`` as ``replace`` does."""
    fields = state.__dict__
    unknown = changes.keys() - fields.keys()
    if unknown:
        raise TypeError(f"{type(state).__name__} has no field {', '.join(sorted(unknown))}")
    new = object.__new__(type(state))
    new.__dict__.update(fields)
    new.__dict__.update(changes)
    return new


def box(x: Arr, lo: Arr, hi: Arr) -> Arr:
    """Clip to ``[lo, hi]``: raise to ``lo``, then cap at ``hi`` (``hi`` wins where lo > hi,
    as in the DBO authors' ``Bounds()``; ``np.clip`` is slower for small arrays and gives
    the same values where lo <= hi)."""
    return np.minimum(np.maximum(x, lo), hi)
