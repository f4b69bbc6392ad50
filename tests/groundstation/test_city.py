"""The bundled WGS84 city end to end through the CLI: import, plan with the default
obstacle planner, export, the round trip to lat/lon, the fence, and the gate's refusal of
a leg through a building (evaluate and fly name the leg and the building)."""

from __future__ import annotations

import json
import sys
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pymap3d
import pytest

from groundstation.cli.app import main
from missions import formats
from missions.items import Cmd
from missions.scenarios import load_scenario

CITY_TOML = tomllib.loads((resources.files("missions") / "data" / "city.toml").read_text())


def cli(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "argv", ["uavplan", *args])
    with pytest.raises(SystemExit) as e:
        main()
    out = capsys.readouterr()
    return int(e.value.code or 0), out.out, out.err


def _on_polyline(p: np.ndarray, path: np.ndarray) -> float:
    """Distance of point p (3,) to the polyline path (n, 3)."""
    a, b = path[:-1], path[1:]
    d = b - a
    t = np.clip(((p - a) * d).sum(1) / np.maximum((d * d).sum(1), 1e-12), 0, 1)
    return float(np.linalg.norm(a + t[:, None] * d - p, axis=1).min())


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """``uavplan plan city`` (default planner) and ``export`` to a .plan, once."""
    mp = pytest.MonkeyPatch()
    d = tmp_path_factory.mktemp("city")
    out = {}
    for args in (["plan", "city", "--seed", "3", "--out", str(d / "city.json"), "--json"],
                 ["export", str(d / "city.json"), "--out", str(d / "city.plan"), "--frame", "amsl"]):
        mp.setattr(sys, "argv", ["uavplan", *args])
        with pytest.raises(SystemExit) as e:
            main()
        out[args[0]] = e.value.code
    mp.undo()
    return d, out


def test_plan_city_with_the_default_planner_is_exact(planned):
    d, codes = planned
    assert codes == {"plan": 0, "export": 0}
    doc = json.loads((d / "city.json").read_text())
    assert doc["planner"] == "fpapf" and doc["status"] == "exact", doc.get("status")


def test_wgs84_round_trip_waypoints_lie_on_the_planned_path(planned):
    d, _ = planned
    path = np.asarray(json.loads((d / "city.json").read_text())["waypoints"], dtype=float)
    mission = formats.loads((d / "city.plan").read_text(), "plan")
    home = CITY_TOML["home"]
    nav = [it for it in mission.items if it.command == Cmd.NAV_WAYPOINT]
    assert len(nav) >= 2
    # the items' lat/lon/alt AMSL back to the city's frame by pymap3d alone (altitude is
    # not bent by the curvature: the project's convention, missions.convert)
    worst = 0.0
    for it in nav:
        e, n, _ = pymap3d.geodetic2enu(it.x, it.y, home["alt"], home["lat"], home["lon"], home["alt"])
        worst = max(worst, _on_polyline(np.array([e, n, it.z - home["alt"]]), path))
    assert worst <= 0.5, worst
    # and the last waypoint is the goal the file gives in lat/lon, 20 m above the ground
    glat, glon, galt = CITY_TOML["goal"]
    e, n, _ = pymap3d.geodetic2enu(nav[-1].x, nav[-1].y, home["alt"], glat, glon, home["alt"])
    assert np.hypot(e, n) <= 0.5 and abs(nav[-1].z - (home["alt"] + galt)) <= 0.5


