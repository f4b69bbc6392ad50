"""Snapshot tests (pytest-textual-snapshot): start screen, scenario view with a path, the
scenario screen during a flight (fixed telemetry fed to the console state) at 80x24 and 160x48.

Regenerate after an intended change of the look with
``.venv/bin/pytest tests/groundstation/test_tui_snapshots.py --snapshot-update`` and review
the SVGs in ``tests/groundstation/__snapshots__/``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from groundstation.pipeline import opening
from groundstation.tui import formatting as fm
from groundstation.tui.app import UavplanApp
from groundstation.tui.widgets import MissionTable

SIZE = (150, 44)


def test_start_screen(snap_compare):
    assert snap_compare(UavplanApp(["my_mission.waypoints"], open_first=False), terminal_size=SIZE)


def test_scenario_view_with_paths(snap_compare):
    # fixed paths, not a planner run: the snapshot must not change when an optimizer does
    sc = opening.load_scenario("map1")
    s, g = np.asarray(sc.start, dtype=float), np.asarray(sc.goal, dtype=float)
    detour = np.array([s, [150.0, 600.0, 300.0], [500.0, 850.0, 320.0], g])
    straight = opening.path_status(sc, np.array([s, g]), "straight")
    res = replace(opening.path_status(sc, detour, "detour"), runtime_s=0.25, nit=300, nfev=15050)

    async def run_before(pilot) -> None:
        scr = pilot.app.screen
        scr.add_result(straight, label="straight line")
        scr.add_result(res, label="detour")
        await pilot.pause()

    assert snap_compare(UavplanApp(["map1"]), terminal_size=SIZE, run_before=run_before)


def flight_state(sc, mission, local, *, boot_ms: int, current: int, reached: tuple[int, ...]):
    """A console state fed a fixed in-flight telemetry (no emulator: the picture must not move)."""
    from pymavlink.dialects.v20 import common as mavlink

    from groundstation.console_state import ConsoleState
    from missions.convert import enu_to_geodetic
    from missions.mavlink import custom_mode, deg_to_e7

    enc = mavlink.MAVLink(None)
    px4 = mavlink.MAV_AUTOPILOT_PX4
    lat, lon, alt = (float(c) for c in enu_to_geodetic(sc.home, np.asarray(local, dtype=float)))
    st = ConsoleState(sc)
    st.set_mission(mission)
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    msgs = [enc.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, px4, base, custom_mode(px4, "mission"),
                                 mavlink.MAV_STATE_ACTIVE),
            enc.global_position_int_encode(1000, 0, 0, 0, 0, 0, 0, 0, 0),
            enc.extended_sys_state_encode(0, mavlink.MAV_LANDED_STATE_IN_AIR),
            enc.global_position_int_encode(boot_ms, deg_to_e7(lat), deg_to_e7(lon), int(alt * 1000),
                                           int(local[2] * 1000), 300, 400, 0, 5313),
            enc.vfr_hud_encode(5.0, 5.0, 53, 50, alt, 0.2),
            enc.sys_status_encode(0, 0, 0, 100, 16200, 1500, 91, 0, 0, 0, 0, 0, 0),
            enc.gps_raw_int_encode(0, 3, 0, 0, 0, 80, 120, 500, 0, 14),
            enc.mission_current_encode(current, len(mission.items), mavlink.MISSION_STATE_ACTIVE, 1),
            *[enc.mission_item_reached_encode(k) for k in reached],
            enc.statustext_encode(mavlink.MAV_SEVERITY_INFO, b"mode mission")]
    for m in msgs:
        st.feed(m, now=0.0)
    return st.snapshot(now=0.3)


def _flight(scenario_name: str, path: np.ndarray, local, tab: str, *, boot_ms: int, current: int):
    async def run_before(pilot) -> None:
        from groundstation.pipeline import build

        scr = pilot.app.screen
        sc = scr.scenario
        res = opening.path_status(sc, path, "flown")
        scr.add_result(res, label="flown")
        mission = build.build_mission(sc, path, build.BuildOptions()).mission
        snap = flight_state(sc, mission, local, boot_ms=boot_ms, current=current, reached=tuple(range(current)))
        scr.telemetry = lambda: snap  # the screen reads the console's state through this
        scr.item_xy = scr._items_local(mission)
        scr.query_one(MissionTable).show_mission(mission.items, cruise_mps=mission.cruise_speed_mps)
        scr.trail = [np.asarray(path[0], dtype=float), np.asarray(local, dtype=float)]
        scr.flown = [(0.0, float(path[0][2])), (fm.distance_along(path, local), float(local[2]))]
        scr.action_tab(tab)
        await pilot.pause()
        scr.refresh_vehicle_panel()
        await pilot.pause()

    return run_before


ENV3_PATH = np.array([[10.0, 10.0, 10.0], [100.0, 40.0, 15.0], [150.0, 100.0, 15.0], [190.0, 190.0, 15.0]])


def test_vehicle_panel(snap_compare):
    run_before = _flight("env3", ENV3_PATH, [62.0, 24.0, 14.0], "vehicle", boot_ms=41_000, current=3)
    assert snap_compare(UavplanApp(["env3"]), terminal_size=SIZE, run_before=run_before)


def test_flight_80x24_mission_tab(snap_compare):
    run_before = _flight("env3", ENV3_PATH, [62.0, 24.0, 14.0], "mission", boot_ms=41_000, current=3)
    assert snap_compare(UavplanApp(["env3"]), terminal_size=(80, 24), run_before=run_before)


def test_flight_160x48_map1_real_altitude(snap_compare):
    sc = opening.load_scenario("map1")
    path = np.array([sc.start, [150.0, 600.0, 300.0], [500.0, 850.0, 320.0], sc.goal])
    # climbing out: the vehicle is at 120 m while the planned line is higher
    run_before = _flight("map1", path, [60.0, 220.0, 120.0], "vehicle", boot_ms=95_000, current=2)
    assert snap_compare(UavplanApp(["map1"]), terminal_size=(160, 48), run_before=run_before)
