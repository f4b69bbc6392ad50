"""One optimizer interface, shaped like ``scipy.optimize``: :func:`minimize`.

>>> import numpy as np
>>> from planners.optimize import minimize
>>> res = minimize(lambda X: np.sum(X**2, axis=1), [(-5, 5)] * 3, method="ahapso",
...                pop_size=20, max_iter=50, rng=np.random.default_rng(0))
>>> res.fun < 1e-3
True

Methods: ``pso``, ``ahapso``, ``ahapso-tuned`` (AHAPSO with the tuning study's choices,
:class:`AHAPSOTunedParams`), ``gwo``, ``dbo``, ``ssa``, ``clspso``, ``sapso`` (see
:func:`method_names`); each has a frozen parameter dataclass whose defaults are the
paper's table "Algorithm Parameters" (:func:`params_class`).

Peers from other libraries, as thin adapters with the same interface, seeding and hard
evaluation cap (:func:`is_adapter`): ``cmaes`` (pycma, :mod:`.cmaes`), ``de`` (SciPy's
``differential_evolution``, :mod:`.scipy_de`) and, where pygmo installs, ``sade``,
``de1220`` and ``pygmo-cmaes`` (pagmo's C++ algorithms, :mod:`.pygmo_adapters`). Their
parameter dataclasses default to each library's own defaults.

Every update step is vectorized over the swarm: the objective is called a fixed number of
times per iteration whatever the population size (``tests/planners/test_optimize_contract.py``
checks this, and that no method module contains a Python loop). The exceptions are
pagmo's ``sade`` and ``de1220``, which ask for one point at a time (:func:`is_batched`).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planners.optimize import ahapso, clspso, cmaes, dbo, gwo, pso, sapso, scipy_de, ssa
from planners.optimize._core import Method, Objective, as_bounds
from planners.optimize.ahapso import AHAPSOParams, AHAPSOTunedParams
from planners.optimize.clspso import CLSPSOParams
from planners.optimize.cmaes import CMAESParams
from planners.optimize.dbo import DBOParams
from planners.optimize.gwo import GWOParams
from planners.optimize.pso import PSOParams
from planners.optimize.sapso import SAPSOParams
from planners.optimize.scipy_de import DEParams
from planners.optimize.ssa import SSAParams

_METHODS: dict[str, Method] = {m.METHOD.name: m.METHOD for m in (pso, ahapso, gwo, dbo, ssa, clspso, sapso)}
_METHODS[ahapso.TUNED.name] = ahapso.TUNED  # the tuning study's AHAPSO (docs/optimizer-study.md)
# Peers from other libraries (thin adapters): pycma, SciPy, and pygmo where it installs
# (wheels for Linux x86-64; without it the three pygmo methods are simply not offered).
_METHODS.update({m.METHOD.name: m.METHOD for m in (cmaes, scipy_de)})
if importlib.util.find_spec("pygmo") is not None:  # pygmo itself is imported on first use
    from planners.optimize import pygmo_adapters

    _METHODS.update({m.name: m for m in pygmo_adapters.METHODS})
else:  # pragma: no cover - pygmo has no wheel for this platform
    pygmo_adapters = None  # type: ignore[assignment]


@dataclass(frozen=True, kw_only=True, eq=False)
class OptimizeResult:
    """What :func:`minimize` returns (and what the callback sees each iteration).

    x
        ``(dim,)`` best point evaluated (inside the bounds).
    fun
        Its objective value (``inf`` if every evaluated point was infeasible).
    nit
        Iterations done (initialisation not counted).
    nfev
        Objective evaluations, one per point, initial population included.
    success
        True when the run ended normally (iteration or evaluation budget, or the
        callback) with a finite best value.
    message
        Why the run stopped.
    history
        ``(nit,)`` best-so-far value after each iteration.
    population, population_fun
        ``(pop, dim)`` and ``(pop,)`` final population of the method and its values.
    method
        Method name.
    info
        Method-specific counters (e.g. AHAPSO's accepted bee and chaotic moves).
    """

    x: NDArray[np.float64]
    fun: float
    nit: int
    nfev: int
    success: bool
    message: str
    history: NDArray[np.float64]
    population: NDArray[np.float64]
    population_fun: NDArray[np.float64]
    method: str = ""
    info: dict[str, float] = field(default_factory=dict)


def method_names(*, adapters: bool = True) -> list[str]:
    """Registered method names (``adapters=False``: only our own implementations)."""
    return [name for name, m in _METHODS.items() if adapters or not m.adapter]


def is_adapter(method: str) -> bool:
    """True when ``method`` wraps another library's optimizer (see :class:`Method`)."""
    return _spec(method).adapter


def is_batched(method: str) -> bool:
    """True when ``method`` evaluates whole populations in one objective call."""
    return _spec(method).batched


def params_class(method: str) -> type:
    """The frozen parameter dataclass of ``method``."""
    return _spec(method).params


def evals_per_iteration(method: str, pop_size: int, t: int, max_iter: int, params: Any = None) -> float:
    """Objective evaluations iteration ``t`` of ``max_iter`` costs (for equal-budget comparisons)."""
    spec = _spec(method)
    return spec.evals_per_iter(pop_size, params or spec.params(), t, max_iter)


def _spec(method: str) -> Method:
    try:
        return _METHODS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; choose from {', '.join(_METHODS)}") from None


def minimize(fun: Callable[..., Any], bounds: ArrayLike | Any, *, method: str, pop_size: int,
             max_iter: int, rng: np.random.Generator, params: Any = None,
             callback: Callable[[OptimizeResult], bool | None] | None = None,
             vectorized: bool = True, max_nfev: int | None = None) -> OptimizeResult:
    """Minimize ``fun`` over a box with a population method.

    Parameters
    ----------
    fun
        ``vectorized=True``: ``fun(X)`` with ``X`` ``(k, dim)`` returns ``(k,)`` (k may be
        smaller than the population: methods evaluate sub-groups); ``vectorized=False``:
        ``fun(x)`` with ``x`` ``(dim,)`` returns a float. ``inf`` marks infeasible points;
        NaN is treated as ``inf``.
    bounds
        ``(dim, 2)`` array-like of ``(low, high)`` or a ``scipy.optimize.Bounds``.
    method
        One of :func:`method_names`.
    pop_size, max_iter
        Population size (>= 4) and iterations (>= 1).
    rng
        The only source of randomness: the same generator state gives the same result.
    params
        The method's parameter dataclass (default: its defaults, the paper's values).
    callback
        ``callback(intermediate)`` after each iteration; returning True stops the run.
    max_nfev
        Cap on evaluations; a run stops at the iteration that reaches it and never
        evaluates more points than this.

    Returns
    -------
    OptimizeResult
    """
    spec = _spec(method)
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator (np.random.default_rng(seed))")
    if params is None:
        params = spec.params()
    elif not isinstance(params, spec.params):
        raise TypeError(f"params for {method!r} must be {spec.params.__name__}, got {type(params).__name__}")
    if int(pop_size) != pop_size or pop_size < 4:
        raise ValueError("pop_size must be an integer >= 4")
    if int(max_iter) != max_iter or max_iter < 1:
        raise ValueError("max_iter must be an integer >= 1")
    if max_nfev is not None and (int(max_nfev) != max_nfev or max_nfev < 1):
        raise ValueError("max_nfev must be a positive integer or None")
    lb, ub = as_bounds(bounds)
    obj = Objective(fun, lb.size, vectorized=vectorized, max_nfev=max_nfev)
    if spec.run is not None:
        return _run_whole(spec, method, obj, lb, ub, int(pop_size), int(max_iter), rng, params, callback)
    assert spec.init is not None and spec.step is not None
    state = spec.init(obj, lb, ub, int(pop_size), rng, params)
    history: list[float] = []
    message = f"max_iter ({max_iter}) reached"
    for t in range(1, int(max_iter) + 1):
        if obj.exhausted:
            message = f"max_nfev ({max_nfev}) reached"
            break
        state = spec.step(state, obj, t, int(max_iter), rng, params, lb, ub)
        history.append(obj.best_f)
        if callback is not None and callback(_result(method, obj, state, history, "running")) is True:
            message = "stopped by callback"
            break
        if getattr(state, "stop", ""):  # the library's own termination (e.g. pycma's tolfun)
            message = state.stop
            break
    else:
        if obj.exhausted:
            message = f"max_nfev ({max_nfev}) reached"
    return _result(method, obj, state, history, message)


def _run_whole(spec: Method, method: str, obj: Objective, lb: NDArray[np.float64], ub: NDArray[np.float64],
               pop_size: int, max_iter: int, rng: np.random.Generator, params: Any,
               callback: Callable[[OptimizeResult], bool | None] | None) -> OptimizeResult:
    """:func:`minimize` for a method that owns its loop: the same history, callback and
    stopping rules, applied from the library's per-iteration hook."""
    assert spec.run is not None
    history: list[float] = []
    why = [f"max_iter ({max_iter}) reached"]

    def after_iteration(state: Any) -> bool:
        history.append(obj.best_f)
        if callback is not None and callback(_result(method, obj, state, history, "running")) is True:
            why[0] = "stopped by callback"
            return True
        if obj.exhausted:
            why[0] = f"max_nfev ({obj.max_nfev}) reached"
            return True
        return False

    state, message = spec.run(obj, lb, ub, pop_size, max_iter, rng, params, after_iteration)
    if obj.exhausted and why[0].startswith("max_iter"):
        why[0] = f"max_nfev ({obj.max_nfev}) reached"
    return _result(method, obj, state, history, message or why[0])


def _result(method: str, obj: Objective, state: Any, history: list[float], message: str) -> OptimizeResult:
    assert obj.best_x is not None
    return OptimizeResult(
        x=obj.best_x.copy(), fun=obj.best_f, nit=len(history), nfev=obj.nfev,
        success=bool(np.isfinite(obj.best_f)) and message != "running", message=message,
        history=np.array(history), population=np.array(state.pop_x), population_fun=np.array(state.pop_f),
        method=method, info=dict(state.info()))


__all__ = ["AHAPSOParams", "AHAPSOTunedParams", "CLSPSOParams", "CMAESParams", "DBOParams", "DEParams", "GWOParams", "OptimizeResult",
           "PSOParams", "SAPSOParams", "SSAParams", "evals_per_iteration", "is_adapter", "is_batched",
           "method_names", "minimize", "params_class"]
