"""The app's fleet screen (groundstation.tui.screens.fleet): a fleet plan of three vehicles
on the built-in fleet emulator, driven with Textual's Pilot; and its pure formatting."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from rich.text import Text

from groundstation.pipeline import fleet as fl
from planners.fleet import FleetVehicle
from sitl.emulator.modes import FlightMode

sys.path.insert(0, str(Path(__file__).parent))
from _fleet import planned_fleet  # noqa: E402
from _pilot import errors, messages, wait_until  # noqa: E402

#: Three vehicles crossing the field's centre (east, north, and west again).
FLEET = (FleetVehicle(name="east", sysid=1, start=(10, 100, 10), goal=(190, 100, 10)),
         FleetVehicle(name="north", sysid=2, start=(100, 10, 10), goal=(100, 190, 10)),
         FleetVehicle(name="west", sysid=3, start=(190, 120, 10), goal=(10, 120, 10)))


@pytest.fixture(scope="module")
def fleet_plan(tmp_path_factory) -> Path:
    return planned_fleet(tmp_path_factory.mktemp("fleetapp"), FLEET, seed=1)[1]


def test_nearest_separations_and_the_table_cells():
    from groundstation.tui.widgets.fleet_table import fleet_cells

    near = fl.nearest_separations({1: np.zeros(3), 2: np.array([3.0, 4.0, 0.0]), 3: None,
                                   4: np.array([30.0, 40.0, 0.0])})
    assert near[1] == pytest.approx(5.0) and near[2] == pytest.approx(5.0) and math.isnan(near[3])
    assert near[4] == pytest.approx(math.dist((3, 4), (30, 40)))
    row = fl.FleetRow(sysid=2, name="north", connected=True, link_ok=True, armed=True, mode="mission",
                      battery_pct=80.0, current=3, total=7, nearest_m=4.0, position=np.zeros(3))
    cells = fleet_cells([row, row], min_separation_m=5.0)
    assert [c.plain for c in cells[1]] == [" 2 ", "2", "north", "ok", "mission", "ARMED", "80%", "3/7", "4.0 m"]
    assert "red" in str(cells[0][-1].style)  # nearer than the minimum separation: red
    assert cells[0][0].style != cells[1][0].style  # each vehicle its own colour


def test_overlay_puts_each_mark_in_its_cell():
    from groundstation.tui.widgets.fleet_table import overlay

    base = Text("abcd\nefgh\nijkl")
    out = overlay(base, {(0, 1): ("1", "bold red"), (2, 3): ("2", "green"), (9, 9): ("x", "")})
    assert out.plain == "a1cd\nefgh\nijk2"
    assert any(str(s.style) == "bold red" for s in out.spans)


async def test_fleet_screen_connects_uploads_starts_and_commands_one_vehicle(fleet_plan):
    """Three vehicles on the built-in fleet emulator: the fleet screen opens from the
    command line's file, checks, connects, uploads all, starts all (after a question),
    and holds the vehicle picked in the table while the others fly on."""
    from groundstation.tui.app import UavplanApp
    from groundstation.tui.screens.fleet import FleetScreen
    from groundstation.tui.widgets.fleet_table import FleetMap, FleetTable, fleet_colour

    app = UavplanApp([str(fleet_plan)], speedup=4.0)
    async with app.run_test(size=(160, 48)) as pilot:
        await wait_until(pilot, lambda: isinstance(app.screen, FleetScreen), 30, "the fleet screen")
        scr = app.screen
        assert isinstance(scr, FleetScreen)
        session = scr.session
        await wait_until(pilot, lambda: session.check is not None, 90,
                         lambda: f"the fleet check ({errors(app)})")
        assert not session.check.reasons, session.check.reasons
        await pilot.press("c")
        await wait_until(pilot, lambda: len(session.links) == 3, 60, lambda: f"three links ({errors(app)})")
        table = scr.query_one(FleetTable)
        await wait_until(pilot, lambda: all(r.position is not None for r in session.rows()), 30, "positions")
        await pilot.press("u")
        await wait_until(pilot, lambda: session.uploaded, 90, lambda: f"the upload ({errors(app)})")
        fe = session.emulator.fleet
        assert [len(fe.vehicle(s).missions.items()) > 3 for s in (1, 2, 3)] == [True] * 3
        await pilot.press("s")
        await wait_until(pilot, lambda: "ConfirmScreen" in type(app.screen).__name__, 10, "the start question")
        await pilot.press("y")
        await wait_until(pilot, lambda: all(fe.vehicle(s).vehicle.armed for s in (1, 2, 3)), 60,
                         lambda: f"all three armed ({messages(app)})")
        await wait_until(pilot, lambda: fe.vehicle(2).vehicle.height_m > 3, 60, "vehicle 2 in the air")
        await pilot.press("2")  # the table's second row: sysid 2
        assert table.selected_sysid == 2
        await pilot.press("H")
        await wait_until(pilot, lambda: fe.vehicle(2).vehicle.mode == FlightMode.HOLD, 20,
                         lambda: f"vehicle 2 holding ({errors(app)}, {fe.vehicle(2).vehicle.mode})")
        assert all(fe.vehicle(s).vehicle.mode == FlightMode.MISSION for s in (1, 3))  # only the one picked
        assert any(m.startswith("north: holding") for m in messages(app)), messages(app)
        # the table and the map show every vehicle in its own colour
        await wait_until(pilot, lambda: any(r.mode.upper() in ("HOLD", "LOITER") for r in session.rows()), 10,
                         lambda: f"hold in the table ({[r.mode for r in session.rows()]})")
        rows = session.rows()
        assert [r.armed for r in rows] == [True] * 3 and all(math.isfinite(r.nearest_m) for r in rows)
        m = scr.query_one(FleetMap)
        marks = m.fleet_marks(m.size.width, m.size.height)
        for i, mark in enumerate("123"):
            assert any(ch == mark and fleet_colour(i) in style for ch, style in marks.values()), (mark, marks)
        await pilot.press("G")
        await wait_until(pilot, lambda: fe.vehicle(2).vehicle.mode == FlightMode.MISSION, 20, "vehicle 2 resumed")
        assert not errors(app), errors(app)
        assert fe.separation_losses == 0


async def test_the_app_fleet_refuses_a_colliding_plan_without_override(fleet_plan, tmp_path):
    """The fleet session (the app's) refuses to upload or start a plan edited to collide:
    the fleet gate's separation reason is final, ``force`` does not lift it."""
    import json

    from groundstation.pipeline import Refused

    doc = json.loads(fleet_plan.read_text())
    a, b = doc["vehicles"][0], doc["vehicles"][1]
    for k in ("waypoints", "waypoint_times_s", "launch_s", "flight_time_s", "layer_m", "delay_s"):
        b[k] = a[k]  # the second vehicle flies the first one's track at the same time
    bad = tmp_path / "collide.json"
    bad.write_text(json.dumps(doc))
    session = fl.FleetSession(fl.open_fleet_plan(bad), speedup=4.0)
    session.check = fl.check_fleet(session.fleet, rng=np.random.default_rng(0), alone=False)
    try:
        await session.connect()
        assert len(session.links) == 3
        verdict = await session.upload_verdict()
        assert not verdict.ok and verdict.final, verdict
        assert verdict.reason.startswith("vehicles east and north come within"), verdict.reason
        for force in (False, True):
            with pytest.raises(Refused) as e:
                await session.upload(force=force)
            assert e.value.verdict.reason == verdict.reason
            with pytest.raises(Refused):
                await session.start(force=force)
        fe = session.emulator.fleet
        assert not any(len(fe.vehicle(s).missions.items()) for s in (1, 2, 3))  # nothing went aboard
        assert not session.armed
    finally:
        await session.close()
    assert session.emulator is None and not session.links
