"""RRT, RRT*, Informed RRT* and BIT* through OMPL's Python bindings (``ompl`` 2.x).

We give OMPL the problem and let it plan; nothing here re-implements a sampler:

* state space: ``RealVectorStateSpace(3)`` with the scenario's bounds;
* state validity: a Python callable, clearance to every cylinder > 0 (and to every
  moving sphere, see below);
* motion validity: a ``MotionValidator`` subclass with the exact segment-against-solid-
  cylinder test (closed form, vectorized over cylinders), so a leg is valid exactly when
  ``planners.geometry.segments_clear`` says so;
* objective: ``length`` (OMPL's ``PathLengthOptimizationObjective``, the paths hug the
  obstacles) or ``clearance``: the integral along the path of
  ``1 + w * max(0, 1 - c / c_ref)^2`` per metre (an ``OptimizationObjective`` whose
  ``motionCost`` integrates it, sampled every metre), i.e. length plus a penalty for
  flying closer than ``c_ref`` to an obstacle; Euclidean distance is its (admissible)
  motion-cost heuristic.

Moving obstacles: OMPL's geometric planners have no time. We give them the moving
spheres (inflated by ``moving_margin_m``) where they are when a vehicle flying straight
from the start at cruise speed would be at that point, ``t(x) = |x - start| / v``. This
is a function of position only, so it is a static 3-D obstacle field OMPL can plan in;
the path is then checked with its true leg times (``planners.geometry``) and any
collision is reported in the status.

Time to the first solution (``extra["first_solution_s"]``, for the issue's "FPAPF in at
most half of BIT*'s time to its first solution"): seen at the planner's termination
checks, from BIT*'s best cost (finite once a path reaches the goal; BIT* hands its
solution to the problem only when ``solve`` returns), for the others from the problem's
exact solution.

Randomness: OMPL's RNG is process-global (``ompl.util.RNG.setSeed``); each call seeds it
with ``int(rng.integers(2**31))`` before planning, so the same Generator gives the same
path. Don't plan with OMPL from two threads of one process at once.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from planners.obstacle_planners._field import ObstacleField, segments_hit_cylinders
from planners.obstacle_planners._rollout import finish
from planners.plan import register_planner
from planners.prisms import legs_clear as prism_legs_clear
from planners.result import PlanResult
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class OMPLParams:
    """Parameters of the OMPL planners.

    time_limit_s
        Wall-clock planning time: 1 s (the issue's comparison gives BIT* 1 s). RRT stops
        at its first solution; the asymptotically optimal planners use all of it.
    objective
        ``"length"`` (OMPL default, hugs obstacles) or ``"clearance"`` (length plus the
        clearance penalty above).
    clearance_ref_m, clearance_weight
        Penalty onset ``c_ref`` (5 m) and weight ``w`` (4): a metre flown touching an
        obstacle costs 5 m, one at 2.5 m clearance 2 m.
    goal_tolerance_m
        Goal region radius given to OMPL (0.5 m); the exact goal is appended.
    range_m
        Maximum extension of RRT-family trees (m); 0 lets OMPL choose (20% of the
        space's extent).
    moving_margin_m
        Inflation of moving spheres for the time-free approximation (2 m).
    max_checks
        ``None``: stop after ``time_limit_s``. An integer: also stop after the planner
        has asked its termination condition that many times (about one per iteration).
        Wall-clock limits make the asymptotically optimal planners' paths depend on the
        machine's speed; a check budget makes them depend on the seed only (tests).
    """

    time_limit_s: float = 1.0
    objective: Literal["length", "clearance"] = "length"
    clearance_ref_m: float = 5.0
    clearance_weight: float = 4.0
    goal_tolerance_m: float = 0.5
    range_m: float = 0.0
    moving_margin_m: float = 2.0
    max_checks: int | None = None

    def __post_init__(self) -> None:
        if not self.time_limit_s > 0:
            raise ValueError("time_limit_s must be > 0")
        if self.objective not in ("length", "clearance"):
            raise ValueError("objective must be 'length' or 'clearance'")
        for name in ("clearance_ref_m", "goal_tolerance_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if self.max_checks is not None and self.max_checks < 1:
            raise ValueError("max_checks must be >= 1 or None")
        for name in ("clearance_weight", "range_m", "moving_margin_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0")


class _Geometry:
    """Scalar-fast clearance and exact segment tests for OMPL's callbacks."""

    def __init__(self, fld: ObstacleField, p: OMPLParams):
        self.f = fld
        self.c, self.r, self.h = fld.centers, fld.radii, fld.heights
        self.start = fld.scenario.start_array
        self.margin = p.moving_margin_m
        self.moving = fld.moving

    def _times(self, pts: FloatArray) -> FloatArray:
        return np.linalg.norm(pts - self.start, axis=-1) / self.f.speed_mps

    def clearance(self, pts: FloatArray) -> FloatArray:
        """Clearance (...) of points: cylinders, plus inflated moving spheres at t(x)."""
        out = self.f.clearance(pts)
        if self.moving:
            d = self.f.moving_vectors(pts, self._times(pts))[0].min(axis=-1) - self.margin
            out = np.minimum(out, d)
        return out

    def segment_clear(self, a: FloatArray, b: FloatArray) -> bool:
        """Exact segment test against every solid cylinder; sampled for moving spheres."""
        if self.f.index is not None:  # large fields: the k-d tree's candidates only
            if not self.f.legs_clear(a[None], b[None])[0]:
                return False
        elif self.r.size and segments_hit_cylinders(a, b, self.c, self.r, self.h):
            return False
        sc = self.f.scenario
        if (sc.prisms or sc.no_fly_zones) and not prism_legs_clear(sc, a, b):
            return False
        if self.moving:
            n = max(2, int(np.ceil(np.linalg.norm(b - a) / 0.5)) + 1)
            s = np.linspace(0.0, 1.0, n)[:, None]
            pts = a + s * (b - a)
            d = self.f.moving_vectors(pts, self._times(pts))[0].min() - self.margin
            return bool(d > 0.0)
        return True


def clearance_cost(geo: _Geometry, a: FloatArray, b: FloatArray, ref: float, w: float,
                   spacing: float = 1.0) -> float:
    """Integral along a -> b of ``1 + w max(0, 1 - c / ref)^2`` per metre (trapezoid rule)."""
    length = float(np.linalg.norm(b - a))
    if length == 0.0:
        return 0.0
    n = max(2, int(np.ceil(length / spacing)) + 1)
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    rate = 1.0 + w * np.maximum(0.0, 1.0 - geo.clearance(pts) / ref) ** 2
    return float(length * (rate[:-1] + rate[1:]).sum() / (2 * (n - 1)))


def _make_problem(scenario: Scenario, p: OMPLParams, geo: _Geometry):
    from ompl import base as ob

    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    for i in range(3):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)

    def valid(s: Any) -> bool:
        return bool(geo.clearance(np.array([s[0], s[1], s[2]])) > 0.0)

    class Motion(ob.MotionValidator):
        def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:
            a = np.array([s1[0], s1[1], s1[2]])
            b = np.array([s2[0], s2[1], s2[2]])
            return valid(s2) and geo.segment_clear(a, b)

    si.setStateValidityChecker(valid)
    motion = Motion(si)
    si.setMotionValidator(motion)
    si.setup()
    start, goal = space.allocState(), space.allocState()
    for i in range(3):
        start[i] = float(scenario.start[i])
        goal[i] = float(scenario.goal[i])
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal, p.goal_tolerance_m)
    if p.objective == "length":
        obj = ob.PathLengthOptimizationObjective(si)
    else:
        ref, w = p.clearance_ref_m, p.clearance_weight

        # A Python ``StateCostIntegralObjective.stateCost`` is never called by OMPL 2.0's
        # bindings (checked: zero calls); ``motionCost`` overrides are, so the integral
        # is computed here, sampled every metre along the motion.
        class ClearanceObjective(ob.OptimizationObjective):
            def stateCost(self, s: Any) -> Any:
                return ob.Cost(1.0)

            def motionCost(self, s1: Any, s2: Any) -> Any:
                a = np.array([s1[0], s1[1], s1[2]])
                b = np.array([s2[0], s2[1], s2[2]])
                return ob.Cost(clearance_cost(geo, a, b, ref, w))

            def motionCostHeuristic(self, s1: Any, s2: Any) -> Any:
                # admissible: the cost rate is >= 1 per metre
                return ob.Cost(float(np.linalg.norm([s1[i] - s2[i] for i in range(3)])))

        obj = ClearanceObjective(si)
    pdef.setOptimizationObjective(obj)
    # keep the Python-side objects alive as long as the problem
    return si, pdef, (space, motion, obj, start, goal, valid)


