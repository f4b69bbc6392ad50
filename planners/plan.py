"""``plan(scenario, planner, params=..., rng=...)``: one entry point over every planner.

Planner modules register themselves with :func:`register_planner`; this module imports
them on first use, so ``import planners`` stays cheap.

The registry's contract is public (:func:`planner_info`): each planner has the scenario
kinds it takes, its parameter dataclass (from its ``params`` type hint) and the shape of
the progress it can report. ``plan(..., callback=cb)`` takes one callback type for every
planner, ``cb(PlanProgress) -> bool | None`` (``True`` stops the run, as in
``scipy.optimize``); a planner that cannot report progress (OMPL's, which run to a time
limit inside C++) refuses a callback with ``ValueError`` rather than ignoring it.
"""

from __future__ import annotations

import dataclasses
import importlib
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from planners.limits import check_work
from planners.result import PlanResult
from planners.scenario import Scenario

PlannerFn = Callable[..., PlanResult]
#: How a planner reports progress natively: ``optimizer`` calls ``cb(OptimizeResult)``
#: once per iteration, ``step`` calls ``cb(step, q)`` once per potential-field step,
#: ``None`` reports nothing.
ProgressKind = Literal["optimizer", "step"] | None


@dataclass(frozen=True, kw_only=True, eq=False)
class PlanProgress:
    """What a planner reports to ``plan``'s callback, whichever planner it is.

    step
        Iterations (optimizers) or steps (potential fields) done so far, from 1.
    best
        Best objective so far (optimizers) or distance of ``position`` to the goal (m).
    position
        Potential fields: the current position (3,); None for optimizers.
    result
        Optimizers: the iteration's ``OptimizeResult`` (population, ``fun``, ``x``);
        None for potential fields.
    """

    step: int
    best: float
    position: np.ndarray | None = None
    result: Any = None


PlanCallback = Callable[[PlanProgress], "bool | None"]


@dataclass(frozen=True, kw_only=True)
class PlannerInfo:
    """A registered planner: name, scenario kinds, parameter dataclass, progress kind."""

    name: str
    kinds: tuple[str, ...]
    params_type: type | None
    progress: ProgressKind
    fn: PlannerFn = dataclasses.field(repr=False, compare=False)

    @property
    def budget_unit(self) -> str:
        """``iteration`` (optimizers), ``step`` (potential fields) or ``""`` (time-limited)."""
        return {"optimizer": "iteration", "step": "step"}.get(self.progress or "", "")


_REGISTRY: dict[str, PlannerInfo] = {}

#: Modules that hold planners (terrain issue, obstacle issue).
_PLANNER_MODULES = ("planners.terrain_planner", "planners.obstacle_planners")


def register_planner(name: str, kinds: tuple[str, ...] = ("terrain", "obstacles"), *,
                     progress: ProgressKind = "optimizer") -> Callable[[PlannerFn], PlannerFn]:
    """Decorator: ``fn(scenario, *, params=None, rng, callback=None) -> PlanResult``.

    ``progress`` says how ``fn`` calls its native ``callback`` (see :data:`ProgressKind`).
    """

    def deco(fn: PlannerFn) -> PlannerFn:
        _REGISTRY[name] = PlannerInfo(name=name, kinds=tuple(kinds), params_type=_params_type(fn),
                                      progress=progress, fn=fn)
        return fn

    return deco


def _params_type(fn: PlannerFn) -> type | None:
    """The parameter dataclass named by ``fn``'s ``params`` hint (None: no such class)."""
    try:
        hint = typing.get_type_hints(fn).get("params")
    except Exception:  # unresolvable annotations: the planner's defaults only
        return None
    for t in typing.get_args(hint) or (hint,):
        if dataclasses.is_dataclass(t) and isinstance(t, type):
            return t
    return None


def _load() -> None:
    for m in _PLANNER_MODULES:
        try:
            importlib.import_module(m)
        except ModuleNotFoundError as e:
            if e.name != m:
                raise


def planner_names(kind: str | None = None) -> list[str]:
    _load()
    return sorted(n for n, i in _REGISTRY.items() if kind is None or kind in i.kinds)


def planner_info(name: str) -> PlannerInfo:
    """The registry's entry for ``name`` (ValueError naming the choices if unknown)."""
    _load()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; choose from {', '.join(planner_names())}") from None


def _adapt(info: PlannerInfo, scenario: Scenario, callback: PlanCallback | None) -> Callable[..., Any] | None:
    """The planner's native callback calling ``callback`` with a :class:`PlanProgress`."""
    if callback is None:
        return None
    if info.progress is None:
        raise ValueError(f"planner {info.name!r} reports no progress and takes no callback")
    if info.progress == "optimizer":
        def on_iteration(r: Any) -> bool:
            return bool(callback(PlanProgress(step=int(r.nit), best=float(r.fun), result=r)))
        return on_iteration
    goal = scenario.goal_array

    def on_step(k: int, q: Any) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(callback(PlanProgress(step=int(k) + 1, best=float(np.linalg.norm(q - goal)),
                                          position=q)))
    return on_step


def plan(scenario: Scenario, planner: str = "ahapso", *, params: Any = None,
         rng: np.random.Generator, callback: PlanCallback | None = None) -> PlanResult:
    """Plan a path on ``scenario`` with the named planner.

    ``callback(PlanProgress)`` is called after every iteration or step; returning True
    stops the run (the result says ``stopped by callback``).
    """
    info = planner_info(planner)
    check_work(scenario, params)  # before any array of the swarm is allocated
    native = _adapt(info, scenario, callback)
    early = _check_endpoints(scenario, planner)
    if early is not None:
        return early
    return info.fn(scenario, params=params, rng=rng, callback=native)


def _check_endpoints(scenario: Scenario, planner: str) -> PlanResult | None:
    """Answer the problems no planner should see (OMPL's INVALID_START / INVALID_GOAL).

    Non-finite start or goal is invalid input (ValueError). A start or goal inside an
    obstacle or under the ground is a ``failed`` result naming it, and a goal equal to the
    start the trivial exact path; the planners themselves assume neither.
    """
    from planners.cost import cost_dict
    from planners.geometry import cylinder_clearance, moving_clearance, terrain_clearance
    from planners.metrics import path_metrics

    ends = np.array([scenario.start, scenario.goal], dtype=float)
    for name, p in zip(("start", "goal"), ends, strict=True):
        if not np.isfinite(p).all():
            raise ValueError(f"scenario {scenario.name!r}: {name} {p.tolist()} is not finite")
    # clearances are 0 inside a solid (on its surface too); below the ground negative
    inside = cylinder_clearance(scenario, ends) <= 0
    if scenario.terrain is not None:
        inside |= terrain_clearance(scenario, ends) < -1e-9
    if scenario.moving_obstacles:  # at t = 0 only: the goal's arrival time is unknown
        inside[0] |= bool(moving_clearance(scenario, ends[:1], np.zeros(1))[0] <= 0)
    bad = [n for n, b in zip(("start", "goal"), inside, strict=True) if b]
    same = bool(np.allclose(ends[0], ends[1], rtol=0.0, atol=1e-9))
    if not bad and not same:
        return None
    reason = (f"invalid {' and '.join(bad)}: inside an obstacle or under the ground" if bad
              else "goal equals start: nothing to plan")
    path = ends.copy()
    path.setflags(write=False)
    return PlanResult(planner=planner, path=path, status="failed" if bad else "exact",
                      reason=reason, cost=cost_dict(scenario, path),
                      metrics=path_metrics(scenario, path))
