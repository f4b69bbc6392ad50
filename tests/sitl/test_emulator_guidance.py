"""The emulator's mission guidance: line following along the 3D leg, timed as the fleet
plan's time parameterisation, and terrain contact in flight counted as a collision."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from missions.convert import flown_path, path_to_mission
from missions.scenarios import load_scenario
from planners.scenario import VehicleLimits
from sitl.emulator.config import EmulatorConfig, config_for_scenario
from sitl.emulator.emulator import SIM_STEP_S, Emulator
from sitl.emulator.flight import Vehicle
from sitl.emulator.mission import MissionServer
from sitl.emulator.models import LineFollowing, corner_speed
from sitl.emulator.world import World
from sitl.trajectory import _corner_speeds, time_parameterize


@pytest.fixture(scope="module")
def map1():
    return load_scenario("map1")


def _distance_to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    u = b - a
    s = float(np.clip(np.dot(p - a, u) / np.dot(u, u), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + s * u)))


def _fly(sc, path, *, config=None, max_s=600.0, until=None, launch_s=0.0):
    """Fly ``path``'s upload mission on an Emulator of ``sc``, armed and started at
    ``launch_s``, until it disarms (or ``until(vehicle)``): (emulator, mission, samples
    [(t, pos)] from launch, reached {seq: t})."""
    mission = path_to_mission(sc, path)
    emu = Emulator(config or config_for_scenario(sc), ["udpin:127.0.0.1:0"], scenario=sc)
    v = emu.vehicle
    emu.missions.stores[0] = mission.items
    emu.missions.generation += 1
    while v.t < launch_s - 1e-9:
        emu.step_sim(SIM_STEP_S)
    assert v.arm() == 0 and v.start_mission(0) == 0
    samples, reached = [], {}
    while v.armed and v.t < max_s and not (until is not None and until(v)):
        emu.step_sim(SIM_STEP_S)
        samples.append((v.t, v.pos.copy()))
        for ev in v.events:
            if ev.kind == "reached":
                reached[ev.seq] = v.t
        v.events.clear()
    assert until is not None or not v.armed, f"still flying after {max_s} s at {v.pos}"
    return emu, mission, samples, reached


def _timing_offsets(sc, path, **kw):
    """Fly ``path`` launched when its reference departs (the fleet's launch rule): (the
    time the vehicle passes closest to each waypoint of the path as flown minus the time
    the reference does (s); largest distance from the flown polyline (m); collisions)."""
    mission = path_to_mission(sc, path)
    flown = flown_path(sc, mission)
    ref = time_parameterize(flown, sc.vehicle, 0.02)
    emu, mission, samples, _ = _fly(sc, path, launch_s=float(ref.waypoint_times[0]), **kw)
    t = np.array([s for s, _ in samples])
    pos = np.array([p for _, p in samples])
    offsets = [t[np.argmin(np.linalg.norm(pos - w, axis=1))] - ref.t[np.argmin(np.linalg.norm(ref.pos - w, axis=1))]
               for w in flown[1:-1]]
    off = [min(_distance_to_segment(p, a, b) for a, b in zip(flown[:-1], flown[1:], strict=True)) for p in pos[::25]]
    assert emu.world is not None
    return np.array(offsets), max(off), emu.world.collisions


def test_a_steep_leg_is_flown_along_the_line_within_the_climb_rate(map1):
    """80 m up over 40 m across: the vehicle follows the 3D leg, slower along it, instead of
    flying across at cruise speed and climbing at the climb rate (20 m below the leg)."""
    path = np.array([[10.0, 10.0, 10.0], [50.0, 10.0, 90.0], [90.0, 10.0, 90.0]])
    sc = replace(map1, terrain=None, kind="obstacles", obstacles=(), start=tuple(path[0]))
    _, _, samples, reached = _fly(sc, path, until=lambda v: v.missions.current > 2)  # waypoint 1 reached
    t = np.array([s for s, _ in samples])
    pos = np.array([p for _, p in samples])
    on_leg = (t > 5.0) & (t < reached[2])  # the takeoff done, until waypoint 1 is reached
    off = max(_distance_to_segment(p, path[0], path[1]) for p in pos[on_leg])
    assert off < 1.0, f"{off:.1f} m off the climbing leg"
    climb = np.diff(pos[on_leg, 2]) / np.diff(t[on_leg])
    assert float(climb.max()) <= sc.vehicle.climb_rate_mps * 1.05


def test_flown_timing_agrees_with_the_time_parameterisation(map1):
    """Corners, climbs and descents: the vehicle passes every waypoint within 1 s of when
    the fleet plan's timing (the reference of the path as flown) does, and stays within
    2 m of its path."""
    path = np.array([[10.0, 10.0, 10.0], [80.0, 10.0, 40.0], [80.0, 80.0, 20.0], [20.0, 100.0, 50.0],
                     [25.0, 105.0, 50.0], [20.0, 20.0, 10.0]])
    sc = replace(map1, terrain=None, kind="obstacles", obstacles=(), start=tuple(path[0]))
    offsets, off, _ = _timing_offsets(sc, path)
    assert np.abs(offsets).max() < 1.0, f"flown minus planned (s): {np.round(offsets, 1)}"
    assert off < 2.0


@pytest.mark.slow
def test_a_mountain_crossing_keeps_the_planned_timing(map1):
    """map1's 900 m ridge, 60 m above the terrain at 14 waypoints (the bench fleet's case:
    the straight-at-the-waypoint guidance ran up to 55 s ahead and 20 m under the legs)."""
    xy = np.column_stack([np.linspace(1.0, 600.0, 14), np.linspace(1.0, 450.0, 14)])
    path = np.column_stack([xy, map1.terrain_height(xy[:, 0], xy[:, 1]) + 60.0])
    path[0, 2] = map1.start[2]
    offsets, off, collisions = _timing_offsets(map1, path, max_s=1200.0)
    # within the fleet plan's 2 s timing tolerance (planners.fleet.FleetParams)
    assert np.abs(offsets).max() < 1.5, f"flown minus planned (s): {np.round(offsets, 1)}"
    assert off < 2.0 and collisions == 0


def test_corner_speed_is_the_time_parameterisations():
    limits = VehicleLimits()
    g = LineFollowing()
    a = g.accel_share * limits.max_accel_mps2
    rng = np.random.default_rng(3)
    for _ in range(50):
        u = rng.normal(size=(2, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        caps = rng.uniform(1.0, 6.0, size=2)
        want = _corner_speeds(u, caps, a, g.smoothing_s, limits, True)[1]
        assert corner_speed(u[0], u[1], float(caps.min()), limits, g) == pytest.approx(want)


def test_terrain_contact_in_flight_is_a_collision_once_per_contact(map1):
    w = World(map1, map1.home)
    p = np.array([400.0, 300.0, 650.0])
    for _ in range(10):
        w.step(SIM_STEP_S, p, armed=True, height_m=0.0, terrain_contact=True)
    assert w.collisions == 1 and w.incidents[0].what == "terrain"
    w.step(SIM_STEP_S, p + [0, 0, 5], armed=True, height_m=5.0)
    w.step(SIM_STEP_S, p, armed=True, height_m=0.0, terrain_contact=True)
    assert w.collisions == 2
    w.step(SIM_STEP_S, p, armed=False, height_m=0.0, terrain_contact=False)
    assert w.collisions == 2


def _mountain_launch(map1):
    """A launch on map1's valley floor at (100, 300): (config, scenario, a leg into the
    mountain 350 m east (650 m high there) from 10 m to 40 m over the launch point, a leg
    over the valley floor)."""
    cfg = config_for_scenario(map1, launch_xy=(100.0, 300.0))
    ground = float(map1.terrain_height(100.0, 300.0))
    sc = replace(map1, start=(100.0, 300.0, ground + 10.0))
    into = np.array([[100.0, 300.0, ground + 10.0], [450.0, 300.0, ground + 40.0]])
    over = np.array([[100.0, 300.0, ground + 10.0], [100.0, 150.0, ground + 20.0]])
    return cfg, sc, into, over


def test_a_leg_into_a_mountainside_is_a_collision_and_takeoff_and_landing_are_not(map1):
    cfg, sc, into, over = _mountain_launch(map1)
    emu, *_ = _fly(sc, into, config=cfg, until=lambda v: v.terrain_contact)
    emu.step_sim(SIM_STEP_S)
    assert emu.world is not None and emu.world.collisions == 1
    assert {i.what for i in emu.world.incidents if i.kind == "collision"} == {"terrain"}
    # the same launch, over the valley floor instead: takeoff and landing touch the ground,
    # no collision, and the landing's disarm is not a crash
    emu, *_ = _fly(sc, over, config=cfg)
    assert emu.world is not None and emu.world.collisions == 0
    assert not emu.vehicle.armed and not emu.vehicle.crashed


def test_a_vehicle_held_against_a_mountainside_disarms_as_a_crash_after_the_crash_check_time(map1):
    # ArduCopter's crash check: 2 s of terrain contact in flight -> "Crash: Disarming" (EMERGENCY)
    from pymavlink.dialects.v20 import common as mav

    cfg, sc, into, _ = _mountain_launch(map1)
    emu, *_ = _fly(sc, into, config=cfg, until=lambda v: v.terrain_contact)
    v, t_contact, texts = emu.vehicle, emu.vehicle.t, []
    while v.armed and v.t < t_contact + 10.0:
        emu.step_sim(SIM_STEP_S)
        texts += [(ev.severity, ev.text) for ev in v.events if ev.kind == "text"]
        v.events.clear()
    assert not v.armed and v.crashed
    assert v.t - t_contact == pytest.approx(cfg.crash_disarm_s, abs=0.1)  # contact held throughout
    assert (mav.MAV_SEVERITY_EMERGENCY, "Crash: Disarming") in texts
    assert emu.world is not None and emu.world.collisions == 1  # one contact, one collision
    assert v.arm() == 0 and not v.crashed  # re-armed on the ground, the flag is cleared


def test_a_vehicle_on_the_ground_at_its_launch_point_is_not_in_terrain_contact():
    v = Vehicle(EmulatorConfig(), MissionServer())
    assert v.arm() == 0
    assert v.on_ground and not v.terrain_contact
    v.pos[:2] = [30.0, 0.0]  # armed on the ground away from the launch point, not landing
    assert v.terrain_contact
    v.landing = True
    assert not v.terrain_contact
