"""The verification (``_rollout.finish``) computes the samples' cylinder clearance once for
its metrics and its cost: the same figures as computing each on its own."""

import numpy as np
import pytest

import missions.random_field as rf
from missions.scenarios import load_scenario
from planners import geometry
from planners.cost import cost_dict
from planners.metrics import path_metrics
from planners.obstacle_planners._rollout import finish


@pytest.mark.parametrize("which", ["field300", "env3", "env4"])
def test_shared_clearance_gives_the_same_metrics_and_cost(which):
    rng = np.random.default_rng(4)
    sc = rf.random_field(300, rng=rng) if which == "field300" else load_scenario(which)
    # a path that threads the field (some legs near cylinders, some through them)
    path = np.linspace(sc.start_array, sc.goal_array, 9)
    path[1:-1, :2] += rng.normal(0.0, 15.0, (7, 2))
    path[1:-1, 2] = np.clip(path[1:-1, 2], 1.0, None)
    got = finish(sc, "t", path, "", t0=0.0)
    assert got.metrics == path_metrics(sc, path)
    assert got.cost == cost_dict(sc, path)


def test_a_clearance_of_other_samples_is_refused():
    sc = load_scenario("env3")
    path = np.linspace(sc.start_array, sc.goal_array, 4)
    samples, _ = geometry.sample_legs(sc, path)
    wrong = geometry.cylinder_clearance(sc, samples[:-1])
    with pytest.raises(ValueError, match="cylinders: expected the clearance of"):
        path_metrics(sc, path, cylinders=wrong)
    with pytest.raises(ValueError, match="cylinders: expected the clearance of the dense samples"):
        cost_dict(sc, path, cylinders=wrong)
