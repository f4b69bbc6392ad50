"""Scenario files: every bundled scenario loads, round-trips, and each validation error is caught."""

import json
import math

import numpy as np
import pytest

from missions.scenarios import (
    ScenarioError,
    dumps,
    load_scenario,
    loads,
    scenario_from_dict,
    scenario_names,
    scenario_to_dict,
)

MINIMAL = """
name = "t"
kind = "obstacles"
bounds = { x = [0, 100], y = [0, 100], z = [0, 50] }
start = [5, 5, 5]
goal = [90, 90, 10]
home = { lat = 47.0, lon = 8.0, alt = 400 }
obstacles = [ { center = [50, 50], radius = 5, height = 30 } ]
radars = [ { center = [20, 80, 0], radius = 10 } ]
"""


def test_bundled_names():
    assert set(scenario_names()) >= {"map1", "map2", "env1", "env2", "env3", "env4"}


@pytest.mark.parametrize("name", ["map1", "map2", "env1", "env2", "env3", "env4"])
def test_bundled_load_and_roundtrip(name):
    sc = load_scenario(name)
    assert sc.name == name
    again = loads(dumps(sc))
    assert scenario_to_dict(again) == scenario_to_dict(sc)
    via_json = scenario_from_dict(json.loads(json.dumps(scenario_to_dict(sc))))
    assert scenario_to_dict(via_json) == scenario_to_dict(sc)


def test_a_fleet_table_survives_the_round_trip():
    """``scenario show`` writes the scenario back with its ``[fleet]`` table (issue 23)."""
    from missions.fleetfile import scenario_fleet
    from missions.scenarios import _Ctx

    text = MINIMAL + """
[fleet]
strategy = "delay"

[[fleet.vehicle]]
name = "east"
start = [5, 50, 10]
goal = [95, 50, 10]

[[fleet.vehicle]]
name = "west"
sysid = 7
start = [95, 60, 10]
goal = [5, 60, 10]
launch_s = 2.5
"""
    sc = loads(text)
    for again in (loads(dumps(sc)), scenario_from_dict(json.loads(json.dumps(scenario_to_dict(sc))))):
        assert scenario_to_dict(again) == scenario_to_dict(sc)
        spec = scenario_fleet(_Ctx("t"), scenario_to_dict(again))
        assert [(v.name, v.sysid, v.launch_s) for v in spec.vehicles] == [("east", 1, 0.0), ("west", 7, 2.5)]
        assert spec.strategy == "delay"
    assert "fleet" not in scenario_to_dict(loads(MINIMAL))


def test_paper_counts_and_tables():
    m1, m2 = load_scenario("map1"), load_scenario("map2")
    assert (len(m1.terrain.peaks), len(m1.radars)) == (9, 3)
    assert (len(m2.terrain.peaks), len(m2.radars)) == (12, 4)
    for m in (m1, m2):
        assert m.start == (1, 1, 1) and m.goal == (1000, 900, 600)
    assert [len(load_scenario(f"env{i}").obstacles) for i in (1, 2, 3)] == [8, 10, 12]
    e3 = load_scenario("env3")
    assert e3.obstacles[8].center == (100, 115) and e3.obstacles[8].height == 90
    assert e3.obstacles[8].radius == 6
    e4 = load_scenario("env4")
    assert e4.start == (10, 10, 0) and e4.goal == (100, 150, 50) and len(e4.moving_obstacles) == 3


@pytest.mark.parametrize("name", ["map1", "map2"])
def test_maps_block_the_straight_line(name):
    sc = load_scenario(name)
    t = np.linspace(0, 1, 2001)[:, None]
    line = sc.start_array + t * (sc.goal_array - sc.start_array)
    assert np.any(sc.terrain_height(line[:, 0], line[:, 1]) > line[:, 2])


@pytest.mark.parametrize("name", ["env1", "env2", "env3"])
def test_envs_block_the_straight_line(name):
    sc = load_scenario(name)
    t = np.linspace(0, 1, 4001)[:, None]
    p = sc.start_array + t * (sc.goal_array - sc.start_array)
    c, r, h = sc.cylinder_arrays
    d = np.hypot(p[:, None, 0] - c[:, 0], p[:, None, 1] - c[:, 1])
    assert ((d <= r) & (p[:, None, 2] <= h)).any(axis=0).sum() >= 3


def test_moving_positions_shape_and_motion():
    sc = load_scenario("env4")
    p = sc.moving_positions(np.array([0.0, 5.0, 10.0]))
    assert p.shape == (3, 3, 3)
    assert not np.allclose(p[0], p[1])
    m = sc.moving_obstacles[0]
    assert math.isclose(p[0, 0, 0], m.center[0] + m.semi_axes[0] * math.cos(m.phase))


def _err(text: str) -> str:
    with pytest.raises(ScenarioError) as e:
        loads(text, source="bad.toml")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("bad.toml: ")
    return msg


@pytest.mark.parametrize("edit, key, words", [
    (("start = [5, 5, 5]", "start = [50, 50, 5]"), "start", "inside obstacles[0]"),
    (("goal = [90, 90, 10]", "goal = [190, 90, 10]"), "goal", "outside the bounds"),
    (("radius = 5,", "radius = -5,"), "obstacles[0].radius", "must be > 0"),
    (("name = \"t\"", "name = \"t\"\ncolour = 3"), "colour", "unknown key"),
    (("start = [5, 5, 5]", "start = [5, \"a\", 5]"), "start[1]", "expected a number"),
    (("start = [5, 5, 5]", "start = [5, nan, 5]"), "start[1]", "must be finite"),
    (("start = [5, 5, 5]", "start = [5, 5]"), "start", "list of 3"),
    (("kind = \"obstacles\"", "kind = \"sea\""), "kind", "must be"),
    (("start = [5, 5, 5]", "start = [22, 80, 2]"), "start", "radars[0]"),
    (("bounds = { x = [0, 100],", "bounds = { x = [100, 0],"), "bounds.x", "below"),
    (("home = { lat = 47.0,", "home = { lat = 97.0,"), "home.lat", "[-90, 90]"),
    (("obstacles =", "vehicle = { top_speed = 3 }\nobstacles ="), "vehicle.top_speed", "unknown key"),
    (("obstacles =", "cost = { c_punk = true }\nobstacles ="), "cost.c_punk", "expected a number"),
])
def test_validation_errors(edit, key, words):
    msg = _err(MINIMAL.replace(*edit))
    assert f": {key}: " in msg and words in msg


def test_start_under_terrain():
    text = MINIMAL.replace('kind = "obstacles"', 'kind = "terrain"') + \
        "[terrain]\npeaks = [ { center = [5, 5], height = 40, spread = [30, 30] } ]\n"
    msg = _err(text)
    assert "start:" in msg and "under the terrain" in msg


def test_missing_key_and_bad_toml():
    assert "home: missing" in _err(MINIMAL.replace("home = { lat = 47.0, lon = 8.0, alt = 400 }", ""))
    assert "invalid TOML" in _err("name = ")


def test_unknown_file():
    with pytest.raises(ScenarioError, match="no such file or bundled scenario"):
        load_scenario("/nonexistent/x.toml")
