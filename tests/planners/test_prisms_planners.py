"""Every obstacle planner avoids the bundled city's buildings and no-fly zone (slow:
a few seconds to a quarter of a minute each on two busy cores; FPAPF, the default, runs
in the default suite through tests/groundstation/test_city.py)."""

from __future__ import annotations

import numpy as np
import pytest

from missions.scenarios import load_scenario
from planners.geometry import path_collision_free
from planners.plan import plan


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["fpapf", "mapf", "gwoapf", "bitstar"])
def test_obstacle_planners_plan_exact_in_the_city(planner):
    sc = load_scenario("city")
    r = plan(sc, planner, rng=np.random.default_rng(1))
    assert r.status == "exact", (r.status, r.reason)
    assert path_collision_free(sc, r.path)
