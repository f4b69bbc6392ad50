"""Fleet planning (planners.fleet): prioritised deconfliction with layers and delays."""

from __future__ import annotations

import numpy as np
import pytest

from planners.fleet import (
    FleetParams,
    FleetVehicle,
    first_conflict,
    horizon_steps,
    layered,
    plan_fleet,
    positions_at,
)
from planners.scenario import Bounds, Cylinder, Home, Scenario
from sitl.trajectory import time_parameterize


def timing(path, limits, dt):
    return time_parameterize(path, limits, dt).pos


def corridor() -> Scenario:
    """A 200 m straight corridor (y 90..110) between two rows of 30 m cylinders."""
    walls = tuple(Cylinder(center=(x, y), radius=4.0, height=30.0)
                  for x in range(30, 180, 10) for y in (84.0, 116.0))
    return Scenario(name="corridor", kind="obstacles", bounds=Bounds(x=(0, 200), y=(0, 200), z=(0, 60)),
                    start=(10, 100, 10), goal=(190, 100, 10), home=Home(lat=47.0, lon=8.0, alt=400.0),
                    obstacles=walls)


SWAP = (FleetVehicle(name="a", sysid=1, start=(10, 100, 10), goal=(190, 100, 10)),
        FleetVehicle(name="b", sysid=2, start=(190, 100, 10), goal=(10, 100, 10)))


def _least(plan) -> float:
    ms = plan.members
    tracks, launches = [m.track for m in ms], [m.launch_s for m in ms]
    pos = positions_at(tracks, launches, plan.params.dt, horizon_steps(tracks, launches, plan.params.dt))
    return first_conflict([m.vehicle.name for m in ms], pos, plan.params.dt, plan.params.min_separation_m)[0]


@pytest.mark.parametrize("strategy", ["layers", "earliest"])
def test_swapped_corridor_is_deconflicted(strategy):
    sc = corridor()
    plan = plan_fleet(sc, SWAP, FleetParams(strategy=strategy), rng=np.random.default_rng(3), timing=timing)
    assert plan.success, plan.reason
    # solo, both fly the corridor's centre line head-on: they would meet
    solo = [timing(m.solo.path, sc.vehicle, plan.params.dt) for m in plan.members]
    pos = positions_at(solo, [0.0, 0.0], plan.params.dt, horizon_steps(solo, [0.0, 0.0], plan.params.dt))
    assert first_conflict(["a", "b"], pos, plan.params.dt, 5.0)[1] is not None
    assert _least(plan) >= plan.params.planning_separation_m - 1e-6
    assert plan.members[1].layer >= 1  # the corridor has no room to pass but above


def test_delay_alone_cannot_swap_in_a_corridor():
    """a lands on b's start: b must leave first, and then meets a head-on; no delay helps."""
    plan = plan_fleet(corridor(), SWAP, FleetParams(strategy="delay", max_delay_s=120),
                      rng=np.random.default_rng(3), timing=timing)
    assert plan.status == "failed"
    assert plan.members[0].status == "exact"
    assert "b: no conflict-free" in plan.reason


def test_same_generator_same_plan():
    sc = corridor()
    p1, p2 = (plan_fleet(sc, SWAP, rng=np.random.default_rng(5), timing=timing) for _ in range(2))
    for a, b in zip(p1.members, p2.members, strict=True):
        assert np.array_equal(a.path, b.path) and a.launch_s == b.launch_s


def test_layered_path_climbs_over_start_and_descends_onto_goal():
    p = np.array([[0, 0, 10], [50, 0, 10], [100, 0, 10]], dtype=float)
    q = layered(p, 20.0)
    assert np.array_equal(q[0], p[0]) and np.array_equal(q[-1], p[-1])
    assert np.allclose(q[1:-1], p + [0, 0, 20])


def test_starts_too_close_is_invalid_input():
    close = (FleetVehicle(name="a", sysid=1, start=(10, 100, 10), goal=(190, 100, 10)),
             FleetVehicle(name="b", sysid=2, start=(12, 100, 10), goal=(190, 60, 10)))
    with pytest.raises(ValueError, match="starts of a and b"):
        plan_fleet(corridor(), close, rng=np.random.default_rng(0), timing=timing)


def test_params_are_checked():
    with pytest.raises(ValueError, match="strategy"):
        FleetParams(strategy="pray")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="min_separation_m"):
        FleetParams(min_separation_m=0)


def _open_field() -> Scenario:
    return Scenario(name="field", kind="obstacles", bounds=Bounds(x=(0, 400), y=(0, 400), z=(0, 60)),
                    start=(10, 200, 10), goal=(390, 200, 10), home=Home(lat=47.0, lon=8.0, alt=400.0),
                    obstacles=(Cylinder(center=(300, 50), radius=3.0, height=20.0),))


#: a crosses the field's centre early; b's route crosses a's path right by a's start,
#: long after a has left it: apart in time, not in space.
CROSS = (FleetVehicle(name="a", sysid=1, start=(10, 200, 10), goal=(390, 200, 10)),
         FleetVehicle(name="b", sysid=2, start=(40, 10, 10), goal=(40, 390, 10)))


def test_layers_keep_crossing_routes_apart_in_space():
    """By default a layer is taken only if the two routes are apart wherever they cross
    (either vehicle may run early or late by any amount); time-only separation in one
    layer is what the option turns off."""
    from scipy.spatial.distance import cdist

    sc = _open_field()
    both = plan_fleet(sc, CROSS, FleetParams(), rng=np.random.default_rng(1), timing=timing)
    timed = plan_fleet(sc, CROSS, FleetParams(apart_in_space=False), rng=np.random.default_rng(1), timing=timing)
    assert both.success and timed.success
    assert [m.layer for m in timed.members] == [0, 0]  # separated only because a has gone by then
    a, b = (m.track for m in timed.members)
    assert cdist(a, b).min() < 5.0  # the routes themselves cross
    assert [m.layer for m in both.members] == [0, 1]
    a, b = (m.track for m in both.members)
    assert cdist(a, b).min() >= both.params.planning_separation_m
