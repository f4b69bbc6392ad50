"""The emulator's world: timed zones, moving obstacles as ADS-B traffic, collision counts."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from missions.convert import geodetic_to_enu
from missions.scenarios import load_scenario
from planners.scenario import TimedZone
from sitl.emulator.world import ICAO_BASE, World, zone_text

STEP = 0.02


def _texts(msgs) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def test_a_zone_is_announced_only_once_it_appears_and_counted_only_then():
    sc = load_scenario("env3-popup")
    zone = sc.timed_zones[0]
    w = World(sc, sc.home)
    inside = np.array([zone.center[0], zone.center[1], 20.0])
    now = 0.0
    # armed, hovering inside the zone's footprint before the zone exists: nothing
    while w.t < zone.appear_s - 0.1:
        w.step(STEP, inside, armed=True, height_m=20.0)
        now += STEP
        assert not any(t.startswith("zone") for t in _texts(w.due(now)))
    assert w.collisions == 0 and not w.log
    while w.t < zone.appear_s + 0.1:
        w.step(STEP, inside, armed=True, height_m=20.0)
        now += STEP
        got = [t for t in _texts(w.due(now)) if t.startswith("zone")]
        if got:
            break
    assert got and got[0].startswith("zone 1 on cyl ")
    assert w.collisions == 1  # one entry, however many steps inside
    for _ in range(20):
        w.step(STEP, inside, armed=True, height_m=20.0)
    assert w.collisions == 1
    assert [p.what for p in w.log] == ["zone on"] and w.log[0].world_s >= zone.appear_s


def test_zone_text_round_trips_within_its_rounding_and_fits_a_statustext():
    from groundstation.replan.knowledge import parse_zone

    sc = load_scenario("map1-popup")
    z = sc.timed_zones[0]
    text = zone_text(7, z, sc.home)
    assert len(text) <= 50
    ident, got = parse_zone(text, sc.home)
    assert ident == 7 and got is not None and got.kind == "radar"
    assert np.allclose(got.center, z.center, atol=0.2) and z.radius <= got.radius <= z.radius + 0.1
    wide = TimedZone(kind="cylinder", center=(-400.0, 300.0, 0.0), radius=12.34, height=61.0)
    _, cyl = parse_zone(zone_text(123, wide, sc.home), sc.home)
    assert cyl is not None and cyl.kind == "cylinder" and abs(cyl.height - 61.0) < 0.06
    assert parse_zone("zone 3 off", sc.home) == (3, None)


def test_traffic_reports_what_a_receiver_would():
    sc = load_scenario("env4")
    w = World(sc, sc.home)
    pos0 = np.array([10.0, 10.0, 0.0])
    for _ in range(250):  # 5 s of flight
        w.step(STEP, pos0, armed=True, height_m=0.0)
    msgs = [m for m in w.due(0.0) if m.get_type() == "ADSB_VEHICLE"]
    assert len(msgs) == len(sc.moving_obstacles)
    centres, vel = w.moving_state()
    for i, m in enumerate(msgs):
        assert m.ICAO_address == ICAO_BASE + i
        assert m.altitude_type == mav.ADSB_ALTITUDE_TYPE_GEOMETRIC
        assert m.flags & mav.ADSB_FLAGS_VALID_VELOCITY and m.flags & mav.ADSB_FLAGS_VALID_COORDS
        p = geodetic_to_enu(sc.home, m.lat / 1e7, m.lon / 1e7, m.altitude / 1000).reshape(3)
        assert np.allclose(p, centres[i], atol=0.05)
        assert math.isclose(m.hor_velocity / 100, math.hypot(vel[i, 0], vel[i, 1]), abs_tol=0.02)
        assert math.isclose(m.ver_velocity / 100, vel[i, 2], abs_tol=0.02)
        hdg = math.degrees(math.atan2(vel[i, 0], vel[i, 1])) % 360
        assert abs((m.heading / 100 - hdg + 180) % 360 - 180) < 0.05
    # a vehicle at an obstacle's centre collides; one just outside its sphere plus the
    # clearance does not, one inside the clearance is a violation
    c, r = centres[0], sc.moving_radii[0]
    w.step(0.0, c, armed=True, height_m=10.0)
    assert w.collisions == 1
    out = c + np.array([r + 0.5, 0.0, 0.0])
    w.step(0.0, out, armed=True, height_m=10.0)
    assert w.collisions == 1 and w.violations == 1
    w.step(0.0, c + np.array([r + 5.0, 0.0, 0.0]), armed=True, height_m=10.0)
    assert w.violations == 1
