"""``de``: SciPy's ``differential_evolution`` behind our interface (a thin adapter).

What the adapter does, and nothing more:

* the objective is our counted :class:`~planners.optimize._core.Objective`, called once
  per generation with the whole population (``vectorized=True``, which implies
  ``updating='deferred'``; SciPy passes ``(dim, S)``, we hand ``(S, dim)`` on);
* the initial population is ``pop_size`` points uniform in the box, drawn from our
  Generator (SciPy's own ``popsize`` is a multiplier of ``dim``; an ``init`` array fixes
  the size exactly), and SciPy's ``rng`` is the same Generator, so the same generator
  state gives the same run;
* bounds: SciPy's own handling (it works in ``[0, 1]`` and redraws a trial component that
  leaves it uniformly inside the box); the adapter also clips what it evaluates, which
  only removes a last-bit rounding excess of SciPy's rescaling;
* the evaluation cap: ``differential_evolution`` has no ``maxfun`` argument, so the
  counted objective stops at the cap (rows past it are not evaluated and get ``inf``)
  and the per-generation callback stops SciPy at the generation that reached it: never
  more than ``max_nfev`` evaluations;
* ``polish=False`` (the L-BFGS-B polish would spend evaluations outside the budget).

SciPy's own termination (``tol``, ``atol`` on the spread of the population's values) ends
a run early with SciPy's message, as it does for a SciPy user.

References
----------
R. Storn, K. Price, "Differential Evolution - a simple and efficient heuristic for global
optimization over continuous spaces", J. Global Optimization 11, 1997.
``scipy.optimize.differential_evolution`` (SciPy >= 1.15 for its ``rng`` keyword).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.optimize._core import Arr, Method, Objective, box, uniform


@dataclass(frozen=True, kw_only=True)
class DEParams:
    """Parameters of SciPy's differential evolution (SciPy's defaults).

    strategy
        Mutation/crossover scheme, ``"best1bin"`` (SciPy's default).
    mutation
        Differential weight F, or ``(low, high)`` for dithering per generation: ``(0.5, 1.0)``
        (SciPy's default).
    recombination
        Crossover probability CR: 0.7 (SciPy's default).
    tol, atol
        SciPy's convergence test ``std(f) <= atol + tol |mean(f)|`` ends a run early:
        0.01 and 0 (SciPy's defaults); with ``tol=0`` it stops only when every member
        has the same value (a fully collapsed population).
    """

    strategy: str = "best1bin"
    mutation: float | tuple[float, float] = (0.5, 1.0)
    recombination: float = 0.7
    tol: float = 0.01
    atol: float = 0.0

    def __post_init__(self) -> None:
        m = self.mutation if isinstance(self.mutation, tuple) else (self.mutation, self.mutation)
        if len(m) != 2 or not 0 <= m[0] <= m[1] <= 2:
            raise ValueError("mutation must be in [0, 2] (or a (low, high) pair within it)")
        if not 0 <= self.recombination <= 1:
            raise ValueError("recombination must be in [0, 1]")
        if self.tol < 0 or self.atol < 0:
            raise ValueError("tol and atol must be >= 0")


@dataclass(frozen=True, eq=False)
class DEState:
    """The population SciPy reports after a generation (``(pop, dim)``, ``(pop,)``)."""

    pop_x: Arr
    pop_f: Arr

    def info(self) -> dict[str, float]:
        return {}


def run(obj: Objective, lb: Arr, ub: Arr, n: int, T: int, rng: np.random.Generator, p: DEParams,
        after_iteration: Callable[[DEState], bool]) -> tuple[DEState, str]:
    if n < 5:
        raise ValueError("de needs pop_size >= 5 (SciPy's minimum)")
    state = [DEState(pop_x=np.empty((0, lb.size)), pop_f=np.empty(0))]

    def fun(xt: Arr) -> Arr:  # SciPy's vectorized layout is (dim, S)
        return obj(box(xt.T, lb, ub))

    def hook(intermediate_result: Any) -> bool:
        state[0] = DEState(pop_x=box(intermediate_result.population, lb, ub),
                           pop_f=np.fmin(intermediate_result.population_energies, np.inf))
        return after_iteration(state[0])

    from scipy.optimize import differential_evolution  # on first use (import time)

    res = differential_evolution(
        fun, np.column_stack([lb, ub]), strategy=p.strategy, maxiter=T, mutation=p.mutation,
        recombination=p.recombination, tol=p.tol, atol=p.atol, rng=rng, callback=hook,
        polish=False, init=uniform(rng, lb, ub, n), updating="deferred", vectorized=True)
    if state[0].pop_x.shape[0] == 0:  # SciPy ended before a first generation (converged at once)
        state[0] = DEState(pop_x=box(res.population, lb, ub), pop_f=np.fmin(res.population_energies, np.inf))
    ours = res.nit >= T or "callback" in res.message
    return state[0], "" if ours else f"scipy: {res.message}"


METHOD = Method("de", DEParams, None, None, lambda n, p, t, T: float(n), run=run, adapter=True)
