"""Snapshot tests (pytest-textual-snapshot): start screen, scenario view with a path, vehicle panel.

Regenerate after an intended change of the look with
``.venv/bin/pytest tests/groundstation/test_tui_snapshots.py --snapshot-update`` and review
the SVGs in ``tests/groundstation/__snapshots__/``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from groundstation.link.telemetry import Battery, MissionProgress, Position, VehicleStatus
from groundstation.pipeline import opening
from groundstation.tui.app import UavplanApp
from groundstation.tui.widgets import VehiclePanel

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


def test_vehicle_panel(snap_compare):
    status = VehicleStatus(
        t=0.0, armed=True, mode="MISSION", landed="in_air",
        position=Position(lat_deg=47.3981, lon_deg=8.5462, alt_amsl_m=500.0, rel_alt_m=12.0,
                          vn_mps=3.0, ve_mps=4.0, vd_mps=0.0),
        battery=Battery(voltage_v=16.2, remaining_pct=91.0),
        mission=MissionProgress(current=3, total=7, reached=2), last_text="mission started", link_ok=True)

    async def run_before(pilot) -> None:
        scr = pilot.app.screen
        scr.action_tab("vehicle")
        await pilot.pause()
        panel = scr.query_one(VehiclePanel)
        panel.show(status, url="udpout:127.0.0.1:14550", connected=True, total=7, local=(40.0, 60.0, 12.0))
        panel.upload_progress(7, 7)
        scr.query_one("#map").show(vehicle=np.array([40.0, 60.0, 12.0]),
                                   trail=np.array([[10.0, 10.0, 10.0], [25.0, 35.0, 12.0], [40.0, 60.0, 12.0]]),
                                   target=np.array([60.0, 80.0, 12.0]))
        await pilot.pause()

    assert snap_compare(UavplanApp(["env3"]), terminal_size=SIZE, run_before=run_before)
