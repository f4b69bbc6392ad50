"""The console's state model fed pymavlink messages directly: no terminal, no socket."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.console_state import AlarmLimits, ConsoleState, fmt_duration
from groundstation.pipeline import build, opening
from missions.convert import enu_to_geodetic
from missions.mavlink import custom_mode, deg_to_e7

ENC = mavlink.MAVLink(None)
PX4 = mavlink.MAV_AUTOPILOT_PX4


def heartbeat(mode: str = "mission", armed: bool = True, status: int = mavlink.MAV_STATE_ACTIVE):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return ENC.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, PX4, base, custom_mode(PX4, mode), status)


def position(sc, local, boot_ms: int, vel_enu=(0.0, 0.0, 0.0)):
    lat, lon, alt = (float(c) for c in enu_to_geodetic(sc.home, np.asarray(local, dtype=float)))
    e, n, u = vel_enu
    return ENC.global_position_int_encode(boot_ms, deg_to_e7(lat), deg_to_e7(lon), int(round(alt * 1000)),
                                          int(round(local[2] * 1000)), int(n * 100), int(e * 100), int(-u * 100),
                                          9000)


def landed(state: int = mavlink.MAV_LANDED_STATE_IN_AIR):
    return ENC.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, state)


def battery(pct: int, mv: int = 15800):
    return ENC.sys_status_encode(0, 0, 0, 100, mv, 1500, pct, 0, 0, 0, 0, 0, 0)


def text(s: str, severity: int = mavlink.MAV_SEVERITY_INFO):
    return ENC.statustext_encode(severity, s.encode())


def flying(sc, local, *, t: float = 0.0, boot_ms: int = 10_000, pct: int = 80) -> ConsoleState:
    st = ConsoleState(sc)
    for m in (heartbeat(), landed(), battery(pct), position(sc, local, boot_ms)):
        st.feed(m, now=t)
    return st


def test_mode_armed_speed_climb_heading_gps_from_their_messages():
    sc = opening.load_scenario("env3")
    st = ConsoleState(sc)
    assert not st.snapshot(now=0.0).link_ok  # nothing heard yet
    st.feed(heartbeat("hold", armed=False), now=0.0)
    s = st.snapshot(now=0.1)
    assert (s.mode, s.armed, s.link_ok) == ("HOLD", False, True)
    st.feed(ENC.vfr_hud_encode(4.5, 4.0, 271, 50, 500.0, -1.25), now=0.2)
    st.feed(ENC.gps_raw_int_encode(0, mavlink.GPS_FIX_TYPE_3D_FIX, 0, 0, 0, 80, 120, 400, 0, 14), now=0.2)
    s = st.snapshot(now=0.3)
    assert (s.ground_speed_mps, s.climb_mps, s.heading_deg) == (4.0, -1.25, 271.0)
    assert (s.gps_fix, s.satellites, s.hdop) == ("3D", 14, 0.8)
    assert s.data_age_s == pytest.approx(0.1)


def test_agl_is_the_terrain_clearance_under_the_vehicle():
    sc = opening.load_scenario("map1")
    p = np.array([400.0, 300.0, 350.0])
    st = flying(sc, p)
    s = st.snapshot(now=0.5)
    ground = float(sc.terrain_height(p[0], p[1]))
    assert s.agl_m == pytest.approx(p[2] - ground, abs=0.05)
    assert s.amsl_m == pytest.approx(sc.home.alt + p[2], abs=0.01)
    assert s.local == pytest.approx(tuple(p), abs=0.05)
    assert ground > 10  # the test means something: the ground is not at the datum


def test_link_loss_alarm_within_the_timeout_then_cleared_by_a_message():
    sc = opening.load_scenario("env3")
    st = flying(sc, [50.0, 50.0, 20.0], t=100.0)
    assert [a.key for a in st.snapshot(now=101.0).alarms] == []
    s = st.snapshot(now=102.5)
    assert not s.link_ok and [a.key for a in s.alarms] == ["link"] and "LINK LOST" in s.alarms[0].text
    st.feed(heartbeat(), now=103.0)
    assert st.snapshot(now=103.1).link_ok and not st.snapshot(now=103.1).alarms


def test_a_dismissed_alarm_stays_quiet_until_it_clears_and_comes_back():
    sc = opening.load_scenario("env3")
    st = flying(sc, [50.0, 50.0, 20.0], t=0.0)
    assert [a.key for a in st.snapshot(now=3.0).alarms] == ["link"]
    assert st.dismiss("link") == ["link"]
    assert st.snapshot(now=4.0).alarms == () and not st.snapshot(now=4.0).link_ok
    st.feed(heartbeat(), now=5.0)
    st.snapshot(now=5.0)  # the condition cleared
    assert [a.key for a in st.snapshot(now=8.0).alarms] == ["link"]  # and sounds again


def test_failsafe_fence_and_low_battery_alarms():
    sc = opening.load_scenario("env3")
    st = flying(sc, [60.0, 100.0, 20.0], pct=15)
    keys = [a.key for a in st.snapshot(now=0.5).alarms]
    assert keys == ["battery"]
    st.feed(text("failsafe: battery low, returning to launch", mavlink.MAV_SEVERITY_CRITICAL), now=0.6)
    st.feed(text("geofence breached: polygon 0", mavlink.MAV_SEVERITY_CRITICAL), now=0.6)
    alarms = st.snapshot(now=0.7).alarms
    assert [a.key for a in alarms] == ["failsafe", "fence", "battery"]
    assert "returning to launch" in alarms[0].text
    st.dismiss()
    assert st.snapshot(now=0.8).alarms == ()
    # landed and disarmed: the episode is over
    for m in (heartbeat(armed=False), landed(mavlink.MAV_LANDED_STATE_ON_GROUND)):
        st.feed(m, now=1.0)
    assert st.snapshot(now=1.1).alarms == ()


def test_fence_of_the_uploaded_mission_alarms_outside_it():
    sc = opening.load_scenario("env3")
    path = np.array([sc.start, [100.0, 60.0, 15.0], sc.goal])
    mission = build.build_mission(sc, path, build.BuildOptions()).mission
    assert mission.fence, "the pipeline builds a fence"
    st = flying(sc, [100.0, 60.0, 15.0])
    st.set_mission(mission)
    assert "fence" not in [a.key for a in st.snapshot(now=0.1).alarms]
    st.feed(position(sc, [100.0, -80.0, 15.0], 11_000), now=0.2)
    assert "fence" in [a.key for a in st.snapshot(now=0.3).alarms]


def test_terrain_proximity_alarm_away_from_launch_and_landing_only():
    sc = opening.load_scenario("map1")
    x, y = 500.0, 400.0
    g = float(sc.terrain_height(x, y))
    st = flying(sc, [x, y, g + 3.0])
    assert [a.key for a in st.snapshot(now=0.1).alarms] == ["terrain"]
    assert "3.0 m above ground" in st.snapshot(now=0.1).alarms[0].text
    st.feed(position(sc, [x, y, g + 40.0], 11_000), now=0.2)
    assert st.snapshot(now=0.3).alarms == ()
    home_ground = float(sc.terrain_height(0.0, 0.0))
    st2 = flying(sc, [0.0, 0.0, home_ground + 3.0])
    st2.raw.home_geo = (sc.home.lat, sc.home.lon, sc.home.alt)
    assert st2.snapshot(now=0.1).alarms == ()  # climbing out of the launch point is the plan


def test_obstacle_proximity_alarm_counts_cylinders_and_moving_obstacles_at_the_flight_time():
    sc = opening.load_scenario("env3")
    c = sc.obstacles[0]
    st = flying(sc, [c.center[0] + c.radius + 1.5, c.center[1], 5.0])
    assert "obstacle" in [a.key for a in st.snapshot(now=0.1).alarms]
    env4 = opening.load_scenario("env4")
    st4 = ConsoleState(env4)
    st4.feed(heartbeat(), now=0.0)
    st4.feed(landed(), now=0.0)
    st4.feed(position(env4, [0.0, 0.0, 50.0], 1000), now=0.0)  # armed at boot 1 s
    t = 10.0
    centre = env4.moving_positions(t)[0]
    st4.feed(position(env4, centre + [0.0, 0.0, env4.moving_radii[0] + 1.5], int(1000 + t * 1000)), now=0.1)
    s = st4.snapshot(now=0.2)
    assert s.flight_time_s == pytest.approx(t)
    assert "obstacle" in [a.key for a in s.alarms]
    centre0 = env4.moving_positions(0.0)[0]
    assert np.linalg.norm(centre - centre0) > 2 * env4.moving_radii[0]  # at t = 0 it was elsewhere


def test_mission_progress_distances_and_time_in_air():
    sc = opening.load_scenario("env3")
    path = np.array([sc.start, [100.0, 60.0, 15.0], sc.goal])
    mission = build.build_mission(sc, path, build.BuildOptions()).mission
    st = ConsoleState(sc)
    st.set_mission(mission)
    st.feed(heartbeat(armed=False), now=0.0)
    st.feed(landed(mavlink.MAV_LANDED_STATE_ON_GROUND), now=0.0)
    st.feed(position(sc, [10.0, 10.0, 0.0], 5000), now=0.0)
    st.feed(heartbeat(), now=0.1)
    st.feed(position(sc, [10.0, 10.0, 2.0], 6000), now=0.2)
    st.feed(landed(), now=0.2)
    k = next(i for i, it in enumerate(mission.items) if it.command == 16)
    st.feed(ENC.mission_current_encode(k, len(mission.items), mavlink.MISSION_STATE_ACTIVE, 1), now=0.3)
    st.feed(ENC.mission_item_reached_encode(k - 1), now=0.3)
    st.feed(position(sc, [40.0, 30.0, 15.0], 26_000), now=0.4)
    s = st.snapshot(now=0.5)
    assert s.current == k and s.total == len(mission.items) and s.reached == {k - 1}
    assert s.dist_next_m == pytest.approx(np.linalg.norm(st.items_local[k] - [40.0, 30.0, 15.0]), abs=0.1)
    assert s.dist_home_m == pytest.approx(math.hypot(30.0, 20.0), abs=0.2)
    assert s.time_in_air_s == pytest.approx(20.0) and s.flight_time_s == pytest.approx(21.0)
    st.feed(landed(mavlink.MAV_LANDED_STATE_ON_GROUND), now=0.6)
    st.feed(position(sc, [40.0, 30.0, 0.0], 90_000), now=0.6)
    assert st.snapshot(now=0.7).time_in_air_s == pytest.approx(20.0)  # stopped at touchdown


def test_battery_time_left_from_the_rate_it_falls():
    sc = opening.load_scenario("env3")
    st = flying(sc, [50.0, 50.0, 20.0], pct=90)
    assert math.isnan(st.snapshot(now=0.1).battery_left_s)  # one sample: no rate yet
    for k in range(1, 7):  # 1 % per 10 s of vehicle time
        st.feed(position(sc, [50.0, 50.0, 20.0], 10_000 + 10_000 * k), now=0.1 * k)
        st.feed(battery(90 - k, 15000), now=0.1 * k)
    s = st.snapshot(now=1.0)
    assert s.battery_pct == 84 and s.battery_v == pytest.approx(15.0)
    assert s.battery_left_s == pytest.approx(840.0, rel=0.01)


def test_limits_are_checked_and_durations_formatted():
    with pytest.raises(ValueError, match="link_timeout_s"):
        AlarmLimits(link_timeout_s=0)
    assert (fmt_duration(75), fmt_duration(3725), fmt_duration(math.nan)) == ("1:15", "1:02:05", "-")


def battery_status(pct: int, *, hj: int = -1, mah: int = -1, cell_mv: int = 3900):
    return ENC.battery_status_encode(0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 2500,
                                     [cell_mv] * 4 + [65535] * 6, 1500, mah, hj, pct)


def test_energy_of_a_flight_from_battery_status_arming_to_the_first_report_after_disarming():
    sc = opening.load_scenario("env3")
    st = ConsoleState(sc)
    p = np.array([10.0, 10.0, 0.0])

    def second(boot_s: int, armed: bool, *extra) -> None:  # the 1 Hz stream: position, heartbeat, ...
        for m in (position(sc, p, boot_s * 1000), heartbeat(armed=armed), *extra):
            st.feed(m, now=float(boot_s))

    second(1, False, battery_status(100, hj=20, mah=10))
    second(2, False)
    assert math.isnan(st.snapshot(now=2.1).energy_used_wh)  # nothing flown yet
    # armed between the heartbeats at 2 s and 3 s: a report in between already counts a little
    st.feed(battery_status(100, hj=21, mah=10), now=2.8)
    second(3, True)
    st.feed(battery_status(97, hj=20 + 720, mah=10 + 270), now=3.5)  # 72,000 J = 20 Wh since arming
    s = st.snapshot(now=3.6)
    assert s.energy_used_wh == pytest.approx(20.0) and s.battery_used_pct == 3 and s.last_flight is None
    for k in range(4, 62):
        second(k, True)
    second(62, False)
    lf = st.snapshot(now=62.1).last_flight
    # half way between the heartbeats that told: armed at 2.5 s, disarmed at 61.5 s
    assert lf is not None and lf.armed_s == pytest.approx(59.0) and lf.energy_wh == pytest.approx(20.0)
    # the first report after disarming still counts (the one before was up to a period old) ...
    st.feed(battery_status(96, hj=20 + 756, mah=10 + 283), now=62.5)
    lf = st.snapshot(now=62.6).last_flight
    assert lf.energy_wh == pytest.approx(21.0) and lf.used_pct == 4 and lf.armed_s == pytest.approx(59.0)
    # ... later ones (idle on the ground) do not
    st.feed(battery_status(95, hj=20 + 900, mah=10 + 300), now=63.5)
    assert st.snapshot(now=63.6).last_flight.energy_wh == pytest.approx(21.0)
    # a new flight starts from zero; the last one is not shown while armed
    second(64, False)
    second(65, True)
    s = st.snapshot(now=65.1)
    assert s.energy_used_wh == pytest.approx(0.0) and s.last_flight is None


def test_energy_from_the_charge_drawn_when_the_vehicle_reports_no_energy():
    sc = opening.load_scenario("env3")
    st = ConsoleState(sc)
    st.feed(heartbeat(armed=False), now=0.0)
    st.feed(battery_status(100, mah=0, cell_mv=3700), now=0.0)
    st.feed(heartbeat(armed=True), now=1.0)
    st.feed(battery_status(90, mah=500, cell_mv=3700), now=2.0)
    assert st.snapshot(now=2.1).energy_used_wh == pytest.approx(0.5 * 14.8)  # 500 mAh at 4 x 3.7 V
    st2 = ConsoleState(sc)  # neither energy nor charge (SYS_STATUS only): unknown, the % still known
    for m, t in ((heartbeat(armed=False), 0.0), (battery(100), 0.0), (heartbeat(armed=True), 1.0), (battery(93), 2.0)):
        st2.feed(m, now=t)
    s = st2.snapshot(now=2.1)
    assert math.isnan(s.energy_used_wh) and s.battery_used_pct == 7


def test_tracking_error_is_the_distance_from_the_mission_polyline():
    from groundstation.console_state import polyline_distance

    line = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 10.0, 0.0]])
    pts = np.array([[5.0, 3.0, 0.0], [12.0, 5.0, 4.0], [-3.0, -4.0, 0.0], [10.0, 10.0, 0.0]])
    assert polyline_distance(pts, line) == pytest.approx([3.0, math.hypot(2, 4), 5.0, 0.0])
    assert np.isnan(polyline_distance(pts, np.zeros((0, 3)))).all()
    assert polyline_distance(pts[:1], line[:1]) == pytest.approx([math.hypot(5, 3)])
    sc = opening.load_scenario("env3")
    path = np.array([[10.0, 10.0, 10.0], [100.0, 40.0, 15.0], [190.0, 190.0, 15.0]])
    mission = build.build_mission(sc, path, build.BuildOptions()).mission
    st = flying(sc, [55.0, 25.0 + 4.0, 12.5])
    st.set_mission(mission)
    ref = st.track_reference
    assert ref[0, 2] == pytest.approx(float(sc.terrain_height(10.0, 10.0)), abs=0.05)  # from the launch point
    s = st.snapshot(now=0.2)
    assert s.tracking_error_m == pytest.approx(float(polyline_distance([s.local], ref)[0]))
    assert 2.0 < s.tracking_error_m < 4.5  # 4 m north of the first leg, which runs 18 deg north of east


def test_a_crash_report_marks_the_flight_as_crashed_and_the_next_arming_clears_it():
    from groundstation.tui.formatting import flown_text

    sc = opening.load_scenario("env3")
    st = ConsoleState(sc)
    p = np.array([10.0, 10.0, 5.0])
    for k, armed in ((1, False), (2, True), (3, True)):
        st.feed(position(sc, p, k * 1000), now=float(k))
        st.feed(heartbeat(armed=armed), now=float(k))
    st.feed(text("collision at E10 N10 U5", mavlink.MAV_SEVERITY_CRITICAL), now=3.2)  # not a crash report
    st.feed(text("Crash: Disarming", mavlink.MAV_SEVERITY_EMERGENCY), now=3.5)
    st.feed(heartbeat(armed=False), now=4.0)
    lf = st.snapshot(now=4.1).last_flight
    assert lf is not None and lf.crash == "Crash: Disarming"
    assert flown_text(lf).startswith("CRASHED (vehicle: Crash: Disarming)")
    st.feed(heartbeat(armed=True), now=5.0)
    st.feed(heartbeat(armed=False), now=6.0)
    lf = st.snapshot(now=6.1).last_flight
    assert lf is not None and lf.crash == "" and not flown_text(lf).startswith("CRASHED")
    # an INFO text that starts with "crash" is not a crash report
    st.feed(heartbeat(armed=True), now=7.0)
    st.feed(text("crash check enabled"), now=7.5)
    st.feed(heartbeat(armed=False), now=8.0)
    assert st.snapshot(now=8.1).last_flight.crash == ""
