"""The terrain benchmark's floor replays exactly the batches the plan evaluated."""

import dataclasses

import numpy as np

from bench import bench_terrain as bt
from missions.scenarios import load_scenario
from planners import plan
from planners.terrain_planner import TerrainPlannerParams


def test_recorded_batches_are_the_plans_own_evaluations():
    sc = load_scenario("map1")
    params = TerrainPlannerParams(pop_size=8, max_iter=6)
    batches = bt._recorded_batches(sc, params)
    r = plan(sc, "ahapso", params=params, rng=np.random.default_rng(0))
    assert sum(len(b) for b in batches) == r.nfev
    assert all(b.shape[1:] == (params.n_waypoints + 2, 3) for b in batches)
    # a different seed evaluates other paths: the recording follows the seed
    other = bt._recorded_batches(sc, dataclasses.replace(params), seed=1)
    assert not np.array_equal(other[0], batches[0])
    assert bt._floor(sc, batches, None) > 0