_PLANNERS = {"rrt": "RRT", "rrtstar": "RRTstar", "informed-rrtstar": "InformedRRTstar",
             "bitstar": "BITstar"}


def plan_ompl(scenario: Scenario, which: str, *, params: OMPLParams | None = None,
              rng: np.random.Generator, callback: Callable[..., Any] | None = None) -> PlanResult:
    """Plan with one of OMPL's planners (``rrt``, ``rrtstar``, ``informed-rrtstar``, ``bitstar``)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    t0 = time.perf_counter()
    p = params or OMPLParams()
    if not isinstance(p, OMPLParams):
        raise TypeError(f"params must be OMPLParams, got {type(p).__name__}")
    name = which if p.objective == "length" else f"{which}-clearance"
    # OMPL complains that reseeding after the first plan does not affect RNGs that
    # already exist; every RNG of this plan is created below, after the seed, so the
    # plan is reproducible (tested). Silence its log (it would go to stderr).
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(rng.integers(1, 2**31)))  # process-global (see module docstring)
    geo = _Geometry(ObstacleField.from_scenario(scenario), p)
    si, pdef, keep = _make_problem(scenario, p, geo)
    planner = getattr(og, _PLANNERS[which])(si)
    if p.range_m > 0 and hasattr(planner, "setRange"):
        planner.setRange(p.range_m)
    planner.setProblemDefinition(pdef)
    planner.setup()
    checks = [0]
    first_solution_s: list[float] = []
    # BIT* publishes its solution to the problem only when solve() returns; its best cost
    # (infinite until a path reaches the goal) shows the first solution as it happens
    best_cost = getattr(planner, "bestCost", None)
    has_exact = pdef.hasExactSolution

    def found() -> bool:
        return math.isfinite(best_cost().value()) if best_cost is not None else bool(has_exact())

    def budget_spent() -> bool:
        checks[0] += 1
        if not first_solution_s and found():
            first_solution_s.append(time.perf_counter() - t0)
        return p.max_checks is not None and checks[0] > p.max_checks

    ptc = ob.plannerOrTerminationCondition(ob.PlannerTerminationCondition(budget_spent),
                                           ob.timedPlannerTerminationCondition(p.time_limit_s))
    status = planner.solve(ptc)
    exact = bool(pdef.hasExactSolution())
    if pdef.hasSolution():
        sol = pdef.getSolutionPath()
        path = np.array([[s[0], s[1], s[2]] for s in sol.getStates()], dtype=float)
    else:
        path = scenario.start_array[None, :]
    reason = "" if exact else f"OMPL: {status.asString() if hasattr(status, 'asString') else status}"
    if exact and not np.allclose(path[-1], scenario.goal_array):
        path = np.vstack([path, scenario.goal_array])
    if len(path) < 2:
        path = np.vstack([path, path])
    planner.clear()
    del keep, planner, pdef, si, ptc
    gc.collect()  # break the Python <-> C++ callback cycles now, not at interpreter exit
    extra = {"ompl_status": str(status), "objective": p.objective,
             "time_limit_s": p.time_limit_s, "termination_checks": checks[0],
             # wall time from the call to the first exact solution the planner reported
             # (seen at its termination checks, about once per iteration)
             "first_solution_s": first_solution_s[0] if first_solution_s else (
                 time.perf_counter() - t0 if exact else None)}
    return finish(scenario, name, path, reason, t0=t0, extra=extra)


def _register(name: str, objective: str) -> None:
    reg = name if objective == "length" else f"{name}-clearance"

    @register_planner(reg, kinds=("obstacles",), progress=None)
    def _plan(scenario: Scenario, *, params: OMPLParams | None = None,
              rng: np.random.Generator, callback: Callable[..., Any] | None = None) -> PlanResult:
        p = replace(params or OMPLParams(), objective=objective)  # type: ignore[arg-type]
        return plan_ompl(scenario, name, params=p, rng=rng, callback=callback)

    _plan.__name__ = f"plan_{reg.replace('-', '_')}"
    _plan.__doc__ = f"OMPL {_PLANNERS[name]}, {objective} objective (see module docstring)."


for _name in _PLANNERS:
    _register(_name, "length")
    if _name != "rrt":  # RRT stops at its first solution: an objective changes nothing
        _register(_name, "clearance")
