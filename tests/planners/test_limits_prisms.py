"""planners.limits counts prisms and no-fly zones in the work estimate (issue 22)."""

from __future__ import annotations

import dataclasses

import pytest

from missions.scenarios import load_scenario
from planners import limits
from planners.obstacle_planners import FPAPFParams
from planners.scenario import NoFlyZone, Prism
from planners.terrain_planner import TerrainPlannerParams


def _square(x: float, y: float, s: float = 4.0):
    return ((x, y), (x + s, y), (x + s, y + s), (x, y + s))


def test_prisms_and_no_fly_zones_count_as_obstacles():
    base = load_scenario("env3")
    prisms = tuple(Prism(vertices=_square(10.0 * i, 150.0), zmax=30.0) for i in range(7))
    zones = tuple(NoFlyZone(vertices=_square(10.0 * i, 170.0)) for i in range(3))
    sc = dataclasses.replace(base, prisms=prisms, no_fly_zones=zones)
    assert limits.obstacle_count(sc) == limits.obstacle_count(base) + 10


def test_work_with_many_prisms_is_refused_before_planning():
    base = load_scenario("env3")
    prisms = tuple(Prism(vertices=_square(0.5 * (i % 300), 0.5 * (i // 300)), zmax=5.0) for i in range(3000))
    sc = dataclasses.replace(base, obstacles=(), prisms=prisms)
    params = TerrainPlannerParams(pop_size=2000, n_waypoints=10, samples_per_leg=16)
    # 2,000 x (11 x 16 + 1) samples x 3,000 prisms = 1.1e9 distances: refused, naming the prisms
    with pytest.raises(limits.LimitError, match="3,000 obstacles"):
        limits.check_work(sc, params)
    limits.check_work(dataclasses.replace(base, obstacles=()), params)  # without them it passes
    limits.check_work(sc, FPAPFParams())  # no waypoint count: only its sizes are checked
