"""The map's cursor edits the active path (Textual Pilot, no vehicle): h j k l move the
cursor and read out lat/lon and local x, y; Enter picks a waypoint up and puts it down, i
inserts into the nearest leg, Delete removes; every edit is checked at once by the
pipeline (a waypoint moved into an obstacle is flagged before any upload). Also: integer
fields refuse a letter visibly, the 80x24 footer shows the essential keys (the flight
commands while armed), b switches the trail's colours.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _pilot import errors, messages, wait_until  # noqa: E402

from groundstation.pipeline import opening
from groundstation.tui import formatting as fm
from groundstation.tui.app import UavplanApp
from groundstation.tui.screens.scenario import ScenarioScreen
from groundstation.tui.widgets import IntegerInput, MapWidget, WaypointTable
from missions.convert import enu_to_geodetic
from planners.geometry import obstacle_clearance

#: a hand-made env3 path that keeps clear of every cylinder
ENV3_PATH = np.array([[10.0, 10.0, 10.0], [100.0, 40.0, 15.0], [150.0, 100.0, 15.0], [190.0, 190.0, 15.0]])


async def cursor_to(pilot, m: MapWidget, xy, *, click: bool = False) -> None:
    """Walk the map cursor with h j k l to the cell of ``xy`` (``click``: click there)."""
    w, h = m.size.width, m.size.height
    col, row, inside = fm.world_to_cell(m.current_view(), w, h, np.asarray(xy, dtype=float))
    assert inside
    if click:
        await pilot.click(MapWidget, offset=(int(col), int(row)))
    elif m.cursor is None:
        await pilot.press("l")  # places the cursor on the centre cell
    c0, r0 = m.cursor_cell()
    keys = (["l"] * (int(col) - c0) + ["h"] * (c0 - int(col)) + ["j"] * (int(row) - r0) + ["k"] * (r0 - int(row)))
    await pilot.press(*keys)
    await wait_until(pilot, lambda: m.cursor_cell() == (int(col), int(row)),
                     what=lambda: f"cursor at {(int(col), int(row))} ({m.cursor_cell()})")


async def test_cursor_moves_a_waypoint_into_an_obstacle_and_the_pipeline_flags_it():
    app = UavplanApp(["env3"])
    async with app.run_test(size=(160, 48)) as pilot:
        scr = app.screen
        assert isinstance(scr, ScenarioScreen)
        sc = scr.scenario
        scr.add_result(opening.path_status(sc, ENV3_PATH, "hand"), label="hand")
        await pilot.pause()
        m = scr.query_one(MapWidget)
        assert m.has_focus

        # the readout: lat/lon and local E, N of the cursor, also in the map's border
        await cursor_to(pilot, m, ENV3_PATH[1, :2])
        x, y = m.cursor
        lat, lon, _ = enu_to_geodetic(sc.home, np.array([x, y, 0.0]))
        info = str(scr.query_one("#map-info").render())
        assert f"{float(lat):.6f}, {float(lon):.6f}" in info and f"E {x:,.0f} N {y:,.0f}" in info
        assert "waypoint 1" in info and m.border_subtitle == f"{float(lat):.5f},{float(lon):.5f} E{x:.0f} N{y:.0f}"

        # pick waypoint 1 up, walk it into the first cylinder, put it down: flagged at once
        await pilot.press("enter")
        await wait_until(pilot, lambda: scr.picked == ("hand", 1), what="waypoint 1 picked up")
        assert m.picked is not None and "picked up" in str(scr.query_one("#edit-status").render())
        c = sc.obstacles[0]
        await cursor_to(pilot, m, c.center)
        await pilot.press("enter")
        await wait_until(pilot, lambda: scr.active == "hand edited", what="edited path")
        edited = np.asarray(scr.results["hand edited"].path)
        assert np.hypot(*(edited[1, :2] - np.asarray(c.center))) < c.radius  # where the cursor was
        assert edited[1, 2] == ENV3_PATH[1, 2]  # the same height above (flat) ground
        assert obstacle_clearance(sc, edited[1:2])[0] <= 0  # inside the cylinder
        assert scr.edit_reasons and "hits an obstacle" in scr.edit_reasons[0]
        assert "hits an obstacle" in str(scr.query_one("#edit-status").render())
        assert scr.query_one(MapWidget).violation is not None and scr.picked is None
        assert scr.results["hand edited"].status == "failed"
        assert scr.query_one(WaypointTable).row_count == len(ENV3_PATH)
        assert not scr.uploads  # flagged before any upload

        # insert at the cursor (into the nearest leg), then delete it there again
        mid = (ENV3_PATH[2, :2] + ENV3_PATH[3, :2]) / 2 + [6.0, -6.0]
        await cursor_to(pilot, m, mid, click=True)
        await pilot.press("i")
        await wait_until(pilot, lambda: len(scr.results[scr.active].path) == len(ENV3_PATH) + 1, what="insert")
        ins = np.asarray(scr.results[scr.active].path)
        assert np.allclose(ins[3, :2], m.cursor) and ins[3, 2] == 15.0  # between two 15 m waypoints
        await pilot.press("delete")
        await wait_until(pilot, lambda: len(scr.results[scr.active].path) == len(ENV3_PATH), what="delete")
        assert np.allclose(np.asarray(scr.results[scr.active].path), edited)

        # nothing at the cursor: refused with the distance; Esc drops a picked waypoint
        await cursor_to(pilot, m, (20.0, 180.0), click=True)
        await pilot.press("delete")
        await wait_until(pilot, lambda: any("no waypoint at the cursor" in e for e in errors(app)), what="refusal")
        await cursor_to(pilot, m, ENV3_PATH[2, :2], click=True)
        await pilot.press("enter")
        await wait_until(pilot, lambda: scr.picked is not None, what="picked")
        await pilot.press("escape")
        await wait_until(pilot, lambda: scr.picked is None and m.picked is None, what="dropped")
        assert app.screen is scr



async def test_integer_fields_refuse_letters_visibly_and_the_80x24_footer_keeps_the_keys():
    app = UavplanApp(["env3"])
    async with app.run_test(size=(80, 24)) as pilot:
        scr = app.screen
        pop = scr.query_one("#pop", IntegerInput)
        pop.focus()
        await pilot.press("4", "x", "2")
        await wait_until(pilot, lambda: pop.value == "42", what=lambda: f"42 ({pop.value!r})")
        assert pop.refused == ["x"] and pop.has_class("-refused")
        assert any("population takes a whole number" in s and "'x' refused" in s for s in messages(app))

        def footer() -> dict[str, tuple[str, int]]:
            from textual.widgets._footer import FooterKey

            return {k.key_display: (k.description, k.region.right) for k in scr.query(FooterKey)}

        scr.query_one(MapWidget).focus()
        await pilot.pause()
        keys = footer()
        for key in ("p", "v", "c", "u", "s", "?", "^q"):
            assert key in keys and keys[key][1] <= 80, (key, keys)
        # while armed: hold, resume, RTL and land take the link's keys' places
        scr._armed = lambda: True
        scr.refresh_bindings()
        await wait_until(pilot, lambda: "H" in footer(), what=lambda: f"flight keys ({footer()})")
        keys = footer()
        for key, what in (("H", "Hold"), ("G", "Resume"), ("R", "RTL"), ("L", "Land"), ("p", "Plan"), ("^q", "Quit")):
            assert keys.get(key, ("", 99))[0] == what and keys[key][1] <= 80, (key, keys)
        assert "u" not in keys and "c" not in keys


async def test_b_switches_the_trail_between_agl_and_tracking_error():
    app = UavplanApp(["env3"])
    async with app.run_test(size=(160, 48)) as pilot:
        scr = app.screen
        sc = scr.scenario
        scr.add_result(opening.path_status(sc, ENV3_PATH, "hand"), label="hand")
        m = scr.query_one(MapWidget)
        trail = np.array([[10.0, 10.0, 0.0], [10.0, 10.0, 10.0], [60.0, 25.0, 13.0], [100.0, 45.0, 15.0]])
        m.show(trail=trail, trail_reference=ENV3_PATH)
        scr._update_legend()
        await pilot.pause()
        legend = str(scr.query_one("#legend").render())
        assert "AGL m" in legend and "<5" in legend
        assert fm.trail_colours(m.trail_values(), "agl")[0] == fm.AGL_COLOURS[0]  # on the ground: red
        await pilot.press("b")
        await wait_until(pilot, lambda: m.trail_mode == "error", what="error mode")
        assert "track err m" in str(scr.query_one("#legend").render())
        err = m.trail_values()
        assert 2.0 < err[-1] < 4.0 and fm.trail_colours(err, "error")[-1] == fm.ERROR_COLOURS[2]
        text = m.render()
        styles = {str(span.style) for span in text.spans}
        assert any(fm.ERROR_COLOURS[2] in st for st in styles)
