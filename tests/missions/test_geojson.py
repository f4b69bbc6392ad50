"""GeoJSON import (missions.geojson), prism/zone scenario keys and WGS84 scenarios."""

from __future__ import annotations

import copy
import json
import math
from importlib import resources

import numpy as np
import pymap3d
import pytest

from missions import geojson
from missions.scenarios import ScenarioError, loads, scenario_from_dict

CITY = json.loads((resources.files("missions") / "data" / "city.geojson").read_text())


def _square(lon: float, lat: float, d: float = 2e-4) -> list[list[float]]:
    return [[lon, lat], [lon + d, lat], [lon + d, lat + d], [lon, lat + d], [lon, lat]]


def _fc(*features) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


def _feature(ring, **props) -> dict:
    return {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": [ring]}}


def test_bundled_city_imports_buildings_and_zone_layers():
    doc = geojson.scenario_document(CITY, geojson.ImportOptions(name="c"))
    sc = scenario_from_dict(doc)
    assert len(sc.prisms) == 34 and len(sc.no_fly_zones) == 1
    assert sc.no_fly_zones[0].name == "hospital helipad" and sc.no_fly_zones[0].zmax == 120.0
    assert any(p.holes for p in sc.prisms)  # the courtyard block
    heights = {f["properties"]["name"]: f["properties"]["height"] for f in CITY["features"][:-1]}
    assert {p.name: p.zmax for p in sc.prisms} == heights and all(p.zmin == 0 for p in sc.prisms)
    # a vertex lands where pymap3d puts it in the scenario's frame
    lon, lat = CITY["features"][0]["geometry"]["coordinates"][0][0]
    e, n, _ = pymap3d.geodetic2enu(lat, lon, sc.home.alt, sc.home.lat, sc.home.lon, sc.home.alt)
    assert np.allclose(sc.prisms[0].vertices[0], (e, n), atol=1e-6)
    assert sc.start == (0.0, 0.0, 20.0)


@pytest.mark.parametrize("case, fragment", [
    ("bowtie", "features[0] ('bad'): polygon is not valid: self-intersecting near"),
    ("open", "features[0] ('bad'): exterior ring is open"),
    ("short", "features[0] ('bad'): exterior ring has 3 positions"),
    ("no_height", "features[0] ('bad'): no 'height' property"),
    ("bad_height", "features[0] ('bad'): height 'tall' is not a positive number"),
    ("point", "features[0] ('bad'): geometry 'Point' is not a Polygon or MultiPolygon"),
    ("hole_outside", "features[0] ('bad'): polygon is not valid: hole lies outside shell"),
    ("crs", "crs 'EPSG:2056' is not WGS84"),
])
def test_bad_geometry_one_clear_line(case, fragment):
    ring = _square(8.5, 47.4)
    f = _feature(ring, name="bad", height=10)
    doc = _fc(f)
    if case == "bowtie":
        f["geometry"]["coordinates"] = [[[8.5, 47.4], [8.5002, 47.4002], [8.5002, 47.4], [8.5, 47.4002], [8.5, 47.4]]]
    elif case == "open":
        f["geometry"]["coordinates"] = [ring[:-1]]
    elif case == "short":
        f["geometry"]["coordinates"] = [ring[:2] + ring[:1]]
    elif case == "no_height":
        del f["properties"]["height"]
    elif case == "bad_height":
        f["properties"]["height"] = "tall"
    elif case == "point":
        f["geometry"] = {"type": "Point", "coordinates": [8.5, 47.4]}
    elif case == "hole_outside":
        f["geometry"]["coordinates"] = [ring, _square(8.51, 47.41, 1e-5)]
    elif case == "crs":
        doc["crs"] = {"type": "name", "properties": {"name": "EPSG:2056"}}
    with pytest.raises(geojson.GeoJSONError) as e:
        geojson.loads(json.dumps(doc))
    msg = str(e.value)
    assert fragment in msg and "\n" not in msg, msg


def test_height_property_strings_multipolygons_and_zone_bands():
    parts = [[_square(8.5, 47.4)], [_square(8.501, 47.4)]]
    doc = _fc({"type": "Feature", "properties": {"name": "twin", "building:height": "12.5 m"},
               "geometry": {"type": "MultiPolygon", "coordinates": parts}},
              _feature(_square(8.5, 47.401), layer="no_fly", zmin=30, name="z"),
              _feature(_square(8.5005, 47.4), **{"building:height": 20, "min_height": 8}))
    sc = scenario_from_dict(geojson.loads(json.dumps(doc), geojson.ImportOptions(height_property="building:height")))
    assert [(p.name, p.zmin, p.zmax) for p in sc.prisms] == [("twin", 0.0, 12.5), ("twin", 0.0, 12.5),
                                                             ("", 8.0, 20.0)]
    z = sc.no_fly_zones[0]
    assert z.zmin == 30.0 and math.isinf(z.zmax)


LOCAL = """
name = "t"
kind = "obstacles"
bounds = { x = [0, 100], y = [0, 100], z = [0, 50] }
start = [5, 5, 10]
goal = [95, 95, 10]
home = { lat = 47.0, lon = 8.0, alt = 400 }
"""


@pytest.mark.parametrize("extra, fragment", [
    ("[[prisms]]\nvertices = [[10, 10], [20, 20], [20, 10], [10, 20]]\nheight = 5",
     "prisms[0].vertices: self-intersecting near (15, 15)"),
    ("[[prisms]]\nvertices = [[10, 10], [20, 10], [20, 20]]", "prisms[0].height: missing"),
    ("[[prisms]]\nvertices = [[10, 10], [20, 10]]\nheight = 5", "prisms[0].vertices: expected a list of at least 3"),
    ("[[prisms]]\nvertices = [[0, 0], [20, 0], [20, 20], [0, 20]]\nheight = 15", "start: [5.0, 5.0, 10.0] is inside prisms[0]"),
    ("[[no_fly_zones]]\nvertices = [[90, 90], [99, 90], [99, 99]]\nzmin = 20\nzmax = 10", "no_fly_zones[0]: zmin 20 must be below zmax 10"),
    ("altitude_reference = \"agl\"", "altitude_reference: applies to frame = 'wgs84' only"),
])
def test_scenario_polygon_keys_are_checked(extra, fragment):
    with pytest.raises(ScenarioError) as e:
        loads(extra + "\n" + LOCAL if extra.startswith("alt") else LOCAL + extra, source="s.toml")
    assert fragment in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_prism_and_zone_round_trip_through_toml():
    from missions.scenarios import dumps

    sc = loads(LOCAL + """
[[prisms]]
name = "b"
vertices = [[30, 30], [40, 30], [40, 40], [30, 40], [30, 30]]
holes = [[[33, 33], [37, 33], [37, 37], [33, 37]]]
zmin = 2
zmax = 12
[[no_fly_zones]]
vertices = [[60, 60], [80, 60], [70, 80]]
zmax = 40
""")
    assert sc.prisms[0].vertices == ((30, 30), (40, 30), (40, 40), (30, 40))  # closing vertex dropped
    again = loads(dumps(sc))
    assert again.prisms == sc.prisms and again.no_fly_zones == sc.no_fly_zones


WGS = """
name = "w"
kind = "obstacles"
frame = "wgs84"
altitude_reference = "{ref}"
home = {{ lat = 47.4, lon = 8.5, alt = 400 }}
bounds = {{ lat = [47.399, 47.402], lon = [8.499, 8.503], alt = [{lo}, {hi}] }}
start = [47.4, 8.5, {alt}]
goal = [47.4015, 8.5025, {alt}]
[[prisms]]
vertices = [[47.4005, 8.501], [47.4005, 8.5012], [47.4007, 8.5012], [47.4007, 8.501]]
height = 30
[[no_fly_zones]]
vertices = [[47.401, 8.500], [47.401, 8.501], [47.4012, 8.5005]]
zmin = {zlo}
"""


def test_wgs84_amsl_and_agl_give_the_same_local_scenario():
    agl = loads(WGS.format(ref="agl", lo=0, hi=120, alt=25, zlo=50))
    amsl = loads(WGS.format(ref="amsl", lo=400, hi=520, alt=425, zlo=450))
    for sc in (agl, amsl):
        assert sc.start == pytest.approx((0.0, 0.0, 25.0)) and sc.bounds.z == pytest.approx((0.0, 120.0))
        assert sc.prisms[0].zmax == 30.0 and sc.no_fly_zones[0].zmin == pytest.approx(50.0)
        e, n, _ = pymap3d.geodetic2enu(47.4015, 8.5025, 400, 47.4, 8.5, 400)
        assert sc.goal[:2] == pytest.approx((e, n), abs=1e-6)
        lat, lon = 47.4005, 8.501
        e, n, _ = pymap3d.geodetic2enu(lat, lon, 400, 47.4, 8.5, 400)
        assert sc.prisms[0].vertices[0] == pytest.approx((e, n), abs=1e-6)
        assert sc.bounds.x[0] < 0 < sc.goal[0] < sc.bounds.x[1]
    with pytest.raises(ScenarioError, match=r"start\[0\]|start: latitude"):
        loads(WGS.format(ref="agl", lo=0, hi=120, alt=25, zlo=50).replace("start = [47.4,", "start = [147.4,"))


def test_wgs84_refuses_local_only_keys():
    text = WGS.format(ref="agl", lo=0, hi=120, alt=25, zlo=50)
    doc = copy.deepcopy(__import__("tomllib").loads(text))
    doc["moving_obstacles"] = []
    with pytest.raises(ScenarioError, match="moving_obstacles: not supported in a wgs84 scenario"):
        scenario_from_dict(doc)


def test_wgs84_agl_follows_the_terrain():
    text = WGS.format(ref="agl", lo=0, hi=300, alt=25, zlo=50) + """
[terrain]
peaks = [{ center = [0, 0], height = 40, spread = [200, 200] }]
"""
    sc = loads(text)
    ground = float(sc.terrain_height(0.0, 0.0))
    assert ground == pytest.approx(40.0) and sc.start[2] == pytest.approx(ground + 25.0)
    g = sc.terrain_height(*np.asarray(sc.prisms[0].vertices).T)
    assert sc.prisms[0].zmin == pytest.approx(g.min()) and sc.prisms[0].zmax == pytest.approx(g.max() + 30.0)
    assert sc.goal[2] == pytest.approx(float(sc.terrain_height(*sc.goal[:2])) + 25.0)


def test_too_detailed_footprints_are_refused_before_any_array():
    from planners.prisms import MAX_PADDED_EDGES

    n = MAX_PADDED_EDGES // 10_000 + 1  # with one ring of the most vertices a ring may have
    tiny = "\n".join(f"[[no_fly_zones]]\nvertices = [[{10 + i % 80}, 50], [{11 + i % 80}, 50], [{10 + i % 80}, 51]]"
                     for i in range(n - 1))
    t = np.linspace(0, 2 * np.pi, 10_000, endpoint=False)
    ring = ", ".join(f"[{50 + 5 * np.cos(a):.6f}, {20 + 5 * np.sin(a):.6f}]" for a in t)
    with pytest.raises(ScenarioError, match="padded edges allowed"):
        loads(LOCAL + tiny + f"\n[[prisms]]\nvertices = [{ring}]\nheight = 5\n")
