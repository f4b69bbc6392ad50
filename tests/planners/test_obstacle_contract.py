"""Contract over every obstacle planner in the registry (issue 6).

For each planner of kind ``obstacles``: the result is complete; ``exact`` means the
goal is reached and every leg is clear by an independent segment check (each leg on
its own through ``segments_clear``, with cruise-speed times on Env 4); the same seed
gives the same path; Env 4's safety distance is measured at the vehicle's times.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _obstacle_helpers import every_leg_clear  # noqa: E402

from missions.scenarios import load_scenario
from planners import plan, planner_names
from planners.geometry import leg_times, obstacle_clearance, sample_legs
from planners.obstacle_planners import OMPLParams
from planners.obstacle_planners.gwoapf import GWOAPFParams
from planners.plan import planner_info

# this issue's planners (a terrain planner registered for both kinds has its own contract)
OBSTACLE_PLANNERS = [n for n in planner_names("obstacles")
                     if planner_info(n).fn.__module__.startswith("planners.obstacle_planners")]


def quick_params(name: str):
    """Small budgets so the whole contract runs in seconds (behaviour, not quality)."""
    if name in ("rrt", "rrtstar", "informed-rrtstar", "bitstar") or name.endswith("-clearance"):
        # a check budget, not the clock, ends the run (determinism); the clearance
        # objective's Python motion costs make each iteration much dearer
        clear = name.endswith("-clearance")
        return OMPLParams(time_limit_s=60.0, max_checks=40 if clear else 300,
                          objective="clearance" if clear else "length")
    if name == "gwoapf":
        return GWOAPFParams(pop_size=5, max_iter=2)
    return None


def test_registry_holds_the_issue_planners():
    expected = {"fpapf", "tapf", "iapf", "mapf", "gwoapf", "rrt", "rrtstar", "informed-rrtstar", "bitstar"}
    assert expected <= set(OBSTACLE_PLANNERS)


@pytest.mark.parametrize("name", OBSTACLE_PLANNERS)
@pytest.mark.parametrize("env", ["env1", "env4"])
def test_contract(name, env):
    sc = load_scenario(env)
    p = quick_params(name)
    r = plan(sc, name, params=p, rng=np.random.default_rng(11))
    again = plan(sc, name, params=p, rng=np.random.default_rng(11))
    # complete result
    assert r.path.ndim == 2 and r.path.shape[1] == 3 and len(r.path) >= 2
    assert np.all(np.isfinite(r.path))
    np.testing.assert_allclose(r.path[0], sc.start)
    assert r.status in ("exact", "approximate", "failed")
    assert (r.reason == "") == (r.status == "exact")
    for key in ("length", "min_clearance", "avg_clearance", "collision_free"):
        assert key in r.metrics
    assert {"f1", "total"} <= set(r.cost)
    assert r.runtime_s > 0
    assert np.all(sc.bounds.contains(r.path))
    # exact = reaches the goal and every leg is clear (independent check)
    if r.status == "exact":
        np.testing.assert_allclose(r.path[-1], sc.goal)
        assert every_leg_clear(sc, r.path)
    else:
        assert not (np.allclose(r.path[-1], sc.goal) and every_leg_clear(sc, r.path) and not r.reason)
    # same seed, same path
    np.testing.assert_array_equal(r.path, again.path)


def test_env4_safety_distance_uses_time():
    sc = load_scenario("env4")
    r = plan(sc, "fpapf", rng=np.random.default_rng(0))
    pts, _ = sample_legs(sc, r.path)
    k = (len(pts) - 1) // (len(r.path) - 1)
    t_way = leg_times(sc, r.path)
    t = np.concatenate([np.linspace(t_way[i], t_way[i + 1], k, endpoint=False)
                        for i in range(len(r.path) - 1)] + [t_way[-1:]])
    timed = obstacle_clearance(sc, pts, t)
    frozen = obstacle_clearance(sc, pts, np.zeros_like(t))  # obstacles stuck at t = 0
    assert r.metrics["min_clearance"] == pytest.approx(float(timed.min()), rel=1e-9)
    assert not np.isclose(timed.min(), frozen.min())
    assert r.metrics["time_aware"] is True
