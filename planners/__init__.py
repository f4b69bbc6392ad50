"""uavplan planners: pure computation on a Scenario (no I/O, no printing, no globals)."""

from planners.optimize import OptimizeResult, minimize
from planners.plan import (
           PlannerInfo,
           PlanProgress,
           plan,
           planner_info,
           planner_names,
           register_planner,
)
from planners.result import PlanResult
from planners.scenario import Scenario

__all__ = ["OptimizeResult", "PlanProgress", "PlanResult", "PlannerInfo", "Scenario", "minimize", "plan",
           "planner_info", "planner_names", "register_planner"]
