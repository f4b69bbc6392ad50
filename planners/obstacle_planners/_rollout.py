"""The step loop every potential-field planner shares, and the honest result at the end.

A potential-field planner is a step function ``q_t -> q_{t+1}``; :func:`rollout` runs
it from the start and stops for one of four reasons, so no run loops forever:

* ``""`` (arrived): within ``goal_radius_m`` of the goal; the goal itself is appended;
* ``"local minimum"``: the best distance to the goal improved by less than
  ``min_progress_m`` over the last ``window`` steps *and* the vehicle stayed put
  (net displacement over the window below a quarter of the distance it flew);
* ``"oscillation"``: no progress over the window although the vehicle kept moving;
* ``"step budget"``: ``max_steps`` steps without arriving;
* ``"collision on step k"``: the step function proposed a leg through an obstacle
  (planners that guard their own steps never hit this; the baselines can).

:func:`finish` turns the path into a :class:`PlanResult` whose status comes from the
independent segment check in ``planners.geometry`` (not from the planner's own
bookkeeping): ``exact`` only if the goal is reached and every leg is clear.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planners.cost import cost_dict
from planners.geometry import cylinder_clearance, first_collision, sample_legs
from planners.limits import MAX_ROLLOUT_STEPS
from planners.metrics import path_metrics
from planners.obstacle_planners._field import ObstacleField
from planners.result import PlanResult, Status
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]
#: ``step(q, t, k) -> q_next``: position (3,), vehicle time at q (s), step index.
StepFn = Callable[[FloatArray, float, int], FloatArray]


@dataclass(frozen=True, kw_only=True)
class Termination:
    """When a step loop stops (shared by FPAPF and the APF baselines).

    goal_radius_m
        Arrival radius: 1 m, half the vehicle's 2 m waypoint acceptance radius, so the
        appended final leg is short.
    window, min_progress_m
        Progress test: the best distance to the goal must shrink by at least
        ``min_progress_m`` (1 m) every ``window`` (40) steps, otherwise the run stops as a
        local minimum or an oscillation. 40 steps of at most 2 m is 80 m of flight.
    max_steps, max_steps_per_m
        Step budget: the larger of ``max_steps`` (2000) and ``max_steps_per_m`` per
        metre of the start-goal distance (0 here, so a budget given alone is exact;
        the planners' defaults, :data:`DEFAULT_TERMINATION`, ask 2 per metre). 2000 is
        several times the steps a direct flight across the paper's scenarios takes
        (Env 3: 255 m, where 2 per metre is 510); the per-metre term keeps a long route
        (8 km across 10,000 cylinders: ~2,900 steps of 2.85 m) within budget.
    """

    goal_radius_m: float = 1.0
    window: int = 40
    min_progress_m: float = 1.0
    max_steps: int = 2000
    max_steps_per_m: float = 0.0

    def __post_init__(self) -> None:
        if not self.goal_radius_m > 0 or not self.min_progress_m > 0:
            raise ValueError("goal_radius_m and min_progress_m must be > 0")
        if self.window < 2 or self.max_steps < 1 or not self.max_steps_per_m >= 0:
            raise ValueError("window must be >= 2, max_steps >= 1 and max_steps_per_m >= 0")

    def budget(self, start: FloatArray, goal: FloatArray) -> int:
        """Steps allowed from ``start`` to ``goal``; the per-metre term stops at
        :data:`planners.limits.MAX_ROLLOUT_STEPS` (a 1e7 m route asked 2.8e7 steps and never ended)."""
        per_m = self.max_steps_per_m * float(np.linalg.norm(goal - start))
        return max(self.max_steps, math.ceil(min(per_m, MAX_ROLLOUT_STEPS)) if math.isfinite(per_m) else 0)


def default_termination() -> Termination:
    """The planners' default stop rules: 2000 steps, or 2 per metre of a longer route."""
    return Termination(max_steps_per_m=2.0)


@dataclass(frozen=True)
class Rollout:
    path: FloatArray  # (n, 3)
    reason: str  # "" when arrived
    steps: int
    history: FloatArray  # distance to goal after each step


def _norm3(v: FloatArray) -> float:
    """``float(np.linalg.norm(v))`` of one vector (the same ``sqrt(dot(v, v))``) at half the
    call overhead: the step loop asks it twice a step."""
    return math.sqrt(float(v @ v))


def rollout(field: ObstacleField, step: StepFn, term: Termination, *,
            callback: Callable[..., Any] | None = None, guard: bool = True) -> Rollout:
    """Run ``step`` from the start until arrival, a stall, a collision or the budget.

    ``guard``: check every proposed leg against the obstacles (at the vehicle's times)
    and stop with ``"collision on step k"`` if it is not clear.
    """
    sc = field.scenario
    goal = sc.goal_array
    q = sc.start_array.copy()
    t = 0.0
    pts = [q]
    dist = [float(np.linalg.norm(goal - q))]
    best = [dist[0]]
    reason = "step budget"
    for k in range(term.budget(q, goal)):
        if dist[-1] <= term.goal_radius_m:
            reason = ""
            break
        q_next = field.clip(np.asarray(step(q, t, k), dtype=float))
        t_next = t + _norm3(q_next - q) / field.speed_mps
        if guard and not field.legs_clear(q, q_next, t, t_next):
            reason = f"collision on step {k}"
            break
        q, t = q_next, t_next
        pts.append(q)
        dist.append(_norm3(goal - q))
        best.append(min(best[-1], dist[-1]))
        if callback is not None and callback(k, q) is True:
            reason = "stopped by callback"
            break
        w = term.window
        if len(best) > w and best[-w - 1] - best[-1] < term.min_progress_m:
            window_pts = np.array(pts[-w - 1:])
            flown = float(np.linalg.norm(np.diff(window_pts, axis=0), axis=1).sum())
            net = float(np.linalg.norm(window_pts[-1] - window_pts[0]))
            reason = "local minimum" if net < 0.25 * flown or flown < term.min_progress_m else "oscillation"
            break
    path = np.array(pts)
    if reason == "":
        if not np.allclose(path[-1], goal):
            path = np.vstack([path, goal])
    return Rollout(path, reason, len(pts) - 1, np.array(dist))


def finish(scenario: Scenario, planner: str, path: FloatArray, reason: str, *, t0: float,
           nfev: int = 0, nit: int = 0, history: FloatArray | None = None,
           extra: dict[str, Any] | None = None) -> PlanResult:
    """Independent verdict on ``path``: status, metrics and cost of the paper's model."""

    path = np.asarray(path, dtype=float)
    reaches = bool(np.allclose(path[-1], scenario.goal_array, atol=1e-6))
    hit = first_collision(scenario, path) if len(path) >= 2 else None
    status: Status
    if hit is not None:
        status, why = "failed", reason or f"collision on leg {hit[0]}"
    elif reaches and not reason:
        status, why = "exact", ""
    else:
        status, why = "approximate", reason or "goal not reached"
    # the samples' cylinder clearance once for the metrics and the cost (in fields of
    # thousands of cylinders it was most of the verification, computed twice)
    cyl = None
    if scenario.obstacles and len(path) >= 2 and scenario.cost.dense:
        cyl = cylinder_clearance(scenario, sample_legs(scenario, path)[0])
    metrics = dict(path_metrics(scenario, path, cylinders=cyl))
    cost = cost_dict(scenario, path, cylinders=cyl)
    return PlanResult(
        planner=planner, path=path, status=status, reason=why, cost=cost, metrics=metrics,
        history=np.zeros(0) if history is None else np.asarray(history, dtype=float),
        nfev=nfev, nit=nit, runtime_s=time.perf_counter() - t0, extra=extra or {},
    )