def test_fence_excludes_the_buildings_the_route_does_not_overfly(planned):
    from missions.fence import fence_items

    d, _ = planned
    mission = formats.loads((d / "city.plan").read_text(), "plan")
    polys = [it for it in mission.fence if it.command == Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION]
    sc = load_scenario("city")
    path = np.asarray(json.loads((d / "city.json").read_text())["waypoints"], dtype=float)
    over = fence_items(sc, path=path).overflown_polygons
    runs, i = 0, 0
    while i < len(polys):  # runs of param1 vertices, one per footprint
        i += int(polys[i].param1)
        runs += 1
    assert i == len(polys) and runs == 35 - len(over) >= 25
    # only buildings lower than the route are overflown (a fence column would be breached)
    assert all(i < len(sc.prisms) and sc.prisms[i].zmax < path[:, 2].max() for i in over)
    high = fence_items(sc, path=np.array([sc.start, [250.0, 160.0, 60.0], sc.goal])).overflown_polygons
    assert 34 in high  # a route over the helipad: its zone has no fence column


def _through_building(tmp_path: Path) -> tuple[Path, str]:
    """A path file up the street west of block C3, then leg 2 east through it at 20 m (its
    roof is higher)."""
    from missions import pathfile

    sc = load_scenario("city")
    i = next(k for k, p in enumerate(sc.prisms) if p.name == "block C3")
    c = np.mean(sc.prisms[i].vertices, axis=0)
    assert sc.prisms[i].zmax > 25
    wp = np.array([sc.start, [c[0] - 30.0, -10.0, 20.0], [c[0] - 30.0, c[1], 20.0], [c[0] + 30.0, c[1], 20.0],
                   sc.goal])
    f = tmp_path / "through.json"
    f.write_text(pathfile.dumps(pathfile.PathDoc(waypoints=wp, scenario="city", planner="test", status="exact")))
    return f, f"leg 2 passes through building {i} ('block C3')"


def test_evaluate_and_fly_name_the_leg_through_the_building(tmp_path, monkeypatch, capsys):
    f, fragment = _through_building(tmp_path)
    code, _, err = cli(monkeypatch, capsys, "evaluate", "city", str(f), "--strict")
    assert code == 1 and fragment in err and len(err.strip().splitlines()) == 1, err
    code, _, err = cli(monkeypatch, capsys, "export", str(f), "--out", str(tmp_path / "t.waypoints"))
    assert code == 0, err
    code, _, err = cli(monkeypatch, capsys, "fly", str(tmp_path / "t.waypoints"), "--scenario", "city",
                       "--speedup", "10")
    errors = [ln for ln in err.splitlines() if ln.startswith("error: ")]
    assert code == 1 and len(errors) == 1 and "refused to upload" in errors[0] and fragment in errors[0], err


def test_import_geojson_cli_bad_geometry_exit_2_no_file(tmp_path, monkeypatch, capsys):
    city = json.loads((resources.files("missions") / "data" / "city.geojson").read_text())
    ring = city["features"][4]["geometry"]["coordinates"][0]
    ring[1], ring[2] = ring[2], ring[1]  # a bow tie
    bad = tmp_path / "bad.geojson"
    bad.write_text(json.dumps(city))
    out = tmp_path / "bad.toml"
    code, _, err = cli(monkeypatch, capsys, "import", str(bad), "--out", str(out))
    assert code == 2 and not out.exists(), err
    assert err.count("\n") == 1 and "features[4] ('block A5'): polygon is not valid: self-intersecting" in err
    good = tmp_path / "good.toml"
    code, stdout, err = cli(monkeypatch, capsys, "import", str(resources.files("missions") / "data" / "city.geojson"),
                            "--out", str(good), "--home-alt", "410")
    assert code == 0 and "34 buildings, 1 no-fly zones" in stdout, err
    assert load_scenario(str(good)).prisms == load_scenario("city").prisms


def test_emulator_world_counts_a_building_as_a_solid():
    from sitl.emulator.world import World

    sc = load_scenario("city")
    world = World(sc, sc.home)
    c = np.mean(sc.prisms[3].vertices, axis=0)
    inside, street = np.array([c[0], c[1], 10.0]), np.array([-10.0, -10.0, 10.0])
    assert world.clearances(inside)[0] <= 0.0
    assert world.clearances(street)[0] == pytest.approx(float(np.hypot(*(np.array(sc.prisms[0].vertices[0])
                                                                        - street[:2]))), abs=0.5)
